#!/usr/bin/env bash
# The whole-vehicle study (docs/vehicle.md): each bogie of an SSP system (default
# target/fmu/WholeVehicle.ssp) calibrated on the whole system, then studied with that
# reference, with the shipped one, for failures on the other bogie, and with a carbody 30 %
# heavier (a loaded vehicle; the reference calibrated empty). Writes OUT/<case>.md (compact
# tables) and OUT/<case>.txt (full output), and prints the summary line of each.
#
#   tools/whole-vehicle-study.sh [OUT] [SYSTEM.ssp] [SPEEDS]
#
# The calibration takes about 4 minutes per bogie on two cores at 80–160 km/h, the studies a few more
# (the front bogie failing at 150 s about 6, at 60 s about 3).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-out/whole-vehicle}"
SSP="${2:-target/fmu/WholeVehicle.ssp}"
SPEEDS="${3:-80,90,100,110,120,130,140,150,160}"
mkdir -p "$OUT"
cargo build --release -q -p bogie
BIN="$OUT/bogie"            # a copy: rebuilding target/release meanwhile does not touch it
cp target/release/bogie "$BIN"
cp "$SSP" "$OUT/system.ssp"
SYS="$OUT/system.ssp"
CONDITIONS=(--failures 0.5,0.7,0.9 --both 0.5/0.5,0.7/0.7,0.9/0.9,0.5/0.9,0.9/0.5)
GRID=(--speeds "$SPEEDS" --seeds 5 "${CONDITIONS[@]}")
M_C=$(python3 -c "import re,sys,zipfile; z=zipfile.ZipFile(sys.argv[1]); x=z.read('resources/CarBody.fmu'); import io; m=zipfile.ZipFile(io.BytesIO(x)).read('modelDescription.xml').decode(); print(float(re.search(r'name=\"m_c\"[^>]*>\s*<Real[^>]*start=\"([^\"]+)\"', m).group(1)))" "$SYS")
HEAVY=$(python3 -c "print(1.3 * $M_C)")
run() { # case, then study arguments
  local name="$1"; shift
  "$BIN" study --ssp "$SYS" --table "$OUT/$name.md" "$@" > "$OUT/$name.txt" 2>&1 || true
  printf '%-26s %s\n' "$name:" "$(grep -E '^target' "$OUT/$name.txt" | tr '\n' ' ')"
}
alarms() { # the damper alarms of a study's run table: right axle + other verdicts + false alarms
  awk -F' [|] ' '/^[|] [0-9]+ [|] (healthy|a[12] |both )/ {
      n++; if ($2 == "healthy") { split($5, h, "/"); a += h[1] }
      else { split($3, r, "/"); a += r[1]; if ($4 != "–") a += split($4, o, ",") } }
    END { printf "damper alarms: %d in %d cells of 5 runs\n", a, n }' "$1"
}
t0=$(date +%s)
for b in front rear; do
  other=$([ "$b" = front ] && echo rear || echo front)
  "$BIN" calibrate --ssp "$SYS" --bogie "$b" --speeds "$SPEEDS" --out "$OUT/$b-ref.toml" 2>&1 | tail -1
  run "$b-calibrated" --bogie "$b" "${GRID[@]}" --reference "$OUT/$b-ref.toml"
  # The detector in service has learned its speed error and gain mismatch before a damper
  # fails: the grid failing at 150 s of 174 s, and at 60 s of 84 s (the estimates count
  # from 40 s on; 3 seeds, the front bogie).
  if [ "$b" = front ]; then
    for at in 150 60; do
      run "$b-failing-at-$at" --bogie "$b" --speeds "$SPEEDS" --seeds 3 "${CONDITIONS[@]}" --reference "$OUT/$b-ref.toml" --onset "$at" --duration $((at + 24))
    done
  fi
  run "$b-shipped" --bogie "$b" "${GRID[@]}"
  "$BIN" study --ssp "$SYS" --bogie "$b" --failures-on "$other" "${GRID[@]}" --reference "$OUT/$b-ref.toml" \
    > "$OUT/$b-failures-on-$other.txt" 2>&1 || true
  printf '%-26s %s\n' "$b-failures-on-$other:" "$(alarms "$OUT/$b-failures-on-$other.txt")"
  run "$b-heavy-carbody" --bogie "$b" "${GRID[@]}" --reference "$OUT/$b-ref.toml" --set "carbody.m_c=$HEAVY"
done
echo "whole-vehicle study: $(( $(date +%s) - t0 )) s, tables in $OUT"
