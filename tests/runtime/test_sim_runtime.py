"""The runtime over the real simulated plant (build_sim_runtime): lock-step determinism, the
stale-input fail-safe through the sim rig, and the closed loop of the issue's acceptance test."""

from __future__ import annotations

import asyncio
import dataclasses
import math
from typing import Any

import numpy as np
import pytest

from app.evaluation.cases import scenario_changes as _scenario_changes
from app.runtime.clock import LockstepClock
from app.runtime.factory import build_sim_runtime, default_scenario
from app.runtime.runtime import Runtime
from controller.commands import AlarmCode, Mode, SetMode
from controller.signals import FeederCommand, FlexSample
from controller.trajectories import TRAJECTORIES

LOOP_HZ = 25.0


def tank_runtime(seed: int = 0, mode: str = "gap") -> Runtime:
    scenario = default_scenario(**_scenario_changes("linear", mode), seed=seed)
    return build_sim_runtime(scenario=scenario, seed=seed, loop_hz=LOOP_HZ, clock=LockstepClock())


async def start_in_mode(rt: Runtime, mode: Mode, trajectory: str) -> None:
    await rt.run_ticks(1)  # first samples
    answer = rt.post(SetMode(mode, source="test"))
    await rt.sim.start_trajectory(trajectory)
    await rt.run_ticks(1)
    assert answer.result().accepted, answer.result().reason


def _plain(snapshot: Any) -> tuple[Any, ...]:
    """Everything deterministic in a snapshot (not wall time nor compute timings)."""
    plant = snapshot.plant
    arrays = tuple(
        getattr(plant, f.name).tobytes()
        if isinstance(getattr(plant, f.name), np.ndarray)
        else getattr(plant, f.name)
        for f in dataclasses.fields(plant)
    )
    return (
        snapshot.seq,
        snapshot.t_s,
        snapshot.status,
        snapshot.feeder,
        snapshot.vehicle,
        snapshot.sim,
        arrays,
    )


def _record(seed: int, ticks: int) -> list[tuple[Any, ...]]:
    async def main() -> list[tuple[Any, ...]]:
        rt = tank_runtime(seed)
        frames: list[tuple[Any, ...]] = []
        rt.add_observer(lambda s: frames.append(_plain(s)))
        await start_in_mode(rt, Mode.GAP, "linear")
        await rt.run_ticks(ticks)
        await rt.stop()
        return frames

    return asyncio.run(main())


def test_lockstep_runtime_is_deterministic() -> None:
    # 12 s: through the 25 % forward thrust phase, the feeder working
    a = _record(seed=7, ticks=300)
    b = _record(seed=7, ticks=300)
    assert len(a) == len(b) == 302
    assert a == b
    c = _record(seed=8, ticks=300)  # the comparison can fail: sensor noise follows the seed
    assert [f[3] for f in a] != [f[3] for f in c] or [f[2] for f in a] != [f[2] for f in c]
    lengths = [f[2].length_m for f in a]
    assert max(lengths) - min(lengths) > 0.2  # the feeder did move the cable


def test_real_time_policy_gives_the_lockstep_results() -> None:
    """Same seed, same ticks: the real-time clock (on a manual monotonic clock, no overruns)
    and the lock-step clock produce identical snapshots."""
    from app.runtime.clock import RealTimeClock
    from tests.runtime.runtime_fakes import ManualTime

    async def run(clock: Any) -> list[tuple[Any, ...]]:
        scenario = default_scenario(**_scenario_changes("linear", "gap"), seed=3)
        rt = build_sim_runtime(scenario=scenario, seed=3, loop_hz=LOOP_HZ, clock=clock)
        frames: list[tuple[Any, ...]] = []
        rt.add_observer(lambda s: frames.append(_plain(s)))
        await start_in_mode(rt, Mode.GAP, "linear")
        await rt.run_ticks(200)
        assert rt.loop_stats().overruns == 0
        await rt.stop()
        return frames

    manual = ManualTime(start_s=1000.0)
    real = asyncio.run(run(RealTimeClock(monotonic=manual.monotonic, sleep=manual.sleep)))
    lock = asyncio.run(run(LockstepClock()))
    assert len(real) == len(lock) == 202
    assert real == lock
    assert manual.now_s == pytest.approx(1000.0 + 201 / LOOP_HZ)  # it really slept to deadlines


class GatedFlex:
    """The sim rig's flex driver with a cue to stop delivering new samples (the last one is
    returned again, as a driver whose sensor went silent does)."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.silent = False
        self._last: FlexSample | None = None

    def open(self) -> None:
        self.inner.open()

    def close(self) -> None:
        self.inner.close()

    def status(self) -> Any:
        return self.inner.status()

    def read(self) -> FlexSample | None:
        if not self.silent:
            self._last = self.inner.read()
        return self._last


class RecordingFeeder:
    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.writes: list[FeederCommand] = []

    def open(self) -> None:
        self.inner.open()

    def close(self) -> None:
        self.inner.close()

    def status(self) -> Any:
        return self.inner.status()

    def read(self) -> Any:
        return self.inner.read()

    def write(self, command: FeederCommand) -> None:
        self.writes.append(command)
        self.inner.write(command)


def test_stale_flex_holds_the_feeder_within_one_tick_and_recovers() -> None:
    async def main() -> None:
        rt = tank_runtime()
        flex = GatedFlex(rt.rig.flex)
        feeder = RecordingFeeder(rt.rig.feeder)
        rt.rig.flex = flex  # type: ignore[misc]
        rt.rig.feeder = feeder  # type: ignore[misc]
        await start_in_mode(rt, Mode.GAP, "linear")
        await rt.run_ticks(300)  # t = 12 s: ROV moving out, feeder paying out
        assert not rt.latest().status.failsafe
        assert any(abs(w.pwm) > 0.05 for w in feeder.writes[-25:])
        flex.silent = True
        last = flex._last
        assert last is not None
        max_age = rt.config().staleness.flex_max_age_s
        n0 = len(feeder.writes)
        statuses = []
        rt.add_observer(lambda s: statuses.append(s.status))
        await rt.run_ticks(round((max_age + 0.5) * LOOP_HZ))
        writes = feeder.writes[n0:]
        # the first tick whose flex age exceeds the limit holds the feeder, and every later one
        stale = [i for i, st in enumerate(statuses) if st.t_s - last.t_s > max_age + 1e-9]
        assert stale, "the run never reached the stale age"
        first = stale[0]
        assert all(w == FeederCommand.hold() for w in writes[first:])
        assert all(statuses[i].failsafe for i in stale)
        assert AlarmCode.FLEX_STALE in {a.code for a in statuses[first].alarms}
        assert not any(statuses[i].failsafe for i in range(first))  # not before it was stale
        flex.silent = False
        await rt.run_ticks(10)
        assert not rt.latest().status.failsafe
        assert AlarmCode.FLEX_STALE not in {a.code for a in rt.latest().status.alarms}
        await rt.stop()
        assert feeder.writes[-1] == FeederCommand.hold()

    asyncio.run(main())


# The acceptance test. Threshold fixed by the issue: do not lower it.
IN_BAND_M = 0.15
REQUIRED_FRACTION = 0.80


def linear_gap_in_band_fraction() -> tuple[float, dict[str, float]]:
    async def main() -> tuple[float, dict[str, float]]:
        rt = tank_runtime()
        rows: list[tuple[float, float, float]] = []

        def record(s: Any) -> None:
            gap = s.plant.true_gap_m
            target = s.status.target_gap_m
            rows.append(
                (s.t_s, math.nan if gap is None else gap, math.nan if target is None else target)
            )

        await start_in_mode(rt, Mode.GAP, "linear")
        rt.add_observer(record)
        await rt.run_ticks(round(TRAJECTORIES["linear"].duration_s * LOOP_HZ))
        await rt.stop()
        a = np.asarray(rows)
        err = np.abs(a[:, 1] - a[:, 2])
        inside = np.where(np.isfinite(err), err <= IN_BAND_M, False)
        phases = {}
        for name, lo, hi in (
            ("lead_in", 0, 5),
            ("forward", 5, 20),
            ("stop", 20, 25),
            ("backward", 25, 35),
            ("tail", 35, 41),
        ):
            sel = (a[:, 0] >= lo) & (a[:, 0] < hi)
            phases[name] = float(inside[sel].mean())
        return float(inside.mean()), phases

    return asyncio.run(main())


def test_gap_control_holds_the_gap_on_the_linear_trajectory() -> None:
    fraction, phases = linear_gap_in_band_fraction()
    detail = ", ".join(f"{k} {v:.0%}" for k, v in phases.items())
    print(
        f"\nlinear trajectory, gap mode: |gap - target| <= {IN_BAND_M} m for "
        f"{fraction:.1%} of the ticks ({detail})"
    )
    assert fraction >= REQUIRED_FRACTION, f"in band {fraction:.1%} ({detail})"


def test_a_tick_failure_in_the_sim_holds_the_feeder() -> None:
    async def main() -> None:
        rt = tank_runtime()
        feeder = RecordingFeeder(rt.rig.feeder)
        rt.rig.feeder = feeder  # type: ignore[misc]
        await start_in_mode(rt, Mode.GAP, "linear")
        await rt.run_ticks(150)
        real_tick = rt.controller.tick

        def broken(inputs: Any) -> Any:
            raise RuntimeError("injected")

        rt.controller.tick = broken  # type: ignore[method-assign]
        await rt.run_ticks(2)
        assert feeder.writes[-2:] == [FeederCommand.hold()] * 2
        assert rt.latest().loop.tick_errors == 2 and rt.latest().status.failsafe
        rt.controller.tick = real_tick  # type: ignore[method-assign]
        await rt.run_ticks(2)
        assert not rt.latest().status.failsafe
        await rt.stop()

    asyncio.run(main())


@pytest.mark.parametrize("name", sorted(TRAJECTORIES))
def test_every_trajectory_starts_on_the_sim(name: str) -> None:
    async def main() -> None:
        rt = tank_runtime()
        await start_in_mode(rt, Mode.HOLD, name)
        await rt.run_ticks(5)
        sim = rt.latest().sim
        assert sim is not None and sim.trajectory == name
        assert sim.rov_command == TRAJECTORIES[name].command_at(sim.trajectory_t_s or 0.0)
        await rt.stop()

    asyncio.run(main())


def test_the_rov_outrunning_the_feeder_is_not_hauled_against() -> None:
    """The defect: gap mode under an operator limit of 0.05 m/s, the ROV driven away at
    0.6 m/s. The saturated flex (1.178 m) caps the gap error, the gap loop asked for 0.05 m/s
    while the line went out at 0.58 m/s, and the speed loop hauled against the ROV at PWM -1:
    22.7 N on the ROV for as long as it drove. Now the feeder free-wheels (critical
    line_dragged) with only its back-drive friction on the line, and gap control resumes
    once the ROV stops."""
    from app.runtime.factory import demo_scenario
    from controller.commands import SetTargets
    from controller.signals import RovSetpoint

    async def main() -> None:
        rt = build_sim_runtime(scenario=demo_scenario(), clock=LockstepClock(), loop_hz=LOOP_HZ)
        await rt.run_ticks(1)
        modes = [rt.post(SetMode(Mode.GAP, source="t"))]
        modes.append(rt.post(SetTargets(max_line_speed_m_s=0.05, source="t")))
        await rt.run_ticks(50)
        assert all(a.result().accepted for a in modes)
        await rt.sim.drive_rov(RovSetpoint(0.6, 2.0, 0.0))
        await rt.run_ticks(int(8 * LOOP_HZ))  # the V stretches within 5 s, then 3 s dragged
        pulls, pwms = [], []
        for _ in range(int(5 * LOOP_HZ)):
            s = await rt.run_ticks(1)
            assert s.plant is not None and s.feeder is not None
            pulls.append(s.plant.pull_n)
            pwms.append(s.status.pwm_command)
            assert s.plant.line_speed_m_s > 0.5  # dragged out at the ROV's pace
        alarms = {a.code: a for a in s.status.alarms}
        assert alarms[AlarmCode.LINE_DRAGGED].severity.value == "critical"
        assert s.status.mode is Mode.GAP
        assert max(pulls) < 8.0, max(pulls)  # was 22.7 N hauling at PWM -1
        assert min(pwms) == 0.0 and max(pwms) == 0.0  # free-wheeling, no powered haul
        # the ROV stops: the line slows, gap control resumes and pays out nothing more
        await rt.sim.drive_rov(RovSetpoint(0.0, 2.0, 0.0))
        await rt.run_ticks(int(6 * LOOP_HZ))
        s = rt.latest()
        await rt.stop()
        assert AlarmCode.LINE_DRAGGED not in {a.code for a in s.status.alarms}
        assert s.status.mode is Mode.GAP and not s.status.failsafe
        assert abs(s.status.line_speed_m_s) <= 0.06  # back under the operator's 0.05 m/s

    asyncio.run(main())


def test_usv_follow_in_the_simulated_plant() -> None:
    """The feeder on the simulated USV (issue 14), the ROV driven away at 0.4 m/s in gap mode
    with usv_follow on: the USV leaves its hold once the ROV is 8 m away and trails it inside
    the band; with the closing-speed feed-forward the gap tracks its target closer than
    without (measured: mean |gap - target| 0.008 m vs 0.023 m over 20-60 s)."""
    from app.runtime.factory import demo_scenario
    from controller.commands import SetUsvFollow
    from controller.config import ControllerConfig, UsvFollowConfig
    from controller.signals import RovSetpoint

    async def run(feedforward: float) -> tuple[float, float, list[str]]:
        rt = build_sim_runtime(
            scenario=demo_scenario(with_usv=True),
            clock=LockstepClock(),
            loop_hz=LOOP_HZ,
            config=ControllerConfig(usv=UsvFollowConfig(feedforward=feedforward)),
        )
        await rt.run_ticks(2)
        answers = [rt.post(SetMode(Mode.GAP, source="t")), rt.post(SetUsvFollow(True, "t"))]
        await rt.run_ticks(1)
        assert all(a.result().accepted for a in answers)
        await rt.sim.drive_rov(RovSetpoint(0.4, 2.0, 0.0))
        errors, states, offsets = [], [], []
        for _ in range(int(40 * LOOP_HZ)):
            s = await rt.run_ticks(1)
            states.append(s.status.usv_state)
            if s.t_s > 20.0:
                assert s.status.gap_m is not None and s.status.target_gap_m is not None
                errors.append(abs(s.status.gap_m - s.status.target_gap_m))
                assert s.status.usv_offset_m is not None
                offsets.append(s.status.usv_offset_m)
        assert s.plant is not None and s.plant.usv_position_m is not None
        usv_north = float(s.plant.usv_position_m[0])
        await rt.stop()
        assert "usv" in s.links
        assert min(offsets) >= 3.0 and max(offsets) <= 8.0
        assert max(errors) <= 0.15
        return float(np.mean(errors)), usv_north, states

    without, _, _ = asyncio.run(run(0.0))
    with_ff, usv_north, states = asyncio.run(run(1.0))
    assert states[0] == "holding" and "following" in states
    assert usv_north > 10.0  # it went with the ROV (which is ~22 m out)
    assert with_ff < 0.6 * without, (with_ff, without)


def test_a_2_s_flex_dropout_on_the_linear_trajectory_runs_on_the_grace() -> None:
    """Issue 14, two measurements (docs/control.md "Two measurements: flex and tension"): the
    flex goes silent for 2 s at t = 10 s of the linear trajectory (ROV out at 25 % thrust).
    Without a grace the feeder holds for 1.5 s and the V opens against the brake (gap
    0.77 -> 1.12 m, pull 0.82 N); with ``gap.flex_grace_s`` = 2 s it follows the ROV's speed,
    never held, GAP_DEGRADED warning, the gap within 0.1 m of where it was, a lower pull."""
    from controller.config import ControllerConfig

    async def run(grace_s: float) -> tuple[float, float, set[AlarmCode], int]:
        base = ControllerConfig()
        cfg = dataclasses.replace(base, gap=dataclasses.replace(base.gap, flex_grace_s=grace_s))
        scenario = default_scenario(**_scenario_changes("linear", "gap"), seed=0)
        rt = build_sim_runtime(
            scenario=scenario, seed=0, loop_hz=LOOP_HZ, clock=LockstepClock(), config=cfg
        )
        flex = GatedFlex(rt.rig.flex)
        rt.rig.flex = flex  # type: ignore[misc]
        await start_in_mode(rt, Mode.GAP, "linear")
        before: list[float] = []
        window: list[Any] = []
        while rt.latest().t_s < 14.0:
            t = rt.latest().t_s
            flex.silent = 10.0 <= t < 12.0
            s = await rt.run_ticks(1)
            assert s.plant is not None and s.plant.true_gap_m is not None
            if 9.5 <= s.t_s < 10.0:
                before.append(s.plant.true_gap_m)
            elif s.t_s >= 10.0:
                window.append(s)
        await rt.stop()
        gap0 = sum(before) / len(before)
        dev = max(abs(s.plant.true_gap_m - gap0) for s in window)
        pull = max(s.plant.pull_n for s in window)
        codes = {a.code for s in window for a in s.status.alarms}
        return dev, pull, codes, sum(1 for s in window if s.status.failsafe)

    held_dev, held_pull, held_codes, held_ticks = asyncio.run(run(0.0))
    dev, pull, codes, failsafe_ticks = asyncio.run(run(2.0))
    print(
        f"\n2 s flex dropout, linear, t = 10 s: hold (today) {held_ticks / LOOP_HZ:.2f} s held, "
        f"gap moved {held_dev:.3f} m, pull {held_pull:.2f} N; grace 2 s: "
        f"{failsafe_ticks / LOOP_HZ:.2f} s held, gap moved {dev:.3f} m, pull {pull:.2f} N"
    )
    assert held_ticks > 0.4 * 2.0 * LOOP_HZ and AlarmCode.FLEX_STALE in held_codes
    assert held_dev > 0.25  # the test can fail: holding lets the V open
    assert failsafe_ticks == 0
    assert AlarmCode.GAP_DEGRADED in codes and AlarmCode.FLEX_STALE not in codes
    assert dev <= 0.1
    assert pull < held_pull


def test_the_gap_target_follows_the_water_past_a_hovering_rov() -> None:
    """The ROV holds station (speed set-point 0) in a 0.3 m/s current from ahead: over ground
    it is still, through the water it makes 0.3 m/s, and the V-system streams as at 0.3 m/s.
    The gap target is the model's at the water speed (issue 14), not the rest target."""
    from app.runtime.factory import demo_scenario
    from controller.signals import RovSetpoint

    async def main() -> tuple[float, float, float]:
        rt = build_sim_runtime(scenario=demo_scenario(), clock=LockstepClock(), loop_hz=LOOP_HZ)
        await rt.run_ticks(2)
        assert rt.post(SetMode(Mode.GAP, source="t")) is not None
        await rt.sim.drive_rov(RovSetpoint(0.0, 2.0, 0.0))
        await rt.sim.set_current((-0.3, 0.0, 0.0))  # flowing towards the feeder: against the ROV
        s = await rt.run_ticks(int(30 * LOOP_HZ))
        await rt.stop()
        assert s.vehicle is not None and s.vehicle.water_speed_m_s is not None
        assert s.status.target_gap_m is not None and s.status.rov_speed_m_s is not None
        return s.vehicle.water_speed_m_s, s.status.rov_speed_m_s, s.status.target_gap_m

    water, ground, target = asyncio.run(main())
    from app.runtime.factory import default_scenario, gap_table_for

    table = gap_table_for(default_scenario().vsystem)
    assert water == pytest.approx(0.3, abs=0.03) and abs(ground) < 0.03
    assert target == pytest.approx(table.target_gap_m(water), abs=0.02)
    assert target > table.target_gap_m(0.0) + 0.2  # not the rest target


def test_the_tension_estimate_against_the_plants_true_tension() -> None:
    """Issue 14: the current-based tension estimate (TetherStatus.tension_estimate_n, from the
    motor current) against the plant's true tension at the feeder, over the linear trajectory
    in gap mode, every tick the motor is powered. Error band (docs/control.md, "Two
    measurements"): bias within +-0.1 N, sd below 0.3 N, worst tick within 1.5 N (measured:
    bias about +0.03 N, sd 0.11-0.19 N, max 1.1 N on the three trajectories)."""

    async def main() -> np.ndarray:
        rt = tank_runtime(seed=0, mode="gap")
        pairs: list[tuple[float, float]] = []
        vehicle = rt.rig.vehicle
        vehicle = getattr(vehicle, "inner", vehicle)  # the sim rig's driver (reset wrapper)

        def record(s: Any) -> None:
            status = vehicle.last_status
            if status is not None and status.tension_estimate_n is not None:
                pairs.append((status.tension_estimate_n, s.plant.feeder_tension_n))

        rt.add_observer(record)
        await start_in_mode(rt, Mode.GAP, "linear")
        await rt.run_ticks(int(TRAJECTORIES["linear"].duration_s * LOOP_HZ))
        await rt.stop()
        return np.array(pairs)

    pairs = asyncio.run(main())
    assert len(pairs) > 500  # most of the run powered
    err = pairs[:, 0] - pairs[:, 1]
    bias, sd, worst = float(err.mean()), float(err.std()), float(np.abs(err).max())
    print(f"\ntension estimate - true: bias {bias:+.3f} N, sd {sd:.3f} N, max {worst:.2f} N")
    assert abs(bias) <= 0.1 and sd <= 0.3 and worst <= 1.5, (bias, sd, worst)
