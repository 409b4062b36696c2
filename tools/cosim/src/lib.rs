//! FMI 2.0 and FMI 3.0 Co-Simulation for any FMU: the importer, a fixed-step master and SSP
//! packages.
//!
//! - [`fmu`]: imports an `.fmu` (the archive and model description checked before
//!   anything is loaded), instantiates it as a [`fmu::Slave`]; [`variables`]: its
//!   variables as FMI 2.0 defines them, and what a master may set when.
//! - [`master`]: a [`master::System`] of elements wired by connections, run at a fixed
//!   step with Jacobi exchange, initialised in the order of its connections; the
//!   outputs go to a [`master::Recorder`]. It runs anything that implements
//!   [`Instance`] (the importer's instances, or in-process models).
//! - [`me`]: a Model Exchange FMU integrated by the master (RK4 at a fixed step, or
//!   Dormand–Prince 5(4) with step-size control) behind the same [`Instance`];
//! - [`record`]: recorders: none, in memory, streamed to CSV.
//! - [`ssp`]: SSP 1.0 system structure (`.ssd`), parameter values (`.ssv`), packages.
//!
//! What it may not hold: anything about a particular model or system. Names of
//! elements, variables and files come from the caller and the model descriptions.
//! Errors are [`Error`]s, one variant per kind of failure.
//!
//! Unsafe code is denied but in two places: the FFI is the `fmi` crate's for FMI 2.0
//! and `fmi3_instance`'s own for FMI 3.0 (why: there), and [`fmu::Slave`] is declared `Send` (its instance may be stepped on another thread,
//! one thread at a time, for [`master::System::run_pipelined`]). The one piece of process-wide
//! state (the logger the FMUs' messages arrive through) is in [`messages`].

#![deny(unsafe_code)]

pub mod error;
mod fmi3_instance;
pub mod fmu;
pub mod instance;
pub mod master;
pub mod me;
pub mod me_instance;
pub mod messages;
pub mod record;
pub mod ssp;
pub mod variables;
pub mod versioned;

pub use error::{Error, ErrorKind, Result};
pub use instance::{Instance, StepEnd};

/// The `log` target of the library's own warnings.
pub const LOG_TARGET: &str = "cosim";
