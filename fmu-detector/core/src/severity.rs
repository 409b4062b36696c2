//! How much damping is left: the failure degrees (d₁, d₂) whose signature explains the
//! recent windows best, their one-sigma uncertainty, and the trend of the larger degree
//! (docs/detector.md, "Severity").
//!
//! - **The degrees.** Each valid window's whitened deviation w = L⁻¹(x − μ) (at the
//!   speed scale ε that fits it best) joins a running mean over the last
//!   `degree_memory` seconds of windows: equal weights while fewer are in, then an
//!   exponential mean of the same memory. The degrees are those of the point of the
//!   signature surface S(d₁, d₂) nearest to the mean ([`Surface::nearest`]): the
//!   maximum-likelihood degrees of windows that share one state, since Σₖ|wₖ − S|² =
//!   K|w̄ − S|² + const. The mean starts again when the speed has moved by
//!   [`SPEED_SPAN`], and when [`CHANGE_WINDOWS`] windows in a row lie far from it (a
//!   damper that fails at once).
//! - **The uncertainty.** One window's noise is unit in whitened coordinates; windows
//!   l hops apart share 1 − l·hop/T of their samples, so the mean of K of them has the
//!   covariance f(K)·I ([`variance_factor`]), and the degrees f(K)·F⁻¹, F the Fisher
//!   information of one window at the estimate (JᵀJ, J = ∂S/∂(d₁, d₂)); to that
//!   comes, in the two-damper region, the error of the signatures themselves
//!   ([`MODEL_SD_BOTH`]), which no number of windows takes away. The degrees come from
//!   the two-damper region only where it fits better than the single-damper curves by a
//!   margin ([`BOTH_SIGMAS`], [`BOTH_RELATIVE`]).
//! - **The trend.** The larger degree's least-squares slope on time, the windows
//!   weighted exp(−age/`trend_time`), in degree per hour.
//!
//! With the vehicle-independent rule there is no signature surface: the degrees are
//! not defined ([`UNDEFINED`]).

use crate::verdict::{dot, sub, Features, Surface, N_FEATURES};

/// How many standard deviations of the mean the two-damper region must fit better than
/// the single-damper curves before the degrees are taken from it.
pub const BOTH_SIGMAS: f64 = 2.0;

/// The value of `degree1`, `degree2` and their σ while they are not defined (no failure
/// signatures, learning, no window yet).
pub const UNDEFINED: f64 = -1.0;

/// The one-sigma error of the signature surface in the two-damper region as a model of
/// a bogie with both dampers failed, in degree: the signatures' own noise (a few
/// calibration runs per pair of degrees), their interpolation between the grid's degrees
/// and the reference's speed rows, and the spread of the features of a failed bogie
/// beyond the healthy covariance. On the single-damper curves the statistical σ alone
/// covers the truth in 69 % of the study's estimates, and none is added there. Chosen on
/// the study of the paper's vehicle (80–160 km/h, track seeds 1–5: σ covers 67 % of the
/// both-failed estimates, 52 % without it), and checked on seeds 6–10 and the example
/// vehicles (docs/detector.md, "Severity").
pub const MODEL_SD_BOTH: f64 = 0.04;

/// How much better, relative to the deviation, the two-damper region must fit than the
/// single-damper curves (besides [`BOTH_SIGMAS`] of the mean's noise) before the
/// degrees are taken from it: signals that are not the model's (another track
/// spectrum, a speed error, a gain mismatch) are fitted better by the region with one
/// degree of freedom more, by about a tenth of the deviation. 0.05, as the scores'
/// margin, left a single failure on independent signals at up to 0.3 on its healthy
/// axle; 0.15 costs some unequal pairs at one damper's degree (docs/detector.md,
/// "Severity").
pub const BOTH_RELATIVE: f64 = 0.15;

/// A window is far from the mean when its squared whitened distance from it exceeds
/// this many times its noise (1 + f(K) per coordinate), plus [`CHANGE_RELATIVE`] of the
/// mean's own: far beyond the χ² of 7 features on a healthy bogie (a healthy window is
/// never that far), and below the jump of a 30 % failure (about 500–900).
pub const CHANGE_D2: f64 = 200.0;
/// ... and this share of the mean's own squared deviation (a failed bogie's windows
/// scatter in proportion to their deviation, far more than a healthy one's).
pub const CHANGE_RELATIVE: f64 = 1.0;
/// Consecutive far windows that start the mean again.
pub const CHANGE_WINDOWS: u32 = 2;

/// The relative speed change after which the mean of the windows starts again.
pub const SPEED_SPAN: f64 = 0.05;

/// What the detector outputs of the severity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// d₁, d₂: the estimated loss of damping of each axle's damper (0…1).
    pub degree: [f64; 2],
    /// Their one-sigma uncertainty.
    pub sd: [f64; 2],
    /// The change of the larger degree per hour (0 until the trend spans enough time).
    pub rate: f64,
}

impl Default for Estimate {
    fn default() -> Self {
        Estimate { degree: [UNDEFINED; 2], sd: [UNDEFINED; 2], rate: 0.0 }
    }
}

impl Estimate {
    /// The larger of the two degrees (or [`UNDEFINED`]).
    pub fn larger(&self) -> f64 {
        self.degree[0].max(self.degree[1])
    }
}

/// The severity's state between windows.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Severity {
    /// The mean whitened deviation of the recent windows and their mean speed scale.
    pub w: Features,
    pub eps: f64,
    /// Windows in the mean so far, and the speed (m/s) of its first.
    pub k: u64,
    pub v0: f64,
    /// The trend's weighted sums Σ1, Σt, Σy, Σt², Σty (t: s relative to the newest
    /// window, y: the larger degree), and the newest window's time (s).
    pub trend: [f64; 5],
    pub t_last: f64,
    /// Consecutive windows with the larger degree at or above `alarm_degree`.
    pub above: u32,
    /// Consecutive windows far from the mean ([`CHANGE_D2`]), and after a change the
    /// windows until the mean starts once more (0: none).
    pub jumps: u32,
    pub settle: u64,
    pub est: Estimate,
}

/// How one window is taken into the severity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Memory {
    /// The mean's memory in windows (`degree_memory`/hop).
    pub windows: f64,
    /// Hops per window (T/hop): the overlap of neighbouring windows.
    pub overlap: f64,
    /// The trend's time constant, s.
    pub trend_time: f64,
}

impl Severity {
    /// Takes in a window ending at `t` (s) with whitened deviation `w` at speed scale
    /// `eps`, against the surface `surf` with the gain offset range `gain` and its prior.
    #[allow(clippy::too_many_arguments)]
    pub fn add(
        &mut self,
        surf: &Surface,
        w: &Features,
        eps: f64,
        gain: (f64, f64),
        prior: f64,
        t: f64,
        v: f64,
        mem: &Memory,
    ) {
        // A damper that fails at once moves the windows far from the mean, much farther
        // than their noise: after CHANGE_WINDOWS such windows the mean starts again (a
        // slow wear moves a window by far less than its noise, and is followed).
        let jump = sub(w, &self.w);
        let r = dot(&jump, &jump);
        let noise = 1.0 + variance_factor(self.k, mem.windows, mem.overlap);
        let far = CHANGE_D2 * noise + CHANGE_RELATIVE * dot(&self.w, &self.w);
        self.jumps = if self.k > 0 && r > far { self.jumps.saturating_add(1) } else { 0 };
        // The windows of the next T/hop after a jump still hold samples from before it:
        // the mean follows them (the estimate moves at once) and starts once more when
        // they have passed.
        // The signatures in whitened coordinates change with the speed: a mean of
        // windows far apart in speed fits none of them, so it also starts again when the
        // speed has moved by SPEED_SPAN from its first window's.
        let changed = self.jumps >= CHANGE_WINDOWS;
        let settled = self.settle == 1;
        self.settle = self.settle.saturating_sub(1);
        if self.k == 0 || changed || settled || (v - self.v0).abs() > SPEED_SPAN * self.v0 {
            (self.w, self.eps, self.k, self.v0, self.jumps) = ([0.0; N_FEATURES], 0.0, 0, v, 0);
            if changed {
                self.settle = mem.overlap.ceil().max(1.0) as u64;
            }
        }
        self.k = self.k.saturating_add(1);
        let a = 1.0 / (self.k as f64).min(mem.windows.max(1.0));
        for i in 0..N_FEATURES {
            self.w[i] += a * (w[i] - self.w[i]);
        }
        self.eps += a * (eps - self.eps);
        let Some(near) = surf.nearest(&self.w, gain, prior, self.eps) else {
            self.est = Estimate::default();
            return;
        };
        let f = variance_factor(self.k, mem.windows, mem.overlap);
        // Both dampers only on clear evidence: the two-damper region has one degree of
        // freedom more than a curve and fits the noise of the mean (variance f per
        // coordinate) and a mismatch of the signals (in proportion to the deviation)
        // better; it must beat the curves by that margin, as in the scores.
        let margin = BOTH_SIGMAS * BOTH_SIGMAS * f + BOTH_RELATIVE * BOTH_RELATIVE * dot(&self.w, &self.w);
        let single = near.single.d2 <= near.any.d2 + margin;
        let near = if single { near.single } else { near.any };
        let [[a11, a12], [_, a22]] = near.info;
        let det = a11 * a22 - a12 * a12;
        // On a curve the fitted degree has the curve's information alone (the other is
        // held at 0, its σ the marginal one); in the two-damper region both are marginal.
        // Without information along a degree (a singular F) its σ is the whole range.
        let (m2, along) = match single {
            true => (0.0, if near.degree[1] == 0.0 { 0 } else { 1 }),
            false => (MODEL_SD_BOTH * MODEL_SD_BOTH, 2),
        };
        let mut sd = if det > 1e-12 * (a11 * a22).max(1e-300) {
            [(f * a22 / det + m2).sqrt().min(1.0), (f * a11 / det + m2).sqrt().min(1.0)]
        } else {
            [1.0; 2]
        };
        if along < 2 && near.info[along][along] > 0.0 {
            sd[along] = (f / near.info[along][along] + m2).sqrt().min(1.0);
        }
        let est = Estimate { degree: near.degree, sd, rate: 0.0 };
        self.add_trend(t, est.larger(), mem.trend_time);
        self.est = Estimate { rate: self.rate(mem.trend_time), ..est };
    }

    /// No estimate (the reference has no failure signatures): everything forgotten.
    pub fn clear(&mut self) {
        *self = Severity::default();
    }

    fn add_trend(&mut self, t: f64, y: f64, tau: f64) {
        let [s0, st, sy, stt, sty] = self.trend;
        let dt = if s0 > 0.0 { (t - self.t_last).max(0.0) } else { 0.0 };
        // The times relative to the new window, then the older windows forgotten.
        let (st, stt, sty) = (st - dt * s0, stt - 2.0 * dt * st + dt * dt * s0, sty - dt * sy);
        let l = libm::exp(-dt / tau);
        self.trend = [l * s0 + 1.0, l * st, l * sy + y, l * stt, l * sty];
        self.t_last = t;
    }

    /// The trend's slope in degree per hour, once its windows' times spread by at
    /// least `tau`/8 (one σ); 0 before.
    fn rate(&self, tau: f64) -> f64 {
        let [s0, st, sy, stt, sty] = self.trend;
        let den = s0 * stt - st * st;
        let spread = if s0 > 0.0 { den.max(0.0).sqrt() / s0 } else { 0.0 };
        if spread < tau / 8.0 || den <= 0.0 {
            return 0.0;
        }
        (s0 * sty - st * sy) / den * 3600.0
    }

    /// The degree alarm: `Some((fault, suspect axle))` when `alarm_degree` > 0 and the
    /// degrees are defined, after `windows` consecutive windows with the larger degree
    /// at or above it (suspect 3 when both are).
    pub fn alarm(&mut self, alarm_degree: f64, windows: u32) -> Option<(bool, i32)> {
        let [d1, d2] = self.est.degree;
        if alarm_degree <= 0.0 || d1 < 0.0 {
            self.above = 0;
            return None;
        }
        self.above = if self.est.larger() >= alarm_degree { self.above.saturating_add(1) } else { 0 };
        let fault = self.above >= windows.max(1);
        let suspect = match (fault, d1 >= alarm_degree, d2 >= alarm_degree) {
            (false, ..) => 0,
            (true, true, true) => 3,
            (true, ..) if d1 >= d2 => 1,
            _ => 2,
        };
        Some((fault, suspect))
    }

    /// The first non-finite number, by name (`None`: all finite).
    pub fn non_finite(&self) -> Option<&'static str> {
        let e = &self.est;
        let ok = self.w.iter().chain(&self.trend).chain(&e.degree).chain(&e.sd).all(|x| x.is_finite())
            && [self.eps, self.t_last, e.rate, self.v0].iter().all(|x| x.is_finite());
        (!ok).then_some("the severity")
    }
}

/// The variance of the mean of `k` windows relative to one window's: equal weights for
/// k ≤ `m`, beyond that the exponential mean of rate 1/m, the windows' noise correlated
/// ρ(l) = max(0, 1 − l/c) between windows l hops apart (c = T/hop: they share
/// 1 − l/c of their samples).
pub fn variance_factor(k: u64, m: f64, c: f64) -> f64 {
    if k == 0 {
        return 1.0;
    }
    let m = m.max(1.0);
    let rho = |l: u64| (1.0 - l as f64 / c).max(0.0);
    let lags = (c.ceil().max(0.0) as u64).saturating_add(1);
    if k as f64 <= m {
        let kf = k as f64;
        let mut s = kf;
        for l in 1..k.min(lags) {
            s += 2.0 * (kf - l as f64) * rho(l);
        }
        s / (kf * kf)
    } else {
        let a = 1.0 / m;
        let (mut s, mut bl) = (1.0, 1.0);
        for l in 1..lags {
            bl *= 1.0 - a;
            s += 2.0 * bl * rho(l);
        }
        a / (2.0 - a) * s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The variance factor against the sum over every pair of windows, computed
    /// directly from the weights, for uncorrelated and overlapping windows.
    #[test]
    fn the_variance_factor_is_the_double_sum_of_the_weights() {
        for c in [0.5, 1.0, 4.0, 16.0] {
            let rho = |l: usize| (1.0 - l as f64 / c).max(0.0);
            for (k, m) in [(1, 120.0), (7, 120.0), (40, 120.0), (120, 120.0), (400, 120.0), (3000, 30.0)] {
                // The weights of the running mean as Severity::add makes them.
                let mut wts: Vec<f64> = vec![];
                for n in 1..=k {
                    let a = 1.0 / (n as f64).min(m);
                    for x in wts.iter_mut() {
                        *x *= 1.0 - a;
                    }
                    wts.push(a);
                }
                let mut want = 0.0;
                for i in 0..k {
                    for j in 0..k {
                        want += wts[i] * wts[j] * rho(i.abs_diff(j));
                    }
                }
                let got = variance_factor(k as u64, m, c);
                // Beyond m the factor is the stationary exponential mean's; its start
                // (the equal weights) has decayed by (1 − 1/m)^(k − m).
                let tol = if k as f64 <= m { 1e-12 } else { 2.0 * (1.0 - 1.0 / m).powi(k as i32 - m as i32) + 1e-12 };
                assert!((got - want).abs() <= tol * want, "c {c} k {k} m {m}: {got} vs {want}");
            }
        }
        // Independent windows: 1/k.
        assert!((variance_factor(10, 100.0, 0.5) - 0.1).abs() < 1e-15);
    }

    /// A straight line y = y₀ + r t at irregular times: the trend's slope is r (per
    /// hour), once it has spread; before, 0.
    #[test]
    fn the_trend_of_a_straight_line_is_its_slope() {
        let mut s = Severity::default();
        let tau = 600.0;
        let r = 0.6 / 1200.0;
        let mut t = 100.0;
        let mut first = None;
        for n in 0..4000 {
            s.add_trend(t, 0.1 + r * t, tau);
            let got = s.rate(tau);
            if got != 0.0 && first.is_none() {
                first = Some(t - 100.0);
            }
            t += if n % 3 == 0 { 0.5 } else { 1.5 };
        }
        assert!((s.rate(tau) - r * 3600.0).abs() < 1e-9 * r * 3600.0, "{}", s.rate(tau));
        let first = first.unwrap();
        assert!(first > 100.0 && first < 600.0, "the rate is given from {first} s on");
    }

    /// A damper that fails at once: windows at the healthy point, then at the signature
    /// of (0, 0.75): the mean starts again after CHANGE_WINDOWS far windows, so the
    /// estimate reads the new state and not a mix; a small move (noise, a slow wear)
    /// does not restart it.
    #[test]
    fn a_step_failure_starts_the_mean_again() {
        let r = crate::reference::shipped_for_tests();
        let p = r.at(33.3).unwrap();
        let mut surf = Surface::default();
        surf.build(&p);
        let mem = Memory { windows: 60.0, overlap: 16.0, trend_time: 600.0 };
        let j = p.degree.iter().position(|d| (d - 0.75).abs() < 1e-9).unwrap();
        let failed = crate::verdict::whiten(&p.chol, &p.grid[0][j]);
        let mut s = Severity::default();
        let mut t = 0.0;
        for k in 0..40 {
            let mut w = [0.0; N_FEATURES];
            w[k % N_FEATURES] = 0.5; // noise-sized moves: no restart
            s.add(&surf, &w, 0.0, (0.0, 0.0), 0.0, t, 33.3, &mem);
            t += 0.5;
        }
        assert_eq!(s.k, 40, "noise does not restart the mean");
        assert!(s.est.degree[0] < 0.05 && s.est.degree[1] < 0.05, "{:?}", s.est);
        for _ in 0..10 {
            s.add(&surf, &failed, 0.0, (0.0, 0.0), 0.0, t, 33.3, &mem);
            t += 0.5;
        }
        assert_eq!(s.k, 10 - CHANGE_WINDOWS as u64 + 1, "restarted at the second far window");
        assert!(s.est.degree[0].abs() < 1e-6 && (s.est.degree[1] - 0.75).abs() < 1e-3, "{:?}", s.est);
        // Once more when the windows that straddle the jump (16 here) have passed.
        assert_eq!((s.k, s.settle), (9, 8));
        for _ in 0..7 {
            s.add(&surf, &failed, 0.0, (0.0, 0.0), 0.0, t, 33.3, &mem);
            t += 0.5;
        }
        assert_eq!((s.k, s.settle), (16, 1));
        s.add(&surf, &failed, 0.0, (0.0, 0.0), 0.0, t, 33.3, &mem);
        assert_eq!((s.k, s.settle), (1, 0), "started once more 16 windows after the jump");
    }

    /// The degree alarm waits for its windows, names both only when both are above,
    /// and says nothing when it is off or the degrees are not defined.
    #[test]
    fn the_degree_alarm_counts_consecutive_windows() {
        let mut s = Severity::default();
        assert_eq!(s.alarm(0.3, 4), None, "undefined degrees");
        s.est.degree = [0.1, 0.35];
        assert_eq!(s.alarm(0.0, 4), None, "off");
        for _ in 0..3 {
            assert_eq!(s.alarm(0.3, 4), Some((false, 0)));
        }
        assert_eq!(s.alarm(0.3, 4), Some((true, 2)));
        s.est.degree = [0.31, 0.35];
        assert_eq!(s.alarm(0.3, 4), Some((true, 3)));
        s.est.degree = [0.29, 0.2];
        assert_eq!(s.alarm(0.3, 4), Some((false, 0)));
        s.est.degree = [0.5, 0.2];
        assert_eq!(s.alarm(0.3, 1), Some((true, 1)));
    }
}
