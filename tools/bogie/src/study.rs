//! `bogie study`: the detection study, in process (BogieTrack model + detector library).
//!
//! For every speed × damper condition × track seed it runs the bogie model of the
//! setup (`--set bogie.NAME=VALUE`, `--ssv FILE`; default the Minden–Deutz bogie),
//! adds sensor noise and wheel out-of-roundness lines, runs the detector (its
//! parameters from `--set detector.NAME=VALUE`, its reference from `--reference`, or
//! learning first with `--learn`), and reports per speed and condition: detection,
//! the named axle (1, 2, 3 = both), false alarms, for our verdict and for the bare
//! method (CCC at τ below a fixed limit), and, with a failure onset (`--onset`), the
//! time from the onset to the alarm.

use crate::scenario::{simulate, RunSpec, Setup};
use anyhow::{anyhow, bail, Context, Result};
use detector_core::reference::Reference;
use detector_core::verdict::{FEATURE_NAMES, N_FEATURES};
use detector_core::{Config, Detector, Output};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

#[derive(clap::Args, Clone, Debug)]
pub struct StudyArgs {
    /// Speeds in km/h (comma separated).
    #[arg(long, value_delimiter = ',', default_value = "80,90,100,110,120,130,140,150,160")]
    pub speeds: Vec<f64>,
    /// Failure degrees (comma separated); each on axle 1 and on axle 2, plus healthy runs.
    #[arg(long, value_delimiter = ',', default_value = "0.3,0.5,0.7,0.9")]
    pub failures: Vec<f64>,
    /// Both dampers failing: pairs D1/D2 (comma separated).
    #[arg(long, value_delimiter = ',', default_value = "0.3/0.3,0.5/0.5,0.7/0.7,0.9/0.9,0.5/0.9,0.9/0.5")]
    pub both: Vec<String>,
    /// Number of track seeds.
    #[arg(long, default_value_t = 5)]
    pub seeds: u32,
    /// First track seed (the study uses first_seed, first_seed + 1, …; calibration
    /// uses other seeds).
    #[arg(long, default_value_t = 1)]
    pub first_seed: i32,
    /// Record length, s.
    #[arg(long, default_value_t = 24.0)]
    pub duration: f64,
    /// Failure onset, s (0: failed from the start). With an onset the table gives the
    /// time from onset to alarm.
    #[arg(long, default_value_t = 0.0)]
    pub onset: f64,
    /// Sample rate, Hz.
    #[arg(long, default_value_t = 2048.0)]
    pub fs: f64,
    /// No sensor noise and no out-of-roundness lines.
    #[arg(long)]
    pub clean: bool,
    /// Filter off (the detector's `filter` parameter).
    #[arg(long)]
    pub no_filter: bool,
    #[command(flatten)]
    pub vehicle: crate::scenario::SetupArgs,
    /// The detector's reference file (default: the shipped one; "none": no verdict).
    #[arg(long)]
    pub reference: Option<String>,
    /// Use the reference even if it was made for other detector parameters (to show
    /// what an unfitting reference does; the FMU refuses such a file).
    #[arg(long)]
    pub any_reference: bool,
    /// Commissioning: the detector learns the healthy baseline for this long (s) before
    /// the failure (needs --onset after it and a duration after that).
    #[arg(long)]
    pub learn: Option<f64>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Also print per-window feature statistics (mean ± sd) per speed and condition.
    #[arg(long)]
    pub features: bool,
    /// Write the compact table (markdown) to this file too.
    #[arg(long)]
    pub table: Option<PathBuf>,
    /// Write the study's scenario table (CSV) here: `bogie sweep --in-process
    /// --scenarios FILE` runs the same runs.
    #[arg(long)]
    pub scenarios_out: Option<PathBuf>,
    /// Write the summary of every run to DIR/summary.parquet (the columns of `bogie
    /// sweep --in-process`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The shipped reference of the detector for `filter` (the file `bogie pack` puts in
/// CccDetector.fmu's resources/).
pub fn shipped_reference_path(filter: bool) -> PathBuf {
    let name = if filter { detector_core::reference::SHIPPED } else { detector_core::reference::SHIPPED_FILTER_OFF };
    crate::pack::workspace_root().join("fmu-detector/resources").join(name)
}

/// Reads a reference file (checked, and made for `cfg`), or `None` for "none".
pub fn load_reference(spec: Option<&str>, cfg: &Config) -> Result<Option<Arc<Reference>>> {
    load_reference_checked(spec, cfg, true)
}

/// [`load_reference`], with the check that it was made for `cfg` optional.
pub fn load_reference_checked(spec: Option<&str>, cfg: &Config, fits: bool) -> Result<Option<Arc<Reference>>> {
    let path = match spec {
        Some(s) if s.eq_ignore_ascii_case("none") => return Ok(None),
        Some(s) => PathBuf::from(s),
        None => shipped_reference_path(cfg.filter),
    };
    let r = read_reference(&path)?;
    if let (Err(m), true) = (r.check_fits(cfg), fits) {
        bail!(
            "{} was made for {}; calibrate one for this detector (bogie calibrate) or use its parameters",
            path.display(),
            m.0.join(", ")
        );
    }
    Ok(Some(Arc::new(r)))
}

pub fn read_reference(path: &Path) -> Result<Reference> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read the reference {}", path.display()))?;
    Reference::parse(&text, &path.display().to_string()).map_err(|e| anyhow!(e))
}

/// Runs the detector over a record at constant speed `v`; returns the output after
/// every valid window.
pub fn detect(
    cfg: Config,
    fs: f64,
    reference: Option<Arc<Reference>>,
    a1: &[f64],
    a2: &[f64],
    v: f64,
) -> Result<Vec<Output>> {
    let mut d = Detector::new(cfg, fs, reference).map_err(|e| anyhow!("{e}"))?;
    let mut out = Vec::new();
    for (&x, &y) in a1.iter().zip(a2) {
        if d.push(x, y, v) && d.out.valid {
            out.push(d.out);
        }
    }
    Ok(out)
}

/// Runs `f` over `jobs` on `threads` threads with a progress bar; results in order.
pub fn parallel<T: Send + Sync, R: Send>(
    jobs: Vec<T>,
    threads: usize,
    what: &str,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    let results: Mutex<Vec<Option<R>>> = Mutex::new((0..jobs.len()).map(|_| None).collect());
    crate::sweep::pool(&jobs, threads, what, false, || (), |_, j| f(j), |i, r| results.lock().unwrap()[i] = Some(r));
    results.into_inner().unwrap().into_iter().map(|r| r.unwrap()).collect()
}

pub fn threads(jobs: Option<usize>) -> usize {
    jobs.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1))
}

/// A damper condition: failure degrees of axle 1 and axle 2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Condition {
    pub d1: f64,
    pub d2: f64,
}

impl Condition {
    /// The suspect_axle a correct verdict gives: 0 healthy, 1, 2, 3 both.
    pub fn axle(&self) -> i32 {
        match (self.d1 > 0.0, self.d2 > 0.0) {
            (false, false) => 0,
            (true, false) => 1,
            (false, true) => 2,
            (true, true) => 3,
        }
    }

    /// The smaller non-zero degree (what "a failure of 50 % or more" refers to).
    pub fn degree(&self) -> f64 {
        match self.axle() {
            1 => self.d1,
            2 => self.d2,
            3 => self.d1.min(self.d2),
            _ => 0.0,
        }
    }

    pub fn label(&self) -> String {
        let p = |d: f64| format!("{:.0}", d * 100.0);
        match self.axle() {
            0 => "healthy".into(),
            1 => format!("a1 {}%", p(self.d1)),
            2 => format!("a2 {}%", p(self.d2)),
            _ => format!("both {}/{}%", p(self.d1), p(self.d2)),
        }
    }
}

/// The conditions of a study: healthy, each degree on each axle, the pairs.
pub fn conditions(failures: &[f64], both: &[String]) -> Result<Vec<Condition>> {
    let mut c = vec![Condition { d1: 0.0, d2: 0.0 }];
    for &d in failures {
        if !(d > 0.0 && d <= 1.0) {
            bail!("--failures {d}: degrees are in (0, 1]");
        }
        c.push(Condition { d1: d, d2: 0.0 });
        c.push(Condition { d1: 0.0, d2: d });
    }
    for p in both {
        let (a, b) = p.split_once('/').ok_or_else(|| anyhow!("--both {p}: expected D1/D2, e.g. 0.5/0.9"))?;
        let (d1, d2): (f64, f64) = (
            a.trim().parse().map_err(|_| anyhow!("--both {p}: D1 is not a number"))?,
            b.trim().parse().map_err(|_| anyhow!("--both {p}: D2 is not a number"))?,
        );
        if !(d1 > 0.0 && d1 <= 1.0 && d2 > 0.0 && d2 <= 1.0) {
            bail!("--both {p}: degrees are in (0, 1]");
        }
        c.push(Condition { d1, d2 });
    }
    Ok(c)
}

/// What one study run gave.
#[derive(Clone, Debug, Default)]
pub struct Outcome {
    /// Fault at the end of the run, and the suspect axle then.
    pub fault: bool,
    pub axle: i32,
    pub bare: bool,
    /// A fault at any window after learning (for healthy runs: a false alarm).
    pub any_fault: bool,
    pub any_bare: bool,
    /// First window end (s) with the fault and the right axle, at or after the onset.
    pub alarm: Option<f64>,
    pub windows: Vec<Output>,
}

/// Runs one record and the detector over it.
pub fn run_one(
    setup: &Setup,
    cfg: Config,
    reference: Option<Arc<Reference>>,
    spec: &RunSpec,
    want: i32,
) -> Result<Outcome> {
    let (a1, a2) = simulate(setup, spec)?;
    let outs = detect(cfg, spec.fs, reference, &a1, &a2, spec.speed_kmh / 3.6)?;
    let monitored: Vec<&Output> = outs.iter().filter(|o| !o.learning).collect();
    let last = monitored.last();
    Ok(Outcome {
        fault: last.is_some_and(|o| o.verdict.fault),
        axle: last.map_or(0, |o| o.verdict.suspect_axle),
        bare: last.is_some_and(|o| o.verdict.fault_bare),
        any_fault: monitored.iter().any(|o| o.verdict.fault),
        any_bare: monitored.iter().any(|o| o.verdict.fault_bare),
        alarm: monitored
            .iter()
            .find(|o| o.verdict.fault && o.verdict.suspect_axle == want && o.window_end >= spec.onset)
            .map(|o| o.window_end),
        windows: outs,
    })
}

/// The study's result grid: outcomes by (speed, condition).
pub struct Results {
    pub speeds: Vec<f64>,
    pub conditions: Vec<Condition>,
    pub seeds: usize,
    /// [speed][condition][seed]
    pub runs: Vec<Vec<Vec<Outcome>>>,
}

impl Results {
    /// Cell text of the compact table: healthy "false alarms/n" (ours/bare), failures
    /// "right axle/n" (ours) and "detected/n" (bare).
    pub fn cell(&self, s: usize, c: usize) -> String {
        let rs = &self.runs[s][c];
        let n = rs.len();
        let want = self.conditions[c].axle();
        if want == 0 {
            let fa = rs.iter().filter(|r| r.any_fault).count();
            let bfa = rs.iter().filter(|r| r.any_bare).count();
            format!("{fa}/{bfa}")
        } else {
            let right = rs.iter().filter(|r| r.fault && r.axle == want).count();
            let bare = rs.iter().filter(|r| r.bare).count();
            let _ = n;
            format!("{right}/{bare}")
        }
    }

    /// Rows that miss the target: a false alarm, or a failure of 50 % or more not
    /// detected with the right axle.
    pub fn misses(&self) -> Vec<String> {
        let mut m = Vec::new();
        for (s, &kmh) in self.speeds.iter().enumerate() {
            for (c, cond) in self.conditions.iter().enumerate() {
                let rs = &self.runs[s][c];
                let want = cond.axle();
                let bad = if want == 0 {
                    rs.iter().filter(|r| r.any_fault).count()
                } else if cond.degree() >= 0.5 - 1e-9 {
                    rs.iter().filter(|r| !(r.fault && r.axle == want)).count()
                } else {
                    0
                };
                if bad > 0 {
                    m.push(format!("{kmh} km/h {}: {bad}/{}", cond.label(), rs.len()));
                }
            }
        }
        m
    }

    pub fn markdown(&self) -> String {
        let mut t = String::from("| km/h |");
        for c in &self.conditions {
            t += &format!(" {} |", c.label());
        }
        t += "\n|---|";
        t += &"---|".repeat(self.conditions.len());
        t += "\n";
        for (s, kmh) in self.speeds.iter().enumerate() {
            t += &format!("| {kmh} |");
            for c in 0..self.conditions.len() {
                t += &format!(" {} |", self.cell(s, c));
            }
            t += "\n";
        }
        t
    }
}

/// A row of the study grid: speed index, condition index, the table's cells.
pub type GridRow = (usize, usize, Vec<String>);

/// The study grid as a scenario table: speeds × conditions × seeds, in that order.
/// Returns the header and the rows with their (speed, condition) cells.
pub fn grid_table(args: &StudyArgs, conditions: &[Condition]) -> (Vec<String>, Vec<GridRow>) {
    let at = if args.onset > 0.0 { format!("@{}", args.onset) } else { String::new() };
    let header = [
        "run",
        "speed",
        "duration",
        "step",
        "nuisance",
        &format!("bogie.damper1_failure{at}"),
        &format!("bogie.damper2_failure{at}"),
        "bogie.track.seed",
    ];
    let mut rows = Vec::new();
    for (s, &kmh) in args.speeds.iter().enumerate() {
        for (c, cond) in conditions.iter().enumerate() {
            for k in 0..args.seeds as i32 {
                let seed = args.first_seed + k;
                let id = format!("{kmh}kmh-d{}-{}-s{seed}", cond.d1, cond.d2);
                let cells = vec![
                    id,
                    format!("{kmh}"),
                    format!("{}", args.duration),
                    format!("{}", 1.0 / args.fs),
                    format!("{}", (!args.clean) as u8),
                    format!("{}", cond.d1),
                    format!("{}", cond.d2),
                    format!("{seed}"),
                ];
                rows.push((s, c, cells));
            }
        }
    }
    (header.iter().map(|h| h.to_string()).collect(), rows)
}

/// Runs the study grid; `learn` sets the detector's learn_time. The grid is a
/// scenario table run by the sweep's in-process runner ([`crate::sweep::StudyRunner`]):
/// `bogie sweep --in-process` on the table of `--scenarios-out` gives the same runs.
pub fn run_grid(
    args: &StudyArgs,
    setup: &Setup,
    reference: Option<Arc<Reference>>,
    check_reference: bool,
) -> Result<(Results, Vec<crate::sweep::Summary>)> {
    use crate::sweep::{read_table_text, StudyRunner};
    let conditions = conditions(&args.failures, &args.both)?;
    let (header, cells) = grid_table(args, &conditions);
    let mut csv = header.join(",") + "\n";
    for (_, _, c) in &cells {
        csv += &(c.join(",") + "\n");
    }
    if let Some(p) = &args.scenarios_out {
        std::fs::write(p, &csv).with_context(|| format!("writing {}", p.display()))?;
    }
    let (rows, _) = read_table_text(&csv, "the study grid")?;
    let mut runner = StudyRunner::new(setup.clone(), reference);
    runner.check_reference = check_reference;
    let jobs: Vec<_> = rows.iter().zip(&cells).map(|(r, (s, c, _))| (*s, *c, r)).collect();
    let results = parallel(jobs.clone(), threads(args.jobs), "runs", |&(_, _, row)| {
        let t0 = std::time::Instant::now();
        let r = runner.job(row).and_then(|j| runner.outcome(&j));
        (r, t0.elapsed().as_secs_f64())
    });
    let mut runs: Vec<Vec<Vec<Outcome>>> =
        (0..args.speeds.len()).map(|_| (0..conditions.len()).map(|_| Vec::new()).collect()).collect();
    let mut summary = Vec::new();
    for ((s, c, row), (r, wall_s)) in jobs.iter().zip(results) {
        let o = r?;
        summary.push(crate::sweep::Summary {
            id: row.id.clone(),
            key: row.key.clone(),
            ok: true,
            error: None,
            wall_s,
            values: crate::sweep::study_values(&o),
        });
        runs[*s][*c].push(o);
    }
    Ok((Results { speeds: args.speeds.clone(), conditions, seeds: args.seeds as usize, runs }, summary))
}

pub fn run(args: &StudyArgs) -> Result<()> {
    if args.seeds == 0 || args.speeds.is_empty() {
        bail!("need at least one speed and one seed");
    }
    let mut setup = args.vehicle.setup()?;
    if args.no_filter {
        setup.set("detector.filter=false")?;
    }
    if let Some(l) = args.learn {
        setup.set(&format!("detector.learn_time={l}"))?;
        if args.onset < l {
            bail!("--learn {l}: the failure onset (--onset, now {}) must come after the learning", args.onset);
        }
    }
    let cfg = setup.detector_config()?;
    let check_reference = !args.any_reference && args.learn.is_none();
    let reference = if args.learn.is_some() {
        // The base only lends its signatures (if it covers the learned speeds).
        match args.reference.as_deref() {
            None => None,
            Some(s) => load_reference_checked(Some(s), &cfg, !args.any_reference)?,
        }
    } else {
        load_reference_checked(args.reference.as_deref(), &cfg, !args.any_reference)?
    };
    let t0 = std::time::Instant::now();
    let (res, summary) = run_grid(args, &setup, reference.clone(), check_reference)?;
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let cols: Vec<String> = crate::sweep::STUDY_COLUMNS.iter().map(|c| c.to_string()).collect();
        crate::sweep::write_summary(&dir.join("summary.parquet"), &cols, &summary.iter().collect::<Vec<_>>())?;
    }
    let n_runs = res.speeds.len() * res.conditions.len() * res.seeds;
    println!(
        "bogie study: {n_runs} runs of {} s at {} Hz ({}), seeds {}..={}, {}",
        args.duration,
        args.fs,
        if args.clean { "clean signals" } else { "with sensor noise and out-of-roundness lines" },
        args.first_seed,
        args.first_seed + args.seeds as i32 - 1,
        setup.describe()
    );
    println!(
        "detector: window {} s, update {} s, filter {} (notch D = {} m), wheelbase {} m, λ {}–{} m, threshold {}, alarm_windows {}, bare limit {}; reference: {}{}; {:.1} s",
        cfg.window,
        cfg.update_interval,
        cfg.filter,
        cfg.wheel_diameter,
        cfg.wheelbase,
        cfg.lambda_min,
        cfg.lambda_max,
        cfg.threshold,
        cfg.alarm_windows,
        cfg.bare_limit,
        match (&args.reference, &reference) {
            (Some(s), _) => s.clone(),
            (None, Some(_)) => "shipped".into(),
            (None, None) => "none".into(),
        },
        args.learn.map(|l| format!(", learning {l} s first")).unwrap_or_default(),
        t0.elapsed().as_secs_f64()
    );
    println!("detected = fault at the end of the run with the right suspect_axle (3 = both); false alarm = fault at any window of a healthy run (after learning)");
    println!();
    println!("| speed km/h | condition | ours: right axle | ours: other verdict | ours: false alarms | bare: detected | bare: false alarms | mean CCC | mean score1 / score2 / both | onset → alarm (median, s) |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (s, &kmh) in res.speeds.iter().enumerate() {
        for (c, cond) in res.conditions.iter().enumerate() {
            let rs = &res.runs[s][c];
            let n = rs.len();
            let want = cond.axle();
            let all: Vec<&Output> = rs.iter().flat_map(|r| r.windows.iter()).filter(|o| !o.learning).collect();
            let mean = |f: &dyn Fn(&Output) -> f64| all.iter().map(|o| f(o)).sum::<f64>() / all.len().max(1) as f64;
            let right = rs.iter().filter(|r| r.fault && r.axle == want).count();
            let other: Vec<String> =
                rs.iter().filter(|r| r.fault && r.axle != want).map(|r| r.axle.to_string()).collect();
            let (ours, ours_other, fa, bare, bfa) = if want == 0 {
                (
                    "–".into(),
                    "–".into(),
                    format!("{}/{n}", rs.iter().filter(|r| r.any_fault).count()),
                    "–".into(),
                    format!("{}/{n}", rs.iter().filter(|r| r.any_bare).count()),
                )
            } else {
                (
                    format!("{right}/{n}"),
                    if other.is_empty() { "–".into() } else { format!("axle {}", other.join(",")) },
                    "–".into(),
                    format!("{}/{n}", rs.iter().filter(|r| r.bare).count()),
                    "–".into(),
                )
            };
            let mut delays: Vec<f64> = rs.iter().filter_map(|r| r.alarm).map(|t| t - args.onset).collect();
            delays.sort_by(f64::total_cmp);
            let delay =
                if want == 0 || delays.is_empty() { "–".into() } else { format!("{:.1}", delays[delays.len() / 2]) };
            println!(
                "| {kmh} | {} | {ours} | {ours_other} | {fa} | {bare} | {bfa} | {:.3} | {:.1} / {:.1} / {:.1} | {delay} |",
                cond.label(),
                mean(&|o| o.eval.ccc),
                mean(&|o| o.verdict.score1()),
                mean(&|o| o.verdict.score2()),
                mean(&|o| o.verdict.score_both()),
            );
            if args.features {
                let fm: Vec<String> = (0..N_FEATURES)
                    .map(|i| {
                        let m = mean(&|o| o.features[i]);
                        let sd = (mean(&|o| (o.features[i] - m).powi(2))).sqrt();
                        format!("{} {m:.4}±{sd:.4}", FEATURE_NAMES[i])
                    })
                    .collect();
                println!("|   | features | {} | | | | | | | |", fm.join(" "));
            }
        }
    }
    println!();
    println!("Compact table: healthy: false alarms ours/bare; failures: right axle ours / detected by the bare method (out of {}).", res.seeds);
    println!();
    let md = res.markdown();
    print!("{md}");
    println!();
    early(&res, args);
    let misses = res.misses();
    if misses.is_empty() {
        println!(
            "target met: no false alarm on healthy runs; every failure >= 50 % detected with the right axle (3 = both)"
        );
    } else {
        println!("target NOT met in {} cells: {}", misses.len(), misses.join("; "));
    }
    if let Some(p) = &args.table {
        std::fs::write(p, &md).with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
}

/// Early detection: the share of 30 % failures (single) found with the right axle,
/// and with an onset the median time from onset to alarm by speed.
fn early(res: &Results, args: &StudyArgs) {
    let mut hit = 0;
    let mut n = 0;
    for s in 0..res.speeds.len() {
        for (c, cond) in res.conditions.iter().enumerate() {
            if (cond.axle() == 1 || cond.axle() == 2) && (cond.degree() - 0.3).abs() < 1e-9 {
                for r in &res.runs[s][c] {
                    n += 1;
                    hit += (r.fault && r.axle == cond.axle()) as usize;
                }
            }
        }
    }
    if n > 0 {
        println!(
            "early detection: 30 % single failures found with the right axle in {hit}/{n} runs ({:.0} %)",
            100.0 * hit as f64 / n as f64
        );
    }
    if args.onset > 0.0 {
        let mut line = String::from("onset → alarm, median over failures >= 50 % (s):");
        for (s, kmh) in res.speeds.iter().enumerate() {
            let mut d: Vec<f64> = res
                .conditions
                .iter()
                .enumerate()
                .filter(|(_, c)| c.axle() != 0 && c.degree() >= 0.5 - 1e-9)
                .flat_map(|(c, _)| res.runs[s][c].iter().filter_map(|r| r.alarm))
                .map(|t| t - args.onset)
                .collect();
            d.sort_by(f64::total_cmp);
            line += &if d.is_empty() { format!(" {kmh}: –") } else { format!(" {kmh}: {:.1}", d[d.len() / 2]) };
        }
        println!("{line}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small study: one speed, one seed, the default detector with the shipped
    /// reference, with nuisance: no false alarm, both failures found with the right
    /// axle, and the bare method blind to the axle-1 failure at this speed.
    #[test]
    fn default_detector_on_the_model_at_137_kmh() {
        let setup = Setup::default();
        let cfg = setup.detector_config().unwrap();
        let reference = load_reference(None, &cfg).unwrap();
        let run = |d1: f64, d2: f64| {
            let spec =
                RunSpec { speed_kmh: 137.0, d1, d2, onset: 0.0, seed: 3, duration: 20.0, fs: 2048.0, nuisance: true };
            let (a1, a2) = simulate(&setup, &spec).unwrap();
            detect(cfg, 2048.0, reference.clone(), &a1, &a2, 137.0 / 3.6).unwrap()
        };
        let healthy = run(0.0, 0.0);
        assert!(healthy.len() > 10);
        assert!(healthy.iter().all(|o| !o.verdict.fault), "false alarm");
        for (axle, (d1, d2)) in [(1, (0.5, 0.0)), (2, (0.0, 0.5)), (3, (0.7, 0.7))] {
            let o = *run(d1, d2).last().unwrap();
            assert!(o.verdict.fault && o.verdict.suspect_axle == axle, "axle {axle}: {:?}", o.verdict);
            if axle == 1 {
                assert!(!o.verdict.fault_bare, "the bare method was expected to miss it");
            }
        }
    }

    #[test]
    fn conditions_and_their_expected_axles() {
        let c = conditions(&[0.5], &["0.5/0.9".into()]).unwrap();
        assert_eq!(c.iter().map(|c| c.axle()).collect::<Vec<_>>(), vec![0, 1, 2, 3]);
        assert_eq!(c[3].degree(), 0.5);
        assert!(conditions(&[1.5], &[]).is_err());
        assert!(conditions(&[], &["0.5".into()]).is_err());
    }
}
