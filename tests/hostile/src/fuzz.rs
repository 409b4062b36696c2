//! The hostile caller: random call sequences with random arguments over every FMI 2.0
//! common and Co-Simulation function, driven by the model description.
//!
//! Each sequence is reproducible from `(seed, index)`. Checked after every call:
//! - the process survives (a crash kills the test) and no call hangs (a watchdog
//!   aborts with the sequence's seed when no call returns for [`Config::hang`]);
//! - the status is a valid `fmi2Status` of a synchronous slave (0–4);
//! - `fmi2Error`/`fmi2Fatal` come with a logged message of that severity, and
//!   `fmi2Warning`/`fmi2Discard` with a message of at least warning severity (calls
//!   on a NULL component are exempt: there is no logger to call);
//! - after `fmi2OK` from `fmi2GetReal` every value is finite, and after an OK
//!   `fmi2DoStep` every Real output is finite.
//!
//! Two kinds of sequence: *fresh* ones instantiate (sometimes with bad arguments)
//! and start in Instantiated; *warm* ones reuse a pooled instance, restored with
//! `fmi2SetFMUstate` to a state just after initialisation, so most of the budget is
//! spent on the step-complete calls rather than on rebuilding the model.

use crate::fmu::*;
use crate::md::{Ty, Var};
use crate::rng::Rng;
use std::ffi::{c_char, CString};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Clone, Debug)]
pub struct Config {
    pub sequences: usize,
    pub max_calls: usize,
    pub seed: u64,
    /// A single call slower than this is reported (not a hang, but suspicious).
    pub slow_call: Duration,
    /// Fraction of fresh sequences (the rest are warm).
    pub fresh: f64,
}

impl Config {
    /// `HOSTILE_SEQUENCES`, `HOSTILE_SEED`, `HOSTILE_MAX_CALLS` override the defaults.
    pub fn from_env(default_sequences: usize) -> Self {
        let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<u64>().ok());
        Config {
            sequences: env("HOSTILE_SEQUENCES").map_or(default_sequences, |v| v as usize),
            max_calls: env("HOSTILE_MAX_CALLS").map_or(40, |v| v as usize),
            seed: env("HOSTILE_SEED").unwrap_or(0x5eed_2026),
            slow_call: Duration::from_secs(10),
            fresh: 0.1,
        }
    }
}

#[derive(Default, Debug)]
pub struct Report {
    pub sequences: usize,
    pub fresh_sequences: usize,
    pub calls: u64,
    /// Returned statuses: OK, Warning, Discard, Error, Fatal, Pending/invalid.
    pub statuses: [u64; 6],
    pub refused_instantiations: u64,
    pub steps_ok: u64,
    pub violations: Vec<String>,
    pub slowest: (Duration, String),
    pub per_fmu: std::collections::BTreeMap<String, usize>,
    pub elapsed: Duration,
    /// Time and count per function.
    pub per_function: std::collections::BTreeMap<String, (Duration, u64)>,
}

impl Report {
    pub fn profile(&self) -> String {
        let mut v: Vec<_> = self.per_function.iter().collect();
        v.sort_by_key(|a| std::cmp::Reverse(a.1 .0));
        v.iter().map(|(f, (d, n))| format!("  {f}: {n} calls, {:.2} s", d.as_secs_f64())).collect::<Vec<_>>().join("\n")
    }

    pub fn summary(&self) -> String {
        let s = &self.statuses;
        format!(
            "{} sequences ({} fresh, {} warm) over {:?}, {} calls in {:.1} s: OK {}, Warning {}, Discard {}, Error {}, Fatal {}, invalid {}; {} refused instantiations, {} successful steps; slowest call {:.0} ms ({}); {} violations",
            self.sequences,
            self.fresh_sequences,
            self.sequences - self.fresh_sequences,
            self.per_fmu,
            self.calls,
            self.elapsed.as_secs_f64(),
            s[0],
            s[1],
            s[2],
            s[3],
            s[4],
            s[5],
            self.refused_instantiations,
            self.steps_ok,
            self.slowest.0.as_secs_f64() * 1e3,
            self.slowest.1,
            self.violations.len()
        )
    }
}

/// Another instance's (or another FMU's) state and serialised bytes.
struct Donor {
    _inst: Inst,
    state: State,
    blob: Vec<u8>,
}

/// A pooled, initialised instance and its state just after initialisation.
struct Warm {
    inst: Inst,
    start: State,
}

fn make_donor(f: &Arc<Fmu>) -> Option<Donor> {
    let i = f.instantiate("donor", false)?;
    if i.init() != OK {
        return None;
    }
    let h = f.md.step_size.unwrap_or(1e-3);
    for k in 0..8 {
        i.step(k as f64 * h, h);
    }
    let (_, state) = i.get_state();
    let (_, blob) = i.serialize(state);
    Some(Donor { _inst: i, state, blob })
}

fn make_warm(f: &Arc<Fmu>) -> Warm {
    let inst = f.instantiate("warm", false).expect("a valid instantiation");
    assert_eq!(inst.init(), OK, "{}: default initialisation failed", f.name);
    let (s, start) = inst.get_state();
    assert_eq!(s, OK);
    Warm { inst, start }
}

/// Shared across sequences of one run.
struct World {
    fmus: Vec<Arc<Fmu>>,
    donors: Vec<Donor>,
    warm: Vec<Option<Warm>>,
    /// A renamed copy of the first FMU's binary (a second, independent library).
    _copy: Option<Arc<Fmu>>,
}

pub fn run(fmus: &[Arc<Fmu>], cfg: &Config, progress: &AtomicU64) -> Report {
    let t0 = Instant::now();
    let copy = crate::fmu::load(&crate::fmu::fmu_dir().join(format!("{}.fmu", fmus[0].name)), Some("HostileCopy"))
        .ok()
        .map(Arc::new);
    let mut donors: Vec<Donor> = fmus.iter().filter_map(make_donor).collect();
    if let Some(c) = &copy {
        donors.extend(make_donor(c));
    }
    let mut world = World { fmus: fmus.to_vec(), donors, warm: fmus.iter().map(|_| None).collect(), _copy: copy };
    let mut rep = Report::default();
    for k in 0..cfg.sequences {
        let seed = cfg.seed ^ (k as u64).wrapping_mul(0x2545_f491_4f6c_dd1d);
        progress.store(k as u64, Ordering::Relaxed);
        sequence(&mut world, cfg, seed, k, &mut rep);
    }
    for w in world.warm.iter_mut().flatten() {
        w.inst.free_state(w.start);
    }
    rep.elapsed = t0.elapsed();
    rep
}

/// The calls of one sequence and the model of the FMU's state the generator keeps.
struct Seq<'a> {
    inst: &'a Inst,
    rng: Rng,
    trace: Vec<String>,
    /// The time the generator believes the FMU is at.
    time: f64,
    own: Vec<State>,
    stale: Vec<State>,
    blobs: Vec<Vec<u8>>,
    fatal: bool,
    tag: String,
    slow_call: Duration,
}

const SPECIAL_F64: &[f64] = &[
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    0.0,
    -0.0,
    1e300,
    -1e300,
    f64::MAX,
    f64::MIN_POSITIVE,
    5e-324,
    -1.0,
    1e-12,
];

fn gen_real(v: &Var, r: &mut Rng) -> f64 {
    let start = v.start_f64().unwrap_or(0.0);
    match r.below(20) {
        // In range. Uniform over [min, max] is rarer: a large size parameter (a 100 km
        // track) is legitimate but slow to build.
        0..=1 => match (v.min, v.max) {
            (Some(a), Some(b)) if a.is_finite() && b.is_finite() => a + (b - a) * r.unit(),
            _ => start * (0.5 + r.unit()),
        },
        2..=6 => match start {
            0.0 => r.unit() * 2.0 - 1.0,
            _ => start * (0.5 + r.unit()),
        },
        7..=9 => start,
        10 => v.min.unwrap_or(-1.0),
        11 => v.max.unwrap_or(1.0),
        12 => v.min.map_or(-1e9, |m| m.next_down()),
        13 => v.max.map_or(1e9, |m| m.next_up()),
        _ => *r.pick(SPECIAL_F64),
    }
}

fn gen_int(v: &Var, r: &mut Rng) -> i32 {
    let start = v.start_i32().unwrap_or(0);
    let lo = v.min.map(|m| m as i64);
    let hi = v.max.map(|m| m as i64);
    match r.below(16) {
        0..=5 => start.saturating_add(r.range(0, 8) as i32 - 4),
        6..=7 => start,
        8 => lo.unwrap_or(0) as i32,
        9 => hi.unwrap_or(1000) as i32,
        10 => lo.map_or(-1, |m| (m - 1).max(i32::MIN as i64) as i32),
        11 => hi.map_or(1_000_000, |m| (m + 1).min(i32::MAX as i64) as i32),
        12 => *r.pick(&[i32::MIN, i32::MAX, 0, -1]),
        // In range, biased low (a large value of a size parameter is legitimate but slow).
        _ => match (lo, hi) {
            (Some(a), Some(b)) => (a + ((b - a) as f64 * r.unit().powi(12)) as i64) as i32,
            _ => r.range(0, 100) as i32,
        },
    }
}

fn gen_bool(r: &mut Rng) -> i32 {
    *r.pick(&[0, 1, 0, 1, 2, -1, 255])
}

fn gen_step(r: &mut Rng, h0: f64) -> f64 {
    match r.below(40) {
        0..=29 => h0,
        30..=32 => h0 * r.range(2, 16) as f64,
        33 => 1e-3,
        34 => 0.05 * r.unit(),
        35 => *r.pick(&[0.5, 1.0, 10.0]),
        36 => *r.pick(&[0.0, -0.0, -h0, -1.0]),
        37 => *r.pick(&[f64::NAN, f64::INFINITY, f64::NEG_INFINITY]),
        38 => *r.pick(&[1e300, f64::MAX, 1e12]),
        _ => *r.pick(&[5e-324, 1e-300, 1e-15]),
    }
}

impl Seq<'_> {
    fn violation(&self, rep: &mut Report, what: String) {
        if rep.violations.len() < 50 {
            let tail: Vec<&String> = self.trace.iter().rev().take(12).collect::<Vec<_>>().into_iter().rev().collect();
            rep.violations.push(format!("[{}] {what}\n    last calls: {tail:?}", self.tag));
        } else if rep.violations.len() == 50 {
            rep.violations.push("… more violations not shown".into());
        }
    }

    /// Runs one FMI call, checks the status and the log, returns the status.
    fn call(&mut self, rep: &mut Report, desc: String, has_logger: bool, f: impl FnOnce() -> Status) -> Status {
        let (e0, n0) = (self.inst.rec.error_count(), self.inst.rec.notable_count());
        let t = Instant::now();
        let s = f();
        let dt = t.elapsed();
        rep.calls += 1;
        rep.statuses[(s.clamp(0, 5)) as usize] += 1;
        if dt > rep.slowest.0 {
            rep.slowest = (dt, format!("{}: {desc}", self.tag));
        }
        let fname = desc.split('(').next().unwrap_or("").to_string();
        let e = rep.per_function.entry(fname).or_default();
        e.0 += dt;
        e.1 += 1;
        self.trace.push(format!("{desc} -> {}", status_name(s)));
        if !(OK..=FATAL).contains(&s) {
            self.violation(rep, format!("{desc} returned {} (not a status of a synchronous slave)", status_name(s)));
        }
        if has_logger {
            if s >= ERROR && self.inst.rec.error_count() == e0 {
                self.violation(rep, format!("{desc} returned {} without logging an error", status_name(s)));
            }
            if (s == WARNING || s == DISCARD) && self.inst.rec.notable_count() == n0 {
                self.violation(rep, format!("{desc} returned {} without logging a warning", status_name(s)));
            }
        }
        if dt > self.slow_call {
            self.violation(rep, format!("{desc} took {:.1} s", dt.as_secs_f64()));
        }
        if s == FATAL {
            self.fatal = true;
        }
        s
    }

    fn pick_vars<'v>(&mut self, vars: &'v [Var], ty: Ty) -> Vec<Option<&'v Var>> {
        let n = *self.rng.pick(&[1, 1, 1, 2, 3, 4]);
        (0..n)
            .map(|_| {
                if self.rng.chance(0.08) {
                    None // an unknown value reference
                } else if self.rng.chance(0.9) {
                    let same: Vec<&Var> = vars.iter().filter(|v| v.ty == ty).collect();
                    if same.is_empty() {
                        Some(self.rng.pick(vars))
                    } else {
                        Some(*self.rng.pick(&same))
                    }
                } else {
                    Some(self.rng.pick(vars)) // possibly the wrong type
                }
            })
            .collect()
    }

    fn vr_of(&mut self, v: Option<&Var>, unknown: u32) -> u32 {
        match v {
            Some(v) => v.vr,
            None => *self.rng.pick(&[unknown, unknown + 7, u32::MAX, 1 << 31]),
        }
    }
}

fn sequence(w: &mut World, cfg: &Config, seed: u64, k: usize, rep: &mut Report) {
    let mut rng = Rng::new(seed);
    let fi = rng.below(w.fmus.len());
    let fmu = w.fmus[fi].clone();
    let md = &fmu.md;
    let api = fmu.api;
    *rep.per_fmu.entry(fmu.name.clone()).or_default() += 1;
    rep.sequences += 1;
    let tag = format!("{} seq {k} seed {seed:#x}", fmu.name);
    let fresh = rng.chance(cfg.fresh);

    // ---- the instance --------------------------------------------------------------
    let holder = if fresh {
        rep.fresh_sequences += 1;
        // Sometimes a bad instantiation first: each must give NULL, never crash.
        if rng.chance(0.3) {
            bad_instantiation(&fmu, &mut rng, &tag, rep);
        }
        match fmu.instantiate(&format!("fuzz{k}"), false) {
            Some(i) => {
                rep.calls += 1;
                Holder::Fresh(i)
            }
            None => {
                rep.violations.push(format!("[{tag}] a valid fmi2Instantiate returned NULL"));
                return;
            }
        }
    } else {
        let warm = w.warm[fi].take().unwrap_or_else(|| make_warm(&fmu));
        let s = warm.inst.set_state(warm.start);
        if s != OK {
            rep.violations.push(format!("[{tag}] restoring the pooled instance failed: {}", status_name(s)));
            return;
        }
        Holder::Warm(warm)
    };
    let inst = match &holder {
        Holder::Fresh(i) => i,
        Holder::Warm(w) => &w.inst,
    };

    let h0 = md.step_size.unwrap_or(1e-3);
    let mut q = Seq {
        inst,
        rng,
        trace: Vec::new(),
        time: 0.0,
        own: Vec::new(),
        stale: Vec::new(),
        blobs: Vec::new(),
        fatal: false,
        tag,
        slow_call: cfg.slow_call,
    };
    if !fresh {
        q.trace.push("warm start (t = 0, StepComplete)".into());
    }
    // The calls below (their `// SAFETY:` comments say "see above"): `c` is the instance
    // of `holder`, alive until the sequence ends, called from this thread only. Every
    // pointer is NULL or valid for the count passed with it, and every FMU state is
    // NULL, this instance's, another's, or freed: the misuses that FMI 2.0 rules out
    // but our FMUs' export contract promises to refuse (a NULL array with n > 0, a
    // state they did not make, checked by address and never dereferenced). That
    // promise is what the fuzz tests.
    let c = inst.c;
    let unknown = md.unknown_vr();
    let real_outputs = md.real_outputs();
    let n_calls = q.rng.range(1, cfg.max_calls);
    for _ in 0..n_calls {
        let op = q.rng.below(100);
        match op {
            0..=2 => {
                let td = q.rng.below(2) as i32;
                let tol = *q.rng.pick(&[1e-6, 0.0, -1.0, f64::NAN]);
                let start = *q.rng.pick(&[0.0, 0.0, 0.0, 1.5, -10.0, f64::NAN, f64::INFINITY, 1e300]);
                let sd = q.rng.below(2) as i32;
                let stop = *q.rng.pick(&[20.0, 3600.0, 0.0, -1.0, f64::NAN, start]);
                let s =
                    // SAFETY: `c` is live (see above).
                    q.call(rep, format!("fmi2SetupExperiment({td}, {tol}, {start}, {sd}, {stop})"), true, || unsafe {
                        (api.setup_experiment)(c, td, tol, start, sd, stop)
                    });
                if s == OK {
                    q.time = start;
                }
            }
            3..=6 => {
                // SAFETY: `c` is live (see above).
                q.call(rep, "fmi2EnterInitializationMode".into(), true, || unsafe { (api.enter_init)(c) });
            }
            7..=10 => {
                // SAFETY: `c` is live (see above).
                q.call(rep, "fmi2ExitInitializationMode".into(), true, || unsafe { (api.exit_init)(c) });
            }
            11 => {
                // SAFETY: `c` is live (see above).
                q.call(rep, "fmi2Terminate".into(), true, || unsafe { (api.terminate)(c) });
            }
            12 if q.rng.chance(0.3) => {
                // SAFETY: `c` is live (see above).
                if q.call(rep, "fmi2Reset".into(), true, || unsafe { (api.reset)(c) }) == OK {
                    q.time = 0.0;
                }
            }
            13..=27 => {
                // Setters (Real most often).
                let ty = *q.rng.pick(&[Ty::Real, Ty::Real, Ty::Real, Ty::Integer, Ty::Boolean, Ty::String]);
                let vars = q.pick_vars(&md.vars, ty);
                let vrs: Vec<u32> = vars.iter().map(|v| q.vr_of(*v, unknown)).collect();
                let null_vr = q.rng.chance(0.03);
                let null_val = q.rng.chance(0.03);
                let vrp = if null_vr { std::ptr::null() } else { vrs.as_ptr() };
                let n = vrs.len();
                match ty {
                    Ty::Real | Ty::Enumeration => {
                        let vals: Vec<f64> = vars.iter().map(|v| v.map_or(1.0, |v| gen_real(v, &mut q.rng))).collect();
                        let vp = if null_val { std::ptr::null() } else { vals.as_ptr() };
                        // SAFETY: `c` is live (see above); `vrp` and `vp` are NULL or valid
                        // for `n` reads.
                        q.call(rep, format!("fmi2SetReal({vrs:?}, {vals:?})"), true, || unsafe {
                            (api.set_real)(c, vrp, n, vp)
                        });
                    }
                    Ty::Integer => {
                        let vals: Vec<i32> = vars.iter().map(|v| v.map_or(1, |v| gen_int(v, &mut q.rng))).collect();
                        let vp = if null_val { std::ptr::null() } else { vals.as_ptr() };
                        // SAFETY: `c` is live (see above); `vrp` and `vp` are NULL or valid
                        // for `n` reads.
                        q.call(rep, format!("fmi2SetInteger({vrs:?}, {vals:?})"), true, || unsafe {
                            (api.set_integer)(c, vrp, n, vp)
                        });
                    }
                    Ty::Boolean => {
                        let vals: Vec<i32> = vars.iter().map(|_| gen_bool(&mut q.rng)).collect();
                        let vp = if null_val { std::ptr::null() } else { vals.as_ptr() };
                        // SAFETY: `c` is live (see above); `vrp` and `vp` are NULL or valid
                        // for `n` reads.
                        q.call(rep, format!("fmi2SetBoolean({vrs:?}, {vals:?})"), true, || unsafe {
                            (api.set_boolean)(c, vrp, n, vp)
                        });
                    }
                    Ty::String => {
                        let texts = [
                            c"".as_ptr(),
                            c"abc".as_ptr(),
                            c"\xff\xfe not utf-8".as_ptr(),
                            c"%s%n%s".as_ptr(),
                            std::ptr::null(),
                        ];
                        let vals: Vec<*const c_char> = vars.iter().map(|_| *q.rng.pick(&texts)).collect();
                        let vp = if null_val { std::ptr::null() } else { vals.as_ptr() };
                        // SAFETY: `c` is live (see above); `vrp` and `vp` are NULL or valid
                        // for `n` reads, each string NULL or NUL-terminated and static.
                        q.call(rep, format!("fmi2SetString({vrs:?}, {} values)", vals.len()), true, || unsafe {
                            (api.set_string)(c, vrp, n, vp)
                        });
                    }
                }
            }
            28..=37 => {
                // Getters; Real values must be finite after OK.
                let ty = *q.rng.pick(&[Ty::Real, Ty::Real, Ty::Real, Ty::Integer, Ty::Boolean, Ty::String]);
                let vars = if q.rng.chance(0.3) && ty == Ty::Real {
                    real_outputs.iter().map(|&vr| md.vars.iter().find(|v| v.vr == vr)).collect()
                } else {
                    q.pick_vars(&md.vars, ty)
                };
                let vrs: Vec<u32> = vars.iter().map(|v| q.vr_of(*v, unknown)).collect();
                let n = vrs.len();
                let null_vr = q.rng.chance(0.03);
                let null_out = q.rng.chance(0.03);
                let vrp = if null_vr { std::ptr::null() } else { vrs.as_ptr() };
                match ty {
                    Ty::Real | Ty::Enumeration => {
                        let mut out = vec![f64::NAN; n];
                        let op = if null_out { std::ptr::null_mut() } else { out.as_mut_ptr() };
                        // SAFETY: `c` is live (see above); `vrp` is NULL or valid for `n`
                        // reads, `op` NULL or for `n` writes.
                        let s = q.call(rep, format!("fmi2GetReal({vrs:?})"), true, || unsafe {
                            (api.get_real)(c, vrp, n, op)
                        });
                        if s == OK && !out.iter().all(|x| x.is_finite()) {
                            q.violation(
                                rep,
                                format!("fmi2GetReal({vrs:?}) returned fmi2OK with non-finite values {out:?}"),
                            );
                        }
                    }
                    Ty::Integer => {
                        let mut out = vec![0; n];
                        let op = if null_out { std::ptr::null_mut() } else { out.as_mut_ptr() };
                        // SAFETY: `c` is live (see above); `vrp` is NULL or valid for `n`
                        // reads, `op` NULL or for `n` writes.
                        q.call(rep, format!("fmi2GetInteger({vrs:?})"), true, || unsafe {
                            (api.get_integer)(c, vrp, n, op)
                        });
                    }
                    Ty::Boolean => {
                        let mut out = vec![0; n];
                        let op = if null_out { std::ptr::null_mut() } else { out.as_mut_ptr() };
                        // SAFETY: `c` is live (see above); `vrp` is NULL or valid for `n`
                        // reads, `op` NULL or for `n` writes.
                        let s = q.call(rep, format!("fmi2GetBoolean({vrs:?})"), true, || unsafe {
                            (api.get_boolean)(c, vrp, n, op)
                        });
                        if s == OK && out.iter().any(|&b| b != 0 && b != 1) {
                            q.violation(rep, format!("fmi2GetBoolean returned {out:?}, not fmi2True/fmi2False"));
                        }
                    }
                    Ty::String => {
                        let mut out = vec![std::ptr::null::<c_char>(); n];
                        let op = if null_out { std::ptr::null_mut() } else { out.as_mut_ptr() };
                        // SAFETY: `c` is live (see above); `vrp` is NULL or valid for `n`
                        // reads, `op` NULL or for `n` writes.
                        let s = q.call(rep, format!("fmi2GetString({vrs:?})"), true, || unsafe {
                            (api.get_string)(c, vrp, n, op)
                        });
                        if s == OK && out.iter().any(|p| p.is_null()) {
                            q.violation(rep, "fmi2GetString returned fmi2OK with a NULL string".into());
                        }
                    }
                }
            }
            38..=62 | 88..=92 => {
                // A burst of steps.
                let h = gen_step(&mut q.rng, h0);
                let burst = if q.rng.chance(0.5) || h > 0.1 { 1 } else { q.rng.range(2, 100) };
                for _ in 0..burst {
                    let t = if q.rng.chance(0.9) {
                        q.inst.last_time().unwrap_or(q.time)
                    } else {
                        *q.rng.pick(&[q.time + 1.0, q.time - h0, f64::NAN, -1.0, q.time + 1e-6])
                    };
                    let no_prior = q.rng.below(2) as i32;
                    // SAFETY: `c` is live (see above).
                    let s = q.call(rep, format!("fmi2DoStep({t}, {h}, {no_prior})"), true, || unsafe {
                        (api.do_step)(c, t, h, no_prior)
                    });
                    if s != OK {
                        break;
                    }
                    rep.steps_ok += 1;
                    q.time = t + h;
                    let mut out = vec![f64::NAN; real_outputs.len()];
                    // SAFETY: `c` is live (see above); `out` has room for the
                    // `real_outputs.len()` values.
                    let s = unsafe { (api.get_real)(c, real_outputs.as_ptr(), out.len(), out.as_mut_ptr()) };
                    rep.calls += 1;
                    if s != OK || !out.iter().all(|x| x.is_finite()) {
                        let bad: Vec<(String, f64)> = md
                            .vars
                            .iter()
                            .filter(|v| real_outputs.contains(&v.vr))
                            .zip(&out)
                            .filter(|(_, x)| !x.is_finite())
                            .map(|(v, x)| (v.name.clone(), *x))
                            .collect();
                        q.violation(
                            rep,
                            format!(
                                "after an OK fmi2DoStep: fmi2GetReal(outputs) = {}, non-finite {bad:?}",
                                status_name(s)
                            ),
                        );
                        break;
                    }
                }
            }
            63 => {
                // SAFETY: `c` is live (see above).
                q.call(rep, "fmi2CancelStep".into(), true, || unsafe { (api.cancel_step)(c) });
            }
            64..=67 => {
                let kind = *q.rng.pick(&[0, 1, 2, 3, 4, -1, 1000]);
                let null = q.rng.chance(0.2);
                let which = q.rng.below(5);
                let s = match which {
                    0 => {
                        let mut v = 0;
                        let p = if null { std::ptr::null_mut() } else { &mut v };
                        // SAFETY: `c` is live (see above); `p` is NULL or valid for one
                        // write.
                        q.call(rep, format!("fmi2GetStatus({kind}, null={null})"), true, || unsafe {
                            (api.get_status)(c, kind, p)
                        })
                    }
                    1 => {
                        let mut v = 0.0;
                        let p = if null { std::ptr::null_mut() } else { &mut v };
                        // SAFETY: `c` is live (see above); `p` is NULL or valid for one
                        // write.
                        q.call(rep, format!("fmi2GetRealStatus({kind}, null={null})"), true, || unsafe {
                            (api.get_real_status)(c, kind, p)
                        })
                    }
                    2 => {
                        let mut v = 0;
                        let p = if null { std::ptr::null_mut() } else { &mut v };
                        // SAFETY: `c` is live (see above); `p` is NULL or valid for one
                        // write.
                        q.call(rep, format!("fmi2GetIntegerStatus({kind}, null={null})"), true, || unsafe {
                            (api.get_integer_status)(c, kind, p)
                        })
                    }
                    3 => {
                        let mut v = 0;
                        let p = if null { std::ptr::null_mut() } else { &mut v };
                        // SAFETY: `c` is live (see above); `p` is NULL or valid for one
                        // write.
                        q.call(rep, format!("fmi2GetBooleanStatus({kind}, null={null})"), true, || unsafe {
                            (api.get_boolean_status)(c, kind, p)
                        })
                    }
                    _ => {
                        let mut v = std::ptr::null();
                        let p = if null { std::ptr::null_mut() } else { &mut v };
                        // SAFETY: `c` is live (see above); `p` is NULL or valid for one
                        // write.
                        q.call(rep, format!("fmi2GetStringStatus({kind}, null={null})"), true, || unsafe {
                            (api.get_string_status)(c, kind, p)
                        })
                    }
                };
                let _ = s;
            }
            68..=71 => {
                // fmi2GetFMUstate: new, update of an own one, or a foreign *state.
                let mut st: State = match q.rng.below(6) {
                    0 if !q.own.is_empty() => *q.rng.pick(&q.own),
                    1 if !w.donors.is_empty() => q.rng.pick(&w.donors).state,
                    2 if !q.stale.is_empty() => *q.rng.pick(&q.stale),
                    _ => std::ptr::null_mut(),
                };
                let before = st;
                let null = q.rng.chance(0.05);
                let p: *mut State = if null { std::ptr::null_mut() } else { &mut st };
                // SAFETY: `c` is live (see above); `p` is NULL or valid for one read and
                // write, `*p` any state (refused by address unless it is this instance's).
                let s = q.call(rep, format!("fmi2GetFMUstate(*state={before:?}, null={null})"), true, || unsafe {
                    (api.get_fmu_state)(c, p)
                });
                if s == OK && !null && before.is_null() {
                    q.own.push(st);
                    q.stale.retain(|&x| x != st);
                }
            }
            72..=75 => {
                let (st, what) = match q.rng.below(8) {
                    0..=3 if !q.own.is_empty() => (*q.rng.pick(&q.own), "own"),
                    4 if !w.donors.is_empty() => (q.rng.pick(&w.donors).state, "another instance's"),
                    5 if !q.stale.is_empty() => (*q.rng.pick(&q.stale), "a freed"),
                    6 => (std::ptr::null_mut(), "NULL"),
                    _ => (q.own.last().copied().unwrap_or(std::ptr::null_mut()), "last own"),
                };
                // SAFETY: `c` is live (see above); `st` is any state, refused by address
                // unless it is this instance's.
                if q.call(rep, format!("fmi2SetFMUstate({what} {st:?})"), true, || unsafe {
                    (api.set_fmu_state)(c, st)
                }) == OK
                {
                    q.time = q.inst.last_time().unwrap_or(q.time);
                }
            }
            76..=78 => {
                let (mut st, own_idx) = match q.rng.below(6) {
                    0..=2 if !q.own.is_empty() => {
                        let i = q.rng.below(q.own.len());
                        (q.own[i], Some(i))
                    }
                    3 if !w.donors.is_empty() => (q.rng.pick(&w.donors).state, None),
                    4 if !q.stale.is_empty() => (*q.rng.pick(&q.stale), None),
                    _ => (std::ptr::null_mut(), None),
                };
                let null = q.rng.chance(0.05);
                let before = st;
                let p: *mut State = if null { std::ptr::null_mut() } else { &mut st };
                // SAFETY: `c` is live (see above); `p` is NULL or valid for one read and
                // write, `*p` any state (refused by address unless it is this instance's).
                let s = q.call(rep, format!("fmi2FreeFMUstate({before:?}, null={null})"), true, || unsafe {
                    (api.free_fmu_state)(c, p)
                });
                if s == OK {
                    if let Some(i) = own_idx {
                        if !null {
                            let x = q.own.swap_remove(i);
                            q.stale.push(x);
                        }
                    }
                }
            }
            79..=83 => {
                let st = match q.rng.below(5) {
                    0..=2 if !q.own.is_empty() => *q.rng.pick(&q.own),
                    3 if !w.donors.is_empty() => q.rng.pick(&w.donors).state,
                    _ => std::ptr::null_mut(),
                };
                let mut n = 0usize;
                // SAFETY: `c` is live (see above); `st` is any state (refused by address
                // unless it is this instance's), `n` valid for one write.
                let s = q.call(rep, format!("fmi2SerializedFMUstateSize({st:?})"), true, || unsafe {
                    (api.serialized_size)(c, st, &mut n)
                });
                let want = if s == OK { n } else { 64 };
                let size = match q.rng.below(6) {
                    0 => want.saturating_sub(1),
                    1 => 0,
                    2 => want + 16,
                    _ => want,
                };
                let mut buf = vec![0u8; size.max(1)];
                let bp = if q.rng.chance(0.05) { std::ptr::null_mut() } else { buf.as_mut_ptr() };
                // SAFETY: `c` is live (see above); `st` as above, `bp` NULL or valid for
                // `size` writes (the buffer has at least `size` bytes).
                let s = q.call(rep, format!("fmi2SerializeFMUstate({st:?}, size={size})"), true, || unsafe {
                    (api.serialize)(c, st, bp, size)
                });
                if s == OK && size >= want && !bp.is_null() {
                    buf.truncate(want);
                    q.blobs.push(buf);
                }
            }
            // (A state that parses rebuilds the model: 16 ms for BogieTrack's track.)
            84 if q.rng.chance(0.5) => {
                // fmi2DeSerializeFMUstate with good, foreign, truncated, edited or random bytes.
                let own_blob = if q.blobs.is_empty() { None } else { Some(q.rng.pick(&q.blobs).clone()) };
                let donor = if w.donors.is_empty() { None } else { Some(q.rng.pick(&w.donors).blob.clone()) };
                let base = own_blob.or(donor).unwrap_or_default();
                let (what, bytes): (&str, Vec<u8>) = match q.rng.below(12) {
                    0 => ("good", base.clone()),
                    2 => ("truncated", base[..q.rng.below(base.len().max(1))].to_vec()),
                    3 => {
                        let mut b = base.clone();
                        for _ in 0..q.rng.range(1, 4) {
                            if !b.is_empty() {
                                let i = q.rng.below(b.len());
                                b[i] ^= 1 << q.rng.below(8);
                            }
                        }
                        ("bit-flipped", b)
                    }
                    4 | 10 | 11 => {
                        let n = q.rng.below(base.len().max(64) * 2);
                        ("random", q.rng.bytes(n))
                    }
                    5 => {
                        let mut b = base.clone();
                        let extra = q.rng.below(16) + 1;
                        b.extend(q.rng.bytes(extra));
                        ("extended", b)
                    }
                    6 => ("empty", Vec::new()),
                    7 | 8 => ("re-sealed edit", crate::serial::random_edit(&base, &mut q.rng)),
                    _ => ("another FMU's", w.donors.last().map(|d| d.blob.clone()).unwrap_or_default()),
                };
                let mut st: State =
                    if q.rng.chance(0.2) && !q.own.is_empty() { *q.rng.pick(&q.own) } else { std::ptr::null_mut() };
                let before = st;
                let len = bytes.len();
                let bp = if bytes.is_empty() && q.rng.chance(0.5) { std::ptr::null() } else { bytes.as_ptr() };
                let s = q.call(
                    rep,
                    format!("fmi2DeSerializeFMUstate({what}, {len} bytes, into {before:?})"),
                    true,
                    // SAFETY: `c` is live (see above); `bp` is NULL (for no bytes) or valid
                    // for `len` reads, `st` for one read and write.
                    || unsafe { (api.deserialize)(c, bp, len, &mut st) },
                );
                if s == OK && before.is_null() {
                    q.own.push(st);
                    q.stale.retain(|&x| x != st);
                }
            }
            85..=87 => {
                let cats: Vec<CString> = md.log_categories.iter().map(|s| CString::new(s.as_str()).unwrap()).collect();
                let unknown_cat = CString::new("noSuchCategory").unwrap();
                let mut ptrs: Vec<*const c_char> = Vec::new();
                for _ in 0..q.rng.below(3) {
                    ptrs.push(match q.rng.below(6) {
                        0 => unknown_cat.as_ptr(),
                        1 => std::ptr::null(),
                        _ if !cats.is_empty() => q.rng.pick(&cats).as_ptr(),
                        _ => unknown_cat.as_ptr(),
                    });
                }
                let on = q.rng.below(2) as i32;
                let n = if q.rng.chance(0.05) { 2 } else { ptrs.len() };
                let p = if ptrs.is_empty() { std::ptr::null() } else { ptrs.as_ptr() };
                if n <= ptrs.len() || p.is_null() {
                    // SAFETY: `c` is live (see above); `p` is NULL or valid for `n` reads
                    // of NULL or NUL-terminated names (called only then).
                    q.call(rep, format!("fmi2SetDebugLogging({on}, {n})"), true, || unsafe {
                        (api.set_debug_logging)(c, on, n, p)
                    });
                }
            }
            93..=94 => {
                let which = q.rng.below(3);
                let vr = [0u32];
                let order = [1i32];
                let mut val = [0.0f64];
                let s = match which {
                    // SAFETY: `c` is live (see above); one-element arrays for every
                    // pointer.
                    0 => q.call(rep, "fmi2GetDirectionalDerivative".into(), true, || unsafe {
                        (api.get_directional_derivative)(
                            c,
                            vr.as_ptr(),
                            1,
                            vr.as_ptr(),
                            1,
                            val.as_ptr(),
                            val.as_mut_ptr(),
                        )
                    }),
                    // SAFETY: `c` is live (see above); one-element arrays for every
                    // pointer.
                    1 => q.call(rep, "fmi2SetRealInputDerivatives".into(), true, || unsafe {
                        (api.set_real_input_derivatives)(c, vr.as_ptr(), 1, order.as_ptr(), val.as_ptr())
                    }),
                    // SAFETY: `c` is live (see above); one-element arrays for every
                    // pointer.
                    _ => q.call(rep, "fmi2GetRealOutputDerivatives".into(), true, || unsafe {
                        (api.get_real_output_derivatives)(c, vr.as_ptr(), 1, order.as_ptr(), val.as_mut_ptr())
                    }),
                };
                let _ = s;
            }
            95 => {
                // NULL component: fmi2Error, and nothing to log to.
                // SAFETY: a NULL component, which the contract lets the FMU refuse without
                // reading anything.
                let s = q.call(rep, "fmi2DoStep(NULL component)".into(), false, || unsafe {
                    (api.do_step)(std::ptr::null_mut(), 0.0, h0, 0)
                });
                if s != ERROR {
                    q.violation(rep, format!("fmi2DoStep(NULL) returned {}", status_name(s)));
                }
                // SAFETY: a NULL component, which fmi2FreeInstance ignores.
                unsafe { (api.free_instance)(std::ptr::null_mut()) };
            }
            // SAFETY: these two take no argument and return static NUL-terminated strings.
            96 => unsafe {
                let v = std::ffi::CStr::from_ptr((api.get_version)());
                let p = std::ffi::CStr::from_ptr((api.get_types_platform)());
                rep.calls += 2;
                if v.to_bytes() != b"2.0" || p.to_bytes() != b"default" {
                    q.violation(rep, format!("fmi2GetVersion/TypesPlatform = {v:?}/{p:?}"));
                }
            },
            _ => {
                // A state from a foreign FMU or instance pushed through every state function.
                if let Some(d) = w.donors.last() {
                    let st = d.state;
                    // SAFETY: `c` is live (see above); `st` is another FMU's state, refused
                    // by address.
                    q.call(rep, "fmi2SetFMUstate(another FMU's state)".into(), true, || unsafe {
                        (api.set_fmu_state)(c, st)
                    });
                    let mut n = 0;
                    // SAFETY: `c` is live (see above); `st` is another FMU's state, refused
                    // by address, `n` valid for one write.
                    q.call(rep, "fmi2SerializedFMUstateSize(another FMU's state)".into(), true, || unsafe {
                        (api.serialized_size)(c, st, &mut n)
                    });
                }
            }
        }
        if q.fatal {
            break;
        }
    }

    // ---- clean up ------------------------------------------------------------------
    let own = std::mem::take(&mut q.own);
    let fatal = q.fatal;
    match holder {
        // fmi2FreeInstance frees the states it still owns.
        Holder::Fresh(i) => drop(i),
        Holder::Warm(warm) => {
            for st in own {
                warm.inst.free_state(st);
            }
            if !fatal {
                w.warm[fi] = Some(warm); // else unusable: a new pooled instance next time
            }
        }
    }
}

enum Holder {
    Fresh(Inst),
    Warm(Warm),
}

fn bad_instantiation(fmu: &Arc<Fmu>, rng: &mut Rng, tag: &str, rep: &mut Report) {
    let api = fmu.api;
    let rec = Box::new(Recorder::default());
    let mut cb = Fmu::callbacks(&rec);
    let name = CString::new("bad").unwrap();
    let wrong = CString::new("{00000000-0000-0000-0000-000000000000}").unwrap();
    let empty = CString::new("").unwrap();
    let mut kind = rng.below(8);
    if kind == 2 && fmu.md.model_exchange {
        // fmi2ModelExchange is no bad argument for an FMU that has it (`hostile::me`).
        kind = 3;
    }
    if kind == 5 {
        cb.logger = None;
    }
    let (what, nm, ty, guid, cbp): (&str, *const c_char, i32, *const c_char, *const Callbacks) = match kind {
        0 => ("wrong GUID", name.as_ptr(), CO_SIMULATION, wrong.as_ptr(), &cb),
        1 => ("NULL GUID", name.as_ptr(), CO_SIMULATION, std::ptr::null(), &cb),
        2 => ("fmi2ModelExchange", name.as_ptr(), MODEL_EXCHANGE, fmu.guid_c.as_ptr(), &cb),
        3 => ("fmuType 7", name.as_ptr(), 7, fmu.guid_c.as_ptr(), &cb),
        4 => ("NULL callbacks", name.as_ptr(), CO_SIMULATION, fmu.guid_c.as_ptr(), std::ptr::null()),
        5 => ("NULL logger", name.as_ptr(), CO_SIMULATION, fmu.guid_c.as_ptr(), &cb),
        6 => ("NULL instance name", std::ptr::null(), CO_SIMULATION, fmu.guid_c.as_ptr(), &cb),
        _ => ("empty instance name", empty.as_ptr(), CO_SIMULATION, fmu.guid_c.as_ptr(), &cb),
    };
    // SAFETY: `nm` and `guid` are NULL or NUL-terminated, `cbp` NULL or `cb`, alive during
    // the call (with `rec` until the instance is freed): the wrong arguments are ones our
    // FMUs refuse by their contract, what this checks.
    let c = unsafe { (api.instantiate)(nm, ty, guid, fmu.resources.as_ptr(), cbp, 0, rng.below(2) as i32) };
    rep.calls += 1;
    if c.is_null() {
        rep.refused_instantiations += 1;
        let loggable = !cbp.is_null() && cb.logger.is_some();
        if loggable && rec.error_count() == 0 {
            rep.violations.push(format!("[{tag}] fmi2Instantiate with {what} returned NULL without logging why"));
        }
    } else {
        rep.violations.push(format!("[{tag}] fmi2Instantiate with {what} returned an instance"));
        // SAFETY: `c` is the instance just made with this library, freed here once.
        unsafe { (api.free_instance)(c) };
    }
}
