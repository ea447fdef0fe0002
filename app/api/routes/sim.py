"""Simulation-only controls: drive the simulated ROV (set-points, thrust, a paper trajectory)
and set the water current. On a hardware rig they answer 409 (`NotSimulated`)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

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
from controller.commands import Mode, SetMode
from controller.signals import RovSetpoint, RovThrust

router = APIRouter(prefix="/sim", tags=["simulation"])

RESPONSES: dict[int | str, dict[str, Any]] = {
    409: {"model": ErrorOut, "description": "Not a simulated rig, or lease held elsewhere"},
}


@router.put(
    "/rov", response_model=SimAppliedOut, responses=RESPONSES, summary="Drive the simulated ROV"
)
async def put_rov(body: SimRovIn, console: ConsoleDep, who: OperatorDep) -> SimAppliedOut:
    dump = body.model_dump(mode="json")
    try:
        console.lease.ensure(who)
        if isinstance(body, SetpointIn):
            await console.runtime.drive_rov(
                RovSetpoint(
                    surge_speed_m_s=body.surge_speed_m_s,
                    depth_m=body.depth_m,
                    yaw_rad=body.yaw_rad,
                    sway_speed_m_s=body.sway_speed_m_s,
                )
            )
        elif isinstance(body, ThrustIn):
            await console.runtime.drive_rov(
                RovThrust(surge=body.surge, yaw=body.yaw, sway=body.sway, depth_m=body.depth_m)
            )
        else:
            await console.runtime.start_trajectory(body.name)
    except (ValueError, TypeError) as exc:
        await console.audit.arecord(who, "sim.rov", dump, False, 422, str(exc))
        loc = ("name",) if body.kind == "trajectory" else ()
        raise InvalidValue(loc, str(exc)) from None
    except Exception as exc:  # NotSimulated, the lease: their own answers (409)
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
async def put_current(body: SimCurrentIn, console: ConsoleDep, who: OperatorDep) -> SimAppliedOut:
    dump = body.model_dump(mode="json")
    try:
        console.lease.ensure(who)
        await console.runtime.set_current(body.current_m_s)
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
    summary="Back to the start: ROV stopped, no current, cable to the start length",
)
async def reset(console: ConsoleDep, who: OperatorDep) -> CommandOut:
    """The demo's "reset simulation": the simulated ROV stops (its trajectory too), the water
    current goes to zero, and the feeder hauls in or pays out to the length it started with
    (length mode, the core's limits apply), through the one command path (lease, audit)."""
    try:
        console.lease.ensure(who)
        depth = console.runtime.latest().status.depth_m
        await console.runtime.drive_rov(
            RovSetpoint(0.0, depth if depth is not None else 1.0, 0.0, 0.0)
        )
        await console.runtime.set_current((0.0, 0.0, 0.0))
    except Exception as exc:
        await console.audit.arecord(who, "sim.reset", None, False, 409, str(exc))
        raise
    start_m = console.runtime.config().initial_length_m
    cmd = SetMode(mode=Mode.LENGTH, target_length_m=start_m, source=who.name)
    result = await console.command(who, "sim.reset", {"target_length_m": start_m}, cmd)
    return CommandOut(accepted=result.accepted, reason=result.reason, t_s=result.t_s)
