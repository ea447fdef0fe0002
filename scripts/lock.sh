#!/usr/bin/env bash
# The lock: uv.lock pins every package tetherctl and its tests install, with hashes, for every
# machine (Linux x86_64 and BlueOS's aarch64 checked); docker/requirements.txt is its runtime
# part for pip (the image, the wheel-install test). Changing either is a deliberate step:
#
#   scripts/lock.sh            after editing pyproject.toml: re-resolve what changed, keep the rest
#   scripts/lock.sh --upgrade  move every package to its newest release (then run the suite)
#   scripts/lock.sh --check    fail when pyproject.toml, uv.lock and docker/requirements.txt
#                              disagree (CI runs this; nothing is written)
set -euo pipefail
cd "$(dirname "$0")/.."
UV=${UV:-.venv/bin/uv}
[ -x "$UV" ] || UV=$(command -v uv) || {
    echo "lock.sh: no uv: run scripts/bootstrap.sh first" >&2
    exit 1
}
export UV_PYTHON_DOWNLOADS=never
EXPORT=(export --frozen --format requirements-txt --no-dev --no-emit-project --no-header
    --no-annotate --output-file)

case "${1:-}" in
    "") "$UV" lock ;;
    --upgrade) "$UV" lock --upgrade ;;
    --check)
        if ! "$UV" lock --check; then
            echo "lock.sh: uv.lock does not match pyproject.toml: run scripts/lock.sh" >&2
            exit 1
        fi
        tmp=$(mktemp)
        trap 'rm -f "$tmp"' EXIT
        "$UV" "${EXPORT[@]}" "$tmp" >/dev/null
        if ! cmp -s "$tmp" docker/requirements.txt; then
            echo "lock.sh: docker/requirements.txt is not the runtime part of uv.lock: run scripts/lock.sh" >&2
            diff -u docker/requirements.txt "$tmp" | head -20 >&2 || true
            exit 1
        fi
        .venv/bin/python scripts/check-lock-platforms.py
        exit 0
        ;;
    *)
        echo "usage: scripts/lock.sh [--upgrade | --check]" >&2
        exit 2
        ;;
esac
"$UV" "${EXPORT[@]}" docker/requirements.txt >/dev/null
.venv/bin/python scripts/check-lock-platforms.py
echo "lock.sh: uv.lock and docker/requirements.txt written; run bash scripts/test.sh"
