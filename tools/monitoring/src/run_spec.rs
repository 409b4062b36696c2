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
//!
//! The nuisance axes of a record in service ([`crate::nuisance`]: `accel`,
//! `speed_error`, `gain1`, `gain2`, `joints`, `noise`, `sensor_fault`) are written only
//! where a spec has other than the default: the tables of before keep their columns
//! and their rows' keys.

use crate::nuisance::{SensorFault, NOISE_SD};
use crate::setup::start_speed_kmh;
use anyhow::{anyhow, bail, Result};
use sweep_engine::{Col, Row};

/// The plain (non-variable) columns of a scenario table of the monitoring system, in
/// the order its messages list them: `duration` and `step` (s), `speed` (km/h, the
/// master's speed signal, as `bogie simulate --speed`), and the in-process runner's
/// [`NUISANCE_COLUMNS`].
pub const SETTINGS: &[&str] = &[
    "duration",
    "ramp",
    "step",
    "speed",
    "nuisance",
    "accel",
    "speed_error",
    "gain1",
    "gain2",
    "joints",
    "noise",
    "sensor_fault",
];

/// The columns only the in-process runner reads, in table order: `nuisance` (0: no
/// sensor noise and wheel lines), `accel` (m/s², the speed profile), `speed_error` (the
/// detector is told (1 + e)·V), `gain1`, `gain2` (each channel's gain), `joints` (1:
/// jointed track), `noise` (sensor noise σ, m/s²), `sensor_fault`
/// (`KIND:CHANNEL@START[..END]`, `+` between several).
pub const NUISANCE_COLUMNS: &[&str] =
    &["nuisance", "accel", "speed_error", "gain1", "gain2", "joints", "noise", "sensor_fault"];

/// Length of a study record when a table row gives none, s.
pub const STUDY_DURATION: f64 = 24.0;

/// One simulated record: speed, failure degrees from `onset` s on, track seed, length,
/// sample rate, whether sensor noise and wheel lines are added, and the nuisances of a
/// record in service (see [`crate::nuisance`]).
#[derive(Clone, Debug, PartialEq)]
pub struct RunSpec {
    pub speed_kmh: f64,
    pub d1: f64,
    pub d2: f64,
    /// Time (s) from which the failure degrees apply (0: from the start).
    pub onset: f64,
    /// A wearing damper: the degrees grow linearly from 0 at `onset` to `d1`, `d2`
    /// `ramp` s later (0: a step at `onset`).
    pub ramp: f64,
    pub seed: i32,
    pub duration: f64,
    pub fs: f64,
    pub nuisance: bool,
    /// Speed profile: ± m/s² from `speed_kmh`, bouncing at 80 and 160 km/h (0: constant).
    pub accel: f64,
    /// The detector is told (1 + `speed_error`)·V (the bogie runs at V).
    pub speed_error: f64,
    /// Gain of each channel.
    pub gain: [f64; 2],
    /// Jointed track: rail joints every 25 m.
    pub joints: bool,
    /// Sensor noise σ (m/s²) where `nuisance` is on.
    pub noise: f64,
    /// Sensor faults.
    pub faults: Vec<SensorFault>,
}

impl Default for RunSpec {
    /// A healthy study record: BogieTrack's start speed and track seed, 24 s at the
    /// monitoring system's rate, with sensor noise and wheel lines; constant speed, the
    /// speed the detector is told right, unit gains, no joints, no sensor fault.
    fn default() -> RunSpec {
        RunSpec {
            speed_kmh: start_speed_kmh(),
            d1: 0.0,
            d2: 0.0,
            onset: 0.0,
            ramp: 0.0,
            seed: default_seed(),
            duration: STUDY_DURATION,
            fs: crate::SAMPLE_RATE,
            nuisance: true,
            accel: 0.0,
            speed_error: 0.0,
            gain: [1.0, 1.0],
            joints: false,
            noise: NOISE_SD,
            faults: Vec::new(),
        }
    }
}

/// BogieTrack's start value of `track.seed`.
pub fn default_seed() -> i32 {
    bogie_core::variables::MODEL.by_name("track.seed").map(|v| v.start_real() as i32).unwrap_or(1)
}

impl RunSpec {
    /// The failure degrees at `t` s: 0 before the onset, then (d1, d2) at once or, with
    /// a ramp, growing linearly to them over `ramp` s.
    pub fn degrees_at(&self, t: f64) -> (f64, f64) {
        let f = if t < self.onset {
            0.0
        } else if self.ramp > 0.0 {
            ((t - self.onset) / self.ramp).min(1.0)
        } else {
            1.0
        };
        (f * self.d1, f * self.d2)
    }

    /// The spec as a row of a scenario table: (column, cell) in column order (the
    /// failure degrees change at `onset` if it is after the start), with the nuisance
    /// columns where it differs from the default.
    pub fn cells(&self) -> Vec<(String, String)> {
        self.cells_with(&self.nuisance_columns())
    }

    /// The nuisance columns (of [`NUISANCE_COLUMNS`] but `nuisance`) where the spec
    /// differs from the default.
    pub fn nuisance_columns(&self) -> Vec<&'static str> {
        let default = RunSpec::default().nuisance_cells();
        self.nuisance_cells().into_iter().zip(default).filter(|(a, b)| a != b).map(|(a, _)| a.0).collect()
    }

    /// [`RunSpec::cells`] with the nuisance columns `nuisance` (a table of several specs
    /// writes the columns where any of them differs).
    pub fn cells_with(&self, nuisance: &[&str]) -> Vec<(String, String)> {
        let at = if self.onset > 0.0 || self.ramp > 0.0 { format!("@{}", self.onset) } else { String::new() };
        let mut c = vec![
            ("speed".into(), format!("{}", self.speed_kmh)),
            ("duration".into(), format!("{}", self.duration)),
            ("step".into(), format!("{}", 1.0 / self.fs)),
            ("nuisance".into(), format!("{}", self.nuisance as u8)),
        ];
        if self.ramp > 0.0 {
            c.push(("ramp".into(), format!("{}", self.ramp)));
        }
        c.extend(self.nuisance_cells().into_iter().filter(|(n, _)| nuisance.contains(n)).map(|(n, v)| (n.into(), v)));
        c.extend([
            (format!("bogie.damper1_failure{at}"), format!("{}", self.d1)),
            (format!("bogie.damper2_failure{at}"), format!("{}", self.d2)),
            ("bogie.track.seed".into(), format!("{}", self.seed)),
        ]);
        c
    }

    /// The cells of the in-service nuisances, in [`NUISANCE_COLUMNS`] order.
    fn nuisance_cells(&self) -> [(&'static str, String); 7] {
        [
            ("accel", format!("{}", self.accel)),
            ("speed_error", format!("{}", self.speed_error)),
            ("gain1", format!("{}", self.gain[0])),
            ("gain2", format!("{}", self.gain[1])),
            ("joints", format!("{}", self.joints as u8)),
            ("noise", format!("{}", self.noise)),
            ("sensor_fault", SensorFault::list_cell(&self.faults)),
        ]
    }

    /// The spec with the settings columns of `row` ([`SETTINGS`]) that it has, checked.
    pub fn with_settings(self, row: &Row) -> Result<RunSpec> {
        let speed_kmh = row.number("speed")?.unwrap_or(self.speed_kmh);
        let duration = row.number("duration")?.unwrap_or(self.duration);
        let fs = match row.number("step")? {
            Some(h) => 1.0 / h,
            None => self.fs,
        };
        let flag = |name: &str, now: bool| row.number(name).map(|x| x.map_or(now, |x| x != 0.0));
        let nuisance = flag("nuisance", self.nuisance)?;
        let joints = flag("joints", self.joints)?;
        let accel = row.number("accel")?.unwrap_or(self.accel);
        let speed_error = row.number("speed_error")?.unwrap_or(self.speed_error);
        let gain = [row.number("gain1")?.unwrap_or(self.gain[0]), row.number("gain2")?.unwrap_or(self.gain[1])];
        let noise = row.number("noise")?.unwrap_or(self.noise);
        let ramp = row.number("ramp")?.unwrap_or(self.ramp);
        let faults = match text(row, "sensor_fault") {
            Some(t) => SensorFault::parse_list(t)?,
            None => self.faults.clone(),
        };
        let spec = RunSpec {
            speed_kmh,
            duration,
            fs,
            nuisance,
            accel,
            speed_error,
            gain,
            joints,
            noise,
            faults,
            ramp,
            ..self
        };
        spec.check()?;
        Ok(spec)
    }

    /// Checks the nuisance values: a finite `accel`, |`speed_error`| < 0.5, gains > 0,
    /// `noise` ≥ 0.
    pub fn check(&self) -> Result<()> {
        if !self.accel.is_finite() {
            bail!("accel = {}: not finite", self.accel);
        }
        if !(self.speed_error.abs() < 0.5) {
            bail!(
                "speed_error = {}: within ±0.5 (a relative error of the speed the detector is told)",
                self.speed_error
            );
        }
        for (i, g) in self.gain.iter().enumerate() {
            if !(g.is_finite() && *g > 0.0) {
                bail!("gain{} = {g}: must be > 0", i + 1);
            }
        }
        if !(self.ramp.is_finite() && self.ramp >= 0.0) {
            bail!("ramp = {} s: must be ≥ 0 (0: a step failure)", self.ramp);
        }
        if !(self.noise.is_finite() && self.noise >= 0.0) {
            bail!("noise = {}: must be ≥ 0 m/s²", self.noise);
        }
        Ok(())
    }

    /// Whether the record has any in-service nuisance (other than noise and lines).
    pub fn in_service(&self) -> bool {
        !self.nuisance_columns().is_empty()
    }

    /// The in-service nuisances in words ("none" for none), e.g. "accel +0.3 m/s²,
    /// speed error −5 %".
    pub fn nuisance_label(&self) -> String {
        let mut l = Vec::new();
        if self.accel != 0.0 {
            l.push(format!("accel {:+} m/s²", self.accel));
        }
        if self.speed_error != 0.0 {
            l.push(format!("speed error {:+} %", (self.speed_error * 1e4).round() / 100.0));
        }
        if self.gain != [1.0, 1.0] {
            l.push(format!("gain {}/{}", self.gain[0], self.gain[1]));
        }
        if self.joints {
            l.push("joints".into());
        }
        if self.noise != NOISE_SD {
            l.push(format!("noise {} m/s²", self.noise));
        }
        if !self.faults.is_empty() {
            l.push(format!("sensor {}", SensorFault::list_cell(&self.faults)));
        }
        if l.is_empty() {
            "none".into()
        } else {
            l.join(", ")
        }
    }

    /// The nuisances as a suffix of a run id (letters, digits, `.`, `-`, `+`; empty for
    /// none), e.g. `-acc0.3-err-0.05-gain1.1x1-joints-dead-a1-at12`.
    pub fn nuisance_id(&self) -> String {
        let mut s = String::new();
        if self.accel != 0.0 {
            s += &format!("-acc{}", self.accel);
        }
        if self.speed_error != 0.0 {
            s += &format!("-err{}", self.speed_error);
        }
        if self.gain != [1.0, 1.0] {
            s += &format!("-gain{}x{}", self.gain[0], self.gain[1]);
        }
        if self.joints {
            s += "-joints";
        }
        if self.noise != NOISE_SD {
            s += &format!("-noise{}", self.noise);
        }
        for f in &self.faults {
            s += &format!("-{}-a{}-at{}", f.kind, f.channel, f.start);
            if f.end.is_finite() {
                s += &format!("-to{}", f.end);
            }
        }
        s
    }
}

/// The nuisance axes of a study: the records are every combination of their values
/// (accelerations × speed errors × gains × sensor faults, the last varying fastest),
/// each with the joints and noise given. An axis without values stays at the base's.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Axes {
    pub accel: Vec<f64>,
    pub speed_error: Vec<f64>,
    /// (gain1, gain2) pairs.
    pub gain: Vec<[f64; 2]>,
    pub joints: bool,
    pub noise: Option<f64>,
    /// Each a run's faults (several at once: one entry of several).
    pub faults: Vec<Vec<SensorFault>>,
}

impl Axes {
    /// Reads the axes as the command line writes them: gains `G1/G2`, sensor faults
    /// `KIND:CHANNEL[@START[..END]]` with `+` between faults at once.
    pub fn parse(
        accel: &[f64],
        speed_error: &[f64],
        gain: &[String],
        joints: bool,
        noise: Option<f64>,
        faults: &[String],
    ) -> Result<Axes> {
        let gain = gain
            .iter()
            .map(|g| {
                let (a, b) = g.split_once('/').ok_or_else(|| anyhow!("--gain {g}: expected G1/G2, e.g. 1.1/1"))?;
                let num = |x: &str| x.trim().parse::<f64>().map_err(|_| anyhow!("--gain {g}: {x} is not a number"));
                Ok([num(a)?, num(b)?])
            })
            .collect::<Result<_>>()?;
        let faults = faults.iter().map(|f| SensorFault::parse_list(f)).collect::<Result<_>>()?;
        Ok(Axes { accel: accel.to_vec(), speed_error: speed_error.to_vec(), gain, joints, noise, faults })
    }

    /// The records of the axes, from `base` (checked).
    pub fn records(&self, base: &RunSpec) -> Result<Vec<RunSpec>> {
        fn or<T: Clone>(v: &[T], now: T) -> Vec<T> {
            if v.is_empty() {
                vec![now]
            } else {
                v.to_vec()
            }
        }
        let mut out = Vec::new();
        for accel in or(&self.accel, base.accel) {
            for speed_error in or(&self.speed_error, base.speed_error) {
                for gain in or(&self.gain, base.gain) {
                    for faults in or(&self.faults, base.faults.clone()) {
                        let r = RunSpec {
                            accel,
                            speed_error,
                            gain,
                            faults,
                            joints: self.joints || base.joints,
                            noise: self.noise.unwrap_or(base.noise),
                            ..base.clone()
                        };
                        r.check()?;
                        out.push(r);
                    }
                }
            }
        }
        Ok(out)
    }
}

/// The text in the setting column `name` of `row`, if it has one.
fn text<'a>(row: &'a Row, name: &str) -> Option<&'a str> {
    row.cells.iter().find(|(c, _)| matches!(c, Col::Setting(s) if s == name)).map(|(_, v)| v.as_str())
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

    /// The spec written as a table row and read back: the header and the spec.
    fn read_back(spec: &RunSpec) -> (Vec<String>, RunSpec) {
        let cells = spec.cells();
        let header: Vec<String> = cells.iter().map(|c| c.0.clone()).collect();
        let values: Vec<&str> = cells.iter().map(|c| c.1.as_str()).collect();
        let text = format!("run,{}\nr1,{}\n", header.join(","), values.join(","));
        let (rows, bad) = read_table_text(&text, "t", SETTINGS).unwrap();
        assert!(bad.is_empty());
        (header, RunSpec::default().with_settings(&rows[0]).unwrap())
    }

    /// A spec written as a table row reads back as itself.
    #[test]
    fn a_spec_round_trips_through_its_table_row() {
        let spec = RunSpec { speed_kmh: 95.5, duration: 12.0, fs: 1024.0, nuisance: false, ..RunSpec::default() };
        let (header, back) = read_back(&spec);
        assert_eq!(header[..4], ["speed", "duration", "step", "nuisance"]);
        assert_eq!(back, spec);
        let at = RunSpec { onset: 8.0, d2: 0.5, ..RunSpec::default() }.cells();
        assert_eq!(at[5], ("bogie.damper2_failure@8".to_string(), "0.5".to_string()));
    }

    /// A wearing damper: its degrees grow from 0 at the onset to (d1, d2) over the ramp;
    /// the spec's row carries the ramp and reads back.
    #[test]
    fn a_ramp_grows_the_degrees_and_round_trips() {
        let spec = RunSpec { d1: 0.6, onset: 60.0, ramp: 1200.0, ..RunSpec::default() };
        let at = |t: f64| spec.degrees_at(t).0;
        assert_eq!([at(0.0), at(60.0), at(660.0), at(1260.0), at(2000.0)], [0.0, 0.0, 0.3, 0.6, 0.6]);
        assert_eq!(spec.degrees_at(660.0).1, 0.0);
        let step = RunSpec { d2: 0.7, onset: 8.0, ..RunSpec::default() };
        assert_eq!([step.degrees_at(7.9), step.degrees_at(8.0)], [(0.0, 0.0), (0.0, 0.7)]);
        let (header, back) = read_back(&RunSpec { onset: 0.0, ..spec.clone() });
        assert!(header.contains(&"ramp".to_string()) && header.contains(&"bogie.damper1_failure@0".to_string()));
        assert_eq!(back.ramp, 1200.0);
        let (rows, _) = read_table_text("run,ramp\nr1,-1\n", "t", SETTINGS).unwrap();
        assert!(format!("{:#}", RunSpec::default().with_settings(&rows[0]).unwrap_err()).contains("ramp = -1"));
    }

    /// The nuisance columns appear where a spec has them, and read back.
    #[test]
    fn nuisances_round_trip_through_their_columns() {
        assert!(RunSpec::default().nuisance_columns().is_empty());
        let spec = RunSpec {
            accel: -1.2,
            speed_error: 0.05,
            gain: [1.1, 0.9],
            joints: true,
            noise: 0.2,
            faults: SensorFault::parse_list("spikes:2@8..16+gain0.5:1").unwrap(),
            ..RunSpec::default()
        };
        let (header, back) = read_back(&spec);
        assert_eq!(header[3..11], NUISANCE_COLUMNS[..]);
        assert_eq!(back, spec);
        assert_eq!(
            spec.nuisance_id(),
            "-acc-1.2-err0.05-gain1.1x0.9-joints-noise0.2-spikes-a2-at8-to16-gain0.5-a1-at12"
        );
        let only = RunSpec { accel: 0.3, ..RunSpec::default() };
        assert_eq!(only.nuisance_columns(), vec!["accel"]);
        assert_eq!(only.nuisance_label(), "accel +0.3 m/s²");
        let (rows, _) = read_table_text("run,gain1\nr1,0\n", "t", SETTINGS).unwrap();
        assert!(format!("{:#}", RunSpec::default().with_settings(&rows[0]).unwrap_err()).contains("gain1 = 0"));
    }

    /// The axes give every combination, from the base.
    #[test]
    fn the_axes_give_every_combination() {
        let axes = Axes::parse(&[0.3, -0.3], &[0.05], &["1.1/1".into(), "1/0.9".into()], true, None, &[]).unwrap();
        let base = RunSpec { duration: 30.0, ..RunSpec::default() };
        let r = axes.records(&base).unwrap();
        assert_eq!(r.len(), 4);
        assert!(r.iter().all(|x| x.joints && x.speed_error == 0.05 && x.duration == 30.0));
        assert_eq!((r[1].accel, r[1].gain), (0.3, [1.0, 0.9]));
        assert_eq!(Axes::default().records(&base).unwrap(), vec![base]);
        assert!(Axes::parse(&[], &[], &["1.1".into()], false, None, &[]).is_err());
        assert!(Axes::parse(&[], &[0.7], &[], false, None, &[]).unwrap().records(&RunSpec::default()).is_err());
    }

    #[test]
    fn the_default_record_is_the_study_s() {
        let d = RunSpec::default();
        assert_eq!((d.speed_kmh, d.duration, d.fs, d.nuisance, d.d1, d.d2), (137.0, 24.0, 2048.0, true, 0.0, 0.0));
        assert_eq!(d.seed, bogie_core::variables::start::TRACK_SEED);
    }
}
