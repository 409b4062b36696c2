//! The named hostile cases. Each runs on a fresh instance, records the status and the
//! message the FMU logged, and checks the expectation:
//! - `error`: `fmi2Error` with a logged message, and the instance still usable
//!   afterwards (it initialises, or keeps stepping, with finite outputs);
//! - `null`: `fmi2Instantiate` returns NULL (with a message when there is a logger);
//! - `error-or-ok`: either `error` as above, or `fmi2OK` and finite outputs after
//!   stepping on (boundary values the model may accept);
//! - `ok`: positive controls (the check is not vacuous).
//!
//! Cases are generated from the model description, so every FMU in the folder gets
//! them; a few are keyed by variable name (an input `V`, a pair `*_min`/`*_max`).

use crate::fmu::*;
use crate::md::{Ty, Var};
use crate::rng::Rng;
use crate::serial;
use std::ffi::CString;
use std::sync::Arc;

pub struct Options {
    /// Fewer cases per variable (for valgrind): the first of each kind only.
    pub reduced: bool,
}

#[derive(Debug, Clone)]
pub struct Case {
    pub fmu: String,
    pub name: String,
    pub expected: &'static str,
    pub status: String,
    pub message: String,
    pub pass: bool,
}

pub fn table(cases: &[Case]) -> String {
    let mut s =
        String::from("| FMU | case | expected | status | logged message | result |\n|---|---|---|---|---|---|\n");
    for c in cases {
        let msg = c.message.replace('|', "\\|").replace('\n', " ");
        s += &format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            c.fmu,
            c.name,
            c.expected,
            c.status,
            msg,
            if c.pass { "pass" } else { "**FAIL**" }
        );
    }
    s
}

#[derive(Clone, Copy, PartialEq)]
enum Phase {
    Instantiated,
    Started,
}

struct Ctx<'a> {
    f: &'a Arc<Fmu>,
    all: &'a [Arc<Fmu>],
    out: Vec<Case>,
    h: f64,
}

fn short(s: &str) -> String {
    if s.chars().count() > 220 {
        format!("{}…", s.chars().take(220).collect::<String>())
    } else {
        s.to_string()
    }
}

impl Ctx<'_> {
    fn inst(&self, phase: Phase) -> Inst {
        let i = self.f.instantiate("case", true).expect("a valid instantiation");
        if phase == Phase::Started {
            assert_eq!(i.init(), OK, "{}: default initialisation", self.f.name);
        }
        i
    }

    /// Whether the instance can go on after the call under test: it steps on (from
    /// Instantiated: initialises and steps) with finite outputs; if not, whether it
    /// does after `fmi2Reset` (FMI 2.0 §2.1.3: after fmi2Error the master may have to
    /// restore a state or reset). Returns how.
    fn usable(&self, i: &Inst, phase: Phase) -> Result<&'static str, String> {
        let direct = if phase == Phase::Instantiated {
            let s = i.init();
            if s == OK {
                self.steps_finite(i, 32)
            } else {
                Err(format!("initialisation afterwards: {}", status_name(s)))
            }
        } else {
            self.steps_finite(i, 32)
        };
        match direct {
            Ok(()) => Ok(""),
            Err(e) => {
                // SAFETY: `i.c` is the case's live instance (an `Inst`, freed only when it
                // drops).
                let s = unsafe { (i.api().reset)(i.c) };
                if s != OK {
                    return Err(format!("{e}; fmi2Reset: {}", status_name(s)));
                }
                let s = i.init();
                if s != OK {
                    return Err(format!("{e}; after fmi2Reset, initialisation: {}", status_name(s)));
                }
                self.steps_finite(i, 32)
                    .map(|_| " [usable after fmi2Reset]")
                    .map_err(|e2| format!("{e}; after fmi2Reset: {e2}"))
            }
        }
    }

    fn steps_finite(&self, i: &Inst, n: usize) -> Result<(), String> {
        let outs = self.f.md.real_outputs();
        for _ in 0..n {
            let t = i.last_time().ok_or("fmi2GetRealStatus(LastSuccessfulTime) failed")?;
            let s = i.step(t, self.h);
            if s != OK {
                return Err(format!(
                    "fmi2DoStep afterwards: {} {}",
                    status_name(s),
                    i.error_since(0).unwrap_or_default()
                ));
            }
        }
        let (s, v) = i.get_real(&outs);
        if s != OK || !v.iter().all(|x| x.is_finite()) {
            return Err(format!("outputs afterwards: {} {v:?}", status_name(s)));
        }
        Ok(())
    }

    fn push(&mut self, name: String, expected: &'static str, status: String, message: String, pass: bool) {
        if std::env::var_os("HOSTILE_VERBOSE").is_some() {
            eprintln!("case {} / {name}: {status} {}", self.f.name, if pass { "pass" } else { "FAIL" });
        }
        self.out.push(Case { fmu: self.f.name.clone(), name, expected, status, message: short(&message), pass });
    }

    /// Expect fmi2Error with a message; the instance stays usable.
    fn error(&mut self, name: impl Into<String>, phase: Phase, f: impl FnOnce(&Inst) -> Status) {
        let i = self.inst(phase);
        let n0 = i.rec.len();
        let s = f(&i);
        let msg = i.error_since(n0);
        let mut pass = s == ERROR && msg.is_some();
        let mut message = short(&msg.unwrap_or_else(|| "(nothing logged)".into()));
        match self.usable(&i, phase) {
            Ok(how) => message += how,
            Err(e) => {
                pass = false;
                message += &format!(" [NOT USABLE: {e}]");
            }
        }
        self.push(name.into(), "error", status_name(s), message, pass);
    }

    /// Either fmi2Error with a message, or OK and finite outputs after stepping on.
    fn error_or_ok(&mut self, name: impl Into<String>, phase: Phase, f: impl FnOnce(&Inst) -> Status) {
        let i = self.inst(phase);
        let n0 = i.rec.len();
        let s = f(&i);
        let (pass, message) = match s {
            ERROR => match i.error_since(n0) {
                Some(m) => (true, m),
                None => (false, "(nothing logged)".into()),
            },
            OK => match self.steps_finite(&i, 32) {
                Ok(()) => (true, "(accepted; outputs finite after 32 steps)".into()),
                Err(e) => (false, e),
            },
            _ => (false, i.error_since(n0).unwrap_or_default()),
        };
        self.push(name.into(), "error-or-ok", status_name(s), message, pass);
    }

    fn ok(&mut self, name: impl Into<String>, phase: Phase, f: impl FnOnce(&Inst) -> Result<(), String>) {
        let i = self.inst(phase);
        let r = f(&i);
        let (pass, message) = match r {
            Ok(()) => (true, String::new()),
            Err(e) => (false, e),
        };
        self.push(name.into(), "ok", if pass { "fmi2OK".into() } else { "-".into() }, message, pass);
    }

    fn instantiate_null(&mut self, name: &str, f: impl FnOnce(&Api, &Callbacks, &CString) -> Comp, loggable: bool) {
        let rec = Box::new(Recorder { keep_all: true, ..Default::default() });
        let cb = Fmu::callbacks(&rec);
        let c = f(&self.f.api, &cb, &self.f.guid_c);
        let msg = rec.since(0).into_iter().find(|m| m.status >= ERROR).map(|m| m.text);
        let pass = c.is_null() && (!loggable || msg.is_some());
        let status = if c.is_null() { "NULL".to_string() } else { "an instance".to_string() };
        if !c.is_null() {
            // SAFETY: `c` is the instance `f` just made with this library, freed here once.
            unsafe { (self.f.api.free_instance)(c) };
        }
        let message =
            msg.unwrap_or_else(|| if loggable { "(nothing logged)".into() } else { "(no logger to log to)".into() });
        self.push(name.into(), "null", status, message, pass);
    }
}

fn name_c(s: &str) -> CString {
    CString::new(s).unwrap()
}

/// A value below the minimum / above the maximum of `v` (None if unbounded).
fn below(v: &Var) -> Option<f64> {
    v.min.map(|m| if v.ty == Ty::Integer { m - 1.0 } else { m - m.abs().max(1.0) * 1e-6 })
}
fn above(v: &Var) -> Option<f64> {
    v.max.map(|m| if v.ty == Ty::Integer { m + 1.0 } else { m + m.abs().max(1.0) * 1e-6 })
}

fn set_num(i: &Inst, v: &Var, x: f64) -> Status {
    match v.ty {
        Ty::Integer => i.set_integer(&[v.vr], &[x as i32]),
        _ => i.set_real(&[v.vr], &[x]),
    }
}

/// Sets, then initialises: the first non-OK status.
fn set_then_init(i: &Inst, sets: &[(&Var, f64)]) -> Status {
    for (v, x) in sets {
        let s = set_num(i, v, *x);
        if s != OK {
            return s;
        }
    }
    i.init()
}

/// Inputs whose non-finite values are data, not a caller's error: (model name, input).
/// CccDetector's accelerations: a sensor that reads no number (a dropout, a broken cable)
/// is a sensor fault the detector names (`sensor_fault`, docs/detector.md "Sensor
/// faults"), so fmi2SetReal takes NaN and ±Inf there, and a saved state may hold them.
pub const NON_FINITE_TAKEN: &[(&str, &str)] = &[("CccDetector", "a1"), ("CccDetector", "a2")];

fn takes_non_finite(model: &str, v: &Var) -> bool {
    NON_FINITE_TAKEN.iter().any(|&(m, n)| m == model && n == v.name)
}

pub fn run_all(f: &Arc<Fmu>, all: &[Arc<Fmu>], opts: &Options) -> Vec<Case> {
    let h = f.md.step_size.unwrap_or(1e-3);
    let mut cx = Ctx { f, all, out: Vec::new(), h };
    let md = f.md.clone();
    let take = |n: usize| if opts.reduced { n.min(2) } else { n };

    // ---- fmi2Instantiate ----------------------------------------------------------
    let res = f.resources.clone();
    cx.instantiate_null(
        "wrong GUID",
        // SAFETY: a NUL-terminated name, wrong GUID and resource URI, and `cb`, which
        // outlives the call: within FMI 2.0's contract (a wrong GUID is refused, not
        // undefined).
        |a, cb, _| unsafe {
            (a.instantiate)(
                name_c("x").as_ptr(),
                CO_SIMULATION,
                c"{00000000-0000-0000-0000-000000000000}".as_ptr(),
                res.as_ptr(),
                cb,
                0,
                0,
            )
        },
        true,
    );
    cx.instantiate_null(
        "NULL GUID",
        // SAFETY: a NULL GUID, refused by the FMU before it reads it (a refusal of our
        // FMUs' contract, which this case tests); the other strings NUL-terminated, `cb`
        // alive.
        |a, cb, _| unsafe {
            (a.instantiate)(name_c("x").as_ptr(), CO_SIMULATION, std::ptr::null(), res.as_ptr(), cb, 0, 0)
        },
        true,
    );
    if !md.model_exchange {
        // (An FMU with a ModelExchange element takes it: `hostile::me`'s cases.)
        cx.instantiate_null(
            "fmi2ModelExchange requested",
            // SAFETY: NUL-terminated strings and `cb`, alive during the call; the fmuType is
            // refused.
            |a, cb, g| unsafe {
                (a.instantiate)(name_c("x").as_ptr(), MODEL_EXCHANGE, g.as_ptr(), res.as_ptr(), cb, 0, 0)
            },
            true,
        );
    }
    cx.instantiate_null(
        "fmuType = 7",
        // SAFETY: NUL-terminated strings and `cb`, alive during the call; the fmuType is
        // refused.
        |a, cb, g| unsafe { (a.instantiate)(name_c("x").as_ptr(), 7, g.as_ptr(), res.as_ptr(), cb, 0, 0) },
        true,
    );
    cx.instantiate_null(
        "NULL callback struct",
        // SAFETY: a NULL callback struct, refused before it is read (our FMUs' contract,
        // tested here); the strings NUL-terminated.
        |a, _, g| unsafe {
            (a.instantiate)(name_c("x").as_ptr(), CO_SIMULATION, g.as_ptr(), res.as_ptr(), std::ptr::null(), 0, 0)
        },
        false,
    );
    cx.instantiate_null(
        "partial callbacks: logger NULL",
        |a, cb, g| {
            let mut c = *cb;
            c.logger = None;
            // SAFETY: NUL-terminated strings and callbacks `c` without a logger, alive
            // during the call; the FMU refuses them without reading further.
            unsafe { (a.instantiate)(name_c("x").as_ptr(), CO_SIMULATION, g.as_ptr(), res.as_ptr(), &c, 0, 0) }
        },
        false,
    );
    cx.instantiate_null(
        "NULL instanceName",
        // SAFETY: a NULL instanceName, refused before it is read (our FMUs' contract,
        // tested here); the other strings NUL-terminated, `cb` alive.
        |a, cb, g| unsafe { (a.instantiate)(std::ptr::null(), CO_SIMULATION, g.as_ptr(), res.as_ptr(), cb, 0, 0) },
        true,
    );
    cx.instantiate_null(
        "empty instanceName",
        // SAFETY: NUL-terminated strings (the name empty) and `cb`, alive during the call.
        |a, cb, g| unsafe { (a.instantiate)(name_c("").as_ptr(), CO_SIMULATION, g.as_ptr(), res.as_ptr(), cb, 0, 0) },
        true,
    );
    {
        // Partial callbacks with a logger: this FMU declares canNotUseMemoryManagementFunctions,
        // so missing allocate/free are acceptable; the instance must then work.
        let rec = Box::new(Recorder { keep_all: true, ..Default::default() });
        let mut cb = Fmu::callbacks(&rec);
        cb.allocate = None;
        cb.free = None;
        // SAFETY: NUL-terminated name and GUID, no resource location, and callbacks `cb`
        // (with `rec`) that live until the instance is freed below.
        let c = unsafe {
            (f.api.instantiate)(
                name_c("partial").as_ptr(),
                CO_SIMULATION,
                f.guid_c.as_ptr(),
                std::ptr::null(),
                &cb,
                0,
                0,
            )
        };
        let (status, pass, message) = if c.is_null() {
            (
                "NULL".to_string(),
                rec.error_count() > 0,
                rec.since(0).last().map(|m| m.text.clone()).unwrap_or_else(|| "(nothing logged)".into()),
            )
        } else {
            let i = Inst { fmu: f.clone(), c, rec, cb: Box::new(cb) };
            let r = cx.usable(&i, Phase::Instantiated);
            (
                "an instance".to_string(),
                r.is_ok(),
                r.err().unwrap_or_else(|| "(accepted: canNotUseMemoryManagementFunctions; it runs)".into()),
            )
        };
        cx.push(
            "partial callbacks: allocateMemory, freeMemory NULL, resourceLocation NULL".into(),
            "null-or-works",
            status,
            message,
            pass,
        );
    }

    // ---- inputs: NaN, ±Inf --------------------------------------------------------
    let reals: Vec<Var> = md.vars.iter().filter(|v| v.ty == Ty::Real).cloned().collect();
    for v in reals.iter().filter(|v| v.is_input()).take(take(usize::MAX)) {
        for (label, x) in [("NaN", f64::NAN), ("+Inf", f64::INFINITY), ("-Inf", f64::NEG_INFINITY)] {
            if takes_non_finite(&md.model_name, v) {
                // Taken: fmi2OK, and the instance steps on with finite outputs.
                let h = cx.h;
                cx.ok(
                    format!("input {} = {label} between steps (a sensor's sample: taken)", v.name),
                    Phase::Started,
                    |i| {
                        let s = i.set_real(&[v.vr], &[x]);
                        if s != OK {
                            return Err(format!(
                                "fmi2SetReal: {} {}",
                                status_name(s),
                                i.error_since(0).unwrap_or_default()
                            ));
                        }
                        let out = run_outputs(i, 1, h)?;
                        match out.iter().map(|b| f64::from_bits(*b)).find(|y| !y.is_finite()) {
                            Some(y) => Err(format!("an output is {y} after stepping on")),
                            None => Ok(()),
                        }
                    },
                );
            } else {
                cx.error(format!("input {} = {label} between steps", v.name), Phase::Started, |i| {
                    i.set_real(&[v.vr], &[x])
                });
            }
        }
    }
    for v in reals.iter().filter(|v| v.is_parameter() && v.settable_before_init()).take(take(usize::MAX)) {
        cx.error(format!("parameter {} = NaN before initialisation", v.name), Phase::Instantiated, |i| {
            i.set_real(&[v.vr], &[f64::NAN])
        });
    }

    // ---- every out-of-range value (min/max of the model description) --------------
    let ranged: Vec<Var> = md
        .vars
        .iter()
        .filter(|v| {
            matches!(v.ty, Ty::Real | Ty::Integer) && v.settable_before_init() && (v.min.is_some() || v.max.is_some())
        })
        .cloned()
        .collect();
    for v in ranged.iter().take(take(usize::MAX)) {
        if let Some(x) = below(v) {
            cx.error(format!("{} = {x} (below min {})", v.name, v.min.unwrap()), Phase::Instantiated, |i| {
                set_num(i, v, x)
            });
        }
        if let Some(x) = above(v) {
            cx.error(format!("{} = {x} (above max {})", v.name, v.max.unwrap()), Phase::Instantiated, |i| {
                set_num(i, v, x)
            });
        }
    }
    // At the bounds (stiffness 0, mass 0, …): in range for the XML; the model may
    // refuse them at initialisation, with a message.
    for v in ranged.iter().filter(|v| v.is_parameter()).take(take(usize::MAX)) {
        for (label, b) in [("min", v.min), ("max", v.max)] {
            if let Some(x) = b {
                cx.error_or_ok(format!("{} = {x} (its {label}), then initialise", v.name), Phase::Instantiated, |i| {
                    set_then_init(i, &[(v, x)])
                });
            }
        }
    }
    // Pairs X_min / X_max: min ≥ max must be refused.
    for lo in md
        .vars
        .iter()
        .filter(|v| v.is_parameter() && v.name.ends_with("_min") && matches!(v.ty, Ty::Real | Ty::Integer))
    {
        let hi_name = format!("{}_max", &lo.name[..lo.name.len() - 4]);
        if let Some(hi) = md.var(&hi_name) {
            let x = hi.start_f64().unwrap_or(1.0);
            cx.error(format!("{} = {} = {x} (min ≥ max)", lo.name, hi.name), Phase::Instantiated, |i| {
                set_then_init(i, &[(lo, x), (hi, x)])
            });
            let y = lo.start_f64().unwrap_or(1.0);
            cx.error(format!("{} = {x} > {} = {y} (swapped)", lo.name, hi.name), Phase::Instantiated, |i| {
                set_then_init(i, &[(lo, x), (hi, y)])
            });
        }
    }

    // ---- parameters after initialisation ------------------------------------------
    for v in md.vars.iter().filter(|v| v.is_parameter() && !v.tunable() && v.ty != Ty::String).take(take(usize::MAX)) {
        cx.error(format!("fixed parameter {} set after initialisation", v.name), Phase::Started, |i| match v.ty {
            Ty::Real => i.set_real(&[v.vr], &[v.start_f64().unwrap_or(0.0)]),
            Ty::Integer => i.set_integer(&[v.vr], &[v.start_i32().unwrap_or(0)]),
            _ => i.set_boolean(&[v.vr], &[v.start_bool().unwrap_or(false) as i32]),
        });
    }
    for v in md.vars.iter().filter(|v| v.tunable() && v.ty == Ty::Real) {
        let mid = match (v.min, v.max) {
            (Some(a), Some(b)) => 0.5 * (a + b),
            _ => v.start_f64().unwrap_or(0.0),
        };
        cx.ok(format!("tunable {} = {mid} between steps (control)", v.name), Phase::Started, |i| {
            let s = i.set_real(&[v.vr], &[mid]);
            if s != OK {
                return Err(format!("{} {}", status_name(s), i.error_since(0).unwrap_or_default()));
            }
            cx_steps(i, h)
        });
        if let Some(x) = above(v) {
            cx.error(format!("tunable {} = {x} between steps (above max)", v.name), Phase::Started, |i| {
                i.set_real(&[v.vr], &[x])
            });
        }
        if let Some(x) = below(v) {
            cx.error(format!("tunable {} = {x} between steps (below min)", v.name), Phase::Started, |i| {
                i.set_real(&[v.vr], &[x])
            });
        }
    }

    // ---- value references ----------------------------------------------------------
    let unknown = md.unknown_vr();
    for vr in [unknown, u32::MAX] {
        cx.error(format!("fmi2GetReal of unknown vr {vr}"), Phase::Started, |i| i.get_real(&[vr]).0);
        cx.error(format!("fmi2SetReal of unknown vr {vr}"), Phase::Started, |i| i.set_real(&[vr], &[0.0]));
        cx.error(format!("fmi2GetInteger of unknown vr {vr}"), Phase::Started, |i| i.get_integer(&[vr]).0);
        cx.error(format!("fmi2SetInteger of unknown vr {vr}"), Phase::Instantiated, |i| i.set_integer(&[vr], &[0]));
        cx.error(format!("fmi2GetBoolean of unknown vr {vr}"), Phase::Started, |i| i.get_boolean(&[vr]).0);
        cx.error(format!("fmi2SetBoolean of unknown vr {vr}"), Phase::Instantiated, |i| i.set_boolean(&[vr], &[0]));
    }
    if let Some(r) = md.vars.iter().find(|v| v.ty == Ty::Real && v.is_input()) {
        let vr = r.vr;
        cx.error(format!("fmi2SetInteger on Real {}", r.name), Phase::Started, |i| i.set_integer(&[vr], &[1]));
        cx.error(format!("fmi2SetReal of [{}, unknown]: all-or-nothing", r.name), Phase::Started, |i| {
            i.set_real(&[vr, unknown], &[1.0, 1.0])
        });
    }
    if let Some(o) = md.vars.iter().find(|v| v.is_output()) {
        let vr = o.vr;
        cx.error(format!("fmi2SetReal on output {}", o.name), Phase::Started, |i| i.set_real(&[vr], &[1.0]));
    }
    // SAFETY: `i.c` is live; a NULL `vr` with nvr = 3 is outside FMI 2.0's contract, and
    // what this case tests is that the FMU refuses it before reading (our FMUs' export
    // contract); `out` has room for 3.
    cx.error("fmi2GetReal with vr NULL, nvr = 3", Phase::Started, |i| unsafe {
        let mut out = [0.0; 3];
        (i.api().get_real)(i.c, std::ptr::null(), 3, out.as_mut_ptr())
    });
    // SAFETY: `i.c` is live; a NULL value array with nvr = 1 is refused before it is read
    // (our FMUs' export contract, tested here); `vr` is one element.
    cx.error("fmi2SetReal with value NULL, nvr = 1", Phase::Started, |i| unsafe {
        (i.api().set_real)(i.c, [0u32].as_ptr(), 1, std::ptr::null())
    });
    // SAFETY: `i.c` is live; `cat` holds one NUL-terminated name.
    cx.error("fmi2SetDebugLogging with an unknown category", Phase::Started, |i| unsafe {
        let cat = [c"noSuchCategory".as_ptr()];
        (i.api().set_debug_logging)(i.c, 1, 1, cat.as_ptr())
    });

    // ---- fmi2DoStep ----------------------------------------------------------------
    for (label, hh) in [("h < 0", -h), ("h = NaN", f64::NAN), ("h = +Inf", f64::INFINITY), ("h = 1e300", 1e300)] {
        cx.error(format!("fmi2DoStep with {label}"), Phase::Started, |i| i.step(0.0, hh));
    }
    // A step of zero length (event iteration in some masters) is allowed and moves
    // nothing: the same time, the same outputs, bit for bit.
    for (label, hh) in [("h = 0", 0.0), ("h = -0", -0.0)] {
        cx.ok(format!("fmi2DoStep with {label} mid-run: fmi2OK, nothing changes"), Phase::Started, |i| {
            cx_steps(i, h)?;
            let t = i.last_time().ok_or("no time")?;
            let outs = i.fmu.md.real_outputs();
            let before: Vec<u64> = i.get_real(&outs).1.iter().map(|x| x.to_bits()).collect();
            if i.step(t, hh) != OK {
                return Err(format!("fmi2DoStep(t, {hh}): {}", i.error_since(0).unwrap_or_default()));
            }
            let after: Vec<u64> = i.get_real(&outs).1.iter().map(|x| x.to_bits()).collect();
            if before != after {
                return Err("outputs changed".into());
            }
            if i.step(t, h) != OK {
                return Err(format!("the next step from the same t = {t}: {}", i.error_since(0).unwrap_or_default()));
            }
            Ok(())
        });
    }
    for (label, t) in
        [("t = 1 s ahead", 1.0), ("t = -h (behind)", -h), ("t = NaN", f64::NAN), ("t = +Inf", f64::INFINITY)]
    {
        cx.error(format!("fmi2DoStep with a current time that does not match: {label}"), Phase::Started, |i| {
            i.step(t, h)
        });
    }
    cx.error_or_ok("fmi2DoStep with h = 5e-324 (denormal)", Phase::Started, |i| i.step(0.0, 5e-324));
    cx.error("fmi2DoStep before initialisation", Phase::Instantiated, |i| i.step(0.0, h));
    cx.error("fmi2DoStep in initialisation mode", Phase::Instantiated, |i| {
        i.setup(0.0);
        i.enter();
        let s = i.step(0.0, h);
        i.exit();
        // SAFETY: `i.c` is the case's live instance.
        unsafe { (i.api().reset)(i.c) };
        s
    });
    cx.error("fmi2DoStep after fmi2Terminate", Phase::Started, |i| {
        i.step(0.0, h);
        // SAFETY: `i.c` is the case's live instance.
        unsafe { (i.api().terminate)(i.c) };
        i.step(h, h)
    });
    cx.error("fmi2SetupExperiment after initialisation", Phase::Started, |i| i.setup(0.0));
    cx.error("fmi2SetupExperiment with startTime = NaN", Phase::Instantiated, |i| i.setup(f64::NAN));
    cx.error("fmi2ExitInitializationMode without fmi2EnterInitializationMode", Phase::Instantiated, |i| i.exit());
    // SAFETY: `i.c` is the case's live instance.
    cx.error("fmi2CancelStep (no asynchronous step)", Phase::Started, |i| unsafe { (i.api().cancel_step)(i.c) });

    // ---- FMU states ----------------------------------------------------------------
    if md.can_get_set_state {
        fmu_state_cases(&mut cx, h);
    }
    if md.can_serialize {
        deserialize_cases(&mut cx, h, opts);
    }

    // ---- speed (an input named V) --------------------------------------------------
    if let Some(v) = md.var("V").filter(|v| v.is_input() && v.ty == Ty::Real).cloned() {
        cx.error("V = -1 m/s between steps", Phase::Started, |i| i.set_real(&[v.vr], &[-1.0]));
        cx.error("V = -1e-300 m/s between steps", Phase::Started, |i| i.set_real(&[v.vr], &[-1e-300]));
        cx.error("V = -1 m/s before initialisation", Phase::Instantiated, |i| i.set_real(&[v.vr], &[-1.0]));
        cx.error_or_ok("V = 0 (standing) from the start", Phase::Instantiated, |i| set_then_init(i, &[(&v, 0.0)]));
        cx.error_or_ok("V = -0.0 between steps", Phase::Started, |i| i.set_real(&[v.vr], &[-0.0]));
        let vmax = v.max.unwrap_or(100.0);
        let x_vr = md.var("x").filter(|x| x.is_output()).map(|x| x.vr);
        cx.ok(
            format!("V jumping mid-run: start → {vmax} → 0 → {vmax} → start, 0.5 s each"),
            Phase::Started,
            |i| {
                let start = v.start_f64().unwrap_or(10.0);
                let mut last_x = f64::NEG_INFINITY;
                for speed in [start, vmax, 0.0, vmax, 0.0, start] {
                    let s = i.set_real(&[v.vr], &[speed]);
                    if s != OK {
                        return Err(format!("set V = {speed}: {}", status_name(s)));
                    }
                    for _ in 0..(0.5 / h) as usize {
                        let t = i.last_time().ok_or("no time")?;
                        if i.step(t, h) != OK {
                            return Err(format!("step at V = {speed}: {}", i.error_since(0).unwrap_or_default()));
                        }
                    }
                    let (s, o) = i.get_real(&md.real_outputs());
                    if s != OK || !o.iter().all(|x| x.is_finite()) {
                        return Err(format!("outputs at V = {speed}: {o:?}"));
                    }
                    if let Some(x) = x_vr {
                        let x = i.get_real(&[x]).1[0];
                        if x < last_x {
                            return Err(format!("distance went back: {x} < {last_x}"));
                        }
                        last_x = x;
                    }
                }
                Ok(())
            },
        );
    }
    // A detector window shorter than the wheelbase lag (names of docs/model.md, "The variable contract").
    if let (Some(win), Some(wb), Some(v)) = (md.var("window"), md.var("wheelbase"), md.var("V")) {
        let lag = wb.start_f64().unwrap_or(2.5) / v.start_f64().unwrap_or(38.0);
        let (win, x) = (win.clone(), lag / 4.0);
        cx.error_or_ok(
            format!("window = {x:.4} s, shorter than the lag 2a_b/V = {lag:.4} s"),
            Phase::Instantiated,
            |i| set_then_init(i, &[(&win, x)]),
        );
    }
    step_schedules(&mut cx);
    let _ = cx.all;
    cx.out
}

/// The step arithmetic of other masters, for an FMU with the detector's
/// names: 12 s of a test signal at V = 137 km/h in each schedule; none may give an
/// error, and once a window is valid no later step may reset `valid`.
fn step_schedules(cx: &mut Ctx) {
    let md = cx.f.md.clone();
    let (Some(a1), Some(a2), Some(valid)) = (md.var("a1"), md.var("a2"), md.var("valid")) else { return };
    let (a1, a2, valid) = (a1.vr, a2.vr, valid.vr);
    // Deterministic jitter of relative size 1e-9.
    let jitter = |k: usize| {
        1.0 + 1e-9 * (((k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0
    };
    let stop = 12.0;
    type Schedule = (&'static str, Box<dyn Fn(usize, f64) -> f64>);
    let schedules: Vec<Schedule> = vec![
        ("t += 1e-3, last step clipped to the stop time (OMSimulator)", Box::new(|_, _| 1e-3)),
        ("1e-3 with relative jitter 1e-9 on every step", Box::new(move |k, _| 1e-3 * jitter(k))),
        ("h = 1/8192: four steps per 2048 Hz sample", Box::new(|_, _| 1.0 / 8192.0)),
        (
            "1/2048, then 1e-3 from 4 s, then 5e-3 from 8 s",
            Box::new(|_, t| {
                if t < 4.0 {
                    1.0 / 2048.0
                } else if t < 8.0 {
                    1e-3
                } else {
                    5e-3
                }
            }),
        ),
        (
            "1/2048 with a step of 1e-15 s and one of 0 every 100",
            Box::new(|k, _| match k % 100 {
                50 => 1e-15,
                51 => 0.0,
                _ => 1.0 / 2048.0,
            }),
        ),
        ("steps of 0.25 s: 512 samples each", Box::new(|_, _| 0.25)),
    ];
    for (label, sched) in schedules {
        cx.ok(format!("step schedule: {label}"), Phase::Started, |i| {
            let mut t = 0.0;
            let mut k = 0;
            let mut was_valid = false;
            while t < stop {
                let h = sched(k, t).min(stop - t);
                let x = 2.0 * std::f64::consts::PI * t;
                let s = (3.0 * x).sin() + 0.5 * (7.3 * x).sin() + 0.3 * (1.7 * x).cos();
                let d = 2.5 / 38.05;
                let xd = 2.0 * std::f64::consts::PI * (t - d);
                let s2 = (3.0 * xd).sin() + 0.5 * (7.3 * xd).sin() + 0.3 * (1.7 * xd).cos();
                if i.set_real(&[a1, a2], &[s, s2]) != OK {
                    return Err(format!("set at t = {t}: {}", i.error_since(0).unwrap_or_default()));
                }
                if i.step(t, h) != OK {
                    return Err(format!("fmi2DoStep({t}, {h}): {}", i.error_since(0).unwrap_or_default()));
                }
                t += h;
                k += 1;
                let v = i.get_boolean(&[valid]).1[0] != 0;
                if was_valid && !v {
                    return Err(format!("valid went false at t = {t} s after a valid window"));
                }
                was_valid |= v;
            }
            if !was_valid {
                return Err("no valid window in 12 s".into());
            }
            Ok(())
        });
    }
}

fn cx_steps(i: &Inst, h: f64) -> Result<(), String> {
    for _ in 0..64 {
        let t = i.last_time().ok_or("no time")?;
        let s = i.step(t, h);
        if s != OK {
            return Err(format!("fmi2DoStep: {} {}", status_name(s), i.error_since(0).unwrap_or_default()));
        }
    }
    Ok(())
}

/// Outputs after `n` steps from the instance's current time.
fn run_outputs(i: &Inst, n: usize, h: f64) -> Result<Vec<u64>, String> {
    cx_steps(i, h).and_then(|_| {
        for _ in 0..n {
            let t = i.last_time().ok_or("no time")?;
            if i.step(t, h) != OK {
                return Err("step failed".into());
            }
        }
        let (s, v) = i.get_real(&i.fmu.md.real_outputs());
        if s != OK {
            return Err("get failed".into());
        }
        Ok(v.iter().map(|x| x.to_bits()).collect())
    })
}

fn fmu_state_cases(cx: &mut Ctx, h: f64) {
    let f = cx.f.clone();
    let other = f.instantiate("other", true).unwrap();
    assert_eq!(other.init(), OK);
    let (_, foreign) = other.get_state();
    cx.error("fmi2SetFMUstate with a state of another instance", Phase::Started, |i| i.set_state(foreign));
    // SAFETY: `i.c` is live; `foreign` is a state of another instance, which the FMU
    // refuses by its address without dereferencing it (our FMUs' contract, tested here);
    // `n` is valid for one write.
    cx.error("fmi2SerializedFMUstateSize of another instance's state", Phase::Started, |i| unsafe {
        let mut n = 0;
        (i.api().serialized_size)(i.c, foreign, &mut n)
    });
    cx.error("fmi2FreeFMUstate of another instance's state", Phase::Started, |i| i.free_state(foreign));
    // SAFETY: `i.c` is live; `st` is valid for one read and write, and holds another
    // instance's state, which the FMU refuses by address.
    cx.error("fmi2GetFMUstate into another instance's *state", Phase::Started, |i| unsafe {
        let mut st = foreign;
        (i.api().get_fmu_state)(i.c, &mut st)
    });
    // Another FMU: a renamed copy of this binary (an independent library) and every
    // other FMU of the folder.
    let mut others: Vec<(String, Arc<Fmu>)> = Vec::new();
    if let Ok(copy) = crate::fmu::load(&crate::fmu::fmu_dir().join(format!("{}.fmu", f.name)), Some("HostileCaseCopy"))
    {
        others.push(("a second copy of the library".into(), Arc::new(copy)));
    }
    for g in cx.all.iter().filter(|g| g.name != f.name) {
        others.push((g.name.clone(), g.clone()));
    }
    let mut keep = Vec::new();
    for (label, g) in others {
        let gi = g.instantiate("foreign", true).unwrap();
        assert_eq!(gi.init(), OK);
        let (_, st) = gi.get_state();
        let (_, blob) = gi.serialize(st);
        cx.error(format!("fmi2SetFMUstate with a state of another FMU ({label})"), Phase::Started, |i| i.set_state(st));
        if g.name != f.name {
            cx.error(format!("fmi2DeSerializeFMUstate of {label}'s serialised state"), Phase::Started, |i| {
                i.deserialize(&blob).0
            });
        }
        keep.push(gi);
    }
    cx.error("fmi2SetFMUstate(NULL)", Phase::Started, |i| i.set_state(std::ptr::null_mut()));
    cx.error("fmi2SetFMUstate with a freed state", Phase::Started, |i| {
        let (_, st) = i.get_state();
        i.free_state(st);
        i.set_state(st)
    });
    cx.error("fmi2FreeFMUstate twice", Phase::Started, |i| {
        let (_, st) = i.get_state();
        i.free_state(st);
        i.free_state(st)
    });
    // SAFETY: `i.c` is live; the NULL out-pointer is refused, never written (our FMUs'
    // contract, tested here).
    cx.error("fmi2GetFMUstate(NULL pointer)", Phase::Started, |i| unsafe {
        (i.api().get_fmu_state)(i.c, std::ptr::null_mut())
    });
    // SAFETY: `i.c` is live and `st` its state; `n` is valid for one write, `buf` has `n`
    // bytes of which the call may write `n - 1` (it refuses instead).
    cx.error("fmi2SerializeFMUstate into a buffer one byte short", Phase::Started, |i| unsafe {
        let (_, st) = i.get_state();
        let mut n = 0;
        (i.api().serialized_size)(i.c, st, &mut n);
        let mut buf = vec![0u8; n];
        (i.api().serialize)(i.c, st, buf.as_mut_ptr(), n - 1)
    });
    cx.ok("fmi2GetFMUstate / step / fmi2SetFMUstate replays bit-identically (control)", Phase::Started, |i| {
        let (_, st) = i.get_state();
        let a = run_outputs(i, 100, h)?;
        if i.set_state(st) != OK {
            return Err("set failed".into());
        }
        let b = run_outputs(i, 100, h)?;
        (a == b).then_some(()).ok_or_else(|| "replay differs".into())
    });
    cx.ok("serialise, deserialise into a new instance, replay bit-identically (control)", Phase::Started, |i| {
        cx_steps(i, h)?;
        let (_, st) = i.get_state();
        let (_, blob) = i.serialize(st);
        let j = f.instantiate("copy", true).unwrap();
        if j.init() != OK {
            return Err("init".into());
        }
        let (s, st2) = j.deserialize(&blob);
        if s != OK || j.set_state(st2) != OK {
            return Err(format!("deserialise/set: {}", j.error_since(0).unwrap_or_default()));
        }
        let a = run_outputs(i, 100, h)?;
        let b = run_outputs(&j, 100, h)?;
        (a == b).then_some(()).ok_or_else(|| "replay differs".into())
    });
    drop(keep);
    other.free_state(foreign);
}

fn good_blob(cx: &Ctx, h: f64) -> Vec<u8> {
    let i = cx.inst(Phase::Started);
    for k in 0..50 {
        i.step(k as f64 * h, h);
    }
    let (_, st) = i.get_state();
    let (s, b) = i.serialize(st);
    assert_eq!(s, OK);
    b
}

fn deserialize_cases(cx: &mut Ctx, h: f64, opts: &Options) {
    let good = good_blob(cx, h);
    let env = serial::open(&good).expect("the documented envelope");
    let n = good.len();
    // Truncated at every length, every single-byte change: one row each, all must fail.
    // Every length / position up to 2048 of them; for larger states the first 1024
    // and 1024 spread over the rest (the test would be quadratic otherwise).
    let limit = if opts.reduced { 64 } else { 2048 };
    let positions: Vec<usize> = if n <= limit {
        (0..n).collect()
    } else {
        (0..limit / 2).chain((0..limit / 2).map(|k| limit / 2 + k * (n - limit / 2) / (limit / 2))).collect()
    };
    let every = if positions.len() == n { "every" } else { "sampled" };
    for (label, blobs) in [
        (
            format!("truncated ({every} prefix length of 0 … {})", n - 1),
            positions.iter().map(|&k| good[..k].to_vec()).collect::<Vec<_>>(),
        ),
        (
            format!("one byte changed ({every} position of {n}, xor 0x5a)"),
            positions
                .iter()
                .map(|&k| {
                    let mut b = good.clone();
                    b[k] ^= 0x5a;
                    b
                })
                .collect(),
        ),
        ("random bytes (200 blobs, 0 … 2n bytes)".to_string(), {
            let mut r = Rng::new(7);
            (0..if opts.reduced { 20 } else { 200 })
                .map(|_| {
                    let len = r.below(2 * n);
                    r.bytes(len)
                })
                .collect()
        }),
        ("random bytes behind a valid magic number".to_string(), {
            let mut r = Rng::new(8);
            (0..if opts.reduced { 20 } else { 200 })
                .map(|_| {
                    let mut b = serial::MAGIC.to_vec();
                    let len = r.below(2 * n);
                    b.extend(r.bytes(len));
                    b
                })
                .collect()
        }),
    ] {
        let i = cx.inst(Phase::Started);
        let mut worst: Option<String> = None;
        let mut first_msg = None;
        for b in &blobs {
            let n0 = i.rec.len();
            let (s, _) = i.deserialize(b);
            let m = i.error_since(n0);
            if first_msg.is_none() {
                first_msg = m.clone();
            }
            if s != ERROR || m.is_none() {
                worst = Some(format!("{} bytes: {} {}", b.len(), status_name(s), m.unwrap_or_default()));
                break;
            }
        }
        let usable = cx.steps_finite(&i, 16);
        let pass = worst.is_none() && usable.is_ok();
        let msg = worst
            .unwrap_or_else(|| format!("{} blobs, all fmi2Error; e.g. {}", blobs.len(), first_msg.unwrap_or_default()));
        cx.push(format!("fmi2DeSerializeFMUstate: {label}"), "error", "fmi2Error".into(), msg, pass);
    }
    // Hand-edited payloads, re-sealed with a correct checksum.
    let p = env.payload.clone();
    let (offs, model_flag) = serial::value_offsets(&p).expect("payload layout");
    let mut edits: Vec<(String, Vec<u8>)> = Vec::new();
    let mut e = |label: &str, f: &dyn Fn(&mut serial::Envelope)| {
        let mut x = env.clone();
        f(&mut x);
        edits.push((label.to_string(), serial::seal(&x)));
    };
    e("time := NaN", &|x| x.payload[serial::P_TIME..serial::P_TIME + 8].copy_from_slice(&f64::NAN.to_le_bytes()));
    e("time := +Inf", &|x| x.payload[serial::P_TIME..serial::P_TIME + 8].copy_from_slice(&f64::INFINITY.to_le_bytes()));
    e("instance state := 7 (Fatal)", &|x| x.payload[serial::P_STATE] = 7);
    e("instance state := 42 (unknown)", &|x| x.payload[serial::P_STATE] = 42);
    e("stop-time flag := 2", &|x| x.payload[serial::P_HAS_STOP] = 2);
    e("variable count + 1", &|x| {
        let n = u32::from_le_bytes(x.payload[serial::P_N..serial::P_N + 4].try_into().unwrap()) + 1;
        x.payload[serial::P_N..serial::P_N + 4].copy_from_slice(&n.to_le_bytes());
    });
    e("first value's type tag changed", &|x| x.payload[offs[0]] = (x.payload[offs[0]] + 1) % 4);
    e("first value's type tag := 9", &|x| x.payload[offs[0]] = 9);
    e("model flag := 2", &|x| x.payload[model_flag] = 2);
    e("model flag := 0 (no model data) in state StepComplete", &|x| {
        x.payload.truncate(model_flag + 1);
        x.payload[model_flag] = 0;
    });
    e("model data one byte short", &|x| {
        let at = model_flag + 1;
        let len = u64::from_le_bytes(x.payload[at..at + 8].try_into().unwrap());
        x.payload[at..at + 8].copy_from_slice(&(len - 1).to_le_bytes());
        x.payload.remove(at + 8);
    });
    e("model data: first f64 := NaN", &|x| {
        let at = model_flag + 1 + 8 + 4;
        if x.payload.len() >= at + 8 {
            x.payload[at..at + 8].copy_from_slice(&f64::NAN.to_le_bytes());
        }
    });
    e("one byte appended to the payload", &|x| x.payload.push(0));
    e("format version := 2", &|x| x.version = 2);
    e("GUID of another FMU, re-sealed", &|x| x.guid = "{00000000-0000-0000-0000-000000000000}".into());
    // A parameter out of its range, a Real value := NaN.
    let md = cx.f.md.clone();
    let idx_of = |vr: u32| md.vars.iter().position(|v| v.vr == vr);
    if let Some(v) = md.vars.iter().find(|v| v.is_parameter() && v.ty == Ty::Real && v.min.is_some()) {
        if let Some(k) = idx_of(v.vr) {
            let at = offs[k] + 1;
            let x = below(v).unwrap();
            e(&format!("parameter {} := {x} (below min)", v.name), &|e| {
                e.payload[at..at + 8].copy_from_slice(&x.to_le_bytes())
            });
        }
    }
    if let Some(v) = md.vars.iter().find(|v| v.is_input() && v.ty == Ty::Real && !takes_non_finite(&md.model_name, v)) {
        if let Some(k) = idx_of(v.vr) {
            let at = offs[k] + 1;
            e(&format!("input {} := NaN", v.name), &|e| e.payload[at..at + 8].copy_from_slice(&f64::NAN.to_le_bytes()));
        }
    }
    for (label, blob) in edits {
        cx.error(format!("fmi2DeSerializeFMUstate, hand-edited and re-sealed: {label}"), Phase::Started, |i| {
            let (s, st) = i.deserialize(&blob);
            if s == OK {
                // Accepted: it must at least be a usable state.
                i.set_state(st);
            }
            s
        });
    }
    let resealed = serial::seal(&env);
    cx.ok("fmi2DeSerializeFMUstate of the re-sealed unchanged bytes (control)", Phase::Started, |i| {
        let (s, st) = i.deserialize(&resealed);
        if s != OK || i.set_state(st) != OK {
            return Err(i.error_since(0).unwrap_or_default());
        }
        cx_steps(i, h)
    });
}
