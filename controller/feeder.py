"""The feeder's inner loop of Figure 14: length from encoder ticks, speed limits, PI speed loop.

Figure 14 / Section 4.2: the target line speed from the outer loops is "first bounded to avoid
exceeding the motor limits"; a proportional-integral corrector acts on the error between the
bounded target speed and the measured speed (wheel speed times R) with "an anti-windup system
that limits the sum of past errors"; its raw PWM "is then bounded and smoothed by a low-pass
filter before being transmitted to the motor control board". Cable length is "computed in the
speed control loop such that it is accessible even when length control is disabled":
``length = length0 + (ticks - ticks0) * 2 pi R / N``.

tetherctl adds, in the same spirit: an acceleration limit on the target speed, a cap that makes
the target speed reach zero exactly at the minimum / maximum deployed length, and a PWM rate
limit after the low-pass filter (so no tick changes the motor command by more than
``pwm_rate_limit_1_s * dt``: bumpless mode switches).

Everything here is plain state + arithmetic (no allocation in the hot path beyond floats).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controller.config import Gains
from controller.params import FeederParams


def clamp(x: float, lo: float, hi: float) -> float:
    """x bounded to [lo, hi]."""
    return lo if x < lo else hi if x > hi else x


def line_speed_m_s(wheel_speed_rad_s: float, wheel_radius_m: float) -> float:
    """Measured line speed v = omega R (payout positive)."""
    return wheel_speed_rad_s * wheel_radius_m


class LengthCounter:
    """Deployed length integrated from the cumulative encoder count (Figure 14, R and N).

    The first sample fixes ``ticks0``; the configured initial length is the deployed length at
    that moment. A jump larger than the feeder could physically travel since the previous sample
    (board reset: the count restarts at 0) re-bases the count without changing the length.
    """

    __slots__ = (
        "_length0_m",
        "_max_speed_m_s",
        "_metres_per_tick",
        "_t_s",
        "_ticks",
        "_ticks0",
        "rebases",
    )

    def __init__(self, initial_length_m: float, feeder: FeederParams) -> None:
        self._length0_m = initial_length_m
        self._metres_per_tick = feeder.metres_per_tick
        self._max_speed_m_s = feeder.max_line_speed_m_s
        self._ticks0: int | None = None
        self._ticks: int | None = None
        self._t_s: float | None = None
        self.rebases = 0

    @property
    def metres_per_tick(self) -> float:
        return self._metres_per_tick

    @property
    def ticks(self) -> int | None:
        """The newest encoder count seen (None before the first sample)."""
        return self._ticks

    @property
    def t_s(self) -> float | None:
        """Time stamp of the sample that gave :attr:`ticks`."""
        return self._t_s

    @property
    def length_m(self) -> float:
        if self._ticks is None or self._ticks0 is None:
            return self._length0_m
        return self._length0_m + (self._ticks - self._ticks0) * self._metres_per_tick

    def update(self, ticks: int, t_s: float) -> None:
        """Take the newest cumulative count (same sample twice is harmless)."""
        if self._ticks is None or self._ticks0 is None or self._t_s is None:
            self._ticks0 = ticks
        else:
            dt = max(t_s - self._t_s, 0.0)
            # 3x the feeder's top speed over the interval, plus 100 ticks of slack.
            plausible = 3.0 * self._max_speed_m_s * dt / self._metres_per_tick + 100.0
            if abs(ticks - self._ticks) > plausible:
                self._length0_m = self.length_m
                self._ticks0 = ticks
                self.rebases += 1
        self._ticks = ticks
        self._t_s = t_s

    def restart(self, ticks: int, t_s: float) -> None:
        """Count from this sample on, keeping the current length (after a count no motor
        could have reached from the previous one)."""
        self._length0_m = self.length_m
        self._ticks0 = ticks
        self._ticks = ticks
        self._t_s = t_s
        self.rebases += 1

    def set_length(self, length_m: float) -> None:
        """The deployed length is ``length_m`` now (a reference): count on from here."""
        self._length0_m = length_m
        self._ticks0 = self._ticks

    def rebase(self, feeder: FeederParams) -> None:
        """New wheel radius / tick count: keep the current length, count from here."""
        self._length0_m = self.length_m
        self._ticks0 = self._ticks
        self._metres_per_tick = feeder.metres_per_tick
        self._max_speed_m_s = feeder.max_line_speed_m_s


def approach_speed_cap_m_s(distance_m: float, accel_m_s2: float, k_1_s: float) -> float:
    """Largest speed toward a stop point ``distance_m`` away that still stops there:
    ``min(sqrt(a d / 2), k d)``, 0 when d <= 0. The planned deceleration (a/4 on the square-root
    branch, at most a/2 on the linear one) leaves margin for the acceleration limit."""
    if distance_m <= 0.0:
        return 0.0
    return min(math.sqrt(0.5 * accel_m_s2 * distance_m), k_1_s * distance_m)


@dataclass(frozen=True, slots=True)
class LengthLimitVerdict:
    """Where the deployed length stands against the limits."""

    at_max: bool  # no further payout (within one tick of the maximum or beyond)
    at_min: bool  # no further haul-in
    payout_cap_m_s: float  # largest allowed payout speed (>= 0)
    haulin_cap_m_s: float  # largest allowed haul-in speed magnitude (>= 0)


def length_limit_verdict(
    length_m: float,
    min_length_m: float,
    max_length_m: float,
    accel_m_s2: float,
    k_1_s: float,
    metres_per_tick: float,
) -> LengthLimitVerdict:
    """Caps on the line speed so payout stops at the maximum and haul-in at the minimum."""
    to_max = max_length_m - length_m
    to_min = length_m - min_length_m
    at_max = to_max <= metres_per_tick
    at_min = to_min <= metres_per_tick
    return LengthLimitVerdict(
        at_max=at_max,
        at_min=at_min,
        payout_cap_m_s=0.0 if at_max else approach_speed_cap_m_s(to_max, accel_m_s2, k_1_s),
        haulin_cap_m_s=0.0 if at_min else approach_speed_cap_m_s(to_min, accel_m_s2, k_1_s),
    )


def rate_limit(target: float, previous: float, max_step: float) -> float:
    """``target`` moved from ``previous`` by at most ``max_step`` (>= 0)."""
    return clamp(target, previous - max_step, previous + max_step)


@dataclass(frozen=True, slots=True)
class SpeedGains:
    """The speed loop's gains (controller.config.Gains, speed_* and pwm_* fields)."""

    kp_pwm_s_m: float  # PWM duty per m/s of speed error
    ki_pwm_m: float  # PWM duty per metre of the error sum
    integral_bound_m: float  # anti-windup: |sum(e dt)| <= this
    filter_tau_s: float  # low-pass on the bounded raw PWM (0: no filter)
    rate_limit_1_s: float  # max |d pwm / dt| (duty per second)
    feedforward_pwm_s_m: float = 0.0  # PWM duty per m/s of target speed

    @classmethod
    def from_gains(cls, gains: Gains) -> SpeedGains:
        return cls(
            gains.speed_kp_pwm_s_m,
            gains.speed_ki_pwm_m,
            gains.speed_integral_bound_m,
            gains.pwm_filter_tau_s,
            gains.pwm_rate_limit_1_s,
            gains.speed_feedforward_pwm_s_m,
        )


class SpeedLoop:
    """PI speed loop with anti-windup, PWM bound, low-pass filter and PWM rate limit.

    ``update(target, measured, dt)``:
      e = target - measured                      (m/s)
      I = clamp(I + e dt, -I_max, +I_max)        (anti-windup: bounded sum of errors, m)
      raw = clamp(kp e + ki I + kff target, -1, 1)
      filtered += (1 - exp(-dt / tau)) (raw - filtered)        (tau = 0 -> no filter)
      pwm = rate_limit(filtered, pwm_prev, rate dt)
    """

    __slots__ = (
        "bound_m",
        "filtered",
        "gains",
        "integral_m",
        "kff",
        "ki",
        "kp",
        "pwm",
        "rate_1_s",
        "raw",
        "tau_s",
    )

    def __init__(self, gains: SpeedGains) -> None:
        self.ki = 0.0
        self.integral_m = 0.0
        self.raw = 0.0
        self.filtered = 0.0
        self.pwm = 0.0
        self.set_gains(gains)

    def set_gains(self, gains: SpeedGains) -> None:
        """New gains between ticks, keeping the output (bumpless): the integral is re-seeded
        so that ki I reproduces the current ki I (clamped to the new bound)."""
        held = self.ki * self.integral_m
        self.gains = gains
        # flat copies: the hot path reads them every tick
        self.kp, self.ki, self.bound_m = gains.kp_pwm_s_m, gains.ki_pwm_m, gains.integral_bound_m
        self.tau_s, self.rate_1_s = gains.filter_tau_s, gains.rate_limit_1_s
        self.kff = gains.feedforward_pwm_s_m
        self.integral_m = clamp(
            held / self.ki if self.ki > 0.0 else 0.0, -self.bound_m, self.bound_m
        )

    def reset(self, pwm: float = 0.0, target_m_s: float = 0.0, measured_m_s: float = 0.0) -> None:
        """Start from a known motor command (bumpless start): the integral is seeded so that
        the first raw PWM at (target, measured) equals ``pwm``."""
        pwm = clamp(pwm, -1.0, 1.0)
        rest = pwm - self.kp * (target_m_s - measured_m_s) - self.kff * target_m_s
        self.integral_m = clamp(
            rest / self.ki if self.ki > 0.0 else 0.0, -self.bound_m, self.bound_m
        )
        self.raw = pwm
        self.filtered = pwm
        self.pwm = pwm

    def update(self, target_m_s: float, measured_m_s: float, dt_s: float) -> float:
        """One PI step; returns the PWM command in [-1, 1]."""
        e = target_m_s - measured_m_s
        self.integral_m = clamp(self.integral_m + e * dt_s, -self.bound_m, self.bound_m)
        self.raw = clamp(self.kp * e + self.ki * self.integral_m + self.kff * target_m_s, -1.0, 1.0)
        if self.tau_s > 0.0:
            alpha = 1.0 - math.exp(-dt_s / self.tau_s)
            self.filtered += alpha * (self.raw - self.filtered)
        else:
            self.filtered = self.raw
        self.pwm = clamp(rate_limit(self.filtered, self.pwm, self.rate_1_s * dt_s), -1.0, 1.0)
        return self.pwm

    def slew_to_zero(self, dt_s: float) -> float:
        """Ramp the command to 0 at the rate limit (before disabling the driver)."""
        self.pwm = rate_limit(0.0, self.pwm, self.rate_1_s * dt_s)
        self.raw = self.filtered = self.pwm
        self.integral_m = 0.0
        return self.pwm


def tension_estimate_n(
    current_a: float,
    line_speed_m_s: float,
    wheel_radius_m: float,
    torque_constant_n_m_a: float,
    no_load_current_a: float,
    friction_n: float,
) -> float:
    """Line tension from the motor current, steady state of
    ``m dv/dt = F_motor + T - T_1c sign(v)`` with ``F_motor = k_t (i - i_0 sign(v)) / R``:
    ``T = T_1c sign(v) - F_motor``, bounded below by 0 (a cable cannot push)."""
    sign = 1.0 if line_speed_m_s > 1e-3 else -1.0 if line_speed_m_s < -1e-3 else 0.0
    force = torque_constant_n_m_a * (current_a - no_load_current_a * sign) / wheel_radius_m
    return max(friction_n * sign - force, 0.0)
