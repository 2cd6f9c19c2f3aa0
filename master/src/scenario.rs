//! Scenarios in libcosim's format (`--scenario FILE`, YAML or JSON): timed actions on a
//! system's variables, applied at the first communication point at or after their time.
//!
//! ```yaml
//! defaults: { model: plant, action: override }   # each optional
//! events:
//!   - { time: 1.0, variable: tau_d1, value: 50.0 }
//!   - { time: 2.0, model: plant, variable: tau_d1, action: reset }
//! end: 3.0                                        # optional
//! ```
//!
//! An action on an input or a parameter changes what the component is given: for an input a
//! connection drives, every value the connection passes (override replaces it, bias adds to
//! it); for any other, the value itself, once, at the event. An action on an output changes
//! what the component's output reads as, and so what its connections carry. `reset` takes
//! the action on that variable back; at `end` every action is taken back. The text is read
//! here once; the run keeps a copy whose state advances with the points.

use std::path::Path;

use serde::Deserialize;

use crate::slave::{Slave, SlaveError};
use crate::system::{Carrier, Causality, System, Value, VarRef, VarType};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileText {
    #[serde(default)]
    defaults: Option<DefaultsText>,
    #[serde(default)]
    events: Vec<EventText>,
    #[serde(default)]
    end: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct DefaultsText {
    model: Option<String>,
    variable: Option<String>,
    action: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct EventText {
    time: f64,
    model: Option<String>,
    variable: Option<String>,
    action: Option<String>,
    value: Option<ValueText>,
}

#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(untagged)]
enum ValueText {
    Boolean(bool),
    Integer(i64),
    /// Beyond `i64`: an FMI 3.0 UInt64's upper half.
    Unsigned(u64),
    Real(f64),
}

/// What an action does to a value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Op {
    Override(Value),
    Bias(Value),
}

impl Op {
    /// The value `original` becomes (the op's value has the variable's type, checked when
    /// the scenario was read; a mismatch leaves `original`).
    pub fn apply(self, original: Value) -> Value {
        match (self, original) {
            (Op::Override(v), _) => v,
            (Op::Bias(Value::Real(b)), Value::Real(x)) => Value::Real(x + b),
            (Op::Bias(Value::Integer(b)), Value::Integer(x)) => Value::Integer(x.saturating_add(b)),
            // Past the variable's range the set call refuses it, naming the variable.
            (Op::Bias(Value::Integer64(b)), Value::Integer64(x)) => {
                Value::Integer64(x.saturating_add(b))
            }
            (Op::Bias(_), original) => original,
        }
    }

    pub fn real(self, x: f64) -> f64 {
        match self.apply(Value::Real(x)) {
            Value::Real(v) => v,
            _ => x,
        }
    }

    pub fn integer(self, x: i32) -> i32 {
        match self.apply(Value::Integer(x)) {
            Value::Integer(v) => v,
            _ => x,
        }
    }

    pub fn integer64(self, x: i128) -> i128 {
        match self.apply(Value::Integer64(x)) {
            Value::Integer64(v) => v,
            _ => x,
        }
    }

    pub fn boolean(self, x: bool) -> bool {
        match self.apply(Value::Boolean(x)) {
            Value::Boolean(v) => v,
            _ => x,
        }
    }
}

/// The actions in force, as the exchange applies them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Modifiers {
    /// Outputs, by variable: applied to the value read, before anything is set from it.
    pub outputs: Vec<(VarRef, Op)>,
    /// Inputs a connection drives, by component and value reference: applied to the value
    /// the connection passes.
    pub inputs: Vec<(usize, u32, Op)>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Action {
    Set(Op),
    Reset,
}

/// Where an action acts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Target {
    Output,
    /// An input that a connection drives.
    Driven,
    /// An input no connection drives, or a tunable parameter: set at the event.
    Set,
}

#[derive(Clone, Debug, PartialEq)]
struct Event {
    time: f64,
    variable: VarRef,
    vr: u32,
    carrier: Carrier,
    target: Target,
    action: Action,
    /// `event N (time T)`, for messages.
    label: String,
}

/// A scenario read and checked against a system. [`Scenario::none`] does nothing.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scenario {
    file: String,
    /// In the order of their times (a stable sort: events at one time keep the file's
    /// order, so the later one wins).
    events: Vec<Event>,
    end: Option<f64>,
    // The run's state.
    next: usize,
    ended: bool,
    /// The values the variables set at events had before the first of them, to go back to.
    originals: Vec<(VarRef, Value)>,
}

impl Scenario {
    pub fn none() -> Scenario {
        Scenario::default()
    }

    pub fn is_empty(&self) -> bool {
        self.events.is_empty()
    }

    /// Reads `path` (YAML, of which JSON is a subset) and resolves it against `system`:
    /// every error is one line naming the file and, where there is one, the event.
    pub fn read(path: &Path, system: &System) -> Result<Scenario, String> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| format!("{file}: {e}"))?;
        Scenario::parse(&file, &text, system)
    }

    pub fn parse(file: &str, text: &str, system: &System) -> Result<Scenario, String> {
        let parsed: FileText =
            serde_yaml_ng::from_str(text).map_err(|e| format!("{file}: not a scenario: {e}"))?;
        let defaults = parsed.defaults.unwrap_or_default();
        if let Some(end) = parsed.end.filter(|e| !e.is_finite()) {
            return Err(format!("{file}: end {end} is not a finite time"));
        }
        let mut events = Vec::new();
        for (i, e) in parsed.events.iter().enumerate() {
            let label = format!("event {} (time {})", i + 1, crate::human::Human(e.time));
            let fail = |why: String| format!("{file}: {label}: {why}");
            if !e.time.is_finite() {
                return Err(fail("the time is not a finite number".into()));
            }
            let pick = |given: &Option<String>, default: &Option<String>, key: &str| {
                given
                    .clone()
                    .or_else(|| default.clone())
                    .ok_or_else(|| fail(format!("no `{key}`, and none in `defaults`")))
            };
            let model = pick(&e.model, &defaults.model, "model")?;
            let variable = pick(&e.variable, &defaults.variable, "variable")?;
            let action = pick(&e.action, &defaults.action, "action")?;
            let Some(component) = system.components.iter().position(|c| c.name == model) else {
                let names: Vec<&str> = system.components.iter().map(|c| c.name.as_str()).collect();
                return Err(fail(format!(
                    "no model `{model}` in the system (it has {})",
                    names.join(", ")
                )));
            };
            let variables = &system.components[component].model.variables;
            let Some(index) = variables.iter().position(|v| v.name == variable) else {
                return Err(fail(format!("`{model}` has no variable `{variable}`")));
            };
            let v = &variables[index];
            let r = VarRef {
                component,
                variable: index,
            };
            let carrier = v.var_type.carrier().ok_or_else(|| {
                fail(format!(
                    "`{model}.{variable}` is a String, which a scenario cannot change"
                ))
            })?;
            let driven = system.links.iter().any(|l| l.to == r);
            let target = match v.causality {
                Causality::Output => Target::Output,
                Causality::Input if driven => Target::Driven,
                Causality::Input => Target::Set,
                Causality::Parameter
                    if v.variability == model_description::table::Variability::Tunable =>
                {
                    Target::Set
                }
                Causality::Parameter => {
                    return Err(fail(format!(
                        "`{model}.{variable}` is a parameter that is not tunable: it cannot \
                         change during a run (set it with --param)"
                    )))
                }
                other => {
                    return Err(fail(format!(
                        "`{model}.{variable}` has causality {other:?}: a scenario changes \
                         inputs, tunable parameters and outputs"
                    )))
                }
            };
            let value = |e: &EventText| -> Result<Value, String> {
                let given = e
                    .value
                    .ok_or_else(|| fail(format!("`{action}` needs a `value`")))?;
                match (v.var_type, given) {
                    (VarType::Real, ValueText::Real(x)) => Ok(Value::Real(x)),
                    (VarType::Real, ValueText::Integer(n)) => Ok(Value::Real(n as f64)),
                    (VarType::Integer | VarType::Enumeration, ValueText::Integer(n)) => {
                        i32::try_from(n).map(Value::Integer).map_err(|_| {
                            fail(format!("{n} is out of the range of `{model}.{variable}`"))
                        })
                    }
                    (VarType::Boolean, ValueText::Boolean(b)) => Ok(Value::Boolean(b)),
                    (VarType::Wide(w), ValueText::Integer(_) | ValueText::Unsigned(_)) => {
                        let n = match given {
                            ValueText::Integer(n) => i128::from(n),
                            ValueText::Unsigned(n) => i128::from(n),
                            _ => 0,
                        };
                        let (low, high) = w.range();
                        // A bias may be negative down to minus the range's width.
                        let allowed = if action == "bias" {
                            -(high - low) <= n && n <= high - low
                        } else {
                            low <= n && n <= high
                        };
                        if allowed {
                            Ok(Value::Integer64(n))
                        } else {
                            Err(fail(format!(
                                "{n} is out of the range of `{model}.{variable}`, an FMI 3.0 {}",
                                w.as_str()
                            )))
                        }
                    }
                    (t, given) => Err(fail(format!(
                        "the value {given:?} does not fit `{model}.{variable}`, a {t:?}"
                    ))),
                }
            };
            let action = match action.as_str() {
                "override" => Action::Set(Op::Override(value(e)?)),
                "bias" if v.var_type == VarType::Boolean => {
                    return Err(fail(format!(
                        "`bias` adds to a number, and `{model}.{variable}` is a Boolean"
                    )))
                }
                "bias" => Action::Set(Op::Bias(value(e)?)),
                "reset" => Action::Reset,
                other => {
                    return Err(fail(format!(
                        "action `{other}` is none of override, bias, reset"
                    )))
                }
            };
            events.push(Event {
                time: e.time,
                variable: r,
                vr: v.value_reference,
                carrier,
                target,
                action,
                label,
            });
        }
        events.sort_by(|a, b| a.time.total_cmp(&b.time));
        Ok(Scenario {
            file: file.to_string(),
            events,
            end: parsed.end,
            ..Scenario::default()
        })
    }

    /// Every event's time, and the end, must lie within the run, from `start` to `stop`.
    pub fn check_times(&self, start: f64, stop: f64) -> Result<(), String> {
        let human = crate::human::Human;
        for e in &self.events {
            if e.time < start || e.time > stop {
                return Err(format!(
                    "{}: {}: the time is outside the run, from {} to {}",
                    self.file,
                    e.label,
                    human(start),
                    human(stop)
                ));
            }
        }
        if let Some(end) = self.end {
            let last = self.events.last().map_or(start, |e| e.time);
            if end < last || end > stop {
                return Err(format!(
                    "{}: end {} must be at or after the last event ({}) and at most the stop \
                     time {}",
                    self.file,
                    human(end),
                    human(last),
                    human(stop)
                ));
            }
        }
        Ok(())
    }

    /// The connected inputs some event acts on, each once, in the file's order: their
    /// columns show the value they are set to ([`crate::algorithm::Plan::echo_inputs`]).
    pub fn driven_inputs(&self) -> Vec<VarRef> {
        let mut found: Vec<VarRef> = Vec::new();
        for e in self.events.iter().filter(|e| e.target == Target::Driven) {
            if !found.contains(&e.variable) {
                found.push(e.variable);
            }
        }
        found
    }

    /// Back to the start, for another run.
    pub fn rewind(&mut self) {
        self.next = 0;
        self.ended = false;
        self.originals.clear();
    }

    /// At the point `t` (of a grid of step `h`): every event due (its time at most `t`, by
    /// a billionth of a step), in order, then the end when it is due; an input or parameter
    /// set at an event is set on its slave here.
    pub fn apply(
        &mut self,
        t: f64,
        h: f64,
        slaves: &mut [Box<dyn Slave>],
        modifiers: &mut Modifiers,
    ) -> Result<(), SlaveError> {
        if self.ended {
            return Ok(());
        }
        let due = |time: f64| time <= t + 1e-9 * h;
        while let Some(e) = self.events.get(self.next).filter(|e| due(e.time)).cloned() {
            self.next += 1;
            self.act(&e, e.action, slaves, modifiers)?;
        }
        if self.next == self.events.len() && self.end.is_some_and(due) {
            self.ended = true;
            let taken: Vec<Event> = self.events.clone();
            for e in &taken {
                self.act(e, Action::Reset, slaves, modifiers)?;
            }
        }
        Ok(())
    }

    fn act(
        &mut self,
        e: &Event,
        action: Action,
        slaves: &mut [Box<dyn Slave>],
        modifiers: &mut Modifiers,
    ) -> Result<(), SlaveError> {
        let component = e.variable.component;
        match e.target {
            Target::Output => {
                modifiers.outputs.retain(|(r, _)| *r != e.variable);
                if let Action::Set(op) = action {
                    modifiers.outputs.push((e.variable, op));
                }
            }
            Target::Driven => {
                modifiers
                    .inputs
                    .retain(|(c, vr, _)| !(*c == component && *vr == e.vr));
                if let Action::Set(op) = action {
                    modifiers.inputs.push((component, e.vr, op));
                }
            }
            Target::Set => {
                let slave = &mut slaves[component];
                let original = match self.originals.iter().find(|(r, _)| *r == e.variable) {
                    Some((_, v)) => *v,
                    None if action == Action::Reset => return Ok(()),
                    None => {
                        let v = read(slave.as_mut(), e.carrier, e.vr)?;
                        self.originals.push((e.variable, v));
                        v
                    }
                };
                let value = match action {
                    Action::Set(op) => op.apply(original),
                    Action::Reset => original,
                };
                write(slave.as_mut(), e.vr, value)?;
            }
        }
        Ok(())
    }
}

fn read(slave: &mut dyn Slave, carrier: Carrier, vr: u32) -> Result<Value, SlaveError> {
    Ok(match carrier {
        Carrier::Real => {
            let mut v = [0.0];
            slave.get_real(&[vr], &mut v)?;
            Value::Real(v[0])
        }
        Carrier::Integer => {
            let mut v = [0];
            slave.get_integer(&[vr], &mut v)?;
            Value::Integer(v[0])
        }
        Carrier::Boolean => {
            let mut v = [false];
            slave.get_boolean(&[vr], &mut v)?;
            Value::Boolean(v[0])
        }
        Carrier::Integer64 => {
            let mut v = [0];
            slave.get_integer64(&[vr], &mut v)?;
            Value::Integer64(v[0])
        }
        // Refused when the file is read: a String variable has no carrier there.
        Carrier::Text => {
            return Err(SlaveError {
                slave: slave.name().to_owned(),
                call: slave.fmi_version().call("fmi2GetString"),
                status: "not supported".into(),
                message: "a scenario does not act on String variables".into(),
            })
        }
    })
}

fn write(slave: &mut dyn Slave, vr: u32, value: Value) -> Result<(), SlaveError> {
    match value {
        Value::Real(v) => slave.set_real(&[vr], &[v]),
        Value::Integer(v) => slave.set_integer(&[vr], &[v]),
        Value::Boolean(v) => slave.set_boolean(&[vr], &[v]),
        Value::Integer64(v) => slave.set_integer64(&[vr], &[v]),
    }
}
