#!/usr/bin/env bash
# Runs a Windows program under Wine in the project's test prefix:
#   tests/wine/run.sh PROGRAM.exe [ARGS...]
# The prefix (WINEPREFIX, default <target>/wine) is made on first use, with the
# bcryptprimitives.dll stand-in (bcryptprimitives.c) that Wine 8 lacks. Wine's own
# messages are silenced (WINEDEBUG=-all); the program's output and exit status pass
# through.
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"
export WINEPREFIX="${WINEPREFIX:-$TARGET/wine}"
export WINEDEBUG="${WINEDEBUG:--all}"
# No Mono/Gecko installers: nothing here needs .NET or a browser engine.
export WINEDLLOVERRIDES="${WINEDLLOVERRIDES:-mscoree,mshtml=}"
command -v wine >/dev/null || { echo "wine: not installed: apt-get install wine wine64" >&2; exit 1; }
if [ ! -f "$WINEPREFIX/.bogie-ready" ]; then
    start=$(date +%s)
    mkdir -p "$WINEPREFIX"
    wineboot -i >/dev/null 2>&1 || true
    wineserver -w || true
    sys32="$WINEPREFIX/drive_c/windows/system32"
    [ -d "$sys32" ] || { echo "wine: the prefix $WINEPREFIX has no system32 (wineboot failed)" >&2; exit 1; }
    x86_64-w64-mingw32-gcc -O2 -shared -o "$sys32/bcryptprimitives.dll" \
        "$HERE/bcryptprimitives.c" "$HERE/bcryptprimitives.def" -ladvapi32
    touch "$WINEPREFIX/.bogie-ready"
    echo "wine: prefix $WINEPREFIX ready ($(( $(date +%s) - start )) s)" >&2
fi
exec wine "$@"
