#!/usr/bin/env bash
# All the tests: Rust (physics, track, plumbing, detector, master), the packed FMUs
# through their C API (hostile-caller suite, then the same under valgrind), and fmpy
# (the packed FMUs, the master, the SSP system in independent masters); the binaries
# of every platform (tests/test_platforms.py: glibc 2.17, Windows under Wine, macOS
# as far as it can be checked here).
set -euo pipefail
source "$(dirname "$0")/tools/setup.sh"
# Each step's wall time, summed up at the end (and on failure, up to the failing step).
TIMES=("$(printf '%5d s  %s' $SECONDS "set-up (tools/setup.sh)")")
step() { local t0=$SECONDS; "$@"; TIMES+=("$(printf '%5d s  %s' $((SECONDS - t0)) "$*")"); }
report() { printf 'test.sh: time per step\n'; printf '  %s\n' "${TIMES[@]}"; }
trap report EXIT
# The code as committed: formatted (rustfmt.toml) and clippy-clean, warnings as errors.
step cargo fmt --all --check
step cargo clippy --release -q --workspace --all-targets --all-features -- -D warnings
step cargo test --release --workspace --all-features --exclude hostile
# Every platform's binaries (linux64 for glibc 2.17, win64, darwin64), the panic probe
# built the same way, and bogie.exe / hostile.exe for the runs under Wine.
step cargo run --release -q -p bogie -- pack --also panic-probe --win64-bins bogie --win64-bins hostile
# The native build, for the test that the glibc-2.17 binaries give its bits.
step cargo build --release -q --lib -p fmu-bogie -p fmu-detector
step cargo test --release -p hostile
step tools/memcheck.sh
# Benchmarks are not timed tests: CI only checks that the quick run works.
step cargo run --release -q -p bogie -- bench --quick
step "$PY" -m pytest -q tests "$@"
