#!/usr/bin/env bash
# System packages the tests need (installed only when missing). Idempotent.
set -euo pipefail
# Debian's chromium for the browser tests; the AVR toolchain, Arduino core and simavr for the real
# firmware build and its HIL tests, and gcc for their simavr harness (issue 13).
missing=""
command -v chromium >/dev/null 2>&1 || missing="$missing chromium"
command -v cc >/dev/null 2>&1 || missing="$missing gcc"
for pkg in gcc-avr avr-libc arduino-core-avr simavr libsimavr-dev libelf-dev; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" ||
        missing="$missing $pkg"
done
if [ -z "$missing" ]; then
    exit 0
fi
if [ "$(id -u)" -ne 0 ]; then
    echo "tetherctl: the tests need Debian's$missing: run 'sudo apt-get install$missing'" >&2
    exit 1
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq $missing >/dev/null
