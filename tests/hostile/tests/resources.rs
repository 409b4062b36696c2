//! Resources through the C API of the packed binaries: 10 000 instantiate/free cycles
//! without memory growth, and full life cycles (initialise, step, FMU states,
//! serialise, deserialise, free) without growth. Memory is the resident set from
//! /proc/self/statm; the callback allocator counts its calls (the FMUs declare
//! canNotUseMemoryManagementFunctions, so it must stay unused).
//! One test function, so no other test of this binary runs beside it and moves RSS.

use hostile::fmu::{self, Fmu, CB_ALLOCS, OK};
use std::sync::atomic::Ordering;
use std::sync::Arc;

fn rss_kib() -> u64 {
    let s = std::fs::read_to_string("/proc/self/statm").unwrap();
    let pages: u64 = s.split_whitespace().nth(1).unwrap().parse().unwrap();
    pages * 4
}

fn bare_cycle(f: &Arc<Fmu>) {
    let i = f.instantiate("cycle", false).expect("instantiate");
    drop(i); // fmi2FreeInstance
}

fn full_cycle(f: &Arc<Fmu>) {
    let i = f.instantiate("full", false).expect("instantiate");
    assert_eq!(i.init(), OK);
    let h = f.md.step_size.unwrap_or(1e-3);
    for k in 0..20 {
        assert_eq!(i.step(k as f64 * h, h), OK);
    }
    let (_, a) = i.get_state();
    let (_, b) = i.get_state();
    let (_, blob) = i.serialize(a);
    let (s, c) = i.deserialize(&blob);
    assert_eq!(s, OK);
    assert_eq!(i.set_state(c), OK);
    i.free_state(b);
    // a and c are left to fmi2FreeInstance.
    let _ = (a, c);
}

/// The resident set (KiB) before and after `n` cycles, after `warm` cycles of warm-up
/// (allocator pools, lazy symbol binding); printed with the time they took.
fn rss_over(f: &Arc<Fmu>, what: &str, warm: usize, n: usize, cycle: fn(&Arc<Fmu>)) -> (u64, u64) {
    for _ in 0..warm {
        cycle(f);
    }
    let r0 = rss_kib();
    let t = std::time::Instant::now();
    for _ in 0..n {
        cycle(f);
    }
    let r1 = rss_kib();
    eprintln!(
        "resources {}: {n} {what} in {:.2} s, RSS {r0} → {r1} KiB ({:+} KiB)",
        f.name,
        t.elapsed().as_secs_f64(),
        r1 as i64 - r0 as i64
    );
    (r0, r1)
}

#[test]
fn instantiate_free_cycles_do_not_grow_memory() {
    let Some(fmus) = fmu::discover_or_skip("instantiate_free_cycles_do_not_grow_memory") else { return };
    let cb0 = CB_ALLOCS.load(Ordering::Relaxed);
    for f in &fmus {
        let what = "instantiate/free cycles";
        let (r0, r1) = rss_over(f, what, 1000, 10_000, bare_cycle);
        assert!(r1 <= r0 + 256, "{}: RSS grew by {} KiB over 10 000 {what}", f.name, r1 - r0);
        let what = "full cycles (init, 20 steps, 2 FMU states, serialise, deserialise, free)";
        // 100 cycles of warm-up: glibc raises its mmap threshold to the largest block
        // freed, and CccDetector's states (with the correlation curve since state layout
        // 4) then come from the heap, which grows once, by 1.8 MB, in the first ~80 full
        // cycles and then stays flat (measured: +1808 KiB over 100 or 400 cycles after 20
        // warm-up cycles, +4 KiB over 100 after 100). A leak grows with the cycles.
        let (r0, r1) = rss_over(f, what, 100, 100, full_cycle);
        assert!(r1 <= r0 + 1024, "{}: RSS grew by {} KiB over 100 {what}", f.name, r1 - r0);
    }
    let cb = CB_ALLOCS.load(Ordering::Relaxed) - cb0;
    eprintln!("resources: callback allocateMemory called {cb} times");
    assert_eq!(cb, 0, "an FMU with canNotUseMemoryManagementFunctions called allocateMemory");
}
