"""`bogie calibrate`: a reference for a vehicle other than the Minden-Deutz
bogie, from the model and from healthy recordings; bad recordings refused with a
clear line; a CccDetector.fmu with the reference shipped inside.

The full study of the two example vehicles is `tools/vehicle-study.sh` (docs/calibration.md); here
a reduced one (two speeds, two seeds the calibration does not use) that must meet the
target, and the shipped reference that must not."""

import pathlib
import re

import numpy as np
import pytest
from fmpy import extract

from conftest import ROOT, Recorder, slave, vrs
from test_master import bogie

REGIONAL = ROOT / "tools" / "vehicles" / "regional-dmu.ssv"
SPEEDS = "120,130"


@pytest.fixture(scope="module")
def regional_ref(tmp_path_factory):
    out = tmp_path_factory.mktemp("cal") / "regional.toml"
    r = bogie("calibrate", "--ssv", REGIONAL, "--speeds", SPEEDS, "--seeds", 8, "--out", out)
    print(r.stdout)
    return out


def study(*args):
    r = bogie("study", "--ssv", REGIONAL, "--speeds", SPEEDS, "--seeds", 2, "--failures", "0.5,0.9", "--both", "0.5/0.9,0.9/0.5", *args)
    return r.stdout


def test_the_reference_records_what_it_was_made_for(regional_ref):
    import tomllib
    ref = tomllib.loads(regional_ref.read_text())
    m = ref["made_for"]
    assert (ref["version"], ref["source"], ref["signatures"]) == (2, "model", "model")
    assert m["wheelbase"] == pytest.approx(2.8) and (m["lambda_min"], m["lambda_max"]) == (2.0, 80.0)
    assert m["wheel_diameter"] == 0.84 and m["window"] == 8.0 and m["filter"] is True
    assert ref["vehicle"]["m_b"] == 3200.0 and ref["vehicle"]["track.eta_adm"] == 0.006
    assert [r["kmh"] for r in ref["speed"]] == [120.0, 130.0]
    # Signatures on the whole (d1, d2) grid: 10 degrees on each axle and every pair.
    assert len(ref["speed"][0]["failures"]) == 11 * 11 - 1


def test_calibrated_meets_the_target_and_the_shipped_reference_does_not(regional_ref):
    ours = study("--reference", regional_ref)
    print(ours)
    assert "target met" in ours
    shipped = study("--any-reference")
    assert "target NOT met" in shipped and "healthy: 2/2" in shipped, shipped


def test_the_shipped_reference_is_refused_for_another_wheelbase():
    r = bogie("study", "--ssv", REGIONAL, "--speeds", "120", "--seeds", 1, check=False)
    assert r.returncode != 0 and "made for wheelbase 2.5 m (the detector has 2.8 m)" in r.stderr


def recording(path, rows):
    path.write_text("time,a1,a2,V\n" + "\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize("case, rows, words", [
    ("too few samples", ["0,1,2,30", "0.1,1,1,30"], "too short"),
    ("NaN row", ["0,1,2,30", "0.1,nan,1,30", "0.2,1,1,30", "0.3,1,1,30"], "column a1 is nan"),
    ("non-monotone time", ["0,1,2,30", "0.1,1,1,30", "0.05,1,1,30", "0.2,1,1,30"], "time must increase"),
])
def test_bad_recordings_are_refused_with_one_line(tmp_path, case, rows, words):
    f = recording(tmp_path / "rec.csv", rows)
    r = bogie("calibrate", "--healthy", f, "--skip-short", "--out", tmp_path / "x.toml", check=False)
    assert r.returncode != 0 and words in r.stderr and str(f) in r.stderr, (case, r.stderr)


def test_a_missing_column_is_named(tmp_path):
    f = tmp_path / "rec.csv"
    f.write_text("time,a1,accel2\n0,1,2\n0.1,1,1\n0.2,1,1\n")
    r = bogie("calibrate", "--healthy", f, "--speed", 120, "--out", tmp_path / "x.toml", check=False)
    assert r.returncode != 0 and "missing column(s) a2" in r.stderr


def test_too_little_data_per_speed_bin_says_how_much_more(tmp_path):
    rec = tmp_path / "short.csv"
    bogie("record", "--speed", 120, "--duration", 40, "--out", rec)
    r = bogie("calibrate", "--healthy", rec, "--out", tmp_path / "x.toml", check=False)
    assert r.returncode != 0
    m = re.search(r"120 km/h: (\d+) s of windows, needs (\d+) s more", r.stderr)
    assert m, r.stderr
    assert int(m.group(1)) + int(m.group(2)) == 128


def test_healthy_recordings_then_detect_a_failure(tmp_path):
    """A healthy recording at 120 km/h (seed 201) -> reference by the rule; a recording
    with the axle-2 damper failed by 70 % (seed 3) -> bogie detect names axle 2; the
    healthy one of another seed raises nothing."""
    healthy = tmp_path / "healthy.csv"
    bogie("record", "--speed", 120, "--seed", 201, "--duration", 140, "--out", healthy)
    ref = tmp_path / "measured.toml"
    out = bogie("calibrate", "--healthy", healthy, "--out", ref).stdout
    assert "Measured reference, Rule signatures, 1 speeds" in out, out
    failed = tmp_path / "failed.csv"
    bogie("record", "--speed", 120, "--seed", 3, "--d2", 0.7, "--duration", 30, "--out", failed)
    r = bogie("detect", failed, "--reference", ref, "--quiet")
    assert "DAMPER FAULT, suspect axle 2" in r.stdout, r.stdout
    ok = tmp_path / "ok.csv"
    bogie("record", "--speed", 120, "--seed", 4, "--duration", 30, "--out", ok)
    assert "verdict: no damper fault" in bogie("detect", ok, "--reference", ref, "--quiet").stdout


def test_an_fmu_with_the_reference_shipped_inside(regional_ref, tmp_path):
    """calibrate --fmu: the supplier's CccDetector.fmu. With the vehicle's parameters it
    initialises without a warning and scores (the default FMU would give no verdict)."""
    fmu = tmp_path / "CccDetector-regional.fmu"
    bogie("calibrate", "--ssv", REGIONAL, "--speeds", 125, "--seeds", 3, "--out", tmp_path / "r.toml", "--fmu", fmu)
    from fmpy import read_model_description
    md = read_model_description(str(fmu))
    d = extract(str(fmu))
    rec = Recorder()
    s = slave(md, d, recorder=rec)
    ids = vrs(md)
    s.setupExperiment(startTime=0)
    s.enterInitializationMode()
    for k, v in {"wheelbase": 2.8, "lambda_min": 2.0, "lambda_max": 80.0, "wheel_diameter": 0.84, "V": 125 / 3.6}.items():
        s.setReal([ids[k]], [v])
    s.exitInitializationMode()
    rng = np.random.default_rng(1)
    x = rng.standard_normal(int(12 * 2048) + 200)
    for i in range(int(12 * 2048)):
        s.setReal([ids["a1"], ids["a2"]], [x[i + 160], x[i]])
        s.doStep(i / 2048, 1 / 2048)
    assert s.getBoolean([ids["valid"]]) == [True]
    assert max(s.getReal([ids["score1"], ids["score2"], ids["score_both"]])) > 0
    assert not [m for st, _, m in rec.messages if st >= 1], rec.messages
    s.freeInstance()


def alarms_on_healthy_runs(summary):
    """The damper alarms on healthy runs, (alarms, runs), from a study's --summary table."""
    row = [l for l in summary.read_text().splitlines() if l.startswith("| joints")]
    assert len(row) == 1, summary.read_text()
    return tuple(int(x) for x in row[0].split("|")[2].strip().split("/"))


def test_a_reference_calibrated_for_a_jointed_line(regional_ref, tmp_path):
    """The regional DMU's track is smooth (6 mm), so 2 mm rail-joint dips every 25 m
    dominate its signals: against a reference made on plain track nearly every healthy
    run on the jointed line raises a damper alarm (docs/in-service.md: 44 of 45), while
    `bogie calibrate --joints` makes a reference for that line, with which none does and
    failures are still named."""
    line = tmp_path / "line.toml"
    bogie("calibrate", "--ssv", REGIONAL, "--speeds", SPEEDS, "--seeds", 8, "--joints", "--out", line)
    got = {}
    for name, ref in (("plain", regional_ref), ("line", line)):
        out = tmp_path / f"{name}.md"
        bogie("study", "--ssv", REGIONAL, "--speeds", SPEEDS, "--seeds", 3, "--healthy-only", "--joints",
              "--reference", ref, "--summary", out)
        got[name] = alarms_on_healthy_runs(out)
    print(got)
    assert got["plain"][0] >= got["plain"][1] // 2, got
    assert got["line"] == (0, 6), got
    named = study("--reference", line, "--joints")
    assert "target met" in named, named
