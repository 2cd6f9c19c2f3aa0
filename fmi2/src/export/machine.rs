//! The FMI 2.0 state machines of Co-Simulation (standard, section 4.2.4) and Model Exchange
//! (section 3.2.3): which call is legal in which state. Each state is one bit so that each
//! function's legal states are one mask. The two machines share Instantiated, Initialization
//! Mode, Terminated, Error and Fatal; the others belong to one interface type each, so a mask
//! of a function both have is the union of its two rows, and an instance never reaches a
//! state of the other interface (which `Instance` checks besides the mask where the rows
//! meet in a shared state).

use std::fmt;

use fmu_model::shared::Interface;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MachineState {
    Instantiated,
    InitializationMode,
    StepComplete,
    /// Only reachable with asynchronous steps, which these FMUs never take; kept so the table
    /// reads like the standard's.
    StepInProgress,
    StepFailed,
    StepCanceled,
    Terminated,
    Error,
    Fatal,
    /// Model Exchange: after initialization and at events (here: whenever the host asks, the
    /// arm has none of its own).
    EventMode,
    /// Model Exchange: while the host integrates the states.
    ContinuousTimeMode,
}

impl MachineState {
    pub const fn bit(self) -> u16 {
        1 << (self as u16)
    }

    /// The states an FMU state may be captured in and restored to.
    pub fn is_restorable(self) -> bool {
        FMU_STATE_CALLS & self.bit() != 0
    }

    pub(crate) fn code(self) -> u8 {
        self as u8
    }

    pub(crate) fn from_code(code: u8) -> Option<MachineState> {
        use MachineState::*;
        [
            Instantiated,
            InitializationMode,
            StepComplete,
            StepInProgress,
            StepFailed,
            StepCanceled,
            Terminated,
            Error,
            Fatal,
            EventMode,
            ContinuousTimeMode,
        ]
        .into_iter()
        .find(|s| s.code() == code)
    }
}

impl MachineState {
    /// The interface type whose machine alone has this state; `None` for the shared ones.
    pub fn interface(self) -> Option<Interface> {
        use MachineState::*;
        match self {
            StepComplete | StepInProgress | StepFailed | StepCanceled => {
                Some(Interface::CoSimulation)
            }
            EventMode | ContinuousTimeMode => Some(Interface::ModelExchange),
            Instantiated | InitializationMode | Terminated | Error | Fatal => None,
        }
    }
}

impl fmu_model::shared::MachineCode for MachineState {
    fn code(self) -> u8 {
        MachineState::code(self)
    }
    fn from_code(code: u8) -> Option<MachineState> {
        MachineState::from_code(code)
    }
    fn is_restorable(self) -> bool {
        MachineState::is_restorable(self)
    }
}

impl fmt::Display for MachineState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = match self {
            MachineState::Instantiated => "instantiated",
            MachineState::InitializationMode => "initializationMode",
            MachineState::StepComplete => "stepComplete",
            MachineState::StepInProgress => "stepInProgress",
            MachineState::StepFailed => "stepFailed",
            MachineState::StepCanceled => "stepCanceled",
            MachineState::Terminated => "terminated",
            MachineState::Error => "error",
            MachineState::Fatal => "fatal",
            MachineState::EventMode => "eventMode",
            MachineState::ContinuousTimeMode => "continuousTimeMode",
        };
        f.write_str(name)
    }
}

use MachineState as S;

const fn mask(states: &[MachineState]) -> u16 {
    let mut m = 0;
    let mut i = 0;
    while i < states.len() {
        m |= states[i].bit();
        i += 1;
    }
    m
}

pub const SET_DEBUG_LOGGING: u16 = mask(&[
    S::Instantiated,
    S::InitializationMode,
    S::StepComplete,
    S::StepInProgress,
    S::StepFailed,
    S::StepCanceled,
    S::Terminated,
    S::Error,
    S::EventMode,
    S::ContinuousTimeMode,
]);
pub const SETUP_EXPERIMENT: u16 = mask(&[S::Instantiated]);
pub const ENTER_INITIALIZATION_MODE: u16 = mask(&[S::Instantiated]);
pub const EXIT_INITIALIZATION_MODE: u16 = mask(&[S::InitializationMode]);
pub const TERMINATE: u16 = mask(&[
    S::StepComplete,
    S::StepFailed,
    S::EventMode,
    S::ContinuousTimeMode,
]);
pub const RESET: u16 = mask(&[
    S::Instantiated,
    S::InitializationMode,
    S::StepComplete,
    S::StepFailed,
    S::StepCanceled,
    S::Terminated,
    S::Error,
    S::EventMode,
    S::ContinuousTimeMode,
]);
pub const GET_VALUES: u16 = mask(&[
    S::InitializationMode,
    S::StepComplete,
    S::StepFailed,
    S::StepCanceled,
    S::Terminated,
    S::Error,
    S::EventMode,
    S::ContinuousTimeMode,
]);
/// Which variables may be set in which of these states is checked per variable: in
/// Continuous-Time Mode only continuous inputs.
pub const SET_REAL: u16 = mask(&[
    S::Instantiated,
    S::InitializationMode,
    S::StepComplete,
    S::EventMode,
    S::ContinuousTimeMode,
]);
/// Integers, Booleans and Strings are discrete: never set in Continuous-Time Mode.
pub const SET_OTHER: u16 = mask(&[
    S::Instantiated,
    S::InitializationMode,
    S::StepComplete,
    S::EventMode,
]);
pub const FMU_STATE_CALLS: u16 = RESET;
pub const DIRECTIONAL_DERIVATIVE: u16 = GET_VALUES;
pub const SET_REAL_INPUT_DERIVATIVES: u16 =
    mask(&[S::Instantiated, S::InitializationMode, S::StepComplete]);
pub const GET_REAL_OUTPUT_DERIVATIVES: u16 = mask(&[
    S::StepComplete,
    S::StepFailed,
    S::StepCanceled,
    S::Terminated,
    S::Error,
]);
pub const DO_STEP: u16 = mask(&[S::StepComplete]);
pub const CANCEL_STEP: u16 = mask(&[S::StepInProgress]);
pub const GET_STATUS: u16 = mask(&[
    S::StepComplete,
    S::StepInProgress,
    S::StepFailed,
    S::Terminated,
]);

// Model Exchange only.
pub const ENTER_EVENT_MODE: u16 = mask(&[S::EventMode, S::ContinuousTimeMode]);
pub const NEW_DISCRETE_STATES: u16 = mask(&[S::EventMode]);
pub const ENTER_CONTINUOUS_TIME_MODE: u16 = mask(&[S::EventMode]);
pub const COMPLETED_INTEGRATOR_STEP: u16 = mask(&[S::ContinuousTimeMode]);
pub const SET_TIME: u16 = mask(&[S::EventMode, S::ContinuousTimeMode]);
pub const SET_CONTINUOUS_STATES: u16 = mask(&[S::ContinuousTimeMode]);
pub const GET_EVENT_INDICATORS: u16 = mask(&[
    S::InitializationMode,
    S::EventMode,
    S::ContinuousTimeMode,
    S::Terminated,
    S::Error,
]);
pub const GET_CONTINUOUS_STATES: u16 = GET_EVENT_INDICATORS;
pub const GET_DERIVATIVES: u16 =
    mask(&[S::EventMode, S::ContinuousTimeMode, S::Terminated, S::Error]);
pub const GET_NOMINALS_OF_CONTINUOUS_STATES: u16 = mask(&[
    S::Instantiated,
    S::EventMode,
    S::ContinuousTimeMode,
    S::Terminated,
    S::Error,
]);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_bits_are_distinct() {
        let mut seen = 0u16;
        for code in 0..=10u8 {
            let s = MachineState::from_code(code).unwrap();
            assert_eq!(s.code(), code);
            assert_eq!(seen & s.bit(), 0);
            seen |= s.bit();
        }
        assert_eq!(MachineState::from_code(11), None);
    }

    #[test]
    fn only_step_complete_may_step_and_fatal_allows_nothing() {
        for code in 0..=10u8 {
            let s = MachineState::from_code(code).unwrap();
            assert_eq!(DO_STEP & s.bit() != 0, s == MachineState::StepComplete);
        }
        let all = [
            SET_DEBUG_LOGGING,
            SETUP_EXPERIMENT,
            ENTER_INITIALIZATION_MODE,
            EXIT_INITIALIZATION_MODE,
            TERMINATE,
            RESET,
            GET_VALUES,
            SET_REAL,
            FMU_STATE_CALLS,
            DO_STEP,
            GET_STATUS,
            ENTER_EVENT_MODE,
            NEW_DISCRETE_STATES,
            ENTER_CONTINUOUS_TIME_MODE,
            COMPLETED_INTEGRATOR_STEP,
            SET_TIME,
            SET_CONTINUOUS_STATES,
            GET_EVENT_INDICATORS,
            GET_DERIVATIVES,
            GET_NOMINALS_OF_CONTINUOUS_STATES,
        ];
        for m in all {
            assert_eq!(m & MachineState::Fatal.bit(), 0);
        }
    }

    #[test]
    fn each_interface_only_functions_stay_in_its_own_states() {
        let of = |m: u16, i: Interface| {
            (0..=10u8)
                .filter_map(MachineState::from_code)
                .filter(|s| m & s.bit() != 0)
                .all(|s| s.interface() != Some(i))
        };
        for m in [DO_STEP, CANCEL_STEP, GET_STATUS, SET_REAL_INPUT_DERIVATIVES] {
            assert!(of(m, Interface::ModelExchange));
        }
        for m in [
            ENTER_EVENT_MODE,
            NEW_DISCRETE_STATES,
            ENTER_CONTINUOUS_TIME_MODE,
            COMPLETED_INTEGRATOR_STEP,
            SET_TIME,
            SET_CONTINUOUS_STATES,
            GET_DERIVATIVES,
            GET_NOMINALS_OF_CONTINUOUS_STATES,
        ] {
            assert!(of(m, Interface::CoSimulation));
        }
    }
}
