//! `bogie sweep`: many runs of one system from a scenario table, on all cores,
//! resumable, with one Parquet summary (the engine: [`sweep_engine`]).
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
//! - `bogie sweep grid` writes a full-factorial table.
//! - Each finished run is appended (and flushed) to `DIR/runs.tsv`, the journal; a
//!   sweep started again on the same `DIR` skips the runs the journal has (same id,
//!   same scenario). At the end `DIR/summary.parquet` is written from the journal, in
//!   table order: run, status (`ok` / `error`), error, wall_s, then the outputs.
//! - `--series`: the full time series of each run, `DIR/series/<run>.parquet`.

use anyhow::{anyhow, bail, Context, Result};
use monitoring::run_spec::SETTINGS;
use monitoring::ssp_runner::SspRunner;
use monitoring::study_runner::{StudyRunner, STUDY_COLUMNS};
use std::path::{Path, PathBuf};
use std::time::Instant;
use sweep_engine::table::{column, grid_csv, read_table, values};
use sweep_engine::{check_rows, sweep, Options, Row, Runner};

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
    /// Default: the monitoring system's verdict, suspect axle, alarm time, mean CCC and
    /// final degree1, degree2 (if the system has a detector), else the final value of
    /// every output.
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

// ---- the command ------------------------------------------------------------------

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
    let threads = sweep_engine::pool::threads(a.jobs);
    let opt = Options { threads, series: a.series, quiet: a.quiet, journal_magic: monitoring::JOURNAL_MAGIC.into() };
    let r = sweep(runner, &rows, &a.out, &opt)?;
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
    let (rows, bad) = read_table(table, SETTINGS)?;
    if rows.is_empty() {
        bail!("{}: no scenarios", table.display());
    }
    match (&a.ssp, a.in_process) {
        (Some(ssp), _) => execute(&SspRunner::open(ssp, &a.outputs)?, a, rows, bad),
        (None, true) => {
            if !a.outputs.is_empty() {
                bail!("--output: the in-process runner has its fixed columns ({})", STUDY_COLUMNS.join(", "));
            }
            let base = monitoring::setup::Setup::default();
            let reference = monitoring::reference::load(None, &base.detector_config()?)?;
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

pub fn grid(g: &GridArgs) -> Result<()> {
    let mut factors: Vec<(String, Vec<String>)> = Vec::new();
    for (name, v) in [("speed", &g.speed), ("duration", &g.duration), ("step", &g.step)] {
        if let Some(v) = v {
            factors.push((name.into(), values(v)?));
        }
    }
    for s in &g.sets {
        let (k, v) = s.split_once('=').ok_or_else(|| anyhow!("--set {s}: expected ELEMENT.VARIABLE[@T]=VALUES"))?;
        column(k, SETTINGS)?;
        factors.push((k.trim().into(), values(v)?));
    }
    let (csv, n) = grid_csv(&factors)?;
    match &g.out {
        Some(p) => {
            std::fs::write(p, csv).with_context(|| format!("writing {}", p.display()))?;
            eprintln!("bogie sweep grid: {n} runs in {}", p.display());
        }
        None => print!("{csv}"),
    }
    Ok(())
}
