"""Core tick compute time without the plant (issue 4, Performance: p99 < 1 ms).

``FeederController.tick`` in gap mode on synthetic, always-fresh inputs (the encoder swinging
+-0.6 m at a speed the motor can make, the flex counts sweeping the calibrated range, the ROV
telemetry ramping), timed per call with ``perf_counter_ns``. Baseline, measured in the same
run: the same harness (building the inputs) with a trivial function instead of the tick.

    .venv/bin/python benchmarks/tick_bench.py [--ticks 20000] [--quick]

``--quick``: 2000 ticks; the exit code does not judge the target (it is 0 here anyway).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from app.cli.bench import QUICK_NOTE, add_quick_argument, apply_quick
from controller.commands import Mode, SetMode
from controller.config import ControllerConfig
from controller.params import VSystemParams
from controller.sensing import FlexChain, FlexChainConfig
from controller.signals import (
    FeederFeedback,
    FlexSample,
    SpeedSource,
    VehicleTelemetry,
)
from controller.step import FeederController, TickInputs
from controller.vsystem import GapSpeedTable

TARGET_P99_MS = 1.0


def make_inputs(n: int, loop_hz: float = 25.0) -> list[TickInputs]:
    dt = 1.0 / loop_hz
    out = []
    for k in range(n):
        t = k * dt
        phase = 2.0 * math.pi * t / 20.0
        out.append(
            TickInputs(
                t_s=t,
                # the wheel swings +-0.61 m (at most 0.19 m/s): a count a motor can make
                feeder=FeederFeedback(t, k, int(5000 * math.sin(phase)), 2.5, 0.2, 1.0, 12.0),
                flex=FlexSample(t, k, int(1400 + 600 * math.sin(phase))),
                vehicle=VehicleTelemetry(
                    t, k, 0.2 + 0.1 * math.sin(phase), SpeedSource.MEASURED, 1.5, 0.0
                ),
                commands=(SetMode(Mode.GAP),) if k == 1 else (),
            )
        )
    return out


def time_calls(fn: Callable[[TickInputs], object], inputs: list[TickInputs]) -> np.ndarray:
    dts = np.empty(len(inputs))
    clock = time.perf_counter_ns
    for i, inp in enumerate(inputs):
        t0 = clock()
        fn(inp)
        dts[i] = clock() - t0
    return dts / 1e6  # ms


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=20000)
    add_quick_argument(parser, ticks=2000)
    args = parser.parse_args(argv)
    quick = apply_quick(args)
    table = GapSpeedTable.from_model(VSystemParams())
    controller = FeederController(ControllerConfig(), table, FlexChain(FlexChainConfig()))
    inputs = make_inputs(args.ticks)
    tick_ms = time_calls(controller.tick, inputs)
    # gap mode, possibly in an auto-release when the sweep holds the V stretched
    assert controller.mode in (Mode.GAP, Mode.RELEASE), controller.mode
    base_ms = time_calls(lambda inp: inp.t_s, inputs)
    p50, p99, mx = np.percentile(tick_ms, 50), np.percentile(tick_ms, 99), tick_ms.max()
    b50, b99 = np.percentile(base_ms, 50), np.percentile(base_ms, 99)
    print(
        f"core tick (gap mode, no plant), {args.ticks} ticks: p50 {p50:.4f} ms, "
        f"p99 {p99:.4f} ms, max {mx:.3f} ms; target p99 < {TARGET_P99_MS:g} ms: "
        f"{'met' if p99 < TARGET_P99_MS else 'MISSED'}"
    )
    print(
        f"baseline (harness, trivial call): p50 {b50:.4f} ms, p99 {b99:.4f} ms; "
        f"tick/baseline p50 = {p50 / b50:.0f}x, p99 = {p99 / b99:.0f}x"
    )
    if quick:
        print(QUICK_NOTE)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
