"""The V-system design report of Section 2: sizing (eqs. 1-3), Reynolds numbers (eq. 4), the
steady state versus speed (eqs. 13-17), the linearised dynamics (eqs. 18-25) and the validity
zone (eqs. 26-28), as plain JSON-able values (SI units); and the numbers of the design figure
(drawn by :func:`app.plotting.design_figure`)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from app.plotting import DesignFigure
from controller import vsystem as vs
from controller import vsystem_dynamics as vd
from controller.params import VSystemParams

FIGURE5_T1C_N = (0.0, 0.01, 0.03, 0.05, 0.1)
ADDED_MASS_SPHERE = 0.5


@dataclasses.dataclass(frozen=True)
class DesignInputs:
    params: VSystemParams
    volume_choice: str
    speeds_m_s: list[float]
    regime: vs.DragRegime
    design_speed_m_s: float
    criteria: vd.ValidityCriteria
    added_mass: float


def design_report(inputs: DesignInputs) -> dict[str, Any]:
    """The whole design as plain JSON-able values (SI units)."""
    p = inputs.params
    regime = inputs.regime
    states = vs.solve_steady_states(p, inputs.speeds_m_s, regime=regime)
    rest = vs.solve_steady_state(p, 0.0, regime=regime)
    d_design = vd.turbulent_damping_n_s_m(p, inputs.criteria.speed_sum_m_s)
    verdict = vd.validity_verdict(p, inputs.criteria)
    ca = inputs.added_mass
    vdes = inputs.design_speed_m_s
    rows = []
    for s in states:
        rows.append(
            {
                "speed_m_s": s.speed_m_s,
                "gap_numeric_m": s.gap_m,
                "gap_linear_m": vs.linear_gap_m(p, s.speed_m_s, regime),
                "rov_pull_n": s.rov_pull_n,
                "rov_pull_eq12_n": s.rov_pull_eq12_n,
                "station_tension_n": s.station_tension_n,
                "theta1_rad": s.theta1_rad,
                "theta2_rad": s.theta2_rad,
                "converged": s.converged,
                "residual_n_m": s.residual_n_m,
                "method": s.method,
            }
        )
    return {
        "parameters": dataclasses.asdict(p),
        "drag_regime": regime.value,
        "buoy_volume_choice": inputs.volume_choice,
        "buoy_volume_m3": vs.buoy_volume_m3(p),
        "buoy_mass_kg": vd.buoy_mass_kg(p),
        "buoy_net_buoyancy_n": vs.buoy_net_buoyancy_n(p),
        "ballast_volume_m3": p.ballast.volume_m3,
        "ballast_density_kg_m3": p.ballast.density_kg_m3,
        "ballast_net_weight_n": vs.ballast_net_weight_n(p),
        "vsystem_net_buoyancy_n": vs.vsystem_net_buoyancy_n(p),
        "buoy_volume_options": [dataclasses.asdict(o) for o in vs.buoy_volume_options(p)],
        "design_speed_m_s": vdes,
        "reynolds_buoy": vs.reynolds_number(vdes, p.buoy.characteristic_length_m, p.water),
        "reynolds_ballast": vs.reynolds_number(vdes, p.ballast.diameter_m, p.water),
        "rest_gap_m": vs.rest_gap_m(p),
        "rest_gap_numeric_m": rest.gap_m,
        "rest_gap_converged": rest.converged,
        "stiffness_e_n": vd.stiffness_e_n(p),
        "natural_frequency_rad_s": vd.natural_frequency_rad_s(p),
        "natural_frequency_added_mass_rad_s": vd.natural_frequency_rad_s(p, ca),
        "added_mass_coefficient": ca,
        "damping_ratio": verdict.damping_ratio,
        "damping_ratio_added_mass": vd.damping_ratio(p, d_design, ca),
        "damping_ratio_at_design_speed": vd.damping_ratio(
            p, vd.turbulent_damping_n_s_m(p, 2.0 * vdes)
        ),
        "damping_ratio_laminar": vd.damping_ratio(p, vd.laminar_damping_n_s_m(p)),
        "validity": {
            "d_min_m": inputs.criteria.d_min_m,
            "d_max_m": inputs.criteria.d_max_m,
            "xi_threshold": inputs.criteria.xi_threshold,
            "speed_sum_m_s": inputs.criteria.speed_sum_m_s,
            "rest_gap_ok": verdict.rest_gap_ok,
            "damping_ok": verdict.damping_ok,
            "min_speed_sum_m_s": verdict.min_speed_sum_m_s,
        },
        "in_validity_zone": verdict.inside,
        "gap_vs_speed": rows,
    }


def design_figure_data(inputs: DesignInputs) -> DesignFigure:
    """Figure 5's family (steady-state gap vs speed for each T1c of FIGURE5_T1C_N) and the
    validity zone of eqs. 26-28 over ell in [0.2, 1.5] m and V_buoy in [2, 100] cm^3."""
    p = inputs.params
    speeds = [0.01 * i for i in range(121)]
    families = []
    for t1c in FIGURE5_T1C_N:
        q = dataclasses.replace(p, t1c_n=t1c)
        gaps = [s.gap_m for s in vs.solve_steady_states(q, speeds, regime=inputs.regime)]
        families.append((t1c, gaps))
    ells = np.linspace(0.2, 1.5, 53)
    vols = np.linspace(2e-6, 1e-4, 50)
    c = inputs.criteria
    zone = vd.validity_zone(p, ells.tolist(), vols.tolist(), c)
    return DesignFigure(
        speeds_m_s=speeds,
        gap_families=families,
        arm_length_m=p.arm_length_m,
        t1c_n=p.t1c_n,
        design_volume_m3=vs.buoy_volume_m3(p),
        ells_m=ells,
        volumes_m3=vols,
        rest_gap_m=np.array(zone.rest_gap_m).T,
        min_speed_sum_m_s=np.array(zone.min_speed_sum_m_s).T,
        inside=np.array(zone.inside, dtype=float).T,
        any_inside=bool(zone.any_inside),
        d_min_m=c.d_min_m,
        d_max_m=c.d_max_m,
        xi_threshold=c.xi_threshold,
        speed_sum_m_s=c.speed_sum_m_s,
    )
