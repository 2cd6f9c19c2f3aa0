//! `cosim`: run an SSP system or a single FMU at a fixed communication step, or describe
//! one. Every failure ends with one line, `error: ...`, on stderr and a non-zero exit.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::{Parser, Subcommand, ValueEnum};
use thiserror::Error;

mod plotting;
mod progress;
mod sweep;

use master::algorithm::loops::{self, LoopSettings, LoopSolver};
use master::algorithm::{self, Algorithm, NonFinite};
use master::human::Human;
use master::importer::{
    Described, Fmu, ImportError, InstanceOptions, Integration, Interface, SolverKind,
};
use master::interrupt;
use master::isolation;

use master::results::ResultsError;
use master::results::{self as output, Output, ResultWriter};
use master::run::{AdaptiveSpec, Compat, Hosting, RunSpec, SpecError};
use master::session::{is_fmu, LoadError};
use master::ssp::{Ssp, SspError};
use master::system::System;

#[derive(Parser, Debug)]
#[command(
    name = "cosim",
    version,
    arg_required_else_help = true,
    about = "A co-simulation master for FMI 1.0, 2.0 and 3.0 FMUs, Co-Simulation and Model Exchange: runs single FMUs and SSP 1.0 systems at a fixed or an adaptive communication step, sweeps their parameters, and describes and validates FMUs and SSPs"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Simulate a system (or one FMU) and write its results as CSV, or as MAT for --out NAME.mat.
    Run(RunArgs),
    /// Run many independent simulations of a system over a parameter grid or a seeded random
    /// sample, on all cores, and write one CSV row of parameters and metrics per run.
    Sweep(sweep::SweepArgs),
    /// Draw a result's variables against time as SVG, PNG or a self-contained HTML page.
    Plot(plotting::PlotArgs),
    /// Describe an FMU or an SSP: variables, capabilities, connections, parameter sets, from
    /// the archives alone (no library is loaded): the platforms present and the library this
    /// machine would load, or why there is none.
    Info {
        /// An `.fmu`, an `.ssp` archive, or a directory holding SystemStructure.ssd.
        path: PathBuf,
        /// The same facts as one JSON document on stdout (field names in docs/semantics.md,
        /// "Describing an FMU or a system"), written only once all of it is read.
        #[arg(long)]
        json: bool,
    },
    /// Check an FMU or an SSP against the standards, from the archives alone (no library is
    /// loaded): the model description (required attributes, unique names and value
    /// references, causality, variability and initial, start values, ModelStructure, types,
    /// units, DefaultExperiment), the binaries (one per platform folder, exporting the
    /// functions its interface needs), and for an SSP its SSD, connections and every
    /// component's FMU. Lists every problem, one line each, then how many were found; exits 1
    /// when there is any, 0 otherwise.
    Validate {
        /// An `.fmu` (or an unpacked FMU folder), an `.ssp` archive, or a directory holding
        /// SystemStructure.ssd.
        path: PathBuf,
    },
    /// Internal (`run --isolate`): serve one FMU instance to the master over stdin/stdout.
    #[command(name = "slave-host", hide = true)]
    SlaveHost {
        /// The FMU (an unpacked directory or a `.fmu`).
        fmu: PathBuf,
        /// The instance name.
        name: String,
        #[arg(long)]
        logging_on: bool,
        #[arg(long)]
        verbose: bool,
        /// Run the FMU as Model Exchange, integrated as SOLVER,RTOL,EULER_STEP,MAX_STEP say
        /// (what the master chose for it).
        #[arg(long, value_name = "INTEGRATION")]
        model_exchange: Option<String>,
    },
}

/// How algebraic loops are iterated: the same flags for `cosim run` and `cosim sweep`.
#[derive(clap::Args, Debug)]
pub(crate) struct LoopArgs {
    /// How an algebraic loop (outputs that depend directly on inputs they drive, around a
    /// cycle of connections) is solved at initialization and at each Gauss-Seidel exchange:
    /// newton (Newton's method on the loop's torn inputs, its Jacobian by forward
    /// differences, one extra exchange per torn input and iteration; as OMSimulator's
    /// kinsol) or fixed-point (the exchange repeated until the inputs stop changing; it
    /// converges only where the loop contracts). Default: newton. No effect on a system
    /// without loops.
    #[arg(long, value_name = "SOLVER", default_value = "newton",
          value_parser = PossibleValuesParser::new(["newton", "fixed-point"])
              .try_map(|s| s.parse::<LoopSolver>()))]
    loop_solver: LoopSolver,
    /// A loop has converged when every torn input differs from what its source gives back
    /// by at most TOL, absolutely below 1 and relative to the value above.
    #[arg(long, value_name = "TOL", default_value_t = loops::DEFAULT_TOLERANCE)]
    loop_tolerance: f64,
    /// The most iterations a loop may take at one exchange; beyond them the run stops,
    /// naming the loop and its last residual.
    #[arg(long, value_name = "N", default_value_t = loops::DEFAULT_MAX_ITERATIONS)]
    max_loop_iterations: u32,
    /// With --loop-solver fixed-point: each iteration moves the torn inputs W of the way to
    /// what their sources gave back (x <- x + W (g(x) - x)); below 1 it damps a loop that
    /// overshoots. Default: 1 (x <- g(x)).
    #[arg(long, value_name = "W", default_value_t = 1.0)]
    loop_relaxation: f64,
}

impl LoopArgs {
    pub(crate) fn settings(&self) -> LoopSettings {
        LoopSettings {
            solver: self.loop_solver,
            tolerance: self.loop_tolerance,
            max_iterations: self.max_loop_iterations,
            relaxation: self.loop_relaxation,
        }
    }
}

#[derive(clap::Args, Debug)]
struct RunArgs {
    /// An `.ssp` archive, a directory holding SystemStructure.ssd, or a single `.fmu`
    /// (run alone: its instance is its modelIdentifier, its columns bare variable names).
    system: PathBuf,
    /// Stop time [s]; default: the DefaultExperiment's stopTime.
    #[arg(long, allow_negative_numbers = true, value_name = "T")]
    stop: Option<f64>,
    /// Communication step size h [s]. The points are t_k = t0 + k h (counted, never summed)
    /// and each fmi2DoStep is passed t_{k+1} - t_k, so every FMU lands on the grid exactly.
    /// Where (stop - start) / h is a whole number (within 1e-9 relative) the last point is
    /// the stop time; otherwise the number of steps is rounded up and the last step is the
    /// shorter one that ends at the stop time. Default: the FMU's DefaultExperiment
    /// stepSize; for an SSP, its components' stepSize when they agree; with neither,
    /// FMPy's rule: a round step that makes the interval 500 to 1250 steps (a warning
    /// says which).
    #[arg(long, allow_negative_numbers = true, value_name = "H")]
    step: Option<f64>,
    /// Pass h itself to every fmi2DoStep, as libcosim does, instead of t_{k+1} - t_k, which
    /// can differ from h in its last bits (the points stay t0 + k h; a last step shorter
    /// than h stays shorter). For FMUs that refuse a step that is not exactly h; each
    /// FMU's own time then drifts from the grid by the rounding of its sum of steps. Not
    /// with --adaptive or --compat.
    #[arg(long)]
    constant_step: bool,
    /// What a NaN or infinite Real output does: `stop` ends the run with an error naming
    /// it (the rows so far kept as NAME.incomplete.csv); `continue` records it and passes
    /// it along its connections, as FMPy does, leaving it to the FMUs it reaches.
    #[arg(long, value_enum, value_name = "WHAT", default_value = "stop")]
    nan: NanArg,
    /// The results file: CSV, or with a name ending in .mat the Modelica/Dymola trajectory
    /// format (MAT v4, as OpenModelica and Dymola write; to a regular file only). Written
    /// under a temporary name and renamed when complete; a run that fails midway leaves
    /// NAME.incomplete.csv (.mat) and NAME.incomplete.txt instead.
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// At the end of a complete run, draw every recorded column of the result just written
    /// into FILE.svg, FILE.png or FILE.html, as `cosim plot RESULT --out FILE` does (see
    /// `cosim plot --help`). Needs --out to be a regular file.
    #[arg(long, value_name = "FILE")]
    plot: Option<PathBuf>,
    /// Start time t0 [s]; default: the DefaultExperiment's startTime, else 0.
    #[arg(long, allow_negative_numbers = true, value_name = "T0")]
    start: Option<f64>,
    /// Apply the parameter set of that name from the SSP's resources/ (e.g. fig6), after
    /// the SSD's own parameter bindings.
    #[arg(long, value_name = "NAME")]
    parameter_set: Option<String>,
    /// Set a parameter, or the start value of an input no connection drives, after any
    /// parameter set; repeatable. `instance.variable=value` in a system, `variable=value`
    /// for a single FMU. A String takes the text as it is (an FMI 3.0 Binary hexadecimal
    /// bytes); an FMI 3.0 structural parameter resizes the arrays it sizes and is given to
    /// the FMU in Configuration Mode.
    #[arg(long = "param", value_name = "NAME=VALUE")]
    params: Vec<String>,
    /// The coupling algorithm: gauss-seidel passes direct-feedthrough outputs on within
    /// the communication point; jacobi reads every output before setting any input.
    #[arg(long, default_value = Algorithm::GaussSeidel.name(),
          value_parser = PossibleValuesParser::new(Algorithm::NAMES).try_map(|s| s.parse::<Algorithm>()))]
    algorithm: Algorithm,
    /// Comma-separated variables to record, by name (`instance.variable` in a system; for
    /// a single FMU the bare name, or `instance.variable`) or glob (`*` any characters, `?` one: `plant.*`, `*.q?`, `*`),
    /// over every variable of every component whatever its causality (outputs, inputs,
    /// parameters, locals). Variables that are not outputs are read at each recorded point
    /// right after the exchange, so a row's values belong to one instant. String and FMI
    /// 3.0 Binary variables are recorded as text (Binary in lowercase hexadecimal) in a CSV
    /// result; a MAT result refuses them. A glob skips the independent
    /// variable; a pattern that matches nothing is refused. Default: every output except
    /// String and Binary ones (as fmpy); for a component that declares no outputs, its
    /// continuous states (the variables whose derivatives ModelStructure/Derivatives
    /// lists), else its local variables.
    #[arg(long, value_delimiter = ',', value_name = "A.B,C.*")]
    variables: Vec<String>,
    /// One result row every DT [s], a whole multiple of the step (else refused, naming the
    /// nearest valid values), plus the stop time. Default: every communication point.
    #[arg(long, value_name = "DT")]
    output_interval: Option<f64>,
    /// The relative tolerance passed to every FMU's fmi2SetupExperiment. Default: each
    /// FMU's DefaultExperiment tolerance, else none (toleranceDefined false). A Model
    /// Exchange FMU's solver integrates with it (default there: the DefaultExperiment
    /// tolerance, else 1e-5, as FMPy), each state's absolute tolerance being this times
    /// the state's nominal value.
    #[arg(long, value_name = "TOL")]
    tolerance: Option<f64>,
    /// The FMI interface to run every FMU through: cs (Co-Simulation: the FMU integrates
    /// itself between communication points) or me (Model Exchange: cosim integrates the
    /// FMU's equations with --solver, handling its time, state and step events). Default:
    /// cs where the FMU offers it, else me. An FMU without the interface asked for is
    /// refused.
    #[arg(long, value_name = "TYPE",
          value_parser = PossibleValuesParser::new(Interface::NAMES).try_map(|s| s.parse::<Interface>()))]
    interface_type: Option<Interface>,
    /// The solver of Model Exchange FMUs: cvode (SUNDIALS' CVODE, variable step and order
    /// BDF with root finding that locates each state event, its longest step a 50th of the
    /// interval, as FMPy's default) or euler (forward Euler with --step as its fixed step; a
    /// state event is seen at the end of the step in which an indicator changed sign). Time
    /// events shorten a step to land on them. Default: cvode. No effect on Co-Simulation
    /// FMUs.
    #[arg(long, value_name = "SOLVER",
          value_parser = PossibleValuesParser::new(SolverKind::NAMES).try_map(|s| s.parse::<SolverKind>()))]
    solver: Option<SolverKind>,
    /// Also a row just before and one just after each event of a Model Exchange FMU (time,
    /// state or step event) inside a communication step, both stamped with the event's
    /// time, as FMPy's record_events; an event on a communication point gets the row before
    /// it, the point's own row being the one after. For an FMU run alone; not with
    /// --adaptive, --isolate or --compat.
    #[arg(long)]
    record_events: bool,
    /// That component steps every H [s] instead of every --step, repeatable: H must be a
    /// whole multiple of the step (else refused, naming the nearest that are). Over the
    /// SSD's osp:StepSizeHint for it, which is read the same way. A value passes along a
    /// connection at the points where both its components have just completed a step (the
    /// multiples of the least common multiple of their factors), as in libcosim; rows stay
    /// on the --step grid (or --output-interval), a component inside a longer step showing
    /// its last values. Not with --adaptive, --compat, --extrapolation or --record-events.
    #[arg(long = "step-of", value_name = "INSTANCE=H", value_parser = master::run::parse_step_of)]
    step_of: Vec<(String, f64)>,
    /// Timed actions on the system's variables, in libcosim's scenario format (YAML, or
    /// JSON): `events`, each with `time`, `model` (the instance), `variable`, `action`
    /// (override, bias or reset) and `value`; `defaults` giving any of model, variable and
    /// action for every event; `end`, when every action is taken back. An event acts at the
    /// first communication point at or after its time: on an input or tunable parameter it
    /// changes what the component is given (for a connected input, every value passed, and
    /// its column shows the value given), on an output what the output reads as and so
    /// what its connections carry. An unknown
    /// model or variable, a bad action or a time outside the run is refused in one line
    /// naming the file and the event. Not with --adaptive or --compat.
    #[arg(long, value_name = "FILE.yml")]
    scenario: Option<PathBuf>,
    /// Accept a model description that breaks a rule of the FMI standard which does not keep
    /// the FMU from running (an output missing from ModelStructure/Outputs, an entry there that is
    /// no output, out of range or repeated, an undeclared unit or type; an input with
    /// neither a connection nor a start value; an SSD element SSP 1.0 does not define),
    /// printing one warning per rule broken.
    #[arg(long)]
    lenient: bool,
    /// Print the FMUs' log messages, the exchange order and a summary to stderr.
    #[arg(long)]
    verbose: bool,
    /// Reproduce another host's semantics instead of ours (docs/semantics.md), to check results
    /// against it bit for bit. `fmpy`: fmpy 0.3.32's `simulate_ssp` (every connector
    /// starts at 0.0, no initial exchange; Jacobi; time advanced by adding the step while
    /// time < stop; each row stamped with its step's start time and holding the values
    /// after the step; the SSD's connectors as columns). Needs an SSP; --algorithm and
    /// --variables do not apply.
    #[arg(long, value_enum, value_name = "HOST")]
    compat: Option<CompatArg>,
    /// Run each FMU in a child process of its own, so that one that crashes or hangs is
    /// reported (which FMU, which call, at what time) and the rows so far are kept. The
    /// results are bit for bit those of a run without it.
    #[arg(long)]
    isolate: bool,
    /// With --isolate: how long to wait for an FMU's answer to one call before declaring
    /// it hung and killing its process [default: 10].
    #[arg(long, requires = "isolate", value_name = "SECONDS")]
    call_timeout: Option<f64>,
    /// Drive unconnected inputs from a CSV file: a first column `time` (increasing; a
    /// time written twice is an event, the later row holding from then on), then one
    /// column per input, named `variable` for a single FMU or `instance.variable` in a
    /// system; headers may be quoted. Continuous Real inputs are interpolated linearly
    /// between rows; discrete Reals, Integers, Enumerations and Booleans (0, 1, true,
    /// false) hold the last row at or before t. Before the first row the first holds,
    /// after the last the last. The inputs are set at the start time in initialization
    /// mode and at every communication point before the exchange.
    #[arg(long, value_name = "FILE.csv")]
    input: Option<PathBuf>,
    /// Input extrapolation over each step: 0 holds every input at its value at the step's
    /// start (the default); 1 (linear) and 2 (quadratic) also pass an FMU that declares
    /// canInterpolateInputs="true" the derivatives at the step's start
    /// (fmi2SetRealInputDerivatives, orders 1 to ORDER) of the polynomial through the
    /// values each continuous Real input was given at the last ORDER points and now (at
    /// the first step after the start, with one past point, order 1). FMUs without the
    /// capability get the held value. Not with --compat.
    #[arg(long, value_name = "ORDER", default_value_t = 0, value_parser = master::algorithm::parse_extrapolation)]
    extrapolation: u8,
    #[command(flatten)]
    loops: LoopArgs,
    /// Pace the run so that simulated time advances at FACTOR times wall time (default 1:
    /// real time; 2 is twice as fast, 0.5 half): each row is written no earlier than
    /// (t - t0) / FACTOR seconds after the first, so the pacing follows --output-interval.
    /// The factor achieved (over the run and over its last second) is in the summary line and
    /// in --stats ("real_time_factor"); a run that cannot keep up is said once, at its end.
    /// Not with cosim sweep.
    #[arg(long, value_name = "FACTOR", num_args = 0..=1, default_missing_value = "1")]
    real_time: Option<f64>,
    /// Choose each communication step from an estimate of the coupling error, with this
    /// relative tolerance: from each point every FMU saves its state, takes one step of
    /// 2h and, back in the saved state, two of h; the Real outputs exchanged after the two
    /// differ from those after the one by about the local error, which must be within
    /// ATOL + RTOL |y|, else the pair is retried with a smaller h. The run keeps the two
    /// steps. h then grows or shrinks with the error, within --min-step and --max-step, and
    /// the steps land exactly on every row time t0 + j DT (--output-interval, default the
    /// step). --step is the first h. Needs FMUs that can get and set their state
    /// (canGetAndSetFMUstate); not with --compat.
    #[arg(long, value_name = "RTOL")]
    adaptive: Option<f64>,
    /// With --adaptive: the absolute tolerance [default: RTOL].
    #[arg(long, requires = "adaptive", value_name = "ATOL")]
    atol: Option<f64>,
    /// With --adaptive: the smallest communication step [s]; a pair of steps this small is
    /// kept even when its error is above the tolerance, with a warning at the end
    /// [default: 1e-12 times the interval].
    #[arg(long, requires = "adaptive", value_name = "H")]
    min_step: Option<f64>,
    /// With --adaptive: the largest communication step [s] [default: half the output
    /// interval].
    #[arg(long, requires = "adaptive", value_name = "H")]
    max_step: Option<f64>,
    /// Write the run's counts to this JSON file: {"steps": accepted communication steps,
    /// "rejected": rejected pairs of steps (--adaptive), "do_step_calls": fmi2DoStep calls
    /// over all FMUs, "min_step", "max_step": the smallest and largest accepted step [s],
    /// "wall_s": the run's wall-clock time [s]}. Written only when the run completes.
    #[arg(long, value_name = "FILE.json")]
    stats: Option<PathBuf>,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum CompatArg {
    Fmpy,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(crate) enum NanArg {
    Stop,
    Continue,
}

impl From<NanArg> for NonFinite {
    fn from(arg: NanArg) -> NonFinite {
        match arg {
            NanArg::Stop => NonFinite::Stop,
            NanArg::Continue => NonFinite::Continue,
        }
    }
}

#[derive(Debug, Error)]
enum CliError {
    #[error("{0}")]
    Usage(String),
    #[error(transparent)]
    Load(#[from] LoadError),
    #[error(transparent)]
    Ssp(#[from] SspError),
    #[error(transparent)]
    Import(#[from] ImportError),
    #[error(transparent)]
    Experiment(#[from] algorithm::ExperimentError),
    #[error(transparent)]
    Results(#[from] ResultsError),
    #[error(transparent)]
    Spec(#[from] SpecError),
    #[error("{message}")]
    Run { message: String },
    /// Stopped by SIGINT or SIGTERM; exits with 128 + the signal's number, as shells do.
    #[error("{message}")]
    Interrupted { message: String, signal: i32 },
    /// Standard output (or the output stream) was closed by its reader: the command ends
    /// quietly, with the exit status of a process killed by SIGPIPE.
    #[error("the output was closed")]
    ClosedPipe,
    /// `cosim validate` found problems, which it has listed: exit 1 with nothing more said.
    #[error("problems were found")]
    Invalid,
    /// `cosim validate` was given nothing to judge: exit 2, so that 1 always means the
    /// listed problems.
    #[error("{0}")]
    NothingToValidate(String),
    /// A failed run whose destination holds an earlier result, left as it was.
    #[error("{source}; {note}")]
    Noted { source: Box<CliError>, note: String },
}

impl CliError {
    fn exit_code(&self) -> ExitCode {
        match self {
            CliError::Interrupted { signal, .. } => {
                ExitCode::from(u8::try_from(128 + signal).unwrap_or(1))
            }
            CliError::ClosedPipe => ExitCode::from(128 + 13),
            CliError::Noted { source, .. } => source.exit_code(),
            CliError::NothingToValidate(_) => ExitCode::from(2),
            _ => ExitCode::FAILURE,
        }
    }
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse_from(negative_values(std::env::args_os())) {
        Ok(cli) => cli,
        Err(e) => return usage_error(&e),
    };
    let result = match cli.command {
        Command::Run(args) => {
            // Said before the run, since a successful one replaces it.
            let earlier = output::earlier_note(&args.out);
            run(&args).map_err(|e| match (e, earlier) {
                (CliError::ClosedPipe, _) => CliError::ClosedPipe,
                (e, Some(note)) if !e.to_string().contains(&note) => CliError::Noted {
                    source: Box::new(e),
                    note,
                },
                (e, _) => e,
            })
        }
        Command::Info { path, json } => info(&path, json),
        Command::Validate { path } => validate(&path),
        Command::Plot(args) => {
            plotting::plot(&args.file, &args.variables, &args.out).map_err(CliError::Usage)
        }
        Command::SlaveHost {
            fmu,
            name,
            logging_on,
            verbose,
            model_exchange,
        } => {
            let options = InstanceOptions {
                logging_on,
                verbose,
            };
            model_exchange
                .map(|text| Integration::from_arg(&text))
                .transpose()
                .map_err(CliError::Usage)
                .and_then(|model_exchange| {
                    isolation::host_with(&fmu, &name, &options, model_exchange).map_err(|message| {
                        CliError::Run {
                            message: format!("slave-host `{name}`: {message}"),
                        }
                    })
                })
        }
        Command::Sweep(args) => {
            let earlier = output::earlier_note(&args.out);
            sweep::command(&args).map_err(|e| {
                if e.closed_pipe {
                    return CliError::ClosedPipe;
                }
                let e = match e.signal {
                    Some(signal) => CliError::Interrupted {
                        message: e.message,
                        signal,
                    },
                    None => CliError::Usage(e.message),
                };
                match earlier {
                    Some(note) => CliError::Noted {
                        source: Box::new(e),
                        note,
                    },
                    None => e,
                }
            })
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(CliError::ClosedPipe) => CliError::ClosedPipe.exit_code(),
        // The problems and their count are what it has to say.
        Err(CliError::Invalid) => ExitCode::FAILURE,
        Err(e) => {
            let text = e.to_string().replace('\n', "; ");
            eprintln!("error: {text}");
            e.exit_code()
        }
    }
}

/// `--step -1e-3` as `--step=-1e-3`: clap takes a negative number in exponent notation for
/// a short option, so the value is attached to its flag before clap sees it (and then
/// refused for what it is, a step that is not positive).
fn negative_values(args: impl Iterator<Item = std::ffi::OsString>) -> Vec<std::ffi::OsString> {
    let mut out: Vec<std::ffi::OsString> = Vec::new();
    for arg in args {
        let attach = arg
            .to_str()
            .is_some_and(|a| a.starts_with('-') && a.len() > 1 && a.parse::<f64>().is_ok())
            && out
                .last()
                .and_then(|f| f.to_str())
                .is_some_and(|f| f.starts_with("--") && f.len() > 2 && !f.contains('='));
        match out.last_mut() {
            Some(flag) if attach => {
                flag.push("=");
                flag.push(&arg);
            }
            _ => out.push(arg),
        }
    }
    out
}

/// A command line clap refused: help and version as asked for (a closed stdout is no
/// error), anything else as one line naming what is wrong.
fn usage_error(e: &clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    match e.kind() {
        ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => {
            let _ = e.print();
            ExitCode::SUCCESS
        }
        ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            let _ = e.print();
            ExitCode::from(2)
        }
        _ => {
            eprintln!("{}", one_line(&e.render().to_string()));
            ExitCode::from(2)
        }
    }
}

/// clap's error text on one line: the message, then its details (the arguments missing,
/// a tip with the argument meant), without the usage and the pointer to --help after them.
fn one_line(rendered: &str) -> String {
    let mut line = String::new();
    for part in rendered
        .lines()
        .map(str::trim)
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .filter(|l| !l.is_empty())
    {
        if !line.is_empty() {
            line.push_str(if part.starts_with("tip:") {
                "; "
            } else if line.ends_with(':') {
                " "
            } else {
                ", "
            });
        }
        line.push_str(part);
    }
    if line.is_empty() {
        line.push_str("error: invalid arguments");
    }
    line.push_str(" (see --help)");
    line
}

impl From<std::io::Error> for CliError {
    /// A failed write to standard output: quiet when its reader went away.
    fn from(e: std::io::Error) -> CliError {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            CliError::ClosedPipe
        } else {
            CliError::Run {
                message: format!("standard output: {e}"),
            }
        }
    }
}

/// The run that `args` describe, as the library takes it.
fn run_spec(args: &RunArgs) -> Result<RunSpec, CliError> {
    let hosting = if args.isolate {
        let host = std::env::current_exe().map_err(|e| {
            CliError::Usage(format!(
                "--isolate: cannot find the cosim binary to re-run: {e}"
            ))
        })?;
        Hosting::Isolated {
            host,
            call_timeout: args.call_timeout,
        }
    } else {
        Hosting::InProcess
    };
    Ok(RunSpec {
        source: args.system.clone(),
        parameter_set: args.parameter_set.clone(),
        params: args.params.clone(),
        start: args.start,
        stop: args.stop,
        step: args.step,
        output_interval: args.output_interval,
        tolerance: args.tolerance,
        algorithm: args.algorithm,
        extrapolation: args.extrapolation,
        adaptive: AdaptiveSpec::given(args.adaptive, args.atol, args.min_step, args.max_step),
        variables: args.variables.clone(),
        input: args.input.clone().into(),
        lenient: args.lenient,
        hosting,
        logging: InstanceOptions {
            logging_on: args.verbose,
            verbose: args.verbose,
        },
        compat: args.compat.map(|CompatArg::Fmpy| Compat::Fmpy),
        constant_step: args.constant_step,
        non_finite: args.nan.into(),
        interface: args.interface_type,
        solver: args.solver,
        record_events: args.record_events,
        step_of: args.step_of.clone(),
        scenario: args.scenario.clone(),
        loops: args.loops.settings(),
        real_time: args.real_time,
    })
}

fn run(args: &RunArgs) -> Result<(), CliError> {
    let spec = run_spec(args)?;
    // What can be judged from the arguments alone is judged before anything is loaded.
    spec.check()?;
    if args.stats.is_some() && args.compat.is_some() {
        return Err(CliError::Usage(
            "--stats counts our algorithms' steps: it is not available with --compat".into(),
        ));
    }
    // From here on Ctrl-C stops the run between two rows and keeps those recorded.
    if !interrupt::install() {
        eprintln!("warning: cannot handle SIGINT: an interrupted run keeps no rows");
    }
    // The destination is checked, and a regular file's temporary file made beside it,
    // before anything is loaded: a run must not end on a directory it cannot write.
    ResultWriter::check(&args.out)?;
    if let Some(plot) = &args.plot {
        plotting::check_destination(plot).map_err(CliError::Usage)?;
        if plot == &args.out {
            return Err(CliError::Usage(format!(
                "--plot {} is also the --out file",
                plot.display()
            )));
        }
        match output::classify(&args.out)? {
            (output::Kind::New | output::Kind::Earlier, _) => {}
            _ => {
                return Err(CliError::Usage(format!(
                    "--plot draws from the result file, and --out {} is a stream",
                    args.out.display()
                )))
            }
        }
    }
    let output = Output::open(&args.out)?;
    let stats_file = args
        .stats
        .as_deref()
        .map(|path| StatsFile::create(path, &args.out))
        .transpose()?;
    let mut prepared = spec.prepare()?;
    for warning in &prepared.warnings {
        eprintln!("warning: {warning}");
    }
    let system = prepared.system();
    if args.verbose && spec.compat.is_none() {
        for exchange in &system.schedule {
            eprintln!("exchange: {}", describe_exchange(system, exchange));
        }
        for l in &system.loops {
            eprintln!("algebraic loop: {}", l.join(" -> "));
        }
    }
    let mut slaves = prepared.instantiate()?;
    let (start, stop) = (prepared.experiment.start, prepared.experiment.stop);
    let rows = prepared.rows();
    if spec.compat.is_none() {
        if let Some(note) = progress::large_result_note(rows, prepared.columns.names.len() + 1) {
            eprintln!("{note}");
        }
    }
    let started = std::time::Instant::now();
    let mut writer = ResultWriter::new(output, prepared.columns.clone(), prepared.system())?;
    let result = if spec.compat.is_some() {
        // The same ending as the default coupling: Ctrl-C keeps the rows so far.
        let mut observer = progress::Interruptible { inner: &mut writer };
        prepared.run(&mut slaves, &mut observer)
    } else {
        let mut shown = progress::RunProgress::new(&mut writer, start, stop, !args.verbose);
        let mut observer = progress::Interruptible { inner: &mut shown };
        prepared.run(&mut slaves, &mut observer)
    };
    let wall = started.elapsed();
    interrupt::acknowledge();
    let (report, result) = match result {
        Ok(report) => {
            let rows = report.completed.rows;
            (Some(report), Ok(rows))
        }
        Err(e) => (None, Err(e)),
    };
    let done = conclude(writer, result)?;
    if let Some(plot) = &args.plot {
        plotting::plot(&done.path, &[], plot).map_err(CliError::Usage)?;
    }
    if spec.compat.is_some() {
        return Ok(());
    }
    let Some(report) = report else {
        return Ok(());
    };
    if let Some(warning) = report.min_step_warning() {
        eprintln!("{warning}");
    }
    if let Some(warning) = report.real_time.and_then(|r| r.late_warning()) {
        eprintln!("{warning}");
    }
    if let (Some(file), Some(stats)) = (stats_file, &report.stats) {
        file.write(stats, wall, report.real_time.as_ref())?;
    }
    if let Some(note) = report.ended_note(stop) {
        eprintln!("{note}");
    }
    if args.verbose {
        eprintln!(
            "{} rows ({} steps of {}) written to {}{}",
            done.rows,
            prepared.steps,
            Human(prepared.step),
            done.path.display(),
            real_time_note(report.real_time.as_ref())
        );
    } else if let Some(line) =
        progress::summary(done.rows, stop - start, started.elapsed(), &done.path)
    {
        eprintln!("{line}{}", real_time_note(report.real_time.as_ref()));
    }
    Ok(())
}

/// What the summary line adds for a `--real-time` run (nothing for any other).
fn real_time_note(real_time: Option<&master::pacing::RealTime>) -> String {
    let Some(r) = real_time else {
        return String::new();
    };
    let factor = |f: Option<f64>| f.map_or("?".into(), |f| format!("x{f:.3}"));
    format!(
        "; real time x{} asked, {} achieved ({} over the last second)",
        Human(r.factor),
        factor(r.achieved),
        factor(r.rolling)
    )
}

/// The `--stats` file: its temporary file made beside it before the run, renamed into
/// place when the run completes, so an earlier file stays until a complete one replaces it.
struct StatsFile {
    path: PathBuf,
    temporary: tempfile::NamedTempFile,
}

impl StatsFile {
    fn create(path: &Path, out: &Path) -> Result<StatsFile, CliError> {
        if path == out {
            return Err(CliError::Usage(format!(
                "--stats {} is also the --out file",
                path.display()
            )));
        }
        if path.is_dir() {
            return Err(CliError::Usage(format!(
                "--stats {}: is a directory",
                path.display()
            )));
        }
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        let temporary = tempfile::Builder::new()
            .prefix(".cosim-stats-")
            .suffix(".tmp")
            .tempfile_in(dir)
            .map_err(|e| CliError::Usage(format!("--stats {}: {e}", path.display())))?;
        Ok(StatsFile {
            path: path.to_owned(),
            temporary,
        })
    }

    fn write(
        mut self,
        stats: &algorithm::adaptive::Stats,
        wall: Duration,
        real_time: Option<&master::pacing::RealTime>,
    ) -> Result<(), CliError> {
        // Only a paced run has the field, so every other file keeps its layout.
        let paced = real_time.map_or(String::new(), |r| {
            format!(
                ", \"real_time_factor\": {}",
                r.achieved.map_or("null".into(), json_number)
            )
        });
        let text = format!(
            "{{\"steps\": {}, \"rejected\": {}, \"do_step_calls\": {}, \"min_step\": {}, \"max_step\": {}, \"wall_s\": {}{paced}}}\n",
            stats.steps,
            stats.rejected,
            stats.do_step_calls,
            json_number(stats.min_step),
            json_number(stats.max_step),
            json_number(wall.as_secs_f64()),
        );
        let failed =
            |e: std::io::Error| CliError::Usage(format!("--stats {}: {e}", self.path.display()));
        self.temporary.write_all(text.as_bytes()).map_err(failed)?;
        self.temporary.as_file().sync_all().map_err(failed)?;
        let path = self.path.clone();
        self.temporary
            .persist(&path)
            .map_err(|e| CliError::Usage(format!("--stats {}: {}", path.display(), e.error)))?;
        Ok(())
    }
}

/// `x` as a JSON number: Rust's shortest round-trip text, which JSON reads (`1e-5`, `0.001`).
fn json_number(x: f64) -> String {
    if x.is_finite() {
        format!("{x:?}")
    } else {
        "null".into()
    }
}

/// What a complete run wrote.
struct Written {
    rows: u64,
    path: PathBuf,
}

/// Ends a run that recorded into `writer`: renames a complete result into place, or keeps
/// an incomplete one (with the error saying where). A closed pipe on the output ends the
/// command quietly.
fn conclude(
    writer: ResultWriter,
    result: Result<u64, algorithm::RunError>,
) -> Result<Written, CliError> {
    let e = match result {
        Ok(rows) => {
            let path = writer.finish()?;
            return Ok(Written { rows, path });
        }
        Err(e) => e,
    };
    if let algorithm::RunError::Observer { source, .. } = &e {
        if source.kind() == std::io::ErrorKind::BrokenPipe {
            drop(writer);
            return Err(CliError::ClosedPipe);
        }
    }
    // A signal ends the run through the observer, or through an isolated slave that was
    // still working on its call.
    let signal = interrupt::received();
    let reason = match &e {
        algorithm::RunError::Observer { time, source, .. }
            if source.kind() == std::io::ErrorKind::Interrupted =>
        {
            format!("at t = {}: {source}", Human(*time))
        }
        _ => e.to_string(),
    };
    let message = if e.rows() == 0 {
        // Nothing was recorded: dropping the writer removes its temporary file.
        drop(writer);
        if signal.is_some() {
            format!("{reason} (before the first row: nothing was recorded)")
        } else {
            reason
        }
    } else {
        let kept = writer.finish_incomplete(&reason)?;
        format!(
            "{reason} (the run is incomplete: {})",
            kept.describe(e.rows())
        )
    };
    Err(match signal {
        Some(signal) => CliError::Interrupted { message, signal },
        None => CliError::Run { message },
    })
}

fn describe_exchange(system: &System, exchange: &master::system::Exchange) -> String {
    use master::system::{Exchange, VarRef};
    let (verb, component, vars) = match exchange {
        Exchange::Get { component, outputs } => ("get", *component, outputs),
        Exchange::Set { component, inputs } => ("set", *component, inputs),
    };
    let names: Vec<String> = vars
        .iter()
        .map(|&variable| {
            system.qualified_name(VarRef {
                component,
                variable,
            })
        })
        .collect();
    format!("{verb} {}", names.join(", "))
}

fn info(path: &Path, json: bool) -> Result<(), CliError> {
    let stdout = std::io::stdout();
    let mut w = stdout.lock();
    let w = &mut w;
    if !path.exists() {
        return Err(CliError::Usage(format!(
            "{}: no such file or directory",
            path.display()
        )));
    }
    if json {
        let document = info_json(path)?;
        let text = serde_json::to_string_pretty(&document).map_err(|e| CliError::Run {
            message: format!("info --json: {e}"),
        })?;
        writeln!(w, "{text}")?;
        w.flush()?;
        return Ok(());
    }
    // From the archive alone, leniently, saying what is wrong: a description is worth
    // reading where the run would need --lenient, and where no binary here would load.
    if is_fmu(path) {
        let fmu = Fmu::describe(path, path)?;
        print_fmu(w, &fmu, "")?;
        w.flush()?;
        return Ok(());
    }
    let ssp = Ssp::open(path)?;
    let ssd = &ssp.ssd;
    writeln!(w, "system {} ({})", ssd.system.name, path.display())?;
    if let Some(e) = ssd.default_experiment {
        writeln!(
            w,
            "default experiment: start {}, stop {}",
            e.start_time.map_or("-".into(), |t| t.to_string()),
            e.stop_time.map_or("-".into(), |t| t.to_string())
        )?;
    }
    writeln!(w, "components:")?;
    let mut specs = Vec::new();
    for c in &ssd.system.components {
        writeln!(w, "  {} <- {}", c.name, c.source)?;
        let fmu_path = ssp.resource_path(&c.source, &format!("component `{}`", c.name))?;
        let fmu = Fmu::describe(&fmu_path, &ssp.shown_path(&fmu_path))?;
        print_fmu(w, &fmu, "    ")?;
        specs.push(master::system::ComponentSpec {
            name: c.name.clone(),
            source: c.source.clone(),
            model: master::system::ComponentModel::from_model_description(fmu.description()),
            connectors: c.connectors.clone(),
        });
    }
    writeln!(w, "connections:")?;
    for c in &ssd.system.connections {
        writeln!(
            w,
            "  {}.{} -> {}.{}",
            c.start_element.as_deref().unwrap_or("(system)"),
            c.start_connector,
            c.end_element.as_deref().unwrap_or("(system)"),
            c.end_connector
        )?;
    }
    // Only a system with loops gets the section, so every other description reads as it did;
    // one that `cosim run` would refuse for another reason says so when it is run.
    let resolved = System::resolve_with(
        &ssp.label(master::ssp::SSD_FILE),
        specs,
        &ssd.system.connections,
        &[],
        true,
    );
    let loops = match &resolved {
        Ok(system) => system.loops.clone(),
        Err(master::system::SystemError::DiscreteLoop { variables, .. }) => {
            vec![variables.clone()]
        }
        Err(_) => Vec::new(),
    };
    if !loops.is_empty() {
        writeln!(
            w,
            "algebraic loops (iterated at each exchange, see --loop-solver; a loop passing no \
             Real input is refused):"
        )?;
        for l in &loops {
            writeln!(w, "  {}", l.join(" -> "))?;
        }
    }
    writeln!(w, "parameter bindings:")?;
    for b in &ssp.bindings {
        writeln!(
            w,
            "  on {}: {} parameters from {}",
            b.component.as_deref().unwrap_or("the system"),
            b.set.parameters.len(),
            b.file
        )?;
        print_parameters(w, &b.set, "    ")?;
    }
    writeln!(w, "parameter sets (--parameter-set NAME):")?;
    for s in &ssp.parameter_sets {
        writeln!(
            w,
            "  {} ({}, {} parameters)",
            s.set.name,
            s.file,
            s.set.parameters.len()
        )?;
        print_parameters(w, &s.set, "    ")?;
    }
    w.flush()?;
    Ok(())
}

/// `cosim validate`: the problems, then their count, as `fmpy validate` words it.
fn validate(path: &Path) -> Result<(), CliError> {
    if !path.exists() {
        return Err(CliError::NothingToValidate(format!(
            "{}: no such file or directory",
            path.display()
        )));
    }
    let problems = master::validate::validate(path);
    let stdout = std::io::stdout();
    let mut w = stdout.lock();
    for problem in &problems {
        writeln!(w, "{problem}")?;
    }
    match problems.len() {
        0 => writeln!(w, "No problems found")?,
        1 => writeln!(w, "1 problem was found")?,
        n => writeln!(w, "{n} problems were found")?,
    }
    w.flush()?;
    if problems.is_empty() {
        Ok(())
    } else {
        Err(CliError::Invalid)
    }
}

/// `cosim info --json`: the whole document, built before anything is written.
fn info_json(path: &Path) -> Result<serde_json::Value, CliError> {
    use serde_json::json;
    if is_fmu(path) {
        let fmu = Fmu::describe(path, path)?;
        let mut document = fmu_json(&fmu);
        document["kind"] = json!("fmu");
        document["path"] = json!(path.display().to_string());
        return Ok(document);
    }
    let ssp = Ssp::open(path)?;
    let ssd = &ssp.ssd;
    let mut components = Vec::new();
    for c in &ssd.system.components {
        let fmu_path = ssp.resource_path(&c.source, &format!("component `{}`", c.name))?;
        let fmu = Fmu::describe(&fmu_path, &ssp.shown_path(&fmu_path))?;
        components.push(json!({
            "name": c.name,
            "source": c.source,
            "fmu": fmu_json(&fmu),
        }));
    }
    let end = |element: &Option<String>, connector: &str| match element {
        Some(e) => format!("{e}.{connector}"),
        None => connector.to_owned(),
    };
    let connections: Vec<serde_json::Value> = ssd
        .system
        .connections
        .iter()
        .map(|c| {
            json!({
                "from": end(&c.start_element, &c.start_connector),
                "to": end(&c.end_element, &c.end_connector),
            })
        })
        .collect();
    let bindings: Vec<serde_json::Value> = ssp
        .bindings
        .iter()
        .map(|b| {
            json!({
                "component": b.component,
                "file": b.file,
                "parameters": parameters_json(&b.set),
            })
        })
        .collect();
    let sets: Vec<serde_json::Value> = ssp
        .parameter_sets
        .iter()
        .map(|s| {
            json!({
                "name": s.set.name,
                "file": s.file,
                "parameters": parameters_json(&s.set),
            })
        })
        .collect();
    Ok(json!({
        "kind": "ssp",
        "path": path.display().to_string(),
        "system": ssd.system.name,
        "default_experiment": ssd.default_experiment.map(|e| json!({
            "start": e.start_time,
            "stop": e.stop_time,
        })),
        "components": components,
        "connections": connections,
        "parameter_bindings": bindings,
        "parameter_sets": sets,
    }))
}

fn parameters_json(set: &master::ssp::ParameterSet) -> Vec<serde_json::Value> {
    use master::ssp::ParameterValue;
    use serde_json::json;
    set.parameters
        .iter()
        .map(|p| {
            let (value, unit) = match &p.value {
                ParameterValue::Real { value, unit } => (json!(value), unit.clone()),
                ParameterValue::Integer(v) => (json!(v), None),
                ParameterValue::Boolean(v) => (json!(v), None),
                ParameterValue::String(v) => (json!(v), None),
            };
            json!({
                "name": p.name,
                "type": p.value.type_name(),
                "value": value,
                "unit": unit,
            })
        })
        .collect()
}

/// One FMU's facts as `info --json` gives them, in its own FMI version's words.
fn fmu_json(fmu: &Described) -> serde_json::Value {
    use master::importer::facts::DimensionFacts;
    use serde_json::json;
    let md = fmu.description();
    let interfaces: Vec<serde_json::Value> = fmu
        .interfaces
        .iter()
        .map(|i| {
            let mut interface = json!({
                "type": i.kind,
                "model_identifier": i.model_identifier,
            });
            // The capabilities a master acts on, from the description a run reads.
            match i.kind {
                "CoSimulation" => {
                    if let Some(cs) = md.co_simulation() {
                        interface["can_handle_variable_communication_step_size"] =
                            json!(cs.can_handle_variable_communication_step_size);
                        interface["can_get_and_set_fmu_state"] =
                            json!(cs.can_get_and_set_fmu_state);
                        interface["can_serialize_fmu_state"] = json!(cs.can_serialize_fmu_state);
                        interface["max_output_derivative_order"] =
                            json!(cs.max_output_derivative_order);
                    }
                }
                "ModelExchange" => {
                    if let Some(me) = md.model_exchange() {
                        interface["continuous_states"] =
                            json!(md.model_structure.derivatives.len());
                        interface["event_indicators"] =
                            json!(md.number_of_event_indicators.unwrap_or(0));
                        interface["can_get_and_set_fmu_state"] =
                            json!(me.can_get_and_set_fmu_state);
                    }
                }
                _ => {}
            }
            interface
        })
        .collect();
    let variables: Vec<serde_json::Value> = fmu
        .variables
        .iter()
        .map(|v| {
            let dimensions: Vec<serde_json::Value> = v
                .dimensions
                .iter()
                .map(|d| match d {
                    DimensionFacts::Fixed(n) => json!(n),
                    DimensionFacts::Parameter {
                        value_reference,
                        name,
                    } => json!({"value_reference": value_reference, "name": name}),
                    DimensionFacts::Unspecified => serde_json::Value::Null,
                })
                .collect();
            json!({
                "name": v.name,
                "value_reference": v.value_reference,
                "type": v.type_name,
                "declared_type": v.declared_type,
                "causality": v.causality,
                "variability": v.variability,
                "initial": v.initial,
                "unit": v.unit,
                "start": v.start,
                "dimensions": dimensions,
                "description": v.description,
                "aliases": v.aliases,
            })
        })
        .collect();
    let (binary, binary_problem) = match &fmu.binary {
        Ok(path) => (Some(path.display().to_string()), None),
        Err(why) => (None, Some(why.clone())),
    };
    json!({
        "model_name": md.model_name,
        "fmi_version": md.fmi_version,
        "model_identifier": fmu.model_identifier(),
        "guid": md.guid,
        "description": md.description,
        "generation_tool": md.generation_tool,
        "interfaces": interfaces,
        "default_experiment": md.default_experiment.as_ref().map(|e| json!({
            "start": e.start_time,
            "stop": e.stop_time,
            "step": e.step_size,
            "tolerance": e.tolerance,
        })),
        "platforms": fmu.platforms,
        "binary": binary,
        "binary_problem": binary_problem,
        "warnings": fmu.warnings(),
        "variables": variables,
    })
}

/// A parameter set's values, one per line: name, value, type (and unit).
fn print_parameters(
    w: &mut dyn Write,
    set: &master::ssp::ParameterSet,
    indent: &str,
) -> std::io::Result<()> {
    use master::ssp::ParameterValue;
    let rows = set
        .parameters
        .iter()
        .map(|p| {
            let (value, unit) = match &p.value {
                ParameterValue::Real { value, unit } => (format!("{value:?}"), unit.clone()),
                ParameterValue::Integer(v) => (v.to_string(), None),
                ParameterValue::Boolean(v) => (v.to_string(), None),
                ParameterValue::String(v) => (format!("{v:?}"), None),
            };
            let kind = match unit {
                Some(unit) => format!("{} [{unit}]", p.value.type_name()),
                None => p.value.type_name().to_string(),
            };
            vec![p.name.clone(), format!("= {value}"), kind]
        })
        .collect();
    print_table(w, indent, None, rows)
}

/// Rows of cells in columns padded to their widest cell (the last column unpadded), under
/// an optional header.
fn print_table(
    w: &mut dyn Write,
    indent: &str,
    header: Option<&[&str]>,
    rows: Vec<Vec<String>>,
) -> std::io::Result<()> {
    let header: Option<Vec<String>> = header.map(|h| h.iter().map(|c| c.to_string()).collect());
    let all: Vec<&Vec<String>> = header.iter().chain(rows.iter()).collect();
    let columns = all.iter().map(|r| r.len()).max().unwrap_or(0);
    let widths: Vec<usize> = (0..columns)
        .map(|c| {
            all.iter()
                .filter_map(|r| r.get(c))
                .map(|cell| cell.chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    for row in all {
        let mut line = String::from(indent);
        for (c, cell) in row.iter().enumerate() {
            if c + 1 == row.len() {
                line.push_str(cell);
            } else {
                line.push_str(&format!("{cell:<width$}  ", width = widths[c]));
            }
        }
        writeln!(w, "{}", line.trim_end())?;
    }
    Ok(())
}

fn print_fmu(w: &mut dyn Write, fmu: &Described, indent: &str) -> std::io::Result<()> {
    let md = fmu.description();
    // FMI 3.0 renamed the guid its instantiation token.
    let token = if md.fmi_version.trim().starts_with("3.") {
        "instantiationToken"
    } else {
        "guid"
    };
    writeln!(
        w,
        "{indent}model {} (FMI {}, modelIdentifier {}, {token} {})",
        md.model_name,
        md.fmi_version,
        fmu.model_identifier(),
        md.guid
    )?;
    let fmi3 = md.fmi_version.trim().starts_with("3.");
    if let Some(cs) = md.co_simulation() {
        // FMI 3.0 has no canInterpolateInputs: its intermediate inputs are another matter.
        let interpolate = if fmi3 {
            String::new()
        } else {
            format!(", interpolate inputs {}", cs.can_interpolate_inputs)
        };
        writeln!(
            w,
            "{indent}capabilities: variable step size {}, get/set FMU state {}, serialize FMU state {}{interpolate}, max output derivative order {}",
            cs.can_handle_variable_communication_step_size,
            cs.can_get_and_set_fmu_state,
            cs.can_serialize_fmu_state,
            cs.max_output_derivative_order
        )?;
    }
    if let Some(me) = md.model_exchange() {
        let completed = match (fmi3, me.completed_integrator_step_not_needed) {
            (true, needed_not) => format!("needsCompletedIntegratorStep {}", !needed_not),
            (false, true) => "completedIntegratorStep not needed".to_owned(),
            (false, false) => "completedIntegratorStep needed".to_owned(),
        };
        writeln!(
            w,
            "{indent}model exchange: {} continuous states, {} event indicators, {completed}, get/set FMU state {}",
            fmu.continuous_states(),
            md.number_of_event_indicators.unwrap_or(0),
            me.can_get_and_set_fmu_state,
        )?;
    }
    if fmu
        .interfaces
        .iter()
        .any(|i| i.kind == "ScheduledExecution")
    {
        writeln!(
            w,
            "{indent}scheduled execution: declared (cosim does not run it)"
        )?;
    }
    if let Some(e) = &md.default_experiment {
        writeln!(
            w,
            "{indent}default experiment: start {}, stop {}, step {}, tolerance {}",
            e.start_time.map_or("-".into(), |t| t.to_string()),
            e.stop_time.map_or("-".into(), |t| t.to_string()),
            e.step_size.map_or("-".into(), |t| t.to_string()),
            e.tolerance.map_or("-".into(), |t| t.to_string())
        )?;
    }
    writeln!(
        w,
        "{indent}platforms: {}",
        if fmu.platforms.is_empty() {
            "none (no binaries/)".to_owned()
        } else {
            fmu.platforms.join(", ")
        }
    )?;
    match &fmu.binary {
        Ok(binary) => writeln!(w, "{indent}binary for this machine: {}", binary.display())?,
        Err(why) => writeln!(w, "{indent}binary for this machine: none: {why}")?,
    }
    for warning in fmu.warnings() {
        writeln!(w, "{indent}warning: {warning}")?;
    }
    writeln!(w, "{indent}variables:")?;
    let rows = fmu
        .variables
        .iter()
        .map(|v| {
            let kind = match &v.declared_type {
                Some(declared) => format!("{} ({declared})", v.type_text()),
                None => v.type_text(),
            };
            vec![
                v.name.clone(),
                v.causality.clone(),
                v.variability.clone(),
                kind,
                v.unit.clone().unwrap_or_else(|| "-".into()),
                v.start.clone().unwrap_or_else(|| "-".into()),
                v.description.clone().unwrap_or_default(),
            ]
        })
        .collect();
    print_table(
        w,
        &format!("{indent}  "),
        Some(&[
            "name",
            "causality",
            "variability",
            "type",
            "unit",
            "start",
            "description",
        ]),
        rows,
    )
}
