//! BacksteppingSMC.fmu as a host sees it: parameter checks at initialization, the torque as a
//! direct feedthrough of the inputs, and a model description that cannot drift from the code.

use fmu_tests::{fmu_path, instantiate, load, vr};
use master::importer::{Fmu, Instance};
use master::slave::Slave;
use master::slave::SlaveError;
use model_description::ModelDescription;

/// Sets Real and Integer parameters, then tries to leave initialization mode.
fn initialize_with(
    fmu: &Fmu,
    inst: &mut Instance,
    reals: &[(&str, f64)],
    ints: &[(&str, i32)],
) -> Result<(), SlaveError> {
    inst.setup_experiment(None, 0.0, None)?;
    for &(name, value) in reals {
        inst.set_real(&[vr(fmu, name)], &[value])?;
    }
    for &(name, value) in ints {
        inst.set_integer(&[vr(fmu, name)], &[value])?;
    }
    inst.enter_initialization_mode()?;
    inst.exit_initialization_mode()
}

fn rejection(reals: &[(&str, f64)], ints: &[(&str, i32)]) -> String {
    let fmu = load("BacksteppingSMC.fmu");
    let mut inst = instantiate(&fmu, "checked");
    let before = inst.log().count();
    let err = initialize_with(&fmu, &mut inst, reals, ints)
        .expect_err("the parameter set must be rejected");
    assert_eq!(err.status, "fmi2Error", "{err}");
    let logged: Vec<String> = inst
        .log()
        .messages_since(before)
        .into_iter()
        .map(|m| m.message)
        .collect();
    logged
        .into_iter()
        .find(|m| m.starts_with("fmi2ExitInitializationMode"))
        .unwrap_or_else(|| panic!("no fmi2ExitInitializationMode message for {reals:?} {ints:?}"))
}

#[test]
fn a_set_violating_eq_39_is_rejected_naming_the_gains_and_det_q() {
    // k1 k2 + k2 c1 - 1/4 = 0.2 + 0.01 - 0.25 = -0.04 with every gain positive.
    let message = rejection(&[("k1", 1.0), ("k2", 0.2), ("c1", 0.05)], &[]);
    assert!(
        message.contains("joint 1") && message.contains("det Q"),
        "{message}"
    );
    assert!(
        message.contains("0.2") && message.contains("0.05"),
        "{message}"
    );
    assert!(message.contains("= -0.0399999"), "{message}");
}

#[test]
fn non_positive_gains_and_bad_exponents_are_rejected_by_name() {
    assert!(rejection(&[("k2", -25.0)], &[]).contains("k2"));
    assert!(rejection(&[("eps", f64::NAN)], &[]).contains("eps"));
    for (m, n) in [(4, 7), (5, 11), (7, 5), (5, 5), (-5, 7), (5, 8)] {
        let message = rejection(&[], &[("variant", 3), ("m", m), ("n", n)]);
        assert!(
            message.contains(&format!("{m}/{n}")),
            "m = {m}, n = {n}: {message}"
        );
    }
    assert!(rejection(&[], &[("variant", 5)]).contains("variant = 5"));
}

#[test]
fn adaptation_off_is_a_valid_set() {
    let fmu = load("BacksteppingSMC.fmu");
    let mut inst = instantiate(&fmu, "lambda0");
    initialize_with(&fmu, &mut inst, &[("lambda", 0.0)], &[]).unwrap();
}

#[test]
fn torque_follows_the_inputs_without_a_step() {
    let fmu = load("BacksteppingSMC.fmu");
    let mut inst = instantiate(&fmu, "feedthrough");
    initialize_with(&fmu, &mut inst, &[], &[]).unwrap();
    let inputs = ["q1", "q2", "dq1", "dq2"].map(|n| vr(&fmu, n));
    let tau = [vr(&fmu, "tau1"), vr(&fmu, "tau2")];
    let mut first = [0.0; 2];
    let mut second = [0.0; 2];
    inst.set_real(&inputs, &[0.5, -0.5, 0.3, 0.5]).unwrap();
    inst.get_real(&tau, &mut first).unwrap();
    inst.set_real(&inputs, &[0.4, -0.5, 0.3, 0.5]).unwrap();
    inst.get_real(&tau, &mut second).unwrap();
    // docs/paper-errata.md, E7 at t = 0 with zero reference: a change of q1 by -0.1 changes s1 by
    // -(c1 + k1) 0.1 = -2.4 and the torque by far more than rounding.
    assert!(
        (first[0] - second[0]).abs() > 1.0,
        "{first:?} vs {second:?}"
    );
}

#[test]
fn packaged_descriptions_are_the_ones_the_tables_generate() {
    for (file, table) in [
        ("TwoLinkArm.fmu", &plant_fmu::fmu::TABLE),
        ("BacksteppingSMC.fmu", &controller::fmu::TABLE),
    ] {
        let fmu = load(file);
        let packaged = std::fs::read_to_string(fmu.archive().model_description_path()).unwrap();
        let generated = ModelDescription::from_table(table)
            .unwrap()
            .to_xml()
            .unwrap();
        assert_eq!(
            packaged,
            generated,
            "{} drifted from its table: run cargo xtask fmus",
            fmu_path(file).display()
        );
        assert_eq!(fmu.guid(), table.guid());
    }
}

#[test]
fn torque_is_declared_to_depend_on_every_measured_input() {
    let fmu = load("BacksteppingSMC.fmu");
    let md = fmu.description();
    let inputs: Vec<u32> = ["q1", "q2", "dq1", "dq2"]
        .iter()
        .map(|n| md.index_of(n).unwrap())
        .collect();
    for output in ["tau1", "tau2"] {
        let index = md.index_of(output).unwrap();
        let mut deps = md.output_feedthrough(index).unwrap();
        deps.sort_unstable();
        assert_eq!(deps, inputs, "{output}");
    }
    let qd1 = md.index_of("qd1").unwrap();
    assert_eq!(md.output_feedthrough(qd1).unwrap(), Vec::<u32>::new());
}

/// One step of variant 4 at the paper's initial state, where the law asks for a negative tau1
/// that the limit raises to 0: the estimate after it, with the anti-windup option off or on.
fn estimate_after_a_limited_step(anti_windup: i32) -> [f64; 2] {
    let fmu = load("BacksteppingSMC.fmu");
    let mut inst = instantiate(&fmu, "windup");
    let fig7 = controller::params::FIG7;
    let reals: Vec<(&str, f64)> = fig7
        .iter()
        .filter_map(|&(n, v)| match v {
            controller::ParameterValue::Real(x) => Some((n, x)),
            _ => None,
        })
        .collect();
    let mut ints: Vec<(&str, i32)> = fig7
        .iter()
        .filter_map(|&(n, v)| match v {
            controller::ParameterValue::Integer(i) => Some((n, i)),
            _ => None,
        })
        .collect();
    ints.push(("anti_windup", anti_windup));
    initialize_with(&fmu, &mut inst, &reals, &ints).unwrap();
    let inputs = ["q1", "q2", "dq1", "dq2"].map(|n| vr(&fmu, n));
    inst.set_real(&inputs, &[0.5, -0.5, 0.3, 0.5]).unwrap();
    let mut tau1 = [0.0];
    inst.get_real(&[vr(&fmu, "tau1")], &mut tau1).unwrap();
    assert_eq!(
        tau1[0], 0.0,
        "the limit must be acting for this test to mean anything"
    );
    inst.do_step(0.0, 1e-3).unwrap();
    let mut hat = [0.0; 2];
    inst.get_real(&[vr(&fmu, "tau_d_hat1"), vr(&fmu, "tau_d_hat2")], &mut hat)
        .unwrap();
    hat
}

#[test]
fn the_anti_windup_option_freezes_the_estimate_only_where_the_limit_acts() {
    // Off (the paper, the default): the adaptive law runs on, h lambda M^-1 s is far from 0
    // with s(0) = (12.3, -17.5) (docs/paper-errata.md, E17 state, fig7 gains).
    let off = estimate_after_a_limited_step(0);
    assert!(off[0].abs() > 1e-3 && off[1].abs() > 1e-3, "{off:?}");
    // On: no update at a point where the limit raised tau1.
    assert_eq!(estimate_after_a_limited_step(1), [0.0, 0.0]);
    assert!(rejection(&[], &[("anti_windup", 2)]).contains("anti_windup = 2"));
}
