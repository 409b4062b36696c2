//! The condition of the dampers over time: the estimated failure degrees with their
//! ±σ band, and the true degrees where the run knows them.

use crate::plot::{Band, Panel, Series};
use detector_core::severity::Estimate;

/// The panel of the estimates `est` (time, estimate; undefined ones left out) and, if
/// given, the true degrees of axle 1 and 2 over time.
pub fn severity_panel(est: &[(f64, Estimate)], truth: Option<[Vec<(f64, f64)>; 2]>) -> Panel<'static> {
    let defined = |e: &Estimate| e.degree[0] >= 0.0;
    let curve = |i: usize| -> Vec<(f64, f64)> {
        est.iter().map(|(t, e)| (*t, if defined(e) { e.degree[i] } else { f64::NAN })).collect()
    };
    let band = |i: usize| -> Band {
        let points = est
            .iter()
            .map(|(t, e)| match defined(e) {
                true => (*t, e.degree[i] - e.sd[i], e.degree[i] + e.sd[i]),
                false => (*t, f64::NAN, f64::NAN),
            })
            .collect();
        Band { series: i, points }
    };
    let mut series = vec![
        Series { label: "degree1 (axle 1) ± σ", points: curve(0) },
        Series { label: "degree2 (axle 2) ± σ", points: curve(1) },
    ];
    if let Some([t1, t2]) = truth {
        series.push(Series { label: "true degree, axle 1", points: t1 });
        series.push(Series { label: "true degree, axle 2", points: t2 });
    }
    let mut p = Panel::new("estimated loss of damping of each damper (0 healthy, 1 no damping left)", "degree", series);
    p.bands = vec![band(0), band(1)];
    p.y_range = Some((0.0, 1.0));
    p.legend = plotters::prelude::SeriesLabelPosition::UpperLeft;
    p
}
