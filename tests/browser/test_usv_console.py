"""The console with the feeder on the simulated USV (`tetherctl demo --usv`, issue 14), in
Debian's Chromium: the USV row appears only when there is a USV; Follow ROV / USV hold go
through the one command door (PUT /usv/follow, lease) and the row shows what the core does;
a viewer's USV buttons are disabled with the reason; without a USV the row stays hidden."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import httpx
import pytest

from tests.api.live_server import free_port
from tests.browser import server_process
from tests.browser.conftest import OUT
from tests.browser.test_pilot_console import OPERATOR, VIEWER, open_console, take_control

pytestmark = pytest.mark.browser


def start(tmp: Any, usv: bool) -> dict[str, Any]:
    port = free_port()
    env = {
        "TETHER_DATA_DIR": str(tmp),
        "TETHER_OPERATOR_TOKEN": OPERATOR,
        "TETHER_VIEWER_TOKEN": VIEWER,
        "TETHER_VIEWER_ENABLED": "false",
        "TETHER_SIM_USV": "true" if usv else "false",
    }
    proc = server_process.start(port, env, tmp / "server.log")
    return {"base": f"http://127.0.0.1:{port}", "proc": proc}


@pytest.fixture(scope="module")
def usv_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    info = start(tmp_path_factory.mktemp("usv-data"), usv=True)
    try:
        yield info
    finally:
        server_process.stop(info["proc"])


def state(server: dict[str, Any]) -> dict[str, Any]:
    r = httpx.get(server["base"] + "/api/v1/state", headers={"Authorization": f"Bearer {VIEWER}"})
    return dict(r.json())


def test_follow_rov_and_hold_from_the_console(usv_server: dict[str, Any], browser: Any) -> None:
    page = open_console(browser, usv_server)
    page.wait_for_selector("#usv-row:not([hidden])", timeout=10000)
    assert "NOT STEERED" in page.inner_text("#usv-state")
    assert "offset" in page.inner_text("#usv-offset")
    take_control(page)
    page.click("#usv-follow-on")
    page.wait_for_function(
        "() => ['HOLDING', 'FOLLOWING'].some((t) =>"
        " document.getElementById('usv-state').textContent.includes(t))",
        timeout=10000,
    )
    assert state(usv_server)["usv_state"] in ("holding", "following")
    assert "USV follow: accepted" in page.inner_text("#message")
    # the ROV drives away: the plan view draws both tracks (north up), the USV follows
    page.fill("#surge-input", "0.5")
    page.fill("#depth-input", "2.0")
    page.click("#drive-go")
    page.wait_for_function(
        "() => { const p = window.tetherctl.plan; return p.rov.length > 10 && p.usv.length > 3"
        " && p.rov[p.rov.length - 1][0] > p.rov[0][0] + 3; }",
        timeout=30000,
    )
    plan = state(usv_server)["plan"]
    assert plan is not None and plan["rov_north_m"] > plan["usv_north_m"]
    page.screenshot(path=str(OUT / "console-usv.png"))
    page.click("#usv-follow-off")
    page.wait_for_function(
        "() => document.getElementById('usv-state').textContent.includes('NOT STEERED')",
        timeout=10000,
    )
    assert state(usv_server)["usv_state"] == "off"
    assert page.errors == []
    page.context.close()


def test_a_viewer_cannot_steer_the_usv(usv_server: dict[str, Any], browser: Any) -> None:
    page = open_console(browser, usv_server, token=VIEWER)
    page.wait_for_selector("#usv-row:not([hidden])", timeout=10000)
    assert page.is_disabled("#usv-follow-on") and page.is_disabled("#usv-follow-off")
    assert "Viewer" in (page.get_attribute("#usv-follow-on", "title") or "")
    page.context.close()


def test_no_usv_no_row(tmp_path: Any, browser: Any) -> None:
    server = start(tmp_path, usv=False)
    try:
        page = open_console(browser, server)
        page.wait_for_function("() => window.tetherctl.framesShown > 25")  # states shown
        assert page.is_hidden("#usv-row")
        r = httpx.put(
            server["base"] + "/api/v1/usv/follow",
            json={"enabled": True},
            headers={"Authorization": f"Bearer {OPERATOR}", "X-Tether-Session": "s1"},
        )
        assert r.status_code == 409 and "no USV" in r.text, r.text
        page.context.close()
    finally:
        server_process.stop(server["proc"])
