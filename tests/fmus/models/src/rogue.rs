//! The variable table of `Rogue`, a test FMU whose binary (`tests/fmus/rogue/`) implements
//! the C API by hand, without the export layer, so that it can misbehave in ways the export
//! layer never would: hang, crash the process, return statuses a master does not expect,
//! or end the simulation early as FMI 2.0 allows. Its model is `y' = u` (explicit Euler,
//! exact for a held `u`), and `clock` is the time it reached, kept as a C FMU keeps it
//! (`currentCommunicationPoint + communicationStepSize`), so a test can see where a host's
//! steps land, and `tolerance` the relative tolerance `fmi2SetupExperiment` was given, so a
//! test can see which tolerance a host passes.

use fmi2::export::CAPABILITIES;
use model_description::table::{
    Causality, CoSimulationCapabilities, LogCategoryDef, ModelTable, VariableDef, VariableType,
};

use super::{real, var, EXPERIMENT};

pub mod rogue_vr {
    /// Real `y`, the output.
    pub const Y: u32 = 0;
    /// Real `u`, the input.
    pub const U: u32 = 1;
    /// Real `fault_time`.
    pub const FAULT_TIME: u32 = 2;
    /// Integer `mode`.
    pub const MODE: u32 = 0;
    /// Real `clock`, an output: the time the FMU reached.
    pub const CLOCK: u32 = 3;
    /// Real `tolerance`, an output: the relative tolerance of `fmi2SetupExperiment`, 0 when
    /// none was defined.
    pub const TOLERANCE: u32 = 4;
}

/// The ways `fmi2DoStep` misbehaves from `fault_time` on (the `mode` parameter).
pub mod rogue_mode {
    pub const NONE: i32 = 0;
    /// `fmi2DoStep` returns `fmi2Error`.
    pub const ERROR: i32 = 1;
    /// `fmi2DoStep` succeeds but `y` becomes NaN.
    pub const NAN: i32 = 2;
    /// `fmi2DoStep` returns `fmi2Pending`, which a master that never asked for asynchronous
    /// steps cannot wait for.
    pub const PENDING: i32 = 3;
    /// `fmi2DoStep` never returns.
    pub const HANG: i32 = 4;
    /// `fmi2DoStep` dereferences a null pointer: the process gets SIGSEGV.
    pub const SEGFAULT: i32 = 5;
    /// `fmi2DoStep` returns [`super::OUT_OF_RANGE_STATUS`], which is no `fmi2Status`.
    pub const BAD_STATUS: i32 = 6;
    /// The step that reaches `fault_time` stops there and ends the simulation normally:
    /// `fmi2Discard`, `fmi2Terminated` true, `fmi2LastSuccessfulTime` = `fault_time`.
    pub const END: i32 = 7;
    /// As [`END`], but the step completes to its end and `fmi2GetRealStatus` does not
    /// answer (returns `fmi2Discard`), so the host must take the step's end.
    pub const END_UNREPORTED: i32 = 8;
    /// `fmi2DoStep` returns `fmi2Discard` without ending the simulation (`fmi2Terminated`
    /// false): a step the FMU could not do, a failure for a fixed-step master.
    pub const DISCARD: i32 = 9;
    /// `fmi2DoStep` logs a warning with `(void*)1` as the logger's componentEnvironment,
    /// as INTO-CPS Overture FMUs do, and goes on: a host that trusts the pointer crashes.
    pub const GARBAGE_ENVIRONMENT: i32 = 10;
    /// `fmi2DoStep` returns `fmi2Discard` for a step size that is not bit for bit the
    /// first one it was given, as some exported FMUs do with `t_{k+1} - t_k`.
    pub const STRICT_STEP: i32 = 11;
    /// `fmi2GetFMUstate` returns `fmi2Error` once the FMU reached `fault_time`, its steps
    /// going on as in [`NONE`]: a save that fails, for an adaptive master.
    pub const SAVE_FAILS: i32 = 12;
    pub const LAST: i32 = SAVE_FAILS;
}

/// The status code of [`rogue_mode::BAD_STATUS`].
pub const OUT_OF_RANGE_STATUS: i32 = 42;

/// The only category the binary logs under.
pub const ROGUE_LOG_CATEGORY: &str = "logStatusError";

static ROGUE_LOG_CATEGORIES: [LogCategoryDef; 1] = [LogCategoryDef {
    name: ROGUE_LOG_CATEGORY,
    description: "The deliberate failure, with the time",
}];

static ROGUE_VARIABLES: [VariableDef; 6] = [
    var(
        "y",
        rogue_vr::Y,
        Causality::Output,
        real(None),
        &[],
        "Integral of u",
    ),
    var(
        "u",
        rogue_vr::U,
        Causality::Input,
        real(Some(0.0)),
        &[],
        "Input",
    ),
    var(
        "fault_time",
        rogue_vr::FAULT_TIME,
        Causality::Parameter,
        real(Some(0.5)),
        &[],
        "Time from which the fault occurs",
    ),
    var(
        "mode",
        rogue_vr::MODE,
        Causality::Parameter,
        VariableType::Integer {
            start: Some(rogue_mode::NONE),
            min: Some(0),
            max: Some(rogue_mode::LAST),
        },
        &[],
        "0 none, 1 fmi2Error, 2 NaN output, 3 fmi2Pending, 4 hang, 5 segfault, 6 status 42, 7 end at fault_time, 8 end at the step's end without saying when, 9 fmi2Discard (all from fmi2DoStep)",
    ),
    var(
        "clock",
        rogue_vr::CLOCK,
        Causality::Output,
        real(None),
        &[],
        "The time reached: currentCommunicationPoint + communicationStepSize of the last step",
    ),
    var(
        "tolerance",
        rogue_vr::TOLERANCE,
        Causality::Output,
        real(None),
        &[],
        "The relative tolerance fmi2SetupExperiment was given (0: toleranceDefined false)",
    ),
];

pub static ROGUE_TABLE: ModelTable = ModelTable {
    model_name: "Rogue",
    model_identifier: "Rogue",
    description: "Test-only: a hand-written binary that errs, hangs or crashes at a chosen time",
    version: env!("CARGO_PKG_VERSION"),
    variables: &ROGUE_VARIABLES,
    units: &[],
    log_categories: &ROGUE_LOG_CATEGORIES,
    default_experiment: EXPERIMENT,
    // The binary has no FMU state functions: it declares none.
    capabilities: CoSimulationCapabilities {
        // Its state is saved and restored (a copy of its fields) so that an adaptive
        // master can run it, and fail to save it in mode SAVE_FAILS.
        can_get_and_set_fmu_state: true,
        can_serialize_fmu_state: false,
        ..CAPABILITIES
    },
};
