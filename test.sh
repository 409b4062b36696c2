#!/usr/bin/env bash
# All the tests: Rust (physics, track, plumbing, detector, master), the packed FMUs
# through their C API (hostile-caller suite, then the same under valgrind), and fmpy
# (the packed FMUs, the master, the SSP system in independent masters).
set -euo pipefail
source "$(dirname "$0")/tools/setup.sh"
cargo test --release --workspace --all-features --exclude hostile
cargo run --release -q -p bogie -- pack
cargo test --release -p hostile
tools/memcheck.sh
# Benchmarks are not timed tests: CI only checks that the quick run works.
cargo run --release -q -p bogie -- bench --quick
"$PY" -m pytest -q tests "$@"
