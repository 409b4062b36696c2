//! The FMI 3.0 editions under the hostile caller (`hostile::fmi3`): the named cases,
//! printed as a table, and 10 000 random call sequences (`HOSTILE_SEQUENCES`,
//! `HOSTILE_SEED` as for FMI 2.0).

use hostile::{fmi3, fmu, me3, watchdog};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

fn editions() -> Vec<Arc<fmi3::Fmu3>> {
    let fmus = fmi3::discover();
    let names: Vec<&str> = fmus.iter().map(|f| f.name.as_str()).collect();
    for want in fmu::EXPECTED {
        assert!(
            names.contains(&want),
            "{want}.fmu is not in {}/fmi3: run `cargo run --release -p bogie -- pack` first (./test.sh does)",
            fmu::fmu_dir().display()
        );
    }
    fmus
}

/// A state serialised through FMI 2.0 by the FMI 2.0 edition of `name`, just after
/// initialisation.
fn fmi2_state(name: &str) -> Option<Vec<u8>> {
    let f = Arc::new(fmu::load(&fmu::fmu_dir().join(format!("{name}.fmu")), None).ok()?);
    let i = f.instantiate("fmi2", false)?;
    assert_eq!(i.init(), fmu::OK);
    let (s, st) = i.get_state();
    assert_eq!(s, fmu::OK);
    let (s, bytes) = i.serialize(st);
    assert_eq!(s, fmu::OK);
    i.free_state(st);
    Some(bytes)
}

#[test]
fn named_fmi3_cases() {
    let fmus = editions();
    let cases = fmi3::named(&fmus, &fmi2_state);
    eprintln!("{}", fmi3::table(&cases));
    let failed: Vec<&fmi3::Case3> = cases.iter().filter(|c| !c.pass).collect();
    assert!(failed.is_empty(), "{} of {} FMI 3.0 cases failed:\n{}", failed.len(), cases.len(), fmi3::table(&cases));
    // Every FMU got every case (the FMI 2.0 state one included).
    for f in &fmus {
        let n = cases.iter().filter(|c| c.fmu == f.name).count();
        assert!(n >= 20, "{}: {n} cases", f.name);
        assert!(cases.iter().any(|c| c.fmu == f.name && c.message.contains("serialised by the FMI 2.0 edition")));
    }
}

#[test]
fn hostile_random_fmi3_call_sequences() {
    let fmus = editions();
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<u64>().ok());
    let n = env("HOSTILE_SEQUENCES").map_or(10_000, |v| v as usize);
    let seed = env("HOSTILE_SEED").unwrap_or(0x5eed_3030);
    let progress = Arc::new(AtomicU64::new(0));
    let done = watchdog("fmi3 fuzz", progress.clone(), Duration::from_secs(60));
    let rep = fmi3::fuzz(&fmus, n, 40, seed, &progress);
    done.store(1, Ordering::Relaxed);
    let ok = format!("{} steps OK ({} early returns)", rep.steps_ok, rep.early_returns);
    // Not vacuous: steps succeed and every kind of refusal happens.
    judge("fmi3 fuzz", seed, n, &rep.tally, rep.steps_ok, &ok);
}

/// Prints what the random sequences did and asserts it: all `n` ran, more than `n` of
/// the calls that do the work (`ok`, described by `ok_text`) succeeded, both OK and
/// error statuses came back, and nothing breached the contract.
fn judge(name: &str, seed: u64, n: usize, t: &fmi3::Tally, ok: u64, ok_text: &str) {
    eprintln!(
        "hostile {name} (seed {seed:#x}): {} sequences, {} calls, statuses {:?}, {ok_text}, {} violations",
        t.sequences,
        t.calls,
        t.statuses,
        t.violations.len()
    );
    assert_eq!(t.sequences, n);
    assert!(ok > n as u64 && t.statuses[0] > 0 && t.statuses[3] > 0, "{ok_text}: {t:?}");
    assert!(t.violations.is_empty(), "{} violations:\n{}", t.violations.len(), t.violations.join("\n"));
}

#[test]
fn named_fmi3_model_exchange_cases() {
    let fmus = editions();
    let cases = me3::named(&fmus);
    eprintln!("{}", fmi3::table(&cases));
    let failed: Vec<&fmi3::Case3> = cases.iter().filter(|c| !c.pass).collect();
    assert!(failed.is_empty(), "{} of {} FMI 3.0 ME cases failed:\n{}", failed.len(), cases.len(), fmi3::table(&cases));
    // BogieTrack has Model Exchange, and every case ran on it.
    let n = cases.iter().filter(|c| c.fmu == "BogieTrack").count();
    assert!(n >= 35, "BogieTrack: {n} ME cases");
}

#[test]
fn hostile_random_fmi3_model_exchange_sequences() {
    let fmus = editions();
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<u64>().ok());
    let n = env("HOSTILE_SEQUENCES").map_or(10_000, |v| v as usize);
    let seed = env("HOSTILE_SEED").unwrap_or(0x5eed_3e3e);
    let progress = Arc::new(AtomicU64::new(0));
    let done = watchdog("fmi3 ME fuzz", progress.clone(), Duration::from_secs(60));
    let rep = me3::fuzz(&fmus, n, 40, seed, &progress);
    done.store(1, Ordering::Relaxed);
    // Not vacuous: derivatives are evaluated and refusals happen.
    let ok = format!("{} derivatives OK", rep.derivatives_ok);
    judge("fmi3 ME fuzz", seed, n, &rep.tally, rep.derivatives_ok, &ok);
}
