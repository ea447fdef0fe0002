"""Shared helpers of the console tests (constants, auth headers, polling)."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from fastapi.testclient import TestClient

from app.api.settings import Settings

OPERATOR = "operator-token-for-the-tetherctl-tests"
VIEWER = "viewer-token-for-the-tetherctl-tests-only"


def auth(token: str, session: str | None = None, name: str | None = None) -> dict[str, str]:
    headers = {"Authorization": f"Bearer {token}"}
    if session:
        headers["X-Tether-Session"] = session
    if name:
        headers["X-Tether-Name"] = name
    return headers


OP = auth(OPERATOR, "op-a", "alice")
OP_B = auth(OPERATOR, "op-b", "bob")
VW = auth(VIEWER, "viewer-1", "victor")


def make_settings(data_dir: Path, **overrides: Any) -> Settings:
    values: dict[str, Any] = {
        "data_dir": data_dir,
        "viewer_enabled": False,
        "operator_token": OPERATOR,
        "viewer_token": VIEWER,
        "lease_timeout_s": 30.0,
        "command_timeout_s": 2.0,
    }
    values.update(overrides)
    return Settings(**values)


def wait_for(predicate: Callable[[], Any], timeout_s: float = 10.0, every_s: float = 0.05) -> Any:
    """Poll until ``predicate()`` is truthy (returns it) or fail after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    last: Any = None
    while time.monotonic() < deadline:
        last = predicate()
        if last:
            return last
        time.sleep(every_s)
    raise AssertionError(f"condition not met within {timeout_s} s (last value {last!r})")


def state(client: TestClient, headers: dict[str, str] = OP) -> dict[str, Any]:
    r = client.get("/api/v1/state", headers=headers)
    assert r.status_code == 200, r.text
    return r.json()  # type: ignore[no-any-return]
