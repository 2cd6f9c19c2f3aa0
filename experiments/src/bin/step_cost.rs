//! `step_cost fmus|fmus-xy|monolithic [STEPS] [FMU_DIR]`: the closed loop of a paper experiment
//! (fig6, Gauss-Seidel, h = 1 ms) for `STEPS` steps (10 000, the paper's 10 s, by default),
//! either through the two packaged FMI 2.0 FMUs or as the monolithic twin, so that an
//! instruction count of the one and of the other says what FMI costs per step on top of the
//! same physics (issue 26).
//!
//! Meant to be run under callgrind, whose instruction counts do not depend on the machine's
//! load, in a release build (`cargo build --release -p experiments --bin step_cost` after
//! `cargo xtask fmus`):
//!
//! ```text
//! valgrind --tool=callgrind --callgrind-out-file=fmus.out target/release/step_cost fmus
//! callgrind_annotate --inclusive=yes fmus.out | grep step_cost::
//! ```
//!
//! `fmus` makes, per step, the calls of a Gauss-Seidel exchange that records what the twin
//! records: the plant's q and dq read (`plant_outputs`), the controller's inputs set and its
//! tau, qd, err, s and tau_d_hat read (`controller_exchange`), the torque set and the plant's
//! step (`plant_step`), the controller's step (`controller_step`). Each of these functions'
//! inclusive count over the steps is what that FMU costs per step, the host's importer
//! included (its own functions, `<master::importer::instance::Instance as
//! master::slave::Slave>::*`, show how much of it is the host's). `fmus-xy` also reads the plant's x and y, as a host that records
//! every output does. `monolithic` runs `experiments::monolithic::simulate` for as many
//! steps: `step_cost::monolithic`'s inclusive count over the steps is the twin's per-step
//! cost. Either prints the final q1, which must agree bit for bit, and no timing.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use controller::{ControllerParameters, ParameterValue};
use experiments::monolithic::{simulate, Algorithm};
use master::importer::{Fmu, InstanceOptions};
use master::slave::{Slave, SlaveError};

const SET: &str = "fig6";
const STEP: f64 = 1e-3;

/// The FMU (which must outlive its instance) and an instance driven as cosim drives its
/// slaves, through the `Slave` trait.
fn instance(dir: &Path, file: &str, name: &str) -> Result<(Fmu, Box<dyn Slave>), String> {
    let path = dir.join(file);
    let fmu = Fmu::load(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut instance: Box<dyn Slave> = Box::new(
        fmu.instantiate(name, &InstanceOptions::default())
            .map_err(|e| e.to_string())?,
    );
    instance
        .setup_experiment(None, 0.0, None)
        .map_err(|e| e.to_string())?;
    Ok((fmu, instance))
}

fn vrs<const N: usize>(fmu: &Fmu, names: [&str; N]) -> Result<[u32; N], String> {
    let mut out = [0; N];
    for (o, name) in out.iter_mut().zip(names) {
        *o = fmu.value_reference(name).map_err(|e| e.to_string())?;
    }
    Ok(out)
}

/// The paper set's controller parameters, set as a host sets them from the SSP's values.
fn set_parameters(fmu: &Fmu, ctrl: &mut dyn Slave) -> Result<(), String> {
    let params = ControllerParameters::paper_set(SET).ok_or("no fig6 parameter set")?;
    for name in ControllerParameters::NAMES {
        let [r] = vrs(fmu, [name])?;
        match params.get(name) {
            Some(ParameterValue::Real(x)) => ctrl.set_real(&[r], &[x]),
            Some(ParameterValue::Integer(i)) => ctrl.set_integer(&[r], &[i]),
            None => return Err(format!("parameter {name} has no value")),
        }
        .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// The closed loop through both FMUs' C API: the final q1.
fn fmus(dir: &Path, steps: u64, with_xy: bool) -> Result<f64, String> {
    let (plant_fmu, mut plant) = instance(dir, "TwoLinkArm.fmu", "plant")?;
    let (ctrl_fmu, mut ctrl) = instance(dir, "BacksteppingSMC.fmu", "controller")?;
    set_parameters(&ctrl_fmu, ctrl.as_mut())?;
    let joints = ["q1", "q2", "dq1", "dq2"];
    let plant_out = vrs(&plant_fmu, ["q1", "q2", "dq1", "dq2", "x", "y"])?;
    let plant_out = if with_xy {
        &plant_out[..]
    } else {
        &plant_out[..4]
    };
    let plant_in = vrs(&plant_fmu, ["tau1", "tau2"])?;
    let ctrl_in = vrs(&ctrl_fmu, joints)?;
    let ctrl_out = vrs(
        &ctrl_fmu,
        [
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
        ],
    )?;
    for i in [&mut plant, &mut ctrl] {
        i.enter_initialization_mode().map_err(|e| e.to_string())?;
    }
    // Initial values propagated as cosim does: plant outputs -> controller inputs.
    let mut y = [0.0; 6];
    let mut u = [0.0; 10];
    plant
        .get_real(&plant_out[..4], &mut y[..4])
        .map_err(|e| e.to_string())?;
    ctrl.set_real(&ctrl_in, &y[..4])
        .map_err(|e| e.to_string())?;
    for i in [&mut plant, &mut ctrl] {
        i.exit_initialization_mode().map_err(|e| e.to_string())?;
    }
    fmu_loop(
        plant.as_mut(),
        ctrl.as_mut(),
        [plant_out, &plant_in, &ctrl_in, &ctrl_out],
        steps,
        (&mut y, &mut u),
    )
    .map_err(|e| e.to_string())?;
    plant
        .get_real(&plant_out[..1], &mut y[..1])
        .map_err(|e| e.to_string())?;
    Ok(y[0])
}

/// The measured loop. Each FMU's calls are made from functions of their own, kept out of
/// line, so that callgrind counts them apart by name (`plant_*`, `controller_*`): both
/// libraries export the same `fmi2*` names, which its annotation does not keep apart.
fn fmu_loop(
    plant: &mut dyn Slave,
    ctrl: &mut dyn Slave,
    [plant_out, plant_in, ctrl_in, ctrl_out]: [&[u32]; 4],
    steps: u64,
    (y, u): (&mut [f64; 6], &mut [f64; 10]),
) -> Result<(), SlaveError> {
    for k in 0..steps {
        // The master's grid: points counted from k, each step the difference of two.
        let t = k as f64 * STEP;
        let h = (k + 1) as f64 * STEP - t;
        plant_outputs(plant, plant_out, &mut y[..plant_out.len()])?;
        controller_exchange(ctrl, ctrl_in, &y[..4], ctrl_out, u)?;
        plant_step(plant, plant_in, &u[..2], t, h)?;
        controller_step(ctrl, t, h)?;
    }
    Ok(())
}

#[inline(never)]
fn plant_outputs(plant: &mut dyn Slave, vrs: &[u32], y: &mut [f64]) -> Result<(), SlaveError> {
    plant.get_real(vrs, y)
}

#[inline(never)]
fn controller_exchange(
    ctrl: &mut dyn Slave,
    inputs: &[u32],
    y: &[f64],
    outputs: &[u32],
    u: &mut [f64],
) -> Result<(), SlaveError> {
    ctrl.set_real(inputs, y)?;
    ctrl.get_real(outputs, u)
}

#[inline(never)]
fn plant_step(
    plant: &mut dyn Slave,
    inputs: &[u32],
    u: &[f64],
    t: f64,
    h: f64,
) -> Result<(), SlaveError> {
    plant.set_real(inputs, u)?;
    plant.do_step(t, h).map(|_outcome| ())
}

#[inline(never)]
fn controller_step(ctrl: &mut dyn Slave, t: f64, h: f64) -> Result<(), SlaveError> {
    ctrl.do_step(t, h).map(|_outcome| ())
}

/// The twin over the same steps: the final q1.
#[inline(never)]
fn monolithic(steps: u64) -> Result<f64, String> {
    let run = simulate(SET, Algorithm::GaussSeidel, STEP, steps as f64 * STEP)
        .map_err(|e| e.to_string())?;
    run.q.last().map(|q| q[0]).ok_or("no rows".to_string())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let default_dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/fmu");
    let steps = args.get(1).map_or(Ok(10_000), |s| s.parse::<u64>());
    let dir = args.get(2).map_or(default_dir, PathBuf::from);
    let result = match (args.first().map(String::as_str), steps) {
        (Some("fmus"), Ok(n)) => fmus(&dir, n, false),
        (Some("fmus-xy"), Ok(n)) => fmus(&dir, n, true),
        (Some("monolithic"), Ok(n)) => monolithic(n),
        _ => {
            eprintln!("usage: step_cost fmus|fmus-xy|monolithic [STEPS] [FMU_DIR]");
            return ExitCode::from(2);
        }
    };
    match result {
        Ok(q1) => {
            println!("final q1 = {q1:e} ({:#018x})", q1.to_bits());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("step_cost: {e}");
            ExitCode::FAILURE
        }
    }
}
