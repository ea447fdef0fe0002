"""What the evaluation runs: the trajectories, the modes compared on each (Sections 3.5, 4.3)
and every run's start geometry."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

TRAJECTORY_NAMES = ("complex", "linear", "s_curve")
SIMULATION_MODES = ("gap", "fixed_no_compliant", "passive", "rov_speed", "gap_pd", "hybrid")
EXPERIMENT_MODES = ("gap", "passive_slack", "passive_taut")
# Section 3.5 compares its five modes on the simulated complex trajectory; Section 4.3 tests
# passive slack, passive taut and gap control on the tank trajectories. gap runs everywhere.
DEFAULT_MODES: dict[str, tuple[str, ...]] = {
    "complex": SIMULATION_MODES,
    "linear": EXPERIMENT_MODES,
    "s_curve": EXPERIMENT_MODES,
}
PASSIVE_MODES = frozenset({"fixed_no_compliant", "passive", "passive_slack", "passive_taut"})
GAP_CONTROL_MODES = frozenset({"gap", "gap_pd"})
UNTETHERED = "untethered"
LOOP_HZ = 25.0
LOOP_EVERY = 5  # loop indicator every 5th tick (5 Hz): an O(n^2) distance matrix

# Start geometry (world: x away from the feeder, z down; feeder at the origin on the surface).
# complex: Section 3.5 fixes the uncontrolled cable at 15 m; every mode starts from it.
# tank trajectories: ROV 4 m out at 1.5 m depth; slack = ample cable (25 m, Section 4.3);
# taut and gap control start with the straight distance plus 2 m (V-system and a little slack).
TANK_START_M = (4.0, 0.0, 1.5)


def scenario_changes(trajectory: str, mode: str) -> dict[str, Any]:
    """The scenario fields of one run's start (passed to ``default_scenario``)."""
    start = (4.0, 0.0, 0.5) if trajectory == "complex" else TANK_START_M
    straight = math.dist((0.0, 0.0, 0.0), start)
    changes: dict[str, Any] = {"rov_position_m": start, "rov_yaw_rad": 0.0}
    if trajectory == "complex":
        changes["deployed_length_m"] = 15.0
    elif mode == "passive_slack":
        changes["deployed_length_m"] = 25.0
    else:
        changes["deployed_length_m"] = round(straight + 2.0, 2)
    changes["compliant"] = mode != "fixed_no_compliant"
    changes["feeder_initial"] = "free" if mode == "passive_taut" else "brake"
    return changes


def all_modes() -> tuple[str, ...]:
    """Every controller mode's name (``--modes`` may name any). Imported here, not at the top,
    so that the command line's parser, which reads this module's names, loads no controller."""
    from controller.commands import Mode

    return tuple(m.value for m in Mode)


def cases_for(
    trajectories: Iterable[str], modes: Iterable[str] | None = None
) -> list[tuple[str, str]]:
    """The (trajectory, mode) runs, in order, without repeats: ``modes`` on every trajectory,
    or each trajectory's default modes. Names are assumed known (the CLI checks them)."""
    chosen = None if modes is None else list(modes)
    return [
        (t, m)
        for t in dict.fromkeys(trajectories)
        for m in dict.fromkeys(chosen if chosen is not None else DEFAULT_MODES[t])
    ]
