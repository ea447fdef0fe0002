"""Simulated flex sensor at the ballast (Section 4.1, Table 2): bend -> resistance -> divider ->
ADC counts, sampled at the sensor's own rate and delivered after a transport delay.

The part is a Spectra Symbol FS-L-0095-103-ST (Table 2: 110 mm long, 0.5 mm thick). Its data
sheet (Spectra Symbol flex sensor, v.2014 Rev A) gives a flat resistance of 10 kOhm +-30 %
(7 .. 13 kOhm) and a bend resistance of "minimum 2 times greater than the flat resistance at
180 deg pinch bend"; the default characteristic is therefore linear, ``R = R_flat + k b`` with
``k = R_flat / pi`` (2x flat at pi rad), with an optional quadratic term for a nonlinear part.

``bend_rad`` is what the plant computes: the angle between the cable's unit tangents at the two
ends of the sensor span centred on the ballast. 0 = straight cable (V-system stretched, gap ->
2 ell); at rest it is about pi - (theta1 - theta2). :func:`bend_for_gap_rad` gives the same
quantity for a symmetric V with straight arms, so the sensor can be used without the plant.

Delay: a sample taken at ``t_k = k / sample_rate_hz`` is stamped ``t_k + transport_delay_s``
(the default 40 ms: acquisition and the ROV -> surface link) and only becomes visible when the
model's time reaches that stamp. The controller's filter (controller.sensing, 80 ms) brings the
total to the ~120 ms of Section 3.3.

The sensor's parameters (:class:`hardware.sim.params.FlexSensorParams`: characteristic,
divider, ADC, rate, delay) and the calibration carried over to another sensor
(``plant_calibration_for``) are in :mod:`hardware.sim.params`; the calibration measured in the
built-in plant is in :mod:`hardware.sim.calibration`, on top of the plant.

Pure and deterministic: time and the random generator are arguments; no clock, no I/O.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from controller.sensing import FlexCalibration, fit_flex_calibration
from controller.signals import FlexSample
from hardware.sim.params import FlexSensorParams


def bend_for_gap_rad(gap_m: float, arm_length_m: float) -> float:
    """Bend at the ballast of a symmetric V with straight arms of length ``arm_length_m``:
    ``gap = 2 ell sin(alpha / 2)``, ``bend = pi - alpha`` (0 when stretched, gap = 2 ell)."""
    if not math.isfinite(arm_length_m) or arm_length_m <= 0.0:
        raise ValueError(f"arm_length_m must be finite and > 0, got {arm_length_m!r}")
    if not math.isfinite(gap_m) or not 0.0 <= gap_m <= 2.0 * arm_length_m:
        raise ValueError(f"gap_m must be in 0 .. {2.0 * arm_length_m:g} m, got {gap_m!r}")
    alpha = 2.0 * math.asin(gap_m / (2.0 * arm_length_m))
    return math.pi - alpha


def gap_for_bend_m(bend_rad: float, arm_length_m: float) -> float:
    """Inverse of :func:`bend_for_gap_rad`: ``gap = 2 ell cos(bend / 2)``."""
    if not math.isfinite(bend_rad) or not 0.0 <= bend_rad <= math.pi:
        raise ValueError(f"bend_rad must be in 0 .. pi, got {bend_rad!r}")
    return 2.0 * arm_length_m * math.cos(bend_rad / 2.0)


class FlexSensorModel:
    """The sensor in the plant: call :meth:`update` every plant step with the true bend, read
    the newest delivered sample with :meth:`sample` (None before the first one arrives)."""

    _BEND_SLACK_RAD = 1e-9

    def __init__(self, params: FlexSensorParams, rng: np.random.Generator) -> None:
        self.params = params
        self._rng = rng
        self._t_s: float | None = None
        self._bend_rad = 0.0
        self._next_k = 0
        self._seq = 0
        self._pending: deque[FlexSample] = deque()
        self._newest: FlexSample | None = None

    @property
    def t_s(self) -> float | None:
        return self._t_s

    def _take(self, t_k: float, bend_rad: float) -> FlexSample:
        p = self.params
        noise = float(self._rng.standard_normal()) * p.noise_std_ohm
        r = p.resistance_ohm(bend_rad, t_k) + noise
        sample = FlexSample(
            t_s=t_k + p.transport_delay_s, seq=self._seq, counts=p.counts(r), adc_max=p.adc_max
        )
        self._seq += 1
        return sample

    def update(self, t_s: float, bend_rad: float) -> None:
        """Advance the sensor to plant time ``t_s`` (non-decreasing) where the bend is
        ``bend_rad`` (0 .. pi). Samples due since the last update are taken at their own
        instants, the bend interpolated linearly between the two updates."""
        if not math.isfinite(t_s):
            raise ValueError(f"t_s must be finite, got {t_s!r}")
        if not math.isfinite(bend_rad) or not (
            -self._BEND_SLACK_RAD <= bend_rad <= math.pi + self._BEND_SLACK_RAD
        ):
            raise ValueError(f"bend_rad must be in 0 .. pi, got {bend_rad!r}")
        bend = min(max(bend_rad, 0.0), math.pi)
        rate = self.params.sample_rate_hz
        if self._t_s is None:
            self._next_k = math.ceil(t_s * rate - 1e-9)
            t_prev, b_prev = t_s, bend
        else:
            if t_s < self._t_s:
                raise ValueError(f"t_s went backwards: {t_s} < {self._t_s}")
            t_prev, b_prev = self._t_s, self._bend_rad
        while self._next_k / rate <= t_s + 1e-12:
            t_k = self._next_k / rate
            if t_s > t_prev:
                w = min(max((t_k - t_prev) / (t_s - t_prev), 0.0), 1.0)
                b_k = b_prev + w * (bend - b_prev)
            else:
                b_k = bend
            self._pending.append(self._take(t_k, b_k))
            self._next_k += 1
        while self._pending and self._pending[0].t_s <= t_s + 1e-12:
            self._newest = self._pending.popleft()
        self._t_s = t_s
        self._bend_rad = bend

    def sample(self) -> FlexSample | None:
        """The newest sample delivered by now (stamped with its time taken + delay)."""
        return self._newest


def nominal_calibration_points(
    params: FlexSensorParams | None = None,
    arm_length_m: float = 0.6,
    gap_min_m: float = 0.2,
    gap_max_m: float = 1.2,
    n_points: int = 101,
) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free (signal_ohm, gap_m) pairs of the nominal sensor on a symmetric V: the signal
    is the centred resistance ``R(bend) - R_flat`` (no drift, no quantisation)."""
    p = params if params is not None else FlexSensorParams()
    gaps = np.linspace(gap_min_m, gap_max_m, n_points)
    signals = np.array(
        [
            p.resistance_ohm(bend_for_gap_rad(float(g), arm_length_m)) - p.flat_resistance_ohm
            for g in gaps
        ]
    )
    return signals, gaps


def derive_default_calibration(
    params: FlexSensorParams | None = None, arm_length_m: float = 0.6
) -> FlexCalibration:
    """How controller.sensing's default calibration is generated: the cubic least-squares fit
    of :func:`nominal_calibration_points` (101 gaps over 0.2 .. 1.2 m)."""
    signals, gaps = nominal_calibration_points(params, arm_length_m)
    return fit_flex_calibration(signals, gaps)
