"""The simulated USV that carries the feeder (issue 14; the paper's future work, Section 6):
a 3-DOF surface vessel (surge, sway, yaw) with a go-to / station-keeping autopilot, and
seeded irregular waves that heave and pitch it, moving the feeder point.

Frames: the plant's world frame, x = north, y = east, z down (NED; surface z = 0), heading
psi from north, positive clockwise. Body frame x forward, y right (starboard), z down.

Manoeuvring model (Fossen 2021, Ch. 6 and 10; diagonal inertia, the centre of gravity at the
origin), on the velocity through the water ``nu_r = nu - nu_c`` (uniform current nu_c)::

    (m - X_udot) du_r/dt - (m - Y_vdot) v_r r       = X - (X_u + X_|u|u |u_r|) u_r + X_t
    (m - Y_vdot) dv_r/dt + (m - X_udot) u_r r       =   - (Y_v + Y_|v|v |v_r|) v_r + Y_t
    (I_z - N_rdot) dr/dt + (m22 - m11) u_r v_r      = N - (N_r + N_|r|r |r|) r   + N_t
    dx/dt = u cos psi - v sin psi,  dy/dt = u sin psi + v cos psi,  dpsi/dt = r

(m11 = m - X_udot, m22 = m - Y_vdot; X_t, Y_t, N_t: the tether's tension at the feeder,
horizontal part, and its moment about the centre.) The rigid body's Coriolis terms are
written on nu_r too: exact for a current uniform and constant in the world frame when the
rigid-body terms are parametrised independently of the linear velocity (Fossen's property
10.1), a small approximation otherwise. Surge force X in [-X_rev, X_fwd], yaw moment
|N| <= N_max; no sway force (two fixed propellers). One step of ``dt`` holds X, N and the
tether force and integrates with classical RK4.

Autopilot (ArduRover-like: go to a point, then loiter): ``transit`` turns towards the target
(yaw-rate reference ``k_psi e_psi`` bounded by ``r_max``) and drives at
``min(U_cruise, k_p d) max(0, cos e_psi)`` (bounded acceleration); inside
``arrival_radius_m`` it switches to ``station``: the surge speed
``clamp(k_p e_along, +-U_station)`` drives the along-heading error to zero, and the heading is
held, except that beyond half the arrival radius it turns the hull (bow or stern, whichever is
nearer) towards the target, so that a steady side force (tether, current) ends with the
vessel pointing into it; beyond ``hold_radius_m`` it transits back. Speed: drag
feed-forward + ``m11 / tau_u`` (P) + integral; yaw: drag feed-forward + ``m33 / tau_r`` on
the yaw-rate error.

Waves (long-crested, linear)::

    eta(x, y, t) = sum_i a_i cos(k_i (x cos beta + y sin beta) - w_i t + phi_i)

elevation eta up, ``a_i = sqrt(2 S(w_i) dw)`` from the JONSWAP spectrum (DNV-RP-C205 3.5.5)
``S(w) = A_g (5/16) Hs^2 w_p^4 w^-5 exp(-5/4 (w/w_p)^-4) gamma^exp(-(w-w_p)^2/(2 s^2 w_p^2))``
(``A_g = 1 - 0.287 ln gamma``, s = 0.07 / 0.09; gamma = 1: Pierson-Moskowitz), scaled so that
``sum a_i^2 / 2 = (Hs/4)^2`` exactly (the band's own integral is reported as
:attr:`WaveField.band_variance_ratio`); w_i drawn uniformly within N equal bins (no repeat
period), phi_i uniform; dispersion ``w^2 = g k tanh(k h)`` (deep water without a seabed).
The vessel follows the surface (a wave follower: wavelengths much longer than the hull):
heave = eta at its centre, pitch = atan of the slope along the heading (bow up positive),
roll = -atan of the slope to starboard (starboard down positive). Waves exert no horizontal
force on the vessel (no drift forces).

Feeder point: ``p = (x, y, -eta) + R_z(psi) R_y(theta) R_x(phi) r_lever``.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from controller.signals import UsvTarget, UsvTelemetry
from hardware.sim.params import UsvParams, WaveParams

G_M_S2 = 9.81


def _wrap_pi(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def wave_spectrum(w: np.ndarray, params: WaveParams) -> np.ndarray:
    """One-sided wave spectrum S(w) (m^2 s / rad) of ``params`` at angular frequencies ``w``
    (JONSWAP; gamma forced to 1 for ``pierson_moskowitz``)."""
    hs = params.significant_height_m
    wp = 2.0 * math.pi / params.peak_period_s
    gamma = 1.0 if params.spectrum == "pierson_moskowitz" else params.peak_enhancement
    w = np.asarray(w, dtype=float)
    pm = (5.0 / 16.0) * hs**2 * wp**4 * w**-5.0 * np.exp(-1.25 * (w / wp) ** -4.0)
    if gamma == 1.0:
        return np.asarray(pm)
    sigma = np.where(w <= wp, 0.07, 0.09)
    peak = gamma ** np.exp(-((w - wp) ** 2) / (2.0 * sigma**2 * wp**2))
    return np.asarray((1.0 - 0.287 * math.log(gamma)) * pm * peak)


def wave_number(w: np.ndarray, depth_m: float | None, g: float = G_M_S2) -> np.ndarray:
    """k from ``w^2 = g k tanh(k h)`` (Newton from the deep-water value; deep without h)."""
    k: np.ndarray = np.asarray(w, dtype=float) ** 2 / g
    if depth_m is None:
        return k
    k = np.maximum(k, np.asarray(w) / math.sqrt(g * depth_m))  # start above the root
    for _ in range(50):
        th = np.tanh(k * depth_m)
        f = g * k * th - np.asarray(w) ** 2
        df = g * th + g * k * depth_m * (1.0 - th**2)
        k = k - f / df
    return np.asarray(k, dtype=float)


class WaveField:
    """Seeded long-crested irregular waves (see the module docstring); pure."""

    def __init__(self, params: WaveParams, depth_m: float | None = None) -> None:
        self.params = p = params
        n = int(p.components)
        rng = np.random.default_rng(p.seed)
        wp = 2.0 * math.pi / p.peak_period_s
        edges = np.linspace(p.frequency_min_ratio * wp, p.frequency_max_ratio * wp, n + 1)
        dw = float(edges[1] - edges[0])
        self.w = edges[:-1] + rng.uniform(0.0, 1.0, n) * dw
        self.phase = rng.uniform(0.0, 2.0 * math.pi, n)
        s = wave_spectrum(self.w, p)
        a = np.sqrt(2.0 * s * dw)
        target = (p.significant_height_m / 4.0) ** 2
        band = float(np.sum(a**2) / 2.0)
        #: the sampled band's variance over (Hs/4)^2 before scaling (truncation, A_gamma)
        self.band_variance_ratio = band / target if target > 0.0 else 1.0
        self.amplitude_m = a * math.sqrt(target / band) if band > 0.0 else np.zeros(n)
        self.k = wave_number(self.w, depth_m)
        beta = p.direction_rad
        self._kx = self.k * math.cos(beta)
        self._ky = self.k * math.sin(beta)
        self._akx = -self.amplitude_m * self._kx
        self._aky = -self.amplitude_m * self._ky
        self.calm = bool(p.significant_height_m == 0.0)

    @property
    def variance_m2(self) -> float:
        """Variance of the elevation at a fixed point: sum a_i^2 / 2 = (Hs/4)^2."""
        return float(np.sum(self.amplitude_m**2) / 2.0)

    def at(self, x: float, y: float, t: float) -> tuple[float, float, float]:
        """(eta, d eta/dx, d eta/dy) at a world point and time (eta up, metres)."""
        if self.calm:
            return 0.0, 0.0, 0.0
        ph = self._kx * x + self._ky * y - self.w * t + self.phase
        sn = np.sin(ph)
        return (
            float(self.amplitude_m @ np.cos(ph)),
            float(self._akx @ sn),
            float(self._aky @ sn),
        )


def rotation(psi: float, theta: float, phi: float) -> np.ndarray:
    """Body -> world rotation R_z(psi) R_y(theta) R_x(phi) (z down, Fossen's zyx)."""
    cp, sp = math.cos(psi), math.sin(psi)
    ct, st = math.cos(theta), math.sin(theta)
    cf, sf = math.cos(phi), math.sin(phi)
    return np.array(
        [
            [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
            [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
            [-st, ct * sf, ct * cf],
        ]
    )


UsvMode = Literal["transit", "station", "thrust"]


class UsvModel:
    """The USV (module docstring): ``command(UsvTarget)`` for the autopilot,
    ``command_thrust`` for open loop, ``step`` with the tether's force at the feeder and the
    current, ``feeder_point_m()`` and ``telemetry()`` out. Pure: state in, state out."""

    def __init__(
        self,
        params: UsvParams,
        centre_m: tuple[float, float],
        depth_m: float | None = None,
        t_s: float = 0.0,
    ) -> None:
        self.params = p = params
        self.waves = WaveField(p.waves, depth_m)
        self._lever = np.array([p.lever_arm_x_m, p.lever_arm_y_m, p.lever_arm_z_m])
        self._coef = (
            p.m11,
            p.m22,
            p.m33,
            p.damping_linear_surge_n_s_m,
            p.damping_quadratic_surge_n_s2_m2,
            p.damping_linear_sway_n_s_m,
            p.damping_quadratic_sway_n_s2_m2,
            p.damping_linear_yaw_n_m_s_rad,
            p.damping_quadratic_yaw_n_m_s2_rad2,
        )
        # state: world position and heading, body velocity over ground
        self.x_m = float(centre_m[0])
        self.y_m = float(centre_m[1])
        self.psi_rad = float(p.heading_rad)
        self.u_m_s = 0.0
        self.v_m_s = 0.0
        self.r_rad_s = 0.0
        # autopilot: hold where it starts
        self.mode: UsvMode = "station"
        self.target_m = (self.x_m, self.y_m)
        self.holding = True
        self._psi_hold = self.psi_rad
        self._u_ref = 0.0
        self._integral_n = 0.0
        self._thrust = (0.0, 0.0)
        self.surge_force_n = 0.0
        self.yaw_moment_n_m = 0.0
        self.tether_force_n = np.zeros(3)
        self.t_s = t_s
        self.heave_m = 0.0  # up
        self.pitch_rad = 0.0
        self.roll_rad = 0.0
        self._update_waves(t_s)

    @staticmethod
    def centre_for_feeder(params: UsvParams, feeder_xy: tuple[float, float]) -> tuple[float, float]:
        """The vessel's centre that puts the (level) feeder point at ``feeder_xy``."""
        r = rotation(params.heading_rad, 0.0, 0.0) @ np.array(
            [params.lever_arm_x_m, params.lever_arm_y_m, 0.0]
        )
        return float(feeder_xy[0] - r[0]), float(feeder_xy[1] - r[1])

    # -- commands -------------------------------------------------------------------------
    def command(self, target: UsvTarget) -> None:
        """Go to and hold ``target`` (north = x, east = y), or ``hold``: keep the position
        the vessel has when the hold begins. Non-finite or out-of-range targets raise."""
        if not isinstance(target, UsvTarget):
            raise TypeError(f"expected UsvTarget, got {type(target).__name__}")
        if target.hold:
            if not self.holding or self.mode == "thrust":
                self.target_m = (self.x_m, self.y_m)
                self._enter_station()
            self.holding = True
            return
        lim = self.params.target_range_max_m
        for name, value in (("north_m", target.north_m), ("east_m", target.east_m)):
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"UsvTarget.{name}: expected a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"UsvTarget.{name}: must be finite, got {value!r}")
        if math.hypot(target.north_m, target.east_m) > lim:
            raise ValueError(f"UsvTarget: must be within {lim:g} m of the origin")
        self.holding = False
        self.target_m = (float(target.north_m), float(target.east_m))
        if self.mode == "thrust":
            self.mode = "transit"
        if self.mode == "station" and self._distance() > self.params.arrival_radius_m:
            self.mode = "transit"

    def command_thrust(self, surge_n: float, yaw_n_m: float) -> None:
        """Open loop (tests, sim controls): constant surge force and yaw moment, clamped to
        the limits; the autopilot is off until the next :meth:`command`."""
        p = self.params
        if not (math.isfinite(surge_n) and math.isfinite(yaw_n_m)):
            raise ValueError("command_thrust: surge_n and yaw_n_m must be finite")
        self.mode = "thrust"
        self.holding = False
        self._thrust = (
            _clamp(surge_n, -p.thrust_max_reverse_n, p.thrust_max_forward_n),
            _clamp(yaw_n_m, -p.yaw_moment_max_n_m, p.yaw_moment_max_n_m),
        )

    def _enter_station(self) -> None:
        self.mode = "station"
        self._psi_hold = self.psi_rad

    def _distance(self) -> float:
        return math.hypot(self.target_m[0] - self.x_m, self.target_m[1] - self.y_m)

    # -- the autopilot ----------------------------------------------------------------------
    def _autopilot(self, dt: float) -> tuple[float, float]:
        p = self.params
        if self.mode == "thrust":
            return self._thrust
        ex = self.target_m[0] - self.x_m
        ey = self.target_m[1] - self.y_m
        d = math.hypot(ex, ey)
        if self.mode == "transit" and d <= p.arrival_radius_m:
            self._enter_station()
        elif self.mode == "station" and d > p.hold_radius_m:
            self.mode = "transit"
        psi = self.psi_rad
        if self.mode == "transit":
            e_psi = _wrap_pi(math.atan2(ey, ex) - psi)
            u_d = min(p.cruise_speed_m_s, p.position_gain_1_s * d) * max(0.0, math.cos(e_psi))
        else:
            if d > 0.5 * p.arrival_radius_m:
                # drifted off: align the hull with the offset (bow or stern towards the
                # target, whichever is nearer), so surge alone can close it
                b = math.atan2(ey, ex)
                self._psi_hold = b if math.cos(b - psi) >= 0.0 else _wrap_pi(b + math.pi)
            e_psi = _wrap_pi(self._psi_hold - psi)
            along = ex * math.cos(psi) + ey * math.sin(psi)
            u_d = _clamp(
                p.position_gain_1_s * along, -p.station_speed_max_m_s, p.station_speed_max_m_s
            )
        step = p.acceleration_max_m_s2 * dt
        self._u_ref += _clamp(u_d - self._u_ref, -step, step)
        u_ref = self._u_ref
        e_u = u_ref - self.u_m_s
        x_ff = (
            p.damping_linear_surge_n_s_m + p.damping_quadratic_surge_n_s2_m2 * abs(u_ref)
        ) * u_ref
        x = x_ff + p.m11 / p.speed_time_constant_s * e_u + self._integral_n
        x_sat = _clamp(x, -p.thrust_max_reverse_n, p.thrust_max_forward_n)
        if x_sat == x or (x - x_sat) * e_u < 0.0:  # conditional integration (anti-windup)
            self._integral_n += (
                p.m11 / (p.speed_time_constant_s * p.speed_integral_time_s) * e_u * dt
            )
            lim = 0.5 * p.thrust_max_forward_n
            self._integral_n = _clamp(self._integral_n, -lim, lim)
        r_d = _clamp(p.heading_gain_1_s * e_psi, -p.yaw_rate_max_rad_s, p.yaw_rate_max_rad_s)
        n_ff = (
            p.damping_linear_yaw_n_m_s_rad + p.damping_quadratic_yaw_n_m_s2_rad2 * abs(r_d)
        ) * r_d
        n = n_ff + p.m33 / p.yaw_rate_time_constant_s * (r_d - self.r_rad_s)
        return x_sat, _clamp(n, -p.yaw_moment_max_n_m, p.yaw_moment_max_n_m)

    # -- the dynamics -----------------------------------------------------------------------
    def _deriv(
        self,
        s: tuple[float, float, float, float, float, float],
        xf: float,
        yf: float,
        nf: float,
        cx: float,
        cy: float,
    ) -> tuple[float, float, float, float, float, float]:
        m11, m22, m33, xu, xuu, yv, yvv, nr, nrr = self._coef
        _, _, psi, u, v, r = s
        c, sn = math.cos(psi), math.sin(psi)
        uc = c * cx + sn * cy
        vc = -sn * cx + c * cy
        ur, vr = u - uc, v - vc
        dur = (xf + m22 * vr * r - (xu + xuu * abs(ur)) * ur) / m11
        dvr = (yf - m11 * ur * r - (yv + yvv * abs(vr)) * vr) / m22
        dr = (nf - (m22 - m11) * ur * vr - (nr + nrr * abs(r)) * r) / m33
        # the current's body components turn with the vessel: d(u_c, v_c)/dt = (r v_c, -r u_c)
        return (u * c - v * sn, u * sn + v * c, r, dur + r * vc, dvr - r * uc, dr)

    def step(self, dt_s: float, tether_force_n: np.ndarray, current_m_s: np.ndarray) -> None:
        """Advance by ``dt_s``: autopilot (or open-loop thrust), then RK4 with the forces held;
        ``tether_force_n`` (world, N) acts at the feeder point; then the waves at the new time."""
        p = self.params
        xf, nf = self._autopilot(dt_s)
        self.surge_force_n, self.yaw_moment_n_m = xf, nf
        fy = 0.0
        if p.tether_force:
            f = np.asarray(tether_force_n, dtype=float)
            self.tether_force_n = f.copy()
            c, sn = math.cos(self.psi_rad), math.sin(self.psi_rad)
            fbx = c * float(f[0]) + sn * float(f[1])
            fby = -sn * float(f[0]) + c * float(f[1])
            xf += fbx
            fy = fby
            nf += float(self._lever[0]) * fby - float(self._lever[1]) * fbx
        cx, cy = float(current_m_s[0]), float(current_m_s[1])
        s0 = (self.x_m, self.y_m, self.psi_rad, self.u_m_s, self.v_m_s, self.r_rad_s)
        h = dt_s
        k1 = self._deriv(s0, xf, fy, nf, cx, cy)
        s1 = tuple(a + 0.5 * h * b for a, b in zip(s0, k1, strict=True))
        k2 = self._deriv(s1, xf, fy, nf, cx, cy)  # type: ignore[arg-type]
        s2 = tuple(a + 0.5 * h * b for a, b in zip(s0, k2, strict=True))
        k3 = self._deriv(s2, xf, fy, nf, cx, cy)  # type: ignore[arg-type]
        s3 = tuple(a + h * b for a, b in zip(s0, k3, strict=True))
        k4 = self._deriv(s3, xf, fy, nf, cx, cy)  # type: ignore[arg-type]
        out = [
            a + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
            for a, b1, b2, b3, b4 in zip(s0, k1, k2, k3, k4, strict=True)
        ]
        self.x_m, self.y_m, psi, self.u_m_s, self.v_m_s, self.r_rad_s = out
        self.psi_rad = _wrap_pi(psi)
        self.t_s += dt_s
        self._update_waves(self.t_s)

    def _update_waves(self, t: float) -> None:
        eta, gx, gy = self.waves.at(self.x_m, self.y_m, t)
        c, sn = math.cos(self.psi_rad), math.sin(self.psi_rad)
        self.heave_m = eta
        self.pitch_rad = math.atan(gx * c + gy * sn)
        self.roll_rad = -math.atan(-gx * sn + gy * c)

    # -- outputs ------------------------------------------------------------------------------
    @property
    def position_m(self) -> np.ndarray:
        """The vessel's centre on the waterline (world, z down: -heave)."""
        return np.array([self.x_m, self.y_m, -self.heave_m])

    @property
    def velocity_m_s(self) -> np.ndarray:
        """Horizontal velocity over ground (world; z = 0)."""
        c, sn = math.cos(self.psi_rad), math.sin(self.psi_rad)
        return np.array([self.u_m_s * c - self.v_m_s * sn, self.u_m_s * sn + self.v_m_s * c, 0.0])

    def feeder_point_m(self) -> np.ndarray:
        """Centre + R(psi, pitch, roll) lever arm (world, z down)."""
        r = rotation(self.psi_rad, self.pitch_rad, self.roll_rad) @ self._lever
        return np.asarray(self.position_m + r, dtype=float)

    def telemetry(self, t_s: float, seq: int) -> UsvTelemetry:
        vel = self.velocity_m_s
        return UsvTelemetry(
            t_s=t_s,
            seq=seq,
            north_m=self.x_m,
            east_m=self.y_m,
            velocity_north_m_s=float(vel[0]),
            velocity_east_m_s=float(vel[1]),
            heading_rad=self.psi_rad,
            link_ok=True,
            guided=self.mode != "thrust",
            armed=True,
        )
