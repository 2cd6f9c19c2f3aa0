//! BacksteppingSMC.fmu, FMI 2.0 and FMI 3.0, through the C API: the same host-facing
//! behaviour as the plant.

use fmu_tests::behaviour::Subject;
use fmu_tests::Scenario;

const OUTPUTS: &[&str] = &[
    "tau1",
    "tau2",
    "qd1",
    "qd2",
    "err1",
    "err2",
    "s1",
    "s2",
    "tau_d_hat1",
    "tau_d_hat2",
];

fn subject() -> Subject<'static> {
    Subject {
        fmu: "BacksteppingSMC.fmu",
        scenario: Scenario {
            parameters: &[],
            inputs: &[("q1", 0.5), ("q2", -0.5), ("dq1", 0.3), ("dq2", 0.5)],
            outputs: OUTPUTS,
            step: 1e-3,
            steps: 400,
        },
        other: Scenario {
            parameters: &[("k2", 30.0), ("lambda", 40.0), ("c1", 6.0)],
            inputs: &[("q1", 0.1), ("q2", 0.2), ("dq1", -0.3), ("dq2", 0.0)],
            outputs: OUTPUTS,
            step: 1e-3,
            steps: 400,
        },
        fixed_parameter: ("k1", 20.0),
        input: "q1",
        output: "tau1",
    }
}

fmu_tests::behaviour_suite!(subject());
