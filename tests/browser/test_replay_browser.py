"""Replay of a recorded run in real headless Chromium (Debian's /usr/bin/chromium via
Playwright) against uvicorn over the real simulated runtime: a run recorded by the real
lock-step runtime is opened from the console, marked REPLAY, commands disabled (STOP says it
acts on the LIVE system), and the gap shown equals the recorded gap at the time shown; pause,
seek, speed, then back to live."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from pydantic import SecretStr

from app.api.settings import Settings
from tests.api.live_server import free_port, live_server
from tests.browser.conftest import OUT
from tests.browser.test_console_browser import OPERATOR, VIEWER
from tests.recording.replay_run import LOOP_HZ, record_run

pytestmark = pytest.mark.browser


PERIOD_S = 1.0 / LOOP_HZ
COMMANDS = ["#apply-mode", "#apply-gap", "#clear-gap", "#apply-speed", "#release-arm"]
COMMANDS += ["#mode-select", "#drive-go", "#trajectory-go", "#current-go", "#config-save"]
COMMANDS += ["#lease-take"]


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    data_dir = tmp_path_factory.mktemp("replay-console-data")
    run_id, rows = record_run(data_dir)
    settings = Settings(
        port=free_port(),
        data_dir=data_dir,
        viewer_enabled=False,
        operator_token=SecretStr(OPERATOR),
        viewer_token=SecretStr(VIEWER),
        lease_timeout_s=10.0,
    )
    with live_server(settings) as base:
        yield {"base": base, "run_id": run_id, "rows": rows}


def shown(page: Any) -> tuple[str, str]:
    """The replay time and the gap as the page shows them, read in one go (consistent)."""
    t, gap = page.evaluate(
        "() => [document.getElementById('replay-time').textContent,"
        " document.getElementById('gap-value').textContent]"
    )
    return str(t), str(gap)


def check_recorded(rows: dict[int, dict[str, Any]], t_text: str, gap_text: str) -> None:
    """The gap shown is the recorded gap of a tick within one tick of the time shown."""
    t = float(t_text)
    near = [r for r in rows.values() if abs(r["t_s"] - t) <= PERIOD_S + 0.005]
    assert near, t_text
    expected = {f"{r['gap_m']:.3f}" for r in near if r["gap_m"] is not None}
    assert gap_text in expected, (t_text, gap_text, expected)


def test_replay_in_the_console(server: dict[str, Any], browser: Any) -> None:
    OUT.mkdir(exist_ok=True)
    rows, run_id = server["rows"], server["run_id"]
    context = browser.new_context(viewport={"width": 1400, "height": 1100})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.goto(server["base"] + f"/?token={OPERATOR}")
    page.wait_for_selector("#link-status.pill-ok", timeout=15000)
    page.wait_for_selector("#sim-banner", state="visible")
    page.wait_for_selector(f"#replay-run option[value='{run_id}']", state="attached")
    assert page.is_hidden("#replay-banner")
    for sel in COMMANDS:
        assert page.is_enabled(sel), sel

    page.click("#tab-setup")  # recorded runs are in the setup view
    page.select_option("#replay-run", str(run_id))
    page.click("#replay-open")
    page.wait_for_selector("#replay-banner", state="visible")
    page.wait_for_function(
        "() => document.getElementById('replay-banner').textContent.includes('run')"
        " && document.getElementById('replay-time').textContent !== '—'"
    )
    banner = page.inner_text("#replay-banner")
    assert banner.startswith("REPLAY") and f"run {run_id}" in banner and "not live" in banner
    assert page.is_hidden("#sim-banner")
    assert "Replayed values" in page.inner_text("#values-title")
    for sel in COMMANDS:
        assert page.is_disabled(sel), sel
    assert page.is_enabled("#stop-btn") and page.inner_text("#stop-btn") == "STOP (LIVE)"
    # run time as mm:ss and the recorded wall-clock time (issue 12)
    page.wait_for_function(
        "() => /^\\d+:\\d\\d · recorded /.test(document.getElementById('replay-clock').textContent)"
    )

    # x2: the gap shown is the recorded one at the time shown, while it plays
    page.select_option("#replay-speed", "2")
    samples = []
    for t_min in (2.0, 4.0, 6.0):
        page.wait_for_function(
            f"() => Number(document.getElementById('replay-time').textContent) >= {t_min}",
            timeout=15000,
        )
        t_text, gap_text = shown(page)
        check_recorded(rows, t_text, gap_text)
        samples.append((float(t_text), gap_text))
    assert samples[0][1] != samples[-1][1]  # the recorded gap changes over the run
    assert samples[-1][0] > samples[0][0]

    # pause: time and values hold
    page.click("#replay-play")
    page.wait_for_function("() => document.getElementById('replay-play').textContent === 'Play'")
    held = shown(page)
    page.wait_for_timeout(300)
    assert shown(page) == held
    check_recorded(rows, *held)

    # seek with the slider to 5 s: the tick at 5 s
    page.evaluate(
        "() => { const el = document.getElementById('replay-seek'); el.value = '5';"
        " el.dispatchEvent(new Event('change')); }"
    )
    page.wait_for_function("() => document.getElementById('replay-time').textContent === '5.00'")
    t_text, gap_text = shown(page)
    assert gap_text == f"{rows[125]['gap_m']:.3f}"
    check_recorded(rows, t_text, gap_text)
    page.screenshot(path=str(OUT / "console-replay.png"), full_page=True)

    # back to live: banner gone, commands enabled, live values again
    page.click("#replay-live")
    page.wait_for_selector("#replay-banner", state="hidden")
    assert page.is_visible("#sim-banner") and page.inner_text("#stop-btn") == "STOP"
    assert page.inner_text("#values-title") == "Live values"
    for sel in COMMANDS:
        assert page.is_enabled(sel), sel
    live_seq = page.evaluate("() => window.tetherctl.state.seq")
    page.wait_for_function(f"() => window.tetherctl.state.seq > {live_seq}", timeout=5000)
    assert errors == []
    context.close()
