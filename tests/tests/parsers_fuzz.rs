//! Input fuzzing of our parsers with the seeded mutation engine of `fmu_tests::mutate` over
//! the checked-in corpus `tests/fuzz-corpus/`: the model-description reader, the SSD and SSV
//! readers, the `--param` parser, and the FMU-state deserializer through
//! `fmi2DeSerializeFMUstate` on a real instance. Each call runs under `catch_unwind`: a panic
//! fails the test, naming the input, which is saved under `target/fuzz-crashes/` for adding
//! to the corpus once fixed. Errors must be errors with a message.
//!
//! `PARSER_FUZZ_ITERATIONS` (per target, default 20 000) and `PARSER_FUZZ_SEED` change the run.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

use fmu_tests::mutate::mutate;
use fmu_tests::rng::{count_from_env, seed_from_env, Rng};
use fmu_tests::{initialize, instantiate, load, vr, Scenario};
use master::slave::Slave;

fn corpus(dir: &str) -> Vec<Vec<u8>> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz-corpus")
        .join(dir);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    let inputs: Vec<Vec<u8>> = files.iter().map(|f| std::fs::read(f).unwrap()).collect();
    assert!(!inputs.is_empty(), "empty corpus {}", path.display());
    inputs
}

/// Runs `parse` on every corpus input unmutated (must succeed) and on `iterations` mutants
/// (must not panic; an error must carry a message). Returns how many mutants were accepted.
fn fuzz<E: std::fmt::Display>(
    target: &str,
    salt: u64,
    parse: impl Fn(&str) -> Result<(), E>,
) -> usize {
    let inputs = corpus(target);
    for (i, input) in inputs.iter().enumerate() {
        if let Err(e) = parse(&String::from_utf8_lossy(input)) {
            panic!("{target}: corpus input {i} is not valid: {e}");
        }
    }
    let iterations = count_from_env("PARSER_FUZZ_ITERATIONS", 20_000);
    let seed = seed_from_env("PARSER_FUZZ_SEED", 0xf022_0000 ^ salt);
    let mut rng = Rng::new(seed);
    let mut accepted = 0;
    for i in 0..iterations {
        let base = rng.pick(&inputs).clone();
        let bytes = mutate(&mut rng, &base, &inputs);
        let text = String::from_utf8_lossy(&bytes);
        match catch_unwind(AssertUnwindSafe(|| parse(&text).map_err(|e| e.to_string()))) {
            Ok(Ok(())) => accepted += 1,
            Ok(Err(message)) => assert!(
                !message.trim().is_empty(),
                "{target}: an error without a message for mutant {i} (seed {seed:#x})"
            ),
            Err(_) => {
                let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/fuzz-crashes");
                std::fs::create_dir_all(&dir).unwrap();
                let file = dir.join(format!("{target}-{seed:#x}-{i}"));
                std::fs::write(&file, &bytes).unwrap();
                panic!(
                    "{target}: the parser panicked on mutant {i} (seed {seed:#x}), saved as {}",
                    file.display()
                );
            }
        }
    }
    eprintln!("{target}: {iterations} mutants (seed {seed:#x}), {accepted} accepted");
    accepted
}

#[test]
fn model_description_reader_survives_mutations() {
    fuzz("model-description", 1, |t| {
        model_description::ModelDescription::from_xml(t).map(|_| ())
    });
}

#[test]
fn ssd_reader_survives_mutations() {
    fuzz("ssd", 2, |t| {
        master::ssp::parse_ssd(t, "fuzz.ssd").map(|_| ())
    });
}

#[test]
fn ssv_reader_survives_mutations() {
    fuzz("ssv", 3, |t| {
        master::ssp::parse_ssv(t, "fuzz.ssv").map(|_| ())
    });
}

#[test]
fn param_argument_parser_survives_mutations() {
    fuzz("param", 4, |t| {
        master::system::parse_param_argument(t.trim_end_matches('\n')).map(|_| ())
    });
}

/// FNV-1a 64 (the state format's checksum), to re-seal a mutated state so that mutations
/// also reach the field decoder behind the checksum.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

fn reseal(bytes: &mut [u8]) {
    if bytes.len() >= 8 {
        let n = bytes.len() - 8;
        let sum = fnv1a(&bytes[..n]);
        bytes[n..].copy_from_slice(&sum.to_le_bytes());
    }
}

/// The frame of the state format (magic, minimum length, FNV-1a checksum), checked here
/// independently of the FMU: whether a mutant gets through to the field decoder.
fn reaches_decoder(bytes: &[u8]) -> bool {
    const MAGIC: &[u8] = b"FMI2RSTA";
    bytes.len() >= MAGIC.len() + 4 + 8 && bytes.starts_with(MAGIC) && {
        let (body, tail) = bytes.split_at(bytes.len() - 8);
        tail == fnv1a(body).to_le_bytes()
    }
}

/// What the FMU says when it refuses a state at the frame, before any field is read.
const FRAME_ERRORS: [&str; 3] = [
    "too short to be one",
    "does not start with the expected magic bytes",
    "fails its checksum",
];

/// The communication time a state holds: the real field `fmi.time` of the instance layer.
/// An accepted state has the header and field names of the valid one, so the field is found.
fn state_time(bytes: &[u8]) -> f64 {
    let mut key = 8u32.to_le_bytes().to_vec();
    key.extend_from_slice(b"fmi.time\x01");
    let at = bytes
        .windows(key.len())
        .position(|w| w == key)
        .expect("an accepted state has the field fmi.time")
        + key.len();
    f64::from_le_bytes(bytes[at..at + 8].try_into().unwrap())
}

/// Every call's outcome by status, for the report and the assertions.
#[derive(Default)]
struct Tally(std::collections::BTreeMap<(&'static str, String), usize>);

impl Tally {
    fn record<T>(&mut self, call: &'static str, result: &Result<T, master::slave::SlaveError>) {
        let status = match result {
            Ok(_) => "fmi2OK".to_string(),
            Err(e) => e.status.clone(),
        };
        *self.0.entry((call, status)).or_default() += 1;
    }

    fn count(&self, call: &str, status: &str) -> usize {
        self.0
            .iter()
            .filter(|((c, s), _)| *c == call && s == status)
            .map(|(_, n)| n)
            .sum()
    }
}

impl std::fmt::Display for Tally {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for ((call, status), n) in &self.0 {
            write!(f, "\n  {call}: {status} x {n}")?;
        }
        Ok(())
    }
}

/// Mutants of a valid serialized state through `fmi2DeSerializeFMUstate` of a real instance;
/// what it accepts is restored, read, stepped and read again. A panic inside the FMU is an
/// `fmi2Fatal` (caught at its boundary), and after one the importer refuses every call of
/// that library, so the first one fails the test, naming the mutant, which is saved under
/// `target/fuzz-crashes/`. Half the mutants are re-sealed with a valid checksum so that they
/// reach the field decoder; how many did is counted here, independently of the FMU, and
/// bounded below.
fn fuzz_state(fmu_name: &str, output: &str, salt: u64) {
    let fmu = load(fmu_name);
    let s = Scenario {
        parameters: &[],
        inputs: &[],
        outputs: &[],
        step: 1e-3,
        steps: 0,
    };
    let mut source = instantiate(&fmu, "source");
    initialize(&fmu, &mut source, &s).unwrap();
    source.do_step(0.0, 1e-3).unwrap();
    let state = source.get_fmu_state().unwrap();
    let valid = source.serialize_fmu_state(&state).unwrap();
    source.free_fmu_state(state).unwrap();
    assert!(reaches_decoder(&valid) && state_time(&valid) == 1e-3);
    let mut unsealed = valid.clone();
    unsealed[0] ^= 1;
    let mut sealed = unsealed.clone();
    reseal(&mut sealed);
    let out = vr(&fmu, output);
    let iterations = count_from_env("PARSER_FUZZ_ITERATIONS", 20_000);
    let seed = seed_from_env("PARSER_FUZZ_SEED", 0x57a7_e000 ^ salt);
    let mut rng = Rng::new(seed);
    let mut target = instantiate(&fmu, "target");
    let mut tally = Tally::default();
    let (mut reached, mut fresh) = (0usize, 0usize);
    for i in 0..iterations {
        let mut bytes = mutate(&mut rng, &valid, std::slice::from_ref(&valid));
        if rng.chance(0.5) {
            reseal(&mut bytes);
        }
        let mutant_reaches = reaches_decoder(&bytes);
        reached += usize::from(mutant_reaches);
        let fail = |what: &str, tally: &Tally| -> ! {
            let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/fuzz-crashes");
            std::fs::create_dir_all(&dir).unwrap();
            let file = dir.join(format!("{fmu_name}-state-{seed:#x}-{i}"));
            std::fs::write(&file, &bytes).unwrap();
            panic!(
                "{fmu_name}: mutant {i} (seed {seed:#x}, saved as {}): {what}\noutcomes so far:{tally}",
                file.display()
            )
        };
        let fatal = |e: Option<&master::slave::SlaveError>, tally: &Tally| {
            if let Some(e) = e.filter(|e| e.status.contains("fmi2Fatal")) {
                fail(&e.to_string(), tally);
            }
        };
        let result = target.deserialize_fmu_state(&bytes);
        tally.record("fmi2DeSerializeFMUstate", &result);
        fatal(result.as_ref().err(), &tally);
        let restored = match result {
            Ok(restored) => restored,
            Err(e) => {
                let at_frame = FRAME_ERRORS.iter().any(|m| e.message.contains(m));
                if e.status != "fmi2Error" || e.message.trim().is_empty() {
                    fail(
                        &format!("refused without fmi2Error and a message: {e}"),
                        &tally,
                    );
                }
                if at_frame == mutant_reaches {
                    fail(
                        &format!("the frame check here says {mutant_reaches}, the FMU said {e}"),
                        &tally,
                    );
                }
                continue;
            }
        };
        if !mutant_reaches {
            fail("accepted although its frame is broken", &tally);
        }
        // Whatever was accepted must behave: restore it, read, step, read.
        let set = target.set_fmu_state(&restored);
        tally.record("fmi2SetFMUstate", &set);
        fatal(set.as_ref().err(), &tally);
        if set.is_ok() {
            let mut v = [0.0];
            let read = target.get_real(&[out], &mut v);
            tally.record("fmi2GetReal", &read);
            fatal(read.as_ref().err(), &tally);
            if read.is_ok() && v[0].is_nan() {
                fail(&format!("restored, {output} = NaN with fmi2OK"), &tally);
            }
            let step = target.do_step(state_time(&bytes), 1e-3);
            tally.record("fmi2DoStep", &step);
            fatal(step.as_ref().err(), &tally);
            if step.is_ok() {
                let read = target.get_real(&[out], &mut v);
                tally.record("fmi2GetReal after fmi2DoStep", &read);
                fatal(read.as_ref().err(), &tally);
                if read.is_ok() && v[0].is_nan() {
                    fail(&format!("stepped, {output} = NaN with fmi2OK"), &tally);
                }
            }
        }
        let free = target.free_fmu_state(restored);
        tally.record("fmi2FreeFMUstate", &free);
        fatal(free.as_ref().err(), &tally);
        let reset = target.reset();
        tally.record("fmi2Reset", &reset);
        fatal(reset.as_ref().err(), &tally);
        if reset.is_err() {
            // An instance the restored state left unusable is replaced, so that the next
            // mutant meets a working one.
            target = instantiate(&fmu, "target");
            fresh += 1;
        }
    }
    let accepted = tally.count("fmi2DeSerializeFMUstate", "fmi2OK");
    eprintln!(
        "{fmu_name} state ({} bytes): {iterations} mutants (seed {seed:#x}), {reached} through \
         the frame to the field decoder, {accepted} accepted, {fresh} fresh instances:{tally}",
        valid.len()
    );
    // Each mutant is re-sealed with probability 1/2, and a re-sealed one fails the frame only
    // when a mutation reached the 8 magic bytes or cut it below 20 bytes: with a state of
    // several hundred bytes that is under 1 in 5, so at least 0.4 of all mutants reach the
    // decoder. The count is binomial with variance at most n/4; the bound is 4 standard
    // deviations below 0.4 n (for the default 20 000 mutants: 7717).
    let n = iterations as f64;
    let bound = (0.4 * n - 4.0 * (n / 4.0).sqrt()).max(0.0);
    assert!(
        reached as f64 >= bound,
        "{fmu_name}: only {reached} of {iterations} mutants reached the field decoder (bound {bound:.0})"
    );
    // Most of those the decoder refuses; the accepted ones (values changed, layout intact:
    // about 1 %) took the restore, read and step path above.
    assert!(
        iterations < 2000 || accepted > 0,
        "{fmu_name}: no mutant was accepted, so none was restored and stepped"
    );
    let wrong_magic = target.deserialize_fmu_state(&sealed);
    assert!(
        wrong_magic
            .as_ref()
            .is_err_and(|e| e.message.contains(FRAME_ERRORS[1])),
        "a state with a wrong magic but a valid checksum: {wrong_magic:?}"
    );
}

#[test]
fn plant_state_deserializer_survives_mutations() {
    fuzz_state("TwoLinkArm.fmu", "q1", 5);
}

#[test]
fn controller_state_deserializer_survives_mutations() {
    fuzz_state("BacksteppingSMC.fmu", "tau1", 6);
}

/// A small SSP archive built from the corpus: the SSD, a parameter set, and stand-ins for the
/// FMUs (opening an SSP reads its description and parameter sets; the FMUs are loaded later).
fn small_ssp() -> Vec<u8> {
    use std::io::Write;
    let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let deflated = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    let stored = deflated.compression_method(zip::CompressionMethod::Stored);
    let entries: [(&str, Vec<u8>, zip::write::SimpleFileOptions); 4] = [
        ("SystemStructure.ssd", corpus("ssd").remove(0), deflated),
        ("resources/fig6.ssv", corpus("ssv").remove(0), deflated),
        ("resources/TwoLinkArm.fmu", b"stand-in".to_vec(), stored),
        (
            "resources/BacksteppingSMC.fmu",
            b"stand-in".to_vec(),
            stored,
        ),
    ];
    for (name, bytes, options) in entries {
        zip.start_file(name, options).unwrap();
        zip.write_all(&bytes).unwrap();
    }
    zip.finish().unwrap().into_inner()
}

/// `Ssp::open` on corrupted archives: truncated, bit-flipped, spliced zips (directory,
/// local headers, deflate streams, CRCs). Fewer iterations than the text parsers: each one
/// writes a file and unpacks it.
#[test]
fn ssp_archive_reader_survives_mutations() {
    let base = small_ssp();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fuzz.ssp");
    std::fs::write(&path, &base).unwrap();
    master::ssp::Ssp::open(&path).expect("the unmutated archive must open");
    let iterations = count_from_env("PARSER_FUZZ_ITERATIONS", 20_000) / 4;
    let seed = seed_from_env("PARSER_FUZZ_SEED", 0xf022_0000 ^ 7);
    let mut rng = Rng::new(seed);
    let inputs = vec![base];
    let mut accepted = 0;
    for i in 0..iterations {
        let bytes = mutate(&mut rng, &inputs[0], &inputs);
        std::fs::write(&path, &bytes).unwrap();
        match catch_unwind(AssertUnwindSafe(|| {
            master::ssp::Ssp::open(&path)
                .map(|_| ())
                .map_err(|e| e.to_string())
        })) {
            Ok(Ok(())) => accepted += 1,
            Ok(Err(message)) => assert!(!message.trim().is_empty(), "mutant {i}: empty error"),
            Err(_) => {
                let crashes =
                    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/fuzz-crashes");
                std::fs::create_dir_all(&crashes).unwrap();
                let file = crashes.join(format!("ssp-archive-{seed:#x}-{i}"));
                std::fs::write(&file, &bytes).unwrap();
                panic!(
                    "Ssp::open panicked on mutant {i} (seed {seed:#x}), saved as {}",
                    file.display()
                );
            }
        }
    }
    eprintln!("ssp archive: {iterations} mutants (seed {seed:#x}), {accepted} accepted");
}
