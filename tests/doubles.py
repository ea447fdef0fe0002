"""Test doubles shared by the test packages: a gap sensor whose reading the test sets.

``SettableGap`` implements ``controller.step.GapSensor`` and answers every flex sample with a
``GapReadingStub`` (``controller.step.GapReading``, shaped like
``controller.sensing.FlexReading``). Set ``gap_m``, ``valid`` or ``in_range`` between ticks, or
give ``source`` to read the gap from the test's world on every sample.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from controller.signals import FlexSample


@dataclass(frozen=True, slots=True)
class GapReadingStub:
    """A flex reading with only what the tick reads."""

    gap_m: float | None
    valid: bool = True
    in_range: bool = True
    reason: str = ""
    signal_ohm: float | None = None


class SettableGap:
    """Gap sensor at the true edge: the reading is the gap the test set.

    Invalid readings (``valid`` False, or ``source`` giving None) carry ``invalid_reason``.
    """

    def __init__(
        self,
        gap_m: float | None = 0.7,
        valid: bool = True,
        *,
        source: Callable[[], float | None] | None = None,
        invalid_reason: str = "sensor open circuit",
    ) -> None:
        self.gap_m = gap_m
        self.valid = valid
        self.in_range = True
        self.source = source
        self.invalid_reason = invalid_reason

    def update(self, sample: FlexSample) -> GapReadingStub:
        del sample
        if self.source is not None:
            gap = self.source()
            valid = gap is not None
        else:
            gap, valid = self.gap_m, self.valid
        return GapReadingStub(gap, valid, self.in_range, "" if valid else self.invalid_reason)
