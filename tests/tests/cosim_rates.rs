//! Several rates (`--step-of`, the SSD's `osp:StepSizeHint`) on real FMUs through the
//! `cosim` binary: a counter stepping every 3 base steps feeds a sampler stepping every 2,
//! so a value passes only at the multiples of 6 (where both have just completed a step)
//! and each column holds between its component's own steps. Every value is a whole number
//! of seconds (step 1 s), so the expected tables are exact and compared bit for bit.

use std::path::{Path, PathBuf};

use fmu_tests::systems::{column, cosim, entries, results, SspBuilder};

/// counter (Dahlquist with lambda 0, x0 0, u 1: x' = 1, so x = t) -> sampler (Feedthrough
/// with k 1, offset 0: y = u).
fn pair(dir: &Path) -> PathBuf {
    SspBuilder::new()
        .component("counter", "test/Dahlquist.fmu")
        .component("sampler", "test/Feedthrough.fmu")
        .connect("counter.x", "sampler.u")
        .write(dir)
}

const PARAMS: [&str; 6] = [
    "--param",
    "counter.lambda=0",
    "--param",
    "counter.x0=0",
    "--param",
    "counter.u=1",
];

/// 13 base steps of 1 s: the counter's last step (from 12) and the sampler's (from 12)
/// are cut short at the stop time.
fn run(ssp: &Path, out: &Path, extra: &[&str]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut args: Vec<String> = vec!["run".into(), ssp.display().to_string()];
    args.extend(["--stop", "13", "--step", "1"].map(String::from));
    args.extend(PARAMS.map(String::from));
    args.extend(["--variables", "counter.x,sampler.y", "--out"].map(String::from));
    args.push(out.display().to_string());
    args.extend(extra.iter().map(|s| s.to_string()));
    let outcome = cosim(&args);
    assert_eq!(outcome.code, Some(0), "{}", outcome.stderr);
    let table = results(out);
    (
        column(&table, "time"),
        column(&table, "counter.x"),
        column(&table, "sampler.y"),
    )
}

/// By hand: the counter completes steps at 0, 3, 6, 9, 12 and 13 (its value there is the
/// time), and shows that value until its next; the sampler completes steps at the even
/// points and 13. Gauss-Seidel: at 0, 6, 12 and the stop time the counter's value is set
/// on the sampler before its output is read, so the sampler shows 0 until 6, 6 until 12.
const COUNTER: [f64; 14] = [
    0.0, 0.0, 0.0, 3.0, 3.0, 3.0, 6.0, 6.0, 6.0, 9.0, 9.0, 9.0, 12.0, 13.0,
];
const SAMPLER_GAUSS_SEIDEL: [f64; 14] = [
    0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 6.0, 6.0, 6.0, 6.0, 6.0, 6.0, 12.0, 13.0,
];
/// Jacobi reads every output before setting any input: the value set at 6 shows at the
/// sampler's next completed step, 8; the one set at 12, at 13.
const SAMPLER_JACOBI: [f64; 14] = [
    0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 6.0, 6.0, 6.0, 6.0, 6.0, 12.0,
];

fn times() -> Vec<f64> {
    (0..14).map(f64::from).collect()
}

#[test]
fn a_counter_at_factor_3_feeds_a_sampler_at_factor_2_at_the_multiples_of_6() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = pair(&dir.path().join("ssp"));
    let rates = ["--step-of", "counter=3", "--step-of", "sampler=2"];
    let (t, counter, sampler) = run(&ssp, &dir.path().join("gs.csv"), &rates);
    assert_eq!(t, times());
    assert_eq!(counter, COUNTER);
    assert_eq!(sampler, SAMPLER_GAUSS_SEIDEL);

    let jacobi = [&rates[..], &["--algorithm", "jacobi"]].concat();
    let (t, counter, sampler) = run(&ssp, &dir.path().join("j.csv"), &jacobi);
    assert_eq!(t, times());
    assert_eq!(counter, COUNTER);
    assert_eq!(sampler, SAMPLER_JACOBI);
}

#[test]
fn isolated_and_in_process_multirate_runs_write_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = pair(&dir.path().join("ssp"));
    let rates = ["--step-of", "counter=3", "--step-of", "sampler=2"];
    for algorithm in ["gauss-seidel", "jacobi"] {
        let (inside, apart) = (
            dir.path().join(format!("{algorithm}-in.csv")),
            dir.path().join(format!("{algorithm}-iso.csv")),
        );
        let given = [&rates[..], &["--algorithm", algorithm]].concat();
        run(&ssp, &inside, &given);
        run(&ssp, &apart, &[&given[..], &["--isolate"]].concat());
        assert_eq!(
            std::fs::read(&inside).unwrap(),
            std::fs::read(&apart).unwrap(),
            "{algorithm}"
        );
    }
}

#[test]
fn every_factor_1_is_the_run_without_step_of() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = pair(&dir.path().join("ssp"));
    let (plain, ones) = (dir.path().join("plain.csv"), dir.path().join("ones.csv"));
    run(&ssp, &plain, &[]);
    run(
        &ssp,
        &ones,
        &["--step-of", "counter=1", "--step-of", "sampler=1"],
    );
    assert_eq!(
        std::fs::read(&plain).unwrap(),
        std::fs::read(&ones).unwrap()
    );
    // And the single rate really is another run: the sampler follows the counter at once.
    let (_, counter, sampler) = run(&ssp, &plain, &[]);
    assert_eq!(counter, times());
    assert_eq!(sampler, times());
}

/// The pair's SSD with the OSP's step size hints on its components, written as libcosim
/// reads them.
fn hinted(dir: &Path, counter: &str, sampler: &str) -> PathBuf {
    let ssp = pair(dir);
    let ssd = ssp.join("SystemStructure.ssd");
    let mut text = std::fs::read_to_string(&ssd).unwrap();
    for (name, hint) in [("counter", counter), ("sampler", sampler)] {
        let fmu = if name == "counter" {
            "Dahlquist"
        } else {
            "Feedthrough"
        };
        let plain = format!(
            "<ssd:Component name=\"{name}\" type=\"application/x-fmu-sharedlibrary\" \
             source=\"resources/{fmu}.fmu\"/>"
        );
        assert!(text.contains(&plain), "{text}");
        let annotated = format!(
            "<ssd:Component name=\"{name}\" type=\"application/x-fmu-sharedlibrary\" \
             source=\"resources/{fmu}.fmu\"><ssd:Annotations>\
             <ssc:Annotation xmlns:ssc=\"http://ssp-standard.org/SSP1/SystemStructureCommon\" \
             type=\"com.opensimulationplatform\">\
             <osp:StepSizeHint xmlns:osp=\"http://opensimulationplatform.com/SSP/OSPAnnotations\" \
             value=\"{hint}\"/></ssc:Annotation></ssd:Annotations></ssd:Component>"
        );
        text = text.replace(&plain, &annotated);
    }
    std::fs::write(&ssd, text).unwrap();
    ssp
}

#[test]
fn the_ssds_step_size_hints_set_the_rates_and_step_of_overrides_them() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = hinted(&dir.path().join("ssp"), "3", "2");
    let (_, counter, sampler) = run(&ssp, &dir.path().join("hinted.csv"), &[]);
    assert_eq!(counter, COUNTER);
    assert_eq!(sampler, SAMPLER_GAUSS_SEIDEL);
    // --step-of wins: back to one rate.
    let ones = ["--step-of", "counter=1", "--step-of", "sampler=1"];
    let (_, counter, sampler) = run(&ssp, &dir.path().join("ones.csv"), &ones);
    assert_eq!(counter, times());
    assert_eq!(sampler, times());
}

/// `cosim run` on the pair with `extra`, which must be refused with one error line holding
/// every one of `named`, and no results file left behind.
fn refused(ssp: &Path, dir: &Path, extra: &[&str], named: &[&str]) {
    let out = dir.join("refused.csv");
    let mut args: Vec<String> = vec!["run".into(), ssp.display().to_string()];
    args.extend(["--stop", "13", "--step", "1"].map(String::from));
    args.extend(PARAMS.map(String::from));
    args.push("--out".into());
    args.push(out.display().to_string());
    args.extend(extra.iter().map(|s| s.to_string()));
    let before = entries(dir);
    let outcome = cosim(&args);
    assert_eq!(outcome.code, Some(1), "{}", outcome.stderr);
    let errors = outcome.error_lines();
    assert_eq!(errors.len(), 1, "{}", outcome.stderr);
    for name in named {
        assert!(errors[0].contains(name), "{name} not in {}", errors[0]);
    }
    assert_eq!(entries(dir), before, "a refused run left a file behind");
}

#[test]
fn a_rate_that_is_no_whole_multiple_of_the_step_is_refused_naming_both() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = pair(&dir.path().join("ssp"));
    refused(
        &ssp,
        dir.path(),
        &["--step-of", "counter=2.5"],
        &["counter=2.5", "whole multiple", "the step 1", "2 and 3"],
    );
    refused(
        &ssp,
        dir.path(),
        &["--step-of", "counter=0.5"],
        &["counter=0.5", "the step 1"],
    );
    let hinted = hinted(&dir.path().join("hinted"), "1.5", "1");
    refused(
        &hinted,
        dir.path(),
        &[],
        &["osp:StepSizeHint 1.5", "`counter`", "the step 1"],
    );
}

#[test]
fn step_of_refuses_an_unknown_instance_and_the_settings_it_cannot_go_with() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = pair(&dir.path().join("ssp"));
    refused(
        &ssp,
        dir.path(),
        &["--step-of", "count=3"],
        &["count=3", "no component `count`", "counter, sampler"],
    );
    refused(
        &ssp,
        dir.path(),
        &["--step-of", "counter=3", "--adaptive", "1e-6"],
        &["--step-of counter=3", "--adaptive"],
    );
    refused(
        &ssp,
        dir.path(),
        &["--step-of", "counter=3", "--extrapolation", "1"],
        &["--step-of counter=3", "--extrapolation"],
    );
    refused(
        &ssp,
        dir.path(),
        &["--step-of", "counter=3", "--step-of", "counter=2"],
        &["counter", "twice"],
    );
    refused(
        &ssp,
        dir.path(),
        &["--step-of", "counter=-1"],
        &["counter=-1", "positive"],
    );
}
