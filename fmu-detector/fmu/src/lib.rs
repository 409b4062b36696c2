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

use detector_core::grid::{Grid, MAX_SAMPLES_PER_STEP};
use detector_core::reference::{Reference, Source, SHIPPED, SHIPPED_FILTER_OFF};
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
    /// Reported once (until they clear, for the band-pass).
    design_warned: bool,
    alias_warned: bool,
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
        let (dec, terms) = d.decimation();
        let fs = d.fs;
        let sums = if dec > 1 {
            format!(
                "products every {dec} samples ({} Hz, sum_rate = {} Hz): {terms} per window sum, alias-free below V = {:.1} m/s",
                fs / dec as f64,
                self.cfg.sum_rate,
                d.alias_speed()
            )
        } else {
            format!("products at every sample: {terms} per window sum")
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
            "grid of {fs} Hz from t = {t} s ({}): window {n} samples, lags 0..={k} samples, a window every {m} samples, {sums}; filter {}; {reference}",
            if self.grid_rate > 0.0 { "grid_rate" } else { "1/h of the first step" },
            if self.cfg.filter {
                format!(
                    "on (Butterworth band-pass, {} sections, tracking V{})",
                    self.cfg.filter_order,
                    if self.cfg.wheel_diameter > 0.0 { format!(", notch at V/(pi {} m)", self.cfg.wheel_diameter) } else { String::new() }
                )
            } else {
                "off".into()
            }
        )
    }

    /// The log messages of a step: a band-pass problem (once until it clears), the
    /// aliasing warning (once), a speed outside the reference (once), the end of
    /// learning, the fault raised or cleared. Rare: out of the per-step path.
    #[cold]
    #[inline(never)]
    fn report(&mut self, store: &Store, t: f64, fault_changed: bool, log: &Logger) {
        let Some(d) = &mut self.det else { return };
        match (&d.design_error, self.design_warned) {
            (Some(e), false) => {
                log.warning(&format!(
                    "t = {t} s: band-pass unusable at V = {} m/s ({e}): windows are not valid",
                    store.real(vr::V)
                ));
                self.design_warned = true;
            }
            (None, true) => self.design_warned = false,
            _ => {}
        }
        if d.aliasing && !self.alias_warned {
            let (dec, _) = d.decimation();
            log.warning(&format!(
                "t = {t} s: V = {} m/s reaches {:.1} m/s, where the band-passed products (up to 2·V/lambda_min = {:.1} Hz) alias in window sums taken every {dec} samples ({:.1} Hz): CCC values may be biased; raise sum_rate (or set it to 0) for such speeds",
                store.real(vr::V),
                d.alias_speed(),
                2.0 * store.real(vr::V) / self.cfg.lambda_min,
                d.fs / dec as f64
            ));
            self.alias_warned = true;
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
        let mut m = CccDetector {
            cfg,
            grid_rate,
            chosen,
            det: None,
            grid: None,
            design_warned: false,
            alias_warned: false,
            outside_warned: false,
        };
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
        g.take(n);
        let (a1, a2, v) = (store.real(vr::A1), store.real(vr::A2), store.real(vr::V));
        let was_fault = d.out.verdict.fault;
        let mut evaluated = false;
        for _ in 0..n {
            evaluated |= d.push(a1, a2, v);
        }
        let fault_changed = evaluated && d.out.verdict.fault != was_fault;
        let learning_ended = evaluated && d.learning().is_some_and(|l| l.result.is_some());
        if fault_changed
            || learning_ended
            || d.design_error.is_some() != self.design_warned
            || (d.aliasing && !self.alias_warned)
            || (d.out.outside && !self.outside_warned)
        {
            self.report(store, t, fault_changed, log);
        }
        Ok(())
    }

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

    /// Layout 1: the reference's CRC, the warnings given, the grid, then the detector's
    /// [`SavedState`] field by field.
    const STATE_LAYOUT: u8 = 1;

    fn layout_name(layout: u8) -> String {
        match layout {
            0 => "layout 0 (the detector's numbers and counters as two positional arrays)".into(),
            1 => "layout 1 (the detector's state field by field)".into(),
            n => format!("layout {n} (of a newer binary)"),
        }
    }

    /// Layout 0 (every state saved before the version byte) differs from layout 1 in
    /// the detector's part only, which it holds as two arrays in a fixed order.
    fn load_layout(&mut self, layout: u8, r: &mut Reader) -> Result<(), String> {
        match layout {
            0 => self.read(r, read_arrays),
            1 => self.read(r, read_fields),
            _ => Err(Self::unreadable_layout(layout, &[1, 0])),
        }
    }

    fn save(&self, w: &mut Writer) {
        w.u32(self.chosen.crc);
        w.u8(self.design_warned as u8 | (self.alias_warned as u8) << 1 | (self.outside_warned as u8) << 2);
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
        self.read(r, read_fields)
    }
}

/// How a layout holds the detector's [`SavedState`] (read for a detector of the
/// state's configuration, which checks its shape).
type ReadState = fn(&mut Reader, &Detector) -> Result<SavedState, String>;

impl CccDetector {
    /// Reads a saved state whose detector part `read_state` reads; changes nothing
    /// unless all of it is consistent.
    fn read(&mut self, r: &mut Reader, read_state: ReadState) -> Result<(), String> {
        let crc = r.u32()?;
        if crc != self.chosen.crc {
            return Err(format!(
                "the state was saved with another reference than {} (CRC {crc:08x}, now {:08x}): the file changed, or reference differs",
                self.chosen.name, self.chosen.crc
            ));
        }
        let warned = r.u8()?;
        if warned > 7 {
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
                let st = read_state(r, &d)?;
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
        self.design_warned = warned & 1 != 0;
        self.alias_warned = warned & 2 != 0;
        self.outside_warned = warned & 4 != 0;
        Ok(())
    }
}

/// Layout 1: the [`SavedState`] field by field, in its declaration order.
fn write_fields(w: &mut Writer, st: &SavedState) {
    w.f64s(&st.sums);
    w.u64(st.sums_pushed);
    for sections in &st.bandpass {
        w.f64s(sections.as_flattened());
    }
    w.f64(st.v_design);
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
    w.f64(o.window_end);
    w.bool(o.learning);
    w.bool(o.outside);
    w.u32(st.alarm.run);
    w.f64s(&st.alarm.sums);
    w.u32(st.alarm.bare_run);
    w.bool(st.design_failed);
    w.bool(st.aliasing);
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
}

/// Reads what [`write_fields`] wrote (the shape is checked by [`Detector::load`]).
fn read_fields(r: &mut Reader, _: &Detector) -> Result<SavedState, String> {
    let sums = r.f64_vec("window sums")?;
    let sums_pushed = r.u64()?;
    let mut bandpass: [Vec<[f64; 2]>; 2] = Default::default();
    for sections in bandpass.iter_mut() {
        let v = r.f64_vec("band-pass state")?;
        if v.len() % 2 != 0 {
            return Err(format!("band-pass state: {} values, not two per section", v.len()));
        }
        *sections = v.chunks_exact(2).map(|p| [p[0], p[1]]).collect();
    }
    let (v_design, v_now) = (r.finite("band-pass speed")?, r.finite("speed")?);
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
    out.window_end = r.finite("window end")?;
    out.learning = r.bool("learning")?;
    out.outside = r.bool("outside")?;
    let mut alarm = detector_core::verdict::Alarm { run: r.u32()?, ..Default::default() };
    r.f64s_into(&mut alarm.sums, "alarm sums")?;
    alarm.bare_run = r.u32()?;
    let (design_failed, aliasing) = (r.bool("design failed")?, r.bool("aliasing")?);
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
    Ok(SavedState {
        sums,
        sums_pushed,
        bandpass,
        v_design,
        v_now,
        good,
        n,
        out,
        alarm,
        design_failed,
        aliasing,
        learning,
    })
}

/// Layout 0: the detector's numbers (every one finite) and counters as two arrays.
fn read_arrays(r: &mut Reader, d: &Detector) -> Result<SavedState, String> {
    let f = r.f64_vec("detector state")?;
    let m = r.u32()? as usize;
    if m > 256 {
        return Err("detector counters: too many".into());
    }
    let u = (0..m).map(|_| r.u64()).collect::<Result<Vec<u64>, _>>()?;
    d.state_from_arrays(&f, &u)
}

fmi2_slave::export_fmi2!(crate::CccDetector);
