"""One logging configuration (issue 11): timestamps and levels, --log-level, uvicorn's access
log without credentials, overruns and link changes at a bounded rate."""

from __future__ import annotations

import asyncio
import logging
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from app.logsetup import logging_config, redact
from app.runtime.ratelog import RateLimitedLog
from tests.api.live_server import free_port

ROOT = Path(__file__).resolve().parents[2]
OP_TOKEN = "operator-token-logging-test-0123456789abcdef"
VW_TOKEN = "viewer-token-logging-test-0123456789abcdefgh"
LINE = re.compile(r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3} (DEBUG|INFO|WARNING|ERROR)\s+\S+: ")


def test_redact_query_credentials() -> None:
    assert redact("GET /api/v1/ws/telemetry?token=abc&session=s HTTP/1.1") == (
        "GET /api/v1/ws/telemetry?token=***&session=s HTTP/1.1"
    )
    assert redact("/viewer/?ticket=T1") == "/viewer/?ticket=***"
    assert redact("/x?session=s&TOKEN=abc") == "/x?session=s&TOKEN=***"
    assert redact("nothing here") == "nothing here"
    with pytest.raises(ValueError, match="log level"):
        logging_config("verbose")


class ManualClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_rate_limited_log_folds_a_burst_and_says_where_it_ended(
    caplog: pytest.LogCaptureFixture,
) -> None:
    clock = ManualClock()
    rl = RateLimitedLog(logging.getLogger("tetherctl.test"), 10.0, clock)
    with caplog.at_level(logging.INFO, logger="tetherctl.test"):
        for i in range(100):  # 4 s at 25 Hz
            rl.log("overrun", logging.WARNING, "overrun %d", i)
            rl.flush()
            clock.t += 0.04
        assert [r.getMessage() for r in caplog.records] == ["overrun 0"]
        clock.t = 10.5
        rl.flush()
        assert caplog.records[-1].getMessage() == "overrun 99 (99 more in the last 10 s)"
        rl.flush()
        assert len(caplog.records) == 2


def test_overruns_and_link_changes_are_logged_at_a_bounded_rate(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """A loop that is always late (the clock jumps 0.2 s per reading) over the unconfigured rig
    (links in FAULT): one overrun line and one line per link, not one per tick."""
    from app.runtime.clock import RealTimeClock
    from app.runtime.factory import build_unconfigured_runtime

    clock = ManualClock()

    def monotonic() -> float:
        clock.t += 0.2
        return clock.t

    async def no_sleep(_: float) -> None:
        await asyncio.sleep(0)

    runtime = build_unconfigured_runtime(
        Path("/data/rig.toml"), clock=RealTimeClock(monotonic=monotonic, sleep=no_sleep)
    )
    with caplog.at_level(logging.INFO, logger="app.runtime.runtime"):
        asyncio.run(runtime.run_ticks(50))
        asyncio.run(runtime.stop())
    messages = [r.getMessage() for r in caplog.records if r.name == "app.runtime.runtime"]
    overruns = [m for m in messages if "overrun" in m]
    links = [m for m in messages if m.startswith("link ")]
    assert len(overruns) == 1 and "period(s) of 40.0 ms skipped" in overruns[0], messages
    assert sorted(m.split(":")[0] for m in links) == ["link feeder", "link flex", "link vehicle"]
    assert all("None -> fault" in m and "no hardware configured" in m for m in links)
    assert runtime.latest().loop.overruns > 50


@pytest.mark.slow
def test_serve_logs_with_timestamps_and_levels_and_never_a_token(tmp_path: Path) -> None:
    from websockets.sync.client import connect

    port = free_port()
    env = {
        **os.environ,
        "PYTHONUNBUFFERED": "1",
        "TETHER_OPERATOR_TOKEN": OP_TOKEN,
        "TETHER_VIEWER_TOKEN": VW_TOKEN,
    }
    cmd = [sys.executable, "-m", "app.cli.main", "serve", "--sim", "--no-viewer"]
    cmd += ["--port", str(port), "--data-dir", str(tmp_path), "--log-level", "info"]
    proc = subprocess.Popen(
        cmd,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while True:
            assert proc.poll() is None, proc.communicate()[1]
            try:
                if httpx.get(base + "/api/v1/health", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            assert time.monotonic() < deadline
            time.sleep(0.1)
        httpx.get(f"{base}/api/v1/state?token={OP_TOKEN}&session=s1", timeout=5)
        url = f"ws://127.0.0.1:{port}/api/v1/ws/telemetry?token={VW_TOKEN}&session=s2"
        with connect(url, origin=base, open_timeout=10) as ws:
            ws.recv(timeout=10)
    finally:
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    assert OP_TOKEN not in err and VW_TOKEN not in err, err
    lines = err.splitlines()
    assert any("GET /api/v1/state?token=***&session=s1" in x for x in lines), err
    assert any("/api/v1/ws/telemetry?token=***" in x for x in lines), err
    logged = [x for x in lines if LINE.match(x)]
    assert logged and all(LINE.match(x) for x in lines if "uvicorn" in x), err
