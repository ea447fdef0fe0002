"""Configuration of the feeder controller (Figure 14, Section 4.2): gains, limits, ages.

One frozen :class:`ControllerConfig` holds everything the pure tick needs besides its inputs.
Every field's bounds are declared ONCE, on the field, as annotated-types metadata
(``Annotated[float, Interval(gt=0.0, le=50.0)]``): :func:`check_declared` reads them for the
core (NaN, inf, wrong types and out-of-range values raise ``ValueError`` naming the field,
``"gains.gap_kp_1_s must be > 0.0 (got -1.0)"``), pydantic reads the same metadata at the edges
(REST, OpenAPI). Rules between fields (``limits.max_line_speed_m_s <= feeder.max_line_speed_m_s``)
are written out in ``__post_init__`` / :meth:`ControllerConfig.validate`. The bounds are what
the hardware can do; docs/control.md ("Bounds") gives each one's reason. Fields marked
:data:`SET_BY_RIG` (the feeder, the loop rate) are facts of the rig, not tunables.
``to_dict()`` / ``from_dict()`` round-trip the whole tree through plain JSON types for
persistence; ``from_dict`` rejects unknown keys and wrong types, missing keys take defaults.

Units are in the names. Gains: the outer loops map an error in metres to a line speed in m/s
(``*_kp_1_s``), the speed loop maps a line-speed error in m/s to PWM duty (``speed_kp_pwm_s_m``)
and its integral in metres to PWM duty (``speed_ki_pwm_m``). Payout is positive.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Annotated, Any, Literal

import annotated_types
from annotated_types import Interval, doc

from controller.params import (
    ENCODER_COUNT_MAX,
    LINE_ACCEL_MAX_M_S2,
    LINE_SPEED_MAX_M_S,
    RATE_HZ_RANGE,
    TETHER_LENGTH_MAX_M,
    FeederParams,
    VSystemParams,
)

GAP_MAX_M = 2.0 * VSystemParams().arm_length_m  # the buoys are at most 2 ell apart (1.2 m)


@dataclass(frozen=True, slots=True)
class SetByRig:
    """Field metadata: a fact of the rig (its file or the simulated scenario), not a tunable.
    The edges refuse to change it ("set by the rig; edit the rig file")."""


SET_BY_RIG = SetByRig()


@dataclass(frozen=True, slots=True)
class Bound:
    """The declared bounds of one field, read from its annotated-types metadata."""

    kind: type[Any]  # float, int or bool
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    only: tuple[object, ...] = ()  # Literal[...]: the values allowed
    why: str = ""  # annotated_types.doc(...): the reason, quoted in the message
    set_by_rig: bool = False

    def check(self, name: str, value: object) -> None:
        """Raise ValueError naming ``name`` if ``value`` is outside the bounds."""
        if self.kind is bool:
            _check_bool(name, value)
            if self.only and value not in self.only:
                allowed = " or ".join(str(v).lower() for v in self.only)
                why = f": {self.why}" if self.why else ""
                raise ValueError(f"{name} must be {allowed}{why} (got {value!r})")
        elif self.kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{name} must be an integer (got {value!r})")
            if self.lo is not None and value < self.lo:
                raise ValueError(f"{name} must be >= {self.lo} (got {value})")
            if self.hi is not None and value > self.hi:
                raise ValueError(f"{name} must be <= {self.hi} (got {value})")
        else:
            lo = None if self.lo is None else float(self.lo)
            hi = None if self.hi is None else float(self.hi)
            _check_float(name, value, lo, hi, lo_open=self.lo_open, hi_open=self.hi_open)


def _bound_of(hint: Any, metadata: tuple[Any, ...]) -> Bound:
    kind: type[Any]
    only: tuple[object, ...] = ()
    if typing.get_origin(hint) is Literal:
        only = typing.get_args(hint)
        kind = bool
    elif hint in (float, int, bool):
        kind = hint
    else:
        raise TypeError(f"a configuration field must be float, int, bool or a Literal: {hint!r}")
    b: dict[str, Any] = {}
    items: list[Any] = []
    for m in metadata:
        items.extend(m if isinstance(m, annotated_types.GroupedMetadata) else [m])
    for m in items:
        if isinstance(m, annotated_types.Gt):
            b.update(lo=m.gt, lo_open=True)
        elif isinstance(m, annotated_types.Ge):
            b.update(lo=m.ge, lo_open=False)
        elif isinstance(m, annotated_types.Lt):
            b.update(hi=m.lt, hi_open=True)
        elif isinstance(m, annotated_types.Le):
            b.update(hi=m.le, hi_open=False)
        elif isinstance(m, annotated_types.DocInfo):
            b.update(why=m.documentation)
        elif isinstance(m, SetByRig):
            b.update(set_by_rig=True)
    return Bound(kind, only=only, **b)


def declared_bounds(cls: type[Any]) -> Mapping[str, Bound]:
    """Field name -> :class:`Bound` of a configuration dataclass (its sections excluded)."""
    key: Any = cls  # a class is hashable; typeshed's type[Any] does not say so
    return _declared_bounds(key)


@functools.cache
def _declared_bounds(cls: Any) -> Mapping[str, Bound]:  # read once per class
    hints = typing.get_type_hints(cls, include_extras=True)
    out: dict[str, Bound] = {}
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        base = typing.get_args(hint)[0] if typing.get_origin(hint) is Annotated else hint
        if dataclasses.is_dataclass(base):
            continue
        out[f.name] = bound_of_hint(hint)
    return MappingProxyType(out)


def bound_of_hint(hint: Any) -> Bound:
    """The :class:`Bound` one annotation declares, e.g. ``Annotated[float, Interval(gt=0.0)]``
    (the edges read the fields of their own records with it)."""
    metadata: tuple[Any, ...] = ()
    if typing.get_origin(hint) is Annotated:
        hint, *rest = typing.get_args(hint)
        metadata = tuple(rest)
    return _bound_of(hint, metadata)


def bound_of(cls: type[Any], name: str) -> Bound:
    """The declared bounds of ``cls.name``, e.g. ``bound_of(Limits, "max_length_m").hi``."""
    return declared_bounds(cls)[name]


def set_by_rig(cls: type[Any]) -> frozenset[str]:
    """Names of the fields of ``cls`` (values or whole sections) marked :data:`SET_BY_RIG`."""
    key: Any = cls
    return _set_by_rig(key)


@functools.cache
def _set_by_rig(cls: Any) -> frozenset[str]:
    hints = typing.get_type_hints(cls, include_extras=True)
    return frozenset(
        f.name
        for f in dataclasses.fields(cls)
        if typing.get_origin(hints[f.name]) is Annotated
        and any(isinstance(m, SetByRig) for m in typing.get_args(hints[f.name])[1:])
    )


def check_declared(obj: Any, prefix: str = "") -> None:
    """Check every field of the dataclass ``obj`` against its declared bounds (the first bad
    one raises)."""
    values = dataclasses.asdict(obj)
    for name, bound in declared_bounds(type(obj)).items():
        bound.check(prefix + name, values[name])


def _check_float(
    name: str,
    value: object,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{name} must be a number (got {value!r})")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite (got {v})")
    if lo is not None and (v <= lo if lo_open else v < lo):
        raise ValueError(f"{name} must be {'>' if lo_open else '>='} {lo} (got {v})")
    if hi is not None and (v >= hi if hi_open else v > hi):
        raise ValueError(f"{name} must be {'<' if hi_open else '<='} {hi} (got {v})")


def _check_bool(name: str, value: object) -> None:
    if not isinstance(value, bool):
        raise ValueError(f"{name} must be true or false (got {value!r})")


# Shorthands for bounds that many fields share (each still declared on its field).
Gain = Annotated[float, Interval(ge=0.0, le=50.0)]
PositiveGain = Annotated[float, Interval(gt=0.0, le=50.0)]
FilterTau = Annotated[float, Interval(ge=0.0, le=10.0)]
Gap = Annotated[float, Interval(gt=0.0, le=GAP_MAX_M)]
Length = Annotated[float, Interval(ge=0.0, le=TETHER_LENGTH_MAX_M)]
LineSpeed = Annotated[float, Interval(gt=0.0, le=LINE_SPEED_MAX_M_S)]
MaxLength = Annotated[float, Interval(gt=0.0, le=TETHER_LENGTH_MAX_M)]
LoopRate = Annotated[float, Interval(ge=RATE_HZ_RANGE[0], le=RATE_HZ_RANGE[1])]


@dataclass(frozen=True, slots=True)
class Gains:
    """Loop gains of Figure 14 and of the comparison modes of Section 3.5."""

    # Gap control mode (normal mode): P on (gap - target) -> line speed; optional feed-forward
    # of the ROV speed (fraction of the ROV speed added to the line speed; 0 = the paper's P).
    # 3 1/s sits in the middle of the plateau measured in the plant (2.5-3.5: linear 0.89-0.90,
    # s_curve 0.90-0.93, complex 0.96-0.97 of the time within +-0.15 m); 5 1/s limit-cycles
    # while the ROV backs up (15 feeder reversals on linear instead of 3), 2 1/s lags.
    gap_kp_1_s: PositiveGain = 3.0
    gap_feedforward: Annotated[float, Interval(ge=0.0, le=2.0)] = 0.0
    # Length control mode: P on (target length - length) -> line speed.
    length_kp_1_s: PositiveGain = 1.0
    # Approach gain for stops at a point (release end, length limits): v <= k * distance.
    approach_kp_1_s: PositiveGain = 1.5
    # Speed loop (PI with anti-windup on the bounded sum of errors).
    speed_kp_pwm_s_m: Annotated[float, Interval(ge=0.0, le=100.0)] = 0.6
    speed_ki_pwm_m: Annotated[float, Interval(ge=0.0, le=1000.0)] = 4.0
    # |sum(e * dt)| <= this (anti-windup)
    speed_integral_bound_m: Annotated[float, Interval(ge=0.0, le=100.0)] = 0.3
    # optional PWM feed-forward of the target speed
    speed_feedforward_pwm_s_m: Annotated[float, Interval(ge=0.0, le=100.0)] = 0.0
    pwm_filter_tau_s: FilterTau = 0.05  # low-pass on the bounded raw PWM
    # max |d pwm / dt| of the command (duty per second)
    pwm_rate_limit_1_s: Annotated[float, Interval(gt=0.0, le=1000.0)] = 5.0
    # (c) ROV-speed feed-forward: delivery speed = gain * ROV speed command.
    rov_speed_gain: Annotated[float, Interval(ge=0.0, le=5.0)] = 1.0
    # (d) gap PD to a fixed target.
    gap_pd_kp_1_s: Gain = 2.0
    gap_pd_kd: Gain = 0.3  # (m/s of line speed) per (m/s of gap rate)
    # (e) hybrid: gap PD + P on the ROV speed command.
    hybrid_gap_kp_1_s: Gain = 2.0
    hybrid_gap_kd: Gain = 0.3
    hybrid_speed_kp: Annotated[float, Interval(ge=0.0, le=5.0)] = 1.0
    gap_rate_tau_s: FilterTau = 0.1  # low-pass on the gap derivative (D terms)

    def __post_init__(self) -> None:
        check_declared(self, "gains.")
        if self.speed_kp_pwm_s_m == 0.0 and self.speed_ki_pwm_m == 0.0:
            raise ValueError("gains.speed_kp_pwm_s_m and gains.speed_ki_pwm_m cannot both be 0")


@dataclass(frozen=True, slots=True)
class Limits:
    """Limits enforced in every mode (Section 4.2: "bounded to avoid exceeding the motor").
    The rig bounds them further: speed and acceleration by the feeder's, the maximum length by
    the tether on the feeder (:meth:`ControllerConfig.validate`)."""

    min_length_m: Length = 1.0
    # the experiments' tether (Section 4.1); <= feeder.tether_length_m
    max_length_m: MaxLength = 25.0
    max_line_speed_m_s: LineSpeed = 1.0  # <= feeder.max_line_speed_m_s
    # <= feeder.max_line_accel_m_s2
    max_line_accel_m_s2: Annotated[float, Interval(gt=0.0, le=LINE_ACCEL_MAX_M_S2)] = 1.5
    # the brake engages only below this measured line speed ...
    brake_speed_m_s: Annotated[float, Interval(gt=0.0, le=1.0)] = 0.02
    # ... or this long after the target speed reached zero
    brake_after_s: Annotated[float, Interval(ge=0.0, le=60.0)] = 1.0
    # The ROV drags the line: measured payout faster than the speed loop's target by more than
    # drag_margin_m_s for drag_time_s -> the feeder free-wheels (hauling against the ROV would
    # pull it with the motor's whole force) until the line has been no faster than the target
    # (plus half the margin) for drag_resume_s. Always on, like the stall detection.
    drag_margin_m_s: Annotated[float, Interval(ge=0.05, le=0.5)] = 0.15
    drag_time_s: Annotated[float, Interval(gt=0.0, le=2.0)] = 0.5
    drag_resume_s: Annotated[float, Interval(gt=0.0, le=10.0)] = 1.0

    def __post_init__(self) -> None:
        check_declared(self, "limits.")
        if self.max_length_m <= self.min_length_m:
            raise ValueError(
                f"limits.max_length_m ({self.max_length_m}) must be > limits.min_length_m "
                f"({self.min_length_m})"
            )


@dataclass(frozen=True, slots=True)
class Staleness:
    """Maximum age of the newest sample of each input before the core calls it stale (and
    holds the feeder, or falls back to a fixed gap target for the vehicle)."""

    # the gap loop steers on the flex; 2 s at 0.5 m/s of ROV is 1 m, most of the V's 2 ell
    flex_max_age_s: Annotated[float, Interval(gt=0.0, le=2.0)] = 0.5
    # the length and the speed loop steer on the encoder; 1 s at full speed is 1.2 m unseen
    feeder_max_age_s: Annotated[float, Interval(gt=0.0, le=1.0)] = 0.3
    # "MAVLink heartbeat lost for 3 s"; only the gap target's input, never a motor hazard
    vehicle_max_age_s: Annotated[float, Interval(gt=0.0, le=10.0)] = 3.0

    def __post_init__(self) -> None:
        check_declared(self, "staleness.")


@dataclass(frozen=True, slots=True)
class GapTargets:
    """Gap targets: the fallback, the fixed PD target, the bounds of any target."""

    # gap mode without vehicle speed (25 % thrust, Section 4.3)
    fallback_gap_m: Gap = 0.7
    gap_pd_target_m: Gap = 0.8  # (d) of Section 3.5
    min_target_gap_m: Gap = 0.2
    max_target_gap_m: Gap = 1.1
    # (e): P part active when gap >= target + 5 cm ...
    hybrid_taut_margin_m: Annotated[float, Interval(ge=0.0, le=1.0)] = 0.05
    # ... or below target for more than 1 s
    hybrid_slack_time_s: Annotated[float, Interval(ge=0.0, le=60.0)] = 1.0
    # Gap mode with the ROV still (|speed| < still_speed_m_s): pay out only when the gap is more
    # than still_payout_deadband_m above the target. A V-system at rest has no tension: paying
    # out cannot lower its gap, so a small positive gap error (sensor offset) would pay out
    # cable without end. 0 disables.
    still_speed_m_s: Annotated[float, Interval(ge=0.0, le=1.0)] = 0.05
    # Gap mode: the model's target is low-pass filtered (reference shaping) so a step in the ROV
    # speed does not ask for a gap the V-system cannot reach at once. 0 disables.
    target_tau_s: Annotated[float, Interval(ge=0.0, le=30.0)] = 1.5
    still_payout_deadband_m: Annotated[float, Interval(ge=0.0, le=1.0)] = 0.15
    # Gap mode with the flex stale or invalid: instead of holding at once, follow the ROV's
    # speed (plus the tension guard, tension.stretched_n) for at most this long, then hold.
    # A budget: each second without a usable gap spends one, each second with one earns one
    # back. 0 (default) holds at once, as before (docs/control.md "Two measurements").
    flex_grace_s: Annotated[float, Interval(ge=0.0, le=3.0)] = 0.0

    def __post_init__(self) -> None:
        p = "gap."
        check_declared(self, p)
        if self.max_target_gap_m <= self.min_target_gap_m:
            raise ValueError("gap.max_target_gap_m must be > gap.min_target_gap_m")
        lo, hi = self.min_target_gap_m, self.max_target_gap_m
        _check_float(p + "fallback_gap_m", self.fallback_gap_m, lo, hi)
        _check_float(p + "gap_pd_target_m", self.gap_pd_target_m, lo, hi)


@dataclass(frozen=True, slots=True)
class ReleaseConfig:
    """Cable release (Section 4.2: "when the V-system is stretched, 2 m of cable is uncoiled
    after a 10 s period until the V-system is released").

    "Stretched" means the V-system is at its mechanical limit, not merely open: the gap is at
    least ``stretched_gap_m`` (2 ell = 1.2 m is the limit) AND at least
    ``stretched_margin_m`` above the current target gap. A gap loop tracking a high target
    normally holds the gap at target + v_ROV / kp (0.1 m at 0.5 m/s, kp 5), so the margin keeps
    normal tracking from counting as stretched. An auto-release must relieve the V, so its
    speed is ``max(speed_m_s, |line speed target| + auto_speed_margin_m_s, |v_ROV| +
    auto_speed_margin_m_s)``, bounded by the line-speed limits: never slower than what the
    feeder already pays out or than the ROV moves away.
    """

    # auto-release length and the default of a bare SetMode(release)
    length_m: Annotated[float, Interval(gt=0.0, le=TETHER_LENGTH_MAX_M)] = 2.0
    speed_m_s: LineSpeed = 0.3  # operator default; the auto-release's lowest speed
    max_speed_m_s: LineSpeed = 0.5  # operator release speeds are bounded to this
    auto_enabled: bool = True
    stretched_gap_m: Gap = 1.15  # V-system at its limit: gap >= this (2 ell = 1.2 m) ...
    # ... and >= target gap + this
    stretched_margin_m: Annotated[float, Interval(ge=0.0, le=GAP_MAX_M)] = 0.1
    stretched_time_s: Annotated[float, Interval(gt=0.0, le=3600.0)] = 10.0
    # auto-release speed above the line speed and the ROV's
    auto_speed_margin_m_s: Annotated[float, Interval(ge=0.0, le=LINE_SPEED_MAX_M_S)] = 0.1
    # the release ends within 1 tick of its target, below this
    done_speed_m_s: Annotated[float, Interval(gt=0.0, le=1.0)] = 0.005

    def __post_init__(self) -> None:
        check_declared(self, "release.")
        _check_float("release.speed_m_s", self.speed_m_s, hi=self.max_speed_m_s)


@dataclass(frozen=True, slots=True)
class StallConfig:
    """Encoder stall: |PWM applied| >= pwm for time_s with no encoder tick -> motor off.
    Always on: a stalled motor is never powered, so neither a threshold near full PWM nor a
    long delay may switch it off in all but name."""

    enabled: Annotated[Literal[True], doc("a stalled motor is never powered")] = True
    pwm: Annotated[float, Interval(gt=0.0, le=0.5)] = 0.3
    time_s: Annotated[float, Interval(gt=0.0, le=2.0)] = 0.5

    def __post_init__(self) -> None:
        check_declared(self, "stall.")


@dataclass(frozen=True, slots=True)
class TensionConfig:
    """Line tension estimated from the motor current (steady state of the feeder's line
    dynamics): ``T = max(0, T_1c sign(v) - k_t (i - i_0 sign(v)) / R)``; the current is signed,
    positive when the motor drives payout. Only while the motor is powered."""

    enabled: bool = True
    # at the wheel, gearbox included
    torque_constant_n_m_a: Annotated[float, Interval(gt=0.0, le=100.0)] = 0.12
    no_load_current_a: Annotated[float, Interval(ge=0.0, le=100.0)] = 0.15
    # T_1c, the feeder's constant resistance (Section 3.3)
    friction_n: Annotated[float, Interval(ge=0.0, le=1000.0)] = 0.03
    # The tension guard (docs/control.md "Two measurements: flex and tension"): an estimate
    # above stretched_n says the V-system is stretched (the simulated plant: at most 0.35 N in
    # steady gap control, over 1.3 N once the gap passes 1.16 m). With the flex trimmed at its
    # high end, or gap mode running on its grace (gap.flex_grace_s), the feeder then pays out
    # payout_gain_m_s_n per newton above it, at most max_extra_m_s more. Gain 0 disables; 0.2
    # holds a 0.5 m/s ROV at 2.6 N instead of dragging the line (22.5 N peak, then 4.8 N).
    stretched_n: Annotated[float, Interval(gt=0.0, le=50.0)] = 1.0
    payout_gain_m_s_n: Annotated[float, Interval(ge=0.0, le=1.0)] = 0.2
    max_extra_m_s: Annotated[float, Interval(ge=0.0, le=LINE_SPEED_MAX_M_S)] = 0.5

    def __post_init__(self) -> None:
        check_declared(self, "tension.")


@dataclass(frozen=True, slots=True)
class UsvFollowConfig:
    """ROV-USV coordination (``usv_follow``, the paper's future work, Section 6; issue 14).

    The USV holds position while the ROV's horizontal offset from it is at most ``outer_m``;
    beyond, it goes towards the ROV until the offset is ``inner_m``, then holds again (the band
    is the hysteresis that keeps the USV's travel small). A target is at most ``max_step_m``
    from the USV. Any stale input (USV or ROV position older than ``max_age_s``, the USV not in
    GUIDED, its link down) -> the USV holds position. ``feedforward`` scales the USV's speed
    towards the ROV that gap mode hauls in (the slack the moving feeder makes)."""

    inner_m: Annotated[float, Interval(ge=0.0, le=TETHER_LENGTH_MAX_M)] = 3.0
    outer_m: Annotated[float, Interval(gt=0.0, le=TETHER_LENGTH_MAX_M)] = 8.0
    max_step_m: Annotated[float, Interval(gt=0.0, le=1000.0)] = 50.0
    max_age_s: Annotated[float, Interval(gt=0.0, le=10.0)] = 2.0
    feedforward: Annotated[float, Interval(ge=0.0, le=2.0)] = 1.0

    def __post_init__(self) -> None:
        check_declared(self, "usv.")
        if self.outer_m <= self.inner_m:
            raise ValueError(f"usv.outer_m ({self.outer_m}) must be > usv.inner_m ({self.inner_m})")


@dataclass(frozen=True, slots=True)
class MotionConfig:
    """Proven motion (issue 20; docs/control.md "What latches"): the line moves the way the
    speed loop drives it. While the motor is powered with a target line speed of at least
    ``min_speed_m_s``, a measured speed that disagrees for ``time_s`` is a critical
    MOTION_MISMATCH (a reversed encoder or motor, a broken coupling), latched in hold until a
    person re-arms: paying out, a speed under ``slow_fraction`` of the target (opposite sign
    included); hauling in, under ``slow_fraction`` of the target with the line not going out,
    or faster than the target by ``overspeed_margin_m_s``. The line going out faster than
    asked is the ROV dragging it (limits.drag_*), never a mismatch. Always on."""

    enabled: Annotated[Literal[True], doc("a motor that moves the wrong way is never powered")] = (
        True
    )
    # below this target the measured speed says too little (sensor noise, the first ticks)
    min_speed_m_s: Annotated[float, Interval(ge=0.02, le=0.5)] = 0.1
    slow_fraction: Annotated[float, Interval(gt=0.0, le=0.5)] = 0.1
    overspeed_margin_m_s: Annotated[float, Interval(ge=0.05, le=1.0)] = 0.2
    # the motor (time constant 0.08 s) reaches 90 % of a step in 0.2 s: 0.5 s is 2.5x that
    time_s: Annotated[float, Interval(gt=0.0, le=2.0)] = 0.5

    def __post_init__(self) -> None:
        check_declared(self, "motion.")


@dataclass(frozen=True, slots=True)
class LengthConfig:
    """The deployed length while it is uncertain (issue 20; docs/control.md "A length that
    survives restarts"): after a board or host restart, or an encoder jump, the length is
    carried over but unproven until the operator confirms or re-references it. Meanwhile the
    modes that steer on the length are refused, and every powered mode may move the line at
    most ``uncertain_travel_m`` either way from where the doubt began (the length limits
    cannot be trusted on an unproven length)."""

    uncertain_travel_m: Annotated[float, Interval(ge=0.0, le=TETHER_LENGTH_MAX_M)] = 3.0

    def __post_init__(self) -> None:
        check_declared(self, "length.")


@dataclass(frozen=True, slots=True)
class ControllerConfig:
    """Everything the feeder controller needs besides its inputs (Figure 14)."""

    # the paper's rate; the core derives dt from t_s, this is nominal. At most the board's
    # feedback rate: a faster loop would see no new encoder sample on some ticks.
    loop_hz: Annotated[LoopRate, SET_BY_RIG] = 25.0
    initial_length_m: Length = 10.0  # deployed length at the first encoder sample
    feeder: Annotated[FeederParams, SET_BY_RIG] = field(default_factory=FeederParams)
    gains: Gains = field(default_factory=Gains)
    limits: Limits = field(default_factory=Limits)
    staleness: Staleness = field(default_factory=Staleness)
    gap: GapTargets = field(default_factory=GapTargets)
    release: ReleaseConfig = field(default_factory=ReleaseConfig)
    stall: StallConfig = field(default_factory=StallConfig)
    tension: TensionConfig = field(default_factory=TensionConfig)
    usv: UsvFollowConfig = field(default_factory=UsvFollowConfig)
    motion: MotionConfig = field(default_factory=MotionConfig)
    length: LengthConfig = field(default_factory=LengthConfig)

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the first bad field (called at construction)."""
        check_declared(self)
        for name, section in self.sections():
            typ = _SECTIONS[name]
            if not isinstance(section, typ):
                raise ValueError(f"{name} must be a {typ.__name__}")
            if name == "feeder":  # plain physical parameters (the plant uses them too)
                check_declared(section, "feeder.")
            else:  # the section's own checks again (a replaced field skips __init__)
                section.__post_init__()
        f = self.feeder
        span_ticks = f.tether_length_m / f.metres_per_tick
        if span_ticks > ENCODER_COUNT_MAX:
            raise ValueError(
                f"feeder.tether_length_m ({f.tether_length_m} m) is {span_ticks:.3g} encoder "
                f"ticks, more than the int32 count of the feeder protocol ({ENCODER_COUNT_MAX})"
            )
        lim = self.limits
        if lim.max_line_speed_m_s > f.max_line_speed_m_s:
            raise ValueError(
                f"limits.max_line_speed_m_s ({lim.max_line_speed_m_s}) must be <= "
                f"feeder.max_line_speed_m_s ({f.max_line_speed_m_s})"
            )
        if lim.max_line_accel_m_s2 > f.max_line_accel_m_s2:
            raise ValueError(
                f"limits.max_line_accel_m_s2 ({lim.max_line_accel_m_s2}) must be <= "
                f"feeder.max_line_accel_m_s2 ({f.max_line_accel_m_s2})"
            )
        if lim.max_length_m > f.tether_length_m:
            raise ValueError(
                f"limits.max_length_m ({lim.max_length_m}) must be <= "
                f"feeder.tether_length_m ({f.tether_length_m})"
            )
        _check_float("initial_length_m", self.initial_length_m, lim.min_length_m, lim.max_length_m)
        if self.release.max_speed_m_s > lim.max_line_speed_m_s:
            raise ValueError(
                f"release.max_speed_m_s ({self.release.max_speed_m_s}) must be <= "
                f"limits.max_line_speed_m_s ({lim.max_line_speed_m_s})"
            )
        if self.release.stretched_gap_m <= self.gap.fallback_gap_m:
            raise ValueError("release.stretched_gap_m must be above gap.fallback_gap_m")

    @property
    def dt_s(self) -> float:
        """Nominal tick period 1 / loop_hz."""
        return 1.0 / self.loop_hz

    def sections(self) -> tuple[tuple[str, object], ...]:
        """Every section by name (the fields that are records of their own)."""
        return (
            ("feeder", self.feeder),
            ("gains", self.gains),
            ("limits", self.limits),
            ("staleness", self.staleness),
            ("gap", self.gap),
            ("release", self.release),
            ("stall", self.stall),
            ("tension", self.tension),
            ("usv", self.usv),
            ("motion", self.motion),
            ("length", self.length),
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-compatible nested dict of every field."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ControllerConfig:
        """Inverse of :meth:`to_dict`; missing keys take defaults, unknown keys are refused."""
        if not isinstance(data, dict):
            raise ValueError("configuration must be a mapping")
        sections = _SECTIONS
        top = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - top)
        if unknown:
            raise ValueError(f"unknown configuration field(s): {', '.join(unknown)}")
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            if key in sections:
                typ = sections[key]
                if not isinstance(value, dict):
                    raise ValueError(f"{key} must be a mapping")
                names = {f.name for f in dataclasses.fields(typ)}
                bad = sorted(set(value) - names)
                if bad:
                    raise ValueError(
                        f"unknown configuration field(s): {', '.join(f'{key}.{b}' for b in bad)}"
                    )
                if typ is FeederParams:
                    tpr = value.get("ticks_per_rev", 1)
                    if isinstance(tpr, float) and tpr.is_integer():
                        value = {**value, "ticks_per_rev": int(tpr)}
                kwargs[key] = typ(**value)
            else:
                kwargs[key] = value
        return cls(**kwargs)


_SECTIONS: dict[str, type[Any]] = {
    "feeder": FeederParams,
    "gains": Gains,
    "limits": Limits,
    "staleness": Staleness,
    "gap": GapTargets,
    "release": ReleaseConfig,
    "stall": StallConfig,
    "tension": TensionConfig,
    "usv": UsvFollowConfig,
    "motion": MotionConfig,
    "length": LengthConfig,
}
