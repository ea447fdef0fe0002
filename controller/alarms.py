"""The alarms of one tick (docs/operator-guide.md, "Alarms"): :func:`active_alarms` is a pure
function of what the tick found (:class:`AlarmFacts`), each alarm one sentence that says what
the feeder does about it; :class:`AlarmLatch` stamps each with the time it became active and
keeps that time while it lasts.
"""

from __future__ import annotations

from dataclasses import dataclass

from controller.commands import Alarm, AlarmCode, Severity
from controller.config import ControllerConfig
from controller.drive import DragVerdict
from controller.faults import LatchedFault
from controller.length import LengthDoubt
from controller.measure import Measurements
from controller.mode_table import Need, Outer, spec
from controller.release import ReleaseWatch
from controller.safety import describe_age
from controller.targets import Targets
from controller.usv import UsvDecision, UsvState

__all__ = ["ActiveAlarm", "AlarmFacts", "AlarmLatch", "active_alarms"]

ActiveAlarm = tuple[AlarmCode, Severity, str]


@dataclass(frozen=True, slots=True)
class AlarmFacts:
    """What the alarms of one tick are made of: the phases' records and the owners' latches
    after this tick's commands."""

    m: Measurements
    targets: Targets
    watch: ReleaseWatch
    usv: UsvDecision
    drag: DragVerdict
    stall_latched: bool
    gap_override: bool  # the operator fixed gap mode's target (no ROV speed needed)
    latched: tuple[LatchedFault, ...] = ()  # hardware faults held until a person re-arms
    doubt: LengthDoubt | None = None  # why the length is not proven


def _grace_message(f: AlarmFacts, flex_why: str, config: ControllerConfig) -> str:
    """GAP_DEGRADED: what gap mode runs on instead of the gap, and for how long."""
    tc = config.tension
    m, tg = f.m, f.targets
    left = tg.grace.left_s if tg.grace is not None else 0.0
    rov = m.rov_speed_m_s if m.rov_speed_m_s is not None else 0.0
    tension = m.tension_n if m.tension_n is not None else 0.0
    if tg.extra_m_s > 0.0:
        guard = (
            f"plus {tg.extra_m_s:.2f} m/s more for a tension estimate of {tension:.2f} N "
            f"(stretched above {tc.stretched_n:.2f} N)"
        )
    else:
        guard = f"tension estimate {tension:.2f} N (stretched above {tc.stretched_n:.2f} N)"
    return (
        f"Gap mode without the gap ({flex_why}): the feeder follows the ROV's speed "
        f"({rov:+.2f} m/s), {guard}; it holds in {left:.2f} s unless the flex returns."
    )


def _feeder_alarms(f: AlarmFacts, config: ControllerConfig) -> list[ActiveAlarm]:
    st = config.staleness
    v = f.m.verdict
    out: list[ActiveAlarm] = []
    if not v.feeder_fresh:
        why = describe_age("feeder", v.feeder_age_s, st.feeder_max_age_s)
        out.append((AlarmCode.FEEDER_STALE, Severity.CRITICAL, f"Feeder held: {why}."))
    if v.feeder_problem is not None:
        out.append((AlarmCode.FEEDER_FAULT, Severity.CRITICAL, f"Feeder held: {v.feeder_problem}."))
    if v.feeder_implausible is not None:
        msg = (
            f"Feeder held: implausible feedback, the {v.feeder_implausible}; it is latched "
            f"until you re-select a mode."
        )
        out.append((AlarmCode.FEEDER_IMPLAUSIBLE, Severity.CRITICAL, msg))
    if f.stall_latched:
        sc = config.stall
        msg = (
            f"Motor off: PWM of at least {sc.pwm:.2f} was applied for {sc.time_s:.2f} s "
            f"without an encoder tick; send a mode command to clear."
        )
        out.append((AlarmCode.ENCODER_STALL, Severity.CRITICAL, msg))
    return out


def _gap_alarms(f: AlarmFacts, config: ControllerConfig) -> list[ActiveAlarm]:
    st = config.staleness
    m, tg = f.m, f.targets
    v, mode, gap = m.verdict, tg.mode, m.gap_m
    out: list[ActiveAlarm] = []
    if spec(mode).gap is Need.REQUIRED and gap is None:
        flex_why = (
            describe_age("flex", v.flex_age_s, st.flex_max_age_s)
            if not v.flex_fresh
            else f"the flex reading is invalid ({m.flex_reason or 'no gap'})"
        )
        grace = tg.grace
        if grace is not None and grace.active:
            out.append(
                (AlarmCode.GAP_DEGRADED, Severity.WARNING, _grace_message(f, flex_why, config))
            )
        else:
            # exactly as without a grace; with one, why it could not bridge the gap
            why_not = f"; no grace: {grace.why_not}" if grace is not None else ""
            code = AlarmCode.FLEX_STALE if not v.flex_fresh else AlarmCode.GAP_OUT_OF_RANGE
            msg = f"Feeder held ({mode.value} mode needs the gap): {flex_why}{why_not}."
            out.append((code, Severity.CRITICAL, msg))
    if v.flex_fresh and gap is not None and not m.flex_in_range:
        guard = (
            f" The tension estimate ({m.tension_n:.2f} N, above "
            f"{config.tension.stretched_n:.2f} N) says the V-system is stretched: the feeder "
            f"pays out {tg.extra_m_s:.2f} m/s more."
            if tg.extra_m_s > 0.0 and m.tension_n is not None
            else ""
        )
        msg = (
            "The flex signal is outside the calibrated range (trimmed); the gap shown "
            f"is the range's end.{guard}"
        )
        out.append((AlarmCode.GAP_OUT_OF_RANGE, Severity.WARNING, msg))
    return out


def _vehicle_alarms(f: AlarmFacts, config: ControllerConfig) -> list[ActiveAlarm]:
    st = config.staleness
    m, mode = f.m, f.targets.mode
    v, s = m.verdict, spec(mode)
    if s.vehicle is Need.REQUIRED and not v.vehicle_fresh:
        why = describe_age("vehicle telemetry", v.vehicle_age_s, st.vehicle_max_age_s)
        msg = f"Feeder held ({mode.value} mode needs the ROV speed): {why}."
        return [(AlarmCode.VEHICLE_STALE, Severity.CRITICAL, msg)]
    overridden = f.gap_override and s.outer is Outer.GAP
    if s.vehicle is Need.FALLBACK and m.rov_speed_m_s is None and not overridden:
        why = (
            describe_age("vehicle telemetry", v.vehicle_age_s, st.vehicle_max_age_s)
            if not v.vehicle_fresh
            else "the vehicle reports no speed"
        )
        msg = f"Gap target falls back to {config.gap.fallback_gap_m:.2f} m: {why}."
        return [(AlarmCode.VEHICLE_STALE, Severity.WARNING, msg)]
    return []


def _line_alarms(f: AlarmFacts, config: ControllerConfig) -> list[ActiveAlarm]:
    lim, rc = config.limits, config.release
    tg = f.targets
    out: list[ActiveAlarm] = []
    doubt = f.doubt
    travel = config.length.uncertain_travel_m
    if doubt is not None:
        msg = (
            f"Length not proven: {doubt.reason}. Length mode and releases are refused, and "
            f"the feeder moves at most {travel:.2f} m either way from {doubt.anchor_m:.2f} m, "
            f"until you confirm the length or re-reference it at a mark on the tether."
        )
        out.append((AlarmCode.LENGTH_UNCERTAIN, Severity.WARNING, msg))
    if tg.limits.at_max:
        msg = f"Deployed length at the maximum {lim.max_length_m:.2f} m: no further payout."
        if doubt is not None and doubt.anchor_m + travel < lim.max_length_m:
            msg = (
                f"Deployed length {travel:.2f} m above {doubt.anchor_m:.2f} m, as far as an "
                f"unproven length may go: no further payout until the length is proven."
            )
        out.append((AlarmCode.LENGTH_MAX, Severity.WARNING, msg))
    if tg.limits.at_min:
        msg = f"Deployed length at the minimum {lim.min_length_m:.2f} m: no further haul-in."
        if doubt is not None and doubt.anchor_m - travel > lim.min_length_m:
            msg = (
                f"Deployed length {travel:.2f} m below {doubt.anchor_m:.2f} m, as far as an "
                f"unproven length may go: no further haul-in until the length is proven."
            )
        out.append((AlarmCode.LENGTH_MIN, Severity.WARNING, msg))
    if f.watch.stretched_long:
        msg = (
            f"V-system stretched (gap >= {rc.stretched_gap_m:.2f} m) for "
            f"{rc.stretched_time_s:.0f} s or more{f.watch.auto_refused}."
        )
        out.append((AlarmCode.STRETCHED, Severity.WARNING, msg))
    if f.usv.state == UsvState.HELD:
        out.append((AlarmCode.USV_HELD, Severity.WARNING, f"USV holds position: {f.usv.reason}."))
    d = f.drag
    if d.yielding:
        msg = (
            f"The ROV is dragging the line out at up to {d.speed_m_s:.2f} m/s, faster than "
            f"the feeder's {d.target_m_s:.2f} m/s target: the feeder free-wheels "
            f"instead of hauling against it, and resumes once the line slows."
        )
        out.append((AlarmCode.LINE_DRAGGED, Severity.CRITICAL, msg))
    return out


def _latched_alarms(f: AlarmFacts, live: list[ActiveAlarm]) -> list[ActiveAlarm]:
    """A latched hardware fault whose live alarm has gone (or never had one): what happened
    and what re-arms."""
    now = {code for code, _, _ in live}
    return [
        (
            fault.code,
            Severity.CRITICAL,
            f"{fault.message}; the feeder holds until you re-select a mode (re-arm).",
        )
        for fault in f.latched
        if fault.code not in now
    ]


def active_alarms(f: AlarmFacts, config: ControllerConfig) -> list[ActiveAlarm]:
    """Every alarm this tick's facts raise, in a fixed order: the feeder, the latched hardware
    faults, the gap, the vehicle, the line (the length's proof and limits, stretched, the USV,
    a drag)."""
    feeder = _feeder_alarms(f, config)
    return [
        *feeder,
        *_latched_alarms(f, feeder),
        *_gap_alarms(f, config),
        *_vehicle_alarms(f, config),
        *_line_alarms(f, config),
    ]


class AlarmLatch:
    """Each active alarm with the time it became active (kept while it lasts)."""

    __slots__ = ("_since",)

    def __init__(self) -> None:
        self._since: dict[AlarmCode, float] = {}

    def stamp(self, active: list[ActiveAlarm], t_s: float) -> tuple[Alarm, ...]:
        codes = {code for code, _, _ in active}
        for code in list(self._since):
            if code not in codes:
                del self._since[code]
        return tuple(
            Alarm(code, sev, msg, self._since.setdefault(code, t_s)) for code, sev, msg in active
        )
