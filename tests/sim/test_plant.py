"""Plant mechanics: determinism, the feeder and its encoder, node insertion/removal, the
no-V-system mode, the snapshot, current and seabed."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.params import FeederParams, TetherParams, VSystemParams
from controller.signals import FeederCommand, RovSetpoint
from hardware.sim.params import ScriptedCommand
from hardware.sim.plant import Plant
from hardware.sim.scenario import section_3_3, step_script
from hardware.sim.tether import discretise

LENGTH_TOL = 0.005


def test_same_seed_gives_bit_identical_runs() -> None:
    def run(seed: int) -> tuple[np.ndarray, list[int], float]:
        p = Plant(section_3_3(rov_script=step_script(start_s=0.5)), np.random.default_rng(seed))
        counts = []
        while p.t_s < 3.0 - 1e-9:
            p.step(0.1)
            f = p.flex_sample()
            counts.append(-1 if f is None else f.counts)
        return p.tether.positions().copy(), counts, p.pull_n

    a, b, c = run(7), run(7), run(8)
    assert np.array_equal(a[0], b[0]) and a[1] == b[1] and a[2] == b[2]
    # the physics is noise-free, the sensor noise is seeded
    assert np.array_equal(a[0], c[0])
    assert a[1] != c[1]


def test_paying_out_2_m_adds_2_m_plus_minus_one_tick() -> None:
    s = section_3_3()
    p = Plant(s, np.random.default_rng(0))
    mpt = s.feeder.metres_per_tick
    length0 = p.tether.deployed_length_m
    n0 = p.tether.n
    ticks0 = p.feeder.ticks
    p.feeder.set_command(FeederCommand(pwm=0.3))
    target = ticks0 + math.ceil(2.0 / mpt)
    speeds = []
    while p.feeder.ticks < target:
        p.step(s.vehicle_dt_s)
        speeds.append(p.feeder.line_speed_m_s)
        assert p.t_s < 30.0
    p.feeder.set_command(FeederCommand.hold())
    p.step(0.1)
    ticks = p.feeder.ticks - ticks0
    paid_true = p.tether.deployed_length_m - length0
    print(
        f"\npaid {paid_true:.5f} m true, {ticks * mpt:.5f} m by {ticks} ticks "
        f"({mpt * 1e3:.3f} mm/tick)"
    )
    assert abs(paid_true - ticks * mpt) <= mpt
    assert 2.0 <= ticks * mpt < 2.0 + 0.05  # stopped at the first step past 2 m
    # constant speed (after the motor's first-order rise) and nodes inserted at the feeder
    steady = np.array(speeds[len(speeds) // 2 :])
    assert np.ptp(steady) < 0.02 * np.mean(steady)
    assert p.tether.n >= n0 + 7
    assert p.segment_length_error_max < LENGTH_TOL
    fb = p.feeder.feedback()
    assert fb is not None and fb.encoder_ticks == p.feeder.ticks and fb.brake_engaged


def test_haul_in_removes_nodes_and_is_continuous() -> None:
    s = section_3_3()
    p = Plant(s, np.random.default_rng(0))
    length0 = p.tether.deployed_length_m
    n0 = p.tether.n
    p.feeder.set_command(FeederCommand(pwm=-0.4))
    prev = p.tether.positions().copy()
    max_jump = 0.0
    for _ in range(150):  # 3 s
        p.step(s.vehicle_dt_s)
        x = p.tether.positions()
        # compare the nodes on the ROV side (indices from the end do not shift)
        m = min(len(x), len(prev)) - 1
        jump = float(np.max(np.linalg.norm(x[-m:] - prev[-m:], axis=1)))
        max_jump = max(max_jump, jump)
        prev = x.copy()
    hauled = length0 - p.tether.deployed_length_m
    ticks = -p.feeder.ticks
    assert hauled > 1.0
    assert abs(hauled - ticks * s.feeder.metres_per_tick) <= s.feeder.metres_per_tick
    assert p.tether.n < n0 - 3
    assert max_jump < 0.03  # no jumps: < 3 cm per 20 ms step anywhere
    assert p.segment_length_error_max < LENGTH_TOL
    assert p.feeder.motor_current_a() < 0.0  # hauling in against the tension


def test_free_wheeling_feeder_holds_below_t1c_and_is_back_driven_above() -> None:
    s = section_3_3(feeder_initial="free")
    p = Plant(s, np.random.default_rng(0))
    p.advance_to(10.0)  # the initial V settles (a brief pull above T1c turns the wheel a bit)
    ticks_rest = p.feeder.ticks
    assert abs(ticks_rest) < 100
    p.advance_to(15.0)  # slack cable at rest: tension far below T1c, the wheel stays
    assert p.feeder.tension_n < 0.5 * s.vsystem.t1c_n
    assert p.feeder.ticks == ticks_rest
    # pull the cable taut: ROV drives away; tension rises above T1c and the wheel turns
    p.command_vehicle(RovSetpoint(0.8, 0.5, 0.0))
    p.advance_to(35.0)
    assert p.feeder.ticks > 1000
    # paying out at the ROV's speed against T1c (plus the wheel's inertia, still catching up)
    assert s.vsystem.t1c_n <= p.feeder.tension_n < 2.0 * s.vsystem.t1c_n
    assert p.feeder.line_speed_m_s == pytest.approx(0.8, rel=0.1)


def test_no_vsystem_mode_has_no_gap_and_no_flex() -> None:
    p = Plant(section_3_3(compliant=False), np.random.default_rng(0))
    p.advance_to(1.0)
    assert p.true_gap_m is None and p.flex_sample() is None and p.bend_rad is None
    snap = p.snapshot()
    assert snap.buoys_m is None and snap.ballast_m is None


def test_snapshot_is_a_frozen_copy() -> None:
    p = Plant(section_3_3(rov_script=step_script(start_s=0.0)), np.random.default_rng(0))
    p.advance_to(1.0)
    snap = p.snapshot()
    before = snap.nodes_m.copy()
    p.advance_to(2.0)
    assert np.array_equal(snap.nodes_m, before)
    assert snap.t_s == pytest.approx(1.0)
    assert snap.buoys_m is not None and snap.buoys_m.shape == (2, 3)
    assert snap.true_gap_m == pytest.approx(
        float(np.linalg.norm(snap.buoys_m[0] - snap.buoys_m[1]))
    )
    assert np.allclose(snap.nodes_m[-1], snap.attachment_m)
    assert np.allclose(snap.nodes_m[0], snap.feeder_position_m)
    assert snap.deployed_length_m == pytest.approx(p.scenario.deployed_length_m, abs=0.2)
    with pytest.raises(AttributeError):
        snap.t_s = 3.0  # type: ignore[misc]


def test_current_drifts_the_slack_and_loads_the_rov() -> None:
    p = Plant(section_3_3(), np.random.default_rng(0))
    p.set_current((0.0, 0.3, 0.0))  # to the right
    p.advance_to(15.0)
    x = p.tether.positions()
    assert float(np.mean(x[:, 1])) > 0.3
    assert p.pull_vector_n[1] > 0.0  # the drag pulls the ROV to the right as well
    assert p.segment_length_error_max < LENGTH_TOL


def test_seabed_stops_a_heavy_tether() -> None:
    s = section_3_3(
        compliant=False,
        vsystem=VSystemParams(tether=TetherParams(net_weight_n_m=0.5)),
        seabed_depth_m=1.5,
    )
    p = Plant(s, np.random.default_rng(0))
    p.advance_to(10.0)
    x = p.tether.positions()
    assert float(np.max(x[:, 2])) <= 1.5 + 1e-9
    assert int(np.sum(x[:, 2] > 1.5 - 1e-6)) >= 5  # lying on the bottom


def test_rejects_bad_inputs() -> None:
    p = Plant(section_3_3(), np.random.default_rng(0))
    with pytest.raises(ValueError, match="pwm"):
        p.feeder.set_command(FeederCommand(pwm=1.5))
    with pytest.raises(ValueError, match="pwm"):
        p.feeder.set_command(FeederCommand(pwm=float("nan")))
    with pytest.raises(ValueError, match="current"):
        p.set_current((0.0, float("inf"), 0.0))
    with pytest.raises(ValueError, match="dt_s"):
        p.step(-1.0)


@settings(max_examples=40, deadline=None)
@given(
    total=st.floats(3.0, 60.0),
    offset=st.floats(0.0, 2.0),
    fine=st.floats(0.02, 0.1),
    coarse=st.floats(0.1, 0.5),
)
def test_discretisation_respects_segment_limits(
    total: float, offset: float, fine: float, coarse: float
) -> None:
    ell = 0.6
    if total <= offset + 2 * ell:
        with pytest.raises(ValueError, match="shorter than the V-system"):
            discretise(total, fine, coarse, 0.5, offset, ell)
        return
    rest, arcs = discretise(total, fine, coarse, 0.5, offset, ell)
    assert rest.sum() == pytest.approx(total, rel=1e-12)
    assert arcs is not None
    cum = np.concatenate([[0.0], np.cumsum(rest[::-1])])  # arc from the ROV end
    for s in arcs:  # a node exactly at each body
        assert np.min(np.abs(cum - s)) < 1e-9
    mid = 0.5 * (cum[1:] + cum[:-1])
    in_fine = (mid > arcs[0] - 0.5) & (mid < arcs[2] + 0.5)
    seg = rest[::-1]
    assert np.all(seg[in_fine] <= fine * (1 + 1e-9))
    assert np.all(seg <= coarse * (1 + 1e-9))


def test_plant_uses_the_feeder_params() -> None:
    s = section_3_3(feeder=FeederParams(wheel_radius_m=0.02, ticks_per_rev=100))
    p = Plant(s, np.random.default_rng(0))
    p.feeder.set_command(FeederCommand(pwm=0.5))
    p.advance_to(1.0)
    # ticks = paid / (2 pi R / N), integers
    paid = p.tether.deployed_length_m - Plant(s, np.random.default_rng(0)).tether.deployed_length_m
    assert isinstance(p.feeder.ticks, int)
    assert p.feeder.ticks == math.floor(paid / (2 * math.pi * 0.02 / 100) + 1e-6)


def test_scripted_commands_move_the_kinematic_vehicle() -> None:
    s = section_3_3(rov_script=(ScriptedCommand(1.0, RovSetpoint(0.4, 0.5, 0.0)),))
    p = Plant(s, np.random.default_rng(0))
    x0 = float(p.vehicle.position_m[0])
    p.advance_to(1.0)
    assert float(p.vehicle.position_m[0]) == pytest.approx(x0)
    p.advance_to(4.0)
    # 0.4 m/s reached after 1.3 s (Section 3.3): 3 s of motion = 0.4 * (3 - 1.3 / 2)
    assert float(p.vehicle.position_m[0]) - x0 == pytest.approx(0.4 * (3.0 - 0.65), abs=0.01)
    tel = p.vehicle_telemetry()
    assert tel.speed_m_s == pytest.approx(0.4) and tel.depth_m == pytest.approx(0.5)


def test_small_steps_add_up_to_whole_vehicle_steps() -> None:
    p = Plant(section_3_3(), np.random.default_rng(0))
    vdt = p.scenario.vehicle_dt_s
    for _ in range(10):
        p.step(vdt / 4)
    assert p.t_s == pytest.approx(2 * vdt)
    p.advance_to(1.0)
    assert p.t_s == pytest.approx(1.0)
    p.advance_to(0.5)  # never backwards
    assert p.t_s == pytest.approx(1.0)


def test_a_taut_braked_tether_holds_the_rov_at_full_thrust() -> None:
    from controller.signals import RovThrust

    s = section_3_3(
        vehicle="rov", rov_script=(ScriptedCommand(0.0, RovThrust(surge=1.0, depth_m=0.5)),)
    )
    p = Plant(s, np.random.default_rng(0))
    length = p.tether.deployed_length_m
    p.advance_to(20.0)  # taut after ~8 s
    dist = float(np.linalg.norm(p.vehicle.attachment_point_m() - p.tether.x[0]))
    assert dist <= length + 0.005  # held on its tether (straight: distance = length)
    assert dist > length - 0.05
    assert p.pull_n > 30.0  # the thrust is taken by the tether
    assert p.segment_length_error_max < LENGTH_TOL


def test_current_schedule_is_interpolated_and_a_moving_feeder_carries_the_cable() -> None:
    from hardware.sim.params import CurrentPoint

    s = section_3_3(
        current_schedule=(CurrentPoint(0.0, (0.0, 0.0, 0.0)), CurrentPoint(2.0, (0.2, -0.1, 0.0))),
        feeder_velocity_m_s=(0.3, 0.0, 0.0),
        rov_script=(ScriptedCommand(0.0, RovSetpoint(0.3, 0.5, 0.0)),),
    )
    p = Plant(s, np.random.default_rng(0))
    p.advance_to(1.0)
    assert np.allclose(p.current_m_s, (0.1, -0.05, 0.0), atol=0.003)  # at the step start
    p.advance_to(3.0)
    assert np.allclose(p.current_m_s, (0.2, -0.1, 0.0))  # held after the last point
    p.advance_to(10.0)
    snap = p.snapshot()
    assert np.allclose(snap.feeder_position_m, (3.0, 0.0, 0.0))
    # feeder and ROV move together: the whole system translates, nothing is torn
    assert float(np.mean(snap.nodes_m[:, 0])) > 3.0
    assert p.segment_length_error_max < LENGTH_TOL
    p.set_current((0.0, 0.0, 0.0))  # an explicit current overrides the schedule
    p.advance_to(11.0)
    assert np.allclose(p.current_m_s, 0.0)


@settings(max_examples=8, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-1.0, 1.0), st.booleans(), st.booleans()), min_size=1, max_size=6)
)
def test_encoder_tracks_the_true_deployed_length_under_any_feeder_commands(
    commands: list[tuple[float, bool, bool]],
) -> None:
    s = section_3_3()
    p = Plant(s, np.random.default_rng(0))
    mpt = s.feeder.metres_per_tick
    length0 = p.tether.deployed_length_m
    for pwm, enable, brake in commands:
        p.feeder.set_command(FeederCommand(pwm=pwm, enable=enable, brake=brake))
        p.step(0.5)
        true_paid = p.tether.deployed_length_m - length0
        # deployed length is known to the controller only through the ticks: +-1 tick
        assert abs(true_paid - p.feeder.ticks * mpt) <= mpt
        assert p.segment_length_error_max < LENGTH_TOL
