//! The export layer as a host sees any of our binaries, FMI 2.0 and FMI 3.0: exactly the
//! functions of the version's API exported, and a failing or panicking model reported as an
//! error or a fatal error without taking the host down.

use std::path::PathBuf;
use std::process::Command;

use fmu_tests::version::{Fmi2, Fmi3, Version};
use fmu_tests::{instantiate, load, vr, Scenario};
use master::slave::Slave;

/// What the export layer's binaries of one version show a host.
trait Layer: Version {
    /// Every function the binary must export, and nothing else: FMI 2.0 the Co-Simulation
    /// and Model Exchange functions (every binary has both, a model without Model Exchange
    /// refusing its calls), FMI 3.0 every function of `fmi3Functions.h` (the standard
    /// requires them all, whatever interface types the FMU implements).
    fn exported() -> Vec<&'static str>;
    fn binary(fmu: &Self::Fmu) -> PathBuf;
    const FATAL: &'static str;
    /// What the version allows after a fatal error, checked on `inst`.
    fn after_fatal(fmu: &Self::Fmu, inst: &mut Self::Instance);
}

impl Layer for Fmi2 {
    fn exported() -> Vec<&'static str> {
        let mut all = fmi2::abi::CO_SIMULATION_FUNCTIONS.to_vec();
        all.extend(fmi2::abi::MODEL_EXCHANGE_FUNCTIONS);
        all
    }
    fn binary(fmu: &Self::Fmu) -> PathBuf {
        fmu.archive()
            .root()
            .join("binaries/linux64")
            .join(format!("{}.so", fmu.model_identifier()))
    }
    const FATAL: &'static str = "fmi2Fatal";
    fn after_fatal(_fmu: &Self::Fmu, _inst: &mut Self::Instance) {}
}

impl Layer for Fmi3 {
    fn exported() -> Vec<&'static str> {
        let all: Vec<&str> = fmi3::abi::all_functions().collect();
        assert_eq!(all.len(), 75);
        all
    }
    fn binary(fmu: &Self::Fmu) -> PathBuf {
        fmu.binary.clone()
    }
    const FATAL: &'static str = "fmi3Fatal";
    fn after_fatal(fmu: &Self::Fmu, inst: &mut Self::Instance) {
        use fmi3::abi::{FMI3_ERROR, FMI3_FATAL};
        let fatal = inst
            .log
            .messages()
            .into_iter()
            .filter(|m| m.status == FMI3_FATAL);
        assert_eq!(fatal.count(), 1);
        assert!(
            inst.log
                .messages()
                .iter()
                .all(|m| m.message.starts_with("faulty: ")),
            "every message starts with the instance name"
        );
        // Fatal is final: nothing but fmi3FreeInstance, which the drop does.
        assert_eq!(inst.get_f64(&[fmu.vr("y")]).unwrap_err().status, FMI3_ERROR);
        assert_eq!(inst.reset().unwrap_err().status, FMI3_ERROR);
        assert_eq!(inst.get_state().err().map(|e| e.status), Some(FMI3_ERROR));
    }
}

fn binaries_export_exactly_the_versions_functions<V: Layer>() {
    let mut expected = V::exported();
    expected.sort_unstable();
    for name in ["TwoLinkArm.fmu", "BacksteppingSMC.fmu", "test/Faulty.fmu"] {
        let fmu = V::load(&V::package(name));
        let so = V::binary(&fmu);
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
        assert_eq!(exported, expected, "{name}");
    }
}

/// The test FMU `Faulty` in `mode` (0 healthy, 1 a model error at `fault_time`, 2 a panic),
/// initialized with input 1.
fn faulty<V: Version>(mode: i32, fault_time: f64) -> (V::Fmu, V::Instance) {
    let fmu = V::load(&V::package("test/Faulty.fmu"));
    let mut inst = V::instantiate(&fmu, "faulty");
    V::set_integer(&mut inst, &[V::vr(&fmu, "mode")], &[mode]).unwrap();
    let s = Scenario {
        parameters: &[("fault_time", fault_time)],
        inputs: &[("u", 1.0)],
        outputs: &["y"],
        step: 0.1,
        steps: 1,
    };
    V::initialize(&fmu, &mut inst, &s).unwrap();
    (fmu, inst)
}

fn a_panic_inside_a_model_is_fatal_and_the_host_survives<V: Layer>() {
    let (fmu, mut inst) = faulty::<V>(2, 0.0);
    let err = V::do_step(&mut inst, 0.0, 0.1).unwrap_err();
    assert_eq!(err.status, V::FATAL, "{err}");
    let do_step = format!("fmi{}DoStep", V::NUMBER);
    assert!(
        err.logged.iter().any(|m| m.contains(&do_step)
            && m.contains("deliberate panic")
            && m.contains("(at tests/fmus/models/src/lib.rs:")),
        "{err}"
    );
    V::after_fatal(&fmu, &mut inst);
    // Still here: the test process survived the panic in the FMU; other instances work.
    let (_, mut healthy) = faulty::<V>(0, 0.0);
    V::do_step(&mut healthy, 0.0, 0.1).unwrap();
}

fn a_model_error_is_an_error_naming_the_time<V: Layer>() {
    let (fmu, mut inst) = faulty::<V>(1, 0.25);
    V::do_step(&mut inst, 0.0, 0.1).unwrap();
    V::do_step(&mut inst, 0.1, 0.1).unwrap();
    V::do_step(&mut inst, 0.2, 0.1).unwrap();
    let err = V::do_step(&mut inst, 0.30000000000000004, 0.1).unwrap_err();
    assert_eq!(err.status, V::ERROR);
    assert!(err.logged.iter().any(|m| m.contains("t = 0.3")), "{err}");
    // After the error the value reached can still be read.
    let y = V::get_real(&mut inst, &[V::vr(&fmu, "y")]).unwrap()[0];
    assert!((y - 0.3).abs() < 1e-12, "{y}");
}

fmu_tests::cases!(
    binaries_export_exactly_the_versions_functions(),
    a_panic_inside_a_model_is_fatal_and_the_host_survives(),
    a_model_error_is_an_error_naming_the_time(),
);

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
        Slave::setup_experiment(&mut inst, None, 0.0, None).unwrap();
        Slave::set_real(&mut inst, &[x0, lambda], &[i as f64, 0.0]).unwrap();
        Slave::enter_initialization_mode(&mut inst).unwrap();
        Slave::exit_initialization_mode(&mut inst).unwrap();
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
        Slave::set_real(inst, &[u], &[1.0]).unwrap();
        Slave::do_step(inst, 0.0, 0.1).unwrap();
        let mut value = [f64::NAN];
        Slave::get_real(inst, &[x], &mut value).unwrap();
        assert_eq!(value[0], i as f64 + 0.1, "instance d{i}");
    }
}
