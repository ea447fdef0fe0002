"""The mode badge's colour comes from the core's mode table as /info serves it (issue 19): a
mode whose drive is powered is "auto" (green), hold and release their own, the others "other";
the same in the console and in the Cockpit widget."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import httpx
import pytest

from app.api.settings import Settings
from tests.api.live_server import free_port, live_server

pytestmark = pytest.mark.browser

OPERATOR = "badge-operator-token-for-tetherctl-browser-tests"
VIEWER = "badge-viewer-token-for-tetherctl-browser-tests-xx"
OP = {"Authorization": f"Bearer {OPERATOR}", "X-Tether-Session": "pilot", "X-Tether-Name": "p"}


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    settings = Settings(
        port=free_port(),
        data_dir=tmp_path_factory.mktemp("badge-data"),
        viewer_enabled=False,
        operator_token=OPERATOR,
        viewer_token=VIEWER,
    )
    with live_server(settings) as base:
        yield base


def set_mode(server: str, mode: str) -> None:
    r = httpx.put(server + "/api/v1/mode", json={"mode": mode}, headers=OP, timeout=10)
    assert r.status_code == 200, r.text


def badge(page: Any, mode: str, css: str) -> None:
    page.wait_for_function(
        "([mode, css]) => { const b = document.getElementById('mode-badge');"
        " return b.textContent.toLowerCase() === mode && b.classList.contains(css); }",
        arg=[mode.replace("_", " "), css],
        timeout=10000,
    )


def test_the_badge_follows_the_served_mode_table(server: str, browser: Any) -> None:
    page = browser.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.goto(server + f"/?token={VIEWER}")
    page.wait_for_selector("#link-status.pill-ok", timeout=15000)
    set_mode(server, "hold")
    badge(page, "hold", "mode-hold")
    for mode, css in (("gap", "mode-auto"), ("passive", "mode-other"), ("rov_speed", "mode-auto")):
        set_mode(server, mode)
        badge(page, mode, css)
    set_mode(server, "hold")
    badge(page, "hold", "mode-hold")
    assert errors == []
    page.close()


def test_the_page_reads_the_table_it_is_served(server: str, browser: Any) -> None:
    """A table in which passive were powered: its badge turns "auto" (nothing hard-coded)."""

    def powered_passive(route: Any) -> None:
        info = route.fetch().json()
        for spec in info["mode_specs"]:
            if spec["mode"] == "passive":
                spec["drive"] = "powered"
        route.fulfill(status=200, content_type="application/json", body=json.dumps(info))

    for url in ("/", "/static/widget.html"):
        page = browser.new_page()
        page.route("**/api/v1/info", powered_passive)
        set_mode(server, "passive")
        page.goto(server + f"{url}?token={VIEWER}")
        page.wait_for_selector("#link-status.pill-ok", timeout=15000)
        badge(page, "passive", "mode-auto")
        page.close()
    set_mode(server, "hold")
