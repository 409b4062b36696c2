//! The hostile caller for the FMI 3.0 editions (`<FMU folder>/fmi3/*.fmu`): each
//! archive unzipped, its `binaries/x86_64-linux/<id>.so` loaded, and driven through
//! the FMI 3.0 Co-Simulation C API from what its own (FMI 3.0) model description
//! declares, read here independently of the project's generator.
//!
//! - [`named`]: the named cases (calls out of order, NULL and mismatched arguments,
//!   values outside their range or not numbers, `time`, types with no variables, the
//!   capabilities the FMUs lack, states damaged or of the FMI 2.0 edition), each with
//!   its status and logged message;
//! - [`fuzz`]: random call sequences over the FMI 3.0 functions.
//!
//! Checked after every call: the status is an `fmi3Status` (0–4); `fmi3Error` and
//! `fmi3Fatal` come with a logged message of that severity; after an OK
//! `fmi3GetFloat64` of outputs every value is finite; the process survives.

use crate::fmu::{Msg, Recorder, ERROR, OK};
use crate::rng::Rng;
use std::ffi::{c_char, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

pub type Inst3 = *mut c_void;
pub type Status = i32;
type Vr = u32;
/// `fmi3Boolean` is C's `bool`; passed and read as a byte.
type B = u8;
type Log3 = unsafe extern "C" fn(*mut c_void, Status, *const c_char, *const c_char);

macro_rules! api3 {
    ($($field:ident : $sym:literal : fn($($arg:ty),*) $(-> $ret:ty)?;)*) => {
        /// The FMI 3.0 functions the suite calls, of one loaded binary.
        #[derive(Clone, Copy)]
        pub struct Api3 { $(pub $field: unsafe extern "C" fn($($arg),*) $(-> $ret)?,)* }
        impl Api3 {
            /// # Safety
            /// `lib` is an FMI 3.0 binary: each symbol is the function of the
            /// standard's signature (the type it is loaded as).
            unsafe fn load(lib: &libloading::Library) -> Result<Api3, String> {
                // SAFETY: each symbol is read as the FMI 3.0 signature of its name
                // (this function's contract); the pointers are used only while `lib`
                // is loaded (`Fmu3` keeps it).
                Ok(Api3 { $($field: unsafe { *lib.get::<unsafe extern "C" fn($($arg),*) $(-> $ret)?>(concat!($sym, "\0").as_bytes())
                    .map_err(|e| format!("{}: {e}", $sym))? },)* })
            }
        }
    };
}

api3! {
    get_version: "fmi3GetVersion": fn() -> *const c_char;
    set_debug_logging: "fmi3SetDebugLogging": fn(Inst3, B, usize, *const *const c_char) -> Status;
    instantiate_cs: "fmi3InstantiateCoSimulation": fn(*const c_char, *const c_char, *const c_char, B, B, B, B, *const Vr, usize, *mut c_void, Option<Log3>, *const c_void) -> Inst3;
    instantiate_me: "fmi3InstantiateModelExchange": fn(*const c_char, *const c_char, *const c_char, B, B, *mut c_void, Option<Log3>) -> Inst3;
    free_instance: "fmi3FreeInstance": fn(Inst3);
    enter_init: "fmi3EnterInitializationMode": fn(Inst3, B, f64, f64, B, f64) -> Status;
    exit_init: "fmi3ExitInitializationMode": fn(Inst3) -> Status;
    enter_event_mode: "fmi3EnterEventMode": fn(Inst3) -> Status;
    terminate: "fmi3Terminate": fn(Inst3) -> Status;
    reset: "fmi3Reset": fn(Inst3) -> Status;
    get_float64: "fmi3GetFloat64": fn(Inst3, *const Vr, usize, *mut f64, usize) -> Status;
    set_float64: "fmi3SetFloat64": fn(Inst3, *const Vr, usize, *const f64, usize) -> Status;
    get_int32: "fmi3GetInt32": fn(Inst3, *const Vr, usize, *mut i32, usize) -> Status;
    set_int32: "fmi3SetInt32": fn(Inst3, *const Vr, usize, *const i32, usize) -> Status;
    get_int64: "fmi3GetInt64": fn(Inst3, *const Vr, usize, *mut i64, usize) -> Status;
    get_boolean: "fmi3GetBoolean": fn(Inst3, *const Vr, usize, *mut B, usize) -> Status;
    set_boolean: "fmi3SetBoolean": fn(Inst3, *const Vr, usize, *const B, usize) -> Status;
    get_string: "fmi3GetString": fn(Inst3, *const Vr, usize, *mut *const c_char, usize) -> Status;
    set_string: "fmi3SetString": fn(Inst3, *const Vr, usize, *const *const c_char, usize) -> Status;
    get_fmu_state: "fmi3GetFMUState": fn(Inst3, *mut *mut c_void) -> Status;
    set_fmu_state: "fmi3SetFMUState": fn(Inst3, *mut c_void) -> Status;
    free_fmu_state: "fmi3FreeFMUState": fn(Inst3, *mut *mut c_void) -> Status;
    serialized_size: "fmi3SerializedFMUStateSize": fn(Inst3, *mut c_void, *mut usize) -> Status;
    serialize: "fmi3SerializeFMUState": fn(Inst3, *mut c_void, *mut u8, usize) -> Status;
    deserialize: "fmi3DeserializeFMUState": fn(Inst3, *const u8, usize, *mut *mut c_void) -> Status;
    do_step: "fmi3DoStep": fn(Inst3, f64, f64, B, *mut B, *mut B, *mut B, *mut f64) -> Status;
    set_time: "fmi3SetTime": fn(Inst3, f64) -> Status;
    get_directional_derivative: "fmi3GetDirectionalDerivative": fn(Inst3, *const Vr, usize, *const Vr, usize, *const f64, usize, *mut f64, usize) -> Status;
    // Model Exchange (every binary exports them; one without it refuses them).
    set_continuous_states: "fmi3SetContinuousStates": fn(Inst3, *const f64, usize) -> Status;
    get_continuous_states: "fmi3GetContinuousStates": fn(Inst3, *mut f64, usize) -> Status;
    get_derivatives: "fmi3GetContinuousStateDerivatives": fn(Inst3, *mut f64, usize) -> Status;
    get_nominals: "fmi3GetNominalsOfContinuousStates": fn(Inst3, *mut f64, usize) -> Status;
    get_event_indicators: "fmi3GetEventIndicators": fn(Inst3, *mut f64, usize) -> Status;
    number_of_states: "fmi3GetNumberOfContinuousStates": fn(Inst3, *mut usize) -> Status;
    number_of_event_indicators: "fmi3GetNumberOfEventIndicators": fn(Inst3, *mut usize) -> Status;
    enter_continuous_time_mode: "fmi3EnterContinuousTimeMode": fn(Inst3) -> Status;
    update_discrete_states: "fmi3UpdateDiscreteStates": fn(Inst3, *mut B, *mut B, *mut B, *mut B, *mut B, *mut f64) -> Status;
    completed_integrator_step: "fmi3CompletedIntegratorStep": fn(Inst3, B, *mut B, *mut B) -> Status;
}

/// What the suite reads of an FMI 3.0 model description: the scalar variables of the
/// four types, and the `time` variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ty3 {
    Float64,
    Int32,
    Boolean,
    String,
}

#[derive(Debug, Clone)]
pub struct Var3 {
    pub name: String,
    pub vr: u32,
    pub ty: Ty3,
    pub causality: String,
    pub variability: String,
    pub start: Option<String>,
    pub min: Option<f64>,
    pub max: Option<f64>,
}

pub struct Fmu3 {
    pub name: String,
    pub token: CString,
    pub resources: CString,
    pub api: Api3,
    pub vars: Vec<Var3>,
    /// The Float64 arrays: value reference and length.
    pub arrays: Vec<(u32, usize)>,
    pub time_vr: u32,
    /// Whether the description has `<ModelExchange>`.
    pub me: bool,
    /// The continuous states' value references, in the order of
    /// `<ContinuousStateDerivative>` (each derivative's `derivative` attribute), and
    /// their derivatives'.
    pub states: Vec<u32>,
    pub derivatives: Vec<u32>,
    _lib: libloading::Library,
    _dir: tempfile::TempDir,
}

// SAFETY: the library handle and the function pointers stay valid while the `Fmu3`
// lives; FMI 3.0 lets any thread call them (one call at a time per instance, which
// the suite keeps: an instance lives in one thread).
unsafe impl Send for Fmu3 {}
// SAFETY: as for Send: shared, an `Fmu3` is only read.
unsafe impl Sync for Fmu3 {}

/// What [`parse`] reads besides the variables: Model Exchange, the states and derivatives.
struct MeParsed {
    me: bool,
    states: Vec<u32>,
    derivatives: Vec<u32>,
}

type Parsed = (String, String, String, Vec<Var3>, Vec<(u32, usize)>, u32, MeParsed);

fn parse(xml: &str) -> Result<Parsed, String> {
    let doc = roxmltree::Document::parse(xml).map_err(|e| e.to_string())?;
    let root = doc.root_element();
    if root.attribute("fmiVersion") != Some("3.0") {
        return Err("not an FMI 3.0 model description".into());
    }
    let token = root.attribute("instantiationToken").ok_or("no instantiationToken")?.to_string();
    let id = root
        .children()
        .find(|n| n.has_tag_name("CoSimulation"))
        .and_then(|c| c.attribute("modelIdentifier"))
        .ok_or("no CoSimulation modelIdentifier")?
        .to_string();
    let mv = root.children().find(|n| n.has_tag_name("ModelVariables")).ok_or("no ModelVariables")?;
    let (mut vars, mut arrays, mut time_vr) = (Vec::new(), Vec::new(), None);
    for v in mv.children().filter(|n| n.is_element()) {
        let vr: u32 = v.attribute("valueReference").and_then(|s| s.parse().ok()).ok_or("a variable without vr")?;
        if v.attribute("causality") == Some("independent") {
            time_vr = Some(vr);
            continue;
        }
        if v.children().any(|c| c.has_tag_name("Dimension")) {
            // An array: read by the named cases (its length counts in nValues), not by
            // the scalar calls.
            let len = v
                .children()
                .find(|c| c.has_tag_name("Dimension"))
                .and_then(|d| d.attribute("start"))
                .and_then(|n| n.parse().ok())
                .ok_or("an array without a fixed <Dimension start>")?;
            arrays.push((vr, len));
            continue;
        }
        let ty = match v.tag_name().name() {
            "Float64" => Ty3::Float64,
            "Int32" => Ty3::Int32,
            "Boolean" => Ty3::Boolean,
            "String" => Ty3::String,
            other => return Err(format!("a variable of type {other}")),
        };
        let start = match ty {
            Ty3::String => v.children().find(|c| c.has_tag_name("Start")).and_then(|s| s.attribute("value")),
            _ => v.attribute("start"),
        };
        vars.push(Var3 {
            name: v.attribute("name").unwrap_or_default().to_string(),
            vr,
            ty,
            causality: v.attribute("causality").unwrap_or("local").to_string(),
            variability: v.attribute("variability").unwrap_or("").to_string(),
            start: start.map(str::to_string),
            min: v.attribute("min").and_then(|s| s.parse().ok()),
            max: v.attribute("max").and_then(|s| s.parse().ok()),
        });
    }
    let name = root.attribute("modelName").unwrap_or_default().to_string();
    let me = root.children().any(|n| n.has_tag_name("ModelExchange"));
    let derivative_of: std::collections::HashMap<u32, u32> = mv
        .children()
        .filter(|n| n.is_element())
        .filter_map(|v| {
            let vr = v.attribute("valueReference")?.parse().ok()?;
            Some((vr, v.attribute("derivative")?.parse().ok()?))
        })
        .collect();
    let derivatives: Vec<u32> = root
        .children()
        .filter(|n| n.has_tag_name("ModelStructure"))
        .flat_map(|n| n.children())
        .filter(|n| n.has_tag_name("ContinuousStateDerivative"))
        .filter_map(|n| n.attribute("valueReference")?.parse().ok())
        .collect();
    let states = derivatives
        .iter()
        .map(|d| derivative_of.get(d).copied().ok_or(format!("derivative {d} names no state")))
        .collect::<Result<Vec<u32>, String>>()?;
    let me = MeParsed { me, states, derivatives };
    Ok((name, token, id, vars, arrays, time_vr.ok_or("no independent variable")?, me))
}

/// Unzips `fmu` and loads its x86_64-linux binary.
pub fn load(fmu: &Path) -> Result<Fmu3, String> {
    let dir = tempfile::Builder::new().prefix("hostile-fmi3-").tempdir().map_err(|e| e.to_string())?;
    let f = std::fs::File::open(fmu).map_err(|e| format!("{}: {e}", fmu.display()))?;
    zip::ZipArchive::new(f).and_then(|mut z| z.extract(dir.path())).map_err(|e| format!("{}: {e}", fmu.display()))?;
    let xml = std::fs::read_to_string(dir.path().join("modelDescription.xml")).map_err(|e| e.to_string())?;
    let (name, token, id, vars, arrays, time_vr, me) = parse(&xml).map_err(|e| format!("{}: {e}", fmu.display()))?;
    let so = dir.path().join("binaries/x86_64-linux").join(format!("{id}.so"));
    // SAFETY: loading the FMU's own binary runs its initialisers, which an FMU under
    // test is trusted to have (the suite tests its C API, not its loader).
    let lib = unsafe { libloading::Library::new(&so) }.map_err(|e| format!("{}: {e}", so.display()))?;
    // SAFETY: an FMI 3.0 binary exports these functions with the standard's signatures.
    let api = unsafe { Api3::load(&lib) }?;
    let res = format!("{}/resources/", dir.path().display());
    Ok(Fmu3 {
        name,
        token: CString::new(token).map_err(|e| e.to_string())?,
        resources: CString::new(res).map_err(|e| e.to_string())?,
        api,
        vars,
        arrays,
        time_vr,
        me: me.me,
        states: me.states,
        derivatives: me.derivatives,
        _lib: lib,
        _dir: dir,
    })
}

/// Every `*.fmu` of `<FMU folder>/fmi3`, loaded, sorted by name.
pub fn discover() -> Vec<Arc<Fmu3>> {
    let dir: PathBuf = crate::fmu::fmu_dir().join("fmi3");
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map(|r| {
            r.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "fmu")).collect()
        })
        .unwrap_or_default();
    paths.sort();
    paths.iter().map(|p| Arc::new(load(p).unwrap_or_else(|e| panic!("cannot load {}: {e}", p.display())))).collect()
}

/// The FMU's fmi3LogMessageCallback.
///
/// # Safety
/// `env` is a `*const Recorder` that outlives the instance; `category` and `message`
/// are NULL or NUL-terminated (the FMU's promise under FMI 3.0).
pub unsafe extern "C" fn record3(env: *mut c_void, status: Status, category: *const c_char, message: *const c_char) {
    if env.is_null() {
        return;
    }
    // SAFETY: a non-NULL `env` is the `Recorder` an `I3` keeps alive for the instance.
    let rec = unsafe { &*(env as *const Recorder) };
    let text = |p: *const c_char| {
        if p.is_null() {
            String::new()
        } else {
            // SAFETY: NUL-terminated and alive during the call (this function's contract).
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    };
    rec.count.fetch_add(1, Ordering::Relaxed);
    if status >= ERROR {
        rec.errors.fetch_add(1, Ordering::Relaxed);
    }
    if status >= crate::fmu::WARNING {
        rec.notable.fetch_add(1, Ordering::Relaxed);
    }
    let mut m = rec.msgs.lock().unwrap();
    if !rec.keep_all {
        m.clear();
    }
    m.push(Msg { status, category: text(category), text: text(message) });
}

/// An FMI 3.0 instance with its recorder; freed on drop.
pub struct I3 {
    pub f: Arc<Fmu3>,
    pub c: Inst3,
    pub rec: Box<Recorder>,
}

impl Drop for I3 {
    fn drop(&mut self) {
        // SAFETY: `c` is this instance's, from fmi3InstantiateCoSimulation, freed once.
        unsafe { (self.f.api.free_instance)(self.c) }
    }
}

impl Fmu3 {
    /// A valid instance (early return allowed or not); `None` if refused.
    pub fn instantiate(self: &Arc<Self>, early: bool) -> Option<I3> {
        let rec = Box::new(Recorder { keep_all: true, ..Default::default() });
        let env = &*rec as *const Recorder as *mut c_void;
        // SAFETY: valid NUL-terminated strings; the recorder outlives the instance
        // (the `I3` owns both and frees the instance first, in its drop).
        let c = unsafe {
            (self.api.instantiate_cs)(
                c"hostile".as_ptr(),
                self.token.as_ptr(),
                self.resources.as_ptr(),
                0,
                0,
                0,
                early as B,
                std::ptr::null(),
                0,
                env,
                Some(record3),
                std::ptr::null(),
            )
        };
        (!c.is_null()).then(|| I3 { f: self.clone(), c, rec })
    }

    /// A valid Model Exchange instance; `None` if refused.
    pub fn instantiate_me(self: &Arc<Self>) -> Option<I3> {
        let rec = Box::new(Recorder { keep_all: true, ..Default::default() });
        let env = &*rec as *const Recorder as *mut c_void;
        // SAFETY: valid NUL-terminated strings; the recorder outlives the instance
        // (the `I3` owns both and frees the instance first, in its drop).
        let c = unsafe {
            (self.api.instantiate_me)(
                c"hostile-me".as_ptr(),
                self.token.as_ptr(),
                self.resources.as_ptr(),
                0,
                0,
                env,
                Some(record3),
            )
        };
        (!c.is_null()).then(|| I3 { f: self.clone(), c, rec })
    }

    pub fn vars_of(&self, ty: Ty3) -> Vec<&Var3> {
        self.vars.iter().filter(|v| v.ty == ty).collect()
    }
}

impl I3 {
    /// fmi3EnterInitializationMode at 0, fmi3ExitInitializationMode.
    pub fn init(&self) -> Status {
        // SAFETY: a live instance.
        let s = unsafe { (self.f.api.enter_init)(self.c, 0, 0.0, 0.0, 0, 0.0) };
        if s != OK {
            return s;
        }
        // SAFETY: a live instance.
        unsafe { (self.f.api.exit_init)(self.c) }
    }

    /// fmi3DoStep with valid out-pointers: (status, earlyReturn, lastSuccessfulTime).
    pub fn step(&self, t: f64, h: f64) -> (Status, bool, f64) {
        let (mut ev, mut term, mut early, mut last) = (0u8, 0u8, 0u8, f64::NAN);
        // SAFETY: a live instance and four valid out-pointers.
        let s = unsafe { (self.f.api.do_step)(self.c, t, h, 1, &mut ev, &mut term, &mut early, &mut last) };
        (s, early != 0, last)
    }

    /// Every Float64 output, or the status that refused them.
    pub fn outputs(&self) -> Result<Vec<f64>, Status> {
        let vrs: Vec<u32> =
            self.f.vars.iter().filter(|v| v.ty == Ty3::Float64 && v.causality == "output").map(|v| v.vr).collect();
        let mut out = vec![f64::NAN; vrs.len()];
        // SAFETY: a live instance; arrays of `vrs.len()` elements.
        let s = unsafe { (self.f.api.get_float64)(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr(), out.len()) };
        if s == OK {
            Ok(out)
        } else {
            Err(s)
        }
    }

    pub fn errors(&self) -> usize {
        self.rec.error_count()
    }

    pub fn last_text(&self) -> String {
        self.rec.last().map(|m| m.text).unwrap_or_default()
    }
}

/// One named case's outcome.
#[derive(Debug, Clone)]
pub struct Case3 {
    pub fmu: String,
    pub name: String,
    pub status: Status,
    pub message: String,
    pub pass: bool,
}

/// The named cases, for every FMI 3.0 FMU: each expects `fmi3Error` (or NULL) with a
/// logged message, and the instance usable afterwards (it steps on with finite
/// outputs); two positive controls expect OK.
pub fn named(fmus: &[Arc<Fmu3>], fmi2_state_of: &dyn Fn(&str) -> Option<Vec<u8>>) -> Vec<Case3> {
    let mut out = Vec::new();
    for f in fmus {
        let h = 1.0 / 2048.0;
        let mut case = |name: &str, started: bool, call: &dyn Fn(&I3) -> Status| {
            let i = f.instantiate(false).expect("a valid instantiation");
            if started {
                assert_eq!(i.init(), OK, "{}: initialisation", f.name);
            }
            let before = i.errors();
            let status = call(&i);
            let logged = i.errors() > before;
            let message = i.last_text();
            // Usable afterwards: from a started instance it steps on; from a fresh one it
            // initialises and steps; both with finite outputs.
            let usable = (started || i.init() == OK) && {
                // SAFETY: a live instance; the time vr is the FMU's.
                let mut t = f64::NAN;
                // SAFETY: a live instance of this FMU; each array holds the count passed with it.
                let s = unsafe { (f.api.get_float64)(i.c, &f.time_vr, 1, &mut t, 1) };
                s == OK && i.step(t, h).0 == OK && i.outputs().is_ok_and(|o| o.iter().all(|x| x.is_finite()))
            };
            let pass = status == ERROR && logged && usable;
            out.push(Case3 { fmu: f.name.clone(), name: name.into(), status, message, pass });
        };
        let api = f.api;
        let real_param = f.vars.iter().find(|v| v.ty == Ty3::Float64 && v.causality == "parameter" && v.min.is_some());
        let out_vr = f.vars.iter().find(|v| v.causality == "output").map(|v| v.vr).unwrap_or(0);
        let null_outs = |i: &I3| {
            // SAFETY: a live instance; NULL out-pointers are what is tested.
            unsafe {
                (api.do_step)(
                    i.c,
                    0.0,
                    h,
                    1,
                    std::ptr::null_mut(),
                    std::ptr::null_mut(),
                    std::ptr::null_mut(),
                    std::ptr::null_mut(),
                )
            }
        };
        case("fmi3DoStep before initialisation", false, &|i| i.step(0.0, h).0);
        // SAFETY (each closure below): a live instance and arrays of the lengths given.
        // SAFETY: a live instance of this FMU; each array holds the count passed with it.
        case("fmi3ExitInitializationMode in Instantiated", false, &|i| unsafe { (api.exit_init)(i.c) });
        case("fmi3DoStep with NULL out-pointers", true, &null_outs);
        case("fmi3DoStep with h = NaN", true, &|i| i.step(0.0, f64::NAN).0);
        case("fmi3DoStep with h < 0", true, &|i| i.step(0.0, -h).0);
        case("fmi3DoStep at a time not the FMU's", true, &|i| i.step(1.0, h).0);
        // SAFETY: a live instance of this FMU; each array holds the count passed with it.
        case("fmi3EnterInitializationMode with startTime = NaN", false, &|i| unsafe {
            (api.enter_init)(i.c, 0, 0.0, f64::NAN, 0, 0.0)
        });
        // SAFETY: a live instance of this FMU; each array holds the count passed with it.
        case("fmi3EnterInitializationMode with stopTime < startTime", false, &|i| unsafe {
            (api.enter_init)(i.c, 0, 0.0, 1.0, 1, 0.5)
        });
        case("fmi3GetFloat64 with nValues != nvr", true, &|i| {
            let mut v = [0.0; 2];
            // SAFETY: a live instance of this FMU; each array holds the count passed with it.
            unsafe { (api.get_float64)(i.c, &out_vr, 1, v.as_mut_ptr(), 2) }
        });
        // SAFETY: a live instance of this FMU; each array holds the count passed with it.
        case("fmi3GetFloat64 with values = NULL", true, &|i| unsafe {
            (api.get_float64)(i.c, &out_vr, 1, std::ptr::null_mut(), 1)
        });
        case("fmi3GetFloat64 of an unknown value reference", true, &|i| {
            let (vr, mut v) = (f.time_vr + 1000, 0.0);
            // SAFETY: a live instance of this FMU; each array holds the count passed with it.
            unsafe { (api.get_float64)(i.c, &vr, 1, &mut v, 1) }
        });
        // SAFETY: a live instance of this FMU; each array holds the count passed with it.
        case("fmi3SetFloat64 on time", true, &|i| unsafe { (api.set_float64)(i.c, &f.time_vr, 1, &0.0, 1) });
        for &(avr, len) in &f.arrays {
            case(&format!("fmi3GetFloat64 of array {avr} with nValues = 1 (it holds {len})"), true, &|i| {
                let mut v = vec![0.0; len];
                // SAFETY: a live instance; `v` holds `len` ≥ 1 values.
                unsafe { (api.get_float64)(i.c, &avr, 1, v.as_mut_ptr(), 1) }
            });
            case(&format!("fmi3SetFloat64 on the output array {avr}"), true, &|i| {
                let v = vec![0.0; len];
                // SAFETY: a live instance; `v` holds `len` values.
                unsafe { (api.set_float64)(i.c, &avr, 1, v.as_ptr(), len) }
            });
        }
        case("fmi3GetInt64 (no Int64 variables)", true, &|i| {
            let mut v = 0i64;
            // SAFETY: a live instance of this FMU; each array holds the count passed with it.
            unsafe { (api.get_int64)(i.c, &out_vr, 1, &mut v, 1) }
        });
        // SAFETY: a live instance of this FMU; each array holds the count passed with it.
        case("fmi3EnterEventMode (hasEventMode = false)", true, &|i| unsafe { (api.enter_event_mode)(i.c) });
        // SAFETY: a live instance of this FMU; each array holds the count passed with it.
        case("fmi3SetTime (a Co-Simulation instance)", true, &|i| unsafe { (api.set_time)(i.c, 0.0) });
        case("fmi3GetContinuousStateDerivatives (a Co-Simulation instance)", true, &|i| {
            let mut dx = vec![0.0; f.states.len().max(1)];
            // SAFETY: a live instance; `dx` holds the count passed.
            unsafe { (api.get_derivatives)(i.c, dx.as_mut_ptr(), f.states.len()) }
        });
        case("fmi3GetDirectionalDerivative (not provided)", true, &|i| {
            let (mut d, s) = (0.0, 1.0);
            // SAFETY: a live instance of this FMU; each array holds the count passed with it.
            unsafe { (api.get_directional_derivative)(i.c, &out_vr, 1, &out_vr, 1, &s, 1, &mut d, 1) }
        });
        if let Some(p) = real_param {
            // SAFETY: a live instance of this FMU; each array holds the count passed with it.
            case(&format!("fmi3SetFloat64 {} = NaN", p.name), false, &|i| unsafe {
                (api.set_float64)(i.c, &p.vr, 1, &f64::NAN, 1)
            });
            let below = p.min.unwrap_or(0.0) - 1.0;
            // SAFETY: a live instance of this FMU; each array holds the count passed with it.
            case(&format!("fmi3SetFloat64 {} below its minimum", p.name), false, &|i| unsafe {
                (api.set_float64)(i.c, &p.vr, 1, &below, 1)
            });
        }
        case("fmi3DeserializeFMUState of random bytes", true, &|i| {
            let bytes = Rng::new(7).bytes(300);
            let mut s = std::ptr::null_mut();
            // SAFETY: a live instance of this FMU; each array holds the count passed with it.
            unsafe { (api.deserialize)(i.c, bytes.as_ptr(), bytes.len(), &mut s) }
        });
        if let Some(bytes) = fmi2_state_of(&f.name) {
            case("fmi3DeserializeFMUState of the FMI 2.0 edition's state", true, &|i| {
                let mut s = std::ptr::null_mut();
                // SAFETY: a live instance of this FMU; each array holds the count passed with it.
                unsafe { (api.deserialize)(i.c, bytes.as_ptr(), bytes.len(), &mut s) }
            });
        }
        // SAFETY: a live instance of this FMU; each array holds the count passed with it.
        case("fmi3SetFMUState of a forged pointer", true, &|i| unsafe {
            (api.set_fmu_state)(i.c, 0x1000 as *mut c_void)
        });
        // fmi3InstantiateCoSimulation refusals: NULL, with a message.
        let refusals: [(&str, &CStr, B); 2] =
            [("a wrong instantiationToken", c"{not-this}", 0), ("eventModeUsed = true", &f.token, 1)];
        for (what, token, event_mode) in refusals {
            let rec = Box::new(Recorder { keep_all: true, ..Default::default() });
            let env = &*rec as *const Recorder as *mut c_void;
            // SAFETY: valid strings; the recorder outlives the (refused) call.
            let c = unsafe {
                (api.instantiate_cs)(
                    c"x".as_ptr(),
                    token.as_ptr(),
                    f.resources.as_ptr(),
                    0,
                    0,
                    event_mode,
                    0,
                    std::ptr::null(),
                    0,
                    env,
                    Some(record3),
                    std::ptr::null(),
                )
            };
            let pass = c.is_null() && rec.error_count() > 0;
            if !c.is_null() {
                // SAFETY: a live instance, freed once.
                unsafe { (api.free_instance)(c) }
            }
            let message = rec.last().map(|m| m.text).unwrap_or_default();
            out.push(Case3 {
                fmu: f.name.clone(),
                name: format!("instantiation with {what}"),
                status: if c.is_null() { -1 } else { OK },
                message,
                pass,
            });
        }
        // Model Exchange of an FMU without it (and with a wrong token for one with it):
        // NULL. No logger (FMI 3.0 allows none).
        let token = if f.me { c"{not-this}" } else { f.token.as_c_str() };
        // SAFETY: valid strings; no logger.
        let c = unsafe {
            (api.instantiate_me)(c"x".as_ptr(), token.as_ptr(), f.resources.as_ptr(), 0, 0, std::ptr::null_mut(), None)
        };
        if !c.is_null() {
            // SAFETY: a live instance, freed once.
            unsafe { (api.free_instance)(c) }
        }
        out.push(Case3 {
            fmu: f.name.clone(),
            name: format!(
                "fmi3InstantiateModelExchange ({}, no logger)",
                if f.me { "a wrong token" } else { "a Co-Simulation FMU" }
            ),
            status: if c.is_null() { -1 } else { OK },
            message: String::new(),
            pass: c.is_null(),
        });
        // Positive control: a valid run steps with finite outputs.
        let i = f.instantiate(false).expect("a valid instantiation");
        let ok = i.init() == OK
            && (0..64).all(|k| i.step(k as f64 * h, h).0 == OK)
            && i.outputs().is_ok_and(|o| o.iter().all(|x| x.is_finite()));
        out.push(Case3 {
            fmu: f.name.clone(),
            name: "positive control: 64 steps".into(),
            status: OK,
            message: String::new(),
            pass: ok,
        });
    }
    out
}

/// The named cases as a Markdown table.
pub fn table(cases: &[Case3]) -> String {
    let mut s = String::from("| FMU | case | status | logged message | result |\n|---|---|---|---|---|\n");
    for c in cases {
        let status = match c.status {
            -1 => "NULL".to_string(),
            s => format!("{s}"),
        };
        let msg: String = c.message.replace('|', "\\|").chars().take(180).collect();
        s += &format!("| {} | {} | {status} | {msg} | {} |\n", c.fmu, c.name, if c.pass { "pass" } else { "**FAIL**" });
    }
    s
}

/// What random call sequences did, whatever their calls: how many sequences and calls,
/// each status returned, and the breaches of the calling contract.
#[derive(Debug, Default)]
pub struct Tally {
    pub sequences: usize,
    pub calls: u64,
    pub statuses: [u64; 5],
    pub violations: Vec<String>,
}

impl Tally {
    /// Counts call `what` of sequence `k` on `fmu`, which returned `status` and logged an
    /// error or not (`logged`): the status must be an fmi3Status (false: it is not, and
    /// the sequence ends), and an error must say why.
    pub fn call(
        &mut self,
        k: usize,
        fmu: &str,
        what: &str,
        status: Status,
        logged: bool,
        progress: &AtomicU64,
    ) -> bool {
        self.calls += 1;
        progress.store(self.calls, Ordering::Relaxed);
        if !(0..=4).contains(&status) {
            self.violations.push(format!("sequence {k} ({fmu}): {what} returned {status}, not an fmi3Status"));
            return false;
        }
        self.statuses[status as usize] += 1;
        if status >= ERROR && !logged {
            self.violations.push(format!("sequence {k} ({fmu}): {what} returned {status} without logging why"));
        }
        true
    }
}

/// What the random sequences did.
#[derive(Debug, Default)]
pub struct Report3 {
    pub tally: Tally,
    pub steps_ok: u64,
    pub early_returns: u64,
}

/// `n` random call sequences of up to `max_calls` calls over every FMU of `fmus`.
pub fn fuzz(fmus: &[Arc<Fmu3>], n: usize, max_calls: usize, seed: u64, progress: &AtomicU64) -> Report3 {
    let mut rep = Report3::default();
    for k in 0..n {
        let f = &fmus[k % fmus.len()];
        let mut rng = Rng::new(seed ^ (k as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
        let Some(i) = f.instantiate(rng.chance(0.3)) else {
            rep.tally.violations.push(format!("sequence {k}: {} refused a valid instantiation", f.name));
            continue;
        };
        let mut states: Vec<*mut c_void> = Vec::new();
        let mut t = 0.0;
        // Most sequences start past initialisation, where the steps and the tunable
        // changes are; the others start in Instantiated.
        if rng.chance(0.7) && i.init() != OK {
            rep.tally.violations.push(format!("sequence {k}: {} refused a valid initialisation", f.name));
            continue;
        }
        for _ in 0..rng.range(1, max_calls) {
            let before = i.errors();
            let (what, status) = call(&i, &mut rng, &mut t, &mut states, &mut rep);
            if !rep.tally.call(k, &f.name, &what, status, i.errors() > before, progress) {
                break;
            }
        }
        for mut s in states {
            // SAFETY: states this instance made (or forged ones, refused by address).
            unsafe { (f.api.free_fmu_state)(i.c, &mut s) };
        }
        rep.tally.sequences += 1;
    }
    rep
}

/// One random call on `i`; (what, status). `t` tracks the instance's time.
fn call(i: &I3, rng: &mut Rng, t: &mut f64, states: &mut Vec<*mut c_void>, rep: &mut Report3) -> (String, Status) {
    let f = &i.f;
    let api = f.api;
    let h = *rng.pick(&[1.0 / 2048.0, 1e-3, 0.01, 0.1, 0.0, -1e-3, f64::NAN, f64::INFINITY, 1e9]);
    let any_vr = |rng: &mut Rng| -> u32 {
        match rng.below(5) {
            0 => f.time_vr,
            1 => rng.next_u64() as u32,
            2 if !f.arrays.is_empty() => f.arrays[rng.below(f.arrays.len())].0,
            _ => f.vars[rng.below(f.vars.len())].vr,
        }
    };
    let number =
        |rng: &mut Rng| *rng.pick(&[0.0, 1.0, -1.0, 1e300, -1e300, f64::NAN, f64::INFINITY, 0.5, 1e-300, 37.0]);
    let vrs: Vec<u32> = (0..rng.range(0, 4)).map(|_| any_vr(rng)).collect();
    // Mostly the values the references hold (an array its length), else anything.
    let held: usize = vrs.iter().map(|r| f.arrays.iter().find(|a| a.0 == *r).map_or(1, |a| a.1)).sum();
    let n_values = if rng.chance(0.85) { held } else { rng.below(6) };
    // SAFETY (every call below): a live instance; each array holds at least the number
    // of elements passed with it (`vrs.len()` value references, `n_values.max(8)` values).
    // SAFETY: a live instance of this FMU; each array holds the count passed with it.
    unsafe {
        match rng.below(16) {
            0 => (
                "fmi3EnterInitializationMode".into(),
                (api.enter_init)(
                    i.c,
                    rng.below(2) as B,
                    number(rng),
                    if rng.chance(0.8) { 0.0 } else { number(rng) },
                    rng.below(2) as B,
                    number(rng),
                ),
            ),
            1 => ("fmi3ExitInitializationMode".into(), (api.exit_init)(i.c)),
            2..=4 => {
                let from = if rng.chance(0.9) { *t } else { number(rng) };
                let (s, early, last) = i.step(from, h);
                if s == OK {
                    rep.steps_ok += 1;
                    rep.early_returns += early as u64;
                    *t = last;
                    if let Ok(o) = i.outputs() {
                        if o.iter().any(|x| !x.is_finite()) {
                            rep.tally.violations.push(format!("{}: an OK fmi3DoStep left a non-finite output", f.name));
                        }
                    }
                }
                (format!("fmi3DoStep(t={from}, h={h})"), s)
            }
            5 => {
                let mut out = vec![0.0; n_values.max(8)];
                let s = (api.get_float64)(i.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr(), n_values);
                ("fmi3GetFloat64".into(), s)
            }
            6 | 7 => {
                let xs: Vec<f64> = (0..n_values.max(8)).map(|_| number(rng)).collect();
                ("fmi3SetFloat64".into(), (api.set_float64)(i.c, vrs.as_ptr(), vrs.len(), xs.as_ptr(), n_values))
            }
            8 => {
                let mut out = vec![0i32; n_values.max(8)];
                if rng.chance(0.5) {
                    ("fmi3GetInt32".into(), (api.get_int32)(i.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr(), n_values))
                } else {
                    for x in out.iter_mut() {
                        *x = rng.next_u64() as i32;
                    }
                    ("fmi3SetInt32".into(), (api.set_int32)(i.c, vrs.as_ptr(), vrs.len(), out.as_ptr(), n_values))
                }
            }
            9 => {
                // Booleans as bytes, any value (a malformed C bool must not be UB).
                let mut out: Vec<u8> = (0..n_values.max(8)).map(|_| rng.next_u64() as u8).collect();
                if rng.chance(0.5) {
                    (
                        "fmi3GetBoolean".into(),
                        (api.get_boolean)(i.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr(), n_values),
                    )
                } else {
                    ("fmi3SetBoolean".into(), (api.set_boolean)(i.c, vrs.as_ptr(), vrs.len(), out.as_ptr(), n_values))
                }
            }
            10 => {
                let texts = [c"", c"reference.toml", c"/no/such/file", c"\xff\xfe"];
                let ptrs: Vec<*const c_char> = (0..n_values.max(8)).map(|_| rng.pick(&texts).as_ptr()).collect();
                if rng.chance(0.5) {
                    let mut out = vec![std::ptr::null(); n_values.max(8)];
                    ("fmi3GetString".into(), (api.get_string)(i.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr(), n_values))
                } else {
                    ("fmi3SetString".into(), (api.set_string)(i.c, vrs.as_ptr(), vrs.len(), ptrs.as_ptr(), n_values))
                }
            }
            11 => {
                let mut s = std::ptr::null_mut();
                let st = (api.get_fmu_state)(i.c, &mut s);
                if st == OK {
                    states.push(s);
                }
                ("fmi3GetFMUState".into(), st)
            }
            12 => {
                let s = if states.is_empty() || rng.chance(0.2) {
                    rng.next_u64() as usize as *mut c_void
                } else {
                    *rng.pick(states)
                };
                let st = (api.set_fmu_state)(i.c, s);
                if st == OK {
                    // SAFETY: the time variable of the restored state.
                    let mut now = 0.0;
                    (api.get_float64)(i.c, &f.time_vr, 1, &mut now, 1);
                    *t = now;
                }
                ("fmi3SetFMUState".into(), st)
            }
            13 => {
                // Serialise a state this instance made, damage it (or not), load it back.
                let Some(&s) = states.last() else {
                    return (
                        "fmi3SerializedFMUStateSize".into(),
                        (api.serialized_size)(i.c, std::ptr::null_mut(), std::ptr::null_mut()),
                    );
                };
                let mut size = 0usize;
                let st = (api.serialized_size)(i.c, s, &mut size);
                if st != OK {
                    return ("fmi3SerializedFMUStateSize".into(), st);
                }
                let mut buf = vec![0u8; size];
                let st = (api.serialize)(i.c, s, buf.as_mut_ptr(), buf.len());
                if st != OK {
                    return ("fmi3SerializeFMUState".into(), st);
                }
                if rng.chance(0.7) && !buf.is_empty() {
                    let at = rng.below(buf.len());
                    buf[at] ^= 1 << rng.below(8);
                }
                let cut = if rng.chance(0.2) { rng.below(buf.len() + 1) } else { buf.len() };
                let mut out = std::ptr::null_mut();
                let st = (api.deserialize)(i.c, buf.as_ptr(), cut, &mut out);
                if st == OK {
                    states.push(out);
                }
                ("fmi3DeserializeFMUState".into(), st)
            }
            14 => match rng.below(4) {
                0 => ("fmi3Terminate".into(), (api.terminate)(i.c)),
                1 => {
                    *t = 0.0;
                    ("fmi3Reset".into(), (api.reset)(i.c))
                }
                2 => ("fmi3EnterEventMode".into(), (api.enter_event_mode)(i.c)),
                _ => {
                    let mut v = vec![0i64; n_values.max(8)];
                    ("fmi3GetInt64".into(), (api.get_int64)(i.c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr(), n_values))
                }
            },
            _ => {
                let cats = [c"logEvents".as_ptr(), c"logCalls".as_ptr(), c"noSuchCategory".as_ptr()];
                let n = rng.below(4);
                ("fmi3SetDebugLogging".into(), (api.set_debug_logging)(i.c, rng.below(2) as B, n, cats.as_ptr()))
            }
        }
    }
}
