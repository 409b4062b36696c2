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
//! # Exactness: two forms of the same sums
//!
//! **Block form** (used when D > 1, D divides the hop of the reader — the detector's
//! `update_interval` in samples — and M/B ≤ hop/D for B = gcd(M, hop/D); the
//! defaults: hop 1024 = 64 grid points, M = 1024, B = 64, 16 blocks). The grid points
//! are cut into blocks of B consecutive ones (block j: grid points jB+1 … (j+1)B,
//! counted from the first). When a sample completes a block, its sums are computed
//! once, in one pass (the lags 16 at a time, the accumulators in registers) and kept in
//! a ring of the nb = M/B newest blocks:
//!
//! - cross sums B_j(k) = Σ_{g ∈ block j} a1[g−k]·a2[g] for every lag,
//! - Σa2, Σa2² over its grid points,
//! - Σa1, Σa1² over its B·D samples, per position in the D-sample cells.
//!
//! Because B divides hop/D, every evaluation falls at a block end (the newest grid
//! point closes a block), and because B divides M the window is exactly the nb newest
//! blocks. [`CrossSums::prepare`] (called by the detector before it reads) adds them,
//! oldest first: S_k, W2, Q2 and, for k < D, W1(k), Q1(k) (the window's a1 samples of
//! one cell position are those D·M samples back from the window's end that are k
//! before a grid point). For k ≥ D,
//! W1(k) = W1(k−D) − a1[g_M−k+D] + a1[g_M−k−(M−1)D] (and the same for Q1), at most
//! kmax/D steps from a fresh sum. Every term is a plain sum of the window's products in
//! a fixed order — nothing is ever subtracted from the cross sums and nothing is carried
//! from one window to the next, so there is no drift at all and the results depend
//! only on the samples in the window (and state save/restore keeps them bit for bit).
//! Per sample: two stores; per grid point one more; per block (B·D samples)
//! (kmax+1)·B multiply-adds; per evaluation nb·(kmax+1) additions.
//!
//! **Running form** (any other geometry, and D = 1: `sum_rate` = 0 or the filter off,
//! the full-rate sums, every grid sample's products added in time order).
//! Each grid point adds one product per lag and removes the one that left the window.
//! To keep the running sums from drifting (add-then-subtract rounding, or a large
//! transient that leaves a residue), a shadow copy of every sum accumulates the same
//! terms by additions only, starting at a window boundary; after M grid points it
//! equals the exact window sum and replaces the running one. The a1 sums W1, Q1 are
//! kept per residue class of the sample index mod D (U[n] = Σ_{j<M} a1[n − jD], one
//! class updated per sample, O(1)) with the same shadow scheme, and a short history of
//! U gives W1(k) = U[g_M − k]. The drift is therefore bounded by the rounding of at most
//! 2M updates, whatever the run length. Its sums can be read after any sample.
//!
//! Everything is allocated in [`CrossSums::new`]; [`CrossSums::push`] and
//! [`CrossSums::prepare`] do not allocate.

/// The sums of one window position, read by [`crate::ccc`]: the block form when the
/// geometry allows it (see the module documentation), else the running form.
#[derive(Clone, Debug, PartialEq)]
pub struct CrossSums {
    imp: Imp,
    n_win: usize,
    d: usize,
    m: usize,
    kmax: usize,
}

#[derive(Clone, Debug, PartialEq)]
enum Imp {
    Running(Running),
    Blocks(Blocks),
}

/// Greatest common divisor (gcd(0, b) = b).
fn gcd(mut a: usize, mut b: usize) -> usize {
    while a != 0 {
        (a, b) = (b % a, a);
    }
    b
}

impl CrossSums {
    /// Full-rate sums (D = 1) for windows of `n_win` samples and lags 0 ..= `kmax`.
    pub fn new(n_win: usize, kmax: usize) -> Self {
        Self::decimated(n_win, kmax, 1)
    }

    /// Sums for windows of `n_win` samples and lags 0 ..= `kmax`, products taken every
    /// `d` samples (M = round(n_win / d) grid points per window, at least 1), read at
    /// any time: the running form.
    pub fn decimated(n_win: usize, kmax: usize, d: usize) -> Self {
        Self::with_hop(n_win, kmax, d, 0)
    }

    /// Like [`CrossSums::decimated`], for a reader that looks at the sums only after
    /// sample numbers that are multiples of `hop` (the detector's evaluations; 0: at
    /// any time). The block form is used when D > 1, D divides the hop and the
    /// blocks of B = gcd(M, hop/D) grid points are at most hop/D per window; the
    /// running form otherwise.
    pub fn with_hop(n_win: usize, kmax: usize, d: usize, hop: usize) -> Self {
        assert!(n_win >= 1 && d >= 1);
        let m = ((n_win + d / 2) / d).max(1);
        let hop_grid = if hop > 0 && hop % d == 0 { hop / d } else { 0 };
        let b = gcd(m, hop_grid);
        let imp = if d > 1 && hop_grid > 0 && m / b <= hop_grid {
            Imp::Blocks(Blocks::new(n_win, kmax, d, b))
        } else {
            Imp::Running(Running::new(n_win, kmax, d))
        };
        CrossSums { imp, n_win, d, m, kmax }
    }

    /// Grid points per block, when the block form is used.
    pub fn block(&self) -> Option<usize> {
        match &self.imp {
            Imp::Blocks(b) => Some(b.b),
            Imp::Running(_) => None,
        }
    }

    /// The requested window length N (samples).
    pub fn window(&self) -> usize {
        self.n_win
    }

    /// Number of terms M of every window sum (= N when D = 1).
    #[inline]
    pub fn count(&self) -> usize {
        self.m
    }

    /// Decimation D of the product times.
    pub fn decimation(&self) -> usize {
        self.d
    }

    #[inline]
    pub fn kmax(&self) -> usize {
        self.kmax
    }

    /// Samples pushed since construction or [`CrossSums::reset`].
    pub fn pushed(&self) -> u64 {
        match &self.imp {
            Imp::Running(r) => r.pushed,
            Imp::Blocks(b) => b.pushed,
        }
    }

    /// Samples between the newest sample and the newest grid point (0 ..< D; before
    /// the first grid point as if one were at sample number −⌊D/2⌋).
    #[inline]
    pub fn delay(&self) -> usize {
        match &self.imp {
            Imp::Running(r) => r.delay(),
            Imp::Blocks(b) => b.d - b.until_grid,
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
        self.imp = match &self.imp {
            Imp::Running(_) => Imp::Running(Running::new(self.n_win, self.kmax, self.d)),
            Imp::Blocks(b) => Imp::Blocks(Blocks::new(self.n_win, self.kmax, self.d, b.b)),
        };
    }

    /// Adds sample n (a1, a2): in the running form its products at a grid point (and
    /// removes what left the window), in the block form the products of a block when
    /// this sample completes it.
    #[inline(always)]
    pub fn push(&mut self, a1: f64, a2: f64) {
        match &mut self.imp {
            Imp::Running(r) => r.push(a1, a2),
            Imp::Blocks(b) => b.push(a1, a2),
        }
    }

    /// Makes the window sums readable for the lags lo ..= hi (cross sums) and
    /// 0 ..= hi (a1 sums), and the a2 sums: in the block form, adds the blocks of the
    /// window (call it after a sample number that is a multiple of the hop, before
    /// [`CrossSums::cross`], [`CrossSums::a1_sums`] and [`CrossSums::a2_sums`]; other
    /// lags keep stale values); nothing in the running form (every lag is always
    /// readable).
    pub fn prepare(&mut self, lo: usize, hi: usize) {
        if let Imp::Blocks(b) = &mut self.imp {
            b.prepare(lo, hi);
        }
    }

    /// S_k for lag k (0 ..= kmax) at the newest grid point.
    #[inline]
    pub fn cross(&self, k: usize) -> f64 {
        match &self.imp {
            Imp::Running(r) => r.cross(k),
            Imp::Blocks(b) => b.cross(k),
        }
    }

    /// (Σa1, Σa1²) over the grid points of the window, a1 delayed by k samples.
    #[inline]
    pub fn a1_sums(&self, k: usize) -> (f64, f64) {
        match &self.imp {
            Imp::Running(r) => r.a1_sums(k),
            Imp::Blocks(b) => b.a1_sums(k),
        }
    }

    /// (Σa2, Σa2²) over the grid points of the window.
    #[inline]
    pub fn a2_sums(&self) -> (f64, f64) {
        match &self.imp {
            Imp::Running(r) => r.a2_sums(),
            Imp::Blocks(b) => (b.m2[0], b.m2[1]),
        }
    }

    /// a1[n − j] for j < M·D + kmax + 1 (for tests and tools).
    pub fn a1_back(&self, j: usize) -> f64 {
        match &self.imp {
            Imp::Running(r) => r.a1[r.p1 + r.len1 - j],
            Imp::Blocks(b) => b.a1[b.p1 + b.len1 - j],
        }
    }

    /// Everything, for FMU-state serialisation, in a fixed order.
    pub fn save(&self, out: &mut Vec<f64>) {
        match &self.imp {
            Imp::Running(r) => r.save(out),
            Imp::Blocks(b) => b.save(out),
        }
    }

    /// Number of f64 values [`CrossSums::save`] writes.
    pub fn saved_len(&self) -> usize {
        match &self.imp {
            Imp::Running(r) => r.saved_len(),
            Imp::Blocks(b) => b.saved_len(),
        }
    }

    /// The counters, for serialisation: every ring position and cycle follows from the
    /// number of samples pushed.
    pub fn counters(&self) -> [u64; 1] {
        [self.pushed()]
    }

    /// Restores what [`CrossSums::save`] and [`CrossSums::counters`] gave.
    pub fn restore(&mut self, v: &[f64], c: [u64; 1]) -> Result<(), String> {
        match &mut self.imp {
            Imp::Running(r) => r.restore(v, c),
            Imp::Blocks(b) => b.restore(v, c),
        }
    }
}

/// The block form: per-block sums computed once, when the block is complete.
#[derive(Clone, Debug, PartialEq)]
struct Blocks {
    d: usize,
    m: usize,
    kmax: usize,
    /// Grid points per block B and blocks per window nb = M / B.
    b: usize,
    nb: usize,
    /// a1 history at full rate, written twice (at p1 and p1 + len1) so the last `len1`
    /// samples are one contiguous slice. len1 = M·D + kmax + 1 + (B − 1)·D.
    a1: Vec<f64>,
    len1: usize,
    p1: usize,
    /// a2 at the grid points of the current block (`gi` of them so far), each twice
    /// (an SSE2 operand as it is).
    a2: Vec<Pair>,
    gi: usize,
    /// Samples until the next grid point (1 ..= D).
    until_grid: usize,
    /// The nb newest complete blocks, `stride` = kmax + 3 + 2D values each: the cross
    /// sums by reversed lag (kmax + 1 values), Σa2, Σa2², then Σa1 and Σa1² (D values
    /// each) by the position t = 0 ..< D of the sample in the block's D-sample cells
    /// (D − 1 − t samples before a grid point). Slot `bi` is the oldest (the next
    /// written).
    blk: Vec<f64>,
    stride: usize,
    bi: usize,
    /// The window sums of the last [`Blocks::prepare`]: cross sums by reversed lag
    /// (lags `ready` only), [W1, Q1] per lag (0 ..= ready.1), [W2, Q2].
    s: Vec<f64>,
    u: Vec<[f64; 2]>,
    m2: [f64; 2],
    ready: (usize, usize),
    pushed: u64,
}

impl Blocks {
    fn new(n_win: usize, kmax: usize, d: usize, b: usize) -> Self {
        let m = ((n_win + d / 2) / d).max(1);
        assert!(b >= 1 && m % b == 0);
        let nb = m / b;
        let len1 = m * d + kmax + 1 + (b - 1) * d;
        let stride = kmax + 3 + 2 * d;
        Blocks {
            d,
            m,
            kmax,
            b,
            nb,
            a1: vec![0.0; 2 * len1],
            len1,
            p1: 0,
            a2: vec![Pair([0.0; 2]); b],
            gi: 0,
            until_grid: d - d / 2,
            blk: vec![0.0; nb * stride],
            stride,
            bi: 0,
            s: vec![0.0; kmax + 1],
            u: vec![[0.0; 2]; kmax + 1],
            m2: [0.0; 2],
            ready: (1, 0),
            pushed: 0,
        }
    }

    #[inline(always)]
    fn push(&mut self, a1: f64, a2: f64) {
        let len1 = self.len1;
        let p1 = if self.p1 + 1 == len1 { 0 } else { self.p1 + 1 };
        self.p1 = p1;
        self.a1[p1] = a1;
        self.a1[p1 + len1] = a1;
        self.pushed += 1;
        self.until_grid -= 1;
        if self.until_grid == 0 {
            self.until_grid = self.d;
            self.a2[self.gi] = Pair([a2; 2]);
            self.gi += 1;
            if self.gi == self.b {
                self.gi = 0;
                self.close_block();
            }
        }
    }

    /// The sums of the block that the newest sample (a grid point) completes, into the
    /// oldest slot.
    #[inline(never)]
    fn close_block(&mut self) {
        let (d, b, kmax, stride) = (self.d, self.b, self.kmax, self.stride);
        let e = self.p1 + self.len1;
        let slot = &mut self.blk[self.bi * stride..(self.bi + 1) * stride];
        let (cross, rest) = slot.split_at_mut(kmax + 1);
        let (sq2, cls) = rest.split_at_mut(2);
        // Grid point j (oldest first) is g_j = newest − (B − 1 − j)·D; x[j·D + i] is
        // a1[g_j − kmax + i] = a1[g_j − k] for the reversed lag index i = kmax − k.
        let x = &self.a1[e - (b - 1) * d - kmax..=e];
        block_cross(cross, x, &self.a2, d);
        let (mut w, mut q) = (0.0, 0.0);
        for &Pair([a, _]) in &self.a2 {
            w += a;
            q += a * a;
        }
        sq2.copy_from_slice(&[w, q]);
        // The block's a1 samples, oldest first, one D-sample cell at a time.
        let (w1, q1) = cls.split_at_mut(d);
        w1.fill(0.0);
        q1.fill(0.0);
        for c in self.a1[e + 1 - b * d..=e].chunks_exact(d) {
            for ((w, q), &y) in w1.iter_mut().zip(q1.iter_mut()).zip(c) {
                *w += y;
                *q += y * y;
            }
        }
        self.bi = if self.bi + 1 == self.nb { 0 } else { self.bi + 1 };
    }

    /// The window sums from the nb newest blocks, oldest first (the window ends at the
    /// last grid point of the newest block): the cross sums for the lags lo ..= hi,
    /// the a1 sums for the lags 0 ..= hi.
    fn prepare(&mut self, lo: usize, hi: usize) {
        let (d, kmax, stride, nb, first) = (self.d, self.kmax, self.stride, self.nb, self.bi);
        let hi = hi.min(kmax);
        let lo = lo.min(hi);
        self.ready = (lo, hi);
        sum_blocks(&mut self.s[kmax - hi..=kmax - lo], &self.blk, stride, kmax - hi, first);
        let f = &self.blk[first * stride + kmax + 1..(first + 1) * stride];
        self.m2 = [f[0], f[1]];
        // W1(r), Q1(r) for r < D: the cell position t = D − 1 − r.
        let nr = d.min(hi + 1);
        for (r, u) in self.u[..nr].iter_mut().enumerate() {
            *u = [f[2 + d - 1 - r], f[2 + 2 * d - 1 - r]];
        }
        for j in (first + 1..nb).chain(0..first) {
            let f = &self.blk[j * stride + kmax + 1..(j + 1) * stride];
            self.m2[0] += f[0];
            self.m2[1] += f[1];
            for (r, u) in self.u[..nr].iter_mut().enumerate() {
                u[0] += f[2 + d - 1 - r];
                u[1] += f[2 + 2 * d - 1 - r];
            }
        }
        if hi < d {
            return;
        }
        // W1(k) = W1(k − D) − a1[g − (k − D)] + a1[g − (k − D) − M·D], g the newest
        // grid point of the window (D·gi + delay samples before the newest sample):
        // a1[g − j] for j = k − D = 0 ..= hi − D.
        let back = (self.d - self.until_grid) + self.gi * d;
        let g = self.p1 + self.len1 - back;
        let md = self.m * d;
        let span = hi - d;
        let outs = &self.a1[g - span..=g];
        let inns = &self.a1[g - span - md..=g - md];
        let (lower, upper) = self.u.split_at_mut(d);
        let upper = &mut upper[..=span];
        for (j, (&o, &i)) in outs.iter().rev().zip(inns.iter().rev()).enumerate() {
            let p = if j < d { lower[j] } else { upper[j - d] };
            upper[j] = [p[0] - o + i, p[1] - o * o + i * i];
        }
    }

    /// The cross sum S_k (k among the lags of the last [`Blocks::prepare`]).
    #[inline]
    fn cross(&self, k: usize) -> f64 {
        debug_assert!(self.ready.0 <= k && k <= self.ready.1, "lag {k} not prepared");
        self.s[self.kmax - k]
    }

    #[inline]
    fn a1_sums(&self, k: usize) -> (f64, f64) {
        debug_assert!(k <= self.ready.1, "lag {k} not prepared");
        (self.u[k][0], self.u[k][1])
    }

    fn save(&self, out: &mut Vec<f64>) {
        out.extend_from_slice(&self.a1[..self.len1]);
        out.extend(self.a2.iter().map(|p| p.0[0]));
        out.extend_from_slice(&self.blk);
    }

    fn saved_len(&self) -> usize {
        self.len1 + self.b + self.blk.len()
    }

    fn restore(&mut self, v: &[f64], c: [u64; 1]) -> Result<(), String> {
        if v.len() != self.saved_len() {
            return Err(format!("window data: {} values, expected {}", v.len(), self.saved_len()));
        }
        let (a1, rest) = v.split_at(self.len1);
        let (a2, blk) = rest.split_at(self.b);
        let len1 = self.len1;
        self.a1[..len1].copy_from_slice(a1);
        self.a1[len1..].copy_from_slice(a1);
        self.a2.iter_mut().zip(a2).for_each(|(p, &a)| *p = Pair([a; 2]));
        self.blk.copy_from_slice(blk);
        let p = c[0];
        let (d64, b64) = (self.d as u64, self.b as u64);
        // Sample number c is a grid point when (c + ⌊D/2⌋) mod D = 0.
        let lag_off = d64 / 2;
        let grids = (p + lag_off) / d64;
        self.pushed = p;
        self.p1 = (p % len1 as u64) as usize;
        self.until_grid = ((grids + 1) * d64 - lag_off - p) as usize;
        self.gi = (grids % b64) as usize;
        self.bi = ((grids / b64) % self.nb as u64) as usize;
        self.ready = (1, 0);
        Ok(())
    }
}

/// Two copies of one value, 16-byte aligned: an SSE2 memory operand.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(16))]
struct Pair([f64; 2]);

/// Lags per register tile of [`block_cross`] and [`sum_blocks`].
const TILE: usize = 16;

/// out[i] = Σ_j x[j·D + i]·a2[j], j = 0 .. a2.len() in that order, for every i: the
/// cross sums of one block. Lags are taken 16 at a time with the accumulators in
/// registers (two lags per SSE2 instruction, x86_64; elsewhere one lag at a time):
/// each lane is the scalar sum 0 + x·a + x·a + … in the same order, without fused
/// multiply-adds, so the results do not depend on the vector width.
fn block_cross(out: &mut [f64], x: &[f64], a2: &[Pair], d: usize) {
    let n = out.len();
    assert!(!a2.is_empty() && x.len() >= (a2.len() - 1) * d + n);
    // Tiles of 16 lags in SSE2 on x86-64; elsewhere the lag-by-lag loop below does all.
    let tiles = if cfg!(target_arch = "x86_64") { n / TILE } else { 0 };
    #[cfg(target_arch = "x86_64")]
    for t in 0..tiles {
        use std::arch::x86_64::*;
        let i0 = t * TILE;
        // SAFETY: the loads reach x[(len(a2) − 1)·D + i0 + 15] < x.len() (asserted
        // above, i0 + 16 ≤ n), the stores out[i0 + 15] < n; SSE2 is part of x86_64;
        // `Pair` is 16-byte aligned.
        unsafe {
            let mut acc = [_mm_setzero_pd(); TILE / 2];
            let mut p = x.as_ptr().add(i0);
            for a in a2 {
                let av = _mm_load_pd(a.0.as_ptr());
                for (l, acc) in acc.iter_mut().enumerate() {
                    *acc = _mm_add_pd(*acc, _mm_mul_pd(_mm_loadu_pd(p.add(2 * l)), av));
                }
                p = p.add(d);
            }
            let o = out.as_mut_ptr().add(i0);
            for (l, acc) in acc.iter().enumerate() {
                _mm_storeu_pd(o.add(2 * l), *acc);
            }
        }
    }
    for i in tiles * TILE..n {
        let mut acc = 0.0;
        for (j, a) in a2.iter().enumerate() {
            acc += x[j * d + i] * a.0[0];
        }
        out[i] = acc;
    }
}

/// out[i] = the sum of blk[j·stride + off + i] over the blocks j (`stride` values
/// each), oldest first: block `first`, first + 1, …, wrapping around. 16 values at a
/// time with the accumulators in registers; each lane is the scalar sum in that order.
fn sum_blocks(out: &mut [f64], blk: &[f64], stride: usize, off: usize, first: usize) {
    let n = out.len();
    let nb = blk.len() / stride;
    assert!(off + n <= stride && first < nb && blk.len() == nb * stride);
    // Tiles of 16 lags in SSE2 on x86-64; elsewhere the lag-by-lag loop below does all.
    let tiles = if cfg!(target_arch = "x86_64") { n / TILE } else { 0 };
    let at = |j: usize, i: usize| j * stride + off + i;
    #[cfg(target_arch = "x86_64")]
    for t in 0..tiles {
        use std::arch::x86_64::*;
        let i0 = t * TILE;
        // SAFETY: every block j < nb is read at off + i0 ..< off + i0 + 16 ≤ stride
        // (asserted above), out at i0 ..< i0 + 16 ≤ n; SSE2 is part of x86_64.
        unsafe {
            let load = |j: usize, l: usize| _mm_loadu_pd(blk.as_ptr().add(at(j, i0 + 2 * l)));
            let mut acc = [_mm_setzero_pd(); TILE / 2];
            for (l, acc) in acc.iter_mut().enumerate() {
                *acc = load(first, l);
            }
            for j in first + 1..nb {
                for (l, acc) in acc.iter_mut().enumerate() {
                    *acc = _mm_add_pd(*acc, load(j, l));
                }
            }
            for j in 0..first {
                for (l, acc) in acc.iter_mut().enumerate() {
                    *acc = _mm_add_pd(*acc, load(j, l));
                }
            }
            let o = out.as_mut_ptr().add(i0);
            for (l, acc) in acc.iter().enumerate() {
                _mm_storeu_pd(o.add(2 * l), *acc);
            }
        }
    }
    for i in tiles * TILE..n {
        let mut acc = blk[at(first, i)];
        for j in (first + 1..nb).chain(0..first) {
            acc += blk[at(j, i)];
        }
        out[i] = acc;
    }
}

/// The running-sum form (any geometry; D = 1 always uses it).
#[derive(Clone, Debug, PartialEq)]
struct Running {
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

impl Running {
    /// Sums for windows of `n_win` samples and lags 0 ..= `kmax`, products taken every
    /// `d` samples (M = round(n_win / d) grid points per window, at least 1).
    fn new(n_win: usize, kmax: usize, d: usize) -> Self {
        assert!(n_win >= 1 && d >= 1);
        let m = ((n_win + d / 2) / d).max(1);
        let len1 = m * d + kmax + 1;
        let len2 = m + 1;
        let lh = kmax + d;
        let lag_off = d / 2;
        Running {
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

    /// Samples between the newest sample and the newest grid point (0 ..< D; before
    /// the first grid point as if one were at sample number −⌊D/2⌋).
    #[inline]
    fn delay(&self) -> usize {
        // The newest sample has class cls − 1; the grid class is D − 1 − ⌊D/2⌋.
        let s = self.cls + self.lag_off;
        if s >= self.d {
            s - self.d
        } else {
            s
        }
    }

    /// Adds sample n (a1, a2) and, at a grid point, its products; removes what left the
    /// window. Not inlined: it does O(lags) work at every grid point, and
    /// [`CrossSums::push`] stays small enough to inline for the block form.
    #[inline(never)]
    fn push(&mut self, a1: f64, a2: f64) {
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
    fn cross(&self, k: usize) -> f64 {
        self.s[self.kmax - k]
    }

    /// (Σa1, Σa1²) over the grid points of the window, a1 delayed by k samples.
    #[inline]
    fn a1_sums(&self, k: usize) -> (f64, f64) {
        // U at sample n − delay − k (< lh samples back).
        let back = self.delay() + k;
        let i = if back <= self.ph { self.ph - back } else { self.ph + self.lh - back };
        let u = self.u1h[i];
        (u[0], u[1])
    }

    /// (Σa2, Σa2²) over the grid points of the window.
    #[inline]
    fn a2_sums(&self) -> (f64, f64) {
        (self.m2[0], self.m2[1])
    }

    /// Everything, for FMU-state serialisation, in a fixed order.
    fn save(&self, out: &mut Vec<f64>) {
        out.extend_from_slice(&self.a1[..self.len1]);
        out.extend_from_slice(&self.a2[..self.len2]);
        out.extend_from_slice(&self.s);
        out.extend_from_slice(&self.s_shadow);
        out.extend_from_slice(&self.m2);
        out.extend_from_slice(&self.m2_shadow);
        self.r1.iter().chain(&self.r1_shadow).chain(&self.u1h).for_each(|x| out.extend_from_slice(x));
    }

    /// Number of f64 values [`Running::save`] writes.
    fn saved_len(&self) -> usize {
        self.len1 + self.len2 + 2 * (self.kmax + 1) + 4 + 4 * self.d + 2 * self.lh
    }

    /// Restores what [`Running::save`] and [`Running::counters`] gave.
    fn restore(&mut self, v: &[f64], c: [u64; 1]) -> Result<(), String> {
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
        let pairs = |x: &[f64], out: &mut [[f64; 2]]| {
            out.iter_mut().zip(x.chunks_exact(2)).for_each(|(o, p)| *o = [p[0], p[1]])
        };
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
