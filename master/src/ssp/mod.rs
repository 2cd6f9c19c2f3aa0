//! SSP 1.0: the system structure (`SystemStructure.ssd`) and parameter values (`.ssv`)
//! as plain types, read from an `.ssp` archive or a directory, and written back in a form
//! fmpy's `simulate_ssp` and the SSP 1.0 schemas accept.
//!
//! Only what a flat system of FMUs needs is modelled: components, their connectors,
//! connections between them, parameter bindings and the default experiment. Anything the
//! master cannot honour (nested systems, connections to the system's own connectors,
//! connection transformations, parameter mappings) is reported rather than ignored.

mod read;
mod write;
pub(crate) mod xml;

use std::path::{Path, PathBuf};

use thiserror::Error;

pub use write::{parameter_set_to_xml, ssd_to_xml, write_ssp};

pub const SSD_NAMESPACE: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
pub const SSC_NAMESPACE: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
pub const SSV_NAMESPACE: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";
/// The file an SSP archive (or directory) must hold at its root.
pub const SSD_FILE: &str = "SystemStructure.ssd";
pub const FMU_MIME_TYPE: &str = "application/x-fmu-sharedlibrary";

#[derive(Clone, Debug, PartialEq)]
pub struct SystemStructureDescription {
    pub name: String,
    pub system: System,
    pub default_experiment: Option<DefaultExperiment>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct System {
    pub name: String,
    /// The system's own connectors; connections to them are not supported by the master,
    /// but they are kept so a description round-trips.
    pub connectors: Vec<Connector>,
    /// Bindings on the system: parameter names are `instance.variable`.
    pub parameter_bindings: Vec<ParameterBinding>,
    pub components: Vec<Component>,
    pub connections: Vec<Connection>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Component {
    pub name: String,
    /// A URI relative to the SSP's root, e.g. `resources/TwoLinkArm.fmu`.
    pub source: String,
    /// The MIME type; `None` means the standard's default, an FMU.
    pub component_type: Option<String>,
    /// The FMI interface the SSD asks for (`implementation`: `CoSimulation` or
    /// `ModelExchange`); `None` for the standard's `any`, which leaves it to the master.
    pub implementation: Option<crate::importer::Interface>,
    pub connectors: Vec<Connector>,
    /// Bindings on a component: parameter names are the variable names, or
    /// `instance.variable` as in the system's parameter sets.
    pub parameter_bindings: Vec<ParameterBinding>,
    /// The step this component is meant to take, from the Open Simulation Platform's
    /// annotation (`<ssc:Annotation type="com.opensimulationplatform">` holding
    /// `<osp:StepSizeHint value="…"/>`), as libcosim reads it.
    pub step_size_hint: Option<f64>,
}

/// The annotation type under which the Open Simulation Platform's tools put their own.
pub const OSP_ANNOTATION: &str = "com.opensimulationplatform";
/// The namespace of its elements, declared where we write one.
pub const OSP_NAMESPACE: &str = "http://opensimulationplatform.com/SSP/OSPAnnotations";

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConnectorKind {
    Input,
    Output,
    Parameter,
    CalculatedParameter,
    Inout,
}

impl ConnectorKind {
    pub fn as_str(self) -> &'static str {
        match self {
            ConnectorKind::Input => "input",
            ConnectorKind::Output => "output",
            ConnectorKind::Parameter => "parameter",
            ConnectorKind::CalculatedParameter => "calculatedParameter",
            ConnectorKind::Inout => "inout",
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum ConnectorType {
    Real { unit: Option<String> },
    Integer,
    Boolean,
    String,
    Enumeration { name: String },
}

impl ConnectorType {
    pub fn type_name(&self) -> &'static str {
        match self {
            ConnectorType::Real { .. } => "Real",
            ConnectorType::Integer => "Integer",
            ConnectorType::Boolean => "Boolean",
            ConnectorType::String => "String",
            ConnectorType::Enumeration { .. } => "Enumeration",
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Connector {
    pub name: String,
    pub kind: ConnectorKind,
    /// SSP 1.0 lets the type be left to the component's model description.
    pub connector_type: Option<ConnectorType>,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Connection {
    /// `None` is the enclosing system itself.
    pub start_element: Option<String>,
    pub start_connector: String,
    pub end_element: Option<String>,
    pub end_connector: String,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ParameterBinding {
    /// A referenced `.ssv` file, relative to the SSP's root (`resources/fig4.ssv`).
    pub source: Option<String>,
    /// A prefix the parameter names in the set carry and the binding strips.
    pub prefix: Option<String>,
    /// Parameter values given inline (`<ssd:ParameterValues>`).
    pub values: Option<ParameterSet>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DefaultExperiment {
    pub start_time: Option<f64>,
    pub stop_time: Option<f64>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ParameterSet {
    pub name: String,
    pub parameters: Vec<Parameter>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Parameter {
    pub name: String,
    pub value: ParameterValue,
}

#[derive(Clone, Debug, PartialEq)]
pub enum ParameterValue {
    Real { value: f64, unit: Option<String> },
    Integer(i32),
    Boolean(bool),
    String(String),
}

impl ParameterValue {
    pub fn type_name(&self) -> &'static str {
        match self {
            ParameterValue::Real { .. } => "Real",
            ParameterValue::Integer(_) => "Integer",
            ParameterValue::Boolean(_) => "Boolean",
            ParameterValue::String(_) => "String",
        }
    }
}

/// Parameter values from one binding, with where they came from for messages.
#[derive(Clone, Debug, PartialEq)]
pub struct ResolvedBinding {
    /// The component the binding sits on; `None` for the system.
    pub component: Option<String>,
    /// The file the values were read from (`SystemStructure.ssd` when inline).
    pub file: String,
    pub prefix: Option<String>,
    pub set: ParameterSet,
}

/// A `.ssv` file found in `resources/`, selectable by its ParameterSet name.
#[derive(Clone, Debug, PartialEq)]
pub struct NamedParameterSet {
    /// Relative to the SSP's root, e.g. `resources/fig6.ssv`.
    pub file: String,
    pub set: ParameterSet,
}

#[derive(Debug, Error)]
pub enum SspError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: not a readable SSP archive: {source}")]
    Zip {
        path: String,
        #[source]
        source: zip::result::ZipError,
    },
    #[error("{file}: malformed XML: {message}")]
    Xml { file: String, message: String },
    #[error("{file}: {context}: {message}")]
    Invalid {
        file: String,
        context: String,
        message: String,
    },
    #[error("{file}: {context}: not supported by this master: {what}")]
    Unsupported {
        file: String,
        context: String,
        what: String,
    },
    #[error("{path}: writing the SSP failed: {message}")]
    Write { path: String, message: String },
}

/// An opened SSP: the description, every parameter binding with its values loaded, and
/// the parameter sets under `resources/`. An archive is extracted to a temporary
/// directory that lives as long as this value, so the FMUs can be loaded from files.
#[derive(Debug)]
pub struct Ssp {
    /// The path as given (archive or directory), for messages.
    pub origin: PathBuf,
    /// The directory holding `SystemStructure.ssd` and `resources/`.
    pub root: PathBuf,
    pub ssd: SystemStructureDescription,
    /// In document order: system bindings first, then each component's.
    pub bindings: Vec<ResolvedBinding>,
    pub parameter_sets: Vec<NamedParameterSet>,
    /// Elements of the SSD's namespace that SSP 1.0 does not define, each as "`<X>` in
    /// `<Parent>`" (a misspelling the reader would take for an absent element).
    pub unknown_elements: Vec<String>,
    _extracted: Option<crate::scratch::ScratchDir>,
}

impl Ssp {
    /// Opens an `.ssp` archive, a directory holding `SystemStructure.ssd`, or an `.ssd`
    /// file directly (its resources are then looked up beside it).
    pub fn open(path: &Path) -> Result<Ssp, SspError> {
        let shown = path.display().to_string();
        let metadata = std::fs::metadata(path).map_err(|source| SspError::Io {
            path: shown.clone(),
            source,
        })?;
        let (root, ssd_path, extracted) = if metadata.is_dir() {
            (path.to_path_buf(), path.join(SSD_FILE), None)
        } else if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("ssd"))
        {
            let dir = path
                .parent()
                .map(Path::to_path_buf)
                .unwrap_or_else(|| PathBuf::from("."));
            (dir, path.to_path_buf(), None)
        } else {
            let dir = extract(path)?;
            (
                dir.path().to_path_buf(),
                dir.path().join(SSD_FILE),
                Some(dir),
            )
        };
        let ssd_label = if extracted.is_some() || metadata.is_dir() {
            format!("{shown}/{SSD_FILE}")
        } else {
            shown.clone()
        };
        let text = std::fs::read_to_string(&ssd_path).map_err(|source| SspError::Io {
            path: ssd_label.clone(),
            source,
        })?;
        let ssd = read::ssd_from_xml(&text, &ssd_label)?;
        let unknown_elements = read::unknown_ssd_elements(&text)
            .into_iter()
            .map(|e| format!("{ssd_label}: unknown {e}"))
            .collect();
        let mut ssp = Ssp {
            origin: path.to_path_buf(),
            root,
            ssd,
            bindings: Vec::new(),
            parameter_sets: Vec::new(),
            unknown_elements,
            _extracted: extracted,
        };
        ssp.bindings = ssp.resolve_bindings(&ssd_label)?;
        ssp.parameter_sets = ssp.find_parameter_sets()?;
        Ok(ssp)
    }

    /// The label used in messages for a file inside the SSP.
    pub fn label(&self, relative: &str) -> String {
        format!("{}/{}", self.origin.display(), relative)
    }

    /// A file of the SSP as messages name it: under the SSP's own path (`ArmControl.ssp/
    /// resources/TwoLinkArm.fmu`), not under the folder it was unpacked to.
    pub fn shown_path(&self, path: &Path) -> PathBuf {
        match path.strip_prefix(&self.root) {
            Ok(inner) => self.origin.join(inner),
            Err(_) => path.to_path_buf(),
        }
    }

    /// The file a relative `source` URI names, refusing anything that leaves the SSP.
    pub fn resource_path(&self, source: &str, context: &str) -> Result<PathBuf, SspError> {
        let relative = relative_source(source).ok_or_else(|| SspError::Unsupported {
            file: self.label(SSD_FILE),
            context: context.to_string(),
            what: format!("source `{source}` (only relative paths inside the SSP)"),
        })?;
        let path = self.root.join(relative);
        // A directory: an FMU unpacked where it lay in the archive (see `extract`), or one a
        // user unpacked.
        if !path.is_file() && !path.is_dir() {
            return Err(SspError::Invalid {
                file: self.label(SSD_FILE),
                context: context.to_string(),
                message: format!("source `{source}` is not in the SSP"),
            });
        }
        Ok(path)
    }

    pub fn parameter_set(&self, name: &str) -> Option<&NamedParameterSet> {
        self.parameter_sets.iter().find(|s| s.set.name == name)
    }

    fn resolve_bindings(&self, ssd_label: &str) -> Result<Vec<ResolvedBinding>, SspError> {
        let system = &self.ssd.system;
        let on_system = system.parameter_bindings.iter().map(|b| (None, b));
        let on_components = system.components.iter().flat_map(|c| {
            c.parameter_bindings
                .iter()
                .map(move |b| (Some(c.name.as_str()), b))
        });
        let mut resolved = Vec::new();
        for (component, binding) in on_system.chain(on_components) {
            let context = match component {
                Some(name) => format!("component `{name}`, parameter binding"),
                None => format!("system `{}`, parameter binding", system.name),
            };
            let mut push = |file: String, set: ParameterSet| {
                resolved.push(ResolvedBinding {
                    component: component.map(str::to_string),
                    file,
                    prefix: binding.prefix.clone(),
                    set,
                })
            };
            if let Some(source) = &binding.source {
                let path = self.resource_path(source, &context)?;
                push(
                    self.label(source),
                    read_ssv_file(&path, &self.label(source))?,
                );
            }
            if let Some(set) = &binding.values {
                push(ssd_label.to_string(), set.clone());
            }
        }
        Ok(resolved)
    }

    fn find_parameter_sets(&self) -> Result<Vec<NamedParameterSet>, SspError> {
        let dir = self.root.join("resources");
        let entries = match std::fs::read_dir(&dir) {
            Ok(entries) => entries,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(source) => {
                return Err(SspError::Io {
                    path: self.label("resources"),
                    source,
                })
            }
        };
        let mut sets = Vec::new();
        for entry in entries {
            let entry = entry.map_err(|source| SspError::Io {
                path: self.label("resources"),
                source,
            })?;
            let file_name = entry.file_name().to_string_lossy().into_owned();
            if !file_name.to_ascii_lowercase().ends_with(".ssv") {
                continue;
            }
            let relative = format!("resources/{file_name}");
            let set = read_ssv_file(&entry.path(), &self.label(&relative))?;
            sets.push(NamedParameterSet {
                file: relative,
                set,
            });
        }
        // read_dir has no defined order; listings and messages should not change between runs.
        sets.sort_by(|a, b| a.file.cmp(&b.file));
        for (i, a) in sets.iter().enumerate() {
            if let Some(b) = sets[i + 1..].iter().find(|b| b.set.name == a.set.name) {
                return Err(SspError::Invalid {
                    file: self.label(&b.file),
                    context: format!("parameter set `{}`", b.set.name),
                    message: format!("the name is also used by {}", a.file),
                });
            }
        }
        Ok(sets)
    }
}

/// Reads a `.ssv` file; `label` names it in messages.
pub fn read_ssv_file(path: &Path, label: &str) -> Result<ParameterSet, SspError> {
    let text = std::fs::read_to_string(path).map_err(|source| SspError::Io {
        path: label.to_string(),
        source,
    })?;
    read::ssv_from_xml(&text, label)
}

/// Parses the text of a `SystemStructure.ssd`; `label` names the file in messages.
pub fn parse_ssd(text: &str, label: &str) -> Result<SystemStructureDescription, SspError> {
    read::ssd_from_xml(text, label)
}

/// Parses the text of a `.ssv` file; `label` names the file in messages.
pub fn parse_ssv(text: &str, label: &str) -> Result<ParameterSet, SspError> {
    read::ssv_from_xml(text, label)
}

/// Extracts an SSP archive into a temporary directory. An FMU stored uncompressed (as SSPs
/// hold them, ours included) is not copied out: it is unpacked from where it lies in the SSP
/// into a directory of its name (`resources/A.fmu/`), which the importer opens as an
/// unpacked FMU, with the same checks on its entries as a `.fmu` file gets.
fn extract(path: &Path) -> Result<crate::scratch::ScratchDir, SspError> {
    let shown = path.display().to_string();
    let zip_error = |source| SspError::Zip {
        path: shown.clone(),
        source,
    };
    let io_error = |what: &Path, source| SspError::Io {
        path: format!("{shown}: {}", what.display()),
        source,
    };
    let file = std::fs::File::open(path).map_err(|source| SspError::Io {
        path: shown.clone(),
        source,
    })?;
    let mut archive = zip::ZipArchive::new(std::io::BufReader::new(&file)).map_err(zip_error)?;
    let dir = crate::scratch::ScratchDir::new("cosim-ssp-").map_err(|source| SspError::Io {
        path: "a temporary directory".into(),
        source,
    })?;
    for index in 0..archive.len() {
        let entry = archive.by_index_raw(index).map_err(zip_error)?;
        // As zip's own `extract`: no name that would land outside the directory.
        let Some(relative) = entry.enclosed_name() else {
            return Err(zip_error(zip::result::ZipError::InvalidArchive(
                format!(
                    "entry {:?} would be written outside the directory",
                    entry.name()
                )
                .into(),
            )));
        };
        if entry.is_symlink() {
            return Err(zip_error(zip::result::ZipError::InvalidArchive(
                format!("entry {:?} is a symbolic link", entry.name()).into(),
            )));
        }
        let target = dir.path().join(&relative);
        if entry.is_dir() {
            std::fs::create_dir_all(&target).map_err(|e| io_error(&relative, e))?;
            continue;
        }
        if let Some(parent) = target.parent() {
            std::fs::create_dir_all(parent).map_err(|e| io_error(&relative, e))?;
        }
        let is_fmu = relative
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("fmu"));
        let stored_fmu = is_fmu && entry.compression() == zip::CompressionMethod::Stored;
        let (start, len) = (entry.data_start(), entry.compressed_size());
        drop(entry);
        if stored_fmu {
            std::fs::create_dir(&target).map_err(|e| io_error(&relative, e))?;
            let unpacked = crate::importer::archive::unpack_stored(
                &file,
                start,
                len,
                &Path::new(&shown).join(&relative),
                &target,
            );
            if unpacked.is_ok() {
                continue;
            }
            // Not an FMU that unpacks: copied out as it is, so that the component using it
            // (if any does) reports the problem under its own name, as for a compressed one.
            std::fs::remove_dir_all(&target).map_err(|e| io_error(&relative, e))?;
        }
        let mut entry = archive.by_index(index).map_err(zip_error)?;
        let mut out = std::fs::File::create(&target).map_err(|e| io_error(&relative, e))?;
        std::io::copy(&mut entry, &mut out).map_err(|e| io_error(&relative, e))?;
    }
    Ok(dir)
}

/// The relative path a source URI names, or `None` for absolute paths, other schemes and
/// paths that climb out of the SSP.
fn relative_source(source: &str) -> Option<PathBuf> {
    let trimmed = source.strip_prefix("./").unwrap_or(source);
    if trimmed.is_empty() || trimmed.starts_with('/') || trimmed.contains(':') {
        return None;
    }
    let mut path = PathBuf::new();
    for part in trimmed.split('/') {
        match part {
            "" | "." => {}
            ".." => return None,
            other => path.push(other),
        }
    }
    Some(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sources_must_stay_inside_the_package() {
        assert_eq!(
            relative_source("resources/A.fmu"),
            Some(PathBuf::from("resources/A.fmu"))
        );
        assert_eq!(
            relative_source("./resources/A.fmu"),
            Some(PathBuf::from("resources/A.fmu"))
        );
        assert_eq!(relative_source("/etc/passwd"), None);
        assert_eq!(relative_source("../x.fmu"), None);
        assert_eq!(relative_source("resources/../../x.fmu"), None);
        assert_eq!(relative_source("file:///x.fmu"), None);
    }
}
