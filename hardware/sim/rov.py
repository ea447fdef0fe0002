"""The simulated BlueROV2-Heavy-like vehicle: a 4-DOF (surge, sway, heave, yaw) body with its
thrusters and its own low-level loops (Sections 3.2, 3.4, 3.5 and 4.3 of the paper).

Frames (shared by every plant part): world x forward (away from the feeder), y right, z DOWN,
water surface z = 0, depth = z; yaw positive to the right (clockwise seen from above), as
ArduSub. Body frame x forward, y right (starboard), z down. Roll and pitch are assumed
stabilised (the paper's vehicle has P loops on them, Section 3.5), so only four DOF move.

Equations of motion (Fossen 2011, 4-DOF diagonal form, origin at the centre of gravity)::

    (m + A_u) du/dt = X + (m + A_v) v r - (X_u + X_uu |u_r|) u_r
    (m + A_v) dv/dt = Y - (m + A_u) u r - (Y_v + Y_vv |v_r|) v_r
    (m + A_w) dw/dt = Z - B_net       - (Z_w + Z_ww |w_r|) w_r
    (I_z + A_r) dr/dt = N - (A_v - A_u) u_r v_r - (N_r + N_rr |r|) r

with u_r = u - u_current (body frame; the water current enters through the damping and the
Munk moment only), X, Y, Z, N the thruster plus tether loads in the body frame and B_net the
net buoyancy (positive = floats up). The damping is integrated semi-implicitly (the velocity
update divides by ``1 + dt (d_l + d_q |v_r|) / M``), so the step is stable at any dt and the
steady state is exactly the damping balance.

Coefficients (defaults) and their sources:

* mass 13.5 kg, I_z 0.37 kg.m^2, added mass A_u 6.36 kg, A_v 7.12 kg, A_w 18.68 kg,
  A_r 0.222 kg.m^2, linear damping X_u 13.7 N.s/m, Y_v 0, Z_w 33.0 N.s/m, N_r 0,
  quadratic damping X_uu 141 N.s^2/m^2, Y_vv 217, Z_ww 190, N_rr 1.5 N.m.s^2/rad^2, thruster
  positions (0.156, +-0.111, 0.085) m (horizontal, at 45 deg) and (+-0.120, +-0.218, 0) m
  (vertical): von Benzon, Schiøler, Kofoed, Rotne and Sørensen, "An Open-Source Benchmark
  Simulator: Control of a BlueROV2 Underwater Robot", J. Mar. Sci. Eng. 2022, 10, 1898
  (Table A1; the hydrodynamic values are those identified by C.-J. Wu, "6-DoF Modelling and
  Control of a Remotely Operated Vehicle", Flinders University thesis, 2018).
* thrust limits per thruster: Blue Robotics T200 bollard data, +4.52 kgf forward / -3.52 kgf
  reverse at 14 V (44.3 N / 34.5 N; the published 12 V and 16 V points are 3.71/2.92 kgf and
  5.25/4.10 kgf, the BlueROV2 4S battery is 14.8 V nominal).
* power: the T200 data give power and thrust each versus motor speed; eliminating the speed,
  the electrical power follows close to the momentum-theory law P ~ |T|^1.5. We use the fitted
  curve ``P = P_full (|T| / T_max_dir)^1.5`` with P_full ~ 290 W at 14 V (between the
  published full-throttle 205 W at 12 V and 390 W at 16 V), separately for forward and
  reverse thrust (T_max_dir = forward or reverse limit). Zero at zero thrust, monotone.

Allocation: body demands (X, Y, N) for the four vectored horizontal thrusters and Z for the
four vertical ones are mapped by the pseudo-inverse of each group's configuration matrix; a
group whose solution exceeds a thruster's (asymmetric) limit is scaled down as a whole, which
keeps the direction of the demanded wrench (so a saturated yaw demand costs surge speed,
as the paper observes in Figure 7).

Command interfaces (``controller.signals``):

* ``RovSetpoint`` (simulation study, Section 3.5): PID on surge and on sway speed (over
  ground), PD on depth and on yaw ("speed-controlled with a PID control loop and with a
  proportional control loop in heave, yaw"). Default gains reach 0.4 m/s from rest in about
  1.3 s (Section 3.3: "The desired speed is reached after 1.3 s").
* ``RovThrust`` (tank experiments, Section 4.3): open-loop fractions per body axis, read as
  the PILOT's joystick command: the vehicle applies ``pilot_gain * fraction`` of the axis
  maximum (surge, sway, yaw), as ArduSub scales MANUAL_CONTROL input by its pilot gain
  (``JS_GAIN_DEFAULT`` = 0.5: ``rpyScale = 0.4 * gain`` maps the +-1000 stick to +-200 of the
  +-400 us channel range). So "25 % forward thrust" is 12.5 % of the largest pure surge force
  the allocation can produce (``thrust_command_exponent`` = 1 keeps the map linear, the
  contract of ``controller.signals``): 0.25 m/s in still water, which the steady-state model
  maps to a 0.74 m gap (the paper: "about 0.7 m"); 40 % gives 0.33 m/s and 0.92 m (the paper:
  0.8 m). ``pilot_gain = 1`` is the literal "fraction of full thrust" reading (0.37 and
  0.48 m/s). Depth is held by the depth loop when ``depth_m`` is given; without it the
  vertical thrusters are idle. Yaw: with ``thrust_yaw_mode = "rate"`` (default) the scaled yaw
  fraction is a yaw-RATE demand, ``gain * yaw * thrust_yaw_rate_full_rad_s``, tracked by a
  proportional rate loop, as ArduSub's depth-hold mode treats the pilot's yaw input (full
  channel = 45 deg x ACRO_YAW_P 4.5 = 202.5 deg/s); with ``"moment"`` it is a fraction of the
  full yaw moment. The paper gives no turn angles; the rate default makes its 11.25 % yaw an
  11.4 deg/s rate demand (10.8 deg/s reached in still water: about 70 deg in 6.5 s, then
  about 65 deg back, an S-shape), while the literal moment reading at gain 1 spins the
  vehicle at ~80 deg/s (1.4 turns in 6.5 s).

The tether force (world frame) acts at ``attachment_point_body_m`` (default the left side of
the back), so a taut tether both drags and yaws the vehicle; its vertical part moves heave
only (roll/pitch moments are absorbed by the stabilised attitude).
"""

from __future__ import annotations

import math

import numpy as np

from controller.signals import (
    RovCommand,
    RovSetpoint,
    RovThrust,
    SpeedSource,
    VehicleTelemetry,
)
from hardware.sim.params import COMMAND_DEPTH_MAX_M, SETPOINT_SPEED_MAX_M_S, RovParams

# RovParams comes from hardware.sim.params and is still imported from here by app/cli/evaluate.py
__all__ = [
    "N_THRUSTERS",
    "RovModel",
    "RovParams",
    "steady_surge_speed_m_s",
    "steady_yaw_rate_rad_s",
    "thruster_power_w",
]

# Vertical thrusters 5..8: positions (+-x, +-y), thrust direction along body z (+1 = down).
_V_POS_SIGNS = ((1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0))
_V_DIRS = (-1.0, 1.0, 1.0, -1.0)

N_THRUSTERS = 8


def _wrap_pi(angle_rad: float) -> float:
    """Wrap to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def _check_finite(name: str, value: float) -> None:
    if not math.isfinite(value):
        raise ValueError(f"{name}: must be finite, got {value!r}")


def thruster_power_w(params: RovParams, thrust_n: float) -> float:
    """Electrical power of one T200 producing ``thrust_n`` (fitted curve, see module doc)."""
    if thrust_n == 0.0:
        return 0.0
    limit = params.thruster_max_forward_n if thrust_n > 0.0 else params.thruster_max_reverse_n
    ratio = abs(thrust_n) / limit
    return float(params.thruster_full_power_w * ratio**params.thruster_power_exponent)


def _command_fraction(params: RovParams, fraction: float) -> float:
    """Fraction of the axis maximum the vehicle applies for a pilot command ``fraction``:
    ``sign(g c) |g c|^e`` with g = ``pilot_gain`` (ArduSub's joystick scaling)."""
    c = params.pilot_gain * min(1.0, max(-1.0, fraction))
    e = params.thrust_command_exponent
    return c if e == 1.0 else math.copysign(abs(c) ** e, c)


def _damping_balance(d_lin: float, d_quad: float, force: float) -> float:
    """Speed u with d_lin u + d_quad u |u| = force."""
    f = abs(force)
    if d_quad > 0.0:
        u = (-d_lin + math.sqrt(d_lin * d_lin + 4.0 * d_quad * f)) / (2.0 * d_quad)
    else:
        u = f / d_lin
    return math.copysign(u, force)


def steady_surge_speed_m_s(params: RovParams, surge_thrust_fraction: float) -> float:
    """Steady forward speed (still water, no tether) for an open-loop RovThrust surge fraction:
    the root of X_u u + X_uu u|u| = (pilot_gain * fraction)^e * F_surge_max."""
    _check_finite("surge_thrust_fraction", surge_thrust_fraction)
    if not -1.0 <= surge_thrust_fraction <= 1.0:
        raise ValueError(f"surge_thrust_fraction: must be in [-1, 1], got {surge_thrust_fraction}")
    force = _command_fraction(params, surge_thrust_fraction) * params.axis_max()[0]
    return _damping_balance(
        params.damping_linear_surge_n_s_m, params.damping_quadratic_surge_n_s2_m2, force
    )


def steady_yaw_rate_rad_s(params: RovParams, yaw_thrust_fraction: float) -> float:
    """Steady yaw rate (still water, no tether, no surge) for an open-loop RovThrust yaw."""
    _check_finite("yaw_thrust_fraction", yaw_thrust_fraction)
    c = _command_fraction(params, yaw_thrust_fraction)
    d_l, d_q = params.damping_linear_yaw_n_m_s_rad, params.damping_quadratic_yaw_n_m_s2_rad2
    if params.thrust_yaw_mode == "moment":
        return _damping_balance(d_l, d_q, c * params.axis_max()[2])
    # rate loop: k (r_ref - r) = d_l r + d_q r|r|
    k = params.yaw_rate_kp_n_m_s_rad
    r_ref = c * params.thrust_yaw_rate_full_rad_s
    a = abs(r_ref)
    if d_q > 0.0:
        r = (-(d_l + k) + math.sqrt((d_l + k) ** 2 + 4.0 * d_q * k * a)) / (2.0 * d_q)
    else:
        r = k * a / (k + d_l) if k + d_l > 0 else 0.0
    return math.copysign(r, r_ref)


class RovModel:
    """The vehicle. ``command()`` sets the active command; ``step(dt_s, tether_force_n,
    current_m_s)`` advances the physics (pure, deterministic)."""

    def __init__(self, params: RovParams, position_m: np.ndarray, yaw_rad: float) -> None:
        pos = np.asarray(position_m, dtype=float)
        if pos.shape != (3,) or not np.all(np.isfinite(pos)):
            raise ValueError(f"position_m: must be 3 finite numbers, got {position_m!r}")
        _check_finite("yaw_rad", yaw_rad)
        self.params = params
        p = params
        self._m_u = p.mass_kg + p.added_mass_surge_kg
        self._m_v = p.mass_kg + p.added_mass_sway_kg
        self._m_w = p.mass_kg + p.added_mass_heave_kg
        self._m_r = p.inertia_yaw_kg_m2 + p.added_inertia_yaw_kg_m2
        self._munk = p.added_mass_sway_kg - p.added_mass_surge_kg
        self._x_max, self._y_max, self._n_max, self._z_max = p.axis_max()
        pinv = np.linalg.pinv(p.horizontal_allocation())
        self._pinv_h = tuple(tuple(float(v) for v in row) for row in pinv)  # 4 x 3
        self._t_fwd = p.thruster_max_forward_n
        self._t_rev = p.thruster_max_reverse_n
        # state (python floats: cheaper than tiny numpy arrays in the hot loop)
        self._x, self._y, self._z = float(pos[0]), float(pos[1]), float(pos[2])
        self._psi = float(yaw_rad)
        self._u = self._v = self._w = self._r = 0.0
        # public views, updated in place every step
        self.position_m = pos.copy()
        self.velocity_m_s = np.zeros(3)
        self.thrust_n = np.zeros(N_THRUSTERS)
        self.yaw_rad = self._psi
        self.yaw_rate_rad_s = 0.0
        self.surge_speed_m_s = 0.0
        self.thruster_power_w = 0.0
        self.vertical_thrust_n = 0.0
        self.horizontal_saturation = 1.0  # 1 = unsaturated, < 1 = scaled down this step
        self.t_s = 0.0
        # command and loop memory
        self._cmd: RovCommand = RovThrust(surge=0.0, depth_m=None)
        self._i_surge = self._i_sway = 0.0
        self._prev_u = self._prev_v = 0.0
        self._u_water = 0.0  # surge through the water (u - current along the body x)
        self._sat_h = 1.0
        self._last_x = self._last_y = 0.0

    # -- interface -------------------------------------------------------------------------
    def command(self, cmd: RovCommand) -> None:
        """Set the active command (validated; NaN/inf and out-of-range values refused)."""
        if isinstance(cmd, RovSetpoint):
            for name in ("surge_speed_m_s", "sway_speed_m_s", "depth_m", "yaw_rad"):
                _check_finite(name, getattr(cmd, name))
            v_max = SETPOINT_SPEED_MAX_M_S
            if abs(cmd.surge_speed_m_s) > v_max or abs(cmd.sway_speed_m_s) > v_max:
                raise ValueError(f"surge/sway_speed_m_s: must be within +-{v_max:g} m/s")
            if not 0.0 <= cmd.depth_m <= COMMAND_DEPTH_MAX_M:
                raise ValueError(
                    f"depth_m: must be in [0, {COMMAND_DEPTH_MAX_M:g}], got {cmd.depth_m}"
                )
            if not isinstance(self._cmd, RovSetpoint):
                self._i_surge = self._i_sway = 0.0
        elif isinstance(cmd, RovThrust):
            for name in ("surge", "yaw", "sway"):
                v = getattr(cmd, name)
                _check_finite(name, v)
                if not -1.0 <= v <= 1.0:
                    raise ValueError(f"{name}: thrust fraction must be in [-1, 1], got {v}")
            if cmd.depth_m is not None:
                _check_finite("depth_m", cmd.depth_m)
                if not 0.0 <= cmd.depth_m <= COMMAND_DEPTH_MAX_M:
                    raise ValueError(
                        f"depth_m: must be in [0, {COMMAND_DEPTH_MAX_M:g}], got {cmd.depth_m}"
                    )
        else:
            raise TypeError(f"command: expected RovSetpoint or RovThrust, got {type(cmd).__name__}")
        self._cmd = cmd

    @property
    def active_command(self) -> RovCommand:
        return self._cmd

    def attachment_point_m(self) -> np.ndarray:
        """World position of the tether attachment point."""
        p = self.params
        c, s = math.cos(self._psi), math.sin(self._psi)
        return np.array(
            [
                self._x + c * p.attachment_x_m - s * p.attachment_y_m,
                self._y + s * p.attachment_x_m + c * p.attachment_y_m,
                self._z + p.attachment_z_m,
            ]
        )

    def attachment_velocity_m_s(self) -> np.ndarray:
        """World velocity of the attachment point (translation + yaw rate x offset)."""
        p = self.params
        c, s = math.cos(self._psi), math.sin(self._psi)
        ox = c * p.attachment_x_m - s * p.attachment_y_m
        oy = s * p.attachment_x_m + c * p.attachment_y_m
        vx = c * self._u - s * self._v
        vy = s * self._u + c * self._v
        return np.array([vx - self._r * oy, vy + self._r * ox, self._w])

    def telemetry(self, t_s: float, seq: int) -> VehicleTelemetry:
        cmd = self._cmd
        return VehicleTelemetry(
            t_s=t_s,
            seq=seq,
            speed_m_s=self._u,
            water_speed_m_s=self._u_water,
            speed_source=SpeedSource.MEASURED,
            depth_m=self._z,
            yaw_rad=_wrap_pi(self._psi),
            surge_thrust=cmd.surge if isinstance(cmd, RovThrust) else None,
            speed_command_m_s=cmd.surge_speed_m_s if isinstance(cmd, RovSetpoint) else None,
        )

    # -- physics ---------------------------------------------------------------------------
    def _demands(self, dt_s: float) -> tuple[float, float, float, float | None]:
        """Body demands X, Y, N and (if depth is held) Z from the active command."""
        p = self.params
        cmd = self._cmd
        u, v, r = self._u, self._v, self._r
        z_demand: float | None = None
        if isinstance(cmd, RovSetpoint):
            e_u = cmd.surge_speed_m_s - u
            e_v = cmd.sway_speed_m_s - v
            du = (u - self._prev_u) / dt_s
            dv = (v - self._prev_v) / dt_s
            x = p.surge_kp_n_s_m * e_u + p.surge_ki_n_m * self._i_surge - p.surge_kd_n_s2_m * du
            y = p.sway_kp_n_s_m * e_v + p.sway_ki_n_m * self._i_sway - p.sway_kd_n_s2_m * dv
            # conditional integration (anti-windup): hold the integral while saturated and
            # pushing further into the limit
            if not (self._sat_h < 1.0 and e_u * self._last_x > 0.0):
                self._i_surge += e_u * dt_s
            if not (self._sat_h < 1.0 and e_v * self._last_y > 0.0):
                self._i_sway += e_v * dt_s
            if p.surge_ki_n_m > 0.0:
                lim = self._x_max / p.surge_ki_n_m
                self._i_surge = min(lim, max(-lim, self._i_surge))
            if p.sway_ki_n_m > 0.0:
                lim = self._y_max / p.sway_ki_n_m
                self._i_sway = min(lim, max(-lim, self._i_sway))
            e_psi = _wrap_pi(cmd.yaw_rad - self._psi)
            n = p.yaw_kp_n_m_rad * e_psi - p.yaw_kd_n_m_s_rad * r
            depth: float | None = cmd.depth_m
        else:
            x = _command_fraction(p, cmd.surge) * self._x_max
            y = _command_fraction(p, cmd.sway) * self._y_max
            if p.thrust_yaw_mode == "rate":
                r_ref = _command_fraction(p, cmd.yaw) * p.thrust_yaw_rate_full_rad_s
                n = p.yaw_rate_kp_n_m_s_rad * (r_ref - r)
            else:
                n = _command_fraction(p, cmd.yaw) * self._n_max
            depth = cmd.depth_m
        if depth is not None:
            z_demand = p.depth_kp_n_m * (depth - self._z) - p.depth_kd_n_s_m * self._w
        self._prev_u, self._prev_v = u, v
        return x, y, n, z_demand

    def step(self, dt_s: float, tether_force_n: np.ndarray, current_m_s: np.ndarray) -> None:
        """Advance by ``dt_s`` with the tether force (world, N, acting at the attachment
        point) and the water current (world, m/s)."""
        if not (math.isfinite(dt_s) and 0.0 < dt_s <= 0.05):
            raise ValueError(f"dt_s: must be in (0, 0.05] s, got {dt_s!r}")
        fx_w, fy_w, fz_w = (
            float(tether_force_n[0]),
            float(tether_force_n[1]),
            float(tether_force_n[2]),
        )
        cx_w, cy_w, cz_w = float(current_m_s[0]), float(current_m_s[1]), float(current_m_s[2])
        if not (math.isfinite(fx_w + fy_w + fz_w) and math.isfinite(cx_w + cy_w + cz_w)):
            raise ValueError("tether_force_n / current_m_s: must be finite 3-vectors")
        p = self.params
        x_d, y_d, n_d, z_d = self._demands(dt_s)

        # horizontal allocation with direction-preserving saturation
        t = self.thrust_n
        ph = self._pinv_h
        scale = 1.0
        for i in range(4):
            row = ph[i]
            ti = row[0] * x_d + row[1] * y_d + row[2] * n_d
            t[i] = ti
            lim = self._t_fwd if ti > 0.0 else self._t_rev
            if abs(ti) > lim:  # only a saturated thruster scales (no overflow on tiny ti)
                scale = min(scale, lim / abs(ti))
        if scale < 1.0:
            for i in range(4):
                t[i] *= scale
        x_t, y_t, n_t = scale * x_d, scale * y_d, scale * n_d
        self._sat_h = scale
        self.horizontal_saturation = scale
        self._last_x, self._last_y = x_d, y_d

        # vertical allocation: t_i = d_i Z / 4, saturated as a group
        if z_d is None:
            z_t = 0.0
            for i in range(4, 8):
                t[i] = 0.0
        else:
            z_t = min(self._z_max, max(-self._z_max, z_d))
            for i in range(4):
                t[4 + i] = _V_DIRS[i] * z_t * 0.25
        power = 0.0
        for i in range(8):
            power += thruster_power_w(p, float(t[i]))
        self.thruster_power_w = power
        self.vertical_thrust_n = abs(z_t)

        # tether load in the body frame, moment about z at the attachment offset
        c, s = math.cos(self._psi), math.sin(self._psi)
        fbx = c * fx_w + s * fy_w
        fby = -s * fx_w + c * fy_w
        n_tether = p.attachment_x_m * fby - p.attachment_y_m * fbx

        # relative velocities (body)
        ucb = c * cx_w + s * cy_w
        vcb = -s * cx_w + c * cy_w
        u, v, w, r = self._u, self._v, self._w, self._r
        u_r, v_r, w_r = u - ucb, v - vcb, w - cz_w

        X = x_t + fbx + self._m_v * v * r
        Y = y_t + fby - self._m_u * u * r
        Z = z_t + fz_w - p.net_buoyancy_n
        N = n_t + n_tether - self._munk * u_r * v_r

        k_u = p.damping_linear_surge_n_s_m + p.damping_quadratic_surge_n_s2_m2 * abs(u_r)
        k_v = p.damping_linear_sway_n_s_m + p.damping_quadratic_sway_n_s2_m2 * abs(v_r)
        k_w = p.damping_linear_heave_n_s_m + p.damping_quadratic_heave_n_s2_m2 * abs(w_r)
        k_r = p.damping_linear_yaw_n_m_s_rad + p.damping_quadratic_yaw_n_m_s2_rad2 * abs(r)
        u = (self._m_u * u + dt_s * (X + k_u * ucb)) / (self._m_u + dt_s * k_u)
        v = (self._m_v * v + dt_s * (Y + k_v * vcb)) / (self._m_v + dt_s * k_v)
        w = (self._m_w * w + dt_s * (Z + k_w * cz_w)) / (self._m_w + dt_s * k_w)
        r = (self._m_r * r + dt_s * N) / (self._m_r + dt_s * k_r)

        vx = c * u - s * v
        vy = s * u + c * v
        self._x += dt_s * vx
        self._y += dt_s * vy
        self._z += dt_s * w
        if self._z < 0.0:  # the water surface: the vehicle cannot rise out of the water
            self._z = 0.0
            w = max(w, 0.0)
        self._psi += dt_s * r
        self._u, self._v, self._w, self._r = u, v, w, r
        self._u_water = u - ucb
        self.t_s += dt_s

        pos = self.position_m
        pos[0], pos[1], pos[2] = self._x, self._y, self._z
        vel = self.velocity_m_s
        vel[0], vel[1], vel[2] = vx, vy, w
        self.yaw_rad = self._psi
        self.yaw_rate_rad_s = r
        self.surge_speed_m_s = u

    @property
    def sway_speed_m_s(self) -> float:
        return self._v

    @property
    def heave_speed_m_s(self) -> float:
        return self._w
