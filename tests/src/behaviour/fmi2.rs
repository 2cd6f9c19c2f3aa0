//! The FMI 2.0 half of the behaviour suite: misuse through the raw `fmi2*` calls, as the
//! master's importer exposes them, and what only FMI 2.0 has (the GUID check of
//! `fmi2Instantiate` through the importer).

use std::ffi::c_void;
use std::ptr;

use fmi2::abi::*;
use master::importer::{Fmu, Instance};
use master::slave::Slave;

use super::Subject;
use crate::{initialize, instantiate, load, vr};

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

pub(super) fn each_misuse_is_an_error_with_a_message(s: &Subject) {
    let fmu = load(s.fmu);
    let input = vr(&fmu, s.input);
    let fixed = vr(&fmu, s.fixed_parameter.0);
    let unknown: u32 = 999_999;
    let mut value = [0.0f64; 1];

    let r = misuse(&fmu, s, true, |_, f, c| unsafe {
        (f.get_real)(c, &unknown, 1, value.as_mut_ptr())
    });
    assert_error_logged("unknown value reference", r, "999999");

    // Checked as the values are read: an unknown reference after a known one is still
    // refused and named, also when the outputs are stale and the model cannot calculate
    // them (the controller with a NaN input; the arm calculates), which would otherwise
    // be the message.
    let pair = [input, unknown];
    let mut two = [0.0f64; 2];
    let r = misuse(&fmu, s, true, |_, f, c| unsafe {
        let nan = f64::NAN;
        assert_eq!((f.set_real)(c, &input, 1, &nan), FMI2_OK);
        (f.get_real)(c, pair.as_ptr(), 2, two.as_mut_ptr())
    });
    assert_eq!(r.1.len(), 1, "one message for the refused read: {:?}", r.1);
    assert_error_logged("unknown value reference after a known one", r, "999999");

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
    Slave::do_step(&mut inst, 0.0, 1e-3).unwrap();
}

pub(super) fn foreign_pointers_are_refused(s: &Subject) {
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
