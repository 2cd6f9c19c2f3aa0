//! FMI 1.0 Model Exchange through `cosim run`, over a test-only FMU (`tests/c/fmi1_me_decay.c`,
//! compiled here with `$CC`, else `cc`, a prerequisite of the project): x' = -k x, whose
//! exact solution the run must follow within what the solver's tolerance allows, and whose
//! faults (a derivative call that fails at a time, a missing function) must each end in one
//! clear error line and no results file (a failure midway keeps the rows so far as the
//! incomplete file, a refusal before the run writes nothing). `--adaptive` is refused for it,
//! since FMI 1.0 has no FMU state; a sweep makes a new instance for each run, since it has no
//! reset; `--isolate` gives the in-process bytes. Nothing here needs the third-party corpus.

use std::path::{Path, PathBuf};
use std::process::Command;

use fmu_tests::systems::{cosim, Outcome};

const SOURCE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/c/fmi1_me_decay.c");

const MODEL_DESCRIPTION: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="1.0" modelName="Decay" modelIdentifier="Decay"
  guid="{decay-fmi1-me}" numberOfContinuousStates="1" numberOfEventIndicators="0">
  <DefaultExperiment startTime="0" stopTime="2"/>
  <ModelVariables>
    <ScalarVariable name="x" valueReference="0" causality="output"><Real start="1" fixed="true"/></ScalarVariable>
    <ScalarVariable name="der(x)" valueReference="1"><Real/></ScalarVariable>
    <ScalarVariable name="k" valueReference="2" variability="parameter"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="fail_at" valueReference="3" variability="parameter"><Real start="1e300"/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>
"#;

/// The unpacked FMU `decay` in `dir`, built with `defines`.
fn build(dir: &Path, defines: &[&str]) -> PathBuf {
    let fmu = dir.join("decay");
    let binaries = fmu.join("binaries/linux64");
    std::fs::create_dir_all(&binaries).unwrap();
    std::fs::write(fmu.join("modelDescription.xml"), MODEL_DESCRIPTION).unwrap();
    let built = Command::new(std::env::var_os("CC").unwrap_or_else(|| "cc".into()))
        .args([
            "-shared",
            "-fPIC",
            "-O2",
            "-fvisibility=hidden",
            "-Wall",
            "-Wextra",
        ])
        .args(defines)
        .arg("-o")
        .arg(binaries.join("Decay.so"))
        .arg(SOURCE)
        .output()
        .expect("a C compiler ($CC or cc) is a prerequisite");
    assert!(built.status.success(), "{built:?}");
    fmu
}

fn run(fmu: &Path, out: &Path, extra: &[&str]) -> Outcome {
    let mut args = vec![
        "run".to_string(),
        fmu.display().to_string(),
        "--step".into(),
        "0.1".into(),
        "--out".into(),
        out.display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    cosim(&args)
}

/// The values of the column whose name is `x` after any `instance.` prefix.
fn column(csv: &str, name: &str) -> Vec<(f64, f64)> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let at = header
        .iter()
        .position(|h| *h == name || h.rsplit_once('.').is_some_and(|(_, bare)| bare == name))
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"));
    lines
        .map(|line| {
            let cells: Vec<f64> = line.split(',').map(|c| c.parse().unwrap()).collect();
            (cells[0], cells[at])
        })
        .collect()
}

/// The files `dir` holds besides the FMU.
fn left_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "decay")
        .collect();
    names.sort();
    names
}

#[test]
fn the_run_follows_the_exact_decay_within_the_solvers_tolerance() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = build(dir.path(), &[]);
    let out = dir.path().join("out.csv");
    let done = run(&fmu, &out, &["--param", "Decay.k=2", "--tolerance", "1e-8"]);
    assert_eq!(done.code, Some(0), "{}", done.stderr);
    let rows = column(&std::fs::read_to_string(&out).unwrap(), "x");
    assert_eq!(rows.len(), 21);
    assert_eq!(rows[0], (0.0, 1.0));
    // CVODE keeps each step's local error within rtol |x| + atol (atol = rtol x nominal,
    // 1e-8 here); over the few dozen steps of a 2 s decay the global error stays within a
    // few hundred times that, far from the 1e-3 a wrong k, a missed parameter or a
    // state read at the wrong time would give (at t = 2, exp(-4) = 0.018).
    let worst = rows
        .iter()
        .map(|(t, x)| (x - (-2.0 * t).exp()).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "largest error {worst}");
}

#[test]
fn a_failing_derivative_call_is_one_error_naming_fmi_get_derivatives_and_its_time() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = build(dir.path(), &[]);
    let out = dir.path().join("out.csv");
    let done = run(&fmu, &out, &["--param", "Decay.fail_at=0.55"]);
    assert_eq!(done.code, Some(1), "{}", done.stderr);
    let errors = done.error_lines();
    assert_eq!(errors.len(), 1, "{}", done.stderr);
    let line = errors[0];
    assert!(
        line.contains("fmiGetDerivatives returned fmiError"),
        "{line}"
    );
    assert!(line.contains("past fail_at"), "{line}");
    // The time inside the step the call was made at: CVODE evaluates at or just past 0.55,
    // within the step from 0.5 to 0.6, never at a communication point.
    let at = line
        .split("(at t = ")
        .nth(1)
        .and_then(|rest| rest.split(')').next())
        .unwrap_or_else(|| panic!("no time in {line}"));
    let at: f64 = at.parse().unwrap_or_else(|e| panic!("{at}: {e}"));
    assert!((0.55..0.6).contains(&at), "{line}");
    // No results file, only the rows before the failure kept as the incomplete ones.
    assert!(!out.exists());
    let incomplete = dir.path().join("out.incomplete.csv");
    let rows = column(&std::fs::read_to_string(&incomplete).unwrap(), "x");
    assert_eq!(rows.last().map(|r| r.0), Some(0.5));
}

#[test]
fn a_missing_function_is_refused_by_name_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = build(dir.path(), &["-DLEAVE_OUT_EVENT_UPDATE"]);
    let out = dir.path().join("out.csv");
    let done = run(&fmu, &out, &[]);
    assert_eq!(done.code, Some(1), "{}", done.stderr);
    let errors = done.error_lines();
    assert_eq!(errors.len(), 1, "{}", done.stderr);
    assert!(errors[0].contains("Decay_fmiEventUpdate"), "{}", errors[0]);
    assert_eq!(left_in(dir.path()), Vec::<String>::new());
}

#[test]
fn adaptive_is_refused_because_fmi_1_0_has_no_fmu_state() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = build(dir.path(), &[]);
    let out = dir.path().join("out.csv");
    let done = run(&fmu, &out, &["--adaptive", "1e-4"]);
    assert_eq!(done.code, Some(1), "{}", done.stderr);
    let errors = done.error_lines();
    assert_eq!(errors.len(), 1, "{}", done.stderr);
    assert!(errors[0].contains("--adaptive"), "{}", errors[0]);
    assert!(errors[0].contains("Decay"), "{}", errors[0]);
    assert!(
        errors[0].contains("FMI 1.0 has no FMU state"),
        "{}",
        errors[0]
    );
    assert_eq!(left_in(dir.path()), Vec::<String>::new());
}

#[test]
fn info_says_it_is_model_exchange_with_its_one_state() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = build(dir.path(), &[]);
    let done = cosim(&["info".to_string(), fmu.display().to_string()]);
    assert_eq!(done.code, Some(0), "{}", done.stderr);
    assert!(
        done.stdout
            .contains("model exchange: 1 continuous states, 0 event indicators"),
        "{}",
        done.stdout
    );
    assert!(!done.stdout.contains("capabilities:"), "{}", done.stdout);
}

/// The metrics cells of each run of a sweep over `values` of k, on one thread.
fn sweep(fmu: &Path, dir: &Path, values: &str) -> Vec<String> {
    let out = dir.join(format!("sweep-{}.csv", values.replace(',', "_")));
    let done = cosim(&[
        "sweep".to_string(),
        fmu.display().to_string(),
        "--grid".into(),
        format!("Decay.k={values}"),
        "--step".into(),
        "0.1".into(),
        "--torque".into(),
        "Decay.x".into(),
        "--error".into(),
        "Decay.x".into(),
        "--rms-from".into(),
        "0.5".into(),
        "--threads".into(),
        "1".into(),
        "--quiet".into(),
        "--out".into(),
        out.display().to_string(),
    ]);
    assert_eq!(done.code, Some(0), "{}", done.stderr);
    std::fs::read_to_string(&out)
        .unwrap()
        .lines()
        .skip(1)
        .map(|line| line.split_once(',').unwrap().1.to_string())
        .collect()
}

#[test]
fn a_sweep_makes_a_new_instance_for_each_run_and_gets_a_fresh_runs_numbers() {
    // FMI 1.0 Model Exchange has no reset, and the test FMU refuses a second fmiInitialize:
    // the third run on the thread must come from a new instance and give what a sweep of
    // that value alone gives, with no error.
    let dir = tempfile::tempdir().unwrap();
    let fmu = build(dir.path(), &[]);
    let three = sweep(&fmu, dir.path(), "1,2,3");
    let alone = sweep(&fmu, dir.path(), "3");
    assert_eq!(three.len(), 3);
    assert!(three.iter().all(|row| row.ends_with(',')), "{three:?}");
    assert_eq!(three[2], alone[0]);
    // And the runs differ, so the comparison is not of one run with itself.
    assert_ne!(three[0], three[2]);
}

#[test]
fn an_isolated_run_writes_the_in_process_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = build(dir.path(), &[]);
    let (inside, isolated) = (dir.path().join("in.csv"), dir.path().join("iso.csv"));
    let done = run(&fmu, &inside, &["--param", "Decay.k=2"]);
    assert_eq!(done.code, Some(0), "{}", done.stderr);
    let done = run(&fmu, &isolated, &["--param", "Decay.k=2", "--isolate"]);
    assert_eq!(done.code, Some(0), "{}", done.stderr);
    let inside = std::fs::read(&inside).unwrap();
    assert_eq!(inside, std::fs::read(&isolated).unwrap());
    // And the decay ran: the last x is exp(-4), not the start value.
    let rows = column(std::str::from_utf8(&inside).unwrap(), "x");
    assert!((rows[20].1 - (-4.0f64).exp()).abs() < 1e-3, "{rows:?}");
}
