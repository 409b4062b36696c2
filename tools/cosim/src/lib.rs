//! FMI 2.0 Co-Simulation for any FMU: the importer, a fixed-step master and SSP
//! packages.
//!
//! What it may not hold: anything about a particular model or system. Names of
//! elements, variables and files come from the caller and the model descriptions.

#![deny(unsafe_code)]

pub mod fmu;
pub mod master;
pub mod ssp;
pub mod variables;
