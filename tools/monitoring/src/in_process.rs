//! BogieTrack in process (the same model code as the FMU), with the nuisance of
//! measured signals: white sensor noise and the wheel out-of-roundness lines at
//! V/(πD) and harmonics. What the study, calibration and `bogie record` simulate.

use crate::run_spec::RunSpec;
use crate::setup::Setup;
use anyhow::{anyhow, Result};
use bogie_core::{BogieTrack, Inputs};

/// Sensor noise (white, σ, m/s²).
pub const NOISE_SD: f64 = 0.1;
/// Amplitude of the first out-of-roundness line, m/s²; harmonic k has LINE_AMP/k.
pub const LINE_AMP: f64 = 0.3;
pub const HARMONICS: usize = 9;

/// SplitMix64: a small deterministic generator for the nuisance signals.
struct Mix(u64);
impl Mix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        ((self.next() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn gauss(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

/// Simulates the bogie of `setup` and returns (a1, a2) sampled at `spec.fs`, with the
/// nuisance if asked (its wheel lines at the detector's `wheel_diameter`).
pub fn simulate(setup: &Setup, spec: &RunSpec) -> Result<(Vec<f64>, Vec<f64>)> {
    let mut p = setup.bogie_params();
    let inp = Inputs { V: spec.speed_kmh / 3.6, ..setup.bogie_inputs() };
    let failed_from_start = spec.onset <= 0.0;
    (p.damper1_failure, p.damper2_failure) = if failed_from_start { (spec.d1, spec.d2) } else { (0.0, 0.0) };
    p.track_seed = spec.seed;
    let mut m = BogieTrack::new(&p, &inp).map_err(|e| anyhow!("BogieTrack: {e}"))?;
    let n = (spec.duration * spec.fs).round() as usize;
    let h = 1.0 / spec.fs;
    let onset_step = if failed_from_start { usize::MAX } else { (spec.onset * spec.fs).round() as usize };
    let (mut a1, mut a2) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for i in 0..n {
        if i == onset_step {
            (p.damper1_failure, p.damper2_failure) = (spec.d1, spec.d2);
            m.tune(&p).map_err(|e| anyhow!("BogieTrack: {e}"))?;
        }
        let a = m.measured(&inp);
        a1.push(a.a_b1);
        a2.push(a.a_b2);
        m.step(&inp, h).map_err(|e| anyhow!("BogieTrack step: {e}"))?;
    }
    if spec.nuisance {
        let wheel = setup.detector_config()?.wheel_diameter;
        add_nuisance(&mut a1, &mut a2, spec, wheel);
    }
    Ok((a1, a2))
}

/// Sensor noise and out-of-roundness lines of a wheel of diameter `wheel` (m; none
/// if 0), seeded by the record's speed, seed and failure degrees.
pub fn add_nuisance(a1: &mut [f64], a2: &mut [f64], spec: &RunSpec, wheel: f64) {
    let mut g = Mix(0x5EED_0000
        ^ (spec.seed as u64) << 20
        ^ (spec.speed_kmh * 10.0) as u64
        ^ ((spec.d1 * 100.0) as u64) << 40
        ^ ((spec.d2 * 100.0) as u64) << 48);
    let v = spec.speed_kmh / 3.6;
    let fw = if wheel > 0.0 { v / (std::f64::consts::PI * wheel) } else { 0.0 };
    let h = 1.0 / spec.fs;
    for ch in [a1, a2] {
        let phases: Vec<f64> = (0..HARMONICS).map(|_| 2.0 * std::f64::consts::PI * g.uniform()).collect();
        for (i, x) in ch.iter_mut().enumerate() {
            let t = i as f64 * h;
            let mut s = NOISE_SD * g.gauss();
            if fw > 0.0 {
                for (k, ph) in phases.iter().enumerate() {
                    let k1 = (k + 1) as f64;
                    s += LINE_AMP / k1 * (2.0 * std::f64::consts::PI * k1 * fw * t + ph).sin();
                }
            }
            *x += s;
        }
    }
}
