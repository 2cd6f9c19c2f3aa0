//! Model Exchange: an FMU that gives its equations (derivatives, event indicators) and leaves
//! the integration to the host. [`MeSlave`] integrates one with a solver of the `ode` crate
//! and handles its events, behind the same [`Slave`] interface as a Co-Simulation instance,
//! so the coupling algorithms and the results do not know which interface runs
//! (docs/semantics.md, "Model Exchange").
//!
//! The FMI calls themselves are the version's instance's ([`ModelExchange`], implemented by
//! the FMI 2.0 [`super::Instance`] and the FMI 3.0 [`super::fmi3::Fmi3Instance`] when they
//! were instantiated for Model Exchange).

use std::collections::HashMap;

use ode::{Reached, Settings, Solver, SolverError};

use crate::human::Human;
use crate::slave::{FmiVersion, Slave, SlaveError, StepOutcome};

/// What `fmi2NewDiscreteStates` / `fmi3UpdateDiscreteStates` said.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EventUpdate {
    pub discrete_states_need_update: bool,
    pub terminate_simulation: bool,
    pub nominals_changed: bool,
    pub values_changed: bool,
    pub next_event_time: Option<f64>,
}

/// The Model Exchange calls of one instance, each checked as the Co-Simulation calls are:
/// its status, the lengths of its vectors, and (for what the FMU computes) finite values.
pub trait ModelExchange: Slave + Send {
    fn set_time(&mut self, time: f64) -> Result<(), SlaveError>;
    fn set_continuous_states(&mut self, states: &[f64]) -> Result<(), SlaveError>;
    fn get_derivatives(&mut self, derivatives: &mut [f64]) -> Result<(), SlaveError>;
    fn get_event_indicators(&mut self, indicators: &mut [f64]) -> Result<(), SlaveError>;
    fn get_continuous_states(&mut self, states: &mut [f64]) -> Result<(), SlaveError>;
    fn get_nominals_of_continuous_states(&mut self, nominals: &mut [f64])
        -> Result<(), SlaveError>;
    fn enter_event_mode(&mut self) -> Result<(), SlaveError>;
    fn update_discrete_states(&mut self) -> Result<EventUpdate, SlaveError>;
    fn enter_continuous_time_mode(&mut self) -> Result<(), SlaveError>;
    /// Returns (enterEventMode, terminateSimulation).
    fn completed_integrator_step(
        &mut self,
        no_set_fmu_state_prior: bool,
    ) -> Result<(bool, bool), SlaveError>;
    /// What the FMU says its number of continuous states is, where the version can ask
    /// (FMI 3.0's `fmi3GetNumberOfContinuousStates`); `None` for FMI 2.0.
    fn number_of_continuous_states(&mut self) -> Result<Option<usize>, SlaveError> {
        Ok(None)
    }
    /// As [`ModelExchange::number_of_continuous_states`], for the event indicators.
    fn number_of_event_indicators(&mut self) -> Result<Option<usize>, SlaveError> {
        Ok(None)
    }
    /// The name of the call that sets discrete states, for messages.
    fn update_call(&self) -> &'static str;
}

/// The first value that is not finite, as the error of `call`.
pub(crate) fn finite(
    slave: &str,
    call: &'static str,
    what: &str,
    values: &[f64],
) -> Result<(), SlaveError> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(SlaveError {
            slave: slave.to_owned(),
            call,
            status: if values[i].is_nan() {
                format!("a NaN {what}")
            } else {
                format!("an infinite {what}")
            },
            message: format!("{what} {i} = {}", values[i]),
        }),
    }
}

/// Which solver integrates a Model Exchange FMU.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SolverKind {
    /// CVODE (BDF with Newton iteration and root finding), as FMPy's default.
    #[default]
    Cvode,
    /// Forward Euler with a fixed step, events seen at the end of a step (FMPy's and
    /// fmusim's `euler`).
    Euler,
}

impl SolverKind {
    /// The names every front parses, in the order `--help` lists them.
    pub const NAMES: [&'static str; 2] = ["cvode", "euler"];

    pub fn name(self) -> &'static str {
        match self {
            SolverKind::Cvode => "cvode",
            SolverKind::Euler => "euler",
        }
    }
}

impl std::str::FromStr for SolverKind {
    type Err = String;
    fn from_str(s: &str) -> Result<SolverKind, String> {
        match s {
            "cvode" => Ok(SolverKind::Cvode),
            "euler" => Ok(SolverKind::Euler),
            other => Err(format!(
                "unknown solver `{other}`; the solvers are {}",
                SolverKind::NAMES.join(", ")
            )),
        }
    }
}

/// How a Model Exchange FMU is integrated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Integration {
    pub solver: SolverKind,
    /// The solver's relative tolerance; the absolute tolerance of each state is this times
    /// the state's nominal value, as FMPy sets CVODE's.
    pub relative_tolerance: f64,
    /// Euler's fixed step (the communication step, `--step`).
    pub euler_step: f64,
    /// CVODE's longest internal step; `None`: no limit. FMPy's `simulate_fmu` gives a 50th
    /// of the simulated interval, which keeps CVODE from stepping over a short excursion of
    /// an indicator.
    pub max_step: Option<f64>,
}

impl Default for Integration {
    fn default() -> Integration {
        Integration {
            solver: SolverKind::default(),
            relative_tolerance: DEFAULT_TOLERANCE,
            euler_step: 1e-3,
            max_step: None,
        }
    }
}

/// FMPy's relative tolerance for a Model Exchange run when neither the user nor the FMU's
/// DefaultExperiment gives one.
pub const DEFAULT_TOLERANCE: f64 = 1e-5;

impl Integration {
    /// The command-line form a child process is given (`--isolate`): every number in its
    /// shortest round-trip form, so the child integrates with the very same values.
    pub fn to_arg(&self) -> String {
        format!(
            "{},{:?},{:?},{}",
            self.solver.name(),
            self.relative_tolerance,
            self.euler_step,
            self.max_step
                .map_or("none".to_string(), |h| format!("{h:?}"))
        )
    }

    /// [`Integration::to_arg`] read back.
    pub fn from_arg(text: &str) -> Result<Integration, String> {
        let bad = || format!("`{text}` is not SOLVER,RTOL,EULER_STEP,MAX_STEP");
        let parts: Vec<&str> = text.split(',').collect();
        let [solver, rtol, step, max] = parts[..] else {
            return Err(bad());
        };
        let number = |s: &str| s.parse::<f64>().map_err(|_| bad());
        Ok(Integration {
            solver: solver.parse()?,
            relative_tolerance: number(rtol)?,
            euler_step: number(step)?,
            max_step: match max {
                "none" => None,
                h => Some(number(h)?),
            },
        })
    }

    fn solver(&self, settings: &Settings) -> Result<Box<dyn Solver>, SolverError> {
        match self.solver {
            SolverKind::Euler => Ok(Box::new(ode::Euler::new(settings, self.euler_step)?)),
            SolverKind::Cvode => {
                let mut cvode = ode::Cvode::new(settings)?;
                if let Some(step) = self.max_step {
                    cvode.set_max_step(step)?;
                }
                Ok(Box::new(cvode))
            }
        }
    }
}

/// What the model description says a Model Exchange instance needs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeModel {
    /// The number of continuous states (ModelStructure Derivatives).
    pub states: usize,
    pub event_indicators: usize,
    /// FMI 2.0 `completedIntegratorStepNotNeeded` false, FMI 3.0
    /// `needsCompletedIntegratorStep` true.
    pub needs_completed_integrator_step: bool,
    pub can_save_state: bool,
    /// The value references of the Real inputs that are not continuous: setting one in
    /// continuous-time mode takes an event (FMI 2.0 allows only continuous inputs there).
    pub discrete_real_inputs: Vec<u32>,
}

/// At most this many `fmi2NewDiscreteStates` calls per event: an FMU that never says it is
/// done would hang the run.
const EVENT_ITERATIONS: usize = 1000;

/// At most this many events in a row without the time advancing: beyond it the model
/// chatters (an indicator that crosses back at once, forever) and the run stops.
const EVENTS_AT_ONE_TIME: usize = 100;

/// Two times this close (relative) are one instant, as FMPy's `isclose` judges a time event
/// that falls on a communication point.
const SAME_TIME: f64 = 1e-9;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= SAME_TIME * a.abs().max(b.abs())
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mode {
    Instantiated,
    Initialization,
    /// In event mode with an event to process before integrating (a discrete input set).
    Event,
    Continuous,
    /// The FMU asked to end the simulation, or terminate was called.
    Ended,
}

/// What [`Slave::save_state`] keeps besides the FMU's own state.
#[derive(Clone, Debug)]
struct Saved {
    time: f64,
    next_event_time: Option<f64>,
    mode: Mode,
    inputs: Inputs,
}

/// The last value set of each input, so that a set that changes nothing does not restart
/// the solver.
#[derive(Clone, Debug, Default)]
struct Inputs {
    real: HashMap<u32, u64>,
    integer: HashMap<u32, i32>,
    boolean: HashMap<u32, bool>,
    integer64: HashMap<u32, i128>,
    text: HashMap<u32, String>,
    /// A value changed since the solver last started.
    changed: bool,
}

/// A Model Exchange FMU integrated to each communication point.
pub struct MeSlave<F: ModelExchange> {
    fmu: F,
    model: MeModel,
    integration: Integration,
    mode: Mode,
    solver: Option<Box<dyn Solver>>,
    /// The solver was made for nominals that have changed since (or none was made yet).
    nominals_stale: bool,
    start_time: f64,
    time: f64,
    next_event_time: Option<f64>,
    states: Vec<f64>,
    nominals: Vec<f64>,
    indicators: Vec<f64>,
    inputs: Inputs,
    saved: Option<Saved>,
    /// The FMU's error from inside a solver call, which the solver passes on as text.
    failure: Option<SlaveError>,
    /// Events in a row at one time, and the time of the last.
    events_here: usize,
    last_event: f64,
    /// `do_step` returns at each event, before and after it ([`Slave::pause_at_events`]).
    pause: bool,
    /// An event reached and not handled yet, because the step paused before it.
    pending: Option<Pending>,
    /// Where the last `do_step` paused.
    paused: Option<f64>,
}

#[derive(Clone, Copy, Debug)]
struct Pending {
    time_event: bool,
    /// The event falls on the step's end, whose row shows the state after it.
    at_end: bool,
}

/// How [`MeSlave::advance`] ended.
enum Advance {
    Reached,
    /// The FMU ended the simulation, at this time.
    Ended(f64),
    /// Paused before an event.
    Paused,
}

impl<F: ModelExchange> MeSlave<F> {
    pub fn new(fmu: F, model: MeModel, integration: Integration) -> MeSlave<F> {
        MeSlave {
            states: vec![0.0; model.states],
            nominals: vec![1.0; model.states],
            indicators: vec![0.0; model.event_indicators],
            fmu,
            model,
            integration,
            mode: Mode::Instantiated,
            solver: None,
            nominals_stale: true,
            start_time: 0.0,
            time: 0.0,
            next_event_time: None,
            inputs: Inputs::default(),
            saved: None,
            failure: None,
            events_here: 0,
            last_event: f64::NAN,
            pause: false,
            pending: None,
            paused: None,
        }
    }

    pub fn inner(&self) -> &F {
        &self.fmu
    }

    fn error(&self, call: &'static str, status: &str, message: String) -> SlaveError {
        SlaveError {
            slave: self.fmu.name().to_string(),
            call,
            status: status.to_owned(),
            message,
        }
    }

    /// The counts the FMU gives (FMI 3.0) must be the description's: the solver's vectors
    /// are sized from it.
    fn check_counts(&mut self) -> Result<(), SlaveError> {
        if let Some(n) = self.fmu.number_of_continuous_states()? {
            if n != self.model.states {
                return Err(self.error(
                    "fmi3GetNumberOfContinuousStates",
                    "a count the description does not declare",
                    format!(
                        "{n} continuous states, but ModelStructure lists {} \
                         ContinuousStateDerivative elements",
                        self.model.states
                    ),
                ));
            }
        }
        if let Some(n) = self.fmu.number_of_event_indicators()? {
            if n != self.model.event_indicators {
                return Err(self.error(
                    "fmi3GetNumberOfEventIndicators",
                    "a count the description does not declare",
                    format!(
                        "{n} event indicators, but ModelStructure lists {} EventIndicator \
                         elements",
                        self.model.event_indicators
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Event mode until the FMU has nothing more to update, then continuous-time mode.
    /// Returns true when the FMU asked to end the simulation (it stays in event mode).
    fn event_iteration(&mut self) -> Result<bool, SlaveError> {
        for _ in 0..EVENT_ITERATIONS {
            let update = self.fmu.update_discrete_states()?;
            self.nominals_stale |= update.nominals_changed;
            self.next_event_time = update.next_event_time;
            if update.terminate_simulation {
                self.mode = Mode::Ended;
                return Ok(true);
            }
            if !update.discrete_states_need_update {
                self.fmu.enter_continuous_time_mode()?;
                self.mode = Mode::Continuous;
                return Ok(false);
            }
        }
        Err(self.error(
            self.fmu.update_call(),
            "an event iteration that does not end",
            format!(
                "at t = {}, discrete states still need an update after {EVENT_ITERATIONS} \
                 iterations",
                Human(self.time)
            ),
        ))
    }

    /// Starts the solver afresh at the current time from the FMU's states: after
    /// initialization, an event, a jump of an input or a restored state.
    fn restart(&mut self) -> Result<(), SlaveError> {
        self.fmu.get_continuous_states(&mut self.states)?;
        if self.nominals_stale || self.solver.is_none() {
            self.fmu
                .get_nominals_of_continuous_states(&mut self.nominals)?;
            let rtol = self.integration.relative_tolerance;
            let settings = Settings {
                states: self.model.states,
                indicators: self.model.event_indicators,
                relative_tolerance: rtol,
                absolute_tolerances: self.nominals.iter().map(|n| n.abs() * rtol).collect(),
            };
            let solver = self
                .integration
                .solver(&settings)
                .map_err(|e| self.solver_error(e))?;
            self.solver = Some(solver);
            self.nominals_stale = false;
        }
        let (time, states) = (self.time, &self.states);
        let result = match &mut self.solver {
            Some(solver) => solver.reinit(time, states),
            None => Ok(()),
        };
        result.map_err(|e| self.solver_error(e))?;
        self.inputs.changed = false;
        Ok(())
    }

    fn solver_error(&mut self, e: SolverError) -> SlaveError {
        if let (SolverError::System(_), Some(failure)) = (&e, self.failure.take()) {
            return failure;
        }
        let message = match e {
            // CVODE's failure names itself and its time.
            SolverError::Failed { .. } => e.to_string(),
            _ => format!("{}: {e}", self.integration.solver.name()),
        };
        self.error("the solver", "a failure", message)
    }

    /// What keeps the events coming: the time event the FMU keeps asking for, or the
    /// indicator nearest zero, which is the one that keeps crossing.
    fn chattering_cause(&mut self, time_event: bool) -> String {
        if time_event {
            return format!(
                "the FMU keeps asking for a time event at t = {}",
                Human(self.next_event_time.unwrap_or(self.time))
            );
        }
        if self.indicators.is_empty()
            || self.fmu.get_event_indicators(&mut self.indicators).is_err()
        {
            return "no event indicator is near zero".into();
        }
        let (index, value) = self
            .indicators
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
            .map(|(i, z)| (i, *z))
            .unwrap_or((0, 0.0));
        format!("event indicator {index} (z = {value}) keeps crossing zero")
    }

    /// One solver step towards `stop`, the FMU left at the time and states reached.
    fn integrate(&mut self, stop: f64) -> Result<Reached, SlaveError> {
        let Some(mut solver) = self.solver.take() else {
            return Err(self.error(
                "the solver",
                "no solver",
                "do_step before initialization ended".into(),
            ));
        };
        let mut system = FmuSystem {
            fmu: &mut self.fmu,
            failure: None,
        };
        let result = solver.step_to(&mut system, stop, &mut self.states);
        self.failure = system.failure.take();
        self.solver = Some(solver);
        let reached = result.map_err(|e| self.solver_error(e))?;
        self.time = reached.time;
        // The solver's last evaluation need not be at the point it returns (CVODE
        // interpolates), and the outputs read next must be those of that point.
        self.fmu.set_time(reached.time)?;
        if !self.states.is_empty() {
            self.fmu.set_continuous_states(&self.states)?;
        }
        Ok(reached)
    }

    /// Handles the event the FMU is at: event mode, the event iteration, the solver
    /// restarted. Returns true when the FMU ended the simulation there. Too many events
    /// without time advancing are chattering, an error.
    fn handle_event(&mut self, time_event: bool) -> Result<bool, SlaveError> {
        if close(self.time, self.last_event) || self.time == self.last_event {
            self.events_here += 1;
            if self.events_here >= EVENTS_AT_ONE_TIME {
                let which = self.chattering_cause(time_event);
                return Err(self.error(
                    "the event handling",
                    "chattering",
                    format!(
                        "{EVENTS_AT_ONE_TIME} events at t = {} without time advancing: {which}",
                        Human(self.time)
                    ),
                ));
            }
        } else {
            self.events_here = 0;
        }
        self.last_event = self.time;
        self.fmu.enter_event_mode()?;
        if self.event_iteration()? {
            return Ok(true);
        }
        self.restart()?;
        Ok(false)
    }

    /// Integrates to `target`, handling every event on the way (or pausing before one).
    fn advance(&mut self, target: f64) -> Result<Advance, SlaveError> {
        loop {
            let mut stop = target;
            let mut time_event = false;
            if let Some(te) = self.next_event_time {
                if close(te, target) {
                    time_event = true;
                } else if te < target {
                    stop = te.max(self.time);
                    time_event = true;
                }
            }
            let reached = self.integrate(stop)?;
            let time_event = time_event && !reached.crossing && reached.time >= stop;
            let (step_event, terminate) = if self.model.needs_completed_integrator_step {
                self.fmu.completed_integrator_step(self.saved.is_none())?
            } else {
                (false, false)
            };
            if terminate {
                self.mode = Mode::Ended;
                return Ok(Advance::Ended(self.time));
            }
            let at_end = reached.time >= target || close(reached.time, target);
            if time_event || reached.crossing || step_event {
                if self.pause {
                    self.pending = Some(Pending { time_event, at_end });
                    self.paused = Some(self.time);
                    return Ok(Advance::Paused);
                }
                if self.handle_event(time_event)? {
                    return Ok(Advance::Ended(self.time));
                }
            }
            if at_end {
                return Ok(Advance::Reached);
            }
        }
    }

    /// Before a set of the inputs `vrs` in continuous-time mode: a discrete one takes event
    /// mode, where FMI allows it.
    fn before_discrete_set(&mut self) -> Result<(), SlaveError> {
        if self.mode == Mode::Continuous {
            self.fmu.enter_event_mode()?;
            self.mode = Mode::Event;
        }
        Ok(())
    }
}

/// The FMU as the solver's system: every evaluation sets the time and states it is asked at.
struct FmuSystem<'a, F: ModelExchange> {
    fmu: &'a mut F,
    failure: Option<SlaveError>,
}

impl<F: ModelExchange> FmuSystem<'_, F> {
    fn at(&mut self, time: f64, states: &[f64]) -> Result<(), SlaveError> {
        self.fmu.set_time(time)?;
        if !states.is_empty() {
            self.fmu.set_continuous_states(states)?;
        }
        Ok(())
    }

    /// Keeps the FMU's error for the step's caller, with the time inside the step it came
    /// at (the run's error names the communication point the step started from).
    fn failed(&mut self, mut e: SlaveError, time: f64) -> String {
        e.message = if e.message.is_empty() {
            format!("at t = {}", Human(time))
        } else {
            format!("{} (at t = {})", e.message, Human(time))
        };
        let text = e.to_string();
        self.failure = Some(e);
        text
    }
}

impl<F: ModelExchange> ode::System for FmuSystem<'_, F> {
    fn derivatives(
        &mut self,
        time: f64,
        states: &[f64],
        derivatives: &mut [f64],
    ) -> Result<(), String> {
        self.at(time, states)
            .and_then(|()| self.fmu.get_derivatives(derivatives))
            .map_err(|e| self.failed(e, time))
    }

    fn event_indicators(
        &mut self,
        time: f64,
        states: &[f64],
        indicators: &mut [f64],
    ) -> Result<(), String> {
        self.at(time, states)
            .and_then(|()| self.fmu.get_event_indicators(indicators))
            .map_err(|e| self.failed(e, time))
    }
}

impl<F: ModelExchange> Slave for MeSlave<F> {
    fn name(&self) -> &str {
        self.fmu.name()
    }

    // The instance's version, so that messages about an FMI 1.0 or 3.0 Model Exchange FMU
    // name that version's calls.
    fn fmi_version(&self) -> FmiVersion {
        self.fmu.fmi_version()
    }

    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), SlaveError> {
        self.start_time = start_time;
        self.time = start_time;
        self.fmu.setup_experiment(tolerance, start_time, stop_time)
    }

    fn enter_initialization_mode(&mut self) -> Result<(), SlaveError> {
        self.fmu.enter_initialization_mode()?;
        self.mode = Mode::Initialization;
        Ok(())
    }

    /// Ends initialization as FMI 2.0 (3.2.3) and 3.0 (3.3) say for Model Exchange: the
    /// FMU is then in event mode, where the initial event iteration runs; then continuous-
    /// time mode, and the solver starts from the initial states.
    fn exit_initialization_mode(&mut self) -> Result<(), SlaveError> {
        self.fmu.exit_initialization_mode()?;
        self.mode = Mode::Event;
        self.check_counts()?;
        self.time = self.start_time;
        if self.event_iteration()? {
            return Err(self.error(
                self.fmu.update_call(),
                "a termination during initialization",
                format!(
                    "the FMU asked to end the simulation in the initial event iteration at t = {}",
                    Human(self.time)
                ),
            ));
        }
        self.nominals_stale = true;
        self.restart()
    }

    /// In continuous-time mode FMI allows only continuous inputs to be set: a discrete one
    /// that changes takes event mode first, one that holds its value is not set again.
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), SlaveError> {
        let mut changed = false;
        let mut discrete_changed = false;
        let mut discrete_held = false;
        for (vr, value) in vrs.iter().zip(values) {
            let discrete = self.model.discrete_real_inputs.contains(vr);
            if self.inputs.real.insert(*vr, value.to_bits()) != Some(value.to_bits()) {
                changed = true;
                discrete_changed |= discrete;
            } else {
                discrete_held |= discrete;
            }
        }
        if discrete_changed {
            self.before_discrete_set()?;
        }
        self.inputs.changed |= changed;
        if discrete_held && self.mode == Mode::Continuous {
            let (vrs, values): (Vec<u32>, Vec<f64>) = vrs
                .iter()
                .zip(values)
                .filter(|(vr, _)| !self.model.discrete_real_inputs.contains(vr))
                .map(|(vr, v)| (*vr, *v))
                .unzip();
            if vrs.is_empty() {
                return Ok(());
            }
            return self.fmu.set_real(&vrs, &values);
        }
        self.fmu.set_real(vrs, values)
    }

    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), SlaveError> {
        self.fmu.get_real(vrs, values)
    }

    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), SlaveError> {
        let mut changed = false;
        for (vr, value) in vrs.iter().zip(values) {
            changed |= self.inputs.integer.insert(*vr, *value) != Some(*value);
        }
        if changed {
            self.before_discrete_set()?;
            self.inputs.changed = true;
        } else if self.mode == Mode::Continuous {
            // The FMU holds these values already, and takes no discrete set here.
            return Ok(());
        }
        self.fmu.set_integer(vrs, values)
    }

    fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Result<(), SlaveError> {
        self.fmu.get_integer(vrs, values)
    }

    fn set_integer64(&mut self, vrs: &[u32], values: &[i128]) -> Result<(), SlaveError> {
        let mut changed = false;
        for (vr, value) in vrs.iter().zip(values) {
            changed |= self.inputs.integer64.insert(*vr, *value) != Some(*value);
        }
        if changed {
            self.before_discrete_set()?;
            self.inputs.changed = true;
        } else if self.mode == Mode::Continuous {
            return Ok(());
        }
        self.fmu.set_integer64(vrs, values)
    }

    fn get_integer64(&mut self, vrs: &[u32], values: &mut [i128]) -> Result<(), SlaveError> {
        self.fmu.get_integer64(vrs, values)
    }

    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<(), SlaveError> {
        let mut changed = false;
        for (vr, value) in vrs.iter().zip(values) {
            changed |= self.inputs.boolean.insert(*vr, *value) != Some(*value);
        }
        if changed {
            self.before_discrete_set()?;
            self.inputs.changed = true;
        } else if self.mode == Mode::Continuous {
            return Ok(());
        }
        self.fmu.set_boolean(vrs, values)
    }

    fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> Result<(), SlaveError> {
        self.fmu.get_boolean(vrs, values)
    }

    fn set_text(&mut self, vrs: &[u32], values: &[String]) -> Result<(), SlaveError> {
        let mut changed = false;
        for (vr, value) in vrs.iter().zip(values) {
            if self.inputs.text.get(vr) != Some(value) {
                self.inputs.text.insert(*vr, value.clone());
                changed = true;
            }
        }
        if changed {
            self.before_discrete_set()?;
            self.inputs.changed = true;
        } else if self.mode == Mode::Continuous {
            return Ok(());
        }
        self.fmu.set_text(vrs, values)
    }

    fn get_text(&mut self, vrs: &[u32], values: &mut [String]) -> Result<(), SlaveError> {
        self.fmu.get_text(vrs, values)
    }

    /// Integrates from `current_time` to `current_time + step_size`, with every event on
    /// the way handled; the FMU is left at the time and states reached, so the outputs read
    /// next are that point's.
    fn do_step(&mut self, current_time: f64, step_size: f64) -> Result<StepOutcome, SlaveError> {
        const CALL: &str = "the integration";
        self.paused = None;
        match self.mode {
            Mode::Continuous | Mode::Event => {}
            Mode::Ended => {
                return Err(self.error(
                    CALL,
                    "a step after the end",
                    format!("the simulation ended at t = {}", Human(self.time)),
                ))
            }
            Mode::Instantiated | Mode::Initialization => {
                return Err(self.error(CALL, "a step before initialization ended", String::new()))
            }
        }
        if !close(current_time, self.time) && current_time != self.time {
            return Err(self.error(
                CALL,
                "a step from another time",
                format!(
                    "the step starts at t = {} but the FMU is at t = {}",
                    Human(current_time),
                    Human(self.time)
                ),
            ));
        }
        if let Some(pending) = self.pending.take() {
            // The step paused before this event: handle it, then pause after it, unless
            // it fell on the step's end, whose row is the one after it.
            if self.handle_event(pending.time_event)? {
                return Ok(StepOutcome::Terminated {
                    time: Some(self.time),
                });
            }
            if !pending.at_end {
                self.paused = Some(self.time);
            }
            return Ok(StepOutcome::Complete);
        }
        if self.mode == Mode::Event {
            // A discrete input changed at this point: its event comes first.
            if self.event_iteration()? {
                return Ok(StepOutcome::Terminated {
                    time: Some(self.time),
                });
            }
            self.restart()?;
        } else if self.inputs.changed {
            // The right-hand side jumped: a multistep solver's history no longer holds.
            self.restart()?;
        }
        match self.advance(current_time + step_size)? {
            Advance::Ended(time) => Ok(StepOutcome::Terminated { time: Some(time) }),
            Advance::Reached | Advance::Paused => Ok(StepOutcome::Complete),
        }
    }

    fn terminate(&mut self) -> Result<(), SlaveError> {
        self.mode = Mode::Ended;
        self.fmu.terminate()
    }

    fn reset(&mut self) -> Result<(), SlaveError> {
        self.saved = None;
        self.fmu.reset()?;
        self.mode = Mode::Instantiated;
        self.solver = None;
        self.nominals_stale = true;
        self.next_event_time = None;
        self.pending = None;
        self.paused = None;
        self.events_here = 0;
        self.last_event = f64::NAN;
        self.inputs = Inputs::default();
        self.time = 0.0;
        self.start_time = 0.0;
        Ok(())
    }

    fn can_save_state(&self) -> bool {
        self.model.can_save_state && self.fmu.can_save_state()
    }

    fn save_state(&mut self) -> Result<(), SlaveError> {
        self.fmu.save_state()?;
        self.saved = Some(Saved {
            time: self.time,
            next_event_time: self.next_event_time,
            mode: self.mode,
            inputs: self.inputs.clone(),
        });
        Ok(())
    }

    /// The FMU's state, and the solver started afresh from it: its history belongs to the
    /// run abandoned.
    fn restore_state(&mut self) -> Result<(), SlaveError> {
        let Some(saved) = self.saved.clone() else {
            return Err(self.error(
                self.fmu.fmi_version().call("fmi2SetFMUstate"),
                "no state saved",
                "restore_state before any save_state".into(),
            ));
        };
        self.fmu.restore_state()?;
        self.time = saved.time;
        self.next_event_time = saved.next_event_time;
        self.mode = saved.mode;
        self.inputs = saved.inputs;
        if self.mode == Mode::Continuous {
            self.nominals_stale = true;
            self.restart()?;
        }
        Ok(())
    }

    fn hold_sets(&mut self, _hold: bool) -> bool {
        false
    }

    fn pause_at_events(&mut self, on: bool) -> bool {
        self.pause = on;
        true
    }

    fn paused_at(&self) -> Option<f64> {
        self.paused
    }
}

#[cfg(test)]
mod tests;
