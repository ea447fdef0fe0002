"""The scenario file and its records (issue 19): every bad file is one line naming the file and
the key (``tetherctl simulate`` too, exit code 2); every bound of a scenario number is declared
once, as annotated-types metadata on its record's field, and RANGES is read from there."""

from __future__ import annotations

import dataclasses
import typing
from pathlib import Path
from typing import Any

import annotated_types
import pytest

from hardware.sim.params import (
    RANGES,
    SCENARIO_RECORDS,
    FlexSensorParams,
    RovParams,
    ScenarioError,
    UsvParams,
)
from hardware.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]

# case -> (file content, words the one line must hold besides the file's name)
BAD_FILES: dict[str, tuple[bytes, tuple[str, ...]]] = {
    "bad-utf8": (b"deployed_length_m = 10.0\n# caf\xe9\n", ("not UTF-8",)),
    "deep": (b"x = " + b"[" * 5000 + b"]" * 5000 + b"\n", ("nested",)),
    "int-5001-digits": (b"deployed_length_m = " + b"1" * 5001 + b"\n", ("TOML", "digits")),
    "nan": (b"deployed_length_m = nan\n", ("deployed_length_m: must be finite",)),
    "inf": (b"[usv]\nmass_kg = inf\n", ("usv.mass_kg: must be finite",)),
    "wrong-type": (b'[rov]\nmass_kg = "heavy"\n', ("rov.mass_kg: expected a number",)),
    "out-of-bounds": (b"[flex]\nadc_bits = 30\n", ("flex.adc_bits: must be in [8, 24]",)),
    "unknown-key": (b"[kinematic]\nsurge_acel = 1.0\n", ("kinematic.surge_acel: unknown key",)),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_every_bad_scenario_file_is_one_line_naming_the_file(tmp_path: Path, case: str) -> None:
    content, words = BAD_FILES[case]
    path = tmp_path / "s.toml"
    path.write_bytes(content)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"{path}: "), message
    assert len(message) < 300, message
    for word in words:
        assert word in message, message


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_simulate_with_any_bad_scenario_prints_one_line_and_exits_2(
    tmp_path: Path, case: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from app.cli.main import main

    path = tmp_path / "s.toml"
    path.write_bytes(BAD_FILES[case][0])
    code = main(["simulate", "--scenario", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err and str(path) in err, err


def _declared_interval(cls: type[Any], name: str) -> tuple[Any, Any] | None:
    """(lo, hi) of the annotated-types metadata on ``cls.name``, None when it has none."""
    hint = typing.get_type_hints(cls, include_extras=True)[name]
    if typing.get_origin(hint) in (typing.Union, type(int | None)):
        hint = next(a for a in typing.get_args(hint) if a is not type(None))
    if typing.get_origin(hint) is not typing.Annotated:
        return None
    lo = hi = None
    for m in typing.get_args(hint)[1:]:
        for part in m if isinstance(m, annotated_types.GroupedMetadata) else [m]:
            lo = getattr(part, "ge", getattr(part, "gt", lo))
            hi = getattr(part, "le", getattr(part, "lt", hi))
    return lo, hi


def test_every_range_is_read_from_the_fields_metadata() -> None:
    for key, (lo, hi) in RANGES.items():
        prefix, _, name = key.rpartition(".")
        assert _declared_interval(SCENARIO_RECORDS[prefix], name) == (lo, hi), key


def test_every_scenario_number_has_declared_metadata() -> None:
    """Every number of every record, RovParams and FlexSensorParams included, is bounded on
    its field (a range, or a one-sided bound such as > 0); bool is not a number here."""
    missing = []
    assert len(SCENARIO_RECORDS) == 12  # the top level, 6 sim records, the V-system's 5
    for prefix, cls in SCENARIO_RECORDS.items():
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            args = set(typing.get_args(hints[f.name])) or {hints[f.name]}
            if typing.get_origin(hints[f.name]) is tuple or not args & {int, float}:
                continue  # vectors and scripts: finite numbers; records, strings, booleans
            if cls is RovParams and f.name == "net_buoyancy_n":
                continue  # within half the weight: checked with mass_kg
            if _declared_interval(cls, f.name) is None:
                missing.append(f"{prefix}.{f.name}".lstrip("."))
    assert missing == []


def test_the_records_validate_without_getattr_loops() -> None:
    source = (ROOT / "hardware" / "sim" / "params.py").read_text(encoding="utf-8")
    assert "getattr(" not in source


@pytest.mark.parametrize(
    ("record", "changes", "words"),
    [
        (RovParams, {"pilot_gain": 1.5}, "rov.pilot_gain: must be in (0, 1], got 1.5"),
        (RovParams, {"mass_kg": -1.0}, "rov.mass_kg: must be > 0, got -1.0"),
        (RovParams, {"attachment_z_m": 2.0}, "rov.attachment_z_m: must be in [-1, 1]"),
        (FlexSensorParams, {"adc_bits": 12.0}, "flex.adc_bits: expected an integer"),
        (FlexSensorParams, {"supply_v": 60.0}, "flex.supply_v: must be in [0.5, 48], got 60.0"),
        (UsvParams, {"mass_kg": 0.0}, "usv.mass_kg: must be in [1, 100000], got 0.0"),
    ],
)
def test_records_built_in_code_say_what_the_file_says(
    record: type[Any], changes: dict[str, Any], words: str
) -> None:
    with pytest.raises(ScenarioError) as info:
        record(**changes)
    assert words in str(info.value), str(info.value)
