"""Wall time of the whole ``tetherctl evaluate`` (issue 4, Performance: < 60 s on 2 cores).

Runs the full evaluation (every default mode on every trajectory, untethered references,
figures) into a temporary directory with ``--jobs`` processes. Baseline, measured in the same
run: the sum of the individual runs' wall times (the serial work), so the ratio shows what the
parallel processes bought.

    .venv/bin/python benchmarks/evaluate_wall.py [--jobs 2] [--quick]

``--quick`` runs the same whole evaluation (every case: it is well under the 60 s target, so
short enough already) and says that the target is not judged (the exit code is 0 anyway).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from app.cli.bench import QUICK_NOTE, add_quick_argument, apply_quick
from app.evaluation.cases import TRAJECTORY_NAMES, cases_for
from app.evaluation.pipeline import evaluate

TARGET_S = 60.0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path, default=None, help="keep the report here")
    add_quick_argument(parser)
    args = parser.parse_args(argv)
    quick = apply_quick(args)
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out if args.out is not None else Path(tmp)
        cases = cases_for(TRAJECTORY_NAMES)
        t0 = time.perf_counter()
        result = evaluate(out, cases, jobs=args.jobs, progress=False)
        wall = time.perf_counter() - t0
    serial = sum(result["meta"]["run_wall_s"].values())
    slowest = max(result["meta"]["run_wall_s"].items(), key=lambda kv: kv[1])
    print(
        f"evaluate: {len(cases)} runs + {len(result['baselines'])} references, "
        f"{args.jobs} process(es): wall {wall:.1f} s; target < {TARGET_S:g} s: "
        f"{'met' if wall < TARGET_S else 'MISSED'}"
    )
    print(
        f"baseline (sum of the runs' own wall times, serial work): {serial:.1f} s; "
        f"speed-up {serial / wall:.2f}x; slowest run {slowest[0]} {slowest[1]:.1f} s"
    )
    if quick:
        print(QUICK_NOTE)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
