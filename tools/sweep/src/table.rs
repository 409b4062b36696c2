//! The scenario table: a CSV file with one row per run.
//!
//! Its columns: `run` (the run id), the runner's settings (plain names such as
//! `duration`: the caller says which it knows), `ELEMENT.VARIABLE` (a start value) and
//! `ELEMENT.VARIABLE@T` (the value is set at the first communication point at or after
//! T s: a timed change). An empty cell leaves the variable at the system's value.

use anyhow::{anyhow, bail, Context, Result};
use std::collections::HashSet;
use std::path::Path;

/// What a table column is.
#[derive(Clone, Debug, PartialEq)]
pub enum Col {
    Run,
    /// A setting of the run that is not a model variable (one of the runner's names).
    Setting(String),
    /// ELEMENT.VARIABLE: a start value.
    Start(String, String),
    /// ELEMENT.VARIABLE@T: a change at time T.
    Timed(String, String, f64),
}

impl Col {
    /// The column as the row's fingerprint and messages have always written it: a
    /// setting capitalised (`Speed`), the others as their Rust form. Kept so that a
    /// journal written before the settings were the runner's own still resumes.
    fn fingerprint(&self) -> String {
        match self {
            Col::Setting(s) => {
                let mut c = s.chars();
                c.next().map(|f| f.to_uppercase().chain(c).collect()).unwrap_or_default()
            }
            other => format!("{other:?}"),
        }
    }
}

/// One row: the run id and its non-empty cells.
#[derive(Clone, Debug)]
pub struct Row {
    /// Line in the CSV file (header = 1).
    pub line: usize,
    pub id: String,
    pub cells: Vec<(Col, String)>,
    /// A fingerprint of the cells: a resumed sweep re-runs a run whose row changed.
    pub key: String,
}

impl Row {
    /// The number in the setting column `name`, if the row has one.
    pub fn number(&self, name: &str) -> Result<Option<f64>> {
        match self.cells.iter().find(|(k, _)| matches!(k, Col::Setting(s) if s == name)) {
            None => Ok(None),
            Some((c, v)) => {
                v.trim().parse::<f64>().map(Some).map_err(|_| anyhow!("{} = {v}: not a number", c.fingerprint()))
            }
        }
    }
    /// Whether the row has a value in the setting column `name`.
    pub fn has(&self, name: &str) -> bool {
        self.cells.iter().any(|(c, _)| matches!(c, Col::Setting(s) if s == name))
    }
    pub fn starts(&self) -> impl Iterator<Item = (&str, &str, &str)> {
        self.cells.iter().filter_map(|(c, v)| match c {
            Col::Start(e, n) => Some((e.as_str(), n.as_str(), v.as_str())),
            _ => None,
        })
    }
    pub fn timed(&self) -> impl Iterator<Item = (&str, &str, f64, &str)> {
        self.cells.iter().filter_map(|(c, v)| match c {
            Col::Timed(e, n, t) => Some((e.as_str(), n.as_str(), *t, v.as_str())),
            _ => None,
        })
    }
}

/// What a column name means, with `settings` the plain names the runner knows.
pub fn column(name: &str, settings: &[&str]) -> Result<Col> {
    let n = name.trim();
    if n == "run" {
        return Ok(Col::Run);
    }
    if settings.contains(&n) {
        return Ok(Col::Setting(n.to_string()));
    }
    let (var, time) = match n.rsplit_once('@') {
        Some((v, t)) => {
            let t: f64 = t
                .trim()
                .trim_end_matches('s')
                .parse()
                .map_err(|_| anyhow!("column '{n}': the time after @ is not a number"))?;
            if !(t >= 0.0 && t.is_finite()) {
                bail!("column '{n}': the time must be ≥ 0");
            }
            (v, Some(t))
        }
        None => (n, None),
    };
    let (e, v) = var.split_once('.').ok_or_else(|| {
        let plain: String = settings.iter().map(|s| format!("{s}, ")).collect();
        anyhow!("column '{n}': expected run, {plain}ELEMENT.VARIABLE or ELEMENT.VARIABLE@SECONDS")
    })?;
    Ok(match time {
        Some(t) => Col::Timed(e.into(), v.into(), t),
        None => Col::Start(e.into(), v.into()),
    })
}

/// 64-bit FNV-1a (stable across builds, unlike std's hasher).
fn fnv(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3))
}

/// The text a row's key is the hash of: its cells, as `[(Col, "value"), …]`.
fn key_text(cells: &[(Col, String)]) -> String {
    let parts: Vec<String> = cells.iter().map(|(c, v)| format!("({}, {v:?})", c.fingerprint())).collect();
    format!("[{}]", parts.join(", "))
}

/// Reads a scenario table. Errors of the whole file (header) fail; row problems of
/// the id (duplicates, characters) are returned per row.
pub fn read_table(path: &Path, settings: &[&str]) -> Result<(Vec<Row>, Vec<String>)> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    read_table_text(&text, &path.display().to_string(), settings)
}

/// [`read_table`] of the CSV text itself (`name` for the messages).
pub fn read_table_text(text: &str, name: &str, settings: &[&str]) -> Result<(Vec<Row>, Vec<String>)> {
    let mut rd = csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(text.as_bytes());
    let header = rd.headers()?.clone();
    let cols: Vec<Col> =
        header.iter().map(|h| column(h, settings)).collect::<Result<_>>().with_context(|| name.to_string())?;
    for (i, c) in cols.iter().enumerate() {
        if cols[..i].contains(c) {
            bail!("{name}: column '{}' appears twice", &header[i]);
        }
    }
    let mut rows = Vec::new();
    let mut bad = Vec::new();
    let mut seen = HashSet::new();
    for (i, rec) in rd.records().enumerate() {
        let line = i + 2;
        let rec = rec.with_context(|| format!("{name}: line {line}"))?;
        let mut cells = Vec::new();
        let mut id = (i + 1).to_string();
        for (c, v) in cols.iter().zip(rec.iter()) {
            if v.is_empty() {
                continue;
            }
            if *c == Col::Run {
                id = v.to_string();
            } else {
                cells.push((c.clone(), v.to_string()));
            }
        }
        let key = format!("{:016x}", fnv(&key_text(&cells)));
        if !id.chars().all(|c| c.is_ascii_alphanumeric() || "._-+".contains(c)) || id.starts_with('.') {
            bad.push(format!("line {line} (run {id}): the run id may only have letters, digits and . _ - +"));
        } else if !seen.insert(id.clone()) {
            bad.push(format!("line {line} (run {id}): the run id is used twice"));
        }
        rows.push(Row { line, id, cells, key });
    }
    Ok((rows, bad))
}

/// The values of a factor: `a,b,c`, `a..b` (integers), `a:b:step`.
pub fn values(s: &str) -> Result<Vec<String>> {
    let s = s.trim();
    let num = |x: &str| x.trim().parse::<f64>().map_err(|_| anyhow!("{s}: '{x}' is not a number"));
    if let Some((a, b)) = s.split_once("..") {
        let (a, b) = (
            a.trim().parse::<i64>().map_err(|_| anyhow!("{s}: a..b takes integers"))?,
            b.trim().parse::<i64>().map_err(|_| anyhow!("{s}: a..b takes integers"))?,
        );
        if b < a {
            bail!("{s}: empty range");
        }
        return Ok((a..=b).map(|i| i.to_string()).collect());
    }
    let p: Vec<&str> = s.split(':').collect();
    if p.len() == 3 {
        let (a, b, h) = (num(p[0])?, num(p[1])?, num(p[2])?);
        if h.is_nan() || h <= 0.0 || b < a {
            bail!("{s}: expected FROM:TO:STEP with STEP > 0 and TO ≥ FROM");
        }
        let n = ((b - a) / h + 1e-9).floor() as usize;
        // a + k·h, printed shortest (80:160:10 gives 80, 90, …; 0:1:0.1 gives 0.1, 0.2, …).
        return Ok((0..=n).map(|k| format!("{}", ((a + k as f64 * h) * 1e9).round() / 1e9)).collect());
    }
    Ok(s.split(',').map(|x| x.trim().to_string()).filter(|x| !x.is_empty()).collect())
}

/// A full-factorial table of `factors` (column name, values), the last factor varying
/// fastest, as CSV; runs are named r1, r2, … (zero-padded). Returns it and the number
/// of runs.
pub fn grid_csv(factors: &[(String, Vec<String>)]) -> Result<(String, usize)> {
    if factors.iter().any(|f| f.1.is_empty()) {
        bail!("a factor has no values");
    }
    let n: usize = factors.iter().map(|f| f.1.len()).product();
    let width = n.to_string().len();
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header = vec!["run".to_string()];
    header.extend(factors.iter().map(|f| f.0.clone()));
    w.write_record(&header)?;
    for i in 0..n {
        let mut rec = vec![format!("r{:0width$}", i + 1)];
        let mut k = i;
        let mut cells = vec![String::new(); factors.len()];
        for (j, f) in factors.iter().enumerate().rev() {
            cells[j] = f.1[k % f.1.len()].clone();
            k /= f.1.len();
        }
        rec.extend(cells);
        w.write_record(&rec)?;
    }
    let text = String::from_utf8(w.into_inner().map_err(|e| anyhow!("{e}"))?)?;
    Ok((text, n))
}

#[cfg(test)]
mod tests {
    use super::*;

    const SETTINGS: &[&str] = &["duration", "speed"];

    #[test]
    fn factor_values() {
        assert_eq!(values("0,0.5,0.9").unwrap(), ["0", "0.5", "0.9"]);
        assert_eq!(values("1..4").unwrap(), ["1", "2", "3", "4"]);
        assert_eq!(values("80:160:10").unwrap().len(), 9);
        assert_eq!(values("0:0.3:0.1").unwrap(), ["0", "0.1", "0.2", "0.3"]);
        assert!(values("5..1").is_err());
        assert!(values("1:0:1").is_err());
    }

    #[test]
    fn columns_of_a_table() {
        assert_eq!(column("e.failure@8", SETTINGS).unwrap(), Col::Timed("e".into(), "failure".into(), 8.0));
        assert_eq!(column("e.track.seed", SETTINGS).unwrap(), Col::Start("e".into(), "track.seed".into()));
        assert_eq!(column("run", SETTINGS).unwrap(), Col::Run);
        assert_eq!(column(" speed ", SETTINGS).unwrap(), Col::Setting("speed".into()));
        let e = column("seed", SETTINGS).unwrap_err().to_string();
        assert_eq!(e, "column 'seed': expected run, duration, speed, ELEMENT.VARIABLE or ELEMENT.VARIABLE@SECONDS");
        assert!(column("e.x@later", SETTINGS).is_err());
    }

    /// The key is the hash of the cells as the engine wrote them before the settings
    /// were the runner's: a journal of an older sweep still resumes.
    #[test]
    fn row_keys_are_those_of_older_journals() {
        let (rows, bad) = read_table_text("run,speed,e.x@2,f.y\nr1,80,0.5,3\n", "t", SETTINGS).unwrap();
        assert!(bad.is_empty());
        assert_eq!(
            key_text(&rows[0].cells),
            r#"[(Speed, "80"), (Timed("e", "x", 2.0), "0.5"), (Start("f", "y"), "3")]"#
        );
        assert_eq!(rows[0].key, format!("{:016x}", fnv(&key_text(&rows[0].cells))));
        assert_eq!(rows[0].number("speed").unwrap(), Some(80.0));
        assert_eq!(rows[0].number("duration").unwrap(), None);
        let (rows, _) = read_table_text("run,duration\nr1,long\n", "t", SETTINGS).unwrap();
        assert_eq!(rows[0].number("duration").unwrap_err().to_string(), "Duration = long: not a number");
    }

    #[test]
    fn ids_are_checked_per_row() {
        let (rows, bad) = read_table_text("run,speed\na,1\na,2\n.b,3\n", "t", SETTINGS).unwrap();
        assert_eq!(rows.len(), 3);
        assert_eq!(
            bad,
            [
                "line 3 (run a): the run id is used twice",
                "line 4 (run .b): the run id may only have letters, digits and . _ - +"
            ]
        );
        assert!(read_table_text("run,speed,speed\n", "t", SETTINGS).unwrap_err().to_string().contains("appears twice"));
    }

    #[test]
    fn a_grid_is_full_factorial_with_the_last_factor_fastest() {
        let f = vec![("speed".to_string(), values("80,90").unwrap()), ("e.x".to_string(), values("1..2").unwrap())];
        let (text, n) = grid_csv(&f).unwrap();
        assert_eq!(n, 4);
        assert_eq!(text, "run,speed,e.x\nr1,80,1\nr2,80,2\nr3,90,1\nr4,90,2\n");
        assert!(grid_csv(&[("speed".to_string(), vec![])]).is_err());
    }
}
