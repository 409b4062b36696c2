//! The 6-DOF bogie–track equations of motion (paper eq. 14–17 as corrected in docs/model.md, "Equations of motion").
//!
//! Generalised coordinates p = [z_b, θ_b, z_w1, z_w2, z_r1, z_r2] (z down, from the
//! unloaded position), inputs u = [η_1, η_2, F_s]:
//!
//! ```text
//! M p̈ + C ṗ + K p = G u,     q = [p, ṗ],     q̇ = A q + B u
//! ```

use crate::variables::start;
use nalgebra::{SMatrix, SVector};

pub const NP: usize = 6;
pub const NQ: usize = 12;
pub const NU: usize = 3;
pub type Mat6 = SMatrix<f64, NP, NP>;
pub type StateMatrix = SMatrix<f64, NQ, NQ>;
pub type InputMatrix = SMatrix<f64, NQ, NU>;
pub type State = SVector<f64, NQ>;
pub type Input = SVector<f64, NU>;

/// Index of each coordinate in p (and of its velocity in q, plus 6).
pub mod idx {
    pub const Z_B: usize = 0;
    pub const THETA_B: usize = 1;
    pub const Z_W1: usize = 2;
    pub const Z_W2: usize = 3;
    pub const Z_R1: usize = 4;
    pub const Z_R2: usize = 5;
    pub const V: usize = 6;
}

/// Table 1 of the paper (Minden–Deutz bogie), per wheel unless said otherwise, and the
/// failure degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bogie {
    /// Bogie frame mass m_b, kg.
    pub m_b: f64,
    /// Bogie pitch inertia J_b, kg m².
    pub j_b: f64,
    /// Wheelset mass m_w, kg.
    pub m_w: f64,
    /// Rail mass under one axle m_r, kg.
    pub m_r: f64,
    /// Half wheelbase a_b, m.
    pub a_b: f64,
    /// Primary stiffness per wheel k_b, N/m.
    pub k_b: f64,
    /// Nominal primary damping per wheel c_b, N s/m.
    pub c_b: f64,
    /// Track stiffness per wheel k_r, N/m.
    pub k_r: f64,
    /// Track damping per wheel c_r, N s/m.
    pub c_r: f64,
    /// Hertz contact stiffness per wheel k_H, N/m.
    pub k_h: f64,
    /// Failure degree of the axle-1 dampers d_1 (c_b1 = (1 − d_1) c_b).
    pub d1: f64,
    /// Failure degree of the axle-2 dampers d_2.
    pub d2: f64,
}

impl Bogie {
    pub const NOMINAL: Bogie = Bogie {
        m_b: start::M_B,
        j_b: start::J_B,
        m_w: start::M_W,
        m_r: start::M_R,
        a_b: start::A_B,
        k_b: start::K_B,
        c_b: start::C_B,
        k_r: start::K_R,
        c_r: start::C_R,
        k_h: start::K_H,
        d1: start::DAMPER1_FAILURE,
        d2: start::DAMPER2_FAILURE,
    };

    /// Damping per wheel of axle 1 and 2, N s/m.
    pub fn c_b1(&self) -> f64 {
        (1.0 - self.d1) * self.c_b
    }
    pub fn c_b2(&self) -> f64 {
        (1.0 - self.d2) * self.c_b
    }

    /// Problems with the values, one message each (empty if valid).
    pub fn validate(&self) -> Vec<String> {
        let mut p = Vec::new();
        let positive = [
            ("m_b", self.m_b, "kg"),
            ("J_b", self.j_b, "kg.m2"),
            ("m_w", self.m_w, "kg"),
            ("m_r", self.m_r, "kg"),
            ("a_b", self.a_b, "m"),
            ("k_b", self.k_b, "N/m"),
            ("k_r", self.k_r, "N/m"),
            ("k_H", self.k_h, "N/m"),
        ];
        for (name, v, unit) in positive {
            if !(v > 0.0 && v.is_finite()) {
                p.push(format!("{name} = {v} {unit} must be positive"));
            }
        }
        for (name, v) in [("c_b", self.c_b), ("c_r", self.c_r)] {
            if !(v >= 0.0 && v.is_finite()) {
                p.push(format!("{name} = {v} N.s/m must not be negative"));
            }
        }
        for (name, v) in [("damper1_failure", self.d1), ("damper2_failure", self.d2)] {
            if !(0.0..=1.0).contains(&v) {
                p.push(format!("{name} = {v} must be in [0, 1]"));
            }
        }
        p
    }

    /// Mass, damping and stiffness matrices and the input matrix G of M p̈ + C ṗ + K p = G u.
    pub fn mck(&self) -> (Mat6, Mat6, Mat6, SMatrix<f64, NP, NU>) {
        let a = self.a_b;
        let (c1, c2) = (2.0 * self.c_b1(), 2.0 * self.c_b2());
        let k = 2.0 * self.k_b;
        let (kh, kr, cr) = (2.0 * self.k_h, 2.0 * self.k_r, 2.0 * self.c_r);
        let m = Mat6::from_diagonal(&SVector::from([self.m_b, self.j_b, self.m_w, self.m_w, self.m_r, self.m_r]));
        #[rustfmt::skip]
        let c = Mat6::from_row_slice(&[
            // z_b          θ_b                 z_w1     z_w2    z_r1 z_r2
            c1 + c2,        a * (c1 - c2),      -c1,     -c2,    0.0, 0.0, // bounce (14)
            a * (c1 - c2),  a * a * (c1 + c2),  -a * c1, a * c2, 0.0, 0.0, // pitch (15)
            -c1,            -a * c1,            c1,      0.0,    0.0, 0.0, // wheelset 1 (16)
            -c2,            a * c2,             0.0,     c2,     0.0, 0.0, // wheelset 2 (16)
            0.0,            0.0,                0.0,     0.0,    cr,  0.0, // rail 1 (17)
            0.0,            0.0,                0.0,     0.0,    0.0, cr,  // rail 2 (17)
        ]);
        #[rustfmt::skip]
        let kk = Mat6::from_row_slice(&[
            2.0 * k, 0.0,             -k,      -k,      0.0,      0.0,
            0.0,     2.0 * a * a * k, -a * k,  a * k,   0.0,      0.0,
            -k,      -a * k,          k + kh,  0.0,     -kh,      0.0,
            -k,      a * k,           0.0,     k + kh,  0.0,      -kh,
            0.0,     0.0,             -kh,     0.0,     kr + kh,  0.0,
            0.0,     0.0,             0.0,     -kh,     0.0,      kr + kh,
        ]);
        #[rustfmt::skip]
        let g = SMatrix::<f64, NP, NU>::from_row_slice(&[
            // η_1  η_2  F_s
            0.0,  0.0, 1.0,
            0.0,  0.0, 0.0,
            kh,   0.0, 0.0,
            0.0,  kh,  0.0,
            -kh,  0.0, 0.0,
            0.0,  -kh, 0.0,
        ]);
        (m, c, kk, g)
    }

    /// The first-order system q̇ = A q + B u.
    pub fn state_space(&self) -> (StateMatrix, InputMatrix) {
        let (m, c, k, g) = self.mck();
        let m_inv = Mat6::from_diagonal(&m.diagonal().map(|x| 1.0 / x));
        let mut a = StateMatrix::zeros();
        a.fixed_view_mut::<NP, NP>(0, NP).copy_from(&Mat6::identity());
        a.fixed_view_mut::<NP, NP>(NP, 0).copy_from(&(-m_inv * k));
        a.fixed_view_mut::<NP, NP>(NP, NP).copy_from(&(-m_inv * c));
        let mut b = InputMatrix::zeros();
        b.fixed_view_mut::<NP, NU>(NP, 0).copy_from(&(m_inv * g));
        (a, b)
    }

    /// The static equilibrium under constant u: K p = G u, ṗ = 0.
    pub fn equilibrium(&self, u: &Input) -> State {
        let (_, _, k, g) = self.mck();
        // K is symmetric positive definite for valid parameters.
        let p = k.cholesky().map(|ch| ch.solve(&(g * u))).unwrap_or_else(SVector::zeros);
        let mut q = State::zeros();
        q.fixed_rows_mut::<NP>(0).copy_from(&p);
        q
    }
}

/// Everything the FMU reports at one instant, from the state and the inputs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Outputs {
    /// Frame accelerations above axle 1 and 2, m/s².
    pub a_b1: f64,
    pub a_b2: f64,
    /// Contact force per wheel Q_i = −k_H (z_wi − z_ri − η_i), N.
    pub q1: f64,
    pub q2: f64,
    /// Primary suspension force of axle i, N.
    pub f_b1: f64,
    pub f_b2: f64,
}

impl Bogie {
    /// a_b1,2 = z̈_b ± a_b θ̈_b with q̇ = A q + B u; Q_i and F_bi from docs/model.md, "Equations of motion".
    pub fn outputs(&self, a: &StateMatrix, b: &InputMatrix, q: &State, u: &Input) -> Outputs {
        use idx::*;
        let qd = a * q + b * u;
        let (zdd, thdd) = (qd[V + Z_B], qd[V + THETA_B]);
        let ab = self.a_b;
        let (z, th, zw1, zw2, zr1, zr2) = (q[Z_B], q[THETA_B], q[Z_W1], q[Z_W2], q[Z_R1], q[Z_R2]);
        let (vz, vth, vw1, vw2) = (q[V + Z_B], q[V + THETA_B], q[V + Z_W1], q[V + Z_W2]);
        Outputs {
            a_b1: zdd + ab * thdd,
            a_b2: zdd - ab * thdd,
            q1: -self.k_h * (zw1 - zr1 - u[0]),
            q2: -self.k_h * (zw2 - zr2 - u[1]),
            f_b1: -2.0 * self.c_b1() * (vz + ab * vth - vw1) - 2.0 * self.k_b * (z + ab * th - zw1),
            f_b2: -2.0 * self.c_b2() * (vz - ab * vth - vw2) - 2.0 * self.k_b * (z - ab * th - zw2),
        }
    }
}
