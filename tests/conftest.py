"""Test-wide environment: the console's clients in tests call it ``testserver`` (Starlette's
TestClient), so that name is an allowed Host for every console the tests build, exactly as an
operator would allow ``blueos.local``. Tests of the Host check pass their own list."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("TETHER_ALLOWED_HOSTS", '["testserver"]')


# What each test needs beyond Python and this repository, as a pytest marker (issue 18):
# `bash scripts/test.sh --fast`, the developer's inner loop, leaves these out; the full suite
# (CI's command) runs everything. A path ending in "/" is a whole directory.
# tests/test_tiers.py checks that every file using one of these real parts is listed.
NEEDS = {
    "tests/browser/": "browser",  # Debian's chromium, driven by Playwright
    "tests/firmware_hil/": "hil",  # avr-gcc, Debian's Arduino core, simavr
    "tests/packaging/test_wheel_install.py": "wheel",  # builds and installs the wheel
    "tests/hardware/test_mavproxy_router.py": "mavproxy",
    "tests/hardware/test_ardurover_mavproxy.py": "mavproxy",
    # the device emulators (hardware/emulators) on a pty or UDP loopback
    "tests/hardware/test_ardurover_emulate.py": "emulator",
    "tests/hardware/test_ardurover_link.py": "emulator",
    "tests/hardware/test_ardurover_signing.py": "emulator",
    "tests/hardware/test_ardusub_conventions.py": "emulator",
    "tests/hardware/test_ardusub_link.py": "emulator",
    "tests/hardware/test_ardusub_signing.py": "emulator",
    "tests/hardware/test_e2e_links.py": "emulator",
    "tests/hardware/test_emulate_cli.py": "emulator",
    "tests/hardware/test_feeder_config.py": "emulator",
    "tests/hardware/test_feeder_link.py": "emulator",
    "tests/hardware/test_feeder_integrity_link.py": "emulator",
    "tests/hardware/test_flex_serial.py": "emulator",
    "tests/hardware/test_usv_e2e.py": "emulator",
    "tests/api/test_serve_hardware.py": "emulator",
}
FAST_TIER = "not (" + " or ".join(sorted(set(NEEDS.values()))) + ")"


def needs_of(relative_path: str) -> str | None:
    """The marker of a test file (its path relative to the repository), or None."""
    for prefix, marker in NEEDS.items():
        if relative_path == prefix or (prefix.endswith("/") and relative_path.startswith(prefix)):
            return marker
    return None


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    root = config.rootpath
    for item in items:
        marker = needs_of(item.path.relative_to(root).as_posix())
        if marker is not None:
            item.add_marker(marker)
