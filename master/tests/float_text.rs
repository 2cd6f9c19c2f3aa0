//! `float_text::push` writes what `format!("{x:?}")` writes, so results files stay byte for
//! byte what they were: on every value of the runs results files hold, on values built to be
//! ties (where ryu's own digits differ), and on random doubles. The ignored test runs 10^8
//! random doubles: `cargo test --release -p master --test float_text -- --ignored`.

// Test helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::PathBuf;

use master::algorithm::{self, Algorithm, Experiment, Observer, Values};
use master::float_text;
use master::importer::InstanceOptions;
use master::session::LoadedSystem;
use master::sweep::SplitMix64;

/// Compares `x` with `{:?}`; `scratch` and `expected` are reused, as the writer reuses its
/// buffer.
fn check(x: f64, scratch: &mut Vec<u8>, expected: &mut String) {
    use std::fmt::Write as _;
    scratch.clear();
    expected.clear();
    float_text::push(scratch, x);
    write!(expected, "{x:?}").unwrap();
    assert_eq!(
        std::str::from_utf8(scratch).unwrap(),
        expected.as_str(),
        "bits {:#018x}",
        x.to_bits()
    );
}

/// Checks `count` random bit patterns; returns how many of them ryu alone writes otherwise
/// than `{:?}` (ties, and the layout of `1e-5 <= |x| < 1e-4`).
fn random_bit_patterns(count: u64, seed: u64) -> u64 {
    let mut stream = SplitMix64(seed);
    let (mut scratch, mut expected) = (Vec::new(), String::new());
    let mut ryu = ryu::Buffer::new();
    let mut ryu_differs = 0;
    for _ in 0..count {
        let x = f64::from_bits(stream.next_u64());
        check(x, &mut scratch, &mut expected);
        if ryu.format(x) != expected {
            ryu_differs += 1;
        }
    }
    ryu_differs
}

#[test]
fn random_bit_patterns_are_written_as_debug_writes_them() {
    let ryu_differs = random_bit_patterns(1_000_000, 1);
    eprintln!("{ryu_differs} of 10^6 random bit patterns differ from ryu's own text");
}

/// Values as a simulation's results hold them: angles, torques, times on a grid, errors
/// near zero, of both signs, over the magnitudes a result reaches.
#[test]
fn random_values_of_typical_ranges_are_written_as_debug_writes_them() {
    let mut stream = SplitMix64(2);
    let (mut scratch, mut expected) = (Vec::new(), String::new());
    for _ in 0..300_000 {
        let scale = 10f64.powi((stream.next_u64() % 40) as i32 - 20);
        let x = (stream.unit() - 0.5) * scale;
        check(x, &mut scratch, &mut expected);
        check(x as f32 as f64, &mut scratch, &mut expected);
    }
    for k in 0..=200_000u32 {
        for h in [1e-3, 1e-2, 2e-3, 0.1, 1e-5] {
            check(f64::from(k) * h, &mut scratch, &mut expected);
        }
    }
}

/// Values with few significand bits at every binary exponent, where an exact value is
/// shortest or nearly so.
#[test]
fn short_significands_at_every_exponent_are_written_as_debug_writes_them() {
    let mut stream = SplitMix64(3);
    let (mut scratch, mut expected) = (Vec::new(), String::new());
    for biased in 0u64..2047 {
        for bits in 0u32..=52 {
            for _ in 0..3 {
                let fraction = if bits == 0 {
                    0
                } else {
                    (stream.next_u64() >> (64 - bits)) << (52 - bits)
                };
                let x = f64::from_bits((biased << 52) | fraction);
                check(x, &mut scratch, &mut expected);
                check(-x, &mut scratch, &mut expected);
            }
        }
    }
}

/// Ties: `x = m 2^-(j+1)` with `m` odd is exactly `(2D + 1) 10^-j / 2` for
/// `2D + 1 = m 5^j`, halfway between `D 10^-j` and `(D + 1) 10^-j`; where those are the
/// shortest candidates, `{:?}` takes the upper and ryu the even one. Every tie is of this
/// form with `j` in 1..=25 (`2D + 1 < 2 10^17` bounds `m 5^j`), so this sweeps all their
/// kinds. It also proves it meets ties: ryu alone writes many of them differently.
#[test]
fn ties_are_written_as_debug_writes_them() {
    let mut stream = SplitMix64(5);
    let (mut scratch, mut expected) = (Vec::new(), String::new());
    let mut ryu = ryu::Buffer::new();
    let (mut tried, mut ryu_differs) = (0u64, 0u64);
    for j in 1i32..=25 {
        let bound = 2e17 / 5f64.powi(j);
        for bits in 1u32..=53 {
            if 2f64.powi(bits as i32 - 1) >= bound {
                break;
            }
            for _ in 0..500 {
                let m = ((stream.next_u64() >> (64 - bits)) | (1 << (bits - 1)) | 1) as f64;
                if m >= bound {
                    continue;
                }
                let x = m * 2f64.powi(-(j + 1));
                for y in [x, -x] {
                    check(y, &mut scratch, &mut expected);
                    tried += 1;
                    if !(1e-5..1e-4).contains(&y.abs()) && ryu.format(y) != expected {
                        ryu_differs += 1;
                    }
                }
            }
        }
    }
    assert!(
        ryu_differs * 50 > tried,
        "{ryu_differs} of {tried} differ from ryu: the sweep no longer meets ties"
    );
    eprintln!("{ryu_differs} of {tried} tie candidates differ from ryu's own text");
}

/// Every value of the results of the runs `cosim` makes of the project's system: each
/// parameter set, both coupling algorithms, h = 1 ms over 10 s.
#[test]
fn every_value_of_the_arm_systems_results_is_written_as_debug_writes_it() {
    let dir = std::env::var_os("COSIM_FMU_DIR").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/fmu"),
        PathBuf::from,
    );
    let ssp = dir.join("ArmControl.ssp");
    assert!(
        ssp.is_file(),
        "{} is missing: run `cargo xtask fmus` first to build and package the FMUs",
        ssp.display()
    );
    struct Checked {
        scratch: Vec<u8>,
        expected: String,
        values: u64,
    }
    impl Observer for Checked {
        fn record(&mut self, time: f64, values: &Values) -> std::io::Result<()> {
            for &x in std::iter::once(&time).chain(&values.real) {
                check(x, &mut self.scratch, &mut self.expected);
                self.values += 1;
            }
            Ok(())
        }
    }
    let mut checked = Checked {
        scratch: Vec::new(),
        expected: String::new(),
        values: 0,
    };
    for set in ["fig4", "fig5", "fig6", "fig7"] {
        let loaded = LoadedSystem::open(&ssp, Some(set), &[]).unwrap();
        for algorithm in [Algorithm::GaussSeidel, Algorithm::Jacobi] {
            let mut slaves = loaded.instantiate(&InstanceOptions::default()).unwrap();
            let experiment = Experiment {
                start: 0.0,
                stop: 10.0,
                step: 1e-3,
            };
            algorithm::run(
                &loaded.system,
                &mut slaves,
                &experiment,
                algorithm,
                &mut checked,
            )
            .unwrap();
        }
    }
    // 8 runs of 10001 rows of time and 16 outputs.
    assert_eq!(checked.values, 8 * 10_001 * 17);
}

#[test]
#[ignore = "10^8 doubles: a minute in release"]
fn a_hundred_million_random_bit_patterns() {
    let ryu_differs = random_bit_patterns(100_000_000, 4);
    eprintln!("{ryu_differs} of 10^8 random bit patterns differ from ryu's own text");
}
