//! The detection study, in process (BogieTrack model + detector library).
//!
//! For every speed × damper condition × track seed of a [`Plan`] it runs the bogie
//! model of the setup, adds sensor noise and wheel out-of-roundness lines, runs the
//! detector, and gathers per speed and condition: detection, the named axle (1, 2,
//! 3 = both), false alarms, for our verdict and for the bare method (CCC at τ below a
//! fixed limit), and, with a failure onset, the time from the onset to the alarm.
//! The grid is a scenario table run by the in-process runner
//! ([`crate::study_runner::StudyRunner`]): `bogie sweep --in-process` on that table
//! gives the same runs.

use crate::conditions::{conditions, Condition};
use crate::nuisance::expected_sensor_fault;
use crate::outcome::Outcome;
use crate::run_spec::{RunSpec, NUISANCE_COLUMNS, SETTINGS};
use crate::setup::Setup;
use crate::study_runner::{study_values, StudyRunner};
use anyhow::{bail, Result};
use detector_core::reference::Reference;
use std::sync::Arc;
use sweep_engine::pool::parallel;
use sweep_engine::table::read_table_text;
use sweep_engine::Summary;

/// The default grid (`bogie study` without options): speeds in km/h, failure degrees
/// (each on axle 1 and on axle 2), both dampers failing (D1/D2), track seeds.
pub const SPEEDS: &str = "80,90,100,110,120,130,140,150,160";
pub const FAILURES: &str = "0.3,0.5,0.7,0.9";
pub const BOTH: &str = "0.3/0.3,0.5/0.5,0.7/0.7,0.9/0.9,0.5/0.9,0.9/0.5";
pub const SEEDS: u32 = 5;
/// The first track seed of a study (calibration uses other seeds).
pub const FIRST_SEED: i32 = 1;

/// The quick grid (`bogie study --quick`): 2 speeds × 6 conditions × 2 seeds, 24 runs.
pub const QUICK_SPEEDS: &str = "100,140";
pub const QUICK_FAILURES: &str = "0.5,0.9";
pub const QUICK_BOTH: &str = "0.7/0.7";
pub const QUICK_SEEDS: u32 = 2;

/// A comma-separated list of numbers (the grids' constants).
fn numbers(s: &str) -> Vec<f64> {
    s.split(',').map(|x| x.trim().parse().expect("a grid constant is a number")).collect()
}

fn pairs(s: &str) -> Vec<String> {
    s.split(',').map(str::to_string).collect()
}

/// A study grid: speeds × damper conditions × track seeds, each run as each of the
/// `records` (their duration, onset, rate and nuisances) at that speed, condition and
/// seed. A study without nuisance axes has one record.
#[derive(Clone, Debug)]
pub struct Plan {
    pub speeds: Vec<f64>,
    pub conditions: Vec<Condition>,
    pub seeds: u32,
    pub first_seed: i32,
    pub records: Vec<RunSpec>,
}

impl Plan {
    /// The grid of `speeds`, the conditions of `failures` and `both` (see
    /// [`conditions`]), `seeds` seeds from `first_seed`, as each of `records`.
    pub fn new(
        speeds: &[f64],
        failures: &[f64],
        both: &[String],
        seeds: u32,
        first_seed: i32,
        records: Vec<RunSpec>,
    ) -> Result<Plan> {
        if records.is_empty() {
            bail!("a study grid needs a record");
        }
        Ok(Plan { speeds: speeds.to_vec(), conditions: conditions(failures, both)?, seeds, first_seed, records })
    }

    /// The default study ([`SPEEDS`], [`FAILURES`], [`BOTH`], [`SEEDS`]).
    pub fn default_grid() -> Plan {
        Plan::new(&numbers(SPEEDS), &numbers(FAILURES), &pairs(BOTH), SEEDS, FIRST_SEED, vec![RunSpec::default()])
            .expect("the default grid is valid")
    }

    /// The quick study ([`QUICK_SPEEDS`], [`QUICK_FAILURES`], [`QUICK_BOTH`],
    /// [`QUICK_SEEDS`]).
    pub fn quick_grid() -> Plan {
        Plan::new(
            &numbers(QUICK_SPEEDS),
            &numbers(QUICK_FAILURES),
            &pairs(QUICK_BOTH),
            QUICK_SEEDS,
            FIRST_SEED,
            vec![RunSpec::default()],
        )
        .expect("the quick grid is valid")
    }

    /// The run of the grid as record `r`.
    pub fn spec(&self, r: usize, kmh: f64, c: &Condition, seed: i32) -> RunSpec {
        RunSpec { speed_kmh: kmh, d1: c.d1, d2: c.d2, seed, ..self.records[r].clone() }
    }

    /// The number of runs.
    pub fn runs(&self) -> usize {
        self.records.len() * self.speeds.len() * self.conditions.len() * self.seeds as usize
    }

    /// Whether any record has an in-service nuisance ([`RunSpec::in_service`]).
    pub fn in_service(&self) -> bool {
        self.records.iter().any(RunSpec::in_service)
    }
}

/// The study's result grid of one record: outcomes by (speed, condition).
pub struct Results {
    /// The record (its nuisances) the runs were made as.
    pub record: RunSpec,
    pub speeds: Vec<f64>,
    pub conditions: Vec<Condition>,
    pub seeds: usize,
    /// [speed][condition][seed]
    pub runs: Vec<Vec<Vec<Outcome>>>,
}

/// A sensor fault counts as named right when `sensor_fault` names its channel(s) at
/// the first evaluation that names any, within this many seconds of its start.
pub const NAMED_WITHIN: f64 = 3.0;

/// What a study says of the detector in service, for one record: damper alarms on
/// healthy runs, failures of 50 % or more named right, single failures named "both",
/// sensor faults named right in time, sensors named faulty without a fault.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Service {
    pub healthy: usize,
    pub false_alarms: usize,
    pub failures: usize,
    pub right: usize,
    pub single: usize,
    pub single_both: usize,
    /// Runs with a sensor fault, and those where it was named right in time.
    pub faulted: usize,
    pub named: usize,
    /// Runs where a sensor was named faulty before any fault started (or without one).
    pub sensor_false: usize,
    pub runs: usize,
}

impl Service {
    /// The markdown table of `rows` (label, summary): one line per record.
    pub fn markdown(rows: &[(String, Service)]) -> String {
        let rate = |k: usize, n: usize| {
            if n == 0 {
                "–".to_string()
            } else {
                format!("{k}/{n} ({:.1} %)", 100.0 * k as f64 / n as f64)
            }
        };
        let mut t = String::from(
            "| nuisance | healthy: damper alarms | failures ≥ 50 %: right axle | single failures: named both | sensor fault: right channel ≤ 3 s | sensor named without a fault |\n|---|---|---|---|---|---|\n",
        );
        for (label, s) in rows {
            t += &format!(
                "| {label} | {} | {} | {} | {} | {}/{} |\n",
                if s.healthy == 0 { "–".into() } else { format!("{}/{}", s.false_alarms, s.healthy) },
                rate(s.right, s.failures),
                if s.single == 0 { "–".into() } else { format!("{}/{}", s.single_both, s.single) },
                rate(s.named, s.faulted),
                s.sensor_false,
                s.runs
            );
        }
        t
    }
}

impl Results {
    /// The in-service summary of the runs.
    pub fn service(&self) -> Service {
        let (expected, start) = expected_sensor_fault(&self.record.faults);
        let mut s = Service::default();
        for (c, cond) in self.conditions.iter().enumerate() {
            let want = cond.axle();
            for r in self.runs.iter().flat_map(|by_cond| &by_cond[c]) {
                s.runs += 1;
                s.sensor_false += r.sensor_false as usize;
                if want == 0 {
                    s.healthy += 1;
                    s.false_alarms += r.any_fault as usize;
                } else if cond.degree() >= 0.5 - 1e-9 {
                    s.failures += 1;
                    s.right += (r.fault && r.axle == want) as usize;
                }
                if want == 1 || want == 2 {
                    s.single += 1;
                    s.single_both += (r.fault && r.axle == 3) as usize;
                }
                if expected != 0 {
                    s.faulted += 1;
                    s.named +=
                        r.sensor_first.is_some_and(|(t, code)| code == expected && t - start <= NAMED_WITHIN) as usize;
                }
            }
        }
        s
    }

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

/// How well the final severity estimates of a group of runs fit the truth: each run
/// gives two estimates (axle 1 and axle 2), pooled.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SeverityFit {
    /// Estimates (runs × 2) and those not defined (−1).
    pub n: usize,
    pub undefined: usize,
    /// Mean and 95th percentile of |d̂ − d|, and the largest.
    pub mae: f64,
    pub p95: f64,
    pub max: f64,
    /// Estimates within one σ (degree*_sd) of the truth.
    pub within_sd: usize,
}

impl SeverityFit {
    /// The fit of the estimates `(estimate, σ, truth)`.
    pub fn of(est: &[(f64, f64, f64)]) -> SeverityFit {
        let mut err: Vec<f64> = vec![];
        let mut f = SeverityFit { n: est.len(), ..Default::default() };
        for &(d, sd, truth) in est {
            if d < 0.0 {
                f.undefined += 1;
                continue;
            }
            err.push((d - truth).abs());
            f.within_sd += ((d - truth).abs() <= sd) as usize;
        }
        err.sort_by(f64::total_cmp);
        if !err.is_empty() {
            f.mae = err.iter().sum::<f64>() / err.len() as f64;
            f.p95 = err[((0.95 * err.len() as f64).ceil() as usize).clamp(1, err.len()) - 1];
            f.max = err[err.len() - 1];
        }
        f
    }
}

impl Results {
    /// The severity's fit on the healthy runs, the single failures of at least
    /// `min_degree` and the runs with both dampers failed.
    pub fn severity(&self, min_degree: f64) -> [(String, SeverityFit); 3] {
        let mut groups: [Vec<(f64, f64, f64)>; 3] = Default::default();
        for (c, cond) in self.conditions.iter().enumerate() {
            let g = match cond.axle() {
                0 => 0,
                1 | 2 if cond.degree() >= min_degree - 1e-9 => 1,
                1 | 2 => continue,
                _ => 2,
            };
            // The truth at the end of the record (a wearing damper may not have reached
            // its degree yet).
            let end = RunSpec { d1: cond.d1, d2: cond.d2, ..self.record.clone() };
            let (t1, t2) = end.degrees_at(end.duration);
            for r in self.runs.iter().flat_map(|by_cond| &by_cond[c]) {
                let e = &r.severity;
                groups[g].push((e.degree[0], e.sd[0], t1));
                groups[g].push((e.degree[1], e.sd[1], t2));
            }
        }
        let [h, s, b] = groups.map(|g| SeverityFit::of(&g));
        [
            ("healthy".into(), h),
            (format!("single failures ≥ {:.0} %", min_degree * 100.0), s),
            ("both failed".into(), b),
        ]
    }
}

/// The markdown table of severity fits (label, fit).
pub fn severity_markdown(rows: &[(String, SeverityFit)]) -> String {
    let mut t = String::from(
        "| runs | estimates | mean error \\|d̂ − d\\| | 95th percentile | largest | within 1 σ |
|---|---|---|---|---|---|
",
    );
    for (label, f) in rows.iter().filter(|(_, f)| f.n > 0) {
        let defined = f.n - f.undefined;
        if defined == 0 {
            t += &format!(
                "| {label} | {} (not defined) | – | – | – | – |
",
                f.n
            );
            continue;
        }
        t += &format!(
            "| {label} | {}{} | {:.3} | {:.3} | {:.3} | {}/{defined} ({:.0} %) |
",
            f.n,
            if f.undefined > 0 { format!(" ({} not defined)", f.undefined) } else { String::new() },
            f.mae,
            f.p95,
            f.max,
            f.within_sd,
            100.0 * f.within_sd as f64 / defined as f64
        );
    }
    t
}

/// A row of the study grid: record index, speed index, condition index, the table's
/// cells.
pub type GridRow = (usize, usize, usize, Vec<String>);

/// The study grid as a scenario table: records × speeds × conditions × seeds, in that
/// order, with the nuisance columns where any record differs from the default.
/// Returns the header and the rows with their (record, speed, condition) cells.
pub fn grid_table(plan: &Plan) -> (Vec<String>, Vec<GridRow>) {
    let mut nuisance: Vec<&str> = plan.records.iter().flat_map(RunSpec::nuisance_columns).collect();
    nuisance.sort_by_key(|c| NUISANCE_COLUMNS.iter().position(|n| n == c));
    nuisance.dedup();
    let mut header = vec!["run".to_string()];
    header.extend(plan.records[0].cells_with(&nuisance).into_iter().map(|(c, _)| c));
    let mut rows = Vec::new();
    for (r, record) in plan.records.iter().enumerate() {
        for (s, &kmh) in plan.speeds.iter().enumerate() {
            for (c, cond) in plan.conditions.iter().enumerate() {
                for k in 0..plan.seeds as i32 {
                    let seed = plan.first_seed + k;
                    let mut cells = vec![format!("{kmh}kmh-d{}-{}-s{seed}{}", cond.d1, cond.d2, record.nuisance_id())];
                    cells.extend(plan.spec(r, kmh, cond, seed).cells_with(&nuisance).into_iter().map(|(_, v)| v));
                    rows.push((r, s, c, cells));
                }
            }
        }
    }
    (header, rows)
}

/// The study grid as the CSV text of a scenario table (`bogie study --scenarios-out`).
pub fn grid_csv(plan: &Plan) -> String {
    let (header, cells) = grid_table(plan);
    let mut csv = header.join(",") + "\n";
    for (_, _, _, c) in &cells {
        csv += &(c.join(",") + "\n");
    }
    csv
}

/// Runs the study grid on `threads` threads: the results of each record, and the
/// summary row of each run (the columns of `bogie sweep --in-process`).
/// `check_reference`: refuse a reference made for other detector parameters.
pub fn run_grid(
    plan: &Plan,
    setup: &Setup,
    reference: Option<Arc<Reference>>,
    check_reference: bool,
    threads: usize,
) -> Result<(Vec<Results>, Vec<Summary>)> {
    let (_, cells) = grid_table(plan);
    let (rows, bad) = read_table_text(&grid_csv(plan), "the study grid", SETTINGS)?;
    if let Some(b) = bad.first() {
        bail!("the study grid: {b}");
    }
    let mut runner = StudyRunner::new(setup.clone(), reference);
    runner.check_reference = check_reference;
    let jobs: Vec<_> = rows.iter().zip(&cells).map(|(row, (r, s, c, _))| (*r, *s, *c, row)).collect();
    let results = parallel(jobs.clone(), threads, "runs", |&(_, _, _, row)| {
        let t0 = std::time::Instant::now();
        let r = runner.job(row).and_then(|j| runner.outcome(&j));
        (r, t0.elapsed().as_secs_f64())
    });
    let mut res: Vec<Results> = plan
        .records
        .iter()
        .map(|record| Results {
            record: record.clone(),
            speeds: plan.speeds.clone(),
            conditions: plan.conditions.clone(),
            seeds: plan.seeds as usize,
            runs: (0..plan.speeds.len()).map(|_| (0..plan.conditions.len()).map(|_| Vec::new()).collect()).collect(),
        })
        .collect();
    let mut summary = Vec::new();
    for ((r, s, c, row), (o, wall_s)) in jobs.iter().zip(results) {
        let o = o?;
        summary.push(Summary {
            id: row.id.clone(),
            key: row.key.clone(),
            ok: true,
            error: None,
            wall_s,
            values: study_values(&o),
        });
        res[*r].runs[*s][*c].push(o);
    }
    Ok((res, summary))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::detect;
    use crate::in_process::simulate;
    use crate::nuisance::SensorFault;

    /// A small study: one speed, one seed, the default detector with the shipped
    /// reference, with nuisance: no false alarm, both failures found with the right
    /// axle, and the bare method blind to the axle-1 failure at this speed.
    #[test]
    fn default_detector_on_the_model_at_137_kmh() {
        let setup = Setup::default();
        let cfg = setup.detector_config().unwrap();
        let reference = crate::reference::load(None, &cfg).unwrap();
        let run = |d1: f64, d2: f64| {
            let spec = RunSpec { speed_kmh: 137.0, d1, d2, seed: 3, duration: 20.0, ..RunSpec::default() };
            detect(cfg, spec.fs, reference.clone(), &simulate(&setup, &spec).unwrap()).unwrap().windows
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

    /// The in-service summary counts a healthy run and a sensor-fault run right: no
    /// damper alarm in either, no sensor named in the healthy one, the stuck a2 named
    /// (2) within 3 s of its start in the other.
    #[test]
    fn the_in_service_summary_of_a_healthy_and_a_sensor_fault_run() {
        let setup = Setup::default();
        let reference = crate::reference::load(None, &setup.detector_config().unwrap()).unwrap();
        let fault = RunSpec { faults: SensorFault::parse_list("stuck:2@12").unwrap(), ..RunSpec::default() };
        let plan = Plan::new(&[120.0], &[], &[], 1, FIRST_SEED, vec![RunSpec::default(), fault]).unwrap();
        let (res, summary) = run_grid(&plan, &setup, reference, true, 2).unwrap();
        assert_eq!(summary.len(), 2);
        assert!(summary[1].id.ends_with("-stuck-a2-at12"), "{}", summary[1].id);
        let healthy = res[0].service();
        assert_eq!(
            healthy,
            Service {
                healthy: 1,
                false_alarms: 0,
                runs: 1,
                faulted: 0,
                named: 0,
                sensor_false: 0,
                ..Service::default()
            }
        );
        let faulted = res[1].service();
        assert_eq!((faulted.healthy, faulted.false_alarms, faulted.faulted, faulted.named), (1, 0, 1, 1));
        let (t, code) = res[1].runs[0][0][0].sensor_first.unwrap();
        assert!(code == 2 && (12.0..=15.0).contains(&t), "named {code} at {t} s");
        let md = Service::markdown(&[("none".into(), healthy), ("stuck".into(), faulted)]);
        assert!(md.contains("| stuck | 0/1 | – | – | 1/1 (100.0 %) | 0/1 |"), "{md}");
    }

    /// The default grid's table is the one `bogie study --scenarios-out` has always
    /// written (its first rows, pinned), and the quick grid is small.
    #[test]
    fn the_grids_and_their_tables() {
        let plan = Plan::default_grid();
        assert_eq!(plan.runs(), 9 * 15 * 5);
        let csv = grid_csv(&plan);
        let mut lines = csv.lines();
        assert_eq!(
            lines.next(),
            Some("run,speed,duration,step,nuisance,bogie.damper1_failure,bogie.damper2_failure,bogie.track.seed")
        );
        assert_eq!(lines.next(), Some("80kmh-d0-0-s1,80,24,0.00048828125,1,0,0,1"));
        assert_eq!(lines.nth(5), Some("80kmh-d0.3-0-s2,80,24,0.00048828125,1,0.3,0,2"));
        assert_eq!(Plan::quick_grid().runs(), 24);
        let onset = Plan { records: vec![RunSpec { onset: 8.0, ..RunSpec::default() }], ..Plan::quick_grid() };
        assert!(grid_csv(&onset).starts_with("run,speed,duration,step,nuisance,bogie.damper1_failure@8,"));
        // Records with nuisances: the columns where any differs, every row filled.
        let accel = RunSpec { accel: 0.3, ..RunSpec::default() };
        let service = Plan { records: vec![RunSpec::default(), accel], ..Plan::quick_grid() };
        let csv = grid_csv(&service);
        let lines: Vec<&str> = csv.lines().collect();
        let columns =
            "run,speed,duration,step,nuisance,accel,bogie.damper1_failure,bogie.damper2_failure,bogie.track.seed";
        assert_eq!(lines[..2], [columns, "100kmh-d0-0-s1,100,24,0.00048828125,1,0,0,0,1"]);
        assert_eq!(lines[25], "100kmh-d0-0-s1-acc0.3,100,24,0.00048828125,1,0.3,0,0,1");
    }
}
