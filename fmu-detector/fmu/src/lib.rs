//! `CccDetector.fmu`'s binary: the FMI 2.0 Co-Simulation adapter of [`detector_core`].
//! Parameters from the store, the inputs of each communication step onto the detector's
//! own sample grid ([`detector_core::grid`]), the reference read from a file at
//! initialisation, outputs back into the store, the saved state field by field. No
//! signal processing here (that is `detector-core`'s), and no FMI mechanics either
//! (those are in `fmi2-slave`).
//!
//! **The reference.** Parameter `reference` empty: the file shipped in the FMU's
//! `resources/` ([`SHIPPED`], or [`SHIPPED_FILTER_OFF`] with `filter = false`), used
//! only if it was made for the detector's parameters (else: no verdict, one warning).
//! A path or `file:` URI: that file, which must be valid and made for these
//! parameters, or `fmi2ExitInitializationMode` fails naming the file and line.
//! `"none"`: no verdict (the CCC only).

use detector_core::detector::{Base, BlockSpeed, CORRELATION_FEATURES};
use detector_core::grid::{Grid, MAX_SAMPLES_PER_STEP};
use detector_core::reference::{Reference, Source, SHIPPED, SHIPPED_FILTER_OFF};
use detector_core::severity::{Severity, UNDEFINED};
use detector_core::speed_scale::SpeedScale;
use detector_core::variables::vr;
use detector_core::{Config, Detector, LearningState, SavedState};
use fmi2_slave::{Logger, Model, ModelInfo, Reader, Store, Value, Writer};
use model_description::Causality;
use std::path::Path;
use std::sync::Arc;

/// The reference a detector runs with, and how it was chosen (for messages).
#[derive(Clone, Debug)]
pub struct Chosen {
    pub reference: Option<Arc<Reference>>,
    /// The file, "the shipped reference", or "none".
    pub name: String,
    /// Remarks for the log (a shipped reference that does not fit, a notch mismatch).
    pub remarks: Vec<String>,
    /// CRC-32 of the reference text (0: none), so that a saved state is restored only
    /// with the reference it was made with.
    pub crc: u32,
    /// Given by the `reference` parameter (not the shipped one).
    pub explicit: bool,
}

/// Reads the reference the `reference` parameter names (see the module
/// documentation). `Err` only for an explicitly given file that is missing, bad, or
/// made for other parameters, and for a broken FMU (resources without the shipped file).
pub fn choose_reference(param: &str, cfg: &Config, resources: Option<&Path>) -> Result<Chosen, String> {
    let param = param.trim();
    if param.eq_ignore_ascii_case("none") {
        return Ok(Chosen { reference: None, name: "none".into(), remarks: vec![], crc: 0, explicit: true });
    }
    let explicit = !param.is_empty();
    let path = if explicit {
        fmi2_slave::resources::path_of(param).map_err(|e| format!("reference = {e}"))?
    } else {
        let shipped = if cfg.filter { SHIPPED } else { SHIPPED_FILTER_OFF };
        match resources {
            Some(dir) => dir.join(shipped),
            None => {
                return Ok(Chosen {
                    reference: None,
                    name: "the shipped reference".into(),
                    remarks: vec![format!(
                        "the master gave no file: fmuResourceLocation, so the shipped resources/{shipped} cannot be read: no verdict (set reference to a file)"
                    )],
                    crc: 0,
                    explicit: false,
                })
            }
        }
    };
    let name = path.display().to_string();
    let text = std::fs::read_to_string(&path).map_err(|e| {
        if explicit {
            format!("reference = \"{param}\": cannot read {name}: {e}")
        } else {
            format!("the FMU is incomplete: cannot read its shipped reference {name}: {e}")
        }
    })?;
    let crc = crc32fast::hash(text.as_bytes());
    let r = Arc::new(Reference::parse(&text, &name)?);
    match r.check_fits(cfg) {
        Ok(remarks) => Ok(Chosen { reference: Some(r), name, remarks, crc, explicit }),
        Err(m) if explicit => Err(format!(
            "{name} was made for {}; calibrate one for these parameters (bogie calibrate) or set them as it says",
            m.0.join(", ")
        )),
        Err(m) => Ok(Chosen {
            reference: None,
            name: "the shipped reference".into(),
            remarks: vec![format!(
                "the shipped reference {name} was made for {}: no verdict (score1 = score2 = score_both = 0, fault never raised); give reference = a file calibrated for these parameters (bogie calibrate), or learn_time",
                m.0.join(", ")
            )],
            crc,
            explicit,
        }),
    }
}

/// The `MODEL` static, generated here from the same XML as `detector_core::variables`:
/// the plumbing monomorphised in this crate reads it on every call, and a static of the
/// same crate is one the optimiser can fold.
mod model_info {
    include!(concat!(env!("OUT_DIR"), "/model_info.rs"));
}
use model_info::MODEL;

// The XML's array lengths are the core's: checked when this compiles.
const _: () = assert!(
    detector_core::variables::array::FEATURES_LEN == detector_core::verdict::N_FEATURES
        && detector_core::variables::array::CCC_LAGS_LEN == detector_core::ccc::CURVE_POINTS
);

#[derive(Clone)]
pub struct CccDetector {
    cfg: Config,
    /// The `grid_rate` parameter (0: 1/h of the first step).
    grid_rate: f64,
    chosen: Chosen,
    /// `None` until the grid rate is known (at once for grid_rate > 0).
    det: Option<Detector>,
    /// `None` until the first step fixes the grid's origin.
    grid: Option<Grid>,
    /// Reported once: a speed outside the reference, a speed error beyond the
    /// tolerance.
    outside_warned: bool,
}

impl CccDetector {
    pub fn detector(&self) -> Option<&Detector> {
        self.det.as_ref()
    }

    pub fn grid(&self) -> Option<&Grid> {
        self.grid.as_ref()
    }

    fn build(&self, fs: f64) -> Result<Detector, String> {
        detector_core::grid::check_rate(fs)?;
        // Learning assumes an unknown vehicle: it lends signatures only from a
        // reference the user gave, not from the shipped one (Minden–Deutz).
        let reference =
            if self.cfg.learn_time > 0.0 && !self.chosen.explicit { None } else { self.chosen.reference.clone() };
        Detector::new(self.cfg, fs, reference).map_err(|e| format!("at the grid rate {fs} Hz: {e}"))
    }

    /// Writes output `v` into the store (nothing for other value references). Before
    /// the detector exists (grid_rate = 0, before the first step) the outputs keep
    /// their start values, except `valid` = false and `sample_rate` = 0.
    #[inline]
    fn output(&self, store: &mut Store, v: u32) {
        let Some(d) = &self.det else {
            match v {
                vr::VALID | vr::LEARNING => store.set_boolean(v, false),
                vr::SAMPLE_RATE => store.set_real(v, 0.0),
                vr::DEGREE1 | vr::DEGREE2 | vr::DEGREE1_SD | vr::DEGREE2_SD => store.set_real(v, UNDEFINED),
                _ => {}
            }
            return;
        };
        let o = &d.out;
        match v {
            vr::CCC => store.set_real(v, o.eval.ccc),
            vr::TAU => store.set_real(v, o.eval.tau),
            vr::CCC_PEAK => store.set_real(v, o.eval.ccc_peak),
            vr::TAU_PEAK => store.set_real(v, o.eval.tau_peak),
            vr::RMS1 => store.set_real(v, o.eval.rms1),
            vr::RMS2 => store.set_real(v, o.eval.rms2),
            vr::VALID => store.set_boolean(v, o.valid),
            vr::FAULT => store.set_boolean(v, o.verdict.fault),
            vr::SUSPECT_AXLE => store.set_integer(v, o.verdict.suspect_axle),
            vr::WINDOWS => store.set_integer(v, o.windows.min(i32::MAX as u64) as i32),
            vr::SCORE1 => store.set_real(v, o.verdict.score1()),
            vr::SCORE2 => store.set_real(v, o.verdict.score2()),
            vr::SCORE_BOTH => store.set_real(v, o.verdict.score_both()),
            vr::FAULT_BARE => store.set_boolean(v, o.verdict.fault_bare),
            vr::SENSOR_FAULT => store.set_integer(v, o.sensor_fault),
            vr::SPEED_ERROR => store.set_real(v, d.speed_error().0),
            vr::DEGREE1 => store.set_real(v, o.severity.degree[0]),
            vr::DEGREE2 => store.set_real(v, o.severity.degree[1]),
            vr::DEGREE1_SD => store.set_real(v, o.severity.sd[0]),
            vr::DEGREE2_SD => store.set_real(v, o.severity.sd[1]),
            vr::DEGREE_RATE => store.set_real(v, o.severity.rate),
            vr::SAMPLE_RATE => store.set_real(v, d.fs),
            vr::LEARNING => store.set_boolean(v, d.learning().is_some_and(|l| !l.done)),
            vr::LEARNED_REFERENCE => {
                let text = match d.reference() {
                    Some(r) if r.file.source == Source::Learned => r.to_toml(),
                    _ => String::new(),
                };
                store.set_string(v, &text);
            }
            _ => {}
        }
    }

    /// What the detector works with, for the log at the first step.
    #[cold]
    fn describe(&self, d: &Detector, t: f64) -> String {
        let (n, k, m) = d.sizes();
        let fs = d.fs;
        let sums = match d.distance_grid() {
            Some((dx, dec, nb, bmax)) => format!(
                "the channels resampled on travelled distance every {dx} m (the wheelbase {} grid samples), lags 0..={k} of them, products every {dec} ({:.3} m), a window of {nb} hops of {m} samples (at most {bmax} products each, up to v_max = {} m/s)",
                self.cfg.wheelbase / dx,
                dec as f64 * dx,
                self.cfg.v_max
            ),
            None => format!("products at every sample: a window of {n} samples, lags 0..={k} samples, one every {m} samples"),
        };
        let reference = match (&self.chosen.reference, self.cfg.learn_time > 0.0) {
            (_, true) if self.chosen.explicit => format!(
                "learning the healthy baseline for {} s (failure signatures from {} where it covers the learned speeds, else the vehicle-independent rule)",
                self.cfg.learn_time, self.chosen.name
            ),
            (_, true) => format!("learning the healthy baseline for {} s (failure signatures: the vehicle-independent rule)", self.cfg.learn_time),
            (Some(r), false) => {
                let (lo, hi) = r.speed_range();
                format!("reference {} ({:?}, {:.0}–{:.0} km/h, {:?} signatures)", self.chosen.name, r.file.source, lo * 3.6, hi * 3.6, r.file.signatures)
            }
            (None, false) => format!("no reference ({}): no verdict", self.chosen.name),
        };
        format!(
            "grid of {fs} Hz from t = {t} s ({}): {sums}; filter {}; tolerates a speed error of {} % and a gain mismatch of {} %; {reference}",
            if self.grid_rate > 0.0 { "grid_rate" } else { "1/h of the first step" },
            if self.cfg.filter {
                format!(
                    "on (anti-alias low-pass in time; on distance a Butterworth band-pass of {} sections for wavelengths {}–{} m{})",
                    self.cfg.filter_order,
                    self.cfg.lambda_min,
                    self.cfg.lambda_max,
                    if self.cfg.wheel_diameter > 0.0 { format!(", a notch at the wheel's circumference pi·{} m", self.cfg.wheel_diameter) } else { String::new() }
                )
            } else {
                "off (the paper's computation on the time samples)".into()
            },
            self.cfg.speed_tolerance * 100.0,
            self.cfg.gain_tolerance * 100.0
        )
    }

    /// The log messages of a step: a sensor fault starting or ending (one warning per
    /// channel and episode, naming the kinds), a speed outside the reference (once),
    /// a learned speed error beyond the tolerance (once), the end of learning, the
    /// fault raised or cleared. Rare: out of the per-step path.
    #[cold]
    #[inline(never)]
    fn report(&mut self, store: &Store, t: f64, fault_changed: bool, log: &Logger) {
        let Some(d) = &mut self.det else { return };
        let (started, ended) = d.take_sensor_events();
        for (i, name) in [(0, "a1"), (1, "a2")] {
            if started & (1 << i) != 0 {
                log.warning(&format!(
                    "t = {t} s: accelerometer {name} is faulty: {}; no damper verdict while it is (valid = false, sensor_fault = {})",
                    d.sensor_fault_text(i),
                    d.out.sensor_fault.max(1 << i)
                ));
            }
            if ended & (1 << i) != 0 {
                log.event(&format!(
                    "t = {t} s: accelerometer {name} is good again; damper verdicts resume once its faulty data has left the window ({} s)",
                    self.cfg.window
                ));
            }
        }
        if let Some((eps, windows)) = d.take_speed_warning() {
            log.warning(&format!(
                "t = {t} s: the lag of the correlation peak says the speed input V reads {:+.1} % off the true speed (over {windows:.0} independent windows), more than speed_tolerance = {} %: check the speed signal (an odometer on worn wheels, a calibration); the windows are read at the learned speed scale once it rests on enough of them",
                eps * 100.0,
                self.cfg.speed_tolerance * 100.0
            ));
        }
        if let Some(eps) = d.take_line_event() {
            log.event(&format!(
                "t = {t} s: the wheel's out-of-roundness line is where a speed input V reading {:+.2} % off the true speed puts it (or the wheels are not wheel_diameter = {} m): the notch moved onto it; damper verdicts resume once the data filtered before has left the window ({} s)",
                eps * 100.0,
                self.cfg.wheel_diameter,
                self.cfg.window
            ));
        }
        if let Some(r) = d.take_learning_result() {
            match r {
                Ok(m) => log.event(&format!("t = {t} s: {m}")),
                Err(m) => log.warning(&format!("t = {t} s: {m}")),
            }
        }
        if d.out.outside && !self.outside_warned {
            let range = match d.reference() {
                Some(r) => {
                    let (lo, hi) = r.speed_range();
                    let rows: Vec<String> = r.file.speed.iter().map(|r| format!("{:.0}", r.kmh)).collect();
                    format!("{:.0}–{:.0} km/h (rows at {} km/h)", lo * 3.6, hi * 3.6, rows.join(", "))
                }
                None => "none: learning gave no usable speed".into(),
            };
            log.warning(&format!(
                "t = {t} s: V = {:.1} km/h is outside the speeds of the reference ({range}): valid = false, no verdict at such speeds (this is said once)",
                store.real(vr::V) * 3.6
            ));
            self.outside_warned = true;
        }
        if fault_changed {
            let o = &d.out;
            if o.verdict.fault {
                let which = match o.verdict.suspect_axle {
                    3 => "both axles".to_string(),
                    a => format!("axle {a}"),
                };
                log.event(&format!(
                    "t = {t} s: fault raised, suspect {which} (score1 = {:.2}, score2 = {:.2}, score_both = {:.2}, ccc = {:.3})",
                    o.verdict.score1(),
                    o.verdict.score2(),
                    o.verdict.score_both(),
                    o.eval.ccc
                ));
            } else {
                log.event(&format!("t = {t} s: fault cleared"));
            }
        }
    }

    /// The first step: the grid's origin (and its rate when grid_rate = 0). Rare.
    #[cold]
    #[inline(never)]
    fn first_step(&mut self, t: f64, h: f64, log: &Logger) -> Result<(), String> {
        if self.det.is_none() {
            let fs = 1.0 / h;
            let d = self.build(fs).map_err(|e| {
                format!("grid_rate = 0 takes the rate of the first communication step, 1/h = {fs} Hz: {e}")
            })?;
            self.det = Some(d);
        }
        let d = self.det.as_ref().ok_or("no detector")?;
        let g = Grid::new(d.fs, t)?;
        log.event(&self.describe(d, t));
        for r in &self.chosen.remarks {
            log.warning(r);
        }
        self.grid = Some(g);
        Ok(())
    }
}

impl Model for CccDetector {
    fn info() -> &'static ModelInfo {
        &MODEL
    }

    fn new(store: &Store, log: &Logger) -> Result<Self, String> {
        Self::new_in(store, log, None)
    }

    fn new_in(store: &Store, _log: &Logger, resources: Option<&Path>) -> Result<Self, String> {
        let cfg = Config::from_store(store);
        let problems = cfg.validate();
        if !problems.is_empty() {
            return Err(problems.join("; "));
        }
        let grid_rate = store.real(vr::GRID_RATE);
        if grid_rate > 0.0 {
            detector_core::grid::check_rate(grid_rate).map_err(|e| format!("grid_rate: {e}"))?;
        }
        let chosen = choose_reference(store.string(vr::REFERENCE), &cfg, resources)?;
        let mut m = CccDetector { cfg, grid_rate, chosen, det: None, grid: None, outside_warned: false };
        if grid_rate > 0.0 {
            m.det = Some(m.build(grid_rate)?);
        }
        Ok(m)
    }

    fn outputs(&mut self, store: &mut Store) {
        // Every output the model description declares (the XML is the one list).
        for v in MODEL.variables.iter().filter(|v| v.causality == Causality::Output) {
            self.output(store, v.value_reference);
        }
    }

    /// The outputs change only at window evaluations: they are written when read (most
    /// masters read one or two per step), not after every step.
    const LAZY_OUTPUTS: bool = true;

    fn outputs_for(&mut self, store: &mut Store, vrs: &[u32]) -> bool {
        for &v in vrs {
            self.output(store, v);
        }
        false
    }

    fn tune(&mut self, store: &Store, log: &Logger) -> Result<(), String> {
        let next = Config::from_store(store);
        let problems = next.validate();
        if !problems.is_empty() {
            return Err(problems.join("; "));
        }
        if next != self.cfg {
            log.event(&format!(
                "threshold = {}, alarm_windows = {}, bare_limit = {}: applied from the next window",
                next.threshold, next.alarm_windows, next.bare_limit
            ));
        }
        self.cfg = next;
        if let Some(d) = &mut self.det {
            d.cfg = next;
        }
        Ok(())
    }

    fn step(&mut self, store: &Store, t: f64, h: f64, log: &Logger) -> Result<(), String> {
        self.advance(store, t, h, log, false).map(|_| ())
    }

    /// Early return (FMI 3.0): the step stops at the grid sample whose window changes
    /// `fault` or `sensor_fault`, and returns that sample's time: the time of the newest
    /// sample of the window that raised or cleared the alarm (the step's start if it is
    /// the step's first sample, whose left and right values the master then both sees).
    fn step_to_event(&mut self, store: &Store, t: f64, h: f64, log: &Logger) -> Result<Option<f64>, String> {
        self.advance(store, t, h, log, true)
    }

    /// The FMI 3.0 edition's arrays: the relative lags of the correlation curve, the
    /// curve of the latest window, its feature vector (NaN before the first window).
    fn array(&mut self, _store: &Store, v: u32, out: &mut [f64]) -> Result<(), String> {
        use detector_core::variables::array;
        let d = self.det.as_ref();
        match v {
            array::CCC_LAGS => out.iter_mut().enumerate().for_each(|(k, o)| *o = detector_core::ccc::curve_lag(k)),
            array::CCC_CURVE => out.copy_from_slice(d.map_or(&[f64::NAN; array::CCC_CURVE_LEN], |d| &d.curve)),
            array::FEATURES => match d.filter(|d| d.out.windows > 0) {
                Some(d) => out.copy_from_slice(&d.out.features),
                None => out.fill(f64::NAN),
            },
            _ => return Err(format!("value reference {v} is not an array of CccDetector")),
        }
        Ok(())
    }

    /// a1 and a2 may be NaN or infinite: a sensor that reads no number, which the
    /// detector names as a sensor fault (`sensor_fault`) instead of an error of the master.
    const NON_FINITE_INPUTS: &'static [u32] = &[vr::A1, vr::A2];

    fn check_input(vr_: u32, value: &Value) -> Result<(), String> {
        if vr_ == vr::V {
            if let Value::Real(v) = value {
                if *v < 0.0 {
                    return Err(format!("V = {v} m/s: the detector assumes axle 1 leads; V must be >= 0 (V < v_min gives valid = false)"));
                }
            }
        }
        Ok(())
    }

    /// Layout 5: the reference's CRC, the warnings given, the grid, then the detector's
    /// [`SavedState`] field by field (the window on travelled distance, the sensors'
    /// health, the speed error, the gain check's baselines with their correlation
    /// features, the severity, the latest correlation curve, the wheel-line search).
    /// Layouts 4 (the baselines without their correlation features, which stay unknown
    /// until the baselines have been replaced, five windows on) and 3 (CccDetector 3.1.0:
    /// also without the curve, which stays NaN until the next window) are read too.
    /// States of CccDetector 2.x (layouts 0 and 1, windows on the time samples) and 3.0
    /// (layout 2, no severity) carry those versions' GUIDs and are refused before this.
    const STATE_LAYOUT: u8 = 5;

    fn layout_name(layout: u8) -> String {
        match layout {
            0 | 1 => format!("layout {layout} (CccDetector 2.x: windows on the time samples)"),
            2 => "layout 2 (CccDetector 3.0: without the severity estimate)".into(),
            3 => "layout 3 (the window on travelled distance and the severity, field by field)".into(),
            4 => "layout 4 (layout 3 and the latest correlation curve)".into(),
            5 => "layout 5 (layout 4 and the gain check's correlation features)".into(),
            n => format!("layout {n} (of a newer binary)"),
        }
    }

    fn load_layout(&mut self, layout: u8, r: &mut Reader) -> Result<(), String> {
        match layout {
            3..=5 => self.read(r, layout),
            _ => Err(Self::unreadable_layout(layout, &[5, 4, 3])),
        }
    }

    fn save(&self, w: &mut Writer) {
        w.u32(self.chosen.crc);
        w.u8(self.outside_warned as u8);
        match &self.grid {
            None => {
                w.u8(0);
                w.f64(0.0);
                w.f64(0.0);
                w.u64(0);
            }
            Some(g) => {
                w.u8(1);
                w.f64(g.fs);
                w.f64(g.t0);
                w.u64(g.taken);
            }
        }
        match &self.det {
            Some(d) if self.grid.is_some() => {
                w.u8(1);
                write_fields(w, &d.save());
            }
            _ => w.u8(0),
        }
    }

    fn load(&mut self, r: &mut Reader) -> Result<(), String> {
        self.read(r, Self::STATE_LAYOUT)
    }
}

impl CccDetector {
    /// One step from `t` to `t + h` on the grid; with `early`, it stops at the grid
    /// sample whose window changes `fault` or `sensor_fault` and returns its time
    /// ([`Model::step_to_event`]).
    fn advance(&mut self, store: &Store, t: f64, h: f64, log: &Logger, early: bool) -> Result<Option<f64>, String> {
        if self.grid.is_none() {
            self.first_step(t, h, log)?;
        }
        let (Some(d), Some(g)) = (self.det.as_mut(), self.grid.as_mut()) else { return Err("no detector".into()) };
        let n = g.due(t + h);
        if n > MAX_SAMPLES_PER_STEP {
            return Err(format!(
                "a step of h = {h} s covers {n} samples of the {} Hz grid; one fmi2DoStep may cover at most {MAX_SAMPLES_PER_STEP}",
                d.fs
            ));
        }
        let (a1, a2, v) = (store.real(vr::A1), store.real(vr::A2), store.real(vr::V));
        let was_fault = d.out.verdict.fault;
        let was_sensor = d.out.sensor_fault;
        let mut evaluated = false;
        let mut event = None;
        // The first grid sample of a step takes the new inputs; the others hold them.
        let mut taken = n;
        for k in 0..n {
            let now = if k == 0 { d.push(a1, a2, v) } else { d.push_held(a1, a2, v) };
            evaluated |= now;
            if early && now && (d.out.verdict.fault != was_fault || d.out.sensor_fault != was_sensor) {
                // Sample k's grid time, never before the step's start (a sample within
                // the grid's tolerance of it belongs to this step).
                event = Some(g.time(g.taken + k).max(t));
                taken = k + 1;
                break;
            }
        }
        g.take(taken);
        let fault_changed = evaluated && d.out.verdict.fault != was_fault;
        let learning_ended = evaluated && d.learning().is_some_and(|l| l.result.is_some());
        let sensor = evaluated && d.sensor_events_pending();
        let speed = evaluated && d.speed_warning_pending();
        let line = evaluated && d.line_event_pending();
        if fault_changed || learning_ended || sensor || speed || line || (d.out.outside && !self.outside_warned) {
            self.report(store, t, fault_changed, log);
        }
        Ok(event)
    }

    /// Reads a saved state whose detector part `read_state` reads; changes nothing
    /// unless all of it is consistent.
    fn read(&mut self, r: &mut Reader, layout: u8) -> Result<(), String> {
        let crc = r.u32()?;
        if crc != self.chosen.crc {
            return Err(format!(
                "the state was saved with another reference than {} (CRC {crc:08x}, now {:08x}): the file changed, or reference differs",
                self.chosen.name, self.chosen.crc
            ));
        }
        let warned = r.u8()?;
        if warned > 1 {
            return Err(format!("bad warning flags {warned}"));
        }
        let has_grid = r.u8()?;
        let (fs, t0, taken) = (r.finite("grid rate")?, r.finite("grid origin")?, r.u64()?);
        let grid = match has_grid {
            0 => None,
            1 => Some(Grid { taken, ..Grid::new(fs, t0)? }),
            b => return Err(format!("bad grid flag {b}")),
        };
        let det = match r.u8()? {
            0 => {
                if grid.is_some() {
                    return Err("a grid without a detector".into());
                }
                // Before the first step: as built by new_in.
                self.det.take()
            }
            1 => {
                let g = grid.as_ref().ok_or("detector state without a grid")?;
                if self.grid_rate > 0.0 && g.fs != self.grid_rate {
                    return Err(format!("grid rate {} Hz in the state, grid_rate = {} Hz", g.fs, self.grid_rate));
                }
                let mut d = self.build(g.fs)?;
                let st = read_fields(r, layout)?;
                d.load(&st)?;
                if d.pushed() != g.taken {
                    return Err(format!("the grid took {} samples, the detector has {}", g.taken, d.pushed()));
                }
                Some(d)
            }
            b => return Err(format!("bad detector flag {b}")),
        };
        self.det = det;
        self.grid = grid;
        self.outside_warned = warned & 1 != 0;
        Ok(())
    }
}

/// Layout 5: the [`SavedState`] field by field, in its declaration order (layout 4: the
/// gain baselines without their correlation features; layout 3: also without the curve,
/// the last field).
fn write_fields(w: &mut Writer, st: &SavedState) {
    let u64s = |w: &mut Writer, v: &[u64]| {
        w.u32(v.len() as u32);
        for &x in v {
            w.u64(x);
        }
    };
    w.f64s(&st.sums);
    u64s(w, &st.counters);
    w.f64s(&st.resampler);
    w.u32(st.blocks.len() as u32);
    for b in st.blocks.iter().chain([&st.open_block]) {
        w.f64s(&[b.sum, b.min, b.max]);
        w.u64(b.n);
    }
    for sections in st.lowpass.iter().chain(&st.bandpass) {
        w.f64s(sections.as_flattened());
    }
    w.f64(st.v_now);
    w.u64(st.good);
    w.u64(st.n);
    let o = &st.out;
    w.f64s(&o.eval.to_array());
    w.f64s(&o.features);
    w.f64s(&o.verdict.scores);
    w.bool(o.verdict.fault);
    w.i32(o.verdict.suspect_axle);
    w.bool(o.verdict.fault_bare);
    w.bool(o.valid);
    w.u64(o.windows);
    w.f64s(&[o.window_end, o.v_window, o.speed_change]);
    w.bool(o.learning);
    w.bool(o.outside);
    w.bool(o.changing);
    w.i32(o.sensor_fault);
    w.u32(st.alarm.run);
    w.f64s(&st.alarm.sums);
    w.u32(st.alarm.bare_run);
    w.bool(st.learning.is_some());
    if let Some(l) = &st.learning {
        w.bool(l.done);
        for (m, v) in l.bins.bins.iter().zip(&l.bins.speed_sum) {
            w.u64(m.n);
            w.f64(*v);
            w.f64s(&m.mean);
            w.f64s(m.m2.as_flattened());
        }
    }
    w.f64s(&st.health.0);
    u64s(w, &st.health.1);
    w.u64(st.since_fault);
    w.u64(st.scale.n);
    w.f64s(&[st.scale.sum, st.scale.sum2]);
    w.bool(st.scale.warned);
    w.u64(st.gain_scale.n);
    w.f64s(&[st.gain_scale.sum, st.gain_scale.sum2]);
    w.u32(st.bases.len() as u32);
    for b in &st.bases {
        w.f64s(&[b.v, b.ccc, b.ccc_peak, b.rms[0], b.rms[1]]);
        // Not known (a baseline of a layout-4 state): none.
        w.f64s(if b.corr.iter().all(|c| c.is_finite()) { &b.corr } else { &[] });
    }
    w.f64(st.gain_spread.0);
    w.u32(st.gain_spread.1);
    w.u32(st.gain_passes);
    let (sv, e) = (&st.severity, &o.severity);
    w.f64s(&sv.w);
    w.f64(sv.eps);
    w.u64(sv.k);
    w.f64(sv.v0);
    w.f64s(&sv.trend);
    w.f64(sv.t_last);
    w.u32(sv.above);
    w.u32(sv.jumps);
    w.u64(sv.settle);
    for est in [&sv.est, e] {
        w.f64s(&est.degree);
        w.f64s(&est.sd);
        w.f64(est.rate);
    }
    w.f64s(&st.curve);
    w.f64s(&st.wheel_line.0);
    u64s(w, &st.wheel_line.1);
}

/// At most this many values in a counted list of a state (a broken length field must
/// not make the reader allocate gigabytes).
const MAX_LIST: u32 = 1 << 24;

/// Reads what [`write_fields`] wrote (the shape is checked by [`Detector::load`]).
fn read_fields(r: &mut Reader, layout: u8) -> Result<SavedState, String> {
    let count = |r: &mut Reader, what: &str| -> Result<usize, String> {
        let n = r.u32()?;
        if n > MAX_LIST {
            return Err(format!("{what}: {n} values"));
        }
        Ok(n as usize)
    };
    let u64s = |r: &mut Reader, what: &str| -> Result<Vec<u64>, String> {
        let n = count(r, what)?;
        (0..n).map(|_| r.u64().map_err(String::from)).collect()
    };
    let sums = r.f64_vec("window sums")?;
    let counters = u64s(r, "window counters")?;
    let mut resampler = [0.0; 3];
    r.f64s_into(&mut resampler, "resampler")?;
    let nb = count(r, "hop blocks")?;
    let mut blocks = Vec::with_capacity(nb);
    for _ in 0..=nb {
        let mut f = [0.0; 3];
        r.f64s_into(&mut f, "block speed")?;
        blocks.push(BlockSpeed { sum: f[0], min: f[1], max: f[2], n: r.u64()? });
    }
    let open_block = blocks.pop().unwrap_or_default();
    let mut filters: [Vec<[f64; 2]>; 4] = Default::default();
    for sections in filters.iter_mut() {
        let v = r.f64_vec("filter state")?;
        if v.len() % 2 != 0 {
            return Err(format!("filter state: {} values, not two per section", v.len()));
        }
        *sections = v.chunks_exact(2).map(|p| [p[0], p[1]]).collect();
    }
    let [l1, l2, b1, b2] = filters;
    let v_now = r.finite("speed")?;
    let (good, n) = (r.u64()?, r.u64()?);
    let mut e = [0.0; 10];
    r.f64s_into(&mut e, "evaluation")?;
    let eval = detector_core::ccc::Evaluation::from_array(e);
    let mut out = detector_core::Output { eval, ..Default::default() };
    r.f64s_into(&mut out.features, "features")?;
    r.f64s_into(&mut out.verdict.scores, "scores")?;
    out.verdict.fault = r.bool("fault")?;
    out.verdict.suspect_axle = r.i32()?;
    out.verdict.fault_bare = r.bool("fault_bare")?;
    out.valid = r.bool("valid")?;
    out.windows = r.u64()?;
    let mut t = [0.0; 3];
    r.f64s_into(&mut t, "window end and speed")?;
    [out.window_end, out.v_window, out.speed_change] = t;
    out.learning = r.bool("learning")?;
    out.outside = r.bool("outside")?;
    out.changing = r.bool("changing")?;
    out.sensor_fault = r.i32()?;
    if !(0..=3).contains(&out.sensor_fault) {
        return Err(format!("sensor_fault {} out of range", out.sensor_fault));
    }
    let mut alarm = detector_core::verdict::Alarm { run: r.u32()?, ..Default::default() };
    r.f64s_into(&mut alarm.sums, "alarm sums")?;
    alarm.bare_run = r.u32()?;
    let learning = if r.bool("learning phase")? {
        let mut l = LearningState { done: r.bool("learning done")?, ..Default::default() };
        for (m, v) in l.bins.bins.iter_mut().zip(l.bins.speed_sum.iter_mut()) {
            m.n = r.u64()?;
            *v = r.finite("learning bin speed")?;
            r.f64s_into(&mut m.mean, "learning bin mean")?;
            r.f64s_into(m.m2.as_flattened_mut(), "learning bin moments")?;
        }
        Some(l)
    } else {
        None
    };
    let health = (r.f64_vec("sensor health")?, u64s(r, "sensor health counters")?);
    let since_fault = r.u64()?;
    let mut scale = SpeedScale { n: r.u64()?, ..Default::default() };
    let mut f = [0.0; 2];
    r.f64s_into(&mut f, "speed error")?;
    [scale.sum, scale.sum2] = f;
    scale.warned = r.bool("speed warned")?;
    let mut gain_scale = SpeedScale { n: r.u64()?, ..Default::default() };
    r.f64s_into(&mut f, "gain offset")?;
    [gain_scale.sum, gain_scale.sum2] = f;
    let nbase = count(r, "gain baselines")?;
    let mut bases = Vec::with_capacity(nbase.min(64));
    for _ in 0..nbase {
        let mut f = [0.0; 5];
        r.f64s_into(&mut f, "gain baseline")?;
        // Layout 4 and before: the correlation features not known (NaN: the gain check
        // then goes without them until these baselines are replaced).
        let mut corr = [f64::NAN; CORRELATION_FEATURES.len()];
        if layout >= 5 {
            let c = r.f64_vec("gain baseline's correlation")?;
            match c.len() {
                0 => {}
                n if n == corr.len() => corr.copy_from_slice(&c),
                n => return Err(format!("gain baseline's correlation: {n} values, expected {} (or none)", corr.len())),
            }
        }
        bases.push(Base { v: f[0], ccc: f[1], ccc_peak: f[2], rms: [f[3], f[4]], corr });
    }
    let gain_spread = (r.finite("gain scatter")?, r.u32()?);
    let gain_passes = if layout >= 5 { r.u32()? } else { 0 };
    let mut severity = Severity::default();
    r.f64s_into(&mut severity.w, "severity mean")?;
    severity.eps = r.finite("severity speed scale")?;
    severity.k = r.u64()?;
    severity.v0 = r.finite("severity speed")?;
    r.f64s_into(&mut severity.trend, "severity trend")?;
    severity.t_last = r.finite("severity time")?;
    severity.above = r.u32()?;
    severity.jumps = r.u32()?;
    severity.settle = r.u64()?;
    for est in [&mut severity.est, &mut out.severity] {
        r.f64s_into(&mut est.degree, "degrees")?;
        r.f64s_into(&mut est.sd, "degrees' sigma")?;
        est.rate = r.finite("degree rate")?;
    }
    // The curve may hold NaN (no window yet): read as numbers, not as finite values.
    let curve = if layout >= 4 {
        let n = count(r, "correlation curve")?;
        let mut c = vec![0.0; n];
        for x in c.iter_mut() {
            *x = r.f64()?;
        }
        c
    } else {
        Vec::new()
    };
    let wheel_line = if layout >= 4 {
        (r.f64_vec("wheel-line search")?, u64s(r, "wheel-line counters")?)
    } else {
        (Vec::new(), Vec::new())
    };
    Ok(SavedState {
        sums,
        counters,
        resampler,
        blocks,
        open_block,
        lowpass: [l1, l2],
        bandpass: [b1, b2],
        v_now,
        good,
        n,
        out,
        alarm,
        learning,
        health,
        since_fault,
        scale,
        gain_scale,
        bases,
        gain_spread,
        gain_passes,
        severity,
        curve,
        wheel_line,
    })
}

fmi2_slave::export_fmi2!(crate::CccDetector);
// The FMI 3.0 edition, from the same binary (`bogie pack` writes its model description).
fmi2_slave::export_fmi3!(crate::CccDetector);
