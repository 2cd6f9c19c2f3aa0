//! `cosim sweep`: the command line of a sweep over the library's [`master::sweep`]: its
//! flags, the progress shown while it runs, and the journal that keeps finished runs for
//! `--resume`.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use clap::builder::{PossibleValuesParser, TypedValueParser};

use crate::NanArg;
use master::algorithm::Algorithm;
use master::human::{self, Human};
use master::importer::{Interface, SolverKind};
use master::interrupt;
use master::results::{self as output, Kind, Output};
use master::run::{AdaptiveSpec, RunSpec};
use master::sweep::{
    error_field, header_line, parse_grid, parse_random, row_line, stopped, Design, MetricSpec,
    PreparedSweep, SweepPlan, SweepSpec,
};

/// The command line of `cosim sweep`.
#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// An `.ssp` archive or a directory holding SystemStructure.ssd (or a single `.fmu`).
    pub system: PathBuf,
    /// A grid axis, repeatable: `instance.variable=START:STOP:COUNT` (COUNT evenly spaced
    /// values, both ends included, e.g. controller.k2=10:40:4 is 10, 20, 30, 40) or
    /// `instance.variable=V1,V2,...`. The runs are every combination of the axes.
    #[arg(long = "grid", value_name = "NAME=START:STOP:COUNT")]
    pub grid: Vec<String>,
    /// A random parameter, repeatable: `instance.variable=LOW..HIGH`, drawn uniformly.
    /// With --grid too, every grid point runs with every random sample.
    #[arg(long = "random", value_name = "NAME=LOW..HIGH")]
    pub random: Vec<String>,
    /// How many random samples to draw (with --random).
    #[arg(long, value_name = "N", default_value_t = 16)]
    pub samples: usize,
    /// The seed of the random sample: the same seed gives the same runs.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// A sweep file, read after the flags: lines `grid NAME=...`, `random NAME=...`,
    /// `samples N` and `seed S`; `#` starts a comment.
    #[arg(long, value_name = "FILE")]
    pub file: Option<PathBuf>,
    /// The results CSV: one row per run with its parameters, its metrics and an `error`
    /// column (empty for a run that completed).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Stop time [s]; default: the DefaultExperiment's stopTime.
    #[arg(long, allow_negative_numbers = true, value_name = "T")]
    pub stop: Option<f64>,
    /// Communication step size h [s]; must divide stop - start into whole steps.
    #[arg(long, allow_negative_numbers = true, value_name = "H")]
    pub step: Option<f64>,
    /// Start time t0 [s]; default: the DefaultExperiment's startTime, else 0.
    #[arg(long, allow_negative_numbers = true, value_name = "T0")]
    pub start: Option<f64>,
    /// A parameter set from the SSP's resources/ applied to every run, before the swept values.
    #[arg(long, value_name = "NAME")]
    pub parameter_set: Option<String>,
    /// A fixed parameter for every run, after any parameter set; repeatable.
    #[arg(long = "param", value_name = "INSTANCE.NAME=VALUE")]
    pub params: Vec<String>,
    /// That component steps every H [s], a whole multiple of --step, as for `cosim run`;
    /// repeatable.
    #[arg(long = "step-of", value_name = "INSTANCE=H", value_parser = master::run::parse_step_of)]
    pub step_of: Vec<(String, f64)>,
    /// Timed actions on the system's variables in every run, as for `cosim run`
    /// (libcosim's scenario format, YAML or JSON).
    #[arg(long, value_name = "FILE.yml")]
    pub scenario: Option<PathBuf>,
    /// The coupling algorithm, as for `cosim run`: gauss-seidel or jacobi.
    #[arg(long, value_name = "ALGORITHM", default_value = Algorithm::GaussSeidel.name(),
          value_parser = PossibleValuesParser::new(Algorithm::NAMES).try_map(|s| s.parse::<Algorithm>()))]
    pub algorithm: Algorithm,
    /// The relative tolerance passed to every FMU, as for `cosim run`. Default: each FMU's
    /// DefaultExperiment tolerance, else none (a Model Exchange FMU's solver: else 1e-5).
    #[arg(long, value_name = "TOL")]
    pub tolerance: Option<f64>,
    /// The FMI interface every FMU runs through, as for `cosim run`: cs or me. Default: cs
    /// where the FMU offers it, else me.
    #[arg(long, value_name = "TYPE",
          value_parser = PossibleValuesParser::new(Interface::NAMES).try_map(|s| s.parse::<Interface>()))]
    pub interface_type: Option<Interface>,
    /// The solver of Model Exchange FMUs, as for `cosim run`: cvode (the default) or euler
    /// (forward Euler with --step as its fixed step).
    #[arg(long, value_name = "SOLVER",
          value_parser = PossibleValuesParser::new(SolverKind::NAMES).try_map(|s| s.parse::<SolverKind>()))]
    pub solver: Option<SolverKind>,
    /// Input extrapolation, as for `cosim run`: 0 (hold), 1 (linear) or 2 (quadratic).
    #[arg(long, value_name = "ORDER", default_value_t = 0,
          value_parser = master::algorithm::parse_extrapolation)]
    pub extrapolation: u8,
    #[command(flatten)]
    pub loops: crate::LoopArgs,
    /// Refused: a sweep's runs go side by side as fast as they can (`cosim run
    /// --real-time` paces one run).
    #[arg(long, value_name = "FACTOR", num_args = 0..=1, default_missing_value = "1")]
    pub real_time: Option<f64>,
    /// The error-controlled communication step, as for `cosim run`, with this relative
    /// tolerance; the rows the metrics are computed from stay on the --step grid, which
    /// is also the first step. Needs FMUs that can get and set their state.
    #[arg(long, value_name = "RTOL")]
    pub adaptive: Option<f64>,
    /// With --adaptive: the absolute tolerance [default: RTOL].
    #[arg(long, requires = "adaptive", value_name = "ATOL")]
    pub atol: Option<f64>,
    /// With --adaptive: the smallest communication step [s] [default: 1e-12 times the
    /// interval].
    #[arg(long, requires = "adaptive", value_name = "H")]
    pub min_step: Option<f64>,
    /// With --adaptive: the largest communication step [s] [default: half the step].
    #[arg(long, requires = "adaptive", value_name = "H")]
    pub max_step: Option<f64>,
    /// Pass h itself to every doStep instead of t_{k+1} - t_k, as for `cosim run` (for
    /// FMUs that refuse a step that is not exactly h). Not with --adaptive.
    #[arg(long)]
    pub constant_step: bool,
    /// What a NaN or infinite Real output does in a run, as for `cosim run`: `stop` fails
    /// that run (its row says why), `continue` records it and passes it on.
    #[arg(long, value_enum, value_name = "WHAT", default_value = "stop")]
    pub nan: NanArg,
    /// Worker threads; default: every available core.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Comma-separated columns whose peak |value| is reported [default, with neither
    /// --error nor --metric given: controller.tau1,controller.tau2, this project's torques].
    #[arg(long, value_delimiter = ',', value_name = "A.B,C.D")]
    pub torque: Option<Vec<String>>,
    /// Comma-separated tracking-error columns (q - qd) whose settling time and RMS are
    /// reported [default, with neither --torque nor --metric given:
    /// controller.err1,controller.err2]. A system without the default columns reports the
    /// final value of each output instead.
    #[arg(long, value_delimiter = ',', value_name = "A.B,C.D")]
    pub error: Option<Vec<String>>,
    /// A metric of variables, repeatable: KIND=NAME[,NAME...], KIND one of final, min, max,
    /// mean, rms (over the recorded points), peak_abs, settling_time (the first time after
    /// which |value| < --settling-band throughout); NAME as for `cosim run --variables`
    /// (an output or a connected input). Reported as NAME.KIND after the --torque and
    /// --error columns, which then default to none.
    #[arg(long = "metric", value_name = "KIND=NAME,...")]
    pub metrics: Vec<String>,
    /// The settling band of the settling-time metric: settled from the first time after
    /// which |error| < BAND throughout. (Until this version `cosim sweep` called this
    /// --tolerance, which now means what it means for `cosim run`.)
    #[arg(long, value_name = "BAND", default_value_t = 0.01)]
    pub settling_band: f64,
    /// The RMS error is taken over [T, stop].
    #[arg(long, value_name = "T", default_value_t = 2.0)]
    pub rms_from: f64,
    /// No progress bar and no summary on stderr.
    #[arg(long)]
    pub quiet: bool,
    /// Drive unconnected inputs from a CSV file, the same in every run, as `cosim run
    /// --input` does (see `cosim run --help`).
    #[arg(long, value_name = "FILE.csv")]
    pub input: Option<PathBuf>,
    /// Continue an interrupted sweep: the runs already in NAME.incomplete.csv (beside the
    /// --out file, where finished runs are written as they finish) are not run again, and
    /// the results file is the one an uninterrupted sweep would have written. The other
    /// arguments must be those of the interrupted sweep: NAME.incomplete.txt holds its
    /// settings (times, step, steps of components, algorithm, extrapolation, adaptive
    /// step, parameters, input, metrics), and a resume with others is refused, naming the first that differs.
    #[arg(long)]
    pub resume: bool,
}

/// Prints `[#####.....] done/total` on stderr, a line per tenth, where stderr is not a
/// terminal (so a log does not fill with carriage returns).
struct Tenths {
    started: Instant,
    last_tenth: usize,
}

impl Tenths {
    fn show(&mut self, done: usize, total: usize) {
        const WIDTH: usize = 30;
        let filled = WIDTH * done / total.max(1);
        let rate = done as f64 / self.started.elapsed().as_secs_f64().max(1e-9);
        let tenth = 10 * done / total.max(1);
        if tenth > self.last_tenth || done == total {
            self.last_tenth = tenth;
            eprintln!(
                "[{}{}] {done}/{total} runs, {rate:.1} runs/s",
                "#".repeat(filled),
                ".".repeat(WIDTH - filled)
            );
        }
    }
}

/// The progress of a sweep on stderr: a bar with the runs done, the rate and the time left
/// on a terminal, a line per tenth elsewhere, nothing with --quiet.
enum Progress {
    Quiet,
    Bar(indicatif::ProgressBar),
    Lines(Tenths),
}

impl Progress {
    fn new(quiet: bool, total: usize, done: usize) -> Progress {
        if quiet {
            return Progress::Quiet;
        }
        if !std::io::stderr().is_terminal() {
            return Progress::Lines(Tenths {
                started: Instant::now(),
                last_tenth: 10 * done / total.max(1),
            });
        }
        let bar = indicatif::ProgressBar::with_draw_target(
            Some(total as u64),
            indicatif::ProgressDrawTarget::stderr(),
        );
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "[{bar:30}] {pos}/{len} runs, {per_sec}, {eta} left",
        ) {
            bar.set_style(style.progress_chars("#>."));
        }
        bar.set_position(done as u64);
        bar.reset_eta();
        Progress::Bar(bar)
    }

    fn show(&mut self, done: usize, total: usize) {
        match self {
            Progress::Quiet => {}
            Progress::Bar(bar) => bar.set_position(done as u64),
            Progress::Lines(lines) => lines.show(done, total),
        }
    }

    /// A line of its own, above the bar.
    fn say(&self, line: &str) {
        match self {
            Progress::Quiet => {}
            Progress::Bar(bar) => bar.suspend(|| eprintln!("{line}")),
            Progress::Lines(_) => eprintln!("{line}"),
        }
    }

    fn end(&self) {
        if let Progress::Bar(bar) = self {
            bar.finish_and_clear();
        }
    }
}

/// Sweeps of more runs than this are announced with an estimate of their time and size.
pub const LARGE_SWEEP: usize = 100_000;

/// Why `cosim sweep` failed: its one-line message, and the signal that stopped it, if one
/// did (the command then exits with 128 + its number).
#[derive(Debug)]
pub struct SweepFailure {
    pub message: String,
    pub signal: Option<i32>,
    /// The results went to standard output (or a stream) whose reader closed it: the
    /// command ends quietly.
    pub closed_pipe: bool,
}

impl From<String> for SweepFailure {
    fn from(message: String) -> SweepFailure {
        SweepFailure {
            message,
            signal: None,
            closed_pipe: false,
        }
    }
}

/// What a sweep's runs depend on beyond the swept values (which the journal's lines hold
/// and `--resume` checks run by run): a line per flag as given, for `NAME.incomplete.txt`.
fn settings_text(args: &SweepArgs) -> String {
    let number = |v: Option<f64>| v.map_or("default".to_string(), |v| format!("{v:?}"));
    let mut text = String::from(
        "The settings of an interrupted cosim sweep, which --resume checks: the same \
         command with --resume continues it.\n",
    );
    let mut line = |key: &str, value: String| {
        text.push_str(&format!("{key}: {value}\n"));
    };
    line("system", args.system.display().to_string());
    line(
        "parameter-set",
        args.parameter_set.clone().unwrap_or_else(|| "none".into()),
    );
    line("param", args.params.join(" "));
    line("start", number(args.start));
    line("stop", number(args.stop));
    line("step", number(args.step));
    line("algorithm", args.algorithm.name().to_string());
    line("tolerance", number(args.tolerance));
    line(
        "interface-type",
        args.interface_type
            .map_or("default", Interface::name)
            .to_string(),
    );
    line(
        "solver",
        args.solver.map_or("default", SolverKind::name).to_string(),
    );
    line("extrapolation", args.extrapolation.to_string());
    // Written only when given, so that the journal of a sweep begun before these flags
    // existed still matches the same command on --resume.
    if args.constant_step {
        line("constant-step", "yes".into());
    }
    if let NanArg::Continue = args.nan {
        line("nan", "continue".into());
    }
    if !args.step_of.is_empty() {
        let given: Vec<String> = args
            .step_of
            .iter()
            .map(|(instance, h)| format!("{instance}={h:?}"))
            .collect();
        line("step-of", given.join(" "));
    }
    if let Some(file) = &args.scenario {
        line("scenario", file.display().to_string());
    }
    line("adaptive", number(args.adaptive));
    line("atol", number(args.atol));
    line("min-step", number(args.min_step));
    line("max-step", number(args.max_step));
    line(
        "input",
        args.input
            .as_ref()
            .map_or("none".to_string(), |p| p.display().to_string()),
    );
    // As the flags give them, defaults written out, as before --metric existed.
    if let Ok(metrics) = metric_spec(args) {
        line("torque", metrics.torque.join(","));
        line("error", metrics.error.join(","));
        if !metrics.metrics.is_empty() {
            line("metric", args.metrics.join(" "));
        }
    }
    line("settling-band", format!("{:?}", args.settling_band));
    line("rms-from", format!("{:?}", args.rms_from));
    text
}

/// The journal of a sweep: `NAME.incomplete.csv` beside the results file, the header then
/// one line per finished run in the order runs finish, each written (one `write`) as soon
/// as its run is done. A crash loses only the runs under way; `--resume` reads it back.
#[derive(Debug)]
struct Journal {
    path: PathBuf,
    /// `NAME.incomplete.txt`: the settings the runs were made with ([`settings_text`]),
    /// which `--resume` must match, or it would mix results of two experiments.
    settings: PathBuf,
    file: std::fs::File,
    /// Per run, its line once it is done.
    lines: Vec<Option<String>>,
    done: usize,
}

impl Journal {
    /// A new journal, with its settings file; an existing one is an interrupted sweep,
    /// which is not this run's to replace.
    fn create(
        path: &Path,
        settings_path: &Path,
        settings: &str,
        header: &str,
        runs: usize,
    ) -> Result<Journal, String> {
        let journal = Self::create_journal(path, header, runs, settings_path)?;
        let note = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(settings_path)
            .and_then(|mut note| note.write_all(settings.as_bytes()));
        if let Err(e) = note {
            // The journal was made just now, and is empty: nothing in it is worth keeping.
            drop(journal);
            let _ = std::fs::remove_file(path);
            return Err(if e.kind() == std::io::ErrorKind::AlreadyExists {
                format!(
                    "{} is in the way of this sweep's journal (left by an earlier run?): move it away",
                    settings_path.display()
                )
            } else {
                format!("{}: {e}", settings_path.display())
            });
        }
        Ok(journal)
    }

    fn create_journal(
        path: &Path,
        header: &str,
        runs: usize,
        settings: &Path,
    ) -> Result<Journal, String> {
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
            .map_err(|e| {
                if e.kind() == std::io::ErrorKind::AlreadyExists {
                    format!(
                        "{} holds the finished runs of an interrupted sweep: continue it with \
                         --resume, or move it away",
                        path.display()
                    )
                } else {
                    format!("{}: {e}", path.display())
                }
            })?;
        file.write_all(header.as_bytes())
            .map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(Journal {
            path: path.to_path_buf(),
            settings: settings.to_path_buf(),
            file,
            lines: vec![None; runs],
            done: 0,
        })
    }

    /// The journal of an interrupted sweep, checked against this one: the same columns,
    /// and every run in it with this sweep's values for that run. A last line cut short
    /// by a crash is dropped (its run is run again).
    fn resume(
        path: &Path,
        settings_path: &Path,
        settings: &str,
        header: &str,
        runs: &[Vec<f64>],
        names: &[String],
    ) -> Result<Journal, String> {
        let at = |e: std::io::Error| format!("{}: {e}", path.display());
        match std::fs::read_to_string(settings_path) {
            Ok(there) => {
                if let Some((was, is)) = there
                    .lines()
                    .zip(settings.lines())
                    .find(|(a, b)| a != b)
                    .or_else(|| {
                        (there.lines().count() != settings.lines().count())
                            .then_some(("(other settings)", "(these)"))
                    })
                {
                    return Err(format!(
                        "--resume: {} is the journal of a sweep with other settings ({was}, here {is}): \
                         resume it with the same flags, or move it away",
                        path.display()
                    ));
                }
            }
            // A journal without its settings (left by an older cosim) cannot be checked.
            Err(e) if e.kind() == std::io::ErrorKind::NotFound && path.exists() => eprintln!(
                "warning: {} is missing: the interrupted sweep's settings cannot be checked \
                 against these",
                settings_path.display()
            ),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(format!("{}: {e}", settings_path.display())),
        }
        let text = std::fs::read_to_string(path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                format!(
                    "--resume: {} does not exist: there is no interrupted sweep to continue",
                    path.display()
                )
            } else {
                at(e)
            }
        })?;
        let whole = text.rfind('\n').map_or(0, |i| i + 1);
        if !text.starts_with(header) {
            return Err(format!(
                "--resume: {} is not this sweep's: its columns differ from {}",
                path.display(),
                header.trim_end()
            ));
        }
        let mut lines: Vec<Option<String>> = vec![None; runs.len()];
        let mut done = 0;
        for (n, line) in text[header.len()..whole].lines().enumerate() {
            let differs = |why: String| {
                format!(
                    "--resume: {} line {}: {why}: it is not this sweep's journal",
                    path.display(),
                    n + 2
                )
            };
            let mut fields = line.split(',');
            let index: usize = fields
                .next()
                .and_then(|f| f.parse().ok())
                .filter(|&i| i < runs.len())
                .ok_or_else(|| differs(format!("no run of the {} runs", runs.len())))?;
            for (name, value) in names.iter().zip(&runs[index]) {
                let there = fields.next().unwrap_or("");
                if there != format!("{value:?}") {
                    return Err(differs(format!(
                        "run {index} has {name} = {there} there, {} here",
                        Human(*value)
                    )));
                }
            }
            if lines[index].is_none() {
                lines[index] = Some(format!("{line}\n"));
                done += 1;
            }
        }
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(at)?;
        if whole < text.len() {
            file.set_len(whole as u64).map_err(at)?;
        }
        if !settings_path.exists() {
            std::fs::write(settings_path, settings)
                .map_err(|e| format!("{}: {e}", settings_path.display()))?;
        }
        Ok(Journal {
            path: path.to_path_buf(),
            settings: settings_path.to_path_buf(),
            file,
            lines,
            done,
        })
    }

    fn record(&mut self, index: usize, line: String) -> std::io::Result<()> {
        self.file.write_all(line.as_bytes())?;
        if self.lines[index].is_none() {
            self.done += 1;
        }
        self.lines[index] = Some(line);
        Ok(())
    }
}

/// A sweep's runs and metrics as its arguments give them, judged before anything is loaded
/// or written: what `cosim sweep` runs, and what the Python module hands out in batches.
/// The sweep that `args` describe, as the library takes it: the base run as `cosim run`
/// would make it, the design read from the flags and then `--file`.
fn sweep_spec(args: &SweepArgs) -> Result<SweepSpec, String> {
    let mut design = Design {
        grid: args
            .grid
            .iter()
            .map(|g| parse_grid(g))
            .collect::<Result<_, _>>()?,
        random: args
            .random
            .iter()
            .map(|r| parse_random(r))
            .collect::<Result<_, _>>()?,
        samples: args.samples,
        seed: args.seed,
    };
    if let Some(file) = &args.file {
        design.read_file(file)?;
    }
    let base = RunSpec {
        parameter_set: args.parameter_set.clone(),
        params: args.params.clone(),
        start: args.start,
        stop: args.stop,
        step: args.step,
        tolerance: args.tolerance,
        algorithm: args.algorithm,
        extrapolation: args.extrapolation,
        adaptive: AdaptiveSpec::given(args.adaptive, args.atol, args.min_step, args.max_step),
        input: args.input.clone().into(),
        interface: args.interface_type,
        solver: args.solver,
        constant_step: args.constant_step,
        non_finite: args.nan.into(),
        step_of: args.step_of.clone(),
        scenario: args.scenario.clone(),
        loops: args.loops.settings(),
        real_time: args.real_time,
        ..RunSpec::new(&args.system)
    };
    Ok(SweepSpec {
        base,
        design,
        metrics: metric_spec(args)?,
        threads: args.threads,
    })
}

/// The metrics the flags ask for (see [`MetricSpec::from_flags`]).
fn metric_spec(args: &SweepArgs) -> Result<MetricSpec, String> {
    MetricSpec::from_flags(
        args.torque.clone(),
        args.error.clone(),
        &args.metrics,
        args.settling_band,
        args.rms_from,
    )
}

pub fn command(args: &SweepArgs) -> Result<(), SweepFailure> {
    let spec = sweep_spec(args)?;
    let plan = spec.plan().map_err(|e| e.to_string())?;
    // The destination is judged first, before anything is loaded, and the journal made
    // beside it before anything runs: a sweep must not finish its runs and then fail on a
    // directory it cannot write.
    let (kind, target) = output::classify(&args.out).map_err(|e| e.to_string())?;
    // Loaded before the journal is made: the metrics' columns (and so the header) depend on
    // what the system has. Nothing runs yet.
    let prepared = spec.prepare(plan).map_err(|e| e.to_string())?;
    let SweepPlan {
        names,
        runs,
        metrics,
        threads,
    } = prepared.plan.clone();
    // From here on Ctrl-C stops the sweep and keeps the finished runs.
    interrupt::install();
    let header = header_line(&names, &metrics);
    let (journal_path, settings_path) = output::incomplete_paths(&target);
    let settings = settings_text(args);
    let mut journal = match (kind, args.resume) {
        (Kind::Stdout | Kind::Stream, true) => {
            return Err(format!(
                "--resume needs the results in a file; {} is a stream",
                args.out.display()
            )
            .into())
        }
        // A stream gets the rows at the end, in run order; there is no journal beside it.
        (Kind::Stdout | Kind::Stream, false) => None,
        (_, false) => Some(Journal::create(
            &journal_path,
            &settings_path,
            &settings,
            &header,
            runs.len(),
        )?),
        (_, true) => Some(Journal::resume(
            &journal_path,
            &settings_path,
            &settings,
            &header,
            &runs,
            &names,
        )?),
    };
    let result = sweep_into(
        args,
        prepared,
        &names,
        &runs,
        &metrics,
        threads,
        &header,
        journal.as_mut(),
    );
    if result.as_ref().is_err_and(|e| e.signal.is_none()) {
        // A journal this run made and no run wrote to is not worth keeping.
        if let Some(j) = &journal {
            if !args.resume && j.done == 0 {
                let _ = std::fs::remove_file(&j.path);
                let _ = std::fs::remove_file(&j.settings);
            }
        }
    }
    result
}

/// The sweep proper, once its journal (if any) is open.
#[allow(clippy::too_many_arguments)]
fn sweep_into(
    args: &SweepArgs,
    prepared: PreparedSweep,
    names: &[String],
    runs: &[Vec<f64>],
    metrics: &MetricSpec,
    threads: usize,
    header: &str,
    mut journal: Option<&mut Journal>,
) -> Result<(), SweepFailure> {
    let width = metrics.names().len();
    let mut memory: Vec<Option<String>> = vec![None; runs.len()];
    let already = journal.as_ref().map_or(0, |j| j.done);
    let todo: Vec<usize> = (0..runs.len())
        .filter(|&i| journal.as_ref().is_none_or(|j| j.lines[i].is_none()))
        .collect();
    let mut progress = Progress::new(args.quiet, runs.len(), already);
    if runs.len() > LARGE_SWEEP && !args.quiet {
        eprintln!(
            "sweep: {} runs{}; estimating their time and size from the first ones",
            runs.len(),
            if already > 0 {
                format!(" ({already} done before)")
            } else {
                String::new()
            }
        );
    }
    // The estimate is made once this many runs are done.
    let sample = todo.len().min((2 * threads).max(8));
    let started = Instant::now();
    let mut finished = 0usize;
    let mut bytes = 0usize;
    let mut journal_error: Option<String> = None;
    // What the watchdog says if a run cannot be stopped (an FMU that hangs): the finished
    // runs are in the journal already.
    let done_count = std::sync::Arc::new(AtomicUsize::new(already));
    let rescue: Option<std::sync::Arc<dyn interrupt::Rescue>> = journal.as_ref().map(|j| {
        let r: std::sync::Arc<dyn interrupt::Rescue> = std::sync::Arc::new(SweepRescue {
            done: std::sync::Arc::clone(&done_count),
            total: runs.len(),
            journal: j.path.clone(),
        });
        interrupt::set_rescue(Some(std::sync::Arc::clone(&r)));
        r
    });
    let stats = prepared.run(&todo, threads, &mut |index, result| {
        let line = row_line(index, &result, width);
        finished += 1;
        bytes += line.len();
        match journal.as_deref_mut() {
            Some(j) => {
                if let Err(e) = j.record(index, line) {
                    journal_error.get_or_insert(format!("{}: {e}", j.path.display()));
                }
                done_count.store(j.done, Ordering::SeqCst);
            }
            None => memory[index] = Some(line),
        }
        if runs.len() > LARGE_SWEEP && finished == sample {
            let per_run = started.elapsed().as_secs_f64() / finished as f64;
            progress.say(&format!(
                "sweep: from the first {finished} runs: about {} for the {} left on {threads} \
                     threads, and about {} of results",
                human::duration(per_run * (todo.len() - finished) as f64),
                todo.len() - finished,
                human::bytes((header.len() + bytes / finished * runs.len()) as f64),
            ));
        }
        progress.show(already + finished, runs.len());
    });
    interrupt::acknowledge();
    if let Some(r) = &rescue {
        interrupt::clear_rescue(r);
    }
    progress.end();
    let stats = stats.map_err(|e| e.to_string())?;
    if let Some(e) = journal_error {
        return Err(format!("writing the finished runs failed: {e}").into());
    }
    let lines = journal.as_ref().map_or(&memory, |j| &j.lines);
    let done = lines.iter().filter(|l| l.is_some()).count();
    if let Some(signal) = interrupt::received() {
        let kept = match journal.as_ref() {
            Some(j) => format!("kept in {} (continue with --resume)", j.path.display()),
            None => format!("not written to {}, a stream", args.out.display()),
        };
        return Err(SweepFailure {
            message: format!(
                "interrupted by {}: {done} of {} runs done, {kept}",
                interrupt::signal_name(signal),
                runs.len()
            ),
            signal: Some(signal),
            closed_pipe: false,
        });
    }
    // Every run is done (a worker that stopped without a result leaves its run failed).
    let mut text = String::with_capacity(header.len() + lines.len() * 64);
    text.push_str(header);
    let mut failed = 0;
    let mut first_failure = None;
    for (i, line) in lines.iter().enumerate() {
        let line = match line {
            Some(l) => l.clone(),
            None => row_line(i, &stopped(&runs[i]), width),
        };
        if !line.ends_with(",\n") {
            failed += 1;
            first_failure.get_or_insert_with(|| error_field(&line, 1 + names.len() + width));
        }
        text.push_str(&line);
    }
    if failed == runs.len() {
        if let Some(j) = journal {
            // A table of failures must not replace an earlier result: the runs, each with
            // its error, stay in the journal, which --resume would take as done. (main adds
            // that an earlier file under the name is from an earlier run.)
            return Err(format!(
                "every run failed: {} not written; the runs and their errors are in {}; \
                 the first: {}",
                args.out.display(),
                j.path.display(),
                first_failure.unwrap_or_default()
            )
            .into());
        }
    }
    let mut out = Output::open(&args.out).map_err(|e| e.to_string())?;
    out.write_all(text.as_bytes()).map_err(|e| SweepFailure {
        message: format!("{}: {e}", args.out.display()),
        signal: None,
        closed_pipe: e.kind() == std::io::ErrorKind::BrokenPipe,
    })?;
    out.commit().map_err(|e| e.to_string())?;
    if let Some(j) = journal {
        // Every line of it is in the results file now.
        let _ = std::fs::remove_file(&j.path);
        let _ = std::fs::remove_file(&j.settings);
    }
    if !args.quiet {
        let kib = |v: Option<u64>| v.map_or("-".to_string(), |v| v.to_string());
        // One line, key=value, so scripts (the benchmark) can read it.
        eprintln!(
            "sweep: runs={} failed={failed} threads={} seconds={:.4} runs_per_second={:.2} \
             rss_before_kib={} rss_peak_kib={} out={}",
            runs.len(),
            stats.threads,
            stats.seconds,
            finished as f64 / stats.seconds.max(1e-9),
            kib(stats.rss_before_kib),
            kib(stats.rss_peak_kib),
            args.out.display()
        );
    }
    if failed == runs.len() {
        return Err(format!(
            "every run failed ({} written); the first: {}",
            args.out.display(),
            first_failure.unwrap_or_default()
        )
        .into());
    }
    Ok(())
}

/// The watchdog's message for a sweep one of whose runs cannot be stopped.
struct SweepRescue {
    done: std::sync::Arc<AtomicUsize>,
    total: usize,
    journal: PathBuf,
}

impl interrupt::Rescue for SweepRescue {
    fn rescue(&self, why: &str) -> String {
        format!(
            "{why}: {} of {} runs done, kept in {} (continue with --resume)",
            self.done.load(Ordering::SeqCst),
            self.total,
            self.journal.display()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use master::sweep::RunResult;

    #[test]
    fn a_journal_cut_by_a_crash_resumes_without_its_last_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sw.incomplete.csv");
        let names = vec!["c.k".to_string()];
        let metrics = MetricSpec {
            torque: vec!["c.tau".into()],
            error: vec![],
            metrics: vec![],
            settling_band: 0.01,
            rms_from: 0.0,
            defaults: false,
        };
        let header = header_line(&names, &metrics);
        let runs = vec![vec![1.0], vec![2.0], vec![3.0]];
        let done = |i: usize| {
            row_line(
                i,
                &RunResult {
                    values: runs[i].clone(),
                    metrics: Ok(vec![i as f64]),
                },
                1,
            )
        };
        // Runs 2 and 0 finished, run 1 was being written when the process died.
        let whole = format!("{header}{}{}", done(2), done(0));
        std::fs::write(&path, format!("{whole}1,2.0,0.")).unwrap();
        let settings = dir.path().join("sw.incomplete.txt");
        std::fs::write(&settings, "note\nstep: 0.001\n").unwrap();
        let journal = Journal::resume(
            &path,
            &settings,
            "note\nstep: 0.001\n",
            &header,
            &runs,
            &names,
        )
        .unwrap();
        assert_eq!(journal.done, 2);
        assert_eq!(journal.lines[0].as_deref(), Some(done(0).as_str()));
        assert!(journal.lines[1].is_none());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), whole);
        // The same runs made with another step are refused, the files left as they were.
        let e = Journal::resume(
            &path,
            &settings,
            "note\nstep: 0.002\n",
            &header,
            &runs,
            &names,
        )
        .unwrap_err();
        assert!(e.contains("(step: 0.001, here step: 0.002)"), "{e}");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), whole);
        assert_eq!(
            std::fs::read_to_string(&settings).unwrap(),
            "note\nstep: 0.001\n"
        );
        // Another sweep's journal (run 1 with another value) is refused.
        std::fs::write(&path, format!("{header}1,2.5,1.0,\n")).unwrap();
        let e = Journal::resume(
            &path,
            &settings,
            "note\nstep: 0.001\n",
            &header,
            &runs,
            &names,
        )
        .unwrap_err();
        assert!(e.contains("run 1 has c.k = 2.5 there, 2 here"), "{e}");
    }
}
