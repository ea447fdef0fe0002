"""The lock (issue 18): every machine installs exactly uv.lock, and the tests run in exactly it.

A fresh machine once installed whatever had been released last (pyproject gives lower bounds),
and a new mypy turned CI red with no change here. These run offline, in a second or two.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
UV = Path(sys.executable).parent / "uv"
ENV = {**os.environ, "UV_PYTHON_DOWNLOADS": "never", "UV_OFFLINE": "1"}


def uv(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(UV), *args], cwd=cwd, env=ENV, capture_output=True, text=True, timeout=120
    )


def test_the_lock_matches_pyproject() -> None:
    r = uv("lock", "--check")
    assert r.returncode == 0, r.stderr


def test_this_environment_is_exactly_the_lock() -> None:
    """What bootstrap installed is what the lock says, nothing more or less (a `pip install`
    of a newer mypy into .venv fails this)."""
    r = uv("sync", "--check", "--locked", "--extra", "test", "--extra", "bench")
    assert r.returncode == 0, r.stderr


def test_uv_itself_is_the_locked_version() -> None:
    with (ROOT / "pyproject.toml").open("rb") as f:
        required = tomllib.load(f)["tool"]["uv"]["required-version"]
    version = uv("--version").stdout.split()[1]
    assert required == f"=={version}"
    r = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "locked-requirement.py"), "uv"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert r.stdout.startswith(f"uv=={version} --hash=sha256:"), r.stdout[:80]


def test_the_image_requirements_are_the_runtime_part_of_the_lock(tmp_path: Path) -> None:
    out = tmp_path / "requirements.txt"
    args = ["export", "--frozen", "--format", "requirements-txt", "--no-dev"]
    args += ["--no-emit-project", "--no-header", "--no-annotate", "--output-file", str(out)]
    r = uv(*args)
    assert r.returncode == 0, r.stderr
    committed = (ROOT / "docker" / "requirements.txt").read_text(encoding="utf-8")
    assert out.read_text(encoding="utf-8") == committed, "run scripts/lock.sh"


def test_every_runtime_package_has_a_wheel_for_x86_64_and_aarch64() -> None:
    r = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "check-lock-platforms.py")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "aarch64: every one of" in r.stdout and "x86_64: every one of" in r.stdout


def test_the_platform_check_can_fail() -> None:
    """A runtime package without an aarch64 wheel is named (numba without its wheels)."""
    path = ROOT / "scripts" / "check-lock-platforms.py"
    spec = importlib.util.spec_from_file_location("check_lock_platforms", path)
    assert spec is not None and spec.loader is not None
    check = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(check)
    lock = tomllib.loads((ROOT / "uv.lock").read_text(encoding="utf-8"))
    for package in lock["package"]:
        if package["name"] == "numba":
            package["wheels"] = [w for w in package["wheels"] if "aarch64" not in w["url"]]
    assert check.missing_wheels(lock, "x86_64") == []
    missing = check.missing_wheels(lock, "aarch64")
    assert len(missing) == 1 and missing[0].startswith("numba==")


def test_the_build_backend_is_pinned() -> None:
    with (ROOT / "pyproject.toml").open("rb") as f:
        requires = tomllib.load(f)["build-system"]["requires"]
    assert requires and all("==" in r for r in requires), requires
