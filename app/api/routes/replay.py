"""Websocket /api/v1/ws/replay/{run_id}: a recorded run played back as dashboard frames (the
replay's logic and its protocol: :mod:`app.recording.replay`; docs/recordings.md)."""

from __future__ import annotations

import asyncio
import contextlib
import json
import sqlite3
import time

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from app.api.deps import ws_accept
from app.recording.replay import (
    CLOSE_NOT_FOUND,
    KEEPALIVE_S,
    BadMessageError,
    ReplayCursor,
    fetch_row,
    load_index,
    parse_op,
    state_from_row,
)
from app.recording.store import RunNotFound, RunStore

router = APIRouter(tags=["recordings"])


async def _close(websocket: WebSocket, code: int, reason: str) -> None:
    with contextlib.suppress(Exception):
        await websocket.close(code=code, reason=reason[:120])


@router.websocket("/ws/replay/{run_id}")
async def replay(websocket: WebSocket, run_id: int) -> None:
    accepted = await ws_accept(websocket)
    if accepted is None:
        return
    console, who = accepted
    store = RunStore(console.settings.data_dir)
    try:
        run, seqs, times = await asyncio.to_thread(load_index, store, run_id)
    except RunNotFound as exc:
        await _close(websocket, CLOSE_NOT_FOUND, str(exc))
        return
    except sqlite3.Error as exc:
        await _close(websocket, CLOSE_NOT_FOUND, f"recordings unreadable: {exc}")
        return
    if not seqs:
        await _close(websocket, CLOSE_NOT_FOUND, f"run {run_id} has no ticks")
        return
    cursor = ReplayCursor(seqs, times, time.monotonic())
    period_s = 1.0 / max(1.0, float(console.settings.ws_rate_hz))
    inbox: asyncio.Queue[str | None] = asyncio.Queue()

    async def receive() -> None:
        while True:
            try:
                msg = await websocket.receive()
            except (WebSocketDisconnect, RuntimeError, KeyError):
                await inbox.put(None)
                return
            if msg.get("type") == "websocket.disconnect":
                await inbox.put(None)
                return
            text = msg.get("text")
            await inbox.put(text if isinstance(text, str) else "\x00binary")

    def meta(clock_s: float) -> dict[str, object]:
        return {
            "replay": True,
            "run_id": run.id,
            "run_t0_s": cursor.t0_s,
            "run_t1_s": cursor.t1_s,
            "position_s": cursor.position_s,
            "speed": cursor.speed,
            "playing": cursor.playing,
            "ended": cursor.ended,
            "clock_s": clock_s,
        }

    async def send(kind: str, clock_s: float, **extra: object) -> int:
        i = cursor.index()
        row = await asyncio.to_thread(fetch_row, store, run_id, seqs[i])
        if row is None:  # deleted meanwhile
            raise RunNotFound(f"run {run_id} was deleted")
        state = state_from_row(row, run)
        frame = {
            "type": kind,
            "seq": state["seq"],
            "ts": state["wall_time_s"],
            "state": state,
            "lease": None,
            **meta(clock_s),
            **extra,
        }
        await websocket.send_text(json.dumps(frame, allow_nan=False, separators=(",", ":")))
        return i

    receiver = asyncio.create_task(receive())
    try:
        now = time.monotonic()
        last_i = await send(
            "snapshot",
            now,
            role=who.role.value,
            session=who.session,
            name=who.name,
            run=run.as_dict(),
        )
        last_sent = now
        next_at = now + period_s
        while True:
            timeout = max(0.0, next_at - time.monotonic())
            try:
                text = await asyncio.wait_for(inbox.get(), timeout)
            except TimeoutError:
                text = ""
            now = time.monotonic()
            changed = False
            if text is None:
                break
            if text:
                try:
                    if text == "\x00binary":
                        raise BadMessageError("binary messages are not understood; send JSON text")
                    op = parse_op(text, cursor.t0_s, cursor.t1_s)
                except BadMessageError as exc:
                    err = {"type": "error", "detail": str(exc), **meta(now)}
                    await websocket.send_text(json.dumps(err, allow_nan=False))
                    continue
                if op.op == "ping":
                    await websocket.send_text('{"type":"pong","replay":true}')
                    continue
                cursor.apply(op, now)
                changed = True
            if not changed and now < next_at:
                continue
            was_playing = cursor.playing
            cursor.advance(now)
            i = cursor.index()
            stale = now - last_sent >= KEEPALIVE_S
            if changed or i != last_i or was_playing != cursor.playing or stale:
                last_i = await send("frame", now)
                last_sent = now
            if not changed:
                next_at = max(next_at + period_s, now + 0.5 * period_s)
    except (WebSocketDisconnect, RuntimeError, ConnectionError):
        pass
    except RunNotFound as exc:
        await _close(websocket, CLOSE_NOT_FOUND, str(exc))
    finally:
        receiver.cancel()
        with contextlib.suppress(BaseException):
            await receiver
        if websocket.client_state.name == "CONNECTED":
            await _close(websocket, 1000, "")
