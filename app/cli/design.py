"""`tetherctl design`: size the V-system and print the steady-state model of Section 2.

The flags become :class:`app.evaluation.design.DesignInputs`; the report is
:func:`app.evaluation.design.design_report` (``--json`` prints it), the figure
:func:`app.plotting.design_figure`."""

from __future__ import annotations

import argparse
import json
import math
import os
from typing import TYPE_CHECKING, Any

from app.cli.common import UsageError, add_command

if TYPE_CHECKING:
    from app.evaluation.design import DesignInputs

DEFAULT_SPEEDS = "0,0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8"
MAX_SPEED_M_S = 3.0

# flag -> (dest, help); every one is a float parsed by _number() so errors name the flag.
_FLOAT_FLAGS: tuple[tuple[str, str, str], ...] = (
    ("--ell", "ell", "cable length ballast-buoy, each side (m) [0.6]"),
    ("--t1c", "t1c", "T1c, constant feeder resistance (N) [0.03]"),
    ("--dh", "dh", "dh, depth offset B1 -> station end for T1^d (m) [0.5]"),
    ("--cs", "cs", "C_s, cable joint bending stiffness (N.m/rad) [1e-3]"),
    ("--cable-cd", "cable_cd", "C_D^cable of the cable portions (-) [1.8]"),
    ("--cable-diameter", "cable_diameter", "cable diameter d_c (m) [0.004]"),
    ("--ballast-mass", "ballast_mass", "ballast mass (kg) [0.076]"),
    ("--ballast-diameter", "ballast_diameter", "ballast sphere diameter (m) [0.025]"),
    ("--ballast-cd", "ballast_cd", "ballast C_D (-) [0.47]"),
    ("--foam-density", "foam_density", "buoy foam density (kg/m^3) [288]"),
    ("--buoy-width", "buoy_width", "buoy side across the flow, L of eqs. 4-7 (m) [0.029]"),
    ("--buoy-depth", "buoy_depth", "buoy second side (m) [0.029]"),
    ("--buoy-length", "buoy_length", "buoy length along the cable (m) [0.047]"),
    ("--buoy-cd", "buoy_cd", "buoy C_D (-) [1.05]"),
    ("--water-density", "water_density", "water density (kg/m^3) [1000]"),
    ("--viscosity", "viscosity", "water dynamic viscosity (Pa.s) [1e-3]"),
    ("--design-speed", "design_speed", "speed for the Reynolds numbers (m/s) [0.5]"),
    ("--vs", "vs", "v_s = v_B1 + v_B2 of eqs. 26-28 (m/s) [0.1]"),
    ("--xi-threshold", "xi_threshold", "xi_threshold of eq. 26 (-) [1]"),
    ("--d-min", "d_min", "d_min of eq. 28 (m) [0.1]"),
    ("--d-max", "d_max", "d_max of eq. 28 (m) [0.3]"),
    ("--added-mass", "added_mass", "added-mass coefficient C_a for the second omega0/xi [0.5]"),
)
# flags that may be zero
_MAY_BE_ZERO = {"--t1c", "--dh", "--cs", "--cable-cd", "--ballast-cd", "--buoy-cd", "--added-mass"}


HELP = "size the V-system and print the steady-state model (Section 2)"


def add_parser(subparsers: Any) -> None:
    parser = add_command(subparsers, "design", HELP, run)
    for flag, dest, help_text in _FLOAT_FLAGS:
        parser.add_argument(flag, dest=dest, metavar="X", default=None, help=help_text)
    parser.add_argument(
        "--buoy-volume",
        default="eq3",
        metavar="V",
        help="buoy volume: eq3 (neutral, default), box (29x29x47 mm), stated (36 cm^3) or m^3",
    )
    parser.add_argument("--speeds", default=DEFAULT_SPEEDS, help="comma-separated ROV speeds (m/s)")
    parser.add_argument(
        "--drag-regime",
        default="turbulent",
        help="turbulent (eq. 7, Section 3.3), laminar (eq. 6) or auto (Re < 10 laminar)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plot", metavar="FILE.png", default=None, help="draw Figure 5 + zone")


# -------------------------------------------------------------------------------- parsing


def _number(flag: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"{flag}: not a number: {text!r}") from None
    if not math.isfinite(value):
        raise UsageError(f"{flag}: must be finite, got {text!r}")
    if flag in _MAY_BE_ZERO:
        if value < 0.0:
            raise UsageError(f"{flag}: must be >= 0, got {text!r}")
    elif value <= 0.0:
        raise UsageError(f"{flag}: must be > 0, got {text!r}")
    return value


def _speeds(text: str) -> list[float]:
    parts = [p.strip() for p in text.split(",")]
    if not parts or any(p == "" for p in parts):
        raise UsageError(f"--speeds: expected comma-separated numbers, got {text!r}")
    out = []
    for p in parts:
        try:
            v = float(p)
        except ValueError:
            raise UsageError(f"--speeds: not a number: {p!r}") from None
        if not math.isfinite(v) or v < 0.0 or v > MAX_SPEED_M_S:
            raise UsageError(
                f"--speeds: each speed must be in [0, {MAX_SPEED_M_S:g}] m/s, got {p!r}"
            )
        out.append(v)
    return out


def parse_inputs(args: argparse.Namespace) -> DesignInputs:
    """Every flag to model parameters; raise UsageError naming the flag on a bad value."""
    import dataclasses

    from app.evaluation.design import ADDED_MASS_SPHERE, DesignInputs
    from controller import vsystem as vs
    from controller import vsystem_dynamics as vd
    from controller.params import VSystemParams

    vals: dict[str, float] = {}
    for flag, dest, _ in _FLOAT_FLAGS:
        raw = getattr(args, dest)
        if raw is not None:
            vals[dest] = _number(flag, str(raw))
    base = VSystemParams()
    tether = dataclasses.replace(
        base.tether,
        joint_stiffness_n_m_rad=vals.get("cs", base.tether.joint_stiffness_n_m_rad),
        drag_coefficient=vals.get("cable_cd", base.tether.drag_coefficient),
        diameter_m=vals.get("cable_diameter", base.tether.diameter_m),
    )
    ballast = dataclasses.replace(
        base.ballast,
        mass_kg=vals.get("ballast_mass", base.ballast.mass_kg),
        diameter_m=vals.get("ballast_diameter", base.ballast.diameter_m),
        drag_coefficient=vals.get("ballast_cd", base.ballast.drag_coefficient),
    )
    water = dataclasses.replace(
        base.water,
        density_kg_m3=vals.get("water_density", base.water.density_kg_m3),
        viscosity_pa_s=vals.get("viscosity", base.water.viscosity_pa_s),
    )
    buoy = dataclasses.replace(
        base.buoy,
        width_m=vals.get("buoy_width", base.buoy.width_m),
        depth_m=vals.get("buoy_depth", base.buoy.depth_m),
        length_m=vals.get("buoy_length", base.buoy.length_m),
        foam_density_kg_m3=vals.get("foam_density", base.buoy.foam_density_kg_m3),
        drag_coefficient=vals.get("buoy_cd", base.buoy.drag_coefficient),
    )
    if buoy.foam_density_kg_m3 >= water.density_kg_m3:
        raise UsageError(
            f"--foam-density: {buoy.foam_density_kg_m3:g} kg/m^3 is not lighter than the water "
            f"({water.density_kg_m3:g} kg/m^3): the buoy would not float"
        )
    if ballast.density_kg_m3 <= water.density_kg_m3:
        raise UsageError(
            f"--ballast-mass: a {ballast.mass_kg:g} kg ballast of {ballast.diameter_m:g} m "
            f"diameter is {ballast.density_kg_m3:.0f} kg/m^3, lighter than the water"
        )
    params = VSystemParams(
        arm_length_m=vals.get("ell", base.arm_length_m),
        t1c_n=vals.get("t1c", base.t1c_n),
        depth_offset_m=vals.get("dh", base.depth_offset_m),
        tether=tether,
        buoy=buoy,
        ballast=ballast,
        water=water,
    )
    choice = str(args.buoy_volume).strip().lower()
    if choice == "eq3":
        volume: float | None = None
    elif choice == "box":
        volume = buoy.box_volume_m3
    elif choice == "stated":
        volume = vs.STATED_BUOY_VOLUME_M3
    else:
        volume = _number("--buoy-volume", choice)
        choice = "given"
    params = vs.with_buoy_volume(params, volume)
    try:
        regime = vs.DragRegime(str(args.drag_regime).strip().lower())
    except ValueError:
        raise UsageError(
            f"--drag-regime: expected turbulent, laminar or auto, got {args.drag_regime!r}"
        ) from None
    d_min, d_max = vals.get("d_min", 0.1), vals.get("d_max", 0.3)
    if d_min >= d_max:
        raise UsageError(f"--d-min: must be below --d-max ({d_min:g} >= {d_max:g})")
    criteria = vd.ValidityCriteria(
        d_min_m=d_min,
        d_max_m=d_max,
        xi_threshold=vals.get("xi_threshold", 1.0),
        speed_sum_m_s=vals.get("vs", 0.1),
    )
    try:
        vs.validate_params(params)
    except ValueError as exc:  # every field is checked above; this is the last guard
        raise UsageError(f"parameters: {exc}") from None
    if args.plot is not None:
        folder = os.path.dirname(os.path.abspath(args.plot))
        if not str(args.plot).lower().endswith(".png"):
            raise UsageError(f"--plot: expected a .png file name, got {args.plot!r}")
        if not os.path.isdir(folder):
            raise UsageError(f"--plot: directory {folder!r} does not exist")
    return DesignInputs(
        params=params,
        volume_choice=choice,
        speeds_m_s=_speeds(str(args.speeds)),
        regime=regime,
        design_speed_m_s=vals.get("design_speed", 0.5),
        criteria=criteria,
        added_mass=vals.get("added_mass", ADDED_MASS_SPHERE),
    )


# -------------------------------------------------------------------------------- text


def _signed(x: float) -> str:
    """+/-0.0000 without a negative zero for rounding noise."""
    return f"{(x if abs(x) >= 5e-5 else 0.0):+.4f}"


def _text(report: dict[str, Any]) -> str:
    r = report
    p = r["parameters"]
    v = r["validity"]
    cm3 = 1e6
    lines = [
        "V-system design (Tortorici et al. 2024, Section 2)",
        f"  ell {p['arm_length_m']:g} m, T1c {p['t1c_n']:g} N, dh {p['depth_offset_m']:g} m, "
        f"C_s {p['tether']['joint_stiffness_n_m_rad']:g} N.m/rad, drag {r['drag_regime']}",
        "",
        "Sizing (eqs. 1-3)",
        f"  ballast        {p['ballast']['mass_kg'] * 1e3:.1f} g, "
        f"{r['ballast_volume_m3'] * cm3:.2f} cm^3, {r['ballast_density_kg_m3']:.0f} kg/m^3, "
        f"net weight {r['ballast_net_weight_n']:.4f} N",
        f"  buoy (used)    {r['buoy_volume_m3'] * cm3:.2f} cm^3 ({r['buoy_volume_choice']}), "
        f"{r['buoy_mass_kg'] * 1e3:.1f} g, net buoyancy {r['buoy_net_buoyancy_n']:.4f} N each",
        f"  V-system net buoyancy 2 W_buoy - W_ballast = {_signed(r['vsystem_net_buoyancy_n'])} N",
        "  the paper's three buoy volumes:",
    ]
    for o in r["buoy_volume_options"]:
        lines.append(
            f"    {o['name']:<7} {o['volume_m3'] * cm3:6.2f} cm^3"
            f"  W_buoy {o['buoy_net_buoyancy_n']:.4f} N"
            f"  net {_signed(o['vsystem_net_buoyancy_n'])} N  rest gap {o['rest_gap_m']:.3f} m"
            f"  ({o['source']})"
        )
    lines += [
        "",
        f"Reynolds number at {r['design_speed_m_s']:g} m/s (eq. 4): buoy {r['reynolds_buoy']:.3g}, "
        f"ballast {r['reynolds_ballast']:.3g}",
        f"Rest gap: eq. 17 {r['rest_gap_m']:.4f} m, numerical {r['rest_gap_numeric_m']:.4f} m",
        "Linearised dynamics (eqs. 18-25)",
        f"  E = {r['stiffness_e_n']:.4f} N, omega0 = {r['natural_frequency_rad_s']:.3f} rad/s "
        f"(with added mass C_a {r['added_mass_coefficient']:g}: "
        f"{r['natural_frequency_added_mass_rad_s']:.3f} rad/s)",
        f"  xi turbulent at v_s {v['speed_sum_m_s']:g} m/s: {r['damping_ratio']:.4f} "
        f"(added mass {r['damping_ratio_added_mass']:.4f}); at 2 x {r['design_speed_m_s']:g} m/s: "
        f"{r['damping_ratio_at_design_speed']:.4f}; laminar: {r['damping_ratio_laminar']:.5f}",
        "",
        "Gap versus speed (eqs. 13-14 numerical, eq. 16 linearised)",
        "  v [m/s]  gap num [m]  gap lin [m]  th1 [deg]  th2 [deg]  ROV pull [N]  eq.12 [N]",
    ]
    for row in r["gap_vs_speed"]:
        flag = "" if row["converged"] else "  NOT CONVERGED"
        lines.append(
            f"  {row['speed_m_s']:7.3f}  {row['gap_numeric_m']:11.4f}  {row['gap_linear_m']:11.4f}"
            f"  {math.degrees(row['theta1_rad']):9.2f}  {math.degrees(row['theta2_rad']):9.2f}"
            f"  {row['rov_pull_n']:12.4f}  {row['rov_pull_eq12_n']:9.4f}{flag}"
        )
    lines += [
        "",
        "Validity zone (eqs. 26-28)",
        f"  {v['d_min_m']:g} < d_rest {r['rest_gap_m']:.4f} < {v['d_max_m']:g} m: "
        f"{'yes' if v['rest_gap_ok'] else 'no'}",
        f"  xi {r['damping_ratio']:.4f} > {v['xi_threshold']:g} at v_s {v['speed_sum_m_s']:g} m/s: "
        f"{'yes' if v['damping_ok'] else 'no'} "
        f"(eq. 27 needs v_s > {v['min_speed_sum_m_s']:.3f} m/s)",
        f"  in the validity zone: {'YES' if r['in_validity_zone'] else 'NO'}",
    ]
    return "\n".join(lines)


# -------------------------------------------------------------------------------- run


def run(args: argparse.Namespace) -> int:
    from app.evaluation.design import design_figure_data, design_report
    from app.plotting import design_figure

    inputs = parse_inputs(args)
    report = design_report(inputs)
    if args.plot is not None:
        design_figure(str(args.plot), design_figure_data(inputs))
        report["plot"] = str(args.plot)
    if args.json:
        print(json.dumps(report, allow_nan=False))
    else:
        print(_text(report))
        if args.plot is not None:
            print(f"\nplot written to {args.plot}")
    return 0
