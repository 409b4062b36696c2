//! The cross-correlation damper-fault detector of Dumitriu (2019) in plain Rust: the
//! detector behind `CccDetector.fmu`, `bogie detect` and `bogie study`.
//!
//! - [`bandpass`]: speed-tracking Butterworth band-pass (biquad sections), the same on
//!   both channels;
//! - [`window`]: ring buffers and sliding sums over the window, O(lags/D) per sample
//!   (products every D-th sample after the band-pass, `sum_rate`);
//! - [`ccc`]: the CCC at τ = −2a_b/V (fractional lag) and the peak search
//!   (docs/detector.md, "The CCC at the wheelbase lag");
//! - [`verdict`]: features, scores against the healthy reference, alarm, suspect axle,
//!   and the bare fixed-limit method;
//! - [`reference`]: the reference file (healthy statistics and failure signatures by
//!   speed; written by `bogie calibrate` or learned online);
//! - [`severity`]: how much damping is left (the failure degrees fitted to the
//!   signatures over the recent windows), its uncertainty and its trend;
//! - [`learn`]: healthy statistics from windows, by speed bin (learning, calibration);
//! - [`detector`]: all of it, one sample at a time;
//! - [`wheel_line`]: where the wheel's out-of-roundness line is (the notch follows it);
//! - [`grid`]: the detector's own sample grid under any master's step sizes;
//! - [`variables`]: the interface generated at build time from
//!   `modelDescription/CccDetector.xml`: value references, start values, and the
//!   `Params`, `Inputs` and `Outputs` structs with `Params::DEFAULT` from the XML.
//!
//! This crate knows nothing of FMI: no C API, no instance life cycle, no logger, no
//! resource URIs. The FMU (`fmu-detector/fmu`) adapts it to the plumbing of `fmi2-slave`.

pub mod bandpass;
pub mod ccc;
pub mod detector;
pub mod distance_sums;
pub mod grid;
pub mod health;
pub mod learn;
pub mod reference;
pub mod resample;
pub mod severity;
pub mod speed_scale;
#[cfg(test)]
mod test_rng;
pub mod verdict;
pub mod wheel_line;
pub mod window;

pub mod variables {
    include!(concat!(env!("OUT_DIR"), "/variables.rs"));
}

pub use detector::{Config, Detector, LearningState, Output, SavedState};
pub use variables::{Inputs, Outputs, Params};
