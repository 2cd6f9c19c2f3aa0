//! `cosim` as an FMI 3.0 host: the FMI 3.0 ArmControl.ssp gives the FMI 2.0 run's results
//! bit for bit, alone and with a 3.0 plant next to a 2.0 controller; broken FMI 3.0 archives
//! are refused with one error line naming the FMU and the problem, and no results file; a
//! 3.0 FMU that crashes is caught by `--isolate`.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use fmu_tests::packaged;
use fmu_tests::systems::{cosim, rewrite_zip, Edit};

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("cosim_fmi3")
        .join(name);
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

fn run(system: &Path, out: &Path, extra: &[&str]) -> Vec<u8> {
    let mut args = vec![
        "run".to_string(),
        system.display().to_string(),
        "--stop".into(),
        "2".into(),
        "--step".into(),
        "1e-3".into(),
        "--out".into(),
        out.display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let outcome = cosim(&args);
    assert_eq!(outcome.code, Some(0), "{args:?}: {}", outcome.stderr);
    fs::read(out).unwrap()
}

/// Every parameter set and both algorithms: the FMI 3.0 system is the FMI 2.0 one.
#[test]
fn fmi3_arm_control_equals_the_fmi2_run_bit_for_bit() {
    let dir = scratch("arm");
    let v2 = packaged("ArmControl.ssp");
    let v3 = packaged("fmi3/ArmControl.ssp");
    for set in ["fig4", "fig5", "fig6", "fig7"] {
        for algorithm in ["gauss-seidel", "jacobi"] {
            let extra = ["--parameter-set", set, "--algorithm", algorithm];
            let a = run(&v2, &dir.join(format!("{set}-{algorithm}-2.csv")), &extra);
            let b = run(&v3, &dir.join(format!("{set}-{algorithm}-3.csv")), &extra);
            assert!(a.len() > 2000 * 10, "{set} {algorithm}: too few rows");
            assert!(a == b, "{set} {algorithm}: the FMI 3.0 run differs");
        }
    }
}

/// A system of an FMI 3.0 plant and an FMI 2.0 controller: 2.0 Real outputs drive 3.0
/// Float64 inputs and back, with the same results as the all-2.0 system.
#[test]
fn a_mixed_system_of_both_versions_equals_the_fmi2_run() {
    let dir = scratch("mixed");
    let plant3 = fs::read(packaged("fmi3/TwoLinkArm.fmu")).unwrap();
    let mixed = dir.join("Mixed.ssp");
    let mut replaced = false;
    rewrite_zip(&packaged("ArmControl.ssp"), &mixed, |name, _| {
        if name == "resources/TwoLinkArm.fmu" {
            replaced = true;
            Edit::Replace(plant3.clone())
        } else {
            Edit::Keep
        }
    });
    assert!(replaced, "ArmControl.ssp has no resources/TwoLinkArm.fmu");
    let info = cosim(&["info".to_string(), mixed.display().to_string()]);
    assert_eq!(info.code, Some(0), "{}", info.stderr);
    for set in ["fig5", "fig7"] {
        for algorithm in ["gauss-seidel", "jacobi"] {
            let extra = ["--parameter-set", set, "--algorithm", algorithm];
            let a = run(
                &packaged("ArmControl.ssp"),
                &dir.join(format!("{set}-{algorithm}-2.csv")),
                &extra,
            );
            let b = run(
                &mixed,
                &dir.join(format!("{set}-{algorithm}-m.csv")),
                &extra,
            );
            assert!(a == b, "{set} {algorithm}: the mixed run differs");
        }
    }
}

fn description(fmu: &Path) -> String {
    fmu_tests::systems::zip_text(fmu, "modelDescription.xml")
}

/// The FMI 3.0 plant with its model description replaced by `edit` of it (or entries
/// dropped), written as `name.fmu` in `dir`.
fn broken(dir: &Path, name: &str, edit: impl Fn(&str) -> String, drop_binaries: bool) -> PathBuf {
    let source = packaged("fmi3/TwoLinkArm.fmu");
    let xml = edit(&description(&source));
    let to = dir.join(format!("{name}.fmu"));
    rewrite_zip(&source, &to, |entry, _| {
        if entry == "modelDescription.xml" {
            Edit::Replace(xml.clone().into_bytes())
        } else if drop_binaries && entry.starts_with("binaries/x86_64-linux/") {
            Edit::Drop
        } else {
            Edit::Keep
        }
    });
    to
}

fn refused(fmu: &Path, needles: &[&str]) {
    refused_with(fmu, &[], needles);
}

fn refused_with(fmu: &Path, extra: &[&str], needles: &[&str]) {
    let dir = fmu.parent().unwrap();
    let out = dir.join("r.csv");
    let mut args = vec![
        "run".to_string(),
        fmu.display().to_string(),
        "--stop".into(),
        "0.01".into(),
        "--step".into(),
        "1e-3".into(),
        "--out".into(),
        out.display().to_string(),
    ];
    args.extend(extra.iter().map(|a| a.to_string()));
    let outcome = cosim(&args);
    assert_eq!(outcome.code, Some(1), "{}", outcome.stderr);
    let lines = outcome.stderr_lines();
    assert_eq!(lines.len(), 1, "one line expected: {}", outcome.stderr);
    let line = lines[0];
    assert!(line.starts_with("error: "), "{line}");
    assert!(!line.contains("panicked"), "{line}");
    let file = fmu.file_name().unwrap().to_string_lossy();
    assert!(line.contains(&*file), "{line} does not name {file}");
    for needle in needles {
        assert!(line.contains(needle), "{line} does not say {needle:?}");
    }
    let left: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".csv"))
        .collect();
    assert!(left.is_empty(), "{line}: files left: {left:?}");
}

#[test]
fn a_malformed_description_is_refused() {
    let dir = scratch("malformed");
    let fmu = broken(
        &dir,
        "Malformed",
        |xml| xml[..xml.len() / 2].to_string(),
        false,
    );
    refused(&fmu, &["modelDescription.xml"]);
}

#[test]
fn a_missing_x86_64_linux_binary_is_refused() {
    let dir = scratch("nobinary");
    let fmu = broken(&dir, "NoBinary", str::to_string, true);
    refused(&fmu, &["binaries/x86_64-linux/TwoLinkArm.so"]);
}

#[test]
fn a_dimension_on_a_missing_structural_parameter_is_refused() {
    let dir = scratch("dimension");
    let fmu = broken(
        &dir,
        "Dimension",
        |xml| {
            let at = xml.find("<Float64 name=\"q1\"").unwrap();
            let end = at + xml[at..].find("/>").unwrap();
            format!(
                "{}><Dimension valueReference=\"9999\"/></Float64>{}",
                &xml[..end],
                &xml[end + 2..]
            )
        },
        false,
    );
    refused(&fmu, &["`q1`", "value reference 9999"]);
}

#[test]
fn a_value_reference_used_twice_is_refused() {
    let dir = scratch("duplicate");
    let fmu = broken(
        &dir,
        "Duplicate",
        |xml| {
            let q2 = "name=\"q2\" valueReference=\"11\"";
            assert!(xml.contains(q2), "the plant's q2 changed");
            xml.replace(q2, "name=\"q2\" valueReference=\"10\"")
        },
        false,
    );
    refused(&fmu, &["value reference 10", "`q1`", "`q2`"]);
}

/// The description with `element` as its only interface type: the arm's Model Exchange
/// element goes too.
fn interface_only(xml: &str, element: &str) -> String {
    let without_me = match xml.find("<ModelExchange ") {
        Some(at) => {
            let end = at + xml[at..].find("/>").unwrap();
            format!("{}{}", &xml[..at], &xml[end + 2..])
        }
        None => xml.to_owned(),
    };
    let xml = without_me.as_str();
    let at = xml.find("<CoSimulation ").unwrap();
    let end = at + xml[at..].find("/>").unwrap();
    format!(
        "{}<{element} modelIdentifier=\"TwoLinkArm\"/>{}",
        &xml[..at],
        &xml[end + 2..]
    )
}

#[test]
fn model_exchange_only_runs_as_that_and_scheduled_execution_only_is_refused_saying_so() {
    let dir = scratch("me");
    let fmu = broken(
        &dir,
        "OnlyME",
        |x| interface_only(x, "ModelExchange"),
        false,
    );
    // Asked for Co-Simulation, the FMU lacks it; without --interface-type it runs as what
    // it offers (the arm's binary is a Model Exchange FMU too).
    refused_with(
        &fmu,
        &["--interface-type", "cs"],
        &["offers only Model Exchange", "Co-Simulation"],
    );
    let out = dir.join("me.csv");
    let outcome = cosim(&[
        "run".to_string(),
        fmu.display().to_string(),
        "--stop".into(),
        "0.01".into(),
        "--step".into(),
        "1e-3".into(),
        "--out".into(),
        out.display().to_string(),
    ]);
    assert_eq!(outcome.code, Some(0), "{}", outcome.stderr);
    let dir = scratch("se");
    let fmu = broken(
        &dir,
        "OnlySE",
        |x| interface_only(x, "ScheduledExecution"),
        false,
    );
    refused(&fmu, &["offers only Scheduled Execution", "Co-Simulation"]);
}

/// A minimal FMI 3.0 binary, in C, whose `fmi3DoStep` kills its process with SIGSEGV at
/// t = 0.5: what `--isolate` exists for.
const CRASHING_C: &str = r#"
#include <stddef.h>
static int token;
typedef int S;
typedef unsigned char B;
const char *fmi3GetVersion(void) { return "3.0"; }
void *fmi3InstantiateCoSimulation(const char *a, const char *b, const char *c, B d, B e, B f,
    B g, const unsigned *h, size_t i, void *j, void *k, void *l) { return &token; }
void fmi3FreeInstance(void *x) {}
S fmi3EnterInitializationMode(void *x, B a, double b, double c, B d, double e) { return 0; }
S fmi3ExitInitializationMode(void *x) { return 0; }
S fmi3Terminate(void *x) { return 0; }
S fmi3DoStep(void *x, double t, double h, B n, B *event, B *end, B *early, double *last) {
    /* A real fault, not raise(): Rust's runtime handles the first SIGSEGV a process gets
       (its stack-overflow check) and returns, which re-runs a faulting store but not raise. */
    if (t >= 0.5 - 1e-9) *(volatile int *)0 = 0;
    *event = 0; *end = 0; *early = 0; *last = t + h;
    return 0;
}
#define GS(T, N) \
  S fmi3Get##N(void *x, const unsigned *v, size_t n, T *o, size_t m) { \
    for (size_t i = 0; i < m; i++) o[i] = (T)1; return 0; } \
  S fmi3Set##N(void *x, const unsigned *v, size_t n, const T *o, size_t m) { return 0; }
GS(float, Float32) GS(double, Float64) GS(signed char, Int8) GS(unsigned char, UInt8)
GS(short, Int16) GS(unsigned short, UInt16) GS(int, Int32) GS(unsigned, UInt32)
GS(long long, Int64) GS(unsigned long long, UInt64) GS(B, Boolean)
"#;

const CRASHING_XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Crash3" instantiationToken="{0}">
  <CoSimulation modelIdentifier="Crash3"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="y" valueReference="1" causality="output"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1"/>
  </ModelStructure>
</fmiModelDescription>
"#;

#[test]
fn a_crashing_fmi3_fmu_is_caught_by_isolate() {
    let dir = scratch("crash");
    let unpacked = dir.join("Crash3");
    let binaries = unpacked.join("binaries/x86_64-linux");
    fs::create_dir_all(&binaries).unwrap();
    fs::write(unpacked.join("modelDescription.xml"), CRASHING_XML).unwrap();
    let source = dir.join("crash3.c");
    fs::write(&source, CRASHING_C).unwrap();
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let built = Command::new(&cc)
        .args(["-shared", "-fPIC", "-o"])
        .arg(binaries.join("Crash3.so"))
        .arg(&source)
        .status()
        .unwrap_or_else(|e| panic!("cannot run {cc}: {e}"));
    assert!(built.success(), "{cc} failed");
    let out = dir.join("r.csv");
    let args = |isolate: bool| {
        let mut a = vec![
            "run".to_string(),
            unpacked.display().to_string(),
            "--stop".into(),
            "1".into(),
            "--step".into(),
            "0.1".into(),
            "--out".into(),
            out.display().to_string(),
        ];
        if isolate {
            a.push("--isolate".into());
        }
        a
    };
    let outcome = cosim(&args(true));
    assert_eq!(outcome.code, Some(1), "{}", outcome.stderr);
    let errors = outcome.error_lines();
    assert_eq!(errors.len(), 1, "{}", outcome.stderr);
    let line = errors[0];
    assert!(line.starts_with("error: at t = 0.5: Crash3: "), "{line}");
    assert!(line.contains("killed by signal 11 (SIGSEGV)"), "{line}");
    // The rows up to the crash are kept as an incomplete result, never as r.csv.
    assert!(!out.exists(), "{line}");
    let kept = fs::read_to_string(dir.join("r.incomplete.csv")).unwrap();
    assert_eq!(kept.lines().count(), 1 + 6, "{kept}");
    // Without --isolate the crash takes the master down: what the flag is for.
    let _ = fs::remove_file(dir.join("r.incomplete.csv"));
    let outcome = cosim(&args(false));
    assert_eq!(outcome.code, None, "in-process: {}", outcome.stderr);
}

#[test]
fn an_fmi3_failure_names_fmi3_calls_and_statuses_in_process_and_isolated() {
    // Faulty's mode 1 returns fmi3Error from fmi3DoStep at 0.5; mode 3 leaves y = NaN.
    for (mode, expected) in [
        (
            "1",
            "error: at t = 0.5: Faulty: fmi3DoStep returned fmi3Error: fmi3DoStep at t = 0.5",
        ),
        (
            "3",
            "error: at t = 0.51: Faulty: fmi3GetFloat64 returned a NaN output: y = NaN",
        ),
    ] {
        let mut lines = Vec::new();
        for isolate in [false, true] {
            let dir = scratch(&format!("faulty-{mode}-{isolate}"));
            let mut args = vec![
                "run".to_string(),
                packaged("test/fmi3/Faulty.fmu").display().to_string(),
                "--stop".into(),
                "1".into(),
                "--param".into(),
                format!("Faulty.mode={mode}"),
                "--out".into(),
                dir.join("r.csv").display().to_string(),
            ];
            if isolate {
                args.push("--isolate".into());
            }
            let outcome = cosim(&args);
            assert_eq!(outcome.code, Some(1), "{}", outcome.stderr);
            let line = outcome.error_lines()[0].replace(&dir.display().to_string(), "DIR");
            assert!(line.starts_with(expected), "{line}");
            assert!(!line.contains("fmi2"), "{line}");
            lines.push(line);
        }
        assert_eq!(lines[0], lines[1], "isolation changed the message");
    }
}
