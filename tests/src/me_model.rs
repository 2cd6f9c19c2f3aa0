//! An independent model of what Model Exchange allows, FMI 2.0 (section 3.2.3) and FMI 3.0
//! (section 3.3), written from the standards' state tables to check the arm against. Like
//! [`crate::fmi_model`] it shares no code with the export layers.
//!
//! The project's decisions on top of the standards are those of Co-Simulation: an error
//! moves an FMI 2.0 instance to Error (where the getters, the FMU-state functions, logging
//! and reset remain) and an FMI 3.0 instance to Terminated.

use crate::fmi_model::Verdict;
use crate::me_host::{Api, Call};

/// The states of a Model Exchange instance of the arm (no Configuration Mode: no structural
/// parameters). `Error` is FMI 2.0's only.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    Instantiated,
    InitializationMode,
    EventMode,
    ContinuousTimeMode,
    Terminated,
    Error,
}

/// What the fuzzer calls besides the [`Call`]s.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Function {
    Me(Call),
    /// Setup (FMI 2.0) and Enter Initialization Mode.
    EnterInitializationMode,
    Reset,
    /// Get, set and free an FMU state, serialize it.
    FmuState,
    /// `fmi2GetReal` / `fmi3GetFloat64`; which variable: [`may_get`].
    Get,
    /// `fmi2SetReal` / `fmi3SetFloat64`; which variable: [`may_set`].
    Set,
}

/// The kinds of variable the fuzzer reads and sets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A continuous input (a torque).
    Input,
    /// A fixed parameter.
    Parameter,
    /// An output that is a state.
    Output,
    /// A state derivative (a calculated local).
    Derivative,
    /// No variable has the value reference.
    Unknown,
}

fn verdict(legal: bool) -> Verdict {
    if legal {
        Verdict::Legal
    } else {
        Verdict::Illegal
    }
}

/// Whether `function` may be called in `state`.
pub fn legality(api: Api, function: Function, state: State) -> Verdict {
    use State as S;
    let f3 = api == Api::Fmi3;
    let legal = match function {
        Function::EnterInitializationMode => state == S::Instantiated,
        Function::Reset | Function::FmuState => true,
        Function::Get => match state {
            S::Instantiated => f3,
            _ => true,
        },
        Function::Set => matches!(
            state,
            S::Instantiated | S::InitializationMode | S::EventMode | S::ContinuousTimeMode
        ),
        Function::Me(call) => match call {
            Call::EnterEventMode => {
                state == S::ContinuousTimeMode || (!f3 && state == S::EventMode)
            }
            Call::UpdateDiscreteStates | Call::EnterContinuousTimeMode => state == S::EventMode,
            Call::CompletedIntegratorStep | Call::SetContinuousStates => {
                state == S::ContinuousTimeMode
            }
            Call::SetTime => matches!(state, S::EventMode | S::ContinuousTimeMode),
            Call::GetDerivatives => match state {
                S::EventMode | S::ContinuousTimeMode | S::Terminated | S::Error => true,
                S::InitializationMode => f3,
                S::Instantiated => false,
            },
            Call::GetEventIndicators | Call::GetContinuousStates => state != S::Instantiated,
            Call::GetNominals => state != S::InitializationMode || f3,
            Call::ExitInitializationMode => state == S::InitializationMode,
            Call::Terminate => matches!(state, S::EventMode | S::ContinuousTimeMode),
            Call::DoStep => false,
        },
    };
    // FMI 3.0 has no Instantiated row for the evaluation functions but the nominals'.
    let legal = legal
        && !(f3
            && state == S::Instantiated
            && matches!(
                function,
                Function::Me(
                    Call::GetNominals
                        | Call::GetDerivatives
                        | Call::GetContinuousStates
                        | Call::GetEventIndicators
                )
            ));
    verdict(legal)
}

/// Whether reading a variable of `kind` is allowed in `state` (the call itself being legal).
pub fn may_get(api: Api, kind: Kind, state: State) -> Verdict {
    match (kind, state) {
        (Kind::Unknown, _) => Verdict::Illegal,
        // FMI 3.0 reads only start values in Instantiated.
        (Kind::Output | Kind::Derivative, State::Instantiated) if api == Api::Fmi3 => {
            Verdict::Illegal
        }
        _ => Verdict::Legal,
    }
}

/// Whether setting a variable of `kind` is allowed in `state` (the call itself being
/// legal): parameters until initialization ends, inputs everywhere a set is (continuous
/// ones in Continuous-Time Mode too), outputs and locals never. An FMI 2.0 input in
/// Instantiated is unspecified, as in [`crate::fmi_model::may_set`].
pub fn may_set(api: Api, kind: Kind, state: State) -> Verdict {
    use State as S;
    match kind {
        Kind::Input if api == Api::Fmi2 && state == S::Instantiated => Verdict::Unspecified,
        Kind::Input => Verdict::Legal,
        Kind::Parameter => verdict(matches!(state, S::Instantiated | S::InitializationMode)),
        Kind::Output | Kind::Derivative | Kind::Unknown => Verdict::Illegal,
    }
}

/// The state after `function` returned `status` in `state`; `None` for Fatal.
pub fn next_state(api: Api, function: Function, state: State, status: i32) -> Option<State> {
    match status {
        0 | 1 => Some(match function {
            Function::EnterInitializationMode => State::InitializationMode,
            Function::Reset => State::Instantiated,
            Function::Me(Call::ExitInitializationMode | Call::EnterEventMode) => State::EventMode,
            Function::Me(Call::EnterContinuousTimeMode) => State::ContinuousTimeMode,
            Function::Me(Call::Terminate) => State::Terminated,
            _ => state,
        }),
        2 => Some(state),
        3 => Some(match api {
            Api::Fmi2 => State::Error,
            Api::Fmi3 => State::Terminated,
        }),
        _ => None,
    }
}
