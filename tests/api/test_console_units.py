"""Console pieces on their own: tokens, control lease, audit log, settings, config store,
state mapping, the 3D view's geometry (against hand computations)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from app.api.auth import (
    AuditLog,
    ControlLease,
    LeaseError,
    Principal,
    Role,
    TokenAuthority,
    session_tag,
)
from app.api.deps import ConfigStore
from app.api.errors import VersionConflict
from app.api.schemas import find_non_finite, plain
from app.api.settings import Settings, load_settings
from app.scene3d import estimated_v, to_view, yaw_to_wxyz
from controller.commands import Mode


class ManualClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def who(session: str, role: Role = Role.OPERATOR) -> Principal:
    return Principal(role, session, f"name-{session}")


def test_tokens_map_to_roles_and_reject_others() -> None:
    auth = TokenAuthority("operator-secret", "viewer-secret")
    assert auth.role_of("operator-secret") is Role.OPERATOR
    assert auth.role_of("viewer-secret") is Role.VIEWER
    assert auth.role_of("operator-secre") is None
    assert auth.role_of("") is None
    assert auth.role_of(None) is None
    with pytest.raises(ValueError):
        TokenAuthority("same-token", "same-token")


def test_lease_is_exclusive_and_expires_only_when_silent() -> None:
    clock = ManualClock()
    lease = ControlLease(timeout_s=5.0, clock=clock)
    a, b = who("a"), who("b")
    lease.ensure(a)
    with pytest.raises(LeaseError) as err:
        lease.ensure(b)
    assert err.value.holder is not None and err.value.holder.session == "a"
    assert lease.request(b).requested_by == "name-b"
    clock.t += 4.9
    lease.touch(a)  # the holder's websocket spoke
    clock.t += 4.9
    assert lease.expire() is None  # 4.9 s silent < 5 s
    clock.t += 0.2
    expired = lease.expire()
    assert expired is not None and expired.session == "a"
    assert lease.view().holder_tag is None and lease.view().requested_by is None
    lease.ensure(b)
    assert lease.holder() is not None and lease.holder().session == "b"  # type: ignore[union-attr]


def test_lease_force_takeover_and_release() -> None:
    lease = ControlLease(timeout_s=5.0, clock=ManualClock())
    a, b = who("a"), who("b")
    lease.acquire(a)
    lease.acquire(b, force=True)
    assert lease.view().holder_tag == session_tag("b")
    assert lease.release(a) is False  # not a's to give back
    assert lease.release(b) is True
    assert lease.view().holder_tag is None


def test_touch_of_another_session_does_not_keep_the_lease(tmp_path: Path) -> None:
    clock = ManualClock()
    lease = ControlLease(timeout_s=1.0, clock=clock)
    lease.ensure(who("a"))
    clock.t += 0.8
    lease.touch(who("b"))
    clock.t += 0.3
    assert lease.expire() is not None


def test_audit_log_lines_are_json_with_who_what_when(tmp_path: Path) -> None:
    log = AuditLog(tmp_path / "sub" / "audit.jsonl")
    log.record(who("s1"), "mode", {"mode": Mode.LENGTH}, True, 200)
    log.record(who("s2", Role.VIEWER), "PUT /api/v1/mode", None, False, 403, "viewer")
    lines = (tmp_path / "sub" / "audit.jsonl").read_text().splitlines()
    assert len(lines) == 2
    first, second = (json.loads(x) for x in lines)
    assert first["action"] == "mode" and first["body"] == {"mode": "length"}
    assert first["accepted"] is True and first["role"] == "operator" and first["session"] == "s1"
    assert second["accepted"] is False and second["status"] == 403 and second["role"] == "viewer"
    assert first["time"].endswith("Z") and first["wall_time_s"] > 1.6e9
    assert log.tail(1) == [second]


def test_settings_defaults_bounds_env_and_toml(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    s = Settings()
    assert s.host == "127.0.0.1" and s.port == 8000 and s.ws_rate_hz == 25.0
    for bad in (
        {"port": 0},
        {"ws_rate_hz": math.nan},
        {"ws_rate_hz": math.inf},
        {"lease_timeout_s": 0.1},
        {"plant": "boat"},
        {"unknown": 1},
        {"operator_token": "short"},
        {"operator_token": "x" * 10, "viewer_token": "x" * 10},
    ):
        with pytest.raises(ValidationError):
            Settings(**bad)  # type: ignore[arg-type]
    toml = tmp_path / "console.toml"
    toml.write_text("port = 9001\nws_rate_hz = 10.0\nviewer_port = 9002\n")
    monkeypatch.setenv("TETHER_VIEWER_PORT", "9100")
    loaded = load_settings(toml, loop_hz=50.0)
    assert (loaded.port, loaded.ws_rate_hz, loaded.viewer_port, loaded.loop_hz) == (
        9001,
        10.0,
        9100,
        50.0,
    )  # file < environment < explicit
    with pytest.raises(FileNotFoundError):
        load_settings(tmp_path / "missing.toml")
    tokens = Settings().with_tokens()
    assert tokens.operator_token is not None and tokens.viewer_token is not None
    assert tokens.operator_token.get_secret_value() != tokens.viewer_token.get_secret_value()
    assert "token=abc" in tokens.console_url("abc")


def test_config_store_is_versioned_and_atomic(tmp_path: Path) -> None:
    store = ConfigStore(tmp_path / "cfg.json")
    assert store.load() == (0, None)
    store.save(1, {"a": 1.5})
    store.check_version(1)
    with pytest.raises(VersionConflict):
        store.check_version(0)
    again = ConfigStore(tmp_path / "cfg.json")
    assert again.load() == (1, {"a": 1.5})
    with pytest.raises(ValueError):
        store.save(2, {"a": math.nan})  # never persisted
    assert again.load() == (1, {"a": 1.5})
    assert [p.name for p in tmp_path.iterdir()] == ["cfg.json"]  # no temp file left
    assert os.stat(tmp_path / "cfg.json").st_size > 0


def test_non_finite_finder_and_plain() -> None:
    assert find_non_finite({"a": [1.0, {"b": math.inf}]}) == ("a", 1, "b")
    assert find_non_finite({"a": [1.0, 2]}) is None
    assert plain({"m": Mode.GAP, "v": (1.0, math.nan)}) == {"m": "gap", "v": [1.0, None]}
    assert plain(SimpleNamespace()).startswith("namespace")


@given(st.floats(0.0, 1.2), st.floats(-5, 5), st.floats(-5, 0))
def test_estimated_v_has_the_measured_gap_and_arms_of_ell(gap: float, x: float, z: float) -> None:
    v = estimated_v(gap, np.array([x, 0.0, z]), arm_length_m=0.6)
    b1, ballast, b2 = v
    assert math.isclose(float(np.linalg.norm(b2 - b1)), gap, abs_tol=1e-9)
    assert math.isclose(float(np.linalg.norm(ballast - b1)), 0.6, abs_tol=1e-9)
    assert math.isclose(float(np.linalg.norm(ballast - b2)), 0.6, abs_tol=1e-9)
    assert ballast[2] <= b1[2] + 1e-12  # the ballast hangs below the buoys


def test_estimated_v_hand_value() -> None:
    # gap 0.72 m, ell 0.6 m: half gap 0.36, drop sqrt(0.36 - 0.1296) = 0.48 m
    v = estimated_v(0.72, np.zeros(3), arm_length_m=0.6)
    assert np.allclose(v, [[-0.36, 0, 0], [0, 0, -0.48], [0.36, 0, 0]])


def test_view_frame_flips_y_and_z_and_heading() -> None:
    assert np.allclose(to_view([1.0, 2.0, 3.0]), [[1.0, -2.0, -3.0]])
    w, x, y, z = yaw_to_wxyz(math.pi / 2)  # plant: right turn (z down) -> view: -90 deg about z up
    assert math.isclose(w, math.cos(-math.pi / 4)) and math.isclose(z, math.sin(-math.pi / 4))
    assert x == 0.0 and y == 0.0


def test_gap_table_cache_round_trips_and_survives_corruption(tmp_path: Path) -> None:
    from app.api.main import cached_gap_table
    from controller.params import VSystemParams
    from controller.vsystem import GapSpeedTable

    params = VSystemParams()
    first = cached_gap_table(params, tmp_path)
    files = list(tmp_path.glob("gap-table-*.json"))
    assert len(files) == 1
    again = cached_gap_table(params, tmp_path)
    assert again == first and isinstance(again, GapSpeedTable)
    files[0].write_text("{not json")
    assert cached_gap_table(params, tmp_path) == first  # recomputed, not crashed
    other = cached_gap_table(VSystemParams(arm_length_m=0.5), tmp_path)
    assert other != first and len(list(tmp_path.glob("gap-table-*.json"))) == 2
