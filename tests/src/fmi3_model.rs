//! An independent model of what FMI 3.0 Co-Simulation allows, written from the standard
//! (section 2.3, the common states, and section 4.2, Step Mode), to check our FMI 3.0 FMUs
//! against. It deliberately shares no code with `fmi3::export`: a bug copied into both
//! would pass.
//!
//! The importer this model stands for instantiates with `eventModeUsed = false` (our FMUs
//! declare `hasEventMode="false"`, and refuse anything else), so Event Mode is never
//! entered, and every function that only Event Mode, Model Exchange, Scheduled Execution,
//! clocks or a capability the FMU does not declare allows is illegal in every state.
//!
//! Two project-wide decisions on top of the standard (the export layer's documentation, not
//! its code): outputs may be read in Step Mode right after inputs were set (the standard
//! forbids the importer that sequence, not the FMU answering it), and every value reference
//! and array length is checked (the standard requires `fmi3Error` for illegal arguments).
//! Where the standard leaves a case open, the model answers [`Verdict::Unspecified`].

use crate::fmi_model::Verdict;

/// The states an instance without Event Mode can be in. `fmi3Fatal` is not a state here:
/// only a panic may produce it, and the fuzzer treats it as a failure.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    Instantiated,
    InitializationMode,
    StepMode,
    Terminated,
}

/// The FMI 3.0 functions, grouped where the state machine gives them the same row.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Function {
    SetDebugLogging,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    /// `fmi3Get{VariableType}` (which variables exist and have which type: the fuzzer).
    Get,
    /// `fmi3Set{VariableType}` (which variables may be set: [`may_set`]).
    Set,
    DoStep,
    /// `fmi3Get/Set/FreeFMUState`, `fmi3SerializedFMUStateSize`, `fmi3(De)SerializeFMUState`.
    FmuState,
    /// `fmi3EnterEventMode`, `fmi3EnterStepMode`, `fmi3UpdateDiscreteStates`,
    /// `fmi3EvaluateDiscreteStates`, `fmi3GetClock`, `fmi3SetClock`: Event Mode only, or
    /// not to be called at all with `eventModeUsed = false`.
    EventModeOnly,
    /// Functions of Model Exchange or Scheduled Execution, called on a Co-Simulation
    /// instance.
    OtherInterface,
    /// Functions of a capability the description declares absent (directional and adjoint
    /// derivatives, output derivatives, per-element dependencies, configuration mode): "may
    /// only be called if" the capability flag is true.
    AbsentCapability,
}

/// Whether `function` may be called in `state`.
pub fn legality(function: Function, state: State) -> Verdict {
    use Function as F;
    use State as S;
    let legal = match function {
        // Super state FMU State Setable: everywhere between instantiation and free.
        F::SetDebugLogging | F::Reset | F::FmuState => true,
        F::EnterInitializationMode => state == S::Instantiated,
        F::ExitInitializationMode => state == S::InitializationMode,
        // Super state Initialized, which without Event Mode is Step Mode alone.
        F::Terminate => state == S::StepMode,
        F::DoStep => state == S::StepMode,
        // Per variable in Instantiated ([`may_get`]), any variable elsewhere.
        F::Get => true,
        // Per variable; at least the state must allow some variable.
        F::Set => matches!(state, S::Instantiated | S::InitializationMode | S::StepMode),
        F::EventModeOnly | F::OtherInterface | F::AbsentCapability => false,
    };
    if legal {
        Verdict::Legal
    } else {
        Verdict::Illegal
    }
}

/// Whether `fmi3Get{VariableType}` on a variable is allowed in `state`: in Instantiated only
/// for a variable with a `start` in the model description (the state's table: "Get variable
/// start values as defined in modelDescription.xml"), everywhere else for every variable.
pub fn may_get(has_start: bool, state: State) -> Verdict {
    if state != State::Instantiated || has_start {
        Verdict::Legal
    } else {
        Verdict::Illegal
    }
}

/// The attributes of a variable that decide when it may be set.
#[derive(Clone, Copy, Debug)]
pub struct Settability<'a> {
    pub causality: &'a str,
    pub variability: &'a str,
    /// The effective `initial` (the standard's default where none is written).
    pub initial: Option<&'a str>,
}

/// Whether `fmi3Set{VariableType}` on this variable is allowed in `state` (section 2.3 and
/// Step Mode):
/// - Instantiated: variability other than constant with initial exact or approx;
/// - Initialization Mode: variability other than constant with initial exact, or an input;
/// - Step Mode: an input, or a tunable parameter;
/// - never the independent variable, never in Terminated.
///
/// Inputs in Instantiated are [`Verdict::Unspecified`]: the FMI 3.0 description may leave
/// their `initial` out, and the standard's default for it is not spelled out for inputs.
pub fn may_set(var: Settability, state: State) -> Verdict {
    use State as S;
    if var.variability == "constant" || var.causality == "independent" {
        return Verdict::Illegal;
    }
    let input = var.causality == "input";
    let legal = match state {
        S::Instantiated => {
            if input {
                return Verdict::Unspecified;
            }
            matches!(var.initial, Some("exact" | "approx"))
        }
        S::InitializationMode => input || var.initial == Some("exact"),
        S::StepMode => input || (var.causality == "parameter" && var.variability == "tunable"),
        S::Terminated => false,
    };
    if legal {
        Verdict::Legal
    } else {
        Verdict::Illegal
    }
}

/// The state after a call returned `status` (0 OK .. 4 fatal). `None` for fmi3Fatal, after
/// which nothing is allowed.
pub fn next_state(function: Function, state: State, status: i32) -> Option<State> {
    use Function as F;
    use State as S;
    match status {
        0 | 1 => Some(match function {
            F::EnterInitializationMode => S::InitializationMode,
            // Without Event Mode, Initialization Mode is left to Step Mode.
            F::ExitInitializationMode => S::StepMode,
            F::Terminate => S::Terminated,
            F::Reset => S::Instantiated,
            _ => state,
        }),
        // fmi3Discard: the FMU is in the same state as before the call.
        2 => Some(state),
        // "If any function called in super state FMU State Setable returns fmi3Error, the
        // FMU enters state Terminated."
        3 => Some(S::Terminated),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL: [Function; 12] = [
        Function::SetDebugLogging,
        Function::EnterInitializationMode,
        Function::ExitInitializationMode,
        Function::Terminate,
        Function::Reset,
        Function::Get,
        Function::Set,
        Function::DoStep,
        Function::FmuState,
        Function::EventModeOnly,
        Function::OtherInterface,
        Function::AbsentCapability,
    ];

    #[test]
    fn terminated_allows_only_reading_states_logging_and_reset() {
        let allowed: Vec<Function> = ALL
            .into_iter()
            .filter(|&f| legality(f, State::Terminated) == Verdict::Legal)
            .collect();
        assert_eq!(
            allowed,
            [
                Function::SetDebugLogging,
                Function::Reset,
                Function::Get,
                Function::FmuState
            ]
        );
    }

    #[test]
    fn an_error_anywhere_leads_to_terminated() {
        for f in ALL {
            for s in [
                State::Instantiated,
                State::InitializationMode,
                State::StepMode,
                State::Terminated,
            ] {
                assert_eq!(next_state(f, s, 3), Some(State::Terminated));
                assert_eq!(next_state(f, s, 4), None);
            }
        }
    }

    #[test]
    fn the_independent_variable_is_never_settable() {
        let time = Settability {
            causality: "independent",
            variability: "continuous",
            initial: None,
        };
        for s in [
            State::Instantiated,
            State::InitializationMode,
            State::StepMode,
            State::Terminated,
        ] {
            assert_eq!(may_set(time, s), Verdict::Illegal);
        }
    }
}
