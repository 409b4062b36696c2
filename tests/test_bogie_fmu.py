"""BogieTrack.fmu through fmpy: validation, the paper's trends, step-size
independence, FMU state round trips, and rejected parameters."""

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

from conftest import Recorder, initialize, slave, started, vrs

V137 = 137 / 3.6
OUT = ["a_b1", "a_b2"]


def rms(x):
    return float(np.sqrt(np.mean(np.asarray(x) ** 2)))


def run(fmu, **start):
    return simulate_fmu(fmu, start_values=start, output=OUT, output_interval=1 / 2048)


def test_validate_fmu_reports_nothing(bogie_fmu):
    assert validate_fmu(bogie_fmu) == []


def test_model_description_contract(bogie_md):
    """The names, causalities and defaults scripts depend on (docs/model.md, "The variable contract")."""
    v = {x.name: x for x in bogie_md.modelVariables}
    for p in ["m_b", "J_b", "m_w", "m_r", "a_b", "k_b", "c_b", "k_r", "c_r", "k_H", "damper1_failure", "damper2_failure",
              "track.seed", "track.components", "track.lambda_min", "track.lambda_max", "track.length",
              "track.fade_length", "track.eta_adm", "track.x0", "track.external"]:
        assert v[p].causality == "parameter", p
    assert v["damper1_failure"].variability == "tunable" and v["damper2_failure"].variability == "tunable"
    for i in ["V", "F_s", "eta1_ext", "eta2_ext"]:
        assert v[i].causality == "input", i
    for o in ["a_b1", "a_b2", "z_b", "v_b", "theta_b", "omega_b", "z_w1", "z_w2", "z_r1", "z_r2", "eta1", "eta2",
              "Q1", "Q2", "F_b1", "F_b2", "x"]:
        assert v[o].causality == "output", o
    assert float(v["V"].start) == pytest.approx(137 / 3.6)
    assert float(v["F_s"].start) == 167e3
    de = bogie_md.defaultExperiment
    assert (float(de.startTime), float(de.stopTime), float(de.stepSize)) == (0, 20, 1 / 2048)
    assert bogie_md.coSimulation.canGetAndSetFMUstate and bogie_md.coSimulation.canSerializeFMUstate
    assert bogie_md.coSimulation.canHandleVariableCommunicationStepSize
    # F_s feeds through to the accelerations.
    deps = {u.variable.name: [d.name for d in (u.dependencies or [])] for u in bogie_md.outputs}
    assert "F_s" in deps["a_b1"] and "F_s" in deps["a_b2"]
    # z_b feeds through no input: it is a continuous state (of Model Exchange), its
    # only dependency itself.
    assert deps["z_b"] == ["z_b"]


def test_default_experiment_gives_finite_outputs(bogie_fmu, bogie_md):
    names = [v.name for v in bogie_md.modelVariables if v.causality == "output"]
    res = simulate_fmu(bogie_fmu, output=names)
    assert res["time"][0] == 0 and res["time"][-1] == pytest.approx(20)
    for n in names:
        assert np.all(np.isfinite(res[n])), n
    # Static deflection at t = 0 and a bogie that moves afterwards.
    assert res["z_b"][0] == pytest.approx(68.4e-3, abs=0.05e-3)
    assert rms(res["a_b1"]) > 0.1
    assert res["x"][-1] == pytest.approx(20 * V137)


@pytest.fixture(scope="module")
def healthy(bogie_fmu):
    return run(bogie_fmu)


def test_a_b2_rms_exceeds_a_b1_rms_when_healthy(healthy):
    """Paper Fig. 5b: the response above the trailing axle is larger."""
    assert rms(healthy["a_b2"]) > 1.05 * rms(healthy["a_b1"])


@pytest.mark.parametrize("axle", [1, 2])
def test_failed_damper_raises_rms(bogie_fmu, healthy, axle):
    """Paper Fig. 6: d = 0.5 raises both RMS accelerations (paper: +15.2 %/+14.7 % on
    axle 1, +10.6 %/+19.1 % on axle 2); each must grow by 5–30 %."""
    failed = run(bogie_fmu, **{f"damper{axle}_failure": 0.5})
    for ch in OUT:
        growth = rms(failed[ch]) / rms(healthy[ch]) - 1
        print(f"axle {axle} failed: RMS {ch} {growth:+.1%}")
        assert 0.05 <= growth <= 0.30, (ch, growth)
    # The channel above the failed damper grows most when axle 2 fails.
    if axle == 2:
        assert rms(failed["a_b2"]) / rms(healthy["a_b2"]) > rms(failed["a_b1"]) / rms(healthy["a_b1"])


def test_same_result_for_different_step_sizes(bogie_fmu):
    """1/2048 s and 1 ms steps agree at common time points (every 125 ms) up to the
    sampling of the track input (the state transition itself is exact)."""
    a = simulate_fmu(bogie_fmu, step_size=1 / 2048, output_interval=1 / 2048, output=OUT + ["z_b"])
    b = simulate_fmu(bogie_fmu, step_size=1e-3, output_interval=1e-3, output=OUT + ["z_b"])
    ta = np.round(a["time"] * 1e6).astype(np.int64)
    tb = np.round(b["time"] * 1e6).astype(np.int64)
    common, ia, ib = np.intersect1d(ta, tb, return_indices=True)
    assert len(common) >= 160
    for ch in OUT:
        err = np.max(np.abs(a[ch][ia] - b[ch][ib])) / rms(a[ch])
        print(f"{ch}: max difference {err:.2e} of the RMS")
        assert err < 2e-3, (ch, err)
    # And a step of 0.1 s (sub-stepped internally) still lands on the same values.
    c = simulate_fmu(bogie_fmu, step_size=0.1, output_interval=0.1, output=OUT)
    tc = np.round(c["time"] * 1e6).astype(np.int64)
    common, ia, ic = np.intersect1d(ta, tc, return_indices=True)
    for ch in OUT:
        assert np.max(np.abs(a[ch][ia] - c[ch][ic])) / rms(a[ch]) < 2e-3


def _advance(s, vr, t, n, h=1 / 2048):
    out = []
    for _ in range(n):
        s.doStep(t, h)
        t += h
        out.append(s.getReal(vr))
    return t, np.array(out)


def test_fmu_state_get_set_and_serialize_continue_bit_for_bit(bogie_md, bogie_dir):
    v = vrs(bogie_md)
    vr = [v["a_b1"], v["a_b2"], v["z_b"], v["Q1"], v["x"]]
    s = started(bogie_md, bogie_dir, "a")
    t, _ = _advance(s, vr, 0.0, 2048)  # 1 s into the run
    s.setReal([v["damper2_failure"]], [0.8])  # a tunable change is part of the state
    state = s.getFMUstate()
    blob = s.serializeFMUstate(state)
    t_end, ref = _advance(s, vr, t, 1024)

    s.setFMUstate(state)
    _, again = _advance(s, vr, t, 1024)
    assert np.array_equal(ref, again)

    # A fresh instance (another process would do the same) from the bytes.
    s2 = started(bogie_md, bogie_dir, "b")
    st2 = s2.deSerializeFMUstate(blob)
    s2.setFMUstate(st2)
    assert s2.getReal([v["damper2_failure"]]) == [0.8]
    _, restored = _advance(s2, vr, t, 1024)
    assert np.array_equal(ref, restored)
    for inst, st in [(s, state), (s2, st2)]:
        inst.freeFMUstate(st)
        inst.terminate()
        inst.freeInstance()


def test_damper_failure_set_mid_run(bogie_md, bogie_dir):
    v = vrs(bogie_md)
    vr = [v["a_b1"], v["a_b2"]]
    runs = {}
    for d in (0.0, 0.9):
        s = started(bogie_md, bogie_dir)
        t, before = _advance(s, vr, 0.0, 8 * 2048)
        s.setReal([v["damper2_failure"]], [d])
        _, after = _advance(s, vr, t, 8 * 2048)
        runs[d] = (before, after)
        s.terminate()
        s.freeInstance()
    assert np.array_equal(runs[0.0][0], runs[0.9][0])
    assert rms(runs[0.9][1][:, 1]) > 1.1 * rms(runs[0.0][1][:, 1])


@pytest.mark.parametrize("name,value,when", [
    ("m_b", -2400.0, "set"),
    ("damper1_failure", 1.5, "set"),
    ("k_H", float("nan"), "set"),
    ("m_b", 0.0, "init"),
    ("track.lambda_min", 200.0, "init"),
])
def test_out_of_range_parameter_fails_with_a_message(bogie_fmu, name, value, when):
    rec = Recorder()
    with pytest.raises(Exception):
        simulate_fmu(bogie_fmu, start_values={name: value}, logger=rec, stop_time=0.1)
    errors = [m for st, _, m in rec.messages if st >= 3]
    assert errors, rec.messages
    assert any(name in m for m in errors), errors
    if when == "init":
        assert any("fmi2ExitInitializationMode" in m for m in errors), errors


def test_integer_parameter_out_of_range(bogie_fmu):
    rec = Recorder()
    with pytest.raises(Exception):
        simulate_fmu(bogie_fmu, start_values={"track.components": 0}, logger=rec, stop_time=0.1)
    assert any("track.components" in m for _, _, m in rec.messages)


def test_wrong_guid_is_refused_with_a_message(bogie_md, bogie_dir):
    from fmpy.fmi2 import FMU2Slave

    rec = Recorder()
    s = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=bogie_dir,
                  modelIdentifier="BogieTrack", instanceName="x")
    with pytest.raises(Exception):
        s.instantiate(callbacks=rec.callbacks())
    assert "GUID" in rec.text()


def test_external_track_input(bogie_md, bogie_dir):
    """track.external: the inputs drive the model; a bump under axle 1 shows up in
    eta1/Q1 at once and moves the bogie."""
    v = vrs(bogie_md)
    s = slave(bogie_md, bogie_dir)
    s.setBoolean([v["track.external"]], [True])
    initialize(s)
    q0 = s.getReal([v["Q1"]])[0]
    s.setReal([v["eta1_ext"]], [0.002])
    eta1, q1 = s.getReal([v["eta1"], v["Q1"]])
    assert eta1 == 0.002
    assert q0 == pytest.approx(-167e3 / 4, rel=1e-9)  # static load per wheel
    assert q1 == pytest.approx(q0 + 1500e6 * 0.002, rel=1e-9)  # Q = -k_H (z_w - z_r - eta)
    t, out = _advance(s, [v["a_b1"], v["a_b2"]], 0.0, 512)
    assert np.max(np.abs(out)) > 0.1
    s.terminate()
    s.freeInstance()
