//! The errors the library returns: one enum, a named variant for each way an import or
//! a run can fail, so that a caller can tell a refused FMU from an FMU that failed
//! mid-run. Each message is the one line a user reads; the context variants keep the
//! chain (`{:#}` in anyhow prints `context: cause`).

/// A caller's own error passed through the library (a [`crate::master::Recorder`]'s).
pub type BoxError = Box<dyn std::error::Error + Send + Sync>;

pub type Result<T, E = Error> = std::result::Result<T, E>;

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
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
        source: Box<Error>,
    },
    /// The recorder's own error (a full disk, a closed pipe).
    #[error("{0}")]
    Recorder(BoxError),
    #[error(transparent)]
    Io(#[from] std::io::Error),
    #[error(transparent)]
    Zip(#[from] zip::result::ZipError),
    /// `context`, because of `source` (as anyhow's `context`).
    #[error("{context}")]
    Context {
        context: String,
        #[source]
        source: Box<Error>,
    },
}

impl Error {
    /// Wraps the error with a line of context.
    pub fn context(self, context: impl Into<String>) -> Error {
        Error::Context { context: context.into(), source: Box::new(self) }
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
        match self {
            Error::Context { source, .. } => source.root(),
            e => e,
        }
    }

    /// Whether the message already names the element and the time (the importer's
    /// status and discard errors do).
    pub(crate) fn names_element(&self) -> bool {
        matches!(self.root(), Error::Status { .. } | Error::Discard { .. } | Error::Step { .. })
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
        return Err($crate::Error::$variant(format!($($fmt)*)))
    };
}
pub(crate) use fail;
