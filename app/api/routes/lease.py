"""The control lease: see who holds it, take it (``force``: from its holder, audited), ask for
it, give it back. Only operators hold it; nobody learns the holder's session id."""

from __future__ import annotations

from fastapi import APIRouter

from app.api.auth import LeaseView
from app.api.deps import ConsoleDep, OperatorDep, PrincipalDep
from app.api.schemas import ErrorOut, LeaseIn

router = APIRouter(tags=["lease"])


@router.get("/lease", response_model=LeaseView, summary="Who holds the control lease")
def get_lease(console: ConsoleDep, who: PrincipalDep) -> LeaseView:
    return console.lease.view(who)


@router.post(
    "/lease",
    response_model=LeaseView,
    responses={409: {"model": ErrorOut, "description": "Held by another session"}},
    summary="Take the control lease (force: take it from its holder)",
)
def take_lease(body: LeaseIn, console: ConsoleDep, who: OperatorDep) -> LeaseView:
    before = console.lease.holder()
    try:
        console.lease.acquire(who, force=body.force)
    except Exception as exc:
        console.audit.record(who, "lease.take", body.model_dump(), False, 409, str(exc))
        raise
    taken = before is not None and before.session != who.session
    reason = f"taken over from {before.name}" if taken and before is not None else ""
    console.audit.record(who, "lease.take", body.model_dump(), True, 200, reason)
    return console.lease.view(who)


@router.post("/lease/request", response_model=LeaseView, summary="Ask the holder to hand over")
def request_lease(console: ConsoleDep, who: OperatorDep) -> LeaseView:
    console.lease.request(who)
    console.audit.record(who, "lease.request", None, True, 200)
    return console.lease.view(who)


@router.delete("/lease", response_model=LeaseView, summary="Give the control lease back")
def release_lease(console: ConsoleDep, who: OperatorDep) -> LeaseView:
    released = console.lease.release(who)
    console.audit.record(who, "lease.release", None, released, 200, "" if released else "not held")
    return console.lease.view(who)
