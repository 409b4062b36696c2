//! `bogie simulate`: the monitoring system (BogieTrack → CccDetector), or any SSP system
//! with monitored bogies (the whole vehicle: two BogieTracks, two detectors), in our
//! master.
//!
//! Writes `DIR/results.csv` (`time`, then `<element>.<output>`), the plots
//! `accelerations.svg`, `spectra.svg`, `ccc.svg` of each monitored bogie (prefixed
//! `<detector>-` when the system has more than one), `DIR/summary.txt`, and prints the
//! summary: RMS, mean CCC, verdict and alarm time of each.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use monitoring::run_report::{limits_of, plots, seed_of, verdict};
use monitoring::system_run::{write_csv, Failure, Loaded, Ramp, Scenario, Speed};

#[derive(clap::Args, Clone, Debug)]
pub struct SimulateArgs {
    /// Run the system of this SSP package (default: the built-in monitoring system
    /// with the FMUs in --fmu-dir).
    #[arg(long)]
    pub ssp: Option<PathBuf>,
    /// Folder with BogieTrack.fmu and CccDetector.fmu (default: <target>/fmu).
    #[arg(long)]
    pub fmu_dir: Option<PathBuf>,
    /// Constant speed in km/h.
    #[arg(long, conflicts_with = "speed_profile")]
    pub speed: Option<f64>,
    /// Speed profile: CSV with columns `time` (s) and `speed` (km/h), linearly interpolated.
    #[arg(long)]
    pub speed_profile: Option<PathBuf>,
    /// Damper failure [ELEMENT:]AXLE:DEGREE[@SECONDS], e.g. 2:0.7@10 (axle 2, 70 %, from
    /// t = 10 s) or rear:1:0.5 (the BogieTrack element `rear`; default: the first); a
    /// wearing damper [ELEMENT:]AXLE:FROM→TO@START..END, e.g. 2:0→0.6@60..1260 (axle 2
    /// from 0 at 60 s to 60 % at 1260 s, linearly; `->` for `→`).
    #[arg(long = "failure", value_parser = parse_failure)]
    pub failures: Vec<Failure>,
    /// Track seed (track.seed).
    #[arg(long)]
    pub seed: Option<i32>,
    /// Largest track irregularity amplitude η_adm in m (track.eta_adm).
    #[arg(long)]
    pub eta_adm: Option<f64>,
    /// Simulated time in s.
    #[arg(long, default_value_t = 20.0)]
    pub duration: f64,
    /// Communication step in s.
    #[arg(long, default_value_t = monitoring::DEFAULT_STEP)]
    pub step: f64,
    /// Interval of the rows in results.csv, in s (a multiple of the step; default: every step).
    #[arg(long)]
    pub output_interval: Option<f64>,
    /// Any start value, ELEMENT.VARIABLE=VALUE (e.g. detector.window=8).
    #[arg(long = "set", value_parser = parse_set)]
    pub sets: Vec<(String, String, f64)>,
    /// Output folder.
    #[arg(long, default_value = "out/simulate")]
    pub out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Print every message the FMUs log.
    #[arg(long)]
    pub verbose: bool,
    /// 2: the elements at the head of the system (the bogie) step on a second thread,
    /// up to a block of steps ahead of the others; the results are the same bit for
    /// bit, the run takes less wall time on an idle machine with two cores.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2))]
    pub threads: u8,
}

fn parse_failure(s: &str) -> Result<Failure, String> {
    // ELEMENT: first when there are two colons.
    let (element, s) = match s.split_once(':') {
        Some((e, rest)) if rest.contains(':') => (Some(e.trim().to_string()), rest),
        _ => (None, s),
    };
    let (a, rest) =
        s.split_once(':').ok_or("expected [ELEMENT:]AXLE:DEGREE[@SECONDS], e.g. 1:0.7, 2:0.5@10 or rear:1:0.7")?;
    let axle: u8 = a.trim().parse().map_err(|_| format!("axle '{a}' is not 1 or 2"))?;
    if axle != 1 && axle != 2 {
        return Err(format!("axle {axle}: the bogie has axles 1 and 2"));
    }
    let (d, t) = rest.split_once('@').map(|(d, t)| (d, Some(t))).unwrap_or((rest, None));
    let parse_degree = |d: &str| -> Result<f64, String> {
        let mut degree: f64 =
            d.trim().trim_end_matches('%').parse().map_err(|_| format!("failure degree '{d}' is not a number"))?;
        if d.trim().ends_with('%') || degree > 1.0 {
            degree /= 100.0; // 70 means 70 %
        }
        if !(0.0..=1.0).contains(&degree) {
            return Err(format!("failure degree {d} is outside 0–1 (or 0–100 %)"));
        }
        Ok(degree)
    };
    let parse_time = |t: &str| -> Result<f64, String> {
        let time = t
            .trim()
            .trim_end_matches('s')
            .parse::<f64>()
            .map_err(|_| format!("time '{t}' is not a number of seconds"))?;
        if !(time >= 0.0 && time.is_finite()) {
            return Err(format!("failure time {time} s must be ≥ 0"));
        }
        Ok(time)
    };
    // A wearing damper: FROM→TO@START..END (or FROM->TO).
    let ramp = d.split_once('→').or_else(|| d.split_once("->"));
    let (from, degree) = match ramp {
        Some((a, b)) => (Some(parse_degree(a)?), parse_degree(b)?),
        None => (None, parse_degree(d)?),
    };
    let (time, until) = match (t, from.is_some()) {
        (Some(t), true) => {
            let (a, b) = t
                .split_once("..")
                .ok_or(format!("a ramp {d} needs its times, e.g. @60..1260 (from 60 s to 1260 s)"))?;
            (parse_time(a)?, Some(parse_time(b)?))
        }
        (None, true) => return Err(format!("a ramp {d} needs its times, e.g. @60..1260 (from 60 s to 1260 s)")),
        (Some(t), false) => (parse_time(t)?, None),
        (None, false) => (0.0, None),
    };
    let ramp = match (from, until) {
        (Some(from), Some(until)) if until > time => Some(Ramp { from, until }),
        (Some(_), Some(until)) => return Err(format!("the ramp must end after it starts ({time} s): {until} s")),
        _ => None,
    };
    Ok(Failure { axle, degree, time, element, ramp })
}

fn parse_set(s: &str) -> Result<(String, String, f64), String> {
    let (k, v) = s.split_once('=').ok_or("expected ELEMENT.VARIABLE=VALUE")?;
    let (e, var) = k.split_once('.').ok_or("expected ELEMENT.VARIABLE=VALUE")?;
    let v = match v.trim() {
        "true" => 1.0,
        "false" => 0.0,
        x => x.parse().map_err(|_| format!("'{x}' is not a number"))?,
    };
    Ok((e.to_string(), var.to_string(), v))
}

pub fn scenario_of(a: &SimulateArgs) -> Result<Scenario> {
    let speed = match (&a.speed_profile, a.speed) {
        (Some(p), _) => Speed::read_profile(p)?,
        (None, Some(v)) => {
            if !(v >= 0.0 && v.is_finite()) {
                bail!("--speed {v}: must be ≥ 0 km/h");
            }
            Speed::Constant(v / 3.6)
        }
        (None, None) => Speed::Constant(bogie_core::variables::start::V),
    };
    let every = match a.output_interval {
        None => 1,
        Some(dt) => {
            let k = (dt / a.step).round();
            if k < 1.0 || ((dt / a.step) - k).abs() > 1e-6 * k {
                bail!("--output-interval {dt} s must be a whole multiple of --step {} s", a.step);
            }
            k as usize
        }
    };
    Ok(Scenario {
        speed,
        failures: a.failures.clone(),
        seed: a.seed,
        eta_adm: a.eta_adm,
        duration: a.duration,
        step: a.step,
        every,
        sets: a.sets.clone(),
        events: vec![],
    })
}

pub fn progress_bar(quiet: bool, label: &str) -> Box<dyn FnMut(u64, u64)> {
    if quiet {
        return Box::new(|_, _| {});
    }
    let pb = indicatif::ProgressBar::new(1);
    pb.set_style(
        indicatif::ProgressStyle::with_template("{prefix} [{bar:40}] {percent:>3}% {elapsed}")
            .unwrap()
            .progress_chars("=> "),
    );
    pb.set_prefix(label.to_string());
    Box::new(move |k, n| {
        pb.set_length(n);
        pb.set_position(k);
        if k == n {
            pb.finish_and_clear();
        }
    })
}

pub fn run(a: &SimulateArgs) -> Result<()> {
    cosim::fmu::set_verbose(a.verbose);
    let sc = scenario_of(a)?;
    let loaded = match &a.ssp {
        Some(p) => Loaded::ssp(p)?,
        None => Loaded::monitoring(&packaging::workspace::fmu_dir(a.fmu_dir.as_deref(), "bogie simulate")?)?,
    };
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let t0 = std::time::Instant::now();
    let mut pb = progress_bar(a.quiet, "simulate");
    let run = loaded.run_on(&sc, a.threads, &mut *pb)?;
    let wall = t0.elapsed().as_secs_f64();
    let csv_path = a.out.join("results.csv");
    write_csv(&csv_path, &run)?;
    if let Some(e) = run.error {
        let last = run.table.rows.last().map(|r| r.0).unwrap_or(0.0);
        return Err(e.context(format!(
            "the run stopped; {} rows up to t = {last} s kept in {}",
            run.table.rows.len(),
            csv_path.display()
        )));
    }
    let pairs = loaded.pairs();
    if pairs.is_empty() {
        bail!("the system has no CccDetector whose a1 comes from a BogieTrack: nothing to give a verdict on (results in {})", csv_path.display());
    }
    let on: Vec<&str> = sc.failures.iter().map(|f| loaded.failure_element(f)).collect::<Result<_>>()?;
    let mut s = String::new();
    let speed = match &sc.speed {
        Speed::Constant(v) => format!("{:.1} km/h", v * 3.6),
        Speed::Profile(p) => format!(
            "profile {:.1}–{:.1} km/h",
            p.iter().map(|x| x.1).fold(f64::INFINITY, f64::min) * 3.6,
            p.iter().map(|x| x.1).fold(0.0, f64::max) * 3.6
        ),
    };
    let several = pairs.len() > 1;
    let fails: Vec<String> = sc
        .failures
        .iter()
        .zip(&on)
        .map(|(f, e)| {
            let whose = if several { format!("{e} ") } else { String::new() };
            match f.ramp {
                None => format!("{whose}axle {} {:.0} % from {} s", f.axle, 100.0 * f.degree, f.time),
                Some(r) => format!(
                    "{whose}axle {} wearing {:.0} → {:.0} % from {} s to {} s",
                    f.axle,
                    100.0 * r.from,
                    100.0 * f.degree,
                    f.time,
                    r.until
                ),
            }
        })
        .collect();
    s += &format!(
        "scenario  : {speed}, {} s, step {} s, track seed {}, failures: {}\n",
        sc.duration,
        sc.step,
        sc.seed.map(|s| s.to_string()).unwrap_or_else(|| seed_of(&loaded)),
        if fails.is_empty() { "none".into() } else { fails.join(", ") }
    );
    let mut files = Vec::new();
    for p in &pairs {
        let prefix = if several { format!("{}-", p.detector) } else { String::new() };
        plots(&a.out, &run, &sc, &limits_of(&loaded, &sc, &p.detector), p, &on, &prefix)?;
        files.extend(["accelerations.svg", "spectra.svg", "ccc.svg"].map(|f| format!("{prefix}{f}")));
        let v = verdict(&run, p)?;
        if several {
            s += &format!("{} ({} → {}):\n", p.bogie, p.bogie, p.detector);
        }
        let ind = if several { "  " } else { "" };
        s += &format!("{ind}RMS       : a_b1 {:.3} m/s², a_b2 {:.3} m/s²\n", v.rms.0, v.rms.1);
        s += &format!(
            "{ind}mean CCC  : {}\n",
            v.mean_ccc.map(|c| format!("{c:.3} (over valid windows)")).unwrap_or("no valid window".into())
        );
        s += &format!("{ind}verdict   : {}\n", v.text());
        let alarm = match (v.alarm, v.alarm_exact) {
            (Some(t), true) => format!("at t = {t} s (the detector's grid time: it returned early there)"),
            (Some(t), false) => format!("at t = {t:.2} s"),
            (None, _) => "none".into(),
        };
        s += &format!("{ind}alarm     : {alarm}\n");
        if let Some(e) = &v.severity {
            s += &format!("{ind}severity  : {}\n", monitoring::detect::severity_text(e));
        }
    }
    s += &format!(
        "results   : {} ({} rows), {} in {}\n",
        csv_path.display(),
        run.table.rows.len(),
        files.join(", "),
        a.out.display()
    );
    s += &format!("wall time : {wall:.2} s ({:.0}× real time)\n", sc.duration / wall);
    std::fs::write(a.out.join("summary.txt"), &s)?;
    print!("{s}");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failure_syntax() {
        assert_eq!(parse_failure("2:0.7@10").unwrap(), Failure::step(2, 0.7, 10.0, None));
        assert_eq!(parse_failure("1:70").unwrap(), Failure::step(1, 0.7, 0.0, None));
        assert_eq!(parse_failure("1:50%@2.5s").unwrap(), Failure::step(1, 0.5, 2.5, None));
        let wear = parse_failure("2:0→0.6@60..1260").unwrap();
        assert_eq!(
            wear,
            Failure { ramp: Some(Ramp { from: 0.0, until: 1260.0 }), ..Failure::step(2, 0.6, 60.0, None) }
        );
        assert_eq!(parse_failure("rear:2:10->60%@0..600s").unwrap().ramp, Some(Ramp { from: 0.1, until: 600.0 }));
        assert_eq!([0.0, 60.0, 660.0, 1260.0, 2000.0].map(|t| wear.degree_at(t)), [0.0, 0.0, 0.3, 0.6, 0.6]);
        assert!(parse_failure("2:0→0.6@60").unwrap_err().contains("@60..1260"));
        assert!(parse_failure("2:0→0.6").unwrap_err().contains("needs its times"));
        assert!(parse_failure("2:0→0.6@60..30").unwrap_err().contains("must end after"));
        let rear = Some("rear".to_string());
        assert_eq!(parse_failure("rear:1:0.7@8").unwrap(), Failure::step(1, 0.7, 8.0, rear));
        for bad in ["3:0.5", "1", "1:x", "1:0.5@-1", "1:150", "2:0.5@later", "rear:3:0.5", "rear::0.5"] {
            assert!(parse_failure(bad).is_err(), "{bad}");
        }
    }
}
