"""The hardware rig configuration file (TOML): serial ports, MAVLink URL, flex source, feeder.

Every key is checked; an error names the file and the key (``rig.toml: feeder.watchdog_ms:
must be an integer in 50..5000, got 10``), any bad file (unreadable, huge, not UTF-8, not TOML,
nested too deeply) is one line naming it, never a traceback. Numbers must be finite numbers of
the right type (``"3"`` is not a number, ``true`` is not one either). Unknown keys are errors too
(a typo must not silently fall back to a default). Each table is checked by pydantic against the
bounds declared on its record's fields (hardware.records); the feeder's geometry and board
limits, the loop rate and the lengths use the core's own declarations (controller/params.py,
controller/config.py), so the rig file refuses exactly what the core would. See
docs/feeder-protocol.md ("Rig configuration") for an annotated example::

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

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from annotated_types import Interval, Len
from pydantic import StringConstraints

from controller.config import Bound, Length, LoopRate, MaxLength
from controller.params import BoardCurrent, BoardSupply, FeederLineSpeed, TicksPerRev, WheelRadius
from controller.tomlfile import MAX_TOML_BYTES, TomlFileError, parse_toml
from hardware import framing
from hardware.geo import MAX_RANGE_M
from hardware.mavlink import parse_signing_key, validate_url
from hardware.records import Problem, RecordError, check, key_name, shown


class ConfigError(ValueError):
    """A bad rig configuration; the message starts with the offending key."""


# The rig file's own bounds (the feeder's facts, the loop rate and the lengths are the core's).
Text = Annotated[str, StringConstraints(strip_whitespace=True, min_length=1)]  # not blank
Baud = Literal[9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 921600, 1000000, 2000000]
MavlinkId = Annotated[int, Interval(ge=1, le=255)]  # a system or component id
HeartbeatTimeout = Annotated[float, Interval(ge=0.5, le=30.0)]
Resistance = Annotated[float, Interval(ge=10.0, le=1e7)]
MAX_SERVOS = 16
InitialMode = Literal["hold", "gap", "length", "passive_slack", "passive_taut"]


@dataclass(frozen=True, slots=True)
class FeederLinkConfig:
    port: Text
    baudrate: Baud = 115200
    watchdog_ms: Annotated[
        int, Interval(ge=framing.WATCHDOG_MS_RANGE[0], le=framing.WATCHDOG_MS_RANGE[1])
    ] = framing.DEFAULT_WATCHDOG_MS
    report_hz: Annotated[
        int, Interval(ge=framing.RATE_HZ_RANGE[0], le=framing.RATE_HZ_RANGE[1])
    ] = 50
    wheel_radius_m: WheelRadius = 0.04
    ticks_per_rev: TicksPerRev = 2048
    max_line_speed_m_s: FeederLineSpeed = 1.2
    # the board's own limits: feedback beyond them is implausible (judged by the core)
    max_current_a: BoardCurrent = 8.0
    min_supply_v: BoardSupply = 10.5


@dataclass(frozen=True, slots=True)
class VehicleLinkConfig:
    mavlink: Text
    target_system: MavlinkId | None = None
    target_component: MavlinkId | None = None
    source_system: MavlinkId | None = None  # None: adopt the detected vehicle's system id
    heartbeat_timeout_s: HeartbeatTimeout = 2.0
    full_thrust_speed_m_s: Annotated[float, Interval(ge=0.05, le=5.0)] = 1.0
    servo_surge_weights: Annotated[tuple[float, ...], Len(1, MAX_SERVOS)] | None = None
    # MAVLink 2 signing secret (32 bytes) or None; never in a repr, a log or an error
    signing_key: bytes | None = field(default=None, repr=False)


@dataclass(frozen=True, slots=True)
class FlexLinkConfig:
    source: Literal["mavlink", "serial"] = "mavlink"
    port: Text | None = None
    baudrate: Baud = 115200
    adc_max: Annotated[int, Interval(ge=255, le=2**24 - 1)] = 4095
    calibration: Path | None = None
    # the voltage divider and the centring of Section 4.1 (docs/flex-sensor.md, step 2)
    supply_v: Annotated[float, Interval(ge=0.5, le=30.0)] = 3.3
    divider_resistance_ohm: Resistance = 10_000.0
    reference_resistance_ohm: Resistance = 10_000.0


@dataclass(frozen=True, slots=True)
class RigControllerConfig:
    loop_hz: LoopRate = 25.0
    initial_length_m: Length = 10.0
    initial_mode: InitialMode = "hold"
    min_length_m: Length = 1.0
    max_length_m: MaxLength = 25.0  # the deployed tether's usable length


@dataclass(frozen=True, slots=True)
class UsvLinkConfig:
    """The USV carrying the feeder: ArduRover (boat) over MAVLink (hardware.ardurover)."""

    mavlink: Text
    system_id: MavlinkId
    component_id: MavlinkId = 1
    # the origin of the local frame, both or neither; None: HOME / first fix
    origin_lat_deg: Annotated[float, Interval(ge=-89.0, le=89.0)] | None = None
    origin_lon_deg: Annotated[float, Interval(ge=-180.0, le=180.0)] | None = None
    max_target_distance_m: Annotated[float, Interval(ge=1.0, le=MAX_RANGE_M)] = 200.0
    heartbeat_timeout_s: HeartbeatTimeout = 2.0
    position_timeout_s: Annotated[float, Interval(ge=0.2, le=10.0)] = 1.0
    max_speed_m_s: Annotated[float, Interval(ge=0.5, le=20.0)] = 5.0
    signing_key: bytes | None = field(default=None, repr=False)

    @property
    def origin(self) -> tuple[float, float] | None:
        """(lat, lon) degrees of the local frame's origin, None: HOME / the first fix."""
        if self.origin_lat_deg is None or self.origin_lon_deg is None:
            return None
        return (self.origin_lat_deg, self.origin_lon_deg)


@dataclass(frozen=True, slots=True)
class HardwareConfig:
    feeder: FeederLinkConfig
    vehicle: VehicleLinkConfig
    flex: FlexLinkConfig
    controller: RigControllerConfig
    path: Path | None = None
    usv: UsvLinkConfig | None = None  # None: a fixed feeder (the default)


_TABLES = ("feeder", "vehicle", "flex", "controller", "usv")


def _number(x: float) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


def _span(b: Bound | None) -> str:
    """``in 1..200``, or ``> 0 and <= 100`` for a bound with an open end."""
    if b is None or b.lo is None or b.hi is None:
        return ""
    if not (b.lo_open or b.hi_open):
        return f" in {_number(b.lo)}..{_number(b.hi)}"
    lo, hi = f"{'>' if b.lo_open else '>='} {_number(b.lo)}", _number(b.hi)
    return f" {lo} and {'<' if b.hi_open else '<='} {hi}"


def _say(p: Problem) -> str:
    """A :class:`Problem` in the rig file's words, one line."""
    got = shown(p.value)
    if p.kind == "table":
        return f"{p.key}: must be a table"
    if p.kind == "unknown":
        return f"{p.key}: unknown key"
    if p.kind == "missing":
        return f"{p.key}: required"
    if p.kind == "choice":
        return f"{p.key}: must be {p.expected}, got {got}"
    if p.index is not None:
        return f"{p.key}: must contain finite numbers only, got {got} at [{p.index}]"
    if p.expected == "vector":
        return f"{p.key}: must be a list of 1..{MAX_SERVOS} numbers, got {got}"
    if p.expected == "string":
        return f"{p.key}: must be a non-empty string, got {got}"
    if p.bound is not None and p.bound.kind is int:
        return f"{p.key}: must be an integer{_span(p.bound)}, got {got}"
    if p.kind == "type":
        return f"{p.key}: must be a number, got {got}"
    return f"{p.key}: must be a finite number{_span(p.bound)}, got {got}"


def _table(cls: type[Any], data: object, name: str, *own: str) -> tuple[dict[str, Any], Any]:
    """The checked values of table ``name`` for ``cls`` and the raw values of the keys ``own``
    (checked by hand: a path, a key)."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{name}: must be a table")
    rest = {k: v for k, v in data.items() if k not in own}
    try:
        return check(cls, rest, name), {k: data[k] for k in own if k in data}
    except RecordError as exc:
        raise ConfigError(_say(exc.problem)) from None


def _url(section: str, url: str) -> str:
    try:
        validate_url(url)
    except ValueError as exc:
        raise ConfigError(f"{section}.mavlink: {exc}") from None
    return url


def parse_config(data: Mapping[str, Any], base_dir: Path | None = None) -> HardwareConfig:
    """Validate a parsed TOML document (relative paths are resolved against ``base_dir``)."""
    if not isinstance(data, Mapping):
        raise ConfigError("config: must be a table")
    unknown = sorted(k for k in data if k not in _TABLES)
    if unknown:
        raise ConfigError(f"config.{key_name(unknown[0])}: unknown key")
    for name in ("feeder", "vehicle"):
        if name not in data:
            raise ConfigError(f"{name}: required table missing")
    vehicle = _vehicle(data["vehicle"], base_dir)
    return HardwareConfig(
        feeder=FeederLinkConfig(**_table(FeederLinkConfig, data["feeder"], "feeder")[0]),
        vehicle=vehicle,
        flex=_flex(data.get("flex", {}), base_dir),
        controller=_controller(data.get("controller", {})),
        usv=_usv(data["usv"], vehicle, base_dir) if "usv" in data else None,
    )


def _vehicle(data: object, base_dir: Path | None) -> VehicleLinkConfig:
    values, keys = _table(VehicleLinkConfig, data, "vehicle", *_KEYS)
    _url("vehicle", values["mavlink"])
    if values.get("source_system") == 255:  # None: the vehicle's own id
        raise ConfigError(
            "vehicle.source_system: 255 is the pilot's GCS id; tetherctl never poses as the GCS"
        )
    return VehicleLinkConfig(**values, signing_key=_signing_key("vehicle", keys, base_dir))


def _flex(data: object, base_dir: Path | None) -> FlexLinkConfig:
    values, own = _table(FlexLinkConfig, data, "flex", "calibration")
    source, port = values.get("source", "mavlink"), values.get("port")
    if source == "serial" and port is None:
        raise ConfigError("flex.port: required when flex.source = 'serial'")
    if source == "mavlink" and port is not None:
        raise ConfigError("flex.port: only with flex.source = 'serial'")
    return FlexLinkConfig(**values, calibration=_calibration(own.get("calibration"), base_dir))


def _controller(data: object) -> RigControllerConfig:
    c = RigControllerConfig(**_table(RigControllerConfig, data, "controller")[0])
    if c.max_length_m <= c.min_length_m:
        raise ConfigError(
            f"controller.max_length_m: must be > min_length_m ({c.min_length_m:g}), "
            f"got {c.max_length_m:g}"
        )
    if not c.min_length_m <= c.initial_length_m <= c.max_length_m:
        raise ConfigError(
            f"controller.initial_length_m: must be within {c.min_length_m:g}.."
            f"{c.max_length_m:g} m, got {c.initial_length_m:g}"
        )
    return c


def _calibration(text: object, base_dir: Path | None) -> Path | None:
    """``flex.calibration``: the file from ``tetherctl calibrate flex``, read now (a bad one
    fails here, not at start-up)."""
    if text is None:
        return None
    if not isinstance(text, str) or not text.strip():
        raise ConfigError(f"flex.calibration: must be a non-empty string, got {shown(text)}")
    path = Path(text)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    if not path.is_file():
        raise ConfigError(f"flex.calibration: file not found: {path}")
    load_flex_calibration(path)
    return path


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


def _usv(data: object, vehicle: VehicleLinkConfig, base_dir: Path | None) -> UsvLinkConfig:
    """The optional ``[usv]`` table: the boat is a second vehicle, never the ROV."""
    values, keys = _table(UsvLinkConfig, data, "usv", *_KEYS)
    url = _url("usv", values["mavlink"])
    owned = _listen_port(url)
    if url == vehicle.mavlink or (owned and owned == _listen_port(vehicle.mavlink)):
        raise ConfigError(
            f"usv.mavlink: {url!r} is the ROV's link (vehicle.mavlink = {vehicle.mavlink!r}); "
            "the boat needs its own (e.g. a second output of the MAVLink router)"
        )
    system_id = values["system_id"]
    if system_id == 255:
        raise ConfigError("usv.system_id: 255 is the ground station's id, not a boat's")
    if vehicle.target_system is None:
        raise ConfigError(
            "vehicle.target_system: required with [usv] (the ROV's system id: without it the "
            "ROV driver would take the first autopilot it hears, which may be the boat)"
        )
    if system_id == vehicle.target_system:
        raise ConfigError(
            f"usv.system_id: {system_id} is the ROV's (vehicle.target_system); the boat has its "
            "own id"
        )
    if vehicle.source_system == system_id:
        raise ConfigError(
            f"usv.system_id: {system_id} is vehicle.source_system: tetherctl would speak as the "
            "boat on the ROV's link"
        )
    has_lat, has_lon = "origin_lat_deg" in values, "origin_lon_deg" in values
    if has_lat != has_lon:
        missing = "origin_lon_deg" if has_lat else "origin_lat_deg"
        raise ConfigError(
            f"usv.{missing}: give origin_lat_deg and origin_lon_deg together, or neither"
        )
    if has_lat and (values["origin_lat_deg"], values["origin_lon_deg"]) == (0.0, 0.0):
        raise ConfigError("usv.origin_lat_deg: 0, 0 is what an unset position looks like: refused")
    if values.get("component_id") == 169:
        raise ConfigError(
            "usv.component_id: 169 is tetherctl's own (winch) component, not the autopilot"
        )
    return UsvLinkConfig(**values, signing_key=_signing_key("usv", keys, base_dir))


MAX_KEY_FILE_BYTES = 4096
_KEYS = ("signing_key", "signing_key_file")  # MAVLink 2 signing: read by _signing_key


def _signing_key(section: str, keys: Mapping[str, Any], base_dir: Path | None) -> bytes | None:
    """``signing_key`` (64 hex digits) or ``signing_key_file`` (a file holding them)."""
    inline, path_text = keys.get("signing_key"), keys.get("signing_key_file")
    if inline is not None and path_text is not None:
        raise ConfigError(
            f"{section}.signing_key_file: give signing_key or signing_key_file, not both"
        )
    if inline is not None:
        if not isinstance(inline, str):
            kind = type(inline).__name__
            raise ConfigError(f"{section}.signing_key: must be a string of hex digits, not {kind}")
        try:
            return parse_signing_key(inline)
        except ValueError as exc:
            raise ConfigError(f"{section}.signing_key: {exc}") from None
    if path_text is None:
        return None
    where = f"{section}.signing_key_file"
    if not isinstance(path_text, str) or not path_text.strip():
        raise ConfigError(f"{where}: must be a non-empty string (a path)")
    path = Path(path_text)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    try:
        with path.open("rb") as fh:
            raw = fh.read(MAX_KEY_FILE_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"{where}: cannot read {path}: {exc.strerror or exc}") from None
    if len(raw) > MAX_KEY_FILE_BYTES:
        raise ConfigError(f"{where}: {path}: more than {MAX_KEY_FILE_BYTES} bytes")
    try:
        text = raw.decode("ascii")
    except UnicodeDecodeError:
        raise ConfigError(f"{where}: {path}: not ASCII text") from None
    try:
        return parse_signing_key(text)
    except ValueError as exc:
        raise ConfigError(f"{where}: {path}: {exc}") from None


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
