//! `cosim sweep`'s metrics of any variable (`--metric KIND=NAME`) and its defaults:
//!
//! - each metric equals the same statistic computed here from `cosim run`'s CSV of the same
//!   run, to the bit (the sweep records the exchange's values, the run writes them);
//! - with no metric flags, the arm's system gets this project's torque and error columns
//!   and any other system the final value of each output, instead of failing on a column
//!   it does not have.

use fmu_tests::packaged;
use fmu_tests::systems::cosim;

/// The CSV on stdout: its header and rows of numbers (the sweep's `error` field dropped).
fn table(text: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap_or_default()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .filter(|f| !f.is_empty())
                .map(|f| f.parse().unwrap_or_else(|e| panic!("{f}: {e}")))
                .collect()
        })
        .collect();
    (header, rows)
}

#[test]
fn each_metric_is_the_statistic_of_the_runs_recorded_values() {
    let ssp = packaged("ArmControl.ssp").display().to_string();
    let common = ["--parameter-set", "fig6", "--stop", "0.5", "--step", "1e-3"];
    let mut run = vec!["run", &ssp];
    run.extend(common);
    run.extend([
        "--param",
        "controller.lambda=40",
        "--variables",
        "plant.q1",
        "--out",
        "-",
    ]);
    let ran = cosim(&run);
    assert_eq!(ran.code, Some(0), "{ran:?}");
    let (_, rows) = table(&ran.stdout);
    let q1: Vec<f64> = rows.iter().map(|r| r[1]).collect();
    let n = q1.len() as f64;
    let expected = [
        *q1.last().unwrap(),
        q1.iter().copied().fold(f64::INFINITY, f64::min),
        q1.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        q1.iter().sum::<f64>() / n,
        (q1.iter().map(|v| v * v).sum::<f64>() / n).sqrt(),
        q1.iter().fold(0.0f64, |m, v| m.max(v.abs())),
    ];
    let mut sweep = vec!["sweep", &ssp];
    sweep.extend(common);
    sweep.extend([
        "--grid",
        "controller.lambda=40",
        "--metric",
        "final=plant.q1",
        "--metric",
        "min=plant.q1",
        "--metric",
        "max=plant.q1",
        "--metric",
        "mean=plant.q1",
        "--metric",
        "rms=plant.q1",
        "--metric",
        "peak_abs=plant.q1",
        "--threads",
        "1",
        "--quiet",
        "--out",
        "-",
    ]);
    let swept = cosim(&sweep);
    assert_eq!(swept.code, Some(0), "{swept:?}");
    let (header, rows) = table(&swept.stdout);
    assert_eq!(
        header,
        [
            "run",
            "controller.lambda",
            "plant.q1.final",
            "plant.q1.min",
            "plant.q1.max",
            "plant.q1.mean",
            "plant.q1.rms",
            "plant.q1.peak_abs",
            "error"
        ],
        "--metric replaces the default torque and error columns"
    );
    assert_eq!(rows[0][2..], expected);
}

#[test]
fn without_metric_flags_a_foreign_system_reports_each_outputs_final_value() {
    let fmu = packaged("test/Feedthrough.fmu").display().to_string();
    let common = ["--stop", "1", "--step", "0.5"];
    let mut sweep = vec!["sweep", &fmu];
    sweep.extend(common);
    sweep.extend([
        "--param",
        "u=3",
        "--grid",
        "k=1,2",
        "--threads",
        "1",
        "--quiet",
        "--out",
        "-",
    ]);
    let swept = cosim(&sweep);
    assert_eq!(swept.code, Some(0), "{swept:?}");
    let (header, rows) = table(&swept.stdout);
    let mut run = vec!["run", &fmu];
    run.extend(common);
    run.extend(["--param", "k=2", "--param", "u=3", "--out", "-"]);
    let ran = cosim(&run);
    assert_eq!(ran.code, Some(0), "{ran:?}");
    let (columns, run_rows) = table(&ran.stdout);
    let finals: Vec<String> = columns[1..].iter().map(|c| format!("{c}.final")).collect();
    assert_eq!(header[2..header.len() - 1], finals[..]);
    assert_eq!(rows[1][2..], run_rows.last().unwrap()[1..]);
    // Naming a default column the system lacks is still an error, naming it.
    let mut named = vec!["sweep", &fmu];
    named.extend(common);
    named.extend([
        "--grid",
        "k=1",
        "--torque",
        "controller.tau1",
        "--quiet",
        "--out",
        "-",
    ]);
    let refused = cosim(&named);
    assert_eq!(refused.code, Some(1), "{refused:?}");
    assert!(refused.stderr.contains("controller.tau1"), "{refused:?}");
    assert!(refused.stderr.contains("--metric"), "{refused:?}");
}
