"""The dashboard works under BlueOS's proxy path (/extensionv2/tetherctl/...) and in Cockpit's
iframe: every URL it builds is relative to its page (issue 11)."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any
from urllib.parse import urljoin, urlsplit

from fastapi.testclient import TestClient

from app.api.main import STATIC_DIR, create_app
from tests.api.helpers import OP

PREFIX = "/extensionv2/tetherctl"
# a string literal or template that starts with an absolute path of the console
ABSOLUTE = re.compile(r"""["'`](/(?:api|static|viewer|docs|register_service)\b[^"'`]*)""")
# api("POST", "/viewer/ticket"): a path under api/v1 that api.js joins to its relative base
API_PATH_ARGUMENT = re.compile(r"""\bapi\(\s*"[A-Z]+",\s*["'`]/""")


def test_dashboard_sources_use_page_relative_urls() -> None:
    offenders = []
    for path in [STATIC_DIR / "index.html", *sorted((STATIC_DIR / "js").glob("*.js"))]:
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if ABSOLUTE.search(API_PATH_ARGUMENT.sub("", line)):
                offenders.append(f"{path.name}:{n}: {line.strip()[:100]}")
    assert not offenders, "\n".join(offenders)


class StripPrefix:
    """What BlueOS's nginx does for an extension: the browser sees PREFIX/..., the console
    receives the path without it (and never learns the prefix)."""

    def __init__(self, app: Any) -> None:
        self.app = app

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] in ("http", "websocket"):
            path = scope["path"]
            if not path.startswith(PREFIX + "/"):
                if scope["type"] == "http":
                    await send({"type": "http.response.start", "status": 404, "headers": []})
                    await send({"type": "http.response.body", "body": b"outside the prefix"})
                return
            scope = dict(scope, path=path[len(PREFIX) :], raw_path=None)
        await self.app(scope, receive, send)


def test_page_and_assets_load_under_the_proxy_path(settings_factory: Any) -> None:
    app = create_app(settings_factory(record=False))
    with TestClient(StripPrefix(app)) as c:
        page_url = f"http://testserver{PREFIX}/"
        page = c.get(page_url)
        assert page.status_code == 200 and "text/html" in page.headers["content-type"]
        assets = re.findall(r'(?:src|href)="([^"]+)"', page.text)
        assert assets
        for asset in assets:
            url = urljoin(page_url, asset)
            assert urlsplit(url).path.startswith(PREFIX + "/"), asset
            assert c.get(url).status_code == 200, asset
        # what api.js fetches: api/v1/... relative to the page
        r = c.get(urljoin(page_url, "api/v1/info"), headers=OP)
        assert r.status_code == 200, r.text
        viewer = urljoin(page_url, r.json()["viewer_url"] or "viewer/")
        assert urlsplit(viewer).path == PREFIX + "/viewer/"


def test_static_dir_is_inside_the_package_or_the_checkout() -> None:
    assert (STATIC_DIR / "index.html").is_file()
    assert Path(STATIC_DIR).name == "static"
