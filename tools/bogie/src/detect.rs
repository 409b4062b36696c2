//! `bogie detect FILE.csv`: the offline detector for measured recordings.
//!
//! Input: CSV with a header and columns `time` (s), `a1`, `a2` (m/s², frame above
//! axle 1 and 2) and optionally `V` (m/s); without `V`, `--speed` (km/h) gives a
//! constant speed. Output: one line per window, the verdict, `<out>.csv` with the
//! detector outputs per window and `<out>.svg`, the CCC over time with the failure area
//! (paper Fig. 17/18) and our fault score.

use anyhow::{anyhow, bail, Context, Result};
use detector_core::{Config, Detector, Output};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Clone, Debug)]
pub struct DetectArgs {
    /// The recording (CSV: time, a1, a2[, V]).
    pub file: PathBuf,
    /// Constant speed in km/h (when the file has no V column; overrides it otherwise).
    #[arg(long)]
    pub speed: Option<f64>,
    /// Units of a1, a2 in the file: m/s2 (default) or g (converted).
    #[arg(long, default_value = "m/s2")]
    pub units: String,
    /// Output prefix (default: FILE without .csv, plus ".detect").
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Detector parameters (defaults: the FMU's).
    #[arg(long)]
    pub window: Option<f64>,
    #[arg(long)]
    pub update_interval: Option<f64>,
    #[arg(long)]
    pub threshold: Option<f64>,
    #[arg(long)]
    pub alarm_windows: Option<u32>,
    #[arg(long)]
    pub no_filter: bool,
    /// Skip the check that a1, a2 look like m/s² rather than g.
    #[arg(long)]
    pub no_unit_check: bool,
    /// Print only the verdict, not every window.
    #[arg(long, short)]
    pub quiet: bool,
    /// The reference file (default: the shipped one; "none": no verdict).
    #[arg(long)]
    pub reference: Option<String>,
    /// A detector parameter: detector.NAME=VALUE (or a bogie.NAME for the wheelbase
    /// through a_b).
    #[arg(long = "set", value_name = "ELEMENT.NAME=VALUE")]
    pub set: Vec<String>,
    /// Column names: time,a1,a2[,V].
    #[arg(long, default_value = "time,a1,a2,V")]
    pub columns: String,
}

/// The names of the recording's columns.
#[derive(Clone, Debug, PartialEq)]
pub struct Columns {
    pub time: String,
    pub a1: String,
    pub a2: String,
    /// The speed (m/s); optional in the file.
    pub v: Option<String>,
}

impl Columns {
    pub fn parse(s: &str) -> Result<Columns> {
        let f: Vec<&str> = s.split(',').map(str::trim).collect();
        if !(f.len() == 3 || f.len() == 4) || f.iter().any(|x| x.is_empty()) {
            bail!("--columns {s}: expected TIME,A1,A2 or TIME,A1,A2,V (column names)");
        }
        Ok(Columns { time: f[0].into(), a1: f[1].into(), a2: f[2].into(), v: f.get(3).map(|x| x.to_string()) })
    }
}

impl Default for Columns {
    fn default() -> Self {
        Columns::parse("time,a1,a2,V").unwrap()
    }
}

/// A recording, checked.
pub struct Recording {
    pub time: Vec<f64>,
    pub a1: Vec<f64>,
    pub a2: Vec<f64>,
    pub v: Option<Vec<f64>>,
    pub fs: f64,
}

/// Reads and checks a recording with the columns time, a1, a2 and optionally V.
#[cfg(test)]
pub fn read_recording(path: &Path, units_g: bool, unit_check: bool) -> Result<Recording> {
    read_recording_columns(path, &Columns::default(), units_g, unit_check)
}

/// Reads and checks a recording; every problem is one clear line.
pub fn read_recording_columns(path: &Path, cols: &Columns, units_g: bool, unit_check: bool) -> Result<Recording> {
    let name = path.display().to_string();
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_path(path)
        .with_context(|| format!("{name}: cannot open"))?;
    let headers: Vec<String> =
        rdr.headers().with_context(|| format!("{name}: no header line"))?.iter().map(|s| s.to_string()).collect();
    let find = |want: &str| headers.iter().position(|h| h.eq_ignore_ascii_case(want));
    let missing: Vec<&str> =
        [&cols.time, &cols.a1, &cols.a2].into_iter().map(|c| c.as_str()).filter(|c| find(c).is_none()).collect();
    if !missing.is_empty() {
        bail!(
            "{name}: missing column(s) {} (found: {}; need {}, {}, {} and optionally {}; --columns names them)",
            missing.join(", "),
            headers.join(", "),
            cols.time,
            cols.a1,
            cols.a2,
            cols.v.as_deref().unwrap_or("V")
        );
    }
    let (it, i1, i2, iv) =
        (find(&cols.time).unwrap(), find(&cols.a1).unwrap(), find(&cols.a2).unwrap(), cols.v.as_deref().and_then(find));
    let mut rec = Recording { time: Vec::new(), a1: Vec::new(), a2: Vec::new(), v: iv.map(|_| Vec::new()), fs: 0.0 };
    for (row, r) in rdr.records().enumerate() {
        let line = row + 2;
        let r = r.map_err(|e| anyhow!("{name}: line {line}: {e}"))?;
        let get = |i: usize, col: &str| -> Result<f64> {
            let s = r.get(i).ok_or_else(|| anyhow!("{name}: line {line}: no value for column {col}"))?;
            let x: f64 =
                s.parse().map_err(|_| anyhow!("{name}: line {line}: column {col} = \"{s}\" is not a number"))?;
            if !x.is_finite() {
                bail!("{name}: line {line}: column {col} is {s} (NaN or infinite values are not allowed)");
            }
            Ok(x)
        };
        let t = get(it, &cols.time)?;
        if let Some(&prev) = rec.time.last() {
            if t <= prev {
                bail!("{name}: line {line}: time {t} s is not after the previous {prev} s (time must increase)");
            }
        }
        rec.time.push(t);
        let scale = if units_g { 9.80665 } else { 1.0 };
        rec.a1.push(get(i1, &cols.a1)? * scale);
        rec.a2.push(get(i2, &cols.a2)? * scale);
        if let (Some(iv), Some(v)) = (iv, rec.v.as_mut()) {
            v.push(get(iv, cols.v.as_deref().unwrap_or("V"))?);
        }
    }
    let n = rec.time.len();
    if n < 3 {
        bail!("{name}: {n} samples: too short for any window");
    }
    let dt = (rec.time[n - 1] - rec.time[0]) / (n - 1) as f64;
    for i in 1..n {
        let d = rec.time[i] - rec.time[i - 1];
        if (d - dt).abs() > 0.01 * dt {
            bail!(
                "{name}: line {}: uneven time step {d:.6} s (mean {dt:.6} s): the detector needs a constant sample rate; resample first",
                i + 2
            );
        }
    }
    rec.fs = 1.0 / dt;
    if !units_g && unit_check {
        let rms = |x: &[f64]| (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt();
        let peak = rec.a1.iter().chain(&rec.a2).fold(0.0f64, |m, x| m.max(x.abs()));
        let (r1, r2) = (rms(&rec.a1), rms(&rec.a2));
        if peak > 0.0 && peak < 1.5 && r1.max(r2) < 0.3 {
            bail!(
                "{name}: a1, a2 look like g, not m/s² (RMS {r1:.3} / {r2:.3}, peak {peak:.3}; a bogie frame at 80 km/h and more shows RMS of 0.5–3 m/s² and peaks of several m/s²): pass --units g to convert (or --no-unit-check if they really are m/s²)"
            );
        }
    }
    Ok(rec)
}

fn config(args: &DetectArgs) -> Result<Config> {
    let mut setup = crate::scenario::Setup::from_args(&[], &args.set)?;
    if args.no_filter {
        setup.set("detector.filter=false")?;
    }
    let mut c = setup.detector_config()?;
    if let Some(x) = args.window {
        c.window = x;
    }
    if let Some(x) = args.update_interval {
        c.update_interval = x;
    }
    if let Some(x) = args.threshold {
        c.threshold = x;
    }
    if let Some(x) = args.alarm_windows {
        c.alarm_windows = x;
    }
    let p = c.validate();
    if !p.is_empty() {
        bail!("detector parameters: {}", p.join("; "));
    }
    Ok(c)
}

pub fn run(args: &DetectArgs) -> Result<()> {
    let units_g = match args.units.to_ascii_lowercase().as_str() {
        "m/s2" | "m/s^2" | "ms2" | "m/s²" => false,
        "g" => true,
        u => bail!("--units {u}: use m/s2 or g"),
    };
    let cols = Columns::parse(&args.columns)?;
    let rec = read_recording_columns(&args.file, &cols, units_g, !args.no_unit_check)?;
    let name = args.file.display().to_string();
    let n = rec.time.len();
    let speeds: Vec<f64> = match (args.speed, &rec.v) {
        (Some(kmh), _) => {
            if !(kmh.is_finite() && kmh > 0.0) {
                bail!("--speed {kmh}: must be a positive speed in km/h");
            }
            vec![kmh / 3.6; n]
        }
        (None, Some(v)) => v.clone(),
        (None, None) => bail!("{name}: no V column: give the speed with --speed KMH"),
    };
    let cfg = config(args)?;
    let reference = crate::study::load_reference(args.reference.as_deref(), &cfg)?;
    let mut d = Detector::new(cfg, rec.fs, reference).map_err(|e| anyhow!("{name}: {e}"))?;
    let (nw, kmax, _) = d.sizes();
    let need = nw + kmax + 1;
    if n < need + 1 {
        bail!(
            "{name}: {:.2} s of data ({n} samples at {:.1} Hz) is too short for one window of {} s (+ {:.3} s of lag): need {:.2} s",
            n as f64 / rec.fs,
            rec.fs,
            cfg.window,
            kmax as f64 / rec.fs,
            (need + 1) as f64 / rec.fs
        );
    }
    let mut rows: Vec<(f64, Output)> = Vec::new();
    let mut first_alarm = None;
    for i in 0..n {
        if d.push(rec.a1[i], rec.a2[i], speeds[i]) {
            if let Some(e) = &d.design_error {
                bail!("{name}: t = {} s: {e}", rec.time[i]);
            }
            if d.out.valid {
                let centre = rec.time[i] - (nw as f64 - 1.0) / (2.0 * rec.fs);
                if d.out.verdict.fault && first_alarm.is_none() {
                    first_alarm = Some((rec.time[i], d.out.verdict.suspect_axle));
                }
                rows.push((centre, d.out));
            }
        }
    }
    if rows.is_empty() {
        bail!(
            "{name}: no valid window (speed below v_min = {} m/s = {:.0} km/h throughout?)",
            cfg.v_min,
            cfg.v_min * 3.6
        );
    }
    if !args.quiet {
        println!(
            "{:>9} {:>7} {:>8} {:>8} {:>9} {:>7} {:>7} {:>7} {:>7} {:>7}  verdict",
            "t0 [s]", "ccc", "tau [s]", "peak", "tau_pk[s]", "rms1", "rms2", "score1", "score2", "both"
        );
        for (c, o) in &rows {
            println!(
                "{:>9.3} {:>7.4} {:>8.4} {:>8.4} {:>9.4} {:>7.3} {:>7.3} {:>7.2} {:>7.2} {:>7.2}  {}",
                c,
                o.eval.ccc,
                o.eval.tau,
                o.eval.ccc_peak,
                o.eval.tau_peak,
                o.eval.rms1,
                o.eval.rms2,
                o.verdict.score1(),
                o.verdict.score2(),
                o.verdict.score_both(),
                if o.verdict.fault { format!("FAULT {}", axle_name(o.verdict.suspect_axle)) } else { "ok".into() }
            );
        }
    }
    let last = rows.last().unwrap().1;
    let mean_ccc = rows.iter().map(|(_, o)| o.eval.ccc).sum::<f64>() / rows.len() as f64;
    let verdict = if last.verdict.fault {
        format!(
            "DAMPER FAULT, suspect {} (alarm since t = {:.2} s)",
            axle_name(last.verdict.suspect_axle),
            first_alarm.map(|(t, _)| t).unwrap_or(f64::NAN)
        )
    } else if first_alarm.is_some() {
        "no fault at the end of the record (an alarm was raised and cleared)".into()
    } else {
        "no damper fault".into()
    };
    println!(
        "{name}: {} windows of {} s, mean CCC {mean_ccc:.3} (bare method, limit {}: {}); verdict: {verdict}",
        rows.len(),
        cfg.window,
        cfg.bare_limit,
        if last.verdict.fault_bare { "fault" } else { "no fault" }
    );
    let prefix = args.out.clone().unwrap_or_else(|| {
        let s = args.file.with_extension("");
        PathBuf::from(format!("{}.detect", s.display()))
    });
    let csv_path = PathBuf::from(format!("{}.csv", prefix.display()));
    let mut w = csv::Writer::from_path(&csv_path).with_context(|| format!("writing {}", csv_path.display()))?;
    w.write_record([
        "t_centre",
        "ccc",
        "tau",
        "ccc_peak",
        "tau_peak",
        "rms1",
        "rms2",
        "score1",
        "score2",
        "score_both",
        "fault",
        "suspect_axle",
        "fault_bare",
    ])?;
    for (c, o) in &rows {
        w.write_record(&[
            format!("{c}"),
            format!("{}", o.eval.ccc),
            format!("{}", o.eval.tau),
            format!("{}", o.eval.ccc_peak),
            format!("{}", o.eval.tau_peak),
            format!("{}", o.eval.rms1),
            format!("{}", o.eval.rms2),
            format!("{}", o.verdict.score1()),
            format!("{}", o.verdict.score2()),
            format!("{}", o.verdict.score_both()),
            format!("{}", o.verdict.fault as u8),
            format!("{}", o.verdict.suspect_axle),
            format!("{}", o.verdict.fault_bare as u8),
        ])?;
    }
    w.flush()?;
    let svg_path = PathBuf::from(format!("{}.svg", prefix.display()));
    figure(&svg_path, &name, &rows, &cfg).with_context(|| format!("writing {}", svg_path.display()))?;
    println!("wrote {} and {}", csv_path.display(), svg_path.display());
    Ok(())
}

/// "axle 1", "axle 2", "both axles".
pub fn axle_name(a: i32) -> String {
    if a == 3 {
        "both axles".into()
    } else {
        format!("axle {a}")
    }
}

/// Two panels: CCC at τ over the window centre with the bare method's failure area
/// (paper Fig. 17/18), and max(score1, score2) with the detector's threshold.
fn figure(path: &Path, title: &str, rows: &[(f64, Output)], cfg: &Config) -> Result<()> {
    use crate::plot::{Panel, Series};
    let pts = |f: &dyn Fn(&Output) -> f64| -> Vec<(f64, f64)> { rows.iter().map(|(t, o)| (*t, f(o))).collect() };
    let span = (rows.first().map(|r| r.0).unwrap_or(0.0), rows.last().map(|r| r.0).unwrap_or(1.0));
    let lowest = rows.iter().fold(1.0f64, |m, r| m.min(r.1.eval.ccc));
    let mut pc = Panel::new(
        format!("{title}: CCC at τ = −2a_b/V"),
        "CCC",
        vec![Series { label: "CCC at τ", points: pts(&|o| o.eval.ccc) }],
    );
    pc.shade_below = Some((cfg.bare_limit, "area of failure of the bare method (CCC < limit)"));
    pc.y_range = Some((0.0f64.min(lowest - 0.05), 1.0));
    pc.x_range = Some(span);
    pc.legend = plotters::prelude::SeriesLabelPosition::LowerLeft;
    let mut ps = Panel::new(
        "fault score max(score1, score2, score_both)",
        "score",
        vec![
            Series {
                label: "score",
                points: pts(&|o| o.verdict.scores.iter().cloned().fold(f64::NEG_INFINITY, f64::max)),
            },
            Series { label: "threshold", points: vec![(span.0, cfg.threshold), (span.1, cfg.threshold)] },
        ],
    );
    ps.x_range = Some(span);
    crate::plot::figure(path, "window centre t₀ (s)", &[pc, ps])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(text: &str) -> tempfile::NamedTempFile {
        let mut f = tempfile::Builder::new().suffix(".csv").tempfile().unwrap();
        std::io::Write::write_all(&mut f, text.as_bytes()).unwrap();
        f
    }

    fn err(text: &str) -> String {
        let f = file(text);
        format!("{:#}", read_recording(f.path(), false, true).err().expect("should fail"))
    }

    #[test]
    fn bad_files_get_one_clear_line() {
        assert!(err("time,a1\n0,1\n").contains("missing column(s) a2"));
        assert!(err("time,a1,a2\n0,1,2\n0.1,nan,1\n0.2,1,1\n").contains("column a1 is nan"));
        assert!(err("time,a1,a2\n0,1,2\n0.1,x,1\n0.2,1,1\n").contains("not a number"));
        assert!(err("time,a1,a2\n0,1,2\n0.1,1,1\n0.05,1,1\n").contains("time must increase"));
        assert!(err("time,a1,a2\n0,1,2\n0.1,1,1\n0.3,1,1\n").contains("uneven time step"));
        assert!(err("time,a1,a2\n0,1,2\n").contains("too short"));
        let mut g = String::from("time,a1,a2\n");
        for i in 0..1000 {
            let t = i as f64 / 100.0;
            g += &format!("{t},{},{}\n", 0.12 * (3.0 * t).sin(), 0.14 * (3.0 * t + 0.3).sin());
        }
        assert!(err(&g).contains("look like g"));
        let f = file(&g);
        let r = read_recording(f.path(), true, true).unwrap();
        assert!((r.fs - 100.0).abs() < 1e-9);
        assert!((r.a1[10] - 0.12 * 0.3f64.sin() * 9.80665).abs() < 1e-9);
    }

    #[test]
    fn detect_runs_on_a_synthetic_recording() {
        let fs = 256.0;
        let mut text = String::from("time,a1,a2,V\n");
        let mut s = 1u64;
        let (mut y1, mut y2) = (0.0, 0.0);
        let mut base = Vec::new();
        for _ in 0..(30.0 * fs) as usize + 40 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let e = (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            let y = 1.8 * y1 - 0.85 * y2 + e;
            y2 = y1;
            y1 = y;
            base.push(y);
        }
        // a2 trails a1 by 2.5 m / 30 m/s = 0.0833 s ≈ 21 samples.
        for i in 0..(30.0 * fs) as usize {
            text += &format!("{},{},{},30\n", i as f64 / fs, base[i + 21], base[i]);
        }
        let f = file(&text);
        let out = tempfile::tempdir().unwrap();
        let args = DetectArgs {
            file: f.path().to_path_buf(),
            speed: None,
            units: "m/s2".into(),
            out: Some(out.path().join("r")),
            window: Some(4.0),
            update_interval: None,
            threshold: None,
            alarm_windows: None,
            no_filter: true,
            no_unit_check: true,
            quiet: true,
            reference: Some("none".into()),
            set: vec![],
            columns: "time,a1,a2,V".into(),
        };
        run(&args).unwrap();
        let csv = std::fs::read_to_string(out.path().join("r.csv")).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert!(lines.len() > 10);
        let ccc: f64 = lines[5].split(',').nth(1).unwrap().parse().unwrap();
        assert!(ccc > 0.95, "{ccc}");
        assert!(std::fs::read_to_string(out.path().join("r.svg")).unwrap().contains("<polyline"));
    }
}
