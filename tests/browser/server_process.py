"""The console in its own process (uvicorn, the real simulated runtime), for the browser tests
that stop it (SIGSTOP: a frozen server, like a Wi-Fi drop) or restart it; the in-thread
``tests.api.live_server`` cannot be frozen without freezing the test."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[2]


def start(port: int, env: dict[str, str], log: Path) -> subprocess.Popen[bytes]:
    full = {**os.environ, **env, "TETHER_PORT": str(port), "TETHER_HOST": "127.0.0.1"}
    with log.open("ab") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "uvicorn", "--factory", "app.api.main:create_app",
             "--host", "127.0.0.1", "--port", str(port), "--log-level", "warning",
             "--ws-ping-interval", "0"],
            cwd=ROOT, env=full, stdout=out, stderr=subprocess.STDOUT,
        )  # fmt: skip
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60.0
    while True:
        if proc.poll() is not None:
            raise RuntimeError(f"the console exited ({proc.returncode}); see {log}")
        try:
            if httpx.get(base + "/api/v1/health", timeout=1.0).status_code == 200:
                return proc
        except httpx.HTTPError:
            pass
        if time.monotonic() > deadline:
            proc.kill()
            raise TimeoutError(f"the console did not answer in 60 s; see {log}")
        time.sleep(0.1)


def stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGCONT)  # a frozen process cannot handle SIGTERM
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


@contextmanager
def console_process(port: int, env: dict[str, str], log: Path) -> Iterator[subprocess.Popen[bytes]]:
    proc = start(port, env, log)
    try:
        yield proc
    finally:
        stop(proc)
