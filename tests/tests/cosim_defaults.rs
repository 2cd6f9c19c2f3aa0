//! Defaults an FMPy user expects of `cosim run`: with no `--step` and no DefaultExperiment
//! stepSize, FMPy's choice of step for the interval, said in a warning; `--param` on an
//! input sets its start value; a flag that cannot act on the FMUs says so (docs/semantics.md,
//! "Communication points", "Initialization", "Input extrapolation").

use fmu_tests::fmu_path;
use fmu_tests::systems::{column, cosim, results, rewrite_zip, Edit};

#[test]
fn no_step_anywhere_takes_fmpys_auto_interval_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = dir.path().join("NoStep.fmu");
    rewrite_zip(&fmu_path("test/Dahlquist.fmu"), &fmu, |name, bytes| {
        if name != "modelDescription.xml" {
            return Edit::Keep;
        }
        let text = String::from_utf8(bytes.to_vec()).unwrap();
        let without = text.replace(" stepSize=\"0.01\"", "");
        assert_ne!(
            without, text,
            "the test FMU's DefaultExperiment has no stepSize to remove"
        );
        Edit::Replace(without.into_bytes())
    });
    let out = dir.path().join("r.csv");
    let outcome = cosim(&[
        "run",
        fmu.to_str().unwrap(),
        "--stop",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(outcome.code, Some(0), "{outcome:?}");
    let warnings = outcome.stderr_lines();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(
        warnings[0].starts_with("warning: ") && warnings[0].contains("stepping at 0.005 s"),
        "{}",
        warnings[0]
    );
    // fmpy.util.auto_interval(3.0) = 0.005: 600 steps, 601 rows, the last at the stop time.
    let table = results(&out);
    assert_eq!(table.rows.len(), 601);
    assert_eq!(table.rows[1][0], 0.005);
    assert_eq!(table.rows[600][0], 3.0);
}

#[test]
fn param_sets_an_unconnected_inputs_start_value() {
    // Feedthrough: y = k u + offset (k = 1, offset = 0 by default); u held at its start.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.csv");
    let fmu = fmu_path("test/Feedthrough.fmu");
    let outcome = cosim(&[
        "run",
        fmu.to_str().unwrap(),
        "--stop",
        "1",
        "--step",
        "0.5",
        "--param",
        "u=3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(outcome.code, Some(0), "{outcome:?}");
    let y = column(&results(&out), "y");
    assert_eq!(y, [3.0, 3.0, 3.0]);
}

#[test]
fn extrapolation_warns_once_where_no_fmu_can_use_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.csv");
    let run = |fmu: &str| {
        let system = fmu_path(fmu);
        cosim(&[
            "run",
            system.to_str().unwrap(),
            "--stop",
            "0.1",
            "--step",
            "0.01",
            "--extrapolation",
            "1",
            "--out",
            out.to_str().unwrap(),
        ])
    };
    // Feedthrough does not declare canInterpolateInputs: its inputs are held as without it.
    let outcome = run("test/Feedthrough.fmu");
    assert_eq!(outcome.code, Some(0), "{outcome:?}");
    let lines = outcome.stderr_lines();
    assert_eq!(lines.len(), 1, "{lines:?}");
    assert!(
        lines[0].starts_with("warning: --extrapolation 1: no FMU of ")
            && lines[0].contains("canInterpolateInputs"),
        "{}",
        lines[0]
    );
    // The arm declares it: nothing to say.
    let outcome = run("ArmControl.ssp");
    assert_eq!(outcome.code, Some(0), "{outcome:?}");
    assert!(
        !outcome.stderr.contains("--extrapolation"),
        "{}",
        outcome.stderr
    );
}

#[test]
fn adaptive_warns_once_where_there_is_nothing_to_compare() {
    // Dahlquist with its output made a local: it still saves its state, but no Real output
    // is exchanged, so step doubling has nothing to estimate an error from.
    let dir = tempfile::tempdir().unwrap();
    let fmu = dir.path().join("NoOutput.fmu");
    rewrite_zip(&fmu_path("test/Dahlquist.fmu"), &fmu, |name, bytes| {
        if name != "modelDescription.xml" {
            return Edit::Keep;
        }
        let text = String::from_utf8(bytes.to_vec()).unwrap();
        let local = text.replace("causality=\"output\"", "causality=\"local\"");
        let cut = |text: &str, element: &str| -> String {
            let (open, close) = (format!("<{element}>"), format!("</{element}>"));
            match (text.find(&open), text.find(&close)) {
                (Some(a), Some(b)) => format!("{}{}", &text[..a], &text[b + close.len()..]),
                _ => panic!("the test FMU has no <{element}>"),
            }
        };
        let edited = cut(&cut(&local, "Outputs"), "InitialUnknowns");
        Edit::Replace(edited.into_bytes())
    });
    let out = dir.path().join("r.csv");
    let outcome = cosim(&[
        "run",
        fmu.to_str().unwrap(),
        "--stop",
        "1",
        "--step",
        "0.1",
        "--adaptive",
        "1e-3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(outcome.code, Some(0), "{outcome:?}");
    let lines = outcome.stderr_lines();
    assert_eq!(lines.len(), 1, "{lines:?}");
    assert!(
        lines[0].starts_with("warning: --adaptive: ") && lines[0].contains("no Real output"),
        "{}",
        lines[0]
    );
}
