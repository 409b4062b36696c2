#!/usr/bin/env bash
# All the tests: Rust (physics, track, plumbing, detector, master), the packed FMUs
# through their C API (hostile-caller suite, then the same under valgrind), and fmpy
# (the packed FMUs, the master, the SSP system in independent masters); the binaries
# of every platform (tests/test_platforms.py: glibc 2.17, Windows under Wine, macOS
# as far as it can be checked here).
set -euo pipefail
source "$(dirname "$0")/tools/setup.sh"
# The code as committed: formatted (rustfmt.toml) and clippy-clean, warnings as errors.
cargo fmt --all --check
cargo clippy --release -q --workspace --all-targets --all-features -- -D warnings
cargo test --release --workspace --all-features --exclude hostile
# Every platform's binaries (linux64 for glibc 2.17, win64, darwin64), the panic probe
# built the same way, and bogie.exe / hostile.exe for the runs under Wine.
cargo run --release -q -p bogie -- pack --also panic-probe --win64-bins bogie --win64-bins hostile
# The native build, for the test that the glibc-2.17 binaries give its bits.
cargo build --release -q --lib -p fmu-bogie -p fmu-detector
cargo test --release -p hostile
tools/memcheck.sh
# Benchmarks are not timed tests: CI only checks that the quick run works.
cargo run --release -q -p bogie -- bench --quick
"$PY" -m pytest -q tests "$@"
