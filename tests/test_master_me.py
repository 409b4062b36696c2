"""`bogie run --solver rk4|rk45`: the master integrates a Model Exchange FMU itself
(issue 29), of FMI 2.0 or FMI 3.0. Checked on the Oscillator toys (x'' = -w^2 x with a
time event: a closed-form solution, and fmpy's ME rows with CVode; Oscillator in FMI
2.0, Oscillator3 in FMI 3.0, written in C apart from each other and from the project's
plumbing) and on BogieTrack (its Co-Simulation run; the FMI 3.0 edition's Model
Exchange gives the FMI 2.0 edition's bits)."""

import sys

import numpy as np
import pytest
from fmpy import simulate_fmu

from conftest import FMU_DIR, fmu_path
from test_master import H, bogie

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent / "toys"))
import build as toys  # noqa: E402


@pytest.fixture(scope="module")
def built_toys(tmp_path_factory):
    return toys.build(tmp_path_factory.mktemp("toys"))


@pytest.fixture(scope="module", params=["Oscillator", "Oscillator3"])
def oscillator(built_toys, request):
    return built_toys[request.param]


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
    # The FMI 3.0 edition through FMI 3.0's Model Exchange calls: the same arithmetic.
    me3, said3 = run(str(FMU_DIR / "fmi3" / "BogieTrack.fmu"), tmp_path / "me3.csv", *args, "--solver", "rk45",
                     "--tolerance", "1e-9")
    assert "as Model Exchange" in said3
    for k in me.dtype.names:
        assert np.array_equal(me3[k], me[k]), k
    # RK4 at the communication step H is barely stable for the 711 Hz modes (SPEC);
    # at H/4 it is within 1e-3 of the peak.
    rk4, _ = run(fmu, tmp_path / "rk4.csv", *args, "--solver", "rk4", "--solver-step", H / 4)
    err = np.max(np.abs(rk4["a_b2"] - cs["a_b2"])) / np.max(np.abs(cs["a_b2"]))
    assert err < 1e-3, err


def test_the_oscillators_of_both_versions_give_the_same_bits(built_toys, tmp_path):
    """The master's FMI 2.0 and FMI 3.0 Model Exchange paths do the same arithmetic on
    the same model (each toy its own C)."""
    a, _ = run(built_toys["Oscillator"], tmp_path / "o2.csv", "--solver", "rk45", "--tolerance", "1e-10")
    b, said = run(built_toys["Oscillator3"], tmp_path / "o3.csv", "--solver", "rk45", "--tolerance", "1e-10")
    assert "Oscillator3" in said and len(a) == len(b) == 301
    for k in ("time", "x", "v"):
        assert np.array_equal(a[k], b[k]), k


def test_a_cs_only_fmi3_fmu_is_refused_as_model_exchange(tmp_path):
    r = bogie("run", str(FMU_DIR / "fmi3" / "CccDetector.fmu"), "--solver", "rk45", "--out", tmp_path / "d.csv",
              check=False)
    assert r.returncode != 0 and "has no Model Exchange interface" in r.stderr, r.stderr


@pytest.mark.parametrize("solver", ["rk45", "rk4"])
def test_a_model_of_events_only_steps_from_event_to_event(built_toys, tmp_path, solver):
    """Stair3 as Model Exchange: no continuous states, a time event at every whole
    second (each a rounding error from the grid's 0.3 s steps), termination at 9 s: the
    rows of its Co-Simulation, the counter risen in the row of each event's time."""
    me, said = run(built_toys["Stair3"], tmp_path / "me.csv", "--solver", solver)
    cs, _ = run(built_toys["Stair3"], tmp_path / "cs.csv")
    assert "as Model Exchange" in said and "9 s of 12 s" in said
    assert len(me) == len(cs) == 31
    for k in ("time", "counter"):
        assert np.array_equal(me[k], cs[k]), k
    assert list(me["counter"][me["time"] >= 2.99][:2]) == [4, 4]


def ball_exact(t, h0=1.0, g=9.81, e=0.7):
    """h(t), v(t) of the Ball toy in closed form: impacts at t1 = sqrt(2 h0 / g), then
    every 2 e^k v1 / g; and the impact times."""
    t1 = np.sqrt(2 * h0 / g)
    impacts, v = [t1], e * g * t1
    while impacts[-1] < t.max():
        impacts.append(impacts[-1] + 2 * v / g)
        v *= e
    k = np.searchsorted(impacts, t, side="right")  # impacts at or before t
    start = np.where(k == 0, 0.0, np.array([0.0] + impacts)[k])
    v0 = np.where(k == 0, 0.0, e ** k * g * t1)
    h0s = np.where(k == 0, h0, 0.0)
    s = t - start
    return h0s + v0 * s - 0.5 * g * s * s, v0 - g * s, impacts


@pytest.mark.parametrize("solver", ["rk45", "rk4"])
def test_state_events_are_located(built_toys, tmp_path, solver):
    """The Ball toy (one event indicator): its four impacts before 2 s located by
    bisection, so the rows are the closed form's to 1e-9 (RK4 and RK45 are exact on the
    parabola between impacts: what is left is the location of the impacts)."""
    res, said = run(built_toys["Ball"], tmp_path / "b.csv", "--solver", solver, "--tolerance", "1e-10")
    assert "as Model Exchange" in said and len(res) == 201
    h, v, impacts = ball_exact(res["time"])
    assert sum(1 for t in impacts if t < 2.0) == 4
    assert np.max(np.abs(res["h"] - h)) < 1e-9 and np.max(np.abs(res["v"] - v)) < 1e-9
    # A missed or late impact would put the ball below the ground.
    assert res["h"].min() > -1e-9


def test_state_events_give_fmpys_me_rows(built_toys, tmp_path):
    ours, _ = run(built_toys["Ball"], tmp_path / "b.csv", "--solver", "rk45", "--tolerance", "1e-10")
    theirs = simulate_fmu(built_toys["Ball"], fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-10,
                          output_interval=0.01, output=["h", "v"])
    rows = {round(t, 9): (h, v) for t, h, v in zip(theirs["time"], theirs["h"], theirs["v"])}  # the last at each time
    got = np.array([rows[round(t, 9)] for t in ours["time"]])
    assert np.max(np.abs(got[:, 0] - ours["h"])) < 1e-7 and np.max(np.abs(got[:, 1] - ours["v"])) < 1e-6
