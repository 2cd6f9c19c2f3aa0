//! Call-sequence fuzzing of both FMUs, FMI 2.0 and FMI 3.0, through their C API, in batches,
//! each in a child process (`fmu_fuzz`), so that a crash or a hang is reported with the
//! seed that reproduces it. One driver (`fmu_tests::call_fuzz`) runs each version's calls
//! against that version's model of the standard's state table (`call_fuzz::fmi2` with
//! `fmu_tests::fmi_model`, `call_fuzz::fmi3` with `fmu_tests::fmi3_model`): the calls and the
//! tables differ.
//!
//! `FMU_FUZZ_CALLS` (per FMU, default 425 000) and `FMU_FUZZ_SEED` (base seed, default
//! fixed so that CI is reproducible) change the run. The arm's Model Exchange calls are
//! fuzzed in process (`call_fuzz::me`, against `fmu_tests::me_model`), `FMU_FUZZ_ME_CALLS`
//! per version.

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use fmu_tests::fmu_path;
use fmu_tests::rng::{count_from_env, seed_from_env};
use fmu_tests::version::Version;

const BATCH: usize = 25_000;
/// Far above the ~0.2 s a batch takes: only a hang gets here.
const HANG: Duration = Duration::from_secs(120);

/// Each version's base seed, apart so that the two never replay the same sequence.
fn base_seed<V: Version>() -> u64 {
    match V::NUMBER {
        2 => 0x5eed_0000_0000_0000,
        _ => 0x5eed_3000_0000_0000,
    }
}

fn fuzz<V: Version>(name: &str, salt: u64) {
    let fmu = &V::package(name);
    let version = V::NUMBER.to_string();
    assert!(
        fmu_path(fmu).exists(),
        "{fmu} is missing: run `cargo xtask fmus` first"
    );
    // 17 batches: since fmi3FreeInstance counts as a call, as fmi2FreeInstance did, a batch
    // of FMI 3.0 holds fewer sessions than the 16 batches of 400 000 calls gave.
    let total = count_from_env("FMU_FUZZ_CALLS", 425_000);
    let base = seed_from_env("FMU_FUZZ_SEED", base_seed::<V>() ^ salt);
    let batches = total.div_ceil(BATCH).max(1);
    let mut calls = 0usize;
    let mut sessions = 0usize;
    let mut steps = 0usize;
    for i in 0..batches {
        let seed = base.wrapping_add(i as u64);
        let reproduce = format!(
            "cargo run -p fmu-tests --bin fmu_fuzz -- {version} {fmu} {seed:#x} {BATCH}  (FMU_FUZZ_TRACE=1 prints each step)"
        );
        let mut child = Command::new(env!("CARGO_BIN_EXE_fmu_fuzz"))
            .args([&version, fmu, &format!("{seed:#x}"), &BATCH.to_string()])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // The FMU logs every error to stderr: drain it while waiting, or the pipe fills.
        let mut err_pipe = child.stderr.take().unwrap();
        let drain = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = err_pipe.read_to_string(&mut s);
            s
        });
        let started = Instant::now();
        let status = loop {
            if let Some(status) = child.try_wait().unwrap() {
                break Some(status);
            }
            if started.elapsed() > HANG {
                child.kill().unwrap();
                child.wait().unwrap();
                break None;
            }
            std::thread::sleep(Duration::from_millis(5));
        };
        let mut out = String::new();
        child
            .stdout
            .take()
            .unwrap()
            .read_to_string(&mut out)
            .unwrap();
        let err = drain.join().unwrap();
        let report: String = err
            .lines()
            .filter(|l| !l.starts_with('['))
            .collect::<Vec<_>>()
            .join("\n");
        match status {
            None => {
                panic!("{fmu} seed {seed:#x}: hung (killed after {HANG:?})\nreproduce: {reproduce}")
            }
            Some(s) if !s.success() => panic!(
                "{fmu} seed {seed:#x}: {} \n{report}\nreproduce: {reproduce}",
                match s.code() {
                    Some(c) => format!("exit status {c}"),
                    None => format!("killed by a signal (crash): {s}"),
                }
            ),
            Some(_) => {}
        }
        // "calls N ok N error N discard N instances N steps N"
        let numbers: Vec<usize> = out
            .split_whitespace()
            .filter_map(|w| w.parse().ok())
            .collect();
        assert_eq!(numbers.len(), 6, "unexpected batch summary {out:?}");
        calls += numbers[0];
        sessions += numbers[4];
        steps += numbers[5];
        assert!(
            numbers[1] > 0 && numbers[2] > 0,
            "{fmu} seed {seed:#x}: a batch needs both accepted and refused calls: {out}"
        );
    }
    eprintln!("{fmu}: {calls} fuzzed calls in {batches} batches ({sessions} sessions, {steps} successful steps), base seed {base:#x}");
    assert!(calls >= total, "{calls} calls < {total}");
    assert!(
        steps > batches * 100,
        "only {steps} successful steps: the fuzzer hardly ran the model"
    );
}

fn two_link_arm_survives_random_call_sequences<V: Version>() {
    fuzz::<V>("TwoLinkArm.fmu", 1);
}

fn backstepping_smc_survives_random_call_sequences<V: Version>() {
    fuzz::<V>("BacksteppingSMC.fmu", 2);
}

fmu_tests::cases!(
    two_link_arm_survives_random_call_sequences(),
    backstepping_smc_survives_random_call_sequences(),
);

/// The arm's Model Exchange calls, both versions, in process (`fmu_tests::call_fuzz::me`):
/// `FMU_FUZZ_ME_CALLS` per version (default 100 000) from `FMU_FUZZ_SEED` (the same default
/// base as above, apart per version).
#[test]
fn two_link_arm_model_exchange_survives_random_call_sequences() {
    use fmu_tests::me_host::Api;
    let total = count_from_env("FMU_FUZZ_ME_CALLS", 100_000);
    for (api, salt) in [(Api::Fmi2, 0xe2u64), (Api::Fmi3, 0xe3)] {
        let base = seed_from_env("FMU_FUZZ_SEED", 0x5eed_e000_0000_0000 ^ salt);
        let batches = total.div_ceil(BATCH).max(1);
        let (mut calls, mut ok, mut error, mut sessions) = (0, 0, 0, 0);
        for i in 0..batches {
            let seed = base.wrapping_add(i as u64);
            let stats = fmu_tests::call_fuzz::me::fuzz(api, seed, BATCH.min(total))
                .unwrap_or_else(|e| panic!("{api:?} Model Exchange, seed {seed:#x}: {e}"));
            calls += stats.calls;
            ok += stats.ok;
            error += stats.error;
            sessions += stats.instances;
        }
        eprintln!("TwoLinkArm {api:?} Model Exchange: {calls} fuzzed calls ({ok} OK, {error} refused, {sessions} sessions), base seed {base:#x}");
        assert!(
            calls >= total && ok > calls / 10 && error > calls / 20,
            "{calls} {ok} {error}"
        );
    }
}
