"""Companion-computer script: read the flex sensor's ADC and send NAMED_VALUE_FLOAT "FLEX".

Runs on the ROV's companion computer (e.g. the BlueROV2's Raspberry Pi with BlueOS), next to
the flex sensor at the ballast (Section 4.1: the paper reads the sensor on the ROV and sends it
to the surface). It reads raw ADC counts of the voltage divider from one of:

* ``--adc ads1115:BUS:ADDR:CHANNEL`` an ADS1115 on I2C (smbus2; 16-bit signed, counts >= 0),
* ``--adc serial:/dev/ttyUSB0`` a small ADC board streaming ``$TCFX`` frames
  (docs/feeder-protocol.md), or
* ``--adc file:/sys/bus/iio/devices/iio:device0/in_voltage0_raw`` an IIO sysfs value,

and sends ``NAMED_VALUE_FLOAT`` (name ``FLEX``, value = counts) at ``--rate-hz`` (default 25)
from component 191 (MAV_COMP_ID_ONBOARD_COMPUTER) of the vehicle's system, to a MAVLink
endpoint, typically BlueOS's mavlink-router (``udpout:127.0.0.1:14550``), which forwards it to
the surface where tetherctl's ArduSub driver reads it. It never sends a HEARTBEAT as a GCS.

Usage::

    python3 flex_forwarder.py --adc ads1115:1:0x48:0 --mavlink udpout:127.0.0.1:14550

With MAVLink 2 signing on the rig (``[vehicle] signing_key``), give the forwarder the same key
(``--signing-key-file``): tetherctl believes only signed packets then.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

FLEX_NAME = b"FLEX"
MAV_COMP_ID_ONBOARD_COMPUTER = 191


def ads1115_reader(spec: str) -> Callable[[], float | None]:
    """``BUS:ADDR:CHANNEL`` -> single-shot reads of one ADS1115 channel (+-4.096 V range)."""
    bus_s, addr_s, ch_s = spec.split(":")
    import smbus2  # only on the companion computer

    bus = smbus2.SMBus(int(bus_s))
    addr, channel = int(addr_s, 0), int(ch_s)
    if not 0 <= channel <= 3:
        raise ValueError("ADS1115 channel must be 0..3")
    config = 0x8000 | ((4 + channel) << 12) | (1 << 9) | (1 << 8) | (4 << 5) | 0x03

    def read() -> float | None:
        bus.write_i2c_block_data(addr, 0x01, [config >> 8, config & 0xFF])
        time.sleep(0.002)
        hi, lo = bus.read_i2c_block_data(addr, 0x00, 2)
        raw = (hi << 8) | lo
        raw = raw - 65536 if raw & 0x8000 else raw
        return float(max(0, raw))

    return read


def file_reader(path: str) -> Callable[[], float | None]:
    p = Path(path)

    def read() -> float | None:
        try:
            return float(p.read_text().strip())
        except (OSError, ValueError):
            return None

    return read


def serial_reader(port: str) -> Callable[[], float | None]:
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
    from hardware.flex_serial import SerialFlexSensor

    sensor = SerialFlexSensor(port)
    sensor.open()

    def read() -> float | None:
        sample = sensor.read()
        return None if sample is None else float(sample.counts)

    return read


def read_signing_key(path: Path) -> bytes:
    """The 32-byte MAVLink 2 signing key from a file of 64 hex digits (never echoed)."""
    digits = path.read_text(encoding="ascii", errors="replace").strip()
    if len(digits) != 64 or not set(digits) <= set("0123456789abcdefABCDEF"):
        raise ValueError(f"{path}: must hold 64 hexadecimal digits, got {len(digits)} characters")
    return bytes.fromhex(digits)


def make_reader(spec: str) -> Callable[[], float | None]:
    kind, _, rest = spec.partition(":")
    if kind == "ads1115":
        return ads1115_reader(rest)
    if kind == "file":
        return file_reader(rest)
    if kind == "serial":
        return serial_reader(rest)
    raise ValueError(f"--adc: unknown source {spec!r} (ads1115:, serial:, file:)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--adc", required=True, help="ads1115:BUS:ADDR:CH | serial:DEV | file:PATH")
    parser.add_argument("--mavlink", default="udpout:127.0.0.1:14550", help="MAVLink endpoint")
    parser.add_argument("--system", type=int, default=1, help="the vehicle's system id")
    parser.add_argument("--rate-hz", type=float, default=25.0)
    parser.add_argument("--adc-max", type=int, default=4095, help="largest valid count")
    parser.add_argument("--count", type=int, default=0, help="stop after N messages (0: never)")
    parser.add_argument(
        "--signing-key-file",
        type=Path,
        help="MAVLink 2 signing: a file holding the 32-byte key as 64 hex digits (the rig's)",
    )
    args = parser.parse_args(argv)
    if not 1 <= args.system <= 254:
        parser.error("--system: must be 1..254 (255 is the GCS)")
    if not (math.isfinite(args.rate_hz) and 0.5 <= args.rate_hz <= 100.0):
        parser.error("--rate-hz: must be in 0.5..100")
    key: bytes | None = None
    if args.signing_key_file is not None:
        try:
            key = read_signing_key(args.signing_key_file)
        except (OSError, ValueError) as exc:
            parser.error(f"--signing-key-file: {exc}")
    try:
        read = make_reader(args.adc)
    except (ValueError, ImportError, OSError) as exc:
        parser.error(f"--adc: {exc}")
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(
        args.mavlink, source_system=args.system, source_component=MAV_COMP_ID_ONBOARD_COMPUTER
    )
    if key is not None:
        conn.setup_signing(key, sign_outgoing=True)
    period = 1.0 / args.rate_hz
    t0 = time.monotonic()
    next_t = t0
    sent = 0
    while args.count == 0 or sent < args.count:
        value = read()
        if value is not None and math.isfinite(value) and 0 <= value <= args.adc_max:
            boot_ms = int((time.monotonic() - t0) * 1000) & 0xFFFFFFFF
            conn.mav.named_value_float_send(boot_ms, FLEX_NAME, value)
            sent += 1
        next_t += period
        time.sleep(max(0.0, next_t - time.monotonic()))
    conn.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
