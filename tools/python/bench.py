#!/usr/bin/env python3
"""The fmpy and scipy rows of `bogie bench`.

Run by `bogie bench`, or alone: `python tools/python/bench.py [--quick] [--fmu-dir DIR]`.
Every row runs in its own subprocess (so its peak memory is its own) and prints one
line `ROW<TAB>name<TAB>sim_s<TAB>samples<TAB>wall_s<TAB>cpu_s<TAB>peak_kib<TAB>note`;
lines starting with NOTE are remarks for the table. Timings are the best (smallest) of the repeats, as in `bogie bench`.

Rows:
- fmpy-bogie: BogieTrack alone in a plain fmpy loop at 2048 Hz (set V, doStep, get
  a_b1, a_b2): what a user's CI script does.
- fmpy-coupled: BogieTrack -> CccDetector in a plain fmpy loop (if CccDetector.fmu exists).
- scipy-RK45, scipy-Radau, scipy-LSODA: the same equations (force form, written here
  with numpy, independent of the FMU's matrices) in solve_ivp, driven by the FMU's
  own track, at the loosest tolerance (from a ladder) whose error against an
  exact reference reaches the FMU's own error at 2048 Hz; time and error reported.
  Reference: DOP853 at rtol 1e-12 on the same equations. The track input for scipy
  is a cubic spline through the FMU's eta1, eta2 sampled at 32768 Hz (its
  interpolation error is far below every error compared here).
- numpy-ccc: a numpy/scipy windowed CCC (Butterworth band-pass with sosfilt, then per
  hop an FFT cross-correlation over the lag range, Pearson-normalised) at the
  detector's default window, hop and lag range.
"""

import argparse
import json
import os
import pathlib
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

H = 1.0 / 2048.0
V = 137.0 / 3.6
X0 = 200.0  # m: start where the track is fully faded in


def peak_kib():
    return float(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)


def row_line(name, sim_s, samples, wall, cpu, note=""):
    return f"ROW\t{name}\t{sim_s:e}\t{samples:e}\t{wall:e}\t{cpu:e}\t{peak_kib():e}\t{note}"


def timed(fn, repeats):
    walls, cpus, out = [], [], None
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.thread_time()
        out = fn()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.thread_time() - c0)
    return float(np.min(walls)), float(np.min(cpus)), out


# ---- fmpy -----------------------------------------------------------------------

def open_fmu(path, name, params=None):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(path)
    d = extract(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    for k, x in (params or {}).items():
        s.setReal([vr[k]], [x])
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s, vr


def row_fmpy_bogie(fmu_dir, quick):
    sim = 1.0 if quick else 4.0
    n = int(round(sim / H))

    def run():
        s, vr = open_fmu(str(fmu_dir / "BogieTrack.fmu"), "bogie")
        v, ab = [vr["V"]], [vr["a_b1"], vr["a_b2"]]
        t0 = time.perf_counter(), time.thread_time()
        for k in range(n):
            s.setReal(v, [V])
            s.doStep(k * H, H)
            s.getReal(ab)
        t1 = time.perf_counter(), time.thread_time()
        s.terminate()
        s.freeInstance()
        return t1[0] - t0[0], t1[1] - t0[1]

    wall, cpu = best_of(run)
    return row_line("fmpy-bogie", sim, n, wall, cpu, "plain fmpy loop, 2048 Hz")


def best_of(run, repeats=3):
    """Best (wall, CPU) seconds of `repeats` calls of run()."""
    res = [run() for _ in range(repeats)]
    return float(np.min([r[0] for r in res])), float(np.min([r[1] for r in res]))


def row_fmpy_coupled(fmu_dir, quick):
    sim = 1.0 if quick else 4.0
    n = int(round(sim / H))

    def run():
        b, bv = open_fmu(str(fmu_dir / "BogieTrack.fmu"), "bogie")
        c, cv = open_fmu(str(fmu_dir / "CccDetector.fmu"), "detector")
        bV, bab = [bv["V"]], [bv["a_b1"], bv["a_b2"]]
        cin, cout = [cv["a1"], cv["a2"], cv["V"]], [cv["ccc"]]
        t0 = time.perf_counter(), time.thread_time()
        ab = b.getReal(bab)
        for k in range(n):
            t = k * H
            c.setReal(cin, [ab[0], ab[1], V])
            b.setReal(bV, [V])
            b.doStep(t, H)
            c.doStep(t, H)
            ab = b.getReal(bab)
            c.getReal(cout)
        t1 = time.perf_counter(), time.thread_time()
        for s in (b, c):
            s.terminate()
            s.freeInstance()
        return t1[0] - t0[0], t1[1] - t0[1]

    wall, cpu = best_of(run)
    return row_line("fmpy-coupled", sim, n, wall, cpu, "plain fmpy loop, 2048 Hz exchange")


# ---- the equations in numpy (force form, docs/model.md, "Equations of motion"; the deviation from the static
# equilibrium under F_s, so F_s = 0 here, as in the FMU) --------------------------

P = dict(m_b=2400.0, j_b=2.28e3, m_w=1400.0, m_r=175.0, a=1.25, k_b=0.616e6, c_b=9.05e3, k_r=70e6, c_r=60e3, k_h=1500e6)


def make_rhs(eta):
    """q' = f(t, q) with eta(t) -> (eta1, eta2)."""
    mb, jb, mw, mr, a = P["m_b"], P["j_b"], P["m_w"], P["m_r"], P["a"]
    kb, cb, kr, cr, kh = P["k_b"], P["c_b"], P["k_r"], P["c_r"], P["k_h"]
    c1 = c2 = cb

    def forces(q, e1, e2):
        zb, th, zw1, zw2, zr1, zr2, vz, vth, vw1, vw2, vr1, vr2 = q
        fb1 = -2 * c1 * (vz + a * vth - vw1) - 2 * kb * (zb + a * th - zw1)
        fb2 = -2 * c2 * (vz - a * vth - vw2) - 2 * kb * (zb - a * th - zw2)
        q1 = -kh * (zw1 - zr1 - e1)
        q2 = -kh * (zw2 - zr2 - e2)
        fr1 = -2 * cr * vr1 - 2 * kr * zr1
        fr2 = -2 * cr * vr2 - 2 * kr * zr2
        return np.array([vz, vth, vw1, vw2, vr1, vr2,
                         (fb1 + fb2) / mb, a * (fb1 - fb2) / jb,
                         (2 * q1 - fb1) / mw, (2 * q2 - fb2) / mw,
                         (fr1 - 2 * q1) / mr, (fr2 - 2 * q2) / mr])

    def rhs(t, q):
        e = eta(t)
        return forces(q, e[0], e[1])

    def accel(t, q):
        d = rhs(t, q)
        return d[6] + a * d[7], d[6] - a * d[7]

    return rhs, accel, forces


def equilibrium(forces, e1, e2):
    """K p = G u, p' = 0, by Newton on the linear force balance (numerical Jacobian)."""
    q = np.zeros(12)
    f0 = forces(q, e1, e2)[6:]
    J = np.zeros((6, 6))
    for j in range(6):
        dq = np.zeros(12)
        dq[j] = 1e-6
        J[:, j] = (forces(dq, e1, e2)[6:] - f0) / 1e-6
    q[:6] = np.linalg.solve(J, -f0)
    return q


def reference_data(fmu_dir, sim, path):
    """FMU track at 32768 Hz and FMU accelerations at 2048 Hz, plus the DOP853 reference."""
    from scipy.integrate import solve_ivp
    from scipy.interpolate import CubicSpline
    s, vr = open_fmu(str(fmu_dir / "BogieTrack.fmu"), "track", {"track.x0": X0})
    hf = H / 16
    nf = int(round(sim / hf))
    ev = [vr["eta1"], vr["eta2"]]
    etas = [s.getReal(ev)]
    for k in range(nf):
        s.doStep(k * hf, hf)
        etas.append(s.getReal(ev))
    s.terminate()
    s.freeInstance()
    tf = np.arange(nf + 1) * hf
    etas = np.array(etas)
    # The FMU at 2048 Hz (its real use) for its accuracy.
    s, vr = open_fmu(str(fmu_dir / "BogieTrack.fmu"), "fmu", {"track.x0": X0})
    n = int(round(sim / H))
    ab = [vr["a_b1"], vr["a_b2"]]
    fmu_a = [s.getReal(ab)]
    for k in range(n):
        s.setReal([vr["V"]], [V])
        s.doStep(k * H, H)
        fmu_a.append(s.getReal(ab))
    s.terminate()
    s.freeInstance()
    spline = CubicSpline(tf, etas)
    rhs, accel, forces = make_rhs(spline)
    q0 = equilibrium(forces, *etas[0])
    t_eval = np.arange(n + 1) * H
    w0 = time.perf_counter()
    ref = solve_ivp(rhs, (0, sim), q0, method="DOP853", t_eval=t_eval, rtol=1e-12, atol=1e-16)
    t_ref = time.perf_counter() - w0
    assert ref.success, ref.message
    a_ref = np.array([accel(t, ref.y[:, k]) for k, t in enumerate(t_eval)])
    np.savez(path, tf=tf, etas=etas, fmu_a=np.array(fmu_a), a_ref=a_ref, y_ref=ref.y, q0=q0, sim=sim, t_ref=t_ref)


def rel_err(a, a_ref):
    return float(np.max(np.abs(a - a_ref)) / np.max(np.abs(a_ref)))


def row_scipy(method, data_path, quick):
    from scipy.integrate import solve_ivp
    from scipy.interpolate import CubicSpline
    d = np.load(data_path)
    sim = float(d["sim"])
    spline = CubicSpline(d["tf"], d["etas"])
    rhs, accel, forces = make_rhs(spline)
    q0 = d["q0"]
    n = int(round(sim / H))
    t_eval = np.arange(n + 1) * H
    target = rel_err(d["fmu_a"], d["a_ref"])
    scale = np.max(np.abs(d["y_ref"]), axis=1) + 1e-30
    jac = None
    if method in ("Radau", "LSODA", "BDF"):
        f0 = rhs(0.0, np.zeros(12))
        jac = np.zeros((12, 12))
        for j in range(12):
            dq = np.zeros(12)
            dq[j] = 1e-6 * scale[j]
            jac[:, j] = (rhs(0.0, dq) - f0) / dq[j]
    chosen = None
    for rtol in [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10]:
        kw = dict(method=method, t_eval=t_eval, rtol=rtol, atol=rtol * scale)
        if jac is not None:
            kw["jac"] = (lambda t, y: jac) if method == "LSODA" else jac
        w0, c0 = time.perf_counter(), time.thread_time()
        sol = solve_ivp(rhs, (0, sim), q0, **kw)
        wall, cpu = time.perf_counter() - w0, time.thread_time() - c0
        if not sol.success:
            continue
        a = np.array([accel(t, sol.y[:, k]) for k, t in enumerate(t_eval)])
        err = rel_err(a, d["a_ref"])
        chosen = (rtol, wall, cpu, err, sol.nfev)
        if err <= target:
            break
        if wall > (8.0 if quick else 60.0):
            break
    rtol, wall, cpu, err, nfev = chosen
    if not quick:
        # Best of three at the chosen tolerance.
        kw = dict(method=method, t_eval=t_eval, rtol=rtol, atol=rtol * scale)
        if jac is not None:
            kw["jac"] = (lambda t, y: jac) if method == "LSODA" else jac
        w, c, _ = timed(lambda: solve_ivp(rhs, (0, sim), q0, **kw), 2)
        wall, cpu = min(wall, w), min(cpu, c)
    reached = "reaches" if err <= target else "does NOT reach"
    note = f"rtol={rtol:g}: error {err:.2e} ({reached} the FMU's {target:.2e}), {nfev} rhs calls"
    return row_line(f"scipy-{method}", sim, n, wall, cpu, note)


def row_numpy_ccc(data_path, quick):
    """Windowed CCC as a researcher would write it (docs/detector.md, "The CCC at the
    wheelbase lag"), defaults of CccDetector."""
    from scipy.signal import butter, sosfilt, correlate
    fs = 2048.0
    window, hop, wheelbase, v_min = 8.0, 0.5, 2.5, 15.0
    sim = 20.0 if quick else 60.0
    n = int(round(sim * fs))
    rng = np.random.default_rng(1)
    # The signals: band-limited noise with a2 trailing a1 by the wheelbase lag (the
    # cost does not depend on the values).
    lag = wheelbase / V * fs
    base = rng.standard_normal(n + 2048)
    a1 = base[2048:]
    a2 = np.interp(np.arange(n) + 2048 - lag, np.arange(n + 2048), base)
    N = int(round(window * fs))
    kmax = int(np.ceil(1.5 * wheelbase / v_min * fs))
    H_s = int(round(hop * fs))
    sos = butter(4, [V / 120.0, V / 3.0], btype="bandpass", fs=fs, output="sos")

    def run():
        f1, f2 = sosfilt(sos, a1), sosfilt(sos, a2)
        out = []
        c1 = np.concatenate([[0.0], np.cumsum(f1)])
        q1 = np.concatenate([[0.0], np.cumsum(f1 * f1)])
        for e in range(N + kmax, n + 1, H_s):
            s2 = f2[e - N:e]
            s2 = s2 - s2.mean()
            seg1 = f1[e - N - kmax:e]
            # correlation of a1 delayed by k (k = 0..kmax) with a2 over the window
            r = correlate(seg1, s2, mode="valid", method="fft")[::-1]
            starts = e - N - np.arange(kmax + 1)
            s1 = c1[starts + N] - c1[starts]
            ss1 = q1[starts + N] - q1[starts]
            var1 = ss1 - s1 * s1 / N
            ccc = r / np.sqrt(var1 * np.dot(s2, s2))
            out.append(ccc.max())
        return out

    wall, cpu, out = timed(run, 3)
    return row_line("numpy-ccc", sim, n, wall, cpu, f"window {window} s, hop {hop} s, {kmax + 1} lags, sosfilt + FFT correlate")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--fmu-dir", default=str(pathlib.Path(__file__).resolve().parents[2] / "target" / "fmu"))
    ap.add_argument("--row")
    ap.add_argument("--data")
    a = ap.parse_args()
    fmu_dir = pathlib.Path(a.fmu_dir)
    if a.row:
        r = a.row
        if r == "fmpy-bogie":
            print(row_fmpy_bogie(fmu_dir, a.quick))
        elif r == "fmpy-coupled":
            print(row_fmpy_coupled(fmu_dir, a.quick))
        elif r.startswith("scipy-"):
            print(row_scipy(r[len("scipy-"):], a.data, a.quick))
        elif r == "numpy-ccc":
            print(row_numpy_ccc(a.data, a.quick))
        elif r == "reference":
            reference_data(fmu_dir, 0.25 if a.quick else 1.0, a.data)
        sys.stdout.flush()
        return
    rows = ["fmpy-bogie"]
    if (fmu_dir / "CccDetector.fmu").exists():
        rows.append("fmpy-coupled")
    else:
        print(f"NOTE fmpy-coupled skipped: {fmu_dir / 'CccDetector.fmu'} does not exist")
    with tempfile.TemporaryDirectory() as tmp:
        data = os.path.join(tmp, "reference.npz")
        args = [sys.executable, __file__, "--fmu-dir", str(fmu_dir), "--data", data] + (["--quick"] if a.quick else [])
        r = subprocess.run(args + ["--row", "reference"], capture_output=True, text=True)
        if r.returncode != 0:
            print(f"NOTE scipy rows skipped: reference failed: {r.stderr.strip()[-500:]}")
        else:
            d = np.load(data)
            print(f"NOTE accuracy: BogieTrack at 2048 Hz against the DOP853 reference (rtol 1e-12, {float(d['t_ref']):.1f} s to compute) over "
                  f"{float(d['sim'])} s: max |a_b - a_ref| / max |a_ref| = {rel_err(d['fmu_a'], d['a_ref']):.2e}")
            rows += ["scipy-RK45", "scipy-Radau", "scipy-LSODA"]
        rows.append("numpy-ccc")
        for name in rows:
            r = subprocess.run(args + ["--row", name], capture_output=True, text=True)
            lines = [l for l in r.stdout.splitlines() if l.startswith("ROW")]
            if r.returncode != 0 or not lines:
                print(f"NOTE row {name} failed: {r.stderr.strip()[-500:]}")
            for l in lines:
                print(l)
            sys.stdout.flush()


if __name__ == "__main__":
    main()
