//! The memcheck step of `cargo xtask test`: valgrind over a full lifecycle of each FMU, FMI 2.0
//! and FMI 3.0, Co-Simulation and the arm's Model Exchange (`fmu_lifecycle 2` and
//! `fmu_lifecycle 3`, tests crate) and over a short
//! `cosim run`, of the all-Co-Simulation system and of the one with the plant through Model
//! Exchange (CVODE in the master), all release builds. Fails on any invalid access or anything "definitely lost"
//! beyond the documented suppressions of `xtask/memcheck.supp`.

use std::process::Command;

use crate::{cargo, root, run, TaskResult};

/// valgrind's exit status when it found errors (distinct from the programs' own).
const VALGRIND_ERROR: i32 = 99;

fn have_valgrind() -> bool {
    Command::new("valgrind")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
}

fn ensure_valgrind() -> TaskResult {
    if have_valgrind() {
        return Ok(());
    }
    let install = "apt-get install -y valgrind";
    if !is_root() {
        return Err(format!(
            "valgrind is not installed; install it with `sudo {install}` and rerun"
        ));
    }
    let mut apt = Command::new("apt-get");
    apt.args(["install", "-y", "valgrind"]);
    run(apt).map_err(|e| format!("{e}; install valgrind with `{install}`"))?;
    if have_valgrind() {
        Ok(())
    } else {
        Err(format!("`{install}` ran but valgrind still does not start"))
    }
}

/// Runs `program args` under memcheck, printing valgrind's summary lines.
fn memcheck(what: &str, program: &str, args: &[&str]) -> TaskResult {
    let root = root();
    let suppressions = root.join("xtask").join("memcheck.supp");
    let mut command = Command::new("valgrind");
    command
        .current_dir(&root)
        .arg(format!("--error-exitcode={VALGRIND_ERROR}"))
        .args([
            "--leak-check=full",
            "--errors-for-leak-kinds=definite",
            // Symbols of the FMU libraries stay known after dlclose, for the report and the
            // suppressions.
            "--keep-debuginfo=yes",
        ])
        .arg(format!("--suppressions={}", suppressions.display()))
        .arg(crate::target_dir()?.join("release").join(program))
        .args(args);
    eprintln!("xtask: memcheck {what}");
    let out = command
        .output()
        .map_err(|e| format!("cannot start valgrind for {what}: {e}"))?;
    let log = String::from_utf8_lossy(&out.stderr);
    for line in log.lines().filter(|l| {
        l.contains("ERROR SUMMARY") || l.contains("definitely lost") || l.contains("no leaks")
    }) {
        eprintln!("xtask: memcheck {what}: {line}");
    }
    if out.status.success() {
        return Ok(());
    }
    eprintln!("{log}");
    Err(match out.status.code() {
        Some(VALGRIND_ERROR) => {
            format!("valgrind found memory errors or leaks in {what} (log above)")
        }
        _ => format!("{what} failed under valgrind ({}), log above", out.status),
    })
}

pub fn check() -> TaskResult {
    ensure_valgrind()?;
    let mut build = cargo();
    build.args([
        "build",
        "--release",
        "-p",
        "fmu-tests",
        "--bin",
        "fmu_lifecycle",
        "-p",
        "cosim",
        "--bin",
        "cosim",
    ]);
    run(build)?;
    memcheck(
        "the FMI 2.0 lifecycle of each FMU (CS, and ME for the arm)",
        "fmu_lifecycle",
        &["2"],
    )?;
    memcheck(
        "the FMI 3.0 lifecycle of each FMU (CS, and ME for the arm)",
        "fmu_lifecycle",
        &["3"],
    )?;
    let out = scratch_dir()?;
    let csv = out.join("memcheck.csv");
    let csv = csv.to_string_lossy();
    let run = |what: &str, ssp: &str| {
        memcheck(
            what,
            "cosim",
            &["run", ssp, "--stop", "1", "--step", "1e-3", "--out", &csv],
        )
    };
    // The second with the plant through Model Exchange: the master's own CVODE, restarted
    // at every point, and the ME calls of the importer.
    let result = run("cosim run (1 s at 1e-3)", "target/fmu/ArmControl.ssp").and_then(|()| {
        run(
            "cosim run, the plant as Model Exchange (1 s at 1e-3)",
            "target/fmu/ArmControlME.ssp",
        )
    });
    let _ = std::fs::remove_dir_all(&out);
    result
}

/// A fresh directory under target/ for the run's CSV (xtask has no tempfile dependency).
fn scratch_dir() -> Result<std::path::PathBuf, String> {
    let dir = root()
        .join("target")
        .join(format!("memcheck-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    Ok(dir)
}
