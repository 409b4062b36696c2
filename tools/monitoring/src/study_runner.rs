//! The in-process runner of the monitoring system (`bogie study`'s runs, `bogie sweep
//! --in-process`): BogieTrack in process, sensor noise and wheel lines and the other
//! nuisances of the row's columns ([`crate::run_spec::NUISANCE_COLUMNS`]), the detector
//! library; the vehicle and detector of a base setup plus the row's columns.

use crate::conditions::Condition;
use crate::outcome::{run_one, Outcome};
use crate::run_spec::{check_settings, RunSpec};
use crate::setup::Setup;
use anyhow::{bail, Result};
use detector_core::reference::Reference;
use std::sync::Arc;
use sweep_engine::{Row, Runner, Series};

/// `bogie study`'s runs: BogieTrack in process, sensor noise and wheel lines, the
/// detector library; the vehicle and detector of `base` plus the row's columns.
pub struct StudyRunner {
    pub base: Setup,
    pub reference: Option<Arc<Reference>>,
    /// Refuse a reference made for other detector parameters (`bogie study
    /// --any-reference` uses it all the same).
    pub check_reference: bool,
}

/// The study runner's summary columns: the verdict at the end, the first right alarm,
/// the mean CCC, the bare method's, the damper alarms at any window, the valid windows;
/// the first faulty sensor named at or after a sensor fault's start (`sensor_fault`:
/// 0 none, 1 a1, 2 a2, 3 both) and when (`sensor_time`, s), and whether a sensor was
/// named faulty before (`sensor_false`); the severity at the end (`degree1`,
/// `degree2`, their σ, and `degree_rate` per hour; −1: not defined).
pub const STUDY_COLUMNS: [&str; 16] = [
    "verdict",
    "suspect_axle",
    "alarm_time",
    "mean_ccc",
    "bare",
    "any_fault",
    "any_bare",
    "windows",
    "sensor_fault",
    "sensor_time",
    "sensor_false",
    "degree1",
    "degree2",
    "degree1_sd",
    "degree2_sd",
    "degree_rate",
];

/// A study run: its record, its detector and the suspect axle a right verdict names.
pub struct StudyJob {
    pub setup: Setup,
    pub cfg: detector_core::Config,
    pub spec: RunSpec,
    pub want: i32,
}

impl StudyRunner {
    pub fn new(base: Setup, reference: Option<Arc<Reference>>) -> StudyRunner {
        StudyRunner { base, reference, check_reference: true }
    }

    /// The job of a table row: its setup, detector and record ([`RunSpec::default`]
    /// for what the row does not give).
    pub fn job(&self, row: &Row) -> Result<StudyJob> {
        let mut setup = self.base.clone();
        for (e, n, v) in row.starts() {
            if e != "bogie" && e != "detector" {
                bail!("{e}.{n}: the monitoring system has the elements bogie and detector");
            }
            setup.set_value(&format!("{e}.{n}"), v)?;
        }
        let (mut d1, mut d2, mut seed) = (0.0, 0.0, RunSpec::default().seed);
        for (n, x) in std::mem::take(&mut setup.bogie) {
            match n.as_str() {
                "damper1_failure" => d1 = x,
                "damper2_failure" => d2 = x,
                "track.seed" => seed = x as i32,
                _ => setup.bogie.push((n, x)),
            }
        }
        let mut onset = None;
        for (e, n, t, v) in row.timed() {
            if e != "bogie" || !matches!(n, "damper1_failure" | "damper2_failure") {
                bail!("{e}.{n}@{t}: the in-process runner changes only bogie.damper1_failure and bogie.damper2_failure during a run");
            }
            if (n == "damper1_failure" && d1 != 0.0) || (n == "damper2_failure" && d2 != 0.0) {
                bail!("bogie.{n}: failed from the start and again @{t}");
            }
            if onset.is_some_and(|o| o != t) {
                bail!("the in-process runner has one failure onset per run, not {} and {t}", onset.unwrap());
            }
            onset = Some(t);
            let mut s = Setup::default();
            s.set_value(&format!("bogie.{n}"), v)?;
            let x = s.bogie_value(n).unwrap_or(0.0);
            if n == "damper1_failure" {
                d1 = x
            } else {
                d2 = x
            }
        }
        if onset.is_some() && (d1 != 0.0 || d2 != 0.0) && row.starts().any(|(_, n, _)| n.starts_with("damper")) {
            bail!("a failure from the start and one from an onset: the in-process runner has one onset per run");
        }
        let onset = onset.unwrap_or(0.0);
        let cfg = setup.detector_config()?;
        if let (Some(r), true) = (&self.reference, self.check_reference) {
            if let Err(m) = r.check_fits(&cfg) {
                bail!("the reference was made for {}", m.0.join(", "));
            }
        }
        let spec = RunSpec { d1, d2, onset, seed, ..RunSpec::default() }.with_settings(row)?;
        let want = Condition { d1, d2 }.axle();
        Ok(StudyJob { setup, cfg, spec, want })
    }

    /// Runs the job: the study's outcome and the summary values.
    pub fn outcome(&self, job: &StudyJob) -> Result<Outcome> {
        run_one(&job.setup, job.cfg, self.reference.clone(), &job.spec, job.want)
    }
}

/// The summary values of a study outcome ([`STUDY_COLUMNS`]).
pub fn study_values(o: &Outcome) -> Vec<Option<f64>> {
    let monitored: Vec<&detector_core::Output> = o.windows.iter().filter(|w| !w.learning).collect();
    let mean =
        (!monitored.is_empty()).then(|| monitored.iter().map(|w| w.eval.ccc).sum::<f64>() / monitored.len() as f64);
    let first = monitored.iter().find(|w| w.verdict.fault).map(|w| w.window_end);
    let b = |x: bool| Some(x as u8 as f64);
    vec![
        b(o.fault),
        Some(o.axle as f64),
        first,
        mean,
        b(o.bare),
        b(o.any_fault),
        b(o.any_bare),
        Some(o.windows.len() as f64),
        Some(o.sensor_first.map_or(0.0, |s| s.1 as f64)),
        o.sensor_first.map(|s| s.0),
        b(o.sensor_false),
        Some(o.severity.degree[0]),
        Some(o.severity.degree[1]),
        Some(o.severity.sd[0]),
        Some(o.severity.sd[1]),
        Some(o.severity.rate),
    ]
}

impl Runner for StudyRunner {
    type State = ();

    fn columns(&self) -> Vec<String> {
        STUDY_COLUMNS.iter().map(|s| s.to_string()).collect()
    }

    fn check(&self, row: &Row) -> Vec<String> {
        let mut p = Vec::new();
        check_settings(row, &mut p);
        if let Err(e) = self.job(row) {
            p.push(format!("{e:#}"));
        }
        p
    }

    fn state(&self) -> Result<()> {
        Ok(())
    }

    fn run(&self, _: &mut (), row: &Row, series: bool) -> Result<(Vec<Option<f64>>, Option<Series>)> {
        if series {
            bail!("--series: the in-process runner keeps no time series (run the SSP system)");
        }
        Ok((study_values(&self.outcome(&self.job(row)?)?), None))
    }
}
