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

use crate::dynamics::{Input, InputMatrix, State, StateMatrix, NQ, NU};
use nalgebra::SMatrix;

const NA: usize = NQ + 2 * NU;

#[derive(Debug, Clone, PartialEq)]
pub struct Discrete {
    /// Step, s.
    pub h: f64,
    pub phi: StateMatrix,
    pub gamma0: InputMatrix,
    pub gamma1: InputMatrix,
}

impl Discrete {
    pub fn new(a: &StateMatrix, b: &InputMatrix, h: f64) -> Self {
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
        Discrete { h, phi, gamma0: e12 - gamma1, gamma1 }
    }

    /// q(t+h) from q(t), u(t), u(t+h).
    #[inline]
    pub fn step(&self, q: &State, u0: &Input, u1: &Input) -> State {
        self.phi * q + self.gamma0 * u0 + self.gamma1 * u1
    }
}

/// The discretisations in use, by step size: a fixed-step master needs one (two with
/// a shorter last step). Cleared when A or B change (a tunable parameter).
#[derive(Debug, Clone, Default)]
pub struct Cache {
    entries: Vec<Discrete>,
}

/// How many discretisations to keep (a master alternating among more step sizes
/// just recomputes; each costs one 18×18 matrix exponential).
const CACHE_SIZE: usize = 4;

impl Cache {
    pub fn clear(&mut self) {
        self.entries.clear();
    }

    /// The discretisation for step `h`, computed on first use.
    pub fn get(&mut self, a: &StateMatrix, b: &InputMatrix, h: f64) -> &Discrete {
        if let Some(i) = self.entries.iter().position(|d| d.h.to_bits() == h.to_bits()) {
            return &self.entries[i];
        }
        if self.entries.len() == CACHE_SIZE {
            self.entries.remove(0);
        }
        self.entries.push(Discrete::new(a, b, h));
        self.entries.last().unwrap()
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}
