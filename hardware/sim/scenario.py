"""Plant scenarios: the presets of the paper's Section 3.3 and of the evaluation, and a TOML
loader that names the bad key and its allowed range. The parameter records themselves
(:class:`PlantScenario` and its parts) and their validation are in :mod:`hardware.sim.params`.
"""

from __future__ import annotations

import dataclasses
import re
import typing
from pathlib import Path
from typing import Any

from controller.config import check_declared
from controller.params import BallastParams, BuoyParams, FeederParams, TetherParams, WaterParams
from controller.signals import RovCommand, RovSetpoint, RovThrust
from controller.tomlfile import TomlFileError, parse_toml
from hardware.sim.params import (
    CurrentPoint,
    FeederMotorParams,
    FlexSensorParams,
    KinematicVehicleParams,
    PlantScenario,
    RovParams,
    ScenarioError,
    ScriptedCommand,
    UsvParams,
    WaveParams,
    check_number,
    check_vec,
    shown,
)

# PlantScenario, RovParams, ScenarioError and ScriptedCommand come from hardware.sim.params and
# are still imported from here by app/ (runtime factory, CLI)
__all__ = [
    "PlantScenario",
    "RovParams",
    "ScenarioError",
    "ScriptedCommand",
    "evaluation",
    "load_scenario",
    "scenario_from_dict",
    "section_3_3",
    "step_script",
]

# ------------------------------------------------------------------------------------------
# presets
# ------------------------------------------------------------------------------------------


def section_3_3(**changes: Any) -> PlantScenario:
    """Section 3.3: ROV 4 m from the feeder at 0.5 m depth, 10 m of cable out, feeder length
    fixed (braked); free-wheeling, the simulated feeder resists with T_1c alone (no
    back-drive). Add ``rov_script`` for the motion (e.g. :func:`step_script`)."""
    base = PlantScenario(
        rov_position_m=(4.0, 0.0, 0.5),
        deployed_length_m=10.0,
        slack_layout="vertical",
        motor=FeederMotorParams(backdrive_coulomb_n=0.0, backdrive_viscous_n_s_m=0.0),
    )
    return dataclasses.replace(base, **changes)


def step_script(
    speed_m_s: float = 0.4, start_s: float = 11.0, duration_s: float = 7.0, depth_m: float = 0.5
) -> tuple[ScriptedCommand, ...]:
    """Section 3.3's step: at ``start_s`` move forward at ``speed_m_s`` for ``duration_s``."""
    return (
        ScriptedCommand(0.0, RovSetpoint(0.0, depth_m, 0.0)),
        ScriptedCommand(start_s, RovSetpoint(speed_m_s, depth_m, 0.0)),
        ScriptedCommand(start_s + duration_s, RovSetpoint(0.0, depth_m, 0.0)),
    )


def evaluation(**changes: Any) -> PlantScenario:
    """The evaluation case: 25 m of tether, 5 cm segments over the V-system +- 0.5 m, 25 cm
    elsewhere, the slack laid horizontally at the ROV's depth, ROV 6 m out at 1 m depth."""
    base = PlantScenario(
        rov_position_m=(6.0, 0.0, 1.0),
        deployed_length_m=25.0,
        slack_layout="horizontal",
    )
    return dataclasses.replace(base, **changes)


# ------------------------------------------------------------------------------------------
# TOML
# ------------------------------------------------------------------------------------------

_TABLES: dict[str, type] = {
    "motor": FeederMotorParams,
    "feeder": FeederParams,
    "kinematic": KinematicVehicleParams,
    "tether": TetherParams,
    "buoy": BuoyParams,
    "ballast": BallastParams,
    "water": WaterParams,
    "rov": RovParams,
    "flex": FlexSensorParams,
}
_VSYSTEM_SCALARS = ("arm_length_m", "t1c_n", "depth_offset_m")


def _build(table: str, cls: type, data: object) -> Any:
    if not isinstance(data, dict):
        raise ScenarioError(f"[{table}]: expected a table")
    names = {f.name: f for f in dataclasses.fields(cls)}
    kwargs: dict[str, Any] = {}
    hints = typing.get_type_hints(cls)
    for key, value in data.items():
        full = f"{table}.{_name(key)}"
        if key not in names:
            raise ScenarioError(f"{full}: unknown key (allowed: {', '.join(sorted(names))})")
        hint = hints.get(key)
        default = names[key].default
        if isinstance(default, bool) or hint is bool:
            if not isinstance(value, bool):
                raise ScenarioError(f"{full}: expected true or false, got {shown(value)}")
        elif isinstance(default, str):
            if not isinstance(value, str):
                raise ScenarioError(f"{full}: expected a string, got {shown(value)}")
        elif isinstance(default, int) and not isinstance(default, bool):
            check_number(full, value, integer=True)
        elif isinstance(default, float) or default is None:
            check_number(full, value)
            value = float(value)
        kwargs[key] = value
    try:
        record = cls(**kwargs)
        if cls is FeederParams:  # plain physical parameters: bounds declared on the class,
            check_declared(record, f"{table}.")  # checked as ControllerConfig checks its feeder
        return record
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"[{table}]: {exc}") from exc


def _usv(data: object) -> UsvParams:
    """``[usv]`` (the feeder on a surface vehicle, issue 14) and its ``[usv.waves]``."""
    if not isinstance(data, dict):
        raise ScenarioError("[usv]: expected a table")
    usv = _build("usv", UsvParams, {k: v for k, v in data.items() if k != "waves"})
    if "waves" in data:
        waves = _build("usv.waves", WaveParams, data["waves"])
        try:
            usv = dataclasses.replace(usv, waves=waves)
        except ValueError as exc:  # pragma: no cover - the parts were valid on their own
            raise ScenarioError(f"[usv]: {exc}") from exc
    return typing.cast(UsvParams, usv)


def _command(i: int, entry: object) -> ScriptedCommand:
    key = f"rov_script[{i}]"
    if not isinstance(entry, dict) or "t_s" not in entry:
        raise ScenarioError(f"{key}: expected a table with t_s and a command")
    t = check_number(f"{key}.t_s", entry["t_s"])
    rest = {k: v for k, v in entry.items() if k != "t_s"}
    for k, v in rest.items():
        check_number(f"{key}.{_name(k)}", v)  # the ranges: validate_scenario (COMMAND_RANGES)
    try:
        if "surge_speed_m_s" in rest:
            allowed = {"surge_speed_m_s", "depth_m", "yaw_rad", "sway_speed_m_s"}
            bad = set(rest) - allowed
            if bad:
                raise ScenarioError(f"{key}.{_name(sorted(bad)[0])}: unknown key for a set-point")
            cmd: RovCommand = RovSetpoint(
                surge_speed_m_s=float(rest["surge_speed_m_s"]),
                depth_m=float(rest.get("depth_m", 0.5)),
                yaw_rad=float(rest.get("yaw_rad", 0.0)),
                sway_speed_m_s=float(rest.get("sway_speed_m_s", 0.0)),
            )
        elif "surge" in rest:
            allowed = {"surge", "yaw", "sway", "depth_m"}
            bad = set(rest) - allowed
            if bad:
                raise ScenarioError(
                    f"{key}.{_name(sorted(bad)[0])}: unknown key for a thrust command"
                )
            depth = rest.get("depth_m")
            cmd = RovThrust(
                surge=float(rest["surge"]),
                yaw=float(rest.get("yaw", 0.0)),
                sway=float(rest.get("sway", 0.0)),
                depth_m=None if depth is None else float(depth),
            )
        else:
            raise ScenarioError(f"{key}: needs surge_speed_m_s (set-point) or surge (thrust)")
    except TypeError as exc:  # pragma: no cover - defensive
        raise ScenarioError(f"{key}: {exc}") from exc
    return ScriptedCommand(t, cmd)


_TOP_SCALARS = {
    f.name
    for f in dataclasses.fields(PlantScenario)
    if f.name
    not in (
        "vsystem",
        "feeder",
        "motor",
        "kinematic",
        "rov",
        "flex",
        "usv",
        "rov_script",
        "current_schedule",
    )
}


_BARE_KEY = re.compile(r"[A-Za-z0-9_-]{1,64}")


def _name(key: object) -> str:
    """A TOML key as a message shows it: bare when it is a short plain name, else quoted and
    cut (a key may hold a line break or 100 kB)."""
    return key if isinstance(key, str) and _BARE_KEY.fullmatch(key) else shown(key)


def scenario_from_dict(data: dict[str, Any], base: PlantScenario | None = None) -> PlantScenario:
    """Build a scenario from a parsed TOML document (tables as in :data:`_TABLES`)."""
    base = base if base is not None else PlantScenario()
    changes: dict[str, Any] = {}
    vs = base.vsystem
    vs_changes: dict[str, Any] = {}
    preset = data.get("preset")
    if preset is not None:
        if preset not in ("section_3_3", "evaluation", "default"):
            raise ScenarioError(
                f"preset: must be 'section_3_3', 'evaluation' or 'default', got {shown(preset)}"
            )
        if preset == "section_3_3":
            base = section_3_3()
        elif preset == "evaluation":
            base = evaluation()
        vs = base.vsystem
    for key, value in data.items():
        if key == "preset":
            continue
        if key in ("tether", "buoy", "ballast", "water"):
            vs_changes[key] = _build(key, _TABLES[key], value)
        elif key == "vsystem":
            if not isinstance(value, dict):
                raise ScenarioError("[vsystem]: expected a table")
            for k, v in value.items():
                if k not in _VSYSTEM_SCALARS:
                    raise ScenarioError(
                        f"vsystem.{_name(k)}: unknown key (allowed: {', '.join(_VSYSTEM_SCALARS)})"
                    )
                vs_changes[k] = check_number(f"vsystem.{k}", v)
        elif key in ("motor", "feeder", "kinematic", "rov", "flex"):
            changes[key] = _build(key, _TABLES[key], value)
        elif key == "usv":
            changes[key] = _usv(value)
        elif key == "rov_script":
            if not isinstance(value, list):
                raise ScenarioError("rov_script: expected an array of tables [[rov_script]]")
            changes[key] = tuple(_command(i, e) for i, e in enumerate(value))
        elif key == "current_schedule":
            if not isinstance(value, list):
                raise ScenarioError("current_schedule: expected [[current_schedule]] tables")
            pts = []
            for i, e in enumerate(value):
                if not isinstance(e, dict) or set(e) != {"t_s", "current_m_s"}:
                    raise ScenarioError(f"current_schedule[{i}]: needs exactly t_s, current_m_s")
                pts.append(
                    CurrentPoint(
                        check_number(f"current_schedule[{i}].t_s", e["t_s"]),
                        check_vec(f"current_schedule[{i}].current_m_s", e["current_m_s"]),
                    )
                )
            changes[key] = tuple(pts)
        elif key in _TOP_SCALARS:
            default = getattr(base, key)
            if isinstance(default, tuple):
                changes[key] = check_vec(key, value)
            elif isinstance(default, bool):
                if not isinstance(value, bool):
                    raise ScenarioError(f"{key}: expected true or false, got {shown(value)}")
                changes[key] = value
            elif isinstance(default, str):
                if not isinstance(value, str):
                    raise ScenarioError(f"{key}: expected a string, got {shown(value)}")
                changes[key] = value
            elif key in ("constraint_iterations", "seed"):
                changes[key] = int(check_number(key, value, integer=True))
            else:
                changes[key] = check_number(key, value)
        else:
            raise ScenarioError(f"{_name(key)}: unknown key")
    if vs_changes:
        changes["vsystem"] = dataclasses.replace(vs, **vs_changes)
    try:
        return dataclasses.replace(base, **changes)
    except TypeError as exc:  # pragma: no cover - defensive
        raise ScenarioError(str(exc)) from exc


def load_scenario(path: str | Path) -> PlantScenario:
    """Read a scenario TOML file. Any bad file raises :class:`ScenarioError` whose message is
    one line naming the file and the problem: unreadable, not UTF-8, not TOML, too big or
    nested too deeply (``controller.tomlfile``), or the key and its allowed range."""
    p = Path(path)
    try:
        data = parse_toml(p.read_bytes(), str(p))
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read ({exc.strerror})") from exc
    except TomlFileError as exc:
        raise ScenarioError(str(exc)) from exc
    except ValueError as exc:  # tomllib's own, e.g. an integer of more than 4300 digits
        raise ScenarioError(f"{p}: not valid TOML: {' '.join(str(exc).split())}") from exc
    try:
        return scenario_from_dict(data)
    except ScenarioError as exc:
        raise ScenarioError(f"{p}: {exc}") from exc
