//! `bogie run FMU`: any FMI 2.0 Co-Simulation FMU on its own, outputs to CSV.

use std::path::PathBuf;

use anyhow::{bail, Result};

use crate::{
    fmu::{Fmu, Kind, Value},
    master::{Element, Experiment, MemoryRecorder, System},
    simulate::{progress_bar, write_csv, Run},
};

#[derive(clap::Args)]
pub struct RunArgs {
    /// The .fmu file.
    pub fmu: PathBuf,
    /// Start value NAME=VALUE (parameters and inputs; repeatable).
    #[arg(long = "set", value_parser = parse_kv)]
    pub sets: Vec<(String, String)>,
    /// Simulated time in s (default: the FMU's DefaultExperiment, else 1 s).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Communication step in s (default: DefaultExperiment, else duration/500).
    #[arg(long)]
    pub step: Option<f64>,
    /// CSV file to write (`time` and one column per output).
    #[arg(long, default_value = "out/run.csv")]
    pub out: PathBuf,
    /// Print every message the FMU logs.
    #[arg(long)]
    pub verbose: bool,
}

fn parse_kv(s: &str) -> Result<(String, String), String> {
    s.split_once('=').map(|(k, v)| (k.to_string(), v.to_string())).ok_or_else(|| "expected NAME=VALUE".to_string())
}

pub fn run(a: &RunArgs) -> Result<()> {
    crate::fmu::set_verbose(a.verbose);
    let fmu = Fmu::open(&a.fmu)?;
    let mut start = Vec::new();
    for (k, v) in &a.sets {
        let var = fmu.var(k)?;
        let value = match var.kind {
            Kind::Real => Value::Real(v.parse()?),
            Kind::Integer | Kind::Enumeration => Value::Integer(v.parse()?),
            Kind::Boolean => Value::Boolean(matches!(v.as_str(), "true" | "1")),
            Kind::String => bail!("String start values are not supported ({k})"),
        };
        start.push((k.clone(), value));
    }
    let duration = a.duration.or(fmu.default_stop).unwrap_or(1.0);
    let step = a.step.or(fmu.default_step).unwrap_or(duration / 500.0);
    let el = Element { name: fmu.model_identifier.clone(), fmu: &fmu, start };
    let mut sys = System::new(&[el], &[], vec![], vec![])?;
    let mut rec = MemoryRecorder::new(1);
    let mut pb = progress_bar(false, "run");
    let r = sys.run(&Experiment { start: 0.0, stop: duration, step }, &mut rec, &mut *pb);
    let mut columns = vec!["time".to_string()];
    columns.extend(sys.columns.iter().map(|c| c.split_once('.').map(|x| x.1.to_string()).unwrap_or(c.clone())));
    let run = Run { columns, rows: rec.rows, error: None };
    if let Some(dir) = a.out.parent() {
        std::fs::create_dir_all(dir)?;
    }
    write_csv(&a.out, &run)?;
    r?;
    println!("{} (GUID {}): {} s in steps of {} s, {} outputs, {} rows → {}", fmu.model_name, fmu.guid, duration, step, run.columns.len() - 1, run.rows.len(), a.out.display());
    Ok(())
}
