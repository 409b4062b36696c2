//! BogieTrack as a continuous-time system, for Model Exchange: the host's solver
//! integrates the state, this module gives its derivative and the outputs at any
//! (t, state) it asks for.
//!
//! **The state** X = [q, x]: the 12 mechanical states q = [p, ṗ] (absolute, as the
//! outputs z_b … report them, so the static deflection under F_s is in it) and the
//! distance run x. The track is a function of the state: η_1 = η(x0 + x + 2 a_b),
//! η_2 = η(x0 + x), read through the same [`TrackReader`] (the cubic Hermite of the
//! synthesis, and its continuation beyond `track.length`) the Co-Simulation steps
//! with, so any step pattern, backwards included, reads the same function.
//!
//! ```text
//! q̇ = A q + B [η_1(x), η_2(x), F_s],     ẋ = V
//! ```
//!
//! **The Jacobian** is exact: q̇ is linear in q and F_s; in x through η, whose slope
//! the Hermite gives exactly ([`Continuous::linearised`]). With `track.external` the
//! inputs eta1_ext, eta2_ext replace η(x).

use crate::dynamics::{self, Bogie, Input, InputMatrix, State, StateMatrix, NQ};
use crate::model::{outputs_of, track_input};
use crate::track::{Track, TrackReader};
use crate::variables::{Inputs, Outputs};
use std::sync::Arc;

/// Number of continuous states: q and x.
pub const NX: usize = NQ + 1;

/// Index of x in the continuous state.
pub const X: usize = NQ;

/// The continuous-time model: A, B of the bogie and its track.
#[derive(Clone)]
pub struct Continuous {
    bogie: Bogie,
    a: StateMatrix,
    b: InputMatrix,
    /// `None` when `track.external`.
    track: Option<TrackReader>,
    /// Track position of axle 2 at x = 0, m.
    x0: f64,
}

/// What [`Continuous::eval`] gives: the state derivative and the outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    pub der: [f64; NX],
    pub outputs: Outputs,
}

/// A change of the knowns for [`Continuous::linearised`]: of the state and of the
/// inputs V, F_s, eta1_ext, eta2_ext.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Delta {
    pub state: [f64; NX],
    pub v: f64,
    pub f_s: f64,
    pub eta1_ext: f64,
    pub eta2_ext: f64,
}

impl Continuous {
    /// The system of `bogie` over `track` (`None`: external), axle 2 at `x0` for x = 0.
    pub fn new(bogie: Bogie, track: Option<Arc<Track>>, x0: f64) -> Self {
        let (a, b) = bogie.state_space();
        Continuous { bogie, a, b, track: track.map(TrackReader::new), x0 }
    }

    /// Takes new parameters of the bogie (a damper failure): A and B are rebuilt, the
    /// state is the host's and stays as it is.
    pub fn tune(&mut self, bogie: Bogie) {
        if bogie != self.bogie {
            let (a, b) = bogie.state_space();
            (self.bogie, self.a, self.b) = (bogie, a, b);
        }
    }

    pub fn bogie(&self) -> &Bogie {
        &self.bogie
    }

    /// The state matrix A of q̇ = A q + B u.
    pub fn a(&self) -> &StateMatrix {
        &self.a
    }

    /// [η_1, η_2, η_1', η_2'] at distance `x` (slopes per metre; 0 for an external track).
    fn track_at(&mut self, inp: &Inputs, x: f64) -> [f64; 4] {
        track_input(&mut self.track, self.x0, self.bogie.a_b, inp, x)
    }

    /// The state at the start: the static equilibrium under F_s and the track input
    /// at x = 0 (as the Co-Simulation starts), at rest.
    pub fn initial_state(&mut self, inp: &Inputs) -> [f64; NX] {
        let u = self.track_at(inp, 0.0);
        let q = self.bogie.equilibrium(&Input::new(u[0], u[1], inp.F_s));
        let mut s = [0.0; NX];
        s[..NQ].copy_from_slice(q.as_slice());
        s
    }

    /// The derivative of the state `s` and every output, under the inputs `inp`.
    pub fn eval(&mut self, inp: &Inputs, s: &[f64; NX]) -> Evaluation {
        let t = self.track_at(inp, s[X]);
        let u = Input::new(t[0], t[1], inp.F_s);
        self.affine(s, &u, inp.V, [t[0], t[1]], s[X])
    }

    /// The derivative of the state alone ([`Continuous::eval`]'s `der`).
    pub fn derivatives(&mut self, inp: &Inputs, s: &[f64; NX], der: &mut [f64; NX]) {
        let t = self.track_at(inp, s[X]);
        let q = State::from_column_slice(&s[..NQ]);
        let qd = self.a * q + self.b * Input::new(t[0], t[1], inp.F_s);
        der[..NQ].copy_from_slice(qd.as_slice());
        der[X] = inp.V;
    }

    /// The change of [`Continuous::eval`] (derivative and outputs) for a change `d` of
    /// the state and the inputs at state `s`: the exact Jacobian times `d` (q̇ and the
    /// outputs are linear in q, F_s and η; η depends on x through its slope).
    pub fn linearised(&mut self, inp: &Inputs, s: &[f64; NX], d: &Delta) -> Evaluation {
        let t = self.track_at(inp, s[X]);
        let (de1, de2) = match self.track {
            Some(_) => (t[2] * d.state[X], t[3] * d.state[X]),
            None => (d.eta1_ext, d.eta2_ext),
        };
        self.affine(&d.state, &Input::new(de1, de2, d.f_s), d.v, [de1, de2], d.state[X])
    }

    /// q̇ = A q + B u, ẋ = `v`, and the outputs of q and u (the track input `eta`, the
    /// distance `x`): every one a linear function of its arguments.
    fn affine(&self, s: &[f64; NX], u: &Input, v: f64, eta: [f64; 2], x: f64) -> Evaluation {
        let q = State::from_column_slice(&s[..NQ]);
        let qd = self.a * q + self.b * u;
        let o: dynamics::Outputs = self.bogie.outputs(&self.a, &self.b, &q, u);
        let mut der = [0.0; NX];
        der[..NQ].copy_from_slice(qd.as_slice());
        der[X] = v;
        Evaluation { der, outputs: outputs_of(&q, &o, eta, x) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::idx;
    use crate::model::{bogie_of, track_spec_of};
    use crate::variables::Params;

    fn paper() -> Continuous {
        let p = Params::DEFAULT;
        Continuous::new(bogie_of(&p), Some(Arc::new(Track::new(track_spec_of(&p)).unwrap())), 0.0)
    }

    #[test]
    fn the_start_is_at_rest_in_the_static_deflection() {
        let mut m = paper();
        let inp = Inputs::DEFAULT;
        let s = m.initial_state(&inp);
        let e = m.eval(&inp, &s);
        assert!((s[idx::Z_B] - 68.4e-3).abs() < 0.05e-3, "z_b = {}", s[idx::Z_B]);
        for i in 0..NQ {
            assert!(e.der[i].abs() < 1e-9, "der[{i}] = {}", e.der[i]);
        }
        assert_eq!(e.der[X], inp.V);
        assert!(e.outputs.a_b1.abs() < 1e-9 && e.outputs.a_b2.abs() < 1e-9);
    }

    /// The linearisation equals central differences of eval, column by column.
    #[test]
    fn linearised_is_the_derivative_of_eval() {
        let mut m = paper();
        let inp = Inputs::DEFAULT;
        let mut s = m.initial_state(&inp);
        s[X] = 321.7;
        s[idx::V + idx::Z_W1] = 0.01;
        s[idx::Z_R2] += 1e-4;
        for j in 0..NX + 2 {
            let mut d = Delta::default();
            let h = if j == X { 1e-4 } else { 1e-7 };
            let (mut sp, mut sm, mut ip, mut im) = (s, s, inp.clone(), inp.clone());
            match j {
                j if j < NX => {
                    d.state[j] = 1.0;
                    sp[j] += h;
                    sm[j] -= h;
                }
                13 => {
                    d.v = 1.0;
                    ip.V += h;
                    im.V -= h;
                }
                _ => {
                    d.f_s = 1.0;
                    let h = 1.0;
                    ip.F_s += h;
                    im.F_s -= h;
                }
            }
            let h = if j == NX + 1 { 1.0 } else { h };
            let lin = m.linearised(&inp, &s, &d);
            let (ep, em) = (m.eval(&ip, &sp), m.eval(&im, &sm));
            for i in 0..NX {
                let fd = (ep.der[i] - em.der[i]) / (2.0 * h);
                let scale = lin.der[i].abs().max(1.0);
                assert!((fd - lin.der[i]).abs() < 1e-5 * scale, "d der[{i}] / d known {j}: {fd} vs {}", lin.der[i]);
            }
            let fd = (ep.outputs.a_b1 - em.outputs.a_b1) / (2.0 * h);
            assert!((fd - lin.outputs.a_b1).abs() < 1e-5 * lin.outputs.a_b1.abs().max(1.0), "a_b1, known {j}");
        }
    }
}
