"""Plant scenarios: the presets of the paper's Section 3.3 and of the evaluation, and a TOML
loader that names the bad key and its allowed range. The parameter records themselves
(:class:`PlantScenario` and its parts) and their declared bounds are in
:mod:`hardware.sim.params`; each table of a file is checked against its record's with pydantic
(:func:`hardware.sim.params.scenario_values`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from controller.params import (
    BallastParams,
    BuoyParams,
    FeederParams,
    TetherParams,
    VSystemParams,
    WaterParams,
)
from controller.signals import RovCommand, RovSetpoint
from controller.tomlfile import TomlFileError, parse_toml
from hardware.records import shown
from hardware.sim.params import (
    CurrentPoint,
    FeederMotorParams,
    FlexSensorParams,
    KinematicVehicleParams,
    PlantScenario,
    RovParams,
    ScenarioError,
    ScriptedCommand,
    ScriptedSetpoint,
    ScriptedThrust,
    UsvParams,
    WaveParams,
    scenario_values,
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

# the tables of a scenario file and the records they build (the V-system's go in vsystem)
_TABLES: dict[str, type[Any]] = {
    "motor": FeederMotorParams,
    "feeder": FeederParams,
    "kinematic": KinematicVehicleParams,
    "rov": RovParams,
    "flex": FlexSensorParams,
}
_VSYSTEM_TABLES: dict[str, type[Any]] = {
    "tether": TetherParams,
    "buoy": BuoyParams,
    "ballast": BallastParams,
    "water": WaterParams,
}


def _record(cls: type[Any], data: object, table: str) -> Any:
    """The record of table ``table`` (its defaults where the file is silent)."""
    return cls(**scenario_values(cls, data, table))


def _usv(data: object) -> UsvParams:
    """``[usv]`` (the feeder on a surface vehicle, issue 14) and its ``[usv.waves]``."""
    if not isinstance(data, dict):
        raise ScenarioError("[usv]: expected a table")
    table = dict(data)
    waves = table.pop("waves", None)
    values = scenario_values(UsvParams, table, "usv")
    if waves is not None:
        values["waves"] = _record(WaveParams, waves, "usv.waves")
    return UsvParams(**values)


def _command(i: int, entry: object) -> ScriptedCommand:
    key = f"rov_script[{i}]"
    if not isinstance(entry, dict) or "t_s" not in entry:
        raise ScenarioError(f"{key}: expected a table with t_s and a command")
    rest = dict(entry)
    t_s = scenario_values(ScriptedCommand, {"t_s": rest.pop("t_s")}, key)["t_s"]
    if "surge_speed_m_s" in rest:
        cmd: RovCommand = _record(ScriptedSetpoint, rest, key).command()
    elif "surge" in rest:
        cmd = _record(ScriptedThrust, rest, key).command()
    else:
        raise ScenarioError(f"{key}: needs surge_speed_m_s (set-point) or surge (thrust)")
    return ScriptedCommand(t_s, cmd)


def _list(key: str, value: object, what: str) -> list[Any]:
    if not isinstance(value, list):
        raise ScenarioError(f"{key}: expected {what}")
    return value


def scenario_from_dict(data: dict[str, Any], base: PlantScenario | None = None) -> PlantScenario:
    """Build a scenario from a parsed TOML document (tables as in :data:`_TABLES`)."""
    base = base if base is not None else PlantScenario()
    rest = dict(data)
    preset = rest.pop("preset", None)
    if preset is not None:
        if preset not in ("section_3_3", "evaluation", "default"):
            raise ScenarioError(
                f"preset: must be 'section_3_3', 'evaluation' or 'default', got {shown(preset)}"
            )
        if preset == "section_3_3":
            base = section_3_3()
        elif preset == "evaluation":
            base = evaluation()
    changes = {k: _record(cls, rest.pop(k), k) for k, cls in _TABLES.items() if k in rest}
    vs = {k: _record(cls, rest.pop(k), k) for k, cls in _VSYSTEM_TABLES.items() if k in rest}
    if "vsystem" in rest:
        vs.update(scenario_values(VSystemParams, rest.pop("vsystem"), "vsystem"))
    if vs:
        changes["vsystem"] = dataclasses.replace(base.vsystem, **vs)
    if "usv" in rest:
        changes["usv"] = _usv(rest.pop("usv"))
    if "rov_script" in rest:
        script = _list("rov_script", rest.pop("rov_script"), "an array of tables [[rov_script]]")
        changes["rov_script"] = tuple(_command(i, e) for i, e in enumerate(script))
    if "current_schedule" in rest:
        points = _list("current_schedule", rest.pop("current_schedule"), "[[current_schedule]]")
        changes["current_schedule"] = tuple(
            _record(CurrentPoint, e, f"current_schedule[{i}]") for i, e in enumerate(points)
        )
    changes.update(scenario_values(PlantScenario, rest, ""))
    return dataclasses.replace(base, **changes)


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
    try:
        return scenario_from_dict(data)
    except ScenarioError as exc:
        raise ScenarioError(f"{p}: {exc}") from exc
