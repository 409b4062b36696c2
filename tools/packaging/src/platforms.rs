//! The platforms every `.fmu` carries a binary for, how `bogie pack` builds each one,
//! and what it checks in the result before packing it.
//!
//! | FMI platform | Rust target | built with | binary |
//! |---|---|---|---|
//! | `linux64` | `x86_64-unknown-linux-gnu.2.17` | `cargo zigbuild` (glibc ≥ 2.17, the manylinux2014 baseline) | `<id>.so` |
//! | `win64` | `x86_64-pc-windows-gnu` | cargo, MinGW-w64 linker, `crt-static` | `<id>.dll` |
//! | `darwin64` | `x86_64-apple-darwin` | `cargo zigbuild` (C parts) + `rust-lld` (ld64), macOS ≥ 11.0 | `<id>.dylib` |
//! | `aarch64-linux` | `aarch64-unknown-linux-gnu.2.17` | `cargo zigbuild` (glibc ≥ 2.17) | `<id>.so` |
//! | `aarch64-darwin` | `aarch64-apple-darwin` | as darwin64 (arm64), macOS ≥ 11.0 | `<id>.dylib` |
//!
//! The first three are FMI 2.0's platforms (`linux64` …) and FMI 3.0's (`x86_64-linux`
//! …). FMI 2.0 has no name for the two ARM ones: only the FMI 3.0 editions carry them.
//!
//! The tools: `cargo-zigbuild` and `ziglang` from PyPI live in a virtualenv *outside*
//! the workspace (`BOGIE_ZIG_VENV`, default `~/.cache/bogie-zig`): zig reports its lib
//! dir relative to the working folder, and bindgen in fmi-sys then fails with
//! `'stddef.h' file not found` when the folder is inside the workspace. `tools/setup.sh`
//! installs everything; a missing piece is one error line saying how to install it,
//! never a package with fewer platforms.
//!
//! darwin64 links with rust-lld rather than zig's Mach-O linker, which ignores
//! `-exported_symbols_list` (every Rust symbol would be exported): `tools/darwin-ld.sh`
//! keeps only the `fmi2*` and `fmi3*` symbols of rustc's export list and sets the install name
//! `@rpath/<id>.dylib`; libSystem comes from zig's `libSystem.tbd`.

use crate::workspace::Workspace;
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// Which FMI version an archive is for: one binary per platform serves both (it
/// exports the fmi2* and the fmi3* functions); the model description and the binaries'
/// folder names differ.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Edition {
    Fmi2,
    Fmi3,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Platform {
    Linux64,
    Win64,
    Darwin64,
    Aarch64Linux,
    Aarch64Darwin,
}

/// The oldest glibc the linux64 binaries load with.
pub const GLIBC_MIN: (u32, u32) = (2, 17);
/// macOS the darwin64 binaries are built for.
pub const MACOS_MIN: &str = "11.0";
const ZIG_VERSION: &str = "0.17.0";
const ZIGBUILD_VERSION: &str = "0.24.1";

impl Platform {
    /// Every platform, in the order `bogie pack` builds them.
    pub const ALL: [Platform; 5] =
        [Platform::Linux64, Platform::Win64, Platform::Darwin64, Platform::Aarch64Linux, Platform::Aarch64Darwin];

    /// The name `--platforms` takes: FMI 2.0's where it has one, FMI 3.0's otherwise.
    pub fn name(self) -> &'static str {
        match self {
            Platform::Linux64 => "linux64",
            Platform::Win64 => "win64",
            Platform::Darwin64 => "darwin64",
            Platform::Aarch64Linux => "aarch64-linux",
            Platform::Aarch64Darwin => "aarch64-darwin",
        }
    }

    /// Whether FMI 2.0 has a name for the platform (its archives carry only those).
    pub fn in_fmi2(self) -> bool {
        matches!(self, Platform::Linux64 | Platform::Win64 | Platform::Darwin64)
    }

    /// A Linux platform (an ELF shared object, built with zig for glibc 2.17).
    pub fn is_linux(self) -> bool {
        matches!(self, Platform::Linux64 | Platform::Aarch64Linux)
    }

    /// A macOS platform (a Mach-O dylib linked by rust-lld, tools/darwin-ld.sh).
    pub fn is_darwin(self) -> bool {
        matches!(self, Platform::Darwin64 | Platform::Aarch64Darwin)
    }

    /// The `--target` given to cargo (zigbuild's glibc suffix included).
    pub fn cargo_target(self) -> &'static str {
        match self {
            Platform::Linux64 => "x86_64-unknown-linux-gnu.2.17",
            Platform::Win64 => "x86_64-pc-windows-gnu",
            Platform::Darwin64 => "x86_64-apple-darwin",
            Platform::Aarch64Linux => "aarch64-unknown-linux-gnu.2.17",
            Platform::Aarch64Darwin => "aarch64-apple-darwin",
        }
    }

    /// The rustc target (what `rustup target add` takes, and the target folder's name).
    pub fn rust_target(self) -> &'static str {
        self.cargo_target().split_once(".2").map_or(self.cargo_target(), |(t, _)| t)
    }

    pub fn parse(s: &str) -> Result<Platform> {
        Ok(match s {
            "linux64" => Platform::Linux64,
            "win64" => Platform::Win64,
            "darwin64" => Platform::Darwin64,
            "aarch64-linux" => Platform::Aarch64Linux,
            "aarch64-darwin" => Platform::Aarch64Darwin,
            _ => bail!("unknown platform '{s}' (linux64, win64, darwin64, aarch64-linux, aarch64-darwin)"),
        })
    }

    /// FMI 3.0's platform tuple (`<arch>-<os>`) for the same binary.
    pub fn fmi3_name(self) -> &'static str {
        match self {
            Platform::Linux64 => "x86_64-linux",
            Platform::Win64 => "x86_64-windows",
            Platform::Darwin64 => "x86_64-darwin",
            Platform::Aarch64Linux => "aarch64-linux",
            Platform::Aarch64Darwin => "aarch64-darwin",
        }
    }

    /// `binaries/<platform>/<id>.<ext>` inside an FMI 2.0 archive.
    pub fn archive_path(self, id: &str) -> String {
        self.archive_path_in(Edition::Fmi2, id)
    }

    /// `binaries/<platform>/<id>.<ext>` inside an archive of `edition` (FMI 3.0 names
    /// the folder by its platform tuple).
    pub fn archive_path_in(self, edition: Edition, id: &str) -> String {
        let ext = match self {
            Platform::Linux64 | Platform::Aarch64Linux => "so",
            Platform::Win64 => "dll",
            Platform::Darwin64 | Platform::Aarch64Darwin => "dylib",
        };
        let folder = match edition {
            Edition::Fmi2 => self.name(),
            Edition::Fmi3 => self.fmi3_name(),
        };
        format!("binaries/{folder}/{id}.{ext}")
    }

    /// Where cargo leaves the cdylib of `krate`.
    pub fn artifact(self, target: &Path, krate: &str) -> PathBuf {
        let stem = krate.replace('-', "_");
        let file = match self {
            Platform::Linux64 | Platform::Aarch64Linux => format!("lib{stem}.so"),
            Platform::Win64 => format!("{stem}.dll"),
            Platform::Darwin64 | Platform::Aarch64Darwin => format!("lib{stem}.dylib"),
        };
        target.join(self.rust_target()).join(SHIP_PROFILE).join(file)
    }
}

/// `linux64,win64` → platforms, in the order given, without repeats.
pub fn parse_list(s: &str) -> Result<Vec<Platform>> {
    let mut v = Vec::new();
    for p in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let p = Platform::parse(p)?;
        if !v.contains(&p) {
            v.push(p);
        }
    }
    if v.is_empty() {
        bail!("--platforms: no platform given (linux64, win64, darwin64, aarch64-linux, aarch64-darwin)");
    }
    Ok(v)
}

fn zig_venv() -> PathBuf {
    std::env::var_os("BOGIE_ZIG_VENV").map(PathBuf::from).unwrap_or_else(|| {
        PathBuf::from(std::env::var_os("HOME").unwrap_or_else(|| "/root".into())).join(".cache/bogie-zig")
    })
}

fn zig_install_hint() -> String {
    let v = zig_venv();
    format!(
        "python3 -m venv {0} && {0}/bin/pip install ziglang=={ZIG_VERSION} cargo-zigbuild=={ZIGBUILD_VERSION} (or run tools/setup.sh)",
        v.display()
    )
}

fn installed_targets() -> Vec<String> {
    Command::new("rustup")
        .args(["target", "list", "--installed"])
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).lines().map(str::to_string).collect())
        .unwrap_or_default()
}

fn on_path(exe: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(exe).is_file()))
}

/// libclang's own header folder (bindgen needs it for the MinGW headers' intrinsics).
fn clang_include() -> Option<PathBuf> {
    let mut found: Vec<PathBuf> = std::fs::read_dir("/usr/lib")
        .ok()?
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("llvm-"))
        .flat_map(|e| std::fs::read_dir(e.path().join("lib/clang")).into_iter().flatten().flatten())
        .map(|e| e.path().join("include"))
        .filter(|p| p.join("stddef.h").is_file())
        .collect();
    found.sort();
    found.pop()
}

fn rust_lld() -> Result<PathBuf> {
    let out = Command::new("rustc").args(["--print", "sysroot"]).output().context("running rustc --print sysroot")?;
    let sysroot = String::from_utf8_lossy(&out.stdout).trim().to_string();
    let host = Command::new("rustc").arg("-vV").output().context("running rustc -vV")?;
    let host = String::from_utf8_lossy(&host.stdout)
        .lines()
        .find_map(|l| l.strip_prefix("host: ").map(str::to_string))
        .unwrap_or_default();
    let lld = Path::new(&sysroot).join("lib/rustlib").join(host).join("bin/rust-lld");
    if !lld.is_file() {
        bail!(
            "darwin64: rust-lld not found at {} (rustup component add rust-std, or reinstall the toolchain)",
            lld.display()
        );
    }
    Ok(lld)
}

/// Checks that every tool a platform needs is there; one line naming what is missing
/// and how to install it otherwise.
pub fn preflight(ws: &Workspace, platforms: &[Platform]) -> Result<()> {
    let targets = installed_targets();
    for &p in platforms {
        if !targets.iter().any(|t| t == p.rust_target()) {
            bail!(
                "{}: Rust target {} is not installed: rustup target add {}",
                p.name(),
                p.rust_target(),
                p.rust_target()
            );
        }
        match p {
            Platform::Linux64 | Platform::Darwin64 | Platform::Aarch64Linux | Platform::Aarch64Darwin => {
                if !zig_venv().join("bin/cargo-zigbuild").is_file() || !zig_venv().join("bin/python-zig").is_file() {
                    bail!(
                        "{}: cargo-zigbuild and zig not found in {}: {}",
                        p.name(),
                        zig_venv().display(),
                        zig_install_hint()
                    );
                }
                let root = &ws.root;
                if zig_venv().starts_with(root) {
                    bail!("{}: the zig virtualenv {} must be outside the workspace (bindgen fails with 'stddef.h' file not found): set BOGIE_ZIG_VENV", p.name(), zig_venv().display());
                }
            }
            Platform::Win64 => {
                if !on_path("x86_64-w64-mingw32-gcc") {
                    bail!("win64: the MinGW-w64 linker x86_64-w64-mingw32-gcc is missing: apt-get install gcc-mingw-w64-x86-64");
                }
                if clang_include().is_none() {
                    bail!("win64: libclang's include folder (/usr/lib/llvm-*/lib/clang/*/include) is missing: apt-get install libclang-dev");
                }
            }
        }
    }
    Ok(())
}

/// Environment for building `p`: tool paths and the per-target flags. Target-specific
/// variables only, so the host build (and its cache) is untouched.
fn configure(ws: &Workspace, p: Platform, cmd: &mut Command) -> Result<()> {
    match p {
        Platform::Linux64 | Platform::Aarch64Linux => {}
        Platform::Win64 => {
            let inc = clang_include().context("libclang include folder")?;
            cmd.env("BINDGEN_EXTRA_CLANG_ARGS_x86_64_pc_windows_gnu", format!("-I{}", inc.display()));
            cmd.env("CARGO_TARGET_X86_64_PC_WINDOWS_GNU_LINKER", "x86_64-w64-mingw32-gcc");
            // Static libgcc and winpthread: the DLL needs only Windows' own DLLs.
            cmd.env("CARGO_TARGET_X86_64_PC_WINDOWS_GNU_RUSTFLAGS", "-C target-feature=+crt-static");
        }
        Platform::Darwin64 | Platform::Aarch64Darwin => {
            let sdk = darwin_sdk(ws)?;
            let ld = ws.root.join("tools/darwin-ld.sh");
            cmd.env("MACOSX_DEPLOYMENT_TARGET", MACOS_MIN);
            cmd.env("BOGIE_RUST_LLD", rust_lld()?);
            cmd.env("BOGIE_DARWIN_SDK", &sdk);
            let var = format!("CARGO_TARGET_{}_RUSTFLAGS", p.rust_target().to_uppercase().replace('-', "_"));
            cmd.env(var, format!("-C linker={} -C linker-flavor=ld64.lld", ld.display()));
        }
    }
    if p != Platform::Win64 {
        let bin = zig_venv().join("bin");
        let path = std::env::var_os("PATH").unwrap_or_default();
        let mut dirs = vec![bin];
        dirs.extend(std::env::split_paths(&path));
        cmd.env("PATH", std::env::join_paths(dirs)?);
    }
    Ok(())
}

/// The libSystem stubs for darwin64: zig's `libSystem.tbd`, without the `arm64e.x1`
/// targets that lld's TAPI reader refuses (the x86_64 symbols are untouched), as
/// libSystem, libc and libm (on macOS all three are libSystem).
fn darwin_sdk(ws: &Workspace) -> Result<PathBuf> {
    let out = Command::new(zig_venv().join("bin/python-zig"))
        .arg("env")
        .current_dir(zig_venv())
        .output()
        .context("running zig env")?;
    let env = String::from_utf8_lossy(&out.stdout);
    // `zig env` prints JSON (older) or ZON (newer): find the lib_dir value either way.
    let lib = env
        .lines()
        .find(|l| l.contains("lib_dir"))
        .and_then(|l| l.split('"').rev().nth(1).map(str::to_string))
        .context("zig env: no lib_dir")?;
    let lib = if Path::new(&lib).is_absolute() { PathBuf::from(lib) } else { zig_venv().join(lib) };
    let tbd = lib.join("libc/darwin/libSystem.tbd");
    let text = std::fs::read_to_string(&tbd).with_context(|| format!("reading {}", tbd.display()))?;
    let cleaned = drop_list_items(&text.replace("arm64e.x1-maccatalyst", "").replace("arm64e.x1-macos", ""));
    let dir = ws.target.join("darwin-sdk");
    std::fs::create_dir_all(&dir)?;
    for name in ["libSystem.tbd", "libc.tbd", "libm.tbd"] {
        std::fs::write(dir.join(name), &cleaned)?;
    }
    Ok(dir)
}

/// Removes the commas left dangling in `[a, , b, ]` lists once items were blanked out
/// (whitespace and line breaks between items are kept).
fn drop_list_items(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = String::with_capacity(s.len());
    for (i, ch) in s.char_indices() {
        if ch == ',' {
            let next = b[i + 1..].iter().find(|c| !c.is_ascii_whitespace());
            if matches!(next, Some(b',') | Some(b']')) {
                continue;
            }
        }
        out.push(ch);
    }
    out.replace("[ ,", "[ ").replace("[,", "[")
}

/// The cargo profile of the shipped binaries (Cargo.toml: release with thin LTO).
pub const SHIP_PROFILE: &str = "ship";

/// Builds the cdylibs (`kind` "--lib") or the programs ("--bins") of `crates` for `p`
/// ([`SHIP_PROFILE`]); returns the seconds taken. Each crate comes with the model
/// identifier its darwin64 install name carries.
pub fn build(ws: &Workspace, p: Platform, crates: &[(&str, &str)], kind: &str) -> Result<f64> {
    let t0 = Instant::now();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = Command::new(&cargo);
    cmd.current_dir(&ws.root);
    match p {
        Platform::Win64 => cmd.arg("build"),
        _ => cmd.arg("zigbuild"),
    };
    // Programs are test tools (run under Wine), built in a quicker profile.
    let profile = if kind == "--bins" { "wine-tools" } else { SHIP_PROFILE };
    cmd.args(["--profile", profile, kind, "--target", p.cargo_target()]);
    for (krate, _) in crates {
        cmd.args(["-p", krate]);
    }
    let names: Vec<String> =
        crates.iter().map(|(k, id)| format!("lib{}.dylib={id}.dylib", k.replace('-', "_"))).collect();
    cmd.env("BOGIE_DARWIN_INSTALL_NAMES", names.join(","));
    configure(ws, p, &mut cmd)?;
    let st = cmd.status().with_context(|| format!("running cargo for {}", p.name()))?;
    if !st.success() {
        bail!("{}: cargo build for {} failed", p.name(), p.cargo_target());
    }
    Ok(t0.elapsed().as_secs_f64())
}

/// What a packed binary links against, as the documentation reports it.
pub struct Linkage {
    /// Shared libraries / DLLs it needs.
    pub needed: Vec<String>,
    /// Linux: newest GLIBC_ symbol version; macOS: minimum macOS; win64: empty.
    pub min_version: String,
}

/// Shared libraries a linux64 binary may need: glibc's own and libgcc_s.
pub const ELF_ALLOWED_NEEDED: &[&str] = &[
    "libc.so.6",
    "libm.so.6",
    "libpthread.so.0",
    "libdl.so.2",
    "librt.so.1",
    "libgcc_s.so.1",
    "ld-linux-x86-64.so.2",
    "ld-linux-aarch64.so.1",
];
/// DLLs a win64 binary may import: Windows' own (no MinGW runtime DLLs).
pub const PE_ALLOWED: &[&str] = &[
    "kernel32.dll",
    "ntdll.dll",
    "msvcrt.dll",
    "userenv.dll",
    "ws2_32.dll",
    "bcryptprimitives.dll",
    "api-ms-win-core-synch-l1-2-0.dll",
    "advapi32.dll",
];

/// The inexact libm functions: a binary that imports one of these from the platform
/// would give results that depend on the C library it runs with. (Not listed, so
/// allowed: the exactly specified floor, ceil, trunc, round, fmod, sqrt, fma, ldexp;
/// and exp2, log2, which nalgebra's matrix exponential calls only to form 2^-s for an
/// integer s and to choose s by `ceil(log2(..))`.)
pub const INEXACT_MATH: &[&str] = &[
    "sin", "cos", "tan", "sincos", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "asinh", "acosh", "atanh",
    "exp", "expm1", "log", "log10", "log1p", "pow", "hypot", "cbrt", "erf", "erfc", "tgamma", "lgamma", "_hypot",
];

fn check_math(p: Platform, imports: &[String]) -> Result<()> {
    let bad: Vec<&String> = imports
        .iter()
        .filter(|s| INEXACT_MATH.contains(&s.trim_start_matches(if p.is_darwin() { "_" } else { "" })))
        .collect();
    if !bad.is_empty() {
        bail!(
            "{}: imports the platform's {bad:?}: results would depend on its C library (use the libm crate)",
            p.name()
        );
    }
    Ok(())
}

/// Checks one binary for `p`; what it links against.
pub fn check(p: Platform, bytes: &[u8], id: &str) -> Result<Linkage> {
    use goblin::Object;
    let obj = Object::parse(bytes).context("parsing the binary")?;
    match (p, obj) {
        (Platform::Linux64 | Platform::Aarch64Linux, Object::Elf(elf)) => {
            let (machine, arch) = match p {
                Platform::Linux64 => (goblin::elf::header::EM_X86_64, "an x86-64"),
                _ => (goblin::elf::header::EM_AARCH64, "an AArch64"),
            };
            if elf.header.e_machine != machine || elf.header.e_type != goblin::elf::header::ET_DYN {
                bail!("{}: not {arch} shared object", p.name());
            }
            let needed: Vec<String> = elf.libraries.iter().map(|s| s.to_string()).collect();
            let extra: Vec<&String> = needed.iter().filter(|n| !ELF_ALLOWED_NEEDED.contains(&n.as_str())).collect();
            if !extra.is_empty() {
                bail!("{}: needs {extra:?}: an FMU binary may only depend on glibc and libgcc_s", p.name());
            }
            let mut newest = (0u32, 0u32);
            if let Some(vn) = &elf.verneed {
                for need in vn.iter() {
                    for aux in need.iter() {
                        if let Some(v) = elf.dynstrtab.get_at(aux.vna_name).and_then(|n| n.strip_prefix("GLIBC_")) {
                            let mut it = v.split('.').map(|x| x.parse::<u32>().unwrap_or(0));
                            newest = newest.max((it.next().unwrap_or(0), it.next().unwrap_or(0)));
                        }
                    }
                }
            }
            if newest > GLIBC_MIN {
                bail!(
                    "{}: needs GLIBC_{}.{}, newer than {}.{}",
                    p.name(),
                    newest.0,
                    newest.1,
                    GLIBC_MIN.0,
                    GLIBC_MIN.1
                );
            }
            let imports: Vec<String> = elf
                .dynsyms
                .iter()
                .filter(|s| s.is_import())
                .filter_map(|s| elf.dynstrtab.get_at(s.st_name))
                .map(str::to_string)
                .collect();
            check_math(p, &imports)?;
            let exports: Vec<String> = elf
                .dynsyms
                .iter()
                .filter(|s| !s.is_import() && s.st_bind() == goblin::elf::sym::STB_GLOBAL)
                .filter_map(|s| elf.dynstrtab.get_at(s.st_name))
                .map(str::to_string)
                .collect();
            check_exports(p, exports, false)?;
            Ok(Linkage { needed, min_version: format!("GLIBC_{}.{}", newest.0, newest.1) })
        }
        (Platform::Win64, Object::PE(pe)) => {
            if !pe.is_lib || !pe.is_64 {
                bail!("win64: not a 64-bit DLL");
            }
            let needed: Vec<String> = pe.libraries.iter().map(|s| s.to_string()).collect();
            let extra: Vec<&String> =
                needed.iter().filter(|n| !PE_ALLOWED.contains(&n.to_ascii_lowercase().as_str())).collect();
            if !extra.is_empty() {
                bail!("win64: imports {extra:?}: the DLL may only depend on Windows' own DLLs");
            }
            let imports: Vec<String> = pe.imports.iter().map(|i| i.name.to_string()).collect();
            check_math(p, &imports)?;
            check_exports(p, pe.exports.iter().filter_map(|e| e.name).map(str::to_string).collect(), false)?;
            Ok(Linkage { needed, min_version: String::new() })
        }
        (Platform::Darwin64 | Platform::Aarch64Darwin, Object::Mach(goblin::mach::Mach::Binary(m))) => {
            use goblin::mach::constants::cputype::{CPU_TYPE_ARM64, CPU_TYPE_X86_64};
            let (cpu, arch) =
                if p == Platform::Darwin64 { (CPU_TYPE_X86_64, "x86_64") } else { (CPU_TYPE_ARM64, "arm64") };
            if m.header.filetype != goblin::mach::header::MH_DYLIB || m.header.cputype != cpu {
                bail!("{}: not an {arch} Mach-O dylib", p.name());
            }
            let libs: Vec<String> = m.libs.iter().skip(1).map(|s| s.to_string()).collect(); // libs[0] is "self"
            if libs != ["/usr/lib/libSystem.B.dylib"] {
                bail!("{}: depends on {libs:?}; only /usr/lib/libSystem.B.dylib is allowed", p.name());
            }
            let want = format!("@rpath/{id}.dylib");
            if m.name != Some(want.as_str()) {
                bail!("{}: install name {:?}, expected {want}", p.name(), m.name);
            }
            let imports: Vec<String> = m
                .imports()
                .with_context(|| format!("{}: bind info", p.name()))?
                .iter()
                .map(|i| i.name.to_string())
                .collect();
            check_math(p, &imports)?;
            let exports: Vec<String> = m
                .exports()
                .with_context(|| format!("{}: export trie", p.name()))?
                .into_iter()
                .map(|e| e.name)
                .collect();
            check_exports(p, exports, true)?;
            Ok(Linkage { needed: libs, min_version: format!("macOS {MACOS_MIN}") })
        }
        (p, _) => bail!("{}: not the binary format of this platform", p.name()),
    }
}

/// darwin64 (`only`): exports exactly the FMI functions; otherwise at least them.
fn check_exports(p: Platform, exports: Vec<String>, only: bool) -> Result<()> {
    let names: Vec<&str> = exports.iter().map(|e| e.strip_prefix('_').filter(|_| p.is_darwin()).unwrap_or(e)).collect();
    for f in [
        "fmi2Instantiate",
        "fmi2DoStep",
        "fmi2GetReal",
        "fmi2SetReal",
        "fmi2FreeInstance",
        "fmi2GetVersion",
        "fmi3InstantiateCoSimulation",
        "fmi3DoStep",
        "fmi3GetFloat64",
        "fmi3SetFloat64",
        "fmi3FreeInstance",
        "fmi3GetVersion",
    ] {
        if !names.contains(&f) {
            bail!("{}: does not export {f}", p.name());
        }
    }
    if only {
        let other: Vec<&&str> = names.iter().filter(|n| !n.starts_with("fmi2") && !n.starts_with("fmi3")).collect();
        if !other.is_empty() {
            bail!(
                "{}: exports {} symbols besides fmi2* and fmi3*, e.g. {:?}",
                p.name(),
                other.len(),
                &other[..other.len().min(3)]
            );
        }
    }
    Ok(())
}
