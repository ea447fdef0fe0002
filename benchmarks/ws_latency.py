"""Telemetry websocket benchmark: tick -> client latency, frames delivered with 1/10/50 clients,
and the control loop's period jitter meanwhile (plant, loop and console in one process, 25 Hz).

Targets (issue 6): latency p99 < 20 ms on loopback; every client gets >= 95 % of the frames at
25 Hz; the loop's period jitter p99 stays < 2 ms.

The console runs in this process (uvicorn, one worker, the real simulated runtime); the clients
run in a separate process (asyncio + websockets) so their JSON parsing does not compete with the
loop for the GIL, as a browser would not. Latency = client receipt time - the frame's `ts`
(the wall time at which the runtime published the tick; same machine clock). Jitter: `jit` is
|interval between two published ticks - period| seen by an observer (includes the variation
of the tick's compute time); `rt jit99` is the runtime's own LoopStats (lateness of the tick's
wake-up, p99 over its sliding window) and `rt cmp99` its tick compute time p99.

    .venv/bin/python benchmarks/ws_latency.py [--seconds 10] [--clients 0 1 10 50] [--ack] [--json]
        [--quick]

0 clients is the baseline: the same console with nobody watching (the loop's own jitter on
this machine). ``--quick``: 2 s per case (every client count); the targets line is printed but
not judged (the exit code is 0 anyway).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing as mp
import statistics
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

# the console refuses tokens shorter than 32 characters (128 bits)
VIEWER = "benchmark-viewer-token-0123456789abcdef"
OPERATOR = "benchmark-operator-token-0123456789abcdef"


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def _client(url: str, seconds: float, ack: bool) -> dict[str, Any]:
    import websockets

    lat: list[float] = []
    seqs: list[int] = []
    async with websockets.connect(url + ("&ack=1" if ack else ""), max_size=2**22) as ws:
        json.loads(await ws.recv())
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            raw = await asyncio.wait_for(ws.recv(), 5.0)
            now = time.time()
            frame = json.loads(raw)
            lat.append((now - frame["ts"]) * 1000.0)
            seqs.append(frame["seq"])
            if ack:
                await ws.send(json.dumps({"type": "ack", "seq": frame["seq"]}))
    return {"lat_ms": lat, "seqs": seqs}


def _clients_process(url: str, n: int, seconds: float, ack: bool, out: Any) -> None:
    async def main() -> list[dict[str, Any]]:
        return list(await asyncio.gather(*[_client(url, seconds, ack) for _ in range(n)]))

    out.put(asyncio.run(main()))


class Server:
    """The console in a background thread of this process; exposes the runtime."""

    def __init__(self, data_dir: Path, loop_hz: float = 25.0, spin_s: float = 0.0) -> None:
        self.settings = Settings(
            loop_spin_s=spin_s,
            port=_free_port(),
            data_dir=data_dir,
            viewer_enabled=False,
            loop_hz=loop_hz,
            operator_token=OPERATOR,
            viewer_token=VIEWER,
        )
        self.app = create_app(self.settings)
        config = uvicorn.Config(
            self.app,
            host="127.0.0.1",
            port=self.settings.port,
            log_level="warning",
            ws_ping_interval=None,
            ws_per_message_deflate=False,  # as tetherctl demo: no per-client compression
        )
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(target=self.server.run, daemon=True)
        self.base = f"http://127.0.0.1:{self.settings.port}"

    def __enter__(self) -> Server:
        self.thread.start()
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                if httpx.get(self.base + "/api/v1/health", timeout=1).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            time.sleep(0.05)
        raise TimeoutError("server did not start")

    def __exit__(self, *exc: object) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=20)

    @property
    def runtime(self) -> Any:
        return self.app.state.console.runtime


def run_case(
    n_clients: int, seconds: float, ack: bool, loop_hz: float = 25.0, spin_s: float = 0.0
) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp, Server(Path(tmp), loop_hz, spin_s) as srv:
        periods: list[float] = []
        last = [0.0]

        def observer(_snap: Any) -> None:  # called inside the tick: timestamps only
            now = time.perf_counter()
            if last[0]:
                periods.append(now - last[0])
            last[0] = now

        time.sleep(2.0)  # warm-up: first ticks compile the plant's kernels
        srv.runtime.add_observer(observer)
        ctx = mp.get_context("spawn")
        out = ctx.Queue()
        url = srv.base.replace("http", "ws") + f"/api/v1/ws/telemetry?token={VIEWER}"
        seq0 = srv.runtime.latest().seq
        if n_clients > 0:
            proc = ctx.Process(target=_clients_process, args=(url, n_clients, seconds, ack, out))
            proc.start()
            results = out.get(timeout=seconds + 120)
            proc.join(timeout=30)
        else:  # baseline: the console with nobody watching
            time.sleep(seconds)
            results = []
        seq1 = srv.runtime.latest().seq
        stats = srv.runtime.latest().loop  # the runtime's own figures (wake-up lateness)
        srv.runtime._observers.remove(observer)
    lat = np.concatenate([np.asarray(r["lat_ms"]) for r in results] or [np.full(1, np.nan)])
    jitter_ms = np.abs(np.asarray(periods) - 1.0 / loop_hz) * 1000.0
    delivered = []
    for r in results:
        s = r["seqs"]
        published = s[-1] - s[0] + 1 if s else 0
        delivered.append(len(s) / published if published else 0.0)
    return {
        "clients": n_clients,
        "ack_flow_control": ack,
        "seconds": seconds,
        "ticks_published": seq1 - seq0,
        "latency_p50_ms": float(np.percentile(lat, 50)),
        "latency_p99_ms": float(np.percentile(lat, 99)),
        "latency_max_ms": float(lat.max()),
        "delivered_min": float(min(delivered)) if delivered else float("nan"),
        "delivered_mean": float(statistics.fmean(delivered)) if delivered else float("nan"),
        "loop_jitter_p50_ms": float(np.percentile(jitter_ms, 50)),
        "loop_jitter_p99_ms": float(np.percentile(jitter_ms, 99)),
        "loop_jitter_max_ms": float(jitter_ms.max()),
        "runtime_period_jitter_p99_ms": stats.period_jitter_p99_ms,
        "runtime_tick_compute_p99_ms": stats.tick_compute_p99_ms,
        "runtime_overruns": stats.overruns,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--clients", type=int, nargs="+", default=[0, 1, 10, 50])
    ap.add_argument("--ack", action="store_true", help="clients use ?ack=1 flow control")
    ap.add_argument("--spin-ms", type=float, default=0.0, help="settings.loop_spin_s in ms")
    ap.add_argument("--json", action="store_true")
    add_quick_argument(ap, seconds=2.0)
    args = ap.parse_args()
    quick = apply_quick(args)
    rows = [run_case(n, args.seconds, args.ack, spin_s=args.spin_ms / 1000) for n in args.clients]
    if args.json:
        print(json.dumps(rows, indent=2))
        if quick:
            print(QUICK_NOTE, file=sys.stderr)
        return 0
    print(
        f"{'clients':>7} {'lat p50':>8} {'lat p99':>8} {'lat max':>8} {'deliv min':>9} "
        f"{'jit p50':>8} {'jit p99':>8} {'jit max':>8} {'rt jit99':>8} {'rt cmp99':>8}"
        "  (ms; delivered = frames / ticks)"
    )
    for r in rows:
        print(
            f"{r['clients']:>7} {r['latency_p50_ms']:8.2f} {r['latency_p99_ms']:8.2f} "
            f"{r['latency_max_ms']:8.2f} {100 * r['delivered_min']:8.1f}% "
            f"{r['loop_jitter_p50_ms']:8.3f} {r['loop_jitter_p99_ms']:8.3f} "
            f"{r['loop_jitter_max_ms']:8.3f} {r['runtime_period_jitter_p99_ms']:8.3f} "
            f"{r['runtime_tick_compute_p99_ms']:8.3f}"
        )
    watched = [r for r in rows if r["clients"] > 0]
    ok = all(
        r["latency_p99_ms"] < 20
        and r["delivered_min"] >= 0.95
        and r["runtime_period_jitter_p99_ms"] < 2
        for r in watched
    )
    print(
        "targets (latency p99 < 20 ms, >= 95 % delivered, runtime jitter p99 < 2 ms):",
        "met" if ok else "NOT met",
    )
    if quick:
        print(QUICK_NOTE)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
