//! The exported C API. [`export_fmi2!`](crate::export_fmi2) defines every common and
//! Co-Simulation function of the FMI 2.0 headers with `#[no_mangle]`, each forwarding
//! to a generic function here, which checks the pointer, catches panics and turns
//! errors into a logged `fmi2Error`.
//!
//! # Safety
//!
//! The `unsafe fn`s here are the bodies of the C functions, so their contract is the
//! FMI 2.0 standard's contract for the caller (section 2.1, and each function's
//! section), which every one of them assumes:
//!
//! - **the component** `c` is NULL or a value returned by [`instantiate`] of this FMU
//!   (the same model `M`) and not yet passed to [`free_instance`]. NULL, and a pointer
//!   whose first 8 bytes are not the instance magic number, are refused with
//!   `fmi2Error`; any other pointer is undefined behaviour (the check reads it). Calls
//!   on one instance are made one at a time (section 2.1.5); a call entered while
//!   another is inside the same instance (from a logger callback, or a racing thread)
//!   is refused, see [`with`].
//! - **arrays**: a pointer paired with a count `n` (`vr`, `value`) is NULL or valid for
//!   `n` elements, read or written as the function says; NULL with `n > 0` is refused.
//! - **strings** (`fmi2String`) are NULL or point to a NUL-terminated string.
//! - **FMU states** are NULL or values this instance's `fmi2GetFMUstate` /
//!   `fmi2DeSerializeFMUstate` returned; any other value is refused by address,
//!   never dereferenced.
//! - **out-pointers** (`*mut fmi2FMUstate`, `size`, `value` of the status getters) are
//!   NULL (refused) or valid for one write.
//!
//! Each function's `# Safety` section names what it takes on top of these.

use crate::instance::{Instance, Outcome, Status};
use crate::sys::*;
use crate::{Error, Logger, Model, Value};
use model_description::VarType;
use std::cell::UnsafeCell;
use std::ffi::CStr;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};

const INSTANCE_MAGIC: u64 = 0x4246_4d55_494e_5354; // "BFMUINST"

/// What an `fmi2Component` points to: the [`Instance`], behind the two fields every
/// call checks before touching it.
///
/// The instance is in an `UnsafeCell` so that a call can hold `&Component` (for
/// `magic` and `busy`) for its whole length while it hands the function body the only
/// `&mut Instance`: the two never overlap, so a re-entrant call that reads `magic`
/// and `busy` does not invalidate the `&mut` of the call it interrupts, and the
/// `&mut` does not invalidate the `&AtomicBool` of its own call (Stacked Borrows).
#[repr(C)]
pub struct Component<M: Model> {
    /// First, at offset 0: the check of a foreign pointer reads 8 bytes only.
    magic: u64,
    /// Set while a call is inside the instance.
    busy: AtomicBool,
    inner: UnsafeCell<Instance<M>>,
}

impl<M: Model> Component<M> {
    pub fn new(inner: Instance<M>) -> Self {
        Component { magic: INSTANCE_MAGIC, busy: AtomicBool::new(false), inner: UnsafeCell::new(inner) }
    }

    /// A heap component as the C API hands it out (what [`instantiate`] returns).
    pub fn into_raw(inner: Instance<M>) -> fmi2Component {
        Box::into_raw(Box::new(Self::new(inner))) as fmi2Component
    }
}

impl<M: Model> Drop for Component<M> {
    fn drop(&mut self) {
        // A stale handle passed again is then refused by the magic check while the
        // allocator has not reused the memory (a courtesy: the call is still UB).
        self.magic = 0;
    }
}

fn status(s: Status) -> fmi2Status {
    match s {
        Status::Ok => fmi2Status_fmi2OK,
        Status::Warning => fmi2Status_fmi2Warning,
        Status::Discard => fmi2Status_fmi2Discard,
        Status::Error => fmi2Status_fmi2Error,
        Status::Fatal => fmi2Status_fmi2Fatal,
    }
}

fn panic_text(p: &Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".into()
    }
}

/// Runs `f` on the instance behind `c`: checks the pointer, refuses re-entrant calls,
/// catches panics, logs errors.
///
/// The busy flag catches a call made while another call on the same instance is
/// still inside it: re-entry from a logger callback, or a second thread (which FMI
/// 2.0 forbids for one instance, section 2.1.5). It is a relaxed load and store, not
/// a locked exchange: the exchange cost ~20 cycles per call, a quarter of a fast
/// model's whole step, for a race the standard already rules out; two threads
/// entering in the same few nanoseconds would both pass it.
///
/// `f` gets the only `&mut Instance` there is while it runs: the component itself is
/// only ever borrowed shared (`magic`, `busy`), the instance through its `UnsafeCell`
/// once the busy flag is taken.
///
/// # Safety
/// `c` must be NULL or a live component of model `M` (see the [module](self)
/// contract); the busy flag stands for the one-call-at-a-time rule only as far as
/// described above.
#[inline(always)]
pub unsafe fn with<M: Model>(c: fmi2Component, func: &str, f: impl FnOnce(&mut Instance<M>) -> Outcome) -> fmi2Status {
    if c.is_null() {
        return fmi2Status_fmi2Error;
    }
    let p = c as *const Component<M>;
    // SAFETY: `c` is non-NULL and by the contract points to at least the 8 bytes of a
    // component's magic (read through the raw pointer, before any reference exists).
    if unsafe { std::ptr::addr_of!((*p).magic).read() } != INSTANCE_MAGIC {
        return fmi2Status_fmi2Error;
    }
    // SAFETY: the magic says `p` is a live `Component<M>`; all its fields a shared
    // reference covers are either never written while it is live (`magic`) or
    // interior-mutable (`busy`, `inner`).
    let comp = unsafe { &*p };
    let busy = &comp.busy;
    if busy.load(Ordering::Relaxed) {
        // Another call is inside this instance: touching it would race.
        return fmi2Status_fmi2Error;
    }
    busy.store(true, Ordering::Relaxed);
    // SAFETY: this call holds the busy flag, so no other `&mut`/`&` to the instance
    // exists until it releases it: a re-entrant call stops at the check above.
    let inst = unsafe { &mut *comp.inner.get() };
    // The outcome becomes an fmi2Status inside the unwind guard: what crosses it is an
    // integer (or the panic), not the `Outcome` written to memory in pieces and read
    // back whole, which stalled every call on a failed store forwarding.
    let r = catch_unwind(AssertUnwindSafe(|| match f(&mut *inst) {
        Ok(Status::Ok) => fmi2Status_fmi2OK,
        Ok(s) => status(s),
        Err(e) => failed(inst, &e),
    }));
    let s = match r {
        Ok(s) => s,
        Err(panic) => panicked(inst, func, panic),
    };
    busy.store(false, Ordering::Relaxed);
    s
}

#[cold]
#[inline(never)]
fn failed<M: Model>(inst: &Instance<M>, e: &Error) -> fmi2Status {
    inst.logger.error(&e.to_string());
    fmi2Status_fmi2Error
}

#[cold]
#[inline(never)]
fn panicked<M: Model>(inst: &mut Instance<M>, func: &str, panic: Box<dyn std::any::Any + Send>) -> fmi2Status {
    inst.mark_fatal();
    let func = inst.api().name(func);
    inst.logger.fatal(&format!("{func}: internal error ({}); the instance is unusable, free it", panic_text(&panic)));
    fmi2Status_fmi2Fatal
}

/// # Safety
/// `s` is NULL or a NUL-terminated string that outlives `'a`.
unsafe fn opt_str<'a>(s: fmi2String) -> Option<&'a str> {
    if s.is_null() {
        None
    } else {
        // SAFETY: non-NULL, so NUL-terminated and live by the contract.
        unsafe { CStr::from_ptr(s) }.to_str().ok()
    }
}

/// `fmi2Instantiate`: a new component, or NULL (logged when there is a logger).
///
/// # Safety
/// `instance_name`, `guid` and `resource_location` are NULL or NUL-terminated strings;
/// `functions` is NULL or points to a `fmi2CallbackFunctions` whose `logger` (if not
/// NULL) may be called with `componentEnvironment` for the life of the instance.
pub unsafe fn instantiate<M: Model>(
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    let r = catch_unwind(|| {
        if functions.is_null() {
            return std::ptr::null_mut();
        }
        // SAFETY: non-NULL, so a valid `fmi2CallbackFunctions` by the contract.
        let f = unsafe { &*functions };
        if f.logger.is_none() {
            // FMI 2.0 requires a logger; without one no error could ever be reported.
            return std::ptr::null_mut();
        }
        let info = M::info();
        // SAFETY: `instance_name` is NULL or NUL-terminated by the contract, and lives
        // for this call (the name is copied into the logger).
        let name = unsafe { opt_str(instance_name) }.unwrap_or("");
        let logger =
            Logger::new(f.logger, f.componentEnvironment, if name.is_empty() { "?" } else { name }, logging_on != 0);
        if instance_name.is_null() || name.is_empty() {
            logger.error("fmi2Instantiate: instanceName must be a non-empty string");
            return std::ptr::null_mut();
        }
        let me = M::MODEL_EXCHANGE && fmu_type == fmi2Type_fmi2ModelExchange;
        if fmu_type != fmi2Type_fmi2CoSimulation && !me {
            logger.error(&format!(
                "fmi2Instantiate: {} is a Co-Simulation FMU; fmuType {fmu_type} (Model Exchange) is not supported",
                info.model_identifier
            ));
            return std::ptr::null_mut();
        }
        // SAFETY: `guid` is NULL or NUL-terminated by the contract (read in this call only).
        match unsafe { opt_str(guid) } {
            Some(g) if g == info.guid => {}
            g => {
                logger.error(&format!(
                    "fmi2Instantiate: GUID mismatch: this binary implements {} {}, the model description in use says {}",
                    info.model_identifier,
                    info.guid,
                    g.unwrap_or("(none)")
                ));
                return std::ptr::null_mut();
            }
        }
        if logger.calls_enabled() {
            logger.call(&format!("fmi2Instantiate(instanceName=\"{name}\")"));
        }
        // A missing or unreadable location is not an error here: only a model that
        // needs its resources can say what it misses (at initialisation).
        // SAFETY: `resource_location` is NULL or NUL-terminated by the contract (turned
        // into an owned path in this call).
        let resources = unsafe { opt_str(resource_location) }
            .filter(|s| !s.is_empty())
            .and_then(|s| crate::resources::path_of(s).ok());
        Component::into_raw(if me {
            Instance::<M>::model_exchange(logger, resources)
        } else {
            Instance::<M>::with_resources(logger, resources)
        })
    });
    r.unwrap_or(std::ptr::null_mut())
}

/// `fmi2FreeInstance`: frees the component and the FMU states it still owns. A call
/// made from inside another call on the same instance (a logger callback) does nothing.
///
/// # Safety
/// The [module](self) contract for `c`; once this returns (unless it was refused as
/// re-entrant) `c` must not be used again.
pub unsafe fn free_instance<M: Model>(c: fmi2Component) {
    if c.is_null() {
        return;
    }
    let p = c as *mut Component<M>;
    // SAFETY: as in `with`: non-NULL, at least the magic's 8 bytes, read raw.
    if unsafe { std::ptr::addr_of!((*p).magic).read() } != INSTANCE_MAGIC {
        return;
    }
    {
        // SAFETY: as in `with`; this borrow ends before the box is rebuilt below.
        let busy = unsafe { &(*p).busy };
        if busy.load(Ordering::Relaxed) {
            return;
        }
        busy.store(true, Ordering::Relaxed);
    }
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: `p` came from `Box::into_raw` in `instantiate`, is live (magic), and
        // no call is inside it (busy was clear): this is the only owner from here on.
        let mut comp = unsafe { Box::from_raw(p) };
        let inst = comp.inner.get_mut();
        if inst.logger.calls_enabled() {
            inst.logger.call("fmi2FreeInstance()");
        }
        drop(comp);
    }));
}

pub(crate) fn call_log<M: Model>(inst: &Instance<M>, text: impl FnOnce() -> String) {
    if inst.logger.calls_enabled() {
        inst.logger.call(&text());
    }
}

/// `fmi2SetDebugLogging`.
///
/// # Safety
/// The [module](self) contract: `cats` is valid for `n` strings (each NULL or
/// NUL-terminated) when `n > 0`.
pub unsafe fn set_debug_logging<M: Model>(
    c: fmi2Component,
    on: fmi2Boolean,
    n: usize,
    cats: *const fmi2String,
) -> fmi2Status {
    // SAFETY: the caller's contract for `c`.
    unsafe {
        with::<M>(c, "fmi2SetDebugLogging", |inst| {
            let func = inst.api().name("fmi2SetDebugLogging");
            if inst.state() == crate::FmiState::Fatal {
                return Err(Error::Fatal { func });
            }
            if n > 0 && cats.is_null() {
                return Err(Error::Argument(format!("{func}: nCategories > 0 but categories is NULL")));
            }
            let mut chosen = Vec::new();
            for k in 0..n {
                // SAFETY: `cats` is non-NULL here and valid for `n` entries, each NULL or
                // NUL-terminated.
                let name = opt_str(*cats.add(k)).unwrap_or("");
                match crate::logger::Category::from_name(name) {
                    Some(cat) => chosen.push(cat),
                    None => {
                        return Err(Error::Argument(format!(
                            "{func}: unknown log category \"{name}\" (categories: {})",
                            M::info().log_categories.join(", ")
                        )))
                    }
                }
            }
            if n == 0 {
                inst.logger.set_all(on != 0);
            } else {
                for cat in chosen {
                    inst.logger.set(cat, on != 0);
                }
            }
            call_log(inst, || format!("{func}(loggingOn={on}, nCategories={n})"));
            Ok(Status::Ok)
        })
    }
}

/// `fmi2SetupExperiment`.
///
/// # Safety
/// The [module](self) contract for `c`.
pub unsafe fn setup_experiment<M: Model>(
    c: fmi2Component,
    tol_defined: fmi2Boolean,
    tol: f64,
    start: f64,
    stop_defined: fmi2Boolean,
    stop: f64,
) -> fmi2Status {
    // SAFETY: the caller's contract for `c`.
    unsafe {
        with::<M>(c, "fmi2SetupExperiment", |inst| {
            call_log(inst, || {
                format!("fmi2SetupExperiment(toleranceDefined={tol_defined}, tolerance={tol}, startTime={start}, stopTimeDefined={stop_defined}, stopTime={stop})")
            });
            inst.setup_experiment((tol_defined != 0).then_some(tol), start, (stop_defined != 0).then_some(stop))
        })
    }
}

macro_rules! simple {
    ($name:ident, $cname:literal, $method:ident) => {
        #[doc = concat!("`", $cname, "`.")]
        ///
        /// # Safety
        /// The [module](self) contract for `c`.
        pub unsafe fn $name<M: Model>(c: fmi2Component) -> fmi2Status {
            // SAFETY: the caller's contract for `c`.
            unsafe {
                with::<M>(c, $cname, |inst| {
                    call_log(inst, || format!("{}()", inst.api().name($cname)));
                    inst.$method()
                })
            }
        }
    };
}
simple!(enter_initialization_mode, "fmi2EnterInitializationMode", enter_initialization_mode);
simple!(exit_initialization_mode, "fmi2ExitInitializationMode", exit_initialization_mode);
simple!(terminate, "fmi2Terminate", terminate);
simple!(reset, "fmi2Reset", reset);

/// # Safety
/// `vr` is NULL or valid for reading `n` value references for `'a`.
#[inline(always)]
pub(crate) unsafe fn vr_slice<'a>(vr: *const fmi2ValueReference, n: usize, func: &str) -> Result<&'a [u32], Error> {
    if n == 0 {
        return Ok(&[]);
    }
    if vr.is_null() {
        return Err(null_values(func, "vr", n));
    }
    // SAFETY: non-NULL, so valid for `n` elements by the contract.
    Ok(unsafe { std::slice::from_raw_parts(vr, n) })
}

/// `{func}: {what} is NULL with nvr = {n}`.
#[cold]
pub(crate) fn null_values(func: &str, what: &str, n: usize) -> Error {
    Error::Argument(format!("{func}: {what} is NULL with nvr = {n}"))
}

/// What every getter does before it reads: the value references and the output array
/// checked (NULL only with n = 0), the call logged; then `read` takes the instance and
/// the value references.
///
/// # Safety
/// The [module](self) contract: `vr` is valid for reading and `out` for writing `n`
/// elements (or NULL).
#[inline(always)]
unsafe fn reading<M: Model, T>(
    c: fmi2Component,
    func: &'static str,
    vr: *const fmi2ValueReference,
    n: usize,
    out: *mut T,
    read: impl FnOnce(&mut Instance<M>, &[u32]) -> Outcome,
) -> fmi2Status {
    // SAFETY: the caller's contract for `c`.
    unsafe {
        with::<M>(c, func, |inst| {
            // SAFETY: `vr` is NULL or valid for `n` elements.
            let vrs = vr_slice(vr, n, func)?;
            if n > 0 && out.is_null() {
                return Err(null_values(func, "value", n));
            }
            call_log(inst, || format!("{func}(vr={vrs:?})"));
            read(inst, vrs)
        })
    }
}

/// `fmi2GetReal`, `fmi2GetInteger`, `fmi2GetBoolean`: values of type `ty`, each
/// converted by `conv`.
///
/// # Safety
/// The [module](self) contract: `vr` is valid for reading and `out` for writing `n`
/// elements (or NULL).
#[inline(always)]
pub unsafe fn get<M: Model, T: Copy>(
    c: fmi2Component,
    func: &'static str,
    ty: VarType,
    vr: *const fmi2ValueReference,
    n: usize,
    out: *mut T,
    conv: fn(&Value) -> T,
) -> fmi2Status {
    // SAFETY: the caller's contract; `out` is non-NULL when written (`reading` checked
    // it) and valid for `n` writes; `k < n`.
    unsafe {
        reading::<M, T>(c, func, vr, n, out, move |inst, vrs| {
            inst.get(func, ty, vrs, &mut |k, v| *out.add(k) = conv(v))
        })
    }
}

/// `fmi2GetReal`: [`get`] for Reals by [`Instance::get_reals`].
///
/// # Safety
/// The [module](self) contract: `vr` is valid for reading and `out` for writing `n`
/// elements (or NULL).
#[inline(always)]
pub unsafe fn get_real<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    out: *mut f64,
) -> fmi2Status {
    const F: &str = "fmi2GetReal";
    // SAFETY: as in `get`.
    unsafe { reading::<M, f64>(c, F, vr, n, out, move |inst, vrs| inst.get_reals(F, vrs, &mut |k, x| *out.add(k) = x)) }
}

/// `fmi2SetInteger`, `fmi2SetBoolean`, `fmi2SetString`: values of type `ty`, each
/// converted by `conv` (all before any is applied).
///
/// # Safety
/// The [module](self) contract: `vr` and `input` are valid for reading `n` elements
/// (or NULL), and `conv` is safe to call on each of those elements.
pub unsafe fn set<M: Model, T: Copy>(
    c: fmi2Component,
    func: &'static str,
    ty: VarType,
    vr: *const fmi2ValueReference,
    n: usize,
    input: *const T,
    conv: fn(T) -> Result<Value, &'static str>,
) -> fmi2Status {
    // SAFETY: the caller's contract for `c`; `vr` and `input` are NULL or valid for
    // `n` reads, and are read only after the NULL checks, at indices `< n`.
    unsafe {
        with::<M>(c, func, |inst| {
            let vrs = vr_slice(vr, n, func)?;
            if n > 0 && input.is_null() {
                return Err(null_values(func, "value", n));
            }
            if n == 1 {
                // The commonest call: one value.
                let one = [conv(*input).map_err(|e| Error::Argument(format!("{func}: {e}")))?];
                call_log(inst, || format!("{func}(vr={vrs:?}, value={one:?})"));
                return inst.set(func, ty, vrs, &one);
            }
            // Up to 8 values on the stack: no allocation.
            let mut small: [Value; 8] = std::array::from_fn(|_| Value::Real(0.0));
            let mut large = Vec::new();
            let values: &mut [Value] = if n <= small.len() {
                &mut small[..n]
            } else {
                large.resize(n, Value::Real(0.0));
                &mut large
            };
            for (k, slot) in values.iter_mut().enumerate() {
                *slot = conv(*input.add(k)).map_err(|e| Error::Argument(format!("{func}: {e}")))?;
            }
            call_log(inst, || format!("{func}(vr={vrs:?}, value={values:?})"));
            inst.set(func, ty, vrs, values)
        })
    }
}

/// `fmi2SetReal`: as [`set`], on the values in place (no conversion to `Value`).
///
/// # Safety
/// The [module](self) contract: `vr` and `input` are valid for reading `n` elements
/// (or NULL).
#[inline(always)]
pub unsafe fn set_real<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    input: *const f64,
) -> fmi2Status {
    const F: &str = "fmi2SetReal";
    // SAFETY: the caller's contract for `c`; `vr` and `input` are NULL or valid for
    // `n` reads, and are read only after the NULL checks.
    unsafe {
        with::<M>(c, F, |inst| {
            let vrs = vr_slice(vr, n, F)?;
            if n > 0 && input.is_null() {
                return Err(null_values(F, "value", n));
            }
            let xs: &[f64] = if n == 0 { &[] } else { std::slice::from_raw_parts(input, n) };
            call_log(inst, || format!("{F}(vr={vrs:?}, value={xs:?})"));
            inst.set_reals(F, vrs, xs)
        })
    }
}

pub fn real_of(v: &Value) -> f64 {
    if let Value::Real(x) = v {
        *x
    } else {
        f64::NAN
    }
}
pub fn int_of(v: &Value) -> i32 {
    if let Value::Integer(x) = v {
        *x
    } else {
        0
    }
}
pub fn bool_of(v: &Value) -> fmi2Boolean {
    matches!(v, Value::Boolean(true)) as fmi2Boolean
}
pub fn int_in(x: i32) -> Result<Value, &'static str> {
    Ok(Value::Integer(x))
}
pub fn bool_in(x: fmi2Boolean) -> Result<Value, &'static str> {
    Ok(Value::Boolean(x != 0))
}
/// # Safety
/// `x` is NULL or points to a NUL-terminated string (the `fmi2SetString` contract).
pub unsafe fn string_in(x: fmi2String) -> Result<Value, &'static str> {
    if x.is_null() {
        return Err("a String value is NULL");
    }
    // SAFETY: non-NULL, so NUL-terminated by the contract.
    unsafe { CStr::from_ptr(x) }
        .to_str()
        .map(|s| Value::String(s.to_owned()))
        .map_err(|_| "a String value is not UTF-8")
}

/// `fmi2GetString`: the strings stay valid until the next call on the instance.
///
/// # Safety
/// The [module](self) contract: `vr` is valid for reading and `out` for writing `n`
/// elements (or NULL).
pub unsafe fn get_string<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    out: *mut fmi2String,
) -> fmi2Status {
    const F: &str = "fmi2GetString";
    // SAFETY: the caller's contract for `c`; `vr` and `out` are NULL or valid for `n`
    // elements, used only after the NULL checks, at indices `< n` (one string per vr).
    unsafe {
        with::<M>(c, F, |inst| {
            let vrs = vr_slice(vr, n, F)?;
            if n > 0 && out.is_null() {
                return Err(null_values(F, "value", n));
            }
            let (r, texts) = inst.get_strings(F, vrs)?;
            for (k, s) in texts.iter().enumerate() {
                *out.add(k) = s.as_ptr();
            }
            Ok(r)
        })
    }
}

/// `fmi2DoStep`.
///
/// # Safety
/// The [module](self) contract for `c`.
#[inline(always)]
pub unsafe fn do_step<M: Model>(c: fmi2Component, t: f64, h: f64, _no_prior: fmi2Boolean) -> fmi2Status {
    // SAFETY: the caller's contract for `c`.
    unsafe {
        with::<M>(c, "fmi2DoStep", |inst| {
            call_log(inst, || format!("fmi2DoStep(currentCommunicationPoint={t}, communicationStepSize={h})"));
            inst.do_step(t, h)
        })
    }
}

/// `fmi2CancelStep`: always refused (steps are synchronous).
///
/// # Safety
/// The [module](self) contract for `c`.
pub unsafe fn cancel_step<M: Model>(c: fmi2Component) -> fmi2Status {
    // SAFETY: the caller's contract for `c`.
    unsafe {
        with::<M>(c, "fmi2CancelStep", |inst| {
            Err(Error::Unsupported(format!(
                "fmi2CancelStep is only allowed while an asynchronous step is in progress; this FMU computes fmi2DoStep synchronously (state {})",
                inst.state()
            )))
        })
    }
}

/// `fmi2GetStatus`: no status kind is available (never `fmi2Pending`).
///
/// # Safety
/// The [module](self) contract: `value` is NULL or valid for one write (it is not written).
pub unsafe fn get_status<M: Model>(c: fmi2Component, kind: fmi2StatusKind, value: *mut fmi2Status) -> fmi2Status {
    // SAFETY: the caller's contract for `c` and for the pointers, which are
    // dereferenced only after their NULL checks.
    unsafe {
        with::<M>(c, "fmi2GetStatus", |inst| {
            inst_status_state(inst, "fmi2GetStatus")?;
            if value.is_null() {
                return Err(Error::Argument("fmi2GetStatus: value is NULL".into()));
            }
            inst.logger.warning(&format!(
                "fmi2GetStatus: status kind {kind} is not available: fmi2DoStep never returns fmi2Pending"
            ));
            Ok(Status::Discard)
        })
    }
}

fn inst_status_state<M: Model>(inst: &Instance<M>, func: &'static str) -> Result<(), Error> {
    inst.check_state(crate::instance::allowed::STATUS, func)
}

/// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime`.
///
/// # Safety
/// The [module](self) contract: `value` is NULL or valid for one write.
pub unsafe fn get_real_status<M: Model>(c: fmi2Component, kind: fmi2StatusKind, value: *mut f64) -> fmi2Status {
    // SAFETY: the caller's contract for `c` and for the pointers, which are
    // dereferenced only after their NULL checks.
    unsafe {
        with::<M>(c, "fmi2GetRealStatus", |inst| {
            inst_status_state(inst, "fmi2GetRealStatus")?;
            if value.is_null() {
                return Err(Error::Argument("fmi2GetRealStatus: value is NULL".into()));
            }
            if kind == fmi2StatusKind_fmi2LastSuccessfulTime {
                *value = inst.time();
                Ok(Status::Ok)
            } else {
                inst.logger.warning(&format!("fmi2GetRealStatus: status kind {kind} has no Real value"));
                Ok(Status::Discard)
            }
        })
    }
}

/// `fmi2GetIntegerStatus`: no Integer status exists.
///
/// # Safety
/// The [module](self) contract: `value` is NULL or valid for one write (it is not written).
pub unsafe fn get_integer_status<M: Model>(c: fmi2Component, kind: fmi2StatusKind, value: *mut i32) -> fmi2Status {
    // SAFETY: the caller's contract for `c` and for the pointers, which are
    // dereferenced only after their NULL checks.
    unsafe {
        with::<M>(c, "fmi2GetIntegerStatus", |inst| {
            inst_status_state(inst, "fmi2GetIntegerStatus")?;
            if value.is_null() {
                return Err(Error::Argument("fmi2GetIntegerStatus: value is NULL".into()));
            }
            inst.logger.warning(&format!("fmi2GetIntegerStatus: status kind {kind} has no Integer value"));
            Ok(Status::Discard)
        })
    }
}

/// `fmi2GetBooleanStatus`: `fmi2Terminated` (always false).
///
/// # Safety
/// The [module](self) contract: `value` is NULL or valid for one write.
pub unsafe fn get_boolean_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: the caller's contract for `c` and for the pointers, which are
    // dereferenced only after their NULL checks.
    unsafe {
        with::<M>(c, "fmi2GetBooleanStatus", |inst| {
            inst_status_state(inst, "fmi2GetBooleanStatus")?;
            if value.is_null() {
                return Err(Error::Argument("fmi2GetBooleanStatus: value is NULL".into()));
            }
            if kind == fmi2StatusKind_fmi2Terminated {
                // The model never asks to end the simulation.
                *value = fmi2False as fmi2Boolean;
                Ok(Status::Ok)
            } else {
                inst.logger.warning(&format!("fmi2GetBooleanStatus: status kind {kind} has no Boolean value"));
                Ok(Status::Discard)
            }
        })
    }
}

/// `fmi2GetStringStatus`: no status kind is available (never `fmi2Pending`).
///
/// # Safety
/// The [module](self) contract: `value` is NULL or valid for one write (it is not written).
pub unsafe fn get_string_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: the caller's contract for `c` and for the pointers, which are
    // dereferenced only after their NULL checks.
    unsafe {
        with::<M>(c, "fmi2GetStringStatus", |inst| {
            inst_status_state(inst, "fmi2GetStringStatus")?;
            if value.is_null() {
                return Err(Error::Argument("fmi2GetStringStatus: value is NULL".into()));
            }
            inst.logger.warning(&format!(
                "fmi2GetStringStatus: status kind {kind} is not available: fmi2DoStep never returns fmi2Pending"
            ));
            Ok(Status::Discard)
        })
    }
}

/// `fmi2GetFMUstate`: a new state if `*state` is NULL, else an update of that one.
///
/// # Safety
/// The [module](self) contract: `state` is NULL or valid for reading and writing one `fmi2FMUstate`.
pub unsafe fn get_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    // SAFETY: the caller's contract for `c` and for the pointers, which are
    // dereferenced only after their NULL checks.
    unsafe {
        with::<M>(c, "fmi2GetFMUstate", |inst| {
            if state.is_null() {
                return Err(Error::Argument(format!("{}: FMUstate is NULL", inst.api().name("fmi2GetFMUstate"))));
            }
            call_log(inst, || format!("{}()", inst.api().name("fmi2GetFMUstate")));
            *state = inst.get_fmu_state(*state)?;
            Ok(Status::Ok)
        })
    }
}

/// `fmi2SetFMUstate`.
///
/// # Safety
/// The [module](self) contract for `c` (`state` is only compared with the states this instance owns).
pub unsafe fn set_fmu_state<M: Model>(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    // SAFETY: the caller's contract for `c` and for the pointers, which are
    // dereferenced only after their NULL checks.
    unsafe {
        with::<M>(c, "fmi2SetFMUstate", |inst| {
            call_log(inst, || format!("{}()", inst.api().name("fmi2SetFMUstate")));
            inst.set_fmu_state(state)
        })
    }
}

/// `fmi2FreeFMUstate`: frees `*state` and sets it to NULL.
///
/// # Safety
/// The [module](self) contract: `state` is NULL or valid for reading and writing one `fmi2FMUstate`.
pub unsafe fn free_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    // SAFETY: the caller's contract for `c` and for the pointers, which are
    // dereferenced only after their NULL checks.
    unsafe {
        with::<M>(c, "fmi2FreeFMUstate", |inst| {
            if state.is_null() {
                return Err(Error::Argument(format!("{}: FMUstate is NULL", inst.api().name("fmi2FreeFMUstate"))));
            }
            call_log(inst, || format!("{}()", inst.api().name("fmi2FreeFMUstate")));
            let r = inst.free_fmu_state(*state)?;
            *state = std::ptr::null_mut();
            Ok(r)
        })
    }
}

/// `fmi2SerializedFMUstateSize`.
///
/// # Safety
/// The [module](self) contract: `size` is NULL or valid for one write.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    const F2: &str = "fmi2SerializedFMUstateSize";
    // SAFETY: the caller's contract for `c` and for the pointers, which are
    // dereferenced only after their NULL checks.
    unsafe {
        with::<M>(c, F2, |inst| {
            let f = inst.api().name(F2);
            if size.is_null() {
                return Err(Error::Argument(format!("{f}: size is NULL")));
            }
            *size = inst.serialize_fmu_state(state, f)?.len();
            Ok(Status::Ok)
        })
    }
}

/// `fmi2SerializeFMUstate`: writes the bytes of [`serialized_fmu_state_size`].
///
/// # Safety
/// The [module](self) contract: `buf` is NULL or valid for writing `size` bytes.
pub unsafe fn serialize_fmu_state<M: Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    buf: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    const F2: &str = "fmi2SerializeFMUstate";
    // SAFETY: the caller's contract for `c` and for the pointers, which are
    // dereferenced only after their NULL checks.
    unsafe {
        with::<M>(c, F2, |inst| {
            let f = inst.api().name(F2);
            let bytes = inst.serialize_fmu_state(state, f)?;
            if buf.is_null() {
                return Err(Error::Argument(format!("{f}: serializedState is NULL")));
            }
            if size < bytes.len() {
                return Err(Error::Argument(format!(
                    "{f}: the buffer has {size} bytes, the state needs {} (ask {})",
                    bytes.len(),
                    inst.api().name("fmi2SerializedFMUstateSize")
                )));
            }
            std::ptr::copy_nonoverlapping(bytes.as_ptr(), buf as *mut u8, bytes.len());
            Ok(Status::Ok)
        })
    }
}

/// `fmi2DeSerializeFMUstate`: the bytes are checked in full before a state is made.
///
/// # Safety
/// The [module](self) contract: `buf` is NULL or valid for reading `size` bytes, and `state` is NULL or valid for reading and writing one `fmi2FMUstate`.
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: fmi2Component,
    buf: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    const F2: &str = "fmi2DeSerializeFMUstate";
    // SAFETY: the caller's contract for `c` and for the pointers, which are
    // dereferenced only after their NULL checks.
    unsafe {
        with::<M>(c, F2, |inst| {
            let f = inst.api().name(F2);
            if state.is_null() {
                return Err(Error::Argument(format!("{f}: FMUstate is NULL")));
            }
            if buf.is_null() && size > 0 {
                return Err(Error::Argument(format!("{f}: serializedState is NULL")));
            }
            let data: &[u8] = if size == 0 { &[] } else { std::slice::from_raw_parts(buf as *const u8, size) };
            call_log(inst, || format!("{f}(size={size})"));
            *state = inst.deserialize_fmu_state(data, *state)?;
            Ok(Status::Ok)
        })
    }
}

/// Functions whose capability flag is false: they exist (every CS FMU exports them)
/// and say why they cannot be used.
///
/// # Safety
/// The [module](self) contract for `c` (no other argument is read).
pub unsafe fn unsupported<M: Model>(c: fmi2Component, func: &'static str, why: &'static str) -> fmi2Status {
    // SAFETY: the caller's contract for `c`.
    unsafe {
        with::<M>(c, func, |inst| {
            inst.check_state(crate::instance::allowed::DERIVATIVES, func)?;
            Err(Error::Unsupported(format!("{func}: not supported by {}: {why}", M::info().model_identifier)))
        })
    }
}

pub const TYPES_PLATFORM: &CStr = c"default";
pub const VERSION: &CStr = c"2.0";

/// Exports the FMI 2.0 common and Co-Simulation functions for model type `$m`.
#[macro_export]
macro_rules! export_fmi2 {
    ($m:ty) => {
        mod __fmi2_exports {
            use super::*;
            use $crate::export as e;
            use $crate::model_description_types::VarType;
            use $crate::sys::*;
            type M = $m;

            #[no_mangle]
            pub extern "C" fn fmi2GetTypesPlatform() -> *const ::std::ffi::c_char {
                e::TYPES_PLATFORM.as_ptr()
            }
            #[no_mangle]
            pub extern "C" fn fmi2GetVersion() -> *const ::std::ffi::c_char {
                e::VERSION.as_ptr()
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetDebugLogging(
                c: fmi2Component,
                on: fmi2Boolean,
                n: usize,
                cats: *const fmi2String,
            ) -> fmi2Status {
                e::set_debug_logging::<M>(c, on, n, cats)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Instantiate(
                name: fmi2String,
                ty: fmi2Type,
                guid: fmi2String,
                res: fmi2String,
                functions: *const fmi2CallbackFunctions,
                visible: fmi2Boolean,
                logging_on: fmi2Boolean,
            ) -> fmi2Component {
                e::instantiate::<M>(name, ty, guid, res, functions, visible, logging_on)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
                e::free_instance::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetupExperiment(
                c: fmi2Component,
                td: fmi2Boolean,
                tol: fmi2Real,
                start: fmi2Real,
                sd: fmi2Boolean,
                stop: fmi2Real,
            ) -> fmi2Status {
                e::setup_experiment::<M>(c, td, tol, start, sd, stop)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
                e::enter_initialization_mode::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
                e::exit_initialization_mode::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
                e::terminate::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
                e::reset::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetReal(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2Real,
            ) -> fmi2Status {
                e::get_real::<M>(c, vr, n, v)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetInteger(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2Integer,
            ) -> fmi2Status {
                e::get::<M, i32>(c, "fmi2GetInteger", VarType::Integer, vr, n, v, e::int_of)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBoolean(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2Boolean,
            ) -> fmi2Status {
                e::get::<M, fmi2Boolean>(c, "fmi2GetBoolean", VarType::Boolean, vr, n, v, e::bool_of)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetString(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2String,
            ) -> fmi2Status {
                e::get_string::<M>(c, vr, n, v)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetReal(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2Real,
            ) -> fmi2Status {
                e::set_real::<M>(c, vr, n, v)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetInteger(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2Integer,
            ) -> fmi2Status {
                e::set::<M, i32>(c, "fmi2SetInteger", VarType::Integer, vr, n, v, e::int_in)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetBoolean(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2Boolean,
            ) -> fmi2Status {
                e::set::<M, fmi2Boolean>(c, "fmi2SetBoolean", VarType::Boolean, vr, n, v, e::bool_in)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetString(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2String,
            ) -> fmi2Status {
                e::set::<M, fmi2String>(c, "fmi2SetString", VarType::String, vr, n, v, |x| unsafe { e::string_in(x) })
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, s: *mut fmi2FMUstate) -> fmi2Status {
                e::get_fmu_state::<M>(c, s)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, s: fmi2FMUstate) -> fmi2Status {
                e::set_fmu_state::<M>(c, s)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeFMUstate(c: fmi2Component, s: *mut fmi2FMUstate) -> fmi2Status {
                e::free_fmu_state::<M>(c, s)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
                c: fmi2Component,
                s: fmi2FMUstate,
                size: *mut usize,
            ) -> fmi2Status {
                e::serialized_fmu_state_size::<M>(c, s, size)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(
                c: fmi2Component,
                s: fmi2FMUstate,
                b: *mut fmi2Byte,
                size: usize,
            ) -> fmi2Status {
                e::serialize_fmu_state::<M>(c, s, b, size)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: fmi2Component,
                b: *const fmi2Byte,
                size: usize,
                s: *mut fmi2FMUstate,
            ) -> fmi2Status {
                e::deserialize_fmu_state::<M>(c, b, size, s)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
                c: fmi2Component,
                unknowns: *const fmi2ValueReference,
                n_unknown: usize,
                knowns: *const fmi2ValueReference,
                n_known: usize,
                dv_known: *const fmi2Real,
                dv_unknown: *mut fmi2Real,
            ) -> fmi2Status {
                $crate::me::directional_derivative::<M>(c, unknowns, n_unknown, knowns, n_known, dv_known, dv_unknown)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
                c: fmi2Component,
                _vr: *const fmi2ValueReference,
                _n: usize,
                _order: *const fmi2Integer,
                _v: *const fmi2Real,
            ) -> fmi2Status {
                e::unsupported::<M>(
                    c,
                    "fmi2SetRealInputDerivatives",
                    "canInterpolateInputs=\"false\": inputs are held over a step",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
                c: fmi2Component,
                _vr: *const fmi2ValueReference,
                _n: usize,
                _order: *const fmi2Integer,
                _v: *mut fmi2Real,
            ) -> fmi2Status {
                e::unsupported::<M>(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder=\"0\"")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DoStep(
                c: fmi2Component,
                t: fmi2Real,
                h: fmi2Real,
                no_prior: fmi2Boolean,
            ) -> fmi2Status {
                e::do_step::<M>(c, t, h, no_prior)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
                e::cancel_step::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStatus(
                c: fmi2Component,
                k: fmi2StatusKind,
                v: *mut fmi2Status,
            ) -> fmi2Status {
                e::get_status::<M>(c, k, v)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealStatus(
                c: fmi2Component,
                k: fmi2StatusKind,
                v: *mut fmi2Real,
            ) -> fmi2Status {
                e::get_real_status::<M>(c, k, v)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetIntegerStatus(
                c: fmi2Component,
                k: fmi2StatusKind,
                v: *mut fmi2Integer,
            ) -> fmi2Status {
                e::get_integer_status::<M>(c, k, v)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBooleanStatus(
                c: fmi2Component,
                k: fmi2StatusKind,
                v: *mut fmi2Boolean,
            ) -> fmi2Status {
                e::get_boolean_status::<M>(c, k, v)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStringStatus(
                c: fmi2Component,
                k: fmi2StatusKind,
                v: *mut fmi2String,
            ) -> fmi2Status {
                e::get_string_status::<M>(c, k, v)
            }
        }
    };
}
