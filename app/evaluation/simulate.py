"""A plant simulation run (``tetherctl simulate``): the simulated plant alone on a scenario
(scripted ROV commands, the feeder as the scenario sets it), sampled at a fixed period."""

from __future__ import annotations

import math
from typing import Any

COLUMNS = (
    "t_s",
    "true_gap_m",
    "bend_rad",
    "flex_counts",
    "deployed_length_m",
    "encoder_ticks",
    "line_speed_m_s",
    "rov_x_m",
    "rov_y_m",
    "rov_depth_m",
    "rov_yaw_rad",
    "rov_surge_m_s",
    "pull_n",
    "feeder_tension_n",
    "thruster_power_w",
)


def simulate(scenario: Any, duration_s: float, sample_period_s: float) -> list[dict[str, float]]:
    """Run and return the rows (one per sample period): COLUMNS and ``segment_length_error``."""
    import numpy as np

    from hardware.sim.plant import Plant

    plant = Plant(scenario, np.random.default_rng(scenario.seed))
    rows: list[dict[str, float]] = []
    n = round(duration_s / sample_period_s)
    for k in range(n + 1):
        if k:
            plant.advance_to(k * sample_period_s)
        snap = plant.snapshot()
        flex = plant.flex_sample()
        veh = plant.vehicle
        rows.append(
            {
                "t_s": snap.t_s,
                "true_gap_m": math.nan if snap.true_gap_m is None else snap.true_gap_m,
                "bend_rad": math.nan if snap.bend_rad is None else snap.bend_rad,
                "flex_counts": math.nan if flex is None else flex.counts,
                "deployed_length_m": snap.deployed_length_m,
                "encoder_ticks": snap.encoder_ticks,
                "line_speed_m_s": snap.line_speed_m_s,
                "rov_x_m": float(snap.rov_position_m[0]),
                "rov_y_m": float(snap.rov_position_m[1]),
                "rov_depth_m": float(snap.rov_position_m[2]),
                "rov_yaw_rad": snap.rov_yaw_rad,
                "rov_surge_m_s": float(veh.surge_speed_m_s),
                "pull_n": snap.pull_n,
                "feeder_tension_n": snap.feeder_tension_n,
                "thruster_power_w": snap.thruster_power_w,
                "segment_length_error": snap.segment_length_error_max,
            }
        )
    return rows


def summary(rows: list[dict[str, float]]) -> dict[str, Any]:
    """The run's figures: deployed length at both ends, true gap min/mean/max (None without a
    V-system), largest pull, the ROV's final x, the final segment length error."""
    gaps = [r["true_gap_m"] for r in rows if not math.isnan(r["true_gap_m"])]
    return {
        "deployed_length_start_m": rows[0]["deployed_length_m"],
        "deployed_length_end_m": rows[-1]["deployed_length_m"],
        "true_gap_min_m": min(gaps) if gaps else None,
        "true_gap_mean_m": sum(gaps) / len(gaps) if gaps else None,
        "true_gap_max_m": max(gaps) if gaps else None,
        "pull_max_n": max(r["pull_n"] for r in rows),
        "rov_x_end_m": rows[-1]["rov_x_m"],
        "segment_length_error_end": rows[-1]["segment_length_error"],
    }
