//! The call fuzzer's Model Exchange part: random sequences of the arm's Model Exchange calls,
//! legal and illegal, with lengths, pointers, times and states both valid and not, on FMI 2.0
//! or FMI 3.0 (through [`crate::me_host`]), each checked against [`crate::me_model`]: the
//! status is the one the verdict allows, a refusal logs a message naming the call, and the
//! model then follows the FMU's answer. What a legal call returns is checked too: the states
//! read back are the ones last set (or restored), derivatives and nominals are finite.
//!
//! Runs in process (`tests/tests/fuzz_calls.rs`), a crash failing the test binary.

use std::ptr;

use plant_fmu::fmu::vr;

use crate::call_fuzz::Stats;
use crate::fmi_model::Verdict;
use crate::me_host::{Api, Call, MeFmu, MeInstance};
use crate::me_model::{legality, may_get, may_set, next_state, Function, Kind, State};
use crate::rng::Rng;

const OK: i32 = 0;
const ERROR: i32 = 3;
const TRACE: usize = 40;

/// What the model knows of the instance.
#[derive(Clone, Debug)]
struct Known {
    state: State,
    /// The continuous states last set or restored, once known exactly.
    x: Option<[f64; 4]>,
    /// Which of the torques the fuzzer sets (tau1, tau_d2) hold a non-finite value:
    /// derivatives must then be refused.
    bad_input: [bool; 2],
    /// States so large that the accelerations may overflow: derivatives may be refused.
    wild: bool,
}

impl Known {
    fn fresh() -> Known {
        Known {
            state: State::Instantiated,
            x: None,
            bad_input: [false; 2],
            wild: false,
        }
    }
}

struct Fuzz<'a> {
    fmu: &'a MeFmu,
    api: Api,
    rng: Rng,
    stats: Stats,
    trace: Vec<String>,
}

/// One batch of at least `calls` calls on the arm's Model Exchange FMU of `api`, from `seed`;
/// `Err` describes the first violation with the calls before it.
pub fn fuzz(api: Api, seed: u64, calls: usize) -> Result<Stats, String> {
    let fmu = MeFmu::load(api, "TwoLinkArm.fmu");
    let controller = MeFmu::load(api, "BacksteppingSMC.fmu");
    let mut fz = Fuzz {
        fmu: &fmu,
        api,
        rng: Rng::new(seed),
        stats: Stats::default(),
        trace: Vec::new(),
    };
    while fz.stats.calls < calls {
        if fz.rng.chance(0.05) {
            // The controller has no Model Exchange: always refused.
            fz.stats.calls += 1;
            if controller.instantiate("me", true).is_ok() {
                return Err("BacksteppingSMC gave a Model Exchange instance".into());
            }
        }
        let n = 1 + fz.rng.below(200);
        fz.session(n)?;
    }
    Ok(fz.stats)
}

impl Fuzz<'_> {
    fn note(&mut self, line: String) {
        if self.trace.len() == TRACE {
            self.trace.remove(0);
        }
        self.trace.push(line);
    }

    fn failure(&self, what: String, inst: &MeInstance, k: &Known) -> String {
        let mut out = format!("{what}\nlast calls (oldest first):\n");
        for line in &self.trace {
            out.push_str(&format!("  {line}\n"));
        }
        out.push_str(&format!("model: {k:?}\nFMU log (last messages):\n"));
        let messages = inst.messages();
        for m in &messages[messages.len().saturating_sub(6)..] {
            out.push_str(&format!("  {m}\n"));
        }
        out
    }

    fn session(&mut self, calls: usize) -> Result<(), String> {
        self.stats.instances += 1;
        self.stats.calls += 1;
        let inst = self
            .fmu
            .instantiate("mefuzz", true)
            .map_err(|log| format!("Model Exchange instantiation refused: {log:?}"))?;
        self.note("instantiate (Model Exchange) -> OK".into());
        let mut k = Known::fresh();
        let mut saved: Vec<(*mut std::ffi::c_void, Known)> = Vec::new();
        for _ in 0..calls {
            self.one_call(&inst, &mut k, &mut saved)?;
        }
        for (state, _) in saved {
            self.stats.calls += 1;
            if inst.free_state(state) != OK {
                return Err(self.failure("freeing an FMU state failed".into(), &inst, &k));
            }
        }
        self.stats.calls += 1;
        Ok(())
    }

    /// Checks `status` against `verdict`, that a refusal was logged naming `name`, and moves
    /// the model on.
    #[allow(clippy::too_many_arguments)]
    fn check(
        &mut self,
        inst: &MeInstance,
        k: &mut Known,
        logged_before: usize,
        name: &str,
        call: String,
        function: Function,
        verdict: Verdict,
        status: i32,
    ) -> Result<(), String> {
        self.note(format!(
            "{call} -> {status} [model: {verdict:?} in {:?}]",
            k.state
        ));
        self.stats.calls += 1;
        match status {
            OK => self.stats.ok += 1,
            ERROR => self.stats.error += 1,
            _ => {}
        }
        let allowed = match verdict {
            Verdict::Legal => status == OK,
            Verdict::Illegal => status == ERROR,
            Verdict::Unspecified => status == OK || status == ERROR,
        };
        if !allowed {
            return Err(self.failure(
                format!("{call} returned {status}, the model says {verdict:?}"),
                inst,
                k,
            ));
        }
        if status == ERROR {
            let messages = inst.messages();
            let new = &messages[logged_before.min(messages.len())..];
            if !new.iter().any(|m| m.contains(name)) {
                return Err(self.failure(
                    format!("{call} was refused without a message naming {name}: {new:?}"),
                    inst,
                    k,
                ));
            }
        }
        match next_state(self.api, function, k.state, status) {
            Some(next) => k.state = next,
            None => return Err(self.failure(format!("{call}: fatal"), inst, k)),
        }
        Ok(())
    }

    /// A state vector: mostly moderate, sometimes huge, sometimes not finite.
    fn states(&mut self) -> ([f64; 4], bool, bool) {
        let mut x = [0.0; 4];
        for xi in &mut x {
            *xi = self.rng.range(-4.0, 4.0);
        }
        let (mut wild, mut finite) = (false, true);
        if self.rng.chance(0.05) {
            x[self.rng.below(4)] = *self.rng.pick(&[1e200, -1e150, 1e20]);
            wild = true;
        }
        if self.rng.chance(0.05) {
            x[self.rng.below(4)] = *self.rng.pick(&[f64::NAN, f64::INFINITY, f64::NEG_INFINITY]);
            finite = false;
        }
        (x, wild, finite)
    }

    fn one_call(
        &mut self,
        inst: &MeInstance,
        k: &mut Known,
        saved: &mut Vec<(*mut std::ffi::c_void, Known)>,
    ) -> Result<(), String> {
        let api = self.api;
        let st = k.state;
        let w = |cond: bool, yes: usize| if cond { yes } else { 1 };
        // Weighted towards what moves the lifecycle on from the current state.
        let weights = [
            w(st == State::Instantiated, 10),       // 0 enter initialization
            w(st == State::InitializationMode, 10), // 1 exit initialization
            w(st == State::EventMode, 8),           // 2 enter continuous time
            w(st == State::ContinuousTimeMode, 3),  // 3 enter event mode
            w(st == State::EventMode, 3),           // 4 update discrete states
            w(st == State::ContinuousTimeMode, 20), // 5 set time
            w(st == State::ContinuousTimeMode, 20), // 6 set states
            w(st == State::ContinuousTimeMode, 20), // 7 get derivatives
            4,                                      // 8 get states / nominals / indicators
            w(st == State::ContinuousTimeMode, 6),  // 9 completed integrator step
            2,                                      // 10 terminate
            w(matches!(st, State::Terminated | State::Error), 20), // 11 reset
            6,                                      // 12 get a variable
            6,                                      // 13 set a variable
            3,                                      // 14 FMU state
            1,                                      // 15 a Co-Simulation step
        ];
        let total: usize = weights.iter().sum();
        let mut pick = self.rng.below(total);
        let mut choice = 0;
        for (i, &wt) in weights.iter().enumerate() {
            if pick < wt {
                choice = i;
                break;
            }
            pick -= wt;
        }
        let before = inst.messages().len();
        let simple = |call: Call| (Function::Me(call), api.name(call));
        match choice {
            0 => {
                let f = Function::EnterInitializationMode;
                let s = inst.enter_initialization_mode(0.0);
                let name = match api {
                    Api::Fmi2 => "fmi2",
                    Api::Fmi3 => "fmi3EnterInitializationMode",
                };
                let v = legality(api, f, st);
                self.check(
                    inst,
                    k,
                    before,
                    name,
                    "enter initialization".into(),
                    f,
                    v,
                    s,
                )?;
            }
            1..=4 | 9 | 10 | 15 => {
                let call = match choice {
                    1 => Call::ExitInitializationMode,
                    2 => Call::EnterContinuousTimeMode,
                    3 => Call::EnterEventMode,
                    4 => Call::UpdateDiscreteStates,
                    9 => Call::CompletedIntegratorStep,
                    10 => Call::Terminate,
                    _ => Call::DoStep,
                };
                let (f, name) = simple(call);
                let v = legality(api, f, st);
                let (s, asked) = match call {
                    Call::UpdateDiscreteStates => inst.update_discrete_states(),
                    Call::CompletedIntegratorStep => inst.completed_integrator_step(),
                    _ => (inst.probe(call), false),
                };
                if s == OK && asked {
                    return Err(self.failure(format!("{name} asked for an event"), inst, k));
                }
                self.check(inst, k, before, name, name.into(), f, v, s)?;
                if s == OK && call == Call::ExitInitializationMode {
                    // Initialization set the states from the parameters.
                    k.x = Some([0.5, -0.5, 0.3, 0.5]);
                }
            }
            5 => {
                let (f, name) = simple(Call::SetTime);
                let t = if self.rng.chance(0.05) {
                    f64::NAN
                } else {
                    self.rng.range(-10.0, 100.0)
                };
                let v = legality(api, f, st).and(if t.is_finite() {
                    Verdict::Legal
                } else {
                    Verdict::Illegal
                });
                let s = inst.set_time(t);
                self.check(inst, k, before, name, format!("{name}({t})"), f, v, s)?;
            }
            6 => {
                let (f, name) = simple(Call::SetContinuousStates);
                let (x, wild, finite) = self.states();
                let (n, null) = self.length();
                let v = legality(api, f, st)
                    .and(length_verdict(n, null, 4))
                    .and(if finite {
                        Verdict::Legal
                    } else {
                        Verdict::Illegal
                    });
                let s = if null {
                    inst.set_states_raw(ptr::null(), n)
                } else if n <= 4 {
                    inst.set_states(&x[..n])
                } else {
                    let mut long = x.to_vec();
                    long.push(0.0);
                    inst.set_states(&long)
                };
                self.check(
                    inst,
                    k,
                    before,
                    name,
                    format!("{name}({x:?}, n = {n}, NULL {null})"),
                    f,
                    v,
                    s,
                )?;
                if s == OK {
                    k.x = Some(x);
                    k.wild = wild;
                }
            }
            7 | 8 => {
                let call = if choice == 7 {
                    Call::GetDerivatives
                } else {
                    *self.rng.pick(&[
                        Call::GetContinuousStates,
                        Call::GetNominals,
                        Call::GetEventIndicators,
                    ])
                };
                let (f, name) = simple(call);
                let expected_n = if call == Call::GetEventIndicators {
                    0
                } else {
                    4
                };
                let (n, null) = if call == Call::GetEventIndicators && !self.rng.chance(0.3) {
                    (0, self.rng.chance(0.5))
                } else {
                    self.length()
                };
                let mut v = legality(api, f, st).and(length_verdict(n, null, expected_n));
                if call == Call::GetDerivatives && v == Verdict::Legal {
                    if k.bad_input.contains(&true) {
                        v = Verdict::Illegal;
                    } else if k.wild {
                        v = Verdict::Unspecified;
                    }
                }
                let (s, out) = if null {
                    (inst.get_vector_raw(call, ptr::null_mut(), n), Vec::new())
                } else {
                    inst.get_vector(call, n)
                };
                self.check(
                    inst,
                    k,
                    before,
                    name,
                    format!("{name}(n = {n}, NULL {null})"),
                    f,
                    v,
                    s,
                )?;
                if s == OK {
                    let fine = match call {
                        Call::GetContinuousStates => k.x.is_none_or(|x| {
                            out.iter().zip(x).all(|(a, b)| a.to_bits() == b.to_bits())
                        }),
                        Call::GetNominals => out.iter().all(|&v| v == 1.0),
                        _ => out.iter().all(|v| v.is_finite()),
                    };
                    if !fine {
                        return Err(self.failure(
                            format!("{name} gave {out:?}, the model holds {:?}", k.x),
                            inst,
                            k,
                        ));
                    }
                }
            }
            11 => {
                let f = Function::Reset;
                let name = match api {
                    Api::Fmi2 => "fmi2Reset",
                    Api::Fmi3 => "fmi3Reset",
                };
                let v = legality(api, f, st);
                let s = inst.reset();
                self.check(inst, k, before, name, name.into(), f, v, s)?;
                if s == OK {
                    *k = Known::fresh();
                }
            }
            12 => {
                let (r, kind) = *self.rng.pick(&[
                    (vr::TAU1, Kind::Input),
                    (vr::M1, Kind::Parameter),
                    (vr::Q2, Kind::Output),
                    (vr::DER_DQ1, Kind::Derivative),
                    (999, Kind::Unknown),
                ]);
                let f = Function::Get;
                let name = match api {
                    Api::Fmi2 => "fmi2GetReal",
                    Api::Fmi3 => "fmi3GetFloat64",
                };
                let v = legality(api, f, st).and(may_get(api, kind, st));
                let (s, value) = inst.get_real(r);
                self.check(inst, k, before, name, format!("{name}({r})"), f, v, s)?;
                if s == OK && kind == Kind::Output && !value.is_finite() && !k.wild {
                    return Err(self.failure(format!("{name}({r}) gave {value}"), inst, k));
                }
            }
            13 => {
                let (r, kind) = *self.rng.pick(&[
                    (vr::TAU1, Kind::Input),
                    (vr::TAU_D2, Kind::Input),
                    (vr::M1, Kind::Parameter),
                    (vr::Q1, Kind::Output),
                    (vr::DER_Q1, Kind::Derivative),
                    (999, Kind::Unknown),
                ]);
                // Parameters keep their start value: a model that refuses a changed one
                // later is Co-Simulation's fuzzer's business.
                let value = match kind {
                    Kind::Parameter => 4.0,
                    _ if self.rng.chance(0.1) => f64::NAN,
                    _ => self.rng.range(-50.0, 50.0),
                };
                let f = Function::Set;
                let name = match api {
                    Api::Fmi2 => "fmi2SetReal",
                    Api::Fmi3 => "fmi3SetFloat64",
                };
                let v = legality(api, f, st).and(may_set(api, kind, st));
                let s = inst.set_real(r, value);
                self.check(
                    inst,
                    k,
                    before,
                    name,
                    format!("{name}({r}, {value})"),
                    f,
                    v,
                    s,
                )?;
                if s == OK && kind == Kind::Input {
                    k.bad_input[usize::from(r == vr::TAU_D2)] = !value.is_finite();
                }
            }
            _ => {
                // FMU states: take one, restore one (into the same instance), or free one.
                let f = Function::FmuState;
                let what = self.rng.below(3);
                if what == 0 || saved.is_empty() {
                    let (s, state) = inst.get_state();
                    let v = legality(api, f, st);
                    self.check(inst, k, before, "FMU", "get FMU state".into(), f, v, s)?;
                    if s == OK {
                        if self.rng.chance(0.3) {
                            // Through its bytes: the copy must be the same state.
                            let bytes = inst.serialize(state);
                            let (s2, copy) = inst.deserialize(&bytes);
                            self.stats.calls += 3;
                            if s2 != OK || inst.free_state(state) != OK {
                                return Err(self.failure("serialization failed".into(), inst, k));
                            }
                            saved.push((copy, k.clone()));
                        } else {
                            saved.push((state, k.clone()));
                        }
                    }
                } else if what == 1 {
                    let i = self.rng.below(saved.len());
                    let (state, at) = saved[i].clone();
                    let s = inst.set_state(state);
                    let v = legality(api, f, st);
                    self.check(inst, k, before, "FMU", "set FMU state".into(), f, v, s)?;
                    if s == OK {
                        *k = at;
                    }
                } else {
                    let i = self.rng.below(saved.len());
                    let (state, _) = saved.swap_remove(i);
                    let s = inst.free_state(state);
                    let v = legality(api, f, st);
                    self.check(inst, k, before, "FMU", "free FMU state".into(), f, v, s)?;
                }
            }
        }
        Ok(())
    }

    /// An array length and whether the pointer is NULL: mostly the model's 4.
    fn length(&mut self) -> (usize, bool) {
        if self.rng.chance(0.85) {
            (4, self.rng.chance(0.03))
        } else {
            (*self.rng.pick(&[0usize, 1, 3, 5]), false)
        }
    }
}

/// A length and pointer against the model's length: wrong lengths and NULL with a non-zero
/// length are refused.
fn length_verdict(n: usize, null: bool, expected: usize) -> Verdict {
    if n != expected || (null && n > 0) {
        Verdict::Illegal
    } else {
        Verdict::Legal
    }
}
