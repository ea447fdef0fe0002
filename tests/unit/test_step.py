"""The pure tick in closed loop with a tiny test double of the feeder wheel (first-order motor,
ideal brake, integer encoder): release exactness, length limits, encoder stall, bumpless mode
switches and every limit in every mode (hypothesis), determinism, configuration."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controller.commands import (
    AlarmCode,
    Mode,
    OperatorCommand,
    Release,
    SetMode,
    SetTargets,
    Stop,
)
from controller.config import ControllerConfig, Gains, Limits, ReleaseConfig
from controller.signals import (
    FeederCommand,
    FeederFault,
    FeederFeedback,
    FlexSample,
    SpeedSource,
    VehicleTelemetry,
)
from controller.step import FeederController, TickInputs, TickOutput
from tests.doubles import SettableGap

DT = 0.04
CFG = ControllerConfig()
MPT = CFG.feeder.metres_per_tick
HOLD = FeederCommand.hold()


class WheelDouble:
    """Feeder wheel: first-order motor (no-load speed = pwm * v_max, time constant tau), ideal
    short-circuit brake, free-wheel when disabled (line pulled at ``pull_m_s``), integer
    encoder (floor of position / metres-per-tick). ``broken_encoder`` freezes the count."""

    def __init__(self, cfg: ControllerConfig, tau_s: float = 0.08, ticks0: int = 5000) -> None:
        self.R = cfg.feeder.wheel_radius_m
        self.mpt = cfg.feeder.metres_per_tick
        self.vmax = cfg.feeder.max_line_speed_m_s
        self.tau = tau_s
        self.v = 0.0
        self.x = ticks0 * self.mpt + 0.5 * self.mpt  # mid-tick start
        self.cmd = HOLD
        self.seq = 0
        self.pull_m_s = 0.0
        self.broken_encoder = False
        self._frozen: int | None = None

    def write(self, cmd: FeederCommand) -> None:
        self.cmd = cmd

    def step(self, dt: float, n: int = 8) -> None:
        h = dt / n
        for _ in range(n):
            if self.cmd.brake:
                self.v = 0.0
            elif self.cmd.enable:
                self.v += (self.cmd.pwm * self.vmax - self.v) * h / self.tau
            else:
                self.v += (self.pull_m_s - self.v) * h / self.tau
            self.x += self.v * h

    @property
    def ticks(self) -> int:
        t = math.floor(self.x / self.mpt)
        if self.broken_encoder:
            if self._frozen is None:
                self._frozen = t
            return self._frozen
        return t

    def feedback(self, t: float) -> FeederFeedback:
        self.seq += 1
        applied = 0.0 if (self.cmd.brake or not self.cmd.enable) else self.cmd.pwm
        return FeederFeedback(
            t,
            self.seq,
            self.ticks,
            self.v / self.R,
            applied,
            1.0,
            12.0,
            brake_engaged=self.cmd.brake,
        )


class LinearModel:
    def target_gap_m(self, speed_m_s: float) -> float:
        return 0.5 + 0.5 * abs(speed_m_s)


class ConstantModel:
    def __init__(self, gap_m: float) -> None:
        self.gap_m = gap_m

    def target_gap_m(self, speed_m_s: float) -> float:
        return self.gap_m


class Rig:
    """Controller + wheel double + gap stand-in, ticked at DT."""

    def __init__(
        self,
        cfg: ControllerConfig = CFG,
        gap_m: float = 0.7,
        mode: Mode = Mode.HOLD,
        model: LinearModel | ConstantModel | None = None,
    ) -> None:
        self.wheel = WheelDouble(cfg)
        self.sensor = SettableGap(gap_m)
        self.c = FeederController(
            cfg, model if model is not None else LinearModel(), self.sensor, initial_mode=mode
        )
        self.k = 0
        self.outs: list[TickOutput] = []

    @property
    def t(self) -> float:
        return self.k * DT

    def tick(self, *commands: OperatorCommand) -> TickOutput:
        t = self.t
        out = self.c.tick(
            TickInputs(
                t,
                self.wheel.feedback(t),
                FlexSample(t, self.k, 2000),
                VehicleTelemetry(t, self.k, 0.4, SpeedSource.MEASURED, 1.5, 0.0),
                commands,
            )
        )
        self.wheel.write(out.feeder_command)
        self.wheel.step(DT)
        self.k += 1
        self.outs.append(out)
        return out

    def run(self, n: int) -> TickOutput:
        out = self.tick()
        for _ in range(n - 1):
            out = self.tick()
        return out


# ---------------------------------------------------------------------------- release


@pytest.mark.parametrize("length_m", [2.0, 0.37, 0.0005])
def test_release_pays_out_exactly_and_returns_to_hold(length_m: float) -> None:
    rig = Rig()
    rig.run(3)
    start = rig.wheel.ticks
    o = rig.tick(Release(length_m=length_m))
    assert o.results[0].accepted and o.status.mode == Mode.RELEASE
    assert o.status.previous_mode == Mode.HOLD
    n = 0
    while rig.c.mode == Mode.RELEASE:
        rig.tick()
        n += 1
        assert n < 2000, "release did not end"
    rig.run(50)  # back in hold: decelerated and braked
    assert rig.outs[-1].feeder_command == HOLD
    want = round(length_m / MPT)  # 2 m = 16297 ticks of 0.1227 mm
    assert abs((rig.wheel.ticks - start) - want) <= 1
    assert rig.c.length_m == pytest.approx(CFG.initial_length_m + length_m, abs=2 * MPT)


def test_release_returns_to_the_previous_mode_and_speed_is_bounded() -> None:
    rig = Rig(gap_m=0.7)  # gap on target at 0.4 m/s: the gap loop requests ~0
    assert rig.tick(SetMode(Mode.GAP)).results[0].accepted
    rig.run(5)
    start = rig.wheel.ticks
    o = rig.tick(Release(length_m=1.0, speed_m_s=5.0))  # bounded to release.max_speed 0.5
    assert o.results[0].accepted
    peak = 0.0
    while rig.c.mode == Mode.RELEASE:
        o = rig.tick()
        peak = max(peak, o.status.target_line_speed_m_s)
    assert o.status.mode == Mode.GAP and o.status.previous_mode == Mode.RELEASE
    assert peak == pytest.approx(0.5)
    # the release ended within one tick of the target
    assert abs((rig.wheel.ticks - start) - round(1.0 / MPT)) <= 1


def test_release_refused_beyond_the_max_length_and_while_releasing() -> None:
    rig = Rig()
    rig.run(2)
    o = rig.tick(Release(length_m=15.01))  # 10 + 15.01 > 25
    assert not o.results[0].accepted and "above the maximum 25.00 m" in o.results[0].reason
    o = rig.tick(Release(length_m=1.0), Release(length_m=1.0))
    assert o.results[0].accepted and not o.results[1].accepted
    assert "already in progress" in o.results[1].reason


def test_auto_release_after_stretched_for_10_s() -> None:
    cfg = replace(
        CFG,
        limits=replace(CFG.limits, max_line_speed_m_s=0.05),
        release=ReleaseConfig(max_speed_m_s=0.05, speed_m_s=0.05),
    )
    rig = Rig(cfg, gap_m=1.15)  # stretched: gap above 1.1 m; the slow feeder cannot follow
    assert rig.tick(SetMode(Mode.GAP)).results[0].accepted  # t = 0: stretched from here
    first_release = None
    for _ in range(int(12.0 / DT)):
        o = rig.tick()
        if o.status.mode == Mode.RELEASE and first_release is None:
            first_release = o.status.t_s
    assert first_release == pytest.approx(10.0, abs=1e-9)
    assert rig.outs[-1].status.previous_mode == Mode.GAP
    assert rig.outs[-1].status.release_remaining_m is not None


def _first_release_t(rig: Rig, seconds: float) -> float | None:
    for _ in range(int(seconds / DT)):
        o = rig.tick()
        if o.status.mode == Mode.RELEASE:
            return o.status.t_s
    return None


def test_no_auto_release_while_the_gap_loop_tracks_a_high_target() -> None:
    """Gap 1.17 m >= stretched_gap_m (1.15) but only 0.09 m above the 1.08 m target: the gap
    loop is tracking (it holds target + v / kp), the V is not at its limit -> no release."""
    rig = Rig(gap_m=1.17, model=ConstantModel(1.08))
    assert rig.tick(SetMode(Mode.GAP)).results[0].accepted
    assert _first_release_t(rig, 20.0) is None
    assert AlarmCode.STRETCHED not in {a.code for a in rig.outs[-1].status.alarms}
    assert rig.outs[-1].status.mode == Mode.GAP
    # at the limit: 1.20 m >= 1.08 + 0.10 -> released after exactly 10 s
    rig = Rig(gap_m=1.20, model=ConstantModel(1.08))
    assert rig.tick(SetMode(Mode.GAP)).results[0].accepted
    assert _first_release_t(rig, 12.0) == pytest.approx(10.0, abs=1e-9)


def _release_profile(rig: Rig) -> float:
    """Run an auto-release to its end (the first tick back in the previous mode); returns
    the peak target line speed."""
    peak = 0.0
    n = 0
    while rig.c.mode == Mode.RELEASE:
        o = rig.tick()
        peak = max(peak, o.status.target_line_speed_m_s)
        n += 1
        assert n < 5000, "release did not end"
    return peak


def test_auto_release_outruns_the_rov_and_stays_exact() -> None:
    # length mode holds 10 m (line speed 0) while the ROV moves at 0.4 m/s: the release runs
    # at max(0.3, 0 + 0.1, 0.4 + 0.1) = 0.5 m/s, pays out 2 m +- 1 tick, keeps the cable
    rig = Rig(gap_m=1.2)
    assert rig.tick(SetMode(Mode.LENGTH)).results[0].accepted
    assert _first_release_t(rig, 10.5) == pytest.approx(10.0, abs=1e-9)
    start_m = rig.outs[-1].status.length_m  # the count the release started from
    peak = _release_profile(rig)
    assert peak == pytest.approx(0.5, abs=1e-9)
    assert rig.outs[-1].status.length_m - start_m == pytest.approx(2.0, abs=1.01 * MPT)
    assert rig.c.mode == Mode.LENGTH
    assert rig.outs[-1].status.target_length_m == pytest.approx(12.0, abs=2 * MPT)


def test_auto_release_is_never_slower_than_the_gap_loop() -> None:
    # gap mode saturated at the operator's 0.6 m/s limit: the auto-release keeps 0.6 m/s
    # (max(0.3, 0.6 + 0.1, 0.4 + 0.1) bounded by 0.6), never the slower 0.3 m/s default
    rig = Rig(gap_m=1.2)
    o = rig.tick(SetMode(Mode.GAP), SetTargets(max_line_speed_m_s=0.6))
    assert all(r.accepted for r in o.results)
    t_rel = _first_release_t(rig, 10.5)
    assert t_rel == pytest.approx(10.0, abs=1e-9)
    assert rig.outs[-2].status.target_line_speed_m_s == pytest.approx(0.6)  # saturated before
    start_m = rig.outs[-1].status.length_m
    peak = _release_profile(rig)
    assert peak == pytest.approx(0.6, abs=1e-9)
    assert rig.outs[-1].status.length_m - start_m == pytest.approx(2.0, abs=1.01 * MPT)
    assert rig.c.mode == Mode.GAP


def test_stretched_alarm_when_auto_release_is_impossible() -> None:
    cfg = replace(CFG, initial_length_m=24.0)  # + 2 m would exceed 25 m
    rig = Rig(cfg, gap_m=1.15)
    assert rig.tick(SetMode(Mode.LENGTH)).results[0].accepted  # holds 24 m: stays stretched
    o = rig.run(int(9.9 / DT))
    assert AlarmCode.STRETCHED not in {a.code for a in o.status.alarms}
    o = rig.run(5)
    alarm = [a for a in o.status.alarms if a.code == AlarmCode.STRETCHED]
    assert alarm and "auto-release impossible" in alarm[0].message
    assert o.status.mode == Mode.LENGTH


# ---------------------------------------------------------------------------- length limits


def test_payout_stops_exactly_at_the_max_length() -> None:
    cfg = replace(CFG, initial_length_m=24.0)
    rig = Rig(cfg)
    assert rig.tick(SetMode(Mode.LENGTH, target_length_m=25.0)).results[0].accepted
    assert rig.tick(SetTargets(target_length_m=25.0)).results[0].accepted
    rig.c.apply_config(replace(cfg, gains=replace(cfg.gains, length_kp_1_s=50.0)))  # push hard
    speed_at_reach = None
    for _ in range(int(20 / DT)):
        o = rig.tick()
        if o.feeder_command.brake and speed_at_reach is None and o.status.length_m > 24.5:
            speed_at_reach = abs(o.status.line_speed_m_s)
    final = rig.c.length_m
    assert rig.outs[-1].feeder_command == HOLD
    assert AlarmCode.LENGTH_MAX in {a.code for a in rig.outs[-1].status.alarms}
    assert speed_at_reach is not None
    # stopped within one tick of the maximum, plus one control tick of travel at arrival speed
    assert 25.0 - 2 * MPT <= final <= 25.0 + speed_at_reach * DT + MPT
    # and it did reach the limit rather than stopping short
    assert final >= 25.0 - 2 * MPT


def test_passive_taut_free_wheels_but_brakes_at_the_max_length() -> None:
    cfg = replace(CFG, initial_length_m=24.5)
    rig = Rig(cfg)
    rig.wheel.pull_m_s = 0.3  # the ROV pulls the unpowered cable out
    assert rig.tick(SetMode(Mode.PASSIVE_TAUT)).results[0].accepted
    o = rig.run(25)
    assert o.feeder_command.enable is False and rig.wheel.v > 0.25  # free-wheeling
    rig.run(int(3 / DT))
    assert rig.outs[-1].feeder_command == HOLD
    assert 25.0 <= rig.c.length_m <= 25.0 + 0.3 * DT + 2 * MPT


def test_haul_in_stops_at_the_min_length() -> None:
    cfg = replace(CFG, initial_length_m=1.5)
    rig = Rig(cfg, gap_m=0.3)  # very slack: gap loop hauls in at full speed
    assert rig.tick(SetMode(Mode.GAP)).results[0].accepted
    rig.run(int(15 / DT))
    assert rig.outs[-1].feeder_command == HOLD
    assert 1.0 - 0.01 <= rig.c.length_m <= 1.0 + 2 * MPT
    assert AlarmCode.LENGTH_MIN in {a.code for a in rig.outs[-1].status.alarms}
    # the gap turns taut: payout is allowed again from the minimum
    rig.sensor.gap_m = 0.9
    o = rig.run(10)
    assert not o.feeder_command.brake and o.status.target_line_speed_m_s > 0.0


@pytest.mark.parametrize("mode", list(Mode))
def test_every_mode_stops_payout_at_the_max_length(mode: Mode) -> None:
    """Each mode asked to pay out near the maximum (taut gap, ROV at 0.4 m/s, a length target
    above the limit is refused so length mode targets the limit itself): the length never
    passes the maximum by more than one control tick of travel, and the speed and acceleration
    limits hold on every tick."""
    cfg = replace(CFG, initial_length_m=24.7)
    rig = Rig(cfg, gap_m=1.05)
    rig.wheel.pull_m_s = 0.4  # the ROV pulls when the feeder is unpowered
    if mode == Mode.RELEASE:
        first = rig.tick(Release(length_m=0.3))
    elif mode == Mode.LENGTH:
        first = rig.tick(SetMode(mode, target_length_m=25.0))
    else:
        first = rig.tick(SetMode(mode))
    assert first.results[0].accepted, first.results
    rig.run(int(8 / DT))
    lim = cfg.limits
    peak = max(o.status.length_m for o in rig.outs)
    assert peak <= lim.max_length_m + 0.4 * DT + 2 * MPT
    for a, b in zip(rig.outs, rig.outs[1:], strict=False):
        assert abs(b.status.target_line_speed_m_s) <= lim.max_line_speed_m_s + 1e-12
        both_powered = all(o.feeder_command.enable and not o.feeder_command.brake for o in (a, b))
        if both_powered and mode != Mode.PASSIVE_TAUT:
            dv = b.status.target_line_speed_m_s - a.status.target_line_speed_m_s
            assert abs(dv) <= lim.max_line_accel_m_s2 * DT + 1e-9
    if mode not in (Mode.HOLD, Mode.FIXED_NO_COMPLIANT, Mode.PASSIVE, Mode.PASSIVE_SLACK):
        assert peak >= lim.max_length_m - 0.05  # it did pay out up to the limit


# ---------------------------------------------------------------------------- encoder stall


def test_encoder_stall_motor_off_latched_and_cleared_by_a_mode_command() -> None:
    rig = Rig(gap_m=1.0)  # taut: pays out
    assert rig.tick(SetMode(Mode.GAP)).results[0].accepted
    rig.run(25)
    assert rig.outs[-1].feeder_command.pwm > 0.3
    rig.wheel.broken_encoder = True
    t_broken = rig.t
    latched_at = None
    for _ in range(40):
        o = rig.tick()
        if AlarmCode.ENCODER_STALL in {a.code for a in o.status.alarms}:
            latched_at = o.status.t_s
            break
    assert latched_at is not None
    assert latched_at - t_broken <= CFG.stall.time_s + 3 * DT
    assert o.feeder_command == HOLD and o.status.mode == Mode.HOLD and o.status.failsafe
    rig.wheel.broken_encoder = False
    rig.wheel._frozen = None
    o = rig.run(10)  # encoder works again, but the fault stays latched
    assert AlarmCode.ENCODER_STALL in {a.code for a in o.status.alarms}
    o = rig.tick(Release(length_m=0.5))
    assert not o.results[0].accepted and "encoder stall" in o.results[0].reason
    o = rig.tick(SetMode(Mode.GAP))
    assert o.results[0].accepted
    assert AlarmCode.ENCODER_STALL not in {a.code for a in o.status.alarms}
    o = rig.run(5)  # running again (the shaped gap target starts from the measured gap)
    assert not o.feeder_command.brake and o.feeder_command.pwm > 0.0
    assert AlarmCode.ENCODER_STALL not in {a.code for a in o.status.alarms}


# ---------------------------------------------------------------------------- bumpless

ALL_MODES = list(Mode)


def step_bound(cfg: ControllerConfig) -> float:
    return cfg.gains.pwm_rate_limit_1_s * DT + 1e-12


def check_bumpless(outs: list[TickOutput], cfg: ControllerConfig) -> None:
    """No jump in the motor command: between powered ticks |d pwm| <= rate * dt; power starts
    from |pwm| <= rate * dt; the driver is disabled only from |pwm| <= rate * dt; the brake
    engages only at low speed (<= brake_speed_m_s), after brake_after_s at zero target speed,
    or at a length limit."""
    bound = step_bound(cfg)
    wait = round(cfg.limits.brake_after_s / DT)
    for i in range(1, len(outs)):
        a, b = outs[i - 1], outs[i]
        assert not b.status.failsafe
        ca, cb = a.feeder_command, b.feeder_command
        pa = ca.enable and not ca.brake
        pb = cb.enable and not cb.brake
        if pa and pb:
            assert abs(cb.pwm - ca.pwm) <= bound, (a.status, b.status)
        elif pb:
            assert abs(cb.pwm) <= bound
        elif pa and not cb.enable:
            assert abs(ca.pwm) <= bound
        elif pa and cb.brake:
            codes = {x.code for x in b.status.alarms}
            slow = abs(b.status.line_speed_m_s) <= cfg.limits.brake_speed_m_s
            timed_out = i > wait and all(
                o.status.target_line_speed_m_s == 0.0 for o in outs[i - wait : i]
            )
            at_limit = AlarmCode.LENGTH_MAX in codes or AlarmCode.LENGTH_MIN in codes
            assert slow or timed_out or at_limit, (a.status, b.status)


def test_every_pair_of_modes_switches_bumplessly() -> None:
    for m1 in ALL_MODES:
        for m2 in ALL_MODES:
            rig = Rig(gap_m=0.95)  # taut: the gap modes pay out
            rig.tick(Release(length_m=1.0) if m1 == Mode.RELEASE else SetMode(m1))
            rig.run(20)
            rig.tick(Release(length_m=1.0) if m2 == Mode.RELEASE else SetMode(m2))
            rig.run(20)
            check_bumpless(rig.outs, CFG)


mode_steps = st.lists(
    st.tuples(st.sampled_from(ALL_MODES), st.integers(1, 30), st.floats(0.2, 1.2)),
    min_size=1,
    max_size=8,
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mode_steps)
def test_bumpless_over_random_mode_sequences(steps: list[tuple[Mode, int, float]]) -> None:
    rig = Rig()
    for mode, n, gap in steps:
        rig.sensor.gap_m = gap
        rig.tick(
            Release(length_m=0.5)
            if mode == Mode.RELEASE
            else SetMode(mode, target_length_m=12.0 if mode == Mode.LENGTH else None)
        )
        rig.run(n)
    check_bumpless(rig.outs, CFG)


# ---------------------------------------------------------------------------- limits, fuzzed


def fnan(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.one_of(st.floats(lo, hi), st.just(math.nan))


commands = st.one_of(
    st.builds(SetMode, st.sampled_from(ALL_MODES), st.one_of(st.none(), fnan(-5, 40))),
    st.builds(
        SetTargets,
        st.one_of(st.none(), fnan(-1, 2)),
        st.booleans(),
        st.one_of(st.none(), st.floats(-5, 40)),
        st.one_of(st.none(), fnan(-1, 3)),
    ),
    st.builds(Release, fnan(-1, 30), fnan(-1, 3)),
    st.just(Stop()),
)
feedback_step = st.tuples(
    st.integers(-3000, 3000),  # tick increment this period
    st.floats(-60, 60),  # wheel speed rad/s (independent of the ticks: random feedback)
    st.floats(-1, 1),  # pwm applied
    st.sampled_from([FeederFault.NONE] * 6 + [FeederFault.WATCHDOG, FeederFault.OVERCURRENT]),
    st.booleans(),  # feeder sample delivered this tick
    st.booleans(),  # flex sample delivered this tick
    st.floats(0.0, 1.3),  # gap
    st.lists(commands, max_size=2),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(feedback_step, min_size=2, max_size=120), st.floats(1.0, 25.0))
def test_every_limit_holds_in_every_mode(steps: list[tuple], initial_length: float) -> None:
    cfg = replace(CFG, initial_length_m=initial_length)
    lim = cfg.limits
    sensor = SettableGap(0.7)
    c = FeederController(cfg, LinearModel(), sensor)
    ticks = 0
    last_fb: FeederFeedback | None = None
    last_flex: FlexSample | None = None
    prev: TickOutput | None = None
    for k, (dticks, wheel, pwm_applied, fault, fb_new, flex_new, gap, cmds) in enumerate(steps):
        t = k * DT
        sensor.gap_m = gap
        if fb_new or last_fb is None:
            ticks += dticks
            last_fb = FeederFeedback(t, k, ticks, wheel, pwm_applied, 1.0, 12.0, fault)
        if flex_new:
            last_flex = FlexSample(t, k, 2000)
        out = c.tick(
            TickInputs(
                t,
                last_fb,
                last_flex,
                VehicleTelemetry(t, k, 0.3, SpeedSource.MEASURED, 1.0, 0.0),
                tuple(cmds),
            )
        )
        s, cmd = out.status, out.feeder_command
        assert len(out.results) == len(cmds)
        for r in out.results:
            assert r.accepted or r.reason.endswith(".")
        assert math.isfinite(cmd.pwm) and -1.0 <= cmd.pwm <= 1.0
        v = s.target_line_speed_m_s
        assert abs(v) <= lim.max_line_speed_m_s + 1e-12
        # length limits: never drive beyond, and a target that can still stop before them
        to_max = lim.max_length_m - s.length_m
        to_min = s.length_m - lim.min_length_m
        if v > 0.0:
            assert to_max > MPT and v <= math.sqrt(lim.max_line_accel_m_s2 * to_max) + 1e-9
        if v < 0.0:
            assert to_min > MPT and -v <= math.sqrt(lim.max_line_accel_m_s2 * to_min) + 1e-9
        if to_max <= MPT:  # at the maximum: braked, or powered with no payout target
            assert cmd.brake or (cmd.enable and v <= 0.0)
        # acceleration limit between powered ticks (a cut toward zero by a limit is allowed)
        if (
            prev is not None
            and s.mode != Mode.PASSIVE_TAUT
            and prev.status.mode != Mode.PASSIVE_TAUT
        ):
            pc = prev.feeder_command
            if pc.enable and not pc.brake and cmd.enable and not cmd.brake:
                dv = v - prev.status.target_line_speed_m_s
                toward_zero = (
                    abs(v) < abs(prev.status.target_line_speed_m_s)
                    and v * prev.status.target_line_speed_m_s >= 0.0
                )
                assert abs(dv) <= lim.max_line_accel_m_s2 * DT + 1e-9 or (
                    toward_zero and c.limit_override
                )
        # fail-safes
        age = t - last_fb.t_s
        if age > cfg.staleness.feeder_max_age_s or last_fb.faults != FeederFault.NONE:
            assert cmd == HOLD and s.failsafe
        if s.mode in (Mode.GAP, Mode.GAP_PD, Mode.HYBRID) and (
            last_flex is None or t - last_flex.t_s > cfg.staleness.flex_max_age_s
        ):
            assert cmd == HOLD and s.failsafe
        if (
            prev is not None
            and s.mode == prev.status.mode
            and s.mode in (Mode.HOLD, Mode.FIXED_NO_COMPLIANT, Mode.PASSIVE, Mode.PASSIVE_SLACK)
        ):
            # braked modes only ever decelerate toward zero, then brake
            pv = prev.status.target_line_speed_m_s
            assert abs(v) <= abs(pv) + 1e-12 and v * pv >= 0.0
        prev = out


# ---------------------------------------------------------------------------- determinism


def test_the_tick_is_deterministic() -> None:
    def trace() -> list[tuple[float, bool, float]]:
        rig = Rig(gap_m=0.9)
        rig.tick(SetMode(Mode.GAP))
        rig.run(30)
        rig.tick(SetMode(Mode.HYBRID))
        rig.run(30)
        rig.tick(Release(length_m=0.3))
        rig.run(60)
        return [(o.feeder_command.pwm, o.feeder_command.brake, o.status.length_m) for o in rig.outs]

    assert trace() == trace()


# ---------------------------------------------------------------------------- configuration


def test_config_round_trip_and_validation_messages() -> None:
    cfg = replace(CFG, loop_hz=100.0, gains=Gains(gap_kp_1_s=2.5))
    text = json.dumps(cfg.to_dict())  # plain JSON types only
    again = ControllerConfig.from_dict(json.loads(text))
    assert again == cfg
    assert set(cfg.to_dict()) == {
        "loop_hz",
        "initial_length_m",
        "feeder",
        "gains",
        "limits",
        "staleness",
        "gap",
        "release",
        "stall",
        "tension",
        "usv",
        "motion",  # issue 20
        "length",
    }
    assert ControllerConfig.from_dict({}) == ControllerConfig()
    with pytest.raises(ValueError, match=r"usv\.outer_m \(3\.0\) must be > usv\.inner_m"):
        ControllerConfig.from_dict({"usv": {"inner_m": 3.0, "outer_m": 3.0}})
    with pytest.raises(ValueError, match=r"gains\.gap_kp_1_s must be finite"):
        Gains(gap_kp_1_s=math.nan)
    with pytest.raises(ValueError, match=r"limits\.max_line_speed_m_s must be finite"):
        Limits(max_line_speed_m_s=math.inf)
    with pytest.raises(ValueError, match=r"limits\.max_length_m \(1\.0\) must be > "):
        Limits(min_length_m=2.0, max_length_m=1.0)
    with pytest.raises(
        ValueError,
        match=r"limits\.max_line_speed_m_s \(1\.5\) must be <= "
        r"feeder\.max_line_speed_m_s",
    ):
        ControllerConfig(limits=Limits(max_line_speed_m_s=1.5))
    with pytest.raises(ValueError, match=r"initial_length_m must be <= 25\.0"):
        ControllerConfig(initial_length_m=30.0)
    with pytest.raises(ValueError, match=r"unknown configuration field\(s\): gains\.nope"):
        ControllerConfig.from_dict({"gains": {"nope": 1.0}})
    with pytest.raises(ValueError, match=r"release\.auto_enabled must be true or false"):
        ControllerConfig.from_dict({"release": {"auto_enabled": "yes"}})
    with pytest.raises(ValueError, match=r"loop_hz must be a number"):
        ControllerConfig.from_dict({"loop_hz": "fast"})
    with pytest.raises(ValueError, match=r"feeder\.ticks_per_rev must be an integer"):
        ControllerConfig.from_dict({"feeder": {"ticks_per_rev": 2.5}})


def test_apply_config_is_bumpless() -> None:
    rig = Rig(gap_m=0.9)
    rig.tick(SetMode(Mode.GAP))
    rig.run(30)
    before = rig.outs[-1].feeder_command.pwm
    r = rig.c.apply_config(
        replace(CFG, gains=replace(CFG.gains, speed_ki_pwm_m=2.0, gap_kp_1_s=2.0))
    )
    assert r.accepted
    rig.run(5)
    assert abs(rig.outs[-5].feeder_command.pwm - before) <= step_bound(CFG)
    check_bumpless(rig.outs, CFG)
    assert rig.c.config.gains.gap_kp_1_s == 2.0


def test_apply_config_new_wheel_keeps_the_length() -> None:
    rig = Rig()
    rig.run(3)
    length = rig.c.length_m
    r = rig.c.apply_config(replace(CFG, feeder=replace(CFG.feeder, ticks_per_rev=1024)))
    assert r.accepted
    rig.run(2)
    assert rig.c.length_m == pytest.approx(length)


def test_apply_config_refuses_a_broken_config() -> None:
    c = FeederController(CFG, LinearModel(), SettableGap(0.7))
    bad = replace(CFG)
    object.__setattr__(bad, "loop_hz", math.nan)
    r = c.apply_config(bad)
    assert not r.accepted and "loop_hz must be finite" in r.reason
    assert c.config == CFG
