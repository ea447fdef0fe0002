"""`tetherctl demo` / `serve` never echo a token that came from the environment or a settings
file (issue 10, item 8): the URL is printed without it, with the place the token comes from;
only a token this process generated is printed (it is the only way to learn it)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from tests.api.live_server import free_port

ROOT = Path(__file__).resolve().parents[1]
ENV_OPERATOR = "op-from-the-environment-0123456789abcdef"  # 40 characters each
FILE_OPERATOR = "op-from-the-settings-file-0123456789abcd"
FILE_VIEWER = "viewer-from-the-settings-file-0123456789"
TOKEN_VARS = ("TETHER_OPERATOR_TOKEN", "TETHER_VIEWER_TOKEN", "TETHER_PLANT", "TETHER_RIG_CONFIG")


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k.upper() not in TOKEN_VARS}
    return {**env, "PYTHONUNBUFFERED": "1", **extra}


def _serve_until_banner(argv: list[str], port: int, env: dict[str, str]) -> tuple[str, str, int]:
    """Run the CLI, wait for /api/v1/health and the banner, check the tokens work, Ctrl-C."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli.main", *argv],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        deadline = time.monotonic() + 60
        healthy = False
        while time.monotonic() < deadline and not healthy:
            assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
            try:
                r = httpx.get(f"http://127.0.0.1:{port}/api/v1/health", timeout=1)
                healthy = r.status_code == 200
            except httpx.HTTPError:
                time.sleep(0.05)
        assert healthy
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    return out, err, proc.returncode


def _line(out: str, label: str) -> str:
    return next(x for x in out.splitlines() if label in x)


def test_demo_prints_no_token_set_by_the_environment(tmp_path: Path) -> None:
    port = free_port()
    argv = ["demo", "--port", str(port), "--no-viewer", "--data-dir", str(tmp_path)]
    out, err, code = _serve_until_banner(argv, port, _env(TETHER_OPERATOR_TOKEN=ENV_OPERATOR))
    assert code == 0, err
    assert ENV_OPERATOR not in out and ENV_OPERATOR not in err
    op_line = _line(out, "Console (operator)")
    assert "token=" not in op_line
    assert f"http://127.0.0.1:{port}/" in op_line and "TETHER_OPERATOR_TOKEN" in op_line
    vw_line = _line(out, "Console (viewer)")  # generated here: printed, once
    assert f"http://127.0.0.1:{port}/?token=" in vw_line
    assert len(vw_line.split("token=")[1].strip()) >= 20


def test_serve_prints_no_token_from_a_settings_file(tmp_path: Path) -> None:
    port = free_port()
    settings = tmp_path / "console.toml"
    settings.write_text(
        f'operator_token = "{FILE_OPERATOR}"\nviewer_token = "{FILE_VIEWER}"\n', encoding="utf-8"
    )
    argv = ["serve", "--sim", "--settings", str(settings), "--port", str(port), "--no-viewer",
            "--data-dir", str(tmp_path / "data")]  # fmt: skip
    out, err, code = _serve_until_banner(argv, port, _env())
    assert code == 0, err
    for token in (FILE_OPERATOR, FILE_VIEWER):
        assert token not in out and token not in err
    for label in ("Console (operator)", "Console (viewer)"):
        line = _line(out, label)
        assert "token=" not in line and str(settings) in line, line


@pytest.mark.parametrize(
    ("env", "settings_file", "expected"),
    [
        ({}, None, {"operator_token": None, "viewer_token": None}),
        (
            {"TETHER_OPERATOR_TOKEN": ENV_OPERATOR},
            None,
            {"operator_token": "$TETHER_OPERATOR_TOKEN", "viewer_token": None},
        ),
        (
            {"tether_viewer_token": FILE_VIEWER},  # pydantic-settings ignores the case
            Path("console.toml"),
            {
                "operator_token": "the settings file console.toml",
                "viewer_token": "$TETHER_VIEWER_TOKEN",
            },
        ),
    ],
)
def test_token_sources(
    monkeypatch: pytest.MonkeyPatch,
    env: dict[str, str],
    settings_file: Path | None,
    expected: dict[str, str | None],
) -> None:
    from app.api.settings import Settings
    from app.cli.demo import token_sources

    for name in [k for k in os.environ if k.upper() in TOKEN_VARS]:
        monkeypatch.delenv(name)
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    tokens = {}
    if settings_file is not None:
        tokens["operator_token"] = FILE_OPERATOR
    settings = Settings(**tokens)
    assert token_sources(settings, settings_file) == expected
