#!/usr/bin/env bash
# The detection study of one vehicle, every way the detector can be calibrated for it
# (docs/calibration.md): out of the box (the shipped reference),
# calibrated from the model, from healthy recordings (with and without the vehicle's
# parameters), and learning online. Writes OUT/<case>.md (the compact tables) and
# OUT/<case>.txt (the full study output), and prints the summary line of each.
#
#   tools/vehicle-study.sh [VEHICLE.ssv] [OUT] [SPEEDS]
#
# Seeds: the study runs on track seeds 1..5; calibration from the model uses 101..116,
# the healthy recordings 201.., none of them the study's.
set -euo pipefail
cd "$(dirname "$0")/.."
SSV="${1:-}"
OUT="${2:-out/vehicle-study}"
SPEEDS="${3:-80,90,100,110,120,130,140,150,160}"
mkdir -p "$OUT"
bogie() { ./target/release/bogie "$@"; }
cargo build --release -q -p bogie
veh=()
[ -n "$SSV" ] && veh=(--ssv "$SSV")
run() { # case, then study arguments
  local name="$1"; shift
  bogie study --speeds "$SPEEDS" "${veh[@]}" --table "$OUT/$name.md" "$@" > "$OUT/$name.txt" 2>&1 || true
  printf '%-22s %s\n' "$name:" "$(grep -E '^(target|early|onset)' "$OUT/$name.txt" | tr '\n' ' ')"
}
t0=$(date +%s)
# Out of the box: the shipped reference, made for the Minden-Deutz bogie.
[ -n "$SSV" ] && run out-of-the-box --any-reference
# From the model.
bogie calibrate "${veh[@]}" --out "$OUT/ref-model.toml" | tail -1
run model --reference "$OUT/ref-model.toml"
# From healthy recordings at the study's speeds (150 s each, seeds 201..).
recs=()
i=0
for s in ${SPEEDS//,/ }; do
  bogie record "${veh[@]}" --speed "$s" --seed $((201 + i)) --duration 150 --out "$OUT/healthy-$s.csv" > /dev/null
  recs+=("$OUT/healthy-$s.csv")
  i=$((i + 1))
done
bogie calibrate --healthy "${recs[@]}" "${veh[@]}" --signatures model --out "$OUT/ref-healthy.toml" | tail -1
run healthy --reference "$OUT/ref-healthy.toml"
# The same recordings, signatures by the vehicle-independent rule (no model).
bogie calibrate --healthy "${recs[@]}" "${veh[@]}" --signatures rule --out "$OUT/ref-healthy-rule.toml" | tail -1
run healthy-rule --reference "$OUT/ref-healthy-rule.toml"
rm -f "${recs[@]}"
# Learning online: 150 s healthy, then the failure at 155 s, 30 s to find it.
run learn-rule --learn 150 --onset 155 --duration 185
run learn-model --learn 150 --onset 155 --duration 185 --reference "$OUT/ref-model.toml"
# Early detection with the model reference: failures from 12 s on.
run model-onset --reference "$OUT/ref-model.toml" --onset 12 --duration 30
echo "vehicle study ${SSV:-default vehicle}: $(( $(date +%s) - t0 )) s, tables in $OUT"
