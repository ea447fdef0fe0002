"""V-system linearised dynamics (Section 2.4, eqs. 18-25) and validity zone (eqs. 26-28).

The validity zone is that of the design parameters (ell, V_buoy) of Section 2.5.

m_buoy. The paper's eqs. 18-25 use m_buoy, the buoy's own mass rho_foam V_buoy (13.7 g for the
47.6 cm^3 buoy). A body accelerating in water also drags water along (added mass, about half
the displaced water for a sphere, 24 g here, larger than the foam itself). Every function takes
``added_mass_coefficient`` C_a (default 0: the paper's m_buoy) and uses
m = (rho_foam + C_a rho_w) V_buoy; `tetherctl design` reports both C_a = 0 and C_a = 0.5.

Sign of T1 in eq. 18. With T1 pulling B1 towards the station (the statics' convention), the
forcing of eq. 24 that reproduces eq. 17 at rest is T1 + T2 + 3 pi C_s / ell (both end pulls
open the V), not the paper's T12 = T2 - T1: :func:`static_gap_m` checks this against eq. 17.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from controller.params import VSystemParams
from controller.vsystem import (
    buoy_net_buoyancy_n,
    buoy_volume_m3,
    cross_section_area_m2,
    rest_gap_m,
    validate_params,
    with_buoy_volume,
)

FloatArray = npt.NDArray[np.float64]


def _check_ca(added_mass_coefficient: float) -> float:
    if not math.isfinite(added_mass_coefficient) or added_mass_coefficient < 0.0:
        raise ValueError(
            f"added_mass_coefficient must be finite and >= 0, got {added_mass_coefficient!r}"
        )
    return float(added_mass_coefficient)


def buoy_mass_kg(params: VSystemParams, added_mass_coefficient: float = 0.0) -> float:
    """m_buoy of eqs. 18-25: rho_foam V_buoy, plus C_a rho_w V_buoy of added mass if asked."""
    ca = _check_ca(added_mass_coefficient)
    b = params.buoy
    return (b.foam_density_kg_m3 + ca * params.water.density_kg_m3) * buoy_volume_m3(params)


def stiffness_e_n(params: VSystemParams) -> float:
    """E = W_buoy + 3 C_s / ell (eq. 24), the restoring force per unit gap / ell."""
    validate_params(params)
    return buoy_net_buoyancy_n(params) + 3.0 * params.tether.joint_stiffness_n_m_rad / (
        params.arm_length_m
    )


def natural_frequency_rad_s(params: VSystemParams, added_mass_coefficient: float = 0.0) -> float:
    """omega_0 = sqrt(E / (ell m_buoy)) (after eq. 24)."""
    return math.sqrt(
        stiffness_e_n(params) / (params.arm_length_m * buoy_mass_kg(params, added_mass_coefficient))
    )


def laminar_damping_n_s_m(params: VSystemParams) -> float:
    """D = k mu (eq. 23, laminar) with k = 6 pi R, R = L/2 of the buoy (equivalent sphere)."""
    validate_params(params)
    radius = 0.5 * params.buoy.characteristic_length_m
    return 6.0 * math.pi * radius * params.water.viscosity_pa_s


def turbulent_damping_n_s_m(params: VSystemParams, speed_sum_m_s: float) -> float:
    """D = 1/2 C_D A rho_w (v_B1 + v_B2) (eq. 23, turbulent), linearised about the speed sum
    ``speed_sum_m_s`` = v_B1 + v_B2 (the v_s of eqs. 26-28; 2 v when the ROV moves at v)."""
    validate_params(params)
    if not math.isfinite(speed_sum_m_s) or speed_sum_m_s < 0.0:
        raise ValueError(f"speed_sum_m_s must be finite and >= 0, got {speed_sum_m_s!r}")
    b = params.buoy
    area = cross_section_area_m2(b.characteristic_length_m)
    return 0.5 * b.drag_coefficient * area * params.water.density_kg_m3 * speed_sum_m_s


def damping_ratio(
    params: VSystemParams, damping_n_s_m: float, added_mass_coefficient: float = 0.0
) -> float:
    """xi = D / 2 sqrt(ell / (E m_buoy)) (Section 2.4: with D = k mu the laminar xi, with the
    turbulent D the eq. 26 xi)."""
    if not math.isfinite(damping_n_s_m) or damping_n_s_m < 0.0:
        raise ValueError(f"damping_n_s_m must be finite and >= 0, got {damping_n_s_m!r}")
    m = buoy_mass_kg(params, added_mass_coefficient)
    return 0.5 * damping_n_s_m * math.sqrt(params.arm_length_m / (stiffness_e_n(params) * m))


def min_damped_speed_sum_m_s(
    params: VSystemParams, xi_threshold: float = 1.0, added_mass_coefficient: float = 0.0
) -> float:
    """Eq. 27: the smallest v_s with xi > xi_threshold,
    v_s > 4 / (C_D A rho_w) sqrt(E m_buoy / ell) xi_threshold."""
    if not math.isfinite(xi_threshold) or xi_threshold <= 0.0:
        raise ValueError(f"xi_threshold must be finite and > 0, got {xi_threshold!r}")
    b = params.buoy
    area = cross_section_area_m2(b.characteristic_length_m)
    m = buoy_mass_kg(params, added_mass_coefficient)
    return (
        4.0
        / (b.drag_coefficient * area * params.water.density_kg_m3)
        * math.sqrt(stiffness_e_n(params) * m / params.arm_length_m)
        * xi_threshold
    )


def static_gain_m_n(params: VSystemParams) -> float:
    """ell / E, the zero-frequency gain of eq. 25 (m of gap per N of forcing)."""
    return params.arm_length_m / stiffness_e_n(params)


def static_gap_m(params: VSystemParams, station_pull_n: float, rov_pull_n: float) -> float:
    """Steady gap of eq. 24 with the sign-corrected forcing T1 + T2 + 3 pi C_s / ell:
    (ell / E)(T1 + T2 + 3 pi C_s / ell). With T1 = T2 = T1c (rest) it equals eq. 17."""
    c_s = params.tether.joint_stiffness_n_m_rad
    forcing = station_pull_n + rov_pull_n + 3.0 * math.pi * c_s / params.arm_length_m
    return static_gain_m_n(params) * forcing


def transfer_function(
    params: VSystemParams,
    omega_rad_s: float,
    damping_n_s_m: float,
    added_mass_coefficient: float = 0.0,
) -> complex:
    """Eq. 25: H(j w) = (ell / E) / (1 + j w D ell / E + (j w)^2 ell m_buoy / E) (m/N)."""
    if not math.isfinite(omega_rad_s) or omega_rad_s < 0.0:
        raise ValueError(f"omega_rad_s must be finite and >= 0, got {omega_rad_s!r}")
    e = stiffness_e_n(params)
    ell = params.arm_length_m
    m = buoy_mass_kg(params, added_mass_coefficient)
    jw = 1j * omega_rad_s
    return complex((ell / e) / (1.0 + jw * damping_n_s_m * ell / e + jw * jw * ell * m / e))


def frequency_response(
    params: VSystemParams,
    omega_rad_s: float,
    damping_n_s_m: float,
    added_mass_coefficient: float = 0.0,
) -> tuple[float, float]:
    """|H(j w)| (m/N) and arg H(j w) (rad, in (-pi, 0]) of eq. 25."""
    h = transfer_function(params, omega_rad_s, damping_n_s_m, added_mass_coefficient)
    return abs(h), math.atan2(h.imag, h.real)


def step_response_m(
    params: VSystemParams,
    times_s: Sequence[float] | FloatArray,
    step_n: float,
    damping_n_s_m: float,
    added_mass_coefficient: float = 0.0,
) -> FloatArray:
    """Response of eq. 24's second-order model, from rest (d = 0, d' = 0 at t = 0), to a step
    of ``step_n`` newtons of forcing: d(t) = (ell / E) step_n y(t) with the classic
    under-, critically- and over-damped unit step y(t) for omega_0 and xi."""
    t = np.asarray(times_s, dtype=np.float64)
    if not np.all(np.isfinite(t)) or np.any(t < 0.0):
        raise ValueError("times_s must be finite and >= 0")
    if not math.isfinite(step_n):
        raise ValueError(f"step_n must be finite, got {step_n!r}")
    w0 = natural_frequency_rad_s(params, added_mass_coefficient)
    xi = damping_ratio(params, damping_n_s_m, added_mass_coefficient)
    if abs(xi - 1.0) < 1e-9:
        y = 1.0 - np.exp(-w0 * t) * (1.0 + w0 * t)
    elif xi < 1.0:
        wd = w0 * math.sqrt(1.0 - xi * xi)
        y = 1.0 - np.exp(-xi * w0 * t) * (
            np.cos(wd * t) + xi / math.sqrt(1.0 - xi * xi) * np.sin(wd * t)
        )
    else:
        root = math.sqrt(xi * xi - 1.0)
        s1 = -w0 * (xi - root)
        s2 = -w0 * (xi + root)
        y = 1.0 - (s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / (s2 - s1)
    out: FloatArray = static_gain_m_n(params) * step_n * y
    return out


# --------------------------------------------------------------------------------------------
# Validity zone (eqs. 26-28)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class ValidityCriteria:
    """Design choices of Section 2.5 (defaults: the paper's)."""

    d_min_m: float = 0.1
    d_max_m: float = 0.3
    xi_threshold: float = 1.0
    speed_sum_m_s: float = 0.1  # v_s of eqs. 26-28 (= v_B1 + v_B2)
    added_mass_coefficient: float = 0.0

    def __post_init__(self) -> None:
        for name, value in (
            ("d_min_m", self.d_min_m),
            ("d_max_m", self.d_max_m),
            ("xi_threshold", self.xi_threshold),
            ("speed_sum_m_s", self.speed_sum_m_s),
        ):
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        if self.d_min_m >= self.d_max_m:
            raise ValueError("d_min_m must be below d_max_m")
        _check_ca(self.added_mass_coefficient)


@dataclass(frozen=True, slots=True)
class ValidityVerdict:
    """Eqs. 26-28 at one design point."""

    rest_gap_m: float  # eq. 17
    damping_ratio: float  # eq. 26 xi at v_s
    min_speed_sum_m_s: float  # eq. 27 right-hand side
    rest_gap_ok: bool  # eq. 28, d_min < d_rest < d_max
    damping_ok: bool  # eq. 26/27, xi > xi_threshold at v_s
    inside: bool


def validity_verdict(
    params: VSystemParams, criteria: ValidityCriteria | None = None
) -> ValidityVerdict:
    """Eqs. 26-28 for the design ``params``: d_min < d_rest < d_max (eq. 28 with eq. 17) and
    xi > xi_threshold at v_s (eq. 26), i.e. v_s above the eq. 27 bound."""
    c = ValidityCriteria() if criteria is None else criteria
    d_rest = rest_gap_m(params)
    ca = c.added_mass_coefficient
    xi = damping_ratio(params, turbulent_damping_n_s_m(params, c.speed_sum_m_s), ca)
    v_min = min_damped_speed_sum_m_s(params, c.xi_threshold, ca)
    gap_ok = c.d_min_m < d_rest < c.d_max_m
    damp_ok = xi > c.xi_threshold
    return ValidityVerdict(d_rest, xi, v_min, gap_ok, damp_ok, gap_ok and damp_ok)


@dataclass(frozen=True, slots=True)
class ValidityZone:
    """Eqs. 26-28 on a grid of (ell, V_buoy); 2-D fields are indexed [i_ell][j_volume].

    The buoy keeps its cross-section (the paper machines the foam to adjust the volume), so A
    and C_D are fixed; the ballast is assumed re-chosen so that eq. 2 holds (d_rest and xi do
    not depend on it)."""

    arm_lengths_m: tuple[float, ...]
    buoy_volumes_m3: tuple[float, ...]
    rest_gap_m: tuple[tuple[float, ...], ...]
    min_speed_sum_m_s: tuple[tuple[float, ...], ...]
    inside: tuple[tuple[bool, ...], ...]
    criteria: ValidityCriteria

    @property
    def any_inside(self) -> bool:
        return any(any(row) for row in self.inside)


def validity_zone(
    params: VSystemParams,
    arm_lengths_m: Sequence[float],
    buoy_volumes_m3: Sequence[float],
    criteria: ValidityCriteria | None = None,
) -> ValidityZone:
    """Evaluate eqs. 26-28 (:func:`validity_verdict`) for every (ell, V_buoy) of the grid, the
    other parameters (T1c, C_s, buoy section, foam) from ``params``."""
    c = ValidityCriteria() if criteria is None else criteria
    if len(arm_lengths_m) == 0 or len(buoy_volumes_m3) == 0:
        raise ValueError("validity_zone needs non-empty grids")
    gaps: list[tuple[float, ...]] = []
    speeds: list[tuple[float, ...]] = []
    inside: list[tuple[bool, ...]] = []
    for ell in arm_lengths_m:
        g_row, s_row, i_row = [], [], []
        for volume in buoy_volumes_m3:
            p = replace(with_buoy_volume(params, float(volume)), arm_length_m=float(ell))
            verdict = validity_verdict(p, c)
            g_row.append(verdict.rest_gap_m)
            s_row.append(verdict.min_speed_sum_m_s)
            i_row.append(verdict.inside)
        gaps.append(tuple(g_row))
        speeds.append(tuple(s_row))
        inside.append(tuple(i_row))
    return ValidityZone(
        arm_lengths_m=tuple(float(x) for x in arm_lengths_m),
        buoy_volumes_m3=tuple(float(x) for x in buoy_volumes_m3),
        rest_gap_m=tuple(gaps),
        min_speed_sum_m_s=tuple(speeds),
        inside=tuple(inside),
        criteria=c,
    )
