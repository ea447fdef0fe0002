"""The paper's three trajectories with the feeder on a USV in waves, against the fixed feeder
(issue 14, "Evaluation"): gap mode on `linear`, `s_curve` and `complex` (Sections 3.5, 4.3),
once with the paper's fixed feeder in calm water and once on the default simulated USV
(usv_follow on) in JONSWAP waves, through the same runs as `tetherctl evaluate`
(:func:`app.evaluation.runs.run_tethered`). Part of ``tetherctl evaluate --suite usv``:
``report.json`` ``runs["paper_trajectories"][trajectory][variant]``."""

from __future__ import annotations

import asyncio
import math
import multiprocessing
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.evaluation.cases import TRAJECTORY_NAMES
from app.evaluation.claims import Conclusion
from controller import metrics

FIXED, ON_USV = "fixed_feeder", "usv_waves"
IN_BAND_REQUIRED = 0.80  # the product's acceptance figure for gap control (the tank runs)


@dataclass(frozen=True, slots=True)
class TrajectoryCase:
    trajectory: str
    variant: str  # FIXED or ON_USV
    wave_height_m: float
    seed: int = 0


def trajectory_cases(wave_height_m: float, seed: int = 0) -> list[TrajectoryCase]:
    if not (math.isfinite(wave_height_m) and wave_height_m >= 0.0):
        raise ValueError(f"wave_height_m must be >= 0, got {wave_height_m!r}")
    return [
        TrajectoryCase(t, v, wave_height_m if v == ON_USV else 0.0, seed)
        for t in TRAJECTORY_NAMES
        for v in (FIXED, ON_USV)
    ]


def run_trajectory_case(case: TrajectoryCase) -> tuple[TrajectoryCase, dict[str, float]]:
    """One gap-mode run; its gap, pull and feeder numbers."""
    from app.evaluation.runs import run_tethered

    hs = case.wave_height_m if case.variant == ON_USV else None
    run: dict[str, Any] = asyncio.run(run_tethered(case.trajectory, "gap", case.seed, hs))
    t = run["t_s"]
    out = metrics.gap_metrics(t, run["gap_m"], run["target_gap_m"])
    out.update(metrics.pull_metrics(t, run["pull_n"]))
    out["deployed_length_max_m"] = float(np.max(run["deployed_m"]))
    out["failsafe_fraction"] = metrics.time_mean(t, run["failsafe"])
    out["feeder_path_m"] = metrics.path_length_m(run["feeder_xyz_m"])
    return case, out


def run_trajectories(
    cases: Sequence[TrajectoryCase], jobs: int
) -> dict[str, dict[str, dict[str, float]]]:
    """``{trajectory: {variant: metrics}}`` in the cases' order."""
    if jobs > 1 and len(cases) > 1:
        ctx = multiprocessing.get_context("fork" if os.name == "posix" else "spawn")
        with ctx.Pool(min(jobs, len(cases))) as pool:
            results = pool.map(run_trajectory_case, cases)
    else:
        results = [run_trajectory_case(c) for c in cases]
    out: dict[str, dict[str, dict[str, float]]] = {}
    for case, m in results:
        out.setdefault(case.trajectory, {})[case.variant] = m
    return out


def trajectory_conclusions(
    runs: dict[str, dict[str, dict[str, float]]], wave_height_m: float
) -> list[Conclusion]:
    """Gap control on a USV in waves still does its job on each of the paper's trajectories:
    in band at least the product's 80 % (the fixed feeder's own figure alongside)."""
    out = []
    for traj, variants in runs.items():
        if FIXED not in variants or ON_USV not in variants:
            continue
        fixed, usv = variants[FIXED], variants[ON_USV]
        f_band, u_band = fixed["gap_in_band_fraction"], usv["gap_in_band_fraction"]
        out.append(
            Conclusion(
                f"On a USV in {wave_height_m:g} m waves, gap control keeps the {traj} "
                f"trajectory's gap within ±0.15 m for at least {IN_BAND_REQUIRED:.0%} of the time",
                u_band >= IN_BAND_REQUIRED,
                f"{u_band:.1%} on the USV vs {f_band:.1%} with the fixed feeder in calm water "
                f"(RMS error {usv['gap_rms_error_m']:.3f} vs {fixed['gap_rms_error_m']:.3f} m; "
                f"peak pull {usv['pull_max_n']:.1f} vs {fixed['pull_max_n']:.1f} N)",
            )
        )
    return out


COLUMNS = (
    ("gap_in_band_fraction", "gap in ±0.15", "{:.1%}"),
    ("gap_rms_error_m", "gap RMS err m", "{:.3f}"),
    ("pull_mean_n", "pull mean N", "{:.2f}"),
    ("pull_max_n", "pull max N", "{:.1f}"),
    ("deployed_length_max_m", "length max m", "{:.2f}"),
    ("feeder_path_m", "feeder path m", "{:.1f}"),
)


def trajectories_markdown(runs: dict[str, dict[str, dict[str, float]]]) -> str:
    lines = ["| trajectory | feeder | " + " | ".join(h for _k, h, _f in COLUMNS) + " |"]
    lines.append("|---" * (len(COLUMNS) + 2) + "|")
    for traj, variants in runs.items():
        for variant, vals in variants.items():
            cells = [f.format(vals[k]) if math.isfinite(vals[k]) else "–" for k, _h, f in COLUMNS]
            lines.append(f"| {traj} | {variant} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
