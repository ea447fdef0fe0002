"""``tetherctl bench plant|loop``: the performance benchmarks (the measuring code is in
:mod:`app.evaluation.bench_plant` and :mod:`app.evaluation.bench_loop`).

* ``plant`` (issue 3): the simulated plant's real-time factor on the evaluation and stress
  cases, startup (numba cache warm and cold) and peak memory.
* ``loop``: the runtime's period jitter in real time with the plant, against a bare asyncio
  loop measured in the same run.

Exit code 0 when every target was met, 1 when one was missed, 2 for a bad option.

``--quick`` (both targets, and every script in benchmarks/, through :func:`add_quick_argument`
and :func:`apply_quick`): the same phases and cases, short, and an exit code that does not
judge targets (a short run's figures are not a measurement of the target): 0 when the
benchmark completed, whatever its figures; a crash still exits non-zero. An option given a
value other than its default keeps it (``--quick --duration 5``).
"""

from __future__ import annotations

import argparse
from typing import Any

from app.cli.common import UsageError, add_command

HELP = "performance benchmarks: plant real-time factor, loop jitter"
PLANT_HELP = "simulated plant: real-time factor, startup, peak memory (issue 3)"
LOOP_HELP = "runtime loop period jitter with the plant"
QUICK_NOTE = "quick mode: a short run, so targets are not judged (exit code 0 whatever the figures)"


def add_quick_argument(parser: argparse.ArgumentParser, **short: Any) -> None:
    """Add ``--quick``; ``short`` maps option names (dests) to the values it gives the options
    left at their defaults. Call it after those options are added."""
    shown = " ".join(f"--{name.replace('_', '-')} {value}" for name, value in short.items())
    parser.add_argument(
        "--quick",
        action="store_true",
        help=f"short run ({shown or 'same settings'}): every phase once; the exit code does "
        "not judge targets",
    )
    parser.set_defaults(quick_short={k: (parser.get_default(k), v) for k, v in short.items()})


def apply_quick(args: argparse.Namespace) -> bool:
    """With ``--quick``, give the options left at their defaults their short values; returns
    whether the run is quick."""
    if not getattr(args, "quick", False):
        return False
    for name, (default, value) in getattr(args, "quick_short", {}).items():
        if getattr(args, name) == default:
            setattr(args, name, value)
    return True


def exit_code(targets_met: bool, quick: bool) -> int:
    """0 when every target was met, 1 when one was missed; always 0 for a quick run."""
    return 0 if quick or targets_met else 1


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
    add_quick_argument(parser, duration=2.0, repeats=1)


def plant_run(args: argparse.Namespace) -> int:
    from app.evaluation.bench_plant import bench_plant, targets_met

    quick = apply_quick(args)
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
    return _report(res, targets_met(res), quick, args.json)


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
    add_quick_argument(parser, duration=2.0)


def loop_run(args: argparse.Namespace) -> int:
    from app.evaluation.bench_loop import bench_loop, targets_met

    quick = apply_quick(args)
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
    return _report(res, targets_met(res), quick, args.json)


def _report(res: dict[str, Any], met: bool, quick: bool, as_json: bool) -> int:
    import json
    import sys

    if quick:
        res["quick"] = True
    if as_json:
        print(json.dumps(res, indent=2, sort_keys=True))
    if quick:  # on stderr with --json: stdout is one JSON document
        print(QUICK_NOTE, file=sys.stderr if as_json else sys.stdout)
    return exit_code(met, quick)
