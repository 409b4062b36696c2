//! One FMU instance: the FMI 2.0 Co-Simulation state machine around a [`Model`], or
//! that of Model Exchange ([`me`]).

pub mod me;

use crate::serial::{self, Reader, Writer};
use crate::Api;
use crate::{Error, Logger, Model, Store, Value};
use model_description::{Causality, Initial, ModelInfo, ScalarVariable, VarType, Variability};
use std::ffi::CString;
use std::fmt;

/// The states of FMI 2.0 section 4.2.4 (a synchronous slave never shows
/// `stepInProgress`), and those of Model Exchange (section 3.2.3) after them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmiState {
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    StepCanceled,
    Terminated,
    Error,
    Fatal,
    /// Model Exchange: discrete states may change (after initialisation, and whenever
    /// the host enters it, e.g. to change a tunable parameter).
    EventMode,
    /// Model Exchange: the host's solver integrates the continuous states.
    ContinuousTimeMode,
}

impl FmiState {
    /// The state's name, as FMI 2.0 writes it.
    pub fn name(self) -> &'static str {
        match self {
            FmiState::Instantiated => "Instantiated",
            FmiState::InitializationMode => "InitializationMode",
            FmiState::StepComplete => "StepComplete",
            FmiState::StepFailed => "StepFailed",
            FmiState::StepCanceled => "StepCanceled",
            FmiState::Terminated => "Terminated",
            FmiState::Error => "Error",
            FmiState::Fatal => "Fatal",
            FmiState::EventMode => "EventMode",
            FmiState::ContinuousTimeMode => "ContinuousTimeMode",
        }
    }
}

impl fmt::Display for FmiState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FmiState {
    fn code(self) -> u8 {
        self as u8
    }
    fn from_code(c: u8) -> Option<Self> {
        use FmiState::*;
        [
            Instantiated,
            InitializationMode,
            StepComplete,
            StepFailed,
            StepCanceled,
            Terminated,
            Error,
            Fatal,
            EventMode,
            ContinuousTimeMode,
        ]
        .get(c as usize)
        .copied()
    }
}

/// What an FMI call returns, before it becomes an `fmi2Status`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    Ok,
    Warning,
    Discard,
    Error,
    Fatal,
}

pub type Outcome = Result<Status, Error>;

use FmiState as S;

/// A set of [`FmiState`]s, one bit each: the membership test of every call is one
/// `and`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct States(u16);

impl States {
    pub const fn of(states: &[FmiState]) -> Self {
        let mut bits = 0u16;
        let mut i = 0;
        while i < states.len() {
            bits |= 1 << states[i] as u8;
            i += 1;
        }
        States(bits)
    }

    #[inline(always)]
    pub fn contains(self, s: FmiState) -> bool {
        self.0 & (1 << s as u8) != 0
    }

    /// The states in both sets.
    pub const fn and(self, other: States) -> States {
        States(self.0 & other.0)
    }

    /// The states in either set.
    pub const fn or(self, other: States) -> States {
        States(self.0 | other.0)
    }

    /// The states of `self` not in `other`.
    pub const fn minus(self, other: States) -> States {
        States(self.0 & !other.0)
    }

    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The member states, in the order of [`FmiState`].
    pub fn iter(self) -> impl Iterator<Item = FmiState> {
        (0..16u8).filter(move |b| self.0 & (1 << b) != 0).filter_map(FmiState::from_code)
    }
}

/// The member states, `", "`-separated.
impl fmt::Display for States {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (k, s) in self.iter().enumerate() {
            if k > 0 {
                f.write_str(", ")?;
            }
            write!(f, "{s}")?;
        }
        Ok(())
    }
}

/// States in which a group of functions may be called (FMI 2.0, tables in 4.2.4 and,
/// for Model Exchange, 3.2.3). An instance is of one interface, so its states are
/// those of one table only: a set may hold states of both.
pub mod allowed {
    use super::FmiState::*;
    use super::States;
    /// The states of one interface only.
    const STEPPING: States = States::of(&[StepComplete, StepFailed, StepCanceled]);
    const BETWEEN_EVENTS: States = States::of(&[EventMode, ContinuousTimeMode]);
    pub const SETUP: States = States::of(&[Instantiated]);
    pub const EXIT_INIT: States = States::of(&[InitializationMode]);
    pub const TERMINATE: States = States::of(&[StepComplete, StepFailed, EventMode, ContinuousTimeMode]);
    pub const GET: States = States::of(&[InitializationMode, Terminated, Error]).or(STEPPING).or(BETWEEN_EVENTS);
    pub const RESET: States = GET.or(SETUP);
    pub const SET: States =
        States::of(&[Instantiated, InitializationMode, StepComplete, EventMode, ContinuousTimeMode]);
    pub const FMU_STATE: States = RESET;
    pub const DO_STEP: States = States::of(&[StepComplete]);
    pub const STATUS: States = States::of(&[StepComplete, StepFailed, Terminated]);
    pub const DERIVATIVES: States = GET;
    /// Every state of a Co-Simulation instance, and of a Model Exchange one.
    pub const CO_SIMULATION: States = RESET.or(States::of(&[Fatal])).minus(BETWEEN_EVENTS);
    pub const MODEL_EXCHANGE: States = RESET.or(States::of(&[Fatal])).minus(STEPPING);
    // Model Exchange only (FMI 2.0, 3.2.3).
    pub const ENTER_EVENT_MODE: States = States::of(&[EventMode, ContinuousTimeMode]);
    pub const NEW_DISCRETE_STATES: States = States::of(&[EventMode]);
    pub const ENTER_CONTINUOUS_TIME_MODE: States = States::of(&[EventMode]);
    pub const COMPLETED_INTEGRATOR_STEP: States = States::of(&[ContinuousTimeMode]);
    pub const SET_TIME: States = States::of(&[EventMode, ContinuousTimeMode]);
    pub const SET_CONTINUOUS_STATES: States = States::of(&[ContinuousTimeMode]);
    pub const GET_CONTINUOUS_STATES: States =
        States::of(&[InitializationMode, EventMode, ContinuousTimeMode, Terminated, Error]);
    pub const GET_DERIVATIVES: States = States::of(&[EventMode, ContinuousTimeMode, Terminated, Error]);
    pub const GET_NOMINALS: States = States::of(&[Instantiated, EventMode, ContinuousTimeMode, Terminated, Error]);
}

/// Everything an FMU state snapshot holds.
#[derive(Clone)]
struct Core<M> {
    state: FmiState,
    store: Store,
    model: Option<M>,
    /// Parameters or inputs changed before the end of initialisation: rebuild the model.
    model_stale: bool,
    /// Inputs changed since the outputs were computed (direct feedthrough).
    outputs_dirty: bool,
    time: f64,
    start_time: f64,
    stop_time: Option<f64>,
    /// Model Exchange: the continuous states (empty for Co-Simulation).
    x: Vec<f64>,
}

impl<M: Model> Core<M> {
    /// A core with `nx` continuous states (0 for Co-Simulation).
    fn new(nx: usize) -> Self {
        Core {
            state: S::Instantiated,
            store: Store::from_start(M::info()),
            model: None,
            model_stale: true,
            outputs_dirty: true,
            time: 0.0,
            start_time: 0.0,
            stop_time: None,
            x: vec![0.0; nx],
        }
    }
}

/// What the FMI calls of one instance act on. The exported functions reach it through
/// a [`Component`](crate::export::Component), which holds it in an `UnsafeCell` beside
/// the magic number and the busy flag.
pub struct Instance<M: Model> {
    pub logger: Logger,
    core: Core<M>,
    /// The FMU states this instance created and has not freed (from `Box::into_raw`;
    /// the pointers kept here, not the caller's copies, are the ones dereferenced).
    fmu_states: Vec<*mut Core<M>>,
    /// Keeps the strings returned by fmi2GetString alive until the next call.
    string_buf: Vec<CString>,
    /// `fmuResourceLocation` as a path, if the master gave a `file:` URI.
    resources: Option<std::path::PathBuf>,
    /// Instantiated as `fmi2ModelExchange` (for the life of the instance).
    me: bool,
    /// The C API the instance was made through.
    api: Api,
    /// FMI 3.0's `earlyReturnAllowed`: steps may stop at the model's events.
    early_return: bool,
    /// The Real inputs settable in the current state, for the setters' fast path.
    inputs: InputBounds,
    /// What a Real getter reads, by value reference, for its fast path ([`real_kinds`]).
    real_kinds: Vec<u8>,
}

/// A Real a getter reads as it is (a parameter, an input).
const REAL_AS_IS: u8 = 1;
/// A Real the model computes before it is read (an output, a local, a calculated
/// parameter).
const REAL_COMPUTED: u8 = 2;

/// Per value reference, what [`Instance::get`] makes of a Real there: [`REAL_AS_IS`],
/// [`REAL_COMPUTED`], or 0 for anything else (not a Real, or a value reference that is not
/// the variable's index): the general path decides there, and says why it refuses.
fn real_kinds<M: Model>() -> Vec<u8> {
    (M::info().variables.iter().enumerate())
        .map(|(i, v)| match v.value_reference as usize == i && v.ty == VarType::Real {
            false => 0,
            true if computed(v) => REAL_COMPUTED,
            true => REAL_AS_IS,
        })
        .collect()
}

/// Whether the model computes `v` before a getter reads it (an output, a local, a
/// calculated parameter).
fn computed(v: &ScalarVariable) -> bool {
    matches!(v.causality, Causality::Output | Causality::Local | Causality::CalculatedParameter)
}

/// The Real inputs a setter may write in one state, by value reference: the range a
/// value must lie in, (NaN, NaN) for every other variable (the general path decides
/// there, and says why it refuses). Derived from the model description and the
/// state, rebuilt when the state changed: no part of the instance's state.
struct InputBounds {
    state: Option<FmiState>,
    bounds: Vec<(f64, f64)>,
}

impl InputBounds {
    fn of<M: Model>(state: FmiState) -> Self {
        let info = M::info();
        let bounds = (info.variables.iter().enumerate())
            .map(|(i, v)| {
                let plain = v.value_reference as usize == i
                    && v.ty == VarType::Real
                    && v.causality == Causality::Input
                    && allowed::SET.contains(state)
                    && settable(state, v);
                match plain {
                    true => (v.min.unwrap_or(f64::NEG_INFINITY), v.max.unwrap_or(f64::INFINITY)),
                    false => (f64::NAN, f64::NAN),
                }
            })
            .collect();
        InputBounds { state: Some(state), bounds }
    }
}

#[inline(always)]
fn state_ok(api: Api, state: FmiState, allowed: States, func: &'static str) -> Result<(), Error> {
    if allowed.contains(state) {
        Ok(())
    } else {
        Err(state_error(api, state, allowed, func))
    }
}

#[cold]
#[inline(never)]
fn state_error(api: Api, state: FmiState, allowed: States, func: &'static str) -> Error {
    Error::State { api, func: api.name(func), state, allowed }
}

/// Why a getter refused `vr`.
#[cold]
#[inline(never)]
fn get_error(info: &ModelInfo, func: &str, vr: u32) -> Error {
    Error::Variable(match info.index_of(vr).map(|i| &info.variables[i]) {
        None => format!("{func}: value reference {vr} is not a variable of {}", info.model_name),
        Some(v) => format!("{func}: value reference {vr} is \"{}\", a {} variable", v.name, type_name(v.ty)),
    })
}

/// Whether `v` may be set in `state` (FMI 2.0, conditions (1)–(3) of the state table).
#[inline(always)]
fn settable(state: FmiState, v: &ScalarVariable) -> bool {
    if v.variability == Variability::Constant {
        return false;
    }
    let input = v.causality == Causality::Input;
    match state {
        S::Instantiated => input || matches!(v.initial, Some(Initial::Exact | Initial::Approx)),
        S::InitializationMode => input || v.initial == Some(Initial::Exact),
        S::StepComplete | S::EventMode => {
            input || (v.causality == Causality::Parameter && v.variability == Variability::Tunable)
        }
        // Model Exchange between events: continuous-time inputs only.
        S::ContinuousTimeMode => input && v.variability == Variability::Continuous,
        _ => false,
    }
}

fn type_name(t: VarType) -> &'static str {
    match t {
        VarType::Real => "Real",
        VarType::Integer => "Integer",
        VarType::Boolean => "Boolean",
        VarType::String => "String",
    }
}

/// Whether [`check_range`] accepts `x` (the same test, without the message).
#[inline(always)]
fn in_range(v: &ScalarVariable, x: &Value) -> bool {
    let num = match x {
        Value::Real(r) => {
            if !r.is_finite() {
                return false;
            }
            *r
        }
        Value::Integer(i) => *i as f64,
        _ => return true,
    };
    !v.min.is_some_and(|min| num < min) && !v.max.is_some_and(|max| num > max)
}

/// Whether `x` is a non-finite Real for an input the model takes such values on
/// ([`Model::NON_FINITE_INPUTS`]).
#[inline(always)]
fn non_finite_input<M: Model>(v: &ScalarVariable, vr: u32, x: &Value) -> bool {
    matches!(x, Value::Real(r) if !r.is_finite())
        && v.causality == Causality::Input
        && M::NON_FINITE_INPUTS.contains(&vr)
}

/// Why `x` is outside its variable's declaration (not finite, below min, above max),
/// if it is.
fn range_problem(v: &ScalarVariable, x: &Value) -> Option<String> {
    let num = match x {
        Value::Real(r) => {
            if !r.is_finite() {
                return Some(format!("\"{}\" = {r} is not a finite number", v.name));
            }
            *r
        }
        Value::Integer(i) => *i as f64,
        _ => return None,
    };
    // The unit text is made on the error paths only (no allocation per call).
    let unit = || v.unit.as_deref().map(|u| format!(" {u}")).unwrap_or_default();
    if let Some(min) = v.min {
        if num < min {
            let unit = unit();
            return Some(format!("\"{}\" = {num}{unit} is below its minimum {min}{unit}", v.name));
        }
    }
    if let Some(max) = v.max {
        if num > max {
            let unit = unit();
            return Some(format!("\"{}\" = {num}{unit} is above its maximum {max}{unit}", v.name));
        }
    }
    None
}

impl<M: Model> Instance<M> {
    pub fn new(logger: Logger) -> Self {
        Self::with_resources(logger, None)
    }

    /// An instance whose model may read files under `resources` (the FMU's
    /// `resources/` folder).
    pub fn with_resources(logger: Logger, resources: Option<std::path::PathBuf>) -> Self {
        Instance {
            logger,
            core: Core::new(0),
            fmu_states: Vec::new(),
            string_buf: Vec::new(),
            resources,
            me: false,
            api: Api::Fmi2,
            early_return: false,
            inputs: InputBounds { state: None, bounds: Vec::new() },
            real_kinds: real_kinds::<M>(),
        }
    }

    /// A Model Exchange instance (the model must have [`Model::MODEL_EXCHANGE`]).
    pub fn model_exchange(logger: Logger, resources: Option<std::path::PathBuf>) -> Self {
        let mut inst = Self::with_resources(logger, resources);
        inst.core = Core::new(M::STATES.len());
        inst.me = true;
        inst
    }

    /// Whether this is a Model Exchange instance.
    pub fn is_model_exchange(&self) -> bool {
        self.me
    }

    /// The instance made through `api` (the default is FMI 2.0): its messages name
    /// that API's functions and states, and its serialised states carry its magic.
    pub fn with_api(mut self, api: Api) -> Self {
        self.api = api;
        self
    }

    pub fn api(&self) -> Api {
        self.api
    }

    /// The instance whose master allows early return from a step (FMI 3.0).
    pub fn with_early_return(mut self, allowed: bool) -> Self {
        self.early_return = allowed;
        self
    }

    pub fn early_return(&self) -> bool {
        self.early_return
    }

    pub fn state(&self) -> FmiState {
        self.core.state
    }

    pub fn time(&self) -> f64 {
        self.core.time
    }

    pub fn store(&self) -> &Store {
        &self.core.store
    }

    pub fn model(&self) -> Option<&M> {
        self.core.model.as_ref()
    }

    #[inline(always)]
    pub(crate) fn check_state(&self, allowed: States, func: &'static str) -> Result<(), Error> {
        state_ok(self.api, self.core.state, allowed, func).map_err(|e| self.of_interface(e))
    }

    /// A state error names the allowed states of this instance's interface only; a
    /// function of the other interface is refused as such.
    #[cold]
    #[inline(never)]
    fn of_interface(&self, e: Error) -> Error {
        let Error::State { api, func, state, allowed } = e else { return e };
        let (mine, kind, other) = if self.me {
            (allowed::MODEL_EXCHANGE, "Model Exchange", "Co-Simulation")
        } else {
            (allowed::CO_SIMULATION, "Co-Simulation", "Model Exchange")
        };
        let allowed = allowed.and(mine);
        if allowed.is_empty() {
            Error::Unsupported(format!("{func} is a {other} function; this is a {kind} instance (state {state})"))
        } else {
            Error::State { api, func, state, allowed }
        }
    }

    /// Builds the model if parameters changed, then recomputes outputs if inputs did.
    /// The error is the model's message.
    fn ensure_outputs(&mut self) -> Result<(), String> {
        let c = &mut self.core;
        if c.model.is_none() || c.model_stale {
            let mut m = M::new_in(&c.store, &self.logger, self.resources.as_deref())?;
            if self.me {
                // The states before initialisation ends are the model's initial ones
                // (the parameters they follow from may still change).
                m.initial_states(&c.store, &mut c.x);
            }
            c.model = Some(m);
            c.model_stale = false;
            c.outputs_dirty = true;
        }
        if c.outputs_dirty {
            if let Some(m) = c.model.as_mut() {
                if self.me {
                    m.continuous_outputs(&mut c.store, c.time, &c.x);
                } else {
                    m.outputs(&mut c.store);
                }
            }
            c.outputs_dirty = false;
        }
        Ok(())
    }

    /// Like `ensure_outputs`, but a lazy model computes only the outputs in `vrs`
    /// (the others stay dirty).
    #[inline(always)]
    fn ensure_outputs_for(&mut self, vrs: &[u32]) -> Result<(), String> {
        if !M::LAZY_OUTPUTS || self.me {
            return self.ensure_outputs();
        }
        let c = &mut self.core;
        if c.model.is_none() || c.model_stale {
            return self.ensure_outputs();
        }
        if c.outputs_dirty {
            if let Some(m) = c.model.as_mut() {
                c.outputs_dirty = !m.outputs_for(&mut c.store, vrs);
            }
        }
        Ok(())
    }

    pub fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: Option<f64>) -> Outcome {
        let f = self.api.name("fmi2SetupExperiment");
        self.check_state(allowed::SETUP, f)?;
        if !start.is_finite() {
            return Err(Error::Argument(format!("{f}: startTime = {start} is not finite")));
        }
        if let Some(stop) = stop {
            if !stop.is_finite() || stop < start {
                return Err(Error::Argument(format!(
                    "{f}: stopTime = {stop} is not a finite time after startTime = {start}"
                )));
            }
        }
        if let Some(t) = tolerance {
            // 0 is what OMSimulator passes (toleranceDefined = true) when its system has no
            // relativeTolerance: taken, as any tolerance is. The models are integrated
            // exactly; a tolerance has nothing to tune.
            if !(t.is_finite() && t >= 0.0) {
                return Err(Error::Argument(format!("{f}: tolerance = {t} must be a number >= 0")));
            }
        }
        self.core.start_time = start;
        self.core.time = start;
        self.core.stop_time = stop;
        Ok(Status::Ok)
    }

    pub fn enter_initialization_mode(&mut self) -> Outcome {
        self.check_state(allowed::SETUP, "fmi2EnterInitializationMode")?;
        self.core.state = S::InitializationMode;
        Ok(Status::Ok)
    }

    pub fn exit_initialization_mode(&mut self) -> Outcome {
        let f = self.api.name("fmi2ExitInitializationMode");
        self.check_state(allowed::EXIT_INIT, f)?;
        self.ensure_outputs().map_err(|e| Error::Model(format!("{f}: initialisation failed: {e}")))?;
        self.core.state = if self.me { S::EventMode } else { S::StepComplete };
        Ok(Status::Ok)
    }

    pub fn terminate(&mut self) -> Outcome {
        self.check_state(allowed::TERMINATE, "fmi2Terminate")?;
        self.core.state = S::Terminated;
        Ok(Status::Ok)
    }

    pub fn reset(&mut self) -> Outcome {
        self.check_state(allowed::RESET, "fmi2Reset")?;
        self.core = Core::new(self.core.x.len());
        Ok(Status::Ok)
    }

    /// Checks that `x` may be set on `vr` now: the variable exists, has type `ty`, is
    /// settable in this state and `x` is in its range. Returns its index and whether it
    /// is a tunable parameter changed between steps. The checks run without building
    /// any message; a refused value gets its message from [`Instance::set_error`].
    #[inline(always)]
    fn check_set(&self, func: &str, ty: VarType, vr: u32, x: &Value) -> Result<(usize, bool), Error> {
        let info = M::info();
        let state = self.core.state;
        if let Some(i) = info.index_of(vr) {
            let v = &info.variables[i];
            if v.ty == ty
                && settable(state, v)
                && (in_range(v, x) || non_finite_input::<M>(v, vr, x))
                && (v.causality != Causality::Input || M::check_input(vr, x).is_ok())
            {
                let between_steps = matches!(state, S::StepComplete | S::EventMode);
                return Ok((i, between_steps && v.causality == Causality::Parameter));
            }
        }
        Err(Error::Variable(self.set_error(func, ty, vr, x)))
    }

    /// Why [`Instance::check_set`] refused `x` for `vr`.
    #[cold]
    #[inline(never)]
    fn set_error(&self, func: &str, ty: VarType, vr: u32, x: &Value) -> String {
        let info = M::info();
        let state = self.core.state;
        let Some(i) = info.index_of(vr) else {
            return format!("{func}: value reference {vr} is not a variable of {}", info.model_name);
        };
        let v = &info.variables[i];
        if v.ty != ty {
            return format!("{func}: value reference {vr} is \"{}\", a {} variable", v.name, type_name(v.ty));
        }
        if !settable(state, v) {
            let var = match v.causality {
                Causality::Parameter => format!("parameter {:?}", v.variability).to_lowercase(),
                _ => v.causality_name().to_string(),
            };
            return format!("{func}: \"{}\" ({var}) cannot be set in state {state}", v.name);
        }
        if let Some(e) = range_problem(v, x).filter(|_| !non_finite_input::<M>(v, vr, x)) {
            return format!("{func}: {e}; value not applied");
        }
        match M::check_input(vr, x) {
            Err(e) => format!("{func}: {e}; value not applied"),
            Ok(()) => format!("{func}: value reference {vr}: value refused"),
        }
    }

    /// All-or-nothing setter: every value is checked before any is applied.
    pub fn set(&mut self, func: &'static str, ty: VarType, vrs: &[u32], values: &[Value]) -> Outcome {
        self.check_state(allowed::SET, func)?;
        let mut tunable = false;
        for (&vr, x) in vrs.iter().zip(values) {
            tunable |= self.check_set(func, ty, vr, x)?.1;
        }
        // Every value reference was found above (no index vector: no allocation).
        let info = M::info();
        let indices = vrs.iter().map(|&vr| info.index_of(vr).unwrap_or(usize::MAX));
        if tunable {
            return self.tune(func, indices.zip(values.iter().cloned()));
        }
        let c = &mut self.core;
        for (i, x) in indices.zip(values) {
            c.store.put(i, x.clone());
        }
        self.touched();
        Ok(Status::Ok)
    }

    /// `fmi2SetReal`: [`Instance::set`] for Reals, without building a `Value` per
    /// element (the commonest call of a co-simulation: inputs at every step). The same
    /// checks in the same order, the same all-or-nothing rule.
    #[inline(always)]
    pub fn set_reals(&mut self, func: &'static str, vrs: &[u32], xs: &[f64]) -> Outcome {
        if self.set_inputs(vrs, xs) {
            self.touched();
            return Ok(Status::Ok);
        }
        self.set_reals_checked(func, vrs, xs)
    }

    /// [`Instance::set_reals`] beyond the inputs' fast path: every value checked, and
    /// every refusal explained (out of the common call's way).
    #[inline(never)]
    fn set_reals_checked(&mut self, func: &'static str, vrs: &[u32], xs: &[f64]) -> Outcome {
        self.check_state(allowed::SET, func)?;
        let mut tunable = false;
        for (&vr, &x) in vrs.iter().zip(xs) {
            tunable |= self.check_set(func, VarType::Real, vr, &Value::Real(x))?.1;
        }
        let info = M::info();
        let indices = vrs.iter().map(|&vr| info.index_of(vr).unwrap_or(usize::MAX));
        if tunable {
            return self.tune(func, indices.zip(xs.iter().map(|&x| Value::Real(x))));
        }
        let c = &mut self.core;
        for (i, &x) in indices.zip(xs) {
            c.store.put_real(i, x);
        }
        self.touched();
        Ok(Status::Ok)
    }

    /// The setters' fast path: when every value is a finite one for a Real input
    /// settable now, within its range and accepted by the model, writes them all and
    /// says so; otherwise writes nothing (the general path then checks each value and
    /// names what it refuses). The same outcome as the general path, with one range
    /// test per value instead of the variable's declaration read field by field.
    #[inline(always)]
    fn set_inputs(&mut self, vrs: &[u32], xs: &[f64]) -> bool {
        let state = self.core.state;
        if self.inputs.state != Some(state) {
            self.inputs = InputBounds::of::<M>(state);
        }
        let b = &self.inputs.bounds;
        for (&vr, &x) in vrs.iter().zip(xs) {
            let Some(&(lo, hi)) = b.get(vr as usize) else { return false };
            // x − x is 0 for a finite x only; NaN bounds fail every test.
            #[allow(clippy::eq_op)]
            if !(x - x == 0.0 && x >= lo && x <= hi) || M::check_input(vr, &Value::Real(x)).is_err() {
                return false;
            }
        }
        for (&vr, &x) in vrs.iter().zip(xs) {
            self.core.store.put_real(vr as usize, x);
        }
        true
    }

    /// Tunable parameters between steps: the model checks and applies them now, on a
    /// copy of the store, so a rejected value changes nothing.
    fn tune(&mut self, func: &str, values: impl Iterator<Item = (usize, Value)>) -> Outcome {
        let c = &mut self.core;
        let mut next = c.store.clone();
        for (i, x) in values {
            next.put(i, x);
        }
        let Some(model) = c.model.as_mut() else { return Err(Error::Internal("no model after initialisation")) };
        model.tune(&next, &self.logger).map_err(|e| Error::Model(format!("{func}: {e}; value not applied")))?;
        c.store = next;
        self.touched();
        Ok(Status::Ok)
    }

    /// After a set: the model is rebuilt before initialisation ends, and the outputs
    /// are recomputed before they are read.
    #[inline(always)]
    fn touched(&mut self) {
        let c = &mut self.core;
        if matches!(c.state, S::Instantiated | S::InitializationMode) {
            c.model_stale = true;
        }
        c.outputs_dirty = true;
    }

    /// `fmi2GetReal`: [`Instance::get`] for Reals, each value handed to `out` as an f64.
    /// The common call (Co-Simulation, a state that allows it, every value reference a
    /// Real of the model) takes the same values, the outputs computed first, from a table
    /// made once instead of each variable's declaration; any other goes the general way.
    #[inline(always)]
    pub fn get_reals(&mut self, func: &'static str, vrs: &[u32], out: &mut impl FnMut(usize, f64)) -> Outcome {
        if !self.me && allowed::GET.contains(self.core.state) {
            let (mut plain, mut computed) = (true, false);
            for &vr in vrs {
                match self.real_kinds.get(vr as usize) {
                    Some(&REAL_AS_IS) => {}
                    Some(&REAL_COMPUTED) => computed = true,
                    _ => {
                        plain = false;
                        break;
                    }
                }
            }
            if plain {
                if computed {
                    self.ensure_outputs_for(vrs)
                        .map_err(|e| Error::Model(format!("{func}: cannot compute the outputs: {e}")))?;
                }
                let values = self.core.store.values();
                for (k, &vr) in vrs.iter().enumerate() {
                    out(k, crate::export::real_of(&values[vr as usize]));
                }
                return Ok(Status::Ok);
            }
        }
        self.get(func, VarType::Real, vrs, &mut |k, v| out(k, crate::export::real_of(v)))
    }

    /// Reads values; computes outputs first if anything they depend on changed.
    #[inline(always)]
    pub fn get<F: FnMut(usize, &Value) + ?Sized>(
        &mut self,
        func: &'static str,
        ty: VarType,
        vrs: &[u32],
        out: &mut F,
    ) -> Outcome {
        self.check_state(allowed::GET, func)?;
        let info = M::info();
        let mut needs_model = false;
        for &vr in vrs {
            match info.index_of(vr).map(|i| &info.variables[i]) {
                Some(v) if v.ty == ty => needs_model |= computed(v),
                _ => return Err(get_error(info, func, vr)),
            }
        }
        if needs_model {
            self.ensure_outputs_for(vrs)
                .map_err(|e| Error::Model(format!("{func}: cannot compute the outputs: {e}")))?;
        }
        let values = self.core.store.values();
        if self.me && needs_model {
            // The host's solver may set any finite states, also ones where a value
            // overflows: refused by name (a Co-Simulation step refuses such a state).
            self.finite_values(func, vrs)?;
        }
        for (k, &vr) in vrs.iter().enumerate() {
            out(k, &values[info.index_of(vr).unwrap_or(0)]);
        }
        Ok(Status::Ok)
    }

    /// Error if a Real among `vrs` is not finite.
    fn finite_values(&self, func: &str, vrs: &[u32]) -> Result<(), Error> {
        let info = M::info();
        for &vr in vrs {
            let i = info.index_of(vr).unwrap_or(0);
            if let Value::Real(x) = self.core.store.values()[i] {
                if !x.is_finite() {
                    return Err(Error::Model(format!(
                        "{func}: \"{}\" = {x} at t = {} s: the continuous states are too large for the model",
                        info.variables[i].name, self.core.time
                    )));
                }
            }
        }
        Ok(())
    }

    /// Reads the FMI 3.0 array output `vr` into `out` (its length, checked by the
    /// caller): the model is built and its outputs brought up to date first.
    pub(crate) fn get_array(&mut self, func: &'static str, vr: u32, out: &mut [f64]) -> Outcome {
        self.check_state(allowed::GET, func)?;
        self.ensure_outputs().map_err(|e| Error::Model(format!("{func}: cannot compute the outputs: {e}")))?;
        let c = &mut self.core;
        let Some(model) = c.model.as_mut() else { return Err(Error::Internal("no model after initialisation")) };
        model.array(&c.store, vr, out).map_err(|e| Error::Model(format!("{func}: {e}")))?;
        Ok(Status::Ok)
    }

    /// Reads String values into the instance's string buffer, which keeps them alive
    /// until the next call (what fmi2GetString / fmi3GetString hand out): one
    /// NUL-terminated copy per value reference, in order.
    pub(crate) fn get_strings(&mut self, func: &'static str, vrs: &[u32]) -> Result<(Status, &[CString]), Error> {
        let mut texts = Vec::with_capacity(vrs.len());
        let r = self.get(func, VarType::String, vrs, &mut |_, v| {
            if let Value::String(s) = v {
                texts.push(CString::new(s.replace('\0', "")).unwrap_or_default());
            }
        })?;
        self.string_buf = texts;
        Ok((r, &self.string_buf))
    }

    #[inline(always)]
    pub fn do_step(&mut self, t: f64, h: f64) -> Outcome {
        self.step(t, h, false).map(|(s, _)| s)
    }

    /// FMI 3.0's step with `earlyReturnAllowed`: the model may stop at an event inside
    /// the step ([`Model::step_to_event`]); returns whether it did. The instance's time
    /// is then the event's, where the next step starts.
    pub fn do_step_early(&mut self, t: f64, h: f64) -> Result<(Status, bool), Error> {
        self.step(t, h, true)
    }

    #[inline(always)]
    fn step(&mut self, t: f64, h: f64, early: bool) -> Result<(Status, bool), Error> {
        let f = self.api.name("fmi2DoStep");
        self.check_state(allowed::DO_STEP, f)?;
        if !(h.is_finite() && h >= 0.0) {
            return Err(Error::Argument(format!("{f}: communicationStepSize = {h} must be a finite number >= 0")));
        }
        let c = &mut self.core;
        let tol = 1e-8 * c.time.abs().max(1.0);
        if !t.is_finite() || (t - c.time).abs() > tol {
            return Err(Error::Argument(format!(
                "{f}: currentCommunicationPoint = {t} s does not match the FMU's time {} s",
                c.time
            )));
        }
        if h == 0.0 {
            // A step of zero length (event iteration in some masters): nothing moves.
            return Ok((Status::Ok, false));
        }
        let Some(model) = c.model.as_mut() else { return Err(Error::Internal("no model after initialisation")) };
        let stepped = if early {
            model.step_to_event(&c.store, t, h, &self.logger)
        } else {
            model.step(&c.store, t, h, &self.logger).map(|()| None)
        };
        let event = match stepped {
            Ok(event) => event,
            Err(e) => {
                c.state = S::Error;
                return Err(Error::Model(format!("{f}: step from t = {t} s failed: {e}. The instance kept the state of t = {t} s; restore a saved FMU state or reset it")));
            }
        };
        if M::LAZY_OUTPUTS {
            c.outputs_dirty = true;
        } else {
            model.outputs(&mut c.store);
            c.outputs_dirty = false;
        }
        match event {
            // An event inside the step (checked: t <= t_e < t + h).
            Some(te) if te >= t && te < t + h => {
                c.time = te;
                Ok((Status::Ok, true))
            }
            Some(te) => {
                c.state = S::Error;
                Err(Error::Internal(if te.is_finite() {
                    "the model returned early at a time outside the step"
                } else {
                    "the model returned early at a time that is not a number"
                }))
            }
            None => {
                // Take the master's clock as the reference, so rounding cannot accumulate.
                c.time = t + h;
                Ok((Status::Ok, false))
            }
        }
    }

    // ---- FMU state -------------------------------------------------------------

    /// The state behind the caller's `p`, if this instance made it and has not freed it.
    fn owned(&self, p: *mut std::ffi::c_void) -> Option<*mut Core<M>> {
        if p.is_null() {
            return None;
        }
        self.fmu_states.iter().copied().find(|&q| q as *mut std::ffi::c_void == p)
    }

    /// `fmi2GetFMUstate`: a new snapshot, or an update of one this instance made.
    pub fn get_fmu_state(&mut self, current: *mut std::ffi::c_void) -> Result<*mut std::ffi::c_void, Error> {
        let f = self.api.name("fmi2GetFMUstate");
        self.check_state(allowed::FMU_STATE, f)?;
        let snap = self.core.clone();
        self.keep_snapshot(snap, current, f)
    }

    /// Stores a snapshot in a new FMU state, or in `current` if this instance made it.
    fn keep_snapshot(
        &mut self,
        snap: Core<M>,
        current: *mut std::ffi::c_void,
        func: &str,
    ) -> Result<*mut std::ffi::c_void, Error> {
        if current.is_null() {
            let p = Box::into_raw(Box::new(snap));
            self.fmu_states.push(p);
            Ok(p as *mut _)
        } else if let Some(q) = self.owned(current) {
            // SAFETY: `q` came from `Box::into_raw` and is still in `fmu_states`, so it
            // is live; this instance is its only owner and `&mut self` is exclusive.
            unsafe { *q = snap };
            Ok(current)
        } else {
            Err(Error::Argument(format!("{func}: *FMUstate is neither NULL nor a state of this instance")))
        }
    }

    fn snapshot(&self, p: *mut std::ffi::c_void, func: &str) -> Result<&Core<M>, Error> {
        if let Some(q) = self.owned(p) {
            // SAFETY: live and owned by this instance (see `keep_snapshot`); nothing
            // writes to it while `&self` is borrowed.
            Ok(unsafe { &*q })
        } else if p.is_null() {
            Err(Error::Argument(format!("{func}: FMUstate is NULL")))
        } else {
            Err(Error::Argument(format!(
                "{func}: FMUstate was not created by this instance (or was freed); states move between instances through {} / {}",
                self.api.name("fmi2SerializeFMUstate"),
                self.api.name("fmi2DeSerializeFMUstate")
            )))
        }
    }

    pub fn set_fmu_state(&mut self, p: *mut std::ffi::c_void) -> Outcome {
        let f = self.api.name("fmi2SetFMUstate");
        self.check_state(allowed::FMU_STATE, f)?;
        let snap = self.snapshot(p, f)?.clone();
        self.core = snap;
        Ok(Status::Ok)
    }

    pub fn free_fmu_state(&mut self, p: *mut std::ffi::c_void) -> Outcome {
        if p.is_null() {
            return Ok(Status::Ok);
        }
        let Some(q) = self.owned(p) else {
            return Err(Error::Argument(format!(
                "{}: FMUstate was not created by this instance (or was already freed)",
                self.api.name("fmi2FreeFMUstate")
            )));
        };
        self.fmu_states.retain(|&r| r != q);
        // SAFETY: from `Box::into_raw`, live, and no longer listed: freed exactly once.
        drop(unsafe { Box::from_raw(q) });
        Ok(Status::Ok)
    }

    pub fn serialize_fmu_state(&self, p: *mut std::ffi::c_void, func: &'static str) -> Result<Vec<u8>, Error> {
        self.check_state(allowed::FMU_STATE, func)?;
        let core = self.snapshot(p, func)?;
        let mut w = Writer::default();
        w.u8(core.state.code());
        w.f64(core.time);
        w.f64(core.start_time);
        match core.stop_time {
            Some(t) => {
                w.u8(1);
                w.f64(t)
            }
            None => {
                w.u8(0);
                w.f64(0.0)
            }
        }
        w.u32(core.store.values().len() as u32);
        for v in core.store.values() {
            match v {
                Value::Real(x) => {
                    w.u8(0);
                    w.f64(*x)
                }
                Value::Integer(i) => {
                    w.u8(1);
                    w.i32(*i)
                }
                Value::Boolean(b) => {
                    w.u8(2);
                    w.u8(*b as u8)
                }
                Value::String(s) => {
                    w.u8(3);
                    w.str(s)
                }
            }
        }
        match (&core.model, core.model_stale) {
            (Some(m), false) => {
                w.u8(1);
                let mut mw = Writer::default();
                m.save(&mut mw);
                w.bytes(&mw.buf);
            }
            _ => w.u8(0),
        }
        if self.me {
            // Model Exchange: the continuous states after everything else (a
            // Co-Simulation state has none: its bytes are as they always were).
            w.u32(core.x.len() as u32);
            for &x in &core.x {
                w.f64(x);
            }
        }
        Ok(serial::seal_layout(self.api, M::info().guid, M::STATE_LAYOUT, &w.buf))
    }

    fn parse_core(&self, data: &[u8]) -> Result<Core<M>, serial::Error> {
        use serial::Error::Content;
        let info = M::info();
        let (layout, payload) = serial::unseal_layout(self.api, info.guid, data)?;
        let mut r = Reader::new(payload);
        let state = FmiState::from_code(r.u8()?).ok_or_else(|| Content("unknown instance state".into()))?;
        if state == S::Fatal {
            return Err(Content("the state was saved from a Fatal instance".into()));
        }
        let cs_only = matches!(state, S::StepComplete | S::StepFailed | S::StepCanceled);
        let me_only = matches!(state, S::EventMode | S::ContinuousTimeMode);
        if (self.me && cs_only) || (!self.me && me_only) {
            let kind = if self.me { "Model Exchange" } else { "Co-Simulation" };
            return Err(Content(format!("state {} is not one of a {kind} instance", self.api.state_name(state))));
        }
        let time = r.finite("time")?;
        let start_time = r.finite("start time")?;
        let has_stop = r.u8()?;
        let stop = r.f64()?;
        let stop_time = match has_stop {
            0 => None,
            1 if stop.is_finite() => Some(stop),
            _ => return Err(Content("bad stop time".into())),
        };
        let n = r.u32()? as usize;
        if n != info.variables.len() {
            return Err(Content(format!("{n} variables, {} has {}", info.model_name, info.variables.len())));
        }
        let mut values = Vec::with_capacity(n);
        for v in info.variables {
            let x = match r.u8()? {
                0 => Value::Real(r.f64()?),
                1 => Value::Integer(r.i32()?),
                2 => match r.u8()? {
                    0 => Value::Boolean(false),
                    1 => Value::Boolean(true),
                    b => return Err(Content(format!("\"{}\": {b} is not a Boolean", v.name))),
                },
                3 => Value::String(r.str()?.to_owned()),
                t => return Err(Content(format!("\"{}\": unknown value tag {t}", v.name))),
            };
            if v.causality != Causality::Output && !non_finite_input::<M>(v, v.value_reference, &x) {
                if let Some(e) = range_problem(v, &x) {
                    return Err(Content(e));
                }
            }
            values.push(x);
        }
        let store = Store::from_values(info, values).map_err(Content)?;
        let model = match r.u8()? {
            0 => None,
            1 => {
                let blob = r.bytes()?;
                let mut m = M::new_in(&store, &self.logger, self.resources.as_deref())
                    .map_err(|e| Content(format!("parameters in the state: {e}")))?;
                let mut mr = Reader::new(blob);
                m.load_layout(layout, &mut mr).map_err(Content)?;
                mr.end()?;
                Some(m)
            }
            t => return Err(Content(format!("bad model flag {t}"))),
        };
        let mut x = vec![0.0; if self.me { M::STATES.len() } else { 0 }];
        if self.me {
            let n = r.u32()? as usize;
            if n != x.len() {
                return Err(Content(format!("{n} continuous states, {} has {}", info.model_name, x.len())));
            }
            for (k, slot) in x.iter_mut().enumerate() {
                *slot = r.finite(&format!("continuous state {k}"))?;
            }
        }
        r.end()?;
        let needs_model = !matches!(state, S::Instantiated | S::InitializationMode);
        if needs_model && model.is_none() {
            return Err(Content(format!("state {state} without model data")));
        }
        let model_stale = model.is_none();
        Ok(Core { state, store, model, model_stale, outputs_dirty: true, time, start_time, stop_time, x })
    }

    /// `fmi2DeSerializeFMUstate`: the bytes are fully checked before anything is kept.
    pub fn deserialize_fmu_state(
        &mut self,
        data: &[u8],
        current: *mut std::ffi::c_void,
    ) -> Result<*mut std::ffi::c_void, Error> {
        let f = self.api.name("fmi2DeSerializeFMUstate");
        self.check_state(allowed::FMU_STATE, f)?;
        let core = self.parse_core(data).map_err(|e| Error::Rejected { func: f, reason: Box::new(e) })?;
        self.keep_snapshot(core, current, f)
    }

    pub(crate) fn mark_fatal(&mut self) {
        self.core.state = S::Fatal;
    }
}

// SAFETY: the raw pointers in `fmu_states` are owned allocations of `Core<M>` (as a
// `Box` would be), reached only through `&self`/`&mut self`; `Core<M>` is `Send`
// because `M: Send`. So the instance may move to another thread like its fields.
unsafe impl<M: Model> Send for Instance<M> {}

impl<M: Model> Drop for Instance<M> {
    fn drop(&mut self) {
        for p in self.fmu_states.drain(..) {
            // SAFETY: every pointer in `fmu_states` is a live `Box::into_raw`, freed once.
            drop(unsafe { Box::from_raw(p) });
        }
    }
}
