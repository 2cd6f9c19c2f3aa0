use super::*;

/// A description with one variable of every FMI 1.0 causality and variability that a
/// Co-Simulation FMU declares, in the shape the Reference FMUs' FMI 1.0 descriptions have.
const DESCRIPTION: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="1.0" modelName="Mixed" modelIdentifier="Mixed_1"
  guid="{0000}" numberOfContinuousStates="1" numberOfEventIndicators="0"
  variableNamingConvention="structured">
  <UnitDefinitions>
    <BaseUnit unit="rad">
      <DisplayUnitDefinition displayUnit="deg" gain="57.29577951308232"/>
    </BaseUnit>
  </UnitDefinitions>
  <TypeDefinitions>
    <Type name="Option">
      <EnumerationType><Item name="One"/><Item name="Two" description="second"/></EnumerationType>
    </Type>
    <Type name="Angle"><RealType unit="rad" min="-4"/></Type>
  </TypeDefinitions>
  <DefaultExperiment startTime="0.5" stopTime="2" tolerance="1e-6"/>
  <ModelVariables>
    <ScalarVariable name="time" valueReference="0" causality="internal" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="k" valueReference="1" variability="parameter"><Real start="3" fixed="true"/></ScalarVariable>
    <ScalarVariable name="p_in" valueReference="2" causality="input" variability="parameter"><Integer start="4"/></ScalarVariable>
    <ScalarVariable name="p_none" valueReference="3" causality="none" variability="parameter"><Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="p_out" valueReference="4" causality="output" variability="parameter"><Real/></ScalarVariable>
    <ScalarVariable name="u" valueReference="5" causality="input"><Real declaredType="Angle" start="0"/></ScalarVariable>
    <ScalarVariable name="e" valueReference="6" causality="input" variability="discrete"><Enumeration declaredType="Option" start="2"/></ScalarVariable>
    <ScalarVariable name="x" valueReference="7" causality="output"><Real start="1" fixed="false"/>
      <DirectDependency><Name>u</Name></DirectDependency></ScalarVariable>
    <ScalarVariable name="y" valueReference="8" causality="output" variability="discrete"><String/></ScalarVariable>
    <ScalarVariable name="c" valueReference="9" variability="constant"><Real start="7"/></ScalarVariable>
    <ScalarVariable name="d" valueReference="10" causality="none" variability="discrete"><Integer/></ScalarVariable>
    <ScalarVariable name="minus_x" valueReference="7" causality="output" alias="negatedAlias"><Real/></ScalarVariable>
    <ScalarVariable name="same_x" valueReference="7" causality="output" alias="alias"><Real/>
      <DirectDependency/></ScalarVariable>
  </ModelVariables>
  <Implementation>
    <CoSimulation_StandAlone>
      <Capabilities canHandleVariableCommunicationStepSize="true" canHandleEvents="true"
        canRejectSteps="false" canInterpolateInputs="true" maxOutputDerivativeOrder="2"
        canSignalEvents="true" canBeInstantiatedOnlyOncePerProcess="true"/>
    </CoSimulation_StandAlone>
  </Implementation>
</fmiModelDescription>
"#;

fn read() -> ModelDescription1 {
    ModelDescription1::from_xml(DESCRIPTION).unwrap()
}

fn shown(md: &ModelDescription1, name: &str) -> (Causality, Variability, Option<Initial>) {
    let v = md
        .view
        .variable(name)
        .unwrap_or_else(|| panic!("{name} not shown"));
    (v.causality(), v.variability(), v.initial)
}

#[test]
fn causality_and_variability_map_as_the_module_says() {
    let md = read();
    use Causality as C;
    use Variability as V;
    let expected = [
        ("time", (C::Local, V::Continuous, None)),
        ("k", (C::Parameter, V::Fixed, Some(Initial::Exact))),
        ("p_in", (C::Parameter, V::Fixed, Some(Initial::Exact))),
        ("p_none", (C::Parameter, V::Fixed, Some(Initial::Exact))),
        ("p_out", (C::Output, V::Discrete, None)),
        ("u", (C::Input, V::Continuous, None)),
        ("e", (C::Input, V::Discrete, None)),
        ("x", (C::Output, V::Continuous, Some(Initial::Approx))),
        ("y", (C::Output, V::Discrete, None)),
        ("c", (C::Local, V::Constant, Some(Initial::Exact))),
        ("d", (C::Local, V::Discrete, None)),
    ];
    for (name, mapped) in expected {
        assert_eq!(shown(&md, name), mapped, "{name}");
    }
}

#[test]
fn the_mapping_covers_every_pair() {
    use Causality1 as C1;
    use Variability1 as V1;
    let table = [
        (
            C1::Input,
            V1::Parameter,
            Causality::Parameter,
            Variability::Fixed,
        ),
        (
            C1::Internal,
            V1::Parameter,
            Causality::Parameter,
            Variability::Fixed,
        ),
        (
            C1::None,
            V1::Parameter,
            Causality::Parameter,
            Variability::Fixed,
        ),
        (
            C1::Output,
            V1::Parameter,
            Causality::Output,
            Variability::Discrete,
        ),
        (
            C1::Internal,
            V1::Continuous,
            Causality::Local,
            Variability::Continuous,
        ),
        (
            C1::None,
            V1::Constant,
            Causality::Local,
            Variability::Constant,
        ),
        (
            C1::Input,
            V1::Discrete,
            Causality::Input,
            Variability::Discrete,
        ),
        (
            C1::Output,
            V1::Constant,
            Causality::Output,
            Variability::Constant,
        ),
        (
            C1::Output,
            V1::Continuous,
            Causality::Output,
            Variability::Continuous,
        ),
    ];
    for (c1, v1, c, v) in table {
        assert_eq!(map_causality_variability(c1, v1), (c, v), "{c1:?} {v1:?}");
    }
}

#[test]
fn header_experiment_capabilities_and_types_carry_over() {
    let md = read();
    assert!(is_fmi1(DESCRIPTION));
    assert_eq!(md.model_identifier, "Mixed_1");
    assert_eq!(md.number_of_continuous_states, 1);
    assert_eq!(md.view.fmi_version, "1.0");
    assert_eq!(md.view.guid, "{0000}");
    let de = md.view.default_experiment.clone().unwrap();
    assert_eq!(
        (de.start_time, de.stop_time, de.tolerance, de.step_size),
        (Some(0.5), Some(2.0), Some(1e-6), None)
    );
    let cs = md.co_simulation.clone().unwrap();
    assert_eq!(cs.implementation, Implementation::StandAlone);
    assert_eq!(cs.mime_type(), "application/x-fmu-sharedlibrary");
    assert!(cs.capabilities.can_handle_events && cs.capabilities.can_signal_events);
    assert!(!cs.capabilities.can_reject_steps);
    let view = md.view.co_simulation().unwrap();
    assert_eq!(view.model_identifier, "Mixed_1");
    assert!(view.can_handle_variable_communication_step_size);
    assert!(view.can_interpolate_inputs);
    assert_eq!(view.max_output_derivative_order, 2);
    assert!(view.can_be_instantiated_only_once_per_process);
    assert!(!view.needs_execution_tool && !view.can_get_and_set_fmu_state);
    // Enumeration items are numbered from 1.
    let SimpleTypeKind::Enumeration(option) = &md.view.type_definitions[0].kind else {
        panic!("Option is an enumeration");
    };
    let items: Vec<(&str, i32)> = option
        .items
        .iter()
        .map(|i| (i.name.as_str(), i.value))
        .collect();
    assert_eq!(items, [("One", 1), ("Two", 2)]);
    assert_eq!(md.view.unit_definitions[0].name, "rad");
    assert_eq!(
        md.view.unit_definitions[0].display_units[0].factor,
        57.29577951308232
    );
    assert_eq!(
        md.view.variable("u").unwrap().scalar_type.declared_type(),
        Some("Angle")
    );
}

#[test]
fn outputs_depend_on_their_direct_dependencies_or_on_every_input() {
    let md = read();
    let index = |name: &str| md.view.index_of(name).unwrap();
    // x lists u; p_out and y list nothing, so they depend on every input; same_x has an
    // empty DirectDependency, so on none.
    assert_eq!(
        md.view.output_feedthrough(index("x")),
        Some(vec![index("u")])
    );
    assert_eq!(
        md.view.output_feedthrough(index("y")),
        Some(vec![index("u"), index("e")])
    );
    assert_eq!(md.view.output_feedthrough(index("same_x")), Some(vec![]));
    // The view passes every check the FMI 2.0 path makes, version aside.
    let mut as_fmi2 = md.view.clone();
    as_fmi2.fmi_version = "2.0".into();
    as_fmi2.validate().unwrap();
}

#[test]
fn a_negated_alias_is_left_out_of_the_view() {
    let md = read();
    assert_eq!(md.negated_aliases, ["minus_x"]);
    assert!(md.view.variable("minus_x").is_none());
    assert!(md
        .variables
        .iter()
        .any(|v| v.name == "minus_x" && v.alias == Alias1::NegatedAlias));
    assert_eq!(md.view.variable("same_x").unwrap().value_reference, 7);
}

#[test]
fn model_exchange_has_no_implementation_and_tool_its_mime_type() {
    let me = DESCRIPTION.replace(
        &DESCRIPTION[DESCRIPTION.find("<Implementation>").unwrap()
            ..DESCRIPTION.find("</fmiModelDescription>").unwrap()],
        "",
    );
    let md = ModelDescription1::from_xml(&me).unwrap();
    assert!(md.co_simulation.is_none() && md.view.co_simulation().is_none());

    let tool = DESCRIPTION
        .replace("CoSimulation_StandAlone>", "CoSimulation_Tool>")
        .replace(
            "</CoSimulation_Tool>",
            r#"<Model entryPoint="fmu://tool" manualStart="true" type="application/x-tool"/></CoSimulation_Tool>"#,
        );
    let md = ModelDescription1::from_xml(&tool).unwrap();
    let cs = md.co_simulation.unwrap();
    assert_eq!(cs.mime_type(), "application/x-tool");
    assert_eq!(
        cs.implementation,
        Implementation::Tool {
            entry_point: "fmu://tool".into(),
            manual_start: true,
            mime_type: "application/x-tool".into()
        }
    );
    assert!(md.view.co_simulation().unwrap().needs_execution_tool);
}

#[test]
fn a_malformed_description_gives_one_error_naming_what_is_wrong() {
    let cases = [
        (
            DESCRIPTION.replace(
                r#"name="u" valueReference="5" causality="input""#,
                r#"name="u" valueReference="5" causality="parameter""#,
            ),
            r#"variable "u": causality="parameter" is not a valid FMI 1.0 causality (input, output, internal, none)"#,
        ),
        (
            DESCRIPTION.replace(
                r#"variability="parameter"><Real start="3""#,
                r#"variability="fixed"><Real start="3""#,
            ),
            r#"variable "k": variability="fixed" is not a valid FMI 1.0 variability"#,
        ),
        (
            DESCRIPTION.replace(
                r#"<Real start="1" fixed="false"/>"#,
                r#"<Real start="one" fixed="false"/>"#,
            ),
            r#"variable "x": start="one" is not a valid xs:double"#,
        ),
        (
            DESCRIPTION.replace(r#" modelIdentifier="Mixed_1""#, ""),
            "invalid modelDescription.xml: fmiModelDescription has no modelIdentifier attribute",
        ),
        (
            DESCRIPTION.replace(r#"modelIdentifier="Mixed_1""#, r#"modelIdentifier="../x""#),
            r#""../x" is not a valid modelIdentifier"#,
        ),
        (
            DESCRIPTION.replace("<Name>u</Name>", "<Name>k</Name>"),
            r#"output "x": its DirectDependency names "k", which is not an input"#,
        ),
        (
            DESCRIPTION.replace(
                r#"declaredType="Option" start="2""#,
                r#"declaredType="Choice" start="2""#,
            ),
            r#"variable "e" has declaredType="Choice", which is not defined"#,
        ),
        (
            DESCRIPTION.replace(
                r#"name="d" valueReference="10""#,
                r#"name="c" valueReference="10""#,
            ),
            r#"variable name "c" is used twice"#,
        ),
        (
            DESCRIPTION.replace(r#"fmiVersion="1.0""#, r#"fmiVersion="2.0""#),
            r#"fmiVersion "2.0" is not FMI 1.x"#,
        ),
        (
            DESCRIPTION.replace(r#"startTime="0.5""#, r#"startTime="soon""#),
            r#"invalid modelDescription.xml: DefaultExperiment: startTime="soon" is not a valid xs:double"#,
        ),
        (
            DESCRIPTION.replace(r#"<RealType unit="rad" min="-4"/>"#, ""),
            r#"invalid modelDescription.xml: Type "Angle" has 0 type elements"#,
        ),
        (
            DESCRIPTION.replace("</ModelVariables>", ""),
            "invalid modelDescription.xml",
        ),
    ];
    for (xml, expected) in cases {
        let error = ModelDescription1::from_xml(&xml).unwrap_err().to_string();
        assert!(
            error.starts_with(expected),
            "{error:?} does not start with {expected:?}"
        );
        assert_eq!(error.lines().count(), 1, "{error:?}");
    }
}
