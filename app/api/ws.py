"""Websocket /api/v1/ws/telemetry: a full snapshot on connect, then frames at a fixed rate.

Newest value wins: every client has its own conflated subscription to the runtime, so a slow
client gets fewer frames and never delays the loop or the other clients. Frames are encoded
once per tick and shared by all clients. Frames carry the tick's sequence number and its wall
time (`ts`, Unix seconds). Whatever an operator's client sends (the dashboard sends a ping
every second) keeps its own session's control lease alive; a viewer's socket never does.

Flow control (``?ack=1``, used by the dashboard): the client answers every frame with
``{"type":"ack","seq":N}`` and the server keeps at most ``ACK_WINDOW`` frames unacknowledged,
skipping ticks meanwhile, so a slow client reads the newest state instead of a backlog queued
in the socket buffers. Without it, TCP back-pressure alone throttles the client (after the
kernel's and the transport's buffers have filled).
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import json

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from app.api.deps import WS_CLOSE_GOING_AWAY, ws_accept
from app.api.schemas import active_targets, state_dict
from app.runtime.api import SubscriptionClosed

router = APIRouter(tags=["telemetry"])

ACK_WINDOW = 2


MAX_CLIENT_MESSAGE = 200  # bytes: {"type":"ack","seq":N} or {"type":"ping"}


def client_message_type(text: str) -> str | None:
    """The ``type`` of a client message (``"ack"`` or ``"ping"``), None for anything else:
    too long, not JSON, not an object, or another type (ignored, the stream goes on)."""
    if len(text) > MAX_CLIENT_MESSAGE:
        return None
    try:
        msg = json.loads(text)
    except ValueError:
        return None
    kind = msg.get("type") if isinstance(msg, dict) else None
    return kind if kind in ("ack", "ping") else None


@router.websocket("/ws/telemetry")
async def telemetry(websocket: WebSocket) -> None:
    accepted = await ws_accept(websocket)
    if accepted is None:
        return
    console, who = accepted
    runtime = console.runtime
    sub = runtime.subscribe()
    # frames every loop_hz / ws_rate_hz ticks (>= 1: never faster than the loop); the loop's
    # own rate (a hardware rig's configuration may set it), not the setting
    loop_hz = runtime.latest().loop.loop_hz or console.settings.loop_hz
    ticks_per_frame = max(1.0, loop_hz / console.settings.ws_rate_hz)
    cache = console.frames
    flow = websocket.query_params.get("ack") in ("1", "true")
    inflight = 0
    acked = asyncio.Event()

    async def receive() -> None:
        """Until the client goes (a disconnect, or a binary message: ends the stream)."""
        nonlocal inflight
        while True:
            try:
                msg = await websocket.receive_text()
            except (WebSocketDisconnect, KeyError, RuntimeError):
                return
            console.lease.touch(who)
            kind = client_message_type(msg)
            if kind == "ack":
                inflight = max(0, inflight - 1)
                acked.set()
            elif kind == "ping":
                with contextlib.suppress(Exception):
                    await websocket.send_text('{"type":"pong"}')

    receiver = asyncio.create_task(receive())
    try:
        snap = runtime.latest()
        lease = dataclasses.asdict(console.lease.view(who))
        await websocket.send_text(
            json.dumps(
                {
                    "type": "snapshot",
                    "seq": snap.seq,
                    "ts": snap.wall_time_s,
                    "state": state_dict(snap, console.alarms.by_key),
                    "lease": lease,
                    "role": who.role.value,
                    "session": who.session,
                    "session_tag": who.session_tag,
                    "name": who.name,
                    "events": console.feed()[1],
                    "targets": active_targets(snap.status),
                },
                allow_nan=False,
            )
        )
        next_seq = float(snap.seq) + ticks_per_frame
        while not receiver.done():
            while flow and inflight >= ACK_WINDOW and not receiver.done():
                acked.clear()
                waiter = asyncio.ensure_future(acked.wait())
                await asyncio.wait({waiter, receiver}, return_when=asyncio.FIRST_COMPLETED)
                waiter.cancel()
            nxt = asyncio.ensure_future(sub.next())
            done, _ = await asyncio.wait({nxt, receiver}, return_when=asyncio.FIRST_COMPLETED)
            if nxt not in done:
                nxt.cancel()
                break
            snap = nxt.result()
            if snap.seq < next_seq - 1e-9:
                continue  # not due yet at this rate: skip the tick
            await websocket.send_text(
                cache.frame(
                    snap,
                    console.lease,
                    console.alarms.by_key,
                    console.alarms.version,
                    console.feed(),
                )
            )
            inflight += 1
            # phase-locked to the ticks: the next frame ticks_per_frame ticks after this one
            # (fractional steps average out); a client that fell behind resynchronises
            next_seq = max(next_seq + ticks_per_frame, snap.seq + 0.5 * ticks_per_frame)
    except (WebSocketDisconnect, RuntimeError, ConnectionError):
        pass
    except SubscriptionClosed:  # the runtime stopped
        with contextlib.suppress(Exception):
            await websocket.close(code=WS_CLOSE_GOING_AWAY, reason="runtime stopped")
    finally:
        sub.close()
        receiver.cancel()
        with contextlib.suppress(BaseException):
            await receiver
        if websocket.client_state.name == "CONNECTED":  # the client stopped talking: close
            with contextlib.suppress(Exception):
                await websocket.close(code=1000)
