"""Phase 5 of the tick, the feeder command (Figure 14's inner loop): hold (brake, PWM 0),
free-wheel, or the acceleration limit -> the PI speed loop -> bounded, low-pass filtered,
rate-limited PWM (controller.feeder.SpeedLoop).

:class:`FeederDrive` owns the speed loop, the brake and free-wheel state, the target line speed
the PI tracks, and :class:`DragGuard`: the ROV dragging the line out faster than the target
makes the feeder free-wheel instead of hauling against it (docs/control.md "The ROV drags the
line").
"""

from __future__ import annotations

from dataclasses import dataclass

from controller.config import ControllerConfig, Limits
from controller.feeder import LengthLimitVerdict, SpeedGains, SpeedLoop, clamp, rate_limit
from controller.measure import Measurements
from controller.mode_table import Drive, spec
from controller.signals import FeederCommand
from controller.targets import Targets

__all__ = ["DragGuard", "DragVerdict", "FeederDrive"]

HOLD = FeederCommand(pwm=0.0, enable=True, brake=True)
FREE = FeederCommand(pwm=0.0, enable=False, brake=False)


@dataclass(frozen=True, slots=True)
class DragVerdict:
    """The ROV drags the line: the feeder yields (free-wheels) to it."""

    yielding: bool = False
    speed_m_s: float = 0.0  # the line's fastest speed while yielding (for the alarm)
    target_m_s: float = 0.0  # the target it outran


class DragGuard:
    """Since when the line has been too fast (limits.drag_*), the free-wheel that yields to
    it, and since when it has been slow enough to resume."""

    __slots__ = ("_over_since_t_s", "_slow_since_t_s", "verdict")

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        self._over_since_t_s: float | None = None
        self._slow_since_t_s: float | None = None
        self.verdict = DragVerdict()

    @property
    def yielding(self) -> bool:
        return self.verdict.yielding

    def dragged(self, m: Measurements, v_t: float, lim: Limits) -> bool:
        """The line has gone out faster than the tracked target ``v_t`` (0 when hauling in: a
        slow haul-in is the motor's limit, not a drag) by more than limits.drag_margin_m_s for
        limits.drag_time_s: the ROV drags it; start yielding."""
        if m.line_speed_m_s <= max(v_t, 0.0) + lim.drag_margin_m_s:  # hauling in: never
            self._over_since_t_s = None
            return False
        if self._over_since_t_s is None:
            self._over_since_t_s = m.t_s
        if m.t_s - self._over_since_t_s < lim.drag_time_s - 1e-9:
            return False
        self.clear()
        self.verdict = DragVerdict(True, m.line_speed_m_s, v_t)
        return True

    def still_yielding(self, m: Measurements, v_req: float, lim: Limits) -> bool:
        """While yielding: keep free-wheeling until the line has been no faster than the
        (bounded) request plus half the margin for limits.drag_resume_s."""
        if not self.yielding:
            return False
        v = self.verdict
        self.verdict = DragVerdict(True, max(v.speed_m_s, m.line_speed_m_s), v.target_m_s)
        if m.line_speed_m_s > max(v_req, 0.0) + 0.5 * lim.drag_margin_m_s:
            self._slow_since_t_s = None
        elif self._slow_since_t_s is None:
            self._slow_since_t_s = m.t_s
        since = self._slow_since_t_s
        if since is not None and m.t_s - since >= lim.drag_resume_s - 1e-9:
            self.clear()
            return False
        return True


class FeederDrive:
    """The speed loop and the motor's state: braked, free-wheeling or powered. Braked modes
    brake once slow (or ``limits.brake_after_s`` after the target reached zero); a brake or a
    free-wheel is left from the measured speed with PWM 0 (bumpless)."""

    __slots__ = (
        "_zero_since_t_s",
        "braked",
        "drag",
        "free_wheeling",
        "limit_override",
        "line_speed_m_s",
        "loop",
    )

    def __init__(self, config: ControllerConfig) -> None:
        self.loop = SpeedLoop(SpeedGains.from_gains(config.gains))
        self.braked = True
        self.free_wheeling = False  # driver disabled (passive_taut, a drag)
        self._zero_since_t_s: float | None = None  # braked mode at zero target speed since
        self.line_speed_m_s = 0.0  # after the acceleration limit: what the PI tracks
        self.limit_override = False  # this tick's target was cut faster than the accel limit
        self.drag = DragGuard()

    @property
    def motor_powered(self) -> bool:
        """The motor was driven by the last command (neither braked nor free-wheeling)."""
        return not (self.braked or self.free_wheeling)

    def reconfigure(self, config: ControllerConfig) -> None:
        self.loop.set_gains(SpeedGains.from_gains(config.gains))

    def mode_changed(self) -> None:
        self._zero_since_t_s = None

    def command(self, m: Measurements, tg: Targets, config: ControllerConfig) -> FeederCommand:
        """The feeder command: hold on a fail-safe, free-wheel, else the inner loop."""
        self.limit_override = False
        if tg.failsafe:
            return self.hold_now()
        if spec(tg.mode).drive is Drive.FREE:
            return self._free(m, tg.limits)
        return self._powered(m, tg, config.limits)

    def _free(self, m: Measurements, lv: LengthLimitVerdict) -> FeederCommand:
        """Unpowered (passive_taut): ramp the PWM to 0, then disable the driver; brake at the
        length limits (free-wheeling never passes them)."""
        self._zero_since_t_s = None
        self.drag.clear()  # unpowered anyway: nothing to yield
        self.line_speed_m_s = 0.0  # unpowered: no target speed
        if lv.at_max or (lv.at_min and m.line_speed_m_s < 0.0):
            return self.hold_now()
        if self.free_wheeling or self.braked or self.loop.pwm == 0.0:
            self.braked = False
            self.free_wheeling = True
            self.loop.reset(0.0)
            return FREE
        pwm = self.loop.slew_to_zero(m.dt_s)
        if pwm == 0.0:
            self.free_wheeling = True
            return FREE
        return FeederCommand(pwm=pwm, enable=True, brake=False)

    def _powered(self, m: Measurements, tg: Targets, lim: Limits) -> FeederCommand:
        """Bound the request (speed, length caps), limit its acceleration, track it with the
        PI speed loop; braked modes brake once slow (or after brake_after_s at zero)."""
        lv = tg.limits
        vmax = tg.max_speed_m_s
        braked_mode = spec(tg.mode).drive is Drive.BRAKED
        v_req = clamp(tg.request_m_s, -vmax, vmax)
        limit_stop = (v_req > 0.0 and lv.at_max) or (v_req < 0.0 and lv.at_min)
        v_req = clamp(v_req, -lv.haulin_cap_m_s, lv.payout_cap_m_s)
        if limit_stop:
            return self.hold_now()
        if self.braked and (braked_mode or v_req == 0.0):
            self.drag.clear()
            return HOLD
        v_meas = m.line_speed_m_s
        if not braked_mode and self.drag.still_yielding(m, v_req, lim):
            return self.free_now()
        if self.braked or self.free_wheeling:
            # leave the brake / free-wheel: start from the measured speed, PWM 0
            self.braked = self.free_wheeling = False
            self.line_speed_m_s = clamp(v_meas, -vmax, vmax)
            self.loop.reset(0.0, self.line_speed_m_s, v_meas)
        v_t = rate_limit(v_req, self.line_speed_m_s, lim.max_line_accel_m_s2 * m.dt_s)
        hi = min(vmax, lv.payout_cap_m_s)
        lo = -min(vmax, lv.haulin_cap_m_s)
        if v_t > hi or v_t < lo:
            self.limit_override = True
            v_t = clamp(v_t, lo, hi)
        self.line_speed_m_s = v_t
        if not braked_mode and self.drag.dragged(m, v_t, lim):
            return self.free_now()
        if braked_mode and v_t == 0.0:
            if self._zero_since_t_s is None:
                self._zero_since_t_s = m.t_s
            slow = abs(v_meas) <= lim.brake_speed_m_s
            if slow or m.t_s - self._zero_since_t_s >= lim.brake_after_s:
                return self.hold_now()
        else:
            self._zero_since_t_s = None
        return FeederCommand(self.loop.update(v_t, v_meas, m.dt_s), True, False)

    def free_now(self) -> FeederCommand:
        """Disable the driver now (free-wheel); the speed loop restarts from the measured
        speed when powered control resumes."""
        self.braked = False
        self.free_wheeling = True
        self._zero_since_t_s = None
        self.line_speed_m_s = 0.0
        self.loop.reset(0.0)
        return FREE

    def hold_now(self) -> FeederCommand:
        """Brake now, PWM 0; the speed loop restarts from rest when the brake is released."""
        self.braked = True
        self.free_wheeling = False
        self._zero_since_t_s = None
        self.drag.clear()
        self.line_speed_m_s = 0.0
        self.loop.reset(0.0)
        return HOLD
