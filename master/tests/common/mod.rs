//! Mock slaves and their model descriptions, shared by the coupling tests.

// Test helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, dead_code)]

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::rc::Rc;

use master::slave::{Slave, SlaveError, StepOutcome};
use master::system::{Causality, ComponentModel, ComponentSpec, ModelVariable, VarType};

pub type Log = Rc<RefCell<Vec<String>>>;

pub fn real(name: &str, vr: u32, causality: Causality, start: Option<f64>) -> ModelVariable {
    ModelVariable {
        name: name.into(),
        value_reference: vr,
        causality,
        var_type: VarType::Real,
        variability: model_description::table::Variability::Continuous,
        unit: None,
        start: start.map(|s| format!("{s:?}")),
        description: None,
    }
}

/// `source.y = t` (value reference 0): no inputs.
pub fn source_model() -> ComponentModel {
    ComponentModel {
        model_name: "Source".into(),
        variables: vec![real("y", 0, Causality::Output, None)],
        output_dependencies: vec![(0, Some(vec![]))],
    }
}

/// `y = k u` (u: vr 0, y: vr 1, k: vr 2), y depends directly on u.
pub fn gain_model() -> ComponentModel {
    ComponentModel {
        model_name: "Gain".into(),
        variables: vec![
            real("u", 0, Causality::Input, Some(0.0)),
            real("y", 1, Causality::Output, None),
            real("k", 2, Causality::Parameter, Some(1.0)),
        ],
        output_dependencies: vec![(1, Some(vec![0]))],
    }
}

/// `y = 2 - u - u^3` (u: vr 0, y: vr 1): a nonlinear feedthrough whose slope is below -1
/// everywhere, so a loop through it and an identity is no contraction anywhere.
pub fn cubic_model() -> ComponentModel {
    ComponentModel {
        model_name: "Cubic".into(),
        variables: vec![
            real("u", 0, Causality::Input, Some(0.0)),
            real("y", 1, Causality::Output, None),
        ],
        output_dependencies: vec![(1, Some(vec![0]))],
    }
}

/// Dahlquist's test equation x' = lambda x + u, output x (vr 1), input u (vr 0),
/// lambda (vr 2), x0 (vr 3): the output depends on the state only.
pub fn dahlquist_model() -> ComponentModel {
    ComponentModel {
        model_name: "Dahlquist".into(),
        variables: vec![
            real("u", 0, Causality::Input, Some(0.0)),
            real("x", 1, Causality::Output, None),
            real("lambda", 2, Causality::Parameter, Some(-1.0)),
            real("x0", 3, Causality::Parameter, Some(1.0)),
        ],
        output_dependencies: vec![(1, Some(vec![]))],
    }
}

pub fn spec(name: &str, model: ComponentModel) -> ComponentSpec {
    ComponentSpec {
        name: name.into(),
        source: format!("resources/{}.fmu", model.model_name),
        model,
        connectors: vec![],
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    Source,
    Gain,
    Dahlquist,
    Cubic,
}

/// A slave computing one of the models above, logging every call.
pub struct Mock {
    pub name: String,
    pub kind: Kind,
    pub values: BTreeMap<u32, f64>,
    pub time: f64,
    pub log: Log,
    /// `do_step` fails when called at this communication point.
    pub fail_step_at: Option<f64>,
    /// `get_real` returns NaN for the output from this time on.
    pub nan_from: Option<f64>,
    /// The step that reaches this time ends the simulation there ([`StepOutcome::Terminated`]).
    pub end_at: Option<f64>,
    /// Whether it then reports the time it reached (`fmi2LastSuccessfulTime`).
    pub report_end: bool,
}

impl Mock {
    pub fn new(name: &str, kind: Kind, log: &Log) -> Mock {
        let mut values = BTreeMap::new();
        match kind {
            Kind::Source => {}
            Kind::Gain => {
                values.insert(0, 0.0);
                values.insert(2, 1.0);
            }
            Kind::Cubic => {
                values.insert(0, 0.0);
            }
            Kind::Dahlquist => {
                values.insert(0, 0.0);
                values.insert(2, -1.0);
                values.insert(3, 1.0);
            }
        }
        Mock {
            name: name.into(),
            kind,
            values,
            time: 0.0,
            log: Rc::clone(log),
            fail_step_at: None,
            nan_from: None,
            end_at: None,
            report_end: true,
        }
    }

    pub fn boxed(self) -> Box<dyn Slave> {
        Box::new(self)
    }

    fn note(&self, call: &str) {
        self.log.borrow_mut().push(format!("{}:{call}", self.name));
    }

    fn output(&self) -> f64 {
        match self.kind {
            Kind::Source => self.time,
            Kind::Gain => self.values[&2] * self.values[&0],
            Kind::Dahlquist => self.values[&1],
            Kind::Cubic => {
                let u = self.values[&0];
                2.0 - u - u * u * u
            }
        }
    }
}

impl Slave for Mock {
    fn name(&self) -> &str {
        &self.name
    }
    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        _stop: Option<f64>,
    ) -> Result<(), SlaveError> {
        self.note(&match tolerance {
            Some(t) => format!("setup(tolerance {t:?})"),
            None => "setup".to_string(),
        });
        self.time = start;
        Ok(())
    }
    fn enter_initialization_mode(&mut self) -> Result<(), SlaveError> {
        self.note("enter");
        if self.kind == Kind::Dahlquist {
            let x0 = self.values[&3];
            self.values.insert(1, x0);
        }
        Ok(())
    }
    fn exit_initialization_mode(&mut self) -> Result<(), SlaveError> {
        self.note("exit");
        Ok(())
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), SlaveError> {
        self.note(&format!("set{vrs:?}={values:?}"));
        for (vr, v) in vrs.iter().zip(values) {
            self.values.insert(*vr, *v);
        }
        Ok(())
    }
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), SlaveError> {
        self.note(&format!("get{vrs:?}"));
        let nan = self.nan_from.is_some_and(|t| self.time >= t);
        for (vr, v) in vrs.iter().zip(values.iter_mut()) {
            let is_output = match self.kind {
                Kind::Source => *vr == 0,
                Kind::Gain | Kind::Dahlquist | Kind::Cubic => *vr == 1,
            };
            *v = if is_output {
                if nan {
                    f64::NAN
                } else {
                    self.output()
                }
            } else {
                self.values[vr]
            };
        }
        Ok(())
    }
    fn set_integer(&mut self, _: &[u32], _: &[i32]) -> Result<(), SlaveError> {
        Ok(())
    }
    fn get_integer(&mut self, _: &[u32], _: &mut [i32]) -> Result<(), SlaveError> {
        Ok(())
    }
    fn set_boolean(&mut self, _: &[u32], _: &[bool]) -> Result<(), SlaveError> {
        Ok(())
    }
    fn get_boolean(&mut self, _: &[u32], _: &mut [bool]) -> Result<(), SlaveError> {
        Ok(())
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<StepOutcome, SlaveError> {
        self.note(&format!("step({t:?})"));
        if self.fail_step_at == Some(t) {
            return Err(SlaveError {
                slave: self.name.clone(),
                call: "fmi2DoStep",
                status: "fmi2Error".into(),
                message: "the mock was told to fail".into(),
            });
        }
        if self.kind == Kind::Dahlquist {
            // Exact over the step for a constant input: x(t+h) = e^{lh} x + (e^{lh}-1)/l u.
            let (l, x, u) = (self.values[&2], self.values[&1], self.values[&0]);
            let e = (l * h).exp();
            self.values.insert(1, e * x + (e - 1.0) / l * u);
        }
        self.time = t + h;
        if let Some(end) = self.end_at.filter(|&e| e <= self.time) {
            // As an FMU that stops at an event inside the step: it is at `end`.
            self.time = end;
            return Ok(StepOutcome::Terminated {
                time: self.report_end.then_some(end),
            });
        }
        Ok(StepOutcome::Complete)
    }
    fn terminate(&mut self) -> Result<(), SlaveError> {
        self.note("terminate");
        Ok(())
    }
}

/// `ArmControl.ssp` as `cargo xtask fmus` packages it (or under `COSIM_FMU_DIR`), failing
/// loudly, never skipping, when it has not been built.
pub fn arm_control_ssp() -> std::path::PathBuf {
    let dir = std::env::var_os("COSIM_FMU_DIR").map_or_else(
        || workspace_root().join("target/fmu"),
        std::path::PathBuf::from,
    );
    let path = dir.join("ArmControl.ssp");
    assert!(
        path.is_file(),
        "{} is missing: run `cargo xtask fmus` first to build and package the FMUs",
        path.display()
    );
    path
}

/// The workspace's root, whichever of its crates' tests includes this file.
fn workspace_root() -> std::path::PathBuf {
    let manifest = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    manifest
        .ancestors()
        .find(|dir| dir.join("Cargo.lock").is_file())
        .unwrap_or(manifest)
        .to_path_buf()
}
