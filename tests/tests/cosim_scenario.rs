//! `--scenario` (libcosim's format) on real FMUs through the `cosim` binary: a disturbance
//! stepped mid-run on the arm shows in the result at the right row and nowhere before; an
//! override of an output changes what its connection carries; a bias on a driven input adds
//! to what the connection passes; reset and `end` take actions back; bad files are refused
//! in one line naming the file and the event, leaving nothing behind.

use std::path::{Path, PathBuf};

use fmu_tests::fmu_path;
use fmu_tests::systems::{column, cosim, entries, results, SspBuilder};

fn run(system: &Path, out: &Path, flags: &[&str]) -> master::results::Table {
    let mut args: Vec<String> = vec!["run".into(), system.display().to_string()];
    args.extend(flags.iter().map(|s| s.to_string()));
    args.push("--out".into());
    args.push(out.display().to_string());
    let outcome = cosim(&args);
    assert_eq!(outcome.code, Some(0), "{}", outcome.stderr);
    results(out)
}

const ARM: [&str; 6] = [
    "--stop",
    "1",
    "--step",
    "0.001",
    "--variables",
    "plant.q1,plant.dq1,plant.tau_d1,controller.tau1",
];

/// The disturbance on joint 1 stepped to 50 N.m at `at` (held until `reset`, if given).
fn disturbance(dir: &Path, at: f64, reset: Option<f64>) -> PathBuf {
    let mut text = format!(
        "# a step of the disturbance on joint 1\ndefaults:\n  model: plant\n  variable: tau_d1\n\
         events:\n  - time: {at}\n    action: override\n    value: 50.0\n"
    );
    if let Some(r) = reset {
        text.push_str(&format!("  - {{ time: {r}, action: reset }}\n"));
    }
    let file = dir.join("disturbance.yml");
    std::fs::write(&file, text).unwrap();
    file
}

/// The first row whose time is at least `t`.
fn row_at(times: &[f64], t: f64) -> usize {
    times.iter().position(|&x| x >= t - 1e-12).unwrap()
}

#[test]
fn a_disturbance_step_shows_at_its_row_and_nowhere_before() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = fmu_path("ArmControl.ssp");
    let plain = run(&ssp, &dir.path().join("plain.csv"), &ARM);
    let file = disturbance(dir.path(), 0.5, Some(0.8));
    let flags = [&ARM[..], &["--scenario", file.to_str().unwrap()]].concat();
    let stepped = run(&ssp, &dir.path().join("stepped.csv"), &flags);
    let times = column(&stepped, "time");
    let (k, r) = (row_at(&times, 0.5), row_at(&times, 0.8));
    assert_eq!((k, r), (500, 800));
    // Every row before the event is the plain run's, bit for bit.
    assert_eq!(stepped.rows[..k], plain.rows[..k]);
    let tau_d = column(&stepped, "plant.tau_d1");
    assert!(tau_d[..k].iter().all(|&v| v == 0.0));
    assert!(tau_d[k..r].iter().all(|&v| v == 50.0), "{:?}", &tau_d[k..r]);
    assert!(tau_d[r..].iter().all(|&v| v == 0.0));
    // The plant has no feedthrough from its disturbance: its angle at the event's row is
    // the plain run's; from the next row on the torque has acted.
    let (q, q_plain) = (column(&stepped, "plant.q1"), column(&plain, "plant.q1"));
    assert_eq!(q[k], q_plain[k]);
    assert!(
        (q[k + 1] - q_plain[k + 1]).abs() > 1e-9,
        "{} {}",
        q[k + 1],
        q_plain[k + 1]
    );
    let dq = (column(&stepped, "plant.dq1"), column(&plain, "plant.dq1"));
    assert!((dq.0[k + 1] - dq.1[k + 1]).abs() > 1e-3);
}

#[test]
fn an_event_between_points_acts_at_the_next_point() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = fmu_path("ArmControl.ssp");
    let file = disturbance(dir.path(), 0.5004, None);
    let flags = [&ARM[..], &["--scenario", file.to_str().unwrap()]].concat();
    let stepped = run(&ssp, &dir.path().join("late.csv"), &flags);
    let tau_d = column(&stepped, "plant.tau_d1");
    assert_eq!(tau_d[500], 0.0);
    assert!(
        tau_d[501..].iter().all(|&v| v == 50.0),
        "held to the stop time"
    );
}

/// counter (x = t) -> sampler (y = u), at 1 s steps.
fn pair(dir: &Path) -> PathBuf {
    SspBuilder::new()
        .component("counter", "test/Dahlquist.fmu")
        .component("sampler", "test/Feedthrough.fmu")
        .connect("counter.x", "sampler.u")
        .write(dir)
}

const PAIR: [&str; 12] = [
    "--stop",
    "10",
    "--step",
    "1",
    "--param",
    "counter.lambda=0",
    "--param",
    "counter.x0=0",
    "--param",
    "counter.u=1",
    "--variables",
    "counter.x,sampler.u,sampler.y",
];

#[test]
fn an_output_override_changes_what_its_connection_carries_and_a_bias_adds_to_an_input() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = pair(&dir.path().join("ssp"));
    // JSON, as libcosim also reads it.
    let file = dir.path().join("actions.json");
    std::fs::write(
        &file,
        r#"{"events": [
            {"time": 3, "model": "counter", "variable": "x", "action": "override", "value": 100},
            {"time": 5, "model": "counter", "variable": "x", "action": "reset"},
            {"time": 6, "model": "sampler", "variable": "u", "action": "bias", "value": 0.5}
        ], "end": 8}"#,
    )
    .unwrap();
    let flags = [&PAIR[..], &["--scenario", file.to_str().unwrap()]].concat();
    let table = run(&ssp, &dir.path().join("pair.csv"), &flags);
    // Gauss-Seidel passes x to u to y within a point. The counter integrates on: the
    // override is what its output reads as, not its state.
    let x = [0.0, 1.0, 2.0, 100.0, 100.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0];
    let y = [0.0, 1.0, 2.0, 100.0, 100.0, 5.0, 6.5, 7.5, 8.0, 9.0, 10.0];
    assert_eq!(column(&table, "counter.x"), x);
    assert_eq!(column(&table, "sampler.y"), y);
    // The recorded connected input is what the sampler was given: y = u, the bias included.
    assert_eq!(column(&table, "sampler.u"), y);
}

/// `sampler.u` overridden to 50 from 3 s and reset at 6 s, on the pair at 1 s steps.
fn override_input(dir: &Path) -> PathBuf {
    let file = dir.join("override.yml");
    std::fs::write(
        &file,
        [
            "defaults: { model: sampler, variable: u }",
            "events:",
            "  - { time: 3, action: override, value: 50 }",
            "  - { time: 6, action: reset }",
            "",
        ]
        .join("\n"),
    )
    .unwrap();
    file
}

#[test]
fn an_override_of_a_connected_input_shows_in_its_column_over_the_rows_the_fmu_got_it() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = pair(&dir.path().join("ssp"));
    let file = override_input(dir.path());
    let with = [&PAIR[..], &["--scenario", file.to_str().unwrap()]].concat();
    let plain_csv = dir.path().join("plain.csv");
    run(&ssp, &plain_csv, &PAIR);
    let over_csv = dir.path().join("over.csv");
    let table = run(&ssp, &over_csv, &with);
    let t: Vec<f64> = (0..=10).map(f64::from).collect();
    let given = [0.0, 1.0, 2.0, 50.0, 50.0, 50.0, 6.0, 7.0, 8.0, 9.0, 10.0];
    assert_eq!(column(&table, "counter.x"), t, "the connection's value");
    assert_eq!(column(&table, "sampler.u"), given);
    // The sampler's own word for what it was given: y = u, within the same point.
    assert_eq!(column(&table, "sampler.y"), given);
    // Outside [3, 6) every row is the run without the scenario, byte for byte.
    let (plain, over) = (
        std::fs::read_to_string(&plain_csv).unwrap(),
        std::fs::read_to_string(&over_csv).unwrap(),
    );
    let (plain, over): (Vec<&str>, Vec<&str>) = (plain.lines().collect(), over.lines().collect());
    assert_eq!(plain.len(), 12, "the header and 11 rows");
    for (row, (p, o)) in plain.iter().zip(&over).enumerate() {
        // Line 0 is the header; line 1 + k the row at t = k.
        let inside = (4..=6).contains(&row);
        assert_eq!(p == o, !inside, "line {row}: {p} / {o}");
    }

    // Jacobi sets the inputs after the row from the values in it: the row at t_k shows the
    // value the step from t_k uses, which the sampler's y shows one row later.
    let jacobi = [&with[..], &["--algorithm", "jacobi"]].concat();
    let table = run(&ssp, &dir.path().join("jacobi.csv"), &jacobi);
    let u = column(&table, "sampler.u");
    assert_eq!(u, given);
    let y = column(&table, "sampler.y");
    assert_eq!(y[0], 0.0);
    assert_eq!(y[1..], u[..10]);

    // Every 2 s the sampler is given a value: the override acts at 4 and is taken back at
    // 6; in between the input holds what it was last given, and so does its column.
    let rates = [&with[..], &["--step-of", "sampler=2"]].concat();
    let table = run(&ssp, &dir.path().join("rates.csv"), &rates);
    let held = [0.0, 0.0, 2.0, 2.0, 50.0, 50.0, 6.0, 6.0, 8.0, 8.0, 10.0];
    assert_eq!(column(&table, "sampler.u"), held);
    assert_eq!(column(&table, "sampler.y"), held);
    assert_eq!(column(&table, "counter.x"), t);
}

/// `cosim run` on the pair with the scenario `text`, refused in one line naming the file
/// and every one of `named`, and nothing left in `dir`.
fn refused(dir: &Path, ssp: &Path, text: &str, named: &[&str]) {
    let file = dir.join("bad.yml");
    std::fs::write(&file, text).unwrap();
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let mut args: Vec<String> = vec!["run".into(), ssp.display().to_string()];
    args.extend(PAIR.iter().map(|s| s.to_string()));
    args.extend(["--scenario".into(), file.display().to_string()]);
    args.extend(["--out".into(), out.join("r.csv").display().to_string()]);
    let outcome = cosim(&args);
    assert_eq!(outcome.code, Some(1), "{}", outcome.stderr);
    let errors = outcome.error_lines();
    assert_eq!(errors.len(), 1, "{}", outcome.stderr);
    assert!(errors[0].contains("bad.yml"), "{}", errors[0]);
    for name in named {
        assert!(errors[0].contains(name), "{name} not in {}", errors[0]);
    }
    assert!(
        entries(&out).is_empty(),
        "a refused run left {:?}",
        entries(&out)
    );
}

#[test]
fn a_bad_scenario_is_one_line_naming_the_file_and_the_event() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = pair(&dir.path().join("ssp"));
    let event = |body: &str| {
        format!("events:\n  - {{time: 2, {body}}}\n  - {{time: 4, model: counter, variable: x, action: reset}}\n")
    };
    refused(
        dir.path(),
        &ssp,
        &event("model: countr, variable: x, action: reset"),
        &["event 1 (time 2)", "no model `countr`", "counter, sampler"],
    );
    refused(
        dir.path(),
        &ssp,
        &event("model: counter, variable: z, action: reset"),
        &["event 1 (time 2)", "`counter` has no variable `z`"],
    );
    refused(
        dir.path(),
        &ssp,
        &event("model: counter, variable: x, action: set, value: 1"),
        &["event 1 (time 2)", "action `set`"],
    );
    refused(
        dir.path(),
        &ssp,
        &event("model: counter, variable: x, action: override"),
        &["event 1 (time 2)", "needs a `value`"],
    );
    refused(
        dir.path(),
        &ssp,
        &event("model: counter, variable: lambda, action: override, value: 1"),
        &["event 1 (time 2)", "not tunable"],
    );
    refused(
        dir.path(),
        &ssp,
        "events:\n  - {time: 11, model: counter, variable: x, action: reset}\n",
        &["event 1 (time 11)", "outside the run"],
    );
    refused(
        dir.path(),
        &ssp,
        "events:\n  - {time: 2, model: counter, variable: x}\n",
        &["event 1 (time 2)", "no `action`"],
    );
    refused(
        dir.path(),
        &ssp,
        "events:\n  - {time: 2, modle: counter}\n",
        &["unknown field `modle`"],
    );
}

#[test]
fn isolated_and_in_process_runs_under_a_scenario_write_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = fmu_path("ArmControl.ssp");
    let file = disturbance(dir.path(), 0.5, Some(0.8));
    let flags = [&ARM[..], &["--scenario", file.to_str().unwrap()]].concat();
    let (inside, apart) = (dir.path().join("in.csv"), dir.path().join("iso.csv"));
    run(&ssp, &inside, &flags);
    run(&ssp, &apart, &[&flags[..], &["--isolate"]].concat());
    let bytes = std::fs::read(&inside).unwrap();
    assert_eq!(bytes, std::fs::read(&apart).unwrap());
    let plain = dir.path().join("plain.csv");
    run(&ssp, &plain, &ARM);
    assert_ne!(bytes, std::fs::read(&plain).unwrap(), "the scenario acted");
}

/// The sweep's metrics and an isolated run read the same column: what the sampler was given.
#[test]
fn a_sweep_and_an_isolated_run_see_the_overridden_connected_input_too() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = pair(&dir.path().join("ssp"));
    let file = override_input(dir.path());
    let with = [&PAIR[..], &["--scenario", file.to_str().unwrap()]].concat();
    let inside = dir.path().join("in.csv");
    let table = run(&ssp, &inside, &with);
    let apart = dir.path().join("iso.csv");
    run(&ssp, &apart, &[&with[..], &["--isolate"]].concat());
    assert_eq!(
        std::fs::read(&inside).unwrap(),
        std::fs::read(&apart).unwrap()
    );
    let u = column(&table, "sampler.u");
    let sweep_out = dir.path().join("sweep.csv");
    let mut args: Vec<String> = vec!["sweep".into(), ssp.display().to_string()];
    args.extend(
        [
            "--stop",
            "10",
            "--step",
            "1",
            "--param",
            "counter.lambda=0",
            "--param",
            "counter.u=1",
            "--grid",
            "counter.x0=0",
            "--metric",
            "max=sampler.u",
            "--metric",
            "mean=sampler.u",
            "--scenario",
            file.to_str().unwrap(),
            "--threads",
            "1",
            "--quiet",
            "--out",
        ]
        .map(String::from),
    );
    args.push(sweep_out.display().to_string());
    let outcome = cosim(&args);
    assert_eq!(outcome.code, Some(0), "{}", outcome.stderr);
    let text = std::fs::read_to_string(&sweep_out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0], "run,counter.x0,sampler.u.max,sampler.u.mean,error",
        "{text}"
    );
    let cells: Vec<&str> = lines[1].split(',').collect();
    let mean = u.iter().sum::<f64>() / u.len() as f64;
    assert_eq!(cells[2].parse::<f64>().unwrap(), 50.0, "{text}");
    assert_eq!(cells[3].parse::<f64>().unwrap(), mean, "{text}");
    assert_eq!(cells[4], "", "{text}");
}
