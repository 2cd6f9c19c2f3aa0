//! Everything that can go wrong writing, reading or checking a description.

use std::path::PathBuf;

/// An error from generating, writing, reading or validating a `modelDescription.xml`.
///
/// Messages name the offending variable, value or index so that a user can find it in the
/// table or the XML without a debugger.
#[derive(Debug, thiserror::Error)]
pub enum DescriptionError {
    // ---- reading and writing ----
    #[error("cannot read {}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{} is not UTF-8 text (FMI 2.0 requires a UTF-8 modelDescription.xml)", path.display())]
    NotUtf8 { path: PathBuf },
    #[error("invalid modelDescription.xml: {0}")]
    Read(String),
    #[error("cannot write modelDescription.xml: {0}")]
    Write(String),

    // ---- a ScalarVariable that cannot be read ----
    #[error("a ScalarVariable has no name attribute (valueReference {value_reference:?})")]
    MissingName { value_reference: Option<String> },
    #[error("variable \"{variable}\" has no {attribute} attribute")]
    MissingAttribute {
        variable: String,
        attribute: &'static str,
    },
    #[error("variable \"{variable}\": {attribute}=\"{value}\" is not a valid {expected}")]
    BadAttribute {
        variable: String,
        attribute: &'static str,
        value: String,
        expected: &'static str,
    },
    #[error(
        "variable \"{variable}\" has no type element (one of Real, Integer, Boolean, String, \
         Enumeration)"
    )]
    MissingTypeElement { variable: String },
    #[error("variable \"{variable}\" has {count} type elements; exactly one is allowed")]
    MultipleTypeElements { variable: String, count: usize },

    // ---- a table (or description) that is inconsistent ----
    #[error("model \"{model}\" has no variables (ModelVariables needs at least one)")]
    NoVariables { model: String },
    #[error("Model Exchange: continuous state with value reference {value_reference}: {reason}")]
    BadContinuousState {
        value_reference: u32,
        reason: String,
    },
    #[error("\"{identifier}\" is not a valid modelIdentifier (a C identifier is required)")]
    BadModelIdentifier { identifier: String },
    #[error("variable name {name:?} is empty or contains a tab, carriage return or line feed")]
    BadVariableName { name: String },
    #[error("variable name \"{name}\" is used twice")]
    DuplicateName { name: String },
    #[error(
        "value reference {value_reference} is used by both \"{first}\" and \"{second}\" \
         ({base_type} variables)"
    )]
    DuplicateValueReference {
        value_reference: u32,
        base_type: &'static str,
        first: String,
        second: String,
    },
    #[error(
        "variable \"{variable}\": causality=\"{causality}\" with variability=\"{variability}\" \
         is not allowed by FMI 2.0"
    )]
    IllegalCombination {
        variable: String,
        causality: &'static str,
        variability: &'static str,
    },
    #[error(
        "variable \"{variable}\": initial=\"{initial}\" is not allowed with \
         causality=\"{causality}\" and variability=\"{variability}\""
    )]
    IllegalInitial {
        variable: String,
        causality: &'static str,
        variability: &'static str,
        initial: &'static str,
    },
    #[error("variable \"{variable}\" is {base_type} and cannot have variability=\"continuous\"")]
    ContinuousNonReal {
        variable: String,
        base_type: &'static str,
    },
    #[error("variable \"{variable}\" ({reason}) needs a start value")]
    MissingStart {
        variable: String,
        reason: &'static str,
    },
    #[error("variable \"{variable}\" ({reason}) must not have a start value")]
    StartNotAllowed {
        variable: String,
        reason: &'static str,
    },
    #[error("variable \"{variable}\": {attribute} is NaN, which a modelDescription cannot hold")]
    NotANumber {
        variable: String,
        attribute: &'static str,
    },
    #[error("variable \"{variable}\": min {min} is greater than max {max}")]
    MinAboveMax {
        variable: String,
        min: String,
        max: String,
    },
    #[error("variable \"{variable}\": start {start} lies outside [{min}, {max}]")]
    StartOutOfRange {
        variable: String,
        start: String,
        min: String,
        max: String,
    },
    #[error("unit name {unit:?} is empty or contains a tab, carriage return or line feed")]
    BadUnitName { unit: String },
    #[error("unit \"{unit}\" is declared twice")]
    DuplicateUnit { unit: String },
    #[error(
        "variable \"{variable}\" uses unit \"{unit}\", which UnitDefinitions does not declare"
    )]
    UndeclaredUnit { variable: String, unit: String },
    #[error("log category {name:?} is empty or declared twice")]
    BadLogCategory { name: String },
    #[error("default experiment: {reason}")]
    BadDefaultExperiment { reason: String },
    #[error(
        "variable \"{variable}\" is not an output, so it cannot list depends_on \
         (value references {depends_on:?})"
    )]
    DependsOnForNonOutput {
        variable: String,
        depends_on: Vec<u32>,
    },
    #[error(
        "output \"{output}\" depends on value reference {value_reference}, which is not an input"
    )]
    DependencyNotAnInput {
        output: String,
        value_reference: u32,
    },
    #[error(
        "output \"{output}\" depends on value reference {value_reference}, which names several \
         inputs ({inputs:?}); value references are only unique per base type"
    )]
    AmbiguousDependency {
        output: String,
        value_reference: u32,
        inputs: Vec<String>,
    },
    #[error("output \"{output}\" lists the input value reference {value_reference} twice")]
    DuplicateDependency {
        output: String,
        value_reference: u32,
    },

    // ---- a read description that a master cannot use ----
    #[error("fmiVersion \"{version}\" is not FMI 2.x")]
    UnsupportedFmiVersion { version: String },
    #[error("fmiVersion \"{version}\" is not FMI 3.x")]
    NotFmi3 { version: String },
    #[error("fmiVersion \"{version}\" is not FMI 1.x")]
    NotFmi1 { version: String },
    #[error("output \"{output}\": its DirectDependency names \"{input}\", which is not an input")]
    Fmi1DependencyNotAnInput { output: String, input: String },
    #[error("model \"{model}\" has no CoSimulation element (it is not a Co-Simulation FMU)")]
    NoCoSimulation { model: String },
    #[error("model \"{model}\" has no ModelExchange element (it is not a Model Exchange FMU)")]
    NoModelExchange { model: String },
    #[error("model \"{model}\" has neither a CoSimulation nor a ModelExchange element")]
    NoInterface { model: String },
    #[error("ModelStructure/{section}: index {index} is outside 1..={count}")]
    IndexOutOfRange {
        section: &'static str,
        index: u32,
        count: usize,
    },
    #[error("ModelStructure/{section} lists index {index} twice")]
    DuplicateIndex { section: &'static str, index: u32 },
    #[error(
        "ModelStructure/Outputs: index {index} is variable \"{variable}\", whose causality is not \
         output"
    )]
    NotAnOutput { index: u32, variable: String },
    #[error("output \"{variable}\" (index {index}) is missing from ModelStructure/Outputs")]
    MissingOutput { index: u32, variable: String },
    #[error("variable \"{variable}\" has declaredType=\"{declared_type}\", which is not defined")]
    UndeclaredType {
        variable: String,
        declared_type: String,
    },
    #[error(
        "variable \"{variable}\" is {base_type}, but its declaredType \"{declared_type}\" is not"
    )]
    DeclaredTypeMismatch {
        variable: String,
        base_type: &'static str,
        declared_type: String,
    },
}

/// A reading error in the words of the document, not of the deserializer: what serde and
/// quick-xml say ("invalid type: string ..., expected struct ModelDescription", "missing
/// field `@guid`") names Rust types and their encoding of attributes.
pub(crate) fn read_error(error: quick_xml::DeError, xml: &str) -> DescriptionError {
    DescriptionError::Read(readable(&error.to_string(), xml))
}

fn readable(message: &str, xml: &str) -> String {
    match root_element(xml) {
        Err(why) => return why,
        Ok(root) if root != "fmiModelDescription" => {
            return format!("the root element is <{root}>, not <fmiModelDescription>")
        }
        Ok(_) => {}
    }
    if let Some(field) = message
        .strip_prefix("missing field `")
        .and_then(|rest| rest.strip_suffix('`'))
    {
        return match field.strip_prefix('@') {
            Some(attribute) => format!("a required attribute `{attribute}` is missing"),
            None => format!("a required element <{field}> is missing"),
        };
    }
    if let Some(rest) = message.strip_prefix("unknown variant `") {
        if let Some((value, expected)) = rest.split_once("`, expected ") {
            return format!(
                "`{value}` is not a value the standard allows here (expected {expected})"
            );
        }
    }
    if let Some(rest) = message.strip_prefix("ill-formed document: ") {
        return format!("not well-formed XML: {rest}");
    }
    message.to_owned()
}

/// The name of the document's root element, or why it has none.
fn root_element(xml: &str) -> Result<String, String> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(xml);
    loop {
        match reader.read_event() {
            Ok(Event::Start(e)) | Ok(Event::Empty(e)) => {
                return Ok(String::from_utf8_lossy(e.local_name().as_ref()).into_owned())
            }
            Ok(Event::Eof) => {
                return Err(if xml.trim().is_empty() {
                    "the file is empty".to_owned()
                } else {
                    "not an XML document: it has no root element".to_owned()
                })
            }
            Ok(Event::Text(_)) => {
                if xml.trim_start().starts_with('<') {
                    continue;
                }
                return Err("not an XML document: it has no root element".to_owned());
            }
            Ok(_) => continue,
            Err(e) => return Err(format!("not well-formed XML: {e}")),
        }
    }
}
