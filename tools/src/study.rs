//! `bogie study`: the detection study, in process (BogieTrack model + detector library).
//!
//! For every speed × damper condition × track seed it runs the bogie model, adds sensor
//! noise and wheel out-of-roundness lines (13.15 Hz at 137 km/h, i.e. a wheel of 0.92 m
//! diameter, and harmonics), runs the detector with its default parameters, and reports
//! per speed and failure: detection rate, false alarms, correct axle, for our verdict and
//! for the bare method (CCC at τ below a fixed limit).
//!
//! `bogie study --calibrate` computes the healthy reference of the detector (on track
//! seeds the study does not use) and writes `fmu-detector/src/reference.csv`.

use anyhow::{bail, Context, Result};
use fmi2_slave::{Logger, Model, Store};
use fmu_bogie::variables::vr as bvr;
use fmu_detector::reference::{format_row, header};
use fmu_detector::verdict::{Features, RefPoint, DEGREES, N_DEGREES, N_FEATURES};
use fmu_detector::{Config, Detector, Output};
use indicatif::{ProgressBar, ProgressStyle};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

#[derive(clap::Args, Clone, Debug)]
pub struct StudyArgs {
    /// Speeds in km/h (comma separated).
    #[arg(long, value_delimiter = ',', default_value = "80,90,100,110,120,130,140,150,160")]
    pub speeds: Vec<f64>,
    /// Failure degrees (comma separated); each on axle 1 and on axle 2, plus healthy runs.
    #[arg(long, value_delimiter = ',', default_value = "0.3,0.5,0.7,0.9")]
    pub failures: Vec<f64>,
    /// Number of track seeds (1, 2, …).
    #[arg(long, default_value_t = 5)]
    pub seeds: u32,
    /// Record length, s.
    #[arg(long, default_value_t = 24.0)]
    pub duration: f64,
    /// Sample rate, Hz.
    #[arg(long, default_value_t = 2048.0)]
    pub fs: f64,
    /// No sensor noise and no out-of-roundness lines.
    #[arg(long)]
    pub clean: bool,
    /// Filter off (the detector's `filter` parameter).
    #[arg(long)]
    pub no_filter: bool,
    /// Override the detector's threshold / alarm_windows / window.
    #[arg(long)]
    pub threshold: Option<f64>,
    #[arg(long)]
    pub alarm_windows: Option<u32>,
    #[arg(long)]
    pub window: Option<f64>,
    /// Override the detector's wheel_diameter (0: no wheel-line notch).
    #[arg(long)]
    pub wheel_diameter: Option<f64>,
    /// Compute the healthy reference and write fmu-detector/src/reference.csv.
    #[arg(long)]
    pub calibrate: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Also print per-window feature statistics (mean ± sd) per speed and condition.
    #[arg(long)]
    pub features: bool,
}

/// One simulated record.
#[derive(Clone, Copy, Debug)]
pub struct RunSpec {
    pub speed_kmh: f64,
    pub d1: f64,
    pub d2: f64,
    pub seed: i32,
    pub duration: f64,
    pub fs: f64,
    pub nuisance: bool,
}

/// SplitMix64: a small deterministic generator for the nuisance signals.
struct Mix(u64);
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
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

/// Sensor noise (white, σ = 0.1 m/s²) and wheel out-of-roundness lines.
pub const NOISE_SD: f64 = 0.1;
/// Wheel diameter giving the paper's 13.15 Hz at 137 km/h.
pub const WHEEL_DIAMETER: f64 = 0.92;
/// Amplitude of the first out-of-roundness line, m/s²; harmonic k has LINE_AMP/k.
pub const LINE_AMP: f64 = 0.3;
pub const HARMONICS: usize = 9;

/// Simulates the bogie and returns (a1, a2) sampled at `fs` (with nuisance if asked).
pub fn simulate(spec: &RunSpec) -> Result<(Vec<f64>, Vec<f64>)> {
    let log = Logger::silent();
    let mut store = Store::from_start(&fmu_bogie::variables::MODEL);
    let v = spec.speed_kmh / 3.6;
    store.set_real(bvr::V, v);
    store.set_real(bvr::DAMPER1_FAILURE, spec.d1);
    store.set_real(bvr::DAMPER2_FAILURE, spec.d2);
    store.set_integer(bvr::TRACK_SEED, spec.seed);
    let mut m = fmu_bogie::BogieTrack::new(&store, &log).map_err(|e| anyhow::anyhow!("BogieTrack: {e}"))?;
    let n = (spec.duration * spec.fs).round() as usize;
    let h = 1.0 / spec.fs;
    let (mut a1, mut a2) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for i in 0..n {
        m.outputs(&mut store);
        a1.push(store.real(bvr::A_B1));
        a2.push(store.real(bvr::A_B2));
        m.step(&store, i as f64 * h, h, &log).map_err(|e| anyhow::anyhow!("BogieTrack step: {e}"))?;
    }
    if spec.nuisance {
        let mut g = Mix(0x5EED_0000 ^ (spec.seed as u64) << 20 ^ (spec.speed_kmh * 10.0) as u64 ^ ((spec.d1 * 100.0) as u64) << 40 ^ ((spec.d2 * 100.0) as u64) << 48);
        let fw = v / (std::f64::consts::PI * WHEEL_DIAMETER);
        for ch in [&mut a1, &mut a2] {
            let phases: Vec<f64> = (0..HARMONICS).map(|_| 2.0 * std::f64::consts::PI * g.uniform()).collect();
            for (i, x) in ch.iter_mut().enumerate() {
                let t = i as f64 * h;
                let mut s = NOISE_SD * g.gauss();
                for (k, ph) in phases.iter().enumerate() {
                    let k1 = (k + 1) as f64;
                    s += LINE_AMP / k1 * (2.0 * std::f64::consts::PI * k1 * fw * t + ph).sin();
                }
                *x += s;
            }
        }
    }
    Ok((a1, a2))
}

/// Runs the detector over a record at constant speed; returns the output after every
/// valid window.
pub fn detect(cfg: Config, fs: f64, a1: &[f64], a2: &[f64], v: f64) -> Result<Vec<Output>> {
    let mut d = Detector::new(cfg, fs).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut out = Vec::new();
    for (&x, &y) in a1.iter().zip(a2) {
        if d.push(x, y, v) && d.out.valid {
            out.push(d.out);
        }
    }
    Ok(out)
}

fn parallel<T: Send + Sync, R: Send>(jobs: Vec<T>, threads: usize, f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let pb = ProgressBar::new(jobs.len() as u64);
    pb.set_style(ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} elapsed, ETA {eta}").unwrap());
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<R>>> = Mutex::new((0..jobs.len()).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..threads.max(1) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= jobs.len() {
                    break;
                }
                let r = f(&jobs[i]);
                results.lock().unwrap()[i] = Some(r);
                pb.inc(1);
            });
        }
    });
    pb.finish_and_clear();
    results.into_inner().unwrap().into_iter().map(|r| r.unwrap()).collect()
}

fn threads(args: &StudyArgs) -> usize {
    args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1))
}

fn config(args: &StudyArgs) -> Config {
    let mut c = Config::default();
    c.filter = !args.no_filter;
    if let Some(t) = args.threshold {
        c.threshold = t;
    }
    if let Some(a) = args.alarm_windows {
        c.alarm_windows = a;
    }
    if let Some(w) = args.window {
        c.window = w;
    }
    if let Some(w) = args.wheel_diameter {
        c.wheel_diameter = w;
    }
    c
}

pub fn run(args: &StudyArgs) -> Result<()> {
    if args.calibrate {
        return calibrate(args);
    }
    if args.seeds == 0 || args.speeds.is_empty() {
        bail!("need at least one speed and one seed");
    }
    let cfg = config(args);
    let mut conditions = vec![(0u8, 0.0)];
    for &d in &args.failures {
        conditions.push((1, d));
        conditions.push((2, d));
    }
    let mut jobs = Vec::new();
    for &s in &args.speeds {
        for &(axle, d) in &conditions {
            for seed in 1..=args.seeds as i32 {
                jobs.push((s, axle, d, seed));
            }
        }
    }
    let fs = args.fs;
    let t0 = std::time::Instant::now();
    let results = parallel(jobs.clone(), threads(args), |&(s, axle, d, seed)| -> Result<Vec<Output>> {
        let spec = RunSpec {
            speed_kmh: s,
            d1: if axle == 1 { d } else { 0.0 },
            d2: if axle == 2 { d } else { 0.0 },
            seed,
            duration: args.duration,
            fs,
            nuisance: !args.clean,
        };
        let (a1, a2) = simulate(&spec)?;
        detect(cfg, fs, &a1, &a2, s / 3.6)
    });
    println!(
        "bogie study: {} runs of {} s at {} Hz ({}), seeds 1..={}, detector: window {} s, update {} s, filter {} (notch D = {} m), threshold {}, alarm_windows {}, bare limit {}; {:.1} s",
        jobs.len(),
        args.duration,
        fs,
        if args.clean { "clean signals" } else { "with sensor noise and out-of-roundness lines" },
        args.seeds,
        cfg.window,
        cfg.update_interval,
        cfg.filter,
        cfg.wheel_diameter,
        cfg.threshold,
        cfg.alarm_windows,
        cfg.bare_limit,
        t0.elapsed().as_secs_f64()
    );
    println!("detected = fault at the end of the run; axle = suspect_axle right (ours); false alarm = fault at any window of a healthy run");
    println!();
    println!("| speed km/h | condition | ours: detected | ours: right axle | ours: false alarms | bare: detected | bare: false alarms | mean CCC | mean score1 / score2 | score: healthy max / failed min at end |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let mut fails_target = 0;
    for &s in &args.speeds {
        for &(axle, d) in &conditions {
            let rs: Vec<&Vec<Output>> = jobs
                .iter()
                .zip(&results)
                .filter(|((js, ja, jd, _), _)| *js == s && *ja == axle && *jd == d)
                .map(|(_, r)| r.as_ref().map_err(|e| anyhow::anyhow!("{e}")))
                .collect::<Result<_>>()?;
            let n = rs.len();
            let last = |r: &Vec<Output>| r.last().copied();
            let det = rs.iter().filter(|r| last(r).is_some_and(|o| o.verdict.fault)).count();
            let right = rs.iter().filter(|r| last(r).is_some_and(|o| o.verdict.fault && o.verdict.suspect_axle == axle as i32)).count();
            let fa = rs.iter().filter(|r| r.iter().any(|o| o.verdict.fault)).count();
            let bdet = rs.iter().filter(|r| last(r).is_some_and(|o| o.verdict.fault_bare)).count();
            let bfa = rs.iter().filter(|r| r.iter().any(|o| o.verdict.fault_bare)).count();
            let all: Vec<&Output> = rs.iter().flat_map(|r| r.iter()).collect();
            let mean = |f: &dyn Fn(&Output) -> f64| all.iter().map(|o| f(o)).sum::<f64>() / all.len().max(1) as f64;
            let cond = if axle == 0 { "healthy".to_string() } else { format!("axle {axle} {:.0} %", d * 100.0) };
            let (ours_det, ours_axle, ours_fa, bare_det, bare_fa) = if axle == 0 {
                ("–".to_string(), "–".to_string(), format!("{fa}/{n}"), "–".to_string(), format!("{bfa}/{n}"))
            } else {
                (format!("{det}/{n}"), format!("{right}/{n}"), "–".into(), format!("{bdet}/{n}"), "–".into())
            };
            if (axle == 0 && fa > 0) || (axle != 0 && d >= 0.5 - 1e-9 && right < n) {
                fails_target += 1;
            }
            let sc = |o: &Output| o.verdict.score1.max(o.verdict.score2);
            let extreme = if axle == 0 {
                all.iter().map(|o| sc(o)).fold(f64::NEG_INFINITY, f64::max)
            } else {
                rs.iter().filter_map(|r| last(r)).map(|o| sc(&o)).fold(f64::INFINITY, f64::min)
            };
            println!(
                "| {s} | {cond} | {ours_det} | {ours_axle} | {ours_fa} | {bare_det} | {bare_fa} | {:.3} | {:.1} / {:.1} | {extreme:.1} |",
                mean(&|o| o.eval.ccc),
                mean(&|o| o.verdict.score1),
                mean(&|o| o.verdict.score2)
            );
            if args.features {
                let fm: Vec<String> = (0..N_FEATURES)
                    .map(|i| {
                        let m = mean(&|o| o.features[i]);
                        let sd = (mean(&|o| (o.features[i] - m).powi(2))).sqrt();
                        format!("{m:.4}±{sd:.4}")
                    })
                    .collect();
                println!("|   | features | {} | | | | | | |", fm.join(" "));
            }
        }
    }
    println!();
    if fails_target == 0 {
        println!("target met: no false alarm on healthy runs; every failure >= 50 % detected with the right axle");
    } else {
        println!("target NOT met in {fails_target} rows (false alarms, or failures >= 50 % missed / wrong axle)");
    }
    Ok(())
}

/// Calibration speeds, km/h (wider than the study's 80–160 so interpolation covers it).
pub const CAL_SPEEDS: [f64; 14] = [60.0, 70.0, 80.0, 90.0, 100.0, 110.0, 120.0, 130.0, 140.0, 150.0, 160.0, 170.0, 180.0, 190.0];
/// Calibration track seeds (the study uses 1, 2, …).
pub const CAL_SEEDS: std::ops::RangeInclusive<i32> = 101..=116;
/// Windows ending before this time are not used (fade-in of the track).
pub const CAL_SKIP: f64 = 9.0;

fn calibrate(args: &StudyArgs) -> Result<()> {
    let fs = args.fs;
    let base = config(args);
    let mut jobs = Vec::new();
    for filtered in [true, false] {
        for &s in &CAL_SPEEDS {
            // Condition 0: healthy; 1 + k: axle 1 at DEGREES[k]; 1 + N + k: axle 2.
            for cond in 0..=(2 * N_DEGREES) as u8 {
                for seed in CAL_SEEDS {
                    jobs.push((filtered, s, cond, seed));
                }
            }
        }
    }
    let duration = args.duration.max(30.0);
    let results = parallel(jobs.clone(), threads(args), |&(filtered, s, cond, seed)| -> Result<Vec<Features>> {
        let c = cond as usize;
        let spec = RunSpec {
            speed_kmh: s,
            d1: if (1..=N_DEGREES).contains(&c) { DEGREES[c - 1] } else { 0.0 },
            d2: if c > N_DEGREES { DEGREES[c - 1 - N_DEGREES] } else { 0.0 },
            seed,
            duration,
            fs,
            // The filtered reference sees what measured signals have; the unfiltered
            // one is for clean (simulated) signals.
            nuisance: filtered,
        };
        let (a1, a2) = simulate(&spec)?;
        let mut cfg = base;
        cfg.filter = filtered;
        // Scores are not needed here: no reference.
        let mut d = Detector::with_reference(cfg, fs, None).map_err(|e| anyhow::anyhow!("{e}"))?;
        let mut f = Vec::new();
        for (&x, &y) in a1.iter().zip(&a2) {
            if d.push(x, y, s / 3.6) && d.out.valid && d.out.window_end >= CAL_SKIP {
                f.push(d.out.features);
            }
        }
        Ok(f)
    });
    let mut text = String::new();
    text += "# Healthy reference of the CccDetector: generated by `bogie study --calibrate`; do not edit.\n";
    text += &format!(
        "# BogieTrack defaults, seeds {}..={}, {duration} s at {fs} Hz, windows ending after {CAL_SKIP} s, window {} s every {} s,\n",
        CAL_SEEDS.start(),
        CAL_SEEDS.end(),
        base.window,
        base.update_interval
    );
    text += &format!(
        "# filter_order {}, lambda {}–{} m, wheel notch D = {} m; filter=1 rows with sensor noise (sd {NOISE_SD} m/s2) and out-of-roundness lines ({LINE_AMP}/k m/s2, k = 1..{HARMONICS}, wheel {WHEEL_DIAMETER} m); failure directions from d = {DEGREES:?}.\n",
        base.filter_order, base.lambda_min, base.lambda_max, base.wheel_diameter
    );
    text += &header();
    text += "\n";
    for filtered in [true, false] {
        for &s in &CAL_SPEEDS {
            let pick = |axle: u8| -> Result<Vec<Features>> {
                let mut v = Vec::new();
                for ((jf, js, ja, _), r) in jobs.iter().zip(&results) {
                    if *jf == filtered && *js == s && *ja == axle {
                        v.extend(r.as_ref().map_err(|e| anyhow::anyhow!("{e}"))?.iter().copied());
                    }
                }
                Ok(v)
            };
            let h = pick(0)?;
            if h.len() < 10 {
                bail!("calibration at {s} km/h: only {} healthy windows", h.len());
            }
            let mean = |v: &[Features]| {
                let mut m = [0.0; N_FEATURES];
                for x in v {
                    for i in 0..N_FEATURES {
                        m[i] += x[i] / v.len() as f64;
                    }
                }
                m
            };
            let mu = mean(&h);
            let mut cov = [[0.0; N_FEATURES]; N_FEATURES];
            for x in &h {
                for i in 0..N_FEATURES {
                    for j in 0..N_FEATURES {
                        cov[i][j] += (x[i] - mu[i]) * (x[j] - mu[j]) / (h.len() - 1) as f64;
                    }
                }
            }
            // A floor on the variances keeps Σ positive definite.
            for i in 0..N_FEATURES {
                cov[i][i] += 1e-10 + 1e-3 * cov[i][i];
            }
            let mut dir = [[[0.0; N_FEATURES]; N_DEGREES]; 2];
            for axle in 0..2 {
                for k in 0..N_DEGREES {
                    let m = mean(&pick((1 + axle * N_DEGREES + k) as u8)?);
                    for i in 0..N_FEATURES {
                        dir[axle][k][i] = m[i] - mu[i];
                    }
                }
            }
            let p = RefPoint { mean: mu, cov, dir };
            text += &format_row(filtered, s, base.window, &p);
            text += "\n";
        }
    }
    let path = crate::pack::workspace_root().join("fmu-detector/src/reference.csv");
    std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
    println!("wrote {} ({} runs); rebuild to compile it into the detector", path.display(), jobs.len());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small study: one speed, one seed, the default detector (built-in reference),
    /// with nuisance: no false alarm, both failures found with the right axle, and the
    /// bare method blind to the axle-1 failure at this speed.
    #[test]
    fn default_detector_on_the_model_at_137_kmh() {
        let cfg = Config::default();
        let run = |d1: f64, d2: f64| {
            let spec = RunSpec { speed_kmh: 137.0, d1, d2, seed: 3, duration: 20.0, fs: 2048.0, nuisance: true };
            let (a1, a2) = simulate(&spec).unwrap();
            detect(cfg, 2048.0, &a1, &a2, 137.0 / 3.6).unwrap()
        };
        let healthy = run(0.0, 0.0);
        assert!(healthy.len() > 10);
        assert!(healthy.iter().all(|o| !o.verdict.fault), "false alarm");
        for (axle, (d1, d2)) in [(1, (0.5, 0.0)), (2, (0.0, 0.5))] {
            let o = *run(d1, d2).last().unwrap();
            assert!(o.verdict.fault && o.verdict.suspect_axle == axle, "axle {axle}: {:?}", o.verdict);
            if axle == 1 {
                assert!(!o.verdict.fault_bare, "the bare method was expected to miss it");
            }
        }
    }
}
