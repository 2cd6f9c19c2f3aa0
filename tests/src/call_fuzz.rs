//! Call-sequence fuzzing of one FMU through its C API: random sequences of FMI calls, legal
//! and illegal, with random arguments, each checked against the version's model of the
//! standard's state machine ([`crate::fmi_model`], [`crate::fmi3_model`]).
//!
//! This driver is one for both versions: batches of sessions of random length, each on a
//! fresh instance, now and then an instantiation that must be refused, the trace of the last
//! calls for the failure report, the statistics, and what every call is checked for: its
//! status is the one the model's verdict allows (`OK` for a legal call with valid
//! arguments, `Error` for an illegal call or an invalid argument, either where the standard
//! leaves the case open, never `Fatal`: only a panic gives it); what it logged fits its
//! status ([`Calls::check_log`]); the model then follows the FMU's answer. What the versions
//! do not share is each one's [`Calls`]: its calls and their arguments, what it checks of
//! their results, and its model (FMI 2.0: status queries, `fmi2Discard`,
//! `fmi2SetupExperiment`; FMI 3.0: out-arguments, the other interface types' functions).
//!
//! A crash or hang is caught by the parent process (`tests/tests/fuzz_calls.rs`), which runs
//! batches in children (`fmu_fuzz`).
//!
//! The arm's Model Exchange calls, both versions, are fuzzed by [`me`] against
//! [`crate::me_model`], with the same kinds of checks.
//!
//! Values the FMU may legitimately refuse later (a parameter other than its start value, a
//! non-finite or large input) make the instance *tainted*: initialization, steps and reads
//! may then fail, but must fail cleanly and never hand out a non-finite output. Reset, or
//! restoring an untainted FMU state, clears the taint.

pub mod fmi2;
pub mod fmi3;
pub mod me;

use std::collections::VecDeque;
use std::ffi::CString;
use std::fmt::Debug;

use crate::fmi_model::Verdict;
use crate::rng::Rng;
use crate::version::Version;

/// A model's state table: the state after a function returned a status in a state.
pub type Transition<F, S> = fn(F, S, i32) -> Option<S>;

/// One FMI version's part of the fuzzer: its calls, how a call's log is checked, and its
/// model of the standard's state machine.
pub trait Calls: Version + Sized {
    /// A variable, as this version's calls need it.
    type Var;
    /// The FMU's C functions.
    type Functions: Copy;
    /// The model's states of an instance.
    type ModelState: Copy + Debug + PartialEq;
    /// The model's rows of the state table.
    type Function: Copy + Debug;
    /// A live FMU state, as a session keeps it.
    type FmuState: Copy + Debug + PartialEq;
    /// What only this version's calls keep of a session.
    type SessionExtra;

    /// Where the model starts, and where `Reset` returns.
    const INSTANTIATED: Self::ModelState;
    /// The badness of orderly sessions.
    const ORDERLY_BADNESS: f64;
    /// The instantiation function, for the trace.
    const INSTANTIATE: &'static str;

    /// The standard's name of a status.
    const STATUS_NAME: fn(i32) -> Option<&'static str>;
    /// The model's state after `function` returned `status` in `state`; `None` for Fatal.
    const NEXT_STATE: Transition<Self::Function, Self::ModelState>;

    fn vars(fmu: &Self::Fmu) -> Vec<Self::Var>;
    fn log_categories(fmu: &Self::Fmu) -> Vec<String>;
    fn functions(fmu: &Self::Fmu) -> Self::Functions;
    /// The last messages of the instance's log, for the failure report.
    fn log_lines(inst: &Self::Instance) -> Vec<String>;

    /// One instantiation with arguments the FMU must refuse (the driver counts the call).
    fn refused_instantiation(fz: &mut Fuzzer<Self>) -> Result<(), String>;
    /// A new instance for a session (the driver counts the call).
    fn start_session(
        fz: &mut Fuzzer<Self>,
        name: &str,
        logging_on: bool,
    ) -> Result<Session<Self>, String>;
    /// One random call, legal or not (orderly sessions: mostly legal).
    fn one_call(fz: &mut Fuzzer<Self>, s: &mut Session<Self>) -> Result<(), String>;
    /// What is done with the session's live FMU states before its instance is freed.
    fn end_session(fz: &mut Fuzzer<Self>, s: &mut Session<Self>) -> Result<(), String>;
    /// Whether what the call logged since `s.logged` fits its `status`; moves `s.logged` on.
    fn check_log(
        fz: &Fuzzer<Self>,
        s: &mut Session<Self>,
        call: &str,
        status: i32,
    ) -> Result<(), String>;
}

// FMI 2.0 and FMI 3.0 number their statuses alike.
const OK: i32 = 0;
const DISCARD: i32 = 2;
const ERROR: i32 = 3;

/// What the model knows about the instance.
#[derive(Clone, Debug)]
pub struct Model<S> {
    state: S,
    /// The instance's current time, when the model can tell.
    time: Option<f64>,
    /// `Some(start)` once the start time was accepted (FMI 2.0: `fmi2SetupExperiment`;
    /// FMI 3.0: `fmi3EnterInitializationMode`).
    start: Option<f64>,
    stop: Option<f64>,
    tainted: bool,
}

impl<S> Model<S> {
    fn fresh(state: S) -> Model<S> {
        Model {
            state,
            time: None,
            start: None,
            stop: None,
            tainted: false,
        }
    }
}

/// The FMU under test: its package, its variables and its log categories.
pub struct Target<V: Calls> {
    fmu: V::Fmu,
    vars: Vec<V::Var>,
    categories: Vec<CString>,
}

impl<V: Calls> Target<V> {
    /// The packaged FMU `fmu` (a path below the packages' directory).
    pub fn load(fmu: &str) -> Self {
        let fmu = V::load(fmu);
        let categories = V::log_categories(&fmu)
            .into_iter()
            .map(|name| CString::new(name).unwrap())
            .collect();
        Target {
            vars: V::vars(&fmu),
            fmu,
            categories,
        }
    }
}

/// A serialized state this process produced, and what restoring it means.
#[derive(Clone)]
struct Blob<S> {
    bytes: Vec<u8>,
    model: Model<S>,
}

/// Counts of what a batch did, for the report.
#[derive(Clone, Debug, Default)]
pub struct Stats {
    pub calls: usize,
    pub ok: usize,
    pub error: usize,
    /// Always 0 for FMI 3.0: FMUs without Event Mode have no asynchronous step, so no
    /// `fmi3Discard`.
    pub discard: usize,
    pub instances: usize,
    pub steps_ok: usize,
}

const TRACE: usize = 40;

/// Bounds of an input value the model calls valid: small, finite, never refused.
const VALID_INPUT: f64 = 2.0;

/// Values no input or parameter of our FMUs takes.
const SPECIAL_REALS: [f64; 9] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e300,
    -1e300,
    f64::MAX,
    1e30,
    -0.0,
    5e-324,
];

pub struct Fuzzer<'a, V: Calls> {
    target: &'a Target<V>,
    f: V::Functions,
    rng: Rng,
    stats: Stats,
    trace: VecDeque<String>,
    blobs: Vec<Blob<V::ModelState>>,
    /// A buffer no FMU handed out, passed where an FMU state is expected: it must never be
    /// written.
    foreign: Box<[u64; 16]>,
    /// `FMU_FUZZ_TRACE` set: print every call as it is made (to find a hang).
    live_trace: bool,
    /// Scales the probability of every invalid argument and illegal call: 1 in chaotic
    /// sessions, [`Calls::ORDERLY_BADNESS`] in orderly ones (which reach long runs of steps).
    badness: f64,
}

pub struct Session<V: Calls> {
    inst: V::Instance,
    m: Model<V::ModelState>,
    /// Live FMU states of this instance, and the model at capture.
    states: Vec<(V::FmuState, Model<V::ModelState>)>,
    /// The log's message count at the last checked call.
    logged: usize,
    /// Whether an error must come with a logged error message (what else follows from it
    /// is the version's [`Calls::check_log`]).
    errors_logged: bool,
    v: V::SessionExtra,
}

impl<V: Calls> Session<V> {
    fn new(inst: V::Instance, logged: usize, errors_logged: bool, v: V::SessionExtra) -> Self {
        Session {
            inst,
            m: Model::fresh(V::INSTANTIATED),
            states: Vec::new(),
            logged,
            errors_logged,
            v,
        }
    }
}

/// One batch: at least `calls` FMI calls on the packaged FMU `fmu` from `seed`; `Err`
/// describes the first violation, with the calls before it.
pub fn fuzz<V: Calls>(fmu: &str, seed: u64, calls: usize) -> Result<Stats, String> {
    let target = Target::<V>::load(fmu);
    Fuzzer::<V>::new(&target, seed).run(calls)
}

impl<'a, V: Calls> Fuzzer<'a, V> {
    pub fn new(target: &'a Target<V>, seed: u64) -> Self {
        Fuzzer {
            target,
            f: V::functions(&target.fmu),
            rng: Rng::new(seed),
            stats: Stats::default(),
            trace: VecDeque::with_capacity(TRACE),
            blobs: Vec::new(),
            foreign: Box::new([0u64; 16]),
            live_trace: std::env::var_os("FMU_FUZZ_TRACE").is_some(),
            badness: 1.0,
        }
    }

    /// Makes at least `calls` FMI calls; `Err` describes the first violation.
    pub fn run(&mut self, calls: usize) -> Result<Stats, String> {
        while self.stats.calls < calls {
            if self.rng.chance(0.1) {
                self.stats.calls += 1;
                V::refused_instantiation(self)?;
            }
            let session_calls = 1 + self.rng.below(300);
            self.session(session_calls)?;
        }
        if self.foreign.iter().any(|&w| w != 0) {
            return Err("the FMU wrote through a foreign FMU-state pointer".into());
        }
        Ok(self.stats.clone())
    }

    /// An invalid choice with probability `p` (scaled by the session's badness).
    fn bad(&mut self, p: f64) -> bool {
        self.rng.chance(p * self.badness)
    }

    fn note(&mut self, line: String) {
        if self.live_trace {
            eprintln!("{line}");
        }
        if self.trace.len() == TRACE {
            self.trace.pop_front();
        }
        self.trace.push_back(line);
    }

    fn failure(&self, what: String, s: Option<&Session<V>>) -> String {
        let mut out = format!("{what}\nlast calls (oldest first):\n");
        for line in &self.trace {
            out.push_str("  ");
            out.push_str(line);
            out.push('\n');
        }
        if let Some(s) = s {
            out.push_str(&format!("model: {:?}\nFMU log (last messages):\n", s.m));
            let lines = V::log_lines(&s.inst);
            for line in &lines[lines.len().saturating_sub(8)..] {
                out.push_str(&format!("  {line}\n"));
            }
        }
        out
    }

    fn session(&mut self, calls: usize) -> Result<(), String> {
        let name = format!("fuzz{}", self.stats.instances);
        self.badness = if self.rng.chance(0.5) {
            1.0
        } else {
            V::ORDERLY_BADNESS
        };
        let logging_on = self.rng.chance(0.3);
        self.stats.calls += 1;
        self.stats.instances += 1;
        let mut s = V::start_session(self, &name, logging_on)?;
        self.note(format!(
            "{}({name}, loggingOn = {logging_on}) -> OK",
            V::INSTANTIATE
        ));
        for _ in 0..calls {
            V::one_call(self, &mut s)?;
        }
        V::end_session(self, &mut s)?;
        self.note(format!(
            "fmi{}FreeInstance({name}) in {:?}",
            V::NUMBER,
            s.m.state
        ));
        self.stats.calls += 1;
        Ok(())
    }

    /// Checks `status` against `verdict`, then moves the model on.
    fn check(
        &mut self,
        s: &mut Session<V>,
        call: String,
        function: V::Function,
        verdict: Verdict,
        status: i32,
    ) -> Result<(), String> {
        self.check_in(s, call, function, verdict, status, &[])
    }

    /// [`Fuzzer::check`], where `also_allowed` are allowed whatever the verdict.
    fn check_in(
        &mut self,
        s: &mut Session<V>,
        call: String,
        function: V::Function,
        verdict: Verdict,
        status: i32,
        also_allowed: &[i32],
    ) -> Result<(), String> {
        let name = (V::STATUS_NAME)(status).unwrap_or("an undefined status");
        self.note(format!(
            "{call} -> {name} [model: {verdict:?} in {:?}]",
            s.m.state
        ));
        self.stats.calls += 1;
        match status {
            OK => self.stats.ok += 1,
            ERROR => self.stats.error += 1,
            DISCARD => self.stats.discard += 1,
            _ => {}
        }
        let allowed = match verdict {
            Verdict::Legal => status == OK,
            Verdict::Illegal => status == ERROR,
            Verdict::Unspecified => status == OK || status == ERROR,
        } || also_allowed.contains(&status);
        if !allowed {
            let v = V::NUMBER;
            let expected = match verdict {
                Verdict::Legal => format!("fmi{v}OK"),
                Verdict::Illegal => format!("fmi{v}Error"),
                Verdict::Unspecified => format!("fmi{v}OK or fmi{v}Error"),
            };
            return Err(self.failure(
                format!("{call} returned {name} ({status}), expected {expected}"),
                Some(s),
            ));
        }
        V::check_log(self, s, &call, status)?;
        match (V::NEXT_STATE)(function, s.m.state, status) {
            Some(next) => s.m.state = next,
            None => return Err(self.failure(format!("{call}: fatal status"), Some(s))),
        }
        Ok(())
    }
}
