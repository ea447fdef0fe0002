"""The deployed length, from the encoder (Figure 14: ``length = length0 + (ticks - ticks0) 2 pi R
/ N``, "computed in the speed control loop such that it is accessible even when length control
is disabled"), and whether it is proven (issue 20; docs/control.md "A length that survives
restarts").

:class:`LengthTracker` owns the count. It believes a count only while the count can be true:
a board restart (its boot counter moved on, or its own clock went back), a count further from
the last one than the wheel could have turned, or a host restart (the length carried over from
the last run) keep the length it had and mark it *uncertain* (:class:`LengthDoubt`: why, since
when, what was carried over) until a person confirms it or re-references it at a mark on the
tether. Nothing re-bases the count silently.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controller.config import ControllerConfig
from controller.feeder import LengthCounter, LengthLimitVerdict, length_limit_verdict
from controller.params import FeederParams
from controller.safety import encoder_travel_allowed_ticks

__all__ = [
    "CarriedLength",
    "LengthDoubt",
    "LengthTracker",
    "reference_problem",
    "reference_refusal",
]


@dataclass(frozen=True, slots=True)
class CarriedLength:
    """A length the core did not count itself (the last run's, persisted by the runtime): where
    the count starts, and why it is not proven."""

    length_m: float
    reason: str  # one sentence: what was carried over from when


@dataclass(frozen=True, slots=True)
class LengthDoubt:
    """Why the length is not proven, since when, and the length it had then (the anchor of
    the travel allowed meanwhile, ``length.uncertain_travel_m``)."""

    reason: str
    since_t_s: float
    anchor_m: float


def reference_refusal(
    length_m: object, steering_on_length: bool, mode: str, feeder: FeederParams
) -> str:
    """Why a reference (``length_m``; None: confirm the length shown) is refused now ('' when it
    is not): never while the feeder steers on the length, never beyond the tether."""
    if steering_on_length:
        return (
            f"the length cannot be referenced in {mode} mode, which steers on it: hold the "
            f"feeder first."
        )
    return "" if length_m is None else reference_problem(length_m, feeder)


def reference_problem(length_m: object, feeder: FeederParams) -> str:
    """Why ``length_m`` cannot be the deployed length ('' when it can): a finite number of
    metres between 0 and the tether on the feeder."""
    if isinstance(length_m, bool) or not isinstance(length_m, int | float):
        return f"a reference length must be a number of metres (got {length_m!r})."
    if not math.isfinite(length_m) or not 0.0 <= length_m <= feeder.tether_length_m:
        return (
            f"a reference length must be within the tether on the feeder, 0 .. "
            f"{feeder.tether_length_m:.2f} m (got {length_m!r})."
        )
    return ""


class LengthTracker:
    """The deployed length integrated from plausible encoder samples, and its doubt."""

    __slots__ = ("_counter", "_pending", "doubt")

    def __init__(
        self, initial_length_m: float, feeder: FeederParams, carried: CarriedLength | None = None
    ) -> None:
        start = carried.length_m if carried is not None else initial_length_m
        self._counter = LengthCounter(start, feeder)
        self.doubt: LengthDoubt | None = None
        # a carried length is doubted from the first tick (its time stamp is not known yet)
        self._pending = carried.reason if carried is not None else None

    @property
    def length_m(self) -> float:
        return self._counter.length_m

    @property
    def ticks(self) -> int | None:
        """The newest encoder count counted (None before the first sample)."""
        return self._counter.ticks

    @property
    def t_s(self) -> float | None:
        """Time stamp of the sample that gave :attr:`ticks`."""
        return self._counter.t_s

    @property
    def metres_per_tick(self) -> float:
        return self._counter.metres_per_tick

    @property
    def doubt_reason(self) -> str:
        """Why the length is not proven ('' when it is)."""
        if self._pending is not None:
            return self._pending
        return self.doubt.reason if self.doubt is not None else ""

    @property
    def certain(self) -> bool:
        return self.doubt is None and self._pending is None

    def begin(self, t_s: float) -> None:
        """Called at every tick: a carried length becomes a doubt stamped with the first tick."""
        if self._pending is not None:
            self._doubt(self._pending, t_s)
            self._pending = None

    def _doubt(self, reason: str, t_s: float) -> None:
        if self.doubt is None:  # the first reason and its anchor stand until confirmed
            self.doubt = LengthDoubt(reason, t_s, self.length_m)

    def count(
        self, ticks: int, t_s: float, config: ControllerConfig, broken: bool = False
    ) -> str | None:
        """Take a plausible sample's count. A count no motor could have reached from the last
        counted one re-bases the count (the length is kept) and is doubted; returns why, else
        None. ``broken``: the count jumped in a sample since the last counted one, and the
        feeder has been held since (a latched fault brakes it at once), so the wheel can have
        turned one period's worth at most, however long ago that sample was."""
        c = self._counter
        last_ticks, last_t_s = c.ticks, c.t_s
        if last_ticks is not None and last_t_s is not None:
            dt = config.dt_s if broken else t_s - last_t_s
            allowed = encoder_travel_allowed_ticks(dt, config.feeder, config.dt_s)
            jump = ticks - last_ticks
            if abs(jump) > allowed:
                c.restart(ticks, t_s)
                why = (
                    f"the encoder count jumped by {jump} ticks ({jump * c.metres_per_tick:+.2f} m) "
                    f"in {max(dt, 0.0):.2f} s, more than the wheel can turn "
                    f"(at most {math.floor(allowed)} ticks): {self.length_m:.2f} m kept"
                )
                self._doubt(why, t_s)
                return why
        c.update(ticks, t_s)
        return None

    def restarted(self, ticks: int, t_s: float, why: str) -> None:
        """The board restarted (its count starts again): count from this sample on, keep the
        length, doubt it (the cable may have moved while the board was away)."""
        self._counter.restart(ticks, t_s)
        self._doubt(f"{why}: {self.length_m:.2f} m carried over", t_s)

    def confirm(self) -> None:
        """A person says the length shown is the deployed length."""
        self.doubt = None
        self._pending = None

    def reference(self, length_m: float) -> None:
        """A person read the deployed length at a mark on the tether: count from here."""
        self._counter.set_length(length_m)
        self.confirm()

    def limit_verdict(self, config: ControllerConfig) -> LengthLimitVerdict:
        """The caps the length limits put on the line speed; on an unproven length the limits
        are drawn in to the travel allowed since the doubt began."""
        lim = config.limits
        lo, hi = lim.min_length_m, lim.max_length_m
        travel = self.travel_bounds_m(config)
        if travel is not None:
            lo, hi = max(lo, travel[0]), min(hi, travel[1])
        return length_limit_verdict(
            self.length_m,
            lo,
            hi,
            lim.max_line_accel_m_s2,
            config.gains.approach_kp_1_s,
            self.metres_per_tick,
        )

    def travel_bounds_m(self, config: ControllerConfig) -> tuple[float, float] | None:
        """While uncertain: the lengths the line may move between (``length.uncertain_travel_m``
        either way from where the doubt began); None when the length is proven."""
        d = self.doubt
        if d is None:
            return None
        b = config.length.uncertain_travel_m
        return d.anchor_m - b, d.anchor_m + b

    def reconfigure(self, old: ControllerConfig, new: ControllerConfig) -> None:
        """A new configuration between ticks: a new wheel radius or tick count re-bases the
        count (the length is kept); before the first sample, a new initial length applies
        (unless the length was carried over from the last run)."""
        if new.feeder != old.feeder:
            if self._counter.ticks is None:
                self._counter = LengthCounter(self._counter.length_m, new.feeder)
            else:
                self._counter.rebase(new.feeder)
        carried = self._pending is not None or self.doubt is not None
        first = self._counter.ticks is None
        if first and not carried and new.initial_length_m != old.initial_length_m:
            self._counter = LengthCounter(new.initial_length_m, new.feeder)
