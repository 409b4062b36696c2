"""Builds the toy FMUs (C, the system compiler) into .fmu archives: `python build.py OUTDIR`."""
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
TOYS = ["Stair", "Discard", "Dahlquist", "Feedthrough", "Oscillator", "Ball"]
# FMI 3.0 toys (toy3.h): their binaries go under FMI 3.0's platform tuple.
TOYS3 = ["Stair3", "Feedthrough3", "Oscillator3"]


def build(out: Path) -> dict:
    """Compiles each toy and packs it: {name: path of the .fmu}."""
    out.mkdir(parents=True, exist_ok=True)
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise RuntimeError("no C compiler (cc/gcc) to build the toy FMUs: apt-get install gcc")
    fmus = {}
    for name in TOYS + TOYS3:
        so = out / f"{name}.so"
        subprocess.run([cc, "-shared", "-fPIC", "-O1", "-Wall", "-Werror", "-fvisibility=hidden",
                        "-o", str(so), str(HERE / f"{name}.c"), "-lm"], check=True)
        fmu = out / f"{name}.fmu"
        with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
            z.write(HERE / f"{name}.xml", "modelDescription.xml")
            platform = "x86_64-linux" if name in TOYS3 else "linux64"
            z.write(so, f"binaries/{platform}/{name}.so")
        fmus[name] = fmu
    return fmus


if __name__ == "__main__":
    for n, p in build(Path(sys.argv[1] if len(sys.argv) > 1 else "out/toys")).items():
        print(n, p)
