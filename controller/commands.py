"""Operator commands into the core, their answers, and the status the core reports every tick.

These are the core's own vocabulary; the web layer maps its pydantic schemas onto them and the
recorder stores them. One set of mode names everywhere (API, CLI, report).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

from controller.signals import SpeedSource


class Mode(enum.StrEnum):
    """Feeder modes: the control scheme (Section 4.2) and the comparison modes (3.5, 4.3)."""

    GAP = "gap"  # normal mode: gap target from the steady-state model and the ROV speed
    LENGTH = "length"  # deployed length to a target
    RELEASE = "release"  # pay out a given length, then return to the previous mode
    HOLD = "hold"  # line speed zero, motor braked
    FIXED_NO_COMPLIANT = "fixed_no_compliant"  # (a) fixed length, plant without V-system
    PASSIVE = "passive"  # (b) fixed length with the passive V-system
    ROV_SPEED = "rov_speed"  # (c) delivery speed = ROV speed command (feed-forward)
    GAP_PD = "gap_pd"  # (d) gap PD to a fixed 0.8 m target
    HYBRID = "hybrid"  # (e) gap PD + P on ROV speed command, target from speed
    PASSIVE_SLACK = "passive_slack"  # experiments: ample cable deployed, feeder braked
    PASSIVE_TAUT = "passive_taut"  # experiments: feeder unpowered (free-wheeling)


class AlarmCode(enum.StrEnum):
    FLEX_STALE = "flex_stale"
    FEEDER_STALE = "feeder_stale"
    VEHICLE_STALE = "vehicle_stale"
    FEEDER_FAULT = "feeder_fault"  # board-reported fault bits
    FEEDER_IMPLAUSIBLE = "feeder_implausible"  # numbers no motor or board can produce
    ENCODER_STALL = "encoder_stall"  # PWM applied but no ticks
    LENGTH_MIN = "length_min"
    LENGTH_MAX = "length_max"
    STRETCHED = "stretched"  # V-system stretched (gap near maximum) for too long
    GAP_OUT_OF_RANGE = "gap_out_of_range"  # flex signal outside the calibrated range
    USV_HELD = "usv_held"  # usv_follow on, an input stale: the USV holds position
    LINE_DRAGGED = "line_dragged"  # the ROV pulls the line out faster than the feeder's target
    # gap mode without a usable flex reading, on its grace: the ROV speed and the tension guard
    GAP_DEGRADED = "gap_degraded"
    # issue 20: what the core proves about the feeder, latched until a person acts
    MOTION_MISMATCH = "motion_mismatch"  # the line does not move the way the motor is driven
    BOARD_RESTARTED = "board_restarted"  # the feeder board rebooted (its count started again)
    LENGTH_UNCERTAIN = "length_uncertain"  # the length is carried over, not proven
    LOOP_STALLED = "loop_stalled"  # the tick itself did not run for longer than the feeder may


class Severity(enum.StrEnum):
    INFO = "info"
    WARNING = "warning"
    CRITICAL = "critical"


@dataclass(frozen=True, slots=True)
class Alarm:
    code: AlarmCode
    severity: Severity
    message: str
    since_t_s: float


@dataclass(frozen=True, slots=True)
class SetMode:
    mode: Mode
    target_length_m: float | None = None  # required-or-current for LENGTH
    source: str = "operator"


@dataclass(frozen=True, slots=True)
class SetTargets:
    gap_override_m: float | None = None  # fixed gap target instead of the model's, in GAP mode
    clear_gap_override: bool = False
    target_length_m: float | None = None
    max_line_speed_m_s: float | None = None  # operator speed limit (<= the feeder's limit)
    source: str = "operator"


@dataclass(frozen=True, slots=True)
class Release:
    length_m: float = 2.0
    speed_m_s: float = 0.3
    source: str = "operator"


@dataclass(frozen=True, slots=True)
class Stop:
    """Always accepted: feeder to HOLD."""

    source: str = "operator"


@dataclass(frozen=True, slots=True)
class SetUsvFollow:
    """Switch ``usv_follow`` on or off (issue 14): tetherctl steers the USV that carries the
    feeder so the ROV's offset stays in the band; off -> the USV holds where it is."""

    enabled: bool
    source: str = "operator"


@dataclass(frozen=True, slots=True)
class ReferenceLength:
    """The deployed length is proven by a person (issue 20): ``length_m`` read at a mark on the
    tether, or None to confirm the length the core shows. Refused while the feeder steers on
    the length (length mode, a release)."""

    length_m: float | None = None
    source: str = "operator"


OperatorCommand = SetMode | SetTargets | Release | Stop | SetUsvFollow | ReferenceLength


@dataclass(frozen=True, slots=True)
class CommandResult:
    """The core's answer to one operator command, produced by the tick that applied it."""

    command: OperatorCommand
    accepted: bool
    reason: str = ""  # why it was refused (the API answers 409 with it)
    t_s: float = 0.0


@dataclass(frozen=True, slots=True)
class InputAges:
    """Age of the newest sample of each input at this tick, seconds (None: never received)."""

    flex_s: float | None
    feeder_s: float | None
    vehicle_s: float | None


@dataclass(frozen=True, slots=True)
class ControllerStatus:
    """Everything the core knows after one tick (published, recorded, shown)."""

    t_s: float
    mode: Mode
    previous_mode: Mode | None  # the mode RELEASE returns to
    failsafe: bool  # an input is stale: feeder held
    gap_m: float | None  # from the flex chain (None when unknown)
    target_gap_m: float | None
    length_m: float  # deployed length integrated from encoder ticks
    target_length_m: float | None
    line_speed_m_s: float  # measured (from the wheel speed)
    target_line_speed_m_s: float
    pwm_command: float
    rov_speed_m_s: float | None
    rov_speed_source: SpeedSource
    depth_m: float | None
    flex_counts: int | None
    flex_signal: float | None  # centred, filtered signal fed to the cubic
    release_remaining_m: float | None
    ages: InputAges
    alarms: tuple[Alarm, ...] = field(default_factory=tuple)
    # the USV carrying the feeder (issue 14): controller.usv.UsvState's value, the ROV's offset
    usv_state: str = "none"
    usv_offset_m: float | None = None
    # the operator's targets the core holds (SetTargets): gap mode's fixed target instead of
    # the model's, and the line-speed limit below the configured one (None: not set)
    gap_override_m: float | None = None
    max_line_speed_m_s: float | None = None
    # issue 20: the deployed length is proven (False: carried over, confirm or re-reference it)
    length_certain: bool = True
    # a hardware fault is latched: the feeder holds until a person re-selects a mode
    rearm_required: bool = False
