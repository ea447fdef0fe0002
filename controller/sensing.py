"""The flex sensor chain of Section 4.1 (counts -> resistance -> filtered, centred, trimmed signal
-> gap by a third-order polynomial) and its calibration fit.

The chain, in the paper's words: "The sensor resistance varies when the cable is bent. This
varying resistance is transformed into a voltage signal through a voltage divider, then
filtered, centered, and trimmed. The variation in the resulting signal is used to fit the
corresponding distance between the buoys through a third-order polynomial (Figure 12)."

1. counts -> voltage: ``V = counts / adc_max * supply_v`` (ratiometric ADC, reference = divider
   supply).
2. voltage -> resistance: the sensor is the low leg of the divider (sensor to ground, fixed
   resistor ``R_d`` to the supply), ``V = V_s R / (R + R_d)`` so ``R = R_d V / (V_s - V)``.
   Counts at the rails mean a broken circuit: ``adc_max`` = open sensor, ``0`` = short.
3. filtered: first-order low-pass ``y += a (R - y)`` with ``a = dt / (tau + dt)`` computed from
   the sample time stamps; this form has a ramp lag of exactly ``tau`` whatever the sample
   period (the sensor's 50 Hz, or the 25 Hz control tick when every other sample is read).
   ``tau`` = 80 ms plus the sensor's 40 ms transport delay (stamped by the driver) is the
   ~120 ms total delay of Section 3.3.
4. centred: ``signal = y - reference_resistance_ohm`` (the flat / stretched-cable resistance).
5. trimmed: clipped to the calibrated working range of the signal.
6. gap: ``gap_m = c0 + c1 s + c2 s^2 + c3 s^3`` (:class:`FlexCalibration`).

Everything here is pure: time comes from the samples, there is no clock and no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.polynomial import Polynomial

from controller.signals import FlexSample

CALIBRATION_FORMAT = "tetherctl.flex_calibration.v1"
MIN_CALIBRATION_POINTS = 5
DEFAULT_MONOTONIC_TOLERANCE_M = 1.0e-3

# The default calibration: the cubic least-squares fit of the nominal sensor model
# (hardware.sim.flex.FlexSensorParams defaults: 10 kOhm flat, 2x flat at 180 deg, i.e.
# 3183 Ohm/rad) over a symmetric V of ell = 0.6 m, 101 gaps evenly spaced over 0.2 .. 1.2 m
# (bend = pi - 2 asin(gap / 2 ell)). Regenerate with
#   .venv/bin/python -c "from hardware.sim.flex import derive_default_calibration as d; \
#       print(d().to_dict())"
# tests/sim/test_flex.py checks that these numbers still equal that fit.
_DEFAULT_COEFFICIENTS = (
    1.1967208014237898,
    6.30049659607179e-06,
    -1.776032268304233e-08,
    5.093924136300441e-13,
)
_DEFAULT_SIGNAL_MIN_OHM = 0.0
_DEFAULT_SIGNAL_MAX_OHM = 8933.99241923773
_DEFAULT_RMS_RESIDUAL_M = 0.0006420738726852041
_DEFAULT_MAX_RESIDUAL_M = 0.003279198576210174
_DEFAULT_N_POINTS = 101


def _finite(name: str, value: float) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def _horner(coefficients: Sequence[float], x: float) -> float:
    acc = 0.0
    for c in reversed(coefficients):
        acc = acc * x + c
    return acc


def _stationary_points(coefficients: Sequence[float], lo: float, hi: float) -> list[float]:
    """Signals strictly inside (lo, hi) where the cubic's derivative vanishes, computed in the
    scaled variable x = (s - lo) / (hi - lo) (well conditioned) with the stable quadratic
    formula."""
    width = hi - lo
    scaled = Polynomial([float(c) for c in coefficients])(Polynomial([lo, width]))
    c = [float(v) for v in scaled.coef] + [0.0] * 4
    d0, d1, d2 = c[1], 2.0 * c[2], 3.0 * c[3]  # derivative in x
    size = max(abs(d0), abs(d1), abs(d2))
    roots: list[float] = []
    if size == 0.0:
        return roots
    if abs(d2) <= 1e-12 * size:
        if d1 != 0.0:
            roots.append(-d0 / d1)
    else:
        disc = d1 * d1 - 4.0 * d2 * d0
        if disc >= 0.0:
            q = -0.5 * (d1 + math.copysign(math.sqrt(disc), d1))
            roots.append(q / d2)
            if q != 0.0:
                roots.append(d0 / q)
    return sorted(lo + x * width for x in roots if 0.0 < x < 1.0)


def _reversal_m(coefficients: Sequence[float], lo: float, hi: float) -> tuple[float, float | None]:
    """Largest excursion (m) of the cubic against its overall direction over [lo, hi] (the
    largest rise after a minimum when it falls overall, and vice versa), and the signal where
    the derivative first changes sign inside (None if it never does)."""
    stationary = _stationary_points(coefficients, lo, hi)
    grid = [lo + (hi - lo) * i / 64.0 for i in range(65)]
    knots = sorted({*grid, *stationary})
    values = [_horner(coefficients, x) for x in knots]
    falling = values[-1] <= values[0]
    worst = 0.0
    extreme = values[0]
    for v in values[1:]:
        if falling:
            worst = max(worst, v - extreme)
            extreme = min(extreme, v)
        else:
            worst = max(worst, extreme - v)
            extreme = max(extreme, v)
    if values[-1] == values[0]:
        worst = max(worst, max(values) - min(values))
    deriv = [coefficients[1], 2.0 * coefficients[2], 3.0 * coefficients[3]]
    eps = 1e-6 * (hi - lo)
    for x in stationary:
        if _horner(deriv, x - eps) * _horner(deriv, x + eps) < 0.0:
            return worst, x
    return worst, None


@dataclass(frozen=True, slots=True)
class FlexCalibration:
    """The third-order polynomial of Section 4.1 / Figure 12: gap (m) from the centred, trimmed
    resistance signal s (ohm), ``gap_m = c0 + c1 s + c2 s^2 + c3 s^3`` over the working range
    ``signal_min_ohm .. signal_max_ohm`` (outside it the chain trims the signal).

    Invariants (checked here, so a stored calibration is re-checked when loaded): finite
    coefficients, a non-empty range, and a fit monotonic over the range (the derivative may not
    change sign, apart from a reversal smaller than ``monotonic_tolerance_m`` of gap, which is
    below the sensor's resolution and happens where the true curve is flat: the stretched V).
    """

    coefficients: tuple[float, float, float, float]
    signal_min_ohm: float
    signal_max_ohm: float
    rms_residual_m: float = 0.0
    max_residual_m: float = 0.0
    n_points: int = 0
    monotonic_tolerance_m: float = DEFAULT_MONOTONIC_TOLERANCE_M

    def __post_init__(self) -> None:
        if len(self.coefficients) != 4:
            raise ValueError(
                f"coefficients: a cubic needs 4 coefficients, got {len(self.coefficients)}"
            )
        coeffs = tuple(_finite(f"coefficients[{i}]", c) for i, c in enumerate(self.coefficients))
        object.__setattr__(self, "coefficients", coeffs)
        lo = _finite("signal_min_ohm", self.signal_min_ohm)
        hi = _finite("signal_max_ohm", self.signal_max_ohm)
        if not lo < hi:
            raise ValueError(f"signal range is empty: signal_min_ohm {lo} >= signal_max_ohm {hi}")
        for name, value in (
            ("rms_residual_m", self.rms_residual_m),
            ("max_residual_m", self.max_residual_m),
            ("monotonic_tolerance_m", self.monotonic_tolerance_m),
        ):
            v = _finite(name, value)
            if v < 0.0:
                raise ValueError(f"{name} must be >= 0, got {v}")
        if not 0.0 <= self.monotonic_tolerance_m <= 0.05:
            raise ValueError(
                f"monotonic_tolerance_m must be in 0 .. 0.05 m, got {self.monotonic_tolerance_m}"
            )
        if isinstance(self.n_points, bool) or not isinstance(self.n_points, int):
            raise ValueError(f"n_points must be an integer, got {self.n_points!r}")
        if self.n_points < 0:
            raise ValueError(f"n_points must be >= 0, got {self.n_points}")
        reversal, where = _reversal_m(coeffs, lo, hi)
        g_lo, g_hi = _horner(coeffs, lo), _horner(coeffs, hi)
        if g_lo == g_hi or reversal > self.monotonic_tolerance_m:
            at = "" if where is None else f" (derivative changes sign at signal {where:.1f} ohm)"
            raise ValueError(
                f"cubic fit is not monotonic over the working range {lo:.1f} .. {hi:.1f} ohm "
                f"(gap {g_lo:.3f} .. {g_hi:.3f} m){at}: it reverses by {reversal * 1000:.1f} mm "
                f"(allowed {self.monotonic_tolerance_m * 1000:.1f} mm); add calibration points "
                "or narrow the working range"
            )

    def _gap_extremes(self) -> tuple[float, float]:
        lo, hi = self.signal_min_ohm, self.signal_max_ohm
        values = [
            _horner(self.coefficients, x)
            for x in (lo, hi, *_stationary_points(self.coefficients, lo, hi))
        ]
        return min(values), max(values)

    @property
    def gap_min_m(self) -> float:
        """Smallest gap the calibration can report (over the working range)."""
        return self._gap_extremes()[0]

    @property
    def gap_max_m(self) -> float:
        """Largest gap the calibration can report (over the working range)."""
        return self._gap_extremes()[1]

    def in_range(self, signal_ohm: float) -> bool:
        return self.signal_min_ohm <= signal_ohm <= self.signal_max_ohm

    def trim(self, signal_ohm: float) -> float:
        """Clip a signal to the working range (the "trimmed" step of Section 4.1)."""
        return min(max(signal_ohm, self.signal_min_ohm), self.signal_max_ohm)

    def gap_m(self, signal_ohm: float) -> float:
        """The cubic evaluated at ``signal_ohm`` (no trimming; the chain trims first)."""
        return _horner(self.coefficients, _finite("signal_ohm", signal_ohm))

    def to_dict(self) -> dict[str, Any]:
        """A plain, TOML-able dict (strings, floats, ints, a list of floats)."""
        return {
            "format": CALIBRATION_FORMAT,
            "model": "gap_m = c0 + c1*s + c2*s^2 + c3*s^3, s = centred trimmed resistance (ohm)",
            "coefficients": [float(c) for c in self.coefficients],
            "signal_min_ohm": float(self.signal_min_ohm),
            "signal_max_ohm": float(self.signal_max_ohm),
            "gap_min_m": self.gap_min_m,
            "gap_max_m": self.gap_max_m,
            "rms_residual_m": float(self.rms_residual_m),
            "max_residual_m": float(self.max_residual_m),
            "n_points": int(self.n_points),
            "monotonic_tolerance_m": float(self.monotonic_tolerance_m),
        }

    @staticmethod
    def from_dict(data: Mapping[str, Any]) -> FlexCalibration:
        """Inverse of :meth:`to_dict`; checks every key (gap_min_m / gap_max_m / model are
        derived and ignored). Raises ValueError naming the bad key."""
        fmt = data.get("format", CALIBRATION_FORMAT)
        if fmt != CALIBRATION_FORMAT:
            raise ValueError(f"format: expected {CALIBRATION_FORMAT!r}, got {fmt!r}")
        allowed = {
            "format",
            "model",
            "coefficients",
            "signal_min_ohm",
            "signal_max_ohm",
            "gap_min_m",
            "gap_max_m",
            "rms_residual_m",
            "max_residual_m",
            "n_points",
            "monotonic_tolerance_m",
        }
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise ValueError(f"unknown key(s) in flex calibration: {', '.join(unknown)}")
        for key in ("coefficients", "signal_min_ohm", "signal_max_ohm"):
            if key not in data:
                raise ValueError(f"{key}: missing from the flex calibration")
        raw = data["coefficients"]
        if not isinstance(raw, list | tuple) or len(raw) != 4:
            raise ValueError("coefficients: expected a list of 4 numbers (c0, c1, c2, c3)")

        def num(key: str, value: Any) -> float:
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"{key}: expected a number, got {value!r}")
            return _finite(key, float(value))

        c = tuple(num(f"coefficients[{i}]", v) for i, v in enumerate(raw))
        n_points = data.get("n_points", 0)
        if isinstance(n_points, bool) or not isinstance(n_points, int):
            raise ValueError(f"n_points: expected an integer, got {n_points!r}")
        return FlexCalibration(
            coefficients=(c[0], c[1], c[2], c[3]),
            signal_min_ohm=num("signal_min_ohm", data["signal_min_ohm"]),
            signal_max_ohm=num("signal_max_ohm", data["signal_max_ohm"]),
            rms_residual_m=num("rms_residual_m", data.get("rms_residual_m", 0.0)),
            max_residual_m=num("max_residual_m", data.get("max_residual_m", 0.0)),
            n_points=n_points,
            monotonic_tolerance_m=num(
                "monotonic_tolerance_m",
                data.get("monotonic_tolerance_m", DEFAULT_MONOTONIC_TOLERANCE_M),
            ),
        )


def default_flex_calibration() -> FlexCalibration:
    """The calibration of the nominal sensor (hardware.sim.flex defaults) on the nominal V
    (ell = 0.6 m); see the comment on ``_DEFAULT_COEFFICIENTS`` for how it was generated."""
    return FlexCalibration(
        coefficients=_DEFAULT_COEFFICIENTS,
        signal_min_ohm=_DEFAULT_SIGNAL_MIN_OHM,
        signal_max_ohm=_DEFAULT_SIGNAL_MAX_OHM,
        rms_residual_m=_DEFAULT_RMS_RESIDUAL_M,
        max_residual_m=_DEFAULT_MAX_RESIDUAL_M,
        n_points=_DEFAULT_N_POINTS,
    )


# The calibration of the built-in plant (hardware.sim.plant, Section 3.3 set-up, default sensor):
# the cubic fit of 13 steady drag states, 0 .. 1.5 m/s (rest gap 0.114 m .. 1.17 m), measured
# through this chain. The plant's cable is curved over the sensor span by its bending stiffness,
# so at small gaps its bend is well below the straight-arm geometry of the default above (which
# reads up to 19 cm high in the plant). Regenerate with
#   .venv/bin/python -c "from hardware.sim.flex import derive_plant_calibration as d; \
#       print(d().to_dict())"
# tests/sim/test_flex_plant_calibration.py checks it against the plant.
_PLANT_COEFFICIENTS = (
    1.1941060153473575,
    1.9229282543048896e-05,
    -2.446042705014423e-08,
    8.216303199101632e-13,
)
_PLANT_SIGNAL_MIN_OHM = 1333.0134230100334
_PLANT_SIGNAL_MAX_OHM = 8373.882703621399
_PLANT_RMS_RESIDUAL_M = 0.005633462948621239
_PLANT_MAX_RESIDUAL_M = 0.008388101342021323
_PLANT_N_POINTS = 13


def plant_flex_calibration() -> FlexCalibration:
    """The calibration of the built-in simulated plant (use it for the simulated rig); see the
    comment on ``_PLANT_COEFFICIENTS``. Real hardware must be calibrated (docs/flex-sensor.md)."""
    return FlexCalibration(
        coefficients=_PLANT_COEFFICIENTS,
        signal_min_ohm=_PLANT_SIGNAL_MIN_OHM,
        signal_max_ohm=_PLANT_SIGNAL_MAX_OHM,
        rms_residual_m=_PLANT_RMS_RESIDUAL_M,
        max_residual_m=_PLANT_MAX_RESIDUAL_M,
        n_points=_PLANT_N_POINTS,
    )


def fit_flex_calibration(
    signal_ohm: Sequence[float] | np.ndarray[Any, Any],
    gap_m: Sequence[float] | np.ndarray[Any, Any],
    working_range: tuple[float, float] | None = None,
    monotonic_tolerance_m: float = DEFAULT_MONOTONIC_TOLERANCE_M,
) -> FlexCalibration:
    """Least-squares cubic gap(signal) from calibration pairs (Section 4.1, Figure 12).

    ``working_range`` is the signal interval (ohm) the calibration is valid over (default: the
    span of the points); it must lie within the points' span (no extrapolation). The fit must
    be monotonic there (see :class:`FlexCalibration`), otherwise ValueError names the range.
    Residuals (RMS and max, m) are over all the points.
    """
    s = np.asarray(signal_ohm, dtype=float).ravel()
    g = np.asarray(gap_m, dtype=float).ravel()
    if s.shape != g.shape:
        raise ValueError(f"signal and gap must have the same length, got {s.size} and {g.size}")
    if s.size < MIN_CALIBRATION_POINTS:
        raise ValueError(
            f"a cubic calibration needs at least {MIN_CALIBRATION_POINTS} points, got {s.size}"
        )
    for name, arr in (("signal", s), ("gap_m", g)):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise ValueError(
                f"{name}: point {int(bad[0]) + 1} is {arr[bad[0]]!r} (NaN/inf are refused)"
            )
    if np.any(g < 0.0):
        raise ValueError(f"gap_m: point {int(np.flatnonzero(g < 0.0)[0]) + 1} is negative")
    distinct = np.unique(s).size
    if distinct < 4:
        raise ValueError(
            f"signal: only {distinct} distinct value(s); a cubic needs at least 4 distinct signals"
        )
    s_lo, s_hi = float(s.min()), float(s.max())
    if working_range is None:
        lo, hi = s_lo, s_hi
    else:
        lo = _finite("working range min", working_range[0])
        hi = _finite("working range max", working_range[1])
        if not lo < hi:
            raise ValueError(f"working range {lo} .. {hi} ohm is empty (min must be < max)")
        slack = 1e-9 * max(1.0, s_hi - s_lo)
        if lo < s_lo - slack or hi > s_hi + slack:
            raise ValueError(
                f"working range {lo:.1f} .. {hi:.1f} ohm extends beyond the calibration points' "
                f"signals {s_lo:.1f} .. {s_hi:.1f} ohm (no extrapolation)"
            )
    # fit in numpy's scaled domain (well conditioned), then convert to the power basis in ohm
    poly = Polynomial.fit(s, g, 3).convert()
    c = [float(x) for x in poly.coef] + [0.0] * (4 - len(poly.coef))
    residuals = np.array([_horner(c, float(x)) for x in s]) - g
    return FlexCalibration(
        coefficients=(c[0], c[1], c[2], c[3]),
        signal_min_ohm=lo,
        signal_max_ohm=hi,
        rms_residual_m=float(np.sqrt(np.mean(residuals**2))),
        max_residual_m=float(np.max(np.abs(residuals))),
        n_points=int(s.size),
        monotonic_tolerance_m=monotonic_tolerance_m,
    )


@dataclass(frozen=True, slots=True)
class FlexChainConfig:
    """Electrical and filter settings of the chain; defaults match hardware.sim.flex's
    FlexSensorParams defaults (12-bit ADC, 3.3 V, 10 kOhm divider, 10 kOhm flat sensor)."""

    adc_max: int = 4095
    supply_v: float = 3.3
    divider_resistance_ohm: float = 10_000.0
    reference_resistance_ohm: float = 10_000.0  # "centred": the flat (stretched V) resistance
    filter_time_constant_s: float = 0.080  # + 40 ms sensor transport delay = 120 ms (Sec. 3.3)
    filter_reset_after_s: float = 0.5  # longer without a valid sample: restart the filter
    calibration: FlexCalibration = field(default_factory=default_flex_calibration)

    def __post_init__(self) -> None:
        if isinstance(self.adc_max, bool) or not isinstance(self.adc_max, int):
            raise ValueError(f"adc_max must be an integer, got {self.adc_max!r}")
        if not 255 <= self.adc_max <= 2**24 - 1:
            raise ValueError(f"adc_max must be in 255 .. 16777215, got {self.adc_max}")
        for name, value, lo, hi in (
            ("supply_v", self.supply_v, 0.5, 48.0),
            ("divider_resistance_ohm", self.divider_resistance_ohm, 100.0, 1.0e7),
            ("reference_resistance_ohm", self.reference_resistance_ohm, 100.0, 1.0e7),
            ("filter_time_constant_s", self.filter_time_constant_s, 0.0, 2.0),
            ("filter_reset_after_s", self.filter_reset_after_s, 0.01, 60.0),
        ):
            v = _finite(name, value)
            if not lo <= v <= hi:
                raise ValueError(f"{name} must be in {lo:g} .. {hi:g}, got {v:g}")
        if not isinstance(self.calibration, FlexCalibration):
            raise ValueError("calibration must be a FlexCalibration")

    @property
    def filter_delay_s(self) -> float:
        """Ramp lag (low-frequency group delay) of the chain's filter: exactly tau."""
        return self.filter_time_constant_s


def counts_to_voltage_v(counts: int, adc_max: int, supply_v: float) -> float:
    """Step 1: ADC counts to the divider's output voltage (ratiometric, reference = supply)."""
    return counts / adc_max * supply_v


def voltage_to_resistance_ohm(voltage_v: float, supply_v: float, divider_ohm: float) -> float:
    """Step 2: the sensor resistance from the divider voltage (sensor is the low leg):
    ``R = R_d V / (V_s - V)``. Only for 0 < V < V_s."""
    if not 0.0 < voltage_v < supply_v:
        raise ValueError(f"divider voltage {voltage_v} V outside the open interval 0 .. {supply_v}")
    return divider_ohm * voltage_v / (supply_v - voltage_v)


@dataclass(frozen=True, slots=True)
class FlexReading:
    """What the chain makes of one sample. When ``valid`` is False the numbers are None (never
    NaN) and ``reason`` says why; ``in_range`` is False when the signal had to be trimmed.
    Implements ``controller.step.GapReading`` (gap_m, valid, in_range, reason, signal_ohm)."""

    t_s: float
    seq: int
    counts: int
    valid: bool
    reason: str = ""
    voltage_v: float | None = None
    resistance_ohm: float | None = None  # this sample's resistance (unfiltered)
    filtered_resistance_ohm: float | None = None
    # filtered minus reference: the "signal" the console shows and the calibration CSV records
    signal_ohm: float | None = None
    trimmed_ohm: float | None = None  # signal clipped to the working range: the cubic's input
    gap_m: float | None = None
    in_range: bool = False


class FlexChain:
    """The stateful chain: a frozen config plus the filter state and the last sample seen."""

    def __init__(self, config: FlexChainConfig | None = None) -> None:
        self.config = config if config is not None else FlexChainConfig()
        self._filtered_ohm: float | None = None
        self._last_valid_t_s: float | None = None
        self._last_t_s: float | None = None
        self._last_seq: int | None = None
        self._last_reading: FlexReading | None = None

    def reset(self) -> None:
        self._filtered_ohm = None
        self._last_valid_t_s = None
        self._last_t_s = None
        self._last_seq = None
        self._last_reading = None

    @property
    def last_reading(self) -> FlexReading | None:
        return self._last_reading

    def _invalid(self, sample: FlexSample, counts: int, reason: str) -> FlexReading:
        reading = FlexReading(
            t_s=sample.t_s if math.isfinite(sample.t_s) else 0.0,
            seq=sample.seq,
            counts=counts,
            valid=False,
            reason=reason,
        )
        self._last_reading = reading
        return reading

    def update(self, sample: FlexSample) -> FlexReading:
        """Process one sample. The same sample read twice (same seq and time stamp, e.g. a
        control tick faster than the sensor) returns the previous reading unchanged."""
        cfg = self.config
        counts = sample.counts
        if isinstance(counts, bool) or not isinstance(counts, int):
            return self._invalid(sample, -1, f"counts is not an integer: {counts!r}")
        if not math.isfinite(sample.t_s):
            return self._invalid(sample, counts, f"time stamp is not finite: {sample.t_s!r}")
        if (
            self._last_reading is not None
            and sample.seq == self._last_seq
            and sample.t_s == self._last_t_s
        ):
            return self._last_reading
        if self._last_t_s is not None and sample.t_s < self._last_t_s:
            return self._invalid(
                sample, counts, f"time stamp went backwards ({sample.t_s} < {self._last_t_s})"
            )
        self._last_t_s = sample.t_s
        self._last_seq = sample.seq
        if sample.adc_max != cfg.adc_max:
            return self._invalid(
                sample, counts, f"adc_max {sample.adc_max} differs from configured {cfg.adc_max}"
            )
        if not 0 <= counts <= cfg.adc_max:
            return self._invalid(sample, counts, f"counts {counts} outside 0 .. {cfg.adc_max}")
        if counts == cfg.adc_max:
            return self._invalid(sample, counts, "counts at the upper rail: sensor open circuit")
        if counts == 0:
            return self._invalid(sample, counts, "counts at zero: sensor short circuit")
        voltage = counts_to_voltage_v(counts, cfg.adc_max, cfg.supply_v)
        resistance = voltage_to_resistance_ohm(voltage, cfg.supply_v, cfg.divider_resistance_ohm)
        if (
            self._filtered_ohm is None
            or self._last_valid_t_s is None
            or sample.t_s - self._last_valid_t_s > cfg.filter_reset_after_s
        ):
            filtered = resistance
        else:
            dt = sample.t_s - self._last_valid_t_s
            denominator = cfg.filter_time_constant_s + dt
            alpha = 1.0 if denominator <= 0.0 else dt / denominator
            filtered = self._filtered_ohm + alpha * (resistance - self._filtered_ohm)
        self._filtered_ohm = filtered
        self._last_valid_t_s = sample.t_s
        centred = filtered - cfg.reference_resistance_ohm
        cal = cfg.calibration
        trimmed = cal.trim(centred)
        reading = FlexReading(
            t_s=sample.t_s,
            seq=sample.seq,
            counts=counts,
            valid=True,
            voltage_v=voltage,
            resistance_ohm=resistance,
            filtered_resistance_ohm=filtered,
            signal_ohm=centred,
            trimmed_ohm=trimmed,
            gap_m=cal.gap_m(trimmed),
            in_range=cal.in_range(centred),
        )
        self._last_reading = reading
        return reading
