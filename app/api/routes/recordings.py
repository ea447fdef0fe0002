"""REST for recordings (mounted under /api/v1): list, metadata, events, export, delete, health.

Reading needs any valid token (viewer or operator); DELETE needs the operator role (no lease:
deleting a finished run does not command the feeder). The database is
``settings.data_dir/recordings.sqlite3``; the run being recorded cannot be deleted (409).
"""

from __future__ import annotations

import dataclasses
from typing import Annotated, Literal

from fastapi import APIRouter, HTTPException, Query
from fastapi.responses import Response, StreamingResponse
from pydantic import BaseModel

from app.api.deps import Console, ConsoleDep, OperatorDep, PrincipalDep
from app.recording import export
from app.recording.store import RunActive, RunInfo, RunNotFound, RunStore
from app.recording.wiring import recorder_of

router = APIRouter(tags=["recordings"])


class RunOut(BaseModel):
    id: int
    started_wall_s: float
    ended_wall_s: float | None
    plant_kind: str
    loop_hz: float | None
    label: str
    version: str
    config: dict[str, object]
    ticks: int
    dropped: int
    first_t_s: float | None
    last_t_s: float | None
    duration_s: float | None
    events: int
    error: str | None
    recording: bool


class RunEventOut(BaseModel):
    """One recorded event: an operator command with its answer, a mission step, a sim control."""

    id: int
    t_s: float | None
    wall_time_s: float
    kind: str
    source: str
    payload: dict[str, object]


class RecorderHealthOut(BaseModel):
    ok: bool
    recording: bool
    run_id: int | None
    path: str
    received: int
    written: int
    dropped: int
    queued: int
    events_written: int
    batches: int
    max_batch: int
    last_commit_wall_s: float | None
    error: str | None


def store_of(console: Console) -> RunStore:
    return RunStore(console.settings.data_dir)


def _active_run(console: Console) -> int | None:
    rec = recorder_of(console.runtime)
    return rec.run_id if rec is not None and rec.health().recording else None


def _out(info: RunInfo, active: int | None) -> RunOut:
    return RunOut.model_validate({**info.as_dict(), "recording": info.id == active})


def _get(store: RunStore, run_id: int) -> RunInfo:
    try:
        return store.get_run(run_id)
    except RunNotFound as exc:
        raise HTTPException(404, str(exc)) from None


@router.get("/recording", response_model=RecorderHealthOut, summary="Recorder health")
def get_recording(console: ConsoleDep, who: PrincipalDep) -> RecorderHealthOut:
    rec = recorder_of(console.runtime)
    if rec is None:
        raise HTTPException(404, "this console does not record (no recorder attached)")
    return RecorderHealthOut.model_validate(dataclasses.asdict(rec.health()))


@router.get("/runs", response_model=list[RunOut], summary="Recorded runs, oldest first")
def list_runs(console: ConsoleDep, who: PrincipalDep) -> list[RunOut]:
    active = _active_run(console)
    return [_out(r, active) for r in store_of(console).list_runs()]


@router.get("/runs/{run_id}", response_model=RunOut, summary="One run's metadata")
def get_run(run_id: int, console: ConsoleDep, who: PrincipalDep) -> RunOut:
    return _out(_get(store_of(console), run_id), _active_run(console))


@router.get(
    "/runs/{run_id}/events",
    response_model=list[RunEventOut],
    summary="A run's operator commands and mission events",
)
def get_events(
    run_id: int,
    console: ConsoleDep,
    who: PrincipalDep,
    t0: Annotated[float | None, Query(allow_inf_nan=False)] = None,
    t1: Annotated[float | None, Query(allow_inf_nan=False)] = None,
) -> list[RunEventOut]:
    store = store_of(console)
    _get(store, run_id)
    try:
        return [RunEventOut.model_validate(e) for e in store.events(run_id, t0, t1)]
    except ValueError as exc:
        raise HTTPException(422, str(exc)) from None


@router.get(
    "/runs/{run_id}/export",
    summary="Download a run's ticks in [t0, t1] (run time t_s) as CSV or Parquet",
    response_class=Response,
    responses={200: {"content": {"text/csv": {}, "application/vnd.apache.parquet": {}}}},
)
def export_run(
    run_id: int,
    console: ConsoleDep,
    who: PrincipalDep,
    format: Literal["csv", "parquet"] = "csv",
    t0: Annotated[float | None, Query(allow_inf_nan=False)] = None,
    t1: Annotated[float | None, Query(allow_inf_nan=False)] = None,
) -> Response:
    store = store_of(console)
    _get(store, run_id)
    if t0 is not None and t1 is not None and t1 < t0:
        raise HTTPException(422, f"t1 ({t1}) must be >= t0 ({t0})")
    name = f"tetherctl-run-{run_id}.{format}"
    headers = {"Content-Disposition": f'attachment; filename="{name}"'}
    if format == "csv":
        return StreamingResponse(
            export.iter_csv(store, run_id, t0, t1), media_type="text/csv", headers=headers
        )
    data = export.parquet_bytes(store, run_id, t0, t1)
    return Response(data, media_type=export.MEDIA_TYPES["parquet"], headers=headers)


@router.delete("/runs/{run_id}", status_code=204, summary="Delete a run (operator only)")
def delete_run(run_id: int, console: ConsoleDep, who: OperatorDep) -> Response:
    store = store_of(console)
    try:
        store.delete_run(run_id, active_run_id=_active_run(console))
    except RunNotFound as exc:
        console.audit.record(who, "runs.delete", {"run_id": run_id}, False, 404, str(exc))
        raise HTTPException(404, str(exc)) from None
    except RunActive as exc:
        console.audit.record(who, "runs.delete", {"run_id": run_id}, False, 409, str(exc))
        raise HTTPException(409, str(exc)) from None
    console.audit.record(who, "runs.delete", {"run_id": run_id}, True, 204)
    return Response(status_code=204)
