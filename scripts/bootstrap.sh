#!/usr/bin/env bash
# Create .venv (if missing) and install exactly the lock into it: tetherctl (editable) with its
# test and bench extras, every version and hash from uv.lock. Idempotent; fails, and changes
# nothing, when pyproject.toml and uv.lock disagree (scripts/lock.sh says how to move the lock).
# Then compiles every module to bytecode (a machine may set PYTHONDONTWRITEBYTECODE, as this
# one does, and then each start compiled numpy, scipy, fastapi and the app again: 9 s instead of
# 2 s to a healthy demo) and the plant's numba kernels into their cache, so the first start is a
# warm one.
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
.venv/bin/uv sync --quiet --locked --compile-bytecode --python .venv/bin/python \
    --extra test --extra bench
.venv/bin/python -m compileall -q -j 0 app controller hardware >/dev/null  # the editable install
.venv/bin/python -m app.runtime.warmup
