//! `cosim run --input FILE.csv`: inputs driven from a file, through the real command line
//! over the packaged test FMUs. The values reach the FMU at every communication point
//! (and in initialization mode at the start), as the file's semantics say, to the bit; a bad
//! file is refused before the run with one line naming the file, the row and the column,
//! and leaves no results file.
//!
//! `Feedthrough` computes `y = k u + offset` with k = 1 and offset = 0, so its `y` is the
//! value its `u` was set to, exactly.

use std::path::{Path, PathBuf};

use fmu_tests::fmu_path;
use fmu_tests::systems::{column, cosim, entries, results, rewrite_zip, Edit, SspBuilder};

struct Scratch {
    dir: tempfile::TempDir,
}

impl Scratch {
    fn new() -> Scratch {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("out")).unwrap();
        Scratch { dir }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    fn file(&self, name: &str, text: &str) -> PathBuf {
        let path = self.path(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    /// `cosim run SYSTEM --out out/NAME ARGS`, which must succeed; the results' path.
    fn run(&self, system: &Path, name: &str, args: &[&str]) -> PathBuf {
        let out = self.path("out").join(name);
        let mut all = vec![
            "run".to_string(),
            system.display().to_string(),
            "--out".into(),
            out.display().to_string(),
        ];
        all.extend(args.iter().map(|s| s.to_string()));
        let outcome = cosim(&all);
        assert_eq!(outcome.code, Some(0), "{outcome:?}");
        out
    }

    /// As `run`, but the run must be refused with one `error:` line holding every needle,
    /// and leave nothing in `out/`.
    fn refuses(&self, system: &Path, args: &[&str], needles: &[&str]) {
        let out = self.path("out").join("r.csv");
        let mut all = vec![
            "run".to_string(),
            system.display().to_string(),
            "--out".into(),
            out.display().to_string(),
        ];
        all.extend(args.iter().map(|s| s.to_string()));
        let outcome = cosim(&all);
        assert_eq!(outcome.code, Some(1), "a failure exit: {outcome:?}");
        let lines = outcome.stderr_lines();
        assert_eq!(lines.len(), 1, "one line on stderr: {lines:#?}");
        let line = lines[0];
        assert!(line.starts_with("error: "), "{line}");
        for needle in needles {
            assert!(line.contains(needle), "`{needle}` not in {line}");
        }
        assert!(!line.contains("panicked"), "{line}");
        let left = entries(&self.path("out"));
        assert!(left.is_empty(), "no results file may be left: {left:?}");
    }
}

const GRID: [&str; 4] = ["--stop", "1", "--step", "0.1"];

/// The grid `cosim` runs on for GRID: `k * 0.1`, the last point the stop time itself.
fn grid() -> Vec<f64> {
    (0..=10)
        .map(|k| if k == 10 { 1.0 } else { k as f64 * 0.1 })
        .collect()
}

/// The value of a continuous input at `t`, written out here from the file's rules as fmpy
/// 0.3.32 applies them before a step (rows "at" t within a relative 1e-9; at a repeated
/// time the last of its rows; elsewhere fmpy's interpolation formula on the segment that
/// holds t), independently of the master's code.
fn expected(rows: &[(f64, f64)], t: f64) -> f64 {
    let close = |a: f64, b: f64| a == b || (a - b).abs() <= 1e-9 * a.abs().max(b.abs());
    let n = rows.len();
    let Some(i) = rows.iter().position(|r| r.0 >= t) else {
        return rows[n - 1].1;
    };
    if close(t, rows[i].0) && i + 1 < n && close(rows[i].0, rows[i + 1].0) {
        let mut j = i;
        while j + 1 < n && close(rows[j].0, rows[j + 1].0) {
            j += 1;
        }
        return rows[j].1;
    }
    if i == 0 {
        return rows[0].1;
    }
    let ((t0, v0), (t1, v1)) = (rows[i - 1], rows[i]);
    let w0 = (t1 - t) / (t1 - t0);
    w0 * v0 + (1.0 - w0) * v1
}

/// Before the first row, between rows, at a row, at an event, after the last row.
const ROWS: [(f64, f64); 6] = [
    (0.15, 1.5),
    (0.3, -2.0),
    (0.5, 4.0),
    (0.5, 10.0),
    (0.72, 3.3),
    (0.85, -0.7),
];

fn rows_csv() -> String {
    let mut text = String::from("\"time\",\"u\"\n");
    for (t, v) in ROWS {
        text.push_str(&format!("{t},{v}\n"));
    }
    text
}

#[test]
fn an_input_file_drives_a_single_fmu_at_every_grid_point_to_the_bit() {
    let s = Scratch::new();
    let input = s.file("in.csv", &rows_csv());
    let fmu = fmu_path("test/Feedthrough.fmu");
    let out = s.run(
        &fmu,
        "r.csv",
        &[
            &GRID[..],
            &["--input", input.to_str().unwrap()],
            &["--variables", "u,y"],
        ]
        .concat(),
    );
    let table = results(&out);
    assert_eq!(column(&table, "time"), grid());
    // The input as the FMU holds it, and the output computed from it.
    let u = column(&table, "u");
    let y = column(&table, "y");
    for ((t, u), y) in grid().into_iter().zip(u).zip(y) {
        assert_eq!(u.to_bits(), expected(&ROWS, t).to_bits(), "t = {t}: {u}");
        assert_eq!(y.to_bits(), u.to_bits(), "t = {t}: y = {y}");
    }
    // The cases the file was written for, spelled out: the first row before it (at t = 0
    // too, so the value was set before the first row was recorded), the later row at the
    // event, the last row after the end.
    let y = column(&table, "y");
    assert_eq!(y[0], 1.5);
    assert_eq!(y[1], 1.5);
    assert_eq!(y[5], 10.0);
    assert_eq!(y[9], -0.7);
    assert_eq!(y[10], -0.7);
    // Between rows the line through them (to rounding).
    assert!(
        (y[2] - (1.5 + (0.2 - 0.15) / 0.15 * -3.5)).abs() < 1e-12,
        "{}",
        y[2]
    );
    assert!(
        (y[6] - (10.0 + (0.6 - 0.5) / 0.22 * -6.7)).abs() < 1e-12,
        "{}",
        y[6]
    );
}

#[test]
fn in_a_system_columns_name_instances_and_jacobi_passes_them_on_a_step_late() {
    let s = Scratch::new();
    let ssp = SspBuilder::new()
        .component("a", "test/Feedthrough.fmu")
        .component("b", "test/Feedthrough.fmu")
        .connect("a.y", "b.u")
        .write(&s.path("ssp"));
    let input = s.file("in.csv", &rows_csv().replace("\"u\"", "a.u"));
    let with = |name: &str, extra: &[&str]| {
        let args = [&GRID[..], &["--input", input.to_str().unwrap()], extra].concat();
        results(&s.run(&ssp, name, &args))
    };
    let u: Vec<f64> = grid().into_iter().map(|t| expected(&ROWS, t)).collect();
    let gs = with("gs.csv", &[]);
    assert_eq!(column(&gs, "a.y"), u);
    assert_eq!(column(&gs, "b.y"), u, "Gauss-Seidel: within the point");
    let jacobi = with("jacobi.csv", &["--algorithm", "jacobi"]);
    assert_eq!(column(&jacobi, "a.y"), u);
    let b = column(&jacobi, "b.y");
    // The initial exchange is in dependency order whatever the algorithm.
    assert_eq!(b[0], u[0]);
    assert_eq!(&b[1..], &u[..10], "Jacobi: one step late");
}

#[test]
fn isolated_slaves_receive_the_same_inputs() {
    let s = Scratch::new();
    let input = s.file("in.csv", &rows_csv());
    let fmu = fmu_path("test/Feedthrough.fmu");
    let args = [&GRID[..], &["--input", input.to_str().unwrap()]].concat();
    let plain = s.run(&fmu, "plain.csv", &args);
    let isolated = s.run(&fmu, "isolated.csv", &[&args[..], &["--isolate"]].concat());
    assert_eq!(
        std::fs::read(plain).unwrap(),
        std::fs::read(isolated).unwrap()
    );
}

#[test]
fn the_flag_is_documented() {
    let outcome = cosim(&["run", "--help"]);
    assert_eq!(outcome.code, Some(0), "{outcome:?}");
    assert!(
        outcome.stdout.contains("--input <FILE.csv>"),
        "{}",
        outcome.stdout
    );
    assert!(
        outcome.stdout.contains("instance.variable"),
        "{}",
        outcome.stdout
    );
}

/// The test Feedthrough with an Integer and a Boolean input added to its model description,
/// for the checks of those cells (the run is refused before the binary is ever called).
fn with_discrete_inputs(s: &Scratch) -> PathBuf {
    let to = s.path("Discrete.fmu");
    rewrite_zip(&fmu_path("test/Feedthrough.fmu"), &to, |name, xml| {
        if name != "modelDescription.xml" {
            return Edit::Keep;
        }
        let text = String::from_utf8_lossy(xml).replace(
            "  </ModelVariables>",
            "    <ScalarVariable name=\"n\" valueReference=\"10\" causality=\"input\" variability=\"discrete\">\n      <Integer start=\"0\"/>\n    </ScalarVariable>\n    <ScalarVariable name=\"b\" valueReference=\"11\" causality=\"input\" variability=\"discrete\">\n      <Boolean start=\"false\"/>\n    </ScalarVariable>\n  </ModelVariables>",
        );
        Edit::Replace(text.into_bytes())
    });
    to
}

#[test]
fn a_column_naming_no_variable_is_ignored_with_one_warning() {
    let s = Scratch::new();
    let fmu = with_discrete_inputs(&s);
    let plain = s.file("plain.csv", "time,u\n0,1\n1,3\n");
    let extra = s.file("extra.csv", "time,nope,u\n0,9,1\n1,9,3\n");
    let expected = s.run(
        &fmu,
        "plain.csv",
        &[&GRID[..], &["--input", plain.to_str().unwrap()]].concat(),
    );
    let out = s.path("out").join("extra.csv");
    let mut all = vec![
        "run".to_string(),
        fmu.display().to_string(),
        "--out".into(),
        out.display().to_string(),
    ];
    all.extend(GRID.iter().map(|a| a.to_string()));
    all.extend(["--input".to_string(), extra.display().to_string()]);
    let outcome = cosim(&all);
    assert_eq!(outcome.code, Some(0), "{outcome:?}");
    let warnings: Vec<&str> = outcome
        .stderr_lines()
        .into_iter()
        .filter(|l| l.contains("(`nope`) names no variable"))
        .collect();
    assert_eq!(warnings.len(), 1, "{outcome:?}");
    assert!(
        warnings[0].starts_with("warning: ") && warnings[0].contains("extra.csv: column 2"),
        "{}",
        warnings[0]
    );
    assert_eq!(
        std::fs::read(out).unwrap(),
        std::fs::read(expected).unwrap()
    );
}

#[test]
fn a_bad_input_file_is_refused_before_the_run_naming_file_row_and_column() {
    let s = Scratch::new();
    let fmu = with_discrete_inputs(&s);
    let refuses = |name: &str, text: &str, needles: &[&str]| {
        let input = s.file(name, text);
        let args = [&GRID[..], &["--input", input.to_str().unwrap()]].concat();
        s.refuses(&fmu, &args, &[&[name][..], needles].concat());
    };
    refuses(
        "output.csv",
        "time,y\n0,1\n",
        &["column 2 (`y`)", "an output, not an input"],
    );
    refuses(
        "parameter.csv",
        "time,u,k\n0,1,2\n",
        &["column 3 (`k`)", "a parameter, not an input"],
    );
    refuses(
        "unsorted.csv",
        "time,u\n0,1\n0.5,2\n0.4,3\n",
        &["row 4, column 1 (`time`)", "increasing"],
    );
    refuses(
        "text.csv",
        "time,u\n0,1\n1,one\n",
        &["row 3, column 2 (`u`)", "`one` is not a number"],
    );
    refuses(
        "range.csv",
        "time,u,n\n0,1,2\n1,1,2147483648\n",
        &["row 3, column 3 (`n`)", "out of the range"],
    );
    refuses(
        "fraction.csv",
        "time,n\n0,0.5\n",
        &["row 2, column 2 (`n`)", "whole number"],
    );
    refuses(
        "boolean.csv",
        "time,b\n0,true\n1,yes\n",
        &["row 3, column 2 (`b`)", "not a Boolean"],
    );
    refuses(
        "cells.csv",
        "time,u\n0,1\n1,2,3\n",
        &["row 3", "3 cells", "2 columns"],
    );
    refuses("empty.csv", "", &["empty"]);
    refuses("header.csv", "\"time\",\"u\"\n", &["no rows"]);
    refuses(
        "notime.csv",
        "u,n\n0,1\n",
        &["row 1, column 1 (`u`)", "`time`"],
    );
    // Quoted headers and the Integer and Boolean spellings that are fine load: the run
    // goes on to call the binary, which knows no such variables and says so.
    let input = s.file(
        "fine.csv",
        "\"time\",\"n\",\"b\"\n0,-2147483648,1\n1,2147483647,false\n",
    );
    let out = s.path("out").join("fine.csv");
    let outcome = cosim(&[
        "run",
        fmu.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--stop",
        "1",
        "--step",
        "0.1",
        "--input",
        input.to_str().unwrap(),
    ]);
    let line = outcome.error_lines().join("\n");
    assert!(line.contains("fmi2SetInteger"), "{outcome:?}");
    assert!(!line.contains("row "), "{line}");
}

#[test]
fn a_connected_input_cannot_be_driven() {
    let s = Scratch::new();
    let ssp = SspBuilder::new()
        .component("a", "test/Feedthrough.fmu")
        .component("b", "test/Feedthrough.fmu")
        .connect("a.y", "b.u")
        .write(&s.path("ssp"));
    let input = s.file("in.csv", "time,a.u,b.u\n0,1,2\n");
    let args = [&GRID[..], &["--input", input.to_str().unwrap()]].concat();
    s.refuses(
        &ssp,
        &args,
        &["in.csv", "row 1, column 3 (`b.u`)", "connected to a.y"],
    );
    // In a system a bare name names no variable: ignored, with a warning saying how to
    // name it.
    let input = s.file("bare.csv", "time,u\n0,1\n");
    let out = s.path("out").join("bare.csv");
    let mut all = vec!["run".to_string(), ssp.display().to_string(), "--out".into()];
    all.push(out.display().to_string());
    all.extend(
        [&GRID[..], &["--input", input.to_str().unwrap()]]
            .concat()
            .iter()
            .map(|a| a.to_string()),
    );
    let outcome = cosim(&all);
    assert_eq!(outcome.code, Some(0), "{outcome:?}");
    let warning = outcome
        .stderr_lines()
        .into_iter()
        .find(|l| l.contains("column 2 (`u`)"));
    assert!(
        warning
            .is_some_and(|w| w.starts_with("warning: ") && w.contains("instance.variable: a, b")),
        "{outcome:?}"
    );
    std::fs::remove_file(out).unwrap();
    let missing = s.path("missing.csv");
    let args = [&GRID[..], &["--input", missing.to_str().unwrap()]].concat();
    s.refuses(&ssp, &args, &["missing.csv"]);
}

#[test]
fn a_sweep_drives_every_run_from_the_file() {
    let s = Scratch::new();
    let input = s.file("in.csv", &rows_csv());
    let fmu = fmu_path("test/Feedthrough.fmu");
    let out = s.path("out").join("sweep.csv");
    let sweep = |input: &Path| {
        cosim(&[
            "sweep",
            fmu.to_str().unwrap(),
            "--grid",
            "k=1,2,4",
            "--torque",
            "y",
            "--error",
            "y",
            "--rms-from",
            "0",
            "--stop",
            "1",
            "--step",
            "0.1",
            // One worker: the later runs reuse its instances, reset in between.
            "--threads",
            "1",
            "--quiet",
            "--input",
            input.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let outcome = sweep(&input);
    assert_eq!(outcome.code, Some(0), "{outcome:?}");
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let metric = |name: &str| -> Vec<f64> {
        let i = header.iter().position(|h| *h == name).unwrap();
        rows.iter().map(|r| r[i].parse().unwrap()).collect()
    };
    // y = k u; the largest |u| of the file is 10, at the event.
    assert_eq!(metric("y.peak_abs"), [10.0, 20.0, 40.0]);
    let rms = metric("y.rms_from_0");
    assert!(rms[0] > 1.0, "{rms:?}");
    assert_eq!([rms[1], rms[2]], [2.0 * rms[0], 4.0 * rms[0]]);
    std::fs::remove_file(&out).unwrap();
    // A bad file stops the sweep before any run, and leaves nothing.
    let bad = s.file("bad.csv", "time,u\n0,1\n1,x\n");
    let outcome = sweep(&bad);
    assert_eq!(outcome.code, Some(1), "{outcome:?}");
    let lines = outcome.stderr_lines();
    assert_eq!(lines.len(), 1, "{lines:?}");
    assert!(
        lines[0].starts_with("error: ") && lines[0].contains("bad.csv: row 3, column 2 (`u`)"),
        "{}",
        lines[0]
    );
    assert!(
        entries(&s.path("out")).is_empty(),
        "{:?}",
        entries(&s.path("out"))
    );
}
