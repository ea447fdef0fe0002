"""MAVLink 2 signing on the boat's link: with a key the ArduRover driver believes only packets
signed with it and signs everything it sends; the fake boat enforces its key likewise."""

from __future__ import annotations

import time

import pytest

from controller.signals import UsvTarget
from hardware.ardurover import ArduRoverUsv
from hardware.emulators.fake_ardurover import FakeArduRover
from tests.hardware.conftest import free_udp_port, wait_until

KEY = bytes(range(32))
OTHER_KEY = bytes(range(1, 33))


def test_signed_boat_is_believed_and_its_targets_are_signed() -> None:
    port = free_udp_port()
    drv = ArduRoverUsv(f"udpin:127.0.0.1:{port}", system_id=2, signing_key=KEY)
    drv.open()
    fake = FakeArduRover(f"udpout:127.0.0.1:{port}", system_id=2, signing_key=KEY).start()
    try:
        wait_until(lambda: drv.read() is not None, timeout_s=10.0, what="signed position")
        assert "MAVLink 2 signed" in drv.status().detail

        def taken() -> bool:
            drv.command(UsvTarget(3.0, 1.0))
            time.sleep(0.04)
            return bool(fake.accepted)

        wait_until(taken, timeout_s=5.0, what="signed target taken by the boat")
        assert fake.received and all(r.signed for r in fake.received)
        assert fake.rejected == 0 and drv.rejected.get("signature", 0) == 0
        assert KEY.hex() not in repr(drv.status())
    finally:
        fake.stop()
        drv.close()


@pytest.mark.parametrize("peer_key", [None, OTHER_KEY], ids=["unsigned", "wrong key"])
def test_an_unsigned_or_wrongly_signed_boat_is_never_believed(peer_key: bytes | None) -> None:
    port = free_udp_port()
    drv = ArduRoverUsv(f"udpin:127.0.0.1:{port}", system_id=2, signing_key=KEY)
    drv.open()
    fake = FakeArduRover(f"udpout:127.0.0.1:{port}", system_id=2, signing_key=peer_key).start()
    try:
        wait_until(lambda: drv.rejected.get("signature", 0) >= 20, timeout_s=10.0, what="refused")
        assert not drv.detected and drv.read() is None
        assert fake.received == []  # listening and undetected: tetherctl says nothing
    finally:
        fake.stop()
        drv.close()


def test_the_boat_refuses_an_unsigned_tetherctl() -> None:
    """A keyed boat refuses unsigned targets (as ArduPilot does on a signed network link)."""
    port = free_udp_port()
    drv = ArduRoverUsv(f"udpin:127.0.0.1:{port}", system_id=2)
    drv.open()
    fake = FakeArduRover(f"udpout:127.0.0.1:{port}", system_id=2, signing_key=KEY).start()
    try:
        wait_until(lambda: drv.read() is not None, timeout_s=10.0, what="position")

        def refused() -> bool:
            drv.command(UsvTarget(3.0, 1.0))
            time.sleep(0.04)
            return fake.rejected >= 3

        wait_until(refused, timeout_s=6.0, what="unsigned packets refused by the boat")
        assert fake.accepted == [] and fake.received == []
    finally:
        fake.stop()
        drv.close()
