"""The dive view at the four screens a pilot uses (issue 12): the gap instrument and STOP
wholly inside the first screen everywhere, no scrolling at all at 1366x768 and 1024x768,
nothing to scroll sideways on a phone. Screenshots of the dive and setup views at each size go
to test-output/ (one server, one browser for the module)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from app.api.settings import Settings
from tests.api.live_server import free_port, live_server
from tests.browser.conftest import OUT

pytestmark = pytest.mark.browser

OPERATOR = "layout-operator-token-for-tetherctl-browser-tests"
VIEWER = "layout-viewer-token-for-tetherctl-browser-tests-x"
SIZES = [(1920, 1080), (1366, 768), (1024, 768), (390, 844)]
NO_SCROLL = {(1366, 768), (1024, 768)}


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    settings = Settings(
        port=free_port(),
        data_dir=tmp_path_factory.mktemp("layout-data"),
        viewer_enabled=False,
        operator_token=OPERATOR,
        viewer_token=VIEWER,
    )
    with live_server(settings) as base:
        yield base


def inside(box: dict[str, float] | None, w: int, h: int) -> bool:
    return (
        box is not None
        and box["x"] >= 0
        and box["y"] >= 0
        and box["x"] + box["width"] <= w + 0.5
        and box["y"] + box["height"] <= h + 0.5
    )


@pytest.mark.parametrize(("w", "h"), SIZES, ids=[f"{w}x{h}" for w, h in SIZES])
def test_dive_view_fits_the_screen(server: str, browser: Any, w: int, h: int) -> None:
    OUT.mkdir(exist_ok=True)
    context = browser.new_context(viewport={"width": w, "height": h})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.goto(server + f"/?token={OPERATOR}")
    page.wait_for_selector("#link-status.pill-ok", timeout=15000)
    page.wait_for_function("() => document.querySelectorAll('#mode-select option').length > 5")
    page.wait_for_timeout(800)  # plots drawn, hints shown
    for testid in ("gap-instrument", "stop"):
        box = page.get_by_test_id(testid).bounding_box()
        assert inside(box, w, h), (testid, box)
    size = page.evaluate(
        "() => [document.documentElement.scrollWidth, document.documentElement.scrollHeight]"
    )
    assert size[0] <= w, size
    if (w, h) in NO_SCROLL:
        assert size[1] <= h, size
    # the pilot's instruments are on the dive view: length, payout, ROV, mode, feeder state
    for sel in ("#length-value", "#payout", "#rov-speed-value", "#depth-value", "#mode-badge",
                "#feeder-state", "#plot-gap"):  # fmt: skip
        assert page.is_visible(sel), sel
    assert page.inner_text("#feeder-state") in ("BRAKED", "POWERED", "FREE-WHEEL")
    page.screenshot(path=str(OUT / f"dive-{w}x{h}.png"))
    page.click("#tab-setup")
    page.wait_for_selector("#config-panel", state="visible")
    page.wait_for_timeout(300)
    page.screenshot(path=str(OUT / f"setup-{w}x{h}.png"), full_page=True)
    assert inside(page.get_by_test_id("stop").bounding_box(), w, h)
    assert errors == []
    context.close()
