"""CccDetector under other masters' step arithmetic: the detector samples on
its own 2048 Hz grid, so a master's clock (t += h, jitter, a clipped final step),
sub-sample steps and a step size that changes mid-run change nothing that matters.

Each test couples BogieTrack -> CccDetector in a plain fmpy FMU2Slave loop (Jacobi:
outputs at t, inputs at t, both step) with a given step schedule."""

import numpy as np
import pytest
from fmpy.ssp.simulation import simulate_ssp

from conftest import initialize, slave, vrs

V137 = 137 / 3.6
HOP = 0.5


def coupled(bogie_md, bogie_dir, det_md, det_dir, step, stop, d2=0.0, omsim_clock=True, start=None):
    """Runs the pair; `step(k, t)` gives the k-th step size. With `omsim_clock` time is
    kept as OMSimulator does (t += h, the last step clipped to the stop time), else
    t = k * h. Returns the detector's outputs after every window and at the end."""
    b = slave(bogie_md, bogie_dir, "bogie")
    d = slave(det_md, det_dir, "detector")
    bv, dv = vrs(bogie_md), vrs(det_md)
    b.setupExperiment(startTime=0)
    b.enterInitializationMode()
    b.setReal([bv["V"], bv["damper2_failure"]], [V137, d2])
    b.exitInitializationMode()
    d.setupExperiment(startTime=0)
    d.enterInitializationMode()
    for name, val in (start or {}).items():
        d.setReal([dv[name]], [val])
    d.setReal([dv["V"]], [V137])
    d.exitInitializationMode()
    outs = [dv[n] for n in ("ccc", "ccc_peak", "rms1", "rms2")]
    ints = [dv["windows"], dv["suspect_axle"]]
    bools = [dv["valid"], dv["fault"]]
    t, k, windows, rows, steps = 0.0, 0, 0, [], []
    while t < stop:
        h = step(k, t)
        if t + h > stop:
            h = stop - t
        a1, a2 = b.getReal([bv["a_b1"], bv["a_b2"]])
        d.setReal([dv["a1"], dv["a2"]], [a1, a2])
        b.doStep(t, h)
        d.doStep(t, h)
        steps.append(h)
        k += 1
        t = t + h if omsim_clock else k * h
        w, axle = d.getInteger(ints)
        if w != windows:
            windows = w
            valid, fault = d.getBoolean(bools)
            rows.append((t, w, *d.getReal(outs), valid, fault, axle))
    valid, fault = d.getBoolean(bools)
    final = dict(zip(["windows", "suspect_axle"], d.getInteger(ints)), valid=valid, fault=fault, t=t)
    log = d.recorder.messages
    for s in (b, d):
        s.terminate()
        s.freeInstance()
    return np.array(rows, dtype=float), final, log, np.array(steps)


def warnings_of(log):
    return [m for st, _, m in log if st >= 1]


@pytest.fixture(scope="module")
def pair(bogie_md, bogie_dir, det_md, det_dir):
    return lambda *a, **k: coupled(bogie_md, bogie_dir, det_md, det_dir, *a, **k)


def test_omsimulator_clock_at_1e3_healthy_10s(pair):
    rows, final, log, steps = pair(lambda k, t: 1e-3, 10.0)
    assert 0 < steps[-1] < 1e-9  # the clipped final sliver was taken (about 1e-13 s)
    assert final["valid"] and not final["fault"] and final["suspect_axle"] == 0
    assert rows[:, 7].sum() == 0  # no window raised a fault
    assert not any("restart" in m for m in warnings_of(log)), warnings_of(log)


def test_omsimulator_clock_at_1e3_failed_20s(pair):
    rows, final, log, steps = pair(lambda k, t: 1e-3, 20.0, d2=0.7)
    assert final["fault"] and final["suspect_axle"] == 2 and final["valid"], final
    # valid never dropped after the first valid window
    first = np.argmax(rows[:, 6] == 1)
    assert rows[first:, 6].all()


@pytest.mark.parametrize("d2, stop", [(0.0, 10.0), (0.7, 20.0)])
def test_relative_jitter_1e9_on_every_step(pair, d2, stop):
    rng = np.random.default_rng(7)
    jit = 1.0 + 1e-9 * rng.uniform(-1, 1, 30000)
    rows, final, log, steps = pair(lambda k, t: 1e-3 * jit[k], stop, d2=d2)
    assert final["valid"] and final["fault"] == (d2 > 0) and final["suspect_axle"] == (2 if d2 > 0 else 0), final


def test_fmpy_simulate_ssp_at_1e3(tmp_path):
    from conftest import FMU_DIR
    res = simulate_ssp(str(FMU_DIR / "BogieMonitoring.ssp"), stop_time=10.0, step_size=1e-3)
    names = res.dtype.names
    valid = [n for n in names if n.endswith("valid")][0]
    fault = [n for n in names if n.endswith("fault") and "bare" not in n][0]
    assert res[valid][-1] and not res[fault].any()


def by_window(rows):
    """{window number: row}"""
    return {int(r[1]): r for r in rows}


def test_variable_steps_match_the_constant_internal_rate(pair):
    """1/2048 until 6 s, 1e-3 until 12 s, 5e-3 to the end, against exact 1/2048 steps:
    CCC within 1e-3 at every window, the same verdict, the alarm within one hop."""
    sched = lambda k, t: 1 / 2048 if t < 6 else (1e-3 if t < 12 else 5e-3)
    ref, rf, _, _ = pair(lambda k, t: 1 / 2048, 20.0, d2=0.7, omsim_clock=False)
    var, vf, log, _ = pair(sched, 20.0, d2=0.7)
    a, b = by_window(ref), by_window(var)
    common = sorted(set(a) & set(b))
    assert len(common) >= 20
    worst = max(abs(a[w][2] - b[w][2]) for w in common)
    print(f"variable steps: max |CCC - CCC(1/2048)| = {worst:.2e} over {len(common)} windows")
    assert worst < 1e-3
    assert (rf["fault"], rf["suspect_axle"]) == (vf["fault"], vf["suspect_axle"]) == (True, 2)
    alarm = lambda rows: rows[np.argmax(rows[:, 7] == 1), 0]
    assert abs(alarm(ref) - alarm(var)) <= HOP + 1e-9
    assert not any("restart" in m for m in warnings_of(log))


def test_sub_sample_steps_give_the_same_ccc(pair):
    """h = 1/8192 (a grid sample completes over four steps) against exact 1/2048."""
    start = {"window": 2.0, "update_interval": 0.25}
    ref, _, _, _ = pair(lambda k, t: 1 / 2048, 6.0, omsim_clock=False, start=start)
    sub, _, _, _ = pair(lambda k, t: 1 / 8192, 6.0, omsim_clock=False, start=start)
    a, b = by_window(ref), by_window(sub)
    assert len(a) >= 10 and set(a) == set(b)
    worst = max(abs(a[w][j] - b[w][j]) for w in a for j in (2, 3, 4, 5))
    print(f"h = 1/8192: max difference from 1/2048 over ccc, ccc_peak, rms = {worst:.2e}")
    assert worst < 1e-9
