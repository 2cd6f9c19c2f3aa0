//! The master's semantics (docs/semantics.md) on real FMUs through the `cosim`
//! binary: no delay along a feedthrough chain under Gauss-Seidel, one step per link under
//! Jacobi, failing FMUs stopping the run with what was recorded
//! kept apart, and the communication grid t_k = t0 + k h.

use std::path::{Path, PathBuf};

use fmu_tests::fmu_path;
use fmu_tests::systems::{column, cosim, entries, results, Outcome, SspBuilder};
use master::algorithm::{self, Algorithm, Experiment};
use master::importer::InstanceOptions;
use master::results::{Columns, MemoryRecorder};
use master::session::LoadedSystem;
use master::system::parse_param_argument;

/// 2^-6: a ramp summed from it is exact, so `x_k = k h = t_k` bit for bit.
const H: f64 = 0.015625;
const STOP: f64 = 1.0;
const STEPS: usize = 64;

/// The links' gains and offsets, chosen so that each link changes the signal.
const K1: f64 = 2.0;
const OFFSET1: f64 = 1.0;
const K2: f64 = -3.0;
const OFFSET2: f64 = 0.5;

fn link1(u: f64) -> f64 {
    K1 * u + OFFSET1
}

fn link2(u: f64) -> f64 {
    K2 * u + OFFSET2
}

/// one (constant 1) -> ramp (Dahlquist with lambda 0: x' = 1) -> f1 -> f2.
fn chain(dir: &Path) -> PathBuf {
    SspBuilder::new()
        .component("one", "test/Feedthrough.fmu")
        .component("ramp", "test/Dahlquist.fmu")
        .component("f1", "test/Feedthrough.fmu")
        .component("f2", "test/Feedthrough.fmu")
        .connect("one.y", "ramp.u")
        .connect("ramp.x", "f1.u")
        .connect("f1.y", "f2.u")
        .write(dir)
}

fn chain_params() -> Vec<String> {
    [
        "one.k=0",
        "one.offset=1",
        "ramp.lambda=0",
        "ramp.x0=0",
        &format!("f1.k={K1}"),
        &format!("f1.offset={OFFSET1}"),
        &format!("f2.k={K2}"),
        &format!("f2.offset={OFFSET2}"),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

fn run_args(system: &Path, out: &Path, stop: f64, step: f64, extra: &[String]) -> Vec<String> {
    let mut args = vec![
        "run".to_string(),
        system.display().to_string(),
        "--stop".into(),
        stop.to_string(),
        "--step".into(),
        step.to_string(),
        "--out".into(),
        out.display().to_string(),
    ];
    for e in extra {
        args.push(e.clone());
    }
    args
}

fn with_params(params: &[String], more: &[&str]) -> Vec<String> {
    let mut args = Vec::new();
    for p in params {
        args.push("--param".to_string());
        args.push(p.clone());
    }
    args.extend(more.iter().map(|s| s.to_string()));
    args
}

fn assert_success(outcome: &Outcome) {
    assert_eq!(outcome.code, Some(0), "cosim failed: {}", outcome.stderr);
}

fn bits(values: &[f64]) -> Vec<u64> {
    values.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn gauss_seidel_passes_a_feedthrough_chain_on_without_delay() {
    let dir = tempfile::tempdir().unwrap();
    let system = chain(&dir.path().join("ssp"));
    let out = dir.path().join("gs.csv");
    let outcome = cosim(&run_args(
        &system,
        &out,
        STOP,
        H,
        &with_params(&chain_params(), &["--algorithm", "gauss-seidel"]),
    ));
    assert_success(&outcome);
    let table = results(&out);
    assert_eq!(table.rows.len(), STEPS + 1, "t0 ..= stop");
    let t: Vec<f64> = (0..=STEPS).map(|k| 0.0 + k as f64 * H).collect();
    assert_eq!(bits(&column(&table, "time")), bits(&t));
    // With a dyadic step every value below is exact, so the comparison is bit for bit.
    assert_eq!(bits(&column(&table, "ramp.x")), bits(&t), "x(t) = t");
    let f1: Vec<f64> = t.iter().map(|&t| link1(t)).collect();
    let f2: Vec<f64> = f1.iter().map(|&u| link2(u)).collect();
    assert_eq!(bits(&column(&table, "f1.y")), bits(&f1));
    assert_eq!(bits(&column(&table, "f2.y")), bits(&f2));
}

#[test]
fn jacobi_delays_a_feedthrough_chain_by_one_step_per_link() {
    let dir = tempfile::tempdir().unwrap();
    let system = chain(&dir.path().join("ssp"));
    let out = dir.path().join("jacobi.csv");
    let outcome = cosim(&run_args(
        &system,
        &out,
        STOP,
        H,
        &with_params(&chain_params(), &["--algorithm", "jacobi"]),
    ));
    assert_success(&outcome);
    let table = results(&out);
    assert_eq!(table.rows.len(), STEPS + 1);
    let t: Vec<f64> = (0..=STEPS).map(|k| 0.0 + k as f64 * H).collect();
    assert_eq!(bits(&column(&table, "time")), bits(&t));
    // The ramp is a state, not a feedthrough, so Jacobi reads it undelayed; and its own
    // input is a constant, so its delay is invisible.
    assert_eq!(bits(&column(&table, "ramp.x")), bits(&t));
    // Initialization propagated the initial outputs, so before the delay has elapsed each
    // link shows the value at t0, not its input's start value.
    let delayed = |k: usize, links: usize| t[k.saturating_sub(links)];
    let f1: Vec<f64> = (0..=STEPS).map(|k| link1(delayed(k, 1))).collect();
    let f2: Vec<f64> = (0..=STEPS).map(|k| link2(link1(delayed(k, 2)))).collect();
    assert_eq!(bits(&column(&table, "f1.y")), bits(&f1));
    assert_eq!(bits(&column(&table, "f2.y")), bits(&f2));
}

/// Dahlquist's exponential with a step that is not a power of two: the chain still equals
/// the function of its source in the same row bit for bit (the links compute `k u + offset`
/// exactly as here), and the source follows e^(-t) up to its rounding.
#[test]
fn gauss_seidel_chain_follows_an_exponential_source_in_the_same_row() {
    let dir = tempfile::tempdir().unwrap();
    let system = SspBuilder::new()
        .component("decay", "test/Dahlquist.fmu")
        .component("f1", "test/Feedthrough.fmu")
        .component("f2", "test/Feedthrough.fmu")
        .connect("decay.x", "f1.u")
        .connect("f1.y", "f2.u")
        .write(&dir.path().join("ssp"));
    let out = dir.path().join("exp.csv");
    let params: Vec<String> = [
        "decay.lambda=-1",
        "decay.x0=1",
        &format!("f1.k={K1}"),
        &format!("f1.offset={OFFSET1}"),
        &format!("f2.k={K2}"),
        &format!("f2.offset={OFFSET2}"),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let steps = 100;
    let h = 0.01;
    let outcome = cosim(&run_args(&system, &out, 1.0, h, &with_params(&params, &[])));
    assert_success(&outcome);
    let table = results(&out);
    assert_eq!(table.rows.len(), steps + 1);
    let time = column(&table, "time");
    let x = column(&table, "decay.x");
    let f1 = column(&table, "f1.y");
    let f2 = column(&table, "f2.y");
    let mut worst = 0.0f64;
    for k in 0..=steps {
        let expected_t = if k == steps { 1.0 } else { 0.0 + k as f64 * h };
        assert_eq!(time[k].to_bits(), expected_t.to_bits(), "row {k}");
        assert_eq!(f1[k].to_bits(), link1(x[k]).to_bits(), "row {k}");
        assert_eq!(f2[k].to_bits(), link2(f1[k]).to_bits(), "row {k}");
        worst = worst.max((x[k] / (-time[k]).exp() - 1.0).abs());
    }
    // x_k = g^k with g = exp(-h) rounded: each step adds at most one rounding of exp (libm
    // is within 1 ulp) and one of the product, so after 100 steps the relative error is at
    // most 100 * 2 * 2^-53 = 2.2e-14; 1e-13 leaves room without hiding a wrong step
    // (a one-step shift would be off by h = 1e-2).
    assert!(worst < 1e-13, "relative error {worst:e}");
}

/// The library route gives the same rows as the binary's CSV: the CSV is a faithful copy of
/// what the master exchanged.
#[test]
fn the_library_run_equals_the_csv_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let system_path = chain(&dir.path().join("ssp"));
    let out = dir.path().join("gs.csv");
    assert_success(&cosim(&run_args(
        &system_path,
        &out,
        STOP,
        H,
        &with_params(&chain_params(), &[]),
    )));
    let table = results(&out);

    let params: Vec<_> = chain_params()
        .iter()
        .map(|p| parse_param_argument(p).unwrap())
        .collect();
    let loaded = LoadedSystem::open(&system_path, None, &params).unwrap();
    let plan = algorithm::Plan::new(&loaded.system);
    let columns = Columns::all_outputs(&loaded.system, &plan);
    assert_eq!(columns.names, table.names);
    let mut recorder = MemoryRecorder::new(&columns);
    let mut slaves = loaded.instantiate(&InstanceOptions::default()).unwrap();
    let experiment = Experiment {
        start: 0.0,
        stop: STOP,
        step: H,
    };
    let done = algorithm::run(
        &loaded.system,
        &mut slaves,
        &experiment,
        Algorithm::GaussSeidel,
        &mut recorder,
    )
    .unwrap();
    assert_eq!(done.rows as usize, table.rows.len());
    for (k, row) in table.rows.iter().enumerate() {
        let mut expected = vec![recorder.times[k]];
        expected.extend(&recorder.rows[k]);
        assert_eq!(bits(row), bits(&expected), "row {k}");
    }
}

/// one (constant 1) -> faulty (y' = u, so y = t), failing from t = 0.5 in `mode`.
fn run_faulty(mode: i32) -> (Outcome, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let system = SspBuilder::new()
        .component("one", "test/Feedthrough.fmu")
        .component("faulty", "test/Faulty.fmu")
        .connect("one.y", "faulty.u")
        .write(&dir.path().join("ssp"));
    std::fs::create_dir(dir.path().join("out")).unwrap();
    let out = dir.path().join("out").join("r.csv");
    let params = [
        "one.k=0".to_string(),
        "one.offset=1".into(),
        format!("faulty.mode={mode}"),
        "faulty.fault_time=0.5".into(),
    ];
    let outcome = cosim(&run_args(
        &system,
        &out,
        STOP,
        H,
        &with_params(&params, &[]),
    ));
    (outcome, dir)
}

/// The failure at `time` from `call`: one `error:` line, last, naming the instance, the call
/// and the time; the 33 rows t = 0 ..= 0.5 kept in r.incomplete.csv with the reason beside;
/// nothing under the complete name and no temporary file left.
fn assert_failed_run(outcome: &Outcome, dir: &Path, call: &str, time: &str, rows: usize) {
    assert_eq!(
        outcome.code,
        Some(1),
        "a clean failure exit: {}",
        outcome.stderr
    );
    let errors = outcome.error_lines();
    assert_eq!(errors.len(), 1, "{}", outcome.stderr);
    assert_eq!(outcome.stderr_lines().last(), Some(&errors[0]));
    let line = errors[0];
    for needle in ["faulty", call, &format!("t = {time}"), "r.incomplete.csv"] {
        assert!(line.contains(needle), "{needle} not in {line}");
    }
    assert!(
        !outcome.stderr.contains("thread 'main' panicked"),
        "the master panicked: {}",
        outcome.stderr
    );
    let out = dir.join("out");
    assert_eq!(
        entries(&out),
        ["r.incomplete.csv", "r.incomplete.txt"],
        "only the incomplete result and its reason"
    );
    let table = results(&out.join("r.incomplete.csv"));
    assert_eq!(table.names, ["one.y", "faulty.y"]);
    assert_eq!(table.rows.len(), rows);
    for (k, row) in table.rows.iter().enumerate() {
        let t = 0.0 + k as f64 * H;
        // Every kept row is a row of the healthy run: y = t exactly with a dyadic step.
        assert_eq!(bits(row), bits(&[t, 1.0, t]), "row {k}");
    }
    let reason = std::fs::read_to_string(out.join("r.incomplete.txt")).unwrap();
    assert!(
        reason.contains(call) && reason.contains("faulty"),
        "{reason}"
    );
}

#[test]
fn an_fmu_error_mid_run_stops_it_keeping_the_rows_so_far() {
    let (outcome, dir) = run_faulty(1);
    // fmi2DoStep(0.5, h) fails after the row for t = 0.5 was recorded: rows 0..=32.
    assert_failed_run(&outcome, dir.path(), "fmi2DoStep", "0.5", 33);
    assert!(outcome.error_lines()[0].contains("fmi2Error"));
}

#[test]
fn a_panicking_fmu_is_fatal_to_the_run_and_the_master_exits_cleanly() {
    let (outcome, dir) = run_faulty(2);
    assert_failed_run(&outcome, dir.path(), "fmi2DoStep", "0.5", 33);
    assert!(outcome.error_lines()[0].contains("fmi2Fatal"));
}

#[test]
fn a_nan_output_stops_the_run_when_it_is_read() {
    let (outcome, dir) = run_faulty(3);
    // The step from 0.5 succeeds and leaves y = NaN; the exchange at the next point reads
    // it and stops before recording the row, so the same 33 finite rows remain.
    assert_failed_run(&outcome, dir.path(), "fmi2GetReal", "0.515625", 33);
    assert!(outcome.error_lines()[0].contains("NaN"));
}

#[test]
fn arm_control_runs_on_the_grid_t0_plus_k_h_to_exactly_the_stop_time() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("arm.csv");
    let outcome = cosim(&run_args(
        &fmu_path("ArmControl.ssp"),
        &out,
        10.0,
        1e-3,
        &[],
    ));
    assert_success(&outcome);
    let table = results(&out);
    assert_eq!(table.rows.len(), 10001);
    let time = column(&table, "time");
    for (k, &t) in time.iter().enumerate() {
        assert_eq!(t.to_bits(), (0.0 + k as f64 * 1e-3).to_bits(), "row {k}");
    }
    assert_eq!(time[10000].to_bits(), 10.0f64.to_bits());
    for name in ["plant.q1", "plant.q2", "controller.tau1", "controller.tau2"] {
        assert!(
            column(&table, name).iter().all(|v| v.is_finite()),
            "{name} has a non-finite value"
        );
    }
}
