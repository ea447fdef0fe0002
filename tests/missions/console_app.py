"""The real console app (create_app) over a recorded runtime, with the recording and mission
routers included as the integrator will (tests only; real time, wheel rig)."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from fastapi import FastAPI

from app.api.main import create_app
from app.api.routes import missions as mission_routes
from app.api.routes import recordings as recording_routes
from app.api.settings import Settings
from app.recording.recorder import recorder_for
from app.recording.wiring import RecordedRuntime
from app.runtime.clock import RealTimeClock
from controller.commands import Mode
from tests.missions.wheel_rig import build

OPERATOR = "operator-token-missions-for-tetherctl-tests"
VIEWER = "viewer-token-missions-for-tetherctl-tests"
OP = {"Authorization": f"Bearer {OPERATOR}", "X-Tether-Session": "op-a", "X-Tether-Name": "alice"}
OP_B = {"Authorization": f"Bearer {OPERATOR}", "X-Tether-Session": "op-b", "X-Tether-Name": "bob"}
VW = {"Authorization": f"Bearer {VIEWER}", "X-Tether-Session": "vw", "X-Tether-Name": "victor"}


def make_app(data_dir: Path) -> FastAPI:
    settings = Settings(
        data_dir=data_dir,
        viewer_enabled=False,
        operator_token=OPERATOR,
        viewer_token=VIEWER,
        lease_timeout_s=30.0,
        command_timeout_s=2.0,
        static_dir=data_dir / "no-static",
    )

    def factory(s: Settings) -> Any:
        runtime, _ = build(mode=Mode.HOLD, clock=RealTimeClock())
        return RecordedRuntime(runtime, recorder_for(runtime, s.data_dir))

    app = create_app(settings, runtime_factory=factory)
    app.include_router(recording_routes.router, prefix="/api/v1")
    app.include_router(mission_routes.router, prefix="/api/v1")
    return app


def poll(predicate: Callable[[], Any], timeout_s: float = 20.0) -> Any:
    deadline = time.monotonic() + timeout_s
    last: Any = None
    while time.monotonic() < deadline:
        last = predicate()
        if last:
            return last
        time.sleep(0.02)
    raise AssertionError(f"not reached within {timeout_s} s (last {last!r})")
