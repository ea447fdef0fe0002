"""One table that knows the feeder's modes: what each drives, what it needs, where it falls
back (Figure 14 and Section 4.2 for gap, length and release; Section 3.5 and 4.3 for the
comparison modes; docs/control.md, "The modes").

Every rule that depends on the mode reads :data:`MODES`: the tick's fail-safe and its outer
loop, the refusals of a mode command, the alarms, the auto-release, and the console's mode
list (served from the API). ArduPilot's AP_Winch keeps its modes in one switch; with eleven
modes a table says more.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from controller.commands import Mode

__all__ = ["MODES", "Drive", "GapTarget", "ModeSpec", "Need", "Outer", "spec"]


class Drive(enum.StrEnum):
    """What the mode does with the motor."""

    POWERED = "powered"  # the speed loop drives it (Figure 14)
    BRAKED = "braked"  # PWM 0, brake on: a fixed length
    FREE = "free"  # driver off, the wheel free to turn (the experiments' passive taut cable)


class Need(enum.StrEnum):
    """How a mode depends on one input."""

    NONE = "none"  # not used
    REQUIRED = "required"  # refused without it; the feeder holds when it goes stale
    FALLBACK = "fallback"  # used when fresh; without it the gap target is the fixed fallback


class GapTarget(enum.StrEnum):
    """Where the mode's target gap comes from (the reference the outer loop steers to)."""

    MODEL = "model"  # the steady-state model (Section 2.3) at the ROV's speed through the water
    MODEL_COMMAND = "model_command"  # the same model at the ROV's speed command (hybrid, 3.5)
    FIXED = "fixed"  # a fixed target (gap PD, Section 3.5: 0.8 m)


class Outer(enum.StrEnum):
    """The mode's outer loop (controller.modes): what turns the error into a line speed."""

    NONE = "none"
    GAP = "gap"  # P on the gap error (Figure 14), target shaped
    LENGTH = "length"  # P on the length error (Figure 14)
    RELEASE = "release"  # a given length at the release speed (Section 4.2)
    ROV_SPEED = "rov_speed"  # line speed = the ROV's speed command (3.5 c)
    GAP_PD = "gap_pd"  # PD on the gap to a fixed target (3.5 d)
    HYBRID = "hybrid"  # gated gap PD + P on the ROV's speed command (3.5 e)


@dataclass(frozen=True, slots=True)
class ModeSpec:
    """One mode: everything the tick and the edges need to know about it."""

    mode: Mode
    drive: Drive
    outer: Outer
    gap_target: GapTarget
    gap: Need  # the flex reading (the gap)
    vehicle: Need  # the vehicle's telemetry (the ROV's speed)
    length: Need  # a deployed length the core has proven (issue 20): refused while uncertain
    auto_release: bool  # a stretched V-system is released automatically (Section 4.2)
    operator: bool  # offered in the console's mode list (release is a command of its own)
    summary: str  # one line for the console and the API

    @property
    def powered(self) -> bool:
        return self.drive is Drive.POWERED

    @property
    def needs_feeder(self) -> bool:
        """Every mode that drives the motor needs fresh, plausible feeder feedback."""
        return self.drive is Drive.POWERED


def _spec(
    mode: Mode,
    drive: Drive,
    outer: Outer,
    summary: str,
    *,
    gap: Need = Need.NONE,
    vehicle: Need = Need.NONE,
    length: Need = Need.NONE,
    gap_target: GapTarget = GapTarget.MODEL,
    auto_release: bool = False,
    operator: bool = True,
) -> ModeSpec:
    return ModeSpec(
        mode, drive, outer, gap_target, gap, vehicle, length, auto_release, operator, summary
    )


_P, _B, _F = Drive.POWERED, Drive.BRAKED, Drive.FREE
_R, _FB = Need.REQUIRED, Need.FALLBACK

MODES: Mapping[Mode, ModeSpec] = MappingProxyType(
    {
        s.mode: s
        for s in (
            _spec(
                Mode.GAP,
                _P,
                Outer.GAP,
                "holds the gap at the model's target for the ROV's speed (normal mode)",
                gap=_R,
                vehicle=_FB,
                auto_release=True,
            ),
            _spec(
                Mode.LENGTH,
                _P,
                Outer.LENGTH,
                "pays out or hauls in to a deployed length",
                length=_R,
                auto_release=True,
            ),
            _spec(
                Mode.RELEASE,
                _P,
                Outer.RELEASE,
                "pays out a given length, then returns to the previous mode",
                length=_R,
                operator=False,
            ),
            _spec(Mode.HOLD, _B, Outer.NONE, "line speed zero, motor braked"),
            _spec(
                Mode.FIXED_NO_COMPLIANT,
                _B,
                Outer.NONE,
                "comparison (a): a fixed length, the plant without the V-system",
            ),
            _spec(Mode.PASSIVE, _B, Outer.NONE, "comparison (b): a fixed length, passive V"),
            _spec(
                Mode.ROV_SPEED,
                _P,
                Outer.ROV_SPEED,
                "comparison (c): the line follows the ROV's speed command",
                vehicle=_R,
            ),
            _spec(
                Mode.GAP_PD,
                _P,
                Outer.GAP_PD,
                "comparison (d): gap PD to a fixed target",
                gap=_R,
                gap_target=GapTarget.FIXED,
            ),
            _spec(
                Mode.HYBRID,
                _P,
                Outer.HYBRID,
                "comparison (e): gap PD plus the ROV's speed command",
                gap=_R,
                vehicle=_FB,
                gap_target=GapTarget.MODEL_COMMAND,
            ),
            _spec(
                Mode.PASSIVE_SLACK,
                _B,
                Outer.NONE,
                "experiments: ample cable deployed, feeder braked",
            ),
            _spec(Mode.PASSIVE_TAUT, _F, Outer.NONE, "experiments: feeder unpowered (free)"),
        )
    }
)


def spec(mode: Mode) -> ModeSpec:
    """The table's row for ``mode``."""
    return MODES[mode]
