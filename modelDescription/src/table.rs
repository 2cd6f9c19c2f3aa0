//! The variable table a model is written from: one `static` per model that the model code,
//! the export layer and the generated `modelDescription.xml` all read, so they cannot drift.

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
    Independent,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

/// The type of a variable with its type-specific attributes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum VariableType {
    Real {
        unit: Option<&'static str>,
        start: Option<f64>,
        min: Option<f64>,
        max: Option<f64>,
    },
    Integer {
        start: Option<i32>,
        min: Option<i32>,
        max: Option<i32>,
    },
    Boolean {
        start: Option<bool>,
    },
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VariableDef {
    pub name: &'static str,
    pub value_reference: u32,
    pub description: &'static str,
    pub causality: Causality,
    pub variability: Variability,
    /// `None` leaves the attribute out (the standard's default for the causality applies).
    pub initial: Option<Initial>,
    pub variable_type: VariableType,
    /// For outputs: the value references of the inputs this output depends on directly
    /// (written as ModelStructure dependencies; empty means it depends on no input).
    pub depends_on: &'static [u32],
}

/// A unit with its exponents of the SI base units, in the order of the `BaseUnit` element.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UnitDef {
    pub name: &'static str,
    pub kg: i32,
    pub m: i32,
    pub s: i32,
    pub rad: i32,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DefaultExperimentDef {
    pub start_time: f64,
    pub stop_time: f64,
    pub tolerance: Option<f64>,
    pub step_size: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LogCategoryDef {
    pub name: &'static str,
    pub description: &'static str,
}

/// The capability flags the export layer implements: Co-Simulation's, and whether the model
/// is offered for Model Exchange as well.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CoSimulationCapabilities {
    pub can_handle_variable_communication_step_size: bool,
    pub can_get_and_set_fmu_state: bool,
    pub can_serialize_fmu_state: bool,
    pub can_interpolate_inputs: bool,
    pub max_output_derivative_order: u32,
    pub provides_directional_derivative: bool,
    /// `Some` when the FMU also implements Model Exchange (a `<ModelExchange>` element beside
    /// `<CoSimulation>`, same model identifier). Kept with the capabilities, which every table
    /// takes from one shared constant, so that tables of Co-Simulation-only models need not
    /// mention it.
    pub model_exchange: Option<ModelExchangeDef>,
}

/// What Model Exchange needs beyond the variables: which variables are the continuous
/// states, in the order of the state vector the FMI calls pass, and which variable is each
/// one's time derivative. Both are ordinary Real variables of the table (the states usually
/// outputs, the derivatives locals).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ModelExchangeDef {
    pub states: &'static [ContinuousStateDef],
}

/// One continuous state and its derivative, by value reference.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ContinuousStateDef {
    pub state: u32,
    pub derivative: u32,
}

impl ModelExchangeDef {
    /// The state whose derivative `value_reference` is, if it is one.
    pub fn state_of(&self, value_reference: u32) -> Option<u32> {
        self.states
            .iter()
            .find(|s| s.derivative == value_reference)
            .map(|s| s.state)
    }

    /// Whether `value_reference` is one of the continuous states.
    pub fn is_state(&self, value_reference: u32) -> bool {
        self.states.iter().any(|s| s.state == value_reference)
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelTable {
    pub model_name: &'static str,
    pub model_identifier: &'static str,
    pub description: &'static str,
    pub version: &'static str,
    pub variables: &'static [VariableDef],
    pub units: &'static [UnitDef],
    pub log_categories: &'static [LogCategoryDef],
    pub default_experiment: Option<DefaultExperimentDef>,
    pub capabilities: CoSimulationCapabilities,
}

impl ModelTable {
    /// The Model Exchange part, if the model offers Model Exchange.
    pub fn model_exchange(&self) -> Option<&ModelExchangeDef> {
        self.capabilities.model_exchange.as_ref()
    }

    /// The number of continuous states (0 without Model Exchange).
    pub fn continuous_state_count(&self) -> usize {
        self.model_exchange().map_or(0, |me| me.states.len())
    }

    pub fn variable(&self, value_reference: u32) -> Option<&'static VariableDef> {
        self.variables
            .iter()
            .find(|v| v.value_reference == value_reference)
    }

    pub fn variable_by_name(&self, name: &str) -> Option<&'static VariableDef> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// The value reference of `time`, the independent variable an FMI 3.0 description must
    /// declare (and the FMI 3.0 layer serves): one past the table's largest, so that it is
    /// unique among all variables, as FMI 3.0 value references must be whatever their type.
    /// It follows from the table, like the GUID, so description and binary agree on it.
    pub fn time_value_reference(&self) -> u32 {
        self.variables
            .iter()
            .map(|v| v.value_reference.saturating_add(1))
            .max()
            .unwrap_or(0)
    }
}

impl ModelTable {
    /// The GUID written into `modelDescription.xml` and checked by `fmi2Instantiate`.
    ///
    /// A 128-bit FNV-1a hash of the table's full `Debug` rendering: any change to a name, a
    /// value reference, a start value or a flag gives a new GUID, and the same table always
    /// gives the same one, so two builds of the same source produce the same description.
    pub fn guid(&self) -> String {
        const OFFSET: u128 = 0x6c62272e07bb014262b821756295c58d;
        const PRIME: u128 = 0x0000000001000000000000000000013B;
        let text = format!("{self:?}");
        let hash = text
            .bytes()
            .fold(OFFSET, |h, b| (h ^ u128::from(b)).wrapping_mul(PRIME));
        let hex = format!("{hash:032x}");
        format!(
            "{{{}-{}-{}-{}-{}}}",
            &hex[0..8],
            &hex[8..12],
            &hex[12..16],
            &hex[16..20],
            &hex[20..32]
        )
    }
}

/// The kinds of variable our FMUs declare, so that each table lists names, value references,
/// units and descriptions, and the FMI attributes that go with each kind are written once.
impl VariableDef {
    /// A Real input (continuous, no `initial`, as the standard requires for inputs).
    pub const fn real_input(
        name: &'static str,
        value_reference: u32,
        unit: Option<&'static str>,
        start: f64,
        description: &'static str,
    ) -> VariableDef {
        VariableDef {
            name,
            value_reference,
            description,
            causality: Causality::Input,
            variability: Variability::Continuous,
            initial: None,
            variable_type: VariableType::Real {
                unit,
                start: Some(start),
                min: None,
                max: None,
            },
            depends_on: &[],
        }
    }

    /// A Real output calculated by the model (in initialization mode too), depending directly
    /// on the inputs `depends_on`.
    pub const fn real_output(
        name: &'static str,
        value_reference: u32,
        unit: Option<&'static str>,
        depends_on: &'static [u32],
        description: &'static str,
    ) -> VariableDef {
        VariableDef {
            name,
            value_reference,
            description,
            causality: Causality::Output,
            variability: Variability::Continuous,
            initial: Some(Initial::Calculated),
            variable_type: VariableType::Real {
                unit,
                start: None,
                min: None,
                max: None,
            },
            depends_on,
        }
    }

    /// The time derivative of a continuous state (Model Exchange): a continuous local the
    /// model calculates, in initialization mode too. Which state it belongs to is said by the
    /// table's [`ModelExchangeDef`].
    pub const fn real_derivative(
        name: &'static str,
        value_reference: u32,
        unit: Option<&'static str>,
        description: &'static str,
    ) -> VariableDef {
        VariableDef {
            name,
            value_reference,
            description,
            causality: Causality::Local,
            variability: Variability::Continuous,
            initial: Some(Initial::Calculated),
            variable_type: VariableType::Real {
                unit,
                start: None,
                min: None,
                max: None,
            },
            depends_on: &[],
        }
    }

    /// A fixed Real parameter with its start value.
    pub const fn real_parameter(
        name: &'static str,
        value_reference: u32,
        unit: Option<&'static str>,
        start: f64,
        description: &'static str,
    ) -> VariableDef {
        VariableDef {
            name,
            value_reference,
            description,
            causality: Causality::Parameter,
            variability: Variability::Fixed,
            initial: Some(Initial::Exact),
            variable_type: VariableType::Real {
                unit,
                start: Some(start),
                min: None,
                max: None,
            },
            depends_on: &[],
        }
    }

    /// A fixed Integer parameter with its start value and optional bounds.
    pub const fn integer_parameter(
        name: &'static str,
        value_reference: u32,
        start: i32,
        min: Option<i32>,
        max: Option<i32>,
        description: &'static str,
    ) -> VariableDef {
        VariableDef {
            name,
            value_reference,
            description,
            causality: Causality::Parameter,
            variability: Variability::Fixed,
            initial: Some(Initial::Exact),
            variable_type: VariableType::Integer {
                start: Some(start),
                min,
                max,
            },
            depends_on: &[],
        }
    }
}
