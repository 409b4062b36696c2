//! Vertical track irregularities (paper eq. 1–6; docs/model.md, "Track irregularities").
//!
//! η(x) = K_η f(x) Σ_{k=0}^{N−1} U_k cos(Ω_k x + φ_k), x ≥ 0 (η = 0 before the track
//! starts), with the ORE B176 spectrum Φ(Ω), N components whose wavelengths lie in
//! [λ_min, λ_max], phases φ_k uniform in [0, 2π), and K_η chosen so that
//! max_{0≤x≤L} |η(x)| = η_adm.
//!
//! **Determinism.** φ_k = 2π · (w_k >> 11) · 2⁻⁵³, where w_k is the k-th `u64` of the
//! ChaCha8 keystream whose 32-byte key is the seed as little-endian `i64` followed by
//! zeros; cos and sin come from `libm` (a pure-Rust port of musl's), so a seed gives
//! bit-identical tracks on every platform and in every master.
//!
//! **Evaluation.** The sum is evaluated exactly on a grid of spacing
//! Δx = λ_min/32 (value and slope, by phasor recurrence re-synchronised with exact
//! cos/sin every 256 points; four points at a time, each with its own sums, and
//! with AVX or SSE2 four or two 256-point segments side by side, one per SIMD lane:
//! all the same arithmetic, bit for bit, as one point at a time), and read between grid points by
//! cubic Hermite interpolation: the interpolation error is below 3·10⁻⁷ of the
//! amplitude of the shortest wavelength, which itself is a small part of η. The
//! readers give the slope dη/dx of the same interpolant (the FMU's hold input). The
//! maximum for K_η is refined around the largest grid peaks by Newton's method on the
//! exact sum (golden-section search where Newton does not settle).
//!
//! **Beyond the synthesised length L** the same harmonic sum continues (it is defined
//! for every x): the grid is extended in chunks of 1024 points as the bogie reaches
//! them, with the same K_η. Statistics stay those of the track; isolated peaks beyond
//! L may exceed η_adm. Before x = 0 the track is flat.

use crate::lanes::Lanes;
use crate::sincos::LaneOut;
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use std::sync::Arc;

/// ORE B176 constants (paper eq. 2), rad/m.
pub const OMEGA_C: f64 = 0.8246;
pub const OMEGA_R: f64 = 0.0206;
/// QN2 track, V_max 140 km/h: standard deviation of the vertical alignment, m (paper §2.3).
pub const SIGMA_QN2: f64 = 1.7e-3;
/// Wavelength band over which σ_η is defined (paper eq. 3–4), m.
pub const SIGMA_BAND: (f64, f64) = (3.0, 25.0);

/// Grid points per shortest wavelength.
const POINTS_PER_LAMBDA_MIN: f64 = 32.0;
/// Points between exact re-synchronisations of the phasor recurrence.
const RESYNC: usize = 256;
/// Grid points per block of the synthesis (see `Components::fill`); divides RESYNC.
const BLOCK: usize = 4;
const _: () = assert!(RESYNC % BLOCK == 0);
/// Segments of RESYNC points synthesised side by side (AVX lanes; see `Components::fill`).
const LANES: usize = 4;
/// Grid intervals per extension chunk beyond L.
pub const CHUNK: usize = 1024;
/// Most phasor updates (components × grid points) a track synthesis may take: about
/// 2 s on a 2026 x86-64 core (the paper's track takes 6.4e6).
pub const MAX_SYNTHESIS_WORK: f64 = 1e9;

/// The parameters that define a track.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackSpec {
    pub seed: i32,
    pub components: usize,
    /// m
    pub lambda_min: f64,
    /// m
    pub lambda_max: f64,
    /// Synthesised length L, m.
    pub length: f64,
    /// Fade-in length L_0, m.
    pub fade_length: f64,
    /// Admissible isolated defect η_adm, m.
    pub eta_adm: f64,
}

impl TrackSpec {
    /// The paper's QN2 track: 300 components, 3–120 m, 2000 m, η_adm = 10 mm.
    pub fn paper(seed: i32) -> Self {
        use crate::variables::start;
        TrackSpec {
            seed,
            components: start::TRACK_COMPONENTS as usize,
            lambda_min: start::TRACK_LAMBDA_MIN,
            lambda_max: start::TRACK_LAMBDA_MAX,
            length: start::TRACK_LENGTH,
            fade_length: start::TRACK_FADE_LENGTH,
            eta_adm: start::TRACK_ETA_ADM,
        }
    }

    pub fn validate(&self) -> Vec<String> {
        let mut p = Vec::new();
        if self.components < 1 {
            p.push(format!("track.components = {} must be at least 1", self.components));
        }
        if !(self.lambda_min > 0.0) {
            p.push(format!("track.lambda_min = {} m must be positive", self.lambda_min));
        }
        if !(self.lambda_max > self.lambda_min) {
            p.push(format!(
                "track.lambda_max = {} m must exceed track.lambda_min = {} m",
                self.lambda_max, self.lambda_min
            ));
        }
        if !(self.length > 0.0) {
            p.push(format!("track.length = {} m must be positive", self.length));
        }
        if self.lambda_min > 0.0 && self.length / (self.lambda_min / POINTS_PER_LAMBDA_MIN) > 5.0e7 {
            p.push(format!(
                "track.length / track.lambda_min = {:.0} is too large (grid over 50 million points)",
                self.length / self.lambda_min
            ));
        }
        // The synthesis costs components × grid points phasor updates (6.4e6 for the
        // paper's track): cap it so that initialisation cannot stall the host for
        // minutes (20000 components over 100 km would be 2e10, about a minute here).
        if self.lambda_min > 0.0 && self.length > 0.0 {
            let work = self.components as f64 * (self.length / (self.lambda_min / POINTS_PER_LAMBDA_MIN));
            if work > MAX_SYNTHESIS_WORK {
                p.push(format!(
                    "track.components × grid points = {} × {:.0} = {work:.2e} exceeds {MAX_SYNTHESIS_WORK:.0e} (fewer components, a shorter track.length or a longer track.lambda_min)",
                    self.components,
                    self.length / (self.lambda_min / POINTS_PER_LAMBDA_MIN)
                ));
            }
        }
        if !(self.fade_length >= 0.0) {
            p.push(format!("track.fade_length = {} m must not be negative", self.fade_length));
        }
        if !(self.eta_adm >= 0.0) {
            p.push(format!("track.eta_adm = {} m must not be negative", self.eta_adm));
        }
        p
    }
}

/// The ORE B176 power spectral density Φ(Ω) = A Ω_c² / ((Ω² + Ω_r²)(Ω² + Ω_c²)), m³/rad.
pub fn ore_b176(a: f64, omega: f64) -> f64 {
    a * OMEGA_C * OMEGA_C / ((omega * omega + OMEGA_R * OMEGA_R) * (omega * omega + OMEGA_C * OMEGA_C))
}

/// ∫ dΩ / ((Ω² + Ω_r²)(Ω² + Ω_c²)) from Ω_a to Ω_b (closed form; paper eq. 4).
pub fn ore_integral(omega_a: f64, omega_b: f64) -> f64 {
    let (r, c) = (OMEGA_R, OMEGA_C);
    let prim = |w: f64| (libm::atan(w / r) / r - libm::atan(w / c) / c) / (c * c - r * r);
    prim(omega_b) - prim(omega_a)
}

/// The constant A for a standard deviation σ over 3–25 m (paper eq. 3), m.
pub fn psd_constant(sigma: f64) -> f64 {
    let (l1, l2) = SIGMA_BAND;
    let i0 = ore_integral(2.0 * PI / l2, 2.0 * PI / l1);
    2.0 * PI * sigma * sigma / (OMEGA_C * OMEGA_C * i0)
}

/// The fade-in f(x) = 6ξ⁵ − 15ξ⁴ + 10ξ³, ξ = x/L_0 (paper eq. 6), and its slope df/dx.
pub fn fade(x: f64, l0: f64) -> (f64, f64) {
    if x >= l0 {
        (1.0, 0.0)
    } else if x <= 0.0 {
        (0.0, 0.0)
    } else {
        let s = x / l0;
        let f = s * s * s * (10.0 + s * (-15.0 + 6.0 * s));
        let df = 30.0 * s * s * (1.0 - s) * (1.0 - s) / l0;
        (f, df)
    }
}

/// The harmonic components, after scaling: η(x) = f(x) Σ amp_k cos(Ω_k x + φ_k).
#[derive(Debug, Clone)]
pub struct Components {
    /// Ω_k, rad/m (log-spaced band centres).
    pub omega: Vec<f64>,
    /// ΔΩ_k, rad/m (band widths, summing to Ω_max − Ω_min).
    pub d_omega: Vec<f64>,
    /// U_k = sqrt(2 Φ(Ω_k) ΔΩ_k) before scaling, m.
    pub u: Vec<f64>,
    /// φ_k, rad.
    pub phase: Vec<f64>,
}

impl Components {
    /// Ω_k at the geometric centres of N log-spaced bands between 2π/λ_max and 2π/λ_min.
    pub fn new(spec: &TrackSpec) -> Self {
        let n = spec.components;
        let (w0, w1) = (2.0 * PI / spec.lambda_max, 2.0 * PI / spec.lambda_min);
        let edge = |i: usize| w0 * libm::pow(w1 / w0, i as f64 / n as f64);
        let a = psd_constant(SIGMA_QN2);
        let mut key = [0u8; 32];
        key[..8].copy_from_slice(&(spec.seed as i64).to_le_bytes());
        let mut rng = ChaCha8Rng::from_seed(key);
        let mut c = Components {
            omega: Vec::with_capacity(n),
            d_omega: Vec::with_capacity(n),
            u: Vec::with_capacity(n),
            phase: Vec::with_capacity(n),
        };
        for k in 0..n {
            let (lo, hi) = (edge(k), edge(k + 1));
            let w = libm::sqrt(lo * hi);
            c.omega.push(w);
            c.d_omega.push(hi - lo);
            c.u.push(libm::sqrt(2.0 * ore_b176(a, w) * (hi - lo)));
            c.phase.push(2.0 * PI * ((rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)));
        }
        c
    }

    /// Σ U_k cos(Ω_k x + φ_k) and its slope, evaluated directly (unscaled, no fade).
    pub fn raw(&self, x: f64) -> (f64, f64) {
        let (mut v, mut d) = (0.0, 0.0);
        for k in 0..self.omega.len() {
            let arg = self.omega[k] * x + self.phase[k];
            v += self.u[k] * libm::cos(arg);
            d -= self.u[k] * self.omega[k] * libm::sin(arg);
        }
        (v, d)
    }

    /// The per-track constants of the phasor recurrence on a grid of spacing `dx`.
    fn stepper(&self, dx: f64) -> Stepper {
        let n = self.omega.len();
        let uw: Vec<f64> = (0..n).map(|k| self.u[k] * self.omega[k]).collect();
        let rot_re = (0..n).map(|k| libm::cos(self.omega[k] * dx)).collect();
        let rot_im = (0..n).map(|k| libm::sin(self.omega[k] * dx)).collect();
        Stepper { dx, uw, rot_re, rot_im }
    }

    /// Fills `out[i] = (Σ, dΣ/dx)` at x = x_start + i·dx by phasor recurrence, with
    /// the constants of `st` (made for this dx) and the caller's scratch phasors, so
    /// nothing is allocated.
    ///
    /// The points fall into re-synchronisation segments of [`RESYNC`] points, each
    /// starting from exact phasors e^{i(Ω_k x_s + φ_k)} (x_s = x_start + i_s·dx, the
    /// segment's first point) and independent of the others. Segments are computed
    /// [`LANES`] at a time with AVX (one segment per SIMD lane; detected at run time),
    /// else 2 at a time with SSE2 (x86-64), else one at a time; within a segment,
    /// [`BLOCK`] points at a time: for each component, its phasor is rotated through
    /// the block's points while each point keeps its own running sums.
    ///
    /// Every point still sums its components in the order k = 0 … N−1 and every
    /// phasor takes the same rotations from the same re-synchronisation as one point
    /// at a time would: the same IEEE operations (separate multiplies and adds, no
    /// fused multiply-add) in the same order, so the same bits on every path and
    /// every platform. Only independent work (points, segments) runs side by side.
    fn fill(&self, st: &Stepper, scratch: &mut Phasors, x_start: f64, out: &mut [[f64; 2]]) {
        self.fill_lanes(st, scratch, x_start, out, LANES);
    }

    /// [`Components::fill`] with at most `max_lanes` segments side by side (1: the
    /// portable path; 2: SSE2; 4: AVX where available), for the tests that compare
    /// the paths.
    fn fill_lanes(&self, st: &Stepper, scratch: &mut Phasors, x_start: f64, out: &mut [[f64; 2]], max_lanes: usize) {
        let segments = out.len().div_ceil(RESYNC);
        let mut seg = 0;
        #[cfg(target_arch = "x86_64")]
        if max_lanes >= 2 {
            if max_lanes >= LANES && std::is_x86_feature_detected!("avx") {
                // Three segments or more: a 4-lane pass (a missing 4th segment is a
                // dummy lane whose results are dropped).
                while segments.saturating_sub(seg) >= 3 {
                    // SAFETY: AVX is available (checked just above).
                    unsafe { simd::fill_avx(self, st, scratch, x_start, seg, out) };
                    seg += LANES;
                }
            }
            while segments.saturating_sub(seg) >= 2 {
                // SAFETY: SSE2 is part of the x86-64 baseline.
                unsafe { simd::fill_sse2(self, st, scratch, x_start, seg, out) };
                seg += 2;
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = max_lanes;
        while seg < segments {
            // SAFETY: f64 lanes need no instruction set.
            unsafe { fill_segments::<f64>(self, st, scratch, x_start, seg, out) };
            seg += 1;
        }
    }

    /// Exact phasors for the `nl` segments from `seg` on, lane-interleaved
    /// (`re[k·nl + l]` for segment seg + l); lanes past the end of `out` get zeros.
    #[inline(always)]
    fn resync_lanes(&self, dx: f64, scratch: &mut Phasors, x_start: f64, seg: usize, len: usize, nl: usize) {
        let n = self.omega.len();
        let (re, im) = (&mut scratch.re[..n * nl], &mut scratch.im[..n * nl]);
        for l in 0..nl {
            let i0 = (seg + l) * RESYNC;
            if i0 >= len {
                for k in 0..n {
                    re[k * nl + l] = 0.0;
                    im[k * nl + l] = 0.0;
                }
                continue;
            }
            let x = x_start + i0 as f64 * dx;
            let out = &mut LaneOut { re: &mut *re, im: &mut *im, stride: nl, lane: l };
            #[cfg(target_arch = "x86_64")]
            if std::is_x86_feature_detected!("avx") {
                // SAFETY: AVX is available (checked just above).
                unsafe { crate::sincos::phasors_avx(&self.omega, &self.phase, x, out) };
                continue;
            }
            crate::sincos::phasors(&self.omega, &self.phase, x, out, 0..n);
        }
    }
}

/// The lane kernel of [`Components::fill`]: `L::N` segments from `seg` on, one per lane,
/// [`BLOCK`] points per pass over the components (for each component, its phasor
/// rotated through the block's points while each point keeps its own running sums).
/// Points past a segment's end, or the end of `out`, are computed and dropped; a lane
/// past the end of `out` is a dummy. Each lane does the operations of one segment at a
/// time with `f64` lanes, the reference.
///
/// # Safety
/// The CPU supports `L`'s instruction set (the caller is compiled for it).
#[inline(always)]
unsafe fn fill_segments<L: Lanes>(
    c: &Components,
    st: &Stepper,
    scratch: &mut Phasors,
    x_start: f64,
    seg: usize,
    out: &mut [[f64; 2]],
) {
    let nl = L::N;
    let n = c.omega.len();
    let len = out.len();
    c.resync_lanes(st.dx, scratch, x_start, seg, len, nl);
    let (re, im) = (&mut scratch.re[..n * nl], &mut scratch.im[..n * nl]);
    let (u, uw, rot_re, rot_im) = (&c.u[..n], &st.uw[..n], &st.rot_re[..n], &st.rot_im[..n]);
    let i0 = seg * RESYNC;
    // Points of the first (the longest) lane.
    let m = (len - i0).min(RESYNC);
    let mut b = 0;
    while b < m {
        // SAFETY: the instruction set is the caller's contract; the loads and stores are
        // of nl f64 at k·nl ≤ (n − 1)·nl in re and im (n·nl long), and of at most
        // LANES f64 into the [f64; LANES] rows.
        unsafe {
            let mut v = [L::splat(0.0); BLOCK];
            let mut d = [L::splat(0.0); BLOCK];
            for k in 0..n {
                let (mut r, mut s) = (L::load(re.as_ptr().add(k * nl)), L::load(im.as_ptr().add(k * nl)));
                let (uk, wk, cr, ci) = (L::splat(u[k]), L::splat(uw[k]), L::splat(rot_re[k]), L::splat(rot_im[k]));
                for p in 0..BLOCK {
                    v[p] = v[p].add(uk.mul(r));
                    d[p] = d[p].sub(wk.mul(s));
                    let r2 = r.mul(cr).sub(s.mul(ci));
                    s = r.mul(ci).add(s.mul(cr));
                    r = r2;
                }
                r.store(re.as_mut_ptr().add(k * nl));
                s.store(im.as_mut_ptr().add(k * nl));
            }
            let (mut vl, mut dl) = ([[0.0f64; LANES]; BLOCK], [[0.0f64; LANES]; BLOCK]);
            for p in 0..BLOCK {
                v[p].store(vl[p].as_mut_ptr());
                d[p].store(dl[p].as_mut_ptr());
            }
            for l in 0..nl {
                let base = i0 + l * RESYNC + b;
                for p in 0..BLOCK {
                    if b + p < RESYNC && base + p < len {
                        out[base + p] = [vl[p][l], dl[p][l]];
                    }
                }
            }
        }
        b += BLOCK;
    }
}

/// The kernel instantiated for the x86-64 instruction sets, where its intrinsics inline.
#[cfg(target_arch = "x86_64")]
mod simd {
    use super::{fill_segments, Components, Phasors, Stepper};
    use crate::lanes::{Avx, Sse2};

    /// Four segments from `seg` on, one per AVX lane.
    ///
    /// # Safety
    /// The CPU must support AVX.
    #[target_feature(enable = "avx")]
    pub(super) unsafe fn fill_avx(
        c: &Components,
        st: &Stepper,
        p: &mut Phasors,
        x: f64,
        seg: usize,
        out: &mut [[f64; 2]],
    ) {
        // SAFETY: AVX (this function's feature).
        unsafe { fill_segments::<Avx>(c, st, p, x, seg, out) }
    }

    /// Two segments from `seg` on, one per SSE2 lane (SSE2 is part of x86-64).
    #[target_feature(enable = "sse2")]
    pub(super) fn fill_sse2(c: &Components, st: &Stepper, p: &mut Phasors, x: f64, seg: usize, out: &mut [[f64; 2]]) {
        // SAFETY: SSE2 (this function's feature).
        unsafe { fill_segments::<Sse2>(c, st, p, x, seg, out) }
    }
}

/// The constants of the phasor recurrence: U_k Ω_k and the rotation e^{iΩ_k Δx}.
/// Computed once per track (they depend on the components and Δx only).
#[derive(Debug, Clone)]
struct Stepper {
    dx: f64,
    uw: Vec<f64>,
    rot_re: Vec<f64>,
    rot_im: Vec<f64>,
}

/// The running phasors e^{i(Ω_k x + φ_k)} of one evaluation: scratch, one per reader,
/// allocated with the reader so that reading beyond L allocates nothing. Room for
/// [`LANES`] segments side by side (lane-interleaved in the SIMD kernels).
#[derive(Debug, Clone)]
struct Phasors {
    re: Vec<f64>,
    im: Vec<f64>,
}

impl Phasors {
    fn new(n: usize) -> Self {
        Phasors { re: vec![0.0; n * LANES], im: vec![0.0; n * LANES] }
    }
}

/// A synthesised track: immutable, shared between FMU states.
#[derive(Debug)]
pub struct Track {
    pub spec: TrackSpec,
    pub components: Components,
    /// K_η (paper eq. 5).
    pub k_eta: f64,
    /// Grid spacing Δx, m.
    pub dx: f64,
    /// 1/Δx, 1/m.
    pub(crate) inv_dx: f64,
    /// (η, dη/dx) at x_j = j Δx, j = 0 … n_base; covers [0, L].
    base: Vec<[f64; 2]>,
    /// Recurrence constants for the chunks beyond L.
    stepper: Stepper,
}

impl Track {
    pub fn new(spec: TrackSpec) -> Result<Self, crate::Error> {
        let problems = spec.validate();
        if !problems.is_empty() {
            return Err(crate::Error::Params(problems));
        }
        let components = Components::new(&spec);
        let dx = spec.lambda_min / POINTS_PER_LAMBDA_MIN;
        let n_base = (spec.length / dx).ceil() as usize;
        let mut base = vec![[0.0; 2]; n_base + 1];
        let stepper = components.stepper(dx);
        components.fill(&stepper, &mut Phasors::new(spec.components), 0.0, &mut base);
        // Apply the fade, then find max |f Σ| over [0, L]: on the grid, refined around
        // the largest grid peaks with the exact sum (the true maximum lies between
        // grid points).
        let l0 = spec.fade_length;
        for (j, g) in base.iter_mut().enumerate() {
            let (f, df) = fade(j as f64 * dx, l0);
            *g = [f * g[0], f * g[1] + df * g[0]];
        }
        let faded = |x: f64| fade(x, l0).0 * components.raw(x).0;
        let mut peaks: Vec<(f64, usize)> = (0..base.len())
            .filter(|&j| {
                base[j][0].abs() >= base.get(j.wrapping_sub(1)).map_or(0.0, |g| g[0].abs())
                    && base[j][0].abs() >= base.get(j + 1).map_or(0.0, |g| g[0].abs())
            })
            .map(|j| (base[j][0].abs(), j))
            .collect();
        peaks.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut max = 0.0f64;
        for &(_, j) in peaks.iter().take(8) {
            let lo = ((j as f64 - 1.0) * dx).max(0.0);
            let hi = ((j as f64 + 1.0) * dx).min(spec.length);
            // Newton on the derivative from the grid peak (a few exact sums); the
            // golden-section search (~64 exact sums) where Newton does not settle
            // inside the bracket on a maximum.
            let peak = newton_max(&components, l0, lo, hi, j as f64 * dx)
                .map(|x| faded(x).abs())
                .unwrap_or_else(|| golden_max(|x| faded(x).abs(), lo, hi));
            max = max.max(peak);
        }
        let k_eta = if max > 0.0 { spec.eta_adm / max } else { 0.0 };
        for g in base.iter_mut() {
            g[0] *= k_eta;
            g[1] *= k_eta;
        }
        Ok(Track { spec, components, k_eta, dx, inv_dx: 1.0 / dx, base, stepper })
    }

    /// Number of grid intervals precomputed over [0, L].
    pub fn base_intervals(&self) -> usize {
        self.base.len() - 1
    }

    /// η and its slope, computed directly from the sum (slow; for checks).
    pub fn exact(&self, x: f64) -> (f64, f64) {
        if x <= 0.0 {
            return (0.0, 0.0);
        }
        let (f, df) = fade(x, self.spec.fade_length);
        let (v, d) = self.components.raw(x);
        (self.k_eta * f * v, self.k_eta * (f * d + df * v))
    }

    /// The grid values (η, dη/dx) over [0, L].
    pub fn grid(&self) -> &[[f64; 2]] {
        &self.base
    }

    fn fill_chunk(&self, chunk: usize, scratch: &mut Phasors, out: &mut [[f64; 2]]) {
        let j0 = self.base_intervals() + chunk * CHUNK;
        self.components.fill(&self.stepper, scratch, j0 as f64 * self.dx, out);
        for (i, g) in out.iter_mut().enumerate() {
            let (f, df) = fade((j0 + i) as f64 * self.dx, self.spec.fade_length);
            *g = [self.k_eta * f * g[0], self.k_eta * (f * g[1] + df * g[0])];
        }
    }
}

/// The fade-in and its first two derivatives.
fn fade2(x: f64, l0: f64) -> (f64, f64, f64) {
    if x >= l0 {
        (1.0, 0.0, 0.0)
    } else if x <= 0.0 {
        (0.0, 0.0, 0.0)
    } else {
        let (f, df) = fade(x, l0);
        let s = x / l0;
        (f, df, 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (l0 * l0))
    }
}

/// Where |f Σ| (fade times the unscaled sum) has its maximum near `x0`, by Newton's
/// method on its derivative with exact first and second derivatives of the sum;
/// `None` if an iterate leaves [lo, hi], is not at a maximum of |f Σ| (f Σ and its
/// second derivative of opposite signs) or the iteration does not settle.
fn newton_max(c: &Components, l0: f64, lo: f64, hi: f64, x0: f64) -> Option<f64> {
    let g = |x: f64| {
        let (f, df, ddf) = fade2(x, l0);
        let (mut v, mut d, mut dd) = (0.0, 0.0, 0.0);
        for k in 0..c.omega.len() {
            let (sn, cs) = libm::sincos(c.omega[k] * x + c.phase[k]);
            let uw = c.u[k] * c.omega[k];
            v += c.u[k] * cs;
            d -= uw * sn;
            dd -= uw * c.omega[k] * cs;
        }
        (f * v, df * v + f * d, ddf * v + 2.0 * df * d + f * dd)
    };
    let mut x = x0;
    for _ in 0..16 {
        let (v, d1, d2) = g(x);
        if !(v * d2 < 0.0) {
            return None;
        }
        let next = x - d1 / d2;
        if !(next >= lo && next <= hi) {
            return None;
        }
        // Quadratic convergence: a step below 1e-9 m leaves an error far below the
        // rounding of x.
        let settled = (next - x).abs() <= 1e-9;
        x = next;
        if settled {
            return Some(x);
        }
    }
    None
}

/// Golden-section search for the maximum of a unimodal `f` on [a, b].
fn golden_max(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..60 {
        if fc > fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = f(d);
        }
    }
    f(a).max(f(b)).max(fc).max(fd)
}

/// Two consecutive grid rows (η, dη/dx) at points j and j + 1.
pub type Rows = [[f64; 2]; 2];

/// Reads a [`Track`] at any x ≥ 0, extending it beyond L in chunks as needed.
/// Two chunk slots: both axles (2 a_b apart) and a forward-moving bogie never need
/// more, and a jump back (restored FMU state) just recomputes.
///
/// **No allocation after construction**: the chunk slots and the phasor scratch are
/// allocated here, once; computing a chunk beyond L writes into them (real-time
/// masters may call `fmi2DoStep` with a heap that must not be touched).
#[derive(Clone, Debug)]
pub struct TrackReader {
    pub track: Arc<Track>,
    slots: [(usize, Vec<[f64; 2]>); 2],
    scratch: Phasors,
}

impl TrackReader {
    pub fn new(track: Arc<Track>) -> Self {
        let scratch = Phasors::new(track.spec.components);
        TrackReader {
            track,
            slots: [(usize::MAX, vec![[0.0; 2]; CHUNK + 1]), (usize::MAX, vec![[0.0; 2]; CHUNK + 1])],
            scratch,
        }
    }

    /// The grid rows (η, dη/dx) at points j and j + 1 if they are at hand, on the base
    /// grid or in a chunk slot already computed; `None` if that chunk must be computed
    /// first ([`TrackReader::rows`]). Nothing is computed here: the step's inlined fast path.
    #[inline(always)]
    pub fn cached_rows(&self, j: usize) -> Option<&Rows> {
        let nb = self.track.base_intervals();
        let rows = if j < nb {
            &self.track.base[j..j + 2]
        } else {
            let (c, i) = ((j - nb) / CHUNK, (j - nb) % CHUNK);
            let slot = &self.slots[c % 2];
            if slot.0 != c {
                return None;
            }
            &slot.1[i..i + 2]
        };
        rows.try_into().ok()
    }

    /// The rows at j1 and at j2 if both are on the base grid (the common case over
    /// [0, L]): one test.
    #[inline(always)]
    pub fn base_rows_pair(&self, j1: usize, j2: usize) -> Option<(&Rows, &Rows)> {
        let base = &self.track.base;
        if j1.max(j2) < self.track.base_intervals() {
            // SAFETY: j < base.len() − 1, so rows j and j + 1 are in `base`; `[[f64; 2]; 2]`
            // has the layout of two consecutive `[f64; 2]`.
            return Some(unsafe {
                (&*(base.as_ptr().add(j1) as *const Rows), &*(base.as_ptr().add(j2) as *const Rows))
            });
        }
        None
    }

    /// The grid rows at points j and j + 1, computing their chunk beyond L if needed.
    #[inline]
    pub fn rows(&mut self, j: usize) -> [[f64; 2]; 2] {
        if let Some(r) = self.cached_rows(j) {
            return *r;
        }
        let nb = self.track.base_intervals();
        let (c, i) = ((j - nb) / CHUNK, (j - nb) % CHUNK);
        let slot = &mut self.slots[c % 2];
        self.track.fill_chunk(c, &mut self.scratch, &mut slot.1);
        slot.0 = c;
        [slot.1[i], slot.1[i + 1]]
    }

    /// The grid cell of x > 0: (fraction t in it, its end values).
    #[inline]
    fn cell(&mut self, x: f64) -> (f64, [f64; 2], [f64; 2]) {
        let (j, t) = grid_position(x / self.track.dx);
        let [g0, g1] = self.rows(j);
        (t, g0, g1)
    }

    /// η(x), m.
    #[inline]
    pub fn eta(&mut self, x: f64) -> f64 {
        if !(x > 0.0) {
            return 0.0;
        }
        let (t, g0, g1) = self.cell(x);
        hermite(t, self.track.dx, g0, g1)
    }

    /// η(x), m, and the slope dη/dx of the same interpolant (the value is [`TrackReader::eta`]'s, bit for bit).
    #[inline]
    pub fn eta_and_slope(&mut self, x: f64) -> (f64, f64) {
        if !(x > 0.0) {
            return (0.0, 0.0);
        }
        let (t, g0, g1) = self.cell(x);
        hermite_and_slope(t, self.track.dx, self.track.inv_dx, g0, g1)
    }
}

/// The grid interval j = ⌊pos⌋ of pos = x/Δx > 0 and the fraction t = pos − j in it.
/// Below 2⁶³ ⌊pos⌋ is `pos as i64` (a truncation, without a call to `floor`: x86-64
/// has no rounding instruction before SSE4.1), the same value, so the same bits.
#[inline(always)]
pub(crate) fn grid_position(pos: f64) -> (usize, f64) {
    let j = if pos < 9.2e18 { pos as i64 as f64 } else { pos.floor() };
    (j as usize, pos - j)
}

/// Cubic Hermite interpolation on [x_j, x_j + Δx] at fraction t, from values and slopes.
/// (Shared with the inlined fast path of the FMU, so both give the same bits.)
#[inline(always)]
pub fn hermite(t: f64, dx: f64, g0: [f64; 2], g1: [f64; 2]) -> f64 {
    let t2 = t * t;
    let t3 = t2 * t;
    (2.0 * t3 - 3.0 * t2 + 1.0) * g0[0]
        + (t3 - 2.0 * t2 + t) * dx * g0[1]
        + (-2.0 * t3 + 3.0 * t2) * g1[0]
        + (t3 - t2) * dx * g1[1]
}

/// [`hermite`] (the same expression, the same bits) and its derivative d/dx (`inv_dx` = 1/Δx).
#[inline(always)]
pub(crate) fn hermite_and_slope(t: f64, dx: f64, inv_dx: f64, g0: [f64; 2], g1: [f64; 2]) -> (f64, f64) {
    let t2 = t * t;
    let t3 = t2 * t;
    let v = (2.0 * t3 - 3.0 * t2 + 1.0) * g0[0]
        + (t3 - 2.0 * t2 + t) * dx * g0[1]
        + (-2.0 * t3 + 3.0 * t2) * g1[0]
        + (t3 - t2) * dx * g1[1];
    let d = (6.0 * (t2 - t)) * ((g0[0] - g1[0]) * inv_dx)
        + (3.0 * t2 - 4.0 * t + 1.0) * g0[1]
        + (3.0 * t2 - 2.0 * t) * g1[1];
    (v, d)
}

/// The synthesis as first written, one grid point at a time: the reference that the
/// blocked and SIMD fill of [`Components`] must reproduce bit for bit (this crate's
/// tests and the hostile suite's chunk test compare against it). Slow; not used by
/// the model.
pub mod reference {
    use super::{Components, RESYNC};

    /// `out[i] = (Σ_k U_k cos(Ω_k x_i + φ_k), −Σ_k U_k Ω_k sin(Ω_k x_i + φ_k))` at
    /// x_i = x_start + i·dx (unscaled, no fade), by the phasor recurrence re-synchronised
    /// with exact cos/sin every [`RESYNC`] points, summing k = 0 … N−1 for each point.
    pub fn fill(c: &Components, dx: f64, x_start: f64, out: &mut [[f64; 2]]) {
        let n = c.omega.len();
        let uw: Vec<f64> = (0..n).map(|k| c.u[k] * c.omega[k]).collect();
        let rot_re: Vec<f64> = (0..n).map(|k| libm::cos(c.omega[k] * dx)).collect();
        let rot_im: Vec<f64> = (0..n).map(|k| libm::sin(c.omega[k] * dx)).collect();
        let (mut re, mut im) = (vec![0.0; n], vec![0.0; n]);
        for (i, o) in out.iter_mut().enumerate() {
            if i % RESYNC == 0 {
                let x = x_start + i as f64 * dx;
                for k in 0..n {
                    let arg = c.omega[k] * x + c.phase[k];
                    re[k] = libm::cos(arg);
                    im[k] = libm::sin(arg);
                }
            }
            let (mut v, mut d) = (0.0, 0.0);
            for k in 0..n {
                v += c.u[k] * re[k];
                d -= uw[k] * im[k];
                let r = re[k] * rot_re[k] - im[k] * rot_im[k];
                im[k] = re[k] * rot_im[k] + im[k] * rot_re[k];
                re[k] = r;
            }
            *o = [v, d];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocked_fill_is_the_point_at_a_time_fill_bit_for_bit() {
        #[cfg(target_arch = "x86_64")]
        println!("AVX: {}", std::is_x86_feature_detected!("avx"));
        for (spec, dx) in [
            (TrackSpec::paper(3), 3.0 / 32.0),
            (TrackSpec { components: 37, ..TrackSpec::paper(-9) }, 0.31),
            (TrackSpec { components: 1, ..TrackSpec::paper(5) }, 0.02),
        ] {
            let c = Components::new(&spec);
            let st = c.stepper(dx);
            // One scratch for all the calls (as a reader's), fresh ones for the reference.
            let mut scratch = Phasors::new(spec.components);
            // Lengths around the block, re-synchronisation, lane-group sizes (1–5
            // segments and beyond, full and partial), a chunk (1025 points) and the
            // paper's grid; starts at 0, at a fraction and where the chunks start.
            for len in [
                1, 3, 4, 5, 255, 256, 257, 258, 511, 512, 513, 515, 767, 768, 769, 1023, 1024, 1025, 1026, 1279, 1280,
                1281, 1537, 2049, 2303, 21335,
            ] {
                for x_start in [0.0, 12.5, 21334.0 * dx, 1e5 + 1.0 / 3.0] {
                    let mut b = vec![[0.0; 2]; len];
                    reference::fill(&c, dx, x_start, &mut b);
                    for lanes in [1, 2, 4] {
                        let mut a = vec![[f64::NAN; 2]; len];
                        c.fill_lanes(&st, &mut scratch, x_start, &mut a, lanes);
                        assert!(
                            a.iter()
                                .zip(&b)
                                .all(|(x, y)| x[0].to_bits() == y[0].to_bits() && x[1].to_bits() == y[1].to_bits()),
                            "length {len}, x_start {x_start}, {lanes} lanes"
                        );
                    }
                    let mut a = vec![[f64::NAN; 2]; len];
                    c.fill(&st, &mut scratch, x_start, &mut a);
                    assert!(
                        a.iter()
                            .zip(&b)
                            .all(|(x, y)| x[0].to_bits() == y[0].to_bits() && x[1].to_bits() == y[1].to_bits()),
                        "fill: length {len}, x_start {x_start}"
                    );
                }
            }
        }
    }

    /// The truncation in `grid_position` is ⌊pos⌋ wherever the readers can be: small,
    /// on integers and next to them, and up to and past 2⁶³ (where it falls back to floor).
    #[test]
    fn grid_position_is_floor() {
        let mut rng = ChaCha8Rng::from_seed([3; 32]);
        let check = |pos: f64| {
            let (j, t) = grid_position(pos);
            assert_eq!((j, t.to_bits()), (pos.floor() as usize, (pos - pos.floor()).to_bits()), "pos {pos:e}");
        };
        for _ in 0..1_000_000 {
            let w = rng.next_u64();
            let e = (w >> 56) as i32 % 70 - 5;
            check((1.0 + (w & ((1 << 52) - 1)) as f64 / (1u64 << 52) as f64) * 2f64.powi(e));
        }
        for j in [1.0f64, 2.0, 21333.0, 2147483647.0, 2147483648.0, 9.2e18, 2f64.powi(63), 2f64.powi(64), 1e300] {
            for p in [j, f64::from_bits(j.to_bits() - 1), f64::from_bits(j.to_bits() + 1)] {
                check(p);
            }
        }
        check(f64::MIN_POSITIVE);
        check(f64::INFINITY);
    }

    /// The re-synchronisation takes libm's `sincos` (one argument reduction): the
    /// same bits as libm's `sin` and `cos` (the point-at-a-time reference), here over
    /// the arguments Ω_k x + φ_k of the tracks and over every range of libm's
    /// branches (tiny, below π/4, the small multiples of π/2, medium, huge).
    #[test]
    fn sincos_is_sin_and_cos_bit_for_bit() {
        let check = |a: f64| {
            let (s, c) = libm::sincos(a);
            assert_eq!((s.to_bits(), c.to_bits()), (libm::sin(a).to_bits(), libm::cos(a).to_bits()), "argument {a:e}");
        };
        let c = Components::new(&TrackSpec::paper(7));
        for j in 0..4000 {
            let x = j as f64 * 37.3;
            for k in 0..c.omega.len() {
                check(c.omega[k] * x + c.phase[k]);
            }
        }
        let mut rng = ChaCha8Rng::from_seed([7; 32]);
        for _ in 0..2_000_000 {
            let w = rng.next_u64();
            // Uniform exponents from 2^-40 to 2^40 and signs, uniform mantissas.
            let e = (w >> 56) as i32 % 81 - 40;
            let m = 1.0 + (w & ((1 << 52) - 1)) as f64 / (1u64 << 52) as f64;
            let a = m * 2f64.powi(e);
            check(if w & (1 << 55) != 0 { -a } else { a });
        }
        for a in [
            0.0,
            -0.0,
            1e-300,
            5e-324,
            1.4e-8,
            1.05e-8,
            PI / 4.0,
            PI / 2.0,
            PI,
            3.0 * PI / 2.0,
            2.0 * PI,
            1e300,
            f64::MAX,
        ] {
            check(a);
        }
    }
}

#[cfg(test)]
mod peak_search {
    use super::*;

    /// K_η from Newton (with the golden-section fallback) against the golden-section
    /// search alone (the search before): the same to rounding for every seed, with
    /// short faded tracks too.
    #[test]
    fn newton_peak_matches_the_golden_section_search() {
        let mut worst = 0.0f64;
        let mut fallbacks = 0;
        for seed in -20..60 {
            let spec = if seed % 3 == 0 {
                TrackSpec { components: 17, length: 300.0, fade_length: 250.0, ..TrackSpec::paper(seed) }
            } else {
                TrackSpec::paper(seed)
            };
            let t = Track::new(spec.clone()).unwrap();
            let l0 = spec.fade_length;
            let faded = |x: f64| fade(x, l0).0 * t.components.raw(x).0;
            let base: Vec<f64> = t.grid().iter().map(|g| g[0] / t.k_eta).collect();
            let mut peaks: Vec<(f64, usize)> = (0..base.len())
                .filter(|&j| {
                    base[j].abs() >= base.get(j.wrapping_sub(1)).map_or(0.0, |g| g.abs())
                        && base[j].abs() >= base.get(j + 1).map_or(0.0, |g| g.abs())
                })
                .map(|j| (base[j].abs(), j))
                .collect();
            peaks.sort_by(|a, b| b.0.total_cmp(&a.0));
            let mut max = 0.0f64;
            for &(_, j) in peaks.iter().take(8) {
                let lo = ((j as f64 - 1.0) * t.dx).max(0.0);
                let hi = ((j as f64 + 1.0) * t.dx).min(spec.length);
                max = max.max(golden_max(|x| faded(x).abs(), lo, hi));
                fallbacks += newton_max(&t.components, l0, lo, hi, j as f64 * t.dx).is_none() as usize;
            }
            let k = spec.eta_adm / max;
            worst = worst.max((k - t.k_eta).abs() / k);
        }
        println!("K_eta: Newton vs golden section, max relative difference {worst:e}; {fallbacks} fallbacks of 640");
        // The exact sum evaluated near x = 1500 m carries rounding of ~1e-14 relative
        // (its phase arguments are ~3000 rad), and the golden-section maximum, the
        // largest of ~64 such evaluations, is biased up by about that.
        assert!(worst <= 1e-13, "{worst:e}");
    }
}
