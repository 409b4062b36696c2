//! The rows: what each one runs and times.

use crate::capi::{ok, Fmu};
use crate::clock::{bests, peak_kib, process_cpu_s, Clock};
use crate::row::{Row, H};
use anyhow::{anyhow, bail, Result};
use fmi::fmi2::instance::{CoSimulation, Common};
use fmi::traits::FmiStatus;
use std::io::Write;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

/// Speed of every run, m/s: BogieTrack's start value of V (137 km/h).
pub(crate) const V: f64 = bogie_core::variables::start::V;

/// What one row needs: durations and repeats.
pub(crate) struct Plan {
    pub(crate) quick: bool,
    pub(crate) repeats: usize,
    pub(crate) sim: Option<f64>,
    /// The Python of the Python rows, and the folder of their scripts.
    pub(crate) python: std::path::PathBuf,
    pub(crate) python_dir: std::path::PathBuf,
}

/// BogieTrack alone at 2048 Hz: per sample set V (with `set_v`), doStep, get a_b1
/// and a_b2. Without `set_v` the speed stays at its start value, as when a master
/// sends only inputs that changed.
pub(crate) fn row_bogie(dir: &Path, p: &Plan, set_v: bool) -> Result<Row> {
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
pub(crate) fn row_bogie_big(dir: &Path, p: &Plan) -> Result<Row> {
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

/// BogieTrack as Model Exchange: one `fmi2SetContinuousStates` + `fmi2GetDerivatives`
/// per sample, the distance x moving on by V H each time (the track read at a new place
/// on every call, as a solver's stages do). What a host's solver pays per evaluation of
/// the right-hand side.
pub(crate) fn row_me_derivatives(dir: &Path, p: &Plan) -> Result<Row> {
    use fmi::fmi2::instance::{InstanceME, ModelExchange};
    let fmu = Fmu::load(&dir.join("BogieTrack.fmu"))?;
    let sim = p.sim.unwrap_or(if p.quick { 5.0 } else { 20.0 });
    let n = (sim / H).round() as usize;
    let mut m = InstanceME::new(&fmu.import, "me", false, false).map_err(|e| anyhow!("instantiating ME: {e}"))?;
    ok(m.setup_experiment(None, 0.0, None), "fmi2SetupExperiment")?;
    ok(m.enter_initialization_mode(), "fmi2EnterInitializationMode")?;
    ok(m.exit_initialization_mode(), "fmi2ExitInitializationMode")?;
    let mut flags = fmi::EventFlags::default();
    ok(m.new_discrete_states(&mut flags), "fmi2NewDiscreteStates")?;
    ok(m.enter_continuous_time_mode(), "fmi2EnterContinuousTimeMode")?;
    let mut x0 = [0.0; bogie_core::continuous::NX];
    ok(m.get_continuous_states(&mut x0), "fmi2GetContinuousStates")?;
    let (mut dx, mut check) = ([0.0; bogie_core::continuous::NX], 0.0);
    let mut times = Vec::new();
    for _ in 0..p.repeats {
        let mut x = x0;
        let t0 = Clock::start();
        for k in 0..n {
            x[bogie_core::continuous::X] = k as f64 * H * V;
            ok(m.set_continuous_states(&x), "fmi2SetContinuousStates")?;
            ok(m.get_derivatives(&mut dx), "fmi2GetDerivatives")?;
            check += dx[8];
        }
        times.push(t0.stop());
    }
    std::hint::black_box(check);
    Ok(Row::timed("bogie-me-derivatives", sim, n as f64, &times, "ME: set states, get derivatives (per call)"))
}

/// BogieTrack as Model Exchange in the master, Dormand–Prince RK45 at a relative
/// tolerance of 1e-6, outputs at 2048 Hz (`bogie run --solver rk45`).
pub(crate) fn row_me_rk45(dir: &Path, p: &Plan) -> Result<Row> {
    use cosim::master::{Experiment, NoRecorder, System};
    let fmu = cosim::fmu::Fmu::open(dir.join("BogieTrack.fmu"))?;
    let sim = p.sim.unwrap_or(if p.quick { 5.0 } else { 20.0 });
    let mut times = Vec::new();
    for _ in 0..p.repeats {
        let solver = cosim::me::Solver::Rk45 { rtol: 1e-6, h_max: H };
        let inst = fmu.instantiate_me("bogie", solver, false)?;
        let mut sys = System::with_instances(vec![(inst, vec![])], &[], vec![], vec![])?;
        let t0 = Clock::start();
        sys.run(&Experiment { start: 0.0, stop: sim, step: H }, &mut NoRecorder, &mut |_, _| {})?;
        times.push(t0.stop());
    }
    let note = "ME in the bogie master, RK45 rtol 1e-6, steps up to 1/2048 s (init included)";
    Ok(Row::timed("bogie-me-rk45", sim, sim / H, &times, note))
}

/// The detector's variables the master uses.
pub(crate) struct DetVars {
    pub(crate) a1: u32,
    pub(crate) a2: u32,
    pub(crate) v: u32,
    pub(crate) ccc: u32,
}

pub(crate) fn det_vars(fmu: &Fmu) -> Result<DetVars> {
    Ok(DetVars { a1: fmu.vr("a1")?, a2: fmu.vr("a2")?, v: fmu.vr("V")?, ccc: fmu.vr("ccc")? })
}

/// BogieTrack → CccDetector at 2048 Hz exchange in the project's master
/// (`master::System`, as `bogie simulate` runs it): a_b1, a_b2 → a1, a2, one constant
/// speed to both. Without `csv` the master reads only the connected outputs and records
/// nothing; with it, every output of both FMUs goes to a CSV file. The time is the
/// whole `System::run` (initialisation included: building the track, ~ms).
///
/// With `two_threads`, [`System::run_pipelined`](cosim::master::System::run_pipelined):
/// the bogie on a thread of its own; the time is then (wall, both threads' CPU).
pub(crate) fn run_coupled(
    bogie: &cosim::fmu::Fmu,
    det: &cosim::fmu::Fmu,
    sim: f64,
    csv: Option<&Path>,
    two_threads: bool,
) -> Result<(f64, f64)> {
    use cosim::master::{Connection, CsvRecorder, Element, Experiment, NoRecorder, System};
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

pub(crate) fn row_coupled(dir: &Path, p: &Plan, sim: f64, csv: bool, two_threads: bool) -> Result<Row> {
    let bogie = cosim::fmu::Fmu::open(dir.join("BogieTrack.fmu"))?;
    let det = cosim::fmu::Fmu::open(dir.join("CccDetector.fmu"))?;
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
pub(crate) fn row_coupled_loop(dir: &Path, p: &Plan) -> Result<Row> {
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
pub(crate) fn row_detector(dir: &Path, p: &Plan, name: &str, params: &[(&str, f64)]) -> Result<Row> {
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
pub(crate) fn study_table(n: usize) -> Result<String> {
    let (header, cells) = monitoring::study::grid_table(&monitoring::study::Plan::default_grid());
    let k = (cells.len() / n).max(1);
    let mut csv = header.join(",") + "\n";
    for (_, _, _, c) in cells.iter().step_by(k).take(n) {
        csv += &(c.join(",") + "\n");
    }
    Ok(csv)
}

pub(crate) fn sweep_runs(quick: bool) -> usize {
    if quick {
        6
    } else {
        60
    }
}

/// The default study's runs through the sweep engine (in-process runner, journal,
/// Parquet summary) on `threads` threads: runs per second.
pub(crate) fn row_sweep(p: &Plan, threads: usize) -> Result<Row> {
    let n = sweep_runs(p.quick);
    let (rows, _) = sweep_engine::table::read_table_text(&study_table(n)?, "bench", monitoring::run_spec::SETTINGS)?;
    let setup = monitoring::setup::Setup::default();
    let reference = monitoring::reference::load(None, &setup.detector_config()?)?;
    let runner = monitoring::study_runner::StudyRunner::new(setup.clone(), reference);
    let opt =
        sweep_engine::Options { threads, series: false, quiet: true, journal_magic: monitoring::JOURNAL_MAGIC.into() };
    let mut walls = Vec::new();
    for _ in 0..if p.quick { 1 } else { 2 } {
        let tmp = tempfile::tempdir()?;
        let t0 = Instant::now();
        let r = sweep_engine::sweep(&runner, &rows, tmp.path(), &opt)?;
        walls.push(t0.elapsed().as_secs_f64());
        if r.failed > 0 {
            bail!("{} runs failed", r.failed);
        }
    }
    let wall = walls.iter().copied().fold(f64::INFINITY, f64::min);
    Ok(sweep_row(format!("sweep-{threads}core"), n, wall, &format!("{n} default-study runs, {threads} threads (wall)")))
}

/// A row of `n` study runs of 24 s in `wall` seconds (several threads: no CPU time).
pub(crate) fn sweep_row(name: String, n: usize, wall: f64, what: &str) -> Row {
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
pub(crate) fn row_sweep_dask(p: &Plan) -> Result<Row> {
    let n = sweep_runs(p.quick);
    let tmp = tempfile::tempdir()?;
    let table = tmp.path().join("table.csv");
    std::fs::write(&table, study_table(n)?)?;
    let code = "import sys; sys.path.insert(0, sys.argv[1]); import bogie_sweep; bogie_sweep.bench(sys.argv[2], int(sys.argv[3]))";
    let out = Command::new(&p.python)
        .args(["-c", code])
        .arg(&p.python_dir)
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
pub(crate) fn row_sweep_summary(p: &Plan) -> Result<Row> {
    use monitoring::study_runner::STUDY_COLUMNS;
    use sweep_engine::{parquet::write_summary, Summary};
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
pub(crate) fn rust_rows(quick: bool, detector: Option<&Fmu>) -> Vec<String> {
    let mut r = vec!["bogie-2048".to_string(), "bogie-2048-noset".to_string(), "bogie-1step".to_string()];
    r.extend(["bogie-me-derivatives", "bogie-me-rk45"].map(String::from));
    r.extend(["sweep-1core", "sweep-2core", "sweep-dask", "sweep-summary"].map(String::from));
    if let Some(det) = detector {
        for s in if quick { vec![20, 200] } else { vec![20, 200, 2000] } {
            r.push(format!("coupled-{s}s"));
        }
        r.push("coupled-200s-2threads".into());
        r.push("coupled-loop-20s".into());
        r.push("coupled-20s+csv".into());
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

pub(crate) fn run_row(dir: &Path, name: &str, p: &Plan) -> Result<Row> {
    let mut row = match name {
        "bogie-2048" => row_bogie(dir, p, true)?,
        "bogie-2048-noset" => row_bogie(dir, p, false)?,
        "bogie-1step" => row_bogie_big(dir, p)?,
        "bogie-me-derivatives" => row_me_derivatives(dir, p)?,
        "bogie-me-rk45" => row_me_rk45(dir, p)?,
        "detector" => row_detector(dir, p, "detector", &[])?,
        "coupled-20s+csv" => row_coupled(dir, p, 20.0, true, false)?,
        "coupled-200s-2threads" => row_coupled(dir, p, 200.0, false, true)?,
        "coupled-loop-20s" => row_coupled_loop(dir, p)?,
        "sweep-1core" => row_sweep(p, 1)?,
        "sweep-2core" => row_sweep(p, 2)?,
        "sweep-dask" => row_sweep_dask(p)?,
        "sweep-summary" => row_sweep_summary(p)?,
        n if n.starts_with("coupled-") && n.ends_with('s') => {
            let sim: f64 = n["coupled-".len()..n.len() - 1].parse().map_err(|_| anyhow!("unknown row {name}"))?;
            row_coupled(dir, p, sim, false, false)?
        }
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
