"""Run BogieTrack.fmu with fmpy, healthy and with a failed damper, and report the
RMS accelerations of the bogie frame above each axle (the two sensors of the paper)."""

import argparse
import csv
import os
import pathlib
import sys

import numpy as np
from fmpy import simulate_fmu

ROOT = pathlib.Path(__file__).resolve().parents[2]


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--fmu", default=str(ROOT / "target" / "fmu" / "BogieTrack.fmu"))
    ap.add_argument("--speed", type=float, default=137.0, help="km/h")
    ap.add_argument("--duration", type=float, default=20.0, help="s")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default="out")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    cases = [("healthy", {}), ("axle 1 damper 70 % failed", {"damper1_failure": 0.7}),
             ("axle 2 damper 70 % failed", {"damper2_failure": 0.7})]
    print(f"BogieTrack, {a.speed:g} km/h, {a.duration:g} s, track seed {a.seed}, 2048 Hz")
    print(f"{'case':28s} {'RMS a_b1':>10s} {'RMS a_b2':>10s}   (m/s2)")
    base = None
    for name, start in cases:
        start = dict(start, V=a.speed / 3.6, **{"track.seed": a.seed})
        r = simulate_fmu(a.fmu, stop_time=a.duration, step_size=1 / 2048, output_interval=1 / 2048,
                         start_values=start, output=["a_b1", "a_b2", "eta1", "eta2"])
        rms = [float(np.sqrt(np.mean(r[c] ** 2))) for c in ("a_b1", "a_b2")]
        base = base or rms
        rel = "" if rms is base else "   (%+.1f %%, %+.1f %%)" % tuple(100 * (x / b - 1) for x, b in zip(rms, base))
        print(f"{name:28s} {rms[0]:10.3f} {rms[1]:10.3f}{rel}")
        fn = pathlib.Path(a.out) / ("bogie_" + name.split(" damper")[0].replace(" ", "") + ".csv")
        with open(fn, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(r.dtype.names)
            w.writerows(r.tolist())
    print(f"time series written to {a.out}/bogie_*.csv")


if __name__ == "__main__":
    sys.exit(main())
