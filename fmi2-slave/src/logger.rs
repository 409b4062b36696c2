//! The FMU's side of the master's logger: FMI 2.0's `fmi2CallbackLogger` or FMI
//! 3.0's `fmi3LogMessageCallback`.

use crate::{sys, sys3};
use std::ffi::{c_char, CString};

/// Bit positions of the log categories of our model descriptions. Errors and
/// warnings are always reported (as the Reference-FMUs do); calls and events only
/// when the master enabled them with `fmi2SetDebugLogging` or `loggingOn`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Category {
    Error,
    Warning,
    Calls,
    Events,
}

impl Category {
    pub const ALL: [Category; 4] = [Category::Error, Category::Warning, Category::Calls, Category::Events];

    pub fn name(self) -> &'static str {
        match self {
            Category::Error => "logStatusError",
            Category::Warning => "logStatusWarning",
            Category::Calls => "logCalls",
            Category::Events => "logEvents",
        }
    }

    pub fn from_name(name: &str) -> Option<Category> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }

    fn bit(self) -> u8 {
        1 << (self as u8)
    }
}

/// The master's callback, as its API defines it.
#[derive(Clone, Copy)]
enum Callback {
    Fmi2(sys::fmi2CallbackLogger),
    Fmi3(sys3::fmi3LogMessageCallback),
}

pub struct Logger {
    callback: Callback,
    /// `componentEnvironment` (FMI 2.0) or `instanceEnvironment` (FMI 3.0).
    env: *mut std::ffi::c_void,
    instance_name: CString,
    enabled: u8,
}

// SAFETY: the only pointer, `env`, is the master's opaque component environment, never
// dereferenced here, only handed back to the master's callback; FMI 2.0 lets an
// instance, and so its logger, be called from any thread, one call at a time.
unsafe impl Send for Logger {}

impl Logger {
    pub fn new(
        callback: sys::fmi2CallbackLogger,
        env: sys::fmi2ComponentEnvironment,
        instance_name: &str,
        logging_on: bool,
    ) -> Self {
        let mut l = Logger {
            callback: Callback::Fmi2(callback),
            env,
            instance_name: CString::new(instance_name.replace('\0', "")).unwrap_or_default(),
            enabled: 0,
        };
        l.set_all(logging_on);
        l
    }

    /// The logger of an FMI 3.0 instance: `fmi3LogMessageCallback` (NULL: none, which
    /// FMI 3.0 allows).
    pub fn new_fmi3(
        callback: sys3::fmi3LogMessageCallback,
        env: sys3::fmi3InstanceEnvironment,
        instance_name: &str,
        logging_on: bool,
    ) -> Self {
        let mut l = Self::new(None, env, instance_name, logging_on);
        l.callback = Callback::Fmi3(callback);
        l
    }

    /// A logger that drops everything (for tests and tools that use models directly).
    pub fn silent() -> Self {
        Logger {
            callback: Callback::Fmi2(None),
            env: std::ptr::null_mut(),
            instance_name: CString::default(),
            enabled: 0,
        }
    }

    pub fn instance_name(&self) -> &str {
        self.instance_name.to_str().unwrap_or("")
    }

    pub fn set_all(&mut self, on: bool) {
        self.enabled = if on { Category::ALL.iter().fold(0, |m, c| m | c.bit()) } else { 0 };
    }

    pub fn set(&mut self, c: Category, on: bool) {
        if on {
            self.enabled |= c.bit();
        } else {
            self.enabled &= !c.bit();
        }
    }

    pub fn enabled(&self, c: Category) -> bool {
        matches!(c, Category::Error | Category::Warning) || self.enabled & c.bit() != 0
    }

    /// `status` is an `fmi2Status`, which has the numbers of `fmi3Status` (OK 0 …
    /// Fatal 4).
    fn emit(&self, status: sys::fmi2Status, c: Category, msg: &str) {
        if !self.enabled(c) {
            return;
        }
        let cb = match self.callback {
            Callback::Fmi2(Some(cb)) => cb,
            Callback::Fmi3(Some(cb)) => return self.emit_fmi3(cb, status, c, msg),
            Callback::Fmi2(None) | Callback::Fmi3(None) => return,
        };
        let category = CString::new(c.name()).unwrap_or_default();
        let text = CString::new(msg.replace('\0', " ")).unwrap_or_default();
        // The message goes through "%s": a '%' in it is never read as a format.
        // SAFETY: `cb` is the master's fmi2CallbackLogger, called as FMI 2.0 says: with
        // the environment it gave fmi2Instantiate, and NUL-terminated strings (the
        // CStrings above, alive until it returns) for the name, the category, the
        // format "%s" and its one string argument.
        unsafe {
            cb(
                self.env,
                self.instance_name.as_ptr(),
                status,
                category.as_ptr(),
                c"%s".as_ptr() as *const c_char,
                text.as_ptr(),
            );
        }
    }

    /// [`Logger::emit`] through FMI 3.0's callback, which takes the message itself
    /// (no instance name, no format).
    fn emit_fmi3(
        &self,
        cb: unsafe extern "C" fn(sys3::fmi3InstanceEnvironment, sys3::fmi3Status, sys3::fmi3String, sys3::fmi3String),
        status: sys::fmi2Status,
        c: Category,
        msg: &str,
    ) {
        let category = CString::new(c.name()).unwrap_or_default();
        let text = CString::new(msg.replace('\0', " ")).unwrap_or_default();
        // SAFETY: `cb` is the master's fmi3LogMessageCallback, called as FMI 3.0 says:
        // with the instanceEnvironment it gave the instantiate function, a status, and
        // NUL-terminated strings (the CStrings above, alive until it returns).
        unsafe { cb(self.env, status as sys3::fmi3Status, category.as_ptr(), text.as_ptr()) }
    }

    pub fn error(&self, msg: &str) {
        self.emit(sys::fmi2Status_fmi2Error, Category::Error, msg);
    }
    pub fn fatal(&self, msg: &str) {
        self.emit(sys::fmi2Status_fmi2Fatal, Category::Error, msg);
    }
    pub fn warning(&self, msg: &str) {
        self.emit(sys::fmi2Status_fmi2Warning, Category::Warning, msg);
    }
    /// A model event (parameter change, cache rebuild, …), when `logEvents` is on.
    pub fn event(&self, msg: &str) {
        self.emit(sys::fmi2Status_fmi2OK, Category::Events, msg);
    }
    pub fn calls_enabled(&self) -> bool {
        self.enabled(Category::Calls)
    }
    pub fn call(&self, msg: &str) {
        self.emit(sys::fmi2Status_fmi2OK, Category::Calls, msg);
    }
}
