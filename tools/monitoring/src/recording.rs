//! Recordings as CSV files: measured ones read and checked (`bogie detect`, `bogie
//! calibrate --healthy`), synthetic ones written (`bogie record`): `time, a1, a2, V`
//! (s, m/s², m/s²; m/s).

use anyhow::{anyhow, bail, Context, Result};
use std::io::Write;
use std::path::Path;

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

/// Reads and checks a recording; every problem is one clear line. NaN or infinite
/// accelerations are refused, as calibration needs: a recording to detect on takes them
/// ([`read_recording_to_detect`]).
pub fn read_recording_columns(path: &Path, cols: &Columns, units_g: bool, unit_check: bool) -> Result<Recording> {
    read(path, cols, units_g, unit_check, false)
}

/// Reads and checks a recording to detect on: as [`read_recording_columns`], but NaN or
/// infinite values of a1 or a2 are samples of a failing sensor (a dropout, a broken
/// cable), which the detector names as a sensor fault; time and V must be numbers.
pub fn read_recording_to_detect(path: &Path, cols: &Columns, units_g: bool, unit_check: bool) -> Result<Recording> {
    read(path, cols, units_g, unit_check, true)
}

fn read(path: &Path, cols: &Columns, units_g: bool, unit_check: bool, bad_samples: bool) -> Result<Recording> {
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
        let get_any = |i: usize, col: &str, any: bool| -> Result<f64> {
            let s = r.get(i).ok_or_else(|| anyhow!("{name}: line {line}: no value for column {col}"))?;
            let x: f64 =
                s.parse().map_err(|_| anyhow!("{name}: line {line}: column {col} = \"{s}\" is not a number"))?;
            if !x.is_finite() && !any {
                bail!("{name}: line {line}: column {col} is {s} (NaN or infinite values are not allowed)");
            }
            Ok(x)
        };
        let get = |i: usize, col: &str| get_any(i, col, false);
        let t = get(it, &cols.time)?;
        if let Some(&prev) = rec.time.last() {
            if t <= prev {
                bail!("{name}: line {line}: time {t} s is not after the previous {prev} s (time must increase)");
            }
        }
        rec.time.push(t);
        let scale = if units_g { 9.80665 } else { 1.0 };
        rec.a1.push(get_any(i1, &cols.a1, bad_samples)? * scale);
        rec.a2.push(get_any(i2, &cols.a2, bad_samples)? * scale);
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
        let rms = |x: &[f64]| {
            let (sum, n) = x.iter().filter(|v| v.is_finite()).fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
            (sum / n.max(1) as f64).sqrt()
        };
        let peak = rec.a1.iter().chain(&rec.a2).filter(|x| x.is_finite()).fold(0.0f64, |m, x| m.max(x.abs()));
        let (r1, r2) = (rms(&rec.a1), rms(&rec.a2));
        if peak > 0.0 && peak < 1.5 && r1.max(r2) < 0.3 {
            bail!(
                "{name}: a1, a2 look like g, not m/s² (RMS {r1:.3} / {r2:.3}, peak {peak:.3}; a bogie frame at 80 km/h and more shows RMS of 0.5–3 m/s² and peaks of several m/s²): pass --units g to convert (or --no-unit-check if they really are m/s²)"
            );
        }
    }
    Ok(rec)
}

/// Writes a recording sampled at `fs` Hz at the speeds `v` (m/s, one per sample).
pub fn write(path: &Path, a1: &[f64], a2: &[f64], v: &[f64], fs: f64) -> Result<()> {
    let f = std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut w = std::io::BufWriter::new(f);
    writeln!(w, "time,a1,a2,V")?;
    for (i, ((x, y), v)) in a1.iter().zip(a2).zip(v).enumerate() {
        writeln!(w, "{},{x:e},{y:e},{v}", i as f64 / fs)?;
    }
    w.flush()?;
    Ok(())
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
        // To detect on, a sample a sensor failed to give is data; the time and V are not.
        let f = file("time,a1,a2,V\n0,1,2,30\n0.1,nan,1,30\n0.2,1,inf,30\n0.3,1,1,30\n");
        let r = read_recording_to_detect(f.path(), &Columns::default(), false, false).unwrap();
        assert!(r.a1[1].is_nan() && r.a2[2].is_infinite() && r.a1[2] == 1.0);
        for bad in ["time,a1,a2,V\n0,1,2,30\n0.1,1,1,nan\n0.2,1,1,30\n", "time,a1,a2\n0,1,2\nnan,1,1\n0.2,1,1\n"] {
            let f = file(bad);
            let e = read_recording_to_detect(f.path(), &Columns::default(), false, false).err().expect("refused");
            assert!(format!("{e:#}").contains("is nan"), "{e:#}");
        }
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

    /// A written recording reads back: its samples, rate and speed.
    #[test]
    fn a_written_recording_reads_back() {
        let f = tempfile::Builder::new().suffix(".csv").tempfile().unwrap();
        let a1: Vec<f64> = (0..100).map(|i| (i as f64 * 0.3).sin() * 2.0).collect();
        let a2: Vec<f64> = (0..100).map(|i| (i as f64 * 0.2).cos() * 1.5).collect();
        write(f.path(), &a1, &a2, &[33.0; 100], 256.0).unwrap();
        let r = read_recording(f.path(), false, false).unwrap();
        assert_eq!((r.a1, r.a2), (a1, a2));
        assert!((r.fs - 256.0).abs() < 1e-9);
        assert_eq!(r.v, Some(vec![33.0; 100]));
    }
}
