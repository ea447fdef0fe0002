"""Tests of the simulated BlueROV2-Heavy-like vehicle (hardware/sim/rov.py) against hand
computations: damping balances, P-loop offsets, moment signs, thrust limits, power curve."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.signals import RovSetpoint, RovThrust, SpeedSource
from hardware.sim.params import RovParams
from hardware.sim.rov import (
    RovModel,
    steady_surge_speed_m_s,
    steady_yaw_rate_rad_s,
    thruster_power_w,
)

DT = 0.002
ZERO = np.zeros(3)
KGF = 9.80665
T_FWD = 4.52 * KGF  # T200 at 14 V
T_REV = 3.52 * KGF


def run(model: RovModel, seconds: float, force: np.ndarray = ZERO, dt: float = DT) -> None:
    for _ in range(round(seconds / dt)):
        model.step(dt, force, ZERO)


def hand_speed(force_n: float, d_lin: float = 13.7, d_quad: float = 141.0) -> float:
    return (-d_lin + math.sqrt(d_lin**2 + 4.0 * d_quad * force_n)) / (2.0 * d_quad)


def test_surge_speed_step_reaches_0p4_in_about_1p3_s() -> None:
    """Section 3.3: 'The desired speed is reached after 1.3 s'."""
    m = RovModel(RovParams(), np.array([0.0, 0.0, 0.5]), 0.0)
    m.command(RovSetpoint(surge_speed_m_s=0.4, depth_m=0.5, yaw_rad=0.0))
    t = 0.0
    t95 = None
    peak = 0.0
    while t < 6.0:
        m.step(DT, ZERO, ZERO)
        t += DT
        peak = max(peak, m.surge_speed_m_s)
        if t95 is None and m.surge_speed_m_s >= 0.95 * 0.4:
            t95 = t
    assert t95 is not None
    assert 1.0 <= t95 <= 2.0
    assert peak <= 0.4 * 1.05  # no large overshoot
    assert m.surge_speed_m_s == pytest.approx(0.4, abs=0.002)  # the integral removes the error


@pytest.mark.parametrize("fraction", [0.25, 0.40, -0.25])
def test_steady_speed_at_constant_thrust_is_the_damping_balance(fraction: float) -> None:
    # the pilot's 25 % times ArduSub's pilot gain 0.5 of the largest pure surge force: 4
    # thrusters at 45 deg, limited by the reverse side
    f_max = 4.0 * math.sqrt(0.5) * T_REV
    force = 0.5 * abs(fraction) * f_max
    expected = math.copysign(hand_speed(force), fraction)
    m = RovModel(RovParams(), np.array([0.0, 0.0, 1.5]), 0.0)
    m.command(RovThrust(surge=fraction, depth_m=1.5))
    run(m, 15.0)
    assert m.surge_speed_m_s == pytest.approx(expected, rel=0.01)
    assert steady_surge_speed_m_s(RovParams(), fraction) == pytest.approx(expected, rel=1e-9)
    assert abs(m.yaw_rad) < 1e-9  # no yaw from a pure surge command


def test_steady_speeds_for_the_paper_thrusts() -> None:
    # hand, pilot gain 0.5: F = 0.5 * 0.25 * 97.64 N = 12.20 N -> 13.7 u + 141 u^2 = 12.20 ->
    # u = (-13.7 + sqrt(13.7^2 + 4 * 141 * 12.20)) / 282 = 0.250 m/s; 40 %: 19.53 N -> 0.327
    assert steady_surge_speed_m_s(RovParams(), 0.25) == pytest.approx(0.250, abs=0.002)
    assert steady_surge_speed_m_s(RovParams(), 0.40) == pytest.approx(0.327, abs=0.002)
    # the literal "fraction of full thrust" reading (gain 1): 24.41 N -> 0.370; 39.05 N -> 0.480
    literal = RovParams(pilot_gain=1.0)
    assert steady_surge_speed_m_s(literal, 0.25) == pytest.approx(0.370, abs=0.002)
    assert steady_surge_speed_m_s(literal, 0.40) == pytest.approx(0.480, abs=0.002)


def test_pilot_gain_scales_surge_sway_and_yaw() -> None:
    # gain 0.5 on a 0.4 command = gain 1 on a 0.2 command, on every horizontal axis
    for cmd_half, cmd_full in (
        (RovThrust(surge=0.4, depth_m=1.5), RovThrust(surge=0.2, depth_m=1.5)),
        (RovThrust(surge=0.0, sway=0.4, depth_m=1.5), RovThrust(surge=0.0, sway=0.2, depth_m=1.5)),
        (RovThrust(surge=0.0, yaw=0.4, depth_m=1.5), RovThrust(surge=0.0, yaw=0.2, depth_m=1.5)),
    ):
        a = RovModel(RovParams(pilot_gain=0.5), np.array([0.0, 0.0, 1.5]), 0.0)
        b = RovModel(RovParams(pilot_gain=1.0), np.array([0.0, 0.0, 1.5]), 0.0)
        a.command(cmd_half)
        b.command(cmd_full)
        run(a, 2.0)
        run(b, 2.0)
        assert a.thrust_n == pytest.approx(b.thrust_n, abs=1e-12)
        assert a.position_m == pytest.approx(b.position_m, abs=1e-12)
        assert a.yaw_rad == pytest.approx(b.yaw_rad, abs=1e-12)
    with pytest.raises(ValueError, match="pilot_gain"):
        RovParams(pilot_gain=0.0)
    with pytest.raises(ValueError, match="pilot_gain"):
        RovParams(pilot_gain=1.5)


def test_yaw_rate_loop_matches_its_balance() -> None:
    p = RovParams()
    r_ref = 0.5 * 0.1125 * math.radians(202.5)  # pilot gain 0.5: an 11.4 deg/s demand
    k = 5.0
    # k (r_ref - r) = 1.5 r^2  ->  1.5 r^2 + k r - k r_ref = 0
    expected = (-k + math.sqrt(k * k + 4 * 1.5 * k * r_ref)) / (2 * 1.5)
    m = RovModel(p, np.array([0.0, 0.0, 1.5]), 0.0)
    m.command(RovThrust(surge=0.0, yaw=0.1125, depth_m=1.5))
    run(m, 8.0)
    assert m.yaw_rate_rad_s == pytest.approx(expected, rel=0.01)
    assert steady_yaw_rate_rad_s(p, 0.1125) == pytest.approx(expected, rel=1e-9)
    assert m.yaw_rad > 0.0  # positive yaw command turns right


def test_yaw_moment_mode_matches_its_balance() -> None:
    p = RovParams(thrust_yaw_mode="moment")
    arm = (0.156 + 0.111) * math.sqrt(0.5)
    moment = 0.5 * 0.1125 * 4 * arm * T_REV  # pilot gain 0.5
    expected = math.sqrt(moment / 1.5)
    m = RovModel(p, np.array([0.0, 0.0, 1.5]), 0.0)
    m.command(RovThrust(surge=0.0, yaw=0.1125, depth_m=1.5))
    run(m, 10.0)
    assert m.yaw_rate_rad_s == pytest.approx(expected, rel=0.01)


def test_backward_pull_at_left_back_yaws_left() -> None:
    """Section 5.2: 'the cable is fixed on the left side of the back of the ROV, which induces
    a slight deviation to the left'. A pull towards the feeder (-x) at (-0.23, -0.20) gives a
    moment -0.20 * F about z (down): yaw to the left."""
    for mode in ("rate", "moment"):
        m = RovModel(RovParams(thrust_yaw_mode=mode), np.array([0.0, 0.0, 1.5]), 0.0)
        m.command(RovThrust(surge=0.25, depth_m=1.5))
        run(m, 5.0, force=np.array([-3.0, 0.0, 0.0]))
        assert m.yaw_rad < -0.05, mode
    # attached at the centre: the same pull drags but does not yaw
    centred = RovParams(attachment_x_m=0.0, attachment_y_m=0.0)
    m = RovModel(centred, np.array([0.0, 0.0, 1.5]), 0.0)
    m.command(RovThrust(surge=0.25, depth_m=1.5))
    run(m, 5.0, force=np.array([-3.0, 0.0, 0.0]))
    assert abs(m.yaw_rad) < 1e-9
    assert m.surge_speed_m_s < steady_surge_speed_m_s(centred, 0.25) - 0.02


def test_lateral_pull_at_the_back_yaws_left_and_drifts() -> None:
    # force to the right (+y) behind the centre: moment x_a * F_y = -0.23 F < 0 (left)
    m = RovModel(RovParams(), np.array([0.0, 0.0, 1.5]), 0.0)
    m.command(RovThrust(surge=0.0, depth_m=1.5))
    run(m, 3.0, force=np.array([0.0, 2.0, 0.0]))
    assert m.yaw_rad < -0.05
    assert m.position_m[1] > 0.1  # drift with the pull


def test_yaw_setpoint_holds_against_a_tether_moment_with_p_offset() -> None:
    p = RovParams()
    m = RovModel(p, np.array([0.0, 0.0, 1.5]), 0.0)
    m.command(RovSetpoint(surge_speed_m_s=0.0, depth_m=1.5, yaw_rad=0.0))
    force = np.array([-3.0, 0.0, 0.0])
    run(m, 20.0, force=force)
    # P yaw loop: kp psi = M(psi), with the world pull rotated into the body frame:
    # M = x_a F_by - y_a F_bx = x_a (-sin psi F) - y_a (cos psi F), F = -3 N
    psi = 0.0
    for _ in range(50):  # fixed point of psi = M(psi) / kp
        moment = -0.23 * (-math.sin(psi) * -3.0) - (-0.20) * (math.cos(psi) * -3.0)
        psi = moment / p.yaw_kp_n_m_rad
    assert psi == pytest.approx(-0.0588, abs=5e-4)
    assert m.yaw_rad == pytest.approx(psi, rel=0.01)


def test_depth_hold_offset_is_net_buoyancy_over_kp() -> None:
    p = RovParams()
    m = RovModel(p, np.array([0.0, 0.0, 0.0]), 0.0)
    m.command(RovThrust(surge=0.0, depth_m=1.5))
    run(m, 20.0)
    # kp (1.5 - z) = B_net  ->  z = 1.5 - 1.0 / 150
    assert m.position_m[2] == pytest.approx(1.5 - 1.0 / 150.0, abs=1e-4)
    assert abs(m.position_m[2] - 1.5) < 0.02
    assert m.vertical_thrust_n == pytest.approx(1.0, abs=1e-3)


def test_no_depth_command_floats_up_to_the_surface() -> None:
    m = RovModel(RovParams(), np.array([0.0, 0.0, 0.3]), 0.0)
    m.command(RovThrust(surge=0.0, depth_m=None))
    run(m, 30.0)
    assert m.position_m[2] == 0.0
    assert m.vertical_thrust_n == 0.0


def test_saturation_respects_the_thruster_limits() -> None:
    m = RovModel(RovParams(), np.array([0.0, 0.0, 1.5]), 0.0)
    m.command(RovSetpoint(surge_speed_m_s=2.5, depth_m=6.0, yaw_rad=math.radians(170)))
    worst_fwd, worst_rev = 0.0, 0.0
    for _ in range(1000):
        m.step(DT, ZERO, ZERO)
        worst_fwd = max(worst_fwd, float(m.thrust_n.max()))
        worst_rev = min(worst_rev, float(m.thrust_n.min()))
    assert worst_fwd <= T_FWD + 1e-9
    assert worst_rev >= -T_REV - 1e-9
    assert worst_rev == pytest.approx(-T_REV)  # it does saturate
    assert m.horizontal_saturation < 1.0


@settings(max_examples=40, deadline=None)
@given(
    surge=st.floats(-1, 1),
    yaw=st.floats(-1, 1),
    sway=st.floats(-1, 1),
    fx=st.floats(-50, 50),
    fy=st.floats(-50, 50),
)
def test_thrusts_always_within_limits(
    surge: float, yaw: float, sway: float, fx: float, fy: float
) -> None:
    m = RovModel(RovParams(), np.array([0.0, 0.0, 1.0]), 0.3)
    m.command(RovThrust(surge=surge, yaw=yaw, sway=sway, depth_m=2.0))
    f = np.array([fx, fy, 0.0])
    for _ in range(50):
        m.step(0.005, f, ZERO)
        assert np.all(m.thrust_n <= T_FWD + 1e-9)
        assert np.all(m.thrust_n >= -T_REV - 1e-9)
        assert np.all(np.isfinite(m.position_m))


def test_power_curve() -> None:
    p = RovParams()
    assert thruster_power_w(p, 0.0) == 0.0
    assert thruster_power_w(p, T_FWD) == pytest.approx(290.0)
    assert thruster_power_w(p, -T_REV) == pytest.approx(290.0)
    assert thruster_power_w(p, T_FWD / 2) == pytest.approx(290.0 * 0.5**1.5)
    fwd = [thruster_power_w(p, t) for t in np.linspace(0.0, T_FWD, 50)]
    rev = [thruster_power_w(p, -t) for t in np.linspace(0.0, T_REV, 50)]
    assert all(b > a for a, b in itertools.pairwise(fwd))
    assert all(b > a for a, b in itertools.pairwise(rev))
    # reverse thrust costs more per newton (T200 is less efficient backwards)
    assert thruster_power_w(p, -10.0) > thruster_power_w(p, 10.0)


def test_total_power_is_the_sum_over_thrusters() -> None:
    p = RovParams()
    m = RovModel(p, np.array([0.0, 0.0, 1.5]), 0.0)
    m.command(RovThrust(surge=0.4, yaw=0.1, depth_m=1.0))
    run(m, 0.5)
    assert m.thruster_power_w == pytest.approx(
        sum(thruster_power_w(p, float(t)) for t in m.thrust_n)
    )
    assert m.thruster_power_w > 0.0


def test_attachment_point_and_velocity() -> None:
    m = RovModel(RovParams(), np.array([1.0, 2.0, 1.5]), math.pi / 2)
    # facing +y: the back is -y, the left side is +x
    assert m.attachment_point_m() == pytest.approx(np.array([1.0 + 0.20, 2.0 - 0.23, 1.5]))
    m.command(RovThrust(surge=0.3, yaw=0.5, depth_m=1.5))
    run(m, 2.0)
    a0 = m.attachment_point_m()
    v0 = m.attachment_velocity_m_s()
    dt = 1e-4
    m.step(dt, ZERO, ZERO)
    fd = (m.attachment_point_m() - a0) / dt
    assert fd == pytest.approx(v0, abs=2e-3)
    assert abs(m.yaw_rate_rad_s) > 0.3  # the rotation part is being tested


def test_current_drifts_the_vehicle_at_rest() -> None:
    m = RovModel(RovParams(), np.array([0.0, 0.0, 1.5]), 0.0)
    m.command(RovThrust(surge=0.0, depth_m=1.5))
    cur = np.array([0.2, 0.0, 0.0])
    for _ in range(round(20.0 / DT)):
        m.step(DT, ZERO, cur)
    assert m.velocity_m_s[0] == pytest.approx(0.2, abs=1e-3)  # carried with the water


def test_yaw_setpoint_takes_the_short_way() -> None:
    m = RovModel(RovParams(), np.array([0.0, 0.0, 2.0]), math.radians(90))
    m.command(RovSetpoint(surge_speed_m_s=0.0, depth_m=2.0, yaw_rad=math.pi))
    run(m, 0.5)
    assert m.yaw_rate_rad_s > 0.0  # 90 -> 180 deg is a right turn
    run(m, 6.0)
    assert math.degrees(m.yaw_rad) == pytest.approx(180.0, abs=0.5)


def test_telemetry() -> None:
    m = RovModel(RovParams(), np.array([0.0, 0.0, 1.5]), 0.0)
    m.command(RovThrust(surge=0.25, depth_m=1.5))
    run(m, 1.0)
    tel = m.telemetry(1.0, 7)
    assert tel.speed_source is SpeedSource.MEASURED
    assert tel.speed_m_s == m.surge_speed_m_s
    assert tel.surge_thrust == 0.25 and tel.speed_command_m_s is None
    assert tel.depth_m == pytest.approx(m.position_m[2])
    m.command(RovSetpoint(surge_speed_m_s=0.2, depth_m=1.5, yaw_rad=math.pi))
    run(m, 8.0)
    tel = m.telemetry(9.0, 8)
    assert tel.speed_command_m_s == 0.2 and tel.surge_thrust is None
    assert tel.yaw_rad is not None and -math.pi <= tel.yaw_rad < math.pi


def test_determinism() -> None:
    def trace() -> np.ndarray:
        m = RovModel(RovParams(), np.array([0.0, 0.0, 0.5]), 0.0)
        out = []
        for k in range(3000):
            if k == 1000:
                m.command(RovSetpoint(surge_speed_m_s=0.3, depth_m=2.0, yaw_rad=-0.7))
            f = np.array([-2.0 * math.sin(k * 0.01), 0.5, 0.2])
            m.step(DT, f, np.array([0.05, -0.02, 0.0]))
            out.append((*m.position_m, m.yaw_rad, m.thruster_power_w))
        return np.array(out)

    assert np.array_equal(trace(), trace())


def test_validation() -> None:
    with pytest.raises(ValueError, match="mass_kg"):
        RovParams(mass_kg=-1.0)
    with pytest.raises(ValueError, match="damping_quadratic_surge"):
        RovParams(damping_quadratic_surge_n_s2_m2=float("nan"))
    with pytest.raises(ValueError, match="thrust_yaw_mode"):
        RovParams(thrust_yaw_mode="spin")  # type: ignore[arg-type]
    m = RovModel(RovParams(), np.array([0.0, 0.0, 1.0]), 0.0)
    with pytest.raises(ValueError, match="surge"):
        m.command(RovThrust(surge=1.5))
    with pytest.raises(ValueError, match="depth_m"):
        m.command(RovSetpoint(surge_speed_m_s=0.1, depth_m=float("nan"), yaw_rad=0.0))
    with pytest.raises(ValueError, match="dt_s"):
        m.step(0.0, ZERO, ZERO)
    with pytest.raises(ValueError, match="finite"):
        m.step(DT, np.array([np.nan, 0.0, 0.0]), ZERO)
    with pytest.raises(ValueError, match="position_m"):
        RovModel(RovParams(), np.array([0.0, np.inf, 0.0]), 0.0)
    with pytest.raises(ValueError, match="surge_thrust_fraction"):
        steady_surge_speed_m_s(RovParams(), 2.0)


def test_params_replace_keeps_validation() -> None:
    with pytest.raises(ValueError, match="thruster_max_reverse_n"):
        dataclasses.replace(RovParams(), thruster_max_reverse_n=0.0)


def test_sway_speed_loop() -> None:
    m = RovModel(RovParams(), np.array([0.0, 0.0, 1.0]), 0.0)
    m.command(RovSetpoint(surge_speed_m_s=0.0, depth_m=1.0, yaw_rad=0.0, sway_speed_m_s=0.2))
    run(m, 6.0)
    assert m.sway_speed_m_s == pytest.approx(0.2, abs=0.002)
    assert m.velocity_m_s[1] == pytest.approx(0.2, abs=0.002)  # yaw 0: body y = world y


def test_complex_trajectory_converges_in_dt_and_ends_as_commanded() -> None:
    from controller.trajectories import TRAJECTORIES

    traj = TRAJECTORIES["complex"]
    ends = []
    for dt in (0.002, 0.005):
        m = RovModel(RovParams(), np.array([0.0, 0.0, 0.5]), 0.0)
        for k in range(round(traj.duration_s / dt)):
            m.command(traj.command_at(k * dt))
            m.step(dt, ZERO, ZERO)
        ends.append(m.position_m.copy())
        assert math.degrees(m.yaw_rad) == pytest.approx(180.0, abs=0.5)
        assert m.position_m[2] == pytest.approx(2.0 - 1.0 / 150.0, abs=1e-3)
        assert abs(m.surge_speed_m_s) < 0.01
    assert np.linalg.norm(ends[0] - ends[1]) < 0.01
