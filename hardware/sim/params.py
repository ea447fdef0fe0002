"""Every parameter record of the simulated plant, in one module that the models build on:
the feeder's motor, the prescribed-motion vehicle, the BlueROV2-like vehicle
(:mod:`hardware.sim.rov` documents its coefficients), the flex sensor (:mod:`hardware.sim.flex`
documents its characteristic), and :class:`PlantScenario`, which composes them with every
physical and numerical parameter of the plant (issue 3) and validates itself: a bad value
raises :class:`ScenarioError` naming the key and its allowed range (:data:`RANGES`).

World frame (all plant code): x forward (away from the feeder), y to the right, z DOWN with the
water surface at z = 0 (depth_m = z); yaw positive to the right (clockwise seen from above), as
ArduSub. The feeder is at the origin, on the surface, by default.

Layering of hardware/sim (imports go one way, down this list): kernels, vehicle -> params ->
feeder, kinematic, rov, flex, tether, usv -> plant -> rig, calibration; scenario (presets and
TOML) -> params.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass, field, fields
from typing import Literal

import numpy as np

from controller.params import FeederParams, VSystemParams
from controller.sensing import (
    FlexCalibration,
    FlexChainConfig,
    fit_flex_calibration,
    plant_flex_calibration,
)
from controller.signals import RovCommand, RovSetpoint, RovThrust


class ScenarioError(ValueError):
    """A bad scenario value; the message names the key and the allowed range (one line)."""


Vec3 = tuple[float, float, float]

_SHOWN_CHARS = 40


def shown(value: object) -> str:
    """``repr(value)`` cut to a few dozen characters, for one-line messages (a scenario file
    can hold a 100 kB string where a number belongs)."""
    text = repr(value)
    return text if len(text) <= _SHOWN_CHARS else text[: _SHOWN_CHARS - 3] + "..."


# ------------------------------------------------------------------------------------------
# the feeder's motor and the prescribed-motion vehicle
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class FeederMotorParams:
    """The feeder's DC motor and board (the paper gives none of these: a small rig's values).

    Line dynamics: ``m_eff dv/dt = F_stall (pwm - v / v_max) + T - T_1c sign(v)`` with
    ``m_eff = tau F_stall / v_max`` (first-order speed response of time constant tau at no
    load; the line tension T is the load). Current ``i = F_motor R / k_t + i_0 sign(v)``.

    Unpowered (driver disabled, Section 4.3's "feeder is not powered") the line back-drives
    the gearbox and the motor: ``backdrive_coulomb_n + backdrive_viscous_n_s_m |v|`` resist on
    top of T_1c. The paper gives no value; 2 N + 5 N/(m/s) is an estimate for a small geared
    DC motor (about 13 % of the 15 N stall force to turn the gearbox backwards; no electrical
    braking with the terminals open). :func:`section_3_3` sets both to 0: the simulated feeder
    of Section 3.3 resists with T_1c alone, the steady-state model's assumption.
    """

    time_constant_s: float = 0.08
    stall_force_n: float = 15.0  # line force at full duty, zero speed
    torque_constant_n_m_a: float = 0.12  # at the wheel (gearbox included)
    no_load_current_a: float = 0.15
    supply_voltage_v: float = 12.0
    supply_resistance_ohm: float = 0.05  # battery + wiring: the voltage sags with current
    feedback_rate_hz: float = 50.0  # FeederFeedback samples per second
    backdrive_coulomb_n: float = 2.0  # unpowered: back-driven gearbox (estimate, see above)
    backdrive_viscous_n_s_m: float = 5.0  # unpowered: N per m/s of line speed (estimate)


@dataclass(frozen=True, slots=True)
class KinematicVehicleParams:
    """The prescribed-motion vehicle (hardware.sim.kinematic): follows the commanded surge
    speed with a bounded acceleration (Section 3.3: 0.4 m/s reached after 1.3 s), depth and yaw
    with bounded rates; the tether force is recorded but does not move it."""

    surge_accel_m_s2: float = 0.4 / 1.3
    max_speed_m_s: float = 1.5  # RovThrust surge = 1 maps to this speed
    heave_speed_m_s: float = 0.3
    yaw_rate_rad_s: float = 0.6
    attachment_x_m: float = -0.23  # body frame: left side of the back
    attachment_y_m: float = -0.20
    attachment_z_m: float = 0.0


# ------------------------------------------------------------------------------------------
# the BlueROV2-like vehicle (hardware.sim.rov)
# ------------------------------------------------------------------------------------------

KGF_N = 9.80665
_C45 = math.sqrt(0.5)

# Unit thrust directions (body x, y) of the four horizontal thrusters (von Benzon 2022, eq. 14):
# 1 front-right, 2 front-left, 3 rear-right, 4 rear-left. Sign pattern (x, y) of their positions.
_H_POS_SIGNS = ((1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0))
_H_DIRS = ((_C45, -_C45), (_C45, _C45), (-_C45, -_C45), (-_C45, _C45))
# Vertical thrusters 5..8: positions (+-x, +-y), thrust direction along body z (+1 = down).


def _check_finite(name: str, value: float) -> None:
    if not math.isfinite(value):
        raise ValueError(f"{name}: must be finite, got {value!r}")


@dataclass(frozen=True, slots=True)
class RovParams:
    """Every coefficient of the simulated vehicle (defaults: BlueROV2 Heavy; the sources are
    in the module docstring of :mod:`hardware.sim.rov`)."""

    # rigid body and added mass (von Benzon 2022 Table A1)
    mass_kg: float = 13.5
    inertia_yaw_kg_m2: float = 0.37
    added_mass_surge_kg: float = 6.36
    added_mass_sway_kg: float = 7.12
    added_mass_heave_kg: float = 18.68
    added_inertia_yaw_kg_m2: float = 0.222
    # damping (Wu 2018 via von Benzon 2022)
    damping_linear_surge_n_s_m: float = 13.7
    damping_linear_sway_n_s_m: float = 0.0
    damping_linear_heave_n_s_m: float = 33.0
    damping_linear_yaw_n_m_s_rad: float = 0.0
    damping_quadratic_surge_n_s2_m2: float = 141.0
    damping_quadratic_sway_n_s2_m2: float = 217.0
    damping_quadratic_heave_n_s2_m2: float = 190.0
    damping_quadratic_yaw_n_m_s2_rad2: float = 1.5
    # buoyancy minus weight; positive = floats up ("slightly positive", trimmed vehicle)
    net_buoyancy_n: float = 1.0
    # thrusters (T200 at 14 V) and their layout
    thruster_max_forward_n: float = 4.52 * KGF_N
    thruster_max_reverse_n: float = 3.52 * KGF_N
    thruster_full_power_w: float = 290.0
    thruster_power_exponent: float = 1.5
    horizontal_thruster_x_m: float = 0.156
    horizontal_thruster_y_m: float = 0.111
    vertical_thruster_x_m: float = 0.120
    vertical_thruster_y_m: float = 0.218
    # tether attachment in the body frame: left side of the back
    attachment_x_m: float = -0.23
    attachment_y_m: float = -0.20
    attachment_z_m: float = 0.0
    # the vehicle's own loops (RovSetpoint: PID speed, PD depth and yaw)
    surge_kp_n_s_m: float = 60.0
    surge_ki_n_m: float = 200.0
    surge_kd_n_s2_m: float = 0.0
    sway_kp_n_s_m: float = 60.0
    sway_ki_n_m: float = 200.0
    sway_kd_n_s2_m: float = 0.0
    depth_kp_n_m: float = 150.0
    depth_kd_n_s_m: float = 80.0
    yaw_kp_n_m_rad: float = 9.5
    yaw_kd_n_m_s_rad: float = 4.3
    # RovThrust interpretation: the fraction is the pilot's joystick command; ArduSub scales it
    # by its pilot gain (JS_GAIN_DEFAULT 0.5) before the thrusters see it (module doc)
    pilot_gain: float = 0.5
    thrust_command_exponent: float = 1.0  # body demand = sign(g c) |g c|^e of the axis maximum
    thrust_yaw_mode: Literal["rate", "moment"] = "rate"
    thrust_yaw_rate_full_rad_s: float = math.radians(202.5)
    yaw_rate_kp_n_m_s_rad: float = 5.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "thrust_yaw_mode":
                if value not in ("rate", "moment"):
                    raise ValueError(
                        f"thrust_yaw_mode: must be 'rate' or 'moment', got {shown(value)}"
                    )
                continue
            if not isinstance(value, int | float) or isinstance(value, bool):
                raise ValueError(f"{f.name}: must be a number, got {shown(value)}")
            _check_finite(f.name, float(value))
        positive = (
            "mass_kg",
            "inertia_yaw_kg_m2",
            "thruster_max_forward_n",
            "thruster_max_reverse_n",
            "thruster_power_exponent",
            "horizontal_thruster_x_m",
            "horizontal_thruster_y_m",
            "vertical_thruster_x_m",
            "vertical_thruster_y_m",
            "thrust_command_exponent",
            "thrust_yaw_rate_full_rad_s",
        )
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        non_negative = [
            f.name
            for f in fields(self)
            if f.name.startswith(("added_", "damping_", "surge_k", "sway_k", "depth_k", "yaw_k"))
        ] + ["thruster_full_power_w", "yaw_rate_kp_n_m_s_rad"]
        for name in non_negative:
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)!r}")
        if self.damping_linear_surge_n_s_m + self.damping_quadratic_surge_n_s2_m2 <= 0.0:
            raise ValueError("damping_*_surge: surge needs some damping (linear or quadratic)")
        if abs(self.net_buoyancy_n) > 0.5 * self.mass_kg * 9.81:
            raise ValueError(
                f"net_buoyancy_n: must be within +-half the weight, got {self.net_buoyancy_n!r}"
            )
        if not 0.0 < self.pilot_gain <= 1.0:
            raise ValueError(f"pilot_gain: must be in (0, 1], got {self.pilot_gain!r}")
        if not 0.1 <= self.thrust_command_exponent <= 3.0:
            raise ValueError(
                f"thrust_command_exponent: must be in [0.1, 3], got {self.thrust_command_exponent}"
            )
        for name in ("attachment_x_m", "attachment_y_m", "attachment_z_m"):
            if abs(getattr(self, name)) > 1.0:
                raise ValueError(
                    f"{name}: must be within 1 m of the centre, got {getattr(self, name)}"
                )

    # -- derived quantities --------------------------------------------------------------
    @property
    def yaw_arm_m(self) -> float:
        """Yaw moment arm of one 45-degree horizontal thruster."""
        return (self.horizontal_thruster_x_m + self.horizontal_thruster_y_m) * _C45

    def horizontal_allocation(self) -> np.ndarray:
        """3 x 4 configuration matrix: thrusts (N) -> body (X, Y, N)."""
        hx, hy = self.horizontal_thruster_x_m, self.horizontal_thruster_y_m
        cols = []
        for (sx, sy), (dx, dy) in zip(_H_POS_SIGNS, _H_DIRS, strict=True):
            px, py = sx * hx, sy * hy
            cols.append((dx, dy, px * dy - py * dx))
        return np.array(cols, dtype=float).T

    def axis_max(self) -> tuple[float, float, float, float]:
        """Largest pure surge force, sway force, yaw moment and heave force (all N / N.m) that
        the allocation can produce (the "100 %" of a RovThrust fraction)."""
        pinv = np.linalg.pinv(self.horizontal_allocation())
        out = []
        for k in range(3):
            t = pinv[:, k]
            out.append(min(self._limit_for(ti) / abs(ti) for ti in t if abs(ti) > 1e-12))
        # vertical: t_i = d_i Z / 4 -> two run forward, two reverse
        out.append(4.0 * min(self.thruster_max_forward_n, self.thruster_max_reverse_n))
        return out[0], out[1], out[2], out[3]

    def _limit_for(self, thrust: float) -> float:
        return self.thruster_max_forward_n if thrust >= 0.0 else self.thruster_max_reverse_n


# ------------------------------------------------------------------------------------------
# the flex sensor (hardware.sim.flex)
# ------------------------------------------------------------------------------------------

FLAT_RESISTANCE_OHM = 10_000.0  # data sheet: 10 kOhm +-30 %
SENSOR_LENGTH_M = 0.110  # Table 2


def _check(name: str, value: float, lo: float, hi: float) -> None:
    if not math.isfinite(value) or not lo <= value <= hi:
        raise ValueError(f"{name} must be finite and in {lo:g} .. {hi:g}, got {value!r}")


@dataclass(frozen=True, slots=True)
class FlexSensorParams:
    """The flex sensor, its divider and ADC. Defaults: FS-L-0095-103-ST on a 10 kOhm divider
    from 3.3 V, 12-bit ratiometric ADC at 50 Hz, 40 ms transport delay."""

    length_m: float = SENSOR_LENGTH_M
    flat_resistance_ohm: float = FLAT_RESISTANCE_OHM
    gain_ohm_per_rad: float = FLAT_RESISTANCE_OHM / math.pi  # 2x flat at 180 deg (data sheet)
    gain_quadratic_ohm_per_rad2: float = 0.0  # nonlinear part: + q b^2
    noise_std_ohm: float = 10.0  # white noise on every sample (0.1 % of flat)
    drift_ohm_per_s: float = 0.0  # slow drift of the whole characteristic (temperature)
    divider_resistance_ohm: float = 10_000.0  # fixed resistor from the supply to the ADC node
    supply_v: float = 3.3  # divider supply = ADC reference (ratiometric)
    adc_bits: int = 12
    sample_rate_hz: float = 50.0
    transport_delay_s: float = 0.040

    def __post_init__(self) -> None:
        _check("length_m", self.length_m, 0.01, 1.0)
        _check("flat_resistance_ohm", self.flat_resistance_ohm, 100.0, 1.0e7)
        _check("gain_ohm_per_rad", self.gain_ohm_per_rad, 1.0e-3, 1.0e7)
        _check("gain_quadratic_ohm_per_rad2", self.gain_quadratic_ohm_per_rad2, -1.0e7, 1.0e7)
        _check("noise_std_ohm", self.noise_std_ohm, 0.0, 1.0e5)
        _check("drift_ohm_per_s", self.drift_ohm_per_s, -1.0e3, 1.0e3)
        _check("divider_resistance_ohm", self.divider_resistance_ohm, 100.0, 1.0e7)
        _check("supply_v", self.supply_v, 0.5, 48.0)
        if isinstance(self.adc_bits, bool) or not isinstance(self.adc_bits, int):
            raise ValueError(f"adc_bits must be an integer, got {shown(self.adc_bits)}")
        if not 8 <= self.adc_bits <= 24:
            raise ValueError(f"adc_bits must be in 8 .. 24, got {self.adc_bits}")
        _check("sample_rate_hz", self.sample_rate_hz, 1.0, 10_000.0)
        _check("transport_delay_s", self.transport_delay_s, 0.0, 1.0)
        # the characteristic must rise over 0 .. pi (monotonic: unique bend per resistance)
        slope_at_pi = self.gain_ohm_per_rad + 2.0 * self.gain_quadratic_ohm_per_rad2 * math.pi
        if slope_at_pi <= 0.0:
            raise ValueError(
                "gain_quadratic_ohm_per_rad2 makes the resistance fall before pi rad: "
                f"dR/db at pi = {slope_at_pi:g} ohm/rad"
            )

    @property
    def adc_max(self) -> int:
        return int(2**self.adc_bits - 1)

    @property
    def sample_period_s(self) -> float:
        return 1.0 / self.sample_rate_hz

    def resistance_ohm(self, bend_rad: float, t_s: float = 0.0) -> float:
        """Noise-free sensor resistance at ``bend_rad`` (0 .. pi), drift included at ``t_s``."""
        b = bend_rad
        return (
            self.flat_resistance_ohm
            + self.drift_ohm_per_s * t_s
            + self.gain_ohm_per_rad * b
            + self.gain_quadratic_ohm_per_rad2 * b * b
        )

    def counts(self, resistance_ohm: float) -> int:
        """ADC counts of the divider (sensor is the low leg): round(adc_max R / (R + R_d))."""
        if resistance_ohm <= 0.0:
            return 0
        ratio = resistance_ohm / (resistance_ohm + self.divider_resistance_ohm)
        return min(max(round(ratio * self.adc_max), 0), self.adc_max)

    def chain_config(self, calibration: FlexCalibration | None = None) -> FlexChainConfig:
        """The controller chain configured for this sensor (reference = flat resistance). With
        no ``calibration``: :func:`plant_calibration_for` this sensor, i.e. the calibration that
        matches the built-in plant (what the simulated rig should run with)."""
        return FlexChainConfig(
            adc_max=self.adc_max,
            supply_v=self.supply_v,
            divider_resistance_ohm=self.divider_resistance_ohm,
            reference_resistance_ohm=self.flat_resistance_ohm,
            calibration=calibration if calibration is not None else plant_calibration_for(self),
        )


def plant_calibration_for(params: FlexSensorParams) -> FlexCalibration:
    """The plant calibration (controller.sensing.plant_flex_calibration, measured with the
    default sensor) carried over to a sensor with another characteristic: the stored cubic is
    a function of the bend (signal / default gain), re-expressed in this sensor's signal
    ``k b + q b^2`` and refitted. The default sensor gets the stored calibration itself."""
    base = plant_flex_calibration()
    k0 = FlexSensorParams().gain_ohm_per_rad
    if params.gain_ohm_per_rad == k0 and params.gain_quadratic_ohm_per_rad2 == 0.0:
        return base
    s0 = np.linspace(base.signal_min_ohm, base.signal_max_ohm, 101)
    bends = s0 / k0
    signals = params.gain_ohm_per_rad * bends + params.gain_quadratic_ohm_per_rad2 * bends**2
    gaps = np.array([base.gap_m(float(x)) for x in s0])
    fitted = fit_flex_calibration(signals, gaps)
    return FlexCalibration(
        coefficients=fitted.coefficients,
        signal_min_ohm=fitted.signal_min_ohm,
        signal_max_ohm=fitted.signal_max_ohm,
        rms_residual_m=max(base.rms_residual_m, fitted.rms_residual_m),
        max_residual_m=base.max_residual_m + fitted.max_residual_m,
        n_points=base.n_points,
    )


# ------------------------------------------------------------------------------------------
# the surface vehicle (USV) that carries the feeder, and the waves (hardware.sim.usv)
# ------------------------------------------------------------------------------------------

WAVE_SPECTRA = ("jonswap", "pierson_moskowitz")


def _check_record(prefix: str, obj: object) -> None:
    """Every number of a flat record within its :data:`RANGES` entry ``prefix.name``
    (integers where the default is one), strings and booleans by type."""
    assert dataclasses.is_dataclass(obj)
    for f in fields(obj):
        value = getattr(obj, f.name)
        key = f"{prefix}.{f.name}"
        if dataclasses.is_dataclass(value):
            continue
        if isinstance(f.default, bool):
            if not isinstance(value, bool):
                raise ScenarioError(f"{key}: expected true or false, got {shown(value)}")
        elif isinstance(f.default, str):
            continue  # checked by the record against its choices
        else:
            check_number(key, value, integer=isinstance(f.default, int))


@dataclass(frozen=True, slots=True)
class WaveParams:
    """Long-crested irregular waves: a seeded sum of ``components`` cosines sampled from a
    JONSWAP (or Pierson-Moskowitz) spectrum of significant height Hs and peak period Tp,
    travelling towards ``direction_rad`` (0 = +x / north, positive clockwise, as yaw).
    ``significant_height_m = 0`` is calm water. The phases and the frequencies within their
    bins come from ``numpy.random.default_rng(seed)`` (independent of the sensor noise)."""

    significant_height_m: float = 0.0
    peak_period_s: float = 4.0
    direction_rad: float = 0.0
    spectrum: Literal["jonswap", "pierson_moskowitz"] = "jonswap"
    peak_enhancement: float = 3.3  # JONSWAP gamma (1 = Pierson-Moskowitz)
    components: int = 48
    frequency_min_ratio: float = 0.5  # band sampled: [min, max] x the peak frequency
    frequency_max_ratio: float = 3.0
    seed: int = 0

    def __post_init__(self) -> None:
        _check_record("usv.waves", self)
        if self.spectrum not in WAVE_SPECTRA:
            raise ScenarioError(
                f"usv.waves.spectrum: must be 'jonswap' or 'pierson_moskowitz', "
                f"got {shown(self.spectrum)}"
            )
        if self.frequency_min_ratio >= self.frequency_max_ratio:
            raise ScenarioError(
                "usv.waves.frequency_min_ratio: must be < frequency_max_ratio "
                f"({self.frequency_min_ratio:g} >= {self.frequency_max_ratio:g})"
            )


@dataclass(frozen=True, slots=True)
class UsvParams:
    """The simulated USV (:mod:`hardware.sim.usv`): a small twin-hull survey boat carrying the
    feeder. Defaults: of the order of a 2 m, 75 kg catamaran (Maritime Robotics' Otter class,
    as modelled in Fossen's Python Vehicle Simulator: added mass 0.1 m surge, 1.5 m sway,
    1.7 I_z yaw); drag set so that full thrust (240 N) gives 3 m/s. Estimates, not a measured
    vehicle. Open loop the hull keeps a straight course up to
    ``sqrt(Y_v N_r / (m11 (m22 - m11)))`` = 1.52 m/s (above it the Munk moment turns it, as
    on many small hulls); the autopilot's heading loop holds it at any speed.

    The feeder point is the lever arm (body frame: x forward, y right, z down, from the
    vessel's centre on the waterline) rotated by heading, pitch and roll. At the start the
    feeder point is at the scenario's ``feeder_position_m`` (the vessel's centre is placed
    from it and the lever arm), so a scenario keeps its geometry when it gains a USV.
    """

    # rigid body and added mass
    mass_kg: float = 75.0
    inertia_yaw_kg_m2: float = 18.75  # m (L/4)^2, L = 2 m
    added_mass_surge_kg: float = 7.5
    added_mass_sway_kg: float = 112.5
    added_inertia_yaw_kg_m2: float = 31.9
    # damping: linear + quadratic, on the velocity through the water
    damping_linear_surge_n_s_m: float = 20.0
    damping_quadratic_surge_n_s2_m2: float = 20.0
    damping_linear_sway_n_s_m: float = 200.0  # two hulls' lateral resistance
    damping_quadratic_sway_n_s2_m2: float = 500.0
    damping_linear_yaw_n_m_s_rad: float = 100.0
    damping_quadratic_yaw_n_m_s2_rad2: float = 50.0
    # actuation (two fixed propellers: surge force and yaw moment, no sway force)
    thrust_max_forward_n: float = 240.0
    thrust_max_reverse_n: float = 130.0
    yaw_moment_max_n_m: float = 80.0
    # the feeder's lever arm from the vessel's centre (body frame, z down); the stern
    lever_arm_x_m: float = -0.9
    lever_arm_y_m: float = 0.0
    lever_arm_z_m: float = 0.0
    heading_rad: float = 0.0  # at the start (0 = +x / north, clockwise)
    # the autopilot (go to a position at a bounded speed; station-keeping; hold)
    cruise_speed_m_s: float = 1.0  # the bounded transit speed over ground
    acceleration_max_m_s2: float = 0.3  # of the speed reference
    position_gain_1_s: float = 0.4  # speed (m/s) per metre still to go
    arrival_radius_m: float = 0.5  # transit -> station-keeping inside this distance
    hold_radius_m: float = 1.5  # station-keeping -> transit again beyond this distance
    station_speed_max_m_s: float = 0.3  # surge speed bound while station-keeping
    heading_gain_1_s: float = 1.0  # yaw rate (rad/s) per radian of heading error
    yaw_rate_max_rad_s: float = 0.4
    speed_time_constant_s: float = 1.0
    speed_integral_time_s: float = 4.0
    yaw_rate_time_constant_s: float = 0.5
    target_range_max_m: float = 2000.0  # targets farther from the origin are refused
    tether_force: bool = True  # the tether's tension at the feeder acts on the vessel
    waves: WaveParams = field(default_factory=WaveParams)

    def __post_init__(self) -> None:
        _check_record("usv", self)
        if not isinstance(self.waves, WaveParams):
            raise ScenarioError(f"usv.waves: expected WaveParams, got {type(self.waves).__name__}")
        if self.arrival_radius_m >= self.hold_radius_m:
            raise ScenarioError(
                "usv.arrival_radius_m: must be < hold_radius_m "
                f"({self.arrival_radius_m:g} >= {self.hold_radius_m:g})"
            )

    @property
    def m11(self) -> float:
        return self.mass_kg + self.added_mass_surge_kg

    @property
    def m22(self) -> float:
        return self.mass_kg + self.added_mass_sway_kg

    @property
    def m33(self) -> float:
        return self.inertia_yaw_kg_m2 + self.added_inertia_yaw_kg_m2


# ------------------------------------------------------------------------------------------
# the scenario
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class ScriptedCommand:
    """One scripted ROV command, applied when plant time reaches ``t_s``."""

    t_s: float
    command: RovCommand


@dataclass(frozen=True, slots=True)
class CurrentPoint:
    """A point of a time-varying uniform current (linear between points, held after)."""

    t_s: float
    current_m_s: Vec3


@dataclass(frozen=True, slots=True)
class PlantScenario:
    """Every physical and numerical parameter of the plant (SI units)."""

    vsystem: VSystemParams = field(default_factory=VSystemParams)
    feeder: FeederParams = field(default_factory=FeederParams)
    motor: FeederMotorParams = field(default_factory=FeederMotorParams)
    kinematic: KinematicVehicleParams = field(default_factory=KinematicVehicleParams)
    rov: RovParams | None = None  # the vehicle of vehicle = "rov"; None = its defaults
    flex: FlexSensorParams | None = None  # None = its defaults
    usv: UsvParams | None = None  # the feeder on a surface vehicle (issue 14); None: fixed
    compliant: bool = True  # False: no V-system on the cable (mode fixed_no_compliant)
    vehicle: Literal["kinematic", "rov"] = "kinematic"
    # geometry (world frame, z down)
    feeder_position_m: Vec3 = (0.0, 0.0, 0.0)
    feeder_velocity_m_s: Vec3 = (0.0, 0.0, 0.0)  # a moving feeder (surface vehicle)
    rov_position_m: Vec3 = (4.0, 0.0, 0.5)
    rov_yaw_rad: float = 0.0
    deployed_length_m: float = 10.0
    vsystem_offset_m: float = 1.0  # cable from the ROV attachment to buoy B2
    initial_gap_m: float = 0.2  # the V laid out at start (settles to the rest gap)
    slack_layout: Literal["vertical", "horizontal"] = "vertical"
    # hydrodynamics
    cable_added_mass_coefficient: float = 1.0  # of the displaced water, applied isotropically
    buoy_added_mass_coefficient: float = 0.5
    ballast_added_mass_coefficient: float = 0.5
    buoy_drag_area_m2: float | None = None  # None: Section 2.2 A = pi (L/2)^2 / 2, L = 29 mm
    ballast_drag_area_m2: float | None = None  # None: same formula, L = 25 mm
    current_m_s: Vec3 = (0.0, 0.0, 0.0)
    current_schedule: tuple[CurrentPoint, ...] = ()  # overrides current_m_s when given
    seabed_depth_m: float | None = None
    seabed_friction: float = 0.5
    # discretisation and integration
    fine_segment_m: float = 0.05  # over the V-system +- fine_margin_m
    coarse_segment_m: float = 0.25  # elsewhere
    fine_margin_m: float = 0.5
    # tether substep: the largest stable one for 5 cm segments (explicit bending; 4 ms already
    # leaves a limit cycle on 25 m of uniform 5 cm); vehicle_dt_s / dt_s must be an integer
    dt_s: float = 0.02 / 6
    vehicle_dt_s: float = 0.02  # vehicle, feeder command, sensor and coupling step
    # Newton iterations (tridiagonal solves) of the first projection per substep; the drag
    # step adds one more
    constraint_iterations: int = 20
    # the run
    feeder_initial: Literal["brake", "free", "pwm"] = "brake"
    feeder_initial_pwm: float = 0.0
    rov_script: tuple[ScriptedCommand, ...] = ()
    seed: int = 0

    def __post_init__(self) -> None:
        validate_scenario(self)

    @property
    def substeps(self) -> int:
        return round(self.vehicle_dt_s / self.dt_s)


# ------------------------------------------------------------------------------------------
# validation
# ------------------------------------------------------------------------------------------

_INF = math.inf
# key -> (lo, hi), closed intervals: the declared range of every number of a scenario
# (RovParams and FlexSensorParams check their own)
RANGES: dict[str, tuple[float, float]] = {
    "deployed_length_m": (0.5, 1000.0),
    "vsystem_offset_m": (0.0, 100.0),
    "initial_gap_m": (0.01, 10.0),
    "rov_yaw_rad": (-2 * math.pi, 2 * math.pi),
    "cable_added_mass_coefficient": (0.0, 2.0),
    "buoy_added_mass_coefficient": (0.0, 2.0),
    "ballast_added_mass_coefficient": (0.0, 2.0),
    "buoy_drag_area_m2": (0.0, 1.0),
    "ballast_drag_area_m2": (0.0, 1.0),
    "seabed_depth_m": (0.05, 11000.0),
    "seabed_friction": (0.0, 2.0),
    "fine_segment_m": (0.005, 1.0),
    "coarse_segment_m": (0.005, 5.0),
    "fine_margin_m": (0.0, 10.0),
    "dt_s": (1e-5, 0.01),
    "vehicle_dt_s": (1e-4, 0.05),
    "constraint_iterations": (1, 50),
    "feeder_initial_pwm": (-1.0, 1.0),
    "seed": (0, 2**63 - 1),
    # nested tables
    "motor.time_constant_s": (1e-3, 10.0),
    "motor.stall_force_n": (0.01, 1e4),
    "motor.torque_constant_n_m_a": (1e-4, 100.0),
    "motor.no_load_current_a": (0.0, 100.0),
    "motor.supply_voltage_v": (1.0, 100.0),
    "motor.supply_resistance_ohm": (0.0, 10.0),
    "motor.feedback_rate_hz": (1.0, 1000.0),
    "motor.backdrive_coulomb_n": (0.0, 1e4),
    "motor.backdrive_viscous_n_s_m": (0.0, 1e4),
    "tether.diameter_m": (1e-4, 0.1),
    "tether.drag_coefficient": (0.0, 5.0),
    "tether.tangential_drag_coefficient": (0.0, 1.0),
    "tether.joint_stiffness_n_m_rad": (0.0, 10.0),
    "tether.flexural_rigidity_n_m2": (0.0, 10.0),
    "tether.bending_damping_n_m2_s": (0.0, 10.0),
    "tether.net_weight_n_m": (-10.0, 10.0),
    "tether.breaking_strength_n": (1.0, 1e6),
    "buoy.width_m": (1e-3, 1.0),
    "buoy.depth_m": (1e-3, 1.0),
    "buoy.length_m": (1e-3, 1.0),
    "buoy.foam_density_kg_m3": (1.0, 999.0),
    "buoy.drag_coefficient": (0.0, 5.0),
    "buoy.volume_m3": (1e-7, 0.1),
    "ballast.mass_kg": (1e-4, 100.0),
    "ballast.diameter_m": (1e-3, 1.0),
    "ballast.drag_coefficient": (0.0, 5.0),
    "water.density_kg_m3": (900.0, 1100.0),
    "water.viscosity_pa_s": (1e-4, 1e-2),
    "water.gravity_m_s2": (9.0, 10.0),
    "vsystem.arm_length_m": (0.05, 5.0),
    "vsystem.t1c_n": (0.0, 100.0),
    "vsystem.depth_offset_m": (0.0, 100.0),
    "kinematic.surge_accel_m_s2": (1e-3, 20.0),
    "kinematic.max_speed_m_s": (0.01, 5.0),
    "kinematic.heave_speed_m_s": (0.0, 5.0),
    "kinematic.yaw_rate_rad_s": (0.0, 10.0),
    "kinematic.attachment_x_m": (-2.0, 2.0),
    "kinematic.attachment_y_m": (-2.0, 2.0),
    "kinematic.attachment_z_m": (-2.0, 2.0),
    "usv.mass_kg": (1.0, 1e5),
    "usv.inertia_yaw_kg_m2": (0.01, 1e6),
    "usv.added_mass_surge_kg": (0.0, 1e5),
    "usv.added_mass_sway_kg": (0.0, 1e5),
    "usv.added_inertia_yaw_kg_m2": (0.0, 1e6),
    "usv.damping_linear_surge_n_s_m": (0.0, 1e5),
    "usv.damping_quadratic_surge_n_s2_m2": (0.0, 1e5),
    "usv.damping_linear_sway_n_s_m": (0.0, 1e5),
    "usv.damping_quadratic_sway_n_s2_m2": (0.0, 1e5),
    "usv.damping_linear_yaw_n_m_s_rad": (0.0, 1e5),
    "usv.damping_quadratic_yaw_n_m_s2_rad2": (0.0, 1e5),
    "usv.thrust_max_forward_n": (0.1, 1e5),
    "usv.thrust_max_reverse_n": (0.0, 1e5),
    "usv.yaw_moment_max_n_m": (0.01, 1e5),
    "usv.lever_arm_x_m": (-10.0, 10.0),
    "usv.lever_arm_y_m": (-10.0, 10.0),
    "usv.lever_arm_z_m": (0.0, 2.0),  # the feeder at or below the waterline
    "usv.heading_rad": (-2 * math.pi, 2 * math.pi),
    "usv.cruise_speed_m_s": (0.01, 5.0),
    "usv.acceleration_max_m_s2": (0.01, 5.0),
    "usv.position_gain_1_s": (0.01, 5.0),
    "usv.arrival_radius_m": (0.05, 100.0),
    "usv.hold_radius_m": (0.1, 500.0),
    "usv.station_speed_max_m_s": (0.01, 5.0),
    "usv.heading_gain_1_s": (0.01, 20.0),
    "usv.yaw_rate_max_rad_s": (0.01, 5.0),
    "usv.speed_time_constant_s": (0.05, 60.0),
    "usv.speed_integral_time_s": (0.1, 1e4),
    "usv.yaw_rate_time_constant_s": (0.05, 60.0),
    "usv.target_range_max_m": (1.0, 1e5),
    "usv.waves.significant_height_m": (0.0, 5.0),
    "usv.waves.peak_period_s": (1.0, 25.0),
    "usv.waves.direction_rad": (-2 * math.pi, 2 * math.pi),
    "usv.waves.peak_enhancement": (1.0, 10.0),
    "usv.waves.components": (1, 1000),
    "usv.waves.frequency_min_ratio": (0.1, 1.0),
    "usv.waves.frequency_max_ratio": (1.0, 10.0),
    "usv.waves.seed": (0, 2**63 - 1),
}


# Scripted ROV commands: what the vehicles take (RovModel.command refuses the rest at run time)
SETPOINT_SPEED_MAX_M_S = 3.0
COMMAND_DEPTH_MAX_M = 300.0
COMMAND_RANGES: dict[str, tuple[float, float]] = {
    "surge_speed_m_s": (-SETPOINT_SPEED_MAX_M_S, SETPOINT_SPEED_MAX_M_S),
    "sway_speed_m_s": (-SETPOINT_SPEED_MAX_M_S, SETPOINT_SPEED_MAX_M_S),
    "depth_m": (0.0, COMMAND_DEPTH_MAX_M),
    "yaw_rad": (-2 * math.pi, 2 * math.pi),
    "surge": (-1.0, 1.0),  # RovThrust: fractions of full thrust
    "yaw": (-1.0, 1.0),
    "sway": (-1.0, 1.0),
}


def check_number(
    key: str,
    value: object,
    integer: bool = False,
    limits: tuple[float, float] | None = None,
) -> float:
    """``value`` as a float if it is a number (not a boolean), finite, an integer when asked,
    and within ``limits`` (default: its range in :data:`RANGES`, if any); else
    :class:`ScenarioError` naming ``key``."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f"{key}: expected a number, got {shown(value)}")
    if integer and not isinstance(value, int):
        raise ScenarioError(f"{key}: expected an integer, got {shown(value)}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ScenarioError(f"{key}: must be finite, got {value!r}")
    lo, hi = limits if limits is not None else RANGES.get(key, (-_INF, _INF))
    if not lo <= value <= hi:  # exact for integers of any size
        raise ScenarioError(f"{key}: must be in [{lo:g}, {hi:g}], got {shown(value)}")
    try:
        return float(value)
    except OverflowError:  # an integer beyond any float
        raise ScenarioError(f"{key}: must be finite, got {shown(value)}") from None


def check_vec(key: str, value: object) -> Vec3:
    if not isinstance(value, tuple | list) or len(value) != 3:
        raise ScenarioError(f"{key}: expected 3 numbers [x, y, z], got {shown(value)}")
    return typing.cast(Vec3, tuple(check_number(f"{key}[{i}]", v) for i, v in enumerate(value)))


def _check_params(prefix: str, obj: object) -> None:
    if obj is None or not dataclasses.is_dataclass(obj):
        return
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        key = f"{prefix}.{f.name}"
        if dataclasses.is_dataclass(value):
            _check_params(f.name, value)
        elif isinstance(value, bool) or value is None or isinstance(value, str):
            continue
        elif isinstance(value, int | float):
            check_number(key, value, integer=isinstance(value, int))


def validate_scenario(s: PlantScenario) -> None:
    """Raise :class:`ScenarioError` naming the first bad key."""
    for name in (
        "deployed_length_m",
        "vsystem_offset_m",
        "initial_gap_m",
        "rov_yaw_rad",
        "cable_added_mass_coefficient",
        "buoy_added_mass_coefficient",
        "ballast_added_mass_coefficient",
        "seabed_friction",
        "fine_segment_m",
        "coarse_segment_m",
        "fine_margin_m",
        "dt_s",
        "vehicle_dt_s",
        "feeder_initial_pwm",
    ):
        check_number(name, getattr(s, name))
    for name in ("buoy_drag_area_m2", "ballast_drag_area_m2", "seabed_depth_m"):
        if getattr(s, name) is not None:
            check_number(name, getattr(s, name))
    check_number("constraint_iterations", s.constraint_iterations, integer=True)
    check_number("seed", s.seed, integer=True)
    for name in ("feeder_position_m", "feeder_velocity_m_s", "rov_position_m", "current_m_s"):
        check_vec(name, getattr(s, name))
    if s.feeder_position_m[2] < 0.0:
        raise ScenarioError("feeder_position_m[2]: must be >= 0 (z is down, surface at 0)")
    if s.rov_position_m[2] < 0.0:
        raise ScenarioError("rov_position_m[2]: must be >= 0 (z is down, surface at 0)")
    if s.fine_segment_m > s.coarse_segment_m:
        raise ScenarioError("fine_segment_m: must be <= coarse_segment_m")
    n_sub = s.vehicle_dt_s / s.dt_s
    if abs(n_sub - round(n_sub)) > 1e-6 or round(n_sub) < 1:
        raise ScenarioError("vehicle_dt_s: must be a whole multiple of dt_s")
    if s.vehicle not in ("kinematic", "rov"):
        raise ScenarioError(f"vehicle: must be 'kinematic' or 'rov', got {shown(s.vehicle)}")
    if s.slack_layout not in ("vertical", "horizontal"):
        raise ScenarioError(
            f"slack_layout: must be 'vertical' or 'horizontal', got {shown(s.slack_layout)}"
        )
    if s.feeder_initial not in ("brake", "free", "pwm"):
        raise ScenarioError(
            f"feeder_initial: must be 'brake', 'free' or 'pwm', got {shown(s.feeder_initial)}"
        )
    ell = s.vsystem.arm_length_m
    if s.compliant:
        needed = s.vsystem_offset_m + 2.0 * ell + 2.0 * s.coarse_segment_m
        if s.deployed_length_m < needed:
            raise ScenarioError(
                f"deployed_length_m: must be >= {needed:g} m (V-system + offset + 2 segments)"
            )
        if s.initial_gap_m >= 2.0 * ell:
            raise ScenarioError(f"initial_gap_m: must be < 2 ell = {2 * ell:g} m")
    if s.rov is not None and not isinstance(s.rov, RovParams):
        raise ScenarioError(f"rov: expected RovParams or None, got {type(s.rov).__name__}")
    if s.usv is not None:
        if not isinstance(s.usv, UsvParams):
            raise ScenarioError(f"usv: expected UsvParams or None, got {type(s.usv).__name__}")
        if any(c != 0.0 for c in s.feeder_velocity_m_s):
            raise ScenarioError(
                "feeder_velocity_m_s: must be [0, 0, 0] with a [usv] (the USV moves the feeder)"
            )
        if s.feeder_position_m[2] != s.usv.lever_arm_z_m:
            raise ScenarioError(
                "feeder_position_m[2]: with a [usv] it must equal usv.lever_arm_z_m "
                f"({s.feeder_position_m[2]:g} != {s.usv.lever_arm_z_m:g}; the feeder rides on "
                "the USV)"
            )
    if s.flex is not None and not isinstance(s.flex, FlexSensorParams):
        raise ScenarioError(f"flex: expected FlexSensorParams or None, got {type(s.flex).__name__}")
    for prefix, obj in (
        ("motor", s.motor),
        ("feeder", s.feeder),
        ("kinematic", s.kinematic),
        ("vsystem", s.vsystem),
    ):
        _check_params(prefix, obj)
    last = -_INF
    for i, sc in enumerate(s.rov_script):
        t = check_number(f"rov_script[{i}].t_s", sc.t_s)
        if t < 0.0 or t < last:
            raise ScenarioError(f"rov_script[{i}].t_s: must be >= 0 and non-decreasing")
        last = t
        _check_command(f"rov_script[{i}]", sc.command)
    last = -_INF
    for i, cp in enumerate(s.current_schedule):
        t = check_number(f"current_schedule[{i}].t_s", cp.t_s)
        if t < last:
            raise ScenarioError(f"current_schedule[{i}].t_s: must be non-decreasing")
        last = t
        check_vec(f"current_schedule[{i}].current_m_s", cp.current_m_s)


def _check_command(key: str, cmd: object) -> None:
    """A scripted command's numbers within :data:`COMMAND_RANGES`."""
    if isinstance(cmd, RovSetpoint):
        names: tuple[str, ...] = ("surge_speed_m_s", "depth_m", "yaw_rad", "sway_speed_m_s")
    elif isinstance(cmd, RovThrust):
        names = ("surge", "yaw", "sway") + (() if cmd.depth_m is None else ("depth_m",))
    else:
        raise ScenarioError(f"{key}: expected RovSetpoint or RovThrust, got {type(cmd).__name__}")
    for name in names:
        check_number(f"{key}.{name}", getattr(cmd, name), limits=COMMAND_RANGES[name])
