//! The FMI 3.0 half of the behaviour suite: misuse through the raw `fmi3*` calls (the
//! functions only FMI 3.0 has, `fmi3DoStep`'s out-arguments, the other interface types), and
//! the tests of what only FMI 3.0 has: the independent variable `time`, the instantiation
//! functions' arguments, the FMI 2.0 twin of the same model.

use std::ffi::c_void;
use std::ptr;

use fmi3::abi::*;

use super::Subject;
use crate::fmi3_host::{advance, initialize, run, Failed, Fmu, Instance, StepOutcome};
use crate::version::{Fmi3, Version};

/// The same model behind both layers: the FMI 3.0 run equals the FMI 2.0 twin's, bit for bit.
pub fn run_equals_the_fmi2_twin(s: &Subject) {
    let fmu = Fmu::load(&Fmi3::package(s.fmu));
    let fmi3_rows = run(&fmu, &fmu.instantiate("three"), &s.scenario).unwrap();
    let twin = crate::load(s.fmu);
    let fmi2_rows = crate::run(&twin, &mut crate::instantiate(&twin, "two"), &s.scenario).unwrap();
    assert_eq!(fmi3_rows, fmi2_rows);
}

pub fn time_variable_follows_the_steps(s: &Subject) {
    let fmu = Fmu::load(&Fmi3::package(s.fmu));
    let time = fmu.vr("time");
    let inst = fmu.instantiate("clock");
    inst.enter_initialization_mode(2.5, Some(10.0)).unwrap();
    assert_eq!(inst.get_f64(&[time]).unwrap(), [2.5]);
    inst.exit_initialization_mode().unwrap();
    let o = inst.do_step(2.5, 0.125).unwrap();
    assert_eq!(o.last_successful_time, 2.625);
    assert_eq!(inst.get_f64(&[time]).unwrap(), [2.625]);
    // Beyond stopTime: refused, naming it.
    let err = inst.do_step(2.625, 8.0).unwrap_err();
    assert_error(&err, "stopTime = 10");
}

fn assert_error(err: &Failed, needle: &str) {
    assert_eq!(err.status, FMI3_ERROR, "{err}");
    assert!(
        err.logged.iter().any(|m| m.contains(needle)),
        "{}: no logged message contains {needle:?}: {:?}",
        err.function,
        err.logged
    );
}

/// One raw call on a fresh instance (initialized if asked); the status and what was logged.
fn misuse(
    fmu: &Fmu,
    s: &Subject,
    initialized: bool,
    call: impl FnOnce(&Instance, Fmi3Instance) -> Fmi3Status,
) -> Result<(), Failed> {
    let inst = fmu.instantiate("misused");
    if initialized {
        initialize(fmu, &inst, &s.scenario).unwrap();
    }
    inst.raw("the misuse", |c| call(&inst, c))
}

fn expect_error(what: &str, r: Result<(), Failed>, needle: &str) {
    let err = r.err().unwrap_or_else(|| panic!("{what}: accepted"));
    assert_eq!(err.status, FMI3_ERROR, "{what}: {err}");
    assert!(
        err.logged.iter().any(|m| m.contains(needle)),
        "{what}: no logged message contains {needle:?}: {:?}",
        err.logged
    );
    assert!(
        err.logged.iter().all(|m| m.starts_with("misused: ")),
        "{what}: every message starts with the instance name: {:?}",
        err.logged
    );
}

pub(super) fn each_misuse_is_an_error_with_a_message(s: &Subject) {
    let fmu = Fmu::load(&Fmi3::package(s.fmu));
    let input = fmu.vr(s.input);
    let output = fmu.vr(s.output);
    let fixed = fmu.vr(s.fixed_parameter.0);
    let time = fmu.vr("time");
    let unknown: u32 = 999_999;
    let mut value = [0.0f64; 2];
    let mut flag = [0u8; 1];
    let f = fmu.f();

    let r = misuse(&fmu, s, true, |_, c| unsafe {
        (f.get_float64)(c, &unknown, 1, value.as_mut_ptr(), 1)
    });
    expect_error("unknown value reference", r, "999999");
    let r = misuse(&fmu, s, true, |_, c| unsafe {
        (f.get_boolean)(c, &output, 1, flag.as_mut_ptr(), 1)
    });
    expect_error(
        "value reference of another type",
        r,
        &format!(
            "value reference {output} is the Float64 variable \"{}\"",
            s.output
        ),
    );
    let r = misuse(&fmu, s, true, |_, c| unsafe {
        (f.get_float64)(c, ptr::null(), 1, value.as_mut_ptr(), 1)
    });
    expect_error(
        "NULL valueReferences with nvr = 1",
        r,
        "valueReferences[] is NULL",
    );
    let r = misuse(&fmu, s, true, |_, c| unsafe {
        (f.set_float64)(c, &input, 1, ptr::null(), 1)
    });
    expect_error("NULL values with nValues = 1", r, "values[] is NULL");
    let r = misuse(&fmu, s, true, |_, c| unsafe {
        (f.get_float64)(c, &output, 1, value.as_mut_ptr(), 2)
    });
    expect_error("nValues != nValueReferences", r, "nValues = 2");
    let r = misuse(&fmu, s, true, |_, c| unsafe {
        (f.set_float64)(c, &input, 1, value.as_ptr(), 0)
    });
    expect_error("nValues = 0 with one reference", r, "nValues = 0");

    let v = s.fixed_parameter.1;
    let r = misuse(&fmu, s, true, |_, c| unsafe {
        (f.set_float64)(c, &fixed, 1, &v, 1)
    });
    expect_error(
        "fixed parameter after initialization",
        r,
        s.fixed_parameter.0,
    );
    let r = misuse(&fmu, s, true, |_, c| unsafe {
        (f.set_float64)(c, &time, 1, &v, 1)
    });
    expect_error(
        "setting the independent variable",
        r,
        "independent variable",
    );
    let r = misuse(&fmu, s, true, |_, c| unsafe {
        (f.set_float64)(c, &output, 1, &v, 1)
    });
    expect_error("setting an output", r, s.output);

    for h in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        let inst = fmu.instantiate("misused");
        initialize(&fmu, &inst, &s.scenario).unwrap();
        let err = inst.do_step(0.0, h).unwrap_err();
        assert_error(&err, &format!("communicationStepSize = {h}"));
    }

    let inst = fmu.instantiate("misused");
    initialize(&fmu, &inst, &s.scenario).unwrap();
    assert_error(
        &inst.do_step(0.5, 1e-3).unwrap_err(),
        "currentCommunicationPoint = 0.5",
    );
    // Within the documented tolerance of the current time, a host's drifting clock is fine.
    let inst = fmu.instantiate("misused");
    initialize(&fmu, &inst, &s.scenario).unwrap();
    let o = inst.do_step(1e-12, 1e-3).unwrap();
    assert_eq!(o.last_successful_time, 1e-12 + 1e-3);

    // Every out-argument of fmi3DoStep is checked before the step is taken.
    let mut b = [0u8; 3];
    let mut last = 0.0f64;
    for (missing, name) in [
        (0, "eventHandlingNeeded"),
        (1, "terminateSimulation"),
        (2, "earlyReturn"),
        (3, "lastSuccessfulTime"),
    ] {
        let r = misuse(&fmu, s, true, |_, c| unsafe {
            let [p0, p1, p2] = b.each_mut().map(|x| x as *mut u8);
            let nul = ptr::null_mut();
            (f.do_step)(
                c,
                0.0,
                1e-3,
                FMI3_TRUE,
                if missing == 0 { nul } else { p0 },
                if missing == 1 { nul } else { p1 },
                if missing == 2 { nul } else { p2 },
                if missing == 3 {
                    ptr::null_mut()
                } else {
                    &mut last
                },
            )
        });
        expect_error("NULL out-argument", r, &format!("{name} is NULL"));
    }

    let inst = fmu.instantiate("misused");
    assert_error(
        &inst.do_step(0.0, 1e-3).unwrap_err(),
        "fmi3DoStep: illegal call sequence: instance \"misused\" is in state Instantiated",
    );
    let r = misuse(&fmu, s, false, |_, c| unsafe {
        (f.get_float64)(c, &output, 1, value.as_mut_ptr(), 1)
    });
    expect_error(
        "reading a calculated output when instantiated",
        r,
        &format!(
            "\"{}\" (value reference {output}) has no start value",
            s.output
        ),
    );
    let r = misuse(&fmu, s, true, |_, c| unsafe {
        (f.enter_initialization_mode)(c, FMI3_FALSE, 0.0, 0.0, FMI3_FALSE, 0.0)
    });
    expect_error("enterInitializationMode twice", r, "illegal call sequence");
    let r = misuse(&fmu, s, false, |_, c| unsafe {
        (f.enter_initialization_mode)(c, FMI3_FALSE, 0.0, 1.0, FMI3_TRUE, 0.5)
    });
    expect_error("stopTime before startTime", r, "stopTime = 0.5");
    let r = misuse(&fmu, s, true, |_, c| unsafe { (f.enter_event_mode)(c) });
    expect_error("Event Mode", r, "hasEventMode=\"false\"");
    let r = misuse(&fmu, s, true, |_, c| unsafe { (f.enter_step_mode)(c) });
    expect_error("fmi3EnterStepMode in Step Mode", r, "state Step Mode");
    let r = misuse(&fmu, s, true, |_, c| unsafe { (f.set_time)(c, 1.0) });
    expect_error("a Model Exchange function", r, "belongs to Model Exchange");
    let r = misuse(&fmu, s, true, |_, c| unsafe {
        (f.activate_model_partition)(c, 0, 1.0)
    });
    expect_error(
        "a Scheduled Execution function",
        r,
        "belongs to Scheduled Execution",
    );
    let mut n = 0usize;
    let r = misuse(&fmu, s, true, |_, c| unsafe {
        (f.get_number_of_continuous_states)(c, &mut n)
    });
    expect_error("fmi3GetNumberOfContinuousStates", r, "Model Exchange");
    let r = misuse(&fmu, s, true, |_, c| unsafe {
        (f.get_directional_derivative)(
            c,
            &output,
            1,
            &input,
            1,
            value.as_ptr(),
            1,
            value.as_mut_ptr(),
            1,
        )
    });
    expect_error(
        "directional derivative",
        r,
        "providesDirectionalDerivatives",
    );
    let order = 1i32;
    let r = misuse(&fmu, s, true, |_, c| unsafe {
        (f.get_output_derivatives)(c, &output, 1, &order, value.as_mut_ptr(), 1)
    });
    expect_error("output derivatives", r, "maxOutputDerivativeOrder");
    let r = misuse(&fmu, s, true, |_, c| unsafe {
        (f.enter_configuration_mode)(c)
    });
    expect_error("configuration mode", r, "no structural parameters");
    let mut u = [0u8; 5];
    let mut next = 0.0f64;
    let r = misuse(&fmu, s, true, |_, c| unsafe {
        let [a, b2, c2, d, e] = u.each_mut().map(|x| x as *mut u8);
        (f.update_discrete_states)(c, a, b2, c2, d, e, &mut next)
    });
    expect_error("fmi3UpdateDiscreteStates", r, "illegal call sequence");
    let mut wide = [0i64; 1];
    let r = misuse(&fmu, s, true, |_, c| unsafe {
        (f.get_int64)(c, &output, 1, wide.as_mut_ptr(), 1)
    });
    expect_error("an Int64 read of a Float64", r, "not of type Int64");
    let mut narrow = [0f32; 1];
    let r = misuse(&fmu, s, true, |_, c| unsafe {
        (f.get_float32)(c, &unknown, 1, narrow.as_mut_ptr(), 1)
    });
    expect_error("Float32 read", r, "unknown value reference 999999");
    let mut text: [Fmi3String; 1] = [ptr::null()];
    let r = misuse(&fmu, s, true, |_, c| unsafe {
        (f.get_string)(c, &unknown, 1, text.as_mut_ptr(), 1)
    });
    expect_error("String read", r, "999999");
    let mut sizes = [0usize; 1];
    let mut binaries: [Fmi3Binary; 1] = [ptr::null()];
    let r = misuse(&fmu, s, true, |_, c| unsafe {
        (f.get_binary)(c, &unknown, 1, sizes.as_mut_ptr(), binaries.as_mut_ptr(), 1)
    });
    expect_error("Binary read", r, "999999");
    let mut clock = [0u8; 1];
    let r = misuse(&fmu, s, true, |_, c| unsafe {
        (f.get_clock)(c, &unknown, 1, clock.as_mut_ptr())
    });
    expect_error("Clock read outside Event Mode", r, "illegal call sequence");

    let category = c"noSuchCategory";
    let r = misuse(&fmu, s, true, |_, c| unsafe {
        (f.set_debug_logging)(c, FMI3_TRUE, 1, &category.as_ptr())
    });
    expect_error("unknown log category", r, "noSuchCategory");
    // A '%' in a message (here: in the category name echoed back) must come through as text.
    let percent = c"%s%n%x";
    let r = misuse(&fmu, s, true, |_, c| unsafe {
        (f.set_debug_logging)(c, FMI3_TRUE, 1, &percent.as_ptr())
    });
    expect_error("format characters in a message", r, "%s%n%x");

    // After an error the instance is Terminated: stepping is refused, reading is not, and
    // fmi3Reset (or restoring an FMU state) brings it back.
    let inst = fmu.instantiate("after-error");
    initialize(&fmu, &inst, &s.scenario).unwrap();
    let before_error = inst.get_state().unwrap();
    assert!(inst.do_step(0.0, -1.0).is_err());
    assert_error(&inst.do_step(0.0, 1e-3).unwrap_err(), "state Terminated");
    inst.get_f64(&[output]).unwrap();
    inst.set_state(&before_error).unwrap();
    inst.do_step(0.0, 1e-3).unwrap();
    inst.free_state(before_error).unwrap();
    assert!(inst.do_step(0.5, 1e-3).is_err());
    inst.reset().unwrap();
    initialize(&fmu, &inst, &s.scenario).unwrap();
    inst.do_step(0.0, 1e-3).unwrap();
    // fmi3Terminate: legal once, in Step Mode.
    inst.terminate().unwrap();
    assert_error(&inst.terminate().unwrap_err(), "state Terminated");
}

pub fn instantiation_checks_its_arguments(s: &Subject) {
    let fmu = Fmu::load(&Fmi3::package(s.fmu));
    let log = |r: Result<Instance, Vec<crate::fmi3_host::Message>>| match r {
        Ok(_) => panic!("instantiated"),
        Err(messages) => {
            assert!(
                messages.iter().all(|m| m.status == FMI3_ERROR),
                "{messages:?}"
            );
            messages.into_iter().map(|m| m.message).collect::<Vec<_>>()
        }
    };
    let token = fmu.md.instantiation_token.clone();
    let logged =
        log(fmu.instantiate_with("wrong", "{00000000-0000-0000-0000-000000000000}", false));
    assert!(
        logged
            .iter()
            .any(|m| m.contains("does not match this FMU's")),
        "{logged:?}"
    );
    let logged = log(fmu.instantiate_with("events", &token, true));
    assert!(
        logged.iter().any(|m| m.contains("eventModeUsed = true")),
        "{logged:?}"
    );
    let logged = log(fmu.instantiate_with("   ", &token, false));
    assert!(
        logged.iter().any(|m| m.contains("instanceName")),
        "{logged:?}"
    );

    let f = fmu.f();
    let sink = std::sync::Arc::new(crate::fmi3_host::Log::default());
    let env = std::sync::Arc::as_ptr(&sink).cast_mut().cast::<c_void>();
    let name = c"me";
    let vr = 0u32;
    unsafe {
        assert!((f.instantiate_model_exchange)(
            name.as_ptr(),
            name.as_ptr(),
            ptr::null(),
            FMI3_FALSE,
            FMI3_FALSE,
            env,
            Some(crate::fmi3_host::log_message),
        )
        .is_null());
        assert!((f.instantiate_scheduled_execution)(
            name.as_ptr(),
            name.as_ptr(),
            ptr::null(),
            FMI3_FALSE,
            FMI3_FALSE,
            env,
            Some(crate::fmi3_host::log_message),
            None,
            None,
            None,
        )
        .is_null());
        // Intermediate variables requested: this FMU has none.
        let token_c = std::ffi::CString::new(token.clone()).unwrap();
        assert!((f.instantiate_co_simulation)(
            name.as_ptr(),
            token_c.as_ptr(),
            ptr::null(),
            FMI3_FALSE,
            FMI3_FALSE,
            FMI3_FALSE,
            FMI3_FALSE,
            &vr,
            1,
            env,
            Some(crate::fmi3_host::log_message),
            None,
        )
        .is_null());
        // Without a logger: refused without a crash.
        assert!((f.instantiate_co_simulation)(
            name.as_ptr(),
            ptr::null(),
            ptr::null(),
            FMI3_FALSE,
            FMI3_FALSE,
            FMI3_FALSE,
            FMI3_FALSE,
            ptr::null(),
            0,
            ptr::null_mut(),
            None,
            None,
        )
        .is_null());
        assert_eq!(
            std::ffi::CStr::from_ptr((f.get_version)()).to_str(),
            Ok("3.0")
        );
    }
    let messages: Vec<String> = sink.messages().into_iter().map(|m| m.message).collect();
    assert_eq!(messages.len(), 3, "{messages:?}");
    // The token given is wrong: a Model Exchange FMU says so, a Co-Simulation-only one
    // says it has no Model Exchange at all.
    let me_refusal = if fmu.md.model_exchange.is_some() {
        "does not match this FMU's"
    } else {
        "does not implement Model Exchange"
    };
    assert!(messages[0].contains(me_refusal), "{messages:?}");
    assert!(
        messages[1].contains("does not implement Scheduled Execution"),
        "{messages:?}"
    );
    assert!(
        messages[2].contains("requiredIntermediateVariables names value reference 0"),
        "{messages:?}"
    );
}

pub(super) fn foreign_pointers_are_refused(s: &Subject) {
    let fmu = Fmu::load(&Fmi3::package(s.fmu));
    let f = fmu.f();
    let mut not_an_instance = [0u64; 64];
    let bogus = not_an_instance.as_mut_ptr().cast::<c_void>();
    let (mut b, mut last) = ([0u8; 3], 0.0f64);
    unsafe {
        for c in [ptr::null_mut(), bogus] {
            let [p0, p1, p2] = b.each_mut().map(|x| x as *mut u8);
            assert_eq!(
                (f.do_step)(c, 0.0, 1e-3, FMI3_TRUE, p0, p1, p2, &mut last),
                FMI3_ERROR
            );
            assert_eq!((f.terminate)(c), FMI3_ERROR);
        }
        (f.free_instance)(bogus);
        (f.free_instance)(ptr::null_mut());
    }
    assert!(
        not_an_instance.iter().all(|&w| w == 0),
        "a foreign pointer was written through"
    );

    let inst = fmu.instantiate("states");
    initialize(&fmu, &inst, &s.scenario).unwrap();
    let c = inst.c;
    unsafe {
        assert_eq!((f.set_fmu_state)(c, bogus), FMI3_ERROR);
        let mut slot: Fmi3FmuState = bogus;
        assert_eq!((f.get_fmu_state)(c, &mut slot), FMI3_ERROR);
        assert_eq!(slot, bogus);
    }
    assert!(not_an_instance.iter().all(|&w| w == 0));
    // A state of one instance restores into another instance of the same FMU (the standard
    // allows it), but not a freed one.
    let other = fmu.instantiate("other");
    initialize(&fmu, &other, &s.scenario).unwrap();
    let state = inst.get_state().unwrap();
    other.set_state(&state).unwrap();
    let address = state.0;
    inst.free_state(state).unwrap();
    assert_eq!(unsafe { (f.set_fmu_state)(other.c, address) }, FMI3_ERROR);
}

/// The out-arguments of a failed step still say where the instance is.
pub fn failed_step_reports_the_time_reached(s: &Subject) {
    let fmu = Fmu::load(&Fmi3::package(s.fmu));
    let inst = fmu.instantiate("failing");
    initialize(&fmu, &inst, &s.scenario).unwrap();
    inst.do_step(0.0, 0.25).unwrap();
    let mut o = StepOutcome {
        event_handling_needed: 9,
        terminate_simulation: 9,
        early_return: 9,
        last_successful_time: f64::NAN,
    };
    let status = unsafe {
        (inst.f().do_step)(
            inst.c,
            7.0,
            0.25,
            FMI3_FALSE,
            &mut o.event_handling_needed,
            &mut o.terminate_simulation,
            &mut o.early_return,
            &mut o.last_successful_time,
        )
    };
    assert_eq!(status, FMI3_ERROR);
    assert_eq!(
        o,
        StepOutcome {
            event_handling_needed: FMI3_FALSE,
            terminate_simulation: FMI3_FALSE,
            early_return: FMI3_FALSE,
            last_successful_time: 0.25,
        }
    );
}

/// Capturing into an existing FMU state overwrites it in place, at the same address.
pub fn capturing_into_an_existing_state_reuses_it(s: &Subject) {
    let fmu = Fmu::load(&Fmi3::package(s.fmu));
    let inst = fmu.instantiate("state");
    initialize(&fmu, &inst, &s.scenario).unwrap();
    advance(&fmu, &inst, &s.scenario, 0, 2).unwrap();
    let mut reused = inst.get_state().unwrap();
    let address = reused.0;
    let status = unsafe { (inst.f().get_fmu_state)(inst.c, &mut reused.0) };
    assert_eq!((status, reused.0), (FMI3_OK, address));
    inst.free_state(reused).unwrap();
}

/// Same model, same format, same GUID, other layer: the FMI 2.0 twin's serialized state is
/// refused by the name of its fields.
pub fn the_fmi2_twins_state_is_refused(s: &Subject) {
    let fmu = Fmu::load(&Fmi3::package(s.fmu));
    let twin = crate::load(s.fmu);
    let mut two = crate::instantiate(&twin, "fmi2");
    crate::initialize(&twin, &mut two, &s.scenario).unwrap();
    let state2 = two.get_fmu_state().unwrap();
    let bytes2 = two.serialize_fmu_state(&state2).unwrap();
    two.free_fmu_state(state2).unwrap();
    let err = fmu
        .instantiate("target")
        .deserialize(&bytes2)
        .err()
        .unwrap();
    assert_error(
        &err,
        "'fmi.machineState' where 'fmi3.machineState' was expected",
    );
}
