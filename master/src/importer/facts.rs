//! A model description's variables and interfaces in the words of its own FMI version, for
//! `cosim info`: the rest of the master reads every version through the FMI 2.0 view, which
//! would show a 3.0 `Int8` as `Integer` and a 1.0 `internal` variable as `local`.

use model_description::fmi1::ModelDescription1;
use model_description::fmi3::{Dimension, ModelDescription3};
use model_description::{ModelDescription, ScalarType, SimpleTypeKind};

/// One variable as its version declares it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct VariableFacts {
    pub name: String,
    /// `None` only for an FMI 3.0 variable whose file leaves it out (a broken description).
    pub value_reference: Option<u32>,
    /// The version's type name: `Real`, `Integer`, ... for FMI 1.0 and 2.0, the element
    /// name (`Float64`, `Int8`, `Binary`, `Clock`, ...) for FMI 3.0.
    pub type_name: &'static str,
    pub declared_type: Option<String>,
    /// The effective causality in the version's words (`internal` in FMI 1.0,
    /// `structuralParameter` in FMI 3.0, ...).
    pub causality: String,
    /// The effective variability in the version's words.
    pub variability: String,
    /// The effective `initial` (FMI 2.0 and 3.0), `None` where the variable has none.
    pub initial: Option<String>,
    /// The variable's unit, else its declared type's.
    pub unit: Option<String>,
    /// The start value as the master reads it (FMI 3.0: the list as written, space-separated).
    pub start: Option<String>,
    /// FMI 3.0 arrays: one entry per `<Dimension>`; empty for a scalar.
    pub dimensions: Vec<DimensionFacts>,
    pub description: Option<String>,
    /// FMI 3.0: the names of its `<Alias>` elements, other names of the same variable.
    pub aliases: Vec<String>,
}

/// One dimension of an FMI 3.0 array: a fixed size, or the structural parameter that holds
/// it (by value reference, and by name where it names one).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum DimensionFacts {
    Fixed(u64),
    Parameter {
        value_reference: u32,
        name: Option<String>,
    },
    /// A `<Dimension>` with neither `start` nor `valueReference`.
    Unspecified,
}

impl DimensionFacts {
    /// `3`, or the structural parameter's name (its value reference where it names none).
    pub fn text(&self) -> String {
        match self {
            DimensionFacts::Fixed(n) => n.to_string(),
            DimensionFacts::Parameter {
                name: Some(name), ..
            } => name.clone(),
            DimensionFacts::Parameter {
                value_reference,
                name: None,
            } => format!("vr {value_reference}"),
            DimensionFacts::Unspecified => "?".to_owned(),
        }
    }
}

impl VariableFacts {
    /// The type with its dimensions, as `info` shows it: `Float64`, `Float64[3]`,
    /// `Float64[n,m]`.
    pub fn type_text(&self) -> String {
        if self.dimensions.is_empty() {
            return self.type_name.to_owned();
        }
        let dims: Vec<String> = self.dimensions.iter().map(DimensionFacts::text).collect();
        format!("{}[{}]", self.type_name, dims.join(","))
    }
}

/// An FMI 2.0 description's variables.
pub fn fmi2_variables(md: &ModelDescription) -> Vec<VariableFacts> {
    md.model_variables
        .iter()
        .map(|v| {
            let (type_name, start) = match &v.scalar_type {
                ScalarType::Real(a) => ("Real", a.start.map(|x| format!("{x:?}"))),
                ScalarType::Integer(a) => ("Integer", a.start.map(|x| x.to_string())),
                ScalarType::Boolean(a) => ("Boolean", a.start.map(|x| x.to_string())),
                ScalarType::String(a) => ("String", a.start.clone()),
                ScalarType::Enumeration(a) => ("Enumeration", a.start.map(|x| x.to_string())),
                ScalarType::Integer64(a) => (a.kind.as_str(), a.start.map(|x| x.to_string())),
            };
            let declared = v.scalar_type.declared_type();
            let type_unit = declared.and_then(|declared| {
                md.type_definitions
                    .iter()
                    .find(|t| t.name == declared)
                    .and_then(|t| match &t.kind {
                        SimpleTypeKind::Real(r) => r.unit.clone(),
                        _ => None,
                    })
            });
            VariableFacts {
                name: v.name.clone(),
                value_reference: Some(v.value_reference),
                type_name,
                declared_type: declared.map(str::to_owned),
                causality: v.causality().as_str().to_owned(),
                variability: v.variability().as_str().to_owned(),
                initial: v.initial().map(|i| i.as_str().to_owned()),
                unit: v.unit().map(str::to_owned).or(type_unit),
                start,
                dimensions: Vec::new(),
                description: v.description.clone(),
                aliases: Vec::new(),
            }
        })
        .collect()
}

/// An FMI 1.0 description's variables: those of its FMI 2.0 view (negated aliases left
/// out, as a run leaves them out) with FMI 1.0's causality and variability, and no
/// `initial`, which FMI 1.0 does not have.
pub fn fmi1_variables(md: &ModelDescription1) -> Vec<VariableFacts> {
    let mut facts = fmi2_variables(&md.view);
    for f in &mut facts {
        if let Some(v) = md.variables.iter().find(|v| v.name == f.name) {
            f.causality = v.causality.as_str().to_owned();
            f.variability = v.variability.as_str().to_owned();
        }
        f.initial = None;
    }
    facts
}

use model_description::problems::{fmi3_default_variability, fmi3_initial};

/// An FMI 3.0 description's variables, one per variable element (an array is one).
pub fn fmi3_variables(md: &ModelDescription3) -> Vec<VariableFacts> {
    md.model_variables
        .iter()
        .map(|v| {
            let a = v.attributes();
            let type_unit = a.declared_type.as_deref().and_then(|declared| {
                md.type_definitions
                    .iter()
                    .find(|t| t.attributes().name == declared)
                    .and_then(|t| t.attributes().unit.clone())
            });
            let starts = v.start_values();
            let start = match (&a.start, starts.is_empty()) {
                (Some(text), _) => Some(text.split_whitespace().collect::<Vec<_>>().join(" ")),
                (None, false) => Some(starts.join(" ")),
                (None, true) => None,
            };
            VariableFacts {
                name: a.name.clone(),
                value_reference: a.value_reference,
                type_name: v.type_name(),
                declared_type: a.declared_type.clone(),
                causality: v.causality().to_owned(),
                variability: a
                    .variability
                    .clone()
                    .unwrap_or_else(|| fmi3_default_variability(v).to_owned()),
                initial: fmi3_initial(v),
                unit: a.unit.clone().or(type_unit),
                start,
                dimensions: a.dimensions.iter().map(|d| dimension(md, d)).collect(),
                description: a.description.clone(),
                aliases: a.aliases.iter().map(|alias| alias.name.clone()).collect(),
            }
        })
        .collect()
}

fn dimension(md: &ModelDescription3, d: &Dimension) -> DimensionFacts {
    match (d.start, d.value_reference) {
        (Some(n), _) => DimensionFacts::Fixed(n),
        (None, Some(vr)) => DimensionFacts::Parameter {
            value_reference: vr,
            name: md.variable(vr).map(|v| v.name().to_owned()),
        },
        (None, None) => DimensionFacts::Unspecified,
    }
}

/// An interface the description declares, by the element's name.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct InterfaceFacts {
    /// `CoSimulation`, `ModelExchange` or (FMI 3.0) `ScheduledExecution`.
    pub kind: &'static str,
    pub model_identifier: String,
}

/// The interfaces of an FMI 2.0 description (or of the FMI 2.0 view of an FMI 1.0 one).
pub fn fmi2_interfaces(md: &ModelDescription) -> Vec<InterfaceFacts> {
    let mut out = Vec::new();
    if let Some(cs) = md.co_simulation() {
        out.push(InterfaceFacts {
            kind: "CoSimulation",
            model_identifier: cs.model_identifier.clone(),
        });
    }
    if let Some(me) = md.model_exchange() {
        out.push(InterfaceFacts {
            kind: "ModelExchange",
            model_identifier: me.model_identifier.clone(),
        });
    }
    out
}

/// The interfaces of an FMI 3.0 description.
pub fn fmi3_interfaces(md: &ModelDescription3) -> Vec<InterfaceFacts> {
    let mut out = Vec::new();
    if let Some(cs) = &md.co_simulation {
        out.push(InterfaceFacts {
            kind: "CoSimulation",
            model_identifier: cs.model_identifier.clone(),
        });
    }
    if let Some(me) = &md.model_exchange {
        out.push(InterfaceFacts {
            kind: "ModelExchange",
            model_identifier: me.model_identifier.clone(),
        });
    }
    if let Some(se) = &md.scheduled_execution {
        out.push(InterfaceFacts {
            kind: "ScheduledExecution",
            model_identifier: se.model_identifier.clone(),
        });
    }
    out
}
