"""The scenario's [usv] and [usv.waves] tables: loaded into UsvParams / WaveParams, and every
bad value refused with a one-line message naming the key (unknown keys, wrong types, NaN and
inf, out of range, inconsistent with the rest of the scenario). The range of every number is
also checked by tests/sim/test_scenario.py (it walks RANGES, usv.* included)."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

from hardware.sim.params import RANGES, PlantScenario, ScenarioError, UsvParams, WaveParams
from hardware.sim.plant import Plant
from hardware.sim.rig import SimRig, SimUsvDriver
from hardware.sim.scenario import load_scenario

GOOD = """preset = "section_3_3"

[usv]
mass_kg = 90
lever_arm_x_m = -1.2
heading_rad = 0.25
cruise_speed_m_s = 0.8
tether_force = false

[usv.waves]
significant_height_m = 0.4
peak_period_s = 3.5
direction_rad = 1.0
spectrum = "pierson_moskowitz"
components = 32
seed = 9
"""


def _load(tmp_path: Path, text: str) -> PlantScenario:
    p = tmp_path / "usv.toml"
    p.write_text(text, encoding="utf-8")
    return load_scenario(p)


def test_a_usv_table_loads_and_the_rig_gets_a_usv(tmp_path: Path) -> None:
    s = _load(tmp_path, GOOD)
    assert s.usv == UsvParams(
        mass_kg=90.0,
        lever_arm_x_m=-1.2,
        heading_rad=0.25,
        cruise_speed_m_s=0.8,
        tether_force=False,
        waves=WaveParams(
            significant_height_m=0.4,
            peak_period_s=3.5,
            direction_rad=1.0,
            spectrum="pierson_moskowitz",
            components=32,
            seed=9,
        ),
    )
    assert isinstance(s.usv.mass_kg, float)
    assert s.deployed_length_m == 10.0  # the preset is kept
    rig = SimRig(Plant(s, np.random.default_rng(0)))
    assert isinstance(rig.usv, SimUsvDriver)
    assert _load(tmp_path, "[usv]\n").usv == UsvParams()
    assert _load(tmp_path, 'preset = "evaluation"\n').usv is None  # the fixed feeder: default


def test_every_usv_number_has_a_declared_range() -> None:
    for cls, prefix in ((UsvParams, "usv"), (WaveParams, "usv.waves")):
        for f in dataclasses.fields(cls):
            if isinstance(f.default, bool | str) or f.name == "waves":
                continue
            assert f"{prefix}.{f.name}" in RANGES, f.name


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[usv]\nmass_kgs = 3.0\n", "usv.mass_kgs: unknown key (allowed: "),
        ("[usv.waves]\nheight = 1.0\n", "usv.waves.height: unknown key (allowed: "),
        ("[usv]\nmass_kg = nan\n", "usv.mass_kg: must be finite, got nan"),
        ("[usv]\ncruise_speed_m_s = inf\n", "usv.cruise_speed_m_s: must be finite, got inf"),
        ("[usv.waves]\nsignificant_height_m = -inf\n", "usv.waves.significant_height_m: must be"),
        ("[usv]\nmass_kg = 0.0\n", "usv.mass_kg: must be in [1, 100000], got 0.0"),
        ("[usv]\nlever_arm_z_m = -0.5\n", "usv.lever_arm_z_m: must be in [0, 2]"),
        ("[usv.waves]\nsignificant_height_m = 6.0\n", "usv.waves.significant_height_m: must"),
        ("[usv.waves]\ncomponents = 0\n", "usv.waves.components: must be in [1, 1000]"),
        ("[usv.waves]\ncomponents = 2.5\n", "usv.waves.components: expected an integer"),
        ("[usv.waves]\nseed = -1\n", "usv.waves.seed: must be in"),
        ('[usv]\nmass_kg = "heavy"\n', "usv.mass_kg: expected a number"),
        ("[usv]\nmass_kg = true\n", "usv.mass_kg: expected a number"),
        ("[usv]\ntether_force = 1\n", "usv.tether_force: expected true or false"),
        ('[usv.waves]\nspectrum = "bretschneider"\n', "usv.waves.spectrum: must be 'jonswap'"),
        ("[usv.waves]\nspectrum = 3\n", "usv.waves.spectrum: expected a string"),
        ("usv = 3\n", "[usv]: expected a table"),
        ("[usv]\nwaves = 3\n", "[usv.waves]: expected a table"),
        (
            "[usv]\narrival_radius_m = 2.0\nhold_radius_m = 1.0\n",
            "usv.arrival_radius_m: must be < hold_radius_m",
        ),
        (
            "[usv.waves]\nfrequency_min_ratio = 1.0\nfrequency_max_ratio = 1.0\n",
            "usv.waves.frequency_min_ratio: must be < frequency_max_ratio",
        ),
        (
            "feeder_velocity_m_s = [0.1, 0.0, 0.0]\n[usv]\n",
            "feeder_velocity_m_s: must be [0, 0, 0] with a [usv]",
        ),
        (
            "feeder_position_m = [0.0, 0.0, 0.3]\n[usv]\n",
            "feeder_position_m[2]: with a [usv] it must equal usv.lever_arm_z_m",
        ),
        ("[usv]\ntarget_range_max_m = 1e6\n", "usv.target_range_max_m: must be in"),
    ],
)
def test_bad_usv_values_are_refused_naming_the_key(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(ScenarioError, match=re.escape(message)) as info:
        _load(tmp_path, text)
    assert "\n" not in str(info.value) and "usv.toml" in str(info.value)


def test_the_records_refuse_bad_values_built_in_code_too() -> None:
    with pytest.raises(ScenarioError, match=r"usv\.mass_kg: must be finite"):
        UsvParams(mass_kg=math.nan)
    with pytest.raises(ScenarioError, match=r"usv\.waves\.peak_period_s: must be in"):
        WaveParams(peak_period_s=0.5)
    with pytest.raises(ScenarioError, match=r"usv\.waves: expected WaveParams"):
        UsvParams(waves=3)  # type: ignore[arg-type]
    with pytest.raises(ScenarioError, match="usv: expected UsvParams"):
        PlantScenario(usv=3)  # type: ignore[arg-type]
    # a feeder depth that matches the lever arm is fine
    s = PlantScenario(feeder_position_m=(0.0, 0.0, 0.3), usv=UsvParams(lever_arm_z_m=0.3))
    assert s.usv is not None and s.usv.lever_arm_z_m == 0.3
