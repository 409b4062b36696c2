//! The bogie monitoring system's workflows, under the `bogie` command.
//!
//! The system: BogieTrack (the bogie-track model) drives CccDetector (the damper-fault
//! detector) with the two bogie-frame accelerations.
//!
//! - In the FMI master ([`system_run`]): the system of its SSD ([`ssd`]) or of any SSP
//!   package run with a [`system_run::Scenario`] (speed, failures, start values, timed
//!   changes); its verdict and plots ([`run_report`]); the paper's Table 2 and Fig. 8
//!   ([`paper`]).
//! - In process: the vehicle and detector a run has ([`setup`]); one record
//!   ([`run_spec`]) simulated ([`in_process`]) with the nuisances of a record in
//!   service ([`nuisance`]: sensor noise and wheel lines, speed profile, speed error,
//!   gains, rail joints, sensor faults);
//!   the detector over it ([`detect`], also over measured recordings,
//!   [`recording`]); a study run's outcome ([`outcome`]) for the damper conditions
//!   ([`conditions`]); the study grid ([`study`]) through the in-process runner of the
//!   sweep engine ([`study_runner`]); calibration of a detector reference
//!   ([`calibrate`]) and the shipped references ([`reference`]).
//! - The SSP runner of the sweep engine ([`ssp_runner`]).
//! - SVG figures ([`plot`]; the dampers' condition over time: [`severity_plot`]).
//!
//! Nothing here needs the source checkout: the shipped references are compiled in.

pub mod calibrate;
pub mod conditions;
pub mod detect;
pub mod in_process;
pub mod nuisance;
pub mod outcome;
pub mod paper;
pub mod plot;
pub mod recording;
pub mod reference;
pub mod run_report;
pub mod run_spec;
pub mod setup;
pub mod severity_plot;
pub mod ssd;
pub mod ssp_runner;
pub mod study;
pub mod study_runner;
pub mod system_run;

/// The monitoring system's communication step, s: the step of its SSD and the
/// default of every run: BogieTrack's DefaultExperiment `stepSize` (1/2048 s), generated
/// from its model description.
pub const DEFAULT_STEP: f64 = bogie_core::variables::DEFAULT_STEP;

/// The sample rate of [`DEFAULT_STEP`], Hz (the in-process runs and the detector's
/// input rate).
pub const SAMPLE_RATE: f64 = 1.0 / DEFAULT_STEP;

/// The journal of a sweep of this command (`DIR/runs.tsv`'s first field).
pub const JOURNAL_MAGIC: &str = "#bogie-sweep-journal-1";
