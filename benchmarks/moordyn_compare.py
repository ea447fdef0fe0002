"""Side-by-side with an independent solver: the same tether case in tetherctl's plant and in
MoorDyn v2 (MoorDyn-C, ``pip install moordyn``; the ``bench`` extra). Prints the gap-versus-
speed curves of both and the real-time factor of each, measured in the same run.

The case (both solvers): Section 3.3 geometry (feeder on the surface, ROV attachment 4 m away
at 0.5 m depth, V-system 1 m of cable from the ROV, 6 m of cable deployed), neutral 4 mm
tether (Table 1: EI 5.7e-4 N m^2, C_D 1.8), buoys and ballast as point bodies with their mass,
volume, drag area (Section 2.2 A) and added mass. Steady state at speed v: feeder AND ROV move
together at v (a feeder on a surface vehicle), so the whole system translates at v through
still water, which is the steady-state model's assumption; mean gap over the last 5 s of 30 s.
MoorDyn's input is written from the plant's initial layout (``moordyn_input``), so the two
solvers start from the same nodes, bodies and line lengths.

Deployed length (2026-12-24, issue 18): the case had 5 m, which cannot be laid out: the 1 m
offset and the V (2 x 0.6 m) take 2.2 m from the ROV, leaving 2.8 m for the 2.84 m straight
line from buoy B1 (x 2.8 m, 0.5 m deep) to the feeder; the plant's layout now refuses it
("cannot reach the ROV"; before 2026-12-14 the layout lengthened the feeder's first segment
to make up the shortfall). 6 m is the smallest half-metre length with which both solvers run
the whole case: 3.8 m of cable on that 2.84 m line, sagging to 1.4 m deep; the rest of the
case is unchanged. (5.5 m reaches too, but at v = 0 MoorDyn's hinged V, which drifts up through the
surface it does not model, diverges to NaN at t = 19.7 s; with 6 m it does so only after
45 s, so past the 30 s run. MoorDyn's steps are fixed, so this does not vary from run to
run.) The paper's 10 m would hang 7.8 m of cable in a loop 3.6 m deep, whose drag on B1
makes it a different case from the steady-state model's (T1 = the drag of 0.5 m of cable),
and MoorDyn diverges on it at v = 0 as well.

Differences that are the solvers', not the case's: MoorDyn's cable is elastic (EA finite: we
use 2000 N, so < 0.05 % stretch here, and its explicit time step follows from it), and its
points are hinges (a line's EI does not carry a moment across a point), so its V has no
bending stiffness at the buoys and the ballast, which lowers its gap at low speed.

Run: ``.venv/bin/python benchmarks/moordyn_compare.py [--speeds 0 0.2 0.4 0.6 0.8] [--quick]``
(``--quick``: every speed, 6 s each with the mean of the last 2 s; not a steady state, and
the exit code does not judge anything; it is 0 whenever both solvers ran)
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
import os
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from controller.params import VSystemParams
from controller.vsystem import (
    ballast_net_weight_n,
    buoy_volume_m3,
    cross_section_area_m2,
    solve_steady_states,
)
from hardware.sim.params import KinematicVehicleParams, PlantScenario, ScriptedCommand
from hardware.sim.plant import Plant

FEEDER = np.array([0.0, 0.0, 0.0])
ROV = np.array([4.0, 0.0, 0.5])  # attachment point (z down)
DEPLOYED_M = 6.0  # 5 m could not reach the ROV (see the docstring)
OFFSET_M = 1.0
DURATION_S = 30.0
AVERAGE_S = 5.0
EA_N = 2000.0
EI_MD = 5.7e-4
BA_MD = -0.1  # axial damping ratio (larger ratios diverged at this dtM)
DT_MD = 1e-4  # MoorDyn's explicit RK2 step (its CFL-derived 0.39 ms diverged)


def plant_scenario(speed: float) -> PlantScenario:
    from controller.signals import RovSetpoint

    return PlantScenario(
        kinematic=KinematicVehicleParams(
            attachment_x_m=0.0, attachment_y_m=0.0, surge_accel_m_s2=20.0
        ),
        rov_position_m=tuple(ROV),  # type: ignore[arg-type]
        feeder_position_m=tuple(FEEDER),  # type: ignore[arg-type]
        feeder_velocity_m_s=(speed, 0.0, 0.0),
        deployed_length_m=DEPLOYED_M,
        vsystem_offset_m=OFFSET_M,
        rov_script=(ScriptedCommand(0.0, RovSetpoint(speed, float(ROV[2]), 0.0)),),
        slack_layout="vertical",
    )


def run_plant(
    speed: float, duration_s: float = DURATION_S, average_s: float = AVERAGE_S
) -> tuple[float, float]:
    s = plant_scenario(speed)
    p = Plant(s, np.random.default_rng(0))
    p.step(0.02)  # JIT outside the timing
    c0 = time.process_time()
    p.advance_to(duration_s - average_s)
    gaps = []
    while p.t_s < duration_s - 1e-9:
        p.step(0.1)
        g = p.true_gap_m
        assert g is not None
        gaps.append(g)
    cpu = time.process_time() - c0
    return float(np.mean(gaps)), (duration_s - 0.02) / cpu


def moordyn_input(p: VSystemParams, plant: Plant) -> str:
    """MoorDyn v2 input with the plant's initial layout (MoorDyn z is up)."""
    t = p.tether
    rho = p.water.density_kg_m3
    mass_per_m = rho * math.pi * t.diameter_m**2 / 4.0 + t.net_weight_n_m / p.water.gravity_m_s2
    v_buoy = buoy_volume_m3(p)
    m_buoy = p.buoy.foam_density_kg_m3 * v_buoy
    cda_buoy = p.buoy.drag_coefficient * cross_section_area_m2(p.buoy.characteristic_length_m)
    cda_ball = p.ballast.drag_coefficient * cross_section_area_m2(p.ballast.diameter_m)
    b = plant.tether.bodies
    assert b is not None
    x = plant.tether.positions()
    L = plant.tether.L

    def arc(i: int, j: int) -> float:
        return float(L[i:j].sum())

    # points: 1 feeder (coupled), 2 B1, 3 C, 4 B2, 5 ROV (coupled); MoorDyn lines have uniform
    # segments: 25 cm from the feeder to B1, 5 cm over the V-system and from B2 to the ROV
    # (massless connection points to switch segment length made MoorDyn-C 2.7 diverge)
    n = plant.tether.n
    fine = plant.scenario.fine_segment_m
    coarse = plant.scenario.coarse_segment_m
    idx = [0, b.buoy1, b.ballast, b.buoy2, n - 1]
    kinds = ["Coupled", "Free", "Free", "Free", "Coupled"]
    mass = [0.0, m_buoy, p.ballast.mass_kg, m_buoy, 0.0]
    vol = [0.0, v_buoy, p.ballast.volume_m3, v_buoy, 0.0]
    cda = [0.0, cda_buoy, cda_ball, cda_buoy, 0.0]
    pts = []
    for k, i in enumerate(idx):
        px, py, pz = x[i]
        pts.append(
            f"{k + 1} {kinds[k]} {px:.6f} {py:.6f} {-pz:.6f} {mass[k]:.6g} {vol[k]:.6g} "
            f"{cda[k]:.6g} 0.5"
        )
    lines = []
    for k in range(4):
        length = arc(idx[k], idx[k + 1])
        h = coarse if k == 0 else fine
        nseg = max(1, math.ceil(length / h - 1e-9))
        lines.append(f"{k + 1} tether {k + 1} {k + 2} {length:.6f} {nseg} -")
    cd, cdax = t.drag_coefficient, t.tangential_drag_coefficient
    pt = "\n".join(pts)
    ln = "\n".join(lines)
    return f"""--------------------- MoorDyn Input File ------------------------------------
tetherctl: Section 3.3 V-system case
---------------------- LINE TYPES ----------------------------------------------
TypeName Diam Mass/m EA BA/-zeta EI Cd Ca CdAx CaAx
(name) (m) (kg/m) (N) (N-s/-) (N-m^2) (-) (-) (-) (-)
tether {t.diameter_m} {mass_per_m:.6g} {EA_N} {BA_MD} {EI_MD} {cd} 1.0 {cdax} 0.0
---------------------- POINTS --------------------------------------------------
ID Attachment X Y Z Mass Volume CdA Ca
(#) (word) (m) (m) (m) (kg) (m^3) (m^2) (-)
{pt}
---------------------- LINES ---------------------------------------------------
ID LineType AttachA AttachB UnstrLen NumSegs LineOutputs
(#) (name) (#) (#) (m) (-) (-)
{ln}
---------------------- OPTIONS -------------------------------------------------
0 writeLog
1 disableOutput
1 disableOutTime
{rho} rho
{p.water.gravity_m_s2} g
100.0 WtrDpth
{DT_MD} dtM
RK2 tScheme
5.0 TmaxIC
0.01 threshIC
------------------------- need this line ---------------------------------------
"""


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """MoorDyn-C prints its banner and every time step on the C stdout: silence fd 1."""
    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    try:
        yield
    finally:
        os.dup2(saved, 1)
        os.close(null)
        os.close(saved)


def run_moordyn(
    speed: float, workdir: Path, duration_s: float = DURATION_S, average_s: float = AVERAGE_S
) -> tuple[float, float, float]:
    import moordyn

    p = VSystemParams()
    plant = Plant(plant_scenario(speed), np.random.default_rng(0))
    path = workdir / f"v{speed:.2f}.txt"
    path.write_text(moordyn_input(p, plant), encoding="utf-8")
    with _quiet_stdout():
        system = moordyn.Create(str(path))
    feeder = FEEDER * np.array([1, 1, -1])
    rov = plant.vehicle.attachment_point_m() * np.array([1, 1, -1])
    vel = [speed, 0.0, 0.0, speed, 0.0, 0.0]
    with _quiet_stdout():
        moordyn.Init_NoIC(system, [*feeder, *rov], vel)
    dt_c = 0.01
    b1 = moordyn.GetPoint(system, 2)
    b2 = moordyn.GetPoint(system, 4)
    gaps = []
    t = 0.0
    c0 = time.process_time()
    n = round(duration_s / dt_c)
    with _quiet_stdout():
        for k in range(n):
            t = k * dt_c
            xf = feeder + np.array([speed * (t + dt_c), 0.0, 0.0])
            xr = rov + np.array([speed * (t + dt_c), 0.0, 0.0])
            moordyn.Step(system, [*xf, *xr], vel, t, dt_c)
            if t + dt_c > duration_s - average_s:
                pa = np.array(moordyn.GetPointPos(b1))
                pb = np.array(moordyn.GetPointPos(b2))
                gaps.append(float(np.linalg.norm(pa - pb)))
    cpu = time.process_time() - c0
    dt_m = DT_MD
    with _quiet_stdout():
        moordyn.Close(system)
    return float(np.mean(gaps)), duration_s / cpu, dt_m


def main(argv: list[str] | None = None) -> int:
    from app.cli.bench import QUICK_NOTE, add_quick_argument, apply_quick

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speeds", type=float, nargs="+", default=[0.0, 0.2, 0.4, 0.6, 0.8])
    ap.add_argument("--duration", type=float, default=DURATION_S, help="simulated s per speed")
    ap.add_argument("--average", type=float, default=AVERAGE_S, help="mean gap of the last S")
    add_quick_argument(ap, duration=6.0, average=2.0)
    args = ap.parse_args(argv)
    quick = apply_quick(args)
    if not 0.0 < args.average < args.duration:
        ap.error("--average: must be in (0, --duration)")
    speeds = [float(v) for v in args.speeds]
    params = VSystemParams()
    # the model with T1 = drag of dh = 0.5 m of cable and T1c = 0 (no feeder resistance here)
    model = solve_steady_states(dataclasses.replace(params, t1c_n=0.0), speeds)
    print(
        f"same case in both solvers ({DEPLOYED_M:g} m deployed; {args.duration:g} s at each "
        f"speed, mean gap of the last {args.average:g} s); model: eqs. 13-14 with T1c = 0"
    )
    print(" speed | plant gap  RTF(cpu) | MoorDyn gap  RTF(cpu)  dtM     | model gap")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for v, m in zip(speeds, model, strict=True):
            g_p, rtf_p = run_plant(v, args.duration, args.average)
            g_m, rtf_m, dt_m = run_moordyn(v, Path(tmp), args.duration, args.average)
            rows.append((v, g_p, rtf_p, g_m, rtf_m))
            print(
                f"  {v:.2f} | {g_p:8.3f}  {rtf_p:7.0f}x | {g_m:10.3f}  {rtf_m:7.1f}x  "
                f"{dt_m * 1e3:.3f} ms | {m.gap_m:8.3f}",
                flush=True,
            )
    rp = np.mean([r[2] for r in rows])
    rm = np.mean([r[4] for r in rows])
    print(
        f"mean real-time factor: plant {rp:.0f}x, MoorDyn {rm:.1f}x (plant / MoorDyn = "
        f"{rp / rm:.0f}x); ballast net weight {ballast_net_weight_n(params):.3f} N"
    )
    if quick:
        print(QUICK_NOTE)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
