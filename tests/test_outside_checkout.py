"""The command runs outside the source checkout, as after `cargo install --path
tools/bogie`: the built `bogie`, copied to a temporary folder, runs there with the
checkout (and the target folder) hidden under an empty tmpfs in a mount namespace of
its own, so a verb that read anything of the source tree (the shipped reference in
fmu-detector/resources/, a path compiled in) would fail. calibrate, record, detect,
study --quick and sweep (grid, in process, an SSP system) work; simulate and paper
work with --fmu-dir and say to give it otherwise; pack and bench say they need the
checkout."""

import os
import pathlib
import shutil
import subprocess
import tomllib

import pytest

from conftest import FMU_DIR, ROOT
from test_master import BOGIE, TARGET

# The checkout, and the target folder if it is elsewhere (CARGO_TARGET_DIR).
HIDDEN = [ROOT] + ([] if TARGET.resolve().is_relative_to(ROOT) else [TARGET.resolve()])


@pytest.fixture(scope="module")
def outside(tmp_path_factory):
    """A folder outside the checkout with the copied binary, the packed FMUs and the
    SSP package; and a runner of `bogie ARGS` there with the checkout hidden."""
    if not BOGIE.exists():
        pytest.fail(f"{BOGIE} missing: run `cargo build --release -p bogie`")
    work = tmp_path_factory.mktemp("outside")
    assert not work.resolve().is_relative_to(ROOT), f"{work} is inside the checkout"
    shutil.copy2(BOGIE, work / "bogie")
    for f in ("BogieTrack.fmu", "CccDetector.fmu", "BogieMonitoring.ssp"):
        shutil.copy2(FMU_DIR / f, work / f)
    hide = " && ".join(f'mount -t tmpfs none "{p}"' for p in HIDDEN)
    # After the mounts nothing of the checkout is there: checked before each run.
    script = f'{hide} && test ! -e "{ROOT}/Cargo.toml" && cd "{work}" && exec ./bogie "$@"'
    namespace = ["unshare", "--mount"] if os.geteuid() == 0 else ["unshare", "--mount", "--map-root-user"]
    env = {k: v for k, v in os.environ.items() if k not in ("CARGO_TARGET_DIR", "CARGO_MANIFEST_DIR", "FMU_DIR")}
    probe = subprocess.run([*namespace, "sh", "-c", f"{hide} && test ! -e '{ROOT}/Cargo.toml'"], capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.fail(f"cannot hide the checkout in a mount namespace (unshare, mount -t tmpfs): {probe.stderr.strip()}")

    def run(*args, check=True):
        r = subprocess.run([*namespace, "sh", "-c", script, "sh", *map(str, args)],
                           capture_output=True, text=True, env=env, timeout=600)
        if check and r.returncode != 0:
            raise AssertionError(f"bogie {' '.join(map(str, args))} failed outside the checkout:\n{r.stderr}")
        return r

    return work, run


def test_calibrate_record_and_detect_with_the_shipped_reference(outside):
    work, bogie = outside
    r = bogie("calibrate", "--speeds", 137, "--degrees", "0.5,1", "--seeds", 3, "--duration", 20, "--out", "ref.toml")
    assert "wrote ref.toml (Model reference" in r.stdout, r.stdout
    ref = tomllib.loads((work / "ref.toml").read_text())
    assert [row["kmh"] for row in ref["speed"]] == [137.0], ref["speed"]
    bogie("record", "--speed", 120, "--seed", 4, "--duration", 30, "--out", "ok.csv")
    bogie("record", "--speed", 120, "--seed", 3, "--d2", 0.7, "--duration", 30, "--out", "failed.csv")
    # No --reference: the shipped one, compiled in.
    assert "verdict: no damper fault" in bogie("detect", "ok.csv", "--quiet").stdout
    assert "verdict: DAMPER FAULT, suspect axle 2" in bogie("detect", "failed.csv", "--quiet").stdout
    assert (work / "failed.detect.csv").exists() and (work / "failed.detect.svg").exists()


def test_the_quick_study(outside):
    """The shipped reference, found without the checkout, meets the study's target on the
    quick grid, with the speed and gain tolerances off and with the defaults. (With the
    defaults a fresh 24 s run missed both dampers at 70/70 % at 100 km/h while the alarm
    read the two-damper class at the naming's margin; docs/validation.md.)"""
    _, bogie = outside
    out = bogie("study", "--quick", "--set", "detector.speed_tolerance=0", "--set", "detector.gain_tolerance=0").stdout
    assert out.startswith("bogie study: 24 runs of 24 s at 2048 Hz"), out
    assert "reference: shipped" in out and "target met" in out, out
    out = bogie("study", "--quick").stdout
    assert "reference: shipped" in out and "target met" in out, out


def test_sweeps_in_process_and_of_an_ssp_system(outside):
    work, bogie = outside
    bogie("sweep", "grid", "--speed", "100,140", "--set", "bogie.damper2_failure=0,0.9", "--duration", 20,
          "--out", "grid.csv")
    r = bogie("sweep", "--in-process", "--scenarios", "grid.csv", "--out", "ip", "--quiet")
    assert "4 runs, 0 already done, 4 run now" in r.stdout and "(0 failed)" in r.stdout, r.stdout
    assert (work / "ip" / "summary.parquet").exists()
    bogie("sweep", "grid", "--speed", "137", "--set", "bogie.damper1_failure=0,0.8", "--duration", 4, "--out", "g2.csv")
    r = bogie("sweep", "--ssp", "BogieMonitoring.ssp", "--scenarios", "g2.csv", "--out", "ssp", "--quiet")
    assert "2 runs, 0 already done, 2 run now" in r.stdout and "(0 failed)" in r.stdout, r.stdout


def test_simulate_needs_the_fmus_and_says_where(outside):
    work, bogie = outside
    bogie("simulate", "--quiet", "--fmu-dir", ".", "--duration", 2, "--out", "sim")
    assert (work / "sim" / "results.csv").exists()
    r = bogie("simulate", "--quiet", "--duration", 2, check=False)
    assert r.returncode != 0 and "Give --fmu-dir DIR" in r.stderr, r.stderr


@pytest.mark.parametrize("verb", [["pack"], ["bench", "--quick"]])
def test_pack_and_bench_say_they_need_the_checkout(outside, verb):
    _, bogie = outside
    r = bogie(*verb, check=False)
    assert r.returncode != 0, r.stdout
    assert f"bogie {verb[0]} needs the project's source checkout" in r.stderr, r.stderr
