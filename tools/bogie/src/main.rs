//! `bogie`: the project's command line.
//!
//! - `bogie pack` builds the FMU binaries in release mode and writes
//!   `target/fmu/<Model>.fmu` and the system package `target/fmu/BogieMonitoring.ssp`;
//! - `bogie simulate` runs the monitoring system in our FMI 2.0 master;
//! - `bogie run` runs any FMI 2.0 Co-Simulation FMU on its own;
//! - `bogie calibrate` writes a detector reference for the user's vehicle;
//! - `bogie study`, `bogie detect`, `bogie paper`, `bogie bench`.
//!
//! This crate is the arguments and the printing; the work is in the libraries under it:
//! `monitoring` (the monitoring system's workflows), `sweep-engine` (scenario tables,
//! journal, pool, Parquet), `packaging` (`bogie pack`: platform builds, checks,
//! archives) and `fmu-bench` (`bogie bench`), on `cosim` (the importer and master).
//! Only `pack` and `bench` need the source checkout, found at run time; every other
//! verb runs anywhere (`cargo install --path tools/bogie`).
//!
//! It links neither FMU binary, so no `fmi2*` symbol is in it: FMUs are reached only
//! through their `.fmu` archives (`cosim`, or for `bench`'s baseline rows the `fmi`
//! crate's C-API bindings, as a user without our master would write it).

mod bench;
mod calibrate;
mod detect;
mod nuisance_args;
mod pack;
mod paper;
mod record;
mod run_fmu;
mod setup_args;
mod simulate;
mod study;
mod sweep;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "bogie", version, about = "Bogie damper monitoring: FMU packaging and tools")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Build the FMU binaries (release) and pack them as FMI 2.0 .fmu archives.
    Pack(pack::PackArgs),
    /// Run the monitoring system (BogieTrack → CccDetector) and report the verdict.
    Simulate(simulate::SimulateArgs),
    /// Reproduce the paper's Table 2 and Fig. 8 from the FMUs.
    Paper(paper::PaperArgs),
    /// Run any FMI 2.0 or FMI 3.0 Co-Simulation FMU on its own and write its outputs to CSV.
    Run(run_fmu::RunArgs),
    /// Benchmarks: every row of the benchmark table in one run (medians, ratios to ours).
    Bench(bench::BenchArgs),
    /// Offline detector for a measured recording (CSV: time, a1, a2[, V]).
    Detect(detect::DetectArgs),
    /// Detection study in process, for any vehicle (--set, --ssv) and reference.
    Study(study::StudyArgs),
    /// A reference file for your vehicle: from the model (--set, --ssv) or from
    /// healthy recordings (--healthy); --fmu packs it into a CccDetector.fmu.
    Calibrate(calibrate::CalibrateArgs),
    /// Many runs of any SSP system from a scenario table (CSV), on all cores, resumable;
    /// a Parquet summary (`bogie sweep grid` writes full-factorial tables).
    Sweep(sweep::SweepArgs),
    /// A synthetic measured recording (BogieTrack + sensor noise + wheel lines) as CSV.
    Record(record::RecordArgs),
}

fn main() {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Pack(a) => pack::run(&a),
        Command::Simulate(a) => simulate::run(&a),
        Command::Paper(a) => paper::run(&a),
        Command::Run(a) => run_fmu::run(&a),
        Command::Bench(a) => bench::run(&a),
        Command::Detect(a) => detect::run(&a),
        Command::Study(a) => study::run(&a),
        Command::Calibrate(a) => calibrate::run(&a),
        Command::Record(a) => record::run(&a),
        Command::Sweep(a) => sweep::run(&a),
    };
    if let Err(e) = r {
        eprintln!("bogie: error: {e:#}");
        std::process::exit(1);
    }
}
