//! Random call sequences against every FMU of the FMU folder (see `hostile::fuzz`).
//! Default: 10 000 sequences of up to 40 calls. Longer run:
//! `HOSTILE_SEQUENCES=200000 HOSTILE_SEED=7 cargo test --release -p hostile --test suite fuzz -- --nocapture`.

use hostile::{fmu, fuzz, watchdog};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

#[test]
fn hostile_random_call_sequences() {
    let Some(fmus) = fmu::discover_or_skip("hostile_random_call_sequences") else { return };
    let cfg = fuzz::Config::from_env(10_000);
    let progress = Arc::new(AtomicU64::new(0));
    let done = watchdog("fuzz", progress.clone(), Duration::from_secs(60));
    let rep = fuzz::run(&fmus, &cfg, &progress);
    done.store(1, Ordering::Relaxed);
    eprintln!("hostile fuzz (seed {:#x}): {}", cfg.seed, rep.summary());
    assert_eq!(rep.sequences, cfg.sequences);
    // Not vacuous: the sequences reach the interesting states and every status kind.
    assert!(rep.steps_ok > cfg.sequences as u64, "too few successful steps: {}", rep.steps_ok);
    assert!(rep.statuses[0] > 0 && rep.statuses[3] > 0 && rep.refused_instantiations > 0);
    assert!(rep.violations.is_empty(), "{} violations:\n{}", rep.violations.len(), rep.violations.join("\n"));
}
