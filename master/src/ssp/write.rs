//! Writing SSP 1.0 files: serde `Serialize` for the SSP types (through quick-xml's
//! serializer, where a field named `@x` is an attribute and any other field a child
//! element), and `write_ssp` for the whole archive.
//!
//! What fmpy 0.3 needs beyond the schema: `version="1.0"` on the description and on every
//! parameter set, a `name` on both, parameter sets referenced by a `source` path inside the
//! archive, and connectors only for variables that are connected (fmpy looks up a
//! connection for every input connector it finds).

use std::io::Write;
use std::path::Path;

use serde::ser::{Serialize, SerializeStruct, Serializer};

use super::*;

const XML_DECLARATION: &str = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";

/// A list written as a wrapper element holding one element per item.
struct Wrapped<'a, T>(&'static str, &'a [T]);

impl<T: Serialize> Serialize for Wrapped<'_, T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("list", 1)?;
        st.serialize_field(self.0, self.1)?;
        st.end()
    }
}

/// An element with no attributes and no content.
#[derive(serde::Serialize)]
struct Empty;

/// xs:double text: Rust's shortest round-trip form, and the schema's spelling of the
/// non-finite values.
pub(crate) fn xs_double(value: f64) -> String {
    if value.is_nan() {
        "NaN".into()
    } else if value == f64::INFINITY {
        "INF".into()
    } else if value == f64::NEG_INFINITY {
        "-INF".into()
    } else {
        format!("{value:?}")
    }
}

impl Serialize for SystemStructureDescription {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("ssd:SystemStructureDescription", 7)?;
        st.serialize_field("@xmlns:ssd", SSD_NAMESPACE)?;
        st.serialize_field("@xmlns:ssc", SSC_NAMESPACE)?;
        st.serialize_field("@xmlns:ssv", SSV_NAMESPACE)?;
        st.serialize_field("@version", "1.0")?;
        st.serialize_field("@name", &self.name)?;
        st.serialize_field("ssd:System", &self.system)?;
        if let Some(experiment) = &self.default_experiment {
            st.serialize_field("ssd:DefaultExperiment", experiment)?;
        }
        st.end()
    }
}

impl Serialize for System {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("ssd:System", 5)?;
        st.serialize_field("@name", &self.name)?;
        // The schema's order: TElement's Connectors, ParameterBindings, then TSystem's
        // Elements, Connections.
        if !self.connectors.is_empty() {
            st.serialize_field(
                "ssd:Connectors",
                &Wrapped("ssd:Connector", &self.connectors),
            )?;
        }
        if !self.parameter_bindings.is_empty() {
            st.serialize_field(
                "ssd:ParameterBindings",
                &Wrapped("ssd:ParameterBinding", &self.parameter_bindings),
            )?;
        }
        if !self.components.is_empty() {
            st.serialize_field("ssd:Elements", &Wrapped("ssd:Component", &self.components))?;
        }
        if !self.connections.is_empty() {
            st.serialize_field(
                "ssd:Connections",
                &Wrapped("ssd:Connection", &self.connections),
            )?;
        }
        st.end()
    }
}

impl Serialize for Component {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("ssd:Component", 5)?;
        st.serialize_field("@name", &self.name)?;
        if let Some(t) = &self.component_type {
            st.serialize_field("@type", t)?;
        }
        st.serialize_field("@source", &self.source)?;
        if let Some(implementation) = self.implementation {
            let name = match implementation {
                crate::importer::Interface::CoSimulation => "CoSimulation",
                crate::importer::Interface::ModelExchange => "ModelExchange",
            };
            st.serialize_field("@implementation", name)?;
        }
        if !self.connectors.is_empty() {
            st.serialize_field(
                "ssd:Connectors",
                &Wrapped("ssd:Connector", &self.connectors),
            )?;
        }
        if !self.parameter_bindings.is_empty() {
            st.serialize_field(
                "ssd:ParameterBindings",
                &Wrapped("ssd:ParameterBinding", &self.parameter_bindings),
            )?;
        }
        if let Some(value) = self.step_size_hint {
            st.serialize_field(
                "ssd:Annotations",
                &OspAnnotations {
                    annotation: OspAnnotation {
                        kind: super::OSP_ANNOTATION,
                        hint: StepSizeHint {
                            namespace: super::OSP_NAMESPACE,
                            value,
                        },
                    },
                },
            )?;
        }
        st.end()
    }
}

#[derive(serde::Serialize)]
struct OspAnnotations {
    #[serde(rename = "ssc:Annotation")]
    annotation: OspAnnotation,
}

#[derive(serde::Serialize)]
struct OspAnnotation {
    #[serde(rename = "@type")]
    kind: &'static str,
    #[serde(rename = "osp:StepSizeHint")]
    hint: StepSizeHint,
}

#[derive(serde::Serialize)]
struct StepSizeHint {
    #[serde(rename = "@xmlns:osp")]
    namespace: &'static str,
    #[serde(rename = "@value")]
    value: f64,
}

#[derive(serde::Serialize)]
struct RealType<'a> {
    #[serde(rename = "@unit", skip_serializing_if = "Option::is_none")]
    unit: Option<&'a str>,
}

#[derive(serde::Serialize)]
struct EnumerationType<'a> {
    #[serde(rename = "@name")]
    name: &'a str,
}

impl Serialize for Connector {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("ssd:Connector", 3)?;
        st.serialize_field("@name", &self.name)?;
        st.serialize_field("@kind", self.kind.as_str())?;
        match &self.connector_type {
            None => {}
            Some(ConnectorType::Real { unit }) => st.serialize_field(
                "ssc:Real",
                &RealType {
                    unit: unit.as_deref(),
                },
            )?,
            Some(ConnectorType::Integer) => st.serialize_field("ssc:Integer", &Empty)?,
            Some(ConnectorType::Boolean) => st.serialize_field("ssc:Boolean", &Empty)?,
            Some(ConnectorType::String) => st.serialize_field("ssc:String", &Empty)?,
            Some(ConnectorType::Enumeration { name }) => {
                st.serialize_field("ssc:Enumeration", &EnumerationType { name })?
            }
        }
        st.end()
    }
}

impl Serialize for Connection {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("ssd:Connection", 4)?;
        if let Some(e) = &self.start_element {
            st.serialize_field("@startElement", e)?;
        }
        st.serialize_field("@startConnector", &self.start_connector)?;
        if let Some(e) = &self.end_element {
            st.serialize_field("@endElement", e)?;
        }
        st.serialize_field("@endConnector", &self.end_connector)?;
        st.end()
    }
}

impl Serialize for ParameterBinding {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("ssd:ParameterBinding", 3)?;
        if let Some(source) = &self.source {
            st.serialize_field("@source", source)?;
        }
        if let Some(prefix) = &self.prefix {
            st.serialize_field("@prefix", prefix)?;
        }
        if let Some(values) = &self.values {
            st.serialize_field(
                "ssd:ParameterValues",
                &Wrapped("ssv:ParameterSet", std::slice::from_ref(values)),
            )?;
        }
        st.end()
    }
}

impl Serialize for DefaultExperiment {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("ssd:DefaultExperiment", 2)?;
        if let Some(t) = self.start_time {
            st.serialize_field("@startTime", &xs_double(t))?;
        }
        if let Some(t) = self.stop_time {
            st.serialize_field("@stopTime", &xs_double(t))?;
        }
        st.end()
    }
}

impl Serialize for ParameterSet {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("ssv:ParameterSet", 4)?;
        // Declared here too so the set is a complete document on its own (.ssv) and stays
        // valid when written inline in an SSD.
        st.serialize_field("@xmlns:ssv", SSV_NAMESPACE)?;
        st.serialize_field("@version", "1.0")?;
        st.serialize_field("@name", &self.name)?;
        st.serialize_field(
            "ssv:Parameters",
            &Wrapped("ssv:Parameter", &self.parameters),
        )?;
        st.end()
    }
}

#[derive(serde::Serialize)]
struct TypedValue<'a> {
    #[serde(rename = "@value")]
    value: String,
    #[serde(rename = "@unit", skip_serializing_if = "Option::is_none")]
    unit: Option<&'a str>,
}

impl Serialize for Parameter {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("ssv:Parameter", 2)?;
        st.serialize_field("@name", &self.name)?;
        let plain = |value: String| TypedValue { value, unit: None };
        match &self.value {
            ParameterValue::Real { value, unit } => st.serialize_field(
                "ssv:Real",
                &TypedValue {
                    value: xs_double(*value),
                    unit: unit.as_deref(),
                },
            )?,
            ParameterValue::Integer(v) => {
                st.serialize_field("ssv:Integer", &plain(v.to_string()))?
            }
            ParameterValue::Boolean(v) => {
                st.serialize_field("ssv:Boolean", &plain(v.to_string()))?
            }
            ParameterValue::String(v) => st.serialize_field("ssv:String", &plain(v.clone()))?,
        }
        st.end()
    }
}

fn to_xml<T: Serialize>(value: &T) -> Result<String, quick_xml::SeError> {
    let mut text = String::from(XML_DECLARATION);
    let mut serializer = quick_xml::se::Serializer::new(&mut text);
    serializer.indent(' ', 2);
    value.serialize(serializer)?;
    text.push('\n');
    Ok(text)
}

/// The text of a `SystemStructure.ssd`.
pub fn ssd_to_xml(ssd: &SystemStructureDescription) -> Result<String, SspError> {
    to_xml(ssd).map_err(|e| SspError::Write {
        path: SSD_FILE.into(),
        message: e.to_string(),
    })
}

/// The text of a `.ssv` file.
pub fn parameter_set_to_xml(set: &ParameterSet) -> Result<String, SspError> {
    to_xml(set).map_err(|e| SspError::Write {
        path: format!("parameter set `{}`", set.name),
        message: e.to_string(),
    })
}

/// Writes an SSP archive: `SystemStructure.ssd`, each parameter set as
/// `resources/<file_name>` and each FMU as `resources/<resource_name>`. Names are plain
/// file names; a parameter set's name must be its file's stem (`fig4.ssv` holds `fig4`),
/// and every component source and binding source must be among the files written, so a
/// package that would not load is never produced. The archive appears under `path` only
/// when complete (written under a temporary name beside it, then renamed).
pub fn write_ssp(
    path: &Path,
    ssd: &SystemStructureDescription,
    parameter_sets: &[(&str, &ParameterSet)],
    fmus: &[(&str, &Path)],
) -> Result<(), SspError> {
    let shown = path.display().to_string();
    let fail = |message: String| SspError::Write {
        path: shown.clone(),
        message,
    };
    let mut resources: Vec<String> = Vec::new();
    for name in parameter_sets
        .iter()
        .map(|(n, _)| *n)
        .chain(fmus.iter().map(|(n, _)| *n))
    {
        if name.is_empty() || name.contains('/') || name.contains('\\') || name == ".." {
            return Err(fail(format!(
                "resource name `{name}` is not a plain file name"
            )));
        }
        let resource = format!("resources/{name}");
        if resources.contains(&resource) {
            return Err(fail(format!("resource `{name}` given twice")));
        }
        resources.push(resource);
    }
    for (file_name, set) in parameter_sets {
        let stem = file_name.strip_suffix(".ssv").unwrap_or(file_name);
        if stem != set.name {
            return Err(fail(format!(
                "parameter set `{}` is written as `{file_name}`: its file must be `{}.ssv`",
                set.name, set.name
            )));
        }
    }
    let known = |source: &str| {
        resources
            .iter()
            .any(|r| r == source.strip_prefix("./").unwrap_or(source))
    };
    let system = &ssd.system;
    for c in &system.components {
        if !known(&c.source) {
            return Err(fail(format!(
                "component `{}` has source `{}`, which is not among the FMUs written",
                c.name, c.source
            )));
        }
    }
    let all_bindings = system.parameter_bindings.iter().chain(
        system
            .components
            .iter()
            .flat_map(|c| c.parameter_bindings.iter()),
    );
    for b in all_bindings {
        if let Some(source) = &b.source {
            if !known(source) {
                return Err(fail(format!(
                    "a parameter binding has source `{source}`, which is not among the files written"
                )));
            }
        }
    }

    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    // A package is an ordinary file for the user, not private like a temporary file.
    let temp = tempfile::Builder::new()
        .prefix(".cosim-ssp-")
        .suffix(".partial")
        .permissions(std::os::unix::fs::PermissionsExt::from_mode(0o644))
        .tempfile_in(&dir)
        .map_err(|e| {
            fail(format!(
                "cannot create a temporary file in {}: {e}",
                dir.display()
            ))
        })?;
    let mut zip = zip::ZipWriter::new(temp.as_file());
    let deflated = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    // FMUs are archives already: compressing them again gains nothing.
    let stored =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    let mut add = |name: &str, bytes: &[u8], options| -> Result<(), SspError> {
        zip.start_file(name, options)
            .and_then(|()| zip.write_all(bytes).map_err(zip::result::ZipError::Io))
            .map_err(|e| fail(format!("{name}: {e}")))
    };
    add(SSD_FILE, ssd_to_xml(ssd)?.as_bytes(), deflated)?;
    for (file_name, set) in parameter_sets {
        let text = parameter_set_to_xml(set)?;
        add(&format!("resources/{file_name}"), text.as_bytes(), deflated)?;
    }
    for (name, fmu) in fmus {
        let bytes =
            std::fs::read(fmu).map_err(|e| fail(format!("reading {}: {e}", fmu.display())))?;
        add(&format!("resources/{name}"), &bytes, stored)?;
    }
    zip.finish().map_err(|e| fail(e.to_string()))?;
    temp.as_file()
        .sync_all()
        .map_err(|e| fail(format!("flushing: {e}")))?;
    temp.persist(path).map_err(|e| fail(e.error.to_string()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn doubles_use_the_schema_spelling_and_round_trip() {
        assert_eq!(xs_double(f64::INFINITY), "INF");
        assert_eq!(xs_double(f64::NEG_INFINITY), "-INF");
        assert_eq!(xs_double(f64::NAN), "NaN");
        for v in [0.1, 1e-300, -2.5e21, 20.0, f64::MIN_POSITIVE] {
            let back = read::parse_double(&xs_double(v)).unwrap();
            assert_eq!(back.to_bits(), v.to_bits());
        }
        assert_eq!(read::parse_double("inf"), None, "not xs:double");
    }
}
