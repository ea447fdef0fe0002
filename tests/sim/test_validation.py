"""Validation of the simulated plant against analytic truth and the paper (issue 3).

Each test prints its figures (run with ``-s``); docs/plant.md quotes them.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controller import vsystem
from controller.params import TetherParams, VSystemParams
from controller.signals import RovSetpoint
from hardware.sim.params import KinematicVehicleParams, PlantScenario, ScriptedCommand
from hardware.sim.plant import Plant
from hardware.sim.scenario import section_3_3, step_script

LENGTH_TOL = 0.005  # segment length error < 0.5 % in every test


def _rng() -> np.random.Generator:
    return np.random.default_rng(1)


# ------------------------------------------------------------------------------------------
# static shape: the catenary
# ------------------------------------------------------------------------------------------


def _catenary_parameter(span_m: float, length_m: float) -> float:
    """a of a symmetric catenary with ends at equal height: length = 2 a sinh(span / 2a)."""
    lo, hi = 1e-3, 1e3
    for _ in range(200):
        a = 0.5 * (lo + hi)
        if 2.0 * a * math.sinh(span_m / (2.0 * a)) > length_m:
            lo = a
        else:
            hi = a
    return 0.5 * (lo + hi)


def test_hanging_tether_matches_the_analytic_catenary() -> None:
    w = 0.2  # N/m net weight
    span = 4.0
    s = PlantScenario(
        vsystem=VSystemParams(tether=TetherParams(net_weight_n_m=w)),
        compliant=False,
        kinematic=KinematicVehicleParams(attachment_x_m=0.0, attachment_y_m=0.0),
        rov_position_m=(span, 0.0, 0.0),
        deployed_length_m=5.0,
        # start far from the answer: the slack laid out sideways, at the surface
        slack_layout="horizontal",
        coarse_segment_m=0.1,
    )
    plant = Plant(s, _rng())
    x0 = plant.tether.positions().copy()
    assert np.max(x0[:, 2]) < 1e-9 and np.max(np.abs(x0[:, 1])) > 1.0
    plant.advance_to(40.0)
    x = plant.tether.positions()
    length = plant.tether.deployed_length_m
    a = _catenary_parameter(span, length)
    sag = a * (math.cosh(span / (2 * a)) - 1.0)
    z_cat = a * math.cosh(span / (2 * a)) - a * np.cosh((x[:, 0] - span / 2) / a)
    dev = float(np.max(np.abs(x[:, 2] - z_cat)))
    sim_sag = float(np.max(x[:, 2]))
    # tension at the middle of the feeder segment: H = w a everywhere, the vertical part is the
    # weight of the cable below: V = w (length / 2 - s)
    s0 = 0.5 * plant.tether.L[0]
    t_mid0 = math.hypot(w * a, w * (length / 2 - s0))
    t_sim = plant.feeder.tension_n
    print(
        f"\ncatenary: sag analytic {sag:.4f} m, plant {sim_sag:.4f} m; max shape deviation "
        f"{dev * 1000:.2f} mm ({dev / sag:.3%} of sag); feeder tension analytic {t_mid0:.4f} N, "
        f"plant {t_sim:.4f} N"
    )
    assert abs(sim_sag - sag) < 0.01 * sag
    assert dev < 0.01 * sag
    assert abs(t_sim - t_mid0) < 0.01 * t_mid0
    assert np.max(np.abs(x[:, 1])) < 0.01 * sag  # fell into the vertical plane
    assert plant.segment_length_error_max < LENGTH_TOL


# ------------------------------------------------------------------------------------------
# the rest V and the 120 s stability run
# ------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_rest_v_is_stable_bounded_and_damped_and_its_gap_compared_with_eq17() -> None:
    plant = Plant(section_3_3(), _rng())
    plant.advance_to(10.0)
    ke10 = plant.tether.kinetic_energy_j()
    x10 = plant.tether.positions().copy()
    gaps: list[float] = []
    while plant.t_s < 120.0 - 1e-9:
        plant.step(1.0)
        g = plant.true_gap_m
        assert g is not None
        gaps.append(g)
        assert np.all(np.isfinite(plant.tether.positions()))
    ke120 = plant.tether.kinetic_energy_j()
    x = plant.tether.positions()
    b = plant.tether.bodies
    assert b is not None
    gap = plant.true_gap_m
    assert gap is not None
    # a V: both buoys above the ballast, arms nearly vertical, no droplet (gap < 2 ell)
    ell = plant.scenario.vsystem.arm_length_m
    assert x[b.ballast, 2] > x[b.buoy1, 2] + 0.5 * ell
    assert x[b.ballast, 2] > x[b.buoy2, 2] + 0.5 * ell
    assert 0.02 < gap < 0.5
    # bounded and damping: energy falls by > 10x, nothing runs away, the gap settles
    assert ke120 < 0.1 * ke10
    # (the slack loop itself keeps creeping at mm/s as EI slowly unrolls it: physical)
    speed = np.linalg.norm(plant.tether.v[: plant.tether.n], axis=1)
    assert float(np.max(speed)) < 0.01
    assert float(np.max(np.linalg.norm(x, axis=1))) < plant.tether.deployed_length_m
    assert float(np.min(x[:, 2])) >= 0.0
    del x10
    assert max(gaps[-20:]) - min(gaps[-20:]) < 0.01
    assert plant.segment_length_error_max < LENGTH_TOL
    # compare with the model: eq. 17 and the numerical rest gap, with T1c (the model's
    # assumption) and with the plant's actual station tension at rest (~0: slack cable)
    p = plant.scenario.vsystem
    p0 = dataclasses.replace(p, t1c_n=0.0)
    eq17 = vsystem.rest_gap_m(p)
    eq17_0 = vsystem.rest_gap_m(p0)
    num = vsystem.solve_steady_state(p, 0.0).gap_m
    num_0 = vsystem.solve_steady_state(p0, 0.0).gap_m
    t_b1 = float(plant.tether.tension[b.buoy1 - 1])
    print(
        f"\nrest V: plant gap {gap:.3f} m (station-side tension {t_b1 * 1000:.1f} mN); model "
        f"eq.17 {eq17:.3f} m and numerical {num:.3f} m with T1c = {p.t1c_n} N; "
        f"with T1c = 0: eq.17 {eq17_0:.3f} m, numerical {num_0:.3f} m; KE 10 s {ke10:.2e} J, "
        f"120 s {ke120:.2e} J"
    )
    # the plant's fold is stiffer (EI = 5.7e-4 N m^2 is 11x C_s per 5 cm joint) and carries
    # no T1c at rest: its gap lies between the model's T1c = 0 and T1c = 0.03 N values
    assert num_0 < gap < num


# ------------------------------------------------------------------------------------------
# steady-state gap versus speed (Section 3.3 setup) against the steady-state model
# ------------------------------------------------------------------------------------------

SPEEDS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)


def steady_gap_m(speed_m_s: float) -> tuple[float, float, float]:
    """Plant gap, bend and length error at constant ROV speed, feeder free-wheeling against
    T1c (what the model assumes: T1 = T1c + drag)."""
    duration = 40.0 if speed_m_s == 0.0 else max(30.0, 6.0 / speed_m_s + 25.0)
    s = section_3_3(
        feeder_initial="free",
        rov_script=(ScriptedCommand(0.0, RovSetpoint(speed_m_s, 0.5, 0.0)),),
    )
    plant = Plant(s, _rng())
    plant.advance_to(duration - 5.0)
    gaps: list[float] = []
    bends: list[float] = []
    while plant.t_s < duration - 1e-9:
        plant.step(0.1)
        g, b = plant.true_gap_m, plant.bend_rad
        assert g is not None and b is not None
        gaps.append(g)
        bends.append(b)
    return float(np.mean(gaps)), float(np.mean(bends)), plant.segment_length_error_max


@pytest.mark.slow
def test_steady_gap_versus_speed_follows_the_model() -> None:
    params = VSystemParams()
    model = vsystem.solve_steady_states(params, SPEEDS)
    rows = [steady_gap_m(v) for v in SPEEDS]
    plant_gaps = np.array([r[0] for r in rows])
    bends = np.array([r[1] for r in rows])
    model_gaps = np.array([m.gap_m for m in model])
    diff = plant_gaps - model_gaps
    print("\n speed  plant gap  model gap  diff   bend")
    for v, g, m, b in zip(SPEEDS, plant_gaps, model_gaps, bends, strict=True):
        print(f"  {v:.1f}    {g:.3f}      {m:.3f}    {g - m:+.3f}  {b:.3f}")
    print(f" mean |diff| {np.mean(np.abs(diff)):.3f} m, max |diff| {np.max(np.abs(diff)):.3f} m")
    # same trend: strictly increasing gap with speed, like the model
    assert np.all(np.diff(plant_gaps) > 0.0)
    # no droplet: the sensor bend falls strictly as the gap grows (monotone gap(bend))
    assert np.all(np.diff(bends) < 0.0)
    # agreement: within 0.15 m everywhere and 0.08 m on average (the paper's Vortex curve
    # shows a "slight offset" of the same order against the model)
    assert np.max(np.abs(diff)) < 0.15
    assert np.mean(np.abs(diff)) < 0.08
    assert max(r[2] for r in rows) < LENGTH_TOL


# ------------------------------------------------------------------------------------------
# the step response of Section 3.3
# ------------------------------------------------------------------------------------------


def step_trace(
    dt_s: float | None = None, vehicle_dt_s: float | None = None, duration_s: float = 40.0
) -> tuple[np.ndarray, np.ndarray, float]:
    changes: dict[str, float] = {}
    if dt_s is not None:
        changes["dt_s"] = dt_s
    if vehicle_dt_s is not None:
        changes["vehicle_dt_s"] = vehicle_dt_s
    s = section_3_3(rov_script=step_script(), **changes)
    plant = Plant(s, _rng())
    ts: list[float] = []
    gs: list[float] = []
    while plant.t_s < duration_s - 1e-9:
        plant.step(0.02)
        g = plant.true_gap_m
        assert g is not None
        ts.append(plant.t_s)
        gs.append(g)
    return np.array(ts), np.array(gs), plant.segment_length_error_max


def response_times(ts: np.ndarray, gs: np.ndarray) -> tuple[float, float, float, float]:
    """(5 % response time after the start, time back to rest after the stop, rest gap,
    gap at the stop). Start 11 s, stop 18 s (0.4 m/s for 7 s)."""
    start, stop = 11.0, 18.0
    i0 = int(np.searchsorted(ts, start))
    i1 = int(np.searchsorted(ts, stop))
    g_rest, g_stop = gs[i0], gs[i1]
    band = 0.05 * abs(g_stop - g_rest)
    moving = np.arange(i0, i1 + 1)
    outside = moving[np.abs(gs[moving] - g_stop) > band]
    t_resp = ts[outside[-1] + 1] - start
    after = np.arange(i1, len(ts))
    outside = after[np.abs(gs[after] - g_rest) > band]
    t_back = ts[outside[-1] + 1] - stop
    return float(t_resp), float(t_back), float(g_rest), float(g_stop)


@pytest.mark.slow
def test_step_response_compared_with_the_paper() -> None:
    ts, gs, err = step_trace()
    t_resp, t_back, g_rest, g_stop = response_times(ts, gs)
    print(
        f"\nstep 0.4 m/s for 7 s: gap {g_rest:.3f} -> {g_stop:.3f} m; 5 % response time "
        f"{t_resp:.2f} s (paper 3.8 s); back to rest {t_back:.2f} s after the stop (paper 5.5 s)"
    )
    assert 2.0 < t_resp < 7.0
    assert 2.5 < t_back < 11.0
    assert g_stop > 3.0 * g_rest
    assert err < LENGTH_TOL


@pytest.mark.slow
def test_halving_the_time_step_changes_the_gap_by_less_than_2_percent() -> None:
    ts1, g1, _ = step_trace(duration_s=30.0)
    dt = PlantScenario().dt_s
    ts2, g2, _ = step_trace(dt_s=dt / 2, duration_s=30.0)
    assert np.allclose(ts1, ts2)
    rel = float(np.max(np.abs(g1 - g2)) / np.max(g1))
    print(f"\ndt {dt * 1000:.2f} ms vs {dt * 500:.2f} ms: max gap difference {rel:.3%} of the peak")
    assert rel < 0.02
