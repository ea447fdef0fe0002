#!/usr/bin/env bash
# Install exactly the lock (idempotent), then lint, type-check and run the tests.
#
#   bash scripts/test.sh          everything: CI's command (the system packages the real-part
#                                 tests need, then ruff, mypy, every test)
#   bash scripts/test.sh --fast   the developer's inner loop: ruff, mypy and every test that
#                                 needs no browser, device emulator, simavr, MAVProxy or wheel
#                                 build (tests/conftest.py, NEEDS); a few minutes
#
# The tests run on both cores (pytest-xdist, a test file per worker), except the firmware's
# HIL tests: simavr emulates the MCU in real time, and a second worker on the other core makes
# it lag the wall clock (its encoder edges come in bursts the firmware reads as 1.8 m/s), so
# they run alone afterwards. Further arguments go to pytest (bash scripts/test.sh --fast -x).
set -euo pipefail
cd "$(dirname "$0")/.."
fast=0
if [ "${1:-}" = "--fast" ]; then
    fast=1
    shift
fi
[ "$fast" = 1 ] || bash scripts/system-deps.sh
bash scripts/bootstrap.sh
.venv/bin/ruff check .
.venv/bin/ruff format --check .
.venv/bin/mypy
PARALLEL=(-n "${TETHERCTL_TEST_WORKERS:-2}" --dist loadfile)
if [ "$fast" = 1 ]; then
    tier=$(.venv/bin/python -c 'from tests.conftest import FAST_TIER; print(FAST_TIER)')
    exec .venv/bin/python -m pytest "${PARALLEL[@]}" -m "$tier" "$@"
fi
.venv/bin/python -m pytest "${PARALLEL[@]}" -m "not hil" "$@"
rc=0
.venv/bin/python -m pytest -m hil "$@" || rc=$?
[ "$rc" = 0 ] || [ "$rc" = 5 ] # 5: the arguments selected no HIL test
