"""The feeder on the simulated USV in the plant (issue 14): node 0 follows the USV's feeder
point, a still USV in calm water is the fixed feeder, the tension acts on the USV, runs are
bit-identical for the same seeds, the snapshot carries the USV's pose, and SimRig's USV and
vehicle drivers."""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest

from controller.signals import UsvTarget, UsvTelemetry
from hardware.interfaces import Driver, LinkState
from hardware.sim.params import UsvParams, WaveParams
from hardware.sim.plant import Plant
from hardware.sim.rig import SimRig, SimUsvDriver
from hardware.sim.scenario import section_3_3, step_script

WAVES = WaveParams(significant_height_m=0.5, peak_period_s=3.0, direction_rad=0.3, seed=2)


def _plant(usv: UsvParams | None, seed: int = 0) -> Plant:
    return Plant(
        section_3_3(rov_script=step_script(start_s=1.0), usv=usv), np.random.default_rng(seed)
    )


def _entry(f: np.ndarray) -> np.ndarray:
    """Where the cable enters the water: the feeder point, or below it on the surface."""
    return np.array([f[0], f[1], max(f[2], 0.0)])


def test_node_0_is_at_the_usvs_feeder_point_every_step() -> None:
    """Node 0 follows the USV's feeder point; when a crest lifts the feeder out of the water
    it is on the surface right below it (the cable hangs through the air)."""
    p = _plant(UsvParams(waves=WAVES))
    assert p.usv is not None
    np.testing.assert_allclose(p.tether.x[0], _entry(p.usv.feeder_point_m()), atol=1e-12)
    p.command_usv(UsvTarget(3.0, 2.0))
    zs = []
    for _ in range(400):  # 8 s
        p.step(p.scenario.vehicle_dt_s)
        f = p.usv.feeder_point_m()
        np.testing.assert_allclose(p.tether.x[0], _entry(f), atol=1e-12)
        snap = p.snapshot()
        np.testing.assert_allclose(snap.feeder_position_m, _entry(f), atol=1e-12)
        zs.append(f[2])
    assert p.usv.x_m > 1.5  # it moved towards the target, the feeder with it
    assert max(zs) > 0.1 and min(zs) < -0.1  # heaved: under water and out of it
    assert p.segment_length_error_max < 1e-3


def test_a_still_usv_in_calm_water_is_the_fixed_feeder_bit_for_bit() -> None:
    """No waves, no tension on the USV (it cannot move): the plant is the fixed-feeder
    plant, bit for bit, feeder point at the scenario's feeder_position_m."""

    def run(usv: UsvParams | None) -> tuple[np.ndarray, list[float], list[float]]:
        p = _plant(usv)
        gaps, pulls = [], []
        while p.t_s < 15.0 - 1e-9:
            p.step(0.1)
            gaps.append(float(p.true_gap_m or 0.0))
            pulls.append(p.pull_n)
        return p.tether.positions().copy(), gaps, pulls

    fixed = run(None)
    still = run(UsvParams(tether_force=False))
    assert np.array_equal(fixed[0], still[0]) and fixed[1] == still[1] and fixed[2] == still[2]


def test_with_the_tension_on_the_usv_a_holding_usv_stays_close_to_the_fixed_result() -> None:
    """Section 3.3's step with the USV holding (tension on, calm water): it drifts well
    under a millimetre, and the gap and pull differ from the fixed feeder's by less than a
    micrometre and a micronewton (measured 6.8e-7 m, 1.5e-7 N; drift 4.5e-5 m)."""
    fixed, held = _plant(None), _plant(UsvParams())
    assert held.usv is not None
    dgap, dpull, drift = 0.0, 0.0, 0.0
    while fixed.t_s < 30.0 - 1e-9:
        fixed.step(0.1)
        held.step(0.1)
        dgap = max(dgap, abs((fixed.true_gap_m or 0.0) - (held.true_gap_m or 0.0)))
        dpull = max(dpull, abs(fixed.pull_n - held.pull_n))
        drift = max(drift, float(np.linalg.norm(held.tether.x[0] - fixed.tether.x[0])))
    print(f"\nheld USV: gap within {dgap:.2e} m, pull within {dpull:.2e} N, drift {drift:.2e} m")
    assert drift < 1e-3 and dgap < 1e-5 and dpull < 1e-5
    assert drift > 0.0  # the tension did act on it


def test_the_tether_tension_at_the_feeder_acts_on_the_usv() -> None:
    """The feeder braked, the ROV drives away until the line is taut: the USV feels the first
    segment's tension along node 0 -> node 1 (as the snapshot reports) and is pulled towards
    the ROV until its station-keeping answers; without the coupling it does not move."""

    def run(usv: UsvParams) -> tuple[Plant, list[np.ndarray], list[float]]:
        p = Plant(
            section_3_3(rov_script=step_script(start_s=0.5, duration_s=60.0), usv=usv),
            np.random.default_rng(0),
        )
        assert p.usv is not None
        x0 = p.usv.x_m
        forces, moved = [], []
        for _ in range(250):  # 25 s
            p.step(0.1)
            snap = p.snapshot()
            assert snap.usv_tether_force_n is not None
            f = snap.usv_tether_force_n
            d = p.tether.x[1] - p.tether.x[0]
            if np.linalg.norm(f) > 0.0:  # along node 0 -> node 1
                assert float(np.dot(f, d)) == pytest.approx(
                    float(np.linalg.norm(f) * np.linalg.norm(d)), rel=1e-9
                )
            forces.append(f.copy())
            moved.append(p.usv.x_m - x0)
        return p, forces, moved

    _, forces, moved = run(UsvParams())
    big = max(forces, key=lambda f: float(np.linalg.norm(f)))
    print(f"\nlargest tension on the USV: {big} N; pulled {max(moved):.3f} m towards the ROV")
    assert big[0] > 5.0  # taut towards the ROV (+x)
    assert max(moved) > 0.01
    _, _, still = run(UsvParams(tether_force=False))
    assert max(abs(m) for m in still) == 0.0


def test_same_seeds_give_bit_identical_runs_and_the_wave_seed_changes_the_sea() -> None:
    def run(wave_seed: int, seed: int) -> tuple[np.ndarray, np.ndarray, list[int]]:
        p = _plant(UsvParams(waves=dataclasses.replace(WAVES, seed=wave_seed)), seed)
        p.command_usv(UsvTarget(2.0, -1.0))
        counts = []
        while p.t_s < 4.0 - 1e-9:
            p.step(0.1)
            s = p.flex_sample()
            counts.append(-1 if s is None else s.counts)
        snap = p.snapshot()
        assert snap.usv_position_m is not None
        return p.tether.positions().copy(), snap.usv_position_m, counts

    a, b = run(2, 7), run(2, 7)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and a[2] == b[2]
    c = run(3, 7)
    assert not np.array_equal(a[1], c[1])  # another sea
    d = run(2, 8)
    assert np.array_equal(a[1], d[1])  # the sensor's seed does not touch the waves


def test_the_snapshot_has_the_usvs_pose_and_none_without_a_usv() -> None:
    snap = _plant(None).snapshot()
    assert snap.usv_position_m is None and snap.usv_yaw_rad is None
    assert snap.usv_pitch_rad is None and snap.usv_roll_rad is None
    assert snap.usv_velocity_m_s is None and snap.usv_tether_force_n is None
    p = _plant(UsvParams(heading_rad=0.5, waves=WAVES))
    p.step(2.0)
    snap = p.snapshot()
    u = p.usv
    assert u is not None and snap.usv_position_m is not None
    np.testing.assert_array_equal(snap.usv_position_m, [u.x_m, u.y_m, -u.heave_m])
    assert snap.usv_yaw_rad == u.psi_rad and snap.usv_pitch_rad == u.pitch_rad
    assert snap.usv_roll_rad == u.roll_rad and snap.usv_pitch_rad != 0.0
    # the feeder starts at the scenario's feeder_position_m: centre = feeder - R lever
    q = _plant(UsvParams(heading_rad=0.5))
    assert q.usv is not None
    lever = -0.9
    assert q.usv.x_m == pytest.approx(-lever * math.cos(0.5), abs=1e-12)
    assert q.usv.y_m == pytest.approx(-lever * math.sin(0.5), abs=1e-12)
    np.testing.assert_allclose(q.tether.x[0], [0.0, 0.0, 0.0], atol=1e-12)


def test_without_a_usv_the_rig_has_none_and_the_plant_refuses_usv_targets() -> None:
    p = _plant(None)
    assert SimRig(p).usv is None and p.usv_telemetry(1) is None
    with pytest.raises(ValueError, match=r"no \[usv\]"):
        p.command_usv(UsvTarget(1.0, 1.0))
    with pytest.raises(ValueError, match="no USV"):
        SimUsvDriver(p)


def test_the_sim_usv_driver_reads_commands_and_closes_holding() -> None:
    p = _plant(UsvParams())
    rig = SimRig(p)
    drv = rig.usv
    assert isinstance(drv, SimUsvDriver) and isinstance(drv, Driver)
    assert drv.read() is None and drv.status().state == LinkState.CLOSED
    drv.command(UsvTarget(5.0, 5.0))  # closed: ignored
    assert p.usv is not None and p.usv.holding
    rig.open()
    first = drv.read()
    assert isinstance(first, UsvTelemetry) and first.guided and first.armed and first.link_ok
    assert drv.read() is first  # one sample per plant step
    drv.command(UsvTarget(5.0, 5.0))
    rig.advance(10.0)
    tel = drv.read()
    assert tel is not None and tel is not first and tel.seq == first.seq + 1
    assert tel.t_s == p.t_s
    assert (tel.north_m, tel.east_m) == (p.usv.x_m, p.usv.y_m)  # north = x, east = y
    v = p.usv.velocity_m_s
    assert (tel.velocity_north_m_s, tel.velocity_east_m_s) == (v[0], v[1])
    assert tel.heading_rad == p.usv.psi_rad and 0.5 < tel.heading_rad < 1.1  # towards NE
    with pytest.raises(ValueError, match="UsvTarget"):
        drv.command(UsvTarget(math.nan, 0.0))
    assert p.usv.target_m == (5.0, 5.0)
    rig.close()
    assert p.usv.holding and drv.read() is None
    held = p.usv.target_m
    assert held == (p.usv.x_m, p.usv.y_m)


def test_the_sim_vehicle_driver_gives_the_rovs_north_and_east() -> None:
    p = _plant(None)
    rig = SimRig(p)
    rig.open()
    rig.advance(5.0)
    tel = rig.vehicle.read()
    assert tel is not None
    pos = p.vehicle.position_m
    assert (tel.north_m, tel.east_m) == (float(pos[0]), float(pos[1]))
    assert tel.north_m is not None and tel.north_m > 4.0  # the step moved it forward (+x)


def test_the_dynamic_rov_with_the_feeder_on_a_usv_in_waves_stays_consistent() -> None:
    """The BlueROV2-like vehicle (the tether's end carries its mass) and the USV moving in
    1 m waves: node 0 on the feeder point, the segments inextensible to 0.1 % (the feeder
    lifted out of the water and node 0 left there stretched a short first segment by 70 %
    before node 0 was put on the surface below it), finite state."""
    s = section_3_3(
        vehicle="rov",
        rov_script=step_script(start_s=1.0, duration_s=8.0),
        usv=UsvParams(waves=WaveParams(significant_height_m=1.0, peak_period_s=3.0)),
    )
    p = Plant(s, np.random.default_rng(0))
    assert p.usv is not None
    p.command_usv(UsvTarget(2.0, 1.0))
    for _ in range(150):  # 15 s
        p.step(0.1)
        np.testing.assert_allclose(p.tether.x[0], _entry(p.usv.feeder_point_m()), atol=1e-12)
        assert np.all(np.isfinite(p.tether.positions()))
    print(f"\nsegment length error max {p.segment_length_error_max:.2e}")
    assert p.segment_length_error_max < 1e-3
    assert p.usv.x_m > 1.0


def test_a_deep_copy_of_a_plant_with_a_usv_runs_on_identically() -> None:
    """The runtime warms numba up on a deep copy (app/runtime/factory.py warm_up_plant): the
    copy's USV and waves are independent of the original and continue bit for bit."""
    p = _plant(UsvParams(waves=WAVES))
    p.command_usv(UsvTarget(2.0, 2.0))
    p.step(1.0)
    q = copy.deepcopy(p)
    assert q.usv is not None and q.usv is not p.usv
    p.step(2.0)
    q.step(2.0)
    assert np.array_equal(p.tether.positions(), q.tether.positions())
    assert (p.usv.x_m, p.usv.heave_m) == (q.usv.x_m, q.usv.heave_m)  # type: ignore[union-attr]
