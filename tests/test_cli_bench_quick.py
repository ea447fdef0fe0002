"""``tetherctl bench plant|loop --quick`` (issue 18): short values for the options left at their
defaults, and an exit code that does not judge targets (a missed target exits 1 without
``--quick``, 0 with it). The measuring functions are replaced by fakes: no timing here."""

from __future__ import annotations

from typing import Any

import pytest

from app.cli.bench import QUICK_NOTE, exit_code
from app.cli.main import main
from app.evaluation import bench_loop, bench_plant


@pytest.fixture
def calls(monkeypatch: pytest.MonkeyPatch) -> list[tuple[str, tuple[Any, ...]]]:
    """Both benchmarks replaced by fakes that record their arguments and miss every target."""
    seen: list[tuple[str, tuple[Any, ...]]] = []

    def fake_plant(*args: Any, **_kw: Any) -> dict[str, Any]:
        seen.append(("plant", args))
        return {name: {"target_met_cpu": False} for name in bench_plant.PLANT_TARGETS_RTF}

    def fake_loop(*args: Any, **_kw: Any) -> dict[str, Any]:
        seen.append(("loop", args))
        return {"rates": {"100": {"target_met": False}}}

    monkeypatch.setattr(bench_plant, "bench_plant", fake_plant)
    monkeypatch.setattr(bench_loop, "bench_loop", fake_loop)
    return seen


def test_a_missed_target_fails_only_without_quick(
    calls: list[tuple[str, tuple[Any, ...]]], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["bench", "plant"]) == 1
    assert main(["bench", "loop"]) == 1
    assert QUICK_NOTE not in capsys.readouterr().out
    assert main(["bench", "plant", "--quick"]) == 0
    assert main(["bench", "loop", "--quick"]) == 0
    assert capsys.readouterr().out.count(QUICK_NOTE) == 2
    # the short values, and the full defaults without --quick
    assert [c[1][:2] for c in calls if c[0] == "plant"] == [(20.0, 3), (2.0, 1)]
    assert [c[1][0] for c in calls if c[0] == "loop"] == [20.0, 2.0]


def test_quick_keeps_explicit_options_and_json_stdout(
    calls: list[tuple[str, tuple[Any, ...]]], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["bench", "plant", "--quick", "--duration", "5", "--json"]) == 0
    captured = capsys.readouterr()
    assert captured.out.lstrip().startswith("{") and QUICK_NOTE not in captured.out
    assert QUICK_NOTE in captured.err
    assert calls[-1][1][:2] == (5.0, 1)


def test_exit_code_policy() -> None:
    assert (exit_code(True, False), exit_code(False, False)) == (0, 1)
    assert (exit_code(True, True), exit_code(False, True)) == (0, 0)
