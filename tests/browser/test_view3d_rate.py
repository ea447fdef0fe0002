"""The 3D view never costs telemetry (issue 12, defect 2): in Debian's headless Chromium
(software WebGL) at 1920x1080 with the 3D panel open and on screen, the dive view still renders
>= 20 states per second and a command click reaches the server at once; the view is paused
off-screen and unloaded when collapsed."""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import pytest

from app.api.settings import Settings
from tests.api.live_server import free_port, live_server
from tests.browser.conftest import OUT

pytestmark = pytest.mark.browser

OPERATOR = "view3d-operator-token-for-tetherctl-browser-tests"
VIEWER = "view3d-viewer-token-for-tetherctl-browser-tests-x"


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    settings = Settings(
        port=free_port(),
        viewer_port=free_port(),
        data_dir=tmp_path_factory.mktemp("view3d-data"),
        operator_token=OPERATOR,
        viewer_token=VIEWER,
        scene_rate_hz=10.0,
    )
    with live_server(settings) as base:
        yield base


def rate(page: Any, seconds: float) -> float:
    n0 = page.evaluate("() => window.tetherctl.framesShown")
    t0 = time.monotonic()
    page.wait_for_timeout(seconds * 1000)
    n1 = page.evaluate("() => window.tetherctl.framesShown")
    return (n1 - n0) / (time.monotonic() - t0)


def test_telemetry_rate_with_the_3d_view_on_screen(server: str, browser: Any) -> None:
    OUT.mkdir(exist_ok=True)
    context = browser.new_context(viewport={"width": 1920, "height": 1080})
    page = context.new_page()
    page.goto(server + f"/?token={OPERATOR}")
    page.wait_for_selector("#link-status.pill-ok", timeout=15000)
    page.wait_for_function("() => document.querySelectorAll('#mode-select option').length > 5")
    assert page.is_hidden("#view-panel")  # collapsed until asked for
    base_rate = rate(page, 3.0)

    page.click("#view-toggle")
    page.locator("#view-panel").scroll_into_view_if_needed()
    page.frame_locator("#viewer").locator("canvas").first.wait_for(timeout=30000)
    # the view draws (its websocket is through, the scene moves), then its rate settles
    page.frame_locator("#viewer").get_by_text("tetherctl", exact=True).wait_for(timeout=30000)
    page.wait_for_function("() => window.tetherctl.view3d.drawn > 3", timeout=30000)
    page.wait_for_timeout(6000)  # the governor's 2 s steps
    assert page.inner_text("#view-state").startswith("≤")
    drawn0 = page.evaluate("() => window.tetherctl.view3d.drawn")
    with_view = rate(page, 8.0)
    drawn = page.evaluate("() => window.tetherctl.view3d.drawn") - drawn0
    # a click while the view draws: answered at once
    t0 = time.monotonic()
    with page.expect_response(lambda r: r.url.endswith("/api/v1/stop")) as resp:
        page.click("#stop-btn")
    first = time.monotonic() - t0
    page.wait_for_timeout(500)
    t1 = time.monotonic()
    with page.expect_response(lambda r: r.url.endswith("/api/v1/stop")):
        page.click("#stop-btn")
    second = time.monotonic() - t1
    assert resp.value.status == 200
    page.screenshot(path=str(OUT / "dive-3d-1920x1080.png"))
    print(
        f"\nstates shown/s: {base_rate:.1f} without the 3D view, {with_view:.1f} with it on screen"
        f" (view drew {drawn / 8.0:.2f} frames/s); STOP clicks answered in"
        f" {first * 1000:.0f} and {second * 1000:.0f} ms"
    )
    assert with_view >= 20.0, with_view
    assert drawn >= 1, "the 3D view did not draw while on screen: nothing was measured"
    assert first < 1.0 and second < 1.0, (first, second)

    # off-screen: paused (no drawing)
    page.evaluate("() => window.scrollTo(0, 0)")
    page.evaluate(
        "() => { const b = document.getElementById('view-panel'); b.style.marginTop = '3000px'; }"
    )
    page.wait_for_function("() => document.getElementById('view-state').textContent === 'paused'")
    d0 = page.evaluate("() => window.tetherctl.view3d.drawn")
    page.wait_for_timeout(1500)
    assert page.evaluate("() => window.tetherctl.view3d.drawn") == d0
    page.evaluate("() => { document.getElementById('view-panel').style.marginTop = ''; }")

    # collapsed: unloaded
    page.click("#view-toggle")
    assert page.is_hidden("#view-panel")
    assert page.get_attribute("#viewer", "src") == "about:blank"
    context.close()
