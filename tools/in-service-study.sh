#!/usr/bin/env bash
# The detector in service: the detection study under the nuisances a train in service
# meets (`bogie study --accel/--speed-error/--gain/--joints/--sensor-fault`, see
# `bogie study --help`), for the paper's vehicle with the shipped reference and for each
# example vehicle (tools/vehicles/*.ssv) with a reference from `bogie calibrate`; then
# the commissioning paths under nuisances (paper's vehicle): learning online
# (`--learn 150`) and `bogie calibrate --healthy` on recordings made with a speed error
# or a gain mismatch.
#
#   tools/in-service-study.sh [OUT] [SEEDS] [PAIR_SEEDS]
#
# A part whose summary is in OUT already is not run again (remove OUT to run it all).
#
# For each example vehicle also a reference calibrated for a jointed line
# (`bogie calibrate --joints`) and the jointed-track parts with it.
#
# Writes OUT/<vehicle>.md (one line per nuisance: damper alarms on healthy runs,
# failures >= 50 % named right, single failures named "both", sensor faults named right
# within 3 s, sensors named without a fault), OUT/commissioning.md, and under
# OUT/<vehicle>/ each part's full study output (.txt) and summary (.md).
#
# The grid: 9 speeds (80..160 km/h) x (healthy; 50, 70, 90 % on either axle; both
# 50/50, 70/70, 90/90, 50/90, 90/50) x SEEDS track seeds (default 5), 24 s records with
# sensor noise and wheel lines; two nuisances at once on PAIR_SEEDS seeds (default 3);
# sensor faults on healthy runs only (from 12 s on, to the end); and the grid with the
# dampers failing in service, at 100 s of 124 s records (the detector has run on a
# healthy bogie first: a failure that starts then must not look like a sensor fault),
# its line labelled "failing at 100 s"; and the grid without a nuisance at the speeds between
# the reference's rows (85, 95, ..., 155 km/h), its line labelled "between the rows". The commissioning
# checks run 5 speeds x 3 seeds (their records are 185 s long). About 9 min on two free
# cores.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-out/in-service}"
SEEDS="${2:-5}"
PAIR_SEEDS="${3:-3}"
mkdir -p "$OUT"
bogie() { ./target/release/bogie "$@"; }
cargo build --release -q -p bogie
SPEEDS=80,90,100,110,120,130,140,150,160
BETWEEN=85,95,105,115,125,135,145,155
CONDITIONS=(--failures 0.5,0.7,0.9 --both 0.5/0.5,0.7/0.7,0.9/0.9,0.5/0.9,0.9/0.5)
GRID=(--speeds "$SPEEDS" --seeds "$SEEDS" "${CONDITIONS[@]}")
GRID_BETWEEN=(--speeds "$BETWEEN" --seeds "$SEEDS" "${CONDITIONS[@]}")
PAIRS=(--speeds "$SPEEDS" --seeds "$PAIR_SEEDS" "${CONDITIONS[@]}")
FAULTS=""
for k in dead stuck clip spikes burst gain0.5 gain2 nan; do FAULTS+="$k:1,$k:2,"; done
FAULTS="${FAULTS%,}"
t_all=$SECONDS
LEARNED="failing at 150 s"

# One part of a vehicle's study: VEHICLE PART, then the study's options. Its summary
# lines join the vehicle's table.
part() {
  local v="$1" p="$2"; shift 2
  local t0=$SECONDS
  if [ -s "$OUT/$v/$p.md" ]; then
    printf '  %-16s %-20s done before\n' "$v" "$p"
    return
  fi
  mkdir -p "$OUT/$v"
  bogie study "$@" --summary "$OUT/$v/$p.md.part" > "$OUT/$v/$p.txt"
  # A part of its own name: its line says so instead of "none".
  # LABEL names the part's lines: "none" becomes LABEL, every other line "LABEL, nuisance".
  if [ -n "${LABEL:-}" ]; then
    sed -i -e "3,\$ s/^| none |/| $LABEL |/" -e "3,\$ {/^| $LABEL |/! s/^| /| $LABEL, /}" "$OUT/$v/$p.md.part"
  fi
  mv "$OUT/$v/$p.md.part" "$OUT/$v/$p.md"
  printf '  %-16s %-20s %4d s  %s\n' "$v" "$p" $((SECONDS - t0)) "$(head -1 "$OUT/$v/$p.txt" | cut -d, -f1)"
}

# The study of one vehicle: NAME TITLE, then its vehicle and reference options.
vehicle() {
  local v="$1" title="$2"; shift 2
  local t0=$SECONDS
  local parts=(baseline between failing accel speed-error gain joints sensor-faults accel+speed-error gain+joints accel+gain
    learned learned+speed-error learned+gain learned+speed-error+gain)
  part "$v" baseline "${GRID[@]}" "$@"
  LABEL="between the rows" part "$v" between "${GRID_BETWEEN[@]}" "$@"
  LABEL="failing at 100 s" part "$v" failing "${GRID[@]}" "$@" --onset 100 --duration 124
  part "$v" accel "${GRID[@]}" "$@" --accel 0.3,-0.3,1.2,-1.2
  part "$v" speed-error "${GRID[@]}" "$@" --speed-error 0.05,-0.05
  part "$v" gain "${GRID[@]}" "$@" --gain 1.1/1,0.9/1,1/1.1,1/0.9
  part "$v" joints "${GRID[@]}" "$@" --joints
  part "$v" sensor-faults --speeds "$SPEEDS" --seeds "$SEEDS" --healthy-only "$@" --sensor-fault "$FAULTS"
  part "$v" accel+speed-error "${PAIRS[@]}" "$@" --accel 1.2,-1.2 --speed-error 0.05,-0.05
  part "$v" gain+joints "${PAIRS[@]}" "$@" --gain 1.1/1,1/0.9 --joints
  part "$v" accel+gain "${PAIRS[@]}" "$@" --accel 0.3,-1.2 --gain 1.1/1,1/0.9
  # A detector in service has learned its speed error and gain mismatch (4 independent
  # healthy windows, 40 s) long before a damper fails: the grid failing at 150 s.
  local late=(--onset 150 --duration 174)
  LABEL="$LEARNED" part "$v" learned "${GRID[@]}" "$@" "${late[@]}"
  LABEL="$LEARNED" part "$v" learned+speed-error "${PAIRS[@]}" "$@" "${late[@]}" --speed-error 0.05,-0.05
  LABEL="$LEARNED" part "$v" learned+gain "${PAIRS[@]}" "$@" "${late[@]}" --gain 1.1/1,0.9/1,1/1.1,1/0.9
  LABEL="$LEARNED" part "$v" learned+speed-error+gain "${PAIRS[@]}" "$@" "${late[@]}" --speed-error 0.05,-0.05 --gain 0.9/1
  {
    echo "### In service: $title"
    echo
    head -2 "$OUT/$v/baseline.md"
    for p in "${parts[@]}"; do tail -n +3 "$OUT/$v/$p.md"; done
    echo
    echo "9 speeds 80–160 km/h × $SEEDS track seeds ($PAIR_SEEDS for two nuisances at once), 24 s records with sensor noise and wheel lines; failures: 50, 70, 90 % on either axle and both 50/50, 70/70, 90/90, 50/90, 90/50 ($((108 * SEEDS)) runs per nuisance, $((9 * SEEDS)) healthy); sensor faults on healthy runs from 12 s to the end ($((9 * SEEDS)) runs per fault); \"between the rows\": the same grid without a nuisance at 85, 95, …, 155 km/h, between the reference's rows ($((96 * SEEDS)) runs, $((8 * SEEDS)) healthy); \"failing at 100 s\": the same grid in 124 s records, the dampers failing at 100 s (the verdict at the end of the record; the estimates count from 40 s on); \"$LEARNED\": 174 s records, the dampers failing at 150 s, after the detector has learned the speed error and the gain mismatch on the healthy bogie. $((SECONDS - t0)) s."
  } > "$OUT/$v.md"
  echo "$title: $((SECONDS - t0)) s, $OUT/$v.md"
}

echo "in-service study: $SEEDS seeds per speed, out: $OUT"
vehicle minden-deutz "Minden–Deutz bogie (the paper's), shipped reference"
for ssv in tools/vehicles/*.ssv; do
  v="$(basename "$ssv" .ssv)"
  mkdir -p "$OUT/$v"
  t0=$SECONDS
  if [ ! -s "$OUT/$v/ref-model.toml" ]; then
    bogie calibrate --ssv "$ssv" --out "$OUT/$v/ref-model.toml.part" | tail -1
    mv "$OUT/$v/ref-model.toml.part" "$OUT/$v/ref-model.toml"
    echo "  $v: calibrated from the model in $((SECONDS - t0)) s"
  fi
  vehicle "$v" "$v ($ssv), reference from bogie calibrate (model)" --ssv "$ssv" --reference "$OUT/$v/ref-model.toml"
  # A jointed line: the reference calibrated for it (`bogie calibrate --joints`).
  t0=$SECONDS
  if [ ! -s "$OUT/$v/ref-joints.toml" ]; then
    bogie calibrate --ssv "$ssv" --joints --out "$OUT/$v/ref-joints.toml.part" | tail -1
    mv "$OUT/$v/ref-joints.toml.part" "$OUT/$v/ref-joints.toml"
  fi
  LINE=(--ssv "$ssv" --reference "$OUT/$v/ref-joints.toml")
  part "$v" joints-line "${GRID[@]}" "${LINE[@]}" --joints
  part "$v" gain+joints-line "${PAIRS[@]}" "${LINE[@]}" --gain 1.1/1,1/0.9 --joints
  {
    echo
    echo "On a jointed line with the reference calibrated for it (\`bogie calibrate --joints\`):"
    echo
    head -2 "$OUT/$v/joints-line.md"
    for p in joints-line gain+joints-line; do tail -n +3 "$OUT/$v/$p.md"; done
  } >> "$OUT/$v.md"
  echo "  $v: jointed line in $((SECONDS - t0)) s"
done

# ---- commissioning under nuisances (the paper's vehicle) ----------------------------
C="$OUT/commissioning"
mkdir -p "$C"
t0=$SECONDS
SHORT=(--speeds 80,100,120,140,160 --seeds 3 --failures 0.5,0.9 --both 0.9/0.9)
# Learning online: 150 s healthy, the failure at 155 s, 30 s to find it; with the
# shipped reference's signatures and with the rule (no reference).
LEARN=(--learn 150 --onset 155 --duration 185)
SHIPPED=(--reference fmu-detector/resources/reference.toml)
part commissioning learn-model "${SHORT[@]}" "${LEARN[@]}" "${SHIPPED[@]}" --speed-error 0,0.05,-0.05
part commissioning learn-model-gain "${SHORT[@]}" "${LEARN[@]}" "${SHIPPED[@]}" --gain 1.1/1,1/0.9
part commissioning learn-rule "${SHORT[@]}" "${LEARN[@]}" --speed-error 0,0.05,-0.05
part commissioning learn-rule-gain "${SHORT[@]}" "${LEARN[@]}" --gain 1.1/1,1/0.9
# Healthy recordings (150 s at each speed, seeds 201..) made with a nuisance, a
# reference from them (model signatures), and the study under the same nuisance.
healthy() { # NAME, then the nuisance options of the recordings and the study
  local name="$1"; shift
  local recs=() i=0
  if [ -s "$C/healthy-$name.md" ]; then
    printf '  %-16s %-20s done before\n' commissioning "healthy-$name"
    return
  fi
  for s in ${SPEEDS//,/ }; do
    bogie record --speed "$s" --seed $((201 + i)) --duration 150 "$@" --out "$C/$name-$s.csv" > /dev/null
    recs+=("$C/$name-$s.csv")
    i=$((i + 1))
  done
  bogie calibrate --healthy "${recs[@]}" --signatures model --out "$C/ref-$name.toml" | tail -1
  rm -f "${recs[@]}"
  part commissioning "healthy-$name" "${GRID[@]}" --reference "$C/ref-$name.toml" "$@"
}
healthy speed-error+5 --speed-error 0.05
healthy gain1.1x1 --gain 1.1/1
{
  echo "### Commissioning under nuisances: Minden–Deutz bogie"
  echo
  echo "Learning online (\`--learn 150 --onset 155 --duration 185\`, 5 speeds × 3 seeds × (healthy, 50 and 90 % on either axle, both 90/90)), with the shipped reference's failure signatures (model) and with the rule:"
  echo
  for p in learn-model learn-rule; do
    echo "#### $p"
    echo
    cat "$C/$p.md"
    tail -n +3 "$C/$p-gain.md"
    echo
  done
  echo "\`bogie calibrate --healthy\` on 150 s healthy recordings at each of the 9 speeds made with the nuisance (model signatures), then the study (9 speeds × $SEEDS seeds) under the same nuisance with that reference:"
  echo
  head -2 "$C/healthy-speed-error+5.md"
  for p in healthy-speed-error+5 healthy-gain1.1x1; do tail -n +3 "$C/$p.md"; done
  echo
  echo "$((SECONDS - t0)) s."
} > "$OUT/commissioning.md"
echo "commissioning: $((SECONDS - t0)) s, $OUT/commissioning.md"
echo "in-service study: $((SECONDS - t_all)) s in all, tables in $OUT"
