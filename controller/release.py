"""Cable release (Section 4.2: "when the V-system is stretched, 2 m of cable is uncoiled after a
10 s period until the V-system is released"): :class:`ReleaseSupervisor` owns the release in
progress and the watch on a stretched V-system; :func:`release_problem` says why a release
command cannot start. The mode changes themselves are the controller's (controller.step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controller.commands import Mode
from controller.config import ControllerConfig
from controller.length import LengthTracker
from controller.measure import Measurements
from controller.mode_table import spec
from controller.modes import ReleaseRun
from controller.safety import refusal_reason

__all__ = [
    "ReleaseSupervisor",
    "ReleaseWatch",
    "auto_release_speed_m_s",
    "release_problem",
    "release_refusal",
]


@dataclass(frozen=True, slots=True)
class ReleaseWatch:
    """Phase 3: the stretched V-system's verdict after any auto-release started."""

    stretched_long: bool  # stretched for release.stretched_time_s, no release started
    auto_refused: str  # why no auto-release started ('' or a parenthesis for the alarm)
    mode: Mode  # the mode the reference target gap below is for
    reference_gap_m: float  # that mode's unshaped target gap (the target phase reuses it)


class ReleaseSupervisor:
    """The release in progress (a :class:`~controller.modes.ReleaseRun`, counted in encoder
    ticks) and since when the V-system has been stretched."""

    __slots__ = ("run", "stretched_since_t_s")

    def __init__(self) -> None:
        self.run: ReleaseRun | None = None
        self.stretched_since_t_s: float | None = None

    def reconfigure(self, config: ControllerConfig) -> None:
        """A release in progress keeps to the new speed limits."""
        run = self.run
        if run is not None:
            top = config.limits.max_line_speed_m_s if run.auto else config.release.max_speed_m_s
            run.speed_m_s = min(run.speed_m_s, top)

    def remaining_m(self, ticks: int | None, metres_per_tick: float) -> float | None:
        run = self.run
        if run is None or ticks is None:
            return None
        return run.remaining_m(ticks, metres_per_tick)

    def done(self, m: Measurements, config: ControllerConfig) -> bool:
        """The release has reached its count and the wheel has stopped."""
        run = self.run
        return (
            run is not None
            and m.ticks is not None
            and run.done(m.ticks, m.line_speed_m_s, config.release.done_speed_m_s)
        )

    def auto(
        self,
        m: Measurements,
        mode: Mode,
        reference_gap_m: float,
        able: bool,
        target_line_speed_m_s: float,
        operator_max_m_s: float | None,
        config: ControllerConfig,
    ) -> tuple[ReleaseWatch, float | None]:
        """The stretched watch and the auto-release (Section 4.2): a V-system stretched for
        ``release.stretched_time_s`` in a mode the table marks starts a release of
        ``release.length_m`` (returned: its speed; None: none starts), when the feeder is
        ``able`` (fresh, plausible feedback, no stall, a proven length) and it stays within
        the maximum length; else the watch says why not."""
        rc = config.release
        stretched_long = self.watch(m, mode, reference_gap_m, config)
        if not (stretched_long and rc.auto_enabled and spec(mode).auto_release and able):
            return ReleaseWatch(stretched_long, "", mode, reference_gap_m), None
        if m.ticks is None:
            return ReleaseWatch(stretched_long, "", mode, reference_gap_m), None
        if m.length_m + rc.length_m > config.limits.max_length_m:
            why = " (auto-release impossible: it would exceed the maximum length)"
            return ReleaseWatch(True, why, mode, reference_gap_m), None
        speed = auto_release_speed_m_s(m, target_line_speed_m_s, operator_max_m_s, config)
        self.stretched_since_t_s = None
        return ReleaseWatch(False, "", mode, reference_gap_m), speed

    def command(
        self,
        length_m: float,
        speed_m_s: float,
        m: Measurements,
        mode: Mode,
        length: LengthTracker,
        stall_latched: bool,
        latched_fault: str,
        operator_max_m_s: float | None,
        config: ControllerConfig,
    ) -> tuple[str, float]:
        """An operator's release: why it is refused ('' when it is not), and its speed (at
        most ``release.max_speed_m_s`` and the operator's line-speed limit)."""
        why = release_refusal(
            length_m, speed_m_s, m, mode, self, length, stall_latched, latched_fault, config
        )
        if why:
            return why, 0.0
        speed = min(float(speed_m_s), config.release.max_speed_m_s)
        return "", speed if operator_max_m_s is None else min(speed, operator_max_m_s)

    def watch(
        self, m: Measurements, mode: Mode, reference_gap_m: float, config: ControllerConfig
    ) -> bool:
        """Update the stretched timer; True when the V-system has been stretched for
        ``release.stretched_time_s``: at the V's mechanical limit AND well above the mode's
        unshaped target."""
        rc = config.release
        gap = m.gap_m
        stretched = (
            gap is not None
            and gap >= rc.stretched_gap_m
            and gap >= reference_gap_m + rc.stretched_margin_m
        )
        if not stretched:
            self.stretched_since_t_s = None
        elif self.stretched_since_t_s is None:
            self.stretched_since_t_s = m.t_s
        since = self.stretched_since_t_s
        return since is not None and m.t_s - since >= rc.stretched_time_s


def release_refusal(
    length_m: float,
    speed_m_s: float,
    m: Measurements,
    mode: Mode,
    release: ReleaseSupervisor,
    length: LengthTracker,
    stall_latched: bool,
    latched_fault: str,
    config: ControllerConfig,
) -> str:
    """Why a release of ``length_m`` at ``speed_m_s`` cannot start now ('' when it can): not a
    release, one in progress, what the mode table says a release needs (a proven length
    included), a latched hardware fault a bare release may not re-arm, no encoder count, or
    past the maximum length."""
    bad = release_problem(length_m, speed_m_s)
    if bad:
        return bad
    if mode == Mode.RELEASE and release.run is not None:
        rem = release.remaining_m(m.ticks, length.metres_per_tick)
        left = rem if rem is not None else release.run.length_m
        return f"a release is already in progress ({left:.2f} m remaining)."
    st = config.staleness
    reason = refusal_reason(
        Mode.RELEASE,
        m.verdict,
        True,
        st.feeder_max_age_s,
        st.flex_max_age_s,
        st.vehicle_max_age_s,
        stall_latched=stall_latched,
        length_doubt=length.doubt_reason,
        latched_fault=latched_fault,
    )
    if reason:
        return reason
    if m.ticks is None:
        return "release needs the encoder count, and no feeder sample has been received."
    now, top = length.length_m, config.limits.max_length_m
    if now + length_m > top:
        return (
            f"release of {length_m:.2f} m refused: the deployed length would reach "
            f"{now + length_m:.2f} m, above the maximum {top:.2f} m."
        )
    return ""


def release_problem(length_m: object, speed_m_s: object) -> str:
    """Why a release of ``length_m`` at ``speed_m_s`` is not a release ('' when it is)."""
    if not isinstance(length_m, int | float) or not math.isfinite(length_m) or length_m <= 0.0:
        return f"release length must be a positive number of metres (got {length_m!r})."
    if not isinstance(speed_m_s, int | float) or not math.isfinite(speed_m_s) or speed_m_s <= 0.0:
        return f"release speed must be a positive number of m/s (got {speed_m_s!r})."
    return ""


def auto_release_speed_m_s(
    m: Measurements,
    target_line_speed_m_s: float,
    operator_max_m_s: float | None,
    config: ControllerConfig,
) -> float:
    """Auto-release speed: never slower than the line speed already targeted or than the ROV
    (plus a margin), else the release would not relieve a stretched V-system; at least
    ``release.speed_m_s``; bounded by the configured and operator line-speed limits."""
    rc = config.release
    speed = max(rc.speed_m_s, abs(target_line_speed_m_s) + rc.auto_speed_margin_m_s)
    if m.rov_speed_m_s is not None:
        speed = max(speed, abs(m.rov_speed_m_s) + rc.auto_speed_margin_m_s)
    top = config.limits.max_line_speed_m_s
    if operator_max_m_s is not None:
        top = min(top, operator_max_m_s)
    return min(speed, top)
