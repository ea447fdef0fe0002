"""The gap target uses the ROV's speed through the water when it is known (issue 14: with a
moving feeder and currents, over-ground speed is not what shapes the V-system): the target is
the steady-state model at the water speed; without one, at the surge speed as before."""

from __future__ import annotations

import pytest

from controller.commands import Mode, SetMode
from controller.config import ControllerConfig
from controller.signals import FeederFeedback, FlexSample, SpeedSource, VehicleTelemetry
from controller.step import FeederController, TickInputs
from tests.doubles import SettableGap
from tests.unit.test_step import LinearModel


def target_after(water_speed_m_s: float | None, over_ground_m_s: float = 0.0) -> float:
    c = FeederController(ControllerConfig(), LinearModel(), SettableGap(0.7))
    out = None
    for k in range(250):  # 10 s: the shaped target settles (tau 1.5 s)
        t = k * 0.04
        veh = VehicleTelemetry(
            t, k, over_ground_m_s, SpeedSource.MEASURED, 2.0, 0.0, water_speed_m_s=water_speed_m_s
        )
        out = c.tick(
            TickInputs(
                t,
                FeederFeedback(t, k, 5000, 0.0, 0.0, 0.1, 12.0),
                FlexSample(t, k, 2000),
                veh,
                (SetMode(Mode.GAP),) if k == 0 else (),
            )
        )
    assert out is not None and out.status.target_gap_m is not None
    return out.status.target_gap_m


def test_hovering_in_a_current_targets_the_streamed_v() -> None:
    # over ground 0 m/s, through the water 0.3 m/s: the model at 0.3 (0.5 + 0.5 * 0.3)
    assert target_after(0.3, over_ground_m_s=0.0) == pytest.approx(0.65, abs=0.01)


def test_without_a_water_speed_the_surge_speed_as_before() -> None:
    assert target_after(None, over_ground_m_s=0.3) == pytest.approx(0.65, abs=0.01)
    assert target_after(None, over_ground_m_s=0.0) == pytest.approx(0.5, abs=0.01)
