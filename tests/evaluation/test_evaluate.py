"""`tetherctl evaluate`: the plan, the conclusions' logic on hand-made numbers, and one short
end-to-end run through the real runtime and plant (report.json layout, report.md, figures)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from app.cli.evaluate import plan
from app.cli.main import UsageError, main
from app.evaluation import claims, pipeline, scores


def test_default_plan_and_names() -> None:
    cases = plan(["complex", "linear", "s_curve"], None)
    assert ("complex", "hybrid") in cases and ("linear", "passive_taut") in cases
    assert ("linear", "hybrid") not in cases  # simulation modes on the simulated trajectory
    assert sum(1 for _t, m in cases if m == "gap") == 3  # gap everywhere
    assert plan(["linear"], ["gap,hold"]) == [("linear", "gap"), ("linear", "hold")]
    with pytest.raises(UsageError, match="--trajectories"):
        plan(["circle"], None)
    with pytest.raises(UsageError, match="--modes"):
        plan(["linear"], ["turbo"])


def test_bad_jobs_is_a_usage_error(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert main(["evaluate", "--out", str(tmp_path), "--jobs", "0"]) == 2
    assert "--jobs" in capsys.readouterr().err


def _m(**kw: float) -> dict[str, float]:
    return kw


def test_conclusions_follow_the_numbers() -> None:
    runs = {
        "complex": {
            "gap_pd": _m(gap_rms_error_m=0.05, gap_mean_error_m=0.01, gap_min_m=0.6, gap_max_m=0.9),
            "rov_speed": _m(
                gap_rms_error_m=0.30, gap_mean_error_m=-0.25, gap_min_m=0.2, gap_max_m=1.0
            ),
            "passive": _m(
                gap_rms_error_m=0.40, gap_mean_error_m=-0.3, gap_min_m=0.16, gap_max_m=1.1
            ),
        },
        "linear": {
            "gap": _m(
                gap_rms_error_m=0.1,
                gap_min_m=0.5,
                gap_max_m=0.9,
                path_deviation_rms_m=0.2,
                yaw_deviation_rms_deg=5.0,
            ),
            "passive_taut": _m(
                gap_rms_error_m=0.3,
                gap_min_m=0.1,
                gap_max_m=1.2,
                path_deviation_rms_m=0.8,
                yaw_deviation_rms_deg=20.0,
            ),
        },
    }
    c = {x.claim.split(" ")[0]: x for x in claims.conclusions(runs)}
    assert [x.holds for x in claims.conclusions(runs)] == [True, True, True, True]
    assert "gap_pd" in c["Gap"].evidence
    # flip the numbers: each verdict must follow
    runs["complex"]["rov_speed"]["gap_mean_error_m"] = -0.015
    runs["linear"]["gap"]["path_deviation_rms_m"] = 0.9
    runs["complex"]["passive"]["gap_rms_error_m"] = 0.01
    runs["linear"]["passive_taut"].update(gap_min_m=0.6, gap_max_m=0.8)
    assert [x.holds for x in claims.conclusions(runs)] == [False, False, False, False]
    assert claims.conclusions({})[1].holds is None


def test_case_metrics_on_a_synthetic_run() -> None:
    n = 101
    t = np.linspace(0.0, 4.0, n)
    rov = np.column_stack([3.0 + 0.5 * t, np.zeros(n), np.full(n, 1.5)])
    run = {
        "t_s": t,
        "gap_m": np.full(n, 0.8),
        "gap_sensed_m": np.full(n, 0.9),
        "target_gap_m": np.full(n, 0.7),
        "line_speed_m_s": np.full(n, 0.5),
        "deployed_m": 6.0 + 0.5 * t,
        "length_encoder_m": 6.0 + 0.5 * t,
        "pull_n": np.full(n, 2.0),
        "power_w": np.full(n, 51.0),
        "vertical_thrust_n": np.full(n, 1.0),
        "yaw_rad": np.zeros(n),
        "failsafe": np.zeros(n),
        "rov_xyz_m": rov,
        "feeder_xyz_m": np.zeros((n, 3)),
        "loop_t_s": t[::5],
        "loop_min_distance_m": np.full(t[::5].size, 1.0),
        "surface_cable_m": np.zeros(t[::5].size),
        "tick_errors": np.zeros(1),
    }
    ref = {
        "t_s": t,
        "power_w": np.full(n, 50.0),
        "rov_xyz_m": rov + np.array([0.0, 0.3, 0.0]),
        "yaw_rad": np.zeros(n),
        "vertical_thrust_n": np.full(n, 0.5),
    }
    out = scores.case_metrics(run, ref)
    assert out["gap_rms_error_m"] == pytest.approx(0.1)
    assert out["gap_in_band_fraction"] == 1.0
    assert out["gap_sensor_rms_error_m"] == pytest.approx(0.1)
    assert out["extra_energy_fraction"] == pytest.approx(0.02)
    assert out["path_deviation_rms_m"] == pytest.approx(0.3)
    # excess = 6 + 0.5 t - |(3 + 0.5 t, 0, 1.5)| grows with t; at t = 4: 8 - sqrt(25 + 2.25)
    assert out["free_cable_excess_max_m"] == pytest.approx(8.0 - math.sqrt(27.25))
    assert out["feeder_speed_rms_m_s"] == pytest.approx(0.5)


def test_short_evaluation_end_to_end(tmp_path: Path) -> None:
    result = pipeline.evaluate(
        tmp_path, [("linear", "gap"), ("linear", "passive_taut")], jobs=1, progress=False
    )
    doc = json.loads((tmp_path / "report.json").read_text())
    for mode in ("gap", "passive_taut"):
        m = doc["runs"]["linear"][mode]
        for key in (
            "gap_mean_m",
            "gap_std_m",
            "gap_min_m",
            "gap_max_m",
            "gap_rms_error_m",
            "gap_in_band_fraction",
            "pull_mean_n",
            "pull_max_n",
            "extra_energy_fraction",
            "free_cable_excess_mean_m",
            "free_cable_excess_max_m",
            "loop_min_distance_m",
            "feeder_speed_rms_m_s",
            "feeder_reversals",
            "path_deviation_rms_m",
            "yaw_deviation_rms_deg",
            "depth_deviation_rms_m",
            "vertical_thrust_mean_n",
        ):
            assert isinstance(m[key], float | int), (mode, key)
        assert m["tick_errors"] == 0
        assert 0.0 <= m["gap_in_band_fraction"] <= 1.0
        assert m["length_encoder_error_max_m"] < 0.01  # encoder length tracks the plant's
    # the free-wheeling feeder moved cable, the controlled one too; the reference did not pull
    assert doc["runs"]["linear"]["passive_taut"]["deployed_length_max_m"] > 6.3
    assert doc["baselines"]["linear"]["thruster_energy_j"] > 0.0
    md = (tmp_path / "report.md").read_text()
    assert "| gap |" in md and "passive_taut" in md and "deviates the ROV" in md
    for name in result["meta"]["run_wall_s"]:
        assert name.startswith("linear/")
    for fig in ("linear_gap_speed_length.png", "linear_path.png", "linear_yaw_depth.png"):
        assert (tmp_path / fig).stat().st_size > 10_000
