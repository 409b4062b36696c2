//! The 6-DOF vertical bogie–track model of Dumitriu (2019), in plain Rust: the physics
//! behind `BogieTrack.fmu`.
//!
//! - [`dynamics`]: the equations of motion (docs/model.md, "Equations of motion"), q̇ = A q + B u;
//! - [`discrete`]: their exact discretisation (matrix exponential, cubic Hermite hold);
//! - [`track`]: the synthesised ORE B176 track irregularities (docs/model.md, "Track irregularities"), with
//!   `sincos`, libm's sin and cos four at a time in AVX, the same bits, and `lanes`,
//!   the SIMD lane trait its kernel is written against (scalar, SSE2, AVX);
//! - [`continuous`]: the same model as q̇ = A q + B u(x), ẋ = V, for Model Exchange;
//! - [`model`]: [`BogieTrack`], built from [`Params`], stepped with [`Inputs`], read out
//!   as [`Outputs`];
//! - [`variables`]: the interface generated at build time from
//!   `modelDescription/BogieTrack.xml`: value references, start values, and the
//!   `Params`, `Inputs` and `Outputs` structs with `Params::DEFAULT` from the XML.
//!
//! This crate knows nothing of FMI: no C API, no instance life cycle, no logger. The FMU
//! (`fmu-bogie/fmu`) adapts it to the plumbing of `fmi2-slave`; tools, tests and
//! benchmarks use it directly.

pub mod continuous;
pub mod discrete;
pub mod dynamics;
mod error;
mod lanes;
pub mod model;
mod sincos;
pub mod track;

pub mod variables {
    include!(concat!(env!("OUT_DIR"), "/variables.rs"));
}

pub use error::Error;
pub use model::{BogieTrack, Measured, SavedState, H_MAX};
pub use variables::{Inputs, Outputs, Params};
