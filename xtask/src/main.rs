//! `cargo xtask <task>`: the project's commands (README.md, docs/architecture.md), so that a fresh
//! clone needs nothing but Rust, a C compiler and Python 3.

mod bench;
mod build_tools;
mod demo;
mod memcheck;
mod package;
mod python;
mod rust_fmi;

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

const USAGE: &str = "\
usage: cargo xtask <task>

tasks:
  fmus    build (release) and package target/fmu/TwoLinkArm.fmu, target/fmu/BacksteppingSMC.fmu,
          target/fmu/ArmControl.ssp, their FMI 3.0 twins under target/fmu/fmi3/, and the
          test-only FMUs under target/fmu/test/ (FMI 3.0 ones under target/fmu/test/fmi3/)
  test    every check: cargo fmt --check, cargo clippy -D warnings, the FMUs, cargo test
          --workspace, valgrind memcheck of both FMUs and a short cosim run (as `memcheck`), and
          the Python checks against fmpy (in a virtual environment created
          under target/venv on first use, with the pinned versions of tests/python/requirements.txt)
  demo    the paper's experiments fig4..fig7 run by cosim (release) on the packaged FMUs at
          h = 1 ms for 10 s, then out/fig4.csv..fig7.csv, out/summary.md (results, claims,
          coupling-error and robustness tables), every figure as PNG and SVG, and out/index.html
  bench   the performance comparison on the paper's system: cosim's step loop, the whole cosim
          run command, the monolithic simulation, fmpy's FMU2Slave master and simulate_ssp, the
          rust-fmi host, cosim sweep on 1 and all cores, --isolate; chains of 1 to 256 test
          FMUs against libcosim (libcosimpy, from xtask/bench-requirements.txt) and fmpy; peak
          RSS of 10^4 and 10^6 steps; ratios (medians, min, max) to out/bench.md.
          `bench model-exchange`: only cosim's Model Exchange runs against fmpy's (VanDerPol,
          BouncingBall, the arm), to out/bench-model-exchange.md. `bench hosting`: only
          `cosim run` against a bare C host making the same FMI calls (10^6 steps of fig6),
          to out/bench-hosting.md. `bench step-cost`: only the FMUs' step part by part
          against the monolithic twin's, in callgrind's instruction counts, to
          out/bench-step-cost.md. `bench isolate-adaptive`: only `cosim run --isolate
          --adaptive` against `--isolate` over the same points, to
          out/bench-isolate-adaptive.md
  tools   check the tools that building the ode crate (SUNDIALS' CVODE) needs, cmake and
          libclang, installing the missing ones with apt-get when run as root (test, memcheck,
          demo and bench do this first)
  help    this text
";

pub type TaskResult = Result<(), String>;

fn main() -> ExitCode {
    let task = std::env::args().nth(1).unwrap_or_default();
    // `bench SECTION`: one section of the bench alone.
    let section = std::env::args().nth(2);
    let result = match task.as_str() {
        "fmus" => package::fmus(),
        "tools" => build_tools::ensure(),
        "test" => test(),
        "memcheck" => build_tools::ensure().and_then(|()| memcheck::check()),
        "bench" => build_tools::ensure().and_then(|()| bench::bench(section.as_deref())),
        "bench-measure" => bench::measure(section.as_deref()),
        "demo" => build_tools::ensure().and_then(|()| demo::demo()),
        "help" | "--help" | "-h" => {
            print!("{USAGE}");
            Ok(())
        }
        other => Err(format!("unknown task '{other}'\n\n{USAGE}")),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("xtask {task}: error: {message}");
            ExitCode::FAILURE
        }
    }
}

/// The workspace root (xtask lives one level below it).
pub fn root() -> PathBuf {
    let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    manifest.parent().map(Path::to_path_buf).unwrap_or(manifest)
}

pub fn cargo() -> Command {
    let mut c = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    c.current_dir(root());
    c
}

/// The directory cargo builds into (`CARGO_TARGET_DIR`, a config's `build.target-dir`, or the
/// workspace's `target/`), as `cargo metadata` reports it: the binaries a task runs are
/// taken from there, so that they are the ones its own build just made.
pub fn target_dir() -> Result<PathBuf, String> {
    static DIR: std::sync::OnceLock<Result<PathBuf, String>> = std::sync::OnceLock::new();
    DIR.get_or_init(|| {
        let mut metadata = cargo();
        metadata.args(["metadata", "--format-version", "1", "--no-deps"]);
        let out = metadata
            .output()
            .map_err(|e| format!("cannot start {metadata:?}: {e}"))?;
        if !out.status.success() {
            return Err(format!(
                "{metadata:?} failed: {}",
                String::from_utf8_lossy(&out.stderr).trim()
            ));
        }
        json_string(&String::from_utf8_lossy(&out.stdout), "target_directory")
            .map(PathBuf::from)
            .ok_or_else(|| format!("{metadata:?} reported no target_directory"))
    })
    .clone()
}

/// The string value of the first member `key` of a JSON text (xtask has no JSON parser;
/// cargo writes a path with the escapes `\\`, `\"` and `\uXXXX`).
fn json_string(text: &str, key: &str) -> Option<String> {
    let start = text.find(&format!("\"{key}\":\""))? + key.len() + 4;
    let mut chars = text[start..].chars();
    let mut value = String::new();
    loop {
        match chars.next()? {
            '"' => return Some(value),
            '\\' => match chars.next()? {
                'u' => {
                    let hex: String = chars.by_ref().take(4).collect();
                    value.push(char::from_u32(u32::from_str_radix(&hex, 16).ok()?)?);
                }
                'n' => value.push('\n'),
                't' => value.push('\t'),
                other => value.push(other),
            },
            c => value.push(c),
        }
    }
}

/// Runs a command to completion, failing with the command line if it fails.
pub fn run(mut command: Command) -> TaskResult {
    let shown = format!("{command:?}");
    eprintln!("xtask: running {shown}");
    let status = command
        .status()
        .map_err(|e| format!("cannot start {shown}: {e}"))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("{shown} failed ({status})"))
    }
}

fn test() -> TaskResult {
    let mut fmt = cargo();
    fmt.args(["fmt", "--all", "--check"]);
    run(fmt)?;
    // Before anything builds the ode crate, whose sundials-sys runs cmake and bindgen.
    build_tools::ensure()?;
    let mut clippy = cargo();
    clippy.args([
        "clippy",
        "--workspace",
        "--all-targets",
        "--",
        "-D",
        "warnings",
    ]);
    run(clippy)?;
    package::fmus()?;
    let mut tests = cargo();
    tests.args(["test", "--workspace"]);
    run(tests)?;
    memcheck::check()?;
    rust_fmi::build()?;
    python::checks()
}

#[cfg(test)]
mod tests {
    use super::json_string;

    #[test]
    fn a_json_string_member_is_read_with_its_escapes() {
        let text = r#"{"packages":[],"target_directory":"/a \"b\"\\c\u00e9","version":1}"#;
        assert_eq!(
            json_string(text, "target_directory").as_deref(),
            Some("/a \"b\"\\cé")
        );
        assert_eq!(json_string(text, "workspace_root"), None);
        assert_eq!(
            json_string(r#"{"target_directory":"unterminated"#, "target_directory"),
            None
        );
    }
}
