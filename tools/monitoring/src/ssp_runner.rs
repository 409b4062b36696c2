//! The SSP runner of `bogie sweep --ssp`: any SSP system in our master (the system
//! `bogie simulate --ssp` runs), one loaded copy per worker thread; each row's start
//! values and timed changes are checked against the model descriptions (name,
//! causality, type, min/max, tunable for timed changes) before anything runs.

use crate::run_spec::{check_settings, NUISANCE_COLUMNS};
use crate::system_run::{check_value, Loaded, Scenario, Speed};
use anyhow::{anyhow, bail, Result};
use cosim::fmu::{Kind, Value, Var};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use sweep_engine::series::{parse_output, statistic, OutputSpec};
use sweep_engine::{Row, Runner, Series};

/// The monitoring system's summary: verdict, suspect axle, alarm time, mean CCC, and
/// with `severity` (a detector that has them, CccDetector 3.1 on) the final degrees.
pub fn monitoring_outputs(severity: bool) -> Vec<OutputSpec> {
    let degrees: &[&str] =
        if severity { &["degree1=final:detector.degree1", "degree2=final:detector.degree2"] } else { &[] };
    [
        "verdict=final:detector.fault",
        "suspect_axle=final:detector.suspect_axle",
        "alarm_time=first_true:detector.fault",
        "mean_ccc=mean:detector.ccc@detector.valid",
    ]
    .iter()
    .chain(degrees)
    .map(|s| parse_output(s).unwrap())
    .collect()
}

/// Any SSP system in our master (what `bogie simulate --ssp` runs).
pub struct SspRunner {
    pub ssp: PathBuf,
    /// Elements and their variables.
    pub elements: Vec<(String, HashMap<String, Var>)>,
    pub outputs: Vec<OutputSpec>,
    pub default_step: f64,
    pub default_duration: f64,
    /// Worker threads started (each loads the system once).
    threads: AtomicUsize,
}

impl SspRunner {
    pub fn open(ssp: &Path, outputs: &[String]) -> Result<SspRunner> {
        let loaded = Loaded::ssp(ssp)?;
        let mut elements = Vec::new();
        for (c, f) in loaded.ssd.components.iter().zip(&loaded.fmus) {
            elements
                .push((c.name.clone(), f.vars.iter().map(|v| (v.name.clone(), v.clone())).collect::<HashMap<_, _>>()));
        }
        let has = |e: &str, v: &str| elements.iter().any(|(n, vars)| n == e && vars.get(v).is_some_and(Var::is_output));
        let outputs: Vec<OutputSpec> = if !outputs.is_empty() {
            outputs.iter().map(|s| parse_output(s)).collect::<Result<_>>()?
        } else if ["fault", "suspect_axle", "ccc", "valid"].iter().all(|v| has("detector", v)) {
            monitoring_outputs(has("detector", "degree1") && has("detector", "degree2"))
        } else {
            let mut o = Vec::new();
            for (c, f) in loaded.ssd.components.iter().zip(&loaded.fmus) {
                for v in f.outputs().filter(|v| v.kind != Kind::String) {
                    o.push(parse_output(&format!("final:{}.{}", c.name, v.name))?);
                }
            }
            o
        };
        for o in &outputs {
            for v in std::iter::once(&o.var).chain(o.when.as_ref()) {
                let (e, n) =
                    v.split_once('.').ok_or_else(|| anyhow!("--output {}: {v} is not ELEMENT.VARIABLE", o.name))?;
                if !has(e, n) {
                    bail!("--output {}: {v} is not an output of the system", o.name);
                }
            }
        }
        let ssd = &loaded.ssd;
        let default_step = ssd.step.or(loaded.fmus.iter().find_map(|f| f.default_step)).unwrap_or(crate::DEFAULT_STEP);
        let default_duration = if ssd.stop > ssd.start { ssd.stop - ssd.start } else { 20.0 };
        Ok(SspRunner {
            ssp: ssp.to_path_buf(),
            elements,
            outputs,
            default_step,
            default_duration,
            threads: AtomicUsize::new(0),
        })
    }

    fn var(&self, e: &str, n: &str) -> Result<&Var> {
        let (_, vars) = self.elements.iter().find(|(x, _)| x == e).ok_or_else(|| {
            anyhow!(
                "{e}.{n}: the system has no element '{e}' (it has: {})",
                self.elements.iter().map(|x| x.0.as_str()).collect::<Vec<_>>().join(", ")
            )
        })?;
        vars.get(n).ok_or_else(|| anyhow!("{e}.{n}: element {e} has no variable '{n}'"))
    }

    fn scenario(&self, row: &Row) -> Result<Scenario> {
        let duration = row.number("duration")?.unwrap_or(self.default_duration);
        let step = row.number("step")?.unwrap_or(self.default_step);
        let kmh = row.number("speed")?.unwrap_or_else(crate::setup::start_speed_kmh);
        let mut sets = Vec::new();
        for (e, n, v) in row.starts() {
            sets.push((e.to_string(), n.to_string(), check_value(e, n, self.var(e, n)?, v, false)?));
        }
        let mut events = Vec::new();
        for (e, n, t, v) in row.timed() {
            let x = check_value(e, n, self.var(e, n)?, v, true)?;
            events.push(cosim::master::Event { time: t, element: e.into(), variable: n.into(), value: Value::Real(x) });
        }
        Ok(Scenario {
            speed: Speed::Constant(kmh / 3.6),
            failures: vec![],
            seed: None,
            eta_adm: None,
            duration,
            step,
            every: 1,
            sets,
            events,
        })
    }
}

/// A worker thread's copy of the system and the tag of its element names.
pub struct SspState {
    loaded: Loaded,
    tag: String,
}

impl Runner for SspRunner {
    type State = SspState;

    fn columns(&self) -> Vec<String> {
        self.outputs.iter().map(|o| o.name.clone()).collect()
    }

    fn check(&self, row: &Row) -> Vec<String> {
        let mut p = Vec::new();
        check_settings(row, &mut p);
        for c in NUISANCE_COLUMNS.iter().filter(|c| row.has(c)) {
            p.push(format!("{c}: only the in-process runner (--in-process) adds the nuisances of a record in service"));
        }
        for (e, n, v) in row.starts() {
            if let Err(err) = self.var(e, n).and_then(|info| check_value(e, n, info, v, false)) {
                p.push(format!("{err:#}"));
            }
        }
        let duration = row.number("duration").ok().flatten().unwrap_or(self.default_duration);
        for (e, n, t, v) in row.timed() {
            if let Err(err) = self.var(e, n).and_then(|info| check_value(e, n, info, v, true)) {
                p.push(format!("{err:#}"));
            }
            if t >= duration {
                p.push(format!("{e}.{n}@{t}: after the end of the run ({duration} s)"));
            }
        }
        if p.is_empty() {
            if let Ok(sc) = self.scenario(row) {
                let steps = sc.duration / sc.step;
                if (steps - steps.round()).abs() > 1e-6 * steps.max(1.0) || steps.round() < 1.0 {
                    p.push(format!("duration {} s is not a whole number of steps of {} s", sc.duration, sc.step));
                }
            }
        }
        p
    }

    /// Each worker thread loads its own copy of the system. The importer keeps an
    /// FMU's log messages by instance name, so the elements of thread k > 0 are named
    /// `NAME~k` (the names are mapped back in the results and messages): one run's
    /// messages are never taken for another's.
    fn state(&self) -> Result<SspState> {
        let k = self.threads.fetch_add(1, Ordering::Relaxed);
        let tag = if k == 0 { String::new() } else { format!("~{k}") };
        let mut loaded = Loaded::ssp(&self.ssp)?;
        for c in &mut loaded.ssd.components {
            c.name += &tag;
        }
        for c in &mut loaded.ssd.connections {
            c.from.0 += &tag;
            c.to.0 += &tag;
        }
        Ok(SspState { loaded, tag })
    }

    fn run(&self, st: &mut SspState, row: &Row, series: bool) -> Result<(Vec<Option<f64>>, Option<Series>)> {
        let mut sc = self.scenario(row)?;
        let tag = st.tag.clone();
        for s in &mut sc.sets {
            s.0 += &tag;
        }
        for e in &mut sc.events {
            e.element += &tag;
        }
        let untag = |text: String| -> String {
            if tag.is_empty() {
                return text;
            }
            self.elements.iter().fold(text, |t, (name, _)| t.replace(&format!("{name}{tag}"), name))
        };
        let mut run = st.loaded.run(&sc, &mut |_, _| {}).map_err(|e| anyhow!(untag(format!("{e:#}"))))?;
        if !tag.is_empty() {
            for c in &mut run.table.columns {
                if let Some((e, v)) = c.split_once('.') {
                    *c = format!("{}.{v}", e.strip_suffix(tag.as_str()).unwrap_or(e));
                }
            }
        }
        if let Some(e) = run.error.take() {
            let last = run.table.rows.last().map(|r| r.0).unwrap_or(0.0);
            bail!("{}; the run stopped at t = {last} s", untag(format!("{e:#}")));
        }
        let values = self.outputs.iter().map(|o| statistic(&run.table, o)).collect::<Result<_>>()?;
        Ok((values, series.then_some(run.table)))
    }
}
