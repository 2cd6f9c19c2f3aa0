//! Needs the third-party FMU corpus beside the checkout (`../shared/fmus`, or `COSIM_CORPUS`):
//! the Reference FMU Dahlquist in FMI 1.0, 2.0 and 3.0. Where it is absent every test here says
//! so and passes, unless CI=true, where its absence fails them.
//!
//! A failure inside an isolated slave is named as in process: a Model Exchange step that
//! fails in the FMU's derivatives says that call (not the step the master asked the child
//! for), in each version's own words, with the same status, message, time and rows kept.

use fmu_tests::reference::corpus;
use fmu_tests::systems::cosim;

#[test]
fn an_isolated_model_exchange_failure_names_the_call_that_failed() {
    let Some(root) = corpus() else { return };
    let dir = tempfile::tempdir().unwrap();
    for (fmu, call) in [
        ("1.0/me/Dahlquist.fmu", "fmiGetDerivatives"),
        ("2.0/Dahlquist.fmu", "fmi2GetDerivatives"),
        ("3.0/Dahlquist.fmu", "fmi3GetContinuousStateDerivatives"),
    ] {
        let error = |isolated: bool| {
            // Its own folder each time, so that the rows-kept file's name is the same.
            let here = dir
                .path()
                .join(format!("{}-{isolated}", fmu.replace('/', "-")));
            std::fs::create_dir(&here).unwrap();
            let out = here.join("r.csv");
            let mut args = vec![
                "run".to_string(),
                root.join(fmu).display().to_string(),
                "--interface-type".into(),
                "me".into(),
                "--solver".into(),
                "euler".into(),
                // x' = -k x overflows at the first step: an infinite derivative.
                "--param".into(),
                "k=1e300".into(),
                "--stop".into(),
                "10".into(),
                "--step".into(),
                "1".into(),
                "--out".into(),
                out.display().to_string(),
            ];
            if isolated {
                args.push("--isolate".into());
            }
            let outcome = cosim(&args);
            assert_eq!(outcome.code, Some(1), "{fmu}: {}", outcome.stderr);
            let errors = outcome.error_lines();
            assert_eq!(errors.len(), 1, "{fmu}: {}", outcome.stderr);
            errors[0].replace(&here.display().to_string(), "DIR")
        };
        let in_process = error(false);
        assert!(
            in_process.contains(&format!("{call} returned")),
            "{in_process}"
        );
        assert_eq!(error(true), in_process, "{fmu}");
    }
}
