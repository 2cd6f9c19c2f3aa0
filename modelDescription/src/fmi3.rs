//! FMI 3.0 `modelDescription.xml` (fmi3ModelDescription.xsd) as Rust types, written from the
//! same [`ModelTable`] as the FMI 2.0 description and read for any FMU.
//!
//! Differences from FMI 2.0 that shape these types: a variable is an element named by its
//! type (`<Float64>`, `<Int32>`, ...) rather than a `ScalarVariable` wrapping one; value
//! references are unique across all types; variables may be arrays (`<Dimension>`), so
//! `start`, `min` and friends are `xs:list`s and kept here as their text, to be parsed by
//! type; ModelStructure lists unknowns by value reference, one element per unknown; a
//! description must declare exactly one independent variable.
//!
//! Field order is the XSD's element order, because the serializer writes fields in
//! declaration order and the schema is a strict sequence. Reading ignores what it does not
//! know (Annotations, Terminals, ...).

use std::collections::HashMap;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::enums::default_initial;
use crate::error::DescriptionError;
use crate::schema::{BaseUnit, Category, DefaultExperiment};
use crate::table::{Causality, Initial, ModelTable, VariableDef, VariableType};
use crate::xsd::{
    de_bool, de_opt_u32_list, de_u32, format_f64, is_one, is_zero_f64, one, ser_f64,
    ser_opt_u32_list,
};
use crate::{VariableNamingConvention, GENERATION_TOOL};

/// An element holding a list of one repeated child, kept as a plain `Vec`.
macro_rules! wrapped {
    ($module:ident, $item:ty, $tag:literal) => {
        mod $module {
            use super::*;

            #[derive(Serialize)]
            struct Out<'a> {
                #[serde(rename = $tag)]
                items: &'a [$item],
            }

            #[derive(Deserialize)]
            struct In {
                #[serde(rename = $tag, default)]
                items: Vec<$item>,
            }

            pub(super) fn serialize<S: Serializer>(
                items: &[$item],
                s: S,
            ) -> Result<S::Ok, S::Error> {
                Out { items }.serialize(s)
            }

            pub(super) fn deserialize<'de, D: Deserializer<'de>>(
                d: D,
            ) -> Result<Vec<$item>, D::Error> {
                In::deserialize(d).map(|w| w.items)
            }
        }
    };
}

wrapped!(unit_list, Unit, "Unit");
wrapped!(category_list, Category, "Category");
wrapped!(type_list, TypeDefinition, "$value");
wrapped!(variable_list, Variable, "$value");

fn de_opt_bool<'de, D: Deserializer<'de>>(d: D) -> Result<Option<bool>, D::Error> {
    de_bool(d).map(Some)
}

fn de_i64<'de, D: Deserializer<'de>>(d: D) -> Result<i64, D::Error> {
    let text = String::deserialize(d)?;
    text.trim()
        .parse()
        .map_err(|_| serde::de::Error::custom(format!("\"{text}\" is not a valid xs:long")))
}

/// The root element `fmiModelDescription` of an FMI 3.0 description.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename = "fmiModelDescription")]
pub struct ModelDescription3 {
    #[serde(rename = "@fmiVersion")]
    pub fmi_version: String,
    #[serde(rename = "@modelName")]
    pub model_name: String,
    #[serde(rename = "@instantiationToken")]
    pub instantiation_token: String,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
    #[serde(rename = "@author", default, skip_serializing_if = "Option::is_none")]
    pub author: Option<String>,
    #[serde(rename = "@version", default, skip_serializing_if = "Option::is_none")]
    pub version: Option<String>,
    #[serde(
        rename = "@copyright",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub copyright: Option<String>,
    #[serde(rename = "@license", default, skip_serializing_if = "Option::is_none")]
    pub license: Option<String>,
    #[serde(
        rename = "@generationTool",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub generation_tool: Option<String>,
    #[serde(
        rename = "@generationDateAndTime",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub generation_date_and_time: Option<String>,
    #[serde(
        rename = "@variableNamingConvention",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub variable_naming_convention: Option<VariableNamingConvention>,

    #[serde(
        rename = "ModelExchange",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub model_exchange: Option<InterfaceType>,
    #[serde(
        rename = "CoSimulation",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub co_simulation: Option<CoSimulation3>,
    #[serde(
        rename = "ScheduledExecution",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub scheduled_execution: Option<InterfaceType>,
    #[serde(
        rename = "UnitDefinitions",
        default,
        with = "unit_list",
        skip_serializing_if = "Vec::is_empty"
    )]
    pub unit_definitions: Vec<Unit>,
    #[serde(
        rename = "TypeDefinitions",
        default,
        with = "type_list",
        skip_serializing_if = "Vec::is_empty"
    )]
    pub type_definitions: Vec<TypeDefinition>,
    #[serde(
        rename = "LogCategories",
        default,
        with = "category_list",
        skip_serializing_if = "Vec::is_empty"
    )]
    pub log_categories: Vec<Category>,
    #[serde(
        rename = "DefaultExperiment",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub default_experiment: Option<DefaultExperiment>,
    #[serde(rename = "ModelVariables", with = "variable_list")]
    pub model_variables: Vec<Variable>,
    #[serde(rename = "ModelStructure", default)]
    pub model_structure: ModelStructure3,
}

/// `ModelExchange` or `ScheduledExecution`: the model identifier, and the flags written for
/// a Model Exchange element (absent ones read as `None`, the standard's false).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct InterfaceType {
    #[serde(rename = "@modelIdentifier")]
    pub model_identifier: String,
    /// Model Exchange only.
    #[serde(
        rename = "@needsCompletedIntegratorStep",
        default,
        deserialize_with = "de_opt_bool",
        skip_serializing_if = "Option::is_none"
    )]
    pub needs_completed_integrator_step: Option<bool>,
    #[serde(
        rename = "@canGetAndSetFMUState",
        default,
        deserialize_with = "de_opt_bool",
        skip_serializing_if = "Option::is_none"
    )]
    pub can_get_and_set_fmu_state: Option<bool>,
    /// Read for a Model Exchange master, never written.
    #[serde(
        rename = "@canBeInstantiatedOnlyOncePerProcess",
        default,
        deserialize_with = "de_opt_bool",
        skip_serializing_if = "Option::is_none"
    )]
    pub can_be_instantiated_only_once_per_process: Option<bool>,
    #[serde(
        rename = "@canSerializeFMUState",
        default,
        deserialize_with = "de_opt_bool",
        skip_serializing_if = "Option::is_none"
    )]
    pub can_serialize_fmu_state: Option<bool>,
    #[serde(
        rename = "@providesDirectionalDerivatives",
        default,
        deserialize_with = "de_opt_bool",
        skip_serializing_if = "Option::is_none"
    )]
    pub provides_directional_derivatives: Option<bool>,
}

/// `CoSimulation`: the capability flags a master must respect. Absent flags read as the
/// standard's defaults (false, 0).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CoSimulation3 {
    #[serde(rename = "@modelIdentifier")]
    pub model_identifier: String,
    #[serde(rename = "@needsExecutionTool", default, deserialize_with = "de_bool")]
    pub needs_execution_tool: bool,
    #[serde(
        rename = "@canBeInstantiatedOnlyOncePerProcess",
        default,
        deserialize_with = "de_bool"
    )]
    pub can_be_instantiated_only_once_per_process: bool,
    #[serde(
        rename = "@canGetAndSetFMUState",
        default,
        deserialize_with = "de_bool"
    )]
    pub can_get_and_set_fmu_state: bool,
    #[serde(
        rename = "@canSerializeFMUState",
        default,
        deserialize_with = "de_bool"
    )]
    pub can_serialize_fmu_state: bool,
    #[serde(
        rename = "@providesDirectionalDerivatives",
        default,
        deserialize_with = "de_bool"
    )]
    pub provides_directional_derivatives: bool,
    #[serde(
        rename = "@providesAdjointDerivatives",
        default,
        deserialize_with = "de_bool"
    )]
    pub provides_adjoint_derivatives: bool,
    #[serde(
        rename = "@providesPerElementDependencies",
        default,
        deserialize_with = "de_bool"
    )]
    pub provides_per_element_dependencies: bool,
    #[serde(
        rename = "@canHandleVariableCommunicationStepSize",
        default,
        deserialize_with = "de_bool"
    )]
    pub can_handle_variable_communication_step_size: bool,
    #[serde(
        rename = "@fixedInternalStepSize",
        default,
        deserialize_with = "crate::xsd::de_opt_f64",
        serialize_with = "crate::xsd::ser_opt_f64",
        skip_serializing_if = "Option::is_none"
    )]
    pub fixed_internal_step_size: Option<f64>,
    #[serde(
        rename = "@maxOutputDerivativeOrder",
        default,
        deserialize_with = "de_u32"
    )]
    pub max_output_derivative_order: u32,
    #[serde(
        rename = "@recommendedIntermediateInputSmoothness",
        default,
        deserialize_with = "crate::xsd::de_i32"
    )]
    pub recommended_intermediate_input_smoothness: i32,
    #[serde(
        rename = "@providesIntermediateUpdate",
        default,
        deserialize_with = "de_bool"
    )]
    pub provides_intermediate_update: bool,
    #[serde(
        rename = "@mightReturnEarlyFromDoStep",
        default,
        deserialize_with = "de_bool"
    )]
    pub might_return_early_from_do_step: bool,
    #[serde(
        rename = "@canReturnEarlyAfterIntermediateUpdate",
        default,
        deserialize_with = "de_bool"
    )]
    pub can_return_early_after_intermediate_update: bool,
    #[serde(rename = "@hasEventMode", default, deserialize_with = "de_bool")]
    pub has_event_mode: bool,
    #[serde(
        rename = "@providesEvaluateDiscreteStates",
        default,
        deserialize_with = "de_bool"
    )]
    pub provides_evaluate_discrete_states: bool,
}

/// `Unit` in `UnitDefinitions`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Unit {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "BaseUnit", default, skip_serializing_if = "Option::is_none")]
    pub base_unit: Option<BaseUnit>,
    #[serde(rename = "DisplayUnit", default, skip_serializing_if = "Vec::is_empty")]
    pub display_units: Vec<DisplayUnit3>,
}

/// `DisplayUnit`: `value_display = factor * value_unit + offset`, or with `inverse`,
/// `value_display = 1 / value_unit` (FMI 3.0 adds `inverse`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DisplayUnit3 {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(
        rename = "@factor",
        default = "one",
        deserialize_with = "crate::xsd::de_f64",
        serialize_with = "ser_f64",
        skip_serializing_if = "is_one"
    )]
    pub factor: f64,
    #[serde(
        rename = "@offset",
        default,
        deserialize_with = "crate::xsd::de_f64",
        serialize_with = "ser_f64",
        skip_serializing_if = "is_zero_f64"
    )]
    pub offset: f64,
    #[serde(
        rename = "@inverse",
        default,
        deserialize_with = "de_bool",
        skip_serializing_if = "std::ops::Not::not"
    )]
    pub inverse: bool,
}

/// The attributes a variable or a type definition may carry, whatever its type. Numbers are
/// kept as written: their type (and whether they are a list, for arrays) depends on the
/// element, so they are parsed by whoever knows it ([`Variable::start_values`] and friends).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Attributes {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(
        rename = "@valueReference",
        default,
        deserialize_with = "de_opt_u32",
        skip_serializing_if = "Option::is_none"
    )]
    pub value_reference: Option<u32>,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
    #[serde(
        rename = "@causality",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub causality: Option<String>,
    #[serde(
        rename = "@variability",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub variability: Option<String>,
    #[serde(rename = "@initial", default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<String>,
    #[serde(
        rename = "@canHandleMultipleSetPerTimeInstant",
        default,
        deserialize_with = "de_opt_bool",
        skip_serializing_if = "Option::is_none"
    )]
    pub can_handle_multiple_set_per_time_instant: Option<bool>,
    #[serde(
        rename = "@intermediateUpdate",
        default,
        deserialize_with = "de_opt_bool",
        skip_serializing_if = "Option::is_none"
    )]
    pub intermediate_update: Option<bool>,
    #[serde(
        rename = "@previous",
        default,
        deserialize_with = "de_opt_u32",
        skip_serializing_if = "Option::is_none"
    )]
    pub previous: Option<u32>,
    #[serde(rename = "@clocks", default, skip_serializing_if = "Option::is_none")]
    pub clocks: Option<String>,
    #[serde(
        rename = "@declaredType",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub declared_type: Option<String>,
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    #[serde(rename = "@unit", default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    #[serde(
        rename = "@displayUnit",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub display_unit: Option<String>,
    #[serde(
        rename = "@relativeQuantity",
        default,
        deserialize_with = "de_opt_bool",
        skip_serializing_if = "Option::is_none"
    )]
    pub relative_quantity: Option<bool>,
    #[serde(
        rename = "@unbounded",
        default,
        deserialize_with = "de_opt_bool",
        skip_serializing_if = "Option::is_none"
    )]
    pub unbounded: Option<bool>,
    #[serde(rename = "@min", default, skip_serializing_if = "Option::is_none")]
    pub min: Option<String>,
    #[serde(rename = "@max", default, skip_serializing_if = "Option::is_none")]
    pub max: Option<String>,
    #[serde(rename = "@nominal", default, skip_serializing_if = "Option::is_none")]
    pub nominal: Option<String>,
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<String>,
    #[serde(
        rename = "@derivative",
        default,
        deserialize_with = "de_opt_u32",
        skip_serializing_if = "Option::is_none"
    )]
    pub derivative: Option<u32>,
    #[serde(
        rename = "@reinit",
        default,
        deserialize_with = "de_opt_bool",
        skip_serializing_if = "Option::is_none"
    )]
    pub reinit: Option<bool>,
    #[serde(rename = "@mimeType", default, skip_serializing_if = "Option::is_none")]
    pub mime_type: Option<String>,
    #[serde(
        rename = "@maxSize",
        default,
        deserialize_with = "de_opt_u32",
        skip_serializing_if = "Option::is_none"
    )]
    pub max_size: Option<u32>,
    #[serde(
        rename = "@intervalVariability",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub interval_variability: Option<String>,
    #[serde(rename = "Dimension", default, skip_serializing_if = "Vec::is_empty")]
    pub dimensions: Vec<Dimension>,
    /// `<Start value="..."/>` children of String and Binary variables.
    #[serde(rename = "Start", default, skip_serializing_if = "Vec::is_empty")]
    pub start_elements: Vec<StartValue>,
    #[serde(rename = "Alias", default, skip_serializing_if = "Vec::is_empty")]
    pub aliases: Vec<Alias>,
    /// The items of an `EnumerationType`.
    #[serde(rename = "Item", default, skip_serializing_if = "Vec::is_empty")]
    pub items: Vec<Item3>,
}

fn de_opt_u32<'de, D: Deserializer<'de>>(d: D) -> Result<Option<u32>, D::Error> {
    de_u32(d).map(Some)
}

/// `Dimension` of an array variable: a fixed `start`, or the value reference of the
/// structural parameter that holds its size.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dimension {
    #[serde(
        rename = "@start",
        default,
        deserialize_with = "de_opt_u64",
        skip_serializing_if = "Option::is_none"
    )]
    pub start: Option<u64>,
    #[serde(
        rename = "@valueReference",
        default,
        deserialize_with = "de_opt_u32",
        skip_serializing_if = "Option::is_none"
    )]
    pub value_reference: Option<u32>,
}

fn de_opt_u64<'de, D: Deserializer<'de>>(d: D) -> Result<Option<u64>, D::Error> {
    let text = String::deserialize(d)?;
    text.trim()
        .parse()
        .map(Some)
        .map_err(|_| serde::de::Error::custom(format!("\"{text}\" is not a valid xs:unsignedLong")))
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StartValue {
    #[serde(rename = "@value")]
    pub value: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Alias {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
    #[serde(
        rename = "@displayUnit",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub display_unit: Option<String>,
}

/// One `Item` of an `EnumerationType` (values are `xs:long` in FMI 3.0).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Item3 {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@value", deserialize_with = "de_i64")]
    pub value: i64,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
}

/// A variable of `ModelVariables`: the element names its type.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Variable {
    Float32(Attributes),
    Float64(Attributes),
    Int8(Attributes),
    UInt8(Attributes),
    Int16(Attributes),
    UInt16(Attributes),
    Int32(Attributes),
    UInt32(Attributes),
    Int64(Attributes),
    UInt64(Attributes),
    Boolean(Attributes),
    String(Attributes),
    Binary(Attributes),
    Enumeration(Attributes),
    Clock(Attributes),
}

/// A `SimpleType` of `TypeDefinitions`: the element names its type.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum TypeDefinition {
    Float32Type(Attributes),
    Float64Type(Attributes),
    Int8Type(Attributes),
    UInt8Type(Attributes),
    Int16Type(Attributes),
    UInt16Type(Attributes),
    Int32Type(Attributes),
    UInt32Type(Attributes),
    Int64Type(Attributes),
    UInt64Type(Attributes),
    BooleanType(Attributes),
    StringType(Attributes),
    BinaryType(Attributes),
    EnumerationType(Attributes),
    ClockType(Attributes),
}

impl TypeDefinition {
    pub fn attributes(&self) -> &Attributes {
        match self {
            TypeDefinition::Float32Type(a)
            | TypeDefinition::Float64Type(a)
            | TypeDefinition::Int8Type(a)
            | TypeDefinition::UInt8Type(a)
            | TypeDefinition::Int16Type(a)
            | TypeDefinition::UInt16Type(a)
            | TypeDefinition::Int32Type(a)
            | TypeDefinition::UInt32Type(a)
            | TypeDefinition::Int64Type(a)
            | TypeDefinition::UInt64Type(a)
            | TypeDefinition::BooleanType(a)
            | TypeDefinition::StringType(a)
            | TypeDefinition::BinaryType(a)
            | TypeDefinition::EnumerationType(a)
            | TypeDefinition::ClockType(a) => a,
        }
    }

    /// The variable element this type is for (`Float64` for `Float64Type`).
    pub fn variable_type_name(&self) -> &'static str {
        match self {
            TypeDefinition::Float32Type(_) => "Float32",
            TypeDefinition::Float64Type(_) => "Float64",
            TypeDefinition::Int8Type(_) => "Int8",
            TypeDefinition::UInt8Type(_) => "UInt8",
            TypeDefinition::Int16Type(_) => "Int16",
            TypeDefinition::UInt16Type(_) => "UInt16",
            TypeDefinition::Int32Type(_) => "Int32",
            TypeDefinition::UInt32Type(_) => "UInt32",
            TypeDefinition::Int64Type(_) => "Int64",
            TypeDefinition::UInt64Type(_) => "UInt64",
            TypeDefinition::BooleanType(_) => "Boolean",
            TypeDefinition::StringType(_) => "String",
            TypeDefinition::BinaryType(_) => "Binary",
            TypeDefinition::EnumerationType(_) => "Enumeration",
            TypeDefinition::ClockType(_) => "Clock",
        }
    }
}

impl Variable {
    /// The element name, which is the variable's type (`Float64`, `Int32`, ...).
    pub fn type_name(&self) -> &'static str {
        match self {
            Variable::Float32(_) => "Float32",
            Variable::Float64(_) => "Float64",
            Variable::Int8(_) => "Int8",
            Variable::UInt8(_) => "UInt8",
            Variable::Int16(_) => "Int16",
            Variable::UInt16(_) => "UInt16",
            Variable::Int32(_) => "Int32",
            Variable::UInt32(_) => "UInt32",
            Variable::Int64(_) => "Int64",
            Variable::UInt64(_) => "UInt64",
            Variable::Boolean(_) => "Boolean",
            Variable::String(_) => "String",
            Variable::Binary(_) => "Binary",
            Variable::Enumeration(_) => "Enumeration",
            Variable::Clock(_) => "Clock",
        }
    }

    pub fn attributes(&self) -> &Attributes {
        match self {
            Variable::Float32(a)
            | Variable::Float64(a)
            | Variable::Int8(a)
            | Variable::UInt8(a)
            | Variable::Int16(a)
            | Variable::UInt16(a)
            | Variable::Int32(a)
            | Variable::UInt32(a)
            | Variable::Int64(a)
            | Variable::UInt64(a)
            | Variable::Boolean(a)
            | Variable::String(a)
            | Variable::Binary(a)
            | Variable::Enumeration(a)
            | Variable::Clock(a) => a,
        }
    }

    pub fn name(&self) -> &str {
        &self.attributes().name
    }

    /// The value reference (required on every variable; `None` only in a malformed file).
    pub fn value_reference(&self) -> Option<u32> {
        self.attributes().value_reference
    }

    /// The effective causality (the standard's default is `local`).
    pub fn causality(&self) -> &str {
        self.attributes().causality.as_deref().unwrap_or("local")
    }

    /// The items of the `start` list, or of the `<Start>` children of String and Binary
    /// variables.
    pub fn start_values(&self) -> Vec<&str> {
        let a = self.attributes();
        match &a.start {
            Some(list) => list.split_whitespace().collect(),
            None => a.start_elements.iter().map(|s| s.value.as_str()).collect(),
        }
    }
}

/// `ModelStructure`: the unknowns, each an element naming a variable by value reference.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ModelStructure3 {
    #[serde(rename = "Output", default, skip_serializing_if = "Vec::is_empty")]
    pub outputs: Vec<Unknown3>,
    #[serde(
        rename = "ContinuousStateDerivative",
        default,
        skip_serializing_if = "Vec::is_empty"
    )]
    pub continuous_state_derivatives: Vec<Unknown3>,
    #[serde(
        rename = "ClockedState",
        default,
        skip_serializing_if = "Vec::is_empty"
    )]
    pub clocked_states: Vec<Unknown3>,
    #[serde(
        rename = "InitialUnknown",
        default,
        skip_serializing_if = "Vec::is_empty"
    )]
    pub initial_unknowns: Vec<Unknown3>,
    #[serde(
        rename = "EventIndicator",
        default,
        skip_serializing_if = "Vec::is_empty"
    )]
    pub event_indicators: Vec<Unknown3>,
}

/// An unknown and the knowns it depends on, all by value reference.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Unknown3 {
    #[serde(rename = "@valueReference", deserialize_with = "de_u32")]
    pub value_reference: u32,
    /// `None` (attribute absent): depends on all knowns. `Some(vec![])` (`dependencies=""`):
    /// depends on none.
    #[serde(
        rename = "@dependencies",
        default,
        deserialize_with = "de_opt_u32_list",
        serialize_with = "ser_opt_u32_list",
        skip_serializing_if = "Option::is_none"
    )]
    pub dependencies: Option<Vec<u32>>,
    #[serde(
        rename = "@dependenciesKind",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub dependencies_kind: Option<String>,
}

const XML_DECLARATION: &str = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";

/// The `fmiVersion` written: the FMI 3.0 standard's own version string.
pub const FMI3_VERSION: &str = "3.0";

impl ModelDescription3 {
    /// The complete FMI 3.0 description of the FMU a table defines. The table is checked by
    /// exactly the rules of the FMI 2.0 description (they coincide for the variables a table
    /// can hold), plus FMI 3.0's: value references unique across all types, and room for the
    /// independent variable `time` at [`ModelTable::time_value_reference`].
    pub fn from_table(table: &ModelTable) -> Result<ModelDescription3, DescriptionError> {
        let checked = crate::ModelDescription::from_table(table)?;
        check_unique_value_references(table)?;
        if table.variable_by_name(TIME).is_some() {
            return Err(DescriptionError::DuplicateName {
                name: TIME.to_owned(),
            });
        }
        let caps = &table.capabilities;
        let mut model_variables = Vec::with_capacity(table.variables.len() + 1);
        model_variables.push(Variable::Float64(Attributes {
            name: TIME.to_owned(),
            value_reference: Some(table.time_value_reference()),
            description: Some("Simulation time".to_owned()),
            causality: Some("independent".to_owned()),
            variability: Some("continuous".to_owned()),
            unit: table
                .units
                .iter()
                .any(|u| u.name == "s")
                .then(|| "s".to_owned()),
            ..Attributes::default()
        }));
        model_variables.extend(table.variables.iter().map(|v| variable(table, v)));
        Ok(ModelDescription3 {
            fmi_version: FMI3_VERSION.to_owned(),
            model_name: checked.model_name,
            instantiation_token: table.guid(),
            description: checked.description,
            author: None,
            version: checked.version,
            copyright: None,
            license: None,
            generation_tool: Some(GENERATION_TOOL.to_owned()),
            generation_date_and_time: None,
            variable_naming_convention: Some(VariableNamingConvention::Flat),
            model_exchange: table.model_exchange().map(|_| InterfaceType {
                model_identifier: table.model_identifier.to_owned(),
                // No step events: fmi3CompletedIntegratorStep does nothing a host must wait for.
                needs_completed_integrator_step: Some(false),
                can_get_and_set_fmu_state: Some(caps.can_get_and_set_fmu_state),
                can_serialize_fmu_state: Some(caps.can_serialize_fmu_state),
                provides_directional_derivatives: Some(false),
                can_be_instantiated_only_once_per_process: None,
            }),
            co_simulation: Some(CoSimulation3 {
                model_identifier: table.model_identifier.to_owned(),
                can_get_and_set_fmu_state: caps.can_get_and_set_fmu_state,
                can_serialize_fmu_state: caps.can_serialize_fmu_state,
                provides_directional_derivatives: caps.provides_directional_derivative,
                can_handle_variable_communication_step_size: caps
                    .can_handle_variable_communication_step_size,
                max_output_derivative_order: caps.max_output_derivative_order,
                ..CoSimulation3::default()
            }),
            scheduled_execution: None,
            unit_definitions: checked
                .unit_definitions
                .into_iter()
                .map(|u| Unit {
                    name: u.name,
                    base_unit: u.base_unit,
                    display_units: u
                        .display_units
                        .into_iter()
                        .map(|d| DisplayUnit3 {
                            name: d.name,
                            factor: d.factor,
                            offset: d.offset,
                            inverse: false,
                        })
                        .collect(),
                })
                .collect(),
            type_definitions: Vec::new(),
            log_categories: checked.log_categories,
            default_experiment: checked.default_experiment,
            model_variables,
            model_structure: model_structure(table),
        })
    }

    /// The description as a UTF-8 XML document, indented by two spaces. Deterministic: the
    /// same description always gives the same bytes.
    pub fn to_xml(&self) -> Result<String, DescriptionError> {
        let mut body = String::new();
        let mut serializer =
            quick_xml::se::Serializer::with_root(&mut body, Some("fmiModelDescription"))
                .map_err(|e| DescriptionError::Write(e.to_string()))?;
        serializer.indent(' ', 2);
        serializer.set_quote_level(quick_xml::se::QuoteLevel::Full);
        self.serialize(serializer)
            .map_err(|e| DescriptionError::Write(e.to_string()))?;
        let mut xml = String::with_capacity(XML_DECLARATION.len() + body.len() + 1);
        xml.push_str(XML_DECLARATION);
        xml.push_str(&body);
        xml.push('\n');
        Ok(xml)
    }

    /// Reads an FMI 3.0 description. Lenient with what a master does not use (unknown
    /// elements and attributes are skipped), strict with the version: anything but 3.x is
    /// refused naming it.
    pub fn from_xml(xml: &str) -> Result<ModelDescription3, DescriptionError> {
        let xml = xml.strip_prefix('\u{feff}').unwrap_or(xml);
        if let Ok(probe) = quick_xml::de::from_str::<VersionProbe>(xml) {
            if !probe.fmi_version.trim().starts_with("3.") {
                return Err(DescriptionError::NotFmi3 {
                    version: probe.fmi_version,
                });
            }
        }
        quick_xml::de::from_str(xml).map_err(|e| crate::error::read_error(e, xml))
    }

    /// The variable a value reference names.
    pub fn variable(&self, value_reference: u32) -> Option<&Variable> {
        self.model_variables
            .iter()
            .find(|v| v.value_reference() == Some(value_reference))
    }

    pub fn variable_by_name(&self, name: &str) -> Option<&Variable> {
        self.model_variables.iter().find(|v| v.name() == name)
    }
}

/// Whether `xml` is an FMI 3.x description (its root's `fmiVersion` says so), read without
/// parsing the rest, so a host can pick the reader by version.
pub fn is_fmi3(xml: &str) -> bool {
    let xml = xml.strip_prefix('\u{feff}').unwrap_or(xml);
    quick_xml::de::from_str::<VersionProbe>(xml)
        .is_ok_and(|probe| probe.fmi_version.trim().starts_with("3."))
}

#[derive(Deserialize)]
struct VersionProbe {
    #[serde(rename = "@fmiVersion")]
    fmi_version: String,
}

const TIME: &str = "time";

/// FMI 3.0 value references name one variable whatever its type (aliases aside, which our
/// tables do not have); the FMI 2.0 check only looks within each accessor type.
fn check_unique_value_references(table: &ModelTable) -> Result<(), DescriptionError> {
    let mut seen: HashMap<u32, &str> = HashMap::new();
    seen.insert(table.time_value_reference(), TIME);
    for v in table.variables {
        if let Some(first) = seen.insert(v.value_reference, v.name) {
            return Err(DescriptionError::DuplicateValueReference {
                value_reference: v.value_reference,
                base_type: "FMI 3.0",
                first: first.to_owned(),
                second: v.name.to_owned(),
            });
        }
    }
    Ok(())
}

fn non_empty(text: &str) -> Option<String> {
    (!text.is_empty()).then(|| text.to_owned())
}

/// A table's variable as FMI 3.0 types it: Real as Float64, Integer as Int32, Boolean.
fn variable(table: &ModelTable, v: &VariableDef) -> Variable {
    let mut a = Attributes {
        name: v.name.to_owned(),
        value_reference: Some(v.value_reference),
        description: non_empty(v.description),
        causality: Some(v.causality.as_str().to_owned()),
        variability: Some(v.variability.as_str().to_owned()),
        initial: v.initial.map(|i| i.as_str().to_owned()),
        ..Attributes::default()
    };
    // NaN cannot occur: the FMI 2.0 checks refused it.
    let float = |x: Option<f64>| x.and_then(format_f64);
    match v.variable_type {
        VariableType::Real {
            unit,
            start,
            min,
            max,
        } => {
            a.derivative = table
                .model_exchange()
                .and_then(|me| me.state_of(v.value_reference));
            a.unit = unit.map(str::to_owned);
            a.min = float(min);
            a.max = float(max);
            a.start = float(start);
            Variable::Float64(a)
        }
        VariableType::Integer { start, min, max } => {
            a.min = min.map(|x| x.to_string());
            a.max = max.map(|x| x.to_string());
            a.start = start.map(|x| x.to_string());
            Variable::Int32(a)
        }
        VariableType::Boolean { start } => {
            a.start = start.map(|b| b.to_string());
            Variable::Boolean(a)
        }
    }
}

/// Outputs with the inputs they depend on directly, and the initial unknowns: the outputs
/// computed in Initialization Mode and the calculated parameters (as in FMI 2.0, by value
/// reference instead of by index).
fn model_structure(table: &ModelTable) -> ModelStructure3 {
    let mut structure = ModelStructure3::default();
    let me = table.model_exchange();
    // In the order of the state vector, as the standard orders the states; dependencies left
    // out, as in FMI 2.0 ("depends on all knowns").
    for s in me.map_or(&[][..], |me| me.states) {
        structure.continuous_state_derivatives.push(Unknown3 {
            value_reference: s.derivative,
            dependencies: None,
            dependencies_kind: None,
        });
    }
    for v in table.variables {
        if v.causality == Causality::Output {
            let mut dependencies = v.depends_on.to_vec();
            dependencies.sort_unstable();
            structure.outputs.push(Unknown3 {
                value_reference: v.value_reference,
                dependencies: Some(dependencies),
                dependencies_kind: None,
            });
        }
        let initial = v
            .initial
            .or_else(|| default_initial(v.causality, v.variability));
        let calculated = matches!(initial, Some(Initial::Calculated | Initial::Approx));
        let vr = v.value_reference;
        let exposed_at_init = match v.causality {
            Causality::Output => calculated,
            Causality::CalculatedParameter => true,
            // States and state derivatives calculated in Initialization Mode.
            _ => calculated && me.is_some_and(|me| me.is_state(vr) || me.state_of(vr).is_some()),
        };
        if exposed_at_init {
            // Dependencies left out: "depends on all knowns", always true and always valid.
            structure.initial_unknowns.push(Unknown3 {
                value_reference: v.value_reference,
                dependencies: None,
                dependencies_kind: None,
            });
        }
    }
    structure
}
