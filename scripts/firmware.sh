#!/usr/bin/env bash
# The feeder board firmware on a real toolchain (issue 13):
#
#   scripts/firmware.sh build        the sketch with Debian's Arduino AVR core and avr-gcc for the
#                                    Uno (ATmega328P, 16 MHz) -> build/firmware/feeder_board.elf/.hex,
#                                    flash/RAM use against 32 KiB / 2 KiB (fails past 90 %), and the
#                                    simavr harness -> build/firmware/feeder_hil
#   scripts/firmware.sh hil [--trajectory linear] [--json] [...]
#                                    tetherctl serve --config against the firmware on the emulated
#                                    board (python -m app.cli.firmware_hil --help)
#
# Needs gcc-avr avr-libc arduino-core-avr simavr libsimavr-dev libelf-dev (scripts/system-deps.sh).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
OUT="${TETHERCTL_FIRMWARE_OUT:-$ROOT/build/firmware}"
CORE_ROOT="${ARDUINO_AVR_ROOT:-/usr/share/arduino/hardware/arduino/avr}"
CORE="$CORE_ROOT/cores/arduino"
VARIANT="$CORE_ROOT/variants/standard"
SKETCH="$ROOT/hardware/firmware/feeder_board/feeder_board.ino"
HIL_SRC="$ROOT/hardware/firmware/hil"
FLASH_BYTES=32768   # ATmega328P flash (the Uno's bootloader takes 512 B of it: 32256 usable)
UPLOAD_BYTES=32256  # boards.txt uno.upload.maximum_size
RAM_BYTES=2048
LIMIT_PERCENT=90

die() { echo "firmware.sh: $*" >&2; exit 1; }

need_tools() {
    local missing=""
    for tool in avr-gcc avr-g++ avr-objcopy avr-size cc; do
        command -v "$tool" >/dev/null 2>&1 || missing="$missing $tool"
    done
    [ -d "$CORE" ] || missing="$missing arduino-core-avr($CORE)"
    [ -f /usr/include/simavr/sim_avr.h ] || missing="$missing libsimavr-dev"
    [ -f /usr/include/libelf.h ] || [ -f /usr/include/gelf.h ] || missing="$missing libelf-dev"
    [ -z "$missing" ] || die "missing:$missing (run scripts/system-deps.sh as root)"
}

build_firmware() {
    local obj="$OUT/obj"
    rm -rf "$obj"
    mkdir -p "$obj/core"
    # boards.txt "uno" + platform.txt recipes; -DDECIMAL_DIG=17: Debian's WString.cpp needs it
    # with this avr-libc (its <float.h> lacks it)
    local mcu=(-mmcu=atmega328p -DF_CPU=16000000L -DARDUINO=10813 -DARDUINO_AVR_UNO
        -DARDUINO_ARCH_AVR -DDECIMAL_DIG=17 "-I$CORE" "-I$VARIANT")
    local cflags=(-c -g -Os -std=gnu11 -ffunction-sections -fdata-sections -flto -fno-fat-lto-objects)
    local cxxflags=(-c -g -Os -std=gnu++11 -fpermissive -fno-exceptions -ffunction-sections
        -fdata-sections -fno-threadsafe-statics -Wno-error=narrowing -flto)
    local objs=() src base
    for src in "$CORE"/*.c; do
        base="$(basename "$src")"
        avr-gcc "${cflags[@]}" -w "${mcu[@]}" "$src" -o "$obj/core/$base.o"
        objs+=("$obj/core/$base.o")
    done
    for src in "$CORE"/*.cpp; do
        base="$(basename "$src")"
        avr-g++ "${cxxflags[@]}" -w "${mcu[@]}" "$src" -o "$obj/core/$base.o"
        objs+=("$obj/core/$base.o")
    done
    for src in "$CORE"/*.S; do
        base="$(basename "$src")"
        avr-gcc -c -g -x assembler-with-cpp -flto "${mcu[@]}" "$src" -o "$obj/core/$base.o"
        objs+=("$obj/core/$base.o")
    done
    avr-gcc-ar rcs "$obj/core.a" "${objs[@]}"
    # the sketch itself with every warning an error (it is ours, unlike the core)
    avr-g++ "${cxxflags[@]}" -Wall -Wextra -Werror "${mcu[@]}" -x c++ "$SKETCH" \
        -o "$obj/feeder_board.ino.o"
    avr-gcc -w -Os -g -flto -fuse-linker-plugin -Wl,--gc-sections -mmcu=atmega328p \
        -o "$OUT/feeder_board.elf" "$obj/feeder_board.ino.o" "$obj/core.a" "-L$obj" -lm
    avr-objcopy -O ihex -R .eeprom "$OUT/feeder_board.elf" "$OUT/feeder_board.hex"
}

report_size() {
    # flash = .text + .data (initialised data is stored in flash), RAM = .data + .bss (static;
    # the stack comes on top of that at run time)
    local text data bss
    read -r text data bss < <(avr-size -A "$OUT/feeder_board.elf" |
        awk '$1==".text"{t=$2} $1==".data"{d=$2} $1==".bss"{b=$2} END{print t+0, d+0, b+0}')
    local flash=$((text + data)) ram=$((data + bss))
    local flash_pct=$((flash * 1000 / FLASH_BYTES)) ram_pct=$((ram * 1000 / RAM_BYTES))
    printf 'feeder_board.elf: flash %d B of %d B (%d.%d %%; %d B usable under the bootloader), RAM %d B of %d B static (%d.%d %%: .data %d + .bss %d)\n' \
        "$flash" "$FLASH_BYTES" $((flash_pct / 10)) $((flash_pct % 10)) "$UPLOAD_BYTES" \
        "$ram" "$RAM_BYTES" $((ram_pct / 10)) $((ram_pct % 10)) "$data" "$bss"
    printf '{"flash_bytes": %d, "flash_max_bytes": %d, "ram_bytes": %d, "ram_max_bytes": %d}\n' \
        "$flash" "$FLASH_BYTES" "$ram" "$RAM_BYTES" >"$OUT/size.json"
    local fail=0
    if [ $((flash * 100)) -gt $((UPLOAD_BYTES * LIMIT_PERCENT)) ]; then
        echo "firmware.sh: flash use above $LIMIT_PERCENT % of the Uno's $UPLOAD_BYTES usable bytes" >&2
        fail=1
    fi
    if [ $((ram * 100)) -gt $((RAM_BYTES * LIMIT_PERCENT)) ]; then
        echo "firmware.sh: static RAM use above $LIMIT_PERCENT % of $RAM_BYTES B" >&2
        fail=1
    fi
    return $fail
}

build_harness() {
    [ -d "$HIL_SRC" ] || return 0
    cc -std=gnu11 -O2 -Wall -Wextra -Werror -I/usr/include/simavr \
        -o "$OUT/feeder_hil" "$HIL_SRC"/feeder_hil.c \
        -lsimavrparts -lsimavr -lelf -lutil -lm -lpthread
    echo "harness: $OUT/feeder_hil"
}

cmd="${1:-}"
case "$cmd" in
    build)
        need_tools
        mkdir -p "$OUT"
        exec 9>"$OUT/.build.lock"
        flock 9  # one build at a time into $OUT (parallel test workers, a developer's hil run)
        start=$(date +%s%N)
        build_firmware
        report_size
        build_harness
        ms=$((($(date +%s%N) - start) / 1000000))
        printf 'built in %d.%01d s into %s\n' $((ms / 1000)) $((ms % 1000 / 100)) "$OUT"
        ;;
    hil)
        shift
        [ -x "$OUT/feeder_hil" ] && [ -f "$OUT/feeder_board.elf" ] || "$0" build >&2
        PY="${PYTHON:-$ROOT/.venv/bin/python}"
        [ -x "$PY" ] || PY=python3
        cd "$ROOT"
        exec "$PY" -m app.cli.firmware_hil --elf "$OUT/feeder_board.elf" \
            --harness "$OUT/feeder_hil" "$@"
        ;;
    *)
        echo "usage: scripts/firmware.sh build | hil [--trajectory linear] [--json]" >&2
        exit 2
        ;;
esac
