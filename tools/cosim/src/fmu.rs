//! FMI 2.0 Co-Simulation import: any `.fmu`, not only ours.
//!
//! The model description is read with `model-description`'s schema (the same reader
//! the FMUs' build uses); the `fmi` crate extracts the archive and loads the binary
//! (libloading). Because an FMU is untrusted input, the archive is checked *before*
//! anything is extracted, and the model description after parsing:
//! - no entry may escape the extraction folder (absolute paths, `..`), be a symlink,
//!   or make the archive decompress to more than [`MAX_UNPACKED`] bytes;
//! - `modelDescription.xml` is read for its `fmiVersion` first: an FMI 1.0 or 3.0 FMU
//!   is named as such; then it must parse (the `fmi` crate, which reads it too for its
//!   loader, refuses unknown elements and types), have a Co-Simulation interface,
//!   unique variable names and no value reference shared between variables that can
//!   be set (the variables themselves: [`crate::variables`]);
//! - the binary for this platform (`binaries/linux64/<modelIdentifier>.so`) must exist;
//! - `fmi2Instantiate` must accept the GUID (an FMU built for another interface version
//!   returns NULL; the message the FMU logged is reported).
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
        instance::{CoSimulation, Common, InstanceCS},
        Fmi2Error, Fmi2Res,
    },
    traits::FmiImport,
};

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
    /// Model Exchange, if the FMU offers it: see [`crate::me`].
    pub model_exchange: Option<crate::me::Interface>,
    /// Whether the FMU offers Co-Simulation.
    pub co_simulation: bool,
    pub vars: Vec<Var>,
    by_name: HashMap<String, usize>,
    import: Fmi2Import,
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
        crate::variables::check_version(&crate::variables::fmi_version(&xml)?)?;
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
        let lib = import.shared_lib_path(&id).map_err(|e| Error::new(ErrorKind::Archive(e.to_string())))?;
        if !import.archive_path().join(&lib).is_file() {
            fail!(Archive, "no binary for this platform: {} is missing", lib.display());
        }
        let vars = crate::variables::vars(&md);
        let mut by_name = HashMap::new();
        for (i, v) in vars.iter().enumerate() {
            if by_name.insert(v.name.clone(), i).is_some() {
                fail!(ModelDescription, "variable name '{}' is declared twice", v.name);
            }
        }
        check_value_references(&vars)?;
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
            by_name,
            import,
        })
    }

    pub fn var(&self, name: &str) -> Result<&Var> {
        self.by_name
            .get(name)
            .map(|&i| &self.vars[i])
            .ok_or_else(|| Error::new(ErrorKind::Connection(format!("{} has no variable '{name}'", self.model_name))))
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
        let inst = self.instantiated(instance_name, |i| i.instantiate_cs(instance_name, false, logging_on))?;
        Ok(Slave { fmu: self, inst, name: instance_name.to_string() })
    }

    /// `make(import)` under `instance_name`, its failure with what the FMU logged.
    pub(crate) fn instantiated<T, E: std::fmt::Display>(
        &self,
        instance_name: &str,
        make: impl FnOnce(&Fmi2Import) -> std::result::Result<T, E>,
    ) -> Result<T> {
        messages::install();
        if instance_name.contains('\0') {
            fail!(Connection, "instance name contains NUL");
        }
        messages::clear(instance_name);
        make(&self.import).map_err(|e| {
            let said = messages::take(instance_name);
            Error::new(ErrorKind::Status {
                element: instance_name.to_string(),
                call: "fmi2Instantiate".into(),
                status: e.to_string(),
                message: format!(
                    "{}: fmi2Instantiate of '{instance_name}' failed ({e}){}",
                    self.path.display(),
                    if said.is_empty() { String::new() } else { format!(": {said}") }
                ),
            })
        })
    }
}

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

/// The error of `what` returning `e` on instance `name` (`who`: it and its model), with
/// what the FMU logged.
#[cold]
pub(crate) fn status_error(name: &str, who: &str, what: &str, e: Fmi2Error) -> Error {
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

/// A Co-Simulation instance of an [`Fmu`].
pub struct Slave<'a> {
    pub fmu: &'a Fmu,
    inst: InstanceCS,
    pub name: String,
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
    fn fail(&self, what: &str, e: Fmi2Error) -> Error {
        status_error(&self.name, &self.who(), what, e)
    }

    #[inline]
    fn check(&self, what: &str, r: std::result::Result<Fmi2Res, Fmi2Error>) -> Result<()> {
        match r {
            Ok(_) => Ok(()),
            Err(e) => Err(self.fail(what, e)),
        }
    }

    /// Like [`Slave::check`], the message built only on failure.
    fn check_with(&self, what: impl FnOnce() -> String, r: std::result::Result<Fmi2Res, Fmi2Error>) -> Result<()> {
        match r {
            Ok(_) => Ok(()),
            Err(e) => Err(self.fail(&what(), e)),
        }
    }

    #[cold]
    fn discarded(&mut self, t: f64, h: f64) -> Result<StepEnd> {
        let said = messages::take(&self.name);
        let said = if said.is_empty() { String::new() } else { format!(": {said}") };
        let who = self.who();
        let discard =
            |message: String| Err(Error::new(ErrorKind::Discard { element: self.name.clone(), time: t, message }));
        match self.inst.terminated() {
            Ok(true) => match self.inst.last_successful_time() {
                Ok(tl) if tl.is_finite() => Ok(StepEnd::Terminated(tl)),
                Ok(tl) => {
                    discard(format!("{who}: asked to terminate at t = {t} s, but its fmi2LastSuccessfulTime is {tl}{said}"))
                }
                Err(e) => discard(format!(
                    "{who}: asked to terminate at t = {t} s, but fmi2GetRealStatus(fmi2LastSuccessfulTime) returned {e}{said}"
                )),
            },
            Ok(false) => {
                let last = match self.inst.last_successful_time() {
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
        self.check("fmi2GetReal", r)
    }
    #[inline]
    fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> Result<()> {
        let r = self.inst.get_integer(vrs, out);
        self.check("fmi2GetInteger", r)
    }
    #[inline]
    fn get_boolean(&mut self, vrs: &[u32], out: &mut [i32]) -> Result<()> {
        let r = self.inst.get_boolean(vrs, out);
        self.check("fmi2GetBoolean", r)
    }
    fn get_string(&mut self, vrs: &[u32], out: &mut [String]) -> Result<()> {
        let mut buf = vec![CString::default(); vrs.len()];
        let r = self.inst.get_string(vrs, &mut buf);
        self.check("fmi2GetString", r.map(|_| Fmi2Res::OK))?;
        for (o, c) in out.iter_mut().zip(buf) {
            *o = c.to_string_lossy().into_owned();
        }
        Ok(())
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
        self.check("setting the inputs", r.map(|_| Fmi2Res::OK))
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
                self.inst.set_string(&vr, &[c]).map(|_| Fmi2Res::OK)
            }
            Scalar::Real(x) => self.inst.set_real(&vr, &[x]),
            Scalar::Integer(i) => self.inst.set_integer(&vr, &[i]),
            Scalar::Boolean(b) => self.inst.set_boolean(&vr, &[b as i32]),
        };
        self.check_with(|| format!("setting '{}'", var.name), r)
    }

    fn setup(&mut self, start: f64, stop: f64) -> Result<()> {
        let r = self.inst.setup_experiment(None, start, Some(stop));
        self.check("fmi2SetupExperiment", r)?;
        let r = Common::enter_initialization_mode(&mut self.inst);
        self.check("fmi2EnterInitializationMode", r)
    }

    fn exit_init(&mut self) -> Result<()> {
        let r = Common::exit_initialization_mode(&mut self.inst);
        self.check("fmi2ExitInitializationMode", r)
    }

    /// One communication step. FMI 2.0 §4.2.3: `fmi2Discard` with
    /// `fmi2GetBooleanStatus(fmi2Terminated)` true is the FMU asking to end the
    /// simulation at `fmi2GetRealStatus(fmi2LastSuccessfulTime)`; a Discard without it
    /// means the FMU could not do this step, which a fixed-step master cannot retry
    /// with a smaller one; `fmi2Pending` (an asynchronous step) is not supported.
    // Always inlined into the master's step loops (one call per element and step);
    // everything but the common case is in cold functions.
    #[inline(always)]
    fn do_step(&mut self, t: f64, h: f64) -> Result<StepEnd> {
        // The `fmi` crate knows fmi2OK…fmi2Fatal only: on fmi2Pending (or a status
        // FMI 2.0 does not define) it panics, which is caught here and reported.
        let inst = &mut self.inst;
        match messages::quietly(|| inst.do_step(t, h, true)) {
            Ok(Ok(Fmi2Res::Pending)) | Err(()) => Err(self.pending(t)),
            Ok(Ok(_)) => Ok(StepEnd::Done),
            Ok(Err(Fmi2Error::Discard)) => self.discarded(t, h),
            Ok(Err(e)) => Err(self.fail(&format!("fmi2DoStep at t = {t} s"), e)),
        }
    }

    fn terminate(&mut self) -> Result<()> {
        let r = Common::terminate(&mut self.inst);
        self.check("fmi2Terminate", r)
    }
}
