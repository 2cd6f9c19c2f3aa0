//! Every check `System::resolve` makes, each naming the file, the component and the variable.

// Test helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::*;
use master::ssp::{Connection, Connector, ConnectorKind, ConnectorType};
use master::system::{AssignedValue, ParameterAssignment, System, SystemError, Value};

fn connect(a: &str, b: &str) -> Connection {
    let (ea, ca) = a.split_once('.').unwrap();
    let (eb, cb) = b.split_once('.').unwrap();
    Connection {
        start_element: Some(ea.into()),
        start_connector: ca.into(),
        end_element: Some(eb.into()),
        end_connector: cb.into(),
    }
}

fn resolve(connections: &[Connection], params: &[(&str, &str)]) -> Result<System, SystemError> {
    let params: Vec<ParameterAssignment> = params
        .iter()
        .map(|(n, v)| ParameterAssignment {
            scope: None,
            name: n.to_string(),
            value: AssignedValue::Text(v.to_string()),
            origin: "--param".into(),
        })
        .collect();
    System::resolve(
        "sys.ssd",
        vec![spec("src", source_model()), spec("g", gain_model())],
        connections,
        &params,
    )
}

fn message(r: Result<System, SystemError>) -> String {
    r.unwrap_err().to_string()
}

#[test]
fn connections_must_name_existing_components_and_variables() {
    let m = message(resolve(&[connect("nope.y", "g.u")], &[]));
    assert!(m.contains("sys.ssd") && m.contains("`nope`"), "{m}");
    let m = message(resolve(&[connect("src.z", "g.u")], &[]));
    assert!(
        m.contains("sys.ssd") && m.contains("`src`") && m.contains("`z`"),
        "{m}"
    );
}

#[test]
fn connections_run_from_an_output_to_an_input() {
    let m = message(resolve(&[connect("g.u", "src.y")], &[]));
    assert!(m.contains("g.u is input, expected output"), "{m}");
    let m = message(resolve(&[connect("src.y", "g.k")], &[]));
    assert!(m.contains("g.k is parameter, expected input"), "{m}");
}

#[test]
fn types_must_match() {
    let mut g = gain_model();
    g.variables[0].var_type = master::system::VarType::Boolean;
    let err = System::resolve(
        "sys.ssd",
        vec![spec("src", source_model()), spec("g", g)],
        &[connect("src.y", "g.u")],
        &[],
    )
    .unwrap_err();
    assert!(matches!(err, SystemError::TypeMismatch { .. }), "{err}");
    assert!(err.to_string().contains("src.y -> g.u"), "{err}");
}

#[test]
fn one_input_has_one_source() {
    let two = System::resolve(
        "sys.ssd",
        vec![
            spec("src", source_model()),
            spec("s2", source_model()),
            spec("g", gain_model()),
        ],
        &[connect("src.y", "g.u"), connect("s2.y", "g.u")],
        &[],
    );
    let m = message(two);
    assert!(m.contains("g.u is driven by both src.y and s2.y"), "{m}");
}

#[test]
fn an_unconnected_input_needs_a_start_value() {
    let mut g = gain_model();
    g.variables[0].start = None;
    let m = message(System::resolve("sys.ssd", vec![spec("g", g)], &[], &[]));
    assert!(
        m.contains("sys.ssd") && m.contains("g.u") && m.contains("no start value"),
        "{m}"
    );
    // With a start value it is fine.
    assert!(System::resolve("sys.ssd", vec![spec("g", gain_model())], &[], &[]).is_ok());
}

#[test]
fn connections_to_the_system_itself_are_unsupported() {
    let c = Connection {
        start_element: None,
        start_connector: "in".into(),
        end_element: Some("g".into()),
        end_connector: "u".into(),
    };
    let err = resolve(&[c], &[]).unwrap_err();
    assert!(
        matches!(err, SystemError::Unsupported { .. })
            && err.to_string().contains("system's own connectors"),
        "{err}"
    );
}

#[test]
fn differing_units_are_a_warning() {
    let mut src = source_model();
    src.variables[0].unit = Some("rad".into());
    let mut g = gain_model();
    g.variables[0].unit = Some("deg".into());
    let system = System::resolve(
        "sys.ssd",
        vec![spec("src", src), spec("g", g)],
        &[connect("src.y", "g.u")],
        &[],
    )
    .unwrap();
    assert_eq!(system.warnings.len(), 1);
    assert!(
        system.warnings[0].contains("src.y -> g.u") && system.warnings[0].contains("rad -> deg"),
        "{:?}",
        system.warnings
    );
}

#[test]
fn parameters_must_exist_and_be_parameters_with_valid_values() {
    let m = message(resolve(&[], &[("ghost.k", "1")]));
    assert!(m.contains("--param") && m.contains("ghost"), "{m}");
    let m = message(resolve(&[], &[("g.kk", "1")]));
    assert!(
        m.contains("--param") && m.contains("g.kk") && m.contains("no such variable"),
        "{m}"
    );
    let m = message(resolve(&[], &[("src.y", "1")]));
    assert!(
        m.contains("src.y") && m.contains("not a parameter or an input"),
        "{m}"
    );
    // An unconnected input's start value may be set, as FMPy's start_values does; a
    // connected one gets its value from the connection.
    let s = resolve(&[], &[("g.u", "2")]).unwrap();
    let g = &s.components[1];
    let u = g.model.variable_index("u").unwrap();
    assert_eq!(g.parameters, [(u, Value::Real(2.0))]);
    let m = message(resolve(&[connect("src.y", "g.u")], &[("g.u", "1")]));
    assert!(m.contains("g.u") && m.contains("connected to src.y"), "{m}");
    let m = message(resolve(&[], &[("g.k", "fast")]));
    assert!(m.contains("g.k") && m.contains("`fast`"), "{m}");
    // The last assignment wins.
    let s = resolve(&[], &[("g.k", "1"), ("g.k", "4")]).unwrap();
    assert_eq!(
        s.components[1].parameters,
        [(2, master::system::Value::Real(4.0))]
    );
}

#[test]
fn ssd_connectors_must_match_the_model() {
    let mut g = spec("g", gain_model());
    g.connectors = vec![Connector {
        name: "u".into(),
        kind: ConnectorKind::Output,
        connector_type: None,
    }];
    let m = message(System::resolve("sys.ssd", vec![g.clone()], &[], &[]));
    assert!(
        m.contains("connector g.u") && m.contains("declared output"),
        "{m}"
    );
    g.connectors = vec![Connector {
        name: "u".into(),
        kind: ConnectorKind::Input,
        connector_type: Some(ConnectorType::Integer),
    }];
    let m = message(System::resolve("sys.ssd", vec![g.clone()], &[], &[]));
    assert!(m.contains("declared Integer"), "{m}");
    g.connectors = vec![Connector {
        name: "w".into(),
        kind: ConnectorKind::Input,
        connector_type: None,
    }];
    assert!(message(System::resolve("sys.ssd", vec![g], &[], &[])).contains("connector g.w"));
}

#[test]
fn component_names_are_unique() {
    let m = message(System::resolve(
        "sys.ssd",
        vec![spec("g", gain_model()), spec("g", gain_model())],
        &[],
        &[],
    ));
    assert!(m.contains("`g`"), "{m}");
}
