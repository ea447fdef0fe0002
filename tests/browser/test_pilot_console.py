# ruff: noqa: E501  (JavaScript run in the page is kept on readable lines)
"""Issue 12's defects as a pilot meets them, in real headless Chromium (Debian's) against the
console in its own process (the real simulated runtime), so that the server can be frozen
(SIGSTOP, like a Wi-Fi drop) and restarted. One server and one browser for the module; the
other operator ("bob") acts through the real HTTP API."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Iterator
from typing import Any

import httpx
import pytest

from tests.api.live_server import free_port
from tests.browser import server_process
from tests.browser.conftest import OUT

pytestmark = pytest.mark.browser

OPERATOR = "pilot-operator-token-for-tetherctl-browser-tests"
VIEWER = "pilot-viewer-token-for-tetherctl-browser-tests-x"
BOB = {"Authorization": f"Bearer {OPERATOR}", "X-Tether-Session": "bob-1", "X-Tether-Name": "bob"}

# counts Web Audio use: the alarm sound is an oscillator started on an AudioContext
AUDIO_SPY = """
(() => {
  window.__audio = { contexts: 0, started: 0, freqs: [] };
  const Real = window.AudioContext || window.webkitAudioContext;
  if (!Real) return;
  class Spy extends Real {
    constructor(...a) { super(...a); window.__audio.contexts += 1; }
    createOscillator() {
      const o = super.createOscillator();
      const start = o.start.bind(o);
      o.start = (...a) => { window.__audio.started += 1;
        window.__audio.freqs.push(o.frequency.value); return start(...a); };
      return o;
    }
  }
  window.AudioContext = Spy;
})();
"""


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    data = tmp_path_factory.mktemp("pilot-data")
    port = free_port()
    env = {
        "TETHER_DATA_DIR": str(data),
        "TETHER_OPERATOR_TOKEN": OPERATOR,
        "TETHER_VIEWER_TOKEN": VIEWER,
        "TETHER_VIEWER_ENABLED": "false",
        "TETHER_LEASE_TIMEOUT_S": "8",
        "TETHER_RELEASE_CONFIRM_S": "2",
    }
    log = data / "server.log"
    proc = server_process.start(port, env, log)
    info: dict[str, Any] = {
        "base": f"http://127.0.0.1:{port}", "proc": proc, "port": port, "env": env, "log": log
    }  # fmt: skip
    try:
        yield info
    finally:
        server_process.stop(info["proc"])


def api(server: dict[str, Any], method: str, path: str, **kw: Any) -> httpx.Response:
    headers = kw.pop("headers", BOB)
    return httpx.request(method, server["base"] + "/api/v1" + path, headers=headers, **kw)


def bob_lets_go(server: dict[str, Any]) -> None:
    api(server, "DELETE", "/lease")


def open_console(browser: Any, server: dict[str, Any], token: str = OPERATOR, **ctx: Any) -> Any:
    context = browser.new_context(**ctx)
    context.add_init_script(AUDIO_SPY)
    page = context.new_page()
    page.errors = []
    page.on("pageerror", lambda exc: page.errors.append(str(exc)))
    page.goto(server["base"] + f"/?token={token}")
    page.wait_for_selector("#link-status.pill-ok", timeout=20000)
    page.wait_for_function("() => document.querySelectorAll('#mode-select option').length > 5")
    return page


def take_control(page: Any) -> None:
    page.click("#lease-take")
    page.wait_for_selector("#lease-release:not([hidden])")


def mode(server: dict[str, Any]) -> str:
    return str(api(server, "GET", "/state").json()["mode"])


def wait_text(page: Any, selector: str, text: str, timeout_s: float = 10.0) -> None:
    page.wait_for_function(
        "([sel, text]) => { const e = document.querySelector(sel);"
        " return !!e && e.textContent.includes(text); }",
        arg=[selector, text],
        timeout=timeout_s * 1000,
    )


# --------------------------------------------------------------- defect 4, 5, 14 (layout)


def test_live_mode_shows_no_replay_controls_and_stop_fits_a_phone(
    server: dict[str, Any], browser: Any
) -> None:
    page = open_console(browser, server, viewport={"width": 390, "height": 844})
    assert page.is_hidden("#replay-controls")
    assert page.get_by_text("commands are disabled").filter(visible=True).count() == 0
    box = page.get_by_test_id("stop").bounding_box()
    assert box is not None
    assert box["x"] >= 0 and box["x"] + box["width"] <= 390, box
    assert box["y"] >= 0 and box["y"] + box["height"] <= 844, box
    # no page wider than the phone (nothing to scroll sideways to)
    assert page.evaluate("() => document.documentElement.scrollWidth") <= 390
    # a favicon, found relative to the page
    href = page.evaluate("() => document.querySelector('link[rel~=icon]').href")
    assert httpx.get(href).status_code == 200
    page.context.close()


# --------------------------------------------------------------- defects 1, 6: the link


def test_a_frozen_server_shows_offline_then_live_as_soon_as_frames_flow(
    server: dict[str, Any], browser: Any
) -> None:
    page = open_console(browser, server)
    proc: subprocess.Popen[bytes] = server["proc"]
    os.kill(proc.pid, signal.SIGSTOP)
    try:
        t0 = time.monotonic()
        page.wait_for_function(
            "() => document.getElementById('link-status').textContent.includes('offline')",
            timeout=4000,
        )
        offline_after_s = time.monotonic() - t0
        # values greyed, ages red, commands disabled while the link is down
        assert page.evaluate("() => document.body.classList.contains('link-down')")
        opacity = page.evaluate(
            "() => getComputedStyle(document.getElementById('gap-value')).opacity"
        )
        assert float(opacity) < 0.6, opacity
        assert "red" in (page.get_attribute("#age-frame", "class") or "")
        assert page.is_disabled("#lease-take")
        page.wait_for_timeout(max(0, 4000 - (time.monotonic() - t0) * 1000))
    finally:
        os.kill(proc.pid, signal.SIGCONT)
    t1 = time.monotonic()
    page.wait_for_selector("#link-status.pill-ok", timeout=1000)  # within 1 s of resuming
    live_after_s = time.monotonic() - t1
    assert page.inner_text("#link-status") == "live"
    assert not page.evaluate("() => document.body.classList.contains('link-down')")
    assert page.is_enabled("#lease-take")
    assert page.is_hidden("#gone")
    seq = page.evaluate("() => window.tetherctl.state.seq")
    page.wait_for_function(f"() => window.tetherctl.state.seq > {seq} + 10", timeout=3000)
    print(
        f"\nstall: offline shown {offline_after_s:.2f} s after SIGSTOP, live {live_after_s:.2f} s after SIGCONT"
    )
    assert page.errors == []
    page.context.close()


# --------------------------------------------------------------- defect 3: announced changes


def test_changes_made_elsewhere_are_announced(server: dict[str, Any], browser: Any) -> None:
    page = open_console(browser, server)
    page.fill("#operator-name", "ada")
    page.press("#operator-name", "Enter")
    take_control(page)
    page.select_option("#mode-select", "gap")
    page.click("#apply-mode")
    page.wait_for_function("() => window.tetherctl.state.mode === 'gap'")
    # my own commands are not announced
    page.wait_for_timeout(500)
    assert page.locator("#announcements li").count() == 0

    # a STOP from elsewhere
    assert api(server, "POST", "/stop").status_code == 200
    wait_text(page, "#announcements", "STOP by bob")
    assert "HOLD" in page.inner_text("#announcements li >> nth=0")

    # a takeover
    assert api(server, "POST", "/lease", json={"force": True}).status_code == 200
    wait_text(page, "#announcements", "bob took over control from you")
    assert page.is_visible("#lease-take") or page.is_visible("#lease-force")

    # bob sets gap mode, then falls silent: his lease expires, the feeder holds
    assert api(server, "PUT", "/mode", json={"mode": "gap"}).status_code == 200
    wait_text(page, "#announcements", "mode GAP by bob")
    wait_text(page, "#announcements", "lease of bob expired", timeout_s=20)
    wait_text(page, "#announcements li:first-child", "HOLD")
    assert mode(server) == "hold"
    page.screenshot(path=str(OUT / "pilot-announcements.png"))
    assert page.errors == []
    page.context.close()


def test_core_decisions_are_announced_with_their_reason(
    server: dict[str, Any], browser: Any
) -> None:
    """Auto-release and fail-safe are the core's own decisions (nobody's command): the pure
    function that turns two consecutive states into announcements names them."""
    page = open_console(browser, server)
    got = page.evaluate(
        """async () => {
          const m = await import(new URL('static/js/announce.js', document.baseURI));
          const base = { mode: 'gap', failsafe: false, alarms: [], length_m: 9 };
          const me = { sessionTag: 'me' };
          return {
            release: m.coreChanges(base, { ...base, mode: 'release', previous_mode: 'gap',
              alarms: [{ code: 'stretched', severity: 'warning', message: 'stretched' }] }, [], me),
            failsafe: m.coreChanges(base, { ...base, mode: 'gap', failsafe: true,
              alarms: [{ code: 'flex_stale', severity: 'critical', message: 'Flex stale' }] }, [], me),
            mine: m.coreChanges(base, { ...base, mode: 'release' },
              [{ action: 'release', tag: 'me', name: 'ada', fresh: true }], me),
          };
        }"""
    )
    assert any("auto-release" in a["text"] for a in got["release"]), got
    assert any("FAIL-SAFE" in a["text"] and "Flex stale" in a["text"] for a in got["failsafe"]), got
    assert got["mine"] == [], got
    page.context.close()


def test_a_real_auto_release_is_announced_with_its_reason(
    server: dict[str, Any], browser: Any
) -> None:
    """The live simulated plant: bob (the API) resets the simulation, sets length mode and
    drives the ROV away; the feeder holds the length, the V stretches, and after
    release.stretched_time_s the core releases cable by itself: the page says so and why."""
    bob_lets_go(server)
    page = open_console(browser, server)
    assert api(server, "POST", "/sim/reset").status_code == 200
    wait_text(page, "#announcements", "simulation reset by bob")
    page.wait_for_function("() => window.tetherctl.state.mode === 'hold'", timeout=10000)
    r = api(server, "PUT", "/mode", json={"mode": "length", "target_length_m": 9.0})
    assert r.status_code == 200, r.text
    away = {"kind": "setpoint", "surge_speed_m_s": 0.5, "depth_m": 1.0, "yaw_rad": 0.0,
            "sway_speed_m_s": 0.0}  # fmt: skip
    t0 = time.monotonic()
    try:
        # bob's client keeps driving (a silent client's lease expires: HOLD, no release)
        while "auto-release by the controller" not in page.inner_text("#announcements"):
            st = api(server, "GET", "/state").json()
            assert time.monotonic() - t0 < 60, (st["mode"], st["gap_m"], st["length_m"])
            assert api(server, "PUT", "/sim/rov", json=away).status_code == 200
            page.wait_for_timeout(1000)
        took_s = time.monotonic() - t0
        first = page.inner_text("#announcements li:first-child")
        assert "the V-system was stretched" in first, first
        assert "critical" in (page.get_attribute("#announcements li:first-child", "class") or "")
        assert api(server, "GET", "/state").json()["mode"] == "release"
        page.screenshot(path=str(OUT / "pilot-auto-release.png"))
    finally:
        api(server, "PUT", "/sim/rov", json={"kind": "setpoint", "surge_speed_m_s": 0.0,
            "depth_m": 1.0, "yaw_rad": 0.0, "sway_speed_m_s": 0.0})  # fmt: skip
        api(server, "POST", "/sim/reset")
        bob_lets_go(server)
    print(f"\nauto-release announced {took_s:.1f} s after the ROV started away")
    assert page.errors == []
    page.context.close()


def test_a_real_fail_safe_is_announced_with_the_stale_input(
    server: dict[str, Any], browser: Any
) -> None:
    """The flex sensor of the live simulated plant falls silent (PUT /sim/fault): in gap mode
    the core holds the feeder; the page announces the fail-safe with the stale input, then
    that it cleared."""
    bob_lets_go(server)
    page = open_console(browser, server)
    assert api(server, "PUT", "/mode", json={"mode": "gap"}).status_code == 200
    page.wait_for_function("() => window.tetherctl.state.mode === 'gap'", timeout=10000)
    page.wait_for_timeout(500)
    r = api(server, "PUT", "/sim/fault", json={"input": "flex", "duration_s": 3.0})
    assert r.status_code == 200, r.text
    try:
        wait_text(page, "#announcements", "FAIL-SAFE", timeout_s=10)
        text = page.inner_text("#announcements")
        assert "flex" in text.lower(), text  # the stale input is named
        assert page.is_visible("#alarm-banner")
        wait_text(page, "#announcements", "fail-safe cleared", timeout_s=15)
    finally:
        api(server, "POST", "/stop")
        bob_lets_go(server)
    assert page.errors == []
    page.context.close()


# --------------------------------------------------------------- defect 8: viewer


def test_viewer_controls_are_disabled_with_the_reason(server: dict[str, Any], browser: Any) -> None:
    page = open_console(browser, server, token=VIEWER)
    refused: list[int] = []
    page.on("response", lambda r: refused.append(r.status) if r.status == 403 else None)
    assert page.inner_text("#role") == "viewer"
    for sel in ("#apply-mode", "#apply-gap", "#apply-speed", "#release-arm", "#mode-select",
                "#lease-take", "#drive-go", "#trajectory-go"):  # fmt: skip
        assert page.is_disabled(sel), sel
    assert "viewer" in page.inner_text("#readonly-reason").lower()
    assert page.is_visible("#readonly-reason")
    page.click("#release-arm", force=True)
    page.wait_for_timeout(300)
    assert page.is_hidden("#release-confirm")
    assert page.is_enabled("#stop-btn")  # STOP stays for everyone
    assert refused == []
    page.context.close()


# --------------------------------------------------------------- defect 9: alarms


def test_alarms_newest_first_with_consequence_severities_banner_and_sound(
    server: dict[str, Any], browser: Any
) -> None:
    page = open_console(browser, server)
    got = page.evaluate(
        """async () => {
          const m = await import(new URL('static/js/alarms.js', document.baseURI));
          const st = (extra) => ({ mode: 'gap', length_m: 25, gap_m: 1.2, rov_speed_m_s: 0.3,
                                   feeder_state: 'powered', ...extra });
          return {
            dragged: m.classify({ code: 'length_max', severity: 'warning', message: '' }, st({})),
            idle_max: m.classify({ code: 'length_max', severity: 'warning', message: '' },
                                  st({ gap_m: 0.6, rov_speed_m_s: 0 })),
            stretched: m.classify({ code: 'stretched', severity: 'warning',
              message: 'V stretched (auto-release impossible: it would exceed the maximum length)' }, st({})),
            stretched_ok: m.classify({ code: 'stretched', severity: 'warning', message: 'V stretched' }, st({})),
            feeder_lost: m.classify({ code: 'feeder_stale', severity: 'warning', message: '' }, st({})),
          };
        }"""
    )
    assert got["dragged"]["severity"] == "critical" and "dragged" in got["dragged"]["why"]
    assert got["idle_max"]["severity"] == "warning"
    assert got["stretched"]["severity"] == "critical"
    assert got["stretched_ok"]["severity"] == "warning"
    assert got["feeder_lost"]["severity"] == "critical"

    # through the page's alarm panel (live frames detached so they do not replace the list):
    # newest first, banner, tab title, a sound
    page.evaluate(
        """() => { window.tetherctl.telemetry.h.onFrame = () => {}; window.tetherctl.alarms.update([
             { code: 'length_min', severity: 'warning', message: 'old one', since_t_s: 1 },
             { code: 'feeder_stale', severity: 'critical', message: 'Feeder held: silent', since_t_s: 5 },
           ], { ...window.tetherctl.state, mode: 'gap', feeder_state: 'powered' }); }"""
    )
    first = page.locator("#alarms li").first
    assert "feeder_stale" in first.inner_text() or "Feeder" in first.inner_text()
    assert "critical" in (first.get_attribute("class") or "")
    assert page.is_visible("#alarm-banner")
    assert "feeder link lost" in page.inner_text("#alarm-banner").lower()
    assert page.title().startswith("⚠")
    page.wait_for_function("() => window.__audio.started > 0", timeout=3000)
    page.click("#alarm-mute")
    n = page.evaluate("() => window.__audio.started")
    page.wait_for_timeout(2500)
    assert page.evaluate("() => window.__audio.started") == n  # muted: no more beeps
    page.context.close()


# records what speechSynthesis is asked to say (headless Chromium has no voice to hear)
SPEECH_SPY = """
(() => {
  window.__spoken = []; window.__speechCancelled = 0;
  class Utterance { constructor(text) { this.text = text; } }
  window.SpeechSynthesisUtterance = Utterance;
  Object.defineProperty(window, 'speechSynthesis', { configurable: true, value: {
    speak: (u) => { window.__spoken.push(u.text); },
    cancel: () => { window.__speechCancelled += 1; },
    speaking: false, pending: false,
  } });
})();
"""


def test_speech_for_critical_alarms_and_announcements_off_by_default_muted_by_mute(
    server: dict[str, Any], browser: Any
) -> None:
    bob_lets_go(server)
    context = browser.new_context()
    context.add_init_script(AUDIO_SPY)
    context.add_init_script(SPEECH_SPY)
    page = context.new_page()
    page.goto(server["base"] + f"/?token={OPERATOR}")
    page.wait_for_selector("#link-status.pill-ok", timeout=20000)
    page.wait_for_function("() => document.querySelectorAll('#mode-select option').length > 5")
    page.evaluate("() => { window.tetherctl.telemetry.h.onFrame = () => {}; }")  # our alarms only
    raise_alarm = """(t) => window.tetherctl.alarms.update([
        { code: 'feeder_stale', severity: 'critical', message: 'Feeder held: silent', since_t_s: t },
        { code: 'length_min', severity: 'warning', message: 'short', since_t_s: t },
      ], { ...window.tetherctl.state, mode: 'gap', feeder_state: 'powered' })"""
    announce = "(text) => window.tetherctl.announcer.add({ text, level: 'critical' })"
    # off by default: a critical alarm and a critical announcement beep, nothing is said
    assert not page.is_checked("#alarm-speak")
    page.evaluate(raise_alarm, 1)
    page.evaluate(announce, "STOP by bob → feeder HOLD")
    page.wait_for_function("() => window.__audio.started > 0", timeout=3000)
    page.wait_for_timeout(300)
    assert page.evaluate("() => window.__spoken") == []

    # on: the critical alarm is said (the warning is not), and a critical announcement
    page.check("#alarm-speak")
    page.evaluate(raise_alarm, 2)
    page.evaluate(announce, "STOP by bob → feeder HOLD")
    spoken = page.evaluate("() => window.__spoken")
    assert len(spoken) == 2, spoken
    assert "critical" in spoken[0] and "feeder link lost" in spoken[0].lower(), spoken
    assert "short" not in " ".join(spoken)
    assert spoken[1] == "STOP by bob to feeder HOLD", spoken

    # muted: nothing more is said, and what was being said stops
    page.click("#alarm-mute")
    assert page.evaluate("() => window.__speechCancelled") >= 1
    page.evaluate(raise_alarm, 3)
    page.evaluate(announce, "bob took over control from you")
    page.wait_for_timeout(300)
    assert len(page.evaluate("() => window.__spoken")) == 2
    # unmuted, then the toggle off: silent again (and remembered off for the next visit)
    page.click("#alarm-mute")
    page.uncheck("#alarm-speak")
    page.evaluate(raise_alarm, 4)
    page.evaluate(announce, "the control lease expired (silent) → feeder HOLD")
    assert len(page.evaluate("() => window.__spoken")) == 2
    page.reload()
    page.wait_for_selector("#link-status.pill-ok", timeout=20000)
    assert not page.is_checked("#alarm-speak")
    context.close()


# --------------------------------------------------------------- defects 10-12, 14


def test_messages_targets_mode_and_plain_errors(server: dict[str, Any], browser: Any) -> None:
    bob_lets_go(server)
    page = open_console(browser, server)
    take_control(page)
    # the speed limit input allows what the core accepts, no more
    assert float(page.get_attribute("#speed-limit", "max") or "0") == pytest.approx(1.0)
    # a refusal in plain words, not "409:"/"422:" or snake_case names
    page.select_option("#mode-select", "length")
    page.fill("#target-length", "999")
    page.click("#apply-mode")
    page.wait_for_function(
        "() => document.getElementById('message').textContent.includes('refused')"
    )
    msg = page.inner_text("#message")
    assert "409" not in msg and "422" not in msg and "target_length_m" not in msg, msg
    # keyboard driving reports elsewhere: the refusal stays
    page.click("body", position={"x": 5, "y": 300})
    page.keyboard.press("w")
    page.wait_for_timeout(900)
    page.keyboard.press("x")
    assert "refused" in page.inner_text("#message")
    # the mode select shows the current mode; an override and a limit are shown
    page.select_option("#mode-select", "gap")
    page.click("#apply-mode")
    page.wait_for_function("() => window.tetherctl.state.mode === 'gap'")
    page.fill("#gap-override", "0.6")
    page.click("#apply-gap")
    page.fill("#speed-limit", "0.4")
    page.click("#apply-speed")
    wait_text(page, "#targets-active", "gap override 0.60 m")
    wait_text(page, "#targets-active", "speed limit 0.40 m/s")
    assert api(server, "POST", "/stop").status_code == 200
    page.wait_for_function("() => document.getElementById('mode-select').value === 'hold'")
    # at rest the feeder-speed plot keeps a readable axis and the legends show values
    page.wait_for_timeout(1500)
    span = page.evaluate(
        "() => { const c = window.tetherctl.plots.chart('feeder'); return c.scales.y.max - c.scales.y.min; }"
    )
    assert span < 5.0, span
    legend = page.locator("#plot-gap .u-legend .u-value").nth(1).inner_text()
    assert legend not in ("--", ""), legend
    page.context.close()


def test_trajectory_status_stops_at_its_end(server: dict[str, Any], browser: Any) -> None:
    page = open_console(browser, server)
    got = page.evaluate(
        """async () => {
          const m = await import(new URL('static/js/sim.js', document.baseURI));
          return m.trajectoryText({ trajectory: 'linear', trajectory_t_s: 354.7, trajectory_duration_s: 70 });
        }"""
    )
    assert "354" not in got and "done" in got, got
    page.context.close()


# --------------------------------------------------------------- defect 13: the demo


def test_demo_hints_and_reset_simulation(server: dict[str, Any], browser: Any) -> None:
    bob_lets_go(server)
    page = open_console(browser, server)
    # first-run hints: take control -> gap mode -> a trajectory; dismissed for good
    assert page.is_visible("#hints")
    hint = page.inner_text("#hints")
    assert "Take control" in hint and "gap" in hint and "trajectory" in hint
    page.click("#hints-close")
    page.reload()
    page.wait_for_selector("#link-status.pill-ok", timeout=20000)
    page.wait_for_timeout(500)
    assert page.is_hidden("#hints")
    take_control(page)
    page.select_option("#mode-select", "length")
    page.fill("#target-length", "11")
    page.click("#apply-mode")
    page.wait_for_function("() => window.tetherctl.state.length_m > 10.5", timeout=20000)
    page.click("#sim-reset")
    wait_text(page, "#sim-message", "reset simulation: accepted")
    # the plant rebuilt at its start: 9 m out, the feeder in hold
    page.wait_for_function(
        "() => { const s = window.tetherctl.state; return s.mode === 'hold'"
        " && Math.abs(s.length_m - 9.0) < 0.02; }",
        timeout=20000,
    )
    sim = api(server, "GET", "/state").json()["sim"]
    assert sim["trajectory"] is None and sim["current_m_s"] == [0.0, 0.0, 0.0]
    page.context.close()


# --------------------------------------------------------------- defect 7: restart


def test_after_a_restart_an_old_tab_says_what_is_wrong_and_retries_now(
    server: dict[str, Any], browser: Any
) -> None:
    page = open_console(browser, server)
    server_process.stop(server["proc"])
    page.wait_for_selector("#gone:not([hidden])", timeout=15000)
    assert page.is_visible("#retry-now")
    assert page.is_hidden("#login")
    # restarted with new tokens (as `tetherctl demo` does): the old credential is expired
    env = {**server["env"], "TETHER_OPERATOR_TOKEN": OPERATOR + "-new"}
    server["proc"] = server_process.start(server["port"], env, server["log"])
    t0 = time.monotonic()
    page.click("#retry-now")
    page.wait_for_selector("#login:not([hidden])", timeout=3000)
    print(f"\nretry now -> login prompt in {time.monotonic() - t0:.2f} s")
    text = page.inner_text("#login")
    assert "no longer valid" in text or "expired" in text, text
    assert page.is_hidden("#gone")
    page.fill("#login-token", OPERATOR + "-new")
    page.click("#login-go")
    page.wait_for_selector("#link-status.pill-ok", timeout=15000)
    assert page.is_hidden("#login")
    page.context.close()
