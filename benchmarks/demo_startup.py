"""`tetherctl demo` start-up: wall time from launching the command to the first successful
``GET /api/v1/health``, cold and warm in the same run (issue 18). Each start has numba's cache
in a temporary directory of its own passed as ``NUMBA_CACHE_DIR`` (Python's bytecode caches
are the checkout's, warm), its own data directory (the gap-speed table's cache), and is
stopped with SIGINT (Ctrl-C) and must exit cleanly:

(a) *empty*: the demo on an empty numba cache (a fresh install without the warm-up: it
    compiles the plant's kernels before answering);
(b) *cold*: a second empty cache into which ``python -m app.runtime.warmup`` is run first, as
    the install does (its wall time is reported: the install-time cost), then the first demo on
    it: the first start after an install;
(c) *warm*: ``--runs`` further starts on that cache and data directory.

Reported: seconds to the first healthy answer of each, and the ratios cold / warm and
empty / warm (warm: the median of the warm starts). Targets: the first start after the
install (cold) <= 3 s, and every warm start < 3 s; met / NOT met is printed, the exit code is
0 either way. ``--quick``: one warm start; the empty-cache start is skipped (and said so) when
it does not answer within 15 s here.

``--first-minute`` instead starts one demo with an EMPTY numba cache (``NUMBA_CACHE_DIR`` a new
temporary directory) and reports the loop's overruns when it first answers and 60 s later
(issue 10: the kernels are compiled before the clock starts, so the first minute has none;
``--quick``: 5 s later).

    .venv/bin/python benchmarks/demo_startup.py [--runs 3] [--no-viewer] [--json] [--quick]
    .venv/bin/python benchmarks/demo_startup.py --first-minute [--seconds 60] [--json] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx

ROOT = Path(__file__).resolve().parents[1]
TARGET_COLD_S = 3.0  # the first start after an install (issue 18)
TARGET_WARM_S = 3.0  # every start after that
QUICK_EMPTY_LIMIT_S = 15.0  # --quick: the empty-cache start is skipped past this


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def one_run(
    data_dir: Path, viewer: bool, timeout_s: float = 60.0, cache_dir: Path | None = None
) -> dict[str, float | int]:
    """One demo from launch to its first healthy answer (``cache_dir``: numba's cache)."""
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
        env=_env(cache_dir),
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
    if healthy_s != healthy_s:  # NaN: never answered
        raise TimeoutError(f"the demo did not answer /api/v1/health within {timeout_s:g} s")
    if "token=" not in out:
        raise RuntimeError("demo did not print its login URL")
    return {"healthy_s": healthy_s, "exit_code": proc.returncode}


def _env(cache_dir: Path | None) -> dict[str, str]:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    return env


def warm_up(cache_dir: Path) -> float:
    """``python -m app.runtime.warmup`` into ``cache_dir``, as the install runs it: wall s."""
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "app.runtime.warmup"],
        cwd=ROOT,
        env=_env(cache_dir),
        check=True,
        capture_output=True,
        timeout=900,
    )
    return time.perf_counter() - t0


def cold_and_warm(runs: int, viewer: bool, quick: bool, say: Any) -> dict[str, Any]:
    """(a) empty, (b) warm-up then cold, (c) ``runs`` warm starts; see the docstring."""
    res: dict[str, Any] = {"quick": quick}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        for name in ("data_empty", "data", "cache_empty", "cache"):
            (root / name).mkdir()
        try:
            limit_s = QUICK_EMPTY_LIMIT_S if quick else 900.0
            res["empty"] = one_run(root / "data_empty", viewer, limit_s, root / "cache_empty")
            say(f"(a) empty numba cache: healthy after {res['empty']['healthy_s']:.2f} s")
        except TimeoutError:
            if not quick:
                raise
            res["empty"] = None
            res["empty_skipped"] = f"no answer within {QUICK_EMPTY_LIMIT_S:g} s (quick mode)"
            say(f"(a) empty numba cache: skipped, {res['empty_skipped']}")
        res["warmup_s"] = warm_up(root / "cache")
        say(f"    install-time warm-up (python -m app.runtime.warmup): {res['warmup_s']:.2f} s")
        res["cold"] = one_run(root / "data", viewer, 900.0, root / "cache")
        say(f"(b) first start after the warm-up: healthy after {res['cold']['healthy_s']:.2f} s")
        res["warm"] = []
        for i in range(runs):
            res["warm"].append(one_run(root / "data", viewer, cache_dir=root / "cache"))
            say(f"(c) warm start {i + 1}: healthy after {res['warm'][-1]['healthy_s']:.2f} s")
    warm = [float(r["healthy_s"]) for r in res["warm"]]
    cold = float(res["cold"]["healthy_s"])
    res["warm_median_s"] = statistics.median(warm) if warm else None
    res["warm_max_s"] = max(warm) if warm else None
    res["cold_s"] = cold
    res["empty_s"] = None if res["empty"] is None else float(res["empty"]["healthy_s"])
    median = res["warm_median_s"]
    res["cold_to_warm"] = cold / median if median else None
    res["empty_to_warm"] = res["empty_s"] / median if median and res["empty_s"] else None
    res["target_cold_s"] = TARGET_COLD_S
    res["target_warm_s"] = TARGET_WARM_S
    res["cold_target_met"] = cold <= TARGET_COLD_S
    res["warm_target_met"] = None if not warm else max(warm) < TARGET_WARM_S
    return res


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


def main(argv: list[str] | None = None) -> int:
    from app.cli.bench import QUICK_NOTE, add_quick_argument, apply_quick

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="warm starts after the cold one")
    ap.add_argument("--no-viewer", action="store_true")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--first-minute", action="store_true", help="empty numba cache: overruns")
    ap.add_argument("--seconds", type=float, default=60.0, help="with --first-minute")
    add_quick_argument(ap, runs=1, seconds=5.0)
    args = ap.parse_args(argv)
    quick = apply_quick(args)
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
        if quick:
            print(QUICK_NOTE, file=sys.stderr if args.json else sys.stdout)
        return 0
    say = (lambda _line: None) if args.json else (lambda line: print(line, flush=True))
    res = cold_and_warm(args.runs, not args.no_viewer, quick, say)
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        _print_summary(res)
    if quick:
        print(QUICK_NOTE, file=sys.stderr if args.json else sys.stdout)
    return 0


def _print_summary(res: dict[str, Any]) -> None:
    def verdict(ok: bool | None) -> str:
        return "met" if ok else "NOT met"

    median, cold = res["warm_median_s"], res["cold_s"]
    if median is None:
        print(
            f"first start after the install (cold) {cold:.2f} s (target <= "
            f"{res['target_cold_s']:g} s): {verdict(res['cold_target_met'])}; no warm start "
            "(--runs 0), so no ratio"
        )
        return
    empty = (
        f"empty cache {res['empty_s']:.2f} s = {res['empty_to_warm']:.1f}x warm"
        if res["empty_s"] is not None
        else f"empty cache skipped ({res['empty_skipped']})"
    )
    print(
        f"warm median {median:.2f} s (max {res['warm_max_s']:.2f} s, {len(res['warm'])} "
        f"start(s)); cold (first start after the install) {cold:.2f} s = "
        f"{res['cold_to_warm']:.2f}x warm; {empty}; install-time warm-up {res['warmup_s']:.2f} s"
    )
    print(
        f"targets: cold <= {res['target_cold_s']:g} s: {verdict(res['cold_target_met'])}; "
        f"warm < {res['target_warm_s']:g} s: {verdict(res['warm_target_met'])}"
    )


if __name__ == "__main__":
    raise SystemExit(main())
