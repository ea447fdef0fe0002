"""Scenario files: every parameter settable from TOML, errors naming the key and range."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from controller.signals import RovSetpoint, RovThrust
from hardware.sim.params import PlantScenario, ScenarioError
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
