//! The elements of an FMI 2.0 `modelDescription.xml` (fmi2ModelDescription.xsd).
//!
//! Field order is the XSD's element order, because the serializer writes fields in declaration
//! order and the schema is a strict sequence. Attributes are `@`-prefixed (quick-xml's
//! convention) and come before elements. Reading ignores what it does not know
//! (VendorAnnotations, Annotations, SourceFiles, ...).

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::enums::{de_opt_kinds, ser_opt_kinds, DependencyKind, VariableNamingConvention};
use crate::variable::ScalarVariable;
use crate::xsd::{
    de_bool, de_f64, de_i32, de_opt_f64, de_opt_u32, de_opt_u32_list, de_u32, is_one, is_zero,
    is_zero_f64, one, ser_f64, ser_opt_f64, ser_opt_u32_list,
};

/// An element holding a list of one repeated child, such as `<UnitDefinitions><Unit/>...`,
/// kept as a plain `Vec` in our types.
macro_rules! wrapped_list {
    ($module:ident, $item:ty, $tag:literal) => {
        pub(crate) mod $module {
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

            pub(crate) fn serialize<S: Serializer>(
                items: &[$item],
                s: S,
            ) -> Result<S::Ok, S::Error> {
                Out { items }.serialize(s)
            }

            pub(crate) fn deserialize<'de, D: Deserializer<'de>>(
                d: D,
            ) -> Result<Vec<$item>, D::Error> {
                In::deserialize(d).map(|w| w.items)
            }
        }
    };
}

wrapped_list!(unit_list, Unit, "Unit");
wrapped_list!(simple_type_list, SimpleType, "SimpleType");
wrapped_list!(category_list, Category, "Category");
wrapped_list!(variable_list, ScalarVariable, "ScalarVariable");
wrapped_list!(unknown_list, Unknown, "Unknown");

/// The root element `fmiModelDescription`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename = "fmiModelDescription")]
pub struct ModelDescription {
    #[serde(rename = "@fmiVersion")]
    pub fmi_version: String,
    #[serde(rename = "@modelName")]
    pub model_name: String,
    #[serde(rename = "@guid")]
    pub guid: String,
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
        rename = "@numberOfEventIndicators",
        default,
        deserialize_with = "de_opt_u32",
        skip_serializing_if = "Option::is_none"
    )]
    pub number_of_event_indicators: Option<u32>,

    #[serde(
        rename = "ModelExchange",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub model_exchange: Option<ModelExchange>,
    #[serde(
        rename = "CoSimulation",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub co_simulation: Option<CoSimulation>,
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
        with = "simple_type_list",
        skip_serializing_if = "Vec::is_empty"
    )]
    pub type_definitions: Vec<SimpleType>,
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
    pub model_variables: Vec<ScalarVariable>,
    #[serde(rename = "ModelStructure")]
    pub model_structure: ModelStructure,
}

/// `ModelExchange`: read, and written for a table that offers Model Exchange.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelExchange {
    #[serde(rename = "@modelIdentifier")]
    pub model_identifier: String,
    #[serde(rename = "@needsExecutionTool", default, deserialize_with = "de_bool")]
    pub needs_execution_tool: bool,
    #[serde(
        rename = "@completedIntegratorStepNotNeeded",
        default,
        deserialize_with = "de_bool"
    )]
    pub completed_integrator_step_not_needed: bool,
    #[serde(
        rename = "@canBeInstantiatedOnlyOncePerProcess",
        default,
        deserialize_with = "de_bool"
    )]
    pub can_be_instantiated_only_once_per_process: bool,
    #[serde(
        rename = "@canNotUseMemoryManagementFunctions",
        default,
        deserialize_with = "de_bool"
    )]
    pub can_not_use_memory_management_functions: bool,
    #[serde(
        rename = "@canGetAndSetFMUstate",
        default,
        deserialize_with = "de_bool"
    )]
    pub can_get_and_set_fmu_state: bool,
    #[serde(
        rename = "@canSerializeFMUstate",
        default,
        deserialize_with = "de_bool"
    )]
    pub can_serialize_fmu_state: bool,
    #[serde(
        rename = "@providesDirectionalDerivative",
        default,
        deserialize_with = "de_bool"
    )]
    pub provides_directional_derivative: bool,
}

/// `CoSimulation`: the capability flags a master must respect. Absent flags read as the
/// standard's defaults (false, 0).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CoSimulation {
    #[serde(rename = "@modelIdentifier")]
    pub model_identifier: String,
    #[serde(rename = "@needsExecutionTool", default, deserialize_with = "de_bool")]
    pub needs_execution_tool: bool,
    #[serde(
        rename = "@canHandleVariableCommunicationStepSize",
        default,
        deserialize_with = "de_bool"
    )]
    pub can_handle_variable_communication_step_size: bool,
    #[serde(
        rename = "@canInterpolateInputs",
        default,
        deserialize_with = "de_bool"
    )]
    pub can_interpolate_inputs: bool,
    #[serde(
        rename = "@maxOutputDerivativeOrder",
        default,
        deserialize_with = "de_u32"
    )]
    pub max_output_derivative_order: u32,
    /// Spelled `canRunAsynchronuously` in the standard; kept so.
    #[serde(
        rename = "@canRunAsynchronuously",
        default,
        deserialize_with = "de_bool"
    )]
    pub can_run_asynchronuously: bool,
    #[serde(
        rename = "@canBeInstantiatedOnlyOncePerProcess",
        default,
        deserialize_with = "de_bool"
    )]
    pub can_be_instantiated_only_once_per_process: bool,
    #[serde(
        rename = "@canNotUseMemoryManagementFunctions",
        default,
        deserialize_with = "de_bool"
    )]
    pub can_not_use_memory_management_functions: bool,
    #[serde(
        rename = "@canGetAndSetFMUstate",
        default,
        deserialize_with = "de_bool"
    )]
    pub can_get_and_set_fmu_state: bool,
    #[serde(
        rename = "@canSerializeFMUstate",
        default,
        deserialize_with = "de_bool"
    )]
    pub can_serialize_fmu_state: bool,
    #[serde(
        rename = "@providesDirectionalDerivative",
        default,
        deserialize_with = "de_bool"
    )]
    pub provides_directional_derivative: bool,
}

/// `Unit` in `UnitDefinitions`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Unit {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "BaseUnit", default, skip_serializing_if = "Option::is_none")]
    pub base_unit: Option<BaseUnit>,
    #[serde(rename = "DisplayUnit", default, skip_serializing_if = "Vec::is_empty")]
    pub display_units: Vec<DisplayUnit>,
}

/// The unit's exponents of the SI base units, and `value_SI = factor * value + offset`.
/// Zero exponents, factor 1 and offset 0 are the defaults and are left out when written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BaseUnit {
    #[serde(
        rename = "@kg",
        default,
        deserialize_with = "de_i32",
        skip_serializing_if = "is_zero"
    )]
    pub kg: i32,
    #[serde(
        rename = "@m",
        default,
        deserialize_with = "de_i32",
        skip_serializing_if = "is_zero"
    )]
    pub m: i32,
    #[serde(
        rename = "@s",
        default,
        deserialize_with = "de_i32",
        skip_serializing_if = "is_zero"
    )]
    pub s: i32,
    #[serde(
        rename = "@A",
        default,
        deserialize_with = "de_i32",
        skip_serializing_if = "is_zero"
    )]
    pub a: i32,
    #[serde(
        rename = "@K",
        default,
        deserialize_with = "de_i32",
        skip_serializing_if = "is_zero"
    )]
    pub k: i32,
    #[serde(
        rename = "@mol",
        default,
        deserialize_with = "de_i32",
        skip_serializing_if = "is_zero"
    )]
    pub mol: i32,
    #[serde(
        rename = "@cd",
        default,
        deserialize_with = "de_i32",
        skip_serializing_if = "is_zero"
    )]
    pub cd: i32,
    #[serde(
        rename = "@rad",
        default,
        deserialize_with = "de_i32",
        skip_serializing_if = "is_zero"
    )]
    pub rad: i32,
    #[serde(
        rename = "@factor",
        default = "one",
        deserialize_with = "de_f64",
        serialize_with = "ser_f64",
        skip_serializing_if = "is_one"
    )]
    pub factor: f64,
    #[serde(
        rename = "@offset",
        default,
        deserialize_with = "de_f64",
        serialize_with = "ser_f64",
        skip_serializing_if = "is_zero_f64"
    )]
    pub offset: f64,
}

impl Default for BaseUnit {
    fn default() -> Self {
        BaseUnit {
            kg: 0,
            m: 0,
            s: 0,
            a: 0,
            k: 0,
            mol: 0,
            cd: 0,
            rad: 0,
            factor: 1.0,
            offset: 0.0,
        }
    }
}

/// `DisplayUnit`: `value_unit = factor * value_display_unit + offset`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DisplayUnit {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(
        rename = "@factor",
        default = "one",
        deserialize_with = "de_f64",
        serialize_with = "ser_f64",
        skip_serializing_if = "is_one"
    )]
    pub factor: f64,
    #[serde(
        rename = "@offset",
        default,
        deserialize_with = "de_f64",
        serialize_with = "ser_f64",
        skip_serializing_if = "is_zero_f64"
    )]
    pub offset: f64,
}

/// `SimpleType` in `TypeDefinitions`, referenced by a variable's `declaredType`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimpleType {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
    #[serde(rename = "$value")]
    pub kind: SimpleTypeKind,
}

/// The one type element of a `SimpleType`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum SimpleTypeKind {
    Real(RealType),
    Integer(IntegerType),
    Boolean,
    String,
    Enumeration(EnumerationType),
}

impl SimpleTypeKind {
    pub fn base_type(&self) -> crate::BaseType {
        match self {
            SimpleTypeKind::Real(_) => crate::BaseType::Real,
            SimpleTypeKind::Integer(_) => crate::BaseType::Integer,
            SimpleTypeKind::Boolean => crate::BaseType::Boolean,
            SimpleTypeKind::String => crate::BaseType::String,
            SimpleTypeKind::Enumeration(_) => crate::BaseType::Enumeration,
        }
    }
}

/// The attributes of a Real `SimpleType` (fmi2RealAttributes).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RealType {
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
        rename = "@min",
        default,
        deserialize_with = "de_opt_f64",
        serialize_with = "ser_opt_f64",
        skip_serializing_if = "Option::is_none"
    )]
    pub min: Option<f64>,
    #[serde(
        rename = "@max",
        default,
        deserialize_with = "de_opt_f64",
        serialize_with = "ser_opt_f64",
        skip_serializing_if = "Option::is_none"
    )]
    pub max: Option<f64>,
    #[serde(
        rename = "@nominal",
        default,
        deserialize_with = "de_opt_f64",
        serialize_with = "ser_opt_f64",
        skip_serializing_if = "Option::is_none"
    )]
    pub nominal: Option<f64>,
    #[serde(
        rename = "@unbounded",
        default,
        deserialize_with = "de_opt_bool",
        skip_serializing_if = "Option::is_none"
    )]
    pub unbounded: Option<bool>,
}

fn de_opt_bool<'de, D: Deserializer<'de>>(d: D) -> Result<Option<bool>, D::Error> {
    de_bool(d).map(Some)
}

fn de_opt_i32<'de, D: Deserializer<'de>>(d: D) -> Result<Option<i32>, D::Error> {
    de_i32(d).map(Some)
}

/// The attributes of an Integer `SimpleType`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct IntegerType {
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    #[serde(
        rename = "@min",
        default,
        deserialize_with = "de_opt_i32",
        skip_serializing_if = "Option::is_none"
    )]
    pub min: Option<i32>,
    #[serde(
        rename = "@max",
        default,
        deserialize_with = "de_opt_i32",
        skip_serializing_if = "Option::is_none"
    )]
    pub max: Option<i32>,
}

/// An Enumeration `SimpleType` with its items.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EnumerationType {
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    #[serde(rename = "Item", default)]
    pub items: Vec<Item>,
}

/// One `Item` of an Enumeration type.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Item {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@value", deserialize_with = "de_i32")]
    pub value: i32,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
}

/// `Category` in `LogCategories`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Category {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
}

/// `DefaultExperiment`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DefaultExperiment {
    #[serde(
        rename = "@startTime",
        default,
        deserialize_with = "de_opt_f64",
        serialize_with = "ser_opt_f64",
        skip_serializing_if = "Option::is_none"
    )]
    pub start_time: Option<f64>,
    #[serde(
        rename = "@stopTime",
        default,
        deserialize_with = "de_opt_f64",
        serialize_with = "ser_opt_f64",
        skip_serializing_if = "Option::is_none"
    )]
    pub stop_time: Option<f64>,
    #[serde(
        rename = "@tolerance",
        default,
        deserialize_with = "de_opt_f64",
        serialize_with = "ser_opt_f64",
        skip_serializing_if = "Option::is_none"
    )]
    pub tolerance: Option<f64>,
    #[serde(
        rename = "@stepSize",
        default,
        deserialize_with = "de_opt_f64",
        serialize_with = "ser_opt_f64",
        skip_serializing_if = "Option::is_none"
    )]
    pub step_size: Option<f64>,
}

/// `ModelStructure`. An empty list is left out when written: the schema forbids an empty
/// `<Outputs/>`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ModelStructure {
    #[serde(
        rename = "Outputs",
        default,
        with = "unknown_list",
        skip_serializing_if = "Vec::is_empty"
    )]
    pub outputs: Vec<Unknown>,
    #[serde(
        rename = "Derivatives",
        default,
        with = "unknown_list",
        skip_serializing_if = "Vec::is_empty"
    )]
    pub derivatives: Vec<Unknown>,
    #[serde(
        rename = "InitialUnknowns",
        default,
        with = "unknown_list",
        skip_serializing_if = "Vec::is_empty"
    )]
    pub initial_unknowns: Vec<Unknown>,
}

/// `Unknown`: a variable (by 1-based position in ModelVariables, not by value reference) and
/// the knowns it depends on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Unknown {
    #[serde(rename = "@index", deserialize_with = "de_u32")]
    pub index: u32,
    /// 1-based indices. `None` (attribute absent): depends on all knowns. `Some(vec![])`
    /// (`dependencies=""`): depends on none.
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
        deserialize_with = "de_opt_kinds",
        serialize_with = "ser_opt_kinds",
        skip_serializing_if = "Option::is_none"
    )]
    pub dependencies_kind: Option<Vec<DependencyKind>>,
}

impl Unknown {
    /// An unknown that depends on all knowns (no `dependencies` attribute).
    pub fn new(index: u32) -> Self {
        Unknown {
            index,
            dependencies: None,
            dependencies_kind: None,
        }
    }
}
