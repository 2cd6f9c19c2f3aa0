//! `fmu_lifecycle VERSION [CYCLES]`: the memory checks' workload, for the FMI VERSION (2 or 3)
//! packages of our FMUs.
//!
//! Without CYCLES (run under valgrind by `cargo xtask memcheck`, once per version): loads each
//! FMU, runs a full lifecycle with 100 steps, FMU-state capture, serialization and restore, a
//! few refused calls and a refused instantiation (which allocate their messages); then the
//! arm's Model Exchange lifecycle (100 explicit Euler steps through the derivatives, FMU
//! states in Continuous-Time Mode, refused lengths and calls, the controller's refused Model
//! Exchange instantiation); frees everything and exits.
//!
//! With CYCLES: warms up, then makes CYCLES instantiate/initialize/step/free cycles of each
//! FMU and prints `rss_growth_bytes N` (resident set size after minus before, from
//! /proc/self/statm), for `tests/tests/memory.rs`.

use std::process::ExitCode;

use fmu_tests::me_host::{Api, Call, MeFmu};
use fmu_tests::version::{Fmi2, Fmi3, Version};
use fmu_tests::Scenario;
use plant_fmu::fmu::vr;

const FMUS: [&str; 2] = ["TwoLinkArm.fmu", "BacksteppingSMC.fmu"];

fn scenario<'a>(fmu: &str, outputs: &'a [&'a str]) -> Scenario<'a> {
    if fmu.contains("TwoLinkArm") {
        Scenario {
            parameters: &[("m2", 2.5)],
            inputs: &[("tau1", 3.0), ("tau2", -1.0)],
            outputs,
            step: 1e-3,
            steps: 100,
        }
    } else {
        Scenario {
            parameters: &[("k2", 20.0)],
            inputs: &[("q1", 0.5), ("q2", -0.5), ("dq1", 0.3), ("dq2", 0.5)],
            outputs,
            step: 1e-3,
            steps: 100,
        }
    }
}

/// The outputs a run records, with the independent variable where the version has one.
fn outputs<V: Version>(fmu: &V::Fmu, name: &str) -> Vec<&'static str> {
    let mut outputs = if name.contains("TwoLinkArm") {
        vec!["q1", "q2", "dq1", "dq2", "x", "y"]
    } else {
        vec!["tau1", "tau2", "s1", "s2", "tau_d_hat1", "tau_d_hat2"]
    };
    if V::variables(fmu).iter().any(|v| v.name == "time") {
        outputs.push("time");
    }
    outputs
}

fn lifecycle<V: Version>(name: &str) -> Result<(), String> {
    let fmu = V::load(&V::package(name));
    let outputs = outputs::<V>(&fmu, name);
    let s = scenario(name, &outputs);
    let text = |e: fmu_tests::version::Refused| e.to_string();
    let mut inst = V::instantiate(&fmu, "lifecycle");
    V::initialize(&fmu, &mut inst, &s).map_err(text)?;
    V::advance(&fmu, &mut inst, &s, 0, 50).map_err(text)?;
    let state = V::get_state(&mut inst).map_err(text)?;
    let bytes = V::serialize(&mut inst, &state).map_err(text)?;
    let first = V::advance(&fmu, &mut inst, &s, 50, 50).map_err(text)?;
    V::set_state(&mut inst, &state).map_err(text)?;
    V::free_state(&mut inst, state).map_err(text)?;
    let again = V::advance(&fmu, &mut inst, &s, 50, 50).map_err(text)?;
    if first != again {
        return Err(format!(
            "{name}: restoring an FMU state did not reproduce the run"
        ));
    }
    let restored = V::deserialize(&mut inst, &bytes).map_err(text)?;
    V::free_state(&mut inst, restored).map_err(text)?;
    // Refused calls: an unknown value reference, corrupt state bytes.
    let refused = [
        V::get_real(&mut inst, &[999_999]).is_err(),
        V::deserialize(&mut inst, &bytes[..bytes.len() / 2]).is_err(),
    ];
    if refused.contains(&false) {
        return Err(format!("{name}: a misuse was accepted"));
    }
    V::reset(&mut inst).map_err(text)?;
    V::initialize(&fmu, &mut inst, &s).map_err(text)?;
    V::advance(&fmu, &mut inst, &s, 0, 10).map_err(text)?;
    V::terminate(&mut inst).map_err(text)?;
    V::reset(&mut inst).map_err(text)?;
    // Refused instantiations allocate and free their logger too.
    if V::instantiates_with_token(&fmu, "wrong", "{0}") {
        return Err(format!("{name}: a wrong instantiation token was accepted"));
    }
    Ok(())
}

/// The arm integrated by the host: every Model Exchange call, the FMU states of Continuous-Time
/// Mode, and refusals (each allocates its message).
fn model_exchange_lifecycle(api: Api) -> Result<(), String> {
    let fmu = MeFmu::load(api, "TwoLinkArm.fmu");
    let inst = fmu
        .instantiate("me", true)
        .map_err(|log| format!("ME instantiation refused: {log:?}"))?;
    let ok = |what: &str, status: i32| {
        if status == 0 {
            Ok(())
        } else {
            Err(format!("{what} returned {status}: {:?}", inst.messages()))
        }
    };
    ok("set tau1", inst.set_real(vr::TAU1, 3.0))?;
    ok("enter initialization", inst.enter_initialization_mode(0.0))?;
    ok("exit initialization", inst.exit_initialization_mode())?;
    ok("update discrete states", inst.update_discrete_states().0)?;
    ok("enter continuous time", inst.enter_continuous_time_mode())?;
    let h = 1e-3;
    let (s, mut x) = inst.get_vector(Call::GetContinuousStates, 4);
    ok("get states", s)?;
    let mut saved = None;
    for k in 0..100 {
        ok("set time", inst.set_time(k as f64 * h))?;
        let (s, dx) = inst.get_vector(Call::GetDerivatives, 4);
        ok("get derivatives", s)?;
        for (xi, di) in x.iter_mut().zip(&dx) {
            *xi += h * di;
        }
        ok("set states", inst.set_states(&x))?;
        ok("completed step", inst.completed_integrator_step().0)?;
        if k == 50 {
            let (s, state) = inst.get_state();
            ok("get FMU state", s)?;
            saved = Some((state, x.clone()));
        }
    }
    let (state, at_50) = saved.ok_or("no FMU state was taken")?;
    let bytes = inst.serialize(state);
    ok("set FMU state", inst.set_state(state))?;
    if inst.get_vector(Call::GetContinuousStates, 4).1 != at_50 {
        return Err("restoring an FMU state did not restore the states".into());
    }
    ok("free FMU state", inst.free_state(state))?;
    let (s, copy) = inst.deserialize(&bytes);
    ok("deserialize", s)?;
    ok("free FMU state", inst.free_state(copy))?;
    let refused = [
        inst.get_vector(Call::GetDerivatives, 3).0,
        inst.do_step(0.0, h),
    ];
    if refused.contains(&0) {
        return Err("a Model Exchange misuse was accepted".into());
    }
    ok("reset", inst.reset())?;
    ok("enter initialization", inst.enter_initialization_mode(0.0))?;
    ok("exit initialization", inst.exit_initialization_mode())?;
    ok("terminate", inst.terminate())?;
    drop(inst);
    if MeFmu::load(api, "BacksteppingSMC.fmu")
        .instantiate("me", true)
        .is_ok()
    {
        return Err("the controller accepted a Model Exchange instantiation".into());
    }
    Ok(())
}

/// Resident set size in bytes (statm counts pages; the page size is the kernel's).
fn rss() -> usize {
    let statm = std::fs::read_to_string("/proc/self/statm").unwrap_or_default();
    let pages: usize = statm
        .split_whitespace()
        .nth(1)
        .and_then(|p| p.parse().ok())
        .unwrap_or(0);
    let page_kib: usize = std::fs::read_to_string("/proc/self/smaps")
        .unwrap_or_default()
        .lines()
        .find_map(|l| l.strip_prefix("KernelPageSize:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(4);
    pages * page_kib * 1024
}

fn cycles<V: Version>(n: usize) -> Result<usize, String> {
    let fmus: Vec<(V::Fmu, &str)> = FMUS.iter().map(|n| (V::load(&V::package(n)), *n)).collect();
    let cycle = |fmu: &V::Fmu, name: &str| -> Result<(), String> {
        let outputs = outputs::<V>(fmu, name);
        let s = Scenario {
            steps: 1,
            ..scenario(name, &outputs)
        };
        let text = |e: fmu_tests::version::Refused| e.to_string();
        let mut inst = V::instantiate(fmu, "cycle");
        V::initialize(fmu, &mut inst, &s).map_err(text)?;
        V::advance(fmu, &mut inst, &s, 0, 1).map_err(text)?;
        let state = V::get_state(&mut inst).map_err(text)?;
        V::free_state(&mut inst, state).map_err(text)?;
        Ok(())
    };
    // Warm-up: the allocator's arenas and the loader's caches reach their steady size.
    for _ in 0..1000 {
        for (fmu, name) in &fmus {
            cycle(fmu, name)?;
        }
    }
    let before = rss();
    for _ in 0..n {
        for (fmu, name) in &fmus {
            cycle(fmu, name)?;
        }
    }
    Ok(rss().saturating_sub(before))
}

fn workload<V: Version>(cycle_count: Option<&str>) -> Result<(), String> {
    match cycle_count {
        None => {
            FMUS.iter().try_for_each(|n| lifecycle::<V>(n))?;
            let api = if V::NUMBER == 2 { Api::Fmi2 } else { Api::Fmi3 };
            model_exchange_lifecycle(api)?;
            println!(
                "lifecycle ok: FMI {}: {}, and TwoLinkArm as Model Exchange",
                V::NUMBER,
                FMUS.join(", ")
            );
            Ok(())
        }
        Some(n) => match n.parse::<usize>() {
            Ok(n) => cycles::<V>(n).map(|growth| println!("rss_growth_bytes {growth}")),
            Err(_) => Err(format!("CYCLES {n} is not a count")),
        },
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let cycle_count = args.get(1).map(String::as_str);
    let result = match args.first().map(String::as_str) {
        Some("2") => workload::<Fmi2>(cycle_count),
        Some("3") => workload::<Fmi3>(cycle_count),
        _ => Err("usage: fmu_lifecycle VERSION [CYCLES], VERSION 2 or 3".into()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("fmu_lifecycle: {e}");
            ExitCode::FAILURE
        }
    }
}
