//! Reading descriptions written by other tools: lenient about what the master does not use,
//! strict (with the variable's name in the message) about what it does.

// Helpers outside #[test] functions are test code too (clippy.toml only covers the latter).
#![allow(clippy::unwrap_used, clippy::panic)]

use model_description::{
    BaseType, Causality, DependencyKind, DescriptionError, Initial, ModelDescription, ScalarType,
    SimpleTypeKind, Variability,
};

/// A bouncing ball as a Modelica tool would export it for CS and ME, with what such files
/// carry in the wild: a comment, SourceFiles, VendorAnnotations with foreign XML, Annotations
/// inside a variable, an Enumeration type, an alias, a derivative, 1/0 booleans and "inf".
const BOUNCING_BALL: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<!-- exported by SomeTool 2024 -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="BouncingBall"
  guid="{1AE5E10D-9521-4DE3-80B9-D0EAAA7D5AF1}"
  description="This model calculates the trajectory of a bouncing ball"
  author="someone"
  generationTool="SomeTool 2024"
  generationDateAndTime="2024-01-01T12:00:00Z"
  variableNamingConvention="structured"
  numberOfEventIndicators="1">
  <ModelExchange modelIdentifier="BouncingBall_me" canGetAndSetFMUstate="1">
    <SourceFiles><File name="model.c"/></SourceFiles>
  </ModelExchange>
  <CoSimulation modelIdentifier="BouncingBall" canHandleVariableCommunicationStepSize="1"
    canGetAndSetFMUstate="true" canSerializeFMUstate="0" maxOutputDerivativeOrder="1"
    someFutureFlag="true">
    <SourceFiles>
      <File name="model.c"/>
      <File name="cosimulation.c"/>
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/><DisplayUnit name="km/h" factor="0.2777777777777778"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="degC"><BaseUnit K="1" offset="273.15"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Modelica.SIunits.Height"><Real quantity="Height" unit="m"/></SimpleType>
    <SimpleType name="Mode" description="contact mode">
      <Enumeration>
        <Item name="flying" value="1" description="in the air"/>
        <Item name="rolling" value="2"/>
      </Enumeration>
    </SimpleType>
    <SimpleType name="Flag"><Boolean/></SimpleType>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Log events"/>
    <Category name="logStatusError"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="3" stepSize="1e-2"/>
  <VendorAnnotations>
    <Tool name="SomeTool"><Settings xmlns="urn:x"><Solver name="dassl"><Opt v="1"/></Solver></Settings></Tool>
  </VendorAnnotations>
  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="h" valueReference="1" description="Position of the ball" causality="output" initial="exact">
      <Real declaredType="Modelica.SIunits.Height" start="1" max="inf"/>
      <Annotations><Tool name="SomeTool"><Dialog group="Init"/></Tool></Annotations>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="der(h)" valueReference="2" description="Derivative of h">
      <Real unit="m/s" derivative="2"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="v" valueReference="3" causality="output" initial="exact">
      <Real unit="m/s" start="0" reinit="1" nominal="1E0"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="der(v)" valueReference="4">
      <Real unit="m/s2" derivative="4"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="g" valueReference="5" causality="parameter" variability="fixed">
      <Real unit="m/s2" start="-9.81" min="-INF"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="e" valueReference="6" causality="parameter" variability="tunable">
      <Real start="0.7" min="0.5" max="1"/>
    </ScalarVariable>
    <!-- index 8: an alias of h -->
    <ScalarVariable name="height" valueReference="1" causality="local">
      <Real declaredType="Modelica.SIunits.Height"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="mode" valueReference="0" causality="parameter" variability="fixed">
      <Enumeration declaredType="Mode" start="1"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="bounces" valueReference="1" variability="discrete" causality="output">
      <Integer/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="label" valueReference="0" causality="parameter" variability="fixed">
      <String start="ball &amp; floor"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="stuck" valueReference="0" variability="discrete" causality="output" canHandleMultipleSetPerTimeInstant="false">
      <Boolean declaredType="Flag"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="kick" valueReference="7" causality="input">
      <Real start="0"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2"/>
      <Unknown index="4" dependencies="13" dependenciesKind="dependent"/>
      <Unknown index="10" dependencies=""/>
      <Unknown index="12" dependencies="2 4" dependenciesKind="fixed discrete"/>
    </Outputs>
    <Derivatives>
      <Unknown index="3" dependencies="4"/>
      <Unknown index="5" dependencies=""/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="3" dependencies="4"/>
      <Unknown index="5"/>
      <Unknown index="10"/>
      <Unknown index="12"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"#;

fn ball() -> ModelDescription {
    ModelDescription::from_xml(BOUNCING_BALL).unwrap()
}

#[test]
fn a_foreign_cs_and_me_description_is_read() {
    let md = ball();
    assert_eq!(md.model_name, "BouncingBall");
    assert_eq!(
        md.generation_date_and_time.as_deref(),
        Some("2024-01-01T12:00:00Z")
    );
    assert_eq!(md.number_of_event_indicators, Some(1));
    assert_eq!(
        md.model_exchange.as_ref().unwrap().model_identifier,
        "BouncingBall_me"
    );
    assert!(
        md.model_exchange
            .as_ref()
            .unwrap()
            .can_get_and_set_fmu_state
    );
    let cs = md.co_simulation().unwrap();
    assert_eq!(cs.model_identifier, "BouncingBall");
    assert!(
        cs.can_handle_variable_communication_step_size,
        "\"1\" reads as true"
    );
    assert!(cs.can_get_and_set_fmu_state);
    assert!(!cs.can_serialize_fmu_state, "\"0\" reads as false");
    assert!(
        !cs.can_interpolate_inputs,
        "absent reads as the default false"
    );
    assert_eq!(cs.max_output_derivative_order, 1);
    assert_eq!(md.model_variables.len(), 13);
    assert_eq!(md.log_categories.len(), 2);
    assert_eq!(
        md.default_experiment.as_ref().unwrap().step_size,
        Some(0.01)
    );
    md.validate().unwrap_err(); // unit "s" of `time` is undeclared; see the test below
}

#[test]
fn validate_reports_the_undeclared_unit_of_the_foreign_description() {
    let err = ball().validate().unwrap_err();
    assert!(
        matches!(&err, DescriptionError::UndeclaredUnit { variable, unit } if variable == "time" && unit == "s"),
        "{err}"
    );
    let fixed = BOUNCING_BALL.replace(
        "<Unit name=\"m\">",
        "<Unit name=\"s\"><BaseUnit s=\"1\"/></Unit><Unit name=\"m\">",
    );
    ModelDescription::from_xml(&fixed)
        .unwrap()
        .validate()
        .unwrap();
}

#[test]
fn units_and_types_are_read() {
    let md = ball();
    let speed = &md.unit_definitions[1];
    assert_eq!(speed.name, "m/s");
    let base = speed.base_unit.as_ref().unwrap();
    assert_eq!(
        (base.m, base.s, base.kg, base.factor, base.offset),
        (1, -1, 0, 1.0, 0.0)
    );
    assert_eq!(speed.display_units[0].name, "km/h");
    assert_eq!(speed.display_units[0].factor, 0.2777777777777778);
    assert_eq!(
        md.unit_definitions[3].base_unit.as_ref().unwrap().offset,
        273.15
    );
    assert_eq!(md.type_definitions.len(), 3);
    let SimpleTypeKind::Enumeration(mode) = &md.type_definitions[1].kind else {
        panic!("Mode is not an Enumeration: {:?}", md.type_definitions[1]);
    };
    let items: Vec<(&str, i32)> = mode
        .items
        .iter()
        .map(|i| (i.name.as_str(), i.value))
        .collect();
    assert_eq!(items, vec![("flying", 1), ("rolling", 2)]);
    assert_eq!(mode.items[0].description.as_deref(), Some("in the air"));
    assert_eq!(md.type_definitions[2].kind, SimpleTypeKind::Boolean);
    let SimpleTypeKind::Real(height) = &md.type_definitions[0].kind else {
        panic!("Height is not Real");
    };
    assert_eq!(height.unit.as_deref(), Some("m"));
}

#[test]
fn variables_have_effective_defaults_and_typed_attributes() {
    let md = ball();
    let der_h = md.variable("der(h)").unwrap();
    assert_eq!(der_h.causality, None);
    assert_eq!(der_h.causality(), Causality::Local);
    assert_eq!(der_h.variability(), Variability::Continuous);
    assert_eq!(der_h.initial(), Some(Initial::Calculated));
    let ScalarType::Real(r) = &der_h.scalar_type else {
        panic!("der(h) is not Real")
    };
    assert_eq!(r.derivative, Some(2));

    let h = md.variable("h").unwrap();
    assert_eq!(h.initial(), Some(Initial::Exact));
    let ScalarType::Real(r) = &h.scalar_type else {
        panic!("h is not Real")
    };
    assert_eq!((r.start, r.max), (Some(1.0), Some(f64::INFINITY)));
    assert_eq!(r.declared_type.as_deref(), Some("Modelica.SIunits.Height"));

    let ScalarType::Real(v) = &md.variable("v").unwrap().scalar_type else {
        panic!()
    };
    assert_eq!((v.reinit, v.nominal), (Some(true), Some(1.0)));
    let ScalarType::Real(g) = &md.variable("g").unwrap().scalar_type else {
        panic!()
    };
    assert_eq!(g.min, Some(f64::NEG_INFINITY));

    assert_eq!(
        md.variable("kick").unwrap().initial(),
        None,
        "inputs have no initial"
    );
    assert_eq!(md.variable("g").unwrap().initial(), Some(Initial::Exact));

    let ScalarType::Enumeration(mode) = &md.variable("mode").unwrap().scalar_type else {
        panic!()
    };
    assert_eq!((mode.declared_type.as_str(), mode.start), ("Mode", Some(1)));
    let ScalarType::String(label) = &md.variable("label").unwrap().scalar_type else {
        panic!()
    };
    assert_eq!(label.start.as_deref(), Some("ball & floor"));
    let stuck = md.variable("stuck").unwrap();
    assert_eq!(stuck.can_handle_multiple_set_per_time_instant, Some(false));
    assert_eq!(stuck.scalar_type.declared_type(), Some("Flag"));
}

#[test]
fn indices_value_references_and_base_types_are_reported_together() {
    let md = ball();
    let rows: Vec<(u32, u32, BaseType, &str)> = md
        .variables_with_references()
        .map(|(i, vr, t, v)| (i, vr, t, v.name.as_str()))
        .collect();
    assert_eq!(rows[1], (2, 1, BaseType::Real, "h"));
    // The alias shares h's value reference; the Integer shares it too, in another space.
    assert_eq!(rows[7], (8, 1, BaseType::Real, "height"));
    assert_eq!(rows[8], (9, 0, BaseType::Enumeration, "mode"));
    assert_eq!(rows[9], (10, 1, BaseType::Integer, "bounces"));
    assert_eq!(md.variable_at(13).unwrap().name, "kick");
    assert!(md.variable_at(0).is_none() && md.variable_at(14).is_none());
}

#[test]
fn model_structure_keeps_absent_and_empty_dependencies_apart() {
    let md = ball();
    let deps: Vec<(u32, Option<Vec<u32>>)> = md
        .output_dependencies()
        .map(|(i, d)| (i, d.map(<[u32]>::to_vec)))
        .collect();
    assert_eq!(
        deps,
        vec![
            (2, None),
            (4, Some(vec![13])),
            (10, Some(vec![])),
            (12, Some(vec![2, 4]))
        ]
    );
    assert_eq!(
        md.model_structure.outputs[3].dependencies_kind,
        Some(vec![DependencyKind::Fixed, DependencyKind::Discrete])
    );
    assert_eq!(md.model_structure.derivatives.len(), 2);
    assert_eq!(md.model_structure.initial_unknowns[1].dependencies, None);
    // Absent = all knowns: h depends on the only input. Listed states are not inputs.
    assert_eq!(md.output_feedthrough(2), Some(vec![13]));
    assert_eq!(md.output_feedthrough(10), Some(vec![]));
    assert_eq!(md.output_feedthrough(12), Some(vec![]));
    assert_eq!(md.output_feedthrough(3), None, "index 3 is not an output");
}

#[test]
fn rewriting_a_foreign_description_keeps_its_data() {
    let md = ball();
    let text = md.to_xml().unwrap();
    let again = ModelDescription::from_xml(&text).unwrap();
    assert_eq!(again, md);
    // Every optional element is present here, so this checks the XSD sequence in full.
    let order = [
        "<ModelExchange ",
        "<CoSimulation ",
        "<UnitDefinitions>",
        "<TypeDefinitions>",
        "<LogCategories>",
        "<DefaultExperiment ",
        "<ModelVariables>",
        "<ModelStructure>",
        "<Outputs>",
        "<Derivatives>",
        "<InitialUnknowns>",
    ];
    let positions: Vec<usize> = order
        .iter()
        .map(|tag| text.find(tag).unwrap_or_else(|| panic!("{tag} missing")))
        .collect();
    assert!(
        positions.windows(2).all(|w| w[0] < w[1]),
        "{positions:?}\n{text}"
    );
    // What the master does not use is dropped, not copied half-understood.
    assert!(!text.contains("VendorAnnotations") && !text.contains("Annotations"));
}

#[test]
fn co_simulation_may_come_before_model_exchange() {
    let me = "<ModelExchange modelIdentifier=\"BouncingBall_me\" canGetAndSetFMUstate=\"1\">\n    <SourceFiles><File name=\"model.c\"/></SourceFiles>\n  </ModelExchange>";
    assert!(BOUNCING_BALL.contains(me));
    let swapped = BOUNCING_BALL
        .replace(me, "")
        .replace("<UnitDefinitions>", &format!("{me}\n<UnitDefinitions>"));
    let md = ModelDescription::from_xml(&swapped).unwrap();
    assert_eq!(
        md.model_exchange.unwrap().model_identifier,
        "BouncingBall_me"
    );
    assert_eq!(md.co_simulation.unwrap().model_identifier, "BouncingBall");
}

#[test]
fn a_byte_order_mark_is_accepted() {
    let md = ModelDescription::from_xml(&format!("\u{feff}{BOUNCING_BALL}")).unwrap();
    assert_eq!(md.model_name, "BouncingBall");
}

#[test]
fn from_path_reads_a_file_and_names_a_missing_one() {
    let dir = std::env::temp_dir().join(format!("md-read-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("modelDescription.xml");
    std::fs::write(&path, BOUNCING_BALL).unwrap();
    assert_eq!(ModelDescription::from_path(&path).unwrap(), ball());
    std::fs::write(&path, b"\xff\xfe<x/>").unwrap();
    assert!(matches!(
        ModelDescription::from_path(&path),
        Err(DescriptionError::NotUtf8 { .. })
    ));
    std::fs::remove_dir_all(&dir).unwrap();
    let err = ModelDescription::from_path(&path).unwrap_err();
    assert!(matches!(err, DescriptionError::Io { .. }));
    assert!(err.to_string().contains("modelDescription.xml"), "{err}");
}

// ---- strict about what the master uses ----

fn read_error(from: &str, to: &str) -> String {
    assert!(BOUNCING_BALL.contains(from), "{from}");
    let err = ModelDescription::from_xml(&BOUNCING_BALL.replacen(from, to, 1)).unwrap_err();
    assert!(matches!(err, DescriptionError::Read(_)), "{err:?}");
    err.to_string()
}

#[test]
fn a_variable_without_a_type_element_is_an_error_naming_it() {
    let msg = read_error("<Real start=\"0.7\" min=\"0.5\" max=\"1\"/>", "");
    assert!(
        msg.contains("\"e\"") && msg.contains("no type element"),
        "{msg}"
    );
}

#[test]
fn a_variable_with_two_type_elements_is_an_error_naming_it() {
    let msg = read_error(
        "<Real start=\"0.7\" min=\"0.5\" max=\"1\"/>",
        "<Real/><Integer/>",
    );
    assert!(
        msg.contains("\"e\"") && msg.contains("2 type elements"),
        "{msg}"
    );
}

#[test]
fn a_bad_number_is_an_error_naming_variable_attribute_and_value() {
    let msg = read_error("start=\"-9.81\"", "start=\"-9,81\"");
    assert!(
        msg.contains("\"g\"") && msg.contains("start=\"-9,81\"") && msg.contains("xs:double"),
        "{msg}"
    );
    let msg = read_error(
        "<Enumeration declaredType=\"Mode\" start=\"1\"/>",
        "<Enumeration declaredType=\"Mode\" start=\"1.5\"/>",
    );
    assert!(msg.contains("\"mode\"") && msg.contains("xs:int"), "{msg}");
    let msg = read_error("reinit=\"1\"", "reinit=\"yes\"");
    assert!(msg.contains("\"v\"") && msg.contains("xs:boolean"), "{msg}");
}

#[test]
fn a_missing_or_bad_value_reference_is_an_error_naming_the_variable() {
    let msg = read_error("name=\"kick\" valueReference=\"7\"", "name=\"kick\"");
    assert!(
        msg.contains("\"kick\"") && msg.contains("valueReference"),
        "{msg}"
    );
    let msg = read_error(
        "name=\"kick\" valueReference=\"7\"",
        "name=\"kick\" valueReference=\"-7\"",
    );
    assert!(msg.contains("\"kick\"") && msg.contains("-7"), "{msg}");
}

#[test]
fn a_bad_enumerated_attribute_is_an_error_naming_the_variable() {
    let msg = read_error(
        "name=\"kick\" valueReference=\"7\" causality=\"input\"",
        "name=\"kick\" valueReference=\"7\" causality=\"Input\"",
    );
    assert!(
        msg.contains("\"kick\"") && msg.contains("causality=\"Input\""),
        "{msg}"
    );
}

#[test]
fn bad_numbers_outside_variables_name_the_value() {
    let msg = read_error("<Unknown index=\"4\"", "<Unknown index=\"four\"");
    assert!(
        msg.contains("\"four\"") && msg.contains("xs:unsignedInt"),
        "{msg}"
    );
    let msg = read_error("dependencies=\"2 4\"", "dependencies=\"2 x\"");
    assert!(msg.contains("\"x\""), "{msg}");
    let msg = read_error("stopTime=\"3\"", "stopTime=\"three\"");
    assert!(
        msg.contains("\"three\"") && msg.contains("xs:double"),
        "{msg}"
    );
    let msg = read_error("canSerializeFMUstate=\"0\"", "canSerializeFMUstate=\"no\"");
    assert!(msg.contains("\"no\""), "{msg}");
}

#[test]
fn other_fmi_versions_are_named_as_such() {
    let fmi3 = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="BouncingBall" instantiationToken="{x}">
  <CoSimulation modelIdentifier="BouncingBall"/>
  <ModelVariables><Float64 name="time" valueReference="0" causality="independent"/></ModelVariables>
  <ModelStructure/>
</fmiModelDescription>"#;
    let err = ModelDescription::from_xml(fmi3).unwrap_err();
    assert!(
        matches!(&err, DescriptionError::UnsupportedFmiVersion { version } if version == "3.0"),
        "{err}"
    );
    let fmi1 = BOUNCING_BALL.replace("fmiVersion=\"2.0\"", "fmiVersion=\"1.0\"");
    assert!(matches!(
        ModelDescription::from_xml(&fmi1),
        Err(DescriptionError::UnsupportedFmiVersion { .. })
    ));
}

#[test]
fn missing_required_root_parts_are_errors() {
    let msg = read_error("guid=\"{1AE5E10D-9521-4DE3-80B9-D0EAAA7D5AF1}\"", "");
    assert!(msg.contains("guid"), "{msg}");
    assert!(ModelDescription::from_xml("<fmiModelDescription").is_err());
    assert!(ModelDescription::from_xml("").is_err());
}

// ---- validate ----

fn validation_error(from: &str, to: &str) -> DescriptionError {
    assert!(BOUNCING_BALL.contains(from), "{from}");
    let fixed_units = BOUNCING_BALL.replace(
        "<Unit name=\"m\">",
        "<Unit name=\"s\"><BaseUnit s=\"1\"/></Unit><Unit name=\"m\">",
    );
    ModelDescription::from_xml(&fixed_units.replacen(from, to, 1))
        .unwrap()
        .validate()
        .unwrap_err()
}

#[test]
fn validate_rejects_what_a_master_cannot_use() {
    // from_xml already refuses other versions; validate checks a description built in code.
    let mut md = ball();
    md.fmi_version = "1.0".to_owned();
    let err = md.validate().unwrap_err();
    assert!(
        matches!(err, DescriptionError::UnsupportedFmiVersion { .. }),
        "{err}"
    );

    let err = validation_error(
        "modelIdentifier=\"BouncingBall\"",
        "modelIdentifier=\"../evil\"",
    );
    assert!(
        matches!(err, DescriptionError::BadModelIdentifier { .. }),
        "{err}"
    );
    let err = validation_error("modelIdentifier=\"BouncingBall\"", "modelIdentifier=\" \"");
    assert!(
        matches!(err, DescriptionError::BadModelIdentifier { .. }),
        "{err}"
    );

    let start = BOUNCING_BALL.find("<CoSimulation").unwrap();
    let end = BOUNCING_BALL.find("</CoSimulation>").unwrap() + "</CoSimulation>".len();
    let err = validation_error(&BOUNCING_BALL[start..end], "");
    assert!(
        matches!(err, DescriptionError::NoCoSimulation { .. }),
        "{err}"
    );

    let err = validation_error(
        "<Unknown index=\"10\" dependencies=\"\"/>",
        "<Unknown index=\"14\"/>",
    );
    assert!(
        matches!(
            err,
            DescriptionError::IndexOutOfRange {
                index: 14,
                count: 13,
                ..
            }
        ),
        "{err}"
    );
    let err = validation_error("dependencies=\"2 4\"", "dependencies=\"2 0\"");
    assert!(
        matches!(err, DescriptionError::IndexOutOfRange { index: 0, .. }),
        "{err}"
    );

    // index 3 is der(h), a local.
    let err = validation_error(
        "<Unknown index=\"10\" dependencies=\"\"/>",
        "<Unknown index=\"10\"/><Unknown index=\"3\"/>",
    );
    assert!(
        matches!(&err, DescriptionError::NotAnOutput { index: 3, variable } if variable == "der(h)"),
        "{err}"
    );
    let err = validation_error("<Unknown index=\"10\" dependencies=\"\"/>", "");
    assert!(
        matches!(&err, DescriptionError::MissingOutput { index: 10, variable } if variable == "bounces"),
        "{err}"
    );
    let err = validation_error(
        "<Unknown index=\"10\" dependencies=\"\"/>",
        "<Unknown index=\"10\"/><Unknown index=\"10\"/>",
    );
    assert!(
        matches!(err, DescriptionError::DuplicateIndex { index: 10, .. }),
        "{err}"
    );

    let err = validation_error(
        "<Enumeration declaredType=\"Mode\"",
        "<Enumeration declaredType=\"Gear\"",
    );
    assert!(
        matches!(&err, DescriptionError::UndeclaredType { declared_type, .. } if declared_type == "Gear"),
        "{err}"
    );
    let err = validation_error(
        "<Boolean declaredType=\"Flag\"/>",
        "<Boolean declaredType=\"Mode\"/>",
    );
    assert!(
        matches!(err, DescriptionError::DeclaredTypeMismatch { .. }),
        "{err}"
    );
    let err = validation_error("name=\"label\"", "name=\"e\"");
    assert!(
        matches!(&err, DescriptionError::DuplicateName { name } if name == "e"),
        "{err}"
    );
    let err = validation_error(
        "<Real unit=\"m/s2\" derivative=\"4\"/>",
        "<Real unit=\"ft\" derivative=\"4\"/>",
    );
    assert!(
        matches!(&err, DescriptionError::UndeclaredUnit { unit, .. } if unit == "ft"),
        "{err}"
    );
}

fn lenient(
    from: &str,
    to: &str,
) -> (
    ModelDescription,
    Result<Vec<DescriptionError>, DescriptionError>,
) {
    let fixed_units = BOUNCING_BALL.replace(
        "<Unit name=\"m\">",
        "<Unit name=\"s\"><BaseUnit s=\"1\"/></Unit><Unit name=\"m\">",
    );
    assert!(fixed_units.contains(from), "{from}");
    let mut md = ModelDescription::from_xml(&fixed_units.replacen(from, to, 1)).unwrap();
    let issues = md.validate_lenient();
    (md, issues)
}

#[test]
fn lenient_validation_lists_each_breach_and_repairs_model_structure() {
    // The unchanged description breaks nothing.
    assert!(lenient("<Outputs>", "<Outputs>").1.unwrap().is_empty());
    // An output missing, an entry naming a local, one out of range, one twice, and a
    // dependency out of range: every breach listed, in validate's order.
    let (md, issues) = lenient(
        "<Unknown index=\"10\" dependencies=\"\"/>",
        "<Unknown index=\"3\"/><Unknown index=\"14\"/><Unknown index=\"2\"/>",
    );
    let issues = issues.unwrap();
    assert!(
        matches!(
            issues[0],
            DescriptionError::IndexOutOfRange { index: 14, .. }
        ),
        "{issues:?}"
    );
    assert!(matches!(
        issues[1],
        DescriptionError::DuplicateIndex { index: 2, .. }
    ));
    assert!(matches!(
        &issues[2],
        DescriptionError::NotAnOutput { index: 3, .. }
    ));
    assert!(
        matches!(&issues[3], DescriptionError::MissingOutput { variable, .. } if variable == "bounces")
    );
    assert_eq!(issues.len(), 4, "{issues:?}");
    // validate refuses the same description with the first of them; once repaired, only the
    // missing output is left.
    let original = validation_error(
        "<Unknown index=\"10\" dependencies=\"\"/>",
        "<Unknown index=\"3\"/><Unknown index=\"14\"/><Unknown index=\"2\"/>",
    );
    assert_eq!(original.to_string(), issues[0].to_string());
    assert!(matches!(
        md.validate(),
        Err(DescriptionError::MissingOutput { .. })
    ));
    let indices: Vec<u32> = md.model_structure.outputs.iter().map(|u| u.index).collect();
    assert_eq!(
        indices,
        [2, 4, 12],
        "the local, the stray and the repeat are gone"
    );

    let (md, issues) = lenient("dependencies=\"2 4\"", "dependencies=\"2 40\"");
    assert!(matches!(
        issues.unwrap()[..],
        [DescriptionError::IndexOutOfRange { index: 40, .. }]
    ));
    let repaired = md
        .model_structure
        .outputs
        .iter()
        .find(|u| u.index == 12)
        .unwrap();
    assert_eq!(
        repaired.dependencies, None,
        "depends on everything, to be safe"
    );
    assert!(md.validate().is_ok(), "the repaired description is valid");

    // Units and types are only named.
    let (_, issues) = lenient(
        "<Enumeration declaredType=\"Mode\"",
        "<Enumeration declaredType=\"Gear\"",
    );
    assert!(matches!(
        issues.unwrap()[..],
        [DescriptionError::UndeclaredType { .. }]
    ));
    // What no master can work around stays an error.
    let (_, issues) = lenient("name=\"label\"", "name=\"e\"");
    assert!(matches!(
        issues,
        Err(DescriptionError::DuplicateName { .. })
    ));
}

#[test]
fn a_combination_the_standard_forbids_is_refused_unless_lenient() {
    // fmi-cross-check's early Test-FMUs declare a constant parameter (v_min).
    let from = "name=\"g\" valueReference=\"5\" causality=\"parameter\" variability=\"fixed\"";
    let to = "name=\"g\" valueReference=\"5\" causality=\"parameter\" variability=\"constant\"";
    let (md, issues) = lenient(from, to);
    let issues = issues.unwrap();
    assert!(
        matches!(&issues[..], [DescriptionError::IllegalCombination { variable, causality: "parameter", variability: "constant" }] if variable == "g"),
        "{issues:?}"
    );
    assert!(matches!(
        md.validate(),
        Err(DescriptionError::IllegalCombination { .. })
    ));
}

#[test]
fn reading_errors_speak_of_the_document_not_of_the_deserializer() {
    let error = |xml: &str| match ModelDescription::from_xml(xml) {
        Ok(_) => panic!("{xml:?} was read"),
        Err(e) => e.to_string(),
    };
    let cases = [
        (
            "this is not xml",
            "not an XML document: it has no root element",
        ),
        ("", "the file is empty"),
        (
            "<foo fmiVersion=\"2.0\"/>",
            "the root element is <foo>, not <fmiModelDescription>",
        ),
        (
            "<fmiModelDescription fmiVersion=\"2.0\"/>",
            "a required attribute `modelName` is missing",
        ),
        (
            "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"m\" guid=\"g\"><ModelVariables>",
            "not well-formed XML: ",
        ),
    ];
    for (xml, expected) in cases {
        let message = error(xml);
        assert!(message.contains(expected), "{xml:?}: {message}");
        for internal in ["struct ", "Event::", "`@", "invalid type"] {
            assert!(!message.contains(internal), "{xml:?}: {message}");
        }
    }
}
