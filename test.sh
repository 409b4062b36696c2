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
# Every crate, program and test binary, once. Every later step uses these (the same
# package selection and features: `-p X` would resolve features anew and rebuild half
# the dependency tree): target/release/bogie, hostile, the native FMU cdylibs.
CARGO_ALL=(--release --workspace --all-features)
BIN="${CARGO_TARGET_DIR:-$PWD/target}/release"
step cargo build -q "${CARGO_ALL[@]}" --lib --bins --tests --examples
# Every platform's binaries (linux64 for glibc 2.17, win64, darwin64), the panic probe
# built the same way, and bogie.exe / hostile.exe for the runs under Wine.
step "$BIN/bogie" pack --also panic-probe --win64-bins bogie --win64-bins hostile
# The Rust tests, the hostile-caller suite among them (it loads the packed FMUs).
step cargo test "${CARGO_ALL[@]}"
step env BOGIE_CARGO_BUILT=1 tools/memcheck.sh
# The plumbing's unsafe C-boundary code under Miri (aliasing, uninitialised or
# out-of-bounds memory): its unit tests and the in-process toy model. Needs a nightly
# toolchain with miri and rust-src, added here if missing (about a minute cold).
if ! cargo +nightly miri --version >/dev/null 2>&1; then
  echo "test.sh: adding Miri (nightly toolchain, components miri and rust-src)"
  { rustup component add --toolchain nightly miri rust-src >/dev/null 2>&1 \
    || rustup toolchain install nightly --profile minimal --component miri,rust-src >/dev/null 2>&1; } \
    || { echo "test.sh: Miri cannot be installed: rustup toolchain install nightly --profile minimal --component miri,rust-src" >&2; exit 1; }
fi
step tools/miri.sh
# Benchmarks are not timed tests: CI only checks that the quick run works.
step "$BIN/bogie" bench --quick
step "$PY" -m pytest -q tests "$@"
