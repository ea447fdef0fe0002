"""The mission document: a validated list of steps (pydantic), its JSON schema and its errors.

A mission is JSON (``{"name": ..., "steps": [{"action": "set_mode", ...}, ...]}``). Each step
has an ``action`` (the discriminator) and its own fields; unknown fields are refused, every
number must be finite. Times are seconds on the runtime's clock (simulation time in the sim),
so a mission runs identically in real time and in lock-step.

Actions: ``set_mode``, ``set_targets``, ``wait`` (a duration, or ``until`` a condition on
``gap_m`` / ``length_m`` / ``depth_m`` with a ``timeout_s``), ``release`` (pay out a cable
length, by default waiting until it is paid out), ``hold``; simulation only: ``drive_rov``,
``start_trajectory`` (a paper trajectory, by default waiting until it ends), ``set_current``.

:func:`parse_mission` raises :class:`MissionInvalid` whose messages name the step index, the
action and the field, e.g. ``steps[2] (wait).timeout_s: Field required``.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from app.wire import (
    GapOverrideM,
    LineSpeedLimitM_S,
    ReleaseLengthM,
    ReleaseSpeedM_S,
    SimCurrentM_S,
    SimDepthM,
    SimSpeedM_S,
    TargetLengthM,
    Thrust,
)
from controller.commands import Mode
from controller.config import ReleaseConfig

MAX_STEPS = 1000
MAX_WAIT_S = 24 * 3600.0
TRAJECTORY_NAMES = ("complex", "linear", "s_curve")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


Seconds = Annotated[float, Field(gt=0.0, le=MAX_WAIT_S, description="seconds")]


# The steps that command the feeder take the bounds of the REST bodies (app/wire.py), which
# are the bounds declared on the controller's configuration.


class SetModeStep(_Strict):
    """Switch the feeder mode (controller.commands.Mode); LENGTH may carry its target. Never
    RELEASE: only a ``release`` step starts a release (as REST's PUT /mode refuses it)."""

    action: Literal["set_mode"]
    mode: Mode
    target_length_m: TargetLengthM | None = None

    @model_validator(mode="after")
    def _release_via_its_step(self) -> SetModeStep:
        if self.mode is Mode.RELEASE:
            raise ValueError("mode: use a release step for a cable release")
        if self.target_length_m is not None and self.mode is not Mode.LENGTH:
            raise ValueError("target_length_m: only with mode 'length'")
        return self


class SetTargetsStep(_Strict):
    """Targets and limits (any subset)."""

    action: Literal["set_targets"]
    gap_override_m: GapOverrideM | None = None
    clear_gap_override: bool = False
    target_length_m: TargetLengthM | None = None
    max_line_speed_m_s: LineSpeedLimitM_S | None = None

    @model_validator(mode="after")
    def _something(self) -> SetTargetsStep:
        if (
            self.gap_override_m is None
            and not self.clear_gap_override
            and self.target_length_m is None
            and self.max_line_speed_m_s is None
        ):
            raise ValueError("set at least one of gap_override_m, clear_gap_override, "
                             "target_length_m, max_line_speed_m_s")  # fmt: skip
        if self.gap_override_m is not None and self.clear_gap_override:
            raise ValueError("gap_override_m and clear_gap_override exclude each other")
        return self


class Condition(_Strict):
    """``signal`` within [above, below] (either bound optional) for ``hold_s`` seconds.
    An unknown value (no flex sample: gap None; no depth) never satisfies it."""

    signal: Literal["gap_m", "length_m", "depth_m"]
    above: float | None = None
    below: float | None = None
    hold_s: float = Field(default=0.0, ge=0.0, le=3600.0)

    @model_validator(mode="after")
    def _bounds(self) -> Condition:
        if self.above is None and self.below is None:
            raise ValueError("give 'above', 'below' or both")
        if self.above is not None and self.below is not None and self.below < self.above:
            raise ValueError(f"below ({self.below}) must be >= above ({self.above})")
        return self

    def holds(self, value: float | None) -> bool:
        if value is None or not math.isfinite(value):
            return False
        if self.above is not None and value < self.above:
            return False
        return not (self.below is not None and value > self.below)

    def describe(self) -> str:
        parts = []
        if self.above is not None:
            parts.append(f"{self.signal} >= {self.above:g}")
        if self.below is not None:
            parts.append(f"{self.signal} <= {self.below:g}")
        text = " and ".join(parts)
        return f"{text} for {self.hold_s:g} s" if self.hold_s > 0 else text


class WaitStep(_Strict):
    """Wait ``duration_s``, or ``until`` a condition holds (failing after ``timeout_s``)."""

    action: Literal["wait"]
    duration_s: Seconds | None = None
    until: Condition | None = None
    timeout_s: Seconds | None = None

    @model_validator(mode="after")
    def _one(self) -> WaitStep:
        if (self.duration_s is None) == (self.until is None):
            raise ValueError("give exactly one of duration_s or until")
        if self.until is not None and self.timeout_s is None:
            raise ValueError("timeout_s: required with until")
        if self.duration_s is not None and self.timeout_s is not None:
            raise ValueError("timeout_s: only with until")
        return self


class ReleaseStep(_Strict):
    """Pay out ``length_m`` at ``speed_m_s`` (RELEASE mode), then the previous mode resumes."""

    action: Literal["release"]
    length_m: ReleaseLengthM
    speed_m_s: ReleaseSpeedM_S = ReleaseConfig().speed_m_s
    wait: bool = Field(default=True, description="wait until the length is paid out")
    timeout_s: Seconds | None = Field(default=None, description="default: 3 x length / speed + 5 s")

    def effective_timeout_s(self) -> float:
        if self.timeout_s is not None:
            return self.timeout_s
        return 3.0 * self.length_m / self.speed_m_s + 5.0


class HoldStep(_Strict):
    """Feeder to HOLD (line speed zero, motor braked)."""

    action: Literal["hold"]


class RovSetpointIn(_Strict):
    """The bounds of REST's SetpointIn (the heading in degrees: +-360 is its +-2 pi rad)."""

    surge_speed_m_s: SimSpeedM_S
    depth_m: SimDepthM
    yaw_deg: float = Field(default=0.0, ge=-360.0, le=360.0)
    sway_speed_m_s: SimSpeedM_S = 0.0


class RovThrustIn(_Strict):
    """The bounds of REST's ThrustIn."""

    surge: Thrust
    yaw: Thrust = 0.0
    sway: Thrust = 0.0
    depth_m: SimDepthM | None = None


class DriveRovStep(_Strict):
    """Simulation only: a speed set-point (Section 3.5) or an open-loop thrust (Section 4.3);
    replaces a running trajectory."""

    action: Literal["drive_rov"]
    setpoint: RovSetpointIn | None = None
    thrust: RovThrustIn | None = None

    @model_validator(mode="after")
    def _one(self) -> DriveRovStep:
        if (self.setpoint is None) == (self.thrust is None):
            raise ValueError("give exactly one of setpoint or thrust")
        return self


class StartTrajectoryStep(_Strict):
    """Simulation only: start a paper trajectory (controller.trajectories)."""

    action: Literal["start_trajectory"]
    name: Literal["complex", "linear", "s_curve"]
    wait: bool = Field(default=True, description="wait until the trajectory's duration ends")


class SetCurrentStep(_Strict):
    """Simulation only: uniform water current, m/s in the plant frame."""

    action: Literal["set_current"]
    current_m_s: tuple[SimCurrentM_S, SimCurrentM_S, SimCurrentM_S]


Step = Annotated[
    SetModeStep
    | SetTargetsStep
    | WaitStep
    | ReleaseStep
    | HoldStep
    | DriveRovStep
    | StartTrajectoryStep
    | SetCurrentStep,
    Field(discriminator="action"),
]
SIM_ONLY_ACTIONS = frozenset({"drive_rov", "start_trajectory", "set_current"})


class Mission(_Strict):
    """A scripted mission: steps run one after the other."""

    schema_version: Literal[1] = 1
    name: str = Field(min_length=1, max_length=100)
    description: str = Field(default="", max_length=2000)
    steps: list[Step] = Field(min_length=1, max_length=MAX_STEPS)
    hold_at_end: bool = Field(default=True, description="feeder to HOLD when the mission ends")

    @property
    def sim_only(self) -> bool:
        return any(s.action in SIM_ONLY_ACTIONS for s in self.steps)


class MissionInvalid(ValueError):  # noqa: N818 - the name is the contract
    """A mission failed validation; ``errors`` are one line each, naming step and field."""

    def __init__(self, errors: list[str]) -> None:
        super().__init__("; ".join(errors))
        self.errors = errors


def _loc(loc: tuple[int | str, ...], steps: Any) -> str:
    """('steps', 2, 'wait', 'until', 'above') -> 'steps[2] (wait).until.above'."""
    out = ""
    i = 0
    parts = list(loc)
    while i < len(parts):
        p = parts[i]
        if p == "steps" and i + 1 < len(parts) and isinstance(parts[i + 1], int):
            idx = int(parts[i + 1])
            out += f"steps[{idx}]"
            action = None
            if i + 2 < len(parts) and isinstance(parts[i + 2], str):
                action = parts[i + 2]
                i += 1
            elif isinstance(steps, list) and idx < len(steps) and isinstance(steps[idx], dict):
                action = steps[idx].get("action")
            if action:
                out += f" ({action})"
            i += 2
            continue
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += ("." if out else "") + str(p)
        i += 1
    return out or "mission"


_FIELD_MSG = re.compile(r"^([a-z_]+): (.+)$")
ACTIONS = (
    "set_mode",
    "set_targets",
    "wait",
    "release",
    "hold",
    "drive_rov",
    "start_trajectory",
    "set_current",
)


def format_errors(exc: ValidationError, data: Any) -> list[str]:
    steps = data.get("steps") if isinstance(data, dict) else None
    lines = []
    for err in exc.errors():
        where = _loc(tuple(err["loc"]), steps)
        msg = str(err["msg"])
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, ") :]
        if err["type"] == "union_tag_invalid":
            bad = err.get("input", {}).get("action") if isinstance(err.get("input"), dict) else None
            where = where.split(" (")[0] + ".action"
            msg = f"unknown action {bad!r}; expected one of {', '.join(ACTIONS)}"
        elif err["type"] == "union_tag_not_found":
            where += ".action"
            msg = f"Field required (one of {', '.join(ACTIONS)})"
        m = _FIELD_MSG.match(msg)
        if m:  # a model-level check that names its field: "timeout_s: required with until"
            where, msg = f"{where}.{m.group(1)}", m.group(2)
        lines.append(f"{where}: {msg}")
    return lines


def parse_mission(data: Any) -> Mission:
    """Validate a decoded JSON document; :class:`MissionInvalid` names step and field."""
    try:
        return Mission.model_validate(data)
    except ValidationError as exc:
        raise MissionInvalid(format_errors(exc, data)) from None


def load_mission(path: Path | str) -> Mission:
    """Read and validate a mission file (JSON)."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise MissionInvalid([f"{p.name}: not JSON (line {exc.lineno}: {exc.msg})"]) from None
    return parse_mission(data)


def mission_schema() -> dict[str, Any]:
    """The published JSON schema of a mission document."""
    schema = Mission.model_json_schema()
    schema["title"] = "tetherctl mission"
    return schema
