//! `--real-time [FACTOR]` (docs/semantics.md, "Real time") through the `cosim` binary, on
//! the Dahlquist test FMU run alone: a paced run takes the wall time its factor says, a run
//! without the flag does not wait, and sweeps refuse the flag.
//!
//! These are the only tests that measure time, because pacing is what they check. Their
//! bounds are one-sided where the machine's load can only make a run slower: a paced run
//! cannot be early (rows wait for their time), so its lower bound is tight (5% below, for
//! the rounding of the sleeps and the clock); its upper bound allows 3 s of a loaded 2-core
//! machine's scheduling on top of the run's few milliseconds of work.

use std::path::Path;

use fmu_tests::fmu_path;
use fmu_tests::systems::{cosim, entries, Outcome};

/// The unpaced run of 100 Dahlquist steps takes milliseconds; 3 s is far beyond any stall
/// of a loaded machine and far below what a run paced ten times slower would take.
const SLACK: f64 = 3.0;

fn run(dir: &Path, stop: &str, step: &str, extra: &[&str]) -> (Outcome, String) {
    let stats = dir.join("s.json");
    let mut args: Vec<String> = vec![
        "run".into(),
        fmu_path("test/Dahlquist.fmu").display().to_string(),
        "--stop".into(),
        stop.into(),
        "--step".into(),
        step.into(),
        "--out".into(),
        dir.join("r.csv").display().to_string(),
        "--stats".into(),
        stats.display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let outcome = cosim(&args);
    let text = std::fs::read_to_string(&stats).unwrap_or_default();
    (outcome, text)
}

/// The number after `"key": ` in the stats file, `None` when the key is absent.
fn field(stats: &str, key: &str) -> Option<f64> {
    let at = stats.find(&format!("\"{key}\": "))? + key.len() + 4;
    let end = stats[at..].find([',', '}'])? + at;
    Some(stats[at..end].trim().parse().unwrap())
}

#[test]
fn a_paced_run_takes_its_simulated_time_over_the_factor() {
    for (flag, factor) in [
        (&["--real-time"][..], 1.0),
        (&["--real-time", "4"][..], 4.0),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let (outcome, stats) = run(dir.path(), "1", "0.01", flag);
        assert_eq!(outcome.code, Some(0), "{flag:?}: {}", outcome.stderr);
        let wall = field(&stats, "wall_s").unwrap();
        let expected = 1.0 / factor;
        assert!(
            wall >= 0.95 * expected && wall <= expected + SLACK,
            "{flag:?}: {wall} s for {expected} s: {stats}"
        );
        // Measured from the first row to the last: never faster than asked.
        let achieved = field(&stats, "real_time_factor").unwrap();
        assert!(
            achieved <= factor * 1.0001 && achieved >= 1.0 / (expected + SLACK),
            "{flag:?}: {achieved}: {stats}"
        );
    }
}

#[test]
fn without_the_flag_nothing_waits_and_the_stats_keep_their_fields() {
    let dir = tempfile::tempdir().unwrap();
    // 1000 s simulated in 1000 steps: milliseconds of work, 1000 s at factor 1, and 10 s
    // even at a factor of 100.
    let (outcome, stats) = run(dir.path(), "1000", "1", &[]);
    assert_eq!(outcome.code, Some(0), "{}", outcome.stderr);
    let wall = field(&stats, "wall_s").unwrap();
    assert!(wall < 10.0, "{wall} s: {stats}");
    assert!(field(&stats, "real_time_factor").is_none(), "{stats}");
    assert!(!outcome.stderr.contains("real time"), "{}", outcome.stderr);
}

#[test]
fn a_bad_factor_and_a_paced_sweep_are_refused_naming_the_value() {
    for value in ["0", "nan", "inf"] {
        let dir = tempfile::tempdir().unwrap();
        let (outcome, stats) = run(dir.path(), "1", "0.01", &["--real-time", value]);
        assert_eq!(outcome.code, Some(1), "{value}: {}", outcome.stderr);
        let lines = outcome.stderr_lines();
        assert_eq!(lines.len(), 1, "{lines:?}");
        assert!(lines[0].contains("--real-time"), "{}", lines[0]);
        assert!(stats.is_empty());
        assert!(entries(dir.path()).is_empty(), "{:?}", entries(dir.path()));
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s.csv");
    let outcome = cosim(&[
        "sweep".to_string(),
        fmu_path("test/Dahlquist.fmu").display().to_string(),
        "--stop".into(),
        "1".into(),
        "--grid".into(),
        "lambda=-1,-2".into(),
        "--torque".into(),
        "x".into(),
        "--error".into(),
        "x".into(),
        "--real-time".into(),
        "2".into(),
        "--out".into(),
        out.display().to_string(),
    ]);
    assert_eq!(outcome.code, Some(1), "{}", outcome.stderr);
    let lines = outcome.stderr_lines();
    assert_eq!(lines.len(), 1, "{lines:?}");
    assert!(
        lines[0].contains("--real-time 2") && lines[0].contains("sweep"),
        "{}",
        lines[0]
    );
    assert!(entries(dir.path()).is_empty(), "{:?}", entries(dir.path()));
}
