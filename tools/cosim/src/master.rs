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
//! The master runs any [`Instance`]: the importer's FMU instances ([`System::new`]) or
//! in-process ones ([`System::with_instances`]).

use crate::error::{fail, BoxError, Error, Result};
use crate::fmu::{Fmu, Slave};
use crate::instance::{Instance, StepEnd};
use crate::variables::{Kind, Stage, Value, Var};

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
    pub f: Box<dyn Fn(f64) -> f64>,
}

/// A change at a given time (e.g. a damper failure that starts mid-run: a tunable
/// parameter set at the first communication point t_k ≥ `time`).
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

/// Keeps nothing (for benchmarks: the exchange without output writing).
pub struct NoRecorder;
impl Recorder for NoRecorder {
    fn record(&mut self, _: f64, _: &[f64], _: &[String]) -> Result<(), BoxError> {
        Ok(())
    }
    fn all_outputs(&self) -> bool {
        false
    }
}

/// Outputs in a Vec, every `every`-th communication point; String outputs too if
/// made [`MemoryRecorder::with_strings`] (one Vec per row, in `texts`).
pub struct MemoryRecorder {
    pub every: usize,
    pub rows: Vec<(f64, Vec<f64>)>,
    pub texts: Vec<Vec<String>>,
    strings: bool,
    n: usize,
}
impl MemoryRecorder {
    pub fn new(every: usize) -> Self {
        MemoryRecorder { every: every.max(1), rows: Vec::new(), texts: Vec::new(), strings: false, n: 0 }
    }
    pub fn with_strings(mut self) -> Self {
        self.strings = true;
        self
    }
    fn push(&mut self, t: f64, v: &[f64], s: &[String]) {
        self.rows.push((t, v.to_vec()));
        if self.strings {
            self.texts.push(s.to_vec());
        }
    }
}
impl Recorder for MemoryRecorder {
    fn record(&mut self, t: f64, v: &[f64], s: &[String]) -> Result<(), BoxError> {
        if self.n % self.every == 0 {
            self.push(t, v, s);
        }
        self.n += 1;
        Ok(())
    }
    fn record_final(&mut self, t: f64, v: &[f64], s: &[String]) -> Result<(), BoxError> {
        self.push(t, v, s);
        Ok(())
    }
    fn strings(&self) -> bool {
        self.strings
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
    events: Vec<(Event, usize, Var)>,
    row: Vec<f64>,
    sig_values: Vec<f64>,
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
        for c in connections {
            let (node, var) = input(&c.to)?;
            let col = format!("{}.{}", c.from.0, c.from.1);
            let Some(pos) = columns.iter().position(|x| *x == col) else {
                fail!(Connection, "connection source {col} is not an output");
            };
            if links.iter().any(|l| l.node == node && l.vr == var.vr && l.kind == var.kind) {
                fail!(Connection, "input {}.{} is connected twice", c.to.0, c.to.1);
            }
            links.push(Link { node, vr: var.vr, kind: var.kind, name: var.name, source: Source::Row(pos) });
        }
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
            _fmus: std::marker::PhantomData,
        })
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
        for n in &mut self.nodes {
            read_node(n, &mut self.row, &mut self.strings_row, strings)?;
        }
        Ok(())
    }

    fn eval_signals(&mut self, t: f64) -> Result<()> {
        for (i, s) in self.signals.iter().enumerate() {
            let v = (s.f)(t);
            if !v.is_finite() {
                fail!(Experiment, "master input is {v} at t = {t} s");
            }
            self.sig_values[i] = v;
        }
        Ok(())
    }

    fn write_inputs(&mut self, t: f64) -> Result<()> {
        self.eval_signals(t)?;
        for b in &mut self.batches {
            send(b, &mut self.nodes, &self.row, &self.sig_values)?;
        }
        Ok(())
    }

    /// In initialisation mode: two passes so that a chain A → B sees A's initial
    /// outputs computed from the initial inputs.
    fn initialise(&mut self, t0: f64) -> Result<()> {
        for _ in 0..2 {
            self.read_outputs(false)?;
            self.write_inputs(t0)?;
        }
        Ok(())
    }

    fn apply_events(&mut self, t: f64, h: f64) -> Result<()> {
        while let Some((ev, _, _)) = self.events.first() {
            if ev.time > t + 1e-9 * h {
                break;
            }
            let (ev, node, var) = self.events.remove(0);
            self.nodes[node].inst.set(&var, &ev.value)?;
            // The event may have set a connected input: send that FMU's inputs again.
            for b in self.batches.iter_mut().filter(|b| b.node == node) {
                b.sent = false;
            }
        }
        Ok(())
    }

    /// Runs the experiment; `progress(k, n)` is called now and then.
    pub fn run(&mut self, exp: &Experiment, rec: &mut dyn Recorder, progress: &mut dyn FnMut(u64, u64)) -> Result<End> {
        if !(exp.step > 0.0 && exp.step.is_finite() && exp.stop > exp.start) {
            fail!(Experiment, "bad experiment: start {} s, stop {} s, step {} s", exp.start, exp.stop, exp.step);
        }
        // A constant step (the detector samples at 1/h): the run ends at t0 + n·h.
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
        // mode now); master inputs and connections at t0.
        for node in &mut self.nodes {
            node.inst.setup(exp.start, exp.stop)?;
            for (var, value) in std::mem::take(&mut node.init_sets) {
                node.inst.set(&var, &value)?;
            }
        }
        self.apply_events(exp.start, exp.step)?;
        let strings = rec.strings();
        self.initialise(exp.start)?;
        for node in &mut self.nodes {
            node.inst.exit_init()?;
        }
        if !rec.all_outputs() {
            self.read_connected_only();
        }
        let every = (n / 200).max(1);
        let mut end = End::Stop;
        'steps: for k in 0..=n {
            let t = exp.start + k as f64 * exp.step;
            self.read_outputs(strings)?;
            rec.record(t, &self.row, &self.strings_row).map_err(Error::Recorder)?;
            if k == n {
                break;
            }
            self.apply_events(t, exp.step)?;
            self.write_inputs(t)?;
            for node in &mut self.nodes {
                let step = node.inst.do_step(t, exp.step).map_err(|e| step_error(e, node.inst.name(), t))?;
                if let StepEnd::Terminated(at) = step {
                    end = End::Terminated { element: node.inst.name().to_string(), time: at };
                    self.read_outputs(strings)?;
                    rec.record_final(at, &self.row, &self.strings_row).map_err(Error::Recorder)?;
                    break 'steps;
                }
            }
            if k % every == 0 {
                progress(k, n);
            }
        }
        progress(n, n);
        for node in &mut self.nodes {
            node.inst.terminate()?;
        }
        Ok(end)
    }
}

/// A step's failure names the element and the time (the importer's errors already do).
#[cold]
fn step_error(e: Error, element: &str, time: f64) -> Error {
    if e.names_element() {
        e
    } else {
        Error::Step { element: element.to_string(), time, source: Box::new(e) }
    }
}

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

/// Sets one batch of inputs if any of its values changed since it was last sent.
fn send<I: Instance>(b: &mut InputBatch, nodes: &mut [Node<I>], row: &[f64], sig: &[f64]) -> Result<()> {
    let mut changed = !b.sent;
    for (i, src) in b.sources.iter().enumerate() {
        let x = match *src {
            Source::Row(c) => row[c],
            Source::Signal(s) => sig[s],
        };
        changed |= x.to_bits() != b.real[i].to_bits();
        b.real[i] = x;
        if b.kind != Kind::Real {
            b.int[i] = if b.kind == Kind::Boolean { (x != 0.0) as i32 } else { x.round() as i32 };
        }
    }
    if !changed {
        return Ok(());
    }
    let inst = &mut nodes[b.node].inst;
    match b.kind {
        Kind::Real => inst.set_real(&b.vrs, &b.real)?,
        Kind::Boolean => inst.set_boolean(&b.vrs, &b.int)?,
        _ => inst.set_integer(&b.vrs, &b.int)?,
    }
    b.sent = true;
    Ok(())
}
