"""One evaluation run, in a worker process: the real runtime (``build_sim_runtime``) on the
lock-step clock with the plant, or the untethered reference (the vehicle model alone)."""

from __future__ import annotations

import asyncio
import math
import time
from typing import Any

import numpy as np

from app.evaluation.cases import LOOP_EVERY, LOOP_HZ, UNTETHERED, scenario_changes
from controller import metrics
from controller.commands import Mode, SetMode, SetUsvFollow
from controller.trajectories import TRAJECTORIES, Trajectory

_TABLE: Any = None

SERIES_NAMES = (
    "t_s",
    "gap_m",
    "gap_sensed_m",
    "target_gap_m",
    "line_speed_m_s",
    "deployed_m",
    "length_encoder_m",
    "pull_n",
    "power_w",
    "vertical_thrust_n",
    "yaw_rad",
    "failsafe",
)


def _gap_table() -> Any:
    global _TABLE
    if _TABLE is None:
        from app.runtime.factory import default_scenario, gap_table_for

        _TABLE = gap_table_for(default_scenario().vsystem)
    return _TABLE


def _station_cable(plant_snapshot: Any) -> np.ndarray:
    """The free cable from the feeder to buoy B1 (the whole cable without a V-system): the
    V-system folds by design (its two arms come within the gap of each other), so the loop
    indicator looks at the station side only, where Figure 10's surface loops form."""
    nodes = plant_snapshot.nodes_m
    buoys = plant_snapshot.buoys_m
    if buoys is None:
        return np.asarray(nodes)
    i = int(np.argmin(np.linalg.norm(nodes - buoys[0], axis=1)))
    return np.asarray(nodes[: i + 1])


def ticks_of(trajectory: Trajectory) -> int:
    return round(trajectory.duration_s * LOOP_HZ) + 1


async def run_tethered(
    trajectory: str, mode: str, seed: int, usv_wave_height_m: float | None = None
) -> dict[str, np.ndarray]:
    """The product on one trajectory in one mode: the series of every tick.
    ``usv_wave_height_m``: the feeder rides the default simulated USV, usv_follow on, in
    JONSWAP waves of that significant height (peak period 3 s; issue 14); None: the fixed
    feeder of the paper."""
    from app.runtime.api import sim_of
    from app.runtime.clock import LockstepClock
    from app.runtime.factory import build_sim_runtime, default_scenario

    traj = TRAJECTORIES[trajectory]
    table = _gap_table()
    changes = scenario_changes(trajectory, mode)
    if usv_wave_height_m is not None:
        from hardware.sim.params import UsvParams, WaveParams

        waves = WaveParams(significant_height_m=usv_wave_height_m, peak_period_s=3.0, seed=seed)
        changes["usv"] = UsvParams(waves=waves)
    scenario = default_scenario(**changes, seed=seed)
    rt = build_sim_runtime(
        scenario=scenario, seed=seed, loop_hz=LOOP_HZ, clock=LockstepClock(), gap_table=table
    )
    plant = rt.rig.plant  # type: ignore[attr-defined]
    rows: list[tuple[float, ...]] = []
    paths: list[np.ndarray] = []
    loops: list[tuple[float, float, float]] = []

    def record(snap: Any) -> None:
        p = snap.plant
        st = snap.status
        veh = snap.vehicle
        speed = veh.speed_m_s if veh is not None and veh.speed_m_s is not None else 0.0
        target = st.target_gap_m if st.target_gap_m is not None else table.target_gap_m(speed)
        rows.append(
            (
                snap.t_s,
                p.true_gap_m if p.true_gap_m is not None else math.nan,
                st.gap_m if st.gap_m is not None else math.nan,
                target,
                p.line_speed_m_s,
                p.deployed_length_m,
                st.length_m,
                p.pull_n,
                p.thruster_power_w,
                float(plant.vehicle.vertical_thrust_n),
                p.rov_yaw_rad,
                1.0 if st.failsafe else 0.0,
            )
        )
        paths.append(np.concatenate([p.rov_position_m, p.feeder_position_m]))
        if snap.seq % LOOP_EVERY == 0:
            free = _station_cable(p)
            loops.append(
                (
                    snap.t_s,
                    metrics.min_nonadjacent_distance_m(free),
                    metrics.surface_cable_m(p.nodes_m),
                )
            )

    rt.add_observer(record)
    # tick 0 delivers the first samples (a gap mode is refused before the flex sensor has
    # spoken); the mode and the trajectory start at tick 1
    await rt.run_ticks(1)
    answer = rt.post(SetMode(Mode(mode), source="evaluate"))
    if usv_wave_height_m is not None:
        rt.post(SetUsvFollow(True, source="evaluate"))
    await sim_of(rt).start_trajectory(trajectory)
    await rt.run_ticks(ticks_of(traj))
    await rt.stop()
    result = answer.result()
    if not result.accepted:
        raise RuntimeError(f"{trajectory}/{mode}: the controller refused the mode: {result.reason}")
    a = np.asarray(rows, dtype=np.float64)
    pos = np.asarray(paths, dtype=np.float64)
    lp = np.asarray(loops, dtype=np.float64)
    out = {name: a[:, i] for i, name in enumerate(SERIES_NAMES)}
    out["rov_xyz_m"] = pos[:, :3]
    out["feeder_xyz_m"] = pos[:, 3:]
    out["loop_t_s"] = lp[:, 0]
    out["loop_min_distance_m"] = lp[:, 1]
    out["surface_cable_m"] = lp[:, 2]
    out["tick_errors"] = np.array([rt.tick_errors], dtype=np.float64)
    return out


def run_untethered(trajectory: str) -> dict[str, np.ndarray]:
    """The vehicle model alone, commanded exactly as the runtime does (the trajectory starts at
    tick 1; the command of tick k holds over [t_k, t_k+1)), with zero tether force."""
    from app.runtime.factory import default_scenario
    from hardware.sim.rov import RovModel, RovParams

    traj = TRAJECTORIES[trajectory]
    scenario = default_scenario(**scenario_changes(trajectory, "gap"))
    rov = RovModel(
        scenario.rov if scenario.rov is not None else RovParams(),
        np.array(scenario.rov_position_m, dtype=float),
        scenario.rov_yaw_rad,
    )
    vdt = scenario.vehicle_dt_s
    sub = round((1.0 / LOOP_HZ) / vdt)
    zero = np.zeros(3)
    current = np.array(scenario.current_m_s, dtype=float)
    rows = []
    for k in range(ticks_of(traj) + 1):
        t = k / LOOP_HZ
        rows.append((t, *rov.position_m, rov.yaw_rad, rov.thruster_power_w, rov.vertical_thrust_n))
        if k >= 1:  # the trajectory starts at tick 1, as in the tethered runs
            rov.command(traj.command_at(t - 1.0 / LOOP_HZ))
        for _ in range(sub):
            rov.step(vdt, zero, current)
    a = np.asarray(rows, dtype=np.float64)
    return {
        "t_s": a[:, 0],
        "rov_xyz_m": a[:, 1:4],
        "yaw_rad": a[:, 4],
        "power_w": a[:, 5],
        "vertical_thrust_n": a[:, 6],
    }


def run_case(case: tuple[str, str, int]) -> tuple[str, str, dict[str, np.ndarray], float]:
    """One (trajectory, mode, seed) run; mode ``untethered`` is the reference run."""
    trajectory, mode, seed = case
    t0 = time.perf_counter()
    if mode == UNTETHERED:
        series = run_untethered(trajectory)
    else:
        series = asyncio.run(run_tethered(trajectory, mode, seed))
    return trajectory, mode, series, time.perf_counter() - t0
