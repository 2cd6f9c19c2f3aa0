//! Reading a handwritten SSD with inline and referenced parameter sets, and writing an SSP
//! that reads back the same.

// Test helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use master::ssp::*;

const SSD: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    version="1.0" name="ArmControl">
  <ssd:System name="ArmControl">
    <ssd:ParameterBindings>
      <ssd:ParameterBinding source="resources/fig5.ssv"/>
    </ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="plant" source="resources/TwoLinkArm.fmu" type="application/x-fmu-sharedlibrary">
        <ssd:Connectors>
          <ssd:Connector name="tau1" kind="input"><ssc:Real unit="N.m"/></ssd:Connector>
          <ssd:Connector name="q1" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="inline">
                <ssv:Parameters>
                  <ssv:Parameter name="m1"><ssv:Real value="4.5" unit="kg"/></ssv:Parameter>
                  <ssv:Parameter name="n"><ssv:Integer value="3"/></ssv:Parameter>
                  <ssv:Parameter name="on"><ssv:Boolean value="true"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
        <ssd:Annotations><ssc:Annotation type="org.example"><anything/></ssc:Annotation></ssd:Annotations>
      </ssd:Component>
      <ssd:Component name="controller" source="resources/BacksteppingSMC.fmu">
        <ssd:Connectors>
          <ssd:Connector name="q1" kind="input"/>
          <ssd:Connector name="tau1" kind="output"/>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="plant" startConnector="q1" endElement="controller" endConnector="q1"/>
      <ssd:Connection startElement="controller" startConnector="tau1" endElement="plant" endConnector="tau1"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="10"/>
</ssd:SystemStructureDescription>
"#;

fn ssv(name: &str, k1: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="{name}">
  <ssv:Parameters>
    <ssv:Parameter name="controller.k1"><ssv:Real value="{k1}"/></ssv:Parameter>
    <ssv:Parameter name="controller.variant"><ssv:Integer value="2"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"#
    )
}

fn package_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("resources")).unwrap();
    std::fs::write(dir.path().join("SystemStructure.ssd"), SSD).unwrap();
    std::fs::write(dir.path().join("resources/fig5.ssv"), ssv("fig5", "20")).unwrap();
    std::fs::write(dir.path().join("resources/fig6.ssv"), ssv("fig6", "1e-3")).unwrap();
    std::fs::write(
        dir.path().join("resources/TwoLinkArm.fmu"),
        b"not read here",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("resources/BacksteppingSMC.fmu"),
        b"not read here",
    )
    .unwrap();
    dir
}

#[test]
fn a_handwritten_ssd_reads_with_inline_and_referenced_sets() {
    let dir = package_dir();
    let ssp = Ssp::open(dir.path()).unwrap();
    let system = &ssp.ssd.system;
    assert_eq!(ssp.ssd.name, "ArmControl");
    assert_eq!(
        ssp.ssd.default_experiment,
        Some(DefaultExperiment {
            start_time: Some(0.0),
            stop_time: Some(10.0)
        })
    );
    let names: Vec<&str> = system.components.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["plant", "controller"]);
    let plant = &system.components[0];
    assert_eq!(plant.source, "resources/TwoLinkArm.fmu");
    assert_eq!(
        plant.connectors[0],
        Connector {
            name: "tau1".into(),
            kind: ConnectorKind::Input,
            connector_type: Some(ConnectorType::Real {
                unit: Some("N.m".into())
            }),
        }
    );
    assert_eq!(system.components[1].connectors[0].connector_type, None);
    assert_eq!(
        system.connections[1],
        Connection {
            start_element: Some("controller".into()),
            start_connector: "tau1".into(),
            end_element: Some("plant".into()),
            end_connector: "tau1".into(),
        }
    );
    // System binding (referenced) first, then the component's inline one.
    assert_eq!(ssp.bindings.len(), 2);
    assert_eq!(ssp.bindings[0].component, None);
    assert!(ssp.bindings[0].file.ends_with("resources/fig5.ssv"));
    assert_eq!(
        ssp.bindings[0].set.parameters[0],
        Parameter {
            name: "controller.k1".into(),
            value: ParameterValue::Real {
                value: 20.0,
                unit: None
            }
        }
    );
    let inline = &ssp.bindings[1];
    assert_eq!(inline.component.as_deref(), Some("plant"));
    assert_eq!(
        inline.set.parameters,
        [
            Parameter {
                name: "m1".into(),
                value: ParameterValue::Real {
                    value: 4.5,
                    unit: Some("kg".into())
                }
            },
            Parameter {
                name: "n".into(),
                value: ParameterValue::Integer(3)
            },
            Parameter {
                name: "on".into(),
                value: ParameterValue::Boolean(true)
            },
        ]
    );
    // Every .ssv in resources/ is a named set.
    let sets: Vec<&str> = ssp
        .parameter_sets
        .iter()
        .map(|s| s.set.name.as_str())
        .collect();
    assert_eq!(sets, ["fig5", "fig6"]);
    assert_eq!(
        ssp.parameter_set("fig6").unwrap().set.parameters[0].value,
        ParameterValue::Real {
            value: 1e-3,
            unit: None
        }
    );
}

fn error_for(ssd: &str) -> String {
    parse_ssd(ssd, "t.ssd").unwrap_err().to_string()
}

#[test]
fn what_the_master_cannot_honour_is_reported() {
    let to_system = SSD.replace(
        r#"startElement="plant" startConnector="q1""#,
        r#"startConnector="q1""#,
    );
    // Reading keeps it (the system-level check is in `system`); a transformation is refused here.
    assert!(
        parse_ssd(&to_system, "t.ssd").unwrap().system.connections[0]
            .start_element
            .is_none()
    );
    let transformed = SSD.replace(
        r#"endConnector="q1"/>"#,
        r#"endConnector="q1"><ssc:LinearTransformation factor="2"/></ssd:Connection>"#,
    );
    let m = error_for(&transformed);
    assert!(
        m.contains("t.ssd")
            && m.contains("plant.q1 -> controller.q1")
            && m.contains("LinearTransformation"),
        "{m}"
    );
    let nested = SSD.replace(
        "<ssd:Elements>",
        r#"<ssd:Elements><ssd:System name="inner"/>"#,
    );
    let m = error_for(&nested);
    assert!(m.contains("nested") && m.contains("inner"), "{m}");
    let draft = SSD.replace(
        "http://ssp-standard.org/SSP1/SystemStructureDescription",
        "urn:draft",
    );
    assert!(error_for(&draft).contains("SSP 1.0"));
    let bad_kind = SSD.replace(
        r#"kind="output"><ssc:Real/>"#,
        r#"kind="sideways"><ssc:Real/>"#,
    );
    let m = error_for(&bad_kind);
    assert!(
        m.contains("component `plant`, connector `q1`") && m.contains("sideways"),
        "{m}"
    );
    let no_source = SSD.replace(r#" source="resources/BacksteppingSMC.fmu""#, "");
    assert!(error_for(&no_source).contains("component `controller`"));
    let bad_value = SSD.replace(r#"value="4.5""#, r#"value="heavy""#);
    let m = error_for(&bad_value);
    assert!(m.contains("parameter `m1`") && m.contains("heavy"), "{m}");
    assert!(error_for("<ssd:SystemStructureDescription").contains("malformed XML"));
}

#[test]
fn a_missing_referenced_set_names_the_binding() {
    let dir = package_dir();
    std::fs::remove_file(dir.path().join("resources/fig5.ssv")).unwrap();
    let m = Ssp::open(dir.path()).unwrap_err().to_string();
    assert!(
        m.contains("system `ArmControl`") && m.contains("resources/fig5.ssv"),
        "{m}"
    );
}

#[test]
fn write_ssp_round_trips_and_leaves_nothing_half_written() {
    let dir = package_dir();
    let ssp = Ssp::open(dir.path()).unwrap();
    let fig5 = ssp.parameter_set("fig5").unwrap().set.clone();
    let fig6 = ssp.parameter_set("fig6").unwrap().set.clone();
    let arm = dir.path().join("resources/TwoLinkArm.fmu");
    let smc = dir.path().join("resources/BacksteppingSMC.fmu");
    let out = dir.path().join("out.ssp");
    write_ssp(
        &out,
        &ssp.ssd,
        &[("fig5.ssv", &fig5), ("fig6.ssv", &fig6)],
        &[("TwoLinkArm.fmu", &arm), ("BacksteppingSMC.fmu", &smc)],
    )
    .unwrap();
    let back = Ssp::open(&out).unwrap();
    assert_eq!(back.ssd, ssp.ssd);
    assert_eq!(
        back.bindings.iter().map(|b| &b.set).collect::<Vec<_>>(),
        ssp.bindings.iter().map(|b| &b.set).collect::<Vec<_>>()
    );
    assert_eq!(back.parameter_set("fig6").unwrap().set, fig6);
    assert_eq!(
        std::fs::read(back.root.join("resources/TwoLinkArm.fmu")).unwrap(),
        b"not read here"
    );
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("partial"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");

    // A package that would not load is never written.
    let missing = dir.path().join("missing.ssp");
    let err = write_ssp(
        &missing,
        &ssp.ssd,
        &[("fig5.ssv", &fig5)],
        &[("TwoLinkArm.fmu", &arm)],
    )
    .unwrap_err();
    assert!(err.to_string().contains("component `controller`"), "{err}");
    let misnamed = write_ssp(&missing, &ssp.ssd, &[("other.ssv", &fig5)], &[]).unwrap_err();
    assert!(misnamed.to_string().contains("fig5.ssv"), "{misnamed}");
    assert!(!missing.exists());
}

#[test]
fn written_xml_has_what_fmpy_and_the_schema_require() {
    let ssd = parse_ssd(SSD, "t.ssd").unwrap();
    let text = ssd_to_xml(&ssd).unwrap();
    for needle in [
        r#"xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription""#,
        r#"xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon""#,
        r#"version="1.0""#,
        r#"<ssd:System name="ArmControl">"#,
        r#"<ssc:Real unit="N.m"/>"#,
        r#"<ssd:ParameterBinding source="resources/fig5.ssv"/>"#,
        r#"<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="inline">"#,
        r#"<ssd:DefaultExperiment startTime="0.0" stopTime="10.0"/>"#,
    ] {
        assert!(text.contains(needle), "{needle} missing in\n{text}");
    }
    // Schema order: System before DefaultExperiment; in a system, bindings before elements
    // before connections.
    let at = |s: &str| text.find(s).unwrap();
    assert!(at("<ssd:System ") < at("<ssd:DefaultExperiment"));
    assert!(at("<ssd:ParameterBindings>") < at("<ssd:Elements>"));
    assert!(at("<ssd:Elements>") < at("<ssd:Connections>"));
    let set = parse_ssv(&ssv("fig4", "0.1"), "fig4.ssv").unwrap();
    let written = parameter_set_to_xml(&set).unwrap();
    assert_eq!(parse_ssv(&written, "again").unwrap(), set);
    assert!(written.contains(r#"<ssv:Real value="0.1"/>"#), "{written}");
}

/// An SSP directory whose two components `a` and `b` both come from one unpacked test FMU
/// (`resources/D.fmu/`, as an FMU stored in an SSP archive is unpacked), its
/// `canBeInstantiatedOnlyOncePerProcess` set to `once`.
fn two_of_one_fmu(once: bool) -> tempfile::TempDir {
    let fmu = std::env::var_os("COSIM_FMU_DIR")
        .map_or_else(
            || std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/fmu"),
            std::path::PathBuf::from,
        )
        .join("test/Dahlquist.fmu");
    assert!(
        fmu.exists(),
        "{} is missing: run `cargo xtask fmus` first (cargo xtask test does)",
        fmu.display()
    );
    let dir = tempfile::tempdir().unwrap();
    let unpacked = dir.path().join("resources/D.fmu");
    let mut zip = zip::ZipArchive::new(std::fs::File::open(&fmu).unwrap()).unwrap();
    zip.extract(&unpacked).unwrap();
    let description = unpacked.join("modelDescription.xml");
    let xml = std::fs::read_to_string(&description).unwrap();
    let flag = format!("canBeInstantiatedOnlyOncePerProcess=\"{once}\"");
    let patched = xml.replace("canBeInstantiatedOnlyOncePerProcess=\"false\"", &flag);
    assert!(
        patched.contains(&flag),
        "the test FMU's description changed"
    );
    std::fs::write(&description, patched).unwrap();
    let component =
        |name: &str| format!(r#"<ssd:Component name="{name}" source="resources/D.fmu"/>"#);
    let ssd = format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" version="1.0" name="Two">
  <ssd:System name="Two"><ssd:Elements>{}{}</ssd:Elements></ssd:System>
</ssd:SystemStructureDescription>
"#,
        component("a"),
        component("b")
    );
    std::fs::write(dir.path().join(SSD_FILE), ssd).unwrap();
    dir
}

/// The directories the two components' libraries were loaded from.
fn library_roots(dir: &std::path::Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let loaded = master::session::LoadedSystem::open(dir, None, &[]).unwrap();
    let roots: Vec<_> = loaded
        .fmus
        .iter()
        .map(|f| f.archive().root().to_path_buf())
        .collect();
    assert_eq!(roots.len(), 2);
    (roots[0].clone(), roots[1].clone())
}

#[test]
fn components_of_one_fmu_share_its_library_unless_it_allows_one_instance_per_process() {
    // Shared: one unpacked copy, one `dlopen`ed library, two instances in it.
    let shared = two_of_one_fmu(false);
    let (a, b) = library_roots(shared.path());
    assert_eq!(a, b);
    // canBeInstantiatedOnlyOncePerProcess: the second component gets a copy of its own,
    // which is removed with the system.
    let once = two_of_one_fmu(true);
    let loaded = master::session::LoadedSystem::open(once.path(), None, &[]).unwrap();
    let (a, b) = (
        loaded.fmus[0].archive().root(),
        loaded.fmus[1].archive().root(),
    );
    assert_eq!(
        a,
        std::fs::canonicalize(once.path().join("resources/D.fmu")).unwrap()
    );
    assert_ne!(a, b);
    assert!(
        b.join("binaries/linux64/Dahlquist.so").is_file(),
        "{}",
        b.display()
    );
    let copy = b.to_path_buf();
    drop(loaded);
    assert!(!copy.exists(), "{} left behind", copy.display());
}

/// The Open Simulation Platform's step size hint, as libcosim writes and reads it, and as we
/// write it back.
#[test]
fn an_osp_step_size_hint_reads_and_round_trips() {
    let hinted = SSD.replacen(
        "</ssd:Component>",
        "<ssd:Annotations><ssc:Annotation type=\"com.opensimulationplatform\">\
         <osp:StepSizeHint xmlns:osp=\"http://opensimulationplatform.com/SSP/OSPAnnotations\" \
         value=\"0.004\"/></ssc:Annotation></ssd:Annotations></ssd:Component>",
        1,
    );
    assert_ne!(hinted, SSD, "the test SSD has no component to annotate");
    let ssd = parse_ssd(&hinted, "t.ssd").unwrap();
    let hints: Vec<Option<f64>> = ssd
        .system
        .components
        .iter()
        .map(|c| c.step_size_hint)
        .collect();
    assert_eq!(hints[0], Some(0.004));
    assert!(hints[1..].iter().all(Option::is_none), "{hints:?}");
    let again = parse_ssd(&ssd_to_xml(&ssd).unwrap(), "t.ssd").unwrap();
    assert_eq!(again, ssd);
    // Another tool's annotation type is not ours to read.
    let foreign = hinted.replace("com.opensimulationplatform", "org.example");
    let ssd = parse_ssd(&foreign, "t.ssd").unwrap();
    assert_eq!(ssd.system.components[0].step_size_hint, None);
    let bad = hinted.replace("value=\"0.004\"", "value=\"fast\"");
    let message = error_for(&bad);
    assert!(
        message.contains("osp:StepSizeHint value=\"fast\"") && message.contains("component"),
        "{message}"
    );
}
