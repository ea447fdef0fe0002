"""Every parameter record of the simulated plant, in one module that the models build on:
the feeder's motor, the prescribed-motion vehicle, the BlueROV2-like vehicle
(:mod:`hardware.sim.rov` documents its coefficients), the flex sensor (:mod:`hardware.sim.flex`
documents its characteristic), and :class:`PlantScenario`, which composes them with every
physical and numerical parameter of the plant (issue 3) and validates itself: a bad value
raises :class:`ScenarioError` naming the key and its allowed range. Every bound is declared once,
on its field (annotated-types metadata, as in controller/config.py); :func:`scenario_values`
checks a record, or a scenario file's table, against them with pydantic (hardware.records), and
:data:`RANGES` lists them by key.

World frame (all plant code): x forward (away from the feeder), y to the right, z DOWN with the
water surface at z = 0 (depth_m = z); yaw positive to the right (clockwise seen from above), as
ArduSub. The feeder is at the origin, on the surface, by default.

Layering of hardware/sim (imports go one way, down this list): kernels, vehicle -> params ->
feeder, kinematic, rov, flex, tether, usv -> plant -> rig, calibration; scenario (presets and
TOML) -> params.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Annotated, Any, Literal

import numpy as np
from annotated_types import Interval

from controller.config import Bound
from controller.params import (
    BallastParams,
    BuoyParams,
    FeederParams,
    TetherParams,
    VSystemParams,
    WaterParams,
)
from controller.sensing import (
    FlexCalibration,
    FlexChainConfig,
    fit_flex_calibration,
    plant_flex_calibration,
)
from controller.signals import RovCommand, RovSetpoint, RovThrust
from hardware.records import Problem, RecordError, check, shown, value_bounds


class ScenarioError(ValueError):
    """A bad scenario value; the message names the key and the allowed range (one line)."""


Vec3 = tuple[float, float, float]

# Bounds shared by many fields (each still declared on its field).
Positive = Annotated[float, Interval(gt=0.0)]
NonNegative = Annotated[float, Interval(ge=0.0)]
Angle = Annotated[float, Interval(ge=-2 * math.pi, le=2 * math.pi)]
Coefficient = Annotated[float, Interval(ge=0.0, le=2.0)]
UpTo5 = Annotated[float, Interval(ge=0.01, le=5.0)]  # speeds, rates, gains of a small vehicle
Mass = Annotated[float, Interval(ge=0.0, le=1e5)]
Damping = Annotated[float, Interval(ge=0.0, le=1e5)]
Seed = Annotated[int, Interval(ge=0, le=2**63 - 1)]
Resistance = Annotated[float, Interval(ge=100.0, le=1.0e7)]
Attachment = Annotated[float, Interval(ge=-2.0, le=2.0)]  # body frame, from the centre
DragArea = Annotated[float, Interval(ge=0.0, le=1.0)]


def scenario_values(cls: type[Any], data: object, prefix: str) -> dict[str, Any]:
    """The values ``data`` (a scenario file's table, or a record built in code) gives the fields
    of ``cls``, checked against their declared bounds; else :class:`ScenarioError` naming
    ``prefix.name``."""
    try:
        return check(cls, data, prefix)
    except RecordError as exc:
        raise ScenarioError(scenario_message(exc.problem)) from None


def _span(b: Bound) -> str:
    """``in [lo, hi]``, ``in (lo, hi]``, ``> lo``... as ``b`` declares it."""
    lo, hi = (None if x is None else f"{x:g}" for x in (b.lo, b.hi))
    if lo is not None and hi is not None:
        return f"in {'(' if b.lo_open else '['}{lo}, {hi}{')' if b.hi_open else ']'}"
    if lo is not None:
        return f"{'>' if b.lo_open else '>='} {lo}"
    return f"{'<' if b.hi_open else '<='} {hi}"


def scenario_message(p: Problem) -> str:
    """A :class:`Problem` in the scenario's words, one line."""
    key = p.key if p.index is None else f"{p.key}[{p.index}]"
    got = shown(p.value)
    if p.kind == "table":
        return f"[{p.key}]: expected a table"
    if p.kind == "unknown":  # the tables list their keys (the top level has too many)
        allowed = f" (allowed: {', '.join(p.allowed)})" if p.table else ""
        return f"{key}: unknown key{allowed}"
    if p.kind == "missing":
        return f"{key}: required"
    if p.kind == "choice":
        return f"{key}: must be {p.expected}, got {got}"
    if p.kind == "finite":
        return f"{key}: must be finite, got {got}"
    if p.kind == "range" and p.bound is not None:
        if p.record is FeederParams:  # the core's record: in the core's words (as it checks it)
            try:
                p.bound.check(key, p.value)
            except ValueError as exc:
                return str(exc)
        return f"{key}: must be {_span(p.bound)}, got {got}"
    if p.expected == "vector":
        return f"{key}: expected 3 numbers [x, y, z], got {got}"
    a = {"boolean": "true or false", "integer": "an integer"}.get(p.expected, f"a {p.expected}")
    return f"{key}: expected {a}, got {got}"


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

    time_constant_s: Annotated[float, Interval(ge=1e-3, le=10.0)] = 0.08
    # line force at full duty, zero speed
    stall_force_n: Annotated[float, Interval(ge=0.01, le=1e4)] = 15.0
    # at the wheel (gearbox included)
    torque_constant_n_m_a: Annotated[float, Interval(ge=1e-4, le=100.0)] = 0.12
    no_load_current_a: Annotated[float, Interval(ge=0.0, le=100.0)] = 0.15
    supply_voltage_v: Annotated[float, Interval(ge=1.0, le=100.0)] = 12.0
    # battery + wiring: the voltage sags with current
    supply_resistance_ohm: Annotated[float, Interval(ge=0.0, le=10.0)] = 0.05
    # FeederFeedback samples per second
    feedback_rate_hz: Annotated[float, Interval(ge=1.0, le=1000.0)] = 50.0
    # unpowered: back-driven gearbox (estimate, see above), and N per m/s of line speed
    backdrive_coulomb_n: Annotated[float, Interval(ge=0.0, le=1e4)] = 2.0
    backdrive_viscous_n_s_m: Annotated[float, Interval(ge=0.0, le=1e4)] = 5.0


@dataclass(frozen=True, slots=True)
class KinematicVehicleParams:
    """The prescribed-motion vehicle (hardware.sim.kinematic): follows the commanded surge
    speed with a bounded acceleration (Section 3.3: 0.4 m/s reached after 1.3 s), depth and yaw
    with bounded rates; the tether force is recorded but does not move it."""

    surge_accel_m_s2: Annotated[float, Interval(ge=1e-3, le=20.0)] = 0.4 / 1.3
    max_speed_m_s: UpTo5 = 1.5  # RovThrust surge = 1 maps to this speed
    heave_speed_m_s: Annotated[float, Interval(ge=0.0, le=5.0)] = 0.3
    yaw_rate_rad_s: Annotated[float, Interval(ge=0.0, le=10.0)] = 0.6
    attachment_x_m: Attachment = -0.23  # body frame: left side of the back
    attachment_y_m: Attachment = -0.20
    attachment_z_m: Attachment = 0.0


# ------------------------------------------------------------------------------------------
# the BlueROV2-like vehicle (hardware.sim.rov)
# ------------------------------------------------------------------------------------------

KGF_N = 9.80665
YAW_RATE_FULL_RAD_S = math.radians(202.5)  # ArduSub's full-stick yaw rate (module doc of rov)
_C45 = math.sqrt(0.5)

# Unit thrust directions (body x, y) of the four horizontal thrusters (von Benzon 2022, eq. 14):
# 1 front-right, 2 front-left, 3 rear-right, 4 rear-left. Sign pattern (x, y) of their positions.
_H_POS_SIGNS = ((1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0))
_H_DIRS = ((_C45, -_C45), (_C45, _C45), (-_C45, -_C45), (-_C45, _C45))
# Vertical thrusters 5..8: positions (+-x, +-y), thrust direction along body z (+1 = down).


@dataclass(frozen=True, slots=True)
class RovParams:
    """Every coefficient of the simulated vehicle (defaults: BlueROV2 Heavy; the sources are
    in the module docstring of :mod:`hardware.sim.rov`)."""

    # rigid body and added mass (von Benzon 2022 Table A1)
    mass_kg: Positive = 13.5
    inertia_yaw_kg_m2: Positive = 0.37
    added_mass_surge_kg: NonNegative = 6.36
    added_mass_sway_kg: NonNegative = 7.12
    added_mass_heave_kg: NonNegative = 18.68
    added_inertia_yaw_kg_m2: NonNegative = 0.222
    # damping (Wu 2018 via von Benzon 2022)
    damping_linear_surge_n_s_m: NonNegative = 13.7
    damping_linear_sway_n_s_m: NonNegative = 0.0
    damping_linear_heave_n_s_m: NonNegative = 33.0
    damping_linear_yaw_n_m_s_rad: NonNegative = 0.0
    damping_quadratic_surge_n_s2_m2: NonNegative = 141.0
    damping_quadratic_sway_n_s2_m2: NonNegative = 217.0
    damping_quadratic_heave_n_s2_m2: NonNegative = 190.0
    damping_quadratic_yaw_n_m_s2_rad2: NonNegative = 1.5
    # buoyancy minus weight; positive = floats up ("slightly positive", trimmed vehicle);
    # within half the weight (checked with mass_kg)
    net_buoyancy_n: float = 1.0
    # thrusters (T200 at 14 V) and their layout
    thruster_max_forward_n: Positive = 4.52 * KGF_N
    thruster_max_reverse_n: Positive = 3.52 * KGF_N
    thruster_full_power_w: NonNegative = 290.0
    thruster_power_exponent: Positive = 1.5
    horizontal_thruster_x_m: Positive = 0.156
    horizontal_thruster_y_m: Positive = 0.111
    vertical_thruster_x_m: Positive = 0.120
    vertical_thruster_y_m: Positive = 0.218
    # tether attachment in the body frame, within 1 m of the centre: left side of the back
    attachment_x_m: Annotated[float, Interval(ge=-1.0, le=1.0)] = -0.23
    attachment_y_m: Annotated[float, Interval(ge=-1.0, le=1.0)] = -0.20
    attachment_z_m: Annotated[float, Interval(ge=-1.0, le=1.0)] = 0.0
    # the vehicle's own loops (RovSetpoint: PID speed, PD depth and yaw)
    surge_kp_n_s_m: NonNegative = 60.0
    surge_ki_n_m: NonNegative = 200.0
    surge_kd_n_s2_m: NonNegative = 0.0
    sway_kp_n_s_m: NonNegative = 60.0
    sway_ki_n_m: NonNegative = 200.0
    sway_kd_n_s2_m: NonNegative = 0.0
    depth_kp_n_m: NonNegative = 150.0
    depth_kd_n_s_m: NonNegative = 80.0
    yaw_kp_n_m_rad: NonNegative = 9.5
    yaw_kd_n_m_s_rad: NonNegative = 4.3
    # RovThrust interpretation: the fraction is the pilot's joystick command; ArduSub scales it
    # by its pilot gain (JS_GAIN_DEFAULT 0.5) before the thrusters see it (module doc)
    pilot_gain: Annotated[float, Interval(gt=0.0, le=1.0)] = 0.5
    # body demand = sign(g c) |g c|^e of the axis maximum
    thrust_command_exponent: Annotated[float, Interval(ge=0.1, le=3.0)] = 1.0
    thrust_yaw_mode: Literal["rate", "moment"] = "rate"
    thrust_yaw_rate_full_rad_s: Positive = YAW_RATE_FULL_RAD_S
    yaw_rate_kp_n_m_s_rad: NonNegative = 5.0

    def __post_init__(self) -> None:
        scenario_values(RovParams, self, "rov")
        if self.damping_linear_surge_n_s_m + self.damping_quadratic_surge_n_s2_m2 <= 0.0:
            raise ScenarioError("rov.damping_*_surge: surge needs some damping (linear, quadratic)")
        if abs(self.net_buoyancy_n) > 0.5 * self.mass_kg * 9.81:
            raise ScenarioError(
                f"rov.net_buoyancy_n: must be within +-half the weight, got {self.net_buoyancy_n!r}"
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


@dataclass(frozen=True, slots=True)
class FlexSensorParams:
    """The flex sensor, its divider and ADC. Defaults: FS-L-0095-103-ST on a 10 kOhm divider
    from 3.3 V, 12-bit ratiometric ADC at 50 Hz, 40 ms transport delay."""

    length_m: Annotated[float, Interval(ge=0.01, le=1.0)] = SENSOR_LENGTH_M
    flat_resistance_ohm: Resistance = FLAT_RESISTANCE_OHM
    # 2x flat at 180 deg (data sheet)
    gain_ohm_per_rad: Annotated[float, Interval(ge=1e-3, le=1e7)] = FLAT_RESISTANCE_OHM / math.pi
    # nonlinear part: + q b^2
    gain_quadratic_ohm_per_rad2: Annotated[float, Interval(ge=-1e7, le=1e7)] = 0.0
    # white noise on every sample (0.1 % of flat)
    noise_std_ohm: Annotated[float, Interval(ge=0.0, le=1e5)] = 10.0
    # slow drift of the whole characteristic (temperature)
    drift_ohm_per_s: Annotated[float, Interval(ge=-1e3, le=1e3)] = 0.0
    divider_resistance_ohm: Resistance = 10_000.0  # fixed resistor from the supply to the ADC
    # divider supply = ADC reference (ratiometric)
    supply_v: Annotated[float, Interval(ge=0.5, le=48.0)] = 3.3
    adc_bits: Annotated[int, Interval(ge=8, le=24)] = 12
    sample_rate_hz: Annotated[float, Interval(ge=1.0, le=10_000.0)] = 50.0
    transport_delay_s: Annotated[float, Interval(ge=0.0, le=1.0)] = 0.040

    def __post_init__(self) -> None:
        scenario_values(FlexSensorParams, self, "flex")
        # the characteristic must rise over 0 .. pi (monotonic: unique bend per resistance)
        slope_at_pi = self.gain_ohm_per_rad + 2.0 * self.gain_quadratic_ohm_per_rad2 * math.pi
        if slope_at_pi <= 0.0:
            raise ScenarioError(
                "flex.gain_quadratic_ohm_per_rad2: makes the resistance fall before pi rad: "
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


@dataclass(frozen=True, slots=True)
class WaveParams:
    """Long-crested irregular waves: a seeded sum of ``components`` cosines sampled from a
    JONSWAP (or Pierson-Moskowitz) spectrum of significant height Hs and peak period Tp,
    travelling towards ``direction_rad`` (0 = +x / north, positive clockwise, as yaw).
    ``significant_height_m = 0`` is calm water. The phases and the frequencies within their
    bins come from ``numpy.random.default_rng(seed)`` (independent of the sensor noise)."""

    significant_height_m: Annotated[float, Interval(ge=0.0, le=5.0)] = 0.0
    peak_period_s: Annotated[float, Interval(ge=1.0, le=25.0)] = 4.0
    direction_rad: Angle = 0.0
    spectrum: Literal["jonswap", "pierson_moskowitz"] = "jonswap"
    # JONSWAP gamma (1 = Pierson-Moskowitz)
    peak_enhancement: Annotated[float, Interval(ge=1.0, le=10.0)] = 3.3
    components: Annotated[int, Interval(ge=1, le=1000)] = 48
    # band sampled: [min, max] x the peak frequency
    frequency_min_ratio: Annotated[float, Interval(ge=0.1, le=1.0)] = 0.5
    frequency_max_ratio: Annotated[float, Interval(ge=1.0, le=10.0)] = 3.0
    seed: Seed = 0

    def __post_init__(self) -> None:
        scenario_values(WaveParams, self, "usv.waves")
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
    mass_kg: Annotated[float, Interval(ge=1.0, le=1e5)] = 75.0
    inertia_yaw_kg_m2: Annotated[float, Interval(ge=0.01, le=1e6)] = 18.75  # m (L/4)^2, L = 2 m
    added_mass_surge_kg: Mass = 7.5
    added_mass_sway_kg: Mass = 112.5
    added_inertia_yaw_kg_m2: Annotated[float, Interval(ge=0.0, le=1e6)] = 31.9
    # damping: linear + quadratic, on the velocity through the water
    damping_linear_surge_n_s_m: Damping = 20.0
    damping_quadratic_surge_n_s2_m2: Damping = 20.0
    damping_linear_sway_n_s_m: Damping = 200.0  # two hulls' lateral resistance
    damping_quadratic_sway_n_s2_m2: Damping = 500.0
    damping_linear_yaw_n_m_s_rad: Damping = 100.0
    damping_quadratic_yaw_n_m_s2_rad2: Damping = 50.0
    # actuation (two fixed propellers: surge force and yaw moment, no sway force)
    thrust_max_forward_n: Annotated[float, Interval(ge=0.1, le=1e5)] = 240.0
    thrust_max_reverse_n: Annotated[float, Interval(ge=0.0, le=1e5)] = 130.0
    yaw_moment_max_n_m: Annotated[float, Interval(ge=0.01, le=1e5)] = 80.0
    # the feeder's lever arm from the vessel's centre (body frame, z down); the stern; the
    # feeder at or below the waterline
    lever_arm_x_m: Annotated[float, Interval(ge=-10.0, le=10.0)] = -0.9
    lever_arm_y_m: Annotated[float, Interval(ge=-10.0, le=10.0)] = 0.0
    lever_arm_z_m: Annotated[float, Interval(ge=0.0, le=2.0)] = 0.0
    heading_rad: Angle = 0.0  # at the start (0 = +x / north, clockwise)
    # the autopilot (go to a position at a bounded speed; station-keeping; hold)
    cruise_speed_m_s: UpTo5 = 1.0  # the bounded transit speed over ground
    acceleration_max_m_s2: UpTo5 = 0.3  # of the speed reference
    position_gain_1_s: UpTo5 = 0.4  # speed (m/s) per metre still to go
    # transit -> station-keeping inside this distance
    arrival_radius_m: Annotated[float, Interval(ge=0.05, le=100.0)] = 0.5
    # station-keeping -> transit again beyond this distance
    hold_radius_m: Annotated[float, Interval(ge=0.1, le=500.0)] = 1.5
    station_speed_max_m_s: UpTo5 = 0.3  # surge speed bound while station-keeping
    # yaw rate (rad/s) per radian of heading error
    heading_gain_1_s: Annotated[float, Interval(ge=0.01, le=20.0)] = 1.0
    yaw_rate_max_rad_s: UpTo5 = 0.4
    speed_time_constant_s: Annotated[float, Interval(ge=0.05, le=60.0)] = 1.0
    speed_integral_time_s: Annotated[float, Interval(ge=0.1, le=1e4)] = 4.0
    yaw_rate_time_constant_s: Annotated[float, Interval(ge=0.05, le=60.0)] = 0.5
    # targets farther from the origin are refused
    target_range_max_m: Annotated[float, Interval(ge=1.0, le=1e5)] = 2000.0
    tether_force: bool = True  # the tether's tension at the feeder acts on the vessel
    waves: WaveParams = field(default_factory=WaveParams)

    def __post_init__(self) -> None:
        scenario_values(UsvParams, self, "usv")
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


# Scripted ROV commands: what the vehicles take (RovModel.command refuses the rest at run time)
SETPOINT_SPEED_MAX_M_S = 3.0
COMMAND_DEPTH_MAX_M = 300.0
SetpointSpeed = Annotated[float, Interval(ge=-SETPOINT_SPEED_MAX_M_S, le=SETPOINT_SPEED_MAX_M_S)]
CommandDepth = Annotated[float, Interval(ge=0.0, le=COMMAND_DEPTH_MAX_M)]
Thrust = Annotated[float, Interval(ge=-1.0, le=1.0)]  # RovThrust: a fraction of full thrust


@dataclass(frozen=True, slots=True)
class ScriptedSetpoint:
    """The bounds of a scripted :class:`RovSetpoint` (its fields; a scenario file's defaults)."""

    surge_speed_m_s: SetpointSpeed
    depth_m: CommandDepth = 0.5
    yaw_rad: Angle = 0.0
    sway_speed_m_s: SetpointSpeed = 0.0

    def command(self) -> RovSetpoint:
        return RovSetpoint(self.surge_speed_m_s, self.depth_m, self.yaw_rad, self.sway_speed_m_s)


@dataclass(frozen=True, slots=True)
class ScriptedThrust:
    """The bounds of a scripted :class:`RovThrust` (its fields and defaults)."""

    surge: Thrust
    yaw: Thrust = 0.0
    sway: Thrust = 0.0
    depth_m: CommandDepth | None = None

    def command(self) -> RovThrust:
        return RovThrust(self.surge, self.yaw, self.sway, self.depth_m)


@dataclass(frozen=True, slots=True)
class ScriptedCommand:
    """One scripted ROV command, applied when plant time reaches ``t_s``."""

    t_s: NonNegative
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
    rov_yaw_rad: Angle = 0.0
    deployed_length_m: Annotated[float, Interval(ge=0.5, le=1000.0)] = 10.0
    # cable from the ROV attachment to buoy B2
    vsystem_offset_m: Annotated[float, Interval(ge=0.0, le=100.0)] = 1.0
    # the V laid out at start (settles to the rest gap)
    initial_gap_m: Annotated[float, Interval(ge=0.01, le=10.0)] = 0.2
    slack_layout: Literal["vertical", "horizontal"] = "vertical"
    # hydrodynamics
    cable_added_mass_coefficient: Coefficient = 1.0  # of the displaced water, isotropic
    buoy_added_mass_coefficient: Coefficient = 0.5
    ballast_added_mass_coefficient: Coefficient = 0.5
    # None: Section 2.2 A = pi (L/2)^2 / 2, L = 29 mm (25 mm for the ballast)
    buoy_drag_area_m2: DragArea | None = None
    ballast_drag_area_m2: DragArea | None = None
    current_m_s: Vec3 = (0.0, 0.0, 0.0)
    current_schedule: tuple[CurrentPoint, ...] = ()  # overrides current_m_s when given
    seabed_depth_m: Annotated[float, Interval(ge=0.05, le=11000.0)] | None = None
    seabed_friction: Coefficient = 0.5
    # discretisation and integration
    # over the V-system +- fine_margin_m, and elsewhere
    fine_segment_m: Annotated[float, Interval(ge=0.005, le=1.0)] = 0.05
    coarse_segment_m: Annotated[float, Interval(ge=0.005, le=5.0)] = 0.25
    fine_margin_m: Annotated[float, Interval(ge=0.0, le=10.0)] = 0.5
    # tether substep: the largest stable one for 5 cm segments (explicit bending; 4 ms already
    # leaves a limit cycle on 25 m of uniform 5 cm); vehicle_dt_s / dt_s must be an integer
    dt_s: Annotated[float, Interval(ge=1e-5, le=0.01)] = 0.02 / 6
    # vehicle, feeder command, sensor and coupling step
    vehicle_dt_s: Annotated[float, Interval(ge=1e-4, le=0.05)] = 0.02
    # Newton iterations (tridiagonal solves) of the first projection per substep; the drag
    # step adds one more
    constraint_iterations: Annotated[int, Interval(ge=1, le=50)] = 20
    # the run
    feeder_initial: Literal["brake", "free", "pwm"] = "brake"
    feeder_initial_pwm: Thrust = 0.0
    rov_script: tuple[ScriptedCommand, ...] = ()
    seed: Seed = 0

    def __post_init__(self) -> None:
        validate_scenario(self)

    @property
    def substeps(self) -> int:
        return round(self.vehicle_dt_s / self.dt_s)


# ------------------------------------------------------------------------------------------
# validation
# ------------------------------------------------------------------------------------------


def validate_scenario(s: PlantScenario) -> None:
    """Raise :class:`ScenarioError` naming the first bad key."""
    scenario_values(PlantScenario, s, "")
    vs = s.vsystem
    for prefix, cls, record in (
        ("motor", FeederMotorParams, s.motor),
        ("feeder", FeederParams, s.feeder),
        ("kinematic", KinematicVehicleParams, s.kinematic),
        ("vsystem", VSystemParams, vs),
        ("tether", TetherParams, vs.tether),
        ("buoy", BuoyParams, vs.buoy),
        ("ballast", BallastParams, vs.ballast),
        ("water", WaterParams, vs.water),
    ):
        if not isinstance(record, cls):
            raise ScenarioError(f"{prefix}: expected {cls.__name__}, got {type(record).__name__}")
        scenario_values(cls, record, prefix)
    if s.feeder_position_m[2] < 0.0:
        raise ScenarioError("feeder_position_m[2]: must be >= 0 (z is down, surface at 0)")
    if s.rov_position_m[2] < 0.0:
        raise ScenarioError("rov_position_m[2]: must be >= 0 (z is down, surface at 0)")
    if s.fine_segment_m > s.coarse_segment_m:
        raise ScenarioError("fine_segment_m: must be <= coarse_segment_m")
    n_sub = s.vehicle_dt_s / s.dt_s
    if abs(n_sub - round(n_sub)) > 1e-6 or round(n_sub) < 1:
        raise ScenarioError("vehicle_dt_s: must be a whole multiple of dt_s")
    ell = vs.arm_length_m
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
    last = -math.inf
    for i, sc in enumerate(s.rov_script):
        key = f"rov_script[{i}]"
        scenario_values(ScriptedCommand, sc, key)
        if sc.t_s < last:
            raise ScenarioError(f"{key}.t_s: must be non-decreasing")
        last = sc.t_s
        if isinstance(sc.command, RovSetpoint):
            scenario_values(ScriptedSetpoint, sc.command, key)
        elif isinstance(sc.command, RovThrust):
            scenario_values(ScriptedThrust, sc.command, key)
        else:
            kind = type(sc.command).__name__
            raise ScenarioError(f"{key}: expected RovSetpoint or RovThrust, got {kind}")
    last = -math.inf
    for i, cp in enumerate(s.current_schedule):
        scenario_values(CurrentPoint, cp, f"current_schedule[{i}]")
        if cp.t_s < last:
            raise ScenarioError(f"current_schedule[{i}].t_s: must be non-decreasing")
        last = cp.t_s


# The records of a scenario file, by the table that holds them ("" the top level); the feeder's
# bounds are the core's (declared_bounds(FeederParams)), worded as the core words them.
SCENARIO_RECORDS: dict[str, type[Any]] = {
    "": PlantScenario,
    "motor": FeederMotorParams,
    "kinematic": KinematicVehicleParams,
    "rov": RovParams,
    "flex": FlexSensorParams,
    "usv": UsvParams,
    "usv.waves": WaveParams,
    "vsystem": VSystemParams,
    "tether": TetherParams,
    "buoy": BuoyParams,
    "ballast": BallastParams,
    "water": WaterParams,
}

# key -> (lo, hi) of every number of a scenario whose declared bound has both ends, read from
# the fields' metadata (for messages, docs and tests; the fields are the one declaration)
RANGES: MappingProxyType[str, tuple[float, float]] = MappingProxyType(
    {
        f"{prefix}.{name}" if prefix else name: (b.lo, b.hi)
        for prefix, cls in SCENARIO_RECORDS.items()
        for name, b in value_bounds(cls).items()
        if b.lo is not None and b.hi is not None
    }
)
