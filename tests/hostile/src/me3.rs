//! The hostile caller of FMI 3.0 Model Exchange, for every FMI 3.0 edition whose model
//! description has `<ModelExchange>`: named cases (calls out of order, states of the
//! wrong length, NaN and infinite states, NULL pointers, mismatched seed lengths,
//! functions of the other interface) and random call sequences over the ME and common
//! functions.
//!
//! A named case expects `fmi3Error` with a logged message, the continuous states as they
//! were, and an instance that goes on: into continuous-time mode, where the derivatives
//! at its states are finite. A random sequence checks, after every call, that the
//! status is an `fmi3Status`, that an error is logged, and that OK derivatives and states
//! are finite.

use crate::fmi3::{Case3, Fmu3, Status, Tally, I3};
use crate::fmu::{ERROR, OK};
use crate::me::{kept_and_usable, Phase};
use crate::rng::Rng;
use std::ffi::c_void;
use std::sync::atomic::AtomicU64;
use std::sync::Arc;

/// The Model Exchange calls on one FMI 3.0 instance.
pub struct Me3<'a> {
    pub i: &'a I3,
    pub n: usize,
}

impl<'a> Me3<'a> {
    pub fn of(i: &'a I3) -> Self {
        Me3 { i, n: i.f.states.len() }
    }
    fn api(&self) -> &crate::fmi3::Api3 {
        &self.i.f.api
    }
    pub fn set_time(&self, t: f64) -> Status {
        // SAFETY: `self.i.c` is live (an `I3`, freed only when it drops).
        unsafe { (self.api().set_time)(self.i.c, t) }
    }
    /// `fmi3SetContinuousStates(x, nx)` (NULL for `None`).
    pub fn set_states(&self, x: Option<&[f64]>, nx: usize) -> Status {
        if let Some(x) = x {
            assert!(x.len() >= nx);
        }
        let p = x.map_or(std::ptr::null(), |x| x.as_ptr());
        // SAFETY: `self.i.c` is live; `p` is NULL or valid for `nx` reads (asserted).
        unsafe { (self.api().set_continuous_states)(self.i.c, p, nx) }
    }
    fn get(&self, f: unsafe extern "C" fn(*mut c_void, *mut f64, usize) -> Status, nx: usize) -> (Status, Vec<f64>) {
        let mut out = vec![f64::NAN; nx.max(1)];
        // SAFETY: `self.i.c` is live; `out` has room for `nx` values.
        let s = unsafe { f(self.i.c, out.as_mut_ptr(), nx) };
        out.truncate(nx);
        (s, out)
    }
    pub fn states(&self) -> (Status, Vec<f64>) {
        self.get(self.api().get_continuous_states, self.n)
    }
    pub fn derivatives(&self) -> (Status, Vec<f64>) {
        self.get(self.api().get_derivatives, self.n)
    }
    pub fn enter_event_mode(&self) -> Status {
        // SAFETY: `self.i.c` is live.
        unsafe { (self.api().enter_event_mode)(self.i.c) }
    }
    pub fn update_discrete_states(&self) -> Status {
        let (mut a, mut b, mut c, mut d, mut e, mut t) = (9u8, 9u8, 9u8, 9u8, 9u8, f64::NAN);
        // SAFETY: `self.i.c` is live; six valid out-pointers.
        unsafe { (self.api().update_discrete_states)(self.i.c, &mut a, &mut b, &mut c, &mut d, &mut e, &mut t) }
    }
    pub fn enter_continuous_time_mode(&self) -> Status {
        // SAFETY: `self.i.c` is live.
        unsafe { (self.api().enter_continuous_time_mode)(self.i.c) }
    }
    pub fn completed_integrator_step(&self) -> Status {
        let (mut a, mut b) = (9u8, 9u8);
        // SAFETY: `self.i.c` is live; two valid out-pointers.
        unsafe { (self.api().completed_integrator_step)(self.i.c, 1, &mut a, &mut b) }
    }
    /// `fmi3GetDirectionalDerivative` with `n_seed` seed and `n_sens` sensitivity values
    /// passed (the arrays hold at least that many).
    pub fn dd(&self, unknowns: &[u32], knowns: &[u32], seed: &[f64], n_seed: usize, n_sens: usize) -> Status {
        let seed: Vec<f64> = seed.iter().copied().chain(std::iter::repeat(1.0)).take(n_seed.max(1)).collect();
        let mut out = vec![0.0; n_sens.max(1)];
        // SAFETY: `self.i.c` is live; each array holds the count passed with it.
        unsafe {
            (self.api().get_directional_derivative)(
                self.i.c,
                unknowns.as_ptr(),
                unknowns.len(),
                knowns.as_ptr(),
                knowns.len(),
                seed.as_ptr(),
                n_seed,
                out.as_mut_ptr(),
                n_sens,
            )
        }
    }
    /// Initialisation, the event iteration and continuous-time mode: the first non-OK.
    pub fn start(&self) -> Status {
        for s in [self.i.init(), self.update_discrete_states(), self.enter_continuous_time_mode()] {
            if s != OK {
                return s;
            }
        }
        OK
    }
}

/// Whether the instance goes on after the call under test: (back) into continuous-time
/// mode with the states `x` set, where the derivatives are OK and finite.
fn goes_on(me: &Me3, x: &[f64]) -> Result<(), String> {
    let _ = me.start();
    let _ = me.enter_event_mode();
    let _ = me.enter_continuous_time_mode();
    let s = me.set_states(Some(x), x.len());
    if s != OK {
        return Err(format!("fmi3SetContinuousStates afterwards: {s}"));
    }
    let (s, d) = me.derivatives();
    if s != OK || !d.iter().all(|v| v.is_finite()) {
        return Err(format!("derivatives afterwards: {s} {d:?}"));
    }
    Ok(())
}

/// The named Model Exchange cases of every FMU with it (each name starts "ME: ").
pub fn named(fmus: &[Arc<Fmu3>]) -> Vec<Case3> {
    let mut out = Vec::new();
    for f in fmus.iter().filter(|f| f.me) {
        named_of(f, &mut out);
    }
    out
}

fn named_of(f: &Arc<Fmu3>, out: &mut Vec<Case3>) {
    let n = f.states.len();
    assert!(n > 0, "{}: Model Exchange without continuous states", f.name);
    let mut case = |name: &str, phase: Phase, call: &dyn Fn(&Me3) -> Status| {
        let i = f.instantiate_me().expect("a valid ME instantiation");
        let me = Me3::of(&i);
        if phase != Phase::Instantiated {
            assert_eq!(me.start(), OK, "{}: ME start", f.name);
            if phase == Phase::Event {
                assert_eq!(me.enter_event_mode(), OK);
            }
        }
        let x0 = (phase != Phase::Instantiated).then(|| me.states().1);
        let before = i.errors();
        let status = call(&me);
        let logged = i.errors() > before;
        let mut message = if logged { i.last_text() } else { "(nothing logged)".into() };
        let mut pass = status == ERROR && logged;
        let started = || {
            let _ = me.start();
            me.states().1
        };
        if let Err(e) = kept_and_usable(x0, || me.states().1, started, |x| goes_on(&me, x)) {
            pass = false;
            message += &e;
        }
        out.push(Case3 { fmu: f.name.clone(), name: format!("ME: {name}"), status, message, pass });
    };
    let good = |me: &Me3| me.states().1;
    case("fmi3SetContinuousStates in Instantiated", Phase::Instantiated, &|me| me.set_states(Some(&vec![0.0; n]), n));
    case("fmi3SetContinuousStates in EventMode", Phase::Event, &|me| me.set_states(Some(&good(me)), n));
    case("fmi3SetContinuousStates with nx - 1", Phase::Continuous, &|me| me.set_states(Some(&good(me)), n - 1));
    case("fmi3SetContinuousStates with nx + 1", Phase::Continuous, &|me| {
        let mut x = good(me);
        x.push(0.0);
        me.set_states(Some(&x), n + 1)
    });
    case("fmi3SetContinuousStates x = NULL", Phase::Continuous, &|me| me.set_states(None, n));
    for (what, bad) in [("NaN", f64::NAN), ("+Inf", f64::INFINITY), ("-Inf", f64::NEG_INFINITY)] {
        for k in [0, n / 2, n - 1] {
            case(&format!("fmi3SetContinuousStates x[{k}] = {what}"), Phase::Continuous, &|me| {
                let mut x = good(me);
                x[k] = bad;
                me.set_states(Some(&x), n)
            });
        }
    }
    let api = f.api;
    case("fmi3GetContinuousStateDerivatives in Instantiated", Phase::Instantiated, &|me| me.derivatives().0);
    case("fmi3GetContinuousStateDerivatives with nx - 1", Phase::Continuous, &|me| {
        me.get(api.get_derivatives, n - 1).0
    });
    case("fmi3GetContinuousStateDerivatives derivatives = NULL", Phase::Continuous, &|me| {
        // SAFETY: a live instance; NULL with nx > 0 is what is tested.
        unsafe { (api.get_derivatives)(me.i.c, std::ptr::null_mut(), n) }
    });
    case("fmi3GetContinuousStates with nx + 1", Phase::Event, &|me| me.get(api.get_continuous_states, n + 1).0);
    case("fmi3GetNominalsOfContinuousStates with nx - 1", Phase::Event, &|me| me.get(api.get_nominals, n - 1).0);
    case("fmi3GetEventIndicators with ni = 1", Phase::Continuous, &|me| me.get(api.get_event_indicators, 1).0);
    case("fmi3GetNumberOfContinuousStates(NULL)", Phase::Event, &|me| {
        // SAFETY: a live instance; the NULL out-pointer is what is tested.
        unsafe { (api.number_of_states)(me.i.c, std::ptr::null_mut()) }
    });
    case("fmi3SetTime(NaN)", Phase::Continuous, &|me| me.set_time(f64::NAN));
    case("fmi3SetTime(Inf)", Phase::Event, &|me| me.set_time(f64::INFINITY));
    case("fmi3SetTime in Instantiated", Phase::Instantiated, &|me| me.set_time(1.0));
    case("fmi3UpdateDiscreteStates in ContinuousTimeMode", Phase::Continuous, &|me| me.update_discrete_states());
    case("fmi3UpdateDiscreteStates with a NULL out-pointer", Phase::Event, &|me| {
        let (mut a, mut b, mut c, mut d, mut t) = (0u8, 0u8, 0u8, 0u8, 0.0);
        // SAFETY: a live instance; one NULL out-pointer is what is tested.
        unsafe { (api.update_discrete_states)(me.i.c, &mut a, &mut b, &mut c, &mut d, std::ptr::null_mut(), &mut t) }
    });
    case("fmi3EnterContinuousTimeMode in Instantiated", Phase::Instantiated, &|me| me.enter_continuous_time_mode());
    case("fmi3EnterContinuousTimeMode in ContinuousTimeMode", Phase::Continuous, &|me| me.enter_continuous_time_mode());
    case("fmi3EnterEventMode in Instantiated", Phase::Instantiated, &|me| me.enter_event_mode());
    case("fmi3CompletedIntegratorStep in EventMode", Phase::Event, &|me| me.completed_integrator_step());
    case("fmi3CompletedIntegratorStep enterEventMode = NULL", Phase::Continuous, &|me| {
        let mut b = 0u8;
        // SAFETY: a live instance; the NULL out-pointer is what is tested.
        unsafe { (api.completed_integrator_step)(me.i.c, 1, std::ptr::null_mut(), &mut b) }
    });
    case("fmi3DoStep on a Model Exchange instance", Phase::Continuous, &|me| me.i.step(0.0, 1e-3).0);
    let tunable = f
        .vars
        .iter()
        .find(|v| v.ty == crate::fmi3::Ty3::Float64 && v.causality == "parameter" && v.variability == "tunable");
    if let Some(p) = tunable {
        let value: f64 = p.start.as_deref().and_then(|s| s.parse().ok()).unwrap_or(0.0);
        case(&format!("tunable {} set in ContinuousTimeMode", p.name), Phase::Continuous, &|me| {
            // SAFETY: a live instance; one value reference, one value.
            unsafe { (api.set_float64)(me.i.c, &p.vr, 1, &value, 1) }
        });
    }
    let (d, s) = (f.derivatives[0], f.states[n - 1]);
    let param = f.vars.iter().find(|v| v.causality == "parameter").map_or(0, |v| v.vr);
    case("fmi3GetDirectionalDerivative of a parameter", Phase::Continuous, &|me| me.dd(&[d], &[param], &[1.0], 1, 1));
    case("fmi3GetDirectionalDerivative with seed = NaN", Phase::Continuous, &|me| me.dd(&[d], &[s], &[f64::NAN], 1, 1));
    case("fmi3GetDirectionalDerivative of time", Phase::Continuous, &|me| me.dd(&[f.time_vr], &[s], &[1.0], 1, 1));
    case("fmi3GetDirectionalDerivative with nSeed != nKnowns", Phase::Continuous, &|me| {
        me.dd(&[d], &[s], &[1.0, 1.0], 2, 1)
    });
    case("fmi3GetDirectionalDerivative with nSensitivity != nUnknowns", Phase::Continuous, &|me| {
        me.dd(&[d], &[s], &[1.0], 1, 3)
    });
    case("a Co-Simulation instance's FMU state set into a Model Exchange instance", Phase::Event, &|me| {
        let cs = f.instantiate(false).expect("a CS instance");
        assert_eq!(cs.init(), OK);
        let (mut st, mut size) = (std::ptr::null_mut(), 0usize);
        // SAFETY: live instances; valid out-pointers; the buffer holds `size` bytes.
        unsafe {
            assert_eq!((api.get_fmu_state)(cs.c, &mut st), OK);
            assert_eq!((api.serialized_size)(cs.c, st, &mut size), OK);
            let mut buf = vec![0u8; size];
            assert_eq!((api.serialize)(cs.c, st, buf.as_mut_ptr(), size), OK);
            (api.free_fmu_state)(cs.c, &mut st);
            let mut mine = std::ptr::null_mut();
            let s = (api.deserialize)(me.i.c, buf.as_ptr(), size, &mut mine);
            if s == OK {
                (api.free_fmu_state)(me.i.c, &mut mine);
            }
            s
        }
    });

    // Positive controls.
    let control = |name: &str, ok: bool| Case3 {
        fmu: f.name.clone(),
        name: format!("ME: {name}"),
        status: if ok { OK } else { -1 },
        message: String::new(),
        pass: ok,
    };
    let i = f.instantiate_me().expect("a valid ME instantiation");
    let me = Me3::of(&i);
    let (mut nx, mut ni) = (usize::MAX, usize::MAX);
    // SAFETY: a live instance; valid out-pointers.
    let counted =
        unsafe { (api.number_of_states)(i.c, &mut nx) == OK && (api.number_of_event_indicators)(i.c, &mut ni) == OK };
    out.push(control(
        &format!("fmi3GetNumberOfContinuousStates = {nx}, of event indicators {ni}"),
        counted && nx == n && ni == 0,
    ));
    // 256 explicit Euler steps of 1/2048 s: finite states and derivatives throughout.
    let mut ok = me.start() == OK;
    let (_, mut x) = me.states();
    let h = 1.0 / 2048.0;
    for k in 0..256 {
        ok &= me.set_time(k as f64 * h) == OK && me.set_states(Some(&x), n) == OK;
        let (s, dx) = me.derivatives();
        ok &= s == OK && dx.iter().all(|v| v.is_finite()) && me.completed_integrator_step() == OK;
        x.iter_mut().zip(&dx).for_each(|(x, d)| *x += h * d);
    }
    out.push(control("256 explicit Euler steps with finite derivatives", ok && x.iter().all(|v| v.is_finite())));
    if let Some(p) = tunable {
        let to = p.max.unwrap_or(1.0).min(p.start.as_deref().and_then(|s| s.parse().ok()).unwrap_or(0.0) + 0.5);
        let (_, x) = me.states();
        let mut ok = me.enter_event_mode() == OK;
        // SAFETY: a live instance; one value reference, one value.
        ok &= unsafe { (api.set_float64)(i.c, &p.vr, 1, &to, 1) } == OK;
        ok &= me.update_discrete_states() == OK && me.enter_continuous_time_mode() == OK;
        ok &= me.states().1 == x && me.derivatives().1.iter().all(|v| v.is_finite());
        out.push(control(&format!("{} = {to} in EventMode keeps the states", p.name), ok));
    }
}

/// What the random sequences did.
#[derive(Debug, Default)]
pub struct Report {
    pub tally: Tally,
    pub derivatives_ok: u64,
}

/// `n` random Model Exchange call sequences of up to `max_calls` calls, spread over the
/// FMUs with Model Exchange; each on a fresh instance, most started into
/// continuous-time mode.
pub fn fuzz(fmus: &[Arc<Fmu3>], n: usize, max_calls: usize, seed: u64, progress: &AtomicU64) -> Report {
    let mut rep = Report::default();
    let me_fmus: Vec<&Arc<Fmu3>> = fmus.iter().filter(|f| f.me).collect();
    assert!(!me_fmus.is_empty(), "no FMI 3.0 FMU with Model Exchange");
    for k in 0..n {
        let f = me_fmus[k % me_fmus.len()];
        let mut rng = Rng::new(seed ^ (k as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
        let Some(i) = f.instantiate_me() else {
            rep.tally.violations.push(format!("sequence {k}: {} refused a valid ME instantiation", f.name));
            continue;
        };
        let me = Me3::of(&i);
        if rng.chance(0.7) && me.start() != OK {
            rep.tally.violations.push(format!("sequence {k}: {} refused a valid ME start", f.name));
            continue;
        }
        let mut states: Vec<*mut c_void> = Vec::new();
        for _ in 0..rng.range(1, max_calls) {
            let before = i.errors();
            let (what, status) = call(&me, &mut rng, &mut states, &mut rep);
            if !rep.tally.call(k, &f.name, &what, status, i.errors() > before, progress) {
                break;
            }
        }
        for mut s in states {
            // SAFETY: states this instance made.
            unsafe { (f.api.free_fmu_state)(i.c, &mut s) };
        }
        rep.tally.sequences += 1;
    }
    rep
}

/// One random call; (what, status).
fn call(me: &Me3, rng: &mut Rng, states: &mut Vec<*mut c_void>, rep: &mut Report) -> (String, Status) {
    let (i, f, n) = (me.i, &me.i.f, me.n);
    let api = f.api;
    let number = |rng: &mut Rng| *rng.pick(&[0.0, 1.0, -1.0, 1e300, -1e300, f64::NAN, f64::INFINITY, 0.5, 1e-3, 250.0]);
    let any_vr = |rng: &mut Rng| -> u32 {
        match rng.below(5) {
            0 => f.states[rng.below(n)],
            1 => f.derivatives[rng.below(n)],
            2 => rng.next_u64() as u32,
            3 => f.time_vr,
            _ => f.vars[rng.below(f.vars.len())].vr,
        }
    };
    let nx = match rng.below(8) {
        0 => rng.below(n + 3),
        _ => n,
    };
    match rng.below(18) {
        0 => (
            "fmi3SetTime".into(),
            me.set_time(if rng.chance(0.8) { rng.below(2000) as f64 * 1e-3 } else { number(rng) }),
        ),
        1 | 2 => {
            let (_, mut x) = me.states();
            x.resize(nx.max(n), 0.0);
            if rng.chance(0.3) {
                let k = rng.below(x.len());
                x[k] = number(rng);
            } else if let Some(v) = x.get_mut(n - 1) {
                *v += rng.below(500) as f64;
            }
            ("fmi3SetContinuousStates".into(), me.set_states(Some(&x), nx))
        }
        3 | 4 => {
            let (s, d) = me.get(api.get_derivatives, nx);
            if s == OK {
                rep.derivatives_ok += 1;
                if d.iter().any(|v| !v.is_finite()) {
                    rep.tally
                        .violations
                        .push(format!("{}: OK fmi3GetContinuousStateDerivatives, non-finite {d:?}", f.name));
                }
            }
            ("fmi3GetContinuousStateDerivatives".into(), s)
        }
        5 => {
            let (s, x) = me.get(api.get_continuous_states, nx);
            if s == OK && x.iter().any(|v| !v.is_finite()) {
                rep.tally.violations.push(format!("{}: OK fmi3GetContinuousStates, non-finite {x:?}", f.name));
            }
            ("fmi3GetContinuousStates".into(), s)
        }
        6 => ("fmi3GetNominalsOfContinuousStates".into(), me.get(api.get_nominals, nx).0),
        7 => ("fmi3GetEventIndicators".into(), me.get(api.get_event_indicators, rng.below(2)).0),
        8 => ("fmi3EnterEventMode".into(), me.enter_event_mode()),
        9 => ("fmi3UpdateDiscreteStates".into(), me.update_discrete_states()),
        10 => ("fmi3EnterContinuousTimeMode".into(), me.enter_continuous_time_mode()),
        11 => ("fmi3CompletedIntegratorStep".into(), me.completed_integrator_step()),
        12 => {
            let unknowns: Vec<u32> = (0..rng.range(0, 3)).map(|_| any_vr(rng)).collect();
            let knowns: Vec<u32> = (0..rng.range(0, 3)).map(|_| any_vr(rng)).collect();
            let seed: Vec<f64> = knowns.iter().map(|_| number(rng)).collect();
            let (ns, nu) = if rng.chance(0.85) { (knowns.len(), unknowns.len()) } else { (rng.below(4), rng.below(4)) };
            ("fmi3GetDirectionalDerivative".into(), me.dd(&unknowns, &knowns, &seed, ns, nu))
        }
        13 => {
            let vr = any_vr(rng);
            let (v, mut out) = (number(rng), 0.0);
            // SAFETY: a live instance; one value reference, one value.
            unsafe {
                if rng.chance(0.5) {
                    ("fmi3SetFloat64".into(), (api.set_float64)(i.c, &vr, 1, &v, 1))
                } else {
                    ("fmi3GetFloat64".into(), (api.get_float64)(i.c, &vr, 1, &mut out, 1))
                }
            }
        }
        14 => {
            let mut s = std::ptr::null_mut();
            // SAFETY: a live instance; a valid out-pointer.
            let st = unsafe { (api.get_fmu_state)(i.c, &mut s) };
            if st == OK {
                states.push(s);
            }
            ("fmi3GetFMUState".into(), st)
        }
        15 => {
            let s = states.last().copied().unwrap_or(0x1000 as *mut c_void);
            // SAFETY: a live instance; a state it made (or a forged pointer, refused).
            ("fmi3SetFMUState".into(), unsafe { (api.set_fmu_state)(i.c, s) })
        }
        16 => ("fmi3DoStep".into(), i.step(0.0, 1e-3).0),
        _ => match rng.below(4) {
            // SAFETY: a live instance.
            0 => ("fmi3Terminate".into(), unsafe { (api.terminate)(i.c) }),
            // SAFETY: a live instance.
            1 => ("fmi3Reset".into(), unsafe { (api.reset)(i.c) }),
            2 => ("start".into(), me.start()),
            // SAFETY: a live instance.
            _ => ("fmi3ExitInitializationMode".into(), unsafe { (api.exit_init)(i.c) }),
        },
    }
}
