//! FMI 2.0 Co-Simulation import: any `.fmu`, not only ours.
//!
//! Built on the `fmi` crate (archive extraction, model-description schema, binary
//! loading with libloading). Because an FMU is untrusted input, the archive is checked
//! *before* anything is extracted, and the model description after parsing:
//! - no entry may escape the extraction folder (absolute paths, `..`), be a symlink,
//!   or make the archive decompress to more than [`MAX_UNPACKED`] bytes;
//! - `modelDescription.xml` must parse (unknown elements and types are refused by the
//!   schema), be FMI 2.0 with a Co-Simulation interface, have unique variable names and
//!   no value reference shared between variables that can be set;
//! - the binary for this platform (`binaries/linux64/<modelIdentifier>.so`) must exist;
//! - `fmi2Instantiate` must accept the GUID (an FMU built for another interface version
//!   returns NULL; the message the FMU logged is reported).
//! Each failure is one error naming the file and the reason. Extraction goes into a
//! fresh temporary folder that is removed when the [`Fmu`] is dropped.

use std::{
    collections::HashMap,
    fs::File,
    io::{Read, Seek},
    path::{Path, PathBuf},
    sync::{Mutex, Once},
};

use anyhow::{anyhow, bail, Context, Result};
use fmi::{
    fmi2::{
        import::Fmi2Import,
        instance::{CoSimulation, Common, InstanceCS},
        schema::{Causality, ScalarVariableElement},
        Fmi2Error,
    },
    traits::FmiImport,
};

/// Refuse archives that would unpack to more than this (zip bombs).
pub const MAX_UNPACKED: u64 = 2 << 30;

/// The base type of a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kind {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
}

/// A value exchanged with an FMU (String variables are not exchanged by this master).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    Real(f64),
    Integer(i32),
    Boolean(bool),
}

impl Value {
    pub fn as_f64(self) -> f64 {
        match self {
            Value::Real(x) => x,
            Value::Integer(i) => i as f64,
            Value::Boolean(b) => b as u8 as f64,
        }
    }
}

/// One scalar variable of a model description.
#[derive(Clone, Debug)]
pub struct Var {
    pub name: String,
    pub vr: u32,
    pub kind: Kind,
    pub causality: Causality,
    pub start: Option<Value>,
}

impl Var {
    pub fn is_output(&self) -> bool {
        self.causality == Causality::Output
    }
    pub fn is_settable(&self) -> bool {
        matches!(self.causality, Causality::Input | Causality::Parameter)
    }
}

/// An imported FMU: extracted, checked, ready to instantiate.
pub struct Fmu {
    pub path: PathBuf,
    pub model_name: String,
    pub model_identifier: String,
    pub guid: String,
    pub default_step: Option<f64>,
    pub default_stop: Option<f64>,
    pub vars: Vec<Var>,
    by_name: HashMap<String, usize>,
    import: Fmi2Import,
}

/// Checks every archive entry before extraction (zip slip, symlinks, size) and that
/// the file `required` is at its root.
pub fn check_archive<R: Read + Seek>(reader: R, required: &str) -> Result<()> {
    let mut zip = zip::ZipArchive::new(reader).context("not a zip archive")?;
    let mut total: u64 = 0;
    let mut has_md = false;
    for i in 0..zip.len() {
        let e = zip.by_index_raw(i).context("unreadable archive entry")?;
        let name = e.name().map(|n| n.into_owned()).map_err(|_| anyhow!("archive entry {i} has a name that is not UTF-8"))?;
        let absolute = name.starts_with('/') || name.starts_with('\\') || name.as_bytes().get(1) == Some(&b':');
        if absolute || name.contains('\\') || e.enclosed_name().is_none() {
            bail!("archive entry '{name}' would be written outside the extraction folder (absolute path or '..')");
        }
        if e.is_symlink() {
            bail!("archive entry '{name}' is a symbolic link; FMUs must not contain links");
        }
        total = total.saturating_add(e.size());
        if total > MAX_UNPACKED {
            bail!("archive unpacks to more than {} GiB", MAX_UNPACKED >> 30);
        }
        has_md |= name == required;
    }
    if !has_md {
        bail!("archive has no {required} at its root");
    }
    Ok(())
}

impl Fmu {
    /// Imports `path`: checks the archive, extracts it to a temporary folder, parses
    /// and checks the model description and finds the binary.
    pub fn open(path: impl AsRef<Path>) -> Result<Fmu> {
        let path = path.as_ref();
        Self::open_inner(path).with_context(|| format!("cannot import {}", path.display()))
    }

    fn open_inner(path: &Path) -> Result<Fmu> {
        check_archive(File::open(path)?, "modelDescription.xml")?;
        let import: Fmi2Import =
            fmi::import::new(File::open(path)?).map_err(|e| anyhow!("{e}").context("malformed modelDescription.xml"))?;
        let md = import.model_description();
        if !md.fmi_version.starts_with("2.") {
            bail!("fmiVersion is '{}', this master imports FMI 2.0", md.fmi_version);
        }
        let cs = md
            .co_simulation
            .as_ref()
            .ok_or_else(|| anyhow!("the FMU has no Co-Simulation interface (Model Exchange is not supported)"))?;
        let id = cs.model_identifier.clone();
        if id.is_empty() || id.contains(['/', '\\']) || id.contains("..") {
            bail!("modelIdentifier '{id}' is not a valid file name");
        }
        let so = import.archive_path().join(import.shared_lib_path(&id)?);
        if !so.is_file() {
            bail!("no binary for this platform: {} is missing", import.shared_lib_path(&id)?.display());
        }
        let mut vars = Vec::new();
        let mut by_name = HashMap::new();
        for sv in md.get_model_variables() {
            let (kind, start) = match &sv.elem {
                ScalarVariableElement::Real(r) => (Kind::Real, r.start.map(Value::Real)),
                ScalarVariableElement::Integer(i) => (Kind::Integer, i.start.map(Value::Integer)),
                ScalarVariableElement::Boolean(b) => (Kind::Boolean, b.start.map(Value::Boolean)),
                ScalarVariableElement::String => (Kind::String, None),
                ScalarVariableElement::Enumeration => (Kind::Enumeration, None),
            };
            if by_name.insert(sv.name.clone(), vars.len()).is_some() {
                bail!("variable name '{}' is declared twice", sv.name);
            }
            vars.push(Var {
                name: sv.name.clone(),
                vr: sv.value_reference,
                kind,
                causality: sv.causality.clone(),
                start,
            });
        }
        check_value_references(&vars)?;
        let de = md.default_experiment.as_ref();
        Ok(Fmu {
            path: path.to_path_buf(),
            model_name: md.model_name.clone(),
            model_identifier: id,
            guid: md.guid.clone(),
            default_step: de.and_then(|d| d.step_size),
            default_stop: de.and_then(|d| d.stop_time),
            vars,
            by_name,
            import,
        })
    }

    pub fn var(&self, name: &str) -> Result<&Var> {
        self.by_name
            .get(name)
            .map(|&i| &self.vars[i])
            .ok_or_else(|| anyhow!("{} has no variable '{name}'", self.model_name))
    }

    pub fn outputs(&self) -> impl Iterator<Item = &Var> {
        self.vars.iter().filter(|v| v.is_output())
    }

    /// Instantiates the FMU for Co-Simulation under `instance_name`.
    pub fn instantiate(&self, instance_name: &str, logging_on: bool) -> Result<Slave<'_>> {
        install_logger();
        if instance_name.contains('\0') {
            bail!("instance name contains NUL");
        }
        clear_messages(instance_name);
        let inst = self.import.instantiate_cs(instance_name, false, logging_on).map_err(|e| {
            let said = take_messages(instance_name);
            anyhow!(
                "{}: fmi2Instantiate of '{instance_name}' failed ({e}){}",
                self.path.display(),
                if said.is_empty() { String::new() } else { format!(": {said}") }
            )
        })?;
        Ok(Slave { fmu: self, inst, name: instance_name.to_string() })
    }
}

/// In FMI 2.0 variables may share a value reference only as aliases of one value: we
/// accept that for computed values and refuse it where one of them can be set (two
/// inputs or parameters on one value reference are a broken model description).
fn check_value_references(vars: &[Var]) -> Result<()> {
    let mut seen: HashMap<(Kind, u32), &Var> = HashMap::new();
    for v in vars {
        if let Some(o) = seen.get(&(v.kind, v.vr)) {
            if v.is_settable() || o.is_settable() {
                bail!(
                    "duplicate value reference {} ({:?}) for '{}' and '{}'",
                    v.vr,
                    v.kind,
                    o.name,
                    v.name
                );
            }
        } else {
            seen.insert((v.kind, v.vr), v);
        }
    }
    Ok(())
}

/// A Co-Simulation instance of an [`Fmu`].
pub struct Slave<'a> {
    pub fmu: &'a Fmu,
    pub inst: InstanceCS,
    pub name: String,
}

impl Slave<'_> {
    /// Turns an FMI status error into a message with what the FMU logged.
    fn fail(&self, what: &str, e: Fmi2Error) -> anyhow::Error {
        let said = take_messages(&self.name);
        anyhow!(
            "{} ({}): {what} returned {e}{}",
            self.name,
            self.fmu.model_name,
            if said.is_empty() { String::new() } else { format!(": {said}") }
        )
    }

    pub fn check(&self, what: &str, r: std::result::Result<fmi::fmi2::Fmi2Res, Fmi2Error>) -> Result<()> {
        r.map(|_| ()).map_err(|e| self.fail(what, e))
    }

    /// Like [`Slave::check`], the message built only on failure (hot path).
    fn check_with(&self, what: impl FnOnce() -> String, r: std::result::Result<fmi::fmi2::Fmi2Res, Fmi2Error>) -> Result<()> {
        match r {
            Ok(_) => Ok(()),
            Err(e) => Err(self.fail(&what(), e)),
        }
    }

    pub fn set(&mut self, var: &Var, value: Value) -> Result<()> {
        let vr = [var.vr];
        let r = match (var.kind, value) {
            (Kind::Real, v) => self.inst.set_real(&vr, &[v.as_f64()]),
            (Kind::Integer | Kind::Enumeration, Value::Integer(i)) => self.inst.set_integer(&vr, &[i]),
            (Kind::Integer | Kind::Enumeration, Value::Real(x)) if x.fract() == 0.0 && x.abs() < 2.1e9 => {
                self.inst.set_integer(&vr, &[x as i32])
            }
            (Kind::Boolean, Value::Boolean(b)) => self.inst.set_boolean(&vr, &[b as i32]),
            (Kind::Boolean, Value::Real(x)) if x == 0.0 || x == 1.0 => self.inst.set_boolean(&vr, &[(x == 1.0) as i32]),
            (k, v) => bail!("{}: cannot set {:?} variable '{}' to {v:?}", self.name, k, var.name),
        };
        self.check_with(|| format!("setting '{}'", var.name), r)
    }

    pub fn setup(&mut self, start: f64, stop: f64) -> Result<()> {
        let r = self.inst.setup_experiment(None, start, Some(stop));
        self.check("fmi2SetupExperiment", r)?;
        let r = Common::enter_initialization_mode(&mut self.inst);
        self.check("fmi2EnterInitializationMode", r)
    }

    pub fn exit_init(&mut self) -> Result<()> {
        let r = Common::exit_initialization_mode(&mut self.inst);
        self.check("fmi2ExitInitializationMode", r)
    }

    pub fn do_step(&mut self, t: f64, h: f64) -> Result<()> {
        let r = self.inst.do_step(t, h, true);
        self.check_with(|| format!("fmi2DoStep at t = {t} s"), r)
    }

    pub fn terminate(&mut self) -> Result<()> {
        let r = Common::terminate(&mut self.inst);
        self.check("fmi2Terminate", r)
    }
}

// ---- the FMU logger: the `fmi` crate forwards fmi2 logger calls to the `log` crate
// with the instance name as target; we keep the last messages per instance so that an
// error status is reported with what the FMU said, and print warnings and errors.

static MESSAGES: Mutex<Option<HashMap<String, Vec<String>>>> = Mutex::new(None);
static VERBOSE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Print every FMU log message (not only warnings and errors).
pub fn set_verbose(on: bool) {
    VERBOSE.store(on, std::sync::atomic::Ordering::Relaxed);
}

struct FmuLog;

impl log::Log for FmuLog {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, r: &log::Record) {
        if r.module_path() != Some("logger") {
            return;
        }
        let msg = r.args().to_string();
        if r.level() <= log::Level::Warn || VERBOSE.load(std::sync::atomic::Ordering::Relaxed) {
            eprintln!("[{}] {}: {}", r.level().as_str().to_lowercase(), r.target(), msg);
        }
        if r.level() <= log::Level::Warn {
            let mut g = MESSAGES.lock().unwrap_or_else(|p| p.into_inner());
            let v = g.get_or_insert_with(HashMap::new).entry(r.target().to_string()).or_default();
            if v.len() < 16 {
                v.push(msg);
            }
        }
    }
    fn flush(&self) {}
}

fn install_logger() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        if log::set_logger(&FmuLog).is_ok() {
            log::set_max_level(log::LevelFilter::Trace);
        }
    });
}

fn clear_messages(instance: &str) {
    let mut g = MESSAGES.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(m) = g.as_mut() {
        m.remove(instance);
    }
}

fn take_messages(instance: &str) -> String {
    let mut g = MESSAGES.lock().unwrap_or_else(|p| p.into_inner());
    g.as_mut().and_then(|m| m.remove(instance)).map(|v| v.join(" | ")).unwrap_or_default()
}

