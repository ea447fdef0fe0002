"""``tetherctl runs list|export|plot``: recorded runs in a data directory's recordings database.

* ``list`` — one line per run (id, start, plant, ticks, duration, dropped, state).
* ``export RUN --format csv|parquet [--t0 S] [--t1 S] [-o FILE]`` — a time range of a run.
* ``plot RUN [-o FILE.png]`` — the paper-style figures (Figures 17-21 layout): gap with its
  target (and the simulated true gap), feeder line speed with its command, deployed length,
  over run time, with mission steps (olive) and operator commands (brown) marked; matplotlib
  Agg, for simulated and real runs alike.

``RUN`` is a run id or ``latest``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from app.cli.common import UsageError, add_command, print_json

HELP = "recorded runs: list, export CSV/Parquet, plot paper-style figures"


def add_parser(subparsers: Any) -> None:
    parser = add_command(subparsers, "runs", HELP, run)
    parser.add_argument(
        "--data-dir",
        type=Path,
        default=Path("data"),
        help="data directory holding recordings.sqlite3 (default ./data)",
    )
    sub = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    ls = sub.add_parser("list", help="list recorded runs")
    ls.add_argument("--json", action="store_true", help="print JSON")
    ex = sub.add_parser("export", help="export a run's ticks as CSV or Parquet")
    ex.add_argument("run", help="run id or 'latest'")
    ex.add_argument("--format", choices=("csv", "parquet"), default="csv")
    ex.add_argument("--t0", type=float, default=None, help="from this run time t_s (s)")
    ex.add_argument("--t1", type=float, default=None, help="up to this run time t_s (s)")
    ex.add_argument("-o", "--output", type=Path, default=None, help="file (default: run-ID.EXT)")
    ex.add_argument("--json", action="store_true", help="print what was written as JSON")
    pl = sub.add_parser("plot", help="paper-style figures of a run (gap, feeder speed, length)")
    pl.add_argument("run", help="run id or 'latest'")
    pl.add_argument("--t0", type=float, default=None)
    pl.add_argument("--t1", type=float, default=None)
    pl.add_argument("-o", "--output", type=Path, default=None, help="PNG (default run-ID.png)")
    pl.add_argument("--json", action="store_true", help="print what was written as JSON")


def _store(args: argparse.Namespace) -> Any:
    from app.recording.store import RunStore

    store = RunStore(args.data_dir)
    if not store.exists():
        raise UsageError(f"--data-dir: no recordings database in {args.data_dir}")
    return store


def _run_id(store: Any, text: str) -> int:
    from app.recording.store import RunNotFound

    if text == "latest":
        try:
            return int(store.latest_run_id())
        except RunNotFound as exc:
            raise UsageError(f"RUN: {exc}") from None
    try:
        run_id = int(text)
    except ValueError:
        raise UsageError(f"RUN: expected a run id or 'latest', got {text!r}") from None
    try:
        store.get_run(run_id)
    except RunNotFound as exc:
        raise UsageError(f"RUN: {exc}") from None
    return run_id


def _range(args: argparse.Namespace) -> tuple[float | None, float | None]:
    for name in ("t0", "t1"):
        v = getattr(args, name)
        if v is not None and not math.isfinite(v):
            raise UsageError(f"--{name}: must be finite")
    if args.t0 is not None and args.t1 is not None and args.t1 < args.t0:
        raise UsageError(f"--t1: must be >= --t0 ({args.t0})")
    return args.t0, args.t1


def _list(args: argparse.Namespace) -> int:
    from app.recording.store import RunStore

    runs = RunStore(args.data_dir).list_runs()
    if args.json:
        print(json.dumps([r.as_dict() for r in runs], indent=2))
        return 0
    if not runs:
        print(f"no runs in {args.data_dir}")
        return 0
    print(f"{'id':>4}  {'started (UTC)':19}  {'plant':8}  {'ticks':>8}  {'duration':>9}  "
          f"{'dropped':>7}  state")  # fmt: skip
    for r in runs:
        started = time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(r.started_wall_s))
        dur = f"{r.duration_s:.1f} s" if r.duration_s is not None else "-"
        state = "error: " + r.error if r.error else ("ended" if r.ended_wall_s else "open/killed")
        print(f"{r.id:>4}  {started:19}  {r.plant_kind:8}  {r.ticks:>8}  {dur:>9}  "
              f"{r.dropped:>7}  {state}")  # fmt: skip
    return 0


def _export(args: argparse.Namespace) -> int:
    from app.recording import export

    store = _store(args)
    run_id = _run_id(store, args.run)
    t0, t1 = _range(args)
    out = args.output or Path(f"run-{run_id}.{args.format}")
    if args.format == "csv":
        n = export.write_csv(store, run_id, out, t0, t1)
    else:
        n = export.write_parquet(store, run_id, out, t0, t1)
    if args.json:
        print_json({"run_id": run_id, "ticks": n, "format": args.format, "path": str(out)})
    else:
        print(f"wrote {n} ticks of run {run_id} to {out}")
    return 0


def plot_run(store: Any, run_id: int, out: Path, t0: float | None, t1: float | None) -> int:
    """The run's figure (:func:`app.plotting.run_figure`) over [t0, t1]; the number of ticks."""
    from app.plotting import run_figure

    info = store.get_run(run_id)
    cols = ("t_s", "gap_m", "target_gap_m", "true_gap_m", "line_speed_m_s",
            "target_line_speed_m_s", "length_m", "mode")  # fmt: skip
    ticks = store.ticks(run_id, t0, t1, columns=cols)
    if not ticks["t_s"]:
        raise UsageError("RUN: no ticks in that time range")
    label = f", {info.label}" if info.label else ""
    title = f"tetherctl run {run_id} ({info.plant_kind}{label})"
    return run_figure(out, ticks, store.events(run_id, t0, t1), title)


def _plot(args: argparse.Namespace) -> int:
    store = _store(args)
    run_id = _run_id(store, args.run)
    t0, t1 = _range(args)
    out = args.output or Path(f"run-{run_id}.png")
    n = plot_run(store, run_id, out, t0, t1)
    if args.json:
        print_json({"run_id": run_id, "ticks": n, "path": str(out)})
    else:
        print(f"plotted {n} ticks of run {run_id} to {out}")
    return 0


def run(args: argparse.Namespace) -> int:
    if args.action == "list":
        return _list(args)
    if args.action == "export":
        return _export(args)
    if args.action == "plot":
        return _plot(args)
    print(f"unknown action {args.action}", file=sys.stderr)  # pragma: no cover
    return 2
