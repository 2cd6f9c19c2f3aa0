//! `cargo xtask demo`: the paper's four experiments run by the co-simulation master on the
//! two FMUs, then the report (figures, `out/summary.md`, `out/index.html`).
//!
//! The runs go through the `cosim` binary as a subprocess, exactly as a user would type
//! them, so the results in `out/` are what the FMUs and the master produce. The report is
//! a release binary of the experiments crate: it also runs the coupling and robustness
//! studies, which are hundreds of simulations.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use crate::{cargo, package, root, run, TaskResult};

/// The paper's experiments, as parameter sets of ArmControl.ssp (docs/paper-errata.md).
const SETS: [&str; 4] = ["fig4", "fig5", "fig6", "fig7"];
const STOP: &str = "10";
const STEP: &str = "1e-3";
/// The scenario run the report draws: fig6 under a disturbance step (libcosim's format).
const SCENARIO: &str = "experiments/scenarios/disturbance_step.yml";
const SCENARIO_RESULT: &str = "scenario_fig6.csv";
/// What the report's scenario figure draws (experiments' `report::SCENARIO_TRACES`, which
/// refuses a result without them).
const SCENARIO_COLUMNS: &str = "plant.tau_d1,controller.tau_d_hat1,controller.err1,controller.tau1";

pub fn demo() -> TaskResult {
    let started = Instant::now();
    package::fmus()?;
    let mut build = cargo();
    build.args([
        "build",
        "--release",
        "-p",
        "cosim",
        "--bin",
        "cosim",
        "-p",
        "experiments",
        "--bin",
        "report",
    ]);
    run(build)?;

    let out = root().join("out");
    std::fs::create_dir_all(&out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let release = crate::target_dir()?.join("release");
    let ssp = package::fmu_dir().join("ArmControl.ssp");
    for set in SETS {
        let csv = out.join(format!("{set}.csv"));
        let mut cosim = Command::new(release.join("cosim"));
        cosim
            .arg("run")
            .arg(relative(&ssp))
            .args(["--stop", STOP, "--step", STEP, "--parameter-set", set])
            .arg("--out")
            .arg(relative(&csv))
            .current_dir(root());
        run(cosim)?;
    }
    let mut scenario = Command::new(release.join("cosim"));
    scenario
        .arg("run")
        .arg(relative(&ssp))
        .args(["--stop", STOP, "--step", STEP, "--parameter-set", "fig6"])
        .args(["--scenario", SCENARIO, "--variables", SCENARIO_COLUMNS])
        .arg("--out")
        .arg(relative(&out.join(SCENARIO_RESULT)))
        .current_dir(root());
    run(scenario)?;

    let mut report = Command::new(release.join("report"));
    report
        .args(["--scenario", SCENARIO_RESULT])
        .arg("--system")
        .arg(relative(&ssp))
        .arg(relative(&out))
        .args(SETS)
        .current_dir(root());
    run(report)?;

    eprintln!(
        "xtask demo: done in {:.0} s; open out/index.html (tables also in out/summary.md)",
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// A path below the workspace root as the commands are shown (they run from the root).
fn relative(path: &Path) -> PathBuf {
    path.strip_prefix(root())
        .map(Path::to_path_buf)
        .unwrap_or_else(|_| path.to_path_buf())
}
