"""The deployed length and the motor's motion are proven, not assumed (issue 20): board
restarts, a reversed encoder or motor, encoder jumps, a host restart, and a deliberate re-arm.
In the pure tick, against a wheel double whose real position is the truth
(docs/control.md "What latches", "A length that survives restarts")."""

from __future__ import annotations

import math
from dataclasses import replace

from hypothesis import given, settings
from hypothesis import strategies as st

from controller.commands import AlarmCode, Mode, ReferenceLength, Release, SetMode, Severity, Stop
from controller.config import ControllerConfig
from controller.length import CarriedLength
from controller.signals import FeederCommand, FeederFeedback, ResetCause
from controller.step import FeederController, TickInputs, TickOutput
from tests.doubles import SettableGap
from tests.unit.test_step import CFG, DT, LinearModel, Rig, WheelDouble


class FaultyWheel(WheelDouble):
    """The wheel double as a board reports it: its own clock and boot counter, a count that
    restarts at 0 when the board reboots; ``encoder_sign`` -1 counts the wrong way,
    ``motor_sign`` -1 is a motor wired backwards; ``silent`` stops the samples (the runtime
    keeps passing the last one, which ages)."""

    def __init__(self, cfg: ControllerConfig) -> None:
        super().__init__(cfg)
        self.encoder_sign = 1
        self.motor_sign = 1
        self.boot: int | None = 7
        self.booted_t = -100.0  # the board has been up 100 s
        self.offset_ticks = 0  # the count at the board's boot
        self.jump_ticks = 0
        self.silent = False
        self._last: FeederFeedback | None = None

    def step(self, dt: float, n: int = 8) -> None:
        pwm = self.cmd.pwm
        self.cmd = replace(self.cmd, pwm=self.motor_sign * pwm)
        super().step(dt, n)
        self.cmd = replace(self.cmd, pwm=pwm)

    @property
    def true_m(self) -> float:
        return self.x

    def reboot(self, t: float, with_counter: bool = True) -> None:
        """The board restarts: its count starts again at 0, its clock at 0."""
        self.offset_ticks = math.floor(self.x / self.mpt)
        self.booted_t = t
        if with_counter and self.boot is not None:
            self.boot += 1

    def feedback(self, t: float) -> FeederFeedback:
        if self.silent and self._last is not None:
            return self._last
        fb = super().feedback(t)
        ticks = self.encoder_sign * (fb.encoder_ticks - self.offset_ticks) + self.jump_ticks
        fb = replace(
            fb,
            encoder_ticks=ticks,
            wheel_speed_rad_s=self.encoder_sign * fb.wheel_speed_rad_s,
            board_uptime_s=t - self.booted_t,
            board_boot=self.boot,
            board_reset_cause=ResetCause.BROWN_OUT,
        )
        self._last = fb
        return fb


def rig(cfg: ControllerConfig = CFG, carried: CarriedLength | None = None) -> Rig:
    r = Rig(cfg)
    r.wheel = FaultyWheel(cfg)
    r.c = FeederController(cfg, LinearModel(), r.sensor, carried=carried)
    return r


def wheel(r: Rig) -> FaultyWheel:
    assert isinstance(r.wheel, FaultyWheel)
    return r.wheel


def alarm(out: TickOutput, code: AlarmCode) -> str:
    found = [a for a in out.status.alarms if a.code == code]
    assert found, f"no {code} in {[a.code for a in out.status.alarms]}"
    return found[0].message


def seconds(s: float) -> int:
    return round(s / DT)


def to_length(r: Rig, target_m: float) -> TickOutput:
    o = r.tick(SetMode(Mode.LENGTH, target_length_m=target_m))
    assert o.results[0].accepted, o.results
    return r.run(seconds(15.0))


# ---------------------------------------------------------------------------- 1. board resets


def test_a_board_reset_after_an_outage_keeps_the_length_and_pays_out_nothing() -> None:
    """The issue's run: length mode to 14 m, hold, the board gone for 8 s, back with its count
    at 0. Before: the estimate went back to the initial 10 m and length mode to the same 14 m
    paid out 3.9 m of real cable again."""
    r = rig()
    o = to_length(r, 14.0)
    assert abs(o.status.length_m - 14.0) < 0.01
    r.tick(Stop())
    r.run(seconds(1.0))
    w = wheel(r)
    w.silent = True
    r.run(seconds(8.0))  # the board gone: the feeder held (the core's fail-safe)
    w.silent = False
    w.reboot(r.t)
    o = r.run(seconds(1.0))
    assert abs(o.status.length_m - 14.0) < 0.02, o.status.length_m  # not the initial 10 m
    assert not o.status.length_certain
    doubt = alarm(o, AlarmCode.LENGTH_UNCERTAIN)
    assert "restarted (boot 7 -> 8) (reset cause BROWN_OUT)" in doubt and "14.0" in doubt
    assert "8.0 s after its last sample" in doubt  # how long the board was away
    assert "carried over" in doubt
    [restart] = [a for a in o.status.alarms if a.code == AlarmCode.BOARD_RESTARTED]
    assert restart.severity == Severity.CRITICAL
    # length mode to the same 14 m is refused: no cable is paid out again
    before = w.true_m
    o = r.tick(SetMode(Mode.LENGTH, target_length_m=14.0))
    assert not o.results[0].accepted and "not proven" in o.results[0].reason
    r.run(seconds(10.0))
    assert abs(w.true_m - before) <= 0.3  # the bound: 0.0 here
    # re-referenced at a mark: length mode works again from the true length
    o = r.tick(ReferenceLength(14.0))
    assert o.results[0].accepted and o.status.length_certain
    o = r.tick(SetMode(Mode.LENGTH, target_length_m=14.5))
    assert o.results[0].accepted
    r.run(seconds(10.0))
    assert abs(r.outs[-1].status.length_m - 14.5) < 0.01


def test_a_restart_is_seen_from_the_board_s_clock_without_a_boot_counter() -> None:
    r = rig()
    w = wheel(r)
    w.boot = None  # a board that does not count its boots: its clock still goes back
    to_length(r, 12.0)
    w.reboot(r.t)
    o = r.run(seconds(0.5))
    assert not o.status.length_certain
    assert "its clock went back" in alarm(o, AlarmCode.LENGTH_UNCERTAIN)
    assert abs(o.status.length_m - 12.0) < 0.02


def test_a_reset_while_paying_out_holds_and_latches() -> None:
    r = rig()
    r.tick(SetMode(Mode.LENGTH, target_length_m=20.0))
    r.run(seconds(3.0))  # paying out
    w = wheel(r)
    w.reboot(r.t)
    o = r.run(seconds(0.2))
    assert o.status.mode == Mode.HOLD and o.feeder_command.brake and o.status.rearm_required
    stopped = w.true_m
    r.run(seconds(5.0))
    assert abs(w.true_m - stopped) < 0.05  # the feeder stays held


def test_a_short_outage_of_the_same_board_keeps_the_length_proven() -> None:
    """1 s without samples, same boot, a count the wheel could have turned: the length stays
    proven (the feeder holds the loss until a mode is re-selected)."""
    r = rig()
    w = wheel(r)
    truth0 = w.true_m - CFG.initial_length_m
    to_length(r, 12.0)
    w.silent = True
    r.run(seconds(1.0))
    w.silent = False
    o = r.run(seconds(0.5))
    assert o.status.length_certain and o.status.mode == Mode.HOLD and o.status.rearm_required
    assert abs(o.status.length_m - (w.true_m - truth0)) < 2 * w.mpt
    o = r.tick(SetMode(Mode.LENGTH, target_length_m=12.0))
    assert o.results[0].accepted


# ---------------------------------------------------------------------------- 2. proven motion


def test_a_reversed_encoder_is_a_motion_mismatch_within_a_second() -> None:
    """The issue's run: length mode to +3 m with the encoder counting the wrong way. Before:
    PWM 1.0 paid out 9.6 m in 8 s while the estimate went the other way, with no alarm."""
    r = rig()
    w = wheel(r)
    w.encoder_sign = -1
    start = w.true_m
    r.tick(SetMode(Mode.LENGTH, target_length_m=13.0))
    r.run(seconds(8.0))
    first = next(i for i, o in enumerate(r.outs) if o.status.rearm_required)
    assert first * DT <= 1.0  # the bound: 3 s
    o = r.outs[-1]
    msg = alarm(o, AlarmCode.MOTION_MISMATCH)
    assert "the line comes in while the motor pays out" in msg
    assert [a.severity for a in o.status.alarms if a.code == AlarmCode.MOTION_MISMATCH] == [
        Severity.CRITICAL
    ]
    assert o.status.mode == Mode.HOLD and o.feeder_command.brake
    assert w.true_m - start <= 1.0  # the bound: 0.35 m here
    assert w.true_m - start < 0.5


def test_a_motor_wired_backwards_is_a_motion_mismatch() -> None:
    r = rig()
    w = wheel(r)
    w.motor_sign = -1
    start = w.true_m
    r.tick(SetMode(Mode.LENGTH, target_length_m=13.0))
    r.run(seconds(5.0))
    o = r.outs[-1]
    assert "the line comes in while the motor pays out" in alarm(o, AlarmCode.MOTION_MISMATCH)
    assert o.status.mode == Mode.HOLD and abs(w.true_m - start) < 0.5


def test_a_motion_mismatch_stays_latched_until_a_person_re_arms() -> None:
    r = rig()
    w = wheel(r)
    w.encoder_sign = -1
    r.tick(SetMode(Mode.LENGTH, target_length_m=13.0))
    r.run(seconds(3.0))
    r.run(seconds(5.0))  # whatever happens next, the core does not restart the motor itself
    assert all(o.feeder_command.brake for o in r.outs[-seconds(4.0) :])
    o = r.tick(Release(length_m=0.5))  # a bare release does not re-arm
    assert not o.results[0].accepted and "re-select a mode" in o.results[0].reason
    # a person rewires the encoder (its count changes sign: a jump, the length doubted) and
    # re-references the length at a mark; then re-arms
    w.encoder_sign = 1
    r.run(seconds(1.0))
    assert r.tick(ReferenceLength(10.0)).results[0].accepted
    o = r.tick(SetMode(Mode.LENGTH, target_length_m=11.0))
    assert o.results[0].accepted and not o.status.rearm_required
    r.run(seconds(10.0))
    assert abs(r.outs[-1].status.length_m - 11.0) < 0.01
    assert AlarmCode.MOTION_MISMATCH not in {a.code for a in r.outs[-1].status.alarms}


def test_healthy_motion_is_never_a_mismatch() -> None:
    """Full-speed payout, a stop at the acceleration limit, haul-in, gap mode: no alarm."""
    r = rig()
    r.tick(SetMode(Mode.LENGTH, target_length_m=22.0))
    r.run(seconds(20.0))
    r.tick(SetMode(Mode.LENGTH, target_length_m=4.0))
    r.run(seconds(25.0))
    r.tick(SetMode(Mode.GAP))
    r.run(seconds(10.0))
    assert not any(o.status.rearm_required for o in r.outs)
    assert abs(r.outs[-seconds(10.5)].status.length_m - 4.0) < 0.01


# ---------------------------------------------------------------------------- 3. encoder jumps


def test_an_encoder_jump_of_1e9_ticks_latches_the_length_uncertain() -> None:
    """The issue's run: a jump of 1e9 ticks was implausible for one tick, then re-based, and
    control resumed with no lasting alarm."""
    r = rig()
    w = wheel(r)
    truth0 = w.true_m - CFG.initial_length_m
    r.tick(SetMode(Mode.LENGTH, target_length_m=12.0))
    r.run(seconds(2.0))
    w.jump_ticks = 10**9  # and it stays
    o = r.run(seconds(3.0))
    assert o.status.mode == Mode.HOLD and o.status.rearm_required
    assert not o.status.length_certain
    assert "jumped by" in alarm(o, AlarmCode.LENGTH_UNCERTAIN)
    # the length was kept: the wheel moved one tick's worth after the last counted sample
    assert abs(o.status.length_m - (w.true_m - truth0)) < 0.05
    o = r.tick(SetMode(Mode.GAP))  # re-armed: gap mode may run on an unproven length
    assert o.results[0].accepted and not o.status.length_certain


# ---------------------------------------------------------------------------- 4. a host restart


def test_a_host_restart_carries_the_length_over_and_doubts_it() -> None:
    carried = CarriedLength(13.98, "the host restarted: 13.98 m carried over from the last run")
    r = rig(carried=carried)
    o = r.tick()
    assert o.status.length_m == 13.98 and not o.status.length_certain
    assert "the host restarted" in alarm(o, AlarmCode.LENGTH_UNCERTAIN)
    o = r.tick(SetMode(Mode.LENGTH, target_length_m=15.0))
    assert not o.results[0].accepted and "not proven" in o.results[0].reason
    o = r.tick(ReferenceLength())  # confirmed as shown
    assert o.results[0].accepted and o.status.length_certain and o.status.length_m == 13.98
    assert r.tick(SetMode(Mode.LENGTH, target_length_m=15.0)).results[0].accepted


def test_gap_mode_on_an_unproven_length_moves_at_most_the_uncertain_travel() -> None:
    """What gap mode may do while the length is uncertain: run (it steers on the gap, not on
    the length), but the line moves at most length.uncertain_travel_m from where the doubt
    began: the length limits cannot be trusted on an unproven length."""
    cfg = replace(CFG, length=replace(CFG.length, uncertain_travel_m=2.0))
    r = rig(cfg, CarriedLength(10.0, "the host restarted"))
    r.sensor.gap_m = 1.1  # stretched: gap mode pays out
    o = r.tick(SetMode(Mode.GAP))
    assert o.results[0].accepted
    start = wheel(r).true_m
    o = r.run(seconds(20.0))
    assert 1.8 < wheel(r).true_m - start <= 2.0 + 0.01
    assert o.feeder_command.brake
    assert "as far as an unproven length may go" in alarm(o, AlarmCode.LENGTH_MAX)


def test_references_are_refused_while_steering_on_the_length_or_out_of_the_tether() -> None:
    r = rig()
    r.tick(SetMode(Mode.LENGTH, target_length_m=11.0))
    o = r.tick(ReferenceLength(12.0))
    assert not o.results[0].accepted and "steers on it" in o.results[0].reason
    r.tick(Stop())
    for bad in (math.nan, -1.0, 1e6, True):
        o = r.tick(ReferenceLength(bad))  # type: ignore[arg-type]
        assert not o.results[0].accepted and "reference length" in o.results[0].reason


# ---------------------------------------------------------------------------- the tracker


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from(["move", "outage", "reboot", "jump", "spike"]),
            st.floats(-1.0, 1.0),
            st.integers(1, 50),
        ),
        min_size=1,
        max_size=12,
    )
)
def test_outages_resets_and_jumps_never_change_the_length_silently(
    events: list[tuple[str, float, int]],
) -> None:
    """Whatever happens to the board while the wheel turns (driven here by the test at any
    duty, unless the core brakes it, as a board does), a length the core calls proven is the
    true one to two ticks; every event that breaks the count leaves it unproven, with its
    alarm."""
    c = FeederController(CFG, LinearModel(), SettableGap(0.7))
    w = FaultyWheel(CFG)
    truth0 = w.true_m - CFG.initial_length_m
    k = 0

    def tick(spike: int = 0) -> TickOutput:
        nonlocal k
        t = k * DT
        w.jump_ticks += spike
        fb = w.feedback(t)
        w.jump_ticks -= spike
        k += 1
        return c.tick(TickInputs(t, fb, None, None))

    for kind, pwm, n in events:
        w.silent = kind == "outage"
        if kind == "reboot":
            w.reboot(k * DT, with_counter=pwm > 0.0)
        elif kind == "jump":  # beyond what the wheel could turn since the last sample
            # (588 ticks a period, up to 50 periods of outage here, plus the wheel's own
            # motion): a smaller jump is motion to any count (the motion check catches a count
            # that runs the wrong way)
            w.jump_ticks += int(math.copysign(60_000 + abs(pwm) * 1e6, pwm))
        driven = FeederCommand(pwm=pwm, enable=True, brake=False)
        for i in range(n):
            out = tick(10**8 if kind == "spike" and i == 0 else 0)
            # the test drives the wheel, but the core's brake wins (a real board applies it)
            w.write(out.feeder_command if out.feeder_command.brake else driven)
            w.step(DT)
    w.silent = False
    w.write(FeederCommand.hold())  # settle: the board back, the wheel still, samples counted
    for _ in range(5):
        out = tick()
        w.step(DT)
    if out.status.length_certain:
        assert abs(out.status.length_m - (w.true_m - truth0)) <= 2 * w.mpt, events
    else:
        assert any(a.code == AlarmCode.LENGTH_UNCERTAIN for a in out.status.alarms)
