"""Read-only routes: health, state, console info, who am I, the audit tail."""

from __future__ import annotations

import time

from fastapi import APIRouter, Query

from app.api.deps import ConsoleDep, OperatorDep, PrincipalDep
from app.api.errors import InvalidValue
from app.api.schemas import (
    AlarmAckIn,
    AlarmAckOut,
    AuditEntryOut,
    ConsoleInfoOut,
    HealthOut,
    ModeSpecOut,
    StateOut,
    WhoAmIOut,
    alarm_key,
    state_dict,
)
from controller.mode_table import MODES
from controller.trajectories import TRAJECTORIES

router = APIRouter(tags=["status"])


@router.get("/health", response_model=HealthOut, summary="Liveness of the loop (no token needed)")
def health(console: ConsoleDep) -> HealthOut:
    try:
        snap = console.runtime.latest()
    except LookupError:
        return HealthOut(
            status="degraded",
            plant_kind=console.runtime.plant_kind,
            seq=-1,
            t_s=0.0,
            failsafe=True,
            tick_age_s=0.0,
            setup_required=console.setup_required,
        )
    age = max(0.0, time.time() - snap.wall_time_s)
    # degraded when the loop has not published for 5 periods or the core holds on a fail-safe
    stale = age > 5.0 / max(console.settings.loop_hz, 1e-9)
    return HealthOut(
        status="degraded" if stale or snap.status.failsafe or console.setup_required else "ok",
        plant_kind=snap.plant_kind,
        seq=snap.seq,
        t_s=snap.t_s,
        failsafe=bool(snap.status.failsafe),
        tick_age_s=age,
        setup_required=console.setup_required,
    )


@router.get("/state", response_model=StateOut, summary="Newest state of the loop")
def state(console: ConsoleDep, who: PrincipalDep) -> StateOut:
    del who
    return StateOut.model_validate(state_dict(console.runtime.latest(), console.alarms.by_key))


@router.get("/info", response_model=ConsoleInfoOut, summary="What the dashboard needs to start")
def info(console: ConsoleDep, who: PrincipalDep) -> ConsoleInfoOut:
    del who
    s = console.settings
    return ConsoleInfoOut(
        plant_kind=console.runtime.plant_kind,
        viewer_url=s.resolved_viewer_url() if s.viewer_enabled else None,
        ws_rate_hz=s.ws_rate_hz,
        release_confirm_s=s.release_confirm_s,
        lease_timeout_s=s.lease_timeout_s,
        modes=[spec.mode.value for spec in MODES.values() if spec.operator],
        mode_specs=[ModeSpecOut.model_validate(spec) for spec in MODES.values()],
        trajectories=sorted(TRAJECTORIES) if console.runtime.sim is not None else [],
        setup_required=console.setup_required,
    )


@router.get("/whoami", response_model=WhoAmIOut, summary="The caller's role and session")
def whoami(who: PrincipalDep) -> WhoAmIOut:
    return WhoAmIOut(
        role=who.role.value, session=who.session, session_tag=who.session_tag, name=who.name
    )


@router.get(
    "/audit",
    response_model=list[AuditEntryOut],
    summary="The newest audit log entries (operator only)",
)
def audit(
    console: ConsoleDep, who: OperatorDep, n: int = Query(50, ge=1, le=1000)
) -> list[AuditEntryOut]:
    del who
    return [AuditEntryOut.model_validate(e) for e in console.audit.tail(n)]


@router.post(
    "/alarms/ack",
    response_model=AlarmAckOut,
    summary="Acknowledge an active alarm for everybody (operator)",
)
def ack_alarm(body: AlarmAckIn, console: ConsoleDep, who: OperatorDep) -> AlarmAckOut:
    snap = console.runtime.latest()
    active = {alarm_key(str(a.code), a.since_t_s) for a in snap.status.alarms}
    key = alarm_key(body.code, body.since_t_s)
    if key not in active:
        console.audit.record(who, "alarm.ack", body.model_dump(), False, 422, "not active")
        raise InvalidValue(("code",), f"no active alarm {body.code} since {body.since_t_s}")
    console.alarms.acknowledge(key, who)
    console.audit.record(who, "alarm.ack", body.model_dump(), True, 200)
    return AlarmAckOut(acknowledged=key, by=who.name)
