"""`bogie run --solver rk4|rk45`: the master integrates a Model Exchange FMU itself
(issue 29). Checked on the Oscillator toy (x'' = -w^2 x with a time event: a closed-form
solution, and fmpy's ME rows with CVode) and on BogieTrack (its Co-Simulation run)."""

import sys

import numpy as np
import pytest
from fmpy import simulate_fmu

from conftest import fmu_path
from test_master import H, bogie

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent / "toys"))
import build as toys  # noqa: E402


@pytest.fixture(scope="module")
def oscillator(tmp_path_factory):
    return toys.build(tmp_path_factory.mktemp("toys"))["Oscillator"]


def exact(t, w=2.0, kick=1.0, t_kick=1.0):
    return np.cos(w * t) + np.where(t >= t_kick, kick * np.sin(w * (t - t_kick)) / w, 0.0)


def run(fmu, out, *args):
    r = bogie("run", fmu, "--out", out, *args)
    return np.genfromtxt(out, delimiter=",", names=True), r.stdout


@pytest.mark.parametrize("solver", ["rk45", "rk4"])
def test_the_oscillator_and_its_time_event(oscillator, tmp_path, solver):
    res, said = run(oscillator, tmp_path / "o.csv", "--solver", solver, "--tolerance", "1e-10", "--solver-step", "1e-3")
    assert "as Model Exchange" in said and ("RK4 at a fixed step" in said) == (solver == "rk4")
    assert len(res) == 301 and res["time"][-1] == pytest.approx(3.0)
    err = np.max(np.abs(res["x"] - exact(res["time"])))
    assert err < 1e-9, err
    # The kick is seen: without the event x would be cos(2t) (off by up to 0.5).
    assert np.max(np.abs(res["x"] - np.cos(2 * res["time"]))) > 0.4


def test_the_oscillator_gives_fmpys_me_rows(oscillator, tmp_path):
    ours, _ = run(oscillator, tmp_path / "o.csv", "--solver", "rk45", "--tolerance", "1e-10")
    theirs = simulate_fmu(oscillator, fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-10,
                          output_interval=0.01, output=["x", "v"])
    # fmpy records the event instant twice (before and after): the last row at each time.
    t, last = np.unique(theirs["time"][::-1], return_index=True)
    rows = theirs[::-1][last]
    assert np.allclose(t, ours["time"], atol=1e-12)
    for k in ("x", "v"):
        assert np.max(np.abs(rows[k] - ours[k])) < 1e-7, k


def test_rk4_converges_at_fourth_order(oscillator, tmp_path):
    errs = []
    for h in (0.01, 0.005):
        res, _ = run(oscillator, tmp_path / f"o{h}.csv", "--solver", "rk4", "--solver-step", h)
        errs.append(np.max(np.abs(res["x"] - exact(res["time"]))))
    assert 12 < errs[0] / errs[1] < 20, errs


def test_bogietrack_as_model_exchange_in_the_master(tmp_path):
    fmu = fmu_path("BogieTrack")
    args = ["--duration", "1", "--set", "track.x0=150", "--set", "V=33.33"]
    cs, _ = run(fmu, tmp_path / "cs.csv", *args)
    me, said = run(fmu, tmp_path / "me.csv", *args, "--solver", "rk45", "--tolerance", "1e-9")
    assert "Dormand-Prince" in said
    assert len(me) == len(cs) == 2049
    for k in ("a_b1", "a_b2", "z_b", "Q1", "x"):
        err = np.max(np.abs(me[k] - cs[k])) / np.max(np.abs(cs[k]))
        assert err < 1e-5, (k, err)
    # RK4 at the communication step H is barely stable for the 711 Hz modes (SPEC);
    # at H/4 it is within 1e-3 of the peak.
    rk4, _ = run(fmu, tmp_path / "rk4.csv", *args, "--solver", "rk4", "--solver-step", H / 4)
    err = np.max(np.abs(rk4["a_b2"] - cs["a_b2"])) / np.max(np.abs(cs["a_b2"]))
    assert err < 1e-3, err
