//! Fixed-step coupling of a [`System`]'s slaves, with the semantics of docs/semantics.md:
//! initialization with the initial outputs propagated in dependency order, communication
//! points `t_k = t0 + k h` stepped by `t_{k+1} - t_k` ([`Experiment`]), and Gauss-Seidel
//! (the exchange follows the outputs' direct dependencies, so a feedthrough signal arrives
//! without delay) or Jacobi (every output read before any input is set, so it arrives one
//! step late).
//!
//! Everything the step loop touches is laid out before it starts: each exchange is one
//! `get_*`/`set_*` call per slave and type over value-reference arrays built here, and
//! outputs land in a flat store indexed by precomputed slots. The loop allocates nothing
//! and looks nothing up by name.
//!
//! [`crate::compat`] reproduces another master's semantics (fmpy's `simulate_ssp`) for the
//! cross-checks; it is not ours.

pub mod adaptive;
pub mod loops;

use std::ops::Range;

use thiserror::Error;

use crate::slave::{Slave, SlaveError, StepOutcome};
use crate::system::{Carrier, Exchange, System, Value, VarRef};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Algorithm {
    #[default]
    GaussSeidel,
    Jacobi,
}

impl Algorithm {
    /// Every algorithm, in the order of [`Algorithm::NAMES`].
    pub const ALL: [Algorithm; 2] = [Algorithm::GaussSeidel, Algorithm::Jacobi];
    /// The names `--algorithm` takes, as every front spells them.
    pub const NAMES: [&'static str; 2] = ["gauss-seidel", "jacobi"];

    pub const fn name(self) -> &'static str {
        match self {
            Algorithm::GaussSeidel => Algorithm::NAMES[0],
            Algorithm::Jacobi => Algorithm::NAMES[1],
        }
    }
}

impl std::fmt::Display for Algorithm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What a NaN or infinite output passed along a connection does (`--nan`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum NonFinite {
    /// Ends the run with an error naming the output, where it was read: a NaN would
    /// otherwise spread silently through every FMU downstream.
    #[default]
    Stop,
    /// Passes it on and records it, as FMPy does; the FMUs it reaches decide.
    Continue,
}

/// An algorithm name that is none of [`Algorithm::NAMES`].
#[derive(Clone, Debug, PartialEq, Eq, Error)]
#[error("invalid value '{0}' for algorithm: expected gauss-seidel or jacobi")]
pub struct UnknownAlgorithm(pub String);

impl std::str::FromStr for Algorithm {
    type Err = UnknownAlgorithm;

    fn from_str(name: &str) -> Result<Algorithm, UnknownAlgorithm> {
        Algorithm::ALL
            .into_iter()
            .find(|a| a.name() == name)
            .ok_or_else(|| UnknownAlgorithm(name.to_string()))
    }
}

/// The communication grid: points `t_k = start + k step` for `k = 0 .. N-1`, counted from
/// the integer k (never by summing the step), and `t_N = stop` exactly. The step passed to
/// `fmi2DoStep` at `t_k` is `t_{k+1} - t_k` as computed in floating point, so every FMU
/// lands on the master's next point instead of drifting an ulp off it.
///
/// `N` is `(stop - start) / step` when that ratio is a whole number, which it is taken to
/// be when it lies within 1e-9 relative (and at least 1e-9 absolute) of an integer: a
/// decimal step such as 0.1 rarely divides a decimal interval exactly in binary, and the
/// rounding error of the ratio is some 1e-16 relative, far inside that. Otherwise `N` is
/// the ratio rounded up and the last step, from `t_{N-1}` to `stop`, is the shorter one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Experiment {
    pub start: f64,
    pub stop: f64,
    pub step: f64,
}

/// 2^53: beyond it k no longer counts exactly in an f64.
const MAX_STEPS: f64 = 9_007_199_254_740_992.0;

/// How close to an integer `(stop - start) / step` must be to count as whole.
pub const WHOLE_RATIO_TOLERANCE: f64 = 1e-9;

/// Whether `ratio` is within [`WHOLE_RATIO_TOLERANCE`] (relative, and absolute below 1) of
/// the integer `n`.
pub fn is_whole(ratio: f64, n: f64) -> bool {
    (ratio - n).abs() <= WHOLE_RATIO_TOLERANCE * ratio.abs().max(1.0)
}

impl Experiment {
    /// The number of steps N, so the points are `t_0 ..= t_N`.
    pub fn steps(&self) -> Result<u64, ExperimentError> {
        let Experiment { start, stop, step } = *self;
        if !start.is_finite() {
            return Err(ExperimentError::Start(start));
        }
        if !(step.is_finite() && step > 0.0) {
            return Err(ExperimentError::Step(step));
        }
        if !(stop.is_finite() && stop > start) {
            return Err(ExperimentError::Stop { start, stop });
        }
        let ratio = (stop - start) / step;
        let nearest = ratio.round();
        let n = if nearest >= 1.0 && is_whole(ratio, nearest) {
            nearest
        } else {
            ratio.ceil()
        };
        if n > MAX_STEPS {
            return Err(ExperimentError::TooManySteps {
                start,
                stop,
                step,
                ratio,
            });
        }
        // Consecutive points must differ, or some step passed would be zero: the step must
        // be well above the spacing of doubles at the largest time.
        let largest = start.abs().max(stop.abs());
        if step <= 4.0 * f64::EPSILON * largest {
            return Err(ExperimentError::StepTooSmall {
                step,
                time: largest,
            });
        }
        Ok(n as u64)
    }

    /// `t_k = t0 + k h`, counted from k and never summed, and exactly the stop time at
    /// `k = steps`.
    pub fn time(&self, k: u64, steps: u64) -> f64 {
        if k >= steps {
            self.stop
        } else {
            self.start + k as f64 * self.step
        }
    }

    /// The step passed to `fmi2DoStep` at `t_k`: `t_{k+1} - t_k`, so that the FMU's time
    /// after the step is exactly the next point; with `constant`, the nominal step `h`
    /// itself (as FMPy passes it), except a last step shorter than `h` when the interval is
    /// not a whole number of steps (by [`WHOLE_RATIO_TOLERANCE`]).
    pub fn step_size(&self, k: u64, steps: u64, constant: bool) -> f64 {
        self.span(k, 1, steps, constant).0
    }

    /// The step of a component stepping every `factor` base steps, from `t_k` to
    /// `t_{min(k + factor, N)}` (a last step cut short at the stop time), and that point:
    /// as [`Experiment::step_size`], the difference of the two points, or with `constant`
    /// the nominal `factor h` unless the step is cut short.
    pub fn span(&self, k: u64, factor: u64, steps: u64, constant: bool) -> (f64, f64) {
        let end = k.saturating_add(factor.max(1)).min(steps);
        let next = self.time(end, steps);
        let exact = next - self.time(k, steps);
        let nominal = (end - k.min(end)) as f64 * self.step;
        if constant && exact >= nominal * (1.0 - WHOLE_RATIO_TOLERANCE) {
            (nominal, next)
        } else {
            (exact, next)
        }
    }
}

#[derive(Clone, Debug, PartialEq, Error)]
pub enum ExperimentError {
    #[error("the start time {} is not a finite number", crate::human::Human(*.0))]
    Start(f64),
    #[error("the step size must be a positive number, got {}", crate::human::Human(*.0))]
    Step(f64),
    #[error("the stop time {} must be after the start time {}", crate::human::Human(*stop), crate::human::Human(*start))]
    Stop { start: f64, stop: f64 },
    #[error(
        "the interval from {} to {} is {} steps of {}, more than the 2^53 \
         steps whose number an f64 counts exactly; choose a larger step",
        crate::human::Human(*start), crate::human::Human(*stop), crate::human::Human(*ratio), crate::human::Human(*step)
    )]
    TooManySteps {
        start: f64,
        stop: f64,
        step: f64,
        ratio: f64,
    },
    #[error(
        "the step size {} is too small for times around {}: consecutive \
         communication points would not be distinct doubles",
        crate::human::Human(*step), crate::human::Human(*time)
    )]
    StepTooSmall { step: f64, time: f64 },
    #[error(
        "--output-interval {} is not a whole multiple of the step {}; the \
         nearest that are: {} and {}",
        crate::human::Human(*interval), crate::human::Human(*step), crate::human::Human(*below), crate::human::Human(*above)
    )]
    OutputInterval {
        interval: f64,
        step: f64,
        below: f64,
        above: f64,
    },
}

/// The values exchanged at one communication point: every output of every component, in
/// slots by type.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Values {
    pub real: Vec<f64>,
    pub integer: Vec<i32>,
    pub boolean: Vec<bool>,
    /// FMI 3.0 Int64/UInt64 outputs; empty in every FMI 1.0/2.0 run.
    pub integer64: Vec<i128>,
    /// String and Binary variables recorded (Binary as hexadecimal); empty unless a row
    /// shows one.
    pub text: Vec<String>,
}

/// Where one output lives in [`Values`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Slot {
    pub carrier: Carrier,
    pub index: usize,
}

impl Values {
    /// The value in `slot`; `None` for text, which has no [`Value`] (read `text`).
    pub fn get(&self, slot: Slot) -> Option<Value> {
        Some(match slot.carrier {
            Carrier::Real => Value::Real(self.real[slot.index]),
            Carrier::Integer => Value::Integer(self.integer[slot.index]),
            Carrier::Boolean => Value::Boolean(self.boolean[slot.index]),
            Carrier::Integer64 => Value::Integer64(self.integer64[slot.index]),
            Carrier::Text => return None,
        })
    }
}

/// Receives one row per communication point.
pub trait Observer {
    fn record(&mut self, time: f64, values: &Values) -> std::io::Result<()>;
}

#[derive(Debug, Error)]
pub enum RunError {
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
    #[error("{file}: the system has {expected} components but {given} slaves were given")]
    SlaveCount {
        file: String,
        expected: usize,
        given: usize,
    },
    #[error("at t = {}: {source}", crate::human::Human(*time))]
    Slave {
        time: f64,
        /// Rows recorded before the failure; they stay valid.
        rows: u64,
        #[source]
        source: SlaveError,
    },
    #[error("at t = {}: writing the results failed: {source}", crate::human::Human(*time))]
    Observer {
        time: f64,
        rows: u64,
        #[source]
        source: std::io::Error,
    },
}

impl RunError {
    /// Rows recorded before the run stopped (zero when it never started).
    pub fn rows(&self) -> u64 {
        match self {
            RunError::Slave { rows, .. } | RunError::Observer { rows, .. } => *rows,
            _ => 0,
        }
    }
}

#[derive(Debug)]
struct GetCall {
    component: usize,
    carrier: Carrier,
    vrs: Vec<u32>,
    slots: Range<usize>,
    /// Outputs passed along connections must be finite (a NaN would propagate silently);
    /// variables only recorded are written as the FMU gives them.
    check_finite: bool,
}

/// A connected input whose column shows the value it is set to (with a scenario's action
/// applied) instead of its source's: [`Plan::echo_inputs`].
#[derive(Clone, Copy, Debug)]
struct Echo {
    input: VarRef,
    vr: u32,
    /// The output driving it, and that output's component.
    source: Slot,
    source_component: usize,
    /// Where its column's value is kept.
    slot: Slot,
}

#[derive(Debug)]
struct SetCall {
    component: usize,
    carrier: Carrier,
    vrs: Vec<u32>,
    sources: Vec<usize>,
    /// Per input, whether it is a continuous Real (the only inputs given derivatives).
    continuous: Vec<bool>,
    /// Per input, the component whose output drives it, for [`Plan::set_rates`].
    source_components: Vec<usize>,
    /// The call is made at the base points `k` that are multiples of this (and at the
    /// last): the least common multiple of the step factors of the components at either
    /// end of its connections, where both have just completed a step. 1: every point.
    period: u64,
}

impl SetCall {
    /// Whether the call is made at base point `k` of `steps`.
    fn due(&self, (k, steps): (u64, u64)) -> bool {
        self.period <= 1 || k.is_multiple_of(self.period) || k >= steps
    }
}

/// The least common multiple of two positive integers.
fn lcm(a: u64, b: u64) -> u64 {
    fn gcd(a: u64, b: u64) -> u64 {
        if b == 0 {
            a
        } else {
            gcd(b, a % b)
        }
    }
    a / gcd(a, b) * b
}

/// Input extrapolation ([`Plan::set_extrapolation`]): the continuous Real inputs of a slave
/// that can interpolate inputs get, after their value at `t_k`, the derivatives at `t_k` of
/// the polynomial through the values exchanged at the last `order` points and `t_k`.
#[derive(Debug, Default)]
struct Extrapolation {
    /// 0 holds every input (no derivative call at all), 1 linear, 2 quadratic.
    order: u8,
    /// The time of the point being exchanged; `None` outside the step loop (no
    /// derivatives in initialization or after the last step).
    now: Option<f64>,
    /// The real store at the last two points, newest first, and their times; `known` of
    /// them are filled.
    past: [Vec<f64>; 2],
    times: [f64; 2],
    known: usize,
    /// Per component, whether its slave takes input derivatives (asked at the start of a
    /// run).
    interpolates: Vec<bool>,
    /// The memory above as [`Extrapolation::checkpoint`] saved it.
    saved_past: [Vec<f64>; 2],
    saved_times: [f64; 2],
    saved_known: usize,
    /// Per component, how many orders of derivatives of its Real outputs the slave
    /// computes itself and the extrapolation uses instead of the polynomial's (its
    /// `maxOutputDerivativeOrder`, at most `order`).
    provided: Vec<u8>,
    /// Per real slot, the derivatives of orders 1 and 2 its slave gave at the current
    /// point, and how many of them it gave there.
    own: [Vec<f64>; 2],
    own_orders: Vec<u8>,
    /// The call's arrays, sized before the loop for the longest real set or get.
    vrs: Vec<u32>,
    orders: Vec<i32>,
    values: Vec<f64>,
}

impl Extrapolation {
    /// Ready for a run over `slaves` with a real store of `reals` slots.
    fn start(&mut self, slaves: &[Box<dyn Slave>], reals: usize, longest: usize) {
        self.now = None;
        self.known = 0;
        if self.order == 0 {
            return;
        }
        self.interpolates = slaves.iter().map(|s| s.can_interpolate_inputs()).collect();
        self.provided = slaves
            .iter()
            .map(|s| s.max_output_derivative_order().min(u32::from(self.order)) as u8)
            .collect();
        self.own = [vec![0.0; reals], vec![0.0; reals]];
        self.own_orders = vec![0; reals];
        self.past = [vec![0.0; reals], vec![0.0; reals]];
        self.saved_past = self.past.clone();
        self.vrs = vec![0; 2 * longest];
        self.orders = vec![0; 2 * longest];
        self.values = vec![0.0; 2 * longest];
    }

    /// Keeps the store of the point `t` for the next points' derivatives.
    fn remember(&mut self, t: f64, values: &Values) {
        if self.order == 0 {
            return;
        }
        self.past.swap(0, 1);
        self.past[0].copy_from_slice(&values.real);
        self.times = [t, self.times[0]];
        self.known = (self.known + 1).min(2);
    }

    /// Saves the memory of past points, so that points remembered after it can be
    /// forgotten ([`Extrapolation::rollback`]) when a step is retried.
    fn checkpoint(&mut self) {
        if self.order == 0 {
            return;
        }
        for (saved, past) in self.saved_past.iter_mut().zip(&self.past) {
            saved.copy_from_slice(past);
        }
        self.saved_times = self.times;
        self.saved_known = self.known;
    }

    /// Back to the memory [`Extrapolation::checkpoint`] saved.
    fn rollback(&mut self) {
        if self.order == 0 {
            return;
        }
        for (past, saved) in self.past.iter_mut().zip(&self.saved_past) {
            past.copy_from_slice(saved);
        }
        self.times = self.saved_times;
        self.known = self.saved_known;
    }

    /// After `call` read its outputs at the current point: the derivatives its slave
    /// computes of them, when it computes any (`fmi2GetRealOutputDerivatives`, orders 1 up
    /// to [`Extrapolation::provided`]), for the inputs they drive.
    fn fetch_derivatives(
        &mut self,
        call: &GetCall,
        slave: &mut dyn Slave,
    ) -> Result<(), SlaveError> {
        if self.now.is_none() || call.carrier != Carrier::Real {
            return Ok(());
        }
        let Some(&provided) = self.provided.get(call.component) else {
            return Ok(());
        };
        if provided == 0 {
            return Ok(());
        }
        let mut n = 0;
        for order in 1..=i32::from(provided) {
            for &vr in &call.vrs {
                self.vrs[n] = vr;
                self.orders[n] = order;
                n += 1;
            }
        }
        slave.get_real_output_derivatives(
            &self.vrs[..n],
            &self.orders[..n],
            &mut self.values[..n],
        )?;
        let count = call.vrs.len();
        for (i, slot) in call.slots.clone().enumerate() {
            for order in 0..usize::from(provided) {
                self.own[order][slot] = self.values[order * count + i];
            }
            self.own_orders[slot] = provided;
        }
        Ok(())
    }

    /// After `call`'s values were set: its derivatives, when its slave takes them: those
    /// the source computed itself where it did, else the polynomial's where there is a
    /// past to extrapolate from.
    fn set_derivatives(
        &mut self,
        call: &SetCall,
        slave: &mut dyn Slave,
        values: &Values,
    ) -> Result<(), SlaveError> {
        let Some(t) = self.now else {
            return Ok(());
        };
        let wanted = usize::from(self.order);
        if wanted == 0 || !self.interpolates[call.component] {
            return Ok(());
        }
        let polynomial = wanted.min(self.known);
        let (t1, t2) = (self.times[0], self.times[1]);
        let mut n = 0;
        for ((&vr, &s), _) in call
            .vrs
            .iter()
            .zip(&call.sources)
            .zip(&call.continuous)
            .filter(|(_, &c)| c)
        {
            let (mut first, mut second) = (None, None);
            if polynomial >= 1 {
                let (u0, u1) = (values.real[s], self.past[0][s]);
                let h1 = t - t1;
                // Newton's divided differences through (t, u0), (t1, u1) [, (t2, u2)].
                let f01 = (u0 - u1) / h1;
                if polynomial == 1 {
                    first = Some(f01);
                } else {
                    let f12 = (u1 - self.past[1][s]) / (t1 - t2);
                    let f012 = (f01 - f12) / (t - t2);
                    first = Some(f01 + f012 * h1);
                    second = Some(2.0 * f012);
                }
            }
            let own = self.own_orders.get(s).copied().unwrap_or(0);
            if own >= 1 {
                first = Some(self.own[0][s]);
            }
            if own >= 2 {
                second = Some(self.own[1][s]);
            }
            for (order, value) in [(1, first), (2, second)] {
                if let Some(value) = value {
                    self.vrs[n] = vr;
                    self.orders[n] = order;
                    self.values[n] = value;
                    n += 1;
                }
            }
        }
        if n == 0 {
            return Ok(());
        }
        slave.set_real_input_derivatives(&self.vrs[..n], &self.orders[..n], &self.values[..n])
    }
}

#[derive(Debug)]
enum Call {
    Get(GetCall),
    Set(SetCall),
}

impl Call {
    /// The call, unless it is a get that `keep` refuses.
    fn filter_get(&self, keep: impl Fn(&GetCall) -> bool) -> Option<&Call> {
        match self {
            Call::Get(g) if !keep(g) => None,
            call => Some(call),
        }
    }
}

/// The exchange laid out as calls over index tables.
#[derive(Debug)]
pub struct Plan {
    calls: Vec<Call>,
    slots: Vec<(VarRef, Slot)>,
    /// Per real slot, the output's name, for the message when it is not finite.
    real_names: Vec<(usize, String)>,
    /// Variables recorded that the exchange does not read (parameters, locals, unconnected
    /// inputs, ...), read once per recorded row, after the exchange.
    reads: Vec<GetCall>,
    /// Their slots, after the exchange's.
    read_slots: Vec<(VarRef, Slot)>,
    pub(crate) template: Values,
    set_buffers: (Vec<f64>, Vec<i32>, Vec<bool>, Vec<i128>),
    extrapolation: Extrapolation,
    /// Whether some slave holds its sets back during the run ([`Slave::hold_sets`]): only
    /// then must a call on one slave be preceded by flushing the others, which would make
    /// an exchange cost the square of the number of slaves.
    holding: bool,
    /// The run's [`NonFinite`] policy, set by [`Plan::start`].
    non_finite: NonFinite,
    /// The step factors the set calls were split for ([`Plan::set_rates`]); empty: all 1.
    rates: Vec<u64>,
    /// The base point being exchanged and the run's last, which decide which set calls
    /// are due ([`SetCall::due`]); (0, 0), where every call is due, outside a multirate run.
    point: (u64, u64),
    /// A scenario's actions in force ([`crate::scenario`]), applied to what the exchange
    /// reads and sets.
    modifiers: crate::scenario::Modifiers,
    /// The algebraic loops' iteration, when the system has loops.
    loops: Option<loops::Loops>,
    /// Connected inputs recorded as set ([`Plan::echo_inputs`]); empty without a scenario
    /// acting on one.
    echoes: Vec<Echo>,
}

impl Plan {
    /// How many Real outputs the exchange reads at each point: what `--adaptive` compares.
    pub fn exchanged_reals(&self) -> usize {
        self.slots
            .iter()
            .filter(|(_, s)| s.carrier == Carrier::Real)
            .count()
    }

    pub fn new(system: &System) -> Plan {
        const CARRIERS: [Carrier; 4] = [
            Carrier::Real,
            Carrier::Integer,
            Carrier::Boolean,
            Carrier::Integer64,
        ];
        let ci = |c: Carrier| match c {
            Carrier::Real => 0,
            Carrier::Integer => 1,
            Carrier::Boolean => 2,
            Carrier::Integer64 => 3,
            // The exchange carries no text (String types have no carrier there).
            Carrier::Text => 4,
        };
        let mut calls = Vec::new();
        let mut slots: Vec<(VarRef, Slot)> = Vec::new();
        let mut counts = [0usize; 5];
        let mut longest = [0usize; 5];
        // Torn inputs, whose source is read later in the exchange: (call, entry, source).
        let mut later: Vec<(usize, usize, VarRef)> = Vec::new();
        // One pass in schedule order: outputs get slots in the order they are read, so each
        // get call fills one contiguous range, and a set's sources always have their slots
        // already, since the schedule reads every output before setting what it drives.
        for exchange in &system.schedule {
            for carrier in CARRIERS {
                match exchange {
                    Exchange::Get { component, outputs } => {
                        let begin = counts[ci(carrier)];
                        let mut vrs = Vec::new();
                        for &o in outputs {
                            let r = VarRef {
                                component: *component,
                                variable: o,
                            };
                            let v = system.variable(r);
                            if v.var_type.carrier() == Some(carrier) {
                                vrs.push(v.value_reference);
                                slots.push((
                                    r,
                                    Slot {
                                        carrier,
                                        index: counts[ci(carrier)],
                                    },
                                ));
                                counts[ci(carrier)] += 1;
                            }
                        }
                        if !vrs.is_empty() {
                            calls.push(Call::Get(GetCall {
                                component: *component,
                                carrier,
                                vrs,
                                slots: begin..counts[ci(carrier)],
                                check_finite: true,
                            }));
                        }
                    }
                    Exchange::Set { component, inputs } => {
                        let mut vrs = Vec::new();
                        let mut sources = Vec::new();
                        let mut continuous = Vec::new();
                        let mut source_components = Vec::new();
                        for &i in inputs {
                            let to = VarRef {
                                component: *component,
                                variable: i,
                            };
                            let v = system.variable(to);
                            let link = system.links.iter().find(|l| l.to == to);
                            let source = link
                                .and_then(|l| slots.iter().find(|(r, _)| *r == l.from))
                                .map(|(_, s)| s.index)
                                .or_else(|| {
                                    let torn = link.filter(|l| system.torn.contains(l))?;
                                    if v.var_type.carrier() == Some(carrier) {
                                        later.push((calls.len(), sources.len(), torn.from));
                                    }
                                    Some(usize::MAX)
                                });
                            if let (true, Some(source), Some(link)) =
                                (v.var_type.carrier() == Some(carrier), source, link)
                            {
                                vrs.push(v.value_reference);
                                sources.push(source);
                                source_components.push(link.from.component);
                                continuous.push(
                                    carrier == Carrier::Real
                                        && v.variability
                                            == model_description::table::Variability::Continuous,
                                );
                            }
                        }
                        if !vrs.is_empty() {
                            longest[ci(carrier)] = longest[ci(carrier)].max(vrs.len());
                            calls.push(Call::Set(SetCall {
                                component: *component,
                                carrier,
                                vrs,
                                sources,
                                continuous,
                                source_components,
                                period: 1,
                            }));
                        }
                    }
                }
            }
        }
        for (call, entry, from) in later {
            if let (Call::Set(set), Some((_, slot))) =
                (&mut calls[call], slots.iter().find(|(r, _)| *r == from))
            {
                set.sources[entry] = slot.index;
            }
        }
        let loops = loops::Loops::new(system, &slots);
        let real_names = slots
            .iter()
            .filter(|(_, s)| s.carrier == Carrier::Real)
            .map(|(r, s)| (s.index, system.variable(*r).name.clone()))
            .collect();
        Plan {
            calls,
            slots,
            real_names,
            reads: Vec::new(),
            read_slots: Vec::new(),
            template: Values {
                real: vec![0.0; counts[0]],
                integer: vec![0; counts[1]],
                boolean: vec![false; counts[2]],
                integer64: vec![0; counts[3]],
                text: Vec::new(),
            },
            set_buffers: (
                vec![0.0; longest[0]],
                vec![0; longest[1]],
                vec![false; longest[2]],
                vec![0; longest[3]],
            ),
            extrapolation: Extrapolation::default(),
            holding: false,
            non_finite: NonFinite::Stop,
            loops,
            rates: Vec::new(),
            point: (0, 0),
            modifiers: crate::scenario::Modifiers::default(),
            echoes: Vec::new(),
        }
    }

    /// Gives each of `inputs` that a connection drives a slot of its own, which holds, after
    /// each exchange, the value the exchange sets on it: its source's value with the
    /// scenario's action in force applied, updated where the connection passes a value
    /// (at every point, or with several rates at its transfers) and held in between. Its
    /// column ([`Plan::slot`]) is then what the FMU was given. To be called before the
    /// recorded columns are laid out; with no action in force the value is the source's,
    /// bit for bit.
    pub fn echo_inputs(&mut self, system: &System, inputs: &[VarRef]) {
        for &input in inputs {
            if self.echoes.iter().any(|e| e.input == input) {
                continue;
            }
            let Some(link) = system.links.iter().find(|l| l.to == input) else {
                continue;
            };
            let Some(source) = self
                .slots
                .iter()
                .find(|(r, _)| *r == link.from)
                .map(|(_, s)| *s)
            else {
                continue;
            };
            let index = match source.carrier {
                Carrier::Real => {
                    self.template.real.push(0.0);
                    self.template.real.len()
                }
                Carrier::Integer => {
                    self.template.integer.push(0);
                    self.template.integer.len()
                }
                Carrier::Boolean => {
                    self.template.boolean.push(false);
                    self.template.boolean.len()
                }
                Carrier::Integer64 => {
                    self.template.integer64.push(0);
                    self.template.integer64.len()
                }
                // No connection carries text, so no exchanged slot is one.
                Carrier::Text => continue,
            } - 1;
            self.echoes.push(Echo {
                input,
                vr: system.variable(input).value_reference,
                source,
                source_component: link.from.component,
                slot: Slot {
                    carrier: source.carrier,
                    index,
                },
            });
        }
    }

    /// The echoed inputs' values after an exchange: where the connection passes a value
    /// at this point, the value the set call gives the input (the same source slot and
    /// action as [`Plan::set`], which under Jacobi runs after the row, from these values);
    /// elsewhere the value it holds.
    fn fill_echoes(&self, values: &mut Values) {
        let (k, steps) = self.point;
        let factor = |c: usize| self.rates.get(c).copied().unwrap_or(1).max(1);
        for e in &self.echoes {
            let period = lcm(factor(e.input.component), factor(e.source_component));
            if !(period <= 1 || k.is_multiple_of(period) || k >= steps) {
                continue;
            }
            let op = self
                .modifiers
                .inputs
                .iter()
                .find(|(c, vr, _)| *c == e.input.component && *vr == e.vr)
                .map(|(_, _, op)| *op);
            let (from, to) = (e.source.index, e.slot.index);
            match e.source.carrier {
                Carrier::Real => {
                    let v = values.real[from];
                    values.real[to] = op.map_or(v, |op| op.real(v));
                }
                Carrier::Integer => {
                    let v = values.integer[from];
                    values.integer[to] = op.map_or(v, |op| op.integer(v));
                }
                Carrier::Boolean => {
                    let v = values.boolean[from];
                    values.boolean[to] = op.map_or(v, |op| op.boolean(v));
                }
                Carrier::Integer64 => {
                    let v = values.integer64[from];
                    values.integer64[to] = op.map_or(v, |op| op.integer64(v));
                }
                Carrier::Text => {}
            }
        }
    }

    /// The scenario's actions on the outputs `call` just read, in place in the store.
    fn modify_outputs(&self, call: &GetCall, values: &mut Values) {
        for (r, op) in &self.modifiers.outputs {
            if r.component != call.component {
                continue;
            }
            let Some((_, slot)) = self.slots.iter().find(|(s, _)| s == r) else {
                continue;
            };
            if slot.carrier != call.carrier || !call.slots.contains(&slot.index) {
                continue;
            }
            match slot.carrier {
                Carrier::Real => values.real[slot.index] = op.real(values.real[slot.index]),
                Carrier::Integer => {
                    values.integer[slot.index] = op.integer(values.integer[slot.index])
                }
                Carrier::Boolean => {
                    values.boolean[slot.index] = op.boolean(values.boolean[slot.index])
                }
                Carrier::Integer64 => {
                    values.integer64[slot.index] = op.integer64(values.integer64[slot.index])
                }
                // A scenario acts on no String variable (refused when it is read).
                Carrier::Text => {}
            }
        }
    }

    /// The position in `call` of each driven input the scenario acts on, with its action.
    fn input_ops<'a>(
        modifiers: &'a crate::scenario::Modifiers,
        call: &'a SetCall,
    ) -> impl Iterator<Item = (usize, crate::scenario::Op)> + 'a {
        modifiers
            .inputs
            .iter()
            .filter(move |(c, _, _)| *c == call.component)
            .filter_map(move |(_, vr, op)| call.vrs.iter().position(|v| v == vr).map(|i| (i, *op)))
    }

    /// Lays the set calls out for components stepping every `factors[i]` base steps
    /// (missing: 1): each call is split into one per period, the least common multiple of
    /// its target's and each source's factor, keeping its place in the exchange order. With
    /// every factor 1 the calls stay as [`Plan::new`] made them.
    pub fn set_rates(&mut self, factors: &[u64]) {
        let factor = |i: usize| factors.get(i).copied().unwrap_or(1).max(1);
        let trivial = |f: &[u64]| f.iter().all(|&x| x <= 1);
        if self.rates == factors || (trivial(factors) && trivial(&self.rates)) {
            return;
        }
        self.rates = factors.to_vec();
        let calls = std::mem::take(&mut self.calls);
        for call in calls {
            let set = match call {
                Call::Set(set) => set,
                get => {
                    self.calls.push(get);
                    continue;
                }
            };
            let periods: Vec<u64> = set
                .source_components
                .iter()
                .map(|&from| lcm(factor(set.component), factor(from)))
                .collect();
            let mut distinct: Vec<u64> = Vec::new();
            for &p in &periods {
                if !distinct.contains(&p) {
                    distinct.push(p);
                }
            }
            for period in distinct {
                let pick = |i: &usize| periods[*i] == period;
                let members: Vec<usize> = (0..periods.len()).filter(pick).collect();
                self.calls.push(Call::Set(SetCall {
                    component: set.component,
                    carrier: set.carrier,
                    vrs: members.iter().map(|&i| set.vrs[i]).collect(),
                    sources: members.iter().map(|&i| set.sources[i]).collect(),
                    continuous: members.iter().map(|&i| set.continuous[i]).collect(),
                    source_components: members.iter().map(|&i| set.source_components[i]).collect(),
                    period,
                }));
            }
        }
    }

    /// Input extrapolation of `order` 0 (hold: no derivative is ever passed, the default),
    /// 1 (linear) or 2 (quadratic) for the runs made with this plan: at each communication
    /// point after the first, every continuous Real input of a slave that can interpolate
    /// inputs ([`Slave::can_interpolate_inputs`]) is given, after its value, the derivatives
    /// (`fmi2SetRealInputDerivatives`, orders 1 to `order`) at that point of the polynomial
    /// through the values its source had at the last `order` points and this one; at the
    /// second point, where only one past value exists, order 1. Other slaves get the held
    /// value. Larger orders are taken as 2.
    pub fn set_extrapolation(&mut self, order: u8) {
        self.extrapolation.order = order.min(2);
    }

    /// How the runs made with this plan iterate the system's algebraic loops.
    pub fn set_loops(&mut self, settings: loops::LoopSettings) {
        if let Some(l) = &mut self.loops {
            l.settings = settings;
        }
    }

    /// Whether the system has algebraic loops, which the Gauss-Seidel exchange iterates.
    pub fn has_loops(&self) -> bool {
        self.loops.is_some()
    }

    /// Ready for a run over `slaves`: the extrapolation's memory cleared, and sets allowed
    /// to wait for the next call on their slave (one message per slave and step when
    /// isolated), after which every call on another slave and every row is preceded by a
    /// flush.
    pub(crate) fn start(&mut self, slaves: &mut [Box<dyn Slave>], non_finite: NonFinite) {
        self.non_finite = non_finite;
        let longest_get = self
            .calls
            .iter()
            .filter_map(|c| match c {
                Call::Get(g) if g.carrier == Carrier::Real => Some(g.vrs.len()),
                _ => None,
            })
            .max()
            .unwrap_or(0);
        let (reals, longest) = (
            self.template.real.len(),
            self.set_buffers.0.len().max(longest_get),
        );
        self.extrapolation.start(slaves, reals, longest);
        self.holding = false;
        for slave in slaves.iter_mut() {
            self.holding |= slave.hold_sets(true);
        }
    }

    /// The slot holding an output, or, for a connected input, the slot of the output
    /// driving it.
    pub fn slot(&self, system: &System, r: VarRef) -> Option<Slot> {
        let direct = self.slots.iter().find(|(s, _)| *s == r).map(|(_, s)| *s);
        let echoed = || self.echoes.iter().find(|e| e.input == r).map(|e| e.slot);
        direct.or_else(echoed).or_else(|| {
            let from = system.links.iter().find(|l| l.to == r)?.from;
            self.slots.iter().find(|(s, _)| *s == from).map(|(_, s)| *s)
        })
    }

    /// Gives every variable of `refs` a slot: an output or connected input the one the
    /// exchange fills, any other variable a new one, read by an extra get call per
    /// component and type at every recorded row, right after the exchange (so its value
    /// belongs to the same instant as the row's outputs; String and Binary ones as text).
    /// Returns the slots in the order of `refs`.
    pub fn add_reads(&mut self, system: &System, refs: &[VarRef]) -> Vec<Slot> {
        const CARRIERS: [Carrier; 5] = [
            Carrier::Real,
            Carrier::Integer,
            Carrier::Boolean,
            Carrier::Integer64,
            Carrier::Text,
        ];
        let mut pending: Vec<VarRef> = Vec::new();
        for &r in refs {
            if self.slot(system, r).is_some() || pending.contains(&r) {
                continue;
            }
            pending.push(r);
        }
        // One call per component and type, over a contiguous range of new slots.
        let mut components: Vec<usize> = pending.iter().map(|r| r.component).collect();
        components.dedup();
        components.sort_unstable();
        components.dedup();
        for component in components {
            for carrier in CARRIERS {
                let members: Vec<VarRef> = pending
                    .iter()
                    .copied()
                    .filter(|r| {
                        r.component == component
                            && system.variable(*r).var_type.recorded_carrier() == carrier
                    })
                    .collect();
                if members.is_empty() {
                    continue;
                }
                let store_len = |v: &mut Values| match carrier {
                    Carrier::Real => {
                        v.real.extend(std::iter::repeat_n(0.0, members.len()));
                        v.real.len()
                    }
                    Carrier::Integer => {
                        v.integer.extend(std::iter::repeat_n(0, members.len()));
                        v.integer.len()
                    }
                    Carrier::Boolean => {
                        v.boolean.extend(std::iter::repeat_n(false, members.len()));
                        v.boolean.len()
                    }
                    Carrier::Integer64 => {
                        v.integer64.extend(std::iter::repeat_n(0, members.len()));
                        v.integer64.len()
                    }
                    Carrier::Text => {
                        v.text
                            .extend(std::iter::repeat_n(String::new(), members.len()));
                        v.text.len()
                    }
                };
                let end = store_len(&mut self.template);
                let begin = end - members.len();
                for (i, r) in members.iter().enumerate() {
                    self.read_slots.push((
                        *r,
                        Slot {
                            carrier,
                            index: begin + i,
                        },
                    ));
                }
                self.reads.push(GetCall {
                    component,
                    carrier,
                    vrs: members
                        .iter()
                        .map(|r| system.variable(*r).value_reference)
                        .collect(),
                    slots: begin..end,
                    check_finite: false,
                });
            }
        }
        refs.iter()
            .filter_map(|&r| {
                self.slot(system, r).or_else(|| {
                    self.read_slots
                        .iter()
                        .find(|(s, _)| *s == r)
                        .map(|(_, slot)| *slot)
                })
            })
            .collect()
    }

    /// Whether `component` has just completed a step at the current point (or the run is
    /// not multirate): only then are its outputs read, so that a component inside a
    /// longer step shows the values of its last point rather than those of the step's end,
    /// which it already holds.
    fn completed(&self, component: usize) -> bool {
        let (k, steps) = self.point;
        let factor = self.rates.get(component).copied().unwrap_or(1);
        factor <= 1 || k.is_multiple_of(factor) || k >= steps
    }

    /// The extra reads of [`Plan::add_reads`].
    fn read_recorded(
        &self,
        slaves: &mut [Box<dyn Slave>],
        values: &mut Values,
    ) -> Result<(), SlaveError> {
        for call in self.reads.iter().filter(|c| self.completed(c.component)) {
            if self.holding {
                flush_others(slaves, call.component)?;
            }
            self.get(call, slaves, values)?;
        }
        Ok(())
    }

    /// Every output with its slot, in the system's component and variable order.
    pub fn outputs(&self) -> Vec<(VarRef, Slot)> {
        let mut all = self.slots.clone();
        all.sort_by_key(|(r, _)| *r);
        all
    }

    fn get(
        &self,
        call: &GetCall,
        slaves: &mut [Box<dyn Slave>],
        values: &mut Values,
    ) -> Result<(), SlaveError> {
        let slave = &mut slaves[call.component];
        match call.carrier {
            Carrier::Real => {
                let out = &mut values.real[call.slots.clone()];
                slave.get_real(&call.vrs, out)?;
                if !call.check_finite || self.non_finite == NonFinite::Continue {
                    return Ok(());
                }
                if let Some(bad) = out.iter().position(|v| !v.is_finite()) {
                    let index = call.slots.start + bad;
                    let value = out[bad];
                    let name = self
                        .real_names
                        .iter()
                        .find(|(i, _)| *i == index)
                        .map(|(_, n)| n.as_str())
                        .unwrap_or("?");
                    return Err(SlaveError {
                        slave: slave.name().to_string(),
                        call: slave.fmi_version().call("fmi2GetReal"),
                        status: if value.is_nan() {
                            "a NaN output".into()
                        } else {
                            "an infinite output".into()
                        },
                        message: format!("{name} = {value}"),
                    });
                }
                Ok(())
            }
            Carrier::Integer => {
                slave.get_integer(&call.vrs, &mut values.integer[call.slots.clone()])
            }
            Carrier::Boolean => {
                slave.get_boolean(&call.vrs, &mut values.boolean[call.slots.clone()])
            }
            Carrier::Integer64 => {
                slave.get_integer64(&call.vrs, &mut values.integer64[call.slots.clone()])
            }
            Carrier::Text => slave.get_text(&call.vrs, &mut values.text[call.slots.clone()]),
        }
    }

    fn set(
        call: &SetCall,
        slaves: &mut [Box<dyn Slave>],
        values: &Values,
        buffers: &mut (Vec<f64>, Vec<i32>, Vec<bool>, Vec<i128>),
        extrapolation: &mut Extrapolation,
        modifiers: &crate::scenario::Modifiers,
    ) -> Result<(), SlaveError> {
        let slave = &mut slaves[call.component];
        let n = call.vrs.len();
        match call.carrier {
            Carrier::Real => {
                let buf = &mut buffers.0[..n];
                for (b, &s) in buf.iter_mut().zip(&call.sources) {
                    *b = values.real[s];
                }
                for (i, op) in Self::input_ops(modifiers, call) {
                    buf[i] = op.real(buf[i]);
                }
                slave.set_real(&call.vrs, buf)?;
                extrapolation.set_derivatives(call, slave.as_mut(), values)
            }
            Carrier::Integer => {
                let buf = &mut buffers.1[..n];
                for (b, &s) in buf.iter_mut().zip(&call.sources) {
                    *b = values.integer[s];
                }
                for (i, op) in Self::input_ops(modifiers, call) {
                    buf[i] = op.integer(buf[i]);
                }
                slave.set_integer(&call.vrs, buf)
            }
            Carrier::Boolean => {
                let buf = &mut buffers.2[..n];
                for (b, &s) in buf.iter_mut().zip(&call.sources) {
                    *b = values.boolean[s];
                }
                for (i, op) in Self::input_ops(modifiers, call) {
                    buf[i] = op.boolean(buf[i]);
                }
                slave.set_boolean(&call.vrs, buf)
            }
            Carrier::Integer64 => {
                let buf = &mut buffers.3[..n];
                for (b, &s) in buf.iter_mut().zip(&call.sources) {
                    *b = values.integer64[s];
                }
                for (i, op) in Self::input_ops(modifiers, call) {
                    buf[i] = op.integer64(buf[i]);
                }
                slave.set_integer64(&call.vrs, buf)
            }
            // No connection carries text, so no set call is made of it.
            Carrier::Text => Ok(()),
        }
    }

    /// The Gauss-Seidel exchange: calls in schedule order, iterated until the system's
    /// algebraic loops converge ([`loops`]); no input is set on a component marked in
    /// `ended`.
    fn exchange_sequential(
        &mut self,
        slaves: &mut [Box<dyn Slave>],
        values: &mut Values,
        ended: Option<&[bool]>,
    ) -> Result<(), SlaveError> {
        match self.loops.take() {
            None => self.pass_sequential(slaves, values, ended),
            Some(mut loops) => {
                let result = loops.solve(self, slaves, values, ended);
                self.loops = Some(loops);
                result
            }
        }?;
        self.fill_echoes(values);
        Ok(())
    }

    /// One pass of the Gauss-Seidel exchange, in schedule order.
    fn pass_sequential(
        &mut self,
        slaves: &mut [Box<dyn Slave>],
        values: &mut Values,
        ended: Option<&[bool]>,
    ) -> Result<(), SlaveError> {
        // The schedule is moved out (three words), not the buffers and the extrapolation
        // beside it: moving those out and back copied some 400 bytes twice and dropped a
        // placeholder at every point, and nothing the loop calls reads the schedule.
        let calls = std::mem::take(&mut self.calls);
        let result = (|| {
            for call in &calls {
                match call {
                    Call::Get(g) if !self.completed(g.component) => {}
                    Call::Get(g) => {
                        if self.holding {
                            flush_others(slaves, g.component)?;
                        }
                        self.get(g, slaves, values)?;
                        self.modify_outputs(g, values);
                        self.extrapolation
                            .fetch_derivatives(g, slaves[g.component].as_mut())?;
                    }
                    Call::Set(s) if ended.is_some_and(|e| e[s.component]) => {}
                    Call::Set(s) if !s.due(self.point) => {}
                    Call::Set(s) => Self::set(
                        s,
                        slaves,
                        values,
                        &mut self.set_buffers,
                        &mut self.extrapolation,
                        &self.modifiers,
                    )?,
                }
            }
            Ok(())
        })();
        self.calls = calls;
        result
    }

    pub(crate) fn get_all(
        &mut self,
        slaves: &mut [Box<dyn Slave>],
        values: &mut Values,
    ) -> Result<(), SlaveError> {
        // As in `pass_sequential`: the schedule moves out, not the extrapolation.
        let calls = std::mem::take(&mut self.calls);
        let result = (|| {
            for call in &calls {
                if let Some(Call::Get(g)) = call.filter_get(|g| self.completed(g.component)) {
                    self.get(g, slaves, values)?;
                    self.modify_outputs(g, values);
                    self.extrapolation
                        .fetch_derivatives(g, slaves[g.component].as_mut())?;
                }
            }
            Ok(())
        })();
        self.calls = calls;
        result?;
        self.fill_echoes(values);
        Ok(())
    }

    pub(crate) fn set_all(
        &mut self,
        slaves: &mut [Box<dyn Slave>],
        values: &Values,
    ) -> Result<(), SlaveError> {
        // Disjoint fields, borrowed in place: nothing moves out and back.
        for call in &self.calls {
            match call {
                Call::Set(s) if s.due(self.point) => Self::set(
                    s,
                    slaves,
                    values,
                    &mut self.set_buffers,
                    &mut self.extrapolation,
                    &self.modifiers,
                )?,
                _ => {}
            }
        }
        Ok(())
    }
}

/// The outcome of every set held back ([`Slave::hold_sets`]).
fn flush_all(slaves: &mut [Box<dyn Slave>]) -> Result<(), SlaveError> {
    slaves.iter_mut().try_for_each(|s| s.flush())
}

/// The outcome of the sets held back on every slave but `component`, before a call on it
/// that could fail, so that failures surface in the order of the calls.
fn flush_others(slaves: &mut [Box<dyn Slave>], component: usize) -> Result<(), SlaveError> {
    for (i, slave) in slaves.iter_mut().enumerate() {
        if i != component {
            slave.flush()?;
        }
    }
    Ok(())
}

/// What a finished run did.
#[derive(Clone, Debug, PartialEq)]
pub struct Completed {
    pub rows: u64,
    /// The steps taken: all of the experiment's, unless a slave ended the run early.
    pub steps: u64,
    /// Set when a slave ended the simulation before the stop time.
    pub ended: Option<Ended>,
}

/// A slave that ended the simulation normally ([`StepOutcome::Terminated`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Ended {
    pub slave: String,
    /// The time of the last row: the time the slave reached, as it reported it, or the end
    /// of the step when it did not report one within the step.
    pub time: f64,
    /// What `fmi2LastSuccessfulTime` answered, when it answered at all.
    pub reported: Option<f64>,
    /// How the slave's FMI version names that answer (`fmi2LastSuccessfulTime`, FMI 3.0's
    /// `lastSuccessfulTime` of `fmi3DoStep`), for messages.
    pub reported_as: &'static str,
}

/// The order of `--extrapolation` (see [`Plan::set_extrapolation`]), as the command line
/// and the Python module read it.
pub fn parse_extrapolation(text: &str) -> Result<u8, String> {
    match text.trim() {
        "0" => Ok(0),
        "1" => Ok(1),
        "2" => Ok(2),
        _ => Err("must be 0 (hold), 1 (linear) or 2 (quadratic)".into()),
    }
}

/// How to run an experiment, beyond its grid.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunOptions {
    pub algorithm: Algorithm,
    /// Per component, in the system's order, the relative tolerance passed to
    /// `fmi2SetupExperiment` (`toleranceDefined` when `Some`); a component past the end of
    /// the list gets none.
    pub tolerances: Vec<Option<f64>>,
    /// A row every this many communication points, and at the stop time; 0 and 1 both mean
    /// every point. See [`Experiment::output_every`].
    pub output_every: u64,
    /// Unconnected inputs driven from a file: set in initialization mode at the start time
    /// and at every later communication point before the exchange.
    pub inputs: crate::inputs::ExternalInputs,
    /// Pass the nominal step to every `fmi2DoStep` instead of `t_{k+1} - t_k`
    /// ([`Experiment::step_size`]), for FMUs that refuse a step differing from it in its
    /// last bits.
    pub constant_step: bool,
    pub non_finite: NonFinite,
    /// A row also just before and just after each event inside a step of a slave that
    /// pauses at them ([`Slave::pause_at_events`]), as FMPy's `record_events`. For a system
    /// of one component: the others would be at the step's end.
    pub record_events: bool,
    /// Per component, in the system's order, how many base steps each of its steps spans
    /// (`--step-of`); missing or 1: every base step. See [`Plan::set_rates`] for when
    /// values pass between components of different factors.
    pub step_factors: Vec<u64>,
    /// Timed actions on the system's variables (`--scenario`), applied at the start of each
    /// point, after the inputs from a file.
    pub scenario: crate::scenario::Scenario,
}

impl Experiment {
    /// The number of communication steps per output row for an output interval `interval`,
    /// which must be a whole multiple of the step (by the same rule as the experiment's
    /// interval, [`is_whole`]); otherwise the error names the nearest multiples.
    pub fn output_every(&self, interval: f64) -> Result<u64, ExperimentError> {
        let step = self.step;
        self.multiple(interval)
            .map_err(|(below, above)| ExperimentError::OutputInterval {
                interval,
                step,
                below,
                above,
            })
    }

    /// How many steps `interval` is, when it is a whole number of them (by [`is_whole`]);
    /// otherwise the nearest multiples of the step below and above it, in few digits.
    pub fn multiple(&self, interval: f64) -> Result<u64, (f64, f64)> {
        let step = self.step;
        let ratio = interval / step;
        let nearest = ratio.round();
        if interval.is_finite() && nearest >= 1.0 && is_whole(ratio, nearest) {
            return Ok(nearest as u64);
        }
        let below = if ratio.is_finite() {
            ratio.floor().max(1.0)
        } else {
            1.0
        };
        let above = if ratio.is_finite() {
            (below + 1.0).max(ratio.ceil())
        } else {
            2.0
        };
        Err((tidy_multiple(below, step), tidy_multiple(above, step)))
    }
}

/// `n * step` in the fewest significant digits that still count as that multiple, so a
/// message can suggest `0.3` rather than `0.30000000000000004`.
fn tidy_multiple(n: f64, step: f64) -> f64 {
    let exact = n * step;
    (1..=17)
        .filter_map(|digits| format!("{exact:.*e}", digits - 1).parse::<f64>().ok())
        .find(|&v| is_whole(v / step, n))
        .unwrap_or(exact)
}

/// Initializes the slaves (one per component of `system`, in its order), runs the
/// experiment and records a row per communication point. On a slave's failure the run
/// stops: rows already recorded stay with the observer, and the error says which slave,
/// which call and at what time.
pub fn run(
    system: &System,
    slaves: &mut [Box<dyn Slave>],
    experiment: &Experiment,
    algorithm: Algorithm,
    observer: &mut dyn Observer,
) -> Result<Completed, RunError> {
    let options = RunOptions {
        algorithm,
        ..RunOptions::default()
    };
    run_with(
        system,
        slaves,
        &mut Plan::new(system),
        experiment,
        &options,
        observer,
    )
}

/// [`run`] with every option, over a `plan` made for `system` (with [`Plan::new`], and
/// [`Plan::add_reads`] for recorded variables the exchange does not read).
///
/// At each communication point `t_k`, in this order: the exchange (Gauss-Seidel: in
/// dependency order; Jacobi: every output read), then, at a recorded point, the extra
/// reads and the row; then (Jacobi) every input set; then `fmi2DoStep(t_k, t_{k+1} - t_k)`
/// on every slave. Inputs driven from a file ([`RunOptions::inputs`]) are set at the start
/// of the point, before the exchange, so that the exchange and the row see them.
///
/// A slave that ends the simulation during a step ([`StepOutcome::Terminated`]) ends the
/// run normally: the other slaves complete that step, every output is read once more (no
/// input is set on a slave that ended, FMI 2.0 allows only reads after `fmi2Discard`), and
/// a last row is recorded at the time the slave reached.
pub fn run_with(
    system: &System,
    slaves: &mut [Box<dyn Slave>],
    plan: &mut Plan,
    experiment: &Experiment,
    options: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<Completed, RunError> {
    let steps = experiment.steps()?;
    if slaves.len() != system.components.len() {
        return Err(RunError::SlaveCount {
            file: system.file.clone(),
            expected: system.components.len(),
            given: slaves.len(),
        });
    }
    let algorithm = options.algorithm;
    let every = options.output_every.max(1);
    let mut next_row = 0u64;
    let mut values = plan.template.clone();
    let mut rows = 0u64;
    let mut ended_slaves = vec![false; slaves.len()];
    // A copy whose buffers the loop fills: `options` is shared (a sweep runs it many times).
    let mut inputs = options.inputs.clone();
    let mut scenario = options.scenario.clone();
    scenario.rewind();
    plan.modifiers = crate::scenario::Modifiers::default();
    plan.start(slaves, options.non_finite);
    plan.set_rates(&options.step_factors);
    let factors: Vec<u64> = (0..slaves.len())
        .map(|i| options.step_factors.get(i).copied().unwrap_or(1).max(1))
        .collect();
    // Per slave, the step it starts at the current point (`None`: it is inside one).
    let mut spans: Vec<Option<(f64, f64)>> = vec![None; slaves.len()];
    // Every run says it: a slave reused from a run that recorded events must not pause.
    for slave in slaves.iter_mut() {
        slave.pause_at_events(options.record_events);
    }
    let result = (|| {
        let t0 = experiment.start;
        let at =
            |time: f64, rows: u64| move |source: SlaveError| RunError::Slave { time, rows, source };
        let record = |observer: &mut dyn Observer, time: f64, values: &Values, rows: u64| {
            observer
                .record(time, values)
                .map_err(|source| RunError::Observer { time, rows, source })
        };
        initialize(
            system,
            slaves,
            experiment,
            options,
            plan,
            &mut values,
            &mut inputs,
        )
        .map_err(at(t0, 0))?;
        for k in 0..=steps {
            let t = experiment.time(k, steps);
            // At t0 the inputs were set in initialization mode, to these very values.
            if k > 0 {
                inputs.apply(t, slaves).map_err(at(t, rows))?;
            }
            if k > 0 || !scenario.is_empty() {
                scenario
                    .apply(t, experiment.step, slaves, &mut plan.modifiers)
                    .map_err(at(t, rows))?;
                flush_all(slaves).map_err(at(t, rows))?;
            }
            plan.extrapolation.now = Some(t);
            plan.point = (k, steps);
            match algorithm {
                Algorithm::GaussSeidel => plan
                    .exchange_sequential(slaves, &mut values, None)
                    .map_err(at(t, rows))?,
                Algorithm::Jacobi => plan.get_all(slaves, &mut values).map_err(at(t, rows))?,
            }
            let recorded = k == next_row || k == steps;
            if recorded {
                plan.read_recorded(slaves, &mut values)
                    .map_err(at(t, rows))?;
            }
            let next = experiment.time(k + 1, steps);
            for (span, &factor) in spans.iter_mut().zip(&factors) {
                *span = k
                    .is_multiple_of(factor)
                    .then(|| experiment.span(k, factor, steps, options.constant_step));
            }
            // The steps go out before the row is written, each with its slave's held sets,
            // whose outcome the flush gives before the row, as in-process. Slaves in this
            // process hold nothing back and start no step ahead: two calls per slave and
            // point that would do nothing are not made.
            if plan.holding {
                if algorithm == Algorithm::GaussSeidel && k < steps {
                    start_steps(slaves, t, &spans);
                }
                flush_all(slaves).map_err(at(t, rows))?;
            }
            if recorded {
                record(observer, t, &values, rows)?;
                rows += 1;
                next_row += every;
            }
            if k == steps {
                break;
            }
            if algorithm == Algorithm::Jacobi {
                plan.set_all(slaves, &values).map_err(at(t, rows))?;
                start_steps(slaves, t, &spans);
                flush_all(slaves).map_err(at(t, rows))?;
            }
            plan.extrapolation.remember(t, &values);
            let mut ended = step_some(slaves, t, &spans, &mut ended_slaves).map_err(at(t, rows))?;
            if options.record_events {
                // The slave came back at an event: its row there, then on to the step's end.
                while ended.is_none() {
                    let Some(at_event) = slaves.iter().find_map(|s| s.paused_at()) else {
                        break;
                    };
                    match algorithm {
                        Algorithm::GaussSeidel => plan
                            .exchange_sequential(slaves, &mut values, None)
                            .map_err(at(at_event, rows))?,
                        Algorithm::Jacobi => plan
                            .get_all(slaves, &mut values)
                            .map_err(at(at_event, rows))?,
                    }
                    plan.read_recorded(slaves, &mut values)
                        .map_err(at(at_event, rows))?;
                    flush_all(slaves).map_err(at(at_event, rows))?;
                    record(observer, at_event, &values, rows)?;
                    rows += 1;
                    ended = step_all(slaves, at_event, next - at_event, next, &mut ended_slaves)
                        .map_err(at(at_event, rows))?;
                }
            }
            if let Some(end) = ended {
                let time = end.time;
                plan.extrapolation.now = None;
                // The last row reads every slave, wherever its own step ended.
                plan.point = (0, 0);
                match algorithm {
                    Algorithm::GaussSeidel => plan
                        .exchange_sequential(slaves, &mut values, Some(&ended_slaves))
                        .map_err(at(time, rows))?,
                    Algorithm::Jacobi => {
                        plan.get_all(slaves, &mut values).map_err(at(time, rows))?
                    }
                }
                plan.read_recorded(slaves, &mut values)
                    .map_err(at(time, rows))?;
                flush_all(slaves).map_err(at(time, rows))?;
                record(observer, time, &values, rows)?;
                rows += 1;
                for slave in slaves.iter_mut() {
                    slave.terminate().map_err(at(time, rows))?;
                }
                return Ok(Completed {
                    rows,
                    steps: k + 1,
                    ended: Some(end),
                });
            }
        }
        for slave in slaves.iter_mut() {
            slave.terminate().map_err(at(experiment.stop, rows))?;
        }
        Ok(Completed {
            rows,
            steps,
            ended: None,
        })
    })();
    plan.point = (0, 0);
    wind_up(slaves, &result);
    result
}

/// [`Slave::start_step`] on every slave that starts a step at `t` (`spans`: its step and
/// the point it leads to).
fn start_steps(slaves: &mut [Box<dyn Slave>], t: f64, spans: &[Option<(f64, f64)>]) {
    for (slave, span) in slaves.iter_mut().zip(spans) {
        if let Some((h, _)) = span {
            slave.start_step(t, *h);
        }
    }
}

/// After a run, whatever its end: when a slave failed, the others terminated (they may
/// still hold resources their terminate releases; the failing one may no longer accept the
/// call, and its answer would add nothing), and every slave back to sending each call.
pub(crate) fn wind_up<T>(slaves: &mut [Box<dyn Slave>], result: &Result<T, RunError>) {
    if let Err(RunError::Slave { source, .. }) = result {
        let failed = source.slave.clone();
        for slave in slaves.iter_mut().filter(|s| s.name() != failed) {
            let _ = slave.terminate();
        }
    }
    for slave in slaves.iter_mut() {
        let _ = slave.hold_sets(false);
    }
}

/// `fmi2DoStep(t, next - t)` on every slave. Those that end the simulation in it
/// ([`StepOutcome::Terminated`]) are marked in `ended`; the earliest end is returned, at
/// the time its slave reported if that lies within the step (1e-9 relative slack at its
/// end), else at `next`.
/// `fmi2DoStep(t, h)` on every slave; `next` is the point the step leads to, which a slave
/// that ends the run may not pass.
pub(crate) fn step_all(
    slaves: &mut [Box<dyn Slave>],
    t: f64,
    h: f64,
    next: f64,
    ended: &mut [bool],
) -> Result<Option<Ended>, SlaveError> {
    step_each(slaves, t, |_| Some((h, next)), ended)
}

/// [`step_all`] for slaves whose steps differ (`spans`: per slave, its step and the point
/// it leads to, or `None` inside a longer step of its own).
fn step_some(
    slaves: &mut [Box<dyn Slave>],
    t: f64,
    spans: &[Option<(f64, f64)>],
    ended: &mut [bool],
) -> Result<Option<Ended>, SlaveError> {
    step_each(slaves, t, |i| spans.get(i).copied().flatten(), ended)
}

/// `fmi2DoStep(t, step)` on each slave `span` gives a step and the point it leads to.
fn step_each(
    slaves: &mut [Box<dyn Slave>],
    t: f64,
    span: impl Fn(usize) -> Option<(f64, f64)>,
    ended: &mut [bool],
) -> Result<Option<Ended>, SlaveError> {
    let mut earliest: Option<Ended> = None;
    for (i, slave) in slaves.iter_mut().enumerate() {
        let Some((h, next)) = span(i) else {
            continue;
        };
        if let StepOutcome::Terminated { time: reported } = slave.do_step(t, h)? {
            ended[i] = true;
            let time = reported
                .filter(|&r| r >= t && r <= next + 1e-9 * next.abs().max(1.0))
                .unwrap_or(next);
            if earliest.as_ref().is_none_or(|e| time < e.time) {
                earliest = Some(Ended {
                    slave: slave.name().to_string(),
                    time,
                    reported,
                    reported_as: match slave.fmi_version() {
                        crate::slave::FmiVersion::Fmi1 => "fmiLastSuccessfulTime",
                        crate::slave::FmiVersion::Fmi2 => "fmi2LastSuccessfulTime",
                        crate::slave::FmiVersion::Fmi3 => "fmi3DoStep's lastSuccessfulTime",
                    },
                });
            }
        }
    }
    Ok(earliest)
}

/// Sets a component's parameters with one call per base type (before initialization mode,
/// where every parameter may be set).
pub(crate) fn set_parameters(
    slave: &mut dyn Slave,
    component: &crate::system::Component,
) -> Result<(), SlaveError> {
    let mut reals = (Vec::new(), Vec::new());
    let mut integers = (Vec::new(), Vec::new());
    let mut booleans = (Vec::new(), Vec::new());
    let mut wide = (Vec::new(), Vec::new());
    for (variable, value) in &component.parameters {
        let vr = component.model.variables[*variable].value_reference;
        match value {
            Value::Real(v) => {
                reals.0.push(vr);
                reals.1.push(*v);
            }
            Value::Integer(v) => {
                integers.0.push(vr);
                integers.1.push(*v);
            }
            Value::Boolean(v) => {
                booleans.0.push(vr);
                booleans.1.push(*v);
            }
            Value::Integer64(v) => {
                wide.0.push(vr);
                wide.1.push(*v);
            }
        }
    }
    if !reals.0.is_empty() {
        slave.set_real(&reals.0, &reals.1)?;
    }
    if !integers.0.is_empty() {
        slave.set_integer(&integers.0, &integers.1)?;
    }
    if !booleans.0.is_empty() {
        slave.set_boolean(&booleans.0, &booleans.1)?;
    }
    if !wide.0.is_empty() {
        slave.set_integer64(&wide.0, &wide.1)?;
    }
    if !component.text_parameters.is_empty() {
        let (vrs, texts): (Vec<u32>, Vec<String>) = component
            .text_parameters
            .iter()
            .map(|(variable, text)| {
                (
                    component.model.variables[*variable].value_reference,
                    text.clone(),
                )
            })
            .unzip();
        slave.set_text(&vrs, &texts)?;
    }
    Ok(())
}

fn initialize(
    system: &System,
    slaves: &mut [Box<dyn Slave>],
    experiment: &Experiment,
    options: &RunOptions,
    plan: &mut Plan,
    values: &mut Values,
    inputs: &mut crate::inputs::ExternalInputs,
) -> Result<(), SlaveError> {
    for (i, (slave, component)) in slaves.iter_mut().zip(&system.components).enumerate() {
        let tolerance = options.tolerances.get(i).copied().flatten();
        slave.setup_experiment(tolerance, experiment.start, Some(experiment.stop))?;
        set_parameters(slave.as_mut(), component)?;
        slave.enter_initialization_mode()?;
    }
    // In dependency order whatever the algorithm: initial values are consistent once
    // every input holds its source's initial output.
    // Inputs driven from a file first, so the initial outputs already reflect them.
    inputs.apply(experiment.start, slaves)?;
    flush_all(slaves)?;
    plan.exchange_sequential(slaves, values, None)?;
    flush_all(slaves)?;
    for slave in slaves.iter_mut() {
        slave.exit_initialization_mode()?;
    }
    Ok(())
}
