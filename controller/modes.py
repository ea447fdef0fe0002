"""The outer loops of each feeder mode: gap, length, release (Figure 14, Section 4.2) and the
comparison modes of Sections 3.5 and 4.3. Each turns measurements into a requested line speed
(m/s, payout positive) that the inner loop (controller.feeder) bounds and tracks.

* gap (normal mode): target gap from the steady-state model at the ROV speed (Section 2.3,
  Figure 5); ``v = kp (gap - target) + kff v_rov``: a taut V-system (gap above target) pays out.
* length: ``v = kp (target - length)``.
* release: pay out a given length at a bounded speed, counted in whole encoder ticks, then
  return to the previous mode.
* rov_speed (c): ``v = k v_cmd`` (delivery speed = ROV speed command, feed-forward only).
* gap_pd (d): ``v = kp (gap - 0.8) + kd d(gap)/dt``.
* hybrid (e): ``v = ks v_cmd + kd d(gap)/dt + [kp (gap - target)]``, target from the ROV speed,
  the bracketed P part only when gap >= target + 5 cm (taut) or gap < target for > 1 s (slack).
* hold / fixed_no_compliant / passive / passive_slack: zero line speed, then the brake.
* passive_taut: motor driver disabled (free-wheeling, "feeder not powered").
"""

from __future__ import annotations

import math
from typing import Protocol

from controller.commands import Mode
from controller.feeder import approach_speed_cap_m_s, clamp


class TargetGapModel(Protocol):
    """Steady-state gap versus ROV speed (controller.vsystem.GapSpeedTable)."""

    def target_gap_m(self, speed_m_s: float) -> float: ...


def model_target_gap_m(
    model: TargetGapModel, speed_m_s: float | None, fallback_m: float, lo_m: float, hi_m: float
) -> tuple[float, bool]:
    """Target gap at the ROV speed, bounded to [lo, hi]; (fallback, False) without a usable
    speed or when the model returns a non-finite value. The bool says "from the model"."""
    if speed_m_s is None or not math.isfinite(speed_m_s):
        return fallback_m, False
    g = model.target_gap_m(speed_m_s)
    if not math.isfinite(g):
        return fallback_m, False
    return clamp(g, lo_m, hi_m), True


def gap_speed_m_s(
    gap_m: float,
    target_m: float,
    kp_1_s: float,
    feedforward: float = 0.0,
    rov_speed_m_s: float | None = None,
    payout_deadband_m: float = 0.0,
) -> float:
    """Gap mode outer loop: P on (gap - target) plus optional ROV speed feed-forward. A
    positive error (taut) first loses ``payout_deadband_m`` (used while the ROV is still)."""
    e = gap_m - target_m
    if e > 0.0 and payout_deadband_m > 0.0:
        e = max(e - payout_deadband_m, 0.0)
    v = kp_1_s * e
    if feedforward != 0.0 and rov_speed_m_s is not None:
        v += feedforward * rov_speed_m_s
    return v


def length_speed_m_s(length_m: float, target_m: float, kp_1_s: float) -> float:
    """Length mode outer loop: P on (target - length)."""
    return kp_1_s * (target_m - length_m)


def rov_speed_speed_m_s(speed_command_m_s: float, gain: float) -> float:
    """(c) Delivery speed = ROV speed command (Section 3.5)."""
    return gain * speed_command_m_s


def gap_pd_speed_m_s(
    gap_m: float, target_m: float, gap_rate_m_s: float, kp_1_s: float, kd: float
) -> float:
    """(d) Gap PD to a fixed target (Section 3.5)."""
    return kp_1_s * (gap_m - target_m) + kd * gap_rate_m_s


class GapRate:
    """Low-pass filtered derivative of the gap, updated on each new flex reading."""

    __slots__ = ("_gap_m", "_t_s", "rate_m_s")

    def __init__(self) -> None:
        self._gap_m: float | None = None
        self._t_s: float | None = None
        self.rate_m_s = 0.0

    def reset(self) -> None:
        """Forget the history (no derivative kick on entering a PD mode)."""
        self._gap_m = None
        self._t_s = None
        self.rate_m_s = 0.0

    def update(self, gap_m: float, t_s: float, tau_s: float) -> float:
        if self._gap_m is not None and self._t_s is not None and t_s > self._t_s:
            dt = t_s - self._t_s
            raw = (gap_m - self._gap_m) / dt
            alpha = 1.0 if tau_s <= 0.0 else 1.0 - math.exp(-dt / tau_s)
            self.rate_m_s += alpha * (raw - self.rate_m_s)
        self._gap_m = gap_m
        self._t_s = t_s
        return self.rate_m_s


class HybridGate:
    """(e) The gap P part of the hybrid mode is active only when the gap is at least
    ``margin`` above the target (taut) or below the target for more than ``slack_time_s``."""

    __slots__ = ("_below_since_t_s",)

    def __init__(self) -> None:
        self._below_since_t_s: float | None = None

    def reset(self) -> None:
        self._below_since_t_s = None

    def p_active(
        self, gap_m: float, target_m: float, t_s: float, margin_m: float, slack_time_s: float
    ) -> bool:
        if gap_m < target_m:
            if self._below_since_t_s is None:
                self._below_since_t_s = t_s
            return t_s - self._below_since_t_s > slack_time_s
        self._below_since_t_s = None
        return gap_m >= target_m + margin_m


def hybrid_speed_m_s(
    gap_m: float,
    target_m: float,
    gap_rate_m_s: float,
    speed_command_m_s: float,
    p_active: bool,
    kp_1_s: float,
    kd: float,
    speed_kp: float,
) -> float:
    """(e) Hybrid: P on the ROV speed command + gap D + gated gap P."""
    v = speed_kp * speed_command_m_s + kd * gap_rate_m_s
    if p_active:
        v += kp_1_s * (gap_m - target_m)
    return v


class ReleaseRun:
    """One cable release (Section 4.2), counted in whole encoder ticks.

    The target count is ``start + round(length / metres_per_tick)``; the request is the release
    speed, capped by the approach profile to the target count, so the wheel arrives slowly. The
    release ends when the count is within one tick of the target and the wheel is slower than
    ``done_speed_m_s``.
    """

    __slots__ = ("auto", "length_m", "return_mode", "speed_m_s", "start_ticks", "target_ticks")

    def __init__(
        self,
        start_ticks: int,
        length_m: float,
        speed_m_s: float,
        metres_per_tick: float,
        return_mode: Mode,
        auto: bool,
    ) -> None:
        self.start_ticks = start_ticks
        self.length_m = length_m
        self.target_ticks = start_ticks + round(length_m / metres_per_tick)
        self.speed_m_s = speed_m_s
        self.return_mode = return_mode
        self.auto = auto

    def shift(self, offset_ticks: int) -> None:
        """The encoder count was re-based by ``offset_ticks``: the same remaining length."""
        self.start_ticks += offset_ticks
        self.target_ticks += offset_ticks

    def remaining_m(self, ticks: int, metres_per_tick: float) -> float:
        return (self.target_ticks - ticks) * metres_per_tick

    def request_m_s(
        self, ticks: int, metres_per_tick: float, accel_m_s2: float, k_1_s: float
    ) -> float:
        rem = self.remaining_m(ticks, metres_per_tick)
        cap = min(self.speed_m_s, approach_speed_cap_m_s(abs(rem), accel_m_s2, k_1_s))
        return cap if rem > 0.0 else -cap

    def done(self, ticks: int, measured_m_s: float, done_speed_m_s: float) -> bool:
        return abs(self.target_ticks - ticks) <= 1 and abs(measured_m_s) <= done_speed_m_s
