"""ArduSub's and MAVLink's conventions for what tetherctl publishes (issue 11), with real
MAVLink bytes over UDP on 127.0.0.1: WINCH_STATUS.tension in kg, the status flags from the
feeder's real state, the board's voltage and current, the vehicle's own system id."""

from __future__ import annotations

import math
from typing import Any

import pytest

from controller.signals import TetherStatus
from hardware.ardusub import (
    NAMED_VALUES,
    WINCH_STATUS_CLUTCH_ENGAGED,
    WINCH_STATUS_FULLY_RETRACTED,
    WINCH_STATUS_HEALTHY,
    WINCH_STATUS_LOCKED,
    WINCH_STATUS_MOVING,
    WINCH_STATUS_RETRACTING,
    ArduSubVehicle,
)
from hardware.emulators.fake_ardusub import FakeArduSub, KinematicRov
from hardware.mavlink import MAV_COMP_ID_WINCH, load_mavutil
from tests.hardware.conftest import free_udp_port, wait_until

G = 9.80665


def test_flag_values_are_mavlinks() -> None:
    """MAV_WINCH_STATUS_FLAG of MAVLink's common.xml (pymavlink's copy may be older)."""
    assert (WINCH_STATUS_HEALTHY, WINCH_STATUS_FULLY_RETRACTED, WINCH_STATUS_MOVING) == (1, 2, 4)
    assert (WINCH_STATUS_CLUTCH_ENGAGED, WINCH_STATUS_LOCKED, WINCH_STATUS_RETRACTING) == (
        8,
        16,
        256,
    )
    enum = load_mavutil().mavlink.enums["MAV_WINCH_STATUS_FLAG"]
    for value in (1, 2, 4, 8):
        assert value in enum


def status(**kw: Any) -> TetherStatus:
    base: dict[str, Any] = {
        "t_s": 0.0,
        "length_m": 12.5,
        "line_speed_m_s": 0.0,
        "gap_m": 0.8,
        "tension_estimate_n": 19.6133,
        "healthy": True,
        "mode": "gap",
        "braked": False,
        "free_wheeling": False,
        "at_min_length": False,
        "supply_voltage_v": 15.2,
        "motor_current_a": 1.25,
    }
    return TetherStatus(**(base | kw))


@pytest.fixture(scope="module")
def vehicle() -> Any:
    """tetherctl's driver and a fake ArduSub whose system id is 7 (not the default 1)."""
    port = free_udp_port()
    drv = ArduSubVehicle(f"udpin:127.0.0.1:{port}", publish_hz=50.0)
    drv.open()
    fake = FakeArduSub(f"udpout:127.0.0.1:{port}", KinematicRov(), system_id=7).start()
    wait_until(lambda: drv.vehicle_id == (7, 1), what="detection of system 7")
    yield drv, fake
    fake.stop()
    drv.close()


def winch_status_for(vehicle: Any, s: TetherStatus) -> Any:
    drv, fake = vehicle
    n = len(fake.received_of("WINCH_STATUS"))

    def sent() -> bool:
        drv.publish(s)
        return len(fake.received_of("WINCH_STATUS")) > n + 1

    wait_until(sent, what="WINCH_STATUS at the vehicle")
    return fake.received_of("WINCH_STATUS")[-1]


def test_tension_in_kg_voltage_current_from_the_board_and_the_vehicles_system_id(
    vehicle: Any,
) -> None:
    ws = winch_status_for(vehicle, status())
    assert ws.fields["tension"] == pytest.approx(19.6133 / G)  # 2 kg: MAVLink's unit
    assert ws.fields["voltage"] == pytest.approx(15.2)
    assert ws.fields["current"] == pytest.approx(1.25)
    assert (ws.src_system, ws.src_component) == (7, MAV_COMP_ID_WINCH)  # adopted
    _, fake = vehicle
    assert all(r.src_system == 7 for r in fake.received if r.src_component == MAV_COMP_ID_WINCH)
    unknown = winch_status_for(vehicle, status(supply_voltage_v=None, motor_current_a=None))
    assert math.isnan(unknown.fields["voltage"]) and math.isnan(unknown.fields["current"])


@pytest.mark.parametrize(
    ("state", "flags"),
    [
        ({}, WINCH_STATUS_HEALTHY),
        ({"line_speed_m_s": 0.3}, WINCH_STATUS_HEALTHY | WINCH_STATUS_MOVING),  # paying out
        (
            {"line_speed_m_s": -0.3},
            WINCH_STATUS_HEALTHY | WINCH_STATUS_MOVING | WINCH_STATUS_RETRACTING,
        ),
        ({"braked": True}, WINCH_STATUS_HEALTHY | WINCH_STATUS_LOCKED),
        ({"free_wheeling": True}, WINCH_STATUS_HEALTHY | WINCH_STATUS_CLUTCH_ENGAGED),
        (
            {"at_min_length": True, "length_m": 1.0, "braked": True},
            WINCH_STATUS_HEALTHY | WINCH_STATUS_FULLY_RETRACTED | WINCH_STATUS_LOCKED,
        ),
        ({"healthy": False, "braked": True}, WINCH_STATUS_LOCKED),
    ],
)
def test_status_flags_follow_the_feeder(vehicle: Any, state: dict[str, Any], flags: int) -> None:
    ws = winch_status_for(vehicle, status(**state))
    assert ws.fields["status"] == flags
    assert ws.fields["speed"] == pytest.approx(state.get("line_speed_m_s", 0.0))


def test_named_value_float_names_are_documented() -> None:
    from tests.packaging.test_dockerfile import ROOT

    doc = (ROOT / "docs" / "feeder-protocol.md").read_text(encoding="utf-8")
    for name in NAMED_VALUES:
        assert len(name) <= 10  # NAMED_VALUE_FLOAT.name is char[10]
        assert f"`{name}`" in doc, name
