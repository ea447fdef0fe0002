"""Safety verdicts and the fail-safe reactions of the tick (docs/control.md, fail-safe table):
stale inputs hold within one tick and recover, vehicle fallback, fault bits, encoder stall,
refusals with reasons."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.commands import AlarmCode, Mode, Release, SetMode, Severity, Stop
from controller.config import ControllerConfig, GapTargets
from controller.params import FeederParams
from controller.safety import (
    ENCODER_SLACK_TICKS,
    IMPLAUSIBLE_SPEED_FACTOR,
    EncoderStallDetector,
    InputVerdict,
    describe_age,
    encoder_travel_allowed_ticks,
    feedback_implausibility,
    feedback_problem,
    is_fresh,
    refusal_reason,
    sample_age_s,
)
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
HOLD = FeederCommand.hold()


class LinearModel:
    def target_gap_m(self, speed_m_s: float) -> float:
        return 0.5 + 0.5 * abs(speed_m_s)


def fb(
    t: float,
    seq: int,
    ticks: int = 0,
    faults: FeederFault = FeederFault.NONE,
    pwm_applied: float = 0.0,
    wheel: float = 0.0,
) -> FeederFeedback:
    return FeederFeedback(t, seq, ticks, wheel, pwm_applied, 0.5, 12.0, faults)


def veh(t: float, seq: int, speed: float | None = 0.4) -> VehicleTelemetry:
    return VehicleTelemetry(t, seq, speed, SpeedSource.MEASURED, 1.5, 0.0)


def codes(out: TickOutput) -> set[AlarmCode]:
    return {a.code for a in out.status.alarms}


# ---------------------------------------------------------------------------- pure verdicts


def test_ages_and_freshness() -> None:
    assert sample_age_s(10.0, None) is None
    assert sample_age_s(10.0, 9.7) == pytest.approx(0.3)
    assert sample_age_s(10.0, 10.5) == 0.0  # stamped in the future: age 0
    assert is_fresh(0.5, 0.5) and not is_fresh(0.5001, 0.5) and not is_fresh(None, 0.5)
    assert describe_age("flex", None, 0.5) == "no flex sample has been received"
    assert describe_age("flex", 0.72, 0.5) == (
        "the newest flex sample is 0.72 s old (limit 0.50 s)"
    )


def test_feedback_problem() -> None:
    assert feedback_problem(fb(0.0, 0)) is None
    msg = feedback_problem(fb(0.0, 0, faults=FeederFault.OVERCURRENT | FeederFault.ESTOP))
    assert msg is not None and "OVERCURRENT" in msg and "ESTOP" in msg
    bad = FeederFeedback(0.0, 0, 0, float("nan"), 0.0, 0.0, 12.0)
    assert "unusable numbers" in (feedback_problem(bad) or "")
    odd = FeederFeedback(0.0, 0, 1.5, 0.0, 0.0, 0.0, 12.0)  # type: ignore[arg-type]
    assert "non-integer encoder count" in (feedback_problem(odd) or "")


FEEDER = FeederParams()  # R 0.04 m, N 2048, 1.2 m/s, 8 A, 10.5 V


def sample(
    t: float = 0.04,
    ticks: int = 1000,
    wheel: float = 5.0,
    current: float = 1.0,
    supply: float = 12.0,
    faults: FeederFault = FeederFault.NONE,
) -> FeederFeedback:
    return FeederFeedback(t, 1, ticks, wheel, 0.2, current, supply, faults)


def test_implausible_numbers_at_their_exact_limits() -> None:
    judge = feedback_implausibility
    assert IMPLAUSIBLE_SPEED_FACTOR == 1.5 and ENCODER_SLACK_TICKS == 2
    assert judge(sample(), None, FEEDER, DT) is None
    # line speed: 1.5 x 1.2 m/s = 1.8 m/s = 45 rad/s at R = 0.04 m
    assert judge(sample(wheel=44.999), None, FEEDER, DT) is None
    for wheel in (45.01, -45.01, 1000.0):
        assert "beyond what the motor can do (1.80 m/s" in (
            judge(sample(wheel=wheel), None, FEEDER, DT) or ""
        )
    # current: the board trips above 8 A; beyond it with the trip bit it is a board fault
    assert judge(sample(current=8.0), None, FEEDER, DT) is None
    assert judge(sample(current=-8.0), None, FEEDER, DT) is None
    for amps in (8.01, -8.01, 100.0):
        assert "over-current trip" in (judge(sample(current=amps), None, FEEDER, DT) or "")
    assert judge(sample(current=9.0, faults=FeederFault.OVERCURRENT), None, FEEDER, DT) is None
    for bad in (math.nan, math.inf):
        assert "not a finite number" in (judge(sample(current=bad), None, FEEDER, DT) or "")
    # supply: the board flags undervoltage below 10.5 V
    assert judge(sample(supply=10.5), None, FEEDER, DT) is None
    assert "undervoltage" in (judge(sample(supply=10.49), None, FEEDER, DT) or "")
    assert "undervoltage" in (judge(sample(supply=0.0), None, FEEDER, DT) or "")
    assert judge(sample(supply=9.0, faults=FeederFault.UNDERVOLTAGE), None, FEEDER, DT) is None
    assert "not a finite number" in (judge(sample(supply=math.nan), None, FEEDER, DT) or "")


def test_encoder_travel_allowed_between_two_samples() -> None:
    # 1.8 m/s for 0.04 s = 0.072 m = 586.7 ticks of 0.1227 mm, plus 2 ticks
    assert encoder_travel_allowed_ticks(0.04, FEEDER, DT) == pytest.approx(588.70, abs=0.01)
    assert encoder_travel_allowed_ticks(0.001, FEEDER, DT) == pytest.approx(588.70, abs=0.01)
    assert encoder_travel_allowed_ticks(-0.5, FEEDER, DT) == pytest.approx(588.70, abs=0.01)
    assert encoder_travel_allowed_ticks(0.1, FEEDER, DT) == pytest.approx(1468.77, abs=0.01)
    judge = feedback_implausibility
    prev = sample(t=0.0, ticks=1000)
    assert judge(sample(t=0.04, ticks=1588), prev, FEEDER, DT) is None
    assert judge(sample(t=0.04, ticks=412), prev, FEEDER, DT) is None
    why = judge(sample(t=0.04, ticks=1589), prev, FEEDER, DT)
    assert why == (
        "encoder count jumped by 589 ticks between samples 0.040 s apart "
        "(at most 588 ticks are possible)"
    )
    assert judge(sample(t=0.04, ticks=411), prev, FEEDER, DT) is not None
    assert judge(sample(t=0.001, ticks=1588), prev, FEEDER, DT) is None  # one period's floor
    assert judge(sample(t=0.1, ticks=2468), prev, FEEDER, DT) is None
    assert judge(sample(t=0.1, ticks=2469), prev, FEEDER, DT) is not None
    assert "1000000000 ticks" in (judge(sample(ticks=10**9 + 1000), prev, FEEDER, DT) or "")


@settings(max_examples=150, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.one_of(st.floats(), st.integers(-(10**6), 10**6)),  # t_s of the sample
            st.one_of(
                st.integers(), st.just(10**400), st.floats(), st.none()
            ),  # ticks (garbage too)
            st.floats(),
            st.floats(),
            st.floats(),  # wheel speed, pwm, current
            st.integers(0, 255),  # fault bits
            st.one_of(st.none(), st.floats(), st.booleans()),  # gap reading
            st.one_of(st.floats(), st.none()),  # vehicle speed
        ),
        min_size=1,
        max_size=40,
    )
)
def test_garbage_inputs_never_raise_and_always_give_a_safe_command(rows: list[tuple]) -> None:
    sensor = SettableGap(0.7)
    c = FeederController(ControllerConfig(), LinearModel(), sensor, initial_mode=Mode.GAP)
    for k, (ts, ticks, wheel, pwm, cur, faults, gap, speed) in enumerate(rows):
        t = k * DT
        sensor.gap_m = gap if not isinstance(gap, bool) else None
        sensor.valid = not isinstance(gap, bool)
        f = FeederFeedback(
            float(ts),
            k,
            ticks,
            wheel,
            pwm,
            cur,
            12.0,  # type: ignore[arg-type]
            FeederFault(faults & 63),
        )
        v = VehicleTelemetry(float(ts), k, speed, SpeedSource.MEASURED, None, None)
        o = c.tick(
            TickInputs(
                t, f, FlexSample(float(ts), k, 2000), v, (SetMode(Mode.GAP),) if k % 7 == 0 else ()
            )
        )
        cmd = o.feeder_command
        assert math.isfinite(cmd.pwm) and -1.0 <= cmd.pwm <= 1.0
        assert math.isfinite(o.status.length_m) and math.isfinite(o.status.target_line_speed_m_s)
        for age in (o.status.ages.feeder_s, o.status.ages.flex_s, o.status.ages.vehicle_s):
            assert age is None or math.isfinite(age)
        if (
            faults & 63
            or not math.isfinite(ts)
            or not isinstance(ticks, int)
            or ticks >= 2**63
            or not all(math.isfinite(x) for x in (wheel, pwm))
        ):
            assert cmd == HOLD


def _verdict(feeder: bool = True, flex: bool = True, vehicle: bool = True) -> InputVerdict:
    return InputVerdict(
        0.0 if feeder else None,
        0.0 if flex else 2.0,
        0.0 if vehicle else 4.0,
        feeder,
        flex,
        vehicle,
        None,
    )


def test_refusal_reasons() -> None:
    args = (0.3, 0.5, 3.0)
    assert refusal_reason(Mode.GAP, _verdict(), True, *args) == ""
    assert refusal_reason(Mode.HOLD, _verdict(False, False, False), False, *args) == ""
    assert refusal_reason(Mode.PASSIVE_TAUT, _verdict(False, False, False), False, *args) == ""
    r = refusal_reason(Mode.GAP, _verdict(flex=False), True, *args)
    assert r == (
        "gap mode needs the flex sensor (gap), but the newest flex sample is 2.00 s "
        "old (limit 0.50 s)."
    )
    r = refusal_reason(Mode.LENGTH, _verdict(feeder=False), True, *args)
    assert r == "length mode needs feeder feedback, but no feeder sample has been received."
    r = refusal_reason(Mode.ROV_SPEED, _verdict(vehicle=False), True, *args)
    assert "rov_speed mode needs the ROV speed" in r and "4.00 s old" in r
    assert refusal_reason(Mode.GAP, _verdict(vehicle=False), True, *args) == ""  # fallback
    assert refusal_reason(Mode.HYBRID, _verdict(), False, *args) == (
        "hybrid mode needs the gap, but the flex reading is invalid."
    )


def test_stall_detector_latches_after_the_time_and_only_with_pwm() -> None:
    d = EncoderStallDetector()
    assert not d.update(0.0, 100, 0.5, 0.3, 0.5)
    assert not d.update(0.04, 100, 0.5, 0.3, 0.5)  # run starts at 0.04
    assert not d.update(0.50, 100, 0.5, 0.3, 0.5)
    assert d.update(0.54, 100, 0.5, 0.3, 0.5)  # 0.50 s without a tick
    assert d.update(0.58, 101, 0.0, 0.3, 0.5)  # latched until cleared
    d.clear()
    assert not d.latched
    e = EncoderStallDetector()
    for k in range(100):  # small PWM (holding), no ticks: not a stall
        assert not e.update(k * 0.04, 5, 0.2, 0.3, 0.5)
    f = EncoderStallDetector()
    for k in range(100):  # moving: not a stall
        assert not f.update(k * 0.04, k, 0.9, 0.3, 0.5)


# ---------------------------------------------------------------------------- tick reactions


def start_in_gap(gap: float = 0.8) -> tuple[FeederController, SettableGap]:
    sensor = SettableGap(gap)
    cfg = ControllerConfig(gap=GapTargets(target_tau_s=0.0))  # the model's target unshaped
    c = FeederController(cfg, LinearModel(), sensor)
    o = c.tick(
        TickInputs(0.0, fb(0.0, 0), FlexSample(0.0, 0, 2000), veh(0.0, 0), (SetMode(Mode.GAP),))
    )
    assert o.results[0].accepted, o.results
    return c, sensor


def test_flex_stale_holds_within_one_tick_and_recovers() -> None:
    c, _ = start_in_gap()
    last_flex = FlexSample(0.0, 0, 2000)
    # flex samples stop at t = 0; the runtime keeps passing the newest one
    held_at = None
    for k in range(1, 40):
        t = k * DT
        o = c.tick(TickInputs(t, fb(t, k), last_flex, veh(t, k)))
        if t - last_flex.t_s > 0.5:
            if held_at is None:
                held_at = t
            assert o.feeder_command == HOLD, t
            assert o.status.failsafe and AlarmCode.FLEX_STALE in codes(o)
            assert not o.tether_status.healthy
            assert o.status.mode == Mode.GAP  # the mode is kept, the output held
        else:
            assert not o.feeder_command.brake and o.feeder_command.pwm > 0.0, t
    assert held_at == pytest.approx(0.52)  # the first tick past 0.5 s
    # samples return: alarm cleared and the motor powered from rest on the same tick
    t = 40 * DT
    o = c.tick(TickInputs(t, fb(t, 40), FlexSample(t, 1, 2000), veh(t, 40)))
    assert AlarmCode.FLEX_STALE not in codes(o) and not o.status.failsafe
    assert not o.feeder_command.brake
    assert 0.0 < o.feeder_command.pwm <= 5.0 * DT  # bumpless restart under the rate limit


def test_flex_stale_does_not_hold_length_mode() -> None:
    c = FeederController(ControllerConfig(), LinearModel(), SettableGap(0.8))
    o = c.tick(
        TickInputs(0.0, fb(0.0, 0), None, None, (SetMode(Mode.LENGTH, target_length_m=11.0),))
    )
    assert o.results[0].accepted
    o = c.tick(TickInputs(DT, fb(DT, 1), None, None))
    assert not o.status.failsafe and not o.feeder_command.brake
    assert AlarmCode.FLEX_STALE not in codes(o)


def test_feeder_stale_holds_and_latches_until_a_mode_is_re_selected() -> None:
    """Issue 20: feedback lost while powered is a hardware fault; the feeder does not resume
    by itself when it returns, only after a person re-selects a mode."""
    c, _ = start_in_gap()
    stale = fb(0.0, 0)
    o = None
    for k in range(1, 12):
        t = k * DT
        o = c.tick(TickInputs(t, stale, FlexSample(t, k, 2000), veh(t, k)))
        if t > 0.3 + 1e-9:
            assert o.feeder_command == HOLD
            assert AlarmCode.FEEDER_STALE in codes(o) and o.status.failsafe
            assert o.status.mode == Mode.HOLD and o.status.rearm_required
    assert o is not None and o.status.ages.feeder_s == pytest.approx(0.44)
    t = 12 * DT
    o = c.tick(TickInputs(t, fb(t, 12), FlexSample(t, 12, 2000), veh(t, 12)))
    assert o.feeder_command == HOLD and o.status.mode == Mode.HOLD
    [latched] = [a for a in o.status.alarms if a.code == AlarmCode.FEEDER_STALE]
    assert latched.severity == Severity.CRITICAL and "re-select a mode" in latched.message
    t = 13 * DT
    o = c.tick(TickInputs(t, fb(t, 13), FlexSample(t, 13, 2000), veh(t, 13), (SetMode(Mode.GAP),)))
    assert o.results[0].accepted and not o.status.rearm_required
    assert AlarmCode.FEEDER_STALE not in codes(o) and not o.feeder_command.brake


def test_no_feeder_sample_ever_holds() -> None:
    c = FeederController(ControllerConfig(), LinearModel(), SettableGap(0.8))
    o = c.tick(TickInputs(0.0, None, None, None))
    assert o.feeder_command == HOLD and o.status.failsafe
    assert o.status.ages.feeder_s is None
    assert AlarmCode.FEEDER_STALE in codes(o)


def test_vehicle_stale_falls_back_to_the_fixed_target() -> None:
    c, _ = start_in_gap(0.8)
    v0 = veh(0.0, 0, speed=0.6)  # model target 0.8 at 0.6 m/s
    o = c.tick(TickInputs(DT, fb(DT, 1), FlexSample(DT, 1, 2000), v0))
    assert o.status.target_gap_m == pytest.approx(0.8)
    for k in range(2, 100):
        t = k * DT
        o = c.tick(TickInputs(t, fb(t, k), FlexSample(t, k, 2000), v0))
        if t > 3.0 + 1e-9:
            assert o.status.target_gap_m == pytest.approx(0.7)  # the fallback
            alarm = [a for a in o.status.alarms if a.code == AlarmCode.VEHICLE_STALE]
            assert alarm and alarm[0].severity == Severity.WARNING
            assert "falls back to 0.70 m" in alarm[0].message
            assert not o.status.failsafe and not o.feeder_command.brake
        else:
            assert o.status.target_gap_m == pytest.approx(0.8)
    t = 100 * DT
    o = c.tick(TickInputs(t, fb(t, 100), FlexSample(t, 100, 2000), veh(t, 100, speed=0.6)))
    assert AlarmCode.VEHICLE_STALE not in codes(o)
    assert o.status.target_gap_m == pytest.approx(0.8)


def test_rov_speed_mode_holds_without_vehicle() -> None:
    c = FeederController(ControllerConfig(), LinearModel(), SettableGap(0.8))
    o = c.tick(TickInputs(0.0, fb(0.0, 0), None, veh(0.0, 0), (SetMode(Mode.ROV_SPEED),)))
    assert o.results[0].accepted
    v_old = veh(0.0, 0)
    for k in range(1, 80):
        t = k * DT
        o = c.tick(TickInputs(t, fb(t, k), None, v_old))
    assert o.feeder_command == HOLD and o.status.failsafe
    assert [a.severity for a in o.status.alarms if a.code == AlarmCode.VEHICLE_STALE] == [
        Severity.CRITICAL
    ]


def test_board_fault_bits_hold_and_latch_until_a_mode_is_re_selected() -> None:
    """Issue 20: the board's host-side hold re-arms its own latches (over-current, e-stop), so
    the bits clear; the core must not resume by itself, only after a person re-arms."""
    c, _ = start_in_gap()
    o = c.tick(
        TickInputs(
            DT, fb(DT, 1, faults=FeederFault.OVERCURRENT), FlexSample(DT, 1, 2000), veh(DT, 1)
        )
    )
    assert o.feeder_command == HOLD and AlarmCode.FEEDER_FAULT in codes(o)
    o = c.tick(TickInputs(2 * DT, fb(2 * DT, 2), FlexSample(2 * DT, 2, 2000), veh(2 * DT, 2)))
    assert o.feeder_command == HOLD and o.status.mode == Mode.HOLD and o.status.rearm_required
    [latched] = [a for a in o.status.alarms if a.code == AlarmCode.FEEDER_FAULT]
    assert "OVERCURRENT" in latched.message and "re-select a mode" in latched.message
    again = (SetMode(Mode.GAP),)
    o = c.tick(
        TickInputs(3 * DT, fb(3 * DT, 3), FlexSample(3 * DT, 3, 2000), veh(3 * DT, 3), again)
    )
    assert o.results[0].accepted
    assert AlarmCode.FEEDER_FAULT not in codes(o) and not o.feeder_command.brake


def test_gap_unknown_holds_gap_modes_and_out_of_range_warns() -> None:
    c, sensor = start_in_gap()
    sensor.gap_m, sensor.valid = 0.5, False  # invalid reading: its number is not used
    o = c.tick(TickInputs(DT, fb(DT, 1), FlexSample(DT, 1, 4095), veh(DT, 1)))
    assert o.feeder_command == HOLD and o.status.gap_m is None
    assert any("sensor open circuit" in a.message for a in o.status.alarms)
    sensor.valid = True
    assert [a.severity for a in o.status.alarms if a.code == AlarmCode.GAP_OUT_OF_RANGE] == [
        Severity.CRITICAL
    ]
    sensor.gap_m, sensor.in_range = 1.2, False  # trimmed to the range's end: used, warned
    o = c.tick(TickInputs(2 * DT, fb(2 * DT, 2), FlexSample(2 * DT, 2, 4000), veh(2 * DT, 2)))
    assert not o.feeder_command.brake and o.status.gap_m == 1.2
    assert [a.severity for a in o.status.alarms if a.code == AlarmCode.GAP_OUT_OF_RANGE] == [
        Severity.WARNING
    ]


def test_alarm_since_is_kept_while_active() -> None:
    c = FeederController(ControllerConfig(), LinearModel(), SettableGap(0.8))
    o1 = c.tick(TickInputs(0.0, None, None, None))
    o2 = c.tick(TickInputs(DT, None, None, None))
    s1 = [a.since_t_s for a in o1.status.alarms if a.code == AlarmCode.FEEDER_STALE]
    s2 = [a.since_t_s for a in o2.status.alarms if a.code == AlarmCode.FEEDER_STALE]
    assert s1 == s2 == [0.0]


def test_refusals_at_the_tick_carry_a_sentence() -> None:
    c = FeederController(ControllerConfig(), LinearModel(), SettableGap(0.8))
    o = c.tick(
        TickInputs(
            0.0,
            fb(0.0, 0),
            None,
            None,
            (
                SetMode(Mode.GAP),
                SetMode(Mode.ROV_SPEED),
                Stop(),
                SetMode(Mode.LENGTH, target_length_m=99.0),
                Release(length_m=20.0),
                Release(length_m=-1.0),
            ),
        )
    )
    r = o.results
    assert not r[0].accepted and r[0].reason == (
        "gap mode needs the flex sensor (gap), but no flex sample has been received."
    )
    assert not r[1].accepted and "ROV speed" in r[1].reason
    assert r[2].accepted  # Stop is always accepted
    assert not r[3].accepted and r[3].reason == (
        "target length 99.00 m is outside the deployed-length limits [1.00, 25.00] m."
    )
    assert not r[4].accepted and r[4].reason == (
        "release of 20.00 m refused: the deployed length would reach 30.00 m, above the "
        "maximum 25.00 m."
    )
    assert not r[5].accepted and "positive" in r[5].reason
    assert all(x.reason.endswith(".") for x in r if not x.accepted)
    assert o.status.mode == Mode.HOLD


def test_stop_is_accepted_even_with_everything_stale() -> None:
    c = FeederController(ControllerConfig(), LinearModel(), SettableGap(0.8), initial_mode=Mode.GAP)
    o = c.tick(TickInputs(0.0, None, None, None, (Stop(),)))
    assert o.results[0].accepted and o.status.mode == Mode.HOLD
    assert o.feeder_command == HOLD
