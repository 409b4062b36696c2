//! Calibration: a reference file for the user's own vehicle and track.
//!
//! **From the model** (`bogie calibrate [--set bogie.NAME=VALUE]... [--ssv FILE]
//! --out FILE`): BogieTrack with those parameters, healthy and with failed dampers
//! (axle 1, axle 2, both; several degrees), on track seeds the study does not use,
//! with sensor noise and wheel lines as measured signals have; the healthy statistics
//! and the mean failure shifts per speed.
//!
//! **From healthy recordings** (`bogie calibrate --healthy REC.csv... --out FILE`):
//! the healthy statistics from the data, by 10 km/h speed bin (each bin needs
//! [`MIN_INDEPENDENT`] independent windows, else it is refused with how much more is
//! needed). The failure signatures come from the model when vehicle parameters are
//! given too (`--set bogie.…` or `--ssv`: the shifts the model predicts at each
//! speed), else the reference uses the vehicle-independent rule.

use crate::in_process::simulate;
use crate::recording::{read_recording_columns, Columns};
use crate::run_spec::RunSpec;
use crate::setup::Setup;
use anyhow::{anyhow, bail, Result};
use detector_core::learn::{reference_from_rows, Bins, Moments, MIN_INDEPENDENT};
use detector_core::reference::{made_for, Failure, File, Reference, Row, Signatures, Source, FORMAT, VERSION};
use detector_core::verdict::{Features, N_FEATURES};
use detector_core::{Config, Detector};
use std::path::PathBuf;
use sweep_engine::pool::{parallel, threads};

/// What a calibration runs (`bogie calibrate`'s options, where each is described).
#[derive(Clone, Debug)]
pub struct Options {
    /// Speeds of the reference rows, km/h.
    pub speeds: Vec<f64>,
    /// Failure degrees of the signature grid, ascending in (0, 1].
    pub degrees: Vec<f64>,
    /// Healthy track seeds per speed, and the first one.
    pub seeds: u32,
    pub first_seed: i32,
    /// Length (s) and rate (Hz) of the simulated records; `clean`: no nuisance.
    pub duration: f64,
    pub fs: f64,
    pub clean: bool,
    /// Healthy recordings instead of the model's healthy runs, their column names,
    /// constant speed (km/h) and units (m/s2 or g).
    pub healthy: Vec<PathBuf>,
    pub columns: String,
    pub speed: Option<f64>,
    pub units: String,
    /// With recordings: "model" or "rule" signatures (default: model if the setup
    /// names a vehicle).
    pub signatures: Option<String>,
    /// The model's runs (healthy and failed) on jointed track.
    pub joints: bool,
    /// Leave out speed bins with too little data instead of refusing.
    pub skip_short: bool,
    /// Worker threads (default: all cores).
    pub jobs: Option<usize>,
}

/// The failure conditions on the grid of `degrees`: (class 1, 2 or 3, d1, d2), axle 1
/// alone, axle 2 alone, then both.
pub fn failures(degrees: &[f64]) -> Vec<(u8, f64, f64)> {
    let mut f = Vec::new();
    for &d in degrees {
        f.push((1, d, 0.0));
    }
    for &d in degrees {
        f.push((2, 0.0, d));
    }
    for &a in degrees {
        for &b in degrees {
            f.push((3, a, b));
        }
    }
    f
}

fn check_degrees(d: &[f64]) -> Result<()> {
    if d.is_empty() || d.len() > detector_core::verdict::MAX_DEGREES {
        bail!("--degrees: 1 to {} degrees", detector_core::verdict::MAX_DEGREES);
    }
    if !d.iter().all(|x| *x > 0.0 && *x <= 1.0) || d.windows(2).any(|w| !(w[1] > w[0])) {
        bail!("--degrees {d:?}: ascending, each in (0, 1]");
    }
    Ok(())
}

/// Length of the failure runs, s.
pub const FAILURE_DURATION: f64 = 20.0;

/// Windows ending before this time are not used (the track's fade-in).
pub const SKIP: f64 = 9.0;

/// The reference of a calibration: from the model of `setup`, or from the healthy
/// recordings of `a` (with signatures from the model or the rule).
pub fn calibrate(a: &Options, setup: &Setup) -> Result<Reference> {
    let cfg = setup.detector_config()?;
    if a.healthy.is_empty() {
        from_model(a, setup, cfg)
    } else {
        from_recordings(a, setup, cfg)
    }
}

/// Features of every valid window ending after [`SKIP`] of one simulated record.
fn windows(setup: &Setup, cfg: Config, spec: &RunSpec) -> Result<Vec<Features>> {
    let s = simulate(setup, spec)?;
    let mut d = Detector::new(cfg, spec.fs, None).map_err(|e| anyhow!("{e}"))?;
    let mut f = Vec::new();
    for ((&x, &y), &v) in s.a1.iter().zip(&s.a2).zip(&s.v) {
        if d.push(x, y, v) && d.out.valid && d.out.window_end >= SKIP {
            f.push(d.out.features);
        }
    }
    Ok(f)
}

fn mean(v: &[Features]) -> Features {
    let mut m = Moments::default();
    v.iter().for_each(|x| m.add(x));
    m.mean
}

fn check_speeds(speeds: &[f64]) -> Result<()> {
    if speeds.is_empty() {
        bail!("--speeds: at least one speed");
    }
    for w in speeds.windows(2) {
        if !(w[1] > w[0]) {
            bail!("--speeds must increase ({} then {})", w[0], w[1]);
        }
    }
    if !speeds.iter().all(|s| s.is_finite() && *s > 0.0) {
        bail!("--speeds: positive speeds in km/h");
    }
    Ok(())
}

/// Half widths of rows at `speeds`: half the spacing to the neighbours (the ends
/// mirror their inner side).
fn half_widths(speeds: &[f64]) -> Vec<f64> {
    let n = speeds.len();
    (0..n)
        .map(|i| {
            let left = if i > 0 {
                speeds[i] - speeds[i - 1]
            } else if n > 1 {
                speeds[1] - speeds[0]
            } else {
                10.0
            };
            let right = if i + 1 < n { speeds[i + 1] - speeds[i] } else { left };
            0.5 * left.min(right)
        })
        .collect()
}

/// Simulated windows per speed: healthy (seeds `seeds`) and each failure of
/// [`failures`] (fewer seeds, the first ones of the healthy runs: only their mean
/// shift is used). Per speed, per seed.
struct Simulated {
    /// healthy[speed][seed]: the windows of that record.
    healthy: Vec<Vec<Vec<Features>>>,
    /// failed[speed][failure][seed], seeds 0 .. fail_seeds.
    failed: Vec<Vec<Vec<Vec<Features>>>>,
    healthy_seeds: u32,
}

impl Simulated {
    /// All healthy windows at speed index `s`.
    fn healthy_windows(&self, s: usize) -> Vec<Features> {
        self.healthy[s].iter().flatten().copied().collect()
    }
}

fn simulate_all(a: &Options, setup: &Setup, cfg: Config, speeds: &[f64], with_healthy: bool) -> Result<Simulated> {
    if a.seeds == 0 {
        bail!("--seeds: at least 1");
    }
    if a.duration < SKIP + cfg.window + 1.0 {
        bail!("--duration {} s: at least {} s (windows count after {SKIP} s)", a.duration, SKIP + cfg.window + 1.0);
    }
    let fail_seeds = (a.seeds / 5).max(3) as usize;
    let healthy_seeds = if with_healthy { a.seeds as usize } else { fail_seeds };
    check_degrees(&a.degrees)?;
    let fl = failures(&a.degrees);
    let mut jobs = Vec::new();
    for (s, &kmh) in speeds.iter().enumerate() {
        for k in 0..healthy_seeds {
            jobs.push((s, kmh, usize::MAX, k));
        }
        for c in 0..fl.len() {
            for k in 0..fail_seeds {
                jobs.push((s, kmh, c, k));
            }
        }
    }
    let res = parallel(jobs.clone(), threads(a.jobs), "simulated runs", |&(_, kmh, c, k)| {
        let (d1, d2) = if c == usize::MAX { (0.0, 0.0) } else { (fl[c].1, fl[c].2) };
        // Failure runs only give a mean shift, paired with the healthy run of the same
        // track: shorter records do.
        let duration =
            if c == usize::MAX { a.duration } else { a.duration.min(FAILURE_DURATION.max(SKIP + cfg.window + 3.0)) };
        let spec = RunSpec {
            speed_kmh: kmh,
            d1,
            d2,
            seed: a.first_seed + k as i32,
            duration,
            fs: a.fs,
            nuisance: !a.clean,
            joints: a.joints,
            ..RunSpec::default()
        };
        windows(setup, cfg, &spec)
    });
    let mut healthy = vec![vec![Vec::new(); healthy_seeds]; speeds.len()];
    let mut failed = vec![vec![vec![Vec::new(); fail_seeds]; fl.len()]; speeds.len()];
    for ((s, _, c, k), r) in jobs.iter().zip(res) {
        let r = r?;
        if *c == usize::MAX {
            healthy[*s][*k] = r;
        } else {
            failed[*s][*c][*k] = r;
        }
    }
    Ok(Simulated { healthy, failed, healthy_seeds: healthy_seeds as u32 })
}

/// The failure signatures at speed index `s`: for each failure, the mean over its
/// seeds of (failed − healthy) on the same track (paired: the track's own variation
/// cancels, so a few seeds give a precise shift).
fn signatures(sim: &Simulated, s: usize, degrees: &[f64]) -> Vec<Failure> {
    failures(degrees)
        .into_iter()
        .enumerate()
        .map(|(c, (axle, d1, d2))| {
            let runs = &sim.failed[s][c];
            let mut shift = [0.0; N_FEATURES];
            for (k, f) in runs.iter().enumerate() {
                // The healthy windows of the same span of the same track.
                let h = &sim.healthy[s][k][..f.len().min(sim.healthy[s][k].len())];
                let (mf, mh) = (mean(f), mean(h));
                for i in 0..N_FEATURES {
                    shift[i] += (mf[i] - mh[i]) / runs.len() as f64;
                }
            }
            Failure { axle, degrees: [d1, d2], shift }
        })
        .collect()
}

/// Every BogieTrack parameter of the setup (defaults included), for `[vehicle]`.
fn vehicle_table(setup: &Setup) -> std::collections::BTreeMap<String, f64> {
    let store = setup.bogie_store();
    let mut t = std::collections::BTreeMap::new();
    for v in
        bogie_core::variables::MODEL.variables.iter().filter(|v| v.causality == model_description::Causality::Parameter)
    {
        let x = match v.ty {
            model_description::VarType::Real => store.real(v.value_reference),
            model_description::VarType::Integer => store.integer(v.value_reference) as f64,
            model_description::VarType::Boolean => store.boolean(v.value_reference) as u8 as f64,
            model_description::VarType::String => continue,
        };
        if !v.name.starts_with("damper") && v.name != "track.seed" {
            t.insert(v.name.to_string(), x);
        }
    }
    t
}

fn from_model(a: &Options, setup: &Setup, cfg: Config) -> Result<Reference> {
    check_speeds(&a.speeds)?;
    let sim = simulate_all(a, setup, cfg, &a.speeds, true)?;
    let hw = half_widths(&a.speeds);
    let hop = cfg.update_interval;
    let usable = a.duration - SKIP;
    let mut rows = Vec::new();
    for (s, &kmh) in a.speeds.iter().enumerate() {
        let h = sim.healthy_windows(s);
        if h.len() < 10 {
            bail!(
                "calibration at {kmh} km/h: only {} healthy windows (is the speed above detector.v_min = {} m/s?)",
                h.len(),
                cfg.v_min
            );
        }
        let mut m = Moments::default();
        h.iter().for_each(|x| m.add(x));
        let independent = sim.healthy_seeds as f64 * (usable / cfg.window).max(hop / cfg.window);
        let mut row: Row = m.row(kmh, hw[s], independent);
        row.failures = signatures(&sim, s, &a.degrees);
        rows.push(row);
    }
    let lo = a.speeds[0] - hw[0];
    let hi = a.speeds[a.speeds.len() - 1] + hw[hw.len() - 1];
    let file = File {
        format: FORMAT.into(),
        version: VERSION,
        source: Source::Model,
        signatures: Signatures::Model,
        note: format!(
            "bogie calibrate: BogieTrack ({}), healthy seeds {}..={}, failures on both axles at every pair of degrees 0 and {:?} on seeds {}..={}, {} s at {} Hz, windows ending after {SKIP} s, {}",
            setup.describe(),
            a.first_seed,
            a.first_seed + a.seeds as i32 - 1,
            a.degrees,
            a.first_seed,
            a.first_seed + (a.seeds / 5).max(3) as i32 - 1,
            a.duration,
            a.fs,
            if a.clean { "clean signals" } else { "with sensor noise (0.1 m/s2) and wheel lines (0.3/k m/s2, k = 1..9)" }
        ),
        made_for: made_for(&cfg, a.fs, [lo, hi]),
        vehicle: vehicle_table(setup),
        speed: rows,
    };
    Reference::from_file(file).map_err(|e| anyhow!("the calibrated reference is not valid: {e}"))
}

fn from_recordings(a: &Options, setup: &Setup, cfg: Config) -> Result<Reference> {
    let cols = Columns::parse(&a.columns)?;
    let units_g = match a.units.to_ascii_lowercase().as_str() {
        "m/s2" | "m/s^2" | "m/s²" => false,
        "g" => true,
        u => bail!("--units {u}: use m/s2 or g"),
    };
    let mut bins = Bins::default();
    let mut fs_all = None;
    let mut hop = cfg.update_interval;
    for path in &a.healthy {
        let rec = read_recording_columns(path, &cols, units_g, true)?;
        let name = path.display().to_string();
        let speeds: Vec<f64> = match (a.speed, &rec.v) {
            (Some(kmh), _) => vec![kmh / 3.6; rec.time.len()],
            (None, Some(v)) => v.clone(),
            (None, None) => bail!(
                "{name}: no speed column {}: give --speed KMH or --columns with a fourth name",
                cols.v.as_deref().unwrap_or("V")
            ),
        };
        match fs_all {
            None => fs_all = Some(rec.fs),
            Some(f) if (f - rec.fs).abs() > 1e-6 * f => bail!(
                "{name}: sampled at {:.3} Hz, the first recording at {f:.3} Hz: give recordings of one rate",
                rec.fs
            ),
            _ => {}
        }
        let mut d = Detector::new(cfg, rec.fs, None).map_err(|e| anyhow!("{name}: {e}"))?;
        hop = d.sizes().2 as f64 / rec.fs;
        let mut n = 0;
        for i in 0..rec.time.len() {
            if d.push(rec.a1[i], rec.a2[i], speeds[i]) && d.out.valid {
                bins.add(speeds[i], &d.out.features);
                n += 1;
            }
        }
        if n == 0 {
            bail!(
                "{name}: no valid window (shorter than a window of {} s, or slower than v_min = {:.0} km/h throughout)",
                cfg.window,
                cfg.v_min * 3.6
            );
        }
    }
    let fs = fs_all.ok_or_else(|| anyhow!("--healthy: no recording"))?;
    let (rows, short) = bins.rows(hop, cfg.window);
    if !short.is_empty() && (!a.skip_short || rows.is_empty()) {
        let s: Vec<String> = short
            .iter()
            .map(|s| {
                format!("{:.0} km/h: {:.0} s of windows, needs {:.0} s more", s.kmh, s.have_s, s.need_s - s.have_s)
            })
            .collect();
        bail!(
            "too little healthy data per speed bin (each 10 km/h bin needs {MIN_INDEPENDENT} independent windows, {:.0} s at window = {} s): {}{}",
            MIN_INDEPENDENT * cfg.window,
            cfg.window,
            s.join("; "),
            if rows.is_empty() { String::new() } else { " (or pass --skip-short to leave these bins out)".into() }
        );
    }
    let names: Vec<String> = a.healthy.iter().map(|p| p.display().to_string()).collect();
    let note = format!("bogie calibrate --healthy {}", names.join(" "));
    let vehicle_given = !setup.bogie.is_empty();
    let model = match a.signatures.as_deref() {
        None => vehicle_given,
        Some("model") => true,
        Some("rule") => false,
        Some(x) => bail!("--signatures {x}: model or rule"),
    };
    if model {
        // Signatures from the model of the vehicle at the rows' speeds: failure mean
        // minus healthy mean of the model, added to the measured healthy rows.
        let speeds: Vec<f64> = rows.iter().map(|r| r.kmh).collect();
        let sim = simulate_all(a, setup, cfg, &speeds, false)?;
        let mut rows = rows;
        for (s, r) in rows.iter_mut().enumerate() {
            r.failures = signatures(&sim, s, &a.degrees);
        }
        let mut file = File {
            format: FORMAT.into(),
            version: VERSION,
            source: Source::Measured,
            signatures: Signatures::Model,
            note: format!("{note}; failure signatures from BogieTrack ({})", setup.describe()),
            made_for: made_for(&cfg, fs, [0.0, 1.0]),
            vehicle: vehicle_table(setup),
            speed: rows,
        };
        let lo = file.speed.first().map_or(0.0, |r| r.kmh - r.half_width_kmh);
        let hi = file.speed.last().map_or(0.0, |r| r.kmh + r.half_width_kmh);
        file.made_for.speed_range_kmh = [lo, hi];
        return Reference::from_file(file).map_err(|e| anyhow!(e));
    }
    let (r, _) = reference_from_rows(rows, &cfg, fs, Source::Measured, None, &note).map_err(|e| anyhow!(e))?;
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_widths_split_the_spacing() {
        assert_eq!(half_widths(&[60.0, 70.0, 90.0]), vec![5.0, 5.0, 10.0]);
        assert_eq!(half_widths(&[100.0]), vec![5.0]);
    }
}
