"""The whole evaluation: every case plus one untethered reference per trajectory, in parallel
processes (longest first) under a progress bar; then scores, figures and the report."""

from __future__ import annotations

import multiprocessing
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from app.evaluation.cases import LOOP_HZ, PASSIVE_MODES, UNTETHERED, scenario_changes
from app.evaluation.claims import conclusions
from app.evaluation.report import write_report
from app.evaluation.runs import run_case
from app.evaluation.scores import baseline_metrics, case_metrics
from controller.trajectories import TRAJECTORIES


def run_all(
    work: Sequence[tuple[str, str, int]], jobs: int, progress: bool
) -> tuple[dict[tuple[str, str], dict[str, np.ndarray]], dict[str, float]]:
    """Run every (trajectory, mode, seed): the series of each and each run's wall time."""
    from tqdm import tqdm

    results: dict[tuple[str, str], dict[str, np.ndarray]] = {}
    run_wall: dict[str, float] = {}
    bar = tqdm(total=len(work), desc="evaluate", unit="run", disable=not progress)
    if jobs > 1:
        ctx = multiprocessing.get_context("fork" if os.name == "posix" else "spawn")
        with ctx.Pool(min(jobs, len(work))) as pool:
            for traj, mode, s, wall in pool.imap_unordered(run_case, work):
                results[(traj, mode)] = s
                run_wall[f"{traj}/{mode}"] = wall
                bar.set_postfix_str(f"{traj}/{mode}")
                bar.update()
    else:
        for case in work:
            traj, mode, s, wall = run_case(case)
            results[(traj, mode)] = s
            run_wall[f"{traj}/{mode}"] = wall
            bar.set_postfix_str(f"{traj}/{mode}")
            bar.update()
    bar.close()
    return results, run_wall


def evaluate(
    out_dir: Path,
    cases: Sequence[tuple[str, str]],
    jobs: int = 2,
    seed: int = 0,
    figures: bool = True,
    progress: bool = True,
) -> dict[str, Any]:
    """Run the cases (plus one untethered reference per trajectory) and write the report.

    Returns ``runs``, ``baselines``, ``meta``, ``conclusions`` (:class:`Conclusion`) and
    ``report`` (the report.json document as written)."""
    from app.plotting import evaluation_figures

    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    trajs = list(dict.fromkeys(t for t, _m in cases))
    work = [(t, UNTETHERED, seed) for t in trajs] + [(t, m, seed) for t, m in cases]
    # longest runs first so the two processes finish together
    work.sort(key=lambda c: -TRAJECTORIES[c[0]].duration_s)
    results, run_wall = run_all(work, jobs, progress)
    runs: dict[str, dict[str, dict[str, float]]] = {}
    series: dict[str, dict[str, dict[str, np.ndarray]]] = {}
    references = {t: results[(t, UNTETHERED)] for t in trajs}
    for t, m in cases:
        runs.setdefault(t, {})[m] = case_metrics(results[(t, m)], references[t])
        series.setdefault(t, {})[m] = results[(t, m)]
    baselines = {t: baseline_metrics(r) for t, r in references.items()}
    names = (
        evaluation_figures(
            out_dir, series, references, reference_label=UNTETHERED, untargeted=PASSIVE_MODES
        )
        if figures
        else []
    )
    meta = {
        "loop_hz": LOOP_HZ,
        "seed": seed,
        "jobs": jobs,
        "runs": len(cases),
        "wall_s": time.perf_counter() - t0,
        "run_wall_s": run_wall,
        "trajectory_duration_s": {t: TRAJECTORIES[t].duration_s for t in trajs},
        "start": {f"{t}/{m}": scenario_changes(t, m) for t, m in cases},
    }
    doc = write_report(out_dir, runs, baselines, meta, names)
    return {
        "runs": runs,
        "baselines": baselines,
        "meta": meta,
        "conclusions": conclusions(runs),
        "report": doc,
    }
