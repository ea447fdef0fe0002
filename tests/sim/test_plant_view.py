"""The simulated plant's snapshot is what the edges read through ``app.runtime.api.PlantView``:
statically (mypy checks :func:`as_view` in this file) and at run time (a real snapshot has
every attribute of the Protocol, with the declared type)."""

from __future__ import annotations

import types
import typing
from pathlib import Path

import mypy.api
import numpy as np
import numpy.typing as npt

from app.runtime.api import PlantView
from hardware.sim.plant import Plant, PlantSnapshot
from hardware.sim.scenario import section_3_3, step_script

ROOT = Path(__file__).resolve().parents[2]


def as_view(snapshot: PlantSnapshot) -> PlantView:
    """The assignment mypy checks: a PlantSnapshot where a PlantView is expected."""
    view: PlantView = snapshot
    return view


def _protocol_members() -> dict[str, object]:
    """Name -> declared type of every property of PlantView (resolved annotations)."""
    members: dict[str, object] = {}
    for name, value in vars(PlantView).items():
        if isinstance(value, property) and value.fget is not None:
            members[name] = typing.get_type_hints(value.fget)["return"]
    return members


def _matches(value: object, hint: object) -> bool:
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        return any(_matches(value, arg) for arg in typing.get_args(hint))
    if hint is type(None):
        return value is None
    if typing.get_origin(hint) is np.ndarray:
        (dtype_hint,) = typing.get_args(typing.get_args(hint)[1])
        return isinstance(value, np.ndarray) and value.dtype == np.dtype(dtype_hint)
    assert isinstance(hint, type), hint
    return isinstance(value, hint)


def test_a_real_plant_snapshot_has_every_plant_view_attribute_with_its_type() -> None:
    members = _protocol_members()
    assert {"nodes_m", "buoys_m", "ballast_m", "pull_n", "current_m_s"} <= set(members)
    plant = Plant(section_3_3(rov_script=step_script(start_s=0.0)), np.random.default_rng(0))
    plant.step(0.5)
    view = as_view(plant.snapshot())
    for name, hint in members.items():
        assert _matches(getattr(view, name), hint), (name, hint, getattr(view, name))
    n = view.nodes_m.shape[0]
    assert n == plant.tether.n and view.nodes_m.shape == (n, 3)
    assert view.buoys_m is not None and view.buoys_m.shape == (2, 3)
    assert view.ballast_m is not None and view.ballast_m.shape == (3,)
    for vec in (view.rov_position_m, view.feeder_position_m, view.current_m_s):
        assert vec.shape == (3,)
    assert view.true_gap_m is not None and 0.0 < view.true_gap_m < 1.2
    assert view.pull_n >= 0.0


def test_the_type_matcher_refuses_wrong_types() -> None:
    floats: npt.NDArray[np.float64] = np.zeros(3)
    hint = npt.NDArray[np.float64]
    assert _matches(floats, hint) and _matches(None, hint | None)
    assert not _matches(floats.astype(np.float32), hint)
    assert not _matches([0.0, 0.0, 0.0], hint)
    assert not _matches(None, hint) and not _matches("1.0", float)


NOT_A_VIEW = """
from dataclasses import dataclass

import numpy as np

from app.runtime.api import PlantView


@dataclass(frozen=True)
class NoCurrent:
    nodes_m: np.ndarray
    buoys_m: np.ndarray | None
    ballast_m: np.ndarray | None
    rov_position_m: np.ndarray
    rov_yaw_rad: float
    feeder_position_m: np.ndarray
    usv_position_m: np.ndarray | None
    usv_yaw_rad: float | None
    true_gap_m: float | None
    pull_n: float


def as_view(snapshot: NoCurrent) -> PlantView:
    view: PlantView = snapshot
    return view
"""


def test_mypy_accepts_a_plant_snapshot_as_a_plant_view(tmp_path: Path) -> None:
    """mypy on this file (the assignment in :func:`as_view`) and, as the control that the
    check can fail, on a record without ``current_m_s``."""
    control = tmp_path / "not_a_plant_view.py"
    control.write_text(NOT_A_VIEW, encoding="utf-8")
    stdout, stderr, status = mypy.api.run(
        [
            "--config-file",
            str(ROOT / "pyproject.toml"),
            "--cache-dir",
            str(ROOT / ".mypy_cache"),
            "--strict",
            "--no-error-summary",
            "--show-error-codes",
            __file__,
            str(control),
        ]
    )
    errors = [line for line in stdout.splitlines() if ": error:" in line]
    assert not [e for e in errors if "test_plant_view" in e], stdout + stderr
    assert [e for e in errors if "not_a_plant_view" in e], stdout + stderr
    assert any("current_m_s" in line for line in stdout.splitlines()), stdout
    assert status == 1
