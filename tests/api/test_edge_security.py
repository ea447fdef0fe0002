"""The console's edge tried as an attacker on the same network would (issue 10, findings 4, 5
and 8): no body is read before the token is checked, bodies are bounded per route, the Host
header and the websocket Origin are checked against allow-lists, every response carries the
security headers, tokens are long, and a lease is touched only by its holder's own requests.
"""

from __future__ import annotations

import asyncio
import json
import socket
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
import websockets
from fastapi.testclient import TestClient
from pydantic import ValidationError
from starlette.websockets import WebSocketDisconnect

from app.api.main import create_app
from app.api.settings import Settings
from tests.api.helpers import OP, OPERATOR, VIEWER, VW, auth, make_settings, wait_for
from tests.api.live_server import free_port, live_server


@pytest.fixture
def server(tmp_path: Path) -> Iterator[dict[str, Any]]:
    settings = make_settings(tmp_path / "data", port=free_port())
    with live_server(settings) as base:
        yield {"base": base, "port": settings.port, "data": tmp_path / "data"}


def _raw_request(port: int, head: str, body: bytes = b"", wait_s: float = 3.0) -> str:
    """Send ``head`` (and ``body``) on a raw socket; return what the server answered within
    ``wait_s`` ("" when it answered nothing: it is still waiting for the body)."""
    with socket.create_connection(("127.0.0.1", port), timeout=wait_s) as sock:
        sock.sendall(head.encode("latin-1") + body)
        chunks = []
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline:
            try:
                data = sock.recv(65536)
            except TimeoutError:
                break
            if not data:
                break
            chunks.append(data)
            if b"\r\n\r\n" in b"".join(chunks):
                break
        return b"".join(chunks).decode("latin-1")


def _head(port: int, path: str, length: int, token: str | None = None, extra: str = "") -> str:
    lines = [
        f"PUT {path} HTTP/1.1",
        f"Host: 127.0.0.1:{port}",
        "Content-Type: application/json",
        f"Content-Length: {length}",
    ]
    if token:
        lines.append(f"Authorization: Bearer {token}")
    return "\r\n".join(lines) + "\r\n" + extra + "\r\n"


def test_an_unauthenticated_body_is_refused_before_it_is_read(server: dict[str, Any]) -> None:
    # finding 4: request bodies were parsed before the token was checked. The server must
    # answer 401 on the headers alone, while the announced 5 MB body has not been sent.
    answer = _raw_request(server["port"], _head(server["port"], "/api/v1/mode", 5_000_000))
    assert answer.startswith("HTTP/1.1 401"), answer[:200]


def test_an_oversized_command_body_is_413_on_its_headers(server: dict[str, Any]) -> None:
    answer = _raw_request(
        server["port"], _head(server["port"], "/api/v1/mode", 100_000, token=OPERATOR)
    )
    assert answer.startswith("HTTP/1.1 413"), answer[:200]


def test_a_chunked_body_is_cut_off_at_the_route_limit(server: dict[str, Any]) -> None:
    port = server["port"]
    head = (
        f"PUT /api/v1/mode HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
        f"Content-Type: application/json\r\nAuthorization: Bearer {OPERATOR}\r\n"
        "Transfer-Encoding: chunked\r\n\r\n"
    )
    chunk = b"[" + b"1," * 4000 + b"1]"
    body = b"".join(b"%x\r\n%s\r\n" % (len(chunk), chunk) for _ in range(20))
    answer = _raw_request(port, head, body)
    assert answer.startswith("HTTP/1.1 413"), answer[:200]


def test_a_huge_mission_is_refused_on_its_headers(server: dict[str, Any]) -> None:
    # finding 4: a mission with 1e6 steps stalled the server 2.25 s before its 422
    answer = _raw_request(
        server["port"],
        _head(server["port"], "/api/v1/missions", 60_000_000, token=OPERATOR).replace(
            "PUT", "POST"
        ),
    )
    assert answer.startswith("HTTP/1.1 413"), answer[:200]


def test_bodies_within_the_limits_still_work(server: dict[str, Any]) -> None:
    base = server["base"]
    r = httpx.put(base + "/api/v1/mode", json={"mode": "hold"}, headers=OP, timeout=5.0)
    assert r.status_code == 200, r.text


@pytest.mark.parametrize("host", ["evil.example", "evil.example:8000", "tetherctl.attacker.net"])
def test_an_unknown_host_name_is_refused(server: dict[str, Any], host: str) -> None:
    # finding 8 (DNS rebinding): any Host header was accepted
    r = httpx.get(server["base"] + "/api/v1/health", headers={"Host": host}, timeout=5.0)
    assert r.status_code == 400, r.text
    r = httpx.get(server["base"] + "/api/v1/state", headers={**VW, "Host": host}, timeout=5.0)
    assert r.status_code == 400


@pytest.mark.parametrize("host", ["127.0.0.1", "localhost:8000", "192.168.2.2:8000", "[::1]"])
def test_ip_literals_and_loopback_names_are_accepted(server: dict[str, Any], host: str) -> None:
    r = httpx.get(server["base"] + "/api/v1/health", headers={"Host": host}, timeout=5.0)
    assert r.status_code == 200, r.text


def test_configured_host_names_are_accepted(tmp_path: Path) -> None:
    settings = make_settings(tmp_path, allowed_hosts=["blueos.local"])
    with TestClient(create_app(settings), base_url="http://blueos.local") as client:
        assert client.get("/api/v1/health").status_code == 200
    with TestClient(create_app(settings), base_url="http://blueos.example") as client:
        assert client.get("/api/v1/health").status_code == 400


async def _ws_open(url: str, origin: str | None) -> str:
    headers = {} if origin is None else {"Origin": origin}
    try:
        async with websockets.connect(url, additional_headers=headers, open_timeout=5) as ws:
            msg = json.loads(await asyncio.wait_for(ws.recv(), 5.0))
            return str(msg["type"])
    except websockets.exceptions.InvalidStatus as exc:
        return f"refused {exc.response.status_code}"


@pytest.mark.parametrize(
    ("origin", "expected"),
    [
        (None, "snapshot"),  # scripts and the CLI send no Origin
        ("SELF", "snapshot"),  # the console's own page
        ("http://evil.example", "refused 403"),
        ("null", "refused 403"),  # a page opened from file://
        ("http://127.0.0.1:1", "refused 403"),  # another port is another origin
    ],
)
def test_websockets_check_the_origin(
    server: dict[str, Any], origin: str | None, expected: str
) -> None:
    # finding 3: a page from any origin (file:// included) could open the websockets
    base = server["base"]
    if origin == "SELF":
        origin = base
    url = base.replace("http", "ws") + f"/api/v1/ws/telemetry?token={VIEWER}"
    assert asyncio.run(_ws_open(url, origin)) == expected


def test_configured_origins_may_open_websockets(tmp_path: Path) -> None:
    settings = make_settings(
        tmp_path / "data", port=free_port(), allowed_origins=["http://blueos.local"]
    )
    with live_server(settings) as base:
        url = base.replace("http", "ws") + f"/api/v1/ws/telemetry?token={VIEWER}"
        assert asyncio.run(_ws_open(url, "http://blueos.local")) == "snapshot"
        assert asyncio.run(_ws_open(url, "http://blueos.local:81")) == "refused 403"


def test_a_cross_origin_command_is_refused(server: dict[str, Any]) -> None:
    # even with the token (stolen, or typed into a hostile page): a browser request from
    # another origin that changes something is refused before it reaches a route
    headers = {**OP, "Origin": "http://evil.example"}
    r = httpx.put(server["base"] + "/api/v1/mode", json={"mode": "gap"}, headers=headers)
    assert r.status_code == 403, r.text


def test_security_headers_on_every_response(client: TestClient) -> None:
    # finding 8: no X-Frame-Options / CSP
    for path in ("/", "/api/v1/health", "/static/js/app.js", "/api/v1/state"):
        r = client.get(path, headers=VW)
        assert r.headers["x-content-type-options"] == "nosniff", path
        assert r.headers["referrer-policy"] == "no-referrer", path
        assert "frame-ancestors 'self'" in r.headers["content-security-policy"], path
        assert r.headers["x-frame-options"] == "SAMEORIGIN", path
    page = client.get("/").headers["content-security-policy"]
    assert "default-src 'self'" in page and "object-src 'none'" in page


def test_frame_ancestors_are_configurable_for_blueos_and_cockpit(
    settings_factory: Callable[..., Settings],
) -> None:
    settings = settings_factory(frame_ancestors=["http://blueos.local", "http://192.168.2.2"])
    with TestClient(create_app(settings)) as client:
        r = client.get("/")
    csp = r.headers["content-security-policy"]
    assert "frame-ancestors 'self' http://blueos.local http://192.168.2.2" in csp
    assert "x-frame-options" not in r.headers  # it cannot express an allow-list


@pytest.mark.parametrize("bad", ["x" * 31, "short", "12345678"])
def test_tokens_have_at_least_128_bits(bad: str) -> None:
    # finding 8: settings accepted 8-character tokens
    with pytest.raises(ValidationError, match="at least 32 characters"):
        Settings(operator_token=bad)
    with pytest.raises(ValidationError, match="at least 32 characters"):
        Settings(viewer_token=bad)


def test_generated_tokens_have_256_bits() -> None:
    s = Settings().with_tokens()
    assert s.operator_token is not None and s.viewer_token is not None
    assert len(s.operator_token.get_secret_value()) >= 43
    assert len(s.viewer_token.get_secret_value()) >= 43


def test_a_viewer_polling_with_the_holders_session_does_not_keep_the_lease(
    settings_factory: Callable[..., Settings],
) -> None:
    # finding 5: a viewer polling /state with the operator's X-Tether-Session kept a silent
    # operator's lease alive, so the silent-lease hold never fired
    with TestClient(create_app(settings_factory(lease_timeout_s=0.5))) as client:
        assert client.put("/api/v1/mode", json={"mode": "length"}, headers=OP).status_code == 200
        spoof = auth(VIEWER, "op-a", "victor")
        t0 = time.monotonic()
        while time.monotonic() - t0 < 1.5:
            assert client.get("/api/v1/state", headers=spoof).status_code in (200, 403)
            time.sleep(0.05)
        lease = client.get("/api/v1/lease", headers=VW).json()
        assert lease["holder_name"] is None
        wait_for(lambda: client.get("/api/v1/state", headers=VW).json()["mode"] == "hold")


def test_a_viewer_websocket_with_the_holders_session_does_not_keep_the_lease(
    settings_factory: Callable[..., Settings],
) -> None:
    with TestClient(create_app(settings_factory(lease_timeout_s=0.5))) as client:
        assert client.put("/api/v1/mode", json={"mode": "length"}, headers=OP).status_code == 200
        url = f"/api/v1/ws/telemetry?token={VIEWER}&session=op-a"

        def holder() -> Any:
            return client.get("/api/v1/lease", headers=VW).json()["holder_name"]

        try:
            with client.websocket_connect(url) as ws:
                ws.receive_json()
                t0 = time.monotonic()
                while time.monotonic() - t0 < 1.5:
                    ws.send_text('{"type":"ping"}')
                    ws.receive_json()
                assert holder() is None  # while the viewer's socket is alive and pinging
        except WebSocketDisconnect as exc:  # refusing the borrowed session outright is as good
            assert exc.code == 4403
            wait_for(lambda: holder() is None)


def test_a_session_is_bound_to_the_role_that_created_it(client: TestClient) -> None:
    assert client.put("/api/v1/mode", json={"mode": "hold"}, headers=OP).status_code == 200
    r = client.get("/api/v1/state", headers=auth(VIEWER, "op-a"))
    assert r.status_code == 403 and "session" in r.json()["detail"]
    assert client.get("/api/v1/state", headers=OP).status_code == 200


def test_nobody_learns_the_holders_session_id(client: TestClient) -> None:
    # finding 5: the holder's session id was in every lease view and telemetry frame, so
    # anyone could present it as their own
    assert client.put("/api/v1/mode", json={"mode": "hold"}, headers=OP).status_code == 200
    lease = client.get("/api/v1/lease", headers=VW).json()
    assert lease["holder_name"] == "alice" and "op-a" not in json.dumps(lease)
    mine = client.get("/api/v1/lease", headers=OP).json()
    assert mine["you_hold_it"] is True and mine["holder_tag"] == lease["holder_tag"]
    assert client.get("/api/v1/whoami", headers=OP).json()["session_tag"] == lease["holder_tag"]
    with client.websocket_connect(f"/api/v1/ws/telemetry?token={VIEWER}&session=v9") as ws:
        texts = [json.dumps(ws.receive_json()) for _ in range(3)]
    assert all("op-a" not in t for t in texts)


def test_a_takeover_needs_force_and_is_audited(client: TestClient) -> None:
    op_b = auth(OPERATOR, "op-b", "bob")
    assert client.post("/api/v1/lease", json={}, headers=OP).status_code == 200
    assert client.post("/api/v1/lease", json={}, headers=op_b).status_code == 409
    assert client.put("/api/v1/mode", json={"mode": "hold"}, headers=op_b).status_code == 409
    assert client.post("/api/v1/lease", json={"force": True}, headers=op_b).status_code == 200
    audit = client.get("/api/v1/audit", headers=op_b).json()
    take = [e for e in audit if e["action"] == "lease.take" and e["accepted"]][-1]
    assert take["name"] == "bob" and "alice" in take["reason"]
