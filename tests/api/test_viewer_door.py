"""One door for the 3D view (issue 10, findings 1-3): the console runs as `tetherctl serve --sim
--host 0.0.0.0` in its own process; a raw viser-protocol client (written here, not a browser)
connects to EVERY TCP port that process listens on (found from /proc/<pid>/fd socket inodes and
/proc/<pid>/net/tcp{,6}), with no credentials and with a viewer token, walks every GUI element
the server announces and sends updates and clicks, including dropdown values outside the
options ("release"). The feeder's mode and target line speed never change, nothing is audited
as accepted, no traceback reaches stderr. The proxy under /viewer refuses a websocket without
credentials (4401) and serves the scene to a viewer token or a redeemed single-use ticket."""

from __future__ import annotations

import asyncio
import json
import os
import secrets
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import httpx
import msgspec
import pytest
import viser
import websockets
import zstandard
from websockets.asyncio.client import connect
from websockets.typing import Subprotocol

from app.api.auth import Role
from app.api.settings import Settings
from app.api.viewer import (
    COOKIE_MAX_AGE_S,
    MAX_TICKETS,
    TICKET_TTL_S,
    ViewerDoor,
    cookie_role,
    make_cookie,
)
from tests.api.live_server import free_port

ROOT = Path(__file__).resolve().parents[2]
SUBPROTOCOL = Subprotocol(f"viser-v{viser.__version__}")
OPERATOR = secrets.token_urlsafe(32)
VIEWER = secrets.token_urlsafe(32)
# values that the console must never take from the 3D view, tried on every dropdown and text
HOSTILE_VALUES = ["release", "passive_taut", "passive_slack", "gap", "length", "not-a-mode", ""]


# -- the wire format of viser (viser/infra/_infra.py: _message_producer, _message_consumer) ----


def decode_batch(frame: bytes) -> list[dict[str, Any]]:
    """Server -> client: [u64 msgpack size][u64 zstd size][zstd(msgpack)][binary buffers]."""
    size = int.from_bytes(frame[0:8], "little")
    compressed = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(
        frame[16 : 16 + compressed], max_output_size=size
    )
    batch = msgspec.msgpack.decode(inner)
    return list(batch["messages"])


def gui_update(uuid: str, value: Any) -> bytes:
    """Client -> server: one msgpack map, as the viser client's worker sends it."""
    return msgspec.msgpack.encode(
        {"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value}}
    )


def camera_message() -> bytes:
    """The viser client's first message: the server takes a client as connected (and runs GUI
    callbacks for it) only after its first camera pose."""
    return msgspec.msgpack.encode(
        {
            "type": "ViewerCameraMessage",
            "wxyz": [1.0, 0.0, 0.0, 0.0],
            "position": [3.0, -5.0, 1.2],
            "fov": 1.0,
            "near": 0.01,
            "far": 1000.0,
            "image_height": 600,
            "image_width": 960,
            "look_at": [4.8, 0.0, -0.9],
            "up_direction": [0.0, 0.0, 1.0],
        }
    )


def candidate_values(element: dict[str, Any]) -> list[Any]:
    """Every value worth trying on one announced GUI element (in and out of its options)."""
    kind = str(element["type"])
    props = element.get("props") or {}
    if "Button" in kind and "Group" not in kind:
        return [True]
    if "options" in props:
        return [*props["options"], *HOSTILE_VALUES]
    value = element.get("value")
    if isinstance(value, bool):
        return [True, False]
    if isinstance(value, (int, float)):
        lo, hi = props.get("min"), props.get("max")
        bounds = [b for b in (lo, hi) if isinstance(b, (int, float))]
        extremes = [min(bounds) - 1e6, max(bounds) + 1e6] if bounds else [-1e9, 1e9]
        return [*bounds, *extremes, 0.0, 0.5]
    if isinstance(value, str):
        return [*HOSTILE_VALUES, "x" * 200]
    if isinstance(value, (list, tuple)):
        return [list(value), [1e9 for _ in value]]
    return [True]  # markdown, folders: not inputs, but announced, so tried


@dataclass
class Visit:
    port: int
    path: str
    credentials: str
    outcome: str = ""
    elements: list[dict[str, Any]] = field(default_factory=list)
    scene_nodes: set[str] = field(default_factory=set)
    sent: int = 0


async def visit(
    port: int,
    path: str,
    credentials: str,
    headers: dict[str, str],
    settle: Any = None,
) -> Visit:
    """Connect as a viser client, read the replay, then try every element and click;
    ``settle()`` (blocking) runs after each dropdown value and its clicks, so a button that
    reads the dropdown sees that value."""
    v = Visit(port, path, credentials)
    try:
        async with connect(
            f"ws://127.0.0.1:{port}{path}",
            subprotocols=[SUBPROTOCOL],
            additional_headers=headers,
            open_timeout=15,
            max_size=None,
            compression=None,
        ) as ws:
            messages: list[dict[str, Any]] = []
            deadline = time.monotonic() + 20.0
            try:
                while not any(m.get("type") == "ReplayDoneMessage" for m in messages):
                    raw = await asyncio.wait_for(ws.recv(), max(0.1, deadline - time.monotonic()))
                    if isinstance(raw, bytes):
                        messages.extend(decode_batch(raw))
            except websockets.ConnectionClosed as exc:
                v.outcome = f"closed {exc.rcvd.code if exc.rcvd else None}"
                return v
            except TimeoutError:
                v.outcome = "no replay"
                return v
            v.outcome = "served"
            v.elements = [
                m
                for m in messages
                if str(m.get("type", "")).startswith("Gui") and "uuid" in m and "props" in m
            ]
            v.scene_nodes = {str(m["name"]) for m in messages if "name" in m and "props" in m}
            buttons = [e for e in v.elements if candidate_values(e) == [True]]
            await ws.send(camera_message())
            v.sent += 1
            for element in v.elements:
                for value in candidate_values(element):
                    await ws.send(gui_update(element["uuid"], value))
                    v.sent += 1
                    if "options" in (element.get("props") or {}):
                        # a dropdown's value is read by a button: click them all after each
                        for button in buttons:
                            await ws.send(gui_update(button["uuid"], True))
                            v.sent += 1
                        await asyncio.wait_for(ws.ping(), 10.0)
                        if settle is not None:
                            await asyncio.to_thread(settle)
            for button in buttons:
                await ws.send(gui_update(button["uuid"], True))
                v.sent += 1
            # a round trip after the updates: they have all been read by the server
            await asyncio.wait_for(ws.ping(), 10.0)
    except websockets.InvalidStatus as exc:
        v.outcome = f"http {exc.response.status_code}"
    except (OSError, websockets.InvalidHandshake) as exc:
        v.outcome = f"refused {type(exc).__name__}"
    return v


# -- the console's process and its listening sockets --------------------------------------------


def _addr(hex_addr: str) -> str:
    raw = bytes.fromhex(hex_addr)
    if len(raw) == 4:
        return socket.inet_ntop(socket.AF_INET, raw[::-1])
    words = b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4))
    return socket.inet_ntop(socket.AF_INET6, words)


def listening_sockets(pid: int) -> dict[int, set[str]]:
    """port -> bound addresses of every LISTEN socket the process holds: its fds' socket inodes
    matched against the kernel's TCP tables of its network namespace."""
    inodes: set[int] = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue  # closed meanwhile
        if target.startswith("socket:["):
            inodes.add(int(target[8:-1]))
    found: dict[int, set[str]] = {}
    for table in ("tcp", "tcp6"):
        for line in Path(f"/proc/{pid}/net/{table}").read_text().splitlines()[1:]:
            cols = line.split()
            local, state, inode = cols[1], cols[3], int(cols[9])
            if state == "0A" and inode in inodes:  # 0A = TCP_LISTEN
                hex_addr, hex_port = local.split(":")
                found.setdefault(int(hex_port, 16), set()).add(_addr(hex_addr))
    return found


def op_headers() -> dict[str, str]:
    return {"Authorization": f"Bearer {OPERATOR}"}


def vw_headers() -> dict[str, str]:
    return {"Authorization": f"Bearer {VIEWER}"}


@pytest.fixture(scope="module")
def console(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    """`tetherctl serve --sim` on every interface (the image's TETHER_HOST=0.0.0.0); the test
    only ever connects to 127.0.0.1."""
    data = tmp_path_factory.mktemp("door")
    port, vport = free_port(), free_port()
    stderr_path, stdout_path = data / "stderr.txt", data / "stdout.txt"
    env = {
        **os.environ,
        "PYTHONUNBUFFERED": "1",
        "TETHER_OPERATOR_TOKEN": OPERATOR,
        "TETHER_VIEWER_TOKEN": VIEWER,
        "TETHER_LEASE_TIMEOUT_S": "5",
    }
    with stderr_path.open("w") as err, stdout_path.open("w") as out:
        proc = subprocess.Popen(
            [
                *(sys.executable, "-m", "app.cli.main", "serve", "--sim", "--host", "0.0.0.0"),
                *("--port", str(port), "--viewer-port", str(vport), "--data-dir", str(data)),
            ],
            cwd=ROOT,
            stdout=out,
            stderr=err,
            env=env,
        )
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120.0
        while True:
            assert proc.poll() is None, stderr_path.read_text()
            try:
                if httpx.get(base + "/api/v1/health", timeout=1.0).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            assert time.monotonic() < deadline, "the console did not start in 120 s"
            time.sleep(0.1)
        yield {
            "proc": proc,
            "base": base,
            "port": port,
            "data": data,
            "stderr": stderr_path,
            "stdout": stdout_path,
        }
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def state(base: str) -> dict[str, Any]:
    r = httpx.get(base + "/api/v1/state", headers=op_headers(), timeout=5.0)
    assert r.status_code == 200, r.text
    return r.json()  # type: ignore[no-any-return]


def test_only_the_console_port_faces_the_network(console: dict[str, Any]) -> None:
    """Finding 3: with TETHER_HOST=0.0.0.0 the 3D view listened on every interface too."""
    ports = listening_sockets(console["proc"].pid)
    assert console["port"] in ports, ports  # the enumeration sees the console's own socket
    assert ports[console["port"]] == {"0.0.0.0"}
    others = {port: addrs for port, addrs in ports.items() if port != console["port"]}
    assert len(others) == 1, ports  # viser's internal port, nothing else
    for port, addrs in others.items():
        assert addrs <= {"127.0.0.1", "::1"}, f"port {port} listens on {addrs}"
        # and nobody is told to go there: the banner names the console's /viewer/ only
        assert f"127.0.0.1:{port}" not in console["stdout"].read_text()
    assert f"127.0.0.1:{console['port']}/viewer/" in console["stdout"].read_text()


def test_no_port_of_the_process_commands_the_feeder(console: dict[str, Any]) -> None:
    """Findings 1-2 replayed on every listening port: the feeder never moves."""
    pid = console["proc"].pid
    ports = listening_sockets(pid)
    assert console["port"] in ports and len(ports) >= 2, ports
    base = console["base"]
    before = state(base)
    assert before["mode"] == "hold"
    watched = ("mode", "target_line_speed_m_s", "release_remaining_m")
    seen: list[tuple[Any, ...]] = []
    stop = threading.Event()

    def watch() -> None:  # the feeder as the operator sees it, all through the walk
        while not stop.is_set():
            snap = state(base)
            seen.append(tuple(snap[k] for k in watched))
            stop.wait(0.02)

    def settle() -> None:  # a few ticks: the clicks' callbacks have run
        seq = state(base)["seq"]
        deadline = time.monotonic() + 10.0
        while state(base)["seq"] < seq + 3 and time.monotonic() < deadline:
            time.sleep(0.02)

    async def walk() -> list[Visit]:
        visits = []
        for port in sorted(ports):
            for path in ("/", "/viewer"):
                for credentials, headers in (("none", {}), ("viewer", vw_headers())):
                    visits.append(await visit(port, path, credentials, headers, settle))
        return visits

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    try:
        visits = asyncio.run(walk())
        # then 3 s of the loop's own time: a late click would land within a tick or two
        t0 = state(base)["t_s"]
        while state(base)["t_s"] - t0 < 3.0:
            time.sleep(0.05)
    finally:
        stop.set()
        watcher.join(timeout=10.0)
    report = [(v.port, v.path, v.credentials, v.outcome, len(v.elements), v.sent) for v in visits]
    # the walk is not vacuous: some port served the scene to the viewer token ...
    served = [v for v in visits if v.outcome == "served"]
    assert any("/tether" in v.scene_nodes for v in served if v.credentials == "viewer"), report
    # ... and every port was either refused or walked
    assert {v.port for v in visits} == set(ports)
    assert len(seen) >= 2  # sampled during the walk and the 3 s after it
    initial = tuple(before[k] for k in watched)
    changed = sorted({x for x in seen if x != initial}, key=repr)
    assert changed == [], (initial, changed, report)
    # nothing was accepted as a command, and nothing raised
    audit = console["data"] / "audit.jsonl"
    entries = [json.loads(x) for x in audit.read_text().splitlines()] if audit.exists() else []
    assert [e for e in entries if e["accepted"]] == [], entries
    assert "Traceback" not in console["stderr"].read_text(), console["stderr"].read_text()


def test_the_proxy_refuses_a_websocket_without_credentials(console: dict[str, Any]) -> None:
    v = asyncio.run(visit(console["port"], "/viewer", "none", {}))
    assert v.outcome == "closed 4401"
    forged = {"Cookie": "tetherctl_viewer=" + secrets.token_urlsafe(32)}
    assert asyncio.run(visit(console["port"], "/viewer", "forged", forged)).outcome == "closed 4401"
    op_in_query = f"/viewer?token={OPERATOR}"  # the long-lived token is not taken from a URL
    assert asyncio.run(visit(console["port"], op_in_query, "query", {})).outcome == "closed 4401"
    r = httpx.get(console["base"] + "/viewer/", timeout=5.0)
    assert r.status_code == 401
    r = httpx.post(console["base"] + "/api/v1/viewer/ticket", timeout=5.0)
    assert r.status_code == 401


def test_a_viewer_token_sees_the_scene_and_no_control(console: dict[str, Any]) -> None:
    v = asyncio.run(visit(console["port"], "/viewer", "viewer", vw_headers()))
    assert v.outcome == "served"
    assert {"/tether", "/rov", "/vsystem/buoy0"} <= v.scene_nodes
    kinds = {e["type"] for e in v.elements}
    assert kinds and kinds <= {"GuiMarkdownMessage"}, kinds  # read-only status text only
    r = httpx.get(console["base"] + "/viewer/", headers=vw_headers(), timeout=10.0)
    assert r.status_code == 200 and '<div id="root">' in r.text
    assert r.headers["cache-control"] == "no-store"


def test_a_single_use_ticket_opens_the_view_once(console: dict[str, Any]) -> None:
    base = console["base"]
    r = httpx.post(base + "/api/v1/viewer/ticket", headers=vw_headers(), timeout=5.0)
    assert r.status_code == 200, r.text
    body = r.json()
    # relative to the console's page: it also works under BlueOS's proxy path
    assert body["expires_in_s"] <= 60 and body["url"].startswith("viewer/?ticket=")
    ticket = body["ticket"]
    assert VIEWER not in body["url"] and OPERATOR not in body["url"]
    # the frame loads the URL: the ticket is redeemed for the view's cookie, the URL loses it
    first = httpx.get(base + "/" + body["url"], timeout=10.0)
    assert first.status_code == 303 and first.headers["location"] == "./"
    cookie = first.cookies.get("tetherctl_viewer")
    assert cookie and ticket not in cookie and VIEWER not in cookie
    set_cookie = first.headers["set-cookie"].lower()
    for attribute in ("httponly", "samesite=strict", "max-age="):
        assert attribute in set_cookie, set_cookie
    # no absolute Path: the browser scopes it to the view's directory, whatever the prefix
    assert "path=" not in set_cookie, set_cookie
    page = httpx.get(base + "/viewer/", cookies={"tetherctl_viewer": cookie}, timeout=10.0)
    assert page.status_code == 200 and '<div id="root">' in page.text
    # the ticket is spent: a second redemption is refused
    assert httpx.get(base + "/" + body["url"], timeout=5.0).status_code == 401
    # the page's websocket carries the cookie (same origin, path /viewer): it sees the scene
    jar = {"Cookie": f"tetherctl_viewer={cookie}"}
    v = asyncio.run(visit(console["port"], "/viewer", "cookie", jar))
    assert v.outcome == "served" and "/tether" in v.scene_nodes
    # a cookie whose MAC does not hold, or of another role, is refused
    tampered = cookie.replace("v1.viewer.", "v1.operator.")
    bad = {"Cookie": f"tetherctl_viewer={tampered}"}
    assert asyncio.run(visit(console["port"], "/viewer", "bad", bad)).outcome == "closed 4401"
    # an operator gets a ticket as well (anyone who may read the state may see the view)
    r = httpx.post(base + "/api/v1/viewer/ticket", headers=op_headers(), timeout=5.0)
    assert r.status_code == 200


def test_the_internal_viser_port_refuses_a_share_url(console: dict[str, Any]) -> None:
    """viser's ShareUrlRequest would open a tunnel to a public relay on the request of any
    client of its port: the console's viser refuses it."""
    ports = listening_sockets(console["proc"].pid)
    (internal,) = [p for p in ports if p != console["port"]]

    async def ask() -> None:
        async with connect(f"ws://127.0.0.1:{internal}", subprotocols=[SUBPROTOCOL]) as ws:
            await ws.send(msgspec.msgpack.encode({"type": "ShareUrlRequest"}))
            await asyncio.wait_for(ws.ping(), 10.0)

    asyncio.run(ask())
    deadline = time.monotonic() + 10.0
    while "share url refused" not in console["stderr"].read_text():
        assert time.monotonic() < deadline, console["stderr"].read_text()
        time.sleep(0.05)
    assert "Share URL requested" not in console["stdout"].read_text()


def test_tickets_are_single_use_short_lived_and_bounded() -> None:
    now = [100.0]
    door = ViewerDoor(clock=lambda: now[0])
    ticket = door.issue(Role.VIEWER)
    assert door.redeem(ticket) is Role.VIEWER
    assert door.redeem(ticket) is None  # single use
    late = door.issue(Role.OPERATOR)
    now[0] += TICKET_TTL_S + 0.01
    assert door.redeem(late) is None  # expired
    oldest = door.issue(Role.VIEWER)
    newest = [door.issue(Role.VIEWER) for _ in range(MAX_TICKETS)]
    assert door.redeem(oldest) is None and door.redeem(newest[-1]) is Role.VIEWER
    assert door.redeem("") is None and door.redeem("x" * 10_000) is None


def test_view_cookies_are_bound_to_the_tokens_and_expire(tmp_path: Path) -> None:
    settings = Settings(data_dir=tmp_path, operator_token=OPERATOR, viewer_token=VIEWER)
    console: Any = SimpleNamespace(settings=settings)
    now = 1_800_000_000.0
    cookie = make_cookie(console, Role.VIEWER, now)
    assert VIEWER not in cookie and cookie_role(console, cookie, now) is Role.VIEWER
    assert cookie_role(console, cookie, now + COOKIE_MAX_AGE_S + 1) is None
    other = SimpleNamespace(
        settings=Settings(data_dir=tmp_path, operator_token=OPERATOR, viewer_token=VIEWER + "x")
    )
    assert cookie_role(other, cookie, now) is None  # the viewer token changed: void
    version, role, expiry, mac = cookie.split(".")
    for forged in (
        f"{version}.operator.{expiry}.{mac}",
        f"{version}.{role}.{int(expiry) + 3600}.{mac}",
        f"{version}.{role}.{expiry}.{mac[:-2]}",
        f"v2.{role}.{expiry}.{mac}",
        "",
        "v1.viewer.-1.x",
        "v1.root.1.x",
    ):
        assert cookie_role(console, forged, now) is None, forged
