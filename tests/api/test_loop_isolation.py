"""The console's loop is isolated from the web side (issue 10, "a loop no client can stall"):
a request handler that blocks the web event loop for 1 s (what a large body parsed on it, or
an audit fsync that does not return, would do) does not stop the ticks, whichever isolation
the settings choose. Tick counts with a generous margin (25 asked at 25 Hz, 12 required):
the loop's jitter belongs to benchmarks/loop_under_attack.py."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

import pytest
from fastapi import APIRouter, Request
from fastapi.testclient import TestClient

from app.api.main import create_app
from app.api.settings import Settings
from tests.api.helpers import OP

blocking = APIRouter(prefix="/test")


@blocking.post("/block-event-loop")
async def block_event_loop(request: Request) -> dict[str, Any]:
    runtime = request.app.state.console.runtime
    seq0 = runtime.latest().seq
    time.sleep(1.0)  # synchronous on purpose: nothing else runs on this event loop meanwhile
    return {"ticked": runtime.latest().seq - seq0, "pid": os.getpid()}


@pytest.mark.parametrize("isolation", ["process", "thread"])
def test_the_loop_ticks_while_the_web_event_loop_is_blocked(
    settings_factory: Callable[..., Settings], isolation: str
) -> None:
    settings = settings_factory(loop_isolation=isolation, loop_hz=25.0, record=False)
    with TestClient(create_app(settings, extra_routers=[blocking])) as client:
        r = client.post("/api/v1/test/block-event-loop", headers=OP)
        assert r.status_code == 200, r.text
        assert r.json()["ticked"] >= 12, r.json()
        assert client.get("/api/v1/health").status_code == 200


def test_the_default_console_runs_its_loop_in_another_process(
    settings_factory: Callable[..., Settings],
) -> None:
    settings = settings_factory()
    assert settings.loop_isolation == "process"
    with TestClient(create_app(settings)) as client:
        runtime = client.app.state.console.runtime  # type: ignore[attr-defined]
        pid = runtime.pid
        assert pid is not None and pid != os.getpid()
        os.kill(pid, 0)  # alive while the console runs
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.05)
    else:
        pytest.fail("the loop's process outlived the console")
