#!/usr/bin/env bash
# Linker for the darwin64 and aarch64-darwin FMU dylibs (set by tools/packaging/src/platforms.rs): rust-lld as ld64,
# because zig's Mach-O linker ignores -exported_symbols_list and would export every
# Rust symbol. From rustc's export list only the fmi2* and fmi3* functions are kept; the install
# name is @rpath/<modelIdentifier>.dylib (BOGIE_DARWIN_INSTALL_NAMES maps
# libfmu_x.dylib=Model.dylib); libSystem's stubs come from BOGIE_DARWIN_SDK.
set -euo pipefail
args=()
out=""
prev=""
for a in "$@"; do
    if [ "$prev" = "-exported_symbols_list" ]; then
        grep -E '^_?fmi[23]' "$a" > "$a.fmi" || true
        a="$a.fmi"
    fi
    [ "$prev" = "-o" ] && out="$a"
    args+=("$a")
    prev="$a"
done
extra=()
if [ -n "$out" ]; then
    base="$(basename "$out")"
    IFS=',' read -ra map <<< "${BOGIE_DARWIN_INSTALL_NAMES:-}"
    for m in "${map[@]}"; do
        if [ "${m%%=*}" = "$base" ]; then
            extra+=(-install_name "@rpath/${m#*=}" -compatibility_version 1.0 -current_version 1.0)
        fi
    done
fi
exec "${BOGIE_RUST_LLD:?BOGIE_RUST_LLD: path of rust-lld}" "${args[@]}" -L"${BOGIE_DARWIN_SDK:?}" "${extra[@]}"
