//! One study run: a simulated record, the detector over it, and what it gave.

use crate::detect::detect;
use crate::in_process::simulate;
use crate::run_spec::RunSpec;
use crate::setup::Setup;
use anyhow::Result;
use detector_core::reference::Reference;
use detector_core::{Config, Output};
use std::sync::Arc;

/// What one study run gave.
#[derive(Clone, Debug, Default)]
pub struct Outcome {
    /// Fault at the end of the run, and the suspect axle then.
    pub fault: bool,
    pub axle: i32,
    pub bare: bool,
    /// A fault at any window after learning (for healthy runs: a false alarm).
    pub any_fault: bool,
    pub any_bare: bool,
    /// First window end (s) with the fault and the right axle, at or after the onset.
    pub alarm: Option<f64>,
    pub windows: Vec<Output>,
}

/// Runs one record and the detector over it.
pub fn run_one(
    setup: &Setup,
    cfg: Config,
    reference: Option<Arc<Reference>>,
    spec: &RunSpec,
    want: i32,
) -> Result<Outcome> {
    let (a1, a2) = simulate(setup, spec)?;
    let outs = detect(cfg, spec.fs, reference, &a1, &a2, spec.speed_kmh / 3.6)?;
    let monitored: Vec<&Output> = outs.iter().filter(|o| !o.learning).collect();
    let last = monitored.last();
    Ok(Outcome {
        fault: last.is_some_and(|o| o.verdict.fault),
        axle: last.map_or(0, |o| o.verdict.suspect_axle),
        bare: last.is_some_and(|o| o.verdict.fault_bare),
        any_fault: monitored.iter().any(|o| o.verdict.fault),
        any_bare: monitored.iter().any(|o| o.verdict.fault_bare),
        alarm: monitored
            .iter()
            .find(|o| o.verdict.fault && o.verdict.suspect_axle == want && o.window_end >= spec.onset)
            .map(|o| o.window_end),
        windows: outs,
    })
}
