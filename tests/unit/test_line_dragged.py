"""The ROV outruns the feeder: the line is dragged out faster than the speed loop's target.
Hauling against it (the PI saturating at full negative PWM) pulls the ROV with the motor's
whole force, so the core free-wheels the feeder instead, raises a critical ``line_dragged``
alarm and resumes powered control once the line is no faster than the target again
(controller/step.py, phase 5; docs/control.md "The ROV drags the line")."""

from __future__ import annotations

from dataclasses import replace

from controller.commands import AlarmCode, Mode, SetMode, SetTargets, Severity, Stop
from controller.config import ControllerConfig
from tests.unit.test_step import CFG, DT, ConstantModel, Rig, WheelDouble


class DraggedWheel(WheelDouble):
    """The wheel double with a ROV on the line: unless braked, the line goes out at least at
    ``drag_m_s`` whatever the motor does (the ROV is far stronger than the feeder)."""

    drag_m_s = 0.0

    def step(self, dt: float, n: int = 8) -> None:
        super().step(dt, n)
        if not self.cmd.brake and self.v < self.drag_m_s:
            self.v = self.drag_m_s


def dragged_rig(cfg: ControllerConfig = CFG, gap_m: float = 1.0) -> Rig:
    rig = Rig(cfg, gap_m=gap_m, model=ConstantModel(0.9))
    rig.wheel = DraggedWheel(cfg)
    return rig


def codes(rig: Rig) -> set[AlarmCode]:
    return {a.code for a in rig.outs[-1].status.alarms}


def test_a_dragged_line_free_wheels_the_feeder_and_resumes_when_it_slows() -> None:
    lim = CFG.limits
    rig = dragged_rig()
    o = rig.tick(SetMode(Mode.GAP), SetTargets(max_line_speed_m_s=0.05))
    assert all(r.accepted for r in o.results)
    rig.run(int(2.0 / DT))  # gap loop paying out at its 0.05 m/s limit
    assert rig.outs[-1].feeder_command.enable and rig.outs[-1].status.line_speed_m_s < 0.06
    rig.wheel.drag_m_s = 0.6  # the ROV drives away at 0.6 m/s
    start = len(rig.outs)
    rig.run(int(5.0 / DT))
    dragged = rig.outs[start:]
    # within drag_time_s (plus the ticks the measurement needs) the motor stops hauling
    first_free = next(i for i, o in enumerate(dragged) if not o.feeder_command.enable)
    assert first_free * DT <= lim.drag_time_s + 3 * DT
    assert all(not o.feeder_command.enable for o in dragged[first_free:])
    assert all(not o.feeder_command.brake for o in dragged[first_free:])
    alarm = [a for a in rig.outs[-1].status.alarms if a.code == AlarmCode.LINE_DRAGGED]
    assert alarm and alarm[0].severity == Severity.CRITICAL
    assert "0.60 m/s" in alarm[0].message and "free-wheel" in alarm[0].message
    assert rig.outs[-1].status.mode == Mode.GAP  # the mode is kept
    assert rig.outs[-1].tether_status.free_wheeling and not rig.outs[-1].tether_status.healthy
    # the ROV stops: the free wheel slows, powered gap control resumes after drag_resume_s
    rig.wheel.drag_m_s = 0.0
    stop = len(rig.outs)
    rig.run(int((lim.drag_resume_s + 1.0) / DT))
    after = rig.outs[stop:]
    back = next(i for i, o in enumerate(after) if o.feeder_command.enable)
    assert lim.drag_resume_s - DT <= back * DT <= lim.drag_resume_s + 0.5
    assert AlarmCode.LINE_DRAGGED not in codes(rig)
    assert rig.outs[-1].status.mode == Mode.GAP and rig.outs[-1].feeder_command.enable


def test_the_motor_no_longer_hauls_against_a_dragged_line() -> None:
    """The defect: before, the PI wound up to PWM -1 while the line went out at 0.6 m/s."""
    rig = dragged_rig()
    rig.tick(SetMode(Mode.GAP), SetTargets(max_line_speed_m_s=0.05))
    rig.wheel.drag_m_s = 0.6
    rig.run(int(10.0 / DT))
    late = rig.outs[-int(8.0 / DT) :]
    assert min(o.feeder_command.pwm if o.feeder_command.enable else 0.0 for o in late) == 0.0


def test_stop_while_dragged_brakes() -> None:
    rig = dragged_rig()
    rig.tick(SetMode(Mode.GAP), SetTargets(max_line_speed_m_s=0.05))
    rig.wheel.drag_m_s = 0.6
    rig.run(int(2.0 / DT))
    assert not rig.outs[-1].feeder_command.enable
    rig.tick(Stop())
    rig.run(int(3.0 / DT))
    assert rig.outs[-1].status.mode == Mode.HOLD
    assert rig.outs[-1].feeder_command.brake
    assert AlarmCode.LINE_DRAGGED not in codes(rig)


def test_dragged_to_the_maximum_length_brakes_there() -> None:
    cfg = replace(CFG, initial_length_m=24.0)
    rig = dragged_rig(cfg)
    rig.tick(SetMode(Mode.GAP), SetTargets(max_line_speed_m_s=0.05))
    rig.wheel.drag_m_s = 0.6
    rig.run(int(4.0 / DT))  # 24 m + 0.6 m/s: the maximum 25 m in under 2 s
    o = rig.outs[-1]
    assert o.feeder_command.brake and AlarmCode.LENGTH_MAX in codes(rig)
    assert o.status.length_m <= cfg.limits.max_length_m + 0.05


def test_decelerating_at_the_acceleration_limit_is_not_a_drag() -> None:
    """Length mode from full payout speed to a stop: the line lags the rate-limited target by
    the motor's time constant only; never free-wheeled, never a drag alarm."""
    cfg = replace(CFG, initial_length_m=5.0)
    rig = Rig(cfg)
    rig.tick(SetMode(Mode.LENGTH, target_length_m=20.0))
    rig.run(int(20.0 / DT))
    assert max(o.status.line_speed_m_s for o in rig.outs) > 0.95  # it reached full speed
    assert all(o.feeder_command.enable or o.feeder_command.brake for o in rig.outs)
    assert all(AlarmCode.LINE_DRAGGED not in {a.code for a in o.status.alarms} for o in rig.outs)
