"""``tetherctl bench plant|loop``: the performance benchmarks (the measuring code is in
:mod:`app.evaluation.bench_plant` and :mod:`app.evaluation.bench_loop`).

* ``plant`` (issue 3): the simulated plant's real-time factor on the evaluation and stress
  cases, startup (numba cache warm and cold) and peak memory.
* ``loop``: the runtime's period jitter in real time with the plant, against a bare asyncio
  loop measured in the same run.

Exit code 0 when every target was met, 1 when one was missed, 2 for a bad option.
"""

from __future__ import annotations

import argparse
from typing import Any

from app.cli.common import UsageError, add_command

HELP = "performance benchmarks: plant real-time factor, loop jitter"
PLANT_HELP = "simulated plant: real-time factor, startup, peak memory (issue 3)"
LOOP_HELP = "runtime loop period jitter with the plant"


def add_parser(subparsers: Any) -> None:
    parser = add_command(subparsers, "bench", HELP)
    targets = parser.add_subparsers(dest="target", metavar="TARGET", required=True)
    plant_add_arguments(add_command(targets, "plant", PLANT_HELP, plant_run))
    loop_add_arguments(add_command(targets, "loop", LOOP_HELP, loop_run))


# ------------------------------------------------------------------------------------------
# plant
# ------------------------------------------------------------------------------------------


def plant_add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=float, default=20.0, help="simulated s per repeat")
    parser.add_argument("--repeats", type=int, default=3, help="best of N")
    parser.add_argument("--no-cold", action="store_true", help="skip the cold-cache startup")
    parser.add_argument("--vehicle", choices=("auto", "rov", "kinematic"), default="auto")
    parser.add_argument("--json", action="store_true", help="print the results as JSON")


def plant_run(args: argparse.Namespace) -> int:
    import json

    from app.evaluation.bench_plant import bench_plant, targets_met

    if not 0.0 < args.duration <= 3600.0:
        raise UsageError(f"--duration: must be in (0, 3600] s, got {args.duration}")
    if not 1 <= args.repeats <= 100:
        raise UsageError(f"--repeats: must be in [1, 100], got {args.repeats}")
    lines: list[str] = []
    res = bench_plant(
        args.duration,
        args.repeats,
        cold=not args.no_cold,
        vehicle=args.vehicle,
        out=lines.append if args.json else print,
    )
    if args.json:
        print(json.dumps(res, indent=2, sort_keys=True))
    return 0 if targets_met(res) else 1


# ------------------------------------------------------------------------------------------
# loop
# ------------------------------------------------------------------------------------------


def loop_add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=float, default=20.0, help="seconds per rate")
    parser.add_argument("--rates", type=float, nargs="+", default=[25.0, 100.0])
    parser.add_argument(
        "--spin",
        type=float,
        default=0.0,
        help="busy-wait the last SPIN seconds before each deadline",
    )
    parser.add_argument(
        "--rt-priority",
        type=int,
        default=0,
        help="run under SCHED_FIFO at this priority (needs CAP_SYS_NICE; 0: default)",
    )
    parser.add_argument("--json", action="store_true", help="print the results as JSON")


def loop_run(args: argparse.Namespace) -> int:
    import json

    from app.evaluation.bench_loop import bench_loop, targets_met

    if not args.duration > 0.0:
        raise UsageError(f"--duration: must be > 0, got {args.duration}")
    if any(not 0.0 < r <= 1000.0 for r in args.rates):
        raise UsageError("--rates: each rate must be in (0, 1000] Hz")
    if not 0.0 <= args.spin < 0.01:
        raise UsageError("--spin: must be in [0, 0.01) s")
    if not 0 <= args.rt_priority <= 99:
        raise UsageError("--rt-priority: must be in 0 .. 99")
    lines: list[str] = []
    res = bench_loop(
        args.duration,
        args.rates,
        args.spin,
        rt_priority=args.rt_priority,
        out=lines.append if args.json else print,
    )
    if args.json:
        print(json.dumps(res, indent=2, sort_keys=True))
    return 0 if targets_met(res) else 1
