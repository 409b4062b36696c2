//! Exact discretisation of q̇ = A q + B u over a step h with a first-order hold on u
//! (u linear between the step's end points):
//!
//! ```text
//! q(t+h) = Φ q(t) + Γ₀ u(t) + Γ₁ u(t+h),
//! exp([[A h, B h, 0], [0, 0, I h], [0, 0, 0]]) = [[Φ, E₁₂, E₁₃], …],
//! Γ₁ = E₁₃ / h,   Γ₀ = E₁₂ − Γ₁
//! ```
//! (the augmented system carries u and its constant slope (u(t+h) − u(t))/h). With
//! u held constant (u(t+h) = u(t)) this is the zero-order hold. No truncation error:
//! the only approximation is the hold on the input itself.
//!
//! **Modal form (the fast step).** A has six complex-conjugate eigenvalue pairs
//! σ ± iω (every mode of the bogie is underdamped). With the real eigenvector basis
//! T = [Re v₁, Im v₁, …] (q = T z), T⁻¹ A T is block diagonal with 2×2 blocks
//! [[σ, ω], [−ω, σ]], and so is T⁻¹ Φ T. The step in modal coordinates costs two
//! multiplications per state plus one per state and track input (η₁, η₂ at both ends
//! of the step): 72 instead of 12·12 + 2·12·3 = 216, and it is what [`Discrete::step`]
//! does. Φ, Γ₀, Γ₁ still come from the 18×18 matrix exponential above, transformed
//! once per step size; the basis is checked (eigen-residual, condition, the
//! off-block part of T⁻¹ Φ T) and, should a parameter set ever give a defective or
//! ill-conditioned basis, the model falls back to the dense step in the original
//! coordinates (T = I), with the same interface.

use crate::dynamics::{InputMatrix, StateMatrix, NQ, NU};
use nalgebra::{Complex, SMatrix, SVector};

const NA: usize = NQ + 2 * NU;

/// The track inputs of one step: [η₁(t), η₂(t), η₁(t+h), η₂(t+h)]. (The third input
/// of the model, F_s, does not drive the deviation system the FMU integrates.)
pub type StepInput = [f64; 4];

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
        modal_basis(a).unwrap_or_else(|| Basis { t: StateMatrix::identity(), t_inv: StateMatrix::identity(), modal: false })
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

/// Eigenvector of `a` for the eigenvalue `lambda` by inverse iteration (complex LU).
fn eigenvector(a: &StateMatrix, lambda: Complex<f64>, start: usize) -> Option<SVector<Complex<f64>, NQ>> {
    // A tiny shift keeps the LU regular; convergence per iteration is |shift| / gap.
    let scale = lambda.norm().max(1e-300);
    let mu = lambda + Complex::new(1e-15 * scale, 1e-15 * scale);
    let mut m: SMatrix<Complex<f64>, NQ, NQ> = a.map(|x| Complex::new(x, 0.0));
    for i in 0..NQ {
        m[(i, i)] -= mu;
    }
    let lu = m.lu();
    // Different start vectors for different eigenvalues (a double eigenvalue with two
    // eigenvectors must not give the same vector twice).
    let mut x = SVector::<Complex<f64>, NQ>::from_fn(|i, _| Complex::new(1.0 + 0.37 * ((i * (start + 3)) % 7) as f64, 0.1 * i as f64));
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
    let k = (0..NQ).max_by(|&i, &j| x[i].norm().total_cmp(&x[j].norm()))?;
    let ph = x[k] / Complex::new(x[k].norm(), 0.0);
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
    let kmax = (half..NQ).flat_map(|i| (0..half).map(move |j| (i, j))).map(|(i, j)| a_orig[(i, j)].abs()).fold(0.0, f64::max);
    let s = if kmax > 0.0 { kmax.sqrt() } else { 1.0 };
    let d = SVector::<f64, NQ>::from_fn(|i, _| if i < half { 1.0 } else { s });
    let a = &StateMatrix::from_fn(|i, j| a_orig[(i, j)] * d[j] / d[i]);
    let ev = a.complex_eigenvalues();
    let mut pairs: Vec<Complex<f64>> = ev.iter().copied().filter(|l| l.im > 0.0).collect();
    let mut reals: Vec<f64> = ev.iter().filter(|l| l.im == 0.0).map(|l| l.re).collect();
    if 2 * pairs.len() + reals.len() != NQ || reals.len() % 2 != 0 {
        return None;
    }
    pairs.sort_by(|x, y| x.norm().total_cmp(&y.norm()));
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
    /// Modal: z'ᵢ = pd[i] zᵢ + po[i] z_{i^1} + Σ_m g[m][i] w[m].
    pd: [f64; NQ],
    po: [f64; NQ],
    g: [[f64; NQ]; 4],
    /// Dense fallback: the full Φ (T = I).
    dense: Option<Box<StateMatrix>>,
}

impl Discrete {
    /// Φ, Γ₀, Γ₁ in the original coordinates (the 18×18 matrix exponential).
    pub fn matrices(a: &StateMatrix, b: &InputMatrix, h: f64) -> (StateMatrix, InputMatrix, InputMatrix) {
        let mut m = SMatrix::<f64, NA, NA>::zeros();
        m.fixed_view_mut::<NQ, NQ>(0, 0).copy_from(&(a * h));
        m.fixed_view_mut::<NQ, NU>(0, NQ).copy_from(&(b * h));
        for i in 0..NU {
            m[(NQ + i, NQ + NU + i)] = h;
        }
        let e = m.exp();
        let phi = e.fixed_view::<NQ, NQ>(0, 0).into_owned();
        let e12 = e.fixed_view::<NQ, NU>(0, NQ).into_owned();
        let gamma1 = e.fixed_view::<NQ, NU>(0, NQ + NU).into_owned() / h;
        (phi, e12 - gamma1, gamma1)
    }

    pub fn new(a: &StateMatrix, b: &InputMatrix, basis: &Basis, h: f64) -> Self {
        let (phi, gamma0, gamma1) = Self::matrices(a, b, h);
        let (phi_m, g0, g1) = if basis.modal {
            (basis.t_inv * phi * basis.t, basis.t_inv * gamma0, basis.t_inv * gamma1)
        } else {
            (phi, gamma0, gamma1)
        };
        let mut d = Discrete { h, pd: [0.0; NQ], po: [0.0; NQ], g: [[0.0; NQ]; 4], dense: None };
        for i in 0..NQ {
            d.pd[i] = phi_m[(i, i)];
            d.po[i] = phi_m[(i, i ^ 1)];
            d.g[0][i] = g0[(i, 0)];
            d.g[1][i] = g0[(i, 1)];
            d.g[2][i] = g1[(i, 0)];
            d.g[3][i] = g1[(i, 1)];
        }
        // Modal: T⁻¹ Φ T is block diagonal up to rounding, its off-block part (checked
        // on A by the basis) is dropped.
        if !basis.modal {
            d.dense = Some(Box::new(phi_m));
        }
        d
    }

    /// z ← z(t+h) (see [`Discrete::step`]).
    #[inline(always)]
    pub fn step_in_place(&self, z: &mut [f64; NQ], w: &StepInput) {
        if self.dense.is_none() {
            #[cfg(target_arch = "x86_64")]
            {
                self.step_sse2(z, w);
                return;
            }
            // Pairs (z₂ₖ, z₂ₖ₊₁) of one 2×2 block each.
            #[allow(unreachable_code)]
            for k in 0..NQ / 2 {
                let (i, j) = (2 * k, 2 * k + 1);
                let (a, b) = (z[i], z[j]);
                z[i] = self.pd[i] * a + self.po[i] * b + (self.g[0][i] * w[0] + self.g[1][i] * w[1]) + (self.g[2][i] * w[2] + self.g[3][i] * w[3]);
                z[j] = self.pd[j] * b + self.po[j] * a + (self.g[0][j] * w[0] + self.g[1][j] * w[1]) + (self.g[2][j] * w[2] + self.g[3][j] * w[3]);
            }
        } else {
            *z = self.step(z, w);
        }
    }

    /// The modal step with one SSE2 register per 2×2 block (SSE2 is part of x86-64,
    /// so no feature detection). Each lane computes the scalar expression of
    /// [`Discrete::step`] in the same order, without fused operations: the same bits.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn step_sse2(&self, z: &mut [f64; NQ], w: &StepInput) {
        use std::arch::x86_64::*;
        // SAFETY: every load and store is of two f64 at index i ≤ NQ − 2 of arrays of
        // NQ f64; SSE2 is always present on x86-64.
        unsafe {
            let (w0, w1, w2, w3) = (_mm_set1_pd(w[0]), _mm_set1_pd(w[1]), _mm_set1_pd(w[2]), _mm_set1_pd(w[3]));
            let ld = |a: &[f64; NQ], i: usize| _mm_loadu_pd(a.as_ptr().add(i));
            for k in 0..NQ / 2 {
                let i = 2 * k;
                let zz = ld(z, i);
                let zs = _mm_shuffle_pd::<0b01>(zz, zz);
                let a = _mm_add_pd(_mm_mul_pd(ld(&self.pd, i), zz), _mm_mul_pd(ld(&self.po, i), zs));
                let b = _mm_add_pd(_mm_mul_pd(ld(&self.g[0], i), w0), _mm_mul_pd(ld(&self.g[1], i), w1));
                let c = _mm_add_pd(_mm_mul_pd(ld(&self.g[2], i), w2), _mm_mul_pd(ld(&self.g[3], i), w3));
                _mm_storeu_pd(z.as_mut_ptr().add(i), _mm_add_pd(_mm_add_pd(a, b), c));
            }
        }
    }

    /// z(t+h) from z(t) and the track inputs at both ends of the step.
    #[inline]
    pub fn step(&self, z: &[f64; NQ], w: &StepInput) -> [f64; NQ] {
        let mut out = [0.0; NQ];
        match &self.dense {
            None => {
                for i in 0..NQ {
                    out[i] = self.pd[i] * z[i]
                        + self.po[i] * z[i ^ 1]
                        + (self.g[0][i] * w[0] + self.g[1][i] * w[1])
                        + (self.g[2][i] * w[2] + self.g[3][i] * w[3]);
                }
            }
            Some(phi) => {
                let q = **phi * SVector::<f64, NQ>::from(*z);
                for i in 0..NQ {
                    out[i] = q[i] + (self.g[0][i] * w[0] + self.g[1][i] * w[1]) + (self.g[2][i] * w[2] + self.g[3][i] * w[3]);
                }
            }
        }
        out
    }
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
/// just recomputes; each costs one 18×18 matrix exponential).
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
    use crate::dynamics::Bogie;

    fn check(b: &Bogie) {
        let (a, bm) = b.state_space();
        let basis = Basis::new(&a);
        assert!(basis.modal, "{b:?}: no modal basis");
        for h in [1.0 / 2048.0, 1e-3, 0.05] {
            let d = Discrete::new(&a, &bm, &basis, h);
            let (phi, g0, g1) = Discrete::matrices(&a, &bm, h);
            // One step from a few states and inputs, against the dense formula.
            for k in 0..4 {
                let x = SVector::<f64, NQ>::from_fn(|i, _| ((i * 7 + k * 3) % 5) as f64 * 1e-3 - 2e-3 + if i >= 6 { 0.01 * (i as f64) } else { 0.0 });
                let w = [1e-3 * k as f64, -2e-3, 3e-3, 0.5e-3 * k as f64];
                let u0 = SVector::<f64, NU>::new(w[0], w[1], 0.0);
                let u1 = SVector::<f64, NU>::new(w[2], w[3], 0.0);
                let dense = phi * x + g0 * u0 + g1 * u1;
                let z = d.step(&basis.to_modal(&x), &w);
                let mut z2 = basis.to_modal(&x);
                d.step_in_place(&mut z2, &w);
                assert_eq!(z.map(f64::to_bits), z2.map(f64::to_bits));
                let back = basis.from_modal(&z);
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
        let w = [1e-3, 2e-3, 3e-3, 4e-3];
        let dense = phi * x + g0 * SVector::<f64, NU>::new(w[0], w[1], 0.0) + g1 * SVector::<f64, NU>::new(w[2], w[3], 0.0);
        let z = d.step(&basis.to_modal(&x), &w);
        assert!((basis.from_modal(&z) - dense).amax() <= 1e-15 * dense.amax());
    }
}
