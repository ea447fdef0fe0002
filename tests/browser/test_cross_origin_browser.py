"""A hostile page in real Chromium (issue 10, finding 3): a page from another origin, or opened
from file://, that even knows the operator token cannot command the feeder, cannot open the
console's websockets and cannot frame the console (clickjacking)."""

from __future__ import annotations

import http.server
import json
import threading
from collections.abc import Iterator
from functools import partial
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.api.helpers import OPERATOR, make_settings
from tests.api.live_server import free_port, live_server

pytestmark = pytest.mark.browser

HOSTILE_JS = """
async ({base, token}) => {
  const out = {};
  const ws_base = base.replace("http", "ws");
  for (const [name, init] of Object.entries({
    put_mode: {method: "PUT", headers: {"Authorization": "Bearer " + token,
      "Content-Type": "application/json"}, body: JSON.stringify({mode: "gap"})},
    release: {method: "POST", headers: {"Authorization": "Bearer " + token,
      "Content-Type": "application/json"}, body: JSON.stringify({length_m: 2, speed_m_s: 0.3})},
    simple_post: {method: "POST", mode: "no-cors", headers: {"Content-Type": "text/plain"},
      body: JSON.stringify({mode: "gap"})},
  })) {
    const path = name === "release" ? "/api/v1/release" :
      name === "simple_post" ? "/api/v1/release" : "/api/v1/mode";
    try {
      const r = await fetch(base + path, init);
      out[name] = r.type === "opaque" ? "opaque" : r.status;
    } catch (e) { out[name] = "blocked"; }
  }
  out.ws = await new Promise((resolve) => {
    const ws = new WebSocket(ws_base + "/api/v1/ws/telemetry?token=" + token);
    const timer = setTimeout(() => resolve("no answer"), 8000);
    ws.onopen = () => { clearTimeout(timer); ws.close(); resolve("opened"); };
    ws.onerror = () => { clearTimeout(timer); resolve("refused"); };
  });
  return out;
}
"""


@pytest.fixture(scope="module")
def console(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    data = tmp_path_factory.mktemp("console-data")
    settings = make_settings(data, port=free_port())
    with live_server(settings) as base:
        yield {"base": base, "data": data}


@pytest.fixture(scope="module")
def hostile_site(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    """Another origin on this machine (another port) serving the attacker's page."""
    root = tmp_path_factory.mktemp("hostile")
    (root / "evil.html").write_text("<!doctype html><title>evil</title><p>hello</p>")
    handler = partial(http.server.SimpleHTTPRequestHandler, directory=str(root))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield {"url": f"http://127.0.0.1:{server.server_address[1]}/evil.html", "root": root}
    finally:
        server.shutdown()


def _mode(base: str) -> str:
    r = httpx.get(base + "/api/v1/state", headers={"Authorization": f"Bearer {OPERATOR}"})
    return str(r.json()["mode"])


def _accepted_commands(data: Path) -> list[dict[str, Any]]:
    path = data / "audit.jsonl"
    if not path.exists():
        return []
    lines = [json.loads(x) for x in path.read_text().splitlines()]
    return [e for e in lines if e["accepted"]]


@pytest.mark.parametrize("where", ["other-origin", "file"])
def test_a_hostile_page_cannot_command_or_listen(
    console: dict[str, Any], hostile_site: dict[str, Any], browser: Any, where: str
) -> None:
    base = console["base"]
    assert _mode(base) == "hold"
    page = browser.new_page()
    url = hostile_site["url"] if where == "other-origin" else (hostile_site["root"] / "evil.html")
    page.goto(url if isinstance(url, str) else url.as_uri())
    got = page.evaluate(HOSTILE_JS, {"base": base, "token": OPERATOR})
    page.close()
    assert got["put_mode"] == "blocked" and got["release"] == "blocked", got
    assert got["simple_post"] == "opaque", got  # sent, refused with 401 at the edge
    assert got["ws"] == "refused", got
    assert _mode(base) == "hold"
    assert _accepted_commands(console["data"]) == []


def test_a_hostile_page_cannot_frame_the_console(
    console: dict[str, Any], hostile_site: dict[str, Any], browser: Any
) -> None:
    page = browser.new_page()
    page.goto(hostile_site["url"])
    page.evaluate(
        """(src) => new Promise((resolve) => {
            const f = document.createElement("iframe");
            f.src = src; f.onload = () => resolve(true);
            document.body.appendChild(f);
            setTimeout(() => resolve(false), 8000);
        })""",
        console["base"] + "/",
    )
    framed = [f for f in page.frames if f is not page.main_frame]
    assert framed, "the iframe was not created"
    # a refused frame shows Chromium's error page instead of the console
    assert all(not f.url.startswith(console["base"]) for f in framed), [f.url for f in framed]
    page.close()
