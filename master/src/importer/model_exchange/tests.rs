//! The event loop of [`MeSlave`] over a scripted FMU: x' = rate, one indicator x - level,
//! events and their outcomes as the test sets them, every call logged.

use super::*;

#[derive(Clone, Debug, Default)]
struct Script {
    rate: f64,
    level: f64,
    /// What the next `update_discrete_states` answers, each time, except for its next event
    /// time.
    update: EventUpdate,
    /// The time events, each asked for until it has passed.
    time_events: Vec<f64>,
    /// A time event asked for again and again.
    sticky_time_event: Option<f64>,
    /// An event at a crossing sets x to this (the bounce).
    reset_to: Option<f64>,
    /// `completedIntegratorStep` asks for an event.
    step_event: bool,
    /// From this time on the indicator is NaN.
    nan_from: Option<f64>,
}

#[derive(Default)]
struct Scripted {
    script: Script,
    time: f64,
    x: f64,
    input: f64,
    log: Vec<String>,
    saved: Option<(f64, f64)>,
}

impl Scripted {
    fn new(script: Script) -> Scripted {
        Scripted {
            script,
            x: 1.0,
            ..Scripted::default()
        }
    }
}

fn ok() -> Result<(), SlaveError> {
    Ok(())
}

impl Slave for Scripted {
    fn name(&self) -> &str {
        "scripted"
    }
    fn setup_experiment(
        &mut self,
        _: Option<f64>,
        t0: f64,
        _: Option<f64>,
    ) -> Result<(), SlaveError> {
        self.time = t0;
        ok()
    }
    fn enter_initialization_mode(&mut self) -> Result<(), SlaveError> {
        ok()
    }
    fn exit_initialization_mode(&mut self) -> Result<(), SlaveError> {
        ok()
    }
    fn set_real(&mut self, _: &[u32], values: &[f64]) -> Result<(), SlaveError> {
        self.log.push(format!("set_real {values:?}"));
        self.input = values[0];
        ok()
    }
    fn get_real(&mut self, _: &[u32], values: &mut [f64]) -> Result<(), SlaveError> {
        values[0] = self.x;
        ok()
    }
    fn set_integer(&mut self, _: &[u32], values: &[i32]) -> Result<(), SlaveError> {
        self.log.push(format!("set_integer {values:?}"));
        ok()
    }
    fn get_integer(&mut self, _: &[u32], _: &mut [i32]) -> Result<(), SlaveError> {
        ok()
    }
    fn set_boolean(&mut self, _: &[u32], _: &[bool]) -> Result<(), SlaveError> {
        ok()
    }
    fn get_boolean(&mut self, _: &[u32], _: &mut [bool]) -> Result<(), SlaveError> {
        ok()
    }
    fn do_step(&mut self, _: f64, _: f64) -> Result<StepOutcome, SlaveError> {
        panic!("a Model Exchange FMU is never asked to step")
    }
    fn terminate(&mut self) -> Result<(), SlaveError> {
        ok()
    }
    fn save_state(&mut self) -> Result<(), SlaveError> {
        self.saved = Some((self.time, self.x));
        ok()
    }
    fn restore_state(&mut self) -> Result<(), SlaveError> {
        (self.time, self.x) = self.saved.unwrap();
        self.log.push("restore".into());
        ok()
    }
    fn can_save_state(&self) -> bool {
        true
    }
}

impl ModelExchange for Scripted {
    fn set_time(&mut self, time: f64) -> Result<(), SlaveError> {
        self.time = time;
        ok()
    }
    fn set_continuous_states(&mut self, states: &[f64]) -> Result<(), SlaveError> {
        self.x = states[0];
        ok()
    }
    fn get_derivatives(&mut self, derivatives: &mut [f64]) -> Result<(), SlaveError> {
        derivatives[0] = self.script.rate + self.input;
        ok()
    }
    fn get_event_indicators(&mut self, indicators: &mut [f64]) -> Result<(), SlaveError> {
        indicators[0] = match self.script.nan_from {
            Some(t) if self.time >= t => f64::NAN,
            _ => self.x - self.script.level,
        };
        // As the FMI instances check what an FMU gives.
        finite(
            "scripted",
            "fmi2GetEventIndicators",
            "event indicator",
            indicators,
        )
    }
    fn get_continuous_states(&mut self, states: &mut [f64]) -> Result<(), SlaveError> {
        self.log.push(format!("get_states at {}", self.time));
        states[0] = self.x;
        ok()
    }
    fn get_nominals_of_continuous_states(
        &mut self,
        nominals: &mut [f64],
    ) -> Result<(), SlaveError> {
        nominals[0] = 1.0;
        ok()
    }
    fn enter_event_mode(&mut self) -> Result<(), SlaveError> {
        self.log.push(format!("event at {}", self.time));
        if let Some(x) = self.script.reset_to {
            if self.x <= self.script.level {
                self.x = x;
            }
        }
        ok()
    }
    fn update_discrete_states(&mut self) -> Result<EventUpdate, SlaveError> {
        let next = self.script.time_events.iter().find(|t| **t > self.time);
        Ok(EventUpdate {
            next_event_time: self.script.sticky_time_event.or(next.copied()),
            ..self.script.update
        })
    }
    fn enter_continuous_time_mode(&mut self) -> Result<(), SlaveError> {
        ok()
    }
    fn completed_integrator_step(&mut self, _: bool) -> Result<(bool, bool), SlaveError> {
        Ok((self.script.step_event, false))
    }
    fn update_call(&self) -> &'static str {
        "fmi2NewDiscreteStates"
    }
}

fn model(discrete_inputs: Vec<u32>) -> MeModel {
    MeModel {
        states: 1,
        event_indicators: 1,
        needs_completed_integrator_step: true,
        can_save_state: true,
        discrete_real_inputs: discrete_inputs,
    }
}

fn euler(step: f64) -> Integration {
    Integration {
        solver: SolverKind::Euler,
        relative_tolerance: 1e-6,
        euler_step: step,
        max_step: None,
    }
}

fn started(script: Script, step: f64) -> MeSlave<Scripted> {
    let mut slave = MeSlave::new(Scripted::new(script), model(vec![7]), euler(step));
    slave.setup_experiment(None, 0.0, Some(10.0)).unwrap();
    slave.enter_initialization_mode().unwrap();
    slave.exit_initialization_mode().unwrap();
    slave
}

fn events(slave: &MeSlave<Scripted>) -> Vec<&str> {
    slave
        .inner()
        .log
        .iter()
        .filter(|l| l.starts_with("event"))
        .map(String::as_str)
        .collect()
}

#[test]
fn a_time_event_inside_a_step_ends_a_solver_step_on_it_and_the_step_still_reaches_its_end() {
    let script = Script {
        rate: 1.0,
        level: 100.0,
        time_events: vec![0.25, 0.5],
        ..Script::default()
    };
    let mut slave = started(script, 0.5);
    assert_eq!(slave.do_step(0.0, 0.5), Ok(StepOutcome::Complete));
    // Euler from 0 to 0.25, the event there, then from 0.25 to 0.5: x = 1 + 0.5 exactly.
    assert_eq!(slave.time, 0.5);
    assert_eq!(slave.inner().x, 1.5);
    // The second event falls on the step's end, where the step stops anyway.
    assert_eq!(events(&slave), ["event at 0.25", "event at 0.5"]);
}

#[test]
fn a_time_event_asked_for_again_and_again_at_one_time_is_chattering_not_a_hang() {
    let script = Script {
        rate: 1.0,
        level: 100.0,
        sticky_time_event: Some(0.25),
        ..Script::default()
    };
    let mut slave = started(script, 0.1);
    let error = slave.do_step(0.0, 0.5).unwrap_err();
    assert_eq!(error.status, "chattering");
    assert!(error.message.contains("at t = 0.25"), "{}", error.message);
    assert!(error.message.contains("time event"), "{}", error.message);
    assert_eq!(events(&slave).len(), EVENTS_AT_ONE_TIME);
}

#[test]
fn a_step_event_every_step_is_no_chattering_since_time_advances() {
    let script = Script {
        rate: 1.0,
        level: 100.0,
        step_event: true,
        ..Script::default()
    };
    let mut slave = started(script, 0.1);
    for k in 0..10 {
        let t = f64::from(k) * 0.1;
        assert_eq!(slave.do_step(t, 0.1), Ok(StepOutcome::Complete));
    }
    // One completedIntegratorStep per solver step_to, each asking for an event.
    assert_eq!(events(&slave).len(), 10);
}

#[test]
fn an_event_iteration_that_never_settles_is_an_error_naming_the_time() {
    let script = Script {
        rate: 1.0,
        level: 100.0,
        update: EventUpdate {
            discrete_states_need_update: true,
            ..EventUpdate::default()
        },
        ..Script::default()
    };
    let mut slave = MeSlave::new(Scripted::new(script), model(vec![]), euler(0.1));
    slave.setup_experiment(None, 2.5, None).unwrap();
    slave.enter_initialization_mode().unwrap();
    let error = slave.exit_initialization_mode().unwrap_err();
    assert_eq!(error.call, "fmi2NewDiscreteStates");
    assert!(error.message.contains("at t = 2.5"), "{}", error.message);
    assert!(
        error.message.contains("1000 iterations"),
        "{}",
        error.message
    );
}

#[test]
fn a_termination_asked_for_at_an_event_ends_the_step_there() {
    let script = Script {
        rate: -1.0,
        level: 0.5,
        ..Script::default()
    };
    let mut slave = started(script, 0.1);
    slave.fmu.script.update.terminate_simulation = true;
    // x = 1 - t reaches the level 0.5 at t = 0.5, seen at the end of the Euler step there.
    let outcome = slave.do_step(0.0, 2.0).unwrap();
    let StepOutcome::Terminated { time: Some(t) } = outcome else {
        panic!("{outcome:?}");
    };
    assert!((t - 0.5).abs() < 1e-12, "{t}");
    assert!(slave.do_step(t, 0.1).is_err());
}

#[test]
fn a_state_event_restarts_the_solver_from_the_states_the_event_set() {
    let script = Script {
        rate: -1.0,
        level: 0.0,
        reset_to: Some(1.0),
        ..Script::default()
    };
    let mut slave = started(script, 0.25);
    assert_eq!(slave.do_step(0.0, 1.5), Ok(StepOutcome::Complete));
    // Down to 0 at t = 1, back to 1 there, then half a unit down again.
    assert_eq!(events(&slave), ["event at 1"]);
    assert_eq!(slave.inner().x, 0.5);
}

#[test]
fn an_input_that_changes_restarts_the_solver_and_one_that_holds_does_not() {
    let script = Script {
        rate: 0.0,
        level: 100.0,
        ..Script::default()
    };
    let mut slave = started(script, 0.5);
    let restarts = |slave: &MeSlave<Scripted>| {
        slave
            .inner()
            .log
            .iter()
            .filter(|l| l.starts_with("get_states"))
            .count()
    };
    let before = restarts(&slave);
    slave.set_real(&[3], &[2.0]).unwrap();
    slave.do_step(0.0, 0.5).unwrap();
    assert_eq!(restarts(&slave), before + 1);
    slave.set_real(&[3], &[2.0]).unwrap();
    slave.do_step(0.5, 0.5).unwrap();
    assert_eq!(restarts(&slave), before + 1);
    // x' = input = 2 over one unit of time.
    assert_eq!(slave.inner().x, 3.0);
}

#[test]
fn a_discrete_input_takes_event_mode_when_it_changes_and_is_not_set_again_when_it_holds() {
    let script = Script {
        rate: 0.0,
        level: 100.0,
        ..Script::default()
    };
    let mut slave = started(script, 0.5);
    slave.set_integer(&[1], &[4]).unwrap();
    assert_eq!(events(&slave), ["event at 0"]);
    slave.do_step(0.0, 0.5).unwrap();
    let sets = slave
        .inner()
        .log
        .iter()
        .filter(|l| l.starts_with("set_integer"))
        .count();
    slave.set_integer(&[1], &[4]).unwrap();
    assert_eq!(
        slave
            .inner()
            .log
            .iter()
            .filter(|l| l.starts_with("set_integer"))
            .count(),
        sets,
        "a held discrete input is not set in continuous-time mode"
    );
    // A discrete Real (value reference 7 in this model) likewise; the continuous one passes.
    slave.set_real(&[7], &[1.0]).unwrap();
    assert_eq!(events(&slave).len(), 2);
    slave.do_step(0.5, 0.5).unwrap();
    slave.set_real(&[7, 3], &[1.0, 0.0]).unwrap();
    assert_eq!(slave.inner().log.last().unwrap(), "set_real [0.0]");
}

#[test]
fn a_restored_state_restarts_the_solver_at_its_time_and_the_steps_repeat() {
    let script = Script {
        rate: 1.0,
        level: 100.0,
        ..Script::default()
    };
    let mut slave = started(script, 0.1);
    slave.do_step(0.0, 0.5).unwrap();
    slave.save_state().unwrap();
    slave.do_step(0.5, 0.5).unwrap();
    let first = slave.inner().x;
    slave.restore_state().unwrap();
    assert_eq!(slave.time, 0.5);
    assert!(slave.inner().log.iter().any(|l| l == "get_states at 0.5"));
    slave.do_step(0.5, 0.5).unwrap();
    assert_eq!(slave.inner().x, first);
}

#[test]
fn a_nan_indicator_inside_a_step_is_the_fmus_error_with_the_time_it_came_at() {
    let script = Script {
        rate: 1.0,
        level: 100.0,
        nan_from: Some(0.3),
        ..Script::default()
    };
    let mut slave = started(script, 0.1);
    let error = slave.do_step(0.0, 1.0).unwrap_err();
    assert_eq!(error.call, "fmi2GetEventIndicators");
    assert_eq!(error.status, "a NaN event indicator");
    // The Euler step ending at 0.3 (up to rounding) is the first to see it.
    assert!(
        error
            .message
            .starts_with("event indicator 0 = NaN (at t = 0.3"),
        "{}",
        error.message
    );
}
