"""The data that crosses the boundary between drivers and the pure core.

Every driver (simulated plant, serial feeder board, MAVLink vehicle) produces and consumes
exactly these types; the core never sees anything else from the outside world. All values
are SI units; time stamps are seconds on the runtime's clock (``time.monotonic`` on a dive,
plant time in simulation), stamped by the driver when the sample was received.

Sign convention: positive line speed / positive PWM / increasing encoder ticks = payout
(cable leaves the feeder); negative = haul-in.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass


class FeederFault(enum.IntFlag):
    """Fault and status bits reported by the feeder board (see docs/feeder-protocol.md)."""

    NONE = 0
    WATCHDOG = 1  # board stopped the motor: no valid command within its watchdog time
    OVERCURRENT = 2
    UNDERVOLTAGE = 4
    ENCODER = 8  # board-detected encoder fault
    ESTOP = 16  # hardware emergency stop pressed
    DRIVER = 32  # motor driver chip fault


class ResetCause(enum.IntFlag):
    """Why the feeder board last started (the AVR's MCUSR bits; docs/feeder-protocol.md)."""

    NONE = 0
    POWER_ON = 1
    EXTERNAL = 2  # the reset pin: on an Uno also the USB-serial chip when a port is opened
    BROWN_OUT = 4  # the supply sagged below the brown-out level
    WATCHDOG = 8  # the MCU's own watchdog (a firmware hang)


@dataclass(frozen=True, slots=True)
class FeederFeedback:
    """One sample from the feeder board (board -> host)."""

    t_s: float
    seq: int
    encoder_ticks: int  # cumulative signed count since the board's boot, payout positive
    wheel_speed_rad_s: float  # measured by the board from the encoder, payout positive
    pwm_applied: float  # duty in [-1, 1] actually applied by the board
    motor_current_a: float
    supply_voltage_v: float
    faults: FeederFault = FeederFault.NONE
    brake_engaged: bool = False
    # The board's own account of its life (None: not reported): its clock since its boot,
    # which a restart sets back, and its boot counter, which every boot moves on; the core
    # judges a restart from them (controller.length), as it judges everything else.
    board_uptime_s: float | None = None
    board_boot: int | None = None
    board_reset_cause: ResetCause = ResetCause.NONE


@dataclass(frozen=True, slots=True)
class FeederCommand:
    """One command to the feeder board (host -> board)."""

    pwm: float  # duty in [-1, 1], payout positive
    enable: bool = True  # False: motor driver disabled (free-wheeling, "feeder unpowered")
    brake: bool = False  # True: motor braked (short-circuit brake / holding), pwm ignored

    @staticmethod
    def hold() -> FeederCommand:
        """The fail-safe command: zero duty, motor braked."""
        return FeederCommand(pwm=0.0, enable=True, brake=True)


@dataclass(frozen=True, slots=True)
class FlexSample:
    """One raw sample of the flex sensor at the ballast (Section 4.1)."""

    t_s: float
    seq: int
    counts: int  # raw ADC counts of the voltage divider, 0 .. adc_max
    adc_max: int = 4095


class SpeedSource(enum.StrEnum):
    """Where a vehicle speed value came from, best first."""

    MEASURED = "measured"  # DVL / position estimate (LOCAL_POSITION_NED) or the plant's truth
    GROUNDSPEED = "groundspeed"  # VFR_HUD.groundspeed
    COMMAND = "command"  # the pilot's / trajectory's speed command
    THRUST_ESTIMATE = "thrust_estimate"  # estimated from the forward thrust command
    NONE = "none"


@dataclass(frozen=True, slots=True)
class VehicleTelemetry:
    """What the core needs from the ROV (ArduSub over MAVLink, or the simulated vehicle)."""

    t_s: float
    seq: int
    speed_m_s: float | None  # best available forward speed (surge), see speed_source
    speed_source: SpeedSource
    depth_m: float | None  # positive down
    yaw_rad: float | None
    surge_thrust: float | None = None  # forward thrust command in [-1, 1] when known
    speed_command_m_s: float | None = None  # forward speed command when known
    armed: bool = True
    link_ok: bool = True  # heartbeat seen recently (driver's own link health)
    flex_counts: int | None = None  # flex sensor forwarded by the ROV (NAMED_VALUE_FLOAT FLEX)
    # the ROV's horizontal position in the local frame (north, east of the origin, metres) when
    # the vehicle knows it (ArduSub LOCAL_POSITION_NED from a DVL/USBL; the simulated ROV);
    # the USV's follow behaviour needs it (issue 14)
    north_m: float | None = None
    east_m: float | None = None
    # surge speed through the water when known (a water-speed sensor; the simulated ROV): what
    # shapes the V-system, so the gap target uses it first (issue 14: a moving feeder, currents)
    water_speed_m_s: float | None = None


@dataclass(frozen=True, slots=True)
class TetherStatus:
    """What tetherctl publishes back to the vehicle link (WINCH_STATUS / NAMED_VALUE_FLOAT)."""

    t_s: float
    length_m: float
    line_speed_m_s: float
    gap_m: float | None
    tension_estimate_n: float | None
    healthy: bool
    mode: str
    # the feeder's real state, for WINCH_STATUS's flags and fields (added; defaults: unknown)
    braked: bool = False  # motor braked: the line is held (MAVLink LOCKED)
    free_wheeling: bool = False  # motor driver disabled: the wheel turns freely (CLUTCH_ENGAGED)
    at_min_length: bool = False  # at the configured minimum length (FULLY_RETRACTED)
    supply_voltage_v: float | None = None  # the feeder board's supply, fresh samples only
    motor_current_a: float | None = None  # the feeder board's motor current, fresh samples only


@dataclass(frozen=True, slots=True)
class RovSetpoint:
    """Speed-controlled ROV command (the simulation study, Section 3.5): the vehicle's own
    PID/P loops track these set-points."""

    surge_speed_m_s: float
    depth_m: float
    yaw_rad: float
    sway_speed_m_s: float = 0.0


@dataclass(frozen=True, slots=True)
class RovThrust:
    """Open-loop thrust command (the tank experiments, Section 4.3), each in [-1, 1] of full
    thrust (0.25 = "25 % forward thrust"); depth is still held by the vehicle's depth loop
    when ``depth_m`` is given."""

    surge: float
    yaw: float = 0.0
    sway: float = 0.0
    depth_m: float | None = None


RovCommand = RovSetpoint | RovThrust


@dataclass(frozen=True, slots=True)
class UsvTelemetry:
    """The surface vehicle (USV) that carries the feeder (the paper's future work, Section 6):
    ArduRover in boat mode over MAVLink, or the simulated USV. Local frame: north and east of
    the same origin as the ROV's position, metres; velocities over ground, m/s."""

    t_s: float
    seq: int
    north_m: float
    east_m: float
    velocity_north_m_s: float
    velocity_east_m_s: float
    heading_rad: float  # 0 = north, positive clockwise (towards east)
    link_ok: bool = True  # heartbeat seen recently
    guided: bool = False  # the autopilot is in a mode that accepts position targets (GUIDED)
    armed: bool = False


@dataclass(frozen=True, slots=True)
class UsvTarget:
    """What tetherctl asks of the USV: go to and hold a position (local frame, metres), or hold
    where it is (``hold``: the position fields are then ignored)."""

    north_m: float
    east_m: float
    hold: bool = False
