//! The nuisances a detector in service meets, as signals: what [`crate::in_process`]
//! adds to BogieTrack's accelerations (or feeds it) to make a record like a measured
//! one. Each is a field of [`crate::run_spec::RunSpec`] whose default adds nothing new
//! (the records of before, bit for bit).
//!
//! | nuisance | field | what it does |
//! |---|---|---|
//! | sensor noise and wheel lines | `nuisance`, `noise` | white noise of σ `noise` (0.1 m/s²) on each channel, and the wheel out-of-roundness lines at the true wheel rotation (x/(πD) turns, harmonics k = 1…9 of 0.3/k m/s²) |
//! | speed profile | `accel` | the train runs at ±A m/s² from the record's speed, bouncing between [`PROFILE_LOW_KMH`] and [`PROFILE_HIGH_KMH`] (a triangle wave: accelerate to the top, brake to the bottom, …); 0: constant speed |
//! | speed error | `speed_error` | the detector is told (1 + e)·V; the bogie runs at the true V |
//! | sensor gain | `gain` | channel i reads g_i times the acceleration (noise and lines included) |
//! | jointed track | `joints` | a 1 − cos dip [`JOINT_LENGTH`] long and [`JOINT_DEPTH`] deep every [`JOINT_SPACING`] along the track, under each axle in turn |
//! | sensor faults | `faults` | `KIND:CHANNEL[@START[..END]]` on the reading of one channel ([`SensorFault`]) |
//!
//! The order is the physical one: the bogie's motion, then what the sensor adds (noise,
//! lines) and its sensitivity (gain), then its fault, which acts on what it would read.

use anyhow::{anyhow, bail, Result};
use std::f64::consts::PI;
use std::fmt;

/// Sensor noise (white, σ, m/s²): the default of [`RunSpec::noise`].
pub const NOISE_SD: f64 = 0.1;
/// Amplitude of the first out-of-roundness line, m/s²; harmonic k has LINE_AMP/k.
pub const LINE_AMP: f64 = 0.3;
pub const HARMONICS: usize = 9;

/// The speed band of an accelerating or braking run, km/h: the speed bounces at its
/// ends (a run that starts outside it bounces at its start speed instead).
pub const PROFILE_LOW_KMH: f64 = 80.0;
pub const PROFILE_HIGH_KMH: f64 = 160.0;

/// Rail joints: spacing, length and depth of the dip (m).
pub const JOINT_SPACING: f64 = 25.0;
pub const JOINT_LENGTH: f64 = 1.0;
pub const JOINT_DEPTH: f64 = 0.002;

/// Where a sensor fault starts when `@START` is not given, s: half of a study record
/// (the detector has judged full windows by then, and has 12 s to name the channel).
pub const FAULT_START: f64 = 12.0;
/// A dead channel's noise floor (σ, m/s²).
pub const DEAD_FLOOR: f64 = 0.005;
/// Clipping at this many times the channel's RMS.
pub const CLIP_AT: f64 = 1.5;
/// Spikes: this many times the channel's RMS, at this rate (1/s), either sign.
pub const SPIKE_SIZE: f64 = 15.0;
pub const SPIKE_RATE: f64 = 5.0;
/// Bursts: noise of this many times the channel's RMS for BURST_ON s every BURST_EVERY s.
pub const BURST_SIZE: f64 = 3.0;
pub const BURST_ON: f64 = 0.5;
pub const BURST_EVERY: f64 = 2.0;
/// Share of samples that are NaN.
pub const NAN_SHARE: f64 = 0.01;

/// SplitMix64: a small deterministic generator for the nuisance signals.
pub(crate) struct Mix(pub(crate) u64);
impl Mix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        ((self.next() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn gauss(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (2.0 * PI * v).cos()
    }
}

// ---- speed ------------------------------------------------------------------------

/// The true speed over a run: constant, or ±`accel` m/s² bouncing between `lo` and
/// `hi` (m/s), a triangle wave in time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpeedProfile {
    /// Speed at t = 0, m/s.
    pub v0: f64,
    /// m/s²: > 0 accelerating first, < 0 braking first, 0 constant.
    pub accel: f64,
    pub lo: f64,
    pub hi: f64,
}

impl SpeedProfile {
    /// The profile of a record: from `kmh` at `accel` (m/s²), in the band
    /// [`PROFILE_LOW_KMH`]–[`PROFILE_HIGH_KMH`] widened to hold the start speed.
    pub fn new(kmh: f64, accel: f64) -> SpeedProfile {
        let v0 = kmh / 3.6;
        SpeedProfile { v0, accel, lo: v0.min(PROFILE_LOW_KMH / 3.6), hi: v0.max(PROFILE_HIGH_KMH / 3.6) }
    }

    pub fn is_constant(&self) -> bool {
        self.accel == 0.0 || self.hi <= self.lo
    }

    /// The speed at time `t`, m/s: the unfolded v0 + a·t reflected into [lo, hi].
    pub fn at(&self, t: f64) -> f64 {
        if self.is_constant() {
            return self.v0;
        }
        let w = self.hi - self.lo;
        let r = (self.v0 - self.lo + self.accel * t).rem_euclid(2.0 * w);
        self.lo + if r <= w { r } else { 2.0 * w - r }
    }

    /// The speed of each of `n` steps of `h` s (at its midpoint: the distance a step
    /// runs is exact to O(h²) away from the bounces) and the distance run at the start
    /// of each (0 at the first).
    pub fn steps(&self, n: usize, h: f64) -> (Vec<f64>, Vec<f64>) {
        let v: Vec<f64> = (0..n).map(|i| self.at((i as f64 + 0.5) * h)).collect();
        let mut x = Vec::with_capacity(n);
        let mut s = 0.0;
        for vi in &v {
            x.push(s);
            s += vi * h;
        }
        (v, x)
    }
}

/// What the detector is told the speed is: (1 + `error`)·`v`.
pub fn told_speed(v: f64, error: f64) -> f64 {
    if error == 0.0 {
        v
    } else {
        (1.0 + error) * v
    }
}

// ---- track ------------------------------------------------------------------------

/// The rail joints' dip at track position `x` (m): 1 − cos over [`JOINT_LENGTH`] from
/// every multiple of [`JOINT_SPACING`], [`JOINT_DEPTH`] deep (η < 0: the rail is low).
pub fn joint_dip(x: f64) -> f64 {
    let p = x.rem_euclid(JOINT_SPACING);
    if p < JOINT_LENGTH {
        -JOINT_DEPTH * 0.5 * (1.0 - (2.0 * PI * p / JOINT_LENGTH).cos())
    } else {
        0.0
    }
}

// ---- sensor noise and wheel lines ---------------------------------------------------

/// The key of a record's nuisance generators: its speed, track seed and failure degrees.
pub fn record_key(kmh: f64, seed: i32, d1: f64, d2: f64) -> u64 {
    0x5EED_0000 ^ (seed as u64) << 20 ^ (kmh * 10.0) as u64 ^ ((d1 * 100.0) as u64) << 40 ^ ((d2 * 100.0) as u64) << 48
}

/// Where the wheel is, for its out-of-roundness lines: at a constant speed (m/s), or the
/// distance run at each sample (m); the wheel's diameter (m; 0: no lines).
#[derive(Clone, Copy, Debug)]
pub enum Wheel<'a> {
    Constant { v: f64, diameter: f64 },
    Distance { x: &'a [f64], diameter: f64 },
}

/// Sensor noise of σ `sd` and the wheel's out-of-roundness lines on both channels
/// sampled every `h` s, from the generator of the record's `key`.
pub fn add_noise_and_lines(a1: &mut [f64], a2: &mut [f64], key: u64, sd: f64, h: f64, wheel: Wheel) {
    let mut g = Mix(key);
    let fw = match wheel {
        Wheel::Constant { v, diameter } if diameter > 0.0 => v / (PI * diameter),
        _ => 0.0,
    };
    let lines = fw > 0.0 || matches!(wheel, Wheel::Distance { diameter, .. } if diameter > 0.0);
    for ch in [a1, a2] {
        let phases: Vec<f64> = (0..HARMONICS).map(|_| 2.0 * PI * g.uniform()).collect();
        for (i, y) in ch.iter_mut().enumerate() {
            let mut s = sd * g.gauss();
            if lines {
                for (k, ph) in phases.iter().enumerate() {
                    let k1 = (k + 1) as f64;
                    s += LINE_AMP / k1
                        * match wheel {
                            // The wheel turns x/(πD) times: at 2π·k·x/(πD) = 2k·x/D.
                            Wheel::Distance { x, diameter } => (2.0 * k1 * x[i] / diameter + ph).sin(),
                            // The constant-speed form of before, the same bits.
                            Wheel::Constant { .. } => (2.0 * PI * k1 * fw * (i as f64 * h) + ph).sin(),
                        };
                }
            }
            *y += s;
        }
    }
}

/// Channel i times `gain[i]`.
pub fn apply_gains(a1: &mut [f64], a2: &mut [f64], gain: [f64; 2]) {
    for (ch, g) in [a1, a2].into_iter().zip(gain) {
        if g != 1.0 {
            ch.iter_mut().for_each(|y| *y *= g);
        }
    }
}

// ---- sensor faults ------------------------------------------------------------------

/// What a faulty sensor reads instead of the acceleration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FaultKind {
    /// Its noise floor only ([`DEAD_FLOOR`]).
    Dead,
    /// The last good reading, held.
    Stuck,
    /// Flat at ±[`CLIP_AT`] times the channel's RMS (saturated).
    Clip,
    /// Single samples [`SPIKE_SIZE`] times the RMS off, [`SPIKE_RATE`] per second.
    Spikes,
    /// Noise of [`BURST_SIZE`] times the RMS, [`BURST_ON`] s every [`BURST_EVERY`] s.
    Burst,
    /// A sudden gain change: the reading times the factor.
    Gain(f64),
    /// [`NAN_SHARE`] of the samples NaN.
    NaN,
}

/// A fault of one channel (1: a1, 2: a2) from `start` to `end` (s; ∞: to the end).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorFault {
    pub kind: FaultKind,
    pub channel: usize,
    pub start: f64,
    pub end: f64,
}

/// The names of the kinds, as `KIND` is written (`gainF`: a gain change by F).
pub const FAULT_KINDS: &str = "dead, stuck, clip, spikes, burst, gainF (gain0.5, gain2: the reading times F), nan";

impl fmt::Display for FaultKind {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        match self {
            FaultKind::Dead => write!(f, "dead"),
            FaultKind::Stuck => write!(f, "stuck"),
            FaultKind::Clip => write!(f, "clip"),
            FaultKind::Spikes => write!(f, "spikes"),
            FaultKind::Burst => write!(f, "burst"),
            FaultKind::Gain(g) => write!(f, "gain{g}"),
            FaultKind::NaN => write!(f, "nan"),
        }
    }
}

impl fmt::Display for SensorFault {
    /// `KIND:CHANNEL@START[..END]`, as [`SensorFault::parse`] reads it.
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "{}:{}@{}", self.kind, self.channel, self.start)?;
        if self.end.is_finite() {
            write!(f, "..{}", self.end)?;
        }
        Ok(())
    }
}

impl SensorFault {
    /// Reads `KIND:CHANNEL[@START[..END]]`: KIND one of [`FAULT_KINDS`], CHANNEL 1, 2,
    /// a1 or a2, START s (default [`FAULT_START`]), END s (default: to the end).
    pub fn parse(s: &str) -> Result<SensorFault> {
        let what = || format!("sensor fault {s}");
        let (kind, rest) =
            s.trim().split_once(':').ok_or_else(|| anyhow!("{}: expected KIND:CHANNEL[@START[..END]]", what()))?;
        let (channel, when) = match rest.split_once('@') {
            Some((c, w)) => (c, Some(w)),
            None => (rest, None),
        };
        let kind = match kind.trim().to_ascii_lowercase().as_str() {
            "dead" => FaultKind::Dead,
            "stuck" => FaultKind::Stuck,
            "clip" => FaultKind::Clip,
            "spikes" => FaultKind::Spikes,
            "burst" => FaultKind::Burst,
            "nan" => FaultKind::NaN,
            k => match k.strip_prefix("gain").map(str::parse::<f64>) {
                Some(Ok(g)) if g.is_finite() && g > 0.0 && g != 1.0 => FaultKind::Gain(g),
                _ => bail!("{}: kind {k}: one of {FAULT_KINDS}", what()),
            },
        };
        let channel = match channel.trim().to_ascii_lowercase().as_str() {
            "1" | "a1" => 1,
            "2" | "a2" => 2,
            c => bail!("{}: channel {c}: 1 (a1) or 2 (a2)", what()),
        };
        let time = |t: &str| -> Result<f64> {
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && *x >= 0.0)
                .ok_or_else(|| anyhow!("{}: {t}: a time in s (≥ 0)", what()))
        };
        let (start, end) = match when {
            None => (FAULT_START, f64::INFINITY),
            Some(w) => match w.split_once("..") {
                Some((a, b)) => (time(a)?, time(b)?),
                None => (time(w)?, f64::INFINITY),
            },
        };
        if end <= start {
            bail!("{}: it ends ({end} s) before it starts ({start} s)", what());
        }
        Ok(SensorFault { kind, channel, start, end })
    }

    /// Several faults at once, `+` between them (a table cell's form).
    pub fn parse_list(s: &str) -> Result<Vec<SensorFault>> {
        s.split('+').filter(|x| !x.trim().is_empty()).map(SensorFault::parse).collect()
    }

    /// The table cell of `faults` (`+` between them; empty for none).
    pub fn list_cell(faults: &[SensorFault]) -> String {
        faults.iter().map(|f| f.to_string()).collect::<Vec<_>>().join("+")
    }

    /// What `sensor_fault` says while it is on: 1 a1, 2 a2.
    pub fn code(&self) -> i32 {
        self.channel as i32
    }
}

/// The `sensor_fault` code of `faults` together (0 none, 1, 2, 3 both) and when the
/// first starts.
pub fn expected_sensor_fault(faults: &[SensorFault]) -> (i32, f64) {
    let code = faults.iter().fold(0, |c, f| c | f.code());
    let start = faults.iter().map(|f| f.start).fold(f64::INFINITY, f64::min);
    (code, start)
}

fn rms(x: &[f64]) -> f64 {
    let (s, n) = x.iter().filter(|v| v.is_finite()).fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    if n == 0 {
        0.0
    } else {
        (s / n as f64).sqrt()
    }
}

/// Applies `faults` to the channels (sampled at `fs`), each on a generator of its own
/// (from the record's `key`), so that the other nuisances stay the same.
pub fn apply_faults(a1: &mut [f64], a2: &mut [f64], faults: &[SensorFault], fs: f64, key: u64) {
    let levels = [rms(a1), rms(a2)];
    for (j, f) in faults.iter().enumerate() {
        let ch: &mut [f64] = if f.channel == 1 { a1 } else { a2 };
        let mut g = Mix(key ^ 0xFA17_0000_0000_0000 ^ (j as u64) << 52 ^ (f.channel as u64) << 60);
        apply_fault(ch, f, fs, levels[f.channel - 1], &mut g);
    }
}

/// One fault on one channel of RMS `level`.
fn apply_fault(ch: &mut [f64], f: &SensorFault, fs: f64, level: f64, g: &mut Mix) {
    let n = ch.len();
    let i0 = ((f.start * fs).round() as usize).min(n);
    let i1 = if f.end.is_finite() { ((f.end * fs).round() as usize).min(n) } else { n };
    let held = ch.get(i0.saturating_sub(1)).copied().unwrap_or(0.0);
    let h = 1.0 / fs;
    for (i, y) in ch.iter_mut().enumerate().take(i1).skip(i0) {
        match f.kind {
            FaultKind::Dead => *y = DEAD_FLOOR * g.gauss(),
            FaultKind::Stuck => *y = held,
            FaultKind::Clip => *y = y.clamp(-CLIP_AT * level, CLIP_AT * level),
            FaultKind::Spikes => {
                if g.uniform() < SPIKE_RATE * h {
                    *y += if g.uniform() < 0.5 { -SPIKE_SIZE } else { SPIKE_SIZE } * level;
                }
            }
            FaultKind::Burst => {
                if ((i - i0) as f64 * h) % BURST_EVERY < BURST_ON {
                    *y += BURST_SIZE * level * g.gauss();
                }
            }
            FaultKind::Gain(k) => *y *= k,
            FaultKind::NaN => {
                if g.uniform() < NAN_SHARE {
                    *y = f64::NAN;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// From 150 km/h at +1 m/s²: up to 160 km/h, then braking; the steps run the
    /// distance of that triangle (v0·t1 + t1²/2, then hi·t2 − t2²/2), and the speed
    /// bounces at the top.
    #[test]
    fn the_speed_profile_runs_the_distance_of_its_triangle() {
        let p = SpeedProfile::new(150.0, 1.0);
        let (v0, hi) = (150.0 / 3.6, 160.0 / 3.6);
        let (t1, t2) = (hi - v0, 20.0 - (hi - v0));
        let exact = v0 * t1 + 0.5 * t1 * t1 + hi * t2 - 0.5 * t2 * t2;
        let h = 1.0 / 2048.0;
        let n = 20 * 2048;
        let (v, x) = p.steps(n, h);
        let run = x[n - 1] + v[n - 1] * h;
        assert!((run - exact).abs() < 1e-6, "{run} m, not {exact} m");
        assert!((p.at(t1) - hi).abs() < 1e-12 && (p.at(t1 + 5.0) - (hi - 5.0)).abs() < 1e-9);
        assert!(v.iter().all(|&s| s <= hi + 1e-12 && s >= 80.0 / 3.6 - 1e-12));
        // Braking first from 85 km/h: down to 80, then up; a constant profile is v0.
        let b = SpeedProfile::new(85.0, -0.5);
        let t_low = (85.0 - 80.0) / 3.6 / 0.5;
        assert!((b.at(t_low + 2.0) - (80.0 / 3.6 + 1.0)).abs() < 1e-9);
        let c = SpeedProfile::new(137.0, 0.0);
        assert!(c.is_constant() && c.at(7.0).to_bits() == (137.0f64 / 3.6).to_bits());
        // A start below the band bounces at the start speed.
        assert_eq!(SpeedProfile::new(60.0, -1.0).lo, 60.0 / 3.6);
    }

    #[test]
    fn the_detector_is_told_the_speed_with_its_error() {
        assert_eq!(told_speed(30.0, 0.0).to_bits(), 30.0f64.to_bits());
        assert!((told_speed(30.0, 0.05) - 31.5).abs() < 1e-12);
        assert!((told_speed(30.0, -0.05) - 28.5).abs() < 1e-12);
    }

    /// A dip 1 m long and 2 mm deep every 25 m, nothing between.
    #[test]
    fn rail_joints_dip_every_25_m() {
        assert_eq!(joint_dip(0.0), 0.0);
        assert!((joint_dip(0.5) + 0.002).abs() < 1e-15);
        assert!((joint_dip(25.5) + 0.002).abs() < 1e-15 && (joint_dip(-24.5) + 0.002).abs() < 1e-15);
        assert!(joint_dip(1.0) == 0.0 && joint_dip(12.0) == 0.0 && joint_dip(24.99) == 0.0);
        assert!(joint_dip(50.25) < -0.0009 && joint_dip(50.25) > -0.0011);
    }

    #[test]
    fn a_gain_scales_its_channel_only() {
        let a: Vec<f64> = (0..100).map(|i| (i as f64 * 0.37).sin()).collect();
        let (mut a1, mut a2) = (a.clone(), a.clone());
        apply_gains(&mut a1, &mut a2, [1.1, 1.0]);
        assert!(a1.iter().zip(&a).all(|(x, y)| *x == 1.1 * y));
        assert_eq!(a2, a);
        apply_gains(&mut a1, &mut a2, [1.0, 0.5]);
        assert!(a2.iter().zip(&a).all(|(x, y)| *x == 0.5 * y));
    }

    #[test]
    fn sensor_faults_read_and_write_back() {
        let f = SensorFault::parse("dead:1").unwrap();
        assert_eq!(f, SensorFault { kind: FaultKind::Dead, channel: 1, start: FAULT_START, end: f64::INFINITY });
        let g = SensorFault::parse("Gain0.5:a2@8..16.5").unwrap();
        assert_eq!(g, SensorFault { kind: FaultKind::Gain(0.5), channel: 2, start: 8.0, end: 16.5 });
        assert_eq!(g.to_string(), "gain0.5:2@8..16.5");
        let two = SensorFault::parse_list("gain2:1@3+nan:2").unwrap();
        assert_eq!(two.len(), 2);
        assert_eq!(SensorFault::parse_list(&SensorFault::list_cell(&two)).unwrap(), two);
        assert_eq!(expected_sensor_fault(&two), (3, 3.0));
        assert_eq!(expected_sensor_fault(&[]), (0, f64::INFINITY));
        let e = |s: &str| format!("{:#}", SensorFault::parse(s).unwrap_err());
        assert!(e("dead").contains("KIND:CHANNEL"));
        assert!(e("broken:1").contains("one of dead"));
        assert!(e("gain:1").contains("one of dead") && e("gain1:1").contains("one of dead"));
        assert!(e("dead:3").contains("1 (a1) or 2 (a2)"));
        assert!(e("dead:1@5..2").contains("ends"));
        assert!(e("dead:1@soon").contains("a time in s"));
    }

    /// Each kind acts from its start to its end on its channel: before and after, the
    /// samples are the clean ones; the other channel is untouched.
    #[test]
    fn a_fault_starts_and_ends_where_told() {
        let fs = 100.0;
        let clean: Vec<f64> = (0..1000).map(|i| (i as f64 * 0.21).sin() + 0.3 * (i as f64 * 0.05).cos()).collect();
        let level = rms(&clean);
        for kind in [
            FaultKind::Dead,
            FaultKind::Stuck,
            FaultKind::Clip,
            FaultKind::Spikes,
            FaultKind::Burst,
            FaultKind::Gain(2.0),
            FaultKind::NaN,
        ] {
            let faults = [SensorFault { kind, channel: 2, start: 3.0, end: 7.5 }];
            let (mut a1, mut a2) = (clean.clone(), clean.clone());
            apply_faults(&mut a1, &mut a2, &faults, fs, record_key(100.0, 1, 0.0, 0.0));
            assert_eq!(a1, clean, "{kind}: a1 changed");
            let same = |i: usize| a2[i].to_bits() == clean[i].to_bits();
            assert!((0..300).chain(750..1000).all(same), "{kind}: changed outside 3 s .. 7.5 s");
            let during = &a2[300..750];
            let changed = (300..750).filter(|&i| !same(i)).count();
            match kind {
                FaultKind::Dead => assert!(rms(during) < 2.0 * DEAD_FLOOR && rms(during) > 0.5 * DEAD_FLOOR),
                FaultKind::Stuck => assert!(during.iter().all(|x| x.to_bits() == clean[299].to_bits())),
                FaultKind::Clip => {
                    assert!(during.iter().all(|x| x.abs() <= CLIP_AT * level) && changed > 20, "{changed}")
                }
                FaultKind::Spikes => {
                    // 5 per second over 4.5 s, each SPIKE_SIZE × the RMS off.
                    assert!((8..=40).contains(&changed), "{changed} spikes");
                    assert!((300..750)
                        .filter(|&i| !same(i))
                        .all(|i| ((a2[i] - clean[i]).abs() - SPIKE_SIZE * level).abs() < 1e-9));
                }
                FaultKind::Burst => {
                    // On for 0.5 s every 2 s from the start: 3–3.5, 5–5.5, 7–7.5 s.
                    let on = |i: usize| ((i - 300) as f64 / fs) % BURST_EVERY < BURST_ON;
                    assert!((300..750).all(|i| on(i) != same(i)));
                }
                FaultKind::Gain(k) => assert!((300..750).all(|i| a2[i] == k * clean[i])),
                FaultKind::NaN => {
                    let nan = during.iter().filter(|x| x.is_nan()).count();
                    assert!(nan == changed && (1..=15).contains(&nan), "{nan} NaN");
                }
            }
        }
    }
}
