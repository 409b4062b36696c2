//! Model Exchange against the FMUs that have it (see `hostile::me`): the named cases,
//! printed as a table, and 10 000 random call sequences with 0 crashes, 0 violations.
//! Longer: `HOSTILE_SEQUENCES=100000 cargo test --release -p hostile --test suite model_exchange`.

use hostile::{cases, fmu, me, watchdog};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

#[test]
fn model_exchange_named_cases() {
    let Some(fmus) = fmu::discover_or_skip("model_exchange_named_cases") else { return };
    let with_me: Vec<_> = fmus.iter().filter(|f| f.me.is_some()).collect();
    assert!(with_me.iter().any(|f| f.name == "BogieTrack"), "BogieTrack offers Model Exchange");
    let all: Vec<_> = with_me.iter().flat_map(|f| me::cases(f)).collect();
    eprintln!("{}", cases::table(&all));
    let failed: Vec<String> = all
        .iter()
        .filter(|c| !c.pass)
        .map(|c| format!("{} / {}: {} — {}", c.fmu, c.name, c.status, c.message))
        .collect();
    eprintln!("{} Model Exchange cases, {} failed", all.len(), failed.len());
    assert!(all.len() > 30);
    assert!(failed.is_empty(), "failed cases:\n{}", failed.join("\n"));
}

#[test]
fn model_exchange_random_call_sequences() {
    let Some(fmus) = fmu::discover_or_skip("model_exchange_random_call_sequences") else { return };
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<u64>().ok());
    let sequences = env("HOSTILE_SEQUENCES").unwrap_or(10_000) as usize;
    let seed = env("HOSTILE_SEED").unwrap_or(0x5eed_2029);
    let progress = Arc::new(AtomicU64::new(0));
    let done = watchdog("model_exchange fuzz", progress.clone(), Duration::from_secs(60));
    let rep = me::fuzz(&fmus, sequences, 40, seed, &progress);
    done.store(1, Ordering::Relaxed);
    eprintln!("hostile ME fuzz (seed {seed:#x}): {rep:?}");
    assert!(rep.sequences >= sequences);
    // Not vacuous: OK derivatives and refused calls both occur.
    assert!(rep.derivatives_ok > sequences as u64 / 2, "{rep:?}");
    assert!(rep.statuses[0] > 0 && rep.statuses[3] > 0);
    assert!(rep.violations.is_empty(), "{} violations:\n{}", rep.violations.len(), rep.violations.join("\n"));
}
