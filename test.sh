#!/usr/bin/env bash
# All the tests: Rust (physics, track, plumbing) and fmpy (the packed FMUs).
set -euo pipefail
source "$(dirname "$0")/tools/setup.sh"
cargo test --release --workspace --all-features
cargo run --release -q -p bogie -- pack
"$PY" -m pytest -q tests "$@"
