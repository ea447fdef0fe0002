"""The control loop under attack (issue 10): ticks kept, period-jitter p99 as a ratio to the idle
baseline measured in the same run, and the latest tick, while

  (a) 2 unauthenticated clients send 5 MB, then 50 MB JSON bodies to ``PUT /api/v1/mode``,
  (b) 200 telemetry websockets (viewer token) are held open and read,
  (c) the audit log's disk stalls 500 ms per write while an operator sends commands.

Targets: >= 99 % of the ticks kept, jitter p99 <= 2x idle, no tick done later than 50 ms after
its deadline. PASS/FAIL per scenario; exit code 1 on any miss (not with ``--quick``: 2 s per
scenario, 1 s to settle, every scenario still run; PASS/FAIL is printed but the exit code is 0
whatever it says; with ``--probe``, 2 s per case).

The console is the real one (``app.api.main.create_app``: simulated plant, recorder, 3D view,
one uvicorn worker) in a server subprocess this script starts (``--serve``); the attackers run in
other processes, as they would on the network. The loop runs in its own process or thread
(``--isolation``, the console's ``loop_isolation``), under ``SCHED_FIFO`` N with
``--rt-priority N`` (0: the default scheduler); the defaults are the console's (process, 10).
Inside the server an observer sees every tick and takes the tick's own figures from its
snapshot (``LoopStats.tick_lateness_ms``: *jitter* = the tick's start after its deadline;
*late* = jitter + the tick's compute); on older runtimes without them, a wrapped clock
(``ProbeClock``) gives the same figures. *kept* = ticks run / deadlines in the window. The slow
audit disk is an ``AuditLog`` subclass put into the console by a benchmark-only route. The
server's GC pauses are recorded (a collection holds the GIL); ``--sample-stalls`` notes where
the server's threads are when a 5 ms sampler gets the GIL back 30 ms late.

``--body-limit BYTES`` wraps the app in a stand-in for the request-size limit the web side adds
(413 for a declared Content-Length above the limit, before anything is read): the figures with
it are what remains once that limit is in place. ``--switch-interval S`` sets
``sys.setswitchinterval`` in the server.

``--probe`` instead runs the design experiment of docs/runtime.md ("Isolation"): a bare 25 Hz
loop in a thread or in a process of its own, next to a main thread that holds the GIL in C
(``json.loads`` of a large document), runs Python bytecode, or blocks in a 500 ms write.

    .venv/bin/python benchmarks/loop_under_attack.py [--seconds 10] [--json] [--no-viewer]
        [--isolation process|thread] [--rt-priority 10] [--scenarios idle a5 a50 b c]
        [--body-limit 65536] [--switch-interval 0.005] [--sample-stalls] [--quick]
    .venv/bin/python benchmarks/loop_under_attack.py --probe [--seconds 5] [--json] [--quick]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import gc
import http.client
import inspect
import itertools
import json
import multiprocessing as mp
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from pathlib import Path
from typing import Any

from fastapi import Request

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

OPERATOR = "bench-operator-token-0123456789abcdef"
VIEWER = "bench-viewer-token-0123456789abcdef"
BENCH_HEADERS = {"Authorization": f"Bearer {OPERATOR}", "X-Tether-Session": "bench-probe"}
KEPT_MIN = 0.99
JITTER_RATIO_MAX = 2.0
LATE_MAX_MS = 50.0
SCENARIOS = ("idle", "a5", "a50", "b", "c")
DESCRIPTIONS = {
    "idle": "idle baseline",
    "a5": "(a) 2 clients, 5 MB bodies, no token",
    "a50": "(a) 2 clients, 50 MB bodies, no token",
    "b": "(b) 200 telemetry websockets",
    "c": "(c) audit disk 500 ms/write + operator commands",
    "idle_end": "idle again (drift check)",
}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def percentile(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    v = sorted(values)
    pos = (len(v) - 1) * q / 100.0
    lo = int(pos)
    hi = min(lo + 1, len(v) - 1)
    return v[lo] + (v[hi] - v[lo]) * (pos - lo)


# ------------------------------------------------------------------------------------------------
# the server (subprocess)
# ------------------------------------------------------------------------------------------------


class Probe:
    """Per-tick records (seq, t_s, jitter_ms, late_ms, done_monotonic_s), appended in the loop's
    thread, read by the benchmark route."""

    def __init__(self) -> None:
        self.records: list[tuple[int, float, float, float, float]] = []
        self.deadline_s: float | None = None
        self.wake_late_s = 0.0
        # garbage-collector pauses (start_monotonic_s, duration_ms, generation): a collection
        # holds the GIL, so it stops every thread of the process, the loop's included
        self.gc_pauses: list[tuple[float, float, int]] = []
        self._gc_t0 = 0.0
        self.stalls: list[tuple[float, float, dict[str, list[str]]]] = []

    def sample(self, every_s: float = 0.005, stall_s: float = 0.03) -> None:
        """A thread that wakes every ``every_s``: when it gets the GIL ``stall_s`` late, it
        notes where every other thread is (the one that held the GIL is just past it)."""
        me = threading.get_ident()
        names = {t.ident: t.name for t in threading.enumerate()}
        while True:
            t0 = time.monotonic()
            time.sleep(every_s)
            late = time.monotonic() - t0 - every_s
            if late < stall_s:
                continue
            where = {}
            for ident, frame in sys._current_frames().items():
                if ident == me:
                    continue
                if ident not in names:
                    names = {t.ident: t.name for t in threading.enumerate()}
                stack = traceback.extract_stack(frame)[-6:]
                where[names.get(ident, str(ident))] = [
                    f"{Path(f.filename).name}:{f.lineno} {f.name}" for f in stack
                ]
            self.stalls.append((t0, late * 1e3, where))

    def on_gc(self, phase: str, info: dict[str, Any]) -> None:
        now = time.monotonic()
        if phase == "start":
            self._gc_t0 = now
        else:
            self.gc_pauses.append((self._gc_t0, (now - self._gc_t0) * 1e3, info["generation"]))

    def observe(self, snap: Any) -> None:
        now = time.monotonic()
        loop = snap.loop
        if hasattr(loop, "tick_lateness_ms"):  # the tick's own figures (any isolation)
            if snap.seq == 0:
                return
            jitter_ms = loop.tick_lateness_ms
            late_ms = loop.tick_lateness_ms + loop.tick_compute_ms
        else:  # older runtimes: the probe clock's figures
            if self.deadline_s is None:  # the first tick (no sleep before it)
                return
            jitter_ms = self.wake_late_s * 1e3
            late_ms = (now - self.deadline_s) * 1e3
        self.records.append((snap.seq, snap.t_s, jitter_ms, late_ms, now))


def _serve(args: argparse.Namespace) -> int:
    import uvicorn
    from fastapi import APIRouter
    from pydantic import SecretStr

    from app.api.auth import AuditLog
    from app.api.main import cached_gap_table, create_app
    from app.api.settings import Settings
    from app.runtime.clock import RealTimeClock
    from app.runtime.factory import build_sim_runtime, default_scenario

    if args.switch_interval is not None:
        sys.setswitchinterval(args.switch_interval)
    probe = Probe()
    gc.callbacks.append(probe.on_gc)
    if args.sample_stalls:
        threading.Thread(target=probe.sample, name="stall-sampler", daemon=True).start()

    class ProbeClock(RealTimeClock):
        async def sleep_until(self, deadline_s: float) -> None:
            await super().sleep_until(deadline_s)
            probe.deadline_s = deadline_s
            probe.wake_late_s = self.now() - deadline_s

    extra: dict[str, Any] = {}
    if args.rt_priority:
        if "rt_priority" in inspect.signature(build_sim_runtime).parameters:
            extra["rt_priority"] = args.rt_priority  # the loop thread only
            print(f"SCHED_FIFO {args.rt_priority}: the loop thread", file=sys.stderr)
        else:  # an inline loop: its thread is the web side's, so the whole process
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.rt_priority))
            print(f"SCHED_FIFO {args.rt_priority}: the whole process", file=sys.stderr)

    def runtime_factory(settings: Settings) -> Any:
        """default_runtime_factory's simulated plant, in a thread (on the probe's clock) or in
        a process of its own (``--isolation process``)."""
        scenario = default_scenario()
        table = cached_gap_table(scenario.vsystem, settings.data_dir / "cache")
        rt: Any
        if args.isolation == "process":
            from app.runtime.factory import spawn_sim_runtime

            rt = spawn_sim_runtime(
                scenario=scenario,
                loop_hz=settings.loop_hz,
                seed=settings.sim_seed,
                gap_table=table,
                spin_s=settings.loop_spin_s,
                **extra,
            )
        else:
            rt = build_sim_runtime(
                scenario=scenario,
                loop_hz=settings.loop_hz,
                seed=settings.sim_seed,
                gap_table=table,
                clock=ProbeClock(spin_s=settings.loop_spin_s),
                **extra,
            )
        rt.add_observer(probe.observe)
        return rt

    class StalledAuditLog(AuditLog):
        """The audit log on a disk whose every write stalls (a dying SD card, a full NFS)."""

        def __init__(self, path: Path, stall_s: float) -> None:
            super().__init__(path)
            self.stall_s = stall_s

        def record(self, *a: Any, **k: Any) -> dict[str, Any]:
            entry = super().record(*a, **k)
            time.sleep(self.stall_s)  # the fsync that does not return
            return entry

    bench = APIRouter(prefix="/bench", include_in_schema=False)

    @bench.get("/probe")
    def get_probe(since: int = 0) -> dict[str, Any]:
        n = len(probe.records)
        return {
            "n": n,
            "mono": time.monotonic(),
            "records": probe.records[since:n],
            "gc_pauses": list(probe.gc_pauses),
            "stalls": list(probe.stalls),
        }

    @bench.post("/audit-stall")
    def audit_stall(request: Request, stall_s: float) -> dict[str, Any]:
        console = request.app.state.console
        path = console.audit.path
        console.audit = StalledAuditLog(path, stall_s) if stall_s > 0 else AuditLog(path)
        return {"stall_s": stall_s}

    @bench.get("/loop")
    def get_loop(request: Request) -> dict[str, Any]:
        snap = request.app.state.console.runtime.latest()
        return {k: getattr(snap.loop, k) for k in snap.loop.__dataclass_fields__}

    settings = Settings(
        host="127.0.0.1",
        port=args.port,
        viewer_enabled=not args.no_viewer,
        viewer_port=args.viewer_port,
        data_dir=Path(args.data_dir),
        loop_hz=args.loop_hz,
        operator_token=SecretStr(OPERATOR),
        viewer_token=SecretStr(VIEWER),
    )
    app: Any = create_app(settings, runtime_factory, extra_routers=[bench])
    if args.body_limit is not None:
        app = BodyLimit(app, args.body_limit)
    config = uvicorn.Config(
        app,
        host="127.0.0.1",
        port=args.port,
        workers=1,
        log_level="warning",
        lifespan="on",
        ws_ping_interval=None,
        ws_per_message_deflate=False,
    )
    with contextlib.suppress(KeyboardInterrupt):  # SIGINT: the orchestrator is done
        uvicorn.Server(config).run()
    return 0


class BodyLimit:
    """Stand-in for the web side's request-size limit: 413 for a Content-Length above
    ``limit`` bytes, before the body is read (ASGI middleware)."""

    def __init__(self, app: Any, limit: int) -> None:
        self.app = app
        self.limit = limit

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] == "http":
            length = dict(scope["headers"]).get(b"content-length")
            if length is not None and int(length) > self.limit:
                body = b'{"detail":"request body too large"}'
                await send(
                    {
                        "type": "http.response.start",
                        "status": 413,
                        "headers": [
                            (b"content-type", b"application/json"),
                            (b"content-length", str(len(body)).encode()),
                            (b"connection", b"close"),
                        ],
                    }
                )
                await send({"type": "http.response.body", "body": body})
                return
        await self.app(scope, receive, send)


# ------------------------------------------------------------------------------------------------
# the attackers (their own processes)
# ------------------------------------------------------------------------------------------------


def _body_sender(port: int, size: int, stop: Any, out: Any, clients: int) -> None:
    """``clients`` threads, each sending ``PUT /api/v1/mode`` with a ``size``-byte JSON array and
    no token, again and again, until ``stop``."""
    body = b"[" + b"0," * (size // 2 - 1) + b"0]"
    counts: dict[str, int] = {}
    lock = threading.Lock()

    def one() -> None:
        while not stop.is_set():
            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
            try:
                conn.request(
                    "PUT", "/api/v1/mode", body=body, headers={"Content-Type": "application/json"}
                )
                status = str(conn.getresponse().status)
            except (OSError, http.client.HTTPException) as exc:
                status = type(exc).__name__
            finally:
                conn.close()
            with lock:
                counts[status] = counts.get(status, 0) + 1

    threads = [threading.Thread(target=one, daemon=True) for _ in range(clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    out.put(counts)


def _websockets(port: int, n: int, stop: Any, out: Any) -> None:
    """``n`` telemetry websockets with the viewer token, each reading (and dropping) frames."""
    import websockets

    async def main() -> dict[str, int]:
        frames = [0]
        opened = [0]

        async def one(i: int) -> None:
            url = f"ws://127.0.0.1:{port}/api/v1/ws/telemetry?token={VIEWER}&session=bench{i}"
            async with websockets.connect(url, max_size=2**22, open_timeout=60) as ws:
                opened[0] += 1
                while not stop.is_set():
                    with contextlib.suppress(TimeoutError):
                        await asyncio.wait_for(ws.recv(), 0.5)
                        frames[0] += 1

        results = await asyncio.gather(*(one(i) for i in range(n)), return_exceptions=True)
        errors = sum(1 for r in results if isinstance(r, BaseException))
        return {"opened": opened[0], "frames": frames[0], "errors": errors}

    out.put(asyncio.run(main()))


def _operator(port: int, stop: Any, out: Any) -> None:
    """An operator sending mode commands (each audited) back to back until ``stop``."""
    headers = {
        "Authorization": f"Bearer {OPERATOR}",
        "X-Tether-Session": "bench-operator",
        "Content-Type": "application/json",
    }
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    counts: dict[str, int] = {}
    latencies: list[float] = []
    while not stop.is_set():
        t0 = time.monotonic()
        try:
            conn.request("PUT", "/api/v1/mode", body=b'{"mode": "hold"}', headers=headers)
            resp = conn.getresponse()
            resp.read()
            status = str(resp.status)
        except (OSError, http.client.HTTPException) as exc:
            status = type(exc).__name__
            conn.close()
            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        latencies.append(time.monotonic() - t0)
        counts[status] = counts.get(status, 0) + 1
    conn.close()
    out.put({"counts": counts, "latency_max_s": max(latencies, default=float("nan"))})


# ------------------------------------------------------------------------------------------------
# the orchestrator
# ------------------------------------------------------------------------------------------------


class Server:
    def __init__(self, args: argparse.Namespace, data_dir: Path) -> None:
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        cmd = [
            sys.executable,
            str(Path(__file__).resolve()),
            "--serve",
            "--port",
            str(self.port),
            "--viewer-port",
            str(free_port()),
            "--data-dir",
            str(data_dir),
            "--loop-hz",
            str(args.loop_hz),
        ]
        if args.no_viewer:
            cmd.append("--no-viewer")
        if args.body_limit is not None:
            cmd += ["--body-limit", str(args.body_limit)]
        if args.switch_interval is not None:
            cmd += ["--switch-interval", str(args.switch_interval)]
        cmd += ["--rt-priority", str(args.rt_priority)]
        if args.sample_stalls:
            cmd.append("--sample-stalls")
        cmd += ["--isolation", args.isolation]
        env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}
        self.proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=sys.stderr)

    def get(self, path: str, timeout_s: float = 120.0) -> Any:
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=timeout_s)
        try:
            conn.request("GET", path, headers=BENCH_HEADERS)
            resp = conn.getresponse()
            data = resp.read()
            if resp.status != 200:
                raise RuntimeError(f"GET {path}: {resp.status} {data[:200]!r}")
            return json.loads(data)
        finally:
            conn.close()

    def post(self, path: str) -> Any:
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=120)
        try:
            conn.request("POST", path, headers=BENCH_HEADERS)
            resp = conn.getresponse()
            data = resp.read()
            if resp.status != 200:
                raise RuntimeError(f"POST {path}: {resp.status} {data[:200]!r}")
            return json.loads(data)
        finally:
            conn.close()

    def wait_ready(self, timeout_s: float) -> float:
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout_s:
            if self.proc.poll() is not None:
                raise RuntimeError(f"the server exited with code {self.proc.returncode}")
            with contextlib.suppress(OSError, RuntimeError, ValueError):
                if self.get("/api/v1/health", timeout_s=2.0).get("seq", -1) >= 0:
                    return time.monotonic() - t0
            time.sleep(0.1)
        raise TimeoutError(f"the server did not answer /api/v1/health in {timeout_s:g} s")

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def _attack(name: str, port: int, stop: Any, out: Any) -> list[Any]:
    ctx = mp.get_context("spawn")
    procs: list[Any] = []
    if name in ("a5", "a50"):
        size = (5 if name == "a5" else 50) * 1024 * 1024
        procs.append(ctx.Process(target=_body_sender, args=(port, size, stop, out, 2)))
    elif name == "b":
        procs.append(ctx.Process(target=_websockets, args=(port, 200, stop, out)))
    elif name == "c":
        procs.append(ctx.Process(target=_operator, args=(port, stop, out)))
    for p in procs:
        p.start()
    return procs


def run_scenario(srv: Server, name: str, seconds: float, loop_hz: float) -> dict[str, Any]:
    ctx = mp.get_context("spawn")
    stop = ctx.Event()
    out = ctx.Queue()
    if name == "c":
        srv.post("/api/v1/bench/audit-stall?stall_s=0.5")
    mark0 = srv.get("/api/v1/bench/probe?since=1000000000")
    procs = _attack(name, srv.port, stop, out)
    time.sleep(seconds)
    stop.set()
    attacker: list[Any] = []
    deadline = time.monotonic() + 120
    for p in procs:
        while p.is_alive() and time.monotonic() < deadline:
            with contextlib.suppress(Exception):
                attacker.append(out.get(timeout=0.5))
        p.join(timeout=max(0.0, deadline - time.monotonic()))
        if p.is_alive():
            p.terminate()
    while True:
        try:
            attacker.append(out.get_nowait())
        except Exception:
            break
    mark1 = srv.get(f"/api/v1/bench/probe?since={mark0['n']}", timeout_s=300)
    if name == "c":
        srv.post("/api/v1/bench/audit-stall?stall_s=0")
    m0, m1 = mark0["mono"], mark1["mono"]
    recs = [r for r in mark1["records"] if m0 <= r[4] <= m1]
    jitter = [r[2] for r in recs]
    late = [r[3] for r in recs]
    expected = (m1 - m0) * loop_hz
    period = 1.0 / loop_hz
    skipped = sum(max(0, round((b[1] - a[1]) / period) - 1) for a, b in itertools.pairwise(recs))
    pauses = [g for g in mark1["gc_pauses"] if m0 <= g[0] <= m1]
    slow = [r for r in recs if r[3] > LATE_MAX_MS]
    slow_in_gc = sum(
        1
        for r in slow
        if any(g[0] < r[4] and g[0] + g[1] / 1e3 > r[4] - r[3] / 1e3 for g in pauses)
    )
    return {
        "scenario": name,
        "what": DESCRIPTIONS[name],
        "window_s": m1 - m0,
        "ticks": len(recs),
        "expected_ticks": expected,
        "kept": len(recs) / expected if expected > 0 else float("nan"),
        "periods_skipped": skipped,
        "jitter_p50_ms": percentile(jitter, 50),
        "jitter_p99_ms": percentile(jitter, 99),
        "jitter_max_ms": max(jitter, default=float("nan")),
        "late_p99_ms": percentile(late, 99),
        "late_max_ms": max(late, default=float("nan")),
        "gc_pauses": len(pauses),
        "gc_max_ms": max((g[1] for g in pauses), default=0.0),
        "gc_total_ms": sum(g[1] for g in pauses),
        "late_ticks": len(slow),
        "late_ticks_during_gc": slow_in_gc,
        "stalls": [x for x in mark1["stalls"] if m0 <= x[0] <= m1],
        "attacker": attacker,
    }


def judge(row: dict[str, Any], idle_p99_ms: float) -> dict[str, Any]:
    ratio = row["jitter_p99_ms"] / idle_p99_ms if idle_p99_ms > 0 else float("inf")
    checks = {
        "kept": row["kept"] >= KEPT_MIN,
        "jitter_ratio": ratio <= JITTER_RATIO_MAX,
        "late_max": row["late_max_ms"] <= LATE_MAX_MS,
    }
    return {**row, "jitter_ratio": ratio, "checks": checks, "pass": all(checks.values())}


def attack_main(args: argparse.Namespace) -> int:
    from app.cli.bench import QUICK_NOTE, exit_code

    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="loop-attack-") as tmp:
        srv = Server(args, Path(tmp))
        try:
            ready_s = srv.wait_ready(args.start_timeout)
            time.sleep(args.settle)
            names = [n for n in args.scenarios if n != "idle"]
            for name in ["idle", *names, "idle_end"]:
                row = run_scenario(srv, name, args.seconds, args.loop_hz)
                rows.append(row)
                if not args.json:
                    print(
                        f"  ran {name}: {row['ticks']} ticks, jitter p99 "
                        f"{row['jitter_p99_ms']:.2f} ms, late max {row['late_max_ms']:.1f} ms",
                        file=sys.stderr,
                        flush=True,
                    )
            loop = srv.get("/api/v1/bench/loop")
        finally:
            srv.close()
    idle = rows[0]
    judged = [judge(r, idle["jitter_p99_ms"]) for r in rows[1:] if r["scenario"] != "idle_end"]
    summary = {
        "loop_hz": args.loop_hz,
        "seconds": args.seconds,
        "body_limit": args.body_limit,
        "switch_interval_s": args.switch_interval,
        "rt_priority": args.rt_priority,
        "isolation": args.isolation,
        "viewer": not args.no_viewer,
        "server_ready_s": ready_s,
        "idle": idle,
        "idle_end": rows[-1],
        "scenarios": judged,
        "runtime_loop_stats": loop,
        "targets": {
            "kept_min": KEPT_MIN,
            "jitter_p99_ratio_max": JITTER_RATIO_MAX,
            "late_max_ms": LATE_MAX_MS,
        },
        "pass": all(r["pass"] for r in judged),
    }
    if args.quick:
        summary["quick"] = True
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        _print_table(summary)
    if args.quick:
        print(QUICK_NOTE, file=sys.stderr if args.json else sys.stdout)
    return exit_code(summary["pass"], args.quick)


def _print_table(s: dict[str, Any]) -> None:
    print(
        f"loop {s['loop_hz']:g} Hz, {s['seconds']:g} s per scenario, 3D view "
        f"{'on' if s['viewer'] else 'off'}, body limit {s['body_limit'] or 'none'}, switch "
        f"interval {s['switch_interval_s'] or 'default'}, "
        f"SCHED_FIFO {s.get('rt_priority') or 'no'}, loop in its own {s.get('isolation', 'thread')}"
    )
    print(
        f"{'scenario':<48} {'kept':>7} {'jit p50':>8} {'jit p99':>8} {'ratio':>6} "
        f"{'jit max':>8} {'late max':>9}  result   (ms)"
    )

    def line(r: dict[str, Any], verdict: str) -> str:
        ratio = f"{r['jitter_ratio']:6.2f}" if "jitter_ratio" in r else f"{'':>6}"
        return (
            f"{r['what']:<48} {100 * r['kept']:6.1f}% {r['jitter_p50_ms']:8.2f} "
            f"{r['jitter_p99_ms']:8.2f} {ratio} {r['jitter_max_ms']:8.1f} "
            f"{r['late_max_ms']:9.1f}  {verdict}"
        )

    print(line(s["idle"], "baseline"))
    for r in s["scenarios"]:
        failed = [k for k, ok in r["checks"].items() if not ok]
        print(line(r, "PASS" if r["pass"] else "FAIL " + ",".join(failed)))
    print(line(s["idle_end"], "(drift)"))
    t = s["targets"]
    print(
        f"targets: kept >= {100 * t['kept_min']:g} %, jitter p99 <= {t['jitter_p99_ratio_max']:g}"
        f"x idle, late max <= {t['late_max_ms']:g} ms: {'PASS' if s['pass'] else 'FAIL'}"
    )
    for r in [s["idle"], *s["scenarios"], s["idle_end"]]:
        print(
            f"  {r['scenario']}: {r['gc_pauses']} GC pauses (max {r['gc_max_ms']:.1f} ms, total "
            f"{r['gc_total_ms']:.0f} ms); ticks later than {LATE_MAX_MS:g} ms: {r['late_ticks']}, "
            f"{r['late_ticks_during_gc']} of them during a GC pause"
        )
    for r in s["scenarios"]:
        if r["attacker"]:
            print(f"  {r['scenario']}: attacker {r['attacker']}")


# ------------------------------------------------------------------------------------------------
# the design probe: a bare loop in a thread or in a process, next to a GIL-holding main thread
# ------------------------------------------------------------------------------------------------


def _bare_loop(
    hz: float, seconds: float, started: Any, out: Any, switch: float | None, rt: int
) -> None:
    if switch is not None:
        sys.setswitchinterval(switch)
    if rt:
        os.sched_setscheduler(threading.get_native_id(), os.SCHED_FIFO, os.sched_param(rt))
    period = 1.0 / hz
    late: list[float] = []
    n = int(seconds * hz)
    started.set()
    t0 = time.monotonic()
    k = 1
    while k <= n:
        deadline = t0 + k * period
        delay = deadline - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        now = time.monotonic()
        late.append((now - deadline) * 1e3)
        # a tick's worth of Python (about 1 ms), then skip the periods that passed
        x = 0
        for i in range(20000):
            x += i
        k = max(k + 1, int((time.monotonic() - t0) / period) + 1)
    out.put({"late": late, "expected": n})


def _hog(kind: str, stop: threading.Event) -> None:
    if kind == "json5":
        doc = b"[" + b"0," * (5 * 1024 * 1024 // 2 - 1) + b"0]"
        while not stop.is_set():
            json.loads(doc)
    elif kind == "json64k":
        doc = b"[" + b"0," * (64 * 1024 // 2 - 1) + b"0]"
        while not stop.is_set():
            json.loads(doc)
    elif kind == "python":
        while not stop.is_set():
            x = 0
            for i in range(100000):
                x += i
    elif kind == "stall":
        while not stop.is_set():
            time.sleep(0.5)
    # "none": nothing


def probe_case(
    design: str, hog: str, seconds: float, switch: float | None, rt: int, hz: float = 25.0
) -> dict[str, Any]:
    old = sys.getswitchinterval()
    if switch is not None:
        sys.setswitchinterval(switch)
    stop = threading.Event()
    try:
        if design == "thread":
            import queue

            q: Any = queue.Queue()
            started: Any = threading.Event()
            worker: Any = threading.Thread(
                target=_bare_loop, args=(hz, seconds, started, q, None, rt)
            )
        else:
            ctx = mp.get_context("spawn")
            q = ctx.Queue()
            started = ctx.Event()
            worker = ctx.Process(target=_bare_loop, args=(hz, seconds, started, q, switch, rt))
        worker.start()
        started.wait(60)
        hog_thread = threading.Thread(target=_hog, args=(hog, stop), daemon=True)
        hog_thread.start()
        result = q.get(timeout=seconds + 120)
        worker.join(timeout=30)
    finally:
        stop.set()
        sys.setswitchinterval(old)
    late = result["late"]
    return {
        "design": design,
        "hog": hog,
        "switch_interval_s": switch if switch is not None else old,
        "rt_priority": rt,
        "kept": len(late) / result["expected"],
        "jitter_p99_ms": percentile(late, 99),
        "jitter_max_ms": max(late, default=float("nan")),
    }


def probe_main(args: argparse.Namespace) -> int:
    from app.cli.bench import QUICK_NOTE

    rows = []
    hogs = ("none", "python", "stall", "json64k", "json5")
    cases: list[tuple[str, float | None]] = [
        ("thread", None),
        ("thread", 0.001),
        ("thread", 0.0002),
        ("process", None),
    ]
    for design, switch in cases:
        for hog in hogs:
            row = probe_case(design, hog, args.seconds, switch, args.rt_priority)
            rows.append(row)
            if not args.json:
                print(
                    f"{design:<8} switch {row['switch_interval_s'] * 1e3:5.2f} ms  "
                    f"{hog:<8} kept {100 * row['kept']:6.1f}%  jitter p99 "
                    f"{row['jitter_p99_ms']:8.2f} ms  max {row['jitter_max_ms']:8.1f} ms",
                    flush=True,
                )
    if args.json:
        print(json.dumps(rows, indent=2))
    if args.quick:
        print(QUICK_NOTE, file=sys.stderr if args.json else sys.stdout)
    return 0


def main(argv: list[str] | None = None) -> int:
    from app.cli.bench import add_quick_argument, apply_quick

    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="per scenario")
    ap.add_argument("--loop-hz", type=float, default=25.0)
    ap.add_argument("--scenarios", nargs="+", choices=SCENARIOS, default=list(SCENARIOS))
    ap.add_argument("--no-viewer", action="store_true", help="without the viser 3D view")
    ap.add_argument("--body-limit", type=int, default=None, metavar="BYTES")
    ap.add_argument("--switch-interval", type=float, default=None, metavar="S")
    ap.add_argument(
        "--rt-priority",
        type=int,
        default=10,
        metavar="N",
        help="SCHED_FIFO N for the loop (its process, its thread, or the whole server for an "
        "inline loop); 0: the default scheduler",
    )
    ap.add_argument(
        "--sample-stalls",
        action="store_true",
        help="note where the server's threads are when a 5 ms sampler wakes 30 ms late",
    )
    ap.add_argument(
        "--isolation",
        choices=("thread", "process"),
        default="process",
        help="the loop in its own thread (the console's default) or its own process",
    )
    ap.add_argument("--settle", type=float, default=3.0, help="seconds after start-up")
    ap.add_argument("--start-timeout", type=float, default=300.0)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--probe", action="store_true", help="the thread/process design probe")
    # the server subprocess
    ap.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--port", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--viewer-port", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--data-dir", default="", help=argparse.SUPPRESS)
    add_quick_argument(ap, seconds=2.0, settle=1.0)
    args = ap.parse_args(argv)
    apply_quick(args)
    if args.serve:
        return _serve(args)
    if args.probe:
        return probe_main(args)
    return attack_main(args)


if __name__ == "__main__":
    raise SystemExit(main())
