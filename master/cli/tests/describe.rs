//! `cosim info` in each FMI version's own words, and `--help`'s opening. Over our FMUs
//! (`cargo xtask fmus`; without them the tests fail and say so) and the Reference FMUs of the
//! third-party corpus beside the checkout (`../shared/fmus`): where it is absent those tests
//! say so and pass, unless CI=true, where its absence fails them.

// Test helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn built(relative: &str) -> PathBuf {
    let path = root().join("target/fmu").join(relative);
    assert!(
        path.exists(),
        "{} is missing: run `cargo xtask fmus` first",
        path.display()
    );
    path
}

/// The third-party corpus, or `None` (after saying so) when it is absent outside CI.
fn corpus(relative: &str) -> Option<PathBuf> {
    let path = root().join("../shared/fmus").join(relative);
    if path.exists() {
        return Some(path);
    }
    assert!(
        std::env::var("CI").as_deref() != Ok("true"),
        "{} is missing, and CI=true requires the third-party FMU corpus",
        path.display()
    );
    println!(
        "skipped: the third-party FMU corpus (../shared/fmus/{relative}) is not beside this checkout"
    );
    None
}

fn cosim(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn info(path: &Path) -> String {
    let (code, stdout, stderr) = cosim(&["info", &path.display().to_string()]);
    assert_eq!(code, 0, "cosim info {}: {stderr}", path.display());
    stdout
}

/// The variables table of a single FMU's `info`: name to {column: cell}, the cells cut at
/// the header's column starts (a start list or a description may hold spaces).
fn variables(info: &str) -> HashMap<String, HashMap<String, String>> {
    let mut lines = info
        .lines()
        .skip_while(|l| l.trim() != "variables:")
        .skip(1);
    let header = lines.next().expect("no variables header");
    let names = [
        "name",
        "causality",
        "variability",
        "type",
        "unit",
        "start",
        "description",
    ];
    let starts: Vec<usize> = names
        .iter()
        .map(|n| header.find(&format!(" {n}")).map_or(0, |i| i + 1))
        .collect();
    let mut table = HashMap::new();
    for line in lines.take_while(|l| l.starts_with("  ")) {
        let cell = |c: usize| {
            let end = starts.get(c + 1).copied().unwrap_or(line.len());
            line.get(starts[c]..end.min(line.len()))
                .unwrap_or("")
                .trim()
                .to_owned()
        };
        let row: HashMap<String, String> = names
            .iter()
            .enumerate()
            .map(|(c, n)| (n.to_string(), cell(c)))
            .collect();
        table.insert(row["name"].clone(), row);
    }
    table
}

fn cell<'a>(
    table: &'a HashMap<String, HashMap<String, String>>,
    variable: &str,
    column: &str,
) -> &'a str {
    let row = table
        .get(variable)
        .unwrap_or_else(|| panic!("no variable {variable} in {:?}", table.keys()));
    &row[column]
}

#[test]
fn help_opens_with_what_cosim_is_now() {
    let (code, stdout, _) = cosim(&["--help"]);
    assert_eq!(code, 0);
    let opening = stdout.lines().next().unwrap();
    for said in [
        "FMI 1.0, 2.0 and 3.0",
        "Co-Simulation and Model Exchange",
        "SSP",
        "sweeps",
    ] {
        assert!(
            opening.contains(said),
            "the opening {opening:?} lacks {said:?}"
        );
    }
    assert!(
        !opening.contains("FMI 2.0 Co-Simulation master"),
        "{opening}"
    );
}

#[test]
fn our_fmi3_plant_is_shown_in_fmi3_words() {
    let text = info(&built("fmi3/TwoLinkArm.fmu"));
    let first = text.lines().next().unwrap();
    assert!(first.contains("(FMI 3.0, "), "{first}");
    assert!(first.contains(", instantiationToken {"), "{first}");
    let table = variables(&text);
    // The FMI 2.0 view would call all of these Real.
    assert_eq!(cell(&table, "tau1", "type"), "Float64");
    assert_eq!(cell(&table, "q1", "type"), "Float64");
    assert_eq!(cell(&table, "time", "causality"), "independent");
    // The same plant as FMI 2.0 keeps FMI 2.0's words.
    let text2 = info(&built("TwoLinkArm.fmu"));
    assert!(text2.lines().next().unwrap().contains(", guid {"));
    assert_eq!(cell(&variables(&text2), "tau1", "type"), "Real");
}

#[test]
fn fmi3_types_causalities_and_dimensions_are_fmi3s() {
    let Some(feedthrough) = corpus("reference-fmus/3.0/Feedthrough.fmu") else {
        return;
    };
    let table = variables(&info(&feedthrough));
    for (variable, type_name) in [
        ("Float32_continuous_input", "Float32"),
        ("Float64_continuous_input", "Float64"),
        ("Int8_input", "Int8"),
        ("UInt8_input", "UInt8"),
        ("Int16_input", "Int16"),
        ("UInt16_input", "UInt16"),
        ("Int32_input", "Int32"),
        ("UInt32_input", "UInt32"),
        ("Int64_input", "Int64"),
        ("UInt64_input", "UInt64"),
        ("Boolean_input", "Boolean"),
        ("String_input", "String"),
        ("Binary_input", "Binary"),
        ("Enumeration_input", "Enumeration (Option)"),
    ] {
        assert_eq!(cell(&table, variable, "type"), type_name, "{variable}");
    }
    assert_eq!(cell(&table, "Binary_input", "start"), "666f6f");
    let Some(state_space) = corpus("reference-fmus/3.0/StateSpace.fmu") else {
        return;
    };
    let table = variables(&info(&state_space));
    // One row per array, not per element.
    assert!(!table.contains_key("A[1,1]"), "{:?}", table.keys());
    assert_eq!(cell(&table, "n", "causality"), "structuralParameter");
    assert_eq!(cell(&table, "n", "type"), "UInt64");
    assert_eq!(cell(&table, "A", "type"), "Float64[n,n]");
    assert_eq!(cell(&table, "B", "type"), "Float64[n,m]");
    assert_eq!(cell(&table, "x0", "type"), "Float64[n]");
    assert_eq!(cell(&table, "A", "start"), "1 0 0 0 1 0 0 0 1");
}

#[test]
fn fmi1_is_shown_in_fmi1_words() {
    let Some(feedthrough) = corpus("reference-fmus/1.0/cs/Feedthrough.fmu") else {
        return;
    };
    let text = info(&feedthrough);
    assert!(text.lines().next().unwrap().contains("(FMI 1.0, "));
    let table = variables(&text);
    assert_eq!(cell(&table, "time", "causality"), "internal");
    assert_eq!(
        cell(&table, "Float64_tunable_parameter", "causality"),
        "internal"
    );
    assert_eq!(
        cell(&table, "Float64_tunable_parameter", "variability"),
        "parameter"
    );
    assert_eq!(cell(&table, "Int32_input", "type"), "Integer");
}

fn info_json(path: &Path) -> serde_json::Value {
    let (code, stdout, stderr) = cosim(&["info", "--json", &path.display().to_string()]);
    assert_eq!(code, 0, "cosim info --json {}: {stderr}", path.display());
    serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("not JSON ({e}): {stdout}"))
}

/// A file of a zip archive, as text.
fn zip_text(archive: &Path, name: &str) -> String {
    let mut zip = zip::ZipArchive::new(std::fs::File::open(archive).unwrap()).unwrap();
    let mut text = String::new();
    std::io::Read::read_to_string(&mut zip.by_name(name).unwrap(), &mut text).unwrap();
    text
}

/// The platform folders under `binaries/` of a `.fmu`, sorted.
fn zip_platforms(archive: &Path) -> Vec<String> {
    let zip = zip::ZipArchive::new(std::fs::File::open(archive).unwrap()).unwrap();
    let mut platforms: Vec<String> = zip
        .file_names()
        .filter_map(|n| n.strip_prefix("binaries/")?.split_once('/'))
        .map(|(platform, _)| platform.to_owned())
        .collect();
    platforms.sort();
    platforms.dedup();
    platforms
}

/// `(name, value reference, type)` of every variable, and the interfaces, read from the
/// archive's model description by the model-description crate's reader of its version.
fn declared(archive: &Path) -> (Vec<(String, u32, String)>, Vec<String>) {
    let xml = zip_text(archive, "modelDescription.xml");
    if model_description::fmi3::is_fmi3(&xml) {
        let md = model_description::fmi3::ModelDescription3::from_xml(&xml).unwrap();
        let variables = md
            .model_variables
            .iter()
            .map(|v| {
                let vr = v.value_reference().unwrap();
                (v.name().to_owned(), vr, v.type_name().to_owned())
            })
            .collect();
        let mut interfaces = Vec::new();
        if md.co_simulation.is_some() {
            interfaces.push("CoSimulation".to_owned());
        }
        if md.model_exchange.is_some() {
            interfaces.push("ModelExchange".to_owned());
        }
        if md.scheduled_execution.is_some() {
            interfaces.push("ScheduledExecution".to_owned());
        }
        return (variables, interfaces);
    }
    let md = model_description::ModelDescription::from_xml(&xml).unwrap();
    let variables = md
        .model_variables
        .iter()
        .map(|v| {
            (
                v.name.clone(),
                v.value_reference,
                v.base_type().as_str().to_owned(),
            )
        })
        .collect();
    let mut interfaces = Vec::new();
    if md.co_simulation.is_some() {
        interfaces.push("CoSimulation".to_owned());
    }
    if md.model_exchange.is_some() {
        interfaces.push("ModelExchange".to_owned());
    }
    (variables, interfaces)
}

/// An FMU's part of `info --json` against its archive.
fn check_fmu_json(fmu: &serde_json::Value, archive: &Path) {
    let (variables, interfaces) = declared(archive);
    let listed = fmu["variables"].as_array().unwrap();
    assert_eq!(listed.len(), variables.len(), "{}", archive.display());
    for (v, (name, vr, type_name)) in listed.iter().zip(&variables) {
        assert_eq!(v["name"], name.as_str());
        assert_eq!(v["value_reference"], *vr, "{name}");
        assert_eq!(v["type"], type_name.as_str(), "{name}");
    }
    let kinds: Vec<&str> = fmu["interfaces"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i["type"].as_str().unwrap())
        .collect();
    assert_eq!(kinds, interfaces, "{}", archive.display());
    let platforms: Vec<&str> = fmu["platforms"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_str().unwrap())
        .collect();
    assert_eq!(platforms, zip_platforms(archive), "{}", archive.display());
}

#[test]
fn info_json_of_an_fmu_is_its_model_description() {
    for relative in [
        "TwoLinkArm.fmu",
        "fmi3/TwoLinkArm.fmu",
        "BacksteppingSMC.fmu",
    ] {
        let archive = built(relative);
        let document = info_json(&archive);
        assert_eq!(document["kind"], "fmu");
        check_fmu_json(&document, &archive);
    }
    let fmi3 = info_json(&built("fmi3/TwoLinkArm.fmu"));
    assert_eq!(fmi3["fmi_version"], "3.0");
    let binary = fmi3["binary"].as_str().unwrap();
    assert!(
        binary.ends_with("binaries/x86_64-linux/TwoLinkArm.so"),
        "{binary}"
    );
    assert!(fmi3["binary_problem"].is_null());
}

#[test]
fn info_json_gives_arrays_their_dimensions() {
    let Some(state_space) = corpus("reference-fmus/3.0/StateSpace.fmu") else {
        return;
    };
    let document = info_json(&state_space);
    check_fmu_json(&document, &state_space);
    let variables = document["variables"].as_array().unwrap();
    let named = |name: &str| variables.iter().find(|v| v["name"] == name).unwrap();
    let n = named("n")["value_reference"].clone();
    let m = named("m")["value_reference"].clone();
    assert_eq!(named("n")["causality"], "structuralParameter");
    let dims = named("B")["dimensions"].as_array().unwrap().clone();
    assert_eq!(dims.len(), 2);
    assert_eq!(dims[0]["value_reference"], n);
    assert_eq!(dims[0]["name"], "n");
    assert_eq!(dims[1]["value_reference"], m);
    assert_eq!(named("u")["dimensions"].as_array().unwrap().len(), 1);
    assert!(named("time")["dimensions"].as_array().unwrap().is_empty());
}

#[test]
fn info_json_of_an_ssp_is_its_structure() {
    let ssp = built("ArmControl.ssp");
    let document = info_json(&ssp);
    assert_eq!(document["kind"], "ssp");
    let ssd = zip_text(&ssp, "SystemStructure.ssd");
    let components = document["components"].as_array().unwrap();
    assert_eq!(components.len(), ssd.matches("<ssd:Component ").count());
    let connections = document["connections"].as_array().unwrap();
    assert_eq!(connections.len(), ssd.matches("<ssd:Connection ").count());
    assert!(connections
        .iter()
        .any(|c| c["from"] == "plant.q1" && c["to"] == "controller.q1"));
    let dir = tempfile::tempdir().unwrap();
    for c in components {
        let source = c["source"].as_str().unwrap();
        assert!(ssd.contains(&format!("source=\"{source}\"")), "{source}");
        // The component's FMU, taken out of the SSP, against its own description.
        let inner = dir.path().join(source.rsplit('/').next().unwrap());
        let mut zip = zip::ZipArchive::new(std::fs::File::open(&ssp).unwrap()).unwrap();
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(&mut zip.by_name(source).unwrap(), &mut bytes).unwrap();
        std::fs::write(&inner, bytes).unwrap();
        check_fmu_json(&c["fmu"], &inner);
    }
    let sets = document["parameter_sets"].as_array().unwrap();
    let names: Vec<&str> = sets.iter().map(|s| s["name"].as_str().unwrap()).collect();
    for figure in ["fig4", "fig5", "fig6", "fig7"] {
        assert!(names.contains(&figure), "{names:?}");
    }
}

#[test]
fn info_json_of_a_broken_archive_is_one_error_line_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let broken = dir.path().join("Broken.fmu");
    std::fs::write(&broken, b"not a zip archive").unwrap();
    let (code, stdout, stderr) = cosim(&["info", "--json", &broken.display().to_string()]);
    assert_ne!(code, 0);
    assert!(stdout.is_empty(), "{stdout}");
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "{stderr}");
    assert!(
        lines[0].starts_with("error: ") && lines[0].contains("Broken.fmu"),
        "{stderr}"
    );
}

/// The FMI 3.0 plant with `from` replaced by `to` in its model description, as a `.fmu`
/// in `dir`.
fn edited_fmi3_plant(dir: &Path, from: &str, to: &str) -> PathBuf {
    let source = built("fmi3/TwoLinkArm.fmu");
    let mut zip = zip::ZipArchive::new(std::fs::File::open(&source).unwrap()).unwrap();
    let path = dir.join("TwoLinkArm.fmu");
    let mut out = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
    for i in 0..zip.len() {
        let mut entry = zip.by_index(i).unwrap();
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(&mut entry, &mut bytes).unwrap();
        if entry.name() == "modelDescription.xml" {
            let text = String::from_utf8(bytes).unwrap();
            assert!(text.contains(from), "{from:?}");
            bytes = text.replacen(from, to, 1).into_bytes();
        }
        out.start_file(entry.name(), zip::write::SimpleFileOptions::default())
            .unwrap();
        std::io::Write::write_all(&mut out, &bytes).unwrap();
    }
    out.finish().unwrap();
    path
}

#[test]
fn an_fmi3_fmu_that_cannot_save_its_state_is_refused_in_fmi3_words() {
    for (interface, element) in [("cs", "<CoSimulation "), ("me", "<ModelExchange ")] {
        let dir = tempfile::tempdir().unwrap();
        // The flag of that interface's element only.
        let xml = zip_text(&built("fmi3/TwoLinkArm.fmu"), "modelDescription.xml");
        let start = xml.find(element).unwrap();
        let tag = &xml[start..start + xml[start..].find('>').unwrap()];
        let fmu = edited_fmi3_plant(
            dir.path(),
            tag,
            &tag.replace(
                "canGetAndSetFMUState=\"true\"",
                "canGetAndSetFMUState=\"false\"",
            ),
        );
        let out = dir.path().join("r.csv");
        let (code, _, stderr) = cosim(&[
            "run",
            &fmu.display().to_string(),
            "--interface-type",
            interface,
            "--adaptive",
            "1e-6",
            "--output-interval",
            "0.01",
            "--stop",
            "0.02",
            "--out",
            &out.display().to_string(),
        ]);
        assert_ne!(code, 0, "{interface}: {stderr}");
        assert!(
            stderr.contains("(canGetAndSetFMUState is not true)"),
            "{interface}: {stderr}"
        );
        assert!(
            !stderr.contains("fmi2") && !stderr.contains("FMUstate"),
            "{interface}: FMI 2.0's words: {stderr}"
        );
        assert!(!out.exists());
    }
}

#[test]
fn fmi3_clocks_binaries_and_fixed_arrays_are_shown_as_declared() {
    let dir = tempfile::tempdir().unwrap();
    let xml = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Kinds" instantiationToken="{0b5d9b52-0000-4000-8000-000000000004}">
  <CoSimulation modelIdentifier="Kinds"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float32 name="v" valueReference="1" causality="output" variability="continuous">
      <Dimension start="2"/>
    </Float32>
    <Clock name="tick" valueReference="2" causality="input" intervalVariability="constant"/>
    <Binary name="blob" valueReference="3" causality="parameter" variability="fixed">
      <Start value="cafe"/>
    </Binary>
    <Int16 name="k" valueReference="4" causality="parameter"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1"/>
  </ModelStructure>
</fmiModelDescription>
"#;
    let fmu = dir.path().join("Kinds.fmu");
    let mut zip = zip::ZipWriter::new(std::fs::File::create(&fmu).unwrap());
    zip.start_file(
        "modelDescription.xml",
        zip::write::SimpleFileOptions::default(),
    )
    .unwrap();
    std::io::Write::write_all(&mut zip, xml.as_bytes()).unwrap();
    zip.finish().unwrap();
    let table = variables(&info(&fmu));
    assert_eq!(cell(&table, "v", "type"), "Float32[2]");
    assert_eq!(cell(&table, "tick", "type"), "Clock");
    assert_eq!(cell(&table, "tick", "variability"), "discrete");
    assert_eq!(cell(&table, "blob", "type"), "Binary");
    assert_eq!(cell(&table, "blob", "start"), "cafe");
    // A parameter without a variability is fixed.
    assert_eq!(cell(&table, "k", "variability"), "fixed");
    let document = info_json(&fmu);
    let v = &document["variables"][1];
    assert_eq!(v["name"], "v");
    assert_eq!(v["dimensions"], serde_json::json!([2]));
    assert_eq!(document["variables"][2]["type"], "Clock");
    assert!(document["binary"].is_null());
    assert!(document["binary_problem"]
        .as_str()
        .unwrap()
        .contains("Kinds.so"));
}
