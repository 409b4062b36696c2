//! `bogie pack`: builds the FMU binaries of the source checkout for every platform,
//! checks and packs them ([`packaging`]); it needs the checkout and says so elsewhere.

use anyhow::Result;
use packaging::Workspace;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct PackArgs {
    /// Output folder (default: <target>/fmu).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Use already built binaries instead of building them.
    #[arg(long)]
    no_build: bool,
    /// Ship this reference file in CccDetector.fmu instead of the default one (as
    /// resources/reference.toml, or reference-filter-off.toml if it was made for
    /// filter = false).
    #[arg(long)]
    reference: Option<PathBuf>,
    /// The platforms each .fmu carries, comma-separated (default: all of them).
    #[arg(long, default_value = "linux64,win64,darwin64,aarch64-linux,aarch64-darwin")]
    platforms: String,
    /// Further crates to build with the same cross toolchains (not packed; tests use it).
    #[arg(long, hide = true)]
    also: Vec<String>,
    /// Programs to build for win64 as well (tests run them under Wine).
    #[arg(long, hide = true)]
    win64_bins: Vec<String>,
}

pub fn run(args: &PackArgs) -> Result<()> {
    let ws = Workspace::need("bogie pack")?;
    let opts = packaging::pack::Options {
        out: args.out.clone(),
        no_build: args.no_build,
        reference: args.reference.clone(),
        platforms: args.platforms.clone(),
        also: args.also.clone(),
        win64_bins: args.win64_bins.clone(),
    };
    packaging::pack::pack(&ws, &opts)
}
