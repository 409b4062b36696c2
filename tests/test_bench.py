"""`bogie bench --rows`: only the named rows, by the table's names."""

import re
import subprocess

from conftest import FMU_DIR
from test_master import BOGIE


def bench(*args):
    return subprocess.run([str(BOGIE), "bench", "--quick", "--no-python", "--fmu-dir", str(FMU_DIR), *args],
                          capture_output=True, text=True, timeout=600)


def test_bench_rows_runs_only_the_named_rows_by_the_tables_names():
    r = bench("--rows", "detector,coupled-200s")
    assert r.returncode == 0, r.stderr
    names = [n for n in re.findall(r"^\| ([a-z0-9.+-]+) +\|", r.stdout, re.M) if n != "row"]
    assert sorted(names) == ["coupled-200s", "detector"], r.stdout
    # A name the table does not have is refused before anything runs, with the names it has.
    r = bench("--rows", "detector,coupled-200")
    assert r.returncode != 0
    assert "no row named coupled-200 (this run's rows: " in r.stderr and "coupled-200s" in r.stderr, r.stderr
    assert "| detector " not in r.stdout
