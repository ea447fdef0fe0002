"""Phase 7 of the tick, what the core tells the world: the :class:`ControllerStatus` (published,
recorded, shown) and the :class:`TetherStatus` for the vehicle link (WINCH_STATUS and the
named values, hardware/ardusub.py). Pure functions of the tick's records."""

from __future__ import annotations

from dataclasses import dataclass

from controller.commands import Alarm, ControllerStatus, InputAges, Mode, Severity
from controller.measure import Measurements, finite_or_none
from controller.signals import FeederCommand, TetherStatus
from controller.targets import OperatorTargets, Targets
from controller.usv import UsvDecision

__all__ = ["ModeReport", "controller_status", "tether_status"]


@dataclass(frozen=True, slots=True)
class ModeReport:
    """The controller's own state that the status shows besides the phases' records."""

    mode: Mode
    previous_mode: Mode | None  # the mode a release returns to, else the mode before
    target_length_m: float | None  # length mode's target
    target_line_speed_m_s: float  # what the speed loop tracks
    release_remaining_m: float | None
    gap_override_m: float | None = None  # the operator's fixed gap target (gap mode)
    max_line_speed_m_s: float | None = None  # the operator's line-speed limit
    length_certain: bool = True  # the deployed length is proven
    rearm_required: bool = False  # a hardware fault is latched

    @classmethod
    def of(
        cls,
        mode: Mode,
        previous_mode: Mode | None,
        targets: OperatorTargets,
        target_line_speed_m_s: float,
        release_remaining_m: float | None,
        length_certain: bool,
        rearm_required: bool,
    ) -> ModeReport:
        return cls(
            mode=mode,
            previous_mode=previous_mode,
            target_length_m=targets.length_m if mode == Mode.LENGTH else None,
            target_line_speed_m_s=target_line_speed_m_s,
            release_remaining_m=release_remaining_m,
            gap_override_m=targets.gap_override_m,
            max_line_speed_m_s=targets.max_line_speed_m_s,
            length_certain=length_certain,
            rearm_required=rearm_required,
        )


def controller_status(
    m: Measurements,
    tg: Targets,
    state: ModeReport,
    command: FeederCommand,
    alarms: tuple[Alarm, ...],
    usv: UsvDecision,
) -> ControllerStatus:
    v = m.verdict
    return ControllerStatus(
        t_s=m.t_s,
        mode=state.mode,
        previous_mode=state.previous_mode,
        failsafe=tg.failsafe,
        gap_m=m.gap_m,
        target_gap_m=tg.gap_m,
        length_m=m.length_m,
        target_length_m=state.target_length_m,
        line_speed_m_s=m.line_speed_m_s,
        target_line_speed_m_s=state.target_line_speed_m_s,
        pwm_command=command.pwm,
        rov_speed_m_s=m.rov_speed_m_s,
        rov_speed_source=m.rov_speed_source,
        depth_m=m.depth_m,
        flex_counts=m.flex_counts,
        flex_signal=m.flex_signal,
        release_remaining_m=state.release_remaining_m,
        ages=InputAges(flex_s=v.flex_age_s, feeder_s=v.feeder_age_s, vehicle_s=v.vehicle_age_s),
        alarms=alarms,
        usv_state=usv.state.value,
        usv_offset_m=usv.offset_m,
        gap_override_m=state.gap_override_m,
        max_line_speed_m_s=state.max_line_speed_m_s,
        length_certain=state.length_certain,
        rearm_required=state.rearm_required,
    )


def tether_status(
    m: Measurements, tg: Targets, mode: Mode, command: FeederCommand, alarms: tuple[Alarm, ...]
) -> TetherStatus:
    """Healthy: no fail-safe and no critical alarm. The tension is the one the measure phase
    estimated from this sample's current (the motor powered when it was sampled)."""
    healthy = not tg.failsafe and all(a.severity != Severity.CRITICAL for a in alarms)
    return TetherStatus(
        t_s=m.t_s,
        length_m=m.length_m,
        line_speed_m_s=m.line_speed_m_s,
        gap_m=m.gap_m,
        tension_estimate_n=m.tension_n,
        healthy=healthy,
        mode=mode.value,
        braked=command.brake or m.brake_engaged,
        free_wheeling=not command.enable,
        at_min_length=tg.limits.at_min,
        supply_voltage_v=m.supply_voltage_v,
        motor_current_a=(
            finite_or_none(m.motor_current_a)
            if m.feeder_ok and m.motor_current_a is not None
            else None
        ),
    )
