//! Algebraic loops (docs/semantics.md, "Algebraic loops") on real FMUs through the `cosim`
//! binary: two Feedthrough FMUs, `a.y = k1 a.u + o1` and `b.y = k2 b.u + o2`, wired
//! `a.y -> b.u` and `b.y -> a.u`, whose solution is known by hand:
//! `a.y = (k1 o2 + o1) / (1 - k1 k2)`, `b.y = k2 a.y + o2`.

use std::path::{Path, PathBuf};

use fmu_tests::systems::{column, cosim, entries, results, Outcome, SspBuilder};

/// The loop, with `a.y` and `b.y` recorded (the inputs are the same values, read from the
/// outputs that drive them).
fn pair(dir: &Path) -> PathBuf {
    SspBuilder::new()
        .component("a", "test/Feedthrough.fmu")
        .component("b", "test/Feedthrough.fmu")
        .connect("a.y", "b.u")
        .connect("b.y", "a.u")
        .write(&dir.join("ssp"))
}

fn run(dir: &Path, gains: (f64, f64, f64, f64), extra: &[&str]) -> (Outcome, PathBuf) {
    let system = pair(dir);
    let outputs = dir.join("out");
    std::fs::create_dir_all(&outputs).unwrap();
    let out = outputs.join("r.csv");
    let (k1, o1, k2, o2) = gains;
    let mut args: Vec<String> = [
        "run",
        &system.display().to_string(),
        "--stop",
        "1",
        "--step",
        "0.25",
        "--out",
        &out.display().to_string(),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for p in [
        format!("a.k={k1}"),
        format!("a.offset={o1}"),
        format!("b.k={k2}"),
        format!("b.offset={o2}"),
    ] {
        args.push("--param".into());
        args.push(p);
    }
    args.extend(extra.iter().map(|s| s.to_string()));
    (cosim(&args), out)
}

fn solution((k1, o1, k2, o2): (f64, f64, f64, f64)) -> (f64, f64) {
    let a = (k1 * o2 + o1) / (1.0 - k1 * k2);
    (a, k2 * a + o2)
}

/// The default tolerance bounds the scaled residual by 1e-10; for a contraction of gain
/// |k1 k2| <= 1/4 the error in the unknown is at most 4/3 of that, times max(1, |x|) < 2:
/// 1e-9 holds with room. Newton on a linear loop lands on the solution up to rounding.
const CLOSE: f64 = 1e-9;

fn assert_solved(out: &Path, expected: (f64, f64)) {
    let table = results(out);
    assert_eq!(table.rows.len(), 5, "t = 0, 0.25, ..., 1");
    for (name, value) in [("a.y", expected.0), ("b.y", expected.1)] {
        for (k, got) in column(&table, name).into_iter().enumerate() {
            assert!(
                (got - value).abs() <= CLOSE,
                "{name} at row {k}: {got}, expected {value}"
            );
        }
    }
}

/// |k1 k2| = 1/4: fixed point converges, and so does Newton.
const CONTRACTING: (f64, f64, f64, f64) = (0.5, 1.0, -0.5, 2.0);
/// k1 k2 = 4: fixed point multiplies the error by 4 each pass; Newton solves it in one.
const EXPANDING: (f64, f64, f64, f64) = (2.0, 1.0, 2.0, 1.0);

#[test]
fn a_contracting_loop_is_solved_by_both_solvers_from_the_first_row_on() {
    let expected = solution(CONTRACTING);
    assert_eq!(expected, (1.6, 1.2), "by hand: a = (0.5*2 + 1) / 1.25");
    for solver in ["fixed-point", "newton"] {
        let dir = tempfile::tempdir().unwrap();
        let (outcome, out) = run(dir.path(), CONTRACTING, &["--loop-solver", solver]);
        assert_eq!(outcome.code, Some(0), "{solver}: {}", outcome.stderr);
        assert_solved(&out, expected);
    }
}

#[test]
fn a_loop_fixed_point_cannot_solve_is_solved_by_newton_the_default() {
    let expected = solution(EXPANDING);
    assert_eq!(expected, (-1.0, -1.0), "by hand: a = (2*1 + 1) / (1 - 4)");
    let dir = tempfile::tempdir().unwrap();
    let (outcome, out) = run(dir.path(), EXPANDING, &[]);
    assert_eq!(outcome.code, Some(0), "{}", outcome.stderr);
    assert_solved(&out, expected);
    // Each FMU in a process of its own, its sets held back between calls: the same passes.
    let in_process = std::fs::read(&out).unwrap();
    let (outcome, out) = run(dir.path(), EXPANDING, &["--isolate"]);
    assert_eq!(outcome.code, Some(0), "{}", outcome.stderr);
    assert_eq!(std::fs::read(&out).unwrap(), in_process);
}

#[test]
fn a_loop_that_does_not_converge_stops_the_run_naming_it_and_its_residual() {
    let dir = tempfile::tempdir().unwrap();
    let (outcome, _) = run(
        dir.path(),
        EXPANDING,
        &[
            "--loop-solver",
            "fixed-point",
            "--max-loop-iterations",
            "20",
        ],
    );
    assert_ne!(outcome.code, Some(0));
    assert!(outcome.code.is_some(), "killed: {}", outcome.stderr);
    let lines = outcome.error_lines();
    assert_eq!(lines.len(), 1, "{lines:?}");
    let line = lines[0];
    assert!(
        line.starts_with("error: at t = 0: algebraic loop "),
        "{line}"
    );
    for word in [
        "a.y",
        "b.u",
        "b.y",
        "a.u",
        "residual",
        "--max-loop-iterations 20",
    ] {
        assert!(line.contains(word), "{word} not in {line}");
    }
    // Initialization failed: no row was recorded, so no result file is left behind.
    assert!(
        entries(&dir.path().join("out")).is_empty(),
        "{:?}",
        entries(&dir.path().join("out"))
    );
}

#[test]
fn bad_loop_settings_are_refused_naming_the_value() {
    let dir = tempfile::tempdir().unwrap();
    for (flag, value, word) in [
        ("--loop-tolerance", "0", "--loop-tolerance 0"),
        ("--loop-tolerance", "-1", "--loop-tolerance -1"),
        ("--max-loop-iterations", "0", "--max-loop-iterations 0"),
        ("--loop-relaxation", "0", "--loop-relaxation 0"),
        ("--loop-solver", "kinsol", "kinsol"),
    ] {
        let (outcome, _) = run(dir.path(), CONTRACTING, &[flag, value]);
        // 2 where the command line's parser refuses, 1 where the run's checks do.
        assert!(
            matches!(outcome.code, Some(1 | 2)),
            "{flag} {value}: {outcome:?}"
        );
        assert!(outcome.stderr.contains(word), "{word}: {}", outcome.stderr);
        assert!(entries(&dir.path().join("out")).is_empty());
    }
}

#[test]
fn a_system_without_loops_gives_the_same_bytes_whatever_the_loop_settings() {
    let dir = tempfile::tempdir().unwrap();
    let system = SspBuilder::new()
        .component("f1", "test/Feedthrough.fmu")
        .component("f2", "test/Feedthrough.fmu")
        .connect("f1.y", "f2.u")
        .write(&dir.path().join("ssp"));
    let mut runs = Vec::new();
    for extra in [
        &[][..],
        &[
            "--loop-solver",
            "fixed-point",
            "--loop-tolerance",
            "0.5",
            "--max-loop-iterations",
            "1",
        ][..],
    ] {
        let out = dir.path().join(format!("r{}.csv", runs.len()));
        let mut args: Vec<String> = ["run", &system.display().to_string(), "--stop", "1"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        args.extend(
            [
                "--step",
                "0.125",
                "--param",
                "f1.offset=0.3",
                "--param",
                "f2.k=-3",
                "--out",
            ]
            .map(String::from),
        );
        args.push(out.display().to_string());
        args.extend(extra.iter().map(|s| s.to_string()));
        let outcome = cosim(&args);
        assert_eq!(outcome.code, Some(0), "{}", outcome.stderr);
        assert!(!outcome.stderr.contains("loop"), "{}", outcome.stderr);
        runs.push(std::fs::read(&out).unwrap());
    }
    assert_eq!(runs[0], runs[1]);
    // f2.y = -3 f1.y with f1.y = 0.3 (f1.u keeps its start 0): nothing iterated it there.
    let table = results(&dir.path().join("r0.csv"));
    assert!(column(&table, "f2.y").iter().all(|&y| y == -3.0 * 0.3));
}

#[test]
fn info_lists_the_loops_it_finds_and_only_then() {
    let dir = tempfile::tempdir().unwrap();
    let outcome = cosim(&["info".to_string(), pair(dir.path()).display().to_string()]);
    assert_eq!(outcome.code, Some(0), "{}", outcome.stderr);
    let lines: Vec<&str> = outcome.stdout.lines().collect();
    let at = lines
        .iter()
        .position(|l| l.starts_with("algebraic loops"))
        .unwrap_or_else(|| panic!("no loops section: {}", outcome.stdout));
    let listed = lines[at + 1].trim();
    assert_eq!(
        listed, "b.u -> b.y -> a.u -> a.y -> b.u",
        "{}",
        outcome.stdout
    );
    assert!(lines[at + 2].starts_with("parameter bindings"));

    let chain = SspBuilder::new()
        .component("f1", "test/Feedthrough.fmu")
        .component("f2", "test/Feedthrough.fmu")
        .connect("f1.y", "f2.u")
        .write(&dir.path().join("chain"));
    let outcome = cosim(&["info".to_string(), chain.display().to_string()]);
    assert_eq!(outcome.code, Some(0), "{}", outcome.stderr);
    assert!(!outcome.stdout.contains("loop"), "{}", outcome.stdout);
}

#[test]
fn relaxation_by_one_over_one_minus_the_loop_gain_solves_a_linear_loop_in_one_iteration() {
    // x <- x + w (g(x) - x) with g of slope k1 k2 = -1/4: w = 1 / (1 + 1/4) lands on the
    // solution in one update, which w = 1 (leaving a quarter of the error) does not.
    let expected = solution(CONTRACTING);
    let one = ["--loop-solver", "fixed-point", "--max-loop-iterations", "1"];
    let dir = tempfile::tempdir().unwrap();
    let (outcome, out) = run(
        dir.path(),
        CONTRACTING,
        &[&one[..], &["--loop-relaxation", "0.8"]].concat(),
    );
    assert_eq!(outcome.code, Some(0), "{}", outcome.stderr);
    assert_solved(&out, expected);
    let dir = tempfile::tempdir().unwrap();
    let (outcome, _) = run(dir.path(), CONTRACTING, &one);
    assert_eq!(outcome.code, Some(1), "{}", outcome.stderr);
    assert!(
        outcome.stderr.contains("after 1 iterations"),
        "{}",
        outcome.stderr
    );
}

/// Several rates and a loop do not go together: refused before anything is written,
/// naming the loop.
#[test]
fn several_rates_in_a_system_with_a_loop_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (outcome, out) = run(dir.path(), (0.5, 1.0, -0.5, 2.0), &["--step-of", "a=0.5"]);
    assert_eq!(outcome.code, Some(1), "{outcome:?}");
    let line = outcome.stderr.trim();
    assert!(
        line.starts_with("error: ")
            && line.contains("algebraic loop")
            && line.contains("several rates"),
        "{line}"
    );
    assert!(!out.exists());
}

// A nonlinear loop: `a` a Cubic FMU, `a.y = ka a.u^3 + a.w + oa`, and `b` a Feedthrough,
// `b.y = kb b.u + ob`, wired `a.y -> b.u` and `b.y -> a.u`; a Dahlquist FMU `d`
// (`d.x = 2 e^-t`) drives `a.w`, so that every communication point has a loop of its own to
// solve, from the solution of the point before.
//
// With ka = 1/2, oa = -1, kb = -1, ob = 5 the unknown z = a.u solves
// z = 5 - (z^3 / 2 + w - 1), that is z^3 + 2 z + (2 w - 12) = 0: p = 2 > 0, so exactly one real
// root, given by Cardano's formula. Over the run w = 2 e^-t lies in [0.73, 2], so z lies in
// [1.67, 1.88], and the loop map's derivative at the solution, the product of the two gains
// around the loop, is -3 ka z^2 = -1.5 z^2, in [-5.3, -4.1]: |g'| > 4 there, so the
// fixed-point iteration multiplies the error by more than 4 each pass and diverges (from
// a.y's first guess it overflows within six passes), while Newton, on a function whose
// derivative g' - 1 < -1 never vanishes, converges in a few.
const CUBIC: [&str; 6] = [
    "a.k=0.5",
    "a.offset=-1",
    "b.k=-1",
    "b.offset=5",
    "d.lambda=-1",
    "d.x0=2",
];

fn cubic_loop(dir: &Path) -> PathBuf {
    SspBuilder::new()
        .component("a", "test/Cubic.fmu")
        .component("b", "test/Feedthrough.fmu")
        .component("d", "test/Dahlquist.fmu")
        .connect("a.y", "b.u")
        .connect("b.y", "a.u")
        .connect("d.x", "a.w")
        .write(&dir.join("ssp"))
}

fn run_cubic(dir: &Path, out: &Path, extra: &[&str]) -> Outcome {
    let system = cubic_loop(dir);
    let mut args: Vec<String> = [
        "run",
        &system.display().to_string(),
        "--stop",
        "1",
        "--step",
        "0.125",
        "--out",
        &out.display().to_string(),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for p in CUBIC {
        args.push("--param".into());
        args.push(p.into());
    }
    args.extend(extra.iter().map(|s| s.to_string()));
    cosim(&args)
}

/// The real root of z^3 + p z + q = 0 for p > 0 by Cardano, `s - p / (3 s)` with
/// `s = cbrt(-q/2 + sqrt(q^2/4 + p^3/27))`: the second cube root written through the first
/// (their product is -p/3), which avoids the cancellation of the textbook form.
fn cardano(p: f64, q: f64) -> f64 {
    let s = (-q / 2.0 + (q * q / 4.0 + p * p * p / 27.0).sqrt()).cbrt();
    s - p / (3.0 * s)
}

/// The default tolerance bounds the scaled residual |g(x) - x| / max(1, |x|) by 1e-10 at the
/// torn input x (b.u or a.u, |x| < 3.4). g(x) - x has slope g' - 1 <= -5.1, so x is within
/// 1e-10 * 3.4 / 5.1 of the solution, and each recorded value, g(x) or a function of it of
/// slope at most 1, within |g'| = 5.3 times that: 3.6e-10. 1e-9 holds with room; the
/// closed form itself is good to rounding (checked below to 1e-12).
const CUBIC_CLOSE: f64 = 1e-9;

#[test]
fn a_nonlinear_loop_on_real_fmus_is_solved_by_newton_at_every_row() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.csv");
    // The inputs too: each shows the value of the output that drives it.
    let outcome = run_cubic(dir.path(), &out, &["--variables", "a.*,b.*,d.x"]);
    assert_eq!(outcome.code, Some(0), "{}", outcome.stderr);
    let table = results(&out);
    assert_eq!(table.rows.len(), 9, "t = 0, 0.125, ..., 1");
    let time = column(&table, "time");
    let w = column(&table, "d.x");
    let mut roots = Vec::new();
    for (k, (&t, &w)) in time.iter().zip(&w).enumerate() {
        // d.x is the Dahlquist FMU's exact solution, up to the rounding of its steps.
        assert!((w - 2.0 * (-t).exp()).abs() <= 1e-12, "d.x at row {k}: {w}");
        let q = 2.0 * w - 12.0;
        let z = cardano(2.0, q);
        assert!(
            (z * z * z + 2.0 * z + q).abs() <= 1e-12,
            "root at row {k}: {z}"
        );
        // The loop map's slope there, ka * 3 z^2 * kb (ka = 1/2, kb = -1): fixed point
        // cannot converge.
        let (ka, kb) = (0.5, -1.0);
        let slope = ka * 3.0 * z * z * kb;
        assert!(slope < -4.0, "row {k}: slope {slope}");
        roots.push(z);
    }
    // Every row is a loop of its own: the solution moves with w.
    assert!(roots.windows(2).all(|r| r[1] > r[0] + 1e-3), "{roots:?}");
    for (name, expected) in [
        ("a.u", roots.clone()),
        ("b.y", roots.clone()),
        (
            "a.y",
            roots
                .iter()
                .zip(&w)
                .map(|(z, w)| 0.5 * z * z * z + w - 1.0)
                .collect(),
        ),
        (
            "b.u",
            roots
                .iter()
                .zip(&w)
                .map(|(z, w)| 0.5 * z * z * z + w - 1.0)
                .collect(),
        ),
        ("a.w", w.clone()),
    ] {
        for (k, (got, want)) in column(&table, name).iter().zip(&expected).enumerate() {
            assert!(
                (got - want).abs() <= CUBIC_CLOSE,
                "{name} at row {k} (t = {}): {got}, expected {want}",
                time[k]
            );
        }
    }
}

#[test]
fn a_nonlinear_loop_fixed_point_diverges_on_stops_in_one_line_and_keeps_the_old_result() {
    let dir = tempfile::tempdir().unwrap();
    let outputs = dir.path().join("out");
    std::fs::create_dir_all(&outputs).unwrap();
    let out = outputs.join("r.csv");
    // A result from before: a failed run must neither replace nor truncate it.
    std::fs::write(&out, "time,kept\n0,1\n").unwrap();
    let outcome = run_cubic(dir.path(), &out, &["--loop-solver", "fixed-point"]);
    assert_eq!(outcome.code, Some(1), "{outcome:?}");
    let lines = outcome.stderr_lines();
    assert_eq!(lines.len(), 1, "{lines:?}");
    let line = lines[0];
    assert!(
        line.starts_with("error: at t = 0: algebraic loop "),
        "{line}"
    );
    for word in [
        "a.y",
        "b.u",
        "b.y",
        "a.u",
        "the fixed-point iteration",
        "residual ",
        // The iterates overflow before the iterations allowed are spent.
        "and the next pass failed: a: fmi2GetReal returned an infinite output",
    ] {
        assert!(line.contains(word), "{word} not in {line}");
    }
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "time,kept\n0,1\n");
    assert_eq!(entries(&outputs), ["r.csv"]);
}
