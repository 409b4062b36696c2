//! The journal, `DIR/runs.tsv`: one line per finished run, appended and flushed as it
//! finishes, so that a sweep started again on the same folder skips what is done.

use anyhow::{bail, Result};
use std::io::{BufRead, Write};
use std::path::Path;

/// A run's summary row.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    pub id: String,
    pub key: String,
    pub ok: bool,
    pub error: Option<String>,
    pub wall_s: f64,
    pub values: Vec<Option<f64>>,
}

/// The journal's file name in the output folder.
pub const JOURNAL: &str = "runs.tsv";

fn escape(s: &str) -> String {
    s.replace('\\', "\\\\").replace('\t', "\\t").replace('\n', "\\n").replace('\r', "\\r")
}

fn unescape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    let mut it = s.chars();
    while let Some(c) = it.next() {
        if c == '\\' {
            match it.next() {
                Some('t') => o.push('\t'),
                Some('n') => o.push('\n'),
                Some('r') => o.push('\r'),
                Some(x) => o.push(x),
                None => {}
            }
        } else {
            o.push(c);
        }
    }
    o
}

impl Summary {
    /// One journal line (ends with END: a line cut short by a kill is not taken).
    pub fn line(&self) -> String {
        let mut f = vec![
            escape(&self.id),
            self.key.clone(),
            if self.ok { "ok".into() } else { "error".into() },
            escape(self.error.as_deref().unwrap_or("")),
            format!("{:?}", self.wall_s),
        ];
        f.extend(self.values.iter().map(|v| v.map(|x| format!("{x:?}")).unwrap_or_default()));
        f.push("END".into());
        f.join("\t") + "\n"
    }

    /// A journal line of `n` values back (`None`: not a whole line).
    pub fn parse(l: &str, n: usize) -> Option<Summary> {
        let f: Vec<&str> = l.split('\t').collect();
        if f.len() != n + 6 || f[n + 5] != "END" {
            return None;
        }
        let values = f[5..5 + n]
            .iter()
            .map(|s| if s.is_empty() { Some(None) } else { s.parse().ok().map(Some) })
            .collect::<Option<Vec<_>>>()?;
        Some(Summary {
            id: unescape(f[0]),
            key: f[1].into(),
            ok: f[2] == "ok",
            error: (!f[3].is_empty()).then(|| unescape(f[3])),
            wall_s: f[4].parse().ok()?,
            values,
        })
    }
}

/// Reads the journal of `dir` (the runs done), or creates it with the header; `magic`
/// is its first field (which program's journal it is).
pub fn open(dir: &Path, magic: &str, columns: &[String]) -> Result<(Vec<Summary>, std::fs::File)> {
    let path = dir.join(JOURNAL);
    let header = format!("{magic}\t{}", columns.iter().map(|c| escape(c)).collect::<Vec<_>>().join("\t"));
    let mut done = Vec::new();
    if path.exists() {
        let f = std::io::BufReader::new(std::fs::File::open(&path)?);
        let mut lines = f.lines();
        let first = lines.next().transpose()?.unwrap_or_default();
        if first != header {
            bail!(
                "{} holds a sweep with other summary columns ({}); use another --out",
                path.display(),
                first.split('\t').skip(1).collect::<Vec<_>>().join(", ")
            );
        }
        for l in lines {
            if let Some(s) = Summary::parse(&l?, columns.len()) {
                done.push(s);
            }
        }
        // A line cut short by a kill has no newline: start the next one on a new line.
        let bytes = std::fs::read(&path)?;
        let mut file = std::fs::OpenOptions::new().append(true).open(&path)?;
        if bytes.last() != Some(&b'\n') {
            file.write_all(b"\n")?;
        }
        Ok((done, file))
    } else {
        let mut file = std::fs::File::create(&path)?;
        file.write_all(format!("{header}\n").as_bytes())?;
        Ok((done, file))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn journal_lines_round_trip_and_cut_lines_are_refused() {
        let s = Summary {
            id: "r1".into(),
            key: "k".into(),
            ok: false,
            error: Some("a\tb\nc \\ d".into()),
            wall_s: 0.25,
            values: vec![Some(0.1 + 0.2), None],
        };
        let l = s.line();
        assert_eq!(Summary::parse(l.trim_end_matches('\n'), 2), Some(s));
        assert_eq!(Summary::parse(&l[..l.len() - 3], 2), None, "a line without END is not taken");
    }
}
