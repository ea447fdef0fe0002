"""The rig file's optional ``[usv]`` table (ArduRover boat): parsed, every bad key named, the
rig builds the driver and opens/closes it with the others."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from hardware.ardurover import ArduRoverUsv
from hardware.config import ConfigError, load_config, parse_config
from hardware.hw_rig import HardwareRig, build_hardware_rig
from hardware.interfaces import LinkState, LinkStatus, UsvDriver

ROV_URL = "udpin:0.0.0.0:14550"
BOAT_URL = "udpin:0.0.0.0:14551"
NAN, INF = float("nan"), float("inf")
GOOD = """
[feeder]
port = "/dev/ttyACM0"

[vehicle]
mavlink = "udpin:0.0.0.0:14550"
target_system = 1

[usv]
mavlink = "udpin:0.0.0.0:14551"
system_id = 2
origin_lat_deg = 44.4056
origin_lon_deg = 8.9463
max_target_distance_m = 150.0
heartbeat_timeout_s = 3.0
position_timeout_s = 1.5
max_speed_m_s = 4.0
signing_key_file = "usv.key"
"""


def base(**usv: Any) -> dict[str, Any]:
    return {
        "feeder": {"port": "/dev/x"},
        "vehicle": {"mavlink": ROV_URL, "target_system": 1},
        "usv": {"mavlink": BOAT_URL, "system_id": 2} | usv,
    }


def test_full_usv_table_builds_the_driver(tmp_path: Path) -> None:
    (tmp_path / "usv.key").write_text("ab" * 32 + "\n")
    path = tmp_path / "rig.toml"
    path.write_text(GOOD)
    cfg = load_config(path, environ={})
    u = cfg.usv
    assert u is not None and u.system_id == 2 and u.component_id == 1
    assert u.origin == (44.4056, 8.9463) and u.max_target_distance_m == 150.0
    assert (u.heartbeat_timeout_s, u.position_timeout_s, u.max_speed_m_s) == (3.0, 1.5, 4.0)
    assert u.signing_key == bytes.fromhex("ab" * 32)
    assert "abab" not in repr(u)  # the key never shows
    rig = build_hardware_rig(cfg)
    assert isinstance(rig.usv, ArduRoverUsv)
    assert rig.usv.system_id == 2 and rig.usv.origin == (44.4056, 8.9463)
    assert rig.usv.max_target_distance_m == 150.0 and rig.usv.heartbeat_timeout_s == 3.0


def test_without_a_usv_table_the_feeder_is_fixed() -> None:
    cfg = parse_config({"feeder": {"port": "/dev/x"}, "vehicle": {"mavlink": ROV_URL}})
    assert cfg.usv is None
    assert build_hardware_rig(cfg).usv is None


def test_defaults() -> None:
    u = parse_config(base()).usv
    assert u is not None and u.origin is None and u.max_target_distance_m == 200.0
    assert u.heartbeat_timeout_s == 2.0 and u.signing_key is None


@pytest.mark.parametrize(
    ("usv", "key", "words"),
    [
        ({"system_id": None}, "usv.system_id", "required"),
        ({"system_id": 255}, "usv.system_id", "ground station"),
        ({"system_id": 0}, "usv.system_id", "integer in 1..255"),
        ({"system_id": 2.0}, "usv.system_id", "integer"),
        ({"system_id": True}, "usv.system_id", "integer"),
        ({"system_id": 1}, "usv.system_id", "the ROV's"),
        ({"mavlink": "http://boat"}, "usv.mavlink", "expected udpin"),
        ({"mavlink": ROV_URL}, "usv.mavlink", "the ROV's link"),
        ({"mavlink": "udp:127.0.0.1:14550"}, "usv.mavlink", "the ROV's link"),
        ({"component_id": 169}, "usv.component_id", "tetherctl's own"),
        ({"origin_lat_deg": 44.0}, "usv.origin_lon_deg", "together"),
        ({"origin_lon_deg": 8.0}, "usv.origin_lat_deg", "together"),
        ({"origin_lat_deg": NAN, "origin_lon_deg": 8.0}, "usv.origin_lat_deg", "finite"),
        ({"origin_lat_deg": 44.0, "origin_lon_deg": INF}, "usv.origin_lon_deg", "finite"),
        ({"origin_lat_deg": 95.0, "origin_lon_deg": 8.0}, "usv.origin_lat_deg", "-89..89"),
        ({"origin_lat_deg": 0.0, "origin_lon_deg": 0.0}, "usv.origin_lat_deg", "unset"),
        ({"origin_lat_deg": "44", "origin_lon_deg": 8.0}, "usv.origin_lat_deg", "number"),
        ({"max_target_distance_m": NAN}, "usv.max_target_distance_m", "finite"),
        ({"max_target_distance_m": 0.0}, "usv.max_target_distance_m", "1..5000"),
        ({"max_target_distance_m": 1e6}, "usv.max_target_distance_m", "1..5000"),
        ({"heartbeat_timeout_s": INF}, "usv.heartbeat_timeout_s", "finite"),
        ({"position_timeout_s": -1.0}, "usv.position_timeout_s", "0.2..10"),
        ({"max_speed_m_s": 100.0}, "usv.max_speed_m_s", "0.5..20"),
        ({"signing_key": "zz"}, "usv.signing_key", "hexadecimal"),
        ({"max_target_distanse_m": 10.0}, "usv.max_target_distanse_m", "unknown key"),
    ],
)
def test_bad_usv_values_name_the_key(usv: dict[str, Any], key: str, words: str) -> None:
    data = base(**usv)
    data["usv"] = {k: v for k, v in data["usv"].items() if v is not None}
    with pytest.raises(ConfigError) as exc:
        parse_config(data)
    message = str(exc.value)
    assert message.startswith(key + ":"), message
    assert words in message, message


def test_the_rov_must_be_named_when_a_boat_is_on_the_network() -> None:
    data = base()
    del data["vehicle"]["target_system"]
    with pytest.raises(ConfigError, match=r"^vehicle\.target_system: required with \[usv\]"):
        parse_config(data)
    data = base()
    data["vehicle"]["source_system"] = 2
    with pytest.raises(ConfigError, match=r"^usv\.system_id: 2 is vehicle\.source_system"):
        parse_config(data)


def test_usv_must_be_a_table_and_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"^usv: must be a table"):
        parse_config(base() | {"usv": 3})
    path = tmp_path / "rig.toml"
    path.write_text(GOOD.replace("max_speed_m_s = 4.0", "max_speed_m_s = nan"))
    (tmp_path / "usv.key").write_text("ab" * 32)
    with pytest.raises(ConfigError) as exc:
        load_config(path, environ={})
    assert str(exc.value).startswith(f"{path}: usv.max_speed_m_s: must be a finite number")
    assert "\n" not in str(exc.value)


class Recorder:
    """A driver that records its lifecycle calls in a shared list."""

    def __init__(self, name: str, calls: list[str]) -> None:
        self.name, self.calls = name, calls

    def open(self) -> None:
        self.calls.append(f"open {self.name}")

    def close(self) -> None:
        self.calls.append(f"close {self.name}")

    def status(self) -> LinkStatus:
        return LinkStatus(LinkState.OPEN, self.name)

    def read(self) -> None:
        return None

    def write(self, command: object) -> None:
        del command

    def publish(self, status: object) -> None:
        del status

    def command(self, target: object) -> None:
        del target


def test_the_rig_opens_and_closes_the_usv_with_the_others() -> None:
    calls: list[str] = []
    usv: UsvDriver = Recorder("usv", calls)  # type: ignore[assignment]
    rig = HardwareRig(
        Recorder("feeder", calls),  # type: ignore[arg-type]
        Recorder("flex", calls),  # type: ignore[arg-type]
        Recorder("vehicle", calls),  # type: ignore[arg-type]
        usv,
    )
    rig.open()
    assert calls == ["open vehicle", "open usv", "open flex", "open feeder"]
    assert set(rig.links()) == {"feeder", "flex", "vehicle", "usv"}
    calls.clear()
    rig.close()
    assert calls == ["close feeder", "close flex", "close vehicle", "close usv"]
