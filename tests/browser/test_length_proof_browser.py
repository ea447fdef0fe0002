"""Issue 20 in the console: over a real rig (the feeder board emulator on a pty, the serial
driver, a console with a data directory) the deployed length starts unproven; the dive view
says NOT PROVEN next to the length, and the setup view's Confirm proves it (an operator, through
the lease and the audit); a viewer's buttons are disabled."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import expect

from app.api.settings import Settings
from controller.params import FeederParams
from hardware.emulators.feeder_board import FeederBoardEmulator, PtyPort, SimpleFeederMotor
from tests.api.live_server import free_port, live_server
from tests.browser.conftest import OUT
from tests.hardware.conftest import free_udp_port

pytestmark = pytest.mark.browser

OPERATOR = "length-operator-token-for-tetherctl-browser-tests"
VIEWER = "length-viewer-token-for-tetherctl-browser-tests-xx"


@pytest.fixture(scope="module")
def console(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    data = Path(tmp_path_factory.mktemp("length-data"))
    pty = PtyPort()
    board = FeederBoardEmulator(pty, SimpleFeederMotor(FeederParams())).start()
    rig = data / "rig.toml"
    rig.write_text(
        f'[feeder]\nport = "{pty.path}"\n'
        f'[vehicle]\nmavlink = "udpin:127.0.0.1:{free_udp_port()}"\n'
        "[controller]\ninitial_length_m = 10.0\n",
        encoding="utf-8",
    )
    settings = Settings(
        port=free_port(),
        data_dir=data,
        plant="hardware",
        rig_config=rig,
        viewer_enabled=False,
        operator_token=OPERATOR,
        viewer_token=VIEWER,
    )
    try:
        with live_server(settings) as base:
            yield base
    finally:
        board.stop()
        pty.close()


def test_an_unproven_length_is_shown_and_confirmed_from_the_setup_view(
    console: str, browser: Any
) -> None:
    context = browser.new_context(viewport={"width": 1366, "height": 768})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.goto(f"{console}/?token={OPERATOR}")
    badge = page.locator("#length-proof")
    badge.wait_for(state="visible", timeout=20000)
    assert badge.inner_text() == "NOT PROVEN"
    page.click("#tab-setup")
    state = page.locator("#length-proof-state")
    state.wait_for(state="visible")
    page.wait_for_function(
        "document.getElementById('length-proof-state').textContent === 'NOT PROVEN'"
    )
    OUT.mkdir(exist_ok=True)
    page.screenshot(path=str(OUT / "length-not-proven-1366x768.png"))
    page.click("#length-confirm")
    expect(state).to_have_text("proven", timeout=10000)
    assert "accepted" in page.locator("#length-message").inner_text()
    page.click("#tab-dive")
    badge.wait_for(state="hidden", timeout=5000)
    assert errors == []
    context.close()


def test_a_viewer_cannot_prove_the_length(console: str, browser: Any) -> None:
    context = browser.new_context(viewport={"width": 1366, "height": 768})
    page = context.new_page()
    page.goto(f"{console}/?token={VIEWER}")
    page.locator("#readonly-reason").wait_for(state="visible", timeout=20000)
    page.click("#tab-setup")
    assert page.locator("#length-confirm").is_disabled()
    assert page.locator("#length-set").is_disabled()
    context.close()
