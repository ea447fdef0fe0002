"""What the routes depend on: the `Console` (the runtime, who may call and command, the config
store, the missions) and the caller.

Routes get them through `Annotated[..., Depends(...)]` aliases; tests pass settings or a runtime
factory to `create_app`, they never patch modules.
"""

from __future__ import annotations

import asyncio
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

from fastapi import Depends, HTTPException, Request, WebSocket
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from starlette.requests import HTTPConnection

from app.api.auth import (
    AnnouncedEvent,
    AuditLog,
    ControlLease,
    LeaseError,
    Principal,
    Role,
    SessionBook,
    SessionTaken,
    TokenAuthority,
)
from app.api.edge import bearer_token
from app.api.errors import CommandRefused, TickTimeout, VersionConflict
from app.api.frames import FrameCache
from app.api.settings import Settings
from app.fileio import atomic_write_text
from app.missions.runner import MissionRunner
from app.runtime.api import RuntimeAPI
from controller.commands import CommandResult, OperatorCommand, Stop

SESSION_HEADER = "X-Tether-Session"
NAME_HEADER = "X-Tether-Name"
_SESSION_RE = re.compile(r"^[A-Za-z0-9_\-]{1,64}$")
_NAME_RE = re.compile(r"^[\w .@\-]{1,40}$")


class ConfigStore:
    """The controller configuration persisted atomically as JSON with a version number."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.version = 0
        self.lock = asyncio.Lock()

    def load(self) -> tuple[int, dict[str, object] | None]:
        if not self.path.exists():
            return 0, None
        data = json.loads(self.path.read_text(encoding="utf-8"))
        return int(data["version"]), dict(data["config"])

    def save(self, version: int, config: dict[str, object]) -> None:
        """Write-then-rename: a crash leaves either the old or the new file, never half."""
        payload = json.dumps({"version": version, "config": config}, indent=2, allow_nan=False)
        atomic_write_text(self.path, payload + "\n")
        self.version = version

    def check_version(self, given: int) -> None:
        if given != self.version:
            raise VersionConflict(self.version, given)


@dataclass
class Callers:
    """Who is calling: the credentials (the two tokens, the named users) and the sessions
    bound to them (:meth:`principal`)."""

    tokens: TokenAuthority
    sessions: SessionBook = field(default_factory=SessionBook)

    def principal(
        self, token: str | None, session: str | None, name: str | None, client: str
    ) -> Principal:
        """The caller behind ``token``, in ``session`` (bound to its credential on first use;
        a session of another credential is refused with 403)."""
        credential = self.tokens.identify(token)
        if credential is None:
            raise HTTPException(
                401,
                "missing or invalid token" if token else "authentication required",
                headers={"WWW-Authenticate": "Bearer"},
            )
        if session is not None and not _SESSION_RE.match(session):
            raise HTTPException(422, f"{SESSION_HEADER}: 1-64 letters, digits, '-' or '_'")
        if name is not None and not _NAME_RE.match(name):
            raise HTTPException(422, f"{NAME_HEADER}: 1-40 letters, digits, spaces or .@-_")
        # the default session cannot be claimed by a client (':' is not allowed in session ids)
        session = session or f"{credential.id}:default"
        try:
            self.sessions.bind(session, credential.id)
        except SessionTaken as exc:
            raise HTTPException(403, str(exc)) from None
        role = credential.role
        # a named user is who the secret says, whatever name the client declares
        display = credential.person or name or f"{role.value}@{client or 'local'}"
        return Principal(role, session, display, client, credential.id)


@dataclass
class AlarmAcks:
    """The shared acknowledgements of the active alarms (``alarm_key`` -> who), with a version
    that the shared telemetry frames follow."""

    by_key: dict[str, str] = field(default_factory=dict)
    version: int = 0

    def acknowledge(self, key: str, who: Principal) -> None:
        """One alarm acknowledged for everybody (kept bounded: oldest dropped)."""
        self.by_key[key] = who.name
        while len(self.by_key) > 500:
            self.by_key.pop(next(iter(self.by_key)))
        self.version += 1


@dataclass
class Console:
    """What a request handler may touch, built by the lifespan."""

    settings: Settings
    runtime: RuntimeAPI
    callers: Callers
    lease: ControlLease
    audit: AuditLog
    config_store: ConfigStore
    missions: MissionRunner  # the console's one mission runner
    setup_required: str | None = None  # "no hardware configured: ..." (commands refused)
    alarms: AlarmAcks = field(default_factory=AlarmAcks)
    frames: FrameCache = field(default_factory=FrameCache)  # shared by the telemetry sockets

    def feed(self) -> tuple[int, list[AnnouncedEvent]]:
        """What every console announces besides the state: the newest accepted commands (who
        changed what), with its version."""
        return self.audit.version, self.audit.recent()

    async def command(
        self,
        who: Principal,
        action: str,
        body: object,
        command: OperatorCommand,
        take_lease: bool = True,
    ) -> CommandResult:
        """Lease check, submit to the next tick, audit, map a refusal to 409.

        ``take_lease=False`` (the 3D view's buttons): allowed only while nobody holds the
        lease, and the lease stays free."""
        if not isinstance(command, Stop):
            try:
                if take_lease:
                    self.lease.ensure(who)
                elif (holder := self.lease.holder()) is not None:
                    raise LeaseError(f"control lease held by {holder.name}", holder)
            except Exception as exc:
                await self.audit.arecord(who, action, body, False, 409, str(exc))
                raise
        else:
            self.lease.touch(who)
        try:
            result = await self.runtime.submit(command, self.settings.command_timeout_s)
        except TimeoutError:
            await self.audit.arecord(who, action, body, False, 503, "no tick answered in time")
            raise TickTimeout("the control loop did not answer in time") from None
        status = 200 if result.accepted else 409
        await self.audit.arecord(who, action, body, result.accepted, status, result.reason)
        if not result.accepted:
            raise CommandRefused(result.reason)
        return result


def console_of(conn: HTTPConnection) -> Console:
    """The running console (app.state.console: None while it starts or stops)."""
    console: Console | None = conn.app.state.console
    if console is None:
        raise HTTPException(503, "the console is starting or stopping")
    return console


def get_console(request: Request) -> Console:
    return console_of(request)


ConsoleDep = Annotated[Console, Depends(get_console)]


# the bearer scheme in OpenAPI (/docs gets an Authorize button); the check is Callers.principal's
BEARER = HTTPBearer(
    auto_error=False,
    description="An operator token (commands) or a viewer token (read only).",
)
BearerDep = Annotated[HTTPAuthorizationCredentials | None, Depends(BEARER)]


def get_principal(request: Request, console: ConsoleDep, bearer: BearerDep) -> Principal:
    client = request.client.host if request.client else ""
    who = console.callers.principal(
        bearer.credentials if bearer is not None else None,
        request.headers.get(SESSION_HEADER),
        request.headers.get(NAME_HEADER),
        client,
    )
    console.lease.touch(who)
    return who


PrincipalDep = Annotated[Principal, Depends(get_principal)]


def get_operator(request: Request, who: PrincipalDep, console: ConsoleDep) -> Principal:
    if who.role is not Role.OPERATOR:
        console.audit.record(
            who, f"{request.method} {request.url.path}", None, False, 403, "viewer cannot command"
        )
        raise HTTPException(403, "the viewer role cannot command; use an operator token")
    return who


OperatorDep = Annotated[Principal, Depends(get_operator)]


WS_CLOSE_GOING_AWAY = 1001
WS_CLOSE_UNAUTHORIZED = 4401
WS_CLOSE_FORBIDDEN = 4403


async def ws_accept(websocket: WebSocket) -> tuple[Console, Principal] | None:
    """Accept an authenticated websocket caller; otherwise close the socket (1001: the console
    is not running, 4401: bad or missing token) and return None."""
    try:
        console = console_of(websocket)
    except HTTPException:
        await websocket.close(code=WS_CLOSE_GOING_AWAY)
        return None
    await websocket.accept()
    try:
        who = ws_principal(websocket, console)
    except HTTPException as exc:
        code = WS_CLOSE_FORBIDDEN if exc.status_code == 403 else WS_CLOSE_UNAUTHORIZED
        await websocket.close(code=code, reason=str(exc.detail)[:120])
        return None
    return console, who


def ws_principal(websocket: WebSocket, console: Console) -> Principal:
    """Websocket callers: token as a `token` query parameter or an Authorization header."""
    q = websocket.query_params
    token = q.get("token") or bearer_token(websocket.headers.get("authorization"))
    client = websocket.client.host if websocket.client else ""
    return console.callers.principal(token, q.get("session"), q.get("name"), client)
