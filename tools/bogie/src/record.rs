//! `bogie record`: a synthetic measurement. BogieTrack of the setup (`--set`, `--ssv`)
//! at a constant speed, with the nuisance of measured signals (sensor noise, wheel
//! out-of-roundness lines; `--clean` for none), written as the CSV that `bogie detect`
//! and `bogie calibrate --healthy` read: `time, a1, a2, V` (s, m/s², m/s²; m/s).

use crate::scenario::{simulate, RunSpec, SetupArgs};
use anyhow::{bail, Context, Result};
use std::io::Write;
use std::path::PathBuf;

#[derive(clap::Args, Clone, Debug)]
pub struct RecordArgs {
    #[command(flatten)]
    pub vehicle: SetupArgs,
    /// Speed, km/h.
    #[arg(long)]
    pub speed: f64,
    /// Failure degrees of the axle-1 and axle-2 dampers (0 .. 1).
    #[arg(long, default_value_t = 0.0)]
    pub d1: f64,
    #[arg(long, default_value_t = 0.0)]
    pub d2: f64,
    /// Time from which the failure degrees apply, s.
    #[arg(long, default_value_t = 0.0)]
    pub onset: f64,
    /// Track seed (the study uses 1 … 5, calibration 101 …).
    #[arg(long, default_value_t = 201)]
    pub seed: i32,
    /// Length, s.
    #[arg(long, default_value_t = 150.0)]
    pub duration: f64,
    /// Sample rate, Hz.
    #[arg(long, default_value_t = 2048.0)]
    pub fs: f64,
    /// No sensor noise and no wheel lines.
    #[arg(long)]
    pub clean: bool,
    /// The CSV to write.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(a: &RecordArgs) -> Result<()> {
    if !(a.speed > 0.0 && a.duration > 0.0 && a.fs > 0.0) {
        bail!("--speed, --duration and --fs must be positive");
    }
    for d in [a.d1, a.d2] {
        if !(0.0..=1.0).contains(&d) {
            bail!("failure degrees are in 0 ..= 1 (got {d})");
        }
    }
    let setup = a.vehicle.setup()?;
    let spec = RunSpec {
        speed_kmh: a.speed,
        d1: a.d1,
        d2: a.d2,
        onset: a.onset,
        seed: a.seed,
        duration: a.duration,
        fs: a.fs,
        nuisance: !a.clean,
    };
    let (a1, a2) = simulate(&setup, &spec)?;
    let f = std::fs::File::create(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let mut w = std::io::BufWriter::new(f);
    writeln!(w, "time,a1,a2,V")?;
    let v = a.speed / 3.6;
    for (i, (x, y)) in a1.iter().zip(&a2).enumerate() {
        writeln!(w, "{},{x:e},{y:e},{v}", i as f64 / a.fs)?;
    }
    w.flush()?;
    println!(
        "wrote {} ({} samples at {} Hz, {} km/h, seed {}, d = {}/{}{})",
        a.out.display(),
        a1.len(),
        a.fs,
        a.speed,
        a.seed,
        a.d1,
        a.d2,
        if a.clean { ", clean" } else { ", with sensor noise and wheel lines" }
    );
    Ok(())
}
