"""``tetherctl calibrate flex POINTS.csv``: fit the flex sensor's cubic (Section 4.1, Figure 12)
from measured (signal, gap) pairs, print the fit and its residuals, write the calibration TOML.

POINTS.csv has a header with (at least) the columns ``signal`` (the chain's centred resistance,
ohm, as shown by the console / recordings) and ``gap_m`` (the measured buoy gap, m). Blank lines
and lines starting with ``#`` are ignored. The TOML holds one ``[flex_calibration]`` table
(:meth:`controller.sensing.FlexCalibration.to_dict`), written atomically
(:func:`app.fileio.atomic_write_text`). ``--json`` prints the fit and residuals as one object.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.cli.common import UsageError, add_command

if TYPE_CHECKING:
    from controller.sensing import FlexCalibration

TOML_TABLE = "flex_calibration"


HELP = "fit the flex sensor's gap cubic (Section 4.1)"


def add_parser(subparsers: Any) -> None:
    parser = add_command(subparsers, "calibrate", HELP, run)
    parser.add_argument("sensor", choices=["flex"], help="what to calibrate (only: flex)")
    parser.add_argument("points", type=Path, help="CSV with header: signal,gap_m")
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="calibration TOML to write (default: POINTS with the suffix .toml)",
    )
    parser.add_argument(
        "--range",
        dest="working_range",
        default=None,
        metavar="MIN,MAX",
        help="working range of the signal in ohm (default: the span of the points)",
    )
    parser.add_argument("--json", action="store_true", help="print the fit as one JSON object")


def parse_range(text: str) -> tuple[float, float]:
    parts = text.split(",")
    if len(parts) != 2:
        raise UsageError(f"--range: expected MIN,MAX (two numbers, ohm), got {text!r}")
    try:
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise UsageError(f"--range: expected MIN,MAX (two numbers, ohm), got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise UsageError(f"--range: MIN and MAX must be finite, got {text!r}")
    if not lo < hi:
        raise UsageError(f"--range: MIN must be below MAX, got {text!r}")
    return lo, hi


def read_points(path: Path) -> tuple[list[float], list[float]]:
    """The (signal, gap_m) columns of the CSV; UsageError naming the line of a bad row."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UsageError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"{path}: cannot read: {exc}") from None
    rows = [
        (number, line)
        for number, line in enumerate(text.splitlines(), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not rows:
        raise UsageError(f"{path}: empty file (expected a header signal,gap_m)")
    header_line, header_text = rows[0]
    header = [h.strip() for h in next(csv.reader([header_text]))]
    for column in ("signal", "gap_m"):
        if column not in header:
            raise UsageError(
                f"{path}:{header_line}: header must name the columns signal,gap_m "
                f"(got {','.join(header)})"
            )
    i_signal, i_gap = header.index("signal"), header.index("gap_m")
    signals: list[float] = []
    gaps: list[float] = []
    for number, line in rows[1:]:
        cells = [c.strip() for c in next(csv.reader([line]))]
        if len(cells) != len(header):
            raise UsageError(
                f"{path}:{number}: expected {len(header)} columns, got {len(cells)}: {line!r}"
            )
        values: list[float] = []
        for name, index in (("signal", i_signal), ("gap_m", i_gap)):
            try:
                v = float(cells[index])
            except ValueError:
                raise UsageError(
                    f"{path}:{number}: {name} is not a number: {cells[index]!r}"
                ) from None
            if not math.isfinite(v):
                raise UsageError(f"{path}:{number}: {name} must be finite, got {cells[index]!r}")
            values.append(v)
        if values[1] < 0.0:
            raise UsageError(f"{path}:{number}: gap_m must be >= 0, got {cells[i_gap]!r}")
        signals.append(values[0])
        gaps.append(values[1])
    return signals, gaps


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"cannot write a non-finite number to TOML: {value!r}")
        return repr(value)
    if isinstance(value, str):
        escaped = value.replace("\\", "\\\\").replace('"', '\\"')
        return f'"{escaped}"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def calibration_toml(calibration: FlexCalibration, source: str) -> str:
    lines = [
        "# tetherctl flex sensor calibration (Section 4.1, Figure 12)",
        f"# fitted from {source}",
        f"[{TOML_TABLE}]",
    ]
    lines += [f"{key} = {_toml_value(value)}" for key, value in calibration.to_dict().items()]
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    from app.cli.common import print_json
    from app.fileio import atomic_write_text
    from controller.sensing import fit_flex_calibration

    working_range = parse_range(args.working_range) if args.working_range is not None else None
    points: Path = args.points
    signals, gaps = read_points(points)
    try:
        calibration = fit_flex_calibration(signals, gaps, working_range)
    except ValueError as exc:
        raise UsageError(f"{points}: {exc}") from None
    out: Path = args.out if args.out is not None else points.with_suffix(".toml")
    if not out.parent.is_dir() and str(out.parent):
        raise UsageError(f"--out: directory {out.parent} does not exist")
    fits = [calibration.gap_m(s) for s in signals]
    if not args.json:
        _print_fit(calibration, points, signals, gaps, fits)
    try:
        atomic_write_text(out, calibration_toml(calibration, points.name))
    except OSError as exc:
        raise UsageError(f"--out: cannot write {out}: {exc}") from None
    if args.json:
        print_json(
            {
                "points": str(points),
                "out": str(out),
                "calibration": calibration.to_dict(),
                "residuals": [
                    {"signal_ohm": s, "gap_m": g, "fit_m": f, "residual_m": f - g}
                    for s, g, f in zip(signals, gaps, fits, strict=True)
                ],
            }
        )
    else:
        print(f"wrote {out}")
    return 0


def _print_fit(
    calibration: FlexCalibration,
    points: Path,
    signals: list[float],
    gaps: list[float],
    fits: list[float],
) -> None:
    c0, c1, c2, c3 = calibration.coefficients
    print(f"flex calibration from {points}: {calibration.n_points} points")
    print("  gap_m = c0 + c1*s + c2*s^2 + c3*s^3   (s = centred, trimmed resistance in ohm)")
    print(f"  c0 = {c0:.10g}")
    print(f"  c1 = {c1:.10g}")
    print(f"  c2 = {c2:.10g}")
    print(f"  c3 = {c3:.10g}")
    print(
        f"  working range: signal {calibration.signal_min_ohm:.1f} .. "
        f"{calibration.signal_max_ohm:.1f} ohm -> gap {calibration.gap_min_m:.3f} .. "
        f"{calibration.gap_max_m:.3f} m (monotonic)"
    )
    print(f"  {'#':>3}  {'signal_ohm':>12}  {'gap_m':>8}  {'fit_m':>8}  {'residual_mm':>11}")
    for i, (s, g, fit) in enumerate(zip(signals, gaps, fits, strict=True), start=1):
        print(f"  {i:>3}  {s:>12.1f}  {g:>8.4f}  {fit:>8.4f}  {(fit - g) * 1000:>11.2f}")
    print(
        f"  residuals: RMS {calibration.rms_residual_m * 1000:.2f} mm, "
        f"max {calibration.max_residual_m * 1000:.2f} mm"
    )
