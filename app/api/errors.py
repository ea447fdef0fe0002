"""The one place that maps domain errors to HTTP answers (401/403/409/422/503).

* a command the core refuses (`CommandResult.reason`) or a lease held elsewhere -> 409;
* a simulation control on a hardware rig (`NotSimulated`) -> 409;
* invalid bodies (pydantic) -> 422 naming the field; values the runtime rejects -> 422;
* no tick answered in time -> 503;
* an integer too large for the storage below (OverflowError) -> 422.
"""

from __future__ import annotations

import math

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from app.api.auth import LeaseError
from app.runtime.api import NotSimulated


class CommandRefused(Exception):  # noqa: N818
    """The core refused an operator command; `reason` is its own words."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason or "refused by the controller"


class InvalidValue(Exception):  # noqa: N818
    """A value valid for the schema but rejected by the runtime or the core (422)."""

    def __init__(self, loc: tuple[str | int, ...], message: str) -> None:
        super().__init__(message)
        self.loc = loc
        self.message = message


class VersionConflict(Exception):  # noqa: N818
    """PUT /config edited an older version than the current one (409)."""

    def __init__(self, current: int, given: int) -> None:
        super().__init__(f"config version {given} is not the current version {current}")
        self.current = current


class TickTimeout(Exception):  # noqa: N818
    """No tick answered the command in time (503)."""


def _json(status: int, detail: object, **extra: object) -> JSONResponse:
    return JSONResponse(status_code=status, content={"detail": detail, **extra})


def install(app: FastAPI) -> None:
    """Register the exception handlers on ``app``."""

    @app.exception_handler(CommandRefused)
    async def _refused(_: Request, exc: CommandRefused) -> JSONResponse:
        return _json(409, exc.reason)

    @app.exception_handler(LeaseError)
    async def _lease(_: Request, exc: LeaseError) -> JSONResponse:
        holder = exc.holder
        return _json(409, str(exc), lease_holder=holder.name if holder else None)

    @app.exception_handler(NotSimulated)
    async def _not_sim(_: Request, exc: NotSimulated) -> JSONResponse:
        return _json(409, str(exc) or "this rig is not simulated")

    @app.exception_handler(VersionConflict)
    async def _version(_: Request, exc: VersionConflict) -> JSONResponse:
        return _json(409, str(exc), current_version=exc.current)

    @app.exception_handler(InvalidValue)
    async def _invalid(_: Request, exc: InvalidValue) -> JSONResponse:
        return _json(422, [{"loc": ["body", *exc.loc], "msg": exc.message, "type": "value_error"}])

    @app.exception_handler(TickTimeout)
    async def _timeout(_: Request, exc: TickTimeout) -> JSONResponse:
        return _json(503, str(exc) or "the control loop did not answer in time")

    @app.exception_handler(OverflowError)
    async def _overflow(_: Request, exc: OverflowError) -> JSONResponse:
        # an integer parameter too large for the storage below (e.g. SQLite's 64 bits)
        return _json(
            422, [{"loc": ["path"], "msg": f"value out of range: {exc}", "type": "overflow"}]
        )

    @app.exception_handler(RequestValidationError)
    async def _validation(_: Request, exc: RequestValidationError) -> JSONResponse:
        errors = []
        for err in exc.errors():
            item = {k: err[k] for k in ("loc", "msg", "type") if k in err}
            if "input" in err:
                item["input"] = _safe(err["input"])
            errors.append(item)
        return _json(422, errors)

    del _refused, _lease, _not_sim, _version, _invalid, _timeout, _overflow, _validation


def _safe(value: object) -> object:
    """Echo an invalid input back only when it is JSON-safe (NaN/inf become strings)."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {str(k): _safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_safe(v) for v in value]
    if value is None or isinstance(value, bool | int | float | str):
        return value
    return str(value)
