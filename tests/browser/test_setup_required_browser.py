"""A console started for hardware before its rig file exists (the BlueOS image's first start,
issue 11) says so on the page, prominently and in the API's own words (the rig file to write,
or the simulated plant to choose); STOP stays."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from app.api.settings import Settings
from tests.api.live_server import free_port, live_server
from tests.browser.conftest import OUT

pytestmark = pytest.mark.browser

OPERATOR = "setup-operator-token-for-tetherctl-browser-tests"
VIEWER = "setup-viewer-token-for-tetherctl-browser-tests-xx"


@pytest.fixture(scope="module")
def console(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    data = tmp_path_factory.mktemp("setup-data")
    rig = Path(data) / "rig.toml"  # not there yet
    settings = Settings(
        port=free_port(),
        data_dir=data,
        plant="hardware",
        rig_config=rig,
        viewer_enabled=False,
        operator_token=OPERATOR,
        viewer_token=VIEWER,
    )
    with live_server(settings) as base:
        yield {"base": base, "rig": rig}


def test_no_hardware_configured_is_shown(console: dict[str, Any], browser: Any) -> None:
    context = browser.new_context(viewport={"width": 1366, "height": 768})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.goto(f"{console['base']}/?token={OPERATOR}")
    banner = page.locator("#setup-banner")
    banner.wait_for(state="visible", timeout=15000)
    text = banner.inner_text()
    assert "no hardware configured" in text.lower(), text
    assert str(console["rig"]) in text, text
    assert page.locator("#sim-banner").is_hidden()
    assert page.locator("[data-testid=stop]").is_visible()
    OUT.mkdir(exist_ok=True)
    page.screenshot(path=str(OUT / "setup-required-1366x768.png"))
    assert errors == []
    context.close()
