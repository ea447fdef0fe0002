"""scripts/firmware.sh build and hil (issue 13): the sketch on the real toolchain within the Uno's
flash and RAM, and the whole loop closed through the emulated board by `tetherctl serve`."""

from __future__ import annotations

import json
import re

import pytest

from app.cli.firmware_hil import run
from hardware.firmware.hil.board import BUILD_DIR, ELF, HARNESS


def test_build_reports_flash_and_ram_within_the_uno(firmware: str) -> None:
    line = next(x for x in firmware.splitlines() if x.startswith("feeder_board.elf:"))
    m = re.search(r"flash (\d+) B of 32768 B .* RAM (\d+) B of 2048 B", line)
    assert m, line
    size = json.loads((BUILD_DIR / "size.json").read_text())
    assert size["flash_bytes"] == int(m[1]) and size["ram_bytes"] == int(m[2])
    assert 4000 < size["flash_bytes"] <= 0.9 * 32256  # a real build, and the script's own limit
    assert 200 < size["ram_bytes"] <= 0.9 * 2048
    assert (BUILD_DIR / "feeder_board.hex").read_text().startswith(":")


@pytest.mark.slow
def test_hil_closes_the_loop_through_the_firmware(firmware: str) -> None:
    del firmware
    r = run("linear", ELF, HARNESS)
    print(f"\nfirmware hil: {json.dumps(r)}")
    # on the MCU's clock, whatever the machine's load
    assert 250.0 < r["watchdog_ms"] <= 260.0
    assert r["rx_ring_dropped_bytes"] == 0 and r["feeder_frames_bad"] == 0
    # the loop and gap figures stand for the firmware only when the machine kept up (the
    # emulated MCU within 20 ms of the wall clock); on an overloaded one they are its load's
    if r["realtime_ok"]:
        assert r["ticks"] >= 0.95 * 41 * 25  # 25 Hz held over the 41 s trajectory
        assert r["in_band"] >= 0.80
    else:
        assert r["ticks"] >= 0.8 * 41 * 25
        assert r["in_band"] >= 0.5, "far below the in-process 90 %, even for a lagging emulator"
