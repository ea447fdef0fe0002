"""The local frame shared by the ROV and the USV (issue 14): north/east metres from an origin
(lat, lon) on a flat earth, as ArduPilot's own offsets (AP_Math) compute them. Both MAVLink
drivers (hardware/ardusub.py for the ROV, hardware/ardurover.py for the USV) convert with
these functions and the same origin, so ``usv_follow`` compares positions in one frame."""

from __future__ import annotations

import math

__all__ = [
    "DEFAULT_HOME",
    "EARTH_RADIUS_M",
    "MAX_RANGE_M",
    "check_origin",
    "global_from_local",
    "local_from_global",
]

# the emulators' home, shared by the fake ROV and the fake boat (a harbour, Genoa; any point)
DEFAULT_HOME = (44.4056, 8.9463)
# ArduPilot's RADIUS_OF_EARTH (AP_Math): its own flat-earth offsets use the same sphere
EARTH_RADIUS_M = 6378100.0
# the local frame is a flat-earth approximation: positions farther than this from the origin
# are refused as implausible (the east error of the approximation grows as north * east / R
# * tan(lat), 0.2 m at 1 km x 1 km at 45 degrees, 4 m at 5 km x 5 km)
MAX_RANGE_M = 5000.0


def local_from_global(
    lat_deg: float, lon_deg: float, origin: tuple[float, float]
) -> tuple[float, float]:
    """(north, east) metres of (lat, lon) from ``origin`` (lat0, lon0) on a local flat earth:
    north = R (lat - lat0), east = R cos(lat0) (lon - lon0), angles in radians, R =
    :data:`EARTH_RADIUS_M`. Exact inverse of :func:`global_from_local`."""
    lat0, lon0 = origin
    north = math.radians(lat_deg - lat0) * EARTH_RADIUS_M
    east = math.radians(math.remainder(lon_deg - lon0, 360.0)) * EARTH_RADIUS_M
    return north, east * math.cos(math.radians(lat0))


def global_from_local(
    north_m: float, east_m: float, origin: tuple[float, float]
) -> tuple[float, float]:
    """(lat, lon) degrees of a local (north, east) point: the inverse of
    :func:`local_from_global`."""
    lat0, lon0 = origin
    lat = lat0 + math.degrees(north_m / EARTH_RADIUS_M)
    lon = lon0 + math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))
    return lat, math.remainder(lon, 360.0) if abs(lon) > 180.0 else lon


def check_origin(origin: tuple[float, float] | None) -> None:
    if origin is None:
        return
    lat, lon = origin
    if not (math.isfinite(lat) and -89.0 <= lat <= 89.0):
        raise ValueError(f"origin latitude {lat!r}: must be a finite number in -89..89 degrees")
    if not (math.isfinite(lon) and -180.0 <= lon <= 180.0):
        raise ValueError(f"origin longitude {lon!r}: must be a finite number in -180..180 degrees")
