//! The vehicle and detector a study or calibration runs with.
//!
//! A [`Setup`] holds start values by name for the two elements of the monitoring
//! system, `bogie.NAME` (BogieTrack: `m_b`, …, `track.eta_adm`, …) and `detector.NAME`
//! (CccDetector: `wheelbase`, `lambda_min`, …), from `--set ELEMENT.NAME=VALUE` and
//! SSP parameter-value files (`--ssv FILE.ssv`). Every name and value is checked
//! against the model descriptions (the one source of truth for names, ranges and
//! defaults): a bad one is refused before anything runs. The detector's `wheelbase`
//! follows `2·bogie.a_b` unless set.

use crate::system_run::SystemBogie;
use anyhow::{anyhow, bail, Context, Result};
use bogie_core::{Inputs, Params};
use detector_core::Config;
use model_description::Store;
use model_description::{Causality, ModelInfo, VarType};
use std::path::Path;

/// Start values by element: (name, value) for BogieTrack and for CccDetector.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Setup {
    pub bogie: Vec<(String, f64)>,
    pub detector: Vec<(String, f64)>,
    /// Detector String parameters (`reference`).
    pub detector_strings: Vec<(String, String)>,
    /// The bogie is an element of an SSP system: its records are runs of the whole
    /// system in our master ([`crate::system_run::bogie_of_system`]).
    pub system: Option<SystemBogie>,
}

/// Start values of the bogie element the scenario of each record sets itself.
const SCENARIO_SET: [&str; 4] = ["V", "damper1_failure", "damper2_failure", "track.seed"];

fn settable(info: &ModelInfo, name: &str) -> Option<VarType> {
    let v = info.by_name(name)?;
    (v.causality == Causality::Parameter || v.causality == Causality::Input).then_some(v.ty)
}

/// Checks `value` for variable `name` of `info` (type, range) and returns it as f64.
fn checked(info: &ModelInfo, element: &str, name: &str, value: &str) -> Result<f64> {
    let v = info.by_name(name).ok_or_else(|| {
        let names: Vec<&str> = info
            .variables
            .iter()
            .filter(|v| matches!(v.causality, Causality::Parameter | Causality::Input))
            .map(|v| &*v.name)
            .collect();
        anyhow!("{element}.{name}: {} has no parameter or input {name} (it has: {})", info.model_name, names.join(", "))
    })?;
    if !matches!(v.causality, Causality::Parameter | Causality::Input) {
        bail!("{element}.{name} is an output of {}; only parameters and inputs can be set", info.model_name);
    }
    let x: f64 = match v.ty {
        VarType::Real => value.trim().parse().map_err(|_| anyhow!("{element}.{name} = {value}: not a number"))?,
        VarType::Integer => {
            value.trim().parse::<i32>().map_err(|_| anyhow!("{element}.{name} = {value}: {name} is an Integer"))? as f64
        }
        VarType::Boolean => match value.trim().to_ascii_lowercase().as_str() {
            "true" | "1" => 1.0,
            "false" | "0" => 0.0,
            _ => bail!("{element}.{name} = {value}: {name} is a Boolean (true/false)"),
        },
        VarType::String => bail!("{element}.{name} is a String"),
    };
    if !x.is_finite() {
        bail!("{element}.{name} = {value} is not finite");
    }
    if let Some(min) = v.min.filter(|&m| x < m) {
        bail!("{element}.{name} = {x} is below its minimum {min}");
    }
    if let Some(max) = v.max.filter(|&m| x > m) {
        bail!("{element}.{name} = {x} is above its maximum {max}");
    }
    Ok(x)
}

impl Setup {
    /// Adds one `ELEMENT.NAME=VALUE` (a bare NAME goes to BogieTrack if it has it,
    /// else to CccDetector).
    pub fn set(&mut self, assignment: &str) -> Result<()> {
        let (k, v) =
            assignment.split_once('=').ok_or_else(|| anyhow!("--set {assignment}: expected ELEMENT.NAME=VALUE"))?;
        self.set_value(k.trim(), v.trim())
    }

    pub fn set_value(&mut self, key: &str, value: &str) -> Result<()> {
        let (bogie, det) = (&bogie_core::variables::MODEL, &detector_core::variables::MODEL);
        let (element, name) = if let Some(n) = key.strip_prefix("bogie.") {
            ("bogie", n)
        } else if let Some(n) = key.strip_prefix("detector.") {
            ("detector", n)
        } else if settable(bogie, key).is_some() {
            ("bogie", key)
        } else if settable(det, key).is_some() {
            ("detector", key)
        } else {
            bail!("{key}: neither bogie (BogieTrack) nor detector (CccDetector) has a parameter {key}; write bogie.NAME or detector.NAME")
        };
        if element == "detector" && settable(det, name) == Some(VarType::String) {
            self.detector_strings.retain(|(n, _)| n != name);
            self.detector_strings.push((name.to_string(), value.to_string()));
            return Ok(());
        }
        let info = if element == "bogie" { bogie } else { det };
        let x = checked(info, element, name, value)?;
        let list = if element == "bogie" { &mut self.bogie } else { &mut self.detector };
        list.retain(|(n, _)| n != name);
        list.push((name.to_string(), x));
        Ok(())
    }

    /// Reads an SSP parameter-value file (`.ssv`): every `<ssv:Parameter>` is a
    /// start value (`bogie.m_b`, or a bare BogieTrack/CccDetector name).
    pub fn read_ssv(&mut self, path: &Path) -> Result<()> {
        let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
        let params = cosim::ssp::parse_ssv(&text).with_context(|| path.display().to_string())?;
        for (name, value) in params {
            self.set_value(&name, &value_text(&value)).with_context(|| path.display().to_string())?;
        }
        Ok(())
    }

    /// From `--ssv` files, then `--set` assignments (later ones win).
    pub fn from_args(ssv: &[std::path::PathBuf], sets: &[String]) -> Result<Setup> {
        let mut s = Setup::default();
        for f in ssv {
            s.read_ssv(f)?;
        }
        for a in sets {
            s.set(a)?;
        }
        Ok(s)
    }

    /// The setup of the BogieTrack element `bogie` of the SSP system `ssp`: `sets` and the
    /// parameters of `ssv` files name the system's elements (`carbody.m_c=…`,
    /// `front.a_b=…`); each is checked against that element's model description. The
    /// bogie's and its detector's bindings in the SSD and their `sets` also make this
    /// setup's `bogie.…` and `detector.…` (the detector's configuration, the vehicle
    /// table of a reference).
    pub fn in_system(
        ssp: &Path,
        bogie: &str,
        failing: Option<&str>,
        ssv: &[std::path::PathBuf],
        sets: &[String],
    ) -> Result<Setup> {
        let loaded = crate::system_run::Loaded::ssp(ssp)?;
        let bogies = loaded.bogies();
        for (what, b) in [("--bogie", Some(bogie)), ("--failures-on", failing)] {
            if let Some(b) = b.filter(|b| !bogies.contains(b)) {
                bail!("{what} {b}: {} has no BogieTrack element {b} (it has: {})", ssp.display(), bogies.join(", "));
            }
        }
        let detector = loaded.pairs().into_iter().find(|p| p.bogie == bogie).map(|p| p.detector);
        let mut s = Setup::default();
        let mirror = |s: &mut Setup, element: &str, name: &str, value: &str| -> Result<()> {
            if element == bogie && !SCENARIO_SET.contains(&name) {
                s.set_value(&format!("bogie.{name}"), value)?;
            } else if Some(element) == detector.as_deref() && name != "V" {
                s.set_value(&format!("detector.{name}"), value)?;
            }
            Ok(())
        };
        for c in &loaded.ssd.components {
            for (name, v) in &c.parameters {
                mirror(&mut s, &c.name, name, &value_text(v))?;
            }
        }
        let mut assignments: Vec<(String, String)> = Vec::new();
        for f in ssv {
            let text = std::fs::read_to_string(f).with_context(|| format!("{}: cannot read", f.display()))?;
            for (name, v) in cosim::ssp::parse_ssv(&text).with_context(|| f.display().to_string())? {
                assignments.push((name, value_text(&v)));
            }
        }
        for a in sets {
            let (k, v) = a.split_once('=').ok_or_else(|| anyhow!("--set {a}: expected ELEMENT.NAME=VALUE"))?;
            assignments.push((k.trim().to_string(), v.trim().to_string()));
        }
        let mut system_sets: Vec<(String, String, f64)> = Vec::new();
        for (key, value) in assignments {
            let found = key
                .split_once('.')
                .and_then(|(e, n)| loaded.ssd.components.iter().position(|c| c.name == e).map(|i| (i, e, n)));
            let (i, element, name) = found.ok_or_else(|| {
                let names: Vec<&str> = loaded.ssd.components.iter().map(|c| c.name.as_str()).collect();
                anyhow!("{key}: write ELEMENT.NAME with an element of {} ({})", ssp.display(), names.join(", "))
            })?;
            let var = loaded.fmus[i].var(name).map_err(|e| anyhow!("{key}: {e}"))?;
            let x = crate::system_run::check_value(element, name, var, &value, false)?;
            mirror(&mut s, element, name, &value)?;
            system_sets.retain(|(e, n, _)| !(e == element && n == name));
            system_sets.push((element.to_string(), name.to_string(), x));
        }
        s.system = Some(SystemBogie {
            ssp: ssp.to_path_buf(),
            bogie: bogie.to_string(),
            detector,
            sets: system_sets,
            failing: failing.map(str::to_string),
        });
        Ok(s)
    }

    pub fn bogie_value(&self, name: &str) -> Option<f64> {
        self.bogie.iter().find(|(n, _)| n == name).map(|(_, x)| *x)
    }

    /// The BogieTrack parameters: the start values of the model description, then the
    /// setup's.
    pub fn bogie_params(&self) -> Params {
        let mut p = Params::DEFAULT;
        by_reference(&bogie_core::variables::MODEL, &self.bogie, |vr, x| p.set_number(vr, x));
        p
    }

    /// The BogieTrack inputs: their start values, then the setup's (`bogie.F_s=…`).
    pub fn bogie_inputs(&self) -> Inputs {
        let mut inp = Inputs::DEFAULT;
        by_reference(&bogie_core::variables::MODEL, &self.bogie, |vr, x| inp.set_number(vr, x));
        inp
    }

    /// The BogieTrack values as a store (parameters and inputs of the setup).
    pub fn bogie_store(&self) -> Store {
        let mut store = Store::from_start(&bogie_core::variables::MODEL);
        self.bogie_params().write(&mut store);
        self.bogie_inputs().write(&mut store);
        store
    }

    /// The CccDetector parameters: their start values, `wheelbase = 2·bogie.a_b` unless
    /// the setup sets it, then the setup's.
    pub fn detector_params(&self) -> detector_core::Params {
        let mut p = detector_core::Params::DEFAULT;
        if let Some(a_b) = self.bogie_value("a_b") {
            p.wheelbase = 2.0 * a_b;
        }
        by_reference(&detector_core::variables::MODEL, &self.detector, |vr, x| p.set_number(vr, x));
        p
    }

    /// The detector configuration (checked).
    pub fn detector_config(&self) -> Result<Config> {
        let cfg = Config::of(&self.detector_params());
        let p = cfg.validate();
        if !p.is_empty() {
            bail!("detector parameters: {}", p.join("; "));
        }
        Ok(cfg)
    }

    /// A one-line description for reports.
    pub fn describe(&self) -> String {
        if let Some(sys) = &self.system {
            let sets: Vec<String> = sys.sets.iter().map(|(e, n, x)| format!("{e}.{n}={x}")).collect();
            let elsewhere = sys.failing.as_ref().map(|f| format!(", failures on {f}")).unwrap_or_default();
            return format!(
                "element {}{elsewhere} of {}{}",
                sys.bogie,
                sys.ssp.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default(),
                if sets.is_empty() { String::new() } else { format!(" with {}", sets.join(" ")) }
            );
        }
        if self.bogie.is_empty() && self.detector.is_empty() {
            return "BogieTrack and CccDetector defaults (Minden–Deutz bogie, ORE B176 track)".into();
        }
        let b: Vec<String> = self.bogie.iter().map(|(n, x)| format!("{n}={x}")).collect();
        let d: Vec<String> = self.detector.iter().map(|(n, x)| format!("{n}={x}")).collect();
        format!(
            "bogie: {}; detector: {}",
            if b.is_empty() { "defaults".into() } else { b.join(" ") },
            if d.is_empty() { "defaults".into() } else { d.join(" ") }
        )
    }
}

/// A start value as `set_value` reads it.
fn value_text(v: &cosim::fmu::Value) -> String {
    match v {
        cosim::fmu::Value::Real(x) => format!("{x:?}"),
        cosim::fmu::Value::Integer(i) => i.to_string(),
        cosim::fmu::Value::Boolean(b) => b.to_string(),
        cosim::fmu::Value::String(s) => s.clone(),
    }
}

/// Calls `set(value reference, x)` for each (name, x) of `values` that `info` has.
fn by_reference(info: &ModelInfo, values: &[(String, f64)], mut set: impl FnMut(u32, f64) -> bool) {
    for (name, x) in values {
        if let Some(v) = info.by_name(name) {
            set(v.value_reference, *x);
        }
    }
}

/// BogieTrack's start value of the speed V, in km/h (137: `start::V` is 137/3.6 and
/// converts back exactly): the speed of a sweep or study row that gives none.
pub fn start_speed_kmh() -> f64 {
    bogie_core::variables::start::V * 3.6
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A row without a speed runs at the model's start value, and its km/h figure
    /// (reports, sweep keys) converts back to those exact bits.
    #[test]
    fn the_default_speed_is_the_start_value_in_km_h() {
        let v = bogie_core::variables::start::V;
        assert_eq!(start_speed_kmh(), 137.0);
        assert_eq!((start_speed_kmh() / 3.6).to_bits(), v.to_bits());
    }

    #[test]
    fn names_values_and_ranges_are_checked() {
        let mut s = Setup::default();
        s.set("bogie.m_b=3200").unwrap();
        s.set("k_b=1.2e6").unwrap();
        s.set("detector.lambda_min=2").unwrap();
        s.set("bogie.track.seed=7").unwrap();
        assert_eq!(s.bogie_value("m_b"), Some(3200.0));
        assert_eq!(s.bogie_value("k_b"), Some(1.2e6));
        assert_eq!(s.detector, vec![("lambda_min".to_string(), 2.0)]);
        let e = |a: &str| format!("{:#}", Setup::default().set(a).unwrap_err());
        assert!(e("bogie.m_x=1").contains("has no parameter or input m_x"));
        assert!(e("bogie.m_b=heavy").contains("not a number"));
        assert!(e("bogie.damper1_failure=2").contains("above its maximum 1"));
        assert!(e("bogie.track.seed=1.5").contains("is an Integer"));
        assert!(e("bogie.a_b1=1").contains("output"));
        assert!(e("wheelbase").contains("expected ELEMENT.NAME=VALUE"));
    }

    #[test]
    fn the_detector_wheelbase_follows_the_bogie_unless_set() {
        let mut s = Setup::default();
        assert_eq!(s.detector_config().unwrap().wheelbase, 2.5);
        s.set("bogie.a_b=1.4").unwrap();
        assert_eq!(s.detector_config().unwrap().wheelbase, 2.8);
        s.set("detector.wheelbase=2.7").unwrap();
        assert_eq!(s.detector_config().unwrap().wheelbase, 2.7);
    }
}
