"""The dashboard in real headless Chromium (Debian's /usr/bin/chromium driven by Playwright)
against uvicorn over the real simulated runtime: login URL, live gap as the simulated ROV
moves, length mode, STOP, an armed-and-confirmed release, the viewer role, the 3D view (through
the console's port), and
the "backend gone" display. Screenshots go to test-output/."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from app.api.settings import Settings
from tests.api.live_server import free_port, live_server
from tests.browser.conftest import OUT

pytestmark = pytest.mark.browser


OPERATOR = "browser-operator-token-for-tetherctl-tests"
VIEWER = "browser-viewer-token-for-tetherctl-tests"


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    settings = Settings(
        port=free_port(),
        viewer_port=free_port(),
        data_dir=tmp_path_factory.mktemp("console-data"),
        operator_token=OPERATOR,
        viewer_token=VIEWER,
        release_confirm_s=2.0,
        scene_rate_hz=10.0,
        lease_timeout_s=10.0,
    )
    with live_server(settings) as base:
        yield {"base": base, "settings": settings}


def js_state(page: Any, key: str) -> Any:
    return page.evaluate(f"() => window.tetherctl.state && window.tetherctl.state.{key}")


def wait_state(page: Any, condition: str, timeout_s: float = 20.0) -> None:
    """Wait until ``condition`` (JS over ``s``, the newest state) holds."""
    page.wait_for_function(
        "() => { const s = window.tetherctl && window.tetherctl.state; "
        f"return !!s && ({condition}); }}",
        timeout=timeout_s * 1000,
    )


def test_operator_console_end_to_end(server: dict[str, Any], browser: Any) -> None:
    OUT.mkdir(exist_ok=True)
    context = browser.new_context(viewport={"width": 1400, "height": 1300})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.goto(server["base"] + f"/?token={OPERATOR}")
    page.wait_for_selector("#link-status.pill-ok", timeout=15000)
    assert "token=" not in page.url  # stripped from the address bar, as Jupyter does
    page.wait_for_selector("#sim-banner", state="visible")
    assert page.inner_text("#sim-banner") == "SIMULATION"
    assert page.inner_text("#role") == "operator"
    page.wait_for_function("() => document.querySelectorAll('#mode-select option').length > 5")

    # take the control lease, then drive the simulated ROV: the gap value changes
    page.fill("#operator-name", "ada")
    page.press("#operator-name", "Enter")
    page.click("#lease-take")
    page.wait_for_selector("#lease-release:not([hidden])")
    assert "you" in page.inner_text("#lease-status")

    # the demo starts a few metres out, below the maximum length, without a length alarm
    start = page.evaluate("() => window.tetherctl.state")
    assert start["length_m"] < 20.0, start["length_m"]
    assert all(a["code"] != "length_max" for a in start["alarms"]), start["alarms"]
    page.select_option("#mode-select", "gap")
    page.click("#apply-mode")
    wait_state(page, "s.mode === 'gap'")
    wait_state(page, "s.gap_m !== null")
    gap0 = float(page.inner_text("#gap-value"))
    page.fill("#surge-input", "0.3")
    page.fill("#depth-input", "1.0")
    page.click("#drive-go")
    wait_state(page, f"s.gap_m !== null && Math.abs(s.gap_m - {gap0}) > 0.05", 30)
    gap1 = float(page.inner_text("#gap-value"))
    assert abs(gap1 - gap0) > 0.04
    page.fill("#surge-input", "0")
    page.click("#drive-go")

    # length mode converges to its target
    length0 = js_state(page, "length_m")
    target = round(length0 - 1.5, 1)
    page.select_option("#mode-select", "length")
    page.fill("#target-length", str(target))
    page.click("#apply-mode")
    wait_state(page, f"s.mode === 'length' && Math.abs(s.length_m - {target}) < 0.03", 30)
    assert abs(float(page.inner_text("#length-value")) - target) < 0.04
    assert abs(float(page.inner_text("#target-length-value")) - target) < 1e-6

    # STOP: feeder to hold
    page.click("#stop-btn")
    wait_state(page, "s.mode === 'hold'")

    # an armed release that is not confirmed expires
    page.click("#release-arm")
    assert page.is_visible("#release-confirm")
    page.wait_for_selector("#release-confirm", state="hidden", timeout=5000)
    assert "disarmed" in page.inner_text("#message")

    # arm, confirm: the length grows by the requested amount, then back to hold
    before = js_state(page, "length_m")
    page.fill("#release-length", "1.0")
    page.fill("#release-speed", "0.4")
    page.click("#release-arm")
    page.click("#release-confirm")
    wait_state(page, "s.mode === 'release'", 5)
    wait_state(page, "s.mode === 'hold'", 20)
    wait_state(page, "Math.abs(s.feeder_speed_m_s) < 0.01", 5)
    grown = js_state(page, "length_m") - before
    assert abs(grown - 1.0) < 0.05, grown

    # the configuration editor (setup view): load, change a gain, save (versioned, applied,
    # persisted)
    page.click("#tab-setup")
    page.click("#config-load")
    page.wait_for_selector("#config-form input")
    page.fill('#config-form input[data-path=\'["gains","gap_kp_1_s"]\']', "2.5")
    page.click("#config-save")
    page.wait_for_function(
        "() => document.getElementById('setup-message').textContent"
        ".includes('config saved (version 1)')"
    )
    got = httpx.get(
        server["base"] + "/api/v1/config", headers={"Authorization": f"Bearer {VIEWER}"}
    ).json()
    assert got["version"] == 1 and got["config"]["gains"]["gap_kp_1_s"] == 2.5

    # a minimum length just above the deployed one: the length_min alarm is listed with its
    # time; acknowledge it (shared, stays)
    low = round(js_state(page, "length_m") + 0.2, 1)
    page.fill('#config-form input[data-path=\'["limits","min_length_m"]\']', str(low))
    page.click("#config-save")
    page.click("#tab-dive")
    # other alarms (gap_out_of_range while the length settles) may come and go: act on this one
    page.wait_for_selector("#alarms li[data-code=length_min] button.ack", timeout=10000)
    page.click("#alarms li[data-code=length_min] button.ack")
    try:
        page.wait_for_function(
            "() => (document.querySelector('#alarms li[data-code=length_min]')"
            " || {textContent: ''}).textContent.includes('ack: ada')"
        )
    except Exception as exc:
        raise AssertionError(
            f"alarms: {page.inner_text('#alarms')!r}; message: {page.inner_text('#message')!r}"
        ) from exc

    # plots and values are live; screenshot of the console
    assert page.locator(".uplot").count() == 4
    page.wait_for_timeout(500)
    page.screenshot(path=str(OUT / "console.png"), full_page=True)
    assert errors == []
    context.close()


def test_viewer_token_cannot_command(server: dict[str, Any], browser: Any) -> None:
    """A viewer's command controls are disabled with the reason shown: nothing is sent, so
    nothing is refused after the click (issue 12, defect 8)."""
    context = browser.new_context()
    page = context.new_page()
    forbidden: list[str] = []
    page.on("response", lambda r: forbidden.append(r.url) if r.status == 403 else None)
    page.goto(server["base"] + f"/?token={VIEWER}")
    page.wait_for_selector("#link-status.pill-ok", timeout=15000)
    assert page.inner_text("#role") == "viewer"
    assert page.is_disabled("#lease-take")
    page.wait_for_function("() => document.querySelectorAll('#mode-select option').length > 5")
    mode_before = js_state(page, "mode")
    assert page.is_disabled("#mode-select") and page.is_disabled("#apply-mode")
    assert page.is_disabled("#release-arm")
    assert "read only" in page.inner_text("#readonly-reason")
    page.click("#apply-mode", force=True)
    page.click("#release-arm", force=True)
    page.wait_for_timeout(300)
    assert page.is_hidden("#release-confirm")
    assert js_state(page, "mode") == mode_before
    assert forbidden == []
    context.close()


def test_3d_view_renders_through_the_console(server: dict[str, Any], browser: Any) -> None:
    """The dashboard's frame loads the view from the console's own port (/viewer/) with a
    single-use ticket, never a token; viser's panel shows the loop's status and no control.
    At the dashboard's real size (1920x1080, software WebGL: the frame at reduced resolution)
    nothing of viser's own covers the scene: its software-WebGL notice is hidden (the panel's
    pill says it), its text panel is minimized to a bar in the bottom-left corner."""
    OUT.mkdir(exist_ok=True)
    context = browser.new_context(viewport={"width": 1920, "height": 1080})
    page = context.new_page()
    page.goto(server["base"] + f"/?token={VIEWER}")
    page.wait_for_selector("#link-status.pill-ok", timeout=15000)
    page.click("#view-toggle")  # collapsed until asked for
    page.wait_for_function("() => document.getElementById('viewer').src.includes('ticket=')")
    src = page.get_attribute("#viewer", "src") or ""
    assert src.startswith(server["base"] + "/viewer/?ticket=")
    assert VIEWER not in src and OPERATOR not in src
    page.locator("#view-panel").scroll_into_view_if_needed()
    view = page.frame_locator("#viewer")
    view.locator("canvas").first.wait_for(timeout=30000)
    view.get_by_text("tetherctl", exact=True).wait_for(timeout=30000)  # the websocket is through
    for label in ("STOP", "GAP", "LENGTH", "HOLD", "SET COMPARISON MODE"):
        assert view.get_by_role("button", name=label, exact=True).count() == 0, label
    frame = next(f for f in page.frames if "/viewer/" in f.url)
    assert frame.url.startswith(server["base"] + "/viewer/") and "ticket=" not in frame.url
    page.wait_for_function("() => window.tetherctl.view3d.drawn > 6", timeout=30000)
    # viser's desktop layout (its phone layout is a bottom sheet over the scene)
    width = frame.evaluate("() => window.innerWidth")
    assert width >= 576, width
    covers = frame.evaluate(
        """() => [...document.querySelectorAll('.mantine-Notification-root, .mantine-Paper-root')]
            .filter((e) => e.getClientRects().length && getComputedStyle(e).visibility !== 'hidden')
            .map((e) => { const r = e.getBoundingClientRect();
              return [e.className, r.left / innerWidth, r.top / innerHeight,
                      r.right / innerWidth, r.bottom / innerHeight]; })"""
    )
    assert not [c for c in covers if "Notification" in c[0]], covers  # the notice is hidden
    for _cls, left, top, right, bottom in covers:  # the panel: a bar in the bottom-left corner
        assert left >= 0.0 and right <= 0.4 and top >= 0.75 and bottom <= 1.0, covers
    assert page.is_visible("#view-soft")  # software WebGL, said by the dashboard instead
    page.wait_for_timeout(4000)  # the labels' glyphs are drawn a few (bounded) frames later
    page.locator("#view-panel").screenshot(path=str(OUT / "scene3d.png"), animations="disabled")
    assert (OUT / "scene3d.png").stat().st_size > 10_000
    context.close()


def test_a_3d_toggle_before_info_answered_is_kept(server: dict[str, Any], browser: Any) -> None:
    """The CI run that failed: the pilot (the test) clicked the 3D toggle once the link was
    live but before /info had answered; the click was dropped (the view's URL was unknown) and
    the view never opened. /info held back 2 s here: the click is kept and applied."""
    context = browser.new_context()
    page = context.new_page()
    held: list[Any] = []
    page.route("**/api/v1/info", held.append)  # answered only when the test lets it go
    page.goto(server["base"] + f"/?token={VIEWER}")
    page.wait_for_selector("#link-status.pill-ok", timeout=15000)
    page.wait_for_function("() => true")  # let the page run
    assert held, "the page did not ask for /info"
    page.click("#view-toggle")  # /info not answered yet
    held[0].continue_()
    page.wait_for_function(
        "() => document.getElementById('viewer').src.includes('ticket=')", timeout=20000
    )
    assert page.is_visible("#view-panel")
    context.close()


def test_backend_gone_is_shown(browser: Any, tmp_path: Path) -> None:
    settings = Settings(
        port=free_port(),
        data_dir=tmp_path,
        viewer_enabled=False,
        operator_token=OPERATOR,
        viewer_token=VIEWER,
    )
    page = browser.new_page()
    with live_server(settings) as base:
        page.goto(base + f"/?token={OPERATOR}")
        page.wait_for_selector("#link-status.pill-ok", timeout=15000)
    # the server is gone: the page says so and retries with back-off
    page.wait_for_selector("#gone:not([hidden])", timeout=20000)
    assert "Backend gone" in page.inner_text("#gone")
    assert page.inner_text("#link-status") in ("offline", "connecting…")
    page.close()
