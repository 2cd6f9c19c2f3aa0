//! `BacksteppingSMC` as an FMI model: the variable table (docs/semantics.md, "The variables") and
//! the mapping of value references to the sampled controller. No control law here beyond calling
//! it; no C here at all.
//!
//! Discrete-time semantics (docs/paper-errata.md, E19): the outputs at a communication point are
//! the law evaluated on the inputs set at that point and the estimate held since the last step;
//! `fmi2DoStep(t, h)` advances the estimate by forward Euler from those same inputs.

use fmu_model::{Model, ModelError, Phase, StateError, StateReader, StateWriter};
use model_description::table::{ModelTable, UnitDef, VariableDef};
use nalgebra::{Matrix2, Vector2};

use crate::laws::{ControlOutput, Measurement};
use crate::params::{ControllerParameters, ParameterValue};
use crate::sampled::Controller;

/// Value references. Parameters are numbered `PARAMETER_BASE + i` where `i` is the
/// parameter's index in [`ControllerParameters::NAMES`] (Real and Integer alike, so one
/// number names one variable whatever its type).
pub mod vr {
    pub const Q1: u32 = 0;
    pub const Q2: u32 = 1;
    pub const DQ1: u32 = 2;
    pub const DQ2: u32 = 3;
    pub const TAU1: u32 = 10;
    pub const TAU2: u32 = 11;
    pub const QD1: u32 = 12;
    pub const QD2: u32 = 13;
    pub const ERR1: u32 = 14;
    pub const ERR2: u32 = 15;
    pub const S1: u32 = 16;
    pub const S2: u32 = 17;
    pub const TAU_D_HAT1: u32 = 18;
    pub const TAU_D_HAT2: u32 = 19;
    pub const PARAMETER_BASE: u32 = 100;
}

/// The inputs every direct-feedthrough output depends on.
const ALL_INPUTS: &[u32] = &[vr::Q1, vr::Q2, vr::DQ1, vr::DQ2];

const fn input(
    name: &'static str,
    value_reference: u32,
    unit: &'static str,
    description: &'static str,
) -> VariableDef {
    VariableDef::real_input(name, value_reference, Some(unit), 0.0, description)
}

const fn output(
    name: &'static str,
    value_reference: u32,
    unit: Option<&'static str>,
    depends_on: &'static [u32],
    description: &'static str,
) -> VariableDef {
    VariableDef::real_output(name, value_reference, unit, depends_on, description)
}

/// Parameters are numbered by their place in [`ControllerParameters::NAMES`].
const fn real(
    name: &'static str,
    index: u32,
    unit: Option<&'static str>,
    start: f64,
    description: &'static str,
) -> VariableDef {
    VariableDef::real_parameter(name, vr::PARAMETER_BASE + index, unit, start, description)
}

const fn integer(
    name: &'static str,
    index: u32,
    start: i32,
    min: Option<i32>,
    max: Option<i32>,
    description: &'static str,
) -> VariableDef {
    VariableDef::integer_parameter(
        name,
        vr::PARAMETER_BASE + index,
        start,
        min,
        max,
        description,
    )
}

const D: ControllerParameters = ControllerParameters::DEFAULT;
const RAD: Option<&str> = Some("rad");
const RAD_S: Option<&str> = Some("rad/s");
const RAD_S2: Option<&str> = Some("rad/s2");
const PER_S: Option<&str> = Some("1/s");
const SECOND: Option<&str> = Some("s");

static VARIABLES: [VariableDef; 52] = [
    input("q1", vr::Q1, "rad", "Measured angle of joint 1"),
    input("q2", vr::Q2, "rad", "Measured angle of joint 2"),
    input("dq1", vr::DQ1, "rad/s", "Measured velocity of joint 1"),
    input("dq2", vr::DQ2, "rad/s", "Measured velocity of joint 2"),
    output(
        "tau1",
        vr::TAU1,
        Some("N.m"),
        ALL_INPUTS,
        "Commanded torque on joint 1",
    ),
    output(
        "tau2",
        vr::TAU2,
        Some("N.m"),
        ALL_INPUTS,
        "Commanded torque on joint 2",
    ),
    output(
        "qd1",
        vr::QD1,
        RAD,
        &[],
        "Desired angle of joint 1 (quintic, eq. 13)",
    ),
    output(
        "qd2",
        vr::QD2,
        RAD,
        &[],
        "Desired angle of joint 2 (quintic, eq. 13)",
    ),
    output(
        "err1",
        vr::ERR1,
        RAD,
        ALL_INPUTS,
        "Tracking error q1 - qd1 (eq. 19)",
    ),
    output(
        "err2",
        vr::ERR2,
        RAD,
        ALL_INPUTS,
        "Tracking error q2 - qd2 (eq. 19)",
    ),
    output(
        "s1",
        vr::S1,
        None,
        ALL_INPUTS,
        "Sliding variable of joint 1",
    ),
    output(
        "s2",
        vr::S2,
        None,
        ALL_INPUTS,
        "Sliding variable of joint 2",
    ),
    output(
        "tau_d_hat1",
        vr::TAU_D_HAT1,
        Some("N.m"),
        &[],
        "Adaptive estimate of the disturbance on joint 1 (the paper's F(1))",
    ),
    output(
        "tau_d_hat2",
        vr::TAU_D_HAT2,
        Some("N.m"),
        &[],
        "Adaptive estimate of the disturbance on joint 2 (the paper's F(2))",
    ),
    integer(
        "variant",
        0,
        D.variant,
        Some(1),
        Some(4),
        "1 classic SMC (Fig. 4), 2 backstepping SMC with linear surface (Fig. 5), 3 with fast terminal surface and dual power reaching law (Fig. 6), 4 variant 3 with the lower torque limit on link 1 (Fig. 7)",
    ),
    real("k1", 1, PER_S, D.k1, "Virtual-control gain k1 (eq. 21)"),
    real("k2", 2, PER_S, D.k2, "Exponential reaching gain k2 (eqs. 25, 40)"),
    real("c1", 3, PER_S, D.c1, "Surface gain c of joint 1 (eqs. 24, 41)"),
    real("c2", 4, PER_S, D.c2, "Surface gain c of joint 2 (eqs. 24, 41)"),
    real("d1", 5, None, D.d1, "Terminal surface gain d of joint 1 (eq. 41)"),
    real("d2", 6, None, D.d2, "Terminal surface gain d of joint 2 (eq. 41)"),
    real(
        "eps",
        7,
        None,
        D.eps,
        "Reaching gain epsilon (eq. 25; the sign gain of variant 1)",
    ),
    real("eps1", 8, None, D.eps1, "Dual power reaching gain epsilon1 (eq. 40)"),
    real("eps2", 9, None, D.eps2, "Dual power reaching gain epsilon2 (eq. 40)"),
    real("a", 10, None, D.a, "Reaching law exponent a (eqs. 25, 40; > 1 for eq. 40)"),
    real("b", 11, None, D.b, "Dual power reaching exponent b, 0 < b < 1 (eq. 40)"),
    integer(
        "m",
        12,
        D.m,
        Some(1),
        None,
        "Terminal exponent numerator: p = m/n, m and n odd, m < n < 2m (eq. 41, docs/paper-errata.md, E11)",
    ),
    integer(
        "n",
        13,
        D.n,
        Some(1),
        None,
        "Terminal exponent denominator: p = m/n (eq. 41, docs/paper-errata.md, E11)",
    ),
    real(
        "lambda",
        14,
        None,
        D.lambda,
        "Adaptation gain: d tau_d_hat/dt = lambda M^-1 s (docs/paper-errata.md, E8); 0 turns it off",
    ),
    real(
        "delta",
        15,
        RAD,
        D.delta,
        "Floor on |e1| in the factor |e1|^(p-1) of the terminal torque (docs/paper-errata.md, E12)",
    ),
    real(
        "tau1_min",
        16,
        Some("N.m"),
        D.tau1_min,
        "Lower limit on tau1 of variant 4 (docs/paper-errata.md, E13)",
    ),
    real(
        "limit_duration",
        17,
        SECOND,
        D.limit_duration,
        "The limit of variant 4 applies at communication points t < limit_duration",
    ),
    real("m1", 18, Some("kg"), D.m1, "Nominal mass of link 1"),
    real("m2", 19, Some("kg"), D.m2, "Nominal mass of link 2"),
    real("l1", 20, Some("m"), D.l1, "Nominal length of link 1"),
    real("l2", 21, Some("m"), D.l2, "Nominal length of link 2"),
    real("g", 22, Some("m/s2"), D.g, "Nominal gravitational acceleration"),
    real("qd1_start", 23, RAD, D.qd1_start, "Start angle of joint 1"),
    real("qd1_end", 24, RAD, D.qd1_end, "Final angle of joint 1"),
    real("qd2_start", 25, RAD, D.qd2_start, "Start angle of joint 2"),
    real("qd2_end", 26, RAD, D.qd2_end, "Final angle of joint 2"),
    real("dqd1_start", 27, RAD_S, D.dqd1_start, "Start velocity of joint 1"),
    real("dqd1_end", 28, RAD_S, D.dqd1_end, "Final velocity of joint 1"),
    real("dqd2_start", 29, RAD_S, D.dqd2_start, "Start velocity of joint 2"),
    real("dqd2_end", 30, RAD_S, D.dqd2_end, "Final velocity of joint 2"),
    real(
        "ddqd1_start",
        31,
        RAD_S2,
        D.ddqd1_start,
        "Start acceleration of joint 1",
    ),
    real(
        "ddqd1_end",
        32,
        RAD_S2,
        D.ddqd1_end,
        "Final acceleration of joint 1",
    ),
    real(
        "ddqd2_start",
        33,
        RAD_S2,
        D.ddqd2_start,
        "Start acceleration of joint 2",
    ),
    real(
        "ddqd2_end",
        34,
        RAD_S2,
        D.ddqd2_end,
        "Final acceleration of joint 2",
    ),
    real(
        "t_start",
        35,
        SECOND,
        D.t_start,
        "Start time of the trajectory (the reference rests at the start point before it)",
    ),
    real(
        "t_end",
        36,
        SECOND,
        D.t_end,
        "Final time of the trajectory (the reference rests at the end point after it)",
    ),
    integer(
        "anti_windup",
        37,
        D.anti_windup,
        Some(0),
        Some(1),
        "1: the estimate is not advanced while the limit of variant 4 raises tau1 (not in the paper); 0: off",
    ),
];

const fn unit(name: &'static str, kg: i32, m: i32, s: i32, rad: i32) -> UnitDef {
    UnitDef {
        name,
        kg,
        m,
        s,
        rad,
    }
}

static UNITS: [UnitDef; 9] = [
    unit("N.m", 1, 2, -2, 0),
    unit("rad", 0, 0, 0, 1),
    unit("rad/s", 0, 0, -1, 1),
    unit("rad/s2", 0, 0, -2, 1),
    unit("1/s", 0, 0, -1, 0),
    unit("s", 0, 0, 1, 0),
    unit("kg", 1, 0, 0, 0),
    unit("m", 0, 1, 0, 0),
    unit("m/s2", 0, 1, -2, 0),
];

pub static TABLE: ModelTable = ModelTable {
    model_name: "BacksteppingSMC",
    model_identifier: "BacksteppingSMC",
    description: "Backstepping sliding-mode controller of a two-link arm (Zhang, Liu and Wu), four variants, with a quintic reference trajectory",
    version: env!("CARGO_PKG_VERSION"),
    variables: &VARIABLES,
    units: &UNITS,
    log_categories: &fmu_model::LOG_CATEGORIES,
    default_experiment: plant_fmu::fmu::PAPER_EXPERIMENT,
    capabilities: fmu_model::CAPABILITIES,
};

/// The controller as the export layer sees it.
#[derive(Clone, Debug)]
pub struct BacksteppingSmc {
    params: ControllerParameters,
    inputs: Measurement,
    /// The instance's time: the start time after initialization, then `t + h` after each
    /// step. Zero during initialization mode (see `calculate_outputs`).
    time: f64,
    /// Built from `params` when initialization ends; holds the estimate.
    controller: Option<Controller>,
    /// The outputs last calculated, with the reference angle they were computed for.
    out: ControlOutput,
    qd: Vector2<f64>,
    /// The time and inputs `out` was computed for, while the estimate is still the one it
    /// was computed with (cleared by every step).
    outputs_for: Option<(f64, Measurement)>,
}

fn parameter_name(r: u32) -> Option<&'static str> {
    let index = r.checked_sub(vr::PARAMETER_BASE)?;
    ControllerParameters::NAMES.get(index as usize).copied()
}

impl BacksteppingSmc {
    /// The first input that is not finite, named.
    #[cold]
    fn non_finite_input(&self) -> ModelError {
        INPUT_NAMES
            .iter()
            .map(|&(name, r)| (name, self.get_real(r)))
            .find(|(_, value)| !value.is_finite())
            .map_or_else(
                || ModelError("an input is not finite".to_string()),
                |(name, value)| ModelError(format!("input {name} = {value} is not finite")),
            )
    }

    #[inline(never)]
    fn parameter_real(&self, r: u32) -> f64 {
        match parameter_name(r).and_then(|name| self.params.get(name)) {
            Some(ParameterValue::Real(x)) => x,
            Some(ParameterValue::Integer(i)) => f64::from(i),
            None => f64::NAN,
        }
    }

    #[inline(never)]
    fn set_parameter_real(&mut self, r: u32, value: f64) {
        if let Some(name) = parameter_name(r) {
            // The export layer passes only Real parameters here, which `set` always accepts.
            let _accepted = self.params.set(name, ParameterValue::Real(value));
            self.outputs_for = None;
        }
    }

    #[inline]
    fn input_slot(&mut self, r: u32) -> Option<&mut f64> {
        Some(match r {
            vr::Q1 => &mut self.inputs.q.x,
            vr::Q2 => &mut self.inputs.q.y,
            vr::DQ1 => &mut self.inputs.dq.x,
            vr::DQ2 => &mut self.inputs.dq.y,
            _ => return None,
        })
    }
}

const INPUT_NAMES: [(&str, u32); 4] = [
    ("q1", vr::Q1),
    ("q2", vr::Q2),
    ("dq1", vr::DQ1),
    ("dq2", vr::DQ2),
];

/// The law for `params`, or the parameter check's verdict in the user's terms. Hosts meet
/// it at whichever call first needs the law: `fmi2GetReal` in initialization mode when
/// they propagate initial values (as `cosim` does), else `fmi2ExitInitializationMode`;
/// the message says the same either way.
fn checked(params: ControllerParameters) -> Result<Controller, ModelError> {
    Controller::new(params)
        .map_err(|e| ModelError(format!("the parameter check rejected the parameters: {e}")))
}

impl Model for BacksteppingSmc {
    fn table() -> &'static ModelTable {
        &TABLE
    }

    fn new() -> BacksteppingSmc {
        let zero = Vector2::zeros();
        BacksteppingSmc {
            params: ControllerParameters::DEFAULT,
            inputs: Measurement { q: zero, dq: zero },
            time: 0.0,
            controller: None,
            out: ControlOutput {
                tau: zero,
                err: zero,
                derr: zero,
                s: zero,
                tau_d_hat: zero,
                limited: false,
                mass: Matrix2::zeros(),
            },
            qd: zero,
            outputs_for: None,
        }
    }

    // Inline into the export layer's per-value loop (see the arm's); the parameters'
    // lookup by name stays out of line.
    #[inline]
    fn get_real(&self, r: u32) -> f64 {
        match r {
            vr::Q1 => self.inputs.q.x,
            vr::Q2 => self.inputs.q.y,
            vr::DQ1 => self.inputs.dq.x,
            vr::DQ2 => self.inputs.dq.y,
            vr::TAU1 => self.out.tau.x,
            vr::TAU2 => self.out.tau.y,
            vr::QD1 => self.qd.x,
            vr::QD2 => self.qd.y,
            vr::ERR1 => self.out.err.x,
            vr::ERR2 => self.out.err.y,
            vr::S1 => self.out.s.x,
            vr::S2 => self.out.s.y,
            vr::TAU_D_HAT1 => self.out.tau_d_hat.x,
            vr::TAU_D_HAT2 => self.out.tau_d_hat.y,
            _ => self.parameter_real(r),
        }
    }

    #[inline]
    fn set_real(&mut self, r: u32, value: f64) {
        if let Some(slot) = self.input_slot(r) {
            *slot = value;
        } else {
            self.set_parameter_real(r, value);
        }
    }

    fn get_integer(&self, r: u32) -> i32 {
        match parameter_name(r).and_then(|name| self.params.get(name)) {
            Some(ParameterValue::Integer(i)) => i,
            _ => 0,
        }
    }

    fn set_integer(&mut self, r: u32, value: i32) {
        if let Some(name) = parameter_name(r) {
            // Only the Integer parameters reach here; `set` accepts any i32 for them and
            // `validate` judges the value when initialization ends.
            let _accepted = self.params.set(name, ParameterValue::Integer(value));
            self.outputs_for = None;
        }
    }

    /// The law on the current inputs at the instance's time. In initialization mode the
    /// parameters are validated first (a host propagating initial values needs the torque
    /// of the parameter set it has configured); the estimate is zero there.
    ///
    /// `time` is the export layer's: the start time in initialization mode, then the
    /// communication point the host stepped to.
    fn calculate_outputs(&mut self, time: f64, phase: Phase) -> Result<(), ModelError> {
        self.time = time;
        let x = self.inputs;
        if ![x.q.x, x.q.y, x.dq.x, x.dq.y].iter().all(|v| v.is_finite()) {
            return Err(self.non_finite_input());
        }
        // The law is borrowed where it lives, not moved out and back: it carries every
        // parameter and the trajectory, a copy of over 500 bytes each way.
        let reference = match (phase, &self.controller) {
            (Phase::Simulation, Some(controller)) => {
                controller.output_with_reference_into(time, &x, &mut self.out)?
            }
            _ => checked(self.params)?.output_with_reference_into(time, &x, &mut self.out)?,
        };
        self.qd = reference.qd;
        self.outputs_for = Some((time, x));
        Ok(())
    }

    fn exit_initialization_mode(&mut self, start_time: f64) -> Result<(), ModelError> {
        self.controller = Some(checked(self.params)?);
        self.outputs_for = None;
        self.time = start_time;
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64) -> Result<(), ModelError> {
        let controller = self
            .controller
            .as_mut()
            .ok_or_else(|| ModelError("a step before initialization".to_string()))?;
        // The law at exactly this time and these inputs, with the estimate unchanged since,
        // gave the outputs the host read: reuse its s rather than evaluate the law again.
        match self.outputs_for {
            Some((time, inputs)) if time == t && inputs == self.inputs => {
                controller.step_with_output(t, h, &self.inputs, &self.out)?
            }
            _ => controller.step(t, h, &self.inputs)?,
        }
        self.outputs_for = None;
        self.time = t + h;
        Ok(())
    }

    fn save(&self, out: &mut StateWriter) {
        for name in ControllerParameters::NAMES {
            match self.params.get(name) {
                Some(ParameterValue::Real(x)) => out.real(name, x),
                Some(ParameterValue::Integer(i)) => out.integer(name, i),
                None => {}
            }
        }
        for (name, r) in INPUT_NAMES {
            out.real(name, self.get_real(r));
        }
        out.real("time", self.time);
        let estimate = self
            .controller
            .as_ref()
            .map_or(Vector2::zeros(), |c| c.estimate());
        out.boolean("initialized", self.controller.is_some());
        out.real("tau_d_hat1", estimate.x);
        out.real("tau_d_hat2", estimate.y);
    }

    fn restore(&mut self, input: &mut StateReader) -> Result<(), StateError> {
        let mut params = ControllerParameters::DEFAULT;
        for name in ControllerParameters::NAMES {
            let value = match params.get(name) {
                Some(ParameterValue::Integer(_)) => ParameterValue::Integer(input.integer(name)?),
                _ => ParameterValue::Real(input.real(name)?),
            };
            params
                .set(name, value)
                .map_err(|e| StateError(e.to_string()))?;
        }
        let mut inputs = self.inputs;
        inputs.q.x = input.real("q1")?;
        inputs.q.y = input.real("q2")?;
        inputs.dq.x = input.real("dq1")?;
        inputs.dq.y = input.real("dq2")?;
        let time = input.real("time")?;
        let initialized = input.boolean("initialized")?;
        let estimate = Vector2::new(input.real("tau_d_hat1")?, input.real("tau_d_hat2")?);
        let controller = if initialized {
            let mut c = Controller::new(params).map_err(|e| {
                StateError(format!(
                    "serialized FMU state holds invalid parameters: {e}"
                ))
            })?;
            c.set_estimate(estimate);
            Some(c)
        } else {
            None
        };
        // Commit only once everything has been read.
        self.params = params;
        self.inputs = inputs;
        self.time = time;
        self.controller = controller;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use model_description::table::{Causality, VariableType};
    use model_description::ModelDescription;

    #[test]
    fn table_generates_a_valid_description() {
        let xml = ModelDescription::from_table(&TABLE)
            .unwrap()
            .to_xml()
            .unwrap();
        let read = ModelDescription::from_xml(&xml).unwrap();
        read.validate().unwrap();
        assert!(xml.contains("modelIdentifier=\"BacksteppingSMC\""));
    }

    #[test]
    fn parameters_in_the_table_are_the_parameter_names_in_order() {
        let params: Vec<&VariableDef> = TABLE
            .variables
            .iter()
            .filter(|v| v.causality == Causality::Parameter)
            .collect();
        assert_eq!(params.len(), ControllerParameters::NAMES.len());
        for (i, (v, name)) in params.iter().zip(ControllerParameters::NAMES).enumerate() {
            assert_eq!(v.name, *name);
            assert_eq!(v.value_reference, vr::PARAMETER_BASE + i as u32, "{name}");
            // Start values are the defaults, with the type the parameter has.
            match (
                v.variable_type,
                ControllerParameters::DEFAULT.get(name).unwrap(),
            ) {
                (VariableType::Real { start, .. }, ParameterValue::Real(x)) => {
                    assert_eq!(start, Some(x), "{name}")
                }
                (VariableType::Integer { start, .. }, ParameterValue::Integer(x)) => {
                    assert_eq!(start, Some(x), "{name}")
                }
                other => panic!("{name}: type mismatch {other:?}"),
            }
        }
        for name in ["variant", "m", "n"] {
            let v = TABLE.variable_by_name(name).unwrap();
            assert!(
                matches!(v.variable_type, VariableType::Integer { .. }),
                "{name}"
            );
        }
    }

    #[test]
    fn feedthrough_is_declared_where_the_law_has_it() {
        for name in ["tau1", "tau2", "err1", "err2", "s1", "s2"] {
            let v = TABLE.variable_by_name(name).unwrap();
            assert_eq!(v.depends_on, ALL_INPUTS, "{name}");
        }
        for name in ["qd1", "qd2", "tau_d_hat1", "tau_d_hat2"] {
            assert!(TABLE.variable_by_name(name).unwrap().depends_on.is_empty());
        }
    }

    #[test]
    fn model_matches_the_sampled_controller() {
        let mut m = <BacksteppingSmc as Model>::new();
        m.set_integer(vr::PARAMETER_BASE, 3);
        m.set_real(vr::PARAMETER_BASE + 3, 3.0); // c1
        m.set_real(vr::PARAMETER_BASE + 4, 13.0); // c2
        let x = Measurement {
            q: Vector2::new(0.5, -0.5),
            dq: Vector2::new(0.3, 0.5),
        };
        for (r, v) in [
            (vr::Q1, 0.5),
            (vr::Q2, -0.5),
            (vr::DQ1, 0.3),
            (vr::DQ2, 0.5),
        ] {
            m.set_real(r, v);
        }
        m.calculate_outputs(0.0, Phase::Initialization).unwrap();
        let p = ControllerParameters::paper_set("fig6").unwrap();
        let mut reference = Controller::new(p).unwrap();
        let expected = reference.output(0.0, &x).unwrap();
        assert_eq!(m.get_real(vr::TAU1), expected.tau.x);
        assert_eq!(m.get_real(vr::S2), expected.s.y);

        m.exit_initialization_mode(0.0).unwrap();
        m.do_step(0.0, 1e-3).unwrap();
        reference.step(0.0, 1e-3, &x).unwrap();
        m.calculate_outputs(1e-3, Phase::Simulation).unwrap();
        let expected = reference.output(1e-3, &x).unwrap();
        // Bit-identical: the adapter calls the same code on the same numbers.
        assert_eq!(m.get_real(vr::TAU_D_HAT1), expected.tau_d_hat.x);
        assert_eq!(m.get_real(vr::TAU2), expected.tau.y);
        assert_eq!(m.get_real(vr::QD1), reference.reference(1e-3).qd.x);
        assert_eq!(m.get_integer(vr::PARAMETER_BASE), 3);
        assert_eq!(m.get_real(vr::PARAMETER_BASE + 4), 13.0);
    }

    #[test]
    fn invalid_parameters_and_inputs_fail_with_their_names() {
        let mut m = <BacksteppingSmc as Model>::new();
        m.set_integer(vr::PARAMETER_BASE + 12, 4); // m = 4: even
        m.set_integer(vr::PARAMETER_BASE, 3);
        let err = m.exit_initialization_mode(0.0).unwrap_err();
        assert!(err.0.contains("m/n = 4/7"), "{}", err.0);
        let mut m = <BacksteppingSmc as Model>::new();
        m.set_real(vr::DQ2, f64::NAN);
        let err = m.calculate_outputs(0.0, Phase::Initialization).unwrap_err();
        assert_eq!(err.0, "input dq2 = NaN is not finite");
    }
}
