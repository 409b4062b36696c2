//! BogieTrack as an FMI model: parameters and inputs from the store, exact sub-stepping,
//! outputs back into the store. All FMI mechanics live in `fmi2-slave`.

use crate::discrete::Cache;
use crate::dynamics::{Bogie, Input, InputMatrix, Outputs, State, StateMatrix};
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

/// The track input of the deviation system, u = [η_1, η_2, 0] after distance `s`:
/// η_1 = η(x0 + s + 2 a_b), η_2 = η(x0 + s); the inputs eta1_ext, eta2_ext when the
/// track is external. (A free function so the step loop can borrow the track and the
/// discretisation cache side by side.)
#[inline]
fn track_input(track: &mut Option<TrackReader>, x0: f64, a_b: f64, store: &Store, s: f64) -> Input {
    match track.as_mut() {
        Some(t) => {
            let x2 = x0 + s;
            Input::new(t.eta(x2 + 2.0 * a_b), t.eta(x2), 0.0)
        }
        None => Input::new(store.real(vr::ETA1_EXT), store.real(vr::ETA2_EXT), 0.0),
    }
}

#[derive(Clone)]
pub struct BogieTrack {
    bogie: Bogie,
    a: StateMatrix,
    b: InputMatrix,
    cache: Cache,
    /// `None` when `track.external`: the inputs eta1_ext, eta2_ext drive the model.
    track: Option<TrackReader>,
    /// Track position of axle 2 at t = 0, m.
    x0: f64,
    /// F_s of the reference equilibrium, N.
    f_s: f64,
    /// Static equilibrium q_s under F_s alone (flat track).
    q_s: State,
    /// Deviation from it: q = q_s + δq. Integrating δq (driven by η only) keeps the
    /// 68 mm static deflection out of the dynamics, so a flat track gives exactly
    /// zero motion and the millimetre-scale response keeps full precision.
    dq: State,
    /// Distance run, m.
    s: f64,
    /// The static parts of Q_i and F_bi at q_s (updated with q_s).
    static_out: Outputs,
}

impl BogieTrack {
    fn input_at(&mut self, store: &Store, s: f64) -> Input {
        track_input(&mut self.track, self.x0, self.bogie.a_b, store, s)
    }

    /// Moves the reference equilibrium to the F_s in the store (a step in F_s: q is
    /// unchanged, δq absorbs the difference).
    fn rebase(&mut self, store: &Store) {
        let f_s = store.real(vr::F_S);
        if f_s.to_bits() != self.f_s.to_bits() {
            let old = self.q_s;
            self.set_reference(f_s);
            self.dq += old - self.q_s;
        }
    }

    /// Sets the reference equilibrium q_s under `f_s` and its static forces.
    fn set_reference(&mut self, f_s: f64) {
        self.f_s = f_s;
        self.q_s = self.bogie.equilibrium(&Input::new(0.0, 0.0, f_s));
        self.static_out = self.bogie.outputs(&self.a, &self.b, &self.q_s, &Input::zeros());
    }

    /// The full state q = [p, ṗ].
    pub fn state(&self) -> State {
        self.q_s + self.dq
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
        let mut m = BogieTrack {
            bogie,
            a,
            b,
            cache: Cache::default(),
            track,
            x0,
            f_s: 0.0,
            q_s: State::zeros(),
            dq: State::zeros(),
            s: 0.0,
            static_out: Outputs::default(),
        };
        m.set_reference(store.real(vr::F_S));
        // Start in the static equilibrium under the inputs at t = 0 (F_s, and η(0),
        // which is 0 where the track starts with its fade-in).
        let u = m.input_at(store, 0.0);
        m.dq = bogie.equilibrium(&u);
        Ok(m)
    }

    fn outputs(&mut self, store: &mut Store) {
        self.rebase(store);
        let u = self.input_at(store, self.s);
        // Accelerations and dynamic forces from the deviation system; the static
        // parts (F_s/2 per axle in F_b, F_s/4 per wheel in Q) are added back.
        let mut o = self.bogie.outputs(&self.a, &self.b, &self.dq, &u);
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

    fn tune(&mut self, store: &Store, log: &Logger) -> Result<(), String> {
        let next = bogie_of(store);
        let problems = next.validate();
        if !problems.is_empty() {
            return Err(problems.join("; "));
        }
        if next != self.bogie {
            log.event(&format!("damper failure d1 = {}, d2 = {}: system matrices rebuilt", next.d1, next.d2));
            self.bogie = next;
            let (a, b) = next.state_space();
            self.a = a;
            self.b = b;
            self.cache.clear();
        }
        Ok(())
    }

    fn step(&mut self, store: &Store, _t: f64, h: f64, _log: &Logger) -> Result<(), String> {
        let v = store.real(vr::V);
        let n = (h / H_MAX * (1.0 - 1e-12)).ceil().max(1.0);
        // At most 2^24 internal steps (h ≤ 8192 s, ~2 s of computing): 1e9 let a
        // single fmi2DoStep run for minutes inside the host.
        if n > 16_777_216.0 {
            return Err(format!("communication step {h:e} s is too long ({n:e} internal steps of at most 1/2048 s; the limit is 2^24, 8192 s)"));
        }
        let n = n as usize;
        let hs = h / n as f64;
        self.rebase(store);
        let mut q = self.dq;
        let mut u0 = self.input_at(store, self.s);
        let mut s_end = self.s;
        let disc = self.cache.get(&self.a, &self.b, hs);
        for i in 1..=n {
            s_end = self.s + v * h * (i as f64 / n as f64);
            let u1 = track_input(&mut self.track, self.x0, self.bogie.a_b, store, s_end);
            q = disc.step(&q, &u0, &u1);
            u0 = u1;
        }
        if !q.iter().all(|x| x.is_finite()) {
            return Err("the state became non-finite".into());
        }
        self.dq = q;
        self.s = s_end;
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
        w.f64s(self.dq.as_slice());
        w.f64(self.s);
        w.f64(self.f_s);
    }

    fn load(&mut self, r: &mut Reader) -> Result<(), String> {
        let mut q = [0.0; 12];
        r.f64s_into(&mut q, "state q")?;
        let s = r.finite("distance run")?;
        let f_s = r.finite("F_s of the reference equilibrium")?;
        self.set_reference(f_s);
        self.dq = State::from(q);
        self.s = s;
        Ok(())
    }
}
