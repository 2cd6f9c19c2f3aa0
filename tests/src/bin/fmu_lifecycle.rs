//! `fmu_lifecycle [CYCLES]`: the memory checks' workload.
//!
//! Without an argument (run under valgrind by `cargo xtask test`): loads each of our FMUs
//! through the importer, runs a full lifecycle with 100 steps, FMU-state capture,
//! serialization and restore, frees everything and exits.
//!
//! With CYCLES: warms up, then makes CYCLES instantiate/initialize/step/free cycles of each
//! FMU and prints `rss_growth_bytes N` (resident set size after minus before, from
//! /proc/self/statm), for `tests/tests/memory.rs`.

use std::process::ExitCode;

use fmu_tests::{advance, initialize, instantiate, load, Scenario};
use master::importer::Fmu;
use master::slave::Slave;

fn scenario(fmu: &str) -> Scenario<'static> {
    if fmu.starts_with("TwoLinkArm") {
        Scenario {
            parameters: &[("m2", 2.5)],
            inputs: &[("tau1", 3.0), ("tau2", -1.0)],
            outputs: &["q1", "q2", "dq1", "dq2", "x", "y"],
            step: 1e-3,
            steps: 100,
        }
    } else {
        Scenario {
            parameters: &[("k2", 20.0)],
            inputs: &[("q1", 0.5), ("q2", -0.5), ("dq1", 0.3), ("dq2", 0.5)],
            outputs: &["tau1", "tau2", "s1", "s2", "tau_d_hat1", "tau_d_hat2"],
            step: 1e-3,
            steps: 100,
        }
    }
}

fn lifecycle(fmu: &Fmu, name: &str) -> Result<(), String> {
    let s = scenario(name);
    let mut inst = instantiate(fmu, "lifecycle");
    initialize(fmu, &mut inst, &s).map_err(|e| e.to_string())?;
    advance(fmu, &mut inst, &s, 0, 50).map_err(|e| e.to_string())?;
    let state = inst.get_fmu_state().map_err(|e| e.to_string())?;
    let bytes = inst
        .serialize_fmu_state(&state)
        .map_err(|e| e.to_string())?;
    let first = advance(fmu, &mut inst, &s, 50, 50).map_err(|e| e.to_string())?;
    inst.set_fmu_state(&state).map_err(|e| e.to_string())?;
    inst.free_fmu_state(state).map_err(|e| e.to_string())?;
    let again = advance(fmu, &mut inst, &s, 50, 50).map_err(|e| e.to_string())?;
    if first != again {
        return Err(format!(
            "{name}: restoring an FMU state did not reproduce the run"
        ));
    }
    let restored = inst
        .deserialize_fmu_state(&bytes)
        .map_err(|e| e.to_string())?;
    inst.free_fmu_state(restored).map_err(|e| e.to_string())?;
    inst.terminate().map_err(|e| e.to_string())?;
    inst.reset().map_err(|e| e.to_string())?;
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

fn cycles(fmus: &[(Fmu, &str)], n: usize) -> Result<usize, String> {
    let cycle = |fmu: &Fmu, name: &str| -> Result<(), String> {
        let s = Scenario {
            steps: 1,
            ..scenario(name)
        };
        let mut inst = instantiate(fmu, "cycle");
        initialize(fmu, &mut inst, &s).map_err(|e| e.to_string())?;
        advance(fmu, &mut inst, &s, 0, 1).map_err(|e| e.to_string())?;
        let state = inst.get_fmu_state().map_err(|e| e.to_string())?;
        inst.free_fmu_state(state).map_err(|e| e.to_string())?;
        Ok(())
    };
    // Warm-up: the allocator's arenas and the loader's caches reach their steady size.
    for _ in 0..1000 {
        for (fmu, name) in fmus {
            cycle(fmu, name)?;
        }
    }
    let before = rss();
    for _ in 0..n {
        for (fmu, name) in fmus {
            cycle(fmu, name)?;
        }
    }
    Ok(rss().saturating_sub(before))
}

fn main() -> ExitCode {
    let names = ["TwoLinkArm.fmu", "BacksteppingSMC.fmu"];
    let fmus: Vec<(Fmu, &str)> = names.iter().map(|n| (load(n), *n)).collect();
    let result = match std::env::args().nth(1) {
        None => fmus
            .iter()
            .try_for_each(|(fmu, name)| lifecycle(fmu, name))
            .map(|()| println!("lifecycle ok: {}", names.join(", "))),
        Some(n) => match n.parse::<usize>() {
            Ok(n) => cycles(&fmus, n).map(|growth| println!("rss_growth_bytes {growth}")),
            Err(_) => Err(format!("CYCLES {n} is not a count")),
        },
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("fmu_lifecycle: {e}");
            ExitCode::FAILURE
        }
    }
}
