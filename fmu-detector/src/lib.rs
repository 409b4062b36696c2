//! CccDetector: the cross-correlation damper-fault detector of Dumitriu (2019) as a
//! plain-Rust library and an FMI 2.0 Co-Simulation FMU.
//!
//! - [`bandpass`]: speed-tracking Butterworth band-pass (biquad sections), the same on
//!   both channels;
//! - [`window`]: ring buffers and sliding sums over the window, O(lags/D) per sample
//!   (products every D-th sample after the band-pass, `sum_rate`);
//! - [`ccc`]: the CCC of SPEC §3 at τ = −2a_b/V (fractional lag) and the peak search;
//! - [`verdict`]: features, scores against the healthy reference, alarm, suspect axle,
//!   and the bare fixed-limit method;
//! - [`reference`]: the reference file (healthy statistics and failure signatures by
//!   speed; written by `bogie calibrate` or learned online);
//! - [`learn`]: healthy statistics from windows, by speed bin (learning, calibration);
//! - [`detector`]: all of it, one sample at a time;
//! - [`grid`]: the detector's own sample grid under any master's step sizes;
//! - [`fmu`]: the FMI model (the only module that knows FMI);
//! - [`variables`]: value references, generated from `modelDescription/CccDetector.xml`.

pub mod bandpass;
pub mod ccc;
pub mod detector;
pub mod fmu;
pub mod grid;
pub mod learn;
pub mod reference;
pub mod verdict;
pub mod window;

pub mod variables {
    include!(concat!(env!("OUT_DIR"), "/variables.rs"));
}

pub use detector::{Config, Detector, Output};
pub use fmu::CccDetector;

fmi2_slave::export_fmi2!(crate::fmu::CccDetector);
