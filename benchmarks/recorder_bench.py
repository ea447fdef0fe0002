"""Recorder benchmark (issue 7, Performance): ticks per second persisted, and the loop's
jitter at 100 Hz with recording on versus off.

1. Throughput: real snapshots of the simulated plant (a lock-step run of
   ``build_sim_runtime``) are fed to ``Recorder.record`` as fast as possible (sequence numbers
   renumbered to stay unique); the figure is rows committed per second of wall time, from the
   first ``record`` to the last commit. Target: >= 50 x 100 Hz = 5000 ticks/s.
2. Jitter: the simulated plant in real time at 100 Hz, ``--rounds`` pairs of ``--duration``
   second runs without and with a Recorder observer (alternating which goes first); period
   jitter (lateness after the deadline) and tick compute from the runtime's own LoopStats,
   medians over the runs, plus overruns.

    .venv/bin/python benchmarks/recorder_bench.py [--ticks 100000] [--duration 10] [--rounds 3]
        [--json] [--quick]

``--quick``: 10000 ticks, one pair of 2 s jitter runs (off and on); the exit code does not
judge the targets (it is 0 here anyway).
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from app.cli.bench import QUICK_NOTE, add_quick_argument, apply_quick
from app.recording.recorder import Recorder
from app.runtime.api import RuntimeSnapshot
from app.runtime.factory import build_sim_runtime
from controller.commands import Mode, SetMode


async def _sim_snapshots(n: int) -> list[RuntimeSnapshot]:
    rt = build_sim_runtime(lockstep=True, loop_hz=100.0)
    out: list[RuntimeSnapshot] = []
    rt.add_observer(out.append)
    rt.post(SetMode(Mode.GAP, source="bench"))
    await rt.run_ticks(n)
    await rt.stop()
    return out


def throughput(ticks: int, data_dir: Path) -> dict[str, Any]:
    base = asyncio.run(_sim_snapshots(1000))
    rec = Recorder(data_dir, plant_kind="sim", loop_hz=100.0, capacity=ticks + 1)
    rec.start()
    t0 = time.perf_counter()
    record_s = 0.0
    for k in range(ticks):
        snap = dataclasses.replace(base[k % len(base)], seq=k)  # not timed: the loop's own work
        r0 = time.perf_counter()
        rec.record(snap)
        record_s += time.perf_counter() - r0
    ok = rec.flush(600.0)
    elapsed = time.perf_counter() - t0
    rec.close()
    h = rec.health()
    return {
        "ticks": ticks,
        "committed": h.written,
        "flushed": ok,
        "seconds": round(elapsed, 3),
        "ticks_per_s": round(h.written / elapsed),
        "x_100hz": round(h.written / elapsed / 100.0, 1),
        "record_call_us_mean": round(record_s / ticks * 1e6, 2),
        "batches": h.batches,
        "max_batch": h.max_batch,
        "db_mb": round((data_dir / "recordings.sqlite3").stat().st_size / 1e6, 1),
    }


async def _jitter_run(duration_s: float, recorder: Recorder | None) -> dict[str, Any]:
    rt = build_sim_runtime(loop_hz=100.0)
    if recorder is not None:
        rt.add_observer(recorder.record)
    await rt.start()
    await rt.submit(SetMode(Mode.GAP, source="bench"))
    await asyncio.sleep(duration_s)
    stats = rt.latest().loop
    await rt.stop()
    return {
        "ticks": stats.ticks,
        "overruns": stats.overruns,
        "jitter_p50_ms": round(stats.period_jitter_p50_ms, 3),
        "jitter_p99_ms": round(stats.period_jitter_p99_ms, 3),
        "jitter_max_ms": round(stats.period_jitter_max_ms, 3),
        "compute_p50_ms": round(stats.tick_compute_p50_ms, 3),
        "compute_p99_ms": round(stats.tick_compute_p99_ms, 3),
    }


def jitter(duration_s: float, data_dir: Path, rounds: int) -> dict[str, Any]:
    """``rounds`` pairs of runs, alternating which goes first (the machine's load drifts)."""
    runs: dict[str, list[dict[str, Any]]] = {"off": [], "on": []}
    for i in range(rounds):
        order = ("off", "on") if i % 2 == 0 else ("on", "off")
        for kind in order:
            if kind == "off":
                runs["off"].append(asyncio.run(_jitter_run(duration_s, None)))
                continue
            rec = Recorder(data_dir, plant_kind="sim", loop_hz=100.0)
            rec.start()
            r = asyncio.run(_jitter_run(duration_s, rec))
            rec.close()
            r["recorded"] = rec.health().written
            r["dropped"] = rec.health().dropped
            runs["on"].append(r)
    out: dict[str, Any] = {"runs": runs}
    for kind in ("off", "on"):
        for key in ("jitter_p50_ms", "jitter_p99_ms", "jitter_max_ms", "compute_p99_ms"):
            out.setdefault(kind, {})[key] = statistics.median(r[key] for r in runs[kind])
        out[kind]["overruns"] = sum(r["overruns"] for r in runs[kind])
        out[kind]["ticks"] = sum(r["ticks"] for r in runs[kind])
    out["on"]["dropped"] = sum(r["dropped"] for r in runs["on"])
    out["on"]["recorded"] = sum(r["recorded"] for r in runs["on"])
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=100_000)
    parser.add_argument("--duration", type=float, default=10.0, help="seconds per jitter run")
    parser.add_argument("--rounds", type=int, default=3, help="pairs of runs (off/on)")
    parser.add_argument("--json", action="store_true")
    add_quick_argument(parser, ticks=10_000, duration=2.0, rounds=1)
    args = parser.parse_args(argv)
    quick = apply_quick(args)
    with tempfile.TemporaryDirectory() as d:
        tp = throughput(args.ticks, Path(d) / "tp")
        jt = jitter(args.duration, Path(d) / "jitter", args.rounds)
    result: dict[str, Any] = {"throughput": tp, "jitter_100hz": jt}
    if quick:
        result["quick"] = True
    if args.json:
        print(json.dumps(result, indent=2))
        if quick:
            print(QUICK_NOTE, file=sys.stderr)
        return 0
    print(f"throughput: {tp['committed']} ticks in {tp['seconds']} s = {tp['ticks_per_s']} "
          f"ticks/s ({tp['x_100hz']} x the 100 Hz loop; target >= 50 x); record() "
          f"{tp['record_call_us_mean']} us/call; {tp['batches']} batches (max "
          f"{tp['max_batch']}); {tp['db_mb']} MB")  # fmt: skip
    print(f"100 Hz loop, simulated plant, {args.rounds} x {args.duration:g} s each "
          "(median over the runs):")  # fmt: skip
    for k in ("off", "on"):
        j = jt[k]
        each = ", ".join(f"{r['jitter_p99_ms']:.2f}" for r in jt["runs"][k])
        extra = f"; {j['recorded']} recorded, {j['dropped']} dropped" if k == "on" else ""
        print(f"  recording {k:>3}: jitter p50 {j['jitter_p50_ms']:.3f} / p99 "
              f"{j['jitter_p99_ms']:.3f} (runs: {each}) / max {j['jitter_max_ms']:.2f} ms; "
              f"compute p99 {j['compute_p99_ms']:.3f} ms; {j['overruns']} overruns in "
              f"{j['ticks']} ticks{extra}")  # fmt: skip
    if quick:
        print(QUICK_NOTE)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
