//! The export layer in process, on a toy model: the state machine, the busy flag,
//! set/get, FMU states and their serialisation, panics and errors, all through the
//! same `export::*` functions the `#[no_mangle]` symbols of an FMU forward to.
//!
//! These are the tests Miri runs (`cargo +nightly miri test -p fmi2-slave`): they
//! need no shared library. Under Miri the logger is a real C-variadic function
//! (nightly `c_variadic`); natively it is a non-variadic one that receives the one
//! `%s` argument in the register of a sixth fixed argument (x86-64 System V), as the
//! hostile suite's logger does: stable Rust cannot define a variadic function.
#![cfg_attr(miri, feature(c_variadic))]

use fmi2_slave::export as e;
use fmi2_slave::model_description_types::{Causality, Initial, ModelInfo, ScalarVariable, Start, VarType, Variability};
use fmi2_slave::sys::*;
use fmi2_slave::{Logger, Model, Reader, Store, Value, Writer};
use std::borrow::Cow;
use std::cell::{Cell, RefCell};
use std::ffi::{c_char, c_void, CStr};
use std::ptr::{null, null_mut};

// ---- the toy model -------------------------------------------------------------

mod vr {
    pub const K: u32 = 0; // fixed parameter
    pub const G: u32 = 1; // tunable parameter
    pub const U: u32 = 2; // Real input
    pub const Y: u32 = 3; // Real output: k x + g u
    pub const N: u32 = 4; // Integer output: steps taken
    pub const BOOM: u32 = 5; // Boolean input: the next step panics
    pub const LABEL: u32 = 6; // String parameter
    pub const M: u32 = 7; // Integer input
}

#[allow(clippy::too_many_arguments)] // one row of the variable table
const fn var(
    name: &'static str,
    vr: u32,
    ty: VarType,
    causality: Causality,
    variability: Variability,
    initial: Option<Initial>,
    start: Option<Start>,
    min: Option<f64>,
    max: Option<f64>,
) -> ScalarVariable {
    ScalarVariable {
        name: Cow::Borrowed(name),
        value_reference: vr,
        description: Cow::Borrowed(""),
        ty,
        enumeration: false,
        declared_type: None,
        causality,
        variability,
        initial,
        start,
        min,
        max,
        unit: None,
    }
}

use Causality as C;
use Variability as V;
static VARS: [ScalarVariable; 8] = [
    var(
        "k",
        vr::K,
        VarType::Real,
        C::Parameter,
        V::Fixed,
        Some(Initial::Exact),
        Some(Start::Real(2.0)),
        Some(0.0),
        Some(10.0),
    ),
    var("g", vr::G, VarType::Real, C::Parameter, V::Tunable, Some(Initial::Exact), Some(Start::Real(1.0)), None, None),
    var("u", vr::U, VarType::Real, C::Input, V::Continuous, None, Some(Start::Real(0.0)), Some(-100.0), Some(100.0)),
    var("y", vr::Y, VarType::Real, C::Output, V::Continuous, Some(Initial::Calculated), None, None, None),
    var("n", vr::N, VarType::Integer, C::Output, V::Discrete, Some(Initial::Calculated), None, None, None),
    var("boom", vr::BOOM, VarType::Boolean, C::Input, V::Discrete, None, Some(Start::Boolean(false)), None, None),
    var(
        "label",
        vr::LABEL,
        VarType::String,
        C::Parameter,
        V::Fixed,
        Some(Initial::Exact),
        Some(Start::String(Cow::Borrowed("toy"))),
        None,
        None,
    ),
    var("m", vr::M, VarType::Integer, C::Input, V::Discrete, None, Some(Start::Integer(0)), Some(-5.0), Some(5.0)),
];
static INFO: ModelInfo = ModelInfo {
    model_name: "Toy",
    model_identifier: "Toy",
    guid: "{toy-guid}",
    log_categories: &["logStatusError", "logStatusWarning", "logCalls", "logEvents"],
    variables: &VARS,
    arrays: &[],
};
const GUID: &CStr = c"{toy-guid}";

#[derive(Clone)]
struct Toy {
    k: f64,
    g: f64,
    x: f64,
    steps: i32,
}

impl Model for Toy {
    fn info() -> &'static ModelInfo {
        &INFO
    }
    fn new(store: &Store, _log: &Logger) -> Result<Self, String> {
        if store.string(vr::LABEL) == "bad" {
            return Err("label \"bad\" is refused".into());
        }
        Ok(Toy { k: store.real(vr::K), g: store.real(vr::G), x: 0.0, steps: 0 })
    }
    fn outputs(&mut self, store: &mut Store) {
        store.set_real(vr::Y, self.k * self.x + self.g * store.real(vr::U));
        store.set_integer(vr::N, self.steps);
    }
    fn tune(&mut self, store: &Store, _log: &Logger) -> Result<(), String> {
        let g = store.real(vr::G);
        if g == 5.0 {
            return Err("g = 5 is refused".into());
        }
        self.g = g;
        Ok(())
    }
    fn step(&mut self, store: &Store, _t: f64, h: f64, log: &Logger) -> Result<(), String> {
        if store.boolean(vr::BOOM) {
            panic!("boom");
        }
        let u = store.real(vr::U);
        if u > 50.0 {
            return Err(format!("u = {u} is too large to step"));
        }
        log.event("stepping");
        self.x += h * (u + store.integer(vr::M) as f64);
        self.steps += 1;
        Ok(())
    }
    fn check_input(vr: u32, value: &Value) -> Result<(), String> {
        match (vr, value) {
            (vr::U, Value::Real(x)) if *x == 13.0 => Err("u = 13 is unlucky".into()),
            _ => Ok(()),
        }
    }
    fn save(&self, w: &mut Writer) {
        w.f64(self.x);
        w.i32(self.steps);
    }
    fn load(&mut self, r: &mut Reader) -> Result<(), String> {
        self.x = r.finite("x")?;
        self.steps = r.i32()?;
        Ok(())
    }
}

// ---- a master ------------------------------------------------------------------

/// What an instance logged, and a call to make from inside the logger (re-entry).
#[derive(Default)]
struct Env {
    msgs: RefCell<Vec<(fmi2Status, String, String)>>,
    /// If set: the logger calls fmi2GetReal / fmi2FreeInstance on it and records the
    /// status of the re-entrant fmi2GetReal.
    reenter: Cell<Option<fmi2Component>>,
    reentry_status: Cell<Option<fmi2Status>>,
}

impl Env {
    fn last(&self) -> String {
        self.msgs.borrow().last().map(|m| m.2.clone()).unwrap_or_default()
    }
    fn take(&self) -> Vec<(fmi2Status, String, String)> {
        std::mem::take(&mut *self.msgs.borrow_mut())
    }
}

/// # Safety
/// As a `fmi2CallbackLogger`: `env` is an `Env`, the strings are NUL-terminated.
unsafe fn record(
    env: *mut c_void,
    status: fmi2Status,
    category: *const c_char,
    fmt: *const c_char,
    arg: *const c_char,
) {
    // SAFETY: `env` is the address of the `Env` that `callbacks` gave the instance as its
    // component environment; every test keeps that `Env` alive longer than its instances.
    let env = unsafe { &*(env as *const Env) };
    // SAFETY: the FMU passes NUL-terminated strings (format, category and the `%s`
    // argument), alive during this call.
    let s = |p: *const c_char| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned();
    let text = if s(fmt) == "%s" { s(arg) } else { s(fmt) };
    env.msgs.borrow_mut().push((status, s(category), text));
    if let Some(c) = env.reenter.get() {
        let mut y = 0.0;
        // SAFETY: `c` is the live component whose call is logging (the re-entry under test,
        // which its busy flag refuses); `vr::Y` and `y` are valid for one element.
        let st = unsafe { e::get::<Toy, f64>(c, "fmi2GetReal", VarType::Real, &vr::Y, 1, &mut y, e::real_of) };
        env.reentry_status.set(Some(st));
        // A free from inside a call must do nothing (the call is still using it).
        // SAFETY: `c` is live: the call in progress holds it, and the busy flag makes this
        // free a no-op.
        unsafe { e::free_instance::<Toy>(c) };
    }
}

#[cfg(miri)]
unsafe extern "C" fn logger(
    env: fmi2ComponentEnvironment,
    _name: fmi2String,
    status: fmi2Status,
    category: fmi2String,
    fmt: fmi2String,
    mut args: ...
) {
    unsafe {
        let arg: *const c_char = args.next_arg();
        record(env, status, category, fmt, arg)
    }
}

#[cfg(not(miri))]
unsafe extern "C" fn logger_fixed(
    env: fmi2ComponentEnvironment,
    _name: fmi2String,
    status: fmi2Status,
    category: fmi2String,
    fmt: fmi2String,
    arg: *const c_char,
) {
    // SAFETY: called by the FMU as its logger: `env` is our `Env`, the strings NUL-
    // terminated.
    unsafe { record(env, status, category, fmt, arg) }
}

fn callbacks(env: &Env) -> fmi2CallbackFunctions {
    #[cfg(miri)]
    let logger: fmi2CallbackLogger = Some(logger);
    #[cfg(not(miri))]
    // SAFETY: the FMU calls it as `(…, "%s", text)`; on x86-64 System V the text
    // arrives in the sixth argument register either way.
    let logger: fmi2CallbackLogger = Some(unsafe {
        std::mem::transmute::<
            unsafe extern "C" fn(
                fmi2ComponentEnvironment,
                fmi2String,
                fmi2Status,
                fmi2String,
                fmi2String,
                *const c_char,
            ),
            unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...),
        >(logger_fixed)
    });
    fmi2CallbackFunctions {
        logger,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: env as *const Env as *mut c_void,
    }
}

const OK: fmi2Status = fmi2Status_fmi2OK;
const WARNING: fmi2Status = fmi2Status_fmi2Warning;
const DISCARD: fmi2Status = fmi2Status_fmi2Discard;
const ERROR: fmi2Status = fmi2Status_fmi2Error;
const FATAL: fmi2Status = fmi2Status_fmi2Fatal;

/// One instance, driven as a master drives it.
struct Sim<'a, M: Model = Toy> {
    c: fmi2Component,
    env: &'a Env,
    model: std::marker::PhantomData<M>,
}

impl<'a> Sim<'a> {
    fn new(env: &'a Env) -> Self {
        Self::of(env)
    }
    fn initialized(env: &'a Env) -> Self {
        Self::initialized_of(env)
    }
}

impl<'a, M: Model> Sim<'a, M> {
    fn of(env: &'a Env) -> Self {
        let cb = callbacks(env);
        // SAFETY: NUL-terminated name and GUID, a NULL resource location (allowed), and
        // callbacks the FMU copies in this call; the logger's `env` outlives the instance.
        let c = unsafe {
            e::instantiate::<M>(c"toy1".as_ptr(), fmi2Type_fmi2CoSimulation, GUID.as_ptr(), null(), &cb, 0, 0)
        };
        assert!(!c.is_null(), "instantiate: {}", env.last());
        Sim { c, env, model: std::marker::PhantomData }
    }
    fn initialized_of(env: &'a Env) -> Self {
        let s = Self::of(env);
        // SAFETY: `s.c` is live: made by `Sim`, freed only when it drops (so in the next
        // two calls).
        s.ok(unsafe { e::setup_experiment::<M>(s.c, 0, 0.0, 0.0, 0, 0.0) });
        // SAFETY: as above: `s.c` is live.
        s.ok(unsafe { e::enter_initialization_mode::<M>(s.c) });
        // SAFETY: as above: `s.c` is live.
        s.ok(unsafe { e::exit_initialization_mode::<M>(s.c) });
        s
    }
    #[track_caller]
    fn ok(&self, st: fmi2Status) {
        assert_eq!(st, OK, "{}", self.env.last());
    }
    /// The call failed with `fmi2Error` and logged a message containing `text`.
    #[track_caller]
    fn refused(&self, st: fmi2Status, text: &str) {
        assert_eq!(st, ERROR, "expected a refusal with {text:?}; last message {:?}", self.env.last());
        let last = self.env.last();
        assert!(last.contains(text), "message {last:?} lacks {text:?}");
    }
    fn set_reals(&self, vrs: &[u32], xs: &[f64]) -> fmi2Status {
        assert_eq!(vrs.len(), xs.len());
        // SAFETY: `self.c` is live (freed only in drop); `vrs` and `xs` are valid for
        // `vrs.len()` reads (asserted equal).
        unsafe { e::set_real::<M>(self.c, vrs.as_ptr(), vrs.len(), xs.as_ptr()) }
    }
    fn set_ints(&self, vrs: &[u32], xs: &[i32]) -> fmi2Status {
        assert_eq!(vrs.len(), xs.len());
        // SAFETY: `self.c` is live; `vrs` and `xs` are valid for `vrs.len()` reads
        // (asserted equal).
        unsafe {
            e::set::<M, i32>(
                self.c,
                "fmi2SetInteger",
                VarType::Integer,
                vrs.as_ptr(),
                vrs.len(),
                xs.as_ptr(),
                e::int_in,
            )
        }
    }
    fn set_bool(&self, vr: u32, b: bool) -> fmi2Status {
        let x = b as fmi2Boolean;
        // SAFETY: `self.c` is live; `vr` and `x` are one element each.
        unsafe { e::set::<M, fmi2Boolean>(self.c, "fmi2SetBoolean", VarType::Boolean, &vr, 1, &x, e::bool_in) }
    }
    fn set_string(&self, vr: u32, s: &CStr) -> fmi2Status {
        let p = s.as_ptr();
        // SAFETY: `self.c` is live; one value reference and one NUL-terminated string.
        unsafe { e::set::<M, fmi2String>(self.c, "fmi2SetString", VarType::String, &vr, 1, &p, |x| e::string_in(x)) }
    }
    fn reals(&self, vrs: &[u32]) -> Result<Vec<f64>, fmi2Status> {
        let mut out = vec![f64::NAN; vrs.len()];
        // SAFETY: `self.c` is live; `vrs` is valid for `vrs.len()` reads and `out` for as
        // many writes.
        match unsafe { e::get_real::<M>(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) } {
            OK => Ok(out),
            s => Err(s),
        }
    }
    /// [`Session::reals`] through the general getter (every variable's declaration read).
    fn reals_general(&self, vrs: &[u32]) -> Result<Vec<f64>, fmi2Status> {
        let mut out = vec![f64::NAN; vrs.len()];
        // SAFETY: as in `reals`.
        match unsafe {
            e::get::<M, f64>(
                self.c,
                "fmi2GetReal",
                VarType::Real,
                vrs.as_ptr(),
                vrs.len(),
                out.as_mut_ptr(),
                e::real_of,
            )
        } {
            OK => Ok(out),
            s => Err(s),
        }
    }
    fn real(&self, vr: u32) -> f64 {
        self.reals(&[vr]).unwrap_or_else(|s| panic!("fmi2GetReal: status {s}: {}", self.env.last()))[0]
    }
    fn int(&self, vr: u32) -> i32 {
        let mut x = -1;
        // SAFETY: `self.c` is live; `vr` and `x` are one element each.
        self.ok(unsafe { e::get::<M, i32>(self.c, "fmi2GetInteger", VarType::Integer, &vr, 1, &mut x, e::int_of) });
        x
    }
    fn step(&self, t: f64, h: f64) -> fmi2Status {
        // SAFETY: `self.c` is live (freed only in drop).
        unsafe { e::do_step::<M>(self.c, t, h, 1) }
    }
    fn get_state(&self, s: &mut fmi2FMUstate) -> fmi2Status {
        // SAFETY: `self.c` is live; `s` is valid for one read and write.
        unsafe { e::get_fmu_state::<M>(self.c, s) }
    }
    fn set_state(&self, s: fmi2FMUstate) -> fmi2Status {
        // SAFETY: `self.c` is live; the state is only compared with the instance's own.
        unsafe { e::set_fmu_state::<M>(self.c, s) }
    }
    fn free_state(&self, s: &mut fmi2FMUstate) -> fmi2Status {
        // SAFETY: `self.c` is live; `s` is valid for one read and write.
        unsafe { e::free_fmu_state::<M>(self.c, s) }
    }
    fn serialize(&self, s: fmi2FMUstate) -> Vec<u8> {
        let mut n = 0usize;
        // SAFETY: `self.c` is live; `n` is valid for one write.
        self.ok(unsafe { e::serialized_fmu_state_size::<M>(self.c, s, &mut n) });
        let mut buf = vec![0u8; n];
        // SAFETY: `self.c` is live; `buf` has the `n` bytes the call writes.
        self.ok(unsafe { e::serialize_fmu_state::<M>(self.c, s, buf.as_mut_ptr() as *mut fmi2Byte, n) });
        buf
    }
    fn deserialize(&self, bytes: &[u8], s: &mut fmi2FMUstate) -> fmi2Status {
        // SAFETY: `self.c` is live; `bytes` is valid for `bytes.len()` reads, `s` for one
        // read and write.
        unsafe { e::deserialize_fmu_state::<M>(self.c, bytes.as_ptr() as *const fmi2Byte, bytes.len(), s) }
    }
}

impl<M: Model> Drop for Sim<'_, M> {
    fn drop(&mut self) {
        // SAFETY: `self.c` was made by `Sim` and is freed here once.
        unsafe { e::free_instance::<M>(self.c) }
    }
}

const H: f64 = 0.5;

// ---- the tests -----------------------------------------------------------------

#[test]
fn instantiate_refuses_bad_arguments_by_name() {
    let env = Env::default();
    let cb = callbacks(&env);
    // SAFETY: names and GUIDs NUL-terminated or NULL, callbacks NULL or valid for this
    // call: the contract of `instantiate`, whose refusals are tested.
    let inst = |name: *const c_char, ty, guid: *const c_char, cb: *const fmi2CallbackFunctions| unsafe {
        e::instantiate::<Toy>(name, ty, guid, null(), cb, 0, 0)
    };
    assert!(inst(c"a".as_ptr(), fmi2Type_fmi2CoSimulation, GUID.as_ptr(), null()).is_null());
    let no_logger = fmi2CallbackFunctions { logger: None, ..cb };
    assert!(inst(c"a".as_ptr(), fmi2Type_fmi2CoSimulation, GUID.as_ptr(), &no_logger).is_null());
    assert!(env.take().is_empty(), "no logger: nothing to log to");
    assert!(inst(c"".as_ptr(), fmi2Type_fmi2CoSimulation, GUID.as_ptr(), &cb).is_null());
    assert!(env.last().contains("instanceName must be a non-empty string"), "{}", env.last());
    assert!(inst(null(), fmi2Type_fmi2CoSimulation, GUID.as_ptr(), &cb).is_null());
    assert!(inst(c"a".as_ptr(), fmi2Type_fmi2ModelExchange, GUID.as_ptr(), &cb).is_null());
    assert!(env.last().contains("Toy is a Co-Simulation FMU"), "{}", env.last());
    assert!(inst(c"a".as_ptr(), fmi2Type_fmi2CoSimulation, c"{other}".as_ptr(), &cb).is_null());
    assert!(
        env.last().contains(
            "GUID mismatch: this binary implements Toy {toy-guid}, the model description in use says {other}"
        ),
        "{}",
        env.last()
    );
    assert!(inst(c"a".as_ptr(), fmi2Type_fmi2CoSimulation, null(), &cb).is_null());
    assert!(env.last().ends_with("says (none)"), "{}", env.last());
    assert!(env.take().iter().all(|m| m.0 == ERROR && m.1 == "logStatusError"));
}

#[test]
fn null_and_foreign_components_are_refused() {
    let foreign = [0u64; 8];
    for c in [null_mut(), foreign.as_ptr() as fmi2Component] {
        // SAFETY: NULL is refused; `foreign` is 64 readable bytes whose first 8 are not the
        // magic number, so the call reads them and refuses (the contract lets it read the
        // magic).
        assert_eq!(unsafe { e::do_step::<Toy>(c, 0.0, H, 1) }, ERROR);
        // SAFETY: as above: NULL or the readable foreign buffer, refused by the magic
        // check.
        assert_eq!(unsafe { e::reset::<Toy>(c) }, ERROR);
        let mut y = 0.0;
        assert_eq!(
            // SAFETY: as above; `vr::Y` and `y` are one element each.
            unsafe { e::get::<Toy, f64>(c, "fmi2GetReal", VarType::Real, &vr::Y, 1, &mut y, e::real_of) },
            ERROR
        );
        // SAFETY: as above: refused by the magic check, nothing is freed.
        unsafe { e::free_instance::<Toy>(c) };
    }
    assert_eq!(foreign, [0u64; 8], "a foreign pointer is read, never written");
}

#[test]
fn the_state_machine_of_fmi_2_0() {
    let env = Env::default();
    let s = Sim::new(&env);
    // Instantiated: no step, no get, no exit.
    s.refused(s.step(0.0, H), "fmi2DoStep is not allowed in state Instantiated (allowed in: StepComplete)");
    s.refused(s.reals(&[vr::Y]).unwrap_err(), "fmi2GetReal is not allowed in state Instantiated");
    s.refused(
        // SAFETY: `s.c` is live: made by `Sim`, freed only when it drops.
        unsafe { e::exit_initialization_mode::<Toy>(s.c) },
        "fmi2ExitInitializationMode is not allowed in state Instantiated",
    );
    s.refused(
        // SAFETY: `s.c` is live.
        unsafe { e::setup_experiment::<Toy>(s.c, 1, -1.0, 0.0, 0, 0.0) },
        "tolerance = -1 must be a number >= 0",
    );
    // OMSimulator defines a tolerance of 0 when its system gives none: taken.
    // SAFETY: `s.c` is live.
    s.ok(unsafe { e::setup_experiment::<Toy>(s.c, 1, 0.0, 0.0, 0, 0.0) });
    s.refused(
        // SAFETY: `s.c` is live.
        unsafe { e::setup_experiment::<Toy>(s.c, 0, 0.0, 1.0, 1, 0.5) },
        "stopTime = 0.5 is not a finite time after startTime = 1",
    );
    // SAFETY: `s.c` is live.
    s.ok(unsafe { e::setup_experiment::<Toy>(s.c, 1, 1e-6, 1.0, 1, 10.0) });
    s.ok(s.set_reals(&[vr::K], &[3.0]));
    // SAFETY: `s.c` is live.
    s.ok(unsafe { e::enter_initialization_mode::<Toy>(s.c) });
    s.refused(
        // SAFETY: `s.c` is live.
        unsafe { e::setup_experiment::<Toy>(s.c, 0, 0.0, 0.0, 0, 0.0) },
        "fmi2SetupExperiment is not allowed in state InitializationMode",
    );
    // Outputs are computed on demand during initialisation, from the parameters set.
    s.ok(s.set_reals(&[vr::U], &[4.0]));
    assert_eq!(s.real(vr::Y), 4.0);
    s.ok(s.set_reals(&[vr::G], &[2.0]));
    assert_eq!(s.real(vr::Y), 8.0, "a parameter set in initialisation rebuilds the model");
    // SAFETY: `s.c` is live.
    s.ok(unsafe { e::exit_initialization_mode::<Toy>(s.c) });
    // Step complete: the time is the master's.
    s.refused(s.step(0.0, H), "currentCommunicationPoint = 0 s does not match the FMU's time 1 s");
    s.refused(s.step(1.0, -H), "communicationStepSize = -0.5 must be a finite number >= 0");
    s.ok(s.step(1.0, 0.0));
    assert_eq!(s.int(vr::N), 0, "a step of zero length does nothing");
    s.ok(s.step(1.0, H));
    s.ok(s.step(1.5, H));
    assert_eq!(s.int(vr::N), 2);
    assert_eq!(s.real(vr::Y), 3.0 * 4.0 + 2.0 * 4.0);
    let mut t = 0.0;
    // SAFETY: `s.c` is live; `t` is valid for one write.
    s.ok(unsafe { e::get_real_status::<Toy>(s.c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut t) });
    assert_eq!(t, 2.0);
    // A fixed parameter cannot change after initialisation; the input's range holds.
    s.refused(
        s.set_reals(&[vr::K], &[1.0]),
        "fmi2SetReal: \"k\" (parameter fixed) cannot be set in state StepComplete",
    );
    s.refused(
        s.set_reals(&[vr::U], &[1000.0]),
        "fmi2SetReal: \"u\" = 1000 is above its maximum 100; value not applied",
    );
    s.refused(s.set_reals(&[vr::U], &[f64::NAN]), "\"u\" = NaN is not a finite number");
    s.refused(s.set_reals(&[vr::U], &[13.0]), "fmi2SetReal: u = 13 is unlucky; value not applied");
    s.refused(
        // SAFETY: `s.c` is live.
        unsafe { e::cancel_step::<Toy>(s.c) },
        "fmi2CancelStep is only allowed while an asynchronous step is in progress",
    );
    let mut status = OK;
    // SAFETY: `s.c` is live; `status` is valid for one write.
    assert_eq!(unsafe { e::get_status::<Toy>(s.c, fmi2StatusKind_fmi2DoStepStatus, &mut status) }, DISCARD);
    assert_eq!(env.msgs.borrow().last().unwrap().0, WARNING);
    let mut terminated = 1;
    // SAFETY: `s.c` is live; `terminated` is valid for one write.
    s.ok(unsafe { e::get_boolean_status::<Toy>(s.c, fmi2StatusKind_fmi2Terminated, &mut terminated) });
    assert_eq!(terminated, 0);
    s.refused(
        // SAFETY: `s.c` is live; no other argument is read.
        unsafe {
            e::unsupported::<Toy>(s.c, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative=\"false\"")
        },
        "fmi2GetDirectionalDerivative: not supported by Toy: providesDirectionalDerivative=\"false\"",
    );
    // SAFETY: `s.c` is live.
    s.ok(unsafe { e::terminate::<Toy>(s.c) });
    s.refused(s.step(2.0, H), "fmi2DoStep is not allowed in state Terminated");
    assert_eq!(s.real(vr::Y), 20.0, "outputs can be read after terminate");
    // SAFETY: `s.c` is live.
    s.ok(unsafe { e::reset::<Toy>(s.c) });
    s.refused(s.step(0.0, H), "fmi2DoStep is not allowed in state Instantiated");
    // SAFETY: `s.c` is live.
    s.ok(unsafe { e::enter_initialization_mode::<Toy>(s.c) });
    assert_eq!(s.real(vr::Y), 0.0, "reset restores the start values");
}

#[test]
fn setters_are_all_or_nothing_and_getters_check_types() {
    let env = Env::default();
    let s = Sim::initialized(&env);
    // The second value is refused: the first is not applied either.
    s.refused(s.set_reals(&[vr::U, vr::U], &[1.0, 200.0]), "above its maximum 100");
    assert_eq!(s.real(vr::Y), 0.0);
    s.refused(s.set_reals(&[vr::U, 99], &[1.0, 0.0]), "fmi2SetReal: value reference 99 is not a variable of Toy");
    s.refused(s.set_reals(&[vr::N], &[1.0]), "fmi2SetReal: value reference 4 is \"n\", a Integer variable");
    s.refused(
        s.set_ints(&[vr::M, vr::M], &[1, 6]),
        "fmi2SetInteger: \"m\" = 6 is above its maximum 5; value not applied",
    );
    assert_eq!(s.int(vr::N), 0);
    // Many values at once (more than the setter's stack buffer holds).
    let vrs = [vr::M; 12];
    let mut xs = [1; 12];
    xs[11] = -2;
    s.ok(s.set_ints(&vrs, &xs));
    s.ok(s.step(0.0, 1.0));
    s.ok(s.set_reals(&[vr::U], &[3.0]));
    assert_eq!(s.real(vr::Y), 2.0 * -2.0 + 3.0);
    // NULL arrays with n > 0.
    // SAFETY: `s.c` is live; a NULL `vr` with n = 1 is refused before anything is read (the
    // contract).
    s.refused(unsafe { e::set_real::<Toy>(s.c, null(), 1, [1.0].as_ptr()) }, "fmi2SetReal: vr is NULL with nvr = 1");
    // SAFETY: `s.c` is live; a NULL value array with n = 1 is refused before anything is
    // read.
    s.refused(unsafe { e::set_real::<Toy>(s.c, &vr::U, 1, null()) }, "fmi2SetReal: value is NULL with nvr = 1");
    s.refused(
        // SAFETY: `s.c` is live; `vr::Y` is one element, the NULL output array is refused
        // before any write.
        unsafe { e::get::<Toy, f64>(s.c, "fmi2GetReal", VarType::Real, &vr::Y, 1, null_mut(), e::real_of) },
        "fmi2GetReal: value is NULL with nvr = 1",
    );
    // SAFETY: `s.c` is live; with n = 0 neither NULL array is read.
    s.ok(unsafe { e::set_real::<Toy>(s.c, null(), 0, null()) });
    s.refused(s.reals(&[vr::Y, vr::N]).unwrap_err(), "fmi2GetReal: value reference 4 is \"n\", a Integer variable");
    // Booleans and Strings.
    s.refused(s.set_bool(vr::U, true), "fmi2SetBoolean: value reference 2 is \"u\", a Real variable");
    s.refused(
        s.set_string(vr::LABEL, c"x"),
        "fmi2SetString: \"label\" (parameter fixed) cannot be set in state StepComplete",
    );
    s.refused(
        // SAFETY: `s.c` is live; one value reference, and a NULL string, which the
        // conversion refuses.
        unsafe {
            e::set::<Toy, fmi2String>(s.c, "fmi2SetString", VarType::String, &vr::LABEL, 1, &null(), |x| {
                e::string_in(x)
            })
        },
        "fmi2SetString: a String value is NULL",
    );
    let mut p: fmi2String = null();
    // SAFETY: `s.c` is live; one value reference, `p` valid for one write.
    s.ok(unsafe { e::get_string::<Toy>(s.c, &vr::LABEL, 1, &mut p) });
    // SAFETY: the FMU returned a NUL-terminated string that stays valid until the next call
    // on the instance.
    assert_eq!(unsafe { CStr::from_ptr(p) }, c"toy");
    // Tunable parameters between steps: the model may refuse them.
    s.ok(s.set_reals(&[vr::G], &[4.0]));
    assert_eq!(s.real(vr::Y), 2.0 * -2.0 + 4.0 * 3.0);
    s.refused(s.set_reals(&[vr::G], &[5.0]), "fmi2SetReal: g = 5 is refused; value not applied");
    assert_eq!(s.real(vr::G), 4.0);
}

#[test]
fn a_string_parameter_the_model_refuses_fails_initialisation() {
    let env = Env::default();
    let s = Sim::new(&env);
    s.ok(s.set_string(vr::LABEL, c"bad"));
    // SAFETY: `s.c` is live: made by `Sim`, freed only when it drops.
    s.ok(unsafe { e::enter_initialization_mode::<Toy>(s.c) });
    s.refused(
        // SAFETY: `s.c` is live.
        unsafe { e::exit_initialization_mode::<Toy>(s.c) },
        "fmi2ExitInitializationMode: initialisation failed: label \"bad\" is refused",
    );
    s.ok(s.set_string(vr::LABEL, c"good"));
    // SAFETY: `s.c` is live.
    s.ok(unsafe { e::exit_initialization_mode::<Toy>(s.c) });
    let mut p: fmi2String = null();
    // SAFETY: `s.c` is live; one value reference, `p` valid for one write.
    s.ok(unsafe { e::get_string::<Toy>(s.c, &vr::LABEL, 1, &mut p) });
    // SAFETY: the FMU returned a NUL-terminated string that stays valid until the next call
    // on the instance.
    assert_eq!(unsafe { CStr::from_ptr(p) }, c"good");
}

#[test]
fn the_busy_flag_refuses_reentry_and_is_released() {
    let env = Env::default();
    let s = Sim::initialized(&env);
    env.reenter.set(Some(s.c));
    // This call logs an error; the logger calls fmi2GetReal and fmi2FreeInstance on
    // the same instance from inside it: both are refused, the instance lives on.
    s.refused(s.step(7.0, H), "does not match the FMU's time");
    assert_eq!(env.reentry_status.get(), Some(ERROR));
    env.reenter.set(None);
    s.ok(s.step(0.0, H));
    assert_eq!(s.int(vr::N), 1, "the flag is clear after the call");
}

#[test]
fn reentry_from_inside_the_model_is_refused() {
    // The model logs an event from inside Model::step, while the call holds the
    // instance as `&mut` (a protected function argument under Stacked Borrows): the
    // logger's re-entrant calls must not touch the instance at all.
    let env = Env::default();
    let s = Sim::initialized(&env);
    let cats = [c"logEvents".as_ptr()];
    // SAFETY: `s.c` is live; `cats` holds one NUL-terminated name.
    s.ok(unsafe { e::set_debug_logging::<Toy>(s.c, 1, 1, cats.as_ptr()) });
    env.reenter.set(Some(s.c));
    s.ok(s.step(0.0, H));
    assert_eq!(env.reentry_status.get(), Some(ERROR));
    assert_eq!(env.last(), "stepping");
    env.reenter.set(None);
    assert_eq!(s.int(vr::N), 1);
}

#[test]
fn a_panic_is_caught_and_makes_the_instance_fatal() {
    let env = Env::default();
    let s = Sim::initialized(&env);
    s.ok(s.set_bool(vr::BOOM, true));
    assert_eq!(s.step(0.0, H), FATAL);
    let (status, _, text) = env.msgs.borrow().last().cloned().unwrap();
    assert_eq!(status, FATAL);
    assert_eq!(text, "fmi2DoStep: internal error (boom); the instance is unusable, free it");
    s.refused(s.step(0.0, H), "fmi2DoStep is not allowed in state Fatal");
    // SAFETY: `s.c` is live: made by `Sim`, freed only when it drops.
    s.refused(unsafe { e::reset::<Toy>(s.c) }, "fmi2Reset is not allowed in state Fatal");
    s.refused(
        // SAFETY: `s.c` is live; with n = 0 the NULL categories are not read.
        unsafe { e::set_debug_logging::<Toy>(s.c, 1, 0, null()) },
        "fmi2SetDebugLogging is not allowed in state Fatal",
    );
}

#[test]
fn a_failed_step_keeps_the_state_and_enters_error() {
    let env = Env::default();
    let s = Sim::initialized(&env);
    s.ok(s.set_reals(&[vr::U], &[2.0]));
    s.ok(s.step(0.0, H));
    s.ok(s.set_reals(&[vr::U], &[60.0]));
    s.refused(
        s.step(H, H),
        "fmi2DoStep: step from t = 0.5 s failed: u = 60 is too large to step. The instance kept the state of t = 0.5 s",
    );
    s.refused(s.set_reals(&[vr::U], &[1.0]), "fmi2SetReal is not allowed in state Error");
    assert_eq!(s.int(vr::N), 1);
    // SAFETY: `s.c` is live.
    s.ok(unsafe { e::reset::<Toy>(s.c) });
}

#[test]
fn debug_logging_categories() {
    let env = Env::default();
    let s = Sim::initialized(&env);
    env.take();
    s.ok(s.step(0.0, H));
    assert!(env.take().is_empty(), "calls and events are off by default");
    let cats = [c"logEvents".as_ptr()];
    // SAFETY: `s.c` is live; `cats` holds one NUL-terminated name.
    s.ok(unsafe { e::set_debug_logging::<Toy>(s.c, 1, 1, cats.as_ptr()) });
    s.ok(s.step(H, H));
    let got = env.take();
    assert_eq!(got.len(), 1);
    assert_eq!((got[0].1.as_str(), got[0].2.as_str()), ("logEvents", "stepping"));
    // SAFETY: `s.c` is live; with n = 0 the NULL categories are not read.
    s.ok(unsafe { e::set_debug_logging::<Toy>(s.c, 1, 0, null()) });
    assert_eq!(env.take()[0].2, "fmi2SetDebugLogging(loggingOn=1, nCategories=0)");
    s.ok(s.step(2.0 * H, H));
    let got = env.take();
    assert_eq!(got[0].2, "fmi2DoStep(currentCommunicationPoint=1, communicationStepSize=0.5)");
    assert_eq!(got.len(), 2);
    let bad = [c"logNothing".as_ptr()];
    // SAFETY: `s.c` is live; `bad` holds one NUL-terminated name.
    s.refused(unsafe { e::set_debug_logging::<Toy>(s.c, 1, 1, bad.as_ptr()) }, "fmi2SetDebugLogging: unknown log category \"logNothing\" (categories: logStatusError, logStatusWarning, logCalls, logEvents)");
    // SAFETY: `s.c` is live; NULL categories with n = 2 are refused before anything is
    // read.
    s.refused(unsafe { e::set_debug_logging::<Toy>(s.c, 1, 2, null()) }, "nCategories > 0 but categories is NULL");
}

#[test]
fn fmu_states_save_restore_and_belong_to_their_instance() {
    let env = Env::default();
    let s = Sim::initialized(&env);
    s.ok(s.set_reals(&[vr::U], &[2.0]));
    s.ok(s.step(0.0, H));
    let mut a: fmi2FMUstate = null_mut();
    s.ok(s.get_state(&mut a));
    assert!(!a.is_null());
    let y_a = s.real(vr::Y);
    s.ok(s.step(H, H));
    s.ok(s.step(2.0 * H, H));
    assert_ne!(s.real(vr::Y), y_a);
    s.ok(s.set_state(a));
    assert_eq!((s.real(vr::Y), s.int(vr::N)), (y_a, 1));
    s.ok(s.step(H, H)); // the time came back too
                        // Updating a state in place keeps its address.
    let before = a;
    s.ok(s.get_state(&mut a));
    assert_eq!(a, before);
    // Another instance's state, a made-up one and a freed one are refused.
    let env2 = Env::default();
    let other = Sim::initialized(&env2);
    let mut b: fmi2FMUstate = null_mut();
    other.ok(other.get_state(&mut b));
    s.refused(s.set_state(b), "fmi2SetFMUstate: FMUstate was not created by this instance (or was freed)");
    let mut junk = [0u64; 4];
    let mut fake = junk.as_mut_ptr() as fmi2FMUstate;
    s.refused(s.set_state(fake), "was not created by this instance");
    s.refused(s.get_state(&mut fake), "fmi2GetFMUstate: *FMUstate is neither NULL nor a state of this instance");
    s.refused(s.free_state(&mut fake), "fmi2FreeFMUstate: FMUstate was not created by this instance");
    assert_eq!(junk, [0; 4]);
    let mut stale = a;
    s.ok(s.free_state(&mut a));
    assert!(a.is_null());
    s.ok(s.free_state(&mut a)); // NULL: nothing to do
    s.refused(s.set_state(stale), "was not created by this instance (or was freed)");
    s.refused(s.free_state(&mut stale), "(or was already freed)");
    s.refused(s.set_state(null_mut()), "fmi2SetFMUstate: FMUstate is NULL");
    // SAFETY: `s.c` is live; the NULL out-pointer is refused, never written.
    s.refused(unsafe { e::get_fmu_state::<Toy>(s.c, null_mut()) }, "fmi2GetFMUstate: FMUstate is NULL");
    // States left to fmi2FreeInstance: freed with the instance (Miri checks for leaks).
    let mut c: fmi2FMUstate = null_mut();
    s.ok(s.get_state(&mut c));
}

#[test]
fn serialized_states_move_between_instances() {
    let env = Env::default();
    let s = Sim::initialized(&env);
    s.ok(s.set_reals(&[vr::U], &[2.0]));
    s.ok(s.set_reals(&[vr::G], &[3.0]));
    s.ok(s.step(0.0, H));
    let mut a: fmi2FMUstate = null_mut();
    s.ok(s.get_state(&mut a));
    let bytes = s.serialize(a);
    let (y, n) = (s.real(vr::Y), s.int(vr::N));

    let env2 = Env::default();
    let t = Sim::new(&env2);
    let mut b: fmi2FMUstate = null_mut();
    t.ok(t.deserialize(&bytes, &mut b));
    t.ok(t.set_state(b));
    assert_eq!((t.real(vr::Y), t.int(vr::N)), (y, n));
    assert_eq!(t.serialize(b), bytes, "the bytes round-trip");
    t.ok(t.step(H, H));
    s.ok(s.step(H, H));
    assert_eq!(t.real(vr::Y).to_bits(), s.real(vr::Y).to_bits());

    // Too small a buffer, damaged or foreign bytes: refused, nothing kept.
    let mut small = vec![0u8; bytes.len() - 1];
    s.refused(
        // SAFETY: `s.c` is live, `a` its state; `small` has the `small.len()` bytes the
        // call may write (it refuses instead).
        unsafe { e::serialize_fmu_state::<Toy>(s.c, a, small.as_mut_ptr() as *mut fmi2Byte, small.len()) },
        &format!("the buffer has {} bytes, the state needs {}", bytes.len() - 1, bytes.len()),
    );
    let mut c: fmi2FMUstate = null_mut();
    let mut bad = bytes.clone();
    let last = bad.len() - 1;
    bad[last] ^= 1;
    t.refused(t.deserialize(&bad, &mut c), "fmi2DeSerializeFMUstate: rejected: checksum mismatch");
    t.refused(t.deserialize(&bytes[..bytes.len() / 2], &mut c), "fmi2DeSerializeFMUstate: rejected:");
    t.refused(t.deserialize(&[], &mut c), "rejected: not a serialised FMU state of this FMU (bad magic number)");
    t.refused(
        // SAFETY: `t.c` is live; a NULL buffer with size 3 is refused before anything is
        // read, `c` is valid for one read and write.
        unsafe { e::deserialize_fmu_state::<Toy>(t.c, null(), 3, &mut c) },
        "fmi2DeSerializeFMUstate: serializedState is NULL",
    );
    assert!(c.is_null());
    let mut size = 0;
    t.refused(
        // SAFETY: `t.c` is live; the NULL state is refused, `size` is valid for one write.
        unsafe { e::serialized_fmu_state_size::<Toy>(t.c, null_mut(), &mut size) },
        "fmi2SerializedFMUstateSize: FMUstate is NULL",
    );
    let mut b2 = b;
    t.ok(t.free_state(&mut b2));
    s.ok(s.free_state(&mut a));
}

#[test]
fn instances_in_threads_are_independent() {
    // Each thread has its own instance and logger; nothing is shared.
    let results: Vec<f64> = std::thread::scope(|sc| {
        let hs: Vec<_> = (1..=2)
            .map(|k| {
                sc.spawn(move || {
                    let env = Env::default();
                    let s = Sim::initialized(&env);
                    s.ok(s.set_reals(&[vr::U], &[k as f64]));
                    for i in 0..4 {
                        s.ok(s.step(i as f64 * H, H));
                    }
                    s.real(vr::Y)
                })
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(results, [2.0 * 2.0 + 1.0, 2.0 * 4.0 + 2.0]);
}

/// The toy with a new state layout (1: an extra value) that still reads layout 0.
#[derive(Clone)]
struct Toy2(Toy, f64);

impl Model for Toy2 {
    fn info() -> &'static ModelInfo {
        &INFO
    }
    fn new(store: &Store, log: &Logger) -> Result<Self, String> {
        Ok(Toy2(Toy::new(store, log)?, 0.0))
    }
    fn outputs(&mut self, store: &mut Store) {
        self.0.outputs(store)
    }
    fn tune(&mut self, store: &Store, log: &Logger) -> Result<(), String> {
        self.0.tune(store, log)
    }
    fn step(&mut self, store: &Store, t: f64, h: f64, log: &Logger) -> Result<(), String> {
        self.1 += h;
        self.0.step(store, t, h, log)
    }
    fn save(&self, w: &mut Writer) {
        self.0.save(w);
        w.f64(self.1);
    }
    fn load(&mut self, r: &mut Reader) -> Result<(), String> {
        self.0.load(r)?;
        self.1 = r.finite("extra")?;
        Ok(())
    }
    const STATE_LAYOUT: u8 = 1;
    fn layout_name(layout: u8) -> String {
        match layout {
            0 => "layout 0 (without the extra value)".into(),
            1 => "layout 1 (with the extra value)".into(),
            n => format!("layout {n} (unknown)"),
        }
    }
    fn load_layout(&mut self, layout: u8, r: &mut Reader) -> Result<(), String> {
        match layout {
            0 => self.0.load(r), // the extra value starts at 0
            _ if layout == Self::STATE_LAYOUT => self.load(r),
            _ => Err(format!("{} is not readable", Self::layout_name(layout))),
        }
    }
}

#[test]
fn serialized_states_carry_the_model_layout() {
    // A state of today's toy (layout 0, as every state before the layout byte).
    let env = Env::default();
    let old = Sim::initialized(&env);
    old.ok(old.set_reals(&[vr::U], &[2.0]));
    old.ok(old.step(0.0, H));
    let mut a: fmi2FMUstate = null_mut();
    old.ok(old.get_state(&mut a));
    let v0 = old.serialize(a);
    assert_eq!(v0[8..12], [1, 0, 0, 0], "layout 0: the format version of every older state");
    // The new layout reads it.
    let env2 = Env::default();
    let new = Sim::<Toy2>::of(&env2);
    let mut b: fmi2FMUstate = null_mut();
    new.ok(new.deserialize(&v0, &mut b));
    new.ok(new.set_state(b));
    assert_eq!(new.int(vr::N), 1);
    let v1 = new.serialize(b);
    assert_eq!(v1[8..12], [1, 1, 0, 0]);
    assert_eq!(v1.len(), v0.len() + 8);
    // The old one refuses the new layout, by name.
    let mut c: fmi2FMUstate = null_mut();
    old.refused(
        old.deserialize(&v1, &mut c),
        "fmi2DeSerializeFMUstate: rejected: the model state of Toy is in layout 1; this binary reads layout 0",
    );
    assert!(c.is_null());
    // A layout the new one does not know: its own message.
    let v9 = fmi2_slave::serial::seal_layout(
        fmi2_slave::Api::Fmi2,
        "{toy-guid}",
        9,
        fmi2_slave::serial::unseal_layout(fmi2_slave::Api::Fmi2, "{toy-guid}", &v1).unwrap().1,
    );
    new.refused(new.deserialize(&v9, &mut c), "fmi2DeSerializeFMUstate: rejected: layout 9 (unknown) is not readable");
    // The envelope's own byte is not the model's to read.
    let mut v2 = v0.clone();
    v2[8] = 2;
    let body = v2.len() - 4;
    let crc = crc32fast::hash(&v2[..body]);
    v2[body..].copy_from_slice(&crc.to_le_bytes());
    old.refused(old.deserialize(&v2, &mut c), "rejected: serialisation format 2, this binary reads format 1");
    let mut b2 = b;
    new.ok(new.free_state(&mut b2));
}

// ---- Model Exchange: a toy with both interfaces ----------------------------------

/// x' = −k x + u (k tunable, u an input), x(0) = x0: Model Exchange with one state, and
/// Co-Simulation by the exact step.
mod dvr {
    pub const K: u32 = 0;
    pub const X0: u32 = 1;
    pub const U: u32 = 2;
    pub const X: u32 = 3;
    pub const DX: u32 = 4;
}

static DECAY_VARS: [ScalarVariable; 5] = [
    var(
        "k",
        dvr::K,
        VarType::Real,
        C::Parameter,
        V::Tunable,
        Some(Initial::Exact),
        Some(Start::Real(2.0)),
        Some(0.0),
        None,
    ),
    var("x0", dvr::X0, VarType::Real, C::Parameter, V::Fixed, Some(Initial::Exact), Some(Start::Real(1.0)), None, None),
    var("u", dvr::U, VarType::Real, C::Input, V::Continuous, None, Some(Start::Real(0.0)), None, None),
    var("x", dvr::X, VarType::Real, C::Output, V::Continuous, Some(Initial::Calculated), None, None, None),
    var("der(x)", dvr::DX, VarType::Real, C::Local, V::Continuous, Some(Initial::Calculated), None, None, None),
];
static DECAY: ModelInfo = ModelInfo {
    model_name: "Decay",
    model_identifier: "Decay",
    guid: "{toy-guid}",
    log_categories: &["logStatusError", "logStatusWarning", "logCalls", "logEvents"],
    variables: &DECAY_VARS,
    arrays: &[],
};

#[derive(Clone)]
struct Decay {
    k: f64,
    x: f64,
}

impl Model for Decay {
    fn info() -> &'static ModelInfo {
        &DECAY
    }
    fn new(store: &Store, _log: &Logger) -> Result<Self, String> {
        Ok(Decay { k: store.real(dvr::K), x: store.real(dvr::X0) })
    }
    fn outputs(&mut self, store: &mut Store) {
        store.set_real(dvr::X, self.x);
        store.set_real(dvr::DX, -self.k * self.x + store.real(dvr::U));
    }
    fn tune(&mut self, store: &Store, _log: &Logger) -> Result<(), String> {
        self.k = store.real(dvr::K);
        Ok(())
    }
    fn step(&mut self, store: &Store, _t: f64, h: f64, _log: &Logger) -> Result<(), String> {
        let xs = store.real(dvr::U) / self.k;
        self.x = xs + (self.x - xs) * (-self.k * h).exp();
        Ok(())
    }
    fn save(&self, w: &mut Writer) {
        w.f64(self.x);
    }
    fn load(&mut self, r: &mut Reader) -> Result<(), String> {
        self.x = r.finite("x")?;
        Ok(())
    }
    const MODEL_EXCHANGE: bool = true;
    const STATES: &'static [u32] = &[dvr::X];
    const DERIVATIVES: &'static [u32] = &[dvr::DX];
    const NOMINALS: &'static [f64] = &[0.5];
    const DIRECTIONAL_DERIVATIVES: bool = true;
    fn initial_states(&mut self, _store: &Store, x: &mut [f64]) {
        x[0] = self.x;
    }
    fn derivatives(&mut self, store: &Store, _t: f64, x: &[f64], dx: &mut [f64]) {
        dx[0] = -self.k * x[0] + store.real(dvr::U);
    }
    fn continuous_outputs(&mut self, store: &mut Store, _t: f64, x: &[f64]) {
        store.set_real(dvr::X, x[0]);
        store.set_real(dvr::DX, -self.k * x[0] + store.real(dvr::U));
    }
    fn directional_derivative(
        &mut self,
        _store: &Store,
        _t: f64,
        _x: &[f64],
        unknowns: &[u32],
        knowns: &[u32],
        dv: &[f64],
        dz: &mut [f64],
    ) -> Result<(), String> {
        let (mut d_x, mut d_u) = (0.0, 0.0);
        for (&k, &v) in knowns.iter().zip(dv) {
            if k == dvr::X {
                d_x += v
            } else {
                d_u += v
            }
        }
        for (z, &u) in dz.iter_mut().zip(unknowns) {
            *z = if u == dvr::DX { -self.k * d_x + d_u } else { d_x };
        }
        Ok(())
    }
}

/// A Model Exchange instance of [`Decay`] and the calls a host's solver makes.
impl<'a> Sim<'a, Decay> {
    fn me(env: &'a Env) -> Self {
        let cb = callbacks(env);
        // SAFETY: NUL-terminated name and GUID, a NULL resource location, callbacks the
        // FMU copies; the logger's `env` outlives the instance.
        let c = unsafe {
            e::instantiate::<Decay>(c"me".as_ptr(), fmi2Type_fmi2ModelExchange, GUID.as_ptr(), null(), &cb, 0, 0)
        };
        assert!(!c.is_null(), "instantiate: {}", env.last());
        Sim { c, env, model: std::marker::PhantomData }
    }
    fn states(&self, n: usize) -> Result<Vec<f64>, fmi2Status> {
        self.reals_of(n, |c, p, n| {
            // SAFETY: `c` is live; `p` is valid for `n` writes.
            unsafe { e_me::get_reals::<Decay>(c, "fmi2GetContinuousStates", p, n, |i, x| i.get_continuous_states(x)) }
        })
    }
    fn derivatives(&self, n: usize) -> Result<Vec<f64>, fmi2Status> {
        self.reals_of(n, |c, p, n| {
            // SAFETY: `c` is live; `p` is valid for `n` writes.
            unsafe { e_me::get_reals::<Decay>(c, "fmi2GetDerivatives", p, n, |i, x| i.get_derivatives(x)) }
        })
    }
    fn reals_of(
        &self,
        n: usize,
        f: impl Fn(fmi2Component, *mut f64, usize) -> fmi2Status,
    ) -> Result<Vec<f64>, fmi2Status> {
        let mut out = vec![f64::NAN; n.max(1)];
        match f(self.c, out.as_mut_ptr(), n) {
            OK => Ok(out[..n].to_vec()),
            s => Err(s),
        }
    }
    fn set_states(&self, x: &[f64]) -> fmi2Status {
        // SAFETY: `self.c` is live; `x` is valid for `x.len()` reads.
        unsafe { e_me::set_continuous_states::<Decay>(self.c, x.as_ptr(), x.len()) }
    }
    fn event_mode(&self) -> fmi2Status {
        // SAFETY: `self.c` is live.
        unsafe { e_me::enter_event_mode::<Decay>(self.c) }
    }
    fn continuous_mode(&self) -> fmi2Status {
        // SAFETY: `self.c` is live.
        unsafe { e_me::enter_continuous_time_mode::<Decay>(self.c) }
    }
    fn new_discrete_states(&self) -> (fmi2Status, fmi2EventInfo) {
        // SAFETY: an all-zero fmi2EventInfo is valid (integers and a double).
        let mut info: fmi2EventInfo = unsafe { std::mem::zeroed() };
        // SAFETY: `self.c` is live; `info` is valid for one write.
        (unsafe { e_me::new_discrete_states::<Decay>(self.c, &mut info) }, info)
    }
    fn dd(&self, unknowns: &[u32], knowns: &[u32], dv: &[f64]) -> Result<Vec<f64>, fmi2Status> {
        let mut dz = vec![f64::NAN; unknowns.len()];
        // SAFETY: `self.c` is live; the arrays are valid for their lengths.
        match unsafe {
            e_me::directional_derivative::<Decay>(
                self.c,
                unknowns.as_ptr(),
                unknowns.len(),
                knowns.as_ptr(),
                knowns.len(),
                dv.as_ptr(),
                dz.as_mut_ptr(),
            )
        } {
            OK => Ok(dz),
            s => Err(s),
        }
    }
}

use fmi2_slave::me as e_me;

#[test]
fn model_exchange_state_machine_and_calls() {
    let env = Env::default();
    let s = Sim::me(&env);
    s.refused(s.derivatives(1).unwrap_err(), "fmi2GetDerivatives is not allowed in state Instantiated");
    // SAFETY: `s.c` is live.
    s.ok(unsafe { e::setup_experiment::<Decay>(s.c, 0, 0.0, 0.0, 0, 0.0) });
    s.ok(s.set_reals(&[dvr::X0], &[3.0]));
    // SAFETY: `s.c` is live.
    s.ok(unsafe { e::enter_initialization_mode::<Decay>(s.c) });
    assert_eq!(s.states(1).unwrap(), [3.0], "the states follow the parameters during initialisation");
    // SAFETY: `s.c` is live.
    s.ok(unsafe { e::exit_initialization_mode::<Decay>(s.c) });
    // Event mode after initialisation; states only in continuous-time mode.
    s.refused(s.set_states(&[1.0]), "fmi2SetContinuousStates is not allowed in state EventMode");
    let (st, info) = s.new_discrete_states();
    s.ok(st);
    assert_eq!((info.newDiscreteStatesNeeded, info.terminateSimulation, info.nextEventTimeDefined), (0, 0, 0));
    s.ok(s.continuous_mode());
    s.refused(s.new_discrete_states().0, "fmi2NewDiscreteStates is not allowed in state ContinuousTimeMode");
    s.refused(s.step(0.0, H), "fmi2DoStep is a Co-Simulation function; this is a Model Exchange instance");
    // A solver's evaluations, stepping back too.
    s.ok(s.set_reals(&[dvr::U], &[1.0]));
    for (t, x) in [(0.5, 2.0), (0.25, 4.0), (1.0, -1.0)] {
        // SAFETY: `s.c` is live.
        s.ok(unsafe { e_me::set_time::<Decay>(s.c, t) });
        s.ok(s.set_states(&[x]));
        assert_eq!(s.derivatives(1).unwrap(), [-2.0 * x + 1.0]);
        assert_eq!(s.reals(&[dvr::X, dvr::DX]).unwrap(), [x, -2.0 * x + 1.0]);
    }
    // Wrong lengths, NaN, NULL: refused, the state kept.
    s.refused(s.set_states(&[1.0, 2.0]), "nx = 2, but Decay has 1 continuous states");
    s.refused(s.set_states(&[f64::NAN]), "x[0] (\"x\") = NaN is not a finite number; no state was changed");
    // SAFETY: `s.c` is live; a NULL x with nx = 1 is refused before it is read.
    s.refused(unsafe { e_me::set_continuous_states::<Decay>(s.c, null(), 1) }, "x is NULL with nx = 1");
    s.refused(s.derivatives(0).unwrap_err(), "nx = 0, but Decay has 1 continuous states");
    assert_eq!(s.states(1).unwrap(), [-1.0]);
    // SAFETY: `s.c` is live; `z` is not read for ni = 0.
    s.ok(unsafe { e_me::get_event_indicators::<Decay>(s.c, null_mut(), 0) });
    // SAFETY: `s.c` is live.
    s.refused(unsafe { e_me::get_event_indicators::<Decay>(s.c, null_mut(), 1) }, "no event indicators");
    // A tunable parameter: not between events, but in event mode, the states kept.
    s.refused(s.set_reals(&[dvr::K], &[4.0]), "cannot be set in state ContinuousTimeMode");
    s.ok(s.event_mode());
    s.ok(s.set_reals(&[dvr::K], &[4.0]));
    s.ok(s.new_discrete_states().0);
    s.ok(s.continuous_mode());
    assert_eq!(s.states(1).unwrap(), [-1.0]);
    assert_eq!(s.derivatives(1).unwrap(), [5.0]);
    // The Jacobian: d der(x)/dx = -k, d der(x)/du = 1, dx/dx = 1.
    assert_eq!(s.dd(&[dvr::DX, dvr::X], &[dvr::X], &[1.0]).unwrap(), [-4.0, 1.0]);
    assert_eq!(s.dd(&[dvr::DX], &[dvr::U], &[2.0]).unwrap(), [2.0]);
    s.refused(s.dd(&[dvr::DX], &[dvr::K], &[1.0]).unwrap_err(), "vKnown_ref 0 is not an input or a continuous state");
    s.refused(s.dd(&[dvr::U], &[dvr::X], &[1.0]).unwrap_err(), "vUnknown_ref 2 is not an output or a state derivative");
    s.refused(s.dd(&[dvr::DX], &[dvr::X], &[f64::NAN]).unwrap_err(), "is not finite");
    let mut nominal = [0.0];
    // SAFETY: `s.c` is live; `nominal` is valid for one write.
    s.ok(unsafe {
        e_me::get_reals::<Decay>(s.c, "fmi2GetNominalsOfContinuousStates", nominal.as_mut_ptr(), 1, |i, x| {
            i.get_nominals(x)
        })
    });
    assert_eq!(nominal, [0.5]);
    // SAFETY: `s.c` is live.
    s.ok(unsafe { e::terminate::<Decay>(s.c) });
    assert_eq!(s.states(1).unwrap(), [-1.0], "the states can be read after terminate");
}

#[test]
fn model_exchange_states_are_in_the_fmu_state_and_cs_states_are_refused() {
    let env = Env::default();
    let a = Sim::me(&env);
    for st in [
        // SAFETY: `a.c` is live.
        unsafe { e::setup_experiment::<Decay>(a.c, 0, 0.0, 0.0, 0, 0.0) },
        // SAFETY: `a.c` is live.
        unsafe { e::enter_initialization_mode::<Decay>(a.c) },
        // SAFETY: `a.c` is live.
        unsafe { e::exit_initialization_mode::<Decay>(a.c) },
    ] {
        a.ok(st);
    }
    a.ok(a.continuous_mode());
    a.ok(a.set_states(&[0.75]));
    let mut st = null_mut();
    a.ok(a.get_state(&mut st));
    let bytes = a.serialize(st);
    a.ok(a.set_states(&[9.0]));
    a.ok(a.set_state(st));
    assert_eq!(a.states(1).unwrap(), [0.75], "fmi2SetFMUstate restores the continuous states");
    a.ok(a.free_state(&mut st));
    // Into another ME instance: the same states, the same mode.
    let b = Sim::me(&env);
    let mut sb = null_mut();
    b.ok(b.deserialize(&bytes, &mut sb));
    b.ok(b.set_state(sb));
    assert_eq!(b.states(1).unwrap(), [0.75]);
    assert_eq!(b.derivatives(1).unwrap(), [-1.5]);
    b.ok(b.set_states(&[0.5]));
    b.ok(b.free_state(&mut sb));
    // A Co-Simulation instance of the same model beside it steps as it would alone, and
    // its state is no Model Exchange state.
    let cs = Sim::<Decay>::initialized_of(&env);
    cs.ok(cs.step(0.0, H));
    // (To the last bits only: Miri's exp may differ in them.)
    assert!((cs.real(dvr::X) - (-2.0 * H).exp()).abs() < 1e-15);
    let mut sc = null_mut();
    cs.ok(cs.get_state(&mut sc));
    let cs_bytes = cs.serialize(sc);
    cs.ok(cs.free_state(&mut sc));
    let mut sx = null_mut();
    b.refused(b.deserialize(&cs_bytes, &mut sx), "rejected");
    cs.refused(cs.deserialize(&bytes, &mut sx), "rejected");
    assert_eq!(b.states(1).unwrap(), [0.5], "a refused state changes nothing");
    // The CS instance refuses the ME calls.
    cs.refused(
        // SAFETY: `cs.c` is live.
        unsafe { e_me::set_time::<Decay>(cs.c, 1.0) },
        "fmi2SetTime is a Model Exchange function; this is a Co-Simulation instance",
    );
    cs.refused(
        cs.dd(&[dvr::DX], &[dvr::X], &[1.0]).unwrap_err(),
        "fmi2GetDirectionalDerivative: not supported by Decay: providesDirectionalDerivative=\"false\"",
    );
}

/// fmi2GetReal's fast path reads what the general getter reads, value for value and
/// refusal for refusal: parameters, inputs and computed outputs, repeated and mixed, in
/// initialisation and between steps, with outputs to recompute after a set; value
/// references of another type or of no variable, and a state without getting.
#[test]
fn the_real_getters_fast_path_reads_what_the_general_one_does() {
    let env = Env::default();
    let sets: [&[u32]; 8] = [
        &[vr::K],
        &[vr::G, vr::U, vr::Y],
        &[vr::Y, vr::Y, vr::K],
        &[],
        &[vr::Y, vr::N],
        &[vr::U, 99],
        &[vr::LABEL],
        &[vr::BOOM, vr::Y],
    ];
    let same = |s: &Sim, when: &str| {
        for vrs in sets {
            let (fast, general) = (s.reals(vrs), s.reals_general(vrs));
            match (&fast, &general) {
                (Ok(a), Ok(b)) => {
                    assert_eq!(
                        a.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                        b.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                        "{when}: {vrs:?}"
                    )
                }
                (Err(a), Err(b)) => assert_eq!(a, b, "{when}: {vrs:?}"),
                _ => panic!("{when}: {vrs:?}: {fast:?} against {general:?}"),
            }
        }
    };
    let s = Sim::new(&env);
    same(&s, "instantiated");
    assert!(s.reals(&[vr::Y]).is_err());
    let s = Sim::initialized(&env);
    same(&s, "initialised");
    s.ok(s.set_reals(&[vr::U], &[3.0]));
    same(&s, "after a set");
    assert_eq!(s.reals(&[vr::Y, vr::U]).unwrap()[1], 3.0);
    for k in 0..3 {
        s.ok(s.step(k as f64 * H, H));
        same(&s, "after a step");
        s.ok(s.set_reals(&[vr::G, vr::U], &[1.5 + k as f64, -2.0]));
        same(&s, "after a tunable set");
    }
}
