//! An FMI 3.0 Co-Simulation or Model Exchange instance over its binary's functions (`fmi-sys`'s
//! `Fmi3Binding`): the one place of this crate that calls FFI directly.
//!
//! Why not the `fmi` crate's FMI 3.0 instance, as for FMI 2.0: it passes the resources
//! folder without the trailing separator FMI 3.0 prescribes (§2.3.1: "with a trailing
//! file separator"), so an FMU that appends a file name to it opens the wrong file (the
//! Reference-FMUs' Resource), and its logger has no instance pointer, so messages
//! could not be told apart by instance. Here:
//! - `resourcePath` ends with the platform's separator;
//! - the logger's `instanceEnvironment` is the instance's own name, so what an FMU logs
//!   is kept as that instance's ([`crate::messages`]);
//! - `fmi3Boolean`s the FMU writes are read as bytes (a value other than 0 or 1 from a
//!   foreign binary is not undefined behaviour here).
//!
//! Every function used is looked up when the instance is made: a binary that lacks one
//! is refused then, by name, not at its first call.

#![allow(unsafe_code)]

use crate::messages;
use fmi::fmi3::binding::{self as b, Fmi3Binding};
use std::ffi::{c_char, c_void, CStr, CString};

/// What `fmi3DoStep` reported.
#[derive(Clone, Copy, Debug)]
pub struct Stepped {
    pub status: b::fmi3Status,
    pub terminate: bool,
    pub early_return: bool,
    pub last_successful_time: f64,
}

pub struct Fmi3Instance {
    binding: Fmi3Binding,
    ptr: b::fmi3Instance,
    /// The instance's name, NUL-terminated: the logger's `instanceEnvironment`. Boxed:
    /// its address is the FMU's for the instance's life (only the FMU reads it).
    _env: Box<CString>,
}

// SAFETY: the instance pointer is this instance's alone (made by
// fmi3InstantiateCoSimulation for it, freed in its drop) and every call takes `&mut
// self`: one instance is never called from two threads at once, which is all FMI 3.0
// asks of an importer. The library handle is only read.
unsafe impl Send for Fmi3Instance {}

/// The FMU's `fmi3LogMessageCallback`: kept and printed as the instance's.
///
/// # Safety
/// `env` is the `CString` of the instance's name (`Fmi3Instance::env`, alive while the
/// instance is); `message` is NULL or NUL-terminated (the FMU's promise under FMI 3.0).
unsafe extern "C" fn log_message(
    env: b::fmi3InstanceEnvironment,
    status: b::fmi3Status,
    _category: b::fmi3String,
    message: b::fmi3String,
) {
    if env.is_null() || message.is_null() {
        return;
    }
    // SAFETY: `env` points to the instance's name (this function's contract).
    let name = unsafe { &*(env as *const CString) }.to_string_lossy();
    // SAFETY: non-NULL, so NUL-terminated and alive during the call.
    let text = unsafe { CStr::from_ptr(message) }.to_string_lossy();
    messages::keep(&name, status as i32, &text);
}

/// Which interface an instance is of.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    CoSimulation,
    ModelExchange,
}

/// The first function an instance of `kind` calls that the binary does not export, if any.
fn missing(binding: &Fmi3Binding, kind: Kind) -> Option<&'static str> {
    let of_kind: &[(&str, bool)] = match kind {
        Kind::CoSimulation => &[
            ("fmi3InstantiateCoSimulation", binding.fmi3InstantiateCoSimulation.is_ok()),
            ("fmi3DoStep", binding.fmi3DoStep.is_ok()),
        ],
        Kind::ModelExchange => &[
            ("fmi3InstantiateModelExchange", binding.fmi3InstantiateModelExchange.is_ok()),
            ("fmi3SetTime", binding.fmi3SetTime.is_ok()),
            ("fmi3SetContinuousStates", binding.fmi3SetContinuousStates.is_ok()),
            ("fmi3GetContinuousStates", binding.fmi3GetContinuousStates.is_ok()),
            ("fmi3GetContinuousStateDerivatives", binding.fmi3GetContinuousStateDerivatives.is_ok()),
            ("fmi3GetNominalsOfContinuousStates", binding.fmi3GetNominalsOfContinuousStates.is_ok()),
            ("fmi3EnterEventMode", binding.fmi3EnterEventMode.is_ok()),
            ("fmi3UpdateDiscreteStates", binding.fmi3UpdateDiscreteStates.is_ok()),
            ("fmi3EnterContinuousTimeMode", binding.fmi3EnterContinuousTimeMode.is_ok()),
            ("fmi3CompletedIntegratorStep", binding.fmi3CompletedIntegratorStep.is_ok()),
            ("fmi3GetNumberOfContinuousStates", binding.fmi3GetNumberOfContinuousStates.is_ok()),
            ("fmi3GetNumberOfEventIndicators", binding.fmi3GetNumberOfEventIndicators.is_ok()),
            ("fmi3GetEventIndicators", binding.fmi3GetEventIndicators.is_ok()),
        ],
    };
    of_kind
        .iter()
        .copied()
        .chain([
            ("fmi3FreeInstance", binding.fmi3FreeInstance.is_ok()),
            ("fmi3EnterInitializationMode", binding.fmi3EnterInitializationMode.is_ok()),
            ("fmi3ExitInitializationMode", binding.fmi3ExitInitializationMode.is_ok()),
            ("fmi3Terminate", binding.fmi3Terminate.is_ok()),
            ("fmi3GetFloat64", binding.fmi3GetFloat64.is_ok()),
            ("fmi3SetFloat64", binding.fmi3SetFloat64.is_ok()),
            ("fmi3GetInt32", binding.fmi3GetInt32.is_ok()),
            ("fmi3SetInt32", binding.fmi3SetInt32.is_ok()),
            ("fmi3GetBoolean", binding.fmi3GetBoolean.is_ok()),
            ("fmi3SetBoolean", binding.fmi3SetBoolean.is_ok()),
            ("fmi3GetString", binding.fmi3GetString.is_ok()),
            ("fmi3SetString", binding.fmi3SetString.is_ok()),
        ])
        .find_map(|(name, present)| (!present).then_some(name))
}

pub use crate::me_instance::Discrete;

impl Fmi3Instance {
    /// Loads the binary `library` and instantiates it as `kind`: Co-Simulation with
    /// early return allowed and no event mode, or Model Exchange. `Err`: why (a missing
    /// function, a refused instantiation; what the FMU logged is kept under `name`).
    pub fn new(
        library: &std::path::Path,
        name: &str,
        token: &str,
        resources: &std::path::Path,
        logging_on: bool,
        kind: Kind,
    ) -> Result<Self, String> {
        // SAFETY: loading the FMU's binary runs its initialisers: importing an FMU means
        // trusting its binary that far (every FMI importer does).
        let binding =
            unsafe { Fmi3Binding::new(library) }.map_err(|e| format!("cannot load {}: {e}", library.display()))?;
        if let Some(f) = missing(&binding, kind) {
            return Err(format!("{} does not export {f}", library.display()));
        }
        let env = Box::new(CString::new(name).map_err(|_| "the instance name contains NUL".to_string())?);
        let token = CString::new(token).map_err(|_| "the instantiation token contains NUL".to_string())?;
        let mut res = resources.as_os_str().to_string_lossy().into_owned();
        if !res.ends_with(std::path::MAIN_SEPARATOR) {
            res.push(std::path::MAIN_SEPARATOR);
        }
        let res = CString::new(res).map_err(|_| "the resource path contains NUL".to_string())?;
        let env_ptr = &*env as *const CString as *mut c_void;
        // SAFETY: the function exists (checked); the strings are NUL-terminated and live
        // for the call; no intermediate variables; `env` outlives the instance (dropped
        // after fmi3FreeInstance) and is what `log_message` expects.
        let ptr = unsafe {
            match kind {
                Kind::CoSimulation => binding.fmi3InstantiateCoSimulation(
                    env.as_ptr(),
                    token.as_ptr(),
                    res.as_ptr(),
                    false,
                    logging_on,
                    false,
                    true,
                    std::ptr::null(),
                    0,
                    env_ptr,
                    Some(log_message),
                    None,
                ),
                Kind::ModelExchange => binding.fmi3InstantiateModelExchange(
                    env.as_ptr(),
                    token.as_ptr(),
                    res.as_ptr(),
                    false,
                    logging_on,
                    env_ptr,
                    Some(log_message),
                ),
            }
        };
        if ptr.is_null() {
            let f = match kind {
                Kind::CoSimulation => "fmi3InstantiateCoSimulation",
                Kind::ModelExchange => "fmi3InstantiateModelExchange",
            };
            return Err(format!("{f} returned NULL"));
        }
        Ok(Fmi3Instance { binding, ptr, _env: env })
    }

    pub fn enter_initialization_mode(&mut self, tolerance: Option<f64>, start: f64, stop: f64) -> b::fmi3Status {
        let (defined, tol) = (tolerance.is_some(), tolerance.unwrap_or(0.0));
        // SAFETY: a live instance; the function exists (checked at instantiation).
        unsafe { self.binding.fmi3EnterInitializationMode(self.ptr, defined, tol, start, true, stop) }
    }

    pub fn exit_initialization_mode(&mut self) -> b::fmi3Status {
        // SAFETY: as above.
        unsafe { self.binding.fmi3ExitInitializationMode(self.ptr) }
    }

    pub fn terminate(&mut self) -> b::fmi3Status {
        // SAFETY: as above.
        unsafe { self.binding.fmi3Terminate(self.ptr) }
    }

    pub fn get_float64(&mut self, vrs: &[u32], out: &mut [f64]) -> b::fmi3Status {
        let n = vrs.len().min(out.len());
        // SAFETY: a live instance; both arrays hold `n` elements (scalars: one value each).
        unsafe { self.binding.fmi3GetFloat64(self.ptr, vrs.as_ptr(), n, out.as_mut_ptr(), n) }
    }

    pub fn set_float64(&mut self, vrs: &[u32], values: &[f64]) -> b::fmi3Status {
        let n = vrs.len().min(values.len());
        // SAFETY: as for get_float64.
        unsafe { self.binding.fmi3SetFloat64(self.ptr, vrs.as_ptr(), n, values.as_ptr(), n) }
    }

    pub fn get_int32(&mut self, vrs: &[u32], out: &mut [i32]) -> b::fmi3Status {
        let n = vrs.len().min(out.len());
        // SAFETY: as for get_float64.
        unsafe { self.binding.fmi3GetInt32(self.ptr, vrs.as_ptr(), n, out.as_mut_ptr(), n) }
    }

    pub fn set_int32(&mut self, vrs: &[u32], values: &[i32]) -> b::fmi3Status {
        let n = vrs.len().min(values.len());
        // SAFETY: as for get_float64.
        unsafe { self.binding.fmi3SetInt32(self.ptr, vrs.as_ptr(), n, values.as_ptr(), n) }
    }

    /// Booleans as 0/1 (read as bytes: any non-zero byte is true).
    pub fn get_boolean(&mut self, vrs: &[u32], out: &mut [i32]) -> b::fmi3Status {
        let n = vrs.len().min(out.len());
        let mut bytes = vec![0u8; n];
        // SAFETY: a live instance; `bytes` holds `n` bytes, one C bool each (bool is a
        // byte); read back as u8, never as Rust bool.
        let s = unsafe { self.binding.fmi3GetBoolean(self.ptr, vrs.as_ptr(), n, bytes.as_mut_ptr() as *mut bool, n) };
        for (o, b) in out.iter_mut().zip(bytes) {
            *o = (b != 0) as i32;
        }
        s
    }

    pub fn set_boolean(&mut self, vrs: &[u32], values: &[i32]) -> b::fmi3Status {
        let b: Vec<bool> = values.iter().map(|&v| v != 0).collect();
        let n = vrs.len().min(b.len());
        // SAFETY: as for get_float64.
        unsafe { self.binding.fmi3SetBoolean(self.ptr, vrs.as_ptr(), n, b.as_ptr(), n) }
    }

    /// Copies of the strings (the FMU's pointers live only until its next call).
    pub fn get_string(&mut self, vrs: &[u32], out: &mut [String]) -> b::fmi3Status {
        let n = vrs.len().min(out.len());
        let mut ptrs: Vec<*const c_char> = vec![std::ptr::null(); n];
        // SAFETY: a live instance; `ptrs` holds `n` pointers for the FMU to write.
        let s = unsafe { self.binding.fmi3GetString(self.ptr, vrs.as_ptr(), n, ptrs.as_mut_ptr(), n) };
        if s <= b::fmi3Status_fmi3Warning {
            for (o, p) in out.iter_mut().zip(ptrs) {
                *o = if p.is_null() {
                    String::new()
                } else {
                    // SAFETY: a string the FMU returned, NUL-terminated and alive until
                    // its next call (copied here, before any).
                    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
                };
            }
        }
        s
    }

    pub fn set_string(&mut self, vrs: &[u32], values: &[CString]) -> b::fmi3Status {
        let ptrs: Vec<*const c_char> = values.iter().map(|c| c.as_ptr()).collect();
        let n = vrs.len().min(ptrs.len());
        // SAFETY: a live instance; `n` NUL-terminated strings alive for the call.
        unsafe { self.binding.fmi3SetString(self.ptr, vrs.as_ptr(), n, ptrs.as_ptr(), n) }
    }

    pub fn do_step(&mut self, t: f64, h: f64) -> Stepped {
        let (mut event, mut terminate, mut early, mut last) = (0u8, 0u8, 0u8, t);
        // SAFETY: a live instance; four valid out-pointers (the Booleans as bytes, read
        // back as u8).
        let status = unsafe {
            self.binding.fmi3DoStep(
                self.ptr,
                t,
                h,
                true,
                &mut event as *mut u8 as *mut bool,
                &mut terminate as *mut u8 as *mut bool,
                &mut early as *mut u8 as *mut bool,
                &mut last,
            )
        };
        Stepped { status, terminate: terminate != 0, early_return: early != 0, last_successful_time: last }
    }
}

/// Model Exchange (an instance made as [`Kind::ModelExchange`]; every
/// function was checked present then).
impl Fmi3Instance {
    /// (continuous states, event indicators), as the instance counts them (an array
    /// state counts its elements); `Err`: the status of the call that failed.
    pub fn numbers_of_states_and_event_indicators(&mut self) -> Result<(usize, usize), (&'static str, b::fmi3Status)> {
        let (mut nx, mut nz) = (0usize, 0usize);
        // SAFETY: a live instance; the functions exist; valid out-pointers.
        let s = unsafe { self.binding.fmi3GetNumberOfContinuousStates(self.ptr, &mut nx) };
        if s > b::fmi3Status_fmi3Warning {
            return Err(("fmi3GetNumberOfContinuousStates", s));
        }
        // SAFETY: as above.
        let s = unsafe { self.binding.fmi3GetNumberOfEventIndicators(self.ptr, &mut nz) };
        if s > b::fmi3Status_fmi3Warning {
            return Err(("fmi3GetNumberOfEventIndicators", s));
        }
        Ok((nx, nz))
    }

    pub fn set_time(&mut self, t: f64) -> b::fmi3Status {
        // SAFETY: a live instance; the function exists.
        unsafe { self.binding.fmi3SetTime(self.ptr, t) }
    }

    pub fn set_continuous_states(&mut self, x: &[f64]) -> b::fmi3Status {
        // SAFETY: a live instance; `x` holds `x.len()` values.
        unsafe { self.binding.fmi3SetContinuousStates(self.ptr, x.as_ptr(), x.len()) }
    }

    pub fn get_continuous_states(&mut self, x: &mut [f64]) -> b::fmi3Status {
        // SAFETY: a live instance; `x` has room for `x.len()` values.
        unsafe { self.binding.fmi3GetContinuousStates(self.ptr, x.as_mut_ptr(), x.len()) }
    }

    pub fn get_derivatives(&mut self, dx: &mut [f64]) -> b::fmi3Status {
        // SAFETY: as for get_continuous_states.
        unsafe { self.binding.fmi3GetContinuousStateDerivatives(self.ptr, dx.as_mut_ptr(), dx.len()) }
    }

    pub fn get_nominals(&mut self, x: &mut [f64]) -> b::fmi3Status {
        // SAFETY: as for get_continuous_states.
        unsafe { self.binding.fmi3GetNominalsOfContinuousStates(self.ptr, x.as_mut_ptr(), x.len()) }
    }

    pub fn get_event_indicators(&mut self, z: &mut [f64]) -> b::fmi3Status {
        // SAFETY: a live instance; `z` has room for `z.len()` values.
        unsafe { self.binding.fmi3GetEventIndicators(self.ptr, z.as_mut_ptr(), z.len()) }
    }

    pub fn enter_event_mode(&mut self) -> b::fmi3Status {
        // SAFETY: a live instance; the function exists.
        unsafe { self.binding.fmi3EnterEventMode(self.ptr) }
    }

    pub fn enter_continuous_time_mode(&mut self) -> b::fmi3Status {
        // SAFETY: a live instance; the function exists.
        unsafe { self.binding.fmi3EnterContinuousTimeMode(self.ptr) }
    }

    pub fn update_discrete_states(&mut self) -> (b::fmi3Status, Discrete) {
        let (mut need, mut stop, mut nominals, mut values, mut defined) = (0u8, 0u8, 0u8, 0u8, 0u8);
        let mut next = 0.0;
        let byte = |p: &mut u8| p as *mut u8 as *mut bool;
        // SAFETY: a live instance; six valid out-pointers (the Booleans as bytes, read
        // back as u8).
        let s = unsafe {
            self.binding.fmi3UpdateDiscreteStates(
                self.ptr,
                byte(&mut need),
                byte(&mut stop),
                byte(&mut nominals),
                byte(&mut values),
                byte(&mut defined),
                &mut next,
            )
        };
        (s, Discrete { need_update: need != 0, terminate: stop != 0, next_event_time: (defined != 0).then_some(next) })
    }

    /// (status, enterEventMode, terminateSimulation).
    pub fn completed_integrator_step(&mut self) -> (b::fmi3Status, bool, bool) {
        let (mut event, mut stop) = (0u8, 0u8);
        // SAFETY: a live instance; two valid out-pointers (bytes, read back as u8).
        let s = unsafe {
            self.binding.fmi3CompletedIntegratorStep(
                self.ptr,
                true,
                &mut event as *mut u8 as *mut bool,
                &mut stop as *mut u8 as *mut bool,
            )
        };
        (s, event != 0, stop != 0)
    }
}

impl Drop for Fmi3Instance {
    fn drop(&mut self) {
        // SAFETY: a live instance, freed once (the name it logs under outlives it).
        unsafe { self.binding.fmi3FreeInstance(self.ptr) }
    }
}
