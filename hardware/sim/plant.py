"""The simulated plant of issue 3: tether (lumped mass, numba), V-system, feeder, vehicle and
flex sensor composed and stepped together; the runtime and the evaluation code talk to it.

Stepping: the vehicle, the feeder command, the sensor and the coupling run at
``scenario.vehicle_dt_s`` (10 ms); each such step the tether kernel does
``vehicle_dt_s / dt_s`` substeps with the ROV attachment moving linearly between the vehicle's
two poses and returns the mean pull, which the vehicle gets on its next step. Plant time is an
integer count of vehicle steps (no float drift; bit-identical runs for the same seed).

With a ``[usv]`` (issue 14, docs/usv.md) the feeder rides on :class:`~hardware.sim.usv.UsvModel`:
each vehicle step the USV steps first (with the tether's tension at the feeder from the last
step), then node 0 moves from the old to the new point where the cable enters the water (the
feeder point, its depth clamped at the surface), on the same path as the moving feeder.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from controller.signals import (
    FeederCommand,
    FlexSample,
    RovCommand,
    UsvTarget,
    UsvTelemetry,
    VehicleTelemetry,
)
from hardware.sim.feeder import FeederModel
from hardware.sim.flex import FlexSensorModel
from hardware.sim.kinematic import KinematicVehicle
from hardware.sim.params import FlexSensorParams, PlantScenario, RovParams
from hardware.sim.rov import RovModel
from hardware.sim.tether import Tether
from hardware.sim.usv import UsvModel
from hardware.sim.vehicle import SimVehicle

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class PlantSnapshot:
    """The full state at one instant, for the 3D view and the recordings (copies). Satisfies
    ``app.runtime.api.PlantView`` (tests/sim/test_plant_view.py checks it with mypy)."""

    t_s: float
    nodes_m: FloatArray  # (N, 3), node 0 at the feeder
    buoys_m: FloatArray | None  # (2, 3): B1 (station side), B2 (ROV side)
    ballast_m: FloatArray | None
    rov_position_m: FloatArray
    rov_yaw_rad: float
    attachment_m: FloatArray
    feeder_position_m: FloatArray
    true_gap_m: float | None
    bend_rad: float | None
    pull_n: float  # magnitude of the tether force on the ROV
    pull_vector_n: FloatArray
    feeder_tension_n: float
    deployed_length_m: float  # true (sum of rest lengths)
    line_speed_m_s: float
    encoder_ticks: int
    current_m_s: FloatArray
    thruster_power_w: float
    segment_length_error_max: float  # since the start
    # the USV carrying the feeder (issue 14); None with a fixed feeder
    usv_position_m: FloatArray | None = None  # centre on the waterline, z down (= -heave)
    usv_velocity_m_s: FloatArray | None = None  # over ground, horizontal
    usv_yaw_rad: float | None = None  # heading from +x (north), clockwise
    usv_pitch_rad: float | None = None  # bow up positive
    usv_roll_rad: float | None = None  # starboard down positive
    usv_tether_force_n: FloatArray | None = None  # the tension at the feeder, on the USV


class Plant:
    """See the module docstring. ``rng`` seeds the sensor noise (the physics is noise-free)."""

    def __init__(self, scenario: PlantScenario, rng: np.random.Generator) -> None:
        self.scenario = s = scenario
        self._rng = rng
        self._vdt = s.vehicle_dt_s
        self._nsub = s.substeps
        self._k = 0
        self._t_requested = 0.0
        pos = np.array(s.rov_position_m, dtype=float)
        self._end_mass_kg = 0.0
        self.vehicle: SimVehicle
        if s.vehicle == "rov":
            self.vehicle = RovModel(s.rov if s.rov is not None else RovParams(), pos, s.rov_yaw_rad)
            rp = self.vehicle.params
            # the ROV's inertia along the tether (surge: mass + added mass)
            self._end_mass_kg = float(rp.mass_kg + rp.added_mass_surge_kg)
        else:
            self.vehicle = KinematicVehicle(s.kinematic, pos, s.rov_yaw_rad)
            self._end_mass_kg = 0.0
        self._feeder0 = np.array(s.feeder_position_m, dtype=float)
        self._feeder_vel = np.array(s.feeder_velocity_m_s, dtype=float)
        self._feeder_moves = bool(np.any(self._feeder_vel != 0.0))
        # the feeder on a USV (issue 14): the USV's feeder point moves node 0
        self.usv: UsvModel | None = None
        self._usv_force_n = np.zeros(3)
        if s.usv is not None:
            centre = UsvModel.centre_for_feeder(
                s.usv, (s.feeder_position_m[0], s.feeder_position_m[1])
            )
            self.usv = UsvModel(s.usv, centre, depth_m=s.seabed_depth_m)
            self._feeder0 = self._usv_entry_point()
        self._feeder_now = self._feeder0.copy()
        self.tether = Tether(
            s.vsystem,
            s.deployed_length_m,
            self._feeder0.copy(),
            self.vehicle.attachment_point_m(),
            s.rov_yaw_rad,
            compliant=s.compliant,
            offset_m=s.vsystem_offset_m,
            initial_gap_m=s.initial_gap_m,
            fine_m=s.fine_segment_m,
            coarse_m=s.coarse_segment_m,
            margin_m=s.fine_margin_m,
            slack_layout=s.slack_layout,
            cable_added_mass_coefficient=s.cable_added_mass_coefficient,
            buoy_added_mass_coefficient=s.buoy_added_mass_coefficient,
            ballast_added_mass_coefficient=s.ballast_added_mass_coefficient,
            buoy_drag_area_m2=s.buoy_drag_area_m2,
            ballast_drag_area_m2=s.ballast_drag_area_m2,
            seabed_depth_m=s.seabed_depth_m,
            seabed_friction=s.seabed_friction,
        )
        self.feeder = FeederModel(
            s.feeder,
            s.motor,
            s.vsystem.t1c_n,
            s.motor.backdrive_coulomb_n,
            s.motor.backdrive_viscous_n_s_m,
        )
        if s.feeder_initial == "free":
            self.feeder.set_command(FeederCommand(pwm=0.0, enable=False, brake=False))
        elif s.feeder_initial == "pwm":
            self.feeder.set_command(FeederCommand(pwm=s.feeder_initial_pwm))
        self.flex: FlexSensorModel | None = None
        if s.compliant:
            self.flex = FlexSensorModel(s.flex if s.flex is not None else FlexSensorParams(), rng)
        self._span_m = 0.110 if self.flex is None else float(self.flex.params.length_m)
        self._script = list(s.rov_script)
        self._script_i = 0
        self._current = np.array(s.current_m_s, dtype=float)
        self._current_override: np.ndarray | None = None
        self.pull_vector_n = np.zeros(3)
        self._out = np.zeros(8)
        self._max_err = self.tether.segment_length_error()
        self._telemetry_seq = 0
        self._apply_script(0.0)
        self._update_current(0.0)
        self.feeder.maybe_sample(0.0)
        self._bend = self.tether.bend_rad(self._span_m)
        if self.flex is not None and self._bend is not None:
            self.flex.update(0.0, self._bend)

    # -- time ----------------------------------------------------------------------------------
    @property
    def t_s(self) -> float:
        return self._k * self._vdt

    def step(self, dt_s: float) -> None:
        """Advance the requested time by ``dt_s``; the plant moves in whole vehicle steps
        (``vehicle_dt_s``), the remainder is kept, so many small steps add up exactly."""
        if not math.isfinite(dt_s) or dt_s < 0.0:
            raise ValueError(f"dt_s: must be finite and >= 0, got {dt_s!r}")
        self.advance_to(max(self._t_requested, self.t_s) + dt_s)

    def advance_to(self, t_s: float) -> None:
        """Step the plant until its time reaches ``t_s`` (rounded down to a vehicle step)."""
        if not math.isfinite(t_s):
            raise ValueError(f"t_s: must be finite, got {t_s!r}")
        self._t_requested = max(self._t_requested, t_s)
        k_target = math.floor(t_s / self._vdt + 1e-6)
        while self._k < k_target:
            self._step_once()

    # -- inputs ---------------------------------------------------------------------------------
    def command_vehicle(self, cmd: RovCommand) -> None:
        self.vehicle.command(cmd)

    def set_current(self, vec: np.ndarray | tuple[float, float, float]) -> None:
        """Set a uniform current (world frame, m/s); overrides the scenario's schedule."""
        c = np.asarray(vec, dtype=float)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise ValueError(f"current: must be 3 finite numbers, got {vec!r}")
        self._current_override = c.copy()
        self._current = c.copy()

    def _update_current(self, t: float) -> None:
        if self._current_override is not None:
            self._current = self._current_override
            return
        sched = self.scenario.current_schedule
        if not sched:
            return
        ts = [p.t_s for p in sched]
        cs = np.array([p.current_m_s for p in sched], dtype=float)
        self._current = np.array([np.interp(t, ts, cs[:, d]) for d in range(3)])

    def _apply_script(self, t: float) -> None:
        while self._script_i < len(self._script) and self._script[self._script_i].t_s <= t + 1e-9:
            self.vehicle.command(self._script[self._script_i].command)
            self._script_i += 1

    def command_usv(self, target: UsvTarget) -> None:
        """A position target (or hold) for the USV's autopilot; ValueError without a USV."""
        if self.usv is None:
            raise ValueError("this scenario has no [usv] (the feeder is fixed)")
        self.usv.command(target)

    def usv_telemetry(self, seq: int) -> UsvTelemetry | None:
        return None if self.usv is None else self.usv.telemetry(self.t_s, seq)

    def _usv_entry_point(self) -> np.ndarray:
        """Node 0 on a USV: its feeder point, the depth clamped at the surface as for the
        moving feeder below. A wave that lifts the feeder out of the water leaves the cable
        hanging straight down from it through the air (not modelled: the nodes stay in the
        water) and entering the water below it."""
        assert self.usv is not None
        p = self.usv.feeder_point_m()
        p[2] = max(p[2], 0.0)
        return p

    def _feeder_position(self, t: float) -> np.ndarray:
        """The feeder point at time ``t`` of this step: the fixed or constant-velocity
        feeder, or (with a USV) where the USV's last step left it."""
        if self.usv is not None:
            return self._feeder_now
        if not self._feeder_moves:
            return self._feeder0
        p: np.ndarray = self._feeder0 + self._feeder_vel * t
        p[2] = max(p[2], 0.0)
        return p

    # -- the step -------------------------------------------------------------------------------
    def _step_once(self) -> None:
        t0 = self.t_s
        self._apply_script(t0)
        self._update_current(t0)
        veh = self.vehicle
        end0 = veh.attachment_point_m()
        if self._end_mass_kg > 0.0:
            # a dynamic vehicle: the tether's end carries the ROV's mass over this step (a taut
            # tether stops it), then the ROV steps with the tether's mean force. The end starts
            # where the tether left it and heads for the ROV's predicted attachment point, so a
            # difference between the two is spread over the step instead of a jump.
            end1 = end0 + self._vdt * veh.attachment_velocity_m_s()
            end0 = self.tether.x[self.tether.n - 1].copy()
        else:
            veh.step(self._vdt, self.pull_vector_n, self._current)
            end1 = veh.attachment_point_m()
        end1[2] = max(end1[2], 0.0)
        f0 = self._feeder_position(t0).copy()
        if self.usv is not None:
            # the USV steps with the tether's tension from the last step, carrying node 0
            self.usv.step(self._vdt, self._usv_force_n, self._current)
            self._feeder_now = self._usv_entry_point()
        f1 = self._feeder_position(t0 + self._vdt)
        out = self._out
        self.tether.advance(
            f0,
            f1,
            end0,
            end1,
            self._end_mass_kg,
            self.feeder.state,
            self._current,
            self._vdt / self._nsub,
            self._nsub,
            self.scenario.constraint_iterations,
            out,
        )
        self.pull_vector_n = out[0:3].copy()
        if self.usv is not None:
            self._usv_force_n = self._feeder_force_n(float(out[3]))
        if self._end_mass_kg > 0.0:
            veh.step(self._vdt, self.pull_vector_n, self._current)
        if out[4] > self._max_err:
            self._max_err = float(out[4])
        self.feeder.on_paid(float(out[6]))
        self._k += 1
        t1 = self.t_s
        self.feeder.maybe_sample(t1)
        self._bend = self.tether.bend_rad(self._span_m)
        if self.flex is not None and self._bend is not None:
            self.flex.update(t1, self._bend)

    def _feeder_force_n(self, tension_n: float) -> np.ndarray:
        """The tether's pull on the feeder (world, N): the first segment's mean tension over
        the step (a cable cannot push) along node 0 -> node 1."""
        x = self.tether.x
        d = x[1] - x[0]
        ll = float(np.linalg.norm(d))
        if ll <= 1e-12 or tension_n <= 0.0:
            return np.zeros(3)
        return np.asarray(tension_n * d / ll)

    # -- outputs ----------------------------------------------------------------------------------
    def flex_sample(self) -> FlexSample | None:
        return None if self.flex is None else self.flex.sample()

    def vehicle_telemetry(self, seq: int | None = None) -> VehicleTelemetry:
        """The ROV's telemetry now, with its position in the local frame (north = plant x,
        east = plant y; hardware/sim/rig.py); ``seq`` defaults to the plant's own count."""
        if seq is None:
            self._telemetry_seq += 1
            seq = self._telemetry_seq
        pos = self.vehicle.position_m
        return dataclasses.replace(
            self.vehicle.telemetry(self.t_s, seq), north_m=float(pos[0]), east_m=float(pos[1])
        )

    @property
    def true_gap_m(self) -> float | None:
        return self.tether.gap_m()

    @property
    def bend_rad(self) -> float | None:
        return self._bend

    @property
    def pull_n(self) -> float:
        return float(np.linalg.norm(self.pull_vector_n))

    @property
    def current_m_s(self) -> np.ndarray:
        return self._current.copy()

    @property
    def segment_length_error_max(self) -> float:
        return self._max_err

    def snapshot(self) -> PlantSnapshot:
        tt = self.tether
        b = tt.bodies
        x = tt.positions()
        veh = self.vehicle
        u = self.usv
        return PlantSnapshot(
            t_s=self.t_s,
            nodes_m=x.copy(),
            buoys_m=None if b is None else np.array([x[b.buoy1], x[b.buoy2]]),
            ballast_m=None if b is None else x[b.ballast].copy(),
            rov_position_m=np.array(veh.position_m, dtype=float),
            rov_yaw_rad=float(veh.yaw_rad),
            attachment_m=veh.attachment_point_m(),
            feeder_position_m=x[0].copy(),
            true_gap_m=tt.gap_m(),
            bend_rad=self._bend,
            pull_n=self.pull_n,
            pull_vector_n=self.pull_vector_n.copy(),
            feeder_tension_n=self.feeder.tension_n,
            deployed_length_m=tt.deployed_length_m,
            line_speed_m_s=self.feeder.line_speed_m_s,
            encoder_ticks=self.feeder.ticks,
            current_m_s=self._current.copy(),
            thruster_power_w=float(veh.thruster_power_w),
            segment_length_error_max=self._max_err,
            usv_position_m=None if u is None else u.position_m,
            usv_velocity_m_s=None if u is None else u.velocity_m_s,
            usv_yaw_rad=None if u is None else float(u.psi_rad),
            usv_pitch_rad=None if u is None else float(u.pitch_rad),
            usv_roll_rad=None if u is None else float(u.roll_rad),
            usv_tether_force_n=None if u is None else self._usv_force_n.copy(),
        )
