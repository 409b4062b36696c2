//! BogieTrack: the 6-DOF vertical bogie–track model of Dumitriu (2019), as an FMI 2.0
//! Co-Simulation FMU.
//!
//! - [`dynamics`]: the equations of motion (SPEC §2.2), q̇ = A q + B u;
//! - [`discrete`]: their exact discretisation (matrix exponential, cubic Hermite hold);
//! - [`track`]: the synthesised ORE B176 track irregularities (SPEC §2.4);
//! - [`fmu`]: the FMI model (parameters, inputs, outputs, sub-stepping);
//! - [`variables`]: value references and the model description, generated at build
//!   time from `modelDescription/BogieTrack.xml`.

pub mod discrete;
pub mod dynamics;
pub mod fmu;
pub mod track;

pub mod variables {
    include!(concat!(env!("OUT_DIR"), "/variables.rs"));
}

pub use fmu::BogieTrack;

fmi2_slave::export_fmi2!(crate::fmu::BogieTrack);
