//! A railway carbody in bounce and pitch on the secondary suspensions of two bogies, in
//! plain Rust: the physics behind `CarBody.fmu`.
//!
//! - [`dynamics`]: the equations of motion (docs/vehicle.md), the static equilibrium
//!   and the state-space form with the bogies' bounce as inputs;
//! - [`model`]: [`CarBody`], built from [`Params`], stepped exactly (matrix
//!   exponential) with [`Inputs`] (each bogie's z_b ramped with its v_b over the step),
//!   read out as [`Outputs`];
//! - [`variables`]: the interface generated at build time from
//!   `modelDescription/CarBody.xml`.
//!
//! This crate knows nothing of FMI; the FMU (`fmu-carbody/fmu`) adapts it to the
//! plumbing of `fmi2-slave`.

pub mod dynamics;
pub mod model;

pub mod variables {
    include!(concat!(env!("OUT_DIR"), "/variables.rs"));
}

pub use model::{CarBody, Error, SavedState};
pub use variables::{Inputs, Outputs, Params};
