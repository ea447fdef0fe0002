"""The seabed survey's pure parts (issue 14, "Evaluation"): the lawn-mower pattern, the ROV's
guidance law along it and the coverage metric. No I/O, no runtime: numbers in, numbers out.

Frame: the plant's, x = north, y = east (metres), headings from north, positive clockwise
(docs/usv.md "Frames").

Pattern: ``legs`` parallel legs of ``leg_length_m`` along north, ``spacing_m`` apart towards
east, the first from ``start_m`` northwards, the next back southwards, ...; consecutive legs
are joined by half circles of radius ``spacing_m / 2`` (the turns). Its arc length ``s`` runs
from 0 at the start to :attr:`Pattern.length_m` at the end.

Guidance (pure pursuit of a carrot that moves along the pattern at the survey speed): at time
``t`` after the survey's start the reference is at ``s_ref = min(v t, length)``, the carrot at
``s_ref + lookahead`` (at most the end). The ROV is told to head straight for the carrot
(``psi = atan2(de, dn)``) at ``v d / lookahead`` (``d``: its distance to the carrot), at most
``speed_max``. On a leg, on its reference point, that is the leg's bearing at ``v``; on a
turn of radius R, the chord to the carrot is ``tangent + lookahead / (2 R)`` at
``v 2 R sin(lookahead / 2R) / lookahead``. The carrot keeps moving when the ROV cannot follow
(held back by the tether, say): both modes of the survey have the same time, and what the
ROV covers is what it could reach.

Coverage: the area of the swept swath (every point within ``swath_m / 2`` of the ROV's
horizontal track: a down-looking sensor of circular footprint) inside the survey area (the
rectangle that the legs' swaths tile: the legs' extent widened by ``spacing_m / 2`` on every
side), counted on a grid of ``cell_m`` cells (cell centres). Only where the ROV actually was
counts: the track is the plant's true ROV position, not the plan.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from controller.signals import RovSetpoint


@dataclass(frozen=True, slots=True)
class Pattern:
    """A lawn-mower pattern (module docstring)."""

    start_m: tuple[float, float] = (4.0, 0.0)
    leg_length_m: float = 70.0
    spacing_m: float = 6.0
    legs: int = 4

    def __post_init__(self) -> None:
        for name in ("leg_length_m", "spacing_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"Pattern.{name}: must be finite and > 0, got {v!r}")
        if not all(math.isfinite(v) for v in self.start_m):
            raise ValueError(f"Pattern.start_m: must be finite, got {self.start_m!r}")
        if self.legs < 1:
            raise ValueError(f"Pattern.legs: must be >= 1, got {self.legs}")

    @property
    def turn_radius_m(self) -> float:
        return 0.5 * self.spacing_m

    @property
    def turn_length_m(self) -> float:
        return math.pi * self.turn_radius_m

    @property
    def length_m(self) -> float:
        """The whole pattern's arc length: legs + turns."""
        return self.legs * self.leg_length_m + (self.legs - 1) * self.turn_length_m

    def area_bounds_m(self) -> tuple[float, float, float, float]:
        """The survey area (north_min, north_max, east_min, east_max): the legs' extent
        widened by half the spacing on every side."""
        h = 0.5 * self.spacing_m
        n0, e0 = self.start_m
        return (
            n0 - h,
            n0 + self.leg_length_m + h,
            e0 - h,
            e0 + (self.legs - 1) * self.spacing_m + h,
        )

    @property
    def area_m2(self) -> float:
        n_lo, n_hi, e_lo, e_hi = self.area_bounds_m()
        return (n_hi - n_lo) * (e_hi - e_lo)

    def point_at(self, s_m: float) -> tuple[float, float, float]:
        """(north, east, tangent heading) at arc length ``s_m`` (clamped to the pattern)."""
        s = min(max(s_m, 0.0), self.length_m)
        n0, e0 = self.start_m
        period = self.leg_length_m + self.turn_length_m
        i = min(int(s // period), self.legs - 1)
        u = s - i * period
        east = e0 + i * self.spacing_m
        northward = i % 2 == 0
        if u <= self.leg_length_m or i == self.legs - 1:  # on leg i
            u = min(u, self.leg_length_m)
            if northward:
                return n0 + u, east, 0.0
            return n0 + self.leg_length_m - u, east, math.pi
        # the turn after leg i: a half circle towards east, centre half a spacing east
        r = self.turn_radius_m
        a = (u - self.leg_length_m) / r  # angle turned, 0 .. pi
        ce = east + r
        if northward:  # at the north end, turning clockwise (heading 0 -> pi)
            cn = n0 + self.leg_length_m
            return cn + r * math.sin(a), ce - r * math.cos(a), a
        cn = n0  # at the south end, turning anticlockwise (heading pi -> 0)
        return cn - r * math.sin(a), ce - r * math.cos(a), _wrap(math.pi - a)

    def polyline_m(self, step_m: float = 0.5) -> np.ndarray:
        """(K, 2) points along the pattern every ``step_m`` of arc (for the plan view)."""
        k = max(2, math.ceil(self.length_m / step_m) + 1)
        return np.array(
            [self.point_at(s)[:2] for s in np.linspace(0.0, self.length_m, k)], dtype=float
        )


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


@dataclass(frozen=True, slots=True)
class Guidance:
    """The guidance law's parameters (module docstring)."""

    speed_m_s: float = 0.4
    lookahead_m: float = 2.0
    speed_max_m_s: float = 0.6
    depth_m: float = 2.0

    def __post_init__(self) -> None:
        for name in ("speed_m_s", "lookahead_m", "speed_max_m_s", "depth_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"Guidance.{name}: must be finite and > 0, got {v!r}")
        if self.speed_max_m_s < self.speed_m_s:
            raise ValueError("Guidance.speed_max_m_s must be >= speed_m_s")

    def duration_s(self, pattern: Pattern) -> float:
        """The survey's time: the reference reaches the end, plus the lookahead's worth."""
        return (pattern.length_m + self.lookahead_m) / self.speed_m_s

    def reference_s_m(self, pattern: Pattern, t_s: float) -> float:
        return min(max(self.speed_m_s * t_s, 0.0), pattern.length_m)

    def setpoint(self, pattern: Pattern, t_s: float, north_m: float, east_m: float) -> RovSetpoint:
        """The ROV's set-point at ``t_s`` after the survey's start, from its position."""
        s_ref = self.reference_s_m(pattern, t_s)
        cn, ce, tangent = pattern.point_at(s_ref + self.lookahead_m)
        dn, de = cn - north_m, ce - east_m
        d = math.hypot(dn, de)
        heading = math.atan2(de, dn) if d > 1e-6 else tangent
        speed = min(self.speed_m_s * d / self.lookahead_m, self.speed_max_m_s)
        return RovSetpoint(surge_speed_m_s=speed, depth_m=self.depth_m, yaw_rad=heading)


def coverage_m2(
    track_ne_m: ArrayLike,
    bounds_m: tuple[float, float, float, float],
    swath_m: float,
    cell_m: float = 0.1,
) -> float:
    """The area (m^2) within ``swath_m / 2`` of the polyline ``track_ne_m`` ((K, 2) north,
    east) inside ``bounds_m`` (north_min, north_max, east_min, east_max), counted on a grid of
    ``cell_m`` cells by their centres. The track is resampled to at most ``cell_m / 2``
    between points, so the union of discs is the swath to within a fraction of a cell."""
    if not (math.isfinite(swath_m) and swath_m > 0.0 and math.isfinite(cell_m) and cell_m > 0.0):
        raise ValueError("coverage_m2: swath_m and cell_m must be finite and > 0")
    pts = np.asarray(track_ne_m, dtype=float).reshape(-1, 2)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    n_lo, n_hi, e_lo, e_hi = bounds_m
    nn = max(0, round((n_hi - n_lo) / cell_m))
    ne = max(0, round((e_hi - e_lo) / cell_m))
    if len(pts) == 0 or nn == 0 or ne == 0:
        return 0.0
    dense = _resample(pts, 0.5 * cell_m)
    r = 0.5 * swath_m
    mask = np.zeros((nn, ne), dtype=bool)
    cn = n_lo + (np.arange(nn) + 0.5) * cell_m  # cell centres
    ce = e_lo + (np.arange(ne) + 0.5) * cell_m
    for pn, pe in dense:
        i0 = max(0, math.floor((pn - r - n_lo) / cell_m))
        i1 = min(nn, math.ceil((pn + r - n_lo) / cell_m) + 1)
        j0 = max(0, math.floor((pe - r - e_lo) / cell_m))
        j1 = min(ne, math.ceil((pe + r - e_lo) / cell_m) + 1)
        if i0 >= i1 or j0 >= j1:
            continue
        dn = (cn[i0:i1] - pn)[:, None]
        de = (ce[j0:j1] - pe)[None, :]
        mask[i0:i1, j0:j1] |= dn * dn + de * de <= r * r
    return float(mask.sum()) * cell_m * cell_m


def _resample(pts: np.ndarray, step_m: float) -> np.ndarray:
    """The polyline with points inserted so that none is more than ``step_m`` from the next."""
    if len(pts) < 2:
        return pts
    out = [pts[:1]]
    for a, b in itertools.pairwise(pts):
        k = math.ceil(float(np.hypot(*(b - a))) / step_m)
        if k >= 1:
            f = np.arange(1, k + 1)[:, None] / k
            out.append(a + f * (b - a))
    return np.concatenate(out)
