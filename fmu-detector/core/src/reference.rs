//! The detector's reference: what a healthy bogie looks like, by speed, and how each
//! kind of damper failure moves it. Data, not code: a versioned TOML file that
//! `CccDetector.fmu` reads at initialisation (its own in `resources/`, or the file of
//! the `reference` parameter), written by `bogie calibrate` (from the BogieTrack model
//! with the user's vehicle parameters, or from healthy recordings) and by the
//! detector's own learning phase (`learn_time`).
//!
//! # The file (format version 2)
//!
//! ```toml
//! format = "CccDetector reference"
//! version = 2
//! source = "model"          # model | measured | learned
//! signatures = "model"      # model: failure shifts per speed below; rule: none (see crate::verdict)
//! note = "free text"
//!
//! [made_for]                # the detector parameters it is valid for
//! wheelbase = 2.5           # m
//! lambda_min = 3.0          # m
//! lambda_max = 120.0        # m
//! filter = true
//! filter_order = 4
//! wheel_diameter = 0.92     # m (informative: a different notch is a warning, not an error)
//! window = 8.0              # s
//! update_interval = 0.5     # s (informative)
//! grid_rate = 2048.0        # Hz (informative)
//! speed_range_kmh = [55.0, 195.0]
//!
//! [vehicle]                 # optional: the model parameters (source = "model")
//! m_b = 2400.0
//!
//! [[speed]]                 # one row per speed, ascending, covering kmh ± half_width_kmh
//! kmh = 60.0
//! half_width_kmh = 5.0
//! windows = 672             # healthy windows the statistics come from
//! independent = 42.0        # of which independent (recorded time / window)
//! mean = [0.94, ...]        # the N_FEATURES features of crate::verdict
//! cov = [[...], ...]        # their sample covariance (symmetric, positive definite)
//! failures = [ { axle = 1, degrees = [0.5, 0.0], shift = [...] }, ... ]
//! ```
//!
//! `axle` is 1, 2 or 3 (both); `degrees` the failure degrees d₁, d₂ the shift was made
//! with; `shift` the mean feature change from the healthy mean. Every row has the same
//! list of failures (or none, with `signatures = "rule"`).
//!
//! Between two rows whose speed ranges touch, everything is linear in speed; a speed
//! outside every row's range has no reference (the detector then gives no verdict).
//! The covariance the scores use is `cov · (1 + 1/independent)`: the healthy mean is
//! itself an estimate.
//!
//! [`Reference::parse`] checks all of it and names the line of every problem;
//! [`Reference::check_fits`] compares `made_for` with a detector's parameters.

use crate::verdict::{Features, MAX_DEGREES, N_FEATURES};

/// The shipped reference (filter on), in the FMU's `resources/`.
pub const SHIPPED: &str = "reference.toml";
/// The shipped reference for `filter = false`.
pub const SHIPPED_FILTER_OFF: &str = "reference-filter-off.toml";

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The `format` value of every reference file.
pub const FORMAT: &str = "CccDetector reference";
/// The format version this detector reads and writes.
pub const VERSION: u32 = 2;

/// Where a reference comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// Simulated with the BogieTrack model (`bogie calibrate --set …`).
    Model,
    /// Healthy recordings of the vehicle (`bogie calibrate --healthy …`).
    Measured,
    /// The detector's own learning phase (`learn_time`).
    Learned,
}

/// How failures are recognised.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Signatures {
    /// Per speed, the mean feature shift of simulated failures (axle 1, axle 2, both).
    Model,
    /// No failure data: the vehicle-independent rule of [`crate::verdict`].
    Rule,
}

/// The detector parameters a reference is valid for.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MadeFor {
    pub wheelbase: f64,
    pub lambda_min: f64,
    pub lambda_max: f64,
    pub filter: bool,
    pub filter_order: u32,
    pub wheel_diameter: f64,
    pub window: f64,
    pub update_interval: f64,
    pub grid_rate: f64,
    pub speed_range_kmh: [f64; 2],
}

/// One failure signature of a speed row, as in the file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Failure {
    /// 1, 2, or 3 (both axles).
    pub axle: u8,
    /// The failure degrees (d₁, d₂) it was simulated with.
    pub degrees: [f64; 2],
    /// Mean feature shift from the healthy mean.
    pub shift: Features,
}

/// One speed row, as in the file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Row {
    pub kmh: f64,
    pub half_width_kmh: f64,
    pub windows: u64,
    pub independent: f64,
    pub mean: Features,
    pub cov: [Features; N_FEATURES],
    #[serde(default)]
    pub failures: Vec<Failure>,
}

/// The whole file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct File {
    pub format: String,
    pub version: u32,
    pub source: Source,
    pub signatures: Signatures,
    #[serde(default)]
    pub note: String,
    pub made_for: MadeFor,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub vehicle: BTreeMap<String, f64>,
    #[serde(default)]
    pub speed: Vec<Row>,
}

/// A checked reference, ready for the detector.
#[derive(Clone, Debug, PartialEq)]
pub struct Reference {
    pub file: File,
    /// Per row: the Cholesky factor of the covariance the scores use.
    chol: Vec<[Features; N_FEATURES]>,
    /// The failure degrees of the signature grid (ascending, without 0).
    degrees: Vec<f64>,
    /// For each failure of a row: its (i, j) on the grid (index 0 = degree 0).
    at_grid: Vec<(usize, usize)>,
}

/// The reference at one speed: healthy mean, covariance (Cholesky factor) and the
/// failure signatures on the (d1, d2) grid, with no heap data (it is built at every
/// window evaluation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefPoint {
    pub mean: Features,
    /// Lower-triangular L with L Lᵀ = the covariance used for scoring.
    pub chol: [Features; N_FEATURES],
    /// shift[i][j]: the mean feature shift of degrees (degree[i], degree[j]) on
    /// axles 1 and 2 (degree[0] = 0: shift[0][0] = 0).
    pub grid: [[Features; MAX_DEGREES + 1]; MAX_DEGREES + 1],
    /// How the shifts change with a speed scale: d shift / dε at the speed V/(1 + ε),
    /// ε = 0 (from the two rows around the speed; 0 beyond the ends).
    pub slope: [[Features; MAX_DEGREES + 1]; MAX_DEGREES + 1],
    pub degree: [f64; MAX_DEGREES + 1],
    /// Grid points per axis (1 + the number of failure degrees; 1 if none).
    pub n: usize,
    pub rule: bool,
}

/// Why a detector's parameters and a reference do not fit.
#[derive(Clone, Debug, PartialEq)]
pub struct Mismatch(pub Vec<String>);

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

/// "line N: " where the TOML error `e` in `text` is, or "" if it has no position.
fn line_prefix(text: &str, e: &toml::de::Error) -> String {
    e.span().map(|s| format!("line {}: ", line_of(text, s.start))).unwrap_or_default()
}

/// Cholesky factor of a symmetric matrix; `None` if it is not positive definite.
pub fn cholesky(a: &[Features; N_FEATURES]) -> Option<[Features; N_FEATURES]> {
    let mut l = [[0.0; N_FEATURES]; N_FEATURES];
    for i in 0..N_FEATURES {
        for j in 0..=i {
            let mut s = a[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                if !(s > 0.0) || !s.is_finite() {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    Some(l)
}

impl Reference {
    /// Parses and checks a reference file; `name` (a path) goes into the messages,
    /// each of which names the line.
    pub fn parse(text: &str, name: &str) -> Result<Reference, String> {
        if text.trim().is_empty() {
            return Err(format!(
                "{name}: the file is empty (expected a CccDetector reference, format version {VERSION})"
            ));
        }
        // One typed parse. Where it fails, or the file is another format or version,
        // the format and version are diagnosed first, so that another version gets that
        // message and not a field-by-field complaint. (A second parse of the 300 KB
        // file would double the cost of an instantiation.)
        let file = match toml::from_str::<File>(text) {
            Ok(f) if f.format == FORMAT && f.version == VERSION => f,
            Ok(_) => {
                return Err(Self::format_and_version(text, name)
                    .err()
                    .unwrap_or_else(|| format!("{name}: not a CccDetector reference of version {VERSION}")))
            }
            Err(e) => {
                Self::format_and_version(text, name)?;
                return Err(format!("{name}: {}{}", line_prefix(text, &e), e.message()));
            }
        };
        // Lines of the rows, for the semantic checks.
        let row_lines: Vec<usize> = text
            .lines()
            .enumerate()
            .filter(|(_, l)| l.trim_start().starts_with("[[speed]]"))
            .map(|(i, _)| i + 1)
            .collect();
        let at = |i: usize| match row_lines.get(i) {
            Some(l) => format!("{name}: line {l} (speed row {})", i + 1),
            None => format!("{name}: speed row {}", i + 1),
        };
        Self::check(file, &at, name)
    }

    /// The format and version lines of a reference file, read as plain TOML: `Err` with
    /// the message for invalid TOML, another format or another version.
    fn format_and_version(text: &str, name: &str) -> Result<(), String> {
        let doc: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            format!("{name}: {}not a valid reference file: {}", line_prefix(text, &e), e.message())
        })?;
        match doc.get("format").and_then(|v| v.as_str()) {
            Some(FORMAT) => {}
            Some(other) => {
                return Err(format!(
                    "{name}: format = \"{other}\": not a CccDetector reference (expected format = \"{FORMAT}\")"
                ))
            }
            None => return Err(format!("{name}: no format = \"{FORMAT}\" line: not a CccDetector reference")),
        }
        match doc.get("version").and_then(|v| v.as_integer()) {
            Some(v) if v == VERSION as i64 => Ok(()),
            Some(v) => Err(format!(
                "{name}: format version {v}; this detector reads version {VERSION} (write a new one with `bogie calibrate`)"
            )),
            None => Err(format!("{name}: no version = {VERSION} line")),
        }
    }

    /// Checks a reference built in memory (calibration, learning).
    pub fn from_file(file: File) -> Result<Reference, String> {
        Self::check(file, &|i| format!("speed row {}", i + 1), "reference")
    }

    fn check(file: File, at: &dyn Fn(usize) -> String, name: &str) -> Result<Reference, String> {
        let m = &file.made_for;
        let pos = |x: f64| x.is_finite() && x > 0.0;
        for (what, x) in [
            ("wheelbase", m.wheelbase),
            ("lambda_min", m.lambda_min),
            ("lambda_max", m.lambda_max),
            ("window", m.window),
            ("update_interval", m.update_interval),
            ("grid_rate", m.grid_rate),
        ] {
            if !pos(x) {
                return Err(format!("{name}: made_for.{what} = {x} must be a positive number"));
            }
        }
        if !(m.wheel_diameter.is_finite() && m.wheel_diameter >= 0.0) {
            return Err(format!("{name}: made_for.wheel_diameter = {} must be >= 0", m.wheel_diameter));
        }
        if m.lambda_min >= m.lambda_max {
            return Err(format!(
                "{name}: made_for.lambda_min = {} m is not below lambda_max = {} m",
                m.lambda_min, m.lambda_max
            ));
        }
        if !(m.speed_range_kmh.iter().all(|x| x.is_finite()) && m.speed_range_kmh[0] < m.speed_range_kmh[1]) {
            return Err(format!(
                "{name}: made_for.speed_range_kmh = {:?} is not an increasing pair",
                m.speed_range_kmh
            ));
        }
        for (k, v) in &file.vehicle {
            if !v.is_finite() {
                return Err(format!("{name}: vehicle.{k} = {v} is not finite"));
            }
        }
        if file.speed.is_empty() {
            return Err(format!("{name}: no [[speed]] rows"));
        }
        let mut chol = Vec::with_capacity(file.speed.len());
        let first = &file.speed[0];
        for (i, r) in file.speed.iter().enumerate() {
            let here = at(i);
            if !(pos(r.kmh) && r.half_width_kmh.is_finite() && r.half_width_kmh >= 0.0) {
                return Err(format!(
                    "{here}: kmh = {}, half_width_kmh = {}: a positive speed and a width >= 0",
                    r.kmh, r.half_width_kmh
                ));
            }
            if i > 0 {
                let p = &file.speed[i - 1];
                if r.kmh - r.half_width_kmh < p.kmh + p.half_width_kmh - 1e-9 {
                    return Err(format!(
                        "{here}: {} ± {} km/h overlaps the row before ({} ± {} km/h); rows must ascend",
                        r.kmh, r.half_width_kmh, p.kmh, p.half_width_kmh
                    ));
                }
            }
            if r.windows == 0 || !(r.independent.is_finite() && r.independent > 0.0) {
                return Err(format!(
                    "{here}: windows = {}, independent = {}: both must be positive",
                    r.windows, r.independent
                ));
            }
            if let Some(j) = r.mean.iter().position(|x| !x.is_finite()) {
                return Err(format!("{here}: mean[{j}] = {} is not finite", r.mean[j]));
            }
            for a in 0..N_FEATURES {
                for b in 0..N_FEATURES {
                    let (x, y) = (r.cov[a][b], r.cov[b][a]);
                    if !x.is_finite() {
                        return Err(format!("{here}: cov[{a}][{b}] = {x} is not finite"));
                    }
                    if (x - y).abs() > 1e-9 * (x.abs() + y.abs()) + 1e-300 {
                        return Err(format!("{here}: cov is not symmetric (cov[{a}][{b}] = {x}, cov[{b}][{a}] = {y})"));
                    }
                }
            }
            let scale = 1.0 + 1.0 / r.independent;
            let mut used = r.cov;
            used.iter_mut().flatten().for_each(|x| *x *= scale);
            let l = cholesky(&used).ok_or_else(|| format!("{here}: cov is not positive definite"))?;
            chol.push(l);
            match file.signatures {
                Signatures::Rule if !r.failures.is_empty() => {
                    return Err(format!("{here}: signatures = \"rule\" but the row has failures"));
                }
                Signatures::Model if r.failures.is_empty() => {
                    return Err(format!("{here}: signatures = \"model\" but the row has no failures"));
                }
                _ => {}
            }
            for (k, f) in r.failures.iter().enumerate() {
                if !f.degrees.iter().all(|d| (0.0..=1.0).contains(d)) {
                    return Err(format!("{here}: failures[{k}].degrees = {:?}: each in 0 ..= 1", f.degrees));
                }
                let axle = match (f.degrees[0] > 0.0, f.degrees[1] > 0.0) {
                    (true, false) => 1,
                    (false, true) => 2,
                    (true, true) => 3,
                    (false, false) => return Err(format!("{here}: failures[{k}].degrees = [0, 0] is no failure")),
                };
                if f.axle != axle {
                    return Err(format!(
                        "{here}: failures[{k}].axle = {} but degrees {:?} are axle {axle} (3: both)",
                        f.axle, f.degrees
                    ));
                }
                if let Some(j) = f.shift.iter().position(|x| !x.is_finite()) {
                    return Err(format!("{here}: failures[{k}].shift[{j}] = {} is not finite", f.shift[j]));
                }
                if f.shift.iter().all(|&x| x == 0.0) {
                    return Err(format!("{here}: failures[{k}].shift is zero"));
                }
            }
            let same = r.failures.len() == first.failures.len()
                && r.failures.iter().zip(&first.failures).all(|(a, b)| a.axle == b.axle && a.degrees == b.degrees);
            if !same {
                return Err(format!("{here}: the failures differ from the first row's (every row needs the same axles and degrees, in the same order)"));
            }
        }
        let (degrees, at_grid) = grid_of(&first.failures).map_err(|e| format!("{}: {e}", at(0)))?;
        Ok(Reference { file, chol, degrees, at_grid })
    }

    /// The file text (TOML), numbers to 10 significant digits (the statistics are not
    /// known better than that).
    pub fn to_toml(&self) -> String {
        let r = |x: &mut f64| {
            if *x != 0.0 && x.is_finite() {
                // libm: the same digits on every platform.
                let e = 9 - libm::floor(libm::log10(x.abs())) as i32;
                let p = libm::pow(10.0, e.clamp(-300, 300) as f64);
                let y = (*x * p).round() / p;
                if y.is_finite() {
                    *x = y;
                }
            }
        };
        let mut file = self.file.clone();
        for row in &mut file.speed {
            row.mean.iter_mut().for_each(r);
            row.cov.iter_mut().flatten().for_each(r);
            for f in &mut row.failures {
                f.shift.iter_mut().for_each(r);
            }
        }
        let body = toml::to_string(&file).unwrap_or_default();
        format!("# CccDetector reference (healthy statistics and failure signatures by speed); see docs/calibration.md.\n{body}")
    }

    /// Speeds covered, m/s: from the lowest row's lower edge to the highest row's upper edge.
    pub fn speed_range(&self) -> (f64, f64) {
        let r = &self.file.speed;
        let lo = r.first().map_or(0.0, |r| r.kmh - r.half_width_kmh);
        let hi = r.last().map_or(0.0, |r| r.kmh + r.half_width_kmh);
        (lo / 3.6, hi / 3.6)
    }

    /// The rows around speed `v` (m/s) and the weight of the second: (a, b, w) with the
    /// reference at v = (1 − w)·row a + w·row b; `None` outside every row's range (or in
    /// a gap between rows whose ranges do not touch).
    fn rows_at(&self, v: f64) -> Option<(usize, usize, f64)> {
        let kmh = v * 3.6;
        let rows = &self.file.speed;
        let touch = |a: &Row, b: &Row| b.kmh - b.half_width_kmh <= a.kmh + a.half_width_kmh + 1e-9;
        let i = rows.iter().position(|r| r.kmh > kmh).unwrap_or(rows.len());
        Some(if i == 0 {
            let r = &rows[0];
            if kmh < r.kmh - r.half_width_kmh - 1e-9 {
                return None;
            }
            (0, 0, 0.0)
        } else if i == rows.len() {
            let r = &rows[i - 1];
            if kmh > r.kmh + r.half_width_kmh + 1e-9 {
                return None;
            }
            (i - 1, i - 1, 0.0)
        } else {
            let (p, q) = (&rows[i - 1], &rows[i]);
            if touch(p, q) {
                (i - 1, i, (kmh - p.kmh) / (q.kmh - p.kmh))
            } else if kmh <= p.kmh + p.half_width_kmh + 1e-9 {
                (i - 1, i - 1, 0.0)
            } else if kmh >= q.kmh - q.half_width_kmh - 1e-9 {
                (i, i, 0.0)
            } else {
                return None;
            }
        })
    }

    /// The healthy mean of the features at speed `v` (m/s), interpolated as in
    /// [`Reference::at`] (cheap: no covariance, no signatures).
    pub fn mean_at(&self, v: f64) -> Option<Features> {
        let (a, b, w) = self.rows_at(v)?;
        let (ra, rb) = (&self.file.speed[a], &self.file.speed[b]);
        let mut mean = [0.0; N_FEATURES];
        for (k, m) in mean.iter_mut().enumerate() {
            *m = (1.0 - w) * ra.mean[k] + w * rb.mean[k];
        }
        Some(mean)
    }

    /// The reference at speed `v` (m/s), `None` outside every row's range (or in a gap
    /// between rows whose ranges do not touch).
    pub fn at(&self, v: f64) -> Option<RefPoint> {
        let (a, b, w) = self.rows_at(v)?;
        let rows = &self.file.speed;
        let (ra, rb) = (&rows[a], &rows[b]);
        let lerp = |x: f64, y: f64| (1.0 - w) * x + w * y;
        let mut mean = [0.0; N_FEATURES];
        for (k, m) in mean.iter_mut().enumerate() {
            *m = lerp(ra.mean[k], rb.mean[k]);
        }
        let chol = if a == b {
            self.chol[a]
        } else {
            let mut cov = [[0.0; N_FEATURES]; N_FEATURES];
            let (sa, sb) = (1.0 + 1.0 / ra.independent, 1.0 + 1.0 / rb.independent);
            for x in 0..N_FEATURES {
                for y in 0..N_FEATURES {
                    cov[x][y] = lerp(ra.cov[x][y] * sa, rb.cov[x][y] * sb);
                }
            }
            // A convex combination of positive definite matrices is positive definite.
            cholesky(&cov).unwrap_or(self.chol[a])
        };
        let mut grid = [[[0.0; N_FEATURES]; MAX_DEGREES + 1]; MAX_DEGREES + 1];
        let mut slope = [[[0.0; N_FEATURES]; MAX_DEGREES + 1]; MAX_DEGREES + 1];
        // The shifts are linear in speed between the rows: d/dε of S(V/(1 + ε)) is
        // −V·dS/dV.
        let per_eps = if a == b { 0.0 } else { -(v * 3.6) / (rb.kmh - ra.kmh) };
        for ((fa, fb), &(i, j)) in ra.failures.iter().zip(&rb.failures).zip(&self.at_grid) {
            for k in 0..N_FEATURES {
                grid[i][j][k] = lerp(fa.shift[k], fb.shift[k]);
                slope[i][j][k] = per_eps * (fb.shift[k] - fa.shift[k]);
            }
        }
        let mut degree = [0.0; MAX_DEGREES + 1];
        degree[1..=self.degrees.len()].copy_from_slice(&self.degrees);
        Some(RefPoint {
            mean,
            chol,
            grid,
            slope,
            degree,
            n: self.degrees.len() + 1,
            rule: self.file.signatures == Signatures::Rule,
        })
    }

    /// The failures of the rows interpolated at speed `v` (m/s), as in the file
    /// (`None` outside the reference or without signatures).
    pub fn failures_at(&self, v: f64) -> Option<Vec<Failure>> {
        if self.file.signatures != Signatures::Model {
            return None;
        }
        let p = self.at(v)?;
        Some(
            self.file.speed[0]
                .failures
                .iter()
                .zip(&self.at_grid)
                .map(|(f, &(i, j))| Failure { axle: f.axle, degrees: f.degrees, shift: p.grid[i][j] })
                .collect(),
        )
    }

    /// Whether the reference was made for a detector with these parameters: the
    /// wheelbase, the λ band, the filter and its order and the window must agree (the
    /// features depend on them); a different wheel notch is only a remark.
    pub fn check_fits(&self, cfg: &crate::Config) -> Result<Vec<String>, Mismatch> {
        let m = &self.file.made_for;
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs());
        let mut bad = Vec::new();
        if !close(m.wheelbase, cfg.wheelbase) {
            bad.push(format!("wheelbase {} m (the detector has {} m)", m.wheelbase, cfg.wheelbase));
        }
        if !close(m.lambda_min, cfg.lambda_min) || !close(m.lambda_max, cfg.lambda_max) {
            bad.push(format!(
                "lambda {}–{} m (the detector has {}–{} m)",
                m.lambda_min, m.lambda_max, cfg.lambda_min, cfg.lambda_max
            ));
        }
        if m.filter != cfg.filter {
            bad.push(format!("filter = {} (the detector has filter = {})", m.filter, cfg.filter));
        } else if cfg.filter && m.filter_order as usize != cfg.filter_order {
            bad.push(format!("filter_order {} (the detector has {})", m.filter_order, cfg.filter_order));
        }
        if !close(m.window, cfg.window) {
            bad.push(format!("window {} s (the detector has {} s)", m.window, cfg.window));
        }
        if !bad.is_empty() {
            return Err(Mismatch(bad));
        }
        let mut remarks = Vec::new();
        if cfg.filter && !close(m.wheel_diameter, cfg.wheel_diameter) {
            remarks.push(format!(
                "the reference was made with the wheel notch for D = {} m, the detector has wheel_diameter = {} m",
                m.wheel_diameter, cfg.wheel_diameter
            ));
        }
        Ok(remarks)
    }
}

/// The distinct non-zero degrees and each failure's (i, j) on ({0} ∪ D)².
pub type DegreeGrid = (Vec<f64>, Vec<(usize, usize)>);

/// The degree grid of a failure list: the distinct non-zero degrees D (ascending, at
/// most [`MAX_DEGREES`]) and each failure's place on ({0} ∪ D)²; every point but the
/// origin must be there once (the signatures span the whole (d1, d2) plane, see
/// [`crate::verdict`]). An empty list is an empty grid.
pub fn grid_of(failures: &[Failure]) -> Result<DegreeGrid, String> {
    let mut d: Vec<f64> = failures.iter().flat_map(|f| f.degrees).filter(|&x| x > 0.0).collect();
    d.sort_by(f64::total_cmp);
    d.dedup();
    if d.len() > MAX_DEGREES {
        return Err(format!("{} failure degrees {d:?}; at most {MAX_DEGREES}", d.len()));
    }
    let index = |x: f64| if x == 0.0 { Some(0) } else { d.iter().position(|&y| y == x).map(|i| i + 1) };
    let mut seen = vec![vec![false; d.len() + 1]; d.len() + 1];
    let mut at = Vec::with_capacity(failures.len());
    for f in failures {
        let (i, j) = (index(f.degrees[0]).unwrap_or(0), index(f.degrees[1]).unwrap_or(0));
        if seen[i][j] {
            return Err(format!("the failure with degrees {:?} is there twice", f.degrees));
        }
        seen[i][j] = true;
        at.push((i, j));
    }
    let all = |x: usize| if x == 0 { 0.0 } else { d[x - 1] };
    for i in 0..=d.len() {
        for j in 0..=d.len() {
            if (i, j) != (0, 0) && !seen[i][j] {
                return Err(format!(
                    "no failure with degrees [{}, {}]: the failures must cover every pair of the degrees {:?} and 0",
                    all(i),
                    all(j),
                    d
                ));
            }
        }
    }
    Ok((d, at))
}

/// `made_for` of a detector configuration at grid rate `fs`, over `speed_range_kmh`.
pub fn made_for(cfg: &crate::Config, fs: f64, speed_range_kmh: [f64; 2]) -> MadeFor {
    MadeFor {
        wheelbase: cfg.wheelbase,
        lambda_min: cfg.lambda_min,
        lambda_max: cfg.lambda_max,
        filter: cfg.filter,
        filter_order: cfg.filter_order as u32,
        wheel_diameter: cfg.wheel_diameter,
        window: cfg.window,
        update_interval: cfg.update_interval,
        grid_rate: fs,
        speed_range_kmh,
    }
}

/// The shipped reference (`resources/reference.toml`), for the crate's unit tests.
#[cfg(test)]
pub(crate) fn shipped_for_tests() -> Reference {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../resources/reference.toml");
    Reference::parse(&std::fs::read_to_string(path).unwrap(), path).unwrap()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Config;

    /// A small valid reference: rows at 80 and 100 km/h (± 10: they touch), and one at
    /// 150 (± 5: a gap before it), signatures on the grid {0, 0.5, 1}².
    fn sample() -> Reference {
        let degrees = [0.0, 0.5, 1.0];
        let row = |kmh: f64, hw: f64, k: f64| {
            let mut cov = [[0.0; N_FEATURES]; N_FEATURES];
            for (i, r) in cov.iter_mut().enumerate() {
                r[i] = 1e-4 * (1.0 + i as f64);
                if i > 0 {
                    r[i - 1] = 2e-5;
                }
                if i + 1 < N_FEATURES {
                    r[i + 1] = 2e-5;
                }
            }
            let mut failures = Vec::new();
            for &a in &degrees {
                for &b in &degrees {
                    if (a, b) != (0.0, 0.0) {
                        let axle = if b == 0.0 {
                            1
                        } else if a == 0.0 {
                            2
                        } else {
                            3
                        };
                        failures.push(Failure { axle, degrees: [a, b], shift: [k * a - b, a, b, k, a * b, 0.1, -0.1] });
                    }
                }
            }
            Row {
                kmh,
                half_width_kmh: hw,
                windows: 100,
                independent: 20.0,
                mean: [0.9, k, 0.0, 0.1, 0.2, 0.3, 0.4],
                cov,
                failures,
            }
        };
        let cfg = Config::default();
        Reference::from_file(File {
            format: FORMAT.into(),
            version: VERSION,
            source: Source::Model,
            signatures: Signatures::Model,
            note: "test".into(),
            made_for: made_for(&cfg, 2048.0, [70.0, 155.0]),
            vehicle: BTreeMap::new(),
            speed: vec![row(80.0, 10.0, 1.0), row(100.0, 10.0, 3.0), row(150.0, 5.0, 5.0)],
        })
        .unwrap()
    }

    #[test]
    fn the_file_round_trips_and_interpolates_between_touching_rows() {
        let r = sample();
        let again = Reference::parse(&r.to_toml(), "x").unwrap();
        assert_eq!(again.file.speed.len(), 3);
        let (a, b) = (again.at(90.0 / 3.6).unwrap(), r.at(90.0 / 3.6).unwrap());
        assert_eq!((a.mean, a.grid, a.n), (b.mean, b.grid, b.n));
        for (x, y) in a.chol.iter().flatten().zip(b.chol.iter().flatten()) {
            assert!((x - y).abs() <= 1e-9 * y.abs(), "{x} {y}");
        }
        let p = r.at(90.0 / 3.6).unwrap();
        assert!((p.mean[1] - 2.0).abs() < 1e-12, "linear between 80 and 100 km/h");
        assert_eq!(p.n, 3);
        assert!((p.grid[2][0][3] - 2.0).abs() < 1e-12);
        assert!(r.at(69.0 / 3.6).is_none(), "below the first row's range");
        assert!(r.at(125.0 / 3.6).is_none(), "in the gap between 110 and 145 km/h");
        assert!(r.at(147.0 / 3.6).is_some() && r.at(156.0 / 3.6).is_none());
    }

    #[test]
    fn made_for_is_compared_with_the_detector() {
        let r = sample();
        assert!(r.check_fits(&Config::default()).unwrap().is_empty());
        let m = r.check_fits(&Config { wheelbase: 2.8, window: 4.0, ..Config::default() }).unwrap_err();
        assert!(m.0[0].contains("wheelbase 2.5 m (the detector has 2.8 m)") && m.0[1].contains("window 8 s"), "{m:?}");
        let remarks = r.check_fits(&Config { wheel_diameter: 0.84, ..Config::default() }).unwrap();
        assert!(remarks[0].contains("D = 0.92 m"));
    }

    #[test]
    fn problems_name_the_line() {
        let text = sample().to_toml();
        let row = text.lines().position(|l| l.starts_with("[[speed]]")).unwrap() + 1;
        let nan = text.replacen("mean = [0.9,", "mean = [nan,", 1);
        let e = Reference::parse(&nan, "f.toml").unwrap_err();
        assert!(e.contains(&format!("f.toml: line {row}")) && e.contains("mean[0] = NaN is not finite"), "{e}");
        let e = Reference::parse(&text.replacen("version = 2", "version = 1", 1), "f.toml").unwrap_err();
        assert!(e.contains("format version 1"), "{e}");
        let e = Reference::parse(&text.replacen("windows = 100", "windows = \"many\"", 1), "f.toml").unwrap_err();
        assert!(e.contains("line"), "{e}");
        assert!(Reference::parse("", "f").unwrap_err().contains("empty"));
    }

    #[test]
    fn the_signature_grid_must_be_complete() {
        let mut f = sample().file;
        for r in &mut f.speed {
            r.failures.retain(|x| x.degrees != [0.5, 1.0]);
        }
        let e = Reference::from_file(f).unwrap_err();
        assert!(e.contains("no failure with degrees [0.5, 1]"), "{e}");
        let mut f = sample().file;
        f.speed[1].failures[0].axle = 1; // degrees [0, 0.5]: axle 2
        assert!(Reference::from_file(f).unwrap_err().contains("axle = 1 but degrees"));
    }
}
