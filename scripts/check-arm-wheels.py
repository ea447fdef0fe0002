#!/usr/bin/env python3
"""Which runtime dependencies of tetherctl have binary wheels for BlueOS's Raspberry Pi
(linux aarch64, linux armv7l), CPython 3.11 (python:3.11-slim, glibc 2.36).

    .venv/bin/python scripts/check-arm-wheels.py

1. resolves the whole runtime dependency set for aarch64 with pip (``--dry-run --report``,
   wheels only); 2. for every distribution that is not pure Python, asks pip whether a wheel of
   that version exists for each platform (``--no-deps --only-binary=:all:``). Nothing is
   installed. A missing armv7 wheel means pip on a 32-bit Pi builds it from source (a compiler,
   the library's build dependencies and, for numba/llvmlite/scipy/pyarrow, a long build or no
   build at all) unless an index with armv7 wheels (piwheels) is added.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PLATFORMS = {
    "aarch64": ["manylinux2014_aarch64", "manylinux_2_28_aarch64", "linux_aarch64"],
    "armv7l": ["manylinux2014_armv7l", "manylinux_2_31_armv7l", "linux_armv7l"],
}


def pip(args: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--dry-run",
            "--ignore-installed",
            "--quiet",
            "--only-binary=:all:",
            "--python-version",
            "3.11",
            "--implementation",
            "cp",
            *args,
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )


def platform_args(name: str) -> list[str]:
    return [a for p in PLATFORMS[name] for a in ("--platform", p)]


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "report.json"
        r = pip([*platform_args("aarch64"), "--target", tmp, "--report", str(report), str(ROOT)])
        if r.returncode != 0:
            print(r.stderr.strip().splitlines()[-1], file=sys.stderr)
            return 1
        dists = [
            (i["metadata"]["name"], i["metadata"]["version"], i["download_info"]["url"])
            for i in json.loads(report.read_text())["install"]
            if i["metadata"]["name"] != "tetherctl"
        ]
        print(f"{'distribution':<22} {'version':<12} " + " ".join(f"{p:<9}" for p in PLATFORMS))
        missing: dict[str, list[str]] = {p: [] for p in PLATFORMS}
        for name, version, url in sorted(dists, key=lambda d: d[0].lower()):
            if url.endswith("-none-any.whl"):
                continue  # pure Python: every platform
            row = []
            for plat in PLATFORMS:
                ok = pip([*platform_args(plat), "--no-deps", "--target", tmp, f"{name}=={version}"])
                row.append("wheel" if ok.returncode == 0 else "NONE")
                if ok.returncode != 0:
                    missing[plat].append(name)
            print(f"{name:<22} {version:<12} " + " ".join(f"{c:<9}" for c in row))
        for plat, names in missing.items():
            print(f"no {plat} wheel on the index: {', '.join(names) if names else 'none'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
