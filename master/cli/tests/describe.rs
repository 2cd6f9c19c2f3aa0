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
