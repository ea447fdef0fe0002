"""The schema-driven fuzz of test_fuzz.py for the simulation's routes: they are mounted only
while a simulated runtime runs (issue 19), so their schema is the running console's own
OpenAPI document, not the one of an app without its lifespan. No generated request may
produce a 5xx."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from app.api.settings import Settings
from tests.api.helpers import OPERATOR, VIEWER
from tests.api.live_server import free_port, live_server

HEADERS = {"Authorization": f"Bearer {OPERATOR}", "X-Tether-Session": "fuzz-sim"}


@pytest.fixture(scope="module")
def base(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    s = Settings(
        port=free_port(),
        data_dir=tmp_path_factory.mktemp("fuzz-sim"),
        viewer_enabled=False,
        operator_token=OPERATOR,
        viewer_token=VIEWER,
        command_timeout_s=10.0,
    )
    with live_server(s) as url:
        yield url


@pytest.fixture(scope="module")
def sim_cases(base: str) -> st.SearchStrategy[Any]:
    """Requests generated from the running console's schema, /sim operations only."""
    spec = httpx.get(base + "/openapi.json", timeout=15).json()
    schema = schemathesis.openapi.from_dict(spec).include(path_regex="^/api/v1/sim/")
    operations = [result.ok() for result in schema.get_all_operations()]
    assert len(operations) == 4, [op.path for op in operations]  # rov, current, reset, fault
    return st.one_of([op.as_strategy() for op in operations])


@given(data=st.data())
@settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
def test_no_5xx_from_schema_generated_sim_requests(
    data: st.DataObject, sim_cases: st.SearchStrategy[Any], base: str
) -> None:
    case = data.draw(sim_cases)
    response = case.call(base_url=base, headers=HEADERS, timeout=15)
    assert response.status_code < 500, (case.method, case.path, case.body, response.text)


def test_the_fuzzed_sim_server_is_still_healthy(base: str) -> None:
    r = httpx.get(base + "/api/v1/health", timeout=5)
    assert r.status_code == 200 and r.json()["seq"] > 0
