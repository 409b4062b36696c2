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
use crate::outcome::Outcome;
use crate::run_spec::{RunSpec, SETTINGS};
use crate::setup::Setup;
use crate::study_runner::{study_values, StudyRunner};
use anyhow::Result;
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

/// A study grid: speeds × damper conditions × track seeds, each run a record like
/// `record` (its duration, onset, rate, nuisance) at that speed, condition and seed.
#[derive(Clone, Debug)]
pub struct Plan {
    pub speeds: Vec<f64>,
    pub conditions: Vec<Condition>,
    pub seeds: u32,
    pub first_seed: i32,
    pub record: RunSpec,
}

impl Plan {
    /// The grid of `speeds`, the conditions of `failures` and `both` (see
    /// [`conditions`]), `seeds` seeds from `first_seed`.
    pub fn new(
        speeds: &[f64],
        failures: &[f64],
        both: &[String],
        seeds: u32,
        first_seed: i32,
        record: RunSpec,
    ) -> Result<Plan> {
        Ok(Plan { speeds: speeds.to_vec(), conditions: conditions(failures, both)?, seeds, first_seed, record })
    }

    /// The default study ([`SPEEDS`], [`FAILURES`], [`BOTH`], [`SEEDS`]).
    pub fn default_grid() -> Plan {
        Plan::new(&numbers(SPEEDS), &numbers(FAILURES), &pairs(BOTH), SEEDS, FIRST_SEED, RunSpec::default())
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
            RunSpec::default(),
        )
        .expect("the quick grid is valid")
    }

    /// The record of one run of the grid.
    pub fn spec(&self, kmh: f64, c: &Condition, seed: i32) -> RunSpec {
        RunSpec { speed_kmh: kmh, d1: c.d1, d2: c.d2, seed, ..self.record.clone() }
    }

    /// The number of runs.
    pub fn runs(&self) -> usize {
        self.speeds.len() * self.conditions.len() * self.seeds as usize
    }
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
pub fn grid_table(plan: &Plan) -> (Vec<String>, Vec<GridRow>) {
    let mut header = vec!["run".to_string()];
    header.extend(plan.record.cells().into_iter().map(|(c, _)| c));
    let mut rows = Vec::new();
    for (s, &kmh) in plan.speeds.iter().enumerate() {
        for (c, cond) in plan.conditions.iter().enumerate() {
            for k in 0..plan.seeds as i32 {
                let seed = plan.first_seed + k;
                let mut cells = vec![format!("{kmh}kmh-d{}-{}-s{seed}", cond.d1, cond.d2)];
                cells.extend(plan.spec(kmh, cond, seed).cells().into_iter().map(|(_, v)| v));
                rows.push((s, c, cells));
            }
        }
    }
    (header, rows)
}

/// The study grid as the CSV text of a scenario table (`bogie study --scenarios-out`).
pub fn grid_csv(plan: &Plan) -> String {
    let (header, cells) = grid_table(plan);
    let mut csv = header.join(",") + "\n";
    for (_, _, c) in &cells {
        csv += &(c.join(",") + "\n");
    }
    csv
}

/// Runs the study grid on `threads` threads: the results, and the summary row of each
/// run (the columns of `bogie sweep --in-process`). `check_reference`: refuse a
/// reference made for other detector parameters.
pub fn run_grid(
    plan: &Plan,
    setup: &Setup,
    reference: Option<Arc<Reference>>,
    check_reference: bool,
    threads: usize,
) -> Result<(Results, Vec<Summary>)> {
    let (_, cells) = grid_table(plan);
    let (rows, _) = read_table_text(&grid_csv(plan), "the study grid", SETTINGS)?;
    let mut runner = StudyRunner::new(setup.clone(), reference);
    runner.check_reference = check_reference;
    let jobs: Vec<_> = rows.iter().zip(&cells).map(|(r, (s, c, _))| (*s, *c, r)).collect();
    let results = parallel(jobs.clone(), threads, "runs", |&(_, _, row)| {
        let t0 = std::time::Instant::now();
        let r = runner.job(row).and_then(|j| runner.outcome(&j));
        (r, t0.elapsed().as_secs_f64())
    });
    let mut runs: Vec<Vec<Vec<Outcome>>> =
        (0..plan.speeds.len()).map(|_| (0..plan.conditions.len()).map(|_| Vec::new()).collect()).collect();
    let mut summary = Vec::new();
    for ((s, c, row), (r, wall_s)) in jobs.iter().zip(results) {
        let o = r?;
        summary.push(Summary {
            id: row.id.clone(),
            key: row.key.clone(),
            ok: true,
            error: None,
            wall_s,
            values: study_values(&o),
        });
        runs[*s][*c].push(o);
    }
    let res =
        Results { speeds: plan.speeds.clone(), conditions: plan.conditions.clone(), seeds: plan.seeds as usize, runs };
    Ok((res, summary))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::detect;
    use crate::in_process::simulate;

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
            let (a1, a2) = simulate(&setup, &spec).unwrap();
            detect(cfg, spec.fs, reference.clone(), &a1, &a2, 137.0 / 3.6).unwrap()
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
        let onset = Plan { record: RunSpec { onset: 8.0, ..RunSpec::default() }, ..Plan::quick_grid() };
        assert!(grid_csv(&onset).starts_with("run,speed,duration,step,nuisance,bogie.damper1_failure@8,"));
    }
}
