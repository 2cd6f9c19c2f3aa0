//! `fmi_call_cost [PLANT.so CONTROLLER.so]`: what the FMI 2.0 calls of one co-simulation step
//! cost, measured through the C ABI of the plant and controller binaries, against the same
//! models driven in process through the `Model` trait (no FMI at all).
//!
//! By default the binaries of a release build (`cargo build --release -p two-link-arm-fmu
//! -p backstepping-smc-fmu`), the ones `cargo xtask fmus` packages. Build this program with
//! `--release` too: `cargo run --release -p fmu-tests --bin fmi_call_cost`.
//!
//! Each step makes the six calls of a Gauss-Seidel exchange (plant outputs read, controller
//! inputs set, torque read, plant inputs set, both steps); the in-process floor makes the
//! same model calls in the same order, so the difference per step is what the export layer
//! costs. Then each call kind alone, repeated, so a change in one check shows in one line.
//! Timings only: this prints figures and never passes or fails on them.

use std::path::PathBuf;
use std::time::Instant;

use fmi2::abi::*;
use fmi2::export::{Model, Phase};
use fmu_tests::call_fuzz::fmi2::{calloc, cosim_fmi2_logger, free};
use libloading::Library;
use master::importer::LogSink;
use plant_fmu::fmu::TwoLinkArm;

type Controller = controller::fmu::BacksteppingSmc;

const STEP: f64 = 1e-3;
const STEPS: usize = 10_000;
const REPS: usize = 15;
const CALLS: usize = 1_000_000;

fn vr<M: Model>(name: &str) -> u32 {
    M::table()
        .variables
        .iter()
        .find(|v| v.name == name)
        .map(|v| v.value_reference)
        .unwrap_or_else(|| panic!("{} has no variable {name}", M::table().model_identifier))
}

struct Api {
    _lib: Library,
    instantiate: Fmi2InstantiateFn,
    free_instance: Fmi2FreeInstanceFn,
    setup_experiment: Fmi2SetupExperimentFn,
    enter_init: Fmi2ComponentFn,
    exit_init: Fmi2ComponentFn,
    get_real: Fmi2GetRealFn,
    set_real: Fmi2SetRealFn,
    do_step: Fmi2DoStepFn,
}

impl Api {
    fn load(path: &PathBuf) -> Api {
        // SAFETY: our own FMU binaries, whose symbols have exactly these types.
        unsafe {
            let lib = Library::new(path)
                .unwrap_or_else(|e| panic!("cannot load {}: {e}", path.display()));
            macro_rules! sym {
                ($name:literal) => {
                    *lib.get($name)
                        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
                };
            }
            Api {
                instantiate: sym!(b"fmi2Instantiate"),
                free_instance: sym!(b"fmi2FreeInstance"),
                setup_experiment: sym!(b"fmi2SetupExperiment"),
                enter_init: sym!(b"fmi2EnterInitializationMode"),
                exit_init: sym!(b"fmi2ExitInitializationMode"),
                get_real: sym!(b"fmi2GetReal"),
                set_real: sym!(b"fmi2SetReal"),
                do_step: sym!(b"fmi2DoStep"),
                _lib: lib,
            }
        }
    }

    fn instance<M: Model>(&self, name: &std::ffi::CStr) -> Fmi2Component {
        let guid = std::ffi::CString::new(M::table().guid()).unwrap();
        // FMI 2.0 requires the logger and the memory callbacks; the importer's logger takes a
        // `LogSink` as its environment. Leaked: the instances live until the program ends.
        let sink: &'static LogSink = Box::leak(Box::new(LogSink::new("fmi_call_cost", false)));
        let functions = Fmi2CallbackFunctions {
            logger: Some(cosim_fmi2_logger),
            allocate_memory: Some(calloc),
            free_memory: Some(free),
            step_finished: None,
            component_environment: std::ptr::from_ref(sink).cast_mut().cast(),
        };
        // SAFETY: valid strings and callbacks; the FMU copies what it keeps.
        unsafe {
            let c = (self.instantiate)(
                name.as_ptr(),
                FMI2_CO_SIMULATION,
                guid.as_ptr(),
                c"".as_ptr(),
                &functions,
                FMI2_FALSE,
                FMI2_FALSE,
            );
            assert!(!c.is_null(), "fmi2Instantiate refused");
            check((self.setup_experiment)(
                c, FMI2_FALSE, 0.0, 0.0, FMI2_FALSE, 0.0,
            ));
            check((self.enter_init)(c));
            check((self.exit_init)(c));
            c
        }
    }
}

fn check(status: Fmi2Status) {
    assert_eq!(status, FMI2_OK, "an FMI call failed");
}

struct Vrs {
    plant_out: [u32; 4],
    plant_in: [u32; 2],
    ctrl_in: [u32; 4],
    ctrl_out: [u32; 2],
}

impl Vrs {
    fn new() -> Vrs {
        let joints = ["q1", "q2", "dq1", "dq2"];
        Vrs {
            plant_out: joints.map(vr::<TwoLinkArm>),
            plant_in: ["tau1", "tau2"].map(vr::<TwoLinkArm>),
            ctrl_in: joints.map(vr::<Controller>),
            ctrl_out: ["tau1", "tau2"].map(vr::<Controller>),
        }
    }
}

/// One closed-loop run through the C ABI: seconds and the final q1.
fn through_fmi(plant: &Api, ctrl: &Api, v: &Vrs) -> (f64, f64) {
    let p = plant.instance::<TwoLinkArm>(c"plant");
    let c = ctrl.instance::<Controller>(c"controller");
    let mut q = [0.0; 4];
    let mut tau = [0.0; 2];
    let started = Instant::now();
    // SAFETY: live instances, arrays of the lengths passed.
    unsafe {
        for k in 0..STEPS {
            let t = k as f64 * STEP;
            let h = (k + 1) as f64 * STEP - t;
            check((plant.get_real)(p, v.plant_out.as_ptr(), 4, q.as_mut_ptr()));
            check((ctrl.set_real)(c, v.ctrl_in.as_ptr(), 4, q.as_ptr()));
            check((ctrl.get_real)(c, v.ctrl_out.as_ptr(), 2, tau.as_mut_ptr()));
            check((plant.set_real)(p, v.plant_in.as_ptr(), 2, tau.as_ptr()));
            check((plant.do_step)(p, t, h, FMI2_TRUE));
            check((ctrl.do_step)(c, t, h, FMI2_TRUE));
        }
    }
    let seconds = started.elapsed().as_secs_f64();
    // SAFETY: as above.
    unsafe {
        check((plant.get_real)(p, v.plant_out.as_ptr(), 4, q.as_mut_ptr()));
        (plant.free_instance)(p);
        (ctrl.free_instance)(c);
    }
    (seconds, q[0])
}

fn initialized<M: Model>() -> M {
    let mut m = M::new();
    m.exit_initialization_mode(0.0).unwrap();
    m
}

/// The same run with the models called directly, outputs refreshed when inputs changed or
/// a step was taken, as the export layer does: seconds and the final q1.
fn in_process(v: &Vrs) -> (f64, f64) {
    let mut p = initialized::<TwoLinkArm>();
    let mut c = initialized::<Controller>();
    let mut q = [0.0; 4];
    let mut tau = [0.0; 2];
    let started = Instant::now();
    for k in 0..STEPS {
        let t = k as f64 * STEP;
        let h = (k + 1) as f64 * STEP - t;
        p.calculate_outputs(t, Phase::Simulation).unwrap();
        for (o, &r) in q.iter_mut().zip(&v.plant_out) {
            *o = p.get_real(r);
        }
        for (&r, &x) in v.ctrl_in.iter().zip(&q) {
            c.set_real(r, x);
        }
        c.calculate_outputs(t, Phase::Simulation).unwrap();
        for (o, &r) in tau.iter_mut().zip(&v.ctrl_out) {
            *o = c.get_real(r);
        }
        for (&r, &x) in v.plant_in.iter().zip(&tau) {
            p.set_real(r, x);
        }
        p.do_step(t, h).unwrap();
        c.do_step(t, h).unwrap();
    }
    let seconds = started.elapsed().as_secs_f64();
    p.calculate_outputs(STEPS as f64 * STEP, Phase::Simulation)
        .unwrap();
    (seconds, p.get_real(v.plant_out[0]))
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

/// Nanoseconds per call of `f`, the median of REPS batches of CALLS.
fn per_call(mut f: impl FnMut()) -> f64 {
    let batches = (0..REPS)
        .map(|_| {
            let started = Instant::now();
            for _ in 0..CALLS {
                f();
            }
            started.elapsed().as_secs_f64() / CALLS as f64 * 1e9
        })
        .collect();
    median(batches)
}

fn main() {
    let args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let release = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/release");
    let (plant_path, ctrl_path) = match args.as_slice() {
        [] => (
            release.join("libtwo_link_arm.so"),
            release.join("libbackstepping_smc.so"),
        ),
        [p, c] => (p.clone(), c.clone()),
        _ => {
            eprintln!("usage: fmi_call_cost [PLANT.so CONTROLLER.so]");
            std::process::exit(2);
        }
    };
    let plant = Api::load(&plant_path);
    let ctrl = Api::load(&ctrl_path);
    let v = Vrs::new();

    // Alternate the two, so that a change in the machine's load hits both alike.
    let (mut fmi, mut direct) = (Vec::new(), Vec::new());
    for rep in 0..REPS + 2 {
        let (a, qa) = through_fmi(&plant, &ctrl, &v);
        let (b, qb) = in_process(&v);
        assert_eq!(qa.to_bits(), qb.to_bits(), "the two runs disagree");
        if rep >= 2 {
            fmi.push(a);
            direct.push(b);
        }
    }
    let per_step = |s: f64| s / STEPS as f64 * 1e9;
    let (fmi, direct) = (per_step(median(fmi)), per_step(median(direct)));
    println!("closed loop, {STEPS} steps of {STEP} s, median of {REPS}:");
    println!("  through the C ABI    {fmi:8.1} ns/step");
    println!("  models in process    {direct:8.1} ns/step");
    println!(
        "  FMI calls            {:8.1} ns/step (6 calls), ratio {:.3}",
        fmi - direct,
        fmi / direct
    );

    // Each call alone on an initialized instance: outputs are up to date after the first
    // read, so a read is the layer's cost alone; a set marks outputs stale and computes
    // nothing.
    let p = plant.instance::<TwoLinkArm>(c"plant");
    let c = ctrl.instance::<Controller>(c"controller");
    let mut q = [0.0; 4];
    let tau = [0.5, -0.5];
    let mut out = [0.0; 2];
    // SAFETY: live instances, arrays of the lengths passed.
    unsafe {
        let get4 = per_call(|| check((plant.get_real)(p, v.plant_out.as_ptr(), 4, q.as_mut_ptr())));
        let get1 = per_call(|| check((plant.get_real)(p, v.plant_out.as_ptr(), 1, q.as_mut_ptr())));
        let set2 = per_call(|| check((plant.set_real)(p, v.plant_in.as_ptr(), 2, tau.as_ptr())));
        let set4 = per_call(|| check((ctrl.set_real)(c, v.ctrl_in.as_ptr(), 4, [0.1; 4].as_ptr())));
        let get_fresh = per_call(|| {
            check((ctrl.set_real)(c, v.ctrl_in.as_ptr(), 4, [0.1; 4].as_ptr()));
            check((ctrl.get_real)(c, v.ctrl_out.as_ptr(), 2, out.as_mut_ptr()));
        });
        println!("each call alone, median of {REPS} x {CALLS}:");
        println!("  fmi2GetReal, 4 values    {get4:6.1} ns");
        println!("  fmi2GetReal, 1 value     {get1:6.1} ns");
        println!("  fmi2SetReal, 2 values    {set2:6.1} ns");
        println!("  fmi2SetReal, 4 values    {set4:6.1} ns");
        println!("  controller set 4 + get 2 {get_fresh:6.1} ns (the law computed once)");
        (plant.free_instance)(p);
        (ctrl.free_instance)(c);
    }
}
