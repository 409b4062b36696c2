//! Hostile-caller suite for the project's FMUs.
//!
//! Everything here drives the *packed* binaries: every `*.fmu` in the FMU folder
//! (`FMU_DIR`, default `<target>/fmu`) is unzipped, its `binaries/linux64/*.so`
//! loaded with `dlopen`, and driven through the FMI 2.0 C API from what its
//! `modelDescription.xml` declares (variables, causality, variability, types,
//! min/max). A new FMU in the folder is covered without changes here.
//!
//! - [`fuzz`]: random call sequences with random arguments (`tests/suite/fuzz.rs`);
//! - [`cases`]: the named cases, each with the status and message it produced
//!   (`tests/suite/named_cases.rs`, printed as a table);
//! - [`me`]: the same for Model Exchange, on the FMUs that have it
//!   (`tests/suite/model_exchange.rs`);
//! - [`fmi3`]: the same for the FMI 3.0 editions (`<FMU folder>/fmi3`, `tests/suite/fmi3.rs`),
//!   and [`me3`] for their Model Exchange;
//! - the `hostile` binary runs the FMI 2.0 ones (Model Exchange included), for `tools/memcheck.sh` (valgrind) and for the
//!   win64 DLLs under Wine.
//!
//! It may not reach into an FMU other than through its archive and the C API (no model
//! crate is linked here, except by the one allocation test, `tests/no_alloc_in_step.rs`,
//! which says why).
//!
//! Environment: `FMU_DIR`; `HOSTILE_SEQUENCES` (default 10 000), `HOSTILE_SEED`,
//! `HOSTILE_MAX_CALLS` (default 40) for a longer or different fuzz run.

// The harness hands the FMU arbitrary FMU-state pointers (freed, foreign, forged) on
// purpose: whether the FMU refuses them is what is tested, so these wrappers are safe
// functions taking raw pointers.
#![allow(clippy::not_unsafe_ptr_arg_deref)]

pub mod cases;
pub mod fmi3;
pub mod fmu;
pub mod fuzz;
pub mod md;
pub mod me;
pub mod me3;
pub mod probe;
pub mod rng;
pub mod serial;

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// Aborts the process when `progress` does not change for `limit`: a hung call must
/// fail the run (with the position it hung at), not stall CI.
pub fn watchdog(what: &'static str, progress: Arc<AtomicU64>, limit: Duration) -> Arc<AtomicU64> {
    let done = Arc::new(AtomicU64::new(0));
    let d = done.clone();
    std::thread::spawn(move || {
        let mut last = u64::MAX;
        let mut since = std::time::Instant::now();
        while d.load(Ordering::Relaxed) == 0 {
            std::thread::sleep(Duration::from_millis(200));
            let p = progress.load(Ordering::Relaxed);
            if p != last {
                last = p;
                since = std::time::Instant::now();
            } else if since.elapsed() > limit {
                eprintln!("hostile: HANG in {what}: no progress for {limit:?} at item {p} (rerun with HOSTILE_SEED and the sequence number)");
                std::process::abort();
            }
        }
    });
    done
}
