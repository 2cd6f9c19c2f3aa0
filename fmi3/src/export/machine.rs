//! The FMI 3.0 Co-Simulation state machine (standard, sections 2.3 and 4.2): which call is
//! legal in which state. Each state is one bit so that each function's legal states are one
//! mask.
//!
//! Only the states a Co-Simulation FMU without Event Mode, clocks, structural parameters or
//! intermediate update can reach are here: with `hasEventMode="false"` an importer must pass
//! `eventModeUsed = false` (instantiation refuses anything else), so Event Mode is never
//! entered; without structural parameters Configuration and Reconfiguration Mode are never
//! entered; without `providesIntermediateUpdate` the FMU never calls back into
//! Intermediate Update Mode. The functions that belong to those states are legal nowhere.
//!
//! An `fmi3Error` moves the instance to Terminated (the standard: "If any function called in
//! super state FMU State Setable returns fmi3Error, the FMU enters state Terminated"), where
//! values can still be read and an FMU state restored; `fmi3Fatal` leaves nothing legal but
//! `fmi3FreeInstance`.

use std::fmt;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MachineState {
    Instantiated,
    InitializationMode,
    StepMode,
    Terminated,
    Fatal,
}

impl MachineState {
    pub const ALL: [MachineState; 5] = [
        MachineState::Instantiated,
        MachineState::InitializationMode,
        MachineState::StepMode,
        MachineState::Terminated,
        MachineState::Fatal,
    ];

    pub const fn bit(self) -> u8 {
        1 << (self as u8)
    }

    /// The states an FMU state may be captured in and restored to (super state FMU State
    /// Setable).
    pub fn is_restorable(self) -> bool {
        FMU_STATE_CALLS & self.bit() != 0
    }

    pub(crate) fn code(self) -> u8 {
        self as u8
    }

    pub(crate) fn from_code(code: u8) -> Option<MachineState> {
        MachineState::ALL.into_iter().find(|s| s.code() == code)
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
        // The standard's names of the states.
        let name = match self {
            MachineState::Instantiated => "Instantiated",
            MachineState::InitializationMode => "Initialization Mode",
            MachineState::StepMode => "Step Mode",
            MachineState::Terminated => "Terminated",
            MachineState::Fatal => "fatal error",
        };
        f.write_str(name)
    }
}

use MachineState as S;

const fn mask(states: &[MachineState]) -> u8 {
    let mut m = 0;
    let mut i = 0;
    while i < states.len() {
        m |= states[i].bit();
        i += 1;
    }
    m
}

/// Super state FMU State Setable: everywhere between instantiation and free, except after a
/// fatal error.
pub const FMU_STATE_SETABLE: u8 = mask(&[
    S::Instantiated,
    S::InitializationMode,
    S::StepMode,
    S::Terminated,
]);
pub const SET_DEBUG_LOGGING: u8 = FMU_STATE_SETABLE;
pub const RESET: u8 = FMU_STATE_SETABLE;
pub const FMU_STATE_CALLS: u8 = FMU_STATE_SETABLE;
pub const ENTER_INITIALIZATION_MODE: u8 = mask(&[S::Instantiated]);
pub const EXIT_INITIALIZATION_MODE: u8 = mask(&[S::InitializationMode]);
/// Super state Initialized (Step Mode; Event Mode is never entered).
pub const TERMINATE: u8 = mask(&[S::StepMode]);
/// In Instantiated only start values may be read (the standard's table for the state: "Get
/// variable start values as defined in modelDescription.xml"), which is checked per
/// variable.
pub const GET_VALUES: u8 = mask(&[
    S::Instantiated,
    S::InitializationMode,
    S::StepMode,
    S::Terminated,
]);
/// Which variable may be set in which of these states is checked per variable.
pub const SET_VALUES: u8 = mask(&[S::Instantiated, S::InitializationMode, S::StepMode]);
pub const DO_STEP: u8 = mask(&[S::StepMode]);
/// Legal in Step Mode and Terminated; refused there as a capability this FMU lacks
/// (`maxOutputDerivativeOrder="0"`).
pub const GET_OUTPUT_DERIVATIVES: u8 = mask(&[S::StepMode, S::Terminated]);
/// Legal in Initialization Mode, Event Mode and Terminated (and Step Mode for
/// Co-Simulation); refused there as a capability this FMU lacks.
pub const PARTIAL_DERIVATIVES: u8 = mask(&[S::InitializationMode, S::StepMode, S::Terminated]);
pub const VARIABLE_DEPENDENCIES: u8 = FMU_STATE_SETABLE;
/// Event Mode is the only state fmi3EnterStepMode, fmi3UpdateDiscreteStates and
/// fmi3EvaluateDiscreteStates are legal in; an instance of this FMU is never there.
pub const EVENT_MODE_ONLY: u8 = 0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_bits_are_distinct() {
        let mut seen = 0u8;
        for s in MachineState::ALL {
            assert_eq!(MachineState::from_code(s.code()), Some(s));
            assert_eq!(seen & s.bit(), 0);
            seen |= s.bit();
        }
        assert_eq!(MachineState::from_code(MachineState::ALL.len() as u8), None);
    }

    #[test]
    fn only_step_mode_may_step_and_fatal_allows_nothing() {
        for s in MachineState::ALL {
            assert_eq!(DO_STEP & s.bit() != 0, s == MachineState::StepMode);
        }
        for m in [
            FMU_STATE_SETABLE,
            ENTER_INITIALIZATION_MODE,
            EXIT_INITIALIZATION_MODE,
            TERMINATE,
            GET_VALUES,
            SET_VALUES,
            DO_STEP,
            GET_OUTPUT_DERIVATIVES,
            PARTIAL_DERIVATIVES,
        ] {
            assert_eq!(m & MachineState::Fatal.bit(), 0);
        }
        assert!(!MachineState::Fatal.is_restorable());
    }
}
