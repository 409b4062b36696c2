//! From window evaluations to a verdict: features, their distance from the healthy
//! reference, the alarm after consecutive windows, the suspect axle; and the bare
//! method of the paper (CCC at τ below a fixed limit) for comparison.
//!
//! Features of a window (all dimensionless):
//! - x0 = CCC at τ;
//! - x1 = C(1.25 τ) − C(0.75 τ), the asymmetry of the correlation around τ (its sign
//!   says which way the peak moved);
//! - x2 = (τ_peak − τ)/τ, the relative shift of the peak lag (sign = direction);
//! - x3 = ln(rms2/rms1): an axle-1 failure raises rms1 more, an axle-2 failure rms2.
//!
//! The reference ([`crate::reference`]) gives, at the current speed, the healthy mean
//! μ and covariance Σ of x and the mean shifts Δ1, Δ2 that a failure of the axle-1 or
//! axle-2 dampers causes (at failure degrees 50 % and 90 %: the effect is not linear
//! in the degree). The score for axle i is the matched-filter statistic
//! z_i = max over its directions Δ of Δᵀ Σ⁻¹ (x − μ) / √(Δᵀ Σ⁻¹ Δ); each term is
//! standard normal (mean 0, variance 1) on a healthy bogie and grows linearly with the
//! failure's effect. A
//! window is in the failure area when max(z1, z2) > `threshold`; `alarm_windows`
//! consecutive such windows raise `fault`, and `suspect_axle` is the axle whose z
//! summed over those windows is larger.

pub const N_FEATURES: usize = 4;
/// Failure degrees of the calibrated failure directions (the effect of a failure is not
/// linear in its degree: one direction per degree, the score takes the best match).
pub const DEGREES: [f64; 2] = [0.5, 0.9];
pub const N_DEGREES: usize = DEGREES.len();
pub type Features = [f64; N_FEATURES];

use crate::ccc::Evaluation;

/// The features of a window evaluation.
pub fn features(e: &Evaluation) -> Features {
    let shift = if e.tau != 0.0 { (e.tau_peak - e.tau) / e.tau } else { 0.0 };
    let ratio = if e.rms1 > 0.0 && e.rms2 > 0.0 { libm::log(e.rms2 / e.rms1) } else { 0.0 };
    [e.ccc, e.asym, shift, ratio]
}

/// The healthy statistics and failure directions at one speed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefPoint {
    pub mean: Features,
    /// Covariance, row-major.
    pub cov: [[f64; N_FEATURES]; N_FEATURES],
    /// Mean feature shift for a failure on axle 1 (`dir[0]`) and axle 2 (`dir[1]`), at
    /// each calibration failure degree ([`DEGREES`]).
    pub dir: [[Features; N_DEGREES]; 2],
}

/// Solves Σ y = b by Cholesky (Σ symmetric positive definite); `None` if it is not.
pub fn solve_spd(a: &[[f64; N_FEATURES]; N_FEATURES], b: &Features) -> Option<Features> {
    let n = N_FEATURES;
    let mut l = [[0.0; N_FEATURES]; N_FEATURES];
    for i in 0..n {
        for j in 0..=i {
            let mut s = a[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                if !(s > 0.0) {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    let mut y = [0.0; N_FEATURES];
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i][k] * y[k];
        }
        y[i] = s / l[i][i];
    }
    let mut x = [0.0; N_FEATURES];
    for i in (0..n).rev() {
        let mut s = y[i];
        for k in i + 1..n {
            s -= l[k][i] * x[k];
        }
        x[i] = s / l[i][i];
    }
    Some(x)
}

fn dot(a: &Features, b: &Features) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The matched-filter scores (z1, z2) of features `x` against the reference point.
pub fn scores(r: &RefPoint, x: &Features) -> (f64, f64) {
    let mut dev = [0.0; N_FEATURES];
    for i in 0..N_FEATURES {
        dev[i] = x[i] - r.mean[i];
    }
    let Some(w) = solve_spd(&r.cov, &dev) else { return (0.0, 0.0) };
    let z = |d: &Features| {
        let Some(sd) = solve_spd(&r.cov, d) else { return 0.0 };
        let norm = dot(d, &sd).sqrt();
        if norm > 0.0 {
            dot(d, &w) / norm
        } else {
            0.0
        }
    };
    let best = |dirs: &[Features; N_DEGREES]| dirs.iter().map(|d| z(d)).fold(f64::NEG_INFINITY, f64::max);
    (best(&r.dir[0]), best(&r.dir[1]))
}

/// The alarm logic over consecutive windows.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Alarm {
    /// Consecutive windows in the failure area, and their summed axle scores.
    pub run: u32,
    pub sum1: f64,
    pub sum2: f64,
    /// Consecutive windows below the bare method's CCC limit.
    pub bare_run: u32,
}

/// The verdict after a window.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Verdict {
    pub score1: f64,
    pub score2: f64,
    pub fault: bool,
    pub suspect_axle: i32,
    pub fault_bare: bool,
}

impl Alarm {
    /// Updates with one valid window's scores and CCC.
    pub fn update(&mut self, z: (f64, f64), ccc: f64, threshold: f64, alarm_windows: u32, bare_limit: f64) -> Verdict {
        if z.0.max(z.1) > threshold {
            self.run = self.run.saturating_add(1);
            self.sum1 += z.0;
            self.sum2 += z.1;
        } else {
            self.run = 0;
            self.sum1 = 0.0;
            self.sum2 = 0.0;
        }
        if ccc < bare_limit {
            self.bare_run = self.bare_run.saturating_add(1);
        } else {
            self.bare_run = 0;
        }
        let fault = self.run >= alarm_windows.max(1);
        Verdict {
            score1: z.0,
            score2: z.1,
            fault,
            suspect_axle: if !fault {
                0
            } else if self.sum2 > self.sum1 {
                2
            } else {
                1
            },
            fault_bare: self.bare_run >= alarm_windows.max(1),
        }
    }
}
