//! Loads the real `TwoLinkArm` FMU through the importer. The FMU is built by
//! `cargo xtask fmus`; without it this test fails and says so, it never passes silently.
//! `COSIM_FMU_DIR` points it at another directory holding `TwoLinkArm.fmu`.

use std::path::PathBuf;
use std::sync::Arc;

use master::importer::{Fmu, ImportError, Instance, InstanceOptions};
use master::slave::Slave;
use model_description::{BaseType, Causality};

fn fmu_path() -> PathBuf {
    let dir = std::env::var_os("COSIM_FMU_DIR").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/fmu"),
        PathBuf::from,
    );
    dir.join("TwoLinkArm.fmu")
}

/// The FMU, or why it cannot be had (a missing file says how to build it).
fn load() -> Result<Fmu, String> {
    let path = fmu_path();
    if !path.is_file() {
        return Err(format!(
            "{} is missing: run `cargo xtask fmus` first to build and package the FMUs",
            path.display()
        ));
    }
    Fmu::load(&path).map_err(|error| format!("loading {}: {error}", path.display()))
}

#[test]
fn two_instances_step_independently() {
    let fmu = load().unwrap();
    assert_eq!(fmu.model_identifier(), "TwoLinkArm");
    let tau1 = fmu.variable_info("tau1").unwrap();
    assert_eq!(
        (tau1.base_type, tau1.causality),
        (BaseType::Real, Causality::Input)
    );
    let outputs: Vec<u32> = ["q1", "q2", "dq1", "dq2"]
        .iter()
        .map(|name| fmu.value_reference(name).unwrap())
        .collect();
    assert!(matches!(
        fmu.value_reference("no_such_variable"),
        Err(ImportError::UnknownVariable { .. })
    ));

    let options = InstanceOptions::default();
    let mut pushed = fmu.instantiate("pushed", &options).unwrap();
    let mut free = fmu.instantiate("free", &options).unwrap();
    let h = 0.01;
    let mut initial = [[0.0; 4]; 2];
    // Initialise through the trait the coupling algorithms use.
    let slaves: [&mut dyn Slave; 2] = [&mut pushed, &mut free];
    for (slave, y0) in slaves.into_iter().zip(&mut initial) {
        slave.setup_experiment(None, 0.0, Some(1.0)).unwrap();
        slave.enter_initialization_mode().unwrap();
        slave.get_real(&outputs, y0).unwrap();
        slave.exit_initialization_mode().unwrap();
    }
    assert_eq!(initial[0], initial[1]);
    for k in 0..10 {
        pushed.set_real(&[tau1.value_reference], &[50.0]).unwrap();
        let t = f64::from(k) * h;
        pushed.do_step(t, h).unwrap();
        free.do_step(t, h).unwrap();
    }
    let mut y = [[0.0; 4]; 2];
    pushed.get_real(&outputs, &mut y[0]).unwrap();
    free.get_real(&outputs, &mut y[1]).unwrap();
    assert!(y.iter().flatten().all(|v| v.is_finite()), "{y:?}");
    assert_ne!(y[0], initial[0], "the state must move in 10 steps");
    // A torque on joint 1 of one instance only: if the instances shared state, both would
    // show it.
    assert!(
        y[0][2] > y[1][2],
        "dq1 pushed {} vs free {}",
        y[0][2],
        y[1][2]
    );
    pushed.terminate().unwrap();
    free.terminate().unwrap();
}

#[test]
fn wrong_guid_is_a_clean_error() {
    let fmu = load().unwrap();
    let error = Instance::instantiate(
        Arc::clone(fmu.library().expect("an FMI 2.0 FMU")),
        "wrong",
        "{00000000-0000-0000-0000-000000000000}",
        &fmu.resource_uri(),
        &InstanceOptions::default(),
    )
    .unwrap_err();
    assert!(
        matches!(error, ImportError::InstantiateFailed { .. }),
        "{error:?}"
    );
    let text = error.to_string();
    assert!(text.contains("\"wrong\""), "{text}");
    assert!(
        text.contains("00000000-0000"),
        "the FMU's reason should be quoted: {text}"
    );
    // The library is still usable after a refused instantiation.
    assert!(fmu
        .instantiate("right", &InstanceOptions::default())
        .is_ok());
}

#[test]
fn serialized_state_restores_the_same_trajectory() {
    let fmu = load().unwrap();
    let q = [
        fmu.value_reference("q1").unwrap(),
        fmu.value_reference("dq1").unwrap(),
    ];
    let mut arm = fmu.instantiate("arm", &InstanceOptions::default()).unwrap();
    arm.setup_experiment(None, 0.0, None).unwrap();
    arm.enter_initialization_mode().unwrap();
    arm.exit_initialization_mode().unwrap();
    arm.do_step(0.0, 0.01).unwrap();
    let saved = arm.get_fmu_state().unwrap();
    let bytes = arm.serialize_fmu_state(&saved).unwrap();
    arm.free_fmu_state(saved).unwrap();
    assert!(!bytes.is_empty());

    let mut first = [0.0; 2];
    // Once a state is saved, the steps tell the FMU a rollback to their start may follow.
    arm.save_state().unwrap();
    arm.do_step(0.01, 0.01).unwrap();
    arm.get_real(&q, &mut first).unwrap();

    let restored = arm.deserialize_fmu_state(&bytes).unwrap();
    arm.set_fmu_state(&restored).unwrap();
    arm.free_fmu_state(restored).unwrap();
    let mut again = [0.0; 2];
    arm.do_step(0.01, 0.01).unwrap();
    arm.get_real(&q, &mut again).unwrap();
    assert_eq!(first, again);
}
