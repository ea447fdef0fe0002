"""The loop benchmark (``tetherctl bench loop``): real-time period jitter with the plant.

``bench_loop()`` runs the real runtime on the real-time clock over the simulated plant (in the
same process, the ROV driving the complex trajectory, gap mode) at each rate for
``duration_s``, and first a bare asyncio loop that only sleeps to the same absolute deadlines
(the event loop's own wake-up jitter: the baseline, measured in the same run). Targets (issue 4,
Performance): p99 period jitter < 2 ms at 100 Hz and no overruns (the 10 min figure is run by
hand: ``python benchmarks/loop_jitter.py --duration 600``).
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np

JITTER_TARGET_P99_MS = 2.0


async def _bare_loop(loop_hz: float, duration_s: float) -> dict[str, float]:
    period = 1.0 / loop_hz
    n = max(1, int(duration_s * loop_hz))
    start = time.monotonic()
    late = np.zeros(n)
    for k in range(n):
        deadline = start + (k + 1) * period
        await asyncio.sleep(max(deadline - time.monotonic(), 0.0))
        late[k] = (time.monotonic() - deadline) * 1e3
    return {
        "period_jitter_p50_ms": float(np.percentile(late, 50)),
        "period_jitter_p99_ms": float(np.percentile(late, 99)),
        "period_jitter_max_ms": float(late.max()),
    }


async def _warm_up() -> None:
    """Compile the plant's numba kernels (first steps) outside the measured loop."""
    from app.runtime.factory import build_sim_runtime

    rt = build_sim_runtime(lockstep=True)
    await rt.run_ticks(5)
    await rt.stop()


async def _runtime_loop(loop_hz: float, duration_s: float, spin_s: float) -> dict[str, float]:
    from app.runtime.api import sim_of
    from app.runtime.clock import RealTimeClock
    from app.runtime.factory import build_sim_runtime
    from controller.commands import Mode, SetMode

    await _warm_up()
    rt = build_sim_runtime(
        loop_hz=loop_hz,
        clock=RealTimeClock(spin_s=spin_s),
        stats_window=int(duration_s * loop_hz) + 64,
    )
    await rt.start()
    try:
        await rt.submit(SetMode(Mode.GAP, source="bench"), timeout_s=2.0)
        await sim_of(rt).start_trajectory("complex")
        await asyncio.sleep(duration_s)
        stats = rt.loop_stats()
    finally:
        await rt.stop()
    return {
        "ticks": float(stats.ticks),
        "overruns": float(stats.overruns),
        "tick_errors": float(stats.tick_errors),
        "period_jitter_p50_ms": stats.period_jitter_p50_ms,
        "period_jitter_p99_ms": stats.period_jitter_p99_ms,
        "period_jitter_max_ms": stats.period_jitter_max_ms,
        "tick_compute_p50_ms": stats.tick_compute_p50_ms,
        "tick_compute_p99_ms": stats.tick_compute_p99_ms,
        "tick_compute_max_ms": stats.tick_compute_max_ms,
    }


@contextlib.contextmanager
def realtime_priority(priority: int) -> Iterator[str]:
    """SCHED_FIFO at ``priority`` for this process while inside (0: leave the scheduler
    alone). Yields a description of the policy actually in force."""
    if priority <= 0:
        yield "default scheduler"
        return
    try:
        old_policy = os.sched_getscheduler(0)
        old_param = os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError) as exc:
        yield f"default scheduler (SCHED_FIFO refused: {exc})"
        return
    try:
        yield f"SCHED_FIFO priority {priority}"
    finally:
        os.sched_setscheduler(0, old_policy, old_param)


def bench_loop(
    duration_s: float = 20.0,
    rates_hz: Sequence[float] = (25.0, 100.0),
    spin_s: float = 0.0,
    baseline_s: float = 5.0,
    rt_priority: int = 0,
    out: Callable[[str], Any] = print,
) -> dict[str, Any]:
    """Measure and print the loop's jitter at each rate against the bare-loop baseline."""
    if not duration_s > 0.0:
        raise ValueError(f"duration_s must be > 0, got {duration_s}")
    results: dict[str, Any] = {"duration_s": duration_s, "spin_s": spin_s, "rates": {}}
    with realtime_priority(rt_priority) as policy:
        out(f"scheduler: {policy}; spin {spin_s * 1e3:g} ms before each deadline")
        results["scheduler"] = policy
        for hz in rates_hz:
            _one_rate(results, hz, duration_s, spin_s, baseline_s, out)
    return results


def _one_rate(
    results: dict[str, Any],
    hz: float,
    duration_s: float,
    spin_s: float,
    baseline_s: float,
    out: Callable[[str], Any],
) -> None:
    bare = asyncio.run(_bare_loop(hz, min(baseline_s, duration_s)))
    loop = asyncio.run(_runtime_loop(hz, duration_s, spin_s))
    ratio = loop["period_jitter_p99_ms"] / max(bare["period_jitter_p99_ms"], 1e-6)
    ok = hz < 100.0 or (
        loop["period_jitter_p99_ms"] < JITTER_TARGET_P99_MS and loop["overruns"] == 0
    )
    results["rates"][f"{hz:g}"] = {
        "baseline": bare,
        "runtime": loop,
        "p99_ratio": ratio,
        "target_met": ok,  # no target below 100 Hz
    }
    out(
        f"loop {hz:5.0f} Hz, {duration_s:g} s, plant in process: "
        f"jitter p50 {loop['period_jitter_p50_ms']:.3f} / p99 "
        f"{loop['period_jitter_p99_ms']:.3f} / max {loop['period_jitter_max_ms']:.3f} ms, "
        f"compute p50 {loop['tick_compute_p50_ms']:.3f} / p99 "
        f"{loop['tick_compute_p99_ms']:.3f} / max {loop['tick_compute_max_ms']:.3f} ms, "
        f"ticks {loop['ticks']:.0f}, overruns {loop['overruns']:.0f}"
    )
    out(
        f"      baseline (bare asyncio sleep to deadlines): jitter p50 "
        f"{bare['period_jitter_p50_ms']:.3f} / p99 {bare['period_jitter_p99_ms']:.3f} / max "
        f"{bare['period_jitter_max_ms']:.3f} ms; runtime/baseline p99 = {ratio:.2f}x"
        + ("" if hz < 100.0 else f"; target p99 < 2 ms, 0 overruns: {'met' if ok else 'MISSED'}")
    )


def targets_met(results: dict[str, Any]) -> bool:
    """Every rate of :func:`bench_loop`'s results met its target."""
    return all(r["target_met"] for r in results["rates"].values())
