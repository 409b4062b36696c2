//! BogieTrack, the model: built from its [`Params`], stepped with its [`Inputs`] over a
//! communication step by exact sub-steps, read out as its [`Outputs`]. No FMI here: the
//! FMU (`fmu-bogie/fmu`) is an adapter between this and the plumbing's store.
//!
//! **Input hold.** Along a sub-step the speed V is constant, so the track input is
//! u(t) = η(x(t)) with u̇ = V η'(x): the cubic Hermite hold of [`crate::discrete`] takes
//! [η₁, η₂, V η₁', V η₂'] at both ends (the synthesised track is itself a cubic Hermite
//! in x, so within one of its grid cells the hold is exact). With `track.external`
//! the inputs eta1_ext, eta2_ext are held constant over the step (slopes 0).
//!
//! **Integrated state.** ξ = z − G₁ w (see [`crate::discrete`]): one step costs the
//! 2×2 blocks of Φ and one 12×4 input product. ξ is relative to (sub-step, hold
//! input w): at the start of each doStep, if either differs from the one ξ was formed
//! with (a new step size, V changed, the external input changed, a rebuilt system),
//! ξ is re-based through the true state z = ξ + G₁ w; at constant V and step size
//! that check is all. The true state is formed only for the outputs that need it and
//! for saved states.

use crate::discrete::{g1_times, HoldInput, System, NW};
use crate::dynamics::{self, idx, Bogie, Input, State, NQ};
use crate::track::{grid_position, hermite_and_slope, Track, TrackReader, TrackSpec};
use crate::variables::{Inputs, Outputs, Params};
use crate::Error;
use std::sync::Arc;

/// Longest internal step, s. A communication step h is split into ⌈h/H_MAX⌉ equal
/// sub-steps, so the cubic Hermite hold on the track input samples it at least at
/// 2048 Hz whatever the master's step; the state transition itself is exact.
pub const H_MAX: f64 = 1.0 / 2048.0;

/// The bogie of the parameters.
pub fn bogie_of(p: &Params) -> Bogie {
    Bogie {
        m_b: p.m_b,
        j_b: p.J_b,
        m_w: p.m_w,
        m_r: p.m_r,
        a_b: p.a_b,
        k_b: p.k_b,
        c_b: p.c_b,
        k_r: p.k_r,
        c_r: p.c_r,
        k_h: p.k_H,
        d1: p.damper1_failure,
        d2: p.damper2_failure,
    }
}

/// The track of the parameters.
pub fn track_spec_of(p: &Params) -> TrackSpec {
    TrackSpec {
        seed: p.track_seed,
        components: p.track_components.max(0) as usize,
        lambda_min: p.track_lambda_min,
        lambda_max: p.track_lambda_max,
        length: p.track_length,
        fade_length: p.track_fade_length,
        eta_adm: p.track_eta_adm,
    }
}

/// The track input of the deviation system and its slopes after distance `s`:
/// [η_1, η_2, dη_1/dx, dη_2/dx] with η_1 = η(x0 + s + 2 a_b), η_2 = η(x0 + s); the
/// inputs eta1_ext, eta2_ext (slopes 0) when the track is external. (A free function
/// so the step loop can borrow the track and the discretisation cache side by side.)
#[inline(always)]
pub(crate) fn track_input(track: &mut Option<TrackReader>, x0: f64, a_b: f64, inp: &Inputs, s: f64) -> [f64; 4] {
    match track.as_mut() {
        Some(t) => {
            let x2 = x0 + s;
            let (e1, d1) = eta_and_slope(t, x2 + 2.0 * a_b);
            let (e2, d2) = eta_and_slope(t, x2);
            [e1, e2, d1, d2]
        }
        None => [inp.eta1_ext, inp.eta2_ext, 0.0, 0.0],
    }
}

/// The outputs of the state `q`, the accelerations and forces `o`, the track input
/// `eta` now and the distance run `x`.
#[inline(always)]
pub(crate) fn outputs_of(q: &State, o: &dynamics::Outputs, eta: [f64; 2], x: f64) -> Outputs {
    Outputs {
        a_b1: o.a_b1,
        a_b2: o.a_b2,
        z_b: q[0],
        v_b: q[6],
        theta_b: q[1],
        omega_b: q[7],
        z_w1: q[2],
        z_w2: q[3],
        z_r1: q[4],
        z_r2: q[5],
        eta1: eta[0],
        eta2: eta[1],
        Q1: o.q1,
        Q2: o.q2,
        F_b1: o.f_b1,
        F_b2: o.f_b2,
        x,
    }
}

/// The hold input at speed `v` from [η_1, η_2, η_1', η_2']: the slopes in time are V η'.
#[inline(always)]
fn hold_input(u: &[f64; 4], v: f64) -> HoldInput {
    [u[0], u[1], v * u[2], v * u[3]]
}

/// The check of [`BogieTrack::step`]: ξ and w summed as a tree are finite.
#[inline(never)]
fn finite_sum(xi: &[f64; NQ], w: &HoldInput) -> bool {
    let sum = ((xi[0] + xi[1]) + (xi[2] + xi[3]))
        + ((xi[4] + xi[5]) + (xi[6] + xi[7]))
        + ((xi[8] + xi[9]) + (xi[10] + xi[11]));
    (sum + ((w[0] + w[1]) + (w[2] + w[3]))).is_finite()
}

/// The track input of [`BogieTrack::step_modal`] at distance `s`: (η pair, η' pair).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn track_pair<const BASE_FIRST: bool>(
    track: &mut Option<TrackReader>,
    inp: &Inputs,
    x0: f64,
    a_b: f64,
    s: f64,
) -> (std::arch::x86_64::__m128d, std::arch::x86_64::__m128d) {
    use std::arch::x86_64::*;
    match track.as_mut() {
        Some(t) => {
            let x2 = x0 + s;
            eta_pair::<BASE_FIRST>(t, x2 + 2.0 * a_b, x2)
        }
        // SAFETY: SSE2 is part of x86-64.
        None => unsafe { (_mm_set_pd(inp.eta2_ext, inp.eta1_ext), _mm_setzero_pd()) },
    }
}

/// [`finite_sum`] of ξ and w in registers (the rare case of [`BogieTrack::step_modal`]).
#[cfg(target_arch = "x86_64")]
#[cold]
#[inline(never)]
fn finite_regs(
    xi: [std::arch::x86_64::__m128d; NQ / 2],
    w01: std::arch::x86_64::__m128d,
    w23: std::arch::x86_64::__m128d,
) -> bool {
    use std::arch::x86_64::*;
    let (mut x, mut w) = ([0.0; NQ], [0.0; NW]);
    // SAFETY: stores of two f64 at index ≤ N − 2 of arrays of N f64; SSE2.
    unsafe {
        for (k, r) in xi.iter().enumerate() {
            _mm_storeu_pd(x.as_mut_ptr().add(2 * k), *r);
        }
        _mm_storeu_pd(w.as_mut_ptr(), w01);
        _mm_storeu_pd(w.as_mut_ptr().add(2), w23);
    }
    finite_sum(&x, &w)
}

#[inline(always)]
fn same_bits<const N: usize>(a: &[f64; N], b: &[f64; N]) -> bool {
    (0..N).all(|i| a[i].to_bits() == b[i].to_bits())
}

/// η(x) and dη/dx: [`TrackReader::eta_and_slope`], with its common case (x on the
/// precomputed grid or in a chunk beyond L already computed) inlined here; the same
/// arithmetic, so the same bits (a test checks it).
#[inline(always)]
fn eta_and_slope(r: &mut TrackReader, x: f64) -> (f64, f64) {
    if x > 0.0 {
        let track = &*r.track;
        let (j, t) = grid_position(x / track.dx);
        if let Some([g0, g1]) = r.cached_rows(j) {
            return hermite_and_slope(t, track.dx, track.inv_dx, *g0, *g1);
        }
    }
    eta_and_slope_slow(r, x)
}

#[inline(never)]
fn eta_and_slope_slow(r: &mut TrackReader, x: f64) -> (f64, f64) {
    r.eta_and_slope(x)
}

/// Both axles at once, lane 0 axle 1 (x₁ = x₂ + 2 a_b), lane 1 axle 2: ((η₁, η₂),
/// (η₁', η₂')). The fast path of [`eta_and_slope`] in SSE2, each lane the scalar
/// expression of [`hermite_and_slope`] in the same order, without fused operations:
/// the same bits (a test checks it). ⌊pos⌋ by
/// `cvttpd2dq`, exact for 0 ≤ pos < 2³¹ (farther, the axle by axle path).
///
/// `BASE_FIRST`: test the base grid first, on its own (the fewest instructions for one
/// sub-step per call); without it, one combined test of both chunk lookups, which
/// costs less inside [`BogieTrack::step_modal`]'s sub-step loop (its register
/// pressure; measured). The same rows either way.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn eta_pair<const BASE_FIRST: bool>(
    r: &mut TrackReader,
    x1: f64,
    x2: f64,
) -> (std::arch::x86_64::__m128d, std::arch::x86_64::__m128d) {
    use std::arch::x86_64::*;
    let track = &*r.track;
    // SAFETY: SSE2 is part of x86-64; the row loads are of two f64 from [[f64; 2]; 2].
    unsafe {
        let x = _mm_set_pd(x2, x1);
        let dx = _mm_set1_pd(track.dx);
        let pos = _mm_div_pd(x, dx);
        // x > 0: the truncation below is ⌊pos⌋ for pos < 2³¹, and 2³¹ (cvttpd2dq's
        // "indefinite") beyond, which is past the base grid; a chunk beyond L is read at
        // j only if pos < 2³¹ too.
        let positive = _mm_cmpgt_pd(x, _mm_setzero_pd());
        let below = |p| _mm_cmplt_pd(p, _mm_set1_pd(2147483648.0));
        let ji = _mm_cvttpd_epi32(pos);
        let jj = _mm_cvtsi128_si64(ji) as u64;
        let (j1, j2) = (jj as u32 as usize, (jj >> 32) as usize);
        let rows = if !BASE_FIRST {
            match (_mm_movemask_pd(_mm_and_pd(positive, below(pos))), r.cached_rows(j1), r.cached_rows(j2)) {
                (3, Some(r1), Some(r2)) => Some((r1, r2)),
                _ => None,
            }
        } else if _mm_movemask_pd(positive) != 3 {
            None
        } else if let Some(rows) = r.base_rows_pair(j1, j2) {
            Some(rows)
        } else if _mm_movemask_pd(below(pos)) == 3 {
            r.cached_rows(j1).zip(r.cached_rows(j2))
        } else {
            None
        };
        if let Some((r1, r2)) = rows {
            let t = _mm_sub_pd(pos, _mm_cvtepi32_pd(ji));
            let row = |g: &[f64; 2]| _mm_loadu_pd(g.as_ptr());
            let (a1, b1, a2, b2) = (row(&r1[0]), row(&r1[1]), row(&r2[0]), row(&r2[1]));
            let (g00, g01) = (_mm_unpacklo_pd(a1, a2), _mm_unpackhi_pd(a1, a2));
            let (g10, g11) = (_mm_unpacklo_pd(b1, b2), _mm_unpackhi_pd(b1, b2));
            let c = |v: f64| _mm_set1_pd(v);
            let (mul, add, sub) = (|a, b| _mm_mul_pd(a, b), |a, b| _mm_add_pd(a, b), |a, b| _mm_sub_pd(a, b));
            let t2 = mul(t, t);
            let t3 = mul(t2, t);
            // (2t³ − 3t² + 1) g₀ + (t³ − 2t² + t) Δx g₀' + (−2t³ + 3t²) g₁ + (t³ − t²) Δx g₁'
            let h00 = add(sub(mul(c(2.0), t3), mul(c(3.0), t2)), c(1.0));
            let h10 = add(sub(t3, mul(c(2.0), t2)), t);
            let h01 = add(mul(c(-2.0), t3), mul(c(3.0), t2));
            let h11 = sub(t3, t2);
            let v = add(add(add(mul(h00, g00), mul(mul(h10, dx), g01)), mul(h01, g10)), mul(mul(h11, dx), g11));
            // (6 (t² − t)) ((g₀ − g₁) / Δx) + (3t² − 4t + 1) g₀' + (3t² − 2t) g₁'
            let s0 = mul(mul(c(6.0), sub(t2, t)), mul(sub(g00, g10), c(track.inv_dx)));
            let s1 = mul(add(sub(mul(c(3.0), t2), mul(c(4.0), t)), c(1.0)), g01);
            let s2 = mul(sub(mul(c(3.0), t2), mul(c(2.0), t)), g11);
            return (v, add(add(s0, s1), s2));
        }
    }
    eta_pair_slow(r, x1, x2)
}

/// [`eta_pair`] through [`eta_and_slope`] axle by axle (x ≤ 0, a chunk beyond L to compute).
#[cfg(target_arch = "x86_64")]
#[inline(never)]
fn eta_pair_slow(r: &mut TrackReader, x1: f64, x2: f64) -> (std::arch::x86_64::__m128d, std::arch::x86_64::__m128d) {
    use std::arch::x86_64::*;
    let (e1, d1) = eta_and_slope(r, x1);
    let (e2, d2) = eta_and_slope(r, x2);
    // SAFETY: SSE2 is part of x86-64.
    unsafe { (_mm_set_pd(e2, e1), _mm_set_pd(d2, d1)) }
}

/// a_b1 and a_b2 as linear functions of the modal state and the track input:
/// a_bi = c_i · z + d_i · [η_1, η_2] (rows 6 and 7 of A T and of B, combined).
#[derive(Debug, Clone)]
struct Accel {
    c1: [f64; NQ],
    c2: [f64; NQ],
    d1: [f64; 2],
    d2: [f64; 2],
}

impl Accel {
    fn new(sys: &System, a_b: f64) -> Self {
        let at = sys.a * sys.basis.t;
        let (zb, th) = (idx::V + idx::Z_B, idx::V + idx::THETA_B);
        let mut acc = Accel { c1: [0.0; NQ], c2: [0.0; NQ], d1: [0.0; 2], d2: [0.0; 2] };
        for j in 0..NQ {
            acc.c1[j] = at[(zb, j)] + a_b * at[(th, j)];
            acc.c2[j] = at[(zb, j)] - a_b * at[(th, j)];
        }
        for j in 0..2 {
            acc.d1[j] = sys.b[(zb, j)] + a_b * sys.b[(th, j)];
            acc.d2[j] = sys.b[(zb, j)] - a_b * sys.b[(th, j)];
        }
        acc
    }

    /// e_i = c_i G₁ + [d_i, 0, 0]: a_bi = c_i · ξ + e_i · w when the track input now is
    /// w[..2] (z = ξ + G₁ w); by input, both outputs side by side: e[m] = [e_1m, e_2m].
    fn combine(&self, g1: &[[f64; NQ]; NW]) -> [[f64; 2]; NW] {
        let mut e = [[0.0; 2]; NW];
        for m in 0..NW {
            e[m][0] = (0..NQ).map(|j| self.c1[j] * g1[m][j]).sum::<f64>() + if m < 2 { self.d1[m] } else { 0.0 };
            e[m][1] = (0..NQ).map(|j| self.c2[j] * g1[m][j]).sum::<f64>() + if m < 2 { self.d2[m] } else { 0.0 };
        }
        e
    }

    /// c_1 · z, c_2 · z with four partial sums per output (lanes j mod 4), so the
    /// additions do not wait on each other and the loop vectorises.
    #[inline(always)]
    fn dot(&self, z: &[f64; NQ]) -> (f64, f64) {
        let mut s1: [f64; 4] = std::array::from_fn(|l| self.c1[l] * z[l]);
        let mut s2: [f64; 4] = std::array::from_fn(|l| self.c2[l] * z[l]);
        for m in 1..NQ / 4 {
            for l in 0..4 {
                s1[l] += self.c1[4 * m + l] * z[4 * m + l];
                s2[l] += self.c2[4 * m + l] * z[4 * m + l];
            }
        }
        (((s1[0] + s1[1]) + (s1[2] + s1[3])), ((s2[0] + s2[1]) + (s2[2] + s2[3])))
    }

    /// From the true modal state z and the track input u.
    #[inline]
    fn eval(&self, z: &[f64; NQ], u: &[f64; 2]) -> (f64, f64) {
        let (s1, s2) = self.dot(z);
        (s1 + (self.d1[0] * u[0] + self.d1[1] * u[1]), s2 + (self.d2[0] * u[0] + self.d2[1] * u[1]))
    }

    /// From ξ and what it is relative to (valid when the track input now is r.w[..2]).
    #[cfg(not(target_arch = "x86_64"))]
    #[inline(always)]
    fn eval_xi(&self, xi: &[f64; NQ], r: &XiRef) -> (f64, f64) {
        let (s1, s2) = self.dot(xi);
        let (e, w) = (&r.e, &r.w);
        (
            s1 + ((e[0][0] * w[0] + e[1][0] * w[1]) + (e[2][0] * w[2] + e[3][0] * w[3])),
            s2 + ((e[0][1] * w[0] + e[1][1] * w[1]) + (e[2][1] * w[2] + e[3][1] * w[3])),
        )
    }

    /// [`Accel::eval_xi`] in SSE2, the same expression per output and lane (lanes
    /// (j mod 4) ∈ {0, 1} and {2, 3} of [`Accel::dot`] as two registers per output,
    /// the two outputs side by side for e · w): the same bits.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn eval_xi(&self, xi: &[f64; NQ], r: &XiRef) -> (f64, f64) {
        use std::arch::x86_64::*;
        // SAFETY: loads of two f64 at index ≤ NQ − 2 of arrays of NQ f64, of r.w (NW
        // = 4) at 0 and 2 and of the [f64; 2] rows of r.e; SSE2 is part of x86-64.
        unsafe {
            let ld = |a: &[f64; NQ], i: usize| _mm_loadu_pd(a.as_ptr().add(i));
            let z: [__m128d; NQ / 2] = std::array::from_fn(|k| ld(xi, 2 * k));
            // Lanes l = 0, 1 (blocks 0, 2, 4) and l = 2, 3 (blocks 1, 3, 5).
            let part = |c: &[f64; NQ], o: usize| {
                let s = _mm_mul_pd(ld(c, o), z[o / 2]);
                let s = _mm_add_pd(s, _mm_mul_pd(ld(c, o + 4), z[o / 2 + 2]));
                _mm_add_pd(s, _mm_mul_pd(ld(c, o + 8), z[o / 2 + 4]))
            };
            let (p1, q1, p2, q2) = (part(&self.c1, 0), part(&self.c1, 2), part(&self.c2, 0), part(&self.c2, 2));
            // (s0 + s1, s2 + s3) per output, then (s0 + s1) + (s2 + s3) for both.
            let r1 = _mm_add_pd(_mm_unpacklo_pd(p1, q1), _mm_unpackhi_pd(p1, q1));
            let r2 = _mm_add_pd(_mm_unpacklo_pd(p2, q2), _mm_unpackhi_pd(p2, q2));
            let s = _mm_add_pd(_mm_unpacklo_pd(r1, r2), _mm_unpackhi_pd(r1, r2));
            let (w01, w23) = (_mm_loadu_pd(r.w.as_ptr()), _mm_loadu_pd(r.w.as_ptr().add(2)));
            let e = |m: usize| _mm_loadu_pd(r.e[m].as_ptr());
            let ew01 =
                _mm_add_pd(_mm_mul_pd(e(0), _mm_unpacklo_pd(w01, w01)), _mm_mul_pd(e(1), _mm_unpackhi_pd(w01, w01)));
            let ew23 =
                _mm_add_pd(_mm_mul_pd(e(2), _mm_unpacklo_pd(w23, w23)), _mm_mul_pd(e(3), _mm_unpackhi_pd(w23, w23)));
            let a = _mm_add_pd(s, _mm_add_pd(ew01, ew23));
            (_mm_cvtsd_f64(a), _mm_cvtsd_f64(_mm_unpackhi_pd(a, a)))
        }
    }
}

/// What the integrated state ξ is relative to: z = ξ + G₁(hs) w.
#[derive(Debug, Clone)]
struct XiRef {
    /// The sub-step of G₁, s; 0 for none (ξ = z: after instantiation, a rebuilt
    /// system or a saved state of layout 0 without ξ).
    hs: f64,
    /// The hold input [η₁, η₂, η̇₁, η̇₂] (zero for none).
    w: HoldInput,
    /// G₁ of `hs` (zero for none).
    g1: [[f64; NQ]; NW],
    /// [`Accel::combine`] of `g1`.
    e: [[f64; 2]; NW],
}

impl XiRef {
    fn none(accel: &Accel) -> Self {
        let g1 = [[0.0; NQ]; NW];
        let e = accel.combine(&g1);
        XiRef { hs: 0.0, w: [0.0; NW], g1, e }
    }

    /// ξ relative to sub-step `hs` (whose G₁ is `g1`) and hold input `w`.
    fn at(accel: &Accel, hs: f64, g1: &[[f64; NQ]; NW], w: HoldInput) -> Self {
        XiRef { hs, w, g1: *g1, e: accel.combine(g1) }
    }

    /// z = ξ + G₁ w.
    #[inline]
    fn to_true(&self, xi: &[f64; NQ]) -> [f64; NQ] {
        let p = g1_times(&self.g1, &self.w);
        std::array::from_fn(|i| xi[i] + p[i])
    }
}

/// What the two accelerometers read, and where: the outputs that need no state
/// transformation ([`BogieTrack::measured`]), so that a master reading only these (the
/// usual a_b1, a_b2) gets them without the full output computation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    /// Bogie frame accelerations above axles 1 and 2, m/s² (z down).
    pub a_b1: f64,
    pub a_b2: f64,
    /// Irregularities under axles 1 and 2, m.
    pub eta1: f64,
    pub eta2: f64,
    /// Distance run, m.
    pub x: f64,
}

/// A saved state: what [`BogieTrack::save`] gives and [`BogieTrack::load`] takes back,
/// so that a restored model continues bit for bit.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SavedState {
    /// The true modal state z.
    pub z: [f64; NQ],
    /// Distance run, m.
    pub s: f64,
    /// F_s of the reference equilibrium, N.
    pub f_s: f64,
    /// ξ, and what it is relative to: the sub-step hs (0 for none) and the hold input w.
    pub xi: [f64; NQ],
    pub hs: f64,
    pub w: HoldInput,
    /// The coordinates: b'M' modal, b'D' original (the dense fallback's).
    pub tag: u8,
}

#[derive(Clone)]
pub struct BogieTrack {
    bogie: Bogie,
    /// A, B, the modal basis T and the discretisations by step size.
    sys: System,
    accel: Accel,
    /// `None` when `track.external`: the inputs eta1_ext, eta2_ext drive the model.
    track: Option<TrackReader>,
    /// Track position of axle 2 at t = 0, m.
    x0: f64,
    /// F_s of the reference equilibrium, N.
    f_s: f64,
    /// Static equilibrium q_s under F_s alone (flat track).
    q_s: State,
    /// The integrated state: the deviation from q_s in modal coordinates is
    /// q − q_s = T z with z = ξ + G₁ w (see `xr`). Integrating the deviation (driven
    /// by η only) keeps the 68 mm static deflection out of the dynamics, so a flat
    /// track gives exactly zero motion and the millimetre-scale response keeps full
    /// precision.
    xi: [f64; NQ],
    /// What ξ is relative to.
    xr: XiRef,
    /// Distance run, m.
    s: f64,
    /// The track input and slopes at distance `u_s` (the synthesised track is a
    /// function of the distance, so the input at the end of a step is that of the
    /// next start).
    u_s: f64,
    u: [f64; 4],
    /// The last communication step: (its bits, sub-steps, sub-step).
    last_h: (u64, usize, f64),
    /// The static parts of Q_i and F_bi at q_s (updated with q_s).
    static_out: dynamics::Outputs,
}

impl BogieTrack {
    #[inline(always)]
    fn input_at(&mut self, inp: &Inputs, s: f64) -> [f64; 4] {
        if self.track.is_some() && s.to_bits() == self.u_s.to_bits() {
            return self.u;
        }
        let u = track_input(&mut self.track, self.x0, self.bogie.a_b, inp, s);
        self.u_s = s;
        self.u = u;
        u
    }

    /// Moves the reference equilibrium to the input F_s (a step in F_s: q is
    /// unchanged, δq absorbs the difference; z and ξ move together).
    #[inline(always)]
    fn rebase(&mut self, inp: &Inputs) {
        let f_s = inp.F_s;
        if f_s.to_bits() != self.f_s.to_bits() {
            self.rebase_slow(f_s);
        }
    }

    #[inline(never)]
    fn rebase_slow(&mut self, f_s: f64) {
        let old = self.q_s;
        self.set_reference(f_s);
        let dz = self.sys.basis.to_modal(&(old - self.q_s));
        for i in 0..NQ {
            self.xi[i] += dz[i];
        }
    }

    /// Makes ξ relative to sub-step `hs` and hold input `w` (through z), unless it is.
    #[inline(always)]
    fn rebase_xi(&mut self, hs: f64, w: &HoldInput) {
        if hs.to_bits() == self.xr.hs.to_bits() && same_bits(w, &self.xr.w) {
            return;
        }
        self.rebase_xi_slow(hs, w);
    }

    #[inline(never)]
    fn rebase_xi_slow(&mut self, hs: f64, w: &HoldInput) {
        let z = self.xr.to_true(&self.xi);
        let disc = self.sys.get(hs);
        if hs.to_bits() == self.xr.hs.to_bits() {
            self.xr.w = *w;
        } else {
            self.xr = XiRef::at(&self.accel, hs, disc.g1(), *w);
        }
        self.xi = disc.from_true(&z, w);
    }

    /// [`BogieTrack::step`] in modal coordinates on x86-64: the same arithmetic as the
    /// generic loop (the step of [`crate::discrete::Discrete::step_regs`], the hold
    /// input of [`hold_input`], the track of [`eta_pair`]), with ξ and w held in SSE2
    /// registers through the sub-steps; the same bits.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn step_modal<const ONE: bool>(
        &mut self,
        inp: &Inputs,
        v: f64,
        h: f64,
        n: usize,
        hs: f64,
        u: &[f64; 4],
    ) -> Result<(), Error> {
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is part of x86-64; loads and stores of two f64 at index ≤ N − 2 of
        // arrays of N f64.
        unsafe {
            let vv = _mm_set1_pd(v);
            // w = [η₁, η₂, V η₁', V η₂'].
            let mut w01 = _mm_loadu_pd(u.as_ptr());
            let mut w23 = _mm_mul_pd(vv, _mm_loadu_pd(u.as_ptr().add(2)));
            // ξ relative to (hs, w)? (bit for bit: integer compare of the f64 patterns.)
            let xw = &self.xr.w;
            let same = _mm_and_si128(
                _mm_cmpeq_epi32(_mm_castpd_si128(w01), _mm_loadu_si128(xw.as_ptr() as *const __m128i)),
                _mm_cmpeq_epi32(_mm_castpd_si128(w23), _mm_loadu_si128(xw.as_ptr().add(2) as *const __m128i)),
            );
            if !(hs.to_bits() == self.xr.hs.to_bits() && _mm_movemask_epi8(same) == 0xffff) {
                let mut w = [0.0; NW];
                _mm_storeu_pd(w.as_mut_ptr(), w01);
                _mm_storeu_pd(w.as_mut_ptr().add(2), w23);
                self.rebase_xi_slow(hs, &w);
            }
            let (s0, x0, a_b) = (self.s, self.x0, self.bogie.a_b);
            let disc = self.sys.get(hs);
            let track = &mut self.track;
            // The first sub-step outside the loop: the usual n = 1 runs straight through
            // (a loop would have its invariant loads of Φ and G_ξ hoisted and spilled),
            // and its track input comes first, before ξ is loaded: no register of ξ is
            // live across the (possible) call of the slow track path.
            // (i / n = 1 exactly for the last sub-step: no division for n = 1.)
            let mut s_end = if ONE || n == 1 { s0 + v * h } else { s0 + v * h * (1.0 / n as f64) };
            let (mut eta, mut slope) = track_pair::<ONE>(track, inp, x0, a_b, s_end);
            let mut xi: [__m128d; NQ / 2] = std::array::from_fn(|k| _mm_loadu_pd(self.xi.as_ptr().add(2 * k)));
            disc.step_regs(&mut xi, w01, w23);
            (w01, w23) = (eta, _mm_mul_pd(vv, slope));
            for i in 2..=if ONE { 1 } else { n } {
                s_end = if i == n { s0 + v * h } else { s0 + v * h * (i as f64 / n as f64) };
                (eta, slope) = track_pair::<ONE>(track, inp, x0, a_b, s_end);
                disc.step_regs(&mut xi, w01, w23);
                (w01, w23) = (eta, _mm_mul_pd(vv, slope));
            }
            // Non-finite (or past 1e308 in the sum of the generic loop's check)? Σ|·|
            // below 8e307 bounds every partial sum of any order: finite, no overflow;
            // otherwise the generic loop's sum decides.
            let abs = _mm_castsi128_pd(_mm_set1_epi64x(i64::MAX));
            let mut acc = _mm_add_pd(_mm_and_pd(abs, w01), _mm_and_pd(abs, w23));
            for r in &xi {
                acc = _mm_add_pd(acc, _mm_and_pd(abs, *r));
            }
            let bound = _mm_cvtsd_f64(_mm_add_sd(acc, _mm_unpackhi_pd(acc, acc)));
            if !(bound < 8e307) && !finite_regs(xi, w01, w23) {
                return Err(Error::NonFinite);
            }
            for (k, r) in xi.iter().enumerate() {
                _mm_storeu_pd(self.xi.as_mut_ptr().add(2 * k), *r);
            }
            _mm_storeu_pd(self.xr.w.as_mut_ptr(), w01);
            _mm_storeu_pd(self.xr.w.as_mut_ptr().add(2), w23);
            self.s = s_end;
            self.u_s = s_end;
            _mm_storeu_pd(self.u.as_mut_ptr(), eta);
            _mm_storeu_pd(self.u.as_mut_ptr().add(2), slope);
            Ok(())
        }
    }

    /// [`BogieTrack::step_modal`] for several sub-steps. It takes the inputs by value:
    /// a reference would keep them in memory on the n = 1 path too (3 instructions per
    /// step, measured).
    #[cfg(target_arch = "x86_64")]
    #[inline(never)]
    fn step_modal_loop(&mut self, inp: Inputs, v: f64, h: f64, n: usize, hs: f64, u: &[f64; 4]) -> Result<(), Error> {
        self.step_modal::<false>(&inp, v, h, n, hs, u)
    }

    /// The true modal state z.
    fn modal_state(&self) -> [f64; NQ] {
        self.xr.to_true(&self.xi)
    }

    /// a_b1, a_b2 now, with the track input `u` now.
    #[inline(always)]
    fn accel_now(&self, u: &[f64; 4]) -> (f64, f64) {
        if u[0].to_bits() == self.xr.w[0].to_bits() && u[1].to_bits() == self.xr.w[1].to_bits() {
            self.accel.eval_xi(&self.xi, &self.xr)
        } else {
            self.accel_from_z(u)
        }
    }

    /// [`BogieTrack::accel_now`] when the track input is not the one ξ is relative to
    /// (an external input set after the step).
    #[inline(never)]
    fn accel_from_z(&self, u: &[f64; 4]) -> (f64, f64) {
        self.accel.eval(&self.modal_state(), &[u[0], u[1]])
    }

    /// Sets the reference equilibrium q_s under `f_s` and its static forces.
    fn set_reference(&mut self, f_s: f64) {
        self.f_s = f_s;
        self.q_s = self.bogie.equilibrium(&Input::new(0.0, 0.0, f_s));
        self.static_out = self.bogie.outputs(&self.sys.a, &self.sys.b, &self.q_s, &Input::zeros());
    }

    /// The deviation q − q_s in the original coordinates.
    fn deviation(&self) -> State {
        self.sys.basis.from_modal(&self.modal_state())
    }

    /// The full state q = [p, ṗ].
    pub fn state(&self) -> State {
        self.q_s + self.deviation()
    }

    /// Whether the step runs in modal coordinates (else the dense fallback).
    pub fn modal(&self) -> bool {
        self.sys.basis.modal
    }

    /// The coordinates of the saved state: b'M' modal, b'D' original (dense step).
    fn state_tag(&self) -> u8 {
        if self.sys.basis.modal {
            b'M'
        } else {
            b'D'
        }
    }

    pub fn bogie(&self) -> &Bogie {
        &self.bogie
    }

    pub fn track(&self) -> Option<&Arc<Track>> {
        self.track.as_ref().map(|t| &t.track)
    }

    /// The same bogie and track as a continuous-time system (for Model Exchange).
    pub fn continuous(&self) -> crate::continuous::Continuous {
        crate::continuous::Continuous::new(self.bogie, self.track().cloned(), self.x0)
    }
}

/// The model's life: built, stepped, read out, tuned, saved and restored.
impl BogieTrack {
    /// The model in its static equilibrium under the inputs at t = 0; `Err` names every
    /// parameter out of its range.
    pub fn new(p: &Params, inp: &Inputs) -> Result<Self, Error> {
        let bogie = bogie_of(p);
        let mut problems = bogie.validate();
        let external = p.track_external;
        let spec = track_spec_of(p);
        if !external {
            problems.extend(spec.validate());
        }
        let x0 = p.track_x0;
        if !x0.is_finite() {
            problems.push(format!("track.x0 = {x0} m is not finite"));
        }
        if !problems.is_empty() {
            return Err(Error::Params(problems));
        }
        let track = if external { None } else { Some(TrackReader::new(Arc::new(Track::new(spec)?))) };
        let (a, b) = bogie.state_space();
        let sys = System::new(a, b);
        let accel = Accel::new(&sys, bogie.a_b);
        let xr = XiRef::none(&accel);
        let mut m = BogieTrack {
            bogie,
            sys,
            accel,
            track,
            x0,
            f_s: 0.0,
            q_s: State::zeros(),
            xi: [0.0; NQ],
            xr,
            s: 0.0,
            u_s: f64::NAN,
            u: [0.0; 4],
            last_h: (f64::NAN.to_bits(), 1, 0.0),
            static_out: dynamics::Outputs::default(),
        };
        m.set_reference(inp.F_s);
        // Start in the static equilibrium under the inputs at t = 0 (F_s, and η(0),
        // which is 0 where the track starts with its fade-in).
        let u = m.input_at(inp, 0.0);
        let dq = bogie.equilibrium(&Input::new(u[0], u[1], 0.0));
        m.xi = m.sys.basis.to_modal(&dq);
        Ok(m)
    }

    /// Every output now, under the inputs `inp` (an F_s or an external η changed since
    /// the step is taken into account).
    pub fn outputs(&mut self, inp: &Inputs) -> Outputs {
        self.rebase(inp);
        let u = self.input_at(inp, self.s);
        // Accelerations and dynamic forces from the deviation system; the static
        // parts (F_s/2 per axle in F_b, F_s/4 per wheel in Q) are added back. The
        // accelerations come from the modal state, exactly as in `measured`.
        let dq = self.deviation();
        let mut o = self.bogie.outputs(&self.sys.a, &self.sys.b, &dq, &Input::new(u[0], u[1], 0.0));
        (o.a_b1, o.a_b2) = self.accel_now(&u);
        let so = self.static_out;
        let q = &(self.q_s + dq);
        let o = dynamics::Outputs {
            q1: o.q1 + so.q1,
            q2: o.q2 + so.q2,
            f_b1: o.f_b1 + so.f_b1,
            f_b2: o.f_b2 + so.f_b2,
            ..o
        };
        outputs_of(q, &o, [u[0], u[1]], self.s)
    }

    /// The accelerometer signals and where they are now: [`BogieTrack::outputs`]'
    /// a_b1, a_b2, eta1, eta2 and x, the same bits, without the rest.
    #[inline]
    pub fn measured(&mut self, inp: &Inputs) -> Measured {
        self.rebase(inp);
        // input_at leaves the input at s in self.u: read there, not from a copy.
        self.input_at(inp, self.s);
        let (a_b1, a_b2) = self.accel_now(&self.u);
        Measured { a_b1, a_b2, eta1: self.u[0], eta2: self.u[1], x: self.s }
    }

    /// Takes the tunable parameters of `p` (the damper failure degrees): `Ok(true)` if the
    /// system matrices were rebuilt, `Ok(false)` if nothing changed.
    pub fn tune(&mut self, p: &Params) -> Result<bool, Error> {
        let next = bogie_of(p);
        let problems = next.validate();
        if !problems.is_empty() {
            return Err(Error::Params(problems));
        }
        if next == self.bogie {
            return Ok(false);
        }
        // The true state moves to the new modal coordinates (q_s does not depend
        // on the damping); ξ = z until the next step re-bases it on the new G₁.
        let dq = self.deviation();
        self.bogie = next;
        let (a, b) = next.state_space();
        self.sys = System::new(a, b);
        self.accel = Accel::new(&self.sys, next.a_b);
        self.xi = self.sys.basis.to_modal(&dq);
        self.xr = XiRef::none(&self.accel);
        Ok(true)
    }

    /// Advances the model by one communication step `h` (s) under the inputs `inp`,
    /// held over the step: ⌈h / [`H_MAX`]⌉ exact sub-steps.
    #[inline]
    pub fn step(&mut self, inp: &Inputs, h: f64) -> Result<(), Error> {
        let v = inp.V;
        let (n, hs) = if h.to_bits() == self.last_h.0 {
            (self.last_h.1, self.last_h.2)
        } else {
            let n = (h / H_MAX * (1.0 - 1e-12)).ceil().max(1.0);
            // At most 2^24 internal steps (h ≤ 8192 s, ~2 s of computing): more would let
            // a single call stall the master for minutes.
            if n > 16_777_216.0 {
                return Err(Error::StepTooLong { h, steps: n });
            }
            let n = n as usize;
            let hs = h / n as f64;
            self.last_h = (h.to_bits(), n, hs);
            (n, hs)
        };
        self.rebase(inp);
        let mut u = self.input_at(inp, self.s);
        #[cfg(target_arch = "x86_64")]
        if self.sys.basis.modal {
            // n = 1 (the usual fixed-step master) straight through; several sub-steps
            // in a loop of their own (its register pressure stays out of the n = 1 path).
            return if n == 1 {
                self.step_modal::<true>(inp, v, h, n, hs, &u)
            } else {
                self.step_modal_loop(inp.clone(), v, h, n, hs, &u)
            };
        }
        let mut w = hold_input(&u, v);
        self.rebase_xi(hs, &w);
        let mut xi = self.xi;
        let mut s_end = self.s;
        let disc = self.sys.get(hs);
        for i in 1..=n {
            // ξ(t+h) needs the hold input at the start only; the one at the end is
            // what the new ξ is relative to (and the start of the next sub-step).
            disc.step_in_place(&mut xi, &w);
            // (i / n = 1 exactly for the last sub-step: no division for n = 1.)
            s_end = if i == n { self.s + v * h } else { self.s + v * h * (i as f64 / n as f64) };
            u = track_input(&mut self.track, self.x0, self.bogie.a_b, inp, s_end);
            w = hold_input(&u, v);
        }
        // A NaN or infinity anywhere makes the sum non-finite (so would an overflow
        // of finite values past 1e308, which is as broken); summed as a tree, with the
        // hold input (the true state z = ξ + G₁ w is finite with ξ and w).
        if !finite_sum(&xi, &w) {
            return Err(Error::NonFinite);
        }
        self.xi = xi;
        self.xr.w = w;
        self.s = s_end;
        self.u_s = s_end;
        self.u = u;
        Ok(())
    }

    /// The state to save: the true modal state z, the distance and the reference F_s,
    /// and, so that a restored state continues bit for bit, ξ and what it is relative to.
    pub fn save(&self) -> SavedState {
        SavedState {
            z: self.modal_state(),
            s: self.s,
            f_s: self.f_s,
            xi: self.xi,
            hs: self.xr.hs,
            w: self.xr.w,
            tag: self.state_tag(),
        }
    }

    /// Restores a saved state, checked: finite, ξ consistent with z, a sub-step in
    /// (0, 1/2048] (or 0 with a zero hold input: ξ = z), the coordinates of this model.
    /// Nothing changes on `Err`.
    pub fn load(&mut self, st: &SavedState) -> Result<(), Error> {
        let finite = |x: &[f64], what: &str| match x.iter().position(|v| !v.is_finite()) {
            Some(i) => Err(Error::SavedState(format!("{what}[{i}] = {} is not finite", x[i]))),
            None => Ok(()),
        };
        finite(&st.z, "state z")?;
        finite(&[st.s], "distance run")?;
        finite(&[st.f_s], "F_s of the reference equilibrium")?;
        finite(&st.xi, "state xi")?;
        finite(&[st.hs], "sub-step of xi")?;
        finite(&st.w, "hold input of xi")?;
        let xr = if st.hs != 0.0 {
            if !(st.hs > 0.0 && st.hs <= H_MAX * (1.0 + 1e-9)) {
                return Err(Error::SavedState(format!("sub-step of xi {:e} s is not in (0, 1/2048]", st.hs)));
            }
            XiRef::at(&self.accel, st.hs, self.sys.get(st.hs).g1(), st.w)
        } else if st.w != [0.0; NW] {
            return Err(Error::SavedState("hold input of xi without its sub-step".into()));
        } else {
            XiRef::none(&self.accel)
        };
        // ξ must be z − G₁ w up to rounding: z is the state, ξ its exact companion.
        let back = xr.to_true(&st.xi);
        for i in 0..NQ {
            let scale = st.z[i].abs().max(st.xi[i].abs()).max(back[i].abs());
            if !((back[i] - st.z[i]).abs() <= 1e-12 * scale) {
                return Err(Error::SavedState(format!("state xi does not match state z (component {i})")));
            }
        }
        if st.tag != self.state_tag() {
            return Err(Error::SavedState(format!(
                "state coordinates tag {}, this model integrates in {}",
                st.tag,
                self.state_tag()
            )));
        }
        self.set_reference(st.f_s);
        self.xi = st.xi;
        self.xr = xr;
        self.s = st.s;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::track::TrackSpec;

    #[test]
    fn inlined_eta_is_the_readers_bit_for_bit() {
        let track = Arc::new(Track::new(TrackSpec::paper(7)).unwrap());
        let mut b = TrackReader::new(track.clone());
        let (mut c, mut d) = (TrackReader::new(track.clone()), TrackReader::new(track.clone()));
        let end = track.spec.length + 300.0;
        let n = 200_000;
        for k in 0..=n {
            let x = -1.0 + (end + 1.0) * k as f64 / n as f64 + 1e-7 * (k % 13) as f64;
            let v = b.eta(x);
            let (v1, d1) = eta_and_slope(&mut c, x);
            let (v2, d2) = d.eta_and_slope(x);
            assert_eq!((v1.to_bits(), d1.to_bits()), (v2.to_bits(), d2.to_bits()), "slope, x = {x}");
            assert_eq!(v1.to_bits(), v.to_bits(), "value with slope, x = {x}");
        }
    }

    /// The SSE2 pair of the step (both axles at once) is the reader's, lane by lane.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn eta_pair_is_the_readers_bit_for_bit() {
        use std::arch::x86_64::*;
        let track = Arc::new(Track::new(TrackSpec::paper(3)).unwrap());
        let (mut a, mut b) = (TrackReader::new(track.clone()), TrackReader::new(track.clone()));
        let end = track.spec.length + 300.0;
        let n = 200_000;
        // SAFETY: SSE2 register operations only (no memory); SSE2 is part of x86-64.
        let lanes =
            |v: __m128d| unsafe { (_mm_cvtsd_f64(v).to_bits(), _mm_cvtsd_f64(_mm_unpackhi_pd(v, v)).to_bits()) };
        for k in 0..=n {
            let x2 = -3.0 + (end + 3.0) * k as f64 / n as f64 + 1e-7 * (k % 11) as f64;
            let x1 = x2 + 2.5;
            let (e1, d1) = b.eta_and_slope(x1);
            let (e2, d2) = b.eta_and_slope(x2);
            for (e, d) in [eta_pair::<true>(&mut a, x1, x2), eta_pair::<false>(&mut a, x1, x2)] {
                assert_eq!(lanes(e), (e1.to_bits(), e2.to_bits()), "x2 = {x2}");
                assert_eq!(lanes(d), (d1.to_bits(), d2.to_bits()), "slope, x2 = {x2}");
            }
        }
        for x in [0.0, -0.0, 1e-300, f64::MIN_POSITIVE, 1e30, f64::INFINITY, f64::NAN] {
            let (e1, d1) = b.eta_and_slope(x);
            for (e, d) in [eta_pair::<true>(&mut a, x, x), eta_pair::<false>(&mut a, x, x)] {
                assert_eq!(lanes(e), (e1.to_bits(), e1.to_bits()), "x = {x}");
                assert_eq!(lanes(d), (d1.to_bits(), d1.to_bits()), "x = {x}");
            }
        }
    }
}
