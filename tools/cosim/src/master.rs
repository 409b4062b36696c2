//! A fixed-step FMI 2.0 Co-Simulation master (Jacobi exchange).
//!
//! The call sequence is the standard's (FMI 2.0.4 §4.2.4): instantiate → set start
//! values → fmi2SetupExperiment → fmi2EnterInitializationMode → exchange values →
//! fmi2ExitInitializationMode → at every communication point t_k = t_0 + k·h: get all
//! outputs, apply scheduled changes and master inputs at t_k, set the connected inputs,
//! fmi2DoStep(t_k, h) on every instance → fmi2Terminate → fmi2FreeInstance.
//!
//! Start values are set at the stage FMI 2.0 allows for each (§2.2.7: before
//! initialisation, or in initialisation mode for those only allowed there); timed
//! changes during the run only to inputs and tunable parameters.
//!
//! An FMU that asks to terminate (`fmi2Discard` with `fmi2Terminated`) ends the run
//! normally: the outputs are recorded once more at its `fmi2LastSuccessfulTime`.
//! Any other `fmi2Discard`, or `fmi2Error`, stops the run with the FMU's message;
//! what was recorded up to the last good communication point is kept.
//! The master knows nothing about the models: names come from the model descriptions.
//!
//! Initialisation follows the connection graph: in initialisation mode the elements
//! are visited in dependency order (an element after every element whose outputs it
//! reads), each one's inputs set, then its outputs read, so that a chain of elements
//! with direct feedthrough starts from consistent values however long it is. Elements
//! on a cycle of connections are initialised together by two Gauss-Seidel passes with
//! a warning naming them (exact if the cycle has no direct feedthrough, which the
//! connections alone cannot tell). The steps themselves are Jacobi: every element
//! steps from the outputs all elements had at the communication point.
//!
//! The master runs any [`Instance`]: the importer's FMU instances ([`System::new`]) or
//! in-process ones ([`System::with_instances`]).
//!
//! [`System::run_pipelined`] runs the same steps with the elements at the head of the
//! system (those that read no other element's outputs) on a second thread, a block of
//! steps ahead; the results are the same bit for bit ([`pipeline`]).

use crate::error::{fail, BoxError, Error, ErrorKind, Result};
use crate::fmu::{Fmu, Slave};
use crate::instance::{Instance, StepEnd};
/// The recorders, in [`crate::record`], under the master's path too.
pub use crate::record::{CsvRecorder, MemoryRecorder, NoRecorder};
use crate::variables::{Kind, Stage, Value, Var};

pub mod pipeline;

/// A named instance of an FMU in the system.
pub struct Element<'a> {
    pub name: String,
    pub fmu: &'a Fmu,
    /// Start values (parameters and inputs) applied before initialisation.
    pub start: Vec<(String, Value)>,
}

/// output `from` of element `from.0` drives input `to` of element `to.0`.
#[derive(Clone, Debug)]
pub struct Connection {
    pub from: (String, String),
    pub to: (String, String),
}

/// A master-side input: `f(t)` is written to every listed (element, variable) at each
/// communication point (e.g. the speed profile, fed to both FMUs).
pub struct Signal {
    pub targets: Vec<(String, String)>,
    /// A function of t alone ([`System::run_pipelined`] evaluates it on both threads).
    pub f: Box<dyn Fn(f64) -> f64 + Send + Sync>,
}

/// A change at a given time (e.g. a fault that starts mid-run: a tunable parameter set
/// at the first communication point t_k ≥ `time`).
#[derive(Clone, Debug)]
pub struct Event {
    pub time: f64,
    pub element: String,
    pub variable: String,
    pub value: Value,
}

pub struct Experiment {
    pub start: f64,
    pub stop: f64,
    pub step: f64,
}

/// Receives the outputs at each communication point: time, then for every element (in
/// system order) its outputs in model-description order: the Real, Integer, Boolean
/// and Enumeration ones as numbers ([`System::columns`], [`System::kinds`]), the
/// String ones apart ([`System::string_columns`]; empty unless [`Recorder::strings`]).
pub trait Recorder {
    fn record(&mut self, t: f64, values: &[f64], strings: &[String]) -> Result<(), BoxError>;
    /// The last row, at the time an FMU asked to terminate: always kept.
    fn record_final(&mut self, t: f64, values: &[f64], strings: &[String]) -> Result<(), BoxError> {
        self.record(t, values, strings)
    }
    /// Whether String outputs are read (each is a copy of a text, every step).
    fn strings(&self) -> bool {
        false
    }
    /// Whether the recorder looks at every output; if not, the master reads only the
    /// outputs that feed connections (the exchange alone, for benchmarks).
    fn all_outputs(&self) -> bool {
        true
    }
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum End {
    /// At the stop time.
    Stop,
    /// An FMU asked to terminate (fmi2Terminated) at `time`, its last successful time.
    Terminated { element: String, time: f64 },
}

struct Node<I> {
    inst: I,
    /// Outputs by kind: value references and their positions in the row.
    real: (Vec<u32>, Vec<usize>),
    int: (Vec<u32>, Vec<usize>),
    boolean: (Vec<u32>, Vec<usize>),
    string: (Vec<u32>, Vec<usize>),
    buf_r: Vec<f64>,
    buf_i: Vec<i32>,
    buf_b: Vec<i32>,
    buf_s: Vec<String>,
    /// Start values FMI 2.0 allows only in initialisation mode, set there.
    init_sets: Vec<(Var, Value)>,
}

/// Where an input gets its value each step.
enum Source {
    Row(usize),
    Signal(usize),
}

struct Link {
    node: usize,
    vr: u32,
    kind: Kind,
    name: String,
    source: Source,
}

/// The inputs of one element of one kind, set in one call per step.
struct InputBatch {
    node: usize,
    kind: Kind,
    vrs: Vec<u32>,
    sources: Vec<Source>,
    real: Vec<f64>,
    int: Vec<i32>,
    /// The FMU holds `real` / `int` (set since, and nothing else set it): an
    /// unchanged batch is not sent again. A constant master signal, such as the speed
    /// of a constant-speed run, then costs no call per step.
    sent: bool,
}

/// One step of the initialisation: an element on its own, or the elements of a cycle
/// of connections together.
#[derive(Clone, Debug, PartialEq)]
enum Group {
    One(usize),
    Cycle(Vec<usize>),
}

/// The system ready to run: instantiated, wired. `I` is the kind of instance: the
/// importer's [`Slave`] unless made [`System::with_instances`].
pub struct System<'a, I: Instance = Slave<'a>> {
    nodes: Vec<Node<I>>,
    /// The column names of a row: `<element>.<output>`.
    pub columns: Vec<String>,
    /// The type of each column (Real, Integer, Boolean or Enumeration).
    pub kinds: Vec<Kind>,
    /// The String outputs, `<element>.<output>`.
    pub string_columns: Vec<String>,
    strings_row: Vec<String>,
    batches: Vec<InputBatch>,
    signals: Vec<Signal>,
    events: Events,
    row: Vec<f64>,
    sig_values: Vec<f64>,
    init: Vec<Group>,
    _fmus: std::marker::PhantomData<&'a Fmu>,
}

impl<'a> System<'a, Slave<'a>> {
    /// Instantiates every element's FMU (under the element's name) and wires the system.
    pub fn new(
        elements: &[Element<'a>],
        connections: &[Connection],
        signals: Vec<Signal>,
        events: Vec<Event>,
    ) -> Result<Self> {
        unique_names(elements.iter().map(|e| e.name.as_str()))?;
        let mut parts = Vec::with_capacity(elements.len());
        for e in elements {
            parts.push((e.fmu.instantiate(&e.name, false)?, e.start.clone()));
        }
        Self::with_instances(parts, connections, signals, events)
    }
}

fn unique_names<'n>(names: impl Iterator<Item = &'n str> + Clone) -> Result<()> {
    for (i, n) in names.clone().enumerate() {
        if names.clone().skip(i + 1).any(|o| o == n) {
            fail!(Connection, "element name '{n}' used twice");
        }
    }
    Ok(())
}

impl<I: Instance> System<'_, I> {
    /// Wires instantiated elements (each with its start values) into a system; the
    /// elements are named by [`Instance::name`].
    pub fn with_instances(
        parts: Vec<(I, Vec<(String, Value)>)>,
        connections: &[Connection],
        signals: Vec<Signal>,
        events: Vec<Event>,
    ) -> Result<Self> {
        unique_names(parts.iter().map(|(i, _)| i.name()))?;
        let mut nodes: Vec<Node<I>> = Vec::new();
        let mut columns = Vec::new();
        let mut kinds = Vec::new();
        let mut string_columns = Vec::new();
        for (mut inst, start) in parts {
            let mut init_sets = Vec::new();
            for (name, value) in &start {
                let v = inst.var(name)?.clone();
                if let Err(why) = v.settable_at_start() {
                    fail!(Settable, "{}.{name} cannot be given a start value: {why}", inst.name());
                }
                if v.settable(Stage::Instantiated).is_ok() {
                    inst.set(&v, value)?;
                } else {
                    init_sets.push((v, value.clone()));
                }
            }
            let mut node = Node {
                inst,
                real: Default::default(),
                int: Default::default(),
                boolean: Default::default(),
                string: Default::default(),
                buf_r: vec![],
                buf_i: vec![],
                buf_b: vec![],
                buf_s: vec![],
                init_sets,
            };
            let name = node.inst.name().to_string();
            for v in node.inst.variables().iter().filter(|v| v.is_output()) {
                let col = columns.len();
                let list = match v.kind {
                    Kind::Real => &mut node.real,
                    Kind::Integer | Kind::Enumeration => &mut node.int,
                    Kind::Boolean => &mut node.boolean,
                    Kind::String => {
                        node.string.0.push(v.vr);
                        node.string.1.push(string_columns.len());
                        string_columns.push(format!("{name}.{}", v.name));
                        continue;
                    }
                };
                list.0.push(v.vr);
                list.1.push(col);
                columns.push(format!("{name}.{}", v.name));
                kinds.push(v.kind);
            }
            node.buf_r = vec![0.0; node.real.0.len()];
            node.buf_i = vec![0; node.int.0.len()];
            node.buf_b = vec![0; node.boolean.0.len()];
            node.buf_s = vec![String::new(); node.string.0.len()];
            nodes.push(node);
        }
        let index = |name: &str| -> Result<usize> {
            match nodes.iter().position(|n| n.inst.name() == name) {
                Some(i) => Ok(i),
                None => fail!(Connection, "no element '{name}' in the system"),
            }
        };
        let input = |(el, var): &(String, String)| -> Result<(usize, Var)> {
            let i = index(el)?;
            let v = nodes[i].inst.var(var)?;
            if !v.is_input() {
                fail!(Connection, "{el}.{var} is not an input");
            }
            Ok((i, v.clone()))
        };
        let mut links: Vec<Link> = Vec::new();
        let mut edges = Vec::new();
        for c in connections {
            let (node, var) = input(&c.to)?;
            let col = format!("{}.{}", c.from.0, c.from.1);
            let Some(pos) = columns.iter().position(|x| *x == col) else {
                fail!(Connection, "connection source {col} is not an output");
            };
            if links.iter().any(|l| l.node == node && l.vr == var.vr && l.kind == var.kind) {
                fail!(Connection, "input {}.{} is connected twice", c.to.0, c.to.1);
            }
            edges.push((index(&c.from.0)?, node));
            links.push(Link { node, vr: var.vr, kind: var.kind, name: var.name, source: Source::Row(pos) });
        }
        // After the connections: in each batch the signals come last (see `send`).
        for (si, s) in signals.iter().enumerate() {
            for t in &s.targets {
                let (node, var) = input(t)?;
                links.push(Link { node, vr: var.vr, kind: var.kind, name: var.name, source: Source::Signal(si) });
            }
        }
        let mut evs = Vec::new();
        for ev in events {
            let i = index(&ev.element)?;
            let v = nodes[i].inst.var(&ev.variable)?.clone();
            if let Err(why) = v.settable(Stage::Step) {
                fail!(Settable, "{}.{} cannot be changed during the run: {why}", ev.element, ev.variable);
            }
            evs.push((ev, i, v));
        }
        evs.sort_by(|a, b| a.0.time.total_cmp(&b.0.time));
        let n = columns.len();
        let ns = signals.len();
        let mut batches: Vec<InputBatch> = Vec::new();
        for l in links {
            let kind = match l.kind {
                Kind::Enumeration => Kind::Integer,
                k => k,
            };
            if kind == Kind::String {
                fail!(Connection, "String input {} cannot be connected", l.name);
            }
            let b = match batches.iter_mut().position(|b| b.node == l.node && b.kind == kind) {
                Some(i) => &mut batches[i],
                None => {
                    batches.push(InputBatch {
                        node: l.node,
                        kind,
                        vrs: vec![],
                        sources: vec![],
                        real: vec![],
                        int: vec![],
                        sent: false,
                    });
                    batches.last_mut().unwrap()
                }
            };
            b.vrs.push(l.vr);
            b.sources.push(l.source);
            b.real.push(0.0);
            b.int.push(0);
        }
        let init = init_order(nodes.len(), &edges);
        for g in &init {
            if let Group::Cycle(members) = g {
                let names: Vec<&str> = members.iter().map(|&m| nodes[m].inst.name()).collect();
                // Once per process and cycle: a calibration runs the same system many times.
                static WARNED: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());
                let key = names.join(", ");
                let mut warned = WARNED.lock().unwrap_or_else(|p| p.into_inner());
                if warned.contains(&key) {
                    continue;
                }
                warned.push(key);
                log::warn!(
                    target: crate::LOG_TARGET,
                    "the connections between {} form a cycle: they are initialised by two fixed passes, exact only \
                     if the cycle has no direct feedthrough",
                    names.join(", ")
                );
            }
        }
        let strings_row = vec![String::new(); string_columns.len()];
        Ok(System {
            nodes,
            columns,
            kinds,
            string_columns,
            strings_row,
            batches,
            signals,
            events: evs,
            row: vec![0.0; n],
            sig_values: vec![0.0; ns],
            init,
            _fmus: std::marker::PhantomData,
        })
    }

    /// The order of initialisation: element names, one group per element, or several
    /// for the elements of a cycle of connections (initialised together).
    pub fn init_order(&self) -> Vec<Vec<&str>> {
        let name = |i: &usize| self.nodes[*i].inst.name();
        self.init
            .iter()
            .map(|g| match g {
                Group::One(i) => vec![name(i)],
                Group::Cycle(m) => m.iter().map(name).collect(),
            })
            .collect()
    }

    /// From now on read only the outputs that feed a connection.
    fn read_connected_only(&mut self) {
        let used: Vec<usize> = self
            .batches
            .iter()
            .flat_map(|b| b.sources.iter())
            .filter_map(|s| match s {
                Source::Row(c) => Some(*c),
                Source::Signal(_) => None,
            })
            .collect();
        let keep = |(vrs, cols): &mut (Vec<u32>, Vec<usize>)| {
            let (v, c): (Vec<u32>, Vec<usize>) =
                vrs.iter().zip(cols.iter()).filter(|(_, c)| used.contains(c)).map(|(v, c)| (*v, *c)).unzip();
            *vrs = v;
            *cols = c;
        };
        for n in &mut self.nodes {
            keep(&mut n.real);
            keep(&mut n.int);
            keep(&mut n.boolean);
            n.string = Default::default();
            n.buf_r.truncate(n.real.0.len());
            n.buf_i.truncate(n.int.0.len());
            n.buf_b.truncate(n.boolean.0.len());
        }
    }

    fn read_outputs(&mut self, strings: bool) -> Result<()> {
        read_nodes(&mut self.nodes, &mut self.row, &mut self.strings_row, strings)
    }

    fn eval_signals(&mut self, t: f64) -> Result<()> {
        eval_signals(&self.signals, &mut self.sig_values, t)
    }

    /// The inputs of one element, from the row and the master inputs as they are.
    fn write_inputs_of(&mut self, node: usize) -> Result<()> {
        for b in self.batches.iter_mut().filter(|b| b.node == node) {
            send(b, &mut self.nodes[node].inst, &self.row, &self.sig_values)?;
        }
        Ok(())
    }

    /// In initialisation mode: every element's inputs from its sources' outputs, in
    /// dependency order; the elements of a cycle by two passes.
    fn initialise(&mut self, t0: f64) -> Result<()> {
        self.eval_signals(t0)?;
        let init = std::mem::take(&mut self.init);
        for g in &init {
            match g {
                Group::One(i) => {
                    self.write_inputs_of(*i)?;
                    read_node(&mut self.nodes[*i], &mut self.row, &mut self.strings_row, false)?;
                }
                Group::Cycle(members) => {
                    for &m in members {
                        read_node(&mut self.nodes[m], &mut self.row, &mut self.strings_row, false)?;
                    }
                    for _ in 0..2 {
                        for &m in members {
                            self.write_inputs_of(m)?;
                            read_node(&mut self.nodes[m], &mut self.row, &mut self.strings_row, false)?;
                        }
                    }
                }
            }
        }
        self.init = init;
        Ok(())
    }

    fn apply_events(&mut self, t: f64, h: f64) -> Result<()> {
        Part { nodes: &mut self.nodes, batches: &mut self.batches, events: &mut self.events }.apply_events(t, h)
    }

    /// Runs the experiment; `progress(k, n)` is called now and then.
    pub fn run(&mut self, exp: &Experiment, rec: &mut dyn Recorder, progress: &mut dyn FnMut(u64, u64)) -> Result<End> {
        let n = self.start(exp, rec)?;
        let strings = rec.strings();
        let mut every = Countdown::new(n);
        let mut end = End::Stop;
        for k in 0..=n {
            let t = exp.start + k as f64 * exp.step;
            self.read_outputs(strings)?;
            rec.record(t, &self.row, &self.strings_row).map_err(|e| Error::new(ErrorKind::Recorder(e)))?;
            if k == n {
                break;
            }
            let mut all = Part { nodes: &mut self.nodes, batches: &mut self.batches, events: &mut self.events };
            all.prepare(&self.row, &mut self.sig_values, &self.signals, t, exp.step)?;
            if let Some((element, at)) = all.advance(t, exp.step)? {
                end = End::Terminated { element, time: at };
                self.read_outputs(strings)?;
                rec.record_final(at, &self.row, &self.strings_row).map_err(|e| Error::new(ErrorKind::Recorder(e)))?;
                break;
            }
            if every.due() {
                progress(k, n);
            }
        }
        progress(n, n);
        self.finish()?;
        Ok(end)
    }

    /// Checks the experiment and initialises every element; returns the number of
    /// steps.
    fn start(&mut self, exp: &Experiment, rec: &dyn Recorder) -> Result<u64> {
        if !(exp.step > 0.0 && exp.step.is_finite() && exp.stop > exp.start) {
            fail!(Experiment, "bad experiment: start {} s, stop {} s, step {} s", exp.start, exp.stop, exp.step);
        }
        // A constant step (an element may sample at 1/h): the run ends at t0 + n·h.
        let steps = (exp.stop - exp.start) / exp.step;
        let n = steps.round() as u64;
        if n == 0 || (steps - n as f64).abs() > 1e-6 * steps.max(1.0) {
            fail!(
                Experiment,
                "the duration {} s is not a whole number of steps of {} s",
                exp.stop - exp.start,
                exp.step
            );
        }
        // Initialisation: start values are set (those allowed only in initialisation
        // mode now); master inputs and connections at t0, in dependency order.
        for node in &mut self.nodes {
            node.inst.setup(exp.start, exp.stop)?;
            for (var, value) in std::mem::take(&mut node.init_sets) {
                node.inst.set(&var, &value)?;
            }
        }
        self.apply_events(exp.start, exp.step)?;
        self.initialise(exp.start)?;
        for node in &mut self.nodes {
            node.inst.exit_init()?;
        }
        if !rec.all_outputs() {
            self.read_connected_only();
        }
        Ok(n)
    }

    /// The events each element reported during the run (FMI 3.0: the times its steps
    /// returned early), by element name, in system order; elements without events are
    /// left out. Taken: a second call gives the events since the first.
    pub fn take_instance_events(&mut self) -> Vec<(String, Vec<f64>)> {
        self.nodes
            .iter_mut()
            .filter_map(|n| {
                let ev = n.inst.take_events();
                (!ev.is_empty()).then(|| (n.inst.name().to_string(), ev))
            })
            .collect()
    }

    /// fmi2Terminate on every element, in system order.
    fn finish(&mut self) -> Result<()> {
        for node in &mut self.nodes {
            node.inst.terminate()?;
        }
        Ok(())
    }
}

/// A step's failure names the element and the time (the importer's errors already do).
#[cold]
fn step_error(e: Error, element: &str, time: f64) -> Error {
    if e.names_element() {
        e
    } else {
        Error::new(ErrorKind::Step { element: element.to_string(), time, source: e })
    }
}

/// When to report progress: every n/200 steps, by a countdown (a division per step
/// costs more).
struct Countdown {
    every: u64,
    left: u64,
}

impl Countdown {
    fn new(n: u64) -> Countdown {
        Countdown { every: (n / 200).max(1), left: 0 }
    }

    /// Whether progress is due at this step (the first, then every `every`-th).
    #[inline(always)]
    fn due(&mut self) -> bool {
        let due = self.left == 0;
        if due {
            self.left = self.every;
        }
        self.left -= 1;
        due
    }
}

/// The outputs of `nodes` into their columns of `row` (and `strings_row`).
#[inline(always)]
fn read_nodes<I: Instance>(
    nodes: &mut [Node<I>],
    row: &mut [f64],
    strings_row: &mut [String],
    strings: bool,
) -> Result<()> {
    for n in nodes {
        read_node(n, row, strings_row, strings)?;
    }
    Ok(())
}

/// The master inputs at `t`.
fn eval_signals(signals: &[Signal], out: &mut [f64], t: f64) -> Result<()> {
    for (o, s) in out.iter_mut().zip(signals) {
        let v = (s.f)(t);
        if !v.is_finite() {
            fail!(Experiment, "master input is {v} at t = {t} s");
        }
        *o = v;
    }
    Ok(())
}

/// Every batch to its element (`batches[i].node` indexes `nodes`).
#[inline(always)]
fn send_all<I: Instance>(batches: &mut [InputBatch], nodes: &mut [Node<I>], row: &[f64], sig: &[f64]) -> Result<()> {
    for b in batches {
        send(b, &mut nodes[b.node].inst, row, sig)?;
    }
    Ok(())
}

/// Timed changes, in time order: the change, the index of its element, its variable.
type Events = Vec<(Event, usize, Var)>;

/// Elements, their input batches and their timed changes (`node` of a batch and of a
/// change index `nodes`): the whole system, or one thread's part of it.
struct Part<'p, I> {
    nodes: &'p mut [Node<I>],
    batches: &'p mut [InputBatch],
    events: &'p mut Events,
}

impl<I: Instance> Part<'_, I> {
    /// Before the step from `t`: the changes due, the master inputs, every element's
    /// inputs (those that changed).
    #[inline(always)]
    fn prepare(&mut self, row: &[f64], sig: &mut [f64], signals: &[Signal], t: f64, h: f64) -> Result<()> {
        self.apply_events(t, h)?;
        eval_signals(signals, sig, t)?;
        send_all(self.batches, self.nodes, row, sig)
    }

    /// The step from `t`: every element's, in system order; the element that asked to
    /// terminate, and when.
    #[inline(always)]
    fn advance(&mut self, t: f64, h: f64) -> Result<Option<(String, f64)>> {
        for node in self.nodes.iter_mut() {
            let step = node.inst.do_step(t, h).map_err(|e| step_error(e, node.inst.name(), t))?;
            if let StepEnd::Terminated(at) = step {
                return Ok(Some((node.inst.name().to_string(), at)));
            }
        }
        Ok(None)
    }

    /// Applies the changes due at `t` (one test when none is: the common step).
    #[inline]
    fn apply_events(&mut self, t: f64, h: f64) -> Result<()> {
        match self.events.first() {
            Some((ev, _, _)) if ev.time <= t + 1e-9 * h => self.apply_due_events(t, h),
            _ => Ok(()),
        }
    }

    #[cold]
    fn apply_due_events(&mut self, t: f64, h: f64) -> Result<()> {
        while let Some((ev, _, _)) = self.events.first() {
            if ev.time > t + 1e-9 * h {
                break;
            }
            let (ev, node, var) = self.events.remove(0);
            self.nodes[node].inst.set(&var, &ev.value)?;
            // The change may have set a connected input: send that FMU's inputs again.
            for b in self.batches.iter_mut().filter(|b| b.node == node) {
                b.sent = false;
            }
        }
        Ok(())
    }
}

#[inline(always)]
fn read_node<I: Instance>(n: &mut Node<I>, row: &mut [f64], strings_row: &mut [String], strings: bool) -> Result<()> {
    if strings && !n.string.0.is_empty() {
        n.inst.get_string(&n.string.0, &mut n.buf_s)?;
        for (v, &c) in n.buf_s.iter().zip(&n.string.1) {
            strings_row[c].clone_from(v);
        }
    }
    if !n.real.0.is_empty() {
        n.inst.get_real(&n.real.0, &mut n.buf_r)?;
        for (v, &c) in n.buf_r.iter().zip(&n.real.1) {
            row[c] = *v;
        }
    }
    if !n.int.0.is_empty() {
        n.inst.get_integer(&n.int.0, &mut n.buf_i)?;
        for (v, &c) in n.buf_i.iter().zip(&n.int.1) {
            row[c] = *v as f64;
        }
    }
    if !n.boolean.0.is_empty() {
        n.inst.get_boolean(&n.boolean.0, &mut n.buf_b)?;
        for (v, &c) in n.buf_b.iter().zip(&n.boolean.1) {
            row[c] = (*v != 0) as u8 as f64;
        }
    }
    Ok(())
}

/// Sets one batch of inputs if any of its values changed since it was last sent: its
/// values up to the last that changed. The connected inputs come first in a batch and
/// the master's signals last, so a constant signal (the speed of a constant-speed run)
/// is not sent again with the inputs that change every step.
#[inline(always)]
fn send<I: Instance>(b: &mut InputBatch, inst: &mut I, row: &[f64], sig: &[f64]) -> Result<()> {
    let mut upto = if b.sent { 0 } else { b.real.len() };
    for (i, (src, held)) in b.sources.iter().zip(b.real.iter_mut()).enumerate() {
        let x = match *src {
            Source::Row(c) => row[c],
            Source::Signal(s) => sig[s],
        };
        if x.to_bits() != held.to_bits() {
            upto = upto.max(i + 1);
        }
        *held = x;
    }
    if upto == 0 {
        return Ok(());
    }
    let (vrs, real) = (&b.vrs[..upto], &b.real[..upto]);
    if b.kind != Kind::Real {
        let boolean = b.kind == Kind::Boolean;
        for (i, &x) in b.int[..upto].iter_mut().zip(real) {
            *i = if boolean { (x != 0.0) as i32 } else { x.round() as i32 };
        }
    }
    match b.kind {
        Kind::Real => inst.set_real(vrs, real)?,
        Kind::Boolean => inst.set_boolean(vrs, &b.int[..upto])?,
        _ => inst.set_integer(vrs, &b.int[..upto])?,
    }
    b.sent = true;
    Ok(())
}

/// The initialisation order of `n` elements with connections `edges` (source element,
/// target element): the strongly connected components (Tarjan), in topological order,
/// the lowest element index first among those ready; a component of more than one
/// element, or one element feeding itself, is a cycle.
fn init_order(n: usize, edges: &[(usize, usize)]) -> Vec<Group> {
    let mut succ = vec![Vec::new(); n];
    for &(a, b) in edges {
        if !succ[a].contains(&b) {
            succ[a].push(b);
        }
    }
    // Tarjan's algorithm.
    struct T<'s> {
        succ: &'s [Vec<usize>],
        index: Vec<Option<usize>>,
        low: Vec<usize>,
        on_stack: Vec<bool>,
        stack: Vec<usize>,
        next: usize,
        comp: Vec<usize>,
        ncomp: usize,
    }
    fn visit(t: &mut T, v: usize) {
        t.index[v] = Some(t.next);
        t.low[v] = t.next;
        t.next += 1;
        t.stack.push(v);
        t.on_stack[v] = true;
        for i in 0..t.succ[v].len() {
            let w = t.succ[v][i];
            match t.index[w] {
                None => {
                    visit(t, w);
                    t.low[v] = t.low[v].min(t.low[w]);
                }
                Some(iw) if t.on_stack[w] => t.low[v] = t.low[v].min(iw),
                Some(_) => {}
            }
        }
        if Some(t.low[v]) == t.index[v] {
            while let Some(w) = t.stack.pop() {
                t.on_stack[w] = false;
                t.comp[w] = t.ncomp;
                if w == v {
                    break;
                }
            }
            t.ncomp += 1;
        }
    }
    let mut t = T {
        succ: &succ,
        index: vec![None; n],
        low: vec![0; n],
        on_stack: vec![false; n],
        stack: vec![],
        next: 0,
        comp: vec![0; n],
        ncomp: 0,
    };
    for v in 0..n {
        if t.index[v].is_none() {
            visit(&mut t, v);
        }
    }
    let (comp, nc) = (t.comp, t.ncomp);
    let mut members = vec![Vec::new(); nc];
    for v in 0..n {
        members[comp[v]].push(v);
    }
    // Kahn's algorithm on the components.
    let mut indeg = vec![0usize; nc];
    let mut csucc = vec![Vec::new(); nc];
    for (a, s) in succ.iter().enumerate() {
        for &b in s {
            let (ca, cb) = (comp[a], comp[b]);
            if ca != cb && !csucc[ca].contains(&cb) {
                csucc[ca].push(cb);
                indeg[cb] += 1;
            }
        }
    }
    let mut ready: std::collections::BTreeSet<(usize, usize)> =
        (0..nc).filter(|&c| indeg[c] == 0).map(|c| (members[c][0], c)).collect();
    let mut out = Vec::with_capacity(nc);
    while let Some((_, c)) = ready.pop_first() {
        let m = &members[c];
        out.push(if m.len() > 1 || succ[m[0]].contains(&m[0]) { Group::Cycle(m.clone()) } else { Group::One(m[0]) });
        for &d in &csucc[c] {
            indeg[d] -= 1;
            if indeg[d] == 0 {
                ready.insert((members[d][0], d));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn init_order_follows_the_connections() {
        // 3 → 1 → 0 → 2, element 4 on its own.
        let g = init_order(5, &[(3, 1), (1, 0), (0, 2)]);
        assert_eq!(g, vec![Group::One(3), Group::One(1), Group::One(0), Group::One(2), Group::One(4)]);
        // A cycle 1 ⇄ 2 fed by 0, feeding 3.
        let g = init_order(4, &[(0, 1), (1, 2), (2, 1), (2, 3)]);
        assert_eq!(g, vec![Group::One(0), Group::Cycle(vec![1, 2]), Group::One(3)]);
        // An element feeding itself is a cycle too.
        assert_eq!(init_order(1, &[(0, 0)]), vec![Group::Cycle(vec![0])]);
        assert_eq!(init_order(2, &[]), vec![Group::One(0), Group::One(1)]);
    }
}
