//! `TwoLinkArm` as an FMI model: the variable table (docs/semantics.md, "The variables") and the
//! mapping of value references to the physics. No physics here beyond calling it; no C here at all.

use std::cell::Cell;

use fmu_model::{Model, ModelError, Phase, StateError, StateReader, StateWriter};
use model_description::table::{
    CoSimulationCapabilities, ContinuousStateDef, DefaultExperimentDef, ModelExchangeDef,
    ModelTable, UnitDef, VariableDef,
};
use nalgebra::Vector2;

use crate::dynamics::ArmParameters;
use crate::integrator::{
    advance, advance_interpolated, state_derivative, ArmState, Disturbance, TorquePolynomial,
    MAX_INTERNAL_STEP,
};
use crate::kinematics::forward_kinematics;

/// Value references, one per variable of the table.
pub mod vr {
    pub const TAU1: u32 = 0;
    pub const TAU2: u32 = 1;
    pub const TAU_D1: u32 = 2;
    pub const TAU_D2: u32 = 3;
    pub const Q1: u32 = 10;
    pub const Q2: u32 = 11;
    pub const DQ1: u32 = 12;
    pub const DQ2: u32 = 13;
    pub const X: u32 = 14;
    pub const Y: u32 = 15;
    pub const M1: u32 = 20;
    pub const M2: u32 = 21;
    pub const L1: u32 = 22;
    pub const L2: u32 = 23;
    pub const G: u32 = 24;
    pub const Q1_0: u32 = 25;
    pub const Q2_0: u32 = 26;
    pub const DQ1_0: u32 = 27;
    pub const DQ2_0: u32 = 28;
    pub const DIST_A1: u32 = 29;
    pub const DIST_A2: u32 = 30;
    pub const DIST_W: u32 = 31;
    pub const DER_Q1: u32 = 40;
    pub const DER_Q2: u32 = 41;
    pub const DER_DQ1: u32 = 42;
    pub const DER_DQ2: u32 = 43;
}

const fn input(name: &'static str, value_reference: u32, description: &'static str) -> VariableDef {
    VariableDef::real_input(name, value_reference, Some("N.m"), 0.0, description)
}

/// Outputs are states (or functions of states): none depends directly on an input, and in
/// initialization mode each is calculated from the initial-state parameters.
const fn output(
    name: &'static str,
    value_reference: u32,
    unit: &'static str,
    description: &'static str,
) -> VariableDef {
    VariableDef::real_output(name, value_reference, Some(unit), &[], description)
}

const fn parameter(
    name: &'static str,
    value_reference: u32,
    unit: &'static str,
    start: f64,
    description: &'static str,
) -> VariableDef {
    VariableDef::real_parameter(name, value_reference, Some(unit), start, description)
}

const P: ArmParameters = ArmParameters::PAPER;
const X0: ArmState = ArmState::PAPER_INITIAL;

static VARIABLES: [VariableDef; 26] = [
    input("tau1", vr::TAU1, "Joint torque on link 1"),
    input("tau2", vr::TAU2, "Joint torque on link 2"),
    input(
        "tau_d1",
        vr::TAU_D1,
        "External disturbance torque on link 1, added to the built-in one",
    ),
    input(
        "tau_d2",
        vr::TAU_D2,
        "External disturbance torque on link 2, added to the built-in one",
    ),
    output("q1", vr::Q1, "rad", "Joint angle of link 1"),
    output("q2", vr::Q2, "rad", "Joint angle of link 2"),
    output("dq1", vr::DQ1, "rad/s", "Joint velocity of link 1"),
    output("dq2", vr::DQ2, "rad/s", "Joint velocity of link 2"),
    output(
        "x",
        vr::X,
        "m",
        "End-effector x position (forward kinematics, eq. 7)",
    ),
    output(
        "y",
        vr::Y,
        "m",
        "End-effector y position (forward kinematics, eq. 7)",
    ),
    parameter("m1", vr::M1, "kg", P.m1, "Mass of link 1"),
    parameter("m2", vr::M2, "kg", P.m2, "Mass of link 2"),
    parameter("l1", vr::L1, "m", P.l1, "Length of link 1"),
    parameter("l2", vr::L2, "m", P.l2, "Length of link 2"),
    parameter("g", vr::G, "m/s2", P.g, "Gravitational acceleration"),
    parameter(
        "q1_0",
        vr::Q1_0,
        "rad",
        X0.q.data.0[0][0],
        "Initial angle of link 1 (docs/paper-errata.md, E17)",
    ),
    parameter(
        "q2_0",
        vr::Q2_0,
        "rad",
        X0.q.data.0[0][1],
        "Initial angle of link 2 (docs/paper-errata.md, E17)",
    ),
    parameter(
        "dq1_0",
        vr::DQ1_0,
        "rad/s",
        X0.dq.data.0[0][0],
        "Initial velocity of link 1 (docs/paper-errata.md, E17)",
    ),
    parameter(
        "dq2_0",
        vr::DQ2_0,
        "rad/s",
        X0.dq.data.0[0][1],
        "Initial velocity of link 2 (docs/paper-errata.md, E17)",
    ),
    parameter(
        "dist_a1",
        vr::DIST_A1,
        "N.m",
        10.0,
        "Amplitude of the built-in disturbance on link 1: dist_a1 sin(dist_w t)",
    ),
    parameter(
        "dist_a2",
        vr::DIST_A2,
        "N.m",
        10.0,
        "Amplitude of the built-in disturbance on link 2: dist_a2 sin(dist_w t)",
    ),
    parameter(
        "dist_w",
        vr::DIST_W,
        "rad/s",
        1.0,
        "Angular frequency of the built-in disturbance",
    ),
    // Last, so that adding them moved no variable's index in ModelVariables.
    VariableDef::real_derivative(
        "der(q1)",
        vr::DER_Q1,
        Some("rad/s"),
        "Time derivative of q1 (Model Exchange): dq1",
    ),
    VariableDef::real_derivative(
        "der(q2)",
        vr::DER_Q2,
        Some("rad/s"),
        "Time derivative of q2 (Model Exchange): dq2",
    ),
    VariableDef::real_derivative(
        "der(dq1)",
        vr::DER_DQ1,
        Some("rad/s2"),
        "Joint acceleration of link 1, eq. (18), with the built-in disturbance at the time",
    ),
    VariableDef::real_derivative(
        "der(dq2)",
        vr::DER_DQ2,
        Some("rad/s2"),
        "Joint acceleration of link 2, eq. (18), with the built-in disturbance at the time",
    ),
];

/// The continuous states of Model Exchange, in the order of the state vector: q1, q2, dq1,
/// dq2, the integrator's [`ArmState`] flattened.
static STATES: [ContinuousStateDef; 4] = [
    ContinuousStateDef {
        state: vr::Q1,
        derivative: vr::DER_Q1,
    },
    ContinuousStateDef {
        state: vr::Q2,
        derivative: vr::DER_Q2,
    },
    ContinuousStateDef {
        state: vr::DQ1,
        derivative: vr::DER_DQ1,
    },
    ContinuousStateDef {
        state: vr::DQ2,
        derivative: vr::DER_DQ2,
    },
];

static UNITS: [UnitDef; 7] = [
    UnitDef {
        name: "N.m",
        kg: 1,
        m: 2,
        s: -2,
        rad: 0,
    },
    UnitDef {
        name: "rad",
        kg: 0,
        m: 0,
        s: 0,
        rad: 1,
    },
    UnitDef {
        name: "rad/s",
        kg: 0,
        m: 0,
        s: -1,
        rad: 1,
    },
    UnitDef {
        name: "m",
        kg: 0,
        m: 1,
        s: 0,
        rad: 0,
    },
    UnitDef {
        name: "kg",
        kg: 1,
        m: 0,
        s: 0,
        rad: 0,
    },
    UnitDef {
        name: "m/s2",
        kg: 0,
        m: 1,
        s: -2,
        rad: 0,
    },
    UnitDef {
        name: "rad/s2",
        kg: 0,
        m: 0,
        s: -2,
        rad: 1,
    },
];

/// The paper's simulations run 10 s; 1 ms is the communication step of its experiments here.
/// Shared by both FMUs of the system.
pub const PAPER_EXPERIMENT: Option<DefaultExperimentDef> = Some(DefaultExperimentDef {
    start_time: 0.0,
    stop_time: 10.0,
    tolerance: None,
    step_size: 1e-3,
});

pub static TABLE: ModelTable = ModelTable {
    model_name: "TwoLinkArm",
    model_identifier: "TwoLinkArm",
    description: "Two-link rigid manipulator (Zhang, Liu and Wu): Lagrange dynamics eq. (17) with a built-in sinusoidal disturbance",
    version: env!("CARGO_PKG_VERSION"),
    variables: &VARIABLES,
    units: &UNITS,
    log_categories: &fmu_model::LOG_CATEGORIES,
    default_experiment: PAPER_EXPERIMENT,
    // The torques may be given with their first and second time derivatives at the start of
    // a step (`fmi2SetRealInputDerivatives`): the integrator applies the polynomial.
    capabilities: CoSimulationCapabilities {
        can_interpolate_inputs: true,
        // Also a Model Exchange FMU: the host integrates the same equations of motion.
        model_exchange: Some(ModelExchangeDef { states: &STATES }),
        ..fmu_model::CAPABILITIES
    },
};

/// The highest input derivative order the plant takes (a quadratic over the step).
pub const MAX_INPUT_DERIVATIVE_ORDER: i32 = 2;

/// The plant as the export layer sees it.
#[derive(Clone, Debug)]
pub struct TwoLinkArm {
    arm: ArmParameters,
    disturbance: Disturbance,
    initial: ArmState,
    tau: Vector2<f64>,
    tau_external: Vector2<f64>,
    /// The first and second time derivatives of `tau` at the current communication point
    /// (zero unless the host set them since it last set the torque).
    tau_derivatives: [Vector2<f64>; 2],
    /// The same for `tau_external`.
    tau_external_derivatives: [Vector2<f64>; 2],
    state: ArmState,
    initialized: bool,
    /// The end-effector position of the state shown, once x or y has been read: computed on
    /// the first read rather than with the outputs, because forward kinematics costs two
    /// sin/cos pairs and most hosts exchange only q and dq at a step. Cleared by every call
    /// that can change what is shown.
    end_effector: Cell<Option<Vector2<f64>>>,
    /// The time the outputs were last calculated at, which the accelerations `der(dq1)` and
    /// `der(dq2)` are read at (the built-in disturbance depends on it).
    output_time: f64,
}

/// The longest communication step one `fmi2DoStep` takes, s. The integrator sub-steps at
/// `MAX_INTERNAL_STEP`, so a finite but huge step (1e300 s, found by the call fuzzer) would
/// run for ~u64::MAX sub-steps and hang the host; an hour (1.8e6 sub-steps, well under a
/// second) is far beyond any run of this arm.
pub const MAX_COMMUNICATION_STEP: f64 = 3600.0;

fn finite(name: &str, value: f64) -> Result<(), ModelError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ModelError(format!("{name} = {value} is not finite")))
    }
}

/// The names of [`TwoLinkArm::step_inputs`], as a failed step reports them.
const STEP_INPUTS: [&str; 12] = [
    "input tau1",
    "input tau2",
    "input tau_d1",
    "input tau_d2",
    "input der(tau1)",
    "input der(tau2)",
    "input der(tau_d1)",
    "input der(tau_d2)",
    "input der(tau1,2)",
    "input der(tau2,2)",
    "input der(tau_d1,2)",
    "input der(tau_d2,2)",
];

/// Whether every value is finite, as a magnitude at most f64::MAX (NaN fails the
/// comparison): the compiler turns `is_finite` into tests on each float's bits, this into
/// one vector comparison per pair, and a step checks sixteen values.
#[inline]
fn all_finite(values: &[f64]) -> bool {
    values
        .iter()
        .fold(true, |all, v| all & (v.abs() <= f64::MAX))
}

#[cold]
#[inline(never)]
fn step_too_long(h: f64) -> ModelError {
    ModelError(format!(
        "communicationStepSize = {h} s is longer than the {MAX_COMMUNICATION_STEP} s this FMU takes in one step ({} internal steps of {MAX_INTERNAL_STEP} s)",
        (MAX_COMMUNICATION_STEP / MAX_INTERNAL_STEP).round()
    ))
}

#[cold]
#[inline(never)]
fn state_not_finite(t: f64, h: f64, applied: &Vector2<f64>) -> ModelError {
    ModelError(format!(
        "the state became non-finite over [{t}, {}] with applied torque ({}, {}) N.m",
        t + h,
        applied.x,
        applied.y
    ))
}

/// The first input of a step that is not finite, named.
#[cold]
fn non_finite_input(inputs: &[f64; 12]) -> ModelError {
    STEP_INPUTS
        .iter()
        .zip(inputs)
        .find_map(|(name, &value)| finite(name, value).err())
        .unwrap_or_else(|| ModelError("an input of the step is not finite".to_string()))
}

impl TwoLinkArm {
    /// The state the outputs show: the initial-state parameters until initialization ends.
    fn shown(&self) -> &ArmState {
        if self.initialized {
            &self.state
        } else {
            &self.initial
        }
    }

    /// Every real that an FMU state must carry, by name, in the order it is serialized.
    fn persistent_reals(&mut self) -> [(&'static str, &mut f64); 28] {
        let arm = &mut self.arm;
        let [dist_a1, dist_a2] = &mut self.disturbance.amplitude.data.0[0];
        let [q1_0, q2_0] = &mut self.initial.q.data.0[0];
        let [dq1_0, dq2_0] = &mut self.initial.dq.data.0[0];
        let [tau1, tau2] = &mut self.tau.data.0[0];
        let [tau_d1, tau_d2] = &mut self.tau_external.data.0[0];
        let [d_tau, dd_tau] = &mut self.tau_derivatives;
        let [d_tau1, d_tau2] = &mut d_tau.data.0[0];
        let [dd_tau1, dd_tau2] = &mut dd_tau.data.0[0];
        let [d_ext, dd_ext] = &mut self.tau_external_derivatives;
        let [d_tau_d1, d_tau_d2] = &mut d_ext.data.0[0];
        let [dd_tau_d1, dd_tau_d2] = &mut dd_ext.data.0[0];
        let [q1, q2] = &mut self.state.q.data.0[0];
        let [dq1, dq2] = &mut self.state.dq.data.0[0];
        [
            ("m1", &mut arm.m1),
            ("m2", &mut arm.m2),
            ("l1", &mut arm.l1),
            ("l2", &mut arm.l2),
            ("g", &mut arm.g),
            ("dist_a1", dist_a1),
            ("dist_a2", dist_a2),
            ("dist_w", &mut self.disturbance.frequency),
            ("q1_0", q1_0),
            ("q2_0", q2_0),
            ("dq1_0", dq1_0),
            ("dq2_0", dq2_0),
            ("tau1", tau1),
            ("tau2", tau2),
            ("tau_d1", tau_d1),
            ("tau_d2", tau_d2),
            ("der(tau1)", d_tau1),
            ("der(tau2)", d_tau2),
            ("der(tau_d1)", d_tau_d1),
            ("der(tau_d2)", d_tau_d2),
            ("der(tau1,2)", dd_tau1),
            ("der(tau2,2)", dd_tau2),
            ("der(tau_d1,2)", dd_tau_d1),
            ("der(tau_d2,2)", dd_tau_d2),
            ("q1", q1),
            ("q2", q2),
            ("dq1", dq1),
            ("dq2", dq2),
        ]
    }

    /// The `order`-th derivative (1 or 2) of the input `r`, if `r` is an input.
    fn derivative_slot(&mut self, r: u32, order: i32) -> Option<&mut f64> {
        let i = usize::try_from(order.checked_sub(1)?).ok()?;
        let (tau, tau_external) = (
            self.tau_derivatives.get_mut(i)?,
            self.tau_external_derivatives.get_mut(i)?,
        );
        match r {
            vr::TAU1 => Some(&mut tau.x),
            vr::TAU2 => Some(&mut tau.y),
            vr::TAU_D1 => Some(&mut tau_external.x),
            vr::TAU_D2 => Some(&mut tau_external.y),
            _ => None,
        }
    }

    /// What a step applies, in the order of [`STEP_INPUTS`]: one array, so that the step
    /// checks them all in one pass and names the culprit only when one is not finite.
    fn step_inputs(&self) -> [f64; 12] {
        let [d1, d2] = self.tau_derivatives;
        let [e1, e2] = self.tau_external_derivatives;
        let (tau, ext) = (self.tau, self.tau_external);
        [
            tau.x, tau.y, ext.x, ext.y, d1.x, d1.y, e1.x, e1.y, d2.x, d2.y, e2.x, e2.y,
        ]
    }

    /// x and y of the state shown, computed at most once per state.
    #[inline]
    fn end_effector(&self) -> Vector2<f64> {
        match self.end_effector.get() {
            Some(p) => p,
            None => self.compute_end_effector(),
        }
    }

    /// Out of line, so that reading q or dq does not pay for the kinematics' registers.
    #[inline(never)]
    fn compute_end_effector(&self) -> Vector2<f64> {
        let p = forward_kinematics(&self.arm, &self.shown().q);
        self.end_effector.set(Some(p));
        p
    }

    /// `der(dq1)` or `der(dq2)` at the outputs' time: the dynamics, kept out of the
    /// inlined reads of stored values.
    #[inline(never)]
    fn acceleration(&self, r: u32) -> f64 {
        let ddq = self.derivative_at(self.output_time).ddq;
        if r == vr::DER_DQ1 {
            ddq.x
        } else {
            ddq.y
        }
    }

    /// Everything applied from outside: the torque input plus the external disturbance input
    /// (the built-in disturbance is added by the physics at the time it is evaluated at).
    fn applied_torque(&self) -> Vector2<f64> {
        self.tau + self.tau_external
    }

    /// The state derivative of the state shown at `time` with the torques held, as the
    /// integrator evaluates it at each stage.
    fn derivative_at(&self, time: f64) -> crate::integrator::StateDerivative {
        state_derivative(
            &self.arm,
            &self.disturbance,
            time,
            self.shown(),
            &self.applied_torque(),
        )
    }

    fn check_initial_state(&self) -> Result<(), ModelError> {
        finite("q1_0", self.initial.q.x)?;
        finite("q2_0", self.initial.q.y)?;
        finite("dq1_0", self.initial.dq.x)?;
        finite("dq2_0", self.initial.dq.y)
    }
}

impl Model for TwoLinkArm {
    fn table() -> &'static ModelTable {
        &TABLE
    }

    fn new() -> TwoLinkArm {
        TwoLinkArm {
            arm: ArmParameters::PAPER,
            disturbance: Disturbance::PAPER,
            initial: ArmState::PAPER_INITIAL,
            tau: Vector2::zeros(),
            tau_external: Vector2::zeros(),
            tau_derivatives: [Vector2::zeros(); 2],
            tau_external_derivatives: [Vector2::zeros(); 2],
            state: ArmState::PAPER_INITIAL,
            initialized: false,
            end_effector: Cell::new(None),
            output_time: 0.0,
        }
    }

    // Inline into the export layer's per-value loop: a call per value through the
    // library's GOT cost more than the read itself. What is computed (x, y, the
    // derivatives) stays out of line.
    #[inline]
    fn get_real(&self, r: u32) -> f64 {
        let s = self.shown();
        match r {
            vr::TAU1 => self.tau.x,
            vr::TAU2 => self.tau.y,
            vr::TAU_D1 => self.tau_external.x,
            vr::TAU_D2 => self.tau_external.y,
            vr::Q1 => s.q.x,
            vr::Q2 => s.q.y,
            vr::DQ1 => s.dq.x,
            vr::DQ2 => s.dq.y,
            vr::X => self.end_effector().x,
            vr::Y => self.end_effector().y,
            vr::M1 => self.arm.m1,
            vr::M2 => self.arm.m2,
            vr::L1 => self.arm.l1,
            vr::L2 => self.arm.l2,
            vr::G => self.arm.g,
            vr::Q1_0 => self.initial.q.x,
            vr::Q2_0 => self.initial.q.y,
            vr::DQ1_0 => self.initial.dq.x,
            vr::DQ2_0 => self.initial.dq.y,
            vr::DIST_A1 => self.disturbance.amplitude.x,
            vr::DIST_A2 => self.disturbance.amplitude.y,
            vr::DIST_W => self.disturbance.frequency,
            vr::DER_Q1 => s.dq.x,
            vr::DER_Q2 => s.dq.y,
            vr::DER_DQ1 | vr::DER_DQ2 => self.acceleration(r),
            _ => f64::NAN,
        }
    }

    #[inline]
    fn set_real(&mut self, r: u32, value: f64) {
        self.end_effector.set(None);
        // A torque set anew is held over the step unless its derivatives are set after it:
        // derivatives left over from an earlier step would not belong to the new value.
        for order in 1..=MAX_INPUT_DERIVATIVE_ORDER {
            if let Some(slot) = self.derivative_slot(r, order) {
                *slot = 0.0;
            }
        }
        let slot = match r {
            vr::TAU1 => &mut self.tau.x,
            vr::TAU2 => &mut self.tau.y,
            vr::TAU_D1 => &mut self.tau_external.x,
            vr::TAU_D2 => &mut self.tau_external.y,
            vr::M1 => &mut self.arm.m1,
            vr::M2 => &mut self.arm.m2,
            vr::L1 => &mut self.arm.l1,
            vr::L2 => &mut self.arm.l2,
            vr::G => &mut self.arm.g,
            vr::Q1_0 => &mut self.initial.q.x,
            vr::Q2_0 => &mut self.initial.q.y,
            vr::DQ1_0 => &mut self.initial.dq.x,
            vr::DQ2_0 => &mut self.initial.dq.y,
            vr::DIST_A1 => &mut self.disturbance.amplitude.x,
            vr::DIST_A2 => &mut self.disturbance.amplitude.y,
            vr::DIST_W => &mut self.disturbance.frequency,
            // The export layer lets only inputs and parameters through.
            _ => return,
        };
        *slot = value;
    }

    fn max_input_derivative_order() -> i32 {
        MAX_INPUT_DERIVATIVE_ORDER
    }

    fn set_real_input_derivative(&mut self, r: u32, order: i32, value: f64) {
        if let Some(slot) = self.derivative_slot(r, order) {
            *slot = value;
        }
    }

    /// Outputs read in initialization mode come from the initial-state parameters and, for
    /// x and y, the lengths: refuse to hand out NaN for a non-finite one.
    // Inline: the export layer calls it once per step, and it does next to nothing.
    #[inline]
    fn calculate_outputs(&mut self, time: f64, phase: Phase) -> Result<(), ModelError> {
        self.output_time = time;
        // Not initialized yet means the outputs show the initial-state parameters, in
        // whatever state the instance is: also in the error state after a failure in
        // initialization mode, where a host reads them post mortem (the call fuzzer read
        // x = NaN there with fmi2OK after q1_0 = NaN).
        if phase == Phase::Initialization || !self.initialized {
            self.check_initial_state()?;
            finite("l1", self.arm.l1)?;
            finite("l2", self.arm.l2)?;
        }
        self.end_effector.set(None);
        Ok(())
    }

    fn exit_initialization_mode(&mut self, _start_time: f64) -> Result<(), ModelError> {
        self.arm.validate()?;
        self.check_initial_state()?;
        finite("dist_a1", self.disturbance.amplitude.x)?;
        finite("dist_a2", self.disturbance.amplitude.y)?;
        finite("dist_w", self.disturbance.frequency)?;
        self.state = self.initial;
        self.initialized = true;
        self.end_effector.set(None);
        Ok(())
    }

    // Inline into the export layer's fmi2DoStep, its failures out of line: the call and
    // the passing of its result cost a dozen instructions a step.
    #[inline]
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), ModelError> {
        if h > MAX_COMMUNICATION_STEP {
            return Err(step_too_long(h));
        }
        let inputs = self.step_inputs();
        if !all_finite(&inputs) {
            return Err(non_finite_input(&inputs));
        }
        let applied = self.tau + self.tau_external;
        let held = inputs[4..].iter().all(|&d| d == 0.0);
        let next = if held {
            // Bit for bit the step without interpolation.
            advance(&self.arm, &self.disturbance, &self.state, t, h, &applied)
        } else {
            let [rate, curvature] =
                [0, 1].map(|i| self.tau_derivatives[i] + self.tau_external_derivatives[i]);
            let poly = TorquePolynomial {
                value: applied,
                rate,
                curvature,
            };
            advance_interpolated(&self.arm, &self.disturbance, &self.state, t, h, &poly)
        };
        if !all_finite(&[next.q.x, next.q.y, next.dq.x, next.dq.y]) {
            // Keep the last good state so that a post-mortem read shows where it failed.
            return Err(state_not_finite(t, h, &applied));
        }
        self.state = next;
        self.end_effector.set(None);
        Ok(())
    }

    fn save(&self, out: &mut StateWriter) {
        let mut copy = self.clone();
        for (name, value) in copy.persistent_reals() {
            out.real(name, *value);
        }
        out.boolean("initialized", self.initialized);
    }

    fn restore(&mut self, r: &mut StateReader) -> Result<(), StateError> {
        // First: a restore that fails half-way has already overwritten some of the state.
        self.end_effector.set(None);
        for (name, slot) in self.persistent_reals() {
            *slot = r.real(name)?;
        }
        self.initialized = r.boolean("initialized")?;
        Ok(())
    }

    fn continuous_states(&self, out: &mut [f64]) {
        let s = self.shown();
        for (o, v) in out.iter_mut().zip([s.q.x, s.q.y, s.dq.x, s.dq.y]) {
            *o = v;
        }
    }

    fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), ModelError> {
        let [q1, q2, dq1, dq2] = match x {
            &[a, b, c, d] => [a, b, c, d],
            _ => {
                return Err(ModelError(format!(
                    "{} continuous states given, the arm has 4",
                    x.len()
                )))
            }
        };
        // The solver sets the states at every right-hand side: the message is only made for
        // a state that is not finite.
        for (name, value) in [("q1", q1), ("q2", q2), ("dq1", dq1), ("dq2", dq2)] {
            if !value.is_finite() {
                return finite(&format!("state {name}"), value);
            }
        }
        self.state = ArmState {
            q: Vector2::new(q1, q2),
            dq: Vector2::new(dq1, dq2),
        };
        self.end_effector.set(None);
        Ok(())
    }

    /// Exactly the right-hand side the Runge-Kutta stages of `do_step` evaluate with held
    /// torques: the same function, the same arguments.
    fn continuous_state_derivatives(&self, time: f64, out: &mut [f64]) -> Result<(), ModelError> {
        self.arm.validate()?;
        finite("time", time)?;
        let inputs = self.step_inputs();
        if !all_finite(&inputs[..4]) {
            return Err(non_finite_input(&inputs));
        }
        let d = self.derivative_at(time);
        let values = [d.dq.x, d.dq.y, d.ddq.x, d.ddq.y];
        if !all_finite(&values) {
            return Err(ModelError(format!(
                "the state derivative at t = {time} is not finite (state {:?}, applied torque {:?})",
                self.shown(),
                self.applied_torque()
            )));
        }
        for (o, v) in out.iter_mut().zip(values) {
            *o = v;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn initialized() -> TwoLinkArm {
        let mut arm = TwoLinkArm::new();
        arm.exit_initialization_mode(0.0).unwrap();
        arm
    }

    fn bits(arm: &TwoLinkArm) -> [u64; 4] {
        [vr::Q1, vr::Q2, vr::DQ1, vr::DQ2].map(|r| arm.get_real(r).to_bits())
    }

    #[test]
    fn the_capability_matches_the_derivatives_taken() {
        assert!(TABLE.capabilities.can_interpolate_inputs);
        assert_eq!(TwoLinkArm::max_input_derivative_order(), 2);
    }

    #[test]
    fn input_derivatives_reach_the_integrator() {
        // tau1 = 3 + 40 s + 25 s^2 (der 40, der2 50) and tau_d2 = -1 - 7 s over one 10 ms
        // step: bit for bit the interpolated advance of the summed polynomial.
        let mut arm = initialized();
        arm.set_real(vr::TAU1, 3.0);
        arm.set_real(vr::TAU_D2, -1.0);
        arm.set_real_input_derivative(vr::TAU1, 1, 40.0);
        arm.set_real_input_derivative(vr::TAU1, 2, 50.0);
        arm.set_real_input_derivative(vr::TAU_D2, 1, -7.0);
        arm.do_step(0.2, 0.01).unwrap();
        let poly = TorquePolynomial {
            value: Vector2::new(3.0, -1.0),
            rate: Vector2::new(40.0, -7.0),
            curvature: Vector2::new(50.0, 0.0),
        };
        let want = advance_interpolated(
            &ArmParameters::PAPER,
            &Disturbance::PAPER,
            &ArmState::PAPER_INITIAL,
            0.2,
            0.01,
            &poly,
        );
        assert_eq!(arm.get_real(vr::Q1).to_bits(), want.q.x.to_bits());
        assert_eq!(arm.get_real(vr::DQ2).to_bits(), want.dq.y.to_bits());
        // And it differs from holding the torque.
        let held = advance(
            &ArmParameters::PAPER,
            &Disturbance::PAPER,
            &ArmState::PAPER_INITIAL,
            0.2,
            0.01,
            &poly.value,
        );
        assert_ne!(held.dq.x, want.dq.x);
    }

    #[test]
    fn setting_a_torque_drops_its_derivatives_and_zero_ones_hold() {
        let mut plain = initialized();
        let mut reset = initialized();
        let mut zero = initialized();
        for (k, arm) in [&mut plain, &mut reset, &mut zero].into_iter().enumerate() {
            if k == 1 {
                arm.set_real_input_derivative(vr::TAU1, 1, 40.0);
                arm.set_real_input_derivative(vr::TAU2, 2, 9.0);
            }
            arm.set_real(vr::TAU1, 3.0);
            arm.set_real(vr::TAU2, 2.0);
            if k == 2 {
                arm.set_real_input_derivative(vr::TAU1, 1, 0.0);
                arm.set_real_input_derivative(vr::TAU2, 2, 0.0);
            }
            arm.do_step(0.0, 0.01).unwrap();
        }
        assert_eq!(bits(&plain), bits(&reset));
        assert_eq!(bits(&plain), bits(&zero));
    }

    #[test]
    fn input_derivatives_are_part_of_the_fmu_state() {
        let mut arm = initialized();
        arm.set_real(vr::TAU2, 1.0);
        arm.set_real_input_derivative(vr::TAU2, 1, 30.0);
        arm.set_real_input_derivative(vr::TAU_D1, 2, -20.0);
        let mut out = StateWriter::new();
        arm.save(&mut out);
        let saved = out.finish("TwoLinkArm", "guid");
        let mut copy = TwoLinkArm::new();
        let mut reader = StateReader::open(&saved, "TwoLinkArm", "guid").unwrap();
        copy.restore(&mut reader).unwrap();
        reader.finish().unwrap();
        arm.do_step(0.0, 0.01).unwrap();
        copy.do_step(0.0, 0.01).unwrap();
        assert_eq!(bits(&arm), bits(&copy));
    }

    #[test]
    fn a_non_finite_derivative_fails_the_step_by_name() {
        let mut arm = initialized();
        arm.set_real_input_derivative(vr::TAU_D1, 2, f64::NAN);
        let err = arm.do_step(0.0, 0.01).unwrap_err();
        assert!(err.0.contains("der(tau_d1,2)"), "{}", err.0);
        // The first of several is the one named.
        arm.set_real(vr::TAU2, f64::INFINITY);
        let err = arm.do_step(0.0, 0.01).unwrap_err();
        assert_eq!(err.0, "input tau2 = inf is not finite");
    }

    #[test]
    fn model_exchange_uses_the_integrators_right_hand_side() {
        let mut arm = initialized();
        arm.set_real(vr::TAU1, 30.0);
        arm.set_real(vr::TAU_D2, -4.0);
        let x = [0.2, -1.0, 2.0, -3.0];
        arm.set_continuous_states(&x).unwrap();
        let mut read = [0.0; 4];
        arm.continuous_states(&mut read);
        assert_eq!(read, x);
        let mut d = [0.0; 4];
        arm.continuous_state_derivatives(2.5, &mut d).unwrap();
        let state = ArmState {
            q: Vector2::new(x[0], x[1]),
            dq: Vector2::new(x[2], x[3]),
        };
        let want = state_derivative(
            &ArmParameters::PAPER,
            &Disturbance::PAPER,
            2.5,
            &state,
            &Vector2::new(30.0, -4.0),
        );
        let want = [want.dq.x, want.dq.y, want.ddq.x, want.ddq.y];
        assert_eq!(d.map(f64::to_bits), want.map(f64::to_bits));
        // The derivative variables read the same at the outputs' time.
        arm.calculate_outputs(2.5, Phase::Simulation).unwrap();
        let vars = [vr::DER_Q1, vr::DER_Q2, vr::DER_DQ1, vr::DER_DQ2].map(|r| arm.get_real(r));
        assert_eq!(vars.map(f64::to_bits), want.map(f64::to_bits));
        // A non-finite state is refused by name and leaves the states as they were.
        let err = arm
            .set_continuous_states(&[0.0, 0.0, f64::INFINITY, 0.0])
            .unwrap_err();
        assert_eq!(err.0, "state dq1 = inf is not finite");
        arm.continuous_states(&mut read);
        assert_eq!(read, x);
        // A non-finite torque fails the derivatives instead of handing out NaN.
        arm.set_real(vr::TAU2, f64::NAN);
        let err = arm.continuous_state_derivatives(2.5, &mut d).unwrap_err();
        assert_eq!(err.0, "input tau2 = NaN is not finite");
    }

    #[test]
    fn x_and_y_follow_the_state_shown() {
        let tip = |arm: &TwoLinkArm| [vr::X, vr::Y].map(|r| arm.get_real(r).to_bits());
        let of = |arm: &TwoLinkArm, q: Vector2<f64>| {
            let p = forward_kinematics(&arm.arm, &q);
            [p.x.to_bits(), p.y.to_bits()]
        };
        let mut arm = TwoLinkArm::new();
        arm.calculate_outputs(0.0, Phase::Initialization).unwrap();
        assert_eq!(tip(&arm), of(&arm, X0.q));
        // A parameter set after a read moves the tip shown.
        arm.set_real(vr::Q1_0, 0.1);
        assert_eq!(tip(&arm), of(&arm, Vector2::new(0.1, X0.q.y)));
        arm.exit_initialization_mode(0.0).unwrap();
        arm.set_real(vr::TAU1, 3.0);
        arm.do_step(0.0, 0.01).unwrap();
        let q = Vector2::new(arm.get_real(vr::Q1), arm.get_real(vr::Q2));
        assert_eq!(tip(&arm), of(&arm, q));
        // A restored state shows its own tip, not the one last read.
        let mut out = StateWriter::new();
        TwoLinkArm::new().save(&mut out);
        let saved = out.finish("TwoLinkArm", "guid");
        let mut reader = StateReader::open(&saved, "TwoLinkArm", "guid").unwrap();
        arm.restore(&mut reader).unwrap();
        assert_eq!(tip(&arm), of(&arm, X0.q));
    }
}
