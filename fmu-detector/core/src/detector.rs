//! The online detector: band-pass → sliding sums → window evaluation → verdict, one
//! sample at a time. Used by the FMU (one sample per communication step), by
//! `bogie detect` (CSV recordings) and by `bogie study`.

use crate::bandpass::{Design, StereoBandPass};
use crate::ccc::{curve_at, evaluate, lags_used, Evaluation, CURVE_POINTS};
use crate::ccc::{shape_at, Memo, MemoBuffer};
use crate::distance_sums::DistanceSums;
use crate::health::{Health, Kind, RatioRange, GAIN_BLOCKS, GAIN_CHANGE};
use crate::learn::{reference_from_rows, Bins};
use crate::reference::{RefPoint, Reference, Source};
use crate::resample::Resampler;
use crate::severity::{Estimate, Memory, Severity};
use crate::speed_scale::{refine, Scales, SpeedScale, ACCEPT_D2, MAX_SCALES};
use crate::variables::Params;
use crate::verdict::{
    features, healthy_d2, healthy_gain, scores_of, scores_with, sub, whiten, Alarm, Candidate, Features, Fit, Surface,
    Tolerance, Verdict,
};
use crate::wheel_line::WheelLine;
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
    /// Highest usable speed, m/s (the distance buffers are sized for it).
    pub v_max: f64,
    /// Largest relative speed change (max − min)/mean within a valid window.
    pub max_speed_change: f64,
    /// Relative speed error the verdict tolerates (see [`crate::verdict`]).
    pub speed_tolerance: f64,
    /// Relative gain mismatch between the channels the verdict tolerates.
    pub gain_tolerance: f64,
    /// The fault alarm on the severity: the larger estimated degree at or above it in
    /// `alarm_windows` consecutive windows (0: off, the scores' alarm).
    pub alarm_degree: f64,
    /// The severity estimate's memory, s ([`crate::severity`]).
    pub degree_memory: f64,
    /// The time constant of the severity's trend, s.
    pub trend_time: f64,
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
            v_max: p.v_max,
            max_speed_change: p.max_speed_change,
            speed_tolerance: p.speed_tolerance,
            gain_tolerance: p.gain_tolerance,
            alarm_degree: p.alarm_degree,
            degree_memory: p.degree_memory,
            trend_time: p.trend_time,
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

/// Quality of the wheel-line notch (−3 dB width f/Q): wide enough to take the wheel's
/// line out when the speed input (or the wheel diameter) is 5 % off (−14 dB there).
pub const NOTCH_Q: f64 = 2.0;

/// Order of the fixed anti-alias low-pass the channels pass in time before they are
/// resampled on distance, and its edge relative to the top of the track band at the
/// highest usable speed (v_max/λ_min).
pub const ANTI_ALIAS_ORDER: usize = 4;
pub const ANTI_ALIAS_EDGE: f64 = 2.0;

/// Default `sum_rate`, Hz: above 2·V/λ_min = 100 Hz at the largest speed the interface
/// accepts (V ≤ 150 m/s) with λ_min = 3 m, a power of two so that D = 16 divides the
/// default window and hop at 2048 Hz.
pub const DEFAULT_SUM_RATE: f64 = crate::variables::start::SUM_RATE;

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
        if !(pos(self.v_max) && (!pos(self.v_min) || self.v_max > self.v_min)) {
            p.push(format!("v_max = {} m/s must be positive and above v_min = {} m/s", self.v_max, self.v_min));
        }
        if !(self.max_speed_change.is_finite() && self.max_speed_change > 0.0) {
            p.push(format!("max_speed_change = {} must be positive", self.max_speed_change));
        }
        if !(self.speed_tolerance.is_finite() && (0.0..=0.2).contains(&self.speed_tolerance)) {
            p.push(format!("speed_tolerance = {} must lie in 0 ..= 0.2", self.speed_tolerance));
        }
        if !(self.gain_tolerance.is_finite() && (0.0..=0.5).contains(&self.gain_tolerance)) {
            p.push(format!("gain_tolerance = {} must lie in 0 ..= 0.5", self.gain_tolerance));
        }
        if self.alarm_windows == 0 {
            p.push("alarm_windows must be at least 1".into());
        }
        if !(self.alarm_degree.is_finite() && (0.0..=1.0).contains(&self.alarm_degree)) {
            p.push(format!("alarm_degree = {} must lie in 0 ..= 1 (0: the alarm on the scores)", self.alarm_degree));
        }
        if !pos(self.degree_memory) {
            p.push(format!("degree_memory = {} s must be positive", self.degree_memory));
        }
        if !pos(self.trend_time) {
            p.push(format!("trend_time = {} s must be positive", self.trend_time));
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
    /// The window's speed, m/s: its blocks' mean speeds weighted by their signal
    /// energy (what its features are made of).
    pub v_window: f64,
    /// The relative speed change (max − min)/v_window over the latest window.
    pub speed_change: f64,
    /// The latest window was not valid because the speed changed too much in it.
    pub changing: bool,
    /// Faulty accelerometers: 0 none, 1 a1, 2 a2, 3 both (no damper verdict).
    pub sensor_fault: i32,
    /// How much damping is left on each axle, and its trend ([`crate::severity`]).
    pub severity: Estimate,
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

/// Samples on the distance grid per wheelbase (at least; more for short λ_min).
pub const GRID_PER_WHEELBASE: f64 = 100.0;
/// Distance grid points per λ_min (at least).
pub const GRID_PER_LAMBDA_MIN: f64 = 64.0;
/// Products per λ_min of distance (with `sum_rate` > 0): far above the 2 per λ_min the
/// products' band needs for alias-free sums.
pub const PRODUCTS_PER_LAMBDA_MIN: f64 = 8.0;

/// Samples per λ_min the wheel-line search takes of the band-passed channels: the line
/// lies near λ_min (π·0.84 m against 2–3 m), and what the band-pass leaves above 2/λ_min
/// folds onto it 30 dB down.
pub const LINE_SAMPLES_PER_LAMBDA_MIN: f64 = 4.0;

/// Where the window sums live: on the distance grid (filter on: the band-passed
/// channels resampled on travelled distance), or on the time samples (filter off: the
/// paper's computation on the raw signals, whose content reaches far above the track
/// band and cannot be resampled on distance).
#[derive(Clone, Debug, PartialEq)]
enum Window {
    Distance { sums: DistanceSums, rs: Resampler },
    Time(CrossSums),
}

/// Speed of one hop block: Σ V, the count, min and max (m/s) of its time samples.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BlockSpeed {
    pub sum: f64,
    pub n: u64,
    pub min: f64,
    pub max: f64,
}

impl BlockSpeed {
    fn add(&mut self, v: f64) {
        if self.n == 0 {
            (self.min, self.max) = (v, v);
        }
        self.sum += v;
        self.n += 1;
        self.min = self.min.min(v);
        self.max = self.max.max(v);
    }
    fn mean(&self) -> f64 {
        if self.n > 0 {
            self.sum / self.n as f64
        } else {
            0.0
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Detector {
    pub cfg: Config,
    /// The correlation curve of the latest evaluated window at the relative lags
    /// [`crate::ccc::curve_lag`] (NaN before the first).
    pub curve: [f64; CURVE_POINTS],
    pub fs: f64,
    n_win: usize,
    /// Largest lag (samples of the window sums: distance or time).
    kmax: usize,
    /// The C_k of the window being evaluated (scratch, sized kmax + 1 once).
    memo: MemoBuffer,
    every: u64,
    /// Samples until the next window evaluation (1 ..= every).
    until_eval: u64,
    /// Both channels' anti-alias low-pass (in time, before the resampling).
    lp: StereoBandPass,
    /// Both channels' band-pass by wavelength and the wheel-order notch (on distance).
    bp: StereoBandPass,
    /// Where the wheel's line is (the notch, the last section of `bp`, follows it); none
    /// without the notch.
    line: Option<WheelLine>,
    /// The notch's move since the last [`Detector::take_line_event`] (for the log).
    line_event: Option<i32>,
    win: Window,
    /// Distance grid spacing Δx (m), and the wheelbase in grid samples (distance window).
    dx: f64,
    lag_grid: f64,
    /// The speed of the open block and of the window's blocks (a ring, `nb` of them,
    /// oldest at `blocks_at`).
    open_speed: BlockSpeed,
    blocks: Vec<BlockSpeed>,
    blocks_at: usize,
    /// Consecutive usable samples (finite, v_min ≤ V ≤ v_max).
    good: u64,
    /// Usable samples a window needs (its span and the lags before it).
    need: u64,
    /// Samples seen.
    n: u64,
    alarm: Alarm,
    pub out: Output,
    reference: Option<Arc<Reference>>,
    learning: Option<Learning>,
    /// The reference point and its signature surface at the speed `cached_v` (the
    /// bits of it; NaN: none yet): rebuilt only when the speed changes.
    cached: Option<RefPoint>,
    cached_v: u64,
    surface: Surface,
    /// The latest window's fit.
    fit: Fit,
    /// The speed input's error and the channels' gain offset (ln of the rms2/rms1
    /// factor), learned from healthy windows.
    scale: SpeedScale,
    gain_scale: SpeedScale,
    /// The accelerometers' health, and hop blocks since a channel was last faulty.
    health: Health,
    /// The recent valid windows with both sensors good, oldest first (the gain check's
    /// baseline; at most GAIN_BLOCKS + 1).
    bases: Vec<Base>,
    /// The gain check's healthy scatter (mean square of its ln-ratio moves) and blocks.
    gain_spread: (f64, u32),
    /// Consecutive gain checks whose move the correlation's shape says is a gain.
    gain_passes: u32,
    since_fault: u64,
    /// Sensor-fault episodes that started or ended (channel bits), for the log.
    sensor_events: (u8, u8),
    /// Speed at the newest sample.
    v_now: f64,
    /// The severity estimate's windows and trend.
    severity: Severity,
}

/// The least half-width of the speed scales read around a learned speed error: the
/// estimate is biased towards 0 by up to a tenth of the error (the band by wavelength
/// moves with it), and one grid sample of the wheelbase is 1 %.
pub const MIN_BAND: f64 = 0.01;

/// The gain check's limit on the change of the CCC (at τ and at the peak) of its short
/// window against the baseline window: a gain change leaves the correlation as it was;
/// a damper failure that moves rms2/rms1 as far changes it by much more.
pub const GAIN_CCC: f64 = 0.05;

/// A failure signature whose shift of ln(rms2/rms1) lies within this many standard
/// deviations of the short window's scatter of a move, with a change of the
/// correlation's shape below [`GAIN_SHAPE_D2`], makes that move one the shape cannot
/// tell from a gain ([`Shape::hidden_failure`]).
pub const REACH_SIGMAS: f64 = 3.0;

/// The gain check names a change only beyond this many standard deviations of the
/// short window's healthy scatter (and beyond 1 + GAIN_CHANGE); without a reference
/// the scatter is learned from this many quiet blocks first.
pub const GAIN_SIGMAS: f64 = 6.0;
pub const GAIN_WARMUP: u32 = 16;

/// A recent window, the gain check's baseline.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Base {
    /// The window's speed, m/s.
    pub v: f64,
    pub ccc: f64,
    pub ccc_peak: f64,
    pub rms: [f64; 2],
    /// Its normalised correlation features ([`CORRELATION_FEATURES`]); NaN when not
    /// known (a state saved before they were kept).
    pub corr: [f64; CORRELATION_FEATURES.len()],
}

/// The gain check names a change of rms2/rms1 only while the short window's normalised
/// correlation features ([`CORRELATION_FEATURES`]) lie within this squared whitened
/// distance of the baseline window's (in the reference's healthy scatter, scaled to the
/// two windows' lengths): a gain leaves them where they were, a damper failure moves
/// them. Measured (`bogie record`, `bogie detect`): healthy short windows reach about
/// 66, those after a ×2 or ×0.5 gain step 3–26 once the step has passed them (86 while
/// they still straddle it); an axle-2 failure of 90 % at 80 km/h on the paper's vehicle
/// 541 (rms2/rms1 up by a factor of 1.6, the CCC by 0.01 down), one of 70 % at 95 km/h on
/// the tests' independent signals 387.
pub const GAIN_SHAPE_D2: f64 = 100.0;

/// The range of ln(rms2/rms1) at a reference point: healthy, and shifted by every
/// failure signature.
fn ratio_range(r: &RefPoint) -> RatioRange {
    let k = crate::verdict::RULE_AXLE_FEATURE;
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    for row in &r.grid[..r.n] {
        for s in &row[..r.n] {
            lo = lo.min(s[k]);
            hi = hi.max(s[k]);
        }
    }
    RatioRange { healthy: r.mean[k], shift_lo: lo, shift_hi: hi }
}

/// The metric of the gain check's shape test: the healthy covariance of the normalised
/// correlation features ([`CORRELATION_FEATURES`]) at a reference point, for the
/// difference of a short window (the window's covariance times `short`²) and the
/// baseline window (its own), as a Cholesky factor.
struct Shape {
    l: [Features; crate::verdict::N_FEATURES],
}

impl Shape {
    /// `None` if the covariance is not positive definite (it is for a reference's
    /// Cholesky factor): then there is no shape test.
    fn new(r: &RefPoint, short: f64) -> Option<Self> {
        let n = crate::verdict::N_FEATURES;
        // The covariance L Lᵀ on the features, padded with the identity to the
        // reference's size.
        let cov = |i: usize, j: usize| (0..n).map(|k| r.chol[i][k] * r.chol[j][k]).sum::<f64>();
        let scale = short * short + 1.0;
        let mut a = [[0.0; crate::verdict::N_FEATURES]; crate::verdict::N_FEATURES];
        for (i, row) in a.iter_mut().enumerate() {
            row[i] = 1.0;
        }
        for (i, &p) in CORRELATION_FEATURES.iter().enumerate() {
            for (j, &q) in CORRELATION_FEATURES.iter().enumerate() {
                a[i][j] = cov(p, q) * scale;
            }
        }
        crate::reference::cholesky(&a).map(|l| Shape { l })
    }

    /// Whether the window features `x` have the correlation's shape of the baseline
    /// `base` (within [`GAIN_SHAPE_D2`]); true when the baseline's is not known (a state
    /// of layout 4).
    fn unchanged(&self, x: &Features, base: &Base) -> bool {
        base.corr.iter().any(|c| !c.is_finite())
            || self.d2(&std::array::from_fn(|i| x[CORRELATION_FEATURES[i]] - base.corr[i])) < GAIN_SHAPE_D2
    }

    /// The squared whitened length of a difference `d` of the correlation features.
    fn d2(&self, d: &[f64; CORRELATION_FEATURES.len()]) -> f64 {
        let mut x = [0.0; crate::verdict::N_FEATURES];
        x[..d.len()].copy_from_slice(d);
        crate::verdict::whiten(&self.l, &x).iter().map(|y| y * y).sum()
    }

    /// Whether a failure signature of the reference point `r` moves ln(rms2/rms1) by
    /// `moved` (within `reach`) with a change of the correlation's shape that the test
    /// would not see (below [`GAIN_SHAPE_D2`]): there, the shape cannot tell a gain from
    /// a failure.
    fn hidden_failure(&self, r: &RefPoint, moved: f64, reach: f64) -> bool {
        let k = crate::verdict::RULE_AXLE_FEATURE;
        r.grid[..r.n]
            .iter()
            .flat_map(|row| &row[..r.n])
            .any(|s| (s[k] - moved).abs() <= reach && self.d2(&CORRELATION_FEATURES.map(|i| s[i])) < GAIN_SHAPE_D2)
    }
}

/// The features that are the window's normalised correlation (C at τ, the asymmetry,
/// C(0), C(τ/2), C(3τ/2)): [`crate::verdict::features`].
pub const CORRELATION_FEATURES: [usize; 5] = [0, 1, 4, 5, 6];

/// How much smaller a window's normalised correlation is than its blocks' own (each
/// weighted by √(q₁q₂), as the window's sums weigh them) where the a2/a1 energy ratio R
/// differs from block to block: κ = Σq₁√R / √(Σq₁·Σq₁R) ≤ 1 (Cauchy–Schwarz; 1 where R
/// is one number), over the blocks' a1 energies q₁ and ratios R. A speed change across
/// the window moves a healthy bogie's R: 0.8 to 1.35 on the light high-speed vehicle
/// between 80 and 140 km/h.
#[derive(Clone, Copy, Debug, Default)]
pub struct Shrink {
    /// Σq₁, Σq₁R, Σq₁√R.
    sums: [f64; 3],
}

impl Shrink {
    /// A block of a1 energy `q1` and a2/a1 energy ratio `r`.
    pub fn add(&mut self, q1: f64, r: f64) {
        self.sums[0] += q1;
        self.sums[1] += q1 * r;
        self.sums[2] += q1 * r.sqrt();
    }

    /// κ (1 without blocks).
    pub fn kappa(&self) -> f64 {
        let [s1, sr, sw] = self.sums;
        if s1 > 0.0 && sr > 0.0 {
            (sw / (s1 * sr).sqrt()).min(1.0)
        } else {
            1.0
        }
    }
}

/// The window speed at which the reference is read: quantised to 0.05 m/s (0.18 km/h,
/// 2 % of a 10 km/h row step), so that a steady speed reads one reference point.
fn quantised(v: f64) -> f64 {
    (v * 20.0).round() / 20.0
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
        let every = ((cfg.update_interval * fs).round() as u64).max(1);
        if n_win > 50_000_000 {
            return Err(format!("window = {} s at {fs} Hz is {n_win} samples: too long", cfg.window));
        }
        // The widest lag scale a window is read at (twice the speed tolerance, for the
        // speed-error estimate), with a margin.
        let scale = 1.0 + 2.0 * cfg.speed_tolerance + 0.01;
        let (win, kmax, dx, lag_grid, need) = if cfg.filter {
            let per = GRID_PER_WHEELBASE.max((GRID_PER_LAMBDA_MIN * cfg.wheelbase / cfg.lambda_min).ceil());
            let dx = cfg.wheelbase / per;
            let d = if cfg.sum_rate > 0.0 {
                ((cfg.lambda_min / PRODUCTS_PER_LAMBDA_MIN / dx).floor() as usize).max(1)
            } else {
                1
            };
            let kmax = (1.5 * per * scale).ceil() as usize + 2;
            let nb = ((n_win as u64 + every / 2) / every).max(1) as usize;
            if !(2..=4096).contains(&nb) {
                return Err(format!(
                    "window = {} s is {nb} update intervals of {} s: between 2 and 4096 are possible",
                    cfg.window, cfg.update_interval
                ));
            }
            let hop = every as f64 / fs;
            let bmax = (hop * cfg.v_max / (d as f64 * dx)).ceil() as usize + 2;
            if nb * bmax * d > 20_000_000 {
                return Err(format!(
                    "window = {} s at v_max = {} m/s is {:.0} m of track: too long for the distance buffers",
                    cfg.window,
                    cfg.v_max,
                    cfg.window * cfg.v_max
                ));
            }
            // The lags reach kmax·Δx of track before the window: at v_min that long.
            let lag_time = kmax as f64 * dx / cfg.v_min;
            let need = (nb as u64) * every + (lag_time * fs).ceil() as u64 + every;
            (
                Window::Distance { sums: DistanceSums::new(d, kmax, nb, bmax), rs: Resampler::new(dx) },
                kmax,
                dx,
                per,
                need,
            )
        } else {
            let kmax = (cfg.max_lag_time() * scale * fs).ceil() as usize + 2;
            if n_win < 2 || n_win <= kmax {
                return Err(format!(
                    "window = {} s is {n_win} samples at {fs} Hz: too short for the lags up to {kmax} samples",
                    cfg.window
                ));
            }
            let sums = CrossSums::new(n_win, kmax);
            let need = sums.needed();
            (Window::Time(sums), kmax, 0.0, 0.0, need)
        };
        let nb = ((n_win as u64 + every / 2) / every).max(1) as usize;
        let (lp, bp, line) = if cfg.filter {
            let f_aa = ANTI_ALIAS_EDGE * cfg.v_max / cfg.lambda_min;
            if f_aa >= 0.4 * fs {
                return Err(format!(
                    "the anti-alias low-pass at {f_aa:.1} Hz (2·v_max/lambda_min) is not below 0.4 of the sample rate {fs} Hz: lower v_max or raise the sample rate"
                ));
            }
            if cfg.v_min / (2.0 * dx) < 3.0 * f_aa {
                return Err(format!(
                    "v_min = {} m/s is too low for v_max = {} m/s: the distance grid of {dx:.4} m sampled at v_min ({:.0} per s) must be 6 times faster than the anti-alias edge {f_aa:.1} Hz",
                    cfg.v_min,
                    cfg.v_max,
                    cfg.v_min / dx
                ));
            }
            let lp = Design::butterworth_lowpass(ANTI_ALIAS_ORDER, f_aa, fs)?;
            let band = Design::butterworth(cfg.filter_order, 1.0 / cfg.lambda_max, 1.0 / cfg.lambda_min, 1.0 / dx)?;
            let mut bp = band.clone();
            let mut line = None;
            if cfg.wheel_diameter > 0.0 {
                bp = bp.with_notch(1.0 / (std::f64::consts::PI * cfg.wheel_diameter), NOTCH_Q);
                if bp.sections.len() > band.sections.len() {
                    // The line search reads the band-passed channels
                    // LINE_SAMPLES_PER_LAMBDA_MIN times per λ_min.
                    let every = ((cfg.lambda_min / LINE_SAMPLES_PER_LAMBDA_MIN / dx).floor() as u64).max(1);
                    // The line moves with the speed input's error: the notch follows
                    // it within the speed tolerance (and half a notch step).
                    let reach = cfg.speed_tolerance + crate::wheel_line::NOTCH_STEP / 2.0;
                    line = Some(WheelLine::new(cfg.wheel_diameter, dx, every, reach));
                }
            }
            (StereoBandPass::new(&lp), StereoBandPass::new(&bp), line)
        } else {
            let none = Design { order: 0, f_lo: 0.0, f_hi: 0.0, fs, sections: vec![] };
            (StereoBandPass::new(&none), StereoBandPass::new(&none), None)
        };
        Ok(Detector {
            cfg,
            curve: [f64::NAN; CURVE_POINTS],
            fs,
            n_win,
            kmax,
            memo: MemoBuffer::default(),
            every,
            until_eval: every,
            lp,
            bp,
            line,
            line_event: None,
            win,
            dx,
            lag_grid,
            open_speed: BlockSpeed::default(),
            blocks: vec![BlockSpeed::default(); nb],
            blocks_at: 0,
            good: 0,
            need,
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
            fit: Fit::default(),
            scale: SpeedScale::default(),
            gain_scale: SpeedScale::default(),
            health: Health::new(fs),
            bases: Vec::with_capacity(GAIN_BLOCKS + 1),
            gain_spread: (0.0, 0),
            gain_passes: 0,
            since_fault: u64::MAX / 2,
            sensor_events: (0, 0),
            v_now: 0.0,
            severity: Severity::default(),
        })
    }

    /// Samples pushed so far.
    pub fn pushed(&self) -> u64 {
        self.n
    }

    /// Consecutive usable samples a window needs: its span, the lags before it and
    /// (on distance) the hop it closes with.
    pub fn needed(&self) -> u64 {
        self.need
    }

    /// Window length in samples, largest lag (samples of the sums: distance grid or
    /// time), samples between evaluations.
    pub fn sizes(&self) -> (usize, usize, u64) {
        (self.n_win, self.kmax, self.every)
    }

    /// The distance grid: spacing Δx (m), products every D grid samples, blocks per
    /// window, most grid points per block; `None` for the time-sample sums (filter off).
    pub fn distance_grid(&self) -> Option<(f64, usize, usize, usize)> {
        match &self.win {
            Window::Distance { sums, .. } => {
                let (d, nb, bmax) = sums.geometry();
                Some((self.dx, d, nb, bmax))
            }
            Window::Time(_) => None,
        }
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

    /// The channel filters: the anti-alias low-pass (time) and the band-pass with
    /// the wheel-order notch (distance); empty with the filter off.
    pub fn filters(&self) -> (&StereoBandPass, &StereoBandPass) {
        (&self.lp, &self.bp)
    }

    /// Adds one sample (a1, a2 in m/s², V in m/s). Returns `true` when a window was
    /// evaluated (valid or not); the results are in [`Detector::out`].
    #[inline]
    pub fn push(&mut self, a1: f64, a2: f64, v: f64) -> bool {
        self.health.push(a1, a2);
        self.push_sample(a1, a2, v)
    }

    /// [`Detector::push`] for a sample of the inputs the previous one took (a master's
    /// step longer than the grid period holds them): the same, but for the sensors'
    /// health a held value is no new reading.
    #[inline]
    pub fn push_held(&mut self, a1: f64, a2: f64, v: f64) -> bool {
        self.health.hold();
        self.push_sample(a1, a2, v)
    }

    #[inline]
    fn push_sample(&mut self, a1: f64, a2: f64, v: f64) -> bool {
        // x − x is +0 for every finite x and NaN otherwise (one test for all three).
        #[allow(clippy::eq_op)]
        let finite = (a1 - a1) + (a2 - a2) + (v - v) == 0.0;
        let usable = finite && v >= self.cfg.v_min && v <= self.cfg.v_max;
        if usable {
            self.v_now = v;
        }
        let (x1, x2) = if finite { (a1, a2) } else { (0.0, 0.0) };
        match &mut self.win {
            Window::Distance { sums, rs } => {
                if finite {
                    let y = self.lp.filter([x1, x2]);
                    let bp = &mut self.bp;
                    // Without the line search (no notch) the cascade runs as it is; with
                    // it, the search takes a sample of the channels before the notch every
                    // so often, and the filter is the same either way.
                    match &mut self.line {
                        Some(line) => rs.push(y, v, self.fs, |y1, y2| {
                            let [z1, z2] = if line.tick() {
                                let ([p1, p2], z) = bp.filter_tap([y1, y2]);
                                line.take(p1, p2);
                                z
                            } else {
                                bp.filter([y1, y2])
                            };
                            sums.push(z1, z2)
                        }),
                        None => rs.push(y, v, self.fs, |y1, y2| {
                            let [z1, z2] = bp.filter([y1, y2]);
                            sums.push(z1, z2)
                        }),
                    }
                } else {
                    self.lp.reset();
                    self.bp.reset();
                }
            }
            Window::Time(sums) => sums.push(x1, x2),
        }
        if finite {
            self.open_speed.add(v);
        }
        self.good = if usable { self.good + 1 } else { 0 };
        self.n += 1;
        self.until_eval -= 1;
        if self.until_eval != 0 {
            return false;
        }
        self.until_eval = self.every;
        self.close_block();
        self.evaluate();
        true
    }

    /// The end of a hop: its block joins the window; the sensors' health of the block.
    fn close_block(&mut self) {
        let mut energy = None;
        if let Window::Distance { sums, .. } = &mut self.win {
            sums.close_block();
            energy = sums.block_energies().last().map(|(_, q1, q2)| [q1, q2]);
        }
        let range = self.cached.as_ref().filter(|r| !r.rule).map(ratio_range);
        let settled = self.good >= self.need;
        let gain = settled && self.gain_check();
        let (started, ended) = self.health.close_block(energy, range, settled, gain);
        self.sensor_events.0 |= started;
        self.sensor_events.1 |= ended;
        self.follow_line();
        if self.health.sensor_fault() != 0 {
            self.since_fault = 0;
        } else {
            self.since_fault = self.since_fault.saturating_add(1);
        }
        let nb = self.blocks.len();
        self.blocks[self.blocks_at] = std::mem::take(&mut self.open_speed);
        self.blocks_at = if self.blocks_at + 1 == nb { 0 } else { self.blocks_at + 1 };
    }

    /// Once per hop: the notch onto the wheel's line where the line search found it
    /// elsewhere ([`crate::wheel_line`]).
    fn follow_line(&mut self) {
        let Some(line) = self.line.as_mut() else { return };
        line.hop();
        if !line.due() {
            return;
        }
        let Some(k) = line.analyse() else { return };
        self.line_event = Some(k);
        let last = self.bp.len() - 1;
        self.bp.set_section(last, &line.notch_section());
    }

    /// The window's speed (energy-weighted mean of its blocks' speeds; the newest
    /// speed for the time sums) and its relative speed change.
    fn window_speed(&self) -> (f64, f64) {
        let (lo, hi) = self
            .blocks
            .iter()
            .filter(|b| b.n > 0)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), b| (lo.min(b.min), hi.max(b.max)));
        let v = match &self.win {
            Window::Distance { sums, .. } => {
                let nb = self.blocks.len();
                let (mut num, mut den) = (0.0, 0.0);
                // The sums' window and the speed ring hold the same nb hops, oldest first.
                for (i, (_, q1, q2)) in sums.block_energies().enumerate() {
                    let w = (q1 * q2).sqrt();
                    num += w * self.blocks[(self.blocks_at + i) % nb].mean();
                    den += w;
                }
                if den > 0.0 {
                    num / den
                } else {
                    self.v_now
                }
            }
            Window::Time(_) => self.v_now,
        };
        let change = if v > 0.0 && hi >= lo { (hi - lo) / v } else { 0.0 };
        (v, change)
    }

    /// The healthy mean of the window's features at its speeds times `scale`: at a
    /// steady speed (within 0.5 %) the mean at that speed; else the means at its
    /// blocks' speeds, weighted by the blocks' energy. `None` where a speed is outside
    /// the reference.
    fn window_mean(&self, reference: &Reference, scale: f64) -> Option<Features> {
        if self.out.speed_change < 0.005 {
            return reference.mean_at(self.out.v_window * scale);
        }
        let Window::Distance { sums, .. } = &self.win else { return reference.mean_at(self.out.v_window * scale) };
        let nb = self.blocks.len();
        let mut mean = [0.0; crate::verdict::N_FEATURES];
        let mut den = 0.0;
        // The a2/a1 energy ratio R = e^{2·x₃} a healthy bogie has at each block's speed,
        // with a1's energy there.
        let mut shrink = Shrink::default();
        for (i, (_, q1, q2)) in sums.block_energies().enumerate() {
            let w = (q1 * q2).sqrt();
            let m = reference.mean_at(self.blocks[(self.blocks_at + i) % nb].mean() * scale)?;
            for (a, b) in mean.iter_mut().zip(m) {
                *a += w * b;
            }
            den += w;
            shrink.add(q1, libm::exp(2.0 * m[crate::verdict::RULE_AXLE_FEATURE]));
        }
        if !(den > 0.0) {
            return None;
        }
        let mut mean = mean.map(|m| m / den);
        // The window's correlations are normalised by its whole energies, not block by
        // block ([`Shrink`]); a steady window's own scatter of R is in the reference
        // already.
        let kappa = shrink.kappa();
        for k in CORRELATION_FEATURES {
            mean[k] *= kappa;
        }
        Some(mean)
    }

    /// The speed input's error learned so far: ε̂ (V = (1 + ε̂)·the true speed) and the
    /// independent windows behind it.
    pub fn speed_error(&self) -> (f64, f64) {
        let per = self.every as f64 / self.n_win as f64;
        (self.scale.estimate(), self.scale.independent(per))
    }

    /// Whether the learned speed error is beyond the tolerance on enough windows to say
    /// so ([`crate::speed_scale::REPORTED`]) and has not been said yet.
    pub fn speed_warning_pending(&self) -> bool {
        let (e, n) = self.speed_error();
        let t = self.cfg.speed_tolerance;
        !self.scale.warned && t > 0.0 && n >= crate::speed_scale::REPORTED && e.abs() > t
    }

    /// Once: the learned speed error to warn of, (ε̂, independent windows), marked as said
    /// (the mark is part of the saved state).
    pub fn take_speed_warning(&mut self) -> Option<(f64, f64)> {
        let pending = self.speed_warning_pending();
        self.scale.warned |= pending;
        pending.then(|| self.speed_error())
    }

    /// The gain offset learned so far: γ̂ (ln of the factor on rms2/rms1), the
    /// independent windows behind it, and whether the verdict relies on it.
    pub fn gain_offset(&self) -> (f64, f64, bool) {
        let per = self.every as f64 / self.n_win as f64;
        let c = self.cfg.gain_tolerance > 0.0 && self.gain_scale.converged(per);
        (self.gain_scale.estimate(), self.gain_scale.independent(per), c)
    }

    /// The latest window's fit (its hypotheses' distances and speed scales).
    pub fn fit(&self) -> &Fit {
        &self.fit
    }

    /// The estimated speed error and the half-width the verdict reads around it, once
    /// the estimate has converged.
    fn scale_estimate(&self) -> Option<(f64, f64)> {
        let per = self.every as f64 / self.n_win as f64;
        let t = self.cfg.speed_tolerance;
        (t > 0.0 && self.scale.converged(per)).then(|| {
            let e = self.scale.estimate().clamp(-2.0 * t, 2.0 * t);
            (e, (2.0 * self.scale.standard_error(per)).clamp(MIN_BAND, t))
        })
    }

    /// The scores of a window (features `x`, evaluation `e`, its correlation shape at
    /// each speed scale), and the speed-error estimate it adds to.
    fn score(
        &mut self,
        reference: Arc<Reference>,
        r: &RefPoint,
        e: &Evaluation,
        x: &Features,
        scales: &Scales,
        shapes: &[[f64; 4]],
    ) -> [f64; 3] {
        // Each speed scale: the features read at its lag, the healthy mean at the speed
        // it implies (for a window whose speed changed, its blocks' means weighted like
        // its features).
        let mut all = [Candidate { eps: 0.0, x: *x, mean: r.mean }; MAX_SCALES];
        let mut scored = [Candidate { eps: 0.0, x: *x, mean: r.mean }; MAX_SCALES];
        let (mut na, mut ns) = (0, 0);
        let ratio = e.tau_peak / e.tau;
        for ((eps, is_scored), sh) in scales.iter().zip(shapes) {
            let k = 1.0 + eps;
            let Some(mean) = self.window_mean(&reference, 1.0 / k) else { continue };
            let [ccc, asym, c_half, c_3half] = *sh;
            let c = Candidate { eps, x: [ccc, asym, ratio / k - 1.0, x[3], x[4], c_half, c_3half], mean };
            all[na] = c;
            na += 1;
            if is_scored {
                scored[ns] = c;
                ns += 1;
            }
        }
        if ns == 0 {
            scored[0] = Candidate { eps: 0.0, x: *x, mean: r.mean };
            ns = 1;
        }
        // The gain offset: within ±gain_tolerance until it is learned, then around it.
        let wide = Tolerance::of_gain(self.cfg.gain_tolerance);
        let per = self.every as f64 / self.n_win as f64;
        let tol = match self.cfg.gain_tolerance > 0.0 && self.gain_scale.converged(per) {
            true => {
                let g = self.gain_scale.estimate();
                let d = (2.0 * self.gain_scale.standard_error(per)).clamp(0.02, wide.gain.1);
                Tolerance { gain: ((g - d).max(wide.gain.0 - d), (g + d).min(wide.gain.1 + d)), ..wide }
            }
            false => wide,
        };
        // The vehicle-independent rule reads the skew of the correlation that a lag scale
        // and a gain offset would also make: it takes the window as it is. Its references
        // are made from the vehicle's own recordings or learning, in the frame of its
        // speed signal and its sensors already.
        let (z, fit) = if r.rule {
            let plain = Candidate { eps: 0.0, x: *x, mean: self.window_mean(&reference, 1.0).unwrap_or(r.mean) };
            scores_of(r, &self.surface, &[plain], &Tolerance::of_gain(0.0))
        } else {
            scores_of(r, &self.surface, &scored[..ns], &tol)
        };
        self.fit = fit;
        if r.rule {
            self.severity.clear();
        } else {
            // The severity: the window's deviation at the speed scale of its best fit.
            let best = (0..4).fold(0, |b, k| if fit.d2[k] < fit.d2[b] { k } else { b });
            let c = *scored[..ns].iter().find(|c| c.eps == fit.eps[best]).unwrap_or(&scored[0]);
            let w = whiten(&r.chol, &sub(&c.x, &c.mean));
            let (mem, t, v) = (self.memory(), self.out.window_end, self.out.v_window);
            self.severity.add(&self.surface, &w, c.eps, tol.gain, tol.gain_prior, t, v, &mem);
        }
        // The speed error: the healthy fit over the whole grid, refined.
        if self.cfg.speed_tolerance > 0.0 && na >= 3 {
            let h: Vec<f64> = all[..na].iter().map(|c| healthy_d2(r, &self.surface, c, &tol)).collect();
            let (i, &best) = h.iter().enumerate().fold((0, &f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
            // A healthy bogie at some speed scale within ±2·speed_tolerance explains the
            // window (whatever the verdict within ±speed_tolerance says: a speed error
            // beyond it is learned too, and then warned of).
            if best < ACCEPT_D2 && i > 0 && i + 1 < na {
                let step = all[i + 1].eps - all[i].eps;
                let eps = refine(all[i].eps, step, h[i - 1], h[i], h[i + 1]);
                self.scale.add(eps);
                self.gain_scale.add(healthy_gain(r, &self.surface, &all[i], &wide));
            }
        }
        z
    }

    /// How windows are taken into the severity estimate.
    fn memory(&self) -> Memory {
        let hop = self.every as f64 / self.fs;
        Memory {
            windows: self.cfg.degree_memory / hop,
            overlap: self.n_win as f64 / self.every as f64,
            trend_time: self.cfg.trend_time,
        }
    }

    /// The gain check of [`crate::health`] on the newest [`GAIN_BLOCKS`] blocks: whether
    /// their rms2/rms1 moved from the recent healthy window's by a factor beyond
    /// 1 + [`GAIN_CHANGE`] (back within 1.25 while a channel is faulty by its gain) while
    /// their correlation features are that window's. Which channel: [`Health`].
    fn gain_check(&mut self) -> bool {
        self.gain_change().is_some()
    }

    /// [`Detector::gain_check`]'s work: `Some` for a gain change.
    fn gain_change(&mut self) -> Option<()> {
        // The baseline: the oldest of the recent healthy windows, which ends before
        // the blocks the check reads.
        let base = *self.bases.first().filter(|_| self.bases.len() > GAIN_BLOCKS)?;
        let Window::Distance { sums, .. } = &mut self.win else { return None };
        let lag = self.lag_grid;
        let (lo, hi) = lags_used(lag, self.kmax);
        if !sums.prepare_newest(GAIN_BLOCKS, lo, hi) {
            return None;
        }
        let v = self.v_now.max(self.cfg.v_min);
        let e = evaluate(&*sums, lag, v / self.dx)?;
        let v = self.open_blocks_speed();
        // How far rms2/rms1 moved, less what the speed change since the baseline moves
        // it on a healthy bogie.
        let k = crate::verdict::RULE_AXLE_FEATURE;
        let speed = match self.reference.as_deref() {
            Some(r) => match (r.mean_at(v), r.mean_at(base.v)) {
                (Some(a), Some(b)) => a[k] - b[k],
                _ => 0.0,
            },
            None => 0.0,
        };
        let moved = libm::log((e.rms2 / e.rms1) / (base.rms[1] / base.rms[0])) - speed;
        let same = (e.ccc - base.ccc).abs() < GAIN_CCC && (e.ccc_peak - base.ccc_peak).abs() < GAIN_CCC;
        let faulty = self.health.ch.iter().any(|c| c.kinds & Kind::Gain.bit() != 0);
        let limit = if faulty { libm::log(1.25) } else { libm::log(1.0 + GAIN_CHANGE) };
        // The scatter of the short window's ln(rms2/rms1) on a healthy bogie: from the
        // reference at the speed (its window's, times √(window/short window)), else
        // learned from the quiet blocks (a gain change on its way in would widen it),
        // else a wide default.
        let short = (self.blocks.len() as f64 / GAIN_BLOCKS as f64).sqrt();
        let (spread, seen) = self.gain_spread;
        let sd = match self.cached.filter(|r| !r.rule) {
            Some(r) => r.chol[k][..=k].iter().map(|x| x * x).sum::<f64>().sqrt() * short,
            None if seen >= GAIN_WARMUP => spread.sqrt(),
            None => limit,
        };
        let base_limit = limit;
        let limit = limit.max(GAIN_SIGMAS * sd);
        // A damper that fails in service is not a sensor fault. An axle-2 failure at low
        // speed moves rms2/rms1 as a gain step does while the CCC hardly moves. A gain
        // leaves the whole normalised correlation as it was; a failure moves its shape,
        // on some vehicles and speeds hardly (the regional DMU at 80 km/h). So a move is
        // a gain change when the sensors' own high-frequency energy stepped with it (it
        // does with a gain, hardly with a damper), or when the shape stayed, on two
        // checks running (the first short window after a failure's onset holds a block
        // of it only), and no failure signature moves the ratio as far with a shape
        // change this small. With a damper alarm standing the healthy scatter no longer
        // holds (a failed damper's windows scatter wider): only the high-frequency sign.
        // (The shape is read only for a move beyond the limit.)
        let pass = moved.abs() > limit
            && same
            && !self.out.verdict.fault
            && self.cached.as_ref().and_then(|r| Some((r, Shape::new(r, short)?))).is_none_or(|(r, m)| {
                m.unchanged(&features(&e), &base) && !m.hidden_failure(r, moved, REACH_SIGMAS * sd)
            });
        let flagged = (faulty && moved.abs() > limit)
            || (pass && self.gain_passes >= 1)
            || (moved.abs() > base_limit && same && self.health.hf_explains(moved));
        self.gain_passes = if pass { self.gain_passes.saturating_add(1) } else { 0 };
        if !flagged && !faulty && moved.abs() < 0.5 * base_limit {
            let w = 1.0 / (seen as f64 + 1.0).min(64.0);
            self.gain_spread = (spread + w * (moved * moved - spread), seen.saturating_add(1));
        }
        flagged.then_some(())
    }

    /// The mean speed of the newest GAIN_BLOCKS hop blocks, m/s.
    fn open_blocks_speed(&self) -> f64 {
        let nb = self.blocks.len();
        let (mut sum, mut n) = (0.0, 0);
        for i in 0..GAIN_BLOCKS.min(nb) {
            let b = &self.blocks[(self.blocks_at + nb - 1 - i) % nb];
            sum += b.sum;
            n += b.n;
        }
        if n > 0 {
            sum / n as f64
        } else {
            self.v_now
        }
    }

    /// Whether the notch moved onto the wheel's line since the last
    /// [`Detector::take_line_event`].
    pub fn line_event_pending(&self) -> bool {
        self.line_event.is_some()
    }

    /// Once per move: where the notch moved, relative to the nominal line 1/(πD) (the
    /// line at 1/(πD·(1 + ε)) cycles per metre of the detector's distance).
    pub fn take_line_event(&mut self) -> Option<f64> {
        self.line_event.take().map(|k| k as f64 * crate::wheel_line::NOTCH_STEP)
    }

    /// The sensor-fault episodes that started and ended since the last call (channel
    /// bits), with the kinds of each channel's current fault (for the log).
    pub fn take_sensor_events(&mut self) -> (u8, u8) {
        std::mem::take(&mut self.sensor_events)
    }

    /// Whether sensor-fault episodes started or ended since the last
    /// [`Detector::take_sensor_events`].
    pub fn sensor_events_pending(&self) -> bool {
        self.sensor_events != (0, 0)
    }

    /// The kinds of channel `i`'s current fault (0: a1, 1: a2), described for the log
    /// and comma-separated.
    pub fn sensor_fault_text(&self, i: usize) -> String {
        self.health.kinds(i).iter().map(|k| k.describe()).collect::<Vec<_>>().join(", ")
    }

    /// Once per hop: out of the per-sample path.
    #[inline(never)]
    fn evaluate(&mut self) {
        self.out.window_end = (self.n - 1) as f64 / self.fs;
        self.out.changing = false;
        self.out.sensor_fault = self.health.sensor_fault();
        // A faulty sensor: no damper verdict until its data has left the window (and
        // the filters have settled: two hops more).
        if self.since_fault <= self.blocks.len() as u64 + 2 {
            self.out.valid = false;
            self.alarm = Alarm::default();
            self.severity.above = 0;
            self.out.verdict = Verdict::default();
            return;
        }
        if self.good < self.need {
            self.out.valid = false;
            return;
        }
        // A gain step on its way into the gain check ([`Health::gain_suspected`]): the
        // window mixes the gains before and after it, and its rms2/rms1 moves as a
        // failure's does. The verdict and the alarm stand meanwhile: until the check has
        // named the step, or for SUSPECT_BLOCKS hops if it does not.
        if self.health.gain_suspected() {
            self.out.valid = false;
            return;
        }
        // The notch moved onto the wheel's line: the window holds data that passed the
        // old one, whose leak it carries in proportion ([`WheelLine::holds`]). The
        // verdict and the alarm stand meanwhile, as while the speed changes.
        if self.line.as_ref().is_some_and(|l| l.holds(self.blocks.len())) {
            self.out.valid = false;
            return;
        }
        let (v, change) = self.window_speed();
        self.out.v_window = v;
        self.out.speed_change = change;
        if change > self.cfg.max_speed_change {
            self.out.valid = false;
            self.out.changing = true;
            return;
        }
        let scales = Scales::new(self.cfg.speed_tolerance, self.scale_estimate());
        let mut shapes = [[0.0; 4]; MAX_SCALES];
        let e = if v >= self.cfg.v_min {
            let top = 1.0 + 2.0 * self.cfg.speed_tolerance;
            let read = |shape: &dyn Fn(f64) -> Option<[f64; 4]>, out: &mut [[f64; 4]]| {
                scales.iter().zip(out.iter_mut()).all(|((eps, _), o)| shape(1.0 + eps).map(|x| *o = x).is_some())
            };
            match &mut self.win {
                Window::Distance { sums, .. } => {
                    let lag = self.lag_grid;
                    let (lo, hi) = lags_used(lag * top, self.kmax);
                    if sums.prepare(lo, hi) {
                        let s = &Memo::new(&*sums, &mut self.memo);
                        evaluate(s, lag, v / self.dx)
                            .filter(|_| read(&|k| shape_at(s, lag * k), &mut shapes))
                            .map(|e| (e, curve_at(s, lag)))
                    } else {
                        None
                    }
                }
                Window::Time(sums) => {
                    let lag = self.cfg.wheelbase / v * self.fs;
                    let (lo, hi) = lags_used(lag * top, self.kmax);
                    sums.prepare(lo, hi);
                    let s = &Memo::new(&*sums, &mut self.memo);
                    evaluate(s, lag, self.fs)
                        .filter(|_| read(&|k| shape_at(s, lag * k), &mut shapes))
                        .map(|e| (e, curve_at(s, lag)))
                }
            }
        } else {
            None
        };
        let Some((e, curve)) = e else {
            self.out.valid = false;
            return;
        };
        let curve = curve.unwrap_or([f64::NAN; CURVE_POINTS]);
        let x = features(&e);
        if self.bases.len() > GAIN_BLOCKS {
            self.bases.remove(0);
        }
        self.bases.push(Base {
            v,
            ccc: e.ccc,
            ccc_peak: e.ccc_peak,
            rms: [e.rms1, e.rms2],
            corr: CORRELATION_FEATURES.map(|k| x[k]),
        });
        if let Some(l) = self.learning.as_mut().filter(|l| !l.done) {
            l.bins.add(v, &x);
            self.out.eval = e;
            self.out.features = x;
            self.curve = curve;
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
        let vq = quantised(v);
        if vq.to_bits() != self.cached_v {
            self.cached = self.reference_at(vq);
            if let Some(r) = &self.cached {
                self.surface.build(r);
            }
            self.cached_v = vq.to_bits();
        }
        let z = match (&self.reference, &self.cached) {
            (Some(reference), Some(r)) => {
                let r = *r;
                self.score(reference.clone(), &r, &e, &x, &scales, &shapes)
            }
            (None, Some(r)) => scores_with(r, &self.surface, &x),
            (None, None) if !learned => [0.0; 3],
            _ => {
                // Outside the reference's speeds: no verdict.
                self.out.valid = false;
                self.out.outside = true;
                self.out.learning = false;
                return;
            }
        };
        // The class sums remember at most the windows in one window length.
        let memory = (self.n_win as u64).div_ceil(self.every).min(u32::MAX as u64) as u32;
        let mut verdict =
            self.alarm.update(z, e.ccc, self.cfg.threshold, self.cfg.alarm_windows, memory, self.cfg.bare_limit);
        // With alarm_degree, the fault alarm is on the estimated degrees (where defined).
        if let Some((fault, axle)) = self.severity.alarm(self.cfg.alarm_degree, self.cfg.alarm_windows) {
            verdict.fault = fault;
            verdict.suspect_axle = axle;
        }
        self.out.severity = self.severity.est;
        self.out.eval = e;
        self.out.features = x;
        self.curve = curve;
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
        let mut sums = Vec::new();
        let mut counters = Vec::new();
        let mut resampler = [0.0; 3];
        match &self.win {
            Window::Distance { sums: s, rs } => {
                s.save(&mut sums, &mut counters);
                resampler = rs.state();
            }
            Window::Time(s) => {
                s.save(&mut sums);
                counters.extend_from_slice(&s.counters());
            }
        }
        let filters = |f: &StereoBandPass| [0, 1].map(|ch| (0..f.len()).map(|i| f.state(ch, i)).collect());
        let mut blocks = self.blocks.clone();
        blocks.rotate_left(self.blocks_at);
        SavedState {
            sums,
            counters,
            resampler,
            blocks,
            open_block: self.open_speed,
            lowpass: filters(&self.lp),
            bandpass: filters(&self.bp),
            v_now: self.v_now,
            good: self.good,
            n: self.n,
            out: self.out,
            alarm: self.alarm,
            learning: self.learning.as_ref().map(|l| LearningState { done: l.done, bins: l.bins.clone() }),
            health: self.health.save(),
            since_fault: self.since_fault,
            scale: self.scale,
            gain_scale: self.gain_scale,
            bases: self.bases.clone(),
            gain_spread: self.gain_spread,
            gain_passes: self.gain_passes,
            severity: self.severity,
            curve: self.curve.to_vec(),
            wheel_line: self.line.as_ref().map(WheelLine::save).unwrap_or_default(),
        }
    }

    /// Restores what [`Detector::save`] returned into a detector built with the same
    /// configuration, sample rate and reference. A state of another shape (window,
    /// band-pass order, learning or not) or with a non-finite number is refused.
    pub fn load(&mut self, st: &SavedState) -> Result<(), String> {
        for (what, f, saved) in [("low-pass", &self.lp, &st.lowpass), ("band-pass", &self.bp, &st.bandpass)] {
            if let Some(b) = saved.iter().find(|b| b.len() != f.len()) {
                return Err(format!("detector state: {what} of {} sections, expected {}", b.len(), f.len()));
            }
        }
        if st.blocks.len() != self.blocks.len() {
            return Err(format!("detector state: {} hop blocks, expected {}", st.blocks.len(), self.blocks.len()));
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
        let mut win = self.win.clone();
        match &mut win {
            Window::Distance { sums, rs } => {
                sums.restore(&st.sums, &st.counters).map_err(|e| format!("detector state: {e}"))?;
                rs.set_state(st.resampler).map_err(|e| format!("detector state: {e}"))?;
                if sums.closed() != st.n / self.every {
                    return Err("detector state: sample counters disagree".into());
                }
            }
            Window::Time(sums) => {
                let [c] = st.counters[..] else {
                    return Err(format!("detector state: {} window counters, expected 1", st.counters.len()));
                };
                if c != st.n {
                    return Err("detector state: sample counters disagree".into());
                }
                sums.restore(&st.sums, [c]).map_err(|e| format!("detector state: {e}"))?;
            }
        }
        let mut health = self.health;
        health.load(&st.health.0, &st.health.1).map_err(|e| format!("detector state: {e}"))?;
        // The line search: a state without it (CccDetector 3.1.0) starts it afresh, the
        // notch at the nominal line.
        let mut line = self.line.clone().map(|l| l.cleared());
        let (lx, lc) = &st.wheel_line;
        match line.as_mut() {
            Some(l) if !(lx.is_empty() && lc.is_empty()) => {
                l.load(lx, lc).map_err(|e| format!("detector state: {e}"))?;
            }
            None if !(lx.is_empty() && lc.is_empty()) => {
                return Err("detector state: with a wheel-line search, the detector has none (wheel_diameter = 0 or filter off)".into());
            }
            _ => {}
        }
        if st.bases.len() > GAIN_BLOCKS + 1 {
            return Err(format!("detector state: {} gain baselines, at most {}", st.bases.len(), GAIN_BLOCKS + 1));
        }
        self.health = health;
        if let Some(l) = &line {
            let last = self.bp.len() - 1;
            self.bp.set_section(last, &l.notch_section());
        }
        self.line = line;
        self.since_fault = st.since_fault;
        self.scale = st.scale;
        self.gain_scale = st.gain_scale;
        self.bases = st.bases.clone();
        self.gain_spread = st.gain_spread;
        self.gain_passes = st.gain_passes;
        self.severity = st.severity;
        // A state without the curve (an older layout: empty) leaves it NaN until the
        // next window.
        self.curve = match st.curve.len() {
            0 => [f64::NAN; CURVE_POINTS],
            n if n == CURVE_POINTS => std::array::from_fn(|k| st.curve[k]),
            n => return Err(format!("detector state: a curve of {n} points, expected {CURVE_POINTS}")),
        };
        self.win = win;
        self.v_now = st.v_now;
        for ch in 0..2 {
            self.lp.set_states(ch, &st.lowpass[ch]);
            self.bp.set_states(ch, &st.bandpass[ch]);
        }
        self.blocks.copy_from_slice(&st.blocks);
        self.blocks_at = 0;
        self.open_speed = st.open_block;
        self.out = st.out;
        self.alarm = st.alarm;
        self.good = st.good;
        self.n = st.n;
        self.until_eval = self.every - self.n % self.every;
        self.cached_v = f64::NAN.to_bits();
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
}

/// The dynamic state of a [`Detector`], field by field ([`Detector::save`],
/// [`Detector::load`]): what the window sums, the band-pass, the last evaluation, the
/// alarm and the learning phase hold between two samples.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SavedState {
    /// The window sums' numbers and counters, in their own order.
    pub sums: Vec<f64>,
    pub counters: Vec<u64>,
    /// The distance resampler (previous sample, distance to the next grid point).
    pub resampler: [f64; 3],
    /// The window's hop blocks' speeds, oldest first, and the open block's.
    pub blocks: Vec<BlockSpeed>,
    pub open_block: BlockSpeed,
    /// The filter sections' states (two per section), channel a1 then a2: the
    /// anti-alias low-pass and the band-pass with the notch.
    pub lowpass: [Vec<[f64; 2]>; 2],
    pub bandpass: [Vec<[f64; 2]>; 2],
    /// The latest usable speed, m/s.
    pub v_now: f64,
    /// Samples of the current run at a usable speed, and samples pushed.
    pub good: u64,
    pub n: u64,
    /// The outputs of the latest evaluation (CCC, features, verdict, flags).
    pub out: Output,
    /// The alarm's consecutive-window runs and summed scores.
    pub alarm: Alarm,
    /// The learning phase (learn_time > 0): whether it ended, and its speed bins.
    pub learning: Option<LearningState>,
    /// The sensors' health (numbers, counters) and hop blocks since a sensor was
    /// faulty.
    pub health: (Vec<f64>, Vec<u64>),
    pub since_fault: u64,
    /// The speed error and the gain offset learned so far.
    pub scale: SpeedScale,
    pub gain_scale: SpeedScale,
    /// The gain check's recent healthy windows, oldest first, and its healthy scatter.
    pub bases: Vec<Base>,
    pub gain_spread: (f64, u32),
    /// Consecutive gain checks whose move the correlation's shape says is a gain (0 in a
    /// state of layout 4 or before).
    pub gain_passes: u32,
    /// The severity estimate's mean, trend and degree alarm.
    pub severity: Severity,
    /// The latest window's correlation curve ([`Detector::curve`]); empty in a state
    /// saved before it existed.
    pub curve: Vec<f64>,
    /// The wheel-line search ([`crate::wheel_line`]: numbers, counters); empty without
    /// one, and in a state saved before it existed.
    pub wheel_line: (Vec<f64>, Vec<u64>),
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
        let speeds_ok = self.blocks.iter().chain([&self.open_block]).all(|b| all(&[b.sum, b.min, b.max]));
        let checks = [
            ("a window sum", all(&self.sums)),
            ("the resampler", all(&self.resampler)),
            ("a block speed", speeds_ok),
            ("a filter state", all(self.bandpass.iter().chain(&self.lowpass).flatten().flatten())),
            ("the speed", self.v_now.is_finite()),
            ("the evaluation", all(&eval)),
            ("a feature or score", all(o.features.iter().chain(&o.verdict.scores))),
            ("the window end", all(&[o.window_end, o.v_window, o.speed_change])),
            ("an alarm sum", all(&self.alarm.sums)),
            ("a learning bin", self.learning.as_ref().is_none_or(bins_ok)),
            ("the speed error", all(&[self.scale.sum, self.scale.sum2, self.gain_scale.sum, self.gain_scale.sum2])),
            (
                "a gain baseline",
                self.bases.iter().all(|b| {
                    all(&[b.v, b.ccc, b.ccc_peak, b.rms[0], b.rms[1]])
                        && (all(&b.corr) || b.corr.iter().all(|c| c.is_nan()))
                }),
            ),
            ("the gain scatter", self.gain_spread.0.is_finite()),
            ("the severity", self.severity.non_finite().is_none()),
            ("the severity output", o.severity.degree.iter().chain(&o.severity.sd).all(|x| x.is_finite())),
            ("the wheel-line search", all(&self.wheel_line.0)),
        ];
        checks.into_iter().find(|(_, ok)| !ok).map(|(what, _)| what)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at_80() -> RefPoint {
        crate::reference::shipped_for_tests().at(80.0 / 3.6).unwrap()
    }

    /// On the paper's vehicle at 80 km/h (the shipped reference) every axle-2 failure of
    /// 85 % or more changes the correlation's shape far beyond what the gain check's
    /// test lets pass for a 2 s window (a gain leaves it), so a ratio move of a factor
    /// 1.57 (ln 0.45, what a 90 % failure gives in 2 s) is no failure the shape could
    /// miss; small moves are (small failures change the shape little: 65 % below the
    /// limit, with a ratio move of 0.17). Where a vehicle's
    /// axle-2 failures hardly change the shape (their correlation shifts a tenth), the
    /// same move is one the shape cannot tell from a gain.
    #[test]
    fn the_shape_test_sees_the_failures_that_move_the_ratio_as_far_as_a_gain_step() {
        let r = at_80();
        let short = 2.0; // √(16 blocks / GAIN_BLOCKS)
        let shape = Shape::new(&r, short).unwrap();
        let k = crate::verdict::RULE_AXLE_FEATURE;
        let sd = r.chol[k][..=k].iter().map(|x| x * x).sum::<f64>().sqrt() * short;
        for j in 1..r.n {
            let s = r.grid[0][j];
            let d2 = shape.d2(&CORRELATION_FEATURES.map(|i| s[i]));
            if r.degree[j] >= 0.85 {
                assert!(d2 > 2.0 * GAIN_SHAPE_D2, "axle 2 at {}: shape d² {d2}", r.degree[j]);
            }
        }
        assert!(!shape.hidden_failure(&r, 0.45, REACH_SIGMAS * sd));
        assert!(shape.hidden_failure(&r, 0.05, REACH_SIGMAS * sd));
        let mut flat = r;
        for row in flat.grid.iter_mut() {
            for s in row.iter_mut() {
                for i in CORRELATION_FEATURES {
                    s[i] *= 0.1;
                }
            }
        }
        assert!(shape.hidden_failure(&flat, 0.45, REACH_SIGMAS * sd));
        // A gain step leaves the shape: no difference, no distance.
        assert_eq!(shape.d2(&[0.0; 5]), 0.0);
    }
}
