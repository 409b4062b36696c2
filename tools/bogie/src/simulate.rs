//! `bogie simulate`: the monitoring system (BogieTrack → CccDetector) in our master.
//!
//! Writes `DIR/results.csv` (`time`, then `bogie.<output>`, `detector.<output>`),
//! `DIR/accelerations.svg`, `DIR/spectra.svg`, `DIR/ccc.svg`, `DIR/summary.txt`, and
//! prints the summary: RMS, mean CCC, verdict, alarm time.

use std::{
    collections::HashMap,
    path::{Path, PathBuf},
};

use anyhow::{anyhow, bail, Context, Result};

use crate::{
    fmu::{Fmu, Kind, Value},
    master::{CsvRecorder, Element, Event, Experiment, MemoryRecorder, Recorder, Signal, System},
    pack::target_dir,
    plot::{self, Panel, Series},
    ssp::{self, Ssd},
};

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
    /// Damper failure AXLE:DEGREE[@SECONDS], e.g. 2:0.7@10 (axle 2, 70 %, from t = 10 s).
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
    #[arg(long, default_value_t = 1.0 / 2048.0)]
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

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Failure {
    pub axle: u8,
    pub degree: f64,
    pub time: f64,
}

fn parse_failure(s: &str) -> Result<Failure, String> {
    let (a, rest) = s.split_once(':').ok_or("expected AXLE:DEGREE[@SECONDS], e.g. 1:0.7 or 2:0.5@10")?;
    let axle: u8 = a.trim().parse().map_err(|_| format!("axle '{a}' is not 1 or 2"))?;
    if axle != 1 && axle != 2 {
        return Err(format!("axle {axle}: the bogie has axles 1 and 2"));
    }
    let (d, t) = rest.split_once('@').map(|(d, t)| (d, Some(t))).unwrap_or((rest, None));
    let mut degree: f64 =
        d.trim().trim_end_matches('%').parse().map_err(|_| format!("failure degree '{d}' is not a number"))?;
    if d.trim().ends_with('%') || degree > 1.0 {
        degree /= 100.0; // 70 means 70 %
    }
    if !(0.0..=1.0).contains(&degree) {
        return Err(format!("failure degree {d} is outside 0–1 (or 0–100 %)"));
    }
    let time = match t {
        Some(t) => t
            .trim()
            .trim_end_matches('s')
            .parse::<f64>()
            .map_err(|_| format!("time '{t}' is not a number of seconds"))?,
        None => 0.0,
    };
    if !(time >= 0.0 && time.is_finite()) {
        return Err(format!("failure time {time} s must be ≥ 0"));
    }
    Ok(Failure { axle, degree, time })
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

/// Memory the recorded rows of one run may take.
const MAX_ROW_BYTES: f64 = 1.0 * (1u64 << 30) as f64;

/// The speed of the run, m/s, as a function of time.
pub enum Speed {
    Constant(f64),
    Profile(Vec<(f64, f64)>),
}

impl Speed {
    pub fn at(&self, t: f64) -> f64 {
        match self {
            Speed::Constant(v) => *v,
            Speed::Profile(p) => {
                let i = p.partition_point(|(ti, _)| *ti <= t);
                if i == 0 {
                    p[0].1
                } else if i == p.len() {
                    p[p.len() - 1].1
                } else {
                    let (t0, v0) = p[i - 1];
                    let (t1, v1) = p[i];
                    v0 + (v1 - v0) * (t - t0) / (t1 - t0)
                }
            }
        }
    }

    pub fn read_profile(path: &Path) -> Result<Speed> {
        let mut rd = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_path(path)
            .with_context(|| format!("reading {}", path.display()))?;
        let h = rd.headers()?.clone();
        let col = |n: &str| h.iter().position(|c| c.eq_ignore_ascii_case(n));
        let (Some(ti), Some(vi)) = (col("time"), col("speed")) else {
            bail!(
                "{}: a speed profile needs the columns 'time' (s) and 'speed' (km/h); found {:?}",
                path.display(),
                h.iter().collect::<Vec<_>>()
            );
        };
        let mut p: Vec<(f64, f64)> = Vec::new();
        for (i, r) in rd.records().enumerate() {
            let r = r?;
            let num = |k: usize| -> Result<f64> {
                r.get(k)
                    .and_then(|s| s.parse::<f64>().ok())
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| anyhow!("{}: line {}: not a number", path.display(), i + 2))
            };
            let (t, v) = (num(ti)?, num(vi)?);
            if v < 0.0 {
                bail!("{}: line {}: negative speed {v} km/h", path.display(), i + 2);
            }
            if let Some(&(tp, _)) = p.last() {
                if t <= tp {
                    bail!("{}: line {}: time {t} s does not increase", path.display(), i + 2);
                }
            }
            p.push((t, v / 3.6));
        }
        if p.is_empty() {
            bail!("{}: the speed profile is empty", path.display());
        }
        Ok(Speed::Profile(p))
    }
}

/// Everything that defines one run of the monitoring system.
pub struct Scenario {
    pub speed: Speed,
    pub failures: Vec<Failure>,
    pub seed: Option<i32>,
    pub eta_adm: Option<f64>,
    pub duration: f64,
    pub step: f64,
    pub every: usize,
    pub sets: Vec<(String, String, f64)>,
    /// Timed changes of any variable (`bogie sweep`'s ELEMENT.VARIABLE@T columns).
    pub events: Vec<Event>,
}

/// The results of a run: column names (`time` first), the type of each output
/// column, and rows; String outputs apart (their names, and a row of texts per row,
/// when they were recorded).
pub struct Run {
    pub columns: Vec<String>,
    pub kinds: Vec<Kind>,
    pub rows: Vec<(f64, Vec<f64>)>,
    pub string_columns: Vec<String>,
    pub texts: Vec<Vec<String>>,
    pub error: Option<anyhow::Error>,
}

impl Run {
    /// Index of an output in a row (rows hold the outputs; the time is kept apart).
    pub fn col(&self, name: &str) -> Result<usize> {
        self.columns.iter().skip(1).position(|c| c == name).ok_or_else(|| anyhow!("no output {name} in the results"))
    }
    pub fn series(&self, name: &str) -> Result<Vec<f64>> {
        let i = self.col(name)?;
        Ok(self.rows.iter().map(|(_, r)| r[i]).collect())
    }
    pub fn times(&self) -> Vec<f64> {
        self.rows.iter().map(|(t, _)| *t).collect()
    }
}

/// The system with its FMUs, loaded once and run many times.
pub struct Loaded {
    pub ssd: Ssd,
    pub fmus: Vec<Fmu>,
    _package: Option<ssp::Package>,
}

impl Loaded {
    pub fn open(ssp_path: Option<&Path>, fmu_dir: Option<&Path>) -> Result<Loaded> {
        let (ssd, base, package) = match ssp_path {
            Some(p) => {
                let pkg = ssp::open(p)?;
                let base = pkg.dir.path().to_path_buf();
                (pkg.ssd.clone(), base, Some(pkg))
            }
            None => {
                let dir = fmu_dir.map(Path::to_path_buf).unwrap_or_else(|| target_dir().join("fmu"));
                let mut ssd = crate::system::monitoring_system(bogie_core::variables::start::V);
                for c in &mut ssd.components {
                    c.source = Path::new(&c.source).file_name().unwrap().to_string_lossy().into_owned();
                }
                (ssd, dir, None)
            }
        };
        let mut fmus = Vec::new();
        for c in &ssd.components {
            let p = base.join(&c.source);
            if !p.exists() {
                bail!("{} not found (run `cargo run --release -p bogie -- pack` first)", p.display());
            }
            fmus.push(Fmu::open(&p)?);
        }
        Ok(Loaded { ssd, fmus, _package: package })
    }

    /// Runs one scenario; a failure of an FMU mid-run is returned in `Run::error`
    /// together with the rows recorded up to then.
    pub fn run(&self, sc: &Scenario, progress: &mut dyn FnMut(u64, u64)) -> Result<Run> {
        self.run_on(sc, 1, progress)
    }

    /// [`Loaded::run`] on one thread or, with `threads` 2, the system's sources (the
    /// bogie) on a second one ([`cosim::master::System::run_pipelined`]: the same results).
    pub fn run_on(&self, sc: &Scenario, threads: u8, progress: &mut dyn FnMut(u64, u64)) -> Result<Run> {
        let mut elements = Vec::new();
        for (c, fmu) in self.ssd.components.iter().zip(&self.fmus) {
            let mut start: Vec<(String, Value)> = c.parameters.clone();
            let mut put = |name: &str, v: Value| {
                if fmu.var(name).is_ok() {
                    start.retain(|(n, _)| n != name);
                    start.push((name.to_string(), v));
                }
            };
            if c.name == "bogie" {
                if let Some(s) = sc.seed {
                    put("track.seed", Value::Integer(s));
                }
                if let Some(e) = sc.eta_adm {
                    put("track.eta_adm", Value::Real(e));
                }
                for f in sc.failures.iter().filter(|f| f.time <= 0.0) {
                    put(&format!("damper{}_failure", f.axle), Value::Real(f.degree));
                }
            }
            for (e, var, v) in &sc.sets {
                if *e == c.name {
                    fmu.var(var)?;
                    // Slave::set converts to the variable's type (and refuses 2.5 for
                    // an Integer or 0.5 for a Boolean).
                    put(var, Value::Real(*v));
                }
            }
            // The speed is the scenario's, whatever a --set said: a constant one is a
            // start value only, a profile also a master signal (below).
            put("V", Value::Real(sc.speed.at(0.0)));
            elements.push(Element { name: c.name.clone(), fmu, start });
        }
        for (e, _, _) in &sc.sets {
            if !self.ssd.components.iter().any(|c| &c.name == e) {
                bail!("--set {e}.…: no element '{e}' (elements: bogie, detector)");
            }
        }
        let targets: Vec<(String, String)> =
            elements.iter().filter(|e| e.fmu.var("V").is_ok()).map(|e| (e.name.clone(), "V".to_string())).collect();
        let signals = match &sc.speed {
            Speed::Constant(_) => vec![],
            Speed::Profile(p) => {
                let speed = Speed::Profile(p.clone());
                vec![Signal { targets, f: Box::new(move |t| speed.at(t)) }]
            }
        };
        let events = sc
            .failures
            .iter()
            .filter(|f| f.time > 0.0)
            .map(|f| Event {
                time: f.time,
                element: "bogie".into(),
                variable: format!("damper{}_failure", f.axle),
                value: Value::Real(f.degree),
            })
            .chain(sc.events.iter().cloned())
            .collect();
        let mut sys = System::new(&elements, &self.ssd.connections, signals, events)?;
        // The rows are kept for the verdict and the plots: refuse, with the way out,
        // a run whose rows would not fit comfortably in memory.
        let rows = sc.duration / sc.step / sc.every as f64;
        let bytes = rows * (sys.columns.len() as f64 + 4.0) * 8.0;
        if bytes > MAX_ROW_BYTES {
            bail!(
                "{rows:.0} rows of {} outputs would need {:.1} GiB: write fewer rows with --output-interval (e.g. {} s)",
                sys.columns.len(),
                bytes / (1u64 << 30) as f64,
                (sc.step * sc.every as f64 * (bytes / MAX_ROW_BYTES).ceil()).max(sc.step)
            );
        }
        let mut rec = MemoryRecorder::new(sc.every);
        let exp = Experiment { start: 0.0, stop: sc.duration, step: sc.step };
        let r = if threads > 1 {
            sys.run_pipelined(&exp, &mut rec as &mut dyn Recorder, progress)
        } else {
            sys.run(&exp, &mut rec as &mut dyn Recorder, progress)
        };
        let mut columns = vec!["time".to_string()];
        columns.extend(sys.columns.iter().cloned());
        Ok(Run {
            columns,
            kinds: sys.kinds.clone(),
            rows: rec.rows,
            string_columns: vec![],
            texts: vec![],
            error: r.err().map(anyhow::Error::from),
        })
    }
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

/// Writes the rows as CSV: the kept rows through the library's streaming recorder
/// (the same text as `bogie run` writes).
pub fn write_csv(path: &Path, run: &Run) -> Result<()> {
    let file = std::fs::File::create(path).with_context(|| format!("writing {}", path.display()))?;
    let mut rec =
        CsvRecorder::new(std::io::BufWriter::new(file), &run.columns[1..], &run.kinds, &run.string_columns, 1)?;
    let none = Vec::new();
    for (i, (t, r)) in run.rows.iter().enumerate() {
        rec.record(*t, r, run.texts.get(i).unwrap_or(&none)).map_err(|e| anyhow!("writing {}: {e}", path.display()))?;
    }
    rec.finish().with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// What the summary says about one run.
pub struct Verdict {
    pub rms: (f64, f64),
    pub mean_ccc: Option<f64>,
    pub fault: bool,
    pub axle: i64,
    pub alarm: Option<f64>,
}

pub fn verdict(run: &Run) -> Result<Verdict> {
    let a1 = run.series("bogie.a_b1")?;
    let a2 = run.series("bogie.a_b2")?;
    let rms = |x: &[f64]| (x.iter().map(|v| v * v).sum::<f64>() / x.len().max(1) as f64).sqrt();
    let t = run.times();
    let ccc = run.series("detector.ccc")?;
    let valid = run.series("detector.valid")?;
    let fault = run.series("detector.fault")?;
    let axle = run.series("detector.suspect_axle")?;
    let cv: Vec<f64> = ccc.iter().zip(&valid).filter(|(_, v)| **v != 0.0).map(|(c, _)| *c).collect();
    let mean_ccc = (!cv.is_empty()).then(|| cv.iter().sum::<f64>() / cv.len() as f64);
    let alarm = fault.iter().position(|f| *f != 0.0).map(|i| t[i]);
    Ok(Verdict {
        rms: (rms(&a1), rms(&a2)),
        mean_ccc,
        fault: fault.last().is_some_and(|f| *f != 0.0),
        axle: axle.last().map(|a| *a as i64).unwrap_or(0),
        alarm,
    })
}

impl Verdict {
    pub fn text(&self) -> String {
        if self.fault {
            match self.axle {
                1 | 2 => format!("DAMPER FAILURE, axle {}", self.axle),
                3 => "DAMPER FAILURE, both axles".into(),
                _ => "DAMPER FAILURE, axle ?".into(),
            }
        } else {
            "healthy".into()
        }
    }
}

/// Plots: accelerations, spectra, CCC with the failure area and the alarm.
pub fn plots(dir: &Path, run: &Run, sc: &Scenario, limits: &Limits) -> Result<()> {
    let t = run.times();
    let pts = |name: &str| -> Result<Vec<(f64, f64)>> { Ok(t.iter().copied().zip(run.series(name)?).collect()) };
    let onset: Vec<(f64, String)> =
        sc.failures.iter().map(|f| (f.time, format!("damper {} fails ({:.0} %)", f.axle, 100.0 * f.degree))).collect();
    let mut p1 = Panel::new(
        "bogie frame acceleration above axle 1 (a_b1)",
        "m/s²",
        vec![Series { label: "a_b1", points: pts("bogie.a_b1")? }],
    );
    p1.markers = onset.clone();
    let mut p2 = Panel::new(
        "bogie frame acceleration above axle 2 (a_b2)",
        "m/s²",
        vec![Series { label: "a_b2", points: pts("bogie.a_b2")? }],
    );
    p2.markers = onset.clone();
    plot::figure(&dir.join("accelerations.svg"), "time (s)", &[p1, p2])?;
    let dt = if t.len() > 1 { t[1] - t[0] } else { sc.step };
    let fs = 1.0 / dt;
    let nfft = (fs * 4.0).round() as usize;
    let mut sp = Panel::new(
        format!("power spectral density (Welch, {:.2} Hz resolution, from the rows at {fs:.0} Hz)", fs / nfft as f64),
        "(m/s²)²/Hz",
        vec![
            Series { label: "a_b1", points: plot::welch(&run.series("bogie.a_b1")?, fs, nfft, 200f64.min(fs / 2.0)) },
            Series { label: "a_b2", points: plot::welch(&run.series("bogie.a_b2")?, fs, nfft, 200f64.min(fs / 2.0)) },
        ],
    );
    sp.log_y = true;
    plot::figure(&dir.join("spectra.svg"), "frequency (Hz)", &[sp])?;
    let valid = run.series("detector.valid")?;
    let mask = |name: &str| -> Result<Vec<(f64, f64)>> {
        Ok(t.iter()
            .copied()
            .zip(run.series(name)?)
            .zip(&valid)
            .map(|((t, c), v)| (t, if *v != 0.0 { c } else { f64::NAN }))
            .collect())
    };
    let span = Some((t.first().copied().unwrap_or(0.0), t.last().copied().unwrap_or(1.0)));
    let mut series = vec![Series { label: "CCC at τ = −2a_b/V", points: mask("detector.ccc")? }];
    if run.col("detector.ccc_peak").is_ok() {
        series.push(Series { label: "peak CCC (over the lag range)", points: mask("detector.ccc_peak")? });
    }
    let mut pc = Panel::new("cross-correlation coefficient of the two accelerations (paper Fig. 8/18)", "CCC", series);
    pc.y_range = Some((0.0, 1.0));
    pc.x_range = span;
    pc.legend = plotters::prelude::SeriesLabelPosition::LowerLeft;
    if let Some(limit) = limits.bare_limit {
        pc.shade_below = Some((limit, "area of failure of the bare method (CCC < limit)"));
    }
    pc.markers = onset.clone();
    let fault = run.series("detector.fault")?;
    let alarm = fault.iter().position(|f| *f != 0.0).map(|i| (t[i], format!("alarm at {:.2} s", t[i])));
    pc.markers.extend(alarm.clone());
    let mut panels = vec![pc];
    if run.col("detector.score1").is_ok() && run.col("detector.score2").is_ok() {
        let mut series = vec![
            Series { label: "score, axle 1", points: mask("detector.score1")? },
            Series { label: "score, axle 2", points: mask("detector.score2")? },
        ];
        if let (Some(th), Some((a, b))) = (limits.threshold, span) {
            series.push(Series { label: "threshold", points: vec![(a, th), (b, th)] });
        }
        let mut ps = Panel::new("fault scores of the detector (against its healthy reference)", "score", series);
        ps.x_range = span;
        ps.markers = onset;
        ps.markers.extend(alarm);
        panels.push(ps);
    }
    plot::figure(&dir.join("ccc.svg"), "time (s)", &panels)?;
    Ok(())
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
    crate::fmu::set_verbose(a.verbose);
    let sc = scenario_of(a)?;
    let loaded = Loaded::open(a.ssp.as_deref(), a.fmu_dir.as_deref())?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let t0 = std::time::Instant::now();
    let mut pb = progress_bar(a.quiet, "simulate");
    let run = loaded.run_on(&sc, a.threads, &mut *pb)?;
    let wall = t0.elapsed().as_secs_f64();
    let csv_path = a.out.join("results.csv");
    write_csv(&csv_path, &run)?;
    if let Some(e) = run.error {
        let last = run.rows.last().map(|r| r.0).unwrap_or(0.0);
        return Err(e.context(format!(
            "the run stopped; {} rows up to t = {last} s kept in {}",
            run.rows.len(),
            csv_path.display()
        )));
    }
    plots(&a.out, &run, &sc, &limits_of(&loaded, &sc))?;
    let v = verdict(&run)?;
    let mut s = String::new();
    let speed = match &sc.speed {
        Speed::Constant(v) => format!("{:.1} km/h", v * 3.6),
        Speed::Profile(p) => format!(
            "profile {:.1}–{:.1} km/h",
            p.iter().map(|x| x.1).fold(f64::INFINITY, f64::min) * 3.6,
            p.iter().map(|x| x.1).fold(0.0, f64::max) * 3.6
        ),
    };
    let fails: Vec<String> =
        sc.failures.iter().map(|f| format!("axle {} {:.0} % from {} s", f.axle, 100.0 * f.degree, f.time)).collect();
    s += &format!(
        "scenario  : {speed}, {} s, step {} s, track seed {}, failures: {}\n",
        sc.duration,
        sc.step,
        sc.seed.map(|s| s.to_string()).unwrap_or_else(|| seed_of(&loaded)),
        if fails.is_empty() { "none".into() } else { fails.join(", ") }
    );
    s += &format!("RMS       : a_b1 {:.3} m/s², a_b2 {:.3} m/s²\n", v.rms.0, v.rms.1);
    s += &format!(
        "mean CCC  : {}\n",
        v.mean_ccc.map(|c| format!("{c:.3} (over valid windows)")).unwrap_or("no valid window".into())
    );
    s += &format!("verdict   : {}\n", v.text());
    s += &format!("alarm     : {}\n", v.alarm.map(|t| format!("at t = {t:.2} s")).unwrap_or("none".into()));
    s += &format!(
        "results   : {} ({} rows), accelerations.svg, spectra.svg, ccc.svg in {}\n",
        csv_path.display(),
        run.rows.len(),
        a.out.display()
    );
    s += &format!("wall time : {wall:.2} s ({:.0}× real time)\n", sc.duration / wall);
    std::fs::write(a.out.join("summary.txt"), &s)?;
    print!("{s}");
    Ok(())
}

/// The track seed the system's bogie runs with when --seed is not given.
fn seed_of(loaded: &Loaded) -> String {
    let bogie = loaded.ssd.components.iter().position(|c| c.name == "bogie");
    let bound = bogie.and_then(|i| {
        loaded.ssd.components[i].parameters.iter().find(|(n, _)| n == "track.seed").map(|(_, v)| v.as_f64())
    });
    let start =
        bogie.and_then(|i| loaded.fmus[i].var("track.seed").ok()).and_then(|v| v.start.as_ref()).map(|v| v.as_f64());
    bound.or(start).map(|s| format!("{s}")).unwrap_or_else(|| "?".into())
}

/// The detector's limits for the plots: its score threshold and the bare method's CCC limit.
pub struct Limits {
    pub threshold: Option<f64>,
    pub bare_limit: Option<f64>,
}

/// A detector parameter as the run used it: --set, else the SSD binding, else the start value.
pub fn detector_parameter(loaded: &Loaded, sets: &[(String, String, f64)], name: &str) -> Option<f64> {
    let i = loaded.ssd.components.iter().position(|c| c.name == "detector")?;
    if let Some((_, _, v)) = sets.iter().find(|(e, n, _)| e == "detector" && n == name) {
        return Some(*v);
    }
    let ov: HashMap<_, _> = loaded.ssd.components[i].parameters.iter().cloned().collect();
    if let Some(v) = ov.get(name) {
        return Some(v.as_f64());
    }
    loaded.fmus[i].var(name).ok()?.start.as_ref().map(|v| v.as_f64())
}

pub fn limits_of(loaded: &Loaded, sc: &Scenario) -> Limits {
    Limits {
        threshold: detector_parameter(loaded, &sc.sets, "threshold"),
        bare_limit: detector_parameter(loaded, &sc.sets, "bare_limit"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failure_syntax() {
        assert_eq!(parse_failure("2:0.7@10").unwrap(), Failure { axle: 2, degree: 0.7, time: 10.0 });
        assert_eq!(parse_failure("1:70").unwrap(), Failure { axle: 1, degree: 0.7, time: 0.0 });
        assert_eq!(parse_failure("1:50%@2.5s").unwrap(), Failure { axle: 1, degree: 0.5, time: 2.5 });
        for bad in ["3:0.5", "1", "1:x", "1:0.5@-1", "1:150", "2:0.5@later"] {
            assert!(parse_failure(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn speed_profile_interpolates_and_holds() {
        let s = Speed::Profile(vec![(0.0, 10.0), (10.0, 20.0)]);
        assert_eq!(s.at(-1.0), 10.0);
        assert_eq!(s.at(5.0), 15.0);
        assert_eq!(s.at(10.0), 20.0);
        assert_eq!(s.at(99.0), 20.0);
    }
}
