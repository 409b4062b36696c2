#!/usr/bin/env bash
# The real old-distribution test of the linux64 binaries: a Debian 11 (bullseye,
# glibc 2.31) root made by debootstrap, fmpy installed in it (0.3.21, the newest for its
# Python 3.9), and the packed FMUs
# (target/fmu, `bogie pack`) loaded and simulated there by fmpy. Checks:
#   - the root's glibc really is older than the build machine's (2.31);
#   - BogieTrack.fmu and CccDetector.fmu load and simulate there;
#   - the results are the same bits as the same fmpy script gives on this machine
#     (glibc 2.36: hypot and friends differ by an ulp between the two, so this also
#     shows that no platform libm reaches the outputs);
#   - as a control, the native build (target/release, glibc 2.36 symbols) does NOT load.
# Needs root (debootstrap, chroot) and the network to Debian's and PyPI's registries;
# about a minute for the root the first time (kept in BULLSEYE_ROOT).
#
#   tools/bullseye-check.sh          # BULLSEYE_ROOT defaults to <target>/bullseye
set -euo pipefail
cd "$(dirname "$0")/.."
TARGET="${CARGO_TARGET_DIR:-$PWD/target}"
FMU_DIR="${FMU_DIR:-$TARGET/fmu}"
R="${BULLSEYE_ROOT:-$TARGET/bullseye}"
MIRROR="${DEBIAN_MIRROR:-http://deb.debian.org/debian}"
[ "$(id -u)" = 0 ] || { echo "bullseye-check: needs root (debootstrap, chroot)" >&2; exit 1; }
command -v debootstrap >/dev/null || apt-get install -y -qq debootstrap >/dev/null || { echo "bullseye-check: apt-get install debootstrap" >&2; exit 1; }
ls "$FMU_DIR"/BogieTrack.fmu "$FMU_DIR"/CccDetector.fmu >/dev/null || { echo "bullseye-check: run cargo run --release -p bogie -- pack first" >&2; exit 1; }

start=$(date +%s)
if [ ! -x "$R/usr/bin/python3" ]; then
    echo "bullseye-check: debootstrap bullseye into $R"
    debootstrap --variant=minbase --include=python3,python3-venv,ca-certificates bullseye "$R" "$MIRROR" >/dev/null
fi
if ! chroot "$R" /opt/fmpy/bin/python -c "import fmpy, numpy" 2>/dev/null; then
    # This machine's resolver and trust store (a registry proxy may sign with its own CA).
    cp /etc/resolv.conf "$R/etc/resolv.conf"
    cp /etc/ssl/certs/ca-certificates.crt "$R/etc/ssl/certs/ca-certificates.crt"
    chroot "$R" python3 -m venv /opt/fmpy
    chroot "$R" env -u PIP_FIND_LINKS PIP_CERT=/etc/ssl/certs/ca-certificates.crt /opt/fmpy/bin/pip install -q --disable-pip-version-check fmpy==0.3.21 \
        || { rm -rf "$R/opt/fmpy"; echo "bullseye-check: pip could not install fmpy in the bullseye root" >&2; exit 1; }
fi
echo "bullseye-check: root ready ($(( $(date +%s) - start )) s): $(chroot "$R" ldd --version | head -1)"

rm -rf "$R/fmu" && mkdir -p "$R/fmu/native"
cp "$FMU_DIR"/BogieTrack.fmu "$FMU_DIR"/CccDetector.fmu "$R/fmu/"
cat > "$R/fmu/run.py" <<'PY'
import hashlib, sys
import numpy as np
from fmpy import simulate_fmu
d = sys.argv[1]
out = []
r = simulate_fmu(f"{d}/BogieTrack.fmu", stop_time=5, output_interval=1/2048,
                 start_values={"V": 137/3.6, "damper2_failure": 0.7}, output=["a_b1", "a_b2"])
out.append(r["a_b1"]); out.append(r["a_b2"])
inputs = np.zeros(len(r), dtype=[("time", float), ("a1", float), ("a2", float), ("V", float)])
inputs["time"], inputs["a1"], inputs["a2"], inputs["V"] = r["time"], r["a_b1"], r["a_b2"], 137/3.6
s = simulate_fmu(f"{d}/CccDetector.fmu", stop_time=5, output_interval=1/2048, input=inputs,
                 start_values={"window": 2.0}, output=["ccc", "rms1", "rms2"])
out += [s["ccc"], s["rms1"], s["rms2"]]
print(hashlib.sha256(b"".join(np.ascontiguousarray(x, dtype="<f8").tobytes() for x in out)).hexdigest(), len(r))
PY
old=$(chroot "$R" /opt/fmpy/bin/python /fmu/run.py /fmu)
PY="${PY:-$PWD/.venv/bin/python}"
here=$("$PY" "$R/fmu/run.py" "$R/fmu")
echo "bullseye-check: glibc 2.31 (bullseye): $old"
echo "bullseye-check: this machine:           $here"
[ "$old" = "$here" ] || { echo "bullseye-check: FAILED: the results differ between the two C libraries" >&2; exit 1; }

# Control: the native build (glibc 2.36 symbols) must not load there.
"$PY" - "$FMU_DIR/BogieTrack.fmu" "$TARGET/release/libfmu_bogie.so" "$R/fmu/native/BogieTrack.fmu" <<'PY'
import sys, zipfile
src, so, dst = sys.argv[1:]
with zipfile.ZipFile(src) as a, zipfile.ZipFile(dst, "w") as b:
    for i in a.infolist():
        b.writestr(i, open(so, "rb").read() if i.filename == "binaries/linux64/BogieTrack.so" else a.read(i))
PY
if chroot "$R" /opt/fmpy/bin/python -c "from fmpy import simulate_fmu; simulate_fmu('/fmu/native/BogieTrack.fmu', stop_time=0.01)" 2>"$R/fmu/native/err.txt"; then
    echo "bullseye-check: FAILED: the native build loaded on glibc 2.31, so this root does not test what it claims" >&2; exit 1
fi
echo "bullseye-check: control: the native build fails there: $(grep -o "version .GLIBC_[0-9.]*' not found" "$R/fmu/native/err.txt" | head -1)"
echo "bullseye-check: passed ($(( $(date +%s) - start )) s)"
