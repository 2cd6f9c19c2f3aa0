//! Helpers for the tests under `tests/tests/`: finding the packaged FMUs, driving an instance
//! through a run, and comparing runs bit for bit.

pub mod behaviour;
pub mod call_fuzz;
pub mod fmi3_host;
pub mod fmi3_model;
pub mod fmi_model;
pub mod me_host;
pub mod me_model;
pub mod mutate;
pub mod reference;
pub mod rng;
pub mod systems;
pub mod version;

use std::path::PathBuf;

use master::importer::{Fmu, Instance, InstanceOptions};
use master::slave::{Slave, SlaveError};

/// Where `cargo xtask fmus` writes the packages (test-only FMUs under `test/`), or the
/// directory `COSIM_FMU_DIR` names (another build of them, as for the master's tests).
pub fn fmu_path(relative: &str) -> PathBuf {
    if let Some(dir) = std::env::var_os("COSIM_FMU_DIR") {
        return PathBuf::from(dir).join(relative);
    }
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(PathBuf::from)
        .unwrap_or_default();
    root.join("target").join("fmu").join(relative)
}

/// The path of a packaged FMU or system, failing loudly (never skipping) when it has not
/// been built.
pub fn packaged(relative: &str) -> PathBuf {
    let path = fmu_path(relative);
    assert!(
        path.exists(),
        "{} is missing: run `cargo xtask fmus` first (cargo xtask test does)",
        path.display()
    );
    path
}

/// Loads a packaged FMU, failing loudly (never skipping) when it has not been built.
pub fn load(relative: &str) -> Fmu {
    let path = packaged(relative);
    match Fmu::load(&path) {
        Ok(fmu) => fmu,
        Err(e) => panic!("cannot load {}: {e}", path.display()),
    }
}

/// A run of one FMU with constant inputs: which variables to set, which to record.
pub struct Scenario<'a> {
    pub parameters: &'a [(&'a str, f64)],
    pub inputs: &'a [(&'a str, f64)],
    pub outputs: &'a [&'a str],
    pub step: f64,
    pub steps: usize,
}

impl Scenario<'_> {
    pub fn vrs(&self, fmu: &Fmu, names: impl Iterator<Item = &'static str>) -> Vec<u32> {
        names.map(|n| vr(fmu, n)).collect()
    }
}

pub fn vr(fmu: &Fmu, name: &str) -> u32 {
    match fmu.value_reference(name) {
        Ok(v) => v,
        Err(e) => panic!("{e}"),
    }
}

pub fn instantiate(fmu: &Fmu, name: &str) -> Instance {
    match fmu.instantiate(name, &InstanceOptions::default()) {
        Ok(i) => i,
        Err(e) => panic!("cannot instantiate {name}: {e}"),
    }
}

/// Sets parameters, initializes at t = 0 and sets the inputs.
pub fn initialize(fmu: &Fmu, inst: &mut Instance, s: &Scenario) -> Result<(), SlaveError> {
    inst.setup_experiment(None, 0.0, None)?;
    for &(name, value) in s.parameters {
        inst.set_real(&[vr(fmu, name)], &[value])?;
    }
    inst.enter_initialization_mode()?;
    inst.exit_initialization_mode()?;
    for &(name, value) in s.inputs {
        inst.set_real(&[vr(fmu, name)], &[value])?;
    }
    Ok(())
}

/// Takes `steps` steps from `start_step` (t_k = k h), recording the outputs after each.
pub fn advance(
    fmu: &Fmu,
    inst: &mut Instance,
    s: &Scenario,
    start_step: usize,
    steps: usize,
) -> Result<Vec<Vec<u64>>, SlaveError> {
    let outputs: Vec<u32> = s.outputs.iter().map(|n| vr(fmu, n)).collect();
    let mut values = vec![0.0; outputs.len()];
    let mut rows = Vec::with_capacity(steps);
    for k in start_step..start_step + steps {
        inst.do_step(k as f64 * s.step, s.step)?;
        inst.get_real(&outputs, &mut values)?;
        rows.push(values.iter().map(|v| v.to_bits()).collect());
    }
    Ok(rows)
}

/// A complete run from initialization, outputs as bit patterns (for exact comparison).
pub fn run(fmu: &Fmu, inst: &mut Instance, s: &Scenario) -> Result<Vec<Vec<u64>>, SlaveError> {
    initialize(fmu, inst, s)?;
    advance(fmu, inst, s, 0, s.steps)
}
