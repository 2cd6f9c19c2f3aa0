//! The controller as a sampled-data system (docs/paper-errata.md, E19): at each communication point
//! `t_k` the torque is a function of the inputs at `t_k` and the estimate at `t_k`; a step of
//! length `h` then advances the estimate by forward Euler. This is what the FMU runs, and
//! what the in-process closed-loop tests drive.

use nalgebra::Vector2;
use thiserror::Error;

use crate::laws::{advance_estimate, law, ControlOutput, Measurement};
use crate::params::{ControllerParameters, ParameterError, Variant};
use crate::trajectory::{JointTrajectory, Reference};

#[derive(Clone, Debug, PartialEq, Error)]
pub enum ControllerError {
    #[error(transparent)]
    Parameters(#[from] ParameterError),
    #[error(
        "{name} = {value} at t = {t} is not finite (inputs q = ({q1}, {q2}), dq = ({dq1}, {dq2}))"
    )]
    NotFinite {
        name: &'static str,
        value: f64,
        t: f64,
        q1: f64,
        q2: f64,
        dq1: f64,
        dq2: f64,
    },
    #[error("step size h = {0} must be positive and finite")]
    StepSize(f64),
}

/// A validated parameter set, its trajectory and the estimate `tau_d_hat`.
#[derive(Clone, Debug, PartialEq)]
pub struct Controller {
    params: ControllerParameters,
    variant: Variant,
    trajectory: JointTrajectory,
    tau_d_hat: Vector2<f64>,
}

impl Controller {
    /// Validates the parameters; the estimate starts at zero.
    pub fn new(params: ControllerParameters) -> Result<Self, ParameterError> {
        let variant = params.validate()?;
        Ok(Controller {
            params,
            variant,
            trajectory: params.trajectory()?,
            tau_d_hat: Vector2::zeros(),
        })
    }

    pub fn parameters(&self) -> &ControllerParameters {
        &self.params
    }

    pub fn variant(&self) -> Variant {
        self.variant
    }

    pub fn estimate(&self) -> Vector2<f64> {
        self.tau_d_hat
    }

    /// Restores an estimate (FMU state, or a test's initial condition).
    pub fn set_estimate(&mut self, tau_d_hat: Vector2<f64>) {
        self.tau_d_hat = tau_d_hat;
    }

    pub fn reference(&self, t: f64) -> Reference {
        self.trajectory.sample(t)
    }

    /// The law's output at `t` for the measurement `x` and the current estimate. A
    /// non-finite torque or sliding variable is an error naming it and the inputs.
    pub fn output(&self, t: f64, x: &Measurement) -> Result<ControlOutput, ControllerError> {
        self.output_following(t, x, &self.reference(t))
    }

    /// [`Controller::output`] written into `out`, and the reference at `t` it followed, for
    /// a caller that shows both: sampling the trajectory once instead of again through
    /// [`Controller::reference`]. Into the caller's place rather than returned with the
    /// reference: the pair went through two temporaries on its way to the caller's field,
    /// a copy of the output's 120 bytes each time. On an error `out` is left as it was.
    pub fn output_with_reference_into(
        &self,
        t: f64,
        x: &Measurement,
        out: &mut ControlOutput,
    ) -> Result<Reference, ControllerError> {
        let reference = self.reference(t);
        *out = self.output_following(t, x, &reference)?;
        Ok(reference)
    }

    /// The law on `reference`, which is the trajectory at `t`. Inline in both callers, so that
    /// neither passes its result through the other's.
    #[inline]
    fn output_following(
        &self,
        t: f64,
        x: &Measurement,
        reference: &Reference,
    ) -> Result<ControlOutput, ControllerError> {
        let out = law(self.variant)(t, x, reference, &self.tau_d_hat, &self.params);
        let checks = [
            ("tau1", out.tau[0]),
            ("tau2", out.tau[1]),
            ("s1", out.s[0]),
            ("s2", out.s[1]),
        ];
        for (name, value) in checks {
            if !value.is_finite() {
                return Err(self.not_finite(name, value, t, x));
            }
        }
        Ok(out)
    }

    /// Advances the estimate over `[t, t + h]` from the measurement at `t` (docs/paper-errata.md,
    /// E19).
    pub fn step(&mut self, t: f64, h: f64, x: &Measurement) -> Result<(), ControllerError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(ControllerError::StepSize(h));
        }
        let out = self.output(t, x)?;
        self.step_with_output(t, h, x, &out)
    }

    /// As [`Controller::step`], with what [`Controller::output`] gave for the same `t`, `x`
    /// and estimate: the law is not evaluated a second time.
    pub fn step_with_output(
        &mut self,
        t: f64,
        h: f64,
        x: &Measurement,
        out: &ControlOutput,
    ) -> Result<(), ControllerError> {
        // Conditional integration (off by default, the paper has none): where the limit
        // raised tau1, the torque applied is not the one the estimate's Lyapunov argument
        // assumes, and integrating s there winds the estimate up (the claims table measures
        // it).
        if out.limited && self.params.anti_windup == 1 {
            if !(h.is_finite() && h > 0.0) {
                return Err(ControllerError::StepSize(h));
            }
            return Ok(());
        }
        self.step_with_surface(t, h, x, out)
    }

    /// The forward-Euler update of docs/paper-errata.md, E19, with the sliding variable and
    /// the inertia matrix of `out`, the output at (t, x).
    fn step_with_surface(
        &mut self,
        t: f64,
        h: f64,
        x: &Measurement,
        out: &ControlOutput,
    ) -> Result<(), ControllerError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(ControllerError::StepSize(h));
        }
        let next = advance_estimate(
            self.variant,
            &self.params,
            &self.tau_d_hat,
            &out.mass,
            &out.s,
            h,
        );
        for (name, value) in [("tau_d_hat1", next[0]), ("tau_d_hat2", next[1])] {
            if !value.is_finite() {
                return Err(self.not_finite(name, value, t, x));
            }
        }
        self.tau_d_hat = next;
        Ok(())
    }

    fn not_finite(
        &self,
        name: &'static str,
        value: f64,
        t: f64,
        x: &Measurement,
    ) -> ControllerError {
        ControllerError::NotFinite {
            name,
            value,
            t,
            q1: x.q[0],
            q2: x.q[1],
            dq1: x.dq[0],
            dq2: x.dq[1],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_invalid_parameters_and_steps() {
        let bad = ControllerParameters {
            variant: 0,
            ..ControllerParameters::DEFAULT
        };
        assert_eq!(Controller::new(bad), Err(ParameterError::Variant(0)));
        let mut c = Controller::new(ControllerParameters::DEFAULT).unwrap();
        let x = Measurement {
            q: Vector2::new(0.5, -0.5),
            dq: Vector2::new(0.3, 0.5),
        };
        assert_eq!(c.step(0.0, 0.0, &x), Err(ControllerError::StepSize(0.0)));
        let nan = Measurement {
            q: Vector2::new(f64::NAN, -0.5),
            ..x
        };
        let err = c.step(0.0, 1e-3, &nan).unwrap_err();
        assert!(err.to_string().starts_with("tau1 = NaN at t = 0"), "{err}");
        // A failed step leaves the estimate untouched.
        assert_eq!(c.estimate(), Vector2::zeros());
    }

    #[test]
    fn step_moves_the_estimate_along_lambda_m_inverse_s() {
        let mut c = Controller::new(ControllerParameters::DEFAULT).unwrap();
        let x = Measurement {
            q: Vector2::new(0.5, -0.5),
            dq: Vector2::new(0.3, 0.5),
        };
        let s = c.output(0.0, &x).unwrap().s;
        c.step(0.0, 1e-3, &x).unwrap();
        let p = *c.parameters();
        let m = plant_fmu::dynamics::mass_matrix(&p.nominal_model(), &x.q);
        // M (hat / h) = lambda s: the estimate moved by exactly one Euler step. The
        // residual is a few ulps of lambda |s| ~ 1e3.
        assert!((m * c.estimate() / 1e-3 - s * p.lambda).amax() < 1e-9);
    }
}
