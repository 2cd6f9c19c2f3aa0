//! From the element tree to the SSP types, checking what the master relies on.

use super::xml::{self, Element};
use super::*;
use crate::importer::Interface;

struct Reader<'a> {
    file: &'a str,
}

impl Reader<'_> {
    fn invalid(&self, context: &str, message: impl Into<String>) -> SspError {
        SspError::Invalid {
            file: self.file.to_string(),
            context: context.to_string(),
            message: message.into(),
        }
    }

    fn unsupported(&self, context: &str, what: impl Into<String>) -> SspError {
        SspError::Unsupported {
            file: self.file.to_string(),
            context: context.to_string(),
            what: what.into(),
        }
    }

    fn required<'e>(&self, e: &'e Element, attr: &str, context: &str) -> Result<&'e str, SspError> {
        e.attribute(attr)
            .ok_or_else(|| self.invalid(context, format!("<{}> has no `{attr}` attribute", e.name)))
    }

    fn double(&self, e: &Element, attr: &str, context: &str) -> Result<Option<f64>, SspError> {
        e.attribute(attr)
            .map(|text| {
                parse_double(text).ok_or_else(|| {
                    self.invalid(context, format!("{attr}=\"{text}\" is not a number"))
                })
            })
            .transpose()
    }

    fn ssd(&self, root: &Element) -> Result<SystemStructureDescription, SspError> {
        let context = "SystemStructureDescription";
        if root.name != "SystemStructureDescription" {
            return Err(self.invalid(context, format!("the root element is <{}>", root.name)));
        }
        if root.namespace.as_deref() != Some(SSD_NAMESPACE) {
            return Err(self.unsupported(
                context,
                format!(
                    "namespace {} (expected SSP 1.0, {SSD_NAMESPACE})",
                    root.namespace.as_deref().unwrap_or("(none)")
                ),
            ));
        }
        let name = self.required(root, "name", context)?.to_string();
        let system = root
            .child("System")
            .ok_or_else(|| self.invalid(context, "there is no <System>"))?;
        let default_experiment = root
            .child("DefaultExperiment")
            .map(|e| {
                Ok::<_, SspError>(DefaultExperiment {
                    start_time: self.double(e, "startTime", "DefaultExperiment")?,
                    stop_time: self.double(e, "stopTime", "DefaultExperiment")?,
                })
            })
            .transpose()?;
        Ok(SystemStructureDescription {
            name,
            system: self.system(system)?,
            default_experiment,
        })
    }

    fn system(&self, e: &Element) -> Result<System, SspError> {
        let name = self.required(e, "name", "System")?.to_string();
        let context = format!("system `{name}`");
        let mut components = Vec::new();
        if let Some(elements) = e.child("Elements") {
            for child in &elements.children {
                match child.name.as_str() {
                    "Component" => components.push(self.component(child)?),
                    other => {
                        return Err(self.unsupported(
                            &context,
                            format!(
                                "element <{other}> `{}` (only components, no nested systems)",
                                child.attribute("name").unwrap_or("")
                            ),
                        ))
                    }
                }
            }
        }
        for (i, c) in components.iter().enumerate() {
            if components[..i].iter().any(|d| d.name == c.name) {
                return Err(self.invalid(&context, format!("two components named `{}`", c.name)));
            }
        }
        let mut connections = Vec::new();
        if let Some(list) = e.child("Connections") {
            for c in list.children_named("Connection") {
                connections.push(self.connection(c, &context)?);
            }
        }
        Ok(System {
            connectors: self.connectors(e, &context)?,
            parameter_bindings: self.bindings(e, &context)?,
            name,
            components,
            connections,
        })
    }

    fn component(&self, e: &Element) -> Result<Component, SspError> {
        let name = self.required(e, "name", "Component")?.to_string();
        let context = format!("component `{name}`");
        let source = self.required(e, "source", &context)?.to_string();
        let component_type = e.attribute("type").map(str::to_string);
        if let Some(t) = &component_type {
            if t != FMU_MIME_TYPE {
                return Err(self.unsupported(&context, format!("component type `{t}`")));
            }
        }
        let implementation = match e.attribute("implementation") {
            None | Some("any") => None,
            Some("CoSimulation") => Some(Interface::CoSimulation),
            Some("ModelExchange") => Some(Interface::ModelExchange),
            Some(other) => {
                return Err(self.invalid(
                    &context,
                    format!(
                        "implementation=\"{other}\" is none of any, CoSimulation, ModelExchange"
                    ),
                ))
            }
        };
        let step_size_hint = self.step_size_hint(e, &context)?;
        Ok(Component {
            implementation,
            step_size_hint,
            connectors: self.connectors(e, &context)?,
            parameter_bindings: self.bindings(e, &context)?,
            name,
            source,
            component_type,
        })
    }

    /// The component's `osp:StepSizeHint`: found, as libcosim finds it, by its local name
    /// in an annotation of the OSP's type; its value must be a positive number.
    fn step_size_hint(&self, e: &Element, context: &str) -> Result<Option<f64>, SspError> {
        let hints = e
            .children_named("Annotations")
            .flat_map(|a| a.children_named("Annotation"))
            .filter(|a| a.attribute("type") == Some(super::OSP_ANNOTATION))
            .flat_map(|a| a.children_named("StepSizeHint"));
        let mut found = None;
        for hint in hints {
            let text = hint.attribute("value").unwrap_or("");
            let value = parse_double(text)
                .filter(|v| v.is_finite() && *v > 0.0)
                .ok_or_else(|| {
                    self.invalid(
                        context,
                        format!("osp:StepSizeHint value=\"{text}\" is not a positive number"),
                    )
                })?;
            if found.is_some_and(|f| f != value) {
                return Err(self.invalid(context, "two osp:StepSizeHint that differ"));
            }
            found = Some(value);
        }
        Ok(found)
    }

    fn connectors(&self, e: &Element, context: &str) -> Result<Vec<Connector>, SspError> {
        let mut connectors = Vec::new();
        let Some(list) = e.child("Connectors") else {
            return Ok(connectors);
        };
        for c in list.children_named("Connector") {
            let name = self.required(c, "name", context)?.to_string();
            let here = format!("{context}, connector `{name}`");
            let kind = match self.required(c, "kind", &here)? {
                "input" => ConnectorKind::Input,
                "output" => ConnectorKind::Output,
                "parameter" => ConnectorKind::Parameter,
                "calculatedParameter" => ConnectorKind::CalculatedParameter,
                "inout" => ConnectorKind::Inout,
                other => return Err(self.invalid(&here, format!("unknown kind `{other}`"))),
            };
            let mut connector_type = None;
            for t in &c.children {
                let parsed = match t.name.as_str() {
                    "Real" => ConnectorType::Real {
                        unit: t.attribute("unit").map(str::to_string),
                    },
                    "Integer" => ConnectorType::Integer,
                    "Boolean" => ConnectorType::Boolean,
                    "String" => ConnectorType::String,
                    "Enumeration" => ConnectorType::Enumeration {
                        name: self.required(t, "name", &here)?.to_string(),
                    },
                    "Binary" => return Err(self.unsupported(&here, "Binary connectors")),
                    _ => continue,
                };
                connector_type = Some(parsed);
            }
            if connectors.iter().any(|d: &Connector| d.name == name) {
                return Err(self.invalid(&here, "declared twice"));
            }
            connectors.push(Connector {
                name,
                kind,
                connector_type,
            });
        }
        Ok(connectors)
    }

    fn connection(&self, e: &Element, context: &str) -> Result<Connection, SspError> {
        let start_element = e.attribute("startElement").map(str::to_string);
        let end_element = e.attribute("endElement").map(str::to_string);
        let start_connector = self.required(e, "startConnector", context)?.to_string();
        let end_connector = self.required(e, "endConnector", context)?.to_string();
        let shown = format!(
            "{context}, connection {}.{start_connector} -> {}.{end_connector}",
            start_element.as_deref().unwrap_or("(system)"),
            end_element.as_deref().unwrap_or("(system)")
        );
        for t in &e.children {
            if t.name.ends_with("Transformation") {
                return Err(self.unsupported(&shown, format!("<{}>", t.name)));
            }
        }
        Ok(Connection {
            start_element,
            start_connector,
            end_element,
            end_connector,
        })
    }

    fn bindings(&self, e: &Element, context: &str) -> Result<Vec<ParameterBinding>, SspError> {
        let mut bindings = Vec::new();
        let Some(list) = e.child("ParameterBindings") else {
            return Ok(bindings);
        };
        for b in list.children_named("ParameterBinding") {
            let here = format!("{context}, parameter binding");
            if let Some(t) = b.attribute("type") {
                if t != "application/x-ssp-parameter-set" {
                    return Err(self.unsupported(&here, format!("type `{t}`")));
                }
            }
            if b.attribute("sourceBase") == Some("component") {
                return Err(self.unsupported(&here, "sourceBase=\"component\""));
            }
            if b.child("ParameterMapping").is_some() {
                return Err(self.unsupported(&here, "<ParameterMapping>"));
            }
            let values = match b.child("ParameterValues") {
                Some(v) => match v.child("ParameterSet") {
                    Some(set) => Some(self.parameter_set(set)?),
                    None => {
                        return Err(self.invalid(&here, "<ParameterValues> holds no <ParameterSet>"))
                    }
                },
                None => None,
            };
            let source = b.attribute("source").map(str::to_string);
            if source.is_none() && values.is_none() {
                return Err(self.invalid(&here, "neither a source nor inline values"));
            }
            bindings.push(ParameterBinding {
                source,
                prefix: b.attribute("prefix").map(str::to_string),
                values,
            });
        }
        Ok(bindings)
    }

    fn parameter_set(&self, e: &Element) -> Result<ParameterSet, SspError> {
        let name = self.required(e, "name", "ParameterSet")?.to_string();
        let context = format!("parameter set `{name}`");
        let mut parameters = Vec::new();
        if let Some(list) = e.child("Parameters") {
            for p in list.children_named("Parameter") {
                let pname = self.required(p, "name", &context)?.to_string();
                let here = format!("{context}, parameter `{pname}`");
                let typed = p
                    .children
                    .iter()
                    .find(|c| c.name != "Annotations")
                    .ok_or_else(|| self.invalid(&here, "no value"))?;
                let text = || self.required(typed, "value", &here);
                let value = match typed.name.as_str() {
                    "Real" => ParameterValue::Real {
                        value: parse_double(text()?).ok_or_else(|| {
                            self.invalid(
                                &here,
                                format!(
                                    "`{}` is not a Real",
                                    typed.attribute("value").unwrap_or("")
                                ),
                            )
                        })?,
                        unit: typed.attribute("unit").map(str::to_string),
                    },
                    "Integer" => ParameterValue::Integer(text()?.trim().parse().map_err(|_| {
                        self.invalid(
                            &here,
                            format!(
                                "`{}` is not an Integer",
                                typed.attribute("value").unwrap_or("")
                            ),
                        )
                    })?),
                    "Boolean" => {
                        ParameterValue::Boolean(parse_boolean(text()?).ok_or_else(|| {
                            self.invalid(
                                &here,
                                format!(
                                    "`{}` is not a Boolean",
                                    typed.attribute("value").unwrap_or("")
                                ),
                            )
                        })?)
                    }
                    "String" => ParameterValue::String(text()?.to_string()),
                    other => {
                        return Err(self.unsupported(&here, format!("{other} parameter values")))
                    }
                };
                if parameters.iter().any(|q: &Parameter| q.name == pname) {
                    return Err(self.invalid(&here, "given twice"));
                }
                parameters.push(Parameter { name: pname, value });
            }
        }
        Ok(ParameterSet { name, parameters })
    }
}

pub(super) fn ssd_from_xml(text: &str, file: &str) -> Result<SystemStructureDescription, SspError> {
    let root = xml::parse(text).map_err(|message| SspError::Xml {
        file: file.to_string(),
        message,
    })?;
    Reader { file }.ssd(&root)
}

pub(super) fn ssv_from_xml(text: &str, file: &str) -> Result<ParameterSet, SspError> {
    let root = xml::parse(text).map_err(|message| SspError::Xml {
        file: file.to_string(),
        message,
    })?;
    let reader = Reader { file };
    if root.name != "ParameterSet" {
        return Err(reader.invalid(
            "ParameterSet",
            format!("the root element is <{}>", root.name),
        ));
    }
    if root.namespace.as_deref() != Some(SSV_NAMESPACE) {
        return Err(reader.unsupported(
            "ParameterSet",
            format!(
                "namespace {} (expected SSP 1.0, {SSV_NAMESPACE})",
                root.namespace.as_deref().unwrap_or("(none)")
            ),
        ));
    }
    reader.parameter_set(&root)
}

/// xs:double, which spells the infinities `INF`/`-INF` and accepts surrounding blanks.
pub(crate) fn parse_double(text: &str) -> Option<f64> {
    match text.trim() {
        "INF" | "+INF" => Some(f64::INFINITY),
        "-INF" => Some(f64::NEG_INFINITY),
        "NaN" => Some(f64::NAN),
        // Rust would also take "inf" and "infinity", which xs:double does not.
        t if t
            .chars()
            .any(|c| c.is_ascii_alphabetic() && c != 'e' && c != 'E') =>
        {
            None
        }
        t => t.parse().ok(),
    }
}

/// xs:boolean.
pub(crate) fn parse_boolean(text: &str) -> Option<bool> {
    match text.trim() {
        "true" | "1" => Some(true),
        "false" | "0" => Some(false),
        _ => None,
    }
}

/// The elements SSP 1.0's SystemStructureDescription.xsd defines in the SSD namespace (and a
/// few that tools put there from the common namespace's vocabulary).
const SSD_ELEMENTS: [&str; 27] = [
    "SystemStructureDescription",
    "System",
    "Elements",
    "Component",
    "SignalDictionaryReference",
    "Connectors",
    "Connector",
    "ConnectorGeometry",
    "ElementGeometry",
    "ParameterBindings",
    "ParameterBinding",
    "ParameterValues",
    "ParameterMapping",
    "Connections",
    "Connection",
    "ConnectionGeometry",
    "SignalDictionaries",
    "SignalDictionary",
    "SystemGeometry",
    "GraphicalElements",
    "Note",
    "DefaultExperiment",
    "Annotations",
    "Annotation",
    "Enumerations",
    "Units",
    "MappingEntry",
];

/// The attributes SSP 1.0's schemas give each element of the SSD namespace, besides the
/// `id` and `description` every one of them may carry.
fn ssd_attributes(element: &str) -> &'static [&'static str] {
    const GEOMETRY: &[&str] = &["x1", "y1", "x2", "y2"];
    match element {
        "SystemStructureDescription" => &[
            "version",
            "name",
            "author",
            "fileversion",
            "copyright",
            "license",
            "generationTool",
            "generationDateAndTime",
        ],
        "System" => &["name"],
        "Component" => &["name", "type", "source", "implementation"],
        "SignalDictionaryReference" => &["name", "dictionary"],
        "Connector" => &["name", "kind"],
        "ConnectorGeometry" => &["x", "y"],
        "ElementGeometry" => &[
            "x1",
            "y1",
            "x2",
            "y2",
            "rotation",
            "iconSource",
            "iconRotation",
            "iconFlip",
            "iconFixedAspectRatio",
        ],
        "ParameterBinding" => &["type", "source", "sourceBase", "prefix"],
        "ParameterMapping" => &["type", "source", "sourceBase"],
        "Connection" => &[
            "startElement",
            "startConnector",
            "endElement",
            "endConnector",
            "suppressUnitConversion",
        ],
        "ConnectionGeometry" => &["pointsX", "pointsY"],
        "SignalDictionary" => &["name", "type", "source"],
        "SystemGeometry" => GEOMETRY,
        "Note" => &["x1", "y1", "x2", "y2", "text"],
        "DefaultExperiment" => &["startTime", "stopTime"],
        "Annotation" => &["type"],
        "MappingEntry" => &["source", "target", "suppressUnitConversion"],
        _ => &[],
    }
}

/// Every element in the SSD namespace that the standard does not define, as "`<Conection>` in
/// `<Connections>`", and every unprefixed attribute of such an element that its schema does
/// not give it, as "attribute `implemention` of <Component>": a misspelled element or
/// attribute is otherwise read as absent (a system with no connections runs on start
/// values; a component meant for Model Exchange runs as Co-Simulation). Foreign namespaces
/// (annotations, prefixed attributes) are not looked into.
pub(super) fn unknown_ssd_elements(text: &str) -> Vec<String> {
    fn walk(e: &Element, parent: &str, out: &mut Vec<String>) {
        if e.namespace.as_deref() != Some(SSD_NAMESPACE) {
            return;
        }
        if !SSD_ELEMENTS.contains(&e.name.as_str()) {
            out.push(format!("element <{}> in <{parent}>", e.name));
            return;
        }
        let known = ssd_attributes(&e.name);
        for (key, _) in &e.attributes {
            let common = key == "id" || key == "description";
            if !common && !known.contains(&key.as_str()) && !e.prefixed.contains(key) {
                let named = e
                    .attribute("name")
                    .map(|n| format!(" `{n}`"))
                    .unwrap_or_default();
                out.push(format!("attribute `{key}` of <{}>{named}", e.name));
            }
        }
        for child in &e.children {
            walk(child, &e.name, out);
        }
    }
    let mut out = Vec::new();
    if let Ok(root) = xml::parse(text) {
        walk(&root, "the document", &mut out);
    }
    out
}
