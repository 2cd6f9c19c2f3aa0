//! The error-controlled communication step (`cosim run --adaptive`, contract section
//! "Adaptive communication step").
//!
//! The local coupling error is estimated by step doubling: from the point `t`, whose state
//! every slave saved, the slaves take one step of `2h` and the exchange at its end is kept
//! aside; then every slave returns to the saved state and takes two steps of `h` with the
//! exchange between them, as a fixed-step run at `h` would. The difference of the two
//! exchanges' Real outputs, scaled by `atol + rtol |y|`, is the estimate: coupling at a
//! fixed step is first order, so the local error is of order `h^2` and the two-step result
//! is about that difference closer to the exact coupling. The two-step result is what the
//! run keeps. A step whose estimate is above 1 is retried from the saved states with a
//! smaller `h`; the next `h` comes from the estimate with limits
//! ([`ErrorControl`]), and is shortened so that a pair of steps ends exactly on the next
//! point of the output grid.
//!
//! Step doubling costs three `fmi2DoStep` per two communication steps, but it needs
//! nothing of the FMUs beyond getting and setting their state, and it measures the error
//! in the very outputs the coupling passes, whatever the FMUs do inside a step (the
//! controller's estimate, sampled once per step, makes any input extrapolation first order
//! again; comparing predicted and exchanged inputs would miss that).
//!
//! A rejected pair leaves no trace: the states are restored, the exchanges of the rejected
//! pair forgotten by the input extrapolation, and nothing was recorded. A run whose pairs
//! are all accepted is the fixed-step run over the same points, bit for bit
//! (`master/tests/adaptive.rs`).

use thiserror::Error;

use super::{
    flush_all, initialize, step_all, wind_up, Algorithm, Completed, Ended, Experiment, Observer,
    Plan, RunError, RunOptions, Values,
};
use crate::human::Human;
use crate::slave::{Slave, SlaveError};
use crate::system::{Carrier, System};

/// What `--adaptive` asks for, beyond the experiment (whose `step` is the output interval).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerances {
    pub rtol: f64,
    pub atol: f64,
}

/// `--adaptive` and its companions, checked: what [`run_adaptive`] needs beyond the grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    pub tolerances: Tolerances,
    pub initial_step: f64,
    pub min_step: f64,
    pub max_step: f64,
}

impl Settings {
    /// From `--adaptive RTOL [--atol ATOL] [--min-step H] [--max-step H]`, the first step
    /// `initial_step` (`--step`), for rows on `grid` (its step is the output interval).
    /// Defaults: ATOL = RTOL, the smallest step 1e-12 of the interval, the largest half the
    /// output interval (a pair of steps spans at most one row). The given values are taken to
    /// be positive and finite, as [`crate::run::RunSpec::check`] makes sure; what is refused
    /// here is what needs the grid, with the flag's name.
    pub fn new(
        rtol: f64,
        atol: Option<f64>,
        initial_step: f64,
        min_step: Option<f64>,
        max_step: Option<f64>,
        grid: &Experiment,
    ) -> Result<Settings, String> {
        // Each value is positive and finite: `RunSpec::check` judged them, with their flags.
        grid.steps().map_err(|e| e.to_string())?;
        // Consecutive points must stay distinct doubles at the largest time.
        let largest = grid.start.abs().max(grid.stop.abs());
        let floor = 8.0 * f64::EPSILON * largest;
        let min_step = min_step.unwrap_or((1e-12 * (grid.stop - grid.start)).max(2.0 * floor));
        if min_step <= floor {
            return Err(format!(
                "--min-step {} is too small for times around {}: consecutive points would not be distinct doubles",
                Human(min_step),
                Human(largest)
            ));
        }
        let max_step = max_step.unwrap_or(grid.step / 2.0);
        if max_step < min_step {
            return Err(format!(
                "--max-step {} is below --min-step {}",
                Human(max_step),
                Human(min_step)
            ));
        }
        Ok(Settings {
            tolerances: Tolerances {
                rtol,
                atol: atol.unwrap_or(rtol),
            },
            initial_step,
            min_step,
            max_step,
        })
    }

    /// The step controller of `--adaptive` with these limits.
    pub fn control(&self) -> ErrorControl {
        ErrorControl::new(self.initial_step, self.min_step, self.max_step)
    }
}

/// How the communication steps and the inputs over them are chosen, as `cosim run`,
/// `cosim sweep` and the Python module take it: `--extrapolation` and `--adaptive`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stepping {
    pub extrapolation: u8,
    /// `None`: the fixed step.
    pub adaptive: Option<Settings>,
    /// How algebraic loops are iterated; idle without loops.
    pub loops: super::loops::LoopSettings,
}

/// Runs `experiment` as `stepping` says: [`super::run_with`] at the fixed step, with its
/// [`Stats`] counted, or [`run_adaptive`] on the experiment's grid of rows.
pub fn run_stepping(
    system: &System,
    slaves: &mut [Box<dyn Slave>],
    plan: &mut Plan,
    experiment: &Experiment,
    options: &RunOptions,
    stepping: &Stepping,
    observer: &mut dyn Observer,
) -> Result<(Completed, Stats), RunError> {
    plan.set_extrapolation(stepping.extrapolation);
    plan.set_loops(stepping.loops);
    match &stepping.adaptive {
        None => super::run_with(system, slaves, plan, experiment, options, observer).map(|done| {
            let stats = Stats::of_fixed(experiment, &done, slaves.len(), options.constant_step);
            (done, stats)
        }),
        Some(settings) => run_adaptive(
            system,
            slaves,
            plan,
            experiment,
            options,
            settings.tolerances,
            &mut settings.control(),
            observer,
        ),
    }
}

/// How a pair of steps is judged and the next step chosen.
pub trait StepControl {
    /// The first communication step.
    fn initial(&mut self) -> f64;
    /// After a pair of steps of `h` whose error estimate (already scaled by the tolerance)
    /// is `error`: whether to keep it, and the step to try next.
    fn judge(&mut self, h: f64, error: f64) -> Judgement;
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Judgement {
    pub accept: bool,
    /// The next step to try (after a rejection, the retry of the same pair).
    pub next: f64,
    /// Accepted although the error is above the tolerance, because the step is at its floor.
    pub forced: bool,
}

/// The step controller of `--adaptive`: the elementary controller for a local error of
/// order `h^2`, `h' = h min(GROW, max(SHRINK, SAFETY / sqrt(error)))`, with `h'` kept
/// within `[min_step, max_step]`, no growth right after a rejection, and a pair at
/// `min_step` accepted whatever its error (counted as forced, so the caller can warn).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorControl {
    pub initial_step: f64,
    pub min_step: f64,
    pub max_step: f64,
    rejected_last: bool,
}

impl ErrorControl {
    const SAFETY: f64 = 0.9;
    const GROW: f64 = 2.0;
    const SHRINK: f64 = 0.2;

    pub fn new(initial_step: f64, min_step: f64, max_step: f64) -> ErrorControl {
        ErrorControl {
            initial_step,
            min_step,
            max_step,
            rejected_last: false,
        }
    }
}

impl StepControl for ErrorControl {
    fn initial(&mut self) -> f64 {
        self.initial_step.clamp(self.min_step, self.max_step)
    }

    fn judge(&mut self, h: f64, error: f64) -> Judgement {
        let factor = if error > 0.0 {
            (Self::SAFETY / error.sqrt()).clamp(Self::SHRINK, Self::GROW)
        } else {
            Self::GROW
        };
        let at_floor = h <= self.min_step * (1.0 + 1e-12);
        let accept = error <= 1.0 || at_floor;
        let factor = if self.rejected_last {
            factor.min(1.0)
        } else {
            factor
        };
        self.rejected_last = !accept;
        Judgement {
            accept,
            next: (h * factor).clamp(self.min_step, self.max_step),
            forced: accept && error > 1.0,
        }
    }
}

/// What an adaptive (or fixed-step) run did, as `--stats` reports it (contract section
/// "Statistics").
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stats {
    /// Accepted communication steps.
    pub steps: u64,
    /// Rejected pairs of steps.
    pub rejected: u64,
    /// `fmi2DoStep` calls over all slaves, rejected and discarded ones included.
    pub do_step_calls: u64,
    /// The smallest and largest accepted communication step (0 when none was taken).
    pub min_step: f64,
    pub max_step: f64,
    /// Pairs accepted at the step floor with an error above the tolerance, and the largest
    /// such error (scaled, so 1 is the tolerance).
    pub forced: u64,
    pub worst_forced_error: f64,
}

impl Stats {
    fn took(&mut self, h: f64) {
        if self.steps == 0 {
            self.min_step = h;
            self.max_step = h;
        } else {
            self.min_step = self.min_step.min(h);
            self.max_step = self.max_step.max(h);
        }
        self.steps += 1;
    }

    /// The account of a fixed-step run that took `completed.steps` steps of
    /// `experiment` over `slaves` slaves. Every step is measured: `t_{k+1} - t_k` differs
    /// from the nominal step in its last bits (unless `constant_step`), and the last one
    /// may be shorter.
    pub fn of_fixed(
        experiment: &Experiment,
        completed: &Completed,
        slaves: usize,
        constant_step: bool,
    ) -> Stats {
        let mut stats = Stats::default();
        let total = experiment.steps().unwrap_or(0);
        let taken = completed.steps.min(total);
        for k in 0..taken {
            let h = match &completed.ended {
                // The slave that ended the run cut its last step short.
                Some(end) if k + 1 == taken => end.time - experiment.time(k, total),
                _ => experiment.step_size(k, total, constant_step),
            };
            stats.took(h);
        }
        stats.do_step_calls = taken * slaves as u64;
        stats
    }
}

#[derive(Debug, Error)]
#[error(
    "--adaptive retries steps from saved FMU states, which {} cannot get and set \
     ({}); the fixed-step algorithms run it",
    names.join(", "),
    why(*fmi1, names.len(), flag)
)]
pub struct CannotSaveState {
    pub names: Vec<String>,
    /// How many of them are FMI 1.0 FMUs, whose standard has no FMU state at all (and no
    /// capability flag to be false).
    pub fmi1: usize,
    /// The call that saves a state, named as the first of them names it (`fmi2GetFMUstate`,
    /// `fmi3GetFMUState`).
    pub call: &'static str,
    /// The capability flag that says it can, as the version of the first of them that has
    /// one spells it.
    pub flag: &'static str,
}

fn why(fmi1: usize, all: usize, flag: &str) -> String {
    if fmi1 == 0 {
        format!("{flag} is not true")
    } else if fmi1 == all {
        "FMI 1.0 has no FMU state to get and set".into()
    } else {
        format!("{flag} is not true, or FMI 1.0, which has no FMU state")
    }
}

/// The slaves that cannot save and restore their state, by name: `--adaptive` refuses a
/// system with any.
pub fn check_states(slaves: &[Box<dyn Slave>]) -> Result<(), CannotSaveState> {
    let unable: Vec<&dyn Slave> = slaves
        .iter()
        .map(|s| s.as_ref())
        .filter(|s| !s.can_save_state())
        .collect();
    let fmi1 = |s: &dyn Slave| s.fmi_version() == crate::slave::FmiVersion::Fmi1;
    let Some(&first) = unable.first() else {
        return Ok(());
    };
    let flagged = unable.iter().copied().find(|&s| !fmi1(s)).unwrap_or(first);
    Err(CannotSaveState {
        names: unable.iter().map(|s| s.name().to_string()).collect(),
        fmi1: unable.iter().filter(|&&s| fmi1(s)).count(),
        call: first.fmi_version().call("fmi2GetFMUstate"),
        flag: match flagged.fmi_version() {
            crate::slave::FmiVersion::Fmi3 => "canGetAndSetFMUState",
            _ => "canGetAndSetFMUstate",
        },
    })
}

/// `|a - b| / (atol + rtol max(|a|, |b|))`.
fn scaled_difference(a: f64, b: f64, tolerances: Tolerances) -> f64 {
    (a - b).abs() / (tolerances.atol + tolerances.rtol * a.abs().max(b.abs()))
}

/// Runs `experiment` with the communication step chosen by `control`, a row at every
/// `options.output_every`-th point `start + k step` of the experiment's grid and at the stop
/// time, which the steps land on exactly. The order of calls at each point is
/// [`super::run_with`]'s. Every slave must be able to save its state ([`check_states`]).
///
/// Returns what [`super::run_with`] returns, with the [`Stats`].
#[allow(clippy::too_many_arguments)]
pub fn run_adaptive(
    system: &System,
    slaves: &mut [Box<dyn Slave>],
    plan: &mut Plan,
    experiment: &Experiment,
    options: &RunOptions,
    tolerances: Tolerances,
    control: &mut dyn StepControl,
    observer: &mut dyn Observer,
) -> Result<(Completed, Stats), RunError> {
    let steps = experiment.steps()?;
    let every = options.output_every.max(1);
    let rows = Rows {
        steps,
        every,
        count: steps.div_ceil(every),
    };
    if slaves.len() != system.components.len() {
        return Err(RunError::SlaveCount {
            file: system.file.clone(),
            expected: system.components.len(),
            given: slaves.len(),
        });
    }
    if let Err(e) = check_states(slaves) {
        return Err(RunError::Slave {
            time: experiment.start,
            rows: 0,
            source: SlaveError {
                slave: e.names.join(", "),
                call: e.call,
                status: "not supported".into(),
                message: e.to_string(),
            },
        });
    }
    let mut values = plan.template.clone();
    let mut inputs = options.inputs.clone();
    plan.start(slaves, options.non_finite);
    // The exchange's own Real outputs (not the extra reads of recorded variables), which
    // the estimate compares.
    let compared: Vec<usize> = plan
        .slots
        .iter()
        .filter(|(_, s)| s.carrier == Carrier::Real)
        .map(|(_, s)| s.index)
        .collect();
    let mut run = Adaptive {
        plan,
        algorithm: options.algorithm,
        stats: Stats::default(),
        rows: 0,
        doubled: vec![0.0; compared.len()],
        compared,
        ended: vec![false; slaves.len()],
    };
    let result = run.go(
        system,
        slaves,
        experiment,
        rows,
        options,
        tolerances,
        control,
        observer,
        &mut values,
        &mut inputs,
    );
    wind_up(slaves, &result);
    let stats = run.stats;
    result.map(|completed| (completed, stats))
}

/// A pair of steps of h from `t` towards the `j`-th row, shortened to land on it without
/// leaving a sliver of a step before it.
struct Pair {
    step: f64,
    lands: bool,
    middle: f64,
    end: f64,
}

impl Pair {
    fn from(experiment: &Experiment, rows: Rows, t: f64, j: u64, h: f64) -> Pair {
        let target = experiment.time((j * rows.every).min(rows.steps), rows.steps);
        let remaining = target - t;
        let (step, lands) = if 2.0 * h >= remaining {
            (remaining / 2.0, true)
        } else if 4.0 * h > remaining {
            (remaining / 4.0, false)
        } else {
            (h, false)
        };
        Pair {
            step,
            lands,
            middle: t + step,
            end: if lands { target } else { t + 2.0 * step },
        }
    }
}

struct Adaptive<'p> {
    plan: &'p mut Plan,
    algorithm: Algorithm,
    stats: Stats,
    rows: u64,
    compared: Vec<usize>,
    /// The compared outputs at the end of the double step.
    doubled: Vec<f64>,
    ended: Vec<bool>,
}

/// How a round of steps ended.
enum Round {
    Complete,
    /// A slave ended the simulation; the earliest time reported.
    Ended(Ended),
}

/// The points an adaptive run lands on and records: every `every`-th of the `steps`
/// points of the grid, and its end; `count` of them after the start.
#[derive(Clone, Copy, Debug)]
struct Rows {
    steps: u64,
    every: u64,
    count: u64,
}

impl Adaptive<'_> {
    #[allow(clippy::too_many_arguments)]
    fn go(
        &mut self,
        system: &System,
        slaves: &mut [Box<dyn Slave>],
        experiment: &Experiment,
        rows: Rows,
        options: &RunOptions,
        tolerances: Tolerances,
        control: &mut dyn StepControl,
        observer: &mut dyn Observer,
        values: &mut Values,
        inputs: &mut crate::inputs::ExternalInputs,
    ) -> Result<Completed, RunError> {
        let t0 = experiment.start;
        initialize(
            system, slaves, experiment, options, self.plan, values, inputs,
        )
        .map_err(|e| self.at(t0, e))?;
        self.point(slaves, values, t0, observer)?;
        let mut t = t0;
        let mut j = 1u64;
        let mut h = control.initial();
        while j <= rows.count {
            let Pair {
                step,
                lands,
                middle,
                end,
            } = Pair::from(experiment, rows, t, j, h);
            self.save_all(slaves).map_err(|e| self.at(t, e))?;
            self.plan.extrapolation.checkpoint();
            // The double step, whose exchange is only compared.
            let doubled = self.round(slaves, t, end).map_err(|e| self.at(t, e))?;
            let compare = matches!(doubled, Round::Complete);
            if compare {
                self.exchange(slaves, values, inputs, end)
                    .map_err(|e| self.at(end, e))?;
                for (d, &i) in self.doubled.iter_mut().zip(&self.compared) {
                    *d = values.real[i];
                }
            }
            restore_all(slaves).map_err(|e| self.at(t, e))?;
            self.ended.fill(false);
            self.plan.extrapolation.rollback();
            // The two steps the run keeps. A slave that ended the double step will end one
            // of them, and the run with it.
            if let Round::Ended(ended) = self.round(slaves, t, middle).map_err(|e| self.at(t, e))? {
                self.stats.took(ended.time - t);
                return self.finish_early(slaves, values, ended, observer);
            }
            self.exchange(slaves, values, inputs, middle)
                .map_err(|e| self.at(middle, e))?;
            // The round that follows flushes the sets, once its steps are on their way.
            self.after_exchange(slaves, values, middle, false)
                .map_err(|e| self.at(middle, e))?;
            if let Round::Ended(ended) = self
                .round(slaves, middle, end)
                .map_err(|e| self.at(middle, e))?
            {
                self.stats.took(middle - t);
                self.stats.took(ended.time - middle);
                return self.finish_early(slaves, values, ended, observer);
            }
            self.exchange(slaves, values, inputs, end)
                .map_err(|e| self.at(end, e))?;
            let error = if compare {
                self.compared
                    .iter()
                    .zip(&self.doubled)
                    .fold(0.0, |worst: f64, (&i, &d)| {
                        worst.max(scaled_difference(values.real[i], d, tolerances))
                    })
            } else {
                0.0
            };
            let verdict = control.judge(step, error);
            h = verdict.next;
            if !verdict.accept {
                self.stats.rejected += 1;
                restore_all(slaves).map_err(|e| self.at(t, e))?;
                self.plan.extrapolation.rollback();
                continue;
            }
            if verdict.forced {
                self.stats.forced += 1;
                self.stats.worst_forced_error = self.stats.worst_forced_error.max(error);
            }
            self.stats.took(middle - t);
            self.stats.took(end - middle);
            let next_j = if lands { j + 1 } else { j };
            // Gauss-Seidel sets nothing after a kept point's row: the next pair's saves and
            // double step can go out before the row is written, as the fixed-step run
            // sends its steps (their outcomes told after it). Not where a slave but the
            // first holds calls, whose outcomes must be told before the saves'.
            let ahead = (self.algorithm == Algorithm::GaussSeidel
                && next_j <= rows.count
                && !slaves.iter().skip(1).any(|s| s.holding()))
            .then(|| (end, Pair::from(experiment, rows, end, next_j, h).end - end));
            self.point_after_exchange(
                slaves,
                values,
                end,
                lands,
                lands && j == rows.count,
                ahead,
                observer,
            )?;
            t = end;
            j = next_j;
        }
        for slave in slaves.iter_mut() {
            slave.terminate().map_err(|e| self.at(experiment.stop, e))?;
        }
        Ok(Completed {
            rows: self.rows,
            steps: self.stats.steps,
            ended: None,
        })
    }

    /// Every slave's state saved, each save held back to go with the slave's step.
    fn save_all(&mut self, slaves: &mut [Box<dyn Slave>]) -> Result<(), SlaveError> {
        ahead_of_states(slaves)?;
        slaves.iter_mut().try_for_each(|s| s.save_state())
    }

    fn at(&self, time: f64, source: SlaveError) -> RunError {
        RunError::Slave {
            time,
            rows: self.rows,
            source,
        }
    }

    /// Every slave steps from `t` to `next`.
    fn round(
        &mut self,
        slaves: &mut [Box<dyn Slave>],
        t: f64,
        next: f64,
    ) -> Result<Round, SlaveError> {
        self.stats.do_step_calls += slaves.len() as u64;
        // The steps go out with what each slave holds back (its sets, its save or
        // restore), whose outcomes the flush gives in the order of the calls, before any
        // step's: as the fixed-step run sends them.
        for slave in slaves.iter_mut() {
            slave.start_step(t, next - t);
        }
        flush_all(slaves)?;
        let ended = step_all(slaves, t, next - t, next, &mut self.ended)?;
        Ok(ended.map_or(Round::Complete, Round::Ended))
    }

    /// The exchange at `t` (inputs from a file first); Jacobi reads every output here and
    /// sets the inputs in [`Adaptive::after_exchange`].
    fn exchange(
        &mut self,
        slaves: &mut [Box<dyn Slave>],
        values: &mut Values,
        inputs: &mut crate::inputs::ExternalInputs,
        t: f64,
    ) -> Result<(), SlaveError> {
        inputs.apply(t, slaves)?;
        flush_all(slaves)?;
        self.plan.extrapolation.now = Some(t);
        match self.algorithm {
            Algorithm::GaussSeidel => self.plan.exchange_sequential(slaves, values, None),
            Algorithm::Jacobi => self.plan.get_all(slaves, values),
        }
    }

    /// What follows the exchange at a point the run keeps and steps on from: (Jacobi) the
    /// inputs set, and the point remembered for the input extrapolation.
    fn after_exchange(
        &mut self,
        slaves: &mut [Box<dyn Slave>],
        values: &Values,
        t: f64,
        flush: bool,
    ) -> Result<(), SlaveError> {
        if self.algorithm == Algorithm::Jacobi {
            self.plan.set_all(slaves, values)?;
        }
        if flush {
            flush_all(slaves)?;
        }
        self.plan.extrapolation.remember(t, values);
        Ok(())
    }

    /// The first point: the exchange, its row, and what follows.
    fn point(
        &mut self,
        slaves: &mut [Box<dyn Slave>],
        values: &mut Values,
        t: f64,
        observer: &mut dyn Observer,
    ) -> Result<(), RunError> {
        // At t0 the inputs were set in initialization mode, to these very values.
        self.plan.extrapolation.now = Some(t);
        match self.algorithm {
            Algorithm::GaussSeidel => self.plan.exchange_sequential(slaves, values, None),
            Algorithm::Jacobi => self.plan.get_all(slaves, values),
        }
        .map_err(|e| self.at(t, e))?;
        self.point_after_exchange(slaves, values, t, true, false, None, observer)
    }

    /// A kept point after its exchange: its row if it is on the grid, then the inputs
    /// (Jacobi) and the extrapolation's memory.
    #[allow(clippy::too_many_arguments)]
    fn point_after_exchange(
        &mut self,
        slaves: &mut [Box<dyn Slave>],
        values: &mut Values,
        t: f64,
        recorded: bool,
        last: bool,
        ahead: Option<(f64, f64)>,
        observer: &mut dyn Observer,
    ) -> Result<(), RunError> {
        if recorded {
            self.plan
                .read_recorded(slaves, values)
                .map_err(|e| self.at(t, e))?;
        }
        // After the reads, which the step would otherwise answer.
        if let Some((from, step)) = ahead {
            for slave in slaves.iter_mut() {
                slave.start_save();
                slave.start_step(from, step);
            }
        }
        if recorded {
            flush_all(slaves).map_err(|e| self.at(t, e))?;
            observer
                .record(t, values)
                .map_err(|source| RunError::Observer {
                    time: t,
                    rows: self.rows,
                    source,
                })?;
            self.rows += 1;
        }
        if last {
            return Ok(());
        }
        self.after_exchange(slaves, values, t, true)
            .map_err(|e| self.at(t, e))
    }

    /// A slave ended the simulation in a kept step: the last exchange (no input set on the
    /// slaves that ended) and row, as [`super::run_with`] ends.
    fn finish_early(
        &mut self,
        slaves: &mut [Box<dyn Slave>],
        values: &mut Values,
        end: Ended,
        observer: &mut dyn Observer,
    ) -> Result<Completed, RunError> {
        let time = end.time;
        self.plan.extrapolation.now = None;
        match self.algorithm {
            Algorithm::GaussSeidel => {
                self.plan
                    .exchange_sequential(slaves, values, Some(&self.ended))
            }
            Algorithm::Jacobi => self.plan.get_all(slaves, values),
        }
        .map_err(|e| self.at(time, e))?;
        self.point_after_exchange(slaves, values, time, true, true, None, observer)?;
        for slave in slaves.iter_mut() {
            slave.terminate().map_err(|e| self.at(time, e))?;
        }
        Ok(Completed {
            rows: self.rows,
            steps: self.stats.steps,
            ended: Some(end),
        })
    }
}

/// Every slave back in its saved state, each restore held back to go with the slave's step.
fn restore_all(slaves: &mut [Box<dyn Slave>]) -> Result<(), SlaveError> {
    ahead_of_states(slaves)?;
    slaves.iter_mut().try_for_each(|s| s.restore_state())
}

/// Before the saves or restores of every slave are held back: what the slaves still hold,
/// if any but the first does. Each slave's held calls are told in turn, so the first
/// slave's save would otherwise be told before a call made earlier on another one; the
/// first slave's own held calls come before its save anyway, so they alone need no
/// flush. After a kept point nothing is held (its row flushed it).
fn ahead_of_states(slaves: &mut [Box<dyn Slave>]) -> Result<(), SlaveError> {
    if slaves.iter().skip(1).any(|s| s.holding()) {
        flush_all(slaves)?;
    }
    Ok(())
}
