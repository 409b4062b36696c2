//! The same fixed-step Jacobi loop on two threads: the sources (the elements at the
//! head of the system that read no other element's outputs, such as a plant model fed
//! only by the master's signals) step on a thread of their own, up to [`BLOCK`] steps ahead,
//! and hand their outputs at every communication point to the main thread, which
//! steps the other elements and records.
//!
//! Every element gets the calls, with the values, that [`System::run`] makes, in the
//! same order for each element, so the results are the same bit for bit; only the
//! interleaving of calls between elements on different threads differs, which FMI 2.0
//! leaves to the master (each instance is called from one thread at a time). The ends
//! are the one-thread loop's too:
//! - an element of either part that fails at step k: the rows up to t_k are recorded,
//!   the error is the same;
//! - a source that asks to terminate in step k: the other elements do not take step
//!   k (they come after it in system order), the last row has the sources' outputs
//!   after the step;
//! - another element that asks to terminate in step k: the last row has the sources'
//!   outputs after their step k (they come before it in system order).
//!
//! The sources may have taken steps the one-thread loop would not have taken when
//! another element fails or ends the run; nothing of those steps is recorded, and a
//! source that failed in one of them is not asked to fmi2Terminate (FMI 2.0 allows
//! only freeing it then). When a source and another element both fail in the same
//! step (a timed change, a master input or an input set), the other element's error
//! may be reported where the one-thread loop reports the source's.
//!
//! What this asks of the elements beyond [`System::run`]: the master signals are
//! functions of t alone (each thread evaluates them), and an FMU with an instance
//! among the sources and another among the rest lets the two run at once (FMI 2.0
//! instances are independent; this project's FMUs are tested for it).

use super::{read_nodes, Countdown, End, Events, Experiment, Part, Recorder, Signal, Source, System};
use crate::error::{Error, ErrorKind, Result};
use crate::instance::Instance;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};

/// Communication points per block handed from the sources' thread to the main one (a
/// block, not a step, costs a hand-over between the threads: about 2 µs of waking).
pub const BLOCK: usize = 4096;

/// How the sources' thread ended before the stop time.
enum SourceEnd {
    /// Reading the outputs at step k failed (nothing is recorded at t_k).
    ReadFailed(Error),
    /// At step k, after its outputs were read: an event, an input or a step failed.
    StepFailed(u64, Error),
    /// At step k, element `element` asked to terminate at `at`; `values` are the
    /// sources' outputs after that step.
    Terminated { k: u64, element: String, at: f64, values: Vec<f64> },
}

/// The sources' outputs at `steps` consecutive communication points, `m` values each,
/// and how their thread ended, if it did after them.
struct Block {
    values: Vec<f64>,
    steps: usize,
    end: Option<SourceEnd>,
}

impl<I: Instance + Send> System<'_, I> {
    /// Runs the experiment as [`System::run`] does, with the same results bit for bit,
    /// the sources of the system on a second thread (see the module's documentation).
    /// A system that has no sources ahead of its other elements in system order, or
    /// whose sources have String outputs to record, runs on one thread.
    pub fn run_pipelined(
        &mut self,
        exp: &Experiment,
        rec: &mut dyn Recorder,
        progress: &mut dyn FnMut(u64, u64),
    ) -> Result<End> {
        let strings = rec.strings();
        let Some(s) =
            self.sources_ahead().filter(|&s| !(strings && self.nodes[..s].iter().any(|n| !n.string.0.is_empty())))
        else {
            return self.run(exp, rec, progress);
        };
        let n = self.start(exp, rec)?;
        // The columns the sources fill (after `start`: perhaps only the connected ones).
        let cols: Vec<usize> =
            self.nodes[..s].iter().flat_map(|d| d.real.1.iter().chain(&d.int.1).chain(&d.boolean.1)).copied().collect();
        let (mut a_batches, mut b_batches): (Vec<_>, Vec<_>) =
            std::mem::take(&mut self.batches).into_iter().partition(|b| b.node < s);
        let (mut a_events, mut b_events): (Events, Events) =
            std::mem::take(&mut self.events).into_iter().partition(|e| e.1 < s);
        // The other elements' batches and events index their own slice of the nodes.
        b_batches.iter_mut().for_each(|b| b.node -= s);
        b_events.iter_mut().for_each(|e| e.1 -= s);
        let (a_nodes, b_nodes) = self.nodes.split_at_mut(s);
        let signals = &self.signals;
        let row_len = self.row.len();
        let mut b = Part { nodes: b_nodes, batches: &mut b_batches, events: &mut b_events };
        let main = Main { row: &mut self.row, strings_row: &mut self.strings_row, sig: &mut self.sig_values, strings };
        let end = std::thread::scope(|scope| {
            let (tx, rx) = sync_channel::<Block>(4);
            let cols_a = &cols;
            let (batches, events) = (&mut a_batches, &mut a_events);
            let sources = std::thread::Builder::new()
                .name("cosim-sources".into())
                .spawn_scoped(scope, move || {
                    let mut a = Part { nodes: a_nodes, batches, events };
                    sources_loop(&mut a, signals, cols_a, row_len, exp, n, tx)
                })
                .map_err(|e| Error::new(ErrorKind::Failed(format!("cannot start the sources' thread: {e}"))))?;
            let mut feed = Feed { rx, block: Block { values: vec![], steps: 0, end: None }, pos: 0, m: cols.len() };
            let end = main_loop(&mut b, main, signals, &mut feed, &cols, exp, n, rec, progress);
            // The sources' thread stops at its next block once the receiver is gone.
            drop(feed);
            match sources.join() {
                Ok(failed) => end.map(|e| (e, failed)),
                Err(panic) => std::panic::resume_unwind(panic),
            }
        });
        b_batches.iter_mut().for_each(|b| b.node += s);
        b_events.iter_mut().for_each(|e| e.1 += s);
        self.batches = a_batches.into_iter().chain(b_batches).collect();
        self.events = a_events.into_iter().chain(b_events).collect();
        let (end, sources_failed) = end?;
        progress(n, n);
        if sources_failed {
            // The run ended well, so the sources failed in a step beyond its end: the
            // others are terminated, the sources only freed.
            for node in &mut self.nodes[s..] {
                node.inst.terminate()?;
            }
        } else {
            self.finish()?;
        }
        Ok(end)
    }

    /// The number of leading elements (in system order) that read no other element's
    /// outputs, if there are some and some elements follow them.
    fn sources_ahead(&self) -> Option<usize> {
        let fed = |i: usize| {
            self.batches.iter().any(|b| b.node == i && b.sources.iter().any(|s| matches!(s, Source::Row(_))))
        };
        let s = (0..self.nodes.len()).position(fed)?;
        (s > 0).then_some(s)
    }
}

/// The sources' thread: their outputs at every communication point into blocks.
/// Returns whether it stopped for a failure (read or step).
fn sources_loop<I: Instance>(
    a: &mut Part<'_, I>,
    signals: &[Signal],
    cols: &[usize],
    row_len: usize,
    exp: &Experiment,
    n: u64,
    tx: SyncSender<Block>,
) -> bool {
    let mut row = vec![0.0; row_len];
    let mut sig = vec![0.0; signals.len()];
    let fresh = || Vec::with_capacity(BLOCK * cols.len());
    let (mut values, mut steps, mut end) = (fresh(), 0, None);
    fn read<I: Instance>(a: &mut Part<'_, I>, row: &mut [f64]) -> Result<()> {
        read_nodes(a.nodes, row, &mut [], false)
    }
    for k in 0..=n {
        let t = exp.start + k as f64 * exp.step;
        if let Err(e) = read(a, &mut row) {
            end = Some(SourceEnd::ReadFailed(e));
            break;
        }
        values.extend(cols.iter().map(|&c| row[c]));
        steps += 1;
        if k == n {
            break;
        }
        match a.prepare(&row, &mut sig, signals, t, exp.step).and_then(|()| a.advance(t, exp.step)) {
            Ok(None) => {}
            Ok(Some((element, at))) => {
                end = Some(match read(a, &mut row) {
                    Ok(()) => SourceEnd::Terminated { k, element, at, values: cols.iter().map(|&c| row[c]).collect() },
                    Err(e) => SourceEnd::StepFailed(k, e),
                });
                break;
            }
            Err(e) => {
                end = Some(SourceEnd::StepFailed(k, e));
                break;
            }
        }
        if steps == BLOCK {
            if tx.send(Block { values: std::mem::replace(&mut values, fresh()), steps, end: None }).is_err() {
                return false; // the main thread has ended the run
            }
            steps = 0;
        }
    }
    let failed = matches!(end, Some(SourceEnd::ReadFailed(_) | SourceEnd::StepFailed(..)));
    let _ = tx.send(Block { values, steps, end });
    failed
}

/// The sources' outputs, communication point by communication point, on the main
/// thread.
struct Feed {
    rx: Receiver<Block>,
    block: Block,
    pos: usize,
    m: usize,
}

impl Feed {
    /// The sources' outputs at step k (the steps before have been taken), or the
    /// error that stopped them before.
    #[inline(always)]
    fn values(&mut self) -> Result<&[f64]> {
        while self.pos == self.block.steps {
            self.refill()?;
        }
        let v = &self.block.values[self.pos * self.m..(self.pos + 1) * self.m];
        self.pos += 1;
        Ok(v)
    }

    #[cold]
    fn refill(&mut self) -> Result<()> {
        match self.block.end.take() {
            Some(SourceEnd::ReadFailed(e)) => Err(e),
            Some(_) => {
                Err(Error::new(ErrorKind::Failed("the sources ended, yet their next outputs were asked".into())))
            }
            None => match self.rx.recv() {
                Ok(b) => {
                    self.block = b;
                    self.pos = 0;
                    Ok(())
                }
                Err(_) => Err(Error::new(ErrorKind::Failed("the sources' thread stopped".into()))),
            },
        }
    }

    /// After step k's outputs: how the sources ended in step k, if they did.
    #[inline(always)]
    fn ended_in(&mut self, k: u64) -> Option<SourceEnd> {
        if self.pos < self.block.steps {
            return None;
        }
        match &self.block.end {
            Some(SourceEnd::StepFailed(j, _)) | Some(SourceEnd::Terminated { k: j, .. }) if *j == k => {
                self.block.end.take()
            }
            _ => None,
        }
    }
}

/// The main thread's row, String row, master inputs and whether Strings are read.
struct Main<'m> {
    row: &'m mut Vec<f64>,
    strings_row: &'m mut Vec<String>,
    sig: &'m mut Vec<f64>,
    strings: bool,
}

/// The main thread: the other elements' steps and the records.
#[allow(clippy::too_many_arguments)]
fn main_loop<I: Instance>(
    b: &mut Part<'_, I>,
    m: Main<'_>,
    signals: &[Signal],
    feed: &mut Feed,
    cols: &[usize],
    exp: &Experiment,
    n: u64,
    rec: &mut dyn Recorder,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<End> {
    let Main { row, strings_row, sig, strings } = m;
    let recorder = |e| Error::new(ErrorKind::Recorder(e));
    let put = |row: &mut [f64], values: &[f64]| cols.iter().zip(values).for_each(|(&c, &v)| row[c] = v);
    let mut every = Countdown::new(n);
    for k in 0..=n {
        let t = exp.start + k as f64 * exp.step;
        put(row, feed.values()?);
        read_nodes(b.nodes, row, strings_row, strings)?;
        rec.record(t, row, strings_row).map_err(recorder)?;
        if k == n {
            break;
        }
        // The inputs at t_k first, as the one-thread loop sets every element's inputs
        // before any element steps (an element with direct feedthrough shows them).
        b.prepare(row, sig, signals, t, exp.step)?;
        // A request to terminate: the element, its time, the sources' outputs then.
        let ended = match feed.ended_in(k) {
            None => match b.advance(t, exp.step)? {
                // The sources took step k before it: their outputs at t_(k+1).
                Some((element, at)) => Some((element, at, feed.values()?.to_vec())),
                None => None,
            },
            Some(SourceEnd::Terminated { element, at, values, .. }) => Some((element, at, values)),
            Some(SourceEnd::StepFailed(_, e) | SourceEnd::ReadFailed(e)) => return Err(e),
        };
        if let Some((element, at, values)) = ended {
            put(row, &values);
            read_nodes(b.nodes, row, strings_row, strings)?;
            rec.record_final(at, row, strings_row).map_err(recorder)?;
            return Ok(End::Terminated { element, time: at });
        }
        if every.due() {
            progress(k, n);
        }
    }
    Ok(End::Stop)
}
