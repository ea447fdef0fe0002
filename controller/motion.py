"""Proven motion (issue 20; docs/control.md "What latches"): the line moves the way the speed
loop drives it. :class:`MotionCheck` compares the target line speed the PI tracked at the last
tick with the speed measured since, while the board reports driving the motor in the target's
direction; a disagreement that lasts ``motion.time_s`` is a motion mismatch (a reversed
encoder, a motor wired backwards, a slipping or broken coupling). The controller latches it:
the feeder holds until a person re-arms.
"""

from __future__ import annotations

from controller.config import MotionConfig

__all__ = ["MotionCheck", "disagreement"]


def disagreement(target_m_s: float, measured_m_s: float, mc: MotionConfig) -> str:
    """How the measured line speed disagrees with the target ('' when it does not, or when the
    target is too small to judge). The line going out faster than asked is the ROV dragging
    it (the drag guard's), and so is the line going out while hauling in: never a mismatch."""
    if abs(target_m_s) < mc.min_speed_m_s:
        return ""
    slow = mc.slow_fraction * abs(target_m_s)
    if target_m_s > 0.0:
        if measured_m_s < 0.0:
            return "the line comes in while the motor pays out"
        if measured_m_s < slow:
            return "the line hardly moves while the motor pays out"
        return ""
    if measured_m_s > slow:
        return ""  # going out against a haul-in: the ROV pulls it (drag guard)
    if measured_m_s > -slow:
        return "the line hardly moves while the motor hauls in"
    if measured_m_s < target_m_s - mc.overspeed_margin_m_s:
        return "the line comes in faster than the motor is driven"
    return ""


class MotionCheck:
    """Since when the measured speed has disagreed with the powered target."""

    __slots__ = ("_since_t_s", "_worst")

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        self._since_t_s: float | None = None
        self._worst = (0.0, 0.0)  # (target, measured) at the start of the disagreement

    def update(
        self,
        t_s: float,
        target_m_s: float,
        measured_m_s: float,
        powered: bool,
        mc: MotionConfig,
    ) -> str:
        """Called every tick with the last tick's target and whether the board drove the motor
        towards it; returns the MOTION_MISMATCH sentence when a disagreement has lasted
        ``time_s``."""
        why = disagreement(target_m_s, measured_m_s, mc) if powered else ""
        if not why:
            self.clear()
            return ""
        if self._since_t_s is None:
            self._since_t_s = t_s
            self._worst = (target_m_s, measured_m_s)
        if t_s - self._since_t_s < mc.time_s - 1e-9:
            return ""
        target, measured = self._worst
        self.clear()
        return (
            f"{why}: target {target:+.2f} m/s, measured {measured:+.2f} m/s for "
            f"{mc.time_s:.1f} s (a reversed encoder or motor, or a slipping coupling?)"
        )
