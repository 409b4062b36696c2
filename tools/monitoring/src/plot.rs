//! SVG figures (plotters): time series, spectra, CCC with the failure area.

use std::path::Path;

use anyhow::{anyhow, Result};
use plotters::prelude::*;

/// One curve.
pub struct Series<'a> {
    pub label: &'a str,
    pub points: Vec<(f64, f64)>,
}

/// A band between two curves (x, lower, upper), e.g. an estimate's ±σ, shaded in the
/// colour of the series it belongs to.
pub struct Band {
    pub series: usize,
    pub points: Vec<(f64, f64, f64)>,
}

/// A figure: stacked panels sharing the x axis.
pub struct Panel<'a> {
    pub title: String,
    pub y_label: &'a str,
    pub series: Vec<Series<'a>>,
    pub log_y: bool,
    /// Shade y below this value (the failure area of the CCC), with its label.
    pub shade_below: Option<(f64, &'a str)>,
    /// Vertical markers (x, label), e.g. failure onset and alarm.
    pub markers: Vec<(f64, String)>,
    /// Fixed y range.
    pub y_range: Option<(f64, f64)>,
    /// Fixed x range (time plots span the whole run).
    pub x_range: Option<(f64, f64)>,
    /// Where the legend goes (away from the curves).
    pub legend: SeriesLabelPosition,
    /// Shaded bands under the curves.
    pub bands: Vec<Band>,
}

impl<'a> Panel<'a> {
    pub fn new(title: impl Into<String>, y_label: &'a str, series: Vec<Series<'a>>) -> Self {
        Panel {
            title: title.into(),
            y_label,
            series,
            log_y: false,
            shade_below: None,
            markers: vec![],
            y_range: None,
            x_range: None,
            legend: SeriesLabelPosition::UpperRight,
            bands: vec![],
        }
    }
}

const COLORS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
];

fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("plotting: {e:?}")
}

/// Draws `panels` stacked vertically into an SVG file.
pub fn figure(path: &Path, x_label: &str, panels: &[Panel]) -> Result<()> {
    let h = 320 * panels.len() as u32;
    let root = SVGBackend::new(path, (960, h)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let areas = root.split_evenly((panels.len(), 1));
    for (p, area) in panels.iter().zip(areas.iter()) {
        let pts = p
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|(x, y)| x.is_finite() && y.is_finite() && (!p.log_y || *y > 0.0));
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for &(x, y) in pts {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        if !x0.is_finite() {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        if let Some((a, b)) = p.y_range {
            (y0, y1) = (a, b);
        }
        if let Some((a, b)) = p.x_range {
            (x0, x1) = (a, b);
        }
        if let Some((s, _)) = p.shade_below {
            y0 = y0.min(s - 0.05);
        }
        if x1 <= x0 {
            x1 = x0 + 1.0;
        }
        if y1 <= y0 {
            y1 = y0 + 1.0;
        }
        let mut b = ChartBuilder::on(area);
        b.caption(&p.title, ("sans-serif", 18)).margin(10).x_label_area_size(36).y_label_area_size(70);
        macro_rules! draw {
            ($chart:expr) => {{
                let mut c = $chart;
                c.configure_mesh()
                    .x_desc(x_label)
                    .y_desc(p.y_label)
                    .y_label_formatter(&|y: &f64| fmt_tick(*y, p.log_y))
                    .draw()
                    .map_err(err)?;
                if let Some((s, label)) = p.shade_below {
                    c.draw_series(std::iter::once(Rectangle::new(
                        [(x0, y0), (x1, s)],
                        RGBColor(255, 200, 200).mix(0.5).filled(),
                    )))
                    .map_err(err)?
                    .label(label)
                    .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], RGBColor(255, 200, 200).filled()));
                }
                for band in &p.bands {
                    // Each run of finite points one polygon: along the upper edge, back
                    // along the lower.
                    let col = COLORS[band.series % COLORS.len()];
                    for run in band.points.split(|(x, a, b)| !(x.is_finite() && a.is_finite() && b.is_finite())) {
                        if run.len() < 2 {
                            continue;
                        }
                        let edge: Vec<(f64, f64)> = run
                            .iter()
                            .map(|&(x, _, b)| (x, b.clamp(y0, y1)))
                            .chain(run.iter().rev().map(|&(x, a, _)| (x, a.clamp(y0, y1))))
                            .collect();
                        c.draw_series(std::iter::once(Polygon::new(edge, col.mix(0.2).filled()))).map_err(err)?;
                    }
                }
                for (i, s) in p.series.iter().enumerate() {
                    let col = COLORS[i % COLORS.len()];
                    c.draw_series(LineSeries::new(
                        s.points.iter().copied().filter(|(_, y)| y.is_finite() && (!p.log_y || *y > 0.0)),
                        col.stroke_width(1),
                    ))
                    .map_err(err)?
                    .label(s.label)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], col.stroke_width(2)));
                }
                for (i, (x, label)) in p.markers.iter().enumerate() {
                    let col = if i % 2 == 0 { BLACK } else { RGBColor(200, 0, 0) };
                    c.draw_series(std::iter::once(PathElement::new(vec![(*x, y0), (*x, y1)], col.stroke_width(2))))
                        .map_err(err)?
                        .label(label.as_str())
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], col.stroke_width(2)));
                }
                c.configure_series_labels()
                    .position(p.legend.clone())
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .draw()
                    .map_err(err)?;
            }};
        }
        if p.log_y {
            draw!(b.build_cartesian_2d(x0..x1, (y0..y1).log_scale()).map_err(err)?);
        } else {
            draw!(b.build_cartesian_2d(x0..x1, y0..y1).map_err(err)?);
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

fn fmt_tick(y: f64, log: bool) -> String {
    if log {
        format!("{y:.0e}")
    } else if y != 0.0 && (y.abs() < 1e-3 || y.abs() >= 1e5) {
        format!("{y:.1e}")
    } else {
        let s = format!("{y:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// One-sided power spectral density by Welch's method (Hann window, 50 % overlap):
/// returns (f in Hz, PSD in unit²/Hz) up to `f_max`.
pub fn welch(x: &[f64], fs: f64, nfft: usize, f_max: f64) -> Vec<(f64, f64)> {
    use rustfft::{num_complex::Complex, FftPlanner};
    let nfft = nfft.min(x.len()).max(8);
    let w: Vec<f64> =
        (0..nfft).map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / nfft as f64).cos()).collect();
    let u: f64 = w.iter().map(|v| v * v).sum::<f64>() * fs;
    let fft = FftPlanner::new().plan_fft_forward(nfft);
    let mut acc = vec![0.0; nfft / 2 + 1];
    let mut segs = 0;
    let mut buf = vec![Complex::new(0.0, 0.0); nfft];
    let mut start = 0;
    while start + nfft <= x.len() {
        let seg = &x[start..start + nfft];
        let mean = seg.iter().sum::<f64>() / nfft as f64;
        for i in 0..nfft {
            buf[i] = Complex::new((seg[i] - mean) * w[i], 0.0);
        }
        fft.process(&mut buf);
        for (k, a) in acc.iter_mut().enumerate() {
            let s = if k == 0 || k == nfft / 2 { 1.0 } else { 2.0 };
            *a += s * buf[k].norm_sqr() / u;
        }
        segs += 1;
        start += nfft / 2;
    }
    acc.iter()
        .enumerate()
        .map(|(k, a)| (k as f64 * fs / nfft as f64, a / segs.max(1) as f64))
        .filter(|(f, _)| *f > 0.0 && *f <= f_max)
        .collect()
}
