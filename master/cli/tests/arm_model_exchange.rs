//! Needs `cargo xtask fmus` (`target/fmu/TwoLinkArm.fmu` and `target/fmu/fmi3/TwoLinkArm.fmu`;
//! without them the test fails, saying so): our arm, which is a Model Exchange FMU as well,
//! integrated by cosim's CVODE agrees with its own Co-Simulation run, whose sixth-order
//! Runge-Kutta integrates the same right-hand side.

// Test helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::Command;

use master::results::{read_csv, Table};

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

fn run(fmu: &Path, args: &[&str]) -> Table {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.csv");
    let done = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .arg("run")
        .arg(fmu)
        .args(["--stop", "2"])
        .args(args)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    read_csv(&out).unwrap()
}

#[test]
fn the_arm_as_model_exchange_follows_its_co_simulation_run() {
    for fmu in [built("TwoLinkArm.fmu"), built("fmi3/TwoLinkArm.fmu")] {
        let cs = run(&fmu, &[]);
        let me = run(&fmu, &["--interface-type", "me", "--tolerance", "1e-9"]);
        assert_eq!(me.names, cs.names);
        assert_eq!(me.rows.len(), cs.rows.len());
        let worst = me
            .rows
            .iter()
            .zip(&cs.rows)
            .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
            .fold(0.0, f64::max);
        // 5.7e-8 measured over 2 s: CVODE at 1e-9 and the Runge-Kutta method at its 2 ms
        // sub-steps (its own error some 1e-8); a wrong derivative or a lost restart would
        // part them by far more than 1e-6.
        assert!(worst < 1e-6, "{}: {worst}", fmu.display());
    }
}
