"""The numbers of each evaluation run (units in the names): gap, pull, energy, cable, feeder
and deviation metrics against the untethered reference, and the references' own baselines."""

from __future__ import annotations

import math

import numpy as np

from controller import metrics


def case_metrics(
    run: dict[str, np.ndarray], reference: dict[str, np.ndarray] | None
) -> dict[str, float]:
    """All metrics of one tethered run (units in the names)."""
    t = run["t_s"]
    out: dict[str, float] = {}
    out.update(metrics.gap_metrics(t, run["gap_m"], run["target_gap_m"]))
    sensed = run["gap_sensed_m"]
    both = np.isfinite(sensed) & np.isfinite(run["gap_m"])
    out["gap_sensor_rms_error_m"] = (
        float(np.sqrt(np.mean((sensed[both] - run["gap_m"][both]) ** 2)))
        if both.any()
        else math.nan
    )
    out["target_gap_mean_m"] = metrics.time_mean(t, run["target_gap_m"])
    out.update(metrics.pull_metrics(t, run["pull_n"]))
    excess = metrics.free_cable_excess_m(run["deployed_m"], run["feeder_xyz_m"], run["rov_xyz_m"])
    out["free_cable_excess_mean_m"] = metrics.time_mean(t, excess)
    out["free_cable_excess_max_m"] = float(excess.max())
    loop_d = run["loop_min_distance_m"]
    finite = loop_d[np.isfinite(loop_d)]
    out["loop_min_distance_m"] = float(finite.min()) if finite.size else math.inf
    out["surface_cable_max_m"] = float(run["surface_cable_m"].max())
    out["surface_cable_mean_m"] = float(run["surface_cable_m"].mean())
    out.update(metrics.feeder_metrics(t, run["line_speed_m_s"]))
    out["deployed_length_start_m"] = float(run["deployed_m"][0])
    out["deployed_length_end_m"] = float(run["deployed_m"][-1])
    out["deployed_length_min_m"] = float(run["deployed_m"].min())
    out["deployed_length_max_m"] = float(run["deployed_m"].max())
    out["length_encoder_error_max_m"] = float(
        np.abs(run["length_encoder_m"] - run["deployed_m"]).max()
    )
    out["vertical_thrust_mean_n"] = metrics.effort(t, run["vertical_thrust_n"])
    energy = metrics.energy_j(t, run["power_w"])
    out["thruster_energy_j"] = energy
    out["path_length_m"] = metrics.path_length_m(run["rov_xyz_m"])
    out["failsafe_fraction"] = metrics.time_mean(t, run["failsafe"])
    out["tick_errors"] = float(run["tick_errors"][0])
    if reference is not None:
        ref_energy = metrics.energy_j(reference["t_s"], reference["power_w"])
        out["untethered_energy_j"] = ref_energy
        out["extra_energy_fraction"] = metrics.extra_energy_fraction(energy, ref_energy)
        out.update(
            metrics.deviation_metrics(
                run["rov_xyz_m"], run["yaw_rad"], reference["rov_xyz_m"], reference["yaw_rad"]
            )
        )
        ref_v = metrics.effort(reference["t_s"], reference["vertical_thrust_n"])
        out["untethered_vertical_thrust_mean_n"] = ref_v
    return out


def baseline_metrics(reference: dict[str, np.ndarray]) -> dict[str, float]:
    """The untethered reference run's own energy, path length and vertical effort."""
    r = reference
    return {
        "thruster_energy_j": metrics.energy_j(r["t_s"], r["power_w"]),
        "path_length_m": metrics.path_length_m(r["rov_xyz_m"]),
        "vertical_thrust_mean_n": metrics.effort(r["t_s"], r["vertical_thrust_n"]),
    }
