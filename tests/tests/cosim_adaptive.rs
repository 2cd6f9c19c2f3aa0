//! `cosim run --adaptive` and `--stats` from the command line, on the packaged FMUs:
//!
//! - An adaptive run whose pairs of steps are all accepted is the fixed-step run over the
//!   same points, byte for byte: the double step each pair also takes, and undoes, leaves
//!   no trace. The grid is dyadic (h = 2^-10 s) so that the adaptive run's summed times
//!   and the fixed run's counted ones are the same doubles.
//! - `--stats` counts what the run did: steps, rejections, fmi2DoStep calls, step sizes.
//! - An FMU that cannot get and set its state is refused by name; the fixed step runs it.
//! - Bad flags are one line each, and a failed run leaves an earlier stats file as it was.

use std::path::{Path, PathBuf};

use fmu_tests::packaged;
use fmu_tests::systems::{cosim, entries, rewrite_zip, Edit};

const DYADIC_STEP: &str = "0.0009765625";
const DYADIC_INTERVAL: &str = "0.001953125";

fn run(args: &[&str]) -> fmu_tests::systems::Outcome {
    let mut all = vec!["run"];
    all.extend_from_slice(args);
    cosim(&all)
}

fn arm() -> String {
    packaged("ArmControl.ssp").display().to_string()
}

fn text(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The number after `"key": ` in the stats JSON.
fn field(json: &str, key: &str) -> f64 {
    let needle = format!("\"{key}\": ");
    let at = json
        .find(&needle)
        .unwrap_or_else(|| panic!("no {key} in {json}"))
        + needle.len();
    let rest = &json[at..];
    let end = rest.find([',', '}']).unwrap_or(rest.len());
    rest[..end]
        .trim()
        .parse()
        .unwrap_or_else(|e| panic!("{key} in {json}: {e}"))
}

#[test]
fn all_accepted_adaptive_is_the_fixed_step_run_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let (fixed, adaptive) = (
        dir.path().join("fixed.csv"),
        dir.path().join("adaptive.csv"),
    );
    let (fixed_stats, adaptive_stats) = (dir.path().join("f.json"), dir.path().join("a.json"));
    let arm = arm();
    let common = [
        arm.as_str(),
        "--parameter-set",
        "fig6",
        "--stop",
        "0.5",
        "--step",
        DYADIC_STEP,
        "--output-interval",
        DYADIC_INTERVAL,
        "--variables",
        "*",
    ];
    let mut args = common.to_vec();
    let (f, fs) = (
        fixed.display().to_string(),
        fixed_stats.display().to_string(),
    );
    args.extend(["--out", &f, "--stats", &fs]);
    let outcome = run(&args);
    assert_eq!(outcome.code, Some(0), "{outcome:?}");
    // A tolerance no pair misses, and steps that may not grow: every pair is accepted at h.
    let mut args = common.to_vec();
    let (a, st) = (
        adaptive.display().to_string(),
        adaptive_stats.display().to_string(),
    );
    args.extend([
        "--out",
        &a,
        "--stats",
        &st,
        "--adaptive",
        "1e6",
        "--max-step",
        DYADIC_STEP,
    ]);
    let outcome = run(&args);
    assert_eq!(outcome.code, Some(0), "{outcome:?}");
    assert!(
        text(&fixed) == text(&adaptive),
        "the adaptive run differs from the fixed-step one"
    );
    let (f, a) = (text(&fixed_stats), text(&adaptive_stats));
    // 0.5 s of 2^-10 s: 512 steps, by 2 FMUs; the adaptive run adds one double step per
    // pair of them.
    assert_eq!(field(&f, "steps"), 512.0, "{f}");
    assert_eq!(field(&f, "rejected"), 0.0, "{f}");
    assert_eq!(field(&f, "do_step_calls"), 1024.0, "{f}");
    assert_eq!(field(&f, "min_step"), 0.0009765625, "{f}");
    assert_eq!(field(&f, "max_step"), 0.0009765625, "{f}");
    assert_eq!(field(&a, "steps"), 512.0, "{a}");
    assert_eq!(field(&a, "rejected"), 0.0, "{a}");
    assert_eq!(field(&a, "do_step_calls"), 1536.0, "{a}");
    assert_eq!(field(&a, "min_step"), 0.0009765625, "{a}");
    assert_eq!(field(&a, "max_step"), 0.0009765625, "{a}");
    assert!(field(&a, "wall_s") > 0.0, "{a}");
}

#[test]
fn a_tight_tolerance_rejects_and_shrinks_and_still_lands_on_every_row() {
    let dir = tempfile::tempdir().unwrap();
    let (out, stats) = (dir.path().join("r.csv"), dir.path().join("s.json"));
    let (o, s) = (out.display().to_string(), stats.display().to_string());
    let arm = arm();
    let outcome = run(&[
        &arm,
        "--parameter-set",
        "fig6",
        "--stop",
        "1",
        "--step",
        "1e-2",
        "--output-interval",
        "0.1",
        "--adaptive",
        "1e-7",
        "--out",
        &o,
        "--stats",
        &s,
    ]);
    assert_eq!(outcome.code, Some(0), "{outcome:?}");
    let json = text(&stats);
    assert!(
        field(&json, "rejected") >= 1.0,
        "a first step of 10 ms is too long: {json}"
    );
    assert!(field(&json, "min_step") < 1e-4, "{json}");
    assert!(
        field(&json, "max_step") > field(&json, "min_step") * 10.0,
        "{json}"
    );
    // One fmi2DoStep per FMU for each step kept, and 3 for each pair tried (kept or not).
    let (steps, rejected) = (field(&json, "steps"), field(&json, "rejected"));
    assert_eq!(
        field(&json, "do_step_calls"),
        2.0 * (1.5 * steps + 3.0 * rejected),
        "{json}"
    );
    let times: Vec<String> = text(&out)
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap_or_default().to_string())
        .collect();
    // DT is 10 steps: the rows are at t0 + k h for every tenth k, as a fixed-step run's.
    let expected: Vec<String> = (0..=10)
        .map(|j| format!("{:?}", f64::from(10 * j) * 1e-2))
        .collect();
    assert_eq!(times, expected, "a row at t0 + 10 j h exactly");
}

/// A copy of the packaged Dahlquist FMU that says it cannot get and set its state.
fn stateless_dahlquist(dir: &Path) -> PathBuf {
    let to = dir.join("Dahlquist.fmu");
    rewrite_zip(&packaged("test/Dahlquist.fmu"), &to, |name, contents| {
        if name == "modelDescription.xml" {
            let text = String::from_utf8_lossy(contents).replace(
                "canGetAndSetFMUstate=\"true\"",
                "canGetAndSetFMUstate=\"false\"",
            );
            Edit::Replace(text.into_bytes())
        } else {
            Edit::Keep
        }
    });
    to
}

#[test]
fn an_fmu_that_cannot_save_its_state_is_refused_by_name_and_runs_at_a_fixed_step() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = stateless_dahlquist(dir.path());
    let out_dir = dir.path().join("out");
    std::fs::create_dir(&out_dir).unwrap();
    let out = out_dir.join("r.csv");
    let (f, o) = (fmu.display().to_string(), out.display().to_string());
    let outcome = run(&[
        &f,
        "--stop",
        "1",
        "--step",
        "0.1",
        "--adaptive",
        "1e-6",
        "--out",
        &o,
    ]);
    assert_eq!(outcome.code, Some(1), "{outcome:?}");
    let lines = outcome.stderr_lines();
    assert_eq!(lines.len(), 1, "{lines:?}");
    assert!(lines[0].starts_with("error: "), "{}", lines[0]);
    assert!(
        lines[0].contains("Dahlquist"),
        "the FMU is named: {}",
        lines[0]
    );
    assert!(lines[0].contains("canGetAndSetFMUstate"), "{}", lines[0]);
    assert!(
        entries(&out_dir).is_empty(),
        "no output: {:?}",
        entries(&out_dir)
    );
    let outcome = run(&[&f, "--stop", "1", "--step", "0.1", "--out", &o]);
    assert_eq!(outcome.code, Some(0), "{outcome:?}");
    assert!(out.is_file());
}

#[test]
fn bad_adaptive_flags_are_one_line_each() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.csv");
    let o = out.display().to_string();
    let arm = arm();
    let cases: [(&[&str], &str); 7] = [
        (&["--adaptive", "0"], "--adaptive 0"),
        (&["--adaptive", "-1e-6"], "--adaptive -0.000001"),
        (&["--adaptive", "nan"], "--adaptive NaN"),
        (&["--adaptive", "1e-6", "--atol", "0"], "--atol 0"),
        (&["--atol", "1e-6"], "--adaptive"),
        (&["--adaptive", "1e-6", "--compat", "fmpy"], "--compat"),
        (
            &[
                "--adaptive",
                "1e-6",
                "--min-step",
                "1e-3",
                "--max-step",
                "1e-4",
            ],
            "--max-step",
        ),
    ];
    for (flags, needle) in cases {
        let mut args = vec![arm.as_str(), "--stop", "1", "--step", "1e-3", "--out", &o];
        args.extend_from_slice(flags);
        let outcome = run(&args);
        assert_ne!(outcome.code, Some(0), "{flags:?}: {outcome:?}");
        let errors = outcome.error_lines();
        assert_eq!(errors.len(), 1, "{flags:?}: {}", outcome.stderr);
        assert!(
            errors[0].contains(needle),
            "{flags:?}: `{needle}` not in {}",
            errors[0]
        );
        assert!(!out.exists(), "{flags:?} left a result");
    }
}

#[test]
fn a_failed_run_leaves_an_earlier_stats_file_as_it_was() {
    let dir = tempfile::tempdir().unwrap();
    let stats = dir.path().join("s.json");
    std::fs::write(&stats, "earlier").unwrap();
    let (out, s) = (
        dir.path().join("r.csv").display().to_string(),
        stats.display().to_string(),
    );
    let arm = arm();
    let outcome = run(&[
        &arm,
        "--stop",
        "1",
        "--step",
        "1e-3",
        "--param",
        "nobody.m1=2",
        "--out",
        &out,
        "--stats",
        &s,
    ]);
    assert_eq!(outcome.code, Some(1), "{outcome:?}");
    assert_eq!(text(&stats), "earlier");
    assert_eq!(entries(dir.path()), ["s.json"], "no temporary file is left");
}

#[test]
fn the_fmi3_system_takes_the_same_adaptive_steps_as_the_fmi2_one() {
    let dir = tempfile::tempdir().unwrap();
    let mut texts = Vec::new();
    for (ssp, name) in [("ArmControl.ssp", "2"), ("fmi3/ArmControl.ssp", "3")] {
        let (out, stats) = (
            dir.path().join(format!("{name}.csv")),
            dir.path().join(format!("{name}.json")),
        );
        let (o, s) = (out.display().to_string(), stats.display().to_string());
        let system = packaged(ssp).display().to_string();
        let outcome = run(&[
            &system,
            "--parameter-set",
            "fig5",
            "--stop",
            "0.5",
            "--step",
            "1e-2",
            "--output-interval",
            "0.01",
            "--adaptive",
            "1e-7",
            "--out",
            &o,
            "--stats",
            &s,
        ]);
        assert_eq!(outcome.code, Some(0), "{ssp}: {outcome:?}");
        let json = text(&stats);
        assert!(field(&json, "rejected") >= 1.0, "{ssp}: {json}");
        let without_wall = json[..json.find("\"wall_s\"").unwrap()].to_string();
        texts.push((text(&out), without_wall));
    }
    assert!(
        texts[0].0 == texts[1].0,
        "the FMI 3.0 rows differ from the FMI 2.0 ones"
    );
    assert_eq!(texts[0].1, texts[1].1);
}

#[test]
fn isolated_adaptive_and_extrapolated_runs_are_the_in_process_ones_byte_for_byte() {
    // The child processes carry the input derivatives and the saving and restoring of the
    // state: the same steps are taken, rejected and kept.
    let dir = tempfile::tempdir().unwrap();
    let arm = arm();
    let base = [
        arm.as_str(),
        "--parameter-set",
        "fig6",
        "--stop",
        "0.3",
        "--output-interval",
        "0.01",
        "--extrapolation",
        "1",
    ];
    for (name, extra) in [
        ("adaptive", &["--step", "1e-2", "--adaptive", "1e-7"][..]),
        ("fixed", &["--step", "1e-3"][..]),
    ] {
        let mut texts = Vec::new();
        for isolate in [false, true] {
            let tag = format!("{name}-{isolate}");
            let (out, stats) = (
                dir.path().join(format!("{tag}.csv")),
                dir.path().join(format!("{tag}.json")),
            );
            let (o, s) = (out.display().to_string(), stats.display().to_string());
            let mut args = base.to_vec();
            args.extend_from_slice(extra);
            args.extend(["--out", &o, "--stats", &s]);
            if isolate {
                args.push("--isolate");
            }
            let outcome = run(&args);
            assert_eq!(outcome.code, Some(0), "{tag}: {outcome:?}");
            let json = text(&stats);
            let counts = json[..json.find("\"wall_s\"").unwrap()].to_string();
            texts.push((text(&out), counts));
        }
        assert!(texts[0].0 == texts[1].0, "{name}: the isolated rows differ");
        assert_eq!(texts[0].1, texts[1].1, "{name}");
        if name == "adaptive" {
            assert!(
                field(
                    &texts[1].1.replace(", ", "}").replace("}}", "}"),
                    "rejected"
                ) >= 0.0
            );
        }
    }
}

/// The arm's fig6, adaptive at a tolerance that rejects pairs, with nothing else: in a child
/// process the saves and restores go out with the steps, and the rows and counts are still
/// the in-process run's byte for byte.
#[test]
fn isolated_adaptive_fig6_with_rejections_is_the_in_process_run_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let arm = arm();
    let mut texts = Vec::new();
    for isolate in [false, true] {
        let (out, stats) = (
            dir.path().join(format!("{isolate}.csv")),
            dir.path().join(format!("{isolate}.json")),
        );
        let (o, s) = (out.display().to_string(), stats.display().to_string());
        let mut args = vec![
            arm.as_str(),
            "--parameter-set",
            "fig6",
            "--stop",
            "0.2",
            "--step",
            "1e-3",
            "--adaptive",
            "1e-7",
            "--out",
            &o,
            "--stats",
            &s,
        ];
        if isolate {
            args.push("--isolate");
        }
        let outcome = run(&args);
        assert_eq!(outcome.code, Some(0), "isolate {isolate}: {outcome:?}");
        let json = text(&stats);
        let counts = json[..json.find("\"wall_s\"").unwrap()].to_string();
        texts.push((text(&out), counts));
    }
    assert!(texts[0].0 == texts[1].0, "the isolated rows differ");
    assert_eq!(texts[0].1, texts[1].1);
    // Rejected pairs: the restores that follow a rejection were carried too.
    assert!(field(&texts[1].1, "rejected") >= 1.0, "{}", texts[1].1);
}

/// A row on the output grid is at the same time whatever chooses the steps: t0 + k h for
/// every m-th k, where the output interval is m steps. With h = 1 ms and DT = 70 ms the
/// fourth row is at 210 * 0.001 = 0.21, not at 3 * 0.07 = 0.21000000000000002.
#[test]
fn adaptive_rows_on_an_output_grid_are_at_the_fixed_step_runs_times() {
    let dir = tempfile::tempdir().unwrap();
    let arm = arm();
    let times = |extra: &[&str], name: &str| -> Vec<f64> {
        let out = dir.path().join(name).display().to_string();
        let mut args = vec![
            arm.as_str(),
            "--parameter-set",
            "fig6",
            "--stop",
            "0.49",
            "--step",
            "0.001",
            "--output-interval",
            "0.07",
            "--variables",
            "plant.q1",
            "--out",
            &out,
        ];
        args.extend_from_slice(extra);
        let outcome = run(&args);
        assert_eq!(outcome.code, Some(0), "{outcome:?}");
        text(Path::new(&out))
            .lines()
            .skip(1)
            .map(|line| line.split(',').next().unwrap().parse().unwrap())
            .collect()
    };
    let expected: Vec<f64> = (0..=7u32).map(|j| f64::from(70 * j) * 0.001).collect();
    assert_eq!(expected[3], 0.21);
    assert_ne!(expected[3], 3.0 * 0.07);
    assert_eq!(times(&[], "fixed.csv"), expected);
    assert_eq!(times(&["--adaptive", "1e-3"], "adaptive.csv"), expected);
}
