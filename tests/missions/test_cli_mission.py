"""`tetherctl mission schema|validate|run` (run against the real console app via its client)."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from app.cli.main import main
from app.cli.mission import run_mission
from tests.missions.console_app import OPERATOR, make_app

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "missions"


def test_schema(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["mission", "schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema["title"] == "tetherctl mission"


def test_validate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["mission", "validate", str(EXAMPLES / "linear.json")]) == 0
    assert "6 steps (simulation only)" in capsys.readouterr().out
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"name": "b", "steps": [{"action": "release", "length_m": 0}]}))
    assert main(["mission", "validate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "steps[0] (release).length_m: Input should be greater than 0" in err


def test_run_needs_a_token(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import os

    os.environ.pop("TETHER_OPERATOR_TOKEN", None)
    assert main(["mission", "run", str(EXAMPLES / "linear.json"), "--token", ""]) == 2
    assert "--token: required" in capsys.readouterr().err


def test_run_shows_progress_until_completed(tmp_path: Path) -> None:
    mission = {
        "name": "short",
        "steps": [
            {"action": "set_mode", "mode": "length", "target_length_m": 10.0},
            {"action": "wait", "duration_s": 1.0},
            {"action": "hold"},
        ],
    }
    out = io.StringIO()
    with TestClient(make_app(tmp_path)) as c:
        final = run_mission("", OPERATOR, mission, poll_s=0.1, out=out, client=c)
        lease = c.get("/api/v1/lease", headers={"Authorization": f"Bearer {OPERATOR}"}).json()
    assert final["state"] == "completed" and final["progress"] == 1.0
    lines = out.getvalue().splitlines()
    assert any("step 2/3 wait: waiting" in line for line in lines)
    assert lines[-1].startswith("[########################] 100.0%")
    assert lease["holder_tag"] is None  # the lease was given back
