//! The monitoring system (BogieTrack → CccDetector), or any SSP system, in our FMI
//! master: a [`Scenario`] (speed, failures, start values, timed changes) run on a
//! [`Loaded`] system gives a [`Run`], its rows kept in memory.

use std::path::Path;

use anyhow::{anyhow, bail, Context, Result};
use cosim::{
    fmu::{Fmu, Kind, Value, Var},
    master::{CsvRecorder, Element, Event, Experiment, MemoryRecorder, Recorder, Signal, System},
    ssp::{self, Ssd},
    variables::{Causality, Variability},
};
use sweep_engine::Series;

/// A damper failure: the axle's damper loses `degree` (0–1) of its damping from `time` s,
/// on the BogieTrack element `element` (`None`: the system's first, `bogie` in the
/// monitoring system, `front` in the whole vehicle); with a `ramp`, a damper that wears
/// out: its degree goes linearly from `ramp.from` at `time` to `degree` at `ramp.until`.
#[derive(Clone, Debug, PartialEq)]
pub struct Failure {
    pub axle: u8,
    pub degree: f64,
    pub time: f64,
    pub element: Option<String>,
    pub ramp: Option<Ramp>,
}

/// The start of a wearing damper's ramp: its degree at the failure's `time`, and the
/// time (s) it reaches the failure's degree.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ramp {
    pub from: f64,
    pub until: f64,
}

/// The time between the degree changes of a wearing damper, s.
pub const RAMP_STEP: f64 = 0.25;

impl Failure {
    /// A failure of `degree` from `time` s on (a step).
    pub fn step(axle: u8, degree: f64, time: f64, element: Option<String>) -> Failure {
        Failure { axle, degree, time, element, ramp: None }
    }

    /// The damper's failure degree at `t` (0 before a step failure).
    pub fn degree_at(&self, t: f64) -> f64 {
        match self.ramp {
            None if t >= self.time => self.degree,
            None => 0.0,
            Some(r) if t <= self.time => r.from,
            Some(r) if t >= r.until => self.degree,
            Some(r) => r.from + (self.degree - r.from) * (t - self.time) / (r.until - self.time),
        }
    }

    /// The damper's variable in BogieTrack.
    pub fn variable(&self) -> String {
        format!("damper{}_failure", self.axle)
    }
}

/// A monitored bogie of a system: a BogieTrack element and the CccDetector element its
/// accelerations go to.
#[derive(Clone, Debug, PartialEq)]
pub struct Pair {
    pub bogie: String,
    pub detector: String,
}

/// A BogieTrack element of an SSP system (`--ssp SYSTEM --bogie ELEMENT`) and the start
/// values (`--set`, `--ssv`) of the system's elements.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SystemBogie {
    pub ssp: std::path::PathBuf,
    pub bogie: String,
    /// The CccDetector element its accelerations go to, if the system has one.
    pub detector: Option<String>,
    /// (element, name, value) of the system's elements.
    pub sets: Vec<(String, String, f64)>,
    /// The BogieTrack element whose dampers the records' failures are on (`None`: the
    /// bogie itself; another: what the bogie's detector makes of a failure elsewhere).
    pub failing: Option<String>,
}

/// Checks a value for a variable (as the importer read it from the model
/// description): settable, type, range. Returns it as f64.
pub fn check_value(element: &str, name: &str, v: &Var, value: &str, timed: bool) -> Result<f64> {
    let full = format!("{element}.{name}");
    match (v.causality, timed, v.variability) {
        (Causality::Input, ..)
        | (Causality::Parameter, false, _)
        | (Causality::Parameter, true, Variability::Tunable) => {}
        (Causality::Parameter, true, var) => {
            bail!("{full} is a {} parameter: it cannot change during the run", var.name())
        }
        (c, ..) => bail!("{full} is {}: only parameters and inputs can be set", c.name()),
    }
    let s = value.trim();
    let x = match v.kind {
        Kind::Real => {
            s.parse::<f64>().ok().filter(|x| x.is_finite()).ok_or_else(|| anyhow!("{full} = {s}: not a number"))?
        }
        Kind::Integer | Kind::Enumeration => {
            s.parse::<i32>().map_err(|_| anyhow!("{full} = {s}: {name} is an Integer"))? as f64
        }
        Kind::Boolean => match s.to_ascii_lowercase().as_str() {
            "true" | "1" => 1.0,
            "false" | "0" => 0.0,
            _ => bail!("{full} = {s}: {name} is a Boolean (true/false)"),
        },
        Kind::String => bail!("{full} is a String: the sweep sets numbers and Booleans"),
    };
    if let Some(min) = v.min.filter(|&m| x < m) {
        bail!("{full} = {s} is below its minimum {min}");
    }
    if let Some(max) = v.max.filter(|&m| x > m) {
        bail!("{full} = {s} is above its maximum {max}");
    }
    Ok(x)
}

/// What a record of a bogie in its system is: constant speed (km/h), failure degrees
/// from `onset` s, track seed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SystemRecord {
    pub speed_kmh: f64,
    pub d1: f64,
    pub d2: f64,
    pub onset: f64,
    pub seed: i32,
}

/// The accelerations a_b1, a_b2 of the bogie element of `sys` over `n` steps of `h`, in
/// a run of its whole system in our master as `run` describes it (the failure degrees on
/// `sys.failing`, by default that bogie; the system's start values of `sys`): the record [`crate::in_process::simulate`] then adds the sensors' nuisances
/// to. The system is loaded once per thread (unpacked, its FMUs imported) and each run
/// instantiates its FMUs afresh, as [`crate::ssp_runner`] does for a sweep.
pub fn bogie_of_system(sys: &SystemBogie, run: &SystemRecord, n: usize, h: f64) -> Result<(Vec<f64>, Vec<f64>)> {
    thread_local! {
        static LOADED: std::cell::RefCell<Option<(std::path::PathBuf, Loaded)>> = const { std::cell::RefCell::new(None) };
    }
    LOADED.with(|cell| {
        let mut cached = cell.borrow_mut();
        if cached.as_ref().map_or(true, |(p, _)| *p != sys.ssp) {
            *cached = Some((sys.ssp.clone(), Loaded::ssp(&sys.ssp)?));
        }
        let (_, loaded) = cached.as_ref().expect("loaded just above");
        bogie_in(loaded, sys, run, n, h)
    })
}

/// [`bogie_of_system`] on the loaded system.
fn bogie_in(loaded: &Loaded, sys: &SystemBogie, run: &SystemRecord, n: usize, h: f64) -> Result<(Vec<f64>, Vec<f64>)> {
    let failures = [(1, run.d1), (2, run.d2)]
        .into_iter()
        .filter(|(_, d)| *d > 0.0)
        .map(|(axle, degree)| {
            Failure::step(
                axle,
                degree,
                run.onset.max(0.0),
                Some(sys.failing.clone().unwrap_or_else(|| sys.bogie.clone())),
            )
        })
        .collect();
    let sc = Scenario {
        speed: Speed::Constant(run.speed_kmh / 3.6),
        failures,
        seed: Some(run.seed),
        eta_adm: None,
        duration: n as f64 * h,
        step: h,
        every: 1,
        sets: sys.sets.clone(),
        events: vec![],
    };
    let result = loaded.run(&sc, &mut |_, _| {})?;
    if let Some(e) = result.error {
        return Err(e.context(format!("{}: the run stopped", sys.ssp.display())));
    }
    let take = |v: Vec<f64>| -> Result<Vec<f64>> {
        if v.len() < n {
            bail!("{}: {} rows, {n} expected", sys.ssp.display(), v.len());
        }
        Ok(v[..n].to_vec())
    };
    Ok((take(result.series(&format!("{}.a_b1", sys.bogie))?)?, take(result.series(&format!("{}.a_b2", sys.bogie))?)?))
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
    /// The column names and rows.
    pub table: Series,
    pub kinds: Vec<Kind>,
    pub string_columns: Vec<String>,
    pub texts: Vec<Vec<String>>,
    pub error: Option<anyhow::Error>,
    /// The events each element reported (FMI 3.0: the times its steps returned early,
    /// e.g. CccDetector at its alarm), by element name.
    pub events: Vec<(String, Vec<f64>)>,
}

impl Run {
    /// Index of an output in a row (rows hold the outputs; the time is kept apart).
    pub fn col(&self, name: &str) -> Result<usize> {
        self.table.col(name)
    }
    /// One output over the run.
    pub fn series(&self, name: &str) -> Result<Vec<f64>> {
        let i = self.col(name)?;
        Ok(self.table.rows.iter().map(|(_, r)| r[i]).collect())
    }
    pub fn times(&self) -> Vec<f64> {
        self.table.times()
    }
}

/// The system with its FMUs, loaded once and run many times.
pub struct Loaded {
    pub ssd: Ssd,
    pub fmus: Vec<Fmu>,
    _package: Option<ssp::Package>,
}

impl Loaded {
    /// The system of an SSP package.
    pub fn ssp(path: &Path) -> Result<Loaded> {
        let pkg = ssp::open(path)?;
        let base = pkg.dir.path().to_path_buf();
        Loaded::with(pkg.ssd.clone(), &base, Some(pkg))
    }

    /// The monitoring system ([`crate::ssd::monitoring_system`]) with the FMUs in `dir`
    /// (BogieTrack.fmu and CccDetector.fmu).
    pub fn monitoring(dir: &Path) -> Result<Loaded> {
        let mut ssd = crate::ssd::monitoring_system(bogie_core::variables::start::V);
        for c in &mut ssd.components {
            c.source = Path::new(&c.source).file_name().unwrap().to_string_lossy().into_owned();
        }
        Loaded::with(ssd, dir, None)
    }

    /// The BogieTrack elements, in system order.
    pub fn bogies(&self) -> Vec<&str> {
        self.ssd
            .components
            .iter()
            .zip(&self.fmus)
            .filter(|(_, f)| f.model_identifier == "BogieTrack")
            .map(|(c, _)| c.name.as_str())
            .collect()
    }

    /// Each CccDetector element with the BogieTrack element whose `a_b1` drives its `a1`.
    pub fn pairs(&self) -> Vec<Pair> {
        let mut out = Vec::new();
        for (c, f) in self.ssd.components.iter().zip(&self.fmus) {
            if f.model_identifier != "CccDetector" {
                continue;
            }
            if let Some(conn) = self.ssd.connections.iter().find(|k| k.to.0 == c.name && k.to.1 == "a1") {
                out.push(Pair { bogie: conn.from.0.clone(), detector: c.name.clone() });
            }
        }
        out
    }

    /// The element a failure is on: its own, else the system's first bogie.
    pub fn failure_element<'a>(&'a self, f: &'a Failure) -> Result<&'a str> {
        let bogies = self.bogies();
        match &f.element {
            Some(e) if bogies.contains(&e.as_str()) => Ok(e),
            Some(e) => bail!(
                "--failure {e}:…: '{e}' is not a BogieTrack element of the system (it has: {})",
                bogies.join(", ")
            ),
            None => bogies
                .first()
                .copied()
                .ok_or_else(|| anyhow!("the system has no BogieTrack element to fail a damper of")),
        }
    }

    fn with(ssd: Ssd, base: &Path, package: Option<ssp::Package>) -> Result<Loaded> {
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
        let on: Vec<&str> = sc.failures.iter().map(|f| self.failure_element(f)).collect::<Result<_>>()?;
        for (c, fmu) in self.ssd.components.iter().zip(&self.fmus) {
            let mut start: Vec<(String, Value)> = c.parameters.clone();
            let mut put = |name: &str, v: Value| {
                if fmu.var(name).is_ok() {
                    start.retain(|(n, _)| n != name);
                    start.push((name.to_string(), v));
                }
            };
            // Every bogie runs on the one track of the scenario.
            if fmu.model_identifier == "BogieTrack" {
                if let Some(s) = sc.seed {
                    put("track.seed", Value::Integer(s));
                }
                if let Some(e) = sc.eta_adm {
                    put("track.eta_adm", Value::Real(e));
                }
                for (f, _) in
                    sc.failures.iter().zip(&on).filter(|(f, e)| (f.time <= 0.0 || f.ramp.is_some()) && **e == c.name)
                {
                    put(&f.variable(), Value::Real(f.degree_at(0.0)));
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
                let names: Vec<&str> = self.ssd.components.iter().map(|c| c.name.as_str()).collect();
                bail!("--set {e}.…: no element '{e}' (elements: {})", names.join(", "));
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
        // A step failure is one change of its damper's (tunable) degree; a wearing damper
        // one every RAMP_STEP s along its ramp.
        let mut events: Vec<Event> = Vec::new();
        for (f, e) in sc.failures.iter().zip(&on) {
            let change = |time: f64| Event {
                time,
                element: e.to_string(),
                variable: f.variable(),
                value: Value::Real(f.degree_at(time)),
            };
            match f.ramp {
                None if f.time > 0.0 => events.push(change(f.time)),
                None => {}
                Some(r) => {
                    let n = ((r.until - f.time) / RAMP_STEP).ceil() as usize;
                    events.extend((1..=n).map(|k| change((f.time + k as f64 * RAMP_STEP).min(r.until))));
                }
            }
        }
        events.extend(sc.events.iter().cloned());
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
            table: Series { columns, rows: rec.rows },
            kinds: sys.kinds.clone(),
            string_columns: vec![],
            texts: vec![],
            error: r.err().map(anyhow::Error::from),
            events: sys.take_instance_events(),
        })
    }
}

/// Writes the rows as CSV: the kept rows through the library's streaming recorder
/// (the same text as `bogie run` writes).
pub fn write_csv(path: &Path, run: &Run) -> Result<()> {
    let file = std::fs::File::create(path).with_context(|| format!("writing {}", path.display()))?;
    let columns = &run.table.columns[1..];
    let mut rec = CsvRecorder::new(std::io::BufWriter::new(file), columns, &run.kinds, &run.string_columns, 1)?;
    let none = Vec::new();
    for (i, (t, r)) in run.table.rows.iter().enumerate() {
        rec.record(*t, r, run.texts.get(i).unwrap_or(&none)).map_err(|e| anyhow!("writing {}: {e}", path.display()))?;
    }
    rec.finish().with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speed_profile_interpolates_and_holds() {
        let s = Speed::Profile(vec![(0.0, 10.0), (10.0, 20.0)]);
        assert_eq!(s.at(-1.0), 10.0);
        assert_eq!(s.at(5.0), 15.0);
        assert_eq!(s.at(10.0), 20.0);
        assert_eq!(s.at(99.0), 20.0);
    }
}
