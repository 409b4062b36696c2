//! What a run of the monitoring system shows: the verdict of its summary, and the
//! plots (accelerations, spectra, CCC with the failure area and the alarm).

use crate::plot::{self, Panel, Series};
use crate::severity_plot::severity_panel;
use crate::system_run::{Failure, Loaded, Pair, Run, Scenario};
use anyhow::Result;
use detector_core::severity::Estimate;
use std::collections::HashMap;
use std::path::Path;

/// What the summary says about one run.
pub struct Verdict {
    pub rms: (f64, f64),
    pub mean_ccc: Option<f64>,
    pub fault: bool,
    pub axle: i64,
    pub alarm: Option<f64>,
    /// The alarm's time is the detector's own (an FMI 3.0 early return at the grid
    /// sample that raised it), not the communication point after it.
    pub alarm_exact: bool,
    /// The detector's severity at the end (if it has the outputs).
    pub severity: Option<Estimate>,
}

/// The verdict of the detector of `pair`.
pub fn verdict(run: &Run, pair: &Pair) -> Result<Verdict> {
    let (b, d) = (&pair.bogie, &pair.detector);
    let a1 = run.series(&format!("{b}.a_b1"))?;
    let a2 = run.series(&format!("{b}.a_b2"))?;
    let rms = |x: &[f64]| (x.iter().map(|v| v * v).sum::<f64>() / x.len().max(1) as f64).sqrt();
    let t = run.times();
    let ccc = run.series(&format!("{d}.ccc"))?;
    let valid = run.series(&format!("{d}.valid"))?;
    let fault = run.series(&format!("{d}.fault"))?;
    let axle = run.series(&format!("{d}.suspect_axle"))?;
    let cv: Vec<f64> = ccc.iter().zip(&valid).filter(|(_, v)| **v != 0.0).map(|(c, _)| *c).collect();
    let mean_ccc = (!cv.is_empty()).then(|| cv.iter().sum::<f64>() / cv.len() as f64);
    let first = fault.iter().position(|f| *f != 0.0);
    // An FMI 3.0 detector returns early at the grid sample that raises the alarm: its
    // event in the step before the first row that shows it is the alarm's time.
    let events = run.events.iter().find(|(e, _)| e == d).map(|(_, ev)| ev.as_slice()).unwrap_or_default();
    let exact = first.and_then(|i| {
        let from = if i > 0 { t[i - 1] } else { f64::NEG_INFINITY };
        events.iter().rev().find(|&&e| e >= from && e <= t[i]).copied()
    });
    let alarm = exact.or(first.map(|i| t[i]));
    let last = |name: &str| run.series(&format!("{d}.{name}")).ok().and_then(|s| s.last().copied());
    let severity = match ["degree1", "degree2", "degree1_sd", "degree2_sd", "degree_rate"].map(last) {
        [Some(d1), Some(d2), Some(s1), Some(s2), Some(rate)] => Some(Estimate { degree: [d1, d2], sd: [s1, s2], rate }),
        _ => None,
    };
    Ok(Verdict {
        rms: (rms(&a1), rms(&a2)),
        mean_ccc,
        fault: fault.last().is_some_and(|f| *f != 0.0),
        axle: axle.last().map(|a| *a as i64).unwrap_or(0),
        alarm,
        alarm_exact: exact.is_some(),
        severity,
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

/// Plots of `pair` into `dir`, each file name after `prefix`: accelerations, spectra,
/// CCC with the failure area and the alarm. `on`: the element each failure of the
/// scenario is on (only those on the pair's bogie are marked).
pub fn plots(
    dir: &Path,
    run: &Run,
    sc: &Scenario,
    limits: &Limits,
    pair: &Pair,
    on: &[&str],
    prefix: &str,
) -> Result<()> {
    let t = run.times();
    let (b, d) = (pair.bogie.as_str(), pair.detector.as_str());
    let pts = |name: &str| -> Result<Vec<(f64, f64)>> { Ok(t.iter().copied().zip(run.series(name)?).collect()) };
    let onset: Vec<(f64, String)> = sc
        .failures
        .iter()
        .zip(on)
        .filter(|(_, e)| **e == b)
        .map(|(f, _)| (f.time, format!("damper {} fails ({:.0} %)", f.axle, 100.0 * f.degree)))
        .collect();
    let file = |name: &str| dir.join(format!("{prefix}{name}"));
    let mut p1 = Panel::new(
        "bogie frame acceleration above axle 1 (a_b1)",
        "m/s²",
        vec![Series { label: "a_b1", points: pts(&format!("{b}.a_b1"))? }],
    );
    p1.markers = onset.clone();
    let mut p2 = Panel::new(
        "bogie frame acceleration above axle 2 (a_b2)",
        "m/s²",
        vec![Series { label: "a_b2", points: pts(&format!("{b}.a_b2"))? }],
    );
    p2.markers = onset.clone();
    plot::figure(&file("accelerations.svg"), "time (s)", &[p1, p2])?;
    let dt = if t.len() > 1 { t[1] - t[0] } else { sc.step };
    let fs = 1.0 / dt;
    let nfft = (fs * 4.0).round() as usize;
    let mut sp = Panel::new(
        format!("power spectral density (Welch, {:.2} Hz resolution, from the rows at {fs:.0} Hz)", fs / nfft as f64),
        "(m/s²)²/Hz",
        vec![
            Series {
                label: "a_b1",
                points: plot::welch(&run.series(&format!("{b}.a_b1"))?, fs, nfft, 200f64.min(fs / 2.0)),
            },
            Series {
                label: "a_b2",
                points: plot::welch(&run.series(&format!("{b}.a_b2"))?, fs, nfft, 200f64.min(fs / 2.0)),
            },
        ],
    );
    sp.log_y = true;
    plot::figure(&file("spectra.svg"), "frequency (Hz)", &[sp])?;
    let col = |name: &str| format!("{d}.{name}");
    let valid = run.series(&col("valid"))?;
    let mask = |name: &str| -> Result<Vec<(f64, f64)>> {
        Ok(held(
            t.iter()
                .copied()
                .zip(run.series(name)?)
                .zip(&valid)
                .map(|((t, c), v)| (t, if *v != 0.0 { c } else { f64::NAN })),
        ))
    };
    let span = Some((t.first().copied().unwrap_or(0.0), t.last().copied().unwrap_or(1.0)));
    let mut series = vec![Series { label: "CCC at τ = −2a_b/V", points: mask(&col("ccc"))? }];
    if run.col(&col("ccc_peak")).is_ok() {
        series.push(Series { label: "peak CCC (over the lag range)", points: mask(&col("ccc_peak"))? });
    }
    let mut pc = Panel::new("cross-correlation coefficient of the two accelerations (paper Fig. 8/18)", "CCC", series);
    pc.y_range = Some((0.0, 1.0));
    pc.x_range = span;
    pc.legend = plotters::prelude::SeriesLabelPosition::LowerLeft;
    if let Some(limit) = limits.bare_limit {
        pc.shade_below = Some((limit, "area of failure of the bare method (CCC < limit)"));
    }
    pc.markers = onset.clone();
    let fault = run.series(&col("fault"))?;
    let alarm = fault.iter().position(|f| *f != 0.0).map(|i| (t[i], format!("alarm at {:.2} s", t[i])));
    pc.markers.extend(alarm.clone());
    let mut panels = vec![pc];
    if run.col(&col("score1")).is_ok() && run.col(&col("score2")).is_ok() {
        let mut series = vec![
            Series { label: "score, axle 1", points: mask(&col("score1"))? },
            Series { label: "score, axle 2", points: mask(&col("score2"))? },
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
    if run.col(&col("degree1")).is_ok() {
        panels.push(severity(run, sc, pair, on, &col)?);
    }
    plot::figure(&file("ccc.svg"), "time (s)", &panels)?;
    Ok(())
}

/// The severity panel of `pair`'s detector: the estimated degrees ±σ at every window
/// change, and the true degree of each axle of the scenario's failures on its bogie.
fn severity(
    run: &Run,
    sc: &Scenario,
    pair: &Pair,
    on: &[&str],
    col: &dyn Fn(&str) -> String,
) -> Result<Panel<'static>> {
    let t = run.times();
    let cols = ["degree1", "degree2", "degree1_sd", "degree2_sd", "degree_rate"].map(col);
    let series: Vec<Vec<f64>> = cols.iter().map(|c| run.series(c)).collect::<Result<_>>()?;
    let mut est: Vec<(f64, Estimate)> = Vec::new();
    for (k, &tk) in t.iter().enumerate() {
        let e = Estimate { degree: [series[0][k], series[1][k]], sd: [series[2][k], series[3][k]], rate: series[4][k] };
        // The points where the estimate changes (and the ends), drawn as steps.
        let last = est.last().map(|p| p.1);
        if last != Some(e) || k + 1 == t.len() {
            if let Some(l) = last {
                est.push((tk, l));
            }
            est.push((tk, e));
        }
    }
    let mine: Vec<&Failure> = sc.failures.iter().zip(on).filter(|(_, e)| **e == pair.bogie).map(|(f, _)| f).collect();
    let truth = (!mine.is_empty()).then(|| {
        // The degree of each axle over the run (a step or a ramp), sampled finely enough
        // for a step to show as one.
        let n = 400usize;
        let (t0, t1) = (t.first().copied().unwrap_or(0.0), t.last().copied().unwrap_or(1.0));
        let mut times: Vec<f64> = (0..=n).map(|i| t0 + (t1 - t0) * i as f64 / n as f64).collect();
        for f in &mine {
            times.extend([f.time - 1e-9, f.time]);
        }
        times.retain(|x| (t0..=t1).contains(x));
        times.sort_by(f64::total_cmp);
        [1u8, 2].map(|axle| {
            times
                .iter()
                .map(|&x| (x, mine.iter().filter(|f| f.axle == axle).map(|f| f.degree_at(x)).fold(0.0, f64::max)))
                .collect()
        })
    });
    let mut p = severity_panel(&est, truth);
    p.x_range = Some((t.first().copied().unwrap_or(0.0), t.last().copied().unwrap_or(1.0)));
    Ok(p)
}

/// The points of a signal that holds its value between changes (the detector's outputs
/// change once per window): the first and last point of every run of equal values, so
/// the plot draws the same steps from a few points instead of one per sample.
fn held(points: impl Iterator<Item = (f64, f64)>) -> Vec<(f64, f64)> {
    let same = |a: f64, b: f64| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
    let mut out: Vec<(f64, f64)> = Vec::new();
    let mut last: Option<(f64, f64)> = None;
    for p in points {
        match (last, out.last()) {
            (Some(l), Some(o)) if same(l.1, p.1) && same(o.1, p.1) => {}
            (Some(l), _) if !same(l.1, p.1) && out.last().map_or(true, |o| o.0 != l.0) => {
                out.push(l);
                out.push(p);
            }
            _ => out.push(p),
        }
        last = Some(p);
    }
    if let Some(l) = last.filter(|l| out.last().map_or(true, |o| o.0 != l.0)) {
        out.push(l);
    }
    out
}

/// The track seed the system's (first) bogie runs with when --seed is not given.
pub fn seed_of(loaded: &Loaded) -> String {
    let first = loaded.bogies().first().map(|b| b.to_string());
    let bogie = loaded.ssd.components.iter().position(|c| Some(&c.name) == first.as_ref());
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

/// A parameter of the detector element `detector` as the run used it: --set, else the
/// SSD binding, else the start value.
pub fn detector_parameter(loaded: &Loaded, sets: &[(String, String, f64)], name: &str, detector: &str) -> Option<f64> {
    let i = loaded.ssd.components.iter().position(|c| c.name == detector)?;
    if let Some((_, _, v)) = sets.iter().find(|(e, n, _)| e == detector && n == name) {
        return Some(*v);
    }
    let ov: HashMap<_, _> = loaded.ssd.components[i].parameters.iter().cloned().collect();
    if let Some(v) = ov.get(name) {
        return Some(v.as_f64());
    }
    loaded.fmus[i].var(name).ok()?.start.as_ref().map(|v| v.as_f64())
}

pub fn limits_of(loaded: &Loaded, sc: &Scenario, detector: &str) -> Limits {
    Limits {
        threshold: detector_parameter(loaded, &sc.sets, "threshold", detector),
        bare_limit: detector_parameter(loaded, &sc.sets, "bare_limit", detector),
    }
}

#[cfg(test)]
mod held_tests {
    #[test]
    fn a_held_signal_keeps_the_ends_of_its_runs() {
        let pts =
            [(0.0, 1.0), (1.0, 1.0), (2.0, 1.0), (3.0, 2.0), (4.0, 2.0), (5.0, f64::NAN), (6.0, f64::NAN), (7.0, 3.0)];
        let got = super::held(pts.iter().copied());
        let t: Vec<f64> = got.iter().map(|p| p.0).collect();
        assert_eq!(t, vec![0.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]);
        assert_eq!(got[1].1, 1.0);
        assert_eq!(got[2].1, 2.0);
    }
}
