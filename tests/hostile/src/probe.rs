//! The panic probe (`tests/panic-probe`): an FMU built with the same plumbing and the
//! same cross toolchains as the shipped ones, whose `fmi2DoStep` panics when x > 1.
//! [`check`] loads a build of it and verifies that the panic is stopped at the C
//! boundary: the call returns `fmi2Fatal` with the panic's text logged, later calls are
//! refused, and this process goes on (a panic escaping into C would abort it).
//! Used by `tests/suite/panic_probe.rs` (linux64, linked by zig with its own static
//! unwinder) and by `hostile probe FILE` (win64 under Wine).

use crate::fmu::{self, FATAL, OK, PLATFORM};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The probe built for this platform by `bogie pack --also panic-probe`.
pub fn default_binary() -> PathBuf {
    if let Some(p) = std::env::var_os("PANIC_PROBE") {
        return PathBuf::from(p);
    }
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../target")));
    if cfg!(windows) {
        target.join("x86_64-pc-windows-gnu/ship/panic_probe.dll")
    } else {
        target.join("x86_64-unknown-linux-gnu/ship/libpanic_probe.so")
    }
}

/// Packs `bin` as PanicProbe.fmu, loads it and makes it panic; what it logged.
pub fn check(bin: &Path) -> Result<String, String> {
    let bytes = std::fs::read(bin).map_err(|e| {
        format!("{}: {e} (build it: cargo run --release -p bogie -- pack --also panic-probe)", bin.display())
    })?;
    let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
    let fmu_path = dir.path().join("PanicProbe.fmu");
    {
        let mut z = zip::ZipWriter::new(std::fs::File::create(&fmu_path).map_err(|e| e.to_string())?);
        let o = zip::write::SimpleFileOptions::default();
        let io = |e: std::io::Error| e.to_string();
        z.start_file("modelDescription.xml", o).map_err(|e| e.to_string())?;
        z.write_all(include_bytes!("../../panic-probe/Probe.xml")).map_err(io)?;
        z.start_file(format!("binaries/{}/PanicProbe.{}", PLATFORM.0, PLATFORM.1), o).map_err(|e| e.to_string())?;
        z.write_all(&bytes).map_err(io)?;
        z.finish().map_err(|e| e.to_string())?;
    }
    let f = Arc::new(fmu::load(&fmu_path, None)?);
    let i = f.instantiate("probe", true).ok_or("the probe refused to instantiate")?;
    let expect = |what: &str, got: fmu::Status, want: fmu::Status| {
        if got == want {
            Ok(())
        } else {
            Err(format!("{what}: {} (expected {})", fmu::status_name(got), fmu::status_name(want)))
        }
    };
    expect("initialisation", i.init(), OK)?;
    expect("doStep with x = 0", i.step(0.0, 0.01), OK)?;
    expect("set x = 2", i.set_real(&[0], &[2.0]), OK)?;
    let before = i.rec.len();
    expect("a panicking doStep", i.step(0.01, 0.01), FATAL)?;
    let logged: Vec<String> = i.rec.since(before).into_iter().map(|m| m.text).collect();
    if !logged.iter().any(|t| t.contains("panic probe: x = 2 > 1")) {
        return Err(format!("the panic's text was not logged: {logged:?}"));
    }
    let st = i.step(0.02, 0.01);
    if st < fmu::ERROR {
        return Err(format!("a step after fmi2Fatal returned {}", fmu::status_name(st)));
    }
    Ok(logged.last().cloned().unwrap_or_default())
}
