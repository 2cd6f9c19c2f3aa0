//! `ScalarVariable`: written with serde directly, read through a string-only mirror so that a
//! bad value is reported with the variable's name (serde alone would only say "invalid digit").

use serde::{Deserialize, Serialize};

use crate::enums::{default_initial, BaseType};
use crate::error::DescriptionError;
use crate::table::{Causality, Initial, Variability};
use crate::xsd::{parse_bool, parse_f64, parse_i32, parse_u32, ser_opt_f64};

/// `ScalarVariable` in `ModelVariables`.
///
/// `causality`, `variability` and `initial` are kept as written (`None` = attribute absent);
/// [`ScalarVariable::causality`] and friends give the effective values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawScalarVariable")]
pub struct ScalarVariable {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@valueReference")]
    pub value_reference: u32,
    #[serde(rename = "@description", skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    #[serde(rename = "@causality", skip_serializing_if = "Option::is_none")]
    pub causality: Option<Causality>,
    #[serde(rename = "@variability", skip_serializing_if = "Option::is_none")]
    pub variability: Option<Variability>,
    #[serde(rename = "@initial", skip_serializing_if = "Option::is_none")]
    pub initial: Option<Initial>,
    #[serde(
        rename = "@canHandleMultipleSetPerTimeInstant",
        skip_serializing_if = "Option::is_none"
    )]
    pub can_handle_multiple_set_per_time_instant: Option<bool>,
    #[serde(rename = "$value")]
    pub scalar_type: ScalarType,
}

/// The one type element of a variable, with its type-specific attributes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum ScalarType {
    Real(RealAttributes),
    Integer(IntegerAttributes),
    Boolean(BooleanAttributes),
    String(StringAttributes),
    Enumeration(EnumerationAttributes),
    /// An FMI 3.0 UInt32, Int64 or UInt64 variable: FMI 2.0 has no such type, so it is never
    /// written.
    #[serde(skip_serializing)]
    Integer64(Integer64Attributes),
}

/// An FMI 3.0 `<UInt32>`, `<Int64>` or `<UInt64>` variable, kept apart from `<Integer>`
/// because its values need more than a signed 32-bit integer.
#[derive(Clone, Debug, PartialEq)]
pub struct Integer64Attributes {
    pub declared_type: Option<String>,
    pub kind: WideInteger,
    /// Wide enough for every one of the three ranges.
    pub start: Option<i128>,
}

/// The FMI 3.0 integer types whose range a signed 32-bit integer does not hold.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WideInteger {
    UInt32,
    Int64,
    UInt64,
}

impl WideInteger {
    pub fn as_str(self) -> &'static str {
        match self {
            WideInteger::UInt32 => "UInt32",
            WideInteger::Int64 => "Int64",
            WideInteger::UInt64 => "UInt64",
        }
    }

    /// The least and greatest value of the type.
    pub fn range(self) -> (i128, i128) {
        match self {
            WideInteger::UInt32 => (0, i128::from(u32::MAX)),
            WideInteger::Int64 => (i128::from(i64::MIN), i128::from(i64::MAX)),
            WideInteger::UInt64 => (0, i128::from(u64::MAX)),
        }
    }

    /// `text` as a value of the type, if it is one.
    pub fn parse(self, text: &str) -> Option<i128> {
        let v = text.trim().parse::<i128>().ok()?;
        let (lo, hi) = self.range();
        (lo..=hi).contains(&v).then_some(v)
    }
}

/// `<Real>` of a variable.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct RealAttributes {
    #[serde(rename = "@declaredType", skip_serializing_if = "Option::is_none")]
    pub declared_type: Option<String>,
    #[serde(rename = "@quantity", skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    #[serde(rename = "@unit", skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    #[serde(rename = "@displayUnit", skip_serializing_if = "Option::is_none")]
    pub display_unit: Option<String>,
    #[serde(rename = "@relativeQuantity", skip_serializing_if = "Option::is_none")]
    pub relative_quantity: Option<bool>,
    #[serde(
        rename = "@min",
        serialize_with = "ser_opt_f64",
        skip_serializing_if = "Option::is_none"
    )]
    pub min: Option<f64>,
    #[serde(
        rename = "@max",
        serialize_with = "ser_opt_f64",
        skip_serializing_if = "Option::is_none"
    )]
    pub max: Option<f64>,
    #[serde(
        rename = "@nominal",
        serialize_with = "ser_opt_f64",
        skip_serializing_if = "Option::is_none"
    )]
    pub nominal: Option<f64>,
    #[serde(rename = "@unbounded", skip_serializing_if = "Option::is_none")]
    pub unbounded: Option<bool>,
    #[serde(
        rename = "@start",
        serialize_with = "ser_opt_f64",
        skip_serializing_if = "Option::is_none"
    )]
    pub start: Option<f64>,
    /// 1-based index of the state this variable is the derivative of (ModelExchange).
    #[serde(rename = "@derivative", skip_serializing_if = "Option::is_none")]
    pub derivative: Option<u32>,
    #[serde(rename = "@reinit", skip_serializing_if = "Option::is_none")]
    pub reinit: Option<bool>,
}

/// `<Integer>` of a variable.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct IntegerAttributes {
    #[serde(rename = "@declaredType", skip_serializing_if = "Option::is_none")]
    pub declared_type: Option<String>,
    #[serde(rename = "@quantity", skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
    pub min: Option<i32>,
    #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
    pub max: Option<i32>,
    #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
    pub start: Option<i32>,
}

/// `<Boolean>` of a variable.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct BooleanAttributes {
    #[serde(rename = "@declaredType", skip_serializing_if = "Option::is_none")]
    pub declared_type: Option<String>,
    #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
    pub start: Option<bool>,
}

/// `<String>` of a variable.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct StringAttributes {
    #[serde(rename = "@declaredType", skip_serializing_if = "Option::is_none")]
    pub declared_type: Option<String>,
    #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
    pub start: Option<String>,
}

/// `<Enumeration>` of a variable (`declaredType` is required by the schema).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct EnumerationAttributes {
    #[serde(rename = "@declaredType")]
    pub declared_type: String,
    #[serde(rename = "@quantity", skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
    pub min: Option<i32>,
    #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
    pub max: Option<i32>,
    #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
    pub start: Option<i32>,
}

impl ScalarType {
    pub fn base_type(&self) -> BaseType {
        match self {
            ScalarType::Real(_) => BaseType::Real,
            ScalarType::Integer(_) => BaseType::Integer,
            ScalarType::Boolean(_) => BaseType::Boolean,
            ScalarType::String(_) => BaseType::String,
            ScalarType::Enumeration(_) => BaseType::Enumeration,
            ScalarType::Integer64(_) => BaseType::Integer,
        }
    }

    pub fn declared_type(&self) -> Option<&str> {
        match self {
            ScalarType::Real(a) => a.declared_type.as_deref(),
            ScalarType::Integer(a) => a.declared_type.as_deref(),
            ScalarType::Boolean(a) => a.declared_type.as_deref(),
            ScalarType::String(a) => a.declared_type.as_deref(),
            ScalarType::Enumeration(a) => Some(&a.declared_type),
            ScalarType::Integer64(a) => a.declared_type.as_deref(),
        }
    }

    /// Whether a start value is given.
    pub fn has_start(&self) -> bool {
        match self {
            ScalarType::Real(a) => a.start.is_some(),
            ScalarType::Integer(a) => a.start.is_some(),
            ScalarType::Boolean(a) => a.start.is_some(),
            ScalarType::String(a) => a.start.is_some(),
            ScalarType::Enumeration(a) => a.start.is_some(),
            ScalarType::Integer64(a) => a.start.is_some(),
        }
    }
}

impl ScalarVariable {
    /// The effective causality (the standard's default is `local`).
    pub fn causality(&self) -> Causality {
        self.causality.unwrap_or(Causality::Local)
    }

    /// The effective variability (the standard's default is `continuous`).
    pub fn variability(&self) -> Variability {
        self.variability.unwrap_or(Variability::Continuous)
    }

    /// The effective `initial`: as written, else the standard's default for the causality and
    /// variability. `None` for inputs and the independent variable, which have none.
    pub fn initial(&self) -> Option<Initial> {
        self.initial
            .or_else(|| default_initial(self.causality(), self.variability()))
    }

    pub fn base_type(&self) -> BaseType {
        self.scalar_type.base_type()
    }

    /// The `unit` of a Real variable as written on the variable (not via its declaredType).
    pub fn unit(&self) -> Option<&str> {
        match &self.scalar_type {
            ScalarType::Real(a) => a.unit.as_deref(),
            _ => None,
        }
    }
}

/// Every attribute any type element can have, as text. Unknown attributes and child
/// elements (Annotations) are ignored by serde.
#[derive(Deserialize, Default)]
struct RawTypeElement {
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
    #[serde(rename = "@unbounded")]
    unbounded: Option<String>,
    #[serde(rename = "@start")]
    start: Option<String>,
    #[serde(rename = "@derivative")]
    derivative: Option<String>,
    #[serde(rename = "@reinit")]
    reinit: Option<String>,
}

#[derive(Deserialize)]
struct RawScalarVariable {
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
    #[serde(rename = "@initial")]
    initial: Option<String>,
    #[serde(rename = "@canHandleMultipleSetPerTimeInstant")]
    can_handle_multiple_set_per_time_instant: Option<String>,
    #[serde(rename = "Real")]
    real: Option<RawTypeElement>,
    #[serde(rename = "Integer")]
    integer: Option<RawTypeElement>,
    #[serde(rename = "Boolean")]
    boolean: Option<RawTypeElement>,
    #[serde(rename = "String")]
    string: Option<RawTypeElement>,
    #[serde(rename = "Enumeration")]
    enumeration: Option<RawTypeElement>,
}

/// Parses optional attribute text, naming the variable and attribute when it is malformed.
struct AttributeReader<'a> {
    variable: &'a str,
}

impl AttributeReader<'_> {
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
                parse(text).ok_or_else(|| DescriptionError::BadAttribute {
                    variable: self.variable.to_owned(),
                    attribute,
                    value: text.to_owned(),
                    expected,
                })
            })
            .transpose()
    }

    fn f64(
        &self,
        attribute: &'static str,
        value: &Option<String>,
    ) -> Result<Option<f64>, DescriptionError> {
        self.parse(attribute, value, parse_f64, "xs:double")
    }

    fn i32(
        &self,
        attribute: &'static str,
        value: &Option<String>,
    ) -> Result<Option<i32>, DescriptionError> {
        self.parse(attribute, value, parse_i32, "xs:int")
    }

    fn bool(
        &self,
        attribute: &'static str,
        value: &Option<String>,
    ) -> Result<Option<bool>, DescriptionError> {
        self.parse(attribute, value, parse_bool, "xs:boolean")
    }
}

impl TryFrom<RawScalarVariable> for ScalarVariable {
    type Error = DescriptionError;

    fn try_from(raw: RawScalarVariable) -> Result<Self, Self::Error> {
        let name = raw.name.ok_or_else(|| DescriptionError::MissingName {
            value_reference: raw.value_reference.clone(),
        })?;
        let r = AttributeReader { variable: &name };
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
        let causality = r.parse(
            "causality",
            &raw.causality,
            Causality::parse,
            "causality (parameter, calculatedParameter, input, output, local, independent)",
        )?;
        let variability = r.parse(
            "variability",
            &raw.variability,
            Variability::parse,
            "variability (constant, fixed, tunable, discrete, continuous)",
        )?;
        let initial = r.parse(
            "initial",
            &raw.initial,
            Initial::parse,
            "initial (exact, approx, calculated)",
        )?;
        let can_handle_multiple_set_per_time_instant = r.bool(
            "canHandleMultipleSetPerTimeInstant",
            &raw.can_handle_multiple_set_per_time_instant,
        )?;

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
                unbounded: r.bool("unbounded", &e.unbounded)?,
                start: r.f64("start", &e.start)?,
                derivative: r.parse("derivative", &e.derivative, parse_u32, "xs:unsignedInt")?,
                reinit: r.bool("reinit", &e.reinit)?,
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
                declared_type: e.declared_type.ok_or_else(|| {
                    DescriptionError::MissingAttribute {
                        variable: name.clone(),
                        attribute: "declaredType (required on Enumeration)",
                    }
                })?,
                quantity: e.quantity,
                min: r.i32("min", &e.min)?,
                max: r.i32("max", &e.max)?,
                start: r.i32("start", &e.start)?,
            }),
        };
        Ok(ScalarVariable {
            name,
            value_reference,
            description: raw.description,
            causality,
            variability,
            initial,
            can_handle_multiple_set_per_time_instant,
            scalar_type,
        })
    }
}
