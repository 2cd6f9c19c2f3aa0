//! One run, one way. A [`RunSpec`] is a plain description of a run (no command line in it);
//! [`RunSpec::prepare`] judges every value once and loads the system into a [`Prepared`]
//! run, which instantiates the slaves and runs them for any [`Observer`], returning a
//! [`Report`]. `cosim run`, `cosim sweep`, the Python module, the experiments and the bench
//! all build a spec, so a run is put together here and nowhere else: a new run option is a
//! field of [`RunSpec`], its check in [`RunSpec::check`], and a flag or keyword in each front.

use std::path::{Path, PathBuf};
use std::time::Duration;

use thiserror::Error;

use crate::algorithm::adaptive::{self, CannotSaveState, Settings, Stats, Stepping};
use crate::algorithm::loops::LoopSettings;
use crate::algorithm::{
    Algorithm, Completed, Ended, Experiment, ExperimentError, NonFinite, Observer, Plan, RunError,
    RunOptions,
};
use crate::compat::{run_fmpy, FmpyLayout};
use crate::human::Human;
use crate::importer::model_exchange::{Integration, DEFAULT_TOLERANCE};
use crate::importer::{InstanceOptions, Interface, SolverKind};
use crate::inputs::ExternalInputs;
use crate::isolation;
use crate::pacing::{Paced, RealTime, WallClock};
use crate::results::{select_variables, Columns, ResultsError};
use crate::scenario::Scenario;
use crate::session::{auto_interval, is_fmu, LoadError, LoadedSystem, OpenOptions};
use crate::slave::Slave;
use crate::ssp::{Ssp, SspError};
use crate::system::{parse_param_argument, ParameterAssignment};

/// Where a run's driven inputs come from (`--input`).
#[derive(Clone, Debug, Default, PartialEq)]
pub enum InputSource {
    #[default]
    None,
    /// A CSV file.
    File(PathBuf),
    /// CSV text (Python makes it from a structured array), and what to call it in messages.
    Text { label: String, text: String },
}

impl From<Option<PathBuf>> for InputSource {
    /// `--input FILE`, or none.
    fn from(file: Option<PathBuf>) -> InputSource {
        file.map_or(InputSource::None, InputSource::File)
    }
}

/// `--adaptive RTOL` and its companions, as given (defaults are chosen in
/// [`RunSpec::prepare`], where the grid is known).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdaptiveSpec {
    pub rtol: f64,
    pub atol: Option<f64>,
    pub min_step: Option<f64>,
    pub max_step: Option<f64>,
}

impl AdaptiveSpec {
    pub fn new(rtol: f64) -> AdaptiveSpec {
        AdaptiveSpec {
            rtol,
            atol: None,
            min_step: None,
            max_step: None,
        }
    }

    /// `--adaptive RTOL` and its companions as every front takes them: no RTOL, no adaptive
    /// step (the companions alone do nothing; the command line's `requires` refuses them).
    pub fn given(
        rtol: Option<f64>,
        atol: Option<f64>,
        min_step: Option<f64>,
        max_step: Option<f64>,
    ) -> Option<AdaptiveSpec> {
        rtol.map(|rtol| AdaptiveSpec {
            rtol,
            atol,
            min_step,
            max_step,
        })
    }
}

/// Where the FMU instances live.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Hosting {
    #[default]
    InProcess,
    /// Each instance in a child process of its own (`--isolate`): `host` is the `cosim`
    /// binary, run as its `slave-host` command; every call is given `call_timeout` seconds
    /// (default [`isolation::DEFAULT_CALL_TIMEOUT`]).
    Isolated {
        host: PathBuf,
        call_timeout: Option<f64>,
    },
}

/// Another host's semantics, reproduced for a bit-for-bit comparison (`--compat`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Compat {
    /// fmpy 0.3.32's `simulate_ssp` (see [`crate::compat`]).
    Fmpy,
}

/// Everything a run is, as plain data. [`RunSpec::new`] gives the defaults of `cosim run`.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSpec {
    /// An `.ssp` archive, a directory holding SystemStructure.ssd, or a single `.fmu`.
    pub source: PathBuf,
    /// A parameter set of the SSP's resources/, applied after the SSD's own bindings.
    pub parameter_set: Option<String>,
    /// `instance.variable=value` assignments, after the parameter set.
    pub params: Vec<String>,
    pub start: Option<f64>,
    pub stop: Option<f64>,
    pub step: Option<f64>,
    pub output_interval: Option<f64>,
    /// The relative tolerance passed to every FMU; default: each FMU's DefaultExperiment's.
    pub tolerance: Option<f64>,
    pub algorithm: Algorithm,
    /// Input extrapolation order: 0, 1 or 2.
    pub extrapolation: u8,
    pub adaptive: Option<AdaptiveSpec>,
    /// Names or globs of the variables to record; empty: the default choice.
    pub variables: Vec<String>,
    pub input: InputSource,
    pub lenient: bool,
    pub hosting: Hosting,
    /// The FMUs' logging (`loggingOn`) and whether their messages are shown.
    pub logging: InstanceOptions,
    pub compat: Option<Compat>,
    /// Pass the nominal step to every `fmi2DoStep` instead of `t_{k+1} - t_k`
    /// ([`crate::algorithm::RunOptions::constant_step`]).
    pub constant_step: bool,
    /// What a NaN or infinite output passed along a connection does.
    pub non_finite: NonFinite,
    /// The interface every FMU runs through (`--interface-type`); `None`: Co-Simulation
    /// where an FMU offers it, else Model Exchange.
    pub interface: Option<Interface>,
    /// The solver of the Model Exchange FMUs (`--solver`); `None`: [`SolverKind::default`].
    pub solver: Option<SolverKind>,
    /// Rows also just before and after each event of a Model Exchange FMU run alone
    /// (`--record-events`, FMPy's `record_events`).
    pub record_events: bool,
    /// `--step-of INSTANCE=H`: that component steps every H, a whole multiple of the step
    /// (over the SSD's `osp:StepSizeHint` for it).
    pub step_of: Vec<(String, f64)>,
    /// `--scenario FILE`: timed actions on the system's variables, in libcosim's format.
    pub scenario: Option<PathBuf>,
    /// How algebraic loops are iterated (`--loop-solver`, `--loop-tolerance`,
    /// `--max-loop-iterations`); idle for a system without loops.
    pub loops: LoopSettings,
    /// `--real-time FACTOR`: rows paced at FACTOR times wall time ([`crate::pacing`]).
    pub real_time: Option<f64>,
}

impl RunSpec {
    pub fn new(source: impl Into<PathBuf>) -> RunSpec {
        RunSpec {
            source: source.into(),
            parameter_set: None,
            params: Vec::new(),
            start: None,
            stop: None,
            step: None,
            output_interval: None,
            tolerance: None,
            algorithm: Algorithm::GaussSeidel,
            extrapolation: 0,
            adaptive: None,
            variables: Vec::new(),
            input: InputSource::None,
            lenient: false,
            hosting: Hosting::InProcess,
            logging: InstanceOptions::default(),
            compat: None,
            constant_step: false,
            non_finite: NonFinite::Stop,
            interface: None,
            solver: None,
            record_events: false,
            step_of: Vec::new(),
            scenario: None,
            loops: LoopSettings::default(),
            real_time: None,
        }
    }
}

/// `INSTANCE=H` as `--step-of` takes it (the step in seconds).
pub fn parse_step_of(text: &str) -> Result<(String, f64), String> {
    let (instance, h) = text
        .rsplit_once('=')
        .ok_or_else(|| format!("`{text}` is not INSTANCE=H"))?;
    let h: f64 = h
        .trim()
        .parse()
        .map_err(|_| format!("`{text}`: `{h}` is not a number"))?;
    if instance.is_empty() {
        return Err(format!("`{text}` names no instance"));
    }
    Ok((instance.to_string(), h))
}

/// Why a run could not be prepared or started. Each message is the one line `cosim` prints.
#[derive(Debug, Error)]
pub enum SpecError {
    #[error("{flag} {value}: a time must be finite")]
    NotFinite { flag: &'static str, value: f64 },
    #[error("{flag} {value}: must be a positive number")]
    NotPositive { flag: &'static str, value: f64 },
    #[error("--extrapolation must be 0 (hold), 1 (linear) or 2 (quadratic), got {0}")]
    Extrapolation(u8),
    #[error("--call-timeout must be a positive number of seconds, got {}", Human(*.0))]
    CallTimeout(f64),
    /// Two settings that cannot go together, or a setting the source cannot take.
    #[error("{0}")]
    Conflict(String),
    #[error("{0}")]
    Param(String),
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
    #[error(transparent)]
    Load(#[from] LoadError),
    #[error(transparent)]
    Ssp(#[from] SspError),
    #[error("{source}: no --stop given and no DefaultExperiment stopTime", source = .0.display())]
    NoStop(PathBuf),
    #[error("{0}")]
    Adaptive(String),
    #[error("{0}")]
    Inputs(String),
    #[error("{0}")]
    Scenario(String),
    #[error(transparent)]
    Results(#[from] ResultsError),
    #[error(transparent)]
    States(#[from] CannotSaveState),
}

impl RunSpec {
    /// Every check that needs only the spec's values, in the order `cosim run` has always
    /// made them (so that of two mistakes the same one is named).
    pub fn check(&self) -> Result<(), SpecError> {
        for (flag, value) in [
            ("--start", self.start),
            ("--stop", self.stop),
            ("--step", self.step),
        ] {
            if let Some(value) = value.filter(|v| !v.is_finite()) {
                return Err(SpecError::NotFinite { flag, value });
            }
        }
        if let Some(h) = self.step.filter(|h| *h <= 0.0) {
            return Err(ExperimentError::Step(h).into());
        }
        if let (Some(start), Some(stop)) = (self.start, self.stop) {
            if stop <= start {
                return Err(ExperimentError::Stop { start, stop }.into());
            }
        }
        if self.extrapolation > 2 {
            return Err(SpecError::Extrapolation(self.extrapolation));
        }
        if self.compat.is_some() {
            if self.extrapolation > 0 {
                return Err(SpecError::Conflict(format!(
                    "--extrapolation {} is not available with --compat: fmpy's simulate_ssp passes no input derivatives",
                    self.extrapolation,
                )));
            }
            if self.adaptive.is_some() {
                return Err(SpecError::Conflict(
                    "--adaptive is not available with --compat: fmpy's simulate_ssp steps at a fixed size"
                        .into(),
                ));
            }
            if self.constant_step {
                return Err(SpecError::Conflict(
                    "--constant-step is not needed with --compat fmpy: fmpy's own time loop passes the nominal step"
                        .into(),
                ));
            }
        }
        if self.constant_step && self.adaptive.is_some() {
            return Err(SpecError::Conflict(
                "--constant-step fixes the step passed to each FMU, --adaptive chooses it: use one or the other"
                    .into(),
            ));
        }
        let adaptive = self.adaptive.as_ref();
        for (flag, value) in [
            ("--output-interval", self.output_interval),
            ("--tolerance", self.tolerance),
            ("--adaptive", adaptive.map(|a| a.rtol)),
            ("--atol", adaptive.and_then(|a| a.atol)),
            ("--min-step", adaptive.and_then(|a| a.min_step)),
            ("--max-step", adaptive.and_then(|a| a.max_step)),
            ("--loop-tolerance", Some(self.loops.tolerance)),
            ("--loop-relaxation", Some(self.loops.relaxation)),
            ("--real-time", self.real_time),
        ] {
            if let Some(value) = value.filter(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(SpecError::NotPositive { flag, value });
            }
        }
        if self.loops.max_iterations == 0 {
            return Err(SpecError::Conflict(
                "--max-loop-iterations 0: must be at least 1".into(),
            ));
        }
        if self.record_events {
            let with = if self.adaptive.is_some() {
                Some("--adaptive")
            } else if self.compat.is_some() {
                Some("--compat")
            } else if matches!(self.hosting, Hosting::Isolated { .. }) {
                Some("--isolate")
            } else {
                None
            };
            if let Some(flag) = with {
                return Err(SpecError::Conflict(format!(
                    "--record-events is not available with {flag}: it records a Model Exchange \
                     FMU run alone, in this process, at a fixed step"
                )));
            }
        }
        self.check_step_of()?;
        if let Some(file) = &self.scenario {
            let with = if self.adaptive.is_some() {
                Some("--adaptive, whose retried steps would act twice")
            } else if self.compat.is_some() {
                Some("--compat: fmpy's simulate_ssp has no scenarios")
            } else {
                None
            };
            if let Some(with) = with {
                return Err(SpecError::Conflict(format!(
                    "--scenario {} is not available with {with}",
                    file.display()
                )));
            }
        }
        self.call_timeout()?;
        self.assignments()?;
        Ok(())
    }

    /// `--step-of`'s values, and the settings it cannot go with.
    fn check_step_of(&self) -> Result<(), SpecError> {
        for (i, (instance, h)) in self.step_of.iter().enumerate() {
            if !(h.is_finite() && *h > 0.0) {
                return Err(SpecError::Conflict(format!(
                    "--step-of {instance}={}: the step must be a positive number",
                    Human(*h)
                )));
            }
            if self.step_of[..i].iter().any(|(other, _)| other == instance) {
                return Err(SpecError::Conflict(format!(
                    "--step-of {instance}={}: `{instance}` is given a step twice",
                    Human(*h)
                )));
            }
        }
        let Some((instance, h)) = self.step_of.first() else {
            return Ok(());
        };
        let with = if self.adaptive.is_some() {
            Some("--adaptive, which chooses one step for every component")
        } else if self.compat.is_some() {
            Some("--compat: fmpy's simulate_ssp steps every FMU at the one step")
        } else if self.record_events {
            Some("--record-events, which records one FMU run alone")
        } else if self.extrapolation > 0 {
            Some("--extrapolation, whose polynomials assume every input changes at each step")
        } else {
            None
        };
        match with {
            Some(with) => Err(SpecError::Conflict(format!(
                "--step-of {instance}={} is not available with {with}",
                Human(*h)
            ))),
            None => Ok(()),
        }
    }

    /// Per component, how many base steps `step` each of its steps spans: `--step-of`'s,
    /// else the SSD's `osp:StepSizeHint`, else 1; each must be a whole multiple of `step`.
    /// The hints are not used where the run steps every component alike (`--adaptive`,
    /// `--compat`, `--extrapolation`, `--record-events`): a warning says so.
    fn step_factors(
        &self,
        loaded: &LoadedSystem,
        experiment: &Experiment,
        warnings: &mut Vec<String>,
    ) -> Result<Vec<u64>, SpecError> {
        let system = &loaded.system;
        for (instance, h) in &self.step_of {
            if !system.components.iter().any(|c| &c.name == instance) {
                let names: Vec<&str> = system.components.iter().map(|c| c.name.as_str()).collect();
                return Err(SpecError::Conflict(format!(
                    "--step-of {instance}={}: {} has no component `{instance}` (it has {})",
                    Human(*h),
                    system.file,
                    names.join(", ")
                )));
            }
        }
        let uniform = if self.adaptive.is_some() {
            Some("--adaptive")
        } else if self.compat.is_some() {
            Some("--compat")
        } else if self.extrapolation > 0 {
            Some("--extrapolation")
        } else if self.record_events {
            Some("--record-events")
        } else {
            None
        };
        let mut factors = Vec::with_capacity(system.components.len());
        for (component, hint) in system.components.iter().zip(&loaded.step_hints) {
            let given = self.step_of.iter().find(|(i, _)| *i == component.name);
            let (h, from) = match (given, hint) {
                (Some((_, h)), _) => (*h, format!("--step-of {}={}", component.name, Human(*h))),
                (None, Some(h)) => {
                    if let Some(flag) = uniform {
                        warnings.push(format!(
                            "{}: the osp:StepSizeHint {} of `{}` is not used with {flag}:                              every component steps at {}",
                            system.file,
                            Human(*h),
                            component.name,
                            Human(experiment.step)
                        ));
                        factors.push(1);
                        continue;
                    }
                    (
                        *h,
                        format!(
                            "{}: the osp:StepSizeHint {} of `{}`",
                            system.file,
                            Human(*h),
                            component.name
                        ),
                    )
                }
                (None, None) => {
                    factors.push(1);
                    continue;
                }
            };
            let factor = experiment.multiple(h).map_err(|(below, above)| {
                SpecError::Conflict(format!(
                    "{from} is not a whole multiple of the step {}; the nearest that are: {} \
                     and {}",
                    Human(experiment.step),
                    Human(below),
                    Human(above)
                ))
            })?;
            factors.push(factor);
        }
        Ok(factors)
    }

    /// A warning for each flag given that cannot act on this system, said once before the
    /// run rather than left to look as if it had.
    fn idle_flags(&self, loaded: &LoadedSystem, plan: &Plan) -> Vec<String> {
        let mut idle = Vec::new();
        let interpolates = loaded.fmus.iter().any(|fmu| {
            fmu.interface() == crate::importer::Interface::CoSimulation
                && fmu
                    .description()
                    .co_simulation()
                    .is_some_and(|cs| cs.can_interpolate_inputs)
        });
        if self.extrapolation > 0 && !interpolates {
            idle.push(format!(
                "--extrapolation {}: no FMU of {} can interpolate its inputs \
                 (canInterpolateInputs), so every input is held over each step as without it",
                self.extrapolation,
                self.source.display()
            ));
        }
        // Only where --adaptive will run: a system it refuses gets that one error instead.
        let saves_state = loaded.fmus.iter().all(|fmu| {
            let md = fmu.description();
            match fmu.interface() {
                crate::importer::Interface::CoSimulation => md
                    .co_simulation()
                    .is_some_and(|cs| cs.can_get_and_set_fmu_state),
                crate::importer::Interface::ModelExchange => md
                    .model_exchange()
                    .is_some_and(|me| me.can_get_and_set_fmu_state),
            }
        });
        if self.adaptive.is_some() && saves_state && plan.exchanged_reals() == 0 {
            idle.push(format!(
                "--adaptive: {} exchanges no Real output, so there is no error to estimate: \
                 every step is accepted and grows to --max-step",
                self.source.display()
            ));
        }
        idle
    }

    /// The parsed `params`.
    fn assignments(&self) -> Result<Vec<ParameterAssignment>, SpecError> {
        self.params
            .iter()
            .map(|p| parse_param_argument(p))
            .collect::<Result<Vec<_>, _>>()
            .map_err(SpecError::Param)
    }

    fn call_timeout(&self) -> Result<Duration, SpecError> {
        match &self.hosting {
            Hosting::Isolated {
                call_timeout: Some(t),
                ..
            } => Duration::try_from_secs_f64(*t)
                .ok()
                .filter(|d| !d.is_zero())
                .ok_or(SpecError::CallTimeout(*t)),
            _ => Ok(isolation::DEFAULT_CALL_TIMEOUT),
        }
    }

    /// Checks the spec, loads the system and lays out the run: its grid, its columns, its
    /// driven inputs. Nothing is instantiated yet.
    pub fn prepare(&self) -> Result<Prepared, SpecError> {
        self.check()?;
        let open = OpenOptions {
            lenient: self.lenient,
            interface: self.interface,
        };
        let mut loaded = LoadedSystem::open_with(
            &self.source,
            self.parameter_set.as_deref(),
            &self.assignments()?,
            open,
        )?;
        let mut warnings = loaded.warnings.clone();
        let start = self.start.or(loaded.default_start).unwrap_or(0.0);
        let stop = self
            .stop
            .or(loaded.default_stop)
            .ok_or_else(|| SpecError::NoStop(self.source.clone()))?;
        let step = match loaded.step(self.step)? {
            Some(step) => step,
            None if stop > start => {
                let step = auto_interval(stop - start);
                warnings.push(format!(
                    "{}: no --step given and no DefaultExperiment stepSize: stepping at {} s, \
                     FMPy's choice for {} s (500 to 1000 steps of a round size); give --step \
                     to choose",
                    self.source.display(),
                    Human(step),
                    Human(stop - start)
                ));
                step
            }
            None => return Err(ExperimentError::Stop { start, stop }.into()),
        };
        let mut experiment = Experiment { start, stop, step };
        // The child process loads the FMU from its file, laid out as declared.
        if let (Hosting::Isolated { .. }, Some((c, fmu))) = (
            &self.hosting,
            loaded
                .system
                .components
                .iter()
                .zip(&loaded.fmus)
                .find(|(_, fmu)| fmu.has_structural_values()),
        ) {
            return Err(SpecError::Conflict(format!(
                "--isolate runs `{}` as its file declares it, and --param sets its structural \
                 parameters ({}): run it in process",
                c.name,
                fmu.structural_names().join(", ")
            )));
        }
        self.integrate_model_exchange(&mut loaded, &experiment)?;
        if self.compat.is_some() {
            // For its warnings: fmpy steps every component alike.
            self.step_factors(&loaded, &experiment, &mut warnings)?;
            return self.prepare_compat(loaded, experiment, warnings);
        }
        let mut output_every = match (self.output_interval, &self.adaptive) {
            (Some(interval), None) => experiment.output_every(interval)?,
            _ => 1,
        };
        let adaptive = match &self.adaptive {
            Some(given) => {
                // The output grid, whose step is the output interval.
                let grid = Experiment {
                    step: self.output_interval.unwrap_or(step),
                    ..experiment
                };
                grid.steps()?;
                let settings = Settings::new(
                    given.rtol,
                    given.atol,
                    step,
                    given.min_step,
                    given.max_step,
                    &grid,
                )
                .map_err(SpecError::Adaptive)?;
                // An adaptive run's rows are at the same times as a fixed-step run's, t0 + k h
                // for every m-th k, where the output interval is m steps; an interval that
                // is no multiple of the step (allowed here, not there) has rows at t0 + j DT.
                match self
                    .output_interval
                    .map(|interval| experiment.output_every(interval))
                {
                    Some(Ok(every)) => output_every = every,
                    Some(Err(_)) => experiment = grid,
                    None => {}
                }
                Some(settings)
            }
            None => None,
        };
        let steps = experiment.steps()?;
        let step_factors = self.step_factors(&loaded, &experiment, &mut warnings)?;
        let system = &loaded.system;
        // A loop is iterated as one exchange at every point; with several rates its parts
        // would exchange at different points, which no iteration here defines.
        if let (Some(first), true) = (system.loops.first(), step_factors.iter().any(|&f| f > 1)) {
            return Err(SpecError::Conflict(format!(
                "{}: several rates (--step-of, osp:StepSizeHint) are not supported in a system \
                 with an algebraic loop ({})",
                system.file,
                first.join(" -> ")
            )));
        }
        let scenario = match &self.scenario {
            None => Scenario::none(),
            Some(file) => {
                let scenario = Scenario::read(file, system).map_err(SpecError::Scenario)?;
                scenario
                    .check_times(experiment.start, experiment.stop)
                    .map_err(SpecError::Scenario)?;
                scenario
            }
        };
        let naming = system.naming;
        let inputs = match &self.input {
            InputSource::None => Ok(ExternalInputs::none()),
            InputSource::File(file) => ExternalInputs::read(file, system, naming),
            InputSource::Text { label, text } => ExternalInputs::parse(label, text, system, naming),
        }
        .map_err(|e| SpecError::Inputs(e.to_string()))?;
        let mut plan = exchange_plan(system, &scenario);
        let recorded = if self.variables.is_empty() {
            loaded.default_variables()
        } else {
            select_variables(system, &self.variables)?
        };
        let columns = Columns::for_variables(system, &mut plan, &recorded)?;
        warnings.extend(system.warnings.iter().cloned());
        warnings.extend(inputs.warnings().iter().cloned());
        warnings.extend(self.idle_flags(&loaded, &plan));
        let options = RunOptions {
            algorithm: self.algorithm,
            inputs,
            tolerances: loaded.tolerances(self.tolerance),
            output_every,
            constant_step: self.constant_step,
            non_finite: self.non_finite,
            record_events: self.record_events,
            step_factors,
            scenario,
        };
        Ok(Prepared {
            experiment,
            step,
            steps,
            options,
            stepping: Stepping {
                extrapolation: self.extrapolation,
                adaptive,
                loops: self.loops,
            },
            plan,
            columns,
            warnings,
            fmpy: None,
            hosting: self.hosting.clone(),
            call_timeout: self.call_timeout()?,
            logging: self.logging.clone(),
            real_time: self.real_time,
            loaded,
        })
    }

    /// Gives every Model Exchange FMU its solver: the relative tolerance is `--tolerance`,
    /// else the FMU's DefaultExperiment tolerance, else FMPy's 1e-5; Euler steps at the
    /// communication step; CVODE's longest step is a 50th of the interval, as FMPy's.
    fn integrate_model_exchange(
        &self,
        loaded: &mut LoadedSystem,
        experiment: &Experiment,
    ) -> Result<(), SpecError> {
        if self.record_events && loaded.fmus.len() > 1 {
            return Err(SpecError::Conflict(format!(
                "--record-events records a Model Exchange FMU run alone, and {} has {} \
                 components",
                loaded.system.file,
                loaded.fmus.len()
            )));
        }
        let me: Vec<String> = loaded
            .system
            .components
            .iter()
            .zip(&loaded.fmus)
            .filter(|(_, fmu)| fmu.interface() == Interface::ModelExchange)
            .map(|(c, _)| c.name.clone())
            .collect();
        if me.is_empty() {
            return Ok(());
        }
        let refuse = |what: &str| {
            SpecError::Conflict(format!(
                "{what} runs Co-Simulation FMUs only, and `{}` runs as Model Exchange \
                 (--interface-type me, or an FMU without Co-Simulation)",
                me[0]
            ))
        };
        if self.compat.is_some() {
            return Err(refuse("--compat"));
        }
        let tolerances = loaded.tolerances(self.tolerance);
        for (fmu, tolerance) in loaded.fmus.iter_mut().zip(tolerances) {
            fmu.set_integration(Integration {
                solver: self.solver.unwrap_or_default(),
                relative_tolerance: tolerance.unwrap_or(DEFAULT_TOLERANCE),
                euler_step: experiment.step,
                max_step: Some((experiment.stop - experiment.start) / 50.0),
            });
        }
        Ok(())
    }

    /// `--compat fmpy`: fmpy's own grid and columns, the SSD's connectors.
    fn prepare_compat(
        &self,
        loaded: LoadedSystem,
        experiment: Experiment,
        warnings: Vec<String>,
    ) -> Result<Prepared, SpecError> {
        if !matches!(self.input, InputSource::None) {
            return Err(SpecError::Conflict(
                "--compat reproduces a run without driven inputs: it takes no --input".into(),
            ));
        }
        if self.output_interval.is_some() || self.tolerance.is_some() {
            return Err(SpecError::Conflict(
                "--compat fmpy records every step and passes no tolerance, as simulate_ssp does: \
                 it takes no --output-interval and no --tolerance"
                    .into(),
            ));
        }
        if is_fmu(&self.source) || !self.variables.is_empty() {
            return Err(SpecError::Conflict(
                "--compat fmpy runs an SSP and records its connectors: it takes no single FMU and no --variables".into(),
            ));
        }
        // The connectors are the SSD's, which the resolved system does not keep.
        let ssp = Ssp::open(&self.source)?;
        let plan = Plan::new(&loaded.system);
        let layout = FmpyLayout::new(&ssp, &loaded.system, &plan).map_err(SpecError::Conflict)?;
        Ok(Prepared {
            experiment,
            step: experiment.step,
            steps: 0,
            options: RunOptions::default(),
            stepping: Stepping::default(),
            plan,
            columns: layout.columns.clone(),
            warnings,
            fmpy: Some(layout),
            hosting: self.hosting.clone(),
            call_timeout: self.call_timeout()?,
            logging: self.logging.clone(),
            real_time: self.real_time,
            loaded,
        })
    }
}

/// A run laid out and ready: the loaded system, its grid, what is recorded. It can be run
/// any number of times, each time on fresh (or reset) slaves.
#[derive(Debug)]
pub struct Prepared {
    /// The grid of the run: for an adaptive run, the rows' grid (its step is the output
    /// interval).
    pub experiment: Experiment,
    /// The communication step (for an adaptive run, the first one).
    pub step: f64,
    /// The communication steps of the grid.
    pub steps: u64,
    pub options: RunOptions,
    pub stepping: Stepping,
    plan: Plan,
    /// What each row holds, after `time`.
    pub columns: Columns,
    /// What loading and checking the system found that a user should hear of, a line each.
    pub warnings: Vec<String>,
    fmpy: Option<FmpyLayout>,
    hosting: Hosting,
    call_timeout: Duration,
    logging: InstanceOptions,
    real_time: Option<f64>,
    // Last: the instances made from it are dropped first by callers that hold both.
    pub loaded: LoadedSystem,
}

/// What a run that reached its end did.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    pub completed: Completed,
    /// The counts `--stats` writes (none for `--compat`, which is not our algorithm).
    pub stats: Option<Stats>,
    /// The adaptive step's limit below which steps were kept over the tolerance.
    min_step: Option<f64>,
    /// How a `--real-time` run kept to its factor.
    pub real_time: Option<RealTime>,
}

impl Report {
    /// The warning that pairs of steps at `--min-step` were kept with an error estimate over
    /// the tolerance, if any were.
    pub fn min_step_warning(&self) -> Option<String> {
        let stats = self.stats.as_ref().filter(|s| s.forced > 0)?;
        Some(format!(
            "warning: {} pairs of steps at --min-step {} were kept with an error estimate \
             above the tolerance (at worst {} times it)",
            stats.forced,
            Human(self.min_step.unwrap_or(0.0)),
            Human(stats.worst_forced_error)
        ))
    }

    /// How `cosim` tells of an FMU that ended the run before `stop`, if one did.
    pub fn ended_note(&self, stop: f64) -> Option<String> {
        self.completed
            .ended
            .as_ref()
            .map(|end| ended_note(end, stop))
    }
}

/// How `cosim` tells of an FMU that ended the simulation before the stop time.
pub fn ended_note(end: &Ended, stop: f64) -> String {
    let when = match end.reported {
        Some(t) if t == end.time => String::new(),
        Some(t) => format!(
            "; its {} {} is outside the step, so the last row is at the step's end",
            end.reported_as,
            Human(t)
        ),
        None => "; it did not say when, so the last row is at the step's end".into(),
    };
    format!(
        "{} ended the simulation at t = {}, before the stop time {} (the FMU asked to \
         terminate: fmi2DoStep's fmi2Discard with fmi2Terminated, or terminateSimulation in \
         FMI 3.0 and in Model Exchange): a normal end, the results are complete{when}",
        end.slave,
        Human(end.time),
        Human(stop),
    )
}

impl Prepared {
    /// The rows a complete run records: one per output point, and the stop time.
    pub fn rows(&self) -> u64 {
        if self.fmpy.is_some() {
            return 0;
        }
        let every = self.options.output_every.max(1);
        self.steps / every + 1 + u64::from(!self.steps.is_multiple_of(every))
    }

    pub fn system(&self) -> &crate::system::System {
        &self.loaded.system
    }

    /// The exchange as laid out for this run (where each column's value is kept).
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// One instance per component, in this process or each in a child process, as the
    /// spec's hosting says; for an adaptive run, each must be able to save its state.
    pub fn instantiate(&self) -> Result<Vec<Box<dyn Slave>>, SpecError> {
        let slaves = match &self.hosting {
            Hosting::InProcess => self.loaded.instantiate(&self.logging)?,
            Hosting::Isolated { host, .. } => {
                self.loaded
                    .instantiate_isolated(host, &self.logging, self.call_timeout)?
            }
        };
        if self.stepping.adaptive.is_some() {
            adaptive::check_states(&slaves)?;
        }
        Ok(slaves)
    }

    /// Runs on `slaves` (from [`Prepared::instantiate`], or reset since), recording into
    /// `observer`. A failure keeps the rows recorded so far with the observer.
    pub fn run(
        &mut self,
        slaves: &mut [Box<dyn Slave>],
        observer: &mut dyn Observer,
    ) -> Result<Report, RunError> {
        let Some(factor) = self.real_time else {
            return self.run_unpaced(slaves, observer);
        };
        let mut paced = Paced::new(observer, factor, WallClock::default());
        let mut report = self.run_unpaced(slaves, &mut paced)?;
        report.real_time = Some(paced.report());
        Ok(report)
    }

    fn run_unpaced(
        &mut self,
        slaves: &mut [Box<dyn Slave>],
        observer: &mut dyn Observer,
    ) -> Result<Report, RunError> {
        let system = &self.loaded.system;
        if let Some(layout) = &self.fmpy {
            let e = &self.experiment;
            let completed = run_fmpy(system, slaves, layout, (e.start, e.stop, e.step), observer)?;
            return Ok(Report {
                completed,
                stats: None,
                min_step: None,
                real_time: None,
            });
        }
        stepped(
            system,
            &mut self.plan,
            (&self.experiment, &self.options, &self.stepping),
            slaves,
            observer,
        )
    }

    /// [`Prepared::run`] on `system`, a copy of [`Prepared::system`] whose parameters differ
    /// (a sweep's run), with a plan of its own.
    pub fn run_variant(
        &self,
        system: &crate::system::System,
        slaves: &mut [Box<dyn Slave>],
        observer: &mut dyn Observer,
    ) -> Result<Report, RunError> {
        stepped(
            system,
            &mut exchange_plan(system, &self.options.scenario),
            (&self.experiment, &self.options, &self.stepping),
            slaves,
            observer,
        )
    }

    pub fn source(&self) -> &Path {
        Path::new(&self.loaded.system.file)
    }
}

/// The exchange of `system` before any recorded column is added: a connected input the
/// scenario acts on has a slot of its own, recorded as the FMU is given it. A run and each
/// run of a sweep lay it out alike, so the sweep's metric columns index either.
fn exchange_plan(system: &crate::system::System, scenario: &Scenario) -> Plan {
    let mut plan = Plan::new(system);
    plan.echo_inputs(system, &scenario.driven_inputs());
    plan
}

/// Our algorithms' run of `system` over `plan` (laid out for it), as a [`Report`].
fn stepped(
    system: &crate::system::System,
    plan: &mut Plan,
    (experiment, options, stepping): (&Experiment, &RunOptions, &Stepping),
    slaves: &mut [Box<dyn Slave>],
    observer: &mut dyn Observer,
) -> Result<Report, RunError> {
    let (completed, stats) = adaptive::run_stepping(
        system, slaves, plan, experiment, options, stepping, observer,
    )?;
    Ok(Report {
        completed,
        stats: Some(stats),
        min_step: stepping.adaptive.map(|a| a.min_step),
        real_time: None,
    })
}
