"""MAVLink 2 signing over real UDP on 127.0.0.1: with a key, the ArduSub driver believes only
packets signed with it, signs what it sends, and the fake ArduSub does the same (issue 10)."""

from __future__ import annotations

import hashlib
from typing import Any

import pytest

from controller.signals import FlexSample, TetherStatus
from hardware.ardusub import ArduSubVehicle
from hardware.emulators.fake_ardusub import FakeArduSub, KinematicRov
from hardware.interfaces import LinkState
from hardware.mavlink import load_mavutil
from tests.hardware.conftest import free_udp_port, wait_until

KEY = hashlib.sha256(b"tetherctl test passphrase").digest()  # MAVProxy's passphrase -> key
OTHER_KEY = hashlib.sha256(b"someone else").digest()


class FlexRov(KinematicRov):
    """The kinematic ROV with a flex sensor: FLEX is sent by the companion component."""

    def flex(self) -> FlexSample | None:
        return FlexSample(t_s=self.t_s, seq=1, counts=1234, adc_max=4095)


def _peer(port: int, key: bytes | None) -> Any:
    """A scripted vehicle (system 1, autopilot) sending to ``port``, signing with ``key``."""
    conn = load_mavutil().mavlink_connection(
        f"udpout:127.0.0.1:{port}", source_system=1, source_component=1
    )
    if key is not None:
        conn.setup_signing(key, sign_outgoing=True)
    return conn


def test_signed_vehicle_is_believed_and_tetherctl_signs_what_it_sends() -> None:
    port = free_udp_port()
    drv = ArduSubVehicle(f"udpin:127.0.0.1:{port}", signing_key=KEY, publish_hz=50.0)
    drv.open()
    fake = FakeArduSub(f"udpout:127.0.0.1:{port}", FlexRov(), signing_key=KEY).start()
    try:
        wait_until(lambda: drv.vehicle_id == (1, 1), what="signed vehicle detected")
        wait_until(lambda: drv.read_flex() is not None, what="signed FLEX from the companion")
        assert drv.read_flex().counts == 1234  # type: ignore[union-attr]
        wait_until(lambda: (t := drv.read()) is not None and t.depth_m is not None)
        assert drv.read().depth_m == pytest.approx(1.5)  # type: ignore[union-attr]
        assert "signed" in drv.status().detail
        assert KEY.hex() not in drv.status().detail

        def published() -> bool:
            drv.publish(TetherStatus(0.0, 7.0, 0.1, 0.5, None, True, "gap"))
            return bool(fake.received_of("WINCH_STATUS"))

        wait_until(published, what="signed WINCH_STATUS accepted by the vehicle")
        assert all(r.signed for r in fake.received)
        assert fake.rejected == 0 and drv.rejected.get("signature", 0) == 0
    finally:
        fake.stop()
        drv.close()


@pytest.mark.parametrize("peer_key", [None, OTHER_KEY], ids=["unsigned", "wrong key"])
def test_unsigned_or_wrongly_signed_packets_are_refused(peer_key: bytes | None) -> None:
    port = free_udp_port()
    drv = ArduSubVehicle(f"udpin:127.0.0.1:{port}", signing_key=KEY)
    drv.open()
    peer = _peer(port, peer_key)
    try:

        def beat() -> bool:
            peer.mav.heartbeat_send(12, 3, 129, 2, 4)
            peer.mav.vfr_hud_send(0.0, 3.0, 0, 0, -50.0, 0.0)
            return drv.rejected.get("signature", 0) >= 20

        wait_until(beat, what="20 refused packets")
        assert drv.vehicle_id is None and drv.read() is None
        assert drv.status().state == LinkState.CONNECTING
        # the same vehicle signing with the key is believed at once
        good = _peer(port, KEY)
        try:

            def signed_beat() -> bool:
                good.mav.heartbeat_send(12, 3, 129, 2, 4)
                return drv.vehicle_id == (1, 1)

            wait_until(signed_beat, what="signed heartbeat detected")
        finally:
            good.close()
    finally:
        peer.close()
        drv.close()


def test_the_fake_vehicle_refuses_an_unsigned_tetherctl() -> None:
    """The emulator enforces its key as ArduSub does on a signed (non-USB) link."""
    port = free_udp_port()
    drv = ArduSubVehicle(f"udpout:127.0.0.1:{port}", publish_hz=20.0)  # no key
    fake = FakeArduSub(f"udpin:127.0.0.1:{port}", KinematicRov(), signing_key=KEY).start()
    drv.open()
    try:

        def published() -> bool:
            drv.publish(TetherStatus(0.0, 7.0, 0.1, 0.5, None, True, "gap"))
            return fake.rejected >= 3

        wait_until(published, timeout_s=6.0, what="unsigned packets refused by the vehicle")
        assert fake.received == []
    finally:
        drv.close()
        fake.stop()


def test_a_signing_key_must_be_32_bytes() -> None:
    with pytest.raises(ValueError, match="32 bytes"):
        ArduSubVehicle("udpin:127.0.0.1:14550", signing_key=b"short")
