#!/usr/bin/env bash
# The hostile-caller suite, reduced, under valgrind memcheck against the packed .so
# files: fails on any invalid read/write, use of uninitialised memory, bad free or
# definite leak. Needs the FMUs packed first (`bogie pack`).
#
#   tools/memcheck.sh            # FMU_DIR defaults to <target>/fmu
#   HOSTILE_MEMCHECK_SEQUENCES=2000 tools/memcheck.sh   # a longer run
set -euo pipefail
cd "$(dirname "$0")/.."
TARGET="${CARGO_TARGET_DIR:-$PWD/target}"
export FMU_DIR="${FMU_DIR:-$TARGET/fmu}"
SEQ="${HOSTILE_MEMCHECK_SEQUENCES:-1000}"
# The programs (bogie, hostile); test.sh has built them already, with the features of
# the whole workspace (a build of `-p bogie` alone would resolve them anew).
[ -n "${BOGIE_CARGO_BUILT:-}" ] || cargo build --release -q -p bogie -p hostile --bins
# A short, sparse track: valgrind runs ~50x slower and the paper's track synthesis
# (6.4e6 phasor updates) would dominate; every code path stays the same.
# And a small detector reference (one speed row at the suite's 137 km/h, a grid of two
# degrees): parsing the shipped one (300 KB) takes ~1.5 s per initialisation under
# valgrind; the parser and scorer run the same code on either.
SMALL="$TARGET/hostile/small-reference.toml"
mkdir -p "$(dirname "$SMALL")"
"$TARGET/release/bogie" calibrate --speeds 137 --degrees 0.5,1 --seeds 3 --duration 20 --jobs 2 --out "$SMALL" > /dev/null
export HOSTILE_PRESET="${HOSTILE_PRESET:-track.components=20,track.length=300,track.fade_length=20,reference=$SMALL}"

if ! command -v valgrind >/dev/null; then
    echo "memcheck: installing valgrind" >&2
    if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
    $SUDO apt-get install -y -q valgrind >/dev/null || { $SUDO apt-get update -q >/dev/null && $SUDO apt-get install -y -q valgrind >/dev/null; }
fi
ls "$FMU_DIR"/*.fmu >/dev/null 2>&1 || { echo "memcheck: no .fmu in $FMU_DIR (run: cargo run --release -p bogie -- pack)" >&2; exit 1; }

start=$(date +%s)
# --error-exitcode makes any memcheck error fail the run; the suite itself exits 1 on
# a violated expectation. Definite leaks count as errors; "possibly lost" blocks
# (the watchdog thread still sleeping at exit) do not.
valgrind -q --error-exitcode=1 --leak-check=full --show-leak-kinds=definite \
    --errors-for-leak-kinds=definite --track-origins=yes --num-callers=30 \
    "$TARGET/release/hostile" cases fuzz "$SEQ"
echo "memcheck: clean ($(( $(date +%s) - start )) s, $SEQ fuzz sequences + all named cases, FMUs in $FMU_DIR)"
