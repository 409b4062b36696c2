"""The `bogie` master: the monitoring system in our master, in a plain fmpy loop, as an
SSP package in independent masters (fmpy.ssp, OSP libcosim), any third-party FMU
(pythonfmu), and untrusted archives."""

import json
import os
import pathlib
import shutil
import subprocess
import sys
import sysconfig
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.util import read_csv

from conftest import FMU_DIR, ROOT, fmu_path

TARGET = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
BOGIE = pathlib.Path(os.environ.get("BOGIE_BIN", TARGET / "release" / "bogie"))
H = 1.0 / 2048


def bogie(*args, check=True, env=None, cwd=None):
    if not BOGIE.exists():
        pytest.fail(f"{BOGIE} missing: run `cargo build --release -p bogie`")
    r = subprocess.run([str(BOGIE), *map(str, args)], capture_output=True, text=True, env=env, cwd=cwd, timeout=600)
    if check and r.returncode != 0:
        raise AssertionError(f"bogie {' '.join(map(str, args))} failed:\n{r.stderr}")
    return r


def outputs(md):
    """The outputs our master writes to results.csv: all but Strings (CccDetector's
    learned_reference; the master's CSV holds numbers)."""
    return [v for v in md.modelVariables if v.causality == "output" and v.type != "String"]


@pytest.fixture(scope="session")
def detector_fmu(det_fmu):
    return det_fmu


@pytest.fixture(scope="session")
def ssp_file(detector_fmu):
    p = FMU_DIR / "BogieMonitoring.ssp"
    if not p.exists():
        pytest.fail(f"{p} missing: run `cargo run --release -p bogie -- pack`")
    return p


def simulate(tmp, *args):
    out = tmp / "sim"
    r = bogie("simulate", "--quiet", "--fmu-dir", FMU_DIR, "--out", out, *args)
    return read_csv(str(out / "results.csv")), out, r.stdout


@pytest.fixture(scope="module")
def failed_run(tmp_path_factory, detector_fmu):
    """Axle-2 damper fails by 70 % at t = 4 s, 137 km/h, 12 s."""
    return simulate(tmp_path_factory.mktemp("failed"), "--speed", 137, "--failure", "2:0.7@4", "--duration", 12)


@pytest.fixture(scope="module")
def healthy_run(tmp_path_factory, detector_fmu):
    return simulate(tmp_path_factory.mktemp("healthy"), "--speed", 137, "--duration", 12)


def test_results_follow_the_command_line_contract(failed_run, bogie_md, detector_fmu):
    res, out, stdout = failed_run
    dmd = read_model_description(detector_fmu)
    expected = ["time"] + ["bogie." + v.name for v in outputs(bogie_md)] + ["detector." + v.name for v in outputs(dmd)]
    assert list(res.dtype.names) == expected
    assert np.allclose(np.diff(res["time"]), H, rtol=0, atol=1e-12)
    assert res["time"][0] == 0 and abs(res["time"][-1] - 12) < 1e-9
    for f in ("accelerations.svg", "spectra.svg", "ccc.svg"):
        text = (out / f).read_text()
        assert text.lstrip().startswith("<svg") and "polyline" in text or "path" in text, f
    assert "verdict" in stdout and "alarm" in stdout and "RMS" in stdout
    assert (out / "summary.txt").read_text() == stdout


def test_failure_starts_at_its_time(failed_run, healthy_run):
    """Same track, same speed: the runs are identical until the damper fails at 4 s and
    differ after it (the failure is applied at the communication point t = 4 s)."""
    f, h = failed_run[0], healthy_run[0]
    before = f["time"] <= 4.0
    assert np.array_equal(f["bogie.a_b2"][before], h["bogie.a_b2"][before])
    after = f["time"] > 4.1
    assert np.max(np.abs(f["bogie.a_b2"][after] - h["bogie.a_b2"][after])) > 0.05
    # A failed damper raises the acceleration above its axle (docs/model.md, "Facts a correct
    # model shows"; paper Fig. 6).
    rms = lambda x: np.sqrt(np.mean(x ** 2))
    assert rms(f["bogie.a_b2"][after]) > 1.1 * rms(h["bogie.a_b2"][after])


def test_verdicts(failed_run, healthy_run):
    f, h = failed_run[0], healthy_run[0]
    assert not h["detector.fault"].any(), "false alarm on the healthy bogie"
    assert f["detector.fault"][-1] and f["detector.suspect_axle"][-1] == 2
    alarm = f["time"][np.argmax(f["detector.fault"] != 0)]
    assert alarm > 4.0, "alarm before the failure"
    assert "DAMPER FAILURE, axle 2" in failed_run[2] and "healthy" in healthy_run[2]


def fmpy_loop(bogie_fmu, detector_fmu, stop, speed, seed=None, failure=None):
    """The monitoring system in a plain fmpy FMU2Slave loop (what a user's CI script
    does): Jacobi exchange at every step of 1/2048 s."""
    slaves, mds, dirs = [], [], []
    for path, name in ((bogie_fmu, "bogie"), (detector_fmu, "detector")):
        md = read_model_description(path)
        d = extract(path)
        s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        s.instantiate()
        slaves.append(s)
        mds.append(md)
        dirs.append(d)
    vr = [{v.name: v for v in md.modelVariables} for md in mds]
    (b, det), (vb, vd) = slaves, vr
    b.setReal([vb["V"].valueReference], [speed])
    det.setReal([vd["V"].valueReference], [speed])
    if seed is not None:
        b.setInteger([vb["track.seed"].valueReference], [seed])
    for s in slaves:
        s.setupExperiment(startTime=0.0, stopTime=stop)
        s.enterInitializationMode()
    outs = [outputs(md) for md in mds]

    def get(s, vs):
        row = []
        for v in vs:
            if v.type == "Real":
                row.append(s.getReal([v.valueReference])[0])
            elif v.type == "Boolean":
                row.append(float(s.getBoolean([v.valueReference])[0]))
            else:
                row.append(float(s.getInteger([v.valueReference])[0]))
        return row

    def exchange():
        a1, a2 = b.getReal([vb["a_b1"].valueReference, vb["a_b2"].valueReference])
        det.setReal([vd["a1"].valueReference, vd["a2"].valueReference], [a1, a2])

    exchange()
    for s in slaves:
        s.exitInitializationMode()
    n = round(stop / H)
    rows = []
    pending = failure
    for k in range(n + 1):
        t = k * H
        rows.append([t] + get(b, outs[0]) + get(det, outs[1]))
        if k == n:
            break
        if pending and t >= pending[2] - 1e-9 * H:
            b.setReal([vb[f"damper{pending[0]}_failure"].valueReference], [pending[1]])
            pending = None
        b.setReal([vb["V"].valueReference], [speed])
        det.setReal([vd["V"].valueReference], [speed])
        exchange()
        b.doStep(t, H)
        det.doStep(t, H)
    for s, d in zip(slaves, dirs):
        s.terminate()
        s.freeInstance()
        shutil.rmtree(d, ignore_errors=True)
    return np.array(rows)


@pytest.mark.parametrize("speed", [["--speed", 137], ["--speed-profile", "profile.csv"]], ids=["constant", "profile"])
def test_two_threads_give_the_same_results_bit_for_bit(tmp_path, detector_fmu, speed):
    """`--threads 2` steps the bogie on a second thread (System::run_pipelined): over
    more than four of the blocks the threads hand over, with a failure event on the
    bogie's thread, the CSV and the verdict are byte for byte the one-thread run's."""
    (tmp_path / "profile.csv").write_text("time,speed\n0,100\n5,150\n12,120\n")
    runs = []
    for threads in (1, 2):
        out = tmp_path / f"t{threads}"
        bogie("simulate", "--quiet", "--fmu-dir", FMU_DIR, "--out", out, *speed, "--failure", "1:0.6@3",
              "--duration", 12, "--threads", threads, cwd=tmp_path)
        runs.append(((out / "results.csv").read_bytes(), (out / "summary.txt").read_text()))
    (csv1, sum1), (csv2, sum2) = runs
    assert len(csv1.splitlines()) == 12 * 2048 + 2  # header, t = 0 … 12 s
    assert csv1 == csv2
    strip = lambda s: [l for l in s.splitlines() if not l.startswith(("wall", "results"))]
    assert strip(sum1) == strip(sum2)
    assert "DAMPER FAILURE, axle 1" in sum1


def test_plain_fmpy_loop_gives_the_same_values_and_verdict(tmp_path, bogie_fmu, detector_fmu):
    res, _, _ = simulate(tmp_path, "--speed", 120, "--failure", "1:0.8@2", "--duration", 8, "--seed", 3)
    ours = np.column_stack([res[c].astype(float) for c in res.dtype.names])
    theirs = fmpy_loop(bogie_fmu, detector_fmu, 8.0, 120 / 3.6, seed=3, failure=(1, 0.8, 2.0))
    assert theirs.shape == ours.shape
    scale = np.maximum(np.max(np.abs(ours), axis=0), 1e-30)
    err = np.max(np.abs(theirs - ours), axis=0) / scale
    worst = res.dtype.names[int(np.argmax(err))]
    assert np.max(err) <= 1e-12, f"{worst} differs by {np.max(err):.3g} of its range"
    i = list(res.dtype.names)
    assert theirs[-1, i.index("detector.fault")] == ours[-1, i.index("detector.fault")]
    assert theirs[-1, i.index("detector.suspect_axle")] == ours[-1, i.index("detector.suspect_axle")]


def ssp_reference(tmp_path, ssp_file, step, stop):
    out = tmp_path / "ours"
    bogie("simulate", "--quiet", "--ssp", ssp_file, "--step", step, "--duration", stop, "--out", out)
    return read_csv(str(out / "results.csv"))


def compare(ours, name, theirs, label):
    scale = max(np.max(np.abs(ours)), 1e-30)
    err = np.max(np.abs(np.asarray(theirs, float) - ours)) / scale
    assert err <= 1e-9, f"{label}: {name} differs from ours by {err:.3g} of its range"
    return err


def test_ssp_runs_in_fmpy_ssp_master(tmp_path, ssp_file):
    """fmpy.ssp (PyPI) runs the SSD as shipped. fmpy records the values after each step
    under the step's start time, so its row k is our row k + 1."""
    from fmpy.ssp.simulation import simulate_ssp

    stop = 6.0
    theirs = simulate_ssp(str(ssp_file), stop_time=stop, step_size=H)
    ours = ssp_reference(tmp_path, ssp_file, H, stop)
    n = len(theirs)
    assert n == round(stop / H)
    names = [c for c in theirs.dtype.names if c != "time" and not c.endswith((".a1", ".a2"))]
    assert len(names) >= 17 + 10
    for c in names:
        compare(ours[c][1 : n + 1], c, theirs[c], "fmpy.ssp")


def libcosim_series(tmp_path, ssp_file, step_ns, stop, checked):
    """Runs the .ssp in OSP libcosim (libcosimpy from PyPI) with its own fixed-step
    algorithm; returns {(element, variable): (step numbers, values)} for `checked`."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    d = tmp_path / "ssp"
    with zipfile.ZipFile(ssp_file) as z:
        z.extractall(d)
    log_output_level(CosimLogLevel.WARNING)
    n = round(stop / (step_ns * 1e-9))
    ex = CosimExecution.from_ssp_file(str(d), step_size=step_ns)
    obs = CosimObserver.create_time_series(buffer_size=n + 16)
    ex.add_observer(obs)
    idx = {el: ex.slave_index_from_instance_name(el) for el in {el for el, _ in checked}}
    variables = {el: {v.name.decode(): v for v in ex.slave_variables(i)} for el, i in idx.items()}
    for el, var in checked:
        obs.start_time_series(idx[el], variables[el][var].reference, CosimVariableType.REAL)
    ex.simulate_until(int(stop * 1e9))
    out = {}
    for el, var in checked:
        times, steps, values = obs.time_series_real_samples(idx[el], variables[el][var].reference, 1, n)
        k = np.asarray(steps)
        assert len(values) == n and k[0] == 1 and k[-1] == n
        assert np.array_equal(np.asarray(times), k * step_ns)
        out[(el, var)] = (k, np.asarray(values))
    return out


def test_ssp_runs_in_libcosim(tmp_path, ssp_file):
    """OSP libcosim loads the .ssp and runs it with its own fixed-step algorithm (integer
    nanoseconds: step 0.5 ms)."""
    step_ns, stop = 500_000, 4.0
    checked = [("bogie", "a_b1"), ("bogie", "a_b2"), ("bogie", "z_b"), ("detector", "ccc"), ("detector", "rms2")]
    theirs = libcosim_series(tmp_path, ssp_file, step_ns, stop, checked)
    ours = ssp_reference(tmp_path, ssp_file, step_ns * 1e-9, stop)
    for (el, var), (k, values) in theirs.items():
        compare(ours[f"{el}.{var}"][k], f"{el}.{var}", values, "libcosim")


def libpython():
    return pathlib.Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME")


HARMONIC = '''
import math
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class Harmonic(Fmi2Slave):
    """x(t) = amplitude sin(2 pi frequency t); fails (doStep returns error) after fail_at."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.amplitude = 2.0
        self.frequency = 1.5
        self.fail_at = 1e9
        self.x = 0.0
        for name in ("amplitude", "frequency", "fail_at"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("x", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        if current_time >= self.fail_at:
            return False
        self.x = self.amplitude * math.sin(2 * math.pi * self.frequency * (current_time + step_size))
        return True
'''


@pytest.fixture(scope="module")
def harmonic_fmu(tmp_path_factory):
    d = tmp_path_factory.mktemp("pythonfmu")
    (d / "Harmonic.py").write_text(HARMONIC)
    pythonfmu = pathlib.Path(sys.executable).parent / "pythonfmu"
    subprocess.run([str(pythonfmu), "build", "-f", str(d / "Harmonic.py"), "-d", str(d)], check=True, capture_output=True)
    return d / "Harmonic.fmu"


def python_env():
    """pythonfmu's binary calls into the Python runtime of its host process: a Rust
    master provides it by preloading libpython (documented in docs/master.md)."""
    lib = libpython()
    if not lib.exists():
        pytest.skip(f"{lib} not found")
    env = dict(os.environ, LD_PRELOAD=str(lib), PYTHONPATH=os.pathsep.join(sys.path))
    return env


def test_third_party_fmu_from_pythonfmu(tmp_path, harmonic_fmu):
    out = tmp_path / "h.csv"
    bogie("run", harmonic_fmu, "--duration", 2, "--step", 0.01, "--set", "amplitude=3", "--set", "frequency=0.75", "--out", out, env=python_env())
    r = read_csv(str(out))
    assert len(r) == 201
    assert np.allclose(r["x"][1:], 3 * np.sin(2 * np.pi * 0.75 * r["time"][1:]), atol=1e-12)


def test_a_pythonfmu_fmu_that_stops_ends_the_run_as_in_fmpy(tmp_path, harmonic_fmu):
    # pythonfmu answers a do_step that returns False with fmi2Discard and
    # fmi2Terminated = true: the FMU asks to end at its last successful time (0.5 s).
    # (An FMU error, and a Discard without termination: tests/test_importer.py.)
    out = tmp_path / "h.csv"
    r = bogie("run", harmonic_fmu, "--duration", 2, "--step", 0.01, "--set", "fail_at=0.5", "--out", out, check=False, env=python_env())
    assert r.returncode == 0 and "asked to terminate at t = 0.5 s" in r.stdout, r.stderr
    kept = read_csv(str(out))
    ref = fmpy_in_subprocess(harmonic_fmu, {"fail_at": 0.5}, 2, 0.01)
    assert list(kept["time"]) == ref["time"]
    # Harmonic evaluates sin at current_time + step_size: fmpy's step is t_{k+1} - t_k,
    # ours the constant h, so the two differ in the last bits of the argument.
    assert np.allclose(kept["x"], ref["x"], rtol=0, atol=1e-13)
    assert len(kept) == 52 and kept["time"][-1] == kept["time"][-2] == 0.5


def fmpy_in_subprocess(fmu, start, stop, step):
    """fmpy's simulate_fmu on a pythonfmu FMU, in its own process (the FMU embeds Python)."""
    code = (
        "import json, sys; from fmpy import simulate_fmu; "
        f"r = simulate_fmu({str(fmu)!r}, start_values={start!r}, stop_time={stop}, output_interval={step}); "
        "print(json.dumps({'time': [float(t) for t in r['time']], 'x': [float(x) for x in r['x']]}))"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(p.stdout)


# ---- untrusted archives: each refused with one clear error, nothing written outside

def rewrite(src, dst, edit_md=None, drop=(), add=()):
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w") as zo:
        for item in zi.infolist():
            if item.filename in drop:
                continue
            data = zi.read(item.filename)
            if item.filename == "modelDescription.xml" and edit_md:
                data = edit_md(data.decode()).encode()
            zo.writestr(item, data)
        for info, data in add:
            zo.writestr(info, data)


def symlink_entry():
    info = zipfile.ZipInfo("resources/link")
    info.external_attr = (0o120777 << 16)
    info.create_system = 3
    return info, "/etc/passwd"


def dup_vr(md):
    # J_b gets the value reference of m_b: two settable parameters on one value.
    i = md.index('name="J_b"')
    j = md.index("valueReference=", i)
    k = md.index('"', j + len("valueReference=") + 1)
    return md[:j] + 'valueReference="0' + md[k:]


def unknown_type(md):
    i = md.index('name="m_b"')
    j = md.index("<Real", i)
    return md[:j] + "<Quaternion" + md[j + 5 :].replace("</Real>", "</Quaternion>", 1)


def guid(md):
    i = md.index('guid="') + len('guid="')
    return md[:i] + "{00000000-0000-0000-0000-000000000000}" + md[md.index('"', i) :]


CASES = {
    "zip slip": (dict(add=[(zipfile.ZipInfo("../../escaped.txt"), "x")]), "outside the extraction folder"),
    "absolute path": (dict(add=[(zipfile.ZipInfo("/tmp/bogie_escaped_abs.txt"), "x")]), "outside the extraction folder"),
    "symlink": (dict(add=[symlink_entry()]), "symbolic link"),
    "missing binary": (dict(drop=("binaries/linux64/BogieTrack.so",)), "no binary for this platform"),
    "no model description": (dict(drop=("modelDescription.xml",)), "no modelDescription.xml"),
    "malformed XML": (dict(edit_md=lambda m: m[: len(m) // 2]), "malformed modelDescription.xml"),
    "duplicate value reference": (dict(edit_md=dup_vr), "duplicate value reference"),
    "unknown type": (dict(edit_md=unknown_type), "malformed modelDescription.xml"),
    "GUID mismatch": (dict(edit_md=guid), "fmi2Instantiate"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_untrusted_archive_is_refused(case, tmp_path, bogie_fmu):
    kwargs, reason = CASES[case]
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    bad = work / "Bad.fmu"
    rewrite(bogie_fmu, bad, **kwargs)
    r = bogie("run", bad, "--duration", 0.5, "--out", work / "out.csv", check=False, cwd=work)
    assert r.returncode == 1, r.stdout
    lines = [l for l in r.stderr.splitlines() if l.startswith("bogie: error")]
    assert len(lines) == 1 and reason in lines[0], r.stderr
    assert not (tmp_path / "escaped.txt").exists() and not (work / "escaped.txt").exists()
    assert not pathlib.Path("/tmp/bogie_escaped_abs.txt").exists()
    assert not (work / "out.csv").exists()


def test_ssp_states_its_step_in_the_annotations_libcosim_and_omsimulator_read(tmp_path, ssp_file):
    """SSP 1.0 has no field for the communication step: the SSD carries it as the
    annotations of OSP libcosim (its algorithm, on the default experiment) and of
    OMSimulator (its fixed-step master, on the system). libcosim, given no step,
    takes 1/2048 s from it (in integer nanoseconds)."""
    import xml.etree.ElementTree as ET
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    with zipfile.ZipFile(ssp_file) as z:
        ssd = z.read("SystemStructure.ssd").decode()
        z.extractall(tmp_path / "ssp")
    root = ET.fromstring(ssd)
    osp = root.find(".//{http://opensimulationplatform.com/SSP/OSPAnnotations}FixedStepAlgorithm")
    oms = root.find(".//{https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd}FixedStepMaster")
    assert float(osp.get("baseStepSize")) == 1 / 2048 and float(oms.get("stepSize")) == 1 / 2048
    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_ssp_file(str(tmp_path / "ssp"))
    ex.step()
    assert ex.status().current_time == 488281
