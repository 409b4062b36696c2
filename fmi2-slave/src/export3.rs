//! The FMI 3.0 Co-Simulation C API over the same [`Instance`] as FMI 2.0.
//! [`export_fmi3!`](crate::export_fmi3) defines every function of `fmi3Functions.h`
//! with `#[no_mangle]`, each forwarding to a function here or in [`export`](crate::export).
//!
//! What FMI 3.0 changes, and how it maps onto the instance:
//! - `fmi3InstantiateCoSimulation` takes a native `resourcePath` and an optional
//!   logger; Scheduled Execution is refused (NULL);
//! - `fmi3EnterInitializationMode` is FMI 2.0's `fmi2SetupExperiment` and
//!   `fmi2EnterInitializationMode` in one call;
//! - getters and setters carry `nValues`, which must equal the number of values the
//!   value references hold; the types FMI 3.0 adds (Float32, the 8/16/64-bit and
//!   unsigned integers, Binary, Clock) have no variables here and are refused by value
//!   reference;
//! - the independent variable `time` ([`time_value_reference`]) is read as the
//!   instance's time and is never settable;
//! - `fmi3DoStep` reports through out-pointers (no event handling needed, no
//!   termination, `lastSuccessfulTime`);
//! - no event mode in Co-Simulation (`hasEventMode="false"`): the event-mode functions
//!   are refused there, as are those of Scheduled Execution and clocks;
//! - Model Exchange (a model with [`Model::MODEL_EXCHANGE`]): `fmi3InstantiateModelExchange`
//!   makes the same Model Exchange instance as FMI 2.0's, and the FMI 3.0 calls forward
//!   to FMI 2.0's ([`me`](crate::me)); `fmi3UpdateDiscreteStates` is `fmi2NewDiscreteStates`
//!   with out-pointers. A model without Model Exchange refuses them all.
//!
//! # Safety
//!
//! The contract of [`export`](crate::export) with FMI 3.0's types: the instance is
//! NULL or a value [`instantiate_co_simulation`] returned and not yet freed; a pointer
//! paired with a count is NULL or valid for that many elements; strings are NULL or
//! NUL-terminated; `fmi3Boolean`s are read as bytes (any non-zero byte is true), so a
//! caller's malformed `bool` is not undefined behaviour here.

use crate::export::{call_log, null_values, vr_slice, with, Component};
use crate::instance::{allowed, Outcome, Status};
use crate::sys3::*;
use crate::{Api, Error, Instance, Logger, Model, Value};
use model_description::{time_value_reference, ArrayVariable, VarType};
use std::ffi::CStr;
use std::panic::{catch_unwind, AssertUnwindSafe};

/// An `fmi2Status` as the `fmi3Status` of the same number (OK 0 … Fatal 4).
#[inline(always)]
fn st(s: crate::sys::fmi2Status) -> fmi3Status {
    s as fmi3Status
}

/// [`with`] for an `fmi3Instance`.
///
/// # Safety
/// As [`with`].
#[inline(always)]
unsafe fn with3<M: Model>(
    c: fmi3Instance,
    func: &'static str,
    f: impl FnOnce(&mut Instance<M>) -> Outcome,
) -> fmi3Status {
    // SAFETY: the caller's contract for `c` (an fmi3Instance is what an fmi2Component is:
    // the pointer `instantiate_co_simulation` returned).
    st(unsafe { with::<M>(c, func, f) })
}

/// # Safety
/// `s` is NULL or a NUL-terminated string that outlives `'a`.
unsafe fn opt_str<'a>(s: fmi3String) -> Option<&'a str> {
    if s.is_null() {
        None
    } else {
        // SAFETY: non-NULL, so NUL-terminated and live by the contract.
        unsafe { CStr::from_ptr(s) }.to_str().ok()
    }
}

/// `fmi3InstantiateCoSimulation`: a new instance, or NULL (said through the logger
/// when there is one).
///
/// # Safety
/// The strings are NULL or NUL-terminated; `log_message` (if not NULL) may be called
/// with `env` for the life of the instance; the intermediate-variable array is not read.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate_co_simulation<M: Model>(
    instance_name: fmi3String,
    token: fmi3String,
    resource_path: fmi3String,
    _visible: u8,
    logging_on: u8,
    event_mode_used: u8,
    early_return_allowed: u8,
    _required_intermediate: *const fmi3ValueReference,
    _n_required_intermediate: usize,
    env: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
    _intermediate_update: fmi3IntermediateUpdateCallback,
) -> fmi3Instance {
    let new = NewInstance { instance_name, token, resource_path, logging_on, env, log_message };
    // SAFETY: the caller's contract for the strings and the logger.
    unsafe {
        new.instantiate::<M>("fmi3InstantiateCoSimulation", event_mode_used != 0, |logger, resources| {
            Instance::<M>::with_resources(logger, resources).with_early_return(early_return_allowed != 0)
        })
    }
}

/// `fmi3InstantiateModelExchange`: a new Model Exchange instance of a model that has
/// it ([`Model::MODEL_EXCHANGE`]), or NULL, said through the logger.
///
/// # Safety
/// As [`instantiate_co_simulation`].
pub unsafe fn instantiate_model_exchange<M: Model>(
    instance_name: fmi3String,
    token: fmi3String,
    resource_path: fmi3String,
    _visible: u8,
    logging_on: u8,
    env: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
) -> fmi3Instance {
    const F: &str = "fmi3InstantiateModelExchange";
    if !M::MODEL_EXCHANGE {
        // SAFETY: the caller's contract.
        return unsafe { instantiate_other::<M>(F, instance_name, env, log_message) };
    }
    let new = NewInstance { instance_name, token, resource_path, logging_on, env, log_message };
    // SAFETY: the caller's contract for the strings and the logger.
    unsafe { new.instantiate::<M>(F, false, Instance::<M>::model_exchange) }
}

/// The arguments the instantiation functions share.
struct NewInstance {
    instance_name: fmi3String,
    token: fmi3String,
    resource_path: fmi3String,
    logging_on: u8,
    env: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
}

impl NewInstance {
    /// The instance `make` builds from the logger and the resources folder, after the
    /// checks of the name, the token and (Co-Simulation) `eventModeUsed`; NULL if one
    /// fails (said through the logger) or on a panic.
    ///
    /// # Safety
    /// The strings are NULL or NUL-terminated; `log_message` (if not NULL) may be
    /// called with `env` for the life of the instance.
    unsafe fn instantiate<M: Model>(
        self,
        func: &str,
        event_mode_used: bool,
        make: impl FnOnce(Logger, Option<std::path::PathBuf>) -> Instance<M>,
    ) -> fmi3Instance {
        let r = catch_unwind(AssertUnwindSafe(|| {
            let info = M::info();
            // SAFETY: NULL or NUL-terminated by the contract; copied into the logger.
            let name = unsafe { opt_str(self.instance_name) }.unwrap_or("");
            let shown = if name.is_empty() { "?" } else { name };
            let logger = Logger::new_fmi3(self.log_message, self.env, shown, self.logging_on != 0);
            if name.is_empty() {
                logger.error(&format!("{func}: instanceName must be a non-empty string"));
                return std::ptr::null_mut();
            }
            // SAFETY: NULL or NUL-terminated by the contract (read in this call only).
            match unsafe { opt_str(self.token) } {
                Some(t) if t == info.guid => {}
                t => {
                    logger.error(&format!(
                        "{func}: instantiationToken mismatch: this binary implements {} {}, the model description in use says {}",
                        info.model_identifier,
                        info.guid,
                        t.unwrap_or("(none)")
                    ));
                    return std::ptr::null_mut();
                }
            }
            if event_mode_used {
                logger.error(&format!(
                    "{func}: eventModeUsed = true, but {} has no event mode (hasEventMode=\"false\"): instantiate it with eventModeUsed = false",
                    info.model_identifier
                ));
                return std::ptr::null_mut();
            }
            if logger.calls_enabled() {
                logger.call(&format!("{func}(instanceName=\"{name}\")"));
            }
            // FMI 3.0 passes the resources folder as a native path (NULL: none). As in FMI
            // 2.0, only a model that needs it can say what it misses.
            // SAFETY: NULL or NUL-terminated by the contract (copied into a path here).
            let resources =
                unsafe { opt_str(self.resource_path) }.filter(|s| !s.is_empty()).map(std::path::PathBuf::from);
            Component::into_raw(make(logger, resources).with_api(Api::Fmi3))
        }));
        r.unwrap_or(std::ptr::null_mut())
    }
}

/// `fmi3InstantiateModelExchange` of a model without it, and
/// `fmi3InstantiateScheduledExecution`: NULL, said through the logger.
///
/// # Safety
/// `instance_name` is NULL or NUL-terminated; `log_message` may be called with `env`.
pub unsafe fn instantiate_other<M: Model>(
    func: &str,
    instance_name: fmi3String,
    env: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
) -> fmi3Instance {
    let _ = catch_unwind(|| {
        // SAFETY: NULL or NUL-terminated by the contract.
        let name = unsafe { opt_str(instance_name) }.unwrap_or("?");
        let (kind, use_) = if M::MODEL_EXCHANGE {
            ("Model Exchange and Co-Simulation", "fmi3InstantiateModelExchange or fmi3InstantiateCoSimulation")
        } else {
            ("Co-Simulation", "fmi3InstantiateCoSimulation")
        };
        Logger::new_fmi3(log_message, env, name, false)
            .error(&format!("{func}: {} is a {kind} FMU; use {use_}", M::info().model_identifier));
    });
    std::ptr::null_mut()
}

/// `fmi3EnterInitializationMode`: the experiment (FMI 2.0's `fmi2SetupExperiment`),
/// then initialisation mode; nothing changes if either is refused.
///
/// # Safety
/// The [module](self) contract for `c`.
pub unsafe fn enter_initialization_mode<M: Model>(
    c: fmi3Instance,
    tol_defined: u8,
    tol: f64,
    start: f64,
    stop_defined: u8,
    stop: f64,
) -> fmi3Status {
    // SAFETY: the caller's contract for `c`.
    unsafe {
        with3::<M>(c, "fmi3EnterInitializationMode", |inst| {
            call_log(inst, || {
                format!("fmi3EnterInitializationMode(toleranceDefined={tol_defined}, tolerance={tol}, startTime={start}, stopTimeDefined={stop_defined}, stopTime={stop})")
            });
            inst.setup_experiment((tol_defined != 0).then_some(tol), start, (stop_defined != 0).then_some(stop))?;
            inst.enter_initialization_mode()
        })
    }
}

/// The value references of a getter or setter, after the checks of its arguments:
/// `vr` NULL with `nvr > 0`, `values` NULL (`values_null`) with values to move, and
/// `nValues` that is not the number of values the value references hold (one for a
/// scalar, its length for an array of `arrays`) are refused.
///
/// # Safety
/// `vr` is NULL or valid for reading `nvr` value references for `'a`.
unsafe fn value_refs<'a>(
    func: &str,
    arrays: &[ArrayVariable],
    vr: *const fmi3ValueReference,
    nvr: usize,
    values_null: bool,
    n_values: usize,
) -> Result<&'a [u32], Error> {
    // SAFETY: the caller's contract for `vr`.
    let vrs = unsafe { vr_slice(vr, nvr, func) }?;
    let held = values_held(arrays, vrs);
    if n_values != held {
        return Err(Error::Argument(format!(
            "{func}: nValues = {n_values}, but the {} value references hold {held} values",
            vrs.len()
        )));
    }
    if held > 0 && values_null {
        return Err(null_values(func, "values", nvr));
    }
    Ok(vrs)
}

/// How many values `vrs` hold: one per scalar, the length of each array.
fn values_held(arrays: &[ArrayVariable], vrs: &[u32]) -> usize {
    if arrays.is_empty() {
        return vrs.len();
    }
    vrs.iter().map(|&r| arrays.iter().find(|a| a.value_reference == r).map_or(1, |a| a.len)).sum()
}

/// The getters of the four types with variables: `fmi3GetFloat64`, `fmi3GetInt32`,
/// `fmi3GetBoolean` (and, through [`get_string`], `fmi3GetString`). `time`'s value
/// reference reads the instance's time.
///
/// # Safety
/// The [module](self) contract: `vr` valid for `nvr` reads and `out` for `n_values`
/// writes (or NULL).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub unsafe fn get<M: Model, T: Copy>(
    c: fmi3Instance,
    func: &'static str,
    ty: VarType,
    vr: *const fmi3ValueReference,
    nvr: usize,
    out: *mut T,
    n_values: usize,
    conv: fn(&Value) -> T,
) -> fmi3Status {
    // SAFETY: the caller's contract for `c`; `vr` and `out` are used after their NULL
    // checks, at indices below `nvr` = `n_values`.
    unsafe {
        with3::<M>(c, func, |inst| {
            let vrs = value_refs(func, M::info().arrays, vr, nvr, out.is_null(), n_values)?;
            call_log(inst, || format!("{func}(valueReferences={vrs:?})"));
            let info = M::info();
            let time_vr = time_value_reference(info.variables);
            let special = |r: &u32| *r == time_vr || info.array(*r).is_some();
            if !vrs.iter().any(special) {
                return inst.get(func, ty, vrs, &mut |k, v| *out.add(k) = conv(v));
            }
            // With time or arrays: each value reference in turn, at its offset (all
            // checked before any is written, as for the scalars).
            inst.check_state(allowed::GET, func)?;
            for &r in vrs {
                match info.array(r) {
                    Some(_) if ty != VarType::Real => {
                        return Err(Error::Variable(format!("{func}: value reference {r} is a Float64 array")))
                    }
                    Some(_) => {}
                    None if r == time_vr && ty != VarType::Real => {
                        return Err(Error::Variable(format!(
                            "{func}: value reference {r} is \"time\", a Float64 variable"
                        )))
                    }
                    None if r == time_vr => {}
                    None => {
                        inst.get(func, ty, &[r], &mut |_, _| {})?;
                    }
                }
            }
            let t = inst.time();
            let mut at = 0;
            for &r in vrs {
                if let Some(a) = info.array(r) {
                    let mut values = vec![0.0; a.len];
                    inst.get_array(func, r, &mut values)?;
                    for (k, x) in values.into_iter().enumerate() {
                        *out.add(at + k) = conv(&Value::Real(x));
                    }
                    at += a.len;
                } else if r == time_vr {
                    // A Float64 getter (the first pass refused the others).
                    *out.add(at) = conv(&Value::Real(t));
                    at += 1;
                } else {
                    inst.get(func, ty, &[r], &mut |_, v| *out.add(at) = conv(v))?;
                    at += 1;
                }
            }
            Ok(Status::Ok)
        })
    }
}

/// `fmi3GetString`: the strings stay valid until the next call on the instance.
///
/// # Safety
/// The [module](self) contract: `vr` valid for `nvr` reads, `out` for `n_values`
/// writes (or NULL).
pub unsafe fn get_string<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    out: *mut fmi3String,
    n_values: usize,
) -> fmi3Status {
    const F: &str = "fmi3GetString";
    // SAFETY: the caller's contract; `out` is used after its NULL check, one string per vr.
    unsafe {
        with3::<M>(c, F, |inst| {
            let vrs = value_refs(F, M::info().arrays, vr, nvr, out.is_null(), n_values)?;
            let (r, texts) = inst.get_strings(F, vrs)?;
            for (k, s) in texts.iter().enumerate() {
                *out.add(k) = s.as_ptr();
            }
            Ok(r)
        })
    }
}

/// Refuses a set of `time`, the independent variable, and of an array (they are
/// outputs).
fn refuse_unsettable<M: Model>(func: &str, vrs: &[u32]) -> Result<(), Error> {
    let info = M::info();
    let time_vr = time_value_reference(info.variables);
    if vrs.contains(&time_vr) {
        return Err(Error::Variable(format!(
            "{func}: value reference {time_vr} is \"time\", the independent variable: it is set by fmi3EnterInitializationMode and advanced by fmi3DoStep (Co-Simulation) or set by fmi3SetTime (Model Exchange)"
        )));
    }
    if let Some(a) = vrs.iter().find_map(|&r| info.array(r)) {
        return Err(Error::Variable(format!("{func}: \"{}\" is an output array: it cannot be set", a.name)));
    }
    Ok(())
}

/// `fmi3SetFloat64`: all-or-nothing, as FMI 2.0's `fmi2SetReal`.
///
/// # Safety
/// The [module](self) contract: `vr` and `input` valid for `nvr` reads (or NULL).
#[inline(always)]
pub unsafe fn set_float64<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    input: *const f64,
    n_values: usize,
) -> fmi3Status {
    const F: &str = "fmi3SetFloat64";
    // SAFETY: the caller's contract; `input` is read after its NULL check, `nvr` values.
    unsafe {
        with3::<M>(c, F, |inst| {
            let vrs = value_refs(F, M::info().arrays, vr, nvr, input.is_null(), n_values)?;
            refuse_unsettable::<M>(F, vrs)?;
            let xs: &[f64] = if nvr == 0 { &[] } else { std::slice::from_raw_parts(input, nvr) };
            call_log(inst, || format!("{F}(valueReferences={vrs:?}, values={xs:?})"));
            inst.set_reals(F, vrs, xs)
        })
    }
}

/// `fmi3SetInt32`, `fmi3SetBoolean`, `fmi3SetString`: each value converted by `conv`,
/// all before any is applied.
///
/// # Safety
/// The [module](self) contract: `vr` and `input` valid for `nvr` reads (or NULL), and
/// `conv` safe on each element.
#[allow(clippy::too_many_arguments)]
pub unsafe fn set<M: Model, T: Copy>(
    c: fmi3Instance,
    func: &'static str,
    ty: VarType,
    vr: *const fmi3ValueReference,
    nvr: usize,
    input: *const T,
    n_values: usize,
    conv: fn(T) -> Result<Value, &'static str>,
) -> fmi3Status {
    // SAFETY: the caller's contract; `input` is read after its NULL check, `nvr` values.
    unsafe {
        with3::<M>(c, func, |inst| {
            let vrs = value_refs(func, M::info().arrays, vr, nvr, input.is_null(), n_values)?;
            refuse_unsettable::<M>(func, vrs)?;
            let values = (0..nvr)
                .map(|k| conv(*input.add(k)).map_err(|e| Error::Argument(format!("{func}: {e}"))))
                .collect::<Result<Vec<Value>, Error>>()?;
            call_log(inst, || format!("{func}(valueReferences={vrs:?}, values={values:?})"));
            inst.set(func, ty, vrs, &values)
        })
    }
}

/// Getters and setters of the types FMI 3.0 adds (no variable has them): each value
/// reference is refused with what it is.
///
/// # Safety
/// The [module](self) contract: `vr` valid for `nvr` reads (or NULL); nothing else is read.
pub unsafe fn no_such_type<M: Model>(
    c: fmi3Instance,
    func: &'static str,
    type_name: &'static str,
    set: bool,
    vr: *const fmi3ValueReference,
    nvr: usize,
) -> fmi3Status {
    // SAFETY: the caller's contract.
    unsafe {
        with3::<M>(c, func, |inst| {
            inst.check_state(if set { allowed::SET } else { allowed::GET }, func)?;
            let vrs = vr_slice(vr, nvr, func)?;
            let info = M::info();
            let Some(&r) = vrs.first() else { return Ok(Status::Ok) };
            let what = if r == time_value_reference(info.variables) {
                format!("value reference {r} is \"time\", a Float64 variable")
            } else {
                match info.index_of(r).map(|i| &info.variables[i]) {
                    Some(v) => {
                        let t = match v.ty {
                            VarType::Real => "Float64",
                            VarType::Integer => "Int32",
                            VarType::Boolean => "Boolean",
                            VarType::String => "String",
                        };
                        format!("value reference {r} is \"{}\", a {t} variable", v.name)
                    }
                    None => format!("value reference {r} is not a variable of {}", info.model_name),
                }
            };
            Err(Error::Variable(format!("{func}: {} has no {type_name} variables; {what}", info.model_identifier)))
        })
    }
}

/// `fmi3DoStep`: FMI 2.0's step, with FMI 3.0's report: no event handling needed (no
/// event mode), no termination, and `lastSuccessfulTime`, the instance's time after the
/// call (also when the step failed). With `earlyReturnAllowed` at instantiation the
/// model may stop at an event inside the step ([`Model::step_to_event`]): `earlyReturn`
/// is then true and `lastSuccessfulTime` the event's time.
///
/// # Safety
/// The [module](self) contract; each out-pointer is NULL (refused) or valid for one write.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub unsafe fn do_step<M: Model>(
    c: fmi3Instance,
    t: f64,
    h: f64,
    _no_prior: u8,
    event_handling_needed: *mut u8,
    terminate_simulation: *mut u8,
    early_return: *mut u8,
    last_successful_time: *mut f64,
) -> fmi3Status {
    const F: &str = "fmi3DoStep";
    // SAFETY: the caller's contract; the out-pointers are written after their NULL checks.
    unsafe {
        with3::<M>(c, F, |inst| {
            if event_handling_needed.is_null()
                || terminate_simulation.is_null()
                || early_return.is_null()
                || last_successful_time.is_null()
            {
                return Err(Error::Argument(format!(
                    "{F}: eventHandlingNeeded, terminateSimulation, earlyReturn and lastSuccessfulTime must not be NULL"
                )));
            }
            call_log(inst, || format!("{F}(currentCommunicationPoint={t}, communicationStepSize={h})"));
            let r = if inst.early_return() { inst.do_step_early(t, h) } else { inst.do_step(t, h).map(|s| (s, false)) };
            *event_handling_needed = 0;
            *terminate_simulation = 0;
            *early_return = matches!(r, Ok((_, true))) as u8;
            *last_successful_time = inst.time();
            r.map(|(s, _)| s)
        })
    }
}

// ---- Model Exchange (a model with [`Model::MODEL_EXCHANGE`]; the others refuse) ----

/// Why a model without Model Exchange refuses its functions.
pub const NO_MODEL_EXCHANGE: &str = "a Co-Simulation FMU (no Model Exchange)";

/// `f()` for a model with Model Exchange; otherwise `func` is refused as unsupported.
///
/// # Safety
/// The [module](self) contract for `c`.
#[inline(always)]
pub unsafe fn me<M: Model>(
    c: fmi3Instance,
    func: &'static str,
    f: impl FnOnce() -> crate::sys::fmi2Status,
) -> fmi3Status {
    if M::MODEL_EXCHANGE {
        st(f())
    } else {
        // SAFETY: the caller's contract for `c`.
        unsafe { unsupported::<M>(c, func, NO_MODEL_EXCHANGE) }
    }
}

/// `fmi3UpdateDiscreteStates` of a Model Exchange instance (FMI 2.0's
/// `fmi2NewDiscreteStates`): the model has no discrete states and no time events.
///
/// # Safety
/// The [module](self) contract; each out-pointer is NULL (refused) or valid for one write.
pub unsafe fn update_discrete_states<M: Model>(
    c: fmi3Instance,
    need_update: *mut u8,
    terminate: *mut u8,
    nominals_changed: *mut u8,
    values_changed: *mut u8,
    next_time_defined: *mut u8,
    next_time: *mut f64,
) -> fmi3Status {
    const F: &str = "fmi3UpdateDiscreteStates";
    if !M::MODEL_EXCHANGE {
        // SAFETY: the caller's contract for `c`.
        return unsafe { unsupported::<M>(c, F, "hasEventMode=\"false\"") };
    }
    // SAFETY: the caller's contract; the out-pointers are written after their NULL checks.
    unsafe {
        with3::<M>(c, F, |inst| {
            let outs = [need_update, terminate, nominals_changed, values_changed, next_time_defined];
            if outs.iter().any(|p| p.is_null()) || next_time.is_null() {
                return Err(Error::Argument(format!("{F}: none of the six out-pointers may be NULL")));
            }
            call_log(inst, || format!("{F}()"));
            let e = inst.new_discrete_states()?;
            *need_update = e.new_discrete_states_needed as u8;
            *terminate = e.terminate_simulation as u8;
            *nominals_changed = e.nominals_of_continuous_states_changed as u8;
            *values_changed = e.values_of_continuous_states_changed as u8;
            *next_time_defined = e.next_event_time.is_some() as u8;
            *next_time = e.next_event_time.unwrap_or(0.0);
            Ok(Status::Ok)
        })
    }
}

/// `fmi3EvaluateDiscreteStates`: nothing to evaluate (no discrete states), allowed where
/// `fmi3UpdateDiscreteStates` is.
///
/// # Safety
/// The [module](self) contract for `c`.
pub unsafe fn evaluate_discrete_states<M: Model>(c: fmi3Instance) -> fmi3Status {
    const F: &str = "fmi3EvaluateDiscreteStates";
    if !M::MODEL_EXCHANGE {
        // SAFETY: the caller's contract for `c`.
        return unsafe { unsupported::<M>(c, F, "hasEventMode=\"false\"") };
    }
    // SAFETY: the caller's contract for `c`.
    unsafe {
        with3::<M>(c, F, |inst| {
            call_log(inst, || format!("{F}()"));
            inst.new_discrete_states().map(|_| Status::Ok)
        })
    }
}

/// `fmi3CompletedIntegratorStep`: writes `*enter_event_mode` and `*terminate` (never
/// either: no step events).
///
/// # Safety
/// The [module](self) contract: both out-pointers NULL (refused) or valid for one write.
pub unsafe fn completed_integrator_step<M: Model>(
    c: fmi3Instance,
    _no_set_prior: u8,
    enter_event_mode: *mut u8,
    terminate: *mut u8,
) -> fmi3Status {
    const F: &str = "fmi3CompletedIntegratorStep";
    // SAFETY: the caller's contract; the out-pointers are written after their NULL checks.
    unsafe {
        me::<M>(c, F, || {
            with::<M>(c, F, |inst| {
                if enter_event_mode.is_null() || terminate.is_null() {
                    return Err(Error::Argument(format!("{F}: enterEventMode or terminateSimulation is NULL")));
                }
                let (event, stop) = inst.completed_integrator_step()?;
                *enter_event_mode = event as u8;
                *terminate = stop as u8;
                Ok(Status::Ok)
            })
        })
    }
}

/// `fmi3GetNumberOfContinuousStates` (`continuous`) or `fmi3GetNumberOfEventIndicators`
/// of a Model Exchange instance, in any state.
///
/// # Safety
/// The [module](self) contract: `n` is NULL (refused) or valid for one write.
pub unsafe fn get_number_of<M: Model>(
    c: fmi3Instance,
    func: &'static str,
    continuous: bool,
    n: *mut usize,
) -> fmi3Status {
    // SAFETY: the caller's contract; `n` is written after its NULL check.
    unsafe {
        me::<M>(c, func, || {
            with::<M>(c, func, |inst| {
                if !inst.is_model_exchange() {
                    return Err(Error::Unsupported(format!(
                        "{func} is a Model Exchange function; this is a Co-Simulation instance"
                    )));
                }
                if n.is_null() {
                    return Err(Error::Argument(format!("{func}: the out-pointer is NULL")));
                }
                *n = if continuous { M::STATES.len() } else { 0 };
                Ok(Status::Ok)
            })
        })
    }
}

/// `fmi3GetDirectionalDerivative`: FMI 2.0's, after the check that the seed has one
/// value per known and the sensitivity one per unknown (all are scalars).
///
/// # Safety
/// The [module](self) contract: `unknowns` valid for `n_unknowns` reads, `knowns` and
/// `seed` for `n_knowns`, `sensitivity` for `n_unknowns` writes (each or NULL).
#[allow(clippy::too_many_arguments)]
pub unsafe fn directional_derivative<M: Model>(
    c: fmi3Instance,
    unknowns: *const fmi3ValueReference,
    n_unknowns: usize,
    knowns: *const fmi3ValueReference,
    n_knowns: usize,
    seed: *const f64,
    n_seed: usize,
    sensitivity: *mut f64,
    n_sensitivity: usize,
) -> fmi3Status {
    const F: &str = "fmi3GetDirectionalDerivative";
    if n_seed != n_knowns || n_sensitivity != n_unknowns {
        // SAFETY: the caller's contract for `c`.
        return unsafe {
            with3::<M>(c, F, |inst| {
                inst.check_state(allowed::DERIVATIVES, F)?;
                Err(Error::Argument(format!(
                    "{F}: nSeed = {n_seed} and nSensitivity = {n_sensitivity} must equal nKnowns = {n_knowns} and nUnknowns = {n_unknowns} (every variable is a scalar)"
                )))
            })
        };
    }
    // SAFETY: the caller's contract, with the lengths checked equal.
    st(unsafe { crate::me::directional_derivative::<M>(c, unknowns, n_unknowns, knowns, n_knowns, seed, sensitivity) })
}

/// A function whose capability this FMU does not have: refused, with why.
///
/// # Safety
/// The [module](self) contract for `c` (no other argument is read).
pub unsafe fn unsupported<M: Model>(c: fmi3Instance, func: &'static str, why: &'static str) -> fmi3Status {
    // SAFETY: the caller's contract for `c`.
    st(unsafe { crate::export::unsupported::<M>(c, func, why) })
}

pub const VERSION: &CStr = c"3.0";

pub fn bool_in(x: u8) -> Result<Value, &'static str> {
    Ok(Value::Boolean(x != 0))
}
pub fn bool_of(v: &Value) -> u8 {
    matches!(v, Value::Boolean(true)) as u8
}

/// In [`export_fmi3!`]: a function of a capability this FMU does not have.
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_unsupported {
    ($name:ident ( $($arg:ident : $t:ty),* ), $why:literal) => {
        #[no_mangle]
        pub unsafe extern "C" fn $name(c: fmi3Instance $(, $arg: $t)*) -> fmi3Status {
            $(let _ = $arg;)*
            e::unsupported::<M>(c, stringify!($name), $why)
        }
    };
}

/// In [`export_fmi3!`]: the getter and setter of a type no variable has.
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_no_such_type {
    ($get:ident, $set:ident, $t:ty, $name:literal) => {
        #[no_mangle]
        pub unsafe extern "C" fn $get(c: fmi3Instance, vr: Vr, nvr: usize, _v: *mut $t, _n: usize) -> fmi3Status {
            e::no_such_type::<M>(c, stringify!($get), $name, false, vr, nvr)
        }
        #[no_mangle]
        pub unsafe extern "C" fn $set(c: fmi3Instance, vr: Vr, nvr: usize, _v: *const $t, _n: usize) -> fmi3Status {
            e::no_such_type::<M>(c, stringify!($set), $name, true, vr, nvr)
        }
    };
}

/// Exports the FMI 3.0 functions for model type `$m` (beside [`export_fmi2!`](crate::export_fmi2):
/// one binary serves both editions).
#[macro_export]
macro_rules! export_fmi3 {
    ($m:ty) => {
        mod __fmi3_exports {
            use super::*;
            use $crate::export as e2;
            use $crate::export3 as e;
            use $crate::model_description_types::VarType;
            use $crate::sys3::*;
            type M = $m;
            type B = u8;
            type Vr = *const fmi3ValueReference;

            #[no_mangle]
            pub extern "C" fn fmi3GetVersion() -> *const ::std::ffi::c_char {
                e::VERSION.as_ptr()
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetDebugLogging(c: fmi3Instance, on: B, n: usize, cats: *const fmi3String) -> fmi3Status {
                e2::set_debug_logging::<M>(c, on as _, n, cats) as fmi3Status
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
                name: fmi3String,
                token: fmi3String,
                res: fmi3String,
                visible: B,
                logging_on: B,
                event_mode_used: B,
                early_return_allowed: B,
                required: Vr,
                n_required: usize,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
                intermediate: fmi3IntermediateUpdateCallback,
            ) -> fmi3Instance {
                e::instantiate_co_simulation::<M>(
                    name, token, res, visible, logging_on, event_mode_used, early_return_allowed, required,
                    n_required, env, log, intermediate,
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateModelExchange(
                name: fmi3String,
                token: fmi3String,
                res: fmi3String,
                visible: B,
                logging_on: B,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
            ) -> fmi3Instance {
                e::instantiate_model_exchange::<M>(name, token, res, visible, logging_on, env, log)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
                name: fmi3String,
                _token: fmi3String,
                _res: fmi3String,
                _visible: B,
                _logging_on: B,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
                _clock_update: fmi3ClockUpdateCallback,
                _lock: fmi3LockPreemptionCallback,
                _unlock: fmi3UnlockPreemptionCallback,
            ) -> fmi3Instance {
                e::instantiate_other::<M>("fmi3InstantiateScheduledExecution", name, env, log)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeInstance(c: fmi3Instance) {
                e2::free_instance::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterInitializationMode(
                c: fmi3Instance,
                td: B,
                tol: f64,
                start: f64,
                sd: B,
                stop: f64,
            ) -> fmi3Status {
                e::enter_initialization_mode::<M>(c, td, tol, start, sd, stop)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ExitInitializationMode(c: fmi3Instance) -> fmi3Status {
                e2::exit_initialization_mode::<M>(c) as fmi3Status
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Terminate(c: fmi3Instance) -> fmi3Status {
                e2::terminate::<M>(c) as fmi3Status
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Reset(c: fmi3Instance) -> fmi3Status {
                e2::reset::<M>(c) as fmi3Status
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFloat64(c: fmi3Instance, vr: Vr, nvr: usize, v: *mut f64, n: usize) -> fmi3Status {
                e::get::<M, f64>(c, "fmi3GetFloat64", VarType::Real, vr, nvr, v, n, e2::real_of)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt32(c: fmi3Instance, vr: Vr, nvr: usize, v: *mut i32, n: usize) -> fmi3Status {
                e::get::<M, i32>(c, "fmi3GetInt32", VarType::Integer, vr, nvr, v, n, e2::int_of)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBoolean(c: fmi3Instance, vr: Vr, nvr: usize, v: *mut B, n: usize) -> fmi3Status {
                e::get::<M, B>(c, "fmi3GetBoolean", VarType::Boolean, vr, nvr, v, n, e::bool_of)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetString(c: fmi3Instance, vr: Vr, nvr: usize, v: *mut fmi3String, n: usize) -> fmi3Status {
                e::get_string::<M>(c, vr, nvr, v, n)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFloat64(c: fmi3Instance, vr: Vr, nvr: usize, v: *const f64, n: usize) -> fmi3Status {
                e::set_float64::<M>(c, vr, nvr, v, n)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt32(c: fmi3Instance, vr: Vr, nvr: usize, v: *const i32, n: usize) -> fmi3Status {
                e::set::<M, i32>(c, "fmi3SetInt32", VarType::Integer, vr, nvr, v, n, e2::int_in)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBoolean(c: fmi3Instance, vr: Vr, nvr: usize, v: *const B, n: usize) -> fmi3Status {
                e::set::<M, B>(c, "fmi3SetBoolean", VarType::Boolean, vr, nvr, v, n, e::bool_in)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetString(c: fmi3Instance, vr: Vr, nvr: usize, v: *const fmi3String, n: usize) -> fmi3Status {
                e::set::<M, fmi3String>(c, "fmi3SetString", VarType::String, vr, nvr, v, n, |x| unsafe { e2::string_in(x) })
            }
            $crate::__fmi3_no_such_type!(fmi3GetFloat32, fmi3SetFloat32, f32, "Float32");
            $crate::__fmi3_no_such_type!(fmi3GetInt8, fmi3SetInt8, i8, "Int8");
            $crate::__fmi3_no_such_type!(fmi3GetUInt8, fmi3SetUInt8, u8, "UInt8");
            $crate::__fmi3_no_such_type!(fmi3GetInt16, fmi3SetInt16, i16, "Int16");
            $crate::__fmi3_no_such_type!(fmi3GetUInt16, fmi3SetUInt16, u16, "UInt16");
            $crate::__fmi3_no_such_type!(fmi3GetUInt32, fmi3SetUInt32, u32, "UInt32");
            $crate::__fmi3_no_such_type!(fmi3GetInt64, fmi3SetInt64, i64, "Int64");
            $crate::__fmi3_no_such_type!(fmi3GetUInt64, fmi3SetUInt64, u64, "UInt64");
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBinary(
                c: fmi3Instance,
                vr: Vr,
                nvr: usize,
                _sizes: *mut usize,
                _v: *mut fmi3Binary,
                _n: usize,
            ) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3GetBinary", "Binary", false, vr, nvr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBinary(
                c: fmi3Instance,
                vr: Vr,
                nvr: usize,
                _sizes: *const usize,
                _v: *const fmi3Binary,
                _n: usize,
            ) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3SetBinary", "Binary", true, vr, nvr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetClock(c: fmi3Instance, vr: Vr, nvr: usize, _v: *mut B) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3GetClock", "Clock", false, vr, nvr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetClock(c: fmi3Instance, vr: Vr, nvr: usize, _v: *const B) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3SetClock", "Clock", true, vr, nvr)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFMUState(c: fmi3Instance, s: *mut fmi3FMUState) -> fmi3Status {
                e2::get_fmu_state::<M>(c, s) as fmi3Status
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFMUState(c: fmi3Instance, s: fmi3FMUState) -> fmi3Status {
                e2::set_fmu_state::<M>(c, s) as fmi3Status
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeFMUState(c: fmi3Instance, s: *mut fmi3FMUState) -> fmi3Status {
                e2::free_fmu_state::<M>(c, s) as fmi3Status
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializedFMUStateSize(c: fmi3Instance, s: fmi3FMUState, size: *mut usize) -> fmi3Status {
                e2::serialized_fmu_state_size::<M>(c, s, size) as fmi3Status
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializeFMUState(c: fmi3Instance, s: fmi3FMUState, b: *mut fmi3Byte, size: usize) -> fmi3Status {
                e2::serialize_fmu_state::<M>(c, s, b as *mut _, size) as fmi3Status
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DeserializeFMUState(
                c: fmi3Instance,
                b: *const fmi3Byte,
                size: usize,
                s: *mut fmi3FMUState,
            ) -> fmi3Status {
                e2::deserialize_fmu_state::<M>(c, b as *const _, size, s) as fmi3Status
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DoStep(
                c: fmi3Instance,
                t: f64,
                h: f64,
                no_prior: B,
                event: *mut B,
                terminate: *mut B,
                early: *mut B,
                last: *mut f64,
            ) -> fmi3Status {
                e::do_step::<M>(c, t, h, no_prior, event, terminate, early, last)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterEventMode(c: fmi3Instance) -> fmi3Status {
                if M::MODEL_EXCHANGE {
                    $crate::me::enter_event_mode::<M>(c) as fmi3Status
                } else {
                    e::unsupported::<M>(c, "fmi3EnterEventMode", "hasEventMode=\"false\"")
                }
            }
            $crate::__fmi3_unsupported!(fmi3EnterStepMode(), "hasEventMode=\"false\": the instance is in Step Mode from fmi3ExitInitializationMode on");
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EvaluateDiscreteStates(c: fmi3Instance) -> fmi3Status {
                e::evaluate_discrete_states::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3UpdateDiscreteStates(
                c: fmi3Instance,
                need_update: *mut B,
                terminate: *mut B,
                nominals_changed: *mut B,
                values_changed: *mut B,
                next_defined: *mut B,
                next_time: *mut f64,
            ) -> fmi3Status {
                e::update_discrete_states::<M>(c, need_update, terminate, nominals_changed, values_changed, next_defined, next_time)
            }
            $crate::__fmi3_unsupported!(fmi3GetNumberOfVariableDependencies(vr: fmi3ValueReference, n: *mut usize), "the dependencies are in the model description's ModelStructure");
            $crate::__fmi3_unsupported!(
                fmi3GetVariableDependencies(d: fmi3ValueReference, a: *mut usize, b: *mut fmi3ValueReference, c2: *mut usize, k: *mut fmi3DependencyKind, n: usize),
                "the dependencies are in the model description's ModelStructure"
            );
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetDirectionalDerivative(
                c: fmi3Instance,
                u: Vr,
                nu: usize,
                k: Vr,
                nk: usize,
                s: *const f64,
                ns: usize,
                o: *mut f64,
                no: usize,
            ) -> fmi3Status {
                e::directional_derivative::<M>(c, u, nu, k, nk, s, ns, o, no)
            }
            $crate::__fmi3_unsupported!(
                fmi3GetAdjointDerivative(u: Vr, nu: usize, k: Vr, nk: usize, s: *const f64, ns: usize, o: *mut f64, no: usize),
                "providesAdjointDerivatives=\"false\""
            );
            $crate::__fmi3_unsupported!(fmi3EnterConfigurationMode(), "no structural parameters");
            $crate::__fmi3_unsupported!(fmi3ExitConfigurationMode(), "no structural parameters");
            $crate::__fmi3_unsupported!(fmi3GetIntervalDecimal(vr: Vr, n: usize, i: *mut f64, q: *mut fmi3IntervalQualifier), "no clocks");
            $crate::__fmi3_unsupported!(
                fmi3GetIntervalFraction(vr: Vr, n: usize, c2: *mut u64, r: *mut u64, q: *mut fmi3IntervalQualifier),
                "no clocks"
            );
            $crate::__fmi3_unsupported!(fmi3GetShiftDecimal(vr: Vr, n: usize, s: *mut f64), "no clocks");
            $crate::__fmi3_unsupported!(fmi3GetShiftFraction(vr: Vr, n: usize, c2: *mut u64, r: *mut u64), "no clocks");
            $crate::__fmi3_unsupported!(fmi3SetIntervalDecimal(vr: Vr, n: usize, i: *const f64), "no clocks");
            $crate::__fmi3_unsupported!(fmi3SetIntervalFraction(vr: Vr, n: usize, c2: *const u64, r: *const u64), "no clocks");
            $crate::__fmi3_unsupported!(fmi3SetShiftDecimal(vr: Vr, n: usize, s: *const f64), "no clocks");
            $crate::__fmi3_unsupported!(fmi3SetShiftFraction(vr: Vr, n: usize, c2: *const u64, r: *const u64), "no clocks");
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterContinuousTimeMode(c: fmi3Instance) -> fmi3Status {
                e::me::<M>(c, "fmi3EnterContinuousTimeMode", || $crate::me::enter_continuous_time_mode::<M>(c))
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3CompletedIntegratorStep(c: fmi3Instance, n: B, a: *mut B, b: *mut B) -> fmi3Status {
                e::completed_integrator_step::<M>(c, n, a, b)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetTime(c: fmi3Instance, t: f64) -> fmi3Status {
                e::me::<M>(c, "fmi3SetTime", || $crate::me::set_time::<M>(c, t))
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetContinuousStates(c: fmi3Instance, x: *const f64, n: usize) -> fmi3Status {
                e::me::<M>(c, "fmi3SetContinuousStates", || $crate::me::set_continuous_states::<M>(c, x, n))
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetContinuousStateDerivatives(c: fmi3Instance, x: *mut f64, n: usize) -> fmi3Status {
                e::me::<M>(c, "fmi3GetContinuousStateDerivatives", || {
                    $crate::me::get_reals::<M>(c, "fmi2GetDerivatives", x, n, |i, x| i.get_derivatives(x))
                })
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetEventIndicators(c: fmi3Instance, x: *mut f64, n: usize) -> fmi3Status {
                e::me::<M>(c, "fmi3GetEventIndicators", || $crate::me::get_event_indicators::<M>(c, x, n))
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetContinuousStates(c: fmi3Instance, x: *mut f64, n: usize) -> fmi3Status {
                e::me::<M>(c, "fmi3GetContinuousStates", || {
                    $crate::me::get_reals::<M>(c, "fmi2GetContinuousStates", x, n, |i, x| i.get_continuous_states(x))
                })
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNominalsOfContinuousStates(c: fmi3Instance, x: *mut f64, n: usize) -> fmi3Status {
                e::me::<M>(c, "fmi3GetNominalsOfContinuousStates", || {
                    $crate::me::get_reals::<M>(c, "fmi2GetNominalsOfContinuousStates", x, n, |i, x| i.get_nominals(x))
                })
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfEventIndicators(c: fmi3Instance, n: *mut usize) -> fmi3Status {
                e::get_number_of::<M>(c, "fmi3GetNumberOfEventIndicators", false, n)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfContinuousStates(c: fmi3Instance, n: *mut usize) -> fmi3Status {
                e::get_number_of::<M>(c, "fmi3GetNumberOfContinuousStates", true, n)
            }
            $crate::__fmi3_unsupported!(
                fmi3GetOutputDerivatives(vr: Vr, nvr: usize, o: *const i32, v: *mut f64, n: usize),
                "maxOutputDerivativeOrder=\"0\""
            );
            $crate::__fmi3_unsupported!(fmi3ActivateModelPartition(clock: fmi3ValueReference, t: f64), "no Scheduled Execution");
        }
    };
}
