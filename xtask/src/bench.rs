//! `cargo xtask bench`: the performance comparison of the performance issue, on the paper's
//! system (both FMUs, 10 s at h = 1 ms, Gauss-Seidel, the controller's default gains), on
//! chains of N test FMUs (the cost per FMU and step as N grows, against libcosim and fmpy on
//! the same SSP files), and on the memory of `cosim run` as a run grows longer.
//!
//! `cargo xtask` itself is a debug build, so it only prepares: the FMUs and the SSP, the
//! release `cosim`, the Python environment (fmpy, and libcosim's Python binding from
//! xtask/bench-requirements.txt). The measuring is done by this same module in a release
//! build of xtask with the `bench` feature (which links the monolithic simulation of the
//! `experiments` crate), started as `bench-measure`: timings of debug code would say nothing.
//! Every figure is a ratio of cases measured side by side, in alternation, in the same run;
//! medians and min-max go to `out/bench.md` with the machine's load, its CPU count and the date.

use std::path::PathBuf;

use crate::{cargo, package, python, root, run, TaskResult};

fn rust_fmi_host_dir() -> PathBuf {
    root().join("tests").join("rust-fmi-host")
}

/// Whether the rust-fmi host of issue 5 is more than a placeholder yet.
fn rust_fmi_host_present() -> bool {
    std::fs::read_to_string(rust_fmi_host_dir().join("src").join("main.rs"))
        .is_ok_and(|main| main.contains("fmi::"))
}

/// The bench's own pinned Python packages, beyond those of the checks.
fn bench_requirements() -> PathBuf {
    root().join("xtask").join("bench-requirements.txt")
}

/// Installs xtask/bench-requirements.txt into the checks' environment, again when it changes.
fn ensure_bench_requirements() -> TaskResult {
    let requirements = bench_requirements();
    let wanted = std::fs::read_to_string(&requirements)
        .map_err(|e| format!("cannot read {}: {e}", requirements.display()))?;
    let python = python::venv_python();
    let venv = python
        .parent()
        .and_then(|bin| bin.parent())
        .ok_or("the virtual environment has no directory")?;
    let stamp = venv.join("installed-bench-requirements.txt");
    if std::fs::read_to_string(&stamp).ok().as_deref() == Some(&wanted) {
        return Ok(());
    }
    let mut pip = std::process::Command::new(&python);
    pip.args(["-m", "pip", "install", "--disable-pip-version-check", "-r"])
        .arg(&requirements);
    run(pip)?;
    std::fs::write(&stamp, wanted).map_err(|e| format!("cannot write {}: {e}", stamp.display()))
}

/// The release `step_cost` that the callgrind counts run (experiments/src/bin/step_cost.rs).
fn build_step_cost() -> TaskResult {
    let mut build = cargo();
    build.args([
        "build",
        "--release",
        "-p",
        "experiments",
        "--bin",
        "step_cost",
    ]);
    run(build)
}

/// The preparation, then the measuring in a release build.
/// The sections `cargo xtask bench SECTION` runs alone, each to `out/bench-SECTION.md`.
pub const SECTIONS: [&str; 4] = ["model-exchange", "hosting", "step-cost", "isolate-adaptive"];

/// `section`: one of [`SECTIONS`] alone; `None`: the whole bench to `out/bench.md`.
pub fn bench(section: Option<&str>) -> TaskResult {
    if let Some(section) = section {
        if !SECTIONS.contains(&section) {
            return Err(format!(
                "unknown bench section `{section}`; the sections are {}",
                SECTIONS.join(", ")
            ));
        }
    }
    package::fmus()?;
    let mut build = cargo();
    build.args(["build", "--release", "-p", "cosim", "--bin", "cosim"]);
    run(build)?;
    if let Some(section) = section {
        // The Model Exchange section needs cosim, fmpy and the arm's FMU, none of the
        // other hosts; the hosting section cosim, the FMUs and `cc`.
        if section == "model-exchange" {
            python::ensure_venv()?;
        }
        if section == "step-cost" {
            build_step_cost()?;
        }
        return run(measuring(Some(section)));
    }
    build_step_cost()?;
    python::ensure_venv()?;
    // libcosim and the rust-fmi host are what the figures compare against: without them the
    // bench fails, saying what is missing, instead of leaving their rows out.
    ensure_bench_requirements()?;
    if rust_fmi_host_present() {
        crate::build_tools::ensure()?;
        let mut host = cargo();
        // In its own target directory, where the measuring looks for it (as rust_fmi.rs).
        host.args(["build", "--release", "--manifest-path"])
            .arg(rust_fmi_host_dir().join("Cargo.toml"))
            .env("CARGO_TARGET_DIR", rust_fmi_host_dir().join("target"));
        run(host)?;
    }
    run(measuring(None))
}

/// The measuring half of the bench, in release with its feature: every section, or one.
fn measuring(section: Option<&str>) -> std::process::Command {
    let mut measure = cargo();
    measure.args([
        "run",
        "--quiet",
        "--release",
        "-p",
        "xtask",
        "--features",
        "bench",
        "--",
        "bench-measure",
    ]);
    measure.args(section);
    measure
}

#[cfg(not(feature = "bench"))]
pub fn measure(_section: Option<&str>) -> TaskResult {
    Err(
        "bench-measure needs the release build with the `bench` feature; run `cargo xtask bench`"
            .into(),
    )
}

#[cfg(feature = "bench")]
pub use measuring::measure;

#[cfg(feature = "bench")]
mod measuring {
    use std::fmt::Write as _;
    use std::path::{Path, PathBuf};
    use std::process::{Command, Stdio};
    use std::time::Instant;

    use master::algorithm::Experiment;
    use master::importer::InstanceOptions;
    use master::results::FlatRecorder;
    use master::run::{Prepared, RunSpec};

    use super::{root, rust_fmi_host_dir, rust_fmi_host_present};
    use crate::{python, TaskResult};

    /// The paper's experiment.
    const STOP: f64 = 10.0;
    const STEP: f64 = 1e-3;

    fn ssp() -> PathBuf {
        root().join("target").join("fmu").join("ArmControl.ssp")
    }

    /// The test FMU the chains are made of: `x' = lambda x + u`, an input and an output.
    fn dahlquist_fmu() -> PathBuf {
        root()
            .join("target")
            .join("fmu")
            .join("test")
            .join("Dahlquist.fmu")
    }

    /// The release `cosim` that `bench` built, in the target directory cargo used.
    fn cosim_binary() -> Result<PathBuf, String> {
        Ok(crate::target_dir()?.join("release").join("cosim"))
    }

    /// Repetitions after the warm-up, per kind of case.
    const FAST_REPS: usize = 21;
    const FAST_WARMUP: usize = 3;
    const PYTHON_REPS: usize = 3;
    const SWEEP_REPS: usize = 3;
    /// Runs per sweep measurement: enough that thread start-up and loading do not count.
    const SWEEP_RUNS: usize = 48;

    /// The chains: N FMUs in series, 10^4 steps.
    const CHAIN_SIZES: [usize; 5] = [1, 4, 16, 64, 256];
    const CHAIN_STOP: f64 = 10.0;
    const CHAIN_STEP: f64 = 1e-3;
    /// Above this many seconds a run, a case is measured fewer times (min and max then come
    /// from fewer runs, which the table says): the whole bench should stay within minutes.
    const LONG_RUN: f64 = 20.0;

    /// The memory case: the paper's system for 10^4 and 10^6 steps, and the isolation case
    /// over the long one (it is skipped, with the reason, if it would take longer than this).
    const LONG_STOP: f64 = 1000.0;
    const RSS_REPS: usize = 3;
    const ISOLATE_BUDGET: f64 = 240.0;

    /// Seconds per repetition of one case.
    struct Sample {
        name: String,
        seconds: Vec<f64>,
        note: String,
    }

    impl Sample {
        fn median(&self) -> f64 {
            median(&self.seconds)
        }
        fn min(&self) -> f64 {
            self.seconds.iter().copied().fold(f64::NAN, f64::min)
        }
        fn max(&self) -> f64 {
            self.seconds.iter().copied().fold(f64::NAN, f64::max)
        }
    }

    fn median(values: &[f64]) -> f64 {
        let mut s = values.to_vec();
        s.sort_by(f64::total_cmp);
        match s.len() {
            0 => f64::NAN,
            n if n % 2 == 1 => s[n / 2],
            n => 0.5 * (s[n / 2 - 1] + s[n / 2]),
        }
    }

    /// `a / b` from two cases measured side by side: the median and range of the ratios of
    /// the runs made together when both have as many (alternated, so a change in the load
    /// hits both alike), else the ratio of the medians between the extreme ratios.
    struct Ratio {
        median: f64,
        min: f64,
        max: f64,
        runs: String,
    }

    fn ratio(a: &[f64], b: &[f64]) -> Ratio {
        if a.is_empty() || b.is_empty() {
            return Ratio {
                median: f64::NAN,
                min: f64::NAN,
                max: f64::NAN,
                runs: "-".into(),
            };
        }
        if a.len() == b.len() {
            let r: Vec<f64> = a.iter().zip(b).map(|(x, y)| x / y).collect();
            Ratio {
                median: median(&r),
                min: r.iter().copied().fold(f64::NAN, f64::min),
                max: r.iter().copied().fold(f64::NAN, f64::max),
                runs: format!("{} pairs", r.len()),
            }
        } else {
            let lo = |v: &[f64]| v.iter().copied().fold(f64::NAN, f64::min);
            let hi = |v: &[f64]| v.iter().copied().fold(f64::NAN, f64::max);
            Ratio {
                median: median(a) / median(b),
                min: lo(a) / hi(b),
                max: hi(a) / lo(b),
                runs: format!("{} / {} runs", a.len(), b.len()),
            }
        }
    }

    /// A ratio's target: at most or at least a value.
    #[derive(Clone, Copy)]
    enum Target {
        AtMost(f64),
        AtLeast(f64),
        None,
    }

    /// One line of the ratios table.
    struct Figure {
        name: String,
        ratio: Ratio,
        target: Target,
        note: String,
    }

    fn figure(
        name: impl Into<String>,
        ratio: Ratio,
        target: Target,
        note: impl Into<String>,
    ) -> Figure {
        Figure {
            name: name.into(),
            ratio,
            target,
            note: note.into(),
        }
    }

    fn experiment(stop: f64, step: f64) -> Experiment {
        Experiment {
            start: 0.0,
            stop,
            step,
        }
    }

    /// CPU seconds of this thread so far (the scheduler's count, in nanoseconds).
    fn thread_cpu() -> f64 {
        std::fs::read_to_string("/proc/thread-self/schedstat")
            .ok()
            .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
            .map_or(f64::NAN, |ns| ns * 1e-9)
    }

    /// The system `source` over `experiment` as `cosim run` lays it out (every output
    /// recorded at every step), with the FMUs' logging as `logging` says.
    fn prepare(
        source: &Path,
        experiment: &Experiment,
        logging: &InstanceOptions,
    ) -> Result<Prepared, String> {
        RunSpec {
            start: Some(experiment.start),
            stop: Some(experiment.stop),
            step: Some(experiment.step),
            logging: logging.clone(),
            ..RunSpec::new(source)
        }
        .prepare()
        .map_err(|e| e.to_string())
    }

    /// One run of `prepared` over fresh instances, the recorder preallocated: the wall and
    /// CPU seconds of the run alone (instantiation is outside), and the last value of
    /// `column`.
    fn step_loop(prepared: &mut Prepared, column: &str) -> Result<(f64, f64, f64), String> {
        let columns = prepared.columns.clone();
        let index = columns
            .names
            .iter()
            .position(|n| n == column)
            .ok_or_else(|| format!("no {column} column"))?;
        let width = columns.names.len();
        let rows = usize::try_from(prepared.rows()).map_err(|e| e.to_string())?;
        let mut recorder = FlatRecorder::with_capacity(&columns, rows);
        let mut slaves = prepared.instantiate().map_err(|e| e.to_string())?;
        let (started, cpu) = (Instant::now(), thread_cpu());
        prepared
            .run(&mut slaves, &mut recorder)
            .map_err(|e| e.to_string())?;
        let seconds = started.elapsed().as_secs_f64();
        let cpu = thread_cpu() - cpu;
        let last = recorder.values.len() - width + index;
        Ok((seconds, cpu, recorder.values[last]))
    }

    /// The same closed loop without FMI: the seconds and the final q1.
    fn monolithic() -> Result<(f64, f64), String> {
        let started = Instant::now();
        let trajectory = experiments::monolithic::simulate(
            "fig5",
            experiments::monolithic::Algorithm::GaussSeidel,
            STEP,
            STOP,
        )
        .map_err(|e| e.to_string())?;
        let seconds = started.elapsed().as_secs_f64();
        let q1 = trajectory.q.last().map_or(f64::NAN, |q| q[0]);
        Ok((seconds, q1))
    }

    /// Wall time of a child process, start to exit; fails on a non-zero exit.
    fn time_command(command: &mut Command) -> Result<f64, String> {
        let started = Instant::now();
        let out = command
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .output()
            .map_err(|e| format!("cannot start {command:?}: {e}"))?;
        let seconds = started.elapsed().as_secs_f64();
        if !out.status.success() {
            return Err(format!(
                "{command:?} failed: {}",
                String::from_utf8_lossy(&out.stderr).trim()
            ));
        }
        Ok(seconds)
    }

    /// fmpy's `simulate_fmu` of an ME run as cosim makes it (the same output interval and
    /// relative tolerance, an input file if given), as a whole process: interpreter, imports,
    /// unpacking and run, as `cosim run`'s process has its start-up and unpacking.
    const FMPY_ME: &str = r#"
import sys
import numpy as np
from fmpy import simulate_fmu
fmu, stop, interval, rtol = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
signals = np.genfromtxt(sys.argv[5], delimiter=",", names=True) if len(sys.argv) > 5 else None
simulate_fmu(fmu, fmi_type="ModelExchange", solver="CVode", stop_time=stop,
             output_interval=interval, relative_tolerance=rtol, input=signals)
"#;

    /// One Model Exchange case of the bench.
    struct MeCase {
        name: String,
        fmu: PathBuf,
        stop: f64,
        interval: f64,
        input: Option<PathBuf>,
    }

    /// The Model Exchange cases. The
    /// Reference FMUs come from the corpus beside the checkout (`COSIM_CORPUS` overrides),
    /// as the Python checks find it; the arm is driven by the torques of the paper's closed
    /// loop, written as an input file from a `cosim run` of `ArmControl.ssp`.
    fn model_exchange_cases(scratch: &Path) -> Result<Vec<MeCase>, String> {
        let corpus = std::env::var_os("COSIM_CORPUS")
            .map(PathBuf::from)
            .unwrap_or_else(|| root().join("..").join("shared").join("fmus"));
        let reference = corpus.join("reference-fmus").join("2.0");
        let mut cases = Vec::new();
        for (model, stop, interval) in [("VanDerPol", 20.0, 0.1), ("BouncingBall", 3.0, 0.01)] {
            let fmu = reference.join(format!("{model}.fmu"));
            if !fmu.is_file() {
                return Err(format!(
                    "{} is missing (the FMU corpus beside the checkout)",
                    fmu.display()
                ));
            }
            cases.push(MeCase {
                name: format!("{model} (Reference FMU 2.0)"),
                fmu,
                stop,
                interval,
                input: None,
            });
        }
        let closed = scratch.join("closed_loop.csv");
        let done = Command::new(cosim_binary()?)
            .arg("run")
            .arg(ssp())
            .args([
                "--parameter-set",
                "fig6",
                "--variables",
                "controller.tau1,controller.tau2",
            ])
            .arg("--out")
            .arg(&closed)
            .output()
            .map_err(|e| format!("cosim run for the arm's torques: {e}"))?;
        if !done.status.success() {
            return Err(format!(
                "cosim run for the arm's torques: {}",
                String::from_utf8_lossy(&done.stderr).trim()
            ));
        }
        let text = std::fs::read_to_string(&closed).map_err(|e| e.to_string())?;
        let torques: String = text
            .lines()
            .enumerate()
            .map(|(i, l)| {
                if i == 0 {
                    "time,tau1,tau2\n".to_string()
                } else {
                    format!("{l}\n")
                }
            })
            .collect();
        let input = scratch.join("torques.csv");
        std::fs::write(&input, torques).map_err(|e| e.to_string())?;
        cases.push(MeCase {
            name: "TwoLinkArm under fig6's torques".into(),
            fmu: root().join("target").join("fmu").join("TwoLinkArm.fmu"),
            stop: STOP,
            interval: 0.01,
            input: Some(input),
        });
        Ok(cases)
    }

    /// Per case: cosim's whole process and fmpy's simulate_fmu, alternated, at rtol 1e-6.
    #[allow(clippy::type_complexity)]
    fn measure_model_exchange(scratch: &Path) -> Result<Vec<(String, Vec<f64>, Vec<f64>)>, String> {
        const RTOL: f64 = 1e-6;
        let mut found = Vec::new();
        for MeCase {
            name,
            fmu,
            stop,
            interval,
            input,
        } in model_exchange_cases(scratch)?
        {
            let (mut cosim, mut fmpy) = (Vec::new(), Vec::new());
            for i in 0..1 + PYTHON_REPS {
                let mut command = Command::new(cosim_binary()?);
                command
                    .arg("run")
                    .arg(&fmu)
                    .args(["--interface-type", "me", "--solver", "cvode"])
                    .args([
                        "--stop",
                        &format!("{stop:?}"),
                        "--step",
                        &format!("{interval:?}"),
                    ])
                    .args(["--tolerance", &format!("{RTOL:?}")])
                    .arg("--out")
                    .arg(scratch.join("me.csv"));
                if let Some(input) = &input {
                    command.arg("--input").arg(input);
                }
                let t = time_command(&mut command)?;
                let mut python = Command::new(python::venv_python());
                python.arg("-c").arg(FMPY_ME).arg(&fmu).args([
                    format!("{stop:?}"),
                    format!("{interval:?}"),
                    format!("{RTOL:?}"),
                ]);
                if let Some(input) = &input {
                    python.arg(input);
                }
                let f = time_command(&mut python)?;
                if i > 0 {
                    cosim.push(t);
                    fmpy.push(f);
                }
            }
            found.push((name, cosim, fmpy));
        }
        Ok(found)
    }

    /// Times measured inside a Python process, one line per repetition (fields separated by
    /// spaces), after its own warm-up.
    const PYTHON_TIMER: &str = r#"
import sys, time
mode, ssp, stop, step, warmup, reps = sys.argv[1:7]
stop, step, warmup, reps = float(stop), float(step), int(warmup), int(reps)
if mode == "pymaster":
    sys.path.insert(0, sys.argv[7])
    import pymaster
    def once():
        # Loading (unzip, model descriptions, libraries) is outside the clock, as for the
        # cosim step loop; instantiation and the loop are inside.
        master = pymaster.PythonMaster(pymaster.Path(ssp), None)
        try:
            started = time.perf_counter()
            master.simulate(0.0, stop, step, "gauss-seidel")
            return [time.perf_counter() - started]
        finally:
            master.close()
elif mode == "libcosim":
    from libcosimpy.CosimLogging import log_output_level, CosimLogLevel
    log_output_level(CosimLogLevel.ERROR)
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy._internal import get_last_error_message
    def once():
        # Loading the SSP (unzip, model descriptions, instantiation) is outside the clock, as
        # for the cosim step loop; initialization and the steps are inside. The last-value
        # observer reads every variable after each step, as cosim's recorder does.
        execution = CosimExecution.from_ssp_file(ssp, step_size=round(step * 1e9))
        observer = CosimObserver.create_last_value()
        execution.add_observer(observer)
        n = execution.num_slaves()
        wall, cpu = time.perf_counter(), time.process_time()
        if not execution.simulate_until(round(stop * 1e9)):
            raise RuntimeError("simulate_until failed: " + str(get_last_error_message()))
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        if execution.status().current_time != round(stop * 1e9):
            raise RuntimeError("libcosim stopped at %d ns" % execution.status().current_time)
        return [wall, cpu, n]
else:
    from fmpy.ssp.simulation import simulate_ssp
    def once():
        started = time.perf_counter()
        rows = simulate_ssp(ssp, stop_time=stop, step_size=step)
        return [time.perf_counter() - started, len(rows)]
for _ in range(warmup):
    once()
for _ in range(reps):
    print(" ".join(repr(float(v)) for v in once()), flush=True)
"#;

    /// Runs a command and gives its wall seconds, peak RSS (KiB) and CPU seconds, from
    /// `getrusage(RUSAGE_CHILDREN)` of a Python process that has no other child.
    const RUSAGE: &str = r#"
import resource, subprocess, sys, time
started = time.perf_counter()
done = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
wall = time.perf_counter() - started
if done.returncode != 0:
    sys.stderr.write(done.stderr.decode(errors="replace"))
    sys.exit(1)
usage = resource.getrusage(resource.RUSAGE_CHILDREN)
print(wall, usage.ru_maxrss, usage.ru_utime + usage.ru_stime)
"#;

    fn run_python(script: &str, args: &[String]) -> Result<Vec<Vec<f64>>, String> {
        let file = std::env::temp_dir().join(format!("xtask-bench-{}.py", std::process::id()));
        std::fs::write(&file, script)
            .map_err(|e| format!("cannot write {}: {e}", file.display()))?;
        let out = Command::new(python::venv_python())
            .arg(&file)
            .args(args)
            .current_dir(root())
            .output()
            .map_err(|e| format!("cannot start Python: {e}"));
        let _ = std::fs::remove_file(&file);
        let out = out?;
        if !out.status.success() {
            let err = String::from_utf8_lossy(&out.stderr);
            return Err(err
                .lines()
                .rfind(|l| !l.trim().is_empty())
                .unwrap_or("failed")
                .trim()
                .to_string());
        }
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                l.split_whitespace()
                    .map(|f| f.parse::<f64>().map_err(|e| format!("`{l}`: {e}")))
                    .collect()
            })
            .collect()
    }

    fn python_case(
        mode: &str,
        ssp: &Path,
        (stop, step): (f64, f64),
        warmup: usize,
        reps: usize,
    ) -> Result<Vec<Vec<f64>>, String> {
        run_python(
            PYTHON_TIMER,
            &[
                mode.to_string(),
                ssp.display().to_string(),
                format!("{stop:?}"),
                format!("{step:?}"),
                warmup.to_string(),
                reps.to_string(),
                root().join("tests").join("python").display().to_string(),
            ],
        )
    }

    /// The first field of each line: the wall seconds.
    fn walls(lines: &[Vec<f64>]) -> Vec<f64> {
        lines.iter().filter_map(|l| l.first().copied()).collect()
    }

    /// One `cosim sweep` of SWEEP_RUNS runs: runs per second and RSS per worker (KiB).
    fn sweep_case(threads: usize, out: &Path) -> Result<(f64, Option<f64>), String> {
        let output = Command::new(cosim_binary()?)
            .arg("sweep")
            .arg(ssp())
            .args([
                "--stop",
                &format!("{STOP:?}"),
                "--step",
                &format!("{STEP:?}"),
            ])
            .args(["--random", "controller.lambda=40..120", "--seed", "1"])
            .args(["--samples", &SWEEP_RUNS.to_string()])
            .args(["--threads", &threads.to_string(), "--out"])
            .arg(out)
            .stdout(Stdio::null())
            .output()
            .map_err(|e| format!("cannot start cosim sweep: {e}"))?;
        let stderr = String::from_utf8_lossy(&output.stderr);
        if !output.status.success() {
            return Err(format!("cosim sweep failed: {}", stderr.trim()));
        }
        let summary = stderr
            .lines()
            .find(|l| l.starts_with("sweep: "))
            .ok_or("cosim sweep printed no summary")?;
        let field = |key: &str| -> Option<f64> {
            summary
                .split_whitespace()
                .find_map(|kv| kv.strip_prefix(key)?.strip_prefix('=')?.parse().ok())
        };
        let rate = field("runs_per_second").ok_or("no runs_per_second in the summary")?;
        let per_worker = match (field("rss_before_kib"), field("rss_peak_kib")) {
            (Some(before), Some(peak)) => Some((peak - before).max(0.0) / threads as f64),
            _ => None,
        };
        Ok((rate, per_worker))
    }

    fn load_average() -> String {
        std::fs::read_to_string("/proc/loadavg")
            .map(|l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
            .unwrap_or_else(|_| "?".into())
    }

    /// The UTC date and time now, `YYYY-MM-DD HH:MM UTC` (the civil calendar from the days
    /// since 1970, as in Howard Hinnant's `civil_from_days`).
    fn utc_now() -> String {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs()) as i64;
        let (days, rest) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
        let z = days + 719_468;
        let era = z.div_euclid(146_097);
        let doe = z - era * 146_097;
        let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
        let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
        let mp = (5 * doy + 2) / 153;
        let day = doy - (153 * mp + 2) / 5 + 1;
        let month = if mp < 10 { mp + 3 } else { mp - 9 };
        let year = yoe + era * 400 + i64::from(month <= 2);
        format!(
            "{year:04}-{month:02}-{day:02} {:02}:{:02} UTC",
            rest / 3600,
            rest % 3600 / 60
        )
    }

    fn ms(seconds: f64) -> String {
        format!("{:.2}", seconds * 1e3)
    }

    /// A chain of `n` Dahlquist FMUs, `d1.x -> d2.u -> ... -> dn.x`, as an SSP in `dir`,
    /// written by the master's SSP writer; every component shares one FMU file.
    fn write_chain(dir: &Path, n: usize) -> Result<PathBuf, String> {
        use master::ssp::{
            Component, Connection, Connector, ConnectorKind, ConnectorType, DefaultExperiment,
            System, SystemStructureDescription, FMU_MIME_TYPE,
        };
        let real = || Some(ConnectorType::Real { unit: None });
        let components = (1..=n)
            .map(|i| {
                // Only driven inputs are listed: fmpy 0.3.32 wires an input connector that no
                // connection drives to another source (see package.rs).
                let mut connectors = Vec::new();
                if i > 1 {
                    connectors.push(Connector {
                        name: "u".into(),
                        kind: ConnectorKind::Input,
                        connector_type: real(),
                    });
                }
                connectors.push(Connector {
                    name: "x".into(),
                    kind: ConnectorKind::Output,
                    connector_type: real(),
                });
                Component {
                    name: format!("d{i}"),
                    source: "resources/Dahlquist.fmu".into(),
                    component_type: Some(FMU_MIME_TYPE.into()),
                    implementation: None,
                    connectors,
                    parameter_bindings: Vec::new(),
                    step_size_hint: None,
                }
            })
            .collect();
        let connections = (1..n)
            .map(|i| Connection {
                start_element: Some(format!("d{i}")),
                start_connector: "x".into(),
                end_element: Some(format!("d{}", i + 1)),
                end_connector: "u".into(),
            })
            .collect();
        let name = format!("Chain{n}");
        let ssd = SystemStructureDescription {
            name: name.clone(),
            system: System {
                name: name.clone(),
                connectors: Vec::new(),
                parameter_bindings: Vec::new(),
                components,
                connections,
            },
            default_experiment: Some(DefaultExperiment {
                start_time: Some(0.0),
                stop_time: Some(CHAIN_STOP),
            }),
        };
        let path = dir.join(format!("{name}.ssp"));
        let fmu = dahlquist_fmu();
        master::ssp::write_ssp(&path, &ssd, &[], &[("Dahlquist.fmu", fmu.as_path())])
            .map_err(|e| e.to_string())?;
        Ok(path)
    }

    /// The measurements of one chain length, seconds per run.
    #[derive(Default)]
    struct Chain {
        n: usize,
        command: Vec<f64>,
        step_loop: Vec<f64>,
        step_loop_cpu: Vec<f64>,
        logging_loop: Vec<f64>,
        libcosim: Vec<f64>,
        libcosim_cpu: Vec<f64>,
        fmpy: Vec<f64>,
        load: String,
    }

    /// Steps per chain run: cosim and libcosim take 10^4; fmpy's `time += h` while
    /// `time < stop` takes one more.
    fn chain_steps() -> f64 {
        (CHAIN_STOP / CHAIN_STEP).round()
    }

    /// Nanoseconds per FMU and step of the median run.
    fn per_fmu_step(seconds: &[f64], n: usize, steps: f64) -> f64 {
        median(seconds) * 1e9 / (n as f64 * steps)
    }

    fn measure_chains(
        scratch: &Path,
        libcosim: &mut Option<String>,
        fmpy_cap: &mut Option<String>,
    ) -> Result<Vec<Chain>, String> {
        let mut chains = Vec::new();
        let steps = chain_steps();
        let exp = experiment(CHAIN_STOP, CHAIN_STEP);
        for n in CHAIN_SIZES {
            let ssp = write_chain(scratch, n)?;
            let last = format!("d{n}.x");
            let mut c = Chain {
                n,
                load: load_average(),
                ..Chain::default()
            };
            eprintln!("bench: chain of {n} FMUs (load {})", c.load);
            let csv = scratch.join("chain.csv");
            let command = || {
                time_command(
                    Command::new(cosim_binary()?)
                        .arg("run")
                        .arg(&ssp)
                        .args([
                            "--stop",
                            &format!("{CHAIN_STOP:?}"),
                            "--step",
                            &format!("{CHAIN_STEP:?}"),
                            "--out",
                        ])
                        .arg(&csv),
                )
            };
            let quiet = InstanceOptions::default();
            // libcosim instantiates every FMU with loggingOn = true, which turns on our FMUs'
            // trace of every call (logCalls): the same run of cosim's shows what that costs.
            let logging = InstanceOptions {
                logging_on: true,
                ..InstanceOptions::default()
            };
            // A warm-up of each cosim case (page cache, libraries), then runs in alternation
            // until a case has had its runs; long cases get fewer.
            command()?;
            let mut quiet = prepare(&ssp, &exp, &quiet)?;
            let mut logging = prepare(&ssp, &exp, &logging)?;
            let (first, _, x_cosim) = step_loop(&mut quiet, &last)?;
            let reps = if first > LONG_RUN / 4.0 { 3 } else { 5 };
            let mut x_logging = f64::NAN;
            for _ in 0..reps {
                c.command.push(command()?);
                let (wall, cpu, _) = step_loop(&mut quiet, &last)?;
                c.step_loop.push(wall);
                c.step_loop_cpu.push(cpu);
                let (wall, _, x) = step_loop(&mut logging, &last)?;
                c.logging_loop.push(wall);
                x_logging = x;
            }
            if x_logging.to_bits() != x_cosim.to_bits() {
                return Err(format!(
                    "chain of {n}: the run with loggingOn ends at {last} = {x_logging:?}, without at {x_cosim:?}"
                ));
            }
            // Python's runs: libcosim loads outside the clock; fmpy's simulate_ssp is timed
            // whole, as it offers no other way.
            let lib_reps = if c.step_loop.iter().any(|&s| s * 10.0 > LONG_RUN) {
                1
            } else {
                3
            };
            if libcosim.is_none() {
                for _ in 0..lib_reps {
                    match python_case("libcosim", &ssp, (CHAIN_STOP, CHAIN_STEP), 0, 1) {
                        Ok(lines) => {
                            for l in &lines {
                                if l.get(2).copied() != Some(n as f64) {
                                    *libcosim = Some(format!(
                                        "chain of {n}: libcosim loaded {:?} of the {n} components",
                                        l.get(2)
                                    ));
                                }
                                c.libcosim.extend(l.first());
                                c.libcosim_cpu.extend(l.get(1));
                            }
                        }
                        Err(e) => {
                            *libcosim = Some(format!("chain of {n}: {e}"));
                            break;
                        }
                    }
                }
            }
            if fmpy_cap.is_none() {
                let fmpy_reps = if n <= 4 { 3 } else { 1 };
                match python_case("ssp", &ssp, (CHAIN_STOP, CHAIN_STEP), 0, fmpy_reps) {
                    Ok(lines) => {
                        c.fmpy = walls(&lines);
                        // The next chain is 4 times as long: stop before a run of minutes.
                        let next = 4.0 * median(&c.fmpy);
                        if next > 2.0 * LONG_RUN {
                            *fmpy_cap = Some(format!(
                                "fmpy's simulate_ssp is measured up to N = {n}: it costs {:.0} ns \
                                 per FMU-step there, so N = {} would take about {next:.0} s a run",
                                per_fmu_step(&c.fmpy, n, steps + 1.0),
                                4 * n
                            ));
                        }
                    }
                    Err(e) => {
                        *fmpy_cap = Some(format!("fmpy's simulate_ssp failed at N = {n}: {e}"))
                    }
                }
            }
            chains.push(c);
        }
        let _ = std::fs::remove_file(scratch.join("chain.csv"));
        Ok(chains)
    }

    /// Peak RSS of `cosim run ArmControl.ssp` with `--out` a file, for 10^4 and 10^6 steps,
    /// in alternation: (wall, KiB) per run of each.
    #[allow(clippy::type_complexity)]
    fn measure_rss(scratch: &Path) -> Result<(Vec<(f64, f64)>, Vec<(f64, f64)>), String> {
        let csv = scratch.join("rss.csv");
        let run = |stop: f64| -> Result<(f64, f64), String> {
            let mut args = vec![cosim_binary()?.display().to_string(), "run".into()];
            args.push(ssp().display().to_string());
            args.extend([
                "--stop".into(),
                format!("{stop:?}"),
                "--step".into(),
                format!("{STEP:?}"),
                "--out".into(),
                csv.display().to_string(),
            ]);
            let lines = run_python(RUSAGE, &args)?;
            let _ = std::fs::remove_file(&csv);
            match lines.first().map(Vec::as_slice) {
                Some([wall, rss, ..]) => Ok((*wall, *rss)),
                _ => Err("the RSS probe printed nothing".into()),
            }
        };
        let (mut short, mut long) = (Vec::new(), Vec::new());
        for _ in 0..RSS_REPS {
            short.push(run(STOP)?);
            long.push(run(LONG_STOP)?);
        }
        Ok((short, long))
    }

    /// `cosim run --isolate` and the same run in-process, in alternation, for `stop`.
    fn measure_isolate(
        stop: f64,
        reps: usize,
        scratch: &Path,
    ) -> Result<(Vec<f64>, Vec<f64>), String> {
        let csv = scratch.join("isolate.csv");
        let run = |isolate: bool| {
            let mut command = Command::new(cosim_binary()?);
            command.arg("run").arg(ssp()).args([
                "--stop",
                &format!("{stop:?}"),
                "--step",
                &format!("{STEP:?}"),
                "--out",
            ]);
            command.arg(&csv);
            if isolate {
                command.arg("--isolate");
            }
            let t = time_command(&mut command);
            let _ = std::fs::remove_file(&csv);
            t
        };
        let (mut isolated, mut in_process) = (Vec::new(), Vec::new());
        for _ in 0..reps {
            isolated.push(run(true)?);
            in_process.push(run(false)?);
        }
        Ok((isolated, in_process))
    }

    /// The Model Exchange cases alone, to `out/bench-model-exchange.md`.
    fn measure_model_exchange_section() -> TaskResult {
        let date = utc_now();
        let load_before = load_average();
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let scratch = tempfile_dir()?;
        eprintln!("bench: Model Exchange, cosim (CVODE) against fmpy's simulate_fmu (CVode)");
        let found = measure_model_exchange(&scratch);
        let _ = std::fs::remove_dir_all(&scratch);
        let found = found?;
        let load_after = load_average();
        let mut md = String::new();
        let _ = writeln!(
            md,
            "# Model Exchange: cosim against fmpy\n\n{date}; {cores} CPUs; load average (1, 5, \
             15 min) {load_before} before, {load_after} after. Release build of cosim; fmpy \
             0.3.32. Each case: 1 warm-up, then {PYTHON_REPS} runs of each host in alternation, \
             whole processes from start to exit, CVODE (BDF) at rtol 1e-6 and the same output \
             interval in both. The ratio is the median of the ratios of the runs made together.\n"
        );
        let _ = writeln!(
            md,
            "| case | cosim median [ms] | min | max | fmpy median [ms] | min | max | fmpy / cosim | target |"
        );
        let _ = writeln!(
            md,
            "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
        );
        for (name, cosim, fmpy) in &found {
            let r = ratio(fmpy, cosim);
            let (c, f) = (
                Sample {
                    name: String::new(),
                    seconds: cosim.clone(),
                    note: String::new(),
                },
                Sample {
                    name: String::new(),
                    seconds: fmpy.clone(),
                    note: String::new(),
                },
            );
            let verdict = if r.median >= 10.0 { "met" } else { "NOT met" };
            let _ = writeln!(
                md,
                "| {name} | {} | {} | {} | {} | {} | {} | {} | >= 10 {verdict} |",
                ms(c.median()),
                ms(c.min()),
                ms(c.max()),
                ms(f.median()),
                ms(f.min()),
                ms(f.max()),
                fmt3(r.median)
            );
        }
        print!("{md}");
        let out = root().join("out");
        std::fs::create_dir_all(&out)
            .map_err(|e| format!("cannot create {}: {e}", out.display()))?;
        let file = out.join("bench-model-exchange.md");
        std::fs::write(&file, &md).map_err(|e| format!("cannot write {}: {e}", file.display()))?;
        eprintln!("bench: wrote {}", file.display());
        Ok(())
    }

    pub fn measure(section: Option<&str>) -> TaskResult {
        match section {
            None => {}
            Some("model-exchange") => return measure_model_exchange_section(),
            Some("hosting") => return measure_hosting_section(),
            Some("step-cost") => return measure_step_cost_section(),
            Some("isolate-adaptive") => return measure_isolate_adaptive_section(),
            Some(other) => return Err(format!("unknown bench section `{other}`")),
        }
        let date = utc_now();
        let load_before = load_average();
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let mut samples: Vec<Sample> = Vec::new();
        let mut figures: Vec<Figure> = Vec::new();
        let mut missing: Vec<String> = Vec::new();
        let exp = experiment(STOP, STEP);
        let mut paper = prepare(&ssp(), &exp, &InstanceOptions::default())?;

        // The step loop and its floor alternate, so a change in the machine's load during the
        // measurement hits both alike.
        eprintln!("bench: cosim step loop and monolithic simulation, {FAST_WARMUP} warm-up + {FAST_REPS} each");
        let (mut looped, mut mono) = (Vec::new(), Vec::new());
        let (mut q1_cosim, mut q1_mono) = (f64::NAN, f64::NAN);
        for i in 0..FAST_WARMUP + FAST_REPS {
            let (a, _, qa) = step_loop(&mut paper, "plant.q1")?;
            let (b, qb) = monolithic()?;
            if i >= FAST_WARMUP {
                looped.push(a);
                mono.push(b);
            }
            (q1_cosim, q1_mono) = (qa, qb);
        }
        // The comparison means something only if both computed the same thing.
        if q1_cosim.to_bits() != q1_mono.to_bits() {
            return Err(format!(
                "the cosim step loop and the monolithic simulation disagree: final q1 {q1_cosim:?} vs {q1_mono:?}"
            ));
        }
        figures.push(figure(
            "cosim step loop / monolithic simulation",
            ratio(&looped, &mono),
            Target::AtMost(1.10),
            "in-process, recorder in memory; final q1 equal bit for bit",
        ));
        eprintln!("bench: FMU step against the twin's, under callgrind");
        figures.push(step_cost::ratio_figure());
        samples.push(Sample {
            name: "cosim step loop (`algorithm::run`, in-process, recorder in memory)".into(),
            seconds: looped.clone(),
            note: "both FMUs through the importer; instantiation outside the clock".into(),
        });
        samples.push(Sample {
            name: "monolithic simulation (no FMI, `experiments::monolithic`)".into(),
            seconds: mono,
            note: format!("final q1 equal to cosim's bit for bit ({q1_mono:?})"),
        });

        // The whole command and the rust-fmi host's same job alternate.
        let host = rust_fmi_host_dir()
            .join("target")
            .join("release")
            .join("rust-fmi-host");
        let with_host = rust_fmi_host_present() && host.is_file();
        eprintln!(
            "bench: whole `cosim run` command{}",
            if with_host {
                " and the rust-fmi host"
            } else {
                ""
            }
        );
        let scratch = tempfile_dir()?;
        let csv = scratch.join("bench.csv");
        let fmu_dir = root().join("target").join("fmu");
        let (mut whole, mut hosted) = (Vec::new(), Vec::new());
        let mut host_failure = None;
        for i in 0..FAST_WARMUP + FAST_REPS {
            let t = time_command(
                Command::new(cosim_binary()?)
                    .arg("run")
                    .arg(ssp())
                    .args([
                        "--stop",
                        &format!("{STOP:?}"),
                        "--step",
                        &format!("{STEP:?}"),
                    ])
                    .arg("--out")
                    .arg(&csv),
            )?;
            if i >= FAST_WARMUP {
                whole.push(t);
            }
            if with_host && host_failure.is_none() {
                // Its command line: PLANT.fmu CONTROLLER.fmu --stop T --step H --out FILE.
                match time_command(
                    Command::new(&host)
                        .arg(fmu_dir.join("TwoLinkArm.fmu"))
                        .arg(fmu_dir.join("BacksteppingSMC.fmu"))
                        .args([
                            "--stop",
                            &format!("{STOP:?}"),
                            "--step",
                            &format!("{STEP:?}"),
                        ])
                        .arg("--out")
                        .arg(scratch.join("rust-fmi.csv"))
                        .current_dir(root()),
                ) {
                    Ok(t) if i >= FAST_WARMUP => hosted.push(t),
                    Ok(_) => {}
                    Err(e) => host_failure = Some(e),
                }
            }
        }
        samples.push(Sample {
            name: "`cosim run ArmControl.ssp --stop 10 --step 1e-3 --out F` (subprocess)".into(),
            seconds: whole.clone(),
            note: "start to exit: unpack, load, run, CSV of 10001 rows (fsync, rename)".into(),
        });
        match (with_host, host_failure) {
            (true, None) => {
                figures.push(figure(
                    "whole `cosim run` / the same job by the rust-fmi host",
                    ratio(&whole, &hosted),
                    Target::AtMost(0.80),
                    "both subprocesses, start to exit, CSV to a file",
                ));
                samples.push(Sample {
                    name: "rust-fmi host (issue 5, subprocess)".into(),
                    seconds: hosted,
                    note: "start to exit".into(),
                });
            }
            (true, Some(e)) => missing.push(format!("rust-fmi host: failed: {e}")),
            (false, _) => missing
                .push("rust-fmi host: tests/rust-fmi-host is not built (it needs libclang)".into()),
        }

        eprintln!("bench: `cosim run` against the bare C host, 10^6 steps");
        match hosting::measure(&scratch) {
            Ok(h) => figures.push(figure(
                hosting::NAME,
                h.ratio(),
                Target::None,
                hosting::note(&h),
            )),
            Err(e) => missing.push(format!("the bare C host: failed: {e}")),
        }

        eprintln!(
            "bench: fmpy FMU2Slave master (tests/python/pymaster.py), 1 warm-up + {PYTHON_REPS}"
        );
        let pymaster = root().join("tests").join("python").join("pymaster.py");
        if pymaster.is_file() {
            match python_case("pymaster", &ssp(), (STOP, STEP), 1, PYTHON_REPS) {
                Ok(lines) => {
                    let seconds = walls(&lines);
                    figures.push(figure(
                        "fmpy FMU2Slave master / cosim step loop",
                        ratio(&seconds, &looped),
                        Target::AtLeast(100.0),
                        "loading outside the clock in both",
                    ));
                    samples.push(Sample {
                        name: "fmpy FMU2Slave master (issue 5, `PythonMaster.simulate`)".into(),
                        seconds,
                        note: "in its Python process; loading outside the clock".into(),
                    });
                }
                Err(e) => missing.push(format!("fmpy FMU2Slave master: failed to run: {e}")),
            }
        } else {
            missing.push("fmpy FMU2Slave master: tests/python/pymaster.py is missing".into());
        }

        eprintln!("bench: fmpy.ssp.simulate_ssp, 1 warm-up + {PYTHON_REPS}");
        match python_case("ssp", &ssp(), (STOP, STEP), 1, PYTHON_REPS) {
            Ok(lines) => {
                let seconds = walls(&lines);
                figures.push(figure(
                    "fmpy simulate_ssp / whole `cosim run`",
                    ratio(&seconds, &whole),
                    Target::None,
                    "simulate_ssp timed in its Python process, unpacking included",
                ));
                samples.push(Sample {
                    name: "`fmpy.ssp.simulate_ssp(ArmControl.ssp)`".into(),
                    seconds,
                    note: "in its Python process, unpacking included".into(),
                });
            }
            Err(e) => missing.push(format!("fmpy.ssp.simulate_ssp: failed: {e}")),
        }

        eprintln!(
            "bench: cosim sweep of {SWEEP_RUNS} runs, 1 and {cores} threads, {SWEEP_REPS} each"
        );
        let (mut one, mut all, mut rss1, mut rssn) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for _ in 0..SWEEP_REPS {
            let (r, m) = sweep_case(1, &scratch.join("sweep1.csv"))?;
            one.push(r);
            rss1.extend(m);
            let (r, m) = sweep_case(cores, &scratch.join("sweepn.csv"))?;
            all.push(r);
            rssn.extend(m);
        }
        figures.push(figure(
            format!("sweep runs/s, {cores} threads / 1 thread"),
            ratio(&all, &one),
            Target::AtLeast(1.9),
            format!("`cosim sweep` of {SWEEP_RUNS} runs"),
        ));

        eprintln!("bench: peak RSS of `cosim run` for 10^4 and 10^6 steps, {RSS_REPS} each");
        let load_rss = load_average();
        let rss = measure_rss(&scratch);
        match &rss {
            Ok((short, long)) => {
                let kib = |v: &[(f64, f64)]| v.iter().map(|r| r.1).collect::<Vec<_>>();
                figures.push(figure(
                    "peak RSS of `cosim run`, 10^6 steps / 10^4 steps",
                    ratio(&kib(long), &kib(short)),
                    Target::AtMost(1.10),
                    format!(
                        "ArmControl.ssp, --out a file; {:.0} KiB and {:.0} KiB (medians)",
                        median(&kib(long)),
                        median(&kib(short))
                    ),
                ));
            }
            Err(e) => missing.push(format!("RSS of cosim run: failed: {e}")),
        }

        // --isolate costs a round trip per call: the 1000 s run is made only if the 10 s one
        // says it fits in the budget.
        eprintln!("bench: `cosim run --isolate` against in-process");
        let load_isolate = load_average();
        let (iso10, in10) = measure_isolate(STOP, 3, &scratch)?;
        let expected = median(&iso10) * LONG_STOP / STOP;
        let isolate_note = if expected <= ISOLATE_BUDGET {
            let (iso, inp) = measure_isolate(LONG_STOP, 1, &scratch)?;
            figures.push(figure(
                "`cosim run --isolate` / in-process, 1000 s (10^6 steps)",
                ratio(&iso, &inp),
                Target::AtMost(3.0),
                format!("{:.1} s and {:.1} s", median(&iso), median(&inp)),
            ));
            None
        } else {
            Some(format!(
                "`cosim run --isolate` over 1000 s: not run, it would take about {expected:.0} s \
                 (100 times the 10 s run), more than the bench's {ISOLATE_BUDGET:.0} s for it"
            ))
        };
        figures.push(figure(
            "`cosim run --isolate` / in-process, 10 s (10^4 steps)",
            ratio(&iso10, &in10),
            Target::None,
            "start to exit; process start-up weighs more than over 1000 s",
        ));
        missing.extend(isolate_note);

        eprintln!("bench: Model Exchange, cosim (CVODE) against fmpy's simulate_fmu (CVode)");
        match measure_model_exchange(&scratch) {
            Ok(found) => {
                for (name, cosim, fmpy) in found {
                    figures.push(figure(
                        format!("fmpy ME / cosim ME, {name}"),
                        ratio(&fmpy, &cosim),
                        Target::AtLeast(10.0),
                        "CVODE BDF in both, rtol 1e-6, same output interval; both whole \
                         processes, start to exit (fmpy: interpreter, imports, unpacking, run)",
                    ));
                    samples.push(Sample {
                        name: format!("`cosim run --interface-type me`, {name}"),
                        seconds: cosim,
                        note: "subprocess, start to exit".into(),
                    });
                    samples.push(Sample {
                        name: format!("fmpy `simulate_fmu(fmi_type='ModelExchange')`, {name}"),
                        seconds: fmpy,
                        note: "a Python process, start to exit".into(),
                    });
                }
            }
            Err(e) => missing.push(format!("Model Exchange against fmpy: {e}")),
        }

        let mut libcosim_failure = None;
        let mut fmpy_cap = None;
        let chains = measure_chains(&scratch, &mut libcosim_failure, &mut fmpy_cap)?;
        let _ = std::fs::remove_dir_all(&scratch);
        let load_after = load_average();

        // The report.
        let mut md = String::new();
        let _ = writeln!(md, "# cargo xtask bench\n");
        let _ = writeln!(
            md,
            "{date}; {cores} CPUs; load average (1, 5, 15 min) {load_before} before, \
             {load_after} after. Release builds. Each ratio compares cases measured side by side \
             in this run, in alternation: the median of the ratios of runs made together, and \
             their min and max (`pairs`); where the two have different numbers of runs, the \
             ratio of the medians between min/max and max/min (`runs`).\n"
        );
        let _ = writeln!(md, "## Ratios and targets\n");
        let _ = writeln!(md, "| ratio | median | min | max | of | target | | notes |");
        let _ = writeln!(md, "| --- | ---: | ---: | ---: | --- | ---: | --- | --- |");
        let scale_figures = scale_figures(&chains);
        for f in figures.iter().chain(&scale_figures) {
            let (target, verdict) = match f.target {
                Target::AtMost(t) => (format!("<= {t}"), f.ratio.median <= t),
                Target::AtLeast(t) => (format!(">= {t}"), f.ratio.median >= t),
                Target::None => (String::new(), true),
            };
            let verdict = match f.target {
                Target::None => "",
                _ if verdict => "met",
                _ => "NOT met",
            };
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {target} | {verdict} | {} |",
                f.name,
                fmt3(f.ratio.median),
                fmt3(f.ratio.min),
                fmt3(f.ratio.max),
                f.ratio.runs,
                f.note
            );
        }

        let _ = writeln!(
            md,
            "\n## The paper's system\n\nTwoLinkArm + BacksteppingSMC, 0..{STOP} s at h = {STEP} s \
             ({} steps), Gauss-Seidel, the controller's default gains (fig5).\n",
            (STOP / STEP).round()
        );
        let _ = writeln!(
            md,
            "| case | reps | median [ms] | min [ms] | max [ms] | notes |"
        );
        let _ = writeln!(md, "| --- | ---: | ---: | ---: | ---: | --- |");
        for s in &samples {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} |",
                s.name,
                s.seconds.len(),
                ms(s.median()),
                ms(s.min()),
                ms(s.max()),
                s.note
            );
        }
        let _ = writeln!(
            md,
            "\n## Sweeps (`cosim sweep`, {SWEEP_RUNS} runs of the same experiment)\n"
        );
        let _ = writeln!(
            md,
            "| threads | runs/s median | min | max | RSS per worker [KiB] |"
        );
        let _ = writeln!(md, "| ---: | ---: | ---: | ---: | ---: |");
        for (threads, rates, rss) in [(1, &one, &rss1), (cores, &all, &rssn)] {
            let r = Sample {
                name: String::new(),
                seconds: rates.clone(),
                note: String::new(),
            };
            let rss = if rss.is_empty() {
                "-".to_string()
            } else {
                format!("{:.0}", median(rss))
            };
            let _ = writeln!(
                md,
                "| {threads} | {:.1} | {:.1} | {:.1} | {rss} |",
                r.median(),
                r.min(),
                r.max()
            );
        }

        if let Ok((short, long)) = &rss {
            let _ = writeln!(
                md,
                "\n## Memory (`cosim run ArmControl.ssp --step 1e-3 --out F`)\n\nPeak RSS \
                 (`getrusage` of the child, ru_maxrss); load {load_rss} at the start.\n"
            );
            let _ = writeln!(
                md,
                "| steps | runs | RSS median [KiB] | min | max | wall median [s] |"
            );
            let _ = writeln!(md, "| ---: | ---: | ---: | ---: | ---: | ---: |");
            for (steps, v) in [("10^4", short), ("10^6", long)] {
                let kib: Vec<f64> = v.iter().map(|r| r.1).collect();
                let wall: Vec<f64> = v.iter().map(|r| r.0).collect();
                let s = Sample {
                    name: String::new(),
                    seconds: kib,
                    note: String::new(),
                };
                let _ = writeln!(
                    md,
                    "| {steps} | {} | {:.0} | {:.0} | {:.0} | {:.2} |",
                    v.len(),
                    s.median(),
                    s.min(),
                    s.max(),
                    median(&wall)
                );
            }
        }
        let _ = writeln!(
            md,
            "\nIsolation (`--isolate`, each FMU in a child process): load {load_isolate} at the start.\n"
        );

        write_chains(
            &mut md,
            &chains,
            libcosim_failure.as_deref(),
            fmpy_cap.as_deref(),
        );

        md.push_str(&python_module::section());

        if !missing.is_empty() {
            let _ = writeln!(md, "\nNot measured:\n");
            for m in &missing {
                let _ = writeln!(md, "- {m}");
            }
        }
        print!("{md}");
        let out = root().join("out");
        std::fs::create_dir_all(&out)
            .map_err(|e| format!("cannot create {}: {e}", out.display()))?;
        let file = out.join("bench.md");
        std::fs::write(&file, &md).map_err(|e| format!("cannot write {}: {e}", file.display()))?;
        eprintln!("bench: wrote {}", file.display());
        Ok(())
    }

    /// Three significant digits, whatever the size.
    fn fmt3(x: f64) -> String {
        if !x.is_finite() {
            return "-".into();
        }
        let digits = (2 - x.abs().log10().floor() as i32).clamp(0, 6) as usize;
        format!("{x:.digits$}")
    }

    /// The ratios of the chains: cosim against libcosim per N, and the linearity of cosim's
    /// cost in N.
    fn scale_figures(chains: &[Chain]) -> Vec<Figure> {
        let mut figures = Vec::new();
        for c in chains {
            if !c.libcosim.is_empty() {
                figures.push(figure(
                    format!("chain of {}: cosim step loop / libcosim, per FMU-step", c.n),
                    ratio(&c.step_loop, &c.libcosim),
                    Target::AtMost(1.0 / 3.0),
                    "wall time of the steps, loading outside the clock in both",
                ));
            }
        }
        let first = chains.first();
        let last = chains.last();
        if let (Some(a), Some(b)) = (first, last) {
            let per = |c: &Chain, v: &[f64]| -> Vec<f64> {
                v.iter().map(|s| s / (c.n as f64 * chain_steps())).collect()
            };
            figures.push(figure(
                format!("cosim step loop per FMU-step, N = {} / N = {}", b.n, a.n),
                ratio(&per(b, &b.step_loop), &per(a, &a.step_loop)),
                Target::None,
                "1 if the cost grows linearly with N",
            ));
        }
        // The marginal cost of one more FMU, from the two longest chains and from the two
        // shortest beyond one: equal if the growth is linear.
        if chains.len() >= 4 {
            let slope = |lo: &Chain, hi: &Chain| {
                (median(&hi.step_loop) - median(&lo.step_loop))
                    / ((hi.n - lo.n) as f64 * chain_steps())
            };
            let (n0, n1) = (&chains[0], &chains[2]);
            let (m0, m1) = (&chains[chains.len() - 2], &chains[chains.len() - 1]);
            let r = slope(m0, m1) / slope(n0, n1);
            figures.push(figure(
                format!(
                    "cosim marginal cost of an FMU-step, N {}..{} / N {}..{}",
                    m0.n, m1.n, n0.n, n1.n
                ),
                Ratio {
                    median: r,
                    min: f64::NAN,
                    max: f64::NAN,
                    runs: "of medians".into(),
                },
                Target::None,
                format!(
                    "{:.0} ns and {:.0} ns: 1 if linear",
                    slope(m0, m1) * 1e9,
                    slope(n0, n1) * 1e9
                ),
            ));
        }
        figures
    }

    fn write_chains(md: &mut String, chains: &[Chain], libcosim: Option<&str>, fmpy: Option<&str>) {
        let steps = chain_steps();
        let _ = writeln!(
            md,
            "\n## Scale: chains of N test FMUs\n\nN Dahlquist test FMUs (`x' = lambda x + u`, \
             tests/fmus) in series, `d1.x -> d2.u -> ... -> dN.x`, one SSP per N written by the \
             master's SSP writer, 0..{CHAIN_STOP} s at h = {CHAIN_STEP} s ({steps} steps; fmpy \
             takes one more). Cost per FMU-step = median seconds / (N x steps), in ns. \
             `cosim run`: the whole command, CSV of every output to a file. Step loop: \
             `algorithm::run` in-process, Gauss-Seidel, the FMUs instantiated with \
             loggingOn = false (cosim's default) or true (as libcosim instantiates them, which \
             turns on the FMUs' trace of every call). libcosim (libcosimpy 0.0.6, its C++ \
             fixed-step master, which steps the FMUs on a pool of worker threads): \
             `simulate_until` with a last-value observer, loading outside the clock; its CPU \
             time (all threads) beside it. fmpy: `simulate_ssp` whole.\n"
        );
        let _ = writeln!(
            md,
            "| N | load | runs | cosim run | step loop | step loop CPU | step loop, loggingOn | libcosim | libcosim CPU | fmpy simulate_ssp |"
        );
        let _ = writeln!(
            md,
            "| ---: | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
        );
        for c in chains {
            let cell = |v: &[f64], steps: f64| {
                if v.is_empty() {
                    "-".to_string()
                } else {
                    let lo = v.iter().copied().fold(f64::NAN, f64::min);
                    let hi = v.iter().copied().fold(f64::NAN, f64::max);
                    let k = 1e9 / (c.n as f64 * steps);
                    format!(
                        "{:.0} ({:.0}..{:.0})",
                        per_fmu_step(v, c.n, steps),
                        lo * k,
                        hi * k
                    )
                }
            };
            let _ = writeln!(
                md,
                "| {} | {} | {}/{}/{} | {} | {} | {} | {} | {} | {} | {} |",
                c.n,
                c.load,
                c.step_loop.len(),
                c.libcosim.len(),
                c.fmpy.len(),
                cell(&c.command, steps),
                cell(&c.step_loop, steps),
                cell(&c.step_loop_cpu, steps),
                cell(&c.logging_loop, steps),
                cell(&c.libcosim, steps),
                cell(&c.libcosim_cpu, steps),
                cell(&c.fmpy, steps + 1.0),
            );
        }
        let _ = writeln!(
            md,
            "\nCells: median (min..max) ns per FMU-step; runs: cosim / libcosim / fmpy."
        );
        if let Some(e) = libcosim {
            let _ = writeln!(md, "\nlibcosim: not measured or incomplete: {e}");
        }
        if let Some(cap) = fmpy {
            let _ = writeln!(md, "\n{cap}.");
        }
    }

    /// Issue 26: what our two FMUs cost per step, fmi2DoStep and the exchange (the host's
    /// importer calls included), against the monolithic twin's step for the same physics, in
    /// callgrind's instruction counts, which do not depend on the machine's load. The
    /// `step_cost` binary (experiments) runs either loop; each step's calls are functions of
    /// their own there, whose inclusive counts are summed and divided by the steps.
    mod step_cost {
        use std::path::Path;
        use std::process::Command;

        use super::{figure, root, tempfile_dir, Figure, Ratio, Target};

        const STEPS: u32 = 10_000;
        const FMU_PARTS: [&str; 4] = [
            "plant_outputs",
            "controller_exchange",
            "plant_step",
            "controller_step",
        ];
        const NAME: &str = "our FMUs' step / the twin's step (callgrind instructions)";
        const TARGET: f64 = 1.2;

        pub(super) fn ratio_figure() -> Figure {
            let unmeasured = |note: String| {
                let ratio = Ratio {
                    median: f64::NAN,
                    min: f64::NAN,
                    max: f64::NAN,
                    runs: "-".into(),
                };
                figure(NAME, ratio, Target::None, note)
            };
            let found = Command::new("valgrind").arg("--version").output();
            if !found.is_ok_and(|o| o.status.success()) {
                return unmeasured(format!("skipped: valgrind not found (target {TARGET})"));
            }
            match measure() {
                Ok((fmus, twin)) => {
                    let r = fmus / twin;
                    let ratio = Ratio {
                        median: r,
                        min: r,
                        max: r,
                        runs: "1 count each".into(),
                    };
                    figure(
                        NAME,
                        ratio,
                        Target::AtMost(TARGET),
                        format!(
                            "fig6, h = 1 ms, {STEPS} steps: {fmus:.0} against {twin:.0} \
                             instructions per step; final q1 equal bit for bit"
                        ),
                    )
                }
                Err(e) => unmeasured(format!("not measured: {e}")),
            }
        }

        /// Instructions per step through the FMUs and in the twin.
        fn measure() -> Result<(f64, f64), String> {
            let binary = crate::target_dir()?.join("release").join("step_cost");
            let scratch = tempfile_dir()?;
            let out = scratch.join("step_cost.callgrind");
            let fmu_dir = root().join("target").join("fmu");
            let (fmus, q1_fmus) = count(&binary, &out, "fmus", &fmu_dir, &FMU_PARTS)?;
            let (twin, q1_twin) = count(&binary, &out, "monolithic", &fmu_dir, &["monolithic"])?;
            let _ = std::fs::remove_file(&out);
            if q1_fmus != q1_twin {
                return Err(format!(
                    "the FMUs and the twin disagree: final q1 {q1_fmus} vs {q1_twin}"
                ));
            }
            Ok((fmus / f64::from(STEPS), twin / f64::from(STEPS)))
        }

        /// The summed inclusive counts of `step_cost::<part>` for `parts` in one run of
        /// `step_cost <mode>`, with the final q1 it printed.
        fn count(
            binary: &Path,
            out: &Path,
            mode: &str,
            fmu_dir: &Path,
            parts: &[&str],
        ) -> Result<(f64, String), String> {
            let symbols: Vec<String> = parts.iter().map(|p| format!("step_cost::{p}")).collect();
            let (counts, q1) = counts(binary, out, mode, fmu_dir, &symbols)?;
            let mut total = 0.0;
            for (part, cost) in parts.iter().zip(counts) {
                total +=
                    cost.ok_or_else(|| format!("no step_cost::{part} in callgrind's counts"))?;
            }
            Ok((total, q1))
        }

        /// The inclusive count of each of `symbols` (a path such as
        /// `plant_fmu::integrator::advance`; `None` where callgrind lists none) in one run of
        /// `step_cost <mode>`, with the final q1 it printed.
        fn counts(
            binary: &Path,
            out: &Path,
            mode: &str,
            fmu_dir: &Path,
            symbols: &[String],
        ) -> Result<(Vec<Option<f64>>, String), String> {
            let run = Command::new("valgrind")
                .arg("--tool=callgrind")
                .arg(format!("--callgrind-out-file={}", out.display()))
                .arg(binary)
                .args([mode, &STEPS.to_string()])
                .arg(fmu_dir)
                .output()
                .map_err(|e| format!("cannot run valgrind: {e}"))?;
            let stdout = String::from_utf8_lossy(&run.stdout);
            let q1 = stdout
                .lines()
                .find_map(|l| l.strip_prefix("final q1 = "))
                .filter(|_| run.status.success())
                .ok_or_else(|| {
                    format!(
                        "step_cost {mode} failed: {}",
                        String::from_utf8_lossy(&run.stderr).trim()
                    )
                })?
                .to_string();
            let annotated = Command::new("callgrind_annotate")
                .args(["--inclusive=yes", "--threshold=100"])
                .arg(out)
                .output()
                .map_err(|e| format!("cannot run callgrind_annotate: {e}"))?;
            let text = String::from_utf8_lossy(&annotated.stdout);
            let found = symbols
                .iter()
                .map(|symbol| {
                    let symbol = format!(":{symbol}");
                    text.lines().find_map(|l| {
                        let mut words = l.split_whitespace();
                        let n = words.next()?.replace(',', "").parse::<f64>().ok()?;
                        words.any(|w| w.ends_with(&symbol)).then_some(n)
                    })
                })
                .collect();
            Ok((found, q1))
        }

        /// Where the FMUs' step goes against the twin's, part by part: `out/bench-step-cost.md`.
        pub(super) fn section() -> Result<String, String> {
            use std::fmt::Write as _;
            let binary = crate::target_dir()?.join("release").join("step_cost");
            let scratch = tempfile_dir()?;
            let out = scratch.join("step_cost.callgrind");
            let fmu_dir = root().join("target").join("fmu");
            let owned = |v: &[&str]| v.iter().map(|s| (*s).to_string()).collect::<Vec<_>>();
            let fmus = owned(&[
                "step_cost::plant_outputs",
                "step_cost::controller_exchange",
                "step_cost::plant_step",
                "step_cost::controller_step",
                "plant_fmu::integrator::advance",
                "controller::sampled::Controller::output_with_reference_into",
            ]);
            let twin = owned(&[
                "step_cost::monolithic",
                "plant_fmu::integrator::advance",
                "controller::sampled::Controller::output",
                "controller::sampled::Controller::reference",
                "controller::sampled::Controller::step_with_output",
            ]);
            let measured = counts(&binary, &out, "fmus", &fmu_dir, &fmus)
                .and_then(|f| counts(&binary, &out, "monolithic", &fmu_dir, &twin).map(|t| (f, t)));
            let _ = std::fs::remove_dir_all(&scratch);
            let ((f, q1_fmus), (t, q1_twin)) = measured?;
            if q1_fmus != q1_twin {
                return Err(format!(
                    "the FMUs and the twin disagree: final q1 {q1_fmus} vs {q1_twin}"
                ));
            }
            let per = |c: Option<f64>| c.map(|c| c / f64::from(STEPS));
            let need = |c: Option<f64>, what: &str| {
                per(c).ok_or_else(|| format!("no {what} in callgrind's counts"))
            };
            let [outputs, exchange, plant_step, controller_step] =
                [0, 1, 2, 3].map(|i| need(f[i], &fmus[i]));
            let (outputs, exchange, plant_step, controller_step) =
                (outputs?, exchange?, plant_step?, controller_step?);
            let twin_total = need(t[0], &twin[0])?;
            let twin_law = [2, 3, 4].iter().map(|&i| per(t[i])).sum::<Option<f64>>();
            let text = |c: Option<f64>| c.map_or("-".to_string(), |c| format!("{c:.0}"));
            let ratio = |a: Option<f64>, b: Option<f64>| match (a, b) {
                (Some(a), Some(b)) if b > 0.0 => format!("{:.3}", a / b),
                _ => "-".to_string(),
            };
            let mut md = String::new();
            let _ = writeln!(
                md,
                "# Our FMUs' step against the twin's\n\nInstructions per step counted by \
                 callgrind (which the machine's load does not change), fig6, h = 1 ms, {STEPS} \
                 steps, inclusive of everything each part calls; `step_cost fmus` against \
                 `step_cost monolithic` (experiments/src/bin/step_cost.rs), final q1 equal bit \
                 for bit ({q1_fmus}).\n"
            );
            let _ = writeln!(md, "| part | FMUs | twin | FMUs / twin |");
            let _ = writeln!(md, "| --- | ---: | ---: | ---: |");
            let total = outputs + exchange + plant_step + controller_step;
            let controller = exchange + controller_step;
            let plant_physics = (per(f[4]), per(t[1]));
            let rows: [(&str, Option<f64>, Option<f64>); 6] = [
                (
                    "plant: fmi2SetReal of tau, fmi2DoStep (twin: `integrator::advance`)",
                    Some(plant_step),
                    per(t[1]),
                ),
                (
                    "of which the physics, `plant_fmu::integrator::advance`",
                    plant_physics.0,
                    plant_physics.1,
                ),
                (
                    "controller: fmi2SetReal of q, dq, fmi2GetReal of its 10 outputs, \
                     fmi2DoStep (twin: `Controller::output`, `reference`, `step_with_output`)",
                    Some(controller),
                    twin_law,
                ),
                (
                    "of which the law, `Controller::output_with_reference_into` (twin: \
                     `output` + `reference`)",
                    per(f[5]),
                    [2, 3].iter().map(|&i| per(t[i])).sum::<Option<f64>>(),
                ),
                (
                    "plant: fmi2GetReal of q, dq (the twin reads its state)",
                    Some(outputs),
                    None,
                ),
                (
                    "the whole step (twin: its loop, recording included)",
                    Some(total),
                    Some(twin_total),
                ),
            ];
            for (name, a, b) in rows {
                let _ = writeln!(
                    md,
                    "| {name} | {} | {} | {} |",
                    text(a),
                    text(b),
                    ratio(a, b)
                );
            }
            let whole = total / twin_total;
            let verdict = if whole <= TARGET { "met" } else { "NOT met" };
            let _ = writeln!(
                md,
                "\nThe whole step through the FMUs against the twin's: {whole:.3} \
                 (target at most {TARGET}: {verdict})."
            );
            Ok(md)
        }
    }

    /// The floor of hosting (issue 26): `cosim run` against a bare C host (xtask/src/bare_host.c)
    /// that makes per step only the calls a Gauss-Seidel master must make, on the same job:
    /// both FMUs, fig6, 10^6 steps of 1 ms, the final q1 alone recorded.
    mod hosting {
        use std::fmt::Write as _;
        use std::path::{Path, PathBuf};
        use std::process::{Command, Stdio};
        use std::time::Instant;

        use master::importer::library::PLATFORM;
        use master::importer::Fmu;
        use master::ssp::{ParameterValue, Ssp};

        use super::{cosim_binary, experiment, fmt3, ms, ratio, root, ssp, Ratio, Sample, STEP};

        const SET: &str = "fig6";
        const STOP: f64 = super::LONG_STOP;
        const WARMUP: usize = 1;
        const PAIRS: usize = 7;

        /// The seconds of each host, pair by pair, and the final q1 both gave.
        pub(super) struct Hosting {
            pub cosim: Vec<f64>,
            pub bare: Vec<f64>,
            pub q1: f64,
        }

        impl Hosting {
            pub(super) fn ratio(&self) -> Ratio {
                ratio(&self.cosim, &self.bare)
            }
        }

        fn fmu(file: &str) -> Result<Fmu, String> {
            let path = root().join("target").join("fmu").join(file);
            Fmu::load(&path).map_err(|e| format!("{}: {e}", path.display()))
        }

        fn library(fmu: &Fmu) -> String {
            let file = format!("{}.so", fmu.model_identifier());
            let path = fmu
                .archive()
                .root()
                .join("binaries")
                .join(PLATFORM)
                .join(file);
            path.display().to_string()
        }

        fn vrs(fmu: &Fmu, names: &[&str]) -> Result<String, String> {
            let mut out = Vec::new();
            for name in names {
                out.push(
                    fmu.value_reference(name)
                        .map_err(|e| e.to_string())?
                        .to_string(),
                );
            }
            Ok(out.join(","))
        }

        /// The bare host's arguments after its path: the grid, both FMUs, the value
        /// references and the parameter set's values (Rust's shortest round-trip text, which
        /// C's strtod reads back to the same double).
        fn arguments(plant: &Fmu, ctrl: &Fmu, steps: u64) -> Result<Vec<String>, String> {
            let system = Ssp::open(&ssp()).map_err(|e| e.to_string())?;
            if !system.bindings.is_empty() {
                return Err(
                    "the SSP has parameter bindings, which the bare host does not apply".into(),
                );
            }
            let set = system
                .parameter_set(SET)
                .ok_or_else(|| format!("the SSP has no parameter set {SET}"))?;
            let mut args = vec![steps.to_string(), format!("{STEP:?}"), format!("{STOP:?}")];
            for f in [plant, ctrl] {
                args.extend([library(f), f.guid().to_string(), f.resource_uri()]);
            }
            let joints = ["q1", "q2", "dq1", "dq2"];
            args.push(vrs(plant, &["q1", "q2", "dq1", "dq2", "x", "y"])?);
            args.push(vrs(plant, &["tau1", "tau2"])?);
            args.push(vrs(ctrl, &joints)?);
            args.push(vrs(
                ctrl,
                &[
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
            )?);
            for p in &set.set.parameters {
                let name = p
                    .name
                    .strip_prefix("controller.")
                    .ok_or_else(|| format!("{SET}: {} is not the controller's", p.name))?;
                let vr = ctrl.value_reference(name).map_err(|e| e.to_string())?;
                args.push(match &p.value {
                    ParameterValue::Real { value, .. } => format!("r:{vr}={value:?}"),
                    ParameterValue::Integer(i) => format!("i:{vr}={i}"),
                    other => return Err(format!("{SET}: {} is a {}", p.name, other.type_name())),
                });
            }
            Ok(args)
        }

        /// Wall seconds of one run and the last line it printed.
        fn timed(command: &mut Command) -> Result<(f64, String), String> {
            let started = Instant::now();
            let out = command
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .output()
                .map_err(|e| format!("cannot start {command:?}: {e}"))?;
            let seconds = started.elapsed().as_secs_f64();
            if !out.status.success() {
                return Err(format!(
                    "{command:?} failed: {}",
                    String::from_utf8_lossy(&out.stderr).trim()
                ));
            }
            let stdout = String::from_utf8_lossy(&out.stdout);
            Ok((seconds, stdout.lines().last().unwrap_or("").to_string()))
        }

        fn parse(text: &str, what: &str) -> Result<f64, String> {
            text.trim()
                .parse::<f64>()
                .map_err(|e| format!("{what}: cannot read `{text}` as a number: {e}"))
        }

        /// The last q1 of cosim's CSV (`time,plant.q1`).
        fn csv_q1(csv: &Path) -> Result<f64, String> {
            let text = std::fs::read_to_string(csv)
                .map_err(|e| format!("cannot read {}: {e}", csv.display()))?;
            let last = text.lines().last().unwrap_or("");
            let value = last.split(',').nth(1).unwrap_or("");
            parse(value, "cosim's last row")
        }

        pub(super) fn measure(scratch: &Path) -> Result<Hosting, String> {
            let binary: PathBuf = scratch.join("bare_host");
            let source = root().join("xtask").join("src").join("bare_host.c");
            let cc = Command::new("cc")
                .args(["-O2", "-o"])
                .arg(&binary)
                .arg(&source)
                .arg("-ldl")
                .output()
                .map_err(|e| format!("cannot run cc: {e}"))?;
            if !cc.status.success() {
                return Err(format!(
                    "cc {}: {}",
                    source.display(),
                    String::from_utf8_lossy(&cc.stderr).trim()
                ));
            }
            let steps = experiment(STOP, STEP).steps().map_err(|e| e.to_string())?;
            // The FMUs stay loaded (their unpacked files in place) while the host runs.
            let (plant, ctrl) = (fmu("TwoLinkArm.fmu")?, fmu("BacksteppingSMC.fmu")?);
            let args = arguments(&plant, &ctrl, steps)?;
            let csv = scratch.join("hosting.csv");
            let mut hosting = Hosting {
                cosim: Vec::new(),
                bare: Vec::new(),
                q1: f64::NAN,
            };
            for i in 0..WARMUP + PAIRS {
                let (c, _) = timed(
                    Command::new(cosim_binary()?)
                        .arg("run")
                        .arg(ssp())
                        .args(["--parameter-set", SET])
                        .args([
                            "--stop",
                            &format!("{STOP:?}"),
                            "--step",
                            &format!("{STEP:?}"),
                        ])
                        .args(["--output-interval", "1", "--variables", "plant.q1", "--out"])
                        .arg(&csv),
                )?;
                let (b, printed) = timed(Command::new(&binary).args(&args))?;
                let (q_cosim, q_bare) = (csv_q1(&csv)?, parse(&printed, "the bare host")?);
                // The ratio means something only if both hosts computed the same thing.
                if q_cosim.to_bits() != q_bare.to_bits() {
                    return Err(format!(
                        "cosim and the bare C host disagree: final q1 {q_cosim:?} vs {q_bare:?}"
                    ));
                }
                hosting.q1 = q_cosim;
                if i >= WARMUP {
                    hosting.cosim.push(c);
                    hosting.bare.push(b);
                }
            }
            Ok(hosting)
        }

        pub(super) const NAME: &str = "whole `cosim run` / the bare C host, 10^6 steps";

        pub(super) fn note(h: &Hosting) -> String {
            format!(
                "fig6, h = 1 ms, q1 alone recorded, both subprocesses start to exit; final q1 \
                 equal bit for bit ({:?})",
                h.q1
            )
        }

        /// The rows of the two hosts' seconds.
        pub(super) fn table(md: &mut String, h: &Hosting) {
            let _ = writeln!(md, "| host | runs | median [ms] | min [ms] | max [ms] |");
            let _ = writeln!(md, "| --- | ---: | ---: | ---: | ---: |");
            for (name, seconds) in [
                (
                    "`cosim run ArmControl.ssp --parameter-set fig6 --stop 1000 --step 1e-3 \
                     --output-interval 1 --variables plant.q1 --out F`",
                    &h.cosim,
                ),
                ("bare C host (xtask/src/bare_host.c)", &h.bare),
            ] {
                let s = Sample {
                    name: String::new(),
                    seconds: seconds.clone(),
                    note: String::new(),
                };
                let _ = writeln!(
                    md,
                    "| {name} | {} | {} | {} | {} |",
                    seconds.len(),
                    ms(s.median()),
                    ms(s.min()),
                    ms(s.max())
                );
            }
            let r = h.ratio();
            let _ = writeln!(
                md,
                "\ncosim / bare host: median {} (min {}, max {}) over {}.",
                fmt3(r.median),
                fmt3(r.min),
                fmt3(r.max),
                r.runs
            );
        }

        pub(super) const WHAT: &str = "Per step the bare host makes fmi2GetReal of the plant's \
            6 outputs, fmi2SetReal of the controller's 4 inputs, fmi2GetReal of its 10 outputs, \
            fmi2SetReal of the plant's 2 inputs and the two fmi2DoStep, and records nothing; the \
            FMUs' binaries, GUIDs, value references and the fig6 values come from the FMUs and \
            the SSP. 1 warm-up pair, then the two hosts in alternation; the ratio is the median \
            of the ratios of the runs made together.";
    }

    /// The FMUs' step part by part against the twin's, to `out/bench-step-cost.md`.
    fn measure_step_cost_section() -> TaskResult {
        eprintln!("bench: FMU step against the twin's, under callgrind");
        let md = step_cost::section()?;
        print!("{md}");
        let out = root().join("out");
        std::fs::create_dir_all(&out)
            .map_err(|e| format!("cannot create {}: {e}", out.display()))?;
        let file = out.join("bench-step-cost.md");
        std::fs::write(&file, &md).map_err(|e| format!("cannot write {}: {e}", file.display()))?;
        eprintln!("bench: wrote {}", file.display());
        Ok(())
    }

    /// `--isolate --adaptive` against `--isolate` over the same points (issue 26 item 3),
    /// to `out/bench-isolate-adaptive.md`. The adaptive run's tolerance is so loose that no
    /// pair is rejected and its longest step makes every pair two steps of half the output
    /// interval, the points the fixed-step run takes with that step: the ratio is what the
    /// estimate's third step, the saves and the restores cost through the child, the aim
    /// at most 2.
    fn measure_isolate_adaptive_section() -> TaskResult {
        const STOP: f64 = 10.0;
        const INTERVAL: f64 = 1e-3;
        const WARMUP: usize = 1;
        const PAIRS: usize = 7;
        let date = utc_now();
        let load_before = load_average();
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let scratch = tempfile_dir()?;
        let csv = scratch.join("isolate-adaptive.csv");
        let stats = scratch.join("isolate-adaptive.json");
        let half = format!("{:?}", INTERVAL / 2.0);
        let interval = format!("{INTERVAL:?}");
        let fixed_args: Vec<String> = ["--step", &half, "--output-interval", &interval]
            .map(String::from)
            .to_vec();
        let adaptive_args: Vec<String> = [
            "--step",
            &interval,
            "--adaptive",
            "1",
            "--max-step",
            &interval,
        ]
        .map(String::from)
        .to_vec();
        // Seconds, and the accepted steps from --stats (both runs must take the same).
        let run = |args: &[String]| -> Result<(f64, u64), String> {
            let mut command = Command::new(cosim_binary()?);
            command
                .arg("run")
                .arg(ssp())
                .args(["--stop", &format!("{STOP:?}"), "--isolate"])
                .args(args)
                .arg("--out")
                .arg(&csv)
                .arg("--stats")
                .arg(&stats);
            let t = time_command(&mut command)?;
            let text = std::fs::read_to_string(&stats)
                .map_err(|e| format!("cannot read {}: {e}", stats.display()))?;
            let steps = text
                .split("\"steps\": ")
                .nth(1)
                .and_then(|rest| rest.split(|c: char| !c.is_ascii_digit()).next())
                .and_then(|n| n.parse().ok())
                .ok_or_else(|| format!("no step count in {}", stats.display()))?;
            let _ = std::fs::remove_file(&csv);
            let _ = std::fs::remove_file(&stats);
            Ok((t, steps))
        };
        eprintln!("bench: `cosim run --isolate --adaptive` against `--isolate`, same points");
        let measured = (|| {
            let (mut fixed, mut adaptive) = (Vec::new(), Vec::new());
            for pair in 0..WARMUP + PAIRS {
                let (f, fixed_steps) = run(&fixed_args)?;
                let (a, adaptive_steps) = run(&adaptive_args)?;
                if fixed_steps != adaptive_steps {
                    return Err(format!(
                        "the runs took {fixed_steps} and {adaptive_steps} steps: not the same points"
                    ));
                }
                if pair >= WARMUP {
                    fixed.push(f);
                    adaptive.push(a);
                }
            }
            Ok::<_, String>((fixed, adaptive))
        })();
        let _ = std::fs::remove_dir_all(&scratch);
        let (fixed, adaptive) = measured?;
        let load_after = load_average();
        let mut md = String::new();
        let _ = writeln!(
            md,
            "# `--isolate --adaptive` against `--isolate` over the same points\n\n{date}; \
             {cores} CPUs; load average (1, 5, 15 min) {load_before} before, {load_after} \
             after. Release build of cosim, ArmControl.ssp, {STOP} s, rows every {interval} s, \
             both runs stepping {half} s ({WARMUP} warm-up pair, then {PAIRS} in \
             alternation, whole processes start to exit). The adaptive run, at RTOL 1 and \
             --max-step {interval}, rejects nothing and takes the same steps (checked with \
             --stats); per pair it adds the double step, every FMU's save and its two \
             restores.\n"
        );
        let _ = writeln!(md, "| run | runs | median [ms] | min [ms] | max [ms] |");
        let _ = writeln!(md, "| --- | ---: | ---: | ---: | ---: |");
        for (seconds, args) in [(&fixed, &fixed_args), (&adaptive, &adaptive_args)] {
            let s = Sample {
                name: String::new(),
                seconds: seconds.clone(),
                note: String::new(),
            };
            let _ = writeln!(
                md,
                "| `cosim run ArmControl.ssp --stop {STOP:?} --isolate {}` | {} | {} | {} | {} |",
                args.join(" "),
                seconds.len(),
                ms(s.median()),
                ms(s.min()),
                ms(s.max())
            );
        }
        let r = ratio(&adaptive, &fixed);
        let verdict = if r.median <= 2.0 { "met" } else { "NOT met" };
        let _ = writeln!(
            md,
            "\nadaptive / fixed: median {} (min {}, max {}) over {}; aim at most 2: {verdict}.",
            fmt3(r.median),
            fmt3(r.min),
            fmt3(r.max),
            r.runs
        );
        print!("{md}");
        let out = root().join("out");
        std::fs::create_dir_all(&out)
            .map_err(|e| format!("cannot create {}: {e}", out.display()))?;
        let file = out.join("bench-isolate-adaptive.md");
        std::fs::write(&file, &md).map_err(|e| format!("cannot write {}: {e}", file.display()))?;
        eprintln!("bench: wrote {}", file.display());
        Ok(())
    }

    /// The hosting floor alone, to `out/bench-hosting.md`.
    fn measure_hosting_section() -> TaskResult {
        let date = utc_now();
        let load_before = load_average();
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let scratch = tempfile_dir()?;
        eprintln!("bench: `cosim run` against the bare C host, 10^6 steps");
        let found = hosting::measure(&scratch);
        let _ = std::fs::remove_dir_all(&scratch);
        let found = found?;
        let load_after = load_average();
        let mut md = String::new();
        let _ = writeln!(
            md,
            "# The floor of hosting: cosim against a bare C host\n\n{date}; {cores} CPUs; load \
             average (1, 5, 15 min) {load_before} before, {load_after} after. Release build of \
             cosim, the host built with `cc -O2`. {}\n",
            hosting::WHAT
        );
        hosting::table(&mut md, &found);
        let _ = writeln!(md, "\n{}.", hosting::note(&found));
        print!("{md}");
        let out = root().join("out");
        std::fs::create_dir_all(&out)
            .map_err(|e| format!("cannot create {}: {e}", out.display()))?;
        let file = out.join("bench-hosting.md");
        std::fs::write(&file, &md).map_err(|e| format!("cannot write {}: {e}", file.display()))?;
        eprintln!("bench: wrote {}", file.display());
        Ok(())
    }

    /// A fresh scratch directory for the CSVs the commands write.
    fn tempfile_dir() -> Result<PathBuf, String> {
        let dir = std::env::temp_dir().join(format!("xtask-bench-{}", std::process::id()));
        std::fs::create_dir_all(&dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        Ok(dir)
    }

    /// The Python module (issue 16): runs per second of `cosim.sweep` on 1 and 2 Dask workers
    /// against `cosim sweep` with 1 and 2 threads (and `cosim.sweep` in-process), and what a
    /// `cosim.run` call costs beyond the same run through the Rust library. Its own section of
    /// out/bench.md, measured side by side in alternation as the rest; a failure is said there.
    mod python_module {
        use std::fmt::Write as _;
        use std::path::Path;
        use std::time::Instant;

        use master::results::FlatRecorder;
        use master::run::RunSpec;

        use super::{
            cosim_binary, fmt3, load_average, median, ratio, run_python, ssp, Ratio, STEP, STOP,
            SWEEP_RUNS,
        };
        use crate::python;

        /// Sweep measurements after one warm-up of every case.
        const SWEEP_REPS: usize = 3;
        /// The tiny run (10 steps) whose per-call cost is mostly the call's own; blocks of
        /// CALLS calls, Rust and Python in alternation.
        const TINY_STOP: f64 = 0.01;
        const BLOCKS: usize = 7;
        const CALLS: usize = 100;
        const FULL_CALLS: usize = 5;

        /// Prints one line per repetition: runs/s of cosim sweep (1, 2 threads), cosim.sweep
        /// on Dask (1, 2 workers), cosim.sweep in-process (1, 2 threads).
        const SWEEPS: &str = r#"
import logging, os, subprocess, sys, tempfile, time


def cluster(n):
    from dask.distributed import LocalCluster

    # Loopback only; one thread per worker process.
    return LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                        dashboard_address=None, silence_logs=logging.ERROR)


def main():
    import cosim
    from dask.distributed import Client

    binary, ssp, stop, step, runs, reps = sys.argv[1:7]
    stop, step, runs, reps = float(stop), float(step), int(runs), int(reps)
    sweep = dict(stop=stop, step=step, random={"controller.lambda": (40.0, 120.0)},
                 samples=runs, seed=1)
    scratch = tempfile.mkdtemp(prefix="xtask-bench-python-")
    flags = [binary, "sweep", ssp, "--stop", repr(stop), "--step", repr(step), "--random",
             "controller.lambda=40..120", "--seed", "1", "--samples", str(runs), "--quiet",
             "--out", os.path.join(scratch, "sweep.csv")]

    def timed(call):
        started = time.perf_counter()
        result = call()
        return runs / (time.perf_counter() - started), result

    with cluster(1) as c1, Client(c1) as one, cluster(2) as c2, Client(c2) as two:
        one.wait_for_workers(1, timeout=120)
        two.wait_for_workers(2, timeout=120)
        cases = [
            lambda: subprocess.run(flags + ["--threads", "1"], check=True),
            lambda: subprocess.run(flags + ["--threads", "2"], check=True),
            lambda: cosim.sweep(ssp, client=one, **sweep),
            lambda: cosim.sweep(ssp, client=two, **sweep),
            lambda: cosim.sweep(ssp, threads=1, **sweep),
            lambda: cosim.sweep(ssp, threads=2, **sweep),
        ]
        # The warm-up: the workers import the module and load the system; all compute the
        # same rows.
        results = [timed(c)[1] for c in cases]
        frames = results[2:]
        for f in frames[1:]:
            assert f.equals(frames[0]), "cosim.sweep gave other rows on Dask than in-process"
        assert (frames[0]["error"] == "").all(), "a run of the bench's sweep failed"
        for _ in range(reps):
            print(" ".join(repr(timed(c)[0]) for c in cases), flush=True)
    os.remove(flags[-1])
    os.rmdir(scratch)


# The worker processes start by importing this file: only the parent measures.
if __name__ == "__main__":
    main()
"#;

        /// Prints the seconds of each of CALLS calls of `cosim.run(ssp, stop=STOP)` after a
        /// warm-up, one per line.
        const CALLS_SCRIPT: &str = r#"
import sys, time
import cosim

ssp, stop, calls = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
for _ in range(3):
    cosim.run(ssp, stop=stop)
for _ in range(calls):
    started = time.perf_counter()
    cosim.run(ssp, stop=stop)
    print(time.perf_counter() - started)
"#;

        /// What `cosim.run(ssp, stop=stop)` does, through the library: open (unpack, load),
        /// plan, instantiate, run into memory, drop; its seconds.
        fn library_run(ssp: &Path, stop: f64) -> Result<f64, String> {
            let started = Instant::now();
            let mut prepared = RunSpec {
                stop: Some(stop),
                ..RunSpec::new(ssp)
            }
            .prepare()
            .map_err(|e| e.to_string())?;
            let rows = usize::try_from(prepared.rows()).map_err(|e| e.to_string())?;
            let mut recorder = FlatRecorder::with_capacity(&prepared.columns, rows);
            let mut slaves = prepared.instantiate().map_err(|e| e.to_string())?;
            prepared
                .run(&mut slaves, &mut recorder)
                .map_err(|e| e.to_string())?;
            drop(slaves);
            drop(prepared);
            Ok(started.elapsed().as_secs_f64())
        }

        /// Per-call medians of `blocks` blocks of `calls` calls each, Rust then Python.
        fn per_call(
            stop: f64,
            blocks: usize,
            calls: usize,
        ) -> Result<(Vec<f64>, Vec<f64>), String> {
            let ssp = ssp();
            let (mut rust, mut py) = (Vec::new(), Vec::new());
            for _ in 0..3 {
                library_run(&ssp, stop)?;
            }
            for _ in 0..blocks {
                let block = (0..calls)
                    .map(|_| library_run(&ssp, stop))
                    .collect::<Result<Vec<_>, _>>()?;
                rust.push(median(&block));
                let lines = run_python(
                    CALLS_SCRIPT,
                    &[
                        ssp.display().to_string(),
                        format!("{stop:?}"),
                        calls.to_string(),
                    ],
                )?;
                let block: Vec<f64> = lines.iter().filter_map(|l| l.first().copied()).collect();
                if block.len() != calls {
                    return Err(format!("cosim.run timed {} calls of {calls}", block.len()));
                }
                py.push(median(&block));
            }
            Ok((rust, py))
        }

        fn row(md: &mut String, name: &str, r: &Ratio, note: &str) {
            let _ = writeln!(
                md,
                "| {name} | {} | {} | {} | {} | {note} |",
                fmt3(r.median),
                fmt3(r.min),
                fmt3(r.max),
                r.runs
            );
        }

        fn measure(md: &mut String) -> Result<(), String> {
            python::install_module("release")?;
            eprintln!(
                "bench: cosim.sweep on 1 and 2 Dask workers against cosim sweep, {SWEEP_RUNS} \
                 runs, 1 warm-up + {SWEEP_REPS}"
            );
            let lines = run_python(
                SWEEPS,
                &[
                    cosim_binary()?.display().to_string(),
                    ssp().display().to_string(),
                    format!("{STOP:?}"),
                    format!("{STEP:?}"),
                    SWEEP_RUNS.to_string(),
                    SWEEP_REPS.to_string(),
                ],
            )?;
            if lines.len() != SWEEP_REPS || lines.iter().any(|l| l.len() != 6) {
                return Err(format!("the sweep script printed {lines:?}"));
            }
            let case = |i: usize| lines.iter().map(|l| l[i]).collect::<Vec<f64>>();
            let (cli1, cli2, dask1, dask2, local1, local2) =
                (case(0), case(1), case(2), case(3), case(4), case(5));
            eprintln!(
                "bench: cosim.run against the Rust library, {BLOCKS} blocks of {CALLS} tiny runs \
                 and of {FULL_CALLS} full ones"
            );
            let (tiny_rust, tiny_py) = per_call(TINY_STOP, BLOCKS, CALLS)?;
            let (full_rust, full_py) = per_call(STOP, BLOCKS, FULL_CALLS)?;
            let overhead: Vec<f64> = tiny_py.iter().zip(&tiny_rust).map(|(p, r)| p - r).collect();

            let _ = writeln!(
                md,
                "| ratio | median | min | max | of | notes |\n| --- | ---: | ---: | ---: | --- | --- |"
            );
            row(
                md,
                "cosim.sweep runs/s, 2 Dask workers / 1 Dask worker",
                &ratio(&dask2, &dask1),
                "the speed-up from 1 to 2 local workers (LocalCluster, one thread each)",
            );
            row(
                md,
                "`cosim sweep` runs/s, 2 threads / 1 thread",
                &ratio(&cli2, &cli1),
                "the same sweep on the command line",
            );
            row(
                md,
                "cosim.sweep on 1 Dask worker / `cosim sweep --threads 1`",
                &ratio(&dask1, &cli1),
                "runs/s",
            );
            row(
                md,
                "cosim.sweep on 2 Dask workers / `cosim sweep --threads 2`",
                &ratio(&dask2, &cli2),
                "runs/s",
            );
            row(
                md,
                "cosim.sweep in-process, 1 thread / `cosim sweep --threads 1`",
                &ratio(&local1, &cli1),
                "runs/s",
            );
            row(
                md,
                "cosim.sweep in-process, 2 threads / `cosim sweep --threads 2`",
                &ratio(&local2, &cli2),
                "runs/s",
            );
            row(
                md,
                &format!("cosim.run / the Rust library, {TINY_STOP} s (10 steps), per call"),
                &ratio(&tiny_py, &tiny_rust),
                &format!(
                    "Python's own cost per call: {:.0} us (median; {:.0} to {:.0}) of {:.0} us",
                    median(&overhead) * 1e6,
                    overhead.iter().copied().fold(f64::NAN, f64::min) * 1e6,
                    overhead.iter().copied().fold(f64::NAN, f64::max) * 1e6,
                    median(&tiny_py) * 1e6
                ),
            );
            row(
                md,
                &format!("cosim.run / the Rust library, {STOP} s (10^4 steps), per call"),
                &ratio(&full_py, &full_rust),
                &format!("{:.1} ms per call through Python", median(&full_py) * 1e3),
            );
            let _ = writeln!(
                md,
                "\nSweeps: {SWEEP_RUNS} runs of the paper's system ({STOP} s at h = {STEP} s, \
                 `--random controller.lambda=40..120 --seed 1`), runs/s from the wall time of \
                 the whole call (`cosim sweep`: start to exit of the command, CSV included; \
                 `cosim.sweep`: the call, with the clusters started and warmed up before), the \
                 six cases in alternation, {SWEEP_REPS} times; the Dask and in-process results \
                 equal. Per call: each block's median of {CALLS} (tiny) or {FULL_CALLS} (full) \
                 calls, opening the SSP included in both, Rust and Python blocks in \
                 alternation, {BLOCKS} blocks.\n"
            );
            let _ = writeln!(
                md,
                "| case | runs/s median | min | max |\n| --- | ---: | ---: | ---: |"
            );
            for (name, rates) in [
                ("`cosim sweep --threads 1`", &cli1),
                ("`cosim sweep --threads 2`", &cli2),
                ("cosim.sweep, 1 Dask worker", &dask1),
                ("cosim.sweep, 2 Dask workers", &dask2),
                ("cosim.sweep in-process, 1 thread", &local1),
                ("cosim.sweep in-process, 2 threads", &local2),
            ] {
                let lo = rates.iter().copied().fold(f64::NAN, f64::min);
                let hi = rates.iter().copied().fold(f64::NAN, f64::max);
                let _ = writeln!(md, "| {name} | {:.1} | {lo:.1} | {hi:.1} |", median(rates));
            }
            Ok(())
        }

        /// The section of out/bench.md.
        pub(super) fn section() -> String {
            let mut md = String::new();
            let before = load_average();
            let _ = writeln!(md, "\n## The Python module (`cosim`, python/)\n");
            let mut table = String::new();
            match measure(&mut table) {
                Ok(()) => {
                    let _ = writeln!(
                        md,
                        "Load average {before} before, {} after.\n\n{table}",
                        load_average()
                    );
                }
                Err(e) => {
                    let _ = writeln!(md, "Not measured: {e}");
                }
            }
            md
        }
    }
}
