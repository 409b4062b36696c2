//! The cross-correlation coefficient (docs/detector.md, "The CCC at the wheelbase lag") from the sliding sums of
//! [`crate::window`].
//!
//! At an integer lag k (a1 delayed by k samples against a2, i.e. τ = −k/f_s), over the M
//! terms of the window sums (the M grid points of [`crate::window`]: every sample of
//! the window when D = 1, every D-th after the band-pass):
//!
//! C_k = cov / (σ1 σ2), cov = S_k/M − μ1 μ2, σ² = Q/M − μ², μ = W/M
//!
//! (the Pearson coefficient: means removed in the window; cross sum and normalisation
//! over the same M pairs, so |C_k| ≤ 1). At the wheelbase lag
//! L = f_s·2a_b/V, which is not an integer, C is interpolated linearly between
//! C_⌊L⌋ and C_⌊L⌋+1. The peak is the largest C_k over the search range, refined by a
//! parabola through its neighbours.

use crate::window::CrossSums;
use std::cell::Cell;

/// The window sums a CCC is computed from: over the M pairs of a window, the cross sums
/// by lag and the sums of each channel (a1 on the lagged index set).
pub trait Sums {
    /// The number M of pairs.
    fn count(&self) -> usize;
    /// The largest lag.
    fn kmax(&self) -> usize;
    /// S_k = Σ a1[g−k]·a2[g].
    fn cross(&self, k: usize) -> f64;
    /// (Σ a1[g−k], Σ a1[g−k]²).
    fn a1_sums(&self, k: usize) -> (f64, f64);
    /// (Σ a2[g], Σ a2[g]²).
    fn a2_sums(&self) -> (f64, f64);
    /// C_k ([`ccc_at`]); [`Memo`] computes each once.
    #[inline]
    fn ccc(&self, k: usize) -> Option<f64>
    where
        Self: Sized,
    {
        ccc_at(self, k)
    }
}

/// A window's sums whose C_k are each computed once: the peak's search, the features
/// at every speed scale and the curve read many lags more than once (the same numbers:
/// [`ccc_at`] of the same sums).
pub struct Memo<'a, S> {
    sums: &'a S,
    c: &'a [Cell<Option<Option<f64>>>],
}

impl<'a, S: Sums> Memo<'a, S> {
    /// The sums `sums`, with `buf` to keep their C_k in (lags beyond it are computed at
    /// each read); forgets what `buf` held.
    pub fn new(sums: &'a S, buf: &'a mut MemoBuffer) -> Self {
        let n = sums.kmax() + 1;
        if buf.0.len() < n {
            buf.0.resize(n, Cell::new(None));
        }
        buf.0.iter_mut().for_each(|c| *c.get_mut() = None);
        Memo { sums, c: &buf.0 }
    }
}

impl<S: Sums> Sums for Memo<'_, S> {
    #[inline]
    fn count(&self) -> usize {
        self.sums.count()
    }
    #[inline]
    fn kmax(&self) -> usize {
        self.sums.kmax()
    }
    #[inline]
    fn cross(&self, k: usize) -> f64 {
        self.sums.cross(k)
    }
    #[inline]
    fn a1_sums(&self, k: usize) -> (f64, f64) {
        self.sums.a1_sums(k)
    }
    #[inline]
    fn a2_sums(&self) -> (f64, f64) {
        self.sums.a2_sums()
    }
    #[inline]
    fn ccc(&self, k: usize) -> Option<f64> {
        let Some(cell) = self.c.get(k) else { return ccc_at(self.sums, k) };
        if let Some(c) = cell.get() {
            return c;
        }
        let c = ccc_at(self.sums, k);
        cell.set(Some(c));
        c
    }
}

/// Where a [`Memo`] keeps its C_k between the evaluations of a detector (no allocation
/// per window): scratch, not state (every [`Memo::new`] forgets it; all compare equal).
#[derive(Clone, Debug, Default)]
pub struct MemoBuffer(Vec<Cell<Option<Option<f64>>>>);

impl PartialEq for MemoBuffer {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Sums for CrossSums {
    #[inline]
    fn count(&self) -> usize {
        CrossSums::count(self)
    }
    #[inline]
    fn kmax(&self) -> usize {
        CrossSums::kmax(self)
    }
    #[inline]
    fn cross(&self, k: usize) -> f64 {
        CrossSums::cross(self, k)
    }
    #[inline]
    fn a1_sums(&self, k: usize) -> (f64, f64) {
        CrossSums::a1_sums(self, k)
    }
    #[inline]
    fn a2_sums(&self) -> (f64, f64) {
        CrossSums::a2_sums(self)
    }
}

/// What one window evaluation gives.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Evaluation {
    /// CCC at τ = −L/f_s.
    pub ccc: f64,
    /// τ, s (negative: a2 trails a1).
    pub tau: f64,
    pub ccc_peak: f64,
    pub tau_peak: f64,
    /// RMS of the two (filtered) channels over the window.
    pub rms1: f64,
    pub rms2: f64,
    /// Asymmetry of the correlation around τ: C(1.25 τ) − C(0.75 τ) (fractional lags).
    pub asym: f64,
    /// The correlation at lag 0, at τ/2 and at 3τ/2 (fractional lags).
    pub c0: f64,
    pub c_half: f64,
    pub c_3half: f64,
}

impl Evaluation {
    /// The fields in declaration order (the order of a saved state).
    pub fn to_array(&self) -> [f64; 10] {
        [
            self.ccc,
            self.tau,
            self.ccc_peak,
            self.tau_peak,
            self.rms1,
            self.rms2,
            self.asym,
            self.c0,
            self.c_half,
            self.c_3half,
        ]
    }

    /// The inverse of [`Evaluation::to_array`].
    pub fn from_array(e: [f64; 10]) -> Self {
        let [ccc, tau, ccc_peak, tau_peak, rms1, rms2, asym, c0, c_half, c_3half] = e;
        Evaluation { ccc, tau, ccc_peak, tau_peak, rms1, rms2, asym, c0, c_half, c_3half }
    }
}

/// C_k, or `None` if a channel is constant over the window.
#[inline]
pub fn ccc_at<S: Sums>(s: &S, k: usize) -> Option<f64> {
    let n = s.count() as f64;
    let (w1, q1) = s.a1_sums(k);
    let (w2, q2) = s.a2_sums();
    let m1 = w1 / n;
    let m2 = w2 / n;
    let v1 = q1 / n - m1 * m1;
    let v2 = q2 / n - m2 * m2;
    // Relative floor: below it the variance is rounding noise of the sums.
    if !(v1 > 1e-12 * (q1 / n) && v2 > 1e-12 * (q2 / n)) || v1 <= 0.0 || v2 <= 0.0 {
        return None;
    }
    let c = (s.cross(k) / n - m1 * m2) / (v1 * v2).sqrt();
    Some(c.clamp(-1.0, 1.0))
}

/// C at a fractional lag (samples): linear interpolation between the integer lags.
pub fn ccc_frac<S: Sums>(s: &S, lag: f64) -> Option<f64> {
    if !(lag >= 0.0 && lag < s.kmax() as f64) {
        return None;
    }
    let k0 = lag.floor() as usize;
    let f = lag - k0 as f64;
    Some((1.0 - f) * s.ccc(k0)? + f * s.ccc(k0 + 1)?)
}

/// The lag range searched for the peak at lag `lag` (samples): ⌊lag/2⌋ ..= ⌈3 lag/2⌉,
/// within 0 ..= kmax.
pub fn search_range(lag: f64, kmax: usize) -> (usize, usize) {
    let lo = (0.5 * lag).floor().max(0.0) as usize;
    let hi = ((1.5 * lag).ceil() as usize).min(kmax);
    (lo.min(hi), hi)
}

/// The lags [`evaluate`] reads at the fractional lag `lag` (samples): cross sums and
/// a1 sums at 0 ..= hi; what [`CrossSums::prepare`] must make readable.
pub fn lags_used(lag: f64, kmax: usize) -> (usize, usize) {
    let (_, hi) = search_range(lag, kmax);
    // ccc_frac reads ⌊x⌋ and ⌊x⌋ + 1 at x = 0, lag/2, 0.75 lag, lag, 1.25 lag and
    // 1.5 lag (each at most kmax − 1).
    let top = |x: f64| x.min(kmax.saturating_sub(1) as f64).floor() as usize + 1;
    let hi = hi.max(top(lag)).max(top(1.25 * lag)).max(top(1.5 * lag));
    (0, hi.min(kmax))
}

/// The correlation function at the points the features read, at the fractional lag
/// `lag` (samples): C(lag), C(1.25 lag) − C(0.75 lag), C(lag/2), C(3 lag/2).
pub fn shape_at<S: Sums>(s: &S, lag: f64) -> Option<[f64; 4]> {
    let kmax = s.kmax();
    if !(lag >= 0.0 && lag < kmax as f64) {
        return None;
    }
    let clip = |x: f64| x.min((kmax - 1) as f64);
    let ccc = ccc_frac(s, lag)?;
    let asym = ccc_frac(s, clip(1.25 * lag))? - ccc_frac(s, 0.75 * lag)?;
    let c_half = ccc_frac(s, 0.5 * lag)?;
    let c_3half = ccc_frac(s, clip(1.5 * lag))?;
    Some([ccc, asym, c_half, c_3half])
}

/// Points of the correlation curve [`curve_at`]: the FMI 3.0 edition's `ccc_curve`
/// length, from the model description.
pub const CURVE_POINTS: usize = crate::variables::array::CCC_CURVE_LEN;

/// The `k`-th relative lag of the correlation curve: 0.5 to 1.5 in equal steps (1
/// exactly at the middle point).
pub fn curve_lag(k: usize) -> f64 {
    0.5 + k as f64 / (CURVE_POINTS - 1) as f64
}

/// The correlation function at [`curve_lag`]`(k) × lag` for every k (clipped below
/// kmax as [`shape_at`] does): at relative lag 1, the bits of `ccc`.
pub fn curve_at<S: Sums>(s: &S, lag: f64) -> Option<[f64; CURVE_POINTS]> {
    let kmax = s.kmax();
    if !(lag >= 0.0 && lag < kmax as f64) {
        return None;
    }
    let mut out = [0.0; CURVE_POINTS];
    for (k, o) in out.iter_mut().enumerate() {
        *o = ccc_frac(s, (curve_lag(k) * lag).min((kmax - 1) as f64))?;
    }
    Some(out)
}

/// Evaluates the current window at the fractional lag `lag` (samples, 0 ≤ lag < kmax)
/// with `rate` samples per second (the time samples, or the distance samples the train
/// runs through per second). `None` if a channel is constant.
pub fn evaluate<S: Sums>(s: &S, lag: f64, rate: f64) -> Option<Evaluation> {
    let kmax = s.kmax();
    let [ccc, asym, c_half, c_3half] = shape_at(s, lag)?;
    let c0 = s.ccc(0)?;
    let (lo, hi) = search_range(lag, kmax);
    let mut best = (lo, f64::NEG_INFINITY);
    for k in lo..=hi {
        let c = s.ccc(k)?;
        if c > best.1 {
            best = (k, c);
        }
    }
    let (kp, cp) = best;
    let (mut peak_lag, mut peak) = (kp as f64, cp);
    if kp > lo && kp < hi {
        let cm = s.ccc(kp - 1)?;
        let cq = s.ccc(kp + 1)?;
        let den = cm - 2.0 * cp + cq;
        if den < 0.0 {
            let d = (0.5 * (cm - cq) / den).clamp(-0.5, 0.5);
            peak_lag += d;
            peak = (cp - 0.25 * (cm - cq) * d).min(1.0);
        }
    }
    let n = s.count() as f64;
    let (_, q1) = s.a1_sums(0);
    let (_, q2) = s.a2_sums();
    Some(Evaluation {
        ccc,
        tau: -lag / rate,
        ccc_peak: peak,
        tau_peak: -peak_lag / rate,
        rms1: (q1.max(0.0) / n).sqrt(),
        rms2: (q2.max(0.0) / n).sqrt(),
        asym,
        c0,
        c_half,
        c_3half,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::XorShift;

    /// The memo gives ccc_at's bits at every lag, on its first read and on every one
    /// after; a new memo on the same buffer reads the sums as they are now (nothing of
    /// the window before); a constant channel gives None through it too.
    #[test]
    fn the_memo_reads_what_ccc_at_computes() {
        let (n_win, kmax) = (400, 60);
        let mut s = CrossSums::new(n_win, kmax);
        let mut rng = XorShift::new(0x3c6e_f372_fe94_f82b);
        let mut buf = MemoBuffer::default();
        let mut push = |s: &mut CrossSums, n: usize, a2_const: bool| {
            for _ in 0..n {
                let a1 = rng.uniform() - 0.5;
                let a2 = if a2_const { 0.25 } else { 0.7 * a1 + 0.3 * (rng.uniform() - 0.5) };
                s.push(a1, a2);
            }
        };
        push(&mut s, n_win + kmax, false);
        let bits = |c: Option<f64>| c.map(f64::to_bits);
        let direct: Vec<_> = (0..=kmax).map(|k| bits(ccc_at(&s, k))).collect();
        assert!(direct.iter().all(Option::is_some));
        {
            let m = Memo::new(&s, &mut buf);
            for _ in 0..2 {
                for k in (0..=kmax).rev() {
                    assert_eq!(bits(m.ccc(k)), direct[k], "lag {k}");
                }
            }
        }
        // The window moves on: the same buffer, the new sums' values.
        push(&mut s, 97, false);
        let moved: Vec<_> = (0..=kmax).map(|k| bits(ccc_at(&s, k))).collect();
        assert_ne!(moved, direct);
        {
            let m = Memo::new(&s, &mut buf);
            for k in 0..=kmax {
                assert_eq!(bits(m.ccc(k)), moved[k], "lag {k} after the window moved");
            }
        }
        // a2 constant over the window: no C_k.
        push(&mut s, n_win + kmax, true);
        let m = Memo::new(&s, &mut buf);
        assert!((0..=kmax).all(|k| m.ccc(k).is_none() && ccc_at(&s, k).is_none()));
    }
}
