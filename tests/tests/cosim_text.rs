//! Needs the third-party FMU corpus beside the checkout (`../shared/fmus`, or `COSIM_CORPUS`):
//! the Reference FMU Feedthrough in FMI 1.0, 2.0 and 3.0 and its output file. Where it is
//! absent every test here says so and passes, unless CI=true, where its absence fails them.
//!
//! String and FMI 3.0 Binary variables are recorded as text when `--variables` names them
//! (Binary as lowercase hexadecimal, as the Reference results write it), in every version
//! and interface, in process and isolated; a MAT file, which holds numbers only, refuses
//! them in one line and leaves no file.

use std::path::Path;

use fmu_tests::reference::{column, corpus, table};
use fmu_tests::systems::{cosim, entries};

/// Runs `fmu` over the Reference output file's grid (0 to 2 s every 0.1 s) recording
/// `variables`, and returns the result's table.
fn run_text(
    dir: &Path,
    fmu: &Path,
    extra: &[&str],
    variables: &str,
) -> (Vec<String>, Vec<Vec<String>>) {
    let out = dir.join(format!("{}.csv", extra.join("").replace('-', "")));
    let mut args: Vec<String> = vec![
        "run".into(),
        fmu.display().to_string(),
        "--stop".into(),
        "2".into(),
        "--step".into(),
        "0.1".into(),
        "--variables".into(),
        variables.into(),
        "--out".into(),
        out.display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let outcome = cosim(&args);
    assert_eq!(outcome.code, Some(0), "{args:?}: {}", outcome.stderr);
    table(&out)
}

/// The String output (and in FMI 3.0 the Binary one) at every row is the Reference FMU's
/// own result, cell for cell, Co-Simulation and Model Exchange alike.
#[test]
fn string_and_binary_outputs_are_the_reference_results() {
    let Some(root) = corpus() else { return };
    let dir = tempfile::tempdir().unwrap();
    let reference = table(&root.join("results/Feedthrough/Feedthrough_out.csv"));
    let expected = |name: &str| column(&reference, name);
    let cases = [
        ("3.0/Feedthrough.fmu", "cs", true),
        ("3.0/Feedthrough.fmu", "me", true),
        ("2.0/Feedthrough.fmu", "cs", false),
        ("2.0/Feedthrough.fmu", "me", false),
        ("1.0/cs/Feedthrough.fmu", "cs", false),
        ("1.0/me/Feedthrough.fmu", "me", false),
    ];
    for (fmu, interface, binary) in cases {
        let variables = if binary {
            "String_output,Binary_output"
        } else {
            "String_output"
        };
        let got = run_text(
            dir.path(),
            &root.join(fmu),
            &["--interface-type", interface],
            variables,
        );
        assert_eq!(got.1.len(), reference.1.len(), "{fmu} {interface}: rows");
        assert_eq!(
            column(&got, "String_output"),
            expected("String_output"),
            "{fmu} {interface}"
        );
        if binary {
            assert_eq!(
                column(&got, "Binary_output"),
                expected("Binary_output"),
                "{fmu} {interface}"
            );
        }
    }
}

/// A glob records the text variables it matches, inputs and outputs alike; without
/// `--variables` they stay out, as fmpy leaves them out.
#[test]
fn a_glob_records_text_and_the_default_leaves_it_out() {
    let Some(root) = corpus() else { return };
    let dir = tempfile::tempdir().unwrap();
    let fmu = root.join("3.0/Feedthrough.fmu");
    let globbed = run_text(dir.path(), &fmu, &[], "*_input");
    for name in ["String_input", "Binary_input"] {
        assert!(
            globbed.0.iter().any(|h| h == name),
            "{name} not in {:?}",
            globbed.0
        );
    }
    assert_eq!(column(&globbed, "Binary_input")[0], "666f6f");
    let out = dir.path().join("default.csv");
    let outcome = cosim(&[
        "run",
        fmu.to_str().unwrap(),
        "--stop",
        "1",
        "--step",
        "0.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(outcome.code, Some(0), "{}", outcome.stderr);
    let header = table(&out).0;
    assert!(
        !header
            .iter()
            .any(|h| h.starts_with("String") || h.starts_with("Binary")),
        "{header:?}"
    );
}

/// A MAT file cannot hold text: one line naming the variable, and no result file. An
/// isolated run carries text as the in-process one does, byte for byte.
#[test]
fn a_mat_file_refuses_text_and_isolation_carries_it() {
    let Some(root) = corpus() else { return };
    let dir = tempfile::tempdir().unwrap();
    let fmu = root.join("2.0/Feedthrough.fmu").display().to_string();
    let run = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "run".to_string(),
            fmu.clone(),
            "--stop".into(),
            "1".into(),
            "--step".into(),
            "0.5".into(),
            "--param".into(),
            "String_input=a, \"b\"".into(),
            "--variables".into(),
            "String_input,String_output".into(),
            "--out".into(),
            out.display().to_string(),
        ];
        args.extend(extra.iter().map(|s| s.to_string()));
        cosim(&args)
    };
    let before = entries(dir.path());
    let outcome = run(&dir.path().join("r.mat"), &[]);
    assert_eq!(outcome.code, Some(1), "{}", outcome.stderr);
    let errors = outcome.error_lines();
    assert_eq!(errors.len(), 1, "{}", outcome.stderr);
    assert!(errors[0].contains("String_input"), "{}", errors[0]);
    assert_eq!(
        entries(dir.path()),
        before,
        "a refused run left a file behind"
    );
    let text = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let outcome = run(&out, extra);
        assert_eq!(outcome.code, Some(0), "{}", outcome.stderr);
        std::fs::read_to_string(&out).unwrap()
    };
    let in_process = text("in.csv", &[]);
    assert!(in_process.contains(",\"a, \"\"b\"\"\""), "{in_process}");
    assert_eq!(text("isolated.csv", &["--isolate"]), in_process);
}

/// A String input column holds its last row, as the other discrete inputs, and reaches the
/// FMU with the text the file quotes (a comma and doubled quotes inside); FMI 3.0 Binary
/// from hexadecimal in either case. `--param` sets a String input's start value.
#[test]
fn string_and_binary_inputs_come_back_through_the_fmu() {
    let Some(root) = corpus() else { return };
    let dir = tempfile::tempdir().unwrap();
    let strings = dir.path().join("strings.csv");
    std::fs::write(
        &strings,
        "time,String_input\n0,hello\n0.5,\"a, \"\"b\"\"\"\n",
    )
    .unwrap();
    let both = dir.path().join("both.csv");
    std::fs::write(
        &both,
        "time,String_input,Binary_input\n0,hello,00ff\n0.5,\"a, \"\"b\"\"\",CAFE\n",
    )
    .unwrap();
    let expected_strings = ["hello", "hello", "\"a", "\"a", "\"a"];
    for (fmu, interface, binary) in [
        ("3.0/Feedthrough.fmu", "cs", true),
        ("3.0/Feedthrough.fmu", "me", true),
        ("2.0/Feedthrough.fmu", "cs", false),
        ("2.0/Feedthrough.fmu", "me", false),
        ("1.0/cs/Feedthrough.fmu", "cs", false),
        ("1.0/me/Feedthrough.fmu", "me", false),
    ] {
        let out = dir.path().join("inputs.csv");
        let input = if binary { &both } else { &strings };
        let mut args = vec![
            "run".to_string(),
            root.join(fmu).display().to_string(),
            "--interface-type".into(),
            interface.into(),
            "--stop".into(),
            "1".into(),
            "--step".into(),
            "0.25".into(),
            "--input".into(),
            input.display().to_string(),
            "--variables".into(),
            "String_output".into(),
            "--out".into(),
            out.display().to_string(),
        ];
        if binary {
            args[11].push_str(",Binary_output");
        }
        let outcome = cosim(&args);
        assert_eq!(
            outcome.code,
            Some(0),
            "{fmu} {interface}: {}",
            outcome.stderr
        );
        let text = std::fs::read_to_string(&out).unwrap();
        let rows: Vec<&str> = text.lines().skip(1).collect();
        assert_eq!(rows.len(), 5, "{fmu} {interface}: {text}");
        for (row, expected) in rows.iter().zip(expected_strings) {
            let cells = row.split_once(',').unwrap().1;
            assert!(cells.starts_with(expected), "{fmu} {interface}: {row}");
        }
        // The whole quoted cell, read back: a comma inside and doubled quotes.
        assert!(
            rows[2].contains(",\"a, \"\"b\"\"\""),
            "{fmu} {interface}: {}",
            rows[2]
        );
        if binary {
            assert!(rows[0].ends_with(",00ff"), "{}", rows[0]);
            assert!(rows[4].ends_with(",cafe"), "{}", rows[4]);
        }
        let outcome = cosim(&[
            "run",
            root.join(fmu).to_str().unwrap(),
            "--interface-type",
            interface,
            "--stop",
            "0.5",
            "--step",
            "0.25",
            "--param",
            "String_input=set by --param",
            "--variables",
            "String_output",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(
            outcome.code,
            Some(0),
            "{fmu} {interface}: {}",
            outcome.stderr
        );
        let given = table(&out);
        assert_eq!(
            column(&given, "String_output"),
            ["set by --param"; 3],
            "{fmu} {interface}"
        );
    }
}

/// A Binary value that is not hexadecimal bytes is refused in one line naming it, before
/// anything is written.
#[test]
fn a_binary_value_that_is_not_hex_is_refused_naming_it() {
    let Some(root) = corpus() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.csv");
    let before = entries(dir.path());
    let outcome = cosim(&[
        "run",
        root.join("3.0/Feedthrough.fmu").to_str().unwrap(),
        "--stop",
        "0.5",
        "--step",
        "0.25",
        "--param",
        "Binary_input=abc",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(outcome.code, Some(1), "{}", outcome.stderr);
    let errors = outcome.error_lines();
    assert_eq!(errors.len(), 1, "{}", outcome.stderr);
    assert!(
        errors[0].contains("Binary_input") && errors[0].contains("`abc`"),
        "{}",
        errors[0]
    );
    assert_eq!(
        entries(dir.path()),
        before,
        "a refused run left a file behind"
    );
}
