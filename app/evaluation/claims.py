"""The paper's four conclusions (Sections 3.5, 4.3, 5), each stated true or false from the
evaluation's numbers, with the evidence per trajectory."""

from __future__ import annotations

import dataclasses
import math

from app.evaluation.cases import GAP_CONTROL_MODES, PASSIVE_MODES


@dataclasses.dataclass(frozen=True)
class Conclusion:
    claim: str
    holds: bool | None  # None: not evaluated (runs missing)
    evidence: str


def _get(runs: dict[str, dict[str, dict[str, float]]], traj: str, mode: str, key: str) -> float:
    return runs.get(traj, {}).get(mode, {}).get(key, math.nan)


def _tf(v: bool) -> str:
    return "true" if v else "false"


def conclusions(runs: dict[str, dict[str, dict[str, float]]]) -> list[Conclusion]:
    """The paper's four conclusions, each true only if it holds on every trajectory where it
    can be checked (the evidence gives the verdict per trajectory)."""
    out: list[Conclusion] = []
    # 1. gap control keeps the gap closest to its target
    parts, verdicts = [], []
    for traj, modes in runs.items():
        scored = {
            m: v["gap_rms_error_m"]
            for m, v in modes.items()
            if math.isfinite(v.get("gap_rms_error_m", math.nan))
        }
        if len(scored) < 2 or not (GAP_CONTROL_MODES & set(scored)):
            continue
        best = min(scored, key=lambda m: scored[m])
        verdicts.append(best in GAP_CONTROL_MODES)
        parts.append(
            f"{traj} ({_tf(verdicts[-1])}): lowest RMS gap error {scored[best]:.3f} m by `{best}`"
        )
    out.append(
        Conclusion(
            "Gap control (gap, gap_pd) keeps the gap closest to its target",
            all(verdicts) if verdicts else None,
            "; ".join(parts) or "no comparable runs",
        )
    )
    # 2. ROV-speed control leaves a static gap error
    e_rs = _get(runs, "complex", "rov_speed", "gap_mean_error_m")
    refs = {m: _get(runs, "complex", m, "gap_mean_error_m") for m in ("gap", "gap_pd")}
    refs = {m: v for m, v in refs.items() if math.isfinite(v)}
    if math.isfinite(e_rs) and refs:
        worst_ref = max(abs(v) for v in refs.values())
        holds = abs(e_rs) >= 0.1 and abs(e_rs) >= 2.0 * worst_ref
        ev = (
            f"complex: mean gap error rov_speed {e_rs:+.3f} m vs "
            + ", ".join(f"{m} {v:+.3f} m" for m, v in refs.items())
            + " (static error: |mean| >= 0.1 m and >= 2x the gap modes')"
        )
        out.append(Conclusion("ROV-speed control leaves a static gap error", holds, ev))
    else:
        out.append(Conclusion("ROV-speed control leaves a static gap error", None, "not run"))
    # 3. passive modes reach the gap extremes
    parts, verdicts = [], []
    for traj, modes in runs.items():
        ranges = {
            m: (v["gap_min_m"], v["gap_max_m"])
            for m, v in modes.items()
            if math.isfinite(v.get("gap_min_m", math.nan))
        }
        passive = {m: r for m, r in ranges.items() if m in PASSIVE_MODES}
        controlled = {m: r for m, r in ranges.items() if m not in PASSIVE_MODES}
        if not passive or not controlled:
            continue
        p_lo = min(r[0] for r in passive.values())
        p_hi = max(r[1] for r in passive.values())
        c_lo = min(r[0] for r in controlled.values())
        c_hi = max(r[1] for r in controlled.values())
        verdicts.append(p_hi - p_lo > c_hi - c_lo and (p_lo <= c_lo or p_hi >= c_hi))
        parts.append(
            f"{traj} ({_tf(verdicts[-1])}): passive {p_lo:.2f}..{p_hi:.2f} m, "
            f"controlled {c_lo:.2f}..{c_hi:.2f} m"
        )
    out.append(
        Conclusion(
            "Passive modes reach the gap's extremes (wider range than the controlled modes)",
            all(verdicts) if verdicts else None,
            "; ".join(parts) or "no comparable runs",
        )
    )
    # 4. controlled cable deviates the ROV less than a passive taut one
    parts, verdicts = [], []
    for traj in ("linear", "s_curve"):
        g = _get(runs, traj, "gap", "path_deviation_rms_m")
        p = _get(runs, traj, "passive_taut", "path_deviation_rms_m")
        gy = _get(runs, traj, "gap", "yaw_deviation_rms_deg")
        py = _get(runs, traj, "passive_taut", "yaw_deviation_rms_deg")
        if math.isfinite(g) and math.isfinite(p):
            verdicts.append(g < p)
            parts.append(
                f"{traj} ({_tf(verdicts[-1])}): path deviation RMS gap {g:.3f} m vs "
                f"passive_taut {p:.3f} m "
                f"(yaw {gy:.1f} vs {py:.1f} deg)"
            )
    out.append(
        Conclusion(
            "Controlled cable deviates the ROV less than a passive taut cable",
            all(verdicts) if verdicts else None,
            "; ".join(parts) or "not run",
        )
    )
    return out
