//! One measured row of the benchmark table, and its line between processes.

use crate::clock::bests;

/// Communication step of every 2048 Hz row, s.
pub(crate) const H: f64 = monitoring::DEFAULT_STEP;
/// Its rate, Hz (real time is this many samples a second).
pub(crate) const RATE: f64 = monitoring::SAMPLE_RATE;

/// One measured row.
#[derive(Debug, Clone, Default)]
pub(crate) struct Row {
    pub(crate) name: String,
    /// Simulated seconds per run.
    pub(crate) sim_s: f64,
    /// Samples (2048 Hz communication points) per run.
    pub(crate) samples: f64,
    /// Median wall time of one run, s.
    pub(crate) wall_s: f64,
    /// Median CPU time of one run, s.
    pub(crate) cpu_s: f64,
    /// Peak resident memory of the process that ran the row, KiB.
    pub(crate) peak_kib: f64,
    /// Accuracy or remark.
    pub(crate) note: String,
}

impl Row {
    /// A row of `samples` samples over `sim` simulated seconds per run, timed by the best
    /// (wall, CPU) of `times`.
    pub(crate) fn timed(
        name: impl Into<String>,
        sim: f64,
        samples: f64,
        times: &[(f64, f64)],
        note: impl Into<String>,
    ) -> Row {
        let (wall_s, cpu_s) = bests(times);
        Row { name: name.into(), sim_s: sim, samples, wall_s, cpu_s, note: note.into(), ..Default::default() }
    }

    pub(crate) fn ns_per_sample(&self) -> f64 {
        self.wall_s / self.samples * 1e9
    }
    pub(crate) fn cpu_ns_per_sample(&self) -> f64 {
        self.cpu_s / self.samples * 1e9
    }
    /// Whether the row has a thread CPU time (the rows on several threads or
    /// processes are timed by the wall clock).
    pub(crate) fn cpu_timed(&self) -> bool {
        self.cpu_s.is_finite() && self.cpu_s > 0.0
    }
    /// CPU ns per sample where measured (the steadier number on a shared machine),
    /// else wall.
    pub(crate) fn steady_ns(&self) -> f64 {
        if self.cpu_timed() {
            self.cpu_ns_per_sample()
        } else {
            self.ns_per_sample()
        }
    }
    /// The row as the bench reports it when it is done, timed as [`Row::steady_ns`].
    pub(crate) fn progress_line(&self) -> String {
        let clock = if self.cpu_timed() { "CPU" } else { "wall" };
        let ns = self.steady_ns();
        format!("  {:<22} {:>10.1} ns/sample  {:>10.1}x real time ({clock})", self.name, ns, 1e9 / ns / RATE)
    }
    pub(crate) fn line(&self) -> String {
        format!(
            "ROW\t{}\t{:e}\t{:e}\t{:e}\t{:e}\t{:e}\t{}",
            self.name, self.sim_s, self.samples, self.wall_s, self.cpu_s, self.peak_kib, self.note
        )
    }
    pub(crate) fn parse(l: &str) -> Option<Row> {
        let f: Vec<&str> = l.strip_prefix("ROW\t")?.splitn(7, '\t').collect();
        if f.len() < 6 {
            return None;
        }
        Some(Row {
            name: f[0].to_string(),
            sim_s: f[1].parse().ok()?,
            samples: f[2].parse().ok()?,
            wall_s: f[3].parse().ok()?,
            cpu_s: f[4].parse().ok()?,
            peak_kib: f[5].parse().ok()?,
            note: f.get(6).unwrap_or(&"").to_string(),
        })
    }
}
