//! The online detector: band-pass → sliding sums → window evaluation → verdict, one
//! sample at a time. Used by the FMU (one sample per communication step), by
//! `bogie detect` (CSV recordings) and by `bogie study`.

use crate::bandpass::{band, Design, StereoBandPass};
use crate::ccc::{evaluate, lags_used, Evaluation};
use crate::learn::{reference_from_rows, Bins};
use crate::reference::{RefPoint, Reference, Source};
use crate::variables::Params;
use crate::verdict::{features, scores_with, Alarm, Features, Surface, Verdict, N_FEATURES};
use crate::window::CrossSums;
use std::sync::Arc;

/// The parameters (the names of docs/detector.md, "Parameters").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Config {
    /// 2a_b, m.
    pub wheelbase: f64,
    /// Window length T, s.
    pub window: f64,
    /// Time between window evaluations, s.
    pub update_interval: f64,
    pub lambda_min: f64,
    pub lambda_max: f64,
    pub filter: bool,
    /// Butterworth prototype order (the band-pass has twice this order).
    pub filter_order: usize,
    /// Limit of the fault score max(z1, z2).
    pub threshold: f64,
    pub alarm_windows: u32,
    /// Lowest usable speed, m/s.
    pub v_min: f64,
    /// CCC limit of the bare method (output `fault_bare`).
    pub bare_limit: f64,
    /// Wheel diameter, m: a notch follows the wheel-rotation line V/(π D) on both
    /// channels (when the filter is on); 0 for none.
    pub wheel_diameter: f64,
    /// Rate (Hz) at which lagged products enter the window sums after the band-pass:
    /// every D = max(1, ⌊f_s/sum_rate⌋)-th sample (see [`crate::window`]). Must exceed
    /// 2·V/λ_min for the sums to be alias-free; 0: every sample. Ignored (every
    /// sample) with the filter off.
    pub sum_rate: f64,
    /// Learning phase, s from the first sample (0: none): the windows are taken as
    /// healthy and build the baseline by speed bin ([`crate::learn`]); after it the
    /// detector monitors the speeds it has learned.
    pub learn_time: f64,
}

impl Config {
    /// The configuration of the detector parameters `p` (the model description's
    /// `Params`; negative counts clamp to 0).
    pub fn of(p: &Params) -> Config {
        Config {
            wheelbase: p.wheelbase,
            window: p.window,
            update_interval: p.update_interval,
            lambda_min: p.lambda_min,
            lambda_max: p.lambda_max,
            filter: p.filter,
            filter_order: p.filter_order.max(0) as usize,
            threshold: p.threshold,
            alarm_windows: p.alarm_windows.max(0) as u32,
            v_min: p.v_min,
            bare_limit: p.bare_limit,
            wheel_diameter: p.wheel_diameter,
            sum_rate: p.sum_rate,
            learn_time: p.learn_time,
        }
    }

    /// The configuration of the parameters in `store`.
    pub fn from_store(store: &model_description::Store) -> Config {
        Config::of(&Params::from_store(store))
    }
}

/// The start values of the model description.
impl Default for Config {
    fn default() -> Self {
        Config::of(&Params::DEFAULT)
    }
}

/// Quality of the wheel-line notch (−3 dB width f/Q).
pub const NOTCH_Q: f64 = 4.0;

/// Default `sum_rate`, Hz: above 2·V/λ_min = 100 Hz at the largest speed the interface
/// accepts (V ≤ 150 m/s) with λ_min = 3 m, a power of two so that D = 16 divides the
/// default window and hop at 2048 Hz.
pub const DEFAULT_SUM_RATE: f64 = crate::variables::start::SUM_RATE;

/// Relative speed change that triggers a new band-pass design.
pub const REDESIGN: f64 = 0.005;

impl Config {
    /// Every problem with the parameters (empty if none).
    pub fn validate(&self) -> Vec<String> {
        let mut p = Vec::new();
        let pos = |x: f64| x.is_finite() && x > 0.0;
        if !pos(self.wheelbase) {
            p.push(format!("wheelbase = {} m must be positive", self.wheelbase));
        }
        if !pos(self.window) {
            p.push(format!("window = {} s must be positive", self.window));
        }
        if !pos(self.update_interval) {
            p.push(format!("update_interval = {} s must be positive", self.update_interval));
        }
        if !pos(self.v_min) {
            p.push(format!("v_min = {} m/s must be positive", self.v_min));
        }
        if !(pos(self.lambda_min) && pos(self.lambda_max) && self.lambda_min < self.lambda_max) {
            p.push(format!(
                "lambda_min = {} m must be positive and below lambda_max = {} m",
                self.lambda_min, self.lambda_max
            ));
        }
        if self.filter_order == 0 || self.filter_order > crate::bandpass::MAX_ORDER {
            p.push(format!("filter_order = {} is outside 1..={}", self.filter_order, crate::bandpass::MAX_ORDER));
        }
        if !(self.wheel_diameter.is_finite() && self.wheel_diameter >= 0.0) {
            p.push(format!("wheel_diameter = {} m must be >= 0 (0: no notch)", self.wheel_diameter));
        }
        if !(self.sum_rate.is_finite() && self.sum_rate >= 0.0) {
            p.push(format!("sum_rate = {} Hz must be >= 0 (0: products at every sample)", self.sum_rate));
        } else if self.filter
            && self.sum_rate > 0.0
            && pos(self.v_min)
            && pos(self.lambda_min)
            && self.sum_rate <= self.min_sum_rate()
        {
            p.push(format!(
                "sum_rate = {} Hz must exceed 2·v_min/lambda_min = {} Hz (the products of the band-passed signals reach 2·V/lambda_min; sampled slower they alias at every usable speed) or be 0 (every sample)",
                self.sum_rate,
                self.min_sum_rate()
            ));
        }
        if !(self.learn_time.is_finite() && self.learn_time >= 0.0) {
            p.push(format!("learn_time = {} s must be >= 0 (0: no learning)", self.learn_time));
        }
        if self.alarm_windows == 0 {
            p.push("alarm_windows must be at least 1".into());
        }
        if !self.threshold.is_finite() {
            p.push(format!("threshold = {} is not finite", self.threshold));
        }
        if pos(self.wheelbase) && pos(self.v_min) && pos(self.window) && self.window <= self.max_lag_time() {
            p.push(format!(
                "window = {} s is not longer than the largest lag searched, 1.5·wheelbase/v_min = {:.3} s (raise window or v_min)",
                self.window,
                self.max_lag_time()
            ));
        }
        p
    }

    /// 2·v_min/λ_min, Hz: the lowest `sum_rate` that is alias-free at the lowest usable speed.
    pub fn min_sum_rate(&self) -> f64 {
        2.0 * self.v_min / self.lambda_min
    }

    /// The decimation D of the product times at sample rate `fs` (1 with the filter off
    /// or `sum_rate` = 0).
    pub fn decimation(&self, fs: f64) -> usize {
        if !(self.filter && self.sum_rate > 0.0 && fs.is_finite() && fs > 0.0) {
            return 1;
        }
        let d = (fs / self.sum_rate).floor();
        if d >= 1.0 {
            d.min(1e9) as usize
        } else {
            1
        }
    }

    /// The largest |τ| the detector tracks: 1.5·2a_b/v_min (peak search up to 1.5 τ).
    pub fn max_lag_time(&self) -> f64 {
        1.5 * self.wheelbase / self.v_min
    }
}

/// Everything the detector outputs after a sample.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Output {
    pub eval: Evaluation,
    pub features: Features,
    pub verdict: Verdict,
    /// The latest evaluation used a full window at a usable speed.
    pub valid: bool,
    /// Valid windows evaluated so far.
    pub windows: u64,
    /// Time (s since the first sample) of the newest sample of the latest window.
    pub window_end: f64,
    /// The detector is in its learning phase (the windows build the baseline).
    pub learning: bool,
    /// The latest window's speed is outside the reference (no verdict: `valid` false).
    pub outside: bool,
}

/// The learning phase: until which sample, what it gathered, and the reference whose
/// failure signatures the learned rows take (if it covers them).
#[derive(Clone, Debug, PartialEq)]
pub struct Learning {
    pub until: u64,
    pub bins: Box<Bins>,
    pub base: Option<Arc<Reference>>,
    /// The phase is over (with or without a learned reference).
    pub done: bool,
    /// Set when the phase ended: what came of it (for the log, taken once).
    pub result: Option<Result<String, String>>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Detector {
    pub cfg: Config,
    pub fs: f64,
    n_win: usize,
    kmax: usize,
    every: u64,
    /// Samples until the next window evaluation (1 ..= every).
    until_eval: u64,
    /// Both channels' band-pass.
    bp: StereoBandPass,
    /// Speed from which the products alias in the decimated sums: 2·V/λ_min ≥ f_s/D
    /// (infinite when D = 1).
    alias_speed: f64,
    /// A band-pass was designed at a speed ≥ `alias_speed` (sticky; the FMU warns once).
    pub aliasing: bool,
    /// Speed of the current band-pass design (0: none yet).
    v_design: f64,
    sums: CrossSums,
    /// Consecutive usable samples (finite, V ≥ v_min).
    good: u64,
    /// Samples seen.
    n: u64,
    /// Speed summed over the current window (for the lag and the reference).
    alarm: Alarm,
    pub out: Output,
    reference: Option<Arc<Reference>>,
    learning: Option<Learning>,
    /// The reference point and its signature surface at the speed `cached_v` (the
    /// bits of it; NaN: none yet): rebuilt only when the speed changes.
    cached: Option<RefPoint>,
    cached_v: u64,
    surface: Surface,
    /// Speed at the newest sample.
    v_now: f64,
    /// The last band-pass design failed (speed too high for the sample rate).
    pub design_error: Option<String>,
}

impl Detector {
    /// A detector for sample rate `fs` (Hz) scoring against `reference` (none: no
    /// verdict, the CCC only). With `cfg.learn_time` > 0 it first learns the healthy
    /// baseline; `reference` then only lends its failure signatures.
    pub fn new(cfg: Config, fs: f64, reference: Option<Arc<Reference>>) -> Result<Self, String> {
        let problems = cfg.validate();
        if !problems.is_empty() {
            return Err(problems.join("; "));
        }
        if !(fs.is_finite() && fs > 0.0) {
            return Err(format!("sample rate {fs} Hz must be positive"));
        }
        let n_win = (cfg.window * fs).round() as usize;
        let kmax = (cfg.max_lag_time() * fs).ceil() as usize + 2;
        if n_win < 2 || n_win <= kmax {
            return Err(format!(
                "window = {} s is {n_win} samples at {fs} Hz: too short for the lags up to {kmax} samples",
                cfg.window
            ));
        }
        if n_win > 50_000_000 {
            return Err(format!("window = {} s at {fs} Hz is {n_win} samples: too long", cfg.window));
        }
        let every = ((cfg.update_interval * fs).round() as u64).max(1);
        let dec = cfg.decimation(fs);
        if (n_win + dec / 2) / dec < 2 {
            return Err(format!(
                "sum_rate = {} Hz takes the products every {dec} samples at {fs} Hz: fewer than 2 per window of {n_win} samples (raise sum_rate or window)",
                cfg.sum_rate
            ));
        }
        let alias_speed = if dec > 1 { fs / dec as f64 * cfg.lambda_min / 2.0 } else { f64::INFINITY };
        // A placeholder design; the real one follows the speed.
        let d = Design::butterworth(cfg.filter_order, 0.1 * fs / 4.0, 0.2 * fs / 4.0, fs)?;
        Ok(Detector {
            cfg,
            fs,
            n_win,
            kmax,
            every,
            until_eval: every,
            bp: StereoBandPass::new(&d),
            alias_speed,
            aliasing: false,
            v_design: 0.0,
            sums: CrossSums::with_hop(n_win, kmax, dec, every as usize),
            good: 0,
            n: 0,
            alarm: Alarm::default(),
            out: Output::default(),
            learning: (cfg.learn_time > 0.0).then(|| Learning {
                until: (cfg.learn_time * fs).round() as u64,
                bins: Box::default(),
                base: reference.clone(),
                done: false,
                result: None,
            }),
            reference: if cfg.learn_time > 0.0 { None } else { reference },
            cached: None,
            cached_v: f64::NAN.to_bits(),
            surface: Surface::default(),
            v_now: 0.0,
            design_error: None,
        })
    }

    /// Samples pushed so far.
    pub fn pushed(&self) -> u64 {
        self.n
    }

    /// Window length in samples, largest lag in samples, samples between evaluations.
    pub fn sizes(&self) -> (usize, usize, u64) {
        (self.n_win, self.kmax, self.every)
    }

    /// The decimation D of the product times and the number M of products per window
    /// sum (D = 1, M = window samples at full rate).
    pub fn decimation(&self) -> (usize, usize) {
        (self.sums.decimation(), self.sums.count())
    }

    /// Grid points per block when the window sums use the block form (see
    /// [`crate::window`]), `None` for the running form.
    pub fn block(&self) -> Option<usize> {
        self.sums.block()
    }

    /// The speed (m/s) from which the decimated sums alias: 2·V/λ_min ≥ f_s/D
    /// (infinite when D = 1).
    pub fn alias_speed(&self) -> f64 {
        self.alias_speed
    }

    /// The reference point at speed `v`, if the reference covers it.
    pub fn reference_at(&self, v: f64) -> Option<RefPoint> {
        self.reference.as_ref()?.at(v)
    }

    /// The reference in use (after learning: the learned one).
    pub fn reference(&self) -> Option<&Arc<Reference>> {
        self.reference.as_ref()
    }

    /// The learning phase, if configured.
    pub fn learning(&self) -> Option<&Learning> {
        self.learning.as_ref()
    }

    /// Takes the result of a learning phase that just ended (once).
    pub fn take_learning_result(&mut self) -> Option<Result<String, String>> {
        self.learning.as_mut()?.result.take()
    }

    /// The band-pass design for speed `v`, when the filter is on.
    pub fn design_for(&self, v: f64) -> Result<Design, String> {
        let (lo, hi) = band(v, self.cfg.lambda_min, self.cfg.lambda_max);
        let d = Design::butterworth(self.cfg.filter_order, lo, hi, self.fs)?;
        Ok(if self.cfg.wheel_diameter > 0.0 {
            d.with_notch(v / (std::f64::consts::PI * self.cfg.wheel_diameter), NOTCH_Q)
        } else {
            d
        })
    }

    /// Sections of the channel filters (band-pass and notch), for state sizes.
    fn sections(&self) -> usize {
        self.cfg.filter_order + (self.cfg.filter && self.cfg.wheel_diameter > 0.0) as usize
    }

    /// Adds one sample (a1, a2 in m/s², V in m/s). Returns `true` when a window was
    /// evaluated (valid or not); the results are in [`Detector::out`].
    #[inline]
    pub fn push(&mut self, a1: f64, a2: f64, v: f64) -> bool {
        // x − x is +0 for every finite x and NaN otherwise (one test for all three).
        #[allow(clippy::eq_op)]
        let finite = (a1 - a1) + (a2 - a2) + (v - v) == 0.0;
        let usable = finite && v >= self.cfg.v_min;
        if usable {
            self.v_now = v;
        }
        let (mut x1, mut x2) = if finite { (a1, a2) } else { (0.0, 0.0) };
        if self.cfg.filter {
            if usable && (self.v_design == 0.0 || (v - self.v_design).abs() > REDESIGN * self.v_design) {
                self.redesign(v);
            }
            if !finite {
                self.bp.reset();
            } else {
                [x1, x2] = self.bp.filter([x1, x2]);
            }
        }
        let usable = usable && self.design_error.is_none();
        self.sums.push(x1, x2);
        self.good = if usable { self.good + 1 } else { 0 };
        self.n += 1;
        self.until_eval -= 1;
        if self.until_eval != 0 {
            return false;
        }
        self.until_eval = self.every;
        self.evaluate();
        true
    }

    /// A new band-pass design for speed `v` (rare: out of the per-sample path).
    #[cold]
    #[inline(never)]
    fn redesign(&mut self, v: f64) {
        match self.design_for(v) {
            Ok(d) => {
                self.bp.set_design(&d);
                self.v_design = v;
                self.design_error = None;
                if v >= self.alias_speed {
                    self.aliasing = true;
                }
            }
            Err(e) => {
                self.design_error = Some(e);
            }
        }
    }

    /// Once per hop: out of the per-sample path.
    #[inline(never)]
    fn evaluate(&mut self) {
        self.out.window_end = (self.n - 1) as f64 / self.fs;
        let need = self.sums.needed();
        let v = self.v_now;
        let e = if self.good >= need && v >= self.cfg.v_min {
            let lag = self.cfg.wheelbase / v * self.fs;
            let (lo, hi) = lags_used(lag, self.kmax);
            self.sums.prepare(lo, hi);
            evaluate(&self.sums, lag, self.fs)
        } else {
            None
        };
        let Some(e) = e else {
            self.out.valid = false;
            return;
        };
        let x = features(&e);
        if let Some(l) = self.learning.as_mut().filter(|l| !l.done) {
            l.bins.add(v, &x);
            self.out.eval = e;
            self.out.features = x;
            self.out.verdict = Verdict::default();
            self.out.valid = true;
            self.out.learning = true;
            self.out.outside = false;
            self.out.windows += 1;
            if self.n >= l.until {
                self.finish_learning();
            }
            return;
        }
        // After a learning phase, only the learned speeds have a verdict.
        let learned = self.learning.is_some();
        if v.to_bits() != self.cached_v {
            self.cached = self.reference_at(v);
            if let Some(r) = &self.cached {
                self.surface.build(r);
            }
            self.cached_v = v.to_bits();
        }
        let z = match (&self.reference, &self.cached) {
            (_, Some(r)) => scores_with(r, &self.surface, &x),
            (None, None) if !learned => [0.0; 3],
            _ => {
                // Outside the reference's speeds: no verdict.
                self.out.valid = false;
                self.out.outside = true;
                self.out.learning = false;
                return;
            }
        };
        let verdict = self.alarm.update(z, e.ccc, self.cfg.threshold, self.cfg.alarm_windows, self.cfg.bare_limit);
        self.out.eval = e;
        self.out.features = x;
        self.out.verdict = verdict;
        self.out.valid = true;
        self.out.learning = false;
        self.out.outside = false;
        self.out.windows += 1;
    }

    /// The end of the learning phase: the learned reference replaces none (rare, out
    /// of the per-sample path; it allocates the rows once).
    #[cold]
    #[inline(never)]
    fn finish_learning(&mut self) {
        let Some(l) = self.learning.as_mut() else { return };
        let hop = self.every as f64 / self.fs;
        let (rows, short) = l.bins.rows(hop, self.cfg.window);
        let skipped = if short.is_empty() {
            String::new()
        } else {
            let s: Vec<String> =
                short.iter().map(|s| format!("{:.0} km/h ({:.0} of {:.0} s)", s.kmh, s.have_s, s.need_s)).collect();
            format!("; too little data at {}", s.join(", "))
        };
        let note = format!("learned online over {:.1} s", self.cfg.learn_time);
        match reference_from_rows(rows, &self.cfg, self.fs, Source::Learned, l.base.as_deref(), &note) {
            Ok((r, how)) => {
                let speeds: Vec<String> =
                    r.file.speed.iter().map(|r| format!("{:.0} ± {:.0}", r.kmh, r.half_width_kmh)).collect();
                l.result =
                    Some(Ok(format!("learned the healthy baseline at {} km/h; {how}{skipped}", speeds.join(", "))));
                self.reference = Some(Arc::new(r));
                self.cached_v = f64::NAN.to_bits();
            }
            Err(e) => {
                l.result = Some(Err(format!("learning gave no reference: {e}{skipped}; no verdict (valid = false)")));
                self.reference = None;
            }
        }
        l.done = true;
    }

    /// The dynamic state, for FMU-state serialisation: everything [`Detector::new`] does
    /// not rebuild from the configuration, sample rate and reference.
    pub fn save(&self) -> SavedState {
        let mut sums = Vec::with_capacity(self.sums.saved_len());
        self.sums.save(&mut sums);
        let ns = self.sections();
        let section = |ch: usize, i: usize| if i < self.bp.len() { self.bp.state(ch, i) } else { [0.0, 0.0] };
        SavedState {
            sums,
            sums_pushed: self.sums.counters()[0],
            bandpass: [0, 1].map(|ch| (0..ns).map(|i| section(ch, i)).collect()),
            v_design: self.v_design,
            v_now: self.v_now,
            good: self.good,
            n: self.n,
            out: self.out,
            alarm: self.alarm,
            design_failed: self.design_error.is_some(),
            aliasing: self.aliasing,
            learning: self.learning.as_ref().map(|l| LearningState { done: l.done, bins: l.bins.clone() }),
        }
    }

    /// Restores what [`Detector::save`] returned into a detector built with the same
    /// configuration, sample rate and reference. A state of another shape (window,
    /// band-pass order, learning or not) or with a non-finite number is refused.
    pub fn load(&mut self, st: &SavedState) -> Result<(), String> {
        let (ns, nsec) = (self.sums.saved_len(), self.sections());
        if st.sums.len() != ns {
            return Err(format!("detector state: window sums of {} numbers, expected {ns}", st.sums.len()));
        }
        if let Some(b) = st.bandpass.iter().find(|b| b.len() != nsec) {
            return Err(format!("detector state: band-pass of {} sections, expected {nsec}", b.len()));
        }
        if st.learning.is_some() != self.learning.is_some() {
            return Err(format!(
                "detector state: {} a learning phase, the detector {}",
                if st.learning.is_some() { "with" } else { "without" },
                if self.learning.is_some() { "learns (learn_time > 0)" } else { "does not learn" }
            ));
        }
        if let Some(what) = st.non_finite() {
            return Err(format!("detector state: {what} is not finite"));
        }
        if !(0..=3).contains(&st.out.verdict.suspect_axle) {
            return Err("detector state: suspect_axle out of range".into());
        }
        if st.n != st.sums_pushed {
            return Err("detector state: sample counters disagree".into());
        }
        let design = if self.cfg.filter && st.v_design > 0.0 { Some(self.design_for(st.v_design)?) } else { None };
        self.sums.restore(&st.sums, [st.sums_pushed])?;
        self.v_design = st.v_design;
        self.v_now = st.v_now;
        if let Some(d) = design {
            self.bp.set_design(&d);
        }
        for (ch, sections) in st.bandpass.iter().enumerate() {
            self.bp.set_states(ch, sections);
        }
        self.out = st.out;
        self.alarm = st.alarm;
        self.good = st.good;
        self.n = st.n;
        self.until_eval = self.every - self.n % self.every;
        self.design_error =
            if st.design_failed { Some("band-pass design failed before the state was saved".into()) } else { None };
        self.aliasing = st.aliasing;
        if let (Some(saved), Some(l)) = (&st.learning, self.learning.as_mut()) {
            l.bins = saved.bins.clone();
            l.done = false;
            l.result = None;
            self.reference = None;
            if saved.done {
                // The learned reference follows from the bins (and the base reference).
                self.finish_learning();
                if let Some(l) = self.learning.as_mut() {
                    l.result = None;
                }
            }
        }
        Ok(())
    }

    /// A [`SavedState`] from the positional arrays of the first serialised layout (layout
    /// 0 of the FMU: `f` every number, `u` every counter and flag, in a fixed order)
    /// for a detector of this configuration; [`Detector::load`] then checks it.
    pub fn state_from_arrays(&self, f: &[f64], u: &[u64]) -> Result<SavedState, String> {
        use crate::learn::N_BINS;
        let ns = self.sums.saved_len();
        let nsec = self.sections();
        let learn = self.learning.is_some();
        let per_bin = 1 + N_FEATURES * (1 + N_FEATURES);
        let expect_f = ns + 2 * nsec * 2 + 2 + 10 + N_FEATURES + 3 + 1 + 3 + if learn { N_BINS * per_bin } else { 0 };
        let nu = 14 + if learn { 1 + N_BINS } else { 0 };
        if f.len() != expect_f || u.len() != nu {
            return Err(format!("detector state: {} + {} numbers, expected {expect_f} + {nu}", f.len(), u.len()));
        }
        let mut i = 0;
        let mut take = |k: usize| {
            let r = &f[i..i + k];
            i += k;
            r
        };
        let sums = take(ns).to_vec();
        let bandpass = [(); 2].map(|_| take(2 * nsec).chunks_exact(2).map(|p| [p[0], p[1]]).collect());
        let (v_design, v_now) = (take(1)[0], take(1)[0]);
        let eval = Evaluation::from_array(take(10).try_into().map_err(|_| "evaluation")?);
        let features = take(N_FEATURES).try_into().map_err(|_| "features")?;
        let scores = take(3).try_into().map_err(|_| "scores")?;
        let window_end = take(1)[0];
        let alarm_sums = take(3).try_into().map_err(|_| "alarm sums")?;
        let learning = if learn {
            let mut bins = Box::<Bins>::default();
            for (b, m) in bins.bins.iter_mut().enumerate() {
                m.n = u[15 + b];
                let x = take(per_bin);
                bins.speed_sum[b] = x[0];
                let x = &x[1..];
                m.mean.copy_from_slice(&x[..N_FEATURES]);
                for (r, row) in m.m2.iter_mut().enumerate() {
                    row.copy_from_slice(&x[N_FEATURES * (1 + r)..N_FEATURES * (2 + r)]);
                }
            }
            Some(LearningState { done: u[14] != 0, bins })
        } else {
            None
        };
        Ok(SavedState {
            sums,
            sums_pushed: u[0],
            bandpass,
            v_design,
            v_now,
            good: u[1],
            n: u[2],
            out: Output {
                eval,
                features,
                verdict: Verdict { scores, fault: u[5] != 0, suspect_axle: u[6] as i32, fault_bare: u[7] != 0 },
                valid: u[4] != 0,
                windows: u[3],
                window_end,
                learning: u[12] != 0,
                outside: u[13] != 0,
            },
            alarm: Alarm { run: u[8] as u32, sums: alarm_sums, bare_run: u[9] as u32 },
            design_failed: u[10] != 0,
            aliasing: u[11] != 0,
            learning,
        })
    }
}

/// The dynamic state of a [`Detector`], field by field ([`Detector::save`],
/// [`Detector::load`]): what the window sums, the band-pass, the last evaluation, the
/// alarm and the learning phase hold between two samples.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SavedState {
    /// The window sums' buffers, in [`CrossSums`]' own order, and the samples pushed
    /// into them.
    pub sums: Vec<f64>,
    pub sums_pushed: u64,
    /// The band-pass sections' states (two per section), channel a1 then a2.
    pub bandpass: [Vec<[f64; 2]>; 2],
    /// The speed the band-pass was designed for, and the latest speed, m/s.
    pub v_design: f64,
    pub v_now: f64,
    /// Samples of the current run at a usable speed, and samples pushed.
    pub good: u64,
    pub n: u64,
    /// The outputs of the latest evaluation (CCC, features, verdict, flags).
    pub out: Output,
    /// The alarm's consecutive-window runs and summed scores.
    pub alarm: Alarm,
    /// The band-pass design had failed (the message is not kept).
    pub design_failed: bool,
    /// The speed had reached the aliasing limit of the window sums.
    pub aliasing: bool,
    /// The learning phase (learn_time > 0): whether it ended, and its speed bins.
    pub learning: Option<LearningState>,
}

/// The learning phase in a [`SavedState`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LearningState {
    pub done: bool,
    pub bins: Box<Bins>,
}

impl SavedState {
    /// The first non-finite number, by name (`None`: all finite).
    pub fn non_finite(&self) -> Option<&'static str> {
        fn all<'a>(xs: impl IntoIterator<Item = &'a f64>) -> bool {
            xs.into_iter().all(|x| x.is_finite())
        }
        let o = &self.out;
        let eval = o.eval.to_array();
        let bins_ok = |l: &LearningState| {
            all(&l.bins.speed_sum) && l.bins.bins.iter().all(|m| all(m.mean.iter().chain(m.m2.iter().flatten())))
        };
        let checks = [
            ("a window sum", all(&self.sums)),
            ("a band-pass state", all(self.bandpass.iter().flatten().flatten())),
            ("the band-pass speed", all(&[self.v_design, self.v_now])),
            ("the evaluation", all(&eval)),
            ("a feature or score", all(o.features.iter().chain(&o.verdict.scores))),
            ("the window end", o.window_end.is_finite()),
            ("an alarm sum", all(&self.alarm.sums)),
            ("a learning bin", self.learning.as_ref().is_none_or(bins_ok)),
        ];
        checks.into_iter().find(|(_, ok)| !ok).map(|(what, _)| what)
    }
}
