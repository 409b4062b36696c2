//! The master in process, on small Rust models behind the `Instance` trait (no FMU
//! binary): initialisation in the order of the connections, the fixed-step solution of
//! a Dahlquist model, and an element that fails or asks to terminate on request.

use cosim::master::pipeline::BLOCK as PIPELINE_BLOCK;
use cosim::master::{Connection, End, Event, Experiment, MemoryRecorder, Recorder, Signal, System};
use cosim::variables::{default_initial, Causality, Initial, Kind, Value, Var, Variability};
use cosim::{Error, ErrorKind, Instance, Result, StepEnd};

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Instantiated,
    Initialization,
    Stepping,
    Terminated,
}

/// What a toy does: its outputs from its inputs and state, and its step.
#[derive(Clone, Copy)]
enum Model {
    /// y = 2u + 1, direct feedthrough (computed whenever y is read).
    Gain,
    /// x' = -k x, explicit Euler over each communication step (as the Reference-FMUs'
    /// Dahlquist).
    Dahlquist,
    /// y = t; fails (or asks to terminate, if `terminate` is 1) in the step from
    /// `fail_at` on.
    Fails,
    /// y = u + w, direct feedthrough; every set of its inputs is logged in [`SETS`].
    Sum,
}

/// The thread every step of a toy named `where-…` ran on.
static STEPPED_ON: std::sync::Mutex<Vec<(String, String)>> = std::sync::Mutex::new(Vec::new());

thread_local! {
    /// The value references of each set of a `Sum` toy's inputs, in order (the master
    /// runs on the test's thread).
    static SETS: std::cell::RefCell<Vec<Vec<u32>>> = const { std::cell::RefCell::new(Vec::new()) };
}

struct Toy {
    name: String,
    model: Model,
    vars: Vec<Var>,
    /// Every variable's value by value reference (Integers and Booleans too).
    v: Vec<f64>,
    phase: Phase,
    steps: usize,
    /// A step failed: FMI 2.0 then allows only freeing the instance (fmi2Terminate errs).
    failed: bool,
}

fn var(name: &str, vr: u32, causality: Causality, variability: Variability, start: Option<f64>) -> Var {
    Var {
        name: name.into(),
        vr,
        kind: Kind::Real,
        causality,
        variability,
        initial: default_initial(causality, variability),
        start: start.map(Value::Real),
        declared_type: None,
        items: vec![],
        min: None,
        max: None,
    }
}

impl Toy {
    fn new(name: &str, model: Model) -> Toy {
        use Causality as C;
        use Variability as V;
        let vars = match model {
            Model::Gain => {
                vec![var("u", 0, C::Input, V::Continuous, Some(0.0)), var("y", 1, C::Output, V::Continuous, None)]
            }
            Model::Dahlquist => {
                let mut x = var("x", 0, C::Output, V::Continuous, Some(1.0));
                x.initial = Some(Initial::Exact);
                vec![x, var("k", 1, C::Parameter, V::Fixed, Some(1.0))]
            }
            Model::Fails => vec![
                var("y", 0, C::Output, V::Continuous, None),
                var("fail_at", 1, C::Parameter, V::Fixed, Some(f64::INFINITY)),
                var("terminate", 2, C::Parameter, V::Fixed, Some(0.0)),
            ],
            Model::Sum => vec![
                var("u", 0, C::Input, V::Continuous, Some(0.0)),
                var("w", 1, C::Input, V::Continuous, Some(0.0)),
                var("y", 2, C::Output, V::Continuous, None),
            ],
        };
        let v = vars.iter().map(|v| v.start.as_ref().map(Value::as_f64).unwrap_or(0.0)).collect();
        Toy { name: name.into(), model, vars, v, phase: Phase::Instantiated, steps: 0, failed: false }
    }

    fn eval(&mut self) {
        match self.model {
            Model::Gain => self.v[1] = 2.0 * self.v[0] + 1.0,
            Model::Sum => self.v[2] = self.v[0] + self.v[1],
            _ => {}
        }
    }

    fn get(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<()> {
        if self.phase == Phase::Instantiated || self.phase == Phase::Terminated {
            return Err(Error::new(ErrorKind::Failed(format!("{}: get in phase {:?}", self.name, self.phase))));
        }
        self.eval();
        for (o, &vr) in out.iter_mut().zip(vrs) {
            *o = self.v[vr as usize];
        }
        Ok(())
    }

    fn put(&mut self, vrs: &[u32], values: impl Iterator<Item = f64>) -> Result<()> {
        if self.phase == Phase::Terminated {
            return Err(Error::new(ErrorKind::Failed(format!("{}: set after terminate", self.name))));
        }
        for (&vr, x) in vrs.iter().zip(values) {
            self.v[vr as usize] = x;
        }
        if let Model::Sum = self.model {
            SETS.with(|s| s.borrow_mut().push(vrs.to_vec()));
        }
        Ok(())
    }
}

impl Instance for Toy {
    fn name(&self) -> &str {
        &self.name
    }
    fn variables(&self) -> &[Var] {
        &self.vars
    }
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<()> {
        self.get(vrs, out)
    }
    fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> Result<()> {
        let mut x = vec![0.0; vrs.len()];
        self.get(vrs, &mut x)?;
        out.iter_mut().zip(x).for_each(|(o, x)| *o = x as i32);
        Ok(())
    }
    fn get_boolean(&mut self, vrs: &[u32], out: &mut [i32]) -> Result<()> {
        self.get_integer(vrs, out)
    }
    fn get_string(&mut self, _: &[u32], _: &mut [String]) -> Result<()> {
        Err(Error::new(ErrorKind::Failed("no Strings".into())))
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        self.put(vrs, values.iter().copied())
    }
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<()> {
        self.put(vrs, values.iter().map(|&i| i as f64))
    }
    fn set_boolean(&mut self, vrs: &[u32], values: &[i32]) -> Result<()> {
        self.set_integer(vrs, values)
    }
    fn set_string(&mut self, _: &[u32], _: &[&str]) -> Result<()> {
        Err(Error::new(ErrorKind::Failed("no Strings".into())))
    }
    fn setup(&mut self, _: f64, _: f64) -> Result<()> {
        assert_eq!(self.phase, Phase::Instantiated, "{}: setup twice", self.name);
        self.phase = Phase::Initialization;
        Ok(())
    }
    fn exit_init(&mut self) -> Result<()> {
        assert_eq!(self.phase, Phase::Initialization, "{}: exit_init outside initialisation", self.name);
        self.phase = Phase::Stepping;
        Ok(())
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<StepEnd> {
        assert_eq!(self.phase, Phase::Stepping, "{}: do_step outside stepping", self.name);
        self.steps += 1;
        if self.name.starts_with("where-") {
            let thread = std::thread::current().name().unwrap_or("").to_string();
            STEPPED_ON.lock().unwrap().push((self.name.clone(), thread));
        }
        match self.model {
            Model::Gain | Model::Sum => {}
            Model::Dahlquist => self.v[0] += h * (-self.v[1] * self.v[0]),
            Model::Fails => {
                if t >= self.v[1] {
                    if self.v[2] != 0.0 {
                        return Ok(StepEnd::Terminated(t));
                    }
                    self.failed = true;
                    return Err(Error::new(ErrorKind::Failed("the model fails on request".into())));
                }
                self.v[0] = t + h;
            }
        }
        Ok(StepEnd::Done)
    }
    fn terminate(&mut self) -> Result<()> {
        if self.failed {
            return Err(Error::new(ErrorKind::Failed(format!("{}: fmi2Terminate after a failed step", self.name))));
        }
        assert_eq!(self.phase, Phase::Stepping, "{}: terminate outside stepping", self.name);
        self.phase = Phase::Terminated;
        Ok(())
    }
}

fn conn(a: &str, b: &str) -> Connection {
    Connection { from: (a.into(), "y".into()), to: (b.into(), "u".into()) }
}

fn run(sys: &mut System<Toy>, stop: f64, step: f64) -> (Result<End>, MemoryRecorder) {
    let mut rec = MemoryRecorder::new(1);
    let r = sys.run(&Experiment { start: 0.0, stop, step }, &mut rec as &mut dyn Recorder, &mut |_, _| {});
    (r, rec)
}

fn col(sys: &System<Toy>, name: &str) -> usize {
    sys.columns.iter().position(|c| c == name).unwrap_or_else(|| panic!("no column {name}"))
}

/// a → b → c → d, each y = 2u + 1 with direct feedthrough, a.u = 1: after
/// initialisation d.y = 2(2(2(2·1+1)+1)+1)+1 = 31, and only if the elements are
/// initialised in the order of the connections (two fixed initialisation passes would
/// give 7: two links of the chain). The elements are listed out of order.
#[test]
fn initialisation_follows_a_feedthrough_chain() {
    let parts = ["c", "a", "d", "b"]
        .iter()
        .map(|n| {
            let start = if *n == "a" { vec![("u".to_string(), Value::Real(1.0))] } else { vec![] };
            (Toy::new(n, Model::Gain), start)
        })
        .collect();
    let mut sys =
        System::with_instances(parts, &[conn("c", "d"), conn("a", "b"), conn("b", "c")], vec![], vec![]).unwrap();
    assert_eq!(sys.init_order(), vec![vec!["a"], vec!["b"], vec!["c"], vec!["d"]]);
    let (r, rec) = run(&mut sys, 0.5, 0.1);
    assert_eq!(r.unwrap(), End::Stop);
    let (a, b, c, d) = (col(&sys, "a.y"), col(&sys, "b.y"), col(&sys, "c.y"), col(&sys, "d.y"));
    let (t0, row) = &rec.rows[0];
    assert_eq!(*t0, 0.0);
    assert_eq!([row[a], row[b], row[c], row[d]], [3.0, 7.0, 15.0, 31.0], "the outputs right after initialisation");
    // Consistent from the start, the Jacobi steps keep the values.
    for (_, row) in &rec.rows {
        assert_eq!(row[d], 31.0);
    }
}

/// A master input at the head of the chain reaches its end within initialisation too.
#[test]
fn initialisation_carries_master_inputs_down_the_chain() {
    let parts = ["b", "a", "c"].iter().map(|n| (Toy::new(n, Model::Gain), vec![])).collect();
    let signal = Signal { targets: vec![("a".into(), "u".into())], f: Box::new(|t| 2.0 + t) };
    let mut sys = System::with_instances(parts, &[conn("b", "c"), conn("a", "b")], vec![signal], vec![]).unwrap();
    let (r, rec) = run(&mut sys, 1.0, 0.25);
    r.unwrap();
    // a.y = 5, b.y = 11, c.y = 23 at t = 0 from u = 2.
    assert_eq!(rec.rows[0].1[col(&sys, "c.y")], 23.0);
}

/// An element's inputs are set only when one has changed, and then up to the last that
/// changed: the connected input u every step (x decays), the master's constant signal w
/// once and again when it changes (at t = 0.5), not with every u; s.y = u + w.
#[test]
fn only_changed_inputs_are_sent() {
    let parts = vec![(Toy::new("d", Model::Dahlquist), vec![]), (Toy::new("s", Model::Sum), vec![])];
    let signal = Signal { targets: vec![("s".into(), "w".into())], f: Box::new(|t| if t < 0.5 { 3.0 } else { 4.0 }) };
    let c = Connection { from: ("d".into(), "x".into()), to: ("s".into(), "u".into()) };
    let mut sys = System::with_instances(parts, &[c], vec![signal], vec![]).unwrap();
    SETS.with(|s| s.borrow_mut().clear());
    let (r, rec) = run(&mut sys, 1.0, 0.25);
    assert_eq!(r.unwrap(), End::Stop);
    // Initialisation: both; t = 0: nothing changed; 0.25: u; 0.5: u and w; 0.75: u.
    let sets = SETS.with(|s| s.borrow().clone());
    assert_eq!(sets, vec![vec![0, 1], vec![0], vec![0, 1], vec![0]]);
    // Jacobi: s.y at t_k is from the inputs set at t_(k-1) (at t_0, from initialisation).
    let (x, y) = (col(&sys, "d.x"), col(&sys, "s.y"));
    for k in 0..rec.rows.len() {
        let (t, row) = &rec.rows[k];
        let (t_in, row_in) = &rec.rows[k.saturating_sub(1)];
        assert_eq!(row[y], row_in[x] + if *t_in < 0.5 { 3.0 } else { 4.0 }, "s.y at t = {t}");
    }
}

/// Keeps the library's warnings (the only `log` records of this test binary).
struct Warnings(std::sync::Mutex<Vec<String>>);
impl log::Log for Warnings {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, r: &log::Record) {
        if r.target() == cosim::LOG_TARGET {
            self.0.lock().unwrap().push(r.args().to_string());
        }
    }
    fn flush(&self) {}
}
static WARNINGS: Warnings = Warnings(std::sync::Mutex::new(Vec::new()));

/// A cycle of connections cannot be ordered: its elements are initialised together
/// (two passes) with a warning naming them, and the system runs.
#[test]
fn a_cycle_is_initialised_by_passes() {
    log::set_logger(&WARNINGS).unwrap();
    log::set_max_level(log::LevelFilter::Warn);
    let parts = ["a", "b", "c"].iter().map(|n| (Toy::new(n, Model::Gain), vec![])).collect();
    let mut sys =
        System::with_instances(parts, &[conn("a", "b"), conn("b", "a"), conn("b", "c")], vec![], vec![]).unwrap();
    assert_eq!(sys.init_order(), vec![vec!["a", "b"], vec!["c"]]);
    let w = WARNINGS.0.lock().unwrap().clone();
    assert!(w.len() == 1 && w[0].contains("the connections between a, b form a cycle"), "{w:?}");
    let (r, rec) = run(&mut sys, 0.2, 0.1);
    assert_eq!(r.unwrap(), End::Stop);
    assert_eq!(rec.rows.len(), 3);
}

/// x' = -k x by explicit Euler in each step of h: x_n = x_0 (1 - k h)^n at t_n = n h,
/// computed here independently of the master (x_0 an initial="exact" start value).
#[test]
fn dahlquist_follows_the_fixed_step_solution() {
    let (x0, k, h, stop) = (2.0, 3.0, 0.01, 1.0);
    let start = vec![("x".to_string(), Value::Real(x0)), ("k".to_string(), Value::Real(k))];
    let mut sys = System::with_instances(vec![(Toy::new("d", Model::Dahlquist), start)], &[], vec![], vec![]).unwrap();
    let (r, rec) = run(&mut sys, stop, h);
    assert_eq!(r.unwrap(), End::Stop);
    assert_eq!(rec.rows.len(), 101, "t = 0, h, …, 1 s");
    let x = col(&sys, "d.x");
    for (n, (t, row)) in rec.rows.iter().enumerate() {
        assert_eq!(*t, n as f64 * h, "the communication points are t0 + n h");
        let exact = x0 * (1.0 - k * h).powi(n as i32);
        assert!((row[x] - exact).abs() <= 1e-13 * exact.abs(), "t = {t}: x = {} against {exact}", row[x]);
    }
    assert!((rec.rows[100].1[x] - x0 * (-k * stop).exp()).abs() < 0.05, "and near the continuous solution");
}

/// An element that fails in a step: the error names it and the time, the rows up to
/// the step are kept, and nothing after it is stepped.
#[test]
fn a_failure_names_the_element_and_the_time() {
    let start = vec![("fail_at".to_string(), Value::Real(0.25))];
    let parts = vec![(Toy::new("ok", Model::Dahlquist), vec![]), (Toy::new("bad", Model::Fails), start)];
    let mut sys = System::with_instances(parts, &[], vec![], vec![]).unwrap();
    let (r, rec) = run(&mut sys, 1.0, 0.1);
    let e = r.unwrap_err();
    match e.kind() {
        ErrorKind::Step { element, time, source } => {
            assert_eq!(element, "bad");
            assert_eq!(*time, 3.0 * 0.1, "the step from t = 0.3 s (t0 + 3 h)");
            assert!(matches!(source.kind(), ErrorKind::Failed(_)));
        }
        e => panic!("not a step error: {e:?}"),
    }
    assert_eq!(e.report(), "bad failed at t = 0.30000000000000004 s: the model fails on request");
    assert_eq!(rec.rows.len(), 4, "rows at 0, 0.1, 0.2, 0.3 s");
}

/// An element that asks to terminate ends the run normally, with a last row at its
/// time.
#[test]
fn a_request_to_terminate_ends_the_run() {
    let start = vec![("fail_at".to_string(), Value::Real(0.45)), ("terminate".to_string(), Value::Real(1.0))];
    let mut sys = System::with_instances(vec![(Toy::new("f", Model::Fails), start)], &[], vec![], vec![]).unwrap();
    let (r, rec) = run(&mut sys, 1.0, 0.1);
    let end = r.unwrap();
    assert_eq!(end, End::Terminated { element: "f".into(), time: 5.0 * 0.1 });
    let times: Vec<f64> = rec.rows.iter().map(|r| r.0).collect();
    assert_eq!(times.len(), 7, "six communication points and the final row: {times:?}");
    assert_eq!(*times.last().unwrap(), 0.5);
}

/// Timed events set a parameter at the first communication point at or after them.
#[test]
fn events_and_refusals() {
    // A fixed parameter cannot change during the run.
    let ev = Event { time: 0.5, element: "d".into(), variable: "k".into(), value: Value::Real(2.0) };
    let e =
        System::with_instances(vec![(Toy::new("d", Model::Dahlquist), vec![])], &[], vec![], vec![ev]).err().unwrap();
    assert!(
        matches!(e.kind(), ErrorKind::Settable(_)) && e.to_string().contains("d.k cannot be changed during the run"),
        "{e}"
    );
    // An output the model computes cannot get a start value.
    let e = System::with_instances(
        vec![(Toy::new("g", Model::Gain), vec![("y".to_string(), Value::Real(1.0))])],
        &[],
        vec![],
        vec![],
    )
    .err()
    .unwrap();
    assert!(
        matches!(e.kind(), ErrorKind::Settable(_)) && e.to_string().contains("g.y cannot be given a start value"),
        "{e}"
    );
    // Wiring errors are connection errors.
    let two = || vec![(Toy::new("a", Model::Gain), vec![]), (Toy::new("b", Model::Gain), vec![])];
    for (conns, says) in [
        (vec![conn("a", "x")], "no element 'x' in the system"),
        (vec![conn("a", "b"), conn("b", "b")], "input b.u is connected twice"),
        (vec![Connection { from: ("a".into(), "u".into()), to: ("b".into(), "u".into()) }], "a.u is not an output"),
        (vec![Connection { from: ("a".into(), "y".into()), to: ("b".into(), "y".into()) }], "b.y is not an input"),
    ] {
        let e = System::with_instances(two(), &conns, vec![], vec![]).err().unwrap();
        assert!(matches!(e.kind(), ErrorKind::Connection(_)) && e.to_string().contains(says), "{e}");
    }
    let e = System::with_instances(two().into_iter().chain(two()).collect(), &[], vec![], vec![]).err().unwrap();
    assert!(e.to_string().contains("element name 'a' used twice"), "{e}");
}

/// Runs the system `make()` gives with [`System::run`] and with
/// [`System::run_pipelined`]: the same rows bit for bit, the same end or the same
/// error report, and the same inputs set on the `Sum` toys (which the main thread
/// steps). Returns what the one-thread run gave.
fn same_on_two_threads(make: impl Fn() -> System<'static, Toy>, stop: f64, step: f64) -> (Result<End>, MemoryRecorder) {
    let mut one = make();
    SETS.with(|s| s.borrow_mut().clear());
    let (r1, rec1) = run(&mut one, stop, step);
    let sets1 = SETS.with(|s| std::mem::take(&mut *s.borrow_mut()));
    let mut two = make();
    let mut rec2 = MemoryRecorder::new(1);
    let r2 = two.run_pipelined(&Experiment { start: 0.0, stop, step }, &mut rec2 as &mut dyn Recorder, &mut |_, _| {});
    let sets2 = SETS.with(|s| std::mem::take(&mut *s.borrow_mut()));
    let bits = |rec: &MemoryRecorder| -> Vec<(u64, Vec<u64>)> {
        rec.rows.iter().map(|(t, r)| (t.to_bits(), r.iter().map(|x| x.to_bits()).collect())).collect()
    };
    assert_eq!(rec1.rows.len(), rec2.rows.len(), "rows");
    assert!(bits(&rec1) == bits(&rec2), "the rows differ");
    let end = |r: &Result<End>| match r {
        Ok(e) => format!("{e:?}"),
        Err(e) => e.report(),
    };
    assert_eq!(end(&r1), end(&r2));
    assert_eq!(sets1, sets2, "the inputs set on the Sum toys");
    (r1, rec1)
}

fn link(a: &str, out: &str, b: &str, inp: &str) -> Connection {
    Connection { from: (a.into(), out.into()), to: (b.into(), inp.into()) }
}

/// Sources a (u changed by an event) and d (Dahlquist), then b ← a.y (changed by an
/// event), s ← d.x + b.y and c (u from a master signal): over less than a block, and
/// over three blocks and part of a fourth between the threads, the two-thread run is
/// the one-thread run, and the sources step on their own thread.
#[test]
fn two_threads_give_the_same_run() {
    let make = || {
        let parts = vec![
            (Toy::new("where-a", Model::Gain), vec![]),
            (Toy::new("where-d", Model::Dahlquist), vec![]),
            (Toy::new("where-b", Model::Gain), vec![]),
            (Toy::new("s", Model::Sum), vec![]),
            (Toy::new("where-c", Model::Gain), vec![]),
        ];
        let signal = Signal { targets: vec![("where-c".into(), "u".into())], f: Box::new(|t: f64| (7.0 * t).sin()) };
        let change = |time: f64, element: &str, x: f64| Event {
            time,
            element: element.into(),
            variable: "u".into(),
            value: Value::Real(x),
        };
        let events = vec![change(0.02, "where-a", 2.0), change(0.05, "where-b", 9.0), change(3.0, "where-a", -1.0)];
        let conns =
            [link("where-a", "y", "where-b", "u"), link("where-d", "x", "s", "u"), link("where-b", "y", "s", "w")];
        System::with_instances(parts, &conns, vec![signal], events).unwrap()
    };
    for steps in [100, 3 * PIPELINE_BLOCK + 100] {
        STEPPED_ON.lock().unwrap().clear();
        let (r, rec) = same_on_two_threads(make, steps as f64 / 1024.0, 1.0 / 1024.0);
        assert_eq!(r.unwrap(), End::Stop);
        assert_eq!(rec.rows.len(), steps + 1);
        let on = STEPPED_ON.lock().unwrap().clone();
        let main = std::thread::current().name().unwrap_or("").to_string();
        let sources = [("where-a", "cosim-sources"), ("where-d", "cosim-sources")];
        for (name, expected) in sources.into_iter().chain([("where-b", main.as_str()), ("where-c", main.as_str())]) {
            let threads: Vec<&String> = on.iter().filter(|(n, _)| n == name).map(|(_, t)| t).collect();
            // Each element's steps in the one-thread run (all on main), then in the two-thread run.
            assert_eq!(threads.len(), 2 * steps, "{name}");
            assert!(threads[..steps].iter().all(|t| *t == main.as_str()), "{name} in the one-thread run");
            assert!(threads[steps..].iter().all(|t| *t == expected), "{name} stepped on {:?}", threads[steps]);
        }
    }
}

/// A source that fails, or asks to terminate, in a step of the second block between
/// the threads; an element after the sources that does: the rows, the end and the
/// error are the one-thread run's.
#[test]
fn two_threads_end_as_one_does() {
    let h = 1.0 / 1024.0;
    let ends = [(true, 0.0), (true, 1.0), (false, 0.0), (false, 1.0)];
    // In the second block, at the last step of the first (the sources' outputs after
    // it open the next block) and early in the first.
    for (at, (fails_first, terminate)) in [PIPELINE_BLOCK + 37, PIPELINE_BLOCK - 1, 5]
        .map(|k| k as f64 * h)
        .into_iter()
        .flat_map(|at| ends.map(|e| (at, e)))
    {
        let make = move || {
            let f = (
                Toy::new("f", Model::Fails),
                vec![("fail_at".to_string(), Value::Real(at)), ("terminate".to_string(), Value::Real(terminate))],
            );
            let d = (Toy::new("d", Model::Dahlquist), vec![]);
            let g = (Toy::new("g", Model::Gain), vec![]);
            let s = (Toy::new("s", Model::Sum), vec![]);
            // f first: a source; f last: after s, which reads d, so on the main thread.
            let parts = if fails_first { vec![f, d, g, s] } else { vec![d, g, s, f] };
            let conns = [link("d", "x", "g", "u"), link("g", "y", "s", "u"), link("d", "x", "s", "w")];
            System::with_instances(parts, &conns, vec![], vec![]).unwrap()
        };
        let (r, rec) = same_on_two_threads(make, 2.0 * at, h);
        if terminate == 1.0 {
            assert_eq!(r.unwrap(), End::Terminated { element: "f".into(), time: at });
        } else {
            assert!(r.unwrap_err().report().contains("the model fails on request"));
        }
        assert_eq!(rec.rows.last().unwrap().0, at);
    }
}

/// Another element asks to terminate at step 100; a source fails at step 103, a step
/// the one-thread loop never takes but the sources' thread does (it runs to its
/// block's end): the run ends as on one thread, and the failed source is not asked to
/// fmi2Terminate (the toy refuses that after a failed step).
#[test]
fn a_source_failing_past_the_end_is_not_terminated() {
    let h = 1.0 / 1024.0;
    let make = move || {
        let source = (Toy::new("src", Model::Fails), vec![("fail_at".to_string(), Value::Real(103.0 * h))]);
        let ender = (
            Toy::new("end", Model::Fails),
            vec![("fail_at".to_string(), Value::Real(100.0 * h)), ("terminate".to_string(), Value::Real(1.0))],
        );
        let g = (Toy::new("g", Model::Gain), vec![]);
        System::with_instances(vec![source, g, ender], &[link("src", "y", "g", "u")], vec![], vec![]).unwrap()
    };
    let (r, _) = same_on_two_threads(make, 1.0, h);
    assert_eq!(r.unwrap(), End::Terminated { element: "end".into(), time: 100.0 * h });
}

/// A system whose first element reads another's outputs has no sources ahead: it runs
/// on one thread, with the same results.
#[test]
fn without_sources_ahead_two_threads_is_one() {
    let make = || {
        let parts = vec![(Toy::new("g", Model::Gain), vec![]), (Toy::new("d", Model::Dahlquist), vec![])];
        System::with_instances(parts, &[link("d", "x", "g", "u")], vec![], vec![]).unwrap()
    };
    same_on_two_threads(make, 0.5, 0.01).0.unwrap();
}
