//! An FMI 1.0 binary and its functions, found under the model identifier's prefix
//! (`<modelIdentifier>_fmiDoStep`, ...): the Co-Simulation table ([`Fmi1Functions`]) or the
//! Model Exchange one ([`Fmi1MeFunctions`]), which share only the variable accessors.

use std::ffi::CString;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use libloading::Library;

use super::abi::*;
use crate::importer::error::ImportError;
use crate::importer::library::{binary_path, c_text, load_library, PLATFORM};

/// Declares the table once, so the struct and its loader cannot disagree.
macro_rules! functions {
    (
        $(#[$doc:meta])*
        $table:ident, platform: $platform:ident = $platform_name:literal;
        required { $($rfield:ident: $rty:ty = $rname:literal,)* }
        optional { $($ofield:ident: $oty:ty = $oname:literal,)* }
    ) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug)]
        pub struct $table {
            $(pub $rfield: $rty,)*
            $(pub $ofield: Option<$oty>,)*
        }

        impl $table {
            /// The unprefixed C names, required first.
            pub const NAMES: &'static [&'static str] = &[$($rname,)* $($oname,)*];
            /// The unprefixed names every binary of this interface must export.
            pub const REQUIRED: &'static [&'static str] = &[$($rname,)*];
        }

        impl Fmi1Api for $table {
            const PLATFORM_CALL: &'static str = $platform_name;

            fn get_version(&self) -> FmiGetTextFn {
                self.get_version
            }

            fn get_platform(&self) -> FmiGetTextFn {
                self.$platform
            }

            unsafe fn resolve(library: &Library, path: &Path, prefix: &str) -> Result<Self, ImportError> {
                Ok($table {
                    $($rfield: *find::<$rty>(library, prefix, $rname).ok_or_else(|| {
                        ImportError::Fmi1MissingSymbol {
                            path: path.to_owned(),
                            symbol: format!("{prefix}_{}", $rname),
                        }
                    })?,)*
                    $($ofield: find::<$oty>(library, prefix, $oname).map(|symbol| *symbol),)*
                })
            }
        }
    };
}

/// # Safety
/// As `libloading::Library::get`: `T` must be the symbol's type.
unsafe fn find<'a, T>(
    library: &'a Library,
    prefix: &str,
    name: &str,
) -> Option<libloading::Symbol<'a, T>> {
    let symbol = CString::new(format!("{prefix}_{name}")).ok()?;
    library.get::<T>(symbol.as_bytes_with_nul()).ok()
}

/// What [`Fmi1Library`] needs of a table of either interface.
pub trait Fmi1Api: Sized {
    /// The interface's `fmiGet...TypesPlatform`.
    const PLATFORM_CALL: &'static str;
    fn get_version(&self) -> FmiGetTextFn;
    fn get_platform(&self) -> FmiGetTextFn;
    /// # Safety
    /// `library` must be an FMI 1.0 binary of this interface whose exports under `prefix`
    /// have the standard's signatures.
    unsafe fn resolve(library: &Library, path: &Path, prefix: &str) -> Result<Self, ImportError>;
}

functions! {
    /// Every FMI 1.0 Co-Simulation function of one library. The required ones are those
    /// every run calls; the others (logging switches, reset, strings, status queries,
    /// derivatives) are looked up but may be missing, as exporters leave out what they
    /// do not implement, and calling a missing one is an error naming it.
    Fmi1Functions, platform: get_types_platform = "fmiGetTypesPlatform";
    required {
        get_types_platform: FmiGetTextFn = "fmiGetTypesPlatform",
        get_version: FmiGetTextFn = "fmiGetVersion",
        instantiate_slave: FmiInstantiateSlaveFn = "fmiInstantiateSlave",
        initialize_slave: FmiInitializeSlaveFn = "fmiInitializeSlave",
        terminate_slave: FmiComponentFn = "fmiTerminateSlave",
        free_slave_instance: FmiFreeSlaveInstanceFn = "fmiFreeSlaveInstance",
        get_real: FmiGetRealFn = "fmiGetReal",
        get_integer: FmiGetIntegerFn = "fmiGetInteger",
        get_boolean: FmiGetBooleanFn = "fmiGetBoolean",
        set_real: FmiSetRealFn = "fmiSetReal",
        set_integer: FmiSetIntegerFn = "fmiSetInteger",
        set_boolean: FmiSetBooleanFn = "fmiSetBoolean",
        do_step: FmiDoStepFn = "fmiDoStep",
    }
    optional {
        set_debug_logging: FmiSetDebugLoggingFn = "fmiSetDebugLogging",
        reset_slave: FmiComponentFn = "fmiResetSlave",
        get_string: FmiGetStringFn = "fmiGetString",
        set_string: FmiSetStringFn = "fmiSetString",
        set_real_input_derivatives: FmiSetRealInputDerivativesFn = "fmiSetRealInputDerivatives",
        get_real_output_derivatives: FmiGetRealOutputDerivativesFn = "fmiGetRealOutputDerivatives",
        cancel_step: FmiComponentFn = "fmiCancelStep",
        get_status: FmiGetStatusFn = "fmiGetStatus",
        get_real_status: FmiGetRealStatusFn = "fmiGetRealStatus",
        get_integer_status: FmiGetIntegerStatusFn = "fmiGetIntegerStatus",
        get_boolean_status: FmiGetBooleanStatusFn = "fmiGetBooleanStatus",
        get_string_status: FmiGetStringStatusFn = "fmiGetStringStatus",
    }
}

functions! {
    /// Every FMI 1.0 Model Exchange function of one library. Required are those an
    /// integration calls (FMI 1.0 has no reset, so a sweep makes a new instance); the
    /// logging switch, strings and the states' value references may be missing.
    Fmi1MeFunctions, platform: get_model_types_platform = "fmiGetModelTypesPlatform";
    required {
        get_model_types_platform: FmiGetTextFn = "fmiGetModelTypesPlatform",
        get_version: FmiGetTextFn = "fmiGetVersion",
        instantiate_model: FmiInstantiateModelFn = "fmiInstantiateModel",
        free_model_instance: FmiFreeSlaveInstanceFn = "fmiFreeModelInstance",
        set_time: FmiSetTimeFn = "fmiSetTime",
        set_continuous_states: FmiSetVectorFn = "fmiSetContinuousStates",
        completed_integrator_step: FmiCompletedIntegratorStepFn = "fmiCompletedIntegratorStep",
        set_real: FmiSetRealFn = "fmiSetReal",
        set_integer: FmiSetIntegerFn = "fmiSetInteger",
        set_boolean: FmiSetBooleanFn = "fmiSetBoolean",
        initialize: FmiInitializeFn = "fmiInitialize",
        get_derivatives: FmiGetVectorFn = "fmiGetDerivatives",
        get_event_indicators: FmiGetVectorFn = "fmiGetEventIndicators",
        get_real: FmiGetRealFn = "fmiGetReal",
        get_integer: FmiGetIntegerFn = "fmiGetInteger",
        get_boolean: FmiGetBooleanFn = "fmiGetBoolean",
        event_update: FmiEventUpdateFn = "fmiEventUpdate",
        get_continuous_states: FmiGetVectorFn = "fmiGetContinuousStates",
        get_nominal_continuous_states: FmiGetVectorFn = "fmiGetNominalContinuousStates",
        terminate: FmiComponentFn = "fmiTerminate",
    }
    optional {
        set_debug_logging: FmiSetDebugLoggingFn = "fmiSetDebugLogging",
        get_string: FmiGetStringFn = "fmiGetString",
        set_string: FmiSetStringFn = "fmiSetString",
        get_state_value_references: FmiGetStateValueReferencesFn = "fmiGetStateValueReferences",
    }
}

/// A loaded FMI 1.0 binary, shared by its instances: Co-Simulation by default, Model
/// Exchange as [`Fmi1MeLibrary`].
#[derive(Debug)]
pub struct Fmi1Library<F = Fmi1Functions> {
    path: PathBuf,
    functions: F,
    /// Set when an instance got `fmiFatal`: from then on no instance calls into it.
    fatal: AtomicBool,
    // The pointers in `functions` are valid only while this is alive.
    _library: Library,
}

/// An FMI 1.0 Model Exchange binary.
pub type Fmi1MeLibrary = Fmi1Library<Fmi1MeFunctions>;

impl Fmi1Library {
    /// Loads `binaries/linux64/<model_identifier>.so` under `fmu_root`.
    pub fn load_from_fmu(fmu_root: &Path, model_identifier: &str) -> Result<Self, ImportError> {
        Self::load(
            &binary_path(fmu_root, PLATFORM, model_identifier)?,
            model_identifier,
        )
    }

    /// Loads the binary at `path` and resolves its functions under `model_identifier`.
    pub fn load(path: &Path, model_identifier: &str) -> Result<Self, ImportError> {
        Self::load_api(path, model_identifier)
    }
}

impl Fmi1MeLibrary {
    /// Loads `binaries/linux64/<model_identifier>.so` under `fmu_root` for Model Exchange.
    pub fn load_model_exchange(
        fmu_root: &Path,
        model_identifier: &str,
    ) -> Result<Self, ImportError> {
        Self::load_api(
            &binary_path(fmu_root, PLATFORM, model_identifier)?,
            model_identifier,
        )
    }
}

impl<F: Fmi1Api> Fmi1Library<F> {
    fn load_api(path: &Path, model_identifier: &str) -> Result<Self, ImportError> {
        let library = load_library(path)?;
        // SAFETY: the symbols are FMI 1.0 functions of this interface with the standard's
        // signatures, checked below by the version the binary reports.
        let functions = unsafe { F::resolve(&library, path, model_identifier) }?;
        let loaded = Fmi1Library {
            path: path.to_owned(),
            functions,
            fatal: AtomicBool::new(false),
            _library: library,
        };
        // Another version's binary, or other platform types, would be called with the wrong
        // argument layout: refuse it before the first real call.
        // SAFETY: both take no arguments and return static strings (or NULL).
        let version = unsafe { c_text((loaded.functions.get_version())()) };
        loaded.require("fmiGetVersion", version, FMI_VERSION)?;
        // SAFETY: as above.
        let platform = unsafe { c_text((loaded.functions.get_platform())()) };
        loaded.require(F::PLATFORM_CALL, platform, FMI_TYPES_PLATFORM)?;
        Ok(loaded)
    }

    fn require(
        &self,
        function: &'static str,
        found: Option<String>,
        expected: &'static str,
    ) -> Result<(), ImportError> {
        match found {
            Some(found) if found == expected => Ok(()),
            found => Err(ImportError::IncompatibleBinary {
                path: self.path.clone(),
                function,
                found: found.unwrap_or_else(|| "NULL".to_owned()),
                expected,
            }),
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn functions(&self) -> &F {
        &self.functions
    }

    pub fn is_fatal(&self) -> bool {
        self.fatal.load(Ordering::SeqCst)
    }

    pub(crate) fn mark_fatal(&self) {
        self.fatal.store(true, Ordering::SeqCst);
    }
}
