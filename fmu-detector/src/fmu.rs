//! CccDetector as an FMI model: parameters from the store, one sample of the inputs
//! per communication step into the [`Detector`], its outputs back into the store.
//! All FMI mechanics live in `fmi2-slave`.
//!
//! Sampling: the detector takes a1, a2, V once per `fmi2DoStep` (the values set for
//! the step's start time). Its sample rate is 1/h of the first step; a step of another
//! size later restarts the detector at the new rate (logged as a warning: the windows
//! restart, `windows` keeps counting), so the signals are never silently mis-sampled.

use crate::detector::{Config, Detector};
use crate::variables::{vr, MODEL};
use fmi2_slave::{Logger, Model, ModelInfo, Reader, Store, Value, Writer};
use model_description::Causality;

/// Relative tolerance on the communication step size before it counts as changed.
pub const STEP_TOLERANCE: f64 = 1e-9;

/// The detector parameters of the store.
pub fn config_of(store: &Store) -> Config {
    Config {
        wheelbase: store.real(vr::WHEELBASE),
        window: store.real(vr::WINDOW),
        update_interval: store.real(vr::UPDATE_INTERVAL),
        lambda_min: store.real(vr::LAMBDA_MIN),
        lambda_max: store.real(vr::LAMBDA_MAX),
        filter: store.boolean(vr::FILTER),
        filter_order: store.integer(vr::FILTER_ORDER).max(0) as usize,
        threshold: store.real(vr::THRESHOLD),
        alarm_windows: store.integer(vr::ALARM_WINDOWS).max(0) as u32,
        v_min: store.real(vr::V_MIN),
        bare_limit: store.real(vr::BARE_LIMIT),
        wheel_diameter: store.real(vr::WHEEL_DIAMETER),
        sum_rate: store.real(vr::SUM_RATE),
    }
}

#[derive(Clone)]
pub struct CccDetector {
    cfg: Config,
    /// `None` until the first step fixes the sample rate.
    det: Option<Detector>,
    /// The communication step the sample rate came from, s.
    h: f64,
    /// A band-pass problem was reported (reported once until it clears).
    design_warned: bool,
    /// The aliasing of the decimated sums at a high speed was reported (once).
    alias_warned: bool,
}

impl CccDetector {
    pub fn detector(&self) -> Option<&Detector> {
        self.det.as_ref()
    }

    /// Writes output `v` into the store (nothing for other value references). Before
    /// the first step (no detector yet) the outputs keep their start values, except
    /// `valid` = false and `sample_rate` = 0.
    #[inline]
    fn output(&self, store: &mut Store, v: u32) {
        if v == vr::SAMPLE_RATE {
            store.set_real(v, if self.h > 0.0 { 1.0 / self.h } else { 0.0 });
            return;
        }
        let Some(d) = &self.det else {
            if v == vr::VALID {
                store.set_boolean(v, false);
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
            vr::SCORE1 => store.set_real(v, o.verdict.score1),
            vr::SCORE2 => store.set_real(v, o.verdict.score2),
            vr::FAULT_BARE => store.set_boolean(v, o.verdict.fault_bare),
            _ => {}
        }
    }

    fn start(&mut self, h: f64, log: &Logger) -> Result<(), String> {
        let fs = 1.0 / h;
        let mut d = Detector::new(self.cfg, fs).map_err(|e| format!("at the sample rate 1/h = {fs} Hz: {e}"))?;
        if let Some(old) = &self.det {
            d.out.windows = old.out.windows;
        }
        let (n, k, m) = d.sizes();
        let (dec, terms) = d.decimation();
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
        let reference = match d.reference_at(self.cfg.v_min) {
            Some(_) => "built-in healthy reference",
            None => "no healthy reference for this filter setting: score1 = score2 = 0, fault never raised",
        };
        log.event(&format!(
            "sample rate {fs} Hz (1/h of the communication step h = {h} s): window {n} samples, lags 0..={k} samples, a window every {m} samples, {sums}; filter {}; {reference}",
            if self.cfg.filter { format!("on (Butterworth band-pass, {} sections, tracking V{})", self.cfg.filter_order, if self.cfg.wheel_diameter > 0.0 { format!(", notch at V/(pi {} m)", self.cfg.wheel_diameter) } else { String::new() }) } else { "off".into() }
        ));
        self.det = Some(d);
        self.h = h;
        Ok(())
    }

    /// The first step (the sample rate follows from h), or a step of another size (the
    /// detector restarts at the new rate). Rare: out of the per-step path.
    #[cold]
    #[inline(never)]
    fn restart(&mut self, t: f64, h: f64, log: &Logger) -> Result<(), String> {
        if self.det.is_none() {
            return self.start(h, log);
        }
        let old = self.h;
        let mut next = self.clone();
        next.start(h, log)?;
        log.warning(&format!(
            "fmi2DoStep at t = {t} s: the communication step changed from {old} s to {h} s; the detector samples its inputs once per step, so it restarted at {} Hz (windows restart: valid = false until a new window is full)",
            1.0 / h
        ));
        *self = next;
        Ok(())
    }

    /// The log messages of a step: a band-pass problem (once until it clears), the
    /// aliasing warning (once), the fault raised or cleared (`fault_changed`). Rare:
    /// out of the per-step path.
    #[cold]
    #[inline(never)]
    fn report(&mut self, store: &Store, t: f64, fault_changed: bool, log: &Logger) {
        let Some(d) = &self.det else { return };
        match (&d.design_error, self.design_warned) {
            (Some(e), false) => {
                log.warning(&format!("t = {t} s: band-pass unusable at V = {} m/s ({e}): windows are not valid", store.real(vr::V)));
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
                1.0 / (self.h * dec as f64)
            ));
            self.alias_warned = true;
        }
        if fault_changed {
            let o = &d.out;
            if o.verdict.fault {
                log.event(&format!(
                    "t = {t} s: fault raised, suspect axle {} (score1 = {:.2}, score2 = {:.2}, ccc = {:.3})",
                    o.verdict.suspect_axle, o.verdict.score1, o.verdict.score2, o.eval.ccc
                ));
            } else {
                log.event(&format!("t = {t} s: fault cleared"));
            }
        }
    }
}

impl Model for CccDetector {
    fn info() -> &'static ModelInfo {
        &MODEL
    }

    fn new(store: &Store, _log: &Logger) -> Result<Self, String> {
        let cfg = config_of(store);
        let problems = cfg.validate();
        if !problems.is_empty() {
            return Err(problems.join("; "));
        }
        Ok(CccDetector { cfg, det: None, h: 0.0, design_warned: false, alias_warned: false })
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
        let next = config_of(store);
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
        if self.det.is_none() || (h - self.h).abs() > STEP_TOLERANCE * self.h {
            self.restart(t, h, log)?;
        }
        let d = self.det.as_mut().ok_or("no detector")?;
        let was_fault = d.out.verdict.fault;
        let evaluated = d.push(store.real(vr::A1), store.real(vr::A2), store.real(vr::V));
        let fault_changed = evaluated && d.out.verdict.fault != was_fault;
        if fault_changed || d.design_error.is_some() != self.design_warned || (d.aliasing && !self.alias_warned) {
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

    fn save(&self, w: &mut Writer) {
        w.f64(self.h);
        w.u8(self.design_warned as u8 | (self.alias_warned as u8) << 1);
        match &self.det {
            None => w.u8(0),
            Some(d) => {
                w.u8(1);
                let mut f = Vec::new();
                let mut u = Vec::new();
                d.save(&mut f, &mut u);
                w.f64s(&f);
                w.u32(u.len() as u32);
                for x in u {
                    w.u64(x);
                }
            }
        }
    }

    fn load(&mut self, r: &mut Reader) -> Result<(), String> {
        let h = r.finite("sampling step")?;
        let warned = r.u8()?;
        if warned > 3 {
            return Err(format!("bad warning flags {warned}"));
        }
        match r.u8()? {
            0 => {
                self.det = None;
                self.h = 0.0;
            }
            1 => {
                if !(h > 0.0) {
                    return Err("detector state without a sampling step".into());
                }
                let mut d = Detector::new(self.cfg, 1.0 / h)?;
                let n = r.u32()? as usize;
                if n > 100_000_000 {
                    return Err("detector state too large".into());
                }
                let mut f = vec![0.0; n];
                for x in f.iter_mut() {
                    *x = r.finite("detector state")?;
                }
                let m = r.u32()? as usize;
                if m > 64 {
                    return Err("detector counters: too many".into());
                }
                let mut u = vec![0u64; m];
                for x in u.iter_mut() {
                    *x = r.u64()?;
                }
                d.load(&f, &u)?;
                self.det = Some(d);
                self.h = h;
            }
            b => return Err(format!("bad detector flag {b}")),
        }
        self.design_warned = warned & 1 != 0;
        self.alias_warned = warned & 2 != 0;
        Ok(())
    }
}
