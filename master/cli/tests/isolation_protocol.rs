//! What an isolated slave ([`master::isolation::RemoteSlave`]) carries to its child besides
//! the plain calls, with the real FMUs of `ArmControl.ssp`:
//!
//! - input derivatives: a run with extrapolation of order 1 is, isolated, the in-process
//!   run bit for bit (and differs from the run without, so the derivatives did cross);
//! - saving and restoring the FMU state: save, step, restore, step gives the outputs of
//!   one step bit for bit, a restore returns to the state saved last, not an earlier one;
//! - resetting: a reset system runs again as it ran first, bit for bit.
//!
//! `ArmControl.ssp` is built by `cargo xtask fmus`; without it these tests fail and say so.

// Helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

#[path = "../../tests/common/mod.rs"]
mod common;

use std::path::Path;
use std::time::Duration;

use master::algorithm::{run_with, Algorithm, Experiment, Observer, Plan, RunOptions, Values};
use master::importer::InstanceOptions;
use master::session::LoadedSystem;
use master::slave::Slave;
use master::system::Causality;

fn host() -> &'static Path {
    Path::new(env!("CARGO_BIN_EXE_cosim"))
}

const TIMEOUT: Duration = Duration::from_secs(30);

/// Every value of every row, as bits.
#[derive(Default)]
struct Rows(Vec<(u64, Vec<u64>)>);

impl Observer for Rows {
    fn record(&mut self, time: f64, values: &Values) -> std::io::Result<()> {
        let mut row: Vec<u64> = values.real.iter().map(|v| v.to_bits()).collect();
        row.extend(values.integer.iter().map(|&v| v as u32 as u64));
        row.extend(values.boolean.iter().map(|&v| u64::from(v)));
        self.0.push((time.to_bits(), row));
        Ok(())
    }
}

fn run(loaded: &LoadedSystem, slaves: &mut [Box<dyn Slave>], order: u8) -> Rows {
    let mut plan = Plan::new(&loaded.system);
    plan.set_extrapolation(order);
    let options = RunOptions {
        algorithm: Algorithm::GaussSeidel,
        ..RunOptions::default()
    };
    let experiment = Experiment {
        start: 0.0,
        stop: 1.0,
        step: 1e-3,
    };
    let mut rows = Rows::default();
    run_with(
        &loaded.system,
        slaves,
        &mut plan,
        &experiment,
        &options,
        &mut rows,
    )
    .unwrap();
    rows
}

#[test]
fn isolated_extrapolation_1_is_the_in_process_run_bit_for_bit() {
    let loaded = LoadedSystem::open(&common::arm_control_ssp(), Some("fig5"), &[]).unwrap();
    let options = InstanceOptions::default();
    let mut isolated = loaded
        .instantiate_isolated(host(), &options, TIMEOUT)
        .unwrap();
    let plant = loaded
        .system
        .components
        .iter()
        .position(|c| c.name == "plant")
        .unwrap();
    // The capability crossed with the child's first answer; the controller has none.
    assert!(isolated[plant].can_interpolate_inputs());
    assert!(!isolated[1 - plant].can_interpolate_inputs());

    let in_process = run(&loaded, &mut loaded.instantiate(&options).unwrap(), 1);
    let held = run(&loaded, &mut loaded.instantiate(&options).unwrap(), 0);
    assert_ne!(
        in_process.0, held.0,
        "order 1 must change the run for this test to see the derivatives cross"
    );
    let remote = run(&loaded, &mut isolated, 1);
    assert_eq!(in_process.0.len(), 1001);
    assert!(
        remote.0 == in_process.0,
        "the isolated run with --extrapolation 1 differs from the in-process one"
    );
}

#[test]
fn a_reset_isolated_system_runs_again_as_it_ran_first() {
    let loaded = LoadedSystem::open(&common::arm_control_ssp(), Some("fig5"), &[]).unwrap();
    let mut isolated = loaded
        .instantiate_isolated(host(), &InstanceOptions::default(), TIMEOUT)
        .unwrap();
    let first = run(&loaded, &mut isolated, 1);
    for slave in &mut isolated {
        slave.reset().unwrap();
    }
    let again = run(&loaded, &mut isolated, 1);
    assert_eq!(again.0.len(), 1001);
    assert!(
        again.0 == first.0,
        "the run after the reset differs from the first"
    );
}

/// The plant, isolated, initialized, with torques on its inputs; its output references.
fn isolated_plant() -> (Box<dyn Slave>, Vec<u32>) {
    let loaded = LoadedSystem::open(&common::arm_control_ssp(), None, &[]).unwrap();
    let plant = loaded
        .system
        .components
        .iter()
        .position(|c| c.name == "plant")
        .unwrap();
    let model = &loaded.system.components[plant].model;
    let vr = |name: &str| {
        model
            .variables
            .iter()
            .find(|v| v.name == name)
            .unwrap()
            .value_reference
    };
    let outputs: Vec<u32> = model
        .variables
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .map(|v| v.value_reference)
        .collect();
    assert!(outputs.len() >= 6, "{outputs:?}");
    let mut slaves = loaded
        .instantiate_isolated(host(), &InstanceOptions::default(), TIMEOUT)
        .unwrap();
    let mut slave = slaves.swap_remove(plant);
    slave.setup_experiment(None, 0.0, None).unwrap();
    slave.enter_initialization_mode().unwrap();
    slave.exit_initialization_mode().unwrap();
    slave
        .set_real(&[vr("tau1"), vr("tau2")], &[3.5, -1.25])
        .unwrap();
    (slave, outputs)
}

fn outputs(slave: &mut dyn Slave, vrs: &[u32]) -> Vec<u64> {
    let mut values = vec![0.0; vrs.len()];
    slave.get_real(vrs, &mut values).unwrap();
    values.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn save_step_restore_step_is_one_step_bit_for_bit() {
    const H: f64 = 0.01;
    let (mut plant, vrs) = isolated_plant();
    assert!(plant.can_save_state());
    let before = outputs(&mut *plant, &vrs);
    plant.save_state().unwrap();
    plant.do_step(0.0, H).unwrap();
    let once = outputs(&mut *plant, &vrs);
    assert_ne!(
        once, before,
        "a step must move the arm for this test to mean anything"
    );

    plant.restore_state().unwrap();
    assert_eq!(
        outputs(&mut *plant, &vrs),
        before,
        "restored to the saved state"
    );
    plant.do_step(0.0, H).unwrap();
    assert_eq!(
        outputs(&mut *plant, &vrs),
        once,
        "the step again, bit for bit"
    );

    // A second save replaces the first: a restore now returns to t = H, not to 0.
    plant.save_state().unwrap();
    plant.do_step(H, H).unwrap();
    let twice = outputs(&mut *plant, &vrs);
    plant.restore_state().unwrap();
    assert_eq!(outputs(&mut *plant, &vrs), once);
    plant.do_step(H, H).unwrap();
    assert_eq!(outputs(&mut *plant, &vrs), twice);
}

#[test]
fn saving_and_restoring_go_with_the_sets_held_back() {
    // As the algorithm runs an isolated slave: sets held back and sent with the next
    // call, steps sent ahead. The set before a save is in the saved state; the one after
    // it is undone by the restore.
    const H: f64 = 0.01;
    let (mut plant, vrs) = isolated_plant();
    let (tau1, tau2) = {
        let loaded = LoadedSystem::open(&common::arm_control_ssp(), None, &[]).unwrap();
        let model = &loaded
            .system
            .components
            .iter()
            .find(|c| c.name == "plant")
            .unwrap()
            .model;
        let vr = |n: &str| {
            model
                .variables
                .iter()
                .find(|v| v.name == n)
                .unwrap()
                .value_reference
        };
        (vr("tau1"), vr("tau2"))
    };
    assert!(plant.hold_sets(true));
    plant.set_real(&[tau1, tau2], &[-2.0, 4.0]).unwrap();
    plant.save_state().unwrap();
    plant.start_step(0.0, H);
    plant.flush().unwrap();
    plant.do_step(0.0, H).unwrap();
    let saved_inputs = outputs(&mut *plant, &vrs);

    plant.set_real(&[tau1, tau2], &[9.0, 9.0]).unwrap();
    plant.restore_state().unwrap();
    plant.start_step(0.0, H);
    plant.do_step(0.0, H).unwrap();
    assert_eq!(
        outputs(&mut *plant, &vrs),
        saved_inputs,
        "the restore undoes the set made after the save"
    );
    plant.hold_sets(false);
}

#[test]
fn frames_larger_than_the_shared_rings_cross_whole() {
    // A set and a read of 40000 values each take several turns of the rings (64 KiB each
    // way): the master writes the request in parts while it takes the answers, the child
    // writes its answer in parts while the master takes them.
    const N: usize = 40_000;
    let (mut plant, vrs) = isolated_plant();
    let tau1 = {
        let loaded = LoadedSystem::open(&common::arm_control_ssp(), None, &[]).unwrap();
        let model = &loaded
            .system
            .components
            .iter()
            .find(|c| c.name == "plant")
            .unwrap()
            .model;
        model
            .variables
            .iter()
            .find(|v| v.name == "tau1")
            .unwrap()
            .value_reference
    };
    // The last of the values set to the same input is the one it keeps.
    let values: Vec<f64> = (0..N).map(|i| i as f64 * 1e-4).collect();
    plant.set_real(&vec![tau1; N], &values).unwrap();
    let mut back = vec![0.0; N];
    plant.get_real(&vec![tau1; N], &mut back).unwrap();
    assert!(back.iter().all(|&v| v == values[N - 1]), "{:?}", &back[..3]);
    // Many outputs, read many times over: the same values as one read each.
    let wide: Vec<u32> = vrs.iter().copied().cycle().take(N).collect();
    let mut many = vec![0.0; N];
    plant.get_real(&wide, &mut many).unwrap();
    let once = outputs(&mut *plant, &vrs);
    for (i, v) in many.iter().enumerate() {
        assert_eq!(v.to_bits(), once[i % vrs.len()], "value {i}");
    }
    // And the slave still steps afterwards.
    plant.do_step(0.0, 0.01).unwrap();
}
