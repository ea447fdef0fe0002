"""/info serves the core's mode table (controller/mode_table.py): the operator's mode list is
the table's (release is a command of its own), and every row as it is."""

from __future__ import annotations

from fastapi.testclient import TestClient

from controller.commands import Mode
from controller.mode_table import MODES
from tests.api.helpers import VW


def test_info_serves_the_mode_table(client: TestClient) -> None:
    info = client.get("/api/v1/info", headers=VW).json()
    assert info["modes"] == [s.mode.value for s in MODES.values() if s.operator]
    assert "release" not in info["modes"] and "gap" in info["modes"]
    served = {row["mode"]: row for row in info["mode_specs"]}
    assert set(served) == {m.value for m in Mode}
    for mode, spec in MODES.items():
        assert served[mode.value] == {
            "mode": mode.value,
            "drive": spec.drive.value,
            "outer": spec.outer.value,
            "gap_target": spec.gap_target.value,
            "gap": spec.gap.value,
            "vehicle": spec.vehicle.value,
            "length": spec.length.value,
            "auto_release": spec.auto_release,
            "operator": spec.operator,
            "summary": spec.summary,
        }
    # the page colours these "auto" (the hard-coded list it had, and release, its own badge)
    powered = {m for m, row in served.items() if row["drive"] == "powered"}
    assert powered == {"gap", "length", "release", "rov_speed", "gap_pd", "hybrid"}
