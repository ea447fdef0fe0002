#!/usr/bin/env bash
# Every benchmark, one after the other (issue 18): each benchmarks/*.py (found by glob, so a new
# one is picked up; one without --quick fails loudly, argparse's exit 2), then
# `tetherctl bench plant` and `tetherctl bench loop`. A header and the wall time of each; all of
# them run even when one fails; then a summary table (name, exit code, seconds).
#
#   bash scripts/bench.sh --quick   short runs (a few minutes in all); exit codes judge crashes,
#                                   not targets (a short run's figures are not a measurement)
#   bash scripts/bench.sh           every benchmark at its full defaults (much longer; where a
#                                   benchmark judges its targets, a miss is a failure too)
#
# Exit code 1 when any benchmark exited non-zero, 2 for a bad option.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-.venv/bin/python}
if [ -x .venv/bin/tetherctl ] && [ -z "${PYTHON:-}" ]; then
    TETHERCTL=(.venv/bin/tetherctl)
else
    TETHERCTL=("$PY" -m app.cli.main)
fi
case "$#:${1:-}" in
    0:) QUICK=() ;;
    1:--quick) QUICK=(--quick) ;;
    *)
        echo "usage: scripts/bench.sh [--quick]" >&2
        exit 2
        ;;
esac

names=() codes=() times=()
secs() { printf '%d.%01d' $(($1 / 1000)) $(($1 % 1000 / 100)); } # secs MILLISECONDS
run() { # run NAME COMMAND...
    local name=$1 start ms rc
    shift
    echo "=== $name: $* ${QUICK[*]:-}"
    start=$(date +%s%N)
    if "$@" "${QUICK[@]}" </dev/null; then rc=0; else rc=$?; fi
    ms=$((($(date +%s%N) - start) / 1000000))
    names+=("$name")
    codes+=("$rc")
    times+=("$(secs "$ms")")
    echo "--- $name: exit code $rc, ${times[-1]} s"
    echo
}

total_start=$(date +%s%N)
for script in benchmarks/*.py; do
    run "$(basename "$script" .py)" "$PY" "$script"
done
run "tetherctl bench plant" "${TETHERCTL[@]}" bench plant
run "tetherctl bench loop" "${TETHERCTL[@]}" bench loop
total_ms=$((($(date +%s%N) - total_start) / 1000000))

failed=0
printf '%-24s %9s %9s\n' benchmark "exit code" seconds
for i in "${!names[@]}"; do
    printf '%-24s %9s %9s\n' "${names[$i]}" "${codes[$i]}" "${times[$i]}"
    [ "${codes[$i]}" -eq 0 ] || failed=$((failed + 1))
done
printf '%-24s %9s %9s\n' total "" "$(secs "$total_ms")"
if [ "$failed" -gt 0 ]; then
    echo "bench.sh: $failed of ${#names[@]} benchmark(s) exited non-zero" >&2
    exit 1
fi
echo "bench.sh: all ${#names[@]} benchmarks exited 0${QUICK[*]:+ (quick mode: targets not judged)}"
