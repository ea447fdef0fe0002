"""The hardware rig configuration file (TOML): serial ports, MAVLink URL, flex source, feeder.

Every key is checked; an error names the file and the key (``rig.toml: feeder.watchdog_ms:
must be an integer in 50..5000, got 10``), any bad file (unreadable, huge, not UTF-8, not TOML,
nested too deeply) is one line naming it, never a traceback. Numbers must be finite numbers of
the right type (``"3"`` is not a number, ``true`` is not one either). Unknown keys are errors too
(a typo must not silently fall back to a default). See docs/feeder-protocol.md ("Rig
configuration") for an annotated example::

    [feeder]
    port = "/dev/serial/by-id/usb-tetherctl_feeder-if00"   # or a pty, or a pyserial URL
    baudrate = 115200
    watchdog_ms = 250          # board watchdog (TCCFG)
    report_hz = 50             # board feedback rate (TCCFG)
    wheel_radius_m = 0.04      # R of Figure 14
    ticks_per_rev = 2048       # N of Figure 14
    max_line_speed_m_s = 1.2
    max_current_a = 8.0        # the board's current limit (feedback above it is implausible)
    min_supply_v = 10.5        # the board's undervoltage limit

    [vehicle]
    mavlink = "udpin:0.0.0.0:14550"
    # target_system = 1        # default: the first autopilot heartbeat seen
    # target_component = 1
    # source_system = 1        # default: the detected vehicle's system id (never 255, the GCS)
    heartbeat_timeout_s = 2.0
    full_thrust_speed_m_s = 1.0
    # signing_key_file = "mavlink-signing.key"  # MAVLink 2 signing: 64 hex digits (32 bytes)
    # signing_key = "..."                       # or inline; never both

    [flex]
    source = "mavlink"         # NAMED_VALUE_FLOAT "FLEX" from the ROV, or "serial"
    # port = "/dev/ttyUSB0"    # serial only
    adc_max = 4095
    # supply_v = 3.3                   # voltage divider supply
    # divider_resistance_ohm = 10000   # the divider's fixed resistor
    # reference_resistance_ohm = 10000 # centring: filtered resistance of the straight cable
    # calibration = "flex-calibration.toml"   # from `tetherctl calibrate flex`

    [controller]
    loop_hz = 25
    initial_length_m = 10.0    # deployed length when tetherctl starts
    min_length_m = 1.0
    max_length_m = 25.0        # the tether's usable length: payout stops there

    [usv]                      # optional: the feeder rides a USV (ArduRover, boat; issue 14)
    mavlink = "udpin:0.0.0.0:14551"   # its own link (a second router output), not the ROV's
    system_id = 2              # the boat's SYSID_THISMAV; needs vehicle.target_system (the ROV)
    # component_id = 1         # the boat's autopilot
    # origin_lat_deg = 44.4056 # origin of the local north/east frame (both or neither);
    # origin_lon_deg = 8.9463  #   default: the boat's HOME_POSITION, else its first fix
    max_target_distance_m = 200.0  # targets farther than this from the boat are refused
    heartbeat_timeout_s = 2.0  # older heartbeat: link_ok false, nothing sent
    position_timeout_s = 1.0   # older position: nothing sent
    max_speed_m_s = 5.0        # faster (or a jump farther) is a fault, not data
    # signing_key_file = "usv-signing.key"   # MAVLink 2 signing, as for [vehicle]
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from controller.tomlfile import MAX_TOML_BYTES, TomlFileError, parse_toml
from hardware import framing
from hardware.geo import MAX_RANGE_M
from hardware.mavlink import parse_signing_key, validate_url


class ConfigError(ValueError):
    """A bad rig configuration; the message starts with the offending key."""


@dataclass(frozen=True, slots=True)
class FeederLinkConfig:
    port: str
    baudrate: int = 115200
    watchdog_ms: int = framing.DEFAULT_WATCHDOG_MS
    report_hz: int = 50
    wheel_radius_m: float = 0.04
    ticks_per_rev: int = 2048
    max_line_speed_m_s: float = 1.2
    # the board's own limits: feedback beyond them is implausible (judged by the core)
    max_current_a: float = 8.0
    min_supply_v: float = 10.5


@dataclass(frozen=True, slots=True)
class VehicleLinkConfig:
    mavlink: str
    target_system: int | None = None
    target_component: int | None = None
    source_system: int | None = None  # None: adopt the detected vehicle's system id
    heartbeat_timeout_s: float = 2.0
    full_thrust_speed_m_s: float = 1.0
    servo_surge_weights: tuple[float, ...] | None = None
    # MAVLink 2 signing secret (32 bytes) or None; never in a repr, a log or an error
    signing_key: bytes | None = field(default=None, repr=False)


@dataclass(frozen=True, slots=True)
class FlexLinkConfig:
    source: Literal["mavlink", "serial"] = "mavlink"
    port: str | None = None
    baudrate: int = 115200
    adc_max: int = 4095
    calibration: Path | None = None
    # the voltage divider and the centring of Section 4.1 (docs/flex-sensor.md, step 2)
    supply_v: float = 3.3
    divider_resistance_ohm: float = 10_000.0
    reference_resistance_ohm: float = 10_000.0


@dataclass(frozen=True, slots=True)
class RigControllerConfig:
    loop_hz: float = 25.0
    initial_length_m: float = 10.0
    initial_mode: str = "hold"
    min_length_m: float = 1.0
    max_length_m: float = 25.0  # the deployed tether's usable length


@dataclass(frozen=True, slots=True)
class UsvLinkConfig:
    """The USV carrying the feeder: ArduRover (boat) over MAVLink (hardware.ardurover)."""

    mavlink: str
    system_id: int
    component_id: int = 1
    origin: tuple[float, float] | None = None  # (lat, lon) degrees; None: HOME / first fix
    max_target_distance_m: float = 200.0
    heartbeat_timeout_s: float = 2.0
    position_timeout_s: float = 1.0
    max_speed_m_s: float = 5.0
    signing_key: bytes | None = field(default=None, repr=False)


@dataclass(frozen=True, slots=True)
class HardwareConfig:
    feeder: FeederLinkConfig
    vehicle: VehicleLinkConfig
    flex: FlexLinkConfig
    controller: RigControllerConfig
    path: Path | None = None
    usv: UsvLinkConfig | None = None  # None: a fixed feeder (the default)


_BAUDS = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 921600, 1000000, 2000000)


class _Section:
    def __init__(self, name: str, data: Any) -> None:
        if not isinstance(data, Mapping):
            raise ConfigError(f"{name}: must be a table")
        self.name = name
        self.data = dict(data)
        self.used: set[str] = set()

    def _get(self, key: str) -> Any:
        self.used.add(key)
        return self.data.get(key)

    def has(self, key: str) -> bool:
        return key in self.data

    def err(self, key: str, msg: str) -> ConfigError:
        return ConfigError(f"{self.name}.{key}: {msg}")

    def string(self, key: str, default: str | None = None, required: bool = False) -> str | None:
        value = self._get(key)
        if value is None:
            if required:
                raise self.err(key, "required")
            return default
        if not isinstance(value, str) or not value.strip():
            raise self.err(key, f"must be a non-empty string, got {value!r}")
        return value

    def integer(self, key: str, default: int | None, lo: int, hi: int) -> int | None:
        value = self._get(key)
        if value is None:
            return default
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise self.err(key, f"must be an integer in {lo}..{hi}, got {value!r}")
        return value

    def number(self, key: str, default: float, lo: float, hi: float) -> float:
        value = self._get(key)
        if value is None:
            return default
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.err(key, f"must be a number, got {value!r}")
        x = float(value)
        if not math.isfinite(x) or not lo <= x <= hi:
            raise self.err(key, f"must be a finite number in {lo:g}..{hi:g}, got {value!r}")
        return x

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise self.err(unknown[0], "unknown key")


def parse_config(data: Mapping[str, Any], base_dir: Path | None = None) -> HardwareConfig:
    """Validate a parsed TOML document (relative paths are resolved against ``base_dir``)."""
    top = _Section("config", data)
    for name in ("feeder", "vehicle"):
        if not top.has(name):
            raise ConfigError(f"{name}: required table missing")

    f = _Section("feeder", top._get("feeder"))
    baud = f.integer("baudrate", 115200, 300, 4_000_000)
    if baud not in _BAUDS:
        raise f.err("baudrate", f"must be one of {', '.join(map(str, _BAUDS))}, got {baud}")
    feeder = FeederLinkConfig(
        port=str(f.string("port", required=True)),
        baudrate=int(baud),
        watchdog_ms=int(f.integer("watchdog_ms", 250, *framing.WATCHDOG_MS_RANGE) or 250),
        report_hz=int(f.integer("report_hz", 50, *framing.RATE_HZ_RANGE) or 50),
        wheel_radius_m=f.number("wheel_radius_m", 0.04, 0.005, 1.0),
        ticks_per_rev=int(f.integer("ticks_per_rev", 2048, *framing.TICKS_PER_REV_RANGE) or 1),
        max_line_speed_m_s=f.number("max_line_speed_m_s", 1.2, 0.01, 10.0),
        # within what the wire format can carry (motor_current_ma +-100000, supply_mv 0..100000)
        max_current_a=f.number("max_current_a", 8.0, 0.1, 100.0),
        min_supply_v=f.number("min_supply_v", 10.5, 1.0, 100.0),
    )
    f.finish()

    v = _Section("vehicle", top._get("vehicle"))
    url = str(v.string("mavlink", required=True))
    try:
        validate_url(url)
    except ValueError as exc:
        raise v.err("mavlink", str(exc)) from None
    source_system = v.integer("source_system", None, 1, 255)  # None: the vehicle's own id
    if source_system == 255:
        raise v.err("source_system", "255 is the pilot's GCS id; tetherctl never poses as the GCS")
    weights = v._get("servo_surge_weights")
    if weights is not None:
        if not isinstance(weights, list) or not 1 <= len(weights) <= 16:
            raise v.err("servo_surge_weights", "must be a list of 1..16 numbers")
        if not all(
            isinstance(w, int | float) and not isinstance(w, bool) and math.isfinite(w)
            for w in weights
        ):
            raise v.err("servo_surge_weights", "must contain finite numbers only")
    vehicle = VehicleLinkConfig(
        mavlink=url,
        target_system=v.integer("target_system", None, 1, 255),
        target_component=v.integer("target_component", None, 1, 255),
        source_system=source_system,
        heartbeat_timeout_s=v.number("heartbeat_timeout_s", 2.0, 0.5, 30.0),
        full_thrust_speed_m_s=v.number("full_thrust_speed_m_s", 1.0, 0.05, 5.0),
        servo_surge_weights=tuple(float(w) for w in weights) if weights else None,
        signing_key=_signing_key(v, base_dir),
    )
    v.finish()

    x = _Section("flex", top._get("flex") if top.has("flex") else {})
    source = x.string("source", "mavlink")
    if source not in ("mavlink", "serial"):
        raise x.err("source", f"must be 'mavlink' or 'serial', got {source!r}")
    port = x.string("port")
    if source == "serial" and port is None:
        raise x.err("port", "required when flex.source = 'serial'")
    if source == "mavlink" and port is not None:
        raise x.err("port", "only with flex.source = 'serial'")
    flex_baud = int(x.integer("baudrate", 115200, 300, 4_000_000) or 115200)
    if flex_baud not in _BAUDS:
        raise x.err("baudrate", f"must be one of {', '.join(map(str, _BAUDS))}, got {flex_baud}")
    calibration = x.string("calibration")
    cal_path: Path | None = None
    if calibration is not None:
        cal_path = Path(calibration)
        if not cal_path.is_absolute() and base_dir is not None:
            cal_path = base_dir / cal_path
        if not cal_path.is_file():
            raise x.err("calibration", f"file not found: {cal_path}")
        load_flex_calibration(cal_path)  # a bad calibration fails here, not at start-up
    flex = FlexLinkConfig(
        source="serial" if source == "serial" else "mavlink",
        port=port,
        baudrate=flex_baud,
        adc_max=int(x.integer("adc_max", 4095, 255, 2**24 - 1) or 4095),
        calibration=cal_path,
        supply_v=x.number("supply_v", 3.3, 0.5, 30.0),
        divider_resistance_ohm=x.number("divider_resistance_ohm", 10_000.0, 10.0, 1e7),
        reference_resistance_ohm=x.number("reference_resistance_ohm", 10_000.0, 10.0, 1e7),
    )
    x.finish()

    c = _Section("controller", top._get("controller") if top.has("controller") else {})
    mode = c.string("initial_mode", "hold")
    if mode not in ("hold", "gap", "length", "passive_slack", "passive_taut"):
        raise c.err(
            "initial_mode",
            f"must be hold, gap, length, passive_slack or passive_taut, got {mode!r}",
        )
    min_len = c.number("min_length_m", 1.0, 0.0, 1000.0)
    max_len = c.number("max_length_m", 25.0, 0.1, 1000.0)
    if max_len <= min_len:
        raise c.err("max_length_m", f"must be > min_length_m ({min_len:g}), got {max_len:g}")
    initial = c.number("initial_length_m", 10.0, 0.0, 1000.0)
    if not min_len <= initial <= max_len:
        raise c.err(
            "initial_length_m", f"must be within {min_len:g}..{max_len:g} m, got {initial:g}"
        )
    controller = RigControllerConfig(
        loop_hz=c.number("loop_hz", 25.0, 1.0, 200.0),
        initial_length_m=initial,
        initial_mode=str(mode),
        min_length_m=min_len,
        max_length_m=max_len,
    )
    c.finish()
    usv = _usv(top, vehicle, base_dir) if top.has("usv") else None
    top.finish()
    return HardwareConfig(feeder=feeder, vehicle=vehicle, flex=flex, controller=controller, usv=usv)


def _listen_port(url: str) -> str:
    """What a URL binds or owns: ``udpin:0.0.0.0:14550`` -> ``udp:14550``; a serial device
    its path; "" for links that bind nothing (udpout, tcp client)."""
    if url.startswith(("udpin:", "udp:")):
        return "udp:" + url.rpartition(":")[2]
    if url.startswith("tcpin:"):
        return "tcp:" + url.rpartition(":")[2]
    if url.startswith(("serial:", "/dev/")):
        from hardware.mavlink import normalise_url

        return normalise_url(url)
    return ""


def _usv(top: _Section, vehicle: VehicleLinkConfig, base_dir: Path | None) -> UsvLinkConfig:
    """The optional ``[usv]`` table: the boat is a second vehicle, never the ROV."""
    u = _Section("usv", top._get("usv"))
    url = str(u.string("mavlink", required=True))
    try:
        validate_url(url)
    except ValueError as exc:
        raise u.err("mavlink", str(exc)) from None
    owned = _listen_port(url)
    if url == vehicle.mavlink or (owned and owned == _listen_port(vehicle.mavlink)):
        raise u.err(
            "mavlink",
            f"{url!r} is the ROV's link (vehicle.mavlink = {vehicle.mavlink!r}); the boat needs "
            "its own (e.g. a second output of the MAVLink router)",
        )
    if not u.has("system_id"):
        raise u.err("system_id", "required (the boat's SYSID_THISMAV)")
    system_id = int(u.integer("system_id", None, 1, 255) or 0)
    if system_id == 255:
        raise u.err("system_id", "255 is the ground station's id, not a boat's")
    if vehicle.target_system is None:
        raise ConfigError(
            "vehicle.target_system: required with [usv] (the ROV's system id: without it the "
            "ROV driver would take the first autopilot it hears, which may be the boat)"
        )
    if system_id == vehicle.target_system:
        raise u.err(
            "system_id",
            f"{system_id} is the ROV's (vehicle.target_system); the boat has its own id",
        )
    if vehicle.source_system == system_id:
        raise u.err(
            "system_id",
            f"{system_id} is vehicle.source_system: tetherctl would speak as the boat on the "
            "ROV's link",
        )
    has_lat, has_lon = u.has("origin_lat_deg"), u.has("origin_lon_deg")
    if has_lat != has_lon:
        missing = "origin_lon_deg" if has_lat else "origin_lat_deg"
        raise u.err(missing, "give origin_lat_deg and origin_lon_deg together, or neither")
    origin: tuple[float, float] | None = None
    if has_lat:
        origin = (
            u.number("origin_lat_deg", 0.0, -89.0, 89.0),
            u.number("origin_lon_deg", 0.0, -180.0, 180.0),
        )
        if origin == (0.0, 0.0):
            raise u.err("origin_lat_deg", "0, 0 is what an unset position looks like: refused")
    usv = UsvLinkConfig(
        mavlink=url,
        system_id=system_id,
        component_id=int(u.integer("component_id", 1, 1, 255) or 1),
        origin=origin,
        max_target_distance_m=u.number("max_target_distance_m", 200.0, 1.0, MAX_RANGE_M),
        heartbeat_timeout_s=u.number("heartbeat_timeout_s", 2.0, 0.5, 30.0),
        position_timeout_s=u.number("position_timeout_s", 1.0, 0.2, 10.0),
        max_speed_m_s=u.number("max_speed_m_s", 5.0, 0.5, 20.0),
        signing_key=_signing_key(u, base_dir),
    )
    if usv.component_id == 169:
        raise u.err("component_id", "169 is tetherctl's own (winch) component, not the autopilot")
    u.finish()
    return usv


MAX_KEY_FILE_BYTES = 4096


def _signing_key(v: _Section, base_dir: Path | None) -> bytes | None:
    """``signing_key`` (64 hex digits) or ``signing_key_file`` (a file holding them)."""
    inline, path_text = v._get("signing_key"), v._get("signing_key_file")
    if inline is not None and path_text is not None:
        raise v.err("signing_key_file", "give signing_key or signing_key_file, not both")
    if inline is not None:
        if not isinstance(inline, str):
            kind = type(inline).__name__
            raise v.err("signing_key", f"must be a string of hex digits, not {kind}")
        try:
            return parse_signing_key(inline)
        except ValueError as exc:
            raise v.err("signing_key", str(exc)) from None
    if path_text is None:
        return None
    if not isinstance(path_text, str) or not path_text.strip():
        raise v.err("signing_key_file", "must be a non-empty string (a path)")
    path = Path(path_text)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    try:
        with path.open("rb") as fh:
            raw = fh.read(MAX_KEY_FILE_BYTES + 1)
    except OSError as exc:
        raise v.err("signing_key_file", f"cannot read {path}: {exc.strerror or exc}") from None
    if len(raw) > MAX_KEY_FILE_BYTES:
        raise v.err("signing_key_file", f"{path}: more than {MAX_KEY_FILE_BYTES} bytes")
    try:
        text = raw.decode("ascii")
    except UnicodeDecodeError:
        raise v.err("signing_key_file", f"{path}: not ASCII text") from None
    try:
        return parse_signing_key(text)
    except ValueError as exc:
        raise v.err("signing_key_file", f"{path}: {exc}") from None


# Environment variables that override one key of the rig file (the Docker image and BlueOS set
# the serial device and the MAVLink endpoint this way).
ENV_OVERRIDES: dict[str, tuple[str, str]] = {
    "TETHER_FEEDER_PORT": ("feeder", "port"),
    "TETHER_MAVLINK_URL": ("vehicle", "mavlink"),
}


def load_config(path: str | Path, environ: Mapping[str, str] | None = None) -> HardwareConfig:
    """Read and validate a rig configuration file; ``environ`` (default: ``os.environ``) may
    override the keys of :data:`ENV_OVERRIDES`, validated like the file's own values."""
    p = Path(path)
    data = read_toml_file(p, ConfigError)
    env = os.environ if environ is None else environ
    from_env: dict[str, str] = {}
    for name, (section, key) in ENV_OVERRIDES.items():
        value = env.get(name)
        if value:
            table = data.setdefault(section, {})
            if not isinstance(table, dict):
                raise ConfigError(f"{p}: [{section}] must be a table")
            table[key] = value
            from_env[f"{section}.{key}:"] = name
    try:
        cfg = parse_config(data, base_dir=p.parent)
    except ConfigError as exc:
        message = str(exc)
        origin = next((n for k, n in from_env.items() if message.startswith(k)), None)
        suffix = f" (set by ${origin})" if origin else ""
        raise ConfigError(f"{p}: {message}{suffix}") from None
    return HardwareConfig(cfg.feeder, cfg.vehicle, cfg.flex, cfg.controller, path=p, usv=cfg.usv)


def read_toml_file(path: Path, error: type[ValueError]) -> dict[str, Any]:
    """A TOML file as a dict; any problem (unreadable, huge, not UTF-8, not TOML, nested too
    deeply) raises ``error`` with one line naming the file (controller.tomlfile)."""
    try:
        with path.open("rb") as fh:
            data = fh.read(MAX_TOML_BYTES + 1)
            size = os.fstat(fh.fileno()).st_size
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror or exc}") from None
    if len(data) > MAX_TOML_BYTES:
        shown = f"{size} bytes, more than" if size > MAX_TOML_BYTES else "more than"
        raise error(f"{path}: {shown} the {MAX_TOML_BYTES} bytes allowed") from None
    try:
        return parse_toml(data, str(path))
    except TomlFileError as exc:
        raise error(str(exc)) from None


def load_flex_calibration(path: Path) -> Any:
    """The ``[flex_calibration]`` table written by ``tetherctl calibrate flex``; any problem
    is a one-line ConfigError starting ``flex.calibration:``."""
    from controller.sensing import FlexCalibration

    try:
        data = read_toml_file(path, ConfigError)
    except ConfigError as exc:
        raise ConfigError(f"flex.calibration: {exc}") from None
    table = data.get("flex_calibration", data)
    if not isinstance(table, Mapping):
        raise ConfigError(f"flex.calibration: {path}: [flex_calibration] must be a table")
    try:
        return FlexCalibration.from_dict(table)
    except ValueError as exc:
        raise ConfigError(f"flex.calibration: {path}: {exc}") from None
