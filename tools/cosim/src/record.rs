//! Recorders: where the master's rows go ([`Recorder`], the interface, is the
//! master's).
//!
//! - [`NoRecorder`]: nothing (the exchange alone, for benchmarks);
//! - [`MemoryRecorder`]: the rows in memory, for a caller that analyses them;
//! - [`CsvRecorder`]: the rows written to a CSV file as they come, so memory stays the
//!   same however long the run (rows kept in memory can be replayed into it, as
//!   `bogie simulate` writes its file); [`csv_line`] and [`csv_header`] are its
//!   formatting.

use crate::error::{BoxError, Error, ErrorKind, Result};
use crate::master::Recorder;
use crate::variables::Kind;
use std::io::Write;

/// Keeps nothing (for benchmarks: the exchange without output writing).
pub struct NoRecorder;
impl Recorder for NoRecorder {
    fn record(&mut self, _: f64, _: &[f64], _: &[String]) -> Result<(), BoxError> {
        Ok(())
    }
    fn all_outputs(&self) -> bool {
        false
    }
}

/// Outputs in a Vec, every `every`-th communication point; String outputs too if
/// made [`MemoryRecorder::with_strings`] (one Vec per row, in `texts`).
pub struct MemoryRecorder {
    pub every: usize,
    pub rows: Vec<(f64, Vec<f64>)>,
    pub texts: Vec<Vec<String>>,
    strings: bool,
    n: usize,
}
impl MemoryRecorder {
    pub fn new(every: usize) -> Self {
        MemoryRecorder { every: every.max(1), rows: Vec::new(), texts: Vec::new(), strings: false, n: 0 }
    }
    pub fn with_strings(mut self) -> Self {
        self.strings = true;
        self
    }
    fn push(&mut self, t: f64, v: &[f64], s: &[String]) {
        self.rows.push((t, v.to_vec()));
        if self.strings {
            self.texts.push(s.to_vec());
        }
    }
}
impl Recorder for MemoryRecorder {
    fn record(&mut self, t: f64, v: &[f64], s: &[String]) -> Result<(), BoxError> {
        if self.n % self.every == 0 {
            self.push(t, v, s);
        }
        self.n += 1;
        Ok(())
    }
    fn record_final(&mut self, t: f64, v: &[f64], s: &[String]) -> Result<(), BoxError> {
        self.push(t, v, s);
        Ok(())
    }
    fn strings(&self) -> bool {
        self.strings
    }
}

/// One CSV row as text, ending in `\n`: the time, then each numeric output in its
/// type's natural form (Reals as the shortest text that reads back to the same bits,
/// Integers and Enumerations as integers, Booleans as 0 or 1, so that numeric readers
/// such as fmpy's `read_csv` take every column), then the String outputs, quoted as
/// RFC 4180 asks where they hold a comma, a quote or a line break (the csv crate's
/// rule). `line` is the caller's buffer, cleared first: no allocation per cell.
pub fn csv_line(line: &mut String, t: f64, values: &[f64], kinds: &[Kind], strings: &[String]) {
    use std::fmt::Write as _;
    line.clear();
    let _ = write!(line, "{t:?}");
    for (x, k) in values.iter().zip(kinds) {
        let _ = match k {
            Kind::Real | Kind::String => write!(line, ",{x:?}"),
            Kind::Integer | Kind::Enumeration | Kind::Boolean => write!(line, ",{}", *x as i64),
        };
    }
    for s in strings {
        line.push(',');
        push_field(line, s);
    }
    line.push('\n');
}

/// The header row: the names, quoted where they need it (a name such as `x[1,2]`).
pub fn csv_header<'a>(line: &mut String, names: impl IntoIterator<Item = &'a str>) {
    line.clear();
    for (i, n) in names.into_iter().enumerate() {
        if i > 0 {
            line.push(',');
        }
        push_field(line, n);
    }
    line.push('\n');
}

fn push_field(line: &mut String, s: &str) {
    if !s.bytes().any(|b| matches!(b, b',' | b'"' | b'\r' | b'\n')) {
        line.push_str(s);
        return;
    }
    line.push('"');
    for c in s.chars() {
        if c == '"' {
            line.push('"');
        }
        line.push(c);
    }
    line.push('"');
}

/// Writes every `every`-th row (and the final row of a run an FMU ended) to CSV as it
/// comes, as [`csv_line`] forms it, under a [`csv_header`] of `time` and the column
/// names. Give it a buffered writer (`std::io::BufWriter`): it writes one line at a time.
pub struct CsvRecorder<W: Write> {
    w: W,
    kinds: Vec<Kind>,
    every: usize,
    strings: bool,
    n: usize,
    rows: u64,
    line: String,
}

impl<W: Write> CsvRecorder<W> {
    /// A recorder whose header is `time`, `columns` (the numeric outputs, of types
    /// `kinds`: a [`System`](crate::master::System)'s `columns` and `kinds`), then
    /// `string_columns`; String outputs are read and written only if there are any.
    pub fn new(mut w: W, columns: &[String], kinds: &[Kind], string_columns: &[String], every: usize) -> Result<Self> {
        if columns.len() != kinds.len() {
            return Err(Error::new(ErrorKind::Experiment(format!(
                "CSV recorder: {} columns but {} types",
                columns.len(),
                kinds.len()
            ))));
        }
        let mut line = String::new();
        csv_header(&mut line, std::iter::once("time").chain(columns.iter().chain(string_columns).map(String::as_str)));
        w.write_all(line.as_bytes()).map_err(|e| Error::new(ErrorKind::Io(e)))?;
        Ok(CsvRecorder {
            w,
            kinds: kinds.to_vec(),
            every: every.max(1),
            strings: !string_columns.is_empty(),
            n: 0,
            rows: 0,
            line,
        })
    }

    /// Rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Flushes the rows and gives the writer back.
    pub fn finish(mut self) -> Result<W> {
        self.w.flush().map_err(|e| Error::new(ErrorKind::Io(e)))?;
        Ok(self.w)
    }

    fn write(&mut self, t: f64, values: &[f64], strings: &[String]) -> Result<(), BoxError> {
        csv_line(&mut self.line, t, values, &self.kinds, strings);
        self.w.write_all(self.line.as_bytes())?;
        self.rows += 1;
        Ok(())
    }
}

impl<W: Write> Recorder for CsvRecorder<W> {
    fn record(&mut self, t: f64, values: &[f64], strings: &[String]) -> Result<(), BoxError> {
        let keep = self.n % self.every == 0;
        self.n += 1;
        if keep {
            self.write(t, values, strings)?;
        }
        Ok(())
    }
    fn record_final(&mut self, t: f64, values: &[f64], strings: &[String]) -> Result<(), BoxError> {
        self.write(t, values, strings)
    }
    fn strings(&self) -> bool {
        self.strings
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every `every`-th row and the final one, each type in its form, Strings quoted
    /// only where CSV needs it.
    #[test]
    fn csv_rows_are_written_as_they_come() {
        let cols = ["e.x".to_string(), "e.n".to_string(), "e.b".to_string()];
        let kinds = [Kind::Real, Kind::Integer, Kind::Boolean];
        let mut rec = CsvRecorder::new(Vec::new(), &cols, &kinds, &["e.s".to_string()], 2).unwrap();
        assert!(rec.strings());
        for k in 0..5 {
            let t = k as f64 * 0.1;
            rec.record(t, &[0.1 * k as f64, k as f64, (k % 2) as f64], &[format!("a,{k}")]).unwrap();
        }
        rec.record_final(0.45, &[1.0 / 3.0, -7.0, 1.0], &["plain".into()]).unwrap();
        assert_eq!(rec.rows(), 4);
        let text = String::from_utf8(rec.finish().unwrap()).unwrap();
        assert_eq!(
            text,
            "time,e.x,e.n,e.b,e.s\n\
             0.0,0.0,0,0,\"a,0\"\n\
             0.2,0.2,2,0,\"a,2\"\n\
             0.4,0.4,4,0,\"a,4\"\n\
             0.45,0.3333333333333333,-7,1,plain\n"
        );
        assert!(CsvRecorder::new(Vec::new(), &cols, &kinds[..2], &[], 1).is_err());
    }

    /// Quoting as the csv crate does it (an independent writer), for texts with every
    /// special byte, in names and in String outputs.
    #[test]
    fn quoting_is_the_csv_crates() {
        let texts = ["", "plain", "a,b", "say \"hi\"", "two\nlines", "cr\rhere", "\"", ",", "é, ü \"x\"\r\n", "x[1,2]"];
        for (i, a) in texts.iter().enumerate() {
            for b in &texts[i..] {
                let strings = [a.to_string(), b.to_string()];
                let mut w = csv::Writer::from_writer(Vec::new());
                w.write_record(["0.5", "2", a, b]).unwrap();
                let want = String::from_utf8(w.into_inner().unwrap()).unwrap();
                let mut line = String::new();
                csv_line(&mut line, 0.5, &[2.0], &[Kind::Integer], &strings);
                assert_eq!(line, want, "{a:?}, {b:?}");
                csv_header(&mut line, ["0.5", "2", a, b]);
                assert_eq!(line, want, "header {a:?}, {b:?}");
            }
        }
    }
}
