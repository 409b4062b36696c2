//! Loading the packed FMUs: discover `*.fmu` in the FMU folder, unzip each to a
//! temporary directory, `dlopen` `binaries/linux64/<modelIdentifier>.so` (built for
//! Windows: `binaries/win64/<modelIdentifier>.dll`, run under Wine by test.sh) and
//! resolve every FMI 2.0 common and Co-Simulation function.

use crate::md::ModelDesc;
use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// The archive folder and file extension of this build's platform.
pub const PLATFORM: (&str, &str) = if cfg!(windows) { ("win64", "dll") } else { ("linux64", "so") };

pub type Comp = *mut c_void;
pub type State = *mut c_void;
pub type Status = c_int;

pub const OK: Status = 0;
pub const WARNING: Status = 1;
pub const DISCARD: Status = 2;
pub const ERROR: Status = 3;
pub const FATAL: Status = 4;
pub const PENDING: Status = 5;

pub const MODEL_EXCHANGE: c_int = 0;
pub const CO_SIMULATION: c_int = 1;

pub fn status_name(s: Status) -> String {
    match s {
        OK => "fmi2OK".into(),
        WARNING => "fmi2Warning".into(),
        DISCARD => "fmi2Discard".into(),
        ERROR => "fmi2Error".into(),
        FATAL => "fmi2Fatal".into(),
        PENDING => "fmi2Pending".into(),
        s => format!("invalid status {s}"),
    }
}

/// `fmi2CallbackLogger` is variadic. The FMUs of this project always log through the
/// format "%s" with the text as the one variadic argument; on x86-64 System V a
/// variadic call passes that pointer in the same register as a sixth fixed argument,
/// so this non-variadic function receives it (stable Rust cannot define a variadic
/// function). Any other format is recorded verbatim.
pub type Logger = unsafe extern "C" fn(
    env: *mut c_void,
    name: *const c_char,
    status: Status,
    category: *const c_char,
    fmt: *const c_char,
    arg: *const c_char,
);

#[repr(C)]
#[derive(Clone, Copy)]
pub struct Callbacks {
    pub logger: Option<Logger>,
    pub allocate: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    pub free: Option<unsafe extern "C" fn(*mut c_void)>,
    pub step_finished: Option<unsafe extern "C" fn(*mut c_void, Status)>,
    pub env: *mut c_void,
}

#[derive(Debug, Clone)]
pub struct Msg {
    pub status: Status,
    pub category: String,
    pub text: String,
}

/// What one instance logged.
#[derive(Default)]
pub struct Recorder {
    pub msgs: Mutex<Vec<Msg>>,
    /// Keep every message (the fuzzer only needs counts and the last one).
    pub keep_all: bool,
    pub count: std::sync::atomic::AtomicUsize,
    /// Messages with status fmi2Error or fmi2Fatal.
    pub errors: std::sync::atomic::AtomicUsize,
    /// Messages with status fmi2Warning or worse.
    pub notable: std::sync::atomic::AtomicUsize,
}

impl Recorder {
    pub fn len(&self) -> usize {
        self.count.load(std::sync::atomic::Ordering::Relaxed)
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    pub fn error_count(&self) -> usize {
        self.errors.load(std::sync::atomic::Ordering::Relaxed)
    }
    pub fn notable_count(&self) -> usize {
        self.notable.load(std::sync::atomic::Ordering::Relaxed)
    }
    pub fn last(&self) -> Option<Msg> {
        self.msgs.lock().unwrap().last().cloned()
    }
    /// Messages logged after the first `from` (as far as kept).
    pub fn since(&self, from: usize) -> Vec<Msg> {
        let m = self.msgs.lock().unwrap();
        if self.keep_all {
            m[from.min(m.len())..].to_vec()
        } else {
            m.last().cloned().into_iter().filter(|_| self.len() > from).collect()
        }
    }
}

/// # Safety
/// `p` is NULL or a NUL-terminated string, alive during the call.
unsafe fn cstr(p: *const c_char) -> String {
    if p.is_null() {
        String::new()
    } else {
        // SAFETY: non-NULL, so NUL-terminated and alive (this function's contract).
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

/// The FMU's logger callback.
///
/// # Safety
/// `env` is a `*const Recorder` that outlives the instance; `message` a NUL-terminated
/// string (the FMU's promise under FMI 2.0).
pub unsafe extern "C" fn record(
    env: *mut c_void,
    _name: *const c_char,
    status: Status,
    category: *const c_char,
    fmt: *const c_char,
    arg: *const c_char,
) {
    if env.is_null() {
        return;
    }
    // SAFETY: a non-NULL `env` is the `Recorder` of `Fmu::callbacks`, which the `Inst`
    // holding it keeps alive for the instance's life (this function's contract).
    let rec = unsafe { &*(env as *const Recorder) };
    // SAFETY: the format and, with "%s", its one argument are NUL-terminated strings
    // the FMU keeps alive during the call (or NULL, which `cstr` takes).
    let text = unsafe {
        let f = cstr(fmt);
        if f == "%s" {
            cstr(arg)
        } else {
            f
        }
    };
    rec.count.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    if status >= ERROR {
        rec.errors.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    }
    if status >= WARNING {
        rec.notable.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    }
    let mut m = rec.msgs.lock().unwrap();
    if !rec.keep_all {
        m.clear();
    }
    // SAFETY: the category is NULL or NUL-terminated, alive during the call.
    m.push(Msg { status, category: unsafe { cstr(category) }, text });
}

/// Counts of the callback allocator (FMUs with canNotUseMemoryManagementFunctions
/// should never call it).
pub static CB_ALLOCS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
pub static CB_FREES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

extern "C" {
    fn calloc(n: usize, size: usize) -> *mut c_void;
    fn free(p: *mut c_void);
}
/// The allocation callback, counted.
///
/// # Safety
/// As C `calloc`.
pub unsafe extern "C" fn cb_alloc(n: usize, size: usize) -> *mut c_void {
    CB_ALLOCS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    // SAFETY: C `calloc` has no precondition (it returns NULL when it cannot).
    unsafe { calloc(n, size) }
}
/// The free callback, counted.
///
/// # Safety
/// As C `free`: `p` is null or from [`cb_alloc`], freed once.
pub unsafe extern "C" fn cb_free(p: *mut c_void) {
    if !p.is_null() {
        CB_FREES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    }
    // SAFETY: `p` is NULL or from `cb_alloc` (calloc), freed once: this function's contract.
    unsafe { free(p) }
}

macro_rules! api {
    ($($field:ident : $sym:literal : fn($($arg:ty),*) $(-> $ret:ty)?;)*) => {
        /// Every FMI 2.0 common and Co-Simulation function of one loaded binary.
        #[allow(non_snake_case)]
        #[derive(Clone, Copy)]
        pub struct Api { $(pub $field: unsafe extern "C" fn($($arg),*) $(-> $ret)?,)* }
        impl Api {
            /// # Safety
            /// `lib` is an FMI 2.0 binary: each symbol, if present, is the function of
            /// the standard's signature (the type it is loaded as).
            unsafe fn load(lib: &libloading::Library) -> Result<Api, String> {
                // SAFETY: each symbol is read as the FMI 2.0 signature of its name, which
                // is what an FMI 2.0 binary exports under it (this function's contract);
                // the pointers are used only while `lib` is loaded (`Fmu` keeps it).
                Ok(Api { $($field: unsafe { *lib.get::<unsafe extern "C" fn($($arg),*) $(-> $ret)?>(concat!($sym, "\0").as_bytes())
                    .map_err(|e| format!("{}: {e}", $sym))? },)* })
            }
        }
    };
}

type B = c_int;
type Vr = c_uint;
api! {
    get_types_platform: "fmi2GetTypesPlatform": fn() -> *const c_char;
    get_version: "fmi2GetVersion": fn() -> *const c_char;
    set_debug_logging: "fmi2SetDebugLogging": fn(Comp, B, usize, *const *const c_char) -> Status;
    instantiate: "fmi2Instantiate": fn(*const c_char, c_int, *const c_char, *const c_char, *const Callbacks, B, B) -> Comp;
    free_instance: "fmi2FreeInstance": fn(Comp);
    setup_experiment: "fmi2SetupExperiment": fn(Comp, B, f64, f64, B, f64) -> Status;
    enter_init: "fmi2EnterInitializationMode": fn(Comp) -> Status;
    exit_init: "fmi2ExitInitializationMode": fn(Comp) -> Status;
    terminate: "fmi2Terminate": fn(Comp) -> Status;
    reset: "fmi2Reset": fn(Comp) -> Status;
    get_real: "fmi2GetReal": fn(Comp, *const Vr, usize, *mut f64) -> Status;
    get_integer: "fmi2GetInteger": fn(Comp, *const Vr, usize, *mut c_int) -> Status;
    get_boolean: "fmi2GetBoolean": fn(Comp, *const Vr, usize, *mut B) -> Status;
    get_string: "fmi2GetString": fn(Comp, *const Vr, usize, *mut *const c_char) -> Status;
    set_real: "fmi2SetReal": fn(Comp, *const Vr, usize, *const f64) -> Status;
    set_integer: "fmi2SetInteger": fn(Comp, *const Vr, usize, *const c_int) -> Status;
    set_boolean: "fmi2SetBoolean": fn(Comp, *const Vr, usize, *const B) -> Status;
    set_string: "fmi2SetString": fn(Comp, *const Vr, usize, *const *const c_char) -> Status;
    get_fmu_state: "fmi2GetFMUstate": fn(Comp, *mut State) -> Status;
    set_fmu_state: "fmi2SetFMUstate": fn(Comp, State) -> Status;
    free_fmu_state: "fmi2FreeFMUstate": fn(Comp, *mut State) -> Status;
    serialized_size: "fmi2SerializedFMUstateSize": fn(Comp, State, *mut usize) -> Status;
    serialize: "fmi2SerializeFMUstate": fn(Comp, State, *mut u8, usize) -> Status;
    deserialize: "fmi2DeSerializeFMUstate": fn(Comp, *const u8, usize, *mut State) -> Status;
    get_directional_derivative: "fmi2GetDirectionalDerivative": fn(Comp, *const Vr, usize, *const Vr, usize, *const f64, *mut f64) -> Status;
    set_real_input_derivatives: "fmi2SetRealInputDerivatives": fn(Comp, *const Vr, usize, *const c_int, *const f64) -> Status;
    get_real_output_derivatives: "fmi2GetRealOutputDerivatives": fn(Comp, *const Vr, usize, *const c_int, *mut f64) -> Status;
    do_step: "fmi2DoStep": fn(Comp, f64, f64, B) -> Status;
    cancel_step: "fmi2CancelStep": fn(Comp) -> Status;
    get_status: "fmi2GetStatus": fn(Comp, c_int, *mut Status) -> Status;
    get_real_status: "fmi2GetRealStatus": fn(Comp, c_int, *mut f64) -> Status;
    get_integer_status: "fmi2GetIntegerStatus": fn(Comp, c_int, *mut c_int) -> Status;
    get_boolean_status: "fmi2GetBooleanStatus": fn(Comp, c_int, *mut B) -> Status;
    get_string_status: "fmi2GetStringStatus": fn(Comp, c_int, *mut *const c_char) -> Status;
}

/// The FMI 2.0 Model Exchange functions of one loaded binary (of an FMU whose model
/// description has a `<ModelExchange>` element).
#[derive(Clone, Copy)]
pub struct MeApi {
    pub set_time: unsafe extern "C" fn(Comp, f64) -> Status,
    pub set_continuous_states: unsafe extern "C" fn(Comp, *const f64, usize) -> Status,
    pub get_continuous_states: unsafe extern "C" fn(Comp, *mut f64, usize) -> Status,
    pub get_derivatives: unsafe extern "C" fn(Comp, *mut f64, usize) -> Status,
    pub get_nominals: unsafe extern "C" fn(Comp, *mut f64, usize) -> Status,
    pub get_event_indicators: unsafe extern "C" fn(Comp, *mut f64, usize) -> Status,
    pub enter_event_mode: unsafe extern "C" fn(Comp) -> Status,
    pub new_discrete_states: unsafe extern "C" fn(Comp, *mut EventInfo) -> Status,
    pub enter_continuous_time_mode: unsafe extern "C" fn(Comp) -> Status,
    pub completed_integrator_step: unsafe extern "C" fn(Comp, c_int, *mut c_int, *mut c_int) -> Status,
}

/// `fmi2EventInfo`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct EventInfo {
    pub new_discrete_states_needed: c_int,
    pub terminate_simulation: c_int,
    pub nominals_changed: c_int,
    pub values_changed: c_int,
    pub next_event_time_defined: c_int,
    pub next_event_time: f64,
}

impl MeApi {
    /// # Safety
    /// `lib` is an FMI 2.0 binary: each symbol, if present, is the function of the
    /// standard's signature.
    unsafe fn load(lib: &libloading::Library) -> Result<MeApi, String> {
        macro_rules! sym {
            ($name:literal) => {
                // SAFETY: the symbol is read as the FMI 2.0 signature of its name (this
                // function's contract), used only while `lib` is loaded (`Fmu` keeps it).
                unsafe { *lib.get(concat!($name, "\0").as_bytes()).map_err(|e| format!("{}: {e}", $name))? }
            };
        }
        Ok(MeApi {
            set_time: sym!("fmi2SetTime"),
            set_continuous_states: sym!("fmi2SetContinuousStates"),
            get_continuous_states: sym!("fmi2GetContinuousStates"),
            get_derivatives: sym!("fmi2GetDerivatives"),
            get_nominals: sym!("fmi2GetNominalsOfContinuousStates"),
            get_event_indicators: sym!("fmi2GetEventIndicators"),
            enter_event_mode: sym!("fmi2EnterEventMode"),
            new_discrete_states: sym!("fmi2NewDiscreteStates"),
            enter_continuous_time_mode: sym!("fmi2EnterContinuousTimeMode"),
            completed_integrator_step: sym!("fmi2CompletedIntegratorStep"),
        })
    }
}

/// One unpacked and loaded FMU.
pub struct Fmu {
    pub name: String,
    pub md: ModelDesc,
    pub api: Api,
    /// The Model Exchange functions, if the model description offers Model Exchange.
    pub me: Option<MeApi>,
    pub so: PathBuf,
    pub guid_c: CString,
    pub resources: CString,
    _lib: libloading::Library,
    _dir: tempfile::TempDir,
}

// SAFETY: the fields that are not Send and Sync are the function pointers and the
// library handle: the code they point to stays loaded while the `Fmu` lives, and FMI
// 2.0 lets any thread call it (one call at a time per instance, which `Inst` keeps).
unsafe impl Send for Fmu {}
// SAFETY: as for Send: shared, an `Fmu` is only read (its functions called, each on
// an instance of the calling thread's own).
unsafe impl Sync for Fmu {}

/// The FMU folder: `FMU_DIR`, else `<target>/fmu` (`CARGO_TARGET_DIR` or the
/// workspace's `target`).
pub fn fmu_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("FMU_DIR") {
        return PathBuf::from(d);
    }
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target"));
    target.join("fmu")
}

/// Unzips `fmu` and loads its binary. `copy_as` loads the binary from a renamed copy:
/// the dynamic loader then maps a second, independent instance of the library (for
/// "a state from another FMU").
pub fn load(fmu: &Path, copy_as: Option<&str>) -> Result<Fmu, String> {
    let dir = tempfile::Builder::new().prefix("hostile-fmu-").tempdir().map_err(|e| e.to_string())?;
    let f = std::fs::File::open(fmu).map_err(|e| format!("{}: {e}", fmu.display()))?;
    let mut z = zip::ZipArchive::new(f).map_err(|e| format!("{}: {e}", fmu.display()))?;
    z.extract(dir.path()).map_err(|e| format!("{}: {e}", fmu.display()))?;
    let xml = std::fs::read_to_string(dir.path().join("modelDescription.xml")).map_err(|e| e.to_string())?;
    let md = ModelDesc::parse(&xml)?;
    let bin = dir.path().join("binaries").join(PLATFORM.0);
    let mut so = bin.join(format!("{}.{}", md.model_identifier, PLATFORM.1));
    if let Some(alias) = copy_as {
        let other = bin.join(format!("{alias}.{}", PLATFORM.1));
        std::fs::copy(&so, &other).map_err(|e| e.to_string())?;
        so = other;
    }
    // SAFETY: loading runs the library's initialisers; what is loaded here is an FMU of
    // the FMU folder, this project's (Rust code with no initialisers of its own).
    let lib = unsafe { libloading::Library::new(&so) }.map_err(|e| format!("{}: {e}", so.display()))?;
    // SAFETY: `lib` is the FMI 2.0 binary of the FMU's model description.
    let api = unsafe { Api::load(&lib)? };
    // SAFETY: as for `api`.
    let me = if md.model_exchange { Some(unsafe { MeApi::load(&lib)? }) } else { None };
    let resources = CString::new(format!("file://{}/resources", dir.path().display())).unwrap();
    Ok(Fmu {
        name: md.model_identifier.clone(),
        guid_c: CString::new(md.guid.clone()).unwrap(),
        md,
        api,
        me,
        so,
        resources,
        _lib: lib,
        _dir: dir,
    })
}

/// The FMUs the suite is about: a test of the suite fails when one of them is not in
/// the FMU folder (unless [`SKIP_UNPACKED`] is set), so that a green `cargo test`
/// means they were tested.
pub const EXPECTED: [&str; 3] = ["BogieTrack", "CarBody", "CccDetector"];

/// The opt-out: with this variable set (to anything but `0`), a test whose FMUs are not
/// packed says `SKIPPED` and passes (for `cargo test` before `bogie pack`), and runs on
/// those that are.
pub const SKIP_UNPACKED: &str = "HOSTILE_SKIP_UNPACKED";

fn skip_unpacked() -> bool {
    std::env::var(SKIP_UNPACKED).is_ok_and(|v| !v.is_empty() && v != "0")
}

/// Every `*.fmu` of the FMU folder, loaded, sorted by name. Prints what it found.
pub fn discover() -> Vec<Arc<Fmu>> {
    let dir = fmu_dir();
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map(|r| {
            r.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "fmu")).collect()
        })
        .unwrap_or_default();
    paths.sort();
    let mut out = Vec::new();
    for p in &paths {
        match load(p, None) {
            Ok(f) => out.push(Arc::new(f)),
            Err(e) => panic!("cannot load {}: {e}", p.display()),
        }
    }
    let names: Vec<&str> = out.iter().map(|f| f.name.as_str()).collect();
    eprintln!("hostile: FMU folder {}: {:?}", dir.display(), names);
    out
}

/// The [`EXPECTED`] FMUs that are not among `fmus`.
pub fn missing(fmus: &[Arc<Fmu>]) -> Vec<&'static str> {
    EXPECTED.into_iter().filter(|e| !fmus.iter().any(|f| f.name == *e)).collect()
}

/// Why `test` cannot run without the FMUs `missing` (naming them, the folder, how to
/// pack them and the opt-out); `None` with [`SKIP_UNPACKED`] set, after a `SKIPPED`
/// line: the caller then goes on without them.
pub fn unpacked(test: &str, missing: &[&str]) -> Option<String> {
    let files: Vec<String> = missing.iter().map(|m| format!("{m}.fmu")).collect();
    let (files, dir) = (files.join(" and "), fmu_dir());
    if skip_unpacked() {
        eprintln!("hostile: SKIPPED {test} for {files}: not in {} ({SKIP_UNPACKED} is set)", dir.display());
        return None;
    }
    Some(format!(
        "hostile: {test} needs {files} in {}: run `cargo run --release -p bogie -- pack` first (./test.sh does; \
         FMU_DIR names another folder), or set {SKIP_UNPACKED}=1 to skip the tests whose FMUs are not packed",
        dir.display()
    ))
}

/// The FMUs for `test`: all of [`EXPECTED`], or the test fails (see [`unpacked`]); with
/// the opt-out, those that are there, or `None` (skipped) if none is.
pub fn discover_or_skip(test: &str) -> Option<Vec<Arc<Fmu>>> {
    let f = discover();
    let missing = missing(&f);
    if !missing.is_empty() {
        if let Some(why) = unpacked(test, &missing) {
            panic!("{why}");
        }
    }
    (!f.is_empty()).then_some(f)
}

/// An instance with its recorder and callback struct (kept alive for the FMU).
pub struct Inst {
    pub fmu: Arc<Fmu>,
    pub c: Comp,
    pub rec: Box<Recorder>,
    pub cb: Box<Callbacks>,
}

// SAFETY: the component pointer is this instance's alone (made by fmi2Instantiate for
// it, freed in its drop) and FMI 2.0 lets it be called from any thread, one call at a
// time: an `Inst` moves to another thread, it is never shared.
unsafe impl Send for Inst {}

impl Fmu {
    pub fn callbacks(rec: &Recorder) -> Callbacks {
        Callbacks {
            logger: Some(record),
            allocate: Some(cb_alloc),
            free: Some(cb_free),
            step_finished: None,
            env: rec as *const Recorder as *mut c_void,
        }
    }

    /// A valid instantiation; `None` if the FMU refused.
    pub fn instantiate(self: &Arc<Self>, name: &str, keep_all: bool) -> Option<Inst> {
        self.instantiate_as(name, keep_all, CO_SIMULATION)
    }

    /// A valid instantiation of `fmu_type` (`CO_SIMULATION` or `MODEL_EXCHANGE`).
    pub fn instantiate_as(self: &Arc<Self>, name: &str, keep_all: bool, fmu_type: c_int) -> Option<Inst> {
        let rec = Box::new(Recorder { keep_all, ..Default::default() });
        let cb = Box::new(Self::callbacks(&rec));
        let n = CString::new(name).unwrap();
        // SAFETY: NUL-terminated name, GUID and resource URI; `cb` is boxed and moves into
        // the `Inst` with `rec`, so the callbacks and their environment outlive the instance.
        let c = unsafe {
            (self.api.instantiate)(n.as_ptr(), fmu_type, self.guid_c.as_ptr(), self.resources.as_ptr(), &*cb, 0, 0)
        };
        if c.is_null() {
            None
        } else {
            let i = Inst { fmu: self.clone(), c, rec, cb };
            self.apply_preset(&i);
            Some(i)
        }
    }

    /// `HOSTILE_PRESET="name=value,…"`: parameter values set right after every valid
    /// instantiation (names an FMU does not have are ignored). `tools/memcheck.sh`
    /// uses it to make BogieTrack's track cheap to synthesise under valgrind.
    fn apply_preset(&self, i: &Inst) {
        let Ok(p) = std::env::var("HOSTILE_PRESET") else { return };
        for item in p.split(',').filter(|s| !s.is_empty()) {
            let Some((name, value)) = item.split_once('=') else { continue };
            let Some(v) = self.md.var(name.trim()) else { continue };
            let value = value.trim();
            let s = match v.ty {
                crate::md::Ty::Real => i.set_real(&[v.vr], &[value.parse().expect("a number")]),
                crate::md::Ty::Integer => i.set_integer(&[v.vr], &[value.parse().expect("an integer")]),
                crate::md::Ty::Boolean => i.set_boolean(&[v.vr], &[(value == "true" || value == "1") as i32]),
                crate::md::Ty::String => {
                    let text = CString::new(value).expect("no NUL in a preset");
                    let ptrs = [text.as_ptr()];
                    // SAFETY: `i.c` is live; one value reference and one NUL-terminated string.
                    unsafe { (self.api.set_string)(i.c, &v.vr, 1, ptrs.as_ptr()) }
                }
                crate::md::Ty::Enumeration => continue,
            };
            assert_eq!(s, OK, "HOSTILE_PRESET {name}={value} refused by {}", self.name);
        }
    }
}

impl Drop for Inst {
    fn drop(&mut self) {
        // SAFETY: `self.c` came from fmi2Instantiate of this library and is freed here once.
        unsafe { (self.fmu.api.free_instance)(self.c) }
    }
}

impl Inst {
    pub fn api(&self) -> &Api {
        &self.fmu.api
    }
    pub fn setup(&self, start: f64) -> Status {
        // SAFETY: `self.c` is live (made by fmi2Instantiate, freed only in drop).
        unsafe { (self.api().setup_experiment)(self.c, 0, 0.0, start, 0, 0.0) }
    }
    pub fn enter(&self) -> Status {
        // SAFETY: `self.c` is live (made by fmi2Instantiate, freed only in drop).
        unsafe { (self.api().enter_init)(self.c) }
    }
    pub fn exit(&self) -> Status {
        // SAFETY: `self.c` is live (made by fmi2Instantiate, freed only in drop).
        unsafe { (self.api().exit_init)(self.c) }
    }
    /// setupExperiment(start 0), enter and exit initialisation: the first non-OK status.
    pub fn init(&self) -> Status {
        for s in [self.setup(0.0), self.enter(), self.exit()] {
            if s != OK {
                return s;
            }
        }
        OK
    }
    pub fn step(&self, t: f64, h: f64) -> Status {
        // SAFETY: `self.c` is live (made by fmi2Instantiate, freed only in drop).
        unsafe { (self.api().do_step)(self.c, t, h, 1) }
    }
    pub fn set_real(&self, vr: &[u32], v: &[f64]) -> Status {
        assert_eq!(vr.len(), v.len());
        // SAFETY: `self.c` is live (made by fmi2Instantiate, freed only in drop); `vr` and `v` are valid for `vr.len()`
        // reads (asserted equal).
        unsafe { (self.api().set_real)(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }
    pub fn set_integer(&self, vr: &[u32], v: &[i32]) -> Status {
        assert_eq!(vr.len(), v.len());
        // SAFETY: `self.c` is live (made by fmi2Instantiate, freed only in drop); `vr` and `v` are valid for `vr.len()`
        // reads (asserted equal).
        unsafe { (self.api().set_integer)(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }
    pub fn set_boolean(&self, vr: &[u32], v: &[i32]) -> Status {
        assert_eq!(vr.len(), v.len());
        // SAFETY: `self.c` is live (made by fmi2Instantiate, freed only in drop); `vr` and `v` are valid for `vr.len()`
        // reads (asserted equal).
        unsafe { (self.api().set_boolean)(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }
    pub fn get_real(&self, vr: &[u32]) -> (Status, Vec<f64>) {
        let mut out = vec![f64::NAN; vr.len()];
        // SAFETY: `self.c` is live (made by fmi2Instantiate, freed only in drop); `out` has room for the `vr.len()`
        // values.
        let s = unsafe { (self.api().get_real)(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) };
        (s, out)
    }
    pub fn get_real_into(&self, vr: &[u32], out: &mut [f64]) -> Status {
        assert!(out.len() >= vr.len());
        // SAFETY: `self.c` is live (made by fmi2Instantiate, freed only in drop); `out` has room for the `vr.len()`
        // values (asserted).
        unsafe { (self.api().get_real)(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) }
    }
    pub fn get_integer(&self, vr: &[u32]) -> (Status, Vec<i32>) {
        let mut out = vec![0; vr.len()];
        // SAFETY: `self.c` is live (made by fmi2Instantiate, freed only in drop); `out` has room for the `vr.len()`
        // values.
        let s = unsafe { (self.api().get_integer)(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) };
        (s, out)
    }
    pub fn get_boolean(&self, vr: &[u32]) -> (Status, Vec<i32>) {
        let mut out = vec![0; vr.len()];
        // SAFETY: `self.c` is live (made by fmi2Instantiate, freed only in drop); `out` has room for the `vr.len()`
        // values.
        let s = unsafe { (self.api().get_boolean)(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) };
        (s, out)
    }
    pub fn get_state(&self) -> (Status, State) {
        let mut st: State = std::ptr::null_mut();
        // SAFETY: `self.c` is live (made by fmi2Instantiate, freed only in drop); `st` is valid for one read and write.
        let s = unsafe { (self.api().get_fmu_state)(self.c, &mut st) };
        (s, st)
    }
    pub fn set_state(&self, st: State) -> Status {
        // SAFETY: `self.c` is live (made by fmi2Instantiate, freed only in drop); the FMU only compares `st` with the
        // states it made.
        unsafe { (self.api().set_fmu_state)(self.c, st) }
    }
    pub fn free_state(&self, st: State) -> Status {
        let mut st = st;
        // SAFETY: `self.c` is live (made by fmi2Instantiate, freed only in drop); `st` is valid for one read and write.
        unsafe { (self.api().free_fmu_state)(self.c, &mut st) }
    }
    pub fn serialize(&self, st: State) -> (Status, Vec<u8>) {
        let mut n = 0usize;
        // SAFETY: `self.c` is live (made by fmi2Instantiate, freed only in drop); `n` is valid for one write.
        let s = unsafe { (self.api().serialized_size)(self.c, st, &mut n) };
        if s != OK {
            return (s, Vec::new());
        }
        let mut buf = vec![0u8; n];
        // SAFETY: `self.c` is live (made by fmi2Instantiate, freed only in drop); `buf` has the `n` bytes the call
        // writes.
        let s = unsafe { (self.api().serialize)(self.c, st, buf.as_mut_ptr(), n) };
        (s, buf)
    }
    pub fn deserialize(&self, bytes: &[u8]) -> (Status, State) {
        let mut st: State = std::ptr::null_mut();
        let p = if bytes.is_empty() { std::ptr::null() } else { bytes.as_ptr() };
        // SAFETY: `self.c` is live (made by fmi2Instantiate, freed only in drop); `p` is NULL for no bytes, else valid
        // for `bytes.len()` reads; `st` for one read and write.
        let s = unsafe { (self.api().deserialize)(self.c, p, bytes.len(), &mut st) };
        (s, st)
    }
    pub fn last_time(&self) -> Option<f64> {
        let mut t = f64::NAN;
        // SAFETY: `self.c` is live (made by fmi2Instantiate, freed only in drop); `t` is valid for one write.
        let s = unsafe { (self.api().get_real_status)(self.c, 2, &mut t) };
        (s == OK).then_some(t)
    }
    /// The last error message, if one was logged after `from` messages.
    pub fn error_since(&self, from: usize) -> Option<String> {
        self.rec.since(from).into_iter().rev().find(|m| m.status >= ERROR).map(|m| m.text)
    }
}
