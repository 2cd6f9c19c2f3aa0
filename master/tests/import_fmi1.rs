//! Needs the third-party FMU corpus beside the checkout (`../shared/fmus`, or `COSIM_CORPUS`):
//! the Reference FMUs built as FMI 1.0 (`reference-fmus/1.0/cs` and `me`). Where it is
//! absent every test here says so and passes, unless CI=true, where its absence fails them.
//!
//! FMI 1.0 Co-Simulation through the importer: the FMI 1.0 Dahlquist FMU against the
//! forward-Euler recurrence it integrates with a parameter set, a reset instance running the
//! same run again, the status of every call checked, the logger finding the instance, and a
//! Model Exchange FMU refused in one line.

// Test helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};

use master::importer::fmi1::Fmi1Instance;
use master::importer::{Fmu, InstanceOptions, Interface, LoadOptions};
use master::slave::{Slave, StepOutcome};
use model_description::Causality;

/// A file of the corpus's FMI 1.0 Reference FMUs, or `None` (after saying so) when the
/// corpus is absent outside CI.
fn corpus(relative: &str) -> Option<PathBuf> {
    let root = std::env::var_os("COSIM_CORPUS").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/fmus"),
        PathBuf::from,
    );
    let path = root.join("reference-fmus/1.0").join(relative);
    if path.exists() {
        return Some(path);
    }
    assert!(
        std::env::var("CI").as_deref() != Ok("true"),
        "{} is missing, and CI=true requires the third-party FMU corpus",
        path.display()
    );
    println!("skipped: the FMI 1.0 Reference FMUs ({relative}) are not in the corpus here");
    None
}

fn instance(fmu: &Fmu, name: &str) -> Fmi1Instance {
    fmu.instantiate_fmi1(name, &InstanceOptions::default())
        .unwrap()
}

/// Runs Dahlquist (`der(x) = -k x`, x(0) = 1) from 0 to `steps * h` with `k` set before
/// initialization, and returns x at every communication point.
fn dahlquist_run(fmu: &Fmu, slave: &mut dyn Slave, k: f64, h: f64, steps: u32) -> Vec<f64> {
    let [x, k_vr] = ["x", "k"].map(|name| fmu.value_reference(name).unwrap());
    let stop = f64::from(steps) * h;
    slave.setup_experiment(None, 0.0, Some(stop)).unwrap();
    slave.set_real(&[k_vr], &[k]).unwrap();
    slave.enter_initialization_mode().unwrap();
    slave.exit_initialization_mode().unwrap();
    let mut xs = Vec::new();
    let mut value = [0.0];
    for n in 0..steps {
        slave.get_real(&[x], &mut value).unwrap();
        xs.push(value[0]);
        let outcome = slave.do_step(f64::from(n) * h, h).unwrap();
        assert_eq!(outcome, StepOutcome::Complete);
    }
    slave.get_real(&[x], &mut value).unwrap();
    xs.push(value[0]);
    slave.terminate().unwrap();
    xs
}

#[test]
fn dahlquist_follows_its_euler_recurrence_and_exp_minus_k_t() {
    let Some(path) = corpus("cs/Dahlquist.fmu") else {
        return;
    };
    let fmu = Fmu::load(&path).unwrap();
    assert_eq!(fmu.fmi_version(), "1.0");
    assert_eq!(fmu.model_identifier(), "Dahlquist");
    let info = fmu.variable_info("k").unwrap();
    assert_eq!(info.causality, Causality::Parameter);
    assert_eq!(fmu.variable_info("x").unwrap().causality, Causality::Output);

    // k other than its start value 1, set as a master sets parameters, before
    // fmiInitializeSlave (that the order is so, master/cli/tests/fmi1_calls.rs checks with a
    // slave that refuses anything else; the Reference FMUs take parameters at any time).
    let (k, h, steps) = (0.5, 0.1, 100);
    let mut slave = instance(&fmu, "dahlquist");
    let xs = dahlquist_run(&fmu, &mut slave, k, h, steps);

    // The FMU integrates with forward Euler at its fixed solver step of 0.1 s, one solver
    // step per communication step here: x_{n+1} = x_n + h (-k x_n), in the FMU's own
    // floating-point order, so the values are those bit for bit.
    let mut expected = 1.0_f64;
    for (n, x) in xs.iter().enumerate() {
        assert_eq!(
            x.to_bits(),
            expected.to_bits(),
            "x at step {n}: {x} vs {expected}"
        );
        expected += h * (-k * expected);
    }
    // And the recurrence is within Euler's global error of exp(-k t): with 0 < kh < 1,
    // 0 <= e^{-kh} - (1 - kh) <= (kh)^2 / 2, and |a^n - b^n| <= n |a - b| for a, b in
    // [0, 1], so 0 <= e^{-k t_n} - x_n <= n (kh)^2 / 2 (plus rounding, 1e-15 here).
    for (n, x) in xs.iter().enumerate() {
        let t = n as f64 * h;
        let gap = (-k * t).exp() - x;
        let bound = n as f64 * (k * h).powi(2) / 2.0;
        assert!(
            (-1e-15..=bound + 1e-15).contains(&gap),
            "t = {t}: exp(-k t) - x = {gap}, outside [0, {bound}]"
        );
    }
    // Not a vacuous bound: Euler lags the exponential by a visible amount.
    let last = (-k * f64::from(steps) * h).exp() - xs[steps as usize];
    assert!(last > 1e-4, "{last}");
}

#[test]
fn a_reset_instance_runs_the_same_run_again() {
    let Some(path) = corpus("cs/Dahlquist.fmu") else {
        return;
    };
    let fmu = Fmu::load(&path).unwrap();
    let mut slave = instance(&fmu, "again");
    let first = dahlquist_run(&fmu, &mut slave, 2.0, 0.1, 30);
    slave.reset().unwrap();
    let second = dahlquist_run(&fmu, &mut slave, 2.0, 0.1, 30);
    assert_eq!(first, second);
}

#[test]
fn a_refused_step_is_the_steps_error_with_the_fmus_reason() {
    let Some(path) = corpus("cs/Dahlquist.fmu") else {
        return;
    };
    let fmu = Fmu::load(&path).unwrap();
    let mut slave = instance(&fmu, "refused");
    slave.setup_experiment(None, 0.0, Some(1.0)).unwrap();
    slave.enter_initialization_mode().unwrap();
    slave.exit_initialization_mode().unwrap();
    // A communication point the slave is not at: the Reference FMUs refuse it.
    let error = slave.do_step(0.5, 0.1).unwrap_err();
    assert_eq!(error.call, "fmiDoStep");
    assert_eq!(error.status, "fmiError", "{error}");
    assert!(
        !error.message.is_empty(),
        "the FMU's reason is quoted: {error}"
    );
}

#[test]
fn lengths_are_checked_before_the_fmu_sees_a_pointer() {
    let Some(path) = corpus("cs/Dahlquist.fmu") else {
        return;
    };
    let fmu = Fmu::load(&path).unwrap();
    let mut slave = instance(&fmu, "lengths");
    let error = slave.set_real(&[1, 3], &[1.0]).unwrap_err();
    assert_eq!(error.status, "a length mismatch");
    assert_eq!(error.call, "fmiSetReal");
}

#[test]
fn stair_goes_on_past_its_last_stair_and_its_message_reaches_the_instance() {
    let Some(path) = corpus("cs/Stair.fmu") else {
        return;
    };
    let fmu = Fmu::load(&path).unwrap();
    let counter = fmu.value_reference("counter").unwrap();
    let mut slave = instance(&fmu, "stair");
    slave.setup_experiment(None, 0.0, Some(10.0)).unwrap();
    slave.enter_initialization_mode().unwrap();
    slave.exit_initialization_mode().unwrap();
    let h = 0.2;
    let mut value = [0];
    for n in 0..50 {
        // FMI 1.0 Co-Simulation has no way for Stair to end the run at 9 s, as its FMI 2.0
        // version does: it steps on.
        assert_eq!(
            slave.do_step(f64::from(n) * h, h).unwrap(),
            StepOutcome::Complete
        );
    }
    slave.get_integer(&[counter], &mut value).unwrap();
    assert_eq!(value[0], 11);
    let messages = slave.log().messages();
    assert!(
        messages
            .iter()
            .any(|m| m.instance == "stair" && m.message.contains("cannot be incremented")),
        "{messages:?}"
    );
}

#[test]
fn every_fmu_loads_through_the_interface_its_description_names_and_the_other_is_refused() {
    let Some(cs) = corpus("cs") else {
        return;
    };
    for model in [
        "BouncingBall",
        "Dahlquist",
        "Feedthrough",
        "Resource",
        "Stair",
        "VanDerPol",
    ] {
        let fmu = Fmu::load(&cs.join(format!("{model}.fmu"))).unwrap();
        assert_eq!(fmu.fmi_version(), "1.0", "{model}");
        assert!(fmu.description().co_simulation().is_some(), "{model}");
        assert_eq!(fmu.interface(), Interface::CoSimulation, "{model}");
    }
    let Some(me) = corpus("me/Dahlquist.fmu") else {
        return;
    };
    let fmu = Fmu::load(&me).unwrap();
    assert_eq!(fmu.interface(), Interface::ModelExchange);
    assert!(fmu.description().co_simulation().is_none());
    assert_eq!(
        fmu.description()
            .model_exchange()
            .map(|me| me.model_identifier.as_str()),
        Some("Dahlquist")
    );
    let refused = |path: &Path, interface| {
        let options = LoadOptions {
            lenient: false,
            interface: Some(interface),
        };
        Fmu::load_with(path, options).unwrap_err().to_string()
    };
    let error = refused(&me, Interface::CoSimulation);
    assert!(
        error.ends_with("so it does not support Co-Simulation"),
        "{error}"
    );
    assert!(error.contains("Dahlquist.fmu"), "{error}");
    assert_eq!(error.lines().count(), 1, "{error}");
    let error = refused(&cs.join("Dahlquist.fmu"), Interface::ModelExchange);
    assert!(
        error.ends_with("so it does not support Model Exchange"),
        "{error}"
    );
    assert_eq!(error.lines().count(), 1, "{error}");
}
