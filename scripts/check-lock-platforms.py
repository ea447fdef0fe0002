#!/usr/bin/env python3
"""Every runtime package the lock installs has a binary wheel for CPython 3.11 on both machines
tetherctl runs on: a Linux PC (x86_64) and BlueOS's Raspberry Pi 4/5 (aarch64). Offline: it
reads uv.lock and docker/requirements.txt only.

    .venv/bin/python scripts/check-lock-platforms.py [--armv7]

uv's ``required-environments`` (pyproject.toml) already refuses a lock that cannot *install*
there; this checks the stronger thing a Pi needs, a wheel and not a source build (numba,
llvmlite, scipy and pyarrow do not build on a Pi in any useful time). Exit 1 names what lacks
one. ``--armv7`` also lists what a 32-bit BlueOS would have to build (informational: the
operator guide, section 5.0, says to flash the 64-bit image).
"""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

from packaging.markers import Marker
from packaging.requirements import Requirement
from packaging.tags import Tag, compatible_tags, cpython_tags
from packaging.utils import canonicalize_name, parse_wheel_filename

ROOT = Path(__file__).resolve().parents[1]
GLIBC = (2, 36)  # python:3.11-slim (bookworm) and BlueOS's base: manylinux up to 2.36


def platform_tags(machine: str) -> list[str]:
    """manylinux_2_17 ... 2_36, manylinux2014 and linux for ``machine``."""
    tags = [f"manylinux_{GLIBC[0]}_{minor}_{machine}" for minor in range(GLIBC[1], 16, -1)]
    tags.append(f"manylinux2014_{machine}")
    return [*tags, f"linux_{machine}"]


def supported(machine: str) -> set[Tag]:
    plats = platform_tags(machine)
    return set(cpython_tags((3, 11), platforms=plats)) | set(
        compatible_tags((3, 11), "cp311", platforms=plats)
    )


MACHINES = ("x86_64", "aarch64")


def runtime_pins(machine: str) -> dict[str, str]:
    """name -> version of docker/requirements.txt with its markers evaluated for ``machine``."""
    env = {
        "python_version": "3.11",
        "python_full_version": "3.11.7",
        "sys_platform": "linux",
        "platform_system": "Linux",
        "platform_machine": machine,
        "implementation_name": "cpython",
        "platform_python_implementation": "CPython",
        "os_name": "posix",
    }
    text = (ROOT / "docker" / "requirements.txt").read_text(encoding="utf-8")
    logical = re.sub(r"\\\n", " ", text)
    pins: dict[str, str] = {}
    for line in logical.splitlines():
        line = line.split(" --hash")[0].strip()
        if not line or line.startswith(("#", "-")):
            continue
        req = Requirement(line)
        if req.marker is not None and not Marker(str(req.marker)).evaluate(env):
            continue
        (spec,) = req.specifier
        pins[canonicalize_name(req.name)] = spec.version
    return pins


def wheels_of(lock: dict[str, object], name: str, version: str) -> list[str]:
    for package in lock["package"]:  # type: ignore[attr-defined]
        if canonicalize_name(package["name"]) == name and package["version"] == version:
            return [w["url"].rsplit("/", 1)[1] for w in package.get("wheels", [])]
    raise SystemExit(f"check-lock-platforms: {name}=={version} is not in uv.lock")


def missing_wheels(lock: dict[str, object], machine: str) -> list[str]:
    tags = supported(machine)
    missing = []
    for name, version in sorted(runtime_pins(machine).items()):
        files = wheels_of(lock, name, version)
        if not any(tags & set(parse_wheel_filename(f)[3]) for f in files):
            missing.append(f"{name}=={version}")
    return missing


def main(argv: list[str]) -> int:
    lock = tomllib.loads((ROOT / "uv.lock").read_text(encoding="utf-8"))
    machines = [*MACHINES, "armv7l"] if "--armv7" in argv else list(MACHINES)
    failed = False
    for machine in machines:
        missing = missing_wheels(lock, machine)
        count = len(runtime_pins(machine))
        if not missing:
            print(f"{machine}: every one of {count} runtime packages has a CPython 3.11 wheel")
            continue
        print(f"{machine}: no CPython 3.11 wheel for {', '.join(missing)}")
        failed = failed or machine in MACHINES
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
