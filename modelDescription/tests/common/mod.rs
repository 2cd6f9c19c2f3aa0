//! A table shaped like our controller FMU: inputs, feedthrough and non-feedthrough outputs,
//! parameters of each base type, a calculated parameter and units.

#![allow(dead_code)]

use model_description::table::*;

pub const fn real(
    name: &'static str,
    value_reference: u32,
    causality: Causality,
    variability: Variability,
    unit: Option<&'static str>,
    start: Option<f64>,
) -> VariableDef {
    VariableDef {
        name,
        value_reference,
        description: "",
        causality,
        variability,
        initial: None,
        variable_type: VariableType::Real {
            unit,
            start,
            min: None,
            max: None,
        },
        depends_on: &[],
    }
}

pub static VARIABLES: [VariableDef; 9] = [
    VariableDef {
        description: "measured joint angle 1",
        ..real(
            "q1",
            0,
            Causality::Input,
            Variability::Continuous,
            Some("rad"),
            Some(0.5),
        )
    },
    real(
        "dq1",
        1,
        Causality::Input,
        Variability::Continuous,
        Some("rad/s"),
        Some(0.0),
    ),
    VariableDef {
        description: "commanded torque \"tau\" on joint 1 & <friends>",
        depends_on: &[1, 0],
        ..real(
            "tau1",
            2,
            Causality::Output,
            Variability::Continuous,
            Some("N.m"),
            None,
        )
    },
    VariableDef {
        depends_on: &[],
        ..real(
            "qd1",
            3,
            Causality::Output,
            Variability::Continuous,
            Some("rad"),
            None,
        )
    },
    VariableDef {
        variable_type: VariableType::Real {
            unit: None,
            start: Some(5.0),
            min: Some(0.0),
            max: Some(f64::INFINITY),
        },
        ..real(
            "k2",
            4,
            Causality::Parameter,
            Variability::Fixed,
            None,
            None,
        )
    },
    VariableDef {
        variable_type: VariableType::Real {
            unit: None,
            start: Some(1e-3),
            min: Some(f64::NEG_INFINITY),
            max: None,
        },
        ..real(
            "delta",
            5,
            Causality::Parameter,
            Variability::Tunable,
            None,
            None,
        )
    },
    VariableDef {
        name: "variant",
        value_reference: 0,
        description: "control law",
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        initial: None,
        variable_type: VariableType::Integer {
            start: Some(2),
            min: Some(1),
            max: Some(4),
        },
        depends_on: &[],
    },
    VariableDef {
        name: "limit_active",
        value_reference: 0,
        description: "",
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        initial: None,
        variable_type: VariableType::Boolean { start: Some(false) },
        depends_on: &[],
    },
    real(
        "detQ1",
        6,
        Causality::CalculatedParameter,
        Variability::Fixed,
        None,
        None,
    ),
];

pub static UNITS: [UnitDef; 4] = [
    UnitDef {
        name: "rad",
        kg: 0,
        m: 0,
        s: 0,
        rad: 1,
    },
    UnitDef {
        name: "rad/s",
        kg: 0,
        m: 0,
        s: -1,
        rad: 1,
    },
    UnitDef {
        name: "N.m",
        kg: 1,
        m: 2,
        s: -2,
        rad: 0,
    },
    UnitDef {
        name: "unused",
        kg: 0,
        m: 1,
        s: 0,
        rad: 0,
    },
];

pub static LOG_CATEGORIES: [LogCategoryDef; 2] = [
    LogCategoryDef {
        name: "logStatusError",
        description: "errors",
    },
    LogCategoryDef {
        name: "logEvents",
        description: "",
    },
];

pub const CAPABILITIES: CoSimulationCapabilities = CoSimulationCapabilities {
    can_handle_variable_communication_step_size: true,
    can_get_and_set_fmu_state: true,
    can_serialize_fmu_state: false,
    can_interpolate_inputs: false,
    max_output_derivative_order: 0,
    provides_directional_derivative: false,
    model_exchange: None,
};

pub static TABLE: ModelTable = ModelTable {
    model_name: "BacksteppingSMC",
    model_identifier: "BacksteppingSMC",
    description: "test controller",
    version: "0.1.0",
    variables: &VARIABLES,
    units: &UNITS,
    log_categories: &LOG_CATEGORIES,
    default_experiment: Some(DefaultExperimentDef {
        start_time: 0.0,
        stop_time: 10.0,
        tolerance: Some(1e-8),
        step_size: 1e-3,
    }),
    capabilities: CAPABILITIES,
};

/// `TABLE` with other variables, leaked so it can be `'static` like a real table.
pub fn table_with(variables: Vec<VariableDef>) -> ModelTable {
    ModelTable {
        variables: Box::leak(variables.into_boxed_slice()),
        ..TABLE
    }
}
