"""The seabed survey (issue 14, "Evaluation"): the ROV flies a lawn-mower pattern
(:mod:`app.evaluation.survey_plan`) over an area wider than the tether's reach from the
feeder, once with the feeder anchored (``fixed_feeder``) and once on the USV with
``usv_follow`` on. Each run is the real runtime (``build_sim_runtime``) on the lock-step
clock; gap mode controls the feeder in both; the guidance law drives the ROV through the
runtime's ``sim.drive_rov`` every tick.

``fixed_feeder`` is the paper's feeder, anchored at the origin (the scenario has no
``[usv]``): the issue's "feeder anchored at the start point". ``usv_hold`` is the same USV as
``usv_follow``, never steered by tetherctl: its autopilot station-keeps where it starts. It is
not an anchor: at the tether's reach the taut cable drags it (measured: up to 1.7 m from its
start on a 30 m leg), which is why the anchored feeder is the baseline and ``usv_hold`` is an
extra run. Gap mode controls the feeder in every run; the wave runs (``wave_height_m`` > 0)
heave the USV's feeder (an anchored feeder has no waves to feel).
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
import time
from typing import Any

import numpy as np

from app.evaluation.survey_plan import Guidance, Pattern, coverage_m2
from controller import metrics
from controller.commands import AlarmCode, Mode, SetMode, SetUsvFollow
from controller.config import UsvFollowConfig

SURVEY_MODES = ("fixed_feeder", "usv_follow", "usv_hold")
DEFAULT_SURVEY_MODES = SURVEY_MODES
LOOP_HZ = 25.0
SWATH_M = 6.0  # the sensor's footprint diameter = the legs' spacing: the swaths tile the area
START_DEPTH_M = 2.0
START_SLACK_M = 2.0  # deployed at the start: the straight feeder -> ROV distance + this
TRACK_EVERY = 5  # figure tracks: every 5th tick (5 Hz)


@dataclasses.dataclass(frozen=True, slots=True)
class SurveyCase:
    """One survey run: its mode, the pattern, the guidance, the sea and the seed."""

    mode: str
    pattern: Pattern = dataclasses.field(default_factory=Pattern)
    guidance: Guidance = dataclasses.field(default_factory=Guidance)
    wave_height_m: float = 0.0  # significant wave height; 0 = calm
    wave_period_s: float = 3.0
    seed: int = 0
    label: str = "survey"


def survey_scenario(case: SurveyCase) -> Any:
    """The plant's scenario of a survey run: the evaluation tether (25 m), the feeder at the
    origin (anchored for ``fixed_feeder``, else on the default USV), the ROV at the pattern's
    start at the survey depth."""
    from app.runtime.factory import default_scenario
    from hardware.sim.params import UsvParams, WaveParams

    n, e = case.pattern.start_m
    depth = case.guidance.depth_m
    straight = math.dist((0.0, 0.0, 0.0), (n, e, depth))
    waves = WaveParams(
        significant_height_m=case.wave_height_m,
        peak_period_s=case.wave_period_s,
        seed=case.seed,
    )
    return default_scenario(
        rov_position_m=(n, e, depth),
        rov_yaw_rad=0.0,
        deployed_length_m=round(straight + START_SLACK_M, 2),
        usv=None if case.mode == "fixed_feeder" else UsvParams(waves=waves),
        seed=case.seed,
    )


async def run_survey(case: SurveyCase) -> dict[str, np.ndarray]:
    """One survey run: the series of every tick (see :func:`survey_metrics`)."""
    from app.runtime.api import sim_of
    from app.runtime.clock import LockstepClock
    from app.runtime.factory import build_sim_runtime

    if case.mode not in SURVEY_MODES:
        raise ValueError(f"unknown survey mode {case.mode!r}; known: {', '.join(SURVEY_MODES)}")
    scenario = survey_scenario(case)
    rt = build_sim_runtime(
        scenario=scenario, seed=case.seed, loop_hz=LOOP_HZ, clock=LockstepClock()
    )
    sim = sim_of(rt)
    pattern, guidance = case.pattern, case.guidance
    rows: list[tuple[float, ...]] = []
    t0 = [0.0]

    def record(snap: Any) -> None:
        p = snap.plant
        st = snap.status
        codes = {a.code for a in st.alarms}
        # the USV's centre, or the anchored feeder itself
        usv = p.usv_position_m if p.usv_position_m is not None else p.feeder_position_m
        rows.append(
            (
                snap.t_s,
                *p.rov_position_m,
                *p.feeder_position_m,
                usv[0],
                usv[1],
                p.true_gap_m if p.true_gap_m is not None else math.nan,
                st.target_gap_m if st.target_gap_m is not None else math.nan,
                p.pull_n,
                p.deployed_length_m,
                1.0 if AlarmCode.LENGTH_MAX in codes else 0.0,
                1.0 if AlarmCode.LINE_DRAGGED in codes else 0.0,
                st.usv_offset_m if st.usv_offset_m is not None else math.nan,
                guidance.reference_s_m(pattern, snap.t_s - t0[0]),
                1.0 if st.failsafe else 0.0,
            )
        )

    rt.add_observer(record)
    # tick 0 delivers the first samples (gap mode and usv_follow are refused before the flex
    # sensor and the USV have spoken); the mode, usv_follow and the survey start at tick 1
    snap = await rt.run_ticks(1)
    answers = [rt.post(SetMode(Mode.GAP, source="evaluate"))]
    if case.mode == "usv_follow":
        answers.append(rt.post(SetUsvFollow(True, source="evaluate")))
    t0[0] = snap.t_s + 1.0 / LOOP_HZ
    ticks = round(guidance.duration_s(pattern) * LOOP_HZ) + 1
    for _ in range(ticks):
        veh = snap.vehicle
        if veh is not None and veh.north_m is not None and veh.east_m is not None:
            n, e = veh.north_m, veh.east_m
        else:  # the simulated vehicle always reports its position
            raise RuntimeError(f"survey/{case.mode}: no ROV position at t = {snap.t_s:.2f} s")
        await sim.drive_rov(guidance.setpoint(pattern, snap.t_s + 1.0 / LOOP_HZ - t0[0], n, e))
        snap = await rt.run_ticks(1)
    await rt.stop()
    for answer in answers:
        result = answer.result()
        if not result.accepted:
            raise RuntimeError(f"survey/{case.mode}: the controller refused: {result.reason}")
    a = np.asarray(rows[1:], dtype=np.float64)  # from the survey's start (tick 1)
    return {
        "t_s": a[:, 0] - t0[0],
        "rov_xyz_m": a[:, 1:4],
        "feeder_xyz_m": a[:, 4:7],
        "usv_ne_m": a[:, 7:9],
        "gap_m": a[:, 9],
        "target_gap_m": a[:, 10],
        "pull_n": a[:, 11],
        "deployed_m": a[:, 12],
        "at_max_length": a[:, 13],
        "line_dragged": a[:, 14],
        "usv_offset_m": a[:, 15],
        "reference_s_m": a[:, 16],
        "failsafe": a[:, 17],
        "tick_errors": np.array([rt.tick_errors], dtype=np.float64),
    }


def cross_track_m(pattern: Pattern, rov_ne_m: np.ndarray, reference_s_m: np.ndarray) -> np.ndarray:
    """The ROV's horizontal distance from the guidance's reference point at each sample."""
    ref = np.array([pattern.point_at(float(s))[:2] for s in reference_s_m], dtype=float)
    return np.asarray(np.hypot(*(rov_ne_m - ref).T), dtype=float)


def survey_metrics(
    run: dict[str, np.ndarray], pattern: Pattern, swath_m: float = SWATH_M
) -> dict[str, float]:
    """The numbers of one survey run (units in the names). ``coverage_m2``: the swath of
    ``swath_m`` along the ROV's true track inside the survey area
    (:func:`app.evaluation.survey_plan.coverage_m2`)."""
    t = run["t_s"]
    rov = run["rov_xyz_m"]
    out: dict[str, float] = {}
    out["coverage_m2"] = coverage_m2(rov[:, :2], pattern.area_bounds_m(), swath_m)
    out["area_m2"] = pattern.area_m2
    out["coverage_fraction"] = out["coverage_m2"] / pattern.area_m2
    gap = metrics.gap_metrics(t, run["gap_m"], run["target_gap_m"])
    out["gap_in_band"] = gap["gap_in_band_fraction"]
    out["gap_rms_error_m"] = gap["gap_rms_error_m"]
    out["gap_mean_m"] = gap["gap_mean_m"]
    out["gap_min_m"] = gap["gap_min_m"]
    out["gap_max_m"] = gap["gap_max_m"]
    out.update(metrics.pull_metrics(t, run["pull_n"]))
    out["pull_p99_n"] = float(np.percentile(run["pull_n"], 99.0))
    out["tether_length_max_m"] = float(run["deployed_m"].max())
    out["tether_length_mean_m"] = metrics.time_mean(t, run["deployed_m"])
    out["at_max_length_fraction"] = metrics.time_mean(t, run["at_max_length"])
    out["line_dragged_fraction"] = metrics.time_mean(t, run["line_dragged"])
    usv = run["usv_ne_m"]
    out["usv_path_m"] = _path_m(usv)
    out["usv_net_displacement_m"] = float(np.hypot(*(usv[-1] - usv[0])))
    out["usv_excursion_max_m"] = float(np.hypot(*(usv - usv[0]).T).max())
    out["rov_path_m"] = _path_m(rov[:, :2])
    # the core's own offset (status.usv_offset_m): the ROV from the USV's centre, horizontal
    off = run["usv_offset_m"]
    known = np.isfinite(off)
    outer = UsvFollowConfig().outer_m
    out["usv_offset_max_m"] = float(off[known].max()) if known.any() else math.nan
    out["usv_offset_within_outer_fraction"] = (
        metrics.time_mean(t, np.where(known & (off <= outer), 1.0, 0.0))
        if known.any()
        else math.nan
    )
    offset = np.hypot(*(rov[:, :2] - run["feeder_xyz_m"][:, :2]).T)
    out["feeder_offset_max_m"] = float(offset.max())
    out["feeder_offset_mean_m"] = metrics.time_mean(t, offset)
    xt = cross_track_m(pattern, rov[:, :2], run["reference_s_m"])
    out["track_error_rms_m"] = float(np.sqrt(metrics.time_mean(t, xt**2)))
    out["track_error_max_m"] = float(xt.max())
    out["pattern_length_m"] = pattern.length_m
    out["duration_s"] = float(t[-1] - t[0])
    out["failsafe_fraction"] = metrics.time_mean(t, run["failsafe"])
    out["tick_errors"] = float(run["tick_errors"][0])
    return out


def _path_m(ne_m: np.ndarray) -> float:
    """Horizontal length of a (K, 2) track."""
    return float(np.sum(np.hypot(*np.diff(ne_m, axis=0).T))) if len(ne_m) > 1 else 0.0


def run_case(case: SurveyCase) -> tuple[SurveyCase, dict[str, np.ndarray], float]:
    """One survey run in a worker process: the case, its series and its wall time."""
    t0 = time.perf_counter()
    series = asyncio.run(run_survey(case))
    return case, series, time.perf_counter() - t0
