//! The export layer as a host sees any of our binaries: exactly the FMI 2.0 CS symbols, and a
//! panic inside a model reported as fmi2Fatal without taking the host down.

use std::process::Command;

use fmu_tests::{fmu_path, initialize, instantiate, load, vr, Scenario};
use master::slave::Slave;

#[test]
fn binaries_export_exactly_the_fmi2_co_simulation_functions() {
    let mut expected: Vec<&str> = fmi2::abi::CO_SIMULATION_FUNCTIONS.to_vec();
    expected.sort_unstable();
    for fmu in ["TwoLinkArm.fmu", "test/Faulty.fmu"] {
        let loaded = load(fmu);
        let so = loaded
            .archive()
            .root()
            .join("binaries/linux64")
            .join(format!("{}.so", loaded.model_identifier()));
        let out = Command::new("nm")
            .args(["-D", "--defined-only"])
            .arg(&so)
            .output()
            .expect("`nm` (binutils) is needed for this test: install binutils");
        assert!(out.status.success(), "nm failed on {}", so.display());
        let text = String::from_utf8_lossy(&out.stdout);
        let mut exported: Vec<&str> = text
            .lines()
            .filter_map(|l| l.split_whitespace().nth(2))
            .collect();
        exported.sort_unstable();
        assert_eq!(exported, expected, "{fmu}");
    }
}

#[test]
fn a_panic_inside_a_model_is_fmi2_fatal_and_the_host_survives() {
    let fmu = load("test/Faulty.fmu");
    assert!(fmu_path("test/Faulty.fmu").exists());
    let mut inst = instantiate(&fmu, "panicky");
    let s = Scenario {
        parameters: &[("fault_time", 0.0)],
        inputs: &[],
        outputs: &["y"],
        step: 0.1,
        steps: 1,
    };
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.set_integer(&[vr(&fmu, "mode")], &[test_mode_panic()])
        .unwrap();
    initialize_without_setup(&fmu, &mut inst, &s);
    let err = inst.do_step(0.0, 0.1).unwrap_err();
    assert_eq!(err.status, "fmi2Fatal", "{err}");
    let logged: Vec<String> = inst
        .log()
        .messages()
        .into_iter()
        .map(|m| m.message)
        .collect();
    assert!(
        logged.iter().any(|m| m.contains("fmi2DoStep")
            && m.contains("deliberate panic")
            && m.contains("(at tests/fmus/models/src/lib.rs:")),
        "{logged:?}"
    );
    // Still here: the test process survived the panic in the FMU.
}

#[test]
fn a_model_error_is_fmi2_error_naming_the_time() {
    let fmu = load("test/Faulty.fmu");
    let mut inst = instantiate(&fmu, "failing");
    let s = Scenario {
        parameters: &[("fault_time", 0.25)],
        inputs: &[("u", 1.0)],
        outputs: &["y"],
        step: 0.1,
        steps: 5,
    };
    initialize(&fmu, &mut inst, &s).unwrap();
    inst.do_step(0.0, 0.1).unwrap();
    inst.do_step(0.1, 0.1).unwrap();
    inst.do_step(0.2, 0.1).unwrap();
    let err = inst.do_step(0.30000000000000004, 0.1).unwrap_err();
    assert_eq!(err.status, "fmi2Error");
    assert!(err.to_string().contains("t = 0.3"), "{err}");
}

fn test_mode_panic() -> i32 {
    2
}

fn initialize_without_setup(
    fmu: &master::importer::Fmu,
    inst: &mut master::importer::Instance,
    s: &Scenario,
) {
    for &(name, value) in s.parameters {
        inst.set_real(&[vr(fmu, name)], &[value]).unwrap();
    }
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
}

/// The export layer finds a call's instance in a table of live instances: one library
/// serves every instance of an FMU in a process (dlopen gives each path one library), so the
/// table holds all of them. More than its lock-free part holds, freed in part and refilled:
/// each instance keeps its own values, and none is mistaken for another.
#[test]
fn a_thousand_instances_of_one_library_stay_apart() {
    let fmu = load("test/Dahlquist.fmu");
    let (x0, x, u, lambda) = (
        vr(&fmu, "x0"),
        vr(&fmu, "x"),
        vr(&fmu, "u"),
        vr(&fmu, "lambda"),
    );
    let start = |i: usize| {
        let mut inst = instantiate(&fmu, &format!("d{i}"));
        inst.setup_experiment(None, 0.0, None).unwrap();
        inst.set_real(&[x0, lambda], &[i as f64, 0.0]).unwrap();
        inst.enter_initialization_mode().unwrap();
        inst.exit_initialization_mode().unwrap();
        inst
    };
    let mut instances: Vec<Option<_>> = (0..1100).map(|i| Some(start(i))).collect();
    // Free every third: their slots become reusable, the rest stay live.
    for slot in instances.iter_mut().step_by(3) {
        *slot = None;
    }
    for (i, slot) in instances.iter_mut().enumerate() {
        if slot.is_none() && i % 2 == 0 {
            *slot = Some(start(i));
        }
    }
    for (i, slot) in instances.iter_mut().enumerate() {
        let Some(inst) = slot else { continue };
        // lambda = 0: x(h) = x0 + h u.
        inst.set_real(&[u], &[1.0]).unwrap();
        inst.do_step(0.0, 0.1).unwrap();
        let mut value = [f64::NAN];
        inst.get_real(&[x], &mut value).unwrap();
        assert_eq!(value[0], i as f64 + 0.1, "instance d{i}");
    }
}
