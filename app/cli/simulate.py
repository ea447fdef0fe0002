"""``tetherctl simulate``: run the simulated plant on a scenario file (scripted ROV commands,
the feeder as the scenario sets it: braked = fixed length by default) and write a CSV time
series, a PNG plot and a printed summary (the run: :mod:`app.evaluation.simulate`; the plot:
:func:`app.plotting.plant_figure`)."""

from __future__ import annotations

import argparse
import csv
import math
import time
from pathlib import Path
from typing import Any

from app.cli.common import UsageError, add_command, print_json

HELP = "run the simulated plant on a scenario: CSV, plot, summary"


def add_parser(subparsers: Any) -> None:
    parser = add_command(subparsers, "simulate", HELP, run)
    parser.add_argument("--scenario", type=Path, help="scenario TOML file (see docs/plant.md)")
    parser.add_argument(
        "--preset",
        choices=("section_3_3", "section_3_3_step", "evaluation"),
        help="a built-in scenario instead of a file (section_3_3_step: 0.4 m/s for 7 s at 11 s)",
    )
    parser.add_argument("--duration", type=float, default=30.0, help="simulated seconds")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("--sample-period", type=float, default=0.04, help="CSV row period (s)")
    parser.add_argument("--no-plot", action="store_true", help="skip the PNG")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")


def _scenario(args: argparse.Namespace) -> Any:
    from hardware.sim import scenario as sc

    if (args.scenario is None) == (args.preset is None):
        raise UsageError("--scenario: give exactly one of --scenario FILE or --preset NAME")
    if args.preset == "section_3_3":
        return sc.section_3_3()
    if args.preset == "section_3_3_step":
        return sc.section_3_3(rov_script=sc.step_script())
    if args.preset == "evaluation":
        return sc.evaluation()
    try:
        return sc.load_scenario(args.scenario)
    except sc.ScenarioError as exc:
        raise UsageError(f"--scenario: {exc}") from exc


def run(args: argparse.Namespace) -> int:
    from app.evaluation.simulate import COLUMNS, simulate, summary
    from app.plotting import plant_figure

    if not (math.isfinite(args.duration) and 0.0 < args.duration <= 86400.0):
        raise UsageError(f"--duration: must be in (0, 86400] s, got {args.duration}")
    if not (math.isfinite(args.sample_period) and 0.001 <= args.sample_period <= 10.0):
        raise UsageError(f"--sample-period: must be in [0.001, 10] s, got {args.sample_period}")
    scenario = _scenario(args)
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out: cannot create {args.out} ({exc.strerror})") from exc
    w0 = time.perf_counter()
    rows = simulate(scenario, args.duration, args.sample_period)
    wall = time.perf_counter() - w0
    csv_path = args.out / "plant.csv"
    with csv_path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=[*COLUMNS, "segment_length_error"])
        writer.writeheader()
        writer.writerows(rows)
    name = str(args.scenario) if args.scenario is not None else args.preset
    if not args.no_plot:
        plant_figure(args.out / "plant.png", rows, f"tetherctl simulate: {name}")
    s = summary(rows)
    if args.json:
        print_json(
            {
                "scenario": name,
                "duration_s": args.duration,
                "wall_s": wall,
                "real_time_factor": args.duration / wall,
                "vehicle": scenario.vehicle,
                "compliant": scenario.compliant,
                "feeder_initial": scenario.feeder_initial,
                **s,
                "csv": str(csv_path),
                "plot": None if args.no_plot else str(args.out / "plant.png"),
            }
        )
        return 0
    print(
        f"scenario {name}: {args.duration:g} s simulated in {wall:.2f} s "
        f"({args.duration / wall:.0f}x real time, incl. JIT)"
    )
    print(
        f"  vehicle {scenario.vehicle}, compliant {scenario.compliant}, feeder "
        f"{scenario.feeder_initial}, deployed {s['deployed_length_start_m']:.3f} -> "
        f"{s['deployed_length_end_m']:.3f} m"
    )
    if s["true_gap_min_m"] is not None:
        print(
            f"  true gap min {s['true_gap_min_m']:.3f} / mean {s['true_gap_mean_m']:.3f} / "
            f"max {s['true_gap_max_m']:.3f} m"
        )
    print(
        f"  pull max {s['pull_max_n']:.3f} N, ROV travelled to "
        f"x {s['rov_x_end_m']:.2f} m, max segment length error "
        f"{s['segment_length_error_end']:.2e}"
    )
    print(f"  wrote {csv_path}" + ("" if args.no_plot else f" and {args.out / 'plant.png'}"))
    return 0
