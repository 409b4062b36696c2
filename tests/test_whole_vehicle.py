"""The whole vehicle: CarBody.fmu on two BogieTracks (WholeVehicle.ssp) in our master, in a
plain fmpy loop, in OSP libcosim and in fmpy.ssp; its modes against an eigenvalue
computation of the 14-DOF vertical vehicle written here in numpy; and each bogie's
detector keeping to its own bogie."""

import shutil
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.util import read_csv

from conftest import FMU_DIR, fmu_path
from test_master import H, bogie, compare, libcosim_series, outputs

ELEMENTS = ("carbody", "front", "rear", "front_detector", "rear_detector")


@pytest.fixture(scope="module")
def vehicle_ssp():
    p = FMU_DIR / "WholeVehicle.ssp"
    if not p.exists():
        pytest.fail(f"{p} missing: run `cargo run --release -p bogie -- pack`")
    return p


def ours(tmp_path, ssp, stop, *args, step=H):
    out = tmp_path / "ours"
    r = bogie("simulate", "--quiet", "--ssp", ssp, "--step", step, "--duration", stop, "--out", out, *args)
    return read_csv(str(out / "results.csv")), r.stdout


def bindings(ssp):
    """The SSD's parameter bindings, {element: {name: value}}."""
    from fmpy.ssp.ssd import read_ssd

    out = {}
    for c in read_ssd(str(ssp)).system.elements:
        out[c.name] = {p.name: p.value for pb in c.parameterBindings for pv in pb.parameterValues for p in pv.parameters}
    return out


def test_the_package_holds_each_fmu_once_and_the_rear_bogie_runs_2_a_c_behind(vehicle_ssp):
    with zipfile.ZipFile(vehicle_ssp) as z:
        names = sorted(z.namelist())
    assert names == ["SystemStructure.ssd", "resources/BogieTrack.fmu", "resources/CarBody.fmu", "resources/CccDetector.fmu"]
    b = bindings(vehicle_ssp)
    a_c = next(float(v.start) for v in read_model_description(fmu_path("CarBody")).modelVariables if v.name == "a_c")
    assert float(b["front"]["track.x0"]) - float(b["rear"]["track.x0"]) == 2 * a_c


def fmpy_vehicle(stop):
    """WholeVehicle in a plain fmpy FMU2Slave loop with our master's sequence: the cycle
    carbody → front → rear initialised by reading all, then two passes of set inputs,
    read outputs; then Jacobi steps (inputs from the outputs at t, every element steps)."""
    files = {"carbody": "CarBody", "front": "BogieTrack", "rear": "BogieTrack", "front_detector": "CccDetector", "rear_detector": "CccDetector"}
    conns = []
    for b in ("front", "rear"):
        conns += [((b, "z_b"), ("carbody", f"{b}.z_b")), ((b, "v_b"), ("carbody", f"{b}.v_b")), (("carbody", f"{b}.F_s"), (b, "F_s"))]
        conns += [((b, "a_b1"), (f"{b}_detector", "a1")), ((b, "a_b2"), (f"{b}_detector", "a2"))]
    s, md, dirs = {}, {}, []
    for e in ELEMENTS:
        path = fmu_path(files[e])
        md[e] = read_model_description(path)
        d = extract(path)
        dirs.append(d)
        s[e] = FMU2Slave(guid=md[e].guid, unzipDirectory=d, modelIdentifier=md[e].coSimulation.modelIdentifier, instanceName=e)
        s[e].instantiate()
    var = {e: {v.name: v for v in md[e].modelVariables} for e in ELEMENTS}
    a_c = float(var["carbody"]["a_c"].start)
    s["front"].setReal([var["front"]["track.x0"].valueReference], [2 * a_c])
    for e in ELEMENTS:
        s[e].setupExperiment(startTime=0.0, stopTime=stop)
        s[e].enterInitializationMode()

    def get(e, name):
        return s[e].getReal([var[e][name].valueReference])[0]

    def set_inputs_of(e, values):
        for (src, dst) in conns:
            if dst[0] == e:
                s[e].setReal([var[e][dst[1]].valueReference], [values[src]])

    values = {}

    def read(e):
        for (src, _) in conns:
            if src[0] == e:
                values[src] = get(*src)

    for e in ("carbody", "front", "rear"):
        read(e)
    for _ in range(2):
        for e in ("carbody", "front", "rear"):
            set_inputs_of(e, values)
            read(e)
    for e in ("front_detector", "rear_detector"):
        set_inputs_of(e, values)
    for e in ELEMENTS:
        s[e].exitInitializationMode()
    outs = {e: [v for v in outputs(md[e]) if v.type == "Real"] for e in ELEMENTS}
    rows = []
    n = round(stop / H)
    for k in range(n + 1):
        row = {f"{e}.{v.name}": s[e].getReal([v.valueReference])[0] for e in ELEMENTS for v in outs[e]}
        rows.append(row)
        if k == n:
            break
        for e in ELEMENTS:
            read(e)
        for e in ELEMENTS:
            set_inputs_of(e, values)
        for e in ELEMENTS:
            s[e].doStep(k * H, H)
    for e in ELEMENTS:
        s[e].terminate()
        s[e].freeInstance()
    for d in dirs:
        shutil.rmtree(d, ignore_errors=True)
    return rows


def test_a_plain_fmpy_loop_gives_our_masters_bits(tmp_path, vehicle_ssp):
    stop = 3.0
    mine, _ = ours(tmp_path, vehicle_ssp, stop)
    theirs = fmpy_vehicle(stop)
    assert len(theirs) == len(mine)
    names = list(theirs[0])
    assert len(names) > 40
    for c in names:
        t = np.array([r[c] for r in theirs])
        assert np.array_equal(t, mine[c].astype(float)), f"{c}: fmpy loop and our master differ by {np.max(np.abs(t - mine[c])):.3g}"


def test_libcosim_runs_the_whole_vehicle_as_shipped(tmp_path, vehicle_ssp):
    """OSP libcosim reads the .ssp (bindings included) and initialises the connections:
    within 1e-9 of ours at its step of 0.5 ms."""
    step_ns, stop = 500_000, 4.0
    checked = [("front", "a_b1"), ("rear", "a_b2"), ("front", "z_b"), ("rear", "eta1"), ("carbody", "z_c"), ("carbody", "theta_c"),
               ("carbody", "front.F_s"), ("carbody", "rear.a_z"), ("rear_detector", "rms2")]
    theirs = libcosim_series(tmp_path, vehicle_ssp, step_ns, stop, checked)
    mine, _ = ours(tmp_path, vehicle_ssp, stop, step=step_ns * 1e-9)
    for (el, var), (k, values) in theirs.items():
        compare(mine[f"{el}.{var}"][k], f"{el}.{var}", values, "libcosim")


def test_fmpy_ssp_runs_the_whole_vehicle_and_converges_to_ours(tmp_path, vehicle_ssp):
    """fmpy.ssp (0.3.x) ignores the SSD's parameter bindings (it applies a parameter set
    given to simulate_ssp, matching elements by name prefix, so `front` would also take
    `front_detector`'s) and starts every connection at 0 for the first step: F_s = 0 on
    both bogies, z_b = 0 under the carbody. With the bindings passed, it runs the same
    vehicle from that kick, and the kick dies out (the carbody's bounce last, ζ ≈ 0.15)."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet

    b = bindings(vehicle_ssp)
    params = [Parameter(name=f"{e}.{n}", type="Real", value=v) for e, ps in b.items() for n, v in ps.items()
              if not any(e != o and e.startswith(o) for o in b)]
    assert any(p.name == "front.track.x0" for p in params)
    # The detectors' bindings left out are their start values anyway.
    det = {v.name: v.start for v in read_model_description(fmu_path("CccDetector")).modelVariables}
    for e in ("front_detector", "rear_detector"):
        for n, v in b[e].items():
            assert float(v) == float(det[n]), f"{e}.{n} = {v} is not the start value: fmpy.ssp would miss it"
    stop = 12.0
    theirs = simulate_ssp(str(vehicle_ssp), stop_time=stop, step_size=H, parameter_set=ParameterSet(parameters=params))
    mine, _ = ours(tmp_path, vehicle_ssp, stop)
    n = len(theirs)
    assert n == round(stop / H)
    sec = round(1 / H)
    # The track under the front bogie (its track.x0) is ours from the start.
    assert np.array_equal(theirs["front.eta1"], mine["front.eta1"][1 : n + 1])
    for c in ("carbody.z_c", "carbody.front.F_s", "front.z_b", "front.a_b1", "rear.a_b2"):
        o = mine[c][1 : n + 1].astype(float)
        t = theirs[c].astype(float)
        scale = np.max(np.abs(o - o.mean())) or 1.0
        first = np.max(np.abs(t[:sec] - o[:sec])) / scale
        last = np.max(np.abs(t[-sec:] - o[-sec:])) / scale
        assert last < 0.03 and last < first / 30, f"{c}: {first:.2g} of its range in the first second, {last:.2g} in the last"


# The 14-DOF vertical vehicle, from the equations of docs/model.md and docs/vehicle.md.

def vehicle_matrices(secondary=True):
    bt = {v.name: float(v.start) for v in read_model_description(fmu_path("BogieTrack")).modelVariables if v.start is not None and v.type == "Real"}
    cb = {v.name: float(v.start) for v in read_model_description(fmu_path("CarBody")).modelVariables if v.start is not None}
    # p = [z_c, θ_c, then per bogie (front, rear): z_b, θ_b, z_w1, z_w2, z_r1, z_r2]
    n = 14
    M, C, K = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    M[0, 0], M[1, 1] = cb["m_c"], cb["J_c"]
    elements = []  # (vector e, stiffness, damping): relative displacement e·p
    for j, sign in ((0, 1.0), (1, -1.0)):
        o = 2 + 6 * j
        zb, tb, w1, w2, r1, r2 = range(o, o + 6)
        M[zb, zb], M[tb, tb] = bt["m_b"], bt["J_b"]
        for w, r in ((w1, r1), (w2, r2)):
            M[w, w], M[r, r] = bt["m_w"], bt["m_r"]
        e = np.zeros(n)
        e[0], e[1], e[zb] = 1.0, sign * cb["a_c"], -1.0
        elements.append((e, cb["k_s"] * secondary, cb["c_s"] * secondary))
        for w, r, s in ((w1, r1, 1.0), (w2, r2, -1.0)):
            e = np.zeros(n)
            e[zb], e[tb], e[w] = 1.0, s * bt["a_b"], -1.0
            elements.append((e, 2 * bt["k_b"], 2 * bt["c_b"]))
            e = np.zeros(n)
            e[w], e[r] = 1.0, -1.0
            elements.append((e, 2 * bt["k_H"], 0.0))
            e = np.zeros(n)
            e[r] = 1.0
            elements.append((e, 2 * bt["k_r"], 2 * bt["c_r"]))
    for e, k, c in elements:
        K += k * np.outer(e, e)
        C += c * np.outer(e, e)
    return M, C, K


def modes(secondary=True):
    M, C, K = vehicle_matrices(secondary)
    n = len(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    lam, vec = np.linalg.eig(A)
    keep = lam.imag > 0
    return lam[keep], vec[:n, keep]


def poles(y, dt, order):
    """The matrix-pencil estimate of the poles s = ln(z)/dt of a free decay y."""
    y = np.asarray(y, float) - np.mean(y[-len(y) // 10 :])
    L = len(y) // 3
    Y = np.array([y[i : i + L + 1] for i in range(len(y) - L)])
    _, sv, vh = np.linalg.svd(Y, full_matrices=False)
    v = vh[:order].conj().T
    z = np.linalg.eigvals(np.linalg.pinv(v[:-1]) @ v[1:])
    s = np.log(z.astype(complex)) / dt
    return s[s.imag > 0]


@pytest.mark.parametrize(
    "mode, offset, signal",
    [("carbody bounce", "dz_c0=0.01", "carbody.z_c"), ("carbody pitch", "dtheta_c0=0.001", "carbody.theta_c"),
     ("bogie bounce", "dz_c0=0.01", "front.z_b")],
)
def test_the_vehicles_free_decay_has_the_eigenfrequencies_of_the_14_dof_model(tmp_path, vehicle_ssp, mode, offset, signal):
    """Released from a carbody displaced from its equilibrium on a flat track: the
    frequencies of the free decay (matrix pencil) within 1 % of the numpy eigenvalues."""
    lam, vec = modes()
    f = lam.imag / (2 * np.pi)
    amp = np.abs(vec)
    if mode == "carbody bounce":
        i = np.argmax(amp[0] / amp.sum(axis=0))
    elif mode == "carbody pitch":
        i = np.argmax(amp[1] * 9.5 / amp.sum(axis=0))
    else:
        i = np.argmax((amp[2] + amp[8]) / amp.sum(axis=0) * (f > 3))
    want = f[i]
    res, _ = ours(tmp_path, vehicle_ssp, 6.0, "--eta-adm", "0", "--set", f"carbody.{offset}", "--output-interval", 4 * H)
    got = poles(res[signal], 4 * H, order=12).imag / (2 * np.pi)
    near = got[np.argmin(np.abs(got - want))]
    assert abs(near / want - 1) < 0.01, f"{mode}: {near:.4f} Hz in the free decay, {want:.4f} Hz by numpy (all: {np.sort(got)})"
    # What the carbody changes: on the secondary springs the bogie's bounce is stiffer by
    # about k_s/(4 k_b) = 24 %: its natural frequency |s|/2π about 11 % higher than alone.
    # Alone, numpy gives BogieTrack's documented 5.081 Hz (docs/model.md): the numpy
    # model is the FMU's.
    if mode == "bogie bounce":
        lam0, vec0 = modes(secondary=False)
        f0, amp0 = np.abs(lam0) / (2 * np.pi), np.abs(vec0)
        alone = f0[np.argmax((amp0[2] + amp0[8]) / amp0.sum(axis=0) * (lam0.imag > 3 * 2 * np.pi))]
        assert abs(alone - 5.081) < 0.005, alone
        s = poles(res[signal], 4 * H, order=12)
        natural = np.abs(s[np.argmin(np.abs(s.imag / (2 * np.pi) - want))]) / (2 * np.pi)
        assert abs(natural / (np.abs(lam[i]) / (2 * np.pi)) - 1) < 0.03, (natural, np.abs(lam[i]) / (2 * np.pi))
        assert natural > 1.08 * alone, (natural, alone)


@pytest.mark.parametrize("failed, quiet", [("rear", "front"), ("front", "rear")])
def test_each_detector_names_its_own_bogie_and_the_other_stays_quiet(tmp_path, vehicle_ssp, failed, quiet):
    axle = 2 if failed == "rear" else 1
    _, text = ours(tmp_path, vehicle_ssp, 20.0, "--failure", f"{failed}:{axle}:0.7@8")
    lines = text.splitlines()

    def verdict_of(element):
        i = next(k for k, l in enumerate(lines) if l.startswith(f"{element} ("))
        return next(l for l in lines[i + 1 : i + 6] if "verdict" in l)
    assert f"DAMPER FAILURE, axle {axle}" in verdict_of(failed), text
    assert "healthy" in verdict_of(quiet), text


@pytest.mark.parametrize("speed, seed", [(80, 1), (120, 5)])
def test_a_damper_failing_at_once_is_no_sensor_fault(tmp_path, vehicle_ssp, speed, seed):
    """The system has no sensor noise: a damper that fails at once steps the bogie's
    acceleration by its force, a jump far above the signal's sample-to-sample change.
    It is no spike, since the signal does not come back (these runs named a2 spiky at
    the onset before the spike check asked for the return)."""
    r = bogie("simulate", "--quiet", "--ssp", vehicle_ssp, "--duration", 26.0, "--speed", speed, "--seed", seed,
              "--failure", "front:2:0.9@20", "--out", tmp_path)
    assert "faulty" not in r.stderr, r.stderr
    res = read_csv(str(tmp_path / "results.csv"))
    for d in ("front_detector", "rear_detector"):
        assert np.all(res[f"{d}.sensor_fault"] == 0), d
    assert np.any(res["front_detector.valid"][res["time"] > 21.0] > 0), "the damper verdict goes on"


def test_the_exchange_of_the_secondary_force_converges_at_first_order_to_the_monolithic_vehicle(tmp_path, vehicle_ssp):
    """Free decay on a flat track from a carbody 10 mm below its equilibrium (the bogies
    start in equilibrium under the force of that carbody, as BogieTrack initialises under
    its F_s): the co-simulation (each FMU exact over a step, the force and the bogie
    bounce exchanged every step) against the 14-DOF vehicle integrated as one system by
    its matrix exponential. The error is that of the explicit exchange: proportional to
    the step (halved with it), 3e-4 of the motion at 1/2048 s."""
    from scipy.linalg import expm

    M, C, K = vehicle_matrices()
    _, _, K0 = vehicle_matrices(secondary=False)
    n = len(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    cb = {v.name: float(v.start) for v in read_model_description(fmu_path("CarBody")).modelVariables if v.start is not None}
    dz = 0.01
    x0 = np.zeros(2 * n)
    for o in (2, 8):
        f = np.zeros(6)
        f[0] = cb["k_s"] * dz
        x0[o : o + 6] = np.linalg.solve(K0[o : o + 6, o : o + 6], f)
    x0[0] = dz + x0[2]
    errors = {}
    for h in (1 / 512, 1 / 2048):
        r, _ = ours(tmp_path, vehicle_ssp, 3.0, "--eta-adm", "0", "--set", f"carbody.dz_c0={dz}", step=h)
        k = np.arange(0, len(r), max(1, len(r) // 300))
        X = np.array([expm(A * t) @ x0 for t in r["time"][k]])
        zc = r["carbody.z_c"][k] - (r["carbody.z_c"][0] - x0[0])
        zb = r["rear.z_b"][k] - (r["rear.z_b"][0] - x0[8])
        errors[h] = (np.max(np.abs(zc - X[:, 0])) / x0[0], np.max(np.abs(zb - X[:, 8])) / np.max(np.abs(X[:, 8])))
    fine, coarse = errors[1 / 2048], errors[1 / 512]
    assert max(fine) < 1e-3, fine
    for f, c in zip(fine, coarse):
        assert 3.5 < c / f < 4.5, (c, f)


def vehicle_study(ssp, *args):
    r = bogie("study", "--ssp", ssp, "--bogie", "front", "--speeds", "130,140", "--seeds", 3, "--failures", "0.5,0.9",
              "--both", "0.7/0.7", *args)
    return r.stdout


@pytest.fixture(scope="module")
def front_ref(tmp_path_factory, vehicle_ssp):
    """The front bogie's reference calibrated on the whole vehicle (130, 140 km/h)."""
    ref = tmp_path_factory.mktemp("cal") / "front.toml"
    bogie("calibrate", "--ssp", vehicle_ssp, "--bogie", "front", "--speeds", "130,140", "--degrees", "0.3,0.6,1",
          "--seeds", 5, "--out", ref)
    return ref


def test_a_reference_calibrated_on_the_system_meets_the_target_where_the_shipped_one_does_not(vehicle_ssp, front_ref):
    """`bogie calibrate --ssp SYSTEM --bogie ELEMENT` runs the whole vehicle for its healthy
    and failed records (failures on that bogie): the front bogie's detector then raises no
    false alarm and names every failure, while the shipped reference (a bogie alone)
    false-alarms on the bogie in its vehicle."""
    import tomllib

    made = tomllib.loads(front_ref.read_text())
    assert "element front of WholeVehicle.ssp" in made["note"], made["note"]
    ours = vehicle_study(vehicle_ssp, "--reference", front_ref)
    assert "target met" in ours, ours
    shipped = vehicle_study(vehicle_ssp)
    assert "target NOT met" in shipped and "healthy: 3/3" in shipped, shipped


def test_failures_on_the_rear_bogie_raise_no_alarm_on_the_front_detector(tmp_path, vehicle_ssp, front_ref):
    import pyarrow.parquet as pq

    bogie("study", "--ssp", vehicle_ssp, "--bogie", "front", "--failures-on", "rear", "--speeds", "130,140", "--seeds", 2,
          "--failures", "0.5,0.9", "--both", "0.9/0.9", "--reference", front_ref, "--out", tmp_path / "st")
    t = pq.read_table(tmp_path / "st" / "summary.parquet").to_pydict()
    assert len(t["any_fault"]) == 2 * 2 * 6
    assert not any(t["any_fault"]), t


def test_system_start_values_are_checked_against_their_element(vehicle_ssp):
    r = bogie("study", "--ssp", vehicle_ssp, "--bogie", "front", "--set", "carbody.m_x=1", "--quick", check=False)
    assert r.returncode != 0 and "carbody" in r.stderr and "m_x" in r.stderr, r.stderr
    r = bogie("study", "--ssp", vehicle_ssp, "--bogie", "middle", "--quick", check=False)
    assert r.returncode != 0 and "front, rear" in r.stderr, r.stderr
    r = bogie("study", "--ssp", vehicle_ssp, "--bogie", "front", "--set", "carbody.m_c=-5", "--quick", check=False)
    assert r.returncode != 0 and "m_c" in r.stderr, r.stderr


def test_an_ssv_file_sets_the_systems_elements(tmp_path, vehicle_ssp):
    """`--ssv` with `--ssp` names the system's elements, as `--set` does: a loaded carbody
    changes the front bogie's record; a name of no element is refused."""

    def ssv(path, name, value):
        path.write_text(
            '<?xml version="1.0" encoding="UTF-8"?>\n'
            '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="t">'
            f'<ssv:Parameters><ssv:Parameter name="{name}"><ssv:Real value="{value}"/></ssv:Parameter></ssv:Parameters>'
            "</ssv:ParameterSet>\n")
        return path

    def record(out, *args):
        bogie("record", "--ssp", vehicle_ssp, "--bogie", "front", "--speed", 120, "--duration", 4, "--out", out, *args)
        return np.loadtxt(out, delimiter=",", skiprows=1)

    plain = record(tmp_path / "plain.csv")
    loaded = record(tmp_path / "loaded.csv", "--ssv", ssv(tmp_path / "loaded.ssv", "carbody.m_c", 44261.1))
    same = record(tmp_path / "same.csv", "--set", "carbody.m_c=44261.1")
    assert np.array_equal(loaded, same)
    assert not np.array_equal(loaded[:, 1], plain[:, 1])
    r = bogie("record", "--ssp", vehicle_ssp, "--bogie", "front", "--speed", 120, "--ssv", ssv(tmp_path / "bad.ssv", "roof.m", 1),
              "--out", tmp_path / "x.csv", check=False)
    assert r.returncode != 0 and "carbody, front, rear" in r.stderr, r.stderr
