//! Window sums on the travelled-distance grid: the lagged products of the two
//! band-passed channels after they are resampled on distance ([`crate::resample`]), so
//! that the lag of the rear axle is the wheelbase in metres at any speed, also while
//! the train accelerates or brakes (order tracking, as for rotating machines).
//!
//! # What is summed
//!
//! The channels arrive as distance samples y1[j], y2[j] at x_j = j·Δx. Every D-th
//! distance sample is a *grid point* g (sample number j, 1-based, with
//! (j + ⌊D/2⌋) mod D = 0). A window is the grid points of the last `nb` *blocks*; a
//! block is what arrives during one hop of time (the detector's `update_interval`),
//! so the window spans a fixed time T = nb · hop whatever the speed, and holds as many
//! grid points M as the train ran through in it. For every integer lag k = 0 … kmax
//! (distance samples):
//!
//! - S_k = Σ_g y1[g−k]·y2[g];   W2, Q2 = Σ_g y2[g], Σ_g y2[g]²;
//! - W1(k), Q1(k) = Σ_g y1[g−k], Σ_g y1[g−k]² (y1 on the same index set, shifted),
//!
//! so the Pearson coefficient of [`crate::ccc`] is the exact coefficient of the M pairs
//! (y1[g−k], y2[g]) and |C| ≤ 1.
//!
//! # How
//!
//! Each grid point adds its products y1[g−k]·y2[g] for every lag into the open block,
//! and the D samples of its cell (the D distance samples ending at it) to the block's
//! per-position sums of y1 and y1². A block is closed at the end of its hop
//! ([`DistanceSums::close_block`]); the window sums are the plain sums of the `nb`
//! newest closed blocks, added afresh at every evaluation ([`DistanceSums::prepare`]):
//! nothing is ever subtracted and nothing carried from one window to the next, so the
//! sums cannot drift and depend only on the samples in the window. W1(k), Q1(k) for
//! k < D come from the per-position sums; for k ≥ D,
//! W1(k) = W1(k−D) − y1[g_M − k + D] + y1[g_1 − k] with g_1, g_M the oldest and newest
//! grid points of the window (g_1 = g_M − (M−1)·D).
//!
//! The y1 history is a ring sized for the most grid points a window can hold,
//! `nb · bmax` (bmax the most per block: the hop at the highest usable speed); a
//! window with more is refused by [`DistanceSums::prepare`]. Everything is allocated
//! in [`DistanceSums::new`]; pushing, closing and preparing do not allocate.

use crate::ccc::Sums;

/// Sums of one window position on the distance grid (see the module documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct DistanceSums {
    d: usize,
    kmax: usize,
    nb: usize,
    bmax: usize,
    /// y1 history, written twice (at p and p + len1): the newest `len1` samples are one
    /// contiguous slice.
    y1: Vec<f64>,
    len1: usize,
    /// Distance samples pushed (the newest has number `pushed`, 1-based).
    pushed: u64,
    /// `pushed` mod len1 (the ring index of the newest sample), kept without a division.
    at: usize,
    /// Samples until the next grid point (1 ..= D).
    until_grid: usize,
    /// nb + 1 block slots (nb closed, one open), `stride` values each: the cross sums by
    /// reversed lag (kmax + 1), Σy2, Σy2², then Σy1 and Σy1² by cell position t = 0 ..< D
    /// (D − 1 − t samples before the grid point), then the number of grid points.
    blk: Vec<f64>,
    stride: usize,
    /// The number of the newest grid point of each slot (0: none).
    last_grid: Vec<u64>,
    /// The open slot.
    open: usize,
    /// Closed blocks so far (at most nb count).
    closed: u64,
    /// The window sums of the last prepare: cross sums by reversed lag, [W1, Q1] by lag,
    /// [W2, Q2], the number of grid points M and the lags made readable.
    s: Vec<f64>,
    u: Vec<[f64; 2]>,
    m2: [f64; 2],
    m: usize,
    ready: (usize, usize),
}

impl DistanceSums {
    /// Sums with lags 0 ..= `kmax` distance samples, a grid point every `d` of them, a
    /// window of `nb` blocks of at most `bmax` grid points each.
    pub fn new(d: usize, kmax: usize, nb: usize, bmax: usize) -> Self {
        assert!(d >= 1 && nb >= 1 && bmax >= 1);
        let len1 = nb * bmax * d + kmax + 2 * d + 1;
        let stride = kmax + 1 + 2 + 2 * d + 1;
        DistanceSums {
            d,
            kmax,
            nb,
            bmax,
            y1: vec![0.0; 2 * len1],
            len1,
            pushed: 0,
            at: 0,
            until_grid: d - d / 2,
            blk: vec![0.0; (nb + 1) * stride],
            stride,
            last_grid: vec![0; nb + 1],
            open: 0,
            closed: 0,
            s: vec![0.0; kmax + 1],
            u: vec![[0.0; 2]; kmax + 1],
            m2: [0.0; 2],
            m: 0,
            ready: (1, 0),
        }
    }

    /// The grid decimation D, blocks per window and most grid points per block.
    pub fn geometry(&self) -> (usize, usize, usize) {
        (self.d, self.nb, self.bmax)
    }

    /// Distance samples pushed.
    pub fn pushed(&self) -> u64 {
        self.pushed
    }

    /// Blocks closed so far.
    pub fn closed(&self) -> u64 {
        self.closed
    }

    /// Adds distance sample (y1, y2); at a grid point its products for every lag.
    #[inline]
    pub fn push(&mut self, y1: f64, y2: f64) {
        let len1 = self.len1;
        self.pushed += 1;
        self.at = if self.at + 1 == len1 { 0 } else { self.at + 1 };
        let p = self.at;
        self.y1[p] = y1;
        self.y1[p + len1] = y1;
        self.until_grid -= 1;
        if self.until_grid == 0 {
            self.until_grid = self.d;
            self.grid_point(p + len1, y2);
        }
    }

    /// The products of the grid point at ring index `e` (its y1 is y1[e]).
    #[inline(never)]
    fn grid_point(&mut self, e: usize, y2: f64) {
        let (d, kmax, stride) = (self.d, self.kmax, self.stride);
        let slot = &mut self.blk[self.open * stride..(self.open + 1) * stride];
        let (cross, rest) = slot.split_at_mut(kmax + 1);
        // cross[i] is the sum for lag k = kmax − i: x[i] = y1[g − kmax + i].
        let x = &self.y1[e - kmax..=e];
        for (c, &y) in cross.iter_mut().zip(x) {
            *c += y * y2;
        }
        rest[0] += y2;
        rest[1] += y2 * y2;
        let cell = &self.y1[e + 1 - d..=e];
        let (w1, rest) = rest[2..].split_at_mut(d);
        let (q1, count) = rest.split_at_mut(d);
        for ((w, q), &y) in w1.iter_mut().zip(q1.iter_mut()).zip(cell) {
            *w += y;
            *q += y * y;
        }
        count[0] += 1.0;
        self.last_grid[self.open] = self.pushed;
    }

    /// Closes the open block (the end of a hop): it joins the window, the oldest block
    /// leaves it.
    pub fn close_block(&mut self) {
        let n = self.nb + 1;
        self.open = if self.open + 1 == n { 0 } else { self.open + 1 };
        let stride = self.stride;
        self.blk[self.open * stride..(self.open + 1) * stride].fill(0.0);
        self.last_grid[self.open] = 0;
        self.closed += 1;
    }

    /// The closed slots of the window, oldest first.
    fn window_slots(&self) -> impl Iterator<Item = usize> + '_ {
        let n = self.nb + 1;
        (1..=self.nb).map(move |i| (self.open + i) % n)
    }

    /// Grid points and (Σy1², Σy2²) per grid point of each block of the window, oldest
    /// first (y1 over all its distance samples, divided by D): the weights of the
    /// window's speed and the channels' energies ([`crate::detector`]).
    pub fn block_energies(&self) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
        let (kmax, d, stride) = (self.kmax, self.d, self.stride);
        self.window_slots().map(move |b| {
            let f = &self.blk[b * stride + kmax + 1..(b + 1) * stride];
            // The cells hold D samples of y1 per grid point: per grid point, as y2.
            let q1: f64 = f[2 + d..2 + 2 * d].iter().sum::<f64>() / d as f64;
            (f[2 + 2 * d], q1, f[1])
        })
    }

    /// Makes the window sums readable for the lags lo ..= hi (cross sums) and 0 ..= hi
    /// (y1 sums): adds the closed blocks of the window. `false` (nothing readable) if
    /// fewer than nb blocks are closed, the window has fewer than 2 grid points, or its
    /// span exceeds the y1 history (faster than the ring was sized for).
    pub fn prepare(&mut self, lo: usize, hi: usize) -> bool {
        self.prepare_newest(self.nb, lo, hi)
    }

    /// [`DistanceSums::prepare`] over the `k` newest closed blocks only (a shorter
    /// window, 1 ≤ k ≤ nb).
    pub fn prepare_newest(&mut self, k: usize, lo: usize, hi: usize) -> bool {
        let k = k.clamp(1, self.nb);
        let (d, kmax, stride) = (self.d, self.kmax, self.stride);
        let hi = hi.min(kmax);
        let lo = lo.min(hi);
        self.ready = (1, 0);
        if self.closed < k as u64 {
            return false;
        }
        let n = self.nb + 1;
        let first = self.nb - k;
        let slot_of = |i: usize| (self.open + 1 + i) % n;
        let mut m = 0.0;
        let mut g_last = 0;
        for i in first..self.nb {
            let b = slot_of(i);
            m += self.blk[b * stride + stride - 1];
            g_last = g_last.max(self.last_grid[b]);
        }
        let m = m as usize;
        if m < 2 {
            return false;
        }
        let g_first = g_last - ((m - 1) * d) as u64;
        // y1 back to g_first − hi must still be in the ring.
        if self.pushed - g_first + hi as u64 + 1 > self.len1 as u64 || g_first <= hi as u64 {
            return false;
        }
        self.m = m;
        self.ready = (lo, hi);
        let out = &mut self.s[kmax - hi..=kmax - lo];
        out.fill(0.0);
        self.m2 = [0.0; 2];
        let nr = d.min(hi + 1);
        for u in self.u[..nr].iter_mut() {
            *u = [0.0; 2];
        }
        for i in first..self.nb {
            let b = (self.open + 1 + i) % n;
            let slot = &self.blk[b * stride..(b + 1) * stride];
            for (o, &c) in out.iter_mut().zip(&slot[kmax - hi..=kmax - lo]) {
                *o += c;
            }
            let f = &slot[kmax + 1..];
            self.m2[0] += f[0];
            self.m2[1] += f[1];
            // W1(r), Q1(r) for r < D: the cell position t = D − 1 − r.
            for (r, u) in self.u[..nr].iter_mut().enumerate() {
                u[0] += f[2 + d - 1 - r];
                u[1] += f[2 + 2 * d - 1 - r];
            }
        }
        if hi < d {
            return true;
        }
        // W1(k) = W1(k − D) − y1[g_M − (k − D)] + y1[g_1 − k]: both sample numbers
        // fall by one per lag, their ring indices with them (one modulo each, not two
        // divisions per lag).
        let len1 = self.len1;
        let back = |j: usize| if j == 0 { len1 - 1 } else { j - 1 };
        let (mut jo, mut ji) = ((g_last % len1 as u64) as usize, ((g_first - d as u64) % len1 as u64) as usize);
        for k in d..=hi {
            let (o, i) = (self.y1[jo], self.y1[ji]);
            let p = self.u[k - d];
            self.u[k] = [p[0] - o + i, p[1] - o * o + i * i];
            (jo, ji) = (back(jo), back(ji));
        }
        true
    }

    /// Everything, for FMU-state serialisation: numbers, then counters.
    pub fn save(&self, out: &mut Vec<f64>, counters: &mut Vec<u64>) {
        // The ring in the order of absolute sample numbers modulo len1.
        out.extend_from_slice(&self.y1[..self.len1]);
        out.extend_from_slice(&self.blk);
        counters.extend_from_slice(&[self.pushed, self.until_grid as u64, self.open as u64, self.closed]);
        counters.extend_from_slice(&self.last_grid);
    }

    /// Numbers and counters [`DistanceSums::save`] writes.
    pub fn saved_len(&self) -> (usize, usize) {
        (self.len1 + self.blk.len(), 4 + self.last_grid.len())
    }

    /// Restores what [`DistanceSums::save`] gave (checked: sizes and counters).
    pub fn restore(&mut self, v: &[f64], c: &[u64]) -> Result<(), String> {
        let (nv, nc) = self.saved_len();
        if v.len() != nv || c.len() != nc {
            return Err(format!("distance sums: {} + {} values, expected {nv} + {nc}", v.len(), c.len()));
        }
        let (until, open) = (c[1] as usize, c[2] as usize);
        if until == 0 || until > self.d || open > self.nb || c[4..].iter().any(|&g| g > c[0]) {
            return Err("distance sums: counters out of range".into());
        }
        let (y1, blk) = v.split_at(self.len1);
        let len1 = self.len1;
        self.y1[..len1].copy_from_slice(y1);
        self.y1[len1..].copy_from_slice(y1);
        self.blk.copy_from_slice(blk);
        (self.pushed, self.until_grid, self.open, self.closed) = (c[0], until, open, c[3]);
        self.at = (self.pushed % len1 as u64) as usize;
        self.last_grid.copy_from_slice(&c[4..]);
        self.ready = (1, 0);
        Ok(())
    }
}

impl Sums for DistanceSums {
    #[inline]
    fn count(&self) -> usize {
        self.m
    }
    #[inline]
    fn kmax(&self) -> usize {
        self.kmax
    }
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
    #[inline]
    fn a2_sums(&self) -> (f64, f64) {
        (self.m2[0], self.m2[1])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pearson sums by brute force over the grid points of the last `nb` blocks.
    #[test]
    fn window_sums_are_the_sums_over_the_grid_points_of_the_blocks() {
        let (d, kmax, nb, bmax) = (5, 23, 4, 40);
        let mut s = DistanceSums::new(d, kmax, nb, bmax);
        let mut y1 = vec![];
        let mut y2 = vec![];
        let mut blocks: Vec<usize> = vec![];
        let mut x = 0.3f64;
        // Blocks of varying length (the speed changes).
        for b in 0..20 {
            let len = 37 + (b * 13) % 50;
            for _ in 0..len {
                x = (x * 3.7 + 0.1).fract();
                let (a, c) = (x - 0.5, (x * 7.3).fract() - 0.4);
                y1.push(a);
                y2.push(c);
                s.push(a, c);
            }
            s.close_block();
            blocks.push(y1.len());
            if b + 1 < nb {
                assert!(!s.prepare(0, kmax));
                continue;
            }
            if b + 1 == nb {
                // The lags of the first window reach back before the first sample.
                continue;
            }
            assert!(s.prepare(0, kmax), "block {b}");
            // Grid points: 1-based number j with (j + d/2) % d == 0, within the window.
            let start = blocks[blocks.len() - 1 - nb];
            let end = y1.len();
            let grid: Vec<usize> = (start + 1..=end).filter(|j| (j + d / 2) % d == 0).collect();
            assert_eq!(s.count(), grid.len());
            for k in 0..=kmax {
                let cross: f64 = grid.iter().map(|&j| y1[j - 1 - k] * y2[j - 1]).sum();
                let w1: f64 = grid.iter().map(|&j| y1[j - 1 - k]).sum();
                let q1: f64 = grid.iter().map(|&j| y1[j - 1 - k].powi(2)).sum();
                assert!((s.cross(k) - cross).abs() < 1e-12, "k {k}");
                let (w, q) = s.a1_sums(k);
                assert!((w - w1).abs() < 1e-12 && (q - q1).abs() < 1e-12, "k {k}: {w} {w1} {q} {q1}");
            }
            let w2: f64 = grid.iter().map(|&j| y2[j - 1]).sum();
            assert!((s.a2_sums().0 - w2).abs() < 1e-12);
        }
    }

    #[test]
    fn a_state_round_trip_continues_bit_for_bit() {
        let mut a = DistanceSums::new(3, 10, 3, 20);
        for i in 0..200 {
            a.push((i as f64 * 0.37).sin(), (i as f64 * 0.21).cos());
            if i % 17 == 16 {
                a.close_block();
            }
        }
        let (mut v, mut c) = (vec![], vec![]);
        a.save(&mut v, &mut c);
        let mut b = DistanceSums::new(3, 10, 3, 20);
        b.restore(&v, &c).unwrap();
        for i in 200..300 {
            for s in [&mut a, &mut b] {
                s.push((i as f64 * 0.37).sin(), (i as f64 * 0.21).cos());
                if i % 17 == 16 {
                    s.close_block();
                }
            }
        }
        assert!(a.prepare(0, 10) && b.prepare(0, 10));
        for k in 0..=10 {
            assert_eq!(a.cross(k).to_bits(), b.cross(k).to_bits());
        }
        assert!(b.restore(&v[1..], &c).is_err());
    }
}
