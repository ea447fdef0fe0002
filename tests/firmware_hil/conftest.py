"""Fixtures of the HIL tests: the real firmware built with avr-gcc and Debian's Arduino core,
on simavr's ATmega328P, with the simulated plant's feeder behind it (issue 13).

No skip when the AVR tools are missing: CI installs them (scripts/system-deps.sh), and a
missing toolchain must fail these tests loudly, not hide them."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import pytest

from hardware.emulators.world import Emulators, build_emulators, tank_scenario
from hardware.firmware.hil.board import HilBoard, PlantCoupling, build, start_plant_board
from tests.hardware.conftest import free_udp_port


@pytest.fixture(scope="session")
def firmware() -> str:
    """scripts/firmware.sh build (fails the tests, with the reason, if the tools are missing)."""
    return build()


@dataclass
class PlantRig:
    emus: Emulators
    udp_port: int  # where the fake ArduSub sends (the rig file's udpin port)


@pytest.fixture(scope="module")
def plant_rig(firmware: str) -> Iterator[PlantRig]:
    """The tank plant stepped in real time with the fake ArduSub on UDP (no board emulator:
    the firmware is the board)."""
    del firmware
    port = free_udp_port()
    emus = build_emulators(
        feeder=False, rov_url=f"udpout:127.0.0.1:{port}", use_plant=True, scenario=tank_scenario()
    )
    assert emus.world is not None, "hardware.sim is part of this build"
    emus.start()
    try:
        yield PlantRig(emus, port)
    finally:
        emus.stop()


@pytest.fixture
def hil(plant_rig: PlantRig) -> Iterator[tuple[HilBoard, PlantCoupling]]:
    """A freshly powered-up board (new harness process) on the shared plant."""
    board, coupling = start_plant_board(plant_rig.emus.world)
    try:
        yield board, coupling
    finally:
        coupling.stop()
        board.close()
