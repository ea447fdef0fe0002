"""The rig file (issue 19): every bad file is one line naming the file and the key (the CLI too,
exit code 2), and the rig's numbers are checked against the bounds the core declares on its
own fields (controller/params.py, controller/config.py), not a second copy of them."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from controller.config import ControllerConfig, Limits, bound_of
from controller.params import FeederParams
from hardware.config import ConfigError, load_config

URL = "udpin:0.0.0.0:14550"
MINIMAL = b'[feeder]\nport = "/dev/x"\n[vehicle]\nmavlink = "udpin:0.0.0.0:14550"\n'

# case -> (file content, words the one line must hold besides the file's name)
BAD_FILES: dict[str, tuple[bytes, tuple[str, ...]]] = {
    "bad-utf8": (b'[feeder]\nport = "/dev/\xff"\n', ("not UTF-8",)),
    "deep": (b"x = " + b"[" * 5000 + b"]" * 5000 + b"\n", ("nested",)),
    "int-5001-digits": (
        MINIMAL + b"[controller]\nloop_hz = " + b"1" * 5001 + b"\n",
        ("not valid TOML", "digits"),
    ),
    "nan": (MINIMAL + b"[controller]\nloop_hz = nan\n", ("controller.loop_hz:", "finite")),
    "inf": (
        MINIMAL.replace(b'"/dev/x"', b'"/dev/x"\nmax_current_a = inf'),
        ("feeder.max_current_a:", "finite"),
    ),
    "wrong-type": (MINIMAL + b'[controller]\nloop_hz = "25"\n', ("controller.loop_hz:", "number")),
    "out-of-bounds": (
        MINIMAL.replace(b'"/dev/x"', b'"/dev/x"\nwheel_radius_m = 0.7'),
        ("feeder.wheel_radius_m:", "0.5"),
    ),
    "unknown-key": (MINIMAL + b"[controller]\nloop_hx = 25\n", ("controller.loop_hx:", "unknown")),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_every_bad_rig_file_is_one_line_naming_the_file(tmp_path: Path, case: str) -> None:
    content, words = BAD_FILES[case]
    path = tmp_path / "rig.toml"
    path.write_bytes(content)
    with pytest.raises(ConfigError) as info:
        load_config(path, environ={})
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"{path}: "), message
    assert len(message) < 300, message
    for word in words:
        assert word in message, message


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_serve_with_any_bad_rig_file_prints_one_line_and_exits_2(
    tmp_path: Path, case: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from app.cli.main import main

    path = tmp_path / "rig.toml"
    path.write_bytes(BAD_FILES[case][0])
    code = main(["serve", "--config", str(path), "--data-dir", str(tmp_path / "data")])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err and str(path) in err, err


# rig key -> (the core's record, its field): the rig file checks the core's declared bound
SHARED_BOUNDS: dict[str, tuple[type[Any], str]] = {
    "feeder.wheel_radius_m": (FeederParams, "wheel_radius_m"),
    "feeder.ticks_per_rev": (FeederParams, "ticks_per_rev"),
    "feeder.max_line_speed_m_s": (FeederParams, "max_line_speed_m_s"),
    "feeder.max_current_a": (FeederParams, "max_current_a"),
    "feeder.min_supply_v": (FeederParams, "min_supply_v"),
    "controller.loop_hz": (ControllerConfig, "loop_hz"),
    "controller.initial_length_m": (ControllerConfig, "initial_length_m"),
    "controller.min_length_m": (Limits, "min_length_m"),
    "controller.max_length_m": (Limits, "max_length_m"),
}


def _rig(key: str, value: object) -> dict[str, Any]:
    section, name = key.split(".")
    data: dict[str, Any] = {"feeder": {"port": "/dev/x"}, "vehicle": {"mavlink": URL}}
    data.setdefault(section, {})[name] = value
    return data


@pytest.mark.parametrize("key", sorted(SHARED_BOUNDS))
def test_the_rig_file_checks_the_bounds_the_core_declares(key: str) -> None:
    from hardware.config import parse_config

    bound = bound_of(*SHARED_BOUNDS[key])
    assert bound.lo is not None and bound.hi is not None
    if bound.kind is int:
        beyond: list[object] = [int(bound.lo) - 1, int(bound.hi) + 1]
    else:
        beyond = [float(bound.hi) + 0.5 * max(1.0, abs(float(bound.hi))), float(bound.lo) - 1.0]
        if bound.lo_open:
            beyond.append(float(bound.lo))
    for value in beyond:
        with pytest.raises(ConfigError) as info:
            parse_config(_rig(key, value))
        message = str(info.value)
        assert message.startswith(f"{key}: "), message
        hi = str(int(bound.hi)) if bound.kind is int else f"{bound.hi:g}"
        assert hi in message, message  # the core's number, not another
