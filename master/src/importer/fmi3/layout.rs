//! An FMI 3.0 description laid out as the scalar elements the master exchanges: every array
//! variable becomes one element per entry (`name[i]`, `name[i,j]`, 1-based, row-major, the
//! order FMI 3.0 serializes arrays in), each with a value reference of the master's own, its
//! position in the layout. The rest of the master sees these elements through the same
//! variable view as an FMI 2.0 FMU's scalar variables ([`Layout::view`]), so systems,
//! results and the coupling algorithms need not know the FMI version.

use std::collections::HashMap;

use model_description::fmi3::{ModelDescription3, TypeDefinition, Variable};
use model_description::{
    BooleanAttributes, Causality, CoSimulation, EnumerationAttributes, Initial,
    Integer64Attributes, IntegerAttributes, ModelDescription, ModelExchange, ModelStructure,
    RealAttributes, ScalarType, ScalarVariable, StringAttributes, Unknown, Variability,
    WideInteger,
};

/// The FMI 3.0 type of an element, which picks the `fmi3Get*`/`fmi3Set*` pair.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ElementType {
    Float32,
    Float64,
    Int8,
    UInt8,
    Int16,
    UInt16,
    Int32,
    UInt32,
    Int64,
    UInt64,
    Boolean,
    String,
    Binary,
    /// Read and written as Int64, as FMI 3.0 prescribes.
    Enumeration,
}

/// One scalar the master exchanges: entry `index` of the `count` values of the variable
/// with value reference `vr`.
#[derive(Clone, Debug, PartialEq)]
pub struct Element {
    pub vr: u32,
    pub ty: ElementType,
    pub index: usize,
    pub count: usize,
    /// `name` or `name[i,j]`.
    pub name: String,
}

#[derive(Clone, Debug)]
pub struct Layout {
    pub elements: Vec<Element>,
    /// The structural parameters given values of their own ([`Layout::with_structure`]):
    /// each instance sets them in Configuration Mode before anything else, so that its
    /// arrays have the sizes laid out here.
    pub structure: Vec<Structural>,
    /// The names of every structural parameter the description declares, so that a
    /// parameter assignment can be told apart without reading the description again.
    pub structural_parameters: Vec<String>,
    /// The elements as an FMI 2.0-shaped description (value reference = position in
    /// `elements`): what the master's version-neutral code reads.
    pub view: ModelDescription,
}

/// For each element of an array of `dims` (row-major), the position of the element with the
/// same indices in the array as declared (`declared`, a size unknown where `None`), or
/// `None` where the declared array has no such element.
fn resized_starts(dims: &[u64], declared: &[Option<u64>]) -> Vec<Option<usize>> {
    let count: u64 = dims.iter().product();
    (0..count)
        .map(|flat| {
            let mut rest = flat;
            let mut old = 0u64;
            let mut stride = 1u64;
            for (k, &d) in dims.iter().enumerate().rev() {
                let index = rest % d.max(1);
                rest /= d.max(1);
                let size = declared.get(k).copied().flatten()?;
                if index >= size {
                    return None;
                }
                old += index * stride;
                stride *= size;
            }
            usize::try_from(old).ok()
        })
        .collect()
}

/// A structural parameter's value, set right after instantiation.
#[derive(Clone, Debug, PartialEq)]
pub struct Structural {
    pub vr: u32,
    pub name: String,
    pub ty: ElementType,
    pub value: i128,
}

/// Arrays larger than this are refused: a description that declares a huge dimension must
/// not make the master allocate without bound.
const MAX_ELEMENTS: u64 = 1 << 20;

fn element_type(v: &Variable) -> Option<ElementType> {
    Some(match v {
        Variable::Float32(_) => ElementType::Float32,
        Variable::Float64(_) => ElementType::Float64,
        Variable::Int8(_) => ElementType::Int8,
        Variable::UInt8(_) => ElementType::UInt8,
        Variable::Int16(_) => ElementType::Int16,
        Variable::UInt16(_) => ElementType::UInt16,
        Variable::Int32(_) => ElementType::Int32,
        Variable::UInt32(_) => ElementType::UInt32,
        Variable::Int64(_) => ElementType::Int64,
        Variable::UInt64(_) => ElementType::UInt64,
        Variable::Boolean(_) => ElementType::Boolean,
        Variable::String(_) => ElementType::String,
        Variable::Binary(_) => ElementType::Binary,
        Variable::Enumeration(_) => ElementType::Enumeration,
        // Clocks belong to event mode and Scheduled Execution, which the master does not use.
        Variable::Clock(_) => return None,
    })
}

/// The structural parameter `name` of `md` at `text`: refused, in one line, unless it is an
/// integer structural parameter that may be set (variability fixed or tunable) and `text` is
/// a value of its type.
pub fn structural(md: &ModelDescription3, name: &str, text: &str) -> Result<Structural, String> {
    let v = md
        .model_variables
        .iter()
        .find(|v| v.name() == name)
        .ok_or_else(|| format!("`{name}` is not a variable of the FMU"))?;
    if v.causality() != "structuralParameter" {
        return Err(format!("`{name}` is not a structural parameter"));
    }
    let variability = v.attributes().variability.as_deref();
    if !matches!(variability, Some("fixed" | "tunable")) {
        return Err(format!(
            "structural parameter `{name}` has variability {}, and only fixed or tunable ones \
             may be set",
            variability.unwrap_or("(none)")
        ));
    }
    let (ty, range) = match element_type(v) {
        Some(ty) if is_integer(v) => (ty, integer_range(ty)),
        _ => {
            return Err(format!(
                "structural parameter `{name}` is a {}: cosim sets integer ones (the sizes of \
                 arrays)",
                v.type_name()
            ))
        }
    };
    let value = text
        .trim()
        .parse::<i128>()
        .ok()
        .filter(|n| range.0 <= *n && *n <= range.1)
        .ok_or_else(|| format!("`{text}` is not a value of `{name}`, a {ty:?}"))?;
    Ok(Structural {
        vr: v.value_reference().unwrap_or_default(),
        name: name.to_owned(),
        ty,
        value,
    })
}

fn integer_range(ty: ElementType) -> (i128, i128) {
    match ty {
        ElementType::Int8 => (i128::from(i8::MIN), i128::from(i8::MAX)),
        ElementType::UInt8 => (0, i128::from(u8::MAX)),
        ElementType::Int16 => (i128::from(i16::MIN), i128::from(i16::MAX)),
        ElementType::UInt16 => (0, i128::from(u16::MAX)),
        ElementType::Int32 => (i128::from(i32::MIN), i128::from(i32::MAX)),
        ElementType::UInt32 => (0, i128::from(u32::MAX)),
        ElementType::UInt64 => (0, i128::from(u64::MAX)),
        _ => (i128::from(i64::MIN), i128::from(i64::MAX)),
    }
}

fn is_integer(v: &Variable) -> bool {
    matches!(
        v,
        Variable::Int8(_)
            | Variable::UInt8(_)
            | Variable::Int16(_)
            | Variable::UInt16(_)
            | Variable::Int32(_)
            | Variable::UInt32(_)
            | Variable::Int64(_)
            | Variable::UInt64(_)
    )
}

fn causality(text: &str, name: &str) -> Result<Causality, String> {
    Ok(match text {
        "parameter" => Causality::Parameter,
        // Set only in configuration mode, which the master does not enter: not settable.
        "calculatedParameter" | "structuralParameter" => Causality::CalculatedParameter,
        "input" => Causality::Input,
        "output" => Causality::Output,
        "local" => Causality::Local,
        "independent" => Causality::Independent,
        other => return Err(format!("variable `{name}`: unknown causality \"{other}\"")),
    })
}

fn variability(text: Option<&str>, v: &Variable) -> Result<Option<Variability>, String> {
    Ok(Some(match text {
        None => match v {
            Variable::Float32(_) | Variable::Float64(_) => Variability::Continuous,
            _ => Variability::Discrete,
        },
        Some("constant") => Variability::Constant,
        Some("fixed") => Variability::Fixed,
        Some("tunable") => Variability::Tunable,
        Some("discrete") => Variability::Discrete,
        Some("continuous") => Variability::Continuous,
        Some(other) => {
            return Err(format!(
                "variable `{}`: unknown variability \"{other}\"",
                v.name()
            ))
        }
    }))
}

fn initial(text: Option<&str>) -> Option<Initial> {
    match text? {
        "exact" => Some(Initial::Exact),
        "approx" => Some(Initial::Approx),
        "calculated" => Some(Initial::Calculated),
        _ => None,
    }
}

/// The names of the elements of an array of `dims`, in row-major order.
fn element_names(name: &str, dims: &[u64]) -> Vec<String> {
    if dims.is_empty() {
        return vec![name.to_owned()];
    }
    if dims.contains(&0) {
        return Vec::new();
    }
    let mut names = Vec::new();
    let mut index = vec![1u64; dims.len()];
    loop {
        let list: Vec<String> = index.iter().map(u64::to_string).collect();
        names.push(format!("{name}[{}]", list.join(",")));
        let mut d = dims.len();
        loop {
            if d == 0 {
                return names;
            }
            d -= 1;
            if index[d] < dims[d] {
                index[d] += 1;
                break;
            }
            index[d] = 1;
        }
    }
}

impl Layout {
    pub fn new(md: &ModelDescription3) -> Result<Layout, String> {
        Layout::with_structure(md, Vec::new())
    }

    /// The layout with the structural parameters of `structure` at their given values:
    /// the arrays they size take those sizes, and an array whose start values no longer
    /// match its size has none (the FMU's own values stand).
    pub fn with_structure(
        md: &ModelDescription3,
        structure: Vec<Structural>,
    ) -> Result<Layout, String> {
        // The references `cosim validate` checks too, by the same code; the guards below
        // only keep the layout from indexing what those checks have ruled out.
        if let Some(first) = model_description::problems::fmi3_references(md)
            .into_iter()
            .next()
        {
            return Err(first);
        }
        let cs = md.co_simulation.as_ref();
        let mut by_vr: HashMap<u32, &Variable> = HashMap::new();
        for v in &md.model_variables {
            let vr = v
                .value_reference()
                .ok_or_else(|| format!("variable `{}` has no valueReference", v.name()))?;
            if let Some(other) = by_vr.insert(vr, v) {
                return Err(format!(
                    "value reference {vr} is used by both `{}` and `{}`",
                    other.name(),
                    v.name()
                ));
            }
        }
        let unit_of_type = |declared: Option<&str>| -> Option<String> {
            let declared = declared?;
            md.type_definitions.iter().find_map(|t| match t {
                TypeDefinition::Float32Type(a) | TypeDefinition::Float64Type(a)
                    if a.name == declared =>
                {
                    a.unit.clone()
                }
                _ => None,
            })
        };
        let mut elements = Vec::new();
        let mut variables = Vec::new();
        // For each value reference, the positions (1-based, as FMI 2.0's indices) of its
        // elements in the view.
        let mut positions: HashMap<u32, Vec<u32>> = HashMap::new();
        for v in &md.model_variables {
            let Some(ty) = element_type(v) else { continue };
            let a = v.attributes();
            let vr = a.value_reference.unwrap_or_default();
            let mut dims = Vec::new();
            // The sizes the description itself gives, where a structural parameter now
            // gives another: the declared start values are laid out for these.
            let mut declared_dims: Vec<Option<u64>> = Vec::new();
            let mut resized = false;
            for d in &a.dimensions {
                let size = match (d.start, d.value_reference) {
                    (Some(size), _) => size,
                    (None, Some(sv)) => {
                        let Some(parameter) = by_vr.get(&sv) else {
                            return Err(format!(
                                "variable `{}`: its Dimension refers to value reference {sv}, \
                                 which no variable has",
                                v.name()
                            ));
                        };
                        if !is_integer(parameter) {
                            return Err(format!(
                                "variable `{}`: its Dimension refers to `{}`, a {} (a size is \
                                 an integer)",
                                v.name(),
                                parameter.name(),
                                parameter.type_name()
                            ));
                        }
                        let given = structure.iter().find(|s| s.vr == sv);
                        let start = parameter.start_values();
                        let declared = match start.as_slice() {
                            [one] => one.trim().parse::<u64>().ok(),
                            _ => None,
                        };
                        match start.as_slice() {
                            _ if given.is_some() => {
                                let value = given.map_or(0, |s| s.value);
                                resized = true;
                                declared_dims.push(declared);
                                u64::try_from(value).map_err(|_| {
                                    format!(
                                        "variable `{}`: its Dimension refers to `{}`, given \
                                         {value}, which is not a size",
                                        v.name(),
                                        parameter.name()
                                    )
                                })?
                            }
                            [one] => one.trim().parse::<u64>().map_err(|_| {
                                format!(
                                    "variable `{}`: its Dimension refers to `{}`, whose start \
                                     \"{one}\" is not a size",
                                    v.name(),
                                    parameter.name()
                                )
                            })?,
                            _ => {
                                return Err(format!(
                                    "variable `{}`: its Dimension refers to `{}`, which has \
                                     no single start value",
                                    v.name(),
                                    parameter.name()
                                ))
                            }
                        }
                    }
                    (None, None) => {
                        return Err(format!(
                            "variable `{}`: a Dimension has neither start nor valueReference",
                            v.name()
                        ))
                    }
                };
                if declared_dims.len() == dims.len() {
                    declared_dims.push(Some(size));
                }
                dims.push(size);
            }
            let count = dims
                .iter()
                .try_fold(1u64, |n, d| n.checked_mul(*d))
                .filter(|n| *n <= MAX_ELEMENTS)
                .ok_or_else(|| {
                    format!(
                        "variable `{}`: an array of more than {MAX_ELEMENTS} elements",
                        v.name()
                    )
                })?;
            let count = usize::try_from(count).map_err(|e| e.to_string())?;
            let names = element_names(v.name(), &dims);
            let given = structure.iter().find(|s| s.vr == vr);
            let given_text = given.map(|s| s.value.to_string());
            // A resized array keeps the declared start of each element it still has, at
            // the same indices (the leading block), and has none for the new ones.
            let remap = if resized {
                Some(resized_starts(&dims, &declared_dims))
            } else {
                None
            };
            let starts = match &given_text {
                Some(text) => vec![text.as_str()],
                None => {
                    let declared = v.start_values();
                    match &remap {
                        Some(map) if declared.len() > 1 => map
                            .iter()
                            .map(|old| old.and_then(|o| declared.get(o).copied()).unwrap_or(""))
                            .collect(),
                        _ => declared,
                    }
                }
            };
            let start_of = |i: usize| -> Option<&str> {
                match starts.len() {
                    0 => None,
                    1 => Some(starts[0]),
                    n if n == count => Some(starts[i]).filter(|s| !s.is_empty()),
                    _ => None,
                }
            };
            if !starts.is_empty() && starts.len() != 1 && starts.len() != count {
                return Err(format!(
                    "variable `{}`: {} start values for {count} elements",
                    v.name(),
                    starts.len()
                ));
            }
            let causality = causality(v.causality(), v.name())?;
            let variability = variability(a.variability.as_deref(), v)?;
            let unit = a
                .unit
                .clone()
                .or_else(|| unit_of_type(a.declared_type.as_deref()));
            for (index, name) in names.into_iter().enumerate() {
                let start = start_of(index);
                let bad_start = |s: &str| {
                    format!(
                        "variable `{}`: start \"{s}\" is not a valid {}",
                        v.name(),
                        v.type_name()
                    )
                };
                let scalar_type = match ty {
                    ElementType::Float32 | ElementType::Float64 => {
                        ScalarType::Real(RealAttributes {
                            unit: unit.clone(),
                            start: match start {
                                Some(s) => Some(parse_float(s, ty).ok_or_else(|| bad_start(s))?),
                                None => None,
                            },
                            ..RealAttributes::default()
                        })
                    }
                    ElementType::Boolean => ScalarType::Boolean(BooleanAttributes {
                        start: match start {
                            Some("true") | Some("1") => Some(true),
                            Some("false") | Some("0") => Some(false),
                            Some(s) => return Err(bad_start(s)),
                            None => None,
                        },
                        ..BooleanAttributes::default()
                    }),
                    ElementType::String | ElementType::Binary => {
                        ScalarType::String(StringAttributes {
                            start: start.map(str::to_owned),
                            ..StringAttributes::default()
                        })
                    }
                    ElementType::Enumeration => ScalarType::Enumeration(EnumerationAttributes {
                        declared_type: a.declared_type.clone().unwrap_or_default(),
                        start: match start {
                            Some(s) => Some(parse_int(s).ok_or_else(|| bad_start(s))?),
                            None => None,
                        },
                        ..EnumerationAttributes::default()
                    }),
                    ElementType::UInt32 | ElementType::Int64 | ElementType::UInt64 => {
                        let kind = match ty {
                            ElementType::UInt32 => WideInteger::UInt32,
                            ElementType::Int64 => WideInteger::Int64,
                            _ => WideInteger::UInt64,
                        };
                        ScalarType::Integer64(Integer64Attributes {
                            declared_type: a.declared_type.clone(),
                            kind,
                            start: match start {
                                Some(s) => Some(kind.parse(s).ok_or_else(|| bad_start(s))?),
                                None => None,
                            },
                        })
                    }
                    _ => ScalarType::Integer(IntegerAttributes {
                        start: match start {
                            Some(s) => Some(parse_int(s).ok_or_else(|| bad_start(s))?),
                            None => None,
                        },
                        ..IntegerAttributes::default()
                    }),
                };
                let position = u32::try_from(elements.len()).map_err(|e| e.to_string())?;
                positions.entry(vr).or_default().push(position + 1);
                variables.push(ScalarVariable {
                    name: name.clone(),
                    value_reference: position,
                    description: a.description.clone(),
                    causality: Some(causality),
                    variability,
                    initial: initial(a.initial.as_deref()),
                    can_handle_multiple_set_per_time_instant: None,
                    scalar_type,
                });
                elements.push(Element {
                    vr,
                    ty,
                    index,
                    count,
                    name,
                });
            }
        }
        // Derivatives: element i of a derivative is the derivative of element i of its state.
        for (v, element_positions) in md.model_variables.iter().filter_map(|v| {
            let vr = v.value_reference()?;
            Some((v, positions.get(&vr)?.clone()))
        }) {
            let Some(state) = v.attributes().derivative else {
                continue;
            };
            let Some(state_positions) = positions.get(&state) else {
                return Err(format!(
                    "variable `{}`: derivative refers to value reference {state}, which no \
                     variable has",
                    v.name()
                ));
            };
            for (p, s) in element_positions.iter().zip(state_positions) {
                if let Some(ScalarType::Real(r)) = variables
                    .get_mut((*p - 1) as usize)
                    .map(|sv| &mut sv.scalar_type)
                {
                    r.derivative = Some(*s);
                }
            }
        }
        let unknowns =
            |list: &[model_description::fmi3::Unknown3]| -> Result<Vec<Unknown>, String> {
                let mut out = Vec::new();
                for u in list {
                    let Some(of) = positions.get(&u.value_reference) else {
                        return Err(format!(
                            "ModelStructure refers to value reference {}, which no variable has",
                            u.value_reference
                        ));
                    };
                    let dependencies = match &u.dependencies {
                        None => None,
                        Some(list) => {
                            let mut deps = Vec::new();
                            for d in list {
                                let Some(p) = positions.get(d) else {
                                    return Err(format!(
                                        "ModelStructure: a dependency on value reference {d}, \
                                     which no variable has"
                                    ));
                                };
                                deps.extend_from_slice(p);
                            }
                            Some(deps)
                        }
                    };
                    for index in of {
                        out.push(Unknown {
                            index: *index,
                            dependencies: dependencies.clone(),
                            dependencies_kind: None,
                        });
                    }
                }
                Ok(out)
            };
        let event_indicators = unknowns(&md.model_structure.event_indicators)?.len();
        let model_structure = ModelStructure {
            outputs: unknowns(&md.model_structure.outputs)?,
            derivatives: unknowns(&md.model_structure.continuous_state_derivatives)?,
            initial_unknowns: unknowns(&md.model_structure.initial_unknowns)?,
        };
        let co_simulation = cs.map(|cs| CoSimulation {
            model_identifier: cs.model_identifier.clone(),
            needs_execution_tool: cs.needs_execution_tool,
            can_handle_variable_communication_step_size: cs
                .can_handle_variable_communication_step_size,
            can_interpolate_inputs: false,
            max_output_derivative_order: cs.max_output_derivative_order,
            can_run_asynchronuously: false,
            can_be_instantiated_only_once_per_process: cs.can_be_instantiated_only_once_per_process,
            can_not_use_memory_management_functions: true,
            can_get_and_set_fmu_state: cs.can_get_and_set_fmu_state,
            can_serialize_fmu_state: cs.can_serialize_fmu_state,
            provides_directional_derivative: cs.provides_directional_derivatives,
        });
        let model_exchange = md.model_exchange.as_ref().map(|me| ModelExchange {
            model_identifier: me.model_identifier.clone(),
            needs_execution_tool: false,
            completed_integrator_step_not_needed: !me
                .needs_completed_integrator_step
                .unwrap_or(false),
            can_be_instantiated_only_once_per_process: me
                .can_be_instantiated_only_once_per_process
                .unwrap_or(false),
            can_not_use_memory_management_functions: true,
            can_get_and_set_fmu_state: me.can_get_and_set_fmu_state.unwrap_or(false),
            can_serialize_fmu_state: false,
            provides_directional_derivative: false,
        });
        let view = ModelDescription {
            fmi_version: md.fmi_version.clone(),
            model_name: md.model_name.clone(),
            guid: md.instantiation_token.clone(),
            description: md.description.clone(),
            author: md.author.clone(),
            version: md.version.clone(),
            copyright: md.copyright.clone(),
            license: md.license.clone(),
            generation_tool: md.generation_tool.clone(),
            generation_date_and_time: md.generation_date_and_time.clone(),
            variable_naming_convention: md.variable_naming_convention,
            number_of_event_indicators: u32::try_from(event_indicators).ok(),
            model_exchange,
            co_simulation,
            unit_definitions: Vec::new(),
            type_definitions: Vec::new(),
            log_categories: md.log_categories.clone(),
            default_experiment: md.default_experiment.clone(),
            model_variables: variables,
            model_structure,
        };
        let structural_parameters = md
            .model_variables
            .iter()
            .filter(|v| v.causality() == "structuralParameter")
            .map(|v| v.name().to_owned())
            .collect();
        Ok(Layout {
            elements,
            structure,
            structural_parameters,
            view,
        })
    }
}

fn parse_float(text: &str, ty: ElementType) -> Option<f64> {
    let t = text.trim();
    let value = match t {
        "INF" => f64::INFINITY,
        "-INF" => f64::NEG_INFINITY,
        _ if ty == ElementType::Float32 => f64::from(t.parse::<f32>().ok()?),
        _ => t.parse::<f64>().ok()?,
    };
    Some(value)
}

/// Start values of the integer types that fit the master's 32-bit integer carrier; a start
/// outside it is refused rather than silently wrapped.
fn parse_int(text: &str) -> Option<i32> {
    text.trim().parse::<i32>().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_elements_are_named_row_major_and_one_based() {
        assert_eq!(element_names("x", &[]), ["x"]);
        assert_eq!(element_names("x", &[3]), ["x[1]", "x[2]", "x[3]"]);
        assert_eq!(
            element_names("A", &[2, 2]),
            ["A[1,1]", "A[1,2]", "A[2,1]", "A[2,2]"]
        );
        assert!(element_names("e", &[2, 0]).is_empty());
    }
}
