//! The description of one simulated record ([`RunSpec`]) and its columns in a
//! scenario table, both ways: the study writes its grid with [`RunSpec::cells`], the
//! in-process runner reads the settings back with [`RunSpec::with_settings`].
//!
//! A new axis of the study (a speed error, a sensor gain, sensor faults, …) is a field
//! here with its default in [`RunSpec::default`] (the value that gives today's runs),
//! read where the record is made ([`crate::in_process::simulate`]); as a table column
//! it is one more entry in [`SETTINGS`], [`RunSpec::cells`] and
//! [`RunSpec::with_settings`]. Callers build specs from the default
//! (`RunSpec { speed_kmh, ..RunSpec::default() }`), so a new field changes none of
//! them.

use crate::setup::start_speed_kmh;
use anyhow::Result;
use sweep_engine::Row;

/// The plain (non-variable) columns of a scenario table of the monitoring system, in
/// the order its messages list them: `duration` and `step` (s), `speed` (km/h, the
/// master's speed signal, as `bogie simulate --speed`), `nuisance` (0: no sensor noise
/// and wheel lines; the in-process runner only).
pub const SETTINGS: &[&str] = &["duration", "step", "speed", "nuisance"];

/// Length of a study record when a table row gives none, s.
pub const STUDY_DURATION: f64 = 24.0;

/// One simulated record: speed, failure degrees from `onset` s on, track seed, length,
/// sample rate, and whether sensor noise and wheel lines are added.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSpec {
    pub speed_kmh: f64,
    pub d1: f64,
    pub d2: f64,
    /// Time (s) from which the failure degrees apply (0: from the start).
    pub onset: f64,
    pub seed: i32,
    pub duration: f64,
    pub fs: f64,
    pub nuisance: bool,
}

impl Default for RunSpec {
    /// A healthy study record: BogieTrack's start speed and track seed, 24 s at the
    /// monitoring system's rate, with sensor noise and wheel lines.
    fn default() -> RunSpec {
        RunSpec {
            speed_kmh: start_speed_kmh(),
            d1: 0.0,
            d2: 0.0,
            onset: 0.0,
            seed: default_seed(),
            duration: STUDY_DURATION,
            fs: crate::SAMPLE_RATE,
            nuisance: true,
        }
    }
}

/// BogieTrack's start value of `track.seed`.
pub fn default_seed() -> i32 {
    bogie_core::variables::MODEL.by_name("track.seed").map(|v| v.start_real() as i32).unwrap_or(1)
}

impl RunSpec {
    /// The spec as a row of a scenario table: (column, cell) in column order (the
    /// failure degrees change at `onset` if it is after the start).
    pub fn cells(&self) -> Vec<(String, String)> {
        let at = if self.onset > 0.0 { format!("@{}", self.onset) } else { String::new() };
        vec![
            ("speed".into(), format!("{}", self.speed_kmh)),
            ("duration".into(), format!("{}", self.duration)),
            ("step".into(), format!("{}", 1.0 / self.fs)),
            ("nuisance".into(), format!("{}", self.nuisance as u8)),
            (format!("bogie.damper1_failure{at}"), format!("{}", self.d1)),
            (format!("bogie.damper2_failure{at}"), format!("{}", self.d2)),
            ("bogie.track.seed".into(), format!("{}", self.seed)),
        ]
    }

    /// The spec with the settings columns of `row` ([`SETTINGS`]) that it has.
    pub fn with_settings(self, row: &Row) -> Result<RunSpec> {
        let speed_kmh = row.number("speed")?.unwrap_or(self.speed_kmh);
        let duration = row.number("duration")?.unwrap_or(self.duration);
        let fs = match row.number("step")? {
            Some(h) => 1.0 / h,
            None => self.fs,
        };
        let nuisance = row.number("nuisance")?.map_or(self.nuisance, |x| x != 0.0);
        Ok(RunSpec { speed_kmh, duration, fs, nuisance, ..self })
    }
}

/// Checks the settings every runner of the monitoring system reads: duration and
/// step (> 0), speed (≥ 0); the problems go to `p`.
pub fn check_settings(row: &Row, p: &mut Vec<String>) {
    let mut pos = |c: &str| match row.number(c) {
        Ok(Some(x)) if !(x > 0.0 && x.is_finite()) => p.push(format!("{c} = {x}: must be > 0")),
        Ok(_) => {}
        Err(_) => p.push(format!("{c}: not a number")),
    };
    pos("duration");
    pos("step");
    match row.number("speed") {
        Ok(Some(x)) if !(x >= 0.0 && x.is_finite()) => p.push(format!("speed = {x}: must be ≥ 0 km/h")),
        Err(_) => p.push("speed: not a number".into()),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sweep_engine::table::read_table_text;

    /// A spec written as a table row reads back as itself.
    #[test]
    fn a_spec_round_trips_through_its_table_row() {
        let spec = RunSpec { speed_kmh: 95.5, duration: 12.0, fs: 1024.0, nuisance: false, ..RunSpec::default() };
        let cells = spec.cells();
        let header: Vec<&str> = cells.iter().map(|c| c.0.as_str()).collect();
        assert_eq!(header[..4], ["speed", "duration", "step", "nuisance"]);
        let text = format!(
            "run,{}\nr1,{}\n",
            header.join(","),
            cells.iter().map(|c| c.1.as_str()).collect::<Vec<_>>().join(",")
        );
        let (rows, bad) = read_table_text(&text, "t", SETTINGS).unwrap();
        assert!(bad.is_empty());
        assert_eq!(RunSpec::default().with_settings(&rows[0]).unwrap(), spec);
        let at = RunSpec { onset: 8.0, d2: 0.5, ..RunSpec::default() }.cells();
        assert_eq!(at[5], ("bogie.damper2_failure@8".to_string(), "0.5".to_string()));
    }

    #[test]
    fn the_default_record_is_the_study_s() {
        let d = RunSpec::default();
        assert_eq!((d.speed_kmh, d.duration, d.fs, d.nuisance, d.d1, d.d2), (137.0, 24.0, 2048.0, true, 0.0, 0.0));
        assert_eq!(d.seed, bogie_core::variables::start::TRACK_SEED);
    }
}
