"""The one door to the 3D view: the console proxies viser's page and websocket under /viewer,
behind the console's own tokens.

viser listens on 127.0.0.1 at an internal port and its panel has no input (`app.scene3d`); a
browser never talks to it directly. The dashboard asks ``POST /api/v1/viewer/ticket`` (bearer
token, viewer or operator) for a single-use ticket that lives ``TICKET_TTL_S`` and loads
``/viewer/?ticket=...`` in its frame. Redeeming the ticket sets a cookie (HttpOnly,
SameSite=Strict, Path=/viewer) and redirects to ``/viewer/``; the page's websocket (viser's
client connects back to the page's own URL, ``ws://<host>/viewer``) carries that cookie. The
long-lived bearer token is never in a frame's URL, the browser history or an access log.
Scripts may send ``Authorization: Bearer <token>`` instead.

The cookie is ``v1.<role>.<expiry>.<HMAC-SHA256 keyed by that role's token>``: no server state,
still valid after a console restart with the same tokens, void when the tokens change.

The relay is one way: viser's frames go to the browser; nothing the browser sends reaches
viser (a read-only view needs no input, and viser runs GUI callbacks only for clients that
sent a camera pose, which the relay never forwards).
"""

from __future__ import annotations

import asyncio
import base64
import contextlib
import hashlib
import hmac
import re
import secrets
import threading
import time
import urllib.error
import urllib.request
from collections import OrderedDict
from collections.abc import Callable
from typing import Protocol

import websockets
from fastapi import APIRouter, HTTPException, Request, Response, WebSocket
from fastapi.responses import RedirectResponse
from pydantic import BaseModel, Field
from starlette.requests import HTTPConnection
from websockets.asyncio.client import ClientConnection, connect
from websockets.typing import Subprotocol

from app.api.auth import Role
from app.api.deps import (
    WS_CLOSE_GOING_AWAY,
    WS_CLOSE_UNAUTHORIZED,
    Console,
    PrincipalDep,
    console_of,
)

router = APIRouter(tags=["3D view"])

COOKIE = "tetherctl_viewer"
COOKIE_MAX_AGE_S = 12 * 3600
TICKET_TTL_S = 30.0
MAX_TICKETS = 64  # outstanding; the oldest is dropped beyond
MAX_VIEWERS = 16  # proxied websockets at once
UPSTREAM_HOST = "127.0.0.1"
_SAFE_PATH = re.compile(r"^(?:[A-Za-z0-9_][A-Za-z0-9._-]*(?:/[A-Za-z0-9_][A-Za-z0-9._-]*)*)?$")
_NO_PROXY = urllib.request.build_opener(urllib.request.ProxyHandler({}))


class ViewerDoor:
    """The proxy's state: single-use tickets (random 256-bit, ``TICKET_TTL_S`` to live) and
    the number of proxied websockets open."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self._clock = clock
        self._lock = threading.Lock()
        self._tickets: OrderedDict[str, tuple[Role, float]] = OrderedDict()
        self.open_views = 0

    def issue(self, role: Role) -> str:
        ticket = secrets.token_urlsafe(32)
        with self._lock:
            self._tickets[ticket] = (role, self._clock() + TICKET_TTL_S)
            while len(self._tickets) > MAX_TICKETS:
                self._tickets.popitem(last=False)
        return ticket

    def redeem(self, ticket: str) -> Role | None:
        """The ticket's role, once; None when unknown, used or expired."""
        with self._lock:
            entry = self._tickets.pop(ticket, None)
        if entry is None or self._clock() > entry[1]:
            return None
        return entry[0]


def _cookie_mac(token: str, role: Role, expiry_s: int) -> str:
    msg = f"tetherctl-viewer/v1/{role.value}/{expiry_s}".encode()
    digest = hmac.new(token.encode(), msg, hashlib.sha256).digest()
    return base64.urlsafe_b64encode(digest).decode().rstrip("=")


def _token_of(console: Console, role: Role) -> str:
    secret = (
        console.settings.operator_token if role is Role.OPERATOR else console.settings.viewer_token
    )
    if secret is None:  # create_app always sets both
        raise RuntimeError("console tokens are not set")
    return secret.get_secret_value()


def make_cookie(console: Console, role: Role, now_s: float) -> str:
    expiry = int(now_s) + COOKIE_MAX_AGE_S
    return f"v1.{role.value}.{expiry}.{_cookie_mac(_token_of(console, role), role, expiry)}"


def cookie_role(console: Console, value: str | None, now_s: float) -> Role | None:
    """The role a view cookie was issued to, if its MAC holds and it has not expired."""
    if not value or len(value) > 200:
        return None
    parts = value.split(".")
    if len(parts) != 4 or parts[0] != "v1" or not parts[2].isdigit():
        return None
    try:
        role = Role(parts[1])
    except ValueError:
        return None
    expiry = int(parts[2])
    good = _cookie_mac(_token_of(console, role), role, expiry)
    if not hmac.compare_digest(good.encode(), parts[3].encode()) or expiry < now_s:
        return None
    return role


def _bearer_role(conn: HTTPConnection, console: Console) -> Role | None:
    scheme, _, token = (conn.headers.get("authorization") or "").partition(" ")
    return console.callers.tokens.role_of(token.strip()) if scheme.lower() == "bearer" else None


def caller_role(conn: HTTPConnection, console: Console) -> Role | None:
    """Viewer or operator, from a bearer header or the view's cookie (never a URL token)."""
    return _bearer_role(conn, console) or cookie_role(
        console, conn.cookies.get(COOKIE), time.time()
    )


class Scene(Protocol):
    """The 3D view's server as the proxy sees it (``app.scene3d.SceneView``)."""

    @property
    def port(self) -> int:
        """Its internal port on the loopback."""
        ...


def _running(conn: HTTPConnection) -> tuple[Console, Scene]:
    console = console_of(conn)
    scene: Scene | None = conn.app.state.scene
    if scene is None:
        raise HTTPException(404, "the 3D view is disabled")
    return console, scene


class ViewerTicketOut(BaseModel):
    ticket: str = Field(description="Single use; redeemed by GET /viewer/?ticket=...")
    expires_in_s: float = Field(description="Seconds the ticket stays redeemable.")
    url: str = Field(description="Load this in a frame: it redeems the ticket and shows the view.")


@router.post(
    "/api/v1/viewer/ticket",
    response_model=ViewerTicketOut,
    summary="A short-lived, single-use ticket that opens the 3D view (viewer or operator)",
)
def viewer_ticket(request: Request, who: PrincipalDep) -> ViewerTicketOut:
    console, _ = _running(request)
    ticket = request.app.state.viewer_door.issue(who.role)
    base = console.settings.resolved_viewer_url()
    return ViewerTicketOut(
        ticket=ticket,
        expires_in_s=TICKET_TTL_S,
        url=base + ("&" if "?" in base else "?") + "ticket=" + ticket,
    )


def _fetch(url: str, gzip: bool) -> tuple[int, bytes, str, str]:
    """GET from viser's own HTTP server (loopback; never through an environment proxy)."""
    req = urllib.request.Request(url, headers={"Accept-Encoding": "gzip" if gzip else "identity"})
    try:
        with _NO_PROXY.open(req, timeout=10.0) as r:
            return (
                int(r.status),
                r.read(),
                r.headers.get("Content-Type", "application/octet-stream"),
                r.headers.get("Content-Encoding", "identity"),
            )
    except urllib.error.HTTPError as exc:
        return int(exc.code), b"not found", "text/plain", "identity"


@router.get("/viewer/{path:path}", include_in_schema=False)
async def viewer_page(request: Request, path: str) -> Response:
    """viser's client (one HTML file), for a ticket, the view's cookie or a bearer token."""
    console, scene = _running(request)
    ticket = request.query_params.get("ticket")
    if ticket is not None:
        role = request.app.state.viewer_door.redeem(ticket)
        if role is None:
            raise HTTPException(401, "3D view: ticket unknown, used or expired")
        # the cookie opens the page and its websocket; the URL loses the spent ticket
        # (relative: under BlueOS's proxy the browser's path has a prefix this server never sees)
        redirect = RedirectResponse("./" + request.url.path.rsplit("/", 1)[-1], status_code=303)
        redirect.set_cookie(
            COOKIE,
            make_cookie(console, role, time.time()),
            max_age=COOKIE_MAX_AGE_S,
            path=None,  # the browser's default: the view's directory (.../viewer), prefix included
            httponly=True,
            samesite="strict",
            secure=request.url.scheme == "https",
        )
        redirect.headers["Cache-Control"] = "no-store"
        redirect.headers["Referrer-Policy"] = "no-referrer"
        return redirect
    if caller_role(request, console) is None:
        raise HTTPException(
            401, "3D view: a viewer or operator token is required", {"WWW-Authenticate": "Bearer"}
        )
    if not _SAFE_PATH.match(path):
        raise HTTPException(404, "not found")
    gzip = "gzip" in request.headers.get("accept-encoding", "")
    url = f"http://{UPSTREAM_HOST}:{scene.port}/{path}"
    status, body, media_type, encoding = await asyncio.to_thread(_fetch, url, gzip)
    headers = {
        "Cache-Control": "no-store",
        "X-Content-Type-Options": "nosniff",
        "Referrer-Policy": "no-referrer",
    }
    if encoding != "identity":
        headers["Content-Encoding"] = encoding
    return Response(body, status_code=status, media_type=media_type, headers=headers)


@router.websocket("/viewer")
@router.websocket("/viewer/")
async def viewer_socket(websocket: WebSocket) -> None:
    """viser's websocket, relayed one way (viser -> browser), for a viewer or an operator."""
    offered = [p for p in websocket.scope.get("subprotocols", []) if p.startswith("viser-v")]
    sub = offered[0] if offered else None
    await websocket.accept(subprotocol=sub)
    try:
        console, scene = _running(websocket)
    except HTTPException as exc:
        await websocket.close(code=WS_CLOSE_GOING_AWAY, reason=str(exc.detail))
        return
    if caller_role(websocket, console) is None:
        reason = "a viewer or operator token (header) or the view's cookie is required"
        await websocket.close(code=WS_CLOSE_UNAUTHORIZED, reason=reason)
        return
    if sub is None:
        await websocket.close(code=1002, reason="a viser client (subprotocol viser-v...) only")
        return
    door: ViewerDoor = websocket.app.state.viewer_door
    if door.open_views >= MAX_VIEWERS:
        await websocket.close(code=1013, reason="too many 3D views open")
        return
    door.open_views += 1  # one event loop: no lock needed
    try:
        try:
            upstream = await connect(
                f"ws://{UPSTREAM_HOST}:{scene.port}/",
                subprotocols=[Subprotocol(sub)],
                compression=None,
                max_size=None,
                open_timeout=5.0,
                proxy=None,
            )
        except (OSError, TimeoutError, websockets.InvalidHandshake):
            await websocket.close(code=1011, reason="the 3D view is not answering")
            return
        await _relay(websocket, upstream)
    finally:
        door.open_views -= 1


async def _relay(websocket: WebSocket, upstream: ClientConnection) -> None:
    async def from_browser() -> None:
        """Read and drop: the view takes no input."""
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                return

    async def from_viser() -> None:
        with contextlib.suppress(websockets.ConnectionClosed):
            async for data in upstream:
                if isinstance(data, bytes):
                    await websocket.send_bytes(data)
                else:
                    await websocket.send_text(data)

    tasks = [asyncio.create_task(from_browser()), asyncio.create_task(from_viser())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for task in tasks:
            task.cancel()
        for task in tasks:
            with contextlib.suppress(BaseException):
                await task
        await upstream.close()
        code = upstream.close_code
        if code in (None, 1005, 1006):  # not sendable in a close frame
            code = 1001
        with contextlib.suppress(Exception):
            await websocket.close(code=code, reason=(upstream.close_reason or "")[:120])
