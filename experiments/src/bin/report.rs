//! `report [--no-studies] [--system SSP] OUT_DIR SET...`: reads `OUT_DIR/SET.csv` (written by
//! `cosim run`) and writes the figures, their data, `summary.md` and `index.html` into
//! `OUT_DIR`. `cargo xtask demo` runs it in release after the co-simulations; `--no-studies`
//! leaves out the studies (coupling, robustness, anti-windup, adaptation rate), which are what
//! takes time; `--system` names the SSP the runs came from, whose parameter sets the settings
//! table shows; `--scenario NAME.csv` adds the figure of a run under a scenario written there.

use std::path::PathBuf;
use std::process::ExitCode;

use experiments::report::{self, Options};

const USAGE: &str =
    "usage: report [--no-studies] [--system SSP] [--scenario NAME.csv] OUT_DIR SET...";

fn main() -> ExitCode {
    let mut options = Options::default();
    let mut positional = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--no-studies" => options.studies = false,
            "--scenario" => match args.next() {
                Some(name) => options.scenario = Some(name),
                None => {
                    eprintln!(
                        "error: --scenario needs a CSV name in the output directory; {USAGE}"
                    );
                    return ExitCode::FAILURE;
                }
            },
            "--system" => match args.next() {
                Some(path) => options.system = Some(PathBuf::from(path)),
                None => {
                    eprintln!("error: --system needs a path; {USAGE}");
                    return ExitCode::FAILURE;
                }
            },
            "-h" | "--help" => {
                println!("{USAGE}");
                return ExitCode::SUCCESS;
            }
            _ => positional.push(arg),
        }
    }
    let Some((out, sets)) = positional.split_first() else {
        eprintln!("error: {USAGE}");
        return ExitCode::FAILURE;
    };
    if sets.is_empty() {
        eprintln!("error: {USAGE}");
        return ExitCode::FAILURE;
    }
    let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
    match report::write(&PathBuf::from(out), &sets, options) {
        Ok(written) => {
            eprintln!(
                "report: wrote {}, {} and {} figures",
                written.summary.display(),
                written.index.display(),
                written.figures.len()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
