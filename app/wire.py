"""The bounded field types of the console's bodies and the mission steps (pydantic).

One module below both app.api (REST bodies) and app.missions (mission documents), so that a
mission step and the REST body of the same command take the same bounds. The static bounds are
the ones declared on the controller's configuration (controller/config.py: the longest tether,
the fastest feeder, the widest V-system), never a second copy of a number; the simulated ROV's
and water's limits are sanity limits of the plant.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field
from pydantic.fields import FieldInfo

from controller.config import GapTargets, Limits, ReleaseConfig, bound_of


def _declared_max(cls: type[object], name: str) -> float:
    hi = bound_of(cls, name).hi
    if hi is None:  # pragma: no cover - every configuration field is bounded (tests/unit)
        raise TypeError(f"{cls.__name__}.{name} declares no upper bound")
    return float(hi)


MAX_LINE_SPEED_M_S = _declared_max(Limits, "max_line_speed_m_s")  # the fastest feeder
MAX_GAP_M = _declared_max(GapTargets, "max_target_gap_m")  # buoys at most 2 ell apart
MAX_LENGTH_M = _declared_max(Limits, "max_length_m")  # the longest tether
MAX_RELEASE_LENGTH_M = _declared_max(ReleaseConfig, "length_m")
MAX_RELEASE_SPEED_M_S = _declared_max(ReleaseConfig, "max_speed_m_s")
# the simulated ROV and water (sim only): sanity limits of the plant
MAX_SIM_SPEED_M_S = 1.0
MAX_SIM_DEPTH_M = 50.0
MAX_SIM_CURRENT_M_S = 2.0


def bounded(lo: float, hi: float, desc: str, *, gt: bool = False) -> FieldInfo:
    """A finite number in [lo, hi] (``gt``: in (lo, hi])."""
    if gt:
        info: FieldInfo = Field(gt=lo, le=hi, allow_inf_nan=False, description=desc)
    else:
        info = Field(ge=lo, le=hi, allow_inf_nan=False, description=desc)
    return info


TargetLengthM = Annotated[float, bounded(0.0, MAX_LENGTH_M, "Deployed length target, m.")]
ReferenceLengthM = Annotated[
    float, bounded(0.0, MAX_LENGTH_M, "The deployed length read at a mark on the tether, m.")
]
GapOverrideM = Annotated[
    float, bounded(0.0, MAX_GAP_M, "Fixed gap target instead of the model's, m.", gt=True)
]
LineSpeedLimitM_S = Annotated[
    float, bounded(0.0, MAX_LINE_SPEED_M_S, "Operator line-speed limit, m/s.", gt=True)
]
ReleaseLengthM = Annotated[
    float, bounded(0.0, MAX_RELEASE_LENGTH_M, "Cable to pay out, m.", gt=True)
]
ReleaseSpeedM_S = Annotated[
    float,
    bounded(
        0.0, MAX_RELEASE_SPEED_M_S, "Payout speed, m/s (at most release.max_speed_m_s).", gt=True
    ),
]
SimSpeedM_S = Annotated[
    float, bounded(-MAX_SIM_SPEED_M_S, MAX_SIM_SPEED_M_S, "Speed set-point, m/s.")
]
SimDepthM = Annotated[float, bounded(0.0, MAX_SIM_DEPTH_M, "Depth set-point (positive down), m.")]
Thrust = Annotated[float, bounded(-1.0, 1.0, "Thrust, fraction of full.")]
SimCurrentM_S = Annotated[
    float, bounded(-MAX_SIM_CURRENT_M_S, MAX_SIM_CURRENT_M_S, "Current, m/s.")
]
