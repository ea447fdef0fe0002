"""`tetherctl demo` start-up: wall time from launching the command to the first successful
``GET /api/v1/health`` (target < 3 s after the first run, when Python's and numba's caches
are warm). Each run is stopped with SIGINT (Ctrl-C) and must exit cleanly.

``--first-minute`` instead starts one demo with an EMPTY numba cache (``NUMBA_CACHE_DIR`` a new
temporary directory) and reports the loop's overruns when it first answers and 60 s later
(issue 10: the kernels are compiled before the clock starts, so the first minute has none).

    .venv/bin/python benchmarks/demo_startup.py [--runs 4] [--no-viewer] [--json]
    .venv/bin/python benchmarks/demo_startup.py --first-minute [--seconds 60] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def one_run(data_dir: Path, viewer: bool, timeout_s: float = 60.0) -> dict[str, float | int]:
    port, vport = free_port(), free_port()
    cmd = [
        sys.executable,
        "-m",
        "app.cli.main",
        "demo",
        "--port",
        str(port),
        "--viewer-port",
        str(vport),
        "--data-dir",
        str(data_dir),
    ]
    if not viewer:
        cmd.append("--no-viewer")
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        cmd,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    healthy_s = float("nan")
    try:
        while time.perf_counter() - t0 < timeout_s:
            if proc.poll() is not None:
                raise RuntimeError(
                    f"demo exited early: {proc.stderr.read() if proc.stderr else ''}"
                )
            try:
                r = httpx.get(f"http://127.0.0.1:{port}/api/v1/health", timeout=0.5)
                if r.status_code == 200:
                    healthy_s = time.perf_counter() - t0
                    break
            except httpx.HTTPError:
                pass
            time.sleep(0.01)
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            out, _err = proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _err = proc.communicate()
    if "token=" not in out:
        raise RuntimeError("demo did not print its login URL")
    return {"healthy_s": healthy_s, "exit_code": proc.returncode}


FIRST_MINUTE_VIEWER = "demo-startup-viewer-token-0123456789"
FIRST_MINUTE_OPERATOR = "demo-startup-operator-token-0123456789"


def _loop_state(port: int) -> dict[str, float]:
    r = httpx.get(
        f"http://127.0.0.1:{port}/api/v1/state",
        headers={"Authorization": f"Bearer {FIRST_MINUTE_VIEWER}"},
        timeout=5.0,
    )
    r.raise_for_status()
    loop = r.json()["loop"]
    return {k: float(loop[k]) for k in ("ticks", "overruns", "period_jitter_max_ms")}


def first_minute(seconds: float, viewer: bool, timeout_s: float = 900.0) -> dict[str, object]:
    """One fresh demo on an empty numba cache: overruns at the first answer and ``seconds``
    later."""
    port, vport = free_port(), free_port()
    cmd = [sys.executable, "-m", "app.cli.main", "demo", "--port", str(port)]
    cmd += ["--viewer-port", str(vport)] if viewer else ["--no-viewer"]
    with (
        tempfile.TemporaryDirectory() as data,
        tempfile.TemporaryDirectory() as cache,
        tempfile.TemporaryFile("w+") as err_file,
    ):
        env = {
            **os.environ,
            "PYTHONUNBUFFERED": "1",
            "NUMBA_CACHE_DIR": cache,
            "TETHER_OPERATOR_TOKEN": FIRST_MINUTE_OPERATOR,
            "TETHER_VIEWER_TOKEN": FIRST_MINUTE_VIEWER,
        }
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            [*cmd, "--data-dir", data],
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=err_file,
            text=True,
            env=env,
        )
        try:
            first: dict[str, float] | None = None
            while time.perf_counter() - t0 < timeout_s:
                if proc.poll() is not None:
                    err_file.seek(0)
                    raise RuntimeError(f"demo exited early: {err_file.read()[-2000:]}")
                try:
                    first = _loop_state(port)
                    break
                except httpx.HTTPError:
                    time.sleep(0.05)
            if first is None:
                raise TimeoutError("the demo did not answer")
            healthy_s = time.perf_counter() - t0
            t_first = time.perf_counter()
            while time.perf_counter() - t_first < seconds:
                time.sleep(0.5)
            last = _loop_state(port)
        finally:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    return {
        "first_answer_s": healthy_s,
        "seconds": seconds,
        "at_first_answer": first,
        "after": last,
        "overruns_in_window": last["overruns"] - first["overruns"],
        "overruns_total": last["overruns"],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("--no-viewer", action="store_true")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--first-minute", action="store_true", help="empty numba cache: overruns")
    ap.add_argument("--seconds", type=float, default=60.0, help="with --first-minute")
    args = ap.parse_args()
    if args.first_minute:
        res = first_minute(args.seconds, viewer=not args.no_viewer)
        if args.json:
            print(json.dumps(res, indent=2))
        else:
            a, b = res["at_first_answer"], res["after"]
            assert isinstance(a, dict) and isinstance(b, dict)
            print(
                f"empty numba cache: first answer after {res['first_answer_s']:.1f} s with "
                f"{a['overruns']:.0f} overruns ({a['ticks']:.0f} ticks); {args.seconds:g} s later "
                f"{b['overruns']:.0f} overruns, {b['ticks']:.0f} ticks, jitter max "
                f"{b['period_jitter_max_ms']:.1f} ms"
            )
        return 0
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.runs):
            rows.append(one_run(Path(tmp), viewer=not args.no_viewer))
            if not args.json:
                print(
                    f"run {i + 1}: healthy after {rows[-1]['healthy_s']:.2f} s "
                    f"(exit code {rows[-1]['exit_code']})",
                    flush=True,
                )
    warm = [float(r["healthy_s"]) for r in rows[1:]]
    summary = {
        "first_run_s": rows[0]["healthy_s"],
        "warm_max_s": max(warm) if warm else None,
        "runs": rows,
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    elif warm:
        print(
            f"first run {rows[0]['healthy_s']:.2f} s; after the first run max {max(warm):.2f} s"
            f" (target < 3 s): {'met' if max(warm) < 3.0 else 'NOT met'}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
