"""The deployed length across host restarts (issue 20, app/runtime/length_store.py): saved
atomically, at most once a second while it changes and at every stop, from a writer thread;
read back at the next start as a length the core doubts. A real file in a temporary data
directory."""

from __future__ import annotations

import json
import math
import threading
import time
from dataclasses import dataclass, replace
from pathlib import Path

import pytest

from app.runtime.length_store import FILE_NAME, LengthStore
from controller.commands import ControllerStatus
from tests.runtime.runtime_fakes import status_at


class Clock:
    def __init__(self) -> None:
        self.t = 1_798_000_000.0

    def __call__(self) -> float:
        return self.t


@dataclass
class Snap:
    """What the store reads of a runtime snapshot: its status."""

    status: ControllerStatus


def snap(length_m: float, certain: bool = True) -> Snap:
    return Snap(replace(status_at(0.0), length_m=length_m, length_certain=certain))


def wait_for(path: Path, ok: object, timeout_s: float = 3.0) -> dict[str, object]:
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            data: dict[str, object] = json.loads(path.read_text())
            if callable(ok) and ok(data):
                return data
        except (FileNotFoundError, ValueError):
            pass
        assert time.monotonic() < deadline, f"{path} never held what was expected"
        time.sleep(0.005)


def test_no_file_gives_the_rig_s_initial_length_doubted(tmp_path: Path) -> None:
    store = LengthStore(tmp_path / FILE_NAME)
    carried = store.carried(10.0, 25.0)
    assert carried.length_m == 10.0 and "no length was saved" in carried.reason


def test_a_saved_length_is_carried_over_with_when_and_why(tmp_path: Path) -> None:
    clock = Clock()
    store = LengthStore(tmp_path / FILE_NAME, wall_clock=clock)
    store.start()
    store.observe(snap(13.98))  # type: ignore[arg-type]
    store.close()
    data = json.loads((tmp_path / FILE_NAME).read_text())
    assert data["length_m"] == 13.98 and data["certain"] is True
    clock.t += 42.0
    carried = LengthStore(tmp_path / FILE_NAME, wall_clock=clock).carried(10.0, 25.0)
    assert carried.length_m == 13.98
    assert "the host restarted: 13.98 m carried over" in carried.reason
    assert "42 s before this start" in carried.reason


def test_at_most_once_a_second_and_the_newest_at_stop(tmp_path: Path) -> None:
    path = tmp_path / FILE_NAME
    store = LengthStore(path, min_interval_s=1.0)
    store.start()
    for k in range(100):  # 100 changes at 25 Hz-ish, within well under a second
        store.observe(snap(10.0 + 0.01 * k))  # type: ignore[arg-type]
    wait_for(path, lambda d: True)
    time.sleep(0.3)
    assert store.writes <= 2  # the first at once, the next not before a second has passed
    store.close(snap(11.5))  # type: ignore[arg-type]
    assert json.loads(path.read_text())["length_m"] == 11.5


def test_an_unproven_length_stays_unproven_across_a_restart(tmp_path: Path) -> None:
    path = tmp_path / FILE_NAME
    store = LengthStore(path)
    store.start()
    store.close(snap(12.0, certain=False))  # type: ignore[arg-type]
    carried = LengthStore(path).carried(10.0, 25.0)
    assert carried.length_m == 12.0 and "already unproven" in carried.reason


@pytest.mark.parametrize(
    "text",
    [
        "{not json",
        '{"version": 1, "length_m": NaN, "saved_wall_s": 1}',
        '{"version": 1, "length_m": 30.0, "saved_wall_s": 1}',  # beyond the tether
        '{"version": 1, "length_m": true, "saved_wall_s": 1}',
        '{"version": 2, "length_m": 12.0, "saved_wall_s": 1}',
        "[1, 2]",
        "\xff\xfe",
    ],
)
def test_a_bad_file_is_not_believed(tmp_path: Path, text: str) -> None:
    path = tmp_path / FILE_NAME
    path.write_bytes(text.encode("latin-1"))
    carried = LengthStore(path).carried(10.0, 25.0)
    assert carried.length_m == 10.0 and "no length was saved" in carried.reason


def test_a_write_that_fails_is_counted_and_the_loop_is_not_held(tmp_path: Path) -> None:
    blocked = tmp_path / "not-a-directory"
    blocked.write_text("a file where the data directory should be")
    store = LengthStore(blocked / FILE_NAME)
    store.start()
    t0 = time.perf_counter()
    store.observe(snap(12.0))  # type: ignore[arg-type]
    assert time.perf_counter() - t0 < 0.01  # the tick only hands the value over
    deadline = time.monotonic() + 3.0
    while store.errors == 0:
        assert time.monotonic() < deadline
        time.sleep(0.005)
    store.close()
    assert store.writes == 0 and not math.isnan(store.errors)
    assert threading.active_count() >= 1
