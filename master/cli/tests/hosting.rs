//! `cosim run` as a host for FMUs other tools export: the exact grid, a normal end, the
//! output interval, any variable by glob, lenient model descriptions, SSP defaults and
//! `cosim info`. Over the test FMUs of `cargo xtask fmus` (`target/fmu/test/Rogue.fmu`,
//! whose `clock` output is the time it reached, and `target/fmu/ArmControl.ssp`); without
//! them the tests fail and say so. The Reference FMU Stair and EDALab's uart come from the
//! third-party corpus beside the checkout (`../shared/fmus`): where it is absent those
//! two tests say so and pass, unless CI=true, where its absence fails them.

// Test helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::Command;

use master::results::{read_csv, Table};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn built(relative: &str) -> PathBuf {
    let path = root().join("target/fmu").join(relative);
    assert!(
        path.exists(),
        "{} is missing: run `cargo xtask fmus` first",
        path.display()
    );
    path
}

fn rogue() -> PathBuf {
    built("test/Rogue.fmu")
}

/// The third-party corpus, or `None` (after saying so) when it is absent outside CI.
fn corpus(relative: &str) -> Option<PathBuf> {
    let path = root().join("../shared/fmus").join(relative);
    if path.exists() {
        return Some(path);
    }
    assert!(
        std::env::var("CI").as_deref() != Ok("true"),
        "{} is missing, and CI=true requires the third-party FMU corpus",
        path.display()
    );
    println!(
        "skipped: the third-party FMU corpus (../shared/fmus/{relative}) is not beside this checkout"
    );
    None
}

struct Run {
    code: i32,
    stderr: String,
    table: Option<Table>,
    /// The files the run left in its directory.
    left: Vec<String>,
}

fn cosim(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `cosim run SYSTEM ARGS --out DIR/r.csv` in a fresh directory.
fn run(system: &Path, args: &[&str]) -> Run {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.csv");
    let system = system.display().to_string();
    let out_s = out.display().to_string();
    let mut all = vec!["run", system.as_str()];
    all.extend_from_slice(args);
    all.extend(["--out", out_s.as_str()]);
    let (code, _, stderr) = cosim(&all);
    let table = out.is_file().then(|| read_csv(&out).unwrap());
    let mut left: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    Run {
        code,
        stderr,
        table,
        left,
    }
}

fn ok(system: &Path, args: &[&str]) -> (Table, String) {
    let r = run(system, args);
    assert_eq!(r.code, 0, "{args:?}: {}", r.stderr);
    assert!(!r.stderr.contains("error"), "{}", r.stderr);
    (r.table.unwrap(), r.stderr)
}

/// A refusal: exit 1, one `error:` line holding every `needles`, no file left.
fn refused(system: &Path, args: &[&str], needles: &[&str]) {
    let r = run(system, args);
    assert_eq!(r.code, 1, "{args:?}: {}", r.stderr);
    let lines: Vec<&str> = r.stderr.lines().collect();
    assert_eq!(lines.len(), 1, "one line: {:?}", r.stderr);
    assert!(lines[0].starts_with("error: "), "{}", lines[0]);
    for needle in needles {
        assert!(lines[0].contains(needle), "`{needle}` not in {}", lines[0]);
    }
    assert!(r.left.is_empty(), "no output may be left: {:?}", r.left);
}

fn column(table: &Table, name: &str) -> Vec<f64> {
    table
        .column(name)
        .unwrap_or_else(|| panic!("no column {name} in {:?}", table.names))
}

fn times(table: &Table) -> Vec<f64> {
    table.rows.iter().map(|r| r[0]).collect()
}

fn bits(values: &[f64]) -> Vec<u64> {
    values.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn every_step_lands_on_the_grid_point_to_the_bit() {
    // Rogue keeps its clock as C FMUs do, t + h: it reads each row's time exactly only if
    // every fmi2DoStep was passed t_{k+1} - t_k. 0.1 + k 0.1 is where passing h drifts.
    let (table, _) = ok(
        &rogue(),
        &["--start", "0.1", "--stop", "100.1", "--step", "0.1"],
    );
    let t = times(&table);
    assert_eq!(t.len(), 1001);
    assert_eq!(bits(&column(&table, "clock")), bits(&t));
    for (k, &time) in t.iter().enumerate().take(1000) {
        assert_eq!(time.to_bits(), (0.1 + k as f64 * 0.1).to_bits(), "t_{k}");
    }
    assert_eq!(t[1000], 100.1, "the last point is the stop time");
}

#[test]
fn a_step_that_does_not_divide_the_interval_ends_with_a_shorter_one() {
    for extra in [&[][..], &["--isolate"][..]] {
        let mut args = vec!["--stop", "1", "--step", "0.3"];
        args.extend_from_slice(extra);
        let (table, _) = ok(&rogue(), &args);
        let t = times(&table);
        assert_eq!(t, [0.0, 0.3, 0.6, 3.0 * 0.3, 1.0], "{extra:?}");
        assert_eq!(bits(&column(&table, "clock")), bits(&t), "{extra:?}");
    }
}

/// Rogue in one of its end modes, 0..1 at 0.1, ending from `at` on.
fn ending(mode: i32, at: &str, extra: &[&str]) -> Run {
    let mode = format!("mode={mode}");
    let at = format!("fault_time={at}");
    let mut args = vec![
        "--stop", "1", "--step", "0.1", "--param", &mode, "--param", &at,
    ];
    args.extend_from_slice(extra);
    run(&rogue(), &args)
}

const END: i32 = 7;
const END_UNREPORTED: i32 = 8;
const DISCARD: i32 = 9;

#[test]
fn an_fmu_that_ends_the_simulation_ends_the_run_normally_at_its_time() {
    let mut tables = Vec::new();
    for extra in [&[][..], &["--isolate"][..]] {
        let r = ending(END, "0.45", extra);
        assert_eq!(r.code, 0, "{extra:?}: {}", r.stderr);
        assert_eq!(r.left, ["r.csv"]);
        let lines: Vec<&str> = r.stderr.lines().collect();
        assert_eq!(lines.len(), 1, "one line says so: {:?}", r.stderr);
        assert!(
            lines[0].contains("Rogue ended the simulation at t = 0.45")
                && lines[0].contains("before the stop time 1")
                && lines[0].contains("a normal end"),
            "{}",
            lines[0]
        );
        let table = r.table.unwrap();
        let t = times(&table);
        assert_eq!(t.len(), 6);
        assert_eq!(t[5], 0.45, "the last row is at the time the FMU reached");
        assert_eq!(column(&table, "clock")[5], 0.45);
        tables.push(table);
    }
    assert_eq!(tables[0], tables[1], "isolated, the same rows");
}

#[test]
fn without_a_reported_time_the_last_row_is_at_the_end_of_the_step() {
    let r = ending(END_UNREPORTED, "0.45", &[]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stderr.contains("did not say when"), "{}", r.stderr);
    let table = r.table.unwrap();
    assert_eq!(*times(&table).last().unwrap(), 0.5);
    assert_eq!(*column(&table, "clock").last().unwrap(), 0.5);
}

#[test]
fn a_discard_without_an_end_is_still_a_failure() {
    let r = ending(DISCARD, "0.45", &[]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    let error = r.stderr.lines().find(|l| l.starts_with("error:")).unwrap();
    assert!(
        error.contains("at t = 0.5") && error.contains("fmi2DoStep returned fmi2Discard"),
        "{error}"
    );
    assert_eq!(r.left, ["r.incomplete.csv", "r.incomplete.txt"]);
}

#[test]
fn the_reference_fmu_stair_ends_at_9_as_its_reference_result() {
    let (Some(fmu), Some(reference)) = (
        corpus("reference-fmus/2.0/Stair.fmu"),
        corpus("reference-fmus/results/Stair/Stair_out.csv"),
    ) else {
        return;
    };
    // Its own DefaultExperiment: 0..10 at 0.2; it terminates at t = 9.
    let (table, stderr) = ok(&fmu, &[]);
    assert!(
        stderr.contains("Stair ended the simulation at t = 9"),
        "{stderr}"
    );
    let expected = read_csv(&reference).unwrap();
    assert_eq!(table.names, ["counter"]);
    assert_eq!(expected.names, ["counter"]);
    let flat = |t: &Table| t.rows.iter().flatten().copied().collect::<Vec<f64>>();
    assert_eq!(
        bits(&flat(&table)),
        bits(&flat(&expected)),
        "every time and counter value of the reference"
    );
}

#[test]
fn rows_every_output_interval_and_at_the_stop_time() {
    // 0..1 at 0.1, a row every 0.3: 0, 0.3, 0.6, 0.9 and the stop time.
    let (table, _) = ok(
        &rogue(),
        &["--stop", "1", "--step", "0.1", "--output-interval", "0.3"],
    );
    let t = times(&table);
    assert_eq!(t.len(), 5, "{t:?}");
    assert_eq!(bits(&t[..4]), bits(&[0.0, 0.1 * 3.0, 0.1 * 6.0, 0.1 * 9.0]));
    assert_eq!(t[4], 1.0);
    // The steps were all taken: the clock is on the grid at every row.
    assert_eq!(bits(&column(&table, "clock")), bits(&t));
}

#[test]
fn an_output_interval_that_is_no_multiple_of_the_step_is_refused_with_the_nearest() {
    refused(
        &rogue(),
        &["--stop", "1", "--step", "0.1", "--output-interval", "0.25"],
        &["--output-interval 0.25", "0.2 and 0.3"],
    );
    // The step may come from the DefaultExperiment (0.01 for Rogue).
    refused(
        &rogue(),
        &["--output-interval", "0.015"],
        &["0.01 and 0.02"],
    );
    refused(
        &rogue(),
        &["--output-interval", "-1"],
        &["--output-interval -1", "positive"],
    );
}

#[test]
fn variables_by_glob_over_every_causality() {
    let (table, _) = ok(
        &rogue(),
        &[
            "--stop",
            "0.5",
            "--step",
            "0.1",
            "--param",
            "fault_time=0.75",
            "--variables",
            "*",
        ],
    );
    // Model order: output, input, parameters, output; each read at every row.
    assert_eq!(
        table.names,
        ["y", "u", "fault_time", "mode", "clock", "tolerance"]
    );
    assert!(column(&table, "fault_time").iter().all(|&v| v == 0.75));
    assert!(column(&table, "mode").iter().all(|&v| v == 0.0));
    assert!(column(&table, "u").iter().all(|&v| v == 0.0));
    // In the order asked, each once, a single FMU's bare names too.
    let (table, _) = ok(
        &rogue(),
        &["--variables", "clock,Rogue.?,*_time,clock", "--stop", "0.1"],
    );
    assert_eq!(table.names, ["clock", "y", "u", "fault_time"]);
}

#[test]
fn a_pattern_that_matches_nothing_is_refused_naming_it() {
    refused(
        &rogue(),
        &["--variables", "y,z*"],
        &["`z*`", "matches no variable"],
    );
    refused(&rogue(), &["--variables", "nothing"], &["nothing"]);
}

/// The FMU `fmu` unpacked into `dir`, its model description passed through `edit`.
fn unpacked(fmu: &Path, dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    let file = std::fs::File::open(fmu).unwrap();
    let mut zip = zip::ZipArchive::new(file).unwrap();
    let root = dir.join(fmu.file_name().unwrap());
    zip.extract(&root).unwrap();
    let md = root.join("modelDescription.xml");
    let text = std::fs::read_to_string(&md).unwrap();
    let edited = edit(text.clone());
    assert_ne!(edited, text, "the edit changed nothing");
    std::fs::write(&md, edited).unwrap();
    root
}

/// Zips the directory `dir` into `archive` (replacing it).
fn pack(dir: &Path, archive: &Path) {
    fn add(zip: &mut zip::ZipWriter<std::fs::File>, root: &Path, dir: &Path) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let name = path
                .strip_prefix(root)
                .unwrap()
                .to_string_lossy()
                .into_owned();
            if path.is_dir() {
                add(zip, root, &path);
            } else {
                let options = zip::write::SimpleFileOptions::default()
                    .compression_method(zip::CompressionMethod::Stored);
                zip.start_file(name, options).unwrap();
                std::io::copy(&mut std::fs::File::open(&path).unwrap(), zip).unwrap();
            }
        }
    }
    let mut zip = zip::ZipWriter::new(std::fs::File::create(archive).unwrap());
    add(&mut zip, dir, dir);
    zip.finish().unwrap();
}

/// Rogue's description with its ModelStructure/Outputs removed.
fn without_outputs_structure(text: String) -> String {
    let start = text.find("<Outputs>").unwrap();
    let end = text.find("</Outputs>").unwrap() + "</Outputs>".len();
    format!("{}{}", &text[..start], &text[end..])
}

#[test]
fn lenient_accepts_a_description_that_breaks_a_rule_with_one_warning_per_rule() {
    let dir = tempfile::tempdir().unwrap();
    let broken = unpacked(&rogue(), dir.path(), without_outputs_structure);
    refused(
        &broken,
        &["--stop", "0.1"],
        &["missing from ModelStructure/Outputs", "--lenient"],
    );
    let (table, stderr) = ok(&broken, &["--stop", "0.1", "--lenient"]);
    let warnings: Vec<&str> = stderr.lines().collect();
    assert_eq!(warnings.len(), 1, "{stderr}");
    assert!(
        warnings[0].starts_with("warning: ")
            && warnings[0].contains("output \"y\" (index 1) is missing")
            && warnings[0].contains("(and 2 more like it)"),
        "{stderr}"
    );
    assert_eq!(table.names, ["y", "clock", "tolerance"]);
}

#[test]
fn lenient_runs_edalabs_uart() {
    let Some(uart) = corpus("cross-check/EDALab-HIFSuite-2017.05/uart.fmu") else {
        return;
    };
    refused(&uart, &["--stop", "1e-6", "--step", "1e-8"], &["--lenient"]);
    let (table, stderr) = ok(&uart, &["--stop", "1e-6", "--step", "1e-8", "--lenient"]);
    assert_eq!(stderr.lines().count(), 1, "one rule broken: {stderr}");
    assert!(stderr.starts_with("warning: "), "{stderr}");
    assert_eq!(table.rows.len(), 101);
    assert_eq!(table.names.len(), 10, "its ten outputs");
}

#[test]
fn without_outputs_the_states_are_recorded_else_the_locals() {
    let dir = tempfile::tempdir().unwrap();
    let as_locals = |text: String| {
        without_outputs_structure(text).replace("causality=\"output\"", "causality=\"local\"")
    };
    let locals = unpacked(&rogue(), &dir.path().join("a"), as_locals);
    let (table, _) = ok(&locals, &["--stop", "0.1"]);
    assert_eq!(table.names, ["y", "clock", "tolerance"], "its locals");
    // A derivative of y declared (index 7, a new local whose vr is never read): y is the
    // state, and only it is recorded.
    let with_state = |text: String| {
        let text = as_locals(text).replace(
            "</ModelVariables>",
            "<ScalarVariable name=\"der(y)\" valueReference=\"1\" causality=\"local\">\
             <Real derivative=\"1\"/></ScalarVariable></ModelVariables>",
        );
        text.replace(
            "<ModelStructure>",
            "<ModelStructure><Derivatives><Unknown index=\"7\"/></Derivatives>",
        )
    };
    let states = unpacked(&rogue(), &dir.path().join("b"), with_state);
    let (table, _) = ok(&states, &["--stop", "0.1"]);
    assert_eq!(table.names, ["y"], "its continuous state");
}

#[test]
fn an_ssp_takes_its_step_from_its_components_and_its_stop_from_the_ssd() {
    let ssp = built("ArmControl.ssp");
    let (table, _) = ok(&ssp, &["--variables", "plant.q1"]);
    let t = times(&table);
    assert_eq!(t.len(), 10_001, "10 s at the components' 1 ms");
    assert_eq!(t[1], 1e-3);
    assert_eq!(*t.last().unwrap(), 10.0);
}

#[test]
fn components_whose_default_steps_differ_need_a_step() {
    let dir = tempfile::tempdir().unwrap();
    let file = std::fs::File::open(built("ArmControl.ssp")).unwrap();
    let ssp = dir.path().join("ArmControl");
    zip::ZipArchive::new(file).unwrap().extract(&ssp).unwrap();
    // The controller's FMU with another stepSize, packed again in place of its archive.
    let archive = ssp.join("resources/BacksteppingSMC.fmu");
    let unpacked_fmu = unpacked(&archive, &dir.path().join("edit"), |t| {
        t.replace("stepSize=\"0.001\"", "stepSize=\"0.002\"")
    });
    pack(&unpacked_fmu, &archive);
    refused(
        &ssp,
        &["--stop", "0.01"],
        &["0.001 in `plant`", "0.002 in `controller`", "--step"],
    );
    let (table, _) = ok(
        &ssp,
        &[
            "--stop",
            "0.01",
            "--step",
            "0.005",
            "--variables",
            "plant.q1",
        ],
    );
    assert_eq!(table.rows.len(), 3);
}

#[test]
fn a_tolerance_must_be_positive() {
    refused(
        &rogue(),
        &["--tolerance", "0"],
        &["--tolerance 0", "positive"],
    );
    let (table, _) = ok(&rogue(), &["--tolerance", "1e-6", "--stop", "0.1"]);
    assert_eq!(table.rows.len(), 11);
}

#[test]
fn info_shows_every_variable_and_the_parameter_sets_values() {
    let (code, stdout, stderr) = cosim(&["info", &rogue().display().to_string()]);
    assert_eq!(code, 0, "{stderr}");
    let header = stdout
        .lines()
        .find(|l| l.trim_start().starts_with("name "))
        .unwrap();
    for column in [
        "causality",
        "variability",
        "type",
        "unit",
        "start",
        "description",
    ] {
        assert!(header.contains(column), "{header}");
    }
    let row = |name: &str| -> Vec<String> {
        let line = stdout
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{name} ")))
            .unwrap_or_else(|| panic!("no {name} in {stdout}"));
        line.split_whitespace().map(str::to_string).collect()
    };
    assert_eq!(
        row("fault_time")[..6],
        ["fault_time", "parameter", "fixed", "Real", "-", "0.5"]
    );
    assert_eq!(
        row("mode")[..6],
        ["mode", "parameter", "fixed", "Integer", "-", "0"]
    );
    assert_eq!(
        row("clock")[..5],
        ["clock", "output", "continuous", "Real", "-"]
    );
    assert!(row("clock").join(" ").ends_with("of the last step"));
    // Aligned: every row's causality starts in the header's column.
    let at = header.find("causality").unwrap();
    for name in ["y", "u", "fault_time", "mode", "clock"] {
        let line = stdout
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{name} ")))
            .unwrap();
        assert!(line[at..].starts_with(&row(name)[1]), "{line}");
    }

    let (code, stdout, stderr) = cosim(&["info", &built("ArmControl.ssp").display().to_string()]);
    assert_eq!(code, 0, "{stderr}");
    let sets = &stdout[stdout.find("parameter sets").unwrap()..];
    let fig4 = &sets[sets.find("fig4").unwrap()..sets.find("fig5").unwrap()];
    let lines: Vec<Vec<&str>> = fig4
        .lines()
        .skip(1)
        .map(|l| l.split_whitespace().collect())
        .collect();
    assert!(
        lines.contains(&vec!["controller.variant", "=", "1", "Integer"]),
        "{fig4}"
    );
    assert!(
        lines.contains(&vec!["controller.k2", "=", "5.0", "Real"]),
        "{fig4}"
    );
}

#[test]
fn the_default_tolerance_is_the_default_experiments() {
    use master::session::LoadedSystem;
    let loaded = LoadedSystem::open(&rogue(), None, &[]).unwrap();
    assert_eq!(loaded.tolerances(None), [None], "Rogue declares none");
    let dir = tempfile::tempdir().unwrap();
    let with = unpacked(&rogue(), dir.path(), |t| {
        t.replace(
            "<DefaultExperiment ",
            "<DefaultExperiment tolerance=\"1e-7\" ",
        )
    });
    let loaded = LoadedSystem::open(&with, None, &[]).unwrap();
    assert_eq!(loaded.tolerances(None), [Some(1e-7)]);
    assert_eq!(
        loaded.tolerances(Some(1e-3)),
        [Some(1e-3)],
        "--tolerance wins"
    );
}

/// The tolerance `fmi2SetupExperiment` got, as Rogue reports it, in each run of a sweep over
/// `fmu`: the sweep's table, whose `Rogue.tolerance.peak_abs` column is that tolerance.
fn swept_tolerance(fmu: &Path, extra: &[&str]) -> Vec<f64> {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep.csv");
    let done = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .arg("sweep")
        .arg(fmu)
        .args([
            "--stop",
            "0.2",
            "--step",
            "0.1",
            "--grid",
            "fault_time=0.5,0.6",
            "--torque",
            "tolerance",
            "--error",
            "y",
            "--threads",
            "1",
            "--quiet",
        ])
        .args(extra)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let at = header
        .iter()
        .position(|&h| h == "tolerance.peak_abs")
        .unwrap_or_else(|| panic!("no tolerance column in {header:?}"));
    lines
        .map(|line| line.split(',').nth(at).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn a_sweep_passes_the_fmus_tolerance_as_a_run_does() {
    let dir = tempfile::tempdir().unwrap();
    let with = unpacked(&rogue(), dir.path(), |t| {
        t.replace(
            "<DefaultExperiment ",
            "<DefaultExperiment tolerance=\"1e-7\" ",
        )
    });
    // Every run, the first and the reset ones after it, gets the DefaultExperiment's.
    assert_eq!(swept_tolerance(&with, &[]), [1e-7, 1e-7]);
    // --tolerance is the FMUs' tolerance, as for `cosim run`, and wins.
    assert_eq!(
        swept_tolerance(&with, &["--tolerance", "1e-4"]),
        [1e-4, 1e-4]
    );
    // Without either, none is defined (Rogue reports 0).
    assert_eq!(swept_tolerance(&rogue(), &[]), [0.0, 0.0]);
    // The run reports the same for the same FMU.
    let (table, _) = ok(&with, &["--stop", "0.2", "--variables", "tolerance"]);
    assert!(column(&table, "tolerance").iter().all(|&t| t == 1e-7));
}

/// A single FMU is named as FMPy names it: its columns are the bare variable names, its
/// instance the modelIdentifier; `--param` and `--variables` take the bare names, and the
/// `instance.variable` form written before bare names still means the same variable.
#[test]
fn a_single_fmus_names_are_bare_and_the_qualified_form_still_works() {
    let fmu = rogue();
    let bare = run(
        &fmu,
        &[
            "--param",
            "fault_time=0.3",
            "--variables",
            "clock,fault_time",
        ],
    );
    assert_eq!(bare.code, 0, "{}", bare.stderr);
    let table = bare.table.as_ref().unwrap();
    assert_eq!(table.names, ["clock", "fault_time"]);
    assert!(column(table, "fault_time").iter().all(|&v| v == 0.3));
    let qualified = run(
        &fmu,
        &[
            "--param",
            "Rogue.fault_time=0.3",
            "--variables",
            "Rogue.clock,Rogue.fault_time",
        ],
    );
    assert_eq!(qualified.code, 0, "{}", qualified.stderr);
    assert_eq!(qualified.table, bare.table);
    refused(
        &fmu,
        &["--param", "nothing=1"],
        &["parameter nothing:", "no such variable"],
    );
}

/// A run that dies in process (a segfault inside the FMU) cannot keep its own rows; the
/// next run that writes into the same directory keeps them for it as NAME.incomplete.csv,
/// with a note, and removes the temporary folder the dead run unpacked the FMU into.
#[test]
fn the_next_run_keeps_what_a_crashed_run_left() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.csv");
    let scratch = dir.path().join("tmp");
    std::fs::create_dir(&scratch).unwrap();
    let fmu = rogue();
    let crash = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .env("TMPDIR", &scratch)
        .arg("run")
        .arg(&fmu)
        .args([
            "--stop", "1", "--step", "0.1", "--param", "mode=5", "--param",
        ])
        .arg("fault_time=0.55")
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        crash.status.code().is_none(),
        "killed by its signal: {crash:?}"
    );
    let names = |d: &Path| -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    let left = names(dir.path());
    let partial = left
        .iter()
        .find(|n| n.starts_with(".cosim-r.csv.") && n.ends_with(".partial.csv"))
        .unwrap_or_else(|| panic!("the dead run's temporary file: {left:?}"));
    let partial = dir.path().join(partial);
    assert_eq!(names(&scratch).len(), 1, "its unpacked FMU");
    // A temporary file is taken for a dead run's only when it is a few seconds old.
    let past = std::time::SystemTime::now() - std::time::Duration::from_secs(60);
    std::fs::File::options()
        .write(true)
        .open(&partial)
        .unwrap()
        .set_modified(past)
        .unwrap();
    let rows = std::fs::read_to_string(&partial).unwrap();
    let next = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .env("TMPDIR", &scratch)
        .arg("run")
        .arg(&fmu)
        .args(["--stop", "1", "--step", "0.1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(next.status.success(), "{next:?}");
    assert_eq!(
        names(dir.path()),
        ["r.csv", "r.incomplete.csv", "r.incomplete.txt", "tmp"]
    );
    let kept = std::fs::read_to_string(dir.path().join("r.incomplete.csv")).unwrap();
    assert_eq!(kept, rows);
    let note = std::fs::read_to_string(dir.path().join("r.incomplete.txt")).unwrap();
    assert!(note.starts_with("incomplete run: "), "{note}");
    assert!(names(&scratch).is_empty(), "the dead run's folder is gone");
}
