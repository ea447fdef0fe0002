"""`tetherctl evaluate`: every feeder mode on every paper trajectory in the plant (Sections 3.5, 5).

The pipeline is :mod:`app.evaluation` (cases, runs, scores, claims, report; figures by
:mod:`app.plotting`): each (trajectory, mode) run is the real runtime on the lock-step clock,
in ``--jobs`` processes under a progress bar, plus one untethered reference per trajectory.
Writes ``DIR/report.json``, ``DIR/report.md`` and the PNG figures; prints the summary tables
and the paper's conclusions, each stated true/false from the numbers (``--json``: the
report.json document instead).

``--suite usv`` runs the seabed survey of issue 14 instead (:mod:`app.evaluation.survey`,
:mod:`app.evaluation.survey_report`): the ROV's lawn-mower pattern with the feeder anchored
(``fixed_feeder``), on a USV that follows the ROV (``usv_follow``) and on a USV that only
holds (``usv_hold``); ``--waves HS`` adds the USV runs in waves of that significant height.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from app.cli.common import UsageError, add_command, print_json
from app.evaluation.cases import TRAJECTORY_NAMES, all_modes, cases_for


def _names(value: str) -> list[str]:
    return [v.strip() for v in value.replace(",", " ").split() if v.strip()]


HELP = "every feeder mode on every paper trajectory (3.5, 5), or the USV seabed survey"
SUITES = ("default", "usv")


def add_parser(subparsers: Any) -> None:
    parser = add_command(subparsers, "evaluate", HELP, run)
    parser.add_argument("--out", required=True, type=Path, help="output directory")
    parser.add_argument(
        "--suite",
        choices=SUITES,
        default="default",
        help="default: the paper's trajectories; usv: the seabed survey of issue 14",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=min(2, os.cpu_count() or 1),
        help="parallel processes (default: 2)",
    )
    parser.add_argument(
        "--trajectories",
        nargs="+",
        default=None,
        help=f"trajectories to run (default: all of {', '.join(TRAJECTORY_NAMES)}; "
        "not with --suite usv)",
    )
    parser.add_argument(
        "--modes",
        nargs="+",
        default=None,
        help="modes to run on every selected trajectory (default: the simulation modes on "
        "complex, the experiment modes on linear and s_curve); with --suite usv: the survey "
        "modes (default: fixed_feeder usv_follow usv_hold)",
    )
    parser.add_argument(
        "--waves",
        type=float,
        default=0.0,
        metavar="HS",
        help="--suite usv: also run the USV modes in waves of significant height HS metres, "
        "and the paper's three trajectories on the USV in those waves against the fixed "
        "feeder (default 0: calm only)",
    )
    parser.add_argument(
        "--legs", type=int, default=None, help="--suite usv: the pattern's legs (default 4)"
    )
    parser.add_argument(
        "--leg-length",
        type=float,
        default=None,
        metavar="M",
        help="--suite usv: each leg's length in metres (default 70)",
    )
    parser.add_argument(
        "--seed",
        type=int,
        default=0,
        help="plant seed (sensor noise; with --suite usv also the waves)",
    )
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument(
        "--json", action="store_true", help="print the report.json document, not the summary"
    )


def plan(trajectories: Sequence[str], modes: Sequence[str] | None) -> list[tuple[str, str]]:
    """The (trajectory, mode) runs of ``--trajectories`` / ``--modes`` (names separated by
    spaces or commas); raises UsageError for unknown names."""
    trajs = [n for v in trajectories for n in _names(v)]
    bad = [t for t in trajs if t not in TRAJECTORY_NAMES]
    if bad or not trajs:
        raise UsageError(
            f"--trajectories: unknown {bad or 'empty'}; known: {', '.join(TRAJECTORY_NAMES)}"
        )
    chosen = None if modes is None else [n for v in modes for n in _names(v)]
    if chosen is not None:
        known = all_modes()
        bad = [m for m in chosen if m not in known]
        if bad or not chosen:
            raise UsageError(f"--modes: unknown {bad or 'empty'}; known: {', '.join(known)}")
    return cases_for(trajs, chosen)


def survey_plan(
    modes: Sequence[str] | None,
    waves_m: float,
    legs: int | None,
    leg_length_m: float | None,
    seed: int,
) -> list[Any]:
    """The survey's runs (``SurveyCase``) of the options; raises UsageError for bad ones."""
    import dataclasses
    import math

    from app.evaluation.survey import DEFAULT_SURVEY_MODES, SURVEY_MODES
    from app.evaluation.survey_plan import Pattern
    from app.evaluation.survey_report import survey_cases

    chosen = list(DEFAULT_SURVEY_MODES) if modes is None else [n for v in modes for n in _names(v)]
    bad = [m for m in chosen if m not in SURVEY_MODES]
    if bad or not chosen:
        raise UsageError(f"--modes: unknown {bad or 'empty'}; known: {', '.join(SURVEY_MODES)}")
    if not (math.isfinite(waves_m) and 0.0 <= waves_m <= 3.0):
        raise UsageError(f"--waves: must be within [0, 3] m, got {waves_m}")
    pattern = Pattern()
    if legs is not None:
        if not 1 <= legs <= 20:
            raise UsageError(f"--legs: must be within [1, 20], got {legs}")
        pattern = dataclasses.replace(pattern, legs=legs)
    if leg_length_m is not None:
        if not (math.isfinite(leg_length_m) and 1.0 <= leg_length_m <= 500.0):
            raise UsageError(f"--leg-length: must be within [1, 500] m, got {leg_length_m}")
        pattern = dataclasses.replace(pattern, leg_length_m=leg_length_m)
    return survey_cases(chosen, pattern, wave_height_m=waves_m, seed=seed)


def run_survey_suite(args: argparse.Namespace) -> int:
    from app.evaluation.survey_report import evaluate_survey, survey_markdown

    if args.trajectories is not None:
        raise UsageError("--trajectories: not with --suite usv (the survey has its own pattern)")
    cases = survey_plan(args.modes, args.waves, args.legs, args.leg_length, args.seed)
    result = evaluate_survey(
        args.out,
        cases,
        jobs=args.jobs,
        figures=not args.no_figures,
        progress=not args.quiet,
        paper_waves_m=args.waves if args.waves > 0.0 else None,
    )
    if args.json:
        print_json(result["report"])
        return 0
    print(survey_markdown(result["runs"]))
    if result["paper_trajectories"]:
        from app.evaluation.usv_trajectories import trajectories_markdown

        print(trajectories_markdown(result["paper_trajectories"]))
    for c in result["conclusions"]:
        verdict = {True: "TRUE", False: "FALSE", None: "n/a"}[c.holds]
        print(f"[{verdict}] {c.claim}: {c.evidence}")
    print(
        f"wrote {args.out / 'report.json'}, {args.out / 'report.md'} "
        f"({result['meta']['wall_s']:.1f} s)"
    )
    return 0


def run(args: argparse.Namespace) -> int:
    from app.evaluation.pipeline import evaluate
    from app.evaluation.report import summary_markdown

    if args.jobs < 1:
        raise UsageError(f"--jobs: must be >= 1, got {args.jobs}")
    if args.suite == "usv":
        return run_survey_suite(args)
    if args.waves != 0.0 or args.legs is not None or args.leg_length is not None:
        raise UsageError("--waves, --legs, --leg-length: only with --suite usv")
    trajectories = args.trajectories if args.trajectories is not None else TRAJECTORY_NAMES
    cases = plan(trajectories, args.modes)
    result = evaluate(
        args.out,
        cases,
        jobs=args.jobs,
        seed=args.seed,
        figures=not args.no_figures,
        progress=not args.quiet,
    )
    if args.json:
        print_json(result["report"])
        return 0
    print(summary_markdown(result["runs"]))
    for c in result["conclusions"]:
        verdict = {True: "TRUE", False: "FALSE", None: "n/a"}[c.holds]
        print(f"[{verdict}] {c.claim}: {c.evidence}")
    print(
        f"wrote {args.out / 'report.json'}, {args.out / 'report.md'} "
        f"({result['meta']['wall_s']:.1f} s)"
    )
    return 0
