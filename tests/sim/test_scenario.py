"""Scenario files: every parameter settable from TOML, errors naming the key and range."""

from __future__ import annotations

import dataclasses
import math
import re
import typing
from pathlib import Path

import numpy as np
import pytest

from controller.config import declared_bounds
from controller.params import (
    BallastParams,
    BuoyParams,
    FeederParams,
    TetherParams,
    WaterParams,
)
from controller.signals import RovSetpoint, RovThrust
from hardware.sim.params import (
    RANGES,
    FeederMotorParams,
    FlexSensorParams,
    KinematicVehicleParams,
    PlantScenario,
    RovParams,
    ScenarioError,
)
from hardware.sim.plant import Plant
from hardware.sim.scenario import evaluation, load_scenario, section_3_3


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(text, encoding="utf-8")
    return p


def test_presets() -> None:
    s = section_3_3()
    assert s.rov_position_m == (4.0, 0.0, 0.5) and s.deployed_length_m == 10.0
    e = evaluation()
    assert e.deployed_length_m == 25.0 and e.fine_segment_m == 0.05
    assert e.coarse_segment_m == 0.25 and e.fine_margin_m == 0.5


def test_full_file_round_trip(tmp_path: Path) -> None:
    text = """
preset = "section_3_3"
deployed_length_m = 12.0
current_m_s = [0.1, 0.0, 0.0]
seabed_depth_m = 3.0
dt_s = 0.002
vehicle_dt_s = 0.01
compliant = true
slack_layout = "horizontal"

[tether]
net_weight_n_m = 0.01
flexural_rigidity_n_m2 = 6e-4

[buoy]
volume_m3 = 4.0e-5

[vsystem]
arm_length_m = 0.5
t1c_n = 0.05

[motor]
stall_force_n = 20.0

[feeder]
ticks_per_rev = 4096

[kinematic]
surge_accel_m_s2 = 0.5

[[rov_script]]
t_s = 0.0
surge_speed_m_s = 0.3
depth_m = 1.0

[[rov_script]]
t_s = 5.0
surge = 0.25
yaw = 0.1

[[current_schedule]]
t_s = 0.0
current_m_s = [0.0, 0.0, 0.0]
"""
    s = load_scenario(_write(tmp_path, text))
    assert s.deployed_length_m == 12.0 and s.current_m_s == (0.1, 0.0, 0.0)
    assert s.seabed_depth_m == 3.0 and s.slack_layout == "horizontal"
    assert s.vsystem.tether.net_weight_n_m == 0.01
    assert s.vsystem.tether.flexural_rigidity_n_m2 == 6e-4
    assert s.vsystem.buoy.volume_m3 == 4.0e-5
    assert s.vsystem.arm_length_m == 0.5 and s.vsystem.t1c_n == 0.05
    assert s.motor.stall_force_n == 20.0 and s.feeder.ticks_per_rev == 4096
    assert s.kinematic.surge_accel_m_s2 == 0.5
    assert s.rov_script[0].command == RovSetpoint(0.3, 1.0, 0.0)
    assert s.rov_script[1].command == RovThrust(surge=0.25, yaw=0.1)
    assert s.rov_position_m == (4.0, 0.0, 0.5)  # from the preset


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("deployed_length_m = -1.0", r"deployed_length_m: must be in \[0.5, 1000\]"),
        ("dt_s = 0.5", r"dt_s: must be in \[1e-05, 0.01\]"),
        ("[tether]\ndiameter_m = 2.0", r"tether.diameter_m: must be in \[0.0001, 0.1\]"),
        ("[tether]\ncolour = 1.0", r"tether.colour: unknown key"),
        ("[motor]\nstall_force_n = 'big'", r"motor.stall_force_n: expected a number"),
        ("[feeder]\nticks_per_rev = 1.5", r"feeder.ticks_per_rev: expected an integer"),
        ("rov_position_m = [1.0, 2.0]", r"rov_position_m: expected 3 numbers"),
        ("rov_position_m = [1.0, 2.0, -1.0]", r"rov_position_m\[2\]: must be >= 0"),
        ("speed = 3.0", r"speed: unknown key"),
        ("vehicle_dt_s = 0.011", r"vehicle_dt_s: must be a whole multiple of dt_s"),
        ("[[rov_script]]\nt_s = 1.0\nsurge = 2.0", r"rov_script\[0\].surge: must be in \[-1, 1\]"),
        ("[[rov_script]]\nt_s = 1.0", r"rov_script\[0\]: needs surge_speed_m_s"),
        ("slack_layout = 'diagonal'", r"slack_layout: must be 'vertical' or 'horizontal'"),
        ("deployed_length_m = 2.0", r"deployed_length_m: must be >= "),
        ("[vsystem]\nt1c_n = -0.1", r"vsystem.t1c_n: must be in \[0, 100\]"),
        ("this is not toml", r"not valid TOML"),
    ],
)
def test_bad_files_name_the_key_and_range(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        load_scenario(_write(tmp_path, text))


def test_nan_is_rejected() -> None:
    with pytest.raises(ScenarioError, match="current_m_s\\[0\\]: must be finite"):
        PlantScenario(current_m_s=(math.nan, 0.0, 0.0))


def test_rov_and_flex_tables_are_introspected(tmp_path: Path) -> None:
    s = load_scenario(
        _write(tmp_path, "vehicle = 'rov'\n[rov]\nmass_kg = 12.0\n[flex]\nnoise_std_ohm = 5.0\n")
    )
    assert s.vehicle == "rov"
    assert s.rov.mass_kg == 12.0
    assert s.flex.noise_std_ohm == 5.0
    with pytest.raises(ScenarioError, match=r"rov\.wings: unknown key"):
        load_scenario(_write(tmp_path, "[rov]\nwings = 2.0\n"))


# ------------------------------------------------------------------------------------------
# any bad file: one line naming the file and the problem (issue 10)
# ------------------------------------------------------------------------------------------

BAD_FILES: dict[str, tuple[bytes, str]] = {
    "not UTF-8": (b"deployed_length_m = 10.0\n# caf\xe9\n", "not UTF-8"),
    "nested thousands deep": (b"x = " + b"[" * 50_000 + b"]" * 50_000 + b"\n", "nested"),
    "nested past the limit": (b"rov_position_m = " + b"[" * 20 + b"1" + b"]" * 20, "nested"),
    "huge": (b"# " + b"x" * (2 << 20) + b"\n", "bytes"),
    "not TOML": (b"this is not toml\n", "not valid TOML"),
    "an integer of 5000 digits": (b"deployed_length_m = " + b"1" * 5000 + b"\n", "TOML"),
    "an integer too big for a float": (b"deployed_length_m = " + b"9" * 400 + b"\n", "must be"),
    "a number of a huge string": (
        b'deployed_length_m = "' + b"9" * 100_000 + b'"\n',
        "deployed_length_m: expected a number",
    ),
    "a key with a line break": (b'"deployed\\nlength" = 1.0\n', "unknown key"),
    "a huge key": (b'"' + b"k" * 100_000 + b'" = 1.0\n', "unknown key"),
}


def _one_line(message: str) -> None:
    assert "\n" not in message and "\r" not in message, message
    assert len(message) < 400, message[:400]


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_any_bad_file_is_one_line_naming_the_file(tmp_path: Path, case: str) -> None:
    data, problem = BAD_FILES[case]
    p = tmp_path / "bad scenario.toml"
    p.write_bytes(data)
    with pytest.raises(ScenarioError) as info:
        load_scenario(p)
    message = str(info.value)
    _one_line(message)
    assert str(p) in message and problem in message, message


def test_a_missing_file_is_one_line_naming_it(tmp_path: Path) -> None:
    p = tmp_path / "missing.toml"
    with pytest.raises(ScenarioError) as info:
        load_scenario(p)
    _one_line(str(info.value))
    assert str(p) in str(info.value) and "cannot read" in str(info.value)


def test_a_bad_value_names_the_file_and_the_key(tmp_path: Path) -> None:
    p = _write(tmp_path, "[tether]\ndiameter_m = 3.0\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(p)
    assert str(info.value) == f"{p}: tether.diameter_m: must be in [0.0001, 0.1], got 3.0"


@pytest.mark.parametrize("case", ["not UTF-8", "nested thousands deep", "huge", "not TOML"])
def test_simulate_prints_one_line_for_a_bad_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str
) -> None:
    from app.cli.main import main

    p = tmp_path / "bad.toml"
    p.write_bytes(BAD_FILES[case][0])
    rc = main(["simulate", "--scenario", str(p), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and str(p) in err and "Traceback" not in err, err
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------------------------------
# every number: a number, finite, in its declared range, the key named
# ------------------------------------------------------------------------------------------

# TOML tables of a scenario -> the record each one builds
_TABLE_RECORDS: dict[str, type] = {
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
_VSYSTEM_NUMBERS = ("arm_length_m", "t1c_n", "depth_offset_m")
_SETPOINT = "[[rov_script]]\nt_s = 0.0\nsurge_speed_m_s = 0.1\n"
_THRUST = "[[rov_script]]\nt_s = 0.0\nsurge = 0.1\n"


def _is_number_field(cls: type, name: str) -> bool:
    hint = typing.get_type_hints(cls)[name]
    if typing.get_origin(hint) is tuple:  # vectors and scripts
        return False
    args = set(typing.get_args(hint)) or {hint}
    return bool(args & {int, float}) and bool not in args


def _top_numbers() -> list[str]:
    return [
        f.name for f in dataclasses.fields(PlantScenario) if _is_number_field(PlantScenario, f.name)
    ]


def number_keys() -> list[tuple[str, str]]:
    """(key as the error names it, TOML text with ``@`` where the value goes) for every
    number a scenario file can hold."""
    keys = [(name, f"{name} = @\n") for name in _top_numbers()]
    for f in dataclasses.fields(PlantScenario):
        if typing.get_type_hints(PlantScenario)[f.name] == tuple[float, float, float]:
            keys += [
                (f"{f.name}[{i}]", f"{f.name} = [{'0.0, ' * i}@{', 0.0' * (2 - i)}]\n")
                for i in range(3)
            ]
    for table, cls in _TABLE_RECORDS.items():
        keys += [
            (f"{table}.{f.name}", f"[{table}]\n{f.name} = @\n")
            for f in dataclasses.fields(cls)
            if _is_number_field(cls, f.name)
        ]
    keys += [(f"vsystem.{k}", f"[vsystem]\n{k} = @\n") for k in _VSYSTEM_NUMBERS]
    keys += [("rov_script[0].t_s", "[[rov_script]]\nt_s = @\nsurge_speed_m_s = 0.1\n")]
    keys += [
        (f"rov_script[0].{k}", f"{_SETPOINT}{k} = @\n")
        for k in ("depth_m", "yaw_rad", "sway_speed_m_s")
    ]
    keys += [("rov_script[0].surge_speed_m_s", "[[rov_script]]\nt_s = 0.0\nsurge_speed_m_s = @\n")]
    keys += [("rov_script[0].surge", "[[rov_script]]\nt_s = 0.0\nsurge = @\n")]
    keys += [(f"rov_script[0].{k}", f"{_THRUST}{k} = @\n") for k in ("yaw", "sway", "depth_m")]
    keys += [
        ("current_schedule[0].t_s", "[[current_schedule]]\nt_s = @\ncurrent_m_s = [0, 0, 0]\n"),
        (
            "current_schedule[0].current_m_s[1]",
            "[[current_schedule]]\nt_s = 0.0\ncurrent_m_s = [0.0, @, 0.0]\n",
        ),
    ]
    return keys


def test_the_key_list_covers_every_record() -> None:
    keys = dict(number_keys())
    assert {"deployed_length_m", "seed", "rov_position_m[2]", "feeder.max_current_a"} <= set(keys)
    assert {"rov.mass_kg", "flex.adc_bits", "buoy.volume_m3", "vsystem.t1c_n"} <= set(keys)
    assert len(keys) > 120


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf", "true", '"1.0"', "[1.0]", "{ x = 1.0 }"])
def test_every_number_refuses_non_finite_booleans_and_strings(tmp_path: Path, bad: str) -> None:
    wrong = []
    for key, text in number_keys():
        p = _write(tmp_path, text.replace("@", bad))
        try:
            load_scenario(p)
        except ScenarioError as exc:
            message = str(exc)
            if key not in message or "\n" in message or str(p) not in message:
                wrong.append(f"{key}: {message}")
        else:
            wrong.append(f"{key}: {bad} accepted")
    assert wrong == []


def test_every_number_of_the_scenario_and_its_tables_has_a_declared_range() -> None:
    # RovParams and FlexSensorParams check their own ranges (__post_init__)
    own = {"rov", "flex"}
    keys = [key for key, _ in number_keys() if key.split(".")[0] not in own]
    keys = [k for k in keys if "[" not in k]  # vectors and scripts: checked below
    feeder = {f"feeder.{name}" for name in declared_bounds(FeederParams)}  # declared there
    assert [k for k in keys if k not in RANGES and k not in feeder] == []


@pytest.mark.parametrize("name", sorted(declared_bounds(FeederParams)))
def test_a_feeder_number_outside_its_declared_bound_is_refused(tmp_path: Path, name: str) -> None:
    """The feeder's bounds come from FeederParams' declarations (one place for the rig file,
    the scenario and the REST configuration)."""
    bound = declared_bounds(FeederParams)[name]
    assert bound.lo is not None and bound.hi is not None
    for value in (bound.lo - max(1.0, abs(bound.lo)), bound.hi + max(1.0, abs(bound.hi))):
        literal = repr(int(value)) if bound.kind is int else repr(float(value))
        with pytest.raises(ScenarioError, match=re.escape(f"feeder.{name} must be")):
            load_scenario(_write(tmp_path, f"[feeder]\n{name} = {literal}\n"))
    if bound.lo_open:  # the open end itself is refused too
        with pytest.raises(ScenarioError, match=re.escape(f"feeder.{name} must be")):
            load_scenario(_write(tmp_path, f"[feeder]\n{name} = {float(bound.lo)!r}\n"))


@pytest.mark.parametrize("key", sorted(RANGES))
def test_a_number_outside_its_declared_range_is_refused(tmp_path: Path, key: str) -> None:
    lo, hi = RANGES[key]
    table, _, name = key.rpartition(".")
    for value in (lo - max(1.0, abs(lo)), hi + max(1.0, abs(hi))):
        literal = repr(int(value)) if isinstance(lo, int) and isinstance(hi, int) else repr(value)
        text = f"[{table}]\n{name} = {literal}\n" if table else f"{name} = {literal}\n"
        with pytest.raises(ScenarioError, match=re.escape(f"{key}: must be in")):
            load_scenario(_write(tmp_path, text))


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        (
            "surge_speed_m_s = 0.1\ndepth_m = -0.5",
            r"rov_script\[0\].depth_m: must be in \[0, 300\]",
        ),
        (
            "surge_speed_m_s = 0.1\ndepth_m = 301.0",
            r"rov_script\[0\].depth_m: must be in \[0, 300\]",
        ),
        ("surge_speed_m_s = 0.1\nsway_speed_m_s = 3.5", r"rov_script\[0\].sway_speed_m_s: must be"),
        ("surge_speed_m_s = 0.1\nyaw_rad = 7.0", r"rov_script\[0\].yaw_rad: must be in"),
        ("surge = 0.1\ndepth_m = -0.5", r"rov_script\[0\].depth_m: must be in \[0, 300\]"),
        ("surge_speed_m_s = 0.1\ndepth_m = 1", None),  # an integer is a number
        ("surge = 0.1\ndepth_m = 300.0", None),
    ],
)
def test_scripted_commands_are_in_the_vehicles_range(
    tmp_path: Path, entry: str, message: str | None
) -> None:
    """What RovModel.command refuses at run time is refused when the file is read."""
    text = f"vehicle = 'rov'\n[[rov_script]]\nt_s = 0.0\n{entry}\n"
    if message is None:
        s = load_scenario(_write(tmp_path, text))
        Plant(s, np.random.default_rng(0))  # the vehicle takes the command
        return
    with pytest.raises(ScenarioError, match=message):
        load_scenario(_write(tmp_path, text))


def test_a_string_setting_refuses_a_number(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"rov\.thrust_yaw_mode: expected a string"):
        load_scenario(_write(tmp_path, "[rov]\nthrust_yaw_mode = 1\n"))
    with pytest.raises(ScenarioError, match=r"vehicle: expected a string"):
        load_scenario(_write(tmp_path, "vehicle = 1\n"))


def test_rov_and_flex_must_be_their_records() -> None:
    with pytest.raises(ScenarioError, match="rov: expected RovParams or None"):
        PlantScenario(rov=FlexSensorParams())  # type: ignore[arg-type]
    with pytest.raises(ScenarioError, match="flex: expected FlexSensorParams or None"):
        PlantScenario(flex={"noise_std_ohm": 1.0})  # type: ignore[arg-type]
    assert PlantScenario(rov=RovParams(), flex=FlexSensorParams()).rov == RovParams()
