//! `bogie pack`: build the FMU binaries of the checkout for every platform, pack each
//! FMU, and the monitoring system as an SSP package.

use crate::fmu::{model_identifier, pack_one, resources_of, FMUS};
use crate::platforms::{self, Edition, Platform};
use crate::shipped::shipped_reference;
use crate::workspace::Workspace;
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What to pack.
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// Output folder (default: <target>/fmu).
    pub out: Option<PathBuf>,
    /// Use already built binaries instead of building them.
    pub no_build: bool,
    /// Ship this reference file in CccDetector.fmu instead of the default one.
    pub reference: Option<PathBuf>,
    /// The platforms each .fmu carries, comma-separated.
    pub platforms: String,
    /// Further crates to build with the same cross toolchains (not packed).
    pub also: Vec<String>,
    /// Programs to build for win64 as well.
    pub win64_bins: Vec<String>,
}

/// Packs the FMUs of the checkout `ws` (printing what it builds and packs).
pub fn pack(ws: &Workspace, args: &Options) -> Result<()> {
    let root = &ws.root;
    let out = args.out.clone().unwrap_or_else(|| ws.fmu_dir());
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let t0 = Instant::now();
    let plats = platforms::parse_list(&args.platforms)?;
    if !args.no_build {
        platforms::preflight(ws, &plats)?;
        let mut crates: Vec<(String, String)> = Vec::new();
        for (krate, xml, _) in FMUS {
            crates.push((krate.to_string(), model_identifier(&root.join(xml))?));
        }
        crates.extend(args.also.iter().map(|k| (k.clone(), k.clone())));
        let crates: Vec<(&str, &str)> = crates.iter().map(|(k, i)| (k.as_str(), i.as_str())).collect();
        for &p in &plats {
            let secs = platforms::build(ws, p, &crates, "--lib")?;
            println!("built {} ({}) in {secs:.1} s", p.name(), p.cargo_target());
        }
        if !args.win64_bins.is_empty() {
            let bins: Vec<(&str, &str)> = args.win64_bins.iter().map(|b| (b.as_str(), b.as_str())).collect();
            let secs = platforms::build(ws, Platform::Win64, &bins, "--bins")?;
            println!("built {} for win64 in {secs:.1} s", args.win64_bins.join(", "));
        }
    }
    let t_build = t0.elapsed();
    // The FMI 2.0 FMUs in `out`, their FMI 3.0 editions (the same binaries) in `out/fmi3`.
    let out3 = out.join("fmi3");
    std::fs::create_dir_all(&out3).with_context(|| format!("creating {}", out3.display()))?;
    for ((krate, xml, doc), edition) in
        FMUS.iter().map(|f| (f, Edition::Fmi2)).chain(FMUS.iter().map(|f| (f, Edition::Fmi3)))
    {
        let t1 = Instant::now();
        let mut resources = resources_of(&root.join(krate))?;
        if let (Some(r), "fmu-detector") = (&args.reference, *krate) {
            let (name, bytes) = shipped_reference(r)?;
            resources.retain(|(n, _)| *n != name);
            resources.push((name, bytes));
        }
        let dir = if edition == Edition::Fmi2 { &out } else { &out3 };
        // FMI 2.0 has no names for the ARM platforms: its archives carry the others.
        let plats: Vec<Platform> = plats.iter().copied().filter(|p| edition == Edition::Fmi3 || p.in_fmi2()).collect();
        if plats.is_empty() {
            println!("not packing the FMI 2.0 {krate}: none of the platforms has an FMI 2.0 name");
            continue;
        }
        let path = pack_one(&ws.target, krate, &root.join(xml), &root.join(doc), dir, &plats, &resources, edition)?;
        let size = std::fs::metadata(&path)?.len();
        println!(
            "packed {} ({:.1} KiB, {}) in {:.2} s (+ build {:.1} s)",
            path.display(),
            size as f64 / 1024.0,
            plats
                .iter()
                .map(|p| if edition == Edition::Fmi2 { p.name() } else { p.fmi3_name() })
                .collect::<Vec<_>>()
                .join(", "),
            t1.elapsed().as_secs_f64(),
            t_build.as_secs_f64()
        );
    }
    // The monitoring system and the whole vehicle as SSP 1.0 packages: the FMUs, their
    // connections and start values, for any SSP-capable master.
    let speed = bogie_core::variables::start::V;
    for (file, system) in [
        ("BogieMonitoring.ssp", monitoring::ssd::monitoring_system(speed)),
        ("WholeVehicle.ssp", monitoring::ssd::whole_vehicle_system(speed)),
    ] {
        let ssp_path = out.join(file);
        let missing: Vec<_> = system
            .components
            .iter()
            .map(|c| out.join(Path::new(&c.source).file_name().unwrap()))
            .filter(|p| !p.exists())
            .collect();
        if missing.is_empty() {
            cosim::ssp::write(&ssp_path, &system, &out)?;
            println!("packed {} (SystemStructure.ssd + its FMUs)", ssp_path.display());
        } else {
            println!("not packing {}: {} missing", ssp_path.display(), missing[0].display());
        }
    }
    Ok(())
}
