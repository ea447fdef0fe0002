"""Telemetry websocket over the real simulated runtime: snapshot on connect, frames with seq and
timestamp at the configured rate, token as a query parameter, a slow client that neither
delays the other clients nor the loop and that gets the newest frames, not a backlog."""

from __future__ import annotations

import asyncio
import itertools
import json
import socket
import time
from collections.abc import Callable
from typing import Any

import httpx
import pytest
import websockets
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from app.api.main import create_app
from app.api.settings import Settings
from app.api.ws import ACK_WINDOW, client_message_type
from tests.api.helpers import OPERATOR, VIEWER, VW
from tests.api.live_server import free_port, live_server


def test_snapshot_on_connect_then_frames_with_seq_and_time(client: TestClient) -> None:
    with client.websocket_connect(f"/api/v1/ws/telemetry?token={VIEWER}&session=v1") as ws:
        first = ws.receive_json()
        assert first["type"] == "snapshot" and first["role"] == "viewer"
        assert first["state"]["plant_kind"] == "sim" and "lease" in first
        frames = [ws.receive_json() for _ in range(10)]
    assert all(f["type"] == "frame" for f in frames)
    seqs = [f["seq"] for f in frames]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs) and seqs[0] > first["seq"] - 1
    stamps = [f["ts"] for f in frames]
    assert stamps == sorted(stamps) and abs(stamps[-1] - time.time()) < 5.0
    assert all(f["state"]["seq"] == f["seq"] for f in frames)


def test_bad_or_missing_token_closes_with_4401(client: TestClient) -> None:
    for query in ("", "?token=nope-nope-nope"):
        with client.websocket_connect(f"/api/v1/ws/telemetry{query}") as ws:
            with pytest.raises(WebSocketDisconnect) as err:
                ws.receive_json()
            assert err.value.code == 4401


def test_authorization_header_works_too(client: TestClient) -> None:
    headers = {"Authorization": f"Bearer {OPERATOR}"}
    with client.websocket_connect("/api/v1/ws/telemetry", headers=headers) as ws:
        assert ws.receive_json()["role"] == "operator"


def test_configured_rate_is_honoured(settings_factory: Callable[..., Settings]) -> None:
    # 10 Hz frames from a 25 Hz loop: about 15 frames in 1.5 s, never one per tick (37)
    app = create_app(settings_factory(ws_rate_hz=10.0))
    with (
        TestClient(app) as client,
        client.websocket_connect(f"/api/v1/ws/telemetry?token={VIEWER}") as ws,
    ):
        ws.receive_json()
        ws.receive_json()
        t0 = time.monotonic()
        seqs = []
        while time.monotonic() - t0 < 1.5:
            seqs.append(ws.receive_json()["seq"])
    assert 9 <= len(seqs) <= 20, len(seqs)
    gaps = [b - a for a, b in itertools.pairwise(seqs)]
    assert sum(gaps) / len(gaps) > 2.0  # ticks are skipped between frames (25 / 10 = 2.5)


def test_a_lease_holder_websocket_keeps_the_lease(
    settings_factory: Callable[..., Settings],
) -> None:
    with TestClient(create_app(settings_factory(lease_timeout_s=0.5))) as client:
        headers = {"Authorization": f"Bearer {OPERATOR}", "X-Tether-Session": "held"}
        assert client.put("/api/v1/mode", json={"mode": "gap"}, headers=headers).status_code == 200
        with client.websocket_connect(f"/api/v1/ws/telemetry?token={OPERATOR}&session=held") as ws:
            ws.receive_json()
            t0 = time.monotonic()
            while time.monotonic() - t0 < 1.0:  # pings every ~0.1 s, as the dashboard does
                ws.send_text('{"type":"ping"}')
                ws.receive_json()
            holder = client.get("/api/v1/lease", headers=VW).json()["holder_tag"]
            mine = client.get("/api/v1/whoami", headers=headers).json()["session_tag"]
        assert holder == mine


async def _count_frames(url: str, seconds: float) -> list[int]:
    seqs: list[int] = []
    async with websockets.connect(url, max_size=2**22) as ws:
        json.loads(await ws.recv())  # the snapshot
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            msg = json.loads(await asyncio.wait_for(ws.recv(), 2.0))
            seqs.append(msg["seq"])
    return seqs


async def _slow_client(url: str, seconds: float, stall_s: float) -> dict[str, Any]:
    """Reads (and acknowledges) one frame per ``stall_s``: with ``ack=1`` flow control the
    frames it reads are the newest ones, not a backlog, and it gets far fewer than the ticks."""
    got: list[int] = []
    ages: list[float] = []
    async with websockets.connect(url + "&ack=1", max_size=2**22) as ws:
        json.loads(await ws.recv())
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            await asyncio.sleep(stall_s)
            frame = json.loads(await asyncio.wait_for(ws.recv(), 5.0))
            got.append(frame["seq"])
            ages.append(time.time() - frame["ts"])
            await ws.send(json.dumps({"type": "ack", "seq": got[-1]}))
    return {"seqs": got, "ages": ages}


async def _stalled_client(url: str, seconds: float) -> None:
    """Connects with a tiny receive buffer and never reads (no flow control at all)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    host, port = url.split("//")[1].split("/")[0].split(":")
    sock.connect((host, int(port)))
    async with websockets.connect(url, sock=sock, max_size=2**22, max_queue=1, close_timeout=0.5):
        await asyncio.sleep(seconds)


def test_a_slow_client_does_not_slow_the_others_or_the_loop(tmp_path: Any) -> None:
    settings = Settings(
        port=free_port(),
        data_dir=tmp_path,
        viewer_enabled=False,
        operator_token=OPERATOR,
        viewer_token=VIEWER,
    )
    with live_server(settings) as base:
        url = base.replace("http", "ws") + f"/api/v1/ws/telemetry?token={VIEWER}"
        state = httpx.get(base + "/api/v1/state", headers={"Authorization": f"Bearer {VIEWER}"})
        seq0, t0 = state.json()["seq"], time.monotonic()

        async def scenario() -> tuple[list[list[int]], dict[str, Any]]:
            slow = asyncio.create_task(_slow_client(url, 2.0, 0.4))
            stalled = asyncio.create_task(_stalled_client(url, 2.5))
            fast = await asyncio.gather(*[_count_frames(url, 2.0) for _ in range(3)])
            await stalled
            return list(fast), await slow

        fast, slow = asyncio.run(scenario())
        after = httpx.get(base + "/api/v1/state", headers={"Authorization": f"Bearer {VIEWER}"})
        latest_seq = after.json()["seq"]
        elapsed_s = time.monotonic() - t0
    for seqs in fast:  # 25 Hz for 2 s = 50 frames; allow start-up and scheduling slack
        assert len(seqs) >= 40, len(seqs)
        assert len(set(seqs)) == len(seqs)
    # the loop kept publishing (jitter figures belong to benchmarks/ws_latency.py)
    assert latest_seq - seq0 >= 0.8 * 25 * elapsed_s
    s = slow["seqs"]
    assert len(s) <= 7  # it read one frame per 0.4 s stall ...
    # ... and its frames skip ticks (about 10 per 0.4 s): newest wins, no backlog
    gaps = [b - a for a, b in itertools.pairwise(s)]
    assert min(gaps[ACK_WINDOW - 1 :]) >= 8, s  # the first frames fill the window
    # a backlog would age by about 0.36 s per read (1.8 s at the end); newest-wins stays
    # within one stall of the present
    assert max(slow["ages"]) < 1.0, slow["ages"]


def test_a_binary_message_ends_that_stream_only(client: TestClient) -> None:
    with client.websocket_connect(f"/api/v1/ws/telemetry?token={VIEWER}") as ws:
        ws.receive_json()
        ws.send_bytes(b"\x00\x01")
        with pytest.raises(WebSocketDisconnect):
            for _ in range(200):
                ws.receive_json()
    with client.websocket_connect(f"/api/v1/ws/telemetry?token={VIEWER}") as ws:
        assert ws.receive_json()["type"] == "snapshot"


@pytest.mark.parametrize(
    ("text", "kind"),
    [
        ('{"type":"ack","seq":3}', "ack"),
        ('{"type": "ping"}', "ping"),
        ('{"type":"pingpong"}', None),  # sniffing '"ping"' in the text took this for a ping
        ('{"note":"not an \\"ack\\""}', None),  # ... and this for an ack
        ("[1, 2]", None),
        ("not json", None),
        ('{"type":"ack","pad":"' + "x" * 300 + '"}', None),
    ],
)
def test_client_messages_are_parsed_not_sniffed(text: str, kind: str | None) -> None:
    assert client_message_type(text) == kind
