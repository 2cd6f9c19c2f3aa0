//! Test-only models for checking hosts and masters against properties known exactly:
//! [`Dahlquist`] has a closed-form solution, [`Feedthrough`] makes coupling delays visible,
//! [`Cubic`] closes a nonlinear algebraic loop, and [`Faulty`] fails in a chosen way at a
//! chosen time. [`rogue`] is the table of a binary written without the export layer, which
//! fails in ways the export layer never would.

use fmi2::export::{
    Model, ModelError, StateError, StateReader, StateWriter, CAPABILITIES, LOG_CATEGORIES,
};
use model_description::table::{
    Causality, DefaultExperimentDef, Initial, ModelTable, Variability, VariableDef, VariableType,
};

pub mod rogue;

pub use rogue::{rogue_mode, rogue_vr, ROGUE_TABLE};

const fn real(start: Option<f64>) -> VariableType {
    VariableType::Real {
        unit: None,
        start,
        min: None,
        max: None,
    }
}

const fn var(
    name: &'static str,
    value_reference: u32,
    causality: Causality,
    variable_type: VariableType,
    depends_on: &'static [u32],
    description: &'static str,
) -> VariableDef {
    let (variability, initial) = match causality {
        Causality::Parameter => (Variability::Fixed, Some(Initial::Exact)),
        Causality::Output => (Variability::Continuous, Some(Initial::Calculated)),
        _ => (Variability::Continuous, None),
    };
    VariableDef {
        name,
        value_reference,
        description,
        causality,
        variability,
        initial,
        variable_type,
        depends_on,
    }
}

const EXPERIMENT: Option<DefaultExperimentDef> = Some(DefaultExperimentDef {
    start_time: 0.0,
    stop_time: 1.0,
    tolerance: None,
    step_size: 0.01,
});

fn finite(name: &str, value: f64) -> Result<(), ModelError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ModelError(format!("{name} = {value} is not finite")))
    }
}

/// Dahlquist's test equation `x' = lambda x + u`, solved exactly over each step for a held
/// `u`, so a master's result can be compared with `x(t)` in closed form.
#[derive(Clone, Debug)]
pub struct Dahlquist {
    lambda: f64,
    x0: f64,
    u: f64,
    x: f64,
}

pub mod dahlquist_vr {
    pub const X: u32 = 0;
    pub const U: u32 = 1;
    pub const LAMBDA: u32 = 2;
    pub const X0: u32 = 3;
}

static DAHLQUIST_VARIABLES: [VariableDef; 4] = [
    var(
        "x",
        dahlquist_vr::X,
        Causality::Output,
        real(None),
        &[],
        "State",
    ),
    var(
        "u",
        dahlquist_vr::U,
        Causality::Input,
        real(Some(0.0)),
        &[],
        "Forcing, held over a step",
    ),
    var(
        "lambda",
        dahlquist_vr::LAMBDA,
        Causality::Parameter,
        real(Some(-1.0)),
        &[],
        "Rate",
    ),
    var(
        "x0",
        dahlquist_vr::X0,
        Causality::Parameter,
        real(Some(1.0)),
        &[],
        "Initial state",
    ),
];

pub static DAHLQUIST_TABLE: ModelTable = ModelTable {
    model_name: "Dahlquist",
    model_identifier: "Dahlquist",
    description: "Test-only: x' = lambda x + u, solved exactly per step",
    version: env!("CARGO_PKG_VERSION"),
    variables: &DAHLQUIST_VARIABLES,
    units: &[],
    log_categories: &LOG_CATEGORIES,
    default_experiment: EXPERIMENT,
    capabilities: CAPABILITIES,
};

impl Model for Dahlquist {
    fn table() -> &'static ModelTable {
        &DAHLQUIST_TABLE
    }
    fn new() -> Dahlquist {
        Dahlquist {
            lambda: -1.0,
            x0: 1.0,
            u: 0.0,
            x: 1.0,
        }
    }
    fn get_real(&self, vr: u32) -> f64 {
        match vr {
            dahlquist_vr::X => self.x,
            dahlquist_vr::U => self.u,
            dahlquist_vr::LAMBDA => self.lambda,
            dahlquist_vr::X0 => self.x0,
            _ => f64::NAN,
        }
    }
    fn set_real(&mut self, vr: u32, value: f64) {
        match vr {
            dahlquist_vr::U => self.u = value,
            dahlquist_vr::LAMBDA => self.lambda = value,
            dahlquist_vr::X0 => {
                self.x0 = value;
                self.x = value;
            }
            _ => {}
        }
    }
    fn exit_initialization_mode(&mut self, _start: f64) -> Result<(), ModelError> {
        finite("lambda", self.lambda)?;
        finite("x0", self.x0)?;
        self.x = self.x0;
        Ok(())
    }
    fn do_step(&mut self, _t: f64, h: f64) -> Result<(), ModelError> {
        finite("input u", self.u)?;
        // Exact: x(t+h) = e^{lambda h} x + (e^{lambda h} - 1)/lambda u (h u when lambda = 0).
        let growth = (self.lambda * h).exp();
        let forced = if self.lambda == 0.0 {
            h
        } else {
            (self.lambda * h).exp_m1() / self.lambda
        };
        self.x = growth * self.x + forced * self.u;
        Ok(())
    }
    fn save(&self, out: &mut StateWriter) {
        out.real("lambda", self.lambda);
        out.real("x0", self.x0);
        out.real("u", self.u);
        out.real("x", self.x);
    }
    fn restore(&mut self, r: &mut StateReader) -> Result<(), StateError> {
        self.lambda = r.real("lambda")?;
        self.x0 = r.real("x0")?;
        self.u = r.real("u")?;
        self.x = r.real("x")?;
        Ok(())
    }
}

/// `y = k u + offset`, a direct feedthrough: in a chain, Gauss-Seidel passes a value
/// through in the same communication point and Jacobi delays it by one step per link.
#[derive(Clone, Debug)]
pub struct Feedthrough {
    k: f64,
    offset: f64,
    u: f64,
}

pub mod feedthrough_vr {
    pub const Y: u32 = 0;
    pub const U: u32 = 1;
    pub const K: u32 = 2;
    pub const OFFSET: u32 = 3;
}

static FEEDTHROUGH_VARIABLES: [VariableDef; 4] = [
    var(
        "y",
        feedthrough_vr::Y,
        Causality::Output,
        real(None),
        &[feedthrough_vr::U],
        "k u + offset",
    ),
    var(
        "u",
        feedthrough_vr::U,
        Causality::Input,
        real(Some(0.0)),
        &[],
        "Input",
    ),
    var(
        "k",
        feedthrough_vr::K,
        Causality::Parameter,
        real(Some(1.0)),
        &[],
        "Gain",
    ),
    var(
        "offset",
        feedthrough_vr::OFFSET,
        Causality::Parameter,
        real(Some(0.0)),
        &[],
        "Offset",
    ),
];

pub static FEEDTHROUGH_TABLE: ModelTable = ModelTable {
    model_name: "Feedthrough",
    model_identifier: "Feedthrough",
    description: "Test-only: y = k u + offset, a direct feedthrough",
    version: env!("CARGO_PKG_VERSION"),
    variables: &FEEDTHROUGH_VARIABLES,
    units: &[],
    log_categories: &LOG_CATEGORIES,
    default_experiment: EXPERIMENT,
    capabilities: CAPABILITIES,
};

impl Model for Feedthrough {
    fn table() -> &'static ModelTable {
        &FEEDTHROUGH_TABLE
    }
    fn new() -> Feedthrough {
        Feedthrough {
            k: 1.0,
            offset: 0.0,
            u: 0.0,
        }
    }
    fn get_real(&self, vr: u32) -> f64 {
        match vr {
            feedthrough_vr::Y => self.k * self.u + self.offset,
            feedthrough_vr::U => self.u,
            feedthrough_vr::K => self.k,
            feedthrough_vr::OFFSET => self.offset,
            _ => f64::NAN,
        }
    }
    fn set_real(&mut self, vr: u32, value: f64) {
        match vr {
            feedthrough_vr::U => self.u = value,
            feedthrough_vr::K => self.k = value,
            feedthrough_vr::OFFSET => self.offset = value,
            _ => {}
        }
    }
    fn calculate_outputs(
        &mut self,
        _time: f64,
        _phase: fmi2::export::Phase,
    ) -> Result<(), ModelError> {
        finite("input u", self.u)?;
        finite("k", self.k)?;
        finite("offset", self.offset)
    }
    fn exit_initialization_mode(&mut self, _start: f64) -> Result<(), ModelError> {
        finite("k", self.k)?;
        finite("offset", self.offset)
    }
    fn do_step(&mut self, _t: f64, _h: f64) -> Result<(), ModelError> {
        finite("input u", self.u)
    }
    fn save(&self, out: &mut StateWriter) {
        out.real("k", self.k);
        out.real("offset", self.offset);
        out.real("u", self.u);
    }
    fn restore(&mut self, r: &mut StateReader) -> Result<(), StateError> {
        self.k = r.real("k")?;
        self.offset = r.real("offset")?;
        self.u = r.real("u")?;
        Ok(())
    }
}

/// `y = k u^3 + w + offset`: a nonlinear direct feedthrough from `u` (and a linear one from
/// `w`), so that a loop through it has a solution known in closed form (a cubic) where the
/// fixed-point iteration can be made to diverge.
#[derive(Clone, Debug)]
pub struct Cubic {
    k: f64,
    offset: f64,
    u: f64,
    w: f64,
}

pub mod cubic_vr {
    pub const Y: u32 = 0;
    pub const U: u32 = 1;
    pub const W: u32 = 2;
    pub const K: u32 = 3;
    pub const OFFSET: u32 = 4;
}

static CUBIC_VARIABLES: [VariableDef; 5] = [
    var(
        "y",
        cubic_vr::Y,
        Causality::Output,
        real(None),
        &[cubic_vr::U, cubic_vr::W],
        "k u^3 + w + offset",
    ),
    var(
        "u",
        cubic_vr::U,
        Causality::Input,
        real(Some(0.0)),
        &[],
        "Input, cubed",
    ),
    var(
        "w",
        cubic_vr::W,
        Causality::Input,
        real(Some(0.0)),
        &[],
        "Input, added",
    ),
    var(
        "k",
        cubic_vr::K,
        Causality::Parameter,
        real(Some(1.0)),
        &[],
        "Gain of the cube",
    ),
    var(
        "offset",
        cubic_vr::OFFSET,
        Causality::Parameter,
        real(Some(0.0)),
        &[],
        "Offset",
    ),
];

pub static CUBIC_TABLE: ModelTable = ModelTable {
    model_name: "Cubic",
    model_identifier: "Cubic",
    description: "Test-only: y = k u^3 + w + offset, a nonlinear direct feedthrough",
    version: env!("CARGO_PKG_VERSION"),
    variables: &CUBIC_VARIABLES,
    units: &[],
    log_categories: &LOG_CATEGORIES,
    default_experiment: EXPERIMENT,
    capabilities: CAPABILITIES,
};

impl Model for Cubic {
    fn table() -> &'static ModelTable {
        &CUBIC_TABLE
    }
    fn new() -> Cubic {
        Cubic {
            k: 1.0,
            offset: 0.0,
            u: 0.0,
            w: 0.0,
        }
    }
    fn get_real(&self, vr: u32) -> f64 {
        match vr {
            cubic_vr::Y => self.k * self.u * self.u * self.u + self.w + self.offset,
            cubic_vr::U => self.u,
            cubic_vr::W => self.w,
            cubic_vr::K => self.k,
            cubic_vr::OFFSET => self.offset,
            _ => f64::NAN,
        }
    }
    fn set_real(&mut self, vr: u32, value: f64) {
        match vr {
            cubic_vr::U => self.u = value,
            cubic_vr::W => self.w = value,
            cubic_vr::K => self.k = value,
            cubic_vr::OFFSET => self.offset = value,
            _ => {}
        }
    }
    fn calculate_outputs(
        &mut self,
        _time: f64,
        _phase: fmi2::export::Phase,
    ) -> Result<(), ModelError> {
        finite("input u", self.u)?;
        finite("input w", self.w)?;
        finite("k", self.k)?;
        finite("offset", self.offset)
    }
    fn exit_initialization_mode(&mut self, _start: f64) -> Result<(), ModelError> {
        finite("k", self.k)?;
        finite("offset", self.offset)
    }
    fn do_step(&mut self, _t: f64, _h: f64) -> Result<(), ModelError> {
        finite("input u", self.u)?;
        finite("input w", self.w)
    }
    fn save(&self, out: &mut StateWriter) {
        out.real("k", self.k);
        out.real("offset", self.offset);
        out.real("u", self.u);
        out.real("w", self.w);
    }
    fn restore(&mut self, r: &mut StateReader) -> Result<(), StateError> {
        self.k = r.real("k")?;
        self.offset = r.real("offset")?;
        self.u = r.real("u")?;
        self.w = r.real("w")?;
        Ok(())
    }
}

/// Integrates `y' = u` and fails on purpose from `fault_time` on, in the way `mode` selects:
/// 0 never, 1 `fmi2DoStep` returns an error, 2 `fmi2DoStep` panics (the export layer must
/// turn it into `fmi2Fatal` and the host must survive), 3 the output becomes NaN.
#[derive(Clone, Debug)]
pub struct Faulty {
    mode: i32,
    fault_time: f64,
    u: f64,
    y: f64,
}

pub mod faulty_vr {
    pub const Y: u32 = 0;
    pub const U: u32 = 1;
    pub const FAULT_TIME: u32 = 2;
    // Not 0 (y): FMI 3.0 value references are unique across types.
    pub const MODE: u32 = 3;
}

pub const FAULT_NONE: i32 = 0;
pub const FAULT_ERROR: i32 = 1;
pub const FAULT_PANIC: i32 = 2;
pub const FAULT_NAN: i32 = 3;

static FAULTY_VARIABLES: [VariableDef; 4] = [
    var(
        "y",
        faulty_vr::Y,
        Causality::Output,
        real(None),
        &[],
        "Integral of u",
    ),
    var(
        "u",
        faulty_vr::U,
        Causality::Input,
        real(Some(0.0)),
        &[],
        "Input",
    ),
    var(
        "fault_time",
        faulty_vr::FAULT_TIME,
        Causality::Parameter,
        real(Some(0.5)),
        &[],
        "Time from which the fault occurs",
    ),
    var(
        "mode",
        faulty_vr::MODE,
        Causality::Parameter,
        VariableType::Integer {
            start: Some(FAULT_ERROR),
            min: Some(0),
            max: Some(3),
        },
        &[],
        "0 none, 1 fmi2DoStep error, 2 panic in fmi2DoStep, 3 NaN output",
    ),
];

pub static FAULTY_TABLE: ModelTable = ModelTable {
    model_name: "Faulty",
    model_identifier: "Faulty",
    description: "Test-only: fails on purpose at a chosen time",
    version: env!("CARGO_PKG_VERSION"),
    variables: &FAULTY_VARIABLES,
    units: &[],
    log_categories: &LOG_CATEGORIES,
    default_experiment: EXPERIMENT,
    capabilities: CAPABILITIES,
};

impl Model for Faulty {
    fn table() -> &'static ModelTable {
        &FAULTY_TABLE
    }
    fn new() -> Faulty {
        Faulty {
            mode: FAULT_ERROR,
            fault_time: 0.5,
            u: 0.0,
            y: 0.0,
        }
    }
    fn get_real(&self, vr: u32) -> f64 {
        match vr {
            faulty_vr::Y => self.y,
            faulty_vr::U => self.u,
            faulty_vr::FAULT_TIME => self.fault_time,
            _ => f64::NAN,
        }
    }
    fn set_real(&mut self, vr: u32, value: f64) {
        match vr {
            faulty_vr::U => self.u = value,
            faulty_vr::FAULT_TIME => self.fault_time = value,
            _ => {}
        }
    }
    fn get_integer(&self, _vr: u32) -> i32 {
        self.mode
    }
    fn set_integer(&mut self, _vr: u32, value: i32) {
        self.mode = value;
    }
    fn exit_initialization_mode(&mut self, _start: f64) -> Result<(), ModelError> {
        if !(FAULT_NONE..=FAULT_NAN).contains(&self.mode) {
            return Err(ModelError(format!(
                "mode = {} is not one of 0, 1, 2, 3",
                self.mode
            )));
        }
        finite("fault_time", self.fault_time)
    }
    #[allow(clippy::panic)] // Panicking is this model's purpose in mode 2.
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), ModelError> {
        if t >= self.fault_time {
            match self.mode {
                FAULT_ERROR => {
                    return Err(ModelError(format!(
                        "deliberate failure at t = {t} (mode 1, fault_time = {})",
                        self.fault_time
                    )))
                }
                FAULT_PANIC => panic!("deliberate panic at t = {t} (mode 2)"),
                FAULT_NAN => {
                    self.y = f64::NAN;
                    return Ok(());
                }
                _ => {}
            }
        }
        self.y += h * self.u;
        Ok(())
    }
    fn save(&self, out: &mut StateWriter) {
        out.integer("mode", self.mode);
        out.real("fault_time", self.fault_time);
        out.real("u", self.u);
        out.real("y", self.y);
    }
    fn restore(&mut self, r: &mut StateReader) -> Result<(), StateError> {
        self.mode = r.integer("mode")?;
        self.fault_time = r.real("fault_time")?;
        self.u = r.real("u")?;
        self.y = r.real("y")?;
        Ok(())
    }
}

/// Every test model's table, for packaging.
pub static TABLES: [&ModelTable; 5] = [
    &DAHLQUIST_TABLE,
    &FEEDTHROUGH_TABLE,
    &CUBIC_TABLE,
    &FAULTY_TABLE,
    &ROGUE_TABLE,
];
