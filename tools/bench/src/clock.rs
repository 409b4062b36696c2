//! Wall and CPU clocks, and the peak memory of the process.

use std::time::Instant;

/// Wall time and this thread's CPU time (the CPU time leaves out the time the
/// thread waited for a core: on a loaded machine it is the steadier number).
#[derive(Clone, Copy)]
pub(crate) struct Clock {
    pub(crate) wall: Instant,
    pub(crate) cpu: f64,
}

/// Benchmarks are Linux-only; the Windows build of `bogie` (run under Wine by the
/// tests) has no thread CPU clock.
#[cfg(not(unix))]
pub(crate) fn thread_cpu_s() -> f64 {
    f64::NAN
}

#[cfg(unix)]
pub(crate) fn thread_cpu_s() -> f64 {
    cpu_clock_s(libc::CLOCK_THREAD_CPUTIME_ID)
}

/// The CPU time of every thread of this process (the two-thread master's rows).
#[cfg(unix)]
pub(crate) fn process_cpu_s() -> f64 {
    cpu_clock_s(libc::CLOCK_PROCESS_CPUTIME_ID)
}

#[cfg(not(unix))]
pub(crate) fn process_cpu_s() -> f64 {
    f64::NAN
}

#[cfg(unix)]
pub(crate) fn cpu_clock_s(clock: libc::clockid_t) -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec of the platform's layout (libc's).
    if unsafe { libc::clock_gettime(clock, &mut ts) } == 0 {
        ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
    } else {
        f64::NAN
    }
}

impl Clock {
    pub(crate) fn start() -> Clock {
        Clock { wall: Instant::now(), cpu: thread_cpu_s() }
    }
    /// (wall, cpu) seconds since `start`.
    pub(crate) fn stop(&self) -> (f64, f64) {
        let cpu = thread_cpu_s() - self.cpu;
        (self.wall.elapsed().as_secs_f64(), cpu)
    }
}

/// The best (smallest) wall and CPU times of the repeats. On this shared virtual
/// machine the same run varies by up to 1.7x between processes (other guests, clock);
/// interference only ever adds time, so the minimum is the reproducible estimate of
/// what the code costs, as `timeit` recommends. Applied to every row, ours and the
/// Python ones alike.
pub(crate) fn bests(v: &[(f64, f64)]) -> (f64, f64) {
    let best = |f: fn(&(f64, f64)) -> f64| v.iter().map(f).fold(f64::INFINITY, f64::min);
    (best(|x| x.0), best(|x| x.1))
}

/// Peak resident set size of this process, KiB.
pub(crate) fn peak_kib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        })
        .unwrap_or(f64::NAN)
}
