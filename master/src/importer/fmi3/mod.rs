//! FMI 3.0 Co-Simulation: the binary's functions ([`Fmi3Library`]) and an instance behind
//! the same [`Slave`] interface as an FMI 2.0 one ([`Fmi3Instance`]). Values are exchanged
//! per element of the [`layout::Layout`]: the value references the master uses are element
//! positions, translated here to the FMU's own value references and array entries.

pub mod layout;
pub(crate) mod model_exchange;

use std::ffi::{c_char, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::ptr::NonNull;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use fmi3::abi::*;

/// The C handle (`fmi3Instance`); the name `Fmi3Instance` is this module's safe type.
type RawInstance = fmi3::abi::Fmi3Instance;
use libloading::Library;

use self::layout::{Element, ElementType, Layout};
use super::error::ImportError;
use super::library::{binary_path, c_text, load_library};
use super::logger::{deliver, LogMessage, LogSink};
use super::MASTER_CATEGORY;
use crate::slave::{FmiVersion, Slave, SlaveError, StepOutcome};

/// The platform folder under `binaries/` FMI 3.0 names for this build of the master.
pub const PLATFORM: &str = "x86_64-linux";

/// At most this many of the FMU's messages are quoted in a [`SlaveError`].
const QUOTED_MESSAGES: usize = 5;

/// The categories a plain run keeps on: FMI 3.0.2's standard categories for the messages
/// that give the reason of a returned status ("Log messages when returning fmi3Warning
/// status from any function", and Discard, Error, Fatal), and FMI 2.0's `logStatusPending`,
/// which an FMU may carry over. These are what cosim prints as a warning or quotes in an
/// error. `logEvents` is not among them: it records a run going as it should (a message per
/// event, with `fmi3OK`), which a plain run does not print, and in an error it would stand
/// between the failing call and its reason.
const STATUS_CATEGORIES: [&str; 5] = [
    "logStatusWarning",
    "logStatusDiscard",
    "logStatusError",
    "logStatusFatal",
    "logStatusPending",
];

/// What an instance asks of the FMU's logging (docs/semantics.md, "How cosim asks for an
/// FMI 3.0 FMU's messages").
enum Logging {
    /// `loggingOn` as the options say, and nothing switched afterwards.
    AsGiven(bool),
    /// `loggingOn = fmi3True`, then `fmi3SetDebugLogging(fmi3False, ...)` on `off`, the
    /// declared categories that are not status categories.
    StatusOnly {
        set_debug_logging: Fmi3SetDebugLoggingFn,
        off: Vec<CString>,
    },
}

impl Logging {
    fn choose(layout: &Layout, functions: &Fmi3Functions, logging_on: bool) -> Logging {
        let declared = &layout.view.log_categories;
        let is_status = |name: &str| STATUS_CATEGORIES.contains(&name);
        // With no status category declared there is nothing to keep on: switching the
        // rest off would be loggingOn = fmi3False with extra calls.
        let selectable = declared.iter().any(|c| is_status(&c.name));
        let (false, true, Some(set_debug_logging)) =
            (logging_on, selectable, functions.set_debug_logging)
        else {
            return Logging::AsGiven(logging_on);
        };
        // XML text cannot hold a NUL; should a name still have one, it cannot be switched
        // off, and a trace must not be left on.
        let off: Option<Vec<CString>> = declared
            .iter()
            .filter(|c| !is_status(&c.name))
            .map(|c| CString::new(c.name.as_str()).ok())
            .collect();
        match off {
            Some(off) => Logging::StatusOnly {
                set_debug_logging,
                off,
            },
            None => Logging::AsGiven(false),
        }
    }
}

/// The FMI 3.0 functions the master calls.
#[derive(Clone, Copy, Debug)]
pub struct Fmi3Functions {
    pub get_version: Fmi3GetVersionFn,
    /// `None` in a binary without Co-Simulation (a Model Exchange FMU).
    pub instantiate_co_simulation: Option<Fmi3InstantiateCoSimulationFn>,
    pub free_instance: Fmi3FreeInstanceFn,
    pub enter_initialization_mode: Fmi3EnterInitializationModeFn,
    pub exit_initialization_mode: Fmi3InstanceFn,
    pub terminate: Fmi3InstanceFn,
    pub do_step: Option<Fmi3DoStepFn>,
    pub get_float32: Fmi3GetFn<f32>,
    pub get_float64: Fmi3GetFn<f64>,
    pub get_int8: Fmi3GetFn<i8>,
    pub get_uint8: Fmi3GetFn<u8>,
    pub get_int16: Fmi3GetFn<i16>,
    pub get_uint16: Fmi3GetFn<u16>,
    pub get_int32: Fmi3GetFn<i32>,
    pub get_uint32: Fmi3GetFn<u32>,
    pub get_int64: Fmi3GetFn<i64>,
    pub get_uint64: Fmi3GetFn<u64>,
    pub get_boolean: Fmi3GetFn<Fmi3Boolean>,
    pub set_float32: Fmi3SetFn<f32>,
    pub set_float64: Fmi3SetFn<f64>,
    pub set_int8: Fmi3SetFn<i8>,
    pub set_uint8: Fmi3SetFn<u8>,
    pub set_int16: Fmi3SetFn<i16>,
    pub set_uint16: Fmi3SetFn<u16>,
    pub set_int32: Fmi3SetFn<i32>,
    pub set_uint32: Fmi3SetFn<u32>,
    pub set_int64: Fmi3SetFn<i64>,
    pub set_uint64: Fmi3SetFn<u64>,
    pub set_boolean: Fmi3SetFn<Fmi3Boolean>,
    /// `None` where the binary does not export them (a host that only runs an FMU once
    /// needs no `fmi3Reset`, and some minimal ones leave it out).
    pub reset: Option<Fmi3InstanceFn>,
    pub get_fmu_state: Option<Fmi3GetFmuStateFn>,
    pub set_fmu_state: Option<Fmi3SetFmuStateFn>,
    pub free_fmu_state: Option<Fmi3FreeFmuStateFn>,
    /// Required by the standard, but looked up leniently: without it an instance is
    /// instantiated with `loggingOn` as given, as before cosim selected categories.
    pub set_debug_logging: Option<Fmi3SetDebugLoggingFn>,
    /// Required too, but only recording a String or Binary variable calls them: an FMU
    /// that leaves them out runs until a row asks for one.
    pub get_string: Option<Fmi3GetFn<Fmi3String>>,
    pub get_binary: Option<Fmi3GetBinaryFn>,
    pub set_string: Option<Fmi3SetFn<Fmi3String>>,
    pub set_binary: Option<Fmi3SetBinaryFn>,
    /// Only an instance given structural parameters calls these.
    pub enter_configuration_mode: Option<Fmi3InstanceFn>,
    pub exit_configuration_mode: Option<Fmi3InstanceFn>,
}

/// A loaded FMI 3.0 binary, shared by its instances.
#[derive(Debug)]
pub struct Fmi3Library {
    path: PathBuf,
    functions: Fmi3Functions,
    /// The Model Exchange functions, or the first of them the binary lacks.
    model_exchange: Result<model_exchange::Fmi3MeFunctions, &'static str>,
    /// Set when any instance returned `fmi3Fatal`: no instance calls into the library again.
    fatal: AtomicBool,
    _library: Library,
}

/// The functions every FMI 3.0 binary is looked up for, handed to `$then`: the required
/// ones, then (after `optional:`) those an FMU may leave out. One list, so the loader and
/// `cosim validate` (which reads it as [`REQUIRED`]) cannot disagree.
macro_rules! fmi3_functions {
    ($then:ident) => {
        $then! {
            get_version = "fmi3GetVersion",
            free_instance = "fmi3FreeInstance",
            enter_initialization_mode = "fmi3EnterInitializationMode",
            exit_initialization_mode = "fmi3ExitInitializationMode",
            terminate = "fmi3Terminate",
            get_float32 = "fmi3GetFloat32",
            get_float64 = "fmi3GetFloat64",
            get_int8 = "fmi3GetInt8",
            get_uint8 = "fmi3GetUInt8",
            get_int16 = "fmi3GetInt16",
            get_uint16 = "fmi3GetUInt16",
            get_int32 = "fmi3GetInt32",
            get_uint32 = "fmi3GetUInt32",
            get_int64 = "fmi3GetInt64",
            get_uint64 = "fmi3GetUInt64",
            get_boolean = "fmi3GetBoolean",
            set_float32 = "fmi3SetFloat32",
            set_float64 = "fmi3SetFloat64",
            set_int8 = "fmi3SetInt8",
            set_uint8 = "fmi3SetUInt8",
            set_int16 = "fmi3SetInt16",
            set_uint16 = "fmi3SetUInt16",
            set_int32 = "fmi3SetInt32",
            set_uint32 = "fmi3SetUInt32",
            set_int64 = "fmi3SetInt64",
            set_uint64 = "fmi3SetUInt64",
            set_boolean = "fmi3SetBoolean";
            optional:
            instantiate_co_simulation = "fmi3InstantiateCoSimulation",
            do_step = "fmi3DoStep",
            reset = "fmi3Reset",
            get_fmu_state = "fmi3GetFMUState",
            set_fmu_state = "fmi3SetFMUState",
            free_fmu_state = "fmi3FreeFMUState",
            set_debug_logging = "fmi3SetDebugLogging",
            get_string = "fmi3GetString",
            get_binary = "fmi3GetBinary",
            set_string = "fmi3SetString",
            set_binary = "fmi3SetBinary",
            enter_configuration_mode = "fmi3EnterConfigurationMode",
            exit_configuration_mode = "fmi3ExitConfigurationMode",
        }
    };
}

macro_rules! required_names {
    ($($field:ident = $name:literal),* $(,)?; optional: $($optional:ident = $oname:literal),* $(,)?) => {
        &[$($name),*]
    };
}

/// The functions the loader requires of every FMI 3.0 binary.
pub const REQUIRED: &[&str] = fmi3_functions!(required_names);

/// What a Co-Simulation instance needs beyond [`REQUIRED`].
pub const CO_SIMULATION: [&str; 2] = ["fmi3InstantiateCoSimulation", "fmi3DoStep"];

impl Fmi3Library {
    /// Loads `binaries/x86_64-linux/<model_identifier>.so` under `fmu_root`.
    pub fn load_from_fmu(fmu_root: &Path, model_identifier: &str) -> Result<Self, ImportError> {
        Self::load(&binary_path(fmu_root, PLATFORM, model_identifier)?)
    }

    pub fn load(path: &Path) -> Result<Self, ImportError> {
        let library = load_library(path)?;
        macro_rules! resolve {
            ($($field:ident = $name:literal),* $(,)?; optional: $($optional:ident = $oname:literal),* $(,)?) => {
                Fmi3Functions {
                    $($field: {
                        // SAFETY: the symbol is the FMI 3.0 function of that name, whose
                        // signature the field's type declares.
                        let symbol = unsafe { library.get(concat!($name, "\0").as_bytes()) }
                            .map_err(|_| ImportError::MissingSymbol {
                                path: path.to_owned(),
                                symbol: $name,
                            })?;
                        *symbol
                    },)*
                    // An FMU without the capability may leave these out; a call then says
                    // the function is missing.
                    $($optional: {
                        // SAFETY: as above.
                        unsafe { library.get(concat!($oname, "\0").as_bytes()) }
                            .ok()
                            .map(|symbol| *symbol)
                    },)*
                }
            };
        }
        let functions = fmi3_functions!(resolve);
        // A binary of another major version would be called with the wrong layouts.
        // SAFETY: takes no arguments, returns a static string or NULL.
        let version = unsafe { c_text((functions.get_version)()) };
        if !version.as_deref().is_some_and(|v| v.starts_with("3.")) {
            return Err(ImportError::IncompatibleBinary {
                path: path.to_owned(),
                function: "fmi3GetVersion",
                found: version.unwrap_or_else(|| "NULL".to_owned()),
                expected: FMI3_VERSION,
            });
        }
        // SAFETY: the symbols are FMI 3.0 functions with the standard's signatures.
        let model_exchange = unsafe { model_exchange::Fmi3MeFunctions::resolve(&library) };
        Ok(Fmi3Library {
            path: path.to_owned(),
            functions,
            model_exchange,
            fatal: AtomicBool::new(false),
            _library: library,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn functions(&self) -> &Fmi3Functions {
        &self.functions
    }

    /// The first function the interface needs that the binary does not export.
    pub fn require(&self, model_exchange: bool) -> Result<(), ImportError> {
        let missing = if model_exchange {
            self.model_exchange.as_ref().err().copied()
        } else if self.functions.instantiate_co_simulation.is_none() {
            Some(CO_SIMULATION[0])
        } else if self.functions.do_step.is_none() {
            Some(CO_SIMULATION[1])
        } else {
            None
        };
        match missing {
            Some(symbol) => Err(ImportError::MissingSymbol {
                path: self.path.clone(),
                symbol,
            }),
            None => Ok(()),
        }
    }

    pub fn is_fatal(&self) -> bool {
        self.fatal.load(Ordering::SeqCst)
    }
}

/// `fmi3LogMessageCallback`: the environment is the instance's [`LogSink`], recognised by
/// address only (`logger::deliver`), never dereferenced as given.
///
/// # Safety
/// The strings are NULL or NUL-terminated; `environment` may be anything.
unsafe extern "C" fn cosim_fmi3_logger(
    environment: Fmi3InstanceEnvironment,
    status: Fmi3Status,
    category: Fmi3String,
    message: Fmi3String,
) {
    // A panic must not unwind into the FMU's C frames.
    let _ = std::panic::catch_unwind(|| {
        let text = |p: *const c_char| {
            if p.is_null() {
                String::new()
            } else {
                // SAFETY: a NUL-terminated string from the FMU, valid for the call.
                unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
            }
        };
        // FMI 3.0's callback carries no instance name: the environment is all there is.
        deliver(
            environment.cast_const(),
            FmiVersion::Fmi3,
            None,
            status,
            text(category),
            text(message),
        );
    });
}

/// `fmi3SetDebugLogging(instance, fmi3False, off)`, after `loggingOn = fmi3True`. FMI
/// 3.0.2 gives fmi3False with a list one meaning ("debug logging is disabled for the log
/// categories specified in categories"), where fmi3True with the status categories would
/// only enable what `loggingOn` already enabled. The error, should the FMU refuse, quotes
/// the messages of that status only: its trace of the call is still on.
fn switch_off(
    library: &Fmi3Library,
    instance: NonNull<c_void>,
    set_debug_logging: Fmi3SetDebugLoggingFn,
    off: &[CString],
    sink: &LogSink,
) -> Result<(), SlaveError> {
    const CALL: &str = "fmi3SetDebugLogging";
    // nCategories = 0 would switch the status categories off too.
    if off.is_empty() {
        return Ok(());
    }
    let names: Vec<Fmi3String> = off.iter().map(|c| c.as_ptr()).collect();
    let before = sink.count();
    // SAFETY: a live instance; `names` holds `names.len()` NUL-terminated strings, live for
    // the call.
    let status =
        unsafe { set_debug_logging(instance.as_ptr(), FMI3_FALSE, names.len(), names.as_ptr()) };
    match status {
        FMI3_OK => Ok(()),
        FMI3_WARNING => {
            sink.push(LogMessage {
                instance: sink.instance().to_owned(),
                version: FmiVersion::Fmi3,
                status,
                category: MASTER_CATEGORY.to_owned(),
                message: format!("{CALL} returned fmi3Warning"),
            });
            Ok(())
        }
        _ => {
            if status == FMI3_FATAL {
                library.fatal.store(true, Ordering::SeqCst);
            }
            let reasons: Vec<LogMessage> = sink
                .messages_since(before)
                .into_iter()
                .filter(|m| m.status == status)
                .collect();
            Err(SlaveError {
                slave: sink.instance().to_owned(),
                call: CALL,
                status: status_label(status),
                message: quoted(sink.instance(), &reasons),
            })
        }
    }
}

/// The last [`QUOTED_MESSAGES`] of `logged`, for an error of the instance `name`.
fn quoted(name: &str, logged: &[LogMessage]) -> String {
    let skip = logged.len().saturating_sub(QUOTED_MESSAGES);
    // FMI 3.0's logMessage, unlike FMI 2.0's logger, passes no instance name, so FMUs (ours
    // among them) start their messages with it; the error names the instance already.
    logged[skip..]
        .iter()
        .map(|m| {
            m.message
                .strip_prefix(name)
                .and_then(|rest| rest.strip_prefix(": "))
                .unwrap_or(&m.message)
        })
        .collect::<Vec<_>>()
        .join("; ")
}

fn status_label(status: Fmi3Status) -> String {
    status_name(status)
        .map(str::to_owned)
        .unwrap_or_else(|| format!("status {status}"))
}

/// One FMI 3.0 Co-Simulation instance. Dropping frees it (`fmi3FreeInstance`), except after
/// `fmi3Fatal`, when no further call is allowed.
pub struct Fmi3Instance {
    instance: NonNull<c_void>,
    name: String,
    sink: Arc<LogSink>,
    layout: Arc<Layout>,
    experiment: (Option<f64>, f64, Option<f64>),
    /// The FMU's value references of the current call, reused between calls.
    vrs: Vec<u32>,
    /// The state [`Slave::save_state`] keeps, overwritten by each save and freed with the
    /// instance.
    saved: Option<NonNull<c_void>>,
    /// Made with `fmi3InstantiateModelExchange`: its capabilities are the ModelExchange
    /// element's.
    model_exchange: bool,
    _arguments: [CString; 3],
    // Last: the code the instance calls into stays loaded until after the free.
    library: Arc<Fmi3Library>,
}

// SAFETY: as for the FMI 2.0 instance: FMI 3.0 forbids only concurrent calls on one
// instance, which `&mut self` rules out; the sink is behind a Mutex.
unsafe impl Send for Fmi3Instance {}

impl std::fmt::Debug for Fmi3Instance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fmi3Instance")
            .field("name", &self.name)
            .field("library", &self.library.path())
            .finish_non_exhaustive()
    }
}

fn c_argument(what: &'static str, value: &str) -> Result<CString, ImportError> {
    CString::new(value).map_err(|_| ImportError::InvalidArgument {
        what,
        value: value.to_owned(),
        reason: "it contains a NUL character",
    })
}

impl Fmi3Instance {
    /// `fmi3InstantiateCoSimulation`, invisible, without event mode or early return, with
    /// `resource_dir` as `resourcePath`.
    ///
    /// Without `options.logging_on`, an FMU that declares status categories is still
    /// instantiated with `loggingOn = fmi3True`, and its other categories are then switched
    /// off: FMI 3.0 forbids an FMU to log at all with `fmi3False`, errors included, and a
    /// failing call's error quotes what the FMU logged.
    pub fn instantiate(
        library: Arc<Fmi3Library>,
        layout: Arc<Layout>,
        name: &str,
        token: &str,
        resource_dir: &Path,
        options: &super::InstanceOptions,
    ) -> Result<Fmi3Instance, ImportError> {
        Fmi3Instance::instantiate_for(library, layout, name, token, resource_dir, options, false)
    }

    /// [`Fmi3Instance::instantiate`], with `fmi3InstantiateModelExchange` when
    /// `model_exchange` says so.
    pub fn instantiate_for(
        library: Arc<Fmi3Library>,
        layout: Arc<Layout>,
        name: &str,
        token: &str,
        resource_dir: &Path,
        options: &super::InstanceOptions,
        model_exchange: bool,
    ) -> Result<Fmi3Instance, ImportError> {
        library.require(model_exchange)?;
        if name.trim().is_empty() {
            return Err(ImportError::InvalidArgument {
                what: "instance name",
                value: name.to_owned(),
                reason: "FMI 3.0 requires a name that is not empty or only whitespace",
            });
        }
        // FMI 3.0's resourcePath is a path, ending in a separator.
        let resources = format!("{}/", resource_dir.display());
        let arguments = [
            c_argument("instance name", name)?,
            c_argument("instantiation token", token)?,
            c_argument("resource path", &resources)?,
        ];
        let sink = LogSink::new(name, options.verbose);
        let failed = |sink: &LogSink| ImportError::Fmi3InstantiateFailed {
            function: if model_exchange {
                "fmi3InstantiateModelExchange"
            } else {
                "fmi3InstantiateCoSimulation"
            },
            instance: name.to_owned(),
            path: library.path().to_owned(),
            log: sink.messages().iter().map(LogMessage::line).collect(),
        };
        if library.is_fatal() {
            return Err(failed(&sink));
        }
        let logging = Logging::choose(&layout, library.functions(), options.logging_on);
        let functions = *library.functions();
        let me_instantiate = library.model_exchange.as_ref().ok().map(|f| f.instantiate);
        let create = |logging_on: bool| {
            if let (true, Some(instantiate)) = (model_exchange, me_instantiate) {
                // SAFETY: as below.
                let instance = unsafe {
                    instantiate(
                        arguments[0].as_ptr(),
                        arguments[1].as_ptr(),
                        arguments[2].as_ptr(),
                        FMI3_FALSE,
                        u8::from(logging_on),
                        Arc::as_ptr(&sink) as *mut c_void,
                        Some(cosim_fmi3_logger),
                    )
                };
                return NonNull::new(instance).ok_or_else(|| failed(&sink));
            }
            let Some(instantiate_co_simulation) = functions.instantiate_co_simulation else {
                return Err(failed(&sink));
            };
            // SAFETY: every pointer is valid for the call and, for the FMU's later use, for
            // the life of the instance (the strings and the sink are kept in it).
            let instance = unsafe {
                instantiate_co_simulation(
                    arguments[0].as_ptr(),
                    arguments[1].as_ptr(),
                    arguments[2].as_ptr(),
                    FMI3_FALSE,
                    u8::from(logging_on),
                    FMI3_FALSE,
                    FMI3_FALSE,
                    std::ptr::null(),
                    0,
                    Arc::as_ptr(&sink) as *mut c_void,
                    Some(cosim_fmi3_logger),
                    None,
                )
            };
            NonNull::new(instance).ok_or_else(|| failed(&sink))
        };
        let instance = match logging {
            Logging::AsGiven(logging_on) => create(logging_on)?,
            Logging::StatusOnly {
                set_debug_logging,
                off,
            } => {
                let instance = create(true)?;
                match switch_off(&library, instance, set_debug_logging, &off, &sink) {
                    Ok(()) => instance,
                    Err(refused) => {
                        let once = layout
                            .view
                            .co_simulation()
                            .is_some_and(|cs| cs.can_be_instantiated_only_once_per_process)
                            || layout
                                .view
                                .model_exchange()
                                .is_some_and(|me| me.can_be_instantiated_only_once_per_process);
                        if once || library.is_fatal() {
                            if !library.is_fatal() {
                                // SAFETY: live, and freed here once.
                                unsafe { (functions.free_instance)(instance.as_ptr()) };
                            }
                            return Err(ImportError::Fmi3Logging {
                                path: library.path().to_owned(),
                                source: refused,
                            });
                        }
                        // After fmi3Error FMI 3.0 allows only fmi3Reset or fmi3FreeInstance,
                        // and a reset instance keeps its logging settings: a new instance
                        // with loggingOn = fmi3False is the one way back to a run without a
                        // trace (the run of before cosim selected categories).
                        // SAFETY: live, and freed here once.
                        unsafe { (functions.free_instance)(instance.as_ptr()) };
                        let said = refused.to_string();
                        sink.push(LogMessage {
                            instance: name.to_owned(),
                            version: FmiVersion::Fmi3,
                            status: FMI3_WARNING,
                            category: MASTER_CATEGORY.to_owned(),
                            message: format!(
                                "{}; instantiated again with loggingOn = fmi3False, so its \
                                 errors come without their reasons",
                                said.strip_prefix(&format!("{name}: ")).unwrap_or(&said)
                            ),
                        });
                        create(false)?
                    }
                }
            }
        };
        let mut made = Fmi3Instance {
            instance,
            name: name.to_owned(),
            sink,
            layout,
            experiment: (None, 0.0, None),
            model_exchange,
            vrs: Vec::new(),
            saved: None,
            _arguments: arguments,
            library,
        };
        made.configure()
            .map_err(|source| ImportError::Fmi3Configuration {
                path: made.library.path().to_owned(),
                source,
            })?;
        Ok(made)
    }

    /// Sets the structural parameters the layout was made for, in Configuration Mode, the
    /// one state in which FMI 3.0 lets them change: entered from Instantiated and left for
    /// it again, before any other value is set.
    fn configure(&mut self) -> Result<(), SlaveError> {
        if self.layout.structure.is_empty() {
            return Ok(());
        }
        let functions = *self.library.functions();
        let missing = |call: &'static str| {
            self.error(call, "not exported", format!("the binary has no {call}"))
        };
        let enter = functions
            .enter_configuration_mode
            .ok_or_else(|| missing("fmi3EnterConfigurationMode"))?;
        let exit = functions
            .exit_configuration_mode
            .ok_or_else(|| missing("fmi3ExitConfigurationMode"))?;
        // SAFETY: a live instance, in the state instantiation left it in.
        self.call("fmi3EnterConfigurationMode", |_, i| unsafe { enter(i) })?;
        let structure = self.layout.structure.clone();
        for s in &structure {
            let element = self
                .layout
                .elements
                .iter()
                .find(|e| e.vr == s.vr && e.count == 1)
                .cloned()
                .ok_or_else(|| {
                    self.error(
                        "fmi3EnterConfigurationMode",
                        "an unknown value reference",
                        format!("structural parameter `{}`", s.name),
                    )
                })?;
            self.set_integers(&element, &[s.value])?;
        }
        // SAFETY: as above, now in Configuration Mode.
        self.call("fmi3ExitConfigurationMode", |_, i| unsafe { exit(i) })
    }

    pub fn log(&self) -> &Arc<LogSink> {
        &self.sink
    }

    fn error(&self, call: &'static str, status: &str, message: String) -> SlaveError {
        SlaveError {
            slave: self.name.clone(),
            call,
            status: status.to_owned(),
            message,
        }
    }

    fn live(&self, call: &'static str) -> Result<(), SlaveError> {
        if self.library.is_fatal() {
            return Err(self.error(
                call,
                "refused after fmi3Fatal",
                format!(
                    "an instance of {} returned fmi3Fatal earlier; only dropping is allowed",
                    self.library.path().display()
                ),
            ));
        }
        Ok(())
    }

    /// Maps a returned status; warnings are noted in the log, failures quote what the FMU
    /// logged during the call.
    fn check(
        &self,
        call: &'static str,
        status: Fmi3Status,
        before: usize,
    ) -> Result<(), SlaveError> {
        match status {
            FMI3_OK => Ok(()),
            FMI3_WARNING => {
                self.sink.push(LogMessage {
                    instance: self.name.clone(),
                    version: FmiVersion::Fmi3,
                    status,
                    category: MASTER_CATEGORY.to_owned(),
                    message: format!("{call} returned fmi3Warning"),
                });
                Ok(())
            }
            _ => {
                if status == FMI3_FATAL {
                    self.library.fatal.store(true, Ordering::SeqCst);
                }
                let message = quoted(&self.name, &self.sink.messages_since(before));
                Err(self.error(call, &status_label(status), message))
            }
        }
    }

    fn call(
        &mut self,
        call: &'static str,
        f: impl FnOnce(&Fmi3Functions, RawInstance) -> Fmi3Status,
    ) -> Result<(), SlaveError> {
        self.live(call)?;
        let before = self.sink.count();
        let status = f(self.library.functions(), self.instance.as_ptr());
        self.check(call, status, before)
    }

    fn element(&self, call: &'static str, id: u32) -> Result<Element, SlaveError> {
        self.layout
            .elements
            .get(id as usize)
            .cloned()
            .ok_or_else(|| self.error(call, "an unknown value reference", format!("{id}")))
    }

    fn check_lengths(&self, call: &'static str, a: usize, b: usize) -> Result<(), SlaveError> {
        if a == b {
            Ok(())
        } else {
            Err(self.error(
                call,
                "a length mismatch",
                format!("{a} value references but {b} values"),
            ))
        }
    }

    /// Whether every id names a scalar of type `ty`; if so their FMU value references are
    /// left in `self.vrs`.
    fn scalars_of(&mut self, ids: &[u32], ty: ElementType) -> bool {
        self.vrs.clear();
        for id in ids {
            match self.layout.elements.get(*id as usize) {
                Some(e) if e.ty == ty && e.count == 1 => self.vrs.push(e.vr),
                _ => return false,
            }
        }
        true
    }

    fn raw_get<T: Copy + Default>(
        &mut self,
        call: &'static str,
        f: Fmi3GetFn<T>,
        e: &Element,
    ) -> Result<Vec<T>, SlaveError> {
        let mut values = vec![T::default(); e.count];
        let vr = [e.vr];
        // SAFETY: one value reference, `count` values, as the layout declares the variable.
        self.call(call, |_, i| unsafe {
            f(i, vr.as_ptr(), 1, values.as_mut_ptr(), values.len())
        })?;
        Ok(values)
    }

    fn raw_set<T: Copy>(
        &mut self,
        call: &'static str,
        f: Fmi3SetFn<T>,
        e: &Element,
        values: &[T],
    ) -> Result<(), SlaveError> {
        let vr = [e.vr];
        // SAFETY: one value reference and all of its values.
        self.call(call, |_, i| unsafe {
            f(i, vr.as_ptr(), 1, values.as_ptr(), values.len())
        })
    }

    /// The whole variable of `e`, as floats.
    fn floats(&mut self, e: &Element) -> Result<Vec<f64>, SlaveError> {
        let f = *self.library.functions();
        match e.ty {
            ElementType::Float64 => self.raw_get("fmi3GetFloat64", f.get_float64, e),
            ElementType::Float32 => Ok(self
                .raw_get("fmi3GetFloat32", f.get_float32, e)?
                .into_iter()
                .map(f64::from)
                .collect()),
            _ => Err(self.type_error("fmi3GetFloat64", e, "Real")),
        }
    }

    fn set_floats(&mut self, e: &Element, values: &[f64]) -> Result<(), SlaveError> {
        let f = *self.library.functions();
        match e.ty {
            ElementType::Float64 => self.raw_set("fmi3SetFloat64", f.set_float64, e, values),
            ElementType::Float32 => {
                // The value a Float32 variable can hold nearest to the one given.
                let narrow: Vec<f32> = values.iter().map(|v| *v as f32).collect();
                self.raw_set("fmi3SetFloat32", f.set_float32, e, &narrow)
            }
            _ => Err(self.type_error("fmi3SetFloat64", e, "Real")),
        }
    }

    /// The whole variable of `e`, as integers wide enough for every FMI 3.0 integer type.
    fn integers(&mut self, e: &Element) -> Result<Vec<i128>, SlaveError> {
        let f = *self.library.functions();
        fn wide<T: Into<i128>>(v: Vec<T>) -> Vec<i128> {
            v.into_iter().map(Into::into).collect()
        }
        Ok(match e.ty {
            ElementType::Int8 => wide(self.raw_get("fmi3GetInt8", f.get_int8, e)?),
            ElementType::UInt8 => wide(self.raw_get("fmi3GetUInt8", f.get_uint8, e)?),
            ElementType::Int16 => wide(self.raw_get("fmi3GetInt16", f.get_int16, e)?),
            ElementType::UInt16 => wide(self.raw_get("fmi3GetUInt16", f.get_uint16, e)?),
            ElementType::Int32 => wide(self.raw_get("fmi3GetInt32", f.get_int32, e)?),
            ElementType::UInt32 => wide(self.raw_get("fmi3GetUInt32", f.get_uint32, e)?),
            ElementType::Int64 | ElementType::Enumeration => {
                wide(self.raw_get("fmi3GetInt64", f.get_int64, e)?)
            }
            ElementType::UInt64 => wide(self.raw_get("fmi3GetUInt64", f.get_uint64, e)?),
            _ => return Err(self.type_error("fmi3GetInt32", e, "Integer")),
        })
    }

    fn set_integers(&mut self, e: &Element, values: &[i128]) -> Result<(), SlaveError> {
        let f = *self.library.functions();
        macro_rules! narrow {
            ($t:ty, $call:literal, $setter:expr) => {{
                let narrow = values
                    .iter()
                    .map(|v| <$t>::try_from(*v))
                    .collect::<Result<Vec<$t>, _>>()
                    .map_err(|_| {
                        let bad = values
                            .iter()
                            .find(|v| <$t>::try_from(**v).is_err())
                            .copied()
                            .unwrap_or_default();
                        self.error(
                            $call,
                            "a value out of range",
                            format!("{bad} for `{}`, a {:?}", e.name, e.ty),
                        )
                    })?;
                self.raw_set($call, $setter, e, &narrow)
            }};
        }
        match e.ty {
            ElementType::Int8 => narrow!(i8, "fmi3SetInt8", f.set_int8),
            ElementType::UInt8 => narrow!(u8, "fmi3SetUInt8", f.set_uint8),
            ElementType::Int16 => narrow!(i16, "fmi3SetInt16", f.set_int16),
            ElementType::UInt16 => narrow!(u16, "fmi3SetUInt16", f.set_uint16),
            ElementType::Int32 => narrow!(i32, "fmi3SetInt32", f.set_int32),
            ElementType::UInt32 => narrow!(u32, "fmi3SetUInt32", f.set_uint32),
            ElementType::Int64 | ElementType::Enumeration => {
                narrow!(i64, "fmi3SetInt64", f.set_int64)
            }
            ElementType::UInt64 => narrow!(u64, "fmi3SetUInt64", f.set_uint64),
            _ => Err(self.type_error("fmi3SetInt32", e, "Integer")),
        }
    }

    fn booleans(&mut self, e: &Element) -> Result<Vec<Fmi3Boolean>, SlaveError> {
        let f = *self.library.functions();
        match e.ty {
            ElementType::Boolean => self.raw_get("fmi3GetBoolean", f.get_boolean, e),
            _ => Err(self.type_error("fmi3GetBoolean", e, "Boolean")),
        }
    }

    /// The whole String or Binary variable of `e`, as text (Binary in hexadecimal).
    fn texts(&mut self, e: &Element) -> Result<Vec<String>, SlaveError> {
        let f = *self.library.functions();
        let vr = [e.vr];
        let missing = |call: &'static str| {
            self.error(call, "not exported", format!("the binary has no {call}"))
        };
        let mut texts = vec![String::new(); e.count];
        match e.ty {
            ElementType::String => {
                const CALL: &str = "fmi3GetString";
                let get = f.get_string.ok_or_else(|| missing(CALL))?;
                let mut raw: Vec<Fmi3String> = vec![std::ptr::null(); e.count];
                // SAFETY: one value reference, `count` values, as the layout declares it.
                self.call(CALL, |_, i| unsafe {
                    get(i, vr.as_ptr(), 1, raw.as_mut_ptr(), raw.len())
                })?;
                // SAFETY: the FMU's strings, copied before its next call.
                unsafe { super::copy_strings(&raw, &mut texts) }.map_err(|i| {
                    self.error(
                        CALL,
                        "a NULL string",
                        format!("`{}` entry {}", e.name, i + 1),
                    )
                })?;
            }
            ElementType::Binary => {
                const CALL: &str = "fmi3GetBinary";
                // A size beyond this is taken for garbage rather than read: the master
                // cannot check the memory behind the pointer, only refuse to walk far.
                const MAX_BINARY: usize = 1 << 24;
                let get = f.get_binary.ok_or_else(|| missing(CALL))?;
                let mut sizes = vec![0usize; e.count];
                let mut raw: Vec<Fmi3Binary> = vec![std::ptr::null(); e.count];
                // SAFETY: one value reference; `count` sizes and pointers.
                self.call(CALL, |_, i| unsafe {
                    get(
                        i,
                        vr.as_ptr(),
                        1,
                        sizes.as_mut_ptr(),
                        raw.as_mut_ptr(),
                        raw.len(),
                    )
                })?;
                for (k, ((text, &size), &pointer)) in
                    texts.iter_mut().zip(&sizes).zip(&raw).enumerate()
                {
                    if size > MAX_BINARY || (pointer.is_null() && size > 0) {
                        return Err(self.error(
                            CALL,
                            "an invalid value",
                            format!(
                                "`{}` entry {}: {size} bytes at {}",
                                e.name,
                                k + 1,
                                if pointer.is_null() {
                                    "NULL"
                                } else {
                                    "a pointer"
                                }
                            ),
                        ));
                    }
                    let bytes = if size == 0 {
                        &[][..]
                    } else {
                        // SAFETY: `size` bytes from the FMU, copied before its next call.
                        unsafe { std::slice::from_raw_parts(pointer, size) }
                    };
                    super::write_hex(bytes, text);
                }
            }
            _ => return Err(self.type_error("fmi3GetString", e, "String")),
        }
        Ok(texts)
    }

    /// Sets the whole String or Binary variable of `e` from text (Binary from hexadecimal).
    fn set_texts(&mut self, e: &Element, texts: &[String]) -> Result<(), SlaveError> {
        let f = *self.library.functions();
        let vr = [e.vr];
        let missing = |call: &'static str| {
            self.error(call, "not exported", format!("the binary has no {call}"))
        };
        match e.ty {
            ElementType::String => {
                const CALL: &str = "fmi3SetString";
                let set = f.set_string.ok_or_else(|| missing(CALL))?;
                let owned = texts
                    .iter()
                    .map(|t| CString::new(t.as_str()))
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(|_| {
                        self.error(
                            CALL,
                            "an invalid argument",
                            format!("`{}` contains NUL", e.name),
                        )
                    })?;
                let pointers: Vec<Fmi3String> = owned.iter().map(|s| s.as_ptr()).collect();
                // SAFETY: one value reference and all of its values, live for the call.
                self.call(CALL, |_, i| unsafe {
                    set(i, vr.as_ptr(), 1, pointers.as_ptr(), pointers.len())
                })
            }
            ElementType::Binary => {
                const CALL: &str = "fmi3SetBinary";
                let set = f.set_binary.ok_or_else(|| missing(CALL))?;
                let bytes = texts
                    .iter()
                    .map(|t| {
                        super::parse_hex(t).ok_or_else(|| {
                            self.error(
                                CALL,
                                "an invalid argument",
                                format!("`{}`: `{t}` is not hexadecimal bytes", e.name),
                            )
                        })
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                let sizes: Vec<usize> = bytes.iter().map(Vec::len).collect();
                let pointers: Vec<Fmi3Binary> = bytes.iter().map(|b| b.as_ptr()).collect();
                // SAFETY: one value reference; `count` sizes and pointers to that many
                // bytes, live for the call.
                self.call(CALL, |_, i| unsafe {
                    set(
                        i,
                        vr.as_ptr(),
                        1,
                        sizes.as_ptr(),
                        pointers.as_ptr(),
                        pointers.len(),
                    )
                })
            }
            _ => Err(self.type_error("fmi3SetString", e, "String")),
        }
    }

    fn type_error(&self, call: &'static str, e: &Element, carrier: &str) -> SlaveError {
        self.error(
            call,
            "a type mismatch",
            format!("`{}` is {:?}, not carried as {carrier}", e.name, e.ty),
        )
    }
}

impl Drop for Fmi3Instance {
    fn drop(&mut self) {
        if self.library.is_fatal() {
            return;
        }
        if let (Some(state), Some(free)) =
            (self.saved.take(), self.library.functions().free_fmu_state)
        {
            let mut pointer = state.as_ptr();
            // SAFETY: a state this instance made, freed once; a failure only leaks it.
            unsafe { free(self.instance.as_ptr(), &mut pointer) };
        }
        // SAFETY: the instance is live and freed exactly here, once.
        unsafe { (self.library.functions().free_instance)(self.instance.as_ptr()) };
    }
}

impl Slave for Fmi3Instance {
    fn name(&self) -> &str {
        &self.name
    }

    fn fmi_version(&self) -> FmiVersion {
        FmiVersion::Fmi3
    }

    /// FMI 3.0 has no fmi3SetupExperiment: the values go to fmi3EnterInitializationMode.
    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), SlaveError> {
        self.experiment = (tolerance, start_time, stop_time);
        Ok(())
    }

    fn enter_initialization_mode(&mut self) -> Result<(), SlaveError> {
        let (tolerance, start, stop) = self.experiment;
        // SAFETY: plain values only.
        self.call("fmi3EnterInitializationMode", |f, i| unsafe {
            (f.enter_initialization_mode)(
                i,
                u8::from(tolerance.is_some()),
                tolerance.unwrap_or(0.0),
                start,
                u8::from(stop.is_some()),
                stop.unwrap_or(0.0),
            )
        })
    }

    fn exit_initialization_mode(&mut self) -> Result<(), SlaveError> {
        // SAFETY: the instance is live.
        self.call("fmi3ExitInitializationMode", |f, i| unsafe {
            (f.exit_initialization_mode)(i)
        })
    }

    fn set_real(&mut self, ids: &[u32], values: &[f64]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi3SetFloat64";
        self.check_lengths(CALL, ids.len(), values.len())?;
        if self.scalars_of(ids, ElementType::Float64) {
            let vrs = std::mem::take(&mut self.vrs);
            // SAFETY: both buffers hold `ids.len()` elements.
            let result = self.call(CALL, |f, i| unsafe {
                (f.set_float64)(i, vrs.as_ptr(), vrs.len(), values.as_ptr(), values.len())
            });
            self.vrs = vrs;
            return result;
        }
        for (id, value) in ids.iter().zip(values) {
            let e = self.element(CALL, *id)?;
            let mut all = if e.count == 1 {
                vec![0.0]
            } else {
                self.floats(&e)?
            };
            all[e.index] = *value;
            self.set_floats(&e, &all)?;
        }
        Ok(())
    }

    fn get_real(&mut self, ids: &[u32], values: &mut [f64]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi3GetFloat64";
        self.check_lengths(CALL, ids.len(), values.len())?;
        if self.scalars_of(ids, ElementType::Float64) {
            let vrs = std::mem::take(&mut self.vrs);
            // SAFETY: both buffers hold `ids.len()` elements.
            let result = self.call(CALL, |f, i| unsafe {
                (f.get_float64)(
                    i,
                    vrs.as_ptr(),
                    vrs.len(),
                    values.as_mut_ptr(),
                    values.len(),
                )
            });
            self.vrs = vrs;
            return result;
        }
        for (id, value) in ids.iter().zip(values.iter_mut()) {
            let e = self.element(CALL, *id)?;
            *value = self.floats(&e)?[e.index];
        }
        Ok(())
    }

    fn set_integer(&mut self, ids: &[u32], values: &[i32]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi3SetInt32";
        self.check_lengths(CALL, ids.len(), values.len())?;
        for (id, value) in ids.iter().zip(values) {
            let e = self.element(CALL, *id)?;
            let mut all = if e.count == 1 {
                vec![0]
            } else {
                self.integers(&e)?
            };
            all[e.index] = i128::from(*value);
            self.set_integers(&e, &all)?;
        }
        Ok(())
    }

    fn get_integer(&mut self, ids: &[u32], values: &mut [i32]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi3GetInt32";
        self.check_lengths(CALL, ids.len(), values.len())?;
        for (id, value) in ids.iter().zip(values.iter_mut()) {
            let e = self.element(CALL, *id)?;
            let wide = self.integers(&e)?[e.index];
            *value = i32::try_from(wide).map_err(|_| {
                self.error(
                    CALL,
                    "a value out of range",
                    format!(
                        "`{}` is {wide}, outside the 32-bit integers cosim carries",
                        e.name
                    ),
                )
            })?;
        }
        Ok(())
    }

    fn set_integer64(&mut self, ids: &[u32], values: &[i128]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi3SetInt64";
        self.check_lengths(CALL, ids.len(), values.len())?;
        for (id, value) in ids.iter().zip(values) {
            let e = self.element(CALL, *id)?;
            let mut all = if e.count == 1 {
                vec![0]
            } else {
                self.integers(&e)?
            };
            all[e.index] = *value;
            self.set_integers(&e, &all)?;
        }
        Ok(())
    }

    fn get_integer64(&mut self, ids: &[u32], values: &mut [i128]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi3GetInt64";
        self.check_lengths(CALL, ids.len(), values.len())?;
        for (id, value) in ids.iter().zip(values.iter_mut()) {
            let e = self.element(CALL, *id)?;
            *value = self.integers(&e)?[e.index];
        }
        Ok(())
    }

    fn set_boolean(&mut self, ids: &[u32], values: &[bool]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi3SetBoolean";
        self.check_lengths(CALL, ids.len(), values.len())?;
        let set = self.library.functions().set_boolean;
        for (id, value) in ids.iter().zip(values) {
            let e = self.element(CALL, *id)?;
            let mut all = if e.count == 1 {
                vec![FMI3_FALSE]
            } else {
                self.booleans(&e)?
            };
            all[e.index] = u8::from(*value);
            if e.ty != ElementType::Boolean {
                return Err(self.type_error(CALL, &e, "Boolean"));
            }
            self.raw_set(CALL, set, &e, &all)?;
        }
        Ok(())
    }

    fn get_boolean(&mut self, ids: &[u32], values: &mut [bool]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi3GetBoolean";
        self.check_lengths(CALL, ids.len(), values.len())?;
        for (id, value) in ids.iter().zip(values.iter_mut()) {
            let e = self.element(CALL, *id)?;
            *value = self.booleans(&e)?[e.index] != FMI3_FALSE;
        }
        Ok(())
    }

    fn set_text(&mut self, ids: &[u32], values: &[String]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi3SetString";
        self.check_lengths(CALL, ids.len(), values.len())?;
        for (id, value) in ids.iter().zip(values) {
            let e = self.element(CALL, *id)?;
            let mut all = if e.count == 1 {
                vec![String::new()]
            } else {
                self.texts(&e)?
            };
            all[e.index].clone_from(value);
            self.set_texts(&e, &all)?;
        }
        Ok(())
    }

    fn get_text(&mut self, ids: &[u32], values: &mut [String]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi3GetString";
        self.check_lengths(CALL, ids.len(), values.len())?;
        for (id, value) in ids.iter().zip(values.iter_mut()) {
            let e = self.element(CALL, *id)?;
            let mut all = self.texts(&e)?;
            std::mem::swap(value, &mut all[e.index]);
        }
        Ok(())
    }

    /// `fmi3DoStep`. The FMU ends the simulation normally by setting `terminateSimulation`
    /// (with `fmi3OK`, or with `fmi3Discard`, as a step it could not complete);
    /// `lastSuccessfulTime` says when. An early return was not allowed at instantiation, so
    /// one is an error, as is a discard without termination.
    fn do_step(&mut self, current_time: f64, step_size: f64) -> Result<StepOutcome, SlaveError> {
        const CALL: &str = "fmi3DoStep";
        self.live(CALL)?;
        let do_step = self.library.functions().do_step.ok_or_else(|| {
            self.error(CALL, "not exported", "the binary has no fmi3DoStep".into())
        })?;
        let mut event_needed = FMI3_FALSE;
        let mut terminate = FMI3_FALSE;
        let mut early = FMI3_FALSE;
        let mut last = f64::NAN;
        let before = self.sink.count();
        // SAFETY: plain values and four out-pointers to locals.
        let status = unsafe {
            do_step(
                self.instance.as_ptr(),
                current_time,
                step_size,
                // noSetFMUStatePriorToCurrentPoint: not once a state is saved, since the
                // master may go back to it from a later point (a rejected pair of steps).
                u8::from(self.saved.is_none()),
                &mut event_needed,
                &mut terminate,
                &mut early,
                &mut last,
            )
        };
        let terminated = || StepOutcome::Terminated {
            time: Some(last).filter(|t| t.is_finite()),
        };
        match status {
            FMI3_OK | FMI3_WARNING => {
                self.check(CALL, status, before)?;
                if terminate != FMI3_FALSE {
                    Ok(terminated())
                } else if early != FMI3_FALSE {
                    Err(self.error(
                        CALL,
                        "an early return",
                        format!(
                            "at t = {last} although early return was not allowed \
                             (earlyReturnAllowed = false)"
                        ),
                    ))
                } else {
                    Ok(StepOutcome::Complete)
                }
            }
            FMI3_DISCARD if terminate != FMI3_FALSE => Ok(terminated()),
            _ => self
                .check(CALL, status, before)
                .map(|()| StepOutcome::Complete),
        }
    }

    fn terminate(&mut self) -> Result<(), SlaveError> {
        // SAFETY: the instance is live.
        self.call("fmi3Terminate", |f, i| unsafe { (f.terminate)(i) })
    }

    /// `fmi3Reset`, after freeing the state [`Slave::save_state`] kept, and forgetting the
    /// experiment: a reset instance is as if new.
    fn reset(&mut self) -> Result<(), SlaveError> {
        const CALL: &str = "fmi3Reset";
        let reset = self.library.functions().reset.ok_or_else(|| {
            self.error(CALL, "not exported", "the binary has no fmi3Reset".into())
        })?;
        // Without fmi3FreeFMUState the state is leaked, as on drop.
        if let (Some(state), Some(free)) =
            (self.saved.take(), self.library.functions().free_fmu_state)
        {
            let mut pointer = state.as_ptr();
            // SAFETY: a state this instance made, freed once (it was taken out of `saved`).
            self.call("fmi3FreeFMUState", |_, i| unsafe { free(i, &mut pointer) })?;
        }
        self.experiment = (None, 0.0, None);
        // SAFETY: the instance is live.
        self.call(CALL, |_, i| unsafe { reset(i) })
    }

    fn can_save_state(&self) -> bool {
        let functions = self.library.functions();
        let declared = if self.model_exchange {
            self.layout
                .view
                .model_exchange()
                .is_some_and(|me| me.can_get_and_set_fmu_state)
        } else {
            self.layout
                .view
                .co_simulation()
                .is_some_and(|cs| cs.can_get_and_set_fmu_state)
        };
        declared && functions.get_fmu_state.is_some() && functions.set_fmu_state.is_some()
    }

    /// `fmi3GetFMUState`, into the state saved before when there is one (the standard lets
    /// the FMU overwrite it).
    fn save_state(&mut self) -> Result<(), SlaveError> {
        const CALL: &str = "fmi3GetFMUState";
        let get = self.library.functions().get_fmu_state.ok_or_else(|| {
            self.error(
                CALL,
                "not exported",
                "the binary has no fmi3GetFMUState".into(),
            )
        })?;
        let mut pointer = self.saved.map_or(std::ptr::null_mut(), NonNull::as_ptr);
        // SAFETY: NULL or a state this instance made and has not freed; the FMU writes the
        // state's pointer back.
        let result = self.call(CALL, |_, i| unsafe { get(i, &mut pointer) });
        match (result, NonNull::new(pointer)) {
            (Ok(()), Some(state)) => {
                self.saved = Some(state);
                Ok(())
            }
            (Ok(()), None) => {
                self.saved = None;
                Err(self.error(CALL, "a NULL FMU state", "returned with fmi3OK".into()))
            }
            (Err(e), state) => {
                self.saved = state;
                Err(e)
            }
        }
    }

    fn restore_state(&mut self) -> Result<(), SlaveError> {
        const CALL: &str = "fmi3SetFMUState";
        let set = self.library.functions().set_fmu_state.ok_or_else(|| {
            self.error(
                CALL,
                "not exported",
                "the binary has no fmi3SetFMUState".into(),
            )
        })?;
        let Some(state) = self.saved else {
            return Err(self.error(
                CALL,
                "no state saved",
                "restore_state before any save_state".into(),
            ));
        };
        // SAFETY: a state this instance made and has not freed.
        self.call(CALL, |_, i| unsafe { set(i, state.as_ptr()) })
    }
}
