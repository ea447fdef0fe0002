"""The Cockpit widget page (issue 12): compact gap instrument, length, mode and STOP, inside an
iframe of another origin that the console allows (frame_ancestors, as Cockpit is configured),
with every URL relative to the console's root so that it also works under a proxy path."""

from __future__ import annotations

import http.server
import re
import threading
from collections.abc import Iterator
from functools import partial
from pathlib import Path
from typing import Any

import httpx
import pytest

from app.api.settings import Settings
from tests.api.live_server import free_port, live_server
from tests.browser.conftest import OUT

pytestmark = pytest.mark.browser

OPERATOR = "widget-operator-token-for-tetherctl-browser-tests"
VIEWER = "widget-viewer-token-for-tetherctl-browser-tests-xx"
STATIC = Path(__file__).resolve().parents[2] / "static"
OP = {
    "Authorization": f"Bearer {OPERATOR}",
    "X-Tether-Session": "pilot-1",
    "X-Tether-Name": "pilot",
}


@pytest.fixture(scope="module")
def cockpit(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    """Another origin (Cockpit's stand-in) serving the page that frames the widget."""
    root = tmp_path_factory.mktemp("cockpit")
    handler = partial(http.server.SimpleHTTPRequestHandler, directory=str(root))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield {"origin": f"http://127.0.0.1:{server.server_address[1]}", "root": root}
    finally:
        server.shutdown()


@pytest.fixture(scope="module")
def console(cockpit: dict[str, Any], tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    settings = Settings(
        port=free_port(),
        data_dir=tmp_path_factory.mktemp("widget-data"),
        viewer_enabled=False,
        operator_token=OPERATOR,
        viewer_token=VIEWER,
        frame_ancestors=[cockpit["origin"]],
    )
    with live_server(settings) as base:
        yield base


def test_widget_in_an_iframe_of_an_allowed_origin(
    console: str, cockpit: dict[str, Any], browser: Any
) -> None:
    OUT.mkdir(exist_ok=True)
    src = f"{console}/static/widget.html?token={OPERATOR}"
    (cockpit["root"] / "cockpit.html").write_text(
        "<!doctype html><title>cockpit</title><body style='margin:0;background:#222'>"
        f"<iframe id='w' src='{src}' style='width:360px;height:240px;border:0'></iframe>"
    )
    context = browser.new_context(viewport={"width": 800, "height": 400})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.goto(cockpit["origin"] + "/cockpit.html")
    frame = page.frame_locator("#w")
    frame.locator("#link-status.pill-ok").wait_for(timeout=15000)
    frame.locator("#gap-value").filter(has_text=re.compile(r"^\d+\.\d{3}$")).wait_for()
    assert re.match(r"^\d+\.\d\d$", frame.locator("#length-value").inner_text())
    assert frame.locator("#mode-badge").inner_text() == "HOLD"
    assert frame.locator("[data-testid=stop]").is_visible()
    box = frame.locator("[data-testid=gap-instrument]").bounding_box()
    assert box is not None and box["y"] + box["height"] <= 240, box
    # the pilot sets gap mode elsewhere; the widget shows it, and its STOP holds the feeder
    assert httpx.put(console + "/api/v1/mode", json={"mode": "gap"}, headers=OP).status_code == 200
    frame.locator("#mode-badge", has_text="GAP").wait_for(timeout=5000)
    frame.locator("[data-testid=stop]").click()
    frame.locator("#mode-badge", has_text="HOLD").wait_for(timeout=5000)
    state = httpx.get(console + "/api/v1/state", headers=OP).json()
    assert state["mode"] == "hold"
    page.screenshot(path=str(OUT / "widget-in-cockpit.png"))
    assert errors == []
    context.close()


def test_the_console_uses_relative_urls_only() -> None:
    """No absolute path in the pages and modules: the console works under a proxy prefix."""
    absolute = re.compile(r"""(?:src|href)=["']/|fetch\(\s*["'`]/|["'`]/(?:api|static|viewer)/""")
    hits = []
    for path in [*STATIC.glob("*.html"), *STATIC.glob("js/*.js")]:
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            # api("POST", "/viewer/ticket"): a path under api/v1, resolved by api.js
            if absolute.search(re.sub(r"""api\(\s*["']\w+["'],\s*["'`][^"'`]*["'`]""", "", line)):
                hits.append(f"{path.name}:{n}: {line.strip()}")
    assert hits == []
