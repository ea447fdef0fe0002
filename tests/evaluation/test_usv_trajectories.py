"""The paper's trajectories with the feeder on a USV in waves against the fixed feeder
(app/evaluation/usv_trajectories.py; issue 14): the cases, the claim's logic on hand-made
numbers (it can be false), and one real pair of runs on the linear trajectory."""

from __future__ import annotations

import math

import pytest

from app.evaluation.usv_trajectories import (
    FIXED,
    ON_USV,
    TrajectoryCase,
    run_trajectory_case,
    trajectories_markdown,
    trajectory_cases,
    trajectory_conclusions,
)


def test_cases_are_each_trajectory_fixed_and_on_the_usv() -> None:
    cases = trajectory_cases(0.5, seed=3)
    assert [(c.trajectory, c.variant) for c in cases] == [
        (t, v) for t in ("complex", "linear", "s_curve") for v in (FIXED, ON_USV)
    ]
    assert all(c.wave_height_m == (0.5 if c.variant == ON_USV else 0.0) for c in cases)
    with pytest.raises(ValueError, match="wave_height_m"):
        trajectory_cases(math.nan)


def _m(band: float) -> dict[str, float]:
    return {"gap_in_band_fraction": band, "gap_rms_error_m": 0.1, "pull_max_n": 1.0}


def test_the_claim_follows_the_numbers() -> None:
    runs = {
        "linear": {FIXED: _m(0.9), ON_USV: _m(0.81)},
        "s_curve": {FIXED: _m(0.9), ON_USV: _m(0.79)},
    }
    got = {
        c.claim.split(" the ")[1].split(" ")[0]: c.holds for c in trajectory_conclusions(runs, 0.5)
    }
    assert got == {"linear": True, "s_curve": False}
    assert trajectory_conclusions({"linear": {FIXED: _m(0.9)}}, 0.5) == []  # a run missing


def test_one_real_pair_on_the_linear_trajectory() -> None:
    _, fixed = run_trajectory_case(TrajectoryCase("linear", FIXED, 0.0))
    _, usv = run_trajectory_case(TrajectoryCase("linear", ON_USV, 0.5))
    assert fixed["feeder_path_m"] == 0.0 and usv["feeder_path_m"] > 0.1  # the waves move it
    for m in (fixed, usv):
        assert 0.0 <= m["gap_in_band_fraction"] <= 1.0 and m["failsafe_fraction"] == 0.0
    assert fixed["gap_in_band_fraction"] >= 0.8  # the paper's tank run, as in the default suite
    table = trajectories_markdown({"linear": {FIXED: fixed, ON_USV: usv}})
    assert "| linear | usv_waves |" in table
