"""`bogie sweep` (local, resumable, Parquet summary), `bogie sweep grid`, and the Dask
sweep (tools/python/bogie_sweep.py): the same tables as `bogie study` on a reduced
study grid, a killed Dask worker loses nothing, a killed local sweep resumes, bad rows
are refused before anything runs, an FMU error stays in its row."""

import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

import pyarrow.parquet as pq
import pytest

from conftest import FMU_DIR, ROOT
from test_master import BOGIE, bogie

sys.path.insert(0, str(ROOT / "tools" / "python"))
import bogie_sweep  # noqa: E402

# A reduced study grid: 2 speeds × (healthy, 70 % on each axle, 70/70 both) × 2 seeds,
# 12 s runs (the detector's 8 s window gives a few verdicts).
STUDY = ["--speeds", "100,140", "--failures", "0.7", "--both", "0.7/0.7", "--seeds", "2", "--duration", "12"]
N_STUDY = 2 * 4 * 2


@pytest.fixture(scope="module")
def ssp():
    p = FMU_DIR / "BogieMonitoring.ssp"
    if not p.exists():
        pytest.fail(f"{p} missing: run `cargo run --release -p bogie -- pack`")
    return p


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """`bogie study` on the reduced grid: its printout, its scenario table, its summary."""
    d = tmp_path_factory.mktemp("study")
    r = bogie("study", *STUDY, "--scenarios-out", d / "grid.csv", "--out", d / "out")
    return r.stdout, d / "grid.csv", pq.read_table(d / "out" / "summary.parquet")


def table(path):
    return pq.read_table(path).drop(["wall_s"])


def test_local_sweep_dask_sweep_and_study_give_identical_summaries(study, tmp_path):
    out_text, grid, study_summary = study
    assert study_summary.num_rows == N_STUDY
    bogie("sweep", "--in-process", "--scenarios", grid, "--out", tmp_path / "local", "--quiet")
    local = table(tmp_path / "local" / "summary.parquet")
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, protocol="tcp", host="127.0.0.1", dashboard_address=None) as cl, Client(cl) as c:
        assert all(a.startswith("tcp://127.0.0.1") for a in c.nthreads())
        dask, ran = bogie_sweep.run_sweep(c, grid, tmp_path / "dask", bogie=str(BOGIE), chunk=3, log=lambda *a, **k: None)
        assert len(set(ran.values())) == 2, "both worker processes ran chunks"
    assert local.equals(study_summary.drop(["wall_s"])), "local sweep != bogie study"
    assert local.equals(dask.drop(["wall_s"])), "Dask sweep != local sweep"
    # The summary says what the printed study says: per speed and condition the runs
    # with the right axle (the study's "ours: right axle" column).
    rows = local.to_pylist()
    assert all(r["status"] == "ok" for r in rows)
    for kmh in (100, 140):
        for d1, d2, axle, label in [(0.7, 0, 1, "a1 70%"), (0, 0.7, 2, "a2 70%"), (0.7, 0.7, 3, "both 70/70%")]:
            mine = [r for r in rows if r["run"].startswith(f"{kmh}kmh-d{d1}-{d2}-")]
            right = sum(1 for r in mine if r["verdict"] == 1 and r["suspect_axle"] == axle)
            line = next(l for l in out_text.splitlines() if l.startswith(f"| {kmh} | {label} |"))
            assert line.split("|")[3].strip() == f"{right}/2", line


def test_the_ssp_sweep_gives_the_verdicts_of_the_clean_in_process_runs(tmp_path, ssp):
    """Without sensor noise the SSP system in our master and the in-process runner see
    the same signals: the same verdicts and suspect axles."""
    grid = tmp_path / "grid.csv"
    grid.write_text("run,speed,duration,nuisance,bogie.damper1_failure,bogie.damper2_failure,bogie.track.seed\n"
                    "h,120,12,0,0,0,3\nf1,120,12,0,0.8,0,3\nf2,140,12,0,0,0.8,4\n")
    bogie("sweep", "--in-process", "--scenarios", grid, "--out", tmp_path / "ip", "--quiet")
    grid.write_text(grid.read_text().replace(",nuisance", "").replace(",12,0,", ",12,"))
    bogie("sweep", "--ssp", ssp, "--scenarios", grid, "--out", tmp_path / "ssp", "--quiet")
    ip, sp = pq.read_table(tmp_path / "ip" / "summary.parquet").to_pylist(), pq.read_table(tmp_path / "ssp" / "summary.parquet").to_pylist()
    assert [(r["run"], r["verdict"], r["suspect_axle"]) for r in ip] == [(r["run"], r["verdict"], r["suspect_axle"]) for r in sp]
    assert [r["suspect_axle"] for r in sp] == [0, 1, 2]
    for a, b in zip(ip, sp):
        assert abs(a["mean_ccc"] - b["mean_ccc"]) < 0.02, (a, b)


def test_grid_writes_the_full_factorial_table(tmp_path):
    out = tmp_path / "g.csv"
    bogie("sweep", "grid", "--speed", "80:160:40", "--set", "bogie.damper2_failure@8=0,0.5,0.9", "--set", "bogie.track.seed=1..2", "--duration", "20", "--out", out)
    lines = out.read_text().splitlines()
    assert lines[0] == "run,speed,duration,bogie.damper2_failure@8,bogie.track.seed"
    rows = [l.split(",") for l in lines[1:]]
    assert len(rows) == 3 * 3 * 2
    assert len({r[0] for r in rows}) == 18
    assert {(r[1], r[3], r[4]) for r in rows} == {(v, d, s) for v in ("80", "120", "160") for d in ("0", "0.5", "0.9") for s in ("1", "2")}


def test_bad_rows_are_reported_one_line_each_before_anything_runs(tmp_path, ssp):
    t = tmp_path / "bad.csv"
    t.write_text("run,duration,bogie.damper2_failure,bogie.track.seed,detector.window@3,bogie.no_such\n"
                 "ok1,2,0.5,1,,\n"
                 "unknown,2,0.5,1,,7\n"
                 "range,2,1.5,1,,\n"
                 "int,2,0.5,1.5,,\n"
                 "ok2,2,0,2,,\n"
                 "fixed,4,0,2,6,\n")
    r = bogie("sweep", "--ssp", ssp, "--scenarios", t, "--out", tmp_path / "o", check=False)
    assert r.returncode != 0
    lines = [l for l in r.stderr.splitlines() if "(run " in l]
    assert len(lines) == 4, r.stderr
    assert "(run unknown)" in lines[0] and "no_such" in lines[0]
    assert "(run range)" in lines[1] and "above its maximum 1" in lines[1]
    assert "(run int)" in lines[2] and "Integer" in lines[2]
    assert "(run fixed)" in lines[3] and "cannot change during the run" in lines[3]
    assert not (tmp_path / "o" / "runs.tsv").exists(), "nothing may run"


def test_an_fmu_error_stays_in_its_row_and_a_killed_sweep_resumes(tmp_path, ssp):
    """Row 'bad' gives the detector a lag range it refuses at initialisation (each value
    is within its own min/max); the other runs complete. Then a sweep killed mid-way
    completes only the missing runs when started again."""
    rows = [f"r{i},4,{i % 3 + 1},3" for i in range(24)]
    t = tmp_path / "t.csv"
    t.write_text("run,duration,bogie.track.seed,detector.lambda_min\n" + "\n".join(rows) + "\nbad,4,1,500\n")
    out = tmp_path / "o"
    cmd = [str(BOGIE), "sweep", "--ssp", str(ssp), "--scenarios", str(t), "--out", str(out), "--jobs", "2", "--quiet"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    journal = out / "runs.tsv"
    deadline = time.time() + 60
    while time.time() < deadline and (not journal.exists() or len(journal.read_text().splitlines()) < 4):
        time.sleep(0.02)
    p.kill()
    p.wait()
    first = [l.split("\t")[0] for l in journal.read_text().splitlines()[1:] if l.endswith("END")]
    assert 3 <= len(first) < 25, f"the kill came too late to test the resume: {len(first)} runs done"
    assert not (out / "summary.parquet").exists()
    r = bogie(*cmd[1:])
    assert f"{len(first)} already done, {25 - len(first)} run now" in r.stdout, r.stdout
    s = pq.read_table(out / "summary.parquet").to_pylist()
    assert [x["run"] for x in s] == [f"r{i}" for i in range(24)] + ["bad"], "each run once, in table order"
    bad = s[-1]
    assert bad["status"] == "error" and "lambda" in bad["error"] and "detector (CccDetector)" in bad["error"], bad
    assert all(x["status"] == "ok" and x["error"] is None for x in s[:-1])
    again = [l.split("\t")[0] for l in journal.read_text().splitlines()[1:] if l.endswith("END")]
    assert sorted(again) == sorted(x["run"] for x in s), "the journal holds every run once"


def test_a_killed_dask_worker_loses_nothing(tmp_path, ssp):
    from distributed import Client, LocalCluster

    t = tmp_path / "t.csv"
    t.write_text("run,duration,bogie.track.seed\n" + "\n".join(f"k{i},6,{i % 5 + 1}" for i in range(24)) + "\n")
    killed = {}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, protocol="tcp", host="127.0.0.1", dashboard_address=None) as cl, Client(cl) as c:
        pids = c.run(os.getpid)

        def killer(futures):
            def go():
                deadline = time.time() + 60
                while time.time() < deadline:
                    busy = {w: ks for w, ks in c.processing().items() if ks}
                    done = sum(f.done() for f in futures)
                    if done >= 1 and busy:
                        w, ks = next(iter(busy.items()))
                        killed.update(pid=pids[w], keys=set(ks))
                        os.kill(pids[w], signal.SIGKILL)
                        return
                    time.sleep(0.01)
            threading.Thread(target=go, daemon=True).start()

        summary, ran = bogie_sweep.run_sweep(c, t, tmp_path / "o", bogie=str(BOGIE), ssp=ssp, chunk=2, log=lambda *a, **k: None, on_submit=killer)
    assert killed, "no worker was killed"
    ids = summary.column("run").to_pylist()
    assert sorted(ids) == sorted(f"k{i}" for i in range(24)) and len(ids) == 24, "every run exactly once"
    assert all(s == "ok" for s in summary.column("status").to_pylist())
    # The chunks that were running on the killed worker were run again by another process.
    retried = [k.removeprefix("bogie-") for k in killed["keys"]]
    assert retried and all(ran[n] != killed["pid"] for n in retried), (killed, ran)
    assert len(list((tmp_path / "o" / "parts").glob("*.parquet"))) == len(ran) == 12
