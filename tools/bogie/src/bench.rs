//! `bogie bench [--quick]`: every row of the benchmark table in one invocation
//! ([`fmu_bench`]). It needs the source checkout (its packed FMUs, tools/python and
//! .venv) and says so elsewhere.

use anyhow::Result;
use std::path::PathBuf;

#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {
    /// Short runs and few repeats (< 60 s in all; what CI runs).
    #[arg(long)]
    pub quick: bool,
    /// Folder of BogieTrack.fmu and CccDetector.fmu (default: <target>/fmu, then target/fmu).
    #[arg(long)]
    pub fmu_dir: Option<PathBuf>,
    /// Skip the fmpy and scipy rows.
    #[arg(long)]
    pub no_python: bool,
    /// Only these rows, by the table's names, comma separated (e.g. detector,coupled-200s):
    /// quicker when comparing two builds row by row. The Python rows run only if one of
    /// them is named.
    #[arg(long, value_delimiter = ',')]
    pub rows: Vec<String>,
    /// Run one row in this process and print its result as one line (internal).
    #[arg(long, hide = true)]
    pub row: Option<String>,
    /// Simulated seconds of the BogieTrack-alone rows (internal: for profiling).
    #[arg(long, hide = true)]
    pub sim: Option<f64>,
}

pub fn run(a: &BenchArgs) -> Result<()> {
    let ws = packaging::Workspace::need("bogie bench")?;
    let opts = fmu_bench::Options {
        quick: a.quick,
        fmu_dir: a.fmu_dir.clone(),
        no_python: a.no_python,
        rows: a.rows.clone(),
        row: a.row.clone(),
        sim: a.sim,
    };
    fmu_bench::run(&ws, &opts)
}
