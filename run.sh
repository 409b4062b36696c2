#!/usr/bin/env bash
# The main job: build and pack the FMUs, run the bogie on the paper's track
# (137 km/h, 20 s) healthy and with a failed damper, print what the accelerometers see.
set -euo pipefail
source "$(dirname "$0")/tools/setup.sh"
cargo run --release -q -p bogie -- pack
"$PY" tools/python/demo.py --out out "$@"
