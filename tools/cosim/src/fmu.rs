//! FMI 2.0 and FMI 3.0 Co-Simulation import: any `.fmu`, not only ours.
//!
//! The model description is read with `model-description`'s schema (the same reader
//! the FMUs' build uses); the `fmi` crate extracts the archive and loads the binary
//! (libloading). Because an FMU is untrusted input, the archive is checked *before*
//! anything is extracted, and the model description after parsing:
//! - no entry may escape the extraction folder (absolute paths, `..`), be a symlink,
//!   or make the archive decompress to more than [`MAX_UNPACKED`] bytes;
//! - `modelDescription.xml` is read for its `fmiVersion` first: an FMI 1.0 FMU is
//!   named as such; then it must parse (the `fmi` crate, which reads it too for its
//!   loader, refuses unknown elements and types), have a Co-Simulation interface,
//!   unique variable names and no value reference shared between variables that can
//!   be set (the variables themselves: [`crate::variables`]);
//! - the binary for this platform (`binaries/linux64/<modelIdentifier>.so`, FMI 3.0:
//!   `binaries/x86_64-linux/…`) must exist;
//! - `fmi2Instantiate` must accept the GUID (`fmi3InstantiateCoSimulation` the
//!   instantiation token; an FMU built for another interface version returns NULL; the
//!   message the FMU logged is reported).
//!
//! FMI 3.0 FMUs are run with FMI 2.0's rules (what may be set when, by causality,
//! variability and initial): their scalar Float64, Int32, Boolean and String variables
//! are the Real, Integer, Boolean and String variables of the master; variables of
//! other types and arrays are not read ([`Fmu::skipped`]). Early return is allowed: a
//! step that returns early at t_e is continued from there to its end, and t_e is kept
//! as an event of the instance ([`Instance::take_events`]). No event mode.
//!
//! Each failure is one error naming the file and the reason. Extraction goes into a
//! fresh temporary folder that is removed when the [`Fmu`] is dropped.

use std::{
    collections::HashMap,
    ffi::CString,
    fs::File,
    io::{Read, Seek},
    path::{Path, PathBuf},
};

use fmi::{
    fmi2::{
        import::Fmi2Import,
        instance::{CoSimulation, InstanceCS},
        Fmi2Error, Fmi2Res,
    },
    traits::FmiImport,
};

use crate::fmi3_instance::{self, Fmi3Instance};
use crate::variables::Version;
use crate::versioned::{st3, Versioned};

/// What an instance is made from: the `fmi` crate's import of an FMI 2.0 FMU, or an FMI
/// 3.0 FMU's extracted archive ([`crate::fmi3_instance`]). One per `Fmu`: not boxed.
#[allow(clippy::large_enum_variant)]
enum Import {
    Fmi2(Fmi2Import),
    Fmi3 {
        /// The extracted archive, removed with the `Fmu`.
        _dir: tempfile::TempDir,
        /// The binary of the Co-Simulation interface (of Model Exchange if it has none).
        library: PathBuf,
        /// The binary of the Model Exchange interface, if it has one.
        me_library: Option<PathBuf>,
        resources: PathBuf,
    },
}

use crate::error::{fail, Error, ErrorKind, Result, ResultExt};
use crate::instance::{scalar, Scalar};
pub use crate::instance::{Instance, StepEnd};
use crate::messages;
pub use crate::messages::set_verbose;

/// Refuse archives that would unpack to more than this (zip bombs).
pub const MAX_UNPACKED: u64 = 2 << 30;

pub use crate::variables::{Kind, Stage, Value, Var};

/// An imported FMU: extracted, checked, ready to instantiate.
pub struct Fmu {
    pub path: PathBuf,
    pub model_name: String,
    pub model_identifier: String,
    pub guid: String,
    pub default_step: Option<f64>,
    pub default_stop: Option<f64>,
    /// `DefaultExperiment/@tolerance` (the relative tolerance of a Model Exchange run).
    pub default_tolerance: Option<f64>,
    /// FMI 2.0 Model Exchange, if the FMU offers it: see [`crate::me`].
    pub model_exchange: Option<crate::me::Interface>,
    /// Whether the FMU offers Co-Simulation.
    pub co_simulation: bool,
    pub vars: Vec<Var>,
    /// FMI 3.0: the variables this master does not read (of other types, or arrays),
    /// each as `name (why)`.
    pub skipped: Vec<String>,
    pub version: Version,
    by_name: HashMap<String, usize>,
    import: Import,
}

/// Checks every archive entry before extraction (zip slip, symlinks, size) and that
/// the file `required` is at its root.
pub fn check_archive<R: Read + Seek>(reader: R, required: &str) -> Result<()> {
    let mut zip = zip::ZipArchive::new(reader).ctx("not a zip archive")?;
    let mut total: u64 = 0;
    let mut has_md = false;
    for i in 0..zip.len() {
        let e = zip.by_index_raw(i).ctx("unreadable archive entry")?;
        let name = e
            .name()
            .map(|n| n.into_owned())
            .map_err(|_| Error::new(ErrorKind::Archive(format!("archive entry {i} has a name that is not UTF-8"))))?;
        let absolute = name.starts_with('/') || name.starts_with('\\') || name.as_bytes().get(1) == Some(&b':');
        if absolute || name.contains('\\') || e.enclosed_name().is_none() {
            fail!(
                Archive,
                "archive entry '{name}' would be written outside the extraction folder (absolute path or '..')"
            );
        }
        if e.is_symlink() {
            fail!(Archive, "archive entry '{name}' is a symbolic link; FMUs must not contain links");
        }
        total = total.saturating_add(e.size());
        if total > MAX_UNPACKED {
            fail!(Archive, "archive unpacks to more than {} GiB", MAX_UNPACKED >> 30);
        }
        has_md |= name == required;
    }
    if !has_md {
        fail!(Archive, "archive has no {required} at its root");
    }
    Ok(())
}

impl Fmu {
    /// Imports `path`: checks the archive, extracts it to a temporary folder, parses
    /// and checks the model description and finds the binary.
    pub fn open(path: impl AsRef<Path>) -> Result<Fmu> {
        let path = path.as_ref();
        Self::open_inner(path).with_ctx(|| format!("cannot import {}", path.display()))
    }

    fn open_inner(path: &Path) -> Result<Fmu> {
        check_archive(File::open(path)?, "modelDescription.xml")?;
        let mut xml = String::new();
        zip::ZipArchive::new(File::open(path)?)?
            .by_name("modelDescription.xml")?
            .read_to_string(&mut xml)
            .ctx("modelDescription.xml is not UTF-8 text")?;
        if crate::variables::check_version(&crate::variables::fmi_version(&xml)?)? == Version::Fmi3 {
            return Self::open_fmi3(path, &xml);
        }
        let import: Fmi2Import = fmi::import::new(File::open(path)?).map_err(|e| {
            Error::new(ErrorKind::ModelDescription(e.to_string())).context("malformed modelDescription.xml")
        })?;
        let md = crate::variables::parse(&xml)?;
        if !md.fmi_version.starts_with("2.") {
            fail!(Version, "fmiVersion is '{}', this master imports FMI 2.0", md.fmi_version);
        }
        let model_exchange = crate::me::Interface::of(&md, &xml)?;
        let id = md.cs_model_identifier.clone().or_else(|| md.me_model_identifier.clone()).ok_or_else(|| {
            Error::new(ErrorKind::ModelDescription(
                "the FMU has neither a Co-Simulation nor a Model Exchange interface".into(),
            ))
        })?;
        if id.is_empty() || id.contains(['/', '\\']) || id.contains("..") {
            fail!(ModelDescription, "modelIdentifier '{id}' is not a valid file name");
        }
        let lib = binary_of(&import, &id)?;
        if !import.archive_path().join(&lib).is_file() {
            fail!(Archive, "no binary for this platform: {} is missing", lib.display());
        }
        let vars = crate::variables::vars(&md);
        let by_name = names_of(&vars)?;
        Ok(Fmu {
            path: path.to_path_buf(),
            model_name: md.model_name,
            model_identifier: id,
            guid: md.guid,
            default_step: md.default_experiment.step_size,
            default_stop: md.default_experiment.stop_time,
            default_tolerance: md.default_experiment.tolerance,
            co_simulation: md.cs_model_identifier.is_some(),
            model_exchange,
            vars,
            skipped: Vec::new(),
            version: Version::Fmi2,
            by_name,
            import: Import::Fmi2(import),
        })
    }

    /// [`Fmu::open`] of an FMI 3.0 FMU, whose model description is `xml` (read here,
    /// [`crate::variables::parse_fmi3`]; instances are [`Fmi3Instance`]s).
    fn open_fmi3(path: &Path, xml: &str) -> Result<Fmu> {
        let md = crate::variables::parse_fmi3(xml)?;
        let me_id = md.model_exchange.as_ref().map(|m| m.model_identifier.clone());
        let id = md.cs_model_identifier.clone().or(me_id).ok_or_else(|| {
            Error::new(ErrorKind::ModelDescription(
                "the FMU has neither a Co-Simulation nor a Model Exchange interface (Scheduled Execution is not supported)"
                    .into(),
            ))
        })?;
        let folder = fmi::fmi3::platform_folder(std::env::consts::OS, std::env::consts::ARCH)
            .map_err(|e| Error::new(ErrorKind::Archive(e.to_string())))?;
        let dir = tempfile::Builder::new().prefix("cosim-fmi3").tempdir()?;
        zip::ZipArchive::new(File::open(path)?)?.extract(dir.path()).ctx("cannot extract the archive")?;
        // The binary of a model identifier (each interface names its own).
        let library_of = |id: &str| -> Result<PathBuf> {
            if id.is_empty() || id.contains(['/', '\\']) || id.contains("..") {
                fail!(ModelDescription, "modelIdentifier '{id}' is not a valid file name");
            }
            let lib = Path::new("binaries").join(folder).join(format!("{id}{}", std::env::consts::DLL_SUFFIX));
            if !dir.path().join(&lib).is_file() {
                fail!(Archive, "no binary for this platform: {} is missing", lib.display());
            }
            Ok(dir.path().join(lib))
        };
        let library = library_of(&id)?;
        let me_library = md.model_exchange.as_ref().map(|m| library_of(&m.model_identifier)).transpose()?;
        let resources = dir.path().join("resources");
        let by_name = names_of(&md.vars)?;
        Ok(Fmu {
            path: path.to_path_buf(),
            model_name: md.model_name,
            model_identifier: id,
            guid: md.instantiation_token,
            default_step: md.default_experiment.step_size,
            default_stop: md.default_experiment.stop_time,
            default_tolerance: md.default_experiment.tolerance,
            co_simulation: md.cs_model_identifier.is_some(),
            model_exchange: md.model_exchange,
            vars: md.vars,
            skipped: md.skipped,
            version: Version::Fmi3,
            by_name,
            import: Import::Fmi3 { _dir: dir, library, me_library, resources },
        })
    }

    pub fn var(&self, name: &str) -> Result<&Var> {
        self.by_name.get(name).map(|&i| &self.vars[i]).ok_or_else(|| {
            let skipped = self.skipped.iter().find_map(|s| s.strip_prefix(name).and_then(|r| r.strip_prefix(" (")));
            Error::new(ErrorKind::Connection(match skipped {
                Some(what) => format!(
                    "{}'s variable '{name}' is {} {}, which this master does not read or set (scalar Float64, Int32, Boolean and String only)",
                    self.model_name,
                    if what.starts_with("an ") { "" } else { "of type" },
                    what.trim_end_matches(')')
                ),
                None => format!("{} has no variable '{name}'", self.model_name),
            }))
        })
    }

    pub fn outputs(&self) -> impl Iterator<Item = &Var> {
        self.vars.iter().filter(|v| v.is_output())
    }

    /// Instantiates the FMU for Co-Simulation under `instance_name`.
    pub fn instantiate(&self, instance_name: &str, logging_on: bool) -> Result<Slave<'_>> {
        if !self.co_simulation {
            fail!(
                ModelDescription,
                "{}: {} has no Co-Simulation interface: run it as Model Exchange (a solver of the master's)",
                self.path.display(),
                self.model_name
            );
        }
        self.before_instantiation(instance_name)?;
        let failed = |call: &str, e: String| self.instantiation_failed(instance_name, call, e);
        let inst = match &self.import {
            Import::Fmi2(import) => Versioned::Fmi2(
                import
                    .instantiate_cs(instance_name, false, logging_on)
                    .map_err(|e| failed("fmi2Instantiate", e.to_string()))?,
            ),
            // Early return allowed (this master continues the step from there); no
            // event mode, no intermediate update.
            Import::Fmi3 { library, resources, .. } => Versioned::Fmi3(
                Fmi3Instance::new(
                    library,
                    instance_name,
                    &self.guid,
                    resources,
                    logging_on,
                    fmi3_instance::Kind::CoSimulation,
                )
                .map_err(|why| failed("fmi3InstantiateCoSimulation", why))?,
            ),
        };
        Ok(Slave { fmu: self, inst, name: instance_name.to_string(), events: Vec::new() })
    }

    /// What every instantiation does first: the logger installed, the name checked,
    /// earlier messages of the name dropped.
    pub(crate) fn before_instantiation(&self, instance_name: &str) -> Result<()> {
        messages::install();
        if instance_name.contains('\0') {
            fail!(Connection, "instance name contains NUL");
        }
        messages::clear(instance_name);
        Ok(())
    }

    /// The error of a failed instantiation (`call` returned `e`), with what the FMU logged.
    pub(crate) fn instantiation_failed(&self, instance_name: &str, call: &str, e: String) -> Error {
        let said = messages::take(instance_name);
        Error::new(ErrorKind::Status {
            element: instance_name.to_string(),
            call: call.into(),
            status: e.to_string(),
            message: format!(
                "{}: {call} of '{instance_name}' failed ({e}){}",
                self.path.display(),
                if said.is_empty() { String::new() } else { format!(": {said}") }
            ),
        })
    }

    /// The `fmi` crate's import of an FMI 2.0 FMU (`None` for FMI 3.0).
    pub(crate) fn fmi2_import(&self) -> Option<&Fmi2Import> {
        match &self.import {
            Import::Fmi2(i) => Some(i),
            _ => None,
        }
    }

    /// FMI 3.0: the Model Exchange binary and the resources folder.
    pub(crate) fn fmi3_me_library(&self) -> Option<(&Path, &Path)> {
        match &self.import {
            Import::Fmi3 { me_library: Some(l), resources, .. } => Some((l, resources)),
            _ => None,
        }
    }
}

/// The binary's path in the archive for this platform.
fn binary_of<I: FmiImport>(import: &I, id: &str) -> Result<PathBuf> {
    import.shared_lib_path(id).map_err(|e| Error::new(ErrorKind::Archive(e.to_string())))
}

/// Each variable's position by name; a name declared twice is refused, as is a value
/// reference shared where it can be set ([`check_value_references`]).
fn names_of(vars: &[Var]) -> Result<HashMap<String, usize>> {
    let mut by_name = HashMap::new();
    for (i, v) in vars.iter().enumerate() {
        if by_name.insert(v.name.clone(), i).is_some() {
            fail!(ModelDescription, "variable name '{}' is declared twice", v.name);
        }
    }
    check_value_references(vars)?;
    Ok(by_name)
}

/// The error of `what` returning `e` on instance `name` (`who`: it and its model), with
/// what the FMU logged.
#[cold]
pub(crate) fn status_error(name: &str, who: &str, what: &str, e: impl std::fmt::Display) -> Error {
    let said = messages::take(name);
    Error::new(ErrorKind::Status {
        element: name.to_string(),
        call: what.to_string(),
        status: e.to_string(),
        message: format!(
            "{who}: {what} returned {e}{}",
            if said.is_empty() { String::new() } else { format!(": {said}") }
        ),
    })
}

/// A Co-Simulation instance of either version.
type Inner = Versioned<InstanceCS>;

/// In FMI 2.0 variables may share a value reference only as aliases of one value: we
/// accept that for computed values and refuse it where one of them can be set (two
/// inputs or parameters on one value reference are a broken model description).
fn check_value_references(vars: &[Var]) -> Result<()> {
    let mut seen: HashMap<(Kind, u32), &Var> = HashMap::new();
    for v in vars {
        if let Some(o) = seen.get(&(v.kind, v.vr)) {
            let settable = |v: &Var| v.settable_at_start().is_ok() || v.settable(Stage::Step).is_ok();
            if settable(v) || settable(o) {
                fail!(
                    ModelDescription,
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
    inst: Inner,
    pub name: String,
    /// Times at which an FMI 3.0 step returned early, not yet taken.
    events: Vec<f64>,
}

// SAFETY: the component pointer inside `inst` is this instance's alone (made by
// fmi2Instantiate for it, freed when it is dropped) and every call takes `&mut self`,
// so one instance is never called from two threads at once, which is all FMI 2.0 asks
// of a master; the standard does not tie an instance to the thread that made it. The
// `Fmu` it borrows is `Sync` (its library is only read). This lets
// `System::run_pipelined` step some instances on a second thread.
#[allow(unsafe_code)]
unsafe impl Send for Slave<'_> {}

impl Slave<'_> {
    /// Who the messages are about: `instance (model)`.
    fn who(&self) -> String {
        format!("{} ({})", self.name, self.fmu.model_name)
    }

    /// fmi2DoStep returned fmi2Pending (or a status FMI 2.0 does not define).
    #[cold]
    fn pending(&self, t: f64) -> Error {
        Error::new(ErrorKind::Status {
            element: self.name.clone(),
            call: format!("fmi2DoStep at t = {t} s"),
            status: "fmi2Pending".into(),
            message: format!(
                "{}: fmi2DoStep at t = {t} s returned fmi2Pending (or a status FMI 2.0 does not define): \
                 this master does not run steps asynchronously (canRunAsynchronuously is not supported)",
                self.who()
            ),
        })
    }

    /// Turns an FMI status error into a message with what the FMU logged.
    #[cold]
    fn fail(&self, what: &str, e: impl std::fmt::Display) -> Error {
        status_error(&self.name, &self.who(), what, e)
    }

    #[inline]
    fn check<R, E: std::fmt::Display>(&self, what: &str, r: std::result::Result<R, E>) -> Result<()> {
        match r {
            Ok(_) => Ok(()),
            Err(e) => Err(self.fail(what, e)),
        }
    }

    /// Like [`Slave::check`], the message built only on failure.
    fn check_with<R, E: std::fmt::Display>(
        &self,
        what: impl FnOnce() -> String,
        r: std::result::Result<R, E>,
    ) -> Result<()> {
        match r {
            Ok(_) => Ok(()),
            Err(e) => Err(self.fail(&what(), e)),
        }
    }

    /// FMI 2.0: fmi2DoStep returned fmi2Discard.
    #[cold]
    fn discarded(&mut self, t: f64, h: f64) -> Result<StepEnd> {
        let Versioned::Fmi2(inst) = &mut self.inst else {
            return Err(Error::new(ErrorKind::Failed("fmi2Discard from an FMI 3.0 instance".into())));
        };
        let (terminated, last) = (inst.terminated(), inst.last_successful_time());
        let said = messages::take(&self.name);
        let said = if said.is_empty() { String::new() } else { format!(": {said}") };
        let who = self.who();
        let discard =
            |message: String| Err(Error::new(ErrorKind::Discard { element: self.name.clone(), time: t, message }));
        match terminated {
            Ok(true) => match last {
                Ok(tl) if tl.is_finite() => Ok(StepEnd::Terminated(tl)),
                Ok(tl) => {
                    discard(format!("{who}: asked to terminate at t = {t} s, but its fmi2LastSuccessfulTime is {tl}{said}"))
                }
                Err(e) => discard(format!(
                    "{who}: asked to terminate at t = {t} s, but fmi2GetRealStatus(fmi2LastSuccessfulTime) returned {e}{said}"
                )),
            },
            Ok(false) => {
                let last = match last {
                    Ok(tl) => format!(", fmi2LastSuccessfulTime = {tl} s"),
                    Err(_) => String::new(),
                };
                discard(format!(
                    "{who}: fmi2DoStep from t = {t} s by h = {h} s returned fmi2Discard without asking to terminate \
                     (fmi2Terminated = false{last}): the FMU could not do this step, and this fixed-step master does \
                     not retry it with a smaller one; the results end at t = {t} s{said}"
                ))
            }
            Err(e) => discard(format!(
                "{who}: fmi2DoStep at t = {t} s returned fmi2Discard, and fmi2GetBooleanStatus(fmi2Terminated) \
                 returned {e}{said}"
            )),
        }
    }
}

// The master is generic over `Instance`, so it is compiled in the crate that uses it;
// the per-step calls below are `#[inline]` so that they inline into its loop across
// the crate boundary (without it: 39 more instructions per communication point of a
// two-element system, counted with callgrind).

impl Instance for Slave<'_> {
    fn name(&self) -> &str {
        &self.name
    }
    fn variables(&self) -> &[Var] {
        &self.fmu.vars
    }
    fn var(&self, name: &str) -> Result<&Var> {
        self.fmu.var(name)
    }

    #[inline]
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<()> {
        let r = self.inst.get_real(vrs, out);
        self.check(self.inst.call("fmi2GetReal"), r)
    }
    #[inline]
    fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> Result<()> {
        let r = self.inst.get_integer(vrs, out);
        self.check(self.inst.call("fmi2GetInteger"), r)
    }
    #[inline]
    fn get_boolean(&mut self, vrs: &[u32], out: &mut [i32]) -> Result<()> {
        let r = self.inst.get_boolean(vrs, out);
        self.check(self.inst.call("fmi2GetBoolean"), r)
    }
    fn get_string(&mut self, vrs: &[u32], out: &mut [String]) -> Result<()> {
        let r = self.inst.get_string(vrs, out);
        self.check(self.inst.call("fmi2GetString"), r)
    }
    #[inline]
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        let r = self.inst.set_real(vrs, values);
        self.check("setting the inputs", r)
    }
    #[inline]
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<()> {
        let r = self.inst.set_integer(vrs, values);
        self.check("setting the inputs", r)
    }
    #[inline]
    fn set_boolean(&mut self, vrs: &[u32], values: &[i32]) -> Result<()> {
        let r = self.inst.set_boolean(vrs, values);
        self.check("setting the inputs", r)
    }
    fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> Result<()> {
        let mut c = Vec::with_capacity(values.len());
        for v in values {
            c.push(CString::new(*v).map_err(|_| {
                Error::new(ErrorKind::Settable(format!(
                    "{}: a String value for value reference {vrs:?} contains a NUL character",
                    self.name
                )))
            })?);
        }
        let r = self.inst.set_string(vrs, &c);
        self.check("setting the inputs", r)
    }

    /// One value, its errors naming the variable.
    fn set(&mut self, var: &Var, value: &Value) -> Result<()> {
        let vr = [var.vr];
        let r = match scalar(&self.name, var, value)? {
            Scalar::String(text) => {
                let c = CString::new(text).map_err(|_| {
                    Error::new(ErrorKind::Settable(format!(
                        "{}: the value for {} contains a NUL character",
                        self.name, var.name
                    )))
                })?;
                self.inst.set_string(&vr, &[c])
            }
            Scalar::Real(x) => self.inst.set_real(&vr, &[x]),
            Scalar::Integer(n) => self.inst.set_integer(&vr, &[n]),
            Scalar::Boolean(b) => self.inst.set_boolean(&vr, &[b as i32]),
        };
        self.check_with(|| format!("setting '{}'", var.name), r)
    }

    fn setup(&mut self, start: f64, stop: f64) -> Result<()> {
        let r = self.inst.enter_initialization_mode(None, start, stop);
        r.map_err(|(call, e)| self.fail(call, e))
    }

    fn exit_init(&mut self) -> Result<()> {
        let r = self.inst.exit_initialization_mode();
        self.check(self.inst.call("fmi2ExitInitializationMode"), r)
    }

    /// One communication step. FMI 2.0 §4.2.3: `fmi2Discard` with
    /// `fmi2GetBooleanStatus(fmi2Terminated)` true is the FMU asking to end the
    /// simulation at `fmi2GetRealStatus(fmi2LastSuccessfulTime)`; a Discard without it
    /// means the FMU could not do this step, which a fixed-step master cannot retry
    /// with a smaller one; `fmi2Pending` (an asynchronous step) is not supported.
    /// FMI 3.0: `terminateSimulation` ends the simulation at `lastSuccessfulTime`; an
    /// early return at t_e is kept as an event and the step goes on from t_e.
    // Always inlined into the master's step loops (one call per element and step);
    // everything but the common case is in cold functions.
    #[inline(always)]
    fn do_step(&mut self, t: f64, h: f64) -> Result<StepEnd> {
        let inst = match &mut self.inst {
            Versioned::Fmi2(inst) => inst,
            Versioned::Fmi3(_) => return self.do_step_fmi3(t, h),
        };
        // The `fmi` crate knows fmi2OK…fmi2Fatal only: on fmi2Pending (or a status
        // FMI 2.0 does not define) it panics, which is caught here and reported.
        match messages::quietly(|| inst.do_step(t, h, true)) {
            Ok(Ok(Fmi2Res::Pending)) | Err(()) => Err(self.pending(t)),
            Ok(Ok(_)) => Ok(StepEnd::Done),
            Ok(Err(Fmi2Error::Discard)) => self.discarded(t, h),
            Ok(Err(e)) => Err(self.fail(&format!("fmi2DoStep at t = {t} s"), e)),
        }
    }

    fn terminate(&mut self) -> Result<()> {
        let r = self.inst.terminate();
        self.check(self.inst.call("fmi2Terminate"), r)
    }

    fn take_events(&mut self) -> Vec<f64> {
        std::mem::take(&mut self.events)
    }
}

impl Slave<'_> {
    /// FMI 3.0's step: to `t + h`, through any early returns. The first call is
    /// `fmi3DoStep(t, h)` itself (t + h, one addition, is the step's end for the FMU as
    /// for the master); after an early return at t_e, `(t_e, t + h − t_e)`. An early
    /// return at or after the step's end (some FMUs report one at the end) completes
    /// the step.
    #[cold]
    fn do_step_fmi3(&mut self, t: f64, h: f64) -> Result<StepEnd> {
        let end = t + h;
        let (mut from, mut step, mut stalled) = (t, h, false);
        loop {
            let Versioned::Fmi3(inst) = &mut self.inst else { unreachable!() };
            let r = inst.do_step(from, step);
            if let Err(e) = st3(r.status) {
                return Err(self.fail(&format!("fmi3DoStep at t = {from} s"), e));
            }
            let last = r.last_successful_time;
            if r.terminate {
                return Ok(StepEnd::Terminated(last));
            }
            if !r.early_return || last >= end - 1e-12 * end.abs().max(1.0) {
                return Ok(StepEnd::Done);
            }
            if !(last >= from) {
                return Err(self.fail(
                    &format!("fmi3DoStep at t = {from} s"),
                    format!("an early return at lastSuccessfulTime = {last} s, before the step's start"),
                ));
            }
            // Two early returns in a row without progress would never end.
            if last == from && std::mem::replace(&mut stalled, true) {
                return Err(self.fail(
                    &format!("fmi3DoStep at t = {from} s"),
                    "returned early twice at the step's start without advancing",
                ));
            }
            stalled &= last == from;
            self.events.push(last);
            (from, step) = (last, end - last);
        }
    }
}
