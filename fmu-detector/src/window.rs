//! Sliding-window sums for the CCC over a range of integer lags, O(lags) per sample.
//!
//! For the newest sample index n, a window of `n_win` samples of a2 (indices
//! n−N+1 … n) and the lag k = 0 … `kmax` (a1 delayed by k samples):
//!
//! - S_k  = Σ a1[m−k]·a2[m]           (cross sums, one per lag)
//! - W2, Q2 = Σ a2[m], Σ a2[m]²       (current window)
//! - W1, Q1 = Σ a1[m], Σ a1[m]² over the window ending at n; the values at n−k,
//!   kept in a short history, are the a1 sums of the window delayed by k.
//!
//! Each new sample adds one product per lag and removes the one that left the window.
//! To keep the running sums from drifting (add-then-subtract rounding, or a large
//! transient that leaves a residue), a shadow copy of every sum accumulates the same
//! products by additions only, starting at a window boundary; after N samples it
//! equals the exact window sum and replaces the running one. The drift is therefore
//! bounded by the rounding of at most 2N updates, whatever the run length, at the
//! price of one more addition per lag and sample. Everything is allocated in
//! [`CrossSums::new`]; [`CrossSums::push`] does not allocate.

/// The sums of one window position, read by [`crate::ccc`].
#[derive(Clone, Debug, PartialEq)]
pub struct CrossSums {
    n_win: usize,
    kmax: usize,
    /// a1 history, written twice (at p and p + len1) so the last `len1` samples are one
    /// contiguous slice.
    a1: Vec<f64>,
    a2: Vec<f64>,
    len1: usize,
    len2: usize,
    p1: usize,
    p2: usize,
    /// Cross sums stored by reversed lag: `s[i]` is S_k for k = kmax − i.
    s: Vec<f64>,
    s_shadow: Vec<f64>,
    /// [W1, Q1, W2, Q2] running, and their shadows.
    m: [f64; 4],
    m_shadow: [f64; 4],
    /// History of W1 and Q1 for the last kmax + 1 samples (doubled like `a1`).
    w1h: Vec<f64>,
    q1h: Vec<f64>,
    ph: usize,
    /// Samples since the shadows started.
    shadow_n: usize,
    /// Samples pushed since the last reset.
    pushed: u64,
}

impl CrossSums {
    /// Sums for windows of `n_win` samples and lags 0 ..= `kmax`.
    pub fn new(n_win: usize, kmax: usize) -> Self {
        assert!(n_win >= 1);
        let len1 = n_win + kmax + 1;
        let len2 = n_win + 1;
        CrossSums {
            n_win,
            kmax,
            a1: vec![0.0; 2 * len1],
            a2: vec![0.0; 2 * len2],
            len1,
            len2,
            p1: 0,
            p2: 0,
            s: vec![0.0; kmax + 1],
            s_shadow: vec![0.0; kmax + 1],
            m: [0.0; 4],
            m_shadow: [0.0; 4],
            w1h: vec![0.0; 2 * (kmax + 1)],
            q1h: vec![0.0; 2 * (kmax + 1)],
            ph: 0,
            shadow_n: 0,
            pushed: 0,
        }
    }

    pub fn window(&self) -> usize {
        self.n_win
    }

    pub fn kmax(&self) -> usize {
        self.kmax
    }

    /// Samples pushed since construction or [`CrossSums::reset`].
    pub fn pushed(&self) -> u64 {
        self.pushed
    }

    /// Forgets all samples (the sums restart from an empty, zero-padded window).
    pub fn reset(&mut self) {
        let (n, k) = (self.n_win, self.kmax);
        *self = CrossSums::new(n, k);
    }

    /// Adds sample n (a1, a2) and removes what left the window.
    #[inline]
    pub fn push(&mut self, a1: f64, a2: f64) {
        let (len1, len2, n, kmax) = (self.len1, self.len2, self.n_win, self.kmax);
        self.p1 = if self.p1 + 1 == len1 { 0 } else { self.p1 + 1 };
        self.p2 = if self.p2 + 1 == len2 { 0 } else { self.p2 + 1 };
        self.a1[self.p1] = a1;
        self.a1[self.p1 + len1] = a1;
        self.a2[self.p2] = a2;
        self.a2[self.p2 + len2] = a2;
        // Newest sample of a1 is at index e = p1 + len1; a1[n − j] = buf[e − j].
        let e = self.p1 + len1;
        let a2_old = self.a2[self.p2 + len2 - n];
        let a1_old = self.a1[e - n];
        let recent = &self.a1[e - kmax..=e];
        let old = &self.a1[e - n - kmax..=e - n];
        for (((s, sh), &x), &y) in self.s.iter_mut().zip(self.s_shadow.iter_mut()).zip(recent).zip(old) {
            let add = x * a2;
            *s += add - y * a2_old;
            *sh += add;
        }
        let adds = [a1, a1 * a1, a2, a2 * a2];
        let subs = [a1_old, a1_old * a1_old, a2_old, a2_old * a2_old];
        for i in 0..4 {
            self.m[i] += adds[i] - subs[i];
            self.m_shadow[i] += adds[i];
        }
        self.shadow_n += 1;
        if self.shadow_n == n {
            // The shadows now hold the exact sums of this window.
            std::mem::swap(&mut self.s, &mut self.s_shadow);
            self.s_shadow.iter_mut().for_each(|x| *x = 0.0);
            self.m = self.m_shadow;
            self.m_shadow = [0.0; 4];
            self.shadow_n = 0;
        }
        let lh = kmax + 1;
        self.ph = if self.ph + 1 == lh { 0 } else { self.ph + 1 };
        self.w1h[self.ph] = self.m[0];
        self.w1h[self.ph + lh] = self.m[0];
        self.q1h[self.ph] = self.m[1];
        self.q1h[self.ph + lh] = self.m[1];
        self.pushed += 1;
    }

    /// S_k for lag k (0 ..= kmax).
    #[inline]
    pub fn cross(&self, k: usize) -> f64 {
        self.s[self.kmax - k]
    }

    /// (Σa1, Σa1²) over the window delayed by k samples.
    #[inline]
    pub fn a1_sums(&self, k: usize) -> (f64, f64) {
        let i = self.ph + self.kmax + 1 - k;
        (self.w1h[i], self.q1h[i])
    }

    /// (Σa2, Σa2²) over the current window.
    #[inline]
    pub fn a2_sums(&self) -> (f64, f64) {
        (self.m[2], self.m[3])
    }

    /// a1[n − j] for j ≤ window + kmax, a2[n − j] for j ≤ window (for tests and tools).
    pub fn a1_back(&self, j: usize) -> f64 {
        self.a1[self.p1 + self.len1 - j]
    }
    pub fn a2_back(&self, j: usize) -> f64 {
        self.a2[self.p2 + self.len2 - j]
    }

    /// Everything, for FMU-state serialisation, in a fixed order.
    pub fn save(&self, out: &mut Vec<f64>) {
        out.extend_from_slice(&self.a1[..self.len1]);
        out.extend_from_slice(&self.a2[..self.len2]);
        out.extend_from_slice(&self.s);
        out.extend_from_slice(&self.s_shadow);
        out.extend_from_slice(&self.m);
        out.extend_from_slice(&self.m_shadow);
        out.extend_from_slice(&self.w1h[..self.kmax + 1]);
        out.extend_from_slice(&self.q1h[..self.kmax + 1]);
    }

    /// Number of f64 values [`CrossSums::save`] writes.
    pub fn saved_len(&self) -> usize {
        self.len1 + self.len2 + 4 * (self.kmax + 1) + 8
    }

    /// The counters, for serialisation: (p1, p2, ph, shadow_n, pushed).
    pub fn counters(&self) -> [u64; 5] {
        [self.p1 as u64, self.p2 as u64, self.ph as u64, self.shadow_n as u64, self.pushed]
    }

    /// Restores what [`CrossSums::save`] and [`CrossSums::counters`] gave.
    pub fn restore(&mut self, v: &[f64], c: [u64; 5]) -> Result<(), String> {
        if v.len() != self.saved_len() {
            return Err(format!("window data: {} values, expected {}", v.len(), self.saved_len()));
        }
        let lh = self.kmax + 1;
        if c[0] as usize >= self.len1 || c[1] as usize >= self.len2 || c[2] as usize >= lh || c[3] as usize >= self.n_win {
            return Err("window data: ring positions out of range".into());
        }
        let mut it = v;
        let mut take = |n: usize| {
            let (a, b) = it.split_at(n);
            it = b;
            a
        };
        let a1 = take(self.len1).to_vec();
        let a2 = take(self.len2).to_vec();
        self.a1[..self.len1].copy_from_slice(&a1);
        self.a1[self.len1..].copy_from_slice(&a1);
        self.a2[..self.len2].copy_from_slice(&a2);
        self.a2[self.len2..].copy_from_slice(&a2);
        self.s.copy_from_slice(take(lh));
        self.s_shadow.copy_from_slice(take(lh));
        self.m.copy_from_slice(take(4));
        self.m_shadow.copy_from_slice(take(4));
        let w = take(lh).to_vec();
        let q = take(lh).to_vec();
        self.w1h[..lh].copy_from_slice(&w);
        self.w1h[lh..].copy_from_slice(&w);
        self.q1h[..lh].copy_from_slice(&q);
        self.q1h[lh..].copy_from_slice(&q);
        self.p1 = c[0] as usize;
        self.p2 = c[1] as usize;
        self.ph = c[2] as usize;
        self.shadow_n = c[3] as usize;
        self.pushed = c[4];
        Ok(())
    }
}
