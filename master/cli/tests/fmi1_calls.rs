//! The FMI 1.0 call sequence `cosim run` makes, as docs/semantics.md ("An FMI 1.0 FMU")
//! states it, read from a test-only FMI 1.0 slave (`tests/c/fmi1_trace.c`, compiled here with
//! `$CC`, else `cc`, a prerequisite of the project) that logs every call with its arguments
//! and refuses calls out of FMI 1.0's order: a parameter set after `fmiInitializeSlave`, a
//! read or a step before it. With `--verbose` its messages reach stderr through the FMI 1.0
//! logger, which finds the instance by the `fmiComponent` it passes.

// Test helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::Command;

const SOURCE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/c/fmi1_trace.c");

const MODEL_DESCRIPTION: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="1.0" modelName="Trace" modelIdentifier="Trace"
  guid="{trace-fmi1}" numberOfContinuousStates="0" numberOfEventIndicators="0">
  <DefaultExperiment startTime="0" stopTime="0.3"/>
  <ModelVariables>
    <ScalarVariable name="p" valueReference="0" variability="parameter"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="1" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="2" causality="output"><Real/>
      <DirectDependency><Name>u</Name></DirectDependency></ScalarVariable>
  </ModelVariables>
  <Implementation>
    <CoSimulation_StandAlone>
      <Capabilities canHandleVariableCommunicationStepSize="true"/>
    </CoSimulation_StandAlone>
  </Implementation>
</fmiModelDescription>
"#;

/// The unpacked FMU `trace` in `dir`.
fn build(dir: &Path) -> PathBuf {
    let fmu = dir.join("trace");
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
            "-o",
        ])
        .arg(binaries.join("Trace.so"))
        .arg(SOURCE)
        .output()
        .expect("a C compiler ($CC or cc) is a prerequisite");
    assert!(built.status.success(), "{built:?}");
    fmu
}

struct Run {
    code: i32,
    stderr: String,
    csv: String,
    /// The slave's own account of the calls, in order.
    calls: Vec<String>,
}

fn run(param: &str) -> Run {
    let dir = tempfile::tempdir().unwrap();
    let fmu = build(dir.path());
    let input = dir.path().join("in.csv");
    std::fs::write(&input, "time,u\n0,1\n0.3,4\n").unwrap();
    let out = dir.path().join("out.csv");
    let done = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .arg("run")
        .arg(&fmu)
        .args(["--step", "0.1", "--param", param, "--verbose", "--input"])
        .arg(&input)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr).into_owned();
    let calls = stderr
        .lines()
        .filter_map(|line| line.split_once(" trace: "))
        .map(|(_, call)| call.replace(&format!("file://{}", fmu.display()), "file://FMU"))
        .collect();
    Run {
        code: done.status.code().unwrap_or(-1),
        stderr,
        csv: std::fs::read_to_string(&out).unwrap_or_default(),
        calls,
    }
}

#[test]
fn parameters_and_start_inputs_come_before_fmi_initialize_slave() {
    let run = run("p=2");
    assert_eq!(run.code, 0, "{}", run.stderr);
    // Up to the first step, exactly the documented sequence: instantiation (the folder's URI
    // without a trailing slash, the shared-library MIME type, timeout 0, invisible, not
    // interactive, logging on for --verbose), the parameter, the input at t0, then
    // fmiInitializeSlave(t0, stop defined, stop) before the first read.
    let first_step = run
        .calls
        .iter()
        .position(|c| c.starts_with("fmiDoStep"))
        .unwrap_or_else(|| panic!("no step: {:?}", run.calls));
    let before: Vec<&str> = run.calls[..first_step]
        .iter()
        .map(String::as_str)
        .filter(|c| *c != "fmiGetReal")
        .collect();
    assert_eq!(
        before,
        [
            "fmiInstantiateSlave Trace {trace-fmi1} file://FMU application/x-fmu-sharedlibrary 0 0 0 1",
            "fmiSetReal 0=2",
            "fmiSetReal 1=1",
            "fmiInitializeSlave 0 1 0.3",
        ],
        "{:?}",
        run.calls
    );
    assert_eq!(run.calls[first_step - 1], "fmiGetReal");
    let steps: Vec<&str> = run
        .calls
        .iter()
        .map(String::as_str)
        .filter(|c| c.starts_with("fmiDoStep"))
        .collect();
    assert_eq!(
        steps,
        [
            "fmiDoStep 0 0.1 1",
            "fmiDoStep 0.1 0.1 1",
            "fmiDoStep 0.2 0.1 1"
        ]
    );
    let end = &run.calls[run.calls.len() - 2..];
    assert_eq!(end, ["fmiTerminateSlave", "fmiFreeSlaveInstance"]);
    // y = p u, u interpolated from the file: 1, 2, 3, 4.
    assert_eq!(
        run.csv, "time,y\n0.0,2.0\n0.1,4.0\n0.2,6.0\n0.3,8.0\n",
        "{}",
        run.stderr
    );
}

#[test]
fn a_step_discarded_half_way_ends_the_run_at_the_last_successful_time() {
    let run = run("p=13");
    assert_eq!(run.code, 0, "{}", run.stderr);
    let last = run.csv.lines().last().unwrap();
    assert!(last.starts_with("0.05,"), "{}", run.csv);
    assert!(
        run.calls.contains(&"fmiGetRealStatus 2".to_owned()),
        "{:?}",
        run.calls
    );
}

#[test]
fn a_discard_whose_last_successful_time_is_outside_the_step_fails_it() {
    let run = run("p=14");
    assert_eq!(run.code, 1, "{}", run.stderr);
    let errors: Vec<&str> = run
        .stderr
        .lines()
        .filter(|l| l.starts_with("error: "))
        .collect();
    assert_eq!(errors.len(), 1, "{}", run.stderr);
    assert!(
        errors[0].starts_with("error: at t = 0: Trace: fmiDoStep returned fmiDiscard: ")
            && errors[0].contains("nowhere in the step"),
        "{}",
        errors[0]
    );
}
