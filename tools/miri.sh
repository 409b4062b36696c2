#!/usr/bin/env bash
# The FMI plumbing's tests under Miri (undefined behaviour: aliasing, uninitialised or
# out-of-bounds memory, in the unsafe C-boundary code): fmi2-slave's unit tests and its
# in-process toy-model tests (fmi2-slave/tests/toy.rs). Needs a nightly toolchain with
# the miri and rust-src components:
#   rustup toolchain install nightly && rustup +nightly component add miri rust-src
# (./test.sh adds them if missing and runs this after the valgrind step).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo +nightly miri --version >/dev/null 2>&1 || {
  echo "miri.sh: no nightly Miri: rustup toolchain install nightly && rustup +nightly component add miri rust-src" >&2
  exit 1
}
cargo +nightly miri test -p fmi2-slave "$@"
