//! `bogie study`: the detection study, in process (BogieTrack model + detector
//! library; [`monitoring::study`]), and its tables.
//!
//! For every speed × damper condition × track seed it runs the bogie model of the
//! setup (`--set bogie.NAME=VALUE`, `--ssv FILE`; default the Minden–Deutz bogie),
//! adds sensor noise and wheel out-of-roundness lines, runs the detector (its
//! parameters from `--set detector.NAME=VALUE`, its reference from `--reference`, or
//! learning first with `--learn`), and reports per speed and condition: detection,
//! the named axle (1, 2, 3 = both), false alarms, for our verdict and for the bare
//! method (CCC at τ below a fixed limit), and, with a failure onset (`--onset`), the
//! time from the onset to the alarm.
//!
//! In service (`--accel`, `--speed-error`, `--gain`, `--joints`, `--noise`,
//! `--sensor-fault`: each list an axis, every combination a record of the grid) it
//! prints the tables for each record and a summary over them: damper alarms on healthy
//! runs, failures of 50 % or more named right, single failures named "both", sensor
//! faults named right within 3 s, sensors named faulty without a fault.

use anyhow::{bail, Context, Result};
use detector_core::verdict::{FEATURE_NAMES, N_FEATURES};
use detector_core::Output;
use monitoring::reference::load_checked;
use monitoring::run_spec::RunSpec;
use monitoring::study::{self as grid, Plan, Results};
use std::path::PathBuf;
use sweep_engine::pool::threads;

#[derive(clap::Args, Clone, Debug)]
pub struct StudyArgs {
    /// A quick study of a reduced grid, in seconds: speeds 100,140 km/h, failures
    /// 0.5,0.9, both 0.7/0.7, 2 seeds (24 runs instead of 675).
    #[arg(long, conflicts_with_all = ["speeds", "failures", "both", "seeds", "healthy_only"])]
    pub quick: bool,
    /// Speeds in km/h (comma separated).
    #[arg(long, value_delimiter = ',', default_value = grid::SPEEDS)]
    pub speeds: Vec<f64>,
    /// Failure degrees (comma separated); each on axle 1 and on axle 2, plus healthy runs.
    #[arg(long, value_delimiter = ',', default_value = grid::FAILURES)]
    pub failures: Vec<f64>,
    /// Both dampers failing: pairs D1/D2 (comma separated).
    #[arg(long, value_delimiter = ',', default_value = grid::BOTH)]
    pub both: Vec<String>,
    /// Healthy runs only (no failure conditions): false alarms, sensor faults.
    #[arg(long, conflicts_with_all = ["failures", "both"])]
    pub healthy_only: bool,
    /// Number of track seeds.
    #[arg(long, default_value_t = grid::SEEDS)]
    pub seeds: u32,
    /// First track seed (the study uses first_seed, first_seed + 1, …; calibration
    /// uses other seeds).
    #[arg(long, default_value_t = grid::FIRST_SEED)]
    pub first_seed: i32,
    /// Record length, s.
    #[arg(long, default_value_t = monitoring::run_spec::STUDY_DURATION)]
    pub duration: f64,
    /// Failure onset, s (0: failed from the start). With an onset the table gives the
    /// time from onset to alarm.
    #[arg(long, default_value_t = 0.0)]
    pub onset: f64,
    /// Wearing dampers: the failure degrees grow linearly from 0 at the onset to their
    /// value this many seconds later (0: a step). The severity table then compares the
    /// final degrees with the degrees at the end of the record.
    #[arg(long, default_value_t = 0.0)]
    pub ramp: f64,
    /// Sample rate, Hz.
    #[arg(long, default_value_t = monitoring::SAMPLE_RATE)]
    pub fs: f64,
    /// No sensor noise and no out-of-roundness lines.
    #[arg(long)]
    pub clean: bool,
    /// Filter off (the detector's `filter` parameter).
    #[arg(long)]
    pub no_filter: bool,
    #[command(flatten)]
    pub vehicle: crate::setup_args::SetupArgs,
    #[command(flatten)]
    pub nuisance: crate::nuisance_args::NuisanceArgs,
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
    /// Write the compact table (markdown) to this file too (in service: one per record,
    /// each under its nuisances).
    #[arg(long)]
    pub table: Option<PathBuf>,
    /// In service: write the summary table (markdown, one line per record) here.
    #[arg(long)]
    pub summary: Option<PathBuf>,
    /// Write the study's scenario table (CSV) here: `bogie sweep --in-process
    /// --scenarios FILE` runs the same runs.
    #[arg(long)]
    pub scenarios_out: Option<PathBuf>,
    /// Write the summary of every run to DIR/summary.parquet (the columns of `bogie
    /// sweep --in-process`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The study grid of the arguments (`--quick`: [`Plan::quick_grid`]'s speeds,
/// conditions and seeds; in service: a record per combination of the nuisance axes).
pub fn plan(args: &StudyArgs) -> Result<Plan> {
    let base = RunSpec {
        duration: args.duration,
        onset: args.onset,
        ramp: args.ramp,
        fs: args.fs,
        nuisance: !args.clean,
        ..RunSpec::default()
    };
    let records = args.nuisance.records(&base)?;
    if args.quick {
        return Ok(Plan { first_seed: args.first_seed, records, ..Plan::quick_grid() });
    }
    let (failures, both) = if args.healthy_only { (&[][..], &[][..]) } else { (&args.failures[..], &args.both[..]) };
    Plan::new(&args.speeds, failures, both, args.seeds, args.first_seed, records)
}

pub fn run(args: &StudyArgs) -> Result<()> {
    if args.seeds == 0 || args.speeds.is_empty() {
        bail!("need at least one speed and one seed");
    }
    let plan = plan(args)?;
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
            Some(s) => load_checked(Some(s), &cfg, !args.any_reference)?,
        }
    } else {
        load_checked(args.reference.as_deref(), &cfg, !args.any_reference)?
    };
    let t0 = std::time::Instant::now();
    if let Some(p) = &args.scenarios_out {
        std::fs::write(p, grid::grid_csv(&plan)).with_context(|| format!("writing {}", p.display()))?;
    }
    let (all, summary) = grid::run_grid(&plan, &setup, reference.clone(), check_reference, threads(args.jobs))?;
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let cols: Vec<String> = monitoring::study_runner::STUDY_COLUMNS.iter().map(|c| c.to_string()).collect();
        let path = dir.join("summary.parquet");
        sweep_engine::parquet::write_summary(&path, &cols, &summary.iter().collect::<Vec<_>>())?;
    }
    println!(
        "bogie study: {} runs of {} s at {} Hz ({}), seeds {}..={}, {}",
        plan.runs(),
        args.duration,
        args.fs,
        if args.clean { "clean signals" } else { "with sensor noise and out-of-roundness lines" },
        plan.first_seed,
        plan.first_seed + plan.seeds as i32 - 1,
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
    let in_service = plan.in_service() || args.summary.is_some();
    if in_service {
        let labels: Vec<String> = plan.records.iter().map(RunSpec::nuisance_label).collect();
        println!("in service: {} records of the grid: {}", labels.len(), labels.join("; "));
    }
    println!("detected = fault at the end of the run with the right suspect_axle (3 = both); false alarm = fault at any window of a healthy run (after learning)");
    let mut tables = String::new();
    for res in &all {
        let label = res.record.nuisance_label();
        if in_service {
            println!();
            println!("## nuisance: {label}");
            tables += &format!("### nuisance: {label}\n\n");
        }
        let md = print_results(res, args);
        tables += &md;
        if in_service {
            tables += "\n";
        }
    }
    if in_service {
        let rows: Vec<(String, grid::Service)> = all.iter().map(|r| (r.record.nuisance_label(), r.service())).collect();
        let md = grid::Service::markdown(&rows);
        println!();
        println!("## in service: per record (sensor fault named right: the first evaluation naming a sensor, at or after the fault's start, names its channel(s) within {} s)", grid::NAMED_WITHIN);
        println!();
        print!("{md}");
        if let Some(p) = &args.summary {
            std::fs::write(p, &md).with_context(|| format!("writing {}", p.display()))?;
        }
    }
    if let Some(p) = &args.table {
        std::fs::write(p, &tables).with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
}

/// Prints the tables of one record's results and the target line; returns the compact
/// table (markdown).
fn print_results(res: &Results, args: &StudyArgs) -> String {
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
    println!("Severity: the final degree1, degree2 against the truth (each run two estimates, one per axle):");
    println!();
    print!("{}", grid::severity_markdown(&res.severity(0.3)));
    println!();
    early(res, args);
    let misses = res.misses();
    if misses.is_empty() {
        println!(
            "target met: no false alarm on healthy runs; every failure >= 50 % detected with the right axle (3 = both)"
        );
    } else {
        println!("target NOT met in {} cells: {}", misses.len(), misses.join("; "));
    }
    md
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
