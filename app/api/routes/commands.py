"""Operator commands: mode, targets, cable release, the deployed length's reference,
usv_follow (lease holder only) and STOP (anyone)."""

from __future__ import annotations

from fastapi import APIRouter

from app.api.deps import ConsoleDep, OperatorDep, PrincipalDep
from app.api.schemas import (
    CommandOut,
    ErrorOut,
    LengthReferenceIn,
    ModeIn,
    ReleaseIn,
    TargetsIn,
    UsvFollowIn,
)
from controller.commands import (
    CommandResult,
    ReferenceLength,
    Release,
    SetMode,
    SetTargets,
    SetUsvFollow,
    Stop,
)

router = APIRouter(tags=["commands"])

REFUSALS: dict[int | str, dict[str, object]] = {
    401: {"model": ErrorOut, "description": "No or invalid token"},
    403: {"model": ErrorOut, "description": "The viewer role cannot command"},
    409: {"model": ErrorOut, "description": "Refused by the core (its reason) or lease held"},
    503: {"model": ErrorOut, "description": "The loop did not answer in time"},
}


def _out(result: CommandResult) -> CommandOut:
    return CommandOut(accepted=result.accepted, reason=result.reason, t_s=result.t_s)


@router.put("/mode", response_model=CommandOut, responses=REFUSALS, summary="Set the feeder mode")
async def put_mode(body: ModeIn, console: ConsoleDep, who: OperatorDep) -> CommandOut:
    cmd = SetMode(mode=body.mode, target_length_m=body.target_length_m, source=who.name)
    return _out(await console.command(who, "mode", body.model_dump(mode="json"), cmd))


@router.put("/targets", response_model=CommandOut, responses=REFUSALS, summary="Set targets")
async def put_targets(body: TargetsIn, console: ConsoleDep, who: OperatorDep) -> CommandOut:
    cmd = SetTargets(
        gap_override_m=body.gap_override_m,
        clear_gap_override=body.clear_gap_override,
        target_length_m=body.target_length_m,
        max_line_speed_m_s=body.max_line_speed_m_s,
        source=who.name,
    )
    return _out(await console.command(who, "targets", body.model_dump(mode="json"), cmd))


@router.post(
    "/release", response_model=CommandOut, responses=REFUSALS, summary="Pay out a cable length"
)
async def post_release(body: ReleaseIn, console: ConsoleDep, who: OperatorDep) -> CommandOut:
    cmd = Release(length_m=body.length_m, speed_m_s=body.speed_m_s, source=who.name)
    return _out(await console.command(who, "release", body.model_dump(mode="json"), cmd))


@router.post(
    "/length/reference",
    response_model=CommandOut,
    responses=REFUSALS,
    summary="Prove the deployed length: confirm it, or give it as read at a mark on the tether",
)
async def post_length_reference(
    body: LengthReferenceIn, console: ConsoleDep, who: OperatorDep
) -> CommandOut:
    cmd = ReferenceLength(length_m=body.length_m, source=who.name)
    return _out(await console.command(who, "length.reference", body.model_dump(mode="json"), cmd))


@router.put(
    "/usv/follow",
    response_model=CommandOut,
    responses=REFUSALS,
    summary="usv_follow on or off (a feeder on a USV; refused with the reason otherwise)",
)
async def put_usv_follow(body: UsvFollowIn, console: ConsoleDep, who: OperatorDep) -> CommandOut:
    cmd = SetUsvFollow(enabled=body.enabled, source=who.name)
    return _out(await console.command(who, "usv.follow", body.model_dump(mode="json"), cmd))


@router.post(
    "/stop",
    response_model=CommandOut,
    responses={401: REFUSALS[401], 503: REFUSALS[503]},
    summary="STOP: feeder to hold (any authenticated role, no lease needed)",
)
async def post_stop(console: ConsoleDep, who: PrincipalDep) -> CommandOut:
    return _out(await console.command(who, "stop", None, Stop(source=who.name)))
