//! The coupling study by method (`experiments::methods`), on the packaged FMUs against the
//! continuous-time reference, checks what the adaptive-step issue asks of it:
//!
//! - the max |q error| over 10 s of fig5 and fig6 falls at every step as `--adaptive` goes
//!   from 1e-4 to 1e-8, by about the square root of the tolerance (coupling is first
//!   order, the local error of order h^2);
//! - reaching 1e-5 rad takes the adaptive step with linear extrapolation at most a fifth of
//!   the fmi2DoStep calls the fixed step holding the inputs needs for it;
//! - every fixed-step method is first order (the controller's estimate is updated once per
//!   step, whatever the inputs do over it).
//!
//! `ArmControl.ssp` is built by `cargo xtask fmus`; without it these tests fail and say so.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use experiments::methods::{method_study, Method, MethodPlan, MethodStudy, REACH};

fn study() -> MethodStudy {
    let ssp = fmu_tests::packaged("ArmControl.ssp");
    let plan = MethodPlan {
        // The report's plan, less the runs these checks do not read.
        hold_steps: vec![1e-3, 2.5e-6],
        extrapolation_steps: vec![1e-3, 5e-4],
        ..MethodPlan::report()
    };
    method_study(&ssp, &plan).unwrap()
}

#[test]
fn the_adaptive_step_meets_the_issue_s_checks() {
    let study = study();
    for set in ["fig5", "fig6"] {
        for extrapolation in [0, 1] {
            let method = Method::Adaptive { extrapolation };
            let series = study.series(set, method).unwrap();
            let errors: Vec<f64> = series.points.iter().map(|p| p.q_error).collect();
            for pair in errors.windows(2) {
                assert!(
                    pair[1] < pair[0],
                    "{set}, {}: the error must fall with the tolerance: {errors:?}",
                    method.label()
                );
            }
            // sqrt(1e4) = 100 over the four decades; measured 88 to 92.
            let fall = errors[0] / errors[errors.len() - 1];
            assert!(
                fall > 50.0 && fall < 200.0,
                "{set}, {}: fell by {fall} over 1e-4..1e-8: {errors:?}",
                method.label()
            );
            assert!(series
                .points
                .iter()
                .all(|p| p.stats.rejected < p.stats.steps / 100));
        }
        let fixed = study
            .calls_to_reach(set, Method::Fixed { extrapolation: 0 }, REACH)
            .unwrap_or_else(|| panic!("{set}: the fixed step must reach {REACH} at 2.5 us"));
        let adaptive = study
            .calls_to_reach(set, Method::Adaptive { extrapolation: 1 }, REACH)
            .unwrap_or_else(|| panic!("{set}: the adaptive step must reach {REACH} at 1e-8"));
        assert!(
            5 * adaptive <= fixed,
            "{set}: {adaptive} calls adaptive against {fixed} fixed"
        );
        for extrapolation in [0, 1, 2] {
            let order = study
                .series(set, Method::Fixed { extrapolation })
                .and_then(|s| s.order)
                .unwrap();
            assert!(
                (0.9..1.1).contains(&order),
                "{set}, extrapolation {extrapolation}: order {order}"
            );
        }
    }
    let md = study.to_markdown();
    assert!(
        md.contains("| fig6 | adaptive step, linear extrapolation | rtol = 1e-8 |"),
        "{md}"
    );
}
