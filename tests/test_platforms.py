"""The binaries every .fmu carries: linux64 for glibc >= 2.17, win64, darwin64.

Read with independent tools (binutils' objdump for ELF and PE, llvm-objdump for Mach-O),
not with the checks `bogie pack` itself makes; the linux64 build against the native one
and the win64 build under Wine, bit for bit; fmpy's and fmutool's checks of the archives.

Needs what test.sh builds first: `bogie pack --also panic-probe --win64-bins bogie
--win64-bins hostile` and the native cdylibs (`cargo build --release --lib -p fmu-bogie
-p fmu-detector`)."""

import os
import pathlib
import re
import shutil
import subprocess
import time
import zipfile

import pytest
from fmpy.validation import validate_fmu

from conftest import FMU_DIR, ROOT
from test_master import BOGIE, TARGET, bogie

IDS = {"BogieTrack": "fmu_bogie", "CccDetector": "fmu_detector", "CarBody": "fmu_carbody"}
PLATFORMS = {"linux64": "so", "win64": "dll", "darwin64": "dylib"}
# The FMI 3.0 editions (target/fmu/fmi3/): the same three binaries under FMI 3.0's
# platform tuples, and the two ARM platforms FMI 2.0 has no name for.
PLATFORMS3 = {"x86_64-linux": "so", "x86_64-windows": "dll", "x86_64-darwin": "dylib", "aarch64-linux": "so", "aarch64-darwin": "dylib"}
SAME_BINARY = {"linux64": "x86_64-linux", "win64": "x86_64-windows", "darwin64": "x86_64-darwin"}
WIN = TARGET / "x86_64-pc-windows-gnu" / "ship"  # the profile of the shipped binaries (Cargo.toml)
WIN_TOOLS = TARGET / "x86_64-pc-windows-gnu" / "wine-tools"
WINE = ROOT / "tests" / "wine" / "run.sh"
# Shared libraries a linux64 binary may need (glibc's own, libgcc_s).
ELF_ALLOWED = {"libc.so.6", "libm.so.6", "libpthread.so.0", "libdl.so.2", "librt.so.1", "libgcc_s.so.1", "ld-linux-x86-64.so.2", "ld-linux-aarch64.so.1"}
# Windows' own DLLs; never MinGW's runtime (libgcc_s_seh-1.dll, libwinpthread-1.dll).
PE_ALLOWED = {"kernel32.dll", "ntdll.dll", "msvcrt.dll", "userenv.dll", "ws2_32.dll", "bcryptprimitives.dll", "api-ms-win-core-synch-l1-2-0.dll", "advapi32.dll"}
# C math functions whose results differ between C libraries (glibc versions, msvcrt,
# macOS): a binary importing one would not give the same bits everywhere.
INEXACT_MATH = {"sin", "cos", "tan", "sincos", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp", "expm1", "log", "log10", "log1p", "pow", "hypot", "_hypot", "cbrt"}


def binary(tmp_path, model, platform):
    """The binary of `platform` (an FMI 2.0 name, or an FMI 3.0 tuple: from the FMI 3.0
    edition) written to tmp_path."""
    fmi3 = platform in PLATFORMS3
    ext = (PLATFORMS3 if fmi3 else PLATFORMS)[platform]
    with zipfile.ZipFile(FMU_DIR / "fmi3" / f"{model}.fmu" if fmi3 else FMU_DIR / f"{model}.fmu") as z:
        name = f"binaries/{platform}/{model}.{ext}"
        assert name in z.namelist(), f"{model}.fmu has no {name}: {z.namelist()}"
        p = tmp_path / platform / f"{model}.{ext}"
        p.parent.mkdir(exist_ok=True)
        p.write_bytes(z.read(name))
        return p


def run(*cmd, **kw):
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=900, **kw)
    assert r.returncode == 0, f"{' '.join(map(str, cmd))} failed ({r.returncode}):\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r.stdout


@pytest.mark.parametrize("model", list(IDS))
def test_every_fmu_carries_the_three_platforms_and_the_same_model_description(model):
    with zipfile.ZipFile(FMU_DIR / f"{model}.fmu") as z:
        names = set(z.namelist())
        assert {f"binaries/{p}/{model}.{e}" for p, e in PLATFORMS.items()} <= names, names
        assert not any(n.startswith("binaries/") and n.split("/")[1] not in PLATFORMS for n in names), f"no invented platform names: {names}"
        assert z.read("modelDescription.xml") == (ROOT / "modelDescription" / f"{model}.xml").read_bytes()


@pytest.mark.parametrize("model", list(IDS))
def test_every_fmi3_edition_carries_the_five_platforms_and_the_fmi2_binaries(model):
    with zipfile.ZipFile(FMU_DIR / "fmi3" / f"{model}.fmu") as z3, zipfile.ZipFile(FMU_DIR / f"{model}.fmu") as z2:
        names = set(z3.namelist())
        assert {f"binaries/{p}/{model}.{e}" for p, e in PLATFORMS3.items()} <= names, names
        assert not any(n.startswith("binaries/") and n.split("/")[1] not in PLATFORMS3 for n in names), names
        for p2, p3 in SAME_BINARY.items():
            ext = PLATFORMS[p2]
            assert z3.read(f"binaries/{p3}/{model}.{ext}") == z2.read(f"binaries/{p2}/{model}.{ext}"), p3
        assert b'fmiVersion="3.0"' in z3.read("modelDescription.xml")


def elf_versions(so, objdump="objdump"):
    out = run(objdump, "-T", so)
    return sorted({tuple(map(int, v.split("."))) for v in re.findall(r"GLIBC_([0-9.]+)", out)}), out


@pytest.mark.parametrize("model", list(IDS))
@pytest.mark.parametrize("platform", ["linux64", "aarch64-linux"])
def test_linux_binaries_need_glibc_2_17_at_most_and_only_allowed_libraries(tmp_path, model, platform):
    so = binary(tmp_path, model, platform)
    # Debian's objdump reads x86-64 only; the cross binutils read the aarch64 build.
    objdump = "objdump" if platform == "linux64" else (shutil.which("aarch64-linux-gnu-objdump") or pytest.fail("aarch64-linux-gnu-objdump missing: apt-get install gcc-aarch64-linux-gnu"))
    assert ("x86-64" if platform == "linux64" else "ARM aarch64") in run("file", so)
    versions, dynsyms = elf_versions(so, objdump)
    assert versions, "no GLIBC_ symbol versions read: not a glibc binary?"
    assert max(versions) <= (2, 17), f"{model}.so needs GLIBC_{'.'.join(map(str, max(versions)))}: {versions}"
    needed = set(re.findall(r"NEEDED\s+(\S+)", run(objdump, "-p", so)))
    assert needed and needed <= ELF_ALLOWED, f"{model}.so needs {needed - ELF_ALLOWED}"
    imported = {l.split()[-1] for l in dynsyms.splitlines() if "*UND*" in l}
    assert not imported & INEXACT_MATH, f"{model}.so takes {imported & INEXACT_MATH} from the platform's libm"
    print(f"{model}.so: newest GLIBC_{'.'.join(map(str, max(versions)))}, needs {sorted(needed)}")


def test_the_glibc_check_would_catch_a_native_build(tmp_path):
    """The native build (glibc 2.36 here) needs newer symbol versions: the check above
    reads what it claims to read."""
    native = TARGET / "release" / "libfmu_bogie.so"
    if not native.exists():
        pytest.fail(f"{native} missing: cargo build --release --lib -p fmu-bogie -p fmu-detector")
    versions, _ = elf_versions(native)
    assert max(versions) > (2, 17), versions


def pe_imports(dll):
    out = run("objdump", "-p", dll)
    dlls = {d.lower() for d in re.findall(r"DLL Name: (\S+)", out)}
    names = set()
    for block in re.split(r"\n\s*DLL Name: ", out)[1:]:
        for line in block.splitlines()[1:]:
            parts = line.split()
            if len(parts) >= 3 and parts[0].isalnum() and parts[1].isdigit():
                names.add(parts[2])
            elif not line.strip():
                break
    return dlls, names, out


@pytest.mark.parametrize("model", list(IDS))
def test_win64_dll_depends_only_on_windows_dlls(tmp_path, model):
    dll = binary(tmp_path, model, "win64")
    assert "PE32+" in run("file", dll) and "DLL" in run("file", dll)
    dlls, names, out = pe_imports(dll)
    assert dlls <= PE_ALLOWED, f"{model}.dll imports {dlls - PE_ALLOWED}"
    assert not any("libgcc" in d or "winpthread" in d for d in dlls)
    assert "fmi2DoStep" in out and "fmi2Instantiate" in out, "fmi2* exported"
    assert "fmi3DoStep" in out and "fmi3InstantiateCoSimulation" in out, "fmi3* exported"
    assert not names & INEXACT_MATH, f"{model}.dll takes {names & INEXACT_MATH} from msvcrt"
    print(f"{model}.dll imports {sorted(dlls)}")


@pytest.mark.parametrize("model", list(IDS))
@pytest.mark.parametrize("platform,cpu", [("darwin64", "X86_64"), ("aarch64-darwin", "ARM64")])
def test_darwin_dylibs_export_only_fmi_functions_and_need_only_libsystem(tmp_path, model, platform, cpu):
    dylib = binary(tmp_path, model, platform)
    od = shutil.which("llvm-objdump") or pytest.fail("llvm-objdump missing: apt-get install llvm")
    hdr = run(od, "--macho", "--private-header", dylib)
    assert re.search(rf"MH_MAGIC_64\s+{cpu}\s+\S+\s+\S+\s+DYLIB", hdr), hdr
    cmds = run(od, "--macho", "--private-headers", dylib)
    assert re.search(r"LC_BUILD_VERSION[\s\S]*?minos 11\.0", cmds), "built for macOS 11.0"
    loads = re.findall(r"cmd (LC_\w+)\n\s+cmdsize \d+\n\s+name (\S+)", cmds)
    libs = [name for cmd, name in loads if cmd != "LC_ID_DYLIB"]
    assert libs == ["/usr/lib/libSystem.B.dylib"], loads
    dylib_id = [name for cmd, name in loads if cmd == "LC_ID_DYLIB"]
    assert dylib_id == [f"@rpath/{model}.dylib"], dylib_id
    exports = [l.split()[-1] for l in run(od, "--macho", "--exports-trie", dylib).splitlines() if l.startswith("0x")]
    assert exports and all(e.startswith(("_fmi2", "_fmi3")) for e in exports), [e for e in exports if not e.startswith(("_fmi2", "_fmi3"))][:5]
    assert "_fmi2DoStep" in exports and "_fmi3DoStep" in exports and len(exports) >= 30 + 70, exports
    binds = run(od, "--macho", "--bind", "--lazy-bind", "--weak-bind", dylib)
    imported = {l.split()[-1].lstrip("_") for l in binds.splitlines() if l.strip()}
    assert not imported & INEXACT_MATH, f"{model}.dylib takes {imported & INEXACT_MATH} from libSystem"
    print(f"{platform} {model}.dylib: {len(exports)} exports, all fmi2* and fmi3*; install name {dylib_id}; needs {libs}")


@pytest.mark.parametrize("model", list(IDS))
def test_fmpy_validate_fmu_is_clean(model):
    assert validate_fmu(str(FMU_DIR / f"{model}.fmu")) == []


@pytest.mark.parametrize("model", list(IDS))
def test_fmutool_check_reports_no_error(model):
    tool = pathlib.Path(os.environ.get("VENV", ROOT / ".venv")) / "bin" / "fmutool"
    r = subprocess.run([str(tool), "-input", str(FMU_DIR / f"{model}.fmu"), "-check"], capture_output=True, text=True, timeout=300)
    text = r.stdout + r.stderr
    assert r.returncode == 0, text
    assert not re.search(r"\bERROR\b|Error:", text), text
    print(text[-800:])


# The two scenarios whose results.csv must be the same bytes everywhere.
SCENARIOS = {"healthy": ["--speed", 137, "--duration", 20], "failed": ["--speed", 137, "--duration", 20, "--failure", "2:0.7@10"]}
VERDICT_KEYS = ("verdict", "alarm", "mean CCC", "RMS")


def summary(out):
    lines = (out / "summary.txt").read_text().splitlines()
    return [l for l in lines if l.split(":")[0].strip() in VERDICT_KEYS]


@pytest.fixture(scope="module")
def linux_runs(tmp_path_factory):
    runs = {}
    for name, args in SCENARIOS.items():
        out = tmp_path_factory.mktemp(f"linux-{name}")
        bogie("simulate", "--quiet", "--fmu-dir", FMU_DIR, "--out", out, *args)
        runs[name] = out
    return runs


def native_fmu_dir(tmp):
    """Copies of the packed FMUs whose linux64 binary is the native cargo build."""
    d = tmp / "native-fmu"
    d.mkdir()
    for model, krate in IDS.items():
        so = TARGET / "release" / f"lib{krate}.so"
        if not so.exists():
            pytest.fail(f"{so} missing: cargo build --release --lib -p fmu-bogie -p fmu-detector")
        with zipfile.ZipFile(FMU_DIR / f"{model}.fmu") as src, zipfile.ZipFile(d / f"{model}.fmu", "w") as dst:
            for info in src.infolist():
                data = so.read_bytes() if info.filename == f"binaries/linux64/{model}.so" else src.read(info)
                dst.writestr(info, data)
    return d


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_glibc_2_17_build_gives_the_native_builds_bits(tmp_path, linux_runs, name):
    d = native_fmu_dir(tmp_path)
    out = tmp_path / "native"
    bogie("simulate", "--quiet", "--fmu-dir", d, "--out", out, *SCENARIOS[name])
    a, b = (linux_runs[name] / "results.csv").read_bytes(), (out / "results.csv").read_bytes()
    assert len(a) > 1_000_000 and a == b, f"{name}: results.csv of the 2.17 build differs from the native build's"
    assert summary(linux_runs[name]) == summary(out)


def wine(*args, cwd=None, env=None):
    if not WINE.exists() or shutil.which("wine") is None:
        pytest.fail("wine missing: apt-get install wine wine64")
    t = time.time()
    r = subprocess.run([str(WINE), *map(str, args)], capture_output=True, text=True, timeout=900, cwd=cwd, env=env)
    return r, time.time() - t


def win(path):
    """A Unix path as Wine's Windows programs see it (drive Z: is /)."""
    return "Z:" + str(pathlib.Path(path).resolve())


def win_exe(name):
    exe = WIN_TOOLS / f"{name}.exe"
    if not exe.exists():
        pytest.fail(f"{exe} missing: cargo run --release -p bogie -- pack --win64-bins {name}")
    return exe


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_win64_under_wine_gives_the_linux_results_byte_for_byte(tmp_path, linux_runs, name):
    out = tmp_path / "wine"
    r, secs = wine(win_exe("bogie"), "simulate", "--quiet", "--fmu-dir", win(FMU_DIR), "--out", win(out), *SCENARIOS[name])
    assert r.returncode == 0, f"bogie.exe simulate failed:\n{r.stdout}\n{r.stderr}"
    a, b = (linux_runs[name] / "results.csv").read_bytes(), (out / "results.csv").read_bytes()
    assert len(a) > 1_000_000, len(a)
    if a != b:
        la, lb = a.decode().splitlines(), b.decode().splitlines()
        first = next(i for i, (x, y) in enumerate(zip(la, lb)) if x != y) if len(la) == len(lb) else None
        raise AssertionError(f"{name}: results.csv differs under Wine (line {first}: {la[first] if first else ''!r} vs {lb[first] if first else ''!r})")
    assert summary(linux_runs[name]) == summary(out), (summary(linux_runs[name]), summary(out))
    if name == "failed":
        assert any("DAMPER FAILURE, axle 2" in l for l in summary(out)), summary(out)
    print(f"wine bogie.exe simulate {name}: {secs:.1f} s, results.csv {len(b)} bytes identical; {summary(out)}")


def test_win64_bogie_run_loads_binaries_win64_and_matches_linux(tmp_path):
    args = ["--set", "damper2_failure=0.8", "--duration", 5]
    lin = tmp_path / "linux.csv"
    bogie("run", FMU_DIR / "BogieTrack.fmu", *args, "--out", lin)
    # A copy without the linux64 binary: only binaries/win64 can have been loaded.
    only_win = tmp_path / "BogieTrack.fmu"
    with zipfile.ZipFile(FMU_DIR / "BogieTrack.fmu") as src, zipfile.ZipFile(only_win, "w") as dst:
        for info in src.infolist():
            if not info.filename.startswith(("binaries/linux64/", "binaries/darwin64/")):
                dst.writestr(info, src.read(info))
    out = tmp_path / "wine.csv"
    r, secs = wine(win_exe("bogie"), "run", win(only_win), *args, "--out", win(out))
    assert r.returncode == 0, f"bogie.exe run failed:\n{r.stdout}\n{r.stderr}"
    assert lin.read_bytes() == out.read_bytes()
    print(f"wine bogie.exe run: {secs:.1f} s, {out.stat().st_size} bytes identical")


def test_win64_named_hostile_cases_under_wine():
    r, secs = wine(win_exe("hostile"), "cases", cwd=ROOT, env={**os.environ, "FMU_DIR": win(FMU_DIR)})
    env_note = f"(FMU_DIR {FMU_DIR})"
    assert r.returncode == 0, f"hostile.exe cases failed {env_note}:\n{r.stdout[-4000:]}\n{r.stderr[-2000:]}"
    assert "FAILED" not in r.stdout
    found = re.findall(r"hostile: FMU folder .*?: \[(.*?)\]", r.stderr)
    assert found and "BogieTrack" in found[0] and "CccDetector" in found[0], r.stderr[-1000:]
    rows = [l for l in r.stdout.splitlines() if "|" in l]
    assert len(rows) > 300, f"{len(rows)} named cases ran"
    print(f"wine hostile.exe cases: {len(rows)} table rows, {secs:.1f} s")


def test_win64_panic_is_caught_at_the_c_boundary_under_wine():
    """The panic probe's DLL, built like the shipped ones (static libgcc_eh): a panic in
    fmi2DoStep returns fmi2Fatal with its text logged, and the host goes on."""
    probe = WIN / "panic_probe.dll"
    assert probe.exists(), f"{probe} missing: cargo run --release -p bogie -- pack --also panic-probe"
    r, secs = wine(win_exe("hostile"), "probe", win(probe), cwd=ROOT, env={**os.environ, "FMU_DIR": win(FMU_DIR)})
    assert r.returncode == 0, f"{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    assert "panic in doStep caught, fmi2Fatal" in r.stdout and "panic probe: x = 2 > 1" in r.stdout, r.stdout
    print(f"wine hostile.exe probe: {secs:.1f} s: {r.stdout.strip().splitlines()[-1]}")
