//! Healthy statistics from windows of features: the one place where a reference's
//! rows are computed, for the detector's own learning phase (`learn_time`), for
//! `bogie calibrate --healthy` (recordings) and for `bogie calibrate` from the model.
//!
//! Windows are gathered in speed bins of [`BIN_KMH`] (bin b covers
//! [b·10, (b+1)·10) km/h and becomes a row at the mean speed of its windows, covering
//! ± 5 km/h or half the way to the next row). A bin becomes a row only
//! with at least [`MIN_INDEPENDENT`] independent windows (recorded time / window
//! length): the covariance of the [`N_FEATURES`] features needs that many to be
//! trusted (with fewer, healthy windows would score too high and raise false alarms).
//!
//! The failure signatures of the rows come from a base reference with signatures
//! (the shift at the row's speed) when it covers every row's speed, else the rows use
//! the vehicle-independent rule of [`crate::verdict`].

use crate::reference::{made_for, Failure, File, Reference, Row, Signatures, Source};
use crate::verdict::{Features, N_FEATURES};
use crate::Config;

/// Width of a speed bin, km/h.
pub const BIN_KMH: f64 = 10.0;
/// Bins: 0 … 500 km/h.
pub const N_BINS: usize = 50;
/// Independent windows a bin needs to become a row.
pub const MIN_INDEPENDENT: f64 = 16.0;

/// Running mean and covariance (Welford), exact to rounding whatever the offset.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Moments {
    pub n: u64,
    pub mean: Features,
    /// Σ (x − mean)(x − mean)ᵀ.
    pub m2: [Features; N_FEATURES],
}

impl Default for Moments {
    fn default() -> Self {
        Moments { n: 0, mean: [0.0; N_FEATURES], m2: [[0.0; N_FEATURES]; N_FEATURES] }
    }
}

impl Moments {
    pub fn add(&mut self, x: &Features) {
        self.n += 1;
        let n = self.n as f64;
        let mut d = [0.0; N_FEATURES];
        for i in 0..N_FEATURES {
            d[i] = x[i] - self.mean[i];
            self.mean[i] += d[i] / n;
        }
        for i in 0..N_FEATURES {
            for j in 0..N_FEATURES {
                self.m2[i][j] += d[i] * (x[j] - self.mean[j]);
            }
        }
    }

    /// Adds the windows of `other` (Chan et al.'s pairwise update).
    pub fn merge(&mut self, other: &Moments) {
        if other.n == 0 {
            return;
        }
        let (na, nb) = (self.n as f64, other.n as f64);
        let n = na + nb;
        let mut d = [0.0; N_FEATURES];
        for i in 0..N_FEATURES {
            d[i] = other.mean[i] - self.mean[i];
            self.mean[i] += d[i] * nb / n;
        }
        for i in 0..N_FEATURES {
            for j in 0..N_FEATURES {
                self.m2[i][j] += other.m2[i][j] + d[i] * d[j] * na * nb / n;
            }
        }
        self.n += other.n;
    }

    /// The sample covariance (n − 1), symmetrised, with a relative floor of 1e-3 on
    /// the variances (keeps it positive definite when two features move together).
    pub fn cov(&self) -> [Features; N_FEATURES] {
        let k = (self.n.max(2) - 1) as f64;
        let mut c = [[0.0; N_FEATURES]; N_FEATURES];
        for i in 0..N_FEATURES {
            for j in 0..N_FEATURES {
                c[i][j] = 0.5 * (self.m2[i][j] + self.m2[j][i]) / k;
            }
        }
        for (i, row) in c.iter_mut().enumerate() {
            row[i] += 1e-3 * row[i] + 1e-12;
        }
        c
    }

    /// A healthy row (no failures yet) at `kmh` ± `half_width_kmh` from these windows,
    /// `independent` of them independent.
    pub fn row(&self, kmh: f64, half_width_kmh: f64, independent: f64) -> Row {
        Row {
            kmh,
            half_width_kmh,
            windows: self.n,
            independent,
            mean: self.mean,
            cov: self.cov(),
            failures: Vec::new(),
        }
    }
}

/// The bin of speed `v` (m/s).
pub fn bin_of(v: f64) -> Option<usize> {
    let b = (v * 3.6 / BIN_KMH).floor();
    (b >= 0.0 && b < N_BINS as f64).then_some(b as usize)
}

/// Centre of bin `b`, km/h.
pub fn bin_centre(b: usize) -> f64 {
    (b as f64 + 0.5) * BIN_KMH
}

/// Windows by speed bin, and the sum of their speeds (km/h).
#[derive(Clone, Debug, PartialEq)]
pub struct Bins {
    pub bins: [Moments; N_BINS],
    pub speed_sum: [f64; N_BINS],
}

impl Default for Bins {
    fn default() -> Self {
        Bins { bins: [Moments::default(); N_BINS], speed_sum: [0.0; N_BINS] }
    }
}

/// A bin with too few windows.
#[derive(Clone, Debug, PartialEq)]
pub struct Short {
    pub kmh: f64,
    /// Recorded time in the bin, s, and the time it needs in all.
    pub have_s: f64,
    pub need_s: f64,
}

impl Bins {
    pub fn add(&mut self, v: f64, x: &Features) {
        if let Some(b) = bin_of(v) {
            self.bins[b].add(x);
            self.speed_sum[b] += v * 3.6;
        }
    }

    /// Mean speed of the windows of bin `b`, km/h.
    pub fn mean_kmh(&self, b: usize) -> f64 {
        self.speed_sum[b] / self.bins[b].n.max(1) as f64
    }

    /// Independent windows of bin `b` at `hop` s between windows of `window` s.
    pub fn independent(&self, b: usize, hop: f64, window: f64) -> f64 {
        self.bins[b].n as f64 * hop / window
    }

    /// The rows of the bins with enough windows, and the bins with some but too few.
    ///
    /// Two neighbouring bins whose windows lie within half a bin of each other are one
    /// speed when either is short: a train running at a bin's edge (90 km/h exactly)
    /// puts its windows on both sides of it by rounding.
    pub fn rows(&self, hop: f64, window: f64) -> (Vec<Row>, Vec<Short>) {
        // Groups of bins: their moments, the sum of their windows' speeds, the last bin.
        let mut groups: Vec<(Moments, f64, usize)> = Vec::new();
        let short_of = |m: &Moments| (m.n as f64 * hop / window) < MIN_INDEPENDENT;
        for b in 0..N_BINS {
            let m = &self.bins[b];
            if m.n == 0 {
                continue;
            }
            let kmh = self.mean_kmh(b);
            if let Some((g, sum, last)) = groups.last_mut() {
                let near = *last + 1 == b && (kmh - *sum / g.n as f64).abs() < BIN_KMH / 2.0;
                if near && (short_of(g) || short_of(m)) {
                    g.merge(m);
                    *sum += self.speed_sum[b];
                    *last = b;
                    continue;
                }
            }
            groups.push((*m, self.speed_sum[b], b));
        }
        let mut rows = Vec::new();
        let mut short = Vec::new();
        for (m, sum, _) in &groups {
            let (kmh, ind) = (sum / m.n as f64, m.n as f64 * hop / window);
            if ind >= MIN_INDEPENDENT {
                rows.push(m.row(kmh, BIN_KMH / 2.0, ind));
            } else {
                short.push(Short { kmh, have_s: ind * window, need_s: MIN_INDEPENDENT * window });
            }
        }
        // Rows at their mean speeds: each covers ± 5 km/h, or half the way to its
        // neighbours where they are closer.
        let kmh: Vec<f64> = rows.iter().map(|r| r.kmh).collect();
        for (i, r) in rows.iter_mut().enumerate() {
            let left = if i > 0 { (kmh[i] - kmh[i - 1]) / 2.0 } else { BIN_KMH / 2.0 };
            let right = if i + 1 < kmh.len() { (kmh[i + 1] - kmh[i]) / 2.0 } else { BIN_KMH / 2.0 };
            r.half_width_kmh = left.min(right).min(BIN_KMH / 2.0);
        }
        (rows, short)
    }
}

/// Failure signatures at each row's speed from `base`, if it has signatures and covers
/// every row; `None` otherwise.
pub fn signatures_from(base: &Reference, rows: &[Row]) -> Option<Vec<Vec<Failure>>> {
    rows.iter().map(|r| base.failures_at(r.kmh / 3.6)).collect()
}

/// A reference from healthy rows: the signatures from `base` where it has them for
/// every row's speed, else the rule. Returns it and a note on where the signatures
/// came from.
pub fn reference_from_rows(
    mut rows: Vec<Row>,
    cfg: &Config,
    fs: f64,
    source: Source,
    base: Option<&Reference>,
    note: &str,
) -> Result<(Reference, String), String> {
    if rows.is_empty() {
        return Err("no speed with enough healthy data".into());
    }
    let sigs = base.and_then(|b| signatures_from(b, &rows));
    let (signatures, how) = match sigs {
        Some(s) => {
            for (r, f) in rows.iter_mut().zip(s) {
                r.failures = f;
            }
            (Signatures::Model, "failure signatures from the base reference".to_string())
        }
        None => (
            Signatures::Rule,
            match base {
                Some(b) if b.file.signatures == Signatures::Model => {
                    "the vehicle-independent rule (the base reference's signatures do not cover every learned speed)"
                        .into()
                }
                _ => "the vehicle-independent rule (no failure signatures)".into(),
            },
        ),
    };
    let lo = rows.first().map_or(0.0, |r| r.kmh - r.half_width_kmh);
    let hi = rows.last().map_or(0.0, |r| r.kmh + r.half_width_kmh);
    let file = File {
        format: crate::reference::FORMAT.into(),
        version: crate::reference::VERSION,
        source,
        signatures,
        note: format!("{note}; {how}"),
        made_for: made_for(cfg, fs, [lo, hi]),
        vehicle: base.map(|b| b.file.vehicle.clone()).unwrap_or_default(),
        speed: rows,
    };
    Ok((Reference::from_file(file)?, how))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn window(k: usize) -> Features {
        let x = k as f64;
        [0.9 + 0.01 * (x * 0.7).sin(), 0.1 * (x * 1.3).cos(), 0.01 * (x * 0.3).sin(), 0.02 * x.cos(), 0.5, 0.3, 0.2]
    }

    #[test]
    fn merged_moments_are_the_moments_of_all_windows() {
        let (mut a, mut b, mut all) = (Moments::default(), Moments::default(), Moments::default());
        for k in 0..300 {
            if k % 3 == 0 { &mut a } else { &mut b }.add(&window(k));
            all.add(&window(k));
        }
        a.merge(&b);
        assert_eq!(a.n, all.n);
        for i in 0..N_FEATURES {
            assert!((a.mean[i] - all.mean[i]).abs() < 1e-14);
            for j in 0..N_FEATURES {
                assert!((a.m2[i][j] - all.m2[i][j]).abs() < 1e-12 * (1.0 + all.m2[i][j].abs()));
            }
        }
    }

    #[test]
    fn a_speed_at_a_bins_edge_is_one_row() {
        // 90 km/h exactly, the windows' speeds a rounding either side of the edge: half
        // of 300 windows in each bin would be too few (hop 0.5 s, window 8 s: 9.4
        // independent windows each, 16 needed), together they are a row.
        let mut bins = Bins::default();
        for k in 0..300 {
            let v = 25.0 + if k % 2 == 0 { 1e-9 } else { -1e-9 };
            bins.add(v, &window(k));
        }
        let (rows, short) = bins.rows(0.5, 8.0);
        assert_eq!(rows.len(), 1, "{short:?}");
        assert!(short.is_empty());
        assert_eq!(rows[0].windows, 300);
        assert!((rows[0].kmh - 90.0).abs() < 1e-6);
        // Two speeds a bin apart stay two rows.
        let mut bins = Bins::default();
        for k in 0..600 {
            bins.add(if k % 2 == 0 { 85.0 } else { 95.0 } / 3.6, &window(k));
        }
        let (rows, _) = bins.rows(0.5, 8.0);
        assert_eq!(rows.iter().map(|r| r.kmh.round()).collect::<Vec<_>>(), [85.0, 95.0]);
    }
}
