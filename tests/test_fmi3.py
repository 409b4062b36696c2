"""The FMI 3.0 editions (target/fmu/fmi3/): the same binaries as the FMI 2.0 FMUs,
with a model description generated from the FMI 2.0 one. Run through fmpy's FMI 3.0
path they must be valid, give the FMI 2.0 editions' results bit for bit, and refuse
what FMI 3.0 says they must refuse."""

import ctypes
import os
import re
import shutil
import subprocess
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from conftest import FMU_DIR, ROOT, Recorder, vrs

MODELS = ["BogieTrack", "CccDetector", "CarBody"]
FS = 2048.0
H = 1.0 / FS


def fmu3(name):
    p = FMU_DIR / "fmi3" / f"{name}.fmu"
    if not p.exists():
        pytest.fail(f"{p} missing: run `bogie pack` first")
    return str(p)


def fmu2(name):
    return str(FMU_DIR / f"{name}.fmu")


@pytest.fixture(scope="module")
def unpacked():
    """Each edition of each FMU, unpacked once: {(name, 2|3): (md, dir)}."""
    out = {}
    for name in ("BogieTrack", "CccDetector"):
        for ed, path in ((2, fmu2(name)), (3, fmu3(name))):
            out[(name, ed)] = (read_model_description(path), extract(path))
    yield out
    for _, d in out.values():
        shutil.rmtree(d, ignore_errors=True)


class Log3:
    """An fmi3LogMessageCallback that keeps (status, category, message)."""

    def __init__(self):
        self.messages = []

    def __call__(self, env, status, category, message):
        self.messages.append((status, (category or b"").decode(), (message or b"").decode()))

    def text(self):
        return "\n".join(m for _, _, m in self.messages)


def slave3(md, d, name="inst", log=None, **kw):
    s = FMU3Slave(guid=md.instantiationToken, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.log = log or Log3()
    s.instantiate(logMessage=s.log, **kw)
    return s


def slave2(md, d, name="inst"):
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.rec = Recorder()
    s.instantiate(callbacks=s.rec.callbacks())
    return s


@pytest.mark.parametrize("name", MODELS)
def test_fmi3_editions_are_valid_and_name_the_same_variables(name):
    assert validate_fmu(fmu3(name)) == []
    md2, md3 = read_model_description(fmu2(name)), read_model_description(fmu3(name))
    assert md3.fmiVersion == "3.0" and md3.instantiationToken == md2.guid
    v2 = {v.name: v for v in md2.modelVariables}
    v3 = {v.name: v for v in md3.modelVariables}
    # FMI 3.0 adds its independent variable, after the last value reference, and the
    # arrays FMI 2.0 cannot have (CccDetector's ccc_lags, ccc_curve, features): outputs
    # with a fixed dimension, after time.
    arrays = {n for n, v in v3.items() if v.dimensions}
    assert set(v3) - set(v2) == {"time"} | arrays and v3["time"].causality == "independent"
    assert arrays == ({"ccc_lags", "ccc_curve", "features"} if name == "CccDetector" else set())
    for n in arrays:
        assert v3[n].type == "Float64" and v3[n].causality == "output" and v3[n].valueReference > v3["time"].valueReference
    assert v3["time"].valueReference == max(v.valueReference for v in md2.modelVariables) + 1
    types = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
    for n, a in v2.items():
        b = v3[n]
        assert (b.valueReference, b.causality, b.variability, b.unit, b.description) == (
            a.valueReference, a.causality, a.variability, a.unit, a.description), n
        assert b.type == types[a.type], n
        assert str(b.start) == str(a.start) and b.min == a.min and b.max == a.max, n
    outs2 = [u.variable.name for u in md2.outputs]
    outs3 = [u.variable.name for u in md3.outputs]
    by_vr = sorted(arrays, key=lambda n: v3[n].valueReference)
    assert outs3 == outs2 + by_vr  # the arrays are outputs too, after the scalars
    deps2 = [sorted(x.name for x in (u.dependencies or [])) for u in md2.outputs]
    deps3 = [sorted(x.name for x in (u.dependencies or [])) for u in md3.outputs]
    assert deps3 == deps2 + [[]] * len(by_vr)


@pytest.mark.parametrize("kmh,failure", [(80, {}), (123.4, {"damper2_failure": 0.6}), (160, {"damper1_failure": 1.0})])
def test_bogie_fmi3_outputs_equal_the_fmi2_edition_bit_for_bit(kmh, failure):
    out = ["a_b1", "a_b2", "eta1", "eta2", "x", "z_b", "theta_b"]
    start = {"V": kmh / 3.6, **failure}
    kw = dict(start_values=start, output=out, output_interval=H, stop_time=1.5)
    r2 = simulate_fmu(fmu2("BogieTrack"), **kw)
    r3 = simulate_fmu(fmu3("BogieTrack"), **kw)
    assert len(r2) == len(r3) > 3000
    for n in out:
        assert np.array_equal(r2[n], r3[n]), n
    assert np.ptp(r3["a_b1"]) > 0.1  # the track excites the bogie: not a comparison of zeros


def run_pair(unpacked, ed, kmh, degree, seconds=20.0):
    """BogieTrack → CccDetector at 2048 Hz through edition `ed` (2 or 3): the CCC of
    every window, the time the alarm rose, and the final verdict."""
    (bmd, bdir), (dmd, ddir) = unpacked[("BogieTrack", ed)], unpacked[("CccDetector", ed)]
    bv, dv = vrs(bmd), vrs(dmd)
    make = slave2 if ed == 2 else slave3
    b, d = make(bmd, bdir, "bogie"), make(dmd, ddir, "detector")
    real = (lambda s, r: s.getReal(r)) if ed == 2 else (lambda s, r: s.getFloat64(r))
    setreal = (lambda s, r, x: s.setReal(r, x)) if ed == 2 else (lambda s, r, x: s.setFloat64(r, x))
    integer = (lambda s, r: s.getInteger(r)) if ed == 2 else (lambda s, r: s.getInt32(r))
    for s in (b, d):
        if ed == 2:
            s.setupExperiment(startTime=0)
            s.enterInitializationMode()
        else:
            s.enterInitializationMode(startTime=0)
    v = kmh / 3.6
    setreal(b, [bv["V"]], [v])
    setreal(b, [bv["damper2_failure"]], [degree])
    for s in (b, d):
        s.exitInitializationMode()
    acc, din = [bv["a_b1"], bv["a_b2"]], [dv["a1"], dv["a2"], dv["V"]]
    cccs, alarm, windows = [], None, 0
    for i in range(int(seconds * FS)):
        t = i * H
        a1, a2 = real(b, acc)
        setreal(d, din, [a1, a2, v])
        b.doStep(t, H)
        r = d.doStep(t, H)
        if ed == 3:
            event, terminate, early, last = r
            assert not event and not terminate and not early and last == t + H
        n, = integer(d, [dv["windows"]])
        if n != windows:
            windows = n
            cccs.append(real(d, [dv["ccc"]])[0])
        fault, = d.getBoolean([dv["fault"]])
        if fault and alarm is None:
            alarm = t + H
    verdict = (d.getBoolean([dv["fault"]])[0], integer(d, [dv["suspect_axle"]])[0],
               real(d, [dv["degree2"], dv["score2"]]))
    for s in (b, d):
        s.terminate()
        s.freeInstance()
    return np.array(cccs), alarm, verdict


@pytest.mark.parametrize("kmh,degree", [(100, 0.0), (137, 0.7)])
def test_the_coupled_fmi3_pair_gives_the_fmi2_pairs_ccc_verdict_and_alarm_exactly(unpacked, kmh, degree):
    c2, alarm2, verdict2 = run_pair(unpacked, 2, kmh, degree)
    c3, alarm3, verdict3 = run_pair(unpacked, 3, kmh, degree)
    assert len(c2) > 20 and np.array_equal(c2, c3)
    assert alarm3 == alarm2 and verdict3 == verdict2
    # The runs are what they are said to be: a quiet healthy bogie, an alarm on axle 2.
    if degree:
        assert alarm3 is not None and verdict3[:2] == (True, 2)
    else:
        assert alarm3 is None and not verdict3[0]


def test_fmi3_reads_time_and_refuses_to_set_it(unpacked):
    md, d = unpacked[("BogieTrack", 3)]
    v = vrs(md)
    s = slave3(md, d)
    s.enterInitializationMode(startTime=2.5)
    s.exitInitializationMode()
    assert s.getFloat64([v["time"]]) == [2.5]
    s.doStep(2.5, 0.125)
    assert s.getFloat64([v["time"], v["x"]])[0] == 2.625
    with pytest.raises(Exception):
        s.setFloat64([v["time"]], [0.0])
    assert "\"time\", the independent variable" in s.log.text()
    # nValues must be the number of values the value references hold.
    vr = (ctypes.c_uint32 * 1)(v["a_b1"])
    out = (ctypes.c_double * 2)()
    status = s.dll.fmi3GetFloat64(s.component, vr, 1, out, 2)
    assert status == 3 and "nValues = 2" in s.log.text()
    # Types FMI 3.0 adds have no variables here: refused by value reference.
    assert s.dll.fmi3GetInt64(s.component, vr, 1, (ctypes.c_int64 * 1)(), 1) == 3
    assert "has no Int64 variables; value reference" in s.log.text() and "\"a_b1\", a Float64 variable" in s.log.text()
    s.terminate()
    s.freeInstance()


def test_fmi3_instantiation_refuses_a_wrong_token_and_event_mode(unpacked):
    md, d = unpacked[("BogieTrack", 3)]
    log = Log3()
    s = FMU3Slave(guid="{not-this-one}", unzipDirectory=d, modelIdentifier="BogieTrack", instanceName="x")
    with pytest.raises(Exception):
        s.instantiate(logMessage=log)
    assert "instantiationToken mismatch" in log.text()
    log = Log3()
    with pytest.raises(Exception):
        slave3(md, d, log=log, eventModeUsed=True)
    assert "has no event mode" in log.text()
    # Calls out of order are refused with FMI 3.0's names for calls and states.
    s = slave3(md, d)
    assert s.dll.fmi3DoStep(s.component, ctypes.c_double(0.0), ctypes.c_double(H), ctypes.c_bool(True),
                            ctypes.byref(ctypes.c_bool()), ctypes.byref(ctypes.c_bool()),
                            ctypes.byref(ctypes.c_bool()), ctypes.byref(ctypes.c_double())) == 3
    assert "fmi3DoStep is not allowed in state Instantiated (allowed in: StepMode)" in s.log.text()
    s.freeInstance()


def test_a_state_of_one_edition_is_refused_by_the_other_by_name(unpacked):
    (md2, d2), (md3, d3) = unpacked[("BogieTrack", 2)], unpacked[("BogieTrack", 3)]
    s3 = slave3(md3, d3)
    s3.enterInitializationMode(startTime=0)
    s3.exitInitializationMode()
    s3.doStep(0, 0.25)
    bytes3 = s3.serializeFMUState(s3.getFMUState())
    # FMI 3.0 loads its own state back: the same outputs after the same step.
    after = s3.getFloat64([vrs(md3)["a_b1"]])
    s3.doStep(0.25, 0.25)
    s3.setFMUState(s3.deserializeFMUState(bytes3))
    assert s3.getFloat64([vrs(md3)["a_b1"]]) == after
    s2 = slave2(md2, d2)
    s2.setupExperiment(startTime=0)
    s2.enterInitializationMode()
    s2.exitInitializationMode()
    bytes2 = s2.serializeFMUstate(s2.getFMUstate())
    with pytest.raises(Exception):
        s2.deSerializeFMUstate(bytes3)
    assert "serialised by the FMI 3.0 edition of this FMU; the FMI 2.0 edition cannot load it" in s2.rec.text()
    with pytest.raises(Exception):
        s3.deserializeFMUState(bytes2)
    assert "serialised by the FMI 2.0 edition of this FMU; the FMI 3.0 edition cannot load it" in s3.log.text()
    for s in (s2, s3):
        s.terminate()
        s.freeInstance()


def test_the_aarch64_linux_binaries_give_the_x86_64_bits_under_qemu(tmp_path):
    """tests/fmi3-harness/harness.c, a minimal FMI 3.0 master in C, built for the host
    and for aarch64 (run under qemu-user): BogieTrack into CccDetector, a failing damper
    on axle 2. Every acceleration and every window's CCC, degree and verdict is printed
    as a hexadecimal float: the two outputs are equal only if every bit is."""
    tools = {t: shutil.which(t) for t in ("gcc", "aarch64-linux-gnu-gcc", "qemu-aarch64")}
    missing = [t for t, p in tools.items() if not p]
    assert not missing, f"{missing} missing: apt-get install gcc gcc-aarch64-linux-gnu qemu-user (tools/setup.sh does)"
    sysroot = "/usr/aarch64-linux-gnu"
    assert os.path.isdir(sysroot), "the aarch64 sysroot is missing: apt-get install libc6-dev-arm64-cross"
    src = ROOT / "tests" / "fmi3-harness" / "harness.c"
    host, arm = tmp_path / "harness-x86_64", tmp_path / "harness-aarch64"
    for cc, exe in ((tools["gcc"], host), (tools["aarch64-linux-gnu-gcc"], arm)):
        subprocess.run([cc, "-O1", "-o", exe, src, "-ldl"], check=True, capture_output=True)
    args, dirs = [], {}
    for name in ("BogieTrack", "CccDetector"):
        d = tmp_path / name
        with zipfile.ZipFile(fmu3(name)) as z:
            z.extractall(d)
        dirs[name] = d
    md_b, md_d = (read_model_description(fmu3(n)) for n in ("BogieTrack", "CccDetector"))
    vb, vd = vrs(md_b), vrs(md_d)
    refs = [vb[k] for k in ("V", "damper2_failure", "a_b1", "a_b2")] + [
        vd[k] for k in ("a1", "a2", "V", "ccc", "windows", "fault", "suspect_axle", "degree2")]

    def run(exe, plat, prefix=()):
        so = lambda n: str(dirs[n] / "binaries" / plat / f"{n}.so")
        res = lambda n: str(dirs[n] / "resources") + "/"
        cmd = [*prefix, str(exe), so("BogieTrack"), res("BogieTrack"), md_b.instantiationToken,
               so("CccDetector"), res("CccDetector"), md_d.instantiationToken, "12", "137", "0.7", *map(str, refs)]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, f"{plat}: {r.stderr[-2000:]}"
        return r.stdout

    x86 = run(host, "x86_64-linux")
    aarch64 = run(arm, "aarch64-linux", ("qemu-aarch64", "-L", sysroot))
    windows = [l for l in x86.splitlines() if l.startswith("window")]
    assert len(x86.splitlines()) == 12 * 2048 + len(windows) and len(windows) >= 7
    assert windows[-1].endswith("fault 1 axle 2"), windows[-1]  # the run is the failure it is said to be
    assert aarch64 == x86


def early_return_run(unpacked, h, seconds, probe=None):
    """BogieTrack → CccDetector (FMI 3.0, the detector with earlyReturnAllowed) at
    communication steps of `h`; a failing damper on axle 2. When the detector returns
    early at t_e the master steps BogieTrack to t_e too and goes on to the step's end.
    Returns the first early return (t, h, t_e) and whether fault was true after it.
    With `probe` = (t, h): at that step, the detector's state before it is handed to
    probe_fn instead."""
    (bmd, bdir), (dmd, ddir) = unpacked[("BogieTrack", 3)], unpacked[("CccDetector", 3)]
    bv, dv = vrs(bmd), vrs(dmd)
    b = slave3(bmd, bdir, "bogie")
    d = slave3(dmd, ddir, "detector", earlyReturnAllowed=True)
    for s in (b, d):
        s.enterInitializationMode(startTime=0)
    v = 137 / 3.6
    b.setFloat64([bv["V"], bv["damper2_failure"]], [v, 0.7])
    for s in (b, d):
        s.exitInitializationMode()
    t, k, first, probed = 0.0, 0, None, None
    while t < seconds - 1e-9:
        end = (k + 1) * h
        a1, a2 = b.getFloat64([bv["a_b1"], bv["a_b2"]])
        d.setFloat64([dv["a1"], dv["a2"], dv["V"]], [a1, a2, v])
        if probe is not None and first is None and abs(t - probe[0]) < 1e-12:
            probed = probe[1](d, dv, t, end - t)
        while t < end - 1e-12:
            _, _, early, last = d.doStep(t, end - t)
            if not early:
                assert last == end
            elif first is None:
                first = (t, end - t, last, d.getBoolean([dv["fault"]])[0])
            if last > t:
                b.doStep(t, last - t)
            t = last
            if not early:
                break
        k += 1
        if first is not None and probe is None:
            break
    for s in (b, d):
        s.terminate()
        s.freeInstance()
    return first, probed


@pytest.mark.parametrize("h", [1 / 2048, 1e-3, 0.1])
def test_with_early_return_the_alarm_is_stamped_at_its_grid_time(unpacked, h):
    first, _ = early_return_run(unpacked, h, 20.0)
    assert first is not None, "no early return: the alarm did not rise"
    t, step, te, fault = first
    assert fault, "the early return is the alarm's"
    assert t <= te < t + step
    n = te * FS
    assert abs(n - round(n)) < 1e-9, f"t_e = {te} s is not a time of the 2048 Hz grid"

    def probe(d, dv, t0, step):
        # From the state before the step: up to t_e the window that raises the alarm is
        # not complete (no fault); its last sample, at t_e, raises it.
        state = d.getFMUState()
        if te > t0:
            _, _, early, last = d.doStep(t0, te - t0)
            assert not early and last == te
            before = d.getBoolean([dv["fault"]])[0]
        else:
            before = None
        _, _, early, last = d.doStep(te, t0 + step - te)
        after = (early, last, d.getBoolean([dv["fault"]])[0])
        d.setFMUState(state)
        d.freeFMUState(state)
        return before, after

    _, (before, after) = early_return_run(unpacked, h, 20.0, probe=(t, probe))
    assert before in (False, None) and after == (True, te, True)
    # The detector's alarm time at these steps is its grid time whatever the step: at
    # the grid's own step the early return is at the step's start (its only sample).
    if h == 1 / 2048:
        assert te == t


def test_our_master_runs_the_fmi3_editions_as_the_fmi2_ones_and_stamps_the_alarm_exactly(tmp_path):
    """`bogie simulate` on the FMI 3.0 FMUs: the same results.csv as on the FMI 2.0
    ones, byte for byte; the alarm reported at the detector's early return, the grid
    sample the FMI 2.0 run shows one communication step later."""
    from test_master import bogie

    out2, out3 = tmp_path / "fmi2", tmp_path / "fmi3"
    args = ["simulate", "--failure", "2:0.7@8", "--duration", "14"]
    r2 = bogie(*args, "--fmu-dir", FMU_DIR, "--out", out2)
    r3 = bogie(*args, "--fmu-dir", FMU_DIR / "fmi3", "--out", out3)
    assert (out2 / "results.csv").read_bytes() == (out3 / "results.csv").read_bytes()
    alarm2 = float(re.search(r"alarm\s+: at t = ([0-9.]+) s\n", r2.stdout).group(1))
    alarm3 = float(re.search(r"alarm\s+: at t = ([0-9.]+) s \(the detector's grid time", r3.stdout).group(1))
    assert alarm3 * FS == round(alarm3 * FS) and alarm2 == pytest.approx(alarm3 + H, abs=1e-9)
    verdict = lambda r: re.search(r"verdict\s+: (.*)\n", r.stdout).group(1)
    assert verdict(r2) == verdict(r3) == "DAMPER FAILURE, axle 2"


def test_bogie_run_on_an_fmi3_fmu_gives_fmpys_rows(tmp_path):
    from test_master import bogie

    out = tmp_path / "run.csv"
    bogie("run", fmu3("BogieTrack"), "--duration", "0.5", "--step", H, "--set", "V=30", "--out", out)
    rows = np.genfromtxt(out, delimiter=",", names=True)
    ref = simulate_fmu(fmu3("BogieTrack"), stop_time=0.5, output_interval=H, start_values={"V": 30.0},
                       output=["a_b1", "a_b2", "z_b", "x"])
    assert len(rows) == len(ref) == 1025
    for n in ("time", "a_b1", "a_b2", "z_b", "x"):
        assert np.array_equal(rows[n], ref[n]), n


def test_the_detectors_fmi3_arrays_are_the_correlation_curve_its_lags_and_the_features(unpacked):
    """ccc_curve over ccc_lags (0.5 … 1.5 of τ): its value at 1 is ccc to the bit, its
    maximum at tau_peak's relative lag (within a grid step), features[0] = ccc; the
    curve is part of the saved state; arrays are outputs (never set) and count their
    length in nValues."""
    (bmd, bdir), (dmd, ddir) = unpacked[("BogieTrack", 3)], unpacked[("CccDetector", 3)]
    bv, dv = vrs(bmd), vrs(dmd)
    b, d = slave3(bmd, bdir, "bogie"), slave3(dmd, ddir, "detector")
    for s in (b, d):
        s.enterInitializationMode(startTime=0)
    v = 118 / 3.6
    b.setFloat64([bv["V"], bv["damper1_failure"]], [v, 0.5])
    for s in (b, d):
        s.exitInitializationMode()
    lags = d.getFloat64([dv["ccc_lags"]], nValues=65)
    assert lags == [0.5 + k / 64 for k in range(65)] and lags[32] == 1.0
    assert all(np.isnan(d.getFloat64([dv["ccc_curve"]], nValues=65)))  # no window yet
    windows, checked, state, saved = 0, 0, None, None
    for i in range(int(16 * FS)):
        t = i * H
        a1, a2 = b.getFloat64([bv["a_b1"], bv["a_b2"]])
        d.setFloat64([dv["a1"], dv["a2"], dv["V"]], [a1, a2, v])
        b.doStep(t, H)
        d.doStep(t, H)
        n, = d.getInt32([dv["windows"]])
        if n == windows:
            continue
        windows = n
        curve = np.array(d.getFloat64([dv["ccc_curve"]], nValues=65))
        ccc, tau, tau_peak = d.getFloat64([dv["ccc"], dv["tau"], dv["tau_peak"]])
        features = d.getFloat64([dv["features"]], nValues=7)
        assert curve[32] == ccc and features[0] == ccc
        r_peak = tau_peak / tau
        if 0.5 + 2 / 64 < r_peak < 1.5 - 2 / 64:
            assert abs(lags[int(np.argmax(curve))] - r_peak) <= 1 / 64 + 1e-9, (lags[int(np.argmax(curve))], r_peak)
            checked += 1
        # Scalars and arrays in one call: nValues counts the arrays' lengths.
        mixed = d.getFloat64([dv["ccc"], dv["ccc_curve"], dv["tau"]], nValues=67)
        assert mixed[0] == ccc and mixed[1:66] == list(curve) and mixed[66] == tau
        if windows == 3:
            state, saved = d.getFMUState(), curve
    assert checked >= 5, f"only {checked} windows had their peak inside the curve"
    assert not np.array_equal(saved, curve)  # the curve moves from window to window
    d.setFMUState(state)
    assert np.array_equal(d.getFloat64([dv["ccc_curve"]], nValues=65), saved)
    bytes3 = d.serializeFMUState(state)
    d.setFMUState(d.deserializeFMUState(bytes3))
    assert np.array_equal(d.getFloat64([dv["ccc_curve"]], nValues=65), saved)
    with pytest.raises(Exception):
        d.getFloat64([dv["ccc_curve"]])  # nValues 1 for 65 values
    assert "nValues = 1, but the 1 value references hold 65 values" in d.log.text()
    with pytest.raises(Exception):
        d.setFloat64([dv["features"]], [0.0] * 7)
    assert '"features" is an output array: it cannot be set' in d.log.text()
    for s in (b, d):
        s.terminate()
        s.freeInstance()
