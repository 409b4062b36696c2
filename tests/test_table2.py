"""Paper Table 2 through the two FMUs, coupled in a plain fmpy FMU2Slave loop:
BogieTrack (a_b1, a_b2) → CccDetector (a1, a2, V), 20 s at 2048 Hz, track seed default,
mean CCC at τ = −2a_b/V over the windows centred at 6 ≤ t0 ≤ 14 s. The paper computes
it on the unfiltered simulated accelerations: the detector runs with filter = false and
its default window (8 s). `pytest -s` prints our table next to the paper's."""

import csv

import numpy as np
import pytest

from conftest import ROOT, fmu_path, slave, vrs
from fmpy import read_model_description, extract

FS = 2048.0
H = 1 / FS


def paper_table2():
    """{(km/h, axle, failure degree): CCC} from tests/data/paper-table2.csv (which
    `bogie paper` builds in)."""
    with open(ROOT / "tests" / "data" / "paper-table2.csv", newline="") as f:
        rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
    return {
        (kmh, int(r["axle"]), float(r["failure_degree"])): float(r[f"ccc_{kmh}"])
        for r in rows
        for kmh in (117, 137)
    }


PAPER = paper_table2()


@pytest.fixture(scope="module")
def fmus():
    import shutil

    out = {}
    for name in ["BogieTrack", "CccDetector"]:
        p = fmu_path(name)
        out[name] = (read_model_description(p), extract(p))
    yield out
    for _, d in out.values():
        shutil.rmtree(d, ignore_errors=True)


def coupled_mean_ccc(fmus, kmh, axle, degree):
    bmd, bdir = fmus["BogieTrack"]
    dmd, ddir = fmus["CccDetector"]
    bv, dv = vrs(bmd), vrs(dmd)
    b = slave(bmd, bdir, "bogie")
    d = slave(dmd, ddir, "detector")
    v = kmh / 3.6
    for s in (b, d):
        s.setupExperiment(startTime=0)
        s.enterInitializationMode()
    b.setReal([bv["V"]], [v])
    if axle:
        b.setReal([bv[f"damper{axle}_failure"]], [degree])
    d.setBoolean([dv["filter"]], [False])
    window = float(next(x.start for x in dmd.modelVariables if x.name == "window"))
    for s in (b, d):
        s.exitInitializationMode()
    acc = [bv["a_b1"], bv["a_b2"]]
    din = [dv["a1"], dv["a2"], dv["V"]]
    n = int(20 * FS)
    every = int(round(float(next(x.start for x in dmd.modelVariables if x.name == "update_interval")) * FS))
    cccs = []
    for i in range(n):
        t = i * H
        a1, a2 = b.getReal(acc)
        d.setReal(din, [a1, a2, v])
        b.doStep(t, H)
        d.doStep(t, H)
        if (i + 1) % every == 0:
            # The window ends at sample i (time t); its centre is t - (N - 1)/(2 fs).
            centre = t - (window * FS - 1) / (2 * FS)
            if 6 - 1e-9 <= centre <= 14 + 1e-9:
                valid, = d.getBoolean([dv["valid"]])
                assert valid, f"window centred at {centre} s not valid"
                cccs.append(d.getReal([dv["ccc"]])[0])
    fault, = d.getBoolean([dv["fault"]])
    bare, = d.getBoolean([dv["fault_bare"]])
    axle_out, = d.getInteger([dv["suspect_axle"]])
    for s in (b, d):
        s.terminate()
        s.freeInstance()
    assert len(cccs) >= 10
    return {"ccc": float(np.mean(cccs)), "fault": fault, "axle": axle_out, "bare": bare}


@pytest.fixture(scope="module")
def runs(fmus):
    return {k: coupled_mean_ccc(fmus, *k) for k in PAPER}


@pytest.fixture(scope="module")
def table(runs):
    return {k: r["ccc"] for k, r in runs.items()}


def verdict(r):
    ours = f"axle {r['axle']}" if r["fault"] else "ok"
    return f"{ours}/{'fault' if r['bare'] else 'ok'}"


def test_speed_moves_the_two_axles_apart_as_in_the_paper(runs, table):
    """Table 2's speed effect, which the other tests leave out: from 117 to 137 km/h the
    CCC of an axle-1 failure rises and that of an axle-2 failure falls, at every failure
    degree, in the paper and in ours. `pytest -s` prints the two tables side by side,
    with the verdicts at 20 s."""
    print()
    print("Table 2: mean CCC at tau = -2a_b/V, window centres 6-14 s (ours / paper), and the")
    print("verdict at 20 s (our fault and suspect axle / the bare method at CCC < 0.85)")
    print(f"{'damper condition':<24}{'117 km/h':>16}{'verdict':>16}{'137 km/h':>16}{'verdict':>16}")
    rows = [("normal", 0, 0.0)] + [(f"axle {a} failed {int(d * 100)} %", a, d) for a in (1, 2) for d in (0.7, 0.8, 0.9)]
    for label, a, d in rows:
        cells = []
        for kmh in (117, 137):
            r = runs[(kmh, a, d)]
            cells += [f"{r['ccc']:.3f} / {PAPER[(kmh, a, d)]:.3f}", verdict(r)]
        print(f"{label:<24}" + "".join(f"{c:>16}" for c in cells))
    for t, who in ((PAPER, "paper"), (table, "ours")):
        for d in (0.7, 0.8, 0.9):
            assert t[(137, 1, d)] > t[(117, 1, d)], (who, "axle 1", d)
            assert t[(137, 2, d)] < t[(117, 2, d)], (who, "axle 2", d)


def test_our_verdict_names_the_failed_axle(runs):
    for (kmh, axle, d), r in runs.items():
        if axle == 0:
            assert not r["fault"] and r["axle"] == 0, (kmh, r)
        else:
            assert r["fault"] and r["axle"] == axle, (kmh, axle, d, r)


@pytest.mark.parametrize("kmh", [117, 137])
def test_healthy_is_close_to_the_paper(table, kmh):
    assert table[(kmh, 0, 0.0)] == pytest.approx(0.925, abs=0.05)


@pytest.mark.parametrize("kmh", [117, 137])
@pytest.mark.parametrize("axle", [1, 2])
def test_ccc_falls_as_the_failure_grows(table, kmh, axle):
    seq = [table[(kmh, 0, 0.0)]] + [table[(kmh, axle, d)] for d in (0.7, 0.8, 0.9)]
    assert all(x > y for x, y in zip(seq, seq[1:])), seq


def test_axle2_failure_at_137_gives_the_lowest_values(table):
    # At every failure degree the axle-2 failure at 137 km/h is the lowest CCC of its
    # column-mates (axle 1 at 137 km/h, either axle at 117 km/h), and 90 % is the lowest of all.
    for d in (0.7, 0.8, 0.9):
        low = table[(137, 2, d)]
        assert low < min(table[(137, 1, d)], table[(117, 1, d)], table[(117, 2, d)]), d
    assert table[(137, 2, 0.9)] == min(table.values())
