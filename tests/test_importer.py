"""The master as a general FMI 2.0 and FMI 3.0 Co-Simulation importer, against fmpy.

Toy FMUs (tests/toys, C, built here with the system compiler) reproduce what a
general master has to handle: an FMU that asks to terminate (Stair), one that
discards a step without terminating (Discard), an initial="exact" state a master may
set (Dahlquist), and every variable type in and out (Feedthrough); FMI 3.0's
Stair3 (termination, and early return at its events) and Feedthrough3 (the four
scalar types in and out, and an Int64 and an array the master skips). For each,
`bogie run` must give what fmpy's `simulate_fmu` gives at the same settings: the same
rows, the last one included, every common column exactly equal."""

import csv
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from fmpy import simulate_fmu

from test_master import bogie

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent / "toys"))
import build as toys  # noqa: E402


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    return toys.build(tmp_path_factory.mktemp("toys"))


def run(fmu, tmp_path, *sets, check=True, **kw):
    """`bogie run` → (process, header, rows of text cells)."""
    out = tmp_path / "run.csv"
    args = ["run", fmu, "--out", out]
    for s in sets:
        args += ["--set", s]
    for k, v in kw.items():
        args += [f"--{k}", v]
    r = bogie(*args, check=check)
    if not out.exists():
        return r, None, None
    with open(out, newline="") as f:
        rows = list(csv.reader(f))
    return r, rows[0], rows[1:]


def column(header, rows, name):
    i = header.index(name)
    return [row[i] for row in rows]


def error_lines(r):
    return [l for l in r.stderr.splitlines() if l.startswith("bogie: error")]


def assert_refused(result, assignment, reason):
    """One error line that names the assignment and gives the reason; nothing ran."""
    r, header, _ = result
    assert header is None, "no results may be written for a refused --set"
    err = error_lines(r)
    assert r.returncode == 1 and len(err) == 1, r.stderr
    assert f"--set {assignment}: " in err[0] and reason in err[0], err[0]


def assert_same_as_fmpy(header, rows, ref):
    """Every row and every column fmpy recorded, exactly."""
    assert len(rows) == len(ref), f"{len(rows)} rows, fmpy {len(ref)}"
    assert [float(t) for t in column(header, rows, "time")] == list(ref["time"])
    for name in ref.dtype.names[1:]:
        cells = column(header, rows, name)
        kind = ref.dtype[name]
        if kind == np.bool_:
            assert set(cells) <= {"0", "1"}, f"{name}: Booleans are written 0/1: {cells[:3]}"
            ours = [c == "1" for c in cells]
        elif np.issubdtype(kind, np.integer):
            assert all(c.lstrip("-").isdigit() for c in cells), f"{name}: integers are written as integers: {cells[:3]}"
            ours = [int(c) for c in cells]
        else:
            ours = [float(c) for c in cells]
        assert ours == list(ref[name]), f"{name}: ours {ours[:5]}…, fmpy {list(ref[name][:5])}…"


@pytest.mark.parametrize("last", [None, 5])
def test_a_requested_termination_ends_the_run_normally_as_in_fmpy(toy, tmp_path, last):
    sets = [] if last is None else [f"last={last}"]
    r, header, rows = run(toy["Stair"], tmp_path, *sets)
    ref = simulate_fmu(str(toy["Stair"]), start_values={} if last is None else {"last": last})
    stop = 9.0 if last is None else last - 1.0
    assert ref["time"][-1] == stop  # fmpy: the row at fmi2LastSuccessfulTime
    assert_same_as_fmpy(header, rows, ref)
    assert float(rows[-1][0]) == stop and rows[-1][1] == str(last or 10)
    assert f"Stair asked to terminate at t = {stop:g} s" in r.stdout, r.stdout
    assert r.returncode == 0


def test_a_discard_without_termination_is_reported_and_the_rows_kept(toy, tmp_path):
    r, header, rows = run(toy["Discard"], tmp_path, check=False)
    assert r.returncode == 1
    err = error_lines(r)
    assert len(err) == 1, r.stderr
    assert "fmi2Discard without asking to terminate" in err[0] and "the results end at t = 0.5 s" in err[0], err[0]
    assert "the step passes discard_at" in err[0], "the FMU's own message is reported"

    # fmpy retries a discarded step for ever (recording the same time again): stop it
    # at the first repeat; up to the discard the rows are the same as ours.
    def once(time, rec):
        return not (len(rec.rows) >= 2 and rec.rows[-1][0] == rec.rows[-2][0])

    ref = simulate_fmu(str(toy["Discard"]), step_finished=once)
    assert ref["time"][-1] == ref["time"][-2] == 0.5
    assert_same_as_fmpy(header, rows, ref[:-1])


def test_an_fmu_error_stops_the_run_with_its_message_and_keeps_the_rows(toy, tmp_path):
    r, header, rows = run(toy["Discard"], tmp_path, "error_at=0.3", check=False)
    err = error_lines(r)
    assert r.returncode == 1 and len(err) == 1, r.stderr
    assert "fmi2DoStep at t = 0.30000000000000004 s returned Error" in err[0] and "the model fails" in err[0], err[0]
    assert [float(t) for t in column(header, rows, "time")] == [k * 0.1 for k in range(4)]


def test_an_asynchronous_step_is_refused_clearly(toy, tmp_path):
    r, _, _ = run(toy["Discard"], tmp_path, "pending=true", check=False)
    assert r.returncode == 1 and "returned fmi2Pending" in r.stderr and "asynchronously" in r.stderr, r.stderr


def test_an_initial_exact_state_is_set_like_fmpy_sets_it(toy, tmp_path):
    r, header, rows = run(toy["Dahlquist"], tmp_path, "x=2", "k=0.5")
    ref = simulate_fmu(str(toy["Dahlquist"]), start_values={"x": 2, "k": 0.5})
    assert ref["x"][0] == 2.0 and float(rows[0][1]) == 2.0
    assert_same_as_fmpy(header, rows, ref)
    # and the default start value is not 2: the setting is what moved x(0)
    _, _, rows1 = run(toy["Dahlquist"], tmp_path)
    assert float(rows1[0][1]) == 1.0


@pytest.mark.parametrize(
    "assignment, reason",
    [
        ("der(x)=1", 'der(x) is a continuous local with initial="calculated": the FMU computes it'),
        ("c=3", "c is a constant local: a constant is never set"),
        ("time=1", "no variable 'time'"),
    ],
)
def test_what_fmi2_does_not_let_a_master_set_is_refused_with_the_reason(toy, tmp_path, assignment, reason):
    assert_refused(run(toy["Dahlquist"], tmp_path, assignment, check=False), assignment, reason)


FEED_SETS = {
    "Real_input": ("1.5", 1.5),
    "Real_tunable_parameter": ("-0.125", -0.125),
    "Integer_input": ("-3", -3),
    "Integer_parameter": ("40", 40),
    "Boolean_input": ("True", True),
    "Boolean_parameter": ("0", False),
    "Enumeration_input": ("High", 3),
    "String_input": ('a, "quoted" text', 'a, "quoted" text'),
    "String_parameter": ("|ünïcode", "|ünïcode"),
}


def test_every_type_in_and_out_matches_fmpy(toy, tmp_path):
    sets = [f"{k}={v[0]}" for k, v in FEED_SETS.items()]
    r, header, rows = run(toy["Feedthrough"], tmp_path, *sets)
    start = {k: v[1] for k, v in FEED_SETS.items()}
    strings = []

    def collect(time, rec):  # fmpy records no Strings: read them where it samples
        strings.append(list(rec.fmu.getString([2, 3])))
        return True

    ref = simulate_fmu(str(toy["Feedthrough"]), start_values=start, step_finished=collect)
    assert_same_as_fmpy(header, rows, ref)
    # the values really went in (not the start values from the model description)
    assert set(column(header, rows, "Integer_output")) == {"37"} and set(column(header, rows, "Enumeration_output")) == {"3"}
    assert set(column(header, rows, "Boolean_output")) == {"1"}
    # Strings come last, each row's text exactly as the FMU gave it (the CSV quotes them)
    assert header[-2:] == ["String_output", "String_steps"]
    texts = [row[-2:] for row in rows]
    assert texts[0] == ['a, "quoted" text|ünïcode', '0 steps, "a, "quoted" text"']
    assert [t for t in texts[1:]] == [[a.decode(), b.decode()] for a, b in strings]


@pytest.mark.parametrize(
    "assignment, message",
    [
        ("Integer_input=2.5", 'Integer_input is an Integer; "2.5" is not an integer'),
        ("Integer_parameter=99999999999", "is outside the Integer range"),
        ("Real_input=abc", 'Real_input is a Real; "abc" is not a number'),
        ("Boolean_input=yes", 'Boolean_input is a Boolean; "yes" is not one of true, false, 1, 0'),
        ("Boolean_parameter=ture", '"ture" is not one of true, false, 1, 0'),
        ("Enumeration_input=Huge", 'Enumeration_input is an Enumeration of type Level; "Huge" is not one of its items (Low = 1, Mid = 2, High = 3)'),
        ("Enumeration_input=4", '"4" is not one of its items'),
        ("Real_output=1", 'Real_output is a continuous output with initial="calculated"'),
        ("no_such=1", "Feedthrough has no variable 'no_such'"),
    ],
)
def test_every_bad_set_names_the_variable_and_the_value(toy, tmp_path, assignment, message):
    assert_refused(run(toy["Feedthrough"], tmp_path, assignment, check=False), assignment, message)


def test_other_fmi_versions_get_one_line_saying_what_they_are(tmp_path):
    fmu = tmp_path / "M.fmu"
    root = '<fmiModelDescription fmiVersion="1.0" modelName="M" modelIdentifier="M" guid="{x}"><Implementation/></fmiModelDescription>'
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", '<?xml version="1.0"?>\n' + root)
    r, _, _ = run(fmu, tmp_path, check=False)
    err = error_lines(r)
    assert r.returncode == 1 and len(err) == 1, r.stderr
    assert "FMI 1.0 FMU" in err[0] and 'fmiVersion="1.0"' in err[0] and "FMI 2.0 and FMI 3.0 Co-Simulation FMUs only" in err[0], err[0]


def test_an_fmi3_fmu_without_a_binary_for_this_platform_is_refused_in_one_line(tmp_path):
    fmu = tmp_path / "M.fmu"
    root = '<fmiModelDescription fmiVersion="3.0" modelName="M" instantiationToken="{x}"><CoSimulation modelIdentifier="M"/><ModelVariables/><ModelStructure/></fmiModelDescription>'
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", '<?xml version="1.0"?>\n' + root)
        z.writestr("binaries/x86_64-windows/M.dll", b"MZ")
    r, _, _ = run(fmu, tmp_path, check=False)
    err = error_lines(r)
    assert r.returncode == 1 and len(err) == 1, r.stderr
    assert "no binary for this platform" in err[0] and "binaries/x86_64-linux/M.so" in err[0], err[0]


def test_fmi3_termination_and_early_return_as_fmpy_sees_them(toy, tmp_path):
    """Stair3 ends the run at 9 s (terminateSimulation), as in fmpy; its early returns
    at the rises inside steps are reported as events at the times fmpy records them,
    and the rows at the communication points are fmpy's without early return."""
    r, header, rows = run(toy["Stair3"], tmp_path)
    plain = simulate_fmu(str(toy["Stair3"]))
    assert_same_as_fmpy(header, rows, plain)
    assert plain["time"][-1] == 9.0 and "Stair3 asked to terminate at t = 9 s" in r.stdout, r.stdout
    early = simulate_fmu(str(toy["Stair3"]), early_return_allowed=True)
    grid = {round(t, 9) for t in plain["time"]}
    event_rows = [t for t in early["time"] if round(t, 9) not in grid]
    assert event_rows == [1.0, 2.0, 4.0, 5.0, 7.0, 8.0]
    said = ", ".join(f"{t:g} s" for t in event_rows)
    assert f"Stair3 returned early from a step at {said} (FMI 3.0 events)" in r.stdout, r.stdout


def test_every_fmi3_scalar_type_in_and_out_matches_fmpy_and_the_rest_is_skipped(toy, tmp_path):
    r, header, rows = run(toy["Feedthrough3"], tmp_path, "x_in=1.5", "n_in=-4", "b_in=false", "s_in=track", "gain=3")
    start = {"x_in": 1.5, "n_in": -4, "b_in": False, "s_in": "track", "gain": 3}
    ref = simulate_fmu(str(toy["Feedthrough3"]), start_values=start, output=["x_out", "integral", "n_out", "b_out"])
    assert_same_as_fmpy(header, rows, ref)
    assert set(column(header, rows, "x_out")) == {"4.5"} and set(column(header, rows, "n_out")) == {"-8"}
    assert set(column(header, rows, "b_out")) == {"1"} and set(column(header, rows, "s_out")) == {"track"}
    # FMI 3.0 §2.3.1: resourcePath is the resources folder with a trailing separator, as
    # fmpy gives it (an FMU that appends a file name to it opens the right file).
    res = set(column(header, rows, "resources"))
    assert len(res) == 1 and res.pop().endswith("/resources/"), column(header, rows, "resources")[:1]
    assert "not read" in r.stdout and "big (Int64), curve (an array)" in r.stdout, r.stdout
    assert "big" not in header and "curve" not in header
    for k, (assignment, reason) in enumerate([("time=1", "the independent variable"), ("x_out=1", 'initial="calculated"'),
                                              ("big=3", "'big' is of type Int64, which this master does not read or set")]):
        d = tmp_path / f"refused{k}"
        d.mkdir()
        assert_refused(run(toy["Feedthrough3"], d, assignment, check=False), assignment, reason)
