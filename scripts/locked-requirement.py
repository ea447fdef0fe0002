#!/usr/bin/env python3
"""One package of uv.lock as a pip requirement with its hashes (or, with --version-only, its
version), for installing the installer itself from the lock: scripts/bootstrap.sh.

    python scripts/locked-requirement.py uv [--version-only]
"""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

LOCK = Path(__file__).resolve().parents[1] / "uv.lock"


def main(argv: list[str]) -> int:
    name = argv[0]
    lock = tomllib.loads(LOCK.read_text(encoding="utf-8"))
    (package,) = [p for p in lock["package"] if p["name"] == name]
    if "--version-only" in argv:
        print(package["version"])
        return 0
    files = [*package.get("wheels", []), *([package["sdist"]] if "sdist" in package else [])]
    hashes = " ".join(f"--hash={f['hash']}" for f in files)
    print(f"{name}=={package['version']} {hashes}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
