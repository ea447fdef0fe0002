"""V-system steady-state model (paper Section 2, eqs. 1-17, Appendix A) and GapSpeedTable.

The gap/speed lookup (:class:`GapSpeedTable`) is what the feeder controller uses for its
target gap (Sections 2.5 and 4.2).

Conventions (Figure 2): the ROV is on the right and pulls the system to the right at speed
``v >= 0``; buoy B1 is on the station side (left), B2 on the ROV side, the ballast C hangs
between them. Both angles are measured from the upward vertical at C, counter-clockwise
positive, so B1 sits at ``ell * (-sin th1, cos th1)`` and B2 at ``ell * (-sin th2, cos th2)``
relative to C; at rest ``th1 = -th2 > 0`` and the gap is ``d = ell (sin th1 - sin th2)``.

Choices (documented in docs/vsystem-model.md):

* Drag regime (eqs. 4-7). The default is the turbulent quadratic drag of eq. 7 for the buoys
  and the ballast, which is what Section 3.3 uses (Re ~ 1e4 at the design speeds). The
  ``"auto"`` regime applies the paper's rule literally: laminar (eq. 6) below Re = 10,
  quadratic above. The cable portions always use the quadratic formula of the paper.
* Buoy volume: :func:`buoy_volume_m3` (params.py: eq. 3 neutral volume unless overridden).
* T2, the pull on the ROV: the paper's eq. 12 writes ``T2 = 2 F_buoy + F_ballast``, but its own
  Appendix A (A2, A4, A6) gives ``T2 = T1 + 2 F_buoy + F_ballast + F_CB1 + F_CB2`` (the whole
  system's horizontal balance). Both are returned; ``rov_pull_n`` is the balance-consistent
  one. The gap (eqs. 13-14) does not depend on T2.
"""

from __future__ import annotations

import enum
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from controller.params import VSystemParams, WaterParams

# Section 3.1: "The value of V_buoy was set to approx. 36 cm^3" (the third buoy volume).
STATED_BUOY_VOLUME_M3 = 36.0e-6
# Reynolds number below which the paper calls the flow laminar (Section 2.2).
LAMINAR_REYNOLDS_LIMIT = 10.0
# Default tolerance on the moment residuals of eqs. 13-14 (N.m).
DEFAULT_RESIDUAL_TOL_N_M = 1e-9

_HALF_PI = 0.5 * math.pi


class DragRegime(enum.Enum):
    """Which drag law of eqs. 6-7 applies to the buoys and the ballast."""

    TURBULENT = "turbulent"  # eq. 7, quadratic (Section 3.3; the default)
    LAMINAR = "laminar"  # eq. 6, linear, k = 6 pi R
    AUTO = "auto"  # eq. 6 below Re = 10, eq. 7 above (Section 2.2's rule)


# --------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------


def _finite(name: str, value: float) -> float:
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return float(value)


def _positive(name: str, value: float) -> float:
    _finite(name, value)
    if value <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return float(value)


def _non_negative(name: str, value: float) -> float:
    _finite(name, value)
    if value < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return float(value)


def validate_params(params: VSystemParams) -> VSystemParams:
    """Reject parameters the model of Section 2 cannot describe (ValueError naming the field).

    Lengths, densities, coefficients must be finite and positive (T1c, dh, C_s may be zero);
    the foam must be lighter and the ballast heavier than water (eqs. 1-2 signs).
    """
    w = params.water
    _positive("arm_length_m", params.arm_length_m)
    _non_negative("t1c_n", params.t1c_n)
    _non_negative("depth_offset_m", params.depth_offset_m)
    _positive("water.density_kg_m3", w.density_kg_m3)
    _positive("water.viscosity_pa_s", w.viscosity_pa_s)
    _positive("water.gravity_m_s2", w.gravity_m_s2)
    _positive("tether.diameter_m", params.tether.diameter_m)
    _non_negative("tether.drag_coefficient", params.tether.drag_coefficient)
    _non_negative("tether.joint_stiffness_n_m_rad", params.tether.joint_stiffness_n_m_rad)
    b = params.buoy
    _positive("buoy.width_m", b.width_m)
    _positive("buoy.depth_m", b.depth_m)
    _positive("buoy.length_m", b.length_m)
    _positive("buoy.foam_density_kg_m3", b.foam_density_kg_m3)
    _non_negative("buoy.drag_coefficient", b.drag_coefficient)
    if b.volume_m3 is not None:
        _positive("buoy.volume_m3", b.volume_m3)
    if b.foam_density_kg_m3 >= w.density_kg_m3:
        raise ValueError(
            f"buoy.foam_density_kg_m3 must be below the water density {w.density_kg_m3:g}, "
            f"got {b.foam_density_kg_m3:g} (the buoy would not float)"
        )
    bal = params.ballast
    _positive("ballast.mass_kg", bal.mass_kg)
    _positive("ballast.diameter_m", bal.diameter_m)
    _non_negative("ballast.drag_coefficient", bal.drag_coefficient)
    if bal.density_kg_m3 <= w.density_kg_m3:
        raise ValueError(
            f"ballast density {bal.density_kg_m3:.1f} kg/m^3 (mass {bal.mass_kg:g} kg, "
            f"diameter {bal.diameter_m:g} m) must exceed the water density "
            f"{w.density_kg_m3:g} (the ballast would float)"
        )
    return params


# --------------------------------------------------------------------------------------------
# Section 2.1: apparent weights and buoy volume (eqs. 1-3)
# --------------------------------------------------------------------------------------------


def ballast_net_weight_n(params: VSystemParams) -> float:
    """Eq. 2: W_ballast = (rho_ballast - rho_w) V_ballast g, the ballast's weight minus its
    buoyancy (N, positive = sinks)."""
    w = params.water
    bal = params.ballast
    return (bal.density_kg_m3 - w.density_kg_m3) * bal.volume_m3 * w.gravity_m_s2


def neutral_buoy_volume_m3(params: VSystemParams) -> float:
    """Eq. 3: V_buoy = 1/2 (rho_ballast - rho_w) / (rho_w - rho_buoy) V_ballast, the buoy volume
    for which two buoys exactly carry the ballast (W_ballast = 2 W_buoy)."""
    w = params.water
    bal = params.ballast
    return (
        0.5
        * (bal.density_kg_m3 - w.density_kg_m3)
        / (w.density_kg_m3 - params.buoy.foam_density_kg_m3)
        * bal.volume_m3
    )


def buoy_volume_m3(params: VSystemParams) -> float:
    """The buoy volume the model uses: ``buoy.volume_m3`` if set, else the eq. 3 volume."""
    if params.buoy.volume_m3 is not None:
        return params.buoy.volume_m3
    return neutral_buoy_volume_m3(params)


def buoy_net_buoyancy_n(params: VSystemParams) -> float:
    """Eq. 1: W_buoy = (rho_w - rho_buoy) V_buoy g, one buoy's buoyancy minus its weight
    (N, positive = floats). This is the W_buoy of eqs. 8-17."""
    w = params.water
    return (
        (w.density_kg_m3 - params.buoy.foam_density_kg_m3)
        * buoy_volume_m3(params)
        * (w.gravity_m_s2)
    )


def vsystem_net_buoyancy_n(params: VSystemParams) -> float:
    """Net buoyancy of the whole V-system, 2 W_buoy - W_ballast (N; > 0 floats, < 0 sinks).

    Zero for the eq. 3 volume (eq. 2 holds). When it is not zero, eq. A5 fails and the
    tether ends must carry the difference; eqs. 8-14 (like the paper) ignore it and use
    W_buoy for the vertical pull of each cable portion.
    """
    return 2.0 * buoy_net_buoyancy_n(params) - ballast_net_weight_n(params)


@dataclass(frozen=True, slots=True)
class BuoyVolumeOption:
    """One of the paper's three buoy volumes and what it implies (eqs. 1-3, 17)."""

    name: str  # "eq3", "box", "stated"
    source: str
    volume_m3: float
    buoy_net_buoyancy_n: float  # eq. 1
    vsystem_net_buoyancy_n: float  # 2 W_buoy - W_ballast
    rest_gap_m: float  # eq. 17


def buoy_volume_options(params: VSystemParams) -> tuple[BuoyVolumeOption, ...]:
    """The three buoy volumes the paper implies: eq. 3 (neutral, 47.6 cm^3 for Table 2), the
    Table 2 box 29 x 29 x 47 mm (39.5 cm^3) and the Section 3.1 "approx. 36 cm^3", each with its
    buoyancy (eq. 1), the V-system's net buoyancy and the rest gap (eq. 17)."""
    choices = (
        ("eq3", "eq. 3 neutral volume (Table 2 ballast)", neutral_buoy_volume_m3(params)),
        ("box", "Table 2 buoy size 29 x 29 x 47 mm", params.buoy.box_volume_m3),
        ("stated", "Section 3.1 'approx. 36 cm^3'", STATED_BUOY_VOLUME_M3),
    )
    out = []
    for name, source, volume in choices:
        p = with_buoy_volume(params, volume)
        out.append(
            BuoyVolumeOption(
                name=name,
                source=source,
                volume_m3=volume,
                buoy_net_buoyancy_n=buoy_net_buoyancy_n(p),
                vsystem_net_buoyancy_n=vsystem_net_buoyancy_n(p),
                rest_gap_m=rest_gap_m(p),
            )
        )
    return tuple(out)


def with_buoy_volume(params: VSystemParams, volume_m3: float | None) -> VSystemParams:
    """A copy of ``params`` with another buoy volume (None: the eq. 3 volume)."""
    return replace(params, buoy=replace(params.buoy, volume_m3=volume_m3))


# --------------------------------------------------------------------------------------------
# Section 2.2: Reynolds number and drag (eqs. 4-7)
# --------------------------------------------------------------------------------------------


def reynolds_number(speed_m_s: float, length_m: float, water: WaterParams) -> float:
    """Eq. 4: Re = rho_w v L / mu (|v| is used)."""
    return water.density_kg_m3 * abs(speed_m_s) * length_m / water.viscosity_pa_s


def cross_section_area_m2(length_m: float) -> float:
    """Section 2.2: A = pi R^2 / 2 with R = L / 2 (the paper's approximation of the
    cross-section perpendicular to the motion)."""
    radius = 0.5 * length_m
    return 0.5 * math.pi * radius * radius


def laminar_drag_n(speed_m_s: float, radius_m: float, water: WaterParams) -> float:
    """Eq. 6: F_d^lam = k mu v with k = 6 pi R (Stokes sphere of radius R). Signed like v."""
    return 6.0 * math.pi * radius_m * water.viscosity_pa_s * speed_m_s


def turbulent_drag_n(
    speed_m_s: float, drag_coefficient: float, area_m2: float, water: WaterParams
) -> float:
    """Eq. 7: F_d^turb = 1/2 C_D A rho_w v^2. Signed like v (v |v|)."""
    return 0.5 * drag_coefficient * area_m2 * water.density_kg_m3 * speed_m_s * abs(speed_m_s)


def body_drag_n(
    speed_m_s: float,
    length_m: float,
    drag_coefficient: float,
    water: WaterParams,
    regime: DragRegime = DragRegime.TURBULENT,
) -> float:
    """Drag of a compact body of characteristic length L (eqs. 4-7), by regime:
    TURBULENT eq. 7 with A = pi (L/2)^2 / 2; LAMINAR eq. 6 with k = 6 pi (L/2), i.e. the
    sphere of diameter L (for the cuboid buoy: the equivalent sphere of diameter its side
    across the flow, the same R = L/2 the paper uses for A); AUTO eq. 6 if Re < 10 else eq. 7.
    """
    if regime is DragRegime.AUTO:
        laminar = reynolds_number(speed_m_s, length_m, water) < LAMINAR_REYNOLDS_LIMIT
        regime = DragRegime.LAMINAR if laminar else DragRegime.TURBULENT
    if regime is DragRegime.LAMINAR:
        return laminar_drag_n(speed_m_s, 0.5 * length_m, water)
    return turbulent_drag_n(speed_m_s, drag_coefficient, cross_section_area_m2(length_m), water)


def buoy_drag_n(
    params: VSystemParams, speed_m_s: float, regime: DragRegime = DragRegime.TURBULENT
) -> float:
    """F_d^buoy (eqs. 6-7) of one buoy, L = its side across the flow (29 mm), C_D 1.05."""
    b = params.buoy
    return body_drag_n(
        speed_m_s, b.characteristic_length_m, b.drag_coefficient, params.water, regime
    )


def ballast_drag_n(
    params: VSystemParams, speed_m_s: float, regime: DragRegime = DragRegime.TURBULENT
) -> float:
    """F_d^ballast (eqs. 6-7) of the spherical ballast, L = its diameter, C_D 0.47."""
    bal = params.ballast
    return body_drag_n(speed_m_s, bal.diameter_m, bal.drag_coefficient, params.water, regime)


def cable_portion_drag_n(params: VSystemParams, speed_m_s: float, theta_rad: float) -> float:
    """F_d^CB1, F_d^CB2 (after eq. 14): 1/2 C_D^cable d_c ell cos(theta) rho_w v^2."""
    t = params.tether
    return (
        0.5
        * t.drag_coefficient
        * t.diameter_m
        * params.arm_length_m
        * math.cos(theta_rad)
        * params.water.density_kg_m3
        * speed_m_s
        * speed_m_s
    )


def station_cable_drag_n(params: VSystemParams, speed_m_s: float) -> float:
    """T_1^d (Section 2.3): 1/2 C_D^cable d_c dh rho_w v^2, the drag on the cable between the
    station side and B1 over the depth offset dh."""
    t = params.tether
    return (
        0.5
        * t.drag_coefficient
        * t.diameter_m
        * params.depth_offset_m
        * params.water.density_kg_m3
        * speed_m_s
        * speed_m_s
    )


def station_tension_n(params: VSystemParams, speed_m_s: float) -> float:
    """T_1 = T_1^d + T_1c (Section 2.3), the horizontal pull of the station-side cable on B1."""
    return station_cable_drag_n(params, speed_m_s) + params.t1c_n


# --------------------------------------------------------------------------------------------
# Section 2.3: steady state (eqs. 8-14, Appendix A), small-angle gap (eqs. 15-17)
# --------------------------------------------------------------------------------------------


def gap_from_angles_m(arm_length_m: float, theta1_rad: float, theta2_rad: float) -> float:
    """Section 2.3: d = ell (sin th1 - sin th2)."""
    return arm_length_m * (math.sin(theta1_rad) - math.sin(theta2_rad))


def linear_gap_m(
    params: VSystemParams, speed_m_s: float, regime: DragRegime = DragRegime.TURBULENT
) -> float:
    """Eq. 16, the small-angle gap: ell [ell (F_ballast + 2 F_buoy + 2 T1 + 3/2 F*_CB1
    + 1/2 F*_CB2) + 3 pi C_s] / (ell W_buoy + 3 C_s), F*_CB = the cable drags at cos = 1.

    Not clamped: it exceeds 2 ell where the small-angle assumption has broken down.
    """
    validate_params(params)
    v = _non_negative("speed_m_s", speed_m_s)
    ell = params.arm_length_m
    c_s = params.tether.joint_stiffness_n_m_rad
    f_cb_star = cable_portion_drag_n(params, v, 0.0)
    load = (
        ballast_drag_n(params, v, regime)
        + 2.0 * buoy_drag_n(params, v, regime)
        + 2.0 * station_tension_n(params, v)
        + 1.5 * f_cb_star
        + 0.5 * f_cb_star
    )
    return (
        ell * (ell * load + 3.0 * math.pi * c_s) / (ell * buoy_net_buoyancy_n(params) + 3.0 * c_s)
    )


def rest_gap_m(params: VSystemParams) -> float:
    """Eq. 17: d_rest = ell (2 ell T1c + 3 pi C_s) / (ell W_buoy + 3 C_s), eq. 16 at v = 0."""
    validate_params(params)
    ell = params.arm_length_m
    c_s = params.tether.joint_stiffness_n_m_rad
    return (
        ell
        * (2.0 * ell * params.t1c_n + 3.0 * math.pi * c_s)
        / (ell * buoy_net_buoyancy_n(params) + 3.0 * c_s)
    )


@dataclass(frozen=True, slots=True)
class _Loads:
    """The angle-independent loads at one speed (eqs. 6-7, T1)."""

    ell: float
    w_buoy: float
    c_s: float
    f_buoy: float
    f_ballast: float
    t1: float
    cable_k: float  # F_CB = cable_k cos(theta)


def _loads(params: VSystemParams, speed_m_s: float, regime: DragRegime) -> _Loads:
    return _Loads(
        ell=params.arm_length_m,
        w_buoy=buoy_net_buoyancy_n(params),
        c_s=params.tether.joint_stiffness_n_m_rad,
        f_buoy=buoy_drag_n(params, speed_m_s, regime),
        f_ballast=ballast_drag_n(params, speed_m_s, regime),
        t1=station_tension_n(params, speed_m_s),
        cable_k=cable_portion_drag_n(params, speed_m_s, 0.0),
    )


def _f1(ld: _Loads, th1: float, th2: float) -> float:
    """Eq. 13 as a residual (N.m): moments about C on CB1."""
    f_cb1 = ld.cable_k * math.cos(th1)
    return (
        (ld.f_buoy + ld.t1 + 0.5 * f_cb1) * ld.ell * math.cos(th1)
        - ld.w_buoy * ld.ell * math.sin(th1)
        + ld.c_s * (2.0 * (_HALF_PI - th1) + (_HALF_PI + th2))
    )


def _f2(ld: _Loads, th1: float, th2: float) -> float:
    """Eq. 14 as a residual (N.m): moments about C on CB2."""
    f_cb1 = ld.cable_k * math.cos(th1)
    f_cb2 = ld.cable_k * math.cos(th2)
    return (
        -(ld.f_ballast + ld.f_buoy + ld.t1 + f_cb1 + 0.5 * f_cb2) * ld.ell * math.cos(th2)
        - ld.w_buoy * ld.ell * math.sin(th2)
        - ld.c_s * (2.0 * (_HALF_PI + th2) + (_HALF_PI - th1))
    )


def _jacobian(ld: _Loads, th1: float, th2: float) -> list[list[float]]:
    s1, c1, s2, c2 = math.sin(th1), math.cos(th1), math.sin(th2), math.cos(th2)
    ell, k = ld.ell, ld.cable_k
    d11 = -(ld.f_buoy + ld.t1) * ell * s1 - k * ell * c1 * s1 - ld.w_buoy * ell * c1 - 2 * ld.c_s
    d12 = ld.c_s
    d21 = k * ell * s1 * c2 + ld.c_s
    q = ld.f_ballast + ld.f_buoy + ld.t1 + k * c1
    d22 = q * ell * s2 + k * ell * c2 * s2 - ld.w_buoy * ell * c2 - 2 * ld.c_s
    return [[d11, d12], [d21, d22]]


def steady_state_residuals_n_m(
    params: VSystemParams,
    speed_m_s: float,
    theta1_rad: float,
    theta2_rad: float,
    regime: DragRegime = DragRegime.TURBULENT,
) -> tuple[float, float]:
    """The residuals of eqs. 13 and 14 (N.m, moments about the ballast C of CB1 and CB2) at
    given angles; both are zero at the steady state."""
    ld = _loads(params, speed_m_s, regime)
    return _f1(ld, theta1_rad, theta2_rad), _f2(ld, theta1_rad, theta2_rad)


@dataclass(frozen=True, slots=True)
class SteadyState:
    """The V-system at constant speed (eqs. 8-14 solved numerically).

    ``converged`` says whether the solver found angles where both moment residuals are below
    ``tolerance_n_m``; when it did not, the angles are the best estimate (inside the physical
    box 0 <= th1 <= pi/2, -pi/2 <= th2 <= 0, so the gap is still in [0, 2 ell]) and
    ``message`` says why. No field is ever NaN.
    """

    speed_m_s: float
    theta1_rad: float
    theta2_rad: float
    gap_m: float  # d = ell (sin th1 - sin th2)
    station_tension_n: float  # T1 = T1^d + T1c
    station_cable_drag_n: float  # T1^d
    buoy_drag_n: float  # F_d^buoy (each buoy)
    ballast_drag_n: float  # F_d^ballast
    cable_drag_cb1_n: float  # F_d^CB1
    cable_drag_cb2_n: float  # F_d^CB2
    rov_pull_n: float  # T2 from the horizontal balance of Appendix A (A2 + A4 + A6)
    rov_pull_eq12_n: float  # T2 as the paper's eq. 12 writes it: 2 F_buoy + F_ballast
    converged: bool
    residual_n_m: float  # max |eq. 13|, |eq. 14| residual
    tolerance_n_m: float
    iterations: int  # function evaluations (hybr) or outer bracketing iterations
    method: str  # "hybr" (scipy.optimize.root) or "bracket" (nested Brent) or "none"
    message: str


def _in_box(th1: float, th2: float) -> bool:
    return 0.0 <= th1 <= _HALF_PI and -_HALF_PI <= th2 <= 0.0


def _solve_hybr(ld: _Loads, guess: tuple[float, float]) -> tuple[float, float, int, bool]:
    from scipy import optimize  # here, not at import: 1 s of every start that never solves

    sol = optimize.root(
        lambda x: [_f1(ld, float(x[0]), float(x[1])), _f2(ld, float(x[0]), float(x[1]))],
        np.asarray(guess, dtype=float),
        jac=lambda x: _jacobian(ld, float(x[0]), float(x[1])),
        method="hybr",
        options={"xtol": 1e-13},
    )
    th1, th2 = float(sol.x[0]), float(sol.x[1])
    ok = bool(sol.success) and math.isfinite(th1) and math.isfinite(th2)
    return th1, th2, int(sol.nfev), ok


def _inner_theta2(ld: _Loads, th1: float) -> float:
    """th2 solving eq. 14 for a given th1. Eq. 14 is strictly decreasing in th2 on
    [-pi/2, 0] and negative at 0; at -pi/2 it equals W_buoy ell - C_s (pi/2 - th1), so a root
    exists iff th1 >= pi/2 - W_buoy ell / C_s. Below that (stiff cable, small th1) the flat
    limit -pi/2 is returned."""
    from scipy import optimize

    lo, hi = -_HALF_PI, 0.0
    if _f2(ld, th1, lo) <= 0.0:
        return lo
    root: float = optimize.brentq(lambda t: _f2(ld, th1, t), lo, hi, xtol=1e-15, rtol=1e-15)
    return float(root)


def _solve_bracket(ld: _Loads) -> tuple[float, float, int, str]:
    """Nested Brent: th2(th1) from eq. 14, then eq. 13 in th1 on [th1_lo, pi/2].

    Existence (W_buoy > 0): with th1_lo = max(0, pi/2 - W_buoy ell / C_s) the inner root
    exists on the whole interval; eq. 13 is > 0 at th1_lo (at 0 every term is >= 0 and the
    bending term > 0; at pi/2 - W ell / C_s the bending term is 2 W ell > W ell sin th1) and
    < 0 at pi/2 (-W ell + C_s (pi/2 + th2), th2 near -pi/2). So a root always exists; this
    scheme reports failure only if rounding defeats the bracket.
    """
    from scipy import optimize

    th1_lo = 0.0
    if ld.c_s > 0.0:
        th1_lo = max(0.0, _HALF_PI - ld.w_buoy * ld.ell / ld.c_s)

    def g(th1: float) -> float:
        return _f1(ld, th1, _inner_theta2(ld, th1))

    g_lo, g_hi = g(th1_lo), g(_HALF_PI)
    if g_lo == 0.0 or g_hi == 0.0:  # exact root at an end (e.g. C_s = T1 = 0 at rest: th = 0)
        th1 = th1_lo if g_lo == 0.0 else _HALF_PI
        return th1, _inner_theta2(ld, th1), 0, ""
    if g_hi > 0.0 or g_lo < 0.0:
        th1 = _HALF_PI if g_hi > 0.0 else th1_lo
        return th1, _inner_theta2(ld, th1), 0, "eq. 13 does not change sign: no bracketed root"
    th1_root, info = optimize.brentq(
        g, th1_lo, _HALF_PI, xtol=1e-15, rtol=1e-15, full_output=True, maxiter=200
    )
    th1 = float(th1_root)
    message = "" if bool(info.converged) else f"brentq: {info.flag}"
    return th1, _inner_theta2(ld, th1), int(info.iterations), message


def _initial_guess(params: VSystemParams) -> tuple[float, float]:
    """Symmetric rest V from eq. 17 (th1 = -th2 = d_rest / (2 ell)), kept inside the box."""
    half_angle = rest_gap_m(params) / (2.0 * params.arm_length_m)
    half_angle = min(max(half_angle, 1e-3), _HALF_PI - 1e-3)
    return half_angle, -half_angle


def solve_steady_state(
    params: VSystemParams,
    speed_m_s: float,
    *,
    regime: DragRegime = DragRegime.TURBULENT,
    initial_guess: tuple[float, float] | None = None,
    method: str = "auto",
    tolerance_n_m: float = DEFAULT_RESIDUAL_TOL_N_M,
) -> SteadyState:
    """Solve eqs. 13-14 (Appendix A) for th1, th2 at the speed ``v >= 0`` and return the gap,
    tensions and drags (eqs. 8-12 and the cable drags after eq. 14).

    ``method``: "hybr" (scipy.optimize.root from ``initial_guess``, default the eq. 17 rest V),
    "bracket" (nested Brent on the physical box, which always finds a root when one exists),
    or "auto" (hybr, and bracket if hybr fails, leaves the box or misses the tolerance).
    """
    validate_params(params)
    v = _non_negative("speed_m_s", speed_m_s)
    _positive("tolerance_n_m", tolerance_n_m)
    if method not in ("auto", "hybr", "bracket"):
        raise ValueError(f"method must be 'auto', 'hybr' or 'bracket', got {method!r}")
    ld = _loads(params, v, regime)
    guess = _initial_guess(params) if initial_guess is None else initial_guess
    for name, angle in zip(("initial_guess[0]", "initial_guess[1]"), guess, strict=True):
        _finite(name, angle)

    th1, th2, iterations, used, message = guess[0], guess[1], 0, "none", ""
    done = False
    if method in ("auto", "hybr"):
        h1, h2, nfev, ok = _solve_hybr(ld, guess)
        residual = max(abs(_f1(ld, h1, h2)), abs(_f2(ld, h1, h2))) if ok else math.inf
        if ok and _in_box(h1, h2) and residual <= tolerance_n_m:
            th1, th2, iterations, used, done = h1, h2, nfev, "hybr", True
        elif method == "hybr":
            used, iterations = "hybr", nfev
            if ok and _in_box(h1, h2):
                th1, th2 = h1, h2
                message = f"hybr residual {residual:.3g} N.m above tolerance"
            else:
                message = "hybr did not converge inside the physical box"
    if not done and method in ("auto", "bracket"):
        th1, th2, iterations, message = _solve_bracket(ld)
        used = "bracket"

    # Always report a physical configuration (never NaN, gap in [0, 2 ell]).
    th1 = min(max(th1, 0.0), _HALF_PI) if math.isfinite(th1) else _HALF_PI
    th2 = min(max(th2, -_HALF_PI), 0.0) if math.isfinite(th2) else -_HALF_PI
    residual = max(abs(_f1(ld, th1, th2)), abs(_f2(ld, th1, th2)))
    converged = residual <= tolerance_n_m and not message
    if not converged and not message:
        message = f"residual {residual:.3g} N.m above tolerance {tolerance_n_m:.3g} N.m"
    f_cb1 = ld.cable_k * math.cos(th1)
    f_cb2 = ld.cable_k * math.cos(th2)
    return SteadyState(
        speed_m_s=v,
        theta1_rad=th1,
        theta2_rad=th2,
        gap_m=min(max(gap_from_angles_m(ld.ell, th1, th2), 0.0), 2.0 * ld.ell),
        station_tension_n=ld.t1,
        station_cable_drag_n=ld.t1 - params.t1c_n,
        buoy_drag_n=ld.f_buoy,
        ballast_drag_n=ld.f_ballast,
        cable_drag_cb1_n=f_cb1,
        cable_drag_cb2_n=f_cb2,
        rov_pull_n=ld.t1 + 2.0 * ld.f_buoy + ld.f_ballast + f_cb1 + f_cb2,
        rov_pull_eq12_n=2.0 * ld.f_buoy + ld.f_ballast,
        converged=converged,
        residual_n_m=residual,
        tolerance_n_m=tolerance_n_m,
        iterations=iterations,
        method=used,
        message=message,
    )


def solve_steady_states(
    params: VSystemParams,
    speeds_m_s: Sequence[float],
    *,
    regime: DragRegime = DragRegime.TURBULENT,
    method: str = "auto",
    tolerance_n_m: float = DEFAULT_RESIDUAL_TOL_N_M,
) -> tuple[SteadyState, ...]:
    """:func:`solve_steady_state` at each speed, by continuation in v from rest: the speeds are
    visited in increasing order, each solve starting from the previous converged angles.
    Returned in the order given."""
    validate_params(params)
    speeds = [_non_negative(f"speeds_m_s[{i}]", float(s)) for i, s in enumerate(speeds_m_s)]
    order = sorted(range(len(speeds)), key=lambda i: speeds[i])
    results: dict[int, SteadyState] = {}
    guess = _initial_guess(params)
    for i in order:
        state = solve_steady_state(
            params,
            speeds[i],
            regime=regime,
            initial_guess=guess,
            method=method,
            tolerance_n_m=tolerance_n_m,
        )
        if state.converged:
            guess = (state.theta1_rad, state.theta2_rad)
        results[i] = state
    return tuple(results[i] for i in range(len(speeds)))


# --------------------------------------------------------------------------------------------
# The controller's inverse (Section 2.5 / 4.2): target gap from the ROV speed and back
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class GapSpeedTable:
    """Steady-state gap versus ROV speed, tabulated once from the numerical solution of
    eqs. 13-14, for the controller's target gap (Section 4.2) and its inverse.

    Piecewise-linear interpolation between strictly increasing samples, so both directions are
    monotone; inputs outside the table are clamped to its ends.
    """

    speeds_m_s: tuple[float, ...]
    gaps_m: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.speeds_m_s) != len(self.gaps_m) or len(self.speeds_m_s) < 2:
            raise ValueError("GapSpeedTable needs >= 2 (speed, gap) pairs of equal length")
        for name, values in (("speeds_m_s", self.speeds_m_s), ("gaps_m", self.gaps_m)):
            if not all(math.isfinite(x) for x in values):
                raise ValueError(f"GapSpeedTable.{name} must be finite")
            if any(b <= a for a, b in itertools.pairwise(values)):
                raise ValueError(f"GapSpeedTable.{name} must be strictly increasing")
        if self.speeds_m_s[0] < 0.0 or self.gaps_m[0] < 0.0:
            raise ValueError("GapSpeedTable speeds and gaps must be >= 0")

    @classmethod
    def from_model(
        cls,
        params: VSystemParams,
        max_speed_m_s: float = 1.2,
        n: int = 121,
        *,
        regime: DragRegime = DragRegime.TURBULENT,
        tolerance_n_m: float = DEFAULT_RESIDUAL_TOL_N_M,
    ) -> GapSpeedTable:
        """Tabulate the numerical steady state on ``n`` speeds evenly spaced in
        [0, max_speed_m_s]. Raises ValueError if any point fails to converge or the gap is not
        strictly increasing (the controller must not run on a bad table)."""
        _positive("max_speed_m_s", max_speed_m_s)
        if n < 2:
            raise ValueError(f"n must be >= 2, got {n}")
        speeds = [max_speed_m_s * i / (n - 1) for i in range(n)]
        states = solve_steady_states(params, speeds, regime=regime, tolerance_n_m=tolerance_n_m)
        bad = [s for s in states if not s.converged]
        if bad:
            raise ValueError(
                f"steady state did not converge at v = {bad[0].speed_m_s:.3f} m/s: {bad[0].message}"
            )
        return cls(tuple(speeds), tuple(s.gap_m for s in states))

    @property
    def rest_gap_m(self) -> float:
        return self.gaps_m[0]

    @property
    def max_speed_m_s(self) -> float:
        return self.speeds_m_s[-1]

    def target_gap_m(self, speed_m_s: float) -> float:
        """Steady-state gap at the ROV speed |speed_m_s| (clamped to the table's range)."""
        s = abs(_finite("speed_m_s", speed_m_s))
        return float(np.interp(s, self.speeds_m_s, self.gaps_m))

    def speed_for_gap_m_s(self, gap_m: float) -> float:
        """ROV speed whose steady-state gap is ``gap_m`` (clamped: 0 below the rest gap, the
        table's top speed above its largest gap)."""
        g = _finite("gap_m", gap_m)
        return float(np.interp(g, self.gaps_m, self.speeds_m_s))
