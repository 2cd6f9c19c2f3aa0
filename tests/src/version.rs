//! What a test that covers both FMI versions needs of each: where the version's package is,
//! how a host drives an instance (FMI 2.0 through the master's importer, FMI 3.0 through
//! [`crate::fmi3_host`]), and the rules in which the two standards differ. A test written
//! against [`Version`] runs as one case per version ([`crate::cases`]); what only one version
//! has stays in that version's own code.

use master::importer::InstanceOptions;
use master::slave::{Slave, SlaveError};

use crate::{fmi3_host, Scenario};

/// Outputs of a run as bit patterns, one row per step (for exact comparison).
pub type Rows = Vec<Vec<u64>>;

/// A call the FMU refused: the standard's status name and what it logged for the call.
#[derive(Debug)]
pub struct Refused {
    pub function: String,
    pub status: String,
    pub logged: Vec<String>,
}

impl std::fmt::Display for Refused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} returned {}: {:?}",
            self.function, self.status, self.logged
        )
    }
}

/// One message an FMU logged (FMI 2.0 and 3.0 number their statuses alike, OK 0 to Fatal 4).
#[derive(Clone, Debug, PartialEq)]
pub struct Logged {
    pub status: i32,
    pub message: String,
}

/// A variable as the model description declares it.
#[derive(Clone, Debug)]
pub struct Variable {
    pub name: String,
    pub value_reference: u32,
    /// The type element's name: `Real`, `Integer`, `Boolean` in FMI 2.0; `Float64`,
    /// `Int32`, `Boolean` in FMI 3.0.
    pub type_name: String,
    pub start: Option<String>,
}

pub type Outcome<T = ()> = Result<T, Refused>;

/// One FMI version, as the tests drive it.
pub trait Version {
    /// 2 or 3, for messages.
    const NUMBER: u8;
    /// The status a refused call returns.
    const ERROR: &'static str;
    /// FMI 3.0's table for Instantiated lets an importer get start values; FMI 2.0 allows no
    /// get before Initialization Mode (modelica/fmi-standard#233).
    const READS_START_VALUES_WHEN_INSTANTIATED: bool;
    /// FMI 3.0.2: with `loggingOn = false` "any logging is disabled"; FMI 2.0: "debug
    /// logging is disabled", which our FMI 2.0 FMUs take as the call trace only.
    const LOGS_ERRORS_WITH_LOGGING_OFF_AT_INSTANTIATION: bool;

    type Fmu;
    type Instance;
    type State;

    /// The version's package of one of our FMUs, named as its FMI 2.0 package
    /// (`TwoLinkArm.fmu`, `test/Faulty.fmu`).
    fn package(name: &str) -> String;
    fn load(name: &str) -> Self::Fmu;
    fn vr(fmu: &Self::Fmu, name: &str) -> u32;
    fn variables(fmu: &Self::Fmu) -> Vec<Variable>;
    /// An instance that logs its statuses and no call trace.
    fn instantiate(fmu: &Self::Fmu, name: &str) -> Self::Instance;
    /// Whether `fmiXInstantiate` with this token gives an instance.
    fn instantiates_with_token(fmu: &Self::Fmu, name: &str, token: &str) -> bool;
    /// An instance with `loggingOn` as given and nothing switched after.
    fn instantiate_logging(fmu: &Self::Fmu, name: &str, logging_on: bool) -> Self::Instance;

    fn messages(inst: &Self::Instance) -> Vec<Logged>;
    fn set_debug_logging(inst: &mut Self::Instance, on: bool, categories: &[&str]) -> Outcome;
    fn get_real(inst: &mut Self::Instance, vrs: &[u32]) -> Outcome<Vec<f64>>;
    fn get_integer(inst: &mut Self::Instance, vrs: &[u32]) -> Outcome<Vec<i32>>;
    fn get_boolean(inst: &mut Self::Instance, vrs: &[u32]) -> Outcome<Vec<bool>>;
    fn set_real(inst: &mut Self::Instance, vrs: &[u32], values: &[f64]) -> Outcome;
    fn set_integer(inst: &mut Self::Instance, vrs: &[u32], values: &[i32]) -> Outcome;
    fn exit_initialization_mode(inst: &mut Self::Instance) -> Outcome;
    fn do_step(inst: &mut Self::Instance, t: f64, h: f64) -> Outcome;
    fn terminate(inst: &mut Self::Instance) -> Outcome;
    fn reset(inst: &mut Self::Instance) -> Outcome;

    /// Sets the parameters, initializes at t = 0 and sets the inputs.
    fn initialize(fmu: &Self::Fmu, inst: &mut Self::Instance, s: &Scenario) -> Outcome;
    /// Takes `steps` steps from `start_step` (t_k = k h), recording the outputs after each.
    fn advance(
        fmu: &Self::Fmu,
        inst: &mut Self::Instance,
        s: &Scenario,
        start_step: usize,
        steps: usize,
    ) -> Outcome<Rows>;
    fn run(fmu: &Self::Fmu, inst: &mut Self::Instance, s: &Scenario) -> Outcome<Rows> {
        Self::initialize(fmu, inst, s)?;
        Self::advance(fmu, inst, s, 0, s.steps)
    }

    fn get_state(inst: &mut Self::Instance) -> Outcome<Self::State>;
    fn set_state(inst: &mut Self::Instance, state: &Self::State) -> Outcome;
    fn free_state(inst: &mut Self::Instance, state: Self::State) -> Outcome;
    fn serialize(inst: &mut Self::Instance, state: &Self::State) -> Outcome<Vec<u8>>;
    fn deserialize(inst: &mut Self::Instance, bytes: &[u8]) -> Outcome<Self::State>;
}

/// FMI 2.0, through the master's importer.
pub struct Fmi2;

/// FMI 3.0, through the test host [`crate::fmi3_host`].
pub struct Fmi3;

impl Fmi2 {
    fn refused(inst: &master::importer::Instance, before: usize, e: SlaveError) -> Refused {
        Refused {
            function: e.call.to_owned(),
            status: e.status,
            logged: inst
                .log()
                .messages_since(before)
                .into_iter()
                .map(|m| m.message)
                .collect(),
        }
    }

    /// Runs one importer call, with the messages it logged if it failed.
    fn call<T>(
        inst: &mut master::importer::Instance,
        body: impl FnOnce(&mut master::importer::Instance) -> Result<T, SlaveError>,
    ) -> Outcome<T> {
        let before = inst.log().count();
        body(inst).map_err(|e| Fmi2::refused(inst, before, e))
    }
}

impl Version for Fmi2 {
    const NUMBER: u8 = 2;
    const ERROR: &'static str = "fmi2Error";
    const READS_START_VALUES_WHEN_INSTANTIATED: bool = false;
    const LOGS_ERRORS_WITH_LOGGING_OFF_AT_INSTANTIATION: bool = true;

    type Fmu = master::importer::Fmu;
    type Instance = master::importer::Instance;
    type State = master::importer::FmuState;

    fn package(name: &str) -> String {
        name.to_owned()
    }
    fn load(name: &str) -> Self::Fmu {
        crate::load(name)
    }
    fn vr(fmu: &Self::Fmu, name: &str) -> u32 {
        crate::vr(fmu, name)
    }
    fn variables(fmu: &Self::Fmu) -> Vec<Variable> {
        fmu.description()
            .model_variables
            .iter()
            .map(|v| {
                use model_description::ScalarType as T;
                let (type_name, start) = match &v.scalar_type {
                    T::Real(a) => ("Real", a.start.map(|x| x.to_string())),
                    T::Integer(a) => ("Integer", a.start.map(|x| x.to_string())),
                    T::Boolean(a) => ("Boolean", a.start.map(|x| x.to_string())),
                    T::String(a) => ("String", a.start.clone()),
                    T::Enumeration(a) => ("Enumeration", a.start.map(|x| x.to_string())),
                    T::Integer64(a) => (a.kind.as_str(), a.start.map(|x| x.to_string())),
                };
                Variable {
                    name: v.name.clone(),
                    value_reference: v.value_reference,
                    type_name: type_name.to_owned(),
                    start,
                }
            })
            .collect()
    }
    fn instantiate(fmu: &Self::Fmu, name: &str) -> Self::Instance {
        crate::instantiate(fmu, name)
    }
    fn instantiates_with_token(fmu: &Self::Fmu, name: &str, token: &str) -> bool {
        let Some(library) = fmu.library() else {
            panic!("{} is not an FMI 2.0 FMU", fmu.model_identifier())
        };
        master::importer::Instance::instantiate(
            std::sync::Arc::clone(library),
            name,
            token,
            &fmu.resource_uri(),
            &InstanceOptions::default(),
        )
        .is_ok()
    }
    fn instantiate_logging(fmu: &Self::Fmu, name: &str, logging_on: bool) -> Self::Instance {
        let options = InstanceOptions {
            logging_on,
            ..InstanceOptions::default()
        };
        fmu.instantiate(name, &options)
            .unwrap_or_else(|e| panic!("cannot instantiate {name}: {e}"))
    }

    fn messages(inst: &Self::Instance) -> Vec<Logged> {
        inst.log()
            .messages()
            .into_iter()
            .map(|m| Logged {
                status: m.status,
                message: m.message,
            })
            .collect()
    }
    fn set_debug_logging(inst: &mut Self::Instance, on: bool, categories: &[&str]) -> Outcome {
        Fmi2::call(inst, |i| i.set_debug_logging(on, categories))
    }
    fn get_real(inst: &mut Self::Instance, vrs: &[u32]) -> Outcome<Vec<f64>> {
        let mut out = vec![0.0; vrs.len()];
        Fmi2::call(inst, |i| Slave::get_real(i, vrs, &mut out))?;
        Ok(out)
    }
    fn get_integer(inst: &mut Self::Instance, vrs: &[u32]) -> Outcome<Vec<i32>> {
        let mut out = vec![0; vrs.len()];
        Fmi2::call(inst, |i| Slave::get_integer(i, vrs, &mut out))?;
        Ok(out)
    }
    fn get_boolean(inst: &mut Self::Instance, vrs: &[u32]) -> Outcome<Vec<bool>> {
        let mut out = vec![false; vrs.len()];
        Fmi2::call(inst, |i| Slave::get_boolean(i, vrs, &mut out))?;
        Ok(out)
    }
    fn set_real(inst: &mut Self::Instance, vrs: &[u32], values: &[f64]) -> Outcome {
        Fmi2::call(inst, |i| Slave::set_real(i, vrs, values))
    }
    fn set_integer(inst: &mut Self::Instance, vrs: &[u32], values: &[i32]) -> Outcome {
        Fmi2::call(inst, |i| Slave::set_integer(i, vrs, values))
    }
    fn exit_initialization_mode(inst: &mut Self::Instance) -> Outcome {
        Fmi2::call(inst, Slave::exit_initialization_mode)
    }
    fn do_step(inst: &mut Self::Instance, t: f64, h: f64) -> Outcome {
        Fmi2::call(inst, |i| Slave::do_step(i, t, h).map(drop))
    }
    fn terminate(inst: &mut Self::Instance) -> Outcome {
        Fmi2::call(inst, Slave::terminate)
    }
    fn reset(inst: &mut Self::Instance) -> Outcome {
        Fmi2::call(inst, Slave::reset)
    }

    fn initialize(fmu: &Self::Fmu, inst: &mut Self::Instance, s: &Scenario) -> Outcome {
        Fmi2::call(inst, |i| crate::initialize(fmu, i, s))
    }
    fn advance(
        fmu: &Self::Fmu,
        inst: &mut Self::Instance,
        s: &Scenario,
        start_step: usize,
        steps: usize,
    ) -> Outcome<Rows> {
        Fmi2::call(inst, |i| crate::advance(fmu, i, s, start_step, steps))
    }

    fn get_state(inst: &mut Self::Instance) -> Outcome<Self::State> {
        Fmi2::call(inst, |i| i.get_fmu_state())
    }
    fn set_state(inst: &mut Self::Instance, state: &Self::State) -> Outcome {
        Fmi2::call(inst, |i| i.set_fmu_state(state))
    }
    fn free_state(inst: &mut Self::Instance, state: Self::State) -> Outcome {
        Fmi2::call(inst, |i| i.free_fmu_state(state))
    }
    fn serialize(inst: &mut Self::Instance, state: &Self::State) -> Outcome<Vec<u8>> {
        Fmi2::call(inst, |i| i.serialize_fmu_state(state))
    }
    fn deserialize(inst: &mut Self::Instance, bytes: &[u8]) -> Outcome<Self::State> {
        Fmi2::call(inst, |i| i.deserialize_fmu_state(bytes))
    }
}

impl From<fmi3_host::Failed> for Refused {
    fn from(f: fmi3_host::Failed) -> Refused {
        Refused {
            function: f.function.to_owned(),
            status: fmi3::abi::status_name(f.status)
                .unwrap_or("an unknown status")
                .to_owned(),
            logged: f.logged,
        }
    }
}

impl Version for Fmi3 {
    const NUMBER: u8 = 3;
    const ERROR: &'static str = "fmi3Error";
    const READS_START_VALUES_WHEN_INSTANTIATED: bool = true;
    const LOGS_ERRORS_WITH_LOGGING_OFF_AT_INSTANTIATION: bool = false;

    type Fmu = fmi3_host::Fmu;
    type Instance = fmi3_host::Instance;
    type State = fmi3_host::State;

    fn package(name: &str) -> String {
        match name.strip_prefix("test/") {
            Some(test_fmu) => format!("test/fmi3/{test_fmu}"),
            None => format!("fmi3/{name}"),
        }
    }
    fn load(name: &str) -> Self::Fmu {
        fmi3_host::Fmu::load(name)
    }
    fn vr(fmu: &Self::Fmu, name: &str) -> u32 {
        fmu.vr(name)
    }
    fn variables(fmu: &Self::Fmu) -> Vec<Variable> {
        fmu.md
            .model_variables
            .iter()
            .map(|v| Variable {
                name: v.name().to_owned(),
                value_reference: v.value_reference().unwrap_or(u32::MAX),
                type_name: v.type_name().to_owned(),
                start: v.attributes().start.clone(),
            })
            .collect()
    }
    fn instantiate(fmu: &Self::Fmu, name: &str) -> Self::Instance {
        fmu.instantiate(name)
    }
    fn instantiates_with_token(fmu: &Self::Fmu, name: &str, token: &str) -> bool {
        fmu.instantiate_with(name, token, false).is_ok()
    }
    fn instantiate_logging(fmu: &Self::Fmu, name: &str, logging_on: bool) -> Self::Instance {
        fmu.instantiate_logging(name, &fmu.md.instantiation_token, false, logging_on)
            .unwrap_or_else(|log| panic!("cannot instantiate {name}: {log:?}"))
    }

    fn messages(inst: &Self::Instance) -> Vec<Logged> {
        inst.log
            .messages()
            .into_iter()
            .map(|m| Logged {
                status: m.status,
                message: m.message,
            })
            .collect()
    }
    fn set_debug_logging(inst: &mut Self::Instance, on: bool, categories: &[&str]) -> Outcome {
        Ok(inst.set_debug_logging(on, categories)?)
    }
    fn get_real(inst: &mut Self::Instance, vrs: &[u32]) -> Outcome<Vec<f64>> {
        Ok(inst.get_f64(vrs)?)
    }
    fn get_integer(inst: &mut Self::Instance, vrs: &[u32]) -> Outcome<Vec<i32>> {
        Ok(inst.get_i32(vrs)?)
    }
    fn get_boolean(inst: &mut Self::Instance, vrs: &[u32]) -> Outcome<Vec<bool>> {
        Ok(inst.get_bool(vrs)?)
    }
    fn set_real(inst: &mut Self::Instance, vrs: &[u32], values: &[f64]) -> Outcome {
        Ok(inst.set_f64(vrs, values)?)
    }
    fn set_integer(inst: &mut Self::Instance, vrs: &[u32], values: &[i32]) -> Outcome {
        Ok(inst.set_i32(vrs, values)?)
    }
    fn exit_initialization_mode(inst: &mut Self::Instance) -> Outcome {
        Ok(inst.exit_initialization_mode()?)
    }
    fn do_step(inst: &mut Self::Instance, t: f64, h: f64) -> Outcome {
        inst.do_step(t, h)?;
        Ok(())
    }
    fn terminate(inst: &mut Self::Instance) -> Outcome {
        Ok(inst.terminate()?)
    }
    fn reset(inst: &mut Self::Instance) -> Outcome {
        Ok(inst.reset()?)
    }

    fn initialize(fmu: &Self::Fmu, inst: &mut Self::Instance, s: &Scenario) -> Outcome {
        Ok(fmi3_host::initialize(fmu, inst, s)?)
    }
    fn advance(
        fmu: &Self::Fmu,
        inst: &mut Self::Instance,
        s: &Scenario,
        start_step: usize,
        steps: usize,
    ) -> Outcome<Rows> {
        Ok(fmi3_host::advance(fmu, inst, s, start_step, steps)?)
    }

    fn get_state(inst: &mut Self::Instance) -> Outcome<Self::State> {
        Ok(inst.get_state()?)
    }
    fn set_state(inst: &mut Self::Instance, state: &Self::State) -> Outcome {
        Ok(inst.set_state(state)?)
    }
    fn free_state(inst: &mut Self::Instance, state: Self::State) -> Outcome {
        Ok(inst.free_state(state)?)
    }
    fn serialize(inst: &mut Self::Instance, state: &Self::State) -> Outcome<Vec<u8>> {
        Ok(inst.serialize(state)?)
    }
    fn deserialize(inst: &mut Self::Instance, bytes: &[u8]) -> Outcome<Self::State> {
        Ok(inst.deserialize(bytes)?)
    }
}

/// Declares each generic test function `name::<V: Version>(args)` in scope as one test per
/// FMI version, `name::fmi2` and `name::fmi3`.
#[macro_export]
macro_rules! cases {
    ($($name:ident($($arg:expr),*)),* $(,)?) => {
        $(
            mod $name {
                use super::*;
                #[test]
                fn fmi2() {
                    $name::<$crate::version::Fmi2>($($arg),*);
                }
                #[test]
                fn fmi3() {
                    $name::<$crate::version::Fmi3>($($arg),*);
                }
            }
        )*
    };
}
