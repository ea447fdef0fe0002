"""The seabed survey's evaluation (``tetherctl evaluate --suite usv``; issue 14): the runs in
parallel processes, their numbers, the issue's claims stated true or false from them, the
plan-view figure and the report (``report.json``: ``runs["survey"][mode][metric]``, and
``runs["survey_waves"]`` with waves; ``report.md``)."""

from __future__ import annotations

import dataclasses
import json
import math
import multiprocessing
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from app.evaluation.claims import Conclusion
from app.evaluation.survey import (
    DEFAULT_SURVEY_MODES,
    LOOP_HZ,
    SWATH_M,
    TRACK_EVERY,
    SurveyCase,
    run_case,
    survey_metrics,
)
from app.evaluation.survey_plan import Guidance, Pattern, coverage_m2
from app.jsonable import to_jsonable
from controller.config import ControllerConfig

REPORT_FORMAT = "tetherctl.evaluation.survey.v1"
CALM, WAVES = "survey", "survey_waves"
WAVE_MODES = ("usv_follow", "usv_hold")  # an anchored feeder feels no waves

TABLE_COLUMNS = (
    ("coverage_m2", "coverage m²", "{:.0f}"),
    ("coverage_fraction", "of area", "{:.0%}"),
    ("gap_in_band", "gap in ±0.15", "{:.0%}"),
    ("gap_rms_error_m", "gap RMS err m", "{:.3f}"),
    ("pull_mean_n", "pull mean N", "{:.2f}"),
    ("pull_p99_n", "pull p99 N", "{:.1f}"),
    ("pull_max_n", "pull max N", "{:.1f}"),
    ("tether_length_max_m", "length max m", "{:.2f}"),
    ("at_max_length_fraction", "at max length", "{:.0%}"),
    ("line_dragged_fraction", "line dragged", "{:.0%}"),
    ("usv_path_m", "USV path m", "{:.1f}"),
    ("usv_excursion_max_m", "USV from start max m", "{:.2f}"),
    ("usv_offset_within_outer_fraction", "ROV ≤ 8 m from USV", "{:.0%}"),
    ("rov_path_m", "ROV path m", "{:.1f}"),
    ("track_error_rms_m", "track err RMS m", "{:.2f}"),
)


def _tf(v: bool) -> str:
    return "true" if v else "false"


def survey_conclusions(
    runs: dict[str, dict[str, dict[str, float]]], reach_area_m2: float | None = None
) -> list[Conclusion]:
    """The issue's claims for the survey, each from the numbers (None: a run is missing).
    ``reach_area_m2``: the part of the area within the anchored feeder's reach (evidence)."""
    calm = runs.get(CALM, {})
    f, u = calm.get("fixed_feeder"), calm.get("usv_follow")
    out: list[Conclusion] = []
    c1 = "usv_follow covers more of the survey area than the fixed feeder, with no more peak pull"
    c2 = "usv_follow tracks the gap at least as well as the fixed feeder (time in ±0.15 m)"
    c3 = "usv_follow keeps the tether off its length limit (never at the maximum length)"
    c4 = "usv_follow's USV travels no more than the ROV's own path"
    if f is None or u is None:
        out += [Conclusion(c, None, "fixed_feeder or usv_follow not run") for c in (c1, c2, c3)]
    else:
        ratio = u["coverage_m2"] / f["coverage_m2"] if f["coverage_m2"] > 0 else math.inf
        holds = u["coverage_m2"] > f["coverage_m2"] and u["pull_max_n"] <= f["pull_max_n"]
        out.append(
            Conclusion(
                c1,
                holds,
                f"coverage {u['coverage_m2']:.0f} m² ({u['coverage_fraction']:.0%} of "
                f"{u['area_m2']:.0f} m²) vs {f['coverage_m2']:.0f} m² "
                f"({f['coverage_fraction']:.0%}), {ratio:.2f}x"
                + (
                    f" (at most {reach_area_m2:.0f} m² of the area is within the anchored "
                    f"feeder's reach: {u['coverage_m2'] / reach_area_m2:.2f}x that)"
                    if reach_area_m2
                    else ""
                )
                + "; peak pull "
                f"{u['pull_max_n']:.1f} N vs {f['pull_max_n']:.1f} N (mean "
                f"{u['pull_mean_n']:.2f} vs {f['pull_mean_n']:.2f} N)",
            )
        )
        out.append(
            Conclusion(
                c2,
                u["gap_in_band"] >= f["gap_in_band"],
                f"{u['gap_in_band']:.1%} vs {f['gap_in_band']:.1%} (RMS error "
                f"{u['gap_rms_error_m']:.3f} vs {f['gap_rms_error_m']:.3f} m)",
            )
        )
        out.append(
            Conclusion(
                c3,
                u["at_max_length_fraction"] == 0.0,
                f"at the maximum {u['at_max_length_fraction']:.1%} of the time (longest "
                f"{u['tether_length_max_m']:.2f} m) vs {f['at_max_length_fraction']:.1%} "
                f"({f['tether_length_max_m']:.2f} m)",
            )
        )
    if u is None:
        out.append(Conclusion(c4, None, "usv_follow not run"))
    else:
        out.append(
            Conclusion(
                c4,
                u["usv_path_m"] <= u["rov_path_m"],
                f"USV {u['usv_path_m']:.1f} m vs ROV {u['rov_path_m']:.1f} m",
            )
        )
    w = runs.get(WAVES, {}).get("usv_follow")
    if w is not None and u is not None and f is not None:
        out.append(
            Conclusion(
                "In waves usv_follow still covers more than the fixed feeder, with no more "
                "peak pull",
                w["coverage_m2"] > f["coverage_m2"] and w["pull_max_n"] <= f["pull_max_n"],
                f"coverage {w['coverage_m2']:.0f} m² in waves vs {u['coverage_m2']:.0f} m² "
                f"calm and {f['coverage_m2']:.0f} m² fixed; gap in band "
                f"{w['gap_in_band']:.1%} vs {u['gap_in_band']:.1%} calm; peak pull "
                f"{w['pull_max_n']:.1f} N vs {u['pull_max_n']:.1f} N calm",
            )
        )
    return out


def survey_markdown(runs: dict[str, dict[str, dict[str, float]]]) -> str:
    lines = []
    for name, modes in runs.items():
        lines.append(f"### {name}\n")
        lines.append("| mode | " + " | ".join(h for _k, h, _f in TABLE_COLUMNS) + " |")
        lines.append("|---" * (len(TABLE_COLUMNS) + 1) + "|")
        for mode, vals in modes.items():
            cells = []
            for k, _h, fmt in TABLE_COLUMNS:
                v = vals.get(k)
                ok = v is not None and math.isfinite(v)
                cells.append(fmt.format(v) if ok else "–")
            lines.append(f"| {mode} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def _run_all(
    cases: Sequence[SurveyCase], jobs: int, progress: bool
) -> list[tuple[SurveyCase, dict[str, np.ndarray], float]]:
    from tqdm import tqdm

    out = []
    bar = tqdm(total=len(cases), desc="survey", unit="run", disable=not progress)
    if jobs > 1 and len(cases) > 1:
        ctx = multiprocessing.get_context("fork" if os.name == "posix" else "spawn")
        with ctx.Pool(min(jobs, len(cases))) as pool:
            for item in pool.imap_unordered(run_case, cases):
                out.append(item)
                bar.set_postfix_str(f"{item[0].label}/{item[0].mode}")
                bar.update()
    else:
        for case in cases:
            item = run_case(case)
            out.append(item)
            bar.set_postfix_str(f"{case.label}/{case.mode}")
            bar.update()
    bar.close()
    return out


def survey_cases(
    modes: Sequence[str] = DEFAULT_SURVEY_MODES,
    pattern: Pattern | None = None,
    guidance: Guidance | None = None,
    wave_height_m: float = 0.0,
    seed: int = 0,
) -> list[SurveyCase]:
    """The calm runs of ``modes``, plus the wave runs of the USV modes when
    ``wave_height_m`` > 0."""
    pat = pattern if pattern is not None else Pattern()
    gd = guidance if guidance is not None else Guidance()
    if not (math.isfinite(wave_height_m) and wave_height_m >= 0.0):
        raise ValueError(f"wave_height_m must be >= 0, got {wave_height_m!r}")
    cases = [SurveyCase(m, pat, gd, 0.0, seed=seed, label=CALM) for m in dict.fromkeys(modes)]
    if wave_height_m > 0.0:
        cases += [
            SurveyCase(m, pat, gd, wave_height_m, seed=seed, label=WAVES)
            for m in dict.fromkeys(modes)
            if m in WAVE_MODES
        ]
    return cases


def evaluate_survey(
    out_dir: Path,
    cases: Sequence[SurveyCase],
    jobs: int = 2,
    figures: bool = True,
    progress: bool = True,
    paper_waves_m: float | None = None,
) -> dict[str, Any]:
    """Run the survey cases, score them, draw the plan view, write report.json and report.md.
    ``paper_waves_m``: also the paper's three trajectories in gap mode, fixed feeder (calm)
    against the feeder on the USV in waves of that height (``runs["paper_trajectories"]``,
    :mod:`app.evaluation.usv_trajectories`). Returns ``runs``, ``meta``, ``conclusions``,
    ``paper_trajectories`` and ``report`` (the JSON document)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    if not cases:
        raise ValueError("evaluate_survey: no cases")
    t0 = time.perf_counter()
    # the slowest (the longest tether: fixed feeder) first, so the processes finish together
    order = {"fixed_feeder": 0, "usv_hold": 1, "usv_follow": 2}
    work = sorted(cases, key=lambda c: (order.get(c.mode, 3), c.label))
    results = _run_all(work, jobs, progress)
    pattern = cases[0].pattern
    runs: dict[str, dict[str, dict[str, float]]] = {}
    series: dict[str, dict[str, dict[str, np.ndarray]]] = {}
    wall: dict[str, float] = {}
    for case in cases:  # the caller's order
        case_, s, w = next(r for r in results if r[0] == case)
        runs.setdefault(case.label, {})[case.mode] = survey_metrics(s, case_.pattern)
        series.setdefault(case.label, {})[case.mode] = s
        wall[f"{case.label}/{case.mode}"] = w
    names: list[str] = []
    if figures:
        from app.plotting import survey_figure

        for label, modes in series.items():
            name = f"{label}_plan.png"
            survey_figure(
                out_dir / name,
                pattern.polyline_m(),
                pattern.area_bounds_m(),
                {
                    m: {
                        "rov_ne_m": s["rov_xyz_m"][::TRACK_EVERY, :2],
                        "usv_ne_m": s["usv_ne_m"][::TRACK_EVERY],
                        "t_s": s["t_s"][::TRACK_EVERY],
                        "gap_m": s["gap_m"][::TRACK_EVERY],
                        "target_gap_m": s["target_gap_m"][::TRACK_EVERY],
                        "pull_n": s["pull_n"][::TRACK_EVERY],
                        "coverage_m2": runs[label][m]["coverage_m2"],
                    }
                    for m, s in modes.items()
                },
                swath_m=SWATH_M,
                title=f"Seabed survey ({label}): plan view, gap and pull",
            )
            names.append(name)
    g = cases[0].guidance
    max_length = ControllerConfig().limits.max_length_m
    reach = math.sqrt(max(max_length**2 - g.depth_m**2, 0.0))
    reach_area = coverage_m2(np.zeros((1, 2)), pattern.area_bounds_m(), 2.0 * reach)
    meta: dict[str, Any] = {
        "suite": "usv",
        "loop_hz": LOOP_HZ,
        "seed": cases[0].seed,
        "jobs": jobs,
        "runs": len(cases),
        "wall_s": time.perf_counter() - t0,
        "run_wall_s": wall,
        "pattern": dataclasses.asdict(pattern) | {"length_m": pattern.length_m},
        "area_bounds_m": pattern.area_bounds_m(),
        "area_m2": pattern.area_m2,
        "guidance": dataclasses.asdict(g),
        "duration_s": g.duration_s(pattern),
        "swath_m": SWATH_M,
        "max_length_m": max_length,
        # an upper bound for the anchored feeder: the survey area within the tether's
        # horizontal reach of it at the survey depth (a disc of that radius, on the same grid)
        "fixed_reach_m": reach,
        "fixed_reach_area_m2": coverage_m2(np.zeros((1, 2)), pattern.area_bounds_m(), 2.0 * reach),
        "wave_height_m": max(c.wave_height_m for c in cases),
        "wave_period_s": cases[0].wave_period_s,
        "coverage": (
            f"area within swath_m/2 = {SWATH_M / 2:g} m of the ROV's true horizontal track, "
            "inside the survey area (the legs widened by half the spacing), on a 0.1 m grid"
        ),
    }
    concl = survey_conclusions(runs, reach_area)
    paper: dict[str, dict[str, dict[str, float]]] = {}
    if paper_waves_m is not None:
        from app.evaluation.usv_trajectories import (
            run_trajectories,
            trajectory_cases,
            trajectory_conclusions,
        )

        t1 = time.perf_counter()
        paper = run_trajectories(trajectory_cases(paper_waves_m, cases[0].seed), jobs)
        concl += trajectory_conclusions(paper, paper_waves_m)
        meta["paper_trajectories_wall_s"] = time.perf_counter() - t1
        meta["paper_trajectories_wave_height_m"] = paper_waves_m
        meta["wall_s"] = time.perf_counter() - t0
    doc: dict[str, Any] = to_jsonable(
        {
            "format": REPORT_FORMAT,
            "meta": meta,
            "runs": runs | ({"paper_trajectories": paper} if paper else {}),
            "conclusions": [dataclasses.asdict(c) for c in concl],
            "figures": names,
        }
    )
    (out_dir / "report.json").write_text(json.dumps(doc, indent=2) + "\n")
    md = ["# tetherctl evaluation: the seabed survey (issue 14)\n"]
    md.append(
        f"Lock-step runs at {LOOP_HZ:g} Hz, seed {meta['seed']}, {len(cases)} runs, "
        f"{meta['wall_s']:.1f} s wall with {jobs} process(es). Pattern: {pattern.legs} legs "
        f"of {pattern.leg_length_m:g} m, {pattern.spacing_m:g} m apart, joined by half "
        f"circles ({pattern.length_m:.0f} m; survey area {pattern.area_m2:.0f} m²); guidance "
        f"{g.speed_m_s:g} m/s at {g.depth_m:g} m depth for {meta['duration_s']:.0f} s; "
        f"tether {max_length:g} m from a feeder at the origin (horizontal reach "
        f"{reach:.1f} m at that depth: {reach_area:.0f} m² of the area); gap "
        "mode in every run.\n"
    )
    md.append(
        f"Coverage: {meta['coverage']}. `fixed_feeder`: the feeder anchored at the origin; "
        "`usv_follow`: on the USV with usv_follow on; `usv_hold`: on the USV, never steered "
        "(it station-keeps). Gap in band: time within ±0.15 m of gap mode's target.\n"
    )
    md.append("## Summary\n")
    md.append(survey_markdown(runs))
    if paper:
        from app.evaluation.usv_trajectories import trajectories_markdown

        md.append(
            f"### The paper's trajectories, gap mode: fixed feeder (calm) against the feeder on "
            f"the USV in {paper_waves_m:g} m waves (usv_follow on)\n"
        )
        md.append(trajectories_markdown(paper))
    md.append("## The issue's claims, checked against these numbers\n")
    for c in concl:
        verdict = {True: "**true**", False: "**false**", None: "not evaluated"}[c.holds]
        md.append(f"- {c.claim}: {verdict}. {c.evidence}.")
    md.append("\n## Figures\n")
    md.extend(f"- ![{n}]({n})" for n in names)
    (out_dir / "report.md").write_text("\n".join(md) + "\n")
    return {
        "runs": runs,
        "meta": meta,
        "conclusions": concl,
        "paper_trajectories": paper,
        "report": doc,
    }
