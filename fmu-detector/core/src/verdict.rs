//! From window evaluations to a verdict: features, their distance from the healthy
//! reference, the alarm after consecutive windows, the suspect axle (1, 2, or 3 for
//! both); and the bare method of the paper (CCC at τ below a fixed limit).
//!
//! # Features of a window (all dimensionless, so a rougher or smoother track of the
//! same spectrum shape gives the same values)
//!
//! - x0 = C(τ), the CCC at the wheelbase lag τ = −2a_b/V (the paper's quantity);
//! - x1 = C(1.25 τ) − C(0.75 τ), the asymmetry of the correlation around τ;
//! - x2 = (τ_peak − τ)/τ, the relative shift of the correlation peak;
//! - x3 = ln(rms2/rms1): a failed damper leaves more vibration above its own axle;
//! - x4 = C(0), x5 = C(τ/2), x6 = C(3τ/2): the shape of the correlation function
//!   (C(0) weighs bounce against pitch).
//!
//! # Scores
//!
//! The reference ([`crate::reference`]) gives, at the current speed, the healthy mean
//! μ and covariance Σ = L Lᵀ of the features and, for a reference made with failure
//! signatures (`signatures = "model"`), the mean feature shift S(d₁, d₂) of every
//! pair of failure degrees on a grid ({0} ∪ D)², D = {0.15, 0.25, …, 0.95, 1} from
//! `bogie calibrate` (S(0, 0) = 0; S(d, 0): the axle-1 damper alone; S(0, d): axle 2;
//! the rest: both). Between grid points S is taken as linear (a polyline along each
//! axis, triangles inside), so the signatures form a surface in feature space.
//!
//! In whitened coordinates (w = L⁻¹(x − μ), the same for S), each class is a part of
//! that surface: axle 1 the polyline S(d, 0), axle 2 the polyline S(0, d), both the
//! surface over d₁, d₂ ≥ BOTH_FLOOR (0.35; nearer an axis the surface is the single
//! curve again, to within the scatter). The score of a class is the
//! generalised likelihood ratio against a healthy bogie,
//!
//! z_c = √(max(0, |w|² − dist(w, class c)²)),
//!
//! about the one-sided normal on a healthy bogie near the origin (the matched filter
//! of the first segment), large when the class explains the deviation; the largest
//! is the likelihood-ratio choice among the classes, which is what the alarm sums.
//! The two-damper surface has one dimension more than the polylines and fits noise
//! better; its distance is counted higher, a penalty for the extra degree of freedom
//! and for the signatures' own errors: by BOTH_DETECT_MARGIN² (2.5²) +
//! (BOTH_RELATIVE·|w|)² in its score `score_both`, which the alarm reads as it reads
//! the others (the 99 % point of a χ² of the one degree of freedom more), and by
//! BOTH_MARGIN² (4²) + (BOTH_RELATIVE·|w|)² in the class choice ([`naming`]: "both" only
//! with clear evidence).
//! Where an effect is not linear in the degree (it rarely is), the polylines and
//! triangles follow it; rays through single signatures would not.
//!
use crate::ccc::Evaluation;
use crate::reference::RefPoint;

pub const N_FEATURES: usize = 7;
pub type Features = [f64; N_FEATURES];
/// Most failure degrees of a signature grid (per axle, without 0).
pub const MAX_DEGREES: usize = 10;

/// Feature names, in order (for tables and files).
pub const FEATURE_NAMES: [&str; N_FEATURES] =
    ["ccc", "asym", "peak_shift", "ln_rms2_rms1", "c0", "c_half_tau", "c_1.5tau"];

/// The odd pattern of the rule for an axle-1 failure (axle 2: the opposite).
pub const RULE_PATTERN: Features = [0.0, -1.0, -1.0, -1.0, 0.0, 1.0, -1.0];
/// The feature whose sign names the axle in the rule: ln(rms2/rms1).
pub const RULE_AXLE_FEATURE: usize = 3;

/// The features of a window evaluation.
pub fn features(e: &Evaluation) -> Features {
    let shift = if e.tau != 0.0 { (e.tau_peak - e.tau) / e.tau } else { 0.0 };
    let ratio = if e.rms1 > 0.0 && e.rms2 > 0.0 { libm::log(e.rms2 / e.rms1) } else { 0.0 };
    [e.ccc, e.asym, shift, ratio, e.c0, e.c_half, e.c_3half]
}

/// The whitened vector L⁻¹ b of a reference point's Cholesky factor L.
pub fn whiten(l: &[Features; N_FEATURES], b: &Features) -> Features {
    forward(l, b)
}

/// Solves L y = b (L lower triangular).
fn forward(l: &[Features; N_FEATURES], b: &Features) -> Features {
    let mut y = [0.0; N_FEATURES];
    for i in 0..N_FEATURES {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i][k] * y[k];
        }
        y[i] = s / l[i][i];
    }
    y
}

pub(crate) fn dot(a: &Features, b: &Features) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

pub(crate) fn sub(a: &Features, b: &Features) -> Features {
    let mut d = [0.0; N_FEATURES];
    for i in 0..N_FEATURES {
        d[i] = a[i] - b[i];
    }
    d
}

/// The point of the segment a–b closest to p: its squared distance and its parameter
/// t ∈ [0, 1] (the point a + t(b − a)).
fn closest_on_segment(p: &Features, a: &Features, b: &Features) -> (f64, f64) {
    let ab = sub(b, a);
    let ap = sub(p, a);
    let l = dot(&ab, &ab);
    let t = if l > 0.0 { (dot(&ap, &ab) / l).clamp(0.0, 1.0) } else { 0.0 };
    let mut q = ap;
    for i in 0..N_FEATURES {
        q[i] -= t * ab[i];
    }
    (dot(&q, &q), t)
}

/// Squared distance from p to the triangle a, b, c (in any dimension): the closest
/// point is inside, or on an edge.
fn dist2_triangle(p: &Features, a: &Features, b: &Features, c: &Features) -> f64 {
    closest_in_triangle(p, a, b, c).0
}

/// The point of the triangle a, b, c closest to p: its squared distance and its
/// coordinates (s, t), the point a + s(b − a) + t(c − a).
fn closest_in_triangle(p: &Features, a: &Features, b: &Features, c: &Features) -> (f64, f64, f64) {
    let (ab, ac, ap) = (sub(b, a), sub(c, a), sub(p, a));
    let (d00, d01, d11) = (dot(&ab, &ab), dot(&ab, &ac), dot(&ac, &ac));
    let (d20, d21) = (dot(&ap, &ab), dot(&ap, &ac));
    let den = d00 * d11 - d01 * d01;
    if den > 1e-300 * (d00 * d11).max(1e-300) {
        let v = (d11 * d20 - d01 * d21) / den;
        let w = (d00 * d21 - d01 * d20) / den;
        if v >= 0.0 && w >= 0.0 && v + w <= 1.0 {
            let mut q = ap;
            for i in 0..N_FEATURES {
                q[i] -= v * ab[i] + w * ac[i];
            }
            return (dot(&q, &q), v, w);
        }
    }
    // On an edge: ab at (t, 0), ac at (0, t), bc at (1 − t, t); the first of equal ones
    // (and, as f64::min, a number before a NaN).
    let ((dab, tab), (dac, tac), (dbc, tbc)) =
        (closest_on_segment(p, a, b), closest_on_segment(p, a, c), closest_on_segment(p, b, c));
    let mut best = (dab, tab, 0.0);
    for (d, s, t) in [(dac, 0.0, tac), (dbc, 1.0 - tbc, tbc)] {
        if d < best.0 || best.0.is_nan() {
            best = (d, s, t);
        }
    }
    best
}

/// The grid `g` (n × n knots at `degree`) made smooth and sampled REFINE times finer
/// into `fine` (m × m): along j for each i, then along i.
fn refine_grid(
    g: &[[Features; MAX_DEGREES + 1]; MAX_DEGREES + 1],
    degree: &[f64],
    m: usize,
    fine: &mut [[Features; MAX_FINE]; MAX_FINE],
) {
    let n = degree.len();
    let mut rows = [[[0.0; N_FEATURES]; MAX_FINE]; MAX_DEGREES + 1];
    for i in 0..n {
        refine_line(&g[i][..n], degree, &mut rows[i][..m]);
    }
    let mut col = [[0.0; N_FEATURES]; MAX_DEGREES + 1];
    let mut out = [[0.0; N_FEATURES]; MAX_FINE];
    for j in 0..m {
        for i in 0..n {
            col[i] = rows[i][j];
        }
        refine_line(&col[..n], degree, &mut out[..m]);
        for i in 0..m {
            fine[i][j] = out[i];
        }
    }
}

/// Sub-points per grid step of the smooth signature curves and surface.
pub const REFINE: usize = 4;
const MAX_FINE: usize = MAX_DEGREES * REFINE + 1;

/// Fine points laid out feature by feature (structure of arrays), so that the
/// distances of a run of points are one loop per feature over consecutive values,
/// which the compiler turns into vector instructions: each point's arithmetic is the
/// scalar one, operation for operation, so the results are the same bits.
#[derive(Clone, Debug, PartialEq)]
struct Points<const N: usize> {
    /// p_k of each point, per feature k, and p·u.
    p: [[f64; N]; N_FEATURES],
    pu: [f64; N],
    /// d p_k / dε and that along u.
    s: [[f64; N]; N_FEATURES],
    su: [f64; N],
}

impl<const N: usize> Points<N> {
    fn zero() -> Box<Self> {
        Box::new(Points { p: [[0.0; N]; N_FEATURES], pu: [0.0; N], s: [[0.0; N]; N_FEATURES], su: [0.0; N] })
    }

    /// Point `t`: `p` moving by `s` per unit speed scale, with their components along u.
    fn put(&mut self, t: usize, p: &Features, s: &Features, u: &Features) {
        for k in 0..N_FEATURES {
            self.p[k][t] = p[k];
            self.s[k][t] = s[k];
        }
        self.pu[t] = dot(p, u);
        self.su[t] = dot(s, u);
    }

    /// Point `t` from the fine point (i, j) of `src`.
    fn set(&mut self, t: usize, src: &Fine, i: usize, j: usize) {
        for k in 0..N_FEATURES {
            self.p[k][t] = src.p[i][j][k];
            self.s[k][t] = src.s[i][j][k];
        }
        self.pu[t] = src.pu[i][j];
        self.su[t] = src.su[i][j];
    }

    /// Writes into `out[t − lo]` the squared distance from `w` of each point t in
    /// `lo..hi` at the speed scale ε, with its best gain offset: the formula of
    /// [`Surface::distances`]' `d2p`, in the same order of operations.
    #[inline(always)]
    fn d2(&self, lo: usize, hi: usize, q: &Query, out: &mut [f64]) {
        let out = &mut out[..hi - lo];
        for k in 0..N_FEATURES {
            let (wk, eps) = (q.w[k], q.eps);
            let (p, s) = (&self.p[k][lo..hi], &self.s[k][lo..hi]);
            if k == 0 {
                for ((o, &pk), &sk) in out.iter_mut().zip(p).zip(s) {
                    let d = wk - (pk + eps * sk);
                    *o = d * d;
                }
            } else {
                for ((o, &pk), &sk) in out.iter_mut().zip(p).zip(s) {
                    let d = wk - (pk + eps * sk);
                    *o += d * d;
                }
            }
        }
        let (pu, su) = (&self.pu[lo..hi], &self.su[lo..hi]);
        let (wu, eps, uu, (g0, g1)) = (q.wu, q.eps, q.uu, q.gain);
        if uu > 0.0 {
            // Query::offset with its clamp written as two selects (the same value for
            // g0 ≤ g1), which vectorise.
            for ((o, &pk), &sk) in out.iter_mut().zip(pu).zip(su) {
                let ru = wu - (pk + eps * sk);
                let x = ru / uu;
                let g = if x < g0 {
                    g0
                } else if x > g1 {
                    g1
                } else {
                    x
                };
                *o = *o - 2.0 * g * ru + g * g * uu;
            }
        } else {
            for ((o, &pk), &sk) in out.iter_mut().zip(pu).zip(su) {
                let ru = wu - (pk + eps * sk);
                let g = 0.0;
                *o = *o - 2.0 * g * ru + g * g * uu;
            }
        }
    }
}

/// The fine points as [`Surface`] holds them, point by point.
struct Fine<'a> {
    p: &'a [[Features; MAX_FINE]; MAX_FINE],
    pu: &'a [[f64; MAX_FINE]; MAX_FINE],
    s: &'a [[Features; MAX_FINE]; MAX_FINE],
    su: &'a [[f64; MAX_FINE]; MAX_FINE],
}

/// What the distances of one candidate share: the whitened deviation w, w·u, the
/// speed scale ε, |u|² plus the gain prior, and the gain range.
struct Query {
    w: Features,
    wu: f64,
    eps: f64,
    uu: f64,
    gain: (f64, f64),
}

impl Query {
    /// The best gain offset γ for a residual ru along u.
    #[inline(always)]
    fn offset(&self, ru: f64) -> f64 {
        if self.uu > 0.0 {
            let x = ru / self.uu;
            if x < self.gain.0 {
                self.gain.0
            } else if x > self.gain.1 {
                self.gain.1
            } else {
                x
            }
        } else {
            0.0
        }
    }
}

/// The first index of the smallest value (the scalar search's `d < best`).
fn first_min(v: &[f64]) -> (usize, f64) {
    let (mut k, mut best) = (0, f64::INFINITY);
    for (i, &d) in v.iter().enumerate() {
        if d < best {
            (k, best) = (i, d);
        }
    }
    (k, best)
}

/// The derivative of the signatures `p` at knot `i` of the degrees `d` (non-uniform
/// spacing): the 3-point (quadratic) derivative inside, one-sided at the ends.
fn tangent(p: &[Features], d: &[f64], i: usize) -> Features {
    let n = p.len();
    let mut m = [0.0; N_FEATURES];
    if n < 3 {
        for f in 0..N_FEATURES {
            m[f] = (p[1][f] - p[0][f]) / (d[1] - d[0]);
        }
        return m;
    }
    // The parabola through three neighbouring knots, differentiated at knot i.
    let j = i.clamp(1, n - 2);
    let (x0, x1, x2) = (d[j - 1], d[j], d[j + 1]);
    let x = d[i];
    let (l0, l1, l2) = (
        (2.0 * x - x1 - x2) / ((x0 - x1) * (x0 - x2)),
        (2.0 * x - x0 - x2) / ((x1 - x0) * (x1 - x2)),
        (2.0 * x - x0 - x1) / ((x2 - x0) * (x2 - x1)),
    );
    for f in 0..N_FEATURES {
        m[f] = l0 * p[j - 1][f] + l1 * p[j][f] + l2 * p[j + 1][f];
    }
    m
}

/// Refines the signatures `p` at the degrees `d` to `(n − 1)·REFINE + 1` points: a
/// cubic Hermite spline (C¹, through every knot, tangents from [`tangent`]), sampled
/// at REFINE equal steps of each interval.
fn refine_line(p: &[Features], d: &[f64], out: &mut [Features]) {
    let n = p.len();
    for k in 0..n - 1 {
        let h = d[k + 1] - d[k];
        let (m0, m1) = (tangent(p, d, k), tangent(p, d, k + 1));
        for s in 0..REFINE {
            let t = s as f64 / REFINE as f64;
            let (t2, t3) = (t * t, t * t * t);
            let (h00, h10, h01, h11) = (2.0 * t3 - 3.0 * t2 + 1.0, t3 - 2.0 * t2 + t, -2.0 * t3 + 3.0 * t2, t3 - t2);
            let q = &mut out[k * REFINE + s];
            for f in 0..N_FEATURES {
                q[f] = h00 * p[k][f] + h * h10 * m0[f] + h01 * p[k + 1][f] + h * h11 * m1[f];
            }
        }
    }
    out[(n - 1) * REFINE] = p[n - 1];
}

/// The signature surface of a reference point in whitened coordinates, sampled
/// [`REFINE`] times finer than its grid: built once per speed (the detector keeps it
/// while the speed stays), so a window's scores cost a search of its points and a
/// few triangles.
#[derive(Clone, Debug, PartialEq)]
pub struct Surface {
    /// Fine points per axis (0: no signatures).
    m: usize,
    fine: Box<[[Features; MAX_FINE]; MAX_FINE]>,
    /// Each fine point's component along the gain nuisance, p·u.
    fine_u: Box<[[f64; MAX_FINE]; MAX_FINE]>,
    /// How each fine point moves with the speed scale (d p / dε: the signatures at the
    /// speed V/(1 + ε)), and that along u.
    slope: Box<[[Features; MAX_FINE]; MAX_FINE]>,
    slope_u: Box<[[f64; MAX_FINE]; MAX_FINE]>,
    /// The same points laid out for [`Points::d2`]: the axle-1 curve (i, 0), the both
    /// region's knots (REFINE·(a + 1), REFINE·(b + 1)) row by row, and every fine point
    /// row by row (row i at i·MAX_FINE; row 0 is the axle-2 curve (0, j)).
    line1: Box<Points<MAX_FINE>>,
    knots: Box<Points<{ MAX_DEGREES * MAX_DEGREES }>>,
    all: Box<Points<{ MAX_FINE * MAX_FINE }>>,
    /// The whitened gain nuisance u = L⁻¹ e₃ (a unit change of ln(rms2/rms1)) and |u|².
    u: Features,
    uu: f64,
    n: usize,
    /// The grid's failure degrees (degree[0] = 0), n of them.
    degree: [f64; MAX_DEGREES + 1],
    /// Each fine cell's diameter (the largest distance between its corners) and that of
    /// its corners' slopes (the diameter at speed scale ε is at most the sum, the
    /// second times |ε|).
    cell_size: Box<[[(f64, f64); MAX_FINE]; MAX_FINE]>,
    /// Each fine cell's centre (the mean of its corners, cell (i, j) at i·MAX_FINE + j)
    /// and its radius: the largest distance of a corner from it, and that of the slopes
    /// (every point of the cell's triangles lies within the radius at speed scale ε).
    centres: Box<Points<{ MAX_FINE * MAX_FINE }>>,
    cell_radius: Box<[[(f64, f64); MAX_FINE]; MAX_FINE]>,
    /// Each block of BLOCK × BLOCK cells' centre (the mean of its cells' centres; block
    /// (a, b) at a·BLOCKS + b) and its radius: the largest distance of a cell's centre
    /// from it plus that cell's radius, and the same of the slopes. No cell of a block
    /// farther than its radius beyond the reach can pass the cells' test, so the
    /// search skips the block.
    blocks: Box<Points<{ BLOCKS * BLOCKS }>>,
    block_radius: [(f64, f64); BLOCKS * BLOCKS],
}

/// Cells per side of a block of the search, and blocks per side (of the largest grid).
const BLOCK: usize = 4;
const BLOCKS: usize = (MAX_FINE - 1).div_ceil(BLOCK);

/// The pair of failure degrees whose signature is nearest to a deviation
/// ([`Surface::nearest`]): on the whole surface, and on the single-damper curves alone.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Nearest {
    pub any: Fitted,
    pub single: Fitted,
}

/// A point of the signature surface fitted to a deviation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Fitted {
    /// d₁, d₂ (0: healthy, 1: no damping left).
    pub degree: [f64; 2],
    /// The squared whitened distance, with the gain offset.
    pub d2: f64,
    /// The Fisher information of (d₁, d₂) in one window: JᵀJ of the surface's
    /// derivatives J = ∂S/∂(d₁, d₂) in whitened coordinates, less what the gain offset
    /// absorbs where it is free.
    pub info: [[f64; 2]; 2],
}

impl Default for Surface {
    fn default() -> Self {
        Surface {
            m: 0,
            fine: Box::new([[[0.0; N_FEATURES]; MAX_FINE]; MAX_FINE]),
            fine_u: Box::new([[0.0; MAX_FINE]; MAX_FINE]),
            slope: Box::new([[[0.0; N_FEATURES]; MAX_FINE]; MAX_FINE]),
            slope_u: Box::new([[0.0; MAX_FINE]; MAX_FINE]),
            line1: Points::zero(),
            knots: Points::zero(),
            all: Points::zero(),
            u: [0.0; N_FEATURES],
            uu: 0.0,
            n: 0,
            degree: [0.0; MAX_DEGREES + 1],
            cell_size: Box::new([[(0.0, 0.0); MAX_FINE]; MAX_FINE]),
            centres: Points::zero(),
            cell_radius: Box::new([[(0.0, 0.0); MAX_FINE]; MAX_FINE]),
            blocks: Points::zero(),
            block_radius: [(0.0, 0.0); BLOCKS * BLOCKS],
        }
    }
}

impl Surface {
    /// Rebuilds the surface for reference point `r` (no allocation).
    pub fn build(&mut self, r: &RefPoint) {
        let n = r.n;
        self.n = n;
        self.degree = r.degree;
        let mut e3 = [0.0; N_FEATURES];
        e3[RULE_AXLE_FEATURE] = 1.0;
        self.u = forward(&r.chol, &e3);
        self.uu = dot(&self.u, &self.u);
        if r.rule || n < 2 {
            self.m = 0;
            return;
        }
        // The whitened grid and its slope (whitening is linear: it commutes with the
        // interpolation), each made smooth and REFINE times finer.
        let m = (n - 1) * REFINE + 1;
        self.m = m;
        for (src, fine, along) in
            [(&r.grid, &mut self.fine, &mut self.fine_u), (&r.slope, &mut self.slope, &mut self.slope_u)]
        {
            let mut g = [[[0.0; N_FEATURES]; MAX_DEGREES + 1]; MAX_DEGREES + 1];
            for i in 0..n {
                for j in 0..n {
                    if (i, j) != (0, 0) {
                        g[i][j] = forward(&r.chol, &src[i][j]);
                    }
                }
            }
            refine_grid(&g, &r.degree[..n], m, fine);
            for i in 0..m {
                for j in 0..m {
                    along[i][j] = dot(&fine[i][j], &self.u);
                }
            }
        }
        let diameter = |g: &[[Features; MAX_FINE]; MAX_FINE], i: usize, j: usize| {
            let c = [g[i][j], g[i + 1][j], g[i][j + 1], g[i + 1][j + 1]];
            let mut d: f64 = 0.0;
            for a in 0..4 {
                for b in a + 1..4 {
                    let e = sub(&c[a], &c[b]);
                    d = d.max(dot(&e, &e).sqrt());
                }
            }
            d
        };
        let centre = |g: &[[Features; MAX_FINE]; MAX_FINE], i: usize, j: usize| {
            let c = [g[i][j], g[i + 1][j], g[i][j + 1], g[i + 1][j + 1]];
            let mut x = [0.0; N_FEATURES];
            for k in 0..N_FEATURES {
                x[k] = 0.25 * (c[0][k] + c[1][k] + c[2][k] + c[3][k]);
            }
            let r = c.iter().map(|p| dot(&sub(p, &x), &sub(p, &x)).sqrt()).fold(0.0, f64::max);
            (x, r)
        };
        for i in 0..m - 1 {
            for j in 0..m - 1 {
                self.cell_size[i][j] = (diameter(&self.fine, i, j), diameter(&self.slope, i, j));
                let ((p, rp), (q, rq)) = (centre(&self.fine, i, j), centre(&self.slope, i, j));
                self.centres.put(i * MAX_FINE + j, &p, &q, &self.u);
                self.cell_radius[i][j] = (rp, rq);
            }
        }
        let nb = (m - 1).div_ceil(BLOCK);
        for (a, b) in (0..nb).flat_map(|a| (0..nb).map(move |b| (a, b))) {
            let (rows, cols) = (BLOCK * a..(BLOCK * (a + 1)).min(m - 1), BLOCK * b..(BLOCK * (b + 1)).min(m - 1));
            let cells = || rows.clone().flat_map(|i| cols.clone().map(move |j| (i, j)));
            let n = cells().count() as f64;
            let c = &self.centres;
            let mean = |x: &[[f64; MAX_FINE * MAX_FINE]; N_FEATURES]| {
                let mut m = [0.0; N_FEATURES];
                for (k, mk) in m.iter_mut().enumerate() {
                    *mk = cells().map(|(i, j)| x[k][i * MAX_FINE + j]).sum::<f64>() / n;
                }
                m
            };
            let (p, q) = (mean(&c.p), mean(&c.s));
            let from = |x: &[[f64; MAX_FINE * MAX_FINE]; N_FEATURES], y: &Features, t: usize| {
                (0..N_FEATURES).map(|k| (x[k][t] - y[k]).powi(2)).sum::<f64>().sqrt()
            };
            let (mut ra, mut rb) = (0.0f64, 0.0f64);
            for (i, j) in cells() {
                let (r0, r1) = self.cell_radius[i][j];
                ra = ra.max(from(&c.p, &p, i * MAX_FINE + j) + r0);
                rb = rb.max(from(&c.s, &q, i * MAX_FINE + j) + r1);
            }
            self.blocks.put(a * BLOCKS + b, &p, &q, &self.u);
            self.block_radius[a * BLOCKS + b] = (ra, rb);
        }
        let Surface { fine, fine_u, slope, slope_u, line1, knots, all, .. } = self;
        let src = Fine { p: fine, pu: fine_u, s: slope, su: slope_u };
        for i in 0..m {
            line1.set(i, &src, i, 0);
            for j in 0..m {
                all.set(i * MAX_FINE + j, &src, i, j);
            }
        }
        let nk = n - 1;
        for a in 0..nk {
            for b in 0..nk {
                knots.set(a * nk + b, &src, REFINE * (a + 1), REFINE * (b + 1));
            }
        }
    }

    /// Squared distances from the whitened deviation `w` to the axle-1 curve, the
    /// axle-2 curve and the both-dampers region, each point allowed a gain offset
    /// γ ∈ `gain` along u (see [`Tolerance`]): the nearest fine point (the both region
    /// searched coarse to fine: its grid knots, then the fine points around the best
    /// knot), then the segments or triangles around it with that point's offset.
    #[inline(always)]
    fn distances(&self, w: &Features, gain: (f64, f64), prior: f64, eps: f64) -> [f64; 3] {
        let m = self.m;
        let at = |i: usize, j: usize| self.at(i, j, eps);
        let q = Query { w: *w, wu: dot(w, &self.u), eps, uu: self.uu + prior, gain };
        // The distances of one run of points (a curve, the knots or a row).
        const RUN: usize = if MAX_FINE > MAX_DEGREES * MAX_DEGREES { MAX_FINE } else { MAX_DEGREES * MAX_DEGREES };
        let mut d = [0.0; RUN];
        // The polylines: every fine point, then the segments beside the nearest.
        self.line1.d2(0, m, &q, &mut d);
        let d1 = self.curve_nearest(&d[..m], &q, &|i| (i, 0)).0;
        self.all.d2(0, m, &q, &mut d);
        let d2 = self.curve_nearest(&d[..m], &q, &|j| (0, j)).0;
        // Both: the region from degree BOTH_FLOOR on either axle (knot k0, fine index
        // REFINE·k0), searched at its knots, then at the fine points around the best knot.
        let k0 = self.both_floor();
        let lo = REFINE * k0;
        let nk = self.n - 1;
        self.knots.d2(0, nk * nk, &q, &mut d);
        for (kb, x) in d[..nk * nk].iter_mut().enumerate() {
            if kb / nk + 1 < k0 || kb % nk + 1 < k0 {
                *x = f64::INFINITY;
            }
        }
        let (kb, mut best) = first_min(&d[..nk * nk]);
        let (ci, cj) = (REFINE * (kb / nk + 1), REFINE * (kb % nk + 1));
        let (mut bi, mut bj) = (ci, cj);
        let (j0, j1) = (cj.saturating_sub(REFINE).max(lo), (cj + REFINE + 1).min(m));
        for i in ci.saturating_sub(REFINE).max(lo)..(ci + REFINE + 1).min(m) {
            self.all.d2(i * MAX_FINE + j0, i * MAX_FINE + j1, &q, &mut d);
            let (k, v) = first_min(&d[..j1 - j0]);
            if v < best {
                (best, bi, bj) = (v, i, j0 + k);
            }
        }
        let ws = self.shifted(&q, bi, bj);
        let mut db = best;
        for i in bi.saturating_sub(1).max(lo)..(bi + 1).min(m - 1) {
            for j in bj.saturating_sub(1).max(lo)..(bj + 1).min(m - 1) {
                let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1));
                db = db.min(dist2_triangle(&ws, &a, &b, &c)).min(dist2_triangle(&ws, &d, &b, &c));
            }
        }
        [d1, d2, db]
    }

    /// The point of the whole signature surface (the healthy point, both curves and the
    /// both region: every pair of degrees of the grid) nearest to `w` at the speed scale
    /// ε, with its gain offset γ ∈ `gain`: the nearest fine point, then the triangles
    /// of the cells around it and of every cell that may hold a nearer point; and the
    /// nearest point of the single-damper curves alone. `None` without signatures.
    pub fn nearest(&self, w: &Features, gain: (f64, f64), prior: f64, eps: f64) -> Option<Nearest> {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx") {
            // SAFETY: AVX is available (checked just above).
            return unsafe { self.nearest_avx(w, gain, prior, eps) };
        }
        self.nearest_portable::<true>(w, gain, prior, eps)
    }

    /// [`Surface::nearest`] compiled for AVX (the runs of [`Points::d2`] four lanes wide,
    /// the same operations, none fused: the same bits).
    ///
    /// # Safety
    /// The CPU must support AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn nearest_avx(&self, w: &Features, gain: (f64, f64), prior: f64, eps: f64) -> Option<Nearest> {
        self.nearest_portable::<true>(w, gain, prior, eps)
    }

    /// `BLOCKS_PRUNED`: whether the search skips the blocks of cells beyond reach (false
    /// only in the test that shows the same cells are searched either way).
    #[inline(always)]
    fn nearest_portable<const BLOCKS_PRUNED: bool>(
        &self,
        w: &Features,
        gain: (f64, f64),
        prior: f64,
        eps: f64,
    ) -> Option<Nearest> {
        let m = self.m;
        if m < 2 {
            return None;
        }
        let q = Query { w: *w, wu: dot(w, &self.u), eps, uu: self.uu + prior, gain };
        let at = |i: usize, j: usize| self.at(i, j, eps);
        let shifted = |i: usize, j: usize| self.shifted(&q, i, j);
        // Every fine point's squared distance that the search below can read (with its
        // own best gain offset), and the nearest fine point: the first in row order.
        let nb = (m - 1).div_ceil(BLOCK);
        let blocks = BLOCKS_PRUNED && prior >= 0.0;
        let mut dblock = [0.0; BLOCKS * BLOCKS];
        let mut d = [[f64::INFINITY; MAX_FINE]; MAX_FINE];
        let (mut best, mut bi, mut bj) = (f64::INFINITY, 0, 0);
        if blocks {
            self.blocks.d2(0, BLOCKS * BLOCKS, &q, &mut dblock);
            self.scan_blocks(&q, &dblock, &mut d, (&mut best, &mut bi, &mut bj));
        } else {
            for i in 0..m {
                self.all.d2(i * MAX_FINE, i * MAX_FINE + m, &q, &mut d[i]);
                let (j, v) = first_min(&d[i][..m]);
                if v < best {
                    (best, bi, bj) = (v, i, j);
                }
            }
        }
        // The two triangles of cell (i, j): (i, j), (i + 1, j), (i, j + 1) and
        // (i + 1, j + 1), (i, j + 1), (i + 1, j), with the fine coordinates of the point.
        let cell = |ws: &Features, i: usize, j: usize| -> (f64, f64, f64) {
            let (a, b, c, e) = (at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1));
            let (x, y) = (i as f64, j as f64);
            let (d1, s1, t1) = closest_in_triangle(ws, &a, &b, &c);
            let (d2, s2, t2) = closest_in_triangle(ws, &e, &c, &b);
            if d2 < d1 {
                (d2, x + 1.0 - s2, y + 1.0 - t2)
            } else {
                (d1, x + s1, y + t1)
            }
        };
        // The cells around the nearest fine point first; then every other cell that
        // may hold a nearer point: both its centre less its radius and its nearest
        // corner less its diameter (bounds that hold for any gain offset) within the
        // best distance. The surface folds where one degree's effect turns into the
        // other's, so a near fine point can lie cells away from the nearest point.
        let (mut fi, mut fj) = (bi as f64, bj as f64);
        let ws = shifted(bi, bj);
        let around = |i: usize, j: usize| i + 1 >= bi && i <= bi && j + 1 >= bj && j <= bj;
        for i in bi.saturating_sub(1)..(bi + 1).min(m - 1) {
            for j in bj.saturating_sub(1)..(bj + 1).min(m - 1) {
                let (dd, ci, cj) = cell(&ws, i, j);
                if dd < best {
                    (best, fi, fj) = (dd, ci, cj);
                }
            }
        }
        let ae = eps.abs();
        let mut reach = best.sqrt();
        let mut dc = [0.0; MAX_FINE];
        // The distance with the best gain offset is a Euclidean distance to a set (the
        // segment of w shifted along u, the prior a coordinate of its own), so it moves
        // by at most as much as the point does: a block whose centre lies beyond the
        // reach by its radius holds no cell the test below would take. The margin
        // covers the rounding of both tests, so the same cells are searched.
        for i in 0..m - 1 {
            for b in 0..nb {
                let (j0, j1) = (BLOCK * b, (BLOCK * (b + 1)).min(m - 1));
                if blocks && self.beyond_reach(&dblock, (i / BLOCK) * BLOCKS + b, reach, ae) {
                    continue;
                }
                self.centres.d2(i * MAX_FINE + j0, i * MAX_FINE + j1, &q, &mut dc);
                for j in j0..j1 {
                    let (r0, r1) = self.cell_radius[i][j];
                    let rc = reach + r0 + ae * r1;
                    if dc[j - j0] >= rc * rc {
                        continue;
                    }
                    let dmin = d[i][j].min(d[i + 1][j]).min(d[i][j + 1]).min(d[i + 1][j + 1]);
                    let r = reach + self.cell_size[i][j].0 + ae * self.cell_size[i][j].1;
                    if dmin >= r * r || around(i, j) {
                        continue;
                    }
                    let corners = [(i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1)];
                    let &(x, y) = corners.iter().find(|&&(x, y)| d[x][y] == dmin).unwrap_or(&corners[0]);
                    let (dd, ci, cj) = cell(&shifted(x, y), i, j);
                    if dd < best {
                        (best, fi, fj) = (dd, ci, cj);
                        reach = best.sqrt();
                    }
                }
            }
        }
        // The nearest point of the single-damper curves alone (as the scores' polylines).
        let mut column = [0.0; MAX_FINE];
        for (i, c) in column[..m].iter_mut().enumerate() {
            *c = d[i][0];
        }
        let (c1, f1) = self.curve_nearest(&column[..m], &q, &|i| (i, 0));
        let (c2, f2) = self.curve_nearest(&d[0][..m], &q, &|j| (0, j));
        let (cbest, cf) = if c2 < c1 { (c2, (0.0, f2)) } else { (c1, (f1, 0.0)) };
        let fisher = |fi: f64, fj: f64| {
            // The surface's derivatives per unit degree in the cell of the point.
            let cell = |f: f64| (f.floor().max(0.0) as usize).min(m - 2);
            let (ci, cj) = (cell(fi), cell(fj));
            let step = |k: usize| self.degree_at(k as f64 + 1.0) - self.degree_at(k as f64);
            let (p, p1, p2) = (at(ci, cj), at(ci + 1, cj), at(ci, cj + 1));
            let (h1, h2) = (step(ci), step(cj));
            let mut tangent = [[0.0; N_FEATURES]; 2];
            for k in 0..N_FEATURES {
                tangent[0][k] = (p1[k] - p[k]) / h1;
                tangent[1][k] = (p2[k] - p[k]) / h2;
            }
            // Fisher information of (d₁, d₂) in one window (unit whitened noise); where
            // the gain offset is free it absorbs the part along u (the Schur complement).
            let mut info = [[0.0; 2]; 2];
            for a in 0..2 {
                for b in 0..2 {
                    info[a][b] = dot(&tangent[a], &tangent[b]);
                }
            }
            let (ri, rj) = ((fi.round() as usize).min(m - 1), (fj.round() as usize).min(m - 1));
            let g = q.offset(q.wu - (self.fine_u[ri][rj] + eps * self.slope_u[ri][rj]));
            if q.uu > 0.0 && g > gain.0 && g < gain.1 {
                let tu = [dot(&tangent[0], &self.u), dot(&tangent[1], &self.u)];
                for a in 0..2 {
                    for b in 0..2 {
                        info[a][b] -= tu[a] * tu[b] / q.uu;
                    }
                }
            }
            info
        };
        let single =
            Fitted { degree: [self.degree_at(cf.0), self.degree_at(cf.1)], d2: cbest, info: fisher(cf.0, cf.1) };
        let any = Fitted { degree: [self.degree_at(fi), self.degree_at(fj)], d2: best, info: fisher(fi, fj) };
        Some(Nearest { any, single })
    }

    /// The fine points' squared distances `d` that [`Surface::nearest`] reads, and the
    /// nearest fine point (`best`, at the first (i, j) in row order among equals), as
    /// the scan of every point gives them: the axle-2 curve (row 0) and the axle-1 curve
    /// (column 0), which the curves' search reads, then the corners of each block of
    /// cells whose centre (distances `dblock`) lies within its radius of the reach of
    /// the best point so far. A block beyond holds no point as near as the best (every
    /// corner of its cells lies within its radius of its centre, and the distance with
    /// the best gain offset moves by at most as much as the point), and the cells'
    /// search skips it too (its reach is never longer): its distances stay unread.
    #[inline(always)]
    fn scan_blocks(
        &self,
        q: &Query,
        dblock: &[f64; BLOCKS * BLOCKS],
        d: &mut [[f64; MAX_FINE]; MAX_FINE],
        (best, bi, bj): (&mut f64, &mut usize, &mut usize),
    ) {
        let m = self.m;
        // Row order's first among equals; NaN never (as the scan's `d < best`).
        let take = |best: &mut f64, bi: &mut usize, bj: &mut usize, v: f64, i: usize, j: usize| {
            if v < *best || (v == *best && (i, j) < (*bi, *bj)) {
                (*best, *bi, *bj) = (v, i, j);
            }
        };
        let mut column = [0.0; MAX_FINE];
        self.all.d2(0, m, q, &mut d[0]);
        self.line1.d2(0, m, q, &mut column);
        for j in 0..m {
            take(best, bi, bj, d[0][j], 0, j);
        }
        for (i, &c) in column[..m].iter().enumerate().skip(1) {
            d[i][0] = c;
            take(best, bi, bj, c, i, 0);
        }
        let ae = q.eps.abs();
        let nb = (m - 1).div_ceil(BLOCK);
        for a in 0..nb {
            for b in 0..nb {
                if self.beyond_reach(dblock, a * BLOCKS + b, best.sqrt(), ae) {
                    continue;
                }
                // The corners of the block's cells (those of row and column 0 are in).
                let (j0, j1) = ((BLOCK * b).max(1), (BLOCK * (b + 1)).min(m - 1) + 1);
                for i in (BLOCK * a).max(1)..(BLOCK * (a + 1)).min(m - 1) + 1 {
                    self.all.d2(i * MAX_FINE + j0, i * MAX_FINE + j1, q, &mut d[i][j0..]);
                    let (k, v) = first_min(&d[i][j0..j1]);
                    take(best, bi, bj, v, i, j0 + k);
                }
            }
        }
    }

    /// Whether block `k` (its centre's squared distance in `dblock`) lies beyond `reach`
    /// by more than its radius at the speed scale |ε| = `ae`: then none of its cells'
    /// points comes within the reach. The margin covers the rounding of both distances,
    /// so the scan of the fine points and the cells' search skip the same blocks for the
    /// same reach.
    #[inline(always)]
    fn beyond_reach(&self, dblock: &[f64; BLOCKS * BLOCKS], k: usize, reach: f64, ae: f64) -> bool {
        let (ra, rb) = self.block_radius[k];
        let r = (reach + ra + ae * rb) * (1.0 + 1e-9) + 1e-9;
        dblock[k] >= r * r
    }

    /// Fine point (i, j) at the speed scale ε: moved by ε·slope.
    #[inline(always)]
    fn at(&self, i: usize, j: usize, eps: f64) -> Features {
        let (p, s) = (&self.fine[i][j], &self.slope[i][j]);
        let mut x = *p;
        for k in 0..N_FEATURES {
            x[k] += eps * s[k];
        }
        x
    }

    /// The query's deviation less the best gain offset γ at fine point (i, j) (as in
    /// [`Points::d2`]).
    #[inline(always)]
    fn shifted(&self, q: &Query, i: usize, j: usize) -> Features {
        let g = q.offset(q.wu - (self.fine_u[i][j] + q.eps * self.slope_u[i][j]));
        let mut v = q.w;
        for k in 0..N_FEATURES {
            v[k] -= g * self.u[k];
        }
        v
    }

    /// The nearest point of a curve of the surface, from the squared distances `d` of its
    /// fine points (point k at fine indices `ij(k)`): the nearest fine point, then the
    /// segments beside it with that point's gain offset. Its squared distance and its
    /// position along the curve (in fine points).
    #[inline(always)]
    fn curve_nearest(&self, d: &[f64], q: &Query, ij: &dyn Fn(usize) -> (usize, usize)) -> (f64, f64) {
        let m = d.len();
        let (k, best) = first_min(d);
        let (i, j) = ij(k);
        let ws = self.shifted(q, i, j);
        let at = |(i, j): (usize, usize)| self.at(i, j, q.eps);
        let (mut b, mut f) = (best, k as f64);
        for lo in [k.wrapping_sub(1), k] {
            if lo < m && lo + 1 < m {
                let (dd, t) = closest_on_segment(&ws, &at(ij(lo)), &at(ij(lo + 1)));
                if dd < b {
                    f = lo as f64 + t;
                }
                b = b.min(dd);
            }
        }
        (b, f)
    }

    /// The first knot of the two-damper surface the naming reads: the first degree at
    /// [`BOTH_FLOOR`] or above (the largest where none is).
    fn both_floor(&self) -> usize {
        (1..self.n).find(|&k| self.degree[k] >= BOTH_FLOOR - 1e-9).unwrap_or(self.n - 1)
    }

    /// The failure degree at fine coordinate `f` (the grid's degrees at multiples of
    /// REFINE, linear between).
    fn degree_at(&self, f: f64) -> f64 {
        let top = (self.n - 1) as f64;
        let x = (f / REFINE as f64).clamp(0.0, top);
        let k = (x.floor() as usize).min(self.n - 2);
        let t = x - k as f64;
        self.degree[k] + t * (self.degree[k + 1] - self.degree[k])
    }

    /// Squared distance of `w` from the healthy point (the origin), with the gain offset.
    fn healthy(&self, w: &Features, gain: (f64, f64), prior: f64) -> f64 {
        let wu = dot(w, &self.u);
        let uu = self.uu + prior;
        let g = if uu > 0.0 { (wu / uu).clamp(gain.0, gain.1) } else { 0.0 };
        dot(w, w) - 2.0 * g * wu + g * g * uu
    }
}

/// What the verdict tolerates in a window's features besides the failure: an error of
/// the speed input (its lag scale 1 + ε, each [`Candidate`] one ε) and a gain mismatch
/// of the two accelerometers, a factor within [1 − g, 1 + g] on rms2/rms1, which moves
/// only ln(rms2/rms1), by γ ∈ [ln(1 − g), ln(1 + g)].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    pub gain: (f64, f64),
    /// The priors of the nuisances, 1/σ² (0: none): a gain offset γ costs
    /// `gain_prior`·γ², a speed scale ε costs `speed_prior`·ε².
    pub gain_prior: f64,
    pub speed_prior: f64,
}

impl Tolerance {
    /// The tolerance of a gain mismatch up to `g` (relative; 0: none).
    pub fn of_gain(g: f64) -> Self {
        let g = g.clamp(0.0, 0.9);
        Tolerance { gain: (libm::log(1.0 - g), libm::log(1.0 + g)), gain_prior: 0.0, speed_prior: 0.0 }
    }
}

/// The window's features read at one speed scale: the lag (1 + ε)·wheelbase, and the
/// healthy mean at the speed V/(1 + ε) it implies.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    pub eps: f64,
    pub x: Features,
    pub mean: Features,
}

/// The best fit of each hypothesis over the candidates: squared whitened distances of
/// healthy, axle 1, axle 2 and both, and the ε of each.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Fit {
    pub d2: [f64; 4],
    pub eps: [f64; 4],
}

/// Fits every hypothesis to the window (each at the candidate and gain offset that
/// suit it best) against the reference point `r` whose surface is `surf`.
pub fn fit(r: &RefPoint, surf: &Surface, cands: &[Candidate], tol: &Tolerance) -> Fit {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx") {
        // SAFETY: AVX is available (checked just above).
        return unsafe { fit_avx(r, surf, cands, tol) };
    }
    fit_portable(r, surf, cands, tol)
}

/// [`fit`] compiled for AVX: the compiler makes the runs of [`Points::d2`] four lanes
/// wide. The operations are those of [`fit_portable`], none fused, so the bits are too.
///
/// # Safety
/// The CPU must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn fit_avx(r: &RefPoint, surf: &Surface, cands: &[Candidate], tol: &Tolerance) -> Fit {
    fit_portable(r, surf, cands, tol)
}

/// [`fit`] on the instruction set of the build (SSE2 on x86-64: two lanes).
#[inline(always)]
fn fit_portable(r: &RefPoint, surf: &Surface, cands: &[Candidate], tol: &Tolerance) -> Fit {
    let mut f = Fit { d2: [f64::INFINITY; 4], eps: [0.0; 4] };
    for c in cands {
        let w = forward(&r.chol, &sub(&c.x, &c.mean));
        let h = surf.healthy(&w, tol.gain, tol.gain_prior);
        let [d1, d2, db] =
            if surf.m == 0 { [f64::INFINITY; 3] } else { surf.distances(&w, tol.gain, tol.gain_prior, c.eps) };
        let prior = tol.speed_prior * c.eps * c.eps;
        for (k, d) in [h, d1, d2, db].into_iter().map(|d| d + prior).enumerate() {
            if d < f.d2[k] {
                f.d2[k] = d;
                f.eps[k] = c.eps;
            }
        }
    }
    f
}

/// The gain offset γ (in ln(rms2/rms1)) that fits candidate `c` to a healthy bogie best,
/// within the tolerance.
pub fn healthy_gain(r: &RefPoint, surf: &Surface, c: &Candidate, tol: &Tolerance) -> f64 {
    let w = forward(&r.chol, &sub(&c.x, &c.mean));
    let uu = surf.uu + tol.gain_prior;
    if uu > 0.0 {
        (dot(&w, &surf.u) / uu).clamp(tol.gain.0, tol.gain.1)
    } else {
        0.0
    }
}

/// The squared whitened distance of candidate `c` from a healthy bogie (with the gain
/// offset).
pub fn healthy_d2(r: &RefPoint, surf: &Surface, c: &Candidate, tol: &Tolerance) -> f64 {
    surf.healthy(&forward(&r.chol, &sub(&c.x, &c.mean)), tol.gain, tol.gain_prior) + tol.speed_prior * c.eps * c.eps
}

/// The scores (z1, z2, z_both) of a window: the likelihood ratio of each class against
/// a healthy bogie, each at its best fit, the two-damper surface counted with its
/// margin (see the module documentation); with the rule, the rule's score at the
/// candidate that fits a healthy bogie best.
pub fn scores_of(r: &RefPoint, surf: &Surface, cands: &[Candidate], tol: &Tolerance) -> ([f64; 3], Fit) {
    if r.rule {
        let mut best = (f64::INFINITY, 0);
        for (i, c) in cands.iter().enumerate() {
            let w = forward(&r.chol, &sub(&c.x, &c.mean));
            let h = surf.healthy(&w, tol.gain, tol.gain_prior) + tol.speed_prior * c.eps * c.eps;
            if h < best.0 {
                best = (h, i);
            }
        }
        let c = &cands[best.1];
        let mut dev = sub(&c.x, &c.mean);
        // The gain offset the tolerance allows takes away that much of ln(rms2/rms1).
        let d3 = dev[RULE_AXLE_FEATURE];
        dev[RULE_AXLE_FEATURE] = d3 - d3.clamp(tol.gain.0, tol.gain.1);
        let fit = Fit { d2: [best.0, f64::INFINITY, f64::INFINITY, f64::INFINITY], eps: [c.eps; 4] };
        return (rule_scores(r, &dev), fit);
    }
    if surf.m == 0 {
        return ([0.0; 3], Fit::default());
    }
    let f = fit(r, surf, cands, tol);
    let h = f.d2[0];
    let glr = |d2: f64| (h - d2).max(0.0).sqrt();
    // Both dampers: a surface fits noise and the signatures' own errors better than a
    // curve does (one more degree of freedom), so it must explain the deviation by a
    // margin: BOTH_DETECT_MARGIN standard deviations (the class choice asks for
    // BOTH_MARGIN, [`naming`]), plus BOTH_RELATIVE of the deviation.
    let margin = BOTH_DETECT_MARGIN * BOTH_DETECT_MARGIN + BOTH_RELATIVE * BOTH_RELATIVE * h;
    ([glr(f.d2[1]), glr(f.d2[2]), glr(f.d2[3] + margin)], f)
}

/// The scores (z1, z2, z_both) of features `x` against the reference point `r`, whose
/// surface is `surf` (built from `r` by [`Surface::build`]), with nothing tolerated.
pub fn scores_with(r: &RefPoint, surf: &Surface, x: &Features) -> [f64; 3] {
    let c = Candidate { eps: 0.0, x: *x, mean: r.mean };
    scores_of(r, surf, &[c], &Tolerance { gain: (0.0, 0.0), gain_prior: 0.0, speed_prior: 0.0 }).0
}

/// The scores (z1, z2, z_both) of features `x` against the reference point (builds
/// the surface; the detector keeps one per speed instead).
pub fn scores(r: &RefPoint, x: &Features) -> [f64; 3] {
    let mut s = Surface::default();
    s.build(r);
    scores_with(r, &s, x)
}

/// The relative part of the margin: interpolated and simulated signatures are
/// uncertain in proportion to the shift.
pub const BOTH_RELATIVE: f64 = 0.02;

/// The smallest degree of each damper on the two-damper surface the naming reads
/// (the knots of the grid from this degree on). Near an axis, at (d, 0.15), the surface
/// lies within a few standard deviations of the single curve at (d, 0), so it won the
/// tie for a single failure wherever noise or a signal the reference was not made from
/// leaned that way; from 0.35 on the second damper's share is clear of that. A pair with
/// one damper below the floor is named after the other one (its severity still
/// estimates both degrees, [`crate::severity`]). The region starts at the grid's first
/// degree at or above the floor (0.35 on the default grid; a grid of 0.3, 0.6, 1 starts it
/// at 0.6, and one with no degree that high keeps only its corner, both at the largest).
pub const BOTH_FLOOR: f64 = 0.35;

/// How much better (in whitened distance², as a square root: standard deviations)
/// the two-damper surface must fit than its distance alone says before it names the
/// failure ([`naming`]): the surface has one degree of freedom more than each
/// single-damper polyline, and a single failure's windows that lean towards it must
/// not be called "both".
pub const BOTH_MARGIN: f64 = 4.0;

/// The same margin in the two-damper class's score (`score_both`), the evidence the
/// alarm reads: 2.5² ≈ 6.6, the 99 % point of the χ² of one degree of freedom, what the
/// surface's extra dimension fits of a healthy window's noise. With the naming's margin
/// in the score too, a pair of 50 % dampers, whose signature is the faintest (the CCC
/// hardly moves when both fail alike), often stayed below the threshold: on the paper's
/// vehicle 2.5 is as low as the shipped reference stays quiet on jointed track (at 2,
/// one healthy jointed run of 45 raised an alarm).
pub const BOTH_DETECT_MARGIN: f64 = 2.5;

/// The class scores the naming compares (the alarm's class sums, [`Alarm::sums`]): the
/// scores with the two-damper class's at [`BOTH_MARGIN`] instead of
/// [`BOTH_DETECT_MARGIN`].
pub fn naming(z: [f64; 3]) -> [f64; 3] {
    let more = BOTH_MARGIN * BOTH_MARGIN - BOTH_DETECT_MARGIN * BOTH_DETECT_MARGIN;
    [z[0], z[1], (z[2] * z[2] - more).max(0.0).sqrt()]
}

/// The vehicle-independent rule (see the module documentation).
fn rule_scores(r: &RefPoint, dev: &Features) -> [f64; 3] {
    // σ_i from the Cholesky rows; sᵀ R s = |Lᵀ D⁻¹ s|².
    let mut sd = [0.0; N_FEATURES];
    for i in 0..N_FEATURES {
        sd[i] = r.chol[i][..=i].iter().map(|x| x * x).sum::<f64>().sqrt();
    }
    let mut num = 0.0;
    let mut v = [0.0; N_FEATURES];
    for i in 0..N_FEATURES {
        if RULE_PATTERN[i] != 0.0 {
            num += RULE_PATTERN[i] * dev[i] / sd[i];
            for (k, vk) in v.iter_mut().enumerate().take(i + 1) {
                *vk += r.chol[i][k] * RULE_PATTERN[i] / sd[i];
            }
        }
    }
    let den = dot(&v, &v).sqrt();
    let z = if den > 0.0 { num.abs() / den } else { 0.0 };
    if dev[RULE_AXLE_FEATURE] < 0.0 {
        [z, 0.0, 0.0]
    } else {
        [0.0, z, 0.0]
    }
}

/// The alarm logic over consecutive windows.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Alarm {
    /// Consecutive windows in the failure area, and their class scores for the naming
    /// ([`naming`]) summed with a memory of `alarm_windows` windows at the alarm,
    /// growing by one window per window up to the update's `memory` (the windows in one
    /// window length).
    pub run: u32,
    pub sums: [f64; 3],
    /// Consecutive windows below the bare method's CCC limit.
    pub bare_run: u32,
}

/// The verdict after a window.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Verdict {
    /// Scores of axle 1, axle 2 and both.
    pub scores: [f64; 3],
    pub fault: bool,
    /// 0 none, 1, 2, or 3 (both).
    pub suspect_axle: i32,
    pub fault_bare: bool,
}

impl Verdict {
    pub fn score1(&self) -> f64 {
        self.scores[0]
    }
    pub fn score2(&self) -> f64 {
        self.scores[1]
    }
    pub fn score_both(&self) -> f64 {
        self.scores[2]
    }
}

impl Alarm {
    /// Updates with one valid window's scores and CCC. `memory`: the most windows the
    /// class sums remember (see [`Alarm::sums`]; at least `alarm_windows`).
    pub fn update(
        &mut self,
        z: [f64; 3],
        ccc: f64,
        threshold: f64,
        alarm_windows: u32,
        memory: u32,
        bare_limit: f64,
    ) -> Verdict {
        if z.iter().cloned().fold(f64::NEG_INFINITY, f64::max) > threshold {
            self.run = self.run.saturating_add(1);
            // The class scores summed with a memory of alarm_windows windows at the
            // alarm, so that they weigh the windows that raised it; then of one window
            // more per window in the failure area, up to `memory`: the class choice
            // accumulates evidence over the run (a single-damper curve that fits one
            // window's noise or an unmodelled nuisance as well as the two-damper
            // surface does, or the other way round, rarely does so window after
            // window), while the windows of the transition (they mix two states, which
            // the two-damper surface fits best) still fade as the run goes on.
            let n = alarm_windows.max(1);
            let mem = self.run.clamp(n, memory.max(n));
            let keep = 1.0 - 1.0 / mem as f64;
            for (s, x) in self.sums.iter_mut().zip(naming(z)) {
                *s = *s * keep + x;
            }
        } else {
            self.run = 0;
            self.sums = [0.0; 3];
        }
        if ccc < bare_limit {
            self.bare_run = self.bare_run.saturating_add(1);
        } else {
            self.bare_run = 0;
        }
        let fault = self.run >= alarm_windows.max(1);
        let best = (0..3).fold(0, |b, i| if self.sums[i] > self.sums[b] { i } else { b });
        Verdict {
            scores: z,
            fault,
            suspect_axle: if fault { best as i32 + 1 } else { 0 },
            fault_bare: self.bare_run >= alarm_windows.max(1),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference::Reference;
    use crate::test_rng::XorShift;

    /// The distances point by point, as they were written before [`Points`]: every fine
    /// point moved and measured in turn, the nearest kept by `d < best`.
    fn distances_point_by_point(s: &Surface, w: &Features, gain: (f64, f64), prior: f64, eps: f64) -> [f64; 3] {
        let m = s.m;
        let at = |i: usize, j: usize| -> (Features, f64) {
            let mut q = s.fine[i][j];
            for k in 0..N_FEATURES {
                q[k] += eps * s.slope[i][j][k];
            }
            (q, s.fine_u[i][j] + eps * s.slope_u[i][j])
        };
        let wu = dot(w, &s.u);
        let uu = s.uu + prior;
        let d2p = |p: &Features, pu: f64| {
            let d = sub(w, p);
            let ru = wu - pu;
            let g = if uu > 0.0 { (ru / uu).clamp(gain.0, gain.1) } else { 0.0 };
            (dot(&d, &d) - 2.0 * g * ru + g * g * uu, g)
        };
        let shifted = |g: f64| {
            let mut v = *w;
            for k in 0..N_FEATURES {
                v[k] -= g * s.u[k];
            }
            v
        };
        let line = |pts: Vec<(Features, f64)>| {
            let (mut best, mut k, mut g) = (f64::INFINITY, 0, 0.0);
            for (i, (p, pu)) in pts.iter().enumerate() {
                let (d, gi) = d2p(p, *pu);
                if d < best {
                    (best, k, g) = (d, i, gi);
                }
            }
            let ws = shifted(g);
            let mut b = best;
            if k > 0 {
                b = b.min(closest_on_segment(&ws, &pts[k - 1].0, &pts[k].0).0);
            }
            if k + 1 < pts.len() {
                b = b.min(closest_on_segment(&ws, &pts[k].0, &pts[k + 1].0).0);
            }
            b
        };
        let d1 = line((0..m).map(|i| at(i, 0)).collect());
        let d2 = line((0..m).map(|j| at(0, j)).collect());
        let lo = REFINE * s.both_floor();
        let (mut best, mut bi, mut bj, mut bg) = (f64::INFINITY, lo, lo, 0.0);
        for i in (lo..m).step_by(REFINE) {
            for j in (lo..m).step_by(REFINE) {
                let (d, g) = d2p(&at(i, j).0, at(i, j).1);
                if d < best {
                    (best, bi, bj, bg) = (d, i, j, g);
                }
            }
        }
        let (ci, cj) = (bi, bj);
        for i in ci.saturating_sub(REFINE).max(lo)..(ci + REFINE + 1).min(m) {
            for j in cj.saturating_sub(REFINE).max(lo)..(cj + REFINE + 1).min(m) {
                let (d, g) = d2p(&at(i, j).0, at(i, j).1);
                if d < best {
                    (best, bi, bj, bg) = (d, i, j, g);
                }
            }
        }
        let ws = shifted(bg);
        let mut db = best;
        for i in bi.saturating_sub(1).max(lo)..(bi + 1).min(m - 1) {
            for j in bj.saturating_sub(1).max(lo)..(bj + 1).min(m - 1) {
                let (a, b, c, d) = (at(i, j).0, at(i + 1, j).0, at(i, j + 1).0, at(i + 1, j + 1).0);
                db = db.min(dist2_triangle(&ws, &a, &b, &c)).min(dist2_triangle(&ws, &d, &b, &c));
            }
        }
        [d1, d2, db]
    }

    fn shipped() -> Reference {
        crate::reference::shipped_for_tests()
    }

    /// Deviations near the healthy point, along the failure curves, inside the both
    /// region, far outside, and each with speed scales and gain ranges of all kinds
    /// (narrow, wide, one-sided, none, with a prior): the runs of [`Points::d2`] give
    /// the point-by-point search's bits.
    #[test]
    fn the_vectorised_search_gives_the_bits_of_the_point_by_point_one() {
        let r = shipped();
        let mut surf = Surface::default();
        let mut seed = 7u64;
        let mut rnd = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut cases = 0;
        for v in [20.0, 27.8, 36.0, 44.0] {
            let p = r.at(v).unwrap();
            surf.build(&p);
            assert!(surf.m > 0, "the shipped reference has signatures at {v} m/s");
            for _ in 0..300 {
                // A point of the surface (fine index a, b), moved by noise of size σ.
                let (a, b) = (((rnd() + 1.0) * 20.0) as usize % surf.m, ((rnd() + 1.0) * 20.0) as usize % surf.m);
                let sigma = [0.0, 0.3, 1.0, 3.0, 30.0][((rnd() + 1.0) * 2.5) as usize % 5];
                let mut w = surf.fine[a][b];
                for x in w.iter_mut() {
                    *x += sigma * rnd();
                }
                let eps = 0.05 * rnd();
                let g = 0.1 * rnd().abs();
                let gain = [(0.0, 0.0), (-g, g), (0.0, g), (-g, 0.5 * g)][((rnd() + 1.0) * 2.0) as usize % 4];
                let prior = if rnd() > 0.0 { 0.0 } else { 50.0 * rnd().abs() };
                let want = distances_point_by_point(&surf, &w, gain, prior, eps);
                let got = surf.distances(&w, gain, prior, eps);
                assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits), "v {v} w {w:?} eps {eps} gain {gain:?}");
                cases += 1;
            }
        }
        assert_eq!(cases, 1200);
    }

    /// The nearest point of the surface to one of its own points is that point: at every
    /// knot of the grid (the healthy point, both curves, the both region) at several
    /// speeds and speed scales, the degrees are the knot's; between knots (the middle of
    /// a fine cell's edge) the degrees are interpolated; a small move off the surface
    /// moves them little; and the Fisher information is positive definite.
    /// Skipping the blocks of cells beyond reach (in the scan of the fine points and in
    /// the search of the cells) finds the same point, bit for bit, as scanning every
    /// point and testing every cell: deviations near and far from the surface, on it, at every
    /// speed scale and gain range, at every speed of the shipped reference.
    #[test]
    fn the_block_search_finds_the_point_of_the_cell_by_cell_one() {
        let r = shipped();
        let mut surf = Surface::default();
        let mut rng = XorShift::new(0x6a09_e667_f3bc_c908);
        let mut u = || rng.uniform();
        let mut n = 0;
        let (lo, hi) = r.speed_range();
        for p in (0..=6).filter_map(|k| r.at(lo + (hi - lo) * k as f64 / 6.0)).filter(|p| p.n >= 3 && !p.rule) {
            surf.build(&p);
            for _ in 0..300 {
                let eps = 0.1 * (u() - 0.5);
                let (i, j) = ((u() * surf.m as f64) as usize, (u() * surf.m as f64) as usize);
                let scale = [0.0, 0.1, 1.0, 5.0][(u() * 4.0) as usize];
                let mut w = surf.at(i, j, eps);
                for x in w.iter_mut() {
                    *x += scale * (u() - 0.5);
                }
                let g = 0.2 * u();
                let (gain, prior) = [((0.0, 0.0), 0.0), ((-g, g), 0.0), ((-g, g), 4.0 * u())][(u() * 3.0) as usize];
                let pruned = surf.nearest_portable::<true>(&w, gain, prior, eps);
                let every = surf.nearest_portable::<false>(&w, gain, prior, eps);
                assert_eq!(format!("{pruned:?}"), format!("{every:?}"), "point ({i}, {j}), eps {eps}, scale {scale}");
                n += 1;
            }
        }
        assert!(n >= 2100, "{n} queries");
    }

    /// The two-damper class is the surface from [`BOTH_FLOOR`] on: at every speed of the
    /// shipped reference its knots from the floor on lie on it, those with a damper below
    /// the floor (a slight second failure beside a large one) do not.
    #[test]
    fn the_two_damper_class_starts_at_its_floor() {
        let r = shipped();
        let mut surf = Surface::default();
        for v in [22.2, 30.0, 38.9, 44.4] {
            let p = r.at(v).unwrap();
            surf.build(&p);
            let k0 = surf.both_floor();
            assert!(p.degree[k0] >= BOTH_FLOOR - 1e-9 && p.degree[k0 - 1] < BOTH_FLOOR, "{:?}", p.degree);
            for i in 1..p.n {
                for j in 1..p.n {
                    let [_, _, db] = surf.distances(&surf.fine[REFINE * i][REFINE * j], (0.0, 0.0), 0.0, 0.0);
                    if i >= k0 && j >= k0 {
                        assert!(db < 1e-18, "v {v} ({i}, {j}): {db}");
                    } else {
                        assert!(db > 1.0, "v {v} ({i}, {j}) is below the floor, yet {db} from it");
                    }
                }
            }
        }
    }

    /// Windows of the shipped reference's own failure signatures, each with the scatter
    /// of a healthy window (unit normal noise in whitened coordinates, 400 per case and
    /// speed), and the class the scores choose: a single failure of 50-90 % is named
    /// "both" in no more than 1 % of them, a pair of 50 % or more in 95 % or more; and one
    /// of 50-90 % beside a slight one (15 %, below the floor) is named after the large one
    /// in 99 % or more (the surface that reached down to 15 % named 27 % of them "both").
    #[test]
    fn noisy_windows_of_the_signatures_are_named_by_their_class() {
        let r = shipped();
        let mut surf = Surface::default();
        let mut rng = XorShift::new(0x3c6e_f372_fe94_f82b);
        let mut normal = || {
            let (u1, u2) = (rng.uniform().max(1e-300), rng.uniform());
            (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        };
        // [single, pair, slight second] × [windows, named both, named the larger axle].
        let mut n = [[0u32; 3]; 3];
        for v in [22.2, 27.8, 33.3, 38.9, 44.4] {
            let p = r.at(v).unwrap();
            surf.build(&p);
            // The fine point of degree d (0.5, 0.7, 0.9 lie between the knots).
            let k = |d: f64| (0..surf.m).find(|&f| (surf.degree_at(f as f64) - d).abs() < 1e-9).unwrap();
            let large = [0.5, 0.7, 0.9];
            let mut cases: Vec<(f64, f64)> = large.iter().flat_map(|&d| [(d, 0.0), (0.0, d)]).collect();
            cases.extend([(0.5, 0.5), (0.7, 0.7), (0.9, 0.9), (0.5, 0.9), (0.9, 0.5)]);
            cases.extend(large.iter().flat_map(|&d| [(d, 0.15), (0.15, d)]));
            for (d1, d2) in cases {
                let class = if d1 == 0.0 || d2 == 0.0 {
                    0
                } else if d1.min(d2) >= 0.5 {
                    1
                } else {
                    2
                };
                let larger = if d1 > d2 { 0 } else { 1 };
                let s = surf.fine[k(d1)][k(d2)];
                for _ in 0..400 {
                    let mut w = s;
                    for x in w.iter_mut() {
                        *x += normal();
                    }
                    // The features of that whitened deviation.
                    let mut x = p.mean;
                    for a in 0..N_FEATURES {
                        for b in 0..=a {
                            x[a] += p.chol[a][b] * w[b];
                        }
                    }
                    let z = naming(scores_with(&p, &surf, &x));
                    let best = (0..3).fold(0, |b, c| if z[c] > z[b] { c } else { b });
                    n[class][0] += 1;
                    n[class][1] += (best == 2) as u32;
                    n[class][2] += (best == larger) as u32;
                }
            }
        }
        println!(
            "named both: single failures {}/{}, pairs {}/{}; slight second: named the larger {}/{}",
            n[0][1], n[0][0], n[1][1], n[1][0], n[2][2], n[2][0]
        );
        let share = |k: u32, of: u32| k as f64 / of as f64;
        assert!(share(n[0][1], n[0][0]) <= 0.01, "{:?}: single failures named both", n[0]);
        assert!(share(n[1][1], n[1][0]) >= 0.95, "{:?}: pairs named both", n[1]);
        assert!(share(n[2][2], n[2][0]) >= 0.99, "{:?}: a slight second failure not named after the larger", n[2]);
    }

    #[test]
    fn the_nearest_point_of_the_surface_gives_the_degrees_of_its_knots() {
        let r = shipped();
        let mut surf = Surface::default();
        for v in [22.2, 30.0, 38.9, 44.4] {
            let p = r.at(v).unwrap();
            surf.build(&p);
            let n = p.n;
            assert!(n >= 3);
            for eps in [0.0, 0.02, -0.03] {
                let at = |i: usize, j: usize| {
                    let mut x = surf.fine[i][j];
                    for k in 0..N_FEATURES {
                        x[k] += eps * surf.slope[i][j][k];
                    }
                    x
                };
                for i in 0..n {
                    for j in 0..n {
                        let w = at(REFINE * i, REFINE * j);
                        let both = surf.nearest(&w, (0.0, 0.0), 0.0, eps).unwrap();
                        let near = both.any;
                        let want = [p.degree[i], p.degree[j]];
                        // On a curve the single-damper fit is the same point; inside the
                        // both region it is farther.
                        if i == 0 || j == 0 {
                            assert!(both.single.d2 < 1e-18 && both.single.degree == near.degree, "{both:?}");
                        } else {
                            assert!(both.single.d2 > 0.0, "{both:?}");
                        }
                        assert!(near.d2 < 1e-18, "v {v} ({i}, {j}): d2 {}", near.d2);
                        for a in 0..2 {
                            assert!(
                                (near.degree[a] - want[a]).abs() < 1e-9,
                                "v {v} eps {eps} ({i}, {j}): {near:?} want {want:?}"
                            );
                        }
                        let [[a11, a12], [_, a22]] = near.info;
                        assert!(a11 > 0.0 && a22 > 0.0 && a11 * a22 > a12 * a12, "v {v} ({i}, {j}): {:?}", near.info);
                    }
                }
                // Halfway along a fine edge of the axle-1 curve: the degree halfway.
                let (a, b) = (at(REFINE + 1, 0), at(REFINE + 2, 0));
                let mut mid = a;
                for k in 0..N_FEATURES {
                    mid[k] = 0.5 * (a[k] + b[k]);
                }
                let near = surf.nearest(&mid, (0.0, 0.0), 0.0, eps).unwrap().single;
                let step = (p.degree[2] - p.degree[1]) / REFINE as f64;
                let want = p.degree[1] + 1.5 * step;
                assert!((near.degree[0] - want).abs() < 1e-9 && near.degree[1].abs() < 1e-9, "{near:?} want {want}");
                // A small move off the surface (0.05 σ per feature) moves the degrees by
                // far less than a grid step.
                let mut w = at(2 * REFINE, 3 * REFINE);
                for (k, x) in w.iter_mut().enumerate() {
                    *x += if k % 2 == 0 { 0.05 } else { -0.05 };
                }
                let near = surf.nearest(&w, (0.0, 0.0), 0.0, eps).unwrap().any;
                assert!(
                    (near.degree[0] - p.degree[2]).abs() < 0.03 && (near.degree[1] - p.degree[3]).abs() < 0.03,
                    "{near:?}"
                );
            }
        }
        // A reference without signatures has no nearest point.
        assert!(Surface::default().nearest(&[0.0; N_FEATURES], (0.0, 0.0), 0.0, 0.0).is_none());
    }

    /// The class sums: a memory of `alarm_windows` windows up to the alarm (the sums of
    /// the windows that raised it), then one window longer per window in the failure
    /// area, up to `memory`; a window outside it clears them. The two-damper class is
    /// summed at the naming's margin, and its score alone raises the alarm.
    #[test]
    fn the_class_sums_remember_more_windows_as_the_alarm_run_goes_on() {
        let (threshold, n, memory) = (6.0, 4, 6);
        let mut a = Alarm::default();
        let mut want = [0.0; 3];
        for k in 1..=10u32 {
            let z = [10.0 + k as f64, 9.0, 1.0 + 2.0 * k as f64];
            let v = a.update(z, 0.9, threshold, n, memory, 0.85);
            let keep = 1.0 - 1.0 / k.clamp(n, memory) as f64;
            for (w, x) in want.iter_mut().zip(naming(z)) {
                *w = *w * keep + x;
            }
            assert_eq!(a.run, k);
            assert_eq!(a.sums.map(f64::to_bits), want.map(f64::to_bits), "window {k}");
            assert_eq!(v.fault, k >= n);
            let best = if want[2] > want[0] { 3 } else { 1 };
            assert_eq!(v.suspect_axle, if k >= n { best } else { 0 }, "window {k}: {want:?}");
        }
        // Up to the alarm and with memory = alarm_windows: the memory of alarm_windows.
        let (mut b, mut c) = (Alarm::default(), Alarm::default());
        for k in 1..=8 {
            let z = [7.0 + k as f64, 8.0, 0.0];
            b.update(z, 0.9, threshold, n, n, 0.85);
            c.update(z, 0.9, threshold, n, 16, 0.85);
            if k <= n {
                assert_eq!(b, c);
            }
        }
        assert_ne!(b.sums, c.sums);
        let v = a.update([1.0, 2.0, 3.0], 0.9, threshold, n, memory, 0.85);
        assert_eq!((a.run, a.sums, v.fault, v.suspect_axle), (0, [0.0; 3], false, 0));
        // The two-damper score over the threshold raises the alarm, at the naming's margin
        // it loses to axle 2: 6.5² − (4² − 2.5²) = 32.5, 5.7 < 6.
        let mut d = Alarm::default();
        let v = (0..n).map(|_| d.update([0.0, 6.0, 6.5], 0.9, threshold, n, memory, 0.85)).last().unwrap();
        assert_eq!((v.fault, v.suspect_axle), (true, 2));
        assert!((naming([0.0, 6.0, 6.5])[2] - 32.5f64.sqrt()).abs() < 1e-12);
    }

    /// [`fit`] takes the AVX path where the CPU has it; its bits are the portable path's.
    #[test]
    fn the_avx_fit_gives_the_bits_of_the_portable_one() {
        let r = shipped();
        let p = r.at(30.0).unwrap();
        let mut surf = Surface::default();
        surf.build(&p);
        let mut cands = vec![];
        for (k, e) in [-0.04, -0.02, 0.0, 0.01, 0.03].into_iter().enumerate() {
            let mut x = p.mean;
            x[0] -= 0.02 * k as f64;
            x[3] += 0.01 * (k as f64 - 2.0);
            cands.push(Candidate { eps: e, x, mean: p.mean });
        }
        let tol = Tolerance { gain: (-0.05, 0.08), gain_prior: 2.0, speed_prior: 10.0 };
        let a = fit(&p, &surf, &cands, &tol);
        let b = fit_portable(&p, &surf, &cands, &tol);
        assert_eq!(a.d2.map(f64::to_bits), b.d2.map(f64::to_bits));
        assert_eq!(a.eps, b.eps);
        assert!(a.d2.iter().all(|d| d.is_finite()));
    }
}
