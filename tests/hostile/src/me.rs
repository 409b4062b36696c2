//! The hostile caller of Model Exchange, for every FMU whose model description has a
//! `<ModelExchange>` element: named cases (calls out of order, states of the wrong
//! length, NaN and infinite states, NULL pointers, functions of the other interface) and
//! random call sequences over the ME and common functions.
//!
//! A named case expects `fmi2Error` with a logged message, the continuous states as
//! they were, and an instance that goes on: into continuous-time mode, where the
//! derivatives at its states are finite. A random sequence checks, after every call,
//! that the status is one of `fmi2Status`, that an error is logged, and that OK
//! derivatives, states and outputs are finite.

use crate::cases::Case;
use crate::fmu::*;
use crate::md::Var;
use crate::rng::Rng;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// The Model Exchange side of one instance.
pub struct Me<'a> {
    pub i: &'a Inst,
    pub api: MeApi,
    pub n: usize,
}

impl<'a> Me<'a> {
    pub fn of(i: &'a Inst) -> Self {
        let api = i.fmu.me.expect("an FMU with Model Exchange");
        Me { i, api, n: i.fmu.md.states.len() }
    }
    pub fn set_time(&self, t: f64) -> Status {
        // SAFETY: `self.i.c` is live (an `Inst`, freed only when it drops).
        unsafe { (self.api.set_time)(self.i.c, t) }
    }
    /// `fmi2SetContinuousStates(x, nx)` (NULL for `None`).
    pub fn set_states(&self, x: Option<&[f64]>, nx: usize) -> Status {
        let p = x.map_or(std::ptr::null(), |x| x.as_ptr());
        if let Some(x) = x {
            assert!(x.len() >= nx);
        }
        // SAFETY: `self.i.c` is live; `p` is NULL or valid for `nx` reads (asserted).
        unsafe { (self.api.set_continuous_states)(self.i.c, p, nx) }
    }
    fn get(&self, f: unsafe extern "C" fn(Comp, *mut f64, usize) -> Status, nx: usize) -> (Status, Vec<f64>) {
        let mut out = vec![f64::NAN; nx.max(1)];
        // SAFETY: `self.i.c` is live; `out` has room for `nx` values.
        let s = unsafe { f(self.i.c, out.as_mut_ptr(), nx) };
        out.truncate(nx);
        (s, out)
    }
    pub fn states(&self) -> (Status, Vec<f64>) {
        self.get(self.api.get_continuous_states, self.n)
    }
    pub fn derivatives(&self) -> (Status, Vec<f64>) {
        self.get(self.api.get_derivatives, self.n)
    }
    pub fn enter_event_mode(&self) -> Status {
        // SAFETY: `self.i.c` is live.
        unsafe { (self.api.enter_event_mode)(self.i.c) }
    }
    pub fn new_discrete_states(&self) -> Status {
        let mut e = EventInfo::default();
        // SAFETY: `self.i.c` is live; `e` is valid for one write.
        unsafe { (self.api.new_discrete_states)(self.i.c, &mut e) }
    }
    pub fn enter_continuous_time_mode(&self) -> Status {
        // SAFETY: `self.i.c` is live.
        unsafe { (self.api.enter_continuous_time_mode)(self.i.c) }
    }
    pub fn completed_integrator_step(&self) -> Status {
        let (mut a, mut b) = (0, 0);
        // SAFETY: `self.i.c` is live; `a`, `b` are valid for one write each.
        unsafe { (self.api.completed_integrator_step)(self.i.c, 1, &mut a, &mut b) }
    }
    /// Initialisation, the event iteration and continuous-time mode: the first non-OK.
    pub fn start(&self) -> Status {
        for s in [self.i.init(), self.new_discrete_states(), self.enter_continuous_time_mode()] {
            if s != OK {
                return s;
            }
        }
        OK
    }
}

/// A Model Exchange instance (`None` if refused).
pub fn instance(f: &Arc<Fmu>, name: &str) -> Option<Inst> {
    f.instantiate_as(name, true, MODEL_EXCHANGE)
}

/// Whether the instance goes on after the call under test: (back) into continuous-time
/// mode with the states `x` set, where the derivatives are OK and finite.
fn goes_on(me: &Me, x: &[f64]) -> Result<(), String> {
    // From wherever the call left it: Instantiated (initialise), event mode, or
    // continuous-time mode (each step may be refused as out of order, not as broken).
    let _ = me.start();
    let _ = me.enter_event_mode();
    let _ = me.enter_continuous_time_mode();
    let s = me.set_states(Some(x), x.len());
    if s != OK {
        return Err(format!("fmi2SetContinuousStates afterwards: {}", status_name(s)));
    }
    let (s, d) = me.derivatives();
    if s != OK || !d.iter().all(|v| v.is_finite()) {
        return Err(format!("derivatives afterwards: {} {d:?}", status_name(s)));
    }
    Ok(())
}

/// Where a named case's call is made: before the states exist, in event mode, in
/// continuous-time mode.
#[derive(Clone, Copy, PartialEq)]
pub(crate) enum Phase {
    Instantiated,
    Event,
    Continuous,
}

/// What a refused call must leave: the states `x0` of before it (none where there were
/// none yet) bit for bit as `now` reads them, and an instance that goes on (`goes_on`)
/// from them, or from the states `start` gives. `Err`: what did not hold, as the
/// case's message goes on (" [STATES CHANGED]", " [NOT USABLE: ...]").
pub(crate) fn kept_and_usable(
    x0: Option<Vec<f64>>,
    now: impl FnOnce() -> Vec<f64>,
    start: impl FnOnce() -> Vec<f64>,
    goes_on: impl FnOnce(&[f64]) -> Result<(), String>,
) -> Result<(), String> {
    let mut broken = String::new();
    if let Some(x0) = &x0 {
        if now().iter().zip(x0).any(|(a, b)| a.to_bits() != b.to_bits()) {
            broken += " [STATES CHANGED]";
        }
    }
    if let Err(e) = goes_on(&x0.unwrap_or_else(start)) {
        broken += &format!(" [NOT USABLE: {e}]");
    }
    if broken.is_empty() {
        Ok(())
    } else {
        Err(broken)
    }
}

/// The named cases of one FMU (none if it has no Model Exchange).
pub fn cases(f: &Arc<Fmu>) -> Vec<Case> {
    let mut out = Vec::new();
    if f.me.is_none() {
        return out;
    }
    let n = f.md.states.len();
    let mut case = |name: &str, phase: Phase, call: &dyn Fn(&Me) -> Status| {
        let i = instance(f, "me-case").expect("a valid ME instantiation");
        let me = Me::of(&i);
        if phase != Phase::Instantiated {
            assert_eq!(me.start(), OK, "{}: ME start", f.name);
            if phase == Phase::Event {
                assert_eq!(me.enter_event_mode(), OK);
            }
        }
        let x0 = if phase == Phase::Instantiated { None } else { Some(me.states().1) };
        let n0 = i.rec.len();
        let s = call(&me);
        let msg = i.error_since(n0);
        let mut pass = s == ERROR && msg.is_some();
        let mut message = msg.unwrap_or_else(|| "(nothing logged)".into());
        let started = || {
            let _ = me.start();
            me.states().1
        };
        if let Err(e) = kept_and_usable(x0, || me.states().1, started, |x| goes_on(&me, x)) {
            pass = false;
            message += &e;
        }
        out.push(Case {
            fmu: f.name.clone(),
            name: format!("ME: {name}"),
            expected: "error",
            status: status_name(s),
            message,
            pass,
        });
    };
    let good = |me: &Me| me.states().1;
    case("fmi2SetContinuousStates in Instantiated", Phase::Instantiated, &|me| me.set_states(Some(&vec![0.0; n]), n));
    case("fmi2SetContinuousStates in EventMode", Phase::Event, &|me| me.set_states(Some(&good(me)), n));
    case("fmi2SetContinuousStates with nx - 1", Phase::Continuous, &|me| me.set_states(Some(&good(me)), n - 1));
    case("fmi2SetContinuousStates with nx + 1", Phase::Continuous, &|me| {
        let mut x = good(me);
        x.push(0.0);
        me.set_states(Some(&x), n + 1)
    });
    case("fmi2SetContinuousStates with nx = 0", Phase::Continuous, &|me| me.set_states(None, 0));
    case("fmi2SetContinuousStates x = NULL", Phase::Continuous, &|me| me.set_states(None, n));
    for (what, bad) in [("NaN", f64::NAN), ("+Inf", f64::INFINITY), ("-Inf", f64::NEG_INFINITY)] {
        for k in [0, n / 2, n - 1] {
            case(&format!("fmi2SetContinuousStates x[{k}] = {what}"), Phase::Continuous, &|me| {
                let mut x = good(me);
                x[k] = bad;
                me.set_states(Some(&x), n)
            });
        }
    }
    case("fmi2GetDerivatives in Instantiated", Phase::Instantiated, &|me| me.derivatives().0);
    case("fmi2GetDerivatives with nx - 1", Phase::Continuous, &|me| me.get(me.api.get_derivatives, n - 1).0);
    case("fmi2GetDerivatives derivatives = NULL", Phase::Continuous, &|me| {
        // SAFETY: `me.i.c` is live; NULL with nx > 0 is refused by the FMU's contract.
        unsafe { (me.api.get_derivatives)(me.i.c, std::ptr::null_mut(), n) }
    });
    case("fmi2GetContinuousStates with nx + 1", Phase::Event, &|me| me.get(me.api.get_continuous_states, n + 1).0);
    case("fmi2GetNominalsOfContinuousStates with nx - 1", Phase::Event, &|me| me.get(me.api.get_nominals, n - 1).0);
    case("fmi2GetEventIndicators with ni = 1", Phase::Continuous, &|me| me.get(me.api.get_event_indicators, 1).0);
    case("fmi2SetTime(NaN)", Phase::Continuous, &|me| me.set_time(f64::NAN));
    case("fmi2SetTime(Inf)", Phase::Event, &|me| me.set_time(f64::INFINITY));
    case("fmi2SetTime in Instantiated", Phase::Instantiated, &|me| me.set_time(1.0));
    case("fmi2NewDiscreteStates in ContinuousTimeMode", Phase::Continuous, &|me| me.new_discrete_states());
    case("fmi2NewDiscreteStates eventInfo = NULL", Phase::Event, &|me| {
        // SAFETY: `me.i.c` is live; a NULL eventInfo is refused by the FMU's contract.
        unsafe { (me.api.new_discrete_states)(me.i.c, std::ptr::null_mut()) }
    });
    case("fmi2EnterContinuousTimeMode in Instantiated", Phase::Instantiated, &|me| me.enter_continuous_time_mode());
    case("fmi2EnterContinuousTimeMode in ContinuousTimeMode", Phase::Continuous, &|me| me.enter_continuous_time_mode());
    case("fmi2EnterEventMode in Instantiated", Phase::Instantiated, &|me| me.enter_event_mode());
    case("fmi2CompletedIntegratorStep in EventMode", Phase::Event, &|me| me.completed_integrator_step());
    case("fmi2CompletedIntegratorStep enterEventMode = NULL", Phase::Continuous, &|me| {
        let mut b = 0;
        // SAFETY: `me.i.c` is live; a NULL out-pointer is refused by the FMU's contract.
        unsafe { (me.api.completed_integrator_step)(me.i.c, 1, std::ptr::null_mut(), &mut b) }
    });
    case("fmi2DoStep on a Model Exchange instance", Phase::Continuous, &|me| me.i.step(0.0, 1e-3));
    case("fmi2GetRealStatus on a Model Exchange instance", Phase::Event, &|me| {
        let mut t = 0.0;
        // SAFETY: `me.i.c` is live; `t` is valid for one write.
        unsafe { (me.i.api().get_real_status)(me.i.c, 2, &mut t) }
    });
    let md = &f.md;
    if let Some(tunable) = md.vars.iter().find(|v| v.tunable() && v.ty == crate::md::Ty::Real) {
        case(&format!("tunable {} set in ContinuousTimeMode", tunable.name), Phase::Continuous, &|me| {
            me.i.set_real(&[tunable.vr], &[tunable.start_f64().unwrap_or(0.0)])
        });
    }
    if let (Some(&d), Some(&s)) = (md.states.first(), md.states.last()) {
        let par = md.vars.iter().find(|v| v.is_parameter()).map_or(0, |v| v.vr);
        case("fmi2GetDirectionalDerivative of a parameter", Phase::Continuous, &|me| dd(me, &[d], &[par], &[1.0]));
        case("fmi2GetDirectionalDerivative with dvKnown = NaN", Phase::Continuous, &|me| {
            dd(me, &[d], &[s], &[f64::NAN])
        });
        case("fmi2GetDirectionalDerivative unknown vr", Phase::Continuous, &|me| {
            dd(me, &[md.unknown_vr()], &[s], &[1.0])
        });
    }
    case("a Co-Simulation FMU state set into a Model Exchange instance", Phase::Event, &|me| {
        let cs = me.i.fmu.instantiate("cs", false).expect("a CS instance");
        assert_eq!(cs.init(), OK);
        let (_, st) = cs.get_state();
        let (_, blob) = cs.serialize(st);
        cs.free_state(st);
        let (s, st) = me.i.deserialize(&blob);
        if s == OK {
            me.i.free_state(st);
        }
        s
    });
    // A positive control: a tunable change in event mode keeps the states.
    if let Some(tunable) = md.vars.iter().find(|v| v.tunable() && v.ty == crate::md::Ty::Real) {
        let i = instance(f, "me-ok").expect("a valid ME instantiation");
        let me = Me::of(&i);
        let mut ok = me.start() == OK;
        let (_, x) = me.states();
        ok &= me.enter_event_mode() == OK;
        let to = tunable.max.unwrap_or(1.0).min(tunable.start_f64().unwrap_or(0.0) + 0.5);
        ok &= i.set_real(&[tunable.vr], &[to]) == OK;
        ok &= me.new_discrete_states() == OK && me.enter_continuous_time_mode() == OK;
        ok &= me.states().1 == x && me.derivatives().1.iter().all(|v| v.is_finite());
        out.push(Case {
            fmu: f.name.clone(),
            name: format!("ME: {} = {to} in EventMode keeps the states", tunable.name),
            expected: "ok",
            status: if ok { "fmi2OK".into() } else { "-".into() },
            message: String::new(),
            pass: ok,
        });
    }
    out
}

fn dd(me: &Me, unknowns: &[u32], knowns: &[u32], dv: &[f64]) -> Status {
    let mut dz = vec![0.0; unknowns.len()];
    // SAFETY: `me.i.c` is live; the arrays are valid for their lengths.
    unsafe {
        (me.i.api().get_directional_derivative)(
            me.i.c,
            unknowns.as_ptr(),
            unknowns.len(),
            knowns.as_ptr(),
            knowns.len(),
            dv.as_ptr(),
            dz.as_mut_ptr(),
        )
    }
}

/// What the random sequences found.
#[derive(Default, Debug)]
pub struct Report {
    pub sequences: usize,
    pub calls: u64,
    /// OK, Warning, Discard, Error, Fatal, invalid.
    pub statuses: [u64; 6],
    pub derivatives_ok: u64,
    pub violations: Vec<String>,
}

/// `sequences` random call sequences of up to `max_calls` calls on each FMU with Model
/// Exchange, from `seed`. Most start from a pooled instance restored (fmi2SetFMUstate)
/// to a state in continuous-time mode; one in ten instantiates afresh.
pub fn fuzz(fmus: &[Arc<Fmu>], sequences: usize, max_calls: usize, seed: u64, progress: &AtomicU64) -> Report {
    let mut rep = Report::default();
    for f in fmus.iter().filter(|f| f.me.is_some()) {
        let pool = instance(f, "me-pool").expect("a valid ME instantiation");
        assert_eq!(Me::of(&pool).start(), OK);
        let (_, start) = pool.get_state();
        for k in 0..sequences {
            progress.store(k as u64, Ordering::Relaxed);
            let mut rng = Rng::new(seed ^ (k as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
            let fresh = rng.chance(0.1);
            let own;
            let i = if fresh {
                own = instance(f, "me-fresh").expect("a valid ME instantiation");
                &own
            } else {
                assert_eq!(pool.set_state(start), OK);
                &pool
            };
            let n = rng.range(1, max_calls);
            let mut trace = Vec::new();
            for _ in 0..n {
                call(f, &Me::of(i), &mut rng, &mut trace, &mut rep, k);
            }
            rep.sequences += 1;
        }
        pool.free_state(start);
    }
    rep
}

fn real(v: &Var, rng: &mut Rng) -> f64 {
    let start = v.start_f64().unwrap_or(0.0);
    match rng.below(8) {
        0 => *rng.pick(&[f64::NAN, f64::INFINITY, -1e300, 1e300, -0.0]),
        1 => v.min.unwrap_or(-1.0) - 1.0,
        2 => v.max.unwrap_or(1.0) + 1.0,
        _ => start * (1.0 + 0.2 * (rng.unit() - 0.5)),
    }
}

fn state_vector(me: &Me, rng: &mut Rng) -> Vec<f64> {
    let (_, mut x) = me.states();
    if x.iter().any(|v| !v.is_finite()) {
        x = vec![0.0; me.n];
    }
    for v in x.iter_mut() {
        *v += 1e-3 * (rng.unit() - 0.5);
    }
    match rng.below(10) {
        0 => {
            let k = rng.below(x.len());
            x[k] = *rng.pick(&[f64::NAN, f64::INFINITY, f64::NEG_INFINITY]);
        }
        1 => {
            let k = rng.below(x.len());
            x[k] = *rng.pick(&[1e300, -1e300, 1e30, 5e-324]);
        }
        2 => {
            // Far along the track, or behind its start: a solver stepping back.
            let last = x.len() - 1;
            x[last] = *rng.pick(&[-50.0, 1999.0, 2500.0, 40_000.0, 1e7]);
        }
        _ => {}
    }
    x
}

fn call(f: &Arc<Fmu>, me: &Me, rng: &mut Rng, trace: &mut Vec<String>, rep: &mut Report, seq: usize) {
    let md = &f.md;
    let i = me.i;
    let n0 = i.rec.len();
    let n = me.n;
    let (name, s): (String, Status) = match rng.below(22) {
        0..=3 => {
            let x = state_vector(me, rng);
            let nx = if rng.chance(0.1) { rng.below(n + 2) } else { n };
            let x = if nx > x.len() { [x, vec![0.0; nx - n]].concat() } else { x };
            (format!("fmi2SetContinuousStates(nx={nx})"), me.set_states(Some(&x), nx))
        }
        4..=7 => {
            let nx = if rng.chance(0.1) { rng.below(n + 2) } else { n };
            let (s, d) = me.get(me.api.get_derivatives, nx);
            if s == OK {
                rep.derivatives_ok += 1;
                if !d.iter().all(|v| v.is_finite()) {
                    rep.violations.push(format!("[{} seq {seq}] OK derivatives not finite: {d:?}", f.name));
                }
            }
            (format!("fmi2GetDerivatives(nx={nx})"), s)
        }
        8..=9 => {
            let back = 1e-3 * rng.below(1000) as f64;
            let t = *rng.pick(&[0.0, 0.5, back, -1.0, f64::NAN, 1e9]);
            (format!("fmi2SetTime({t})"), me.set_time(t))
        }
        10 => ("fmi2EnterEventMode".into(), me.enter_event_mode()),
        11 => ("fmi2NewDiscreteStates".into(), me.new_discrete_states()),
        12 => ("fmi2EnterContinuousTimeMode".into(), me.enter_continuous_time_mode()),
        13 => ("fmi2CompletedIntegratorStep".into(), me.completed_integrator_step()),
        14 => {
            let v = rng.pick(&md.vars.iter().filter(|v| v.ty == crate::md::Ty::Real).collect::<Vec<_>>()).to_owned();
            let x = real(v, rng);
            (format!("fmi2SetReal({}={x})", v.name), i.set_real(&[v.vr], &[x]))
        }
        15..=16 => {
            let outs = md.real_outputs();
            let (s, v) = i.get_real(&outs);
            if s == OK && !v.iter().all(|x| x.is_finite()) {
                rep.violations.push(format!("[{} seq {seq}] OK outputs not finite: {v:?}", f.name));
            }
            ("fmi2GetReal(outputs)".into(), s)
        }
        17 => {
            let (s, x) = me.states();
            if s == OK && !x.iter().all(|v| v.is_finite()) {
                rep.violations.push(format!("[{} seq {seq}] OK states not finite: {x:?}", f.name));
            }
            ("fmi2GetContinuousStates".into(), s)
        }
        18 => {
            let k = *rng.pick(&md.states);
            let u = *rng.pick(&md.real_outputs());
            let dv = if rng.chance(0.1) { f64::NAN } else { 1.0 };
            ("fmi2GetDirectionalDerivative".into(), dd(me, &[u], &[k], &[dv]))
        }
        19 => {
            let s = match rng.below(4) {
                0 => i.step(0.0, 1e-3),
                1 => i.init(),
                // SAFETY: `i.c` is live.
                2 => unsafe { (i.api().terminate)(i.c) },
                // SAFETY: `i.c` is live.
                _ => unsafe { (i.api().reset)(i.c) },
            };
            ("a common call (doStep, init, terminate or reset)".into(), s)
        }
        _ => {
            let (s, st) = i.get_state();
            let s2 = if s == OK { i.set_state(st) } else { s };
            if s == OK {
                i.free_state(st);
            }
            ("fmi2GetFMUstate + fmi2SetFMUstate".into(), s2)
        }
    };
    rep.calls += 1;
    rep.statuses[(s as usize).min(5)] += 1;
    trace.push(format!("{name} -> {}", status_name(s)));
    if !(0..=4).contains(&s) {
        rep.violations.push(format!("[{} seq {seq}] {name}: invalid status {s}; trace: {trace:?}", f.name));
    }
    if s >= ERROR && i.error_since(n0).is_none() {
        rep.violations.push(format!("[{} seq {seq}] {name}: {} without a logged error", f.name, status_name(s)));
    }
    if s == FATAL {
        rep.violations.push(format!("[{} seq {seq}] {name}: fmi2Fatal (a panic inside); trace: {trace:?}", f.name));
    }
}
