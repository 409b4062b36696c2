//! `BogieTrack.fmu`'s binary: the FMI 2.0 Co-Simulation and Model Exchange adapter of
//! [`bogie_core`].
//!
//! Parameters and inputs come out of the plumbing's store as the generated
//! [`Params`]/[`Inputs`], the outputs go back as [`bogie_core::Outputs`], the saved state
//! is written and read field by field. No physics here, and no FMI mechanics either:
//! those are in `fmi2-slave`.

use bogie_core::continuous::{self, Continuous, Delta, Evaluation, NX};
use bogie_core::variables::{continuous as me, vr, Inputs, Params};
use bogie_core::{Outputs, SavedState};
use fmi2_slave::{Logger, Model, ModelInfo, Reader, Store, Value, Writer};

/// Outputs of [`bogie_core::BogieTrack::measured`]: a master reading only these (the
/// usual a_b1, a_b2) gets them without the full output computation.
const MEASURED: [u32; 5] = [vr::A_B1, vr::A_B2, vr::ETA1, vr::ETA2, vr::X];

/// The `MODEL` static, generated here from the same XML as `bogie_core::variables`: the
/// plumbing monomorphised in this crate reads it on every call, and a static of the same
/// crate is one the optimiser can fold (measured: 10 % of the instructions of a set V,
/// doStep, get a_b1 a_b2 cycle with the static in bogie-core).
mod model_info {
    include!(concat!(env!("OUT_DIR"), "/model_info.rs"));
}
use model_info::MODEL;

/// The model, and for Model Exchange the same model as a continuous-time system (made
/// on the first call that needs it: a Co-Simulation instance never does).
#[derive(Clone)]
pub struct BogieTrack(bogie_core::BogieTrack, Option<Box<Continuous>>);

/// The first of the variables after the outputs: the velocities that are states of
/// Model Exchange only, and the derivatives.
const FIRST_LOCAL: u32 = vr::V_W1;

impl Model for BogieTrack {
    fn info() -> &'static ModelInfo {
        &MODEL
    }

    fn new(store: &Store, log: &Logger) -> Result<Self, String> {
        let m = bogie_core::BogieTrack::new(&Params::from_store(store), &Inputs::from_store(store))?;
        if let Some(t) = m.track() {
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
        }
        if !m.modal() {
            log.event("no well-conditioned modal basis for these parameters: dense steps");
        }
        Ok(BogieTrack(m, None))
    }

    fn outputs(&mut self, store: &mut Store) {
        self.0.outputs(&self.inputs(store)).write(store);
        self.write_locals(store);
    }

    const LAZY_OUTPUTS: bool = true;

    fn outputs_for(&mut self, store: &mut Store, vrs: &[u32]) -> bool {
        if !vrs.iter().all(|v| MEASURED.contains(v)) {
            // The locals (states of Model Exchange, derivatives) only when read.
            if vrs.iter().any(|&v| v >= FIRST_LOCAL) {
                self.outputs(store);
                return true;
            }
            self.0.outputs(&self.inputs(store)).write(store);
            return false;
        }
        let m = self.0.measured(&self.measured_inputs(store));
        store.set_real(vr::A_B1, m.a_b1);
        store.set_real(vr::A_B2, m.a_b2);
        store.set_real(vr::ETA1, m.eta1);
        store.set_real(vr::ETA2, m.eta2);
        store.set_real(vr::X, m.x);
        false
    }

    fn tune(&mut self, store: &Store, log: &Logger) -> Result<(), String> {
        let p = Params::from_store(store);
        if self.0.tune(&p)? {
            if let Some(c) = self.1.as_mut() {
                c.tune(*self.0.bogie());
            }
            log.event(&format!(
                "damper failure d1 = {}, d2 = {}: system matrices rebuilt",
                p.damper1_failure, p.damper2_failure
            ));
        }
        Ok(())
    }

    fn step(&mut self, store: &Store, _t: f64, h: f64, _log: &Logger) -> Result<(), String> {
        Ok(self.0.step(&self.inputs(store), h)?)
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

    /// Layout 1: z, s, F_s; then ξ, its sub-step (0 for none) and hold input; the
    /// coordinates tag last.
    const STATE_LAYOUT: u8 = 1;

    fn layout_name(layout: u8) -> String {
        match layout {
            0 => "layout 0 (z, s, F_s[, ξ, sub-step, hold input], tag: before the version byte)".into(),
            1 => "layout 1 (z, s, F_s, ξ, sub-step, hold input, tag)".into(),
            n => format!("layout {n} (of a newer binary)"),
        }
    }

    /// Layout 0, the states saved before the version byte: the same fields as layout 1,
    /// or, from before ξ, z, s, F_s and the tag only (then ξ = z, re-based on the next
    /// step), told apart by their length.
    fn load_layout(&mut self, layout: u8, r: &mut Reader) -> Result<(), String> {
        match layout {
            0 => self.read(r, true),
            1 => self.read(r, false),
            _ => Err(Self::unreadable_layout(layout, &[1, 0])),
        }
    }

    fn save(&self, w: &mut Writer) {
        let st = self.0.save();
        w.f64s(&st.z);
        w.f64(st.s);
        w.f64(st.f_s);
        w.f64s(&st.xi);
        w.f64(st.hs);
        w.f64s(&st.w);
        w.u8(st.tag);
    }

    fn load(&mut self, r: &mut Reader) -> Result<(), String> {
        self.read(r, false)
    }

    const MODEL_EXCHANGE: bool = true;
    const STATES: &'static [u32] = &me::STATES;
    const DERIVATIVES: &'static [u32] = &me::DERIVATIVES;
    const NOMINALS: &'static [f64] = &me::NOMINALS;
    const DIRECTIONAL_DERIVATIVES: bool = me::PROVIDES_DIRECTIONAL_DERIVATIVE;

    fn initial_states(&mut self, store: &Store, x: &mut [f64]) {
        let inp = self.inputs(store);
        x.copy_from_slice(&self.continuous().initial_state(&inp));
    }

    fn derivatives(&mut self, store: &Store, _t: f64, x: &[f64], dx: &mut [f64]) {
        let inp = self.inputs(store);
        let (s, mut d) = (state_of(x), [0.0; NX]);
        self.continuous().derivatives(&inp, &s, &mut d);
        dx.copy_from_slice(&d);
    }

    fn continuous_outputs(&mut self, store: &mut Store, _t: f64, x: &[f64]) {
        let inp = self.inputs(store);
        let e = self.continuous().eval(&inp, &state_of(x));
        each_value(&e, x, &mut |vr, v| store.set_real(vr, v));
    }

    fn directional_derivative(
        &mut self,
        store: &Store,
        _t: f64,
        x: &[f64],
        unknowns: &[u32],
        knowns: &[u32],
        dv: &[f64],
        dz: &mut [f64],
    ) -> Result<(), String> {
        let mut d = Delta::default();
        for (&k, &v) in knowns.iter().zip(dv) {
            match k {
                vr::V => d.v += v,
                vr::F_S => d.f_s += v,
                vr::ETA1_EXT => d.eta1_ext += v,
                vr::ETA2_EXT => d.eta2_ext += v,
                _ => match me::STATES.iter().position(|&s| s == k) {
                    Some(i) => d.state[i] += v,
                    None => return Err(format!("value reference {k} is not a known")),
                },
            }
        }
        let inp = self.inputs(store);
        let e = self.continuous().linearised(&inp, &state_of(x), &d);
        // Every unknown's change by value reference (the knowns' own: the state change).
        let mut all = [f64::NAN; LOCALS_END as usize];
        each_value(&e, &d.state, &mut |vr, v| all[vr as usize] = v);
        for (z, &u) in dz.iter_mut().zip(unknowns) {
            *z = all
                .get(u as usize)
                .copied()
                .filter(|v| !v.is_nan())
                .ok_or_else(|| format!("value reference {u} is not an unknown"))?;
        }
        Ok(())
    }
}

/// One past the last value reference.
const LOCALS_END: u32 = me::DERIVATIVES[NX - 1] + 1;

/// The continuous state from the plumbing's slice (of length NX, checked there).
fn state_of(x: &[f64]) -> [f64; NX] {
    let mut s = [0.0; NX];
    s.copy_from_slice(&x[..NX]);
    s
}

/// Every output and local of an evaluation: the outputs, the states `x` (the velocities
/// that are no outputs), the derivatives; `put(vr, value)` for each.
fn each_value(e: &Evaluation, x: &[f64], put: &mut dyn FnMut(u32, f64)) {
    let o: &Outputs = &e.outputs;
    let outputs = [
        (vr::A_B1, o.a_b1),
        (vr::A_B2, o.a_b2),
        (vr::Z_B, o.z_b),
        (vr::V_B, o.v_b),
        (vr::THETA_B, o.theta_b),
        (vr::OMEGA_B, o.omega_b),
        (vr::Z_W1, o.z_w1),
        (vr::Z_W2, o.z_w2),
        (vr::Z_R1, o.z_r1),
        (vr::Z_R2, o.z_r2),
        (vr::ETA1, o.eta1),
        (vr::ETA2, o.eta2),
        (vr::Q1, o.Q1),
        (vr::Q2, o.Q2),
        (vr::F_B1, o.F_b1),
        (vr::F_B2, o.F_b2),
        (vr::X, o.x),
    ];
    for (v, value) in outputs {
        put(v, value);
    }
    for (k, &s) in me::STATES.iter().enumerate() {
        put(s, x[k]);
    }
    for (k, &d) in me::DERIVATIVES.iter().enumerate() {
        put(d, e.der[k]);
    }
}

impl BogieTrack {
    /// Reads a saved state; `before_xi` accepts the layout without ξ (z, s, F_s, tag).
    fn read(&mut self, r: &mut Reader, before_xi: bool) -> Result<(), String> {
        let mut st = SavedState::default();
        r.f64s_into(&mut st.z, "state z")?;
        st.s = r.finite("distance run")?;
        st.f_s = r.finite("F_s of the reference equilibrium")?;
        if before_xi && r.remaining() == 1 {
            st.xi = st.z;
        } else {
            r.f64s_into(&mut st.xi, "state xi")?;
            st.hs = r.finite("sub-step of xi")?;
            r.f64s_into(&mut st.w, "hold input of xi")?;
        }
        st.tag = r.u8()?;
        Ok(self.0.load(&st)?)
    }

    /// The inputs in `store`; eta1_ext and eta2_ext only when the track is external (else
    /// the model does not read them: two loads fewer on every call, measured).
    #[inline(always)]
    fn inputs(&self, store: &Store) -> Inputs {
        self.read_inputs::<true>(store)
    }

    /// The inputs [`bogie_core::BogieTrack::measured`] reads: F_s, and η₁, η₂ of an
    /// external track. It does not read V (the step does), which is left at 0 here: one
    /// store read fewer on every read of a_b1, a_b2.
    #[inline(always)]
    fn measured_inputs(&self, store: &Store) -> Inputs {
        self.read_inputs::<false>(store)
    }

    #[inline(always)]
    fn read_inputs<const WITH_V: bool>(&self, store: &Store) -> Inputs {
        let external = self.0.track().is_none();
        let ext = |v| if external { store.real(v) } else { 0.0 };
        Inputs {
            V: if WITH_V { store.real(vr::V) } else { 0.0 },
            F_s: store.real(vr::F_S),
            eta1_ext: ext(vr::ETA1_EXT),
            eta2_ext: ext(vr::ETA2_EXT),
        }
    }

    /// The model inside.
    pub fn core(&self) -> &bogie_core::BogieTrack {
        &self.0
    }

    /// The model as a continuous-time system (Model Exchange), made when first needed.
    fn continuous(&mut self) -> &mut Continuous {
        let core = &self.0;
        self.1.get_or_insert_with(|| Box::new(core.continuous()))
    }

    /// The states and derivatives the Co-Simulation model has too: the velocities of
    /// the wheelsets and rails, and every der(...), from its state now.
    fn write_locals(&mut self, store: &mut Store) {
        let inp = self.inputs(store);
        let q = self.0.state();
        let mut s = [0.0; NX];
        s[..continuous::X].copy_from_slice(q.as_slice());
        s[continuous::X] = self.0.measured(&self.measured_inputs(store)).x;
        let e = self.continuous().eval(&inp, &s);
        each_value(&e, &s, &mut |v, value| {
            if v >= FIRST_LOCAL {
                store.set_real(v, value)
            }
        });
    }
}

fmi2_slave::export_fmi2!(crate::BogieTrack);
fmi2_slave::export_fmi2_me!(crate::BogieTrack);
// The FMI 3.0 edition, from the same binary (`bogie pack` writes its model description).
fmi2_slave::export_fmi3!(crate::BogieTrack);
