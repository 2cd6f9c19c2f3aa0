//! TwoLinkArm as a Model Exchange FMU, FMI 2.0 and FMI 3.0, probed through the C API
//! (`fmu_tests::me_host`): the state machine of each standard (every Model Exchange call in
//! every state it can be tried in: refused with an error and a message naming the call where
//! the standard forbids it, accepted where it allows it), the array lengths, the interface
//! types kept apart, the derivatives against the physics the Co-Simulation step integrates,
//! and FMU states that carry the continuous states and the time.

use fmu_tests::me_host::{Api, Call, MeFmu, MeInstance};
use nalgebra::Vector2;
use plant_fmu::dynamics::ArmParameters;
use plant_fmu::fmu::vr;
use plant_fmu::integrator::{state_derivative, ArmState, Disturbance};

const OK: i32 = 0;
const ERROR: i32 = 3;
const APIS: [Api; 2] = [Api::Fmi2, Api::Fmi3];

/// The states of Model Exchange an instance is driven to for the probes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum At {
    Instantiated,
    Initialization,
    Event,
    ContinuousTime,
    Terminated,
}

const ALL_AT: [At; 5] = [
    At::Instantiated,
    At::Initialization,
    At::Event,
    At::ContinuousTime,
    At::Terminated,
];

/// Where each call is legal, as the standards' state tables say (FMI 2.0 section 3.2.3,
/// FMI 3.0 section 3.3), written out here rather than taken from the export layer.
fn legal(api: Api, call: Call) -> &'static [At] {
    use At::*;
    match (call, api) {
        (Call::EnterEventMode, Api::Fmi2) => &[Event, ContinuousTime],
        (Call::EnterEventMode, Api::Fmi3) => &[ContinuousTime],
        (Call::UpdateDiscreteStates, _) => &[Event],
        (Call::EnterContinuousTimeMode, _) => &[Event],
        (Call::CompletedIntegratorStep, _) => &[ContinuousTime],
        (Call::SetTime, _) => &[Event, ContinuousTime],
        (Call::SetContinuousStates, _) => &[ContinuousTime],
        (Call::GetDerivatives, Api::Fmi2) => &[Event, ContinuousTime, Terminated],
        (Call::GetEventIndicators | Call::GetContinuousStates, Api::Fmi2) => {
            &[Initialization, Event, ContinuousTime, Terminated]
        }
        (Call::GetNominals, Api::Fmi2) => &[Instantiated, Event, ContinuousTime, Terminated],
        (
            Call::GetDerivatives
            | Call::GetEventIndicators
            | Call::GetContinuousStates
            | Call::GetNominals,
            Api::Fmi3,
        ) => &[Initialization, Event, ContinuousTime, Terminated],
        (Call::ExitInitializationMode, _) => &[Initialization],
        (Call::Terminate, _) => &[Event, ContinuousTime],
        // A Co-Simulation call: never on a Model Exchange instance.
        (Call::DoStep, _) => &[],
    }
}

fn drive<'a>(fmu: &'a MeFmu, at: At) -> MeInstance<'a> {
    let inst = fmu.instantiate("probe", true).unwrap();
    let steps: &[fn(&MeInstance) -> i32] = match at {
        At::Instantiated => &[],
        At::Initialization => &[|i| i.enter_initialization_mode(0.0)],
        At::Event => &[
            |i| i.enter_initialization_mode(0.0),
            |i| i.exit_initialization_mode(),
        ],
        At::ContinuousTime => &[
            |i| i.enter_initialization_mode(0.0),
            |i| i.exit_initialization_mode(),
            |i| i.enter_continuous_time_mode(),
        ],
        At::Terminated => &[
            |i| i.enter_initialization_mode(0.0),
            |i| i.exit_initialization_mode(),
            |i| i.terminate(),
        ],
    };
    for step in steps {
        assert_eq!(step(&inst), OK, "driving to {at:?}: {:?}", inst.messages());
    }
    inst
}

/// The instance in Continuous-Time Mode at `t` with states `x` and the torques given.
fn continuous<'a>(fmu: &'a MeFmu, t: f64, x: [f64; 4], tau: [f64; 4]) -> MeInstance<'a> {
    let inst = drive(fmu, At::Event);
    for (r, v) in [vr::TAU1, vr::TAU2, vr::TAU_D1, vr::TAU_D2]
        .into_iter()
        .zip(tau)
    {
        assert_eq!(inst.set_real(r, v), OK, "{:?}", inst.messages());
    }
    assert_eq!(inst.enter_continuous_time_mode(), OK);
    assert_eq!(inst.set_time(t), OK);
    assert_eq!(inst.set_states(&x), OK, "{:?}", inst.messages());
    inst
}

fn physics(t: f64, x: [f64; 4], tau: [f64; 4]) -> [f64; 4] {
    let state = ArmState {
        q: Vector2::new(x[0], x[1]),
        dq: Vector2::new(x[2], x[3]),
    };
    let applied = Vector2::new(tau[0] + tau[2], tau[1] + tau[3]);
    let d = state_derivative(
        &ArmParameters::PAPER,
        &Disturbance::PAPER,
        t,
        &state,
        &applied,
    );
    [d.dq.x, d.dq.y, d.ddq.x, d.ddq.y]
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn assert_refused(inst: &MeInstance, status: i32, needles: &[&str], what: &str) {
    assert_eq!(status, ERROR, "{what}: {:?}", inst.messages());
    let messages = inst.messages();
    assert!(
        messages
            .iter()
            .any(|m| needles.iter().all(|n| m.contains(n))),
        "{what}: no message contains all of {needles:?}: {messages:?}"
    );
}

#[test]
fn every_call_is_refused_where_the_standard_forbids_it_and_accepted_where_it_allows_it() {
    for api in APIS {
        let fmu = MeFmu::load(api, "TwoLinkArm.fmu");
        let mut probed = 0;
        for at in ALL_AT {
            for call in Call::ALL {
                let inst = drive(&fmu, at);
                let status = inst.probe(call);
                let name = api.name(call);
                let what = format!("{name} in {at:?} ({api:?})");
                if legal(api, call).contains(&at) {
                    assert_eq!(status, OK, "{what}: {:?}", inst.messages());
                } else {
                    assert_refused(&inst, status, &[name], &what);
                }
                probed += 1;
            }
        }
        assert_eq!(probed, 65);
    }
}

#[test]
fn the_derivatives_are_the_physics_the_co_simulation_step_integrates() {
    // Bit for bit: the layer hands the model's state, inputs and time to the same function
    // the Runge-Kutta stages evaluate, so nothing may differ, not even rounding.
    let cases = [
        (0.7, [0.3, -0.2, 1.0, -0.5], [30.0, 5.0, -2.0, 0.25]),
        (0.0, [0.5, -0.5, 0.3, 0.5], [0.0; 4]),
        (12.5, [-2.0, 3.0, -4.0, 6.0], [-100.0, 40.0, 1e-3, -7.5]),
    ];
    for api in APIS {
        let fmu = MeFmu::load(api, "TwoLinkArm.fmu");
        for (t, x, tau) in cases {
            let inst = continuous(&fmu, t, x, tau);
            let (s, d) = inst.get_vector(Call::GetDerivatives, 4);
            assert_eq!(s, OK, "{:?}", inst.messages());
            let want = physics(t, x, tau);
            assert_eq!(bits(&d), bits(&want), "{api:?} t = {t}: {d:?} vs {want:?}");
            // The derivative variables read the same, and the states are what was set.
            let read = [vr::DER_Q1, vr::DER_Q2, vr::DER_DQ1, vr::DER_DQ2].map(|r| inst.get_real(r));
            assert!(read.iter().all(|(s, _)| *s == OK));
            assert_eq!(bits(&read.map(|(_, v)| v)), bits(&want));
            let (s, states) = inst.get_vector(Call::GetContinuousStates, 4);
            assert_eq!((s, bits(&states)), (OK, bits(&x)));
            let outputs = [vr::Q1, vr::Q2, vr::DQ1, vr::DQ2].map(|r| inst.get_real(r).1);
            assert_eq!(bits(&outputs), bits(&x));
            let (s, nominals) = inst.get_vector(Call::GetNominals, 4);
            assert_eq!((s, nominals), (OK, vec![1.0; 4]));
        }
        // The built-in disturbance is in them: with its amplitude at 0 the acceleration at a
        // time where sin is not 0 changes.
        let inst = drive(&fmu, At::Initialization);
        assert_eq!(inst.set_real(vr::DIST_A1, 0.0), OK);
        assert_eq!(inst.exit_initialization_mode(), OK);
        assert_eq!(inst.enter_continuous_time_mode(), OK);
        assert_eq!(inst.set_time(1.0), OK);
        let (_, without) = inst.get_vector(Call::GetDerivatives, 4);
        let with = physics(1.0, [0.5, -0.5, 0.3, 0.5], [0.0; 4]);
        assert_eq!(without[0].to_bits(), with[0].to_bits());
        assert!(
            (without[2] - with[2]).abs() > 1.0,
            "{without:?} vs {with:?}"
        );
    }
}

#[test]
fn initialization_shows_the_initial_state_parameters() {
    for api in APIS {
        let fmu = MeFmu::load(api, "TwoLinkArm.fmu");
        let inst = drive(&fmu, At::Instantiated);
        assert_eq!(inst.set_real(vr::Q1_0, 0.125), OK);
        assert_eq!(inst.enter_initialization_mode(0.0), OK);
        let (s, x) = inst.get_vector(Call::GetContinuousStates, 4);
        assert_eq!((s, x), (OK, vec![0.125, -0.5, 0.3, 0.5]));
        assert_eq!(inst.exit_initialization_mode(), OK);
        let (s, d) = inst.get_vector(Call::GetDerivatives, 4);
        assert_eq!(s, OK);
        assert_eq!(
            bits(&d),
            bits(&physics(0.0, [0.125, -0.5, 0.3, 0.5], [0.0; 4]))
        );
    }
}

#[test]
fn array_lengths_other_than_the_models_are_refused() {
    for api in APIS {
        let fmu = MeFmu::load(api, "TwoLinkArm.fmu");
        let n = match api {
            Api::Fmi2 => "nx",
            Api::Fmi3 => "nContinuousStates",
        };
        for call in [
            Call::GetDerivatives,
            Call::GetContinuousStates,
            Call::GetNominals,
        ] {
            for wrong in [0, 3, 5] {
                let inst = continuous(&fmu, 0.0, [0.0; 4], [0.0; 4]);
                let (s, out) = inst.get_vector(call, wrong);
                let what = format!("{} with {wrong}", api.name(call));
                assert_refused(
                    &inst,
                    s,
                    &[
                        api.name(call),
                        &format!("{n} = {wrong}"),
                        "4 continuous states",
                    ],
                    &what,
                );
                assert!(out.iter().all(|v| v.is_nan()), "{what} wrote {out:?}");
            }
            let inst = continuous(&fmu, 0.0, [0.0; 4], [0.0; 4]);
            let s = inst.get_vector_raw(call, std::ptr::null_mut(), 4);
            assert_refused(&inst, s, &[api.name(call), "NULL"], "NULL array");
        }
        for wrong in [3usize, 5] {
            let inst = continuous(&fmu, 0.0, [0.0; 4], [0.0; 4]);
            let x = vec![0.25; wrong];
            assert_refused(
                &inst,
                inst.set_states(&x),
                &[
                    api.name(Call::SetContinuousStates),
                    &format!("{n} = {wrong}"),
                ],
                "fmiXSetContinuousStates",
            );
        }
        // A refused set leaves the states as they were: checked before anything is written.
        let inst = continuous(&fmu, 0.0, [1.0, 2.0, 3.0, 4.0], [0.0; 4]);
        assert_refused(
            &inst,
            inst.set_states(&[0.0, f64::NAN, 0.0, 0.0]),
            &["state q2 = NaN is not finite"],
            "a NaN state",
        );
        assert_eq!(
            inst.get_vector(Call::GetContinuousStates, 4).1,
            vec![1.0, 2.0, 3.0, 4.0]
        );
        // No event indicators: 0 (with NULL) is right, anything else refused.
        let nz = match api {
            Api::Fmi2 => "ni = 1",
            Api::Fmi3 => "nEventIndicators = 1",
        };
        let inst = continuous(&fmu, 0.0, [0.0; 4], [0.0; 4]);
        assert_eq!(
            inst.get_vector_raw(Call::GetEventIndicators, std::ptr::null_mut(), 0),
            OK
        );
        let (s, _) = inst.get_vector(Call::GetEventIndicators, 1);
        assert_refused(&inst, s, &[nz, "0 event indicators"], "nz = 1");
        // Only continuous inputs in Continuous-Time Mode.
        let inst = continuous(&fmu, 0.0, [0.0; 4], [0.0; 4]);
        assert_eq!(inst.set_real(vr::TAU1, 1.0), OK);
        assert_refused(
            &inst,
            inst.set_real(vr::M1, 1.0),
            &["cannot set \"m1\""],
            "a parameter in Continuous-Time Mode",
        );
        let inst = continuous(&fmu, 0.0, [0.0; 4], [0.0; 4]);
        assert_refused(&inst, inst.set_time(f64::NAN), &["not finite"], "time NaN");
    }
}

#[test]
fn fmi3_counts_are_the_models() {
    let fmu = MeFmu::load(Api::Fmi3, "TwoLinkArm.fmu");
    for at in ALL_AT {
        let inst = drive(&fmu, at);
        assert_eq!(inst.number_of("fmi3GetNumberOfContinuousStates"), (OK, 4));
        assert_eq!(inst.number_of("fmi3GetNumberOfEventIndicators"), (OK, 0));
    }
    let cs = fmu.instantiate("cs", false).unwrap();
    let (s, _) = cs.number_of("fmi3GetNumberOfContinuousStates");
    assert_refused(&cs, s, &["belongs to Model Exchange"], "on a CS instance");
}

#[test]
fn each_interface_type_refuses_the_others_calls() {
    for api in APIS {
        let fmu = MeFmu::load(api, "TwoLinkArm.fmu");
        let cs = fmu.instantiate("cs", false).unwrap();
        assert_eq!(cs.enter_initialization_mode(0.0), OK);
        assert_eq!(cs.exit_initialization_mode(), OK);
        for call in [
            Call::SetTime,
            Call::SetContinuousStates,
            Call::GetDerivatives,
            Call::GetContinuousStates,
            Call::GetNominals,
            Call::EnterContinuousTimeMode,
            Call::CompletedIntegratorStep,
        ] {
            let cs = fmu.instantiate("cs", false).unwrap();
            assert_eq!(cs.enter_initialization_mode(0.0), OK);
            assert_eq!(cs.exit_initialization_mode(), OK);
            assert_refused(
                &cs,
                cs.probe(call),
                &[api.name(call), "Co-Simulation instance", "Model Exchange"],
                "a Model Exchange call on a Co-Simulation instance",
            );
        }
        let me = drive(&fmu, At::Event);
        assert_refused(
            &me,
            me.do_step(0.0, 1e-3),
            &[
                api.name(Call::DoStep),
                "Model Exchange instance",
                "Co-Simulation",
            ],
            "a step on a Model Exchange instance",
        );
        // An FMU state of Continuous-Time Mode is no state of a Co-Simulation instance.
        let me = continuous(&fmu, 0.5, [0.1, 0.2, 0.3, 0.4], [0.0; 4]);
        let (s, state) = me.get_state();
        assert_eq!(s, OK);
        assert_refused(
            &cs,
            cs.set_state(state),
            &["another interface type"],
            "an ME state set on a CS instance",
        );
        assert_eq!(me.free_state(state), OK);
    }
    // The controller offers no Model Exchange.
    for api in APIS {
        let fmu = MeFmu::load(api, "BacksteppingSMC.fmu");
        let refused = fmu.instantiate("me", true).err().unwrap();
        assert!(
            refused
                .iter()
                .any(|m| m.contains("no <ModelExchange> element")),
            "{api:?}: {refused:?}"
        );
    }
}

#[test]
fn fmu_states_carry_the_continuous_states_and_the_time() {
    for api in APIS {
        let fmu = MeFmu::load(api, "TwoLinkArm.fmu");
        let (t, x, tau) = (0.3, [0.1, -0.2, 0.7, 1.5], [20.0, -3.0, 0.0, 1.0]);
        let inst = continuous(&fmu, t, x, tau);
        let before = inst.get_vector(Call::GetDerivatives, 4).1;
        let (s, saved) = inst.get_state();
        assert_eq!(s, OK);
        // Move everything the state holds: time, states, inputs.
        assert_eq!(inst.set_time(2.0), OK);
        assert_eq!(inst.set_states(&[1.0, 1.0, 1.0, 1.0]), OK);
        assert_eq!(inst.set_real(vr::TAU1, 0.0), OK);
        assert_ne!(
            bits(&inst.get_vector(Call::GetDerivatives, 4).1),
            bits(&before)
        );
        assert_eq!(inst.set_state(saved), OK);
        assert_eq!(
            bits(&inst.get_vector(Call::GetContinuousStates, 4).1),
            bits(&x)
        );
        assert_eq!(
            bits(&inst.get_vector(Call::GetDerivatives, 4).1),
            bits(&before)
        );
        // Still in Continuous-Time Mode: the states can be set, as there.
        assert_eq!(inst.set_states(&x), OK);
        // Serialized, into a fresh instance: the same derivatives, the same mode.
        let bytes = inst.serialize(saved);
        assert_eq!(inst.free_state(saved), OK);
        let other = fmu.instantiate("other", true).unwrap();
        let (s, copy) = other.deserialize(&bytes);
        assert_eq!(s, OK, "{:?}", other.messages());
        assert_eq!(other.set_state(copy), OK, "{:?}", other.messages());
        assert_eq!(
            bits(&other.get_vector(Call::GetDerivatives, 4).1),
            bits(&before)
        );
        assert_eq!(other.completed_integrator_step(), (OK, false));
        assert_eq!(other.free_state(copy), OK);
        // The event iteration asks for nothing: the arm has no discrete states.
        assert_eq!(other.enter_event_mode(), OK);
        assert_eq!(other.update_discrete_states(), (OK, false));
        assert_eq!(other.terminate(), OK);
        assert_eq!(other.reset(), OK);
        // Reset keeps the interface type: a Model Exchange instance again.
        assert_eq!(other.enter_initialization_mode(0.0), OK);
        assert_eq!(other.exit_initialization_mode(), OK);
        assert_eq!(other.enter_continuous_time_mode(), OK);
    }
}
