//! `bogie run FMU`: any FMI 2.0 FMU on its own, outputs to CSV: as Co-Simulation, or
//! with `--solver rk4|rk45` as Model Exchange integrated by the master (`cosim::me`).
//!
//! The same results as fmpy's `simulate_fmu` at the same settings: start values of
//! every variable FMI 2.0 lets a master set (parameters, inputs, `initial="exact"`
//! or `"approx"` states), at the stage it allows; every output of every type, the
//! String ones included; an FMU that asks to terminate ends the run normally, with
//! the row at its last successful time.

use std::path::PathBuf;

use anyhow::{anyhow, Context, Result};

use crate::simulate::progress_bar;
use cosim::{
    fmu::Fmu,
    master::{CsvRecorder, Element, End, Experiment, System},
    me::Solver,
    Instance,
};

/// The master's solvers for a Model Exchange FMU.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SolverArg {
    /// Classical Runge-Kutta at a fixed step (--solver-step, default the communication step).
    Rk4,
    /// Dormand-Prince 5(4) with step-size control (--tolerance).
    Rk45,
}

#[derive(clap::Args)]
pub struct RunArgs {
    /// The .fmu file.
    pub fmu: PathBuf,
    /// Start value NAME=VALUE (repeatable): parameters, inputs and initial="exact" or
    /// "approx" variables; Booleans true/false/1/0, Enumerations by number or item
    /// name, Strings as written.
    #[arg(long = "set", value_parser = parse_kv)]
    pub sets: Vec<(String, String)>,
    /// Simulated time in s (default: the FMU's DefaultExperiment, else 1 s).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Communication step in s (default: DefaultExperiment, else duration/500).
    #[arg(long)]
    pub step: Option<f64>,
    /// CSV file to write: `time`, one column per Real, Integer, Boolean (0/1) and
    /// Enumeration output in model-description order, then the String outputs.
    #[arg(long, default_value = "out/run.csv")]
    pub out: PathBuf,
    /// Print every message the FMU logs.
    #[arg(long)]
    pub verbose: bool,
    /// Run the FMU as Model Exchange, integrated by the master with this solver
    /// (default: Co-Simulation; rk45 for an FMU with Model Exchange only).
    #[arg(long, value_enum)]
    pub solver: Option<SolverArg>,
    /// rk45: the relative tolerance (default: the DefaultExperiment's, else 1e-6).
    #[arg(long)]
    pub tolerance: Option<f64>,
    /// rk4: the solver's step in s (default: the communication step); rk45: its
    /// largest step (default: the communication step).
    #[arg(long)]
    pub solver_step: Option<f64>,
}

fn parse_kv(s: &str) -> Result<(String, String), String> {
    s.split_once('=').map(|(k, v)| (k.to_string(), v.to_string())).ok_or_else(|| "expected NAME=VALUE".to_string())
}

pub fn run(a: &RunArgs) -> Result<()> {
    cosim::fmu::set_verbose(a.verbose);
    let fmu = Fmu::open(&a.fmu)?;
    if !fmu.skipped.is_empty() {
        println!(
            "not read (this master reads scalar Float64, Int32, Boolean and String variables): {}",
            fmu.skipped.join(", ")
        );
    }
    let mut start = Vec::new();
    for (k, v) in &a.sets {
        let bad = |why: String| anyhow!("--set {k}={v}: {why}");
        let var = fmu.var(k).map_err(|e| bad(e.to_string()))?;
        var.settable_at_start().map_err(|e| bad(e.to_string()))?;
        start.push((k.clone(), var.parse(v).map_err(|e| bad(e.to_string()))?));
    }
    let duration = a.duration.or(fmu.default_stop).unwrap_or(1.0);
    let step = a.step.or(fmu.default_step).unwrap_or(duration / 500.0);
    let solver = a.solver.or((!fmu.co_simulation).then_some(SolverArg::Rk45)).map(|s| match s {
        SolverArg::Rk4 => Solver::Rk4 { h: a.solver_step.unwrap_or(step) },
        SolverArg::Rk45 => Solver::Rk45 {
            rtol: a.tolerance.or(fmu.default_tolerance).unwrap_or(1e-6),
            h_max: a.solver_step.unwrap_or(step),
        },
    });
    let name = fmu.model_identifier.clone();
    let ran = match solver {
        None => {
            let el = Element { name, fmu: &fmu, start };
            run_system(a, &fmu, System::new(&[el], &[], vec![], vec![])?, duration, step)?
        }
        Some(solver) => {
            let inst = fmu.instantiate_me(&name, solver, false)?;
            let sys = System::with_instances(vec![(inst, start)], &[], vec![], vec![])?;
            format!("{}, as Model Exchange ({})", run_system(a, &fmu, sys, duration, step)?, solver.describe())
        }
    };
    println!("{ran}");
    Ok(())
}

/// Runs the system of the one FMU, its rows to the CSV file: the summary line.
fn run_system<I: Instance>(a: &RunArgs, fmu: &Fmu, mut sys: System<'_, I>, duration: f64, step: f64) -> Result<String> {
    // The rows go to the file as they come (the run's length does not matter to memory);
    // the columns are the outputs' names without the element's.
    let bare = |c: &String| c.split_once('.').map(|x| x.1.to_string()).unwrap_or(c.clone());
    let (columns, strings): (Vec<String>, Vec<String>) =
        (sys.columns.iter().map(bare).collect(), sys.string_columns.iter().map(bare).collect());
    if let Some(dir) = a.out.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let file = std::fs::File::create(&a.out).with_context(|| format!("writing {}", a.out.display()))?;
    let mut rec = CsvRecorder::new(std::io::BufWriter::new(file), &columns, &sys.kinds, &strings, 1)?;
    let mut pb = progress_bar(false, "run");
    let r = sys.run(&Experiment { start: 0.0, stop: duration, step }, &mut rec, &mut *pb);
    let rows = rec.rows();
    // The rows up to a failure are kept, then the failure is reported.
    rec.finish().with_context(|| format!("writing {}", a.out.display()))?;
    let end = r?;
    let ended = match end {
        End::Stop => format!("{duration} s"),
        End::Terminated { time, .. } => {
            println!("{} asked to terminate at t = {time} s: the run ends there", fmu.model_name);
            format!("{time} s of {duration} s")
        }
    };
    for (_, times) in sys.take_instance_events() {
        let shown: Vec<String> = times.iter().take(10).map(|t| format!("{t} s")).collect();
        let more = if times.len() > 10 { format!(" and {} more", times.len() - 10) } else { String::new() };
        println!("{} returned early from a step at {}{more} (FMI 3.0 events)", fmu.model_name, shown.join(", "));
    }
    Ok(format!(
        "{} (GUID {}): {ended} in steps of {step} s, {} outputs, {} rows → {}",
        fmu.model_name,
        fmu.guid,
        columns.len() + strings.len(),
        rows,
        a.out.display()
    ))
}
