//! A system checked against its components' model descriptions: every connection joins
//! an output to an input of a compatible type, every input is driven or has a start value,
//! every parameter exists, and the Gauss-Seidel exchange order follows the outputs'
//! direct dependencies on inputs, with algebraic loops torn for the master to iterate.
//!
//! Components are described by [`ComponentModel`], a small view of a model description, so
//! this layer can be built and tested without FMUs.

use thiserror::Error;

use crate::ssp::{self, ParameterValue};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
    Independent,
}

impl From<model_description::table::Causality> for Causality {
    fn from(c: model_description::table::Causality) -> Causality {
        use model_description::table::Causality as C;
        match c {
            C::Parameter => Causality::Parameter,
            C::CalculatedParameter => Causality::CalculatedParameter,
            C::Input => Causality::Input,
            C::Output => Causality::Output,
            C::Local => Causality::Local,
            C::Independent => Causality::Independent,
        }
    }
}

impl Causality {
    pub fn as_str(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
            Causality::Independent => "independent",
        }
    }
}

pub use model_description::WideInteger;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VarType {
    Real,
    Integer,
    Boolean,
    /// Exchanged through the Integer calls, as FMI 2.0 prescribes.
    Enumeration,
    String,
    /// FMI 3.0's UInt32, Int64 and UInt64, carried in full range apart from the 32-bit
    /// Integer.
    Wide(model_description::WideInteger),
}

impl VarType {
    pub fn as_str(self) -> &'static str {
        match self {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
            VarType::Enumeration => "Enumeration",
            VarType::String => "String",
            VarType::Wide(w) => w.as_str(),
        }
    }

    /// The FMI call family that carries values of this type.
    pub fn carrier(self) -> Option<Carrier> {
        match self {
            VarType::Real => Some(Carrier::Real),
            VarType::Integer | VarType::Enumeration => Some(Carrier::Integer),
            VarType::Boolean => Some(Carrier::Boolean),
            VarType::String => None,
            VarType::Wide(_) => Some(Carrier::Integer64),
        }
    }

    /// The call family that reads values of this type into a row: String (and FMI 3.0
    /// Binary) variables are recorded as text though no connection carries them.
    pub fn recorded_carrier(self) -> Carrier {
        self.carrier().unwrap_or(Carrier::Text)
    }
}

/// Which `fmi2Get*`/`fmi2Set*` pair moves a value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Carrier {
    Real,
    Integer,
    Boolean,
    /// `fmi3GetInt64`/`fmi3GetUInt64` and their setters, both ranges in one `i128`.
    Integer64,
    /// `fmi2GetString` (and `fmi3GetBinary`, as hexadecimal): read for rows only.
    Text,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ModelVariable {
    pub name: String,
    pub value_reference: u32,
    pub causality: Causality,
    pub var_type: VarType,
    /// An input file interpolates the continuous Real inputs and holds all others.
    pub variability: model_description::table::Variability,
    pub unit: Option<String>,
    /// The start value as written in the model description.
    pub start: Option<String>,
    /// The model description's `description`, for results that carry one (MAT).
    pub description: Option<String>,
}

/// What the master needs of one model description.
#[derive(Clone, Debug, PartialEq)]
pub struct ComponentModel {
    pub model_name: String,
    pub variables: Vec<ModelVariable>,
    /// Direct dependencies of outputs on inputs (ModelStructure/Outputs), as 0-based
    /// indices into `variables`. An output missing here, or with `None`, is taken to
    /// depend on every input, which is what FMI 2.0 says an absent `dependencies`
    /// attribute means.
    pub output_dependencies: Vec<(usize, Option<Vec<usize>>)>,
}

impl ComponentModel {
    /// The view of a model description read from an FMU. A Real variable without a unit
    /// of its own takes its declared type's.
    pub fn from_model_description(md: &model_description::ModelDescription) -> ComponentModel {
        use model_description::ScalarType;
        use model_description::SimpleTypeKind;
        let type_unit = |declared: Option<&str>| {
            let declared = declared?;
            md.type_definitions
                .iter()
                .find(|t| t.name == declared)
                .and_then(|t| match &t.kind {
                    SimpleTypeKind::Real(r) => r.unit.clone(),
                    _ => None,
                })
        };
        let variables = md
            .model_variables
            .iter()
            .map(|v| {
                let (var_type, start) = match &v.scalar_type {
                    ScalarType::Real(a) => (VarType::Real, a.start.map(|x| format!("{x:?}"))),
                    ScalarType::Integer(a) => (VarType::Integer, a.start.map(|x| x.to_string())),
                    ScalarType::Boolean(a) => (VarType::Boolean, a.start.map(|x| x.to_string())),
                    ScalarType::String(a) => (VarType::String, a.start.clone()),
                    ScalarType::Enumeration(a) => {
                        (VarType::Enumeration, a.start.map(|x| x.to_string()))
                    }
                    ScalarType::Integer64(a) => {
                        (VarType::Wide(a.kind), a.start.map(|x| x.to_string()))
                    }
                };
                ModelVariable {
                    name: v.name.clone(),
                    value_reference: v.value_reference,
                    causality: Causality::from(v.causality()),
                    var_type,
                    variability: v.variability(),
                    unit: v
                        .unit()
                        .map(str::to_string)
                        .or_else(|| type_unit(v.scalar_type.declared_type())),
                    start,
                    description: v.description.clone(),
                }
            })
            .collect();
        let to_position = |index: u32| usize::try_from(index).ok()?.checked_sub(1);
        let output_dependencies = md
            .output_dependencies()
            .filter_map(|(output, deps)| {
                let output = to_position(output)?;
                let deps = deps.map(|list| list.iter().filter_map(|&d| to_position(d)).collect());
                Some((output, deps))
            })
            .collect();
        ComponentModel {
            model_name: md.model_name.clone(),
            variables,
            output_dependencies,
        }
    }

    pub fn variable_index(&self, name: &str) -> Option<usize> {
        self.variables.iter().position(|v| v.name == name)
    }

    /// Whether `output` depends directly on `input` (both indices into `variables`).
    pub fn depends_on(&self, output: usize, input: usize) -> bool {
        match self.output_dependencies.iter().find(|(o, _)| *o == output) {
            Some((_, Some(list))) => list.contains(&input),
            Some((_, None)) | None => true,
        }
    }
}

/// One component to place in a system.
#[derive(Clone, Debug, PartialEq)]
pub struct ComponentSpec {
    pub name: String,
    /// Where the FMU came from, for messages.
    pub source: String,
    pub model: ComponentModel,
    /// The SSD's connectors for this component, checked against the model.
    pub connectors: Vec<ssp::Connector>,
}

/// A parameter value to apply, with where it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct ParameterAssignment {
    /// `Some(component)` when the name is relative to that component (a binding on a
    /// component); otherwise the name is `instance.variable`.
    pub scope: Option<String>,
    pub name: String,
    pub value: AssignedValue,
    /// The file (or `--param`) that gave the value.
    pub origin: String,
}

#[derive(Clone, Debug, PartialEq)]
pub enum AssignedValue {
    Typed(ParameterValue),
    /// Text from the command line, parsed by the variable's type.
    Text(String),
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    /// An Int64 or UInt64 value.
    Integer64(i128),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct VarRef {
    pub component: usize,
    pub variable: usize,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Link {
    pub from: VarRef,
    pub to: VarRef,
}

/// One step of the Gauss-Seidel exchange: read some outputs of a component, or set some
/// of its inputs from the outputs they are connected to.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Exchange {
    Get {
        component: usize,
        outputs: Vec<usize>,
    },
    Set {
        component: usize,
        inputs: Vec<usize>,
    },
}

#[derive(Clone, Debug, PartialEq)]
pub struct Component {
    pub name: String,
    pub source: String,
    pub model: ComponentModel,
    /// Parameter values to set before initialization, one per variable (the last
    /// assignment wins).
    pub parameters: Vec<(usize, Value)>,
    /// The same for String variables (FMI 3.0 Binary ones as hexadecimal), which have no
    /// [`Value`]: numbers stay cheap to copy where the step loop uses them.
    pub text_parameters: Vec<(usize, String)>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct System {
    /// The file the system was described in, for messages.
    pub file: String,
    pub components: Vec<Component>,
    pub links: Vec<Link>,
    /// The Gauss-Seidel exchange order at each communication point; every output of every
    /// component is read exactly once in it.
    pub schedule: Vec<Exchange>,
    /// Problems that do not stop a run (units that differ across a connection).
    pub warnings: Vec<String>,
    /// The algebraic loops through direct feedthrough, each as the variables along it
    /// (`instance.variable`, the first repeated at the end); empty for most systems.
    pub loops: Vec<Vec<String>>,
    /// The connections whose input the schedule sets before its source is read (one per
    /// loop, at least): the exchange is iterated until their sources' outputs agree with
    /// the values set.
    pub torn: Vec<Link>,
    /// How results, `--variables`, `--param` and input files name a variable.
    pub naming: Naming,
}

/// How a user names a variable of what they run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Naming {
    /// A single FMU run alone: the variable's own name, as FMPy and fmusim write it.
    Variable,
    /// A system: `instance.variable`.
    Qualified,
}

#[derive(Debug, Clone, PartialEq, Error)]
pub enum SystemError {
    #[error("{file}: {context}: there is no component `{component}`")]
    UnknownComponent {
        file: String,
        context: String,
        component: String,
    },
    #[error("{file}: {context}: component `{component}` ({fmu}) has no variable `{variable}`")]
    UnknownVariable {
        file: String,
        context: String,
        component: String,
        /// Boxed to keep the error small enough to return by value.
        fmu: Box<str>,
        variable: String,
    },
    #[error("{file}: {context}: {variable} is {found}, expected {expected}")]
    WrongCausality {
        file: String,
        context: String,
        /// `instance.variable`.
        variable: String,
        found: &'static str,
        expected: &'static str,
    },
    #[error("{file}: connection {from} -> {to}: type {from_type} cannot drive {to_type}")]
    TypeMismatch {
        file: String,
        from: String,
        to: String,
        from_type: &'static str,
        to_type: &'static str,
    },
    #[error("{file}: connector {component}.{variable}: {message}")]
    Connector {
        file: String,
        component: String,
        variable: String,
        message: String,
    },
    #[error("{file}: input {component}.{variable} is driven by both {first} and {second}")]
    DrivenTwice {
        file: String,
        component: String,
        variable: String,
        first: String,
        second: String,
    },
    #[error("{file}: input {input} is not connected and has no start value")]
    Unconnected { file: String, input: String },
    #[error("{file}: {context}: not supported by this master: {what}")]
    Unsupported {
        file: String,
        context: String,
        what: String,
    },
    #[error("{origin}: parameter `{name}`: in a system the name must be instance.variable")]
    UnqualifiedParameter { origin: String, name: String },
    #[error("{origin}: parameter `{name}`: no component of the system is called `{component}`")]
    UnknownParameterComponent {
        origin: String,
        name: String,
        component: String,
    },
    #[error("{origin}: parameter {name}: {message}")]
    BadParameter {
        origin: String,
        name: String,
        message: String,
    },
    #[error(
        "{file}: algebraic loop {}: it passes no Real input, and only Real loops can be iterated",
        .variables.join(" -> ")
    )]
    DiscreteLoop {
        file: String,
        /// The variables along the loop, `instance.variable`, the first repeated at the end.
        variables: Vec<String>,
    },
    #[error("{file}: two components are named `{component}`")]
    DuplicateComponent { file: String, component: String },
}

impl System {
    /// Checks `components` and `connections` (as read from `file`) and applies
    /// `parameters` in order.
    pub fn resolve(
        file: &str,
        components: Vec<ComponentSpec>,
        connections: &[ssp::Connection],
        parameters: &[ParameterAssignment],
    ) -> Result<System, SystemError> {
        System::resolve_with(file, components, connections, parameters, false)
    }

    /// [`System::resolve`]; `lenient` accepts an input that is neither connected nor has a
    /// start value (FMI 2.0 requires one), with a warning: it keeps the FMU's own value.
    pub fn resolve_with(
        file: &str,
        components: Vec<ComponentSpec>,
        connections: &[ssp::Connection],
        parameters: &[ParameterAssignment],
        lenient: bool,
    ) -> Result<System, SystemError> {
        System::resolve_named(
            file,
            components,
            connections,
            parameters,
            lenient,
            Naming::Qualified,
        )
    }

    /// A single FMU run alone, named as FMPy and fmusim name it: its variables bare, the
    /// `parameters` too (`instance.variable` is accepted as well).
    pub fn resolve_single(
        file: &str,
        component: ComponentSpec,
        parameters: &[ParameterAssignment],
        lenient: bool,
    ) -> Result<System, SystemError> {
        let scoped: Vec<ParameterAssignment> = parameters
            .iter()
            .map(|p| ParameterAssignment {
                scope: p.scope.clone().or_else(|| Some(component.name.clone())),
                ..p.clone()
            })
            .collect();
        System::resolve_named(
            file,
            vec![component],
            &[],
            &scoped,
            lenient,
            Naming::Variable,
        )
    }

    fn resolve_named(
        file: &str,
        components: Vec<ComponentSpec>,
        connections: &[ssp::Connection],
        parameters: &[ParameterAssignment],
        lenient: bool,
        naming: Naming,
    ) -> Result<System, SystemError> {
        let file = file.to_string();
        for (i, c) in components.iter().enumerate() {
            if components[..i].iter().any(|d| d.name == c.name) {
                return Err(SystemError::DuplicateComponent {
                    file,
                    component: c.name.clone(),
                });
            }
        }
        for c in &components {
            check_connectors(&file, c)?;
        }
        let links = resolve_links(&file, &components, connections)?;
        let mut warnings = Vec::new();
        for link in &links {
            let (from, to) = (var(&components, link.from), var(&components, link.to));
            if let (Some(a), Some(b)) = (&from.unit, &to.unit) {
                if a != b {
                    warnings.push(format!(
                        "{file}: connection {} -> {}: units differ ({a} -> {b}); the value is passed unconverted",
                        name_of(&components, link.from),
                        name_of(&components, link.to)
                    ));
                }
            }
        }
        let (settings, texts) = resolve_parameters(&components, parameters, &links, naming)?;
        for (ci, c) in components.iter().enumerate() {
            for (vi, v) in c.model.variables.iter().enumerate() {
                let driven = links.iter().any(|l| {
                    l.to == VarRef {
                        component: ci,
                        variable: vi,
                    }
                });
                let given = settings[ci].iter().any(|(i, _)| *i == vi)
                    || texts[ci].iter().any(|(i, _)| *i == vi);
                if v.causality == Causality::Input && !driven && !given && v.start.is_none() {
                    let error = SystemError::Unconnected {
                        file: file.clone(),
                        input: shown_name(naming, &c.name, &v.name),
                    };
                    if !lenient {
                        return Err(error);
                    }
                    warnings.push(format!(
                        "{error}; accepted with --lenient: it keeps the FMU's own value"
                    ));
                }
            }
        }
        let Schedule {
            exchanges: schedule,
            loops,
            torn,
        } = schedule(&file, &components, &links)?;
        let components = components
            .into_iter()
            .zip(settings.into_iter().zip(texts))
            .map(|(c, (parameters, text_parameters))| Component {
                name: c.name,
                source: c.source,
                model: c.model,
                parameters,
                text_parameters,
            })
            .collect();
        Ok(System {
            file,
            components,
            links,
            schedule,
            warnings,
            loops,
            torn,
            naming,
        })
    }

    pub fn variable(&self, r: VarRef) -> &ModelVariable {
        &self.components[r.component].model.variables[r.variable]
    }

    /// The name results, `--variables`, `--param` and input files use: the bare variable
    /// name for a single FMU, `instance.variable` in a system.
    pub fn column_name(&self, r: VarRef) -> String {
        match self.naming {
            Naming::Variable => self.variable(r).name.clone(),
            Naming::Qualified => self.qualified_name(r),
        }
    }

    /// `instance.variable`, whatever the naming (for messages about connections).
    pub fn qualified_name(&self, r: VarRef) -> String {
        format!(
            "{}.{}",
            self.components[r.component].name,
            self.variable(r).name
        )
    }

    /// Finds a variable by the name [`System::column_name`] gives it. A single FMU's
    /// variable may also be written `instance.variable`, as before bare names, when no
    /// variable has that whole name. Instance names are matched whole, so variable names
    /// may themselves contain dots.
    pub fn find(&self, name: &str) -> Option<VarRef> {
        if self.naming == Naming::Variable {
            let bare = self.components.first().and_then(|c| {
                c.model.variable_index(name).map(|variable| VarRef {
                    component: 0,
                    variable,
                })
            });
            if bare.is_some() {
                return bare;
            }
        }
        self.components.iter().enumerate().find_map(|(ci, c)| {
            let rest = name.strip_prefix(c.name.as_str())?.strip_prefix('.')?;
            c.model.variable_index(rest).map(|variable| VarRef {
                component: ci,
                variable,
            })
        })
    }
}

/// A variable's name as a user writes it under `naming`.
fn shown_name(naming: Naming, component: &str, variable: &str) -> String {
    match naming {
        Naming::Variable => variable.to_string(),
        Naming::Qualified => format!("{component}.{variable}"),
    }
}

fn var(components: &[ComponentSpec], r: VarRef) -> &ModelVariable {
    &components[r.component].model.variables[r.variable]
}

fn name_of(components: &[ComponentSpec], r: VarRef) -> String {
    format!(
        "{}.{}",
        components[r.component].name,
        var(components, r).name
    )
}

fn check_connectors(file: &str, c: &ComponentSpec) -> Result<(), SystemError> {
    match connector_problems(file, c).into_iter().next() {
        Some(first) => Err(first),
        None => Ok(()),
    }
}

/// Every SSD connector of a component that names no variable of its FMU, or one of another
/// causality or type, in document order.
fn connector_problems(file: &str, c: &ComponentSpec) -> Vec<SystemError> {
    let mut problems = Vec::new();
    for connector in &c.connectors {
        let problem = |message: String| SystemError::Connector {
            file: file.to_string(),
            component: c.name.clone(),
            variable: connector.name.clone(),
            message,
        };
        let Some(index) = c.model.variable_index(&connector.name) else {
            problems.push(problem(format!("{} has no such variable", c.source)));
            continue;
        };
        let v = &c.model.variables[index];
        let expected = match connector.kind {
            ssp::ConnectorKind::Input => Causality::Input,
            ssp::ConnectorKind::Output => Causality::Output,
            ssp::ConnectorKind::Parameter => Causality::Parameter,
            ssp::ConnectorKind::CalculatedParameter => Causality::CalculatedParameter,
            ssp::ConnectorKind::Inout => {
                problems.push(problem("inout connectors are not supported".into()));
                continue;
            }
        };
        if v.causality != expected {
            problems.push(problem(format!(
                "declared {} but the variable is {}",
                connector.kind.as_str(),
                v.causality.as_str()
            )));
            continue;
        }
        if let Some(t) = &connector.connector_type {
            let matches = matches!(
                (t, v.var_type),
                (ssp::ConnectorType::Real { .. }, VarType::Real)
                    // SSP 1.0's one integer type stands for FMI 3.0's wider ones too.
                    | (ssp::ConnectorType::Integer, VarType::Integer | VarType::Wide(_))
                    | (ssp::ConnectorType::Boolean, VarType::Boolean)
                    | (ssp::ConnectorType::String, VarType::String)
                    | (ssp::ConnectorType::Enumeration { .. }, VarType::Enumeration)
            );
            if !matches {
                problems.push(problem(format!(
                    "declared {} but the variable is {}",
                    t.type_name(),
                    v.var_type.as_str()
                )));
            }
        }
    }
    problems
}

/// Everything [`System::resolve`] would refuse in a system's structure, for `cosim
/// validate`, collected instead of the first: components named twice, every connector that
/// does not match its FMU's variable, and one error per connection that breaks a rule (a
/// component or variable that does not exist, the wrong causality, types that do not match,
/// an input driven twice), judged with the connections before it that do not.
pub fn structure_problems(
    file: &str,
    components: &[ComponentSpec],
    connections: &[ssp::Connection],
) -> Vec<SystemError> {
    let mut problems = Vec::new();
    for (i, c) in components.iter().enumerate() {
        if components[..i].iter().any(|d| d.name == c.name) {
            problems.push(SystemError::DuplicateComponent {
                file: file.to_string(),
                component: c.name.clone(),
            });
        }
    }
    for c in components {
        problems.extend(connector_problems(file, c));
    }
    let mut accepted: Vec<ssp::Connection> = Vec::new();
    for connection in connections {
        accepted.push(connection.clone());
        if let Err(e) = resolve_links(file, components, &accepted) {
            problems.push(e);
            accepted.pop();
        }
    }
    problems
}

fn resolve_links(
    file: &str,
    components: &[ComponentSpec],
    connections: &[ssp::Connection],
) -> Result<Vec<Link>, SystemError> {
    let mut links: Vec<Link> = Vec::new();
    for connection in connections {
        let context = format!(
            "connection {}.{} -> {}.{}",
            connection.start_element.as_deref().unwrap_or("(system)"),
            connection.start_connector,
            connection.end_element.as_deref().unwrap_or("(system)"),
            connection.end_connector
        );
        let end = |element: &Option<String>, connector: &str, expected: Causality| {
            let Some(element) = element else {
                return Err(SystemError::Unsupported {
                    file: file.to_string(),
                    context: context.clone(),
                    what: "connections to the system's own connectors".into(),
                });
            };
            let ci = components
                .iter()
                .position(|c| &c.name == element)
                .ok_or_else(|| SystemError::UnknownComponent {
                    file: file.to_string(),
                    context: context.clone(),
                    component: element.clone(),
                })?;
            let c = &components[ci];
            let vi =
                c.model
                    .variable_index(connector)
                    .ok_or_else(|| SystemError::UnknownVariable {
                        file: file.to_string(),
                        context: context.clone(),
                        component: c.name.clone(),
                        fmu: c.source.as_str().into(),
                        variable: connector.to_string(),
                    })?;
            let found = c.model.variables[vi].causality;
            if found != expected {
                return Err(SystemError::WrongCausality {
                    file: file.to_string(),
                    context: context.clone(),
                    variable: format!("{}.{connector}", c.name),
                    found: found.as_str(),
                    expected: expected.as_str(),
                });
            }
            Ok(VarRef {
                component: ci,
                variable: vi,
            })
        };
        let from = end(
            &connection.start_element,
            &connection.start_connector,
            Causality::Output,
        )?;
        let to = end(
            &connection.end_element,
            &connection.end_connector,
            Causality::Input,
        )?;
        let (a, b) = (var(components, from), var(components, to));
        let (Some(ca), Some(cb)) = (a.var_type.carrier(), b.var_type.carrier()) else {
            return Err(SystemError::Unsupported {
                file: file.to_string(),
                context,
                what: "String connections".into(),
            });
        };
        if ca != cb {
            return Err(SystemError::TypeMismatch {
                file: file.to_string(),
                from: name_of(components, from),
                to: name_of(components, to),
                from_type: a.var_type.as_str(),
                to_type: b.var_type.as_str(),
            });
        }
        if let Some(other) = links.iter().find(|l| l.to == to) {
            if other.from == from {
                // The same connection written twice drives nothing twice.
                continue;
            }
            return Err(SystemError::DrivenTwice {
                file: file.to_string(),
                component: components[to.component].name.clone(),
                variable: b.name.clone(),
                first: name_of(components, other.from),
                second: name_of(components, from),
            });
        }
        links.push(Link { from, to });
    }
    Ok(links)
}

/// Per component, the values to set before initialization: of parameters, and of
/// unconnected inputs (their start value, as FMPy's `start_values` sets it; a connection
/// would overwrite it at the first exchange). Numbers first, then the String values.
#[allow(clippy::type_complexity)]
fn resolve_parameters(
    components: &[ComponentSpec],
    parameters: &[ParameterAssignment],
    links: &[Link],
    naming: Naming,
) -> Result<(Vec<Vec<(usize, Value)>>, Vec<Vec<(usize, String)>>), SystemError> {
    let mut settings: Vec<Vec<(usize, Value)>> = vec![Vec::new(); components.len()];
    let mut texts: Vec<Vec<(usize, String)>> = vec![Vec::new(); components.len()];
    for p in parameters {
        let (ci, variable_name) = locate_parameter(components, p)?;
        let c = &components[ci];
        let bad = |message: String| SystemError::BadParameter {
            origin: p.origin.clone(),
            name: shown_name(naming, &c.name, variable_name),
            message,
        };
        let vi = c
            .model
            .variable_index(variable_name)
            .ok_or_else(|| bad(format!("{} has no such variable", c.source)))?;
        let v = &c.model.variables[vi];
        match v.causality {
            Causality::Parameter => {}
            Causality::Input => {
                let here = VarRef {
                    component: ci,
                    variable: vi,
                };
                if let Some(link) = links.iter().find(|l| l.to == here) {
                    return Err(bad(format!(
                        "is an input connected to {}: the connection sets it",
                        name_of(components, link.from)
                    )));
                }
            }
            other => {
                return Err(bad(format!(
                    "is {}, not a parameter or an input",
                    other.as_str()
                )))
            }
        }
        if v.var_type == VarType::String {
            let text = match &p.value {
                AssignedValue::Text(t) | AssignedValue::Typed(ParameterValue::String(t)) => t,
                AssignedValue::Typed(other) => {
                    return Err(bad(format!(
                        "a {} value is given for a String variable",
                        other.type_name()
                    )))
                }
            };
            let list = &mut texts[ci];
            list.retain(|(i, _)| *i != vi);
            list.push((vi, text.clone()));
            continue;
        }
        let value = typed_value(v.var_type, &p.value).map_err(bad)?;
        let list = &mut settings[ci];
        list.retain(|(i, _)| *i != vi);
        list.push((vi, value));
    }
    Ok((settings, texts))
}

/// The component a parameter belongs to and its variable name within it.
fn locate_parameter<'a>(
    components: &[ComponentSpec],
    p: &'a ParameterAssignment,
) -> Result<(usize, &'a str), SystemError> {
    if let Some(scope) = &p.scope {
        let ci = components
            .iter()
            .position(|c| &c.name == scope)
            .ok_or_else(|| SystemError::UnknownParameterComponent {
                origin: p.origin.clone(),
                name: p.name.clone(),
                component: scope.clone(),
            })?;
        let c = &components[ci];
        // A set shared with the system level names `instance.variable`; accept it on the
        // component too unless the component really has a variable of the full name.
        let name = match p
            .name
            .strip_prefix(c.name.as_str())
            .and_then(|r| r.strip_prefix('.'))
        {
            Some(rest) if c.model.variable_index(&p.name).is_none() => rest,
            _ => p.name.as_str(),
        };
        return Ok((ci, name));
    }
    if !p.name.contains('.') {
        return Err(SystemError::UnqualifiedParameter {
            origin: p.origin.clone(),
            name: p.name.clone(),
        });
    }
    let best = components
        .iter()
        .enumerate()
        .filter_map(|(ci, c)| {
            let rest = p.name.strip_prefix(c.name.as_str())?.strip_prefix('.')?;
            Some((ci, rest, c.name.len()))
        })
        .max_by_key(|(_, _, len)| *len);
    match best {
        Some((ci, rest, _)) => Ok((ci, rest)),
        None => Err(SystemError::UnknownParameterComponent {
            origin: p.origin.clone(),
            name: p.name.clone(),
            component: p.name.split('.').next().unwrap_or("").to_string(),
        }),
    }
}

fn typed_value(var_type: VarType, value: &AssignedValue) -> Result<Value, String> {
    let text_error = |t: &str| format!("`{t}` is not a valid {} value", var_type.as_str());
    match (var_type, value) {
        (VarType::Real, AssignedValue::Typed(ParameterValue::Real { value, .. })) => {
            Ok(Value::Real(*value))
        }
        // An integer literal is a fine Real; the reverse would lose information.
        (VarType::Real, AssignedValue::Typed(ParameterValue::Integer(i))) => {
            Ok(Value::Real(f64::from(*i)))
        }
        (
            VarType::Integer | VarType::Enumeration,
            AssignedValue::Typed(ParameterValue::Integer(i)),
        ) => Ok(Value::Integer(*i)),
        (VarType::Wide(w), AssignedValue::Typed(ParameterValue::Integer(i)))
            if w.range().0 <= i128::from(*i) =>
        {
            Ok(Value::Integer64(i128::from(*i)))
        }
        (VarType::Boolean, AssignedValue::Typed(ParameterValue::Boolean(b))) => {
            Ok(Value::Boolean(*b))
        }
        (_, AssignedValue::Typed(other)) => Err(format!(
            "a {} value is given for a {} variable",
            other.type_name(),
            var_type.as_str()
        )),
        (VarType::Real, AssignedValue::Text(t)) => {
            let v: f64 = t.trim().parse().map_err(|_| text_error(t))?;
            if v.is_finite() {
                Ok(Value::Real(v))
            } else {
                Err(text_error(t))
            }
        }
        (VarType::Integer | VarType::Enumeration, AssignedValue::Text(t)) => t
            .trim()
            .parse()
            .map(Value::Integer)
            .map_err(|_| text_error(t)),
        (VarType::Wide(w), AssignedValue::Text(t)) => w
            .parse(t)
            .map(Value::Integer64)
            .ok_or_else(|| text_error(t)),
        (VarType::Boolean, AssignedValue::Text(t)) => match t.trim() {
            "true" | "1" => Ok(Value::Boolean(true)),
            "false" | "0" => Ok(Value::Boolean(false)),
            _ => Err(text_error(t)),
        },
        // Kept as text by the caller, never a Value.
        (VarType::String, AssignedValue::Text(t)) => Err(text_error(t)),
    }
}

/// The parameter assignments an SSP implies, in the order they apply: the SSD's bindings,
/// then the named set from `resources/` if one is asked for.
pub fn ssp_assignments(
    package: &ssp::Ssp,
    parameter_set: Option<&str>,
) -> Result<Vec<ParameterAssignment>, String> {
    let mut out = Vec::new();
    for b in &package.bindings {
        push_set(
            &mut out,
            b.component.clone(),
            b.prefix.as_deref(),
            &b.set,
            &b.file,
        );
    }
    if let Some(name) = parameter_set {
        let named = package.parameter_set(name).ok_or_else(|| {
            let known: Vec<&str> = package
                .parameter_sets
                .iter()
                .map(|s| s.set.name.as_str())
                .collect();
            format!(
                "{}: no parameter set `{name}` in resources/ (there are: {})",
                package.origin.display(),
                if known.is_empty() {
                    "none".to_string()
                } else {
                    known.join(", ")
                }
            )
        })?;
        push_set(
            &mut out,
            None,
            None,
            &named.set,
            &package.label(&named.file),
        );
    }
    Ok(out)
}

fn push_set(
    out: &mut Vec<ParameterAssignment>,
    scope: Option<String>,
    prefix: Option<&str>,
    set: &ssp::ParameterSet,
    file: &str,
) {
    for p in &set.parameters {
        let name = prefix
            .and_then(|pre| p.name.strip_prefix(pre))
            .unwrap_or(&p.name);
        out.push(ParameterAssignment {
            scope: scope.clone(),
            name: name.to_string(),
            value: AssignedValue::Typed(p.value.clone()),
            origin: file.to_string(),
        });
    }
}

/// Parses `--param NAME=value`: a bare variable name for a single FMU (whose loader scopes
/// it), `instance.variable` in a system.
pub fn parse_param_argument(text: &str) -> Result<ParameterAssignment, String> {
    let (name, value) = text
        .split_once('=')
        .ok_or_else(|| format!("--param `{text}`: expected NAME=value"))?;
    let name = name.trim();
    if name.is_empty() {
        return Err(format!("--param `{text}`: the name is empty"));
    }
    Ok(ParameterAssignment {
        scope: None,
        name: name.to_string(),
        value: AssignedValue::Text(value.to_string()),
        origin: "--param".into(),
    })
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum Node {
    Out(VarRef),
    In(VarRef),
}

/// The Gauss-Seidel exchange order: a topological order of the graph whose nodes are the
/// outputs and the connected inputs, with an edge from each output to the inputs it drives
/// and from each connected input to the outputs of the same component that depend on it
/// directly. Nodes that become ready together are batched per component, then batches are
/// merged where the order allows, so most slaves see one get and one set per type.
///
/// When no node is ready but some are left, they lie on algebraic loops: one Real input of
/// a loop is torn (made ready, its connection recorded in [`Schedule::torn`]) and the
/// order goes on. A system without loops never reaches that branch, so its order is the
/// one it always had.
fn schedule(
    file: &str,
    components: &[ComponentSpec],
    links: &[Link],
) -> Result<Schedule, SystemError> {
    let mut nodes: Vec<Node> = Vec::new();
    for (ci, c) in components.iter().enumerate() {
        for (vi, v) in c.model.variables.iter().enumerate() {
            let r = VarRef {
                component: ci,
                variable: vi,
            };
            if v.causality == Causality::Output && v.var_type.carrier().is_some() {
                nodes.push(Node::Out(r));
            }
        }
    }
    nodes.extend(links.iter().map(|l| Node::In(l.to)));
    let index = |n: Node| nodes.iter().position(|m| *m == n);
    let mut successors: Vec<Vec<usize>> = vec![Vec::new(); nodes.len()];
    for link in links {
        if let (Some(a), Some(b)) = (index(Node::Out(link.from)), index(Node::In(link.to))) {
            successors[a].push(b);
        }
    }
    for (ni, node) in nodes.iter().enumerate() {
        if let Node::In(input) = node {
            let model = &components[input.component].model;
            for (mi, m) in nodes.iter().enumerate() {
                if let Node::Out(output) = m {
                    if output.component == input.component
                        && model.depends_on(output.variable, input.variable)
                    {
                        successors[ni].push(mi);
                    }
                }
            }
        }
    }

    let mut in_degree = vec![0usize; nodes.len()];
    for list in &successors {
        for &s in list {
            in_degree[s] += 1;
        }
    }
    let mut position = vec![usize::MAX; nodes.len()];
    let mut ops: Vec<(Node, Vec<usize>)> = Vec::new();
    let mut ready: Vec<usize> = (0..nodes.len()).filter(|&n| in_degree[n] == 0).collect();
    let mut loops = Vec::new();
    let mut torn = Vec::new();
    let names = |cycle: &[usize]| -> Vec<String> {
        cycle
            .iter()
            .map(|&n| match nodes[n] {
                Node::Out(r) | Node::In(r) => name_of(components, r),
            })
            .collect()
    };
    loop {
        if ready.is_empty() {
            let Some(stuck) = (0..nodes.len()).find(|&n| position[n] == usize::MAX) else {
                break;
            };
            let cycle = find_loop(stuck, &successors, &position);
            // The first Real input along the loop, in the loop's own order, so the choice
            // does not depend on where the search started more than the loop does.
            let tear = cycle.iter().copied().find(|&n| match nodes[n] {
                Node::In(r) => var(components, r).var_type.carrier() == Some(Carrier::Real),
                Node::Out(_) => false,
            });
            let Some(tear) = tear else {
                return Err(SystemError::DiscreteLoop {
                    file: file.to_string(),
                    variables: names(&cycle),
                });
            };
            loops.push(names(&cycle));
            if let Node::In(input) = nodes[tear] {
                torn.extend(links.iter().copied().filter(|l| l.to == input));
            }
            // Its source is read after it is set: the edge no longer orders them.
            for (p, list) in successors.iter().enumerate() {
                if position[p] == usize::MAX && list.contains(&tear) {
                    in_degree[tear] -= list.iter().filter(|&&s| s == tear).count();
                }
            }
            ready.push(tear);
            continue;
        }
        ready.sort_by_key(|&n| nodes[n]);
        let mut next = Vec::new();
        // Gets before sets within a round: both orders are valid, this one reads as
        // docs/semantics.md, "Coupling algorithms", describes it.
        let round_first = ops.len();
        for want_out in [true, false] {
            for &n in &ready {
                let key = nodes[n];
                if matches!(key, Node::Out(_)) != want_out {
                    continue;
                }
                let existing = (round_first..ops.len()).find(|&p| same_batch(ops[p].0, key));
                let slot = existing.unwrap_or_else(|| {
                    ops.push((key, Vec::new()));
                    ops.len() - 1
                });
                ops[slot].1.push(n);
                position[n] = slot;
            }
        }
        for &n in &ready {
            for &s in &successors[n] {
                // Only a torn input is placed before its predecessor.
                if position[s] != usize::MAX {
                    continue;
                }
                in_degree[s] -= 1;
                if in_degree[s] == 0 {
                    next.push(s);
                }
            }
        }
        ready = next;
    }
    // A torn input keeps its edge from its source here: that edge points backwards, so
    // the source's batch is never moved, which can only cost a merge.
    merge_batches(&mut ops, &mut position, &successors);
    let exchanges = ops
        .into_iter()
        .filter(|(_, members)| !members.is_empty())
        .map(|(key, members)| {
            let mut vars: Vec<usize> = members
                .iter()
                .map(|&m| match nodes[m] {
                    Node::Out(r) | Node::In(r) => r.variable,
                })
                .collect();
            vars.sort_unstable();
            match key {
                Node::Out(r) => Exchange::Get {
                    component: r.component,
                    outputs: vars,
                },
                Node::In(r) => Exchange::Set {
                    component: r.component,
                    inputs: vars,
                },
            }
        })
        .collect();
    Ok(Schedule {
        exchanges,
        loops,
        torn,
    })
}

/// What [`schedule`] lays out.
struct Schedule {
    exchanges: Vec<Exchange>,
    /// Each loop found, as the variables along it.
    loops: Vec<Vec<String>>,
    /// The torn connections, one per loop.
    torn: Vec<Link>,
}

/// Whether two nodes belong in one call: same component, same direction.
fn same_batch(a: Node, b: Node) -> bool {
    match (a, b) {
        (Node::Out(x), Node::Out(y)) | (Node::In(x), Node::In(y)) => x.component == y.component,
        _ => false,
    }
}

/// Moves a batch into a later batch of the same component and direction when every node
/// that must come after it still does, so a slave is called fewer times per step.
fn merge_batches(
    ops: &mut [(Node, Vec<usize>)],
    position: &mut [usize],
    successors: &[Vec<usize>],
) {
    let mut changed = true;
    while changed {
        changed = false;
        for p in 0..ops.len() {
            if ops[p].1.is_empty() {
                continue;
            }
            let later = (p + 1..ops.len())
                .rev()
                .find(|&q| !ops[q].1.is_empty() && same_batch(ops[q].0, ops[p].0));
            let Some(q) = later else { continue };
            let allowed = ops[p]
                .1
                .iter()
                .all(|&n| successors[n].iter().all(|&s| position[s] > q));
            if allowed {
                let moved = std::mem::take(&mut ops[p].1);
                for &n in &moved {
                    position[n] = q;
                }
                ops[q].1.extend(moved);
                changed = true;
            }
        }
    }
}

/// A cycle among the unscheduled nodes, in edge order, its first node repeated at the end.
fn find_loop(start: usize, successors: &[Vec<usize>], position: &[usize]) -> Vec<usize> {
    // Every unscheduled node keeps an unscheduled predecessor (that is why it was never
    // ready), so walking backwards through them must come back to a node already seen.
    let stuck = |n: usize| position[n] == usize::MAX;
    let mut path = vec![start];
    loop {
        let current = path[path.len() - 1];
        let previous =
            (0..successors.len()).find(|&p| stuck(p) && successors[p].contains(&current));
        let Some(previous) = previous else {
            return path;
        };
        if let Some(at) = path.iter().position(|&n| n == previous) {
            let mut cycle: Vec<usize> = path[at..].iter().rev().copied().collect();
            cycle.push(cycle[0]);
            return cycle;
        }
        path.push(previous);
    }
}
