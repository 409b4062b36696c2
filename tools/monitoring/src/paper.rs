//! Table 2 and Fig. 8 of Dumitriu (2019) from the two FMUs.
//!
//! 20 s at 2048 Hz on the paper's track, 117 and 137 km/h; healthy and one damper
//! failed by 70/80/90 % on axle 1 or axle 2. The CCC at τ = −2a_b/V is averaged over the
//! windows whose centre t_0 lies in 6–14 s (the detector's `ccc` at time t belongs to
//! the window [t − T, t], centre t − T/2).

use crate::plot::{self, Panel, Series};
use crate::run_report::detector_parameter;
use crate::system_run::{Failure, Loaded, Scenario, Speed};
use anyhow::{Context, Result};
use std::path::Path;

/// A row of the paper's Table 2: (condition, axle, degree, CCC at 117 km/h, at 137 km/h).
pub type Row = (&'static str, u8, f64, f64, f64);

/// The paper's Table 2, from `tests/data/paper-table2.csv` (which the pytest of Table 2
/// reads too).
pub static TABLE2: std::sync::LazyLock<Vec<Row>> = std::sync::LazyLock::new(|| {
    table2(include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/data/paper-table2.csv")))
});

/// The rows of the CSV `text` (`#` lines are comments, the first other line the header).
fn table2(text: &'static str) -> Vec<Row> {
    let rows = text.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty()).skip(1);
    rows.map(|l| {
        let f: Vec<&str> = l.split(',').collect();
        let num = |i: usize| f.get(i).and_then(|x| x.trim().parse::<f64>().ok());
        match (f.first(), f.get(1).and_then(|a| a.parse().ok()), num(2), num(3), num(4)) {
            (Some(c), Some(axle), Some(d), Some(a), Some(b)) if f.len() == 5 => (*c, axle, d, a, b),
            _ => panic!("paper-table2.csv: bad row {l:?}"),
        }
    })
    .collect()
}

pub const SPEEDS: [f64; 2] = [117.0, 137.0];

/// Length of each run, s.
pub const DURATION: f64 = 20.0;

/// One curve of Fig. 8: its label and (window centre, CCC) points.
pub type Curve = (String, Vec<(f64, f64)>);

/// Our side of Table 2 and Fig. 8.
pub struct Paper {
    /// The detector's window, s.
    pub window: f64,
    /// Mean CCC per row of [`TABLE2`], at each of [`SPEEDS`].
    pub ours: Vec<[f64; 2]>,
    /// The curves per speed.
    pub curves: Vec<Vec<Curve>>,
}

/// Runs every row of Table 2 at both speeds: the track `seed` (the system's if none),
/// detector start values `sets` (NAME, VALUE); `progress(runs done, message)` before
/// each run.
pub fn run(
    loaded: &Loaded,
    seed: Option<i32>,
    sets: &[(String, f64)],
    progress: &dyn Fn(u64, String),
) -> Result<Paper> {
    let sets: Vec<(String, String, f64)> = sets.iter().map(|(k, v)| ("detector".to_string(), k.clone(), *v)).collect();
    let window =
        detector_parameter(loaded, &sets, "window", "detector").context("the detector has no parameter 'window'")?;
    let mut ours = vec![[f64::NAN; 2]; TABLE2.len()];
    let mut curves: Vec<Vec<Curve>> = vec![vec![], vec![]];
    for (si, &kmh) in SPEEDS.iter().enumerate() {
        for (ri, &(cond, axle, degree, _, _)) in TABLE2.iter().enumerate() {
            progress((si * TABLE2.len() + ri) as u64, format!("{kmh} km/h, {cond} {:.0} %", degree * 100.0));
            let sc = Scenario {
                speed: Speed::Constant(kmh / 3.6),
                failures: if axle > 0 { vec![Failure::step(axle, degree, 0.0, None)] } else { vec![] },
                seed,
                eta_adm: None,
                duration: DURATION,
                step: crate::DEFAULT_STEP,
                every: 1,
                sets: sets.clone(),
                events: vec![],
            };
            let run = loaded.run(&sc, &mut |_, _| {})?;
            if let Some(e) = run.error {
                return Err(e);
            }
            let t = run.times();
            let ccc = run.series("detector.ccc")?;
            let valid = run.series("detector.valid")?;
            let pts: Vec<(f64, f64)> = t
                .iter()
                .zip(ccc.iter().zip(&valid))
                .filter(|(_, (_, v))| **v != 0.0)
                .map(|(t, (c, _))| (t - window / 2.0, *c))
                .filter(|(t0, _)| (6.0 - 1e-9..=14.0 + 1e-9).contains(t0))
                .collect();
            ours[ri][si] = pts.iter().map(|p| p.1).sum::<f64>() / pts.len().max(1) as f64;
            let label = if axle == 0 { "normal".to_string() } else { format!("{cond} {:.0} %", degree * 100.0) };
            curves[si].push((label, pts));
        }
    }
    Ok(Paper { window, ours, curves })
}

impl Paper {
    /// table2.csv: ours and the paper's mean CCC per row.
    pub fn table_csv(&self) -> String {
        let mut table =
            String::from("condition,failure_degree,ccc_117_ours,ccc_117_paper,ccc_137_ours,ccc_137_paper\n");
        for (r, &(cond, _, degree, p117, p137)) in self.ours.iter().zip(TABLE2.iter()) {
            table += &format!("{cond},{degree},{:.6},{p117},{:.6},{p137}\n", r[0], r[1]);
        }
        table
    }

    /// Fig. 8: the CCC over the window centre at each speed, below the lowest healthy
    /// value shaded as the area of failure.
    pub fn figure(&self, path: &Path) -> Result<()> {
        let panels: Vec<Panel> = SPEEDS
            .iter()
            .zip(&self.curves)
            .map(|(kmh, cs)| {
                let lowest_healthy = cs[0].1.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
                let mut p = Panel::new(
                    format!("Fig. 8: CCC at τ = −2a_b/V, {kmh} km/h"),
                    "CCC",
                    cs.iter().map(|(l, pts)| Series { label: l.as_str(), points: pts.clone() }).collect(),
                );
                if lowest_healthy.is_finite() {
                    p.shade_below = Some((lowest_healthy, "area of failure"));
                }
                p.y_range = Some((0.0, 1.0));
                p.legend = plotters::prelude::SeriesLabelPosition::LowerLeft;
                p
            })
            .collect();
        plot::figure(path, "window centre t₀ (s)", &panels)
    }
}

#[cfg(test)]
mod table2_tests {
    /// The data file holds the paper's seven rows (its first and last as printed there).
    #[test]
    fn table2_is_read_from_its_data_file() {
        let t = &*super::TABLE2;
        assert_eq!(t.len(), 7);
        assert_eq!(t[0], ("normal", 0, 0.0, 0.925, 0.925));
        assert_eq!(t[6], ("axle 2", 2, 0.9, 0.597, 0.367));
    }
}
