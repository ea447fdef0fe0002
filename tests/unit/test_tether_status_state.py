"""The TetherStatus the core publishes carries the feeder's real state (issue 11): braked,
free-wheeling, at the minimum length, the board's supply voltage and motor current (fresh,
plausible samples only). Exact: hand-built samples into the pure tick."""

from __future__ import annotations

from controller.commands import Stop
from controller.signals import TetherStatus
from tests.unit.test_implausible_feedback import Line, fb


def test_paying_out_reports_voltage_current_and_no_brake() -> None:
    line = Line()  # length mode, paying out at 0.2 m/s
    t: TetherStatus = line.step().tether_status
    assert t.line_speed_m_s > 0.1 and not t.braked and not t.free_wheeling
    assert not t.at_min_length
    assert t.supply_voltage_v == 11.9 and t.motor_current_a == 1.5


def test_stop_brakes_and_says_so() -> None:
    """Hold ramps the line to rest, then brakes: braked follows the command to the board."""
    line = Line()
    out = line.feed(fb(line.k, line.ticks), Stop())
    for _ in range(100):
        assert out.tether_status.braked == out.feeder_command.brake
        if out.feeder_command.brake:
            break
        out = line.feed(fb(line.k, line.ticks, wheel_rad_s=0.0))
    assert out.feeder_command.brake and out.tether_status.braked


def test_an_implausible_sample_reports_no_current() -> None:
    line = Line()
    out = line.step(0, current_a=100.0)
    assert out.tether_status.motor_current_a is None
