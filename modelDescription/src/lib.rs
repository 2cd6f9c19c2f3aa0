//! FMI 2.0 `modelDescription.xml` as Rust types.
//!
//! One set of types serves both directions: [`ModelDescription::from_table`] generates our
//! FMUs' descriptions from their compile-time [`table::ModelTable`], and
//! [`ModelDescription::from_xml`] reads any FMU's description for the master, which then
//! checks what it relies on with [`ModelDescription::validate`].
//!
//! ```
//! use model_description::{table::*, ModelDescription};
//!
//! static VARIABLES: [VariableDef; 2] = [
//!     VariableDef {
//!         name: "u", value_reference: 0, description: "input",
//!         causality: Causality::Input, variability: Variability::Continuous, initial: None,
//!         variable_type: VariableType::Real { unit: None, start: Some(0.0), min: None, max: None },
//!         depends_on: &[],
//!     },
//!     VariableDef {
//!         name: "y", value_reference: 1, description: "output",
//!         causality: Causality::Output, variability: Variability::Continuous, initial: None,
//!         variable_type: VariableType::Real { unit: None, start: None, min: None, max: None },
//!         depends_on: &[0],
//!     },
//! ];
//! static TABLE: ModelTable = ModelTable {
//!     model_name: "Gain", model_identifier: "Gain", description: "y = k u", version: "1",
//!     variables: &VARIABLES, units: &[], log_categories: &[], default_experiment: None,
//!     capabilities: CoSimulationCapabilities {
//!         can_handle_variable_communication_step_size: true, can_get_and_set_fmu_state: false,
//!         can_serialize_fmu_state: false, can_interpolate_inputs: false,
//!         max_output_derivative_order: 0, provides_directional_derivative: false,
//!         model_exchange: None,
//!     },
//! };
//!
//! let xml = ModelDescription::from_table(&TABLE)?.to_xml()?;
//! let read = ModelDescription::from_xml(&xml)?;
//! read.validate()?;
//! // y (index 2) depends on u (index 1) only: a direct feedthrough.
//! assert_eq!(read.output_feedthrough(2), Some(vec![1]));
//! # Ok::<(), model_description::DescriptionError>(())
//! ```

mod enums;
mod error;
pub mod fmi1;
pub mod fmi3;
mod generate;
pub mod problems;
mod query;
mod schema;
pub mod table;
mod variable;
pub mod vocabulary;
mod xsd;

use std::path::Path;

pub use enums::{
    default_initial, is_allowed_initial, is_legal_combination, BaseType, DependencyKind,
    VariableNamingConvention,
};
pub use error::DescriptionError;
pub use generate::GENERATION_TOOL;
pub use schema::{
    BaseUnit, Category, CoSimulation, DefaultExperiment, DisplayUnit, EnumerationType, IntegerType,
    Item, ModelDescription, ModelExchange, ModelStructure, RealType, SimpleType, SimpleTypeKind,
    Unit, Unknown,
};
pub use table::{Causality, Initial, Variability};
pub use variable::{
    BooleanAttributes, EnumerationAttributes, Integer64Attributes, IntegerAttributes,
    RealAttributes, ScalarType, ScalarVariable, StringAttributes, WideInteger,
};
pub use xsd::{format_f64, parse_bool, parse_f64};

const XML_DECLARATION: &str = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";

impl ModelDescription {
    /// The description as a UTF-8 XML document, indented by two spaces. Deterministic: the
    /// same description always gives the same bytes.
    pub fn to_xml(&self) -> Result<String, DescriptionError> {
        let mut body = String::new();
        let mut serializer =
            quick_xml::se::Serializer::with_root(&mut body, Some("fmiModelDescription"))
                .map_err(|e| DescriptionError::Write(e.to_string()))?;
        serializer.indent(' ', 2);
        // Full escaping also covers quotes inside attribute values (descriptions may quote).
        serializer.set_quote_level(quick_xml::se::QuoteLevel::Full);
        self.serialize(serializer)
            .map_err(|e| DescriptionError::Write(e.to_string()))?;
        let mut xml = String::with_capacity(XML_DECLARATION.len() + body.len() + 1);
        xml.push_str(XML_DECLARATION);
        xml.push_str(&body);
        xml.push('\n');
        Ok(xml)
    }

    /// Reads a description. Lenient with what a master does not use (unknown elements and
    /// attributes are skipped), strict with what it does (a malformed number or a variable
    /// without a type element is an error naming the variable).
    pub fn from_xml(xml: &str) -> Result<ModelDescription, DescriptionError> {
        let xml = xml.strip_prefix('\u{feff}').unwrap_or(xml);
        // FMI 1.0 and 3.0 descriptions share the root element but not the content: say which
        // version it is instead of failing on the first element that differs.
        if let Ok(probe) = quick_xml::de::from_str::<VersionProbe>(xml) {
            if !probe.fmi_version.trim().starts_with("2.") {
                return Err(DescriptionError::UnsupportedFmiVersion {
                    version: probe.fmi_version,
                });
            }
        }
        quick_xml::de::from_str(xml).map_err(|e| error::read_error(e, xml))
    }

    /// Reads `modelDescription.xml` (or any file holding one) from disk.
    pub fn from_path(path: &Path) -> Result<ModelDescription, DescriptionError> {
        let bytes = std::fs::read(path).map_err(|source| DescriptionError::Io {
            path: path.to_owned(),
            source,
        })?;
        let text = String::from_utf8(bytes).map_err(|_| DescriptionError::NotUtf8 {
            path: path.to_owned(),
        })?;
        Self::from_xml(&text)
    }
}

use serde::Serialize as _;

#[derive(serde::Deserialize)]
struct VersionProbe {
    #[serde(rename = "@fmiVersion")]
    fmi_version: String,
}
