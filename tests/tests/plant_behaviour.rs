//! TwoLinkArm.fmu, FMI 2.0 and FMI 3.0, through the C API, as any host would drive it.

use fmu_tests::behaviour::Subject;
use fmu_tests::Scenario;

const OUTPUTS: &[&str] = &["q1", "q2", "dq1", "dq2", "x", "y"];

fn subject() -> Subject<'static> {
    Subject {
        fmu: "TwoLinkArm.fmu",
        scenario: Scenario {
            parameters: &[],
            inputs: &[("tau1", 40.0), ("tau2", 6.0), ("tau_d1", -2.0)],
            outputs: OUTPUTS,
            step: 1e-3,
            steps: 400,
        },
        other: Scenario {
            parameters: &[("m2", 3.5), ("l1", 0.7), ("q1_0", -0.2)],
            inputs: &[("tau1", 10.0), ("tau2", -3.0)],
            outputs: OUTPUTS,
            step: 1e-3,
            steps: 400,
        },
        fixed_parameter: ("m1", 4.0),
        input: "tau1",
        output: "q2",
    }
}

fmu_tests::behaviour_suite!(subject());
