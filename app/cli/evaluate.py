"""`tetherctl evaluate`: every feeder mode on every paper trajectory in the plant (Sections 3.5, 5).

The pipeline is :mod:`app.evaluation` (cases, runs, scores, claims, report; figures by
:mod:`app.plotting`): each (trajectory, mode) run is the real runtime on the lock-step clock,
in ``--jobs`` processes under a progress bar, plus one untethered reference per trajectory.
Writes ``DIR/report.json``, ``DIR/report.md`` and the PNG figures; prints the summary tables
and the paper's conclusions, each stated true/false from the numbers (``--json``: the
report.json document instead).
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


HELP = "every feeder mode on every paper trajectory (3.5, 5)"


def add_parser(subparsers: Any) -> None:
    parser = add_command(subparsers, "evaluate", HELP, run)
    parser.add_argument("--out", required=True, type=Path, help="output directory")
    parser.add_argument(
        "--jobs",
        type=int,
        default=min(2, os.cpu_count() or 1),
        help="parallel processes (default: 2)",
    )
    parser.add_argument(
        "--trajectories",
        nargs="+",
        default=list(TRAJECTORY_NAMES),
        help=f"trajectories to run (default: all of {', '.join(TRAJECTORY_NAMES)})",
    )
    parser.add_argument(
        "--modes",
        nargs="+",
        default=None,
        help="modes to run on every selected trajectory (default: the simulation modes on "
        "complex, the experiment modes on linear and s_curve)",
    )
    parser.add_argument("--seed", type=int, default=0, help="plant seed (sensor noise)")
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


def run(args: argparse.Namespace) -> int:
    from app.evaluation.pipeline import evaluate
    from app.evaluation.report import summary_markdown

    if args.jobs < 1:
        raise UsageError(f"--jobs: must be >= 1, got {args.jobs}")
    cases = plan(args.trajectories, args.modes)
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
