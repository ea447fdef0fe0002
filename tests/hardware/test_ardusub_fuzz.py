"""Any float in any telemetry field (NaN, inf, huge), packed and parsed as real MAVLink 2 bytes,
never raises in the ArduSub driver and never reaches the core as a non-finite number."""

from __future__ import annotations

import math
import os
from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.ardusub import ArduSubVehicle
from hardware.mavlink import SINGLE_LINK, load_mavutil

EXAMPLES = int(os.environ.get("TETHERCTL_FUZZ_EXAMPLES", "800")) // 2

# the fields the driver uses, by message kind below (the others are ignored, not validated)
USED_FIELDS = {0: (2,), 1: (1, 2, 3), 2: (2, 3, 4), 3: (0,), 4: (0,)}
anyfloat = st.floats(allow_nan=True, allow_infinity=True, width=32)


def wire(mav: Any, msg: Any) -> Any:
    """Pack with the sender's MAVLink object and parse back: what the driver would receive."""
    mavutil = load_mavutil()
    parser = mavutil.mavlink.MAVLink(None)
    parser.robust_parsing = True
    return parser.parse_buffer(msg.pack(mav))[0]


@settings(max_examples=EXAMPLES, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 6), st.lists(anyfloat, min_size=7, max_size=7)),
                min_size=1, max_size=12))  # fmt: skip
def test_random_telemetry_values(messages: list[tuple[int, list[float]]]) -> None:
    mavutil = load_mavutil()
    ml = mavutil.mavlink
    ap = ml.MAVLink(None, srcSystem=1, srcComponent=1)
    companion = ml.MAVLink(None, srcSystem=1, srcComponent=191)
    clock = [10.0]
    drv = ArduSubVehicle("udpin:127.0.0.1:1", clock=lambda: clock[0])  # never opened
    drv._on_message(
        wire(ap, ml.MAVLink_heartbeat_message(12, 3, 129, 2, 4, 3)), SINGLE_LINK, clock[0]
    )
    bad_inputs = 0
    for kind, v in messages:
        clock[0] += 0.01
        if kind == 0:
            msg, src = ml.MAVLink_attitude_message(0, v[0], v[1], v[2], v[3], v[4], v[5]), ap
        elif kind == 1:
            msg, src = ml.MAVLink_vfr_hud_message(v[0], v[1], 0, 0, v[2], v[3]), ap
        elif kind == 2:
            msg, src = ml.MAVLink_local_position_ned_message(0, *v[:6]), ap
        elif kind == 3:
            msg, src = ml.MAVLink_scaled_pressure2_message(0, v[0], v[1], 0, 0), ap
        elif kind == 4:
            msg, src = ml.MAVLink_named_value_float_message(0, b"FLEX", v[0]), companion
        elif kind == 5:
            msg, src = ml.MAVLink_named_value_float_message(0, b"OTHER", v[0]), companion
        else:
            msg, src = ml.MAVLink_heartbeat_message(12, 3, 129, 2, 4, 3), ap
        used = USED_FIELDS.get(kind, ())
        bad_inputs += sum(1 for i in used if not math.isfinite(v[i]))
        drv._on_message(wire(src, msg), SINGLE_LINK, clock[0])
        tel = drv.read()
        if tel is not None:
            for value in (tel.speed_m_s, tel.depth_m, tel.yaw_rad, tel.surge_thrust):
                assert value is None or math.isfinite(value)
            if tel.yaw_rad is not None:
                assert -math.pi <= tel.yaw_rad <= math.pi
            if tel.speed_m_s is not None:
                assert abs(tel.speed_m_s) <= 20.0 * math.sqrt(2) + 1e-9
        flex = drv.read_flex()
        if flex is not None:
            assert 0 <= flex.counts <= flex.adc_max
    if bad_inputs:
        assert sum(drv.rejected.values()) >= 1
