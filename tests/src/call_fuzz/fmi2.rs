//! The FMI 2.0 part of the call fuzzer ([`super`]): the FMI 2.0 calls, checked against
//! [`crate::fmi_model`].
//!
//! Beyond the driver's checks: `fmi2Discard` is allowed only from status queries and from
//! steps whose outcome the model cannot tell; every `fmi2Error` comes with a logged message
//! while the error category is known to be on; outputs read with `fmi2OK` are finite; the
//! last successful time equals the model's clock.

use std::ffi::{c_char, c_int, c_void, CString};
use std::ptr;

use fmi2::abi::*;
use master::importer::{Fmi2Functions, Fmu, Instance, InstanceOptions, LogSink};
use model_description::{BaseType, Causality, ScalarType};

use super::{Blob, Calls, SPECIAL_REALS, VALID_INPUT};
use crate::fmi_model::{legality, may_set, next_state, Function, Settability, State, Verdict};
use crate::version::Fmi2;

type Model = super::Model<State>;
type Session = super::Session<Fmi2>;
type Fuzzer<'a> = super::Fuzzer<'a, Fmi2>;

/// What only FMI 2.0 calls keep of a session.
pub struct Extra {
    c: Fmi2Component,
    /// FMU-state addresses freed, and not handed out again since.
    freed: Vec<usize>,
}

impl Calls for Fmi2 {
    type Var = Var;
    type Functions = Fmi2Functions;
    type ModelState = State;
    type Function = Function;
    type FmuState = usize;
    type SessionExtra = Extra;

    const INSTANTIATED: State = State::Instantiated;
    const STATUS_NAME: fn(i32) -> Option<&'static str> = status_name;
    const NEXT_STATE: fn(Function, State, i32) -> Option<State> = next_state;
    const ORDERLY_BADNESS: f64 = 0.1;
    const INSTANTIATE: &'static str = "fmi2Instantiate";

    fn vars(fmu: &Fmu) -> Vec<Var> {
        fmu.description()
            .model_variables
            .iter()
            .map(|v| Var {
                name: v.name.clone(),
                vr: v.value_reference,
                base: v.base_type().accessor(),
                settability: Settability {
                    causality: v.causality(),
                    variability: v.variability(),
                    initial: v.initial(),
                },
                start_real: v.scalar_type.real_start(),
                start_integer: match &v.scalar_type {
                    ScalarType::Integer(a) => a.start,
                    _ => None,
                },
            })
            .collect()
    }

    fn log_categories(fmu: &Fmu) -> Vec<String> {
        let md = fmu.description();
        md.log_categories.iter().map(|c| c.name.clone()).collect()
    }

    fn functions(fmu: &Fmu) -> Fmi2Functions {
        *fmu.library().expect("an FMI 2.0 FMU").functions()
    }

    fn log_lines(inst: &Instance) -> Vec<String> {
        inst.log().messages().iter().map(|m| m.line()).collect()
    }

    fn refused_instantiation(fz: &mut Fuzzer) -> Result<(), String> {
        fz.refused_instantiation()
    }

    fn start_session(fz: &mut Fuzzer, name: &str, logging_on: bool) -> Result<Session, String> {
        let options = InstanceOptions {
            logging_on,
            verbose: false,
        };
        let inst = fz
            .target
            .fmu
            .instantiate(name, &options)
            .map_err(|e| fz.failure(format!("fmi2Instantiate failed: {e}"), None))?;
        let c = inst.component();
        let logged = inst.log().count();
        let freed = Vec::new();
        Ok(Session::new(inst, logged, true, Extra { c, freed }))
    }

    fn one_call(fz: &mut Fuzzer, s: &mut Session) -> Result<(), String> {
        fz.one_call(s)
    }

    /// Half the sessions free their live states, the others leave them to
    /// fmi2FreeInstance.
    fn end_session(fz: &mut Fuzzer, s: &mut Session) -> Result<(), String> {
        if fz.rng.chance(0.5) {
            for (p, _) in std::mem::take(&mut s.states) {
                let mut slot = p as Fmi2FmuState;
                let status = unsafe { (fz.f.free_fmu_state.unwrap())(s.v.c, &mut slot) };
                let v = legality(Function::FmuState, s.m.state);
                fz.check(
                    s,
                    "fmi2FreeFMUstate(live)".into(),
                    Function::FmuState,
                    v,
                    status,
                )?;
            }
        }
        Ok(())
    }

    /// FMI 2.0 names no category errors are logged in: after fmi2SetDebugLogging may have
    /// switched them off, an error without a message is allowed.
    fn check_log(fz: &Fuzzer, s: &mut Session, call: &str, status: i32) -> Result<(), String> {
        let logged = s.inst.log().count();
        if status == FMI2_ERROR && s.errors_logged && logged == s.logged {
            return Err(fz.failure(format!("{call}: fmi2Error without any message"), Some(s)));
        }
        s.logged = logged;
        Ok(())
    }
}

extern "C" {
    // The importer's C logger (master/src/logger.c), for the raw fmi2Instantiate calls that
    // must be refused (and for other raw hosts of this crate): its environment is a `LogSink`.
    pub fn cosim_fmi2_logger(
        env: *mut c_void,
        instance: *const c_char,
        status: c_int,
        category: *const c_char,
        message: *const c_char,
        ...
    );
    pub fn calloc(count: usize, size: usize) -> *mut c_void;
    pub fn free(pointer: *mut c_void);
}

/// One variable, as the fuzzer needs it.
#[derive(Clone, Debug)]
pub struct Var {
    pub name: String,
    pub vr: u32,
    /// The accessor type (`Enumeration` is read and written as `Integer`).
    pub base: BaseType,
    pub settability: Settability,
    pub start_real: Option<f64>,
    pub start_integer: Option<i32>,
}

type Target = super::Target<Fmi2>;

impl Target {
    fn var(&self, vr: u32, base: BaseType) -> Option<&Var> {
        self.vars.iter().find(|v| v.vr == vr && v.base == base)
    }
}

impl Fuzzer<'_> {
    fn refused_instantiation(&mut self) -> Result<(), String> {
        let fmu = &self.target.fmu;
        if self.rng.chance(0.5) {
            let r = Instance::instantiate(
                std::sync::Arc::clone(fmu.library().expect("an FMI 2.0 FMU")),
                "wrong-guid",
                "{00000000-0000-0000-0000-000000000000}",
                &fmu.resource_uri(),
                &InstanceOptions::default(),
            );
            self.note("fmi2Instantiate(guid = {0000..}) ".into());
            return match r {
                Err(_) => Ok(()),
                Ok(_) => Err(self.failure("a wrong GUID was accepted".into(), None)),
            };
        }
        // Kept for the process's life, in case the FMU kept the pointer.
        let sink: &'static LogSink = Box::leak(Box::new(LogSink::new("raw", false)));
        let callbacks = Fmi2CallbackFunctions {
            logger: Some(cosim_fmi2_logger),
            allocate_memory: Some(calloc),
            free_memory: Some(free),
            step_finished: None,
            component_environment: sink as *const LogSink as *mut c_void,
        };
        let name = c"raw";
        let guid = CString::new(fmu.guid()).unwrap();
        let uri = CString::new(fmu.resource_uri()).unwrap();
        let (what, name, kind, guid, callbacks): (_, _, _, _, *const Fmi2CallbackFunctions) =
            match self.rng.below(4) {
                // Not fmi2ModelExchange: the arm is a Model Exchange FMU too.
                0 => (
                    "fmuType = 2, neither interface type",
                    name.as_ptr(),
                    2,
                    guid.as_ptr(),
                    &callbacks,
                ),
                1 => (
                    "instanceName = NULL",
                    ptr::null(),
                    FMI2_CO_SIMULATION,
                    guid.as_ptr(),
                    &callbacks,
                ),
                2 => (
                    "fmuGUID = NULL",
                    name.as_ptr(),
                    FMI2_CO_SIMULATION,
                    ptr::null(),
                    &callbacks,
                ),
                _ => (
                    "functions = NULL",
                    name.as_ptr(),
                    FMI2_CO_SIMULATION,
                    guid.as_ptr(),
                    ptr::null(),
                ),
            };
        // SAFETY: every pointer is NULL or valid for the call; a refused call keeps none.
        let c = unsafe { (self.f.instantiate)(name, kind, guid, uri.as_ptr(), callbacks, 0, 0) };
        self.note(format!("fmi2Instantiate({what}) -> {c:?}"));
        if c.is_null() {
            Ok(())
        } else {
            // SAFETY: the FMU handed it out.
            unsafe { (self.f.free_instance)(c) };
            Err(self.failure(
                format!("fmi2Instantiate with {what} returned an instance"),
                None,
            ))
        }
    }

    fn one_call(&mut self, s: &mut Session) -> Result<(), String> {
        // Weighted towards the calls that move the lifecycle on from the current state, so
        // that every state is reached often; every kind of call keeps some weight everywhere.
        let st = s.m.state;
        let w = |cond: bool, yes: usize| if cond { yes } else { 1 };
        let weights = [
            w(st == State::Instantiated, 12),                      // 0 setup
            w(st == State::Instantiated, 10),                      // 1 enter init
            w(st == State::InitializationMode, 12),                // 2 exit init
            w(st == State::StepComplete, 60),                      // 3 do step
            2,                                                     // 4 terminate
            w(matches!(st, State::Error | State::Terminated), 40), // 5 reset
            12,                                                    // 6 get
            12,                                                    // 7 set
            3,                                                     // 8 debug logging
            10,                                                    // 9 fmu state
            3,                                                     // 10 status
            1,                                                     // 11 unsupported
        ];
        // Which function each action calls, to keep orderly sessions to legal calls.
        let functions = [
            Function::SetupExperiment,
            Function::EnterInitializationMode,
            Function::ExitInitializationMode,
            Function::DoStep,
            Function::Terminate,
            Function::Reset,
            Function::Get,
            Function::Set,
            Function::SetDebugLogging,
            Function::FmuState,
            Function::GetStatus,
            Function::CancelStep,
        ];
        let mut weights = weights;
        if !self.bad(1.0) {
            for (w, f) in weights.iter_mut().zip(functions) {
                if legality(f, st) != Verdict::Legal {
                    *w = 0;
                }
            }
        }
        let total: usize = weights.iter().sum();
        let mut pick = self.rng.below(total);
        let mut action = 0;
        for (i, &wi) in weights.iter().enumerate() {
            if pick < wi {
                action = i;
                break;
            }
            pick -= wi;
        }
        match action {
            0 => self.setup_experiment(s),
            1 => self.enter_initialization(s),
            2 => self.exit_initialization(s),
            3 => self.do_step(s),
            4 => {
                let status = unsafe { (self.f.terminate)(s.v.c) };
                let v = legality(Function::Terminate, s.m.state);
                self.check(s, "fmi2Terminate".into(), Function::Terminate, v, status)
            }
            5 => {
                let status = unsafe { (self.f.reset)(s.v.c) };
                let v = legality(Function::Reset, s.m.state);
                self.check(s, "fmi2Reset".into(), Function::Reset, v, status)?;
                if status == FMI2_OK {
                    s.m = Model::fresh(State::Instantiated);
                }
                Ok(())
            }
            6 => self.get(s),
            7 => self.set(s),
            8 => self.debug_logging(s),
            9 => self.fmu_state(s),
            10 => self.status_query(s),
            _ => self.unsupported(s),
        }
    }

    fn setup_experiment(&mut self, s: &mut Session) -> Result<(), String> {
        let mut args = Verdict::Legal;
        let tol_defined = self.rng.chance(0.3);
        let tol = if self.rng.chance(0.8) {
            1e-6
        } else {
            *self.rng.pick(&[0.0, -1.0, f64::NAN, f64::INFINITY])
        };
        if tol_defined && !(tol > 0.0 && tol.is_finite()) {
            // The standard does not say what a bad tolerance for a fixed-step FMU means.
            args = args.and(Verdict::Unspecified);
        }
        let start = if self.rng.chance(0.9) {
            if self.rng.chance(0.5) {
                0.0
            } else {
                self.rng.range(-5.0, 5.0)
            }
        } else {
            args = Verdict::Illegal;
            *self.rng.pick(&[f64::NAN, f64::INFINITY, f64::NEG_INFINITY])
        };
        let stop_defined = self.rng.chance(0.3);
        let stop = if self.rng.chance(0.85) {
            start + self.rng.range(1e-3, 5.0)
        } else {
            *self.rng.pick(&[start - 1.0, f64::NAN, f64::NEG_INFINITY])
        };
        if stop_defined && !(stop.is_finite() && stop >= start) {
            args = Verdict::Illegal;
        }
        let status = unsafe {
            (self.f.setup_experiment)(
                s.v.c,
                tol_defined as Fmi2Boolean,
                tol,
                start,
                stop_defined as Fmi2Boolean,
                stop,
            )
        };
        let v = legality(Function::SetupExperiment, s.m.state).and(args);
        let call = format!(
            "fmi2SetupExperiment(tol {}{tol}, start {start}, stop {}{stop})",
            if tol_defined { "" } else { "undefined " },
            if stop_defined { "" } else { "undefined " }
        );
        self.check(s, call, Function::SetupExperiment, v, status)?;
        if status == FMI2_OK {
            s.m.start = Some(start);
            s.m.stop = stop_defined.then_some(stop);
        }
        Ok(())
    }

    fn enter_initialization(&mut self, s: &mut Session) -> Result<(), String> {
        let status = unsafe { (self.f.enter_initialization_mode)(s.v.c) };
        let mut v = legality(Function::EnterInitializationMode, s.m.state);
        if s.m.start.is_none() {
            // The standard expects fmi2SetupExperiment first, but does not say what else.
            v = v.and(Verdict::Unspecified);
        }
        let start = s.m.start;
        self.check(
            s,
            "fmi2EnterInitializationMode".into(),
            Function::EnterInitializationMode,
            v,
            status,
        )?;
        if status == FMI2_OK {
            s.m.time = start;
        }
        Ok(())
    }

    fn exit_initialization(&mut self, s: &mut Session) -> Result<(), String> {
        let status = unsafe { (self.f.exit_initialization_mode)(s.v.c) };
        let mut v = legality(Function::ExitInitializationMode, s.m.state);
        if s.m.tainted {
            v = v.and(Verdict::Unspecified);
        }
        self.check(
            s,
            "fmi2ExitInitializationMode".into(),
            Function::ExitInitializationMode,
            v,
            status,
        )
    }

    fn do_step(&mut self, s: &mut Session) -> Result<(), String> {
        let now = s.m.time.unwrap_or(0.0);
        let tol = 1e-9 * now.abs().max(1.0);
        let mut args = if s.m.time.is_some() {
            Verdict::Legal
        } else {
            Verdict::Unspecified
        };
        let t = match if self.bad(1.0) { self.rng.below(20) } else { 3 } {
            0 => {
                args = Verdict::Illegal;
                *self.rng.pick(&[f64::NAN, f64::INFINITY, -1e300])
            }
            1 => {
                args = args.and(Verdict::Illegal);
                now + *self.rng.pick(&[1e-3, -1e-3, 1.0, -100.0]) * now.abs().max(1.0)
            }
            // A host's clock drifting by rounding (fmpy sums h): within the tolerance.
            2 => now + 1e-3 * tol,
            _ => now,
        };
        if !t.is_finite() {
            // The clock can sit at f64::MAX after a huge step; an offset beyond it is infinite.
            args = Verdict::Illegal;
        }
        let h = match if self.bad(1.0) { self.rng.below(25) } else { 3 } {
            0 => {
                args = Verdict::Illegal;
                *self
                    .rng
                    .pick(&[0.0, -0.0, -1e-3, -1e300, f64::NAN, f64::INFINITY])
            }
            1 => {
                // Huge but finite: legal, yet an FMU may refuse what it cannot compute; it
                // must not hang on it.
                args = args.and(Verdict::Unspecified);
                *self.rng.pick(&[100.0, 1e12, 1e300, f64::MAX])
            }
            // Log-uniform over the steps hosts use.
            _ => 10f64.powf(self.rng.range(-6.0, -2.0)),
        };
        if let Some(stop) = s.m.stop {
            if t + h > stop + 1e-9 * stop.abs().max(1.0) {
                args = args.and(Verdict::Illegal);
            } else if t + h > stop - 1e-9 * stop.abs().max(1.0) {
                args = args.and(Verdict::Unspecified);
            }
        }
        let no_set_prior = self.rng.below(2) as Fmi2Boolean;
        if self.live_trace {
            eprintln!("calling fmi2DoStep({t:e}, {h:e}) in {:?}", s.m.state);
        }
        let status = unsafe { (self.f.do_step)(s.v.c, t, h, no_set_prior) };
        let mut v = legality(Function::DoStep, s.m.state).and(args);
        if s.m.tainted {
            v = v.and(Verdict::Unspecified);
        }
        let discard_ok: &[Fmi2Status] = if v == Verdict::Unspecified {
            &[FMI2_DISCARD]
        } else {
            &[]
        };
        self.check_in(
            s,
            format!("fmi2DoStep({t:e}, {h:e})"),
            Function::DoStep,
            v,
            status,
            discard_ok,
        )?;
        if status == FMI2_OK {
            self.stats.steps_ok += 1;
            s.m.time = Some(t + h);
        } else {
            s.m.time = None;
        }
        Ok(())
    }

    /// Value references for a call on `nvr` variables of accessor type `base`, and whether
    /// they all name such a variable.
    fn value_references(&mut self, base: BaseType, nvr: usize) -> (Vec<u32>, bool) {
        let of_type: Vec<u32> = self
            .target
            .vars
            .iter()
            .filter(|v| v.base == base)
            .map(|v| v.vr)
            .collect();
        let mut all_known = true;
        let vrs = (0..nvr)
            .map(|_| {
                if !of_type.is_empty() && !self.bad(0.15) {
                    *self.rng.pick(&of_type)
                } else if self.rng.chance(0.5) {
                    let any = self.rng.pick(&self.target.vars).vr;
                    all_known &= self.target.var(any, base).is_some();
                    any
                } else {
                    let vr = *self.rng.pick(&[u32::MAX, 999_999, 7, 99, 137, 1 << 31]);
                    all_known &= self.target.var(vr, base).is_some();
                    vr
                }
            })
            .collect();
        (vrs, all_known)
    }

    fn nvr(&mut self) -> usize {
        *self.rng.pick(&[0, 1, 1, 1, 2, 3, 6])
    }

    fn get(&mut self, s: &mut Session) -> Result<(), String> {
        let base = *self.rng.pick(&[
            BaseType::Real,
            BaseType::Real,
            BaseType::Integer,
            BaseType::Boolean,
            BaseType::String,
        ]);
        let nvr = self.nvr();
        let (vrs, known) = self.value_references(base, nvr);
        let null_vr = (nvr == 0 && self.rng.chance(0.5)) || self.bad(0.03);
        let null_values = (nvr == 0 && self.rng.chance(0.5)) || self.bad(0.03);
        let mut args = if known {
            Verdict::Legal
        } else {
            Verdict::Illegal
        };
        if nvr > 0 && (null_vr || null_values) {
            args = Verdict::Illegal;
        }
        let vp = if null_vr { ptr::null() } else { vrs.as_ptr() };
        let mut reals = vec![0.0f64; nvr];
        let mut ints = vec![0 as c_int; nvr];
        let mut strings = vec![ptr::null::<c_char>(); nvr];
        let status = unsafe {
            match base {
                BaseType::Real => (self.f.get_real)(
                    s.v.c,
                    vp,
                    nvr,
                    if null_values {
                        ptr::null_mut()
                    } else {
                        reals.as_mut_ptr()
                    },
                ),
                BaseType::Integer => (self.f.get_integer)(
                    s.v.c,
                    vp,
                    nvr,
                    if null_values {
                        ptr::null_mut()
                    } else {
                        ints.as_mut_ptr()
                    },
                ),
                BaseType::Boolean => (self.f.get_boolean)(
                    s.v.c,
                    vp,
                    nvr,
                    if null_values {
                        ptr::null_mut()
                    } else {
                        ints.as_mut_ptr()
                    },
                ),
                _ => (self.f.get_string)(
                    s.v.c,
                    vp,
                    nvr,
                    if null_values {
                        ptr::null_mut()
                    } else {
                        strings.as_mut_ptr()
                    },
                ),
            }
        };
        let mut v = legality(Function::Get, s.m.state).and(args);
        if s.m.tainted || (s.m.state == State::InitializationMode && s.m.time.is_none()) {
            v = v.and(Verdict::Unspecified);
        }
        let call = format!(
            "fmi2Get{base:?}(vr {}, nvr {nvr}, values {})",
            if null_vr {
                "NULL".to_string()
            } else {
                format!("{vrs:?}")
            },
            if null_values { "NULL" } else { "ok" }
        );
        self.check(s, call.clone(), Function::Get, v, status)?;
        if status == FMI2_OK && base == BaseType::Real {
            for (vr, value) in vrs.iter().zip(&reals) {
                let var = self.target.var(*vr, base);
                if var.is_some_and(|v| v.settability.causality == Causality::Output)
                    && !value.is_finite()
                {
                    return Err(self.failure(
                        format!(
                            "{call}: output {} = {value} read with fmi2OK",
                            var.unwrap().name
                        ),
                        Some(s),
                    ));
                }
            }
        }
        Ok(())
    }

    fn set(&mut self, s: &mut Session) -> Result<(), String> {
        let base = *self.rng.pick(&[
            BaseType::Real,
            BaseType::Real,
            BaseType::Real,
            BaseType::Integer,
            BaseType::Boolean,
            BaseType::String,
        ]);
        let nvr = self.nvr();
        let (vrs, _) = self.value_references(base, nvr);
        let null_vr = (nvr == 0 && self.rng.chance(0.5)) || self.bad(0.03);
        let null_values = (nvr == 0 && self.rng.chance(0.5)) || self.bad(0.03);
        let mut v = legality(Function::Set, s.m.state);
        if nvr > 0 && (null_vr || null_values) {
            v = Verdict::Illegal;
        }
        let mut doubtful = false;
        let mut reals = Vec::with_capacity(nvr);
        let mut ints = Vec::with_capacity(nvr);
        let texts = [c"", c"x", c"%s%n"];
        let mut strings = Vec::with_capacity(nvr);
        for &vr in &vrs {
            let var = self.target.var(vr, base).cloned();
            match &var {
                Some(var) => v = v.and(may_set(var.settability, s.m.state)),
                None => v = Verdict::Illegal,
            }
            let is_input = var
                .as_ref()
                .is_some_and(|v| v.settability.causality == Causality::Input);
            match base {
                BaseType::Real => {
                    let start = var.as_ref().and_then(|v| v.start_real);
                    let value = if is_input {
                        if !self.bad(0.15) {
                            self.rng.range(-VALID_INPUT, VALID_INPUT)
                        } else {
                            *self.rng.pick(&SPECIAL_REALS)
                        }
                    } else if let Some(start) = start.filter(|_| !self.bad(0.4)) {
                        start
                    } else if self.rng.chance(0.5) {
                        start.unwrap_or(1.0) * self.rng.range(0.5, 2.0)
                    } else {
                        *self.rng.pick(&SPECIAL_REALS)
                    };
                    let valid = if is_input {
                        value.is_finite() && value.abs() <= VALID_INPUT
                    } else {
                        start.is_some_and(|s| s.to_bits() == value.to_bits())
                    };
                    doubtful |= !valid;
                    reals.push(value);
                }
                BaseType::Integer => {
                    let start = var.as_ref().and_then(|v| v.start_integer);
                    let value = match start.filter(|_| self.rng.chance(0.6)) {
                        Some(start) => start,
                        None => *self
                            .rng
                            .pick(&[-1, 0, 1, 2, 3, 4, 5, 7, 9, i32::MIN, i32::MAX]),
                    };
                    doubtful |= start != Some(value);
                    ints.push(value);
                }
                BaseType::Boolean => ints.push(*self.rng.pick(&[0, 1, 2, -1])),
                _ => strings.push(if self.rng.chance(0.2) {
                    ptr::null()
                } else {
                    self.rng.pick(&texts).as_ptr()
                }),
            }
        }
        if doubtful {
            v = v.and(Verdict::Unspecified);
        }
        let vp = if null_vr { ptr::null() } else { vrs.as_ptr() };
        let status = unsafe {
            match base {
                BaseType::Real => (self.f.set_real)(
                    s.v.c,
                    vp,
                    nvr,
                    if null_values {
                        ptr::null()
                    } else {
                        reals.as_ptr()
                    },
                ),
                BaseType::Integer => (self.f.set_integer)(
                    s.v.c,
                    vp,
                    nvr,
                    if null_values {
                        ptr::null()
                    } else {
                        ints.as_ptr()
                    },
                ),
                BaseType::Boolean => (self.f.set_boolean)(
                    s.v.c,
                    vp,
                    nvr,
                    if null_values {
                        ptr::null()
                    } else {
                        ints.as_ptr()
                    },
                ),
                _ => (self.f.set_string)(
                    s.v.c,
                    vp,
                    nvr,
                    if null_values {
                        ptr::null()
                    } else {
                        strings.as_ptr()
                    },
                ),
            }
        };
        let shown = match base {
            BaseType::Real => format!("{reals:?}"),
            BaseType::String => format!("{} strings", strings.len()),
            _ => format!("{ints:?}"),
        };
        let call = format!(
            "fmi2Set{base:?}(vr {}, nvr {nvr}, values {})",
            if null_vr {
                "NULL".to_string()
            } else {
                format!("{vrs:?}")
            },
            if null_values {
                "NULL".to_string()
            } else {
                shown
            }
        );
        self.check(s, call, Function::Set, v, status)?;
        if status == FMI2_OK && doubtful {
            s.m.tainted = true;
        }
        Ok(())
    }

    fn debug_logging(&mut self, s: &mut Session) -> Result<(), String> {
        let n = *self.rng.pick(&[0usize, 1, 1, 2, 4]);
        let unknown = [c"noSuchCategory", c"", c"%s%n%x", c"logall"];
        let mut all_known = true;
        let mut names: Vec<*const c_char> = Vec::with_capacity(n);
        for _ in 0..n {
            if !self.bad(0.2) {
                names.push(self.rng.pick(&self.target.categories).as_ptr());
            } else if self.rng.chance(0.8) {
                all_known = false;
                names.push(self.rng.pick(&unknown).as_ptr());
            } else {
                all_known = false;
                names.push(ptr::null());
            }
        }
        let null_array = (n == 0 && self.rng.chance(0.5)) || self.rng.chance(0.03);
        let on = self.rng.below(2) as Fmi2Boolean;
        let status = unsafe {
            (self.f.set_debug_logging)(
                s.v.c,
                on,
                n,
                if null_array {
                    ptr::null()
                } else {
                    names.as_ptr()
                },
            )
        };
        let args = if (n > 0 && null_array) || !all_known {
            Verdict::Illegal
        } else {
            Verdict::Legal
        };
        let v = legality(Function::SetDebugLogging, s.m.state).and(args);
        let call = format!(
            "fmi2SetDebugLogging(on {on}, n {n}, {})",
            if null_array {
                "NULL"
            } else if all_known {
                "known"
            } else {
                "unknown or NULL names"
            }
        );
        self.check(s, call, Function::SetDebugLogging, v, status)?;
        if status == FMI2_OK {
            // All categories on, or the error category named, keeps errors logged; anything
            // else may switch them off (the standard leaves the details to the FMU).
            let names_error = names.iter().any(|&p| {
                !p.is_null()
                    && unsafe { std::ffi::CStr::from_ptr(p) }.to_bytes() == b"logStatusError"
            });
            s.errors_logged = on != 0 && (n == 0 || names_error);
        }
        Ok(())
    }

    /// A pointer that is not a live FMU state of this instance: freed, foreign or NULL.
    fn not_a_state(&mut self, s: &Session) -> (Fmi2FmuState, &'static str) {
        let live = |p: usize| s.states.iter().any(|(q, _)| *q == p);
        let freed: Vec<usize> = s.v.freed.iter().copied().filter(|p| !live(*p)).collect();
        // Drawn whether or not a freed address is left: which are left depends on the
        // addresses the allocator hands out again, and must not change the rest of the run,
        // or a seed would replay another run under another allocator or heap layout.
        let which = self.rng.next_u64() as usize;
        match self.rng.below(3) {
            0 if !freed.is_empty() => (freed[which % freed.len()] as Fmi2FmuState, "freed"),
            1 => (self.foreign.as_mut_ptr().cast(), "foreign"),
            _ => (
                (self.foreign.as_ptr() as usize + 3) as Fmi2FmuState,
                "misaligned foreign",
            ),
        }
    }

    fn fmu_state(&mut self, s: &mut Session) -> Result<(), String> {
        let legal = legality(Function::FmuState, s.m.state);
        let (Some(get), Some(set), Some(free), Some(size_of), Some(serialize), Some(deserialize)) = (
            self.f.get_fmu_state,
            self.f.set_fmu_state,
            self.f.free_fmu_state,
            self.f.serialized_fmu_state_size,
            self.f.serialize_fmu_state,
            self.f.deserialize_fmu_state,
        ) else {
            return Err("the FMU does not export the FMU-state functions it declares".into());
        };
        let have_live = !s.states.is_empty();
        match self.rng.below(6) {
            0 => {
                // fmi2GetFMUstate: into a new slot, over a live state, or through a bad slot.
                let r = self.rng.below(10);
                let (mut slot, what, args): (Fmi2FmuState, &str, Verdict) =
                    if r < 7 || !have_live && r < 9 {
                        (ptr::null_mut(), "new", Verdict::Legal)
                    } else if r < 9 {
                        let p = self.rng.pick(&s.states).0;
                        (p as Fmi2FmuState, "over a live state", Verdict::Legal)
                    } else {
                        let (p, what) = self.not_a_state(s);
                        (p, what, Verdict::Illegal)
                    };
                let before = slot as usize;
                let null_slot = self.rng.chance(0.03);
                let status = unsafe {
                    get(
                        s.v.c,
                        if null_slot {
                            ptr::null_mut()
                        } else {
                            &mut slot
                        },
                    )
                };
                let v = legal.and(if null_slot { Verdict::Illegal } else { args });
                self.check(
                    s,
                    format!(
                        "fmi2GetFMUstate({}{what})",
                        if null_slot { "NULL slot, " } else { "" }
                    ),
                    Function::FmuState,
                    v,
                    status,
                )?;
                if status == FMI2_OK {
                    if slot.is_null() {
                        return Err(
                            self.failure("fmi2GetFMUstate: OK but no state".into(), Some(s))
                        );
                    }
                    s.states
                        .retain(|(p, _)| *p != before && *p != slot as usize);
                    s.states.push((slot as usize, s.m.clone()));
                }
                Ok(())
            }
            1 => {
                let (state, what, args, restored) = if have_live && self.rng.chance(0.75) {
                    let (p, m) = self.rng.pick(&s.states).clone();
                    let v = if m.state == State::Error {
                        Verdict::Unspecified
                    } else {
                        Verdict::Legal
                    };
                    (p as Fmi2FmuState, "live", v, Some(m))
                } else if self.rng.chance(0.3) {
                    (ptr::null_mut(), "NULL", Verdict::Illegal, None)
                } else {
                    let (p, what) = self.not_a_state(s);
                    (p, what, Verdict::Illegal, None)
                };
                let status = unsafe { set(s.v.c, state) };
                self.check(
                    s,
                    format!("fmi2SetFMUstate({what})"),
                    Function::FmuState,
                    legal.and(args),
                    status,
                )?;
                if status == FMI2_OK {
                    if let Some(m) = restored {
                        s.m = m;
                    }
                }
                Ok(())
            }
            2 => {
                let null_slot = self.rng.chance(0.03);
                let r = self.rng.below(10);
                let (mut slot, what, args, index) = if have_live && r < 7 {
                    let i = self.rng.below(s.states.len());
                    (
                        s.states[i].0 as Fmi2FmuState,
                        "live",
                        Verdict::Legal,
                        Some(i),
                    )
                } else if r < 8 {
                    // The standard: a NULL state is ignored.
                    (ptr::null_mut(), "*slot NULL", Verdict::Legal, None)
                } else {
                    let (p, what) = self.not_a_state(s);
                    (p, what, Verdict::Illegal, None)
                };
                let status = unsafe {
                    free(
                        s.v.c,
                        if null_slot {
                            ptr::null_mut()
                        } else {
                            &mut slot
                        },
                    )
                };
                let v = legal.and(if null_slot { Verdict::Illegal } else { args });
                self.check(
                    s,
                    format!("fmi2FreeFMUstate({what})"),
                    Function::FmuState,
                    v,
                    status,
                )?;
                if let (FMI2_OK, Some(i), false) = (status, index, null_slot) {
                    let (p, _) = s.states.swap_remove(i);
                    s.v.freed.push(p);
                    if !slot.is_null() {
                        return Err(self.failure(
                            "fmi2FreeFMUstate: OK but the slot was not set to NULL".into(),
                            Some(s),
                        ));
                    }
                }
                Ok(())
            }
            3 | 4 => {
                // Serialize: size first, then the bytes into a buffer of the right size or not.
                let (state, args, model) = if have_live && self.rng.chance(0.85) {
                    let (p, m) = self.rng.pick(&s.states).clone();
                    (p as Fmi2FmuState, Verdict::Legal, Some(m))
                } else {
                    let (p, _) = self.not_a_state(s);
                    (p, Verdict::Illegal, None)
                };
                let mut size = 0usize;
                let null_size = self.rng.chance(0.03);
                let status = unsafe {
                    size_of(
                        s.v.c,
                        state,
                        if null_size {
                            ptr::null_mut()
                        } else {
                            &mut size
                        },
                    )
                };
                let v = legal.and(if null_size { Verdict::Illegal } else { args });
                self.check(
                    s,
                    "fmi2SerializedFMUstateSize".into(),
                    Function::FmuState,
                    v,
                    status,
                )?;
                if status != FMI2_OK {
                    return Ok(());
                }
                let (len, args) = match self.rng.below(10) {
                    0 if size > 0 => (size - 1 - self.rng.below(size), Verdict::Illegal),
                    // The standard speaks of "the byte vector of length size" obtained from
                    // fmi2SerializedFMUstateSize; whether a longer one is fine it leaves open.
                    1 => (size + 1 + self.rng.below(64), Verdict::Unspecified),
                    _ => (size, Verdict::Legal),
                };
                let null_buffer = self.rng.chance(0.03);
                let mut buffer = vec![0x5a as Fmi2Byte; len];
                let legal = legality(Function::FmuState, s.m.state);
                let status = unsafe {
                    serialize(
                        s.v.c,
                        state,
                        if null_buffer {
                            ptr::null_mut()
                        } else {
                            buffer.as_mut_ptr()
                        },
                        len,
                    )
                };
                let v = legal.and(if null_buffer { Verdict::Illegal } else { args });
                self.check(
                    s,
                    format!("fmi2SerializeFMUstate(size {len} of {size})"),
                    Function::FmuState,
                    v,
                    status,
                )?;
                if status == FMI2_OK {
                    if let Some(model) = model {
                        let bytes = buffer[..size].iter().map(|&b| b as u8).collect();
                        let blob = Blob { bytes, model };
                        if self.blobs.len() < 32 {
                            self.blobs.push(blob);
                        } else {
                            let i = self.rng.below(self.blobs.len());
                            self.blobs[i] = blob;
                        }
                    }
                }
                Ok(())
            }
            _ => {
                let (bytes, what, args, model) = self.state_bytes();
                let null_bytes = bytes.is_empty() && self.rng.chance(0.5);
                let mut slot: Fmi2FmuState = ptr::null_mut();
                let status = unsafe {
                    deserialize(
                        s.v.c,
                        if null_bytes {
                            ptr::null()
                        } else {
                            bytes.as_ptr().cast()
                        },
                        bytes.len(),
                        &mut slot,
                    )
                };
                let v = legal.and(args);
                self.check(
                    s,
                    format!("fmi2DeSerializeFMUstate({what}, {} bytes)", bytes.len()),
                    Function::FmuState,
                    v,
                    status,
                )?;
                if status == FMI2_OK {
                    match model {
                        Some(m) if !slot.is_null() => s.states.push((slot as usize, m)),
                        _ => {
                            return Err(self.failure(
                                format!(
                                    "fmi2DeSerializeFMUstate({what}) gave OK without a valid state"
                                ),
                                Some(s),
                            ))
                        }
                    }
                }
                Ok(())
            }
        }
    }

    /// Bytes to deserialize: a state this FMU serialized, or a corruption of one, or garbage.
    fn state_bytes(&mut self) -> (Vec<u8>, &'static str, Verdict, Option<Model>) {
        if self.blobs.is_empty() || self.rng.chance(0.1) {
            let n = self.rng.below(200);
            let bytes = (0..n).map(|_| self.rng.next_u64() as u8).collect();
            return (bytes, "random bytes", Verdict::Illegal, None);
        }
        let i = self.rng.below(self.blobs.len());
        let blob = &self.blobs[i];
        let mut bytes = blob.bytes.clone();
        let model = blob.model.clone();
        match self.rng.below(10) {
            0..=4 => {
                let v = if model.state == State::Error {
                    Verdict::Unspecified
                } else {
                    Verdict::Legal
                };
                (bytes, "valid", v, Some(model))
            }
            5 => {
                let n = self.rng.below(bytes.len());
                bytes.truncate(n);
                (bytes, "truncated", Verdict::Illegal, None)
            }
            6 => {
                bytes.push(self.rng.next_u64() as u8);
                (bytes, "with a trailing byte", Verdict::Illegal, None)
            }
            _ => {
                // One byte changed: the checksum catches every single-byte change.
                let k = self.rng.below(bytes.len());
                bytes[k] ^= 1 + self.rng.below(255) as u8;
                (bytes, "one byte changed", Verdict::Illegal, None)
            }
        }
    }

    fn status_query(&mut self, s: &mut Session) -> Result<(), String> {
        let which = self.rng.below(5);
        let kind: Fmi2StatusKind = if self.rng.chance(0.85) {
            self.rng.below(4) as Fmi2StatusKind
        } else {
            *self.rng.pick(&[-1, 4, 1000, c_int::MIN])
        };
        let null_value = self.rng.chance(0.05);
        // The kinds the standard defines for each function.
        let defined = match which {
            0 => kind == FMI2_DO_STEP_STATUS || kind == FMI2_PENDING_STATUS,
            1 => kind == FMI2_LAST_SUCCESSFUL_TIME,
            2 => false,
            3 => kind == FMI2_TERMINATED,
            _ => kind == FMI2_PENDING_STATUS,
        };
        let mut status_value: Fmi2Status = -7;
        let mut real = f64::NAN;
        let mut int: c_int = -7;
        let mut text: Fmi2String = ptr::null();
        let status = unsafe {
            match which {
                0 => (self.f.get_status)(
                    s.v.c,
                    kind,
                    if null_value {
                        ptr::null_mut()
                    } else {
                        &mut status_value
                    },
                ),
                1 => (self.f.get_real_status)(
                    s.v.c,
                    kind,
                    if null_value {
                        ptr::null_mut()
                    } else {
                        &mut real
                    },
                ),
                2 => (self.f.get_integer_status)(
                    s.v.c,
                    kind,
                    if null_value {
                        ptr::null_mut()
                    } else {
                        &mut int
                    },
                ),
                3 => (self.f.get_boolean_status)(
                    s.v.c,
                    kind,
                    if null_value {
                        ptr::null_mut()
                    } else {
                        &mut int
                    },
                ),
                _ => (self.f.get_string_status)(
                    s.v.c,
                    kind,
                    if null_value {
                        ptr::null_mut()
                    } else {
                        &mut text
                    },
                ),
            }
        };
        let names = [
            "fmi2GetStatus",
            "fmi2GetRealStatus",
            "fmi2GetIntegerStatus",
            "fmi2GetBooleanStatus",
            "fmi2GetStringStatus",
        ];
        let call = format!(
            "{}(kind {kind}{})",
            names[which],
            if null_value { ", NULL" } else { "" }
        );
        let state_verdict = legality(Function::GetStatus, s.m.state);
        // Discard is the standard's answer for status it cannot give; an undefined kind may
        // also be an error.
        let (v, extra): (Verdict, &[Fmi2Status]) = match state_verdict {
            Verdict::Illegal => (Verdict::Illegal, &[]),
            _ if null_value => (Verdict::Illegal, &[]),
            Verdict::Unspecified => (Verdict::Unspecified, &[FMI2_DISCARD]),
            Verdict::Legal if defined => (Verdict::Legal, &[FMI2_DISCARD]),
            Verdict::Legal => (Verdict::Illegal, &[FMI2_DISCARD]),
        };
        let state = s.m.state;
        let time = s.m.time;
        self.check_in(s, call.clone(), Function::GetStatus, v, status, extra)?;
        if status == FMI2_OK && !defined {
            return Err(self.failure(
                format!("{call}: fmi2OK for a status kind the function does not have"),
                Some(s),
            ));
        }
        if status == FMI2_OK
            && which == 1
            && matches!(state, State::StepComplete | State::Terminated)
        {
            if let Some(t) = time {
                if (real - t).abs() > 1e-9 * t.abs().max(1.0) {
                    return Err(self.failure(
                        format!("{call}: last successful time {real}, the instance is at {t}"),
                        Some(s),
                    ));
                }
            }
        }
        if status == FMI2_OK && which == 3 && !(int == 0 || int == 1) {
            return Err(self.failure(
                format!("{call}: boolean {int} is neither true nor false"),
                Some(s),
            ));
        }
        Ok(())
    }

    fn interpolates_inputs(&self) -> bool {
        self.target
            .fmu
            .description()
            .co_simulation()
            .is_some_and(|cs| cs.can_interpolate_inputs)
    }

    /// Functions behind capability flags our FMUs declare false: always refused.
    fn unsupported(&mut self, s: &mut Session) -> Result<(), String> {
        let vr = self.target.vars[0].vr;
        let order: c_int = 1;
        let mut value = 0.0f64;
        let dv = 1.0f64;
        let (call, status) = unsafe {
            match self.rng.below(4) {
                0 => match self.f.cancel_step {
                    Some(f) => ("fmi2CancelStep", f(s.v.c)),
                    None => return Ok(()),
                },
                1 => match self.f.get_directional_derivative {
                    Some(f) => (
                        "fmi2GetDirectionalDerivative",
                        f(s.v.c, &vr, 1, &vr, 1, &dv, &mut value),
                    ),
                    None => return Ok(()),
                },
                2 => match self.f.set_real_input_derivatives {
                    // An FMU that declares canInterpolateInputs takes them (its own tests
                    // check how); refused only where the flag is off.
                    Some(_) if self.interpolates_inputs() => return Ok(()),
                    Some(f) => ("fmi2SetRealInputDerivatives", f(s.v.c, &vr, 1, &order, &dv)),
                    None => return Ok(()),
                },
                _ => match self.f.get_real_output_derivatives {
                    Some(f) => (
                        "fmi2GetRealOutputDerivatives",
                        f(s.v.c, &vr, 1, &order, &mut value),
                    ),
                    None => return Ok(()),
                },
            }
        };
        let function = if call == "fmi2CancelStep" {
            Function::CancelStep
        } else {
            // Not a state-machine question: the capability is off, so the call is invalid.
            Function::Get
        };
        self.check(s, call.into(), function, Verdict::Illegal, status)
    }
}
