"""The layout of the command and its libraries: no file of a crate imports another
that imports it back (tools/module-cycles.py), the command's crate holds arguments
and printing only (at most 2 500 lines), the sweep engine knows no model, and the
monitoring system's step is written once."""

import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
CYCLES = ROOT / "tools" / "module-cycles.py"
# The crates of the command: the CLI, the domain library, the sweep engine,
# packaging and the benchmarks.
CRATES = ["tools/bogie", "tools/monitoring", "tools/sweep", "tools/packaging", "tools/bench"]


def module_cycles(*dirs):
    return subprocess.run([sys.executable, str(CYCLES), *map(str, dirs)], capture_output=True, text=True)


def test_no_circular_imports_between_the_files_of_the_command_s_crates():
    r = module_cycles(*(ROOT / c for c in CRATES))
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.count(", 0 cycles") == len(CRATES), r.stdout


def test_the_cycle_check_finds_a_cycle_through_any_kind_of_path(tmp_path):
    """A crate whose modules import each other in a ring (a `use crate::`, a `crate::`
    path in code, a `super::` path) is refused, with the ring named; a test module's
    `use super::*` and doc links are not imports."""
    src = tmp_path / "ring" / "src"
    (src / "b").mkdir(parents=True)
    (src / "lib.rs").write_text("pub mod a;\npub mod b;\n")
    (src / "a.rs").write_text("//! See [`crate::b::c`].\nuse crate::b::{self, c::C};\npub struct A;\n")
    (src / "b.rs").write_text("pub mod c;\n")
    (src / "b" / "c.rs").write_text("pub struct C;\npub fn f() -> super::super::a::A { crate::a::A }\n")
    r = module_cycles(src.parent)
    assert r.returncode == 1 and "cycle: a, b::c" in r.stdout, r.stdout
    (src / "b" / "c.rs").write_text("pub struct C;\n\n#[cfg(test)]\nmod tests {\n    use super::*;\n    use crate::a::A;\n}\n")
    r = module_cycles(src.parent)
    assert r.returncode == 0, r.stdout


def test_the_command_is_arguments_and_printing():
    lines = sum(len(f.read_text().splitlines()) for f in (ROOT / "tools/bogie/src").rglob("*.rs"))
    assert lines <= 2500, f"tools/bogie/src has {lines} lines"


def test_the_sweep_engine_knows_no_model():
    words = re.compile(r"bogie|damper|detector|BogieTrack|CccDetector", re.I)
    hits = [f"{f.name}:{i + 1}: {l.strip()}" for f in (ROOT / "tools/sweep/src").rglob("*.rs")
            for i, l in enumerate(f.read_text().splitlines()) if words.search(l)]
    assert not hits, "\n".join(hits)


def code(f):
    """A file's code without its unit tests (the `#[cfg(test)]` module at its end)."""
    return f.read_text().split("#[cfg(test)]")[0]


def test_the_default_step_is_written_once():
    """1/2048 s is written once, as the DefaultExperiment of the model descriptions:
    monitoring::DEFAULT_STEP is BogieTrack's generated DEFAULT_STEP, and the command and
    the libraries under it use that constant (their tests may check it against the
    number)."""
    places = [f"{f.relative_to(ROOT)}" for c in CRATES for f in (ROOT / c / "src").rglob("*.rs")
              for l in code(f).splitlines() if re.search(r"\b2048\.0\b|1\.0 / 2048\b|0\.00048828125", l)]
    assert places == [], places
    lib = (ROOT / "tools/monitoring/src/lib.rs").read_text()
    assert "pub const DEFAULT_STEP: f64 = bogie_core::variables::DEFAULT_STEP;" in lib
    xml = (ROOT / "modelDescription/BogieTrack.xml").read_text()
    assert 'stepSize="0.00048828125"' in xml
