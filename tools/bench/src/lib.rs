//! `bogie bench [--quick]`: every row of the benchmark table in one invocation.
//!
//! The FMUs are loaded from their packed `.fmu` archives through the FMI 2.0 C API
//! (the `fmi` crate: unzip, parse, dlopen), exactly as any master would use them.
//! Each Rust row runs in a child process (`bogie bench --row NAME`), so its peak
//! memory (VmHWM) is its own; the fmpy and scipy rows come from
//! `tools/python/bench.py` (Python from `$PY`, else `.venv/bin/python`).
//!
//! Timings are the best of the repeats. The table gives ratios to our own row
//! (BogieTrack alone at 2048 Hz, or the coupled system in the `bogie` master).

mod capi;
mod clock;
mod report;
mod row;
mod rows;

use anyhow::{anyhow, bail, Context, Result};
use packaging::Workspace;
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use capi::Fmu;
use report::{load_avg, machine, print_table};
use row::Row;
use rows::{run_row, rust_rows, Plan};

/// What to run (the options of `bogie bench`).
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// Short runs and few repeats (what CI runs).
    pub quick: bool,
    /// Folder of BogieTrack.fmu and CccDetector.fmu (default: the checkout's).
    pub fmu_dir: Option<PathBuf>,
    /// Skip the fmpy and scipy rows.
    pub no_python: bool,
    /// Only the rows of these names (the table's; empty: all). The Python rows run
    /// only if a name is not one of this program's rows.
    pub rows: Vec<String>,
    /// Run one row in this process and print its result as one line (the child
    /// processes: `bogie bench --row NAME --fmu-dir DIR [--quick]`).
    pub row: Option<String>,
    /// Simulated seconds of the BogieTrack-alone rows (for profiling).
    pub sim: Option<f64>,
}

fn fmu_dir(ws: &Workspace, args: &Options) -> PathBuf {
    if let Some(d) = &args.fmu_dir {
        return d.clone();
    }
    let own = ws.fmu_dir();
    if own.join("BogieTrack.fmu").exists() {
        own
    } else {
        ws.root.join("target").join("fmu")
    }
}

fn python(ws: &Workspace) -> PathBuf {
    if let Some(p) = std::env::var_os("PY") {
        return PathBuf::from(p);
    }
    let venv = ws.root.join(".venv/bin/python");
    if venv.exists() {
        venv
    } else {
        PathBuf::from("python3")
    }
}

/// Runs the benchmark: every row in a child process of this program, then the Python
/// rows, and prints the table; with `args.row`, that one row. Needs the checkout `ws`
/// (its packed FMUs, tools/python and .venv).
pub fn run(ws: &Workspace, args: &Options) -> Result<()> {
    let dir = fmu_dir(ws, args);
    let plan = Plan {
        quick: args.quick,
        repeats: if args.quick { 3 } else { 7 },
        sim: args.sim,
        python: python(ws),
        python_dir: ws.root.join("tools/python"),
    };
    if let Some(name) = &args.row {
        let row = run_row(&dir, name, &plan)?;
        println!("{}", row.line());
        return Ok(());
    }
    let t_all = Instant::now();
    if !dir.join("BogieTrack.fmu").exists() {
        bail!("{} not found: run `bogie pack` first", dir.join("BogieTrack.fmu").display());
    }
    let det_path = dir.join("CccDetector.fmu");
    let detector = if det_path.exists() { Some(Fmu::load(&det_path)?) } else { None };
    println!("bogie bench{}: FMUs from {}", if args.quick { " --quick" } else { "" }, dir.display());
    println!("machine: {}; load average before: {}", machine(), load_avg());
    if detector.is_none() {
        println!("note: {} does not exist: the coupled and detector rows are skipped", det_path.display());
    }
    let exe = std::env::current_exe()?;
    let ours = rust_rows(args.quick, detector.as_ref());
    let wanted = |name: &str| args.rows.is_empty() || args.rows.iter().any(|r| r == name);
    // Every row name this run knows (ours, then the Python rows as they report), for the
    // message when a requested name is none of them.
    let mut known = ours.clone();
    let no_row = |names: Vec<&str>, known: &[String]| {
        anyhow!("no row named {} (this run's rows: {})", names.join(", "), known.join(", "))
    };
    // A requested name that is not ours can only be a Python row.
    let not_ours: Vec<&str> = args.rows.iter().map(String::as_str).filter(|r| !ours.iter().any(|o| o == r)).collect();
    if args.no_python && !not_ours.is_empty() {
        return Err(no_row(not_ours, &known));
    }
    let python_wanted = !args.no_python && (args.rows.is_empty() || !not_ours.is_empty());
    let mut rows = Vec::new();
    for name in ours.iter().filter(|n| wanted(n)) {
        let mut cmd = Command::new(&exe);
        cmd.args(["bench", "--row", name, "--fmu-dir"]).arg(&dir);
        if args.quick {
            cmd.arg("--quick");
        }
        let out = cmd.output().with_context(|| format!("running row {name}"))?;
        let text = String::from_utf8_lossy(&out.stdout);
        match text.lines().find_map(Row::parse) {
            Some(r) if out.status.success() => {
                eprintln!("{}", r.progress_line());
                rows.push(r)
            }
            _ => println!("row {name} failed: {}", String::from_utf8_lossy(&out.stderr).trim()),
        }
    }
    if python_wanted {
        let script = ws.root.join("tools/python/bench.py");
        let mut cmd = Command::new(&plan.python);
        cmd.arg(&script).arg("--fmu-dir").arg(&dir);
        if args.quick {
            cmd.arg("--quick");
        }
        match cmd.output() {
            Ok(out) => {
                let text = String::from_utf8_lossy(&out.stdout);
                for r in text.lines().filter_map(Row::parse) {
                    known.push(r.name.clone());
                    if wanted(&r.name) {
                        eprintln!("{}", r.progress_line());
                        rows.push(r);
                    }
                }
                for l in text.lines().filter(|l| l.starts_with("NOTE")) {
                    println!("{}", l.trim_start_matches("NOTE").trim());
                }
                if !out.status.success() {
                    println!(
                        "python rows: {} failed: {}",
                        script.display(),
                        String::from_utf8_lossy(&out.stderr).trim()
                    );
                }
            }
            Err(e) => println!("python rows skipped: {} ({e})", plan.python.display()),
        }
    }
    let missing: Vec<&str> =
        args.rows.iter().map(String::as_str).filter(|n| !rows.iter().any(|r| r.name == *n)).collect();
    if !missing.is_empty() {
        return Err(no_row(missing, &known));
    }
    print_table(&rows);
    println!("load average after: {}; bench took {:.1} s", load_avg(), t_all.elapsed().as_secs_f64());
    Ok(())
}
