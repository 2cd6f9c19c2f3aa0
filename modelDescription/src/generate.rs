//! Generating a description from a [`ModelTable`], checking the table on the way: whatever
//! is wrong in a table would otherwise surface much later as a host rejecting the FMU.

use std::collections::{HashMap, HashSet};

use crate::enums::{default_initial, is_allowed_initial, is_legal_combination, BaseType};
use crate::error::DescriptionError;
use crate::schema::{
    BaseUnit, Category, CoSimulation, DefaultExperiment, ModelDescription, ModelExchange,
    ModelStructure, Unit, Unknown,
};
use crate::table::{
    Causality, DefaultExperimentDef, Initial, ModelExchangeDef, ModelTable, UnitDef, Variability,
    VariableDef, VariableType,
};
use crate::variable::{
    BooleanAttributes, IntegerAttributes, RealAttributes, ScalarType, ScalarVariable,
};
use crate::VariableNamingConvention;

/// `generationTool` of every generated description. No date is written, so two builds of the
/// same table give byte-identical XML.
pub const GENERATION_TOOL: &str = concat!(
    "two-link-arm FMUs in Rust (",
    env!("CARGO_PKG_NAME"),
    " ",
    env!("CARGO_PKG_VERSION"),
    ")"
);

impl ModelDescription {
    /// The complete description of the FMU a table defines, after checking the table.
    pub fn from_table(table: &ModelTable) -> Result<ModelDescription, DescriptionError> {
        check_identifier(table.model_identifier)?;
        if table.variables.is_empty() {
            return Err(DescriptionError::NoVariables {
                model: table.model_name.to_owned(),
            });
        }
        let units = check_units(table.units)?;
        check_log_categories(table)?;
        let default_experiment = table
            .default_experiment
            .map(default_experiment)
            .transpose()?;
        check_unique_names(table.variables)?;
        check_unique_value_references(table.variables)?;
        if let Some(me) = table.model_exchange() {
            check_model_exchange(table, me)?;
        }
        let model_variables = table
            .variables
            .iter()
            .map(|v| {
                check_variable(v, &units)?;
                let mut scalar = scalar_variable(v);
                if let (ScalarType::Real(real), Some(state)) = (
                    &mut scalar.scalar_type,
                    table
                        .model_exchange()
                        .and_then(|me| me.state_of(v.value_reference)),
                ) {
                    real.derivative = position_of(table.variables, state).map(index_of);
                }
                Ok(scalar)
            })
            .collect::<Result<Vec<_>, DescriptionError>>()?;
        let model_structure = model_structure(table)?;

        let caps = &table.capabilities;
        Ok(ModelDescription {
            fmi_version: "2.0".to_owned(),
            model_name: table.model_name.to_owned(),
            guid: table.guid(),
            description: non_empty(table.description),
            author: None,
            version: non_empty(table.version),
            copyright: None,
            license: None,
            generation_tool: Some(GENERATION_TOOL.to_owned()),
            generation_date_and_time: None,
            variable_naming_convention: Some(VariableNamingConvention::Flat),
            number_of_event_indicators: Some(0),
            model_exchange: table.model_exchange().map(|_| ModelExchange {
                model_identifier: table.model_identifier.to_owned(),
                needs_execution_tool: false,
                // The arm has no step events: the export layer's fmi2CompletedIntegratorStep
                // does nothing a host must wait for.
                completed_integrator_step_not_needed: true,
                can_be_instantiated_only_once_per_process: false,
                can_not_use_memory_management_functions: true,
                can_get_and_set_fmu_state: caps.can_get_and_set_fmu_state,
                can_serialize_fmu_state: caps.can_serialize_fmu_state,
                provides_directional_derivative: false,
            }),
            co_simulation: Some(CoSimulation {
                model_identifier: table.model_identifier.to_owned(),
                needs_execution_tool: false,
                can_handle_variable_communication_step_size: caps
                    .can_handle_variable_communication_step_size,
                can_interpolate_inputs: caps.can_interpolate_inputs,
                max_output_derivative_order: caps.max_output_derivative_order,
                can_run_asynchronuously: false,
                can_be_instantiated_only_once_per_process: false,
                // Our export layer allocates with Rust's allocator, never the host's callbacks.
                can_not_use_memory_management_functions: true,
                can_get_and_set_fmu_state: caps.can_get_and_set_fmu_state,
                can_serialize_fmu_state: caps.can_serialize_fmu_state,
                provides_directional_derivative: caps.provides_directional_derivative,
            }),
            unit_definitions: table.units.iter().map(unit).collect(),
            type_definitions: Vec::new(),
            log_categories: table
                .log_categories
                .iter()
                .map(|c| Category {
                    name: c.name.to_owned(),
                    description: non_empty(c.description),
                })
                .collect(),
            default_experiment,
            model_variables,
            model_structure,
        })
    }
}

fn non_empty(text: &str) -> Option<String> {
    (!text.is_empty()).then(|| text.to_owned())
}

/// The modelIdentifier names the shared library and prefixes its C symbols.
fn check_identifier(identifier: &str) -> Result<(), DescriptionError> {
    let mut chars = identifier.chars();
    let valid = chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_');
    if valid {
        Ok(())
    } else {
        Err(DescriptionError::BadModelIdentifier {
            identifier: identifier.to_owned(),
        })
    }
}

/// A flat variable name or unit name must be a non-empty `xs:normalizedString`.
fn is_normalized_name(name: &str) -> bool {
    !name.is_empty() && !name.contains(['\t', '\n', '\r'])
}

fn check_units(units: &[UnitDef]) -> Result<HashSet<&'static str>, DescriptionError> {
    let mut names = HashSet::new();
    for u in units {
        if !is_normalized_name(u.name) || u.name.trim() != u.name {
            return Err(DescriptionError::BadUnitName {
                unit: u.name.to_owned(),
            });
        }
        if !names.insert(u.name) {
            return Err(DescriptionError::DuplicateUnit {
                unit: u.name.to_owned(),
            });
        }
    }
    Ok(names)
}

fn unit(u: &UnitDef) -> Unit {
    Unit {
        name: u.name.to_owned(),
        base_unit: Some(BaseUnit {
            kg: u.kg,
            m: u.m,
            s: u.s,
            rad: u.rad,
            ..BaseUnit::default()
        }),
        display_units: Vec::new(),
    }
}

fn check_log_categories(table: &ModelTable) -> Result<(), DescriptionError> {
    let mut names = HashSet::new();
    for c in table.log_categories {
        if !is_normalized_name(c.name) || !names.insert(c.name) {
            return Err(DescriptionError::BadLogCategory {
                name: c.name.to_owned(),
            });
        }
    }
    Ok(())
}

fn default_experiment(d: DefaultExperimentDef) -> Result<DefaultExperiment, DescriptionError> {
    let bad = |reason: String| Err(DescriptionError::BadDefaultExperiment { reason });
    if !d.start_time.is_finite() || !d.stop_time.is_finite() || d.stop_time <= d.start_time {
        return bad(format!(
            "startTime {} and stopTime {} must be finite with startTime < stopTime",
            d.start_time, d.stop_time
        ));
    }
    if !(d.step_size.is_finite() && d.step_size > 0.0) {
        return bad(format!(
            "stepSize {} must be positive and finite",
            d.step_size
        ));
    }
    if let Some(tol) = d.tolerance.filter(|t| !(t.is_finite() && *t > 0.0)) {
        return bad(format!("tolerance {tol} must be positive and finite"));
    }
    Ok(DefaultExperiment {
        start_time: Some(d.start_time),
        stop_time: Some(d.stop_time),
        tolerance: d.tolerance,
        step_size: Some(d.step_size),
    })
}

fn check_unique_names(variables: &[VariableDef]) -> Result<(), DescriptionError> {
    let mut names = HashSet::new();
    for v in variables {
        if !is_normalized_name(v.name) {
            return Err(DescriptionError::BadVariableName {
                name: v.name.to_owned(),
            });
        }
        if !names.insert(v.name) {
            return Err(DescriptionError::DuplicateName {
                name: v.name.to_owned(),
            });
        }
    }
    Ok(())
}

fn base_type(t: &VariableType) -> BaseType {
    match t {
        VariableType::Real { .. } => BaseType::Real,
        VariableType::Integer { .. } => BaseType::Integer,
        VariableType::Boolean { .. } => BaseType::Boolean,
    }
}

/// The standard allows two variables to share a value reference only as aliases (the same
/// value under two names); our tables have no aliases, so a shared reference within one
/// fmi2Get/Set family is a typo that would make two variables read each other's value.
/// fmpy's validator does not catch this for FMI 2.0.
fn check_unique_value_references(variables: &[VariableDef]) -> Result<(), DescriptionError> {
    let mut seen: HashMap<(BaseType, u32), &str> = HashMap::new();
    for v in variables {
        let space = base_type(&v.variable_type).accessor();
        if let Some(first) = seen.insert((space, v.value_reference), v.name) {
            return Err(DescriptionError::DuplicateValueReference {
                value_reference: v.value_reference,
                base_type: space.as_str(),
                first: first.to_owned(),
                second: v.name.to_owned(),
            });
        }
    }
    Ok(())
}

fn check_variable(v: &VariableDef, units: &HashSet<&str>) -> Result<(), DescriptionError> {
    let variable = || v.name.to_owned();
    let base = base_type(&v.variable_type);
    if !is_legal_combination(v.causality, v.variability) {
        return Err(DescriptionError::IllegalCombination {
            variable: variable(),
            causality: v.causality.as_str(),
            variability: v.variability.as_str(),
        });
    }
    if base != BaseType::Real && v.variability == crate::Variability::Continuous {
        return Err(DescriptionError::ContinuousNonReal {
            variable: variable(),
            base_type: base.as_str(),
        });
    }
    if let Some(initial) = v.initial {
        if !is_allowed_initial(v.causality, v.variability, initial) {
            return Err(DescriptionError::IllegalInitial {
                variable: variable(),
                causality: v.causality.as_str(),
                variability: v.variability.as_str(),
                initial: initial.as_str(),
            });
        }
    }
    check_start(v)?;
    check_ranges(v)?;
    if let VariableType::Real {
        unit: Some(unit), ..
    } = v.variable_type
    {
        if !units.contains(unit) {
            return Err(DescriptionError::UndeclaredUnit {
                variable: variable(),
                unit: unit.to_owned(),
            });
        }
    }
    if v.causality != Causality::Output && !v.depends_on.is_empty() {
        return Err(DescriptionError::DependsOnForNonOutput {
            variable: variable(),
            depends_on: v.depends_on.to_vec(),
        });
    }
    Ok(())
}

/// FMI 2.0 section 2.2.7: a start value is required exactly when the value is known before
/// initialization (initial exact or approx, and every input), and forbidden when the FMU
/// computes it (initial calculated) or it is the independent variable.
fn check_start(v: &VariableDef) -> Result<(), DescriptionError> {
    let has_start = match v.variable_type {
        VariableType::Real { start, .. } => start.is_some(),
        VariableType::Integer { start, .. } => start.is_some(),
        VariableType::Boolean { start } => start.is_some(),
    };
    let initial = v
        .initial
        .or_else(|| default_initial(v.causality, v.variability));
    let required = match (v.causality, initial) {
        (Causality::Input, _) => Some("an input"),
        (Causality::Parameter, _) => Some("a parameter"),
        (_, Some(Initial::Exact)) => Some("initial=exact"),
        (_, Some(Initial::Approx)) => Some("initial=approx"),
        _ => None,
    };
    let forbidden = match (v.causality, initial) {
        (Causality::Independent, _) => Some("the independent variable"),
        (_, Some(Initial::Calculated)) => Some("initial=calculated"),
        _ => None,
    };
    match (required, forbidden, has_start) {
        (Some(reason), _, false) => Err(DescriptionError::MissingStart {
            variable: v.name.to_owned(),
            reason,
        }),
        (_, Some(reason), true) => Err(DescriptionError::StartNotAllowed {
            variable: v.name.to_owned(),
            reason,
        }),
        _ => Ok(()),
    }
}

fn check_ranges(v: &VariableDef) -> Result<(), DescriptionError> {
    match v.variable_type {
        VariableType::Real {
            start, min, max, ..
        } => {
            for (attribute, value) in [("start", start), ("min", min), ("max", max)] {
                if value.is_some_and(f64::is_nan) {
                    return Err(DescriptionError::NotANumber {
                        variable: v.name.to_owned(),
                        attribute,
                    });
                }
            }
            check_order(v.name, start, min, max)
        }
        VariableType::Integer { start, min, max } => check_order(v.name, start, min, max),
        VariableType::Boolean { .. } => Ok(()),
    }
}

fn check_order<T: PartialOrd + std::fmt::Display + Copy>(
    name: &str,
    start: Option<T>,
    min: Option<T>,
    max: Option<T>,
) -> Result<(), DescriptionError> {
    let show = |x: Option<T>, unbounded: &str| x.map_or(unbounded.to_owned(), |x| x.to_string());
    if let (Some(lo), Some(hi)) = (min, max) {
        if lo > hi {
            return Err(DescriptionError::MinAboveMax {
                variable: name.to_owned(),
                min: lo.to_string(),
                max: hi.to_string(),
            });
        }
    }
    if let Some(s) = start {
        if min.is_some_and(|lo| s < lo) || max.is_some_and(|hi| s > hi) {
            return Err(DescriptionError::StartOutOfRange {
                variable: name.to_owned(),
                start: s.to_string(),
                min: show(min, "-inf"),
                max: show(max, "inf"),
            });
        }
    }
    Ok(())
}

fn scalar_variable(v: &VariableDef) -> ScalarVariable {
    let scalar_type = match v.variable_type {
        VariableType::Real {
            unit,
            start,
            min,
            max,
        } => ScalarType::Real(RealAttributes {
            unit: unit.map(str::to_owned),
            min,
            max,
            start,
            ..RealAttributes::default()
        }),
        VariableType::Integer { start, min, max } => ScalarType::Integer(IntegerAttributes {
            min,
            max,
            start,
            ..IntegerAttributes::default()
        }),
        VariableType::Boolean { start } => ScalarType::Boolean(BooleanAttributes {
            declared_type: None,
            start,
        }),
    };
    ScalarVariable {
        name: v.name.to_owned(),
        value_reference: v.value_reference,
        description: non_empty(v.description),
        causality: Some(v.causality),
        variability: Some(v.variability),
        initial: v.initial,
        can_handle_multiple_set_per_time_instant: None,
        scalar_type,
    }
}

/// 1-based position of each variable, as ModelStructure addresses them.
fn index_of(position: usize) -> u32 {
    // A table is a static array far below u32::MAX entries; saturate rather than wrap.
    u32::try_from(position + 1).unwrap_or(u32::MAX)
}

/// The position in the table of the variable with value reference `vr` (of any type).
fn position_of(variables: &[VariableDef], vr: u32) -> Option<usize> {
    variables.iter().position(|v| v.value_reference == vr)
}

/// Every state and derivative a Real, continuous variable of the table, none named twice,
/// and no derivative a state or an input: what the `derivative` attributes and
/// ModelStructure/Derivatives are written from.
pub(crate) fn check_model_exchange(
    table: &ModelTable,
    me: &ModelExchangeDef,
) -> Result<(), DescriptionError> {
    let bad = |value_reference: u32, reason: String| DescriptionError::BadContinuousState {
        value_reference,
        reason,
    };
    let mut seen = HashSet::new();
    for s in me.states {
        for (role, vr) in [("state", s.state), ("derivative", s.derivative)] {
            let v = table
                .variable(vr)
                .filter(|v| matches!(v.variable_type, VariableType::Real { .. }))
                .ok_or_else(|| bad(s.state, format!("its {role} ({vr}) is no Real variable")))?;
            if v.variability != Variability::Continuous {
                return Err(bad(
                    s.state,
                    format!("its {role} \"{}\" is not continuous", v.name),
                ));
            }
            if !seen.insert(vr) {
                return Err(bad(s.state, format!("\"{}\" is named twice", v.name)));
            }
        }
        let d = table.variable(s.derivative);
        if d.is_some_and(|d| matches!(d.causality, Causality::Input | Causality::Parameter)) {
            return Err(bad(
                s.state,
                "its derivative must be calculated by the model, not an input or parameter".into(),
            ));
        }
    }
    Ok(())
}

/// Whether a variable is a continuous state or a state derivative of Model Exchange.
fn is_state_or_derivative(table: &ModelTable, vr: u32) -> bool {
    table
        .model_exchange()
        .is_some_and(|me| me.is_state(vr) || me.state_of(vr).is_some())
}

fn model_structure(table: &ModelTable) -> Result<ModelStructure, DescriptionError> {
    let variables = table.variables;
    let mut outputs = Vec::new();
    let mut initial_unknowns = Vec::new();
    // In the order of the state vector: FMI 2.0 orders the states by this list.
    let mut derivatives = Vec::new();
    for s in table.model_exchange().map_or(&[][..], |me| me.states) {
        if let Some(position) = position_of(variables, s.derivative) {
            // Dependencies left out ("depends on all knowns"): the accelerations depend on
            // every state, every input and, through the built-in disturbance, on time.
            derivatives.push(Unknown::new(index_of(position)));
        }
    }
    for (position, v) in variables.iter().enumerate() {
        let index = index_of(position);
        if v.causality == Causality::Output {
            outputs.push(Unknown {
                index,
                dependencies: Some(input_indices(v, variables)?),
                dependencies_kind: None,
            });
        }
        let initial = v
            .initial
            .or_else(|| default_initial(v.causality, v.variability));
        let calculated = matches!(initial, Some(Initial::Calculated | Initial::Approx));
        let exposed_at_init = match v.causality {
            Causality::Output => calculated,
            Causality::CalculatedParameter => true,
            // The standard's third kind of initial unknown: states and state derivatives
            // with initial approx or calculated.
            _ => calculated && is_state_or_derivative(table, v.value_reference),
        };
        if exposed_at_init {
            // Dependencies left out: "depends on all knowns", always true and always valid.
            initial_unknowns.push(Unknown::new(index));
        }
    }
    Ok(ModelStructure {
        outputs,
        derivatives,
        initial_unknowns,
    })
}

/// The sorted 1-based indices of the inputs an output lists in `depends_on`.
fn input_indices(
    output: &VariableDef,
    variables: &[VariableDef],
) -> Result<Vec<u32>, DescriptionError> {
    let mut indices = Vec::with_capacity(output.depends_on.len());
    for &vr in output.depends_on {
        let inputs: Vec<(usize, &VariableDef)> = variables
            .iter()
            .enumerate()
            .filter(|(_, v)| v.causality == Causality::Input && v.value_reference == vr)
            .collect();
        let index = match inputs.as_slice() {
            [(position, _)] => index_of(*position),
            [] => {
                return Err(DescriptionError::DependencyNotAnInput {
                    output: output.name.to_owned(),
                    value_reference: vr,
                })
            }
            several => {
                return Err(DescriptionError::AmbiguousDependency {
                    output: output.name.to_owned(),
                    value_reference: vr,
                    inputs: several.iter().map(|(_, v)| v.name.to_owned()).collect(),
                })
            }
        };
        if indices.contains(&index) {
            return Err(DescriptionError::DuplicateDependency {
                output: output.name.to_owned(),
                value_reference: vr,
            });
        }
        indices.push(index);
    }
    // The standard lists dependencies in increasing index order.
    indices.sort_unstable();
    Ok(indices)
}
