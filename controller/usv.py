"""ROV-USV coordination, ``usv_follow`` (the paper's future work, Section 6; issue 14).

The feeder rides on a surface vehicle. So that the tether never limits the ROV's reach, the
USV follows the ROV, but only as much as it must: it holds position while the ROV's
horizontal offset ``r`` from it is at most ``outer_m``; beyond, it goes towards the ROV
(target: the point ``inner_m`` short of the ROV, on the line from the USV, at most
``max_step_m`` away) until ``r <= inner_m``, then holds again. The band [inner, outer] is the
hysteresis that keeps its travel small: for an ROV moving at a steady speed the USV moves in
strokes of ``outer - inner`` and covers the ROV's own path, no more.

Fail-safe: any stale or missing input (the USV's or the ROV's position older than
``max_age_s``, the USV's link down or its autopilot not in GUIDED) -> "USV holds position"
(a hold target; the driver sends nothing while its link is down).

Pure and deterministic like the rest of the core: positions in, one :class:`UsvTarget` out.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from controller.config import UsvFollowConfig
from controller.signals import UsvTarget, UsvTelemetry, VehicleTelemetry

__all__ = ["NO_USV", "UsvDecision", "UsvFollower", "UsvState", "closing_speed_m_s"]


class UsvState(enum.StrEnum):
    NONE = "none"  # no USV: the feeder is fixed
    OFF = "off"  # usv_follow off: tetherctl does not steer the USV
    HOLDING = "holding"  # in the band: the USV holds its position
    FOLLOWING = "following"  # out of the band: the USV goes towards the ROV
    HELD = "held"  # an input is stale or missing: the USV holds position (fail-safe)


@dataclass(frozen=True, slots=True)
class UsvDecision:
    """This tick's USV command (None: send nothing) and what the console shows."""

    target: UsvTarget | None
    state: UsvState
    reason: str  # one sentence for the console ('' when following or holding in the band)
    offset_m: float | None  # the ROV's horizontal offset from the USV, when both are known


NO_USV = UsvDecision(None, UsvState.NONE, "", None)  # a fixed feeder: nothing to steer


def _age(now_s: float, t_s: float) -> float:
    return now_s - t_s


def closing_speed_m_s(usv: UsvTelemetry, rov: VehicleTelemetry) -> float | None:
    """How fast the feeder and the ROV close in on each other, horizontally (m/s; positive:
    closing, which slackens the tether at that rate): the USV's velocity towards the ROV less
    the ROV's away from the USV (its surge speed along its heading, when known). A USV keeping
    pace with the ROV closes at 0, so the feed-forward adds nothing; a USV coming towards a
    hovering ROV closes at its own speed. None without both positions."""
    if rov.north_m is None or rov.east_m is None:
        return None
    dn, de = rov.north_m - usv.north_m, rov.east_m - usv.east_m
    r = math.hypot(dn, de)
    if r < 1e-6:
        return 0.0
    towards = (usv.velocity_north_m_s * dn + usv.velocity_east_m_s * de) / r
    away = 0.0
    if rov.speed_m_s is not None and rov.yaw_rad is not None:
        away = rov.speed_m_s * (math.cos(rov.yaw_rad) * dn + math.sin(rov.yaw_rad) * de) / r
    return towards - away


class UsvFollower:
    """See the module docstring. ``update`` is called once per tick."""

    def __init__(self, config: UsvFollowConfig) -> None:
        self.config = config
        self.enabled = False
        self._moving = False
        self._hold_at: tuple[float, float] | None = None  # where the USV holds in the band
        self._switched_off = False

    def set_enabled(self, enabled: bool) -> None:
        if self.enabled and not enabled:
            self._switched_off = True  # one hold target, then nothing
        self.enabled = enabled
        self._moving = False
        self._hold_at = None

    def refusal(
        self, enabled: object, t_s: float, usv: UsvTelemetry | None, rov: VehicleTelemetry | None
    ) -> str:
        """Why ``usv_follow`` cannot be switched to ``enabled`` now ('' when it can): on only
        when there is a USV that can follow."""
        if not isinstance(enabled, bool):
            return "usv_follow: enabled must be true or false."
        if not enabled:
            return ""
        if usv is None:
            return "usv_follow refused: this rig has no USV (a fixed feeder)."
        why = self.problem(t_s, usv, rov)
        return f"usv_follow refused: {why}." if why else ""

    def problem(self, t_s: float, usv: UsvTelemetry | None, rov: VehicleTelemetry | None) -> str:
        """Why the USV cannot follow now ('' when it can)."""
        stale = self.stale(t_s, usv, rov)
        if stale:
            return stale
        assert usv is not None
        if not usv.guided:
            return "the USV's autopilot is not in GUIDED"
        return ""

    def stale(self, t_s: float, usv: UsvTelemetry | None, rov: VehicleTelemetry | None) -> str:
        """Why the two positions are not both fresh and finite ('' when they are)."""
        c = self.config
        if usv is None:
            return "no USV telemetry"
        if not usv.link_ok or not _age(t_s, usv.t_s) <= c.max_age_s:
            return f"USV telemetry older than {c.max_age_s:.1f} s"
        numbers = (usv.north_m, usv.east_m, usv.velocity_north_m_s, usv.velocity_east_m_s)
        if not all(math.isfinite(x) for x in numbers):
            return "the USV's position or speed is not a finite number"
        if rov is None or rov.north_m is None or rov.east_m is None:
            return "the ROV's position is unknown"
        if not rov.link_ok or not _age(t_s, rov.t_s) <= c.max_age_s:
            return f"ROV position older than {c.max_age_s:.1f} s"
        if not (math.isfinite(rov.north_m) and math.isfinite(rov.east_m)):
            return "the ROV's position is not a finite number"
        return ""

    def update(
        self, t_s: float, usv: UsvTelemetry | None, rov: VehicleTelemetry | None
    ) -> UsvDecision:
        c = self.config
        offset = None
        if not self.stale(t_s, usv, rov):
            assert usv is not None and rov is not None
            assert rov.north_m is not None and rov.east_m is not None
            offset = math.hypot(rov.north_m - usv.north_m, rov.east_m - usv.east_m)
        if not self.enabled:
            target = UsvTarget(0.0, 0.0, hold=True) if self._switched_off else None
            self._switched_off = False
            return UsvDecision(target, UsvState.OFF, "", offset)
        why = self.problem(t_s, usv, rov)
        if why:
            self._moving = False
            self._hold_at = None
            return UsvDecision(UsvTarget(0.0, 0.0, hold=True), UsvState.HELD, why, offset)
        assert usv is not None and rov is not None and offset is not None
        assert rov.north_m is not None and rov.east_m is not None
        if self._moving and offset <= c.inner_m:
            self._moving = False
        elif not self._moving and offset > c.outer_m:
            self._moving = True
        if not self._moving:
            if self._hold_at is None:
                self._hold_at = (usv.north_m, usv.east_m)
            n, e = self._hold_at
            return UsvDecision(UsvTarget(n, e), UsvState.HOLDING, "", offset)
        self._hold_at = None
        dn, de = rov.north_m - usv.north_m, rov.east_m - usv.east_m
        step = min(offset - c.inner_m, c.max_step_m)
        k = step / offset
        target = UsvTarget(usv.north_m + k * dn, usv.east_m + k * de)
        return UsvDecision(target, UsvState.FOLLOWING, "", offset)
