"""The flex sensor's calibration measured in the built-in plant (docs/flex-sensor.md's
procedure done in the simulator): on top of the plant and the scenario presets, so the sensor
model below them (:mod:`hardware.sim.flex`) needs neither.

``derive_plant_calibration()`` regenerates the numbers of ``controller.sensing``'s
``plant_flex_calibration()``.
"""

from __future__ import annotations

import numpy as np

from controller.sensing import FlexCalibration, FlexChain, fit_flex_calibration
from controller.signals import RovSetpoint
from hardware.sim.params import FlexSensorParams, ScriptedCommand
from hardware.sim.plant import Plant
from hardware.sim.scenario import section_3_3

# Steady drag states of the built-in plant used for the plant calibration: the whole system
# (feeder and ROV) translates at each speed through still water, so the V-system sits in the
# steady state of Section 2.3 with a constant cable length (0 m/s = the rest V).
PLANT_CALIBRATION_SPEEDS_M_S = (0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.5)


def plant_calibration_points(
    speeds_m_s: tuple[float, ...] = PLANT_CALIBRATION_SPEEDS_M_S,
    seed: int = 0,
    settle_s: float = 10.0,
    average_s: float = 2.0,
    tick_s: float = 0.04,
    flex: FlexSensorParams | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(signal_ohm, true gap_m) pairs measured in the built-in plant (hardware.sim.plant) in
    the Section 3.3 set-up (ROV 4 m out at 0.5 m depth, 10 m of cable): for each speed the feeder
    and the ROV move together at that speed; after ``settle_s`` the chain's centred signal and
    the plant's true gap are averaged over ``average_s``, read at the ``tick_s`` control rate.
    This is the operator's procedure of docs/flex-sensor.md done in the simulator."""
    params = flex if flex is not None else FlexSensorParams()
    signals: list[float] = []
    gaps: list[float] = []
    n_ticks = round((settle_s + average_s) / tick_s)
    n_settle = round(settle_s / tick_s)
    for v in speeds_m_s:
        scenario = section_3_3(
            flex=params,
            feeder_velocity_m_s=(v, 0.0, 0.0),
            rov_script=(ScriptedCommand(0.0, RovSetpoint(v, 0.5, 0.0)),),
        )
        plant = Plant(scenario, np.random.default_rng(seed))
        chain = FlexChain(params.chain_config())
        s_acc: list[float] = []
        g_acc: list[float] = []
        last_seq = -1
        for i in range(1, n_ticks + 1):
            plant.advance_to(i * tick_s)
            sample = plant.flex_sample()
            if sample is None or sample.seq == last_seq:
                continue
            last_seq = sample.seq
            reading = chain.update(sample)
            gap = plant.true_gap_m
            if i > n_settle and reading.signal_ohm is not None and gap is not None:
                s_acc.append(reading.signal_ohm)
                g_acc.append(gap)
        if not s_acc:
            raise RuntimeError(f"no valid flex readings at {v} m/s")
        signals.append(float(np.mean(s_acc)))
        gaps.append(float(np.mean(g_acc)))
    return np.array(signals), np.array(gaps)


def derive_plant_calibration(seed: int = 0) -> FlexCalibration:
    """How controller.sensing's ``plant_flex_calibration()`` is generated: the cubic fit of
    :func:`plant_calibration_points` with the defaults (takes a few seconds)."""
    signals, gaps = plant_calibration_points(seed=seed)
    return fit_flex_calibration(signals, gaps)
