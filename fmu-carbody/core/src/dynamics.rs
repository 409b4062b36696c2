//! The carbody's equations of motion (docs/vehicle.md, "Carbody").
//!
//! Coordinates, z down as in BogieTrack: z_c, the bounce of the carbody's centre from
//! the position where the secondary springs and the bogies are unloaded, m; θ_c, its
//! pitch, rad, positive when the front end goes down. The carbody's points above the
//! pivots are at z_c ± a_c θ_c (front +, rear −). The secondary suspension of each bogie,
//! k_s and c_s (both air springs, both dampers), acts between that point and the
//! bogie's bounce z_b:
//!
//! F_f = k_s (z_c + a_c θ_c − z_bf) + c_s (ż_c + a_c θ̇_c − ż_bf)
//! F_r = k_s (z_c − a_c θ_c − z_br) + c_s (ż_c − a_c θ̇_c − ż_br)
//!
//! F_f and F_r push the bogies down (BogieTrack's input F_s) and the carbody up:
//!
//! m_c z̈_c = m_c g − F_f − F_r
//! J_c θ̈_c = a_c (F_r − F_f)
//!
//! At rest on still bogies F_f = F_r = m_c g / 2, the static load.

use nalgebra::{SMatrix, SVector};

/// The state x = [z_c, θ_c, ż_c, θ̇_c] and the bogie coordinates of the step,
/// [ζ_f, ζ_r] (their bounce, ramped with their held velocities): 6 values.
pub const NS: usize = 6;
/// The held inputs: [v_bf, v_br, g].
pub const NU: usize = 3;

pub type StateMatrix = SMatrix<f64, NS, NS>;
pub type InputMatrix = SMatrix<f64, NS, NU>;
pub type State = SVector<f64, NS>;

/// The parameters the equations use (checked by [`crate::CarBody::new`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Carbody {
    /// Mass, kg.
    pub m_c: f64,
    /// Pitch moment of inertia, kg·m².
    pub j_c: f64,
    /// Half the distance between the pivots, m.
    pub a_c: f64,
    /// Secondary stiffness per bogie, N/m.
    pub k_s: f64,
    /// Secondary damping per bogie, N·s/m.
    pub c_s: f64,
}

impl Carbody {
    /// The secondary forces [F_f, F_r] on the bogies (down positive), N, for the
    /// carbody state `x` = [z_c, θ_c, ż_c, θ̇_c] and the bogies' bounce and velocity.
    pub fn forces(&self, x: &[f64; 4], zb: [f64; 2], vb: [f64; 2]) -> [f64; 2] {
        let (z, th, v, w) = (x[0], x[1], x[2], x[3]);
        let a = self.a_c;
        [
            self.k_s * (z + a * th - zb[0]) + self.c_s * (v + a * w - vb[0]),
            self.k_s * (z - a * th - zb[1]) + self.c_s * (v - a * w - vb[1]),
        ]
    }

    /// [z̈_c, θ̈_c] under the secondary forces `f` and gravity `g`.
    pub fn accelerations(&self, f: [f64; 2], g: f64) -> [f64; 2] {
        [g - (f[0] + f[1]) / self.m_c, self.a_c * (f[1] - f[0]) / self.j_c]
    }

    /// The static load on each bogie, m_c g / 2, N.
    pub fn static_load(&self, g: f64) -> f64 {
        self.m_c * g / 2.0
    }

    /// The static equilibrium on bogies at bounce `zb` moving at `vb` (the dampers
    /// unloaded too): [z_c, θ_c, ż_c, θ̇_c] with F_f = F_r = m_c g / 2.
    pub fn equilibrium(&self, zb: [f64; 2], vb: [f64; 2], g: f64) -> [f64; 4] {
        let sag = self.static_load(g) / self.k_s;
        let a2 = 2.0 * self.a_c;
        [0.5 * (zb[0] + zb[1]) + sag, (zb[0] - zb[1]) / a2, 0.5 * (vb[0] + vb[1]), (vb[0] - vb[1]) / a2]
    }

    /// The state-space form ṡ = A s + B u over a step, with s = [z_c, θ_c, ż_c, θ̇_c,
    /// ζ_f, ζ_r] and u = [v_bf, v_br, g]: the bogies' bounce ζ runs at their held
    /// velocities (ζ̇ = v_b), so the springs see z_b ramped over the step.
    pub fn state_space(&self) -> (StateMatrix, InputMatrix) {
        let (m, j, a, k, c) = (self.m_c, self.j_c, self.a_c, self.k_s, self.c_s);
        let mut aa = StateMatrix::zeros();
        let mut bb = InputMatrix::zeros();
        aa[(0, 2)] = 1.0;
        aa[(1, 3)] = 1.0;
        // m z̈ = m g − F_f − F_r: F_f + F_r = 2k z − k(ζ_f + ζ_r) + 2c ż − c(v_f + v_r).
        aa[(2, 0)] = -2.0 * k / m;
        aa[(2, 2)] = -2.0 * c / m;
        aa[(2, 4)] = k / m;
        aa[(2, 5)] = k / m;
        bb[(2, 0)] = c / m;
        bb[(2, 1)] = c / m;
        bb[(2, 2)] = 1.0;
        // J θ̈ = a (F_r − F_f): F_r − F_f = −2k a θ − k(ζ_r − ζ_f) − 2c a θ̇ − c(v_r − v_f).
        aa[(3, 1)] = -2.0 * k * a * a / j;
        aa[(3, 3)] = -2.0 * c * a * a / j;
        aa[(3, 4)] = k * a / j;
        aa[(3, 5)] = -k * a / j;
        bb[(3, 0)] = c * a / j;
        bb[(3, 1)] = -c * a / j;
        // ζ̇ = v_b.
        bb[(4, 0)] = 1.0;
        bb[(5, 1)] = 1.0;
        (aa, bb)
    }
}

/// The exact discretisation of ṡ = A s + B u over a step h with u held: s(t + h) =
/// Φ s(t) + Γ u, from the exponential of the augmented matrix [[A h, B h], [0, 0]].
pub fn discretise(a: &StateMatrix, b: &InputMatrix, h: f64) -> (StateMatrix, InputMatrix) {
    let mut m = SMatrix::<f64, { NS + NU }, { NS + NU }>::zeros();
    m.fixed_view_mut::<NS, NS>(0, 0).copy_from(&(a * h));
    m.fixed_view_mut::<NS, NU>(0, NS).copy_from(&(b * h));
    let e = m.exp();
    (e.fixed_view::<NS, NS>(0, 0).into_owned(), e.fixed_view::<NS, NU>(0, NS).into_owned())
}
