#!/usr/bin/env bash
# The main job: build and pack the FMUs (and the SSP system), run the monitoring
# system (BogieTrack -> CccDetector) in our FMI master at 137 km/h for 20 s, once with
# healthy dampers and once with the axle-2 damper failing by 70 % at t = 8 s, and print
# the two verdicts side by side with where the results and plots are.
set -euo pipefail
source "$(dirname "$0")/tools/setup.sh"
cargo run --release -q -p bogie -- pack
bogie() { cargo run --release -q -p bogie -- "$@"; }
bogie simulate --speed 137 --duration 20 --out out/healthy --quiet > /dev/null
bogie simulate --speed 137 --duration 20 --failure 2:0.7@8 --out out/failed --quiet > /dev/null
echo
echo "BogieMonitoring, 137 km/h, 20 s, paper track (seed 1), 2048 Hz exchange:"
awk -F' : ' '
  function pad(s, w,   x, n) { x = s; n = gsub(/²/, "", x); return sprintf("%-" (w + n) "s", s) }
  FNR == NR { key[FNR] = $1; a[FNR] = $2; n = FNR; next }
  { b[FNR] = $2 }
  END {
    printf "%-10s | %s | %s\n", "", pad("healthy dampers (out/healthy)", 40), "axle-2 damper 70 % failed from 8 s (out/failed)"
    for (i = 1; i <= n; i++) if (key[i] !~ /^(results|scenario|wall)/) printf "%-10s | %s | %s\n", key[i], pad(a[i], 40), b[i]
  }' out/healthy/summary.txt out/failed/summary.txt
echo
echo "plots: out/{healthy,failed}/{accelerations,spectra,ccc}.svg; every output: out/*/results.csv"
