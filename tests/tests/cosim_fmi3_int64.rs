//! Needs the third-party FMU corpus beside the checkout (`../shared/fmus`, or `COSIM_CORPUS`):
//! the FMI 3.0 Reference FMU Feedthrough and its input and output files. Where it is absent
//! every test here says so and passes, unless CI=true, where its absence fails them.
//!
//! FMI 3.0's UInt32, Int64 and UInt64 in full range: driven from the Reference input file,
//! passed over connections and recorded as exact integer text; the Reference FMU's own output
//! file matched; a connection to a narrower type, an input cell out of range and a MAT file
//! asked to hold what a double cannot are each refused in one line naming the value.

use std::fs;
use std::path::{Path, PathBuf};

use fmu_tests::reference::{column, corpus, table};
use fmu_tests::systems::{cosim, entries, SspBuilder};

fn run_ok(args: &[String]) {
    let outcome = cosim(args);
    assert_eq!(outcome.code, Some(0), "{args:?}: {}", outcome.stderr);
}

const WIDE: [&str; 3] = ["UInt32", "Int64", "UInt64"];

/// Driven by the Reference input file, every integer output is the input it feeds through,
/// to the last digit: the file's first row before t = 1, its second from then on (an input
/// file holds integers).
#[test]
fn the_reference_input_file_comes_back_exactly_in_full_range() {
    let Some(root) = corpus() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.csv");
    let input = root.join("results/Feedthrough/Feedthrough_in.csv");
    run_ok(&[
        "run".into(),
        root.join("3.0/Feedthrough.fmu").display().to_string(),
        "--step".into(),
        "0.1".into(),
        "--input".into(),
        input.display().to_string(),
        "--out".into(),
        out.display().to_string(),
    ]);
    let result = table(&out);
    let given = table(&input);
    let times = column(&result, "time");
    assert_eq!(times.len(), 21, "{times:?}");
    for ty in ["Int8", "UInt8", "Int16", "UInt16", "Int32"]
        .into_iter()
        .chain(WIDE)
    {
        let inputs = column(&given, &format!("{ty}_input"));
        let outputs = column(&result, &format!("{ty}_output"));
        for (t, value) in times.iter().zip(&outputs) {
            let expected = if t.parse::<f64>().unwrap() < 1.0 {
                &inputs[0]
            } else {
                &inputs[1]
            };
            assert_eq!(value, expected, "{ty}_output at t = {t}");
        }
    }
    // The extremes themselves, so a test that compared two wrong columns still fails.
    let last = result.1.last().unwrap().join(",");
    for extreme in ["4294967295", "9223372036854775807", "18446744073709551615"] {
        assert!(last.contains(extreme), "{extreme} not in {last}");
    }
    let first = result.1[0].join(",");
    assert!(first.contains("-9223372036854775808"), "{first}");
}

/// Without an input file the run is the Reference FMU's own default experiment: its integer
/// columns are the Reference output file's, text for text.
#[test]
fn the_reference_output_file_is_matched_for_the_integer_columns() {
    let Some(root) = corpus() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.csv");
    run_ok(&[
        "run".into(),
        root.join("3.0/Feedthrough.fmu").display().to_string(),
        "--step".into(),
        "0.1".into(),
        "--out".into(),
        out.display().to_string(),
    ]);
    let result = table(&out);
    let reference = table(&root.join("results/Feedthrough/Feedthrough_out.csv"));
    assert_eq!(result.1.len(), reference.1.len());
    for ty in ["Int8", "UInt8", "Int16", "UInt16", "Int32"]
        .into_iter()
        .chain(WIDE)
    {
        let name = format!("{ty}_output");
        assert_eq!(column(&result, &name), column(&reference, &name), "{name}");
    }
}

/// Two Feedthroughs in an SSP: `a` driven by a file, `b` by `a` over connections.
fn pair(root: &Path, dir: &Path, connections: &[(&str, &str)]) -> PathBuf {
    let ssp = dir.join("pair");
    fs::create_dir_all(ssp.join("resources")).unwrap();
    fs::copy(
        root.join("3.0/Feedthrough.fmu"),
        ssp.join("resources/Feedthrough.fmu"),
    )
    .unwrap();
    let mut builder = SspBuilder::new()
        .component("a", "Feedthrough.fmu")
        .component("b", "Feedthrough.fmu");
    for (from, to) in connections {
        builder = builder.connect(from, to);
    }
    fs::write(ssp.join("SystemStructure.ssd"), builder.ssd()).unwrap();
    ssp
}

/// 2^40, the Int64 extremes and 2^64 - 1 pass from an output to a connected input unchanged.
#[test]
fn wide_values_cross_a_connection_exactly() {
    let Some(root) = corpus() else { return };
    let dir = tempfile::tempdir().unwrap();
    let ssp = pair(
        &root,
        dir.path(),
        &[
            ("a.Int64_output", "b.Int64_input"),
            ("a.UInt64_output", "b.UInt64_input"),
            ("a.UInt32_output", "b.UInt32_input"),
        ],
    );
    let input = dir.path().join("in.csv");
    fs::write(
        &input,
        "time,a.Int64_input,a.UInt64_input,a.UInt32_input\n\
         0,1099511627776,18446744073709551615,4294967295\n\
         1,-9223372036854775808,9007199254740993,0\n",
    )
    .unwrap();
    let out = dir.path().join("out.csv");
    run_ok(&[
        "run".into(),
        ssp.display().to_string(),
        "--stop".into(),
        "2".into(),
        "--step".into(),
        "0.5".into(),
        "--input".into(),
        input.display().to_string(),
        "--variables".into(),
        "b.Int64_output,b.UInt64_output,b.UInt32_output".into(),
        "--out".into(),
        out.display().to_string(),
    ]);
    let text = fs::read_to_string(&out).unwrap();
    assert_eq!(
        text,
        "time,b.Int64_output,b.UInt64_output,b.UInt32_output\n\
         0.0,1099511627776,18446744073709551615,4294967295\n\
         0.5,1099511627776,18446744073709551615,4294967295\n\
         1.0,-9223372036854775808,9007199254740993,0\n\
         1.5,-9223372036854775808,9007199254740993,0\n\
         2.0,-9223372036854775808,9007199254740993,0\n"
    );
}

/// `cosim run` with `args` must fail with one error line holding every one of `named`, and
/// leave no file in `dir` that was not there before.
fn refused(dir: &Path, args: &[String], named: &[&str]) {
    let before = entries(dir);
    let outcome = cosim(args);
    assert_eq!(outcome.code, Some(1), "{}", outcome.stderr);
    let errors = outcome.error_lines();
    assert_eq!(errors.len(), 1, "{}", outcome.stderr);
    for name in named {
        assert!(errors[0].contains(name), "{name} not in {}", errors[0]);
    }
    assert_eq!(entries(dir), before, "a refused run left a file behind");
}

/// Int64 into Int32 could not hold every value: refused when the system is loaded.
#[test]
fn a_connection_to_a_narrower_integer_is_refused_at_load() {
    let Some(root) = corpus() else { return };
    let dir = tempfile::tempdir().unwrap();
    let ssp = pair(&root, dir.path(), &[("a.Int64_output", "b.Int32_input")]);
    let out = dir.path().join("out.csv");
    refused(
        dir.path(),
        &[
            "run".into(),
            ssp.display().to_string(),
            "--stop".into(),
            "1".into(),
            "--step".into(),
            "0.5".into(),
            "--out".into(),
            out.display().to_string(),
        ],
        &["a.Int64_output", "b.Int32_input", "Int64"],
    );
}

/// A cell beyond the input's type is named where the file is read, never wrapped or
/// rounded.
#[test]
fn an_input_cell_out_of_range_is_refused_naming_it() {
    let Some(root) = corpus() else { return };
    let dir = tempfile::tempdir().unwrap();
    let fmu = root.join("3.0/Feedthrough.fmu").display().to_string();
    for (column, cell) in [
        ("UInt64_input", "18446744073709551616"),
        ("Int64_input", "-9223372036854775809"),
        ("UInt32_input", "-1"),
        // A double above 2^53 may already have lost digits.
        ("Int64_input", "1e17"),
    ] {
        let input = dir.path().join("in.csv");
        fs::write(&input, format!("time,{column}\n0,{cell}\n")).unwrap();
        let out = dir.path().join("out.csv");
        refused(
            dir.path(),
            &[
                "run".into(),
                fmu.clone(),
                "--step".into(),
                "0.1".into(),
                "--input".into(),
                input.display().to_string(),
                "--out".into(),
                out.display().to_string(),
            ],
            // Refused reading the file, before any FMU is given the value.
            &["in.csv", "row 2", column, cell],
        );
    }
}

/// MAT v4 holds doubles: a 64-bit value beyond 2^53 is refused, naming it and its time,
/// and no MAT file is left; values a double holds exactly are written.
#[test]
fn a_mat_file_refuses_what_a_double_cannot_hold() {
    let Some(root) = corpus() else { return };
    let dir = tempfile::tempdir().unwrap();
    let fmu = root.join("3.0/Feedthrough.fmu").display().to_string();
    let input = root.join("results/Feedthrough/Feedthrough_in.csv");
    let out = dir.path().join("out.mat");
    refused(
        dir.path(),
        &[
            "run".into(),
            fmu.clone(),
            "--step".into(),
            "0.1".into(),
            "--input".into(),
            input.display().to_string(),
            "--out".into(),
            out.display().to_string(),
        ],
        &["-9223372036854775808", "t = 0", "2^53"],
    );
    run_ok(&[
        "run".into(),
        fmu,
        "--step".into(),
        "0.1".into(),
        "--out".into(),
        out.display().to_string(),
    ]);
    assert!(out.is_file());
}

/// `--param` gives an undriven Int64 input its start in full range.
#[test]
fn a_param_sets_a_wide_input_exactly() {
    let Some(root) = corpus() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.csv");
    run_ok(&[
        "run".into(),
        root.join("3.0/Feedthrough.fmu").display().to_string(),
        "--stop".into(),
        "0.2".into(),
        "--step".into(),
        "0.1".into(),
        "--param".into(),
        "Int64_input=-1099511627776".into(),
        "--param".into(),
        "UInt64_input=18446744073709551614".into(),
        "--variables".into(),
        "Int64_output,UInt64_output".into(),
        "--out".into(),
        out.display().to_string(),
    ]);
    assert_eq!(
        fs::read_to_string(&out).unwrap(),
        "time,Int64_output,UInt64_output\n\
         0.0,-1099511627776,18446744073709551614\n\
         0.1,-1099511627776,18446744073709551614\n\
         0.2,-1099511627776,18446744073709551614\n"
    );
}

/// A negative Int64 into a UInt64 input stops the run at that value, never wraps it.
#[test]
fn a_value_out_of_the_inputs_range_stops_the_run_naming_it() {
    let Some(root) = corpus() else { return };
    let dir = tempfile::tempdir().unwrap();
    let ssp = pair(&root, dir.path(), &[("a.Int64_output", "b.UInt64_input")]);
    let input = dir.path().join("in.csv");
    fs::write(&input, "time,a.Int64_input\n0,5\n1,-3\n").unwrap();
    let out = dir.path().join("out.csv");
    let args: Vec<String> = vec![
        "run".into(),
        ssp.display().to_string(),
        "--stop".into(),
        "2".into(),
        "--step".into(),
        "0.5".into(),
        "--input".into(),
        input.display().to_string(),
        "--out".into(),
        out.display().to_string(),
    ];
    let outcome = cosim(&args);
    assert_eq!(outcome.code, Some(1), "{}", outcome.stderr);
    let errors = outcome.error_lines();
    assert_eq!(errors.len(), 1, "{}", outcome.stderr);
    for name in ["t = 1", "-3", "UInt64_input"] {
        assert!(errors[0].contains(name), "{name} not in {}", errors[0]);
    }
    assert!(!out.exists(), "a failed run replaced its results file");
}

/// A scenario acts on wide inputs in full range (an override to UInt64's maximum, a bias on
/// Int64's minimum), and a value past the type's range is refused in one line naming the
/// file's event; an isolated run writes the in-process bytes, wide values included.
#[test]
fn scenarios_and_isolation_carry_wide_values() {
    let Some(root) = corpus() else { return };
    let dir = tempfile::tempdir().unwrap();
    let fmu = root.join("3.0/Feedthrough.fmu").display().to_string();
    let scenario = dir.path().join("actions.json");
    fs::write(
        &scenario,
        r#"{"events": [
            {"time": 0.5, "model": "Feedthrough", "variable": "UInt64_input",
             "action": "override", "value": 18446744073709551615},
            {"time": 1.0, "model": "Feedthrough", "variable": "Int64_input",
             "action": "bias", "value": 1}]}"#,
    )
    .unwrap();
    let out = dir.path().join("out.csv");
    let base: Vec<String> = vec![
        "run".into(),
        fmu,
        "--stop".into(),
        "1.5".into(),
        "--step".into(),
        "0.5".into(),
        "--param".into(),
        "Int64_input=-9223372036854775808".into(),
        "--variables".into(),
        "Int64_output,UInt64_output".into(),
        "--out".into(),
        out.display().to_string(),
    ];
    let with = |extra: &[&str]| {
        let mut args = base.clone();
        args.extend(extra.iter().map(|s| s.to_string()));
        args
    };
    run_ok(&with(&["--scenario", scenario.to_str().unwrap()]));
    let t = table(&out);
    assert_eq!(
        column(&t, "UInt64_output"),
        [
            "0",
            "18446744073709551615",
            "18446744073709551615",
            "18446744073709551615"
        ]
    );
    assert_eq!(
        column(&t, "Int64_output"),
        [
            "-9223372036854775808",
            "-9223372036854775808",
            "-9223372036854775807",
            "-9223372036854775807"
        ]
    );
    let in_process = fs::read(&out).unwrap();
    run_ok(&with(&[
        "--scenario",
        scenario.to_str().unwrap(),
        "--isolate",
    ]));
    assert_eq!(
        fs::read(&out).unwrap(),
        in_process,
        "--isolate changed the bytes"
    );
    fs::remove_file(&out).unwrap();
    fs::write(
        &scenario,
        r#"{"events": [{"time": 0.5, "model": "Feedthrough", "variable": "UInt32_input",
            "action": "override", "value": 4294967296}]}"#,
    )
    .unwrap();
    refused(
        dir.path(),
        &with(&["--scenario", scenario.to_str().unwrap()]),
        &["4294967296", "UInt32_input", "actions.json"],
    );
}

/// SSP 1.0 has one integer connector type: an SSD that declares the Int64 connectors
/// `Integer` is a valid system, and the value still crosses in full range.
#[test]
fn an_ssd_integer_connector_stands_for_int64() {
    let Some(root) = corpus() else { return };
    let dir = tempfile::tempdir().unwrap();
    let ssp = pair(&root, dir.path(), &[("a.Int64_output", "b.Int64_input")]);
    let ssd = ssp.join("SystemStructure.ssd");
    let text = fs::read_to_string(&ssd).unwrap();
    let declared = |name: &str, kind: &str, connector: &str| {
        format!(
            "<ssd:Component name=\"{name}\" type=\"application/x-fmu-sharedlibrary\" \
             source=\"resources/Feedthrough.fmu\"><ssd:Connectors>\
             <ssd:Connector name=\"{connector}\" kind=\"{kind}\"><ssc:Integer/></ssd:Connector>\
             </ssd:Connectors></ssd:Component>"
        )
    };
    let plain = |name: &str| {
        format!(
            "<ssd:Component name=\"{name}\" type=\"application/x-fmu-sharedlibrary\" \
             source=\"resources/Feedthrough.fmu\"/>"
        )
    };
    let edited = text
        .replace(&plain("a"), &declared("a", "output", "Int64_output"))
        .replace(&plain("b"), &declared("b", "input", "Int64_input"))
        .replace(
            "xmlns:ssd=",
            "xmlns:ssc=\"http://ssp-standard.org/SSP1/SystemStructureCommon\" xmlns:ssd=",
        );
    assert_ne!(edited, text);
    fs::write(&ssd, edited).unwrap();
    let input = dir.path().join("in.csv");
    fs::write(&input, "time,a.Int64_input\n0,1099511627776\n").unwrap();
    let out = dir.path().join("out.csv");
    run_ok(&[
        "run".into(),
        ssp.display().to_string(),
        "--stop".into(),
        "0.5".into(),
        "--step".into(),
        "0.5".into(),
        "--input".into(),
        input.display().to_string(),
        "--variables".into(),
        "b.Int64_output".into(),
        "--out".into(),
        out.display().to_string(),
    ]);
    assert_eq!(
        fs::read_to_string(&out).unwrap(),
        "time,b.Int64_output\n0.0,1099511627776\n0.5,1099511627776\n"
    );
}
