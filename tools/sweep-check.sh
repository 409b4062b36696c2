#!/usr/bin/env bash
# The same answers everywhere, on the default study grid (675 runs of 24 s):
#   1. `bogie study` (its printout, its summary, its scenario table);
#   2. `bogie sweep --in-process` on that table, locally on all cores;
#   3. `python -m bogie_sweep --in-process` on a Dask LocalCluster of 2 worker
#      processes over loopback TCP;
# the three summaries must be identical (every column but the wall times).
#   4. The SSP system in our master (`bogie sweep --ssp`, no sensor noise) against
#      the in-process runner without noise: verdicts and suspect axles compared.
# With BOGIE_BASE=path/to/an/older/bogie, its `bogie study` printout is compared with
# ours (all but the line with the elapsed time).
# Usage: tools/sweep-check.sh [OUT_DIR]   (about 5 min on 2 cores)
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
PY="${PY:-$ROOT/.venv/bin/python}"
BOGIE="${BOGIE_BIN:-$ROOT/target/release/bogie}"
SSP="${SSP:-$ROOT/target/fmu/BogieMonitoring.ssp}"
D="${1:-$ROOT/out/sweep-check}"
rm -rf "$D" && mkdir -p "$D"
t() { local s=$SECONDS; "$@"; echo "  ($((SECONDS - s)) s)" >&2; }
echo "1. bogie study"
t "$BOGIE" study --out "$D/study" --scenarios-out "$D/grid.csv" > "$D/study.txt"
if [ -n "${BOGIE_BASE:-}" ]; then
  "$BOGIE_BASE" study > "$D/study-base.txt"
  if diff <(grep -v '^detector: ' "$D/study-base.txt") <(grep -v '^detector: ' "$D/study.txt") > "$D/study.diff"; then
    echo "   printout identical to $BOGIE_BASE's (but for the elapsed time)"
  else
    echo "   printout DIFFERS from $BOGIE_BASE's: $D/study.diff"; exit 1
  fi
fi
echo "2. bogie sweep --in-process (local)"
t "$BOGIE" sweep --in-process --scenarios "$D/grid.csv" --out "$D/local" --quiet
echo "3. python -m bogie_sweep --in-process (Dask LocalCluster, 2 workers, TCP)"
BOGIE_BIN="$BOGIE" PYTHONPATH="$ROOT/tools/python" t "$PY" -m bogie_sweep --in-process --scenarios "$D/grid.csv" --out "$D/dask" --workers 2 2>/dev/null
echo "4. bogie sweep --ssp and --in-process without sensor noise"
awk -F, -v OFS=, 'NR > 1 { $5 = 0 } 1' "$D/grid.csv" > "$D/grid-clean.csv"   # column 5: nuisance
cut -d, -f5 --complement "$D/grid-clean.csv" > "$D/grid-ssp.csv"
t "$BOGIE" sweep --in-process --scenarios "$D/grid-clean.csv" --out "$D/clean" --quiet
t "$BOGIE" sweep --ssp "$SSP" --scenarios "$D/grid-ssp.csv" --out "$D/ssp" --quiet
"$PY" - "$D" <<'EOF'
import sys, pathlib
import pyarrow.parquet as pq
d = pathlib.Path(sys.argv[1])
t = {k: pq.read_table(d / k / "summary.parquet") for k in ("study", "local", "dask", "clean", "ssp")}
n = t["study"].num_rows
same = lambda a, b: t[a].drop(["wall_s"]).equals(t[b].drop(["wall_s"]))
print(f"study: {n} runs; local sweep == study: {same('local', 'study')}; Dask sweep == local sweep: {same('dask', 'local')}")
ok = same("local", "study") and same("dask", "local") and n == 675
c, s = t["clean"].to_pylist(), t["ssp"].to_pylist()
agree = sum(a["run"] == b["run"] and a["verdict"] == b["verdict"] and a["suspect_axle"] == b["suspect_axle"] for a, b in zip(c, s))
dccc = max(abs(a["mean_ccc"] - b["mean_ccc"]) for a, b in zip(c, s) if a["mean_ccc"] is not None and b["mean_ccc"] is not None)
print(f"without noise, SSP system in our master vs in-process runner: verdict and suspect axle agree in {agree}/{len(c)} runs; "
      f"mean CCC differs by at most {dccc:.4f} (in-process: mean over windows; SSP: over the valid samples)")
print("IDENTICAL" if ok else "DIFFERENT")
sys.exit(0 if ok else 1)
EOF
