//! What the FMUs log, kept per instance so that an error status is reported with what
//! the FMU said; warnings and errors are printed to stderr.
//!
//! Why it looks like this: an FMU logs through the `fmi2CallbackLogger` the importer
//! hands it, and the `fmi` crate does not let us give our own: its C shim (in
//! `fmi-sys`, `logger.c`, because a variadic C callback cannot be written in stable
//! Rust) formats the message and forwards it to the `log` crate's global logger, as a
//! record with `module_path` `"logger"` and the instance name as `target`, with no
//! per-instance pointer. So the only place to catch FMU messages is a process-wide
//! `log::Log`, and the only way to tell them from other crates' log records is that
//! module path, an internal detail of `fmi-sys` 0.6 (checked by the importer tests:
//! a change would lose the FMU's words from the error messages). Messages are kept by
//! instance name, which is why every instance of one process needs its own name.
//!
//! This is the one module that knows about that: everything here is process-global
//! state (the logger, the message map, the verbosity, the panic hook) and nothing
//! else in the crate keeps any.

use std::{
    collections::HashMap,
    sync::{
        atomic::{AtomicBool, Ordering},
        Mutex, Once,
    },
};

/// The `module_path` of the records `fmi-sys` 0.6 makes from FMU log calls.
const FMI_SYS_LOGGER: &str = "logger";

/// Messages kept per instance (the first ones explain an error best).
const KEEP: usize = 16;

static MESSAGES: Mutex<Option<HashMap<String, Vec<String>>>> = Mutex::new(None);
static VERBOSE: AtomicBool = AtomicBool::new(false);

/// Print every FMU log message (not only warnings and errors).
pub fn set_verbose(on: bool) {
    VERBOSE.store(on, Ordering::Relaxed);
}

struct FmuLog;

impl log::Log for FmuLog {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, r: &log::Record) {
        // The library's own warnings (an initialisation cycle): printed, not kept.
        if r.target() == crate::LOG_TARGET {
            if r.level() <= log::Level::Warn {
                eprintln!("[{}] {}", r.level().as_str().to_lowercase(), r.args());
            }
            return;
        }
        if r.module_path() != Some(FMI_SYS_LOGGER) {
            return;
        }
        // fmi-sys logs a message with status fmi2Discard at level Trace (FMI 2.0 has
        // no trace status): it explains a Discard, so it is kept like a warning.
        let discard = r.level() == log::Level::Trace;
        let status = match r.level() {
            _ if discard => 2,
            log::Level::Error => 3,
            log::Level::Warn => 1,
            _ => 0,
        };
        keep(r.target(), status, &r.args().to_string());
    }
    fn flush(&self) {}
}

thread_local! {
    static QUIET: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// A message `instance` logged with `status` (FMI's numbers: OK 0, Warning 1, Discard 2,
/// Error 3, Fatal 4): printed if it is a warning or worse (or verbose), kept if it is.
/// FMI 3.0 instances log here directly ([`crate::fmi3_instance`]); FMI 2.0 ones through
/// the `log` records above.
pub(crate) fn keep(instance: &str, status: i32, msg: &str) {
    let level = match status {
        0 => "info",
        1 => "warn",
        2 => "discard",
        _ => "error",
    };
    if status >= 1 || VERBOSE.load(Ordering::Relaxed) {
        eprintln!("[{level}] {instance}: {msg}");
    }
    if status >= 1 {
        let mut g = MESSAGES.lock().unwrap_or_else(|p| p.into_inner());
        let v = g.get_or_insert_with(HashMap::new).entry(instance.to_string()).or_default();
        if v.len() < KEEP {
            v.push(msg.to_string());
        }
    }
}

/// Runs `f`, turning a panic inside it into `Err(())` without printing it (the `fmi`
/// crate panics on a status FMI 2.0 does not define, e.g. `fmi2Pending` from a step).
#[inline(always)]
pub(crate) fn quietly<T>(f: impl FnOnce() -> T) -> Result<T, ()> {
    QUIET.with(|q| q.set(true));
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    QUIET.with(|q| q.set(false));
    r.map_err(|_| ())
}

/// Installs the logger and the quiet panic hook, once per process. If the program has
/// its own `log` logger, FMU messages go there instead (and are not kept).
pub(crate) fn install() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET.with(|q| q.get()) {
                default(info)
            }
        }));
        if log::set_logger(&FmuLog).is_ok() {
            log::set_max_level(log::LevelFilter::Trace);
        }
    });
}

pub(crate) fn clear(instance: &str) {
    let mut g = MESSAGES.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(m) = g.as_mut() {
        m.remove(instance);
    }
}

/// What `instance` logged since the last call, `" | "`-joined.
pub(crate) fn take(instance: &str) -> String {
    let mut g = MESSAGES.lock().unwrap_or_else(|p| p.into_inner());
    g.as_mut().and_then(|m| m.remove(instance)).map(|v| v.join(" | ")).unwrap_or_default()
}
