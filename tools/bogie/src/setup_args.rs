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
    /// The bogie is an element of this SSP system (e.g. target/fmu/WholeVehicle.ssp): each
    /// record is a run of the whole system in our master; --set and --ssv then name the
    /// system's elements (carbody.m_c=…). Needs --bogie.
    #[arg(long, requires = "bogie")]
    pub ssp: Option<std::path::PathBuf>,
    /// The BogieTrack element of --ssp whose detector is calibrated or studied (e.g. front).
    #[arg(long, requires = "ssp")]
    pub bogie: Option<String>,
    /// With --ssp: the records' damper failures are on this other BogieTrack element (what
    /// --bogie's detector makes of a failure on another bogie: it should stay quiet).
    #[arg(long, requires = "bogie")]
    pub failures_on: Option<String>,
}

impl SetupArgs {
    pub fn setup(&self) -> Result<Setup> {
        match (&self.ssp, &self.bogie) {
            (Some(ssp), Some(bogie)) => Setup::in_system(ssp, bogie, self.failures_on.as_deref(), &self.ssv, &self.set),
            _ => Setup::from_args(&self.ssv, &self.set),
        }
    }
}
