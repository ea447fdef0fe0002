"""Rig configuration: a full file parses; every bad key is named in the error; the rig builds."""

from __future__ import annotations

from pathlib import Path

import pytest

from hardware.ardusub import ArduSubVehicle, MavlinkFlexSensor
from hardware.config import ConfigError, load_config, parse_config
from hardware.feeder_board import SerialFeederBoard
from hardware.flex_serial import SerialFlexSensor
from hardware.hw_rig import HardwareRig, build_hardware_rig
from hardware.interfaces import Rig

URL = "udpin:0.0.0.0:14550"
INF = float("inf")
GOOD = """
[feeder]
port = "/dev/ttyACM0"
baudrate = 115200
watchdog_ms = 200
report_hz = 40
wheel_radius_m = 0.05
ticks_per_rev = 4096
max_line_speed_m_s = 1.0

[vehicle]
mavlink = "udpin:0.0.0.0:14550"
target_system = 1
source_system = 1
heartbeat_timeout_s = 2.5

[flex]
source = "serial"
port = "/dev/ttyUSB0"
adc_max = 1023

[controller]
loop_hz = 25
initial_length_m = 12.0
"""


def test_full_file(tmp_path: Path) -> None:
    path = tmp_path / "rig.toml"
    path.write_text(GOOD)
    cfg = load_config(path)
    assert cfg.feeder.port == "/dev/ttyACM0" and cfg.feeder.watchdog_ms == 200
    assert cfg.feeder.ticks_per_rev == 4096 and cfg.feeder.wheel_radius_m == 0.05
    assert cfg.vehicle.target_system == 1 and cfg.vehicle.target_component is None
    assert cfg.vehicle.heartbeat_timeout_s == 2.5
    assert cfg.flex.source == "serial" and cfg.flex.adc_max == 1023
    assert cfg.controller.initial_length_m == 12.0
    rig = build_hardware_rig(cfg)
    assert isinstance(rig, HardwareRig) and isinstance(rig, Rig) and rig.kind == "hardware"
    assert isinstance(rig.feeder, SerialFeederBoard) and rig.feeder.watchdog_ms == 200
    assert isinstance(rig.flex, SerialFlexSensor) and rig.flex.adc_max == 1023
    assert isinstance(rig.vehicle, ArduSubVehicle) and rig.vehicle.target_system == 1


def test_minimal_file_defaults_to_mavlink_flex() -> None:
    cfg = parse_config(
        {"feeder": {"port": "/dev/pts/3"}, "vehicle": {"mavlink": "tcp:1.2.3.4:5760"}}
    )
    assert cfg.feeder.watchdog_ms == 250 and cfg.flex.source == "mavlink"
    rig = build_hardware_rig(cfg)
    assert isinstance(rig.flex, MavlinkFlexSensor) and rig.flex.vehicle is rig.vehicle


@pytest.mark.parametrize(
    ("patch", "key"),
    [
        ({"feeder": {}}, "feeder.port"),
        ({"feeder": {"port": "/dev/x", "watchdog_ms": 10}}, "feeder.watchdog_ms"),
        ({"feeder": {"port": "/dev/x", "watchdog_ms": 2.5}}, "feeder.watchdog_ms"),
        ({"feeder": {"port": "/dev/x", "baudrate": 12345}}, "feeder.baudrate"),
        ({"feeder": {"port": "/dev/x", "wheel_radius_m": float("nan")}}, "feeder.wheel_radius_m"),
        ({"feeder": {"port": "/dev/x", "ticks_per_rev": 0}}, "feeder.ticks_per_rev"),
        ({"feeder": {"port": "/dev/x", "prot": 1}}, "feeder.prot"),
        ({"vehicle": {"mavlink": "http://x"}}, "vehicle.mavlink"),
        (
            {"vehicle": {"mavlink": "udpin:0.0.0.0:14550", "source_system": 255}},
            "vehicle.source_system",
        ),
        (
            {"vehicle": {"mavlink": "udpin:0.0.0.0:14550", "target_system": 0}},
            "vehicle.target_system",
        ),
        (
            {"vehicle": {"mavlink": "udpin:0.0.0.0:1", "heartbeat_timeout_s": float("inf")}},
            "vehicle.heartbeat_timeout_s",
        ),
        ({"flex": {"source": "usb"}}, "flex.source"),
        ({"flex": {"source": "serial"}}, "flex.port"),
        ({"flex": {"port": "/dev/ttyUSB0"}}, "flex.port"),
        ({"flex": {"calibration": "missing.toml"}}, "flex.calibration"),
        ({"controller": {"initial_mode": "turbo"}}, "controller.initial_mode"),
        ({"controller": {"loop_hz": 0}}, "controller.loop_hz"),
        ({"extra": {}}, "config.extra"),
    ],
)
def test_bad_values_name_the_key(patch: dict, key: str) -> None:
    data = {"feeder": {"port": "/dev/x"}, "vehicle": {"mavlink": "udpin:0.0.0.0:14550"}} | patch
    with pytest.raises(ConfigError) as exc:
        parse_config(data)
    assert str(exc.value).startswith(key + ":"), str(exc.value)


def test_missing_tables_and_bad_toml(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"^vehicle: required"):
        parse_config({"feeder": {"port": "/dev/x"}})
    bad = tmp_path / "bad.toml"
    bad.write_text("[feeder\nport=1")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(bad)
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "nope.toml")


def test_length_limits_are_checked_and_reach_the_core() -> None:
    base = {"feeder": {"port": "/dev/x"}, "vehicle": {"mavlink": URL}}
    with pytest.raises(ConfigError, match=r"^controller\.max_length_m:"):
        parse_config(base | {"controller": {"min_length_m": 5.0, "max_length_m": 4.0}})
    with pytest.raises(ConfigError, match=r"^controller\.initial_length_m:"):
        parse_config(base | {"controller": {"initial_length_m": 30.0}})
    from app.runtime.factory import hardware_controller_for

    cfg = parse_config(
        base | {"controller": {"initial_length_m": 8.0, "max_length_m": 9.5, "min_length_m": 2.0}}
    )
    core = hardware_controller_for(cfg)
    assert core.config.limits.max_length_m == 9.5 and core.config.limits.min_length_m == 2.0
    assert core.config.initial_length_m == 8.0
    assert core.config.feeder.ticks_per_rev == 2048


def test_flex_divider_and_centring_reach_the_chain() -> None:
    from app.runtime.factory import flex_chain_config_for

    base = {"feeder": {"port": "/dev/x"}, "vehicle": {"mavlink": URL}}
    flex = {"supply_v": 5.0, "divider_resistance_ohm": 22000, "reference_resistance_ohm": 9400}
    chain = flex_chain_config_for(parse_config(base | {"flex": flex}))
    assert (chain.supply_v, chain.divider_resistance_ohm) == (5.0, 22000.0)
    assert chain.reference_resistance_ohm == 9400.0
    with pytest.raises(ConfigError, match=r"^flex\.reference_resistance_ohm:"):
        parse_config(base | {"flex": {"reference_resistance_ohm": -1}})


# --- any bad file: one line naming the file and the problem (issue 10 item 8) ----------------

MINIMAL = '[feeder]\nport = "/dev/x"\n[vehicle]\nmavlink = "udpin:0.0.0.0:14550"\n'


@pytest.mark.parametrize(
    ("content", "problem"),
    [
        (b'[feeder]\nport = "/dev/\xff\xfe"\n', "not UTF-8"),
        (b"x = " + b"[" * 5000 + b"]" * 5000 + b"\n", "nested"),
        (b"a = [" + b"[" * 30 + b"1" + b"]" * 30 + b"]\n", "nested"),
        (MINIMAL.encode() + b"#" * (2 << 20) + b"\n", "bytes"),
        (b"[feeder\nport=1", "not valid TOML"),
        (b"\x00\x01\x02binary", "not valid TOML"),
    ],
    ids=["bad-utf8", "deep-array-5000", "deep-array-31", "huge", "not-toml", "binary"],
)
def test_any_bad_file_is_one_line_naming_it(tmp_path: Path, content: bytes, problem: str) -> None:
    path = tmp_path / "rig.toml"
    path.write_bytes(content)
    with pytest.raises(ConfigError) as exc:
        load_config(path, environ={})
    message = str(exc.value)
    assert "\n" not in message and message.startswith(str(path)), message
    assert problem in message, message
    assert len(message) < 300


def test_key_errors_from_a_file_name_the_file(tmp_path: Path) -> None:
    path = tmp_path / "rig.toml"
    path.write_text(MINIMAL.replace('port = "/dev/x"', 'port = "/dev/x"\nwatchdog_ms = 10'))
    with pytest.raises(ConfigError, match=r"rig\.toml: feeder\.watchdog_ms: must be an integer"):
        load_config(path, environ={})


@pytest.mark.parametrize(
    ("patch", "key"),
    [
        ({"feeder": {"port": "/dev/x", "wheel_radius_m": "0.04"}}, "feeder.wheel_radius_m"),
        ({"feeder": {"port": "/dev/x", "max_line_speed_m_s": True}}, "feeder.max_line_speed_m_s"),
        ({"feeder": {"port": "/dev/x", "ticks_per_rev": "2048"}}, "feeder.ticks_per_rev"),
        ({"feeder": {"port": "/dev/x", "ticks_per_rev": True}}, "feeder.ticks_per_rev"),
        ({"feeder": {"port": "/dev/x", "max_current_a": "3"}}, "feeder.max_current_a"),
        ({"feeder": {"port": "/dev/x", "max_current_a": INF}}, "feeder.max_current_a"),
        ({"feeder": {"port": "/dev/x", "max_current_a": 0.0}}, "feeder.max_current_a"),
        ({"feeder": {"port": "/dev/x", "min_supply_v": float("nan")}}, "feeder.min_supply_v"),
        ({"feeder": {"port": "/dev/x", "min_supply_v": False}}, "feeder.min_supply_v"),
        ({"feeder": {"port": 3}}, "feeder.port"),
        ({"controller": {"loop_hz": "25"}}, "controller.loop_hz"),
        ({"vehicle": {"mavlink": URL, "servo_surge_weights": [1.0, True]}},
         "vehicle.servo_surge_weights"),
        ({"vehicle": {"mavlink": URL, "signing_key": "ab" * 31}}, "vehicle.signing_key"),
        ({"vehicle": {"mavlink": URL, "signing_key": "zz" * 32}}, "vehicle.signing_key"),
        ({"vehicle": {"mavlink": URL, "signing_key": 12}}, "vehicle.signing_key"),
        ({"vehicle": {"mavlink": URL, "signing_key": "ab" * 32, "signing_key_file": "k"}},
         "vehicle.signing_key_file"),
        ({"vehicle": {"mavlink": URL, "signing_key_file": "missing.key"}},
         "vehicle.signing_key_file"),
    ],
)  # fmt: skip
def test_numbers_are_finite_and_typed_and_keys_checked(patch: dict, key: str) -> None:
    data = {"feeder": {"port": "/dev/x"}, "vehicle": {"mavlink": URL}} | patch
    with pytest.raises(ConfigError) as exc:
        parse_config(data)
    assert str(exc.value).startswith(key + ":"), str(exc.value)
    assert "unknown key" not in str(exc.value)  # refused for its value, not its name


def test_board_limits_reach_the_core_params() -> None:
    from app.runtime.factory import hardware_controller_for
    from hardware.hw_rig import feeder_params

    base = {"vehicle": {"mavlink": URL}}
    default = parse_config(base | {"feeder": {"port": "/dev/x"}})
    assert (default.feeder.max_current_a, default.feeder.min_supply_v) == (8.0, 10.5)
    limits = {"port": "/dev/x", "max_current_a": 5, "min_supply_v": 22.0}
    cfg = parse_config(base | {"feeder": limits})
    params = feeder_params(cfg)
    assert (params.max_current_a, params.min_supply_v) == (5.0, 22.0)
    core = hardware_controller_for(cfg)
    assert core.config.feeder.max_current_a == 5.0 and core.config.feeder.min_supply_v == 22.0


def test_signing_key_inline_or_from_a_file_and_never_shown(tmp_path: Path) -> None:
    key = bytes(range(32))
    inline = parse_config(
        {"feeder": {"port": "/dev/x"}, "vehicle": {"mavlink": URL, "signing_key": key.hex()}}
    )
    assert inline.vehicle.signing_key == key
    (tmp_path / "mavlink.key").write_text("  " + key.hex().upper() + "\n")
    path = tmp_path / "rig.toml"
    path.write_text(MINIMAL + 'signing_key_file = "mavlink.key"\n')
    cfg = load_config(path, environ={})
    assert cfg.vehicle.signing_key == key
    for text in (repr(cfg), str(cfg), repr(cfg.vehicle)):
        assert key.hex() not in text.lower() and str(key) not in text
    rig = build_hardware_rig(cfg)
    assert rig.vehicle._signing_key == key  # type: ignore[attr-defined]
    (tmp_path / "mavlink.key").write_text(key.hex()[:-1] + "g\n")
    with pytest.raises(ConfigError) as exc:
        load_config(path, environ={})
    assert key.hex()[:20] not in str(exc.value) and "64 hexadecimal digits" in str(exc.value)


@pytest.mark.parametrize(
    "content",
    [b'[feeder]\nport = "\xff"\n', b"x = " + b"[" * 3000 + b"]" * 3000, b"[feeder\n"],
    ids=["bad-utf8", "deep", "not-toml"],
)
def test_serve_with_a_bad_rig_file_prints_one_line_and_fails(
    tmp_path: Path, content: bytes, capsys: pytest.CaptureFixture[str]
) -> None:
    from app.cli.main import main

    bad = tmp_path / "bad.toml"
    bad.write_bytes(content)
    code = main(["serve", "--config", str(bad)])
    err = capsys.readouterr().err
    assert code != 0
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert str(bad) in err


@pytest.mark.parametrize(
    "content",
    [b"coefficients = [1, 2]\n", b"\xff\xfe", b"x = " + b"[" * 40 + b"]" * 40 + b"\n"],
    ids=["bad-table", "bad-utf8", "deep"],
)
def test_a_bad_flex_calibration_fails_when_the_rig_file_is_read(
    tmp_path: Path, content: bytes
) -> None:
    """Not later, inside the server's start-up (where it was a traceback)."""
    (tmp_path / "cal.toml").write_bytes(content)
    path = tmp_path / "rig.toml"
    path.write_text(MINIMAL + '[flex]\ncalibration = "cal.toml"\n')
    with pytest.raises(ConfigError) as exc:
        load_config(path, environ={})
    message = str(exc.value)
    assert "flex.calibration:" in message and "cal.toml" in message and "\n" not in message
