//! Model Exchange in the master: an ME FMU integrated by a solver of the master's,
//! behind the same [`Instance`] as a Co-Simulation slave, so every system, recorder and
//! start value of the master works with it. A communication step from t by h is the
//! solver's steps from t to t + h (the last one shortened to land on t + h), then the
//! FMU is left at t + h with the states there, so its outputs are those at t + h.
//!
//! The solvers ([`Solver`]):
//! - **RK4**: the classical fourth-order Runge–Kutta at a fixed step (a communication
//!   step is split into equal steps no longer than it);
//! - **RK45**: Dormand–Prince 5(4) with step-size control (FSAL; the error of each state
//!   weighed by `atol_i + rtol·|x_i|`, `atol_i = rtol·nominal_i`, as fmpy's CVode does;
//!   the step carried over from one communication step to the next).
//!
//! Events: time events (`nextEventTime`) end a solver step where they fall, and the
//! event iteration runs there (`fmi2EnterEventMode`, `fmi2NewDiscreteStates` until no
//! new discrete states are needed, `fmi2EnterContinuousTimeMode`); so does a step
//! after which `fmi2CompletedIntegratorStep` asks for event mode. A tunable parameter
//! or a discrete input set after initialisation is set in event mode. State events:
//! after each accepted step the event indicators are read at its end; where one
//! changed its domain (z > 0 or z ≤ 0) the step is bisected (each trial a step of the
//! same method from its start, without step-size control) to the first point past the
//! crossing, to 10⁻¹³ of the time, and the event iteration runs there.

use model_description::{Causality, ModelDescription, Variability};

use crate::error::{fail, Error, ErrorKind, Result};
use crate::fmi3_instance::{Fmi3Instance, Kind};
use crate::fmu::Fmu;
use crate::instance::{Instance, StepEnd};
use crate::me_instance::{MeInstance, Versioned};
use crate::variables::Var;

/// What an FMU's Model Exchange interface declares.
#[derive(Clone, Debug, PartialEq)]
pub struct Interface {
    pub model_identifier: String,
    /// Number of continuous states (`ModelStructure/Derivatives`).
    pub states: usize,
    /// `numberOfEventIndicators`.
    pub event_indicators: usize,
}

impl Interface {
    /// The ModelExchange element of `md` (whose XML is `xml`), if there is one.
    pub(crate) fn of(md: &ModelDescription, xml: &str) -> Result<Option<Interface>> {
        let Some(id) = md.me_model_identifier.clone() else { return Ok(None) };
        let doc = roxmltree::Document::parse(xml)
            .map_err(|e| Error::new(ErrorKind::ModelDescription(format!("not well-formed XML: {e}"))))?;
        let event_indicators = match doc.root_element().attribute("numberOfEventIndicators") {
            None => 0,
            Some(n) => n.trim().parse().map_err(|_| {
                Error::new(ErrorKind::ModelDescription(format!("numberOfEventIndicators=\"{n}\" is not a number")))
            })?,
        };
        Ok(Some(Interface { model_identifier: id, states: md.derivatives.len(), event_indicators }))
    }
}

/// How the master integrates a Model Exchange FMU.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Solver {
    /// Classical Runge–Kutta, steps of at most `h` s.
    Rk4 { h: f64 },
    /// Dormand–Prince 5(4), relative tolerance `rtol`, steps of at most `h_max` s.
    Rk45 { rtol: f64, h_max: f64 },
}

impl Solver {
    /// What the solver is, for messages and run summaries.
    pub fn describe(&self) -> String {
        match self {
            Solver::Rk4 { h } => format!("RK4 at a fixed step of {h} s"),
            Solver::Rk45 { rtol, h_max } => {
                format!(
                    "Dormand-Prince RK45 with step-size control, relative tolerance {rtol:e}, steps up to {h_max} s"
                )
            }
        }
    }
}

/// Solver statistics of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stats {
    pub steps: u64,
    pub rejected: u64,
    pub derivatives: u64,
    pub events: u64,
    /// Of the events, those located where an event indicator changed its domain.
    pub state_events: u64,
}

/// A Model Exchange instance of an [`Fmu`], integrated by a [`Solver`].
pub struct Integrated<'a> {
    pub fmu: &'a Fmu,
    inst: MeInstance,
    pub name: String,
    solver: Solver,
    /// The states, their nominals; the time the FMU is at.
    x: Vec<f64>,
    nominal: Vec<f64>,
    t: f64,
    /// After initialisation: tunable and discrete sets go through event mode.
    running: bool,
    next_event: Option<f64>,
    /// RK45: the next step to try; the derivative at (t, x) if known (FSAL).
    h_try: f64,
    dx_now: Option<Vec<f64>>,
    k: [Vec<f64>; 7],
    /// The event indicators at (t, x), and at a point tried (state events).
    z: Vec<f64>,
    z_new: Vec<f64>,
    pub stats: Stats,
}

impl Fmu {
    /// Instantiates the FMU for Model Exchange under `instance_name`, integrated by
    /// `solver`.
    pub fn instantiate_me(&self, instance_name: &str, solver: Solver, logging_on: bool) -> Result<Integrated<'_>> {
        let Some(me) = &self.model_exchange else {
            fail!(ModelDescription, "{}: {} has no Model Exchange interface", self.path.display(), self.model_name);
        };
        match solver {
            Solver::Rk4 { h } if !(h > 0.0 && h.is_finite()) => fail!(Experiment, "RK4 step {h} s must be > 0"),
            Solver::Rk45 { rtol, h_max } if !(rtol > 0.0 && rtol < 1.0 && h_max > 0.0) => {
                fail!(Experiment, "RK45: relative tolerance {rtol} must be in (0, 1), the largest step {h_max} s > 0")
            }
            _ => {}
        }
        self.before_instantiation(instance_name)?;
        let (mut states, mut indicators) = (me.states, me.event_indicators);
        let inst = if let Some(import) = self.fmi2_import() {
            Versioned::Fmi2(
                import
                    .instantiate_me(instance_name, false, logging_on)
                    .map_err(|e| self.instantiation_failed(instance_name, "fmi2Instantiate", e.to_string()))?,
            )
        } else {
            let Some((library, resources)) = self.fmi3_me_library() else {
                fail!(ModelDescription, "{}: {} has no Model Exchange binary", self.path.display(), self.model_name);
            };
            let mut i =
                Fmi3Instance::new(library, instance_name, &self.guid, resources, logging_on, Kind::ModelExchange)
                    .map_err(|why| self.instantiation_failed(instance_name, "fmi3InstantiateModelExchange", why))?;
            // FMI 3.0 counts the states (an array counts its elements): the instance says.
            let (nx, nz) = i
                .numbers_of_states_and_event_indicators()
                .map_err(|(call, s)| self.instantiation_failed(instance_name, call, format!("status {s}")))?;
            (states, indicators) = (nx, nz);
            Versioned::Fmi3(i)
        };
        let n = states;
        Ok(Integrated {
            fmu: self,
            inst,
            name: instance_name.to_string(),
            solver,
            x: vec![0.0; n],
            nominal: vec![1.0; n],
            t: 0.0,
            running: false,
            next_event: None,
            h_try: 0.0,
            dx_now: None,
            k: std::array::from_fn(|_| vec![0.0; n]),
            z: vec![0.0; indicators],
            z_new: vec![0.0; indicators],
            stats: Stats::default(),
        })
    }
}

/// The most solver steps (accepted and rejected) one communication step may take.
const MAX_STEPS: u64 = 1_000_000;

// Dormand–Prince 5(4) (Hairer, Nørsett, Wanner, table 5.2).
const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0, 0.0, 0.0],
    [9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0, 0.0],
    [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0],
];
/// The fifth-order weights minus the fourth-order ones: the error estimate.
const E: [f64; 7] =
    [71.0 / 57600.0, 0.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0];

impl Integrated<'_> {
    fn who(&self) -> String {
        format!("{} ({})", self.name, self.fmu.model_name)
    }

    #[cold]
    fn fail(&self, what: &str, e: String) -> Error {
        crate::fmu::status_error(&self.name, &self.who(), what, e)
    }

    /// `r` of the FMI 2.0 call `what` (named in the instance's version).
    #[inline]
    fn check(&self, what: &'static str, r: std::result::Result<(), String>) -> Result<()> {
        r.map_err(|e| self.fail(self.inst.call(what), e))
    }

    /// dx = f(t, x) into `out`.
    fn eval(&mut self, t: f64, x: &[f64], out: usize) -> Result<()> {
        let r = self.inst.set_time(t);
        self.check("fmi2SetTime", r)?;
        let r = self.inst.set_continuous_states(x);
        self.check("fmi2SetContinuousStates", r)?;
        let mut k = std::mem::take(&mut self.k[out]);
        let r = self.inst.get_derivatives(&mut k);
        self.k[out] = k;
        self.stats.derivatives += 1;
        self.check_with_time("fmi2GetDerivatives", t, r)
    }

    fn check_with_time(&self, what: &'static str, t: f64, r: std::result::Result<(), String>) -> Result<()> {
        r.map_err(|e| self.fail(&format!("{} at t = {t} s", self.inst.call(what)), e))
    }

    /// The event iteration (in event mode), then continuous-time mode; the states
    /// re-read.
    fn event_iteration(&mut self) -> Result<bool> {
        let flags = loop {
            let r = self.inst.update_discrete_states();
            let flags = r.map_err(|e| self.fail(self.inst.call("fmi2NewDiscreteStates"), e))?;
            if flags.terminate {
                return Ok(true);
            }
            if !flags.need_update {
                break flags;
            }
        };
        self.next_event = flags.next_event_time;
        let r = self.inst.enter_continuous_time_mode();
        self.check("fmi2EnterContinuousTimeMode", r)?;
        self.read_states()?;
        let mut z = std::mem::take(&mut self.z);
        let r = self.inst.get_event_indicators(&mut z);
        self.z = z;
        self.check("fmi2GetEventIndicators", r)?;
        Ok(false)
    }

    fn read_states(&mut self) -> Result<()> {
        let r = self.inst.get_continuous_states(&mut self.x);
        self.check("fmi2GetContinuousStates", r)?;
        let r = self.inst.get_nominals(&mut self.nominal);
        self.check("fmi2GetNominalsOfContinuousStates", r)?;
        self.dx_now = None;
        Ok(())
    }

    /// An event at the FMU's time: event mode and the iteration.
    fn event(&mut self) -> Result<bool> {
        self.stats.events += 1;
        let r = self.inst.enter_event_mode();
        self.check("fmi2EnterEventMode", r)?;
        self.event_iteration()
    }

    /// Whether setting `vrs` after initialisation needs event mode (a tunable
    /// parameter or a discrete input).
    fn needs_event_mode(&self, vrs: &[u32]) -> bool {
        self.running
            && self.fmu.vars.iter().any(|v: &Var| {
                vrs.contains(&v.vr)
                    && (v.causality == Causality::Parameter
                        || (v.causality == Causality::Input && v.variability != Variability::Continuous))
            })
    }

    /// `set` in event mode if the values need it.
    fn setting(
        &mut self,
        vrs: &[u32],
        set: impl FnOnce(&mut MeInstance) -> std::result::Result<(), String>,
    ) -> Result<()> {
        let event = self.needs_event_mode(vrs);
        if event {
            let r = self.inst.enter_event_mode();
            self.check("fmi2EnterEventMode", r)?;
        }
        let r = set(&mut self.inst);
        r.map_err(|e| self.fail("setting the inputs", e))?;
        if event {
            self.stats.events += 1;
            if self.event_iteration()? {
                fail!(Experiment, "{} asked to terminate after a parameter change", self.who());
            }
        }
        self.dx_now = None;
        Ok(())
    }

    /// One RK4 step of `h` from (self.t, self.x).
    fn rk4(&mut self, h: f64) -> Result<()> {
        let (t, n) = (self.t, self.x.len());
        let x = self.x.clone();
        let mut y = vec![0.0; n];
        self.eval(t, &x, 0)?;
        for (stage, c) in [(1, 0.5), (2, 0.5), (3, 1.0)] {
            for i in 0..n {
                y[i] = x[i] + c * h * self.k[stage - 1][i];
            }
            self.eval(t + c * h, &y, stage)?;
        }
        for i in 0..n {
            self.x[i] = x[i] + h / 6.0 * (self.k[0][i] + 2.0 * self.k[1][i] + 2.0 * self.k[2][i] + self.k[3][i]);
        }
        self.t = t + h;
        self.stats.steps += 1;
        Ok(())
    }

    /// One accepted Dormand–Prince step towards `t_end`, of at most `t_end - t`.
    fn rk45(&mut self, t_end: f64, rtol: f64, h_max: f64) -> Result<()> {
        let n = self.x.len();
        if n == 0 {
            // No continuous states (a model of events only): nothing to integrate, and
            // no error to control the step by.
            self.t = t_end;
            self.stats.steps += 1;
            return Ok(());
        }
        let (t, x) = (self.t, self.x.clone());
        if self.dx_now.is_none() {
            self.eval(t, &x, 0)?;
            self.dx_now = Some(self.k[0].clone());
        } else if let Some(d) = &self.dx_now {
            self.k[0].copy_from_slice(d);
        }
        if self.h_try <= 0.0 {
            // A first step from the size of x and x' (Hairer's rule of thumb).
            let sc = |i: usize| rtol * self.nominal[i] + rtol * x[i].abs();
            let d0 = (0..n).map(|i| (x[i] / sc(i)).powi(2)).sum::<f64>().sqrt();
            let d1 = (0..n).map(|i| (self.k[0][i] / sc(i)).powi(2)).sum::<f64>().sqrt();
            self.h_try = if d0 < 1e-5 || d1 < 1e-5 { 1e-6 } else { 0.01 * d0 / d1 };
        }
        let mut y = vec![0.0; n];
        loop {
            let last = self.h_try >= t_end - t;
            let h = if last { t_end - t } else { self.h_try.min(h_max) };
            self.dp_stages(t, &x, h, &mut y)?;
            // y is the fifth-order solution (the last stage is at it: FSAL).
            let mut err = 0.0;
            for i in 0..n {
                let e = h * (0..7).map(|j| E[j] * self.k[j][i]).sum::<f64>();
                let sc = rtol * self.nominal[i] + rtol * x[i].abs().max(y[i].abs());
                err += (e / sc).powi(2);
            }
            let err = (err / n as f64).sqrt();
            let factor = if err == 0.0 { 5.0 } else { (0.9 * err.powf(-0.2)).clamp(0.2, 5.0) };
            if err <= 1.0 {
                self.x.copy_from_slice(&y);
                self.t = if last { t_end } else { t + h };
                self.dx_now = Some(self.k[6].clone());
                self.stats.steps += 1;
                // The step that ended on t_end says nothing about the next one's size.
                if !last || factor < 1.0 {
                    self.h_try = (h * factor).min(h_max);
                }
                return Ok(());
            }
            self.stats.rejected += 1;
            self.h_try = h * factor;
            if self.h_try < 1e-14 * t.abs().max(1.0) {
                fail!(
                    Experiment,
                    "{}: RK45 step size below 1e-14 s at t = {t} s (the tolerance cannot be met)",
                    self.who()
                );
            }
        }
    }

    /// The stages 2–7 of a Dormand–Prince step of `h` from (t, x), the first (k[0])
    /// given; `y` the fifth-order solution (the last stage is at it: FSAL).
    fn dp_stages(&mut self, t: f64, x: &[f64], h: f64, y: &mut [f64]) -> Result<()> {
        let n = x.len();
        for s in 1..7 {
            for i in 0..n {
                y[i] = x[i] + h * (0..s).map(|j| A[s][j] * self.k[j][i]).sum::<f64>();
            }
            self.eval(if s == 6 { t + h } else { t + C[s] * h }, y, s)?;
        }
        Ok(())
    }

    /// The solver's step of `h` from (t0, x0) without step-size control: the point a
    /// state event is looked for at.
    fn step_from(&mut self, t0: f64, x0: &[f64], h: f64) -> Result<Vec<f64>> {
        match self.solver {
            Solver::Rk4 { .. } => {
                (self.t, self.x) = (t0, x0.to_vec());
                self.rk4(h)?;
                Ok(self.x.clone())
            }
            Solver::Rk45 { .. } => {
                self.eval(t0, x0, 0)?;
                let mut y = vec![0.0; x0.len()];
                self.dp_stages(t0, x0, h, &mut y)?;
                Ok(y)
            }
        }
    }

    /// Whether an event indicator at (t, x) (into `z_new`) is in another domain (z > 0
    /// or z ≤ 0) than at the last accepted point (`z`).
    fn crossed(&mut self, t: f64, x: &[f64]) -> Result<bool> {
        let r = self.inst.set_time(t);
        self.check("fmi2SetTime", r)?;
        let r = self.inst.set_continuous_states(x);
        self.check("fmi2SetContinuousStates", r)?;
        let mut z = std::mem::take(&mut self.z_new);
        let r = self.inst.get_event_indicators(&mut z);
        self.z_new = z;
        self.check_with_time("fmi2GetEventIndicators", t, r)?;
        Ok(self.z.iter().zip(&self.z_new).any(|(a, b)| (*a > 0.0) != (*b > 0.0)))
    }

    /// After a step from (t0, x0) by h to (self.t, self.x): if an event indicator changed
    /// its domain, the first point where it did, by bisection of the step (to 10⁻¹³ of
    /// the time), becomes (self.t, self.x). Whether there was one.
    fn state_event(&mut self, t0: f64, x0: &[f64], h: f64) -> Result<bool> {
        if self.z.is_empty() {
            return Ok(false);
        }
        let (t1, x1) = (self.t, self.x.clone());
        if !self.crossed(t1, &x1)? {
            std::mem::swap(&mut self.z, &mut self.z_new);
            return Ok(false);
        }
        let (mut lo, mut hi, mut x_hi) = (0.0, 1.0, x1);
        let tol = 1e-13 * t0.abs().max(1.0) / h.abs().max(f64::MIN_POSITIVE);
        for _ in 0..200 {
            if hi - lo <= tol {
                break;
            }
            let mid = 0.5 * (lo + hi);
            let y = self.step_from(t0, x0, mid * h)?;
            if self.crossed(t0 + mid * h, &y)? {
                (hi, x_hi) = (mid, y);
            } else {
                lo = mid;
            }
        }
        self.t = if hi == 1.0 { t1 } else { t0 + hi * h };
        self.x = x_hi;
        self.dx_now = None;
        self.stats.state_events += 1;
        Ok(true)
    }

    /// Integrates from self.t to `t_end` (no time event inside; state events are
    /// located and handled).
    fn integrate(&mut self, t_end: f64) -> Result<bool> {
        let (t_start, tried) = (self.t, self.stats.steps + self.stats.rejected);
        while self.t < t_end {
            if self.stats.steps + self.stats.rejected - tried > MAX_STEPS {
                fail!(
                    Experiment,
                    "{}: RK45 took more than {MAX_STEPS} steps from t = {t_start} s and is at t = {} s of {t_end} s: \
                     the model is stiff or the tolerance too tight for this master's explicit solvers \
                     (a stiff model wants an implicit solver, e.g. fmpy's CVode)",
                    self.who(),
                    self.t
                );
            }
            match self.solver {
                Solver::Rk4 { h } => {
                    let n = ((t_end - self.t) / h * (1.0 - 1e-12)).ceil().max(1.0);
                    let hs = (t_end - self.t) / n;
                    for _ in 0..n as u64 {
                        let (t0, x0) = (self.t, if self.z.is_empty() { Vec::new() } else { self.x.clone() });
                        self.rk4(hs)?;
                        let at_event = self.state_event(t0, &x0, hs)?;
                        if self.completed()? || (at_event && self.event()?) {
                            return Ok(true);
                        }
                        if at_event {
                            // The rest of the interval in steps from the event on.
                            return self.integrate(t_end);
                        }
                    }
                    self.t = t_end;
                }
                Solver::Rk45 { rtol, h_max } => {
                    let (t0, x0) = (self.t, if self.z.is_empty() { Vec::new() } else { self.x.clone() });
                    self.rk45(t_end, rtol, h_max)?;
                    let at_event = self.state_event(t0, &x0, self.t - t0)?;
                    if self.completed()? || (at_event && self.event()?) {
                        return Ok(true);
                    }
                }
            }
        }
        Ok(false)
    }

    /// After an accepted step: the FMU at it, `fmi2CompletedIntegratorStep`, and the
    /// event it may ask for. Whether the FMU asked to terminate.
    fn completed(&mut self) -> Result<bool> {
        let x = self.x.clone();
        let r = self.inst.set_time(self.t);
        self.check("fmi2SetTime", r)?;
        let r = self.inst.set_continuous_states(&x);
        self.check("fmi2SetContinuousStates", r)?;
        let r = self.inst.completed_integrator_step();
        let (event, stop) = r.map_err(|e| self.fail(self.inst.call("fmi2CompletedIntegratorStep"), e))?;
        if stop {
            return Ok(true);
        }
        if event {
            return self.event();
        }
        Ok(false)
    }
}

impl Instance for Integrated<'_> {
    fn name(&self) -> &str {
        &self.name
    }
    fn variables(&self) -> &[Var] {
        &self.fmu.vars
    }
    fn var(&self, name: &str) -> Result<&Var> {
        self.fmu.var(name)
    }
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<()> {
        let r = self.inst.get_real(vrs, out);
        self.check("fmi2GetReal", r)
    }
    fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> Result<()> {
        let r = self.inst.get_integer(vrs, out);
        self.check("fmi2GetInteger", r)
    }
    fn get_boolean(&mut self, vrs: &[u32], out: &mut [i32]) -> Result<()> {
        let r = self.inst.get_boolean(vrs, out);
        self.check("fmi2GetBoolean", r)
    }
    fn get_string(&mut self, vrs: &[u32], out: &mut [String]) -> Result<()> {
        let r = self.inst.get_string(vrs, out);
        self.check("fmi2GetString", r)
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        self.setting(vrs, |i| i.set_real(vrs, values))
    }
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<()> {
        self.setting(vrs, |i| i.set_integer(vrs, values))
    }
    fn set_boolean(&mut self, vrs: &[u32], values: &[i32]) -> Result<()> {
        self.setting(vrs, |i| i.set_boolean(vrs, values))
    }
    fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> Result<()> {
        let c: Vec<std::ffi::CString> = values.iter().map(|v| std::ffi::CString::new(*v).unwrap_or_default()).collect();
        self.setting(vrs, |i| i.set_string(vrs, &c))
    }

    fn setup(&mut self, start: f64, stop: f64) -> Result<()> {
        let tol = match self.solver {
            Solver::Rk45 { rtol, .. } => Some(rtol),
            Solver::Rk4 { .. } => None,
        };
        self.t = start;
        let r = self.inst.enter_initialization_mode(tol, start, stop);
        r.map_err(|(call, e)| self.fail(call, e))
    }

    fn exit_init(&mut self) -> Result<()> {
        let r = self.inst.exit_initialization_mode();
        self.check("fmi2ExitInitializationMode", r)?;
        if self.event_iteration()? {
            fail!(Experiment, "{} asked to terminate at its initial event", self.who());
        }
        self.running = true;
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64) -> Result<StepEnd> {
        if (t - self.t).abs() > 1e-9 * t.abs().max(1.0) {
            fail!(Experiment, "{}: a step from t = {t} s, but the states are at t = {} s", self.who(), self.t);
        }
        self.t = t;
        let end = t + h;
        loop {
            if let Some(te) = self.next_event.filter(|&te| te <= self.t) {
                // The event is at the step's start: the step before ended a rounding
                // error short of it (its end t + h below the next step's t). Now, at
                // this step's time.
                self.next_event = None;
                let r = self.inst.set_time(self.t);
                self.check("fmi2SetTime", r)?;
                if self.event()? {
                    return Ok(StepEnd::Terminated(self.t.max(te)));
                }
                continue;
            }
            // An event a rounding error after the step's end (t + h computed short of
            // the grid time it stands for) is this step's: its row shows the event.
            let in_step = |te: f64| te <= end + 1e-12 * end.abs().max(1.0);
            let to = match self.next_event {
                Some(te) if in_step(te) && te > self.t => te,
                _ => end,
            };
            if self.integrate(to)? {
                return Ok(StepEnd::Terminated(self.t));
            }
            if self.next_event == Some(to) && in_step(to) {
                self.next_event = None;
                if self.event()? {
                    return Ok(StepEnd::Terminated(self.t));
                }
            }
            if self.t >= end {
                break;
            }
        }
        // The FMU at t + h with the states there: what the outputs are read from.
        self.t = end;
        let x = self.x.clone();
        let r = self.inst.set_time(end);
        self.check("fmi2SetTime", r)?;
        let r = self.inst.set_continuous_states(&x);
        self.check("fmi2SetContinuousStates", r)?;
        Ok(StepEnd::Done)
    }

    fn terminate(&mut self) -> Result<()> {
        let r = self.inst.terminate();
        self.check("fmi2Terminate", r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tableau is consistent: each row of A sums to its node, the fifth-order
    /// weights (the last row) sum to 1 and the error weights to 0, and the order
    /// conditions up to 4 hold for both solutions.
    #[test]
    fn the_dormand_prince_tableau() {
        for s in 1..7 {
            let row: f64 = A[s].iter().sum();
            assert!((row - C[s]).abs() < 1e-14, "row {s}");
        }
        let b5: Vec<f64> = A[6].iter().copied().chain([0.0]).collect();
        let b4: Vec<f64> = (0..7).map(|j| b5[j] - E[j]).collect();
        for b in [&b5, &b4] {
            let q = |p: i32| (0..7).map(|j| b[j] * C[j].powi(p)).sum::<f64>();
            for p in 0..4 {
                assert!((q(p) - 1.0 / (p + 1) as f64).abs() < 1e-13, "sum b c^{p}");
            }
        }
        assert!(E.iter().sum::<f64>().abs() < 1e-15);
    }
}
