//! Packaging and platform builds: what `bogie pack` does in the source checkout.
//!
//! - [`workspace`]: the checkout, found at run time (never compiled in);
//! - [`platforms`]: the platforms every `.fmu` carries, how each binary is built (zig,
//!   MinGW, rust-lld) and what is checked in it;
//! - [`fmu`]: one FMU archive (model description, binaries, documentation page,
//!   resources);
//! - [`shipped`]: a detector reference for shipping, and a CccDetector.fmu with it;
//! - [`pack`]: the whole of `bogie pack`, and the SSP package of the monitoring system.

pub mod fmu;
pub mod pack;
pub mod platforms;
pub mod shipped;
pub mod workspace;

pub use workspace::Workspace;
