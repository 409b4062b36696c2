//! The options of a record in service (`bogie study`, `bogie record`): the nuisance
//! axes of [`monitoring::run_spec::Axes`] ([`monitoring::nuisance`] says what each does).

use anyhow::{bail, Result};
use monitoring::run_spec::{Axes, RunSpec};

/// The nuisances of a record in service. In `bogie study` each list is an axis (every
/// combination is run); `bogie record` takes one value of each.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct NuisanceArgs {
    /// Speed profile, m/s² (comma separated): accelerating (> 0) or braking (< 0) from
    /// the run's speed, bouncing between 80 and 160 km/h; 0: constant speed.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true, value_name = "A")]
    pub accel: Vec<f64>,
    /// Error of the detector's speed input (comma separated): it is told (1 + E)·V,
    /// e.g. 0.05 for 5 % high; the bogie runs at V.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true, value_name = "E")]
    pub speed_error: Vec<f64>,
    /// Gains of the two channels, G1/G2 (comma separated), e.g. 1.1/1.
    #[arg(long, value_delimiter = ',', value_name = "G1/G2")]
    pub gain: Vec<String>,
    /// Jointed track: a 1 − cos dip 1 m long and 2 mm deep every 25 m.
    #[arg(long)]
    pub joints: bool,
    /// Sensor noise σ, m/s² (default 0.1).
    #[arg(long, value_name = "SD", conflicts_with = "clean")]
    pub noise: Option<f64>,
    /// Sensor faults KIND:CHANNEL[@START[..END]] (comma separated; `+` joins faults at
    /// once): KIND dead, stuck, clip, spikes, burst, gainF (the reading times F: gain0.5,
    /// gain2), nan; CHANNEL 1 or 2 (a1, a2); START s (default 12), END s (default: the
    /// end of the run). E.g. dead:1, spikes:2@8..16, gain2:1+nan:2.
    #[arg(long, value_delimiter = ',', value_name = "KIND:CHANNEL")]
    pub sensor_fault: Vec<String>,
}

impl NuisanceArgs {
    pub fn axes(&self) -> Result<Axes> {
        Axes::parse(&self.accel, &self.speed_error, &self.gain, self.joints, self.noise, &self.sensor_fault)
    }

    /// The records of the axes from `base` (the study's variants).
    pub fn records(&self, base: &RunSpec) -> Result<Vec<RunSpec>> {
        self.axes()?.records(base)
    }

    /// The one record of `bogie record`: at most one value of each.
    pub fn record(&self, base: &RunSpec) -> Result<RunSpec> {
        let mut r = self.records(base)?;
        if r.len() != 1 {
            bail!("bogie record writes one record: give at most one value of --accel, --speed-error, --gain and --sensor-fault (`+` joins faults at once)");
        }
        Ok(r.remove(0))
    }
}
