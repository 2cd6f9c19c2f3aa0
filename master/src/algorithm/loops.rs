//! Algebraic loops through direct feedthrough, solved at each Gauss-Seidel exchange.
//!
//! The schedule tears each loop at one Real input ([`crate::system::System::torn`]): that
//! input is set from the value its source's slot holds before the source is read again.
//! One pass of the exchange is then a function `g` from those values `x` to what the
//! sources give back, and the loop is solved where `g(x) = x`. The unknowns are the torn
//! sources' slots; everything else in the pass follows from them.
//!
//! Each evaluation of `g` is a whole pass (every get and set of the exchange in schedule
//! order), so the inputs outside the loops end up set from the last pass's outputs, as in
//! a system without loops.

use std::str::FromStr;

use crate::slave::{Slave, SlaveError};
use crate::system::{Carrier, System, VarRef};

use super::{flush_others, GetCall, Plan, Slot, Values};

/// How a loop's unknowns are updated between passes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LoopSolver {
    /// `x <- x + w (g(x) - x)`, `w` the relaxation ([`LoopSettings::relaxation`]):
    /// converges where that map contracts.
    FixedPoint,
    /// Newton on `g(x) - x` with a Jacobian from one forward difference per unknown; the
    /// default, as OMSimulator's KINSOL.
    #[default]
    Newton,
}

impl LoopSolver {
    pub const fn name(self) -> &'static str {
        match self {
            LoopSolver::FixedPoint => "fixed-point",
            LoopSolver::Newton => "newton",
        }
    }
}

impl FromStr for LoopSolver {
    type Err = String;
    fn from_str(name: &str) -> Result<LoopSolver, String> {
        match name {
            "fixed-point" => Ok(LoopSolver::FixedPoint),
            "newton" => Ok(LoopSolver::Newton),
            _ => Err(format!(
                "unknown loop solver `{name}`: expected fixed-point or newton"
            )),
        }
    }
}

/// `--loop-solver`, `--loop-tolerance`, `--max-loop-iterations`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopSettings {
    pub solver: LoopSolver,
    /// The largest scaled residual accepted ([`residual`]).
    pub tolerance: f64,
    /// Updates of the unknowns before giving up (the passes that measure the residual
    /// after each, and Newton's difference passes, are not counted).
    pub max_iterations: u32,
    /// The fixed-point iteration's `w` (1: `x <- g(x)`); Newton does not use it.
    pub relaxation: f64,
}

impl Default for LoopSettings {
    fn default() -> LoopSettings {
        LoopSettings {
            solver: LoopSolver::Newton,
            tolerance: DEFAULT_TOLERANCE,
            max_iterations: DEFAULT_MAX_ITERATIONS,
            relaxation: 1.0,
        }
    }
}

/// Far below what the couplings' own error is, far above the rounding of a pass.
pub const DEFAULT_TOLERANCE: f64 = 1e-10;
pub const DEFAULT_MAX_ITERATIONS: u32 = 100;

/// The scaled residual: the largest `|g_i - x_i| / max(1, |x_i|)`, absolute for values
/// below 1 and relative above. Not finite when any term is not.
pub fn residual(x: &[f64], gx: &[f64]) -> f64 {
    x.iter().zip(gx).fold(0.0, |worst: f64, (&x, &g)| {
        let term = (g - x).abs() / x.abs().max(1.0);
        if term.is_nan() || worst.is_nan() {
            f64::NAN
        } else {
            worst.max(term)
        }
    })
}

/// A system's loops, laid out when its plan is made; buffers are allocated once.
#[derive(Debug)]
pub(crate) struct Loops {
    /// Per torn connection, the Real slot of its source.
    unknowns: Vec<usize>,
    /// Reads of the torn sources, for the first guess.
    prime: Vec<GetCall>,
    /// The loops as the messages name them.
    names: String,
    pub(crate) settings: LoopSettings,
    x: Vec<f64>,
    gx: Vec<f64>,
    probe: Vec<f64>,
    /// Row-major, `n * n`.
    jacobian: Vec<f64>,
    step: Vec<f64>,
}

impl Loops {
    /// `None` for a system without loops, whose exchange is then one pass as always.
    pub(crate) fn new(system: &System, slots: &[(VarRef, Slot)]) -> Option<Loops> {
        if system.torn.is_empty() {
            return None;
        }
        let mut unknowns = Vec::new();
        let mut prime = Vec::new();
        for link in &system.torn {
            let slot = slots.iter().find(|(r, _)| *r == link.from).map(|(_, s)| *s);
            if let Some(slot) = slot.filter(|s| s.carrier == Carrier::Real) {
                unknowns.push(slot.index);
                prime.push(GetCall {
                    component: link.from.component,
                    carrier: Carrier::Real,
                    vrs: vec![system.variable(link.from).value_reference],
                    slots: slot.index..slot.index + 1,
                    check_finite: true,
                });
            }
        }
        let n = unknowns.len();
        let names = system
            .loops
            .iter()
            .map(|l| l.join(" -> "))
            .collect::<Vec<_>>()
            .join("; ");
        Some(Loops {
            unknowns,
            prime,
            names,
            settings: LoopSettings::default(),
            x: vec![0.0; n],
            gx: vec![0.0; n],
            probe: vec![0.0; n],
            jacobian: vec![0.0; n * n],
            step: vec![0.0; n],
        })
    }

    /// Passes of `plan`'s exchange until the torn sources give back, within the
    /// tolerance, the values their inputs were set to. The first guess is what the sources
    /// give before the first pass. When a slave has ended (`ended`), one pass: inputs can
    /// no longer be set on it, so there is nothing to iterate.
    pub(crate) fn solve(
        &mut self,
        plan: &mut Plan,
        slaves: &mut [Box<dyn Slave>],
        values: &mut Values,
        ended: Option<&[bool]>,
    ) -> Result<(), SlaveError> {
        if ended.is_some() {
            return plan.pass_sequential(slaves, values, ended);
        }
        for call in &self.prime {
            if plan.holding {
                flush_others(slaves, call.component)?;
            }
            plan.get(call, slaves, values)?;
        }
        for (x, &s) in self.x.iter_mut().zip(&self.unknowns) {
            *x = values.real[s];
        }
        let mut iterations = 0;
        let mut worst = f64::NAN;
        loop {
            if let Err(e) = evaluate(plan, slaves, values, &self.unknowns, &self.x, &mut self.gx) {
                // Once the iteration has moved the torn inputs away from what their sources
                // gave, a failed pass (an output overflowing as the iterates diverge, say) is
                // the loop's failure: the FMU's own words stay in the message.
                return Err(if iterations == 0 {
                    e
                } else {
                    self.failure(worst, iterations, Failure::Pass(e))
                });
            }
            worst = residual(&self.x, &self.gx);
            if worst <= self.settings.tolerance {
                return Ok(());
            }
            if iterations == self.settings.max_iterations || !worst.is_finite() {
                return Err(self.failure(worst, iterations, Failure::Limit));
            }
            iterations += 1;
            match self.settings.solver {
                // w = 1 copies, so the plain iteration is not rounded by the relaxation.
                LoopSolver::FixedPoint if self.settings.relaxation == 1.0 => {
                    self.x.copy_from_slice(&self.gx)
                }
                LoopSolver::FixedPoint => {
                    let w = self.settings.relaxation;
                    for (x, g) in self.x.iter_mut().zip(&self.gx) {
                        *x += w * (g - *x);
                    }
                }
                LoopSolver::Newton => {
                    self.newton_step(plan, slaves, values)
                        .map_err(|why| match why {
                            Step::Slave(e) => self.failure(worst, iterations, Failure::Pass(e)),
                            Step::Singular => self.failure(worst, iterations, Failure::Singular),
                        })?;
                }
            }
        }
    }

    /// `x <- x - J^-1 (g(x) - x)`, `J` the Jacobian of `g(x) - x` by forward differences;
    /// `self.gx` holds `g(x)` on entry.
    fn newton_step(
        &mut self,
        plan: &mut Plan,
        slaves: &mut [Box<dyn Slave>],
        values: &mut Values,
    ) -> Result<(), Step> {
        let n = self.x.len();
        for j in 0..n {
            // The square root of the precision balances truncation against rounding.
            let h = f64::EPSILON.sqrt() * self.x[j].abs().max(1.0);
            self.step.copy_from_slice(&self.x);
            self.step[j] += h;
            evaluate(
                plan,
                slaves,
                values,
                &self.unknowns,
                &self.step,
                &mut self.probe,
            )
            .map_err(Step::Slave)?;
            for i in 0..n {
                let shifted = self.probe[i] - self.step[i];
                let base = self.gx[i] - self.x[i];
                self.jacobian[i * n + j] = (shifted - base) / h;
            }
        }
        // The right-hand side -(g(x) - x), solved in place into `self.step`.
        for i in 0..n {
            self.step[i] = self.x[i] - self.gx[i];
        }
        solve_linear(&mut self.jacobian, &mut self.step, n).ok_or(Step::Singular)?;
        for (x, dx) in self.x.iter_mut().zip(&self.step) {
            *x += dx;
        }
        Ok(())
    }

    fn failure(&self, worst: f64, iterations: u32, why: Failure) -> SlaveError {
        let settings = &self.settings;
        let message = match why {
            Failure::Singular => format!(
                "its Jacobian is singular after {iterations} iterations, residual {}",
                crate::human::Human(worst)
            ),
            Failure::Pass(e) => format!(
                "residual {} after {iterations} iterations, and the next pass failed: {e}",
                crate::human::Human(worst)
            ),
            Failure::Limit => format!(
                "residual {} above --loop-tolerance {} after {iterations} iterations \
                 (--max-loop-iterations {})",
                crate::human::Human(worst),
                crate::human::Human(settings.tolerance),
                settings.max_iterations
            ),
        };
        SlaveError {
            slave: format!("algebraic loop {}", self.names),
            call: match settings.solver {
                LoopSolver::FixedPoint => "the fixed-point iteration",
                LoopSolver::Newton => "the Newton iteration",
            },
            status: "no convergence".into(),
            message,
        }
    }
}

enum Step {
    Slave(SlaveError),
    Singular,
}

/// Why the iteration gave up, for its message.
enum Failure {
    /// The iterations allowed are spent, or the residual is not finite.
    Limit,
    Singular,
    /// A pass at an iterate failed.
    Pass(SlaveError),
}

/// `g(x)` into `gx`: the unknowns' slots set to `x`, one pass, the slots read back.
fn evaluate(
    plan: &mut Plan,
    slaves: &mut [Box<dyn Slave>],
    values: &mut Values,
    unknowns: &[usize],
    x: &[f64],
    gx: &mut [f64],
) -> Result<(), SlaveError> {
    for (&s, &x) in unknowns.iter().zip(x) {
        values.real[s] = x;
    }
    plan.pass_sequential(slaves, values, None)?;
    for (g, &s) in gx.iter_mut().zip(unknowns) {
        *g = values.real[s];
    }
    Ok(())
}

/// Solves `a x = b` (`a` row-major `n * n`, overwritten) by Gaussian elimination with
/// partial pivoting, `x` into `b`; `None` when a pivot is zero or not finite.
pub fn solve_linear(a: &mut [f64], b: &mut [f64], n: usize) -> Option<()> {
    for col in 0..n {
        let pivot =
            (col..n).max_by(|&p, &q| a[p * n + col].abs().total_cmp(&a[q * n + col].abs()))?;
        let p = a[pivot * n + col];
        if p == 0.0 || !p.is_finite() {
            return None;
        }
        if pivot != col {
            for k in 0..n {
                a.swap(pivot * n + k, col * n + k);
            }
            b.swap(pivot, col);
        }
        for row in col + 1..n {
            let factor = a[row * n + col] / p;
            for k in col..n {
                a[row * n + k] -= factor * a[col * n + k];
            }
            b[row] -= factor * b[col];
        }
    }
    for row in (0..n).rev() {
        let tail: f64 = (row + 1..n).map(|k| a[row * n + k] * b[k]).sum();
        b[row] = (b[row] - tail) / a[row * n + row];
    }
    Some(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pivoted_system_is_solved_exactly() {
        // The first pivot is zero: without the row swap this divides by it.
        let mut a = vec![0.0, 2.0, 1.0, 1.0];
        let mut b = vec![4.0, 3.0];
        solve_linear(&mut a, &mut b, 2).unwrap();
        assert_eq!(b, [1.0, 2.0]);
        let mut singular = vec![1.0, 2.0, 2.0, 4.0];
        assert!(solve_linear(&mut singular, &mut [1.0, 1.0], 2).is_none());
    }

    #[test]
    fn the_residual_is_absolute_below_one_and_relative_above() {
        assert_eq!(residual(&[0.5], &[0.75]), 0.25);
        assert_eq!(residual(&[100.0], &[101.0]), 0.01);
        assert!(residual(&[1.0, 0.0], &[1.0, f64::NAN]).is_nan());
    }
}
