"""The flex sensor against the built-in plant (hardware.sim.plant): a calibration made from
plant data recovers the plant's true gap within 2 cm (issue 4, section 1), and the stored
plant calibration (controller.sensing.plant_flex_calibration) still matches the plant."""

from __future__ import annotations

import numpy as np
import pytest

from controller.sensing import (
    FlexCalibration,
    FlexChain,
    default_flex_calibration,
    fit_flex_calibration,
    plant_flex_calibration,
)
from controller.signals import RovSetpoint
from hardware.sim.calibration import plant_calibration_points
from hardware.sim.params import FlexSensorParams, ScriptedCommand
from hardware.sim.plant import Plant
from hardware.sim.scenario import section_3_3

# validation states: speeds between the calibration speeds, another noise seed
VALIDATION_SPEEDS_M_S = (0.12, 0.22, 0.35, 0.45, 0.7, 0.9, 1.2)


@pytest.fixture(scope="module")
def plant_points() -> tuple[np.ndarray, np.ndarray]:
    return plant_calibration_points(seed=0)


def drag_state_readings(
    params: FlexSensorParams, speeds_m_s: tuple[float, ...]
) -> list[tuple[float, float, float]]:
    """(speed, true gap, centred signal) for every reading after 10 s in each steady state
    (feeder and ROV moving together at the speed; 0 = the rest V), seed 1."""
    out: list[tuple[float, float, float]] = []
    for v in speeds_m_s:
        plant = Plant(
            section_3_3(
                flex=params,
                feeder_velocity_m_s=(v, 0.0, 0.0),
                rov_script=(ScriptedCommand(0.0, RovSetpoint(v, 0.5, 0.0)),),
            ),
            np.random.default_rng(1),
        )
        chain = FlexChain(params.chain_config())
        last = -1
        for i in range(1, 301):  # 12 s at the 25 Hz control tick
            plant.advance_to(i * 0.04)
            s = plant.flex_sample()
            if s is None or s.seq == last:
                continue
            last = s.seq
            r = chain.update(s)
            gap = plant.true_gap_m
            assert r.valid and r.signal_ohm is not None and gap is not None
            if i * 0.04 > 10.0:
                out.append((v, gap, r.signal_ohm))
    return out


@pytest.fixture(scope="module")
def validation_readings() -> list[tuple[float, float, float]]:
    return drag_state_readings(FlexSensorParams(), VALIDATION_SPEEDS_M_S)


def _worst_error_m(cal: FlexCalibration, readings: list[tuple[float, float, float]]) -> float:
    return max(abs(cal.gap_m(cal.trim(s)) - g) for _, g, s in readings)


def test_plant_states_span_the_working_range(plant_points: tuple[np.ndarray, np.ndarray]) -> None:
    signals, gaps = plant_points
    assert gaps.min() < 0.2 and gaps.max() > 1.15  # rest V .. nearly stretched
    # the gap rises with the speed and the bend (signal) falls: one-to-one (Section 3.1)
    assert np.all(np.diff(gaps) > 0.0) and np.all(np.diff(signals) < 0.0)


def test_calibration_from_plant_data_recovers_the_true_gap_within_2_cm(
    plant_points: tuple[np.ndarray, np.ndarray],
    validation_readings: list[tuple[float, float, float]],
) -> None:
    cal = fit_flex_calibration(*plant_points)
    assert cal.rms_residual_m < 0.01
    gaps = [g for _, g, _ in validation_readings]
    assert min(gaps) < 0.3 and max(gaps) > 1.1
    assert _worst_error_m(cal, validation_readings) < 0.02


def test_stored_plant_calibration_still_matches_the_plant(
    plant_points: tuple[np.ndarray, np.ndarray],
    validation_readings: list[tuple[float, float, float]],
) -> None:
    stored = plant_flex_calibration()
    assert _worst_error_m(stored, validation_readings) < 0.02
    signals, gaps = plant_points
    err = [
        abs(stored.gap_m(stored.trim(float(s))) - float(g))
        for s, g in zip(signals, gaps, strict=True)
    ]
    assert max(err) < 0.015


def test_geometric_default_is_off_in_the_plant(
    validation_readings: list[tuple[float, float, float]],
) -> None:
    # the cable's bending stiffness curves it over the sensor span, so the plant's bend at a
    # small gap is well below the straight-arm geometry's: the geometric default reads high
    assert _worst_error_m(default_flex_calibration(), validation_readings) > 0.05


def test_simulated_rig_chain_config_matches_the_plant_for_another_sensor() -> None:
    # what app.runtime uses for the simulated rig: the sensor's own chain_config()
    soft = FlexSensorParams(flat_resistance_ohm=12_000.0, gain_ohm_per_rad=2_000.0)
    cal = soft.chain_config().calibration
    readings = drag_state_readings(soft, (0.0, 0.22, 0.45, 0.9))
    assert _worst_error_m(cal, readings) < 0.02
