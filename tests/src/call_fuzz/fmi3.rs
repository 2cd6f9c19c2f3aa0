//! The FMI 3.0 part of the call fuzzer ([`super`]): the FMI 3.0 calls, checked against
//! [`crate::fmi3_model`].
//!
//! Beyond the driver's checks: every `fmi3Error` comes with a logged error message while
//! `logStatusError` is on and with none while it is off (FMI 3.0.2: logMessage only for the
//! categories `loggingOn` and `fmi3SetDebugLogging` enabled), and an `fmi3OK` with none;
//! outputs and `time` read with `fmi3OK` are finite, and `time` is the model's clock; a
//! successful `fmi3DoStep` reports no event, no termination, no early return and
//! `lastSuccessfulTime = t + h`; instantiations with what the FMU must refuse are refused
//! with an error message.

use std::ptr;

use fmi3::abi::*;

use super::{Blob, Calls, SPECIAL_REALS, VALID_INPUT};
use crate::fmi3_host::{Fmu, Functions, Instance};
use crate::fmi3_model::{legality, may_get, may_set, next_state, Function, Settability, State};
use crate::fmi_model::Verdict;
use crate::version::Fmi3;

type Model = super::Model<State>;
type Session = super::Session<Fmi3>;
type Fuzzer<'a> = super::Fuzzer<'a, Fmi3>;

impl Calls for Fmi3 {
    type Var = Var;
    type Functions = Functions;
    type ModelState = State;
    type Function = Function;
    type FmuState = Fmi3FmuState;
    type SessionExtra = ();

    const INSTANTIATED: State = State::Instantiated;
    const STATUS_NAME: fn(i32) -> Option<&'static str> = status_name;
    const NEXT_STATE: fn(Function, State, i32) -> Option<State> = next_state;
    const ORDERLY_BADNESS: f64 = 0.05;
    const INSTANTIATE: &'static str = "fmi3InstantiateCoSimulation";

    fn vars(fmu: &Fmu) -> Vec<Var> {
        fmu.md
            .model_variables
            .iter()
            .map(|v| {
                let a = v.attributes();
                let causality = v.causality().to_owned();
                let variability = a.variability.clone().unwrap_or_else(|| "continuous".into());
                // The standard's defaults for what our descriptions leave out.
                let initial = a.initial.clone().or_else(|| match causality.as_str() {
                    "parameter" => Some("exact".into()),
                    "output" | "local" => Some("calculated".into()),
                    _ => None,
                });
                Var {
                    name: v.name().to_owned(),
                    vr: v.value_reference().unwrap(),
                    kind: v.type_name(),
                    causality,
                    variability,
                    initial,
                    start: a.start.clone(),
                }
            })
            .collect()
    }

    fn log_categories(fmu: &Fmu) -> Vec<String> {
        fmu.md
            .log_categories
            .iter()
            .map(|c| c.name.clone())
            .collect()
    }

    fn functions(fmu: &Fmu) -> Functions {
        fmu.f()
    }

    fn log_lines(inst: &Instance) -> Vec<String> {
        inst.log
            .messages()
            .iter()
            .map(|m| format!("[{}] {}", m.status, m.message))
            .collect()
    }

    fn refused_instantiation(fz: &mut Fuzzer) -> Result<(), String> {
        fz.refused_instantiation()
    }

    /// `logStatusError` is on as `loggingOn` says.
    fn start_session(fz: &mut Fuzzer, name: &str, logging_on: bool) -> Result<Session, String> {
        let token = fz.target.fmu.md.instantiation_token.clone();
        let inst = fz
            .target
            .fmu
            .instantiate_logging(name, &token, false, logging_on)
            .map_err(|log| fz.failure(format!("instantiation of {name} failed: {log:?}"), None))?;
        let logged = inst.log.count();
        Ok(Session::new(inst, logged, logging_on, ()))
    }

    fn one_call(fz: &mut Fuzzer, s: &mut Session) -> Result<(), String> {
        // Only fmi3Reset leaves Terminated, where every error leads: without this, chaotic
        // sessions would spend most of their calls there.
        if s.m.state == State::Terminated && fz.rng.chance(0.3) {
            return fz.call_reset(s);
        }
        fz.one_call(s)
    }

    /// Every live state is freed before the instance.
    fn end_session(fz: &mut Fuzzer, s: &mut Session) -> Result<(), String> {
        for (state, _) in std::mem::take(&mut s.states) {
            let mut state = state;
            // SAFETY: a live state of this instance.
            let status = unsafe { (fz.f.free_fmu_state)(s.inst.c, &mut state) };
            fz.stats.calls += 1;
            if status != FMI3_OK || !state.is_null() {
                return Err(fz.failure("freeing a live FMU state failed".into(), Some(s)));
            }
        }
        Ok(())
    }

    /// Logging settings are the instance's, not part of an FMU state, and survive
    /// fmi3Reset: `s.errors_logged` is whether `logStatusError` is on.
    fn check_log(fz: &Fuzzer, s: &mut Session, call: &str, status: i32) -> Result<(), String> {
        let new = s.inst.log.since(s.logged);
        s.logged += new.len();
        let errors_logged = new.iter().any(|m| m.status == FMI3_ERROR);
        let wrong = match status {
            FMI3_OK if errors_logged => "returned fmi3OK but logged an error",
            FMI3_ERROR if s.errors_logged && !errors_logged => {
                "returned fmi3Error without an error message"
            }
            FMI3_ERROR if !s.errors_logged && errors_logged => {
                "logged an error with logStatusError off"
            }
            _ => return Ok(()),
        };
        Err(fz.failure(format!("{call} {wrong}"), Some(s)))
    }
}

/// One variable, as the fuzzer needs it.
#[derive(Clone, Debug)]
pub struct Var {
    pub name: String,
    pub vr: u32,
    pub kind: &'static str,
    pub causality: String,
    pub variability: String,
    pub initial: Option<String>,
    pub start: Option<String>,
}

impl Var {
    fn settability(&self) -> Settability<'_> {
        Settability {
            causality: &self.causality,
            variability: &self.variability,
            initial: self.initial.as_deref(),
        }
    }
}

type Target = super::Target<Fmi3>;

impl Target {
    fn of_kind(&self, kind: &str) -> Vec<&Var> {
        self.vars.iter().filter(|v| v.kind == kind).collect()
    }

    fn by_vr(&self, vr: u32) -> Option<&Var> {
        self.vars.iter().find(|v| v.vr == vr)
    }
}

impl Fuzzer<'_> {
    fn refused_instantiation(&mut self) -> Result<(), String> {
        let fmu = &self.target.fmu;
        let token = fmu.md.instantiation_token.clone();
        let (what, r) = match self.rng.below(4) {
            0 => (
                "a wrong instantiationToken",
                fmu.instantiate_with("wrong", "{00000000-0000-0000-0000-000000000000}", false),
            ),
            1 => (
                "eventModeUsed = true",
                fmu.instantiate_with("events", &token, true),
            ),
            2 => (
                "an empty instanceName",
                fmu.instantiate_with("", &token, false),
            ),
            _ => (
                "a blank instanceName",
                fmu.instantiate_with(" \t", &token, false),
            ),
        };
        self.note(format!("fmi3InstantiateCoSimulation({what})"));
        match r {
            Ok(_) => Err(self.failure(format!("instantiation with {what} succeeded"), None)),
            Err(messages) if messages.iter().any(|m| m.status == FMI3_ERROR) => Ok(()),
            Err(messages) => Err(self.failure(
                format!(
                    "instantiation with {what} was refused without an error message: {messages:?}"
                ),
                None,
            )),
        }
    }

    fn one_call(&mut self, s: &mut Session) -> Result<(), String> {
        // Orderly sessions mostly make calls the state allows, to reach long runs in Step
        // Mode; chaotic ones pick any call.
        if !self.rng.chance(self.badness) {
            let roll = self.rng.below(100);
            return match (s.m.state, roll) {
                (State::Instantiated, 0..=24) => self.set(s),
                (State::Instantiated, 25..=34) => self.get(s),
                (State::Instantiated, 35..=89) => self.enter_initialization(s),
                (State::InitializationMode, 0..=29) => self.set(s),
                (State::InitializationMode, 30..=49) => self.get(s),
                (State::InitializationMode, 50..=89) => self.exit_initialization(s),
                (State::StepMode, 0..=59) => self.do_step(s),
                (State::StepMode, 60..=74) => self.get(s),
                (State::StepMode, 75..=86) => self.set(s),
                (State::StepMode, 87..=88) => self.call_terminate(s),
                (State::Terminated, 0..=49) => self.call_reset(s),
                (State::Terminated, 50..=89) => self.get(s),
                (_, 90..=96) => self.fmu_state(s),
                _ => self.debug_logging(s),
            };
        }
        match self.rng.below(100) {
            0..=5 => self.enter_initialization(s),
            6..=10 => self.exit_initialization(s),
            11..=44 => self.do_step(s),
            45..=59 => self.get(s),
            60..=71 => self.set(s),
            72..=73 => self.call_terminate(s),
            74..=75 => self.call_reset(s),
            76..=87 => self.fmu_state(s),
            88..=91 => self.debug_logging(s),
            _ => self.illegal(s),
        }
    }

    fn enter_initialization(&mut self, s: &mut Session) -> Result<(), String> {
        let start = if self.bad(0.1) {
            *self.rng.pick(&[f64::NAN, f64::INFINITY, f64::NEG_INFINITY])
        } else {
            *self.rng.pick(&[0.0, 1.5, -2.0, 1e6])
        };
        let stop = match self.rng.below(4) {
            0 | 1 => None,
            2 => Some(start + self.rng.range(0.05, 5.0)),
            _ if self.bad(0.5) => Some(*self.rng.pick(&[start - 1.0, f64::NAN])),
            _ => Some(start + 100.0),
        };
        let valid = start.is_finite() && stop.is_none_or(|t| t.is_finite() && t >= start);
        let verdict = legality(Function::EnterInitializationMode, s.m.state).and(if valid {
            Verdict::Legal
        } else {
            Verdict::Illegal
        });
        // SAFETY: a live instance; scalar arguments only.
        let status = unsafe {
            (self.f.enter_initialization_mode)(
                s.inst.c,
                FMI3_FALSE,
                0.0,
                start,
                u8::from(stop.is_some()),
                stop.unwrap_or(0.0),
            )
        };
        self.check(
            s,
            format!("fmi3EnterInitializationMode(start {start}, stop {stop:?})"),
            Function::EnterInitializationMode,
            verdict,
            status,
        )?;
        if status == FMI3_OK {
            s.m.time = Some(start);
            s.m.start = Some(start);
            s.m.stop = stop;
        }
        Ok(())
    }

    fn exit_initialization(&mut self, s: &mut Session) -> Result<(), String> {
        let mut verdict = legality(Function::ExitInitializationMode, s.m.state);
        if s.m.tainted && verdict == Verdict::Legal {
            verdict = Verdict::Unspecified;
        }
        // SAFETY: a live instance.
        let status = unsafe { (self.f.exit_initialization_mode)(s.inst.c) };
        self.check(
            s,
            "fmi3ExitInitializationMode".into(),
            Function::ExitInitializationMode,
            verdict,
            status,
        )
    }

    fn do_step(&mut self, s: &mut Session) -> Result<(), String> {
        let now = s.m.time.unwrap_or(0.0);
        let (t, t_valid) = match self.rng.below(10) {
            0 if self.bad(1.0) => (now + 0.5, false),
            1 if self.bad(1.0) => (f64::NAN, false),
            2 => (now + 1e-13 * now.abs().max(1.0), true),
            _ => (now, true),
        };
        let (h, h_valid) = if self.bad(0.1) {
            (
                *self.rng.pick(&[0.0, -1e-3, f64::NAN, f64::INFINITY]),
                false,
            )
        } else {
            (self.rng.range(1e-4, 5e-3), true)
        };
        let null_out = if self.bad(0.05) {
            Some(self.rng.below(4))
        } else {
            None
        };
        let end = t + h;
        let within_stop =
            s.m.stop
                .is_none_or(|stop| !end.is_finite() || end <= stop + 1e-9 * stop.abs().max(1.0));
        let valid = t_valid && h_valid && null_out.is_none() && within_stop && s.m.time.is_some();
        let mut verdict = legality(Function::DoStep, s.m.state).and(if valid {
            Verdict::Legal
        } else {
            Verdict::Illegal
        });
        if s.m.tainted && verdict == Verdict::Legal {
            verdict = Verdict::Unspecified;
        }
        let mut flags = [9u8; 3];
        let mut last = f64::NAN;
        let [p0, p1, p2] = flags.each_mut().map(|x| x as *mut u8);
        let pick = |i: usize, p: *mut u8| {
            if null_out == Some(i) {
                ptr::null_mut()
            } else {
                p
            }
        };
        let last_ptr: *mut f64 = if null_out == Some(3) {
            ptr::null_mut()
        } else {
            &mut last
        };
        // SAFETY: a live instance; every out-pointer is NULL or valid.
        let status = unsafe {
            (self.f.do_step)(
                s.inst.c,
                t,
                h,
                FMI3_TRUE,
                pick(0, p0),
                pick(1, p1),
                pick(2, p2),
                last_ptr,
            )
        };
        self.check(
            s,
            format!("fmi3DoStep({t}, {h}, NULL out-argument {null_out:?})"),
            Function::DoStep,
            verdict,
            status,
        )?;
        if status == FMI3_OK {
            self.stats.steps_ok += 1;
            if flags != [FMI3_FALSE; 3] || last != end {
                return Err(self.failure(
                    format!("fmi3DoStep({t}, {h}) returned flags {flags:?} and lastSuccessfulTime {last}, expected no flags and {end}"),
                    Some(s),
                ));
            }
            s.m.time = Some(end);
        }
        Ok(())
    }

    /// Value references for a call on `kind`: mostly right, sometimes another type's or none.
    fn value_references(&mut self, kind: &str, n: usize) -> (Vec<u32>, bool) {
        let target = self.target;
        let right: Vec<u32> = target.of_kind(kind).iter().map(|v| v.vr).collect();
        let mut vrs = Vec::with_capacity(n);
        for _ in 0..n {
            let vr = if right.is_empty() || self.bad(0.1) {
                if self.rng.chance(0.5) {
                    999_999 + self.rng.below(3) as u32
                } else {
                    self.rng.pick(&target.vars).vr
                }
            } else {
                *self.rng.pick(&right)
            };
            vrs.push(vr);
        }
        let valid = vrs
            .iter()
            .all(|&vr| target.by_vr(vr).is_some_and(|v| v.kind == kind));
        (vrs, valid)
    }

    /// References only to variables of `kind` the model says may be set in `state`.
    fn settable_references(&mut self, kind: &str, n: usize, state: State) -> (Vec<u32>, bool) {
        let target = self.target;
        let settable: Vec<u32> = target
            .of_kind(kind)
            .iter()
            .filter(|v| may_set(v.settability(), state) == Verdict::Legal)
            .map(|v| v.vr)
            .collect();
        if settable.is_empty() {
            return (Vec::new(), true);
        }
        let vrs = (0..n).map(|_| *self.rng.pick(&settable)).collect();
        (vrs, true)
    }

    /// `(nValues, pointer to the values or NULL, whether both are valid)` for `n` references.
    fn lengths(&mut self, n: usize) -> (usize, bool, bool) {
        let n_values = if self.bad(0.05) {
            n + 1 + self.rng.below(2)
        } else {
            n
        };
        let null_values = n_values > 0 && self.bad(0.03);
        (n_values, null_values, n_values == n && !null_values)
    }

    fn get(&mut self, s: &mut Session) -> Result<(), String> {
        let kinds = [
            "Float64", "Float64", "Float64", "Int32", "Boolean", "Float32", "Int64", "String",
        ];
        let kind = *self.rng.pick(&kinds);
        let n = self.rng.below(5);
        let (vrs, vrs_valid) = self.value_references(kind, n);
        let (n_values, null_values, lengths_valid) = self.lengths(n);
        let null_vrs = n > 0 && self.bad(0.03);
        let readable = vrs
            .iter()
            .filter_map(|&vr| self.target.by_vr(vr))
            .fold(Verdict::Legal, |v, var| {
                v.and(may_get(var.start.is_some(), s.m.state))
            });
        let mut verdict = legality(Function::Get, s.m.state).and(readable).and(
            if vrs_valid && lengths_valid && !null_vrs {
                Verdict::Legal
            } else {
                Verdict::Illegal
            },
        );
        if s.m.tainted && verdict == Verdict::Legal {
            verdict = Verdict::Unspecified;
        }
        let vr_ptr = if null_vrs { ptr::null() } else { vrs.as_ptr() };
        let mut reals = vec![0.0f64; n_values];
        let mut narrow = vec![0.0f32; n_values];
        let mut ints = vec![0i32; n_values];
        let mut wide = vec![0i64; n_values];
        let mut flags = vec![0u8; n_values];
        let mut texts: Vec<Fmi3String> = vec![ptr::null(); n_values];
        fn out<T>(v: &mut [T], null: bool) -> *mut T {
            if null {
                ptr::null_mut()
            } else {
                v.as_mut_ptr()
            }
        }
        let c = s.inst.c;
        // SAFETY: a live instance; every array is NULL or as long as its length says.
        let status = unsafe {
            match kind {
                "Float64" => {
                    (self.f.get_float64)(c, vr_ptr, n, out(&mut reals, null_values), n_values)
                }
                "Float32" => {
                    (self.f.get_float32)(c, vr_ptr, n, out(&mut narrow, null_values), n_values)
                }
                "Int32" => (self.f.get_int32)(c, vr_ptr, n, out(&mut ints, null_values), n_values),
                "Int64" => (self.f.get_int64)(c, vr_ptr, n, out(&mut wide, null_values), n_values),
                "Boolean" => {
                    (self.f.get_boolean)(c, vr_ptr, n, out(&mut flags, null_values), n_values)
                }
                _ => (self.f.get_string)(c, vr_ptr, n, out(&mut texts, null_values), n_values),
            }
        };
        self.check(
            s,
            format!("fmi3Get{kind}({vrs:?}, nValues {n_values}, NULL {null_vrs}/{null_values})"),
            Function::Get,
            verdict,
            status,
        )?;
        if status == FMI3_OK && kind == "Float64" {
            for (&vr, &value) in vrs.iter().zip(&reals) {
                let Some(var) = self.target.by_vr(vr) else {
                    continue;
                };
                let checked = matches!(var.causality.as_str(), "output" | "independent");
                if checked && !value.is_finite() {
                    return Err(
                        self.failure(format!("{} = {value} read with fmi3OK", var.name), Some(s))
                    );
                }
                // Before initialization the model does not know the time (the FMU says 0).
                if var.causality == "independent" && s.m.time.is_some_and(|t| t != value) {
                    return Err(self.failure(
                        format!("time = {value}, but the instance's time is {:?}", s.m.time),
                        Some(s),
                    ));
                }
            }
        }
        Ok(())
    }

    fn set(&mut self, s: &mut Session) -> Result<(), String> {
        let kind = *self
            .rng
            .pick(&["Float64", "Float64", "Float64", "Int32", "Boolean"]);
        let n = self.rng.below(4);
        let (vrs, vrs_valid) = if self.rng.chance(self.badness) {
            self.value_references(kind, n)
        } else {
            self.settable_references(kind, n, s.m.state)
        };
        // Without a settable variable of the kind, the call names none.
        let n = vrs.len();
        let (n_values, null_values, lengths_valid) = self.lengths(n);
        let mut verdict = legality(Function::Set, s.m.state).and(if vrs_valid && lengths_valid {
            Verdict::Legal
        } else {
            Verdict::Illegal
        });
        let mut taints = false;
        let mut reals = vec![0.0f64; n_values];
        let mut ints = vec![0i32; n_values];
        let mut flags = vec![0u8; n_values];
        for (i, &vr) in vrs.iter().enumerate() {
            let Some(var) = self.target.by_vr(vr) else {
                continue;
            };
            if var.kind == kind {
                verdict = verdict.and(may_set(var.settability(), s.m.state));
            }
            let start = var.start.clone();
            match kind {
                "Float64" => {
                    reals[i] = if var.causality == "input" && !self.bad(0.05) {
                        self.rng.range(-VALID_INPUT, VALID_INPUT)
                    } else if let (Some(start), false) = (&start, self.bad(0.05)) {
                        start.parse().unwrap_or(0.0)
                    } else {
                        taints = true;
                        if self.rng.chance(0.5) {
                            *self.rng.pick(&SPECIAL_REALS)
                        } else {
                            self.rng.range(-10.0, 10.0)
                        }
                    };
                }
                "Int32" => {
                    ints[i] = match (&start, self.bad(0.1)) {
                        (Some(start), false) => start.parse().unwrap_or(0),
                        _ => {
                            taints = true;
                            *self.rng.pick(&[-1, 0, 7, i32::MAX, i32::MIN])
                        }
                    };
                }
                _ => {
                    flags[i] = match (&start, self.bad(0.1)) {
                        (Some(start), false) => u8::from(start == "true" || start == "1"),
                        _ => {
                            taints = true;
                            *self.rng.pick(&[0u8, 1, 2, 255])
                        }
                    };
                }
            }
        }
        let vr_ptr = vrs.as_ptr();
        fn input<T>(v: &[T], null: bool) -> *const T {
            if null {
                ptr::null()
            } else {
                v.as_ptr()
            }
        }
        let c = s.inst.c;
        // SAFETY: a live instance; every array is NULL or as long as its length says.
        let status = unsafe {
            match kind {
                "Float64" => {
                    (self.f.set_float64)(c, vr_ptr, n, input(&reals, null_values), n_values)
                }
                "Int32" => (self.f.set_int32)(c, vr_ptr, n, input(&ints, null_values), n_values),
                _ => (self.f.set_boolean)(c, vr_ptr, n, input(&flags, null_values), n_values),
            }
        };
        let shown = match kind {
            "Float64" => format!("{:?}", &reals[..n_values.min(n)]),
            "Int32" => format!("{:?}", &ints[..n_values.min(n)]),
            _ => format!("{:?}", &flags[..n_values.min(n)]),
        };
        self.check(
            s,
            format!("fmi3Set{kind}({vrs:?}, {shown}, nValues {n_values}, NULL {null_values})"),
            Function::Set,
            verdict,
            status,
        )?;
        if status == FMI3_OK && taints {
            s.m.tainted = true;
        }
        Ok(())
    }

    fn call_terminate(&mut self, s: &mut Session) -> Result<(), String> {
        let verdict = legality(Function::Terminate, s.m.state);
        // SAFETY: a live instance.
        let status = unsafe { (self.f.terminate)(s.inst.c) };
        self.check(
            s,
            "fmi3Terminate".into(),
            Function::Terminate,
            verdict,
            status,
        )
    }

    fn call_reset(&mut self, s: &mut Session) -> Result<(), String> {
        let verdict = legality(Function::Reset, s.m.state);
        // SAFETY: a live instance.
        let status = unsafe { (self.f.reset)(s.inst.c) };
        self.check(s, "fmi3Reset".into(), Function::Reset, verdict, status)?;
        if status == FMI3_OK {
            s.m = Model::fresh(State::Instantiated);
        }
        Ok(())
    }

    fn fmu_state(&mut self, s: &mut Session) -> Result<(), String> {
        let legal = legality(Function::FmuState, s.m.state);
        let c = s.inst.c;
        let foreign = self.foreign.as_mut_ptr().cast::<std::ffi::c_void>();
        match self.rng.below(6) {
            0 => {
                // Into a new state, or over an existing one.
                let reuse = !s.states.is_empty() && self.rng.chance(0.3);
                let mut slot: Fmi3FmuState = if reuse {
                    s.states[self.rng.below(s.states.len())].0
                } else {
                    ptr::null_mut()
                };
                let given = slot;
                // SAFETY: a live instance; `slot` is NULL or a live state.
                let status = unsafe { (self.f.get_fmu_state)(c, &mut slot) };
                self.check(
                    s,
                    format!("fmi3GetFMUState({given:?})"),
                    Function::FmuState,
                    legal,
                    status,
                )?;
                if status == FMI3_OK {
                    let snapshot = s.m.clone();
                    match s.states.iter_mut().find(|(p, _)| *p == slot) {
                        Some(entry) => entry.1 = snapshot,
                        None => s.states.push((slot, snapshot)),
                    }
                }
            }
            1 => {
                let (state, captured, verdict) = if !s.states.is_empty() && !self.bad(0.1) {
                    let (p, m) = s.states[self.rng.below(s.states.len())].clone();
                    (p, Some(m), legal)
                } else {
                    (foreign, None, Verdict::Illegal)
                };
                // SAFETY: a live instance; a foreign state is only compared, never read.
                let status = unsafe { (self.f.set_fmu_state)(c, state) };
                self.check(
                    s,
                    format!("fmi3SetFMUState({state:?})"),
                    Function::FmuState,
                    verdict,
                    status,
                )?;
                if status == FMI3_OK {
                    if let Some(m) = captured {
                        s.m = m;
                    }
                }
            }
            2 => {
                if s.states.is_empty() {
                    // Freeing NULL is ignored.
                    let mut null: Fmi3FmuState = ptr::null_mut();
                    // SAFETY: a live instance.
                    let status = unsafe { (self.f.free_fmu_state)(c, &mut null) };
                    return self.check(
                        s,
                        "fmi3FreeFMUState(NULL)".into(),
                        Function::FmuState,
                        legal,
                        status,
                    );
                }
                let i = self.rng.below(s.states.len());
                let mut state = s.states[i].0;
                // SAFETY: a live state of this instance.
                let status = unsafe { (self.f.free_fmu_state)(c, &mut state) };
                self.check(
                    s,
                    format!("fmi3FreeFMUState({:?})", s.states[i].0),
                    Function::FmuState,
                    legal,
                    status,
                )?;
                if status == FMI3_OK {
                    s.states.swap_remove(i);
                }
            }
            3 => {
                if s.states.is_empty() {
                    return Ok(());
                }
                let (state, captured) = s.states[self.rng.below(s.states.len())].clone();
                let mut size = 0usize;
                // SAFETY: a live state of this instance.
                let status = unsafe { (self.f.serialized_fmu_state_size)(c, state, &mut size) };
                self.check(
                    s,
                    "fmi3SerializedFMUStateSize".into(),
                    Function::FmuState,
                    legal,
                    status,
                )?;
                if status != FMI3_OK {
                    return Ok(());
                }
                let wrong = self.bad(0.1);
                let asked = if wrong { size + 1 } else { size };
                let mut bytes = vec![0u8; asked];
                let verdict = legal.and(if wrong {
                    Verdict::Illegal
                } else {
                    Verdict::Legal
                });
                // SAFETY: `bytes` holds `asked` bytes.
                let status =
                    unsafe { (self.f.serialize_fmu_state)(c, state, bytes.as_mut_ptr(), asked) };
                self.check(
                    s,
                    format!("fmi3SerializeFMUState(size {asked} of {size})"),
                    Function::FmuState,
                    verdict,
                    status,
                )?;
                if status == FMI3_OK && self.blobs.len() < 64 {
                    self.blobs.push(Blob {
                        bytes,
                        model: captured,
                    });
                }
            }
            4 => {
                if self.blobs.is_empty() {
                    return Ok(());
                }
                let Blob {
                    mut bytes,
                    model: captured,
                } = self.blobs[self.rng.below(self.blobs.len())].clone();
                let corrupt = self.bad(0.3);
                if corrupt {
                    let i = self.rng.below(bytes.len());
                    if self.rng.chance(0.5) {
                        bytes[i] ^= 1 << self.rng.below(8);
                    } else {
                        bytes.truncate(i);
                    }
                }
                let verdict = legal.and(if corrupt {
                    Verdict::Illegal
                } else {
                    Verdict::Legal
                });
                let mut state: Fmi3FmuState = ptr::null_mut();
                // SAFETY: `bytes` is as long as passed.
                let status = unsafe {
                    (self.f.deserialize_fmu_state)(c, bytes.as_ptr(), bytes.len(), &mut state)
                };
                self.check(
                    s,
                    format!(
                        "fmi3DeserializeFMUState({} bytes, corrupt {corrupt})",
                        bytes.len()
                    ),
                    Function::FmuState,
                    verdict,
                    status,
                )?;
                if status == FMI3_OK {
                    s.states.push((state, captured));
                }
            }
            _ => {
                // A foreign pointer as the state to overwrite: refused, never written.
                let mut slot: Fmi3FmuState = foreign;
                // SAFETY: a live instance; the foreign buffer must not be touched.
                let status = unsafe { (self.f.get_fmu_state)(c, &mut slot) };
                self.check(
                    s,
                    "fmi3GetFMUState(foreign)".into(),
                    Function::FmuState,
                    Verdict::Illegal,
                    status,
                )?;
            }
        }
        Ok(())
    }

    fn debug_logging(&mut self, s: &mut Session) -> Result<(), String> {
        let on = self.rng.chance(0.5);
        let unknown = c"noSuchCategory";
        let mut names: Vec<*const i8> = Vec::new();
        let mut valid = true;
        for _ in 0..self.rng.below(3) {
            if self.bad(0.1) {
                valid = false;
                names.push(unknown.as_ptr());
            } else {
                names.push(self.rng.pick(&self.target.categories).as_ptr());
            }
        }
        let verdict = legality(Function::SetDebugLogging, s.m.state).and(if valid {
            Verdict::Legal
        } else {
            Verdict::Illegal
        });
        let p = if names.is_empty() {
            ptr::null()
        } else {
            names.as_ptr()
        };
        let names_errors = names.is_empty()
            || names
                .iter()
                // SAFETY: every pointer in `names` is one of the NUL-terminated strings above.
                .any(|&n| unsafe { std::ffi::CStr::from_ptr(n) } == c"logStatusError");
        // SAFETY: a live instance; `names` holds NUL-terminated strings.
        let status = unsafe { (self.f.set_debug_logging)(s.inst.c, u8::from(on), names.len(), p) };
        self.check(
            s,
            format!(
                "fmi3SetDebugLogging({on}, {} categories, valid {valid})",
                names.len()
            ),
            Function::SetDebugLogging,
            verdict,
            status,
        )?;
        if status == FMI3_OK && names_errors {
            s.errors_logged = on;
        }
        Ok(())
    }

    fn illegal(&mut self, s: &mut Session) -> Result<(), String> {
        let c = s.inst.c;
        let mut flags = [0u8; 5];
        let mut real = 0.0f64;
        let mut count = 0usize;
        let vr = 0u32;
        let order = 1i32;
        let [a, b, d, e, g] = flags.each_mut().map(|x| x as *mut u8);
        // SAFETY: a live instance; every pointer is valid.
        let (function, name, status) = unsafe {
            match self.rng.below(9) {
                0 => (
                    Function::EventModeOnly,
                    "fmi3EnterEventMode",
                    (self.f.enter_event_mode)(c),
                ),
                1 => (
                    Function::EventModeOnly,
                    "fmi3EnterStepMode",
                    (self.f.enter_step_mode)(c),
                ),
                2 => (
                    Function::EventModeOnly,
                    "fmi3UpdateDiscreteStates",
                    (self.f.update_discrete_states)(c, a, b, d, e, g, &mut real),
                ),
                3 => (
                    Function::EventModeOnly,
                    "fmi3GetClock",
                    (self.f.get_clock)(c, &vr, 1, a),
                ),
                4 => (
                    Function::OtherInterface,
                    "fmi3SetTime",
                    (self.f.set_time)(c, 0.5),
                ),
                5 => (
                    Function::OtherInterface,
                    "fmi3GetNumberOfContinuousStates",
                    (self.f.get_number_of_continuous_states)(c, &mut count),
                ),
                6 => (
                    Function::OtherInterface,
                    "fmi3ActivateModelPartition",
                    (self.f.activate_model_partition)(c, vr, 0.0),
                ),
                7 => (
                    Function::AbsentCapability,
                    "fmi3GetOutputDerivatives",
                    (self.f.get_output_derivatives)(c, &vr, 1, &order, &mut real, 1),
                ),
                _ => (
                    Function::AbsentCapability,
                    "fmi3EnterConfigurationMode",
                    (self.f.enter_configuration_mode)(c),
                ),
            }
        };
        let verdict = legality(function, s.m.state);
        self.check(s, name.into(), function, verdict, status)
    }
}
