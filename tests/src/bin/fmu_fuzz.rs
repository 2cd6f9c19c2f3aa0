//! `fmu_fuzz VERSION FMU SEED CALLS`: one batch of call-sequence fuzzing of the packaged FMU
//! `target/fmu/FMU` through the FMI VERSION (2 or 3) API (`fmu_tests::call_fuzz`), in its own
//! process so that a crash or a hang is reported by the parent with the seed that reproduces
//! it. Prints one line of counts on success; on a violation prints it, with the last calls, to
//! stderr and exits with status 1.

use std::process::ExitCode;

use fmu_tests::call_fuzz::{fuzz, Calls};
use fmu_tests::rng::parse_u64;
use fmu_tests::version::{Fmi2, Fmi3};

/// "calls N ok N error N discard N instances N steps N", or the violation.
fn batch<V: Calls>(fmu: &str, seed: u64, calls: usize) -> Result<String, String> {
    let s = fuzz::<V>(fmu, seed, calls)?;
    Ok(format!(
        "calls {} ok {} error {} discard {} instances {} steps {}",
        s.calls, s.ok, s.error, s.discard, s.instances, s.steps_ok
    ))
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
    let result = match version.as_str() {
        "2" => batch::<Fmi2>(fmu, seed, calls),
        "3" => batch::<Fmi3>(fmu, seed, calls),
        other => Err(format!("VERSION {other} is not 2 or 3")),
    };
    match result {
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
