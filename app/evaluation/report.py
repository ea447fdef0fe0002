"""The evaluation's report: ``report.json`` (``runs[trajectory][mode][metric]``, baselines,
conclusions, meta, figures) and ``report.md`` (summary tables and the checked conclusions)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

from app.evaluation.claims import conclusions
from app.jsonable import to_jsonable

REPORT_FORMAT = "tetherctl.evaluation.v1"

SUMMARY_COLUMNS = (
    ("gap_mean_m", "gap mean m", "{:.3f}"),
    ("gap_std_m", "std m", "{:.3f}"),
    ("gap_min_m", "min m", "{:.2f}"),
    ("gap_max_m", "max m", "{:.2f}"),
    ("target_gap_mean_m", "target m", "{:.2f}"),
    ("gap_rms_error_m", "RMS err m", "{:.3f}"),
    ("gap_in_band_fraction", "in ±0.15", "{:.0%}"),
    ("pull_mean_n", "pull mean N", "{:.2f}"),
    ("pull_max_n", "pull max N", "{:.2f}"),
    ("extra_energy_fraction", "extra energy", "{:+.1%}"),
    ("free_cable_excess_mean_m", "excess mean m", "{:.2f}"),
    ("loop_min_distance_m", "loop min d m", "{:.2f}"),
    ("surface_cable_mean_m", "surface mean m", "{:.2f}"),
    ("feeder_speed_rms_m_s", "feeder RMS m/s", "{:.3f}"),
    ("feeder_reversals", "reversals", "{:.0f}"),
    ("path_deviation_rms_m", "path dev m", "{:.3f}"),
    ("yaw_deviation_rms_deg", "yaw dev deg", "{:.1f}"),
    ("depth_deviation_rms_m", "depth dev m", "{:.3f}"),
    ("vertical_thrust_mean_n", "vert thrust N", "{:.2f}"),
)


def _fmt(fmt: str, value: float | None) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return fmt.format(value)


def summary_markdown(runs: dict[str, dict[str, dict[str, float]]]) -> str:
    lines = []
    for traj, modes in runs.items():
        lines.append(f"### {traj}\n")
        lines.append("| mode | " + " | ".join(h for _k, h, _f in SUMMARY_COLUMNS) + " |")
        lines.append("|---" * (len(SUMMARY_COLUMNS) + 1) + "|")
        for mode, vals in modes.items():
            cells = [_fmt(f, vals.get(k)) for k, _h, f in SUMMARY_COLUMNS]
            lines.append(f"| {mode} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def write_report(
    out_dir: Path,
    runs: dict[str, dict[str, dict[str, float]]],
    baselines: dict[str, dict[str, float]],
    meta: dict[str, Any],
    figures: list[str],
) -> dict[str, Any]:
    """Write report.json and report.md; returns the JSON document (as written)."""
    concl = conclusions(runs)
    doc: dict[str, Any] = to_jsonable(
        {
            "format": REPORT_FORMAT,
            "meta": meta,
            "runs": runs,
            "baselines": baselines,
            "conclusions": [dataclasses.asdict(c) for c in concl],
            "figures": figures,
        }
    )
    (out_dir / "report.json").write_text(json.dumps(doc, indent=2) + "\n")
    md = ["# tetherctl evaluation (Sections 3.5 and 5 of Tortorici et al. 2024)\n"]
    md.append(
        f"Lock-step runs at {meta['loop_hz']:g} Hz, seed {meta['seed']}, "
        f"{meta['runs']} tethered runs + {len(baselines)} untethered references, "
        f"{meta['wall_s']:.1f} s wall with {meta['jobs']} process(es).\n"
    )
    md.append(
        "Gap = true inter-buoy distance in the plant; target = the mode's own target (gap: "
        "steady-state model at the ROV speed; gap_pd: 0.8 m; others: the model's target at "
        "the measured ROV speed, for comparison). `–`: not applicable (no V-system).\n"
    )
    md.append("## Summary\n")
    md.append(summary_markdown(runs))
    md.append("## The paper's conclusions, checked against these numbers\n")
    for c in concl:
        verdict = {True: "**true**", False: "**false**", None: "not evaluated"}[c.holds]
        md.append(f"- {c.claim}: {verdict}. {c.evidence}.")
    md.append("\n## Figures\n")
    md.extend(f"- ![{f}]({f})" for f in figures)
    (out_dir / "report.md").write_text("\n".join(md) + "\n")
    return doc
