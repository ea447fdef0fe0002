"""The seabed survey of ``tetherctl evaluate --suite usv`` (issue 14): the lawn-mower pattern
and the guidance law against analytic truth (a leg's heading, the chord on a turn), the
coverage metric on hand-computed tracks, the claims' logic on hand-made numbers, and one
short survey end to end through the real runtime and plant."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from app.cli.main import UsageError, main
from app.evaluation.survey_plan import Guidance, Pattern, coverage_m2
from app.evaluation.survey_report import (
    evaluate_survey,
    survey_cases,
    survey_conclusions,
)

P = Pattern(start_m=(4.0, 0.0), leg_length_m=60.0, spacing_m=6.0, legs=3)
G = Guidance(speed_m_s=0.4, lookahead_m=2.0, speed_max_m_s=0.6, depth_m=2.0)


def test_the_pattern_is_legs_joined_by_half_circles() -> None:
    r = 3.0
    assert P.length_m == pytest.approx(3 * 60.0 + 2 * math.pi * r)
    assert P.point_at(0.0) == pytest.approx((4.0, 0.0, 0.0))
    assert P.point_at(60.0) == pytest.approx((64.0, 0.0, 0.0))  # end of leg 0, northwards
    # half-way round the first turn: the northernmost point, heading east
    assert P.point_at(60.0 + 0.5 * math.pi * r) == pytest.approx((67.0, 3.0, math.pi / 2))
    assert P.point_at(60.0 + math.pi * r) == pytest.approx((64.0, 6.0, math.pi))  # leg 1
    s1 = 2 * 60.0 + math.pi * r  # end of leg 1 (southwards) at the south end
    assert P.point_at(s1) == pytest.approx((4.0, 6.0, math.pi))
    n, e, h = P.point_at(s1 + 0.5 * math.pi * r)  # the second turn, anticlockwise
    assert (n, e) == pytest.approx((1.0, 9.0)) and math.cos(h) == pytest.approx(0.0, abs=1e-12)
    assert math.sin(h) == pytest.approx(1.0)
    assert P.point_at(P.length_m + 5.0) == pytest.approx((64.0, 12.0, 0.0))  # clamped
    assert P.area_bounds_m() == (1.0, 67.0, -3.0, 15.0)
    assert P.area_m2 == pytest.approx(66.0 * 18.0)
    # continuous: no jump between samples 0.1 m of arc apart
    pts = P.polyline_m(0.1)
    assert np.hypot(*np.diff(pts, axis=0).T).max() <= 0.1 + 1e-9


def test_guidance_on_a_leg_heads_along_it_at_the_survey_speed() -> None:
    t = 10.0 / 0.4  # reference 10 m up leg 0
    sp = G.setpoint(P, t, 14.0, 0.0)  # the ROV on its reference point
    assert sp.yaw_rad == pytest.approx(0.0) and sp.surge_speed_m_s == pytest.approx(0.4)
    assert sp.depth_m == 2.0
    # 2 m east of the leg: straight for the carrot 2 m ahead, 45 degrees back towards it
    sp = G.setpoint(P, t, 14.0, 2.0)
    assert sp.yaw_rad == pytest.approx(-math.pi / 4)
    assert sp.surge_speed_m_s == pytest.approx(0.4 * math.sqrt(8.0) / 2.0)
    # leg 1 runs south
    s = 60.0 + math.pi * 3.0 + 10.0
    n, e, _ = P.point_at(s)
    sp = G.setpoint(P, s / 0.4, n, e)
    assert abs(sp.yaw_rad) == pytest.approx(math.pi)
    # far behind (held back): at most speed_max
    assert G.setpoint(P, t, 4.0, 0.0).surge_speed_m_s == pytest.approx(0.6)
    # after the end: the carrot is the end point; on it the ROV stops
    end_n, end_e, _ = P.point_at(P.length_m)
    assert G.setpoint(P, 1e4, end_n, end_e).surge_speed_m_s == 0.0
    assert G.duration_s(P) == pytest.approx((P.length_m + 2.0) / 0.4)


def test_guidance_on_a_turn_follows_the_chord() -> None:
    """On the turn of radius R, from its reference point, the carrot is lookahead L further
    round: the heading is the tangent + L / (2R), the speed v 2R sin(L / 2R) / L."""
    r, look = 3.0, 2.0
    s = 60.0 + 1.0  # 1 m of arc into the first turn
    n, e, tangent = P.point_at(s)
    assert tangent == pytest.approx(1.0 / r)
    sp = G.setpoint(P, s / 0.4, n, e)
    assert sp.yaw_rad == pytest.approx(tangent + look / (2 * r))
    assert sp.surge_speed_m_s == pytest.approx(0.4 * 2 * r * math.sin(look / (2 * r)) / look)


def test_coverage_of_a_straight_track_is_a_stadium() -> None:
    """A 10 m straight track with a 2 m swath: 10 x 2 + pi 1^2 (round ends)."""
    track = np.array([[0.0, 0.0], [10.0, 0.0]])
    bounds = (-5.0, 15.0, -5.0, 5.0)
    exact = 10.0 * 2.0 + math.pi
    assert coverage_m2(track, bounds, 2.0, cell_m=0.02) == pytest.approx(exact, rel=2e-3)
    # retracing it adds nothing; only where the ROV was counts
    back = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 0.0]])
    assert coverage_m2(back, bounds, 2.0, 0.02) == coverage_m2(track, bounds, 2.0, 0.02)
    # clipped by the area: the north half of the swath outside it (north_max = 5 m)
    half = (-5.0, 5.0, -5.0, 5.0)
    assert coverage_m2(track, half, 2.0, 0.02) == pytest.approx(5.0 * 2.0 + math.pi / 2, rel=3e-3)
    # a track wholly outside covers nothing; a single point covers its disc
    assert coverage_m2(np.array([[50.0, 50.0]]), bounds, 2.0) == 0.0
    assert coverage_m2(np.array([[0.0, 0.0]]), bounds, 2.0, 0.02) == pytest.approx(
        math.pi, rel=5e-3
    )
    # two parallel legs one swath apart tile a rectangle exactly (their strips)
    legs = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 2.0], [0.0, 2.0]])
    strip = (0.0, 10.0, -1.0, 3.0)
    assert coverage_m2(legs, strip, 2.0, 0.02) == pytest.approx(40.0, rel=1e-3)
    with pytest.raises(ValueError):
        coverage_m2(track, bounds, 0.0)


def _m(**kw: float) -> dict[str, float]:
    base = dict(
        coverage_m2=100.0,
        coverage_fraction=0.2,
        area_m2=500.0,
        pull_max_n=5.0,
        pull_mean_n=1.0,
        gap_in_band=0.9,
        gap_rms_error_m=0.1,
        at_max_length_fraction=0.0,
        tether_length_max_m=10.0,
        usv_path_m=0.0,
        rov_path_m=100.0,
    )
    return base | kw


def test_the_claims_follow_the_numbers() -> None:
    runs = {
        "survey": {
            "fixed_feeder": _m(pull_max_n=50.0, gap_in_band=0.5, at_max_length_fraction=0.4),
            "usv_follow": _m(coverage_m2=400.0, usv_path_m=90.0),
        }
    }
    assert [c.holds for c in survey_conclusions(runs)] == [True, True, True, True]
    runs["survey"]["usv_follow"] = _m(
        coverage_m2=400.0, pull_max_n=60.0, gap_in_band=0.4, usv_path_m=120.0
    )
    assert [c.holds for c in survey_conclusions(runs)] == [False, False, True, False]
    runs["survey"]["usv_follow"] = _m(coverage_m2=90.0, at_max_length_fraction=0.01)
    c = survey_conclusions(runs)
    assert c[0].holds is False and c[2].holds is False
    assert all(c.holds is None for c in survey_conclusions({"survey": {}}))


def test_survey_options_are_checked(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert main(["evaluate", "--suite", "usv", "--out", str(tmp_path), "--modes", "x"]) == 2
    assert "--modes" in capsys.readouterr().err
    assert main(["evaluate", "--suite", "usv", "--out", str(tmp_path), "--waves", "nan"]) == 2
    assert main(["evaluate", "--out", str(tmp_path), "--waves", "0.5"]) == 2
    assert "only with --suite usv" in capsys.readouterr().err
    with pytest.raises(ValueError):
        survey_cases(wave_height_m=-1.0)
    cases = survey_cases(wave_height_m=0.5)
    assert [(c.label, c.mode) for c in cases] == [
        ("survey", "fixed_feeder"),
        ("survey", "usv_follow"),
        ("survey", "usv_hold"),
        ("survey_waves", "usv_follow"),
        ("survey_waves", "usv_hold"),
    ]
    assert UsageError  # the CLI's error type (exit code 2 above)


def test_a_short_survey_end_to_end(tmp_path: Path) -> None:
    """Two 20 m legs (49 m, 128 s of survey) from a feeder 4 m behind the start: the far end
    (24.7 m horizontally) is at the 25 m tether's reach. usv_follow's USV follows, keeping the
    ROV within its band; the anchored feeder and the holding USV do not move; report.json has
    the issue's keys."""
    pattern = Pattern(leg_length_m=20.0, spacing_m=6.0, legs=2)
    cases = survey_cases(("fixed_feeder", "usv_follow", "usv_hold"), pattern)
    out = evaluate_survey(tmp_path, cases, jobs=1, figures=True, progress=False)
    doc = json.loads((tmp_path / "report.json").read_text())
    assert doc["format"] == "tetherctl.evaluation.survey.v1"
    runs = doc["runs"]["survey"]
    for mode in ("fixed_feeder", "usv_follow", "usv_hold"):
        for key in (
            "coverage_m2",
            "gap_in_band",
            "pull_max_n",
            "tether_length_max_m",
            "usv_path_m",
            "rov_path_m",
            "at_max_length_fraction",
            "line_dragged_fraction",
        ):
            assert math.isfinite(runs[mode][key]), (mode, key)
        assert runs[mode]["tick_errors"] == 0.0
    f, u, h = runs["fixed_feeder"], runs["usv_follow"], runs["usv_hold"]
    # usv_follow: the USV moved along with the ROV, which stayed within the band
    assert u["usv_path_m"] > 30.0 and u["usv_excursion_max_m"] > 15.0
    assert u["usv_path_m"] <= u["rov_path_m"]
    assert u["usv_offset_within_outer_fraction"] >= 0.95
    assert u["usv_offset_max_m"] <= 8.0 + 2.0  # the band, plus the USV's reaction
    assert u["at_max_length_fraction"] == 0.0 and u["tether_length_max_m"] < 15.0
    # the anchored feeder stays put; the holding USV stays near its start
    assert f["usv_path_m"] == 0.0 and f["usv_excursion_max_m"] == 0.0
    assert h["usv_excursion_max_m"] < 2.0
    # at the reach the fixed feeder runs out of tether
    assert f["tether_length_max_m"] == pytest.approx(25.0, abs=0.05)
    assert f["at_max_length_fraction"] > 0.2
    assert u["coverage_m2"] > f["coverage_m2"]
    assert {c["claim"][:10] for c in doc["conclusions"]} and len(doc["conclusions"]) == 4
    assert [c.holds for c in out["conclusions"]] == [c["holds"] for c in doc["conclusions"]]
    md = (tmp_path / "report.md").read_text()
    assert "| usv_follow |" in md and "coverage m²" in md
    assert (tmp_path / "survey_plan.png").stat().st_size > 10_000
    assert doc["figures"] == ["survey_plan.png"]
