//! `bogie record`: a synthetic measurement. BogieTrack of the setup (`--set`, `--ssv`),
//! with the nuisance of measured signals (sensor noise, wheel out-of-roundness lines;
//! `--clean` for none) and those of a record in service (speed profile, speed error,
//! gains, joints, sensor faults: [`NuisanceArgs`]), written as the CSV that `bogie
//! detect` and `bogie calibrate --healthy` read: `time, a1, a2, V` (s, m/s², m/s²;
//! m/s) as the detector would see them (V the speed it is told).

use crate::nuisance_args::NuisanceArgs;
use crate::setup_args::SetupArgs;
use anyhow::{bail, Result};
use monitoring::in_process::simulate;
use monitoring::run_spec::RunSpec;
use std::path::PathBuf;

#[derive(clap::Args, Clone, Debug)]
pub struct RecordArgs {
    #[command(flatten)]
    pub vehicle: SetupArgs,
    /// Speed, km/h (at the start, with --accel).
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
    /// A wearing damper: the degrees grow linearly from 0 at the onset to --d1, --d2
    /// this many seconds later (0: a step at the onset).
    #[arg(long, default_value_t = 0.0)]
    pub ramp: f64,
    /// Track seed (the study uses 1 … 5, calibration 101 …).
    #[arg(long, default_value_t = 201)]
    pub seed: i32,
    /// Length, s.
    #[arg(long, default_value_t = 150.0)]
    pub duration: f64,
    /// Sample rate, Hz.
    #[arg(long, default_value_t = monitoring::SAMPLE_RATE)]
    pub fs: f64,
    /// No sensor noise and no wheel lines.
    #[arg(long)]
    pub clean: bool,
    #[command(flatten)]
    pub nuisance: NuisanceArgs,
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
    let base = RunSpec {
        speed_kmh: a.speed,
        d1: a.d1,
        d2: a.d2,
        onset: a.onset,
        ramp: a.ramp,
        seed: a.seed,
        duration: a.duration,
        fs: a.fs,
        nuisance: !a.clean,
        ..RunSpec::default()
    };
    let spec = a.nuisance.record(&base)?;
    let s = simulate(&setup, &spec)?;
    monitoring::recording::write(&a.out, &s.a1, &s.a2, &s.v, a.fs)?;
    println!(
        "wrote {} ({} samples at {} Hz, {} km/h, seed {}, d = {}/{}{}{})",
        a.out.display(),
        s.a1.len(),
        a.fs,
        a.speed,
        a.seed,
        a.d1,
        a.d2,
        if a.clean { ", clean" } else { ", with sensor noise and wheel lines" },
        if spec.in_service() { format!("; in service: {}", spec.nuisance_label()) } else { String::new() }
    );
    Ok(())
}
