"""Phase 4 of the tick, what the drive phase is asked to do (:class:`Targets`), and the owners
of the state behind it: the operator's targets (:class:`OperatorTargets`), the shaped gap
target of gap mode (:class:`GapShaper`), and the grace of gap mode without a usable gap
(:class:`FlexGraceBudget`; docs/control.md "Two measurements: flex and tension").

The reference target gap of each mode follows the mode table (controller.mode_table): the
steady-state model of Section 2.3 at the ROV's speed through the water (or its speed command
for hybrid), a fixed target for gap PD, or the operator's override in gap mode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controller.commands import Mode, SetTargets
from controller.config import ControllerConfig, GapTargets, Limits
from controller.feeder import LengthLimitVerdict, clamp
from controller.measure import Measurements
from controller.mode_table import GapTarget, Outer, spec
from controller.modes import (
    HybridGate,
    ReleaseRun,
    TargetGapModel,
    gap_pd_speed_m_s,
    gap_speed_m_s,
    hybrid_speed_m_s,
    length_speed_m_s,
    model_target_gap_m,
    rov_speed_speed_m_s,
)

__all__ = [
    "FlexGrace",
    "FlexGraceBudget",
    "GapShaper",
    "OperatorTargets",
    "Targets",
    "length_target_problem",
    "outer_request_m_s",
    "reference_target_gap_m",
    "tension_extra_m_s",
]


@dataclass(frozen=True, slots=True)
class FlexGrace:
    """Gap mode without a usable gap (flex stale or invalid) and a grace configured
    (``gap.flex_grace_s``): running on the ROV's speed and the tension guard, or why not."""

    active: bool  # the feeder follows the ROV's speed instead of holding
    left_s: float  # grace left after this tick
    why_not: str = ""  # when not active: why the feeder holds (for the alarm)


@dataclass(frozen=True, slots=True)
class Targets:
    """Phase 4: what the drive phase is asked to do."""

    mode: Mode
    gap_m: float  # the mode's target gap (shaped in gap mode)
    failsafe: bool  # hold the feeder: an input the mode needs is stale or faulty
    request_m_s: float  # the outer loop's line speed (0 when held, free or braked)
    max_speed_m_s: float  # configured limit, or the operator's when lower
    limits: LengthLimitVerdict  # caps from the deployed-length limits
    grace: FlexGrace | None = None  # gap mode without a usable gap, a grace configured
    extra_m_s: float = 0.0  # the tension guard's extra payout, included in request_m_s


def length_target_problem(target: object, limits: Limits) -> str:
    """Why ``target`` is not a length the feeder may go to ('' when it is)."""
    if not isinstance(target, int | float) or not math.isfinite(target):
        return f"target length must be a finite number of metres (got {target!r})."
    if not limits.min_length_m <= target <= limits.max_length_m:
        return (
            f"target length {target:.2f} m is outside the deployed-length limits "
            f"[{limits.min_length_m:.2f}, {limits.max_length_m:.2f}] m."
        )
    return ""


class OperatorTargets:
    """What the operator set: the target length (length mode), a fixed gap target instead of
    the model's (gap mode), and a line-speed limit below the configured one."""

    __slots__ = ("gap_override_m", "length_m", "max_line_speed_m_s")

    def __init__(self) -> None:
        self.length_m: float | None = None
        self.gap_override_m: float | None = None
        self.max_line_speed_m_s: float | None = None

    def max_speed_m_s(self, limits: Limits) -> float:
        """The configured line-speed limit, or the operator's when lower."""
        top = limits.max_line_speed_m_s
        return top if self.max_line_speed_m_s is None else min(top, self.max_line_speed_m_s)

    def refusal(self, cmd: SetTargets, mode: Mode, config: ControllerConfig) -> str:
        """Why ``cmd`` is refused ('' when it may be applied)."""
        gc = config.gap
        if cmd.gap_override_m is not None:
            g = cmd.gap_override_m
            if not isinstance(g, int | float) or not math.isfinite(g):
                return f"gap override must be a finite number of metres (got {g!r})."
            if cmd.clear_gap_override:
                return "gap override and clear_gap_override cannot be given together."
            if not gc.min_target_gap_m <= g <= gc.max_target_gap_m:
                return (
                    f"gap override {g:.2f} m is outside the allowed targets "
                    f"[{gc.min_target_gap_m:.2f}, {gc.max_target_gap_m:.2f}] m."
                )
        if cmd.target_length_m is not None:
            bad = length_target_problem(cmd.target_length_m, config.limits)
            if bad:
                return bad
            if mode != Mode.LENGTH:
                return (
                    "a target length applies in length mode only: "
                    "send a length mode command with the target instead."
                )
        if cmd.max_line_speed_m_s is not None:
            s = cmd.max_line_speed_m_s
            top = config.limits.max_line_speed_m_s
            if not isinstance(s, int | float) or not math.isfinite(s) or s <= 0.0:
                return f"line speed limit must be a positive number of m/s (got {s!r})."
            if s > top:
                return (
                    f"line speed limit {s:.2f} m/s is above the "
                    f"feeder's configured limit {top:.2f} m/s."
                )
        return ""

    def apply(self, cmd: SetTargets) -> None:
        """Take an accepted ``cmd`` (:meth:`refusal` said '')."""
        if cmd.gap_override_m is not None:
            self.gap_override_m = float(cmd.gap_override_m)
        if cmd.clear_gap_override:
            self.gap_override_m = None
        if cmd.target_length_m is not None:
            self.length_m = float(cmd.target_length_m)
        if cmd.max_line_speed_m_s is not None:
            self.max_line_speed_m_s = float(cmd.max_line_speed_m_s)

    def reconfigure(self, config: ControllerConfig) -> None:
        """A new configuration: an operator limit above the new limit is dropped, the target
        length is kept within the new length limits."""
        lim = config.limits
        if self.max_line_speed_m_s is not None and self.max_line_speed_m_s > lim.max_line_speed_m_s:
            self.max_line_speed_m_s = None
        if self.length_m is not None:
            self.length_m = clamp(self.length_m, lim.min_length_m, lim.max_length_m)


def reference_target_gap_m(
    mode: Mode,
    m: Measurements,
    override_m: float | None,
    model: TargetGapModel,
    gc: GapTargets,
) -> float:
    """The mode's target gap before reference shaping: the operator override (gap mode), a
    fixed target (gap PD), else the steady-state model at the ROV's speed through the water
    when known, else its surge speed (the speed command for hybrid), bounded; the fallback
    without a speed."""
    s = spec(mode)
    if override_m is not None and s.outer is Outer.GAP:
        return override_m
    if s.gap_target is GapTarget.FIXED:
        return gc.gap_pd_target_m
    water = m.rov_water_speed_m_s
    if s.gap_target is GapTarget.MODEL_COMMAND:
        speed = m.rov_command_m_s
    else:  # the V-system is shaped by the water flowing past it (Section 2)
        speed = water if water is not None else m.rov_speed_m_s
    target, _ = model_target_gap_m(
        model, speed, gc.fallback_gap_m, gc.min_target_gap_m, gc.max_target_gap_m
    )
    return target


class GapShaper:
    """Gap mode: the model's target through a first-order low-pass (tau = ``gap.target_tau_s``),
    started from the measured gap on entering the mode (no step in the gap error)."""

    __slots__ = ("shaped_gap_m",)

    def __init__(self) -> None:
        self.shaped_gap_m: float | None = None

    def reset(self) -> None:
        self.shaped_gap_m = None

    def shape(self, model_target_m: float, gap: float | None, dt: float, gc: GapTargets) -> float:
        if self.shaped_gap_m is None:
            start = gap if gap is not None else model_target_m
            self.shaped_gap_m = clamp(start, gc.min_target_gap_m, gc.max_target_gap_m)
        else:
            alpha = 1.0 - math.exp(-dt / gc.target_tau_s)
            self.shaped_gap_m += alpha * (model_target_m - self.shaped_gap_m)
        return self.shaped_gap_m


class FlexGraceBudget:
    """The grace of gap mode without a usable gap (``gap.flex_grace_s``): a budget of seconds,
    spent while the gap is unusable, earned back while it is usable."""

    __slots__ = ("spent_s",)

    def __init__(self) -> None:
        self.spent_s = 0.0

    def verdict(
        self, mode: Mode, m: Measurements, feeder_usable: bool, dragged: bool, gc: GapTargets
    ) -> FlexGrace | None:
        """Follow the ROV's speed for at most the budget, and only with the two other
        measurements, the ROV's speed and a tension estimate (or a drag: the line is taut).
        None: no grace configured, not gap mode, or the gap is usable; inactive: hold, as
        without a grace."""
        budget = gc.flex_grace_s
        if m.gap_m is not None:
            self.spent_s = max(self.spent_s - m.dt_s, 0.0)
            return None
        if spec(mode).outer is not Outer.GAP or budget <= 0.0:
            return None
        left = max(budget - self.spent_s, 0.0)
        if not feeder_usable:
            return FlexGrace(False, left, "the feeder feedback is unusable")
        if self.spent_s + m.dt_s > budget + 1e-9:
            self.spent_s = budget
            return FlexGrace(False, 0.0, f"its {budget:.2f} s grace is spent")
        if m.rov_speed_m_s is None:
            return FlexGrace(False, left, "no ROV speed to follow instead")
        if m.tension_n is None and not dragged:
            return FlexGrace(
                False, left, "no tension estimate to guard it (the motor is not powered)"
            )
        self.spent_s += m.dt_s
        return FlexGrace(True, max(budget - self.spent_s, 0.0))


def tension_extra_m_s(tension_n: float | None, config: ControllerConfig) -> float:
    """The tension guard's extra payout: ``tension.payout_gain_m_s_n`` per newton of the
    estimate above ``tension.stretched_n``, at most ``tension.max_extra_m_s``."""
    tc = config.tension
    if tension_n is None or tension_n <= tc.stretched_n:
        return 0.0
    return min(tc.payout_gain_m_s_n * (tension_n - tc.stretched_n), tc.max_extra_m_s)


def outer_request_m_s(
    mode: Mode,
    m: Measurements,
    target_gap_m: float,
    target_length_m: float | None,
    release: ReleaseRun | None,
    gap_rate_m_s: float,
    hybrid: HybridGate,
    metres_per_tick: float,
    config: ControllerConfig,
) -> float:
    """The mode's outer loop (the table's :class:`~controller.mode_table.Outer`, the loops of
    controller.modes): the requested line speed. Called only when the mode drives the motor
    (the hybrid gate keeps time only then)."""
    g = config.gains
    outer = spec(mode).outer
    gap = m.gap_m
    rov_speed, rov_cmd = m.rov_speed_m_s, m.rov_command_m_s
    # the USV and the ROV closing in slacken the tether at that speed: haul it in
    closing = m.usv_closing_m_s
    usv_ff = config.usv.feedforward * closing if closing is not None else 0.0
    if outer is Outer.GAP and gap is None and rov_speed is not None:
        # on the grace (the only way here unheld): the line follows the separation rate, the
        # gap loop's steady state (the ROV's speed with a fixed feeder, the opening speed of
        # the USV and the ROV with one; the tension guard is added by the caller)
        return -closing if closing is not None else rov_speed
    if outer is Outer.GAP and gap is not None:
        gc = config.gap
        still = rov_speed is not None and abs(rov_speed) < gc.still_speed_m_s
        deadband = gc.still_payout_deadband_m if still else 0.0
        return (
            gap_speed_m_s(gap, target_gap_m, g.gap_kp_1_s, g.gap_feedforward, rov_speed, deadband)
            - usv_ff
        )
    if outer is Outer.LENGTH:
        target = target_length_m if target_length_m is not None else m.length_m
        return length_speed_m_s(m.length_m, target, g.length_kp_1_s)
    if outer is Outer.RELEASE and release is not None and m.ticks is not None:
        return release.request_m_s(
            m.ticks, metres_per_tick, config.limits.max_line_accel_m_s2, g.approach_kp_1_s
        )
    if outer is Outer.ROV_SPEED and rov_cmd is not None:
        return rov_speed_speed_m_s(rov_cmd, g.rov_speed_gain)
    if outer is Outer.GAP_PD and gap is not None:
        return gap_pd_speed_m_s(gap, target_gap_m, gap_rate_m_s, g.gap_pd_kp_1_s, g.gap_pd_kd)
    if outer is Outer.HYBRID and gap is not None:
        gc = config.gap
        active = hybrid.p_active(
            gap, target_gap_m, m.t_s, gc.hybrid_taut_margin_m, gc.hybrid_slack_time_s
        )
        return hybrid_speed_m_s(
            gap,
            target_gap_m,
            gap_rate_m_s,
            rov_cmd if rov_cmd is not None else 0.0,
            active,
            g.hybrid_gap_kp_1_s,
            g.hybrid_gap_kd,
            g.hybrid_speed_kp,
        )
    return 0.0
