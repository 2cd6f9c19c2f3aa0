//! FMI 1.0 `modelDescription.xml` (fmiModelDescription.xsd of FMI 1.0), read for a master,
//! and shown as the FMI 2.0 [`ModelDescription`] the rest of the master works with.
//!
//! What FMI 1.0 says differently, and how it is carried over:
//!
//! - `modelIdentifier` is an attribute of the root; the interface is told by the
//!   `Implementation` element: with `CoSimulation_StandAlone` or `CoSimulation_Tool` it is a
//!   Co-Simulation FMU, without `Implementation` a Model Exchange one (the view gets a
//!   `ModelExchange` element with the modelIdentifier and every flag false; the number of
//!   states is [`ModelDescription1::number_of_continuous_states`], as FMI 1.0 marks no
//!   derivatives for ModelStructure). The view gets a
//!   `CoSimulation` element with the same modelIdentifier and the capabilities FMI 2.0 has
//!   (`canHandleEvents`, `canRejectSteps`, `canSignalEvents` have no FMI 2.0 counterpart
//!   and stay in [`Capabilities`]); `needsExecutionTool` is true for `CoSimulation_Tool`.
//! - Causality is `input`, `output`, `internal` or `none` (default `internal`); variability
//!   is `constant`, `parameter`, `discrete` or `continuous` (default `continuous`). They map
//!   as FMPy maps them, which is what the FMI 2.0 standard's parameter and local mean:
//!
//!   | FMI 1.0 causality | FMI 1.0 variability | FMI 2.0 causality | FMI 2.0 variability |
//!   | --- | --- | --- | --- |
//!   | input, internal, none | parameter | parameter | fixed (set before initialization only) |
//!   | output | parameter | output | discrete (computed once, a value that never changes is discrete) |
//!   | internal, none | constant, discrete, continuous | local | as written |
//!   | input, output | constant, discrete, continuous | as written | as written |
//!
//!   FMI 2.0 rules out an input or output with `fixed` variability, hence the one row that
//!   is not FMPy's (FMPy makes such an output a parameter, which a master would then offer
//!   to set). FMI 1.0 marks no independent variable, so its `time` stays a local variable.
//! - `initial`: FMI 1.0's `fixed` says whether a `start` is the initial value (`true`, the
//!   default) or a guess (`false`): a start on a non-input becomes `initial="exact"` or
//!   `"approx"`; without a start the FMI 2.0 default for the causality applies.
//! - Enumeration items carry no `value`: they are numbered from 1, in order.
//! - `DirectDependency/Name` lists, for an output, the inputs it depends on directly; without
//!   it the output depends on every input. That becomes ModelStructure/Outputs.
//! - `alias="negatedAlias"` variables share a value reference with their base variable but
//!   hold its negation, which the FMI 2.0 view cannot say: they are left out of the view
//!   (listed in [`ModelDescription1::negated_aliases`]), so that no one reads a value with
//!   the wrong sign. Plain aliases stay, as FMI 2.0 aliases do.
//! - `DefaultExperiment` has no `stepSize`.
//! - `UnitDefinitions/BaseUnit` with `DisplayUnitDefinition`s (gain, offset) become units
//!   with display units (factor, offset); FMI 1.0 has no SI exponents.

use serde::Deserialize;

use crate::enums::BaseType;
use crate::error::DescriptionError;
use crate::schema::{
    CoSimulation, DefaultExperiment, DisplayUnit, EnumerationType, IntegerType, Item,
    ModelDescription, ModelExchange, ModelStructure, RealType, SimpleType, SimpleTypeKind, Unit,
    Unknown,
};
use crate::table::{Causality, Initial, Variability};
use crate::variable::{
    BooleanAttributes, EnumerationAttributes, IntegerAttributes, RealAttributes, ScalarType,
    ScalarVariable, StringAttributes,
};
use crate::xsd::{parse_bool, parse_f64, parse_i32, parse_u32};
use crate::VariableNamingConvention;

/// FMI 1.0's causality of a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality1 {
    Input,
    Output,
    Internal,
    None,
}

/// FMI 1.0's variability of a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability1 {
    Constant,
    Parameter,
    Discrete,
    Continuous,
}

/// FMI 1.0's `alias` attribute.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Alias1 {
    NoAlias,
    Alias,
    NegatedAlias,
}

impl Causality1 {
    fn parse(text: &str) -> Option<Self> {
        Some(match text.trim() {
            "input" => Causality1::Input,
            "output" => Causality1::Output,
            "internal" => Causality1::Internal,
            "none" => Causality1::None,
            _ => return None,
        })
    }

    /// The attribute value, as FMI 1.0 writes it.
    pub fn as_str(self) -> &'static str {
        match self {
            Causality1::Input => "input",
            Causality1::Output => "output",
            Causality1::Internal => "internal",
            Causality1::None => "none",
        }
    }
}

impl Variability1 {
    fn parse(text: &str) -> Option<Self> {
        Some(match text.trim() {
            "constant" => Variability1::Constant,
            "parameter" => Variability1::Parameter,
            "discrete" => Variability1::Discrete,
            "continuous" => Variability1::Continuous,
            _ => return None,
        })
    }

    /// The attribute value, as FMI 1.0 writes it.
    pub fn as_str(self) -> &'static str {
        match self {
            Variability1::Constant => "constant",
            Variability1::Parameter => "parameter",
            Variability1::Discrete => "discrete",
            Variability1::Continuous => "continuous",
        }
    }
}

impl Alias1 {
    fn parse(text: &str) -> Option<Self> {
        Some(match text.trim() {
            "noAlias" => Alias1::NoAlias,
            "alias" => Alias1::Alias,
            "negatedAlias" => Alias1::NegatedAlias,
            _ => return None,
        })
    }
}

/// The FMI 2.0 causality and variability of an FMI 1.0 variable (the module's table).
pub fn map_causality_variability(
    causality: Causality1,
    variability: Variability1,
) -> (Causality, Variability) {
    use Causality1 as C;
    use Variability1 as V;
    let variability2 = |v: Variability1| match v {
        V::Constant => Variability::Constant,
        V::Parameter => Variability::Fixed,
        V::Discrete => Variability::Discrete,
        V::Continuous => Variability::Continuous,
    };
    match (causality, variability) {
        (C::Input | C::Internal | C::None, V::Parameter) => {
            (Causality::Parameter, Variability::Fixed)
        }
        (C::Output, V::Parameter) => (Causality::Output, Variability::Discrete),
        (C::Internal | C::None, v) => (Causality::Local, variability2(v)),
        (C::Input, v) => (Causality::Input, variability2(v)),
        (C::Output, v) => (Causality::Output, variability2(v)),
    }
}

/// Whether `xml` is an FMI 1.x description, read without parsing the rest.
pub fn is_fmi1(xml: &str) -> bool {
    let xml = xml.strip_prefix('\u{feff}').unwrap_or(xml);
    quick_xml::de::from_str::<VersionProbe>(xml)
        .is_ok_and(|probe| probe.fmi_version.trim().starts_with("1."))
}

#[derive(Deserialize)]
struct VersionProbe {
    #[serde(rename = "@fmiVersion")]
    fmi_version: String,
}

/// The Co-Simulation capabilities of FMI 1.0 (`Implementation/*/Capabilities`); absent
/// flags read as the standard's defaults (false, 0).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Capabilities {
    pub can_handle_variable_communication_step_size: bool,
    pub can_handle_events: bool,
    pub can_reject_steps: bool,
    pub can_interpolate_inputs: bool,
    pub max_output_derivative_order: u32,
    /// Spelled `canRunAsynchronuously` in the standard; kept so.
    pub can_run_asynchronuously: bool,
    pub can_signal_events: bool,
    pub can_be_instantiated_only_once_per_process: bool,
    pub can_not_use_memory_management_functions: bool,
}

/// Which kind of Co-Simulation FMU it is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Implementation {
    /// `CoSimulation_StandAlone`: the binary is the whole slave.
    StandAlone,
    /// `CoSimulation_Tool`: the binary is a wrapper that drives a simulation tool, named by
    /// `Model` (`type` is the MIME type `fmiInstantiateSlave` gets).
    Tool {
        entry_point: String,
        manual_start: bool,
        mime_type: String,
    },
}

/// The MIME type of a standalone slave, which `fmiInstantiateSlave` gets.
pub const STANDALONE_MIME_TYPE: &str = "application/x-fmu-sharedlibrary";

/// A Co-Simulation FMU's `Implementation` element.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CoSimulation1 {
    pub implementation: Implementation,
    pub capabilities: Capabilities,
}

impl CoSimulation1 {
    /// The `mimeType` argument of `fmiInstantiateSlave`.
    pub fn mime_type(&self) -> &str {
        match &self.implementation {
            Implementation::StandAlone => STANDALONE_MIME_TYPE,
            Implementation::Tool { mime_type, .. } => mime_type,
        }
    }
}

/// One variable as FMI 1.0 declares it (the view holds its FMI 2.0 form).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Variable1 {
    pub name: String,
    pub value_reference: u32,
    pub base_type: BaseType,
    pub causality: Causality1,
    pub variability: Variability1,
    pub alias: Alias1,
}

/// An FMI 1.0 description.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelDescription1 {
    pub model_identifier: String,
    pub number_of_continuous_states: u32,
    /// `None` for a Model Exchange FMU (no `Implementation` element).
    pub co_simulation: Option<CoSimulation1>,
    /// Every `ScalarVariable`, in document order, negated aliases included.
    pub variables: Vec<Variable1>,
    /// The names of the `negatedAlias` variables the view leaves out.
    pub negated_aliases: Vec<String>,
    /// The description as the FMI 2.0 types show it (`fmiVersion` stays "1.0").
    pub view: ModelDescription,
}

// ---- the raw document: every attribute as text, checked when converted ----

#[derive(Deserialize)]
struct RawRoot {
    #[serde(rename = "@fmiVersion")]
    fmi_version: Option<String>,
    #[serde(rename = "@modelName")]
    model_name: Option<String>,
    #[serde(rename = "@modelIdentifier")]
    model_identifier: Option<String>,
    #[serde(rename = "@guid")]
    guid: Option<String>,
    #[serde(rename = "@description")]
    description: Option<String>,
    #[serde(rename = "@author")]
    author: Option<String>,
    #[serde(rename = "@version")]
    version: Option<String>,
    #[serde(rename = "@generationTool")]
    generation_tool: Option<String>,
    #[serde(rename = "@generationDateAndTime")]
    generation_date_and_time: Option<String>,
    #[serde(rename = "@variableNamingConvention")]
    variable_naming_convention: Option<String>,
    #[serde(rename = "@numberOfContinuousStates")]
    number_of_continuous_states: Option<String>,
    #[serde(rename = "@numberOfEventIndicators")]
    number_of_event_indicators: Option<String>,
    #[serde(rename = "UnitDefinitions")]
    unit_definitions: Option<RawUnits>,
    #[serde(rename = "TypeDefinitions")]
    type_definitions: Option<RawTypes>,
    #[serde(rename = "DefaultExperiment")]
    default_experiment: Option<RawExperiment>,
    #[serde(rename = "ModelVariables")]
    model_variables: Option<RawVariables>,
    #[serde(rename = "Implementation")]
    implementation: Option<RawImplementation>,
}

#[derive(Deserialize, Default)]
struct RawUnits {
    #[serde(rename = "BaseUnit", default)]
    units: Vec<RawBaseUnit>,
}

#[derive(Deserialize)]
struct RawBaseUnit {
    #[serde(rename = "@unit")]
    unit: Option<String>,
    #[serde(rename = "DisplayUnitDefinition", default)]
    display_units: Vec<RawDisplayUnit>,
}

#[derive(Deserialize)]
struct RawDisplayUnit {
    #[serde(rename = "@displayUnit")]
    display_unit: Option<String>,
    #[serde(rename = "@gain")]
    gain: Option<String>,
    #[serde(rename = "@offset")]
    offset: Option<String>,
}

#[derive(Deserialize, Default)]
struct RawTypes {
    #[serde(rename = "Type", default)]
    types: Vec<RawType>,
}

#[derive(Deserialize)]
struct RawType {
    #[serde(rename = "@name")]
    name: Option<String>,
    #[serde(rename = "@description")]
    description: Option<String>,
    #[serde(rename = "RealType")]
    real: Option<RawAttributes>,
    #[serde(rename = "IntegerType")]
    integer: Option<RawAttributes>,
    #[serde(rename = "BooleanType")]
    boolean: Option<RawAttributes>,
    #[serde(rename = "StringType")]
    string: Option<RawAttributes>,
    #[serde(rename = "EnumerationType")]
    enumeration: Option<RawAttributes>,
}

/// Every attribute a type element (of a type definition or a variable) can have in FMI 1.0.
#[derive(Deserialize, Default)]
struct RawAttributes {
    #[serde(rename = "@declaredType")]
    declared_type: Option<String>,
    #[serde(rename = "@quantity")]
    quantity: Option<String>,
    #[serde(rename = "@unit")]
    unit: Option<String>,
    #[serde(rename = "@displayUnit")]
    display_unit: Option<String>,
    #[serde(rename = "@relativeQuantity")]
    relative_quantity: Option<String>,
    #[serde(rename = "@min")]
    min: Option<String>,
    #[serde(rename = "@max")]
    max: Option<String>,
    #[serde(rename = "@nominal")]
    nominal: Option<String>,
    #[serde(rename = "@start")]
    start: Option<String>,
    #[serde(rename = "@fixed")]
    fixed: Option<String>,
    #[serde(rename = "Item", default)]
    items: Vec<RawItem>,
}

#[derive(Deserialize)]
struct RawItem {
    #[serde(rename = "@name")]
    name: Option<String>,
    #[serde(rename = "@description")]
    description: Option<String>,
}

#[derive(Deserialize)]
struct RawExperiment {
    #[serde(rename = "@startTime")]
    start_time: Option<String>,
    #[serde(rename = "@stopTime")]
    stop_time: Option<String>,
    #[serde(rename = "@tolerance")]
    tolerance: Option<String>,
}

#[derive(Deserialize, Default)]
struct RawVariables {
    #[serde(rename = "ScalarVariable", default)]
    variables: Vec<RawVariable>,
}

#[derive(Deserialize)]
struct RawVariable {
    #[serde(rename = "@name")]
    name: Option<String>,
    #[serde(rename = "@valueReference")]
    value_reference: Option<String>,
    #[serde(rename = "@description")]
    description: Option<String>,
    #[serde(rename = "@causality")]
    causality: Option<String>,
    #[serde(rename = "@variability")]
    variability: Option<String>,
    #[serde(rename = "@alias")]
    alias: Option<String>,
    #[serde(rename = "Real")]
    real: Option<RawAttributes>,
    #[serde(rename = "Integer")]
    integer: Option<RawAttributes>,
    #[serde(rename = "Boolean")]
    boolean: Option<RawAttributes>,
    #[serde(rename = "String")]
    string: Option<RawAttributes>,
    #[serde(rename = "Enumeration")]
    enumeration: Option<RawAttributes>,
    #[serde(rename = "DirectDependency")]
    direct_dependency: Option<RawDependency>,
}

#[derive(Deserialize, Default)]
struct RawDependency {
    #[serde(rename = "Name", default)]
    names: Vec<String>,
}

#[derive(Deserialize)]
struct RawImplementation {
    #[serde(rename = "CoSimulation_StandAlone")]
    standalone: Option<RawCoSimulation>,
    #[serde(rename = "CoSimulation_Tool")]
    tool: Option<RawCoSimulation>,
}

#[derive(Deserialize)]
struct RawCoSimulation {
    #[serde(rename = "Capabilities")]
    capabilities: Option<RawCapabilities>,
    #[serde(rename = "Model")]
    model: Option<RawToolModel>,
}

#[derive(Deserialize, Default)]
struct RawCapabilities {
    #[serde(rename = "@canHandleVariableCommunicationStepSize")]
    can_handle_variable_communication_step_size: Option<String>,
    #[serde(rename = "@canHandleEvents")]
    can_handle_events: Option<String>,
    #[serde(rename = "@canRejectSteps")]
    can_reject_steps: Option<String>,
    #[serde(rename = "@canInterpolateInputs")]
    can_interpolate_inputs: Option<String>,
    #[serde(rename = "@maxOutputDerivativeOrder")]
    max_output_derivative_order: Option<String>,
    #[serde(rename = "@canRunAsynchronuously")]
    can_run_asynchronuously: Option<String>,
    #[serde(rename = "@canSignalEvents")]
    can_signal_events: Option<String>,
    #[serde(rename = "@canBeInstantiatedOnlyOncePerProcess")]
    can_be_instantiated_only_once_per_process: Option<String>,
    #[serde(rename = "@canNotUseMemoryManagementFunctions")]
    can_not_use_memory_management_functions: Option<String>,
}

#[derive(Deserialize)]
struct RawToolModel {
    #[serde(rename = "@entryPoint")]
    entry_point: Option<String>,
    #[serde(rename = "@manualStart")]
    manual_start: Option<String>,
    #[serde(rename = "@type")]
    mime_type: Option<String>,
}

// ---- conversion ----

/// Parses attribute text where it is given, naming the element and attribute when it is
/// malformed: a variable by the FMI 2.0 reader's messages, any other element by its name.
struct Reader<'a> {
    element: &'a str,
    variable: bool,
}

impl<'a> Reader<'a> {
    fn variable(name: &'a str) -> Self {
        Reader {
            element: name,
            variable: true,
        }
    }

    fn element(name: &'a str) -> Self {
        Reader {
            element: name,
            variable: false,
        }
    }

    fn parse<T>(
        &self,
        attribute: &'static str,
        value: &Option<String>,
        parse: fn(&str) -> Option<T>,
        expected: &'static str,
    ) -> Result<Option<T>, DescriptionError> {
        value
            .as_deref()
            .map(|text| {
                parse(text).ok_or_else(|| {
                    if self.variable {
                        DescriptionError::BadAttribute {
                            variable: self.element.to_owned(),
                            attribute,
                            value: text.to_owned(),
                            expected,
                        }
                    } else {
                        DescriptionError::Read(format!(
                            "{}: {attribute}=\"{text}\" is not a valid {expected}",
                            self.element
                        ))
                    }
                })
            })
            .transpose()
    }

    fn f64(
        &self,
        attribute: &'static str,
        v: &Option<String>,
    ) -> Result<Option<f64>, DescriptionError> {
        self.parse(attribute, v, parse_f64, "xs:double")
    }

    fn i32(
        &self,
        attribute: &'static str,
        v: &Option<String>,
    ) -> Result<Option<i32>, DescriptionError> {
        self.parse(attribute, v, parse_i32, "xs:int")
    }

    fn bool(
        &self,
        attribute: &'static str,
        v: &Option<String>,
    ) -> Result<Option<bool>, DescriptionError> {
        self.parse(attribute, v, parse_bool, "xs:boolean")
    }

    fn flag(&self, attribute: &'static str, v: &Option<String>) -> Result<bool, DescriptionError> {
        Ok(self.bool(attribute, v)?.unwrap_or(false))
    }

    fn required(
        &self,
        attribute: &'static str,
        v: Option<String>,
    ) -> Result<String, DescriptionError> {
        v.ok_or_else(|| {
            if self.variable {
                DescriptionError::MissingAttribute {
                    variable: self.element.to_owned(),
                    attribute,
                }
            } else {
                DescriptionError::Read(format!("{} has no {attribute} attribute", self.element))
            }
        })
    }
}

impl ModelDescription1 {
    /// Reads an FMI 1.0 description: strict with what a master uses (a malformed number,
    /// an unknown causality, a variable without a type element, a declaredType or a
    /// DirectDependency that names nothing is an error naming it), lenient with the rest
    /// (unknown elements and attributes are skipped). Anything but fmiVersion 1.x is
    /// refused naming the version.
    pub fn from_xml(xml: &str) -> Result<ModelDescription1, DescriptionError> {
        let xml = xml.strip_prefix('\u{feff}').unwrap_or(xml);
        let raw: RawRoot =
            quick_xml::de::from_str(xml).map_err(|e| DescriptionError::Read(e.to_string()))?;
        let root = Reader::element("fmiModelDescription");
        let fmi_version = root.required("fmiVersion", raw.fmi_version)?;
        if !fmi_version.trim().starts_with("1.") {
            return Err(DescriptionError::NotFmi1 {
                version: fmi_version,
            });
        }
        let model_name = root.required("modelName", raw.model_name)?;
        let model_identifier = root.required("modelIdentifier", raw.model_identifier)?;
        let id = model_identifier.as_str();
        // The master loads binaries/<platform>/<modelIdentifier>.so and prefixes every
        // function with it: a C identifier is what the standard requires.
        let is_c_identifier = id
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
            && id.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !is_c_identifier {
            return Err(DescriptionError::BadModelIdentifier {
                identifier: model_identifier,
            });
        }
        let guid = root.required("guid", raw.guid)?;
        let variable_naming_convention = raw
            .variable_naming_convention
            .as_deref()
            .map(|text| match text.trim() {
                "flat" => Ok(VariableNamingConvention::Flat),
                "structured" => Ok(VariableNamingConvention::Structured),
                _ => Err(DescriptionError::Read(format!(
                    "fmiModelDescription: variableNamingConvention=\"{text}\" is not flat or \
                     structured"
                ))),
            })
            .transpose()?;
        let number_of_continuous_states = root
            .parse(
                "numberOfContinuousStates",
                &raw.number_of_continuous_states,
                parse_u32,
                "xs:unsignedInt",
            )?
            .unwrap_or(0);
        let number_of_event_indicators = root.parse(
            "numberOfEventIndicators",
            &raw.number_of_event_indicators,
            parse_u32,
            "xs:unsignedInt",
        )?;

        let unit_definitions = units(raw.unit_definitions.unwrap_or_default())?;
        let type_definitions = types(raw.type_definitions.unwrap_or_default())?;
        let default_experiment = raw
            .default_experiment
            .map(|e| {
                let r = Reader::element("DefaultExperiment");
                Ok::<_, DescriptionError>(DefaultExperiment {
                    start_time: r.f64("startTime", &e.start_time)?,
                    stop_time: r.f64("stopTime", &e.stop_time)?,
                    tolerance: r.f64("tolerance", &e.tolerance)?,
                    step_size: None,
                })
            })
            .transpose()?;
        let co_simulation = raw.implementation.map(implementation).transpose()?;

        let raw_variables = raw.model_variables.unwrap_or_default().variables;
        let mut variables = Vec::with_capacity(raw_variables.len());
        let mut shown = Vec::with_capacity(raw_variables.len());
        let mut dependencies = Vec::new();
        for raw in raw_variables {
            let (variable1, variable, depends_on) = variable(raw, &type_definitions)?;
            if variable1.alias != Alias1::NegatedAlias {
                if variables
                    .iter()
                    .any(|v: &Variable1| v.name == variable1.name)
                {
                    return Err(DescriptionError::DuplicateName {
                        name: variable1.name,
                    });
                }
                if variable.causality() == Causality::Output {
                    dependencies.push((shown.len(), depends_on));
                }
                shown.push(variable);
            }
            variables.push(variable1);
        }
        let model_structure = structure(&shown, dependencies)?;
        let negated_aliases = variables
            .iter()
            .filter(|v| v.alias == Alias1::NegatedAlias)
            .map(|v| v.name.clone())
            .collect();

        let view = ModelDescription {
            fmi_version,
            model_name,
            guid,
            description: raw.description,
            author: raw.author,
            version: raw.version,
            copyright: None,
            license: None,
            generation_tool: raw.generation_tool,
            generation_date_and_time: raw.generation_date_and_time,
            variable_naming_convention,
            number_of_event_indicators,
            // FMI 1.0 Model Exchange has none of FMI 2.0's capability flags: it needs
            // fmiCompletedIntegratorStep always and cannot save its state.
            model_exchange: co_simulation.is_none().then(|| ModelExchange {
                model_identifier: model_identifier.clone(),
                needs_execution_tool: false,
                completed_integrator_step_not_needed: false,
                can_be_instantiated_only_once_per_process: false,
                can_not_use_memory_management_functions: false,
                can_get_and_set_fmu_state: false,
                can_serialize_fmu_state: false,
                provides_directional_derivative: false,
            }),
            co_simulation: co_simulation.as_ref().map(|cs| CoSimulation {
                model_identifier: model_identifier.clone(),
                needs_execution_tool: matches!(cs.implementation, Implementation::Tool { .. }),
                can_handle_variable_communication_step_size: cs
                    .capabilities
                    .can_handle_variable_communication_step_size,
                can_interpolate_inputs: cs.capabilities.can_interpolate_inputs,
                max_output_derivative_order: cs.capabilities.max_output_derivative_order,
                can_run_asynchronuously: cs.capabilities.can_run_asynchronuously,
                can_be_instantiated_only_once_per_process: cs
                    .capabilities
                    .can_be_instantiated_only_once_per_process,
                can_not_use_memory_management_functions: cs
                    .capabilities
                    .can_not_use_memory_management_functions,
                can_get_and_set_fmu_state: false,
                can_serialize_fmu_state: false,
                provides_directional_derivative: false,
            }),
            unit_definitions,
            type_definitions,
            log_categories: Vec::new(),
            default_experiment,
            model_variables: shown,
            model_structure,
        };
        Ok(ModelDescription1 {
            model_identifier,
            number_of_continuous_states,
            co_simulation,
            variables,
            negated_aliases,
            view,
        })
    }
}

fn units(raw: RawUnits) -> Result<Vec<Unit>, DescriptionError> {
    raw.units
        .into_iter()
        .map(|u| {
            let r = Reader::element("UnitDefinitions/BaseUnit");
            let name = r.required("unit", u.unit)?;
            let display_units = u
                .display_units
                .into_iter()
                .map(|d| {
                    let r = Reader::element("DisplayUnitDefinition");
                    Ok(DisplayUnit {
                        name: r.required("displayUnit", d.display_unit)?,
                        factor: r.f64("gain", &d.gain)?.unwrap_or(1.0),
                        offset: r.f64("offset", &d.offset)?.unwrap_or(0.0),
                    })
                })
                .collect::<Result<_, DescriptionError>>()?;
            Ok(Unit {
                name,
                base_unit: None,
                display_units,
            })
        })
        .collect()
}

fn types(raw: RawTypes) -> Result<Vec<SimpleType>, DescriptionError> {
    raw.types
        .into_iter()
        .map(|t| {
            let name = Reader::element("TypeDefinitions/Type").required("name", t.name)?;
            let shown = format!("Type \"{name}\"");
            let r = Reader::element(&shown);
            let elements = [
                t.real.map(|e| (BaseType::Real, e)),
                t.integer.map(|e| (BaseType::Integer, e)),
                t.boolean.map(|e| (BaseType::Boolean, e)),
                t.string.map(|e| (BaseType::String, e)),
                t.enumeration.map(|e| (BaseType::Enumeration, e)),
            ];
            let count = elements.iter().flatten().count();
            let mut present = elements.into_iter().flatten();
            let (Some((base_type, e)), None) = (present.next(), present.next()) else {
                return Err(DescriptionError::Read(format!(
                    "{shown} has {count} type elements; exactly one of RealType, IntegerType, \
                     BooleanType, StringType, EnumerationType is allowed"
                )));
            };
            let kind = match base_type {
                BaseType::Real => SimpleTypeKind::Real(RealType {
                    quantity: e.quantity,
                    unit: e.unit,
                    display_unit: e.display_unit,
                    relative_quantity: r.bool("relativeQuantity", &e.relative_quantity)?,
                    min: r.f64("min", &e.min)?,
                    max: r.f64("max", &e.max)?,
                    nominal: r.f64("nominal", &e.nominal)?,
                    unbounded: None,
                }),
                BaseType::Integer => SimpleTypeKind::Integer(IntegerType {
                    quantity: e.quantity,
                    min: r.i32("min", &e.min)?,
                    max: r.i32("max", &e.max)?,
                }),
                BaseType::Boolean => SimpleTypeKind::Boolean,
                BaseType::String => SimpleTypeKind::String,
                BaseType::Enumeration => SimpleTypeKind::Enumeration(EnumerationType {
                    quantity: e.quantity,
                    items: (1..)
                        .zip(e.items)
                        .map(|(value, item)| {
                            Ok(Item {
                                name: r.required("Item name", item.name)?,
                                value,
                                description: item.description,
                            })
                        })
                        .collect::<Result<_, DescriptionError>>()?,
                }),
            };
            Ok(SimpleType {
                name,
                description: t.description,
                kind,
            })
        })
        .collect()
}

fn implementation(raw: RawImplementation) -> Result<CoSimulation1, DescriptionError> {
    let (element, cs, tool) = match (raw.standalone, raw.tool) {
        (Some(cs), None) => ("CoSimulation_StandAlone", cs, false),
        (None, Some(cs)) => ("CoSimulation_Tool", cs, true),
        (Some(_), Some(_)) => {
            return Err(DescriptionError::Read(
                "Implementation holds both CoSimulation_StandAlone and CoSimulation_Tool; \
                 FMI 1.0 allows one"
                    .into(),
            ))
        }
        (None, None) => {
            return Err(DescriptionError::Read(
                "Implementation holds neither CoSimulation_StandAlone nor CoSimulation_Tool".into(),
            ))
        }
    };
    let r = Reader::element(element);
    let c = cs.capabilities.unwrap_or_default();
    let capabilities = Capabilities {
        can_handle_variable_communication_step_size: r.flag(
            "canHandleVariableCommunicationStepSize",
            &c.can_handle_variable_communication_step_size,
        )?,
        can_handle_events: r.flag("canHandleEvents", &c.can_handle_events)?,
        can_reject_steps: r.flag("canRejectSteps", &c.can_reject_steps)?,
        can_interpolate_inputs: r.flag("canInterpolateInputs", &c.can_interpolate_inputs)?,
        max_output_derivative_order: r
            .parse(
                "maxOutputDerivativeOrder",
                &c.max_output_derivative_order,
                parse_u32,
                "xs:unsignedInt",
            )?
            .unwrap_or(0),
        can_run_asynchronuously: r.flag("canRunAsynchronuously", &c.can_run_asynchronuously)?,
        can_signal_events: r.flag("canSignalEvents", &c.can_signal_events)?,
        can_be_instantiated_only_once_per_process: r.flag(
            "canBeInstantiatedOnlyOncePerProcess",
            &c.can_be_instantiated_only_once_per_process,
        )?,
        can_not_use_memory_management_functions: r.flag(
            "canNotUseMemoryManagementFunctions",
            &c.can_not_use_memory_management_functions,
        )?,
    };
    let implementation = if tool {
        let model = cs
            .model
            .ok_or_else(|| DescriptionError::Read(format!("{element} has no Model element")))?;
        let r = Reader::element("CoSimulation_Tool/Model");
        Implementation::Tool {
            entry_point: r.required("entryPoint", model.entry_point)?,
            manual_start: r.flag("manualStart", &model.manual_start)?,
            mime_type: model
                .mime_type
                .unwrap_or_else(|| STANDALONE_MIME_TYPE.to_owned()),
        }
    } else {
        Implementation::StandAlone
    };
    Ok(CoSimulation1 {
        implementation,
        capabilities,
    })
}

/// One `ScalarVariable`: as FMI 1.0 declares it, as FMI 2.0 shows it, and the names of the
/// inputs its DirectDependency lists (`None`: no such element).
fn variable(
    raw: RawVariable,
    types: &[SimpleType],
) -> Result<(Variable1, ScalarVariable, Option<Vec<String>>), DescriptionError> {
    let name = raw.name.ok_or_else(|| DescriptionError::MissingName {
        value_reference: raw.value_reference.clone(),
    })?;
    let r = Reader::variable(&name);
    let value_reference = r
        .parse(
            "valueReference",
            &raw.value_reference,
            parse_u32,
            "xs:unsignedInt",
        )?
        .ok_or_else(|| DescriptionError::MissingAttribute {
            variable: name.clone(),
            attribute: "valueReference",
        })?;
    let causality1 = r
        .parse(
            "causality",
            &raw.causality,
            Causality1::parse,
            "FMI 1.0 causality (input, output, internal, none)",
        )?
        .unwrap_or(Causality1::Internal);
    let variability1 = r
        .parse(
            "variability",
            &raw.variability,
            Variability1::parse,
            "FMI 1.0 variability (constant, parameter, discrete, continuous)",
        )?
        .unwrap_or(Variability1::Continuous);
    let alias = r
        .parse(
            "alias",
            &raw.alias,
            Alias1::parse,
            "FMI 1.0 alias (noAlias, alias, negatedAlias)",
        )?
        .unwrap_or(Alias1::NoAlias);
    let (causality, variability) = map_causality_variability(causality1, variability1);

    let elements = [
        raw.real.map(|e| (BaseType::Real, e)),
        raw.integer.map(|e| (BaseType::Integer, e)),
        raw.boolean.map(|e| (BaseType::Boolean, e)),
        raw.string.map(|e| (BaseType::String, e)),
        raw.enumeration.map(|e| (BaseType::Enumeration, e)),
    ];
    let count = elements.iter().flatten().count();
    if count > 1 {
        return Err(DescriptionError::MultipleTypeElements {
            variable: name,
            count,
        });
    }
    let Some((base_type, e)) = elements.into_iter().flatten().next() else {
        return Err(DescriptionError::MissingTypeElement { variable: name });
    };
    if let Some(declared) = &e.declared_type {
        match types.iter().find(|t| &t.name == declared) {
            None => {
                return Err(DescriptionError::UndeclaredType {
                    variable: name,
                    declared_type: declared.clone(),
                })
            }
            Some(t) if t.kind.base_type() != base_type => {
                return Err(DescriptionError::DeclaredTypeMismatch {
                    variable: name,
                    base_type: base_type.as_str(),
                    declared_type: declared.clone(),
                })
            }
            Some(_) => {}
        }
    }
    let fixed = r.bool("fixed", &e.fixed)?.unwrap_or(true);
    let initial = (e.start.is_some() && causality != Causality::Input).then_some(
        if fixed || causality == Causality::Parameter {
            Initial::Exact
        } else {
            Initial::Approx
        },
    );
    let scalar_type = match base_type {
        BaseType::Real => ScalarType::Real(RealAttributes {
            declared_type: e.declared_type,
            quantity: e.quantity,
            unit: e.unit,
            display_unit: e.display_unit,
            relative_quantity: r.bool("relativeQuantity", &e.relative_quantity)?,
            min: r.f64("min", &e.min)?,
            max: r.f64("max", &e.max)?,
            nominal: r.f64("nominal", &e.nominal)?,
            unbounded: None,
            start: r.f64("start", &e.start)?,
            derivative: None,
            reinit: None,
        }),
        BaseType::Integer => ScalarType::Integer(IntegerAttributes {
            declared_type: e.declared_type,
            quantity: e.quantity,
            min: r.i32("min", &e.min)?,
            max: r.i32("max", &e.max)?,
            start: r.i32("start", &e.start)?,
        }),
        BaseType::Boolean => ScalarType::Boolean(BooleanAttributes {
            declared_type: e.declared_type,
            start: r.bool("start", &e.start)?,
        }),
        BaseType::String => ScalarType::String(StringAttributes {
            declared_type: e.declared_type,
            start: e.start,
        }),
        BaseType::Enumeration => ScalarType::Enumeration(EnumerationAttributes {
            declared_type: e
                .declared_type
                .ok_or_else(|| DescriptionError::MissingAttribute {
                    variable: name.clone(),
                    attribute: "declaredType (required on Enumeration)",
                })?,
            quantity: e.quantity,
            min: r.i32("min", &e.min)?,
            max: r.i32("max", &e.max)?,
            start: r.i32("start", &e.start)?,
        }),
    };
    let depends_on = raw
        .direct_dependency
        .map(|d| d.names.into_iter().map(|n| n.trim().to_owned()).collect());
    let variable1 = Variable1 {
        name: name.clone(),
        value_reference,
        base_type,
        causality: causality1,
        variability: variability1,
        alias,
    };
    let variable = ScalarVariable {
        name,
        value_reference,
        description: raw.description,
        causality: Some(causality),
        variability: Some(variability),
        initial,
        can_handle_multiple_set_per_time_instant: None,
        scalar_type,
    };
    Ok((variable1, variable, depends_on))
}

/// ModelStructure/Outputs from the outputs' DirectDependency lists, by 1-based index.
fn structure(
    variables: &[ScalarVariable],
    outputs: Vec<(usize, Option<Vec<String>>)>,
) -> Result<ModelStructure, DescriptionError> {
    let mut structure = ModelStructure::default();
    for (position, depends_on) in outputs {
        let index = u32::try_from(position + 1)
            .map_err(|_| DescriptionError::Read("more variables than an index can count".into()))?;
        let dependencies = depends_on
            .map(|names| {
                names
                    .iter()
                    .map(|name| {
                        let found = (1u32..)
                            .zip(variables)
                            .find(|(_, v)| &v.name == name && v.causality() == Causality::Input);
                        found.map(|(i, _)| i).ok_or_else(|| {
                            DescriptionError::Fmi1DependencyNotAnInput {
                                output: variables[position].name.clone(),
                                input: name.clone(),
                            }
                        })
                    })
                    .collect::<Result<Vec<u32>, DescriptionError>>()
            })
            .transpose()?;
        structure.outputs.push(Unknown {
            index,
            dependencies,
            dependencies_kind: None,
        });
    }
    Ok(structure)
}

#[cfg(test)]
mod tests;
