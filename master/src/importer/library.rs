//! An FMU's shared library and its FMI 2.0 Co-Simulation functions as typed pointers.

use std::ffi::CStr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use fmi2::abi::*;
use libloading::Library;

use super::error::ImportError;

/// The platform folder under `binaries/` this build of the master loads from.
pub const PLATFORM: &str = "linux64";

/// Declares the function table once, so the struct, its loader and the list of resolved
/// names (checked against `fmi2::abi::CO_SIMULATION_FUNCTIONS` in a test) cannot disagree.
macro_rules! functions {
    (
        required { $($rfield:ident: $rty:ty = $rname:literal,)* }
        co_simulation { $($cfield:ident: $cty:ty = $cname:literal => $absent:ident,)* }
        optional { $($ofield:ident: $oty:ty = $oname:literal,)* }
    ) => {
        /// Every FMI 2.0 Co-Simulation function of one library. Fields are public so that
        /// tests can make raw calls; [`super::Instance`] is the safe way in.
        ///
        /// The optional ones are those behind a capability flag (FMU state, serialization,
        /// derivatives, asynchronous steps). FMI 2.0 requires them all to be exported, but
        /// exporters that declare the capability false commonly leave them out (importers
        /// such as fmi4c substitute placeholders for exactly this reason); calling a
        /// missing one through [`super::Instance`] is an error naming it.
        #[derive(Clone, Copy, Debug)]
        pub struct Fmi2Functions {
            $(pub $rfield: $rty,)*
            $(pub $cfield: $cty,)*
            $(pub $ofield: Option<$oty>,)*
        }

        impl Fmi2Functions {
            /// The C names of every function in the table, required first.
            pub const NAMES: &'static [&'static str] = &[$($rname,)* $($cname,)* $($oname,)*];
            /// The functions every binary must export.
            pub const REQUIRED: &'static [&'static str] = &[$($rname,)*];
            /// The functions a Co-Simulation binary must export beyond [`Self::REQUIRED`].
            pub const CO_SIMULATION: &'static [&'static str] = &[$($cname,)*];

            /// # Safety
            /// `library` must be an FMI 2.0 binary whose exports have the standard signatures.
            /// `model_exchange`: the binary is loaded for Model Exchange, and a Co-Simulation
            /// function it lacks gets a placeholder answering `fmi2Error` (the master never
            /// calls one on a Model Exchange instance).
            unsafe fn resolve(
                library: &Library,
                path: &Path,
                model_exchange: bool,
            ) -> Result<Self, ImportError> {
                Ok(Fmi2Functions {
                    $($rfield: {
                        let symbol = library
                            .get::<$rty>(concat!($rname, "\0").as_bytes())
                            .map_err(|_| ImportError::MissingSymbol {
                                path: path.to_owned(),
                                symbol: $rname,
                            })?;
                        *symbol
                    },)*
                    $($cfield: match library.get::<$cty>(concat!($cname, "\0").as_bytes()) {
                        Ok(symbol) => *symbol,
                        Err(_) if model_exchange => $absent,
                        Err(_) => {
                            return Err(ImportError::MissingSymbol {
                                path: path.to_owned(),
                                symbol: $cname,
                            })
                        }
                    },)*
                    $($ofield: library
                        .get::<$oty>(concat!($oname, "\0").as_bytes())
                        .ok()
                        .map(|symbol| *symbol),)*
                })
            }
        }
    };
}

functions! {
    required {
        get_types_platform: Fmi2GetTypesPlatformFn = "fmi2GetTypesPlatform",
        get_version: Fmi2GetVersionFn = "fmi2GetVersion",
        set_debug_logging: Fmi2SetDebugLoggingFn = "fmi2SetDebugLogging",
        instantiate: Fmi2InstantiateFn = "fmi2Instantiate",
        free_instance: Fmi2FreeInstanceFn = "fmi2FreeInstance",
        setup_experiment: Fmi2SetupExperimentFn = "fmi2SetupExperiment",
        enter_initialization_mode: Fmi2ComponentFn = "fmi2EnterInitializationMode",
        exit_initialization_mode: Fmi2ComponentFn = "fmi2ExitInitializationMode",
        terminate: Fmi2ComponentFn = "fmi2Terminate",
        reset: Fmi2ComponentFn = "fmi2Reset",
        get_real: Fmi2GetRealFn = "fmi2GetReal",
        get_integer: Fmi2GetIntegerFn = "fmi2GetInteger",
        get_boolean: Fmi2GetBooleanFn = "fmi2GetBoolean",
        get_string: Fmi2GetStringFn = "fmi2GetString",
        set_real: Fmi2SetRealFn = "fmi2SetReal",
        set_integer: Fmi2SetIntegerFn = "fmi2SetInteger",
        set_boolean: Fmi2SetBooleanFn = "fmi2SetBoolean",
        set_string: Fmi2SetStringFn = "fmi2SetString",
    }
    co_simulation {
        do_step: Fmi2DoStepFn = "fmi2DoStep" => absent_do_step,
        get_status: Fmi2GetStatusFn = "fmi2GetStatus" => absent_get_status,
        get_real_status: Fmi2GetRealStatusFn = "fmi2GetRealStatus" => absent_get_real_status,
        get_integer_status: Fmi2GetIntegerStatusFn = "fmi2GetIntegerStatus" => absent_get_integer_status,
        get_boolean_status: Fmi2GetBooleanStatusFn = "fmi2GetBooleanStatus" => absent_get_integer_status,
        get_string_status: Fmi2GetStringStatusFn = "fmi2GetStringStatus" => absent_get_string_status,
    }
    optional {
        get_fmu_state: Fmi2GetFmuStateFn = "fmi2GetFMUstate",
        set_fmu_state: Fmi2SetFmuStateFn = "fmi2SetFMUstate",
        free_fmu_state: Fmi2FreeFmuStateFn = "fmi2FreeFMUstate",
        serialized_fmu_state_size: Fmi2SerializedFmuStateSizeFn = "fmi2SerializedFMUstateSize",
        serialize_fmu_state: Fmi2SerializeFmuStateFn = "fmi2SerializeFMUstate",
        deserialize_fmu_state: Fmi2DeSerializeFmuStateFn = "fmi2DeSerializeFMUstate",
        get_directional_derivative: Fmi2GetDirectionalDerivativeFn = "fmi2GetDirectionalDerivative",
        set_real_input_derivatives: Fmi2SetRealInputDerivativesFn = "fmi2SetRealInputDerivatives",
        get_real_output_derivatives: Fmi2GetRealOutputDerivativesFn = "fmi2GetRealOutputDerivatives",
        cancel_step: Fmi2CancelStepFn = "fmi2CancelStep",
    }
}

// The placeholders of the Co-Simulation functions a Model Exchange binary need not export.
unsafe extern "C" fn absent_do_step(
    _: Fmi2Component,
    _: Fmi2Real,
    _: Fmi2Real,
    _: Fmi2Boolean,
) -> Fmi2Status {
    FMI2_ERROR
}
unsafe extern "C" fn absent_get_status(
    _: Fmi2Component,
    _: Fmi2StatusKind,
    _: *mut Fmi2Status,
) -> Fmi2Status {
    FMI2_ERROR
}
unsafe extern "C" fn absent_get_real_status(
    _: Fmi2Component,
    _: Fmi2StatusKind,
    _: *mut Fmi2Real,
) -> Fmi2Status {
    FMI2_ERROR
}
/// Also `fmi2GetBooleanStatus`'s: an `fmi2Boolean` is an int.
unsafe extern "C" fn absent_get_integer_status(
    _: Fmi2Component,
    _: Fmi2StatusKind,
    _: *mut Fmi2Integer,
) -> Fmi2Status {
    FMI2_ERROR
}
unsafe extern "C" fn absent_get_string_status(
    _: Fmi2Component,
    _: Fmi2StatusKind,
    _: *mut Fmi2String,
) -> Fmi2Status {
    FMI2_ERROR
}

// The Model Exchange C types are the fmi2 crate's, declared once for both sides.
pub use fmi2::abi::{
    Fmi2CompletedIntegratorStepFn, Fmi2EventInfo, Fmi2GetRealVectorFn as Fmi2GetVectorFn,
    Fmi2NewDiscreteStatesFn, Fmi2SetContinuousStatesFn, Fmi2SetTimeFn,
};

/// The FMI 2.0 Model Exchange functions, apart from the Co-Simulation table because a
/// Co-Simulation-only binary has none of them.
#[derive(Clone, Copy, Debug)]
pub struct Fmi2MeFunctions {
    pub enter_event_mode: Fmi2ComponentFn,
    pub new_discrete_states: Fmi2NewDiscreteStatesFn,
    pub enter_continuous_time_mode: Fmi2ComponentFn,
    pub completed_integrator_step: Fmi2CompletedIntegratorStepFn,
    pub set_time: Fmi2SetTimeFn,
    pub set_continuous_states: Fmi2SetContinuousStatesFn,
    pub get_derivatives: Fmi2GetVectorFn,
    pub get_event_indicators: Fmi2GetVectorFn,
    pub get_continuous_states: Fmi2GetVectorFn,
    pub get_nominals_of_continuous_states: Fmi2GetVectorFn,
}

impl Fmi2MeFunctions {
    pub const NAMES: [&'static str; 10] = fmi2::abi::MODEL_EXCHANGE_FUNCTIONS;

    /// The table, or the first name the binary does not export.
    ///
    /// # Safety
    /// `library` must be an FMI 2.0 binary whose exports have the standard signatures.
    unsafe fn resolve(library: &Library) -> Result<Self, &'static str> {
        macro_rules! get {
            ($name:literal) => {
                *library
                    .get(concat!($name, "\0").as_bytes())
                    .map_err(|_| $name)?
            };
        }
        Ok(Fmi2MeFunctions {
            enter_event_mode: get!("fmi2EnterEventMode"),
            new_discrete_states: get!("fmi2NewDiscreteStates"),
            enter_continuous_time_mode: get!("fmi2EnterContinuousTimeMode"),
            completed_integrator_step: get!("fmi2CompletedIntegratorStep"),
            set_time: get!("fmi2SetTime"),
            set_continuous_states: get!("fmi2SetContinuousStates"),
            get_derivatives: get!("fmi2GetDerivatives"),
            get_event_indicators: get!("fmi2GetEventIndicators"),
            get_continuous_states: get!("fmi2GetContinuousStates"),
            get_nominals_of_continuous_states: get!("fmi2GetNominalsOfContinuousStates"),
        })
    }
}

/// A loaded FMU binary. Shared (`Arc`) by every instance made from it, so the code stays
/// mapped while any instance exists.
#[derive(Debug)]
pub struct FmuLibrary {
    path: PathBuf,
    functions: Fmi2Functions,
    /// The Model Exchange functions, or the first of them the binary lacks.
    model_exchange: Result<Fmi2MeFunctions, &'static str>,
    /// Set when any instance got `fmi2Fatal`, which the standard defines as corrupting every
    /// instance of the FMU: from then on no instance calls into the library again.
    fatal: AtomicBool,
    // The pointers in `functions` are valid only while this is alive. `None` only for the
    // in-process function tables of unit tests.
    _library: Option<Library>,
}

impl FmuLibrary {
    /// Loads `binaries/linux64/<model_identifier>.so` under `fmu_root`.
    pub fn load_from_fmu(fmu_root: &Path, model_identifier: &str) -> Result<Self, ImportError> {
        Self::load(&binary_path(fmu_root, PLATFORM, model_identifier)?)
    }

    /// As [`FmuLibrary::load_from_fmu`], for Model Exchange: the Co-Simulation functions
    /// need not be there.
    pub fn load_from_fmu_for_model_exchange(
        fmu_root: &Path,
        model_identifier: &str,
    ) -> Result<Self, ImportError> {
        Self::load_as(&binary_path(fmu_root, PLATFORM, model_identifier)?, true)
    }

    /// Loads the FMI 2.0 binary at `path` and resolves its functions.
    ///
    /// A path without a slash is looked up by the dynamic loader's search rules.
    pub fn load(path: &Path) -> Result<Self, ImportError> {
        Self::load_as(path, false)
    }

    fn load_as(path: &Path, model_exchange: bool) -> Result<Self, ImportError> {
        let library = load_library(path)?;
        // SAFETY: the symbols are FMI 2.0 functions with the standard's signatures.
        let functions = unsafe { Fmi2Functions::resolve(&library, path, model_exchange) }?;
        // SAFETY: as above.
        let model_exchange = unsafe { Fmi2MeFunctions::resolve(&library) };
        let loaded = FmuLibrary {
            path: path.to_owned(),
            functions,
            model_exchange,
            fatal: AtomicBool::new(false),
            _library: Some(library),
        };
        // A binary for another FMI version or a non-default types platform would be called
        // with the wrong argument layout: refuse it before the first real call.
        // SAFETY: both functions take no arguments and return static strings (or NULL).
        let platform = unsafe { c_text((loaded.functions.get_types_platform)()) };
        loaded.require_text("fmi2GetTypesPlatform", platform, FMI2_TYPES_PLATFORM)?;
        // SAFETY: as above.
        let version = unsafe { c_text((loaded.functions.get_version)()) };
        loaded.require_text("fmi2GetVersion", version, FMI2_VERSION)?;
        Ok(loaded)
    }

    fn require_text(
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

    /// A library whose functions live in this process already (a test's mock FMU).
    #[cfg(test)]
    pub(crate) fn from_functions(path: &Path, functions: Fmi2Functions) -> Self {
        FmuLibrary {
            path: path.to_owned(),
            functions,
            model_exchange: Err("fmi2EnterEventMode"),
            fatal: AtomicBool::new(false),
            _library: None,
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn functions(&self) -> &Fmi2Functions {
        &self.functions
    }

    /// The Model Exchange functions, or the error naming the first one missing.
    pub fn model_exchange_functions(&self) -> Result<&Fmi2MeFunctions, ImportError> {
        self.model_exchange
            .as_ref()
            .map_err(|symbol| ImportError::MissingSymbol {
                path: self.path.clone(),
                symbol,
            })
    }

    pub fn is_fatal(&self) -> bool {
        self.fatal.load(Ordering::SeqCst)
    }

    pub(crate) fn mark_fatal(&self) {
        self.fatal.store(true, Ordering::SeqCst);
    }
}

/// # Safety
/// As `libloading::Library::new`.
#[cfg(unix)]
pub(crate) unsafe fn open(path: &Path) -> Result<Library, libloading::Error> {
    use libloading::os::unix::{Library as UnixLibrary, RTLD_LOCAL, RTLD_NOW};
    math_library_for_fmus();
    // RTLD_NOW: every undefined symbol of the FMU is bound here, so one that nothing
    // provides fails the load with the loader's message naming it. With RTLD_LAZY, function
    // references are bound at their first call instead, and a missing one kills the
    // process mid-step ("symbol lookup error") with no chance to report it.
    // RTLD_LOCAL: the FMU's own symbols stay out of the global scope, so two FMUs that both
    // export fmi2DoStep (every FMU does) cannot bind each other's.
    UnixLibrary::open(Some(path), RTLD_NOW | RTLD_LOCAL).map(Library::from)
}

/// The C math library's file name, for FMUs that call it without linking it.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
const MATH_LIBRARY: &str = "libm.so.6";

/// Puts the C math library into the process's global symbol scope, once, before any FMU
/// is loaded.
///
/// Many exporters (20-sim among them) link their FMU binaries without `-lm`: the `.so`
/// calls `sin`, `tanh`, `pow`, ... but lists only libc as a dependency (`DT_NEEDED`), so
/// it relies on the host to have the math library loaded. When `dlopen` binds an FMU's
/// undefined symbols it searches the global scope first (the executable, its dependencies,
/// and every library opened with RTLD_GLOBAL), then the FMU's own dependencies. Python
/// (so fmpy) links libm, so those FMUs load there. Our binaries need not: rustc links with
/// `--as-needed`, so libm becomes a dependency only if code linked into the host happens to
/// call one of its functions, which is no contract with an FMU (a host built on this
/// library without such a call leaves `sin` unresolved; tests/libm_fmu.rs is one). Opening
/// libm with RTLD_GLOBAL adds its symbols to the global scope, so they resolve for every
/// FMU opened after it; an FMU that links libm itself is unaffected (it gets the same,
/// already-loaded copy). The handle is kept for the life of the process: unloading libm
/// under a loaded FMU would leave its calls dangling.
///
/// A failure is not reported here: without libm, an FMU that needs it fails its own load
/// with "undefined symbol: ...", and one that does not need it is not held back.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn math_library_for_fmus() {
    use libloading::os::unix::{Library as UnixLibrary, RTLD_GLOBAL, RTLD_NOW};
    use std::sync::OnceLock;
    static MATH: OnceLock<Option<UnixLibrary>> = OnceLock::new();
    MATH.get_or_init(|| {
        // SAFETY: glibc's libm has no initialisers with preconditions on the caller.
        unsafe { UnixLibrary::open(Some(MATH_LIBRARY), RTLD_NOW | RTLD_GLOBAL) }.ok()
    });
}

/// Elsewhere the math functions live in the C library itself (musl, macOS's libSystem),
/// which every process has loaded.
#[cfg(all(unix, not(all(target_os = "linux", target_env = "gnu"))))]
fn math_library_for_fmus() {}

/// # Safety
/// As `libloading::Library::new`.
#[cfg(not(unix))]
pub(crate) unsafe fn open(path: &Path) -> Result<Library, libloading::Error> {
    Library::new(path)
}

/// The loader's message (dlerror's "PATH: REASON", e.g. "undefined symbol: tanh" or
/// "libgfortran.so.3: cannot open shared object file: ...") without the path it starts with.
pub(crate) fn loader_reason(path: &Path, error: &libloading::Error) -> String {
    let text = error.to_string();
    let prefix = format!("{}: ", path.display());
    text.strip_prefix(&prefix).unwrap_or(&text).to_owned()
}

/// # Safety
/// `text` is NULL or a NUL-terminated string.
pub(crate) unsafe fn c_text(text: *const std::ffi::c_char) -> Option<String> {
    if text.is_null() {
        None
    } else {
        Some(CStr::from_ptr(text).to_string_lossy().into_owned())
    }
}

/// Every file under `dir`, relative to it, sorted; empty if `dir` cannot be read.
/// `binaries/<platform>/<model_identifier>.so` under `fmu_root`, or the error that lists
/// the binaries there are.
pub(crate) fn binary_path(
    fmu_root: &Path,
    platform: &str,
    model_identifier: &str,
) -> Result<PathBuf, ImportError> {
    let binaries = fmu_root.join("binaries");
    let expected = binaries
        .join(platform)
        .join(format!("{model_identifier}.so"));
    if expected.is_file() {
        Ok(expected)
    } else {
        Err(ImportError::MissingBinary {
            found: list_files(&binaries),
            expected,
        })
    }
}

/// Opens an FMU's binary (of either version), the loader's complaint made readable.
pub(crate) fn load_library(path: &Path) -> Result<Library, ImportError> {
    // SAFETY: loading runs the library's initialisers; an FMU binary is trusted code by the
    // nature of co-simulation.
    unsafe { open(path) }.map_err(|source| ImportError::LoadLibrary {
        path: path.to_owned(),
        reason: loader_reason(path, &source),
    })
}

pub(crate) fn list_files(dir: &Path) -> Vec<String> {
    fn walk(base: &Path, dir: &Path, found: &mut Vec<String>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                walk(base, &path, found);
            } else if let Ok(relative) = path.strip_prefix(base) {
                found.push(relative.to_string_lossy().into_owned());
            }
        }
    }
    let mut found = Vec::new();
    walk(dir, dir, &mut found);
    found.sort();
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_covers_exactly_the_standard_functions() {
        let mut ours: Vec<&str> = Fmi2Functions::NAMES.to_vec();
        let mut standard: Vec<&str> = CO_SIMULATION_FUNCTIONS.to_vec();
        ours.sort_unstable();
        standard.sort_unstable();
        assert_eq!(ours, standard);
    }

    #[test]
    fn missing_binary_names_the_expected_path_and_lists_what_is_there() {
        let dir = tempfile::tempdir().unwrap();
        let win = dir.path().join("binaries/win64");
        std::fs::create_dir_all(&win).unwrap();
        std::fs::write(win.join("Arm.dll"), b"MZ").unwrap();
        let error = FmuLibrary::load_from_fmu(dir.path(), "Arm").unwrap_err();
        let text = error.to_string();
        assert!(text.contains("binaries/linux64/Arm.so"), "{text}");
        assert!(text.contains("win64/Arm.dll"), "{text}");

        let bare = tempfile::tempdir().unwrap();
        let text = FmuLibrary::load_from_fmu(bare.path(), "Arm")
            .unwrap_err()
            .to_string();
        assert!(text.ends_with("contains: nothing"), "{text}");
    }

    #[test]
    fn a_file_that_is_not_a_library_fails_to_load_with_its_path() {
        let dir = tempfile::tempdir().unwrap();
        let so = dir.path().join("binaries/linux64/Arm.so");
        std::fs::create_dir_all(so.parent().unwrap()).unwrap();
        std::fs::write(&so, b"not an ELF file").unwrap();
        let error = FmuLibrary::load_from_fmu(dir.path(), "Arm").unwrap_err();
        assert!(
            matches!(error, ImportError::LoadLibrary { .. }),
            "{error:?}"
        );
        // The path once (the dynamic loader's own copy of it is dropped), then its reason.
        let text = error.to_string();
        assert_eq!(text.matches("Arm.so").count(), 1, "{text}");
        assert!(text.ends_with("Arm.so: file too short"), "{text}");
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn a_library_without_fmi_functions_names_the_first_missing_symbol() {
        // libm is a real shared library present on every Linux system, and exports no FMI.
        let error = FmuLibrary::load(Path::new("libm.so.6")).unwrap_err();
        match &error {
            ImportError::MissingSymbol { symbol, .. } => {
                assert_eq!(*symbol, "fmi2GetTypesPlatform")
            }
            other => panic!("expected MissingSymbol, got {other:?}"),
        }
        assert!(error.to_string().contains("libm.so.6"), "{error}");
    }
}
