"""A real uvicorn server of the console app for the kill -9 test:
``python -m tests.recording.kill9_server DATA_DIR PORT LOOP_HZ``.

create_app with the console's default runtime factory (the simulated plant, real time), wrapped
by ``recording_runtime_factory`` and with the recordings router included: exactly the wiring
the integrator adds to app/api/main.py."""

from __future__ import annotations

import sys
from pathlib import Path

import uvicorn

from app.api.main import create_app, default_runtime_factory
from app.api.routes import recordings as recording_routes
from app.api.settings import Settings
from app.recording.wiring import recording_runtime_factory

OPERATOR = "operator-token-kill9-for-tetherctl-tests"
VIEWER = "viewer-token-kill9-for-tetherctl-tests"


def main() -> None:
    data_dir, port, loop_hz = Path(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
    settings = Settings(
        data_dir=data_dir,
        viewer_enabled=False,
        operator_token=OPERATOR,
        viewer_token=VIEWER,
        loop_hz=loop_hz,
        static_dir=data_dir / "no-static",
        port=port,
    )

    app = create_app(settings, runtime_factory=recording_runtime_factory(default_runtime_factory))
    app.include_router(recording_routes.router, prefix="/api/v1")
    uvicorn.run(app, host="127.0.0.1", port=port, workers=1, log_level="warning")


if __name__ == "__main__":
    main()
