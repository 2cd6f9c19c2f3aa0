//! An FMI 2.0 FMU that is Model Exchange and nothing else (`c/me_only.c`, built here with
//! the C compiler, $CC or cc): its binary exports no fmi2DoStep and no fmi2Get*Status, as
//! ME-only exporters build them, and `cosim run` runs it without --interface-type.

// Test helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use master::results::read_csv;

const SOURCE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/c/me_only.c");

const DESCRIPTION: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="MeOnly" guid="{me-only}" numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="me_only"/>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>
  <ModelVariables>
    <ScalarVariable name="x" valueReference="0" causality="local" variability="continuous" initial="exact"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="der(x)" valueReference="1" causality="local" variability="continuous"><Real derivative="1"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="2" causality="parameter" variability="fixed" initial="exact"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="3" causality="output" variability="continuous"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="4"/></Outputs>
    <Derivatives><Unknown index="2"/></Derivatives>
  </ModelStructure>
</fmiModelDescription>
"#;

fn build(dir: &Path) -> PathBuf {
    let so = dir.join("me_only.so");
    let built = Command::new(std::env::var_os("CC").unwrap_or_else(|| "cc".into()))
        .args(["-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-o"])
        .arg(&so)
        .arg(SOURCE)
        .output()
        .expect("a C compiler ($CC or cc) is a prerequisite");
    assert!(built.status.success(), "{built:?}");
    let fmu = dir.join("MeOnly.fmu");
    let mut zip = zip::ZipWriter::new(std::fs::File::create(&fmu).unwrap());
    let options = zip::write::SimpleFileOptions::default();
    zip.start_file("modelDescription.xml", options).unwrap();
    zip.write_all(DESCRIPTION.as_bytes()).unwrap();
    zip.start_file("binaries/linux64/me_only.so", options)
        .unwrap();
    zip.write_all(&std::fs::read(&so).unwrap()).unwrap();
    zip.finish().unwrap();
    fmu
}

#[test]
fn a_model_exchange_only_binary_runs_with_its_time_event() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = build(dir.path());
    let out = dir.path().join("r.csv");
    let done = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .arg("run")
        .arg(&fmu)
        .args(["--solver", "euler", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    let table = read_csv(&out).unwrap();
    assert_eq!(table.names, ["y"]);
    // x' = -x by Euler at 0.1, halved by the time event at 0.5, which the row at 0.5 shows.
    let mut x = 1.0f64;
    for (i, row) in table.rows.iter().enumerate() {
        let t = row[0];
        if (t - 0.5).abs() < 1e-12 {
            x /= 2.0;
        }
        assert_eq!(row[1], x, "t = {t}");
        if let Some(next) = table.rows.get(i + 1) {
            x += (next[0] - t) * -x;
        }
    }
    assert_eq!(table.rows.len(), 11);

    // Asked for Co-Simulation, it is refused saying why.
    let refused = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .arg("run")
        .arg(&fmu)
        .args(["--interface-type", "cs", "--out"])
        .arg(dir.path().join("cs.csv"))
        .output()
        .unwrap();
    assert_eq!(refused.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        stderr.contains("does not support Co-Simulation"),
        "{stderr}"
    );
}
