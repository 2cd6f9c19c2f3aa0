//! A small Model Exchange host for the tests, one for both FMI versions: unpacks a packaged
//! FMU, loads its binary and calls the Model Exchange API (and the lifecycle around it)
//! through raw C function pointers, with a logger that keeps every message. It shares
//! nothing with the export layer but the ABI types, so a misbehaving layer shows as a failed
//! call here. The calls return the raw status, so that a test can expect refusals.
//!
//! Some calls take raw pointers (arrays, FMU states) and hand them to the FMU unchecked: the
//! FMU's checks of them are what the tests probe, so these functions are not `unsafe` for
//! their caller, whose pointers the FMU must survive.
#![allow(clippy::not_unsafe_ptr_arg_deref)]

use std::ffi::{c_char, c_int, c_void, CString};
use std::path::PathBuf;
use std::ptr;
use std::sync::Arc;

use fmi2::abi::{Fmi2CallbackFunctions, Fmi2EventInfo, FMI2_CO_SIMULATION, FMI2_MODEL_EXCHANGE};
use master::importer::LogSink;

use crate::call_fuzz::fmi2::{calloc, cosim_fmi2_logger, free};
use crate::fmi3_host;
use crate::packaged;

/// Which FMI version's API an [`MeFmu`] is driven through.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Api {
    Fmi2,
    Fmi3,
}

impl Api {
    /// The package of one of our FMUs for this version, named as its FMI 2.0 package.
    pub fn package(self, name: &str) -> String {
        match self {
            Api::Fmi2 => name.to_owned(),
            Api::Fmi3 => match name.rsplit_once('/') {
                Some((dir, file)) => format!("{dir}/fmi3/{file}"),
                None => format!("fmi3/{name}"),
            },
        }
    }

    /// The standard's name of one of the calls both versions have, in this version.
    pub fn name(self, call: Call) -> &'static str {
        let (two, three) = match call {
            Call::EnterEventMode => ("fmi2EnterEventMode", "fmi3EnterEventMode"),
            Call::UpdateDiscreteStates => ("fmi2NewDiscreteStates", "fmi3UpdateDiscreteStates"),
            Call::EnterContinuousTimeMode => {
                ("fmi2EnterContinuousTimeMode", "fmi3EnterContinuousTimeMode")
            }
            Call::CompletedIntegratorStep => {
                ("fmi2CompletedIntegratorStep", "fmi3CompletedIntegratorStep")
            }
            Call::SetTime => ("fmi2SetTime", "fmi3SetTime"),
            Call::SetContinuousStates => ("fmi2SetContinuousStates", "fmi3SetContinuousStates"),
            Call::GetDerivatives => ("fmi2GetDerivatives", "fmi3GetContinuousStateDerivatives"),
            Call::GetEventIndicators => ("fmi2GetEventIndicators", "fmi3GetEventIndicators"),
            Call::GetContinuousStates => ("fmi2GetContinuousStates", "fmi3GetContinuousStates"),
            Call::GetNominals => (
                "fmi2GetNominalsOfContinuousStates",
                "fmi3GetNominalsOfContinuousStates",
            ),
            Call::ExitInitializationMode => {
                ("fmi2ExitInitializationMode", "fmi3ExitInitializationMode")
            }
            Call::Terminate => ("fmi2Terminate", "fmi3Terminate"),
            Call::DoStep => ("fmi2DoStep", "fmi3DoStep"),
        };
        match self {
            Api::Fmi2 => two,
            Api::Fmi3 => three,
        }
    }
}

/// The calls the state-machine probes make, by what they do.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Call {
    EnterEventMode,
    UpdateDiscreteStates,
    EnterContinuousTimeMode,
    CompletedIntegratorStep,
    SetTime,
    SetContinuousStates,
    GetDerivatives,
    GetEventIndicators,
    GetContinuousStates,
    GetNominals,
    ExitInitializationMode,
    Terminate,
    DoStep,
}

impl Call {
    pub const ALL: [Call; 13] = [
        Call::EnterEventMode,
        Call::UpdateDiscreteStates,
        Call::EnterContinuousTimeMode,
        Call::CompletedIntegratorStep,
        Call::SetTime,
        Call::SetContinuousStates,
        Call::GetDerivatives,
        Call::GetEventIndicators,
        Call::GetContinuousStates,
        Call::GetNominals,
        Call::ExitInitializationMode,
        Call::Terminate,
        Call::DoStep,
    ];
}

/// An unpacked FMU and its loaded binary.
pub struct MeFmu {
    pub api: Api,
    /// The GUID (FMI 2.0) or instantiation token (FMI 3.0) its description gives.
    pub token: String,
    library: libloading::Library,
    _dir: tempfile::TempDir,
}

impl MeFmu {
    /// Loads one of our packaged FMUs (named as its FMI 2.0 package), failing loudly when it
    /// has not been built.
    pub fn load(api: Api, name: &str) -> MeFmu {
        let path = packaged(&api.package(name));
        let dir = tempfile::tempdir().unwrap();
        zip::ZipArchive::new(std::fs::File::open(&path).unwrap())
            .unwrap()
            .extract(dir.path())
            .unwrap();
        let xml = std::fs::read_to_string(dir.path().join("modelDescription.xml")).unwrap();
        let (token, identifier, platform) = match api {
            Api::Fmi2 => {
                let md = model_description::ModelDescription::from_xml(&xml).unwrap();
                let id = md.co_simulation.as_ref().unwrap().model_identifier.clone();
                (md.guid, id, "linux64")
            }
            Api::Fmi3 => {
                let md = model_description::fmi3::ModelDescription3::from_xml(&xml).unwrap();
                let id = md.co_simulation.as_ref().unwrap().model_identifier.clone();
                (md.instantiation_token, id, "x86_64-linux")
            }
        };
        let binary: PathBuf = dir
            .path()
            .join("binaries")
            .join(platform)
            .join(format!("{identifier}.so"));
        // SAFETY: one of our own FMU binaries, which has no load-time side effects.
        let library = unsafe { libloading::Library::new(&binary) }
            .unwrap_or_else(|e| panic!("cannot load {}: {e}", binary.display()));
        MeFmu {
            api,
            token,
            library,
            _dir: dir,
        }
    }

    /// The C function `name`, as type `T` (the caller gives the standard's signature).
    fn sym<T: Copy>(&self, name: &str) -> T {
        // SAFETY: T is the function's signature in the standard's header.
        *unsafe { self.library.get::<T>(name.as_bytes()) }
            .unwrap_or_else(|e| panic!("the binary lacks {name}: {e}"))
    }

    /// A Model Exchange instance (`model_exchange`), or a Co-Simulation one; `None` when the
    /// FMU refused, with what it logged.
    pub fn instantiate(
        &self,
        name: &str,
        model_exchange: bool,
    ) -> Result<MeInstance<'_>, Vec<String>> {
        let name_c = CString::new(name).unwrap();
        let token = CString::new(self.token.clone()).unwrap();
        match self.api {
            Api::Fmi2 => {
                let sink = LogSink::new(name, false);
                let callbacks = Box::new(Fmi2CallbackFunctions {
                    logger: Some(cosim_fmi2_logger),
                    allocate_memory: Some(calloc),
                    free_memory: Some(free),
                    step_finished: None,
                    component_environment: Arc::as_ptr(&sink) as *mut c_void,
                });
                type Instantiate = unsafe extern "C" fn(
                    *const c_char,
                    c_int,
                    *const c_char,
                    *const c_char,
                    *const Fmi2CallbackFunctions,
                    c_int,
                    c_int,
                ) -> *mut c_void;
                let f: Instantiate = self.sym("fmi2Instantiate");
                let kind = if model_exchange {
                    FMI2_MODEL_EXCHANGE
                } else {
                    FMI2_CO_SIMULATION
                };
                // SAFETY: every pointer is valid for the call; the callbacks and the sink
                // live as long as the instance.
                let c = unsafe {
                    f(
                        name_c.as_ptr(),
                        kind,
                        token.as_ptr(),
                        ptr::null(),
                        &*callbacks,
                        0,
                        1,
                    )
                };
                let log = Log::Fmi2(sink, callbacks);
                if c.is_null() {
                    return Err(log.messages());
                }
                let inst = MeInstance { fmu: self, c, log };
                // logCalls off: the messages a test reads are the statuses'.
                type Debug =
                    unsafe extern "C" fn(*mut c_void, c_int, usize, *const *const c_char) -> c_int;
                let debug: Debug = self.sym("fmi2SetDebugLogging");
                let calls = [c"logCalls".as_ptr()];
                // SAFETY: a live instance and one valid string.
                assert_eq!(unsafe { debug(c, 0, 1, calls.as_ptr()) }, 0);
                Ok(inst)
            }
            Api::Fmi3 => {
                let log = Arc::new(fmi3_host::Log::default());
                let env = Arc::as_ptr(&log).cast_mut().cast::<c_void>();
                let c = if model_exchange {
                    let f: fmi3::abi::Fmi3InstantiateModelExchangeFn =
                        self.sym("fmi3InstantiateModelExchange");
                    // SAFETY: every pointer is valid for the call; the log lives as long as
                    // the instance.
                    unsafe {
                        f(
                            name_c.as_ptr(),
                            token.as_ptr(),
                            ptr::null(),
                            0,
                            1,
                            env,
                            Some(fmi3_host::log_message),
                        )
                    }
                } else {
                    let f: fmi3::abi::Fmi3InstantiateCoSimulationFn =
                        self.sym("fmi3InstantiateCoSimulation");
                    // SAFETY: as above.
                    unsafe {
                        f(
                            name_c.as_ptr(),
                            token.as_ptr(),
                            ptr::null(),
                            0,
                            1,
                            0,
                            0,
                            ptr::null(),
                            0,
                            env,
                            Some(fmi3_host::log_message),
                            None,
                        )
                    }
                };
                let log = Log::Fmi3(log);
                if c.is_null() {
                    return Err(log.messages());
                }
                let inst = MeInstance { fmu: self, c, log };
                type Debug =
                    unsafe extern "C" fn(*mut c_void, u8, usize, *const *const c_char) -> c_int;
                let debug: Debug = self.sym("fmi3SetDebugLogging");
                let calls = [c"logCalls".as_ptr()];
                // SAFETY: a live instance and one valid string.
                assert_eq!(unsafe { debug(c, 0, 1, calls.as_ptr()) }, 0);
                Ok(inst)
            }
        }
    }
}

enum Log {
    /// The sink, and the callbacks the FMU may keep a pointer to until it is freed.
    Fmi2(Arc<LogSink>, #[allow(dead_code)] Box<Fmi2CallbackFunctions>),
    Fmi3(Arc<fmi3_host::Log>),
}

impl Log {
    fn messages(&self) -> Vec<String> {
        match self {
            Log::Fmi2(sink, _) => sink.messages().into_iter().map(|m| m.message).collect(),
            Log::Fmi3(log) => log.messages().into_iter().map(|m| m.message).collect(),
        }
    }
}

/// One instance, freed when dropped.
pub struct MeInstance<'a> {
    fmu: &'a MeFmu,
    pub c: *mut c_void,
    log: Log,
}

impl Drop for MeInstance<'_> {
    fn drop(&mut self) {
        let name = match self.fmu.api {
            Api::Fmi2 => "fmi2FreeInstance",
            Api::Fmi3 => "fmi3FreeInstance",
        };
        let f: unsafe extern "C" fn(*mut c_void) = self.fmu.sym(name);
        // SAFETY: the instance is live and freed once.
        unsafe { f(self.c) };
    }
}

type Plain = unsafe extern "C" fn(*mut c_void) -> c_int;
type Vector = unsafe extern "C" fn(*mut c_void, *mut f64, usize) -> c_int;
type ConstVector = unsafe extern "C" fn(*mut c_void, *const f64, usize) -> c_int;

impl MeInstance<'_> {
    pub fn api(&self) -> Api {
        self.fmu.api
    }

    /// Every message logged so far.
    pub fn messages(&self) -> Vec<String> {
        self.log.messages()
    }

    fn plain(&self, name: &str) -> c_int {
        let f: Plain = self.fmu.sym(name);
        // SAFETY: a live instance.
        unsafe { f(self.c) }
    }

    /// Setup (FMI 2.0) and Initialization Mode at `start`.
    pub fn enter_initialization_mode(&self, start: f64) -> c_int {
        match self.api() {
            Api::Fmi2 => {
                type Setup =
                    unsafe extern "C" fn(*mut c_void, c_int, f64, f64, c_int, f64) -> c_int;
                let setup: Setup = self.fmu.sym("fmi2SetupExperiment");
                // SAFETY: a live instance.
                let s = unsafe { setup(self.c, 0, 0.0, start, 0, 0.0) };
                if s != 0 {
                    return s;
                }
                self.plain("fmi2EnterInitializationMode")
            }
            Api::Fmi3 => {
                type Enter = unsafe extern "C" fn(*mut c_void, u8, f64, f64, u8, f64) -> c_int;
                let f: Enter = self.fmu.sym("fmi3EnterInitializationMode");
                // SAFETY: a live instance.
                unsafe { f(self.c, 0, 0.0, start, 0, 0.0) }
            }
        }
    }

    pub fn exit_initialization_mode(&self) -> c_int {
        self.plain(self.api().name(Call::ExitInitializationMode))
    }

    pub fn enter_event_mode(&self) -> c_int {
        self.plain(self.api().name(Call::EnterEventMode))
    }

    pub fn enter_continuous_time_mode(&self) -> c_int {
        self.plain(self.api().name(Call::EnterContinuousTimeMode))
    }

    pub fn terminate(&self) -> c_int {
        self.plain(self.api().name(Call::Terminate))
    }

    pub fn reset(&self) -> c_int {
        self.plain(match self.api() {
            Api::Fmi2 => "fmi2Reset",
            Api::Fmi3 => "fmi3Reset",
        })
    }

    /// `fmi2NewDiscreteStates` / `fmi3UpdateDiscreteStates`, with whether any flag came back
    /// set (the arm never sets one).
    pub fn update_discrete_states(&self) -> (c_int, bool) {
        match self.api() {
            Api::Fmi2 => {
                type New = unsafe extern "C" fn(*mut c_void, *mut Fmi2EventInfo) -> c_int;
                let f: New = self.fmu.sym("fmi2NewDiscreteStates");
                let mut info = Fmi2EventInfo {
                    new_discrete_states_needed: 7,
                    terminate_simulation: 7,
                    nominals_of_continuous_states_changed: 7,
                    values_of_continuous_states_changed: 7,
                    next_event_time_defined: 7,
                    next_event_time: f64::NAN,
                };
                // SAFETY: a live instance and a writable event info.
                let s = unsafe { f(self.c, &mut info) };
                let any = info.new_discrete_states_needed != 0
                    || info.terminate_simulation != 0
                    || info.nominals_of_continuous_states_changed != 0
                    || info.values_of_continuous_states_changed != 0
                    || info.next_event_time_defined != 0;
                (s, any)
            }
            Api::Fmi3 => {
                let f: fmi3::abi::Fmi3UpdateDiscreteStatesFn =
                    self.fmu.sym("fmi3UpdateDiscreteStates");
                let mut flags = [7u8; 5];
                let mut next = f64::NAN;
                let [a, b, c, d, e] = &mut flags;
                // SAFETY: a live instance and writable out-arguments.
                let s = unsafe { f(self.c, a, b, c, d, e, &mut next) };
                (s, flags.iter().any(|&x| x != 0))
            }
        }
    }

    /// `fmiXCompletedIntegratorStep`, with whether it asked for an event or to stop.
    pub fn completed_integrator_step(&self) -> (c_int, bool) {
        match self.api() {
            Api::Fmi2 => {
                type Done =
                    unsafe extern "C" fn(*mut c_void, c_int, *mut c_int, *mut c_int) -> c_int;
                let f: Done = self.fmu.sym("fmi2CompletedIntegratorStep");
                let (mut e, mut t) = (7, 7);
                // SAFETY: a live instance and writable out-arguments.
                let s = unsafe { f(self.c, 1, &mut e, &mut t) };
                (s, e != 0 || t != 0)
            }
            Api::Fmi3 => {
                type Done = unsafe extern "C" fn(*mut c_void, u8, *mut u8, *mut u8) -> c_int;
                let f: Done = self.fmu.sym("fmi3CompletedIntegratorStep");
                let (mut e, mut t) = (7, 7);
                // SAFETY: as above.
                let s = unsafe { f(self.c, 1, &mut e, &mut t) };
                (s, e != 0 || t != 0)
            }
        }
    }

    pub fn set_time(&self, t: f64) -> c_int {
        let f: unsafe extern "C" fn(*mut c_void, f64) -> c_int =
            self.fmu.sym(self.api().name(Call::SetTime));
        // SAFETY: a live instance.
        unsafe { f(self.c, t) }
    }

    /// `fmiXSetContinuousStates` with `x` (its length as nx).
    pub fn set_states(&self, x: &[f64]) -> c_int {
        self.set_states_raw(x.as_ptr(), x.len())
    }

    pub fn set_states_raw(&self, x: *const f64, n: usize) -> c_int {
        let f: ConstVector = self.fmu.sym(self.api().name(Call::SetContinuousStates));
        // SAFETY: the test passes a valid array of n, or NULL to see it refused.
        unsafe { f(self.c, x, n) }
    }

    /// One of the four vector getters, into an array of `n` (NaN where nothing was written).
    pub fn get_vector(&self, call: Call, n: usize) -> (c_int, Vec<f64>) {
        let mut out = vec![f64::NAN; n];
        let s = self.get_vector_raw(call, out.as_mut_ptr(), n);
        (s, out)
    }

    pub fn get_vector_raw(&self, call: Call, out: *mut f64, n: usize) -> c_int {
        assert!(matches!(
            call,
            Call::GetDerivatives
                | Call::GetEventIndicators
                | Call::GetContinuousStates
                | Call::GetNominals
        ));
        let f: Vector = self.fmu.sym(self.api().name(call));
        // SAFETY: the test passes a valid array of n, or NULL to see it refused.
        unsafe { f(self.c, out, n) }
    }

    /// FMI 3.0's `fmi3GetNumberOf{ContinuousStates,EventIndicators}`.
    pub fn number_of(&self, name: &str) -> (c_int, usize) {
        let f: unsafe extern "C" fn(*mut c_void, *mut usize) -> c_int = self.fmu.sym(name);
        let mut n = usize::MAX;
        // SAFETY: a live instance and a writable count.
        let s = unsafe { f(self.c, &mut n) };
        (s, n)
    }

    pub fn set_real(&self, vr: u32, value: f64) -> c_int {
        match self.api() {
            Api::Fmi2 => {
                type Set =
                    unsafe extern "C" fn(*mut c_void, *const u32, usize, *const f64) -> c_int;
                let f: Set = self.fmu.sym("fmi2SetReal");
                // SAFETY: a live instance and arrays of one.
                unsafe { f(self.c, &vr, 1, &value) }
            }
            Api::Fmi3 => {
                type Set = unsafe extern "C" fn(
                    *mut c_void,
                    *const u32,
                    usize,
                    *const f64,
                    usize,
                ) -> c_int;
                let f: Set = self.fmu.sym("fmi3SetFloat64");
                // SAFETY: as above.
                unsafe { f(self.c, &vr, 1, &value, 1) }
            }
        }
    }

    pub fn get_real(&self, vr: u32) -> (c_int, f64) {
        let mut value = f64::NAN;
        let s = match self.api() {
            Api::Fmi2 => {
                type Get = unsafe extern "C" fn(*mut c_void, *const u32, usize, *mut f64) -> c_int;
                let f: Get = self.fmu.sym("fmi2GetReal");
                // SAFETY: a live instance and arrays of one.
                unsafe { f(self.c, &vr, 1, &mut value) }
            }
            Api::Fmi3 => {
                type Get =
                    unsafe extern "C" fn(*mut c_void, *const u32, usize, *mut f64, usize) -> c_int;
                let f: Get = self.fmu.sym("fmi3GetFloat64");
                // SAFETY: as above.
                unsafe { f(self.c, &vr, 1, &mut value, 1) }
            }
        };
        (s, value)
    }

    /// A Co-Simulation step (which a Model Exchange instance must refuse).
    pub fn do_step(&self, t: f64, h: f64) -> c_int {
        match self.api() {
            Api::Fmi2 => {
                type Step = unsafe extern "C" fn(*mut c_void, f64, f64, c_int) -> c_int;
                let f: Step = self.fmu.sym("fmi2DoStep");
                // SAFETY: a live instance.
                unsafe { f(self.c, t, h, 1) }
            }
            Api::Fmi3 => {
                let f: fmi3::abi::Fmi3DoStepFn = self.fmu.sym("fmi3DoStep");
                let (mut a, mut b, mut c, mut last) = (0, 0, 0, 0.0);
                // SAFETY: a live instance and writable out-arguments.
                unsafe { f(self.c, t, h, 1, &mut a, &mut b, &mut c, &mut last) }
            }
        }
    }

    fn state_name(&self, what: &str) -> String {
        match self.api() {
            Api::Fmi2 => format!("fmi2{what}FMUstate"),
            Api::Fmi3 => format!("fmi3{what}FMUState"),
        }
    }

    /// A new FMU state of the instance.
    pub fn get_state(&self) -> (c_int, *mut c_void) {
        let f: unsafe extern "C" fn(*mut c_void, *mut *mut c_void) -> c_int =
            self.fmu.sym(&self.state_name("Get"));
        let mut state = ptr::null_mut();
        // SAFETY: a live instance and a writable slot holding NULL (a new state).
        let s = unsafe { f(self.c, &mut state) };
        (s, state)
    }

    pub fn set_state(&self, state: *mut c_void) -> c_int {
        let f: unsafe extern "C" fn(*mut c_void, *mut c_void) -> c_int =
            self.fmu.sym(&self.state_name("Set"));
        // SAFETY: a live instance; the state is one it handed out.
        unsafe { f(self.c, state) }
    }

    pub fn free_state(&self, mut state: *mut c_void) -> c_int {
        let f: unsafe extern "C" fn(*mut c_void, *mut *mut c_void) -> c_int =
            self.fmu.sym(&self.state_name("Free"));
        // SAFETY: as above.
        unsafe { f(self.c, &mut state) }
    }

    /// The serialized bytes of `state`.
    pub fn serialize(&self, state: *mut c_void) -> Vec<u8> {
        let size_name = match self.api() {
            Api::Fmi2 => "fmi2SerializedFMUstateSize",
            Api::Fmi3 => "fmi3SerializedFMUStateSize",
        };
        let size_f: unsafe extern "C" fn(*mut c_void, *mut c_void, *mut usize) -> c_int =
            self.fmu.sym(size_name);
        let mut size = 0;
        // SAFETY: a live instance and state, a writable size.
        assert_eq!(unsafe { size_f(self.c, state, &mut size) }, 0);
        let mut bytes = vec![0u8; size];
        let f: unsafe extern "C" fn(*mut c_void, *mut c_void, *mut u8, usize) -> c_int =
            self.fmu.sym(&self.state_name("Serialize"));
        // SAFETY: as above, and a buffer of the size asked.
        assert_eq!(unsafe { f(self.c, state, bytes.as_mut_ptr(), size) }, 0);
        bytes
    }

    /// A new FMU state from serialized bytes.
    pub fn deserialize(&self, bytes: &[u8]) -> (c_int, *mut c_void) {
        let name = match self.api() {
            Api::Fmi2 => "fmi2DeSerializeFMUstate",
            Api::Fmi3 => "fmi3DeserializeFMUState",
        };
        let f: unsafe extern "C" fn(*mut c_void, *const u8, usize, *mut *mut c_void) -> c_int =
            self.fmu.sym(name);
        let mut state = ptr::null_mut();
        // SAFETY: a live instance, a readable buffer, a writable slot holding NULL.
        let s = unsafe { f(self.c, bytes.as_ptr(), bytes.len(), &mut state) };
        (s, state)
    }

    /// Makes `call` with valid arguments for the arm (nx = 4, nz = 0), for the state-table
    /// probes: only its status matters.
    pub fn probe(&self, call: Call) -> c_int {
        match call {
            Call::EnterEventMode => self.enter_event_mode(),
            Call::UpdateDiscreteStates => self.update_discrete_states().0,
            Call::EnterContinuousTimeMode => self.enter_continuous_time_mode(),
            Call::CompletedIntegratorStep => self.completed_integrator_step().0,
            Call::SetTime => self.set_time(0.25),
            Call::SetContinuousStates => self.set_states(&[0.5, -0.5, 0.3, 0.5]),
            Call::GetDerivatives | Call::GetContinuousStates | Call::GetNominals => {
                self.get_vector(call, 4).0
            }
            Call::GetEventIndicators => self.get_vector_raw(call, ptr::null_mut(), 0),
            Call::ExitInitializationMode => self.exit_initialization_mode(),
            Call::Terminate => self.terminate(),
            Call::DoStep => self.do_step(0.0, 1e-3),
        }
    }
}
