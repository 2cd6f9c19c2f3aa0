//! Forward Euler with a fixed step, as FMPy's and fmusim's `euler`: a state event is seen at the
//! end of the step in which an indicator changed sign, not at the crossing itself.

use crate::{Reached, Settings, Solver, SolverError, Statistics, System};

pub struct Euler {
    step: f64,
    time: f64,
    derivatives: Vec<f64>,
    indicators_before: Vec<f64>,
    indicators_after: Vec<f64>,
    indicators_known: bool,
    statistics: Statistics,
}

impl Euler {
    pub fn new(settings: &Settings, step: f64) -> Result<Euler, SolverError> {
        if !(step.is_finite() && step > 0.0) {
            return Err(SolverError::Settings(format!(
                "the Euler step must be positive and finite, not {step}"
            )));
        }
        Ok(Euler {
            step,
            time: 0.0,
            derivatives: vec![0.0; settings.states],
            indicators_before: vec![0.0; settings.indicators],
            indicators_after: vec![0.0; settings.indicators],
            indicators_known: false,
            statistics: Statistics::default(),
        })
    }
}

/// An indicator crosses when it leaves zero or changes sign; landing on zero is not yet a
/// crossing (the next step decides), as the FMI standard's `z > 0` / `z <= 0` regions imply.
fn crossed(before: f64, after: f64) -> bool {
    (before > 0.0 && after <= 0.0) || (before <= 0.0 && after > 0.0)
}

impl Solver for Euler {
    fn reinit(&mut self, time: f64, _states: &[f64]) -> Result<(), SolverError> {
        self.time = time;
        self.indicators_known = false;
        self.statistics.restarts += 1;
        Ok(())
    }

    fn step_to(
        &mut self,
        system: &mut dyn System,
        stop: f64,
        states: &mut [f64],
    ) -> Result<Reached, SolverError> {
        let indicators = !self.indicators_before.is_empty();
        if indicators && !self.indicators_known {
            system
                .event_indicators(self.time, states, &mut self.indicators_before)
                .map_err(SolverError::System)?;
            self.statistics.indicator_calls += 1;
            self.indicators_known = true;
        }
        while self.time < stop {
            // A step that would end within a rounding error of `stop` ends on it, so the
            // grid does not drift and no sliver step follows.
            let end = if self.time + self.step >= stop - 1e-12 * stop.abs().max(1.0) {
                stop
            } else {
                self.time + self.step
            };
            system
                .derivatives(self.time, states, &mut self.derivatives)
                .map_err(SolverError::System)?;
            self.statistics.derivative_calls += 1;
            let h = end - self.time;
            for (x, dx) in states.iter_mut().zip(&self.derivatives) {
                *x += h * dx;
            }
            self.time = end;
            self.statistics.steps += 1;
            if indicators {
                system
                    .event_indicators(end, states, &mut self.indicators_after)
                    .map_err(SolverError::System)?;
                self.statistics.indicator_calls += 1;
                let crossing = self
                    .indicators_before
                    .iter()
                    .zip(&self.indicators_after)
                    .any(|(&b, &a)| crossed(b, a));
                std::mem::swap(&mut self.indicators_before, &mut self.indicators_after);
                if crossing {
                    return Ok(Reached {
                        time: end,
                        crossing: true,
                    });
                }
            }
        }
        Ok(Reached {
            time: self.time,
            crossing: false,
        })
    }

    fn statistics(&self) -> Statistics {
        self.statistics
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Decay;
    impl System for Decay {
        fn derivatives(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
            dx[0] = -x[0];
            Ok(())
        }
        fn event_indicators(&mut self, _t: f64, x: &[f64], z: &mut [f64]) -> Result<(), String> {
            z[0] = x[0] - 0.5;
            Ok(())
        }
    }

    fn settings() -> Settings {
        Settings {
            states: 1,
            indicators: 1,
            relative_tolerance: 1e-6,
            absolute_tolerances: vec![1e-6],
        }
    }

    #[test]
    fn a_step_is_one_explicit_euler_update() -> Result<(), SolverError> {
        let mut euler = Euler::new(&settings(), 0.1)?;
        let mut x = [1.0];
        euler.reinit(0.0, &x)?;
        let reached = euler.step_to(&mut Decay, 0.1, &mut x)?;
        assert_eq!(
            reached,
            Reached {
                time: 0.1,
                crossing: false
            }
        );
        assert_eq!(x[0], 0.9);
        Ok(())
    }

    #[test]
    fn a_crossing_stops_at_the_end_of_the_step_that_made_it() -> Result<(), SolverError> {
        let mut euler = Euler::new(&settings(), 0.1)?;
        let mut x = [1.0];
        euler.reinit(0.0, &x)?;
        // x_n = 0.9^n first drops to 0.5 or below at n = 7 (0.478...).
        let reached = euler.step_to(&mut Decay, 10.0, &mut x)?;
        assert!(reached.crossing);
        assert!((reached.time - 0.7).abs() < 1e-12, "{reached:?}");
        assert!((x[0] - 0.9f64.powi(7)).abs() < 1e-15);
        Ok(())
    }

    #[test]
    fn a_step_that_is_not_positive_is_refused() {
        assert!(Euler::new(&settings(), 0.0).is_err());
        assert!(Euler::new(&settings(), f64::NAN).is_err());
    }
}
