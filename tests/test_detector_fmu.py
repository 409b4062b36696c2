"""CccDetector.fmu through fmpy: the model-description contract, the CCC against an
independent numpy computation of its definition (docs/detector.md, "The CCC at the
wheelbase lag"; filter off: 1e-6; filter on: against scipy's Butterworth, 0.01), bad
input, sampling and step-size changes, FMU state round trips (states of CccDetector 2.x
refused), the in-service variables of 3.0.0 and their bad values."""

import zlib
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from scipy import signal

from conftest import Recorder, fmu_path, initialize, slave, vrs

FS = 2048.0
H = 1 / FS
V137 = 137 / 3.6


def test_validate_fmu_reports_nothing(det_fmu):
    assert validate_fmu(det_fmu) == []


def test_model_description_contract(det_md):
    v = {x.name: x for x in det_md.modelVariables}
    for p in ["wheelbase", "window", "update_interval", "lambda_min", "lambda_max", "filter", "threshold",
              "alarm_windows", "v_min"]:
        assert v[p].causality == "parameter", p
    for i in ["a1", "a2", "V"]:
        assert v[i].causality == "input", i
    for o in ["ccc", "tau", "ccc_peak", "tau_peak", "rms1", "rms2", "valid", "fault", "suspect_axle", "windows"]:
        assert v[o].causality == "output", o
    assert float(v["wheelbase"].start) == 2.5
    assert float(v["lambda_min"].start) == 3 and float(v["lambda_max"].start) == 120
    assert v["filter"].type == "Boolean" and v["valid"].type == "Boolean" and v["fault"].type == "Boolean"
    assert v["suspect_axle"].type == "Integer" and v["windows"].type == "Integer"
    de = det_md.defaultExperiment
    assert (float(de.startTime), float(de.stopTime), float(de.stepSize)) == (0, 20, 1 / 2048)
    cs = det_md.coSimulation
    assert cs.modelIdentifier == "CccDetector" and det_md.modelExchange is None
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert det_md.guid != read_model_description(fmu_path("BogieTrack")).guid


def signals(n, lead, seed=1):
    """a2 a resonant random process, a1 the same process `lead` samples earlier plus noise."""
    rng = np.random.default_rng(seed)
    e = rng.standard_normal(n + lead)
    base = signal.lfilter([1.0], [1.0, -1.97, 0.9704], e)
    a1 = base[lead:] + 0.3 * rng.standard_normal(n) + 0.1
    a2 = 0.8 * base[:n] + 0.2 * rng.standard_normal(n) - 0.05
    return a1, a2


def pearson(x, y):
    x = x - x.mean()
    y = y - y.mean()
    return float(np.dot(x, y) / np.sqrt(np.dot(x, x) * np.dot(y, y)))


def ccc_spec(a1, a2, end, n, lag):
    """The CCC of docs/detector.md, "The CCC at the wheelbase lag", at the fractional lag `lag`
    (samples) for the window ending at `end`:
    C(τ) over a2[end-n+1 .. end] and a1 delayed by lag, linear between integer lags."""
    k0 = int(np.floor(lag))
    f = lag - k0
    c = [pearson(a1[end - n + 1 - k:end + 1 - k], a2[end - n + 1:end + 1]) for k in (k0, k0 + 1)]
    return (1 - f) * c[0] + f * c[1]


def run_detector(md, unzipdir, a1, a2, v, start=None, rec=None):
    """Feeds the samples one per step; returns [(sample index, outputs)] per evaluation."""
    s = slave(md, unzipdir, recorder=rec)
    ids = vrs(md)
    s.setupExperiment(startTime=0)
    s.enterInitializationMode()
    for name, val in (start or {}).items():
        if isinstance(val, bool):
            s.setBoolean([ids[name]], [val])
        elif isinstance(val, int):
            s.setInteger([ids[name]], [val])
        else:
            s.setReal([ids[name]], [val])
    s.exitInitializationMode()
    vin = [ids["a1"], ids["a2"], ids["V"]]
    vout = [ids[n] for n in ["ccc", "tau", "ccc_peak", "tau_peak", "rms1", "rms2"]]
    last = 0
    out = []
    for i in range(len(a1)):
        s.setReal(vin, [a1[i], a2[i], v])
        s.doStep(i * H, H)
        w = s.getInteger([ids["windows"]])[0]
        if w != last:
            last = w
            out.append((i, dict(zip(["ccc", "tau", "ccc_peak", "tau_peak", "rms1", "rms2"], s.getReal(vout)))))
    s.terminate()
    s.freeInstance()
    return out


def test_ccc_equals_numpy_spec_filter_off(det_md, det_dir):
    window = 2.0
    n = int(window * FS)
    lag = 2.5 / V137 * FS
    a1, a2 = signals(int(4 * FS), int(round(lag)) + 3)
    res = run_detector(det_md, det_dir, a1, a2, V137, {"filter": False, "window": window, "update_interval": 0.25})
    assert len(res) >= 6
    worst = 0.0
    for end, o in res:
        want = ccc_spec(a1, a2, end, n, lag)
        worst = max(worst, abs(o["ccc"] - want))
        assert o["tau"] == pytest.approx(-2.5 / V137, rel=1e-12)
        assert o["rms2"] == pytest.approx(np.sqrt(np.mean(a2[end - n + 1:end + 1] ** 2)), rel=1e-9)
        # The peak is at least the best integer lag of the search range 0.5..1.5 lag.
        ks = range(int(np.floor(0.5 * lag)), int(np.ceil(1.5 * lag)) + 1)
        best = max(pearson(a1[end - n + 1 - k:end + 1 - k], a2[end - n + 1:end + 1]) for k in ks)
        assert best - 1e-9 <= o["ccc_peak"] <= best + 1e-3
    print(f"filter off: max |CCC(FMU) - CCC(numpy)| = {worst:.2e} over {len(res)} windows")
    assert worst < 1e-6


@pytest.mark.parametrize("sum_rate", [128.0, 0.0])
def test_ccc_with_filter_matches_scipy_butterworth(det_md, det_dir, sum_rate):
    """Against the full-rate CCC of the scipy-filtered signals: with the products every
    16 samples (sum_rate 128 Hz, the default) and at every sample (sum_rate 0)."""
    window, order = 2.0, 4
    n = int(window * FS)
    lag = 2.5 / V137 * FS
    a1, a2 = signals(int(5 * FS), int(round(lag)) + 3, seed=2)
    # Out-of-band content the filter must remove: a 60 Hz line, different phases.
    t = np.arange(len(a1)) / FS
    a1 = a1 / a1.std() + 1.0 * np.sin(2 * np.pi * 60 * t)
    a2 = a2 / a2.std() + 1.0 * np.cos(2 * np.pi * 60 * t)
    lo, hi = V137 / 120, V137 / 3
    sos = signal.butter(order, [lo, hi], btype="band", fs=FS, output="sos")
    f1, f2 = signal.sosfilt(sos, a1), signal.sosfilt(sos, a2)
    res = run_detector(det_md, det_dir, a1, a2, V137,
                       {"filter": True, "filter_order": order, "wheel_diameter": 0.0, "window": window, "update_interval": 0.5,
                        "sum_rate": sum_rate})
    assert len(res) >= 4
    worst = max(abs(o["ccc"] - ccc_spec(f1, f2, end, n, lag)) for end, o in res)
    raw = max(abs(o["ccc"] - ccc_spec(a1, a2, end, n, lag)) for end, o in res)
    print(f"filter on, sum_rate {sum_rate} Hz: max |CCC(FMU) - CCC(scipy sosfilt)| = {worst:.2e}; against unfiltered {raw:.2e}")
    assert worst < 0.01
    assert all(abs(o["ccc"]) <= 1 and abs(o["ccc_peak"]) <= 1 for _, o in res)
    assert raw > 0.01  # the filter does something


def test_nan_speed_is_refused_with_a_message_and_nan_acceleration_is_taken(det_md, det_dir):
    """A NaN speed is a caller's error (fmi2Error, the message, the instance usable); a
    NaN acceleration is a failing sensor's sample (docs/detector.md, "Sensor faults"):
    fmi2OK, and the instance steps on (tests/test_in_service.py: the sensor is named)."""
    s = initialize(slave(det_md, det_dir))
    ids = vrs(det_md)
    with pytest.raises(Exception):
        s.setReal([ids["V"]], [float("nan")])
    assert "\"V\" = NaN is not a finite number" in s.recorder.text()
    s.doStep(0.0, H)  # the instance is still usable
    for name in ("a1", "a2"):
        s.setReal([ids[name]], [float("nan")])
    s.doStep(H, H)
    assert all(np.isfinite(s.getReal([ids["ccc"], ids["rms1"], ids["rms2"]])))
    s.freeInstance()


def test_negative_speed_is_refused_and_zero_speed_is_invalid(det_md, det_dir):
    s = initialize(slave(det_md, det_dir))
    ids = vrs(det_md)
    with pytest.raises(Exception):
        s.setReal([ids["V"]], [-1.0])
    assert "\"V\" = -1 m/s is below its minimum 0" in s.recorder.text()
    a1, a2 = signals(int(10 * FS), 100)
    s.setReal([ids["V"]], [0.0])
    for i in range(len(a1)):
        s.setReal([ids["a1"], ids["a2"]], [a1[i], a2[i]])
        s.doStep(i * H, H)
    assert s.getBoolean([ids["valid"]]) == [False]
    assert s.getInteger([ids["windows"]]) == [0]
    assert all(np.isfinite(s.getReal([ids["ccc"], ids["tau"], ids["rms1"]])))
    s.freeInstance()


@pytest.mark.parametrize("start, words", [
    ({"lambda_min": 120.0, "lambda_max": 3.0}, "lambda_min"),
    ({"lambda_min": 10.0, "lambda_max": 10.0}, "lambda_min"),
    ({"window": 0.2}, "window"),
    ({"v_min": 1.0, "window": 3.0}, "window"),
    ({"sum_rate": 5.0}, "sum_rate"),
    # The in-service parameters (CccDetector 3.0.0).
    ({"v_max": 15.0}, "initialisation failed: v_max = 15 m/s must be positive and above v_min = 15 m/s"),
    ({"v_max": 10.0}, "initialisation failed: v_max = 10 m/s must be positive and above v_min = 15 m/s"),
    ({"v_min": 25.0, "v_max": 20.0}, "initialisation failed: v_max = 20 m/s must be positive and above v_min = 25 m/s"),
    ({"max_speed_change": 0.0}, "initialisation failed: max_speed_change = 0 must be positive"),
])
def test_bad_parameters_fail_initialisation_with_a_message(det_md, det_dir, start, words):
    rec = Recorder()
    s = slave(det_md, det_dir, recorder=rec)
    ids = vrs(det_md)
    s.setupExperiment(startTime=0)
    s.enterInitializationMode()
    for k, v in start.items():
        s.setReal([ids[k]], [v])
    with pytest.raises(Exception):
        s.exitInitializationMode()
    text = rec.text()
    print(text)
    assert words in text and "fmi2ExitInitializationMode" in text


def test_negative_or_nan_sum_rate_is_refused(det_md, det_dir):
    s = slave(det_md, det_dir)
    ids = vrs(det_md)
    s.setupExperiment(startTime=0)
    s.enterInitializationMode()
    for bad in (-1.0, float("nan")):
        with pytest.raises(Exception):
            s.setReal([ids["sum_rate"]], [bad])
    assert "sum_rate" in s.recorder.text()
    s.exitInitializationMode()  # the refused values changed nothing
    s.freeInstance()


def test_grid_rate_is_known_at_init_and_a_step_change_restarts_nothing(det_md, det_dir):
    rec = Recorder()
    s = initialize(slave(det_md, det_dir, recorder=rec, logging_on=True))
    ids = vrs(det_md)
    assert s.getReal([ids["sample_rate"]]) == [FS]  # grid_rate, before any step
    t = 0.0
    for _ in range(10):
        s.doStep(t, H)
        t += H
    assert "grid of 2048 Hz" in rec.text()
    n_warn = sum(1 for st, _, _ in rec.messages if st == 1)
    s.doStep(t, 1e-3)
    s.doStep(t + 1e-3, 0.0)
    assert s.getReal([ids["sample_rate"]]) == [FS]
    assert sum(1 for st, _, _ in rec.messages if st == 1) == n_warn
    s.freeInstance()


def test_grid_rate_zero_takes_the_first_step(det_md, det_dir):
    rec = Recorder()
    s = slave(det_md, det_dir, recorder=rec, logging_on=True)
    ids = vrs(det_md)
    s.setupExperiment(startTime=0)
    s.enterInitializationMode()
    s.setReal([ids["grid_rate"]], [0.0])
    s.exitInitializationMode()
    assert s.getReal([ids["sample_rate"]]) == [0.0]
    s.doStep(0.0, 1e-3)
    assert s.getReal([ids["sample_rate"]]) == [1000.0]
    assert "1/h of the first step" in rec.text()
    s.freeInstance()


def state_slave(md, unzipdir, name, window, learn_time=0.0):
    """A detector in step mode with `window` s, update_interval = 0.25 s, `learn_time` s."""
    ids = vrs(md)
    s = slave(md, unzipdir, name)
    s.setupExperiment(startTime=0)
    s.enterInitializationMode()
    s.setReal([ids["window"]], [window])
    s.setReal([ids["update_interval"]], [0.25])
    if learn_time:
        s.setReal([ids["learn_time"]], [learn_time])
    s.exitInitializationMode()
    return s


def state_steps(md, s, a1, a2, i0, i1):
    """Steps i0..i1 of a1, a2 at 137 km/h; per step the outputs a saved state decides."""
    ids = vrs(md)
    vout = [ids[n] for n in ["ccc", "tau", "ccc_peak", "tau_peak", "rms1", "rms2", "score1", "score2"]]
    out = []
    for i in range(i0, i1):
        s.setReal([ids["a1"], ids["a2"], ids["V"]], [a1[i], a2[i], V137])
        s.doStep(i * H, H)
        out.append(s.getReal(vout) + s.getInteger([ids["windows"]]) + s.getBoolean([ids["learning"], ids["valid"]]))
    return np.array(out, dtype=float)


def test_fmu_state_get_set_and_serialize_continue_bit_for_bit(det_md, det_dir):
    a1, a2 = signals(int(6 * FS), 140, seed=4)

    def setup(name):
        return state_slave(det_md, det_dir, name, 2.0)

    def steps(s, i0, i1):
        return state_steps(det_md, s, a1, a2, i0, i1)

    s = setup("a")
    half = int(3 * FS)
    steps(s, 0, half)
    state = s.getFMUstate()
    blob = s.serializeFMUstate(state)
    ref = steps(s, half, len(a1))
    assert ref[-1, -1] == 1  # valid windows happened after the snapshot
    s.setFMUstate(state)
    again = steps(s, half, len(a1))
    assert np.array_equal(ref.view(np.uint64), again.view(np.uint64))
    other = setup("b")
    st2 = other.deSerializeFMUstate(blob)
    other.setFMUstate(st2)
    third = steps(other, half, len(a1))
    assert np.array_equal(ref.view(np.uint64), third.view(np.uint64))
    s.freeFMUstate(state)
    other.freeFMUstate(st2)
    s.freeInstance()
    other.freeInstance()


@pytest.mark.parametrize("layout", (3, 4))
def test_a_state_of_an_earlier_layout_still_loads_and_continues_bit_for_bit(det_md, det_dir, layout):
    """tests/data/detector-state-layout{3,4}.bin: fmi2SerializeFMUstate 3 s into the run
    of test_fmu_state_get_set_and_serialize_continue_bit_for_bit (window = 2 s, 140 km/h,
    seed 4), by CccDetector 3.1.0 (model layout 3, before the correlation curve of layout
    4) and by the binary before layout 5 (the gain check's baselines without their
    correlation features). Today's binary loads each (the same GUID: the FMI 2.0
    interface is the same) and continues with the outputs of a run that never stopped,
    bit for bit (what the old layout lacks stays unknown until it is made anew); saved
    again, the state is layout 5."""
    old = (Path(__file__).parent / "data" / f"detector-state-layout{layout}.bin").read_bytes()
    assert old[8:12] == bytes([1, layout, 0, 0]) and det_md.guid.encode() in old, f"the fixture is a layout-{layout} state"
    a1, a2 = signals(int(6 * FS), 140, seed=4)
    half = int(3 * FS)
    ref_run = state_slave(det_md, det_dir, "ref", 2.0)
    state_steps(det_md, ref_run, a1, a2, 0, half)
    ref = state_steps(det_md, ref_run, a1, a2, half, len(a1))
    assert ref[-1, -1] == 1  # valid windows after the snapshot
    s = state_slave(det_md, det_dir, f"layout{layout}", 2.0)
    s.setFMUstate(s.deSerializeFMUstate(old))
    assert bytes(s.serializeFMUstate(s.getFMUstate()))[8:12] == bytes([1, 5, 0, 0])
    again = state_steps(det_md, s, a1, a2, half, len(a1))
    assert np.array_equal(ref.view(np.uint64), again.view(np.uint64))
    for x in (ref_run, s):
        x.freeInstance()


# The interface of CccDetector 2.x, whose states tests/data/detector-state-layout0*.bin are.
GUID_2 = "{3c5d0f7e-2a41-4f7b-9d1e-6b8a0c2e5f13}"


def sealed(blob, layout):
    """`blob` (a serialised state) with the model's layout byte set to `layout` and the
    checksum made right again."""
    b = bytearray(blob)
    b[9] = layout
    b[-4:] = zlib.crc32(bytes(b[:-4])).to_bytes(4, "little")
    return bytes(b)


@pytest.mark.parametrize(
    "fixture", ["detector-state-layout0.bin", "detector-state-layout0-learning.bin", "detector-state-layout0-learned.bin"]
)
def test_a_state_of_cccdetector_2_is_refused_with_a_message(det_md, det_dir, fixture):
    """tests/data/detector-state-layout0*.bin: fmi2SerializeFMUstate of CccDetector 2.x
    (from 870eb78: model layout 0, window = 1 s, update_interval = 0.25 s; without
    learning, halfway through a learning phase, after it). CccDetector 3.0.0 windows on
    travelled distance (state layout 2) under a new GUID: such a state cannot continue
    in it, so it is refused, with a message naming both interfaces, and the instance
    is left as it was (it steps on and evaluates windows). Until 3.0.0 these states
    loaded and continued bit for bit; the files are kept unchanged as what users of 2.x
    may still hold."""
    ids = vrs(det_md)
    old = (Path(__file__).parent / "data" / fixture).read_bytes()
    assert old[8:12] == bytes([1, 0, 0, 0]) and GUID_2.encode() in old, "the fixture is a state of CccDetector 2.x"
    assert det_md.guid != GUID_2
    s = state_slave(det_md, det_dir, "loaded", 1.0)
    with pytest.raises(Exception):
        s.deSerializeFMUstate(old)
    said = s.recorder.text()
    assert f"fmi2DeSerializeFMUstate: rejected: state belongs to GUID {GUID_2}, this FMU is {det_md.guid}" in said, said
    a1, a2 = signals(int(3 * FS), 140, seed=7)
    out = state_steps(det_md, s, a1, a2, 0, len(a1))
    assert out[-1, -3] > 0 and out[-1, -1] == 1, "the instance refused the state and runs on"
    s.freeInstance()


def test_todays_state_is_layout_5_and_other_layouts_are_refused_by_name(det_md, det_dir):
    """Today's states carry model layout 5 (4 without the correlation features of the
    gain check's baselines; 3 in CccDetector 3.1.0, also without the correlation curve
    of the FMI 3.0 edition's ccc_curve; 2 until 3.0, without the severity). A state of this GUID in a layout this binary does not read (one of a
    newer binary; 3.0's layout 2; the 2.x layouts 0 and 1, hand-made under today's GUID)
    is refused naming its layout and the ones this binary reads."""
    a1, a2 = signals(int(2 * FS), 140, seed=4)
    run = state_slave(det_md, det_dir, "run", 1.0)
    state_steps(det_md, run, a1, a2, 0, len(a1))
    new = bytes(run.serializeFMUstate(run.getFMUstate()))
    assert new[8:12] == bytes([1, 5, 0, 0]), "today's states are model layout 5"
    reads = ("this binary reads layout 5 (layout 4 and the gain check's correlation features) and "
             "layout 4 (layout 3 and the latest correlation curve) and "
             "layout 3 (the window on travelled distance and the severity, field by field)")
    for layout, name in [(7, "layout 7 (of a newer binary)"),
                         (2, "layout 2 (CccDetector 3.0: without the severity estimate)"),
                         (0, "layout 0 (CccDetector 2.x: windows on the time samples)"),
                         (1, "layout 1 (CccDetector 2.x: windows on the time samples)")]:
        other = state_slave(det_md, det_dir, f"layout{layout}", 1.0)
        with pytest.raises(Exception):
            other.deSerializeFMUstate(sealed(new, layout))
        said = other.recorder.text()
        assert f"the model state of CccDetector is in {name}; {reads}" in said, said
        other.freeInstance()
    # Read as layout 3 or 4, today's bytes do not fit (the baselines' features are
    # read as what follows them): refused.
    for layout in (3, 4):
        other = state_slave(det_md, det_dir, f"as{layout}", 1.0)
        with pytest.raises(Exception):
            other.deSerializeFMUstate(sealed(new, layout))
        assert "fmi2DeSerializeFMUstate: rejected: severity mean:" in other.recorder.text(), other.recorder.text()
        other.freeInstance()
    # The same bytes with their own layout load (the refusals above are the layout's).
    other = state_slave(det_md, det_dir, "same", 1.0)
    other.setFMUstate(other.deSerializeFMUstate(sealed(new, 5)))
    assert bytes(other.serializeFMUstate(other.getFMUstate())) == new
    for s in (run, other):
        s.freeInstance()


# ---- the in-service interface (CccDetector 3.0.0) ------------------------------------------

@pytest.mark.parametrize("name, causality, variability, type_, start, lo, hi, unit", [
    ("v_max", "parameter", "fixed", "Real", 70.0, 0.0, 150.0, "m/s"),
    ("max_speed_change", "parameter", "fixed", "Real", 0.5, 0.0, None, "1"),
    ("speed_tolerance", "parameter", "fixed", "Real", 0.05, 0.0, 0.2, "1"),
    ("gain_tolerance", "parameter", "fixed", "Real", 0.1, 0.0, 0.5, "1"),
    ("sensor_fault", "output", "discrete", "Integer", None, None, None, None),
    ("speed_error", "output", "discrete", "Real", None, None, None, "1"),
])
def test_the_in_service_variables_are_declared(det_md, name, causality, variability, type_, start, lo, hi, unit):
    """v_max, max_speed_change, speed_tolerance, gain_tolerance (parameters: fixed, the
    defaults of the in-service detector: v_max 252 km/h above the reference's 205 km/h,
    a window's speed may change by half its mean, 5 % speed error, 10 % gain mismatch)
    and the outputs sensor_fault, speed_error, as the model description declares them;
    the outputs are in ModelStructure's Outputs and InitialUnknowns."""
    v = {x.name: x for x in det_md.modelVariables}[name]
    assert (v.causality, v.variability, v.type) == (causality, variability, type_)
    assert (None if v.start is None else float(v.start)) == start
    assert (None if v.min is None else float(v.min), None if v.max is None else float(v.max)) == (lo, hi)
    assert v.unit == unit
    if causality == "output":
        assert v in [u.variable for u in det_md.outputs] and v in [u.variable for u in det_md.initialUnknowns]
    assert det_md.version.startswith("3.") and det_md.guid != GUID_2


@pytest.mark.parametrize("name, causality, variability, start, lo, hi, unit", [
    ("alarm_degree", "tunable", None, 0.0, 0.0, 1.0, "1"),
    ("degree_memory", "fixed", None, 30.0, 0.0, None, "s"),
    ("trend_time", "fixed", None, 600.0, 0.0, None, "s"),
    ("degree1", None, "discrete", None, None, None, "1"),
    ("degree2", None, "discrete", None, None, None, "1"),
    ("degree1_sd", None, "discrete", None, None, None, "1"),
    ("degree2_sd", None, "discrete", None, None, None, "1"),
    ("degree_rate", None, "discrete", None, None, None, "1/h"),
])
def test_the_severity_variables_are_declared(det_md, name, causality, variability, start, lo, hi, unit):
    """Issue 27 (CccDetector 3.1.0): the parameters alarm_degree (tunable: 0 keeps the
    alarm on the scores), degree_memory, trend_time, and the Real outputs degree1,
    degree2, their sigma and degree_rate (per hour), in ModelStructure."""
    v = {x.name: x for x in det_md.modelVariables}[name]
    assert v.type == "Real" and v.unit == unit
    if causality:
        assert (v.causality, v.variability) == ("parameter", causality)
        assert (float(v.start), float(v.min), None if v.max is None else float(v.max)) == (start, lo, hi)
    else:
        assert (v.causality, v.variability) == ("output", variability)
        assert v in [u.variable for u in det_md.outputs] and v in [u.variable for u in det_md.initialUnknowns]
    assert det_md.version == "3.2.0"  # 3.1.0 added them; 3.2.0 the state layout 4


def test_the_degrees_are_undefined_until_a_window(det_md, det_dir):
    """Before any window the degrees and their sigma read -1 (not defined), the rate 0."""
    s = initialize(slave(det_md, det_dir))
    ids = vrs(det_md)
    names = ["degree1", "degree2", "degree1_sd", "degree2_sd", "degree_rate"]
    for k in range(2):
        assert s.getReal([ids[n] for n in names]) == [-1.0, -1.0, -1.0, -1.0, 0.0]
        s.doStep(k * H, H)
    s.freeInstance()


def test_the_in_service_outputs_start_at_zero(det_md, det_dir):
    """After initialisation and before any window: no sensor fault, no speed error known."""
    s = initialize(slave(det_md, det_dir))
    ids = vrs(det_md)
    assert s.getInteger([ids["sensor_fault"]]) == [0] and s.getReal([ids["speed_error"]]) == [0.0]
    s.doStep(0.0, H)
    assert s.getInteger([ids["sensor_fault"]]) == [0] and s.getReal([ids["speed_error"]]) == [0.0]
    s.freeInstance()


@pytest.mark.parametrize("name, bad, words", [
    ("speed_tolerance", -0.01, "is below its minimum 0"),
    ("speed_tolerance", 0.25, "is above its maximum 0.2"),
    ("gain_tolerance", -0.1, "is below its minimum 0"),
    ("gain_tolerance", 0.6, "is above its maximum 0.5"),
    ("max_speed_change", -0.1, "is below its minimum 0"),
    ("v_max", 151.0, "is above its maximum 150"),
    ("v_max", float("nan"), "is not a finite number"),
])
def test_out_of_range_in_service_parameters_are_refused_when_set(det_md, det_dir, name, bad, words):
    """A negative tolerance, a speed_tolerance above 0.2 (and the like, outside the
    declared range) is refused by fmi2SetReal with a message naming the parameter and
    its limit, and not applied: the instance initialises with the value it had."""
    rec = Recorder()
    s = slave(det_md, det_dir, recorder=rec)
    ids = vrs(det_md)
    s.setupExperiment(startTime=0)
    s.enterInitializationMode()
    before = s.getReal([ids[name]])
    with pytest.raises(Exception):
        s.setReal([ids[name]], [bad])
    said = rec.text()
    assert f'fmi2SetReal: "{name}" = ' in said and words in said and "value not applied" in said, said
    assert s.getReal([ids[name]]) == before
    s.exitInitializationMode()
    s.freeInstance()
