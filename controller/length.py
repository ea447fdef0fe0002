"""The deployed length, from the encoder (Figure 14: ``length = length0 + (ticks - ticks0) 2 pi R
/ N``, "computed in the speed control loop such that it is accessible even when length control
is disabled"): :class:`LengthTracker` owns the count and decides what a count that no motor
could have reached means.
"""

from __future__ import annotations

from controller.config import ControllerConfig
from controller.feeder import LengthCounter
from controller.params import FeederParams
from controller.safety import encoder_travel_allowed_ticks

__all__ = ["LengthTracker"]


class LengthTracker:
    """The deployed length integrated from plausible encoder samples.

    A count further from the last counted one than the wheel could have turned since
    (:func:`~controller.safety.encoder_travel_allowed_ticks`: a board reset, a count that
    stayed jumped) re-bases the counter: the length from before the jump is kept.
    """

    __slots__ = ("_counter",)

    def __init__(self, initial_length_m: float, feeder: FeederParams) -> None:
        self._counter = LengthCounter(initial_length_m, feeder)

    @property
    def length_m(self) -> float:
        return self._counter.length_m

    @property
    def ticks(self) -> int | None:
        """The newest encoder count counted (None before the first sample)."""
        return self._counter.ticks

    @property
    def metres_per_tick(self) -> float:
        return self._counter.metres_per_tick

    def count(self, ticks: int, t_s: float, config: ControllerConfig) -> int | None:
        """Take a plausible sample's count. Returns the ticks the count moved by when it was
        re-based (a release in progress shifts its target by as much), else None."""
        c = self._counter
        last_ticks, last_t_s = c.ticks, c.t_s
        if last_ticks is not None and last_t_s is not None:
            allowed = encoder_travel_allowed_ticks(t_s - last_t_s, config.feeder, config.dt_s)
            if abs(ticks - last_ticks) > allowed:
                c.restart(ticks, t_s)
                return ticks - last_ticks
        c.update(ticks, t_s)
        return None

    def reconfigure(self, old: ControllerConfig, new: ControllerConfig) -> None:
        """A new configuration between ticks: a new wheel radius or tick count re-bases the
        count (the length is kept); before the first sample, a new initial length applies."""
        if new.feeder != old.feeder:
            if self._counter.ticks is None:
                self._counter = LengthCounter(self._counter.length_m, new.feeder)
            else:
                self._counter.rebase(new.feeder)
        if self._counter.ticks is None and new.initial_length_m != old.initial_length_m:
            self._counter = LengthCounter(new.initial_length_m, new.feeder)
