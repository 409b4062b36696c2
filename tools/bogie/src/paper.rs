//! `bogie paper`: Table 2 and Fig. 8 of Dumitriu (2019) from the two FMUs
//! ([`monitoring::paper`]).

use std::path::PathBuf;

use anyhow::{Context, Result};
use monitoring::paper::{SPEEDS, TABLE2};
use monitoring::system_run::Loaded;

#[derive(clap::Args)]
pub struct PaperArgs {
    /// Folder with the FMUs (default: <target>/fmu).
    #[arg(long)]
    pub fmu_dir: Option<PathBuf>,
    /// Output folder for table2.csv and fig8.svg.
    #[arg(long, default_value = "out/paper")]
    pub out: PathBuf,
    /// Track seed.
    #[arg(long)]
    pub seed: Option<i32>,
    /// Any detector start value NAME=VALUE (e.g. filter=false).
    #[arg(long = "detector-set", value_parser = parse_kv)]
    pub sets: Vec<(String, f64)>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

fn parse_kv(s: &str) -> Result<(String, f64), String> {
    let (k, v) = s.split_once('=').ok_or("expected NAME=VALUE")?;
    let v = match v {
        "true" => 1.0,
        "false" => 0.0,
        x => x.parse().map_err(|_| format!("'{x}' is not a number"))?,
    };
    Ok((k.to_string(), v))
}

pub fn run(a: &PaperArgs) -> Result<()> {
    let loaded = Loaded::monitoring(&packaging::workspace::fmu_dir(a.fmu_dir.as_deref(), "bogie paper")?)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let total = (TABLE2.len() * SPEEDS.len()) as u64;
    let pb = if a.quiet { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(total) };
    pb.set_style(
        indicatif::ProgressStyle::with_template("paper [{bar:40}] {pos}/{len} runs {elapsed} {msg}")
            .unwrap()
            .progress_chars("=> "),
    );
    let paper = monitoring::paper::run(&loaded, a.seed, &a.sets, &|done, msg| {
        pb.set_position(done);
        pb.set_message(msg);
    })?;
    pb.finish_and_clear();
    println!("Table 2: mean CCC at τ = −2a_b/V, window centres 6–14 s (window T = {} s)", paper.window);
    println!("{:<8} {:>7} | {:>8} {:>8} | {:>8} {:>8}", "damper", "failure", "117 ours", "paper", "137 ours", "paper");
    for (r, &(cond, _, degree, p117, p137)) in paper.ours.iter().zip(TABLE2.iter()) {
        let deg = if degree > 0.0 { format!("{:.0} %", degree * 100.0) } else { "–".into() };
        println!("{cond:<8} {deg:>7} | {:>8.3} {p117:>8.3} | {:>8.3} {p137:>8.3}", r[0], r[1]);
    }
    std::fs::write(a.out.join("table2.csv"), paper.table_csv())?;
    paper.figure(&a.out.join("fig8.svg"))?;
    println!("written: {}, {}", a.out.join("table2.csv").display(), a.out.join("fig8.svg").display());
    Ok(())
}
