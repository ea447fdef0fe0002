"""Hardware faults latch (issue 20; IEC 60204-1: after a stop for a fault, a machine does not
restart by itself). :class:`FaultLatch` keeps every hardware fault the tick found (the board's
fault bits, implausible feedback, the feedback lost while powered, a board restart, a motion
mismatch) until a person re-arms by selecting a mode; while it holds one, the feeder holds
(controller.step switches a powered mode to hold when a fault is latched). A transient stale
flex or vehicle input is not a hardware fault: it still resumes by itself.
"""

from __future__ import annotations

from dataclasses import dataclass

from controller.commands import AlarmCode
from controller.config import ControllerConfig
from controller.safety import InputVerdict, describe_age

__all__ = ["FaultLatch", "LatchedFault", "hardware_faults"]


@dataclass(frozen=True, slots=True)
class LatchedFault:
    code: AlarmCode
    message: str  # what happened, one sentence without the re-arm instruction
    since_t_s: float


class FaultLatch:
    """The latched hardware faults, the first of each code with its time."""

    __slots__ = ("_faults",)

    def __init__(self) -> None:
        self._faults: dict[AlarmCode, LatchedFault] = {}

    def record(self, code: AlarmCode, message: str, t_s: float) -> bool:
        """Latch a fault; True when it is new (not latched already)."""
        if code in self._faults:
            return False
        self._faults[code] = LatchedFault(code, message, t_s)
        return True

    @property
    def faults(self) -> tuple[LatchedFault, ...]:
        return tuple(self._faults.values())

    def __bool__(self) -> bool:
        return bool(self._faults)

    def rearm(self) -> None:
        """A person re-selected a mode: what was latched is released (the mode command itself
        is still refused while a cause is present: controller.safety.refusal_reason)."""
        self._faults.clear()


def _sentence(text: str) -> str:
    return text[:1].upper() + text[1:]


def hardware_faults(
    verdict: InputVerdict,
    restarted: str,
    jumped: str,
    motion: str,
    powered: bool,
    feeder_seen: bool,
    loop_gap_s: float,
    config: ControllerConfig,
) -> list[tuple[AlarmCode, str]]:
    """The hardware faults one tick shows: a board restart, an encoder jump and implausible
    feedback in any mode; the board's fault bits, the feedback lost, a motion mismatch and a
    tick that came longer after the last than the feeder's age limit (the host stalled) while a
    powered mode runs (in hold the board waits for commands with its watchdog bit set, and
    before the first sample nothing was lost)."""
    out: list[tuple[AlarmCode, str]] = []
    if restarted:
        out.append((AlarmCode.BOARD_RESTARTED, _sentence(restarted)))
    if jumped:
        out.append((AlarmCode.FEEDER_IMPLAUSIBLE, f"Implausible feedback: {jumped}"))
    if verdict.feeder_implausible is not None:
        msg = f"Implausible feedback: the {verdict.feeder_implausible}"
        out.append((AlarmCode.FEEDER_IMPLAUSIBLE, msg))
    if not powered:
        return out
    if verdict.feeder_problem is not None:
        out.append((AlarmCode.FEEDER_FAULT, _sentence(verdict.feeder_problem)))
    if feeder_seen and not verdict.feeder_fresh:
        st = config.staleness
        why = describe_age("feeder", verdict.feeder_age_s, st.feeder_max_age_s)
        out.append((AlarmCode.FEEDER_STALE, f"Feeder feedback lost while powered: {why}"))
    if motion:
        out.append((AlarmCode.MOTION_MISMATCH, f"Motion not as driven: {motion}"))
    watchdog = config.feeder.watchdog_s
    if loop_gap_s > watchdog:  # the host hung: the board's watchdog stopped the motor
        msg = (
            f"The control loop did not run for {loop_gap_s:.2f} s, longer than the feeder "
            f"board's {watchdog:.2f} s watchdog: nothing supervised the feeder and the board "
            f"stopped the motor"
        )
        out.append((AlarmCode.LOOP_STALLED, msg))
    return out
