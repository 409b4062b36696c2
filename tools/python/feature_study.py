"""What a candidate window feature would add to the detector's verdict, measured on the
independent 6-DOF model of tests/test_in_service.py (numpy/scipy, not BogieTrack).

A fresh detector tolerates a speed signal 5 % off and a gain mismatch of 10 % between
its channels (docs/in-service.md). Two failures then hide behind those nuisances:

- a gain offset moves ln(rms2/rms1) as the second damper of a pair does, so a pair
  reads as a single failure (``--part gain``);
- a lag scale moves the correlation function as some pairs do (50/50 % at 100 km/h,
  50/90 % at 85 km/h on the paper's vehicle), so the pair reads as a healthy bogie
  under a speed error (``--part speed``).

The script computes, per 8 s window of band-passed signals, the correlation features the
detector reads (C at tau, the asymmetry C(1.25 tau) - C(0.75 tau), C(0), C(tau/2),
C(3 tau/2); ln(rms2/rms1)) and a candidate: each channel's own correlation coefficient
at tau/8 (r1, r2), which no gain changes. It prints

- ``--part gain``: the separation of a single failure from the pair that shares its
  degree, in standard deviations along the discriminant, cross-validated over two
  halves of the track seeds, for each feature set;
- ``--part speed``: the squared Mahalanobis distance from the healthy mean that is left
  of a window after the best lag scale within +-5 % (the healthy windows' own, for
  scale), for each feature set.

    .venv/bin/python tools/python/feature_study.py --part speed --kmh 100 --pair 0.5,0.5
    .venv/bin/python tools/python/feature_study.py --part gain --vehicle tools/vehicles/light-highspeed.ssv
"""

import argparse
import pathlib
import sys
import xml.etree.ElementTree as ET

import numpy as np
from scipy import signal

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
import test_in_service as model  # noqa: E402  (the independent model and its runs)

WINDOW = 8.0  # s
HOP = 2.0  # s between the windows of a record
DURATION = 24.0  # s per record
NAMES = ("ccc", "asym", "c0", "c_half", "c_1.5tau", "ln_rms2_rms1", "r1", "r2")
SETS = {"correlation": [0, 1, 2, 3, 4], "correlation + ln_rms": [0, 1, 2, 3, 4, 5],
        "correlation + r1, r2": [0, 1, 2, 3, 4, 6, 7], "all": list(range(8))}


def vehicle(ssv):
    """The model's parameters with the bogie.* values of an SSP parameter file."""
    ns = {"ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    for p in ET.parse(ssv).getroot().iterfind(".//ssv:Parameter", ns):
        name = p.get("name")
        if name.startswith("bogie.") and name[6:] in model.P:
            model.P[name[6:]] = float(p.find("ssv:Real", ns).get("value"))


def corr(x, y, lag):
    """The correlation coefficient of x[n - lag] and y[n] (fractional lag, samples)."""
    def at(k):
        a, b = x[: len(x) - k] - x[: len(x) - k].mean(), y[k:] - y[k:].mean()
        return (a @ b) / np.sqrt((a @ a) * (b @ b))
    k = int(np.floor(lag))
    return (1 - (lag - k)) * at(k) + (lag - k) * at(k + 1)


def features(a1, a2, tau):
    """The window's features (NAMES) at the lag tau (samples)."""
    return np.array([corr(a1, a2, tau), corr(a1, a2, 1.25 * tau) - corr(a1, a2, 0.75 * tau), corr(a1, a2, 0),
                     corr(a1, a2, 0.5 * tau), corr(a1, a2, 1.5 * tau), np.log(np.std(a2) / np.std(a1)),
                     corr(a1, a1, tau / 8), corr(a2, a2, tau / 8)])


def windows(kmh, d1, d2, seeds, shape, scales=(1.0,)):
    """Features per window (and lag scale): array (windows, scales, features)."""
    v = kmh / 3.6
    sos = signal.butter(4, [v / 120, v / 3], btype="band", output="sos", fs=model.FS)
    tau = 2 * model.P["a_b"] / v * model.FS
    out = []
    for s in seeds:
        a1, a2, _, _ = model.make(model.Run(kmh, dur=DURATION, d1=d1, d2=d2, seed=s, shape=shape))
        a1, a2 = signal.sosfilt(sos, a1), signal.sosfilt(sos, a2)
        for t0 in np.arange(2.0, DURATION - WINDOW + 1e-9, HOP):
            i = slice(int(t0 * model.FS), int((t0 + WINDOW) * model.FS))
            out.append([features(a1[i], a2[i], k * tau) for k in scales])
    return np.array(out)


def separation(a, b):
    """Cross-validated separation of two classes of windows (rows): the discriminant of
    one half of each, the standardised distance of the other half's means along it."""
    h = len(a) // 2
    seps = []
    for train, test in ((slice(0, h), slice(h, None)), (slice(h, None), slice(0, h))):
        w = np.linalg.solve(0.5 * (np.cov(a[train].T) + np.cov(b[train].T)), a[train].mean(0) - b[train].mean(0))
        pa, pb = a[test] @ w, b[test] @ w
        seps.append((pa.mean() - pb.mean()) / np.sqrt(0.5 * (pa.var() + pb.var())))
    return np.mean(seps)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--part", choices=("gain", "speed"), required=True)
    ap.add_argument("--vehicle", help="an SSP parameter file (tools/vehicles/*.ssv); default the paper's bogie")
    ap.add_argument("--kmh", type=float, nargs="+", default=[90.0, 130.0])
    ap.add_argument("--pair", default="0.5,0.5", help="--part speed: the pair's degrees d1,d2")
    ap.add_argument("--shape", type=int, default=0, help="the track (tests/test_in_service.py TRACKS)")
    ap.add_argument("--seeds", type=int, default=8, help="track sections per class")
    a = ap.parse_args()
    if a.vehicle:
        vehicle(a.vehicle)
    seeds = range(1, a.seeds + 1)
    for kmh in a.kmh:
        if a.part == "gain":
            for single, pair in (((0.5, 0), (0.5, 0.5)), ((0.7, 0), (0.7, 0.7)), ((0.9, 0), (0.9, 0.5))):
                s, p = windows(kmh, *single, seeds, a.shape)[:, 0], windows(kmh, *pair, seeds, a.shape)[:, 0]
                print(f"{kmh:g} km/h, {single} against {pair}: "
                      + ", ".join(f"{k} {separation(s[:, i], p[:, i]):.2f}" for k, i in SETS.items()))
            continue
        scales = np.linspace(0.95, 1.05, 21)
        ref = windows(kmh, 0, 0, range(101, 101 + a.seeds), a.shape)[:, 0]
        healthy = windows(kmh, 0, 0, seeds, a.shape, scales)
        pair = windows(kmh, *map(float, a.pair.split(",")), range(201, 201 + a.seeds), a.shape, scales)
        for k, i in SETS.items():
            mu, ci = ref[:, i].mean(0), np.linalg.inv(np.cov(ref[:, i].T))
            left = [np.median(np.einsum("wsi,ij,wsj->ws", x[:, :, i] - mu, ci, x[:, :, i] - mu).min(1))
                    for x in (healthy, pair)]
            print(f"{kmh:g} km/h, pair {a.pair}, {k} ({len(i)} features): left after the best lag scale "
                  f"(median d2): healthy {left[0]:.1f}, pair {left[1]:.1f}")


if __name__ == "__main__":
    main()
