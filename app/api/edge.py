"""The console's edge: what every request passes before a route reads a byte of its body.

One pure ASGI middleware, :class:`EdgeGuard`, outermost in the app:

1. **Host** (HTTP and websockets): the ``Host`` header must be an IP literal, ``localhost``,
   this machine's name (``name`` or ``name.local``) or a configured name, else 400. A DNS
   rebinding attack needs a domain name of the attacker's: an IP literal cannot be one.
2. **Origin**: a websocket from a browser page must come from the console's own origin or a
   configured one (BlueOS, Cockpit), else the handshake is refused (403); the same holds for
   an HTTP request that changes something (not GET/HEAD/OPTIONS) and carries an Origin.
   Clients that send no Origin (scripts, the CLI) are not browsers and pass.
3. **Token before body**: an HTTP request to anything but the public pages (dashboard,
   static files, health, API docs) needs a valid bearer token, checked on the headers: a
   client without one gets 401 before a single byte of its body is read. The route still
   checks the role, the session and the lease.
4. **Body size per route**: a declared ``Content-Length`` above the route's limit is 413 on
   the headers; a chunked body is counted as it arrives and cut off at the limit (413), so
   no route ever parses more than its limit.
5. **Security headers** on every HTTP response: ``X-Content-Type-Options``,
   ``Referrer-Policy: no-referrer`` (tokens can travel in URLs), a Content-Security-Policy
   (strict for the dashboard, ``frame-ancestors`` everywhere) and ``X-Frame-Options`` when
   no other site may frame the console.
"""

from __future__ import annotations

import ipaddress
import json
import socket
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from urllib.parse import urlsplit

from starlette.types import ASGIApp, Message, Receive, Scope, Send

KIB = 1024
# body limits by path prefix, longest prefix first; everything else under /api gets DEFAULT
BODY_LIMITS: tuple[tuple[str, int], ...] = (
    ("/api/v1/missions", 256 * KIB),  # a mission document (steps are bounded by the model)
    ("/api/v1/config", 64 * KIB),  # a complete controller configuration is about 3 kB
)
DEFAULT_BODY_LIMIT = 16 * KIB  # commands, lease, alarms: a few hundred bytes
PUBLIC_PATHS = frozenset(
    {"/", "/api/v1/health", "/register_service", "/docs", "/docs/oauth2-redirect", "/redoc"}
    | {"/openapi.json", "/favicon.ico"}
)
# /viewer/ is authorised by app.api.viewer itself (single-use ticket, then its HMAC cookie):
# the 3D view's frame cannot send a bearer header
PUBLIC_PREFIXES = ("/static/", "/viewer/")
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
DASHBOARD_CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
    "img-src 'self' data: blob:; connect-src 'self'; frame-src 'self'; worker-src 'self' blob:; "
    "object-src 'none'; base-uri 'none'; form-action 'self'"
)


def body_limit(path: str) -> int:
    """The largest body a request to ``path`` may carry, bytes."""
    for prefix, limit in BODY_LIMITS:
        if path == prefix or path.startswith(prefix + "/"):
            return limit
    return DEFAULT_BODY_LIMIT


def is_public(path: str) -> bool:
    """Pages anyone may load without a token (they carry no state of the feeder)."""
    return path in PUBLIC_PATHS or path.startswith(PUBLIC_PREFIXES)


def _default_port(scheme: str) -> int:
    return 443 if scheme in ("https", "wss") else 80


def split_host(host: str) -> tuple[str, int | None] | None:
    """``"name:8000"`` -> ("name", 8000), ``"[::1]"`` -> ("::1", None); None if malformed."""
    host = host.strip().lower()
    if not host:
        return None
    if host.startswith("["):
        end = host.find("]")
        if end < 0:
            return None
        name, rest = host[1:end], host[end + 1 :]
        if rest and not rest.startswith(":"):
            return None
        port_text = rest[1:]
    else:
        name, _, port_text = host.partition(":")
    if port_text:
        if not port_text.isdigit() or not 0 < int(port_text) < 65536:
            return None
        return name, int(port_text)
    return name, None


def _is_ip(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


def _origin_key(origin: str) -> tuple[str, str, int] | None:
    """(scheme, host, port) of an origin, default ports filled in; None if unusable."""
    try:
        parts = urlsplit(origin.strip().lower())
        port = parts.port
    except ValueError:
        return None
    if parts.scheme not in ("http", "https") or not parts.hostname:
        return None
    return parts.scheme, parts.hostname, port or _default_port(parts.scheme)


def machine_names() -> set[str]:
    """This machine's own names (BlueOS: ``blueos`` and ``blueos.local``)."""
    name = socket.gethostname().lower()
    return {name, f"{name}.local"} if name else set()


@dataclass(frozen=True)
class EdgePolicy:
    """What the edge lets through; built once from the settings."""

    allowed_hosts: frozenset[str]
    allowed_origins: frozenset[tuple[str, str, int]]
    frame_ancestors: tuple[str, ...] = ()
    token_ok: Callable[[str | None], bool] = field(default=lambda _t: False)

    @classmethod
    def build(
        cls,
        hosts: Iterable[str],
        origins: Iterable[str],
        frame_ancestors: Iterable[str],
        token_ok: Callable[[str | None], bool],
    ) -> EdgePolicy:
        allowed = {"localhost", *machine_names(), *(h.lower() for h in hosts)}
        keys = {k for k in (_origin_key(o) for o in origins) if k is not None}
        return cls(frozenset(allowed), frozenset(keys), tuple(frame_ancestors), token_ok)

    def host_ok(self, host: str | None) -> bool:
        parsed = split_host(host or "")
        if parsed is None:
            return False
        name = parsed[0]
        return _is_ip(name) or name in self.allowed_hosts

    def origin_ok(self, origin: str, host: str, scheme: str) -> bool:
        key = _origin_key(origin)
        if key is None:
            return False  # "null" (file://, sandboxed frames) and anything malformed
        if key in self.allowed_origins:
            return True
        parsed = split_host(host)
        if parsed is None:
            return False
        own_scheme = "https" if scheme in ("https", "wss") else "http"
        own = (own_scheme, parsed[0], parsed[1] or _default_port(own_scheme))
        return key == own

    def security_headers(self, path: str) -> list[tuple[bytes, bytes]]:
        ancestors = " ".join(("'self'", *self.frame_ancestors))
        csp = f"frame-ancestors {ancestors}"
        if path == "/" or path.startswith("/static/"):
            csp = f"{DASHBOARD_CSP}; {csp}"
        out = [
            (b"x-content-type-options", b"nosniff"),
            (b"referrer-policy", b"no-referrer"),
            (b"content-security-policy", csp.encode("latin-1")),
        ]
        if not self.frame_ancestors:
            out.append((b"x-frame-options", b"SAMEORIGIN"))
        return out


def bearer_token(value: str | None) -> str | None:
    """The token of an ``Authorization: Bearer <token>`` header, else None."""
    if not value:
        return None
    scheme, _, token = value.partition(" ")
    token = token.strip()
    return token if scheme.lower() == "bearer" and token else None


def _headers(scope: Scope) -> dict[str, str]:
    out: dict[str, str] = {}
    for key, value in scope.get("headers", ()):
        name = key.decode("latin-1").lower()
        if name not in out:  # the first of repeated headers; duplicates are not merged
            out[name] = value.decode("latin-1")
    return out


class _BodyTooLargeError(Exception):
    pass


class EdgeGuard:
    """See the module docstring. ``policy`` is a callable so the app can build it lazily."""

    def __init__(self, app: ASGIApp, policy: Callable[[], EdgePolicy]) -> None:
        self.app = app
        self._policy = policy

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        kind = scope["type"]
        if kind not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        policy = self._policy()
        headers = _headers(scope)
        host = headers.get("host")
        path = str(scope.get("path", ""))
        if not policy.host_ok(host):
            await self._refuse(kind, send, policy, path, 400, "unknown Host: not served here")
            return
        origin = headers.get("origin")
        method = str(scope.get("method", "GET")).upper()
        checks_origin = kind == "websocket" or method not in SAFE_METHODS
        if (
            checks_origin
            and origin is not None
            and not policy.origin_ok(origin, host or "", str(scope.get("scheme", "http")))
        ):
            await self._refuse(kind, send, policy, path, 403, "cross-origin request refused")
            return
        if kind == "websocket":  # tokens of websockets: checked by the route (close 4401)
            await self.app(scope, receive, send)
            return
        if not is_public(path) and not policy.token_ok(bearer_token(headers.get("authorization"))):
            await self._refuse(kind, send, policy, path, 401, "authentication required")
            return
        limit = body_limit(path)
        declared = headers.get("content-length")
        if declared is not None:
            if not declared.isdigit():
                await self._refuse(kind, send, policy, path, 400, "bad Content-Length")
                return
            if int(declared) > limit:
                await self._refuse(kind, send, policy, path, 413, _too_large(limit))
                return
        await self._bounded(scope, receive, send, policy, path, limit)

    async def _bounded(
        self, scope: Scope, receive: Receive, send: Send, policy: EdgePolicy, path: str, limit: int
    ) -> None:
        received = 0
        started = False
        too_large = False

        async def counted_receive() -> Message:
            nonlocal received, too_large
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    too_large = True
                    raise _BodyTooLargeError
            return message

        async def guarded_send(message: Message) -> None:
            nonlocal started
            if too_large:
                return  # our 413 answers this request; the route's answer is dropped
            if message["type"] == "http.response.start":
                started = True
                message = dict(message)
                message["headers"] = [*message.get("headers", ()), *policy.security_headers(path)]
            await send(message)

        try:
            await self.app(scope, counted_receive, guarded_send)
        except _BodyTooLargeError:
            pass
        except Exception:
            if not too_large:
                raise
        if too_large and not started:
            await self._refuse("http", send, policy, path, 413, _too_large(limit))

    async def _refuse(
        self, kind: str, send: Send, policy: EdgePolicy, path: str, status: int, detail: str
    ) -> None:
        if kind == "websocket":  # before accept: the server answers the handshake with 403
            await send({"type": "websocket.close", "code": 1008, "reason": detail[:120]})
            return
        body = json.dumps({"detail": detail}).encode()
        headers = [
            (b"content-type", b"application/json"),
            (b"content-length", str(len(body)).encode()),
            (b"connection", b"close"),
            *policy.security_headers(path),
        ]
        if status == 401:
            headers.append((b"www-authenticate", b"Bearer"))
        await send({"type": "http.response.start", "status": status, "headers": headers})
        await send({"type": "http.response.body", "body": body})


def _too_large(limit: int) -> str:
    return f"request body too large: at most {limit} bytes on this route"
