//! [`CarBody`]: the carbody of [`crate::dynamics`], built from [`Params`], stepped
//! exactly with [`Inputs`], read out as [`Outputs`].

use crate::dynamics::{discretise, Carbody, InputMatrix, State, StateMatrix, NU};
use crate::variables::{Inputs, Outputs, Params};
use nalgebra::SVector;

/// The largest rate of the equations (an entry of A or B, 1/s² or 1/s) a carbody may
/// have.
pub const MAX_RATE: f64 = 1e12;

/// What the model refuses or fails at; the `Display` is the message the FMU logs.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// Parameters out of their ranges, one message each, `"; "`-joined.
    #[error("{}", .0.join("; "))]
    Params(Vec<String>),
    /// A step that is not finite and positive.
    #[error("communication step h = {0} s must be finite and positive")]
    Step(f64),
    /// A step made the state non-finite; the model kept the state before it.
    #[error("the state became non-finite")]
    NonFinite,
    /// A saved state that is not finite.
    #[error("{0}")]
    SavedState(String),
}

impl From<Error> for String {
    fn from(e: Error) -> String {
        e.to_string()
    }
}

/// The dynamic state: [z_c, θ_c, ż_c, θ̇_c], once the first step has taken it (until
/// then the carbody sits in its equilibrium with whatever the bogies' inputs are).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SavedState {
    pub x: [f64; 4],
    pub started: bool,
}

#[derive(Clone, Debug)]
pub struct CarBody {
    body: Carbody,
    g: f64,
    /// The initial offsets from the equilibrium, [Δz_c, Δθ_c].
    offset: [f64; 2],
    a: StateMatrix,
    b: InputMatrix,
    /// Φ and Γ of the latest step size.
    step: Option<(f64, StateMatrix, InputMatrix)>,
    st: SavedState,
}

impl CarBody {
    pub fn new(p: &Params) -> Result<Self, Error> {
        let mut bad = Vec::new();
        for (name, v, unit) in
            [("m_c", p.m_c, "kg"), ("J_c", p.J_c, "kg.m2"), ("a_c", p.a_c, "m"), ("k_s", p.k_s, "N/m")]
        {
            if !(v > 0.0 && v.is_finite()) {
                bad.push(format!("{name} = {v} {unit} must be positive"));
            }
        }
        if !(p.c_s >= 0.0 && p.c_s.is_finite()) {
            bad.push(format!("c_s = {} N.s/m must not be negative", p.c_s));
        }
        if !(p.g >= 0.0 && p.g.is_finite()) {
            bad.push(format!("g = {} m/s2 must not be negative", p.g));
        }
        for (name, v) in [("dz_c0", p.dz_c0), ("dtheta_c0", p.dtheta_c0)] {
            if !v.is_finite() {
                bad.push(format!("{name} = {v} must be finite"));
            }
        }
        if !bad.is_empty() {
            return Err(Error::Params(bad));
        }
        let body = Carbody { m_c: p.m_c, j_c: p.J_c, a_c: p.a_c, k_s: p.k_s, c_s: p.c_s };
        let (a, b) = body.state_space();
        // Each entry is a squared frequency or a rate (k_s/m_c, c_s a_c²/J_c, ...): beyond
        // 1e12 (160 kHz) the parameters describe no carbody, and the accelerations
        // could overflow.
        let worst =
            a.iter().chain(b.iter()).fold(0.0_f64, |w, v| if v.is_finite() { w.max(v.abs()) } else { f64::INFINITY });
        if worst > MAX_RATE {
            return Err(Error::Params(vec![format!(
                "m_c = {} kg, J_c = {} kg.m2, a_c = {} m, k_s = {} N/m, c_s = {} N.s/m give a rate of {worst:e} (k_s/m_c, c_s/m_c, k_s a_c²/J_c, ...); at most {MAX_RATE:e}",
                p.m_c, p.J_c, p.a_c, p.k_s, p.c_s
            )]));
        }
        Ok(CarBody { body, g: p.g, offset: [p.dz_c0, p.dtheta_c0], a, b, step: None, st: SavedState::default() })
    }

    /// The parameters of the equations.
    pub fn body(&self) -> &Carbody {
        &self.body
    }

    /// The static load on each bogie, m_c g / 2, N.
    pub fn static_load(&self) -> f64 {
        self.body.static_load(self.g)
    }

    /// Whether the first step has fixed the state (before it, the carbody is in its
    /// equilibrium with the inputs, plus the initial offsets).
    pub fn started(&self) -> bool {
        self.st.started
    }

    fn bogies(inp: &Inputs) -> ([f64; 2], [f64; 2]) {
        ([inp.front_z_b, inp.rear_z_b], [inp.front_v_b, inp.rear_v_b])
    }

    /// [z_c, θ_c, ż_c, θ̇_c] now: the state, or before the first step the equilibrium
    /// with the bogies' `inp` moved by the initial offsets.
    pub fn state(&self, inp: &Inputs) -> [f64; 4] {
        if self.st.started {
            return self.st.x;
        }
        let (zb, vb) = Self::bogies(inp);
        let mut x = self.body.equilibrium(zb, vb, self.g);
        x[0] += self.offset[0];
        x[1] += self.offset[1];
        x
    }

    /// Advances by `h` with the bogies' bounce `inp` at the step's start (z_b ramped
    /// with the held v_b). On `Err` the state is the one before the call.
    pub fn step(&mut self, inp: &Inputs, h: f64) -> Result<(), Error> {
        if !(h > 0.0 && h.is_finite()) {
            return Err(Error::Step(h));
        }
        let x = self.state(inp);
        if self.step.as_ref().is_none_or(|s| s.0 != h) {
            let (phi, gamma) = discretise(&self.a, &self.b, h);
            self.step = Some((h, phi, gamma));
        }
        let Some((_, phi, gamma)) = &self.step else { unreachable!("set just above") };
        let (zb, vb) = Self::bogies(inp);
        let s = State::from([x[0], x[1], x[2], x[3], zb[0], zb[1]]);
        let u = SVector::<f64, NU>::from([vb[0], vb[1], self.g]);
        let next = phi * s + gamma * u;
        let x1 = [next[0], next[1], next[2], next[3]];
        if !x1.iter().all(|v| v.is_finite()) {
            return Err(Error::NonFinite);
        }
        self.st = SavedState { x: x1, started: true };
        Ok(())
    }

    /// Every output for the state now and the bogies' `inp`.
    pub fn outputs(&self, inp: &Inputs) -> Outputs {
        let x = self.state(inp);
        let (zb, vb) = Self::bogies(inp);
        let f = self.body.forces(&x, zb, vb);
        let [az, alpha] = self.body.accelerations(f, self.g);
        let a = self.body.a_c;
        Outputs {
            front_F_s: f[0],
            rear_F_s: f[1],
            z_c: x[0],
            theta_c: x[1],
            v_c: x[2],
            omega_c: x[3],
            a_z: az,
            alpha_c: alpha,
            front_a_z: az + a * alpha,
            rear_a_z: az - a * alpha,
        }
    }

    pub fn save(&self) -> SavedState {
        self.st
    }

    /// Restores [`CarBody::save`] (checked: finite).
    pub fn load(&mut self, st: &SavedState) -> Result<(), Error> {
        if !st.x.iter().all(|v| v.is_finite()) {
            return Err(Error::SavedState("carbody state is not finite".into()));
        }
        self.st = *st;
        Ok(())
    }
}
