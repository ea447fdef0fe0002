"""The plant benchmark (``tetherctl bench plant``, issue 3): the simulated plant's real-time
factor (simulated seconds per second, one core) on the evaluation case (25 m, 5 cm over the
V-system +- 0.5 m, 25 cm elsewhere, ROV at 0.4 m/s) and the stress case (25 m at uniform
5 cm), startup (import + numba JIT, cache warm and cold) and peak memory."""

from __future__ import annotations

import dataclasses
import os
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from typing import Any

# usv_waves: the evaluation case with the feeder on the simulated USV in 0.5 m waves (issue
# 14); its figure is read as a ratio to the evaluation case measured in the same run
PLANT_TARGETS_RTF = {"evaluation": 100.0, "stress": 20.0, "usv_waves": 50.0}


def plant_cases(vehicle: str = "auto") -> dict[str, Any]:
    """The two benchmark scenarios of issue 3 (ROV at 0.4 m/s, feeder free-wheeling against
    T1c so that the 25 m tether pays out once taut: node insertion is exercised too), and the
    first with the feeder on the simulated USV in 0.5 m waves (issue 14)."""
    from controller.signals import RovSetpoint
    from hardware.sim import scenario as sc
    from hardware.sim.params import UsvParams, WaveParams

    have_rov = getattr(sc, "RovParams", None) is not None
    veh = ("rov" if have_rov else "kinematic") if vehicle == "auto" else vehicle
    ScriptedCommand, evaluation = sc.ScriptedCommand, sc.evaluation
    script = (ScriptedCommand(0.0, RovSetpoint(0.4, 1.0, 0.0)),)
    base = evaluation(feeder_initial="free", rov_script=script, vehicle=veh)
    return {
        "evaluation": base,
        "stress": dataclasses.replace(base, coarse_segment_m=base.fine_segment_m),
        "usv_waves": dataclasses.replace(
            base, usv=UsvParams(waves=WaveParams(significant_height_m=0.5, peak_period_s=3.0))
        ),
    }


def _measure_rtf(scenario: Any, duration_s: float, repeats: int) -> dict[str, float]:
    import numpy as np

    from hardware.sim.plant import Plant

    plant = Plant(scenario, np.random.default_rng(scenario.seed))
    plant.step(0.1)  # JIT (cached) and first-call costs, not timed
    best_wall = best_cpu = float("inf")
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        plant.step(duration_s)
        best_wall = min(best_wall, time.perf_counter() - w0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    return {
        "nodes": float(plant.tether.n),
        "segments_initial": float(plant.tether.n - 1),
        "dt_ms": 1e3 * scenario.vehicle_dt_s / scenario.substeps,
        "rtf_wall": duration_s / best_wall,
        "rtf_cpu": duration_s / best_cpu,
        "segment_length_error_max": plant.segment_length_error_max,
        "deployed_length_m_end": plant.tether.deployed_length_m,
    }


_STARTUP_CODE = """
import time
t0 = time.perf_counter()
import numpy as np
from hardware.sim.plant import Plant
from hardware.sim.scenario import evaluation
t1 = time.perf_counter()
p = Plant(evaluation(), np.random.default_rng(0))
p.step(0.02)
t2 = time.perf_counter()
print(t1 - t0, t2 - t0)
"""


def _startup(cold: bool) -> dict[str, float]:
    env = dict(os.environ)
    tmp = None
    if cold:
        tmp = tempfile.TemporaryDirectory()
        env["NUMBA_CACHE_DIR"] = tmp.name
    try:
        out = subprocess.run(
            [sys.executable, "-c", _STARTUP_CODE],
            env=env,
            capture_output=True,
            text=True,
            check=True,
            timeout=600,
        ).stdout.split()
    finally:
        if tmp is not None:
            tmp.cleanup()
    return {"import_s": float(out[0]), "import_jit_first_step_s": float(out[1])}


def _peak_memory(scenario: Any, duration_s: float) -> dict[str, float]:
    import numpy as np

    from hardware.sim.plant import Plant

    tracemalloc.start()
    plant = Plant(scenario, np.random.default_rng(0))
    plant.step(duration_s)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    del plant
    return {
        "tracemalloc_peak_mib": peak / 2**20,
        "process_max_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


def bench_plant(
    duration_s: float = 20.0,
    repeats: int = 3,
    cold: bool = True,
    vehicle: str = "auto",
    out: Callable[[str], Any] = print,
) -> dict[str, Any]:
    """Measure and print the plant's figures; returns them as a dict (``--json``)."""
    results: dict[str, Any] = {"duration_s": duration_s, "repeats": repeats}
    results["load_average_1min"] = os.getloadavg()[0]
    results["startup_warm_cache"] = _startup(cold=False)
    s = results["startup_warm_cache"]
    out(
        f"startup (numba cache warm): import {s['import_s']:.2f} s, "
        f"import + build + first step {s['import_jit_first_step_s']:.2f} s"
    )
    if cold:
        results["startup_cold_cache"] = _startup(cold=True)
        s = results["startup_cold_cache"]
        out(
            f"startup (numba cache cold, compiles the kernels): "
            f"import + JIT + first step {s['import_jit_first_step_s']:.2f} s"
        )
    cases = plant_cases(vehicle)
    results["vehicle"] = cases["evaluation"].vehicle
    for name, scenario in cases.items():
        r = _measure_rtf(scenario, duration_s, repeats)
        r["target_rtf"] = PLANT_TARGETS_RTF[name]
        r["target_met_cpu"] = r["rtf_cpu"] >= PLANT_TARGETS_RTF[name]
        results[name] = r
        out(
            f"{name:10s}: {r['nodes']:.0f} nodes, dt {r['dt_ms']:.2f} ms, vehicle "
            f"{results['vehicle']}: real-time factor {r['rtf_cpu']:.0f}x (CPU time), "
            f"{r['rtf_wall']:.0f}x (wall, load {results['load_average_1min']:.1f}); target "
            f">= {r['target_rtf']:.0f}x: {'met' if r['target_met_cpu'] else 'MISSED'}; "
            f"length error max {r['segment_length_error_max']:.1e}"
        )
    ratio = results["usv_waves"]["rtf_cpu"] / results["evaluation"]["rtf_cpu"]
    results["usv_waves"]["ratio_to_evaluation"] = ratio
    out(f"usv_waves / evaluation (same run): {ratio:.2f} of the fixed feeder's real-time factor")
    results["memory"] = _peak_memory(cases["stress"], min(duration_s, 5.0))
    m = results["memory"]
    out(
        f"memory: tracemalloc peak {m['tracemalloc_peak_mib']:.1f} MiB (stress case), "
        f"process max RSS {m['process_max_rss_mib']:.0f} MiB"
    )
    return results


def targets_met(results: dict[str, Any]) -> bool:
    """Both cases of :func:`bench_plant`'s results reached their real-time factor (CPU)."""
    return all(results[name]["target_met_cpu"] for name in PLANT_TARGETS_RTF)
