"""The simulated USV (hardware/sim/usv.py) against analytic truth: steady surge speed where
thrust balances drag, the steady turning circle, the autopilot's go-to and hold, and the
feeder point moved by heave, pitch and roll through the lever arm."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import fsolve

from controller.signals import UsvTarget
from hardware.sim.params import UsvParams, WaveParams
from hardware.sim.usv import UsvModel, WaveField

DT = 0.02
ZERO = np.zeros(3)


def _run(m: UsvModel, seconds: float, force: np.ndarray = ZERO, current: np.ndarray = ZERO) -> None:
    for _ in range(round(seconds / DT)):
        m.step(DT, force, current)


def _steady_surge(p: UsvParams, thrust_n: float) -> float:
    """X = (X_u + X_uu |u|) u solved for u > 0."""
    a, b = p.damping_quadratic_surge_n_s2_m2, p.damping_linear_surge_n_s_m
    return (-b + math.sqrt(b * b + 4.0 * a * thrust_n)) / (2.0 * a)


@pytest.mark.parametrize("thrust_n", [10.0, 100.0, 240.0])
def test_steady_surge_speed_is_where_thrust_balances_drag(thrust_n: float) -> None:
    p = UsvParams()
    m = UsvModel(p, (0.0, 0.0))
    m.command_thrust(thrust_n, 0.0)
    _run(m, 60.0)
    expected = _steady_surge(p, thrust_n)
    print(f"\nthrust {thrust_n:g} N: u = {m.u_m_s:.6f} m/s, analytic {expected:.6f} m/s")
    assert m.u_m_s == pytest.approx(expected, rel=1e-6)
    assert abs(m.v_m_s) < 1e-12 and abs(m.r_rad_s) < 1e-12 and m.psi_rad == 0.0
    # the thrust limit: more than full thrust is clamped to it
    m.command_thrust(10 * p.thrust_max_forward_n, 0.0)
    _run(m, 60.0)
    assert m.u_m_s == pytest.approx(_steady_surge(p, p.thrust_max_forward_n), rel=1e-6)


def test_in_a_current_the_drag_acts_on_the_speed_through_the_water() -> None:
    p = UsvParams(heading_rad=math.pi / 2)  # heading east
    m = UsvModel(p, (0.0, 0.0))
    m.command_thrust(50.0, 0.0)
    _run(m, 60.0, current=np.array([0.0, 0.3, 0.0]))  # a following current of 0.3 m/s
    assert m.u_m_s == pytest.approx(_steady_surge(p, 50.0) + 0.3, rel=1e-6)
    assert m.velocity_m_s[1] == pytest.approx(_steady_surge(p, 50.0) + 0.3, rel=1e-6)


def test_open_loop_the_hull_keeps_its_course_below_the_munk_moment_speed_only() -> None:
    """Linearised about a straight run at u: sway-yaw is stable while
    Y_v N_r > m11 (m22 - m11) u^2; a 1e-6 rad/s yaw kick dies out below that speed and
    grows above it."""
    p = UsvParams()
    u_crit = math.sqrt(
        p.damping_linear_sway_n_s_m * p.damping_linear_yaw_n_m_s_rad / (p.m11 * (p.m22 - p.m11))
    )
    print(f"\nstraight-line stability up to {u_crit:.3f} m/s")
    for speed, stable in ((0.9 * u_crit, True), (1.1 * u_crit, False)):
        thrust = (p.damping_linear_surge_n_s_m + p.damping_quadratic_surge_n_s2_m2 * speed) * speed
        m = UsvModel(p, (0.0, 0.0))
        m.u_m_s = speed
        m.r_rad_s = 1e-6
        m.command_thrust(thrust, 0.0)
        _run(m, 60.0)
        assert m.u_m_s == pytest.approx(speed, rel=1e-3)
        assert (abs(m.r_rad_s) < 1e-6) is stable


def test_the_steady_turning_circle_matches_the_steady_state_equations() -> None:
    p = UsvParams()
    x_n, n_nm = 100.0, 20.0
    m11, m22 = p.m11, p.m22

    def residual(s: np.ndarray) -> list[float]:
        u, v, r = s
        du = p.damping_linear_surge_n_s_m + p.damping_quadratic_surge_n_s2_m2 * abs(u)
        dv = p.damping_linear_sway_n_s_m + p.damping_quadratic_sway_n_s2_m2 * abs(v)
        dr = p.damping_linear_yaw_n_m_s_rad + p.damping_quadratic_yaw_n_m_s2_rad2 * abs(r)
        return [
            x_n + m22 * v * r - du * u,
            -m11 * u * r - dv * v,
            n_nm - (m22 - m11) * u * v - dr * r,
        ]

    u, v, r = fsolve(residual, [1.5, 0.0, 0.3], xtol=1e-13)
    radius = math.hypot(u, v) / abs(r)
    m = UsvModel(p, (0.0, 0.0))
    m.command_thrust(x_n, n_nm)
    _run(m, 120.0)
    xs, ys = [], []
    for _ in range(round(2 * math.pi / abs(r) / DT)):  # one more revolution
        m.step(DT, ZERO, ZERO)
        xs.append(m.x_m)
        ys.append(m.y_m)
    x, y = np.array(xs), np.array(ys)
    # algebraic circle fit x^2 + y^2 + D x + E y + F = 0
    a = np.column_stack([x, y, np.ones_like(x)])
    d, e, f = np.linalg.lstsq(a, -(x**2 + y**2), rcond=None)[0]
    fitted = math.sqrt(d * d / 4 + e * e / 4 - f)
    print(f"\nturn X {x_n:g} N, N {n_nm:g} N m: u {u:.4f}, v {v:.4f} m/s, r {r:.4f} rad/s")
    print(f"turning radius {fitted:.4f} m (steady-state equations {radius:.4f} m)")
    assert (m.u_m_s, m.v_m_s, m.r_rad_s) == pytest.approx((u, v, r), rel=1e-6)
    assert fitted == pytest.approx(radius, rel=1e-4)
    assert r > 0.0 and v < 0.0  # turns to starboard (clockwise), skids outwards


def test_the_autopilot_goes_to_a_target_at_its_cruise_speed_and_holds_it() -> None:
    p = UsvParams()
    m = UsvModel(p, (0.0, 0.0))
    target = (30.0, -20.0)
    m.command(UsvTarget(*target))
    assert m.mode == "transit"
    speeds, dist = [], []
    for _ in range(round(150.0 / DT)):
        m.step(DT, ZERO, ZERO)
        speeds.append(math.hypot(*m.velocity_m_s[:2]))
        dist.append(math.hypot(m.x_m - target[0], m.y_m - target[1]))
    arrive = next(i for i, d in enumerate(dist) if d < p.arrival_radius_m) * DT
    straight = math.hypot(*target) / p.cruise_speed_m_s
    print(
        f"\narrived after {arrive:.1f} s ({straight:.1f} s at cruise speed over the straight line)"
    )
    print(f"top speed {max(speeds):.3f} m/s (cruise {p.cruise_speed_m_s} m/s)")
    print(f"final distance {dist[-1]:.2e} m, largest after arrival + 30 s {max(dist[-3000:]):.2e}")
    assert m.mode == "station"
    assert max(speeds) <= 1.1 * p.cruise_speed_m_s  # the bounded speed (a 6 % overshoot)
    assert straight < arrive < straight + 15.0
    assert max(dist[round((arrive + 30.0) / DT) :]) < 0.02  # calm water: holds to 2 cm
    assert abs(m.psi_rad - math.atan2(-20.0, 30.0)) < 0.02


@pytest.mark.parametrize(
    ("force", "current"),
    [
        ((0.0, 10.0, 0.0), (0.0, 0.0, 0.0)),  # a 10 N tether pull abeam
        ((-20.0, 5.0, 0.0), (0.0, 0.0, 0.0)),
        ((0.0, 0.0, 0.0), (0.0, 0.2, 0.0)),  # a 0.2 m/s current abeam
        ((0.0, 0.0, 0.0), (0.3, -0.3, 0.0)),
    ],
)
def test_station_keeping_under_a_steady_side_load_stays_within_one_metre(
    force: tuple[float, float, float], current: tuple[float, float, float]
) -> None:
    """Two fixed propellers and no sway force: the hull turns towards the target when it has
    drifted half the arrival radius, so a steady side load is held close (measured: within
    0.35 m for 10 N abeam, 0.44 m for 20.6 N, 0.48 m for 0.2 m/s of current abeam, 0.56 m for
    0.42 m/s), never leaving the hold radius."""
    p = UsvParams()
    m = UsvModel(p, (5.0, 5.0))
    m.command(UsvTarget(0.0, 0.0, hold=True))
    dist = []
    for _ in range(round(600.0 / DT)):
        m.step(DT, np.array(force), np.array(current))
        dist.append(math.hypot(m.x_m - 5.0, m.y_m - 5.0))
    worst = max(dist[round(60 / DT) :])
    print(f"\nforce {force} N, current {current} m/s: within {worst:.3f} m after 60 s")
    assert worst < 1.0 < p.hold_radius_m
    assert m.mode == "station"


def test_hold_keeps_the_position_the_hold_began_at_and_a_second_hold_does_not_move_it() -> None:
    p = UsvParams()
    m = UsvModel(p, (0.0, 0.0))
    m.command(UsvTarget(100.0, 0.0))
    _run(m, 20.0)
    at = (m.x_m, m.y_m)
    assert at[0] > 10.0
    m.command(UsvTarget(0.0, 0.0, hold=True))  # the position fields are ignored
    _run(m, 30.0)
    m.command(UsvTarget(-50.0, 7.0, hold=True))  # still holding: the same point
    _run(m, 60.0)
    assert m.target_m == at
    off = math.hypot(m.x_m - at[0], m.y_m - at[1])
    print(f"\nhold from 1 m/s: {off:.3f} m off the point after 90 s")
    # a sideways residual below half the arrival radius is not corrected (no sway force)
    assert off < 0.5 * p.arrival_radius_m
    # after a go-to, a new hold latches the new position
    m.command(UsvTarget(at[0] + 10.0, at[1]))
    _run(m, 60.0)
    m.command(UsvTarget(0.0, 0.0, hold=True))
    assert m.target_m == (m.x_m, m.y_m)


@pytest.mark.parametrize(
    "target",
    [
        UsvTarget(math.nan, 0.0),
        UsvTarget(0.0, math.inf),
        UsvTarget(2001.0, 0.0),
        UsvTarget(0.0, -1e9),
        UsvTarget(1500.0, -1500.0),  # each within 2 km, the point 2.1 km out
    ],
)
def test_a_non_finite_or_out_of_range_target_is_refused_and_changes_nothing(
    target: UsvTarget,
) -> None:
    m = UsvModel(UsvParams(), (1.0, 2.0))
    with pytest.raises(ValueError, match="UsvTarget"):
        m.command(target)
    assert m.target_m == (1.0, 2.0) and m.mode == "station" and m.holding


def _level_feeder(c: np.ndarray, psi: float, theta: float, lever: np.ndarray) -> np.ndarray:
    """Centre + R_z(psi) R_y(theta) lever (roll 0), written out."""
    a, b, d = lever
    fwd = a * math.cos(theta) + d * math.sin(theta)
    return c + np.array(
        [
            fwd * math.cos(psi) - b * math.sin(psi),
            fwd * math.sin(psi) + b * math.cos(psi),
            -a * math.sin(theta) + d * math.cos(theta),
        ]
    )


@pytest.mark.parametrize("heading", [0.0, 0.7, -2.5])
def test_heave_and_pitch_move_the_feeder_point_as_the_lever_arm_says(heading: float) -> None:
    """Head seas (waves along the heading: no roll). The pitch is the slope of the surface
    along the heading (central difference of the elevation here), the heave the elevation."""
    waves = WaveParams(significant_height_m=0.8, peak_period_s=3.0, direction_rad=heading, seed=3)
    p = UsvParams(
        lever_arm_x_m=-0.9, lever_arm_y_m=0.3, lever_arm_z_m=0.2, heading_rad=heading, waves=waves
    )
    m = UsvModel(p, (2.0, -1.0))
    field = WaveField(waves)
    lever = np.array([-0.9, 0.3, 0.2])
    pitches = []
    for k in range(200):
        m.step(DT, ZERO, ZERO)
        t = (k + 1) * DT
        h = 1e-4
        eta = field.at(m.x_m, m.y_m, t)[0]
        ahead = field.at(m.x_m + h * math.cos(heading), m.y_m + h * math.sin(heading), t)[0]
        behind = field.at(m.x_m - h * math.cos(heading), m.y_m - h * math.sin(heading), t)[0]
        theta = math.atan((ahead - behind) / (2 * h))
        assert m.heave_m == pytest.approx(eta, abs=1e-12)
        assert m.pitch_rad == pytest.approx(theta, abs=1e-7)
        assert abs(m.roll_rad) < 1e-12
        centre = np.array([m.x_m, m.y_m, -eta])
        np.testing.assert_allclose(
            m.feeder_point_m(), _level_feeder(centre, m.psi_rad, m.pitch_rad, lever), atol=1e-12
        )
        pitches.append(m.pitch_rad)
    assert max(abs(x) for x in pitches) > 0.05  # the waves do pitch it
    # bow up lifts a stern feeder's point down: z(feeder) - z(centre) = 0.9 sin(theta) + ...
    k = int(np.argmax(pitches))
    assert pitches[k] > 0.0


def test_beam_seas_roll_the_vessel_and_move_a_side_feeder() -> None:
    waves = WaveParams(significant_height_m=0.8, peak_period_s=3.0, direction_rad=math.pi / 2)
    p = UsvParams(lever_arm_x_m=0.0, lever_arm_y_m=0.5, lever_arm_z_m=0.0, waves=waves)
    m = UsvModel(p, (0.0, 0.0))  # heading north, waves travel east: from port to starboard
    field = WaveField(waves)
    rolls = []
    for k in range(200):
        m.step(DT, ZERO, ZERO)
        t = (k + 1) * DT
        h = 1e-4
        slope = (field.at(m.x_m, m.y_m + h, t)[0] - field.at(m.x_m, m.y_m - h, t)[0]) / (2 * h)
        assert m.roll_rad == pytest.approx(-math.atan(slope), abs=1e-7)
        assert abs(m.pitch_rad) < 1e-12
        # starboard arm 0.5 m: the feeder goes down by 0.5 sin(roll) below the centre
        f = m.feeder_point_m()
        assert f[2] - m.position_m[2] == pytest.approx(0.5 * math.sin(m.roll_rad), abs=1e-12)
        assert f[1] - m.y_m == pytest.approx(0.5 * math.cos(m.roll_rad), abs=1e-12)
        rolls.append(m.roll_rad)
    assert max(abs(x) for x in rolls) > 0.05


def test_the_tether_force_pushes_the_vessel_and_turns_it_through_the_lever_arm() -> None:
    p = UsvParams(lever_arm_x_m=-1.0, lever_arm_y_m=0.0)
    m = UsvModel(p, (0.0, 0.0))
    m.command_thrust(0.0, 0.0)
    m.step(DT, np.array([0.0, 10.0, 0.0]), ZERO)  # 10 N to starboard at the stern
    assert m.v_m_s > 0.0 and m.r_rad_s < 0.0  # pushed to starboard, stern swings right
    off = dataclasses.replace(p, tether_force=False)
    m2 = UsvModel(off, (0.0, 0.0))
    m2.command_thrust(0.0, 0.0)
    m2.step(DT, np.array([0.0, 10.0, 0.0]), ZERO)
    assert m2.v_m_s == 0.0 and m2.r_rad_s == 0.0


@settings(max_examples=25, deadline=None)
@given(
    north=st.floats(-60.0, 60.0),
    east=st.floats(-60.0, 60.0),
    heading=st.floats(-math.pi, math.pi),
)
def test_any_target_is_reached_in_bounded_time_at_a_bounded_speed(
    north: float, east: float, heading: float
) -> None:
    """From rest at any heading to any target within 85 m: the vessel arrives within the
    straight-line time at cruise speed + 20 s (turning on the spot, ramps, the slow-down),
    never faster than 1.1 x cruise, and then stays inside the arrival radius (calm water)."""
    p = UsvParams(heading_rad=heading)
    m = UsvModel(p, (0.0, 0.0))
    m.command(UsvTarget(north, east))
    d0 = math.hypot(north, east)
    budget = d0 / p.cruise_speed_m_s + 20.0
    arrived = None
    for k in range(round((budget + 30.0) / DT)):
        m.step(DT, ZERO, ZERO)
        assert math.hypot(*m.velocity_m_s[:2]) <= 1.1 * p.cruise_speed_m_s
        d = math.hypot(m.x_m - north, m.y_m - east)
        if arrived is None and d <= p.arrival_radius_m:
            arrived = (k + 1) * DT
        if arrived is not None:
            assert d <= p.arrival_radius_m
    assert arrived is not None and arrived <= budget
