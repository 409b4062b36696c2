//! One study run: a simulated record, the detector over it, and what it gave.

use crate::detect::{detect, Detection};
use crate::in_process::simulate;
use crate::nuisance::expected_sensor_fault;
use crate::run_spec::RunSpec;
use crate::setup::Setup;
use anyhow::Result;
use detector_core::reference::Reference;
use detector_core::severity::Estimate;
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
    /// The first evaluation at or after the first sensor fault's start that named a
    /// faulty sensor: (window end in s, `sensor_fault`).
    pub sensor_first: Option<(f64, i32)>,
    /// A faulty sensor named before any sensor fault started (or in a run without).
    pub sensor_false: bool,
    /// `sensor_fault` at the last evaluation.
    pub sensor_last: i32,
    /// The severity at the last evaluation after learning (degrees −1: not defined).
    pub severity: Estimate,
}

/// Runs one record and the detector over it.
pub fn run_one(
    setup: &Setup,
    cfg: Config,
    reference: Option<Arc<Reference>>,
    spec: &RunSpec,
    want: i32,
) -> Result<Outcome> {
    let Detection { windows: outs, sensor } = detect(cfg, spec.fs, reference, &simulate(setup, spec)?)?;
    let (_, start) = expected_sensor_fault(&spec.faults);
    let monitored: Vec<&Output> = outs.iter().filter(|o| !o.learning).collect();
    let last = monitored.last();
    let severity = last.map(|o| o.severity).unwrap_or_default();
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
        sensor_first: sensor.iter().find(|(t, c)| *c != 0 && *t >= start).copied(),
        sensor_false: sensor.iter().any(|(t, c)| *c != 0 && *t < start),
        sensor_last: sensor.last().map_or(0, |s| s.1),
        severity,
    })
}
