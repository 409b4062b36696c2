//! `bogie calibrate`: a reference file for the user's own vehicle and track, from the
//! model or from healthy recordings ([`monitoring::calibrate`]).
//!
//! `--fmu OUT.fmu` also writes a CccDetector.fmu with the reference as its shipped one.

use anyhow::{Context, Result};
use monitoring::calibrate::{calibrate, Options};
use std::path::PathBuf;

#[derive(clap::Args, Clone, Debug)]
pub struct CalibrateArgs {
    #[command(flatten)]
    pub vehicle: crate::setup_args::SetupArgs,
    /// Speeds of the reference rows, km/h (each covers ± half the spacing).
    #[arg(long, value_delimiter = ',', default_value = "60,70,80,90,100,110,120,130,140,150,160,170,180,190,200")]
    pub speeds: Vec<f64>,
    /// Failure degrees of the signature grid (ascending, in (0, 1]; every pair of
    /// ({0} ∪ degrees)² but (0, 0) is simulated). Every 0.1 by default: at some speeds a
    /// feature (the correlation peak's lag) jumps between two degrees and a coarser grid
    /// interpolates across the jump. Fewer make a faster calibration and a smaller file.
    #[arg(long, value_delimiter = ',', default_value = "0.15,0.25,0.35,0.45,0.55,0.65,0.75,0.85,0.95,1")]
    pub degrees: Vec<f64>,
    /// Healthy track seeds per speed (failures: a fifth of them, at least 3).
    #[arg(long, default_value_t = 16)]
    pub seeds: u32,
    /// First track seed (the study uses 1 … 5: keep calibration seeds apart).
    #[arg(long, default_value_t = 101)]
    pub first_seed: i32,
    /// Record length per run, s.
    #[arg(long, default_value_t = 30.0)]
    pub duration: f64,
    /// Sample rate of the simulation, Hz.
    #[arg(long, default_value_t = monitoring::SAMPLE_RATE)]
    pub fs: f64,
    /// No sensor noise and wheel lines (for a detector with filter = false on clean
    /// simulated signals).
    #[arg(long)]
    pub clean: bool,
    /// Healthy recordings (CSV) instead of the model's healthy runs.
    #[arg(long, num_args = 1..)]
    pub healthy: Vec<PathBuf>,
    /// Column names in the recordings: time,a1,a2[,V] (e.g. time,bogie.a_b1,bogie.a_b2).
    #[arg(long, default_value = "time,a1,a2,V")]
    pub columns: String,
    /// Constant speed of the recordings, km/h (when they have no V column).
    #[arg(long)]
    pub speed: Option<f64>,
    /// Units of a1, a2 in the recordings: m/s2 or g.
    #[arg(long, default_value = "m/s2")]
    pub units: String,
    /// With --healthy: where the failure signatures come from: "model" (the BogieTrack
    /// model of the --set/--ssv vehicle; the default when one is given) or "rule" (the
    /// vehicle-independent rule; the default without vehicle parameters).
    #[arg(long)]
    pub signatures: Option<String>,
    /// The model's runs on jointed track (a 1 − cos dip 1 m long and 2 mm deep every
    /// 25 m, as `bogie study --joints`): a reference for a jointed line.
    #[arg(long)]
    pub joints: bool,
    /// Leave out speed bins with too little data instead of refusing.
    #[arg(long)]
    pub skip_short: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// The reference file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write a CccDetector.fmu with this reference shipped inside.
    #[arg(long)]
    pub fmu: Option<PathBuf>,
}

pub fn run(a: &CalibrateArgs) -> Result<()> {
    let setup = a.vehicle.setup()?;
    let t0 = std::time::Instant::now();
    let options = Options {
        speeds: a.speeds.clone(),
        degrees: a.degrees.clone(),
        seeds: a.seeds,
        first_seed: a.first_seed,
        duration: a.duration,
        fs: a.fs,
        clean: a.clean,
        healthy: a.healthy.clone(),
        columns: a.columns.clone(),
        speed: a.speed,
        units: a.units.clone(),
        signatures: a.signatures.clone(),
        joints: a.joints,
        skip_short: a.skip_short,
        jobs: a.jobs,
    };
    let reference = calibrate(&options, &setup)?;
    let text = reference.to_toml();
    std::fs::write(&a.out, &text).with_context(|| format!("writing {}", a.out.display()))?;
    let (lo, hi) = reference.speed_range();
    println!(
        "wrote {} ({:?} reference, {:?} signatures, {} speeds, {:.0}–{:.0} km/h) in {:.1} s",
        a.out.display(),
        reference.file.source,
        reference.file.signatures,
        reference.file.speed.len(),
        lo * 3.6,
        hi * 3.6,
        t0.elapsed().as_secs_f64()
    );
    if let Some(fmu) = &a.fmu {
        let src = packaging::Workspace::need("bogie calibrate --fmu")?.fmu_dir().join("CccDetector.fmu");
        packaging::shipped::detector_with_reference(&src, &a.out, fmu)?;
        println!("wrote {} (CccDetector with this reference shipped)", fmu.display());
    }
    Ok(())
}
