//! A small FMI 3.0 host for the tests: unpacks a packaged FMI 3.0 FMU, loads its binary with
//! libloading, resolves every `fmi3*` function and drives instances through the C API, with a
//! logger that keeps every message. It shares nothing with the export layer but the ABI
//! declarations (types and signatures), so a misbehaving layer shows as a failed call here.

use std::ffi::{c_char, c_void, CStr, CString};
use std::path::Path;
use std::ptr;
use std::sync::{Arc, Mutex};

use fmi3::abi::*;
use model_description::fmi3::ModelDescription3;

use crate::fmu_path;

/// Every function of the FMI 3.0 API the tests call, resolved from the library.
#[derive(Clone, Copy)]
pub struct Functions {
    pub get_version: Fmi3GetVersionFn,
    pub set_debug_logging: Fmi3SetDebugLoggingFn,
    pub instantiate_model_exchange: Fmi3InstantiateModelExchangeFn,
    pub instantiate_co_simulation: Fmi3InstantiateCoSimulationFn,
    pub instantiate_scheduled_execution: Fmi3InstantiateScheduledExecutionFn,
    pub free_instance: Fmi3FreeInstanceFn,
    pub enter_initialization_mode: Fmi3EnterInitializationModeFn,
    pub exit_initialization_mode: Fmi3InstanceFn,
    pub enter_event_mode: Fmi3InstanceFn,
    pub terminate: Fmi3InstanceFn,
    pub reset: Fmi3InstanceFn,
    pub get_float64: Fmi3GetFn<f64>,
    pub set_float64: Fmi3SetFn<f64>,
    pub get_float32: Fmi3GetFn<f32>,
    pub get_int32: Fmi3GetFn<i32>,
    pub set_int32: Fmi3SetFn<i32>,
    pub get_int64: Fmi3GetFn<i64>,
    pub get_boolean: Fmi3GetFn<Fmi3Boolean>,
    pub set_boolean: Fmi3SetFn<Fmi3Boolean>,
    pub get_string: Fmi3GetFn<Fmi3String>,
    pub get_binary: Fmi3GetBinaryFn,
    pub get_clock: Fmi3GetClockFn,
    pub get_fmu_state: Fmi3GetFmuStateFn,
    pub set_fmu_state: Fmi3SetFmuStateFn,
    pub free_fmu_state: Fmi3FreeFmuStateFn,
    pub serialized_fmu_state_size: Fmi3SerializedFmuStateSizeFn,
    pub serialize_fmu_state: Fmi3SerializeFmuStateFn,
    pub deserialize_fmu_state: Fmi3DeserializeFmuStateFn,
    pub get_directional_derivative: Fmi3GetDerivativeFn,
    pub enter_configuration_mode: Fmi3InstanceFn,
    pub update_discrete_states: Fmi3UpdateDiscreteStatesFn,
    pub set_time: Fmi3SetTimeFn,
    pub get_number_of_continuous_states: Fmi3GetCountFn,
    pub enter_step_mode: Fmi3InstanceFn,
    pub get_output_derivatives: Fmi3GetOutputDerivativesFn,
    pub do_step: Fmi3DoStepFn,
    pub activate_model_partition: Fmi3ActivateModelPartitionFn,
}

pub struct Library {
    // Kept alive for as long as any function pointer of it is.
    _library: libloading::Library,
    pub f: Functions,
}

impl Library {
    /// Loads `path` and resolves every function `fmi3Functions.h` declares, failing (with the
    /// name) if one is missing.
    pub fn load(path: &Path) -> Library {
        // SAFETY: loading one of our own FMU binaries, which has no load-time side effects.
        let library = unsafe { libloading::Library::new(path) }
            .unwrap_or_else(|e| panic!("cannot load {}: {e}", path.display()));
        for name in fmi3::abi::all_functions() {
            // SAFETY: only the symbol's presence is checked here.
            unsafe { library.get::<*const c_void>(name.as_bytes()) }
                .unwrap_or_else(|e| panic!("{} lacks {name}: {e}", path.display()));
        }
        macro_rules! get {
            ($name:literal) => {
                // SAFETY: the symbol has the standard's signature, which the field's type
                // declares.
                *unsafe { library.get($name.as_bytes()) }
                    .unwrap_or_else(|e| panic!("{} lacks {}: {e}", path.display(), $name))
            };
        }
        let f = Functions {
            get_version: get!("fmi3GetVersion"),
            set_debug_logging: get!("fmi3SetDebugLogging"),
            instantiate_model_exchange: get!("fmi3InstantiateModelExchange"),
            instantiate_co_simulation: get!("fmi3InstantiateCoSimulation"),
            instantiate_scheduled_execution: get!("fmi3InstantiateScheduledExecution"),
            free_instance: get!("fmi3FreeInstance"),
            enter_initialization_mode: get!("fmi3EnterInitializationMode"),
            exit_initialization_mode: get!("fmi3ExitInitializationMode"),
            enter_event_mode: get!("fmi3EnterEventMode"),
            terminate: get!("fmi3Terminate"),
            reset: get!("fmi3Reset"),
            get_float64: get!("fmi3GetFloat64"),
            set_float64: get!("fmi3SetFloat64"),
            get_float32: get!("fmi3GetFloat32"),
            get_int32: get!("fmi3GetInt32"),
            set_int32: get!("fmi3SetInt32"),
            get_int64: get!("fmi3GetInt64"),
            get_boolean: get!("fmi3GetBoolean"),
            set_boolean: get!("fmi3SetBoolean"),
            get_string: get!("fmi3GetString"),
            get_binary: get!("fmi3GetBinary"),
            get_clock: get!("fmi3GetClock"),
            get_fmu_state: get!("fmi3GetFMUState"),
            set_fmu_state: get!("fmi3SetFMUState"),
            free_fmu_state: get!("fmi3FreeFMUState"),
            serialized_fmu_state_size: get!("fmi3SerializedFMUStateSize"),
            serialize_fmu_state: get!("fmi3SerializeFMUState"),
            deserialize_fmu_state: get!("fmi3DeserializeFMUState"),
            get_directional_derivative: get!("fmi3GetDirectionalDerivative"),
            enter_configuration_mode: get!("fmi3EnterConfigurationMode"),
            update_discrete_states: get!("fmi3UpdateDiscreteStates"),
            set_time: get!("fmi3SetTime"),
            get_number_of_continuous_states: get!("fmi3GetNumberOfContinuousStates"),
            enter_step_mode: get!("fmi3EnterStepMode"),
            get_output_derivatives: get!("fmi3GetOutputDerivatives"),
            do_step: get!("fmi3DoStep"),
            activate_model_partition: get!("fmi3ActivateModelPartition"),
        };
        Library {
            _library: library,
            f,
        }
    }
}

/// An unpacked FMI 3.0 FMU: its description and its loaded binary.
pub struct Fmu {
    _dir: tempfile::TempDir,
    pub md: ModelDescription3,
    pub library: Arc<Library>,
    pub binary: std::path::PathBuf,
}

impl Fmu {
    /// Loads `target/fmu/<relative>`, failing loudly (never skipping) when it has not been
    /// built.
    pub fn load(relative: &str) -> Fmu {
        let path = fmu_path(relative);
        assert!(
            path.exists(),
            "{} is missing: run `cargo xtask fmus` first (cargo xtask test does)",
            path.display()
        );
        let dir = tempfile::tempdir().unwrap();
        let file = std::fs::File::open(&path).unwrap();
        zip::ZipArchive::new(file)
            .unwrap()
            .extract(dir.path())
            .unwrap();
        let xml = std::fs::read_to_string(dir.path().join("modelDescription.xml")).unwrap();
        let md =
            ModelDescription3::from_xml(&xml).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let identifier = md.co_simulation.as_ref().unwrap().model_identifier.clone();
        let binary = dir
            .path()
            .join("binaries/x86_64-linux")
            .join(format!("{identifier}.so"));
        let library = Arc::new(Library::load(&binary));
        Fmu {
            _dir: dir,
            md,
            library,
            binary,
        }
    }

    pub fn vr(&self, name: &str) -> u32 {
        self.md
            .variable_by_name(name)
            .unwrap_or_else(|| panic!("no variable {name}"))
            .value_reference()
            .unwrap()
    }

    pub fn f(&self) -> Functions {
        self.library.f
    }

    /// An instance that logs its statuses but not its calls: `loggingOn = fmi3True` (with
    /// `fmi3False` an FMI 3.0 FMU must not log at all, errors included), then `logCalls`
    /// switched off.
    pub fn instantiate(&self, name: &str) -> Instance {
        let inst = self
            .instantiate_logging(name, &self.md.instantiation_token, false, true)
            .unwrap_or_else(|log| panic!("cannot instantiate {name}: {log:?}"));
        inst.set_debug_logging(false, &["logCalls"])
            .unwrap_or_else(|e| panic!("{e}"));
        inst
    }

    /// `fmi3InstantiateCoSimulation`, or the messages logged when it returned NULL.
    pub fn instantiate_with(
        &self,
        name: &str,
        token: &str,
        event_mode_used: bool,
    ) -> Result<Instance, Vec<Message>> {
        self.instantiate_logging(name, token, event_mode_used, false)
    }

    /// As [`Fmu::instantiate_with`], with `loggingOn` chosen.
    pub fn instantiate_logging(
        &self,
        name: &str,
        token: &str,
        event_mode_used: bool,
        logging_on: bool,
    ) -> Result<Instance, Vec<Message>> {
        let log = Arc::new(Log::default());
        let name_c = CString::new(name).unwrap();
        let token_c = CString::new(token).unwrap();
        // SAFETY: every string outlives the call; the environment is the log, kept alive by
        // the instance for as long as the FMU may call back.
        let c = unsafe {
            (self.library.f.instantiate_co_simulation)(
                name_c.as_ptr(),
                token_c.as_ptr(),
                ptr::null(),
                FMI3_FALSE,
                u8::from(logging_on),
                u8::from(event_mode_used),
                FMI3_FALSE,
                ptr::null(),
                0,
                Arc::as_ptr(&log).cast_mut().cast(),
                Some(log_message),
                None,
            )
        };
        if c.is_null() {
            return Err(log.messages());
        }
        Ok(Instance {
            library: Arc::clone(&self.library),
            c,
            log,
        })
    }
}

/// One message the FMU logged.
#[derive(Clone, Debug, PartialEq)]
pub struct Message {
    pub status: Fmi3Status,
    pub category: String,
    pub message: String,
}

#[derive(Default)]
pub struct Log {
    messages: Mutex<Vec<Message>>,
}

impl Log {
    pub fn messages(&self) -> Vec<Message> {
        self.messages.lock().unwrap().clone()
    }
    pub fn count(&self) -> usize {
        self.messages.lock().unwrap().len()
    }
    pub fn since(&self, count: usize) -> Vec<Message> {
        self.messages.lock().unwrap()[count..].to_vec()
    }
}

/// # Safety
/// `env` is the `Log` an instance of this host was created with.
pub unsafe extern "C" fn log_message(
    env: Fmi3InstanceEnvironment,
    status: Fmi3Status,
    category: Fmi3String,
    message: Fmi3String,
) {
    let text = |p: *const c_char| {
        if p.is_null() {
            "<NULL>".to_owned()
        } else {
            CStr::from_ptr(p).to_string_lossy().into_owned()
        }
    };
    let log = &*env.cast::<Log>();
    log.messages.lock().unwrap().push(Message {
        status,
        category: text(category),
        message: text(message),
    });
}

/// A failed call: its status and what the FMU logged for it.
#[derive(Debug)]
pub struct Failed {
    pub function: &'static str,
    pub status: Fmi3Status,
    pub logged: Vec<String>,
}

impl std::fmt::Display for Failed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} returned {}: {:?}",
            self.function,
            status_name(self.status).unwrap_or("?"),
            self.logged
        )
    }
}

pub type Result3<T = ()> = Result<T, Failed>;

/// What `fmi3DoStep` returned through its out-arguments.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutcome {
    pub event_handling_needed: Fmi3Boolean,
    pub terminate_simulation: Fmi3Boolean,
    pub early_return: Fmi3Boolean,
    pub last_successful_time: f64,
}

/// A live instance; freed on drop.
pub struct Instance {
    library: Arc<Library>,
    pub c: Fmi3Instance,
    pub log: Arc<Log>,
}

impl Drop for Instance {
    fn drop(&mut self) {
        // SAFETY: `c` is the instance this host created and has not freed.
        unsafe { (self.library.f.free_instance)(self.c) }
    }
}

/// An FMU state of an instance; must be freed through the instance.
pub struct State(pub Fmi3FmuState);

impl Instance {
    pub fn f(&self) -> Functions {
        self.library.f
    }

    fn check(&self, function: &'static str, before: usize, status: Fmi3Status) -> Result3 {
        if status == FMI3_OK {
            Ok(())
        } else {
            Err(Failed {
                function,
                status,
                logged: self
                    .log
                    .since(before)
                    .into_iter()
                    .map(|m| m.message)
                    .collect(),
            })
        }
    }

    /// Runs one raw call and checks its status, with the messages it logged.
    pub fn raw(
        &self,
        function: &'static str,
        call: impl FnOnce(Fmi3Instance) -> Fmi3Status,
    ) -> Result3 {
        let before = self.log.count();
        let status = call(self.c);
        self.check(function, before, status)
    }

    pub fn set_debug_logging(&self, on: bool, categories: &[&str]) -> Result3 {
        let names: Vec<CString> = categories
            .iter()
            .map(|c| CString::new(*c).unwrap())
            .collect();
        let pointers: Vec<Fmi3String> = names.iter().map(|c| c.as_ptr()).collect();
        let list = if pointers.is_empty() {
            ptr::null()
        } else {
            pointers.as_ptr()
        };
        self.raw("fmi3SetDebugLogging", |c| unsafe {
            (self.f().set_debug_logging)(c, u8::from(on), pointers.len(), list)
        })
    }

    pub fn enter_initialization_mode(&self, start: f64, stop: Option<f64>) -> Result3 {
        self.raw("fmi3EnterInitializationMode", |c| unsafe {
            (self.f().enter_initialization_mode)(
                c,
                FMI3_FALSE,
                0.0,
                start,
                u8::from(stop.is_some()),
                stop.unwrap_or(0.0),
            )
        })
    }

    pub fn exit_initialization_mode(&self) -> Result3 {
        self.raw("fmi3ExitInitializationMode", |c| unsafe {
            (self.f().exit_initialization_mode)(c)
        })
    }

    pub fn terminate(&self) -> Result3 {
        self.raw("fmi3Terminate", |c| unsafe { (self.f().terminate)(c) })
    }

    pub fn reset(&self) -> Result3 {
        self.raw("fmi3Reset", |c| unsafe { (self.f().reset)(c) })
    }

    pub fn set_f64(&self, vrs: &[u32], values: &[f64]) -> Result3 {
        self.raw("fmi3SetFloat64", |c| unsafe {
            (self.f().set_float64)(c, vrs.as_ptr(), vrs.len(), values.as_ptr(), values.len())
        })
    }

    pub fn get_f64(&self, vrs: &[u32]) -> Result3<Vec<f64>> {
        let mut out = vec![0.0; vrs.len()];
        self.raw("fmi3GetFloat64", |c| unsafe {
            (self.f().get_float64)(c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr(), out.len())
        })?;
        Ok(out)
    }

    pub fn set_i32(&self, vrs: &[u32], values: &[i32]) -> Result3 {
        self.raw("fmi3SetInt32", |c| unsafe {
            (self.f().set_int32)(c, vrs.as_ptr(), vrs.len(), values.as_ptr(), values.len())
        })
    }

    pub fn get_i32(&self, vrs: &[u32]) -> Result3<Vec<i32>> {
        let mut out = vec![0; vrs.len()];
        self.raw("fmi3GetInt32", |c| unsafe {
            (self.f().get_int32)(c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr(), out.len())
        })?;
        Ok(out)
    }

    pub fn get_bool(&self, vrs: &[u32]) -> Result3<Vec<bool>> {
        let mut out = vec![FMI3_FALSE; vrs.len()];
        self.raw("fmi3GetBoolean", |c| unsafe {
            (self.f().get_boolean)(c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr(), out.len())
        })?;
        Ok(out.into_iter().map(|b| b != FMI3_FALSE).collect())
    }

    pub fn do_step(&self, t: f64, h: f64) -> Result3<StepOutcome> {
        let mut o = StepOutcome {
            event_handling_needed: 7,
            terminate_simulation: 7,
            early_return: 7,
            last_successful_time: f64::NAN,
        };
        self.raw("fmi3DoStep", |c| unsafe {
            (self.f().do_step)(
                c,
                t,
                h,
                FMI3_TRUE,
                &mut o.event_handling_needed,
                &mut o.terminate_simulation,
                &mut o.early_return,
                &mut o.last_successful_time,
            )
        })?;
        Ok(o)
    }

    pub fn get_state(&self) -> Result3<State> {
        let mut s: Fmi3FmuState = ptr::null_mut();
        self.raw("fmi3GetFMUState", |c| unsafe {
            (self.f().get_fmu_state)(c, &mut s)
        })?;
        Ok(State(s))
    }

    pub fn set_state(&self, s: &State) -> Result3 {
        self.raw("fmi3SetFMUState", |c| unsafe {
            (self.f().set_fmu_state)(c, s.0)
        })
    }

    pub fn free_state(&self, mut s: State) -> Result3 {
        self.raw("fmi3FreeFMUState", |c| unsafe {
            (self.f().free_fmu_state)(c, &mut s.0)
        })?;
        assert!(s.0.is_null(), "fmi3FreeFMUState must set the state to NULL");
        Ok(())
    }

    pub fn serialize(&self, s: &State) -> Result3<Vec<u8>> {
        let mut size = 0usize;
        self.raw("fmi3SerializedFMUStateSize", |c| unsafe {
            (self.f().serialized_fmu_state_size)(c, s.0, &mut size)
        })?;
        let mut bytes = vec![0u8; size];
        self.raw("fmi3SerializeFMUState", |c| unsafe {
            (self.f().serialize_fmu_state)(c, s.0, bytes.as_mut_ptr(), bytes.len())
        })?;
        Ok(bytes)
    }

    pub fn deserialize(&self, bytes: &[u8]) -> Result3<State> {
        let mut s: Fmi3FmuState = ptr::null_mut();
        self.raw("fmi3DeserializeFMUState", |c| unsafe {
            (self.f().deserialize_fmu_state)(c, bytes.as_ptr(), bytes.len(), &mut s)
        })?;
        Ok(State(s))
    }
}

/// A run of one FMU with constant inputs, as for FMI 2.0 ([`crate::Scenario`]), by name.
pub fn initialize(fmu: &Fmu, inst: &Instance, s: &crate::Scenario) -> Result3 {
    for &(name, value) in s.parameters {
        inst.set_f64(&[fmu.vr(name)], &[value])?;
    }
    inst.enter_initialization_mode(0.0, None)?;
    inst.exit_initialization_mode()?;
    for &(name, value) in s.inputs {
        inst.set_f64(&[fmu.vr(name)], &[value])?;
    }
    Ok(())
}

/// Takes `steps` steps from `start_step` (t_k = k h), recording the outputs after each as
/// bit patterns, and checking every step's out-arguments.
pub fn advance(
    fmu: &Fmu,
    inst: &Instance,
    s: &crate::Scenario,
    start_step: usize,
    steps: usize,
) -> Result3<Vec<Vec<u64>>> {
    let outputs: Vec<u32> = s.outputs.iter().map(|n| fmu.vr(n)).collect();
    let mut rows = Vec::with_capacity(steps);
    for k in start_step..start_step + steps {
        let t = k as f64 * s.step;
        let o = inst.do_step(t, s.step)?;
        assert_eq!(
            o,
            StepOutcome {
                event_handling_needed: FMI3_FALSE,
                terminate_simulation: FMI3_FALSE,
                early_return: FMI3_FALSE,
                last_successful_time: t + s.step,
            },
            "out-arguments of fmi3DoStep({t}, {})",
            s.step
        );
        let values = inst.get_f64(&outputs)?;
        rows.push(values.iter().map(|v| v.to_bits()).collect());
    }
    Ok(rows)
}

pub fn run(fmu: &Fmu, inst: &Instance, s: &crate::Scenario) -> Result3<Vec<Vec<u64>>> {
    initialize(fmu, inst, s)?;
    advance(fmu, inst, s, 0, s.steps)
}
