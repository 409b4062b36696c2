//! `bogie bench [--quick]`: every row of the benchmark table in one invocation.
//!
//! The FMUs are loaded from their packed `.fmu` archives through the FMI 2.0 C API
//! (the `fmi` crate: unzip, parse, dlopen), exactly as any master would use them.
//! Each Rust row runs in a child process (`bogie bench --row NAME`), so its peak
//! memory (VmHWM) is its own; the fmpy and scipy rows come from
//! `tools/python/bench.py` (Python from `$PY`, else `.venv/bin/python`).
//!
//! Timings are the best of the repeats. The table gives ratios to our own row
//! (BogieTrack alone at 2048 Hz, or the coupled system in the `bogie` master).

use anyhow::{anyhow, bail, Context, Result};
use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::traits::{FmiImport, FmiStatus};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// Communication step of every 2048 Hz row, s.
const H: f64 = 1.0 / 2048.0;
/// Speed of every run, m/s: BogieTrack's start value of V (137 km/h).
const V: f64 = bogie_core::variables::start::V;

#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {
    /// Short runs and few repeats (< 60 s in all; what CI runs).
    #[arg(long)]
    quick: bool,
    /// Folder of BogieTrack.fmu and CccDetector.fmu (default: <target>/fmu, then target/fmu).
    #[arg(long)]
    fmu_dir: Option<PathBuf>,
    /// Skip the fmpy and scipy rows.
    #[arg(long)]
    no_python: bool,
    /// Run one row in this process and print its result as one line (internal).
    #[arg(long, hide = true)]
    row: Option<String>,
    /// Simulated seconds of the BogieTrack-alone rows (internal: for profiling).
    #[arg(long, hide = true)]
    sim: Option<f64>,
}

/// One measured row.
#[derive(Debug, Clone, Default)]
struct Row {
    name: String,
    /// Simulated seconds per run.
    sim_s: f64,
    /// Samples (2048 Hz communication points) per run.
    samples: f64,
    /// Median wall time of one run, s.
    wall_s: f64,
    /// Median CPU time of one run, s.
    cpu_s: f64,
    /// Peak resident memory of the process that ran the row, KiB.
    peak_kib: f64,
    /// Accuracy or remark.
    note: String,
}

impl Row {
    /// A row of `samples` samples over `sim` simulated seconds per run, timed by the best
    /// (wall, CPU) of `times`.
    fn timed(name: impl Into<String>, sim: f64, samples: f64, times: &[(f64, f64)], note: impl Into<String>) -> Row {
        let (wall_s, cpu_s) = bests(times);
        Row { name: name.into(), sim_s: sim, samples, wall_s, cpu_s, note: note.into(), ..Default::default() }
    }

    fn ns_per_sample(&self) -> f64 {
        self.wall_s / self.samples * 1e9
    }
    fn cpu_ns_per_sample(&self) -> f64 {
        self.cpu_s / self.samples * 1e9
    }
    /// Whether the row has a thread CPU time (the rows on several threads or
    /// processes are timed by the wall clock).
    fn cpu_timed(&self) -> bool {
        self.cpu_s.is_finite() && self.cpu_s > 0.0
    }
    /// CPU ns per sample where measured (the steadier number on a shared machine),
    /// else wall.
    fn steady_ns(&self) -> f64 {
        if self.cpu_timed() {
            self.cpu_ns_per_sample()
        } else {
            self.ns_per_sample()
        }
    }
    /// The row as the bench reports it when it is done, timed as [`Row::steady_ns`].
    fn progress_line(&self) -> String {
        let clock = if self.cpu_timed() { "CPU" } else { "wall" };
        let ns = self.steady_ns();
        format!("  {:<22} {:>10.1} ns/sample  {:>10.1}x real time ({clock})", self.name, ns, 1e9 / ns / 2048.0)
    }
    fn line(&self) -> String {
        format!(
            "ROW\t{}\t{:e}\t{:e}\t{:e}\t{:e}\t{:e}\t{}",
            self.name, self.sim_s, self.samples, self.wall_s, self.cpu_s, self.peak_kib, self.note
        )
    }
    fn parse(l: &str) -> Option<Row> {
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

// ---- loading FMUs through the C API -----------------------------------------------

/// An imported FMU (the unpacked archive and its variables by name).
struct Fmu {
    import: Fmi2Import,
    vrs: BTreeMap<String, u32>,
}

impl Fmu {
    fn load(path: &Path) -> Result<Fmu> {
        let import: Fmi2Import =
            fmi::import::from_path(path).with_context(|| format!("importing {}", path.display()))?;
        let vrs =
            import.model_description().get_model_variables().map(|v| (v.name.clone(), v.value_reference)).collect();
        Ok(Fmu { import, vrs })
    }

    fn vr(&self, name: &str) -> Result<u32> {
        self.vrs.get(name).copied().ok_or_else(|| anyhow!("no variable \"{name}\""))
    }

    fn has(&self, name: &str) -> bool {
        self.vrs.contains_key(name)
    }

    /// A new instance, parameters set, initialised at t = 0.
    fn start(&self, name: &str, reals: &[(&str, f64)]) -> Result<InstanceCS> {
        let mut inst =
            InstanceCS::new(&self.import, name, false, false).map_err(|e| anyhow!("instantiating {name}: {e}"))?;
        inst.setup_experiment(None, 0.0, None).map_err(|e| anyhow!("{name}: fmi2SetupExperiment: {e:?}"))?;
        for &(n, x) in reals {
            let vr = self.vr(n)?;
            inst.set_real(&[vr], &[x]).map_err(|e| anyhow!("{name}: setting {n} = {x}: {e:?}"))?;
        }
        inst.enter_initialization_mode().map_err(|e| anyhow!("{name}: fmi2EnterInitializationMode: {e:?}"))?;
        inst.exit_initialization_mode().map_err(|e| anyhow!("{name}: fmi2ExitInitializationMode: {e:?}"))?;
        Ok(inst)
    }
}

fn fmu_dir(args: &BenchArgs) -> PathBuf {
    if let Some(d) = &args.fmu_dir {
        return d.clone();
    }
    let own = crate::pack::target_dir().join("fmu");
    if own.join("BogieTrack.fmu").exists() {
        own
    } else {
        crate::pack::workspace_root().join("target").join("fmu")
    }
}

/// Wall time and this thread's CPU time (the CPU time leaves out the time the
/// thread waited for a core: on a loaded machine it is the steadier number).
#[derive(Clone, Copy)]
struct Clock {
    wall: Instant,
    cpu: f64,
}

/// Benchmarks are Linux-only; the Windows build of `bogie` (run under Wine by the
/// tests) has no thread CPU clock.
#[cfg(not(unix))]
fn thread_cpu_s() -> f64 {
    f64::NAN
}

#[cfg(unix)]
fn thread_cpu_s() -> f64 {
    cpu_clock_s(libc::CLOCK_THREAD_CPUTIME_ID)
}

/// The CPU time of every thread of this process (the two-thread master's rows).
#[cfg(unix)]
fn process_cpu_s() -> f64 {
    cpu_clock_s(libc::CLOCK_PROCESS_CPUTIME_ID)
}

#[cfg(not(unix))]
fn process_cpu_s() -> f64 {
    f64::NAN
}

#[cfg(unix)]
fn cpu_clock_s(clock: libc::clockid_t) -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec of the platform's layout (libc's).
    if unsafe { libc::clock_gettime(clock, &mut ts) } == 0 {
        ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
    } else {
        f64::NAN
    }
}

impl Clock {
    fn start() -> Clock {
        Clock { wall: Instant::now(), cpu: thread_cpu_s() }
    }
    /// (wall, cpu) seconds since `start`.
    fn stop(&self) -> (f64, f64) {
        let cpu = thread_cpu_s() - self.cpu;
        (self.wall.elapsed().as_secs_f64(), cpu)
    }
}

/// The best (smallest) wall and CPU times of the repeats. On this shared virtual
/// machine the same run varies by up to 1.7x between processes (other guests, clock);
/// interference only ever adds time, so the minimum is the reproducible estimate of
/// what the code costs, as `timeit` recommends. Applied to every row, ours and the
/// Python ones alike.
fn bests(v: &[(f64, f64)]) -> (f64, f64) {
    let best = |f: fn(&(f64, f64)) -> f64| v.iter().map(f).fold(f64::INFINITY, f64::min);
    (best(|x| x.0), best(|x| x.1))
}

/// Peak resident set size of this process, KiB.
fn peak_kib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        })
        .unwrap_or(f64::NAN)
}

fn ok<T, E: std::fmt::Debug>(r: Result<T, E>, what: &str) -> Result<T> {
    r.map_err(|e| anyhow!("{what}: {e:?}"))
}

// ---- the rows ---------------------------------------------------------------------

/// What one row needs: durations and repeats.
struct Plan {
    quick: bool,
    repeats: usize,
    sim: Option<f64>,
}

/// BogieTrack alone at 2048 Hz: per sample set V (with `set_v`), doStep, get a_b1
/// and a_b2. Without `set_v` the speed stays at its start value, as when a master
/// sends only inputs that changed.
fn row_bogie(dir: &Path, p: &Plan, set_v: bool) -> Result<Row> {
    let fmu = Fmu::load(&dir.join("BogieTrack.fmu"))?;
    let (v_vr, a1, a2) = (fmu.vr("V")?, fmu.vr("a_b1")?, fmu.vr("a_b2")?);
    let sim = p.sim.unwrap_or(if p.quick { 5.0 } else { 20.0 });
    let n = (sim / H).round() as usize;
    let mut times = Vec::new();
    let mut check = 0.0;
    // One instance; each repeat rewinds it to t = 0 through an FMU state, so the
    // repeats time the step loop only (building the track is not part of it).
    let mut b = fmu.start("bogie", &[])?;
    let start = ok(b.get_fmu_state(), "fmi2GetFMUstate")?;
    let reps = if p.sim.is_some() { p.repeats * 5 } else { p.repeats };
    for _ in 0..reps {
        ok(b.set_fmu_state(&start).ok(), "fmi2SetFMUstate")?;
        let mut out = [0.0; 2];
        let t0 = Clock::start();
        for k in 0..n {
            if set_v {
                ok(b.set_real(&[v_vr], &[V]), "set V")?;
            }
            ok(b.do_step(k as f64 * H, H, true), "doStep")?;
            ok(b.get_real(&[a1, a2], &mut out), "get a_b")?;
            check += out[0];
        }
        times.push(t0.stop());
    }
    std::hint::black_box(check);
    let (name, note) = if set_v {
        ("bogie-2048", "set V, doStep, get a_b1 a_b2")
    } else {
        ("bogie-2048-noset", "doStep, get a_b1 a_b2 (V unchanged)")
    };
    Ok(Row::timed(name, sim, n as f64, &times, note))
}

/// BogieTrack alone, one doStep over the whole run (internal sub-steps only).
fn row_bogie_big(dir: &Path, p: &Plan) -> Result<Row> {
    let fmu = Fmu::load(&dir.join("BogieTrack.fmu"))?;
    let a1 = fmu.vr("a_b1")?;
    let sim = p.sim.unwrap_or(if p.quick { 5.0 } else { 20.0 });
    let mut times = Vec::new();
    for _ in 0..p.repeats {
        let mut b = fmu.start("bogie", &[])?;
        let mut out = [0.0];
        let t0 = Clock::start();
        ok(b.do_step(0.0, sim, true), "doStep")?;
        ok(b.get_real(&[a1], &mut out), "get a_b1")?;
        times.push(t0.stop());
    }
    Ok(Row::timed("bogie-1step", sim, sim / H, &times, "sub-steps of 1/2048 s"))
}

/// The detector's variables the master uses.
struct DetVars {
    a1: u32,
    a2: u32,
    v: u32,
    ccc: u32,
}

fn det_vars(fmu: &Fmu) -> Result<DetVars> {
    Ok(DetVars { a1: fmu.vr("a1")?, a2: fmu.vr("a2")?, v: fmu.vr("V")?, ccc: fmu.vr("ccc")? })
}

/// BogieTrack → CccDetector at 2048 Hz exchange in the project's master
/// (`master::System`, as `bogie simulate` runs it): a_b1, a_b2 → a1, a2, one constant
/// speed to both. Without `csv` the master reads only the connected outputs and records
/// nothing; with it, every output of both FMUs goes to a CSV file. The time is the
/// whole `System::run` (initialisation included: building the track, ~ms).
///
/// With `two_threads`, [`System::run_pipelined`](crate::master::System::run_pipelined):
/// the bogie on a thread of its own; the time is then (wall, both threads' CPU).
fn run_coupled(
    bogie: &crate::fmu::Fmu,
    det: &crate::fmu::Fmu,
    sim: f64,
    csv: Option<&Path>,
    two_threads: bool,
) -> Result<(f64, f64)> {
    use crate::master::{Connection, CsvRecorder, Element, Experiment, NoRecorder, System};
    use cosim::variables::Value;
    // The constant speed is a start value of both, as `bogie simulate` gives it.
    let speed = || vec![("V".to_string(), Value::Real(V))];
    let elements = [
        Element { name: "bogie".into(), fmu: bogie, start: speed() },
        Element { name: "detector".into(), fmu: det, start: speed() },
    ];
    let conn = |a: &str, b: &str| Connection { from: ("bogie".into(), a.into()), to: ("detector".into(), b.into()) };
    let connections = [conn("a_b1", "a1"), conn("a_b2", "a2")];
    let mut sys = System::new(&elements, &connections, vec![], vec![])?;
    let exp = Experiment { start: 0.0, stop: sim, step: H };
    let (t0, cpu0) = (Clock::start(), process_cpu_s());
    match csv {
        None if two_threads => {
            sys.run_pipelined(&exp, &mut NoRecorder, &mut |_, _| {})?;
            return Ok((t0.stop().0, process_cpu_s() - cpu0));
        }
        None => {
            sys.run(&exp, &mut NoRecorder, &mut |_, _| {})?;
        }
        Some(path) => {
            // The library's streaming recorder, as `bogie run` writes its file; the
            // numeric outputs (as `bogie simulate` records them), not the Strings.
            let w = std::io::BufWriter::new(std::fs::File::create(path)?);
            let mut rec = CsvRecorder::new(w, &sys.columns, &sys.kinds, &[], 1)?;
            sys.run(&exp, &mut rec, &mut |_, _| {})?;
            rec.finish()?;
        }
    }
    Ok(t0.stop())
}

fn row_coupled(dir: &Path, p: &Plan, sim: f64, csv: bool, two_threads: bool) -> Result<Row> {
    let bogie = crate::fmu::Fmu::open(dir.join("BogieTrack.fmu"))?;
    let det = crate::fmu::Fmu::open(dir.join("CccDetector.fmu"))?;
    let reps = if sim > 500.0 { p.repeats.min(3) } else { p.repeats };
    let mut times = Vec::new();
    let tmp = tempfile::tempdir()?;
    let path = tmp.path().join("results.csv");
    for _ in 0..reps {
        times.push(run_coupled(&bogie, &det, sim, csv.then_some(path.as_path()), two_threads)?);
    }
    if two_threads {
        // Timed by the wall clock: the CPU time of two threads is not the run's time.
        let (wall, cpu) = bests(&times);
        let note = format!(
            "bogie master on two threads (the bogie a block ahead), wall time; both threads' CPU {:.1} ns/sample",
            cpu / (sim / H) * 1e9
        );
        let name = format!("coupled-{sim}s-2threads");
        return Ok(Row {
            name,
            sim_s: sim,
            samples: sim / H,
            wall_s: wall,
            cpu_s: f64::NAN,
            note,
            ..Default::default()
        });
    }
    let name = if csv { format!("coupled-{sim}s+csv") } else { format!("coupled-{sim}s") };
    let note = if csv {
        "bogie master, every numeric output to a CSV file (cosim::record::CsvRecorder)".to_string()
    } else {
        "bogie master, exchange only (init included)".to_string()
    };
    Ok(Row::timed(name, sim, sim / H, &times, note))
}

/// The same exchange as a minimal hand-written loop on the C API (no master
/// bookkeeping): per step set a1, a2, V on the detector, step both, get a_b1, a_b2
/// and ccc (the bogie's V stays at its start value: the master does not re-send an
/// unchanged input either). Shows what the FMUs cost without the master.
fn row_coupled_loop(dir: &Path, p: &Plan) -> Result<Row> {
    let bogie = Fmu::load(&dir.join("BogieTrack.fmu"))?;
    let det = Fmu::load(&dir.join("CccDetector.fmu"))?;
    let (ba1, ba2) = (bogie.vr("a_b1")?, bogie.vr("a_b2")?);
    let d = det_vars(&det)?;
    let sim = 20.0;
    let n = (sim / H).round() as usize;
    let mut times = Vec::new();
    for _ in 0..p.repeats {
        let mut b = bogie.start("bogie", &[])?;
        let mut c = det.start("detector", &[])?;
        let (mut ab, mut ccc) = ([0.0; 2], [0.0]);
        let t0 = Clock::start();
        ok(b.get_real(&[ba1, ba2], &mut ab), "get a_b")?;
        for k in 0..n {
            let t = k as f64 * H;
            ok(c.set_real(&[d.a1, d.a2, d.v], &[ab[0], ab[1], V]), "detector set")?;
            ok(b.do_step(t, H, true), "bogie doStep")?;
            ok(c.do_step(t, H, true), "detector doStep")?;
            ok(b.get_real(&[ba1, ba2], &mut ab), "get a_b")?;
            ok(c.get_real(&[d.ccc], &mut ccc), "get ccc")?;
        }
        times.push(t0.stop());
        std::hint::black_box(ccc);
    }
    Ok(Row::timed("coupled-loop-20s", sim, n as f64, &times, "minimal C-API loop, no master"))
}

/// CccDetector alone: recorded accelerations in, per sample set a1, a2, V, doStep,
/// get ccc. `window` and the other parameters from `params`.
fn row_detector(dir: &Path, p: &Plan, name: &str, params: &[(&str, f64)]) -> Result<Row> {
    let bogie = Fmu::load(&dir.join("BogieTrack.fmu"))?;
    let det = Fmu::load(&dir.join("CccDetector.fmu"))?;
    let d = det_vars(&det)?;
    let sim = if p.quick { 20.0 } else { 60.0 };
    let n = (sim / H).round() as usize;
    // The input signals: BogieTrack's accelerations (computed once, not timed).
    let (ba1, ba2) = (bogie.vr("a_b1")?, bogie.vr("a_b2")?);
    let mut b = bogie.start("bogie", &[])?;
    let mut sig = Vec::with_capacity(n);
    let mut ab = [0.0; 2];
    for k in 0..n {
        ok(b.get_real(&[ba1, ba2], &mut ab), "get a_b")?;
        sig.push(ab);
        ok(b.do_step(k as f64 * H, H, true), "bogie doStep")?;
    }
    let mut times = Vec::new();
    let mut ccc = [0.0];
    for _ in 0..p.repeats {
        let mut c = det.start("detector", params)?;
        let t0 = Clock::start();
        for (k, s) in sig.iter().enumerate() {
            ok(c.set_real(&[d.a1, d.a2, d.v], &[s[0], s[1], V]), "detector set")?;
            ok(c.do_step(k as f64 * H, H, true), "detector doStep")?;
            ok(c.get_real(&[d.ccc], &mut ccc), "get ccc")?;
        }
        times.push(t0.stop());
    }
    let note = params.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(" ");
    Ok(Row::timed(name, sim, n as f64, &times, note))
}

// ---- sweeps ----------------------------------------------------------------------

/// Runs of the default study grid (every k-th, so that speeds and conditions mix),
/// as a scenario table.
fn study_table(n: usize) -> Result<String> {
    use clap::Parser;
    #[derive(Parser)]
    struct W {
        #[command(flatten)]
        a: crate::study::StudyArgs,
    }
    let a = W::parse_from(["study"]).a;
    let (header, cells) = crate::study::grid_table(&a, &crate::study::conditions(&a.failures, &a.both)?);
    let k = (cells.len() / n).max(1);
    let mut csv = header.join(",") + "\n";
    for (_, _, c) in cells.iter().step_by(k).take(n) {
        csv += &(c.join(",") + "\n");
    }
    Ok(csv)
}

fn sweep_runs(quick: bool) -> usize {
    if quick {
        6
    } else {
        60
    }
}

/// The default study's runs through the sweep engine (in-process runner, journal,
/// Parquet summary) on `threads` threads: runs per second.
fn row_sweep(p: &Plan, threads: usize) -> Result<Row> {
    let n = sweep_runs(p.quick);
    let (rows, _) = crate::sweep::read_table_text(&study_table(n)?, "bench")?;
    let setup = crate::scenario::Setup::default();
    let runner =
        crate::sweep::StudyRunner::new(setup.clone(), crate::study::load_reference(None, &setup.detector_config()?)?);
    let mut walls = Vec::new();
    for _ in 0..if p.quick { 1 } else { 2 } {
        let tmp = tempfile::tempdir()?;
        let t0 = Instant::now();
        let r = crate::sweep::sweep(&runner, &rows, tmp.path(), threads, false, true)?;
        walls.push(t0.elapsed().as_secs_f64());
        if r.failed > 0 {
            bail!("{} runs failed", r.failed);
        }
    }
    let wall = walls.iter().copied().fold(f64::INFINITY, f64::min);
    Ok(sweep_row(format!("sweep-{threads}core"), n, wall, &format!("{n} default-study runs, {threads} threads (wall)")))
}

/// A row of `n` study runs of 24 s in `wall` seconds (several threads: no CPU time).
fn sweep_row(name: String, n: usize, wall: f64, what: &str) -> Row {
    let sim = 24.0;
    Row {
        name,
        sim_s: sim,
        samples: n as f64 * sim / H,
        wall_s: wall,
        cpu_s: f64::NAN,
        note: format!("{:.2} runs/s: {what}", n as f64 / wall),
        ..Default::default()
    }
}

/// The same runs on a Dask LocalCluster (2 worker processes, TCP), timed from
/// submitting to the gathered summary (the cluster's start is not counted).
fn row_sweep_dask(p: &Plan) -> Result<Row> {
    let n = sweep_runs(p.quick);
    let tmp = tempfile::tempdir()?;
    let table = tmp.path().join("table.csv");
    std::fs::write(&table, study_table(n)?)?;
    let code = "import sys; sys.path.insert(0, sys.argv[1]); import bogie_sweep; bogie_sweep.bench(sys.argv[2], int(sys.argv[3]))";
    let out = Command::new(python())
        .args(["-c", code])
        .arg(crate::pack::workspace_root().join("tools/python"))
        .arg(&table)
        .arg(if p.quick { "1" } else { "2" })
        .env("BOGIE_BIN", std::env::current_exe()?)
        .output()?;
    let text = String::from_utf8_lossy(&out.stdout);
    let wall: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("SECONDS\t"))
        .and_then(|s| s.trim().parse().ok())
        .ok_or_else(|| anyhow!("bogie_sweep.bench: {}", String::from_utf8_lossy(&out.stderr).trim()))?;
    Ok(sweep_row("sweep-dask".into(), n, wall, "the same runs, Dask LocalCluster of 2 worker processes (wall)"))
}

/// The summary's cost per run: a journal line written and flushed per run, then the
/// Parquet summary of all of them. Here "samples" are runs: ns/sample is ns per run.
fn row_sweep_summary(p: &Plan) -> Result<Row> {
    use crate::sweep::{write_summary, Summary, STUDY_COLUMNS};
    let n = if p.quick { 2000 } else { 20000 };
    let cols: Vec<String> = STUDY_COLUMNS.iter().map(|c| c.to_string()).collect();
    let rows: Vec<Summary> = (0..n)
        .map(|i| Summary {
            id: format!("run-{i}"),
            key: format!("{i:016x}"),
            ok: i % 50 != 0,
            error: (i % 50 == 0)
                .then(|| "detector (CccDetector): fmi2ExitInitializationMode returned Error".to_string()),
            wall_s: 0.1 + i as f64 * 1e-6,
            values: (0..cols.len()).map(|k| (k != 2 || i % 3 == 0).then_some(i as f64 * 0.37 + k as f64)).collect(),
        })
        .collect();
    let mut times = Vec::new();
    for _ in 0..p.repeats {
        let tmp = tempfile::tempdir()?;
        let c = Clock::start();
        let mut j = std::fs::File::create(tmp.path().join("runs.tsv"))?;
        for s in &rows {
            j.write_all(s.line().as_bytes())?;
            j.flush()?;
        }
        write_summary(&tmp.path().join("summary.parquet"), &cols, &rows.iter().collect::<Vec<_>>())?;
        times.push(c.stop());
    }
    let (wall, cpu) = bests(&times);
    Ok(Row {
        name: "sweep-summary".into(),
        sim_s: 0.0,
        samples: n as f64,
        wall_s: wall,
        cpu_s: cpu,
        note: format!("per run: journal line + share of the Parquet summary ({n} runs; ns/sample = ns per run)"),
        ..Default::default()
    })
}

/// The rows run in child processes, in table order.
fn rust_rows(quick: bool, detector: Option<&Fmu>) -> Vec<String> {
    let mut r = vec!["bogie-2048".to_string(), "bogie-2048-noset".to_string(), "bogie-1step".to_string()];
    r.extend(["sweep-1core", "sweep-2core", "sweep-dask", "sweep-summary"].map(String::from));
    if let Some(det) = detector {
        for s in if quick { vec![20, 200] } else { vec![20, 200, 2000] } {
            r.push(format!("coupled-{s}"));
        }
        r.push("coupled-200-2threads".into());
        r.push("coupled-loop-20".into());
        r.push("coupled-20+csv".into());
        r.push("detector".into());
        if det.has("window") {
            for w in [2, 5, 10, 20] {
                r.push(format!("detector-window-{w}"));
            }
        }
        // The lag range is sized for the lowest speed: 1.5 wheelbase / v_min.
        if det.has("v_min") {
            for v in ["7.5", "30"] {
                r.push(format!("detector-vmin-{v}"));
            }
        }
    }
    r
}

fn run_row(dir: &Path, name: &str, p: &Plan) -> Result<Row> {
    let mut row = match name {
        "bogie-2048" => row_bogie(dir, p, true)?,
        "bogie-2048-noset" => row_bogie(dir, p, false)?,
        "bogie-1step" => row_bogie_big(dir, p)?,
        "detector" => row_detector(dir, p, "detector", &[])?,
        "coupled-20+csv" => row_coupled(dir, p, 20.0, true, false)?,
        "coupled-200-2threads" => row_coupled(dir, p, 200.0, false, true)?,
        "coupled-loop-20" => row_coupled_loop(dir, p)?,
        "sweep-1core" => row_sweep(p, 1)?,
        "sweep-2core" => row_sweep(p, 2)?,
        "sweep-dask" => row_sweep_dask(p)?,
        "sweep-summary" => row_sweep_summary(p)?,
        n if n.starts_with("coupled-") => row_coupled(dir, p, n["coupled-".len()..].parse()?, false, false)?,
        n if n.starts_with("detector-vmin-") => {
            let v: f64 = n["detector-vmin-".len()..].parse()?;
            row_detector(dir, p, n, &[("v_min", v)])?
        }
        n if n.starts_with("detector-window-") => {
            let w: f64 = n["detector-window-".len()..].parse()?;
            row_detector(dir, p, n, &[("window", w)])?
        }
        _ => bail!("unknown row {name}"),
    };
    row.peak_kib = peak_kib();
    Ok(row)
}

fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("PY") {
        return PathBuf::from(p);
    }
    let venv = crate::pack::workspace_root().join(".venv/bin/python");
    if venv.exists() {
        venv
    } else {
        PathBuf::from("python3")
    }
}

fn load_avg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

pub fn run(args: &BenchArgs) -> Result<()> {
    let dir = fmu_dir(args);
    let plan = Plan { quick: args.quick, repeats: if args.quick { 3 } else { 7 }, sim: args.sim };
    if let Some(name) = &args.row {
        let row = run_row(&dir, name, &plan)?;
        println!("{}", row.line());
        return Ok(());
    }
    let t_all = Instant::now();
    if !dir.join("BogieTrack.fmu").exists() {
        bail!("{} not found: run `bogie pack` first", dir.join("BogieTrack.fmu").display());
    }
    let det_path = dir.join("CccDetector.fmu");
    let detector = if det_path.exists() { Some(Fmu::load(&det_path)?) } else { None };
    println!("bogie bench{}: FMUs from {}", if args.quick { " --quick" } else { "" }, dir.display());
    println!("machine: {}; load average before: {}", machine(), load_avg());
    if detector.is_none() {
        println!("note: {} does not exist: the coupled and detector rows are skipped", det_path.display());
    }
    let exe = std::env::current_exe()?;
    let mut rows = Vec::new();
    for name in rust_rows(args.quick, detector.as_ref()) {
        let mut cmd = Command::new(&exe);
        cmd.args(["bench", "--row", &name, "--fmu-dir"]).arg(&dir);
        if args.quick {
            cmd.arg("--quick");
        }
        let out = cmd.output().with_context(|| format!("running row {name}"))?;
        let text = String::from_utf8_lossy(&out.stdout);
        match text.lines().find_map(Row::parse) {
            Some(r) if out.status.success() => {
                eprintln!("{}", r.progress_line());
                rows.push(r)
            }
            _ => println!("row {name} failed: {}", String::from_utf8_lossy(&out.stderr).trim()),
        }
    }
    if !args.no_python {
        let script = crate::pack::workspace_root().join("tools/python/bench.py");
        let mut cmd = Command::new(python());
        cmd.arg(&script).arg("--fmu-dir").arg(&dir);
        if args.quick {
            cmd.arg("--quick");
        }
        match cmd.output() {
            Ok(out) => {
                let text = String::from_utf8_lossy(&out.stdout);
                for r in text.lines().filter_map(Row::parse) {
                    eprintln!("{}", r.progress_line());
                    rows.push(r);
                }
                for l in text.lines().filter(|l| l.starts_with("NOTE")) {
                    println!("{}", l.trim_start_matches("NOTE").trim());
                }
                if !out.status.success() {
                    println!(
                        "python rows: {} failed: {}",
                        script.display(),
                        String::from_utf8_lossy(&out.stderr).trim()
                    );
                }
            }
            Err(e) => println!("python rows skipped: {} ({e})", python().display()),
        }
    }
    print_table(&rows);
    println!("load average after: {}; bench took {:.1} s", load_avg(), t_all.elapsed().as_secs_f64());
    Ok(())
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let n = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    format!("{cpu}, {n} cores (every row runs on one)")
}

/// The reference row a row is compared with: ours of the same kind (the coupled
/// system at 200 s, where the initialisation no longer counts).
fn reference(name: &str) -> &'static str {
    if name.starts_with("sweep") {
        "sweep-1core"
    } else if name.starts_with("detector") || name.starts_with("numpy-ccc") {
        "detector"
    } else if name.starts_with("coupled") || name.starts_with("fmpy-coupled") {
        "coupled-200s"
    } else {
        "bogie-2048"
    }
}

fn print_table(rows: &[Row]) {
    println!();
    println!(
        "| {:<22} | {:>7} | {:>10} | {:>10} | {:>10} | {:>11} | {:>9} | {:>8} | note |",
        "row", "sim. s", "ns/sample", "CPU ns/s.", "samples/s", "x real time", "vs ours", "peak MiB"
    );
    println!("|{:-<24}|{:->9}|{:->12}|{:->12}|{:->12}|{:->13}|{:->11}|{:->10}|------|", "", "", "", "", "", "", "", "");
    for r in rows {
        let base = rows.iter().find(|b| b.name == reference(&r.name));
        let ratio = base.map(|b| format!("{:.3}x", r.steady_ns() / b.steady_ns())).unwrap_or_else(|| "-".into());
        let cpu = if r.cpu_timed() { format!("{:.1}", r.cpu_ns_per_sample()) } else { "-".into() };
        println!(
            "| {:<22} | {:>7} | {:>10.1} | {:>10} | {:>10.3e} | {:>11.1} | {:>9} | {:>8.1} | {} |",
            r.name,
            r.sim_s,
            r.ns_per_sample(),
            cpu,
            1e9 / r.steady_ns(),
            1e9 / r.steady_ns() / 2048.0,
            ratio,
            r.peak_kib / 1024.0,
            r.note
        );
    }
    println!("ns/sample: wall time per 2048 Hz communication point (best of the repeats); CPU ns/s.: the same in thread CPU time;");
    println!("samples/s, x real time and vs ours are from the CPU time (steadier on a shared machine; equal to wall on an idle one);");
    println!("vs ours: time relative to our row of the same kind (bogie-2048, coupled-200s, detector), > 1 is slower.");
    print_derived(rows);
}

/// The coupled system's cost split into a fixed initialisation (BogieTrack's track
/// synthesis, the detector's buffers) and a cost per sample: a line through the two
/// longest runs, whose slope is the steady-state cost.
fn print_derived(rows: &[Row]) {
    let get = |n: &str| rows.iter().find(|r| r.name == n);
    if let (Some(a), Some(b)) = (get("sweep-1core"), get("sweep-2core")) {
        let runs = a.samples * H / a.sim_s;
        println!(
            "sweep, default study runs: {:.2} runs/s on 1 core, {:.2} runs/s on 2 ({:.2}x)",
            runs / a.wall_s,
            runs / b.wall_s,
            a.wall_s / b.wall_s
        );
        if let Some(d) = get("sweep-dask") {
            println!("sweep on a Dask LocalCluster (2 workers): {:.2} runs/s, overhead {:.1} ms per run against the local sweep on 2 cores", runs / d.wall_s, (d.wall_s - b.wall_s) / runs * 1e3);
        }
    }
    if let Some(s) = get("sweep-summary") {
        println!(
            "sweep summary writing: {:.1} µs per run (journal line flushed + Parquet summary)",
            s.wall_s / s.samples * 1e6
        );
    }
    let coupled: Vec<&Row> = {
        let mut v: Vec<&Row> = rows
            .iter()
            .filter(|r| r.name.starts_with("coupled-") && r.name.ends_with('s') && !r.name.contains("loop"))
            .filter(|r| r.cpu_s.is_finite())
            .collect();
        v.sort_by(|a, b| a.samples.total_cmp(&b.samples));
        v
    };
    if let [.., a, b] = coupled[..] {
        let slope = (b.cpu_s - a.cpu_s) / (b.samples - a.samples);
        let init = a.cpu_s - slope * a.samples;
        println!(
            "coupled system, line through {} and {}: {:.1} ns per sample ({:.0}x real time) plus {:.1} ms of initialisation per run",
            a.name,
            b.name,
            slope * 1e9,
            1.0 / (slope * 2048.0),
            init * 1e3
        );
        // Two threads: the same initialisation (it runs on one), the steps in wall time.
        if let Some(t) = rows.iter().find(|r| r.name.ends_with("-2threads")) {
            let per = (t.wall_s - init) / t.samples;
            println!(
                "coupled system on two threads ({}, wall): {:.1} ns per sample after the same initialisation ({:.0}x real time), {:.2}x faster than on one",
                t.name,
                per * 1e9,
                1.0 / (per * 2048.0),
                slope / per
            );
        }
    }
}
