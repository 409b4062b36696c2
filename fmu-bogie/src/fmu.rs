//! BogieTrack as an FMI model: parameters and inputs from the store, exact sub-stepping,
//! outputs back into the store. All FMI mechanics live in `fmi2-slave`.

use crate::discrete::{StepInput, System};
use crate::dynamics::{idx, Bogie, Input, Outputs, State, NQ};
use crate::track::{Track, TrackReader, TrackSpec};
use crate::variables::{vr, MODEL};
use fmi2_slave::{Logger, Model, ModelInfo, Reader, Store, Value, Writer};
use std::sync::Arc;

/// Longest internal step, s. A communication step h is split into ⌈h/H_MAX⌉ equal
/// sub-steps, so the first-order hold on the track input samples it at least at
/// 2048 Hz whatever the master's step; the state transition itself is exact.
pub const H_MAX: f64 = 1.0 / 2048.0;

/// The bogie parameters of the store.
pub fn bogie_of(store: &Store) -> Bogie {
    Bogie {
        m_b: store.real(vr::M_B),
        j_b: store.real(vr::J_B),
        m_w: store.real(vr::M_W),
        m_r: store.real(vr::M_R),
        a_b: store.real(vr::A_B),
        k_b: store.real(vr::K_B),
        c_b: store.real(vr::C_B),
        k_r: store.real(vr::K_R),
        c_r: store.real(vr::C_R),
        k_h: store.real(vr::K_H),
        d1: store.real(vr::DAMPER1_FAILURE),
        d2: store.real(vr::DAMPER2_FAILURE),
    }
}

/// The track parameters of the store.
pub fn track_spec_of(store: &Store) -> TrackSpec {
    TrackSpec {
        seed: store.integer(vr::TRACK_SEED),
        components: store.integer(vr::TRACK_COMPONENTS).max(0) as usize,
        lambda_min: store.real(vr::TRACK_LAMBDA_MIN),
        lambda_max: store.real(vr::TRACK_LAMBDA_MAX),
        length: store.real(vr::TRACK_LENGTH),
        fade_length: store.real(vr::TRACK_FADE_LENGTH),
        eta_adm: store.real(vr::TRACK_ETA_ADM),
    }
}

/// The track input of the deviation system, [η_1, η_2] after distance `s`:
/// η_1 = η(x0 + s + 2 a_b), η_2 = η(x0 + s); the inputs eta1_ext, eta2_ext when the
/// track is external. (A free function so the step loop can borrow the track and the
/// discretisation cache side by side.)
#[inline]
fn track_input(track: &mut Option<TrackReader>, x0: f64, a_b: f64, store: &Store, s: f64) -> [f64; 2] {
    match track.as_mut() {
        Some(t) => {
            let x2 = x0 + s;
            [eta(t, x2 + 2.0 * a_b), eta(t, x2)]
        }
        None => [store.real(vr::ETA1_EXT), store.real(vr::ETA2_EXT)],
    }
}

/// η(x): [`TrackReader::eta`], with its common case (x on the precomputed grid)
/// inlined here; the same arithmetic, so the same bits (a test checks it). `pos as
/// usize` is ⌊pos⌋ for pos ≥ 0 without a call to `floor` (x86-64 has no rounding
/// instruction before SSE4.1).
#[inline(always)]
fn eta(r: &mut TrackReader, x: f64) -> f64 {
    if x > 0.0 {
        let track = &*r.track;
        let dx = track.dx;
        let g = track.grid();
        let pos = x / dx;
        // ⌊pos⌋ for 0 ≤ pos < 2⁶³ (i64: one cvttsd2si; the reader's grid is far shorter).
        let j = pos as i64 as usize;
        if j + 1 < g.len() {
            let t = pos - j as i64 as f64;
            let (g0, g1) = (g[j], g[j + 1]);
            let t2 = t * t;
            let t3 = t2 * t;
            return (2.0 * t3 - 3.0 * t2 + 1.0) * g0[0] + (t3 - 2.0 * t2 + t) * dx * g0[1] + (-2.0 * t3 + 3.0 * t2) * g1[0] + (t3 - t2) * dx * g1[1];
        }
    }
    eta_slow(r, x)
}

#[inline(never)]
fn eta_slow(r: &mut TrackReader, x: f64) -> f64 {
    r.eta(x)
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

    /// Four partial sums per output (lanes j mod 4), so the additions do not wait on
    /// each other and the loop vectorises.
    #[inline]
    fn eval(&self, z: &[f64; NQ], u: &[f64; 2]) -> (f64, f64) {
        let mut s1: [f64; 4] = std::array::from_fn(|l| self.c1[l] * z[l]);
        let mut s2: [f64; 4] = std::array::from_fn(|l| self.c2[l] * z[l]);
        for m in 1..NQ / 4 {
            for l in 0..4 {
                s1[l] += self.c1[4 * m + l] * z[4 * m + l];
                s2[l] += self.c2[4 * m + l] * z[4 * m + l];
            }
        }
        let a1 = ((s1[0] + s1[1]) + (s1[2] + s1[3])) + (self.d1[0] * u[0] + self.d1[1] * u[1]);
        let a2 = ((s2[0] + s2[1]) + (s2[2] + s2[3])) + (self.d2[0] * u[0] + self.d2[1] * u[1]);
        (a1, a2)
    }
}

/// Outputs that need no state transformation: a master reading only these (the
/// usual a_b1, a_b2) gets them without the full output computation.
const CHEAP_OUTPUTS: [u32; 5] = [vr::A_B1, vr::A_B2, vr::ETA1, vr::ETA2, vr::X];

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
    /// Deviation from it in modal coordinates: q = q_s + T z. Integrating the
    /// deviation (driven by η only) keeps the 68 mm static deflection out of the
    /// dynamics, so a flat track gives exactly zero motion and the millimetre-scale
    /// response keeps full precision.
    z: [f64; NQ],
    /// Distance run, m.
    s: f64,
    /// The track input at distance `u_s` (the synthesised track is a function of
    /// the distance, so the input at the end of a step is that of the next start).
    u_s: f64,
    u: [f64; 2],
    /// The last communication step: (its bits, sub-steps, sub-step).
    last_h: (u64, usize, f64),
    /// The static parts of Q_i and F_bi at q_s (updated with q_s).
    static_out: Outputs,
}

impl BogieTrack {
    #[inline]
    fn input_at(&mut self, store: &Store, s: f64) -> [f64; 2] {
        if self.track.is_some() && s.to_bits() == self.u_s.to_bits() {
            return self.u;
        }
        let u = track_input(&mut self.track, self.x0, self.bogie.a_b, store, s);
        self.u_s = s;
        self.u = u;
        u
    }

    /// Moves the reference equilibrium to the F_s in the store (a step in F_s: q is
    /// unchanged, δq absorbs the difference).
    #[inline]
    fn rebase(&mut self, store: &Store) {
        let f_s = store.real(vr::F_S);
        if f_s.to_bits() != self.f_s.to_bits() {
            let old = self.q_s;
            self.set_reference(f_s);
            let dz = self.sys.basis.to_modal(&(old - self.q_s));
            for i in 0..NQ {
                self.z[i] += dz[i];
            }
        }
    }

    /// Sets the reference equilibrium q_s under `f_s` and its static forces.
    fn set_reference(&mut self, f_s: f64) {
        self.f_s = f_s;
        self.q_s = self.bogie.equilibrium(&Input::new(0.0, 0.0, f_s));
        self.static_out = self.bogie.outputs(&self.sys.a, &self.sys.b, &self.q_s, &Input::zeros());
    }

    /// The deviation q − q_s in the original coordinates.
    fn deviation(&self) -> State {
        self.sys.basis.from_modal(&self.z)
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
}

impl Model for BogieTrack {
    fn info() -> &'static ModelInfo {
        &MODEL
    }

    fn new(store: &Store, log: &Logger) -> Result<Self, String> {
        let bogie = bogie_of(store);
        let mut problems = bogie.validate();
        let external = store.boolean(vr::TRACK_EXTERNAL);
        let spec = track_spec_of(store);
        if !external {
            problems.extend(spec.validate());
        }
        let x0 = store.real(vr::TRACK_X0);
        if !x0.is_finite() {
            problems.push(format!("track.x0 = {x0} m is not finite"));
        }
        if !problems.is_empty() {
            return Err(problems.join("; "));
        }
        let track = if external {
            None
        } else {
            let t = Track::new(spec)?;
            log.event(&format!(
                "track: {} components, {}–{} m, K_eta = {:.4e}, {} grid points of {:.4} m over {} m",
                t.spec.components,
                t.spec.lambda_min,
                t.spec.lambda_max,
                t.k_eta,
                t.grid().len(),
                t.dx,
                t.spec.length
            ));
            Some(TrackReader::new(Arc::new(t)))
        };
        let (a, b) = bogie.state_space();
        let sys = System::new(a, b);
        if !sys.basis.modal {
            log.event("no well-conditioned modal basis for these parameters: dense steps");
        }
        let accel = Accel::new(&sys, bogie.a_b);
        let mut m = BogieTrack {
            bogie,
            sys,
            accel,
            track,
            x0,
            f_s: 0.0,
            q_s: State::zeros(),
            z: [0.0; NQ],
            s: 0.0,
            u_s: f64::NAN,
            u: [0.0; 2],
            last_h: (f64::NAN.to_bits(), 1, 0.0),
            static_out: Outputs::default(),
        };
        m.set_reference(store.real(vr::F_S));
        // Start in the static equilibrium under the inputs at t = 0 (F_s, and η(0),
        // which is 0 where the track starts with its fade-in).
        let u = m.input_at(store, 0.0);
        let dq = bogie.equilibrium(&Input::new(u[0], u[1], 0.0));
        m.z = m.sys.basis.to_modal(&dq);
        Ok(m)
    }

    fn outputs(&mut self, store: &mut Store) {
        self.rebase(store);
        let u = self.input_at(store, self.s);
        // Accelerations and dynamic forces from the deviation system; the static
        // parts (F_s/2 per axle in F_b, F_s/4 per wheel in Q) are added back. The
        // accelerations come from the modal state, exactly as in `outputs_for`.
        let dq = self.deviation();
        let mut o = self.bogie.outputs(&self.sys.a, &self.sys.b, &dq, &Input::new(u[0], u[1], 0.0));
        (o.a_b1, o.a_b2) = self.accel.eval(&self.z, &u);
        let so = self.static_out;
        o.q1 += so.q1;
        o.q2 += so.q2;
        o.f_b1 += so.f_b1;
        o.f_b2 += so.f_b2;
        let q = &self.state();
        store.set_real(vr::A_B1, o.a_b1);
        store.set_real(vr::A_B2, o.a_b2);
        store.set_real(vr::Z_B, q[0]);
        store.set_real(vr::THETA_B, q[1]);
        store.set_real(vr::Z_W1, q[2]);
        store.set_real(vr::Z_W2, q[3]);
        store.set_real(vr::Z_R1, q[4]);
        store.set_real(vr::Z_R2, q[5]);
        store.set_real(vr::V_B, q[6]);
        store.set_real(vr::OMEGA_B, q[7]);
        store.set_real(vr::ETA1, u[0]);
        store.set_real(vr::ETA2, u[1]);
        store.set_real(vr::Q1, o.q1);
        store.set_real(vr::Q2, o.q2);
        store.set_real(vr::F_B1, o.f_b1);
        store.set_real(vr::F_B2, o.f_b2);
        store.set_real(vr::X, self.s);
    }

    const LAZY_OUTPUTS: bool = true;

    fn outputs_for(&mut self, store: &mut Store, vrs: &[u32]) -> bool {
        if !vrs.iter().all(|v| CHEAP_OUTPUTS.contains(v)) {
            self.outputs(store);
            return true;
        }
        self.rebase(store);
        let u = self.input_at(store, self.s);
        let (a1, a2) = self.accel.eval(&self.z, &u);
        store.set_real(vr::A_B1, a1);
        store.set_real(vr::A_B2, a2);
        store.set_real(vr::ETA1, u[0]);
        store.set_real(vr::ETA2, u[1]);
        store.set_real(vr::X, self.s);
        false
    }

    fn tune(&mut self, store: &Store, log: &Logger) -> Result<(), String> {
        let next = bogie_of(store);
        let problems = next.validate();
        if !problems.is_empty() {
            return Err(problems.join("; "));
        }
        if next != self.bogie {
            log.event(&format!("damper failure d1 = {}, d2 = {}: system matrices rebuilt", next.d1, next.d2));
            // The state moves to the new modal coordinates (q_s does not depend on
            // the damping).
            let dq = self.deviation();
            self.bogie = next;
            let (a, b) = next.state_space();
            self.sys = System::new(a, b);
            self.accel = Accel::new(&self.sys, next.a_b);
            self.z = self.sys.basis.to_modal(&dq);
        }
        Ok(())
    }

    fn step(&mut self, store: &Store, _t: f64, h: f64, _log: &Logger) -> Result<(), String> {
        let v = store.real(vr::V);
        let (n, hs) = if h.to_bits() == self.last_h.0 {
            (self.last_h.1, self.last_h.2)
        } else {
            let n = (h / H_MAX * (1.0 - 1e-12)).ceil().max(1.0);
            // At most 2^24 internal steps (h ≤ 8192 s, ~2 s of computing): 1e9 let a
            // single call stall the master for minutes (hostile suite, issue 5).
            if n > 16_777_216.0 {
                return Err(format!("communication step {h:e} s is too long ({n:e} internal steps of at most 1/2048 s; the limit is 2^24, 8192 s)"));
            }
            let n = n as usize;
            let hs = h / n as f64;
            self.last_h = (h.to_bits(), n, hs);
            (n, hs)
        };
        self.rebase(store);
        let mut z = self.z;
        let mut u0 = self.input_at(store, self.s);
        let mut s_end = self.s;
        let disc = self.sys.get(hs);
        for i in 1..=n {
            // (i / n = 1 exactly for the last sub-step: no division for n = 1.)
            s_end = if i == n { self.s + v * h } else { self.s + v * h * (i as f64 / n as f64) };
            let u1 = track_input(&mut self.track, self.x0, self.bogie.a_b, store, s_end);
            let w: StepInput = [u0[0], u0[1], u1[0], u1[1]];
            disc.step_in_place(&mut z, &w);
            u0 = u1;
        }
        // A NaN or infinity anywhere makes the sum non-finite (so would an overflow
        // of finite values past 1e308, which is as broken); summed as a tree.
        let sum = ((z[0] + z[1]) + (z[2] + z[3])) + ((z[4] + z[5]) + (z[6] + z[7])) + ((z[8] + z[9]) + (z[10] + z[11]));
        if !sum.is_finite() {
            return Err("the state became non-finite".into());
        }
        self.z = z;
        self.s = s_end;
        self.u_s = s_end;
        self.u = u0;
        Ok(())
    }

    fn check_input(vr_: u32, value: &Value) -> Result<(), String> {
        if vr_ == vr::V {
            if let Value::Real(v) = value {
                if *v < 0.0 {
                    return Err(format!("V = {v} m/s: the model runs forwards (axle 1 leads); V must be >= 0"));
                }
            }
        }
        Ok(())
    }

    fn save(&self, w: &mut Writer) {
        // The modal state itself, so that a restored state continues bit for bit; the
        // tag at the end says which coordinates (modal or the dense fallback's). A state
        // of the earlier layout (q − q_s, no tag) is one byte shorter and is refused.
        w.f64s(&self.z);
        w.f64(self.s);
        w.f64(self.f_s);
        w.u8(self.state_tag());
    }

    fn load(&mut self, r: &mut Reader) -> Result<(), String> {
        let mut q = [0.0; 12];
        r.f64s_into(&mut q, "state z")?;
        let s = r.finite("distance run")?;
        let f_s = r.finite("F_s of the reference equilibrium")?;
        let tag = r.u8()?;
        if tag != self.state_tag() {
            return Err(format!("state coordinates tag {tag}, this model integrates in {}", self.state_tag()));
        }
        self.set_reference(f_s);
        self.z = q;
        self.s = s;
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
        let (mut a, mut b) = (TrackReader::new(track.clone()), TrackReader::new(track.clone()));
        let end = track.spec.length + 300.0;
        let n = 200_000;
        for k in 0..=n {
            let x = -1.0 + (end + 1.0) * k as f64 / n as f64 + 1e-7 * (k % 13) as f64;
            assert_eq!(eta(&mut a, x).to_bits(), b.eta(x).to_bits(), "x = {x}");
        }
    }
}
