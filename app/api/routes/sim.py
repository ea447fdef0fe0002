"""Simulation-only controls: drive the simulated ROV (set-points, thrust, a paper trajectory),
set the water current, reset the plant to its start, silence an input (fault injection).

Mounted only while the console's runtime has simulation controls (``runtime.sim``, see
app/api/main.py): a hardware console has no /sim routes at all (404, none in its OpenAPI)."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Depends, HTTPException
from pydantic import BaseModel, ConfigDict, Field

from app.api.deps import ConsoleDep, OperatorDep
from app.api.errors import InvalidValue
from app.api.schemas import (
    CommandOut,
    ErrorOut,
    SetpointIn,
    SimAppliedOut,
    SimCurrentIn,
    SimRovIn,
    ThrustIn,
)
from app.runtime.api import SimControlsAPI
from app.runtime.sim import MAX_SILENCE_S
from controller.commands import Mode, SetMode
from controller.signals import RovSetpoint, RovThrust

router = APIRouter(prefix="/sim", tags=["simulation"])

RESPONSES: dict[int | str, dict[str, object]] = {
    409: {"model": ErrorOut, "description": "Lease held elsewhere, or refused by the plant"},
}


def get_sim(console: ConsoleDep) -> SimControlsAPI:
    """The runtime's simulation controls (the router is mounted only when there are some)."""
    sim = console.runtime.sim
    if sim is None:  # pragma: no cover - not mounted then
        raise HTTPException(404, "not a simulated rig")
    return sim


SimDep = Annotated[SimControlsAPI, Depends(get_sim)]


@router.put(
    "/rov", response_model=SimAppliedOut, responses=RESPONSES, summary="Drive the simulated ROV"
)
async def put_rov(
    body: SimRovIn, console: ConsoleDep, who: OperatorDep, sim: SimDep
) -> SimAppliedOut:
    dump = body.model_dump(mode="json")
    try:
        console.lease.ensure(who)
        if isinstance(body, SetpointIn):
            await sim.drive_rov(
                RovSetpoint(
                    surge_speed_m_s=body.surge_speed_m_s,
                    depth_m=body.depth_m,
                    yaw_rad=body.yaw_rad,
                    sway_speed_m_s=body.sway_speed_m_s,
                )
            )
        elif isinstance(body, ThrustIn):
            await sim.drive_rov(
                RovThrust(surge=body.surge, yaw=body.yaw, sway=body.sway, depth_m=body.depth_m)
            )
        else:
            await sim.start_trajectory(body.name)
    except (ValueError, TypeError) as exc:
        await console.audit.arecord(who, "sim.rov", dump, False, 422, str(exc))
        loc = ("name",) if body.kind == "trajectory" else ()
        raise InvalidValue(loc, str(exc)) from None
    except Exception as exc:  # the lease: its own answer (409)
        await console.audit.arecord(who, "sim.rov", dump, False, 409, str(exc))
        raise
    await console.audit.arecord(who, "sim.rov", dump, True, 200)
    return SimAppliedOut(accepted=True, applied=dump)


@router.put(
    "/current",
    response_model=SimAppliedOut,
    responses=RESPONSES,
    summary="Set the uniform water current",
)
async def put_current(
    body: SimCurrentIn, console: ConsoleDep, who: OperatorDep, sim: SimDep
) -> SimAppliedOut:
    dump = body.model_dump(mode="json")
    try:
        console.lease.ensure(who)
        await sim.set_current(body.current_m_s)
    except ValueError as exc:
        await console.audit.arecord(who, "sim.current", dump, False, 422, str(exc))
        raise InvalidValue(("current_m_s",), str(exc)) from None
    except Exception as exc:
        await console.audit.arecord(who, "sim.current", dump, False, 409, str(exc))
        raise
    await console.audit.arecord(who, "sim.current", dump, True, 200)
    return SimAppliedOut(accepted=True, applied=dump)


@router.post(
    "/reset",
    response_model=CommandOut,
    responses=RESPONSES,
    summary="Back to the start: the plant rebuilt from its scenario, the feeder in hold",
)
async def reset(console: ConsoleDep, who: OperatorDep, sim: SimDep) -> CommandOut:
    """The demo's "reset simulation", a true plant reset: the feeder to hold through the one
    command path (the lease, the audit), then the simulated plant rebuilt from its scenario
    (tether, V-system, ROV and feeder at their start: the start length, gap and ROV position),
    the core afresh in hold (the configuration it runs is kept), no trajectory, no current.
    The runtime's clock goes on. Refused (409, after the hold) by a plant that cannot be
    rebuilt."""
    result = await console.command(
        who, "sim.reset", {"mode": "hold"}, SetMode(mode=Mode.HOLD, source=who.name)
    )
    try:
        await sim.reset()
    except Exception as exc:
        await console.audit.arecord(who, "sim.reset", None, False, 409, str(exc))
        raise
    return CommandOut(accepted=result.accepted, reason=result.reason, t_s=result.t_s)


class SimFaultIn(BaseModel):
    """A fault injected into the simulated plant's inputs."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    input: Literal["feeder", "flex", "vehicle"] = Field(
        description="The input that falls silent (its link reads nothing), as a dead link."
    )
    duration_s: float = Field(gt=0.0, le=MAX_SILENCE_S, description="How long, in seconds.")


@router.put(
    "/fault",
    response_model=SimAppliedOut,
    responses=RESPONSES,
    summary="Fault injection: one input of the simulated plant falls silent for a while",
)
async def put_fault(
    body: SimFaultIn, console: ConsoleDep, who: OperatorDep, sim: SimDep
) -> SimAppliedOut:
    """An input going stale, for drills and tests of the fail-safe: the core sees the link as
    dead (its input ages grow) and holds the feeder, as with a real one."""
    dump = body.model_dump(mode="json")
    try:
        console.lease.ensure(who)
        await sim.inject_fault(body.input, body.duration_s)
    except ValueError as exc:
        await console.audit.arecord(who, "sim.fault", dump, False, 422, str(exc))
        raise InvalidValue(("input",), str(exc)) from None
    except Exception as exc:
        await console.audit.arecord(who, "sim.fault", dump, False, 409, str(exc))
        raise
    await console.audit.arecord(who, "sim.fault", dump, True, 200)
    return SimAppliedOut(accepted=True, applied=dump)
