//! `bogie sweep`: many runs of one system from a scenario table, on all cores,
//! resumable, with one Parquet summary.
//!
//! - The table (CSV) has one row per run. Its columns: `run` (the run id), `duration`
//!   and `step` (s), `speed` (km/h, the master's speed signal, as `bogie simulate
//!   --speed`), `ELEMENT.VARIABLE` (a start value), `ELEMENT.VARIABLE@T` (the value is
//!   set at the first communication point at or after T s: a timed change). An empty
//!   cell leaves the variable at the system's value.
//! - Every row is checked against the model descriptions (name, causality, type,
//!   min/max, tunable for timed changes) before anything runs: one line per bad row.
//! - The runner is pluggable: [`SspRunner`] runs any SSP system in our master (the
//!   `Loaded` system of `bogie simulate --ssp`), one loaded copy per worker thread;
//!   [`StudyRunner`] is `bogie study`'s in-process monitoring system (the model and
//!   the detector library, with sensor noise and wheel lines).
//! - Each finished run is appended (and flushed) to `DIR/runs.tsv`, the journal; a
//!   sweep started again on the same `DIR` skips the runs the journal has (same id,
//!   same scenario). At the end `DIR/summary.parquet` is written from the journal, in
//!   table order: run, status (`ok` / `error`), error, wall_s, then the outputs.
//! - `--series`: the full time series of each run, `DIR/series/<run>.parquet`.

use crate::fmu::{Kind, Value, Var};
use crate::simulate::{Loaded, Scenario, Speed};
use crate::variables::{Causality, Variability};
use anyhow::{anyhow, bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::collections::{HashMap, HashSet};
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

#[derive(clap::Args, Debug, Clone)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    pub cmd: Option<SweepCmd>,
    #[command(flatten)]
    pub run: RunArgs,
}

#[derive(clap::Subcommand, Debug, Clone)]
pub enum SweepCmd {
    /// Write a full-factorial scenario table (CSV) to stdout or --out.
    Grid(GridArgs),
}

#[derive(clap::Args, Debug, Clone, Default)]
pub struct RunArgs {
    /// The SSP system to run (any FMUs our master imports).
    #[arg(long, conflicts_with = "in_process")]
    pub ssp: Option<PathBuf>,
    /// Run `bogie study`'s monitoring system in process instead (BogieTrack model +
    /// detector library, sensor noise and wheel lines unless the column `nuisance` is 0).
    #[arg(long)]
    pub in_process: bool,
    /// The scenario table (CSV, one run per row).
    #[arg(long)]
    pub scenarios: Option<PathBuf>,
    /// Output folder: runs.tsv (journal), summary.parquet, series/.
    #[arg(long, default_value = "out/sweep")]
    pub out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// A summary column [NAME=]STAT:ELEMENT.VARIABLE[@ELEMENT.CONDITION], STAT one of
    /// final, mean, rms, min, max, first_true (the first time the output is non-zero);
    /// @CONDITION: mean/rms/min/max only over the rows where CONDITION is true.
    /// Default: the monitoring system's verdict, suspect axle, alarm time and mean CCC
    /// (if the system has a detector), else the final value of every output.
    #[arg(long = "output")]
    pub outputs: Vec<String>,
    /// Also write every run's full time series, DIR/series/<run>.parquet.
    #[arg(long)]
    pub series: bool,
    /// Check the table and stop (one line per bad row).
    #[arg(long)]
    pub check: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

// ---- the scenario table -----------------------------------------------------------

/// What a table column is.
#[derive(Clone, Debug, PartialEq)]
pub enum Col {
    Run,
    Duration,
    Step,
    Speed,
    Nuisance,
    /// ELEMENT.VARIABLE: a start value.
    Start(String, String),
    /// ELEMENT.VARIABLE@T: a change at time T.
    Timed(String, String, f64),
}

/// One row: the run id and its non-empty cells.
#[derive(Clone, Debug)]
pub struct Row {
    /// Line in the CSV file (header = 1).
    pub line: usize,
    pub id: String,
    pub cells: Vec<(Col, String)>,
    /// A fingerprint of the cells: a resumed sweep re-runs a run whose row changed.
    pub key: String,
}

impl Row {
    pub fn number(&self, c: &Col) -> Result<Option<f64>> {
        match self.cells.iter().find(|(k, _)| k == c) {
            None => Ok(None),
            Some((_, v)) => v.trim().parse::<f64>().map(Some).map_err(|_| anyhow!("{c:?} = {v}: not a number")),
        }
    }
    pub fn starts(&self) -> impl Iterator<Item = (&str, &str, &str)> {
        self.cells.iter().filter_map(|(c, v)| match c {
            Col::Start(e, n) => Some((e.as_str(), n.as_str(), v.as_str())),
            _ => None,
        })
    }
    pub fn timed(&self) -> impl Iterator<Item = (&str, &str, f64, &str)> {
        self.cells.iter().filter_map(|(c, v)| match c {
            Col::Timed(e, n, t) => Some((e.as_str(), n.as_str(), *t, v.as_str())),
            _ => None,
        })
    }
}

fn column(name: &str) -> Result<Col> {
    let n = name.trim();
    Ok(match n {
        "run" => Col::Run,
        "duration" => Col::Duration,
        "step" => Col::Step,
        "speed" => Col::Speed,
        "nuisance" => Col::Nuisance,
        _ => {
            let (var, time) = match n.rsplit_once('@') {
                Some((v, t)) => {
                    let t: f64 = t
                        .trim()
                        .trim_end_matches('s')
                        .parse()
                        .map_err(|_| anyhow!("column '{n}': the time after @ is not a number"))?;
                    if !(t >= 0.0 && t.is_finite()) {
                        bail!("column '{n}': the time must be ≥ 0");
                    }
                    (v, Some(t))
                }
                None => (n, None),
            };
            let (e, v) = var.split_once('.').ok_or_else(|| {
                anyhow!("column '{n}': expected run, duration, step, speed, nuisance, ELEMENT.VARIABLE or ELEMENT.VARIABLE@SECONDS")
            })?;
            match time {
                Some(t) => Col::Timed(e.into(), v.into(), t),
                None => Col::Start(e.into(), v.into()),
            }
        }
    })
}

/// 64-bit FNV-1a (stable across builds, unlike std's hasher).
fn fnv(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3))
}

/// Reads a scenario table. Errors of the whole file (header) fail; row problems of
/// the id (duplicates, characters) are returned per row.
pub fn read_table(path: &Path) -> Result<(Vec<Row>, Vec<String>)> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    read_table_text(&text, &path.display().to_string())
}

/// [`read_table`] of the CSV text itself (`name` for the messages).
pub fn read_table_text(text: &str, name: &str) -> Result<(Vec<Row>, Vec<String>)> {
    let mut rd = csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(text.as_bytes());
    let header = rd.headers()?.clone();
    let cols: Vec<Col> = header.iter().map(column).collect::<Result<_>>().with_context(|| name.to_string())?;
    for (i, c) in cols.iter().enumerate() {
        if cols[..i].contains(c) {
            bail!("{name}: column '{}' appears twice", &header[i]);
        }
    }
    let mut rows = Vec::new();
    let mut bad = Vec::new();
    let mut seen = HashSet::new();
    for (i, rec) in rd.records().enumerate() {
        let line = i + 2;
        let rec = rec.with_context(|| format!("{name}: line {line}"))?;
        let mut cells = Vec::new();
        let mut id = (i + 1).to_string();
        for (c, v) in cols.iter().zip(rec.iter()) {
            if v.is_empty() {
                continue;
            }
            if *c == Col::Run {
                id = v.to_string();
            } else {
                cells.push((c.clone(), v.to_string()));
            }
        }
        let key = format!("{:016x}", fnv(&format!("{cells:?}")));
        if !id.chars().all(|c| c.is_ascii_alphanumeric() || "._-+".contains(c)) || id.starts_with('.') {
            bad.push(format!("line {line} (run {id}): the run id may only have letters, digits and . _ - +"));
        } else if !seen.insert(id.clone()) {
            bad.push(format!("line {line} (run {id}): the run id is used twice"));
        }
        rows.push(Row { line, id, cells, key });
    }
    Ok((rows, bad))
}

// ---- what a run gives -------------------------------------------------------------

/// A run's summary row.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    pub id: String,
    pub key: String,
    pub ok: bool,
    pub error: Option<String>,
    pub wall_s: f64,
    pub values: Vec<Option<f64>>,
}

/// A runner: checks rows and runs them; `State` is per worker thread.
pub trait Runner: Sync {
    type State;
    /// The output columns of the summary.
    fn columns(&self) -> Vec<String>;
    /// What is wrong with the row (empty: it can run).
    fn check(&self, row: &Row) -> Vec<String>;
    fn state(&self) -> Result<Self::State>;
    /// Runs the row: the output values, or the error that stopped it; with `series`,
    /// also the time series (column names with `time` first, rows).
    fn run(
        &self,
        st: &mut Self::State,
        row: &Row,
        series: bool,
    ) -> Result<(Vec<Option<f64>>, Option<crate::simulate::Run>)>;
}

// ---- the SSP runner ---------------------------------------------------------------

/// Checks a value for a variable (as the importer read it from the model
/// description): settable, type, range. Returns it as f64.
pub fn check_value(element: &str, name: &str, v: &Var, value: &str, timed: bool) -> Result<f64> {
    let full = format!("{element}.{name}");
    match (v.causality, timed, v.variability) {
        (Causality::Input, ..)
        | (Causality::Parameter, false, _)
        | (Causality::Parameter, true, Variability::Tunable) => {}
        (Causality::Parameter, true, var) => {
            bail!("{full} is a {} parameter: it cannot change during the run", var.name())
        }
        (c, ..) => bail!("{full} is {}: only parameters and inputs can be set", c.name()),
    }
    let s = value.trim();
    let x = match v.kind {
        Kind::Real => {
            s.parse::<f64>().ok().filter(|x| x.is_finite()).ok_or_else(|| anyhow!("{full} = {s}: not a number"))?
        }
        Kind::Integer | Kind::Enumeration => {
            s.parse::<i32>().map_err(|_| anyhow!("{full} = {s}: {name} is an Integer"))? as f64
        }
        Kind::Boolean => match s.to_ascii_lowercase().as_str() {
            "true" | "1" => 1.0,
            "false" | "0" => 0.0,
            _ => bail!("{full} = {s}: {name} is a Boolean (true/false)"),
        },
        Kind::String => bail!("{full} is a String: the sweep sets numbers and Booleans"),
    };
    if let Some(min) = v.min.filter(|&m| x < m) {
        bail!("{full} = {s} is below its minimum {min}");
    }
    if let Some(max) = v.max.filter(|&m| x > m) {
        bail!("{full} = {s} is above its maximum {max}");
    }
    Ok(x)
}

/// One summary column of the SSP runner.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputSpec {
    pub name: String,
    pub stat: Stat,
    pub var: String,
    pub when: Option<String>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Stat {
    Final,
    Mean,
    Rms,
    Min,
    Max,
    FirstTrue,
}

pub fn parse_output(s: &str) -> Result<OutputSpec> {
    let (name, rest) = match s.split_once('=') {
        Some((n, r)) => (Some(n.trim().to_string()), r),
        None => (None, s),
    };
    let (stat, var) = rest
        .split_once(':')
        .ok_or_else(|| anyhow!("--output {s}: expected [NAME=]STAT:ELEMENT.VARIABLE[@ELEMENT.CONDITION]"))?;
    let stat = match stat.trim() {
        "final" => Stat::Final,
        "mean" => Stat::Mean,
        "rms" => Stat::Rms,
        "min" => Stat::Min,
        "max" => Stat::Max,
        "first_true" => Stat::FirstTrue,
        x => bail!("--output {s}: unknown statistic '{x}' (final, mean, rms, min, max, first_true)"),
    };
    let (var, when) = match var.split_once('@') {
        Some((v, w)) => (v.trim().to_string(), Some(w.trim().to_string())),
        None => (var.trim().to_string(), None),
    };
    if when.is_some() && matches!(stat, Stat::Final | Stat::FirstTrue) {
        bail!("--output {s}: @CONDITION goes with mean, rms, min and max");
    }
    let name = name.unwrap_or_else(|| format!("{var}:{}", stat.name()));
    Ok(OutputSpec { name, stat, var, when })
}

impl Stat {
    fn name(self) -> &'static str {
        match self {
            Stat::Final => "final",
            Stat::Mean => "mean",
            Stat::Rms => "rms",
            Stat::Min => "min",
            Stat::Max => "max",
            Stat::FirstTrue => "first_true",
        }
    }
}

/// The monitoring system's summary: verdict, suspect axle, alarm time, mean CCC.
pub fn monitoring_outputs() -> Vec<OutputSpec> {
    [
        "verdict=final:detector.fault",
        "suspect_axle=final:detector.suspect_axle",
        "alarm_time=first_true:detector.fault",
        "mean_ccc=mean:detector.ccc@detector.valid",
    ]
    .iter()
    .map(|s| parse_output(s).unwrap())
    .collect()
}

/// Computes one output statistic over the rows of a run.
pub fn statistic(run: &crate::simulate::Run, o: &OutputSpec) -> Result<Option<f64>> {
    let i = run.col(&o.var)?;
    let w = o.when.as_deref().map(|w| run.col(w)).transpose()?;
    let sel = || run.rows.iter().filter(move |(_, r)| w.is_none_or(|w| r[w] != 0.0)).map(move |(_, r)| r[i]);
    let n = sel().count();
    Ok(match o.stat {
        Stat::Final => run.rows.last().map(|(_, r)| r[i]),
        Stat::FirstTrue => run.rows.iter().find(|(_, r)| r[i] != 0.0).map(|(t, _)| *t),
        _ if n == 0 => None,
        Stat::Mean => Some(sel().sum::<f64>() / n as f64),
        Stat::Rms => Some((sel().map(|x| x * x).sum::<f64>() / n as f64).sqrt()),
        Stat::Min => sel().reduce(f64::min),
        Stat::Max => sel().reduce(f64::max),
    })
}

/// Any SSP system in our master (what `bogie simulate --ssp` runs).
pub struct SspRunner {
    pub ssp: PathBuf,
    /// Elements and their variables.
    pub elements: Vec<(String, HashMap<String, Var>)>,
    pub outputs: Vec<OutputSpec>,
    pub default_step: f64,
    pub default_duration: f64,
    /// Worker threads started (each loads the system once).
    threads: AtomicUsize,
}

impl SspRunner {
    pub fn open(ssp: &Path, outputs: &[String]) -> Result<SspRunner> {
        let loaded = Loaded::open(Some(ssp), None)?;
        let mut elements = Vec::new();
        for (c, f) in loaded.ssd.components.iter().zip(&loaded.fmus) {
            elements
                .push((c.name.clone(), f.vars.iter().map(|v| (v.name.clone(), v.clone())).collect::<HashMap<_, _>>()));
        }
        let has = |e: &str, v: &str| elements.iter().any(|(n, vars)| n == e && vars.get(v).is_some_and(Var::is_output));
        let outputs: Vec<OutputSpec> = if !outputs.is_empty() {
            outputs.iter().map(|s| parse_output(s)).collect::<Result<_>>()?
        } else if ["fault", "suspect_axle", "ccc", "valid"].iter().all(|v| has("detector", v)) {
            monitoring_outputs()
        } else {
            let mut o = Vec::new();
            for (c, f) in loaded.ssd.components.iter().zip(&loaded.fmus) {
                for v in f.outputs().filter(|v| v.kind != crate::fmu::Kind::String) {
                    o.push(parse_output(&format!("final:{}.{}", c.name, v.name))?);
                }
            }
            o
        };
        for o in &outputs {
            for v in std::iter::once(&o.var).chain(o.when.as_ref()) {
                let (e, n) =
                    v.split_once('.').ok_or_else(|| anyhow!("--output {}: {v} is not ELEMENT.VARIABLE", o.name))?;
                if !has(e, n) {
                    bail!("--output {}: {v} is not an output of the system", o.name);
                }
            }
        }
        let ssd = &loaded.ssd;
        let default_step = ssd.step.or(loaded.fmus.iter().find_map(|f| f.default_step)).unwrap_or(1.0 / 2048.0);
        let default_duration = if ssd.stop > ssd.start { ssd.stop - ssd.start } else { 20.0 };
        Ok(SspRunner {
            ssp: ssp.to_path_buf(),
            elements,
            outputs,
            default_step,
            default_duration,
            threads: AtomicUsize::new(0),
        })
    }

    fn var(&self, e: &str, n: &str) -> Result<&Var> {
        let (_, vars) = self.elements.iter().find(|(x, _)| x == e).ok_or_else(|| {
            anyhow!(
                "{e}.{n}: the system has no element '{e}' (it has: {})",
                self.elements.iter().map(|x| x.0.as_str()).collect::<Vec<_>>().join(", ")
            )
        })?;
        vars.get(n).ok_or_else(|| anyhow!("{e}.{n}: element {e} has no variable '{n}'"))
    }

    fn scenario(&self, row: &Row) -> Result<Scenario> {
        let duration = row.number(&Col::Duration)?.unwrap_or(self.default_duration);
        let step = row.number(&Col::Step)?.unwrap_or(self.default_step);
        let kmh = row.number(&Col::Speed)?.unwrap_or_else(crate::scenario::start_speed_kmh);
        let mut sets = Vec::new();
        for (e, n, v) in row.starts() {
            sets.push((e.to_string(), n.to_string(), check_value(e, n, self.var(e, n)?, v, false)?));
        }
        let mut events = Vec::new();
        for (e, n, t, v) in row.timed() {
            let x = check_value(e, n, self.var(e, n)?, v, true)?;
            events.push(crate::master::Event { time: t, element: e.into(), variable: n.into(), value: Value::Real(x) });
        }
        Ok(Scenario {
            speed: Speed::Constant(kmh / 3.6),
            failures: vec![],
            seed: None,
            eta_adm: None,
            duration,
            step,
            every: 1,
            sets,
            events,
        })
    }
}

/// Checks what every runner checks: duration, step, speed.
fn check_common(row: &Row, p: &mut Vec<String>) {
    let mut pos = |c: Col, what: &str| match row.number(&c) {
        Ok(Some(x)) if !(x > 0.0 && x.is_finite()) => p.push(format!("{what} = {x}: must be > 0")),
        Ok(_) => {}
        Err(_) => p.push(format!("{what}: not a number")),
    };
    pos(Col::Duration, "duration");
    pos(Col::Step, "step");
    match row.number(&Col::Speed) {
        Ok(Some(x)) if !(x >= 0.0 && x.is_finite()) => p.push(format!("speed = {x}: must be ≥ 0 km/h")),
        Err(_) => p.push("speed: not a number".into()),
        _ => {}
    }
}

/// A worker thread's copy of the system and the tag of its element names.
pub struct SspState {
    loaded: Loaded,
    tag: String,
}

impl Runner for SspRunner {
    type State = SspState;

    fn columns(&self) -> Vec<String> {
        self.outputs.iter().map(|o| o.name.clone()).collect()
    }

    fn check(&self, row: &Row) -> Vec<String> {
        let mut p = Vec::new();
        check_common(row, &mut p);
        if row.cells.iter().any(|(c, _)| *c == Col::Nuisance) {
            p.push("nuisance: only the in-process runner (--in-process) adds sensor noise".into());
        }
        for (e, n, v) in row.starts() {
            if let Err(err) = self.var(e, n).and_then(|info| check_value(e, n, info, v, false)) {
                p.push(format!("{err:#}"));
            }
        }
        let duration = row.number(&Col::Duration).ok().flatten().unwrap_or(self.default_duration);
        for (e, n, t, v) in row.timed() {
            if let Err(err) = self.var(e, n).and_then(|info| check_value(e, n, info, v, true)) {
                p.push(format!("{err:#}"));
            }
            if t >= duration {
                p.push(format!("{e}.{n}@{t}: after the end of the run ({duration} s)"));
            }
        }
        if p.is_empty() {
            if let Ok(sc) = self.scenario(row) {
                let steps = sc.duration / sc.step;
                if (steps - steps.round()).abs() > 1e-6 * steps.max(1.0) || steps.round() < 1.0 {
                    p.push(format!("duration {} s is not a whole number of steps of {} s", sc.duration, sc.step));
                }
            }
        }
        p
    }

    /// Each worker thread loads its own copy of the system. The importer keeps an
    /// FMU's log messages by instance name, so the elements of thread k > 0 are named
    /// `NAME~k` (the names are mapped back in the results and messages): one run's
    /// messages are never taken for another's.
    fn state(&self) -> Result<SspState> {
        let k = self.threads.fetch_add(1, Ordering::Relaxed);
        let tag = if k == 0 { String::new() } else { format!("~{k}") };
        let mut loaded = Loaded::open(Some(&self.ssp), None)?;
        for c in &mut loaded.ssd.components {
            c.name += &tag;
        }
        for c in &mut loaded.ssd.connections {
            c.from.0 += &tag;
            c.to.0 += &tag;
        }
        Ok(SspState { loaded, tag })
    }

    fn run(
        &self,
        st: &mut SspState,
        row: &Row,
        series: bool,
    ) -> Result<(Vec<Option<f64>>, Option<crate::simulate::Run>)> {
        let mut sc = self.scenario(row)?;
        let tag = st.tag.clone();
        for s in &mut sc.sets {
            s.0 += &tag;
        }
        for e in &mut sc.events {
            e.element += &tag;
        }
        let untag = |text: String| -> String {
            if tag.is_empty() {
                return text;
            }
            self.elements.iter().fold(text, |t, (name, _)| t.replace(&format!("{name}{tag}"), name))
        };
        let mut run = st.loaded.run(&sc, &mut |_, _| {}).map_err(|e| anyhow!(untag(format!("{e:#}"))))?;
        if !tag.is_empty() {
            for c in &mut run.columns {
                if let Some((e, v)) = c.split_once('.') {
                    *c = format!("{}.{v}", e.strip_suffix(tag.as_str()).unwrap_or(e));
                }
            }
        }
        if let Some(e) = run.error.take() {
            let last = run.rows.last().map(|r| r.0).unwrap_or(0.0);
            bail!("{}; the run stopped at t = {last} s", untag(format!("{e:#}")));
        }
        let values = self.outputs.iter().map(|o| statistic(&run, o)).collect::<Result<_>>()?;
        Ok((values, series.then_some(run)))
    }
}

// ---- the study's runner: the monitoring system in process ---------------------------

/// `bogie study`'s runs: BogieTrack in process, sensor noise and wheel lines, the
/// detector library; the vehicle and detector of `base` plus the row's columns.
pub struct StudyRunner {
    pub base: crate::scenario::Setup,
    pub reference: Option<Arc<detector_core::reference::Reference>>,
    /// Refuse a reference made for other detector parameters (`bogie study
    /// --any-reference` uses it all the same).
    pub check_reference: bool,
    pub default_seed: i32,
}

/// The study runner's summary columns.
pub const STUDY_COLUMNS: [&str; 8] =
    ["verdict", "suspect_axle", "alarm_time", "mean_ccc", "bare", "any_fault", "any_bare", "windows"];

/// A study run: its record, its detector and the suspect axle a right verdict names.
pub struct StudyJob {
    pub setup: crate::scenario::Setup,
    pub cfg: detector_core::Config,
    pub spec: crate::scenario::RunSpec,
    pub want: i32,
}

impl StudyRunner {
    pub fn new(
        base: crate::scenario::Setup,
        reference: Option<Arc<detector_core::reference::Reference>>,
    ) -> StudyRunner {
        let default_seed =
            bogie_core::variables::MODEL.by_name("track.seed").map(|v| v.start_real() as i32).unwrap_or(1);
        StudyRunner { base, reference, check_reference: true, default_seed }
    }

    pub fn job(&self, row: &Row) -> Result<StudyJob> {
        let mut setup = self.base.clone();
        for (e, n, v) in row.starts() {
            if e != "bogie" && e != "detector" {
                bail!("{e}.{n}: the monitoring system has the elements bogie and detector");
            }
            setup.set_value(&format!("{e}.{n}"), v)?;
        }
        let (mut d1, mut d2, mut seed) = (0.0, 0.0, self.default_seed);
        for (n, x) in std::mem::take(&mut setup.bogie) {
            match n.as_str() {
                "damper1_failure" => d1 = x,
                "damper2_failure" => d2 = x,
                "track.seed" => seed = x as i32,
                _ => setup.bogie.push((n, x)),
            }
        }
        let mut onset = None;
        for (e, n, t, v) in row.timed() {
            if e != "bogie" || !matches!(n, "damper1_failure" | "damper2_failure") {
                bail!("{e}.{n}@{t}: the in-process runner changes only bogie.damper1_failure and bogie.damper2_failure during a run");
            }
            if (n == "damper1_failure" && d1 != 0.0) || (n == "damper2_failure" && d2 != 0.0) {
                bail!("bogie.{n}: failed from the start and again @{t}");
            }
            if onset.is_some_and(|o| o != t) {
                bail!("the in-process runner has one failure onset per run, not {} and {t}", onset.unwrap());
            }
            onset = Some(t);
            let mut s = crate::scenario::Setup::default();
            s.set_value(&format!("bogie.{n}"), v)?;
            let x = s.bogie_value(n).unwrap_or(0.0);
            if n == "damper1_failure" {
                d1 = x
            } else {
                d2 = x
            }
        }
        if onset.is_some() && (d1 != 0.0 || d2 != 0.0) && row.starts().any(|(_, n, _)| n.starts_with("damper")) {
            bail!("a failure from the start and one from an onset: the in-process runner has one onset per run");
        }
        let onset = onset.unwrap_or(0.0);
        let cfg = setup.detector_config()?;
        if let (Some(r), true) = (&self.reference, self.check_reference) {
            if let Err(m) = r.check_fits(&cfg) {
                bail!("the reference was made for {}", m.0.join(", "));
            }
        }
        let speed_kmh = row.number(&Col::Speed)?.unwrap_or_else(crate::scenario::start_speed_kmh);
        let duration = row.number(&Col::Duration)?.unwrap_or(24.0);
        let fs = 1.0 / row.number(&Col::Step)?.unwrap_or(1.0 / 2048.0);
        let nuisance = row.number(&Col::Nuisance)?.is_none_or(|x| x != 0.0);
        let want = crate::study::Condition { d1, d2 }.axle();
        Ok(StudyJob {
            setup,
            cfg,
            spec: crate::scenario::RunSpec { speed_kmh, d1, d2, onset, seed, duration, fs, nuisance },
            want,
        })
    }

    /// Runs the job: the study's outcome and the summary values.
    pub fn outcome(&self, job: &StudyJob) -> Result<crate::study::Outcome> {
        crate::study::run_one(&job.setup, job.cfg, self.reference.clone(), &job.spec, job.want)
    }
}

/// The summary values of a study outcome ([`STUDY_COLUMNS`]).
pub fn study_values(o: &crate::study::Outcome) -> Vec<Option<f64>> {
    let monitored: Vec<&detector_core::Output> = o.windows.iter().filter(|w| !w.learning).collect();
    let mean =
        (!monitored.is_empty()).then(|| monitored.iter().map(|w| w.eval.ccc).sum::<f64>() / monitored.len() as f64);
    let first = monitored.iter().find(|w| w.verdict.fault).map(|w| w.window_end);
    let b = |x: bool| Some(x as u8 as f64);
    vec![
        b(o.fault),
        Some(o.axle as f64),
        first,
        mean,
        b(o.bare),
        b(o.any_fault),
        b(o.any_bare),
        Some(o.windows.len() as f64),
    ]
}

impl Runner for StudyRunner {
    type State = ();

    fn columns(&self) -> Vec<String> {
        STUDY_COLUMNS.iter().map(|s| s.to_string()).collect()
    }

    fn check(&self, row: &Row) -> Vec<String> {
        let mut p = Vec::new();
        check_common(row, &mut p);
        if let Err(e) = self.job(row) {
            p.push(format!("{e:#}"));
        }
        p
    }

    fn state(&self) -> Result<()> {
        Ok(())
    }

    fn run(&self, _: &mut (), row: &Row, series: bool) -> Result<(Vec<Option<f64>>, Option<crate::simulate::Run>)> {
        if series {
            bail!("--series: the in-process runner keeps no time series (run the SSP system)");
        }
        Ok((study_values(&self.outcome(&self.job(row)?)?), None))
    }
}

// ---- the engine -------------------------------------------------------------------

/// Runs `f` over `jobs` on `threads` threads (each with its own state from `init`),
/// with a progress bar and ETA; `done(i, r)` is called as each job finishes.
pub fn pool<T: Sync, S, R>(
    jobs: &[T],
    threads: usize,
    what: &str,
    quiet: bool,
    init: impl Fn() -> S + Sync,
    f: impl Fn(&mut S, &T) -> R + Sync,
    done: impl Fn(usize, R) + Sync,
) {
    let pb = if quiet { ProgressBar::hidden() } else { ProgressBar::new(jobs.len() as u64) };
    pb.set_style(
        ProgressStyle::with_template(&format!("{{bar:40}} {{pos}}/{{len}} {what}, {{elapsed}} elapsed, ETA {{eta}}"))
            .unwrap(),
    );
    let next = AtomicUsize::new(0);
    std::thread::scope(|s| {
        for _ in 0..threads.max(1).min(jobs.len().max(1)) {
            s.spawn(|| {
                let mut st = init();
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= jobs.len() {
                        break;
                    }
                    done(i, f(&mut st, &jobs[i]));
                    pb.inc(1);
                }
            });
        }
    });
    pb.finish_and_clear();
}

/// Runs one row with a runner: the summary (and the time series if asked).
pub fn run_row<R: Runner>(
    runner: &R,
    st: &mut Result<R::State>,
    row: &Row,
    series: bool,
) -> (Summary, Option<crate::simulate::Run>) {
    let t0 = Instant::now();
    let r = match st {
        Ok(s) => runner.run(s, row, series),
        Err(e) => Err(anyhow!("{e:#}")),
    };
    let wall_s = t0.elapsed().as_secs_f64();
    let (ok, error, values, run) = match r {
        Ok((v, run)) => (true, None, v, run),
        Err(e) => (false, Some(format!("{e:#}")), vec![None; runner.columns().len()], None),
    };
    (Summary { id: row.id.clone(), key: row.key.clone(), ok, error, wall_s, values }, run)
}

const JOURNAL: &str = "runs.tsv";
const JOURNAL_MAGIC: &str = "#bogie-sweep-journal-1";

fn escape(s: &str) -> String {
    s.replace('\\', "\\\\").replace('\t', "\\t").replace('\n', "\\n").replace('\r', "\\r")
}

fn unescape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    let mut it = s.chars();
    while let Some(c) = it.next() {
        if c == '\\' {
            match it.next() {
                Some('t') => o.push('\t'),
                Some('n') => o.push('\n'),
                Some('r') => o.push('\r'),
                Some(x) => o.push(x),
                None => {}
            }
        } else {
            o.push(c);
        }
    }
    o
}

impl Summary {
    /// One journal line (ends with END: a line cut short by a kill is not taken).
    pub fn line(&self) -> String {
        let mut f = vec![
            escape(&self.id),
            self.key.clone(),
            if self.ok { "ok".into() } else { "error".into() },
            escape(self.error.as_deref().unwrap_or("")),
            format!("{:?}", self.wall_s),
        ];
        f.extend(self.values.iter().map(|v| v.map(|x| format!("{x:?}")).unwrap_or_default()));
        f.push("END".into());
        f.join("\t") + "\n"
    }

    fn parse(l: &str, n: usize) -> Option<Summary> {
        let f: Vec<&str> = l.split('\t').collect();
        if f.len() != n + 6 || f[n + 5] != "END" {
            return None;
        }
        let values = f[5..5 + n]
            .iter()
            .map(|s| if s.is_empty() { Some(None) } else { s.parse().ok().map(Some) })
            .collect::<Option<Vec<_>>>()?;
        Some(Summary {
            id: unescape(f[0]),
            key: f[1].into(),
            ok: f[2] == "ok",
            error: (!f[3].is_empty()).then(|| unescape(f[3])),
            wall_s: f[4].parse().ok()?,
            values,
        })
    }
}

/// Reads the journal of `dir` (the runs done), or creates it with the header.
fn open_journal(dir: &Path, columns: &[String]) -> Result<(Vec<Summary>, std::fs::File)> {
    let path = dir.join(JOURNAL);
    let header = format!("{JOURNAL_MAGIC}\t{}", columns.iter().map(|c| escape(c)).collect::<Vec<_>>().join("\t"));
    let mut done = Vec::new();
    if path.exists() {
        let f = std::io::BufReader::new(std::fs::File::open(&path)?);
        let mut lines = f.lines();
        let first = lines.next().transpose()?.unwrap_or_default();
        if first != header {
            bail!(
                "{} holds a sweep with other summary columns ({}); use another --out",
                path.display(),
                first.split('\t').skip(1).collect::<Vec<_>>().join(", ")
            );
        }
        for l in lines {
            if let Some(s) = Summary::parse(&l?, columns.len()) {
                done.push(s);
            }
        }
        // A line cut short by a kill has no newline: start the next one on a new line.
        let bytes = std::fs::read(&path)?;
        let mut file = std::fs::OpenOptions::new().append(true).open(&path)?;
        if bytes.last() != Some(&b'\n') {
            file.write_all(b"\n")?;
        }
        Ok((done, file))
    } else {
        let mut file = std::fs::File::create(&path)?;
        file.write_all(format!("{header}\n").as_bytes())?;
        Ok((done, file))
    }
}

/// What a sweep did.
pub struct Report {
    pub total: usize,
    pub skipped: usize,
    pub ran: usize,
    pub failed: usize,
    pub summary: PathBuf,
}

/// Runs the rows not done yet, journaling each, then writes the summary Parquet.
pub fn sweep<R: Runner>(
    runner: &R,
    rows: &[Row],
    out: &Path,
    threads: usize,
    series: bool,
    quiet: bool,
) -> Result<Report> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let columns = runner.columns();
    let (done, journal) = open_journal(out, &columns)?;
    let mut by_id: HashMap<String, Summary> = HashMap::new();
    for s in done {
        by_id.entry(s.id.clone()).or_insert(s);
    }
    let todo: Vec<&Row> = rows.iter().filter(|r| by_id.get(&r.id).is_none_or(|s| s.key != r.key)).collect();
    for r in &todo {
        by_id.remove(&r.id);
    }
    if series {
        std::fs::create_dir_all(out.join("series"))?;
    }
    let journal = Mutex::new(journal);
    let results: Mutex<Vec<Summary>> = Mutex::new(Vec::new());
    let first_error: Mutex<Option<anyhow::Error>> = Mutex::new(None);
    pool(
        &todo,
        threads,
        "runs",
        quiet,
        || runner.state(),
        |st, row| {
            let (s, run) = run_row(runner, st, row, series);
            let w = match run {
                Some(run) => write_series(&out.join("series"), &row.id, &run),
                None => Ok(()),
            };
            (s, w)
        },
        |_, (s, w)| {
            let r = w.and_then(|_| {
                let mut j = journal.lock().unwrap();
                j.write_all(s.line().as_bytes())?;
                j.flush()?;
                Ok(())
            });
            match r {
                Ok(()) => results.lock().unwrap().push(s),
                Err(e) => {
                    first_error.lock().unwrap().get_or_insert(e);
                }
            }
        },
    );
    if let Some(e) = first_error.into_inner().unwrap() {
        return Err(e.context(format!("writing the results to {}", out.display())));
    }
    let new = results.into_inner().unwrap();
    let failed = new.iter().filter(|s| !s.ok).count();
    let ran = new.len();
    for s in new {
        by_id.insert(s.id.clone(), s);
    }
    let ordered: Vec<&Summary> = rows.iter().filter_map(|r| by_id.get(&r.id)).collect();
    let summary = out.join("summary.parquet");
    write_summary(&summary, &columns, &ordered)?;
    Ok(Report { total: rows.len(), skipped: rows.len() - todo.len(), ran, failed, summary })
}

// ---- Parquet ----------------------------------------------------------------------

/// A column for [`write_parquet`].
#[cfg_attr(windows, allow(dead_code))]
pub enum Column<'a> {
    Str(Vec<&'a str>),
    OptStr(Vec<Option<&'a str>>),
    F64(Vec<f64>),
    OptF64(Vec<Option<f64>>),
}

/// Windows: `bogie.exe` is a test tool (run under Wine) built without Parquet.
#[cfg(windows)]
pub fn write_parquet(path: &Path, _: &[(String, Column)]) -> Result<()> {
    bail!("{}: this bogie.exe has no Parquet writer (run sweeps with the Linux build)", path.display())
}

/// Writes one row group of plain columns (the parquet crate's column writers, no
/// Arrow), atomically: a temporary file renamed into place.
#[cfg(not(windows))]
pub fn write_parquet(path: &Path, cols: &[(String, Column)]) -> Result<()> {
    use parquet::basic::{LogicalType, Repetition, Type as Physical};
    use parquet::data_type::{ByteArray, ByteArrayType, DoubleType};
    use parquet::file::{properties::WriterProperties, writer::SerializedFileWriter};
    use parquet::schema::types::Type;
    let mut fields = Vec::new();
    for (name, c) in cols {
        let (ty, rep) = match c {
            Column::Str(_) => (Physical::BYTE_ARRAY, Repetition::REQUIRED),
            Column::OptStr(_) => (Physical::BYTE_ARRAY, Repetition::OPTIONAL),
            Column::F64(_) => (Physical::DOUBLE, Repetition::REQUIRED),
            Column::OptF64(_) => (Physical::DOUBLE, Repetition::OPTIONAL),
        };
        let mut b = Type::primitive_type_builder(name, ty).with_repetition(rep);
        if ty == Physical::BYTE_ARRAY {
            b = b.with_logical_type(Some(LogicalType::String));
        }
        fields.push(Arc::new(b.build()?));
    }
    let schema = Arc::new(Type::group_type_builder("schema").with_fields(fields).build()?);
    let tmp = path.with_extension("parquet.tmp");
    let file = std::fs::File::create(&tmp).with_context(|| format!("writing {}", tmp.display()))?;
    let mut w = SerializedFileWriter::new(file, schema, Arc::new(WriterProperties::builder().build()))?;
    let mut rg = w.next_row_group()?;
    let mut i = 0;
    while let Some(mut col) = rg.next_column()? {
        let def = |present: Vec<bool>| present.into_iter().map(|p| p as i16).collect::<Vec<i16>>();
        match &cols[i].1 {
            Column::Str(v) => {
                let b: Vec<ByteArray> = v.iter().map(|s| ByteArray::from(*s)).collect();
                col.typed::<ByteArrayType>().write_batch(&b, None, None)?;
            }
            Column::OptStr(v) => {
                let b: Vec<ByteArray> = v.iter().flatten().map(|s| ByteArray::from(*s)).collect();
                col.typed::<ByteArrayType>().write_batch(
                    &b,
                    Some(&def(v.iter().map(Option::is_some).collect())),
                    None,
                )?;
            }
            Column::F64(v) => {
                col.typed::<DoubleType>().write_batch(v, None, None)?;
            }
            Column::OptF64(v) => {
                let b: Vec<f64> = v.iter().flatten().copied().collect();
                col.typed::<DoubleType>().write_batch(&b, Some(&def(v.iter().map(Option::is_some).collect())), None)?;
            }
        }
        col.close()?;
        i += 1;
    }
    rg.close()?;
    w.close()?;
    std::fs::rename(&tmp, path)?;
    Ok(())
}

/// The summary Parquet: run, status, error, wall_s, the outputs.
pub fn write_summary(path: &Path, columns: &[String], rows: &[&Summary]) -> Result<()> {
    let mut cols = vec![
        ("run".to_string(), Column::Str(rows.iter().map(|s| s.id.as_str()).collect())),
        ("status".to_string(), Column::Str(rows.iter().map(|s| if s.ok { "ok" } else { "error" }).collect())),
        ("error".to_string(), Column::OptStr(rows.iter().map(|s| s.error.as_deref()).collect())),
        ("wall_s".to_string(), Column::F64(rows.iter().map(|s| s.wall_s).collect())),
    ];
    for (k, c) in columns.iter().enumerate() {
        cols.push((c.clone(), Column::OptF64(rows.iter().map(|s| s.values[k]).collect())));
    }
    write_parquet(path, &cols)
}

/// One run's time series: `time`, then every output.
pub fn write_series(dir: &Path, id: &str, run: &crate::simulate::Run) -> Result<()> {
    let mut cols = vec![("time".to_string(), Column::F64(run.times()))];
    for (k, c) in run.columns.iter().skip(1).enumerate() {
        cols.push((c.clone(), Column::F64(run.rows.iter().map(|(_, r)| r[k]).collect())));
    }
    write_parquet(&dir.join(format!("{id}.parquet")), &cols)
}

// ---- the command ------------------------------------------------------------------

/// Checks every row; the problems, one line per bad row.
pub fn check_rows<R: Runner>(runner: &R, rows: &[Row], mut bad: Vec<String>) -> Vec<String> {
    for r in rows {
        let p = runner.check(r);
        if !p.is_empty() {
            bad.push(format!("line {} (run {}): {}", r.line, r.id, p.join("; ")));
        }
    }
    bad.sort_by_key(|l| l.split_whitespace().nth(1).and_then(|n| n.parse::<usize>().ok()));
    bad
}

fn execute<R: Runner>(runner: &R, a: &RunArgs, rows: Vec<Row>, bad: Vec<String>) -> Result<()> {
    let bad = check_rows(runner, &rows, bad);
    if !bad.is_empty() {
        for l in &bad {
            eprintln!("{}: {l}", a.scenarios.as_deref().unwrap_or(Path::new("")).display());
        }
        bail!("{} of {} rows are bad; nothing was run", bad.len(), rows.len());
    }
    if a.check {
        println!("bogie sweep: {} rows, all good", rows.len());
        return Ok(());
    }
    let t0 = Instant::now();
    let threads = crate::study::threads(a.jobs);
    let r = sweep(runner, &rows, &a.out, threads, a.series, a.quiet)?;
    println!(
        "bogie sweep: {} runs, {} already done, {} run now on {threads} threads ({} failed) in {:.1} s; summary: {}",
        r.total,
        r.skipped,
        r.ran,
        r.failed,
        t0.elapsed().as_secs_f64(),
        r.summary.display()
    );
    Ok(())
}

pub fn run(a: &SweepArgs) -> Result<()> {
    if let Some(SweepCmd::Grid(g)) = &a.cmd {
        return grid(g);
    }
    let a = &a.run;
    let table = a
        .scenarios
        .as_deref()
        .ok_or_else(|| anyhow!("--scenarios TABLE.csv is needed (bogie sweep grid writes one)"))?;
    let (rows, bad) = read_table(table)?;
    if rows.is_empty() {
        bail!("{}: no scenarios", table.display());
    }
    match (&a.ssp, a.in_process) {
        (Some(ssp), _) => execute(&SspRunner::open(ssp, &a.outputs)?, a, rows, bad),
        (None, true) => {
            if !a.outputs.is_empty() {
                bail!("--output: the in-process runner has its fixed columns ({})", STUDY_COLUMNS.join(", "));
            }
            let base = crate::scenario::Setup::default();
            let reference = crate::study::load_reference(None, &base.detector_config()?)?;
            execute(&StudyRunner::new(base, reference), a, rows, bad)
        }
        (None, false) => {
            bail!("say what to run: --ssp FILE (any SSP system) or --in-process (bogie study's monitoring system)")
        }
    }
}

// ---- bogie sweep grid -------------------------------------------------------------

#[derive(clap::Args, Debug, Clone)]
pub struct GridArgs {
    /// A factor ELEMENT.VARIABLE[@T]=VALUES: a list (0,0.5,0.9), an integer range
    /// (1..20) or a range with a step (80:160:10).
    #[arg(long = "set")]
    pub sets: Vec<String>,
    /// Speeds in km/h (VALUES as for --set).
    #[arg(long)]
    pub speed: Option<String>,
    /// Durations in s (VALUES).
    #[arg(long)]
    pub duration: Option<String>,
    /// Steps in s (VALUES).
    #[arg(long)]
    pub step: Option<String>,
    /// Write the table here (default: stdout).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The values of a factor: `a,b,c`, `a..b` (integers), `a:b:step`.
pub fn values(s: &str) -> Result<Vec<String>> {
    let s = s.trim();
    let num = |x: &str| x.trim().parse::<f64>().map_err(|_| anyhow!("{s}: '{x}' is not a number"));
    if let Some((a, b)) = s.split_once("..") {
        let (a, b) = (
            a.trim().parse::<i64>().map_err(|_| anyhow!("{s}: a..b takes integers"))?,
            b.trim().parse::<i64>().map_err(|_| anyhow!("{s}: a..b takes integers"))?,
        );
        if b < a {
            bail!("{s}: empty range");
        }
        return Ok((a..=b).map(|i| i.to_string()).collect());
    }
    let p: Vec<&str> = s.split(':').collect();
    if p.len() == 3 {
        let (a, b, h) = (num(p[0])?, num(p[1])?, num(p[2])?);
        if h.is_nan() || h <= 0.0 || b < a {
            bail!("{s}: expected FROM:TO:STEP with STEP > 0 and TO ≥ FROM");
        }
        let n = ((b - a) / h + 1e-9).floor() as usize;
        // a + k·h, printed shortest (80:160:10 gives 80, 90, …; 0:1:0.1 gives 0.1, 0.2, …).
        return Ok((0..=n).map(|k| format!("{}", ((a + k as f64 * h) * 1e9).round() / 1e9)).collect());
    }
    Ok(s.split(',').map(|x| x.trim().to_string()).filter(|x| !x.is_empty()).collect())
}

pub fn grid(g: &GridArgs) -> Result<()> {
    let mut factors: Vec<(String, Vec<String>)> = Vec::new();
    for (name, v) in [("speed", &g.speed), ("duration", &g.duration), ("step", &g.step)] {
        if let Some(v) = v {
            factors.push((name.into(), values(v)?));
        }
    }
    for s in &g.sets {
        let (k, v) = s.split_once('=').ok_or_else(|| anyhow!("--set {s}: expected ELEMENT.VARIABLE[@T]=VALUES"))?;
        column(k)?;
        factors.push((k.trim().into(), values(v)?));
    }
    if factors.iter().any(|f| f.1.is_empty()) {
        bail!("a factor has no values");
    }
    let n: usize = factors.iter().map(|f| f.1.len()).product();
    let width = n.to_string().len();
    let mut w = csv::Writer::from_writer(match &g.out {
        Some(p) => {
            Box::new(std::fs::File::create(p).with_context(|| format!("writing {}", p.display()))?) as Box<dyn Write>
        }
        None => Box::new(std::io::stdout()),
    });
    let mut header = vec!["run".to_string()];
    header.extend(factors.iter().map(|f| f.0.clone()));
    w.write_record(&header)?;
    for i in 0..n {
        let mut rec = vec![format!("r{:0width$}", i + 1)];
        let mut k = i;
        let mut cells = vec![String::new(); factors.len()];
        for (j, f) in factors.iter().enumerate().rev() {
            cells[j] = f.1[k % f.1.len()].clone();
            k /= f.1.len();
        }
        rec.extend(cells);
        w.write_record(&rec)?;
    }
    w.flush()?;
    if let Some(p) = &g.out {
        eprintln!("bogie sweep grid: {n} runs in {}", p.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn factor_values() {
        assert_eq!(values("0,0.5,0.9").unwrap(), ["0", "0.5", "0.9"]);
        assert_eq!(values("1..4").unwrap(), ["1", "2", "3", "4"]);
        assert_eq!(values("80:160:10").unwrap().len(), 9);
        assert_eq!(values("0:0.3:0.1").unwrap(), ["0", "0.1", "0.2", "0.3"]);
        assert!(values("5..1").is_err());
        assert!(values("1:0:1").is_err());
    }

    #[test]
    fn columns_of_a_table() {
        assert_eq!(
            column("bogie.damper2_failure@8").unwrap(),
            Col::Timed("bogie".into(), "damper2_failure".into(), 8.0)
        );
        assert_eq!(column("bogie.track.seed").unwrap(), Col::Start("bogie".into(), "track.seed".into()));
        assert_eq!(column("run").unwrap(), Col::Run);
        assert!(column("seed").is_err());
        assert!(column("bogie.x@later").is_err());
    }

    #[test]
    fn journal_lines_round_trip_and_cut_lines_are_refused() {
        let s = Summary {
            id: "r1".into(),
            key: "k".into(),
            ok: false,
            error: Some("a\tb\nc \\ d".into()),
            wall_s: 0.25,
            values: vec![Some(0.1 + 0.2), None],
        };
        let l = s.line();
        assert_eq!(Summary::parse(l.trim_end_matches('\n'), 2), Some(s));
        assert_eq!(Summary::parse(&l[..l.len() - 3], 2), None, "a line without END is not taken");
    }

    #[test]
    fn statistics_of_a_run() {
        let run = crate::simulate::Run {
            columns: vec!["time".into(), "e.x".into(), "e.ok".into()],
            kinds: vec![crate::fmu::Kind::Real, crate::fmu::Kind::Boolean],
            rows: vec![(0.0, vec![1.0, 0.0]), (0.5, vec![3.0, 1.0]), (1.0, vec![-2.0, 1.0])],
            string_columns: vec![],
            texts: vec![],
            error: None,
        };
        let st = |s: &str| statistic(&run, &parse_output(s).unwrap()).unwrap();
        assert_eq!(st("final:e.x"), Some(-2.0));
        assert_eq!(st("mean:e.x"), Some(2.0 / 3.0));
        assert_eq!(st("mean:e.x@e.ok"), Some(0.5));
        assert_eq!(st("rms:e.x@e.ok"), Some((13.0f64 / 2.0).sqrt()));
        assert_eq!(st("first_true:e.ok"), Some(0.5));
        assert_eq!(st("max:e.x"), Some(3.0));
        assert_eq!(parse_output("v=final:e.x").unwrap().name, "v");
        assert!(parse_output("final:e.x@e.ok").is_err());
    }
}
