"""The image's steps without Docker: build the wheel, install the lock's runtime part and then
the wheel into a fresh venv with pip, and run `tetherctl serve` as an unprivileged user with the
Dockerfile's environment (issues 11, 18).

The venv has no access to the source tree's packages (no --system-site-packages, the source is
copied elsewhere and deleted before the server starts), so the dashboard must come from the
installed package. The data directory is first owned by root, as Docker creates a bind mount
on BlueOS: the server must refuse with the one documented message naming the fix; once owned
by the user it must start and serve the dashboard.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
import zipfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.packaging.test_dockerfile import ROOT, instructions

pytestmark = pytest.mark.slow

UID = 1000
DATA_DIR_FIX = "chown -R 1000:1000"  # the fix the documented message names (operator guide)


def dockerfile_env() -> dict[str, str]:
    """The ENV of the Dockerfile (KEY=VALUE pairs, ARG defaults substituted)."""
    import shlex

    args: dict[str, str] = {}
    env: dict[str, str] = {}
    for keyword, rest in instructions():
        if keyword == "ARG" and "=" in rest:
            key, _, value = rest.partition("=")
            args[key.strip()] = value.strip()
        if keyword == "ENV":
            for token in shlex.split(rest):
                key, _, value = token.partition("=")
                env[key] = re.sub(r"\$\{?(\w+)\}?", lambda m: args.get(m.group(1), ""), value)
    return env


def _copy_source(dst: Path) -> None:
    """What the Dockerfile COPYs (and nothing else: no local state, no tests)."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    dst.mkdir(parents=True)
    for keyword, rest in instructions():
        if keyword != "COPY":
            continue
        *sources, _ = rest.split()
        for name in sources:
            src = ROOT / name
            (dst / name).parent.mkdir(parents=True, exist_ok=True)
            if src.is_dir():
                shutil.copytree(src, dst / name, ignore=ignore, dirs_exist_ok=True)
            else:
                shutil.copy2(src, dst / name)


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """A fresh venv (world-readable, outside the source tree) with only the wheel installed."""
    base = Path(tempfile.mkdtemp(prefix="tetherctl-wheel-", dir="/tmp"))
    base.chmod(0o755)
    src = base / "src"
    _copy_source(src)
    wheels = base / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(wheels), str(src)],
        check=True,
        timeout=600,
    )
    shutil.rmtree(src)  # nothing of the source tree is left to fall back on
    (wheel,) = wheels.glob("tetherctl-*.whl")
    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=120)
    # as the image does: the lock's runtime part with its hashes (uv, from the cache the
    # bootstrap filled: the same files, verified the same way, in seconds rather than pip's
    # minute of downloads), then the wheel alone with the venv's own pip, the step under test
    uv = Path(sys.executable).parent / "uv"
    locked = ["--require-hashes", "--no-deps", "-r", str(ROOT / "docker" / "requirements.txt")]
    subprocess.run(
        [str(uv), "pip", "install", "-q", "--python", str(venv / "bin" / "python"), *locked],
        check=True,
        timeout=1200,
    )
    pip = [str(venv / "bin" / "pip"), "install", "-q", "--disable-pip-version-check"]
    subprocess.run([*pip, "--no-deps", str(wheel)], check=True, timeout=600)
    for path in [base, *base.rglob("*")]:  # readable by the unprivileged user
        if not path.is_symlink():
            path.chmod(path.stat().st_mode | 0o044 | (0o011 if path.is_dir() else 0))
    yield venv
    shutil.rmtree(base, ignore_errors=True)


def _wheel_of(venv: Path) -> zipfile.ZipFile:
    (wheel,) = (venv.parent / "wheels").glob("tetherctl-*.whl")
    return zipfile.ZipFile(wheel)


def test_wheel_carries_the_dashboard_and_declares_runtime_dependencies(installed: Path) -> None:
    with _wheel_of(installed) as whl:
        names = whl.namelist()
        assert "app/static/index.html" in names
        assert any(n.startswith("app/static/js/") and n.endswith(".js") for n in names)
        assert any(n.startswith("app/static/vendor/uplot/") for n in names)
        (meta,) = [n for n in names if n.endswith(".dist-info/METADATA")]
        metadata = whl.read(meta).decode()
    requires = [
        line.split(":", 1)[1].strip()
        for line in metadata.splitlines()
        if line.startswith("Requires-Dist:") and "extra ==" not in line
    ]
    assert any(r.startswith("httpx") for r in requires), "tetherctl mission run imports httpx"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _serve(venv: Path, data_dir: Path, home: Path, port: int) -> subprocess.Popen[str]:
    env = {"PATH": f"{venv / 'bin'}:/usr/bin:/bin", "HOME": str(home), "LANG": "C.UTF-8"}
    env |= dockerfile_env()
    env |= {
        "TETHER_DATA_DIR": str(data_dir),
        "TETHER_PORT": str(port),
        "TETHER_HOST": "127.0.0.1",
        "TETHER_VIEWER_PORT": "0",  # loopback, internal: any free one (tests run side by side)
        "NUMBA_CACHE_DIR": str(data_dir / "numba-cache"),
    }
    for key, value in list(env.items()):  # paths of the image that point into /data
        if value.startswith("/data/"):
            env[key] = str(data_dir / value.removeprefix("/data/"))
    cmd = ["setpriv", f"--reuid={UID}", f"--regid={UID}", "--clear-groups"]
    cmd += [str(venv / "bin" / "tetherctl"), "serve"]
    return subprocess.Popen(
        cmd, env=env, cwd="/", stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )


needs_root = pytest.mark.skipif(
    os.geteuid() != 0 or shutil.which("setpriv") is None,
    reason="runs the server as uid 1000 with a root-owned data directory: needs root, setpriv",
)


@needs_root
def test_root_owned_data_dir_fails_with_the_documented_fix(installed: Path) -> None:
    data = installed.parent / "data-root"
    data.mkdir(mode=0o755)
    home = installed.parent / "home-a"
    home.mkdir()
    os.chown(home, UID, UID)
    proc = _serve(installed, data, home, _free_port())
    try:
        out, _ = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        proc.kill()
        out = proc.communicate()[0]
        pytest.fail(f"started with a data directory it cannot write:\n{out}")
    assert proc.returncode != 0, out
    assert f"data directory {data}" in out and DATA_DIR_FIX in out, out
    assert "Traceback" not in out, out
    guide = (ROOT / "docs" / "operator-guide.md").read_text(encoding="utf-8")
    assert DATA_DIR_FIX in guide


def _get(url: str) -> tuple[int, str, bytes]:
    try:
        with urllib.request.urlopen(url, timeout=5) as r:
            return int(r.status), r.headers.get("Content-Type", ""), r.read()
    except urllib.error.HTTPError as exc:
        return int(exc.code), "", exc.read()


@needs_root
def test_wheel_install_serves_the_dashboard_as_unprivileged_user(installed: Path) -> None:
    data = installed.parent / "data-user"
    data.mkdir(mode=0o755)
    os.chown(data, UID, UID)
    home = installed.parent / "home-b"
    home.mkdir()
    os.chown(home, UID, UID)
    port = _free_port()
    proc = _serve(installed, data, home, port)
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while True:
            assert proc.poll() is None, proc.communicate()[0]
            try:
                status, _, body = _get(base + "/api/v1/health")
                if status == 200:
                    break
            except OSError:
                pass
            assert time.monotonic() < deadline, "server did not come up"
            time.sleep(0.5)
        status, ctype, page = _get(base + "/")
        assert status == 200 and ctype.startswith("text/html"), (status, page[:200])
        assets = re.findall(rb'(?:src|href)="([^"]+\.(?:js|css))"', page)
        assert assets, page[:500]
        for asset in assets:  # relative to the page (BlueOS's proxy path)
            status, _, body = _get(base + "/" + asset.decode().removeprefix("/"))
            assert status == 200 and body, asset
        # the image's default: the hardware plant from /data/rig.toml, not written yet
        health = json.loads(_get(base + "/api/v1/health")[2])
        assert health["plant_kind"] == "hardware", health
        assert "no hardware configured" in (health["setup_required"] or ""), health
        status, _, body = _get(base + "/register_service")
        assert status == 200 and json.loads(body)["name"] == "tetherctl"
        assert not any(p.owner() == "root" for p in data.rglob("*")), "written as root"
    finally:
        proc.terminate()
        try:
            out, _ = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
    assert "Traceback" not in out, out
