//! `hostile [fuzz N] [cases] [probe [FILE]] [--reduced]`: the suite as a program, for valgrind
//! (`tools/memcheck.sh`). Exit status 1 on any violation. `cases` and `fuzz` include the
//! Model Exchange cases and N sequences of Model Exchange calls (`hostile::me`) for the
//! FMUs that have it.

use hostile::{cases, fmu, fuzz, me};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let reduced = args.iter().any(|a| a == "--reduced");
    let fmus = fmu::discover();
    let missing = fmu::missing(&fmus);
    if let Some(why) = (!missing.is_empty()).then(|| fmu::unpacked("hostile", &missing)).flatten() {
        eprintln!("{why}");
        std::process::exit(2);
    }
    if fmus.is_empty() {
        eprintln!("hostile: no FMUs in {}", fmu::fmu_dir().display());
        std::process::exit(2);
    }
    let mut failed = false;
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "fuzz" => {
                let n = args.get(i + 1).and_then(|s| s.parse().ok()).unwrap_or(1000);
                i += 1;
                let mut cfg = fuzz::Config::from_env(n);
                if reduced {
                    cfg.max_calls = cfg.max_calls.min(25);
                }
                let progress = Arc::new(AtomicU64::new(0));
                let done = hostile::watchdog("fuzz", progress.clone(), Duration::from_secs(600));
                let rep = fuzz::run(&fmus, &cfg, &progress);
                done.store(1, Ordering::Relaxed);
                println!("fuzz: {}", rep.summary());
                if std::env::var_os("HOSTILE_PROFILE").is_some() {
                    println!("{}", rep.profile());
                }
                for v in &rep.violations {
                    println!("VIOLATION {v}");
                }
                failed |= !rep.violations.is_empty();
                let progress = Arc::new(AtomicU64::new(0));
                let done = hostile::watchdog("me fuzz", progress.clone(), Duration::from_secs(600));
                let rep = me::fuzz(&fmus, n, cfg.max_calls, cfg.seed, &progress);
                done.store(1, Ordering::Relaxed);
                println!(
                    "me fuzz: {} sequences, {} calls, statuses {:?}, {} OK derivatives, {} violations",
                    rep.sequences,
                    rep.calls,
                    rep.statuses,
                    rep.derivatives_ok,
                    rep.violations.len()
                );
                for v in &rep.violations {
                    println!("VIOLATION {v}");
                }
                failed |= !rep.violations.is_empty();
            }
            "cases" => {
                let opts = cases::Options { reduced };
                let mut all = Vec::new();
                for f in &fmus {
                    all.extend(cases::run_all(f, &fmus, &opts));
                    all.extend(me::cases(f));
                }
                println!("{}", cases::table(&all));
                let bad: Vec<_> = all.iter().filter(|c| !c.pass).collect();
                for c in &bad {
                    println!("FAILED {} / {}: {} — {}", c.fmu, c.name, c.status, c.message);
                }
                failed |= !bad.is_empty();
            }
            "probe" => {
                // `probe [FILE]`: the panic probe (default: this platform's build).
                let bin = match args.get(i + 1).filter(|a| !["fuzz", "cases", "--reduced"].contains(&a.as_str())) {
                    Some(f) => {
                        i += 1;
                        std::path::PathBuf::from(f)
                    }
                    None => hostile::probe::default_binary(),
                };
                match hostile::probe::check(&bin) {
                    Ok(msg) => println!("probe: {}: panic in doStep caught, fmi2Fatal, logged {msg:?}", bin.display()),
                    Err(e) => {
                        println!("VIOLATION probe {}: {e}", bin.display());
                        failed = true;
                    }
                }
            }
            "--reduced" => {}
            a => {
                eprintln!("hostile: unknown argument {a}");
                std::process::exit(2);
            }
        }
        i += 1;
    }
    std::process::exit(failed as i32);
}
