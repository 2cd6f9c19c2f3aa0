//! The FMI 2.0 Co-Simulation state machine (standard, section 4.2.4): which call is legal in
//! which state. Each state is one bit so that each function's legal states are one mask.

use std::fmt;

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
        ]
        .into_iter()
        .find(|s| s.code() == code)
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
]);
pub const SETUP_EXPERIMENT: u16 = mask(&[S::Instantiated]);
pub const ENTER_INITIALIZATION_MODE: u16 = mask(&[S::Instantiated]);
pub const EXIT_INITIALIZATION_MODE: u16 = mask(&[S::InitializationMode]);
pub const TERMINATE: u16 = mask(&[S::StepComplete, S::StepFailed]);
pub const RESET: u16 = mask(&[
    S::Instantiated,
    S::InitializationMode,
    S::StepComplete,
    S::StepFailed,
    S::StepCanceled,
    S::Terminated,
    S::Error,
]);
pub const GET_VALUES: u16 = mask(&[
    S::InitializationMode,
    S::StepComplete,
    S::StepFailed,
    S::StepCanceled,
    S::Terminated,
    S::Error,
]);
pub const SET_REAL: u16 = mask(&[S::Instantiated, S::InitializationMode, S::StepComplete]);
pub const SET_OTHER: u16 = SET_REAL;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_bits_are_distinct() {
        let mut seen = 0u16;
        for code in 0..=8u8 {
            let s = MachineState::from_code(code).unwrap();
            assert_eq!(s.code(), code);
            assert_eq!(seen & s.bit(), 0);
            seen |= s.bit();
        }
        assert_eq!(MachineState::from_code(9), None);
    }

    #[test]
    fn only_step_complete_may_step_and_fatal_allows_nothing() {
        for code in 0..=8u8 {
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
        ];
        for m in all {
            assert_eq!(m & MachineState::Fatal.bit(), 0);
        }
    }
}
