//! A table that offers Model Exchange: the ModelExchange element of both versions, the
//! `derivative` attributes, ModelStructure's derivatives in state order, the states and
//! derivatives among the initial unknowns, and the tables that are refused.

// Helpers outside #[test] functions are test code too (clippy.toml only covers the latter).
#![allow(clippy::unwrap_used, clippy::panic)]

use model_description::fmi3::ModelDescription3;
use model_description::table::*;
use model_description::{DescriptionError, ModelDescription};

static VARIABLES: [VariableDef; 5] = [
    VariableDef::real_input("u", 0, None, 0.0, "input"),
    VariableDef::real_output("x", 1, None, &[], "a state"),
    VariableDef::real_output("v", 2, None, &[], "another state"),
    VariableDef::real_parameter("k", 3, None, 1.0, "a parameter"),
    VariableDef::real_derivative("der(v)", 5, None, "dv/dt"),
];

// der(x) comes before der(v) in the table, listed after: the state order is the table's
// ModelExchangeDef, not the variables'.
static WITH_DER_X: [VariableDef; 6] = [
    VariableDef::real_derivative("der(x)", 4, None, "dx/dt"),
    VariableDef::real_input("u", 0, None, 0.0, "input"),
    VariableDef::real_output("x", 1, None, &[], "a state"),
    VariableDef::real_output("v", 2, None, &[], "another state"),
    VariableDef::real_parameter("k", 3, None, 1.0, "a parameter"),
    VariableDef::real_derivative("der(v)", 5, None, "dv/dt"),
];

static STATES: [ContinuousStateDef; 2] = [
    ContinuousStateDef {
        state: 1,
        derivative: 4,
    },
    ContinuousStateDef {
        state: 2,
        derivative: 5,
    },
];

const CAPS: CoSimulationCapabilities = CoSimulationCapabilities {
    can_handle_variable_communication_step_size: true,
    can_get_and_set_fmu_state: true,
    can_serialize_fmu_state: true,
    can_interpolate_inputs: false,
    max_output_derivative_order: 0,
    provides_directional_derivative: false,
    model_exchange: Some(ModelExchangeDef { states: &STATES }),
};

fn table(variables: &'static [VariableDef], capabilities: CoSimulationCapabilities) -> ModelTable {
    ModelTable {
        model_name: "Osc",
        model_identifier: "Osc",
        description: "",
        version: "1",
        variables,
        units: &[],
        log_categories: &[],
        default_experiment: None,
        capabilities,
    }
}

#[test]
fn fmi2_writes_the_element_the_derivative_attributes_and_the_structure() {
    let md = ModelDescription::from_table(&table(&WITH_DER_X, CAPS)).unwrap();
    let xml = md.to_xml().unwrap();
    let me = md.model_exchange.as_ref().unwrap();
    assert_eq!(me.model_identifier, "Osc");
    assert!(me.completed_integrator_step_not_needed && me.can_get_and_set_fmu_state);
    assert!(
        xml.contains("<ModelExchange modelIdentifier=\"Osc\""),
        "{xml}"
    );
    assert!(xml.find("<ModelExchange").unwrap() < xml.find("<CoSimulation").unwrap());
    // der(x) (index 1) is the derivative of x (index 3), der(v) (6) of v (4).
    assert!(xml.contains("<Real derivative=\"3\"/>"), "{xml}");
    assert!(xml.contains("<Real derivative=\"4\"/>"), "{xml}");
    let s = &md.model_structure;
    assert_eq!(
        s.derivatives.iter().map(|u| u.index).collect::<Vec<_>>(),
        [1, 6]
    );
    assert_eq!(
        s.initial_unknowns
            .iter()
            .map(|u| u.index)
            .collect::<Vec<_>>(),
        [1, 3, 4, 6]
    );
    let read = ModelDescription::from_xml(&xml).unwrap();
    assert_eq!(read, md);
    read.validate().unwrap();
}

#[test]
fn fmi3_writes_the_element_the_derivative_attributes_and_the_structure() {
    let md = ModelDescription3::from_table(&table(&WITH_DER_X, CAPS)).unwrap();
    let xml = md.to_xml().unwrap();
    assert!(
        xml.contains("needsCompletedIntegratorStep=\"false\""),
        "{xml}"
    );
    assert!(xml.contains("canGetAndSetFMUState=\"true\""), "{xml}");
    assert!(xml.find("<ModelExchange").unwrap() < xml.find("<CoSimulation").unwrap());
    let s = &md.model_structure;
    let vrs = |u: &[model_description::fmi3::Unknown3]| {
        u.iter().map(|u| u.value_reference).collect::<Vec<_>>()
    };
    assert_eq!(vrs(&s.continuous_state_derivatives), [4, 5]);
    assert_eq!(vrs(&s.initial_unknowns), [4, 1, 2, 5]);
    assert!(xml.contains("derivative=\"1\""), "{xml}");
    assert!(xml.contains("derivative=\"2\""), "{xml}");
    assert_eq!(ModelDescription3::from_xml(&xml).unwrap(), md);
}

#[test]
fn a_table_without_model_exchange_writes_none_of_it() {
    let caps = CoSimulationCapabilities {
        model_exchange: None,
        ..CAPS
    };
    let md = ModelDescription::from_table(&table(&WITH_DER_X, caps)).unwrap();
    assert!(md.model_exchange.is_none() && md.model_structure.derivatives.is_empty());
    let xml = md.to_xml().unwrap();
    assert!(
        !xml.contains("derivative=") && !xml.contains("ModelExchange"),
        "{xml}"
    );
    let md3 = ModelDescription3::from_table(&table(&WITH_DER_X, caps)).unwrap();
    assert!(md3.model_exchange.is_none());
}

#[test]
fn states_that_are_not_continuous_reals_of_the_table_are_refused() {
    // der(x) (4) missing from the variables.
    let e = ModelDescription::from_table(&table(&VARIABLES, CAPS)).unwrap_err();
    assert!(
        matches!(
            e,
            DescriptionError::BadContinuousState {
                value_reference: 1,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("(4) is no Real variable"), "{e}");
    // A parameter as a state.
    static FIXED: [ContinuousStateDef; 1] = [ContinuousStateDef {
        state: 3,
        derivative: 5,
    }];
    let caps = CoSimulationCapabilities {
        model_exchange: Some(ModelExchangeDef { states: &FIXED }),
        ..CAPS
    };
    let e = ModelDescription3::from_table(&table(&VARIABLES, caps)).unwrap_err();
    assert!(e.to_string().contains("\"k\" is not continuous"), "{e}");
    // An input as a derivative.
    static INPUT: [ContinuousStateDef; 1] = [ContinuousStateDef {
        state: 1,
        derivative: 0,
    }];
    let caps = CoSimulationCapabilities {
        model_exchange: Some(ModelExchangeDef { states: &INPUT }),
        ..CAPS
    };
    let e = ModelDescription::from_table(&table(&VARIABLES, caps)).unwrap_err();
    assert!(e.to_string().contains("not an input or parameter"), "{e}");
    // One variable twice.
    static TWICE: [ContinuousStateDef; 2] = [
        ContinuousStateDef {
            state: 1,
            derivative: 5,
        },
        ContinuousStateDef {
            state: 2,
            derivative: 5,
        },
    ];
    let caps = CoSimulationCapabilities {
        model_exchange: Some(ModelExchangeDef { states: &TWICE }),
        ..CAPS
    };
    let e = ModelDescription::from_table(&table(&VARIABLES, caps)).unwrap_err();
    assert!(e.to_string().contains("named twice"), "{e}");
}
