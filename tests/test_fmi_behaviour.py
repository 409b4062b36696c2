"""The FMI 2.0 contract of the shared plumbing, on BogieTrack's real binary: wrong call
order, bad arguments and broken states get fmi2Error with a message naming the
function, and the instance keeps what it had."""

import ctypes

import numpy as np
import pytest
from fmpy.fmi2 import fmi2ModelExchange

from conftest import Recorder, initialize, slave, started, vrs

H = 1 / 2048


def errors(s):
    return [m for st, _, m in s.recorder.messages if st >= 3]


def test_wrong_call_order(bogie_md, bogie_dir):
    v = vrs(bogie_md)
    s = slave(bogie_md, bogie_dir)
    with pytest.raises(Exception):
        s.doStep(0.0, H)
    assert any("fmi2DoStep" in m and "Instantiated" in m for m in errors(s)), errors(s)
    with pytest.raises(Exception):
        s.getReal([v["a_b1"]])
    with pytest.raises(Exception):
        s.exitInitializationMode()
    # Still usable in the right order.
    initialize(s)
    s.doStep(0.0, H)
    s.terminate()
    with pytest.raises(Exception):
        s.doStep(H, H)
    assert any("Terminated" in m for m in errors(s))
    s.reset()  # back to Instantiated with start values
    initialize(s)
    s.doStep(0.0, H)
    s.freeInstance()


def test_bad_arguments_change_nothing(bogie_md, bogie_dir):
    v = vrs(bogie_md)
    s = started(bogie_md, bogie_dir)
    ref = started(bogie_md, bogie_dir, "ref")
    vr = [v["a_b1"], v["a_b2"], v["z_b"]]
    bad_calls = [
        ("fixed parameter after initialisation", lambda: s.setReal([v["m_b"]], [3000.0]), "m_b"),
        ("unknown value reference", lambda: s.setReal([9999], [1.0]), "9999"),
        ("type mismatch", lambda: s.setInteger([v["V"]], [1]), "Real"),
        ("NaN input", lambda: s.setReal([v["V"]], [float("nan")]), "finite"),
        ("negative speed", lambda: s.setReal([v["V"]], [-1.0]), "V"),
        ("failure degree above 1, all-or-nothing", lambda: s.setReal([v["damper1_failure"], v["damper2_failure"]], [0.5, 1.5]), "damper2_failure"),
        ("negative step (h = 0 is allowed: event iteration)", lambda: s.doStep(0.0, -H), "communicationStepSize"),
        ("infinite step", lambda: s.doStep(0.0, float("inf")), "communicationStepSize"),
        ("time that does not match", lambda: s.doStep(1.0, H), "currentCommunicationPoint"),
        ("directional derivative", lambda: s.getDirectionalDerivative([v["a_b1"]], [v["F_s"]], [1.0]), "fmi2GetDirectionalDerivative"),
        ("cancel without a pending step", lambda: s.cancelStep(), "fmi2CancelStep"),
    ]
    for what, call, word in bad_calls:
        n = len(errors(s))
        with pytest.raises(Exception):
            call()
        new = errors(s)[n:]
        assert new and word in new[-1], (what, new)
    # Nothing of the above changed the instance: it continues like an untouched one.
    assert s.getReal([v["damper1_failure"], v["m_b"]]) == [0.0, 2400.0]
    t = 0.0
    for _ in range(512):
        s.doStep(t, H)
        ref.doStep(t, H)
        t += H
    assert s.getReal(vr) == ref.getReal(vr)


def test_broken_serialized_states_are_rejected(bogie_md, bogie_dir):
    v = vrs(bogie_md)
    s = started(bogie_md, bogie_dir)
    t = 0.0
    for _ in range(100):
        s.doStep(t, H)
        t += H
    good = s.serializeFMUstate(s.getFMUstate())
    rng = np.random.default_rng(5)
    blobs = {
        "empty": b"",
        "truncated": good[: len(good) // 2],
        "random": bytes(rng.integers(0, 256, len(good), dtype=np.uint8)),
        "one byte flipped": good[:60] + bytes([good[60] ^ 0x10]) + good[61:],
        "extended": good + b"\0",
    }
    for what, blob in blobs.items():
        n = len(errors(s))
        with pytest.raises(Exception):
            s.deSerializeFMUstate(blob)
        assert errors(s)[n:] and "fmi2DeSerializeFMUstate" in errors(s)[-1], what
    # A state of another FMU (GUID in the header) is refused too.
    other = good.replace(bogie_md.guid.encode(), b"{00000000-0000-0000-0000-000000000000}"[: len(bogie_md.guid)])
    with pytest.raises(Exception):
        s.deSerializeFMUstate(other)
    assert "GUID" in errors(s)[-1]
    # The instance is unharmed.
    s.doStep(t, H)
    assert np.all(np.isfinite(s.getReal([v["a_b1"], v["z_b"]])))


def test_fmu_state_of_another_instance_is_refused(bogie_md, bogie_dir):
    a = started(bogie_md, bogie_dir, "a")
    b = started(bogie_md, bogie_dir, "b")
    st = a.getFMUstate()
    with pytest.raises(Exception):
        b.setFMUstate(st)
    assert any("not created by this instance" in m for m in errors(b))
    a.freeFMUstate(st)


def test_model_exchange_is_refused_by_a_co_simulation_fmu(det_md, det_dir, bogie_md, bogie_dir):
    """CccDetector has no ModelExchange element: fmi2ModelExchange is refused, with why.
    (BogieTrack has both interfaces: tests/test_model_exchange.py.)"""
    assert det_md.modelExchange is None and bogie_md.modelExchange is not None
    s = slave(det_md, det_dir)  # loads the library
    rec = Recorder()
    cb = rec.callbacks()
    c = s.fmi2Instantiate(b"me", fmi2ModelExchange, det_md.guid.encode(), b"", ctypes.byref(cb), 0, 0)
    assert not c
    assert "Co-Simulation" in rec.text()


def test_call_logging(bogie_md, bogie_dir):
    s = initialize(slave(bogie_md, bogie_dir, logging_on=True))
    s.doStep(0.0, H)
    cats = {c for _, c, _ in s.recorder.messages}
    assert "logCalls" in cats and "logEvents" in cats
    assert any("fmi2DoStep(currentCommunicationPoint=0" in m for _, _, m in s.recorder.messages)
