"""``--json`` wherever a command prints a result: one JSON document on stdout, the same
numbers as the text and the files written; ``bench`` exits 1 when a target is missed."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from app.cli.main import main
from app.evaluation import bench_loop, bench_plant
from app.recording.recorder import Recorder
from tests.recording.snapshots import snapshot

EXAMPLES = Path(__file__).resolve().parent.parent / "examples" / "missions"


def _json(capsys: pytest.CaptureFixture[str], argv: list[str], code: int = 0) -> object:
    assert main(argv) == code
    return json.loads(capsys.readouterr().out)


def test_calibrate_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    signals = [float(s) for s in np.linspace(0.0, 9000.0, 10)]
    rows = "".join(f"{s!r},{1.2 - 5e-5 * s - 2e-9 * s * s!r}\n" for s in signals)
    (tmp_path / "p.csv").write_text("signal,gap_m\n" + rows, encoding="utf-8")
    out = tmp_path / "cal.toml"
    doc = _json(capsys, ["calibrate", "flex", str(tmp_path / "p.csv"), "--out", str(out), "--json"])
    assert isinstance(doc, dict) and doc["out"] == str(out)
    with out.open("rb") as fh:
        assert tomllib.load(fh)["flex_calibration"] == doc["calibration"]
    assert [r["signal_ohm"] for r in doc["residuals"]] == pytest.approx(list(signals))
    assert max(abs(r["residual_m"]) for r in doc["residuals"]) < 1e-9


def test_simulate_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["simulate", "--preset", "section_3_3", "--duration", "1", "--out", str(tmp_path),
            "--no-plot", "--json"]  # fmt: skip
    doc = _json(capsys, argv)
    assert isinstance(doc, dict)
    assert doc["scenario"] == "section_3_3" and doc["plot"] is None
    assert doc["csv"] == str(tmp_path / "plant.csv") and (tmp_path / "plant.csv").is_file()
    assert 0.0 < doc["true_gap_min_m"] <= doc["true_gap_mean_m"] <= doc["true_gap_max_m"]
    assert doc["deployed_length_start_m"] == doc["deployed_length_end_m"]  # braked feeder


def test_evaluate_json_is_the_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["evaluate", "--out", str(tmp_path), "--trajectories", "linear", "--modes", "gap",
            "--jobs", "1", "--no-figures", "--quiet", "--json"]  # fmt: skip
    doc = _json(capsys, argv)
    assert doc == json.loads((tmp_path / "report.json").read_text())
    assert isinstance(doc, dict) and list(doc["runs"]["linear"]) == ["gap"]


def test_runs_export_and_plot_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rec = Recorder(tmp_path, plant_kind="sim", loop_hz=100.0, label="json")
    rec.start()
    for k in range(50):
        rec.record(snapshot(k))
    rec.close()
    base = ["runs", "--data-dir", str(tmp_path)]
    csv = tmp_path / "r.csv"
    doc = _json(capsys, [*base, "export", "latest", "-o", str(csv), "--json"])
    assert doc == {"run_id": 1, "ticks": 50, "format": "csv", "path": str(csv)} and csv.is_file()
    png = tmp_path / "r.png"
    doc = _json(capsys, [*base, "plot", "1", "-o", str(png), "--json"])
    assert doc == {"run_id": 1, "ticks": 50, "path": str(png)} and png.is_file()


def test_mission_validate_json(capsys: pytest.CaptureFixture[str]) -> None:
    path = EXAMPLES / "linear.json"
    doc = _json(capsys, ["mission", "validate", str(path), "--json"])
    name = json.loads(path.read_text())["name"]
    assert doc == {"file": str(path), "valid": True, "name": name, "steps": 6, "sim_only": True}


def test_bench_loop_json_and_exit_code(capsys: pytest.CaptureFixture[str]) -> None:
    # 25 Hz has no target (the jitter target is at 100 Hz): met, exit 0
    doc = _json(capsys, ["bench", "loop", "--duration", "0.4", "--rates", "25", "--json"])
    assert isinstance(doc, dict) and doc["rates"]["25"]["target_met"] is True
    assert doc["rates"]["25"]["runtime"]["ticks"] > 0


def test_targets_met_follows_the_numbers() -> None:
    loop = {"rates": {"25": {"target_met": True}, "100": {"target_met": True}}}
    assert bench_loop.targets_met(loop)
    loop["rates"]["100"]["target_met"] = False
    assert not bench_loop.targets_met(loop)
    plant = {name: {"target_met_cpu": True} for name in ("evaluation", "stress", "usv_waves")}
    assert bench_plant.targets_met(plant)
    for name in plant:
        plant[name]["target_met_cpu"] = False
        assert not bench_plant.targets_met(plant), name
        plant[name]["target_met_cpu"] = True


def test_mission_run_json_with_the_bar_on_stderr(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from tests.api.helpers import make_settings
    from tests.api.live_server import free_port, live_server

    operator = "operator-token-for-the-mission-json-test"  # 40 characters
    viewer = "viewer-token-for-the-mission-json-test.."
    settings = make_settings(
        tmp_path / "data", operator_token=operator, viewer_token=viewer, port=free_port()
    )
    mission = tmp_path / "m.json"
    steps = [{"action": "wait", "duration_s": 0.5}, {"action": "hold"}]
    mission.write_text(json.dumps({"name": "short", "steps": steps}), encoding="utf-8")
    with live_server(settings) as url:
        argv = ["mission", "run", str(mission), "--url", url, "--token", operator,
                "--poll", "0.1", "--json"]  # fmt: skip
        code = main(argv)
    captured = capsys.readouterr()
    assert code == 0, captured.err
    final = json.loads(captured.out)
    assert final["state"] == "completed" and final["progress"] == 1.0
    assert "[########################] 100.0%" in captured.err  # tqdm, on stderr
