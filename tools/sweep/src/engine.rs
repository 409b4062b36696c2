//! The sweep itself: check every row with a runner, run the rows not done yet on a
//! pool of threads, journal each, and write the summary in table order.

use crate::journal::{self, Summary};
use crate::parquet::{write_series, write_summary};
use crate::pool::pool;
use crate::series::Series;
use crate::table::Row;
use anyhow::{anyhow, Context, Result};
use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

/// A runner: checks rows and runs them; `State` is per worker thread.
pub trait Runner: Sync {
    type State;
    /// The output columns of the summary.
    fn columns(&self) -> Vec<String>;
    /// What is wrong with the row (empty: it can run).
    fn check(&self, row: &Row) -> Vec<String>;
    fn state(&self) -> Result<Self::State>;
    /// Runs the row: the output values, or the error that stopped it; with `series`,
    /// also the time series.
    fn run(&self, st: &mut Self::State, row: &Row, series: bool) -> Result<(Vec<Option<f64>>, Option<Series>)>;
}

/// How a sweep runs.
#[derive(Clone, Debug)]
pub struct Options {
    pub threads: usize,
    /// Also write every run's time series, `DIR/series/<run>.parquet`.
    pub series: bool,
    /// No progress bar.
    pub quiet: bool,
    /// The first field of the journal: whose journal it is (a journal with another is
    /// refused).
    pub journal_magic: String,
}

/// Checks every row; the problems, one line per bad row (after `bad`, the table's
/// own), in line order.
pub fn check_rows<R: Runner>(runner: &R, rows: &[Row], mut bad: Vec<String>) -> Vec<String> {
    for r in rows {
        let p = runner.check(r);
        if !p.is_empty() {
            bad.push(format!("line {} (run {}): {}", r.line, r.id, p.join("; ")));
        }
    }
    bad.sort_by_key(|l| l.split_whitespace().nth(1).and_then(|n| n.parse::<usize>().ok()));
    bad
}

/// Runs one row with a runner: the summary (and the time series if asked).
pub fn run_row<R: Runner>(runner: &R, st: &mut Result<R::State>, row: &Row, series: bool) -> (Summary, Option<Series>) {
    let t0 = Instant::now();
    let r = match st {
        Ok(s) => runner.run(s, row, series),
        Err(e) => Err(anyhow!("{e:#}")),
    };
    let wall_s = t0.elapsed().as_secs_f64();
    let (ok, error, values, run) = match r {
        Ok((v, run)) => (true, None, v, run),
        Err(e) => (false, Some(format!("{e:#}")), vec![None; runner.columns().len()], None),
    };
    (Summary { id: row.id.clone(), key: row.key.clone(), ok, error, wall_s, values }, run)
}

/// What a sweep did.
pub struct Report {
    pub total: usize,
    pub skipped: usize,
    pub ran: usize,
    pub failed: usize,
    pub summary: PathBuf,
}

/// Runs the rows not done yet, journaling each, then writes the summary Parquet.
pub fn sweep<R: Runner>(runner: &R, rows: &[Row], out: &Path, opt: &Options) -> Result<Report> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let columns = runner.columns();
    let (done, journal) = journal::open(out, &opt.journal_magic, &columns)?;
    let mut by_id: HashMap<String, Summary> = HashMap::new();
    for s in done {
        by_id.entry(s.id.clone()).or_insert(s);
    }
    let todo: Vec<&Row> = rows.iter().filter(|r| by_id.get(&r.id).map_or(true, |s| s.key != r.key)).collect();
    for r in &todo {
        by_id.remove(&r.id);
    }
    if opt.series {
        std::fs::create_dir_all(out.join("series"))?;
    }
    let journal = Mutex::new(journal);
    let results: Mutex<Vec<Summary>> = Mutex::new(Vec::new());
    let first_error: Mutex<Option<anyhow::Error>> = Mutex::new(None);
    pool(
        &todo,
        opt.threads,
        "runs",
        opt.quiet,
        || runner.state(),
        |st, row| {
            let (s, run) = run_row(runner, st, row, opt.series);
            let w = match run {
                Some(run) => write_series(&out.join("series"), &row.id, &run),
                None => Ok(()),
            };
            (s, w)
        },
        |_, (s, w)| {
            let r = w.and_then(|_| {
                let mut j = journal.lock().unwrap();
                j.write_all(s.line().as_bytes())?;
                j.flush()?;
                Ok(())
            });
            match r {
                Ok(()) => results.lock().unwrap().push(s),
                Err(e) => {
                    first_error.lock().unwrap().get_or_insert(e);
                }
            }
        },
    );
    if let Some(e) = first_error.into_inner().unwrap() {
        return Err(e.context(format!("writing the results to {}", out.display())));
    }
    let new = results.into_inner().unwrap();
    let failed = new.iter().filter(|s| !s.ok).count();
    let ran = new.len();
    for s in new {
        by_id.insert(s.id.clone(), s);
    }
    let ordered: Vec<&Summary> = rows.iter().filter_map(|r| by_id.get(&r.id)).collect();
    let summary = out.join("summary.parquet");
    write_summary(&summary, &columns, &ordered)?;
    Ok(Report { total: rows.len(), skipped: rows.len() - todo.len(), ran, failed, summary })
}

#[cfg(all(test, not(windows)))]
mod tests {
    use super::*;
    use crate::table::read_table_text;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// Doubles the setting `x`; fails on a negative one; counts its runs.
    struct Double(AtomicUsize);

    impl Runner for Double {
        type State = ();
        fn columns(&self) -> Vec<String> {
            vec!["twice".into()]
        }
        fn check(&self, row: &Row) -> Vec<String> {
            if row.number("x").is_err() {
                vec!["x: not a number".into()]
            } else {
                vec![]
            }
        }
        fn state(&self) -> Result<()> {
            Ok(())
        }
        fn run(&self, _: &mut (), row: &Row, _: bool) -> Result<(Vec<Option<f64>>, Option<Series>)> {
            self.0.fetch_add(1, Ordering::Relaxed);
            let x = row.number("x")?.unwrap_or(0.0);
            anyhow::ensure!(x >= 0.0, "negative");
            Ok((vec![Some(2.0 * x)], None))
        }
    }

    /// A sweep runs every row once, and again only the rows whose cells changed;
    /// errors are summary rows, not a failed sweep.
    #[test]
    fn a_sweep_resumes_and_reruns_only_changed_rows() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("out");
        let opt = Options { threads: 2, series: false, quiet: true, journal_magic: "#test-journal-1".into() };
        let r = Double(AtomicUsize::new(0));
        let (rows, bad) = read_table_text("run,x\na,1\nb,-1\nc,3\n", "t", &["x"]).unwrap();
        assert!(check_rows(&r, &rows, bad).is_empty());
        let rep = sweep(&r, &rows, &dir, &opt).unwrap();
        assert_eq!((rep.total, rep.skipped, rep.ran, rep.failed), (3, 0, 3, 1));
        let (rows, _) = read_table_text("run,x\na,1\nb,-1\nc,4\n", "t", &["x"]).unwrap();
        let rep = sweep(&r, &rows, &dir, &opt).unwrap();
        assert_eq!((rep.skipped, rep.ran), (2, 1), "only the changed row c runs again");
        assert_eq!(r.0.load(Ordering::Relaxed), 4);
        let journal = std::fs::read_to_string(dir.join(journal::JOURNAL)).unwrap();
        assert!(journal.starts_with("#test-journal-1\ttwice\n"));
        let other = Options { journal_magic: "#other-1".into(), ..opt };
        assert!(sweep(&r, &rows, &dir, &other).is_err(), "another program's journal is refused");
        let (rows, bad) = read_table_text("run,x\na,one\n", "t", &["x"]).unwrap();
        assert_eq!(check_rows(&r, &rows, bad), ["line 2 (run a): x: not a number"]);
    }
}
