//! The errors the library returns: an [`Error`] holds an [`ErrorKind`], one named
//! variant for each way an import or a run can fail, so that a caller can tell a
//! refused FMU from an FMU that failed mid-run. Each message is the one line a user
//! reads; the context variant keeps the chain (`{:#}` in anyhow prints `context: cause`).
//!
//! The kind is boxed so that an [`Error`] is one pointer: the master's per-step calls
//! return `Result<(), Error>` in a register. (Unboxed, 104 bytes, each returned
//! through memory: 40 more instructions per communication point of the coupled
//! system, counted with callgrind.)

/// A caller's own error passed through the library (a [`crate::master::Recorder`]'s).
pub type BoxError = Box<dyn std::error::Error + Send + Sync>;

pub type Result<T, E = Error> = std::result::Result<T, E>;

/// An error of the library: what went wrong is its [`Error::kind`].
pub struct Error(Box<ErrorKind>);

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The model description is of another FMI version (1.0, 3.0, unknown).
    #[error("{0}")]
    Version(String),
    /// The model description (or an SSD/SSV file) is malformed or breaks a rule of the
    /// standard: a missing attribute, an unknown type, a duplicate name.
    #[error("{0}")]
    ModelDescription(String),
    /// The archive is refused before extraction (paths, links, size, missing files).
    #[error("{0}")]
    Archive(String),
    /// A value the caller asked to set cannot be set: not at this stage (FMI 2.0
    /// §2.2.7), or not of the variable's type.
    #[error("{0}")]
    Settable(String),
    /// The system's wiring: unknown elements or variables, an input connected twice, a
    /// connection to something that is not an output.
    #[error("{0}")]
    Connection(String),
    /// The experiment cannot be run as given (step, stop time, master inputs).
    #[error("{0}")]
    Experiment(String),
    /// `fmi2Discard` from a step without the FMU asking to terminate: this fixed-step
    /// master does not retry with a smaller step.
    #[error("{message}")]
    Discard { element: String, time: f64, message: String },
    /// An FMI function returned an error status (`fmi2Error`, `fmi2Fatal`, or
    /// `fmi2Pending`, which this master does not support), with what the FMU logged.
    #[error("{message}")]
    Status { element: String, call: String, status: String, message: String },
    /// An in-process element's own failure (not an FMU's status).
    #[error("{0}")]
    Failed(String),
    /// A step failed in an element whose error does not itself say which and when.
    #[error("{element} failed at t = {time} s")]
    Step {
        element: String,
        time: f64,
        #[source]
        source: Error,
    },
    /// The recorder's own error (a full disk, a closed pipe).
    #[error("{0}")]
    Recorder(BoxError),
    #[error(transparent)]
    Io(std::io::Error),
    #[error(transparent)]
    Zip(zip::result::ZipError),
    /// `context`, because of `source` (as anyhow's `context`).
    #[error("{context}")]
    Context {
        context: String,
        #[source]
        source: Error,
    },
}

impl std::fmt::Debug for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.0.source()
    }
}

impl From<ErrorKind> for Error {
    fn from(kind: ErrorKind) -> Error {
        Error(Box::new(kind))
    }
}

impl From<std::io::Error> for Error {
    fn from(e: std::io::Error) -> Error {
        ErrorKind::Io(e).into()
    }
}

impl From<zip::result::ZipError> for Error {
    fn from(e: zip::result::ZipError) -> Error {
        ErrorKind::Zip(e).into()
    }
}

impl Error {
    #[cold]
    pub fn new(kind: ErrorKind) -> Error {
        kind.into()
    }

    /// What went wrong.
    pub fn kind(&self) -> &ErrorKind {
        &self.0
    }

    /// Wraps the error with a line of context.
    pub fn context(self, context: impl Into<String>) -> Error {
        Error::new(ErrorKind::Context { context: context.into(), source: self })
    }

    /// The message with its causes, `": "`-joined (what anyhow's `{:#}` prints).
    pub fn report(&self) -> String {
        let mut s = self.to_string();
        let mut e: &dyn std::error::Error = self;
        while let Some(c) = e.source() {
            s += ": ";
            s += &c.to_string();
            e = c;
        }
        s
    }

    /// The innermost error of a context chain.
    pub fn root(&self) -> &Error {
        match self.kind() {
            ErrorKind::Context { source, .. } => source.root(),
            _ => self,
        }
    }

    /// Whether the message already names the element and the time (the importer's
    /// status and discard errors do).
    pub(crate) fn names_element(&self) -> bool {
        matches!(self.root().kind(), ErrorKind::Status { .. } | ErrorKind::Discard { .. } | ErrorKind::Step { .. })
    }
}

/// `.ctx("…")` on any result whose error converts into [`Error`].
pub(crate) trait ResultExt<T> {
    fn ctx(self, context: &str) -> Result<T>;
    fn with_ctx(self, context: impl FnOnce() -> String) -> Result<T>;
}

impl<T, E: Into<Error>> ResultExt<T> for std::result::Result<T, E> {
    fn ctx(self, context: &str) -> Result<T> {
        self.map_err(|e| e.into().context(context))
    }
    fn with_ctx(self, context: impl FnOnce() -> String) -> Result<T> {
        self.map_err(|e| e.into().context(context()))
    }
}

/// `return Err(Error::$variant(format!(…)))`.
macro_rules! fail {
    ($variant:ident, $($fmt:tt)*) => {
        return Err($crate::error::Error::new($crate::error::ErrorKind::$variant(format!($($fmt)*))))
    };
}
pub(crate) use fail;
