//! The FMI behaviour every FMU of this project must show a host, written once and run for
//! each FMU and each FMI version: repeatable lifecycles, independent instances, exact state
//! restore, start values before initialization as the version allows, no log message while
//! logging is off, and a clean error with a logged message for each kind of misuse.
//!
//! A test generic over [`Version`] runs once per version; the misuse tables, which call each
//! version's own C functions, are the version's [`Suite`] (`fmi2`, `fmi3`), and what only FMI
//! 3.0 has is tested in `fmi3` alone.

mod fmi2;
mod fmi3;

pub use self::fmi3::{
    capturing_into_an_existing_state_reuses_it, failed_step_reports_the_time_reached,
    instantiation_checks_its_arguments, run_equals_the_fmi2_twin, the_fmi2_twins_state_is_refused,
    time_variable_follows_the_steps,
};

use crate::version::{Fmi2, Fmi3, Refused, Version};
use crate::Scenario;

/// What a suite needs to know about one FMU.
pub struct Subject<'a> {
    /// The FMI 2.0 package (the FMI 3.0 one is [`Version::package`] of it).
    pub fmu: &'a str,
    /// A run, and a second one whose parameters differ (for the two-instance test).
    pub scenario: Scenario<'a>,
    pub other: Scenario<'a>,
    /// A parameter with variability fixed, and its valid value.
    pub fixed_parameter: (&'a str, f64),
    /// An input, for calls that need a settable variable.
    pub input: &'a str,
    /// A calculated output, for reads.
    pub output: &'a str,
}

/// The half of the suite that calls each version's own C functions.
pub trait Suite: Version {
    fn each_misuse_is_an_error_with_a_message(s: &Subject);
    fn foreign_pointers_are_refused(s: &Subject);
    /// The message of a read of `name` refused in Instantiated.
    fn unreadable_when_instantiated(name: &str, vr: u32) -> String;
    /// The function named in the message about corrupt serialized state.
    const DESERIALIZE: &'static str;
}

impl Suite for Fmi2 {
    fn each_misuse_is_an_error_with_a_message(s: &Subject) {
        fmi2::each_misuse_is_an_error_with_a_message(s)
    }
    fn foreign_pointers_are_refused(s: &Subject) {
        fmi2::foreign_pointers_are_refused(s)
    }
    fn unreadable_when_instantiated(_name: &str, _vr: u32) -> String {
        "illegal call sequence: instance \"misused\" is in state instantiated".into()
    }
    const DESERIALIZE: &'static str = "fmi2DeSerializeFMUstate";
}

impl Suite for Fmi3 {
    fn each_misuse_is_an_error_with_a_message(s: &Subject) {
        fmi3::each_misuse_is_an_error_with_a_message(s)
    }
    fn foreign_pointers_are_refused(s: &Subject) {
        fmi3::foreign_pointers_are_refused(s)
    }
    fn unreadable_when_instantiated(name: &str, vr: u32) -> String {
        format!("\"{name}\" (value reference {vr}) has no start value")
    }
    const DESERIALIZE: &'static str = "fmi3DeserializeFMUState";
}

fn assert_refused<V: Version>(err: &Refused, needle: &str) {
    assert_eq!(err.status, V::ERROR, "{err}");
    assert!(
        err.logged.iter().any(|m| m.contains(needle)),
        "{}: no logged message contains {needle:?}: {:?}",
        err.function,
        err.logged
    );
}

pub fn lifecycle_twice_with_reset_is_identical<V: Version>(s: &Subject) {
    let fmu = V::load(&V::package(s.fmu));
    let mut inst = V::instantiate(&fmu, "twice");
    let first = V::run(&fmu, &mut inst, &s.scenario).unwrap();
    V::terminate(&mut inst).unwrap();
    V::reset(&mut inst).unwrap();
    let second = V::run(&fmu, &mut inst, &s.scenario).unwrap();
    assert_eq!(
        first,
        second,
        "a run after fmi{}Reset differs from the first",
        V::NUMBER
    );
    let mut fresh = V::instantiate(&fmu, "fresh");
    assert_eq!(first, V::run(&fmu, &mut fresh, &s.scenario).unwrap());
}

pub fn interleaved_instances_are_independent<V: Version>(s: &Subject) {
    let fmu = V::load(&V::package(s.fmu));
    let alone_a = V::run(&fmu, &mut V::instantiate(&fmu, "a"), &s.scenario).unwrap();
    let alone_b = V::run(&fmu, &mut V::instantiate(&fmu, "b"), &s.other).unwrap();
    assert_ne!(
        alone_a, alone_b,
        "the two scenarios must differ for the test to mean anything"
    );
    let mut a = V::instantiate(&fmu, "a2");
    let mut b = V::instantiate(&fmu, "b2");
    V::initialize(&fmu, &mut a, &s.scenario).unwrap();
    V::initialize(&fmu, &mut b, &s.other).unwrap();
    let mut rows_a = Vec::new();
    let mut rows_b = Vec::new();
    for k in 0..s.scenario.steps {
        rows_a.extend(V::advance(&fmu, &mut a, &s.scenario, k, 1).unwrap());
        rows_b.extend(V::advance(&fmu, &mut b, &s.other, k, 1).unwrap());
    }
    assert_eq!(rows_a, alone_a);
    assert_eq!(rows_b, alone_b);
}

pub fn fmu_state_get_set_reproduces_bit_for_bit<V: Version>(s: &Subject) {
    let fmu = V::load(&V::package(s.fmu));
    let mut inst = V::instantiate(&fmu, "state");
    V::initialize(&fmu, &mut inst, &s.scenario).unwrap();
    let half = s.scenario.steps / 2;
    V::advance(&fmu, &mut inst, &s.scenario, 0, half).unwrap();
    let saved = V::get_state(&mut inst).unwrap();
    let first = V::advance(&fmu, &mut inst, &s.scenario, half, half).unwrap();
    V::set_state(&mut inst, &saved).unwrap();
    let again = V::advance(&fmu, &mut inst, &s.scenario, half, half).unwrap();
    assert_eq!(first, again);
    V::free_state(&mut inst, saved).unwrap();
}

pub fn serialized_state_continues_in_a_fresh_instance<V: Version>(s: &Subject) {
    let fmu = V::load(&V::package(s.fmu));
    let mut inst = V::instantiate(&fmu, "source");
    V::initialize(&fmu, &mut inst, &s.scenario).unwrap();
    let half = s.scenario.steps / 2;
    V::advance(&fmu, &mut inst, &s.scenario, 0, half).unwrap();
    let saved = V::get_state(&mut inst).unwrap();
    let bytes = V::serialize(&mut inst, &saved).unwrap();
    V::free_state(&mut inst, saved).unwrap();
    let expected = V::advance(&fmu, &mut inst, &s.scenario, half, half).unwrap();

    let mut fresh = V::instantiate(&fmu, "target");
    let state = V::deserialize(&mut fresh, &bytes).unwrap();
    V::set_state(&mut fresh, &state).unwrap();
    V::free_state(&mut fresh, state).unwrap();
    let continued = V::advance(&fmu, &mut fresh, &s.scenario, half, half).unwrap();
    assert_eq!(expected, continued);
}

/// Garbage, every truncation, and a flipped byte: each must be refused with an error and a
/// message.
pub fn corrupt_serialized_state_is_rejected<V: Suite>(s: &Subject) {
    let fmu = V::load(&V::package(s.fmu));
    let mut inst = V::instantiate(&fmu, "source");
    V::initialize(&fmu, &mut inst, &s.scenario).unwrap();
    let saved = V::get_state(&mut inst).unwrap();
    let bytes = V::serialize(&mut inst, &saved).unwrap();
    V::free_state(&mut inst, saved).unwrap();

    let mut candidates: Vec<Vec<u8>> = vec![Vec::new(), b"not an FMU state at all".to_vec()];
    candidates.extend((1..bytes.len()).step_by(7).map(|n| bytes[..n].to_vec()));
    for i in (0..bytes.len()).step_by(11) {
        let mut b = bytes.clone();
        b[i] ^= 0x5a;
        candidates.push(b);
    }
    for bad in candidates {
        let mut target = V::instantiate(&fmu, "target");
        let err = V::deserialize(&mut target, &bad)
            .err()
            .unwrap_or_else(|| panic!("{} corrupt bytes were accepted", bad.len()));
        assert_refused::<V>(&err, V::DESERIALIZE);
    }
}

pub fn each_misuse_is_an_error_with_a_message<V: Suite>(s: &Subject) {
    V::each_misuse_is_an_error_with_a_message(s)
}

pub fn foreign_pointers_are_refused<V: Suite>(s: &Subject) {
    V::foreign_pointers_are_refused(s)
}

/// Before initialization the versions differ: FMI 3.0 lets an importer read start values in
/// Instantiated (every variable with a `start` reads as it, one set since reads as set, and
/// reading changes nothing), FMI 2.0 allows no read in instantiated. A variable without a
/// start value is refused in both, naming it where the version's FMUs can.
pub fn reads_when_instantiated_are_the_versions<V: Suite>(s: &Subject) {
    let fmu = V::load(&V::package(s.fmu));
    let mut inst = V::instantiate(&fmu, "instantiated");
    let mut read = 0;
    for v in V::variables(&fmu) {
        let vr = v.value_reference;
        let refused = V::unreadable_when_instantiated(&v.name, vr);
        let Some(start) = v.start.filter(|_| V::READS_START_VALUES_WHEN_INSTANTIATED) else {
            let mut fresh = V::instantiate(&fmu, "misused");
            let err = match v.type_name.as_str() {
                "Integer" | "Int32" => V::get_integer(&mut fresh, &[vr]).err(),
                "Boolean" => V::get_boolean(&mut fresh, &[vr]).err(),
                _ => V::get_real(&mut fresh, &[vr]).err(),
            };
            let err = err.unwrap_or_else(|| panic!("{} was read when instantiated", v.name));
            assert_refused::<V>(&err, &refused);
            continue;
        };
        match v.type_name.as_str() {
            "Real" | "Float64" => assert_eq!(
                V::get_real(&mut inst, &[vr]).unwrap(),
                [start.parse::<f64>().unwrap()],
                "{}",
                v.name
            ),
            "Integer" | "Int32" => assert_eq!(
                V::get_integer(&mut inst, &[vr]).unwrap(),
                [start.parse::<i32>().unwrap()],
                "{}",
                v.name
            ),
            "Boolean" => assert_eq!(
                V::get_boolean(&mut inst, &[vr]).unwrap(),
                [start.parse::<bool>().unwrap()],
                "{}",
                v.name
            ),
            other => panic!("{}: a {other} variable, which our FMUs do not have", v.name),
        }
        read += 1;
    }
    if !V::READS_START_VALUES_WHEN_INSTANTIATED {
        return;
    }
    assert!(read > 0, "{} has no variable with a start value", s.fmu);
    let input = V::vr(&fmu, s.input);
    V::set_real(&mut inst, &[input], &[0.125]).unwrap();
    assert_eq!(V::get_real(&mut inst, &[input]).unwrap(), [0.125]);
    let mut unread = V::instantiate(&fmu, "unread");
    V::set_real(&mut unread, &[input], &[0.125]).unwrap();
    assert_eq!(
        V::run(&fmu, &mut inst, &s.other).unwrap(),
        V::run(&fmu, &mut unread, &s.other).unwrap()
    );
}

/// With every category switched off by `fmiXSetDebugLogging(false, 0, NULL)` the FMU logs
/// nothing, errors included, and switching `logStatusError` on brings the error messages
/// back. `loggingOn = false` at instantiation is where the versions differ: FMI 3.0.2
/// disables "any logging", FMI 2.0 debug logging (for our FMUs the call trace), so there an
/// FMI 3.0 FMU logs nothing and an FMI 2.0 FMU its errors only. A refused FMI 3.0
/// instantiation logs its reason whatever `loggingOn` says
/// (`instantiation_checks_its_arguments`).
pub fn logging_off_means_no_log_message<V: Version>(s: &Subject) {
    let fmu = V::load(&V::package(s.fmu));
    let unknown = 999_999u32;
    let input = V::vr(&fmu, s.input);
    let errors = |inst: &mut V::Instance| {
        assert!(V::get_real(inst, &[unknown]).is_err());
        assert!(V::set_real(inst, &[unknown], &[1.0]).is_err());
        assert!(V::do_step(inst, 0.0, -1.0).is_err());
        assert!(V::exit_initialization_mode(inst).is_err());
        assert!(V::set_debug_logging(inst, true, &["noSuchCategory"]).is_err());
    };

    let mut switched_off = V::instantiate_logging(&fmu, "off", true);
    V::set_debug_logging(&mut switched_off, false, &[]).unwrap();
    let before = V::messages(&switched_off).len();
    errors(&mut switched_off);
    assert_eq!(
        V::messages(&switched_off)[before..],
        [],
        "logged with logging off"
    );
    V::set_debug_logging(&mut switched_off, true, &["logStatusError"]).unwrap();
    let err = V::get_real(&mut switched_off, &[unknown]).unwrap_err();
    assert_refused::<V>(&err, "unknown value reference 999999");

    let mut never_on = V::instantiate_logging(&fmu, "never", false);
    errors(&mut never_on);
    V::reset(&mut never_on).unwrap();
    V::set_real(&mut never_on, &[input], &[0.5]).unwrap();
    V::run(&fmu, &mut never_on, &s.scenario).unwrap();
    assert!(V::do_step(&mut never_on, 0.0, 1e-3).is_err());
    let logged = V::messages(&never_on);
    if V::LOGS_ERRORS_WITH_LOGGING_OFF_AT_INSTANTIATION {
        assert_eq!(logged.len(), 6, "one message per error: {logged:?}");
        assert!(logged.iter().all(|m| m.status == 3), "{logged:?}");
    } else {
        assert_eq!(logged, [], "logged with loggingOn = false");
    }
}

/// Declares the whole behaviour suite as `#[test]` functions for one [`Subject`]: each test
/// of both versions as `name::fmi2` and `name::fmi3`, each test of FMI 3.0 alone as `name`.
#[macro_export]
macro_rules! behaviour_suite {
    ($subject:expr) => {
        $crate::behaviour_suite!(@both $subject;
            lifecycle_twice_with_reset_is_identical,
            interleaved_instances_are_independent,
            fmu_state_get_set_reproduces_bit_for_bit,
            serialized_state_continues_in_a_fresh_instance,
            corrupt_serialized_state_is_rejected,
            each_misuse_is_an_error_with_a_message,
            foreign_pointers_are_refused,
            reads_when_instantiated_are_the_versions,
            logging_off_means_no_log_message,
        );
        $crate::behaviour_suite!(@fmi3 $subject;
            run_equals_the_fmi2_twin,
            time_variable_follows_the_steps,
            capturing_into_an_existing_state_reuses_it,
            the_fmi2_twins_state_is_refused,
            instantiation_checks_its_arguments,
            failed_step_reports_the_time_reached,
        );
    };
    (@both $subject:expr; $($name:ident),* $(,)?) => {
        $(
            mod $name {
                #[allow(unused_imports)]
                use super::*;
                #[test]
                fn fmi2() {
                    $crate::behaviour::$name::<$crate::version::Fmi2>(&$subject);
                }
                #[test]
                fn fmi3() {
                    $crate::behaviour::$name::<$crate::version::Fmi3>(&$subject);
                }
            }
        )*
    };
    (@fmi3 $subject:expr; $($name:ident),* $(,)?) => {
        $(
            #[test]
            fn $name() {
                $crate::behaviour::$name(&$subject);
            }
        )*
    };
}
