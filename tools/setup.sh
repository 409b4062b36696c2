#!/usr/bin/env bash
# Idempotent set-up shared by run.sh and test.sh (source it): Debian packages the
# build needs, and the Python virtualenv with fmpy, pytest, numpy, scipy.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

as_root() { if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo "$@"; fi; }

command -v cargo >/dev/null || { echo "setup: cargo not found: install Rust (rustup) first" >&2; exit 1; }

# A step that cannot be done stops here with one line: what, and how to do it by hand.
fail() { echo "setup: $*" >&2; exit 1; }

# Room on the disk. A cold ./test.sh on a fresh clone writes about 4 GB (target/ with
# every platform's build, .venv/, pytest's temporary files); cargo stops midway with
# "No space left on device" when it runs out, minutes in. Said here, before anything
# is built: a warning, since a warm tree needs far less.
BUILD_DIR="${CARGO_TARGET_DIR:-$ROOT/target}"
[ -d "$BUILD_DIR" ] || BUILD_DIR="$ROOT"
FREE_MB=$(df -Pm "$BUILD_DIR" | awk 'NR == 2 { print $4 }')
if [ -n "$FREE_MB" ] && [ "$FREE_MB" -lt 5120 ]; then
  echo "setup: warning: only $FREE_MB MB free for $BUILD_DIR; a cold build and test run writes about 4 GB (free some space, or set CARGO_TARGET_DIR to a disk with room)" >&2
fi

# fmi-sys generates the FMI 2.0 bindings with bindgen, which needs libclang. The
# platforms every .fmu carries (tools/packaging/src/platforms.rs): win64 links with MinGW-w64 and
# is tested under Wine; the binaries are inspected with binutils' objdump (ELF, PE) and
# llvm-objdump (Mach-O).
missing=()
# The FMI 3.0 editions also carry aarch64-linux, run here under qemu-user by a C
# harness built with the aarch64 cross compiler (tests/test_fmi3.py).
for pkg in libclang-dev python3-venv gcc-mingw-w64-x86-64 wine wine64 binutils llvm qemu-user gcc-aarch64-linux-gnu libc6-dev-arm64-cross; do
  dpkg -s "$pkg" >/dev/null 2>&1 || missing+=("$pkg")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing Debian packages: ${missing[*]}"
  as_root apt-get update -qq || fail "apt-get update failed: the Debian packages ${missing[*]} cannot be installed (apt-get install ${missing[*]})"
  DEBIAN_FRONTEND=noninteractive as_root apt-get install -y -qq "${missing[@]}" >/dev/null \
    || fail "could not install ${missing[*]} (win64 needs gcc-mingw-w64-x86-64, its tests wine): apt-get install ${missing[*]}"
fi

# Rust targets of the win64, darwin64 and the two aarch64 binaries (linux64 is the
# host's target with zig's glibc 2.17 stubs).
for t in x86_64-pc-windows-gnu x86_64-apple-darwin aarch64-unknown-linux-gnu aarch64-apple-darwin; do
  if ! rustup target list --installed 2>/dev/null | grep -qx "$t"; then
    echo "setup: adding Rust target $t"
    rustup target add "$t" >/dev/null 2>&1 || fail "Rust target $t cannot be installed: rustup target add $t"
  fi
done

# zig and cargo-zigbuild (linux64 for glibc 2.17, the C parts of darwin64), in a
# virtualenv OUTSIDE the workspace: zig reports its lib dir relative to the working
# folder, and bindgen in fmi-sys then fails with "'stddef.h' file not found".
BOGIE_ZIG_VENV="${BOGIE_ZIG_VENV:-${HOME:-/root}/.cache/bogie-zig}"
ZIG_PKGS="ziglang==0.17.0 cargo-zigbuild==0.24.1"
if [ "$(cat "$BOGIE_ZIG_VENV/.requirements" 2>/dev/null)" != "$ZIG_PKGS" ]; then
  echo "setup: installing zig and cargo-zigbuild in $BOGIE_ZIG_VENV"
  python3 -m venv "$BOGIE_ZIG_VENV" && "$BOGIE_ZIG_VENV/bin/pip" install -q --disable-pip-version-check $ZIG_PKGS \
    || fail "linux64/darwin64: zig and cargo-zigbuild cannot be installed: python3 -m venv $BOGIE_ZIG_VENV && $BOGIE_ZIG_VENV/bin/pip install $ZIG_PKGS"
  echo "$ZIG_PKGS" > "$BOGIE_ZIG_VENV/.requirements"
fi
export BOGIE_ZIG_VENV

VENV="${VENV:-$ROOT/.venv}"
if [ ! -x "$VENV/bin/python" ]; then
  echo "setup: creating the virtualenv $VENV"
  python3 -m venv "$VENV"
fi
if ! cmp -s tests/requirements.txt "$VENV/.requirements"; then
  echo "setup: installing Python packages (tests/requirements.txt)"
  "$VENV/bin/pip" install -q --disable-pip-version-check -r tests/requirements.txt
  cp tests/requirements.txt "$VENV/.requirements"
fi
export VENV
PY="$VENV/bin/python"
export PY
