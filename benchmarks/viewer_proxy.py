"""The 3D view through the console's /viewer proxy: what it relays and what it costs the loop.

The console (uvicorn, one worker, the real simulated runtime at 25 Hz, the 3D view at 30 Hz)
runs in this process; raw viser clients run in another process (as browsers would) and read
for ``--seconds``: (a) nobody watching, (b) ``--viewers`` clients on viser's internal port
directly, (c) the same number through the console's proxy (viewer token). Reported per phase:
bytes and websocket messages per second per client, and the loop's tick-interval jitter
(|interval - period| between published ticks, p99 and max) as a ratio to phase (a).

    .venv/bin/python benchmarks/viewer_proxy.py [--seconds 10] [--viewers 3] [--json] [--quick]

``--quick``: 2 s per phase (all three phases); nothing is judged (the exit code is 0 anyway).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing as mp
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import uvicorn

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from app.api.main import create_app
from app.api.settings import Settings
from app.cli.bench import QUICK_NOTE, add_quick_argument, apply_quick

VIEWER = "benchmark-viewer-token-0123456789abcdef"
OPERATOR = "benchmark-operator-token-0123456789abcdef"


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def _viewer(url: str, headers: dict[str, str], seconds: float) -> tuple[int, int]:
    import viser
    from websockets.asyncio.client import connect
    from websockets.typing import Subprotocol

    n_bytes = n_msgs = 0
    async with connect(
        url,
        subprotocols=[Subprotocol(f"viser-v{viser.__version__}")],
        additional_headers=headers,
        max_size=None,
        compression=None,
        proxy=None,
    ) as ws:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            try:
                data = await asyncio.wait_for(ws.recv(), left)
            except TimeoutError:
                break
            n_bytes += len(data)
            n_msgs += 1
    return n_bytes, n_msgs


def _viewers(url: str, headers: dict[str, str], n: int, seconds: float, out: Any) -> None:
    async def run() -> list[tuple[int, int]]:
        return list(await asyncio.gather(*(_viewer(url, headers, seconds) for _ in range(n))))

    out.put(asyncio.run(run()))


def _jitter(ticks: list[float], period_s: float) -> tuple[float, float]:
    dev_ms = np.abs(np.diff(np.asarray(ticks)) - period_s) * 1e3
    return float(np.percentile(dev_ms, 99)), float(dev_ms.max())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--viewers", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    add_quick_argument(parser, seconds=2.0)
    args = parser.parse_args()
    quick = apply_quick(args)
    data = Path(tempfile.mkdtemp(prefix="viewer-proxy-"))
    settings = Settings(
        port=_free_port(),
        data_dir=data,
        operator_token=OPERATOR,
        viewer_token=VIEWER,
        record=False,
    )
    app = create_app(settings)
    server = uvicorn.Server(
        uvicorn.Config(app, host="127.0.0.1", port=settings.port, log_level="warning")
    )
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    base = f"http://127.0.0.1:{settings.port}"
    deadline = time.monotonic() + 60
    while True:
        try:
            if httpx.get(base + "/api/v1/health", timeout=1).status_code == 200:
                break
        except httpx.HTTPError:
            pass
        if time.monotonic() > deadline:
            raise SystemExit("the console did not start")
        time.sleep(0.05)
    ticks: list[float] = []
    app.state.console.runtime.add_observer(lambda _snap: ticks.append(time.perf_counter()))
    internal = app.state.scene.port
    period_s = 1.0 / settings.loop_hz
    ctx = mp.get_context("spawn")
    phases = [
        ("nobody", None, {}),
        ("direct", f"ws://127.0.0.1:{internal}/", {}),
        (
            "proxied",
            f"ws://127.0.0.1:{settings.port}/viewer",
            {"Authorization": f"Bearer {VIEWER}"},
        ),
    ]
    results: list[dict[str, Any]] = []
    try:
        for name, url, headers in phases:
            n0 = len(ticks)
            if url is None:
                time.sleep(args.seconds)
                per: list[tuple[int, int]] = []
            else:
                out = ctx.Queue()
                proc = ctx.Process(
                    target=_viewers, args=(url, headers, args.viewers, args.seconds, out)
                )
                proc.start()
                per = out.get(timeout=args.seconds + 60)
                proc.join(timeout=30)
            p99, worst = _jitter(ticks[n0:], period_s)
            results.append(
                {
                    "phase": name,
                    "viewers": len(per),
                    "kB_s_per_viewer": float(np.mean([b for b, _ in per])) / args.seconds / 1e3
                    if per
                    else 0.0,
                    "msgs_s_per_viewer": float(np.mean([m for _, m in per])) / args.seconds
                    if per
                    else 0.0,
                    "jitter_p99_ms": p99,
                    "jitter_max_ms": worst,
                }
            )
    finally:
        server.should_exit = True
        thread.join(timeout=15)
    base_p99 = results[0]["jitter_p99_ms"] or 1e-9
    for r in results:
        r["jitter_p99_ratio"] = r["jitter_p99_ms"] / base_p99
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        print(
            f"{'phase':8} {'viewers':>7} {'kB/s':>8} {'msg/s':>7} {'p99 ms':>7} {'max ms':>7} ratio"
        )
        for r in results:
            print(
                f"{r['phase']:8} {r['viewers']:7d} {r['kB_s_per_viewer']:8.1f} "
                f"{r['msgs_s_per_viewer']:7.1f} {r['jitter_p99_ms']:7.2f} "
                f"{r['jitter_max_ms']:7.2f} {r['jitter_p99_ratio']:5.2f}"
            )
    if quick:
        print(QUICK_NOTE, file=sys.stderr if args.json else sys.stdout)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
