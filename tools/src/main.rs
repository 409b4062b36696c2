//! `bogie`: the project's command line.
//!
//! `bogie pack` builds the FMU binaries in release mode and writes
//! `target/fmu/<Model>.fmu` (modelDescription.xml, binaries/linux64, documentation).

mod pack;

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
}

fn main() {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Pack(a) => pack::run(&a),
    };
    if let Err(e) = r {
        eprintln!("bogie: error: {e:#}");
        std::process::exit(1);
    }
}
