//! The error of the speed input, learned from the data: on a healthy bogie the rear
//! axle meets the track the wheelbase behind the front one, so the lag of the
//! correlation peak measures the true speed (a correlation speedometer). A speed input
//! off by a factor 1 + ε puts that peak at the lag (1 + ε)·wheelbase on the distance
//! grid.
//!
//! Each window is read at several speed scales 1 + ε ([`crate::verdict::Candidate`]).
//! Until the error is known the verdict fits every ε within ±`speed_tolerance` (a
//! window alone cannot tell a speed error from a failure that moves the peak the same
//! way: both dampers failing at some speeds do); every window that a healthy bogie
//! explains at some ε within ±2·`speed_tolerance` adds that ε to the estimate. Once the
//! estimate rests on [`CONVERGED`] independent windows, the verdict reads the windows
//! at the estimated scale (± its uncertainty) only, and a failure that mimics a speed
//! error is seen at full sensitivity. A learned error beyond the tolerance is logged
//! once: the speed signal is wrong (worn wheels under an odometer, a bad calibration).

/// Independent windows (recorded time / window length) the estimate needs before the
/// verdict relies on it: 4, that is 32 s of healthy running after the first window
/// (40 s from the start). The verdict then reads the windows at the estimate ± twice its
/// standard error, so an estimate that rests on few windows is read with a wider band.
/// Waiting longer only kept the verdict longer at its blunter fresh sensitivity: with 12
/// (about 100 s), dampers failing at 100 s were named as if the detector had just
/// started (light high-speed vehicle: 97.0 % of the failures of 50 % or more named
/// right; with 4, 99.8 %), and no healthy run of the study in service raised an alarm
/// with either.
pub const CONVERGED: f64 = 4.0;

/// Independent windows behind an estimate beyond the tolerance before it is reported.
pub const REPORTED: f64 = 8.0;

/// A window's healthy fit joins the estimate when its squared whitened distance at
/// its best ε is below this (χ² of 7 degrees of freedom, 99.9 %).
pub const ACCEPT_D2: f64 = 24.32;

/// Steps of the speed-scale grid per `speed_tolerance`.
pub const STEPS: usize = 4;

/// The running estimate of ε.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SpeedScale {
    /// Windows accepted, Σε, Σε².
    pub n: u64,
    pub sum: f64,
    pub sum2: f64,
    /// The learned error beyond the tolerance was reported.
    pub warned: bool,
}

impl SpeedScale {
    /// Adds a window's best healthy ε.
    pub fn add(&mut self, eps: f64) {
        self.n += 1;
        self.sum += eps;
        self.sum2 += eps * eps;
    }

    /// The estimate ε̂ (0 before any window).
    pub fn estimate(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            self.sum / self.n as f64
        }
    }

    /// Independent windows behind the estimate, with `per` independent windows per
    /// accepted one (hop / window).
    pub fn independent(&self, per: f64) -> f64 {
        self.n as f64 * per
    }

    /// The standard error of ε̂ with `per` independent windows per accepted one.
    pub fn standard_error(&self, per: f64) -> f64 {
        if self.n < 2 {
            return f64::INFINITY;
        }
        let n = self.n as f64;
        let var = ((self.sum2 - self.sum * self.sum / n) / (n - 1.0)).max(0.0);
        (var / self.independent(per).max(1.0)).sqrt()
    }

    /// Whether the verdict relies on the estimate.
    pub fn converged(&self, per: f64) -> bool {
        self.independent(per) >= CONVERGED
    }
}

/// The speed scales one window is read at: ε values for the estimate (healthy fit) and,
/// flagged, those the verdict fits every hypothesis at.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scales {
    pub n: usize,
    pub eps: [f64; MAX_SCALES],
    pub scored: [bool; MAX_SCALES],
}

/// At most: the estimation grid (±2 tolerance, 2·2·STEPS + 1) and five around ε̂.
pub const MAX_SCALES: usize = 4 * STEPS + 1 + 5;

impl Scales {
    /// The scales for tolerance `tol` and the estimate `est` (`Some((ε̂, δ))` once
    /// converged: the verdict reads ε̂ − δ, ε̂ − δ/2, ε̂, ε̂ + δ/2, ε̂ + δ).
    pub fn new(tol: f64, est: Option<(f64, f64)>) -> Self {
        let mut s = Scales { n: 0, eps: [0.0; MAX_SCALES], scored: [false; MAX_SCALES] };
        let mut push = |e: f64, scored: bool| {
            s.eps[s.n] = e;
            s.scored[s.n] = scored;
            s.n += 1;
        };
        if tol <= 0.0 {
            push(0.0, true);
            return s;
        }
        let step = tol / STEPS as f64;
        let k = 2 * STEPS as i32;
        // Scored: the tolerance and one step beyond it (the estimate of a speed error at
        // the tolerance lies a little inside it: the band by wavelength moves with it).
        for i in -k..=k {
            push(i as f64 * step, est.is_none() && i.unsigned_abs() as usize <= STEPS + 1);
        }
        if let Some((e, d)) = est {
            for x in [e - d, e - 0.5 * d, e, e + 0.5 * d, e + d] {
                push(x, true);
            }
        }
        s
    }

    pub fn iter(&self) -> impl Iterator<Item = (f64, bool)> + '_ {
        (0..self.n).map(|i| (self.eps[i], self.scored[i]))
    }
}

/// The minimum of the parabola through (x − h, a), (x, b), (x + h, c), when b is the
/// smallest: the refined ε of a grid fit.
pub fn refine(x: f64, h: f64, a: f64, b: f64, c: f64) -> f64 {
    let den = a - 2.0 * b + c;
    if den > 0.0 && a.is_finite() && c.is_finite() {
        x + 0.5 * h * (a - c) / den
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scales_cover_twice_the_tolerance_and_score_within_it() {
        let s = Scales::new(0.05, None);
        let v: Vec<(f64, bool)> = s.iter().collect();
        assert_eq!(v.len(), 17);
        assert!((v[0].0 + 0.1).abs() < 1e-12 && (v[16].0 - 0.1).abs() < 1e-12);
        assert_eq!(v.iter().filter(|x| x.1).count(), 11);
        assert!(v.iter().filter(|x| x.1).all(|x| x.0.abs() <= 0.0625 + 1e-12));
        let s = Scales::new(0.05, Some((0.08, 0.01)));
        let scored: Vec<f64> = s.iter().filter(|x| x.1).map(|x| x.0).collect();
        assert_eq!(scored.len(), 5);
        assert!((scored[2] - 0.08).abs() < 1e-12);
        assert_eq!(Scales::new(0.0, None).n, 1);
    }

    #[test]
    fn the_estimate_and_its_error() {
        let mut e = SpeedScale::default();
        for i in 0..64 {
            e.add(0.03 + if i % 2 == 0 { 0.004 } else { -0.004 });
        }
        assert!((e.estimate() - 0.03).abs() < 1e-12);
        // 64 windows overlapping 16-fold: 4 independent ones.
        let se = e.standard_error(1.0 / 16.0);
        assert!((se - 0.004 * (64.0f64 / 63.0).sqrt() / 2.0).abs() < 1e-6, "{se}");
        assert!(!e.converged(1.0 / 32.0) && e.converged(1.0 / 16.0));
        // 3.9 independent windows are not yet 4.
        assert!(!e.converged(3.9 / 64.0));
        assert!(e.independent(1.0 / 16.0) < REPORTED);
        assert!((refine(0.0, 0.01, 2.0, 1.0, 2.0)).abs() < 1e-15);
        assert!((refine(0.0, 0.01, 3.0, 1.0, 1.0) - 0.005).abs() < 1e-12);
    }
}
