"""CccDetector's reference is data: the shipped file in resources/, another
one through the `reference` parameter, bad files refused at initialisation with the
file and line, speeds outside the reference without a verdict, and the online
learning phase (learn_time) whose result comes back as a reference file."""

import pathlib
import re
import tomllib

import numpy as np
import pytest

from conftest import Recorder, slave, vrs

H = 1 / 2048
V137 = 137 / 3.6


def shipped(det_dir):
    return (pathlib.Path(det_dir) / "resources" / "reference.toml").read_text()


def init(det_md, det_dir, reference=None, reals=None, rec=None):
    """An instance with these start values; returns (instance, exit status ok?, recorder)."""
    rec = rec or Recorder()
    s = slave(det_md, det_dir, recorder=rec)
    ids = vrs(det_md)
    s.setupExperiment(startTime=0)
    s.enterInitializationMode()
    if reference is not None:
        s.setString([ids["reference"]], [str(reference)])
    for k, v in (reals or {}).items():
        s.setReal([ids[k]], [v])
    try:
        s.exitInitializationMode()
        ok = True
    except Exception:
        ok = False
    return s, ok, rec


def errors(rec):
    return [m for st, _, m in rec.messages if st >= 3]


def signal(n, seed=1, lead=140):
    rng = np.random.default_rng(seed)
    from scipy import signal as sg
    e = rng.standard_normal(n + lead)
    base = sg.lfilter([1.0], [1.0, -1.97, 0.9704], e)
    return base[lead:] + 0.3 * rng.standard_normal(n), base[:n] + 0.3 * rng.standard_normal(n)


def steps(s, ids, a1, a2, v, t0=0.0, h=H):
    for i in range(len(a1)):
        s.setReal([ids["a1"], ids["a2"], ids["V"]], [a1[i], a2[i], v])
        s.doStep(t0 + i * h, h)
    return t0 + len(a1) * h


def usable_after_reset(s, det_md, det_dir):
    """fmi2Reset, then the shipped reference: initialises and steps."""
    ids = vrs(det_md)
    s.reset()
    s.setupExperiment(startTime=0)
    s.enterInitializationMode()
    s.setString([ids["reference"]], [""])
    s.exitInitializationMode()
    a1, a2 = signal(200)
    steps(s, ids, a1, a2, V137)


def first_row_line(text):
    return next(i for i, l in enumerate(text.splitlines(), 1) if l.startswith("[[speed]]"))


def bad_files(text):
    lines = text.splitlines()
    row = first_row_line(text)
    mean_line = next(i for i in range(row, len(lines)) if lines[i].startswith("mean = "))
    cov_line = next(i for i in range(row, len(lines)) if lines[i].startswith("cov = "))
    nan = lines.copy()
    nan[mean_line] = re.sub(r"\[([-0-9.e]+),", "[nan,", nan[mean_line], count=1)
    notpd = lines.copy()
    notpd[cov_line] = re.sub(r"\[\[([-0-9.e]+),", "[[-1.0,", notpd[cov_line], count=1)
    return {
        "empty": ("", "empty"),
        "truncated": ("\n".join(lines[: cov_line + 1])[:-40], "line"),
        "NaN in a mean": ("\n".join(nan), f"line {row}"),
        "wrong version": (text.replace("version = 2", "version = 3", 1), "format version 3"),
        "covariance not positive definite": ("\n".join(notpd), "not positive definite"),
        "not a reference": ('format = "something else"\nversion = 2\n', "not a CccDetector reference"),
    }


@pytest.mark.parametrize("case", ["empty", "truncated", "NaN in a mean", "wrong version", "covariance not positive definite", "not a reference"])
def test_a_bad_reference_fails_initialisation_with_file_and_line(det_md, det_dir, tmp_path, case):
    text, words = bad_files(shipped(det_dir))[case]
    f = tmp_path / "bad ref.toml"
    f.write_text(text)
    s, ok, rec = init(det_md, det_dir, reference=f)
    msg = "\n".join(errors(rec))
    print(case, "->", msg)
    assert not ok
    assert "fmi2ExitInitializationMode" in msg and str(f) in msg and words in msg, msg
    usable_after_reset(s, det_md, det_dir)
    s.freeInstance()


def test_a_reference_for_another_wheelbase_is_refused(det_md, det_dir, tmp_path):
    f = tmp_path / "md.toml"
    f.write_text(shipped(det_dir))
    s, ok, rec = init(det_md, det_dir, reference=f, reals={"wheelbase": 2.8})
    msg = "\n".join(errors(rec))
    assert not ok and "wheelbase 2.5 m (the detector has 2.8 m)" in msg, msg
    usable_after_reset(s, det_md, det_dir)
    s.freeInstance()


def test_a_missing_reference_path_is_refused(det_md, det_dir, tmp_path):
    s, ok, rec = init(det_md, det_dir, reference=tmp_path / "nope.toml")
    assert not ok and "cannot read" in "\n".join(errors(rec)) and "nope.toml" in "\n".join(errors(rec))
    usable_after_reset(s, det_md, det_dir)
    s.freeInstance()


def test_a_file_uri_with_a_space_works_and_gives_the_same_outputs(det_md, det_dir, tmp_path):
    d = tmp_path / "my refs"
    d.mkdir()
    f = d / "ref.toml"
    f.write_text(shipped(det_dir))
    uri = "file://" + str(f).replace(" ", "%20")
    a1, a2 = signal(int(12 / H))
    outs = []
    for ref in (uri, ""):
        s, ok, rec = init(det_md, det_dir, reference=ref)
        assert ok, errors(rec)
        ids = vrs(det_md)
        steps(s, ids, a1, a2, V137)
        outs.append(s.getReal([ids["ccc"], ids["score1"], ids["score2"], ids["score_both"]]))
        s.freeInstance()
    assert outs[0] == outs[1] and np.isfinite(outs[0]).all()


def test_the_shipped_reference_does_not_fit_another_wheelbase_no_verdict_one_warning(det_md, det_dir):
    s, ok, rec = init(det_md, det_dir, reals={"wheelbase": 2.8})
    assert ok
    ids = vrs(det_md)
    a1, a2 = signal(int(12 / H))
    steps(s, ids, a1, a2, V137)
    warn = [m for st, _, m in rec.messages if st == 1]
    assert any("made for wheelbase 2.5 m" in m and "no verdict" in m for m in warn), warn
    assert s.getBoolean([ids["valid"], ids["fault"]]) == [True, False]
    assert s.getReal([ids["score1"], ids["score2"], ids["score_both"]]) == [0.0, 0.0, 0.0]
    s.freeInstance()


def test_a_speed_outside_the_reference_gives_no_verdict_and_one_warning(det_md, det_dir):
    s, ok, rec = init(det_md, det_dir)
    ids = vrs(det_md)
    a1, a2 = signal(int(14 / H))
    v = 230 / 3.6  # the shipped reference covers 55-205 km/h
    steps(s, ids, a1, a2, v)
    assert s.getBoolean([ids["valid"]]) == [False]
    assert s.getInteger([ids["windows"], ids["suspect_axle"]]) == [0, 0]
    outside = [m for st, _, m in rec.messages if st == 1 and "outside the speeds of the reference" in m]
    assert len(outside) == 1, rec.messages
    s.freeInstance()


def test_none_gives_the_ccc_without_a_verdict(det_md, det_dir):
    s, ok, rec = init(det_md, det_dir, reference="none")
    ids = vrs(det_md)
    a1, a2 = signal(int(12 / H))
    steps(s, ids, a1, a2, V137)
    assert s.getBoolean([ids["valid"]]) == [True] and s.getReal([ids["score1"]]) == [0.0]
    assert not [m for st, _, m in rec.messages if st >= 1]
    s.freeInstance()


# ---- learning inside the FMU -------------------------------------------------

def learn_run(bogie_md, bogie_dir, det_md, det_dir, learn, stop, fail_at=None, h=1 / 512, snapshot_at=None):
    """BogieTrack -> CccDetector with learn_time; the axle-2 damper fails by 70 % at
    `fail_at` (a tunable parameter). Returns the detector's final outputs, its
    `learning` over time, the learned reference text, and (BogieTrack, the detector, its
    state at `snapshot_at`, [(t, a1, a2)] of the steps the detector took after it)."""
    b = slave(bogie_md, bogie_dir, "bogie")
    d = slave(det_md, det_dir, "det")
    bv, dv = vrs(bogie_md), vrs(det_md)
    b.setupExperiment(startTime=0)
    b.enterInitializationMode()
    b.setReal([bv["V"]], [V137])
    b.exitInitializationMode()
    d.setupExperiment(startTime=0)
    d.enterInitializationMode()
    d.setReal([dv["V"], dv["learn_time"]], [V137, learn])
    d.exitInitializationMode()
    t, k, learning, snap, after = 0.0, 0, [], None, []
    while t < stop - 1e-9:
        if fail_at is not None and abs(t - fail_at) < h / 2:
            b.setReal([bv["damper2_failure"]], [0.7])
        a = b.getReal([bv["a_b1"], bv["a_b2"]])
        if snap is not None:
            after.append((t, *a))
        d.setReal([dv["a1"], dv["a2"]], a)
        b.doStep(t, h)
        d.doStep(t, h)
        k += 1
        t = k * h
        if k % 256 == 0:
            learning.append((t, d.getBoolean([dv["learning"]])[0]))
        if snapshot_at is not None and snap is None and t >= snapshot_at:
            snap = d.getFMUstate()
    out = {"fault": d.getBoolean([dv["fault"]])[0], "valid": d.getBoolean([dv["valid"]])[0], "axle": d.getInteger([dv["suspect_axle"]])[0]}
    text = d.getString([dv["learned_reference"]])[0]
    text = text.decode() if isinstance(text, bytes) else text
    return out, learning, text, (b, d, snap, after)


def test_learning_builds_a_baseline_then_monitors(bogie_md, bogie_dir, det_md, det_dir, tmp_path):
    """Learn 150 s healthy at 137 km/h, then the axle-2 damper fails: no verdict while
    learning, the failure found afterwards, and the learned baseline comes out as a
    reference file that another instance loads."""
    out, learning, text, (b, d, _, _) = learn_run(bogie_md, bogie_dir, det_md, det_dir, 150.0, 185.0, fail_at=155.0)
    assert all(l for t, l in learning if t < 149) and not any(l for t, l in learning if t > 152)
    assert out["fault"] and out["axle"] == 2, out
    ref = tomllib.loads(text)
    assert ref["source"] == "learned" and ref["version"] == 2 and ref["signatures"] == "rule"
    assert len(ref["speed"]) == 1 and abs(ref["speed"][0]["kmh"] - 137.0) < 1e-6 and ref["speed"][0]["windows"] > 250
    f = tmp_path / "learned.toml"
    f.write_text(text)
    s, ok, rec = init(det_md, det_dir, reference=f)
    assert ok, errors(rec)
    for x in (b, d, s):
        x.freeInstance()


def test_learning_without_a_failure_raises_no_alarm(bogie_md, bogie_dir, det_md, det_dir):
    out, learning, text, (b, d, _, _) = learn_run(bogie_md, bogie_dir, det_md, det_dir, 150.0, 200.0)
    assert out["valid"] and not out["fault"], out
    b.freeInstance()
    d.freeInstance()


def test_the_learned_baseline_is_part_of_the_fmu_state(bogie_md, bogie_dir, det_md, det_dir):
    """A state taken while learning, restored in the same instance and serialised into
    another, ends learning, on the same input as the run that never stopped (BogieTrack's
    accelerations, recorded), with that run's learned reference."""
    out, _, text, (b, d, snap, after) = learn_run(bogie_md, bogie_dir, det_md, det_dir, 140.0, 142.0, snapshot_at=100.0)
    assert text and after[0][0] >= 100.0, "the run learned a reference after the snapshot"
    blob = d.serializeFMUstate(snap)
    dv = vrs(det_md)
    other = slave(det_md, det_dir, "other")
    other.setupExperiment(startTime=0)
    other.enterInitializationMode()
    other.setReal([dv["V"], dv["learn_time"]], [V137, 140.0])
    other.exitInitializationMode()
    st = other.deSerializeFMUstate(blob)
    other.setFMUstate(st)
    d.setFMUstate(snap)
    for t, a1, a2 in after:
        for x in (d, other):
            x.setReal([dv["a1"], dv["a2"]], [a1, a2])
            x.doStep(t, 1 / 512)
    t1 = d.getString([dv["learned_reference"]])[0]
    t2 = other.getString([dv["learned_reference"]])[0]
    t1, t2 = (x.decode() if isinstance(x, bytes) else x for x in (t1, t2))
    assert t1 == text and t2 == text
    for x in (b, d, other):
        x.freeInstance()
