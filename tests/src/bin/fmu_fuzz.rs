//! `fmu_fuzz VERSION FMU SEED CALLS`: one batch of call-sequence fuzzing of the packaged FMU
//! `target/fmu/FMU` through the FMI VERSION (2 or 3) API (`fmu_tests::call_fuzz` or
//! `fmu_tests::call_fuzz3`), in its own process so that a crash or a hang is reported by the
//! parent with the seed that reproduces it. Prints one line of counts on success; on a
//! violation prints it, with the last calls, to stderr and exits with status 1.

use std::process::ExitCode;

use fmu_tests::call_fuzz::{fmi2 as call_fuzz, fmi3 as call_fuzz3};
use fmu_tests::rng::parse_u64;
use fmu_tests::{fmi3_host, load};

/// "calls N ok N error N discard N instances N steps N", or the violation.
fn batch(version: &str, fmu: &str, seed: u64, calls: usize) -> Result<String, String> {
    match version {
        "2" => {
            let target = call_fuzz::Target::new(load(fmu));
            let s = call_fuzz::Fuzzer::new(&target, seed).run(calls)?;
            Ok(format!(
                "calls {} ok {} error {} discard {} instances {} steps {}",
                s.calls, s.ok, s.error, s.discard, s.instances, s.steps_ok
            ))
        }
        // FMI 3.0 FMUs without Event Mode have no asynchronous step, so no fmi3Discard.
        "3" => {
            let target = call_fuzz3::Target::new(fmi3_host::Fmu::load(fmu));
            let s = call_fuzz3::Fuzzer::new(&target, seed).run(calls)?;
            Ok(format!(
                "calls {} ok {} error {} discard 0 instances {} steps {}",
                s.calls, s.ok, s.error, s.instances, s.steps_ok
            ))
        }
        other => Err(format!("VERSION {other} is not 2 or 3")),
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [version, fmu, seed, calls] = args.as_slice() else {
        eprintln!("usage: fmu_fuzz VERSION FMU SEED CALLS");
        return ExitCode::from(2);
    };
    let (Some(seed), Ok(calls)) = (parse_u64(seed), calls.parse::<usize>()) else {
        eprintln!("fmu_fuzz: SEED {seed} and CALLS {calls} must be integers");
        return ExitCode::from(2);
    };
    match batch(version, fmu, seed, calls) {
        Ok(counts) => {
            println!("{counts}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("fmu_fuzz {version} {fmu} seed {seed:#x}: {e}");
            ExitCode::FAILURE
        }
    }
}
