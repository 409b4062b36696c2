//! The options that make a [`Setup`] (`bogie study`, `bogie calibrate`, `bogie record`).

use anyhow::Result;
use monitoring::setup::Setup;

/// The vehicle and detector: start values and SSP parameter-value files.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct SetupArgs {
    /// A start value: bogie.NAME=VALUE (BogieTrack: the vehicle and track) or
    /// detector.NAME=VALUE (CccDetector).
    #[arg(long = "set", value_name = "ELEMENT.NAME=VALUE")]
    pub set: Vec<String>,
    /// SSP parameter-value files (.ssv) with start values (read before --set).
    #[arg(long)]
    pub ssv: Vec<std::path::PathBuf>,
}

impl SetupArgs {
    pub fn setup(&self) -> Result<Setup> {
        Setup::from_args(&self.ssv, &self.set)
    }
}
