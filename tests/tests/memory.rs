//! Memory and threads: instantiate/free cycles do not leak (resident set size, measured in
//! a child process so that other tests' allocations do not count), and instances used from
//! eight threads at once give exactly the results of a sequential run. Valgrind's view of
//! the same lifecycle is `cargo xtask test`'s memcheck step.

use std::process::Command;

use fmu_tests::{instantiate, load, vr};
use master::importer::Fmu;
use master::slave::Slave;

#[test]
fn ten_thousand_instantiate_free_cycles_grow_rss_by_less_than_1_mb() {
    let out = Command::new(env!("CARGO_BIN_EXE_fmu_lifecycle"))
        .args(["2", "10000"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}\n{}",
        stdout,
        String::from_utf8_lossy(&out.stderr)
    );
    let growth: usize = stdout
        .split_whitespace()
        .nth(1)
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no rss_growth_bytes in {stdout:?}"));
    eprintln!("RSS growth over 10 000 cycles of each FMU: {growth} bytes");
    assert!(growth < 1 << 20, "RSS grew by {growth} bytes");
}

/// The paper's fig5 and fig6 controller settings (docs/paper-errata.md); the plant keeps its
/// defaults.
const FIG5: &[(&str, f64)] = &[
    ("a", 1.2),
    ("k1", 20.0),
    ("k2", 25.0),
    ("c1", 4.0),
    ("c2", 16.0),
    ("eps", 10.0),
    ("lambda", 80.0),
];
const FIG6: &[(&str, f64)] = &[
    ("a", 1.2),
    ("b", 0.8),
    ("eps1", 0.1),
    ("eps2", 0.1),
    ("k1", 20.0),
    ("k2", 25.0),
    ("c1", 3.0),
    ("c2", 13.0),
    ("d1", 3.0),
    ("d2", 13.0),
    ("delta", 1e-3),
    ("lambda", 80.0),
];
const STEPS: usize = 3000;
const H: f64 = 1e-3;

/// A closed loop (Gauss-Seidel, as the master's default): plant outputs to the controller,
/// its torques to the plant, then both step. Returns every exchanged value's bits.
fn closed_loop(plant_fmu: &Fmu, controller_fmu: &Fmu, fig6: bool) -> Vec<u64> {
    let mut plant = instantiate(plant_fmu, "plant");
    let mut controller = instantiate(controller_fmu, "controller");
    let (variant, gains) = if fig6 { (3, FIG6) } else { (2, FIG5) };
    let sensors: Vec<u32> = ["q1", "q2", "dq1", "dq2"]
        .iter()
        .map(|n| vr(plant_fmu, n))
        .collect();
    let measured: Vec<u32> = ["q1", "q2", "dq1", "dq2"]
        .iter()
        .map(|n| vr(controller_fmu, n))
        .collect();
    let torques: Vec<u32> = ["tau1", "tau2"]
        .iter()
        .map(|n| vr(controller_fmu, n))
        .collect();
    let applied: Vec<u32> = ["tau1", "tau2"].iter().map(|n| vr(plant_fmu, n)).collect();
    for inst in [&mut plant, &mut controller] {
        inst.setup_experiment(None, 0.0, None).unwrap();
    }
    controller
        .set_integer(&[vr(controller_fmu, "variant")], &[variant])
        .unwrap();
    for &(name, value) in gains {
        controller
            .set_real(&[vr(controller_fmu, name)], &[value])
            .unwrap();
    }
    plant.enter_initialization_mode().unwrap();
    controller.enter_initialization_mode().unwrap();
    let mut y = [0.0; 4];
    let mut u = [0.0; 2];
    plant.get_real(&sensors, &mut y).unwrap();
    controller.set_real(&measured, &y).unwrap();
    controller.get_real(&torques, &mut u).unwrap();
    plant.set_real(&applied, &u).unwrap();
    plant.exit_initialization_mode().unwrap();
    controller.exit_initialization_mode().unwrap();
    let mut bits = Vec::with_capacity(STEPS * 6);
    for k in 0..STEPS {
        let t = k as f64 * H;
        plant.get_real(&sensors, &mut y).unwrap();
        controller.set_real(&measured, &y).unwrap();
        controller.get_real(&torques, &mut u).unwrap();
        plant.set_real(&applied, &u).unwrap();
        bits.extend(y.iter().chain(&u).map(|v| v.to_bits()));
        plant.do_step(t, H).unwrap();
        controller.do_step(t, H).unwrap();
    }
    bits
}

#[test]
fn eight_threads_give_the_sequential_results_bit_for_bit() {
    let plant = load("TwoLinkArm.fmu");
    let controller = load("BacksteppingSMC.fmu");
    let sequential = [
        closed_loop(&plant, &controller, false),
        closed_loop(&plant, &controller, true),
    ];
    assert_ne!(
        sequential[0], sequential[1],
        "fig5 and fig6 must differ for the comparison to mean anything"
    );
    let parallel: Vec<Vec<u64>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..8)
            .map(|i| {
                let (plant, controller) = (&plant, &controller);
                scope.spawn(move || closed_loop(plant, controller, i % 2 == 1))
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (i, run) in parallel.iter().enumerate() {
        assert!(
            *run == sequential[i % 2],
            "thread {i} (fig{}) differs from the sequential run",
            5 + i % 2
        );
    }
}
