//! `bogie detect FILE.csv`: the offline detector for measured recordings.
//!
//! Input: CSV with a header and columns `time` (s), `a1`, `a2` (m/s², frame above
//! axle 1 and 2) and optionally `V` (m/s); without `V`, `--speed` (km/h) gives a
//! constant speed. Output: one line per window, the verdict, `<out>.csv` with the
//! detector outputs per window and `<out>.svg`, the CCC over time with the failure area
//! (paper Fig. 17/18) and our fault score ([`monitoring::detect`]).

use anyhow::{bail, Context, Result};
use detector_core::Config;
use monitoring::detect::{axle_name, detect_recording, figure, write_windows_csv, Windows};
use monitoring::recording::{read_recording_to_detect, Columns};
use std::path::PathBuf;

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

fn config(args: &DetectArgs) -> Result<Config> {
    let mut setup = monitoring::setup::Setup::from_args(&[], &args.set)?;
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
    let prefix = args.out.clone().unwrap_or_else(|| {
        let s = args.file.with_extension("");
        PathBuf::from(format!("{}.detect", s.display()))
    });
    let csv_path = PathBuf::from(format!("{}.csv", prefix.display()));
    let same = |a: &std::path::Path, b: &std::path::Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    };
    if same(&csv_path, &args.file) {
        bail!(
            "--out {}: the windows would go to {}, the recording itself; give another prefix",
            prefix.display(),
            csv_path.display()
        );
    }
    let cols = Columns::parse(&args.columns)?;
    let rec = read_recording_to_detect(&args.file, &cols, units_g, !args.no_unit_check)?;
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
    let reference = monitoring::reference::load(args.reference.as_deref(), &cfg)?;
    let Windows { rows, first_alarm, notes, sensor_seconds } = detect_recording(&name, &rec, &speeds, cfg, reference)?;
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
    for note in &notes {
        println!("{note}");
    }
    let sensors = if sensor_seconds > 0.0 {
        format!(" (a sensor named faulty for {sensor_seconds:.1} s: no damper verdict then)")
    } else {
        String::new()
    };
    println!(
        "{name}: {} windows of {} s, mean CCC {mean_ccc:.3} (bare method, limit {}: {}); verdict: {verdict}{sensors}",
        rows.len(),
        cfg.window,
        cfg.bare_limit,
        if last.verdict.fault_bare { "fault" } else { "no fault" }
    );
    println!("severity at the end: {}", monitoring::detect::severity_text(&last.severity));
    write_windows_csv(&csv_path, &rows)?;
    let svg_path = PathBuf::from(format!("{}.svg", prefix.display()));
    figure(&svg_path, &name, &rows, &cfg).with_context(|| format!("writing {}", svg_path.display()))?;
    println!("wrote {} and {}", csv_path.display(), svg_path.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let out = tempfile::tempdir().unwrap();
        let f = out.path().join("rec.csv");
        std::fs::write(&f, &text).unwrap();
        let args = DetectArgs {
            file: f,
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
