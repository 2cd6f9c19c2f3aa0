//! TwoLinkArm refuses bad parameters and inputs with a message naming them, and its FMU
//! state survives a trip through another process.

use std::process::Command;

use fmu_tests::{advance, fmu_path, initialize, instantiate, load, vr, Scenario};
use master::slave::Slave;

#[test]
fn invalid_parameters_are_rejected_at_exit_initialization_naming_them() {
    let fmu = load("TwoLinkArm.fmu");
    for (name, value) in [
        ("m1", -4.0),
        ("m2", 0.0),
        ("l1", f64::NAN),
        ("l2", f64::INFINITY),
        ("g", f64::NAN),
        ("q1_0", f64::INFINITY),
        ("dq2_0", f64::NAN),
        ("dist_w", f64::NAN),
    ] {
        let mut inst = instantiate(&fmu, "bad");
        inst.setup_experiment(None, 0.0, None).unwrap();
        inst.set_real(&[vr(&fmu, name)], &[value]).unwrap();
        inst.enter_initialization_mode().unwrap();
        let before = inst.log().count();
        let err = inst.exit_initialization_mode().unwrap_err();
        assert_eq!(err.status, "fmi2Error");
        let logged: Vec<String> = inst
            .log()
            .messages_since(before)
            .into_iter()
            .map(|m| m.message)
            .collect();
        assert!(
            logged
                .iter()
                .any(|m| m.contains("fmi2ExitInitializationMode") && m.contains(name)),
            "{name} = {value}: {logged:?}"
        );
    }
}

#[test]
fn non_finite_input_is_rejected_at_do_step_and_outputs_stay_finite() {
    let fmu = load("TwoLinkArm.fmu");
    let s = Scenario {
        parameters: &[],
        inputs: &[],
        outputs: &["q1"],
        step: 1e-3,
        steps: 1,
    };
    for input in ["tau1", "tau2", "tau_d1", "tau_d2"] {
        let mut inst = instantiate(&fmu, "nan-input");
        initialize(&fmu, &mut inst, &s).unwrap();
        inst.set_real(&[vr(&fmu, input)], &[f64::NAN]).unwrap();
        let before = inst.log().count();
        let err = inst.do_step(0.0, 1e-3).unwrap_err();
        assert_eq!(err.status, "fmi2Error");
        let logged: Vec<String> = inst
            .log()
            .messages_since(before)
            .into_iter()
            .map(|m| m.message)
            .collect();
        assert!(
            logged.iter().any(|m| m.contains(input)),
            "{input}: {logged:?}"
        );
        let mut q = [0.0; 4];
        let vrs = ["q1", "q2", "dq1", "dq2"].map(|n| vr(&fmu, n));
        inst.get_real(&vrs, &mut q).unwrap();
        assert!(q.iter().all(|v| v.is_finite()), "post-mortem outputs {q:?}");
    }
}

#[test]
fn initial_outputs_are_readable_in_initialization_mode() {
    let fmu = load("TwoLinkArm.fmu");
    let mut inst = instantiate(&fmu, "init");
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.set_real(&[vr(&fmu, "q1_0")], &[0.25]).unwrap();
    inst.enter_initialization_mode().unwrap();
    let mut v = [0.0; 2];
    inst.get_real(&[vr(&fmu, "q1"), vr(&fmu, "x")], &mut v)
        .unwrap();
    // x = l1 cos q1 + l2 cos(q1 + q2) with q2_0 = -0.5 (docs/paper-errata.md, E17).
    assert_eq!(v[0], 0.25);
    assert_eq!(v[1], 0.25f64.cos() + 0.8 * (0.25f64 - 0.5).cos());
}

#[test]
fn serialized_state_continues_bit_for_bit_in_another_process() {
    let dir = tempfile_dir();
    let state_file = dir.join("state.bin");
    let outputs_file = dir.join("outputs.txt");
    let status = Command::new(env!("CARGO_BIN_EXE_fmu-state-tool"))
        .arg(fmu_path("TwoLinkArm.fmu"))
        .args(["300", "200"])
        .arg(&state_file)
        .arg(&outputs_file)
        .args([
            "m2=2.5", "--", "tau1=35", "tau2=4", "--", "q1", "q2", "dq1", "dq2", "x", "y",
        ])
        .status()
        .unwrap();
    assert!(status.success());
    let bytes = std::fs::read(&state_file).unwrap();
    let expected: Vec<Vec<u64>> = std::fs::read_to_string(&outputs_file)
        .unwrap()
        .lines()
        .map(|l| l.split(' ').map(|w| w.parse().unwrap()).collect())
        .collect();
    assert_eq!(expected.len(), 200);

    let fmu = load("TwoLinkArm.fmu");
    let mut inst = instantiate(&fmu, "consumer");
    let state = inst.deserialize_fmu_state(&bytes).unwrap();
    inst.set_fmu_state(&state).unwrap();
    inst.free_fmu_state(state).unwrap();
    let s = Scenario {
        parameters: &[],
        inputs: &[],
        outputs: &["q1", "q2", "dq1", "dq2", "x", "y"],
        step: 1e-3,
        steps: 200,
    };
    // The inputs travel in the state: nothing is set in this process.
    let continued = advance(&fmu, &mut inst, &s, 300, 200).unwrap();
    assert_eq!(continued, expected);
    let _ = std::fs::remove_dir_all(&dir);
}

fn tempfile_dir() -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("fmu-state-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
