//! Needs the third-party corpus beside the checkout (`../shared/fmus`, or `COSIM_CORPUS`): the
//! Reference FMUs of FMI 2.0 and 3.0 run as Model Exchange (`--interface-type me`) with both
//! solvers, against closed-form solutions, their own recurrences, a fine reference and the
//! Co-Simulation run. Where the corpus is absent each test says so and passes, unless
//! CI=true, where its absence fails it.

// Test helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::Command;

use master::results::{read_csv, Table};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A Reference FMU (`2.0/Dahlquist.fmu`), or `None` (after saying so) when the corpus is
/// absent outside CI.
fn reference(relative: &str) -> Option<PathBuf> {
    let corpus = std::env::var_os("COSIM_CORPUS")
        .map_or_else(|| root().join("../shared/fmus"), PathBuf::from);
    let path = corpus.join("reference-fmus").join(relative);
    if path.exists() {
        return Some(path);
    }
    assert!(
        std::env::var("CI").as_deref() != Ok("true"),
        "{} is missing, and CI=true requires the third-party FMU corpus",
        path.display()
    );
    println!(
        "skipped: the Reference FMUs ({}) are not beside this checkout",
        path.display()
    );
    None
}

const VERSIONS: [&str; 2] = ["2.0", "3.0"];

struct Run {
    code: i32,
    stderr: String,
    table: Option<Table>,
    left: Vec<String>,
}

/// `cosim run FMU ARGS --out DIR/r.csv`, with `--interface-type me` unless ARGS choose.
fn run_in(dir: &Path, fmu: &Path, args: &[&str]) -> Run {
    let out = dir.join("r.csv");
    let interface: &[&str] = if args.contains(&"--interface-type") {
        &[]
    } else {
        &["--interface-type", "me"]
    };
    let output = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .arg("run")
        .arg(fmu)
        .args(interface)
        .args(args)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let table = out.is_file().then(|| read_csv(&out).unwrap());
    let mut left: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    Run {
        code: output.status.code().unwrap_or(-1),
        stderr: String::from_utf8_lossy(&output.stderr).into_owned(),
        table,
        left,
    }
}

fn run(fmu: &Path, args: &[&str]) -> Run {
    let dir = tempfile::tempdir().unwrap();
    run_in(dir.path(), fmu, args)
}

fn ok(fmu: &Path, args: &[&str]) -> Table {
    let r = run(fmu, args);
    assert_eq!(r.code, 0, "{} {args:?}: {}", fmu.display(), r.stderr);
    r.table.unwrap()
}

fn column(table: &Table, name: &str) -> Vec<f64> {
    table
        .column(name)
        .unwrap_or_else(|| panic!("no column {name} in {:?}", table.names))
}

fn times(table: &Table) -> Vec<f64> {
    table.rows.iter().map(|r| r[0]).collect()
}

fn max_difference(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn dahlquist_with_euler_is_the_euler_recurrence_bit_for_bit() {
    for version in VERSIONS {
        let Some(fmu) = reference(&format!("{version}/Dahlquist.fmu")) else {
            return;
        };
        let table = ok(&fmu, &["--solver", "euler", "--step", "0.1"]);
        let t = times(&table);
        let x = column(&table, "x");
        assert_eq!(t.len(), 101);
        // x' = -k x with k = 1: one Euler step per communication step, whose length is the
        // difference of the grid points (what the master passes).
        let mut expected = 1.0f64;
        for i in 0..t.len() {
            assert_eq!(x[i], expected, "FMI {version}, t = {}", t[i]);
            if i + 1 < t.len() {
                let h = t[i + 1] - t[i];
                expected += h * -(1.0 * expected);
            }
        }
    }
}

#[test]
fn dahlquist_with_cvode_follows_exp_minus_t_within_the_tolerance() {
    for version in VERSIONS {
        let Some(fmu) = reference(&format!("{version}/Dahlquist.fmu")) else {
            return;
        };
        let error = |tolerance: &str| {
            let table = ok(&fmu, &["--tolerance", tolerance, "--step", "0.1"]);
            let exact: Vec<f64> = times(&table).iter().map(|t| (-t).exp()).collect();
            max_difference(&column(&table, "x"), &exact)
        };
        // CVODE keeps each step's local error within rtol |x| + atol, atol = rtol times
        // the nominal (1): over ten time constants the global error stays within a few
        // times that (2.4e-5 at 1e-5, where FMPy's CVode run errs by 5.7e-5), so 10 rtol
        // is a bound a wrong tolerance or a lost step would break.
        let coarse = error("1e-5");
        assert!(coarse < 1e-4, "FMI {version}: {coarse}");
        // The tolerance reaches the solver: a thousand times tighter, far more accurate.
        let fine = error("1e-8");
        assert!(
            fine < 1e-7 && fine < coarse / 100.0,
            "FMI {version}: {fine}"
        );
    }
}

/// The ball's bounce times from its own model: dropped from 1 m, g = 9.81 m/s2, each bounce
/// keeps 0.7 of the speed.
fn bounces() -> (Vec<f64>, Vec<f64>) {
    let g = 9.81;
    let mut times = vec![(2.0f64 / g).sqrt()];
    let mut speeds = vec![0.7 * g * times[0]];
    for _ in 0..6 {
        let (t, v) = (*times.last().unwrap(), *speeds.last().unwrap());
        times.push(t + 2.0 * v / g);
        speeds.push(0.7 * v);
    }
    (times, speeds)
}

/// The rows at which the velocity turns upwards: the first row after each bounce.
fn bounce_rows(table: &Table) -> Vec<usize> {
    let v = column(table, "v");
    (1..v.len())
        .filter(|&i| v[i] > 0.0 && v[i - 1] <= 0.0)
        .collect()
}

#[test]
fn bouncing_ball_with_cvode_bounces_at_the_right_times() {
    let (exact, speeds) = bounces();
    for version in VERSIONS {
        let Some(fmu) = reference(&format!("{version}/BouncingBall.fmu")) else {
            return;
        };
        let table = ok(&fmu, &["--step", "0.01"]);
        let t = times(&table);
        let h = column(&table, "h");
        let rows = bounce_rows(&table);
        assert!(rows.len() >= exact.len(), "FMI {version}: {rows:?}");
        // Each bounce shows in the first row after it: CVODE's root finding puts the event
        // at the crossing, not at the end of a step.
        for (row, bounce) in rows.iter().zip(&exact) {
            assert!(
                t[*row] > *bounce && t[*row] - bounce <= 0.01 + 1e-12,
                "FMI {version}: a bounce at {bounce} seen at {}",
                t[*row]
            );
        }
        // Between bounces the height is the parabola; 8e-5 is what the tolerance (1e-5,
        // atol 1e-5) gives over six restarts, and a bounce a row late would be off by
        // more than 1e-2.
        for (i, &ti) in t.iter().enumerate() {
            let Some(k) = exact.iter().rposition(|b| *b <= ti) else {
                assert!((h[i] - (1.0 - 9.81 * ti * ti / 2.0)).abs() < 1e-3);
                continue;
            };
            if k + 1 >= exact.len() {
                break;
            }
            let d = ti - exact[k];
            let parabola = speeds[k] * d - 9.81 * d * d / 2.0;
            assert!(
                (h[i] - parabola).abs() < 1e-3,
                "FMI {version}, t = {ti}: h = {} against {parabola}",
                h[i]
            );
        }
    }
}

#[test]
fn bouncing_ball_with_euler_bounces_at_the_end_of_the_step_that_crossed() {
    for version in VERSIONS {
        let Some(fmu) = reference(&format!("{version}/BouncingBall.fmu")) else {
            return;
        };
        let table = ok(&fmu, &["--solver", "euler", "--step", "0.01"]);
        let t = times(&table);
        let h = column(&table, "h");
        let v = column(&table, "v");
        let rows = bounce_rows(&table);
        assert!(rows.len() >= 5, "FMI {version}: {rows:?}");
        for &i in &rows {
            // The Euler step from the row before took h to zero or below; the event then
            // reversed the speed reached, keeping 0.7 of it, and put the ball on the floor.
            let dt = t[i] - t[i - 1];
            let (h_reached, v_reached) = (h[i - 1] + dt * v[i - 1], v[i - 1] + dt * -9.81);
            assert!(
                h[i - 1] > 0.0 && h_reached <= 0.0,
                "FMI {version}, t = {}",
                t[i]
            );
            assert!(
                (v[i] + 0.7 * v_reached).abs() <= 1e-12 * v[i].abs(),
                "FMI {version}, t = {}: v = {} after {v_reached}",
                t[i],
                v[i]
            );
            assert!(h[i] >= 0.0 && h[i] < 1e-300, "FMI {version}: h = {}", h[i]);
        }
        // Seen up to a step late, the first bounce is in the row after it.
        assert!(t[rows[0]] > bounces().0[0] && t[rows[0]] - bounces().0[0] <= 0.01);
    }
}

#[test]
fn stair_steps_at_each_second_and_ends_at_9_with_either_solver() {
    for version in VERSIONS {
        let Some(fmu) = reference(&format!("{version}/Stair.fmu")) else {
            return;
        };
        // 0.3 puts most seconds inside a step: the time event then ends a solver step there.
        for args in [
            &["--step", "0.2"][..],
            &["--step", "0.3"],
            &["--solver", "euler", "--step", "0.2"],
            &["--solver", "euler", "--step", "0.3"],
        ] {
            let r = run(&fmu, args);
            assert_eq!(r.code, 0, "{}", r.stderr);
            assert!(
                r.stderr.contains("Stair ended the simulation at t = 9"),
                "{}",
                r.stderr
            );
            let table = r.table.unwrap();
            let t = times(&table);
            let counter = column(&table, "counter");
            assert_eq!(*t.last().unwrap(), 9.0, "FMI {version} {args:?}");
            for (ti, c) in t.iter().zip(&counter) {
                // A row at a whole second holds the value after that second's event.
                let expected = (ti + 1e-9).floor() + 1.0;
                assert_eq!(*c, expected, "FMI {version} {args:?}, t = {ti}");
            }
        }
    }
}

#[test]
fn van_der_pol_is_within_the_tolerance_of_a_fine_reference() {
    for version in VERSIONS {
        let Some(fmu) = reference(&format!("{version}/VanDerPol.fmu")) else {
            return;
        };
        let reference = ok(&fmu, &["--tolerance", "1e-10", "--step", "0.01"]);
        let x0 = reference.names[0].clone();
        let x1 = reference.names[1].clone();
        let error = |table: &Table| {
            max_difference(&column(table, &x0), &column(&reference, &x0)).max(max_difference(
                &column(table, &x1),
                &column(&reference, &x1),
            ))
        };
        // rtol 1e-5 on states of size 2: 2e-5 per step; over 20 s (three periods) the
        // error found is 1.9e-5, and ten times rtol |x| is the bound.
        let cvode = error(&ok(&fmu, &["--step", "0.01"]));
        assert!(cvode < 2e-4, "FMI {version}: {cvode}");
        // Forward Euler is first order: ten times the step, ten times the error (0.064
        // and 0.64 here), far outside CVODE's.
        let euler = error(&ok(&fmu, &["--solver", "euler", "--step", "0.01"]));
        let finer = error(&ok(
            &fmu,
            &[
                "--solver",
                "euler",
                "--step",
                "0.001",
                "--output-interval",
                "0.01",
            ],
        ));
        let ratio = euler / finer;
        assert!(
            (7.0..14.0).contains(&ratio),
            "FMI {version}: {euler} / {finer}"
        );
    }
}

#[test]
fn feedthrough_with_an_input_file_gives_the_co_simulation_rows_bit_for_bit() {
    for version in VERSIONS {
        let Some(fmu) = reference(&format!("{version}/Feedthrough.fmu")) else {
            return;
        };
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("in.csv");
        // A ramp for the continuous input, jumps of the discrete ones at 0.5 (an event: the
        // time given twice) and 1.25 (between points).
        std::fs::write(
            &input,
            "time,Float64_continuous_input,Float64_discrete_input,Int32_input,Boolean_input\n\
             0,0,0,0,0\n0.5,1,1,3,1\n0.5,2,5,7,0\n1.25,-1,2,-4,1\n",
        )
        .unwrap();
        let input = input.display().to_string();
        let me = ok(&fmu, &["--input", &input, "--step", "0.1"]);
        let cs = ok(
            &fmu,
            &["--input", &input, "--step", "0.1", "--interface-type", "cs"],
        );
        assert_eq!(me.names, cs.names);
        assert_eq!(me.rows, cs.rows, "FMI {version}");
        let int = column(&me, "Int32_output");
        let t = times(&me);
        let at = |x: f64| t.iter().position(|ti| (ti - x).abs() < 1e-9).unwrap();
        assert_eq!((int[at(0.4)], int[at(0.5)], int[at(1.3)]), (0.0, 7.0, -4.0));
    }
}

#[test]
fn an_fmu_without_model_exchange_or_with_a_derivative_without_its_state_is_refused() {
    let Some(ball) = reference("2.0/BouncingBall.fmu") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let xml = fmu_text(&ball, "modelDescription.xml");
    let edited = |name: &str, xml: &str| {
        let path = dir.path().join(name);
        repack(&ball, &path, xml);
        path
    };
    let cut = |from: &str, to: &str| {
        let a = xml.find(from).unwrap();
        let b = xml.find(to).unwrap() + to.len();
        format!("{}{}", &xml[..a], &xml[b..])
    };
    let me_only = edited("MEonly.fmu", &cut("<CoSimulation", "</CoSimulation>"));
    let cs_only = edited("CSonly.fmu", &cut("<ModelExchange", "</ModelExchange>"));
    let no_state = edited(
        "NoState.fmu",
        &xml.replace(
            r#"<Real derivative="2" declaredType="Velocity"/>"#,
            r#"<Real declaredType="Velocity"/>"#,
        ),
    );
    let refused = |fmu: &Path, args: &[&str], needles: &[&str]| {
        let scratch = tempfile::tempdir().unwrap();
        let r = run_in(scratch.path(), fmu, args);
        assert_eq!(r.code, 1, "{}", r.stderr);
        let lines: Vec<&str> = r.stderr.lines().collect();
        assert_eq!(lines.len(), 1, "{}", r.stderr);
        let name = fmu.file_name().unwrap().to_string_lossy();
        assert!(
            lines[0].starts_with("error: ") && lines[0].contains(&*name),
            "{}",
            lines[0]
        );
        for needle in needles {
            assert!(lines[0].contains(needle), "`{needle}` not in {}", lines[0]);
        }
        assert!(r.left.is_empty(), "{:?}", r.left);
    };
    refused(
        &me_only,
        &["--interface-type", "cs"],
        &["does not support Co-Simulation"],
    );
    refused(&cs_only, &[], &["does not support Model Exchange"]);
    refused(&no_state, &[], &["der(h)", "no derivative attribute"]);
    // Without --interface-type an FMU that offers only Model Exchange runs as that.
    let r = run_in(dir.path(), &me_only, &["--interface-type", "me"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let plain = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .arg("run")
        .arg(&me_only)
        .arg("--out")
        .arg(dir.path().join("plain.csv"))
        .output()
        .unwrap();
    assert!(plain.status.success());
    assert_eq!(
        read_csv(&dir.path().join("plain.csv")).unwrap().rows,
        r.table.unwrap().rows
    );
}

#[test]
fn a_failing_solver_or_a_non_finite_derivative_ends_the_run_in_one_line_keeping_the_rows() {
    for version in VERSIONS {
        let Some(dahlquist) = reference(&format!("{version}/Dahlquist.fmu")) else {
            return;
        };
        let Some(van_der_pol) = reference(&format!("{version}/VanDerPol.fmu")) else {
            return;
        };
        let failed = |fmu: &Path, args: &[&str], needles: &[&str], rows: usize| {
            let dir = tempfile::tempdir().unwrap();
            let r = run_in(dir.path(), fmu, args);
            assert_eq!(r.code, 1, "{}", r.stderr);
            let lines: Vec<&str> = r.stderr.lines().collect();
            assert_eq!(lines.len(), 1, "{}", r.stderr);
            for needle in needles {
                assert!(lines[0].contains(needle), "`{needle}` not in {}", lines[0]);
            }
            assert_eq!(r.left, ["r.incomplete.csv", "r.incomplete.txt"]);
            let kept = read_csv(&dir.path().join("r.incomplete.csv")).unwrap();
            assert_eq!(kept.rows.len(), rows, "{}", lines[0]);
        };
        // k = 1e308: the first Euler step overshoots to -1e307, whose derivative overflows.
        let derivatives = if version == "2.0" {
            "fmi2GetDerivatives"
        } else {
            "fmi3GetContinuousStateDerivatives"
        };
        failed(
            &dahlquist,
            &["--solver", "euler", "--step", "0.1", "--param", "k=1e308"],
            &[
                "at t = 0.1",
                "Dahlquist",
                derivatives,
                "an infinite derivative",
            ],
            2,
        );
        // One step of 50000 s over a period of about 7 s is more than 500 CVODE steps.
        // The instance is the modelIdentifier in both versions (the 3.0 modelName differs).
        let name = "VanDerPol";
        failed(
            &van_der_pol,
            &["--stop", "100000", "--step", "50000"],
            &[name, "CVODE failed at t = ", "CV_TOO_MUCH_WORK"],
            1,
        );
    }
}

/// A file of an FMU archive, as text.
fn fmu_text(fmu: &Path, name: &str) -> String {
    let mut archive = zip::ZipArchive::new(std::fs::File::open(fmu).unwrap()).unwrap();
    let mut text = String::new();
    std::io::Read::read_to_string(&mut archive.by_name(name).unwrap(), &mut text).unwrap();
    text
}

/// `fmu` copied to `to` with another model description.
fn repack(fmu: &Path, to: &Path, description: &str) {
    let mut archive = zip::ZipArchive::new(std::fs::File::open(fmu).unwrap()).unwrap();
    let mut out = zip::ZipWriter::new(std::fs::File::create(to).unwrap());
    for i in 0..archive.len() {
        let mut entry = archive.by_index(i).unwrap();
        let name = entry.name().to_owned();
        let options = zip::write::SimpleFileOptions::default();
        if entry.is_dir() {
            out.add_directory(name, options).unwrap();
            continue;
        }
        out.start_file(name.as_str(), options).unwrap();
        if name == "modelDescription.xml" {
            std::io::Write::write_all(&mut out, description.as_bytes()).unwrap();
        } else {
            std::io::copy(&mut entry, &mut out).unwrap();
        }
    }
    out.finish().unwrap();
}

#[test]
fn an_ssp_component_with_implementation_model_exchange_runs_as_the_single_fmu_does() {
    for version in VERSIONS {
        let Some(fmu) = reference(&format!("{version}/Dahlquist.fmu")) else {
            return;
        };
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("resources")).unwrap();
        std::fs::copy(&fmu, dir.path().join("resources/Dahlquist.fmu")).unwrap();
        let component = |name: &str, implementation: &str| {
            format!(
                r#"<ssd:Component name="{name}" source="resources/Dahlquist.fmu"{implementation}>
                  <ssd:Connectors><ssd:Connector name="x" kind="output"><ssc:Real/></ssd:Connector></ssd:Connectors>
                </ssd:Component>"#
            )
        };
        std::fs::write(
            dir.path().join("SystemStructure.ssd"),
            format!(
                r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="Two">
  <ssd:System name="Two"><ssd:Elements>{}{}{}</ssd:Elements></ssd:System>
</ssd:SystemStructureDescription>"#,
                component("me", r#" implementation="ModelExchange""#),
                component("cs", r#" implementation="CoSimulation""#),
                component("any", ""),
            ),
        )
        .unwrap();
        let grid = ["--stop", "2", "--step", "0.1", "--solver", "euler"];
        let system = ok(
            dir.path(),
            &[&grid[..], &["--interface-type", "cs"]].concat(),
        );
        let alone_me = ok(&fmu, &grid);
        let alone_cs = ok(&fmu, &[&grid[..], &["--interface-type", "cs"]].concat());
        let x = |t: &Table, name: &str| column(t, name);
        assert_eq!(x(&system, "me.x"), x(&alone_me, "x"), "FMI {version}");
        assert_eq!(x(&system, "cs.x"), x(&alone_cs, "x"), "FMI {version}");
        // `any` follows --interface-type.
        assert_eq!(x(&system, "any.x"), x(&alone_cs, "x"), "FMI {version}");
        assert_ne!(x(&alone_me, "x"), x(&alone_cs, "x"));
    }
}

#[test]
fn a_sweep_reuses_a_reset_model_exchange_instance_and_gets_the_single_runs_result() {
    let Some(fmu) = reference("2.0/VanDerPol.fmu") else {
        return;
    };
    let single = ok(&fmu, &["--param", "mu=2"]);
    let peak = column(&single, "x0")
        .iter()
        .fold(0.0f64, |m, x| m.max(x.abs()));
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep.csv");
    // One thread: the second run is on the instance the first one left, reset.
    let done = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .arg("sweep")
        .arg(&fmu)
        .args([
            "--grid",
            "mu=2,2",
            "--interface-type",
            "me",
            "--threads",
            "1",
            "--torque",
            "x0",
            "--error",
            "x1",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    let text = std::fs::read_to_string(&out).unwrap();
    let peaks: Vec<f64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
        .collect();
    assert_eq!(peaks, [peak, peak], "{text}");
}

#[test]
fn isolated_model_exchange_runs_are_the_in_process_ones_bit_for_bit() {
    for version in VERSIONS {
        let Some(ball) = reference(&format!("{version}/BouncingBall.fmu")) else {
            return;
        };
        let Some(stair) = reference(&format!("{version}/Stair.fmu")) else {
            return;
        };
        for fmu in [&ball, &stair] {
            for solver in ["cvode", "euler"] {
                let here = ok(fmu, &["--solver", solver]);
                let isolated = ok(fmu, &["--solver", solver, "--isolate"]);
                assert_eq!(here.rows, isolated.rows, "{} {solver}", fmu.display());
            }
        }
    }
}

#[test]
fn an_adaptive_run_saves_and_restores_model_exchange_states() {
    for version in VERSIONS {
        let Some(fmu) = reference(&format!("{version}/VanDerPol.fmu")) else {
            return;
        };
        // The ModelExchange element's canGetAndSetFMUstate is what counts; each restore
        // restarts the solver from the restored states.
        let adaptive = ok(
            &fmu,
            &[
                "--adaptive",
                "1e-4",
                "--step",
                "0.05",
                "--output-interval",
                "0.1",
            ],
        );
        let fixed = ok(&fmu, &["--step", "0.05", "--output-interval", "0.1"]);
        assert_eq!(adaptive.rows.len(), fixed.rows.len());
        // Every restart of CVODE (here one per communication step, at each restore) commits
        // a local error of the order of the tolerance (1e-5 on states of size 2): over 400
        // of them the runs part by about 1e-2, and a restore that lost the state would
        // part them by the size of the states.
        let x = &adaptive.names[0];
        let difference = max_difference(&column(&adaptive, x), &column(&fixed, x));
        assert!(difference < 0.05, "FMI {version}: {difference}");
    }
}

#[test]
fn record_events_adds_the_rows_just_before_and_after_each_bounce() {
    let (exact, _) = bounces();
    for version in VERSIONS {
        let Some(fmu) = reference(&format!("{version}/BouncingBall.fmu")) else {
            return;
        };
        let plain = ok(&fmu, &["--step", "0.01"]);
        let table = ok(&fmu, &["--step", "0.01", "--record-events"]);
        let t = times(&table);
        let h = column(&table, "h");
        let v = column(&table, "v");
        // Pairs of rows at one time: before the bounce falling, after it rising.
        let pairs: Vec<usize> = (1..t.len()).filter(|&i| t[i] == t[i - 1]).collect();
        assert!(pairs.len() >= exact.len(), "FMI {version}: {pairs:?}");
        for (k, (&i, bounce)) in pairs.iter().zip(&exact).enumerate() {
            assert!(v[i - 1] < 0.0 && v[i] > 0.0, "FMI {version}, t = {}", t[i]);
            assert!(h[i - 1].abs() < 1e-9 && h[i] >= 0.0 && h[i] < 1e-300);
            // CVODE's root finder puts each bounce where its own trajectory crosses: 6.6e-7
            // off for the first, the later ones shifted by the states' error so far (up
            // to 8e-5 in h, divided by speeds that fall to 0.7^k of 3.1 m/s; 1e-5 measured
            // by the third, 1.6e-4 by the seventh).
            let bound = 1e-4 / 0.7f64.powi(k as i32);
            assert!(
                (t[i] - bounce).abs() < bound,
                "FMI {version}: {} for {bounce}",
                t[i]
            );
        }
        // Apart from those, the rows are the plain run's, bit for bit.
        let events: Vec<usize> = pairs.iter().flat_map(|&i| [i - 1, i]).collect();
        let rest: Vec<&Vec<f64>> = (0..t.len())
            .filter(|i| !events.contains(i))
            .map(|i| &table.rows[i])
            .collect();
        assert_eq!(rest, plain.rows.iter().collect::<Vec<_>>(), "FMI {version}");
    }
}

#[test]
fn record_events_is_refused_where_it_cannot_apply() {
    let Some(fmu) = reference("2.0/BouncingBall.fmu") else {
        return;
    };
    for (args, needle) in [
        (&["--record-events", "--adaptive", "1e-3"][..], "--adaptive"),
        (&["--record-events", "--isolate"], "--isolate"),
    ] {
        let r = run(&fmu, args);
        assert_eq!(r.code, 1, "{}", r.stderr);
        assert!(
            r.stderr
                .starts_with("error: --record-events is not available with ")
                && r.stderr.contains(needle),
            "{}",
            r.stderr
        );
        assert!(r.left.is_empty(), "{:?}", r.left);
    }
}
