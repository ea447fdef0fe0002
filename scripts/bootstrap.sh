#!/usr/bin/env bash
# Create .venv (if missing) and install exactly the lock into it: tetherctl (editable) with its
# test and bench extras, every version and hash from uv.lock. Idempotent; fails, and changes
# nothing, when pyproject.toml and uv.lock disagree (scripts/lock.sh says how to move the lock).
# Then compiles the plant's numba kernels into their cache, so the first start is a warm one.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    "$PY" -m venv .venv
fi
# uv itself, at the version pyproject.toml requires and with the hashes uv.lock records
want=$(.venv/bin/python scripts/locked-requirement.py uv --version-only)
if [ "$(.venv/bin/uv --version 2>/dev/null | cut -d' ' -f2)" != "$want" ]; then
    req=$(mktemp)
    trap 'rm -f "$req"' EXIT
    .venv/bin/python scripts/locked-requirement.py uv >"$req"
    .venv/bin/python -m pip install --quiet --disable-pip-version-check --no-deps \
        --require-hashes -r "$req"
fi
export UV_PYTHON_DOWNLOADS=never UV_LINK_MODE=copy
.venv/bin/uv sync --quiet --locked --python .venv/bin/python --extra test --extra bench
.venv/bin/python -m app.runtime.warmup
