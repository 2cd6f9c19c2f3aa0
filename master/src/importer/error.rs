//! Everything that can go wrong between an `.fmu` path and a live instance.

use std::path::{Path, PathBuf};

use thiserror::Error;

#[derive(Debug, Error)]
pub enum ImportError {
    #[error("cannot open FMU {}: {source}", .path.display())]
    Open {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{} is not an FMU: not a zip archive ({source})", .path.display())]
    NotAZip {
        path: PathBuf,
        #[source]
        source: zip::result::ZipError,
    },
    #[error("FMU {}: entry {entry:?} would be written outside the unpack directory ({reason})", .path.display())]
    UnsafeEntry {
        path: PathBuf,
        entry: String,
        reason: &'static str,
    },
    #[error("FMU {}: cannot unpack entry {entry:?}: {source}", .path.display())]
    Unpack {
        path: PathBuf,
        entry: String,
        #[source]
        source: std::io::Error,
    },
    #[error("FMU {} has no modelDescription.xml (expected {})", .path.display(), .expected.display())]
    MissingModelDescription { path: PathBuf, expected: PathBuf },
    #[error("cannot read {}: {source}", .path.display())]
    ReadModelDescription {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("invalid model description {}: {source}", .path.display())]
    ModelDescription {
        path: PathBuf,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    #[error("FMU {} does not support Co-Simulation (no <CoSimulation> element)", .path.display())]
    NotCoSimulation { path: PathBuf },
    #[error("FMU {} does not support Model Exchange (no <ModelExchange> element)", .path.display())]
    NotModelExchange { path: PathBuf },
    /// A description a Model Exchange run cannot integrate: a derivative without its state.
    #[error("{}: {message}", .path.display())]
    ModelExchangeDescription { path: PathBuf, message: String },
    #[error("FMU binary {} is missing; binaries/ contains: {}", .expected.display(), list(.found))]
    MissingBinary {
        expected: PathBuf,
        found: Vec<String>,
    },
    /// `reason` is the dynamic loader's message without its leading path, which is the
    /// temporary unpack directory's and would hide the FMU's name.
    #[error("cannot load FMU binary {}: {reason}", .path.display())]
    LoadLibrary { path: PathBuf, reason: String },
    #[error("FMU binary {} does not export {symbol}", .path.display())]
    MissingSymbol { path: PathBuf, symbol: &'static str },
    #[error("FMU binary {}: {function} returned {found:?}, expected {expected:?}", .path.display())]
    IncompatibleBinary {
        path: PathBuf,
        function: &'static str,
        found: String,
        expected: &'static str,
    },
    #[error("invalid {what} {value:?}: {reason}")]
    InvalidArgument {
        what: &'static str,
        value: String,
        reason: &'static str,
    },
    #[error("fmi2Instantiate of {instance:?} from {} returned NULL{}", .path.display(), messages(.log))]
    InstantiateFailed {
        instance: String,
        path: PathBuf,
        /// What the FMU logged during the attempt, one message a line.
        log: Vec<String>,
    },
    #[error("FMU {fmu} has no variable named {name:?}")]
    UnknownVariable { fmu: String, name: String },
    /// An FMI 3.0 description that parses but cannot be laid out as variables: a dimension
    /// without a size, a value reference used twice, ...
    #[error("invalid model description {}: {message}", .path.display())]
    Fmi3Layout { path: PathBuf, message: String },
    #[error("FMU {} offers only {offers}, not Co-Simulation (no <CoSimulation> element)", .path.display())]
    Fmi3NotCoSimulation { path: PathBuf, offers: String },
    #[error("{function} of {instance:?} from {} returned NULL{}", .path.display(), messages(.log))]
    Fmi3InstantiateFailed {
        function: &'static str,
        instance: String,
        path: PathBuf,
        log: Vec<String>,
    },
    /// An FMI 3.0 instance whose logging could not be set up: it refused both to switch
    /// its trace categories off and to switch all of them off.
    #[error("FMU {}: {source}", .path.display())]
    Fmi3Logging {
        path: PathBuf,
        #[source]
        source: crate::slave::SlaveError,
    },
    /// An FMI 3.0 instance that did not take its structural parameters in Configuration
    /// Mode.
    #[error("FMU {}: {source}", .path.display())]
    Fmi3Configuration {
        path: PathBuf,
        #[source]
        source: crate::slave::SlaveError,
    },
    /// An FMI 1.0 binary lacks a function every run calls (named with its prefix).
    #[error("FMU binary {} does not export {symbol}", .path.display())]
    Fmi1MissingSymbol { path: PathBuf, symbol: String },
    /// FMI 1.0 names the interface by the `Implementation` element: one FMU is one or the
    /// other.
    #[error("FMU {} is an FMI 1.0 Model Exchange FMU (its description has no Implementation element), so it does not support Co-Simulation", .path.display())]
    Fmi1NotCoSimulation { path: PathBuf },
    #[error("FMU {} is an FMI 1.0 Co-Simulation FMU (its description has an Implementation element), so it does not support Model Exchange", .path.display())]
    Fmi1NotModelExchange { path: PathBuf },
    #[error("{call} of {instance:?} from {} returned NULL{}", .path.display(), messages(.log))]
    Fmi1InstantiateFailed {
        /// `fmiInstantiateSlave` or `fmiInstantiateModel`.
        call: &'static str,
        instance: String,
        path: PathBuf,
        log: Vec<String>,
    },
    #[error("FMU {} is an FMI {version} FMU; {what}", .path.display())]
    WrongVersion {
        path: PathBuf,
        version: &'static str,
        what: &'static str,
    },
}

impl ImportError {
    /// Every file the error names, for [`ImportError::shown_from`].
    fn paths_mut(&mut self) -> Vec<&mut PathBuf> {
        match self {
            ImportError::Open { path, .. }
            | ImportError::NotAZip { path, .. }
            | ImportError::UnsafeEntry { path, .. }
            | ImportError::Unpack { path, .. }
            | ImportError::ReadModelDescription { path, .. }
            | ImportError::ModelDescription { path, .. }
            | ImportError::NotCoSimulation { path }
            | ImportError::NotModelExchange { path }
            | ImportError::ModelExchangeDescription { path, .. }
            | ImportError::LoadLibrary { path, .. }
            | ImportError::MissingSymbol { path, .. }
            | ImportError::IncompatibleBinary { path, .. }
            | ImportError::InstantiateFailed { path, .. }
            | ImportError::Fmi3Layout { path, .. }
            | ImportError::Fmi3NotCoSimulation { path, .. }
            | ImportError::Fmi3InstantiateFailed { path, .. }
            | ImportError::Fmi3Logging { path, .. }
            | ImportError::Fmi3Configuration { path, .. }
            | ImportError::WrongVersion { path, .. }
            | ImportError::Fmi1MissingSymbol { path, .. }
            | ImportError::Fmi1NotCoSimulation { path }
            | ImportError::Fmi1NotModelExchange { path }
            | ImportError::Fmi1InstantiateFailed { path, .. } => vec![path],
            ImportError::MissingModelDescription { path, expected } => vec![path, expected],
            ImportError::MissingBinary { expected, .. } => vec![expected],
            ImportError::InvalidArgument { .. } | ImportError::UnknownVariable { .. } => Vec::new(),
        }
    }

    /// The error with every file under `from` named as under `to` instead: the user's
    /// name for what the master opened under another (an FMU unpacked to a temporary
    /// folder, named as the archive it came from).
    pub fn shown_from(mut self, from: &Path, to: &Path) -> ImportError {
        for path in self.paths_mut() {
            if let Ok(inner) = path.strip_prefix(from) {
                *path = if inner.as_os_str().is_empty() {
                    to.to_path_buf()
                } else {
                    to.join(inner)
                };
            }
        }
        self
    }
}

fn list(found: &[String]) -> String {
    if found.is_empty() {
        "nothing".to_owned()
    } else {
        found.join(", ")
    }
}

fn messages(log: &[String]) -> String {
    if log.is_empty() {
        " (it logged nothing)".to_owned()
    } else {
        format!("; it logged: {}", log.join(" | "))
    }
}
