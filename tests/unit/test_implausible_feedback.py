"""CRC-valid but absurd feeder feedback is a fault (issue 10, item 7; docs/control.md,
"Implausible feedback"): line speed beyond the motor's, current beyond the board's trip,
supply below its undervoltage threshold, encoder jumps no motor can make. Each holds the
feeder with a critical alarm and is not used for length or speed; since issue 20 it is a
hardware fault latched in hold until a person re-selects a mode, and a count that stays
jumped leaves the length kept but unproven. Exact: hand-built samples into the pure tick, in
length mode."""

from __future__ import annotations

import math

import pytest

from controller.commands import Mode, Release, SetMode, Severity, Stop
from controller.config import ControllerConfig
from controller.signals import FeederCommand, FeederFault, FeederFeedback
from controller.step import FeederController, TickInputs, TickOutput
from tests.doubles import SettableGap

DT = 0.04
CFG = ControllerConfig()  # 25 Hz, 10 m deployed, R 0.04 m, N 2048, motor 1.2 m/s, 8 A, 10.5 V
MPT = CFG.feeder.metres_per_tick
HOLD = FeederCommand.hold()
T0 = 50_000  # the count since the board's power-up is arbitrary
IMPLAUSIBLE = "feeder_implausible"  # AlarmCode.FEEDER_IMPLAUSIBLE (a StrEnum)


class LinearModel:
    def target_gap_m(self, speed_m_s: float) -> float:
        return 0.5 + 0.5 * abs(speed_m_s)


def fb(
    k: int,
    ticks: int,
    wheel_rad_s: float = 5.0,  # 0.2 m/s of payout
    current_a: float = 1.5,
    supply_v: float = 11.9,
    faults: FeederFault = FeederFault.NONE,
) -> FeederFeedback:
    return FeederFeedback(k * DT, k, ticks, wheel_rad_s, 0.3, current_a, supply_v, faults)


class Line:
    """A controller in length mode paying out toward 12 m, fed hand-built samples."""

    def __init__(self) -> None:
        self.c = FeederController(CFG, LinearModel(), SettableGap(0.7))
        self.k = 0
        self.ticks = T0
        o = self.feed(fb(0, T0), SetMode(Mode.LENGTH, target_length_m=12.0))
        assert o.results[0].accepted, o.results
        for _ in range(5):  # 0.2 m/s: 65 ticks per tick
            o = self.step()
        assert not o.feeder_command.brake and o.feeder_command.pwm > 0.0
        assert IMPLAUSIBLE not in codes(o)

    def feed(self, sample: FeederFeedback, *commands: SetMode | Release | Stop) -> TickOutput:
        out = self.c.tick(TickInputs(self.k * DT, sample, None, None, commands))
        self.k += 1
        return out

    def step(self, dticks: int = 65, **kw: float) -> TickOutput:
        """The next sample, ``dticks`` after the previous count."""
        self.ticks += dticks
        return self.feed(fb(self.k, self.ticks, **kw))  # type: ignore[arg-type]


def codes(out: TickOutput) -> set[str]:
    return {a.code for a in out.status.alarms}


def implausible(out: TickOutput) -> str:
    """The FEEDER_IMPLAUSIBLE alarm's message (it must be critical)."""
    found = [a for a in out.status.alarms if a.code == IMPLAUSIBLE]
    assert found, f"no implausible-feedback alarm in {[a.code for a in out.status.alarms]}"
    assert found[0].severity == Severity.CRITICAL
    return found[0].message


def assert_held(out: TickOutput) -> None:
    assert out.feeder_command == HOLD
    assert out.status.failsafe and not out.tether_status.healthy
    # issue 20: latched in hold until a person re-selects a mode
    assert out.status.mode == Mode.HOLD and out.status.rearm_required


@pytest.mark.parametrize(
    ("field", "value", "words"),
    [
        ("wheel_rad_s", 1000.0, "line speed 40.00 m/s"),  # 40 m/s
        ("current_a", 100.0, "motor current 100.00 A"),
        ("supply_v", 0.0, "supply voltage 0.00 V"),
    ],
)
def test_an_absurd_number_holds_the_feeder_and_is_not_used(
    field: str, value: float, words: str
) -> None:
    line = Line()
    length = line.c.length_m
    o = line.step(0, **{field: value})
    assert_held(o)
    msg = implausible(o)
    assert words in msg and msg.endswith(".") and msg.count(". ") == 0  # one sentence
    assert o.status.line_speed_m_s == 0.0  # not the sample's speed
    assert o.status.length_m == length and line.c.length_m == length
    assert o.tether_status.tension_estimate_n is None


def test_an_encoder_jump_of_1e9_ticks_holds_and_the_length_does_not_jump() -> None:
    line = Line()
    length = line.c.length_m
    o = line.step(10**9)
    assert_held(o)
    assert "1000000000 ticks" in implausible(o)
    assert line.c.length_m == length and o.status.length_m == length


def test_a_one_sample_spike_is_latched_until_a_plausible_sample_then_counted_exactly() -> None:
    line = Line()
    length = line.c.length_m
    assert_held(line.step(10**9))  # the spike
    assert_held(line.step(-(10**9) + 3))  # back from the spike: a jump of -1e9 from it
    assert line.c.length_m == length
    o = line.step(60)  # plausible, and 63 ticks in 3 periods from the last counted one
    assert o.status.length_certain
    assert line.c.length_m == pytest.approx(length + 63 * MPT, abs=1e-12)  # nothing lost
    # issue 20: held, latched, until a person re-selects a mode; then length mode resumes
    assert o.feeder_command == HOLD and o.status.mode == Mode.HOLD and o.status.rearm_required
    o = line.feed(fb(line.k, line.ticks), SetMode(Mode.LENGTH, target_length_m=12.0))
    assert o.results[0].accepted and IMPLAUSIBLE not in codes(o)
    o = line.step(65)
    assert not o.feeder_command.brake and o.feeder_command.pwm > 0.0


def test_a_count_that_stays_jumped_keeps_the_length_and_doubts_it() -> None:
    """Issue 20: a jump beyond the allowance is no longer re-based silently: the length from
    before the jump is kept, counted on from the jumped count, and latched uncertain."""
    line = Line()
    length = line.c.length_m
    assert_held(line.step(-40_000))  # a count restarted far below, with no sign of a reboot
    o = line.step(5)  # plausible from the jumped count: the counter re-bases there
    assert line.c.length_m == length  # the length from before the jump is kept
    assert not o.status.length_certain
    [doubt] = [a for a in o.status.alarms if a.code == "length_uncertain"]
    assert "jumped by -39995 ticks" in doubt.message and f"{length:.2f} m kept" in doubt.message
    line.step(100)
    assert line.c.length_m == pytest.approx(length + 100 * MPT, abs=1e-12)
    assert not line.step(65).status.length_certain  # latched: plausible samples do not clear it


def test_a_repeated_implausible_sample_stays_latched() -> None:
    line = Line()
    sample = fb(line.k, line.ticks, current_a=100.0)
    for _ in range(10):  # the runtime keeps passing the newest sample
        o = line.feed(sample)
        assert_held(o)
        implausible(o)


def test_the_encoder_runaway_of_the_issue_is_held() -> None:
    """In length mode holding 10 m, a board whose count runs away at 1000 ticks per 40 ms
    (3.07 m/s, which the old re-base tolerance of 3 x top speed accepted): before, the length
    grew and the feeder hauled in at full PWM; now it is held and the length stays."""
    c = FeederController(CFG, LinearModel(), SettableGap(0.7))
    o = c.tick(TickInputs(0.0, fb(0, T0, 0.0), None, None, (SetMode(Mode.LENGTH),)))
    assert o.results[0].accepted
    for k in range(1, 5 * 25):
        o = c.tick(TickInputs(k * DT, fb(k, T0 + 1000 * k, 0.0, 0.2), None, None))
        assert o.feeder_command == HOLD, (k, o.feeder_command)
        assert IMPLAUSIBLE in codes(o)
    assert c.length_m == CFG.initial_length_m


def test_mode_commands_are_refused_while_latched_and_stop_is_not() -> None:
    line = Line()
    o = line.step(0, current_a=100.0)
    assert_held(o)
    o = line.feed(
        fb(line.k, line.ticks, current_a=100.0),
        SetMode(Mode.LENGTH, target_length_m=11.0),
        Release(length_m=1.0),
        Stop(),
    )
    r = o.results
    assert not r[0].accepted and "implausible" in r[0].reason and r[0].reason.endswith(".")
    assert not r[1].accepted and "implausible" in r[1].reason
    assert r[2].accepted and o.status.mode == Mode.HOLD


def test_the_first_sample_is_judged_on_its_own_numbers() -> None:
    c = FeederController(CFG, LinearModel(), SettableGap(0.7), initial_mode=Mode.LENGTH)
    o = c.tick(TickInputs(0.0, fb(0, T0, current_a=-9.0), None, None))
    assert o.feeder_command == HOLD
    assert "motor current -9.00 A" in implausible(o)


def test_limits_the_board_flagged_itself_are_a_board_fault_not_implausible() -> None:
    line = Line()
    o = line.step(0, current_a=9.0, faults=FeederFault.OVERCURRENT)
    assert o.feeder_command == HOLD and "feeder_fault" in codes(o)
    assert IMPLAUSIBLE not in codes(o)
    o = line.step(0, supply_v=9.0, faults=FeederFault.UNDERVOLTAGE)
    assert o.feeder_command == HOLD and "feeder_fault" in codes(o)
    assert IMPLAUSIBLE not in codes(o)


def test_values_at_the_limits_are_plausible() -> None:
    line = Line()
    o = line.step(0, wheel_rad_s=1.5 * 1.2 / 0.04, current_a=-8.0, supply_v=10.5)
    assert IMPLAUSIBLE not in codes(o) and not o.status.failsafe
    assert math.isclose(o.status.line_speed_m_s, 1.8)


def test_a_jump_during_a_release_ends_it_in_hold_and_doubts_the_length() -> None:
    """Issue 20: a release steers on the length; a count no motor could reach ends it in a
    latched hold (before, the release went on from a re-based count), the length kept."""
    line = Line()
    o = line.feed(fb(line.k, line.ticks), Release(length_m=0.5))
    assert o.results[0].accepted and o.status.mode == Mode.RELEASE
    o = line.step(65)
    length = line.c.length_m
    o = line.step(-40_000)  # the count jumps and stays there
    assert_held(o)
    assert o.status.previous_mode == Mode.LENGTH and o.status.release_remaining_m is None
    o = line.step(5)  # re-based here: the length is kept, and doubted
    assert line.c.length_m == length and not o.status.length_certain
    o = line.feed(fb(line.k, line.ticks), SetMode(Mode.RELEASE))
    assert not o.results[0].accepted and "not proven" in o.results[0].reason
