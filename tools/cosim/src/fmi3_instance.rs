//! An FMI 3.0 Co-Simulation instance over its binary's functions (`fmi-sys`'s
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

/// The first function the instance calls that the binary does not export, if any.
fn missing(binding: &Fmi3Binding) -> Option<&'static str> {
    [
        ("fmi3InstantiateCoSimulation", binding.fmi3InstantiateCoSimulation.is_ok()),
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
        ("fmi3DoStep", binding.fmi3DoStep.is_ok()),
    ]
    .into_iter()
    .find_map(|(name, present)| (!present).then_some(name))
}

impl Fmi3Instance {
    /// Loads the binary `library` and instantiates it for Co-Simulation, early return
    /// allowed, no event mode. `Err`: why (a missing function, a refused instantiation;
    /// what the FMU logged is kept under `name`).
    pub fn new(
        library: &std::path::Path,
        name: &str,
        token: &str,
        resources: &std::path::Path,
        logging_on: bool,
    ) -> Result<Self, String> {
        // SAFETY: loading the FMU's binary runs its initialisers: importing an FMU means
        // trusting its binary that far (every FMI importer does).
        let binding =
            unsafe { Fmi3Binding::new(library) }.map_err(|e| format!("cannot load {}: {e}", library.display()))?;
        if let Some(f) = missing(&binding) {
            return Err(format!("{} does not export {f}", library.display()));
        }
        let env = Box::new(CString::new(name).map_err(|_| "the instance name contains NUL".to_string())?);
        let token = CString::new(token).map_err(|_| "the instantiation token contains NUL".to_string())?;
        let mut res = resources.as_os_str().to_string_lossy().into_owned();
        if !res.ends_with(std::path::MAIN_SEPARATOR) {
            res.push(std::path::MAIN_SEPARATOR);
        }
        let res = CString::new(res).map_err(|_| "the resource path contains NUL".to_string())?;
        // SAFETY: the function exists (checked); the strings are NUL-terminated and live
        // for the call; no intermediate variables; `env` outlives the instance (dropped
        // after fmi3FreeInstance) and is what `log_message` expects.
        let ptr = unsafe {
            binding.fmi3InstantiateCoSimulation(
                env.as_ptr(),
                token.as_ptr(),
                res.as_ptr(),
                false,
                logging_on,
                false,
                true,
                std::ptr::null(),
                0,
                &*env as *const CString as *mut c_void,
                Some(log_message),
                None,
            )
        };
        if ptr.is_null() {
            return Err("fmi3InstantiateCoSimulation returned NULL".into());
        }
        Ok(Fmi3Instance { binding, ptr, _env: env })
    }

    pub fn enter_initialization_mode(&mut self, start: f64, stop: f64) -> b::fmi3Status {
        // SAFETY: a live instance; the function exists (checked at instantiation).
        unsafe { self.binding.fmi3EnterInitializationMode(self.ptr, false, 0.0, start, true, stop) }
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

impl Drop for Fmi3Instance {
    fn drop(&mut self) {
        // SAFETY: a live instance, freed once (the name it logs under outlives it).
        unsafe { self.binding.fmi3FreeInstance(self.ptr) }
    }
}
