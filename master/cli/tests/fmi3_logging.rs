//! What `cosim run` gets from an FMI 3.0 FMU's logging (docs/semantics.md, "Logging"): an
//! FMI 3.0 FMU may not log at all with `loggingOn = fmi3False`, so a plain run instantiates
//! with `fmi3True` and switches the non-status categories off. The FMU's reason for an
//! error then reaches the error as with FMI 2.0, a plain run prints no trace, and
//! `--verbose` still does; in process and with `--isolate`. Over the FMUs of
//! `cargo xtask fmus` (`target/fmu/ArmControl.ssp` and its FMI 3.0 twin in `fmi3/`).

// Test helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// What our controller says of a negative gain, in either version.
const REASON: &str =
    "the parameter check rejected the parameters: parameter k1 = -1 must be positive and finite";

fn built(relative: &str) -> PathBuf {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../target/fmu")
        .join(relative);
    assert!(
        path.exists(),
        "{} is missing: run `cargo xtask fmus` first",
        path.display()
    );
    path
}

/// `cosim run SYSTEM --stop 0.1 --step 1e-3 ARGS`: its exit code and stderr.
fn run(system: &Path, args: &[&str]) -> (i32, String) {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .arg("run")
        .arg(system)
        .args(["--stop", "0.1", "--step", "1e-3"])
        .args(args)
        .arg("--out")
        .arg(dir.path().join("r.csv"))
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The one line of a failed run.
fn error_line(system: &Path, args: &[&str]) -> String {
    let (code, stderr) = run(system, args);
    assert_eq!(code, 1, "{args:?}: {stderr}");
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "one line expected: {stderr}");
    lines[0].to_owned()
}

#[test]
fn an_fmi3_error_names_the_fmus_reason_as_the_fmi2_one_does() {
    let args = ["--param", "controller.k1=-1"];
    let fmi2 = error_line(&built("ArmControl.ssp"), &args);
    assert_eq!(
        fmi2,
        format!("error: at t = 0: controller: fmi2GetReal returned fmi2Error: {REASON}")
    );
    let fmi3 = error_line(&built("fmi3/ArmControl.ssp"), &args);
    assert_eq!(
        fmi3.replace(
            "fmi3GetFloat64 returned fmi3Error",
            "fmi2GetReal returned fmi2Error"
        ),
        fmi2
    );
}

#[test]
fn an_isolated_fmi3_error_names_the_fmus_reason_too() {
    let args = ["--param", "controller.k1=-1", "--isolate"];
    let fmi2 = error_line(&built("ArmControl.ssp"), &args);
    assert_eq!(
        fmi2,
        format!("error: at t = 0: controller: fmi2GetReal returned fmi2Error: {REASON}")
    );
    // The master names an isolated call by its request, in FMI 2.0's names, so the FMI 3.0
    // FMU's own naming of the call stays in the message.
    let fmi3 = error_line(&built("fmi3/ArmControl.ssp"), &args);
    assert_eq!(
        fmi3.replace(
            "fmi2GetReal returned fmi3Error: fmi3GetFloat64: ",
            "fmi3GetFloat64 returned fmi3Error: "
        ),
        format!("error: at t = 0: controller: fmi3GetFloat64 returned fmi3Error: {REASON}")
    );
}

#[test]
fn a_plain_fmi3_run_prints_no_trace_and_a_verbose_one_does() {
    let system = built("fmi3/ArmControl.ssp");
    for isolate in [&[][..], &["--isolate"][..]] {
        let (code, stderr) = run(&system, isolate);
        assert_eq!(code, 0, "{isolate:?}: {stderr}");
        assert_eq!(stderr, "", "{isolate:?}");
        let verbose = [isolate, &["--verbose"][..]].concat();
        let (code, stderr) = run(&system, &verbose);
        assert_eq!(code, 0, "{verbose:?}: {stderr}");
        for instance in ["plant", "controller"] {
            let step = format!(" logCalls: {instance}: fmi3DoStep");
            let steps = stderr.lines().filter(|l| l.contains(&step)).count();
            assert_eq!(steps, 100, "{verbose:?}: `{step}` once a step in {stderr}");
        }
    }
}

/// The FMI 3.0 controller unpacked into `dir`, declaring a category its binary refuses in
/// fmi3SetDebugLogging.
fn with_an_unknown_category(dir: &Path) -> PathBuf {
    let fmu = built("fmi3/BacksteppingSMC.fmu");
    let mut zip = zip::ZipArchive::new(std::fs::File::open(fmu).unwrap()).unwrap();
    let root = dir.join("BacksteppingSMC");
    zip.extract(&root).unwrap();
    let md = root.join("modelDescription.xml");
    let text = std::fs::read_to_string(&md).unwrap();
    let calls = "<Category name=\"logCalls\"";
    assert!(text.contains(calls), "{text}");
    let edited = text.replace(calls, &format!("<Category name=\"logBogus\"/>{calls}"));
    std::fs::write(&md, edited).unwrap();
    root
}

#[test]
fn an_fmu_that_refuses_the_selection_runs_as_with_logging_off_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = with_an_unknown_category(dir.path());
    let warning = "cosim: fmi3SetDebugLogging returned fmi3Error: unknown log category \
                   \"logBogus\" (known: logStatusWarning, logStatusError, logStatusFatal, \
                   logCalls); instantiated again with loggingOn = fmi3False, so its errors \
                   come without their reasons";
    let (code, stderr) = run(&fmu, &[]);
    assert_eq!(code, 0, "{stderr}");
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "the warning alone, no trace: {stderr}");
    assert!(
        lines[0].starts_with("[BacksteppingSMC] ") && lines[0].ends_with(warning),
        "{stderr}"
    );
    let (code, stderr) = run(&fmu, &["--param", "BacksteppingSMC.k1=-1"]);
    assert_eq!(code, 1, "{stderr}");
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 2, "{stderr}");
    assert!(lines[0].ends_with(warning), "{stderr}");
    assert_eq!(
        lines[1],
        "error: at t = 0: BacksteppingSMC: fmi3GetFloat64 returned fmi3Error"
    );
}
