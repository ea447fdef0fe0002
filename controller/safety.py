"""Safety verdicts of the feeder controller: input staleness, implausible feedback, encoder
stall, mode requirements.

Pure judgements on time-stamped samples; the tick (controller.step) turns them into the
fail-safe reactions of docs/control.md (hold the feeder, fall back to a fixed gap target,
switch the motor off) and alarms; what each mode needs is the mode table's
(controller.mode_table). Staleness is judged here from the samples' own time stamps,
never by the drivers (hardware/interfaces.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controller.commands import Mode
from controller.mode_table import Need, Outer, spec
from controller.params import FeederParams
from controller.signals import FeederFault, FeederFeedback


def sample_age_s(now_s: float, sample_t_s: float | None) -> float | None:
    """Age of a sample at ``now_s`` (None: never received). Clock skew (a sample stamped in
    the future) counts as age 0."""
    if sample_t_s is None or not math.isfinite(sample_t_s):
        return None  # a sample without a usable time stamp counts as never received
    return max(now_s - sample_t_s, 0.0)


def is_fresh(age_s: float | None, max_age_s: float) -> bool:
    return age_s is not None and age_s <= max_age_s


def describe_age(name: str, age_s: float | None, max_age_s: float) -> str:
    """One sentence on why an input is stale."""
    if age_s is None:
        return f"no {name} sample has been received"
    return f"the newest {name} sample is {age_s:.2f} s old (limit {max_age_s:.2f} s)"


def _is_finite_number(x: object) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def feedback_numbers_ok(fb: FeederFeedback) -> bool:
    """The sample's time, wheel speed, PWM and encoder count are usable numbers."""
    return (
        _is_finite_number(fb.wheel_speed_rad_s)
        and _is_finite_number(fb.pwm_applied)
        and _is_finite_number(fb.t_s)
        and isinstance(fb.encoder_ticks, int)
        and not isinstance(fb.encoder_ticks, bool)
        and abs(fb.encoder_ticks) < 2**63
    )


def feedback_problem(fb: FeederFeedback) -> str | None:
    """Why a feeder sample cannot be used (bad numbers, board fault bits), or None."""
    if not feedback_numbers_ok(fb):
        return (
            "the feeder board sent unusable numbers (non-finite time, wheel speed or PWM, or a "
            "non-integer encoder count)"
        )
    if not isinstance(fb.faults, int):
        return "the feeder board sent unreadable fault bits"
    if fb.faults != FeederFault.NONE:
        names = "|".join(f.name or "?" for f in FeederFault if f and int(fb.faults) & f)
        return f"the feeder board reports fault bits {names or int(fb.faults)}"
    return None


# Implausible feedback (docs/control.md, "Implausible feedback"). A CRC-valid sample can still
# be untrue (a broken encoder or current sensor, a firmware fault, a frame corrupted before its
# CRC was computed); numbers this feeder cannot produce are a fault, not data. Module
# constants, not configuration: they describe what a measurement can be, not a tuning.

IMPLAUSIBLE_SPEED_FACTOR = 1.5
"""Line speed, and encoder travel between two samples, beyond this factor times the motor's
no-load line speed at full PWM (``FeederParams.max_line_speed_m_s``, 1.2 m/s: 1.8 m/s) is
implausible. The margin covers what can honestly exceed the no-load speed: a supply above
nominal (a charged 12 V battery at 13.8 V: x1.15), speed-loop overshoot, a vehicle pulling the
unpowered line, the board's speed estimate from tick differences over a short window, and
time-stamp jitter of host-stamped samples. The controller's own limit is lower still
(``limits.max_line_speed_m_s`` 1.0 m/s), so a true reading reaches the threshold only 1.8x
faster than the feeder is ever asked to go; absurd readings (40 m/s) are far beyond it."""

ENCODER_SLACK_TICKS = 2
"""Added to the encoder travel allowed between two samples: each count is the floor of the
wheel's position (one tick), and the board latches it at its own sampling edge (one more)."""


def encoder_travel_allowed_ticks(dt_s: float, feeder: FeederParams, period_s: float) -> float:
    """Most encoder ticks the wheel can turn between two samples ``dt_s`` apart (their own time
    stamps; at least one nominal period ``period_s``, so two samples stamped close together,
    e.g. read in one burst, are not judged on a near-zero interval)."""
    top_m_s = IMPLAUSIBLE_SPEED_FACTOR * feeder.max_line_speed_m_s
    return top_m_s * max(dt_s, period_s) / feeder.metres_per_tick + ENCODER_SLACK_TICKS


def feedback_implausibility(
    fb: FeederFeedback, previous: FeederFeedback | None, feeder: FeederParams, period_s: float
) -> str | None:
    """Why a sample with usable numbers (:func:`feedback_numbers_ok`) cannot be true, or None.

    Implausible: |line speed| (wheel speed x R) beyond ``IMPLAUSIBLE_SPEED_FACTOR`` times the
    motor's; |current| above the board's over-current trip (``max_current_a``) or a supply
    below its undervoltage threshold (``min_supply_v``) without the board's own fault bit (the
    board trips at those limits: a reading beyond them with no trip is not believable; with the
    bit it is a board fault, FEEDER_FAULT); a non-finite current or voltage; an encoder count
    that moved further since ``previous`` (the previous sample, None for the first) than
    :func:`encoder_travel_allowed_ticks`."""
    speed = fb.wheel_speed_rad_s * feeder.wheel_radius_m
    top = IMPLAUSIBLE_SPEED_FACTOR * feeder.max_line_speed_m_s
    if abs(speed) > top:
        return (
            f"line speed {speed:.2f} m/s is beyond what the motor can do ({top:.2f} m/s, "
            f"{IMPLAUSIBLE_SPEED_FACTOR:g} x its {feeder.max_line_speed_m_s:.2f} m/s)"
        )
    faults = int(fb.faults) if isinstance(fb.faults, int) else 0
    current = fb.motor_current_a
    if not _is_finite_number(current):
        return f"motor current {current!r} A is not a finite number"
    if abs(current) > feeder.max_current_a and not faults & FeederFault.OVERCURRENT:
        return (
            f"motor current {current:.2f} A is beyond the board's {feeder.max_current_a:.2f} A "
            f"over-current trip, and the board did not trip"
        )
    supply = fb.supply_voltage_v
    if not _is_finite_number(supply):
        return f"supply voltage {supply!r} V is not a finite number"
    if supply < feeder.min_supply_v and not faults & FeederFault.UNDERVOLTAGE:
        return (
            f"supply voltage {supply:.2f} V is below the board's {feeder.min_supply_v:.2f} V "
            f"undervoltage threshold, and the board did not flag it"
        )
    return encoder_jump(fb, previous, feeder, period_s)


def encoder_jump(
    fb: FeederFeedback, previous: FeederFeedback | None, feeder: FeederParams, period_s: float
) -> str | None:
    """Why the count of ``fb`` cannot follow from ``previous``'s (None: it can, or there is no
    previous): it moved further than :func:`encoder_travel_allowed_ticks`."""
    if previous is None:
        return None
    jump = fb.encoder_ticks - previous.encoder_ticks
    dt = fb.t_s - previous.t_s
    allowed = encoder_travel_allowed_ticks(dt, feeder, period_s)
    if abs(jump) <= allowed:
        return None
    return (
        f"encoder count jumped by {jump} ticks between samples {max(dt, 0.0):.3f} s "
        f"apart (at most {math.floor(allowed)} ticks are possible)"
    )


@dataclass(frozen=True, slots=True)
class InputVerdict:
    """Freshness of the three inputs at one tick."""

    feeder_age_s: float | None
    flex_age_s: float | None
    vehicle_age_s: float | None
    feeder_fresh: bool
    flex_fresh: bool
    vehicle_fresh: bool
    feeder_problem: str | None  # fault bits / bad numbers in a fresh sample
    feeder_implausible: str | None = None  # latched: why the feedback cannot be true


def refusal_reason(
    mode: Mode,
    v: InputVerdict,
    gap_known: bool,
    max_feeder_s: float,
    max_flex_s: float,
    max_vehicle_s: float,
    stall_latched: bool = False,
    length_doubt: str = "",
    latched_fault: str = "",
) -> str:
    """Why switching to ``mode`` is refused now ('' = allowed): what the mode table says the
    mode needs (controller.mode_table). A mode that does not drive the motor is never
    refused. ``length_doubt``: why the length is not proven ('' when it is);
    ``latched_fault``: a hardware fault a bare release command may not re-arm."""
    label = mode.value
    s = spec(mode)
    if not s.powered:
        return ""
    if stall_latched and s.outer is Outer.RELEASE:
        return (
            "release refused: an encoder stall fault is latched; send a mode command to "
            "clear it first"
        )
    if not v.feeder_fresh:
        return (
            f"{label} mode needs feeder feedback, but "
            f"{describe_age('feeder', v.feeder_age_s, max_feeder_s)}."
        )
    if v.feeder_problem is not None:
        return f"{label} mode refused: {v.feeder_problem}."
    if v.feeder_implausible is not None:
        return f"{label} mode refused: the feeder feedback is implausible ({v.feeder_implausible})."
    if latched_fault and s.outer is Outer.RELEASE:
        return (
            f"release refused: a hardware fault is latched ({latched_fault}); re-select a mode "
            f"to re-arm first."
        )
    if length_doubt and s.length is Need.REQUIRED:
        return (
            f"{label} mode refused: the deployed length is not proven ({length_doubt}); "
            f"confirm it or re-reference it at a mark on the tether first."
        )
    if s.gap is Need.REQUIRED:
        if not v.flex_fresh:
            return (
                f"{label} mode needs the flex sensor (gap), but "
                f"{describe_age('flex', v.flex_age_s, max_flex_s)}."
            )
        if not gap_known:
            return f"{label} mode needs the gap, but the flex reading is invalid."
    if s.vehicle is Need.REQUIRED and not v.vehicle_fresh:
        return (
            f"{label} mode needs the ROV speed, but "
            f"{describe_age('vehicle telemetry', v.vehicle_age_s, max_vehicle_s)}."
        )
    return ""


class EncoderStallDetector:
    """Latches when |PWM applied| >= threshold for ``time_s`` while the encoder count does not
    change (motor driven, wheel or encoder not turning). Cleared only by :meth:`clear`."""

    __slots__ = ("_last_ticks", "_since_t_s", "latched", "latched_t_s")

    def __init__(self) -> None:
        self._last_ticks: int | None = None
        self._since_t_s: float | None = None  # start of the current driven-without-ticks run
        self.latched = False
        self.latched_t_s: float | None = None

    def update(
        self, t_s: float, ticks: int, pwm_applied: float, pwm_threshold: float, time_s: float
    ) -> bool:
        """Feed one feeder sample; returns True when (newly or still) latched."""
        moved = self._last_ticks is None or ticks != self._last_ticks
        self._last_ticks = ticks
        if moved or abs(pwm_applied) < pwm_threshold:
            self._since_t_s = None
        elif self._since_t_s is None:
            self._since_t_s = t_s
        elif not self.latched and t_s - self._since_t_s >= time_s:
            self.latched = True
            self.latched_t_s = t_s
        return self.latched

    @property
    def timing(self) -> bool:
        """Driven without a tick right now (a latch may follow): the wheel does not turn."""
        return self._since_t_s is not None

    def clear(self) -> None:
        self.latched = False
        self.latched_t_s = None
        self._since_t_s = None
