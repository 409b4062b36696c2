//! Exact discretisation of q̇ = A q + B u over a step h with a **cubic Hermite hold**
//! on the track input u = [η₁, η₂]: between the step's end points u is the cubic with
//! the end values and end derivatives (w = [η₁, η₂, η̇₁, η̇₂] at each end):
//!
//! ```text
//! q(t+h) = Φ q(t) + G₀ w(t) + G₁ w(t+h),
//! P_k = ∫₀¹ e^{A h (1−s)} B h s^k ds = k!·E₁ₖ,  exp(M) = [[Φ, E₁₀, E₁₁, E₁₂, E₁₃], …],
//! M = [[A h, B h, 0, 0, 0], [0, 0, I, 0, 0], [0, 0, 0, I, 0], [0, 0, 0, 0, I], [0, …, 0]]
//! ```
//! (u and its scaled derivatives as a chain of integrators: one 20×20 exponential, no
//! cancelling quadrature), and with the Hermite basis
//! u(s) = (1 − 3s² + 2s³) u₀ + (s − 2s² + s³) h u̇₀ + (3s² − 2s³) u₁ + (s³ − s²) h u̇₁:
//!
//! ```text
//! G₀ = [P₀ − 3P₂ + 2P₃ | h (P₁ − 2P₂ + P₃)],   G₁ = [3P₂ − 2P₃ | h (P₃ − P₂)].
//! ```
//! With u̇ = 0 at both ends and u₀ = u₁ this is the zero-order hold; with
//! u̇₀ = u̇₁ = (u₁ − u₀)/h the first-order hold. No truncation error: the only
//! approximation is the hold on the input itself, and a cubic input (the synthesised
//! track within one of its grid cells, at constant speed) is held exactly.
//!
//! **The ξ form: one input product per step.** The integrated state is ξ = z − G₁ w,
//! with w the hold input at the same instant:
//!
//! ```text
//! ξ(t+h) = Φ ξ(t) + G_ξ w(t),   G_ξ = Φ G₁ + G₀,   z = ξ + G₁ w.
//! ```
//! ξ(t+h) needs only the input at the start of the step, and z is formed only when
//! somebody looks at it. ξ is relative to the (h, w) it was formed with: the caller
//! converts through z when either changes ([`Discrete::to_true`],
//! [`Discrete::from_true`]).
//!
//! **Modal form (the fast step).** A has six complex-conjugate eigenvalue pairs
//! σ ± iω (every mode of the bogie is underdamped). With the real eigenvector basis
//! T = [Re v₁, Im v₁, …] (q = T z), T⁻¹ A T is block diagonal with 2×2 blocks
//! [[σ, ω], [−ω, σ]], and so is T⁻¹ Φ T. The step in modal coordinates costs two
//! multiplications per state plus one per state and hold input: 72 instead of
//! 12·12 + 12·4 = 192, and it is what [`Discrete::step`] does. Φ, G₀, G₁ still come
//! from the exponential above, transformed once per step size; the basis is checked
//! (eigen-residual, condition, the off-block part of T⁻¹ Φ T) and, should a parameter
//! set ever give a defective or ill-conditioned basis, the model falls back to the
//! dense step in the original coordinates (T = I), with the same interface.

use crate::dynamics::{InputMatrix, StateMatrix, NQ};
use nalgebra::{Complex, SMatrix, SVector};

/// Track inputs held (η₁, η₂; the third input of the model, F_s, does not drive the
/// deviation system the FMU integrates).
const NT: usize = 2;
/// Hold inputs at one end of a step.
pub const NW: usize = 2 * NT;
/// The augmented matrix: the state and four integrators per track input.
const NA: usize = NQ + 4 * NT;

/// The hold input at one end of a step: [η₁, η₂, η̇₁, η̇₂] (m, m/s).
pub type HoldInput = [f64; NW];

/// G₀, G₁: from the hold input at either end of a step to the state at its end.
pub type HoldMatrix = SMatrix<f64, NQ, NW>;

/// The coordinates the model integrates: q − q_s = T z.
#[derive(Debug, Clone, PartialEq)]
pub struct Basis {
    /// q = T z.
    pub t: StateMatrix,
    /// z = T⁻¹ q.
    pub t_inv: StateMatrix,
    /// Whether T block-diagonalises A (else T = I and the step is dense).
    pub modal: bool,
}

impl Basis {
    /// The real modal basis of `a`, or the identity if `a` has none usable.
    pub fn new(a: &StateMatrix) -> Self {
        modal_basis(a).unwrap_or_else(|| Basis {
            t: StateMatrix::identity(),
            t_inv: StateMatrix::identity(),
            modal: false,
        })
    }

    /// z = T⁻¹ x.
    pub fn to_modal(&self, x: &SVector<f64, NQ>) -> [f64; NQ] {
        if self.modal {
            (self.t_inv * x).into()
        } else {
            (*x).into()
        }
    }

    /// x = T z.
    pub fn from_modal(&self, z: &[f64; NQ]) -> SVector<f64, NQ> {
        let z = SVector::<f64, NQ>::from(*z);
        if self.modal {
            self.t * z
        } else {
            z
        }
    }
}

/// |c| by `libm::hypot`: `Complex::norm` calls the platform's `hypot`, which differs
/// by an ulp between C libraries (glibc 2.31 / 2.36, Windows) and would make the modal
/// basis, and so every output, depend on the machine the FMU runs on.
pub fn modulus(c: Complex<f64>) -> f64 {
    libm::hypot(c.re, c.im)
}

/// Eigenvector of `a` for the eigenvalue `lambda` by inverse iteration (complex LU).
fn eigenvector(a: &StateMatrix, lambda: Complex<f64>, start: usize) -> Option<SVector<Complex<f64>, NQ>> {
    // A tiny shift keeps the LU regular; convergence per iteration is |shift| / gap.
    let scale = modulus(lambda).max(1e-300);
    let mu = lambda + Complex::new(1e-15 * scale, 1e-15 * scale);
    let mut m: SMatrix<Complex<f64>, NQ, NQ> = a.map(|x| Complex::new(x, 0.0));
    for i in 0..NQ {
        m[(i, i)] -= mu;
    }
    let lu = m.lu();
    // Different start vectors for different eigenvalues (a double eigenvalue with two
    // eigenvectors must not give the same vector twice).
    let mut x = SVector::<Complex<f64>, NQ>::from_fn(|i, _| {
        Complex::new(1.0 + 0.37 * ((i * (start + 3)) % 7) as f64, 0.1 * i as f64)
    });
    for _ in 0..4 {
        x = lu.solve(&x)?;
        let n = x.norm();
        if !(n.is_finite() && n > 0.0) {
            return None;
        }
        x /= Complex::new(n, 0.0);
    }
    // Rotate the phase so that the largest component is real: Re v and Im v are then
    // as far from parallel as the vector allows.
    let k = (0..NQ).max_by(|&i, &j| modulus(x[i]).total_cmp(&modulus(x[j])))?;
    let ph = x[k] / Complex::new(modulus(x[k]), 0.0);
    Some(x.map(|c| c / ph))
}

fn modal_basis(a_orig: &StateMatrix) -> Option<Basis> {
    if !a_orig.iter().all(|x| x.is_finite()) {
        return None;
    }
    // Balance positions against velocities first (A's stiffness block is ~1e7, its
    // identity block 1): with D = diag(1, s), the eigenvectors of D⁻¹ A D come out
    // far more accurately, and T = D T̃.
    let half = NQ / 2;
    let kmax =
        (half..NQ).flat_map(|i| (0..half).map(move |j| (i, j))).map(|(i, j)| a_orig[(i, j)].abs()).fold(0.0, f64::max);
    let s = if kmax > 0.0 { kmax.sqrt() } else { 1.0 };
    let d = SVector::<f64, NQ>::from_fn(|i, _| if i < half { 1.0 } else { s });
    let a = &StateMatrix::from_fn(|i, j| a_orig[(i, j)] * d[j] / d[i]);
    let ev = a.complex_eigenvalues();
    let mut pairs: Vec<Complex<f64>> = ev.iter().copied().filter(|l| l.im > 0.0).collect();
    let mut reals: Vec<f64> = ev.iter().filter(|l| l.im == 0.0).map(|l| l.re).collect();
    if 2 * pairs.len() + reals.len() != NQ || reals.len() % 2 != 0 {
        return None;
    }
    pairs.sort_by(|x, y| modulus(*x).total_cmp(&modulus(*y)));
    reals.sort_by(|x, y| x.total_cmp(y));
    let mut t = StateMatrix::zeros();
    let mut col = 0;
    for (k, l) in pairs.iter().enumerate() {
        let v = eigenvector(a, *l, k)?;
        for i in 0..NQ {
            t[(i, col)] = v[i].re;
            t[(i, col + 1)] = v[i].im;
        }
        col += 2;
    }
    for (k, l) in reals.iter().enumerate() {
        let v = eigenvector(a, Complex::new(*l, 0.0), pairs.len() + k)?;
        for i in 0..NQ {
            t[(i, col)] = v[i].re;
        }
        col += 1;
    }
    let t_inv = t.try_inverse()?;
    let (t, t_inv) = (StateMatrix::from_fn(|i, j| d[i] * t[(i, j)]), StateMatrix::from_fn(|i, j| t_inv[(i, j)] / d[j]));
    // Condition number (1-norm estimate from both factors) and block-diagonality of
    // T⁻¹ A T: anything doubtful takes the dense step.
    let norm1 = |m: &StateMatrix| (0..NQ).map(|j| m.column(j).iter().map(|x| x.abs()).sum::<f64>()).fold(0.0, f64::max);
    let cond = norm1(&t) * norm1(&t_inv);
    if !(cond.is_finite() && cond < 1e8) {
        return None;
    }
    let am = t_inv * a_orig * t;
    let scale = a.amax();
    for i in 0..NQ {
        for j in 0..NQ {
            if i / 2 != j / 2 && am[(i, j)].abs() > 1e-9 * scale {
                return None;
            }
        }
    }
    Some(Basis { t, t_inv, modal: true })
}

/// The discretisation for one step size, in the coordinates of a [`Basis`].
#[derive(Debug, Clone, PartialEq)]
pub struct Discrete {
    /// Step, s.
    pub h: f64,
    /// Modal: ξ'ᵢ = pd[i] ξᵢ + po[i] ξ_{i^1} + Σ_m gx[m][i] w[m].
    pd: [f64; NQ],
    po: [f64; NQ],
    /// G_ξ = Φ G₁ + G₀, by input.
    gx: [[f64; NQ]; NW],
    /// G₁, by input: z = ξ + G₁ w.
    g1: [[f64; NQ]; NW],
    /// Dense fallback: the full Φ (T = I).
    dense: Option<Box<StateMatrix>>,
}

impl Discrete {
    /// Φ, G₀, G₁ in the original coordinates (the 20×20 matrix exponential), for the
    /// track columns of `b` (η₁, η₂).
    pub fn matrices(a: &StateMatrix, b: &InputMatrix, h: f64) -> (StateMatrix, HoldMatrix, HoldMatrix) {
        let mut m = SMatrix::<f64, NA, NA>::zeros();
        m.fixed_view_mut::<NQ, NQ>(0, 0).copy_from(&(a * h));
        m.fixed_view_mut::<NQ, NT>(0, NQ).copy_from(&(b.fixed_view::<NQ, NT>(0, 0) * h));
        for k in 0..3 {
            for i in 0..NT {
                m[(NQ + k * NT + i, NQ + (k + 1) * NT + i)] = 1.0;
            }
        }
        let e = m.exp();
        let phi = e.fixed_view::<NQ, NQ>(0, 0).into_owned();
        // P_k = k! E₁ₖ.
        let p = |k: usize, f: f64| e.fixed_view::<NQ, NT>(0, NQ + k * NT).into_owned() * f;
        let (p0, p1, p2, p3) = (p(0, 1.0), p(1, 1.0), p(2, 2.0), p(3, 6.0));
        let mut g0 = HoldMatrix::zeros();
        let mut g1 = HoldMatrix::zeros();
        g0.fixed_view_mut::<NQ, NT>(0, 0).copy_from(&(p0 - p2 * 3.0 + p3 * 2.0));
        g0.fixed_view_mut::<NQ, NT>(0, NT).copy_from(&((p1 - p2 * 2.0 + p3) * h));
        g1.fixed_view_mut::<NQ, NT>(0, 0).copy_from(&(p2 * 3.0 - p3 * 2.0));
        g1.fixed_view_mut::<NQ, NT>(0, NT).copy_from(&((p3 - p2) * h));
        (phi, g0, g1)
    }

    pub fn new(a: &StateMatrix, b: &InputMatrix, basis: &Basis, h: f64) -> Self {
        let (phi, g0, g1) = Self::matrices(a, b, h);
        let (phi_m, g0, g1) =
            if basis.modal { (basis.t_inv * phi * basis.t, basis.t_inv * g0, basis.t_inv * g1) } else { (phi, g0, g1) };
        let mut d = Discrete { h, pd: [0.0; NQ], po: [0.0; NQ], gx: [[0.0; NQ]; NW], g1: [[0.0; NQ]; NW], dense: None };
        for i in 0..NQ {
            d.pd[i] = phi_m[(i, i)];
            d.po[i] = phi_m[(i, i ^ 1)];
            for m in 0..NW {
                d.g1[m][i] = g1[(i, m)];
            }
        }
        // Modal: T⁻¹ Φ T is block diagonal up to rounding, its off-block part (checked
        // on A by the basis) is dropped, in the step and in G_ξ alike (the ξ step is
        // then exactly the z step with the Φ it uses).
        let phi_used = if basis.modal {
            StateMatrix::from_fn(|i, j| {
                if j == i {
                    d.pd[i]
                } else if j == (i ^ 1) {
                    d.po[i]
                } else {
                    0.0
                }
            })
        } else {
            phi_m
        };
        let gx = phi_used * g1 + g0;
        for i in 0..NQ {
            for m in 0..NW {
                d.gx[m][i] = gx[(i, m)];
            }
        }
        if !basis.modal {
            d.dense = Some(Box::new(phi_m));
        }
        d
    }

    /// G₁ by input (entry m: the state at the step end per unit of w[m] there).
    pub fn g1(&self) -> &[[f64; NQ]; NW] {
        &self.g1
    }

    /// z = ξ + G₁ w: the true state from ξ and the hold input it is relative to.
    #[inline]
    pub fn to_true(&self, xi: &[f64; NQ], w: &HoldInput) -> [f64; NQ] {
        let p = g1_times(&self.g1, w);
        std::array::from_fn(|i| xi[i] + p[i])
    }

    /// ξ = z − G₁ w.
    #[inline]
    pub fn from_true(&self, z: &[f64; NQ], w: &HoldInput) -> [f64; NQ] {
        let p = g1_times(&self.g1, w);
        std::array::from_fn(|i| z[i] - p[i])
    }

    /// ξ ← ξ(t+h) (see [`Discrete::step`]).
    #[inline(always)]
    pub fn step_in_place(&self, xi: &mut [f64; NQ], w: &HoldInput) {
        #[cfg(target_arch = "x86_64")]
        if self.dense.is_none() {
            self.step_sse2(xi, w);
            return;
        }
        *xi = self.step(xi, w);
    }

    /// The modal step with one SSE2 register per 2×2 block (SSE2 is part of x86-64,
    /// so no feature detection). Each lane computes the scalar expression of
    /// [`Discrete::step`] in the same order, without fused operations: the same bits.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn step_sse2(&self, xi: &mut [f64; NQ], w: &HoldInput) {
        use std::arch::x86_64::*;
        // SAFETY: loads and stores of two f64 at index i ≤ NQ − 2 of arrays of NQ
        // f64 (and of w, NW = 4); SSE2 is always present on x86-64.
        unsafe {
            let mut z: [__m128d; NQ / 2] = std::array::from_fn(|k| _mm_loadu_pd(xi.as_ptr().add(2 * k)));
            self.step_regs(&mut z, _mm_loadu_pd(w.as_ptr()), _mm_loadu_pd(w.as_ptr().add(2)));
            for (k, r) in z.iter().enumerate() {
                _mm_storeu_pd(xi.as_mut_ptr().add(2 * k), *r);
            }
        }
    }

    /// [`Discrete::step_sse2`] on ξ held in registers (block k: (ξ₂ₖ, ξ₂ₖ₊₁)), the hold
    /// input as (w₀, w₁), (w₂, w₃). Modal only (the caller checks [`Discrete::is_modal`]).
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    pub fn step_regs(
        &self,
        xi: &mut [std::arch::x86_64::__m128d; NQ / 2],
        w01: std::arch::x86_64::__m128d,
        w23: std::arch::x86_64::__m128d,
    ) {
        use std::arch::x86_64::*;
        // SAFETY: every load is of two f64 at index i ≤ NQ − 2 of arrays of NQ f64;
        // SSE2 is always present on x86-64.
        unsafe {
            let (w0, w1) = (_mm_unpacklo_pd(w01, w01), _mm_unpackhi_pd(w01, w01));
            let (w2, w3) = (_mm_unpacklo_pd(w23, w23), _mm_unpackhi_pd(w23, w23));
            let ld = |a: &[f64; NQ], i: usize| _mm_loadu_pd(a.as_ptr().add(i));
            for (k, zz) in xi.iter_mut().enumerate() {
                let i = 2 * k;
                let zs = _mm_shuffle_pd::<0b01>(*zz, *zz);
                let a = _mm_add_pd(_mm_mul_pd(ld(&self.pd, i), *zz), _mm_mul_pd(ld(&self.po, i), zs));
                let b = _mm_add_pd(_mm_mul_pd(ld(&self.gx[0], i), w0), _mm_mul_pd(ld(&self.gx[1], i), w1));
                let c = _mm_add_pd(_mm_mul_pd(ld(&self.gx[2], i), w2), _mm_mul_pd(ld(&self.gx[3], i), w3));
                *zz = _mm_add_pd(_mm_add_pd(a, b), c);
            }
        }
    }

    /// Whether the step is the modal one (else the dense fallback).
    #[inline(always)]
    pub fn is_modal(&self) -> bool {
        self.dense.is_none()
    }

    /// ξ(t+h) from ξ(t) and the hold input at the start of the step.
    #[inline]
    pub fn step(&self, xi: &[f64; NQ], w: &HoldInput) -> [f64; NQ] {
        let mut out = [0.0; NQ];
        let g = &self.gx;
        match &self.dense {
            None => {
                for i in 0..NQ {
                    out[i] = self.pd[i] * xi[i]
                        + self.po[i] * xi[i ^ 1]
                        + (g[0][i] * w[0] + g[1][i] * w[1])
                        + (g[2][i] * w[2] + g[3][i] * w[3]);
                }
            }
            Some(phi) => {
                let q = **phi * SVector::<f64, NQ>::from(*xi);
                for i in 0..NQ {
                    out[i] = q[i] + (g[0][i] * w[0] + g[1][i] * w[1]) + (g[2][i] * w[2] + g[3][i] * w[3]);
                }
            }
        }
        out
    }

    /// One step of the true state: z(t+h) from z(t) and the hold inputs at both ends
    /// (through ξ; for checks and one-off steps).
    pub fn step_true(&self, z: &[f64; NQ], w0: &HoldInput, w1: &HoldInput) -> [f64; NQ] {
        self.to_true(&self.step(&self.from_true(z, w0), w0), w1)
    }
}

/// G₁ w, the part of the true state z = ξ + G₁ w that ξ leaves out (G₁ by input, as
/// [`Discrete::g1`] gives it).
#[inline]
pub fn g1_times(g: &[[f64; NQ]; NW], w: &HoldInput) -> [f64; NQ] {
    std::array::from_fn(|i| (g[0][i] * w[0] + g[1][i] * w[1]) + (g[2][i] * w[2] + g[3][i] * w[3]))
}

/// The system matrices, their basis and the discretisations in use, by step size: a
/// fixed-step master needs one (two with a shorter last step). Rebuilt when A or B
/// change (a tunable parameter).
#[derive(Debug, Clone)]
pub struct System {
    pub a: StateMatrix,
    pub b: InputMatrix,
    pub basis: Basis,
    entries: Vec<Discrete>,
}

/// How many discretisations to keep (a master alternating among more step sizes
/// just recomputes; each costs one 20×20 matrix exponential).
const CACHE_SIZE: usize = 4;

impl System {
    pub fn new(a: StateMatrix, b: InputMatrix) -> Self {
        let basis = Basis::new(&a);
        System { a, b, basis, entries: Vec::with_capacity(CACHE_SIZE) }
    }

    /// The discretisation for step `h`, computed on first use.
    #[inline]
    pub fn get(&mut self, h: f64) -> &Discrete {
        if let Some(i) = self.entries.iter().position(|d| d.h.to_bits() == h.to_bits()) {
            return &self.entries[i];
        }
        if self.entries.len() == CACHE_SIZE {
            self.entries.remove(0);
        }
        self.entries.push(Discrete::new(&self.a, &self.b, &self.basis, h));
        self.entries.last().unwrap()
    }

    /// How many discretisations are cached.
    pub fn cached(&self) -> usize {
        self.entries.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::{Bogie, NU};

    fn hold(w: &HoldInput) -> SVector<f64, NW> {
        SVector::<f64, NW>::from(*w)
    }

    fn check(b: &Bogie) {
        let (a, bm) = b.state_space();
        let basis = Basis::new(&a);
        assert!(basis.modal, "{b:?}: no modal basis");
        for h in [1.0 / 2048.0, 1e-3, 0.05] {
            let d = Discrete::new(&a, &bm, &basis, h);
            let (phi, g0, g1) = Discrete::matrices(&a, &bm, h);
            // One step from a few states and inputs, against the dense formula.
            for k in 0..4 {
                let x = SVector::<f64, NQ>::from_fn(|i, _| {
                    ((i * 7 + k * 3) % 5) as f64 * 1e-3 - 2e-3 + if i >= 6 { 0.01 * (i as f64) } else { 0.0 }
                });
                let w0 = [1e-3 * k as f64, -2e-3, 3e-2, 0.5e-2 * k as f64];
                let w1 = [3e-3, 0.5e-3 * k as f64, -1e-2, 2e-2];
                let dense = phi * x + g0 * hold(&w0) + g1 * hold(&w1);
                let xi = d.from_true(&basis.to_modal(&x), &w0);
                let next = d.step(&xi, &w0);
                let mut next2 = xi;
                d.step_in_place(&mut next2, &w0);
                assert_eq!(next.map(f64::to_bits), next2.map(f64::to_bits));
                let back = basis.from_modal(&d.to_true(&next, &w1));
                let err = (back - dense).amax() / dense.amax();
                assert!(err < 1e-11, "{b:?} h = {h}: modal step differs from dense by {err:e}");
            }
        }
    }

    #[test]
    fn modal_step_equals_dense_step() {
        check(&Bogie::NOMINAL);
        for (d1, d2) in [(0.5, 0.0), (0.0, 0.9), (1.0, 1.0), (0.7, 0.3)] {
            check(&Bogie { d1, d2, ..Bogie::NOMINAL });
        }
    }

    #[test]
    fn dense_fallback_is_exact() {
        let b = Bogie::NOMINAL;
        let (a, bm) = b.state_space();
        let basis = Basis { t: StateMatrix::identity(), t_inv: StateMatrix::identity(), modal: false };
        let h = 1.0 / 2048.0;
        let d = Discrete::new(&a, &bm, &basis, h);
        let (phi, g0, g1) = Discrete::matrices(&a, &bm, h);
        let x = SVector::<f64, NQ>::from_fn(|i, _| i as f64 * 1e-3);
        let (w0, w1) = ([1e-3, 2e-3, 3e-2, 4e-2], [2e-3, 1e-3, -3e-2, 1e-2]);
        let dense = phi * x + g0 * hold(&w0) + g1 * hold(&w1);
        let z = d.step_true(&basis.to_modal(&x), &w0, &w1);
        let err = (basis.from_modal(&z) - dense).amax() / dense.amax();
        assert!(err <= 1e-14, "{err:e}");
    }

    /// The hold is what it claims: with u̇ = 0 and u₀ = u₁ the zero-order hold, with
    /// the chord as both slopes the first-order hold (both from the classical 18×18
    /// exponential), and a cubic input exactly (against the exponential of the system
    /// driven by the chain of integrators that generates the cubic).
    #[test]
    fn hermite_hold_reduces_to_zoh_and_foh_and_is_exact_for_cubics() {
        let (a, bm) = Bogie { d1: 0.4, ..Bogie::NOMINAL }.state_space();
        let h = 1.0 / 2048.0;
        let (phi, g0, g1) = Discrete::matrices(&a, &bm, h);
        // Classical FOH: exp([[A h, B h, 0], [0, 0, I h], [0, 0, 0]]).
        const N18: usize = NQ + 2 * NU;
        let mut m = SMatrix::<f64, N18, N18>::zeros();
        m.fixed_view_mut::<NQ, NQ>(0, 0).copy_from(&(a * h));
        m.fixed_view_mut::<NQ, NU>(0, NQ).copy_from(&(bm * h));
        for i in 0..NU {
            m[(NQ + i, NQ + NU + i)] = h;
        }
        let e = m.exp();
        let gam1 = e.fixed_view::<NQ, NU>(0, NQ + NU).into_owned() / h;
        let gam0 = e.fixed_view::<NQ, NU>(0, NQ).into_owned() - gam1;
        let x = SVector::<f64, NQ>::from_fn(|i, _| (i as f64 - 5.0) * 1e-3);
        let (u0, u1) = ([1e-3, -2e-3], [4e-3, 0.5e-3]);
        let slope = [(u1[0] - u0[0]) / h, (u1[1] - u0[1]) / h];
        let u3 = |u: [f64; 2]| SVector::<f64, NU>::new(u[0], u[1], 0.0);
        let foh = phi * x + gam0 * u3(u0) + gam1 * u3(u1);
        let herm =
            phi * x + g0 * hold(&[u0[0], u0[1], slope[0], slope[1]]) + g1 * hold(&[u1[0], u1[1], slope[0], slope[1]]);
        let err = (foh - herm).amax() / (foh - phi * x).amax();
        assert!(err <= 1e-12, "FOH: {err:e}");
        let zoh = phi * x + (gam0 + gam1) * u3(u0);
        let herm = phi * x + (g0 + g1) * hold(&[u0[0], u0[1], 0.0, 0.0]);
        let err = (zoh - herm).amax() / (zoh - phi * x).amax();
        assert!(err <= 1e-12, "ZOH: {err:e}");
        // u_i(τ) = c₀ + c₁ τ + c₂ τ² + c₃ τ³: the state [q, u, u̇, ü, u⃛] in real time,
        // one 20×20 exponential with the integrators scaled by h.
        let c = [[1e-3, 2.0, -300.0, 4e5], [-2e-3, -1.0, 500.0, -2e5]];
        let u = |k: usize, t: f64| c[k][0] + c[k][1] * t + c[k][2] * t * t + c[k][3] * t * t * t;
        let du = |k: usize, t: f64| c[k][1] + 2.0 * c[k][2] * t + 3.0 * c[k][3] * t * t;
        let mut m = SMatrix::<f64, NA, NA>::zeros();
        m.fixed_view_mut::<NQ, NQ>(0, 0).copy_from(&(a * h));
        m.fixed_view_mut::<NQ, 2>(0, NQ).copy_from(&(bm.fixed_view::<NQ, 2>(0, 0) * h));
        for k in 0..3 {
            for i in 0..2 {
                m[(NQ + 2 * k + i, NQ + 2 * (k + 1) + i)] = h;
            }
        }
        let e = m.exp();
        let mut x0 = SVector::<f64, NA>::zeros();
        x0.fixed_rows_mut::<NQ>(0).copy_from(&x);
        for i in 0..2 {
            x0[NQ + i] = c[i][0];
            x0[NQ + 2 + i] = c[i][1];
            x0[NQ + 4 + i] = 2.0 * c[i][2];
            x0[NQ + 6 + i] = 6.0 * c[i][3];
        }
        let exact = (e * x0).fixed_rows::<NQ>(0).into_owned();
        let herm = phi * x
            + g0 * hold(&[u(0, 0.0), u(1, 0.0), du(0, 0.0), du(1, 0.0)])
            + g1 * hold(&[u(0, h), u(1, h), du(0, h), du(1, h)]);
        let err = (exact - herm).amax() / (exact - phi * x).amax();
        assert!(err < 1e-10, "cubic input: {err:e}");
    }
}
