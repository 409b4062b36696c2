//! The worker pool: jobs on a number of threads, with a progress bar and ETA.

use indicatif::{ProgressBar, ProgressStyle};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Runs `f` over `jobs` on `threads` threads (each with its own state from `init`),
/// with a progress bar and ETA; `done(i, r)` is called as each job finishes.
pub fn pool<T: Sync, S, R>(
    jobs: &[T],
    threads: usize,
    what: &str,
    quiet: bool,
    init: impl Fn() -> S + Sync,
    f: impl Fn(&mut S, &T) -> R + Sync,
    done: impl Fn(usize, R) + Sync,
) {
    let pb = if quiet { ProgressBar::hidden() } else { ProgressBar::new(jobs.len() as u64) };
    pb.set_style(
        ProgressStyle::with_template(&format!("{{bar:40}} {{pos}}/{{len}} {what}, {{elapsed}} elapsed, ETA {{eta}}"))
            .unwrap(),
    );
    let next = AtomicUsize::new(0);
    std::thread::scope(|s| {
        for _ in 0..threads.max(1).min(jobs.len().max(1)) {
            s.spawn(|| {
                let mut st = init();
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= jobs.len() {
                        break;
                    }
                    done(i, f(&mut st, &jobs[i]));
                    pb.inc(1);
                }
            });
        }
    });
    pb.finish_and_clear();
}

/// Runs `f` over `jobs` on `threads` threads with a progress bar; results in order.
pub fn parallel<T: Send + Sync, R: Send>(
    jobs: Vec<T>,
    threads: usize,
    what: &str,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    let results: Mutex<Vec<Option<R>>> = Mutex::new((0..jobs.len()).map(|_| None).collect());
    pool(&jobs, threads, what, false, || (), |_, j| f(j), |i, r| results.lock().unwrap()[i] = Some(r));
    results.into_inner().unwrap().into_iter().map(|r| r.unwrap()).collect()
}

/// The worker threads: `jobs` if given, else one per core.
pub fn threads(jobs: Option<usize>) -> usize {
    jobs.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_job_order_from_every_thread() {
        let jobs: Vec<u64> = (0..50).collect();
        let r = parallel(jobs, 3, "jobs", |&j| j * j);
        assert_eq!(r, (0..50).map(|j| j * j).collect::<Vec<_>>());
        assert_eq!(threads(Some(3)), 3);
    }
}
