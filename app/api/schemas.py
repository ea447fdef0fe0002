"""Wire schemas of the console API (pydantic, at the edge only) and the snapshot -> JSON mapping.

Bodies forbid unknown fields and non-finite numbers; every number is bounded. The static bounds
(422) are the bounded field types of app/wire.py, shared with the mission steps: the ones
declared on the controller's configuration, never a second copy of a number; limits that
depend on the state or the configuration in force (maximum deployed length, the configured
line-speed limit, a stale sensor) are the core's to refuse (409 with its reason).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, SupportsFloat, TypedDict

from pydantic import BaseModel, ConfigDict, Field, model_validator

from app.jsonable import to_jsonable
from app.runtime.api import RuntimeSnapshot
from app.wire import (
    GapOverrideM,
    LineSpeedLimitM_S,
    ReferenceLengthM,
    ReleaseLengthM,
    ReleaseSpeedM_S,
    SimCurrentM_S,
    SimDepthM,
    SimSpeedM_S,
    TargetLengthM,
    Thrust,
    bounded,
)
from controller.commands import ControllerStatus, Mode
from controller.mode_table import Drive, GapTarget, Need, Outer


class _In(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


# ---------------------------------------------------------------- inputs


class ModeIn(_In):
    mode: Mode = Field(description="Feeder mode (gap, length, hold or a comparison mode).")
    target_length_m: TargetLengthM | None = Field(None, description="Target of `length` mode, m.")

    @model_validator(mode="after")
    def _release_via_endpoint(self) -> ModeIn:
        if self.mode is Mode.RELEASE:
            raise ValueError("mode: use POST /api/v1/release for a cable release")
        if self.target_length_m is not None and self.mode is not Mode.LENGTH:
            raise ValueError("target_length_m: only with mode 'length'")
        return self


class TargetsIn(_In):
    gap_override_m: GapOverrideM | None = None
    clear_gap_override: bool = Field(False, description="Return to the model's gap target.")
    target_length_m: TargetLengthM | None = None
    max_line_speed_m_s: LineSpeedLimitM_S | None = None

    @model_validator(mode="after")
    def _something(self) -> TargetsIn:
        if (
            self.gap_override_m is None
            and not self.clear_gap_override
            and self.target_length_m is None
            and self.max_line_speed_m_s is None
        ):
            raise ValueError("body: give at least one target")
        if self.gap_override_m is not None and self.clear_gap_override:
            raise ValueError("gap_override_m: cannot set and clear the override at once")
        return self


class ReleaseIn(_In):
    length_m: ReleaseLengthM
    speed_m_s: ReleaseSpeedM_S


class LengthReferenceIn(_In):
    """Prove the deployed length (issue 20): confirm the one shown, or give the one read at a
    mark on the tether."""

    length_m: ReferenceLengthM | None = None
    confirm: bool = Field(False, description="Confirm the deployed length the console shows.")

    @model_validator(mode="after")
    def _one(self) -> LengthReferenceIn:
        if (self.length_m is None) == (not self.confirm):
            raise ValueError("body: give either length_m or confirm: true")
        return self


class UsvFollowIn(_In):
    enabled: bool = Field(
        description="usv_follow on (the USV carrying the feeder follows the ROV in a band) or "
        "off (the USV holds where it is)."
    )


class SetpointIn(_In):
    kind: Literal["setpoint"]
    surge_speed_m_s: SimSpeedM_S = Field(description="Forward speed set-point, m/s.")
    depth_m: SimDepthM
    yaw_rad: Annotated[float, bounded(-2 * math.pi, 2 * math.pi, "Heading set-point, rad.")]
    sway_speed_m_s: SimSpeedM_S = Field(description="Lateral speed set-point, m/s.")


class ThrustIn(_In):
    kind: Literal["thrust"]
    surge: Thrust = Field(description="Forward thrust, fraction of full.")
    yaw: Thrust = Field(description="Yaw thrust, fraction of full.")
    sway: Thrust = Field(description="Lateral thrust, fraction of full.")
    depth_m: SimDepthM | None = Field(None, description="Held depth, m (None: free).")


class TrajectoryIn(_In):
    kind: Literal["trajectory"]
    name: str = Field(
        min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_\-]+$", description="Paper trajectory."
    )


SimRovIn = Annotated[SetpointIn | ThrustIn | TrajectoryIn, Field(discriminator="kind")]


class SimCurrentIn(_In):
    current_m_s: tuple[SimCurrentM_S, SimCurrentM_S, SimCurrentM_S] = Field(
        description="Uniform water current (x east, y north, z up), m/s."
    )


class LeaseIn(_In):
    force: bool = Field(False, description="Take the lease from its current holder.")


# ---------------------------------------------------------------- outputs


class AlarmOut(BaseModel):
    code: str
    severity: str
    message: str
    since_t_s: float | None
    acknowledged_by: str | None = Field(None, description="Who acknowledged it (None: nobody).")


class AlarmAckIn(_In):
    code: str = Field(min_length=1, max_length=40, pattern=r"^[a-z_]+$", description="Alarm code.")
    since_t_s: float = Field(allow_inf_nan=False, description="`since_t_s` of the alarm.")


class AgesOut(BaseModel):
    flex_s: float | None = Field(description="Age of the newest flex sample, s.")
    feeder_s: float | None = Field(description="Age of the newest feeder sample, s.")
    vehicle_s: float | None = Field(description="Age of the newest vehicle telemetry, s.")


class LoopOut(BaseModel):
    loop_hz: float
    ticks: int
    overruns: int
    period_jitter_p50_ms: float | None
    period_jitter_p99_ms: float | None
    period_jitter_max_ms: float | None
    tick_compute_p50_ms: float | None
    tick_compute_p99_ms: float | None
    tick_compute_max_ms: float | None


class LinkOut(BaseModel):
    state: str
    detail: str
    frames_ok: int
    frames_bad: int
    reconnects: int


class SimOut(BaseModel):
    trajectory: str | None
    trajectory_t_s: float | None
    trajectory_duration_s: float | None
    rov_command: dict[str, object] | None
    current_m_s: tuple[float | None, float | None, float | None]


class PlanOut(BaseModel):
    rov_north_m: float | None
    rov_east_m: float | None
    usv_north_m: float | None
    usv_east_m: float | None


class StateOut(BaseModel):
    seq: int
    t_s: float
    wall_time_s: float
    plant_kind: Literal["sim", "hardware"]
    mode: str
    previous_mode: str | None
    failsafe: bool
    gap_m: float | None
    target_gap_m: float | None
    length_m: float | None
    target_length_m: float | None
    feeder_speed_m_s: float | None = Field(description="Measured line speed, payout positive.")
    target_line_speed_m_s: float | None
    pwm_command: float | None
    rov_speed_m_s: float | None
    rov_speed_source: str
    depth_m: float | None
    flex_counts: int | None = Field(description="Raw flex sensor ADC counts.")
    flex_signal: float | None
    release_remaining_m: float | None
    length_certain: bool = Field(
        True,
        description="The deployed length is proven (False after a board or host restart or an "
        "encoder jump: confirm it or re-reference it, POST /api/v1/length/reference).",
    )
    rearm_required: bool = Field(
        False,
        description="A hardware fault is latched: the feeder holds until a mode is selected.",
    )
    feeder_state: Literal["powered", "braked", "free-wheel", "unknown"] = Field(
        "unknown", description="What the feeder does now: driven, braked, or unpowered."
    )
    usv_state: Literal["none", "off", "holding", "following", "held"] = Field(
        "none",
        description="The USV carrying the feeder: none (a fixed feeder), off (usv_follow off), "
        "holding (in the band), following (going towards the ROV), held (an input is stale: "
        "the USV holds position).",
    )
    usv_offset_m: float | None = Field(
        None, description="The ROV's horizontal offset from the USV, m (when both are known)."
    )
    plan: PlanOut | None = Field(
        None,
        description="Plan view (issue 14): the ROV's and the USV's horizontal positions in the "
        "local frame (north, east of the origin, m), when known.",
    )
    ages: AgesOut
    alarms: list[AlarmOut]
    loop: LoopOut
    links: dict[str, LinkOut]
    sim: SimOut | None


class HealthOut(BaseModel):
    status: Literal["ok", "degraded"]
    plant_kind: Literal["sim", "hardware"]
    seq: int
    t_s: float
    failsafe: bool
    tick_age_s: float = Field(description="Wall-clock age of the newest published tick, s.")
    setup_required: str | None = Field(
        default=None,
        description="Why the console cannot command anything yet and what to do (e.g. 'no "
        "hardware configured: write the rig file /data/rig.toml ...'); null when ready.",
    )


class CommandOut(BaseModel):
    accepted: bool
    reason: str
    t_s: float


class WhoAmIOut(BaseModel):
    role: Literal["operator", "viewer"]
    session: str
    session_tag: str = Field(description="The tag lease views show for this session.")
    name: str


class ErrorOut(BaseModel):
    detail: str


class AuditEntryOut(BaseModel):
    """One line of the audit log: who did what, when, and the answer."""

    wall_time_s: float
    time: str = Field(description="UTC, ISO 8601.")
    role: Literal["operator", "viewer"] | None
    session: str | None
    name: str | None
    client: str | None
    action: str
    body: object
    accepted: bool
    status: int
    reason: str


class AlarmAckOut(BaseModel):
    acknowledged: str = Field(description="The alarm's key (code@since).")
    by: str


class SimAppliedOut(BaseModel):
    """A simulation control taken for the next tick, echoed back."""

    accepted: bool
    applied: dict[str, object]


class ConfigOut(BaseModel):
    version: int
    config: dict[str, object]


class ModeSpecOut(BaseModel):
    """One row of the core's mode table (controller/mode_table.py's ``ModeSpec``)."""

    model_config = ConfigDict(from_attributes=True)

    mode: Mode
    drive: Drive = Field(description="What the mode does with the motor.")
    outer: Outer = Field(description="Its outer loop: what turns the error into a line speed.")
    gap_target: GapTarget = Field(description="Where its target gap comes from.")
    gap: Need = Field(description="How it depends on the flex reading (the gap).")
    vehicle: Need = Field(description="How it depends on the vehicle's telemetry.")
    length: Need = Field(description="How it depends on a proven deployed length.")
    auto_release: bool = Field(description="A stretched V-system is released automatically.")
    operator: bool = Field(description="Offered in the console's mode list.")
    summary: str


class ConsoleInfoOut(BaseModel):
    plant_kind: Literal["sim", "hardware"]
    viewer_url: str | None
    ws_rate_hz: float
    release_confirm_s: float
    lease_timeout_s: float
    modes: list[str] = Field(description="The modes an operator may choose (the mode table's).")
    mode_specs: list[ModeSpecOut] = Field(description="The core's mode table, every mode.")
    trajectories: list[str]
    setup_required: str | None = Field(
        default=None, description="As in /health: what is missing before any command works."
    )


# ---------------------------------------------------------------- snapshot -> JSON


def finite_or_none(x: SupportsFloat | None) -> float | None:
    if x is None:
        return None
    v = float(x)
    return v if math.isfinite(v) else None


def plain(value: object) -> object:
    """JSON-safe values for the API: non-finite floats become None, dataclasses are tagged by
    their class under ``kind`` (app.jsonable, the one conversion)."""
    return to_jsonable(value, tag="kind")


def alarm_key(code: str, since_t_s: float | None) -> str:
    return f"{code}@{since_t_s!r}"


def feeder_state(snap: RuntimeSnapshot) -> str:
    """powered / braked / free-wheel from the board's feedback and the mode (passive_taut:
    driver disabled); unknown before the first feedback."""
    fb = snap.feeder
    if fb is None:
        return "unknown"
    if fb.brake_engaged:
        return "braked"
    if plain(snap.status.mode) == "passive_taut" and not snap.status.pwm_command:
        return "free-wheel"
    return "powered"


def _plan(snap: RuntimeSnapshot) -> dict[str, float | None] | None:
    """The plan view's positions (none without a USV: the fixed feeder is the origin)."""
    usv, veh = snap.usv, snap.vehicle
    if usv is None:
        return None
    return {
        "rov_north_m": finite_or_none(veh.north_m) if veh is not None else None,
        "rov_east_m": finite_or_none(veh.east_m) if veh is not None else None,
        "usv_north_m": finite_or_none(usv.north_m),
        "usv_east_m": finite_or_none(usv.east_m),
    }


def state_dict(snap: RuntimeSnapshot, acked: dict[str, str] | None = None) -> dict[str, object]:
    """The `StateOut` fields of one runtime snapshot as plain JSON-safe values; ``acked`` maps
    acknowledged alarms (`alarm_key`) to who acknowledged them."""
    acked = acked or {}
    s = snap.status
    ages = s.ages
    loop = snap.loop
    sim = snap.sim
    return {
        "seq": int(snap.seq),
        "t_s": finite_or_none(snap.t_s) or 0.0,
        "wall_time_s": finite_or_none(snap.wall_time_s) or 0.0,
        "plant_kind": snap.plant_kind,
        "mode": plain(s.mode),
        "previous_mode": plain(s.previous_mode),
        "failsafe": bool(s.failsafe),
        "gap_m": finite_or_none(s.gap_m),
        "target_gap_m": finite_or_none(s.target_gap_m),
        "length_m": finite_or_none(s.length_m),
        "target_length_m": finite_or_none(s.target_length_m),
        "feeder_speed_m_s": finite_or_none(s.line_speed_m_s),
        "target_line_speed_m_s": finite_or_none(s.target_line_speed_m_s),
        "pwm_command": finite_or_none(s.pwm_command),
        "rov_speed_m_s": finite_or_none(s.rov_speed_m_s),
        "rov_speed_source": plain(s.rov_speed_source),
        "depth_m": finite_or_none(s.depth_m),
        "flex_counts": None if s.flex_counts is None else int(s.flex_counts),
        "flex_signal": finite_or_none(s.flex_signal),
        "release_remaining_m": finite_or_none(s.release_remaining_m),
        "length_certain": bool(s.length_certain),
        "rearm_required": bool(s.rearm_required),
        "feeder_state": feeder_state(snap),
        "usv_state": str(s.usv_state),
        "usv_offset_m": finite_or_none(s.usv_offset_m),
        "plan": _plan(snap),
        "ages": {
            "flex_s": finite_or_none(ages.flex_s),
            "feeder_s": finite_or_none(ages.feeder_s),
            "vehicle_s": finite_or_none(ages.vehicle_s),
        },
        "alarms": [
            {
                "code": plain(a.code),
                "severity": plain(a.severity),
                "message": str(a.message),
                "since_t_s": finite_or_none(a.since_t_s),
                "acknowledged_by": acked.get(alarm_key(str(a.code), finite_or_none(a.since_t_s))),
            }
            for a in s.alarms
        ],
        "loop": {
            "loop_hz": finite_or_none(loop.loop_hz) or 0.0,
            "ticks": int(loop.ticks),
            "overruns": int(loop.overruns),
            "period_jitter_p50_ms": finite_or_none(loop.period_jitter_p50_ms),
            "period_jitter_p99_ms": finite_or_none(loop.period_jitter_p99_ms),
            "period_jitter_max_ms": finite_or_none(loop.period_jitter_max_ms),
            "tick_compute_p50_ms": finite_or_none(loop.tick_compute_p50_ms),
            "tick_compute_p99_ms": finite_or_none(loop.tick_compute_p99_ms),
            "tick_compute_max_ms": finite_or_none(loop.tick_compute_max_ms),
        },
        "links": {
            str(name): {
                "state": plain(ls.state),
                "detail": str(ls.detail),
                "frames_ok": int(ls.frames_ok),
                "frames_bad": int(ls.frames_bad),
                "reconnects": int(ls.reconnects),
            }
            for name, ls in (snap.links or {}).items()
        },
        "sim": None
        if sim is None
        else {
            "trajectory": sim.trajectory,
            "trajectory_t_s": finite_or_none(sim.trajectory_t_s),
            "trajectory_duration_s": finite_or_none(sim.trajectory_duration_s),
            "rov_command": plain(sim.rov_command),
            "current_m_s": [finite_or_none(c) for c in sim.current_m_s],
        },
    }


class ActiveTargets(TypedDict):
    """The operator's targets the core holds (``ControllerStatus``), as the consoles show them."""

    gap_override_m: float | None
    max_line_speed_m_s: float | None


def active_targets(status: ControllerStatus) -> ActiveTargets:
    """The active operator targets of one status: the fixed gap target, the line-speed limit
    (None: not set)."""
    return {
        "gap_override_m": finite_or_none(status.gap_override_m),
        "max_line_speed_m_s": finite_or_none(status.max_line_speed_m_s),
    }


def find_non_finite(
    value: object, path: tuple[str | int, ...] = ()
) -> tuple[str | int, ...] | None:
    """Location of the first NaN/inf number in a parsed JSON body (None if all finite)."""
    if isinstance(value, float) and not math.isfinite(value):
        return path
    if isinstance(value, dict):
        for k, v in value.items():
            hit = find_non_finite(v, (*path, str(k)))
            if hit is not None:
                return hit
    if isinstance(value, list | tuple):
        for i, v in enumerate(value):
            hit = find_non_finite(v, (*path, i))
            if hit is not None:
                return hit
    return None
