//! The FMI behaviour every FMU of this project must show a host, written once and run for
//! each FMU: repeatable lifecycles, independent instances, exact state restore, and a clean
//! `fmi2Error` with a logged message for each kind of misuse.

use std::ffi::c_void;
use std::ptr;

use fmi2::abi::*;
use master::importer::{Fmu, Instance};
use master::slave::Slave;

use crate::{advance, initialize, instantiate, load, run, vr, Scenario};

/// What a suite needs to know about one FMU.
pub struct Subject<'a> {
    pub fmu: &'a str,
    /// A run, and a second one whose parameters differ (for the two-instance test).
    pub scenario: Scenario<'a>,
    pub other: Scenario<'a>,
    /// A parameter with variability fixed, and its valid value.
    pub fixed_parameter: (&'a str, f64),
    /// An input, for calls that need a settable variable.
    pub input: &'a str,
}

pub fn lifecycle_twice_with_reset_is_identical(s: &Subject) {
    let fmu = load(s.fmu);
    let mut inst = instantiate(&fmu, "twice");
    let first = run(&fmu, &mut inst, &s.scenario).unwrap();
    inst.terminate().unwrap();
    inst.reset().unwrap();
    let second = run(&fmu, &mut inst, &s.scenario).unwrap();
    assert_eq!(
        first, second,
        "a run after fmi2Reset differs from the first"
    );
    let mut fresh = instantiate(&fmu, "fresh");
    assert_eq!(first, run(&fmu, &mut fresh, &s.scenario).unwrap());
}

pub fn interleaved_instances_are_independent(s: &Subject) {
    let fmu = load(s.fmu);
    let alone_a = run(&fmu, &mut instantiate(&fmu, "a"), &s.scenario).unwrap();
    let alone_b = run(&fmu, &mut instantiate(&fmu, "b"), &s.other).unwrap();
    assert_ne!(
        alone_a, alone_b,
        "the two scenarios must differ for the test to mean anything"
    );
    let mut a = instantiate(&fmu, "a2");
    let mut b = instantiate(&fmu, "b2");
    initialize(&fmu, &mut a, &s.scenario).unwrap();
    initialize(&fmu, &mut b, &s.other).unwrap();
    let mut rows_a = Vec::new();
    let mut rows_b = Vec::new();
    for k in 0..s.scenario.steps {
        rows_a.extend(advance(&fmu, &mut a, &s.scenario, k, 1).unwrap());
        rows_b.extend(advance(&fmu, &mut b, &s.other, k, 1).unwrap());
    }
    assert_eq!(rows_a, alone_a);
    assert_eq!(rows_b, alone_b);
}

pub fn fmu_state_get_set_reproduces_bit_for_bit(s: &Subject) {
    let fmu = load(s.fmu);
    let mut inst = instantiate(&fmu, "state");
    initialize(&fmu, &mut inst, &s.scenario).unwrap();
    let half = s.scenario.steps / 2;
    advance(&fmu, &mut inst, &s.scenario, 0, half).unwrap();
    let saved = inst.get_fmu_state().unwrap();
    let first = advance(&fmu, &mut inst, &s.scenario, half, half).unwrap();
    inst.set_fmu_state(&saved).unwrap();
    let again = advance(&fmu, &mut inst, &s.scenario, half, half).unwrap();
    assert_eq!(first, again);
    inst.free_fmu_state(saved).unwrap();
}

pub fn serialized_state_continues_in_a_fresh_instance(s: &Subject) {
    let fmu = load(s.fmu);
    let mut inst = instantiate(&fmu, "source");
    initialize(&fmu, &mut inst, &s.scenario).unwrap();
    let half = s.scenario.steps / 2;
    advance(&fmu, &mut inst, &s.scenario, 0, half).unwrap();
    let saved = inst.get_fmu_state().unwrap();
    let bytes = inst.serialize_fmu_state(&saved).unwrap();
    inst.free_fmu_state(saved).unwrap();
    let expected = advance(&fmu, &mut inst, &s.scenario, half, half).unwrap();

    let mut fresh = instantiate(&fmu, "target");
    let state = fresh.deserialize_fmu_state(&bytes).unwrap();
    fresh.set_fmu_state(&state).unwrap();
    fresh.free_fmu_state(state).unwrap();
    let continued = advance(&fmu, &mut fresh, &s.scenario, half, half).unwrap();
    assert_eq!(expected, continued);
}

/// Garbage, every truncation, and a flipped byte: each must be refused with fmi2Error.
pub fn corrupt_serialized_state_is_rejected(s: &Subject) {
    let fmu = load(s.fmu);
    let mut inst = instantiate(&fmu, "source");
    initialize(&fmu, &mut inst, &s.scenario).unwrap();
    let saved = inst.get_fmu_state().unwrap();
    let bytes = inst.serialize_fmu_state(&saved).unwrap();
    inst.free_fmu_state(saved).unwrap();

    let mut candidates: Vec<Vec<u8>> = vec![Vec::new(), b"not an FMU state at all".to_vec()];
    candidates.extend((1..bytes.len()).step_by(7).map(|n| bytes[..n].to_vec()));
    for i in (0..bytes.len()).step_by(11) {
        let mut b = bytes.clone();
        b[i] ^= 0x5a;
        candidates.push(b);
    }
    for bad in candidates {
        let mut target = instantiate(&fmu, "target");
        let before = target.log().count();
        let err = target.deserialize_fmu_state(&bad).err();
        let err = err.unwrap_or_else(|| panic!("{} corrupt bytes were accepted", bad.len()));
        assert_eq!(err.status, "fmi2Error", "{err}");
        let logged = target.log().messages_since(before);
        assert!(
            logged
                .iter()
                .any(|m| m.message.contains("fmi2DeSerializeFMUstate")),
            "no message logged for corrupt state: {logged:?}"
        );
    }
}

/// One raw call on a fresh, initialized instance; returns the status and what was logged.
fn misuse(
    fmu: &Fmu,
    s: &Subject,
    initialized: bool,
    call: impl FnOnce(&Instance, &master::importer::Fmi2Functions, Fmi2Component) -> Fmi2Status,
) -> (Fmi2Status, Vec<String>) {
    let mut inst = instantiate(fmu, "misused");
    if initialized {
        initialize(fmu, &mut inst, &s.scenario).unwrap();
    }
    let before = inst.log().count();
    let functions = *inst.library().functions();
    let status = call(&inst, &functions, inst.component());
    let logged = inst
        .log()
        .messages_since(before)
        .into_iter()
        .map(|m| m.message)
        .collect();
    (status, logged)
}

fn assert_error_logged(what: &str, (status, logged): (Fmi2Status, Vec<String>), needle: &str) {
    assert_eq!(
        status, FMI2_ERROR,
        "{what}: status {status}, log {logged:?}"
    );
    assert!(
        logged.iter().any(|m| m.contains(needle)),
        "{what}: no logged message contains {needle:?}: {logged:?}"
    );
}

pub fn each_misuse_is_an_error_with_a_message(s: &Subject) {
    let fmu = load(s.fmu);
    let input = vr(&fmu, s.input);
    let fixed = vr(&fmu, s.fixed_parameter.0);
    let unknown: u32 = 999_999;
    let mut value = [0.0f64; 1];

    let r = misuse(&fmu, s, true, |_, f, c| unsafe {
        (f.get_real)(c, &unknown, 1, value.as_mut_ptr())
    });
    assert_error_logged("unknown value reference", r, "999999");

    let r = misuse(&fmu, s, true, |_, f, c| unsafe {
        (f.get_real)(c, ptr::null(), 1, value.as_mut_ptr())
    });
    assert_error_logged("NULL vr[] with nvr = 1", r, "vr[] is NULL");

    let r = misuse(&fmu, s, true, |_, f, c| unsafe {
        (f.set_real)(c, &input, 1, ptr::null())
    });
    assert_error_logged("NULL value[] with nvr = 1", r, "value[] is NULL");

    let v = s.fixed_parameter.1;
    let r = misuse(&fmu, s, true, |_, f, c| unsafe {
        (f.set_real)(c, &fixed, 1, &v)
    });
    assert_error_logged(
        "fixed parameter after initialization",
        r,
        s.fixed_parameter.0,
    );

    for h in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        let r = misuse(&fmu, s, true, |_, f, c| unsafe {
            (f.do_step)(c, 0.0, h, FMI2_TRUE)
        });
        assert_error_logged(
            "non-positive step",
            r,
            &format!("communicationStepSize = {h}"),
        );
    }

    let r = misuse(&fmu, s, true, |_, f, c| unsafe {
        (f.do_step)(c, 0.5, 1e-3, FMI2_TRUE)
    });
    assert_error_logged(
        "wrong communication point",
        r,
        "currentCommunicationPoint = 0.5",
    );
    // Within the documented tolerance of the current time, a host's drifting clock is fine.
    let r = misuse(&fmu, s, true, |_, f, c| unsafe {
        (f.do_step)(c, 1e-12, 1e-3, FMI2_TRUE)
    });
    assert_eq!(r.0, FMI2_OK, "{:?}", r.1);

    let r = misuse(&fmu, s, false, |_, f, c| unsafe {
        (f.do_step)(c, 0.0, 1e-3, FMI2_TRUE)
    });
    assert_error_logged(
        "doStep before initialization",
        r,
        "fmi2DoStep: illegal call sequence",
    );
    let r = misuse(&fmu, s, false, |_, f, c| unsafe {
        (f.get_real)(c, &input, 1, value.as_mut_ptr())
    });
    assert_error_logged("getReal when instantiated", r, "state instantiated");
    let r = misuse(&fmu, s, true, |_, f, c| unsafe {
        (f.enter_initialization_mode)(c)
    });
    assert_error_logged("enterInitializationMode twice", r, "illegal call sequence");

    let category = c"noSuchCategory";
    let r = misuse(&fmu, s, true, |_, f, c| unsafe {
        (f.set_debug_logging)(c, FMI2_TRUE, 1, &category.as_ptr())
    });
    assert_error_logged("unknown log category", r, "noSuchCategory");

    // A '%' in a message (here: in the category name echoed back) must come through as text.
    let percent = c"%s%n%x";
    let r = misuse(&fmu, s, true, |_, f, c| unsafe {
        (f.set_debug_logging)(c, FMI2_TRUE, 1, &percent.as_ptr())
    });
    assert_error_logged("format characters in a message", r, "%s%n%x");

    // After an error the instance is in the error state: stepping is refused, reading is not.
    let mut inst = instantiate(&fmu, "after-error");
    initialize(&fmu, &mut inst, &s.scenario).unwrap();
    let c = inst.component();
    let f = *inst.library().functions();
    assert_eq!(unsafe { (f.do_step)(c, 0.0, -1.0, FMI2_TRUE) }, FMI2_ERROR);
    assert_eq!(unsafe { (f.do_step)(c, 0.0, 1e-3, FMI2_TRUE) }, FMI2_ERROR);
    assert_eq!(
        unsafe { (f.get_real)(c, &input, 1, value.as_mut_ptr()) },
        FMI2_OK
    );
    inst.reset().unwrap();
    initialize(&fmu, &mut inst, &s.scenario).unwrap();
    inst.do_step(0.0, 1e-3).unwrap();
}

pub fn foreign_pointers_and_guids_are_refused(s: &Subject) {
    let fmu = load(s.fmu);
    let f = *fmu.library().expect("an FMI 2.0 FMU").functions();
    let mut not_an_instance = [0u64; 64];
    let bogus = not_an_instance.as_mut_ptr().cast::<c_void>();
    unsafe {
        assert_eq!(
            (f.do_step)(ptr::null_mut(), 0.0, 1e-3, FMI2_TRUE),
            FMI2_ERROR
        );
        assert_eq!((f.do_step)(bogus, 0.0, 1e-3, FMI2_TRUE), FMI2_ERROR);
        (f.free_instance)(bogus);
        (f.free_instance)(ptr::null_mut());
    }
    assert!(
        not_an_instance.iter().all(|&w| w == 0),
        "a foreign pointer was written through"
    );

    let mut inst = instantiate(&fmu, "states");
    initialize(&fmu, &mut inst, &s.scenario).unwrap();
    let c = inst.component();
    unsafe {
        assert_eq!((f.set_fmu_state.unwrap())(c, bogus), FMI2_ERROR);
        let mut slot: Fmi2FmuState = bogus;
        assert_eq!((f.get_fmu_state.unwrap())(c, &mut slot), FMI2_ERROR);
    }

    let other_guid = master::importer::Instance::instantiate(
        std::sync::Arc::clone(fmu.library().expect("an FMI 2.0 FMU")),
        "wrong-guid",
        "{00000000-0000-0000-0000-000000000000}",
        &fmu.resource_uri(),
        &Default::default(),
    );
    let err = other_guid
        .expect_err("a wrong GUID must be refused")
        .to_string();
    assert!(err.contains("does not match this FMU's GUID"), "{err}");
}

/// Declares the whole behaviour suite as `#[test]` functions for one [`Subject`], so that
/// every FMU gets every check and a new check reaches all of them.
#[macro_export]
macro_rules! behaviour_suite {
    ($subject:expr) => {
        #[test]
        fn lifecycle_twice_with_reset_is_identical() {
            $crate::behaviour::lifecycle_twice_with_reset_is_identical(&$subject);
        }
        #[test]
        fn interleaved_instances_are_independent() {
            $crate::behaviour::interleaved_instances_are_independent(&$subject);
        }
        #[test]
        fn fmu_state_get_set_reproduces_bit_for_bit() {
            $crate::behaviour::fmu_state_get_set_reproduces_bit_for_bit(&$subject);
        }
        #[test]
        fn serialized_state_continues_in_a_fresh_instance() {
            $crate::behaviour::serialized_state_continues_in_a_fresh_instance(&$subject);
        }
        #[test]
        fn corrupt_serialized_state_is_rejected() {
            $crate::behaviour::corrupt_serialized_state_is_rejected(&$subject);
        }
        #[test]
        fn each_misuse_is_an_error_with_a_message() {
            $crate::behaviour::each_misuse_is_an_error_with_a_message(&$subject);
        }
        #[test]
        fn foreign_pointers_and_guids_are_refused() {
            $crate::behaviour::foreign_pointers_and_guids_are_refused(&$subject);
        }
    };
}
