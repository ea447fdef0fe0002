"""A prescribed-motion vehicle: follows its commands with bounded acceleration and rates and
ignores the tether force (which it records). The Section 3.3 validation uses it so that the
tether's behaviour is tested independently of the ROV dynamics (the paper's Vortex ROV is
"speed-controlled in open loop": the desired 0.4 m/s is reached after 1.3 s)."""

from __future__ import annotations

import math

import numpy as np

from controller.signals import RovCommand, RovSetpoint, RovThrust, SpeedSource, VehicleTelemetry
from hardware.sim.params import KinematicVehicleParams


def _wrap_pi(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _toward(value: float, target: float, max_step: float) -> float:
    if target > value + max_step:
        return value + max_step
    if target < value - max_step:
        return value - max_step
    return target


class KinematicVehicle:
    """Same interface as :class:`hardware.sim.rov.RovModel` (:class:`SimVehicle`)."""

    def __init__(self, params: KinematicVehicleParams, position_m: np.ndarray, yaw_rad: float):
        pos = np.asarray(position_m, dtype=float)
        if pos.shape != (3,) or not np.all(np.isfinite(pos)):
            raise ValueError(f"position_m: must be 3 finite numbers, got {position_m!r}")
        if not math.isfinite(yaw_rad):
            raise ValueError(f"yaw_rad: must be finite, got {yaw_rad!r}")
        self.params = params
        self.position_m = pos.copy()
        self.velocity_m_s = np.zeros(3)
        self.yaw_rad = float(yaw_rad)
        self.yaw_rate_rad_s = 0.0
        self.surge_speed_m_s = 0.0
        self.sway_speed_m_s = 0.0
        self.heave_speed_m_s = 0.0
        self.thruster_power_w = 0.0
        self.vertical_thrust_n = 0.0
        self.tether_force_n = np.zeros(3)
        self._cmd: RovCommand = RovSetpoint(0.0, float(pos[2]), float(yaw_rad))

    def command(self, cmd: RovCommand) -> None:
        if isinstance(cmd, RovSetpoint):
            vals = (cmd.surge_speed_m_s, cmd.sway_speed_m_s, cmd.depth_m, cmd.yaw_rad)
        elif isinstance(cmd, RovThrust):
            vals = (cmd.surge, cmd.yaw, cmd.sway, 0.0 if cmd.depth_m is None else cmd.depth_m)
            if not all(-1.0 <= v <= 1.0 for v in (cmd.surge, cmd.yaw, cmd.sway)):
                raise ValueError("RovThrust: surge, yaw, sway must be in [-1, 1]")
        else:
            raise TypeError(f"command: expected RovSetpoint or RovThrust, got {type(cmd).__name__}")
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"command: values must be finite, got {cmd!r}")
        self._cmd = cmd

    @property
    def active_command(self) -> RovCommand:
        return self._cmd

    def _offset_world(self) -> tuple[float, float, float]:
        p = self.params
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        return (
            c * p.attachment_x_m - s * p.attachment_y_m,
            s * p.attachment_x_m + c * p.attachment_y_m,
            p.attachment_z_m,
        )

    def attachment_point_m(self) -> np.ndarray:
        ox, oy, oz = self._offset_world()
        x, y, z = self.position_m
        return np.array([x + ox, y + oy, max(0.0, z + oz)])

    def attachment_velocity_m_s(self) -> np.ndarray:
        ox, oy, _ = self._offset_world()
        r = self.yaw_rate_rad_s
        v = self.velocity_m_s
        return np.array([v[0] - r * oy, v[1] + r * ox, v[2]])

    def step(self, dt_s: float, tether_force_n: np.ndarray, current_m_s: np.ndarray) -> None:
        del current_m_s  # prescribed motion over ground
        p = self.params
        self.tether_force_n = np.asarray(tether_force_n, dtype=float).copy()
        cmd = self._cmd
        dv = p.surge_accel_m_s2 * dt_s
        depth: float | None
        if isinstance(cmd, RovSetpoint):
            u_t, v_t, depth, yaw_t = (
                cmd.surge_speed_m_s,
                cmd.sway_speed_m_s,
                cmd.depth_m,
                cmd.yaw_rad,
            )
            e = _wrap_pi(yaw_t - self.yaw_rad)
            r = _toward(0.0, e / dt_s, p.yaw_rate_rad_s)
        else:
            u_t, v_t = cmd.surge * p.max_speed_m_s, cmd.sway * p.max_speed_m_s
            depth = cmd.depth_m
            r = cmd.yaw * p.yaw_rate_rad_s
        u_t = max(-p.max_speed_m_s, min(p.max_speed_m_s, u_t))
        v_t = max(-p.max_speed_m_s, min(p.max_speed_m_s, v_t))
        self.surge_speed_m_s = _toward(self.surge_speed_m_s, u_t, dv)
        self.sway_speed_m_s = _toward(self.sway_speed_m_s, v_t, dv)
        z = float(self.position_m[2])
        w = 0.0 if depth is None else _toward(0.0, (depth - z) / dt_s, p.heave_speed_m_s)
        self.yaw_rad += r * dt_s
        self.yaw_rate_rad_s = r
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        u, v = self.surge_speed_m_s, self.sway_speed_m_s
        vel = self.velocity_m_s
        vel[0] = c * u - s * v
        vel[1] = s * u + c * v
        vel[2] = w
        self.heave_speed_m_s = w
        pos = self.position_m
        pos += dt_s * vel
        if pos[2] < 0.0:
            pos[2] = 0.0

    def telemetry(self, t_s: float, seq: int) -> VehicleTelemetry:
        cmd = self._cmd
        return VehicleTelemetry(
            t_s=t_s,
            seq=seq,
            speed_m_s=self.surge_speed_m_s,
            speed_source=SpeedSource.MEASURED,
            depth_m=float(self.position_m[2]),
            yaw_rad=_wrap_pi(self.yaw_rad),
            surge_thrust=cmd.surge if isinstance(cmd, RovThrust) else None,
            speed_command_m_s=cmd.surge_speed_m_s if isinstance(cmd, RovSetpoint) else None,
        )
