//! A run's time series and the statistics a summary column takes of it.

use anyhow::{anyhow, bail, Result};

/// The rows of a run: column names (`time` first), then (time, the other columns).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series {
    pub columns: Vec<String>,
    pub rows: Vec<(f64, Vec<f64>)>,
}

impl Series {
    /// Index of a column in a row (rows hold the columns after `time`).
    pub fn col(&self, name: &str) -> Result<usize> {
        self.columns.iter().skip(1).position(|c| c == name).ok_or_else(|| anyhow!("no output {name} in the results"))
    }
    pub fn times(&self) -> Vec<f64> {
        self.rows.iter().map(|(t, _)| *t).collect()
    }
}

/// One summary column: `name` is `stat` of `var`, over the rows where `when` is true.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputSpec {
    pub name: String,
    pub stat: Stat,
    pub var: String,
    pub when: Option<String>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Stat {
    Final,
    Mean,
    Rms,
    Min,
    Max,
    FirstTrue,
}

impl Stat {
    fn name(self) -> &'static str {
        match self {
            Stat::Final => "final",
            Stat::Mean => "mean",
            Stat::Rms => "rms",
            Stat::Min => "min",
            Stat::Max => "max",
            Stat::FirstTrue => "first_true",
        }
    }
}

/// Reads `[NAME=]STAT:ELEMENT.VARIABLE[@ELEMENT.CONDITION]`.
pub fn parse_output(s: &str) -> Result<OutputSpec> {
    let (name, rest) = match s.split_once('=') {
        Some((n, r)) => (Some(n.trim().to_string()), r),
        None => (None, s),
    };
    let (stat, var) = rest
        .split_once(':')
        .ok_or_else(|| anyhow!("--output {s}: expected [NAME=]STAT:ELEMENT.VARIABLE[@ELEMENT.CONDITION]"))?;
    let stat = match stat.trim() {
        "final" => Stat::Final,
        "mean" => Stat::Mean,
        "rms" => Stat::Rms,
        "min" => Stat::Min,
        "max" => Stat::Max,
        "first_true" => Stat::FirstTrue,
        x => bail!("--output {s}: unknown statistic '{x}' (final, mean, rms, min, max, first_true)"),
    };
    let (var, when) = match var.split_once('@') {
        Some((v, w)) => (v.trim().to_string(), Some(w.trim().to_string())),
        None => (var.trim().to_string(), None),
    };
    if when.is_some() && matches!(stat, Stat::Final | Stat::FirstTrue) {
        bail!("--output {s}: @CONDITION goes with mean, rms, min and max");
    }
    let name = name.unwrap_or_else(|| format!("{var}:{}", stat.name()));
    Ok(OutputSpec { name, stat, var, when })
}

/// Computes one output statistic over the rows of a run.
pub fn statistic(run: &Series, o: &OutputSpec) -> Result<Option<f64>> {
    let i = run.col(&o.var)?;
    let w = o.when.as_deref().map(|w| run.col(w)).transpose()?;
    let sel = || run.rows.iter().filter(move |(_, r)| w.map_or(true, |w| r[w] != 0.0)).map(move |(_, r)| r[i]);
    let n = sel().count();
    Ok(match o.stat {
        Stat::Final => run.rows.last().map(|(_, r)| r[i]),
        Stat::FirstTrue => run.rows.iter().find(|(_, r)| r[i] != 0.0).map(|(t, _)| *t),
        _ if n == 0 => None,
        Stat::Mean => Some(sel().sum::<f64>() / n as f64),
        Stat::Rms => Some((sel().map(|x| x * x).sum::<f64>() / n as f64).sqrt()),
        Stat::Min => sel().reduce(f64::min),
        Stat::Max => sel().reduce(f64::max),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_of_a_run() {
        let run = Series {
            columns: vec!["time".into(), "e.x".into(), "e.ok".into()],
            rows: vec![(0.0, vec![1.0, 0.0]), (0.5, vec![3.0, 1.0]), (1.0, vec![-2.0, 1.0])],
        };
        let st = |s: &str| statistic(&run, &parse_output(s).unwrap()).unwrap();
        assert_eq!(st("final:e.x"), Some(-2.0));
        assert_eq!(st("mean:e.x"), Some(2.0 / 3.0));
        assert_eq!(st("mean:e.x@e.ok"), Some(0.5));
        assert_eq!(st("rms:e.x@e.ok"), Some((13.0f64 / 2.0).sqrt()));
        assert_eq!(st("first_true:e.ok"), Some(0.5));
        assert_eq!(st("max:e.x"), Some(3.0));
        assert_eq!(parse_output("v=final:e.x").unwrap().name, "v");
        assert_eq!(parse_output("min:e.x").unwrap().name, "e.x:min");
        assert!(parse_output("final:e.x@e.ok").is_err());
        assert!(statistic(&run, &parse_output("final:e.y").unwrap()).is_err());
    }
}
