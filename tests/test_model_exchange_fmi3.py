"""BogieTrack's FMI 3.0 edition as Model Exchange (issue 29): one archive, XML and
binary with <ModelExchange> and <CoSimulation>, as in the FMI 2.0 edition.

What is shown here, through fmpy's FMI 3.0 path: fmpy's CVode gives the Co-Simulation's
accelerations to 1e-5 of their peak (healthy and failed, 80-160 km/h) and the FMI 2.0
edition's Model Exchange run bit for bit; a failure switched on mid-run in event mode
agrees with the Co-Simulation; fmi3GetDirectionalDerivative is the finite differences
and its Jacobian's eigenvalues are the modes of the SPEC's M, C, K (built in
test_model_exchange.py, independently of the model); bad ME calls are refused with a
message naming the FMI 3.0 function and change nothing; FMI 2.0 and FMI 3.0 instances,
ME and CS, live side by side."""

import ctypes
import shutil
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi3 import FMU3Model, FMU3Slave

from conftest import vrs
from test_fmi3 import Log3, fmu3
from test_model_exchange import (H, INPUTS, KMH, OUT, STATES, X0, Host2, _cs_loop, _me_loop, peak_error, ptr,
                                 set_states, spec_state_matrix)
from test_model_exchange import started as started2
from test_model_exchange import states as states2

NX = len(STATES)


@pytest.fixture(scope="module")
def ed3():
    """The FMI 3.0 edition of BogieTrack: (path, model description, unpacked folder)."""
    path = fmu3("BogieTrack")
    d = extract(path)
    yield path, read_model_description(path), d
    shutil.rmtree(d, ignore_errors=True)


def model3(md, d, name="me3"):
    log = Log3()
    m = FMU3Model(guid=md.instantiationToken, unzipDirectory=d, modelIdentifier=md.modelExchange.modelIdentifier,
                  instanceName=name)
    m.instantiate(logMessage=log)
    m.log = log
    return m


def started3(md, d, start_values=None, name="me3"):
    """An FMI 3.0 ME instance in continuous-time mode at t = 0."""
    m = model3(md, d, name)
    v = vrs(md)
    for k, x in (start_values or {}).items():
        if isinstance(x, bool):
            m.setBoolean([v[k]], [x])
        else:
            m.setFloat64([v[k]], [float(x)])
    m.enterInitializationMode(startTime=0.0)
    m.exitInitializationMode()
    assert not m.updateDiscreteStates()[0]
    m.enterContinuousTimeMode()
    return m


def states3(m):
    x = np.zeros(NX)
    m.getContinuousStates(ptr(x), NX)
    return x


def derivatives3(m):
    dx = np.zeros(NX)
    m.getContinuousStateDerivatives(ptr(dx), NX)
    return dx


def errors(m):
    return [t for s, _, t in m.log.messages if s >= 3]


def test_the_fmi3_edition_offers_both_interfaces(ed3, bogie_md):
    path, md, d = ed3
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier == "BogieTrack"
    # The capabilities as written (fmpy reads FMI 3.0's providesDirectionalDerivatives
    # under FMI 2.0's name only, so not at all).
    root = ET.fromstring(zipfile.ZipFile(path).read("modelDescription.xml"))
    me, cs = root.find("ModelExchange").attrib, root.find("CoSimulation").attrib
    assert me["providesDirectionalDerivatives"] == "true" and me["needsCompletedIntegratorStep"] == "false"
    assert me["canGetAndSetFMUState"] == me["canSerializeFMUState"] == "true"
    assert cs["providesDirectionalDerivatives"] == "false"
    # The states by their derivatives, in the order of the FMI 2.0 edition, on the same
    # value references.
    assert [dv.variable.derivative.name for dv in md.derivatives] == STATES
    assert [dv.variable.name for dv in md.derivatives] == [f"der({s})" for s in STATES]
    v2, v3 = vrs(bogie_md), vrs(md)
    assert all(v3[s] == v2[s] and v3[f"der({s})"] == v2[f"der({s})"] for s in STATES)
    m = model3(md, d)
    assert m.getNumberOfContinuousStates() == NX and m.getNumberOfEventIndicators() == 0
    m.freeInstance()


CASES = [(kmh, dd) for kmh in (80, 120, 160) for dd in ((0.0, 0.0), (0.0, 0.7))]


@pytest.mark.parametrize("kmh,failure", CASES, ids=[f"{k}kmh-d{d[1]}" for k, d in CASES])
def test_cvode_gives_the_cosimulation_and_the_fmi2_model_exchange(ed3, bogie_fmu, kmh, failure):
    path = ed3[0]
    sv = {"V": kmh * KMH, "track.x0": X0, "damper1_failure": failure[0], "damper2_failure": failure[1]}
    kw = dict(stop_time=1.0, output_interval=H, start_values=sv, output=OUT)
    me3 = simulate_fmu(path, fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-10, **kw)
    cs3 = simulate_fmu(path, fmi_type="CoSimulation", step_size=H, **kw)
    err = peak_error(me3, cs3)
    assert max(err.values()) < 1e-5, err
    assert np.max(np.abs(cs3["a_b2"])) > 1.0
    # The same solver on the FMI 2.0 edition: the same derivatives, so the same run.
    me2 = simulate_fmu(bogie_fmu, fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-10, **kw)
    assert len(me2) == len(me3)
    for k in OUT:
        assert np.max(np.abs(me2[k] - me3[k])) <= 1e-12 * np.max(np.abs(me2[k])), k


class Host3(Host2):
    """test_model_exchange's host, on an FMI 3.0 instance."""

    def states(self):
        return states3(self.m)

    def derivatives(self):
        return derivatives3(self.m)

    def get(self, refs):
        return self.m.getFloat64(refs)

    def set(self, refs, values):
        self.m.setFloat64(refs, values)

    def new_discrete_states_needed(self):
        return self.m.updateDiscreteStates()[0]


def test_a_failure_switched_on_in_event_mode_agrees(ed3, bogie_md, bogie_dir):
    _, md, d = ed3
    sv = {"V": 137 * KMH, "track.x0": X0}
    steps = 1024
    times = np.arange(steps + 1) * H
    switch = (0.25, {"damper2_failure": 0.7})
    me = _me_loop(md, Host3(started3(md, d, sv)), times, switch)
    cs = _cs_loop(bogie_md, bogie_dir, sv, steps, switch)
    err = peak_error(me, cs)
    assert max(err.values()) < 1e-5, err
    healthy = _cs_loop(bogie_md, bogie_dir, sv, steps)
    after = times > 0.3
    assert np.max(np.abs(healthy["a_b2"][after] - cs["a_b2"][after])) > 100 * err["a_b2"] * np.max(np.abs(cs["a_b2"]))


def _unknowns_and_knowns(md):
    v = vrs(md)
    knowns = [v[s] for s in STATES] + [v[i] for i in INPUTS]
    unknowns = [dv.variable.valueReference for dv in md.derivatives] + [v[o] for o in OUT]
    return unknowns, knowns


def _evaluate3(m, v, x, inputs, unknowns):
    set_states(m, x)
    m.setFloat64([v[k] for k in INPUTS], [inputs[k] for k in INPUTS])
    return np.concatenate([derivatives3(m), m.getFloat64(unknowns[NX:])])


def test_directional_derivatives_are_the_finite_differences_and_the_fmi2_ones(ed3, bogie_md, bogie_dir):
    _, md, d = ed3
    v = vrs(md)
    sv = {"track.x0": X0, "damper1_failure": 0.3}
    m = started3(md, d, sv)
    unknowns, knowns = _unknowns_and_knowns(md)
    x = states3(m)
    x[12] = 321.7
    x[6:12] = [0.02, -0.01, 0.05, -0.03, 0.004, 0.002]
    inputs = {"V": 30.0, "F_s": 150e3, "eta1_ext": 0.0, "eta2_ext": 0.0}
    m.setTime(1.0)
    base = _evaluate3(m, v, x, inputs, unknowns)
    # The FMI 2.0 edition at the same point.
    m2 = started2(bogie_md, bogie_dir, sv)
    m2.setTime(1.0)
    m2.setContinuousStates(ptr(np.ascontiguousarray(x)), NX)
    m2.setReal([v[k] for k in INPUTS], [inputs[k] for k in INPUTS])
    for j, k in enumerate(knowns):
        dd = np.array(m.getDirectionalDerivative(unknowns, [k], [1.0]))
        assert np.array_equal(dd, np.array(m2.getDirectionalDerivative(unknowns, [k], [1.0]))), k
        h = {12: 1e-3, 14: 1.0}.get(j, 1e-6)
        xp, xm, ip, im = x.copy(), x.copy(), dict(inputs), dict(inputs)
        if j < NX:
            xp[j] += h
            xm[j] -= h
        else:
            ip[INPUTS[j - NX]] += h
            im[INPUTS[j - NX]] -= h
        fd = (_evaluate3(m, v, xp, ip, unknowns) - _evaluate3(m, v, xm, im, unknowns)) / (2 * h)
        scale = np.maximum(np.abs(dd), np.max(np.abs(dd)) * 1e-3 + 1e-9)
        assert np.max(np.abs(dd - fd) / scale) < 1e-6, md.modelVariables[k].name
    assert np.array_equal(_evaluate3(m, v, x, inputs, unknowns), base)
    for inst in (m, m2):
        inst.terminate()
        inst.freeInstance()


@pytest.mark.parametrize("d2", [0.0, 0.7])
def test_the_fmi3_jacobians_eigenvalues_are_the_modes(ed3, d2):
    _, md, d = ed3
    m = started3(md, d, {"track.x0": X0})
    if d2:
        m.enterEventMode()
        m.setFloat64([vrs(md)["damper2_failure"]], [d2])
        m.updateDiscreteStates()
        m.enterContinuousTimeMode()
    v = vrs(md)
    der_refs = [dv.variable.valueReference for dv in md.derivatives]
    J = np.array([m.getDirectionalDerivative(der_refs, [v[s]], [1.0]) for s in STATES]).T
    ours = np.linalg.eigvals(J)
    spec = np.concatenate([np.linalg.eigvals(spec_state_matrix(0.0, d2)), [0.0]])
    key = lambda e: (round(e.imag, 3), e.real)
    for a, b in zip(sorted(ours, key=key), sorted(spec, key=key)):
        assert abs(a - b) <= 1e-9 * max(abs(b), 1.0), (a, b)
    m.terminate()
    m.freeInstance()


def test_bad_fmi3_me_calls_are_refused_and_change_nothing(ed3):
    _, md, d = ed3
    m = started3(md, d)
    x = states3(m)
    x[12] = 10.0
    set_states(m, x)
    d0 = derivatives3(m)
    with pytest.raises(Exception):
        m.setContinuousStates(ptr(np.zeros(12)), 12)
    assert "fmi3SetContinuousStates: nx = 12, but BogieTrack has 13 continuous states" in errors(m)[-1]
    bad = x.copy()
    bad[4] = np.nan
    with pytest.raises(Exception):
        set_states(m, bad)
    assert '"z_r1"' in errors(m)[-1] and "not a finite number" in errors(m)[-1]
    assert np.array_equal(states3(m), x) and np.array_equal(derivatives3(m), d0)
    with pytest.raises(Exception):
        m.updateDiscreteStates()
    assert "fmi3UpdateDiscreteStates is not allowed in state ContinuousTimeMode" in errors(m)[-1]
    with pytest.raises(Exception):
        m.setFloat64([vrs(md)["damper2_failure"]], [0.5])
    assert "ContinuousTimeMode" in errors(m)[-1]
    # The seed and the sensitivity must have one value per known and unknown.
    v = vrs(md)
    with pytest.raises(Exception):
        m.getDirectionalDerivative([v["der(v_b)"]], [v["z_b"]], [1.0], nSensitivity=2)
    assert "nSensitivity = 2" in errors(m)[-1]
    do_step = m.dll.fmi3DoStep
    do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_bool] + [ctypes.c_void_p] * 4
    b, t = ctypes.c_bool(), ctypes.c_double()
    assert do_step(m.component, 0.0, H, True, ctypes.byref(b), ctypes.byref(b), ctypes.byref(b), ctypes.byref(t)) == 3
    assert "fmi3DoStep is a Co-Simulation function; this is a Model Exchange instance" in errors(m)[-1]
    assert np.array_equal(states3(m), x) and np.array_equal(derivatives3(m), d0)
    m.terminate()
    m.freeInstance()


def test_a_co_simulation_fmu_refuses_fmi3_model_exchange():
    path = fmu3("CccDetector")
    md, d = read_model_description(path), extract(path)
    try:
        log = Log3()
        m = FMU3Model(guid=md.instantiationToken, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="det-me")
        with pytest.raises(Exception, match="Failed to instantiate"):
            m.instantiate(logMessage=log)
        assert "CccDetector is a Co-Simulation FMU; use fmi3InstantiateCoSimulation" in log.text()
    finally:
        shutil.rmtree(d, ignore_errors=True)


def test_fmi2_and_fmi3_instances_of_both_interfaces_live_side_by_side(ed3, bogie_md, bogie_dir):
    """An FMI 3.0 CS instance stepped while an FMI 3.0 and an FMI 2.0 ME instance of the
    same binary are evaluated in between gives the bits of one stepped alone."""
    _, md, d = ed3
    sv = {"V": 100 * KMH, "track.x0": X0}
    alone = _cs_loop(bogie_md, bogie_dir, sv, 300)
    me3 = started3(md, d, sv, name="me3-beside")
    me2 = started2(bogie_md, bogie_dir, sv, name="me2-beside")
    s = FMU3Slave(guid=md.instantiationToken, unzipDirectory=d, modelIdentifier="BogieTrack", instanceName="cs3")
    s.instantiate(logMessage=Log3())
    v = vrs(md)
    for k, x in sv.items():
        s.setFloat64([v[k]], [x])
    s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    x3, x2 = states3(me3), states2(me2)
    rows = [s.getFloat64([v["a_b1"]])[0]]
    for i in range(300):
        x3[12] = x2[12] = 5.1 * i
        set_states(me3, x3)
        derivatives3(me3)
        me2.setContinuousStates(ptr(x2), NX)
        s.doStep(i * H, H)
        rows.append(s.getFloat64([v["a_b1"]])[0])
    assert np.array_equal(np.array(rows), alone["a_b1"])
    for inst in (s, me3, me2):
        inst.terminate()
        inst.freeInstance()
