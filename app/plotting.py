"""Every figure tetherctl draws (matplotlib, Agg), apart from the numbers they show: the design
figure (Figure 5 and the validity zone), the evaluation's figures (Figures 8-10, 15-21), a
recorded run (Figures 17-21 layout) and a plant simulation. Each function takes computed data
and writes one PNG; none computes a model (as python-control keeps ``ctrlplot`` apart)."""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

# evaluation series kept for the time plots: every 2nd tick (12.5 Hz at 25 Hz)
DECIMATE = 2
PAPER_FIGURES = {
    "complex": ("Figures 8, 9", "Figure 10 (top view)", "yaw"),
    "linear": ("Figure 15", "Figure 16", "yaw"),
    "s_curve": ("Figure 19", "Figure 21", "Figure 20"),
}
# recorded events marked on a run's figure
EVENT_COLOURS = {"mission.step": "tab:olive", "command": "tab:brown"}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


# ------------------------------------------------------------------------------------------
# design (tetherctl design --plot)
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DesignFigure:
    """What the design figure shows, computed by :mod:`app.evaluation.design`."""

    speeds_m_s: list[float]
    gap_families: list[tuple[float, list[float]]]  # (T1c N, gap m at each speed)
    arm_length_m: float
    t1c_n: float
    design_volume_m3: float
    ells_m: np.ndarray
    volumes_m3: np.ndarray
    rest_gap_m: np.ndarray  # [volume, ell]
    min_speed_sum_m_s: np.ndarray  # [volume, ell], eq. 27
    inside: np.ndarray  # [volume, ell], 1.0 inside the validity zone
    any_inside: bool
    d_min_m: float
    d_max_m: float
    xi_threshold: float
    speed_sum_m_s: float


def design_figure(path: str | Path, f: DesignFigure) -> None:
    """Figure 5 family (gap vs speed for several T1c) and the validity zone of eqs. 26-28
    over (ell, V_buoy)."""
    plt = _pyplot()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 5))
    for t1c, gaps in f.gap_families:
        ax1.plot(f.speeds_m_s, gaps, label=f"T1c = {t1c:g} N")
    ax1.axhline(2 * f.arm_length_m, color="grey", ls=":", label="2 ell")
    ax1.set_xlabel("ROV speed (m/s)")
    ax1.set_ylabel("gap between buoys (m)")
    ax1.set_title("Steady-state gap (eqs. 13-14), cf. Figure 5")
    ax1.grid(True, alpha=0.3)
    ax1.legend(loc="lower right")

    gap, vmin, inside = f.rest_gap_m, f.min_speed_sum_m_s, f.inside
    x, y = np.meshgrid(f.ells_m, f.volumes_m3 * 1e6)
    ax2.contourf(
        x,
        y,
        ((gap > f.d_min_m) & (gap < f.d_max_m)).astype(float),
        levels=[0.5, 1.5],
        colors=["#cde"],
        alpha=0.8,
    )
    if inside.any():
        ax2.contourf(x, y, inside, levels=[0.5, 1.5], colors=["#6a6"], alpha=0.8)
    cs = ax2.contour(x, y, vmin, levels=[0.1, 0.3, 0.5, 1.0, 1.5], colors="k", linewidths=0.8)
    ax2.clabel(cs, fmt="%.1f")
    ax2.contour(x, y, gap, levels=[f.d_min_m, f.d_max_m], colors="b", linestyles="--")
    ax2.plot([f.arm_length_m], [f.design_volume_m3 * 1e6], "r*", ms=12, label="design")
    ax2.set_xlabel("ell (m)")
    ax2.set_ylabel("V_buoy (cm^3)")
    status = "" if f.any_inside else " (empty here)"
    ax2.set_title(
        f"Validity zone (eqs. 26-28) at T1c = {f.t1c_n:g} N\n"
        f"blue: {f.d_min_m:g} < d_rest < {f.d_max_m:g} m (eq. 28); lines: eq. 27 minimum v_s "
        f"(m/s)\ngreen: also xi > {f.xi_threshold:g} at v_s = {f.speed_sum_m_s:g} m/s{status}",
        fontsize=9,
    )
    ax2.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------------------------------
# evaluation (tetherctl evaluate)
# ------------------------------------------------------------------------------------------


def evaluation_figures(
    out_dir: Path,
    series: Mapping[str, Mapping[str, Mapping[str, np.ndarray]]],
    references: Mapping[str, Mapping[str, np.ndarray]],
    reference_label: str = "untethered",
    untargeted: Collection[str] = (),
) -> list[str]:
    """Three PNGs per trajectory in ``out_dir`` (gap/speed/length, top-view path, yaw/depth/
    thrust); ``series[trajectory][mode]`` are the runs, ``references[trajectory]`` the
    untethered one, ``untargeted`` the modes whose target gap is not drawn. Returns the file
    names."""
    plt = _pyplot()
    names = []
    for traj, modes in series.items():
        fig_a, fig_b, fig_c = PAPER_FIGURES.get(traj, ("", "", ""))
        fig, axes = plt.subplots(3, 1, figsize=(10, 9), sharex=True)
        for i, (mode, s) in enumerate(modes.items()):
            color = f"C{i}"
            t = s["t_s"][::DECIMATE]
            axes[0].plot(t, s["gap_m"][::DECIMATE], color=color, label=mode)
            if mode not in untargeted:
                axes[0].plot(t, s["target_gap_m"][::DECIMATE], color=color, ls="--", lw=0.8)
            axes[1].plot(t, s["line_speed_m_s"][::DECIMATE], color=color, label=mode)
            axes[2].plot(t, s["deployed_m"][::DECIMATE], color=color, label=mode)
        axes[0].set_ylabel("gap (m)\n(dashed: target)")
        axes[1].set_ylabel("feeder speed (m/s)\npayout +")
        axes[2].set_ylabel("deployed length (m)")
        axes[2].set_xlabel("time (s)")
        axes[0].legend(loc="upper right", fontsize=8, ncol=3)
        axes[0].set_title(f"{traj}: gap, feeder speed, deployed length ({fig_a})")
        for ax in axes:
            ax.grid(alpha=0.3)
        name = f"{traj}_gap_speed_length.png"
        fig.tight_layout()
        fig.savefig(out_dir / name, dpi=90)
        plt.close(fig)
        names.append(name)

        fig, ax = plt.subplots(figsize=(7, 6))
        ref = references.get(traj)
        if ref is not None:
            ax.plot(ref["rov_xyz_m"][:, 0], ref["rov_xyz_m"][:, 1], "k--", label=reference_label)
        for i, (mode, s) in enumerate(modes.items()):
            ax.plot(s["rov_xyz_m"][:, 0], s["rov_xyz_m"][:, 1], color=f"C{i}", label=mode)
        ax.plot([0.0], [0.0], "ks", label="feeder")
        ax.set_xlabel("x (m, away from the feeder)")
        ax.set_ylabel("y (m, right)")
        ax.invert_yaxis()  # y right seen from above, as the paper's top views
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title(f"{traj}: ROV path, top view ({fig_b})")
        name = f"{traj}_path.png"
        fig.tight_layout()
        fig.savefig(out_dir / name, dpi=90)
        plt.close(fig)
        names.append(name)

        fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
        if ref is not None:
            yaw_deg = np.degrees(np.unwrap(ref["yaw_rad"]))
            axes[0].plot(ref["t_s"], yaw_deg, "k--", label=reference_label)
            axes[1].plot(ref["t_s"], ref["rov_xyz_m"][:, 2], "k--")
            axes[2].plot(ref["t_s"], ref["vertical_thrust_n"], "k--")
        for i, (mode, s) in enumerate(modes.items()):
            axes[0].plot(s["t_s"], np.degrees(np.unwrap(s["yaw_rad"])), color=f"C{i}", label=mode)
            axes[1].plot(s["t_s"], s["rov_xyz_m"][:, 2], color=f"C{i}")
            axes[2].plot(s["t_s"], s["vertical_thrust_n"], color=f"C{i}")
        axes[0].set_ylabel("yaw (deg, right +)")
        axes[1].set_ylabel("depth (m)")
        axes[1].invert_yaxis()
        axes[2].set_ylabel("vertical thrust (N)")
        axes[2].set_xlabel("time (s)")
        axes[0].legend(fontsize=8, ncol=4)
        axes[0].set_title(f"{traj}: yaw ({fig_c}), depth and vertical thrust (Figure 17)")
        for ax in axes:
            ax.grid(alpha=0.3)
        name = f"{traj}_yaw_depth.png"
        fig.tight_layout()
        fig.savefig(out_dir / name, dpi=90)
        plt.close(fig)
        names.append(name)
    return names


# ------------------------------------------------------------------------------------------
# a recorded run (tetherctl runs plot)
# ------------------------------------------------------------------------------------------


def run_figure(
    path: str | Path,
    ticks: Mapping[str, Sequence[Any]],
    events: Sequence[Mapping[str, Any]],
    title: str,
) -> int:
    """Gap with target (and the simulated true gap), feeder speed with command, deployed
    length over run time (shared axis), mission steps and operator commands marked; ``ticks``
    are the recording's columns (None for a missing value). Returns the number of ticks."""
    plt = _pyplot()
    d = ticks
    start = d["t_s"][0]
    t = [x - start for x in d["t_s"]]

    def series(name: str) -> list[float]:
        return [math.nan if v is None else float(v) for v in d[name]]

    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    ax = axes[0]
    ax.plot(t, series("gap_m"), label="gap (flex)", color="tab:blue")
    ax.plot(t, series("target_gap_m"), "--", label="target gap", color="tab:orange")
    if any(v is not None for v in d["true_gap_m"]):
        ax.plot(t, series("true_gap_m"), ":", label="true gap (sim)", color="tab:gray")
    ax.set_ylabel("gap (m)")
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, alpha=0.3)
    ax = axes[1]
    ax.plot(t, series("line_speed_m_s"), label="feeder line speed", color="tab:green")
    ax.plot(t, series("target_line_speed_m_s"), "--", label="commanded", color="tab:red")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_ylabel("speed (m/s)\npayout +")
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, alpha=0.3)
    ax = axes[2]
    ax.plot(t, series("length_m"), color="tab:purple")
    ax.set_ylabel("deployed length (m)")
    ax.set_xlabel("time (s)")
    ax.grid(True, alpha=0.3)
    # mission steps and operator commands as thin vertical marks on every panel
    for ev in events:
        if ev["t_s"] is None or ev["kind"] not in EVENT_COLOURS:
            continue
        for a in axes:
            a.axvline(ev["t_s"] - start, color=EVENT_COLOURS[ev["kind"]], lw=0.6, alpha=0.5)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return len(t)


# ------------------------------------------------------------------------------------------
# a plant simulation (tetherctl simulate)
# ------------------------------------------------------------------------------------------


def plant_figure(path: str | Path, rows: Sequence[Mapping[str, float]], title: str) -> None:
    """Gap and flex counts, ROV surge and line speed, pull and feeder tension, deployed length
    over time, from :func:`app.evaluation.simulate.simulate`'s rows."""
    plt = _pyplot()
    t = [r["t_s"] for r in rows]
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    axes[0].plot(t, [r["true_gap_m"] for r in rows], label="true gap")
    axes[0].set_ylabel("gap (m)")
    ax = axes[0].twinx()
    ax.plot(t, [r["flex_counts"] for r in rows], color="tab:orange", alpha=0.6, label="flex")
    ax.set_ylabel("flex counts")
    axes[1].plot(t, [r["rov_surge_m_s"] for r in rows], label="ROV surge")
    axes[1].plot(t, [r["line_speed_m_s"] for r in rows], label="line speed")
    axes[1].set_ylabel("speed (m/s)")
    axes[1].legend(loc="upper right")
    axes[2].plot(t, [r["pull_n"] for r in rows], label="pull on ROV")
    axes[2].plot(t, [r["feeder_tension_n"] for r in rows], label="tension at feeder")
    axes[2].set_ylabel("force (N)")
    axes[2].legend(loc="upper right")
    axes[3].plot(t, [r["deployed_length_m"] for r in rows], label="deployed length")
    axes[3].set_ylabel("length (m)")
    axes[3].set_xlabel("t (s)")
    axes[0].set_title(title)
    for a in axes:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# ------------------------------------------------------------------------------------------
# the seabed survey (tetherctl evaluate --suite usv; issue 14)
# ------------------------------------------------------------------------------------------

SURVEY_COLOURS = {"fixed_feeder": "tab:red", "usv_follow": "tab:blue", "usv_hold": "tab:green"}


def survey_figure(
    path: str | Path,
    pattern_ne_m: np.ndarray,
    area_bounds_m: tuple[float, float, float, float],
    runs: Mapping[str, Mapping[str, Any]],
    swath_m: float,
    title: str,
) -> None:
    """Top row: one plan view per mode (east right, north up): the survey area, the pattern,
    the ROV's track and the USV's (or the anchored feeder's) track. Below, for
    every mode: gap against gap mode's target, and the tether's pull on the ROV. ``runs``:
    mode -> rov_ne_m, usv_ne_m (K, 2), t_s, gap_m, target_gap_m, pull_n, coverage_m2."""
    plt = _pyplot()
    from matplotlib.patches import Rectangle

    modes = list(runs)
    n_lo, n_hi, e_lo, e_hi = area_bounds_m
    fig = plt.figure(figsize=(4.2 * max(len(modes), 2), 13))
    grid = fig.add_gridspec(3, len(modes), height_ratios=(3.2, 1, 1))
    plan0 = None
    for i, mode in enumerate(modes):
        r = runs[mode]
        ax = fig.add_subplot(grid[0, i], sharex=plan0, sharey=plan0)
        plan0 = plan0 or ax
        ax.add_patch(
            Rectangle((e_lo, n_lo), e_hi - e_lo, n_hi - n_lo, fill=False, ls=":", color="k", lw=0.8)
        )
        rov, usv = np.asarray(r["rov_ne_m"]), np.asarray(r["usv_ne_m"])
        colour = SURVEY_COLOURS.get(mode, "tab:purple")
        ax.plot(pattern_ne_m[:, 1], pattern_ne_m[:, 0], "--", color="grey", lw=0.8, label="pattern")
        ax.plot(rov[:, 1], rov[:, 0], color=colour, lw=1.2, label="ROV")
        ax.plot(usv[:, 1], usv[:, 0], color="k", lw=1.6, label="USV / feeder")
        ax.plot(usv[:1, 1], usv[:1, 0], "ko", ms=4)
        ax.set_title(f"{mode}: {r['coverage_m2']:.0f} m² covered", fontsize=10)
        ax.set_xlabel("east (m)")
        if i == 0:
            ax.set_ylabel("north (m)")
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower right", fontsize=7)
    pull_top = max(float(np.nanmax(runs[m]["pull_n"])) for m in modes) * 1.5 + 1.0
    for i, mode in enumerate(modes):
        r = runs[mode]
        colour = SURVEY_COLOURS.get(mode, "tab:purple")
        ax = fig.add_subplot(grid[1, i])
        ax.plot(r["t_s"], r["gap_m"], color=colour, lw=0.8, label="gap")
        ax.plot(r["t_s"], r["target_gap_m"], "--", color="tab:orange", lw=0.8, label="target")
        ax.set_ylabel("gap (m)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower right", fontsize=7)
        ax = fig.add_subplot(grid[2, i])
        ax.plot(r["t_s"], r["pull_n"], color=colour, lw=0.8)
        ax.set_yscale("symlog", linthresh=2.0)
        ax.set_ylim(0.0, pull_top)
        ax.set_ylabel("pull on ROV (N)")
        ax.set_xlabel("time (s)")
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"{title} (swath {swath_m:g} m)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
