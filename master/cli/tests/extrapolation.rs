//! Input extrapolation (`--extrapolation`, [`Plan::set_extrapolation`]) with the real FMUs of
//! `ArmControl.ssp`: the plant declares canInterpolateInputs, the controller does not.
//!
//! - Order 0 is today's run bit for bit, from the library and from the command line.
//! - The coupling error against a fine-step reference falls with the step at the order the
//!   extrapolation gives, fitted over four steps.
//! - The step loop still allocates nothing.
//!
//! `ArmControl.ssp` is built by `cargo xtask fmus`; without it these tests fail and say so.

// Helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

#[path = "../../tests/common/mod.rs"]
mod common;

use std::alloc::{GlobalAlloc, Layout, System as SystemAllocator};
use std::cell::Cell;
use std::path::PathBuf;
use std::process::Command;

use master::algorithm::{run_with, Algorithm, Experiment, Observer, Plan, RunOptions, Values};
use master::importer::InstanceOptions;
use master::session::LoadedSystem;
use master::system::parse_param_argument;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn bump() {
    let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
}

// SAFETY: forwards every call to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        SystemAllocator.alloc(layout)
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        bump();
        SystemAllocator.alloc_zeroed(layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        SystemAllocator.realloc(ptr, layout, new_size)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        SystemAllocator.dealloc(ptr, layout)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

/// fig5, with the extra parameters `params` (`instance.name=value`).
fn open(params: &[&str]) -> LoadedSystem {
    let params: Vec<_> = params
        .iter()
        .map(|p| parse_param_argument(p).unwrap())
        .collect();
    LoadedSystem::open(&common::arm_control_ssp(), Some("fig5"), &params).unwrap()
}

/// Keeps `(time, q1, q2)` of each row, into a buffer sized before the run.
struct Angles {
    slots: [usize; 2],
    rows: Vec<[f64; 3]>,
}

impl Observer for Angles {
    fn record(&mut self, time: f64, values: &Values) -> std::io::Result<()> {
        if self.rows.len() < self.rows.capacity() {
            let [a, b] = self.slots.map(|s| values.real[s]);
            self.rows.push([time, a, b]);
        }
        Ok(())
    }
}

/// Runs `loaded` to `stop` at step `h` with extrapolation `order`, a row every `every`
/// steps; returns the rows and the allocations the run made.
fn run(loaded: &LoadedSystem, order: u8, h: f64, stop: f64, every: u64) -> (Vec<[f64; 3]>, u64) {
    let system = &loaded.system;
    let mut plan = Plan::new(system);
    plan.set_extrapolation(order);
    let slot = |name: &str| {
        plan.outputs()
            .into_iter()
            .find(|(r, _)| {
                system.components[r.component].name == "plant" && system.variable(*r).name == name
            })
            .map(|(_, s)| s.index)
            .unwrap()
    };
    let steps = (stop / h).round() as usize;
    let mut angles = Angles {
        slots: [slot("q1"), slot("q2")],
        rows: Vec::with_capacity(steps / every as usize + 2),
    };
    let mut slaves = loaded.instantiate(&InstanceOptions::default()).unwrap();
    let options = RunOptions {
        algorithm: Algorithm::GaussSeidel,
        output_every: every,
        ..RunOptions::default()
    };
    let experiment = Experiment {
        start: 0.0,
        stop,
        step: h,
    };
    let before = allocations();
    run_with(
        system,
        &mut slaves,
        &mut plan,
        &experiment,
        &options,
        &mut angles,
    )
    .unwrap();
    let made = allocations() - before;
    (angles.rows, made)
}

/// The largest |q error| over the rows of `run` that the reference has at the same time.
fn max_error(run: &[[f64; 3]], reference: &[[f64; 3]]) -> f64 {
    let mut worst: f64 = 0.0;
    let mut matched = 0;
    for row in run {
        let Some(r) = reference.iter().find(|r| (r[0] - row[0]).abs() < 1e-9) else {
            continue;
        };
        matched += 1;
        worst = worst.max((row[1] - r[1]).abs()).max((row[2] - r[2]).abs());
    }
    assert!(matched >= 50, "only {matched} rows in common");
    worst
}

/// Least-squares slope of log(error) against log(h).
fn fitted_order(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (xs, ys): (Vec<f64>, Vec<f64>) = points.iter().map(|(h, e)| (h.ln(), e.ln())).unzip();
    let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx) * (x - mx)).sum();
    sxy / sxx
}

#[test]
fn order_0_is_the_run_without_extrapolation_bit_for_bit() {
    // From the library: a plan without set_extrapolation against one with order 0.
    let loaded = open(&[]);
    let (held, _) = run(&loaded, 0, 1e-3, 2.0, 1);
    let system = &loaded.system;
    let mut plan = Plan::new(system);
    let slot = |name: &str| {
        plan.outputs()
            .into_iter()
            .find(|(r, _)| {
                system.components[r.component].name == "plant" && system.variable(*r).name == name
            })
            .map(|(_, s)| s.index)
            .unwrap()
    };
    let mut plain = Angles {
        slots: [slot("q1"), slot("q2")],
        rows: Vec::with_capacity(2002),
    };
    let mut slaves = loaded.instantiate(&InstanceOptions::default()).unwrap();
    let experiment = Experiment {
        start: 0.0,
        stop: 2.0,
        step: 1e-3,
    };
    run_with(
        system,
        &mut slaves,
        &mut plan,
        &experiment,
        &RunOptions::default(),
        &mut plain,
    )
    .unwrap();
    let bits =
        |rows: &[[f64; 3]]| -> Vec<[u64; 3]> { rows.iter().map(|r| r.map(f64::to_bits)).collect() };
    assert_eq!(bits(&held), bits(&plain.rows));
    // And linear extrapolation does change the result (the plant does interpolate).
    let (linear, _) = run(&loaded, 1, 1e-3, 2.0, 1);
    assert_ne!(bits(&held), bits(&linear));
}

#[test]
fn the_command_line_flag_0_writes_the_same_file_and_bad_values_are_one_line() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("extrapolation-cli");
    std::fs::create_dir_all(&dir).unwrap();
    let cosim = env!("CARGO_BIN_EXE_cosim");
    let ssp = common::arm_control_ssp();
    let run = |extra: &[&str], out: &str| {
        let out = dir.join(out);
        let _ = std::fs::remove_file(&out);
        let status = Command::new(cosim)
            .arg("run")
            .arg(&ssp)
            .args(["--parameter-set", "fig5", "--stop", "1", "--out"])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        assert!(status.status.success(), "{status:?}");
        std::fs::read(&out).unwrap()
    };
    let plain = run(&[], "plain.csv");
    let zero = run(&["--extrapolation", "0"], "zero.csv");
    assert!(plain.len() > 1000);
    assert!(plain == zero, "--extrapolation 0 changed the results");
    let two = run(&["--extrapolation", "2"], "two.csv");
    assert!(plain != two);

    for (args, says) in [
        (
            &["--extrapolation", "3"][..],
            "must be 0 (hold), 1 (linear) or 2 (quadratic)",
        ),
        (
            &["--extrapolation", "x"][..],
            "must be 0 (hold), 1 (linear) or 2 (quadratic)",
        ),
        (
            &["--extrapolation", "1", "--compat", "fmpy"][..],
            "--extrapolation 1 is not available with --compat",
        ),
    ] {
        let out = dir.join("bad.csv");
        let _ = std::fs::remove_file(&out);
        let result = Command::new(cosim)
            .arg("run")
            .arg(&ssp)
            .arg("--out")
            .arg(&out)
            .args(args)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert!(!result.status.success(), "{args:?}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{args:?}: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
        assert!(!out.exists(), "{args:?} wrote a result");
    }
}

#[test]
fn the_coupling_error_falls_at_the_order_of_the_extrapolation() {
    // fig5 with the disturbance estimator off (lambda = 0): the controller is then a static
    // law of the plant's state at the communication point, so the only error of a step
    // besides the plant's (~1e-11 rad) is the coupling's. (With the estimator on, its own
    // forward Euler over each step is first order whatever the inputs, measured 1.02 / 1.00 /
    // 0.98 for the three orders.)
    //
    // Reference: quadratic extrapolation at 10 us; the same at 20 us differs from it by 8e-8
    // rad (measured), so at second order it is within ~3e-8 of the limit, 500 times below
    // the smallest error fitted here (1.2e-5).
    //
    // Measured errors (4, 2, 1, 0.5 ms) and least-squares slopes:
    //   hold       1.5e-2  7.4e-3  3.7e-3  1.8e-3   1.01
    //   linear     8.9e-4  2.1e-4  5.1e-5  1.2e-5   2.05
    //   quadratic  4.0e-3  9.9e-4  2.5e-4  6.1e-5   2.01
    // Quadratic is second order too, not third: the first step can only hold (no past
    // value yet) and its local error in dq, h^2/2 M^-1 dtau/dt at the start (where the
    // torque changes fastest), is second order in the result whatever follows; and it
    // is larger than linear's, its extrapolation overshooting more in the initial
    // transient. The windows below are +-0.15 around the measured slopes; the hold's and
    // linear's errors are also bounded in ratio (linear at least 20 times smaller at 1 ms,
    // measured 73).
    let loaded = open(&["controller.lambda=0"]);
    let stop = 2.0;
    let (reference, _) = run(&loaded, 2, 1e-5, stop, 2000);
    let steps: [f64; 4] = [4e-3, 2e-3, 1e-3, 5e-4];
    let mut errors = Vec::new();
    for order in 0..=2u8 {
        let points: Vec<(f64, f64)> = steps
            .iter()
            .map(|&h| {
                let every = (0.04 / h).round() as u64;
                let (rows, _) = run(&loaded, order, h, stop, every);
                (h, max_error(&rows, &reference))
            })
            .collect();
        errors.push(points);
    }
    let orders: Vec<f64> = errors.iter().map(|p| fitted_order(p)).collect();
    let table = format!("{errors:?} -> orders {orders:.3?}");
    assert!((0.86..1.16).contains(&orders[0]), "hold: {table}");
    assert!((1.90..2.20).contains(&orders[1]), "linear: {table}");
    assert!((1.86..2.16).contains(&orders[2]), "quadratic: {table}");
    assert!(errors[1][2].1 * 20.0 < errors[0][2].1, "{table}");
    assert!(errors[2][2].1 * 5.0 < errors[0][2].1, "{table}");
}

#[test]
fn extrapolating_allocates_nothing_per_step() {
    // A run of N and one of 2N steps allocate the same: the extra arrays are made before
    // the loop.
    let loaded = open(&[]);
    for order in [1, 2] {
        let (_, short) = run(&loaded, order, 1e-3, 1.0, 1);
        let (_, long) = run(&loaded, order, 1e-3, 2.0, 1);
        assert!(short > 0, "the counting allocator saw nothing");
        assert_eq!(short, long, "order {order}: the step loop allocates");
    }
}

#[test]
fn the_adaptive_step_allocates_nothing_per_step() {
    // Saving the states (overwritten in place), the double step and the rollback of a
    // rejected pair all reuse what the first point made: a run twice as long allocates
    // the same. The tolerance is tight enough for pairs to be rejected.
    use master::algorithm::adaptive::{run_adaptive, Settings};
    let loaded = open(&[]);
    let system = &loaded.system;
    let counted = |stop: f64| {
        let mut plan = Plan::new(system);
        plan.set_extrapolation(1);
        let mut angles = Angles {
            slots: [0, 1],
            rows: Vec::with_capacity(4096),
        };
        let grid = Experiment {
            start: 0.0,
            stop,
            step: 1e-2,
        };
        let settings = Settings::new(1e-8, None, 1e-2, None, None, &grid).unwrap();
        let mut slaves = loaded.instantiate(&InstanceOptions::default()).unwrap();
        let before = allocations();
        let (_, stats) = run_adaptive(
            system,
            &mut slaves,
            &mut plan,
            &grid,
            &RunOptions::default(),
            settings.tolerances,
            &mut settings.control(),
            &mut angles,
        )
        .unwrap();
        (allocations() - before, stats)
    };
    let (short, short_stats) = counted(0.5);
    let (long, long_stats) = counted(1.0);
    assert!(short_stats.rejected > 0, "{short_stats:?}");
    assert!(long_stats.steps > short_stats.steps, "{long_stats:?}");
    assert!(short > 0, "the counting allocator saw nothing");
    assert_eq!(short, long, "the adaptive loop allocates");
}

#[test]
fn the_plant_fmu_takes_input_derivatives_through_the_c_boundary() {
    // The importer's fmi2SetRealInputDerivatives against the plant's export layer: orders
    // 1 and 2 of an input are taken and change the step (zero ones do not); an output, an
    // unknown value reference or an order outside 1..=2 is refused with the reason.
    use master::importer::Fmu;
    use master::slave::Slave;
    let dir = common::arm_control_ssp().parent().unwrap().to_path_buf();
    let fmu = Fmu::load(&dir.join("TwoLinkArm.fmu")).unwrap();
    let step = |derivatives: &[(u32, i32, f64)]| {
        let mut plant: Box<dyn Slave> = Box::new(
            fmu.instantiate("plant", &InstanceOptions::default())
                .unwrap(),
        );
        assert!(plant.can_interpolate_inputs());
        plant.setup_experiment(None, 0.0, Some(1.0)).unwrap();
        plant.enter_initialization_mode().unwrap();
        plant.exit_initialization_mode().unwrap();
        plant.set_real(&[0, 1], &[5.0, -2.0]).unwrap();
        let (vrs, rest): (Vec<u32>, Vec<(i32, f64)>) =
            derivatives.iter().map(|&(v, o, d)| (v, (o, d))).unzip();
        let (orders, values): (Vec<i32>, Vec<f64>) = rest.into_iter().unzip();
        let set = plant.set_real_input_derivatives(&vrs, &orders, &values);
        plant.do_step(0.0, 0.01).unwrap();
        let mut q = [0.0; 4];
        plant.get_real(&[10, 11, 12, 13], &mut q).unwrap();
        (set, q.map(f64::to_bits))
    };
    let (ok, held) = step(&[]);
    ok.unwrap();
    let (ok, zero) = step(&[(0, 1, 0.0), (1, 2, 0.0)]);
    ok.unwrap();
    assert_eq!(held, zero);
    let (ok, ramp) = step(&[(0, 1, 300.0), (1, 2, -900.0)]);
    ok.unwrap();
    assert_ne!(held, ramp);
    for (bad, says) in [
        ((10, 1, 1.0), "q1 (value reference 10) is not an input"),
        ((99, 1, 1.0), "unknown value reference 99"),
        (
            (0, 3, 1.0),
            "order 3 for tau1: TwoLinkArm takes input derivatives of order 1 to 2",
        ),
        ((0, 0, 1.0), "order 0 for tau1"),
    ] {
        // The bad entry after a good one: the whole call is refused.
        let mut plant: Box<dyn Slave> = Box::new(
            fmu.instantiate("plant", &InstanceOptions::default())
                .unwrap(),
        );
        plant.setup_experiment(None, 0.0, Some(1.0)).unwrap();
        plant.enter_initialization_mode().unwrap();
        plant.exit_initialization_mode().unwrap();
        let err = plant
            .set_real_input_derivatives(&[1, bad.0], &[1, bad.1], &[50.0, bad.2])
            .unwrap_err();
        assert!(err.to_string().contains(says), "{bad:?}: {err}");
    }
}

/// `cosim sweep --extrapolation` runs each run as `cosim run` with the same flag does: the
/// peak |dq1| the sweep reports for fig5 is the largest |dq1| of the run's CSV, bit for
/// bit, and it differs from the held run's.
#[test]
fn the_sweep_takes_the_flag_as_the_run_does() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("extrapolation-sweep");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let cosim = env!("CARGO_BIN_EXE_cosim");
    let ssp = common::arm_control_ssp();
    let common = ["--parameter-set", "fig5", "--stop", "2", "--step", "4e-3"];
    let run_peak = |order: &str| -> f64 {
        let out = dir.join(format!("run{order}.csv"));
        let result = Command::new(cosim)
            .arg("run")
            .arg(&ssp)
            .args(common)
            .args(["--param", "controller.lambda=0", "--extrapolation", order])
            .args(["--variables", "plant.dq1", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(result.status.success(), "{result:?}");
        let text = std::fs::read_to_string(&out).unwrap();
        text.lines()
            .skip(1)
            .map(|l| l.split(',').nth(1).unwrap().parse::<f64>().unwrap().abs())
            .fold(0.0, f64::max)
    };
    let sweep_peak = |order: &str| -> f64 {
        let out = dir.join(format!("sweep{order}.csv"));
        let result = Command::new(cosim)
            .arg("sweep")
            .arg(&ssp)
            .args(common)
            .args(["--grid", "controller.lambda=0:0:1", "--torque", "plant.dq1"])
            .args(["--error", "plant.q2", "--threads", "1", "--quiet"])
            .args(["--extrapolation", order, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(result.status.success(), "{result:?}");
        let text = std::fs::read_to_string(&out).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let at = header
            .iter()
            .position(|h| *h == "plant.dq1.peak_abs")
            .unwrap();
        lines
            .next()
            .unwrap()
            .split(',')
            .nth(at)
            .unwrap()
            .parse()
            .unwrap()
    };
    let (held, linear) = (sweep_peak("0"), sweep_peak("1"));
    assert_eq!(held.to_bits(), run_peak("0").to_bits());
    assert_eq!(linear.to_bits(), run_peak("1").to_bits());
    assert_ne!(held, linear, "the flag changed nothing");
    let bad = Command::new(cosim)
        .arg("sweep")
        .arg(&ssp)
        .args([
            "--grid",
            "controller.lambda=0:0:1",
            "--extrapolation",
            "3",
            "--out",
        ])
        .arg(dir.join("bad.csv"))
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(
        stderr.contains("must be 0 (hold), 1 (linear) or 2 (quadratic)"),
        "{stderr}"
    );
    assert!(!dir.join("bad.csv").exists());
}
