//! The damper conditions of a study: healthy, one damper failed, both failed.

use anyhow::{anyhow, bail, Result};

/// A damper condition: failure degrees of axle 1 and axle 2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Condition {
    pub d1: f64,
    pub d2: f64,
}

impl Condition {
    /// The suspect_axle a correct verdict gives: 0 healthy, 1, 2, 3 both.
    pub fn axle(&self) -> i32 {
        match (self.d1 > 0.0, self.d2 > 0.0) {
            (false, false) => 0,
            (true, false) => 1,
            (false, true) => 2,
            (true, true) => 3,
        }
    }

    /// The smaller non-zero degree (what "a failure of 50 % or more" refers to).
    pub fn degree(&self) -> f64 {
        match self.axle() {
            1 => self.d1,
            2 => self.d2,
            3 => self.d1.min(self.d2),
            _ => 0.0,
        }
    }

    pub fn label(&self) -> String {
        let p = |d: f64| format!("{:.0}", d * 100.0);
        match self.axle() {
            0 => "healthy".into(),
            1 => format!("a1 {}%", p(self.d1)),
            2 => format!("a2 {}%", p(self.d2)),
            _ => format!("both {}/{}%", p(self.d1), p(self.d2)),
        }
    }
}

/// The conditions of a study: healthy, each degree on each axle, the pairs.
pub fn conditions(failures: &[f64], both: &[String]) -> Result<Vec<Condition>> {
    let mut c = vec![Condition { d1: 0.0, d2: 0.0 }];
    for &d in failures {
        if !(d > 0.0 && d <= 1.0) {
            bail!("--failures {d}: degrees are in (0, 1]");
        }
        c.push(Condition { d1: d, d2: 0.0 });
        c.push(Condition { d1: 0.0, d2: d });
    }
    for p in both {
        let (a, b) = p.split_once('/').ok_or_else(|| anyhow!("--both {p}: expected D1/D2, e.g. 0.5/0.9"))?;
        let (d1, d2): (f64, f64) = (
            a.trim().parse().map_err(|_| anyhow!("--both {p}: D1 is not a number"))?,
            b.trim().parse().map_err(|_| anyhow!("--both {p}: D2 is not a number"))?,
        );
        if !(d1 > 0.0 && d1 <= 1.0 && d2 > 0.0 && d2 <= 1.0) {
            bail!("--both {p}: degrees are in (0, 1]");
        }
        c.push(Condition { d1, d2 });
    }
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conditions_and_their_expected_axles() {
        let c = conditions(&[0.5], &["0.5/0.9".into()]).unwrap();
        assert_eq!(c.iter().map(|c| c.axle()).collect::<Vec<_>>(), vec![0, 1, 2, 3]);
        assert_eq!(c[3].degree(), 0.5);
        assert!(conditions(&[1.5], &[]).is_err());
        assert!(conditions(&[], &["0.5".into()]).is_err());
    }
}
