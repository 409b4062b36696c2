//! Sliding-window sums for the CCC over a range of integer lags, on a decimated grid of
//! product times: O(lags / D) per sample.
//!
//! # What is summed
//!
//! A window of N samples (indices n−N+1 … n for the newest sample n) is represented by
//! M = max(1, round(N/D)) *grid points* g spaced D samples apart, the newest g_M ≤ n.
//! For every integer lag k = 0 … `kmax` (a1 delayed by k samples, full resolution):
//!
//! - S_k   = Σ_g a1[g−k]·a2[g]             (cross sums, one per lag)
//! - W2, Q2 = Σ_g a2[g], Σ_g a2[g]²
//! - W1(k), Q1(k) = Σ_g a1[g−k], Σ_g a1[g−k]²  (a1 on the same, shifted index set)
//!
//! The Pearson coefficient of [`crate::ccc`] uses these M terms for the cross sum *and*
//! for both normalisations, so it is the exact Pearson coefficient of the M pairs
//! (a1[g−k], a2[g]) and |C| ≤ 1 by Cauchy–Schwarz.
//!
//! # Why the grid is enough (D > 1 only after the band-pass)
//!
//! After the band-pass both channels are band-limited to f_hi = V/λ_min, so every
//! product a1[m−k]·a2[m] is band-limited to 2 f_hi; its window sum is the DC of the
//! product over the window. Sampling the product every D samples aliases to DC only the
//! product content at multiples of f_s/D: none while f_s/D > 2 f_hi (besides what the
//! filter skirts leave above f_hi). The grid points sit at the centres of the N/D cells
//! of D samples that tile the window (the newest one ⌊D/2⌋ samples before n, see
//! below), so the decimated sum is a midpoint rule of the full one: the remaining
//! difference is the rectangular window's leakage at the cell scale, ~1e-4 of σ1σ2 or
//! less (measured in the tests). With D = 1 (filter off, or `sum_rate` = 0) every
//! sample is a grid point and the sums are the plain full-rate window sums.
//!
//! # Grid phase, window and hop not multiples of D
//!
//! Sample number c (1-based since construction) is a grid point when
//! (c + ⌊D/2⌋) mod D = 0. The detector evaluates after samples c = j·hop: when D divides
//! the hop (the defaults: hop 1024, D = 16 at 2048 Hz), the newest grid point is ⌊D/2⌋
//! samples before the newest sample, and when D also divides N the M grid points are
//! the centres of the M cells of D samples that tile the window n−N+1 … n (exactly for
//! odd D, half a sample early for even D). Otherwise the window is the M newest grid
//! points (a span of M·D samples, within D/2 samples of N), the newest of them
//! [`CrossSums::delay`] < D samples before the newest sample: the window ends at most
//! D − 1 samples (8 ms at 2048 Hz and D = 16, 0.1 % of an 8 s window) early.
//!
//! # Exactness
//!
//! Each grid point adds one product per lag and removes the one that left the window.
//! To keep the running sums from drifting (add-then-subtract rounding, or a large
//! transient that leaves a residue), a shadow copy of every sum accumulates the same
//! terms by additions only, starting at a window boundary; after M grid points it
//! equals the exact window sum and replaces the running one. The a1 sums W1, Q1 are
//! kept per residue class of the sample index mod D (U[n] = Σ_{j<M} a1[n − jD], one
//! class updated per sample, O(1)) with the same shadow scheme, and a short history of
//! U gives W1(k) = U[g_M − k]. The drift is therefore bounded by the rounding of at most
//! 2M updates, whatever the run length.
//!
//! Everything is allocated in [`CrossSums::new`]; [`CrossSums::push`] does not allocate.

/// The sums of one window position, read by [`crate::ccc`].
#[derive(Clone, Debug, PartialEq)]
pub struct CrossSums {
    /// Requested window length N (samples).
    n_win: usize,
    /// Decimation D of the product times.
    d: usize,
    /// Grid points per window M.
    m: usize,
    kmax: usize,
    /// Grid phase ⌊D/2⌋.
    lag_off: usize,
    /// a1 history at full rate, written twice (at p1 and p1 + len1) so the last `len1`
    /// samples are one contiguous slice. len1 = M·D + kmax + 1.
    a1: Vec<f64>,
    len1: usize,
    p1: usize,
    /// a2 at the grid points (doubled like `a1`), len2 = M + 1.
    a2: Vec<f64>,
    len2: usize,
    p2: usize,
    /// Cross sums stored by reversed lag: `s[i]` is S_k for k = kmax − i.
    s: Vec<f64>,
    s_shadow: Vec<f64>,
    /// [W2, Q2] running, and their shadows.
    m2: [f64; 2],
    m2_shadow: [f64; 2],
    /// Strided a1 sums [Σa1, Σa1²] per residue class (D of them), and their shadows.
    r1: Vec<[f64; 2]>,
    r1_shadow: Vec<[f64; 2]>,
    /// M·D.
    md: usize,
    /// Residue class (sample number − 1) mod D of the next sample; the samples of class
    /// D − 1 − ⌊D/2⌋ are the grid points.
    cls: usize,
    grid_cls: usize,
    /// Rounds of D samples since the strided shadows started (0 .. M).
    round: usize,
    /// History of U = the strided sums at each of the last kmax + D samples (a ring,
    /// `ph` the newest).
    u1h: Vec<[f64; 2]>,
    lh: usize,
    ph: usize,
    /// Grid points since the cross-sum shadows started (0 .. M).
    grid_n: usize,
    /// Samples pushed since the last reset.
    pushed: u64,
}

impl CrossSums {
    /// Full-rate sums (D = 1) for windows of `n_win` samples and lags 0 ..= `kmax`.
    pub fn new(n_win: usize, kmax: usize) -> Self {
        Self::decimated(n_win, kmax, 1)
    }

    /// Sums for windows of `n_win` samples and lags 0 ..= `kmax`, products taken every
    /// `d` samples (M = round(n_win / d) grid points per window, at least 1).
    pub fn decimated(n_win: usize, kmax: usize, d: usize) -> Self {
        assert!(n_win >= 1 && d >= 1);
        let m = ((n_win + d / 2) / d).max(1);
        let len1 = m * d + kmax + 1;
        let len2 = m + 1;
        let lh = kmax + d;
        let lag_off = d / 2;
        CrossSums {
            n_win,
            d,
            m,
            kmax,
            lag_off,
            a1: vec![0.0; 2 * len1],
            len1,
            p1: 0,
            a2: vec![0.0; 2 * len2],
            len2,
            p2: 0,
            s: vec![0.0; kmax + 1],
            s_shadow: vec![0.0; kmax + 1],
            m2: [0.0; 2],
            m2_shadow: [0.0; 2],
            r1: vec![[0.0; 2]; d],
            r1_shadow: vec![[0.0; 2]; d],
            md: m * d,
            cls: 0,
            grid_cls: d - 1 - lag_off,
            round: 0,
            u1h: vec![[0.0; 2]; lh],
            lh,
            ph: 0,
            grid_n: 0,
            pushed: 0,
        }
    }

    /// The requested window length N (samples).
    pub fn window(&self) -> usize {
        self.n_win
    }

    /// Number of terms M of every window sum (= N when D = 1).
    pub fn count(&self) -> usize {
        self.m
    }

    /// Decimation D of the product times.
    pub fn decimation(&self) -> usize {
        self.d
    }

    pub fn kmax(&self) -> usize {
        self.kmax
    }

    /// Samples pushed since construction or [`CrossSums::reset`].
    pub fn pushed(&self) -> u64 {
        self.pushed
    }

    /// Samples between the newest sample and the newest grid point (0 ..< D; before
    /// the first grid point as if one were at sample number −⌊D/2⌋).
    #[inline]
    pub fn delay(&self) -> usize {
        // The newest sample has class cls − 1; the grid class is D − 1 − ⌊D/2⌋.
        let s = self.cls + self.lag_off;
        if s >= self.d {
            s - self.d
        } else {
            s
        }
    }

    /// Consecutive usable samples (ending with the newest) the current window needs: it
    /// reaches back to a1 at the oldest grid point − kmax (plus one, as the full-rate
    /// window always asked).
    pub fn needed(&self) -> u64 {
        (self.delay() + (self.m - 1) * self.d + self.kmax + 2) as u64
    }

    /// Forgets all samples (the sums restart from an empty, zero-padded window).
    pub fn reset(&mut self) {
        *self = CrossSums::decimated(self.n_win, self.kmax, self.d);
    }

    /// Adds sample n (a1, a2) and, at a grid point, its products; removes what left the
    /// window.
    #[inline]
    pub fn push(&mut self, a1: f64, a2: f64) {
        // Counters in locals: the stores into the buffers below cannot change them.
        let (len1, md, d) = (self.len1, self.md, self.d);
        let p1 = if self.p1 + 1 == len1 { 0 } else { self.p1 + 1 };
        self.p1 = p1;
        // Newest sample of a1 is at index e = p1 + len1; a1[n − j] = buf[e − j].
        let e = p1 + len1;
        let buf = &mut self.a1[..];
        buf[p1] = a1;
        buf[e] = a1;
        let a1_old = buf[e - md];
        // The strided sum of this sample's residue class.
        let c = self.cls;
        let adds = [a1, a1 * a1];
        let subs = [a1_old, a1_old * a1_old];
        let (r, sh) = (&mut self.r1[c], &mut self.r1_shadow[c]);
        for i in 0..2 {
            r[i] += adds[i] - subs[i];
            sh[i] += adds[i];
        }
        let round = self.round;
        if round + 1 == self.m {
            // The shadow of this class now holds its exact sum over the last M samples.
            *r = *sh;
            *sh = [0.0; 2];
        }
        let u = *r;
        let lh = self.lh;
        let ph = if self.ph + 1 == lh { 0 } else { self.ph + 1 };
        self.ph = ph;
        self.u1h[ph] = u;
        self.pushed += 1;
        self.cls = if c + 1 == d {
            self.round = if round + 1 == self.m { 0 } else { round + 1 };
            0
        } else {
            c + 1
        };
        if c == self.grid_cls {
            self.grid_point(a2);
        }
    }

    /// The products of the newest sample (a grid point) for every lag.
    #[inline]
    fn grid_point(&mut self, a2: f64) {
        let (len1, len2, m, kmax) = (self.len1, self.len2, self.m, self.kmax);
        self.p2 = if self.p2 + 1 == len2 { 0 } else { self.p2 + 1 };
        self.a2[self.p2] = a2;
        self.a2[self.p2 + len2] = a2;
        let a2_old = self.a2[self.p2 + len2 - m];
        let e = self.p1 + len1;
        let md = self.md;
        let recent = &self.a1[e - kmax..=e];
        let old = &self.a1[e - md - kmax..=e - md];
        cross_update(&mut self.s, &mut self.s_shadow, recent, old, a2, a2_old);
        let adds = [a2, a2 * a2];
        let subs = [a2_old, a2_old * a2_old];
        for i in 0..2 {
            self.m2[i] += adds[i] - subs[i];
            self.m2_shadow[i] += adds[i];
        }
        self.grid_n += 1;
        if self.grid_n == m {
            // The shadows now hold the exact sums of this window.
            std::mem::swap(&mut self.s, &mut self.s_shadow);
            self.s_shadow.iter_mut().for_each(|x| *x = 0.0);
            self.m2 = self.m2_shadow;
            self.m2_shadow = [0.0; 2];
            self.grid_n = 0;
        }
    }

    /// S_k for lag k (0 ..= kmax) at the newest grid point.
    #[inline]
    pub fn cross(&self, k: usize) -> f64 {
        self.s[self.kmax - k]
    }

    /// (Σa1, Σa1²) over the grid points of the window, a1 delayed by k samples.
    #[inline]
    pub fn a1_sums(&self, k: usize) -> (f64, f64) {
        // U at sample n − delay − k (< lh samples back).
        let back = self.delay() + k;
        let i = if back <= self.ph { self.ph - back } else { self.ph + self.lh - back };
        let u = self.u1h[i];
        (u[0], u[1])
    }

    /// (Σa2, Σa2²) over the grid points of the window.
    #[inline]
    pub fn a2_sums(&self) -> (f64, f64) {
        (self.m2[0], self.m2[1])
    }

    /// a1[n − j] for j < M·D + kmax + 1 (for tests and tools).
    pub fn a1_back(&self, j: usize) -> f64 {
        self.a1[self.p1 + self.len1 - j]
    }

    /// Everything, for FMU-state serialisation, in a fixed order.
    pub fn save(&self, out: &mut Vec<f64>) {
        out.extend_from_slice(&self.a1[..self.len1]);
        out.extend_from_slice(&self.a2[..self.len2]);
        out.extend_from_slice(&self.s);
        out.extend_from_slice(&self.s_shadow);
        out.extend_from_slice(&self.m2);
        out.extend_from_slice(&self.m2_shadow);
        self.r1.iter().chain(&self.r1_shadow).chain(&self.u1h).for_each(|x| out.extend_from_slice(x));
    }

    /// Number of f64 values [`CrossSums::save`] writes.
    pub fn saved_len(&self) -> usize {
        self.len1 + self.len2 + 2 * (self.kmax + 1) + 4 + 4 * self.d + 2 * self.lh
    }

    /// The counters, for serialisation: every ring position and cycle follows from the
    /// number of samples pushed.
    pub fn counters(&self) -> [u64; 1] {
        [self.pushed]
    }

    /// Restores what [`CrossSums::save`] and [`CrossSums::counters`] gave.
    pub fn restore(&mut self, v: &[f64], c: [u64; 1]) -> Result<(), String> {
        if v.len() != self.saved_len() {
            return Err(format!("window data: {} values, expected {}", v.len(), self.saved_len()));
        }
        let mut it = v;
        let mut take = |n: usize| {
            let (a, b) = it.split_at(n);
            it = b;
            a
        };
        let (len1, len2, lh, d) = (self.len1, self.len2, self.lh, self.d);
        let a1 = take(len1);
        self.a1[..len1].copy_from_slice(a1);
        self.a1[len1..].copy_from_slice(a1);
        let a2 = take(len2);
        self.a2[..len2].copy_from_slice(a2);
        self.a2[len2..].copy_from_slice(a2);
        self.s.copy_from_slice(take(self.kmax + 1));
        self.s_shadow.copy_from_slice(take(self.kmax + 1));
        self.m2.copy_from_slice(take(2));
        self.m2_shadow.copy_from_slice(take(2));
        let pairs = |x: &[f64], out: &mut [[f64; 2]]| out.iter_mut().zip(x.chunks_exact(2)).for_each(|(o, p)| *o = [p[0], p[1]]);
        pairs(take(2 * d), &mut self.r1);
        pairs(take(2 * d), &mut self.r1_shadow);
        pairs(take(2 * lh), &mut self.u1h);
        let p = c[0];
        let (d64, m64) = (d as u64, self.m as u64);
        // Sample number c is a grid point when (c + ⌊D/2⌋) mod D = 0.
        let grids = (p + self.lag_off as u64) / d64;
        self.pushed = p;
        self.p1 = (p % len1 as u64) as usize;
        self.ph = (p % lh as u64) as usize;
        self.cls = (p % d64) as usize;
        self.round = ((p / d64) % m64) as usize;
        self.p2 = (grids % len2 as u64) as usize;
        self.grid_n = (grids % m64) as usize;
        Ok(())
    }
}

/// S[i] += x[i]·a2 − y[i]·a2_old and the shadow += x[i]·a2, for all lags: the hot loop
/// (two lags per SSE2 instruction; the same operations in the same order as the
/// scalar form, so the results do not depend on the vector width).
#[inline]
fn cross_update(s: &mut [f64], sh: &mut [f64], x: &[f64], y: &[f64], a2: f64, a2_old: f64) {
    let n = s.len();
    let (sh, x, y) = (&mut sh[..n], &x[..n], &y[..n]);
    for i in 0..n {
        let add = x[i] * a2;
        s[i] += add - y[i] * a2_old;
        sh[i] += add;
    }
}
