"""The control lease: see who holds it, take it, ask for it, give it back."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from app.api.auth import Principal
from app.api.deps import ConsoleDep, OperatorDep, PrincipalDep
from app.api.schemas import ErrorOut, LeaseIn, LeaseOut

router = APIRouter(tags=["lease"])


def lease_out(console: Any, who: Principal | None) -> dict[str, Any]:
    v = console.lease.view()
    return {
        "holder_tag": v.holder_tag,
        "holder_name": v.holder_name,
        "since_wall_s": v.since_wall_s,
        "silent_s": v.silent_s,
        "requested_by": v.requested_by,
        "timeout_s": v.timeout_s,
        "you_hold_it": who is not None and v.holder_tag == who.session_tag,
    }


@router.get("/lease", response_model=LeaseOut, summary="Who holds the control lease")
def get_lease(console: ConsoleDep, who: PrincipalDep) -> dict[str, Any]:
    return lease_out(console, who)


@router.post(
    "/lease",
    response_model=LeaseOut,
    responses={409: {"model": ErrorOut, "description": "Held by another session"}},
    summary="Take the control lease (force: take it from its holder)",
)
def take_lease(body: LeaseIn, console: ConsoleDep, who: OperatorDep) -> dict[str, Any]:
    before = console.lease.holder()
    try:
        console.lease.acquire(who, force=body.force)
    except Exception as exc:
        console.audit.record(who, "lease.take", body.model_dump(), False, 409, str(exc))
        raise
    taken_from = before.name if before is not None and before.session != who.session else ""
    console.audit.record(who, "lease.take", body.model_dump(), True, 200, taken_from)
    return lease_out(console, who)


@router.post("/lease/request", response_model=LeaseOut, summary="Ask the holder to hand over")
def request_lease(console: ConsoleDep, who: OperatorDep) -> dict[str, Any]:
    console.lease.request(who)
    console.audit.record(who, "lease.request", None, True, 200)
    return lease_out(console, who)


@router.delete("/lease", response_model=LeaseOut, summary="Give the control lease back")
def release_lease(console: ConsoleDep, who: OperatorDep) -> dict[str, Any]:
    released = console.lease.release(who)
    console.audit.record(who, "lease.release", None, released, 200, "" if released else "not held")
    return lease_out(console, who)
