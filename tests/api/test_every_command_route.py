"""Every route that can change anything (every POST/PUT/PATCH/DELETE the console declares, the
simulation's reset included) refuses a caller without a token (401) and a viewer (403), and
nothing a viewer sent is accepted. Only STOP and the 3D view's ticket are a viewer's."""

from __future__ import annotations

import json
import re
from typing import Any

from fastapi.testclient import TestClient

from tests.api.helpers import OP, VW, state

VIEWER_MAY = {("POST", "/api/v1/stop"), ("POST", "/api/v1/viewer/ticket")}
WRITES = ("post", "put", "patch", "delete")


def _command_routes(client: TestClient) -> list[tuple[str, str]]:
    spec = client.get("/openapi.json").json()
    out = []
    for path, item in spec["paths"].items():
        for method in item:
            if method in WRITES:
                out.append((method.upper(), re.sub(r"\{[^}]+\}", "1", path)))
    return sorted(out)


def test_no_token_and_viewer_are_refused_on_every_command_route(client: TestClient) -> None:
    routes = _command_routes(client)
    assert ("POST", "/api/v1/sim/reset") in routes and len(routes) >= 15, routes
    before = state(client, OP)
    wrong: list[Any] = []
    for method, path in routes:
        r = client.request(method, path, json={})
        if r.status_code != 401:
            wrong.append(("no token", method, path, r.status_code))
        if (method, path) in VIEWER_MAY:
            continue
        r = client.request(method, path, json={}, headers=VW)
        if r.status_code != 403:
            wrong.append(("viewer", method, path, r.status_code, r.text[:120]))
    assert wrong == []
    after = state(client, OP)
    assert (after["mode"], after["target_length_m"]) == (before["mode"], before["target_length_m"])
    audit = client.app.state.console.audit.path  # type: ignore[attr-defined]
    entries = [json.loads(x) for x in audit.read_text().splitlines()] if audit.exists() else []
    assert [e for e in entries if e["accepted"] and e["role"] == "viewer"] == []
