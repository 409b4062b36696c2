"""BogieTrack as Model Exchange (issue 29): the same archive, XML and binary offer both
interfaces; the host's solver integrates the 12 mechanical states and the distance x.

What is shown here: fmpy's CVode gives the Co-Simulation's accelerations to 1e-5 of
their peak (healthy, failed, 80-160 km/h, and a failure switched on mid-run in event
mode); `fmpy validate` is clean; the directional derivatives are the finite differences
of the derivatives and outputs; the Jacobian's eigenvalues are the modes of the
SPEC's M, C, K (built here independently); bad ME calls are refused with a message and
change nothing; CS and ME instances live side by side."""

import ctypes
import subprocess
import sys

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

from conftest import Recorder, vrs

H = 1 / 2048
KMH = 1 / 3.6
# Start past the track's fade-in (100 m), so that a short run already sees the full
# irregularity, and stop well inside the synthesised 2000 m.
X0 = 150.0
OUT = ["a_b1", "a_b2"]
STATES = ["z_b", "theta_b", "z_w1", "z_w2", "z_r1", "z_r2", "v_b", "omega_b", "v_w1", "v_w2", "v_r1", "v_r2", "x"]
INPUTS = ["V", "F_s", "eta1_ext", "eta2_ext"]


def ptr(a):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def model(md, unzipdir, name="me", recorder=None):
    """An instantiated FMU2Model (fmi2ModelExchange) with a recording logger."""
    rec = recorder or Recorder()
    m = FMU2Model(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.modelExchange.modelIdentifier,
                  instanceName=name)
    m.instantiate(callbacks=rec.callbacks())
    m.recorder = rec
    return m


def started(md, unzipdir, start_values=None, name="me"):
    """An ME instance in continuous-time mode at t = 0, with `start_values` by name."""
    m = model(md, unzipdir, name)
    v = vrs(md)
    m.setupExperiment(startTime=0.0)
    for k, x in (start_values or {}).items():
        if isinstance(x, bool):
            m.setBoolean([v[k]], [x])
        else:
            m.setReal([v[k]], [float(x)])
    m.enterInitializationMode()
    m.exitInitializationMode()
    assert m.newDiscreteStates()[0] is False or m.newDiscreteStates()[0] == 0
    m.enterContinuousTimeMode()
    return m


def states(m, nx=13):
    x = np.zeros(nx)
    m.getContinuousStates(ptr(x), nx)
    return x


def derivatives(m, nx=13):
    dx = np.zeros(nx)
    m.getDerivatives(ptr(dx), nx)
    return dx


def set_states(m, x):
    x = np.ascontiguousarray(x, dtype=float)
    m.setContinuousStates(ptr(x), len(x))


def cs_run(fmu, start_values, stop, failure_at=None):
    """The Co-Simulation reference: fmpy's fixed step of 1/2048 s (or our own loop, for
    a failure switched on between two steps)."""
    if failure_at is None:
        return simulate_fmu(fmu, fmi_type="CoSimulation", stop_time=stop, step_size=H, output_interval=H,
                            start_values=start_values, output=OUT)
    return None


def peak_error(me, cs, names=OUT):
    n = min(len(me["time"]), len(cs["time"]))
    assert n > 100
    return {k: np.max(np.abs(me[k][:n] - cs[k][:n])) / np.max(np.abs(cs[k][:n])) for k in names}


def test_one_archive_offers_both_interfaces(bogie_md):
    md = bogie_md
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier == "BogieTrack"
    assert md.modelExchange.providesDirectionalDerivative
    assert md.numberOfContinuousStates == 13 and md.numberOfEventIndicators == 0
    assert [d.variable.derivative.name for d in md.derivatives] == STATES
    assert [d.variable.name for d in md.derivatives] == [f"der({s})" for s in STATES]
    # The Co-Simulation interface as before: the same names and value references.
    v = vrs(md)
    assert (v["a_b1"], v["a_b2"], v["x"], v["V"], v["damper2_failure"]) == (25, 26, 41, 21, 11)


def test_fmpy_validate_is_clean(bogie_fmu):
    assert validate_fmu(bogie_fmu) == []
    # The command line, as a user runs it (`fmpy validate`).
    r = subprocess.run([sys.executable, "-m", "fmpy", "validate", bogie_fmu], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.strip() == "No problems found.", r.stdout + r.stderr


CASES = [(kmh, d) for kmh in (80, 120, 160) for d in ((0.0, 0.0), (0.0, 0.7))]


@pytest.mark.parametrize("kmh,failure", CASES, ids=[f"{k}kmh-d{d[1]}" for k, d in CASES])
def test_cvode_gives_the_cosimulation_accelerations(bogie_fmu, kmh, failure):
    sv = {"V": kmh * KMH, "track.x0": X0, "damper1_failure": failure[0], "damper2_failure": failure[1]}
    me = simulate_fmu(bogie_fmu, fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-10, stop_time=1.5,
                      output_interval=H, start_values=sv, output=OUT)
    cs = cs_run(bogie_fmu, sv, 1.5)
    assert np.allclose(me["time"][:len(cs)], cs["time"][:len(me)], rtol=0, atol=1e-12)
    err = peak_error(me, cs)
    assert max(err.values()) < 1e-5, err
    # A failed damper changes the accelerations far more than that (the test would see
    # a solver that ignored the failure).
    assert np.max(np.abs(cs["a_b2"])) > 1.0


class Host2:
    """The calls a Model Exchange host makes, on a started FMI 2.0 instance (the FMI 3.0
    test has the same host for FMI 3.0, so one loop serves both)."""

    def __init__(self, m):
        self.m = m

    def set_time(self, t):
        self.m.setTime(t)

    def states(self):
        return states(self.m)

    def set_states(self, x):
        set_states(self.m, x)

    def derivatives(self):
        return derivatives(self.m)

    def get(self, refs):
        return self.m.getReal(refs)

    def set(self, refs, values):
        self.m.setReal(refs, values)

    def new_discrete_states_needed(self):
        return self.m.newDiscreteStates()[0]


def _me_loop(md, host, times, switch=None):
    """Our own ME host on `host` (started): scipy's Radau with the FMU's exact Jacobian
    (directional derivatives), output at `times`; `switch = (t, {name: value})` enters
    event mode at t and sets tunable parameters there, the states kept."""
    m = host.m
    v = vrs(md)
    sv_refs = [v[s] for s in STATES]
    der_refs = [d.variable.valueReference for d in md.derivatives]
    out_refs = [v[o] for o in OUT]

    def f(t, x):
        host.set_time(t)
        host.set_states(x)
        return host.derivatives()

    def jac(t, x):
        host.set_time(t)
        host.set_states(x)
        return np.array([m.getDirectionalDerivative(der_refs, [k], [1.0]) for k in sv_refs]).T

    def outputs(t, x):
        host.set_time(t)
        host.set_states(x)
        return host.get(out_refs)

    rows = []
    pieces = [(times[0], switch[0] if switch else times[-1]), (switch[0], times[-1])] if switch else [
        (times[0], times[-1])]
    x = host.states()
    for k, (a, b) in enumerate(pieces):
        ts = times[(times >= a - 1e-12) & (times <= b + 1e-12)]
        if k > 0:
            ts = ts[1:]  # the switch time is the last row of the piece before
            m.enterEventMode()
            for name, value in switch[1].items():
                host.set([v[name]], [value])
            assert not host.new_discrete_states_needed()
            m.enterContinuousTimeMode()
            # The states are kept across the event (the host's, untouched by the FMU).
            assert np.array_equal(host.states(), x)
        sol = solve_ivp(f, (a, b), x, method="Radau", jac=jac, rtol=1e-9, atol=1e-12, t_eval=ts)
        assert sol.success, sol.message
        for j, t in enumerate(sol.t):
            rows.append((t, *outputs(t, sol.y[:, j])))
        x = sol.y[:, -1].copy()
        host.set_states(x)
    m.terminate()
    m.freeInstance()
    r = np.array(rows)
    return {"time": r[:, 0], "a_b1": r[:, 1], "a_b2": r[:, 2]}


def _cs_loop(md, unzipdir, sv, steps, switch=None):
    """The Co-Simulation reference stepped by hand: the switch between two steps."""
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="BogieTrack", instanceName="cs")
    s.instantiate(callbacks=Recorder().callbacks())
    v = vrs(md)
    s.setupExperiment(startTime=0.0)
    for k, x in sv.items():
        s.setReal([v[k]], [float(x)])
    s.enterInitializationMode()
    s.exitInitializationMode()
    refs = [v[o] for o in OUT]
    rows = [(0.0, *s.getReal(refs))]
    for i in range(steps):
        t = i * H
        if switch and abs(t - switch[0]) < 1e-12:
            for name, value in switch[1].items():
                s.setReal([v[name]], [value])
        s.doStep(t, H)
        rows.append(((i + 1) * H, *s.getReal(refs)))
    s.terminate()
    s.freeInstance()
    r = np.array(rows)
    return {"time": r[:, 0], "a_b1": r[:, 1], "a_b2": r[:, 2]}


def test_a_failure_switched_on_mid_run_agrees(bogie_md, bogie_dir):
    """damper2_failure 0 -> 0.7 at t = 0.25 s: in event mode for ME (the states kept),
    between two steps for CS; the runs agree to 1e-5 of the peak, and both differ from
    the healthy run after the switch."""
    sv = {"V": 137 * KMH, "track.x0": X0}
    steps = 1024  # 0.5 s
    times = np.arange(steps + 1) * H
    switch = (0.25, {"damper2_failure": 0.7})  # a step boundary: 512 H
    me = _me_loop(bogie_md, Host2(started(bogie_md, bogie_dir, sv)), times, switch)
    cs = _cs_loop(bogie_md, bogie_dir, sv, steps, switch)
    assert np.allclose(me["time"], cs["time"], rtol=0, atol=1e-12)
    err = peak_error(me, cs)
    assert max(err.values()) < 1e-5, err
    healthy = _cs_loop(bogie_md, bogie_dir, sv, steps)
    before, after = times <= 0.25, times > 0.3
    assert np.max(np.abs(healthy["a_b2"][before] - cs["a_b2"][before])) == 0
    assert np.max(np.abs(healthy["a_b2"][after] - cs["a_b2"][after])) > 100 * err["a_b2"] * np.max(np.abs(cs["a_b2"]))


def _knowns_and_unknowns(md):
    v = vrs(md)
    knowns = [v[s] for s in STATES] + [v[i] for i in INPUTS]
    unknowns = [d.variable.valueReference for d in md.derivatives] + [v[o.variable.name] for o in md.outputs]
    return knowns, unknowns


def _evaluate(m, v, x, inputs, unknowns):
    """The unknowns (derivatives and outputs) at states x and the inputs."""
    set_states(m, x)
    m.setReal([v[k] for k in INPUTS], [inputs[k] for k in INPUTS])
    der = derivatives(m)
    by_vr = dict(zip(unknowns[:13], der))
    outs = m.getReal(unknowns[13:])
    by_vr.update(zip(unknowns[13:], outs))
    return np.array([by_vr[u] for u in unknowns])


@pytest.mark.parametrize("external", [False, True])
def test_directional_derivatives_are_the_finite_differences(bogie_md, bogie_dir, external):
    md = bogie_md
    v = vrs(md)
    m = started(md, bogie_dir, {"track.external": external, "track.x0": X0, "damper1_failure": 0.3})
    knowns, unknowns = _knowns_and_unknowns(md)
    # A state off the equilibrium, inside the track (x = 321.7 m) with moving masses.
    x = states(m)
    x[12] = 321.7
    x[6:12] = [0.02, -0.01, 0.05, -0.03, 0.004, 0.002]
    x[2] += 2e-4
    inputs = {"V": 30.0, "F_s": 150e3, "eta1_ext": 2e-3, "eta2_ext": -1e-3}
    m.setTime(1.0)
    base = _evaluate(m, v, x, inputs, unknowns)
    worst = 0.0
    for j, k in enumerate(knowns):
        dd = np.array(m.getDirectionalDerivative(unknowns, [k], [1.0]))
        # Central differences; the model is linear but in x (through the track), where the
        # Hermite's third derivative makes the error O(h^2) with h = 1e-3 m.
        h = {12: 1e-3, 14: 1.0}.get(j, 1e-6)
        xp, xm, ip, im = x.copy(), x.copy(), dict(inputs), dict(inputs)
        if j < 13:
            xp[j] += h
            xm[j] -= h
        else:
            ip[INPUTS[j - 13]] += h
            im[INPUTS[j - 13]] -= h
        fd = (_evaluate(m, v, xp, ip, unknowns) - _evaluate(m, v, xm, im, unknowns)) / (2 * h)
        scale = np.maximum(np.abs(dd), np.max(np.abs(dd)) * 1e-3 + 1e-9)
        rel = np.max(np.abs(dd - fd) / scale)
        worst = max(worst, rel)
        assert rel < 1e-6, (md.modelVariables[k].name, rel)
    # Back at the base point nothing moved (the probes changed no state for good).
    assert np.allclose(_evaluate(m, v, x, inputs, unknowns), base, rtol=0, atol=0)
    # Where the track enters: x drives the wheelsets only with the synthesised track.
    col_x = np.array(m.getDirectionalDerivative(unknowns, [v["x"]], [1.0]))
    col_eta = np.array(m.getDirectionalDerivative(unknowns, [v["eta1_ext"]], [1.0]))
    i_vw1 = unknowns.index(v["der(v_w1)"])
    if external:
        assert col_x[i_vw1] == 0 and col_eta[i_vw1] > 0
    else:
        assert col_x[i_vw1] != 0 and col_eta[i_vw1] == 0


def spec_state_matrix(d1=0.0, d2=0.0):
    """A of q' = A q + B u from the SPEC's equations (section 2.2), written here anew
    from Table 1: not the model's code."""
    m_b, J_b, m_w, m_r, a = 2400.0, 2280.0, 1400.0, 175.0, 1.25
    k_b, c_b, k_r, c_r, k_H = 0.616e6, 9.05e3, 70e6, 60e3, 1500e6
    c1, c2 = 2 * (1 - d1) * c_b, 2 * (1 - d2) * c_b
    k, kh, kr, cr = 2 * k_b, 2 * k_H, 2 * k_r, 2 * c_r
    M = np.diag([m_b, J_b, m_w, m_w, m_r, m_r])
    C = np.array([
        [c1 + c2, a * (c1 - c2), -c1, -c2, 0, 0],
        [a * (c1 - c2), a * a * (c1 + c2), -a * c1, a * c2, 0, 0],
        [-c1, -a * c1, c1, 0, 0, 0],
        [-c2, a * c2, 0, c2, 0, 0],
        [0, 0, 0, 0, cr, 0],
        [0, 0, 0, 0, 0, cr],
    ])
    K = np.array([
        [2 * k, 0, -k, -k, 0, 0],
        [0, 2 * a * a * k, -a * k, a * k, 0, 0],
        [-k, -a * k, k + kh, 0, -kh, 0],
        [-k, a * k, 0, k + kh, 0, -kh],
        [0, 0, -kh, 0, kr + kh, 0],
        [0, 0, 0, -kh, 0, kr + kh],
    ])
    Mi = np.linalg.inv(M)
    return np.block([[np.zeros((6, 6)), np.eye(6)], [-Mi @ K, -Mi @ C]])


def jacobian(m, md):
    v = vrs(md)
    der_refs = [d.variable.valueReference for d in md.derivatives]
    return np.array([m.getDirectionalDerivative(der_refs, [v[s]], [1.0]) for s in STATES]).T


def modes(eig):
    """(frequency Hz, damping ratio) of the oscillatory eigenvalues, by frequency."""
    osc = [e for e in eig if e.imag > 1e-6]
    return sorted((abs(e) / (2 * np.pi), -e.real / abs(e)) for e in osc)


@pytest.mark.parametrize("d2", [0.0, 0.7])
def test_the_jacobians_eigenvalues_are_the_modes(bogie_md, bogie_dir, d2):
    m = started(bogie_md, bogie_dir, {"track.x0": X0})
    if d2:
        # A damper failing in event mode: the Jacobian is that of the failed bogie.
        m.enterEventMode()
        m.setReal([vrs(bogie_md)["damper2_failure"]], [d2])
        m.enterContinuousTimeMode()
    J = jacobian(m, bogie_md)
    # x does not feed back into q's equations' dynamics: its row is zero (x' = V).
    assert np.all(J[12] == 0)
    ours = np.linalg.eigvals(J)
    spec = np.concatenate([np.linalg.eigvals(spec_state_matrix(0.0, d2)), [0.0]])
    key = lambda e: (round(e.imag, 3), e.real)
    for a, b in zip(sorted(ours, key=key), sorted(spec, key=key)):
        assert abs(a - b) <= 1e-9 * max(abs(b), 1.0), (a, b)
    got = modes(ours)
    assert len(got) == 6
    if d2 == 0.0:
        # The SPEC's facts: bounce, pitch, the two wheelset modes, the rail/contact modes.
        expected = [(5.08, 0.23), (6.52, 0.30), (46.8, 0.14), (46.8, 0.14), (711, 0.07), (711, 0.07)]
        for (f, z), (fe, ze) in zip(got, expected):
            assert f == pytest.approx(fe, rel=0.01) and z == pytest.approx(ze, abs=0.01), (f, z)
        assert np.max(np.abs(ours)) == pytest.approx(4.47e3, rel=0.01)


def test_any_step_pattern_reads_the_same_function(bogie_md, bogie_dir):
    """A solver steps back and forth: the derivative at a point is the same bits
    whatever was evaluated before, beyond track.length too (x = 2400 m)."""
    m = started(bogie_md, bogie_dir)
    x = states(m)
    points = [5.0, 2400.0, 700.0, 3100.0, 0.5, 1999.99]
    first = {}
    for p in points + points[::-1] + points:
        x[12] = p
        set_states(m, x)
        d = derivatives(m)
        first.setdefault(p, d)
        assert np.array_equal(first[p], d), p
    assert not np.array_equal(first[700.0], first[3100.0])


def _errors(m):
    return [t for s, _, t in m.recorder.messages if s >= 3]


def test_bad_me_calls_are_refused_and_change_nothing(bogie_md, bogie_dir):
    m = started(bogie_md, bogie_dir)
    x = states(m)
    x[12] = 10.0
    set_states(m, x)
    d0 = derivatives(m)
    # The wrong number of states.
    with pytest.raises(Exception):
        m.setContinuousStates(ptr(np.zeros(12)), 12)
    assert "nx = 12" in _errors(m)[-1] and "13 continuous states" in _errors(m)[-1]
    with pytest.raises(Exception):
        m.getDerivatives(ptr(np.zeros(14)), 14)
    # A NaN state: refused, naming it; the states stay.
    bad = x.copy()
    bad[4] = np.nan
    with pytest.raises(Exception):
        set_states(m, bad)
    assert '"z_r1"' in _errors(m)[-1] and "not a finite number" in _errors(m)[-1]
    assert np.array_equal(states(m), x) and np.array_equal(derivatives(m), d0)
    # Event indicators: there are none.
    with pytest.raises(Exception):
        m.getEventIndicators(ptr(np.zeros(1)), 1)
    m.getEventIndicators(ptr(np.zeros(1)), 0)
    # Out of order: states are set in continuous-time mode only; a tunable parameter
    # in event mode only; fmi2DoStep is not for Model Exchange.
    m.enterEventMode()
    with pytest.raises(Exception):
        set_states(m, x)
    assert "fmi2SetContinuousStates is not allowed in state EventMode" in _errors(m)[-1]
    m.enterContinuousTimeMode()
    with pytest.raises(Exception):
        m.setReal([vrs(bogie_md)["damper2_failure"]], [0.5])
    assert "ContinuousTimeMode" in _errors(m)[-1]
    do_step = m.dll.fmi2DoStep
    do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    assert do_step(m.component, 0.0, H, 1) == 3  # fmi2Error
    assert "fmi2DoStep is a Co-Simulation function" in _errors(m)[-1]
    # A directional derivative of a parameter, or of an unknown that is none.
    v = vrs(bogie_md)
    with pytest.raises(Exception):
        m.getDirectionalDerivative([v["der(v_b)"]], [v["m_b"]], [1.0])
    with pytest.raises(Exception):
        m.getDirectionalDerivative([v["V"]], [v["z_b"]], [1.0])
    assert np.array_equal(states(m), x) and np.array_equal(derivatives(m), d0)
    m.terminate()
    m.freeInstance()


def test_cs_and_me_instances_live_side_by_side(bogie_md, bogie_dir):
    """A Co-Simulation instance stepped while an ME instance of the same binary is
    evaluated in between gives the bits of one stepped alone."""
    sv = {"V": 100 * KMH, "track.x0": X0}
    alone = _cs_loop(bogie_md, bogie_dir, sv, 400)
    m = started(bogie_md, bogie_dir, sv, name="me-beside")
    s = FMU2Slave(guid=bogie_md.guid, unzipDirectory=bogie_dir, modelIdentifier="BogieTrack", instanceName="cs2")
    s.instantiate(callbacks=Recorder().callbacks())
    v = vrs(bogie_md)
    s.setupExperiment(startTime=0.0)
    for k, x in sv.items():
        s.setReal([v[k]], [x])
    s.enterInitializationMode()
    s.exitInitializationMode()
    x = states(m)
    rows = [s.getReal([v["a_b1"]])[0]]
    for i in range(400):
        x[12] = 7.3 * i
        set_states(m, x)
        derivatives(m)
        s.doStep(i * H, H)
        rows.append(s.getReal([v["a_b1"]])[0])
    assert np.array_equal(np.array(rows), alone["a_b1"])
    s.terminate()
    s.freeInstance()
    m.terminate()
    m.freeInstance()
