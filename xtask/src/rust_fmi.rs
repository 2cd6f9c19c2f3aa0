//! The rust-fmi host of the cross-checks (tests/rust-fmi-host): a crate of its own, outside
//! the workspace and with its own target directory, because the `fmi` crate's build runs
//! bindgen, which needs libclang (build_tools.rs sees to it). `cargo xtask test`
//! builds it before pytest, whose tests/python/test_rust_fmi_host.py runs it.

use std::path::PathBuf;
use std::process::Command;

use crate::{root, run, TaskResult};

pub fn host_dir() -> PathBuf {
    root().join("tests").join("rust-fmi-host")
}

fn host_cargo(args: &[&str]) -> Command {
    let dir = host_dir();
    let mut c = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    c.current_dir(&dir)
        .args(args)
        .arg("--manifest-path")
        .arg(dir.join("Cargo.toml"))
        .env("CARGO_TARGET_DIR", dir.join("target"));
    c
}

/// Formats-checks, lints and builds (release) tests/rust-fmi-host.
pub fn build() -> TaskResult {
    crate::build_tools::ensure()?;
    run(host_cargo(&["fmt", "--check"]))?;
    let mut clippy = host_cargo(&["clippy", "--release", "--locked"]);
    clippy.args(["--", "-D", "warnings"]);
    run(clippy)?;
    run(host_cargo(&["build", "--release", "--locked"]))
}
