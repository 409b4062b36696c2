//! The hostile-caller suite's tests that share one process: one test binary instead
//! of six, so one link of the release build instead of six (about a minute of CI).
//! Two stay binaries of their own because they count process-wide events:
//! `no_alloc_in_step` (its counting `#[global_allocator]`) and `resources` (the
//! callbacks' allocation counter).
//!
//! `cargo test --release -p hostile --test suite fuzz` runs one module's tests.

mod concurrency;
mod fmi3;
mod fuzz;
mod long_run;
mod model_exchange;
mod named_cases;
mod panic_probe;
mod track_chunks_bit_identical;
