//! The Model Exchange C API (FMI 2.0, chapter 3): the bodies of the functions
//! [`export_fmi2_me!`](crate::export_fmi2_me) defines, each checking its pointers and
//! forwarding to the instance under [`with`] (no panic crosses the boundary, a refused
//! call is logged and changes nothing). The [export](crate::export) module's safety
//! contract holds for every function here; each says what it reads and writes on top.
//!
//! A model has Model Exchange when it sets [`Model::MODEL_EXCHANGE`]; its FMU then
//! calls both `export_fmi2!` and `export_fmi2_me!`, and `fmi2Instantiate` takes
//! `fmi2ModelExchange` as well as `fmi2CoSimulation`: instances of both kinds live
//! side by side in one process.

use crate::export::with;
use crate::instance::Status;
use crate::sys::*;
use crate::{Error, Model};

/// `{func}: {what} is NULL with {n_name} = {n}`.
#[cold]
fn null(func: &str, what: &str, n_name: &str, n: usize) -> Error {
    Error::Argument(format!("{func}: {what} is NULL with {n_name} = {n}"))
}

/// # Safety
/// `p` is NULL or valid for reading `n` elements for `'a`.
unsafe fn slice<'a, T>(p: *const T, n: usize, func: &str, what: &str, n_name: &str) -> Result<&'a [T], Error> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(null(func, what, n_name, n));
    }
    // SAFETY: non-NULL, so valid for `n` reads by the contract.
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

/// # Safety
/// `p` is NULL or valid for writing `n` elements for `'a`, and nothing else reads or
/// writes them meanwhile.
unsafe fn slice_mut<'a, T>(p: *mut T, n: usize, func: &str, what: &str, n_name: &str) -> Result<&'a mut [T], Error> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(null(func, what, n_name, n));
    }
    // SAFETY: non-NULL, so valid for `n` writes by the contract, and not aliased.
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

fn call_log<M: Model>(inst: &crate::Instance<M>, text: impl FnOnce() -> String) {
    if inst.logger.calls_enabled() {
        inst.logger.call(&text());
    }
}

/// `fmi2SetTime`.
///
/// # Safety
/// The [export](crate::export) contract for `c`.
pub unsafe fn set_time<M: Model>(c: fmi2Component, t: f64) -> fmi2Status {
    // SAFETY: the caller's contract for `c`.
    unsafe {
        with::<M>(c, "fmi2SetTime", |inst| {
            call_log(inst, || format!("{}(time={t})", inst.api().name("fmi2SetTime")));
            inst.set_time(t)
        })
    }
}

/// `fmi2SetContinuousStates`.
///
/// # Safety
/// The [export](crate::export) contract: `x` is NULL or valid for reading `nx` values.
pub unsafe fn set_continuous_states<M: Model>(c: fmi2Component, x: *const f64, nx: usize) -> fmi2Status {
    const F: &str = "fmi2SetContinuousStates";
    // SAFETY: the caller's contract for `c` and `x`.
    unsafe {
        with::<M>(c, F, |inst| {
            let f = inst.api().name(F);
            let xs = slice(x, nx, f, "x", "nx")?;
            call_log(inst, || format!("{f}(x={xs:?})"));
            inst.set_continuous_states(xs)
        })
    }
}

/// Calls with one output array of `n` Reals: `fmi2GetContinuousStates`,
/// `fmi2GetDerivatives`, `fmi2GetNominalsOfContinuousStates`.
///
/// # Safety
/// The [export](crate::export) contract: `out` is NULL or valid for writing `n` values.
pub unsafe fn get_reals<M: Model>(
    c: fmi2Component,
    func: &'static str,
    out: *mut f64,
    n: usize,
    get: fn(&mut crate::Instance<M>, &mut [f64]) -> crate::instance::Outcome,
) -> fmi2Status {
    // SAFETY: the caller's contract for `c` and `out`.
    unsafe {
        with::<M>(c, func, |inst| {
            let f = inst.api().name(func);
            let xs = slice_mut(out, n, f, "the array", "nx")?;
            call_log(inst, || format!("{f}(nx={n})"));
            get(inst, xs)
        })
    }
}

/// `fmi2GetEventIndicators`: there are none (`ni` must be 0).
///
/// # Safety
/// The [export](crate::export) contract for `c` (`z` is not written).
pub unsafe fn get_event_indicators<M: Model>(c: fmi2Component, _z: *mut f64, ni: usize) -> fmi2Status {
    // SAFETY: the caller's contract for `c`.
    unsafe {
        with::<M>(c, "fmi2GetEventIndicators", |inst| {
            call_log(inst, || format!("{}(ni={ni})", inst.api().name("fmi2GetEventIndicators")));
            inst.get_event_indicators(ni)
        })
    }
}

/// `fmi2EnterEventMode`.
///
/// # Safety
/// The [export](crate::export) contract for `c`.
pub unsafe fn enter_event_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    // SAFETY: the caller's contract for `c`.
    unsafe {
        with::<M>(c, "fmi2EnterEventMode", |inst| {
            call_log(inst, || format!("{}()", inst.api().name("fmi2EnterEventMode")));
            inst.enter_event_mode()
        })
    }
}

/// `fmi2EnterContinuousTimeMode`.
///
/// # Safety
/// The [export](crate::export) contract for `c`.
pub unsafe fn enter_continuous_time_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    // SAFETY: the caller's contract for `c`.
    unsafe {
        with::<M>(c, "fmi2EnterContinuousTimeMode", |inst| {
            call_log(inst, || format!("{}()", inst.api().name("fmi2EnterContinuousTimeMode")));
            inst.enter_continuous_time_mode()
        })
    }
}

/// `fmi2NewDiscreteStates`: fills `*info`.
///
/// # Safety
/// The [export](crate::export) contract: `info` is NULL or valid for one write.
pub unsafe fn new_discrete_states<M: Model>(c: fmi2Component, info: *mut fmi2EventInfo) -> fmi2Status {
    const F: &str = "fmi2NewDiscreteStates";
    // SAFETY: the caller's contract for `c`; `info` is written only after its NULL check.
    unsafe {
        with::<M>(c, F, |inst| {
            if info.is_null() {
                return Err(Error::Argument(format!("{F}: fmi2eventInfo is NULL")));
            }
            call_log(inst, || format!("{F}()"));
            let e = inst.new_discrete_states()?;
            let b = |x: bool| x as fmi2Boolean;
            *info = fmi2EventInfo {
                newDiscreteStatesNeeded: b(e.new_discrete_states_needed),
                terminateSimulation: b(e.terminate_simulation),
                nominalsOfContinuousStatesChanged: b(e.nominals_of_continuous_states_changed),
                valuesOfContinuousStatesChanged: b(e.values_of_continuous_states_changed),
                nextEventTimeDefined: b(e.next_event_time.is_some()),
                nextEventTime: e.next_event_time.unwrap_or(0.0),
            };
            Ok(Status::Ok)
        })
    }
}

/// `fmi2CompletedIntegratorStep`: writes `*enter_event_mode` and `*terminate`.
///
/// # Safety
/// The [export](crate::export) contract: both out-pointers NULL or valid for one write.
pub unsafe fn completed_integrator_step<M: Model>(
    c: fmi2Component,
    _no_set_prior: fmi2Boolean,
    enter_event_mode: *mut fmi2Boolean,
    terminate: *mut fmi2Boolean,
) -> fmi2Status {
    const F: &str = "fmi2CompletedIntegratorStep";
    // SAFETY: the caller's contract for `c`; the out-pointers are written only after
    // their NULL checks.
    unsafe {
        with::<M>(c, F, |inst| {
            if enter_event_mode.is_null() || terminate.is_null() {
                return Err(Error::Argument(format!("{F}: enterEventMode or terminateSimulation is NULL")));
            }
            let (event, stop) = inst.completed_integrator_step()?;
            *enter_event_mode = event as fmi2Boolean;
            *terminate = stop as fmi2Boolean;
            Ok(Status::Ok)
        })
    }
}

/// `fmi2GetDirectionalDerivative`: exported by every FMU (a common function); a model
/// without Model Exchange, and a Co-Simulation instance, refuse it as before.
///
/// # Safety
/// The [export](crate::export) contract: `u`, `dv` are NULL or valid for reading `nu`
/// elements (`z`: `nz`), `dz` NULL or valid for writing `nz`.
pub unsafe fn directional_derivative<M: Model>(
    c: fmi2Component,
    z: *const fmi2ValueReference,
    nz: usize,
    u: *const fmi2ValueReference,
    nu: usize,
    dv: *const f64,
    dz: *mut f64,
) -> fmi2Status {
    const F: &str = "fmi2GetDirectionalDerivative";
    if !M::MODEL_EXCHANGE {
        // SAFETY: the caller's contract for `c`.
        return unsafe { crate::export::unsupported::<M>(c, F, "providesDirectionalDerivative=\"false\"") };
    }
    // SAFETY: the caller's contract for `c` and the arrays, read and written only
    // after their NULL checks, within their lengths.
    unsafe {
        with::<M>(c, F, |inst| {
            if !inst.is_model_exchange() {
                inst.check_state(crate::instance::allowed::DERIVATIVES, F)?;
                return Err(Error::Unsupported(format!(
                    "{}: not supported by {}: providesDirectionalDerivative=\"false\"",
                    inst.api().name(F),
                    M::info().model_identifier
                )));
            }
            let f = inst.api().name(F);
            let unknowns = slice(z, nz, f, "vUnknown_ref", "nUnknown")?;
            let knowns = slice(u, nu, f, "vKnown_ref", "nKnown")?;
            let dvs = slice(dv, nu, f, "dvKnown", "nKnown")?;
            let dzs = slice_mut(dz, nz, f, "dvUnknown", "nUnknown")?;
            call_log(inst, || format!("{f}(vUnknown_ref={unknowns:?}, vKnown_ref={knowns:?}, dvKnown={dvs:?})"));
            inst.directional_derivative(unknowns, knowns, dvs, dzs)
        })
    }
}

/// Exports the FMI 2.0 Model Exchange functions for model type `$m` (beside
/// [`export_fmi2!`](crate::export_fmi2), which has the common ones).
#[macro_export]
macro_rules! export_fmi2_me {
    ($m:ty) => {
        mod __fmi2_me_exports {
            use super::*;
            use $crate::me as e;
            use $crate::sys::*;
            type M = $m;

            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetTime(c: fmi2Component, t: fmi2Real) -> fmi2Status {
                e::set_time::<M>(c, t)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetContinuousStates(
                c: fmi2Component,
                x: *const fmi2Real,
                nx: usize,
            ) -> fmi2Status {
                e::set_continuous_states::<M>(c, x, nx)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetContinuousStates(
                c: fmi2Component,
                x: *mut fmi2Real,
                nx: usize,
            ) -> fmi2Status {
                e::get_reals::<M>(c, "fmi2GetContinuousStates", x, nx, |i, x| i.get_continuous_states(x))
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetDerivatives(c: fmi2Component, dx: *mut fmi2Real, nx: usize) -> fmi2Status {
                e::get_reals::<M>(c, "fmi2GetDerivatives", dx, nx, |i, x| i.get_derivatives(x))
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetNominalsOfContinuousStates(
                c: fmi2Component,
                x: *mut fmi2Real,
                nx: usize,
            ) -> fmi2Status {
                e::get_reals::<M>(c, "fmi2GetNominalsOfContinuousStates", x, nx, |i, x| i.get_nominals(x))
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetEventIndicators(
                c: fmi2Component,
                z: *mut fmi2Real,
                ni: usize,
            ) -> fmi2Status {
                e::get_event_indicators::<M>(c, z, ni)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterEventMode(c: fmi2Component) -> fmi2Status {
                e::enter_event_mode::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2NewDiscreteStates(c: fmi2Component, info: *mut fmi2EventInfo) -> fmi2Status {
                e::new_discrete_states::<M>(c, info)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterContinuousTimeMode(c: fmi2Component) -> fmi2Status {
                e::enter_continuous_time_mode::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2CompletedIntegratorStep(
                c: fmi2Component,
                no_set_prior: fmi2Boolean,
                enter_event_mode: *mut fmi2Boolean,
                terminate: *mut fmi2Boolean,
            ) -> fmi2Status {
                e::completed_integrator_step::<M>(c, no_set_prior, enter_event_mode, terminate)
            }
        }
    };
}
