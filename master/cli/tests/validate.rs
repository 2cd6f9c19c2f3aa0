//! `cosim validate` over FMUs and SSPs broken on purpose, each giving its problem line, and
//! over the FMUs of `cargo xtask fmus` (without them the tests fail and say so), which have
//! none. The comparison with fmpy over the third-party corpus is
//! `tests/python/test_validate.py`.

// Test helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::{Read, Write};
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

struct Validated {
    code: i32,
    /// The problem lines, without the count.
    problems: Vec<String>,
    last: String,
    stderr: String,
}

fn validate(path: &Path) -> Validated {
    let out = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .args(["validate", &path.display().to_string()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let mut lines: Vec<String> = stdout.lines().map(str::to_owned).collect();
    let last = lines.pop().unwrap_or_default();
    Validated {
        code: out.status.code().unwrap_or(-1),
        problems: lines,
        last,
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// The entries of a zip archive, in order.
fn entries(archive: &Path) -> Vec<(String, Vec<u8>)> {
    let mut zip = zip::ZipArchive::new(std::fs::File::open(archive).unwrap()).unwrap();
    (0..zip.len())
        .map(|i| {
            let mut entry = zip.by_index(i).unwrap();
            let mut bytes = Vec::new();
            entry.read_to_end(&mut bytes).unwrap();
            (entry.name().to_owned(), bytes)
        })
        .collect()
}

fn write_zip(path: &Path, entries: &[(String, Vec<u8>)]) {
    let mut zip = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    for (name, bytes) in entries {
        zip.start_file(name.as_str(), zip::write::SimpleFileOptions::default())
            .unwrap();
        zip.write_all(bytes).unwrap();
    }
    zip.finish().unwrap();
}

/// The library of the FMI 2.0 plant: a binary that exports every FMI 2.0 function.
fn fmi2_library() -> Vec<u8> {
    entries(&built("TwoLinkArm.fmu"))
        .into_iter()
        .find(|(n, _)| n.ends_with(".so"))
        .unwrap()
        .1
}

/// A small, valid FMI 2.0 Co-Simulation description: `y = k u`.
const GAIN: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Gain" guid="{0b5d9b52-0000-4000-8000-000000000001}">
  <CoSimulation modelIdentifier="Gain"/>
  <UnitDefinitions><Unit name="m"/></UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real unit="m" start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="calculated"><Real unit="m"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="2" causality="parameter" variability="fixed"><Real start="2"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies="1"/></Outputs>
    <InitialUnknowns><Unknown index="2"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"#;

/// `GAIN` with every `(from, to)` replaced (each must occur), as `Gain.fmu` with the FMI 2.0
/// library as `binaries/linux64/Gain.so`, or with `binary` in its place.
fn gain(
    dir: &Path,
    name: &str,
    edits: &[(&str, &str)],
    binary: Option<(&str, Vec<u8>)>,
) -> PathBuf {
    let mut xml = GAIN.to_owned();
    for (from, to) in edits {
        assert!(xml.contains(from), "{from:?} is not in the description");
        xml = xml.replacen(from, to, 1);
    }
    let (binary_name, bytes) = binary.unwrap_or(("binaries/linux64/Gain.so", fmi2_library()));
    let path = dir.join(format!("{name}.fmu"));
    write_zip(
        &path,
        &[
            ("modelDescription.xml".to_owned(), xml.into_bytes()),
            (binary_name.to_owned(), bytes),
        ],
    );
    path
}

fn assert_problems(v: &Validated, expected: &[&str]) {
    assert_eq!(v.code, 1, "exit status; stdout problems {:?}", v.problems);
    for e in expected {
        assert!(
            v.problems.iter().any(|p| p.contains(e)),
            "no problem line contains {e:?}: {:#?}",
            v.problems
        );
    }
    let count = v.problems.len();
    let said = if count == 1 {
        "1 problem was found".to_owned()
    } else {
        format!("{count} problems were found")
    };
    assert_eq!(v.last, said);
}

#[test]
fn our_fmus_and_systems_have_no_problems() {
    for relative in [
        "TwoLinkArm.fmu",
        "BacksteppingSMC.fmu",
        "fmi3/TwoLinkArm.fmu",
        "fmi3/BacksteppingSMC.fmu",
        "ArmControl.ssp",
        "ArmControlME.ssp",
        "fmi3/ArmControl.ssp",
    ] {
        let v = validate(&built(relative));
        assert_eq!(v.code, 0, "{relative}: {:#?} {}", v.problems, v.stderr);
        assert!(v.problems.is_empty(), "{relative}: {:#?}", v.problems);
        assert_eq!(v.last, "No problems found", "{relative}");
    }
}

#[test]
fn the_hand_written_description_has_no_problems() {
    let dir = tempfile::tempdir().unwrap();
    let v = validate(&gain(dir.path(), "Gain", &[], None));
    assert_eq!(v.code, 0, "{:#?}", v.problems);
    assert_eq!(v.last, "No problems found");
}

/// A broken variant: its name, the edits of `GAIN` that make it, the problem line expected.
type Case<'a> = (&'a str, &'a [(&'a str, &'a str)], &'a str);

#[test]
fn each_broken_description_gives_its_problem_line() {
    let dir = tempfile::tempdir().unwrap();
    let cases: &[Case] = &[
        (
            "duplicate_name",
            &[(r#"name="k""#, r#"name="u""#)],
            r#"modelDescription.xml: variable name "u" is used twice"#,
        ),
        (
            "input_without_start",
            &[(r#"<Real unit="m" start="0"/>"#, r#"<Real unit="m"/>"#)],
            r#"variable "u" (causality="input") needs a start value"#,
        ),
        (
            "calculated_with_start",
            &[(
                r#"initial="calculated"><Real unit="m"/>"#,
                r#"initial="calculated"><Real unit="m" start="1"/>"#,
            )],
            r#"variable "y" (initial="calculated") must not have a start value"#,
        ),
        (
            "continuous_parameter",
            &[(
                r#"causality="parameter" variability="fixed""#,
                r#"causality="parameter" variability="continuous""#,
            )],
            r#"variable "k": causality="parameter" with variability="continuous" is not allowed by FMI 2.0"#,
        ),
        (
            "exact_calculated_output",
            &[
                (r#"initial="calculated""#, r#"initial="exact""#),
                (r#"<Real unit="m"/>"#, r#"<Real unit="m" start="0"/>"#),
            ],
            "ModelStructure/InitialUnknowns lists \"y\", which it must not",
        ),
        (
            "output_not_in_outputs",
            &[(
                r#"<Outputs><Unknown index="2" dependencies="1"/></Outputs>"#,
                "",
            )],
            r#"output "y" (index 2) is missing from ModelStructure/Outputs"#,
        ),
        (
            "outputs_index_out_of_range",
            &[(
                r#"<Unknown index="2" dependencies="1"/>"#,
                r#"<Unknown index="7" dependencies="1"/>"#,
            )],
            "ModelStructure/Outputs: index 7 is outside 1..=3",
        ),
        (
            "undeclared_unit",
            &[(
                r#"<Real unit="m" start="0"/>"#,
                r#"<Real unit="km" start="0"/>"#,
            )],
            r#"variable "u" uses unit "km", which UnitDefinitions does not declare"#,
        ),
        (
            "undeclared_type",
            &[(
                r#"<Real start="2"/>"#,
                r#"<Real declaredType="Gain" start="2"/>"#,
            )],
            r#"variable "k" has declaredType="Gain", which is not defined"#,
        ),
        (
            "stop_before_start",
            &[(r#"stopTime="1""#, r#"stopTime="-1""#)],
            "default experiment: stopTime -1 is before startTime 0",
        ),
        (
            "derivative_of_nothing",
            &[(
                r#"<Real start="2"/>"#,
                r#"<Real start="2" derivative="9"/>"#,
            )],
            r#"variable "k": derivative="9" names no variable"#,
        ),
        (
            "no_interface",
            &[(r#"<CoSimulation modelIdentifier="Gain"/>"#, "")],
            r#"model "Gain" has neither a CoSimulation nor a ModelExchange element"#,
        ),
    ];
    for (name, edits, expected) in cases {
        let v = validate(&gain(dir.path(), name, edits, None));
        assert_problems(&v, &[expected]);
        assert!(
            v.problems.iter().all(|p| p.starts_with(&format!(
                "{}",
                dir.path().join(format!("{name}.fmu")).display()
            ))),
            "{name}: every line names the FMU: {:#?}",
            v.problems
        );
    }
}

#[test]
fn every_problem_is_listed_not_only_the_first() {
    let dir = tempfile::tempdir().unwrap();
    let v = validate(&gain(
        dir.path(),
        "Many",
        &[
            (r#"name="k""#, r#"name="u""#),
            (r#"stopTime="1""#, r#"stopTime="-1""#),
            (r#"<Real unit="m" start="0"/>"#, r#"<Real unit="km"/>"#),
        ],
        None,
    ));
    assert_problems(
        &v,
        &[
            r#"variable name "u" is used twice"#,
            "stopTime -1 is before startTime 0",
            r#"uses unit "km""#,
            r#"variable "u" (causality="input") needs a start value"#,
        ],
    );
    assert_eq!(v.problems.len(), 4, "{:#?}", v.problems);
}

#[test]
fn binaries_are_checked_without_loading_them() {
    let dir = tempfile::tempdir().unwrap();
    let other = gain(
        dir.path(),
        "Elsewhere",
        &[],
        Some(("binaries/linux64/Other.so", fmi2_library())),
    );
    assert_problems(
        &validate(&other),
        &[r#"binaries/linux64/Gain.so is missing (the CoSimulation modelIdentifier is "Gain")"#],
    );
    // The FMI 3.0 plant's library exports fmi3 functions, none of FMI 2.0's.
    let fmi3_library = entries(&built("fmi3/TwoLinkArm.fmu"))
        .into_iter()
        .find(|(n, _)| n.ends_with(".so"))
        .unwrap()
        .1;
    let wrong = gain(
        dir.path(),
        "WrongVersion",
        &[],
        Some(("binaries/linux64/Gain.so", fmi3_library)),
    );
    let v = validate(&wrong);
    assert_problems(
        &v,
        &["binaries/linux64/Gain.so does not export fmi2GetTypesPlatform, fmi2GetVersion"],
    );
    assert!(
        v.problems[0].ends_with("(FMI 2.0 CoSimulation needs them)"),
        "{:?}",
        v.problems
    );
    assert!(v.problems[0].contains("fmi2DoStep"), "{:?}", v.problems);
    let text = gain(
        dir.path(),
        "NotElf",
        &[],
        Some(("binaries/linux64/Gain.so", b"not a library".to_vec())),
    );
    assert_problems(
        &validate(&text),
        &["binaries/linux64/Gain.so is not an ELF file, not a shared library"],
    );
}

#[test]
fn an_archive_that_is_no_fmu_is_one_problem_and_no_crash() {
    let dir = tempfile::tempdir().unwrap();
    let garbage = dir.path().join("Garbage.fmu");
    std::fs::write(&garbage, b"this is not a zip archive").unwrap();
    let v = validate(&garbage);
    assert_problems(&v, &["Garbage.fmu: not a ZIP archive"]);
    assert_eq!(v.problems.len(), 1);
    assert!(v.stderr.is_empty(), "{}", v.stderr);
    let empty = dir.path().join("Empty.fmu");
    write_zip(
        &empty,
        &[("binaries/linux64/Gain.so".to_owned(), fmi2_library())],
    );
    let v = validate(&empty);
    assert_problems(&v, &["modelDescription.xml"]);
    assert_eq!(v.problems.len(), 1, "{:#?}", v.problems);
}

#[test]
fn a_missing_path_is_one_error_line() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("Missing.fmu");
    let v = validate(&missing);
    assert_ne!(v.code, 0);
    assert_ne!(v.code, 1, "1 says problems were found");
    assert!(v.problems.is_empty() && v.last.is_empty());
    let lines: Vec<&str> = v.stderr.lines().collect();
    assert_eq!(lines.len(), 1, "{}", v.stderr);
    assert!(lines[0].starts_with("error: ") && lines[0].contains("Missing.fmu"));
}

#[test]
fn fmi3_descriptions_are_judged_by_fmi3s_rules_in_its_words() {
    let dir = tempfile::tempdir().unwrap();
    let xml = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Gain3" instantiationToken="{0b5d9b52-0000-4000-8000-000000000003}">
  <CoSimulation modelIdentifier="Gain3"/>
  <ModelVariables>
    <Float64 name="u" valueReference="1" causality="input" start="0"/>
    <Int8 name="n" valueReference="1" causality="output" variability="continuous"/>
    <UInt64 name="s" valueReference="2" causality="structuralParameter" variability="continuous" start="3"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1"/>
    <InitialUnknown valueReference="1"/>
  </ModelStructure>
</fmiModelDescription>
"#;
    let fmu = dir.path().join("Gain3.fmu");
    write_zip(
        &fmu,
        &[("modelDescription.xml".to_owned(), xml.as_bytes().to_vec())],
    );
    let v = validate(&fmu);
    assert_problems(
        &v,
        &[
            "value reference 1 is used by both `u` and `n`",
            r#"variable "n" is Int8 and cannot have variability="continuous" (only Float32 and Float64 can)"#,
            r#"variable "s": causality="structuralParameter" with variability="continuous" is not allowed by FMI 3.0"#,
            r#"0 variables have causality="independent"; FMI 3.0 requires exactly one"#,
            "no binaries/ platform folder and no sources/",
        ],
    );
    assert!(
        !v.problems
            .iter()
            .any(|p| p.contains("FMI 2.0") || p.contains("fmi2")),
        "{:#?}",
        v.problems
    );
}

/// `ArmControl.ssp` rewritten: `ssd` edits the SSD, `replace` swaps an entry (or drops it
/// when `None`).
fn arm_control(
    dir: &Path,
    name: &str,
    ssd: &[(&str, &str)],
    replace: &[(&str, Option<Vec<u8>>)],
) -> PathBuf {
    let mut out = Vec::new();
    for (entry, bytes) in entries(&built("ArmControl.ssp")) {
        if let Some((_, with)) = replace.iter().find(|(n, _)| *n == entry) {
            if let Some(with) = with {
                out.push((entry, with.clone()));
            }
            continue;
        }
        if entry == "SystemStructure.ssd" {
            let mut text = String::from_utf8(bytes).unwrap();
            for (from, to) in ssd {
                assert!(text.contains(from), "{from:?} is not in the SSD");
                text = text.replacen(from, to, 1);
            }
            out.push((entry, text.into_bytes()));
        } else {
            out.push((entry, bytes));
        }
    }
    let path = dir.join(format!("{name}.ssp"));
    write_zip(&path, &out);
    path
}

#[test]
fn an_ssps_structure_and_its_fmus_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    let ssd = String::from_utf8(
        entries(&built("ArmControl.ssp"))
            .into_iter()
            .find(|(n, _)| n == "SystemStructure.ssd")
            .unwrap()
            .1,
    )
    .unwrap();
    // One connection to a component that does not exist, one element misspelled.
    let first_end = ssd
        .split("endElement=\"")
        .nth(1)
        .and_then(|rest| rest.split('"').next())
        .unwrap()
        .to_owned();
    let broken = arm_control(
        dir.path(),
        "Broken",
        &[
            (
                &format!("endElement=\"{first_end}\""),
                "endElement=\"nobody\"",
            ),
            ("<ssd:DefaultExperiment", "<ssd:DefaultExperimnt"),
        ],
        &[],
    );
    let v = validate(&broken);
    assert_problems(&v, &["there is no component `nobody`", "unknown element"]);
    // The plant's FMU missing from the archive, the controller's with a broken description.
    let controller = entries(&built("BacksteppingSMC.fmu"))
        .into_iter()
        .map(|(n, bytes)| {
            if n == "modelDescription.xml" {
                let text = String::from_utf8(bytes).unwrap();
                let edited = text.replacen("unit=\"rad\"", "unit=\"radians\"", 1);
                assert_ne!(edited, text);
                (n, edited.into_bytes())
            } else {
                (n, bytes)
            }
        })
        .collect::<Vec<_>>();
    let controller_path = dir.path().join("BacksteppingSMC.fmu");
    write_zip(&controller_path, &controller);
    let partial = arm_control(
        dir.path(),
        "Partial",
        &[],
        &[
            ("resources/TwoLinkArm.fmu", None),
            (
                "resources/BacksteppingSMC.fmu",
                Some(std::fs::read(&controller_path).unwrap()),
            ),
        ],
    );
    let v = validate(&partial);
    let shown = partial.display().to_string();
    assert_problems(
        &v,
        &[
            "TwoLinkArm.fmu",
            &format!("BacksteppingSMC.fmu in {shown}: modelDescription.xml: variable"),
            "uses unit \"radians\", which UnitDefinitions does not declare",
        ],
    );
}
