//! The offline detector: the detector library over a recording, window by window,
//! and what `bogie detect` writes of it (a CSV of the windows, a figure).

use crate::in_process::Signals;
use crate::recording::Recording;
use anyhow::{anyhow, bail, Context, Result};
use detector_core::reference::Reference;
use detector_core::{Config, Detector, Output};
use std::path::Path;
use std::sync::Arc;

/// What the detector made of a simulated record: the output after every valid window,
/// and the `sensor_fault` of every evaluation, valid or not (window end in s, code).
pub struct Detection {
    pub windows: Vec<Output>,
    pub sensor: Vec<(f64, i32)>,
}

/// Runs the detector over a simulated record (the speed it is told per sample).
pub fn detect(cfg: Config, fs: f64, reference: Option<Arc<Reference>>, s: &Signals) -> Result<Detection> {
    let mut d = Detector::new(cfg, fs, reference).map_err(|e| anyhow!("{e}"))?;
    let (mut windows, mut sensor) = (Vec::new(), Vec::new());
    for ((&x, &y), &v) in s.a1.iter().zip(&s.a2).zip(&s.v) {
        if d.push(x, y, v) {
            sensor.push((d.out.window_end, d.out.sensor_fault));
            if d.out.valid {
                windows.push(d.out);
            }
        }
    }
    Ok(Detection { windows, sensor })
}

/// The valid windows of a recording: (window centre in s, the detector's output), the
/// first alarm (time, suspect axle), and what the FMU would log as warnings and events:
/// each sensor fault's start (with its kinds) and end, a speed error beyond the
/// tolerance (once).
pub struct Windows {
    pub rows: Vec<(f64, Output)>,
    pub first_alarm: Option<(f64, i32)>,
    pub notes: Vec<String>,
    /// Seconds of the recording's evaluations with a channel named faulty.
    pub sensor_seconds: f64,
}

/// Runs the detector over the recording `name` at the speeds `speeds` (m/s, one per
/// sample); refuses a recording too short for one window, or without a valid one.
pub fn detect_recording(
    name: &str,
    rec: &Recording,
    speeds: &[f64],
    cfg: Config,
    reference: Option<Arc<Reference>>,
) -> Result<Windows> {
    let n = rec.time.len();
    let mut d = Detector::new(cfg, rec.fs, reference).map_err(|e| anyhow!("{name}: {e}"))?;
    let (nw, _, _) = d.sizes();
    let need = d.needed() as usize;
    if n < need + 1 {
        bail!(
            "{name}: {:.2} s of data ({n} samples at {:.1} Hz) is too short for one window of {} s (+ {:.3} s of lag and filter): need {:.2} s",
            n as f64 / rec.fs,
            rec.fs,
            cfg.window,
            (need - nw) as f64 / rec.fs,
            (need + 1) as f64 / rec.fs
        );
    }
    let mut rows: Vec<(f64, Output)> = Vec::new();
    let mut first_alarm = None;
    let (mut notes, mut sensor_seconds) = (Vec::new(), 0.0);
    let hop = cfg.update_interval;
    for i in 0..n {
        if !d.push(rec.a1[i], rec.a2[i], speeds[i]) {
            continue;
        }
        let t = rec.time[i];
        let (started, ended) = d.take_sensor_events();
        for (k, ch) in [(0, "a1"), (1, "a2")] {
            if started & (1 << k) != 0 {
                notes.push(format!("t = {t:.2} s: accelerometer {ch} is faulty: {}", d.sensor_fault_text(k)));
            }
            if ended & (1 << k) != 0 {
                notes.push(format!("t = {t:.2} s: accelerometer {ch} is good again"));
            }
        }
        if d.out.sensor_fault != 0 {
            sensor_seconds += hop;
        }
        if let Some((eps, _)) = d.take_speed_warning() {
            notes.push(format!(
                "t = {t:.2} s: the correlation peak says the speed column reads {:+.1} % off the true speed (more than speed_tolerance = {} %)",
                eps * 100.0,
                cfg.speed_tolerance * 100.0
            ));
        }
        if d.out.valid {
            let centre = t - (nw as f64 - 1.0) / (2.0 * rec.fs);
            if d.out.verdict.fault && first_alarm.is_none() {
                first_alarm = Some((t, d.out.verdict.suspect_axle));
            }
            rows.push((centre, d.out));
        }
    }
    if rows.is_empty() && sensor_seconds > 0.0 {
        bail!("{name}: no valid window: a sensor was faulty throughout ({})", notes.join("; "));
    }
    if rows.is_empty() {
        bail!(
            "{name}: no valid window (speed below v_min = {} m/s = {:.0} km/h throughout?)",
            cfg.v_min,
            cfg.v_min * 3.6
        );
    }
    Ok(Windows { rows, first_alarm, notes, sensor_seconds })
}

/// Writes the windows as CSV: the window centre and the detector's outputs.
pub fn write_windows_csv(path: &Path, rows: &[(f64, Output)]) -> Result<()> {
    let mut w = csv::Writer::from_path(path).with_context(|| format!("writing {}", path.display()))?;
    w.write_record([
        "t_centre",
        "ccc",
        "tau",
        "ccc_peak",
        "tau_peak",
        "rms1",
        "rms2",
        "score1",
        "score2",
        "score_both",
        "fault",
        "suspect_axle",
        "fault_bare",
        "degree1",
        "degree2",
        "degree1_sd",
        "degree2_sd",
        "degree_rate",
    ])?;
    for (c, o) in rows {
        w.write_record(&[
            format!("{c}"),
            format!("{}", o.eval.ccc),
            format!("{}", o.eval.tau),
            format!("{}", o.eval.ccc_peak),
            format!("{}", o.eval.tau_peak),
            format!("{}", o.eval.rms1),
            format!("{}", o.eval.rms2),
            format!("{}", o.verdict.score1()),
            format!("{}", o.verdict.score2()),
            format!("{}", o.verdict.score_both()),
            format!("{}", o.verdict.fault as u8),
            format!("{}", o.verdict.suspect_axle),
            format!("{}", o.verdict.fault_bare as u8),
            format!("{}", o.severity.degree[0]),
            format!("{}", o.severity.degree[1]),
            format!("{}", o.severity.sd[0]),
            format!("{}", o.severity.sd[1]),
            format!("{}", o.severity.rate),
        ])?;
    }
    w.flush()?;
    Ok(())
}

/// "axle 1", "axle 2", "both axles".
pub fn axle_name(a: i32) -> String {
    if a == 3 {
        "both axles".into()
    } else {
        format!("axle {a}")
    }
}

/// Two panels: CCC at τ over the window centre with the bare method's failure area
/// (paper Fig. 17/18), and max(score1, score2) with the detector's threshold.
pub fn figure(path: &Path, title: &str, rows: &[(f64, Output)], cfg: &Config) -> Result<()> {
    use crate::plot::{Panel, Series};
    let pts = |f: &dyn Fn(&Output) -> f64| -> Vec<(f64, f64)> { rows.iter().map(|(t, o)| (*t, f(o))).collect() };
    let span = (rows.first().map(|r| r.0).unwrap_or(0.0), rows.last().map(|r| r.0).unwrap_or(1.0));
    let lowest = rows.iter().fold(1.0f64, |m, r| m.min(r.1.eval.ccc));
    let mut pc = Panel::new(
        format!("{title}: CCC at τ = −2a_b/V"),
        "CCC",
        vec![Series { label: "CCC at τ", points: pts(&|o| o.eval.ccc) }],
    );
    pc.shade_below = Some((cfg.bare_limit, "area of failure of the bare method (CCC < limit)"));
    pc.y_range = Some((0.0f64.min(lowest - 0.05), 1.0));
    pc.x_range = Some(span);
    pc.legend = plotters::prelude::SeriesLabelPosition::LowerLeft;
    let mut ps = Panel::new(
        "fault score max(score1, score2, score_both)",
        "score",
        vec![
            Series {
                label: "score",
                points: pts(&|o| o.verdict.scores.iter().cloned().fold(f64::NEG_INFINITY, f64::max)),
            },
            Series { label: "threshold", points: vec![(span.0, cfg.threshold), (span.1, cfg.threshold)] },
        ],
    );
    ps.x_range = Some(span);
    let mut panels = vec![pc, ps];
    if rows.iter().any(|(_, o)| o.severity.degree[0] >= 0.0) {
        let est: Vec<_> = rows.iter().map(|(t, o)| (*t, o.severity)).collect();
        let mut pd = crate::severity_plot::severity_panel(&est, None);
        pd.x_range = Some(span);
        panels.push(pd);
    }
    crate::plot::figure(path, "window centre t₀ (s)", &panels)
}

/// The final severity in words: "degree1 0.02 ± 0.02, degree2 0.61 ± 0.02 (trend
/// +0.10/h)" (the loss of damping of each damper, 0 healthy … 1 none left; the trend of
/// the larger per hour), or why it is not defined.
pub fn severity_text(e: &detector_core::severity::Estimate) -> String {
    if e.degree[0] < 0.0 {
        return "not defined (no failure signatures in the reference: the vehicle-independent rule, or learning)"
            .into();
    }
    format!(
        "degree1 {:.2} ± {:.2}, degree2 {:.2} ± {:.2} (trend {:+.2}/h)",
        e.degree[0], e.sd[0], e.degree[1], e.sd[1], e.rate
    )
}
