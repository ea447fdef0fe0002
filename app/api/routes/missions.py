"""REST for scripted missions (mounted under /api/v1).

* ``GET /missions/schema`` — the mission document's JSON schema (any token).
* ``POST /missions`` — validate and start a mission (operator role + the control lease);
  422 lists every error naming ``steps[i] (action).field``; 409 when one is already running or
  a simulation step meets a hardware rig.
* ``GET /missions`` / ``GET /missions/{id}`` — current step, progress, state, reason.
* ``DELETE /missions/{id}`` — cancel (feeder to hold); any operator, no lease (like STOP).
* ``POST /missions/{id}/resume`` — continue a mission paused by a manual command (lease).

One :class:`~app.missions.runner.MissionRunner` per console, ``Console.missions``, built by the
lifespan (app/api/main.py): its events go into the recording when the runtime is a
:class:`~app.recording.wiring.RecordedRuntime`, which also pauses the mission on any manual
command.
"""

from __future__ import annotations

import dataclasses

from fastapi import APIRouter, Body, HTTPException
from fastapi.responses import JSONResponse
from pydantic import BaseModel

from app.api.deps import ConsoleDep, OperatorDep, PrincipalDep
from app.missions.model import MissionInvalid, mission_schema, parse_mission
from app.missions.runner import MissionBusy, MissionNotFound, MissionRefused, MissionStatus

router = APIRouter(tags=["missions"])


class MissionOut(BaseModel):
    id: str
    name: str
    state: str
    step_index: int
    step_count: int
    step_action: str | None
    step_detail: str
    progress: float
    reason: str
    started_t_s: float | None
    ended_t_s: float | None
    started_wall_s: float
    ended_wall_s: float | None
    log: list[dict[str, object]]


def _out(status: MissionStatus) -> MissionOut:
    d = dataclasses.asdict(status)
    d["state"] = status.state.value
    d["log"] = list(status.log)
    return MissionOut.model_validate(d)


class JSONSchemaResponse(JSONResponse):
    media_type = "application/schema+json"


@router.get(
    "/missions/schema",
    summary="JSON schema of a mission document",
    response_class=JSONSchemaResponse,
)
def get_schema(console: ConsoleDep, who: PrincipalDep) -> JSONSchemaResponse:
    """A JSON Schema document (media type application/schema+json), not an API model."""
    return JSONSchemaResponse(mission_schema())


@router.post(
    "/missions",
    status_code=201,
    response_model=MissionOut,
    summary="Start a mission (operator, control lease)",
    responses={
        409: {
            "description": "A mission is running, the lease is held elsewhere, or a "
            "simulation step on a hardware rig"
        },
        422: {"description": "Invalid mission: every error names steps[i] (action).field"},
    },
)
async def post_mission(
    console: ConsoleDep,
    who: OperatorDep,
    body: dict[str, object] = Body(..., description="a mission document (see /missions/schema)"),  # noqa: B008
) -> MissionOut | JSONResponse:
    try:
        mission = parse_mission(body)
    except MissionInvalid as exc:
        await console.audit.arecord(who, "mission.start", None, False, 422, str(exc))
        return JSONResponse(status_code=422, content={"detail": exc.errors})
    console.lease.ensure(who)  # LeaseError -> 409
    try:
        status = console.missions.start(mission)
    except (MissionBusy, MissionRefused) as exc:
        audit_body = {"name": mission.name}
        await console.audit.arecord(who, "mission.start", audit_body, False, 409, str(exc))
        raise HTTPException(409, str(exc)) from None
    audit_body = {"name": mission.name, "id": status.id}
    await console.audit.arecord(who, "mission.start", audit_body, True, 201)
    return _out(status)


@router.get("/missions", response_model=list[MissionOut], summary="Recent missions")
async def list_missions(console: ConsoleDep, who: PrincipalDep) -> list[MissionOut]:
    return [_out(s) for s in console.missions.list()]


@router.get("/missions/{mission_id}", response_model=MissionOut, summary="A mission's progress")
async def get_mission(mission_id: str, console: ConsoleDep, who: PrincipalDep) -> MissionOut:
    try:
        return _out(console.missions.status(mission_id))
    except MissionNotFound as exc:
        raise HTTPException(404, str(exc)) from None


@router.delete(
    "/missions/{mission_id}", response_model=MissionOut, summary="Cancel (feeder to hold)"
)
async def cancel_mission(mission_id: str, console: ConsoleDep, who: OperatorDep) -> MissionOut:
    try:
        status = await console.missions.cancel(mission_id, f"cancelled by {who.name}")
    except MissionNotFound as exc:
        raise HTTPException(404, str(exc)) from None
    await console.audit.arecord(who, "mission.cancel", {"id": mission_id}, True, 200)
    return _out(status)


@router.post(
    "/missions/{mission_id}/resume", response_model=MissionOut, summary="Resume a paused mission"
)
async def resume_mission(mission_id: str, console: ConsoleDep, who: OperatorDep) -> MissionOut:
    console.lease.ensure(who)
    try:
        status = console.missions.resume(mission_id)
    except MissionNotFound as exc:
        raise HTTPException(404, str(exc)) from None
    await console.audit.arecord(who, "mission.resume", {"id": mission_id}, True, 200)
    return _out(status)
