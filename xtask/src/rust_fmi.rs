//! The rust-fmi host of the cross-checks (tests/rust-fmi-host): a crate of its own, outside
//! the workspace and with its own target directory, because the `fmi` crate's build runs
//! bindgen, which needs libclang; the FMUs and the master never do. `cargo xtask test`
//! builds it before pytest, whose tests/python/test_rust_fmi_host.py runs it.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::{root, run, TaskResult};

const INSTALL: &str = "apt-get update && apt-get install -y libclang-dev";

pub fn host_dir() -> PathBuf {
    root().join("tests").join("rust-fmi-host")
}

/// Where clang-sys (bindgen's loader) looks for libclang when LIBCLANG_PATH is unset,
/// in the places Debian, Ubuntu and Fedora put it.
fn libclang_found() -> bool {
    if std::env::var_os("LIBCLANG_PATH").is_some() {
        return true;
    }
    let mut dirs: Vec<PathBuf> = [
        "/usr/lib",
        "/usr/lib64",
        "/usr/local/lib",
        "/usr/lib/x86_64-linux-gnu",
        "/usr/lib/aarch64-linux-gnu",
    ]
    .iter()
    .map(PathBuf::from)
    .collect();
    if let Ok(entries) = std::fs::read_dir("/usr/lib") {
        dirs.extend(
            entries
                .flatten()
                .map(|e| e.path())
                .filter(|p| {
                    p.file_name()
                        .is_some_and(|n| n.to_string_lossy().starts_with("llvm"))
                })
                .map(|p| p.join("lib")),
        );
    }
    dirs.iter().any(|d| has_libclang(d))
}

fn has_libclang(dir: &Path) -> bool {
    std::fs::read_dir(dir).is_ok_and(|entries| {
        entries.flatten().any(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            name.starts_with("libclang")
                && name.contains(".so")
                && !name.starts_with("libclang-cpp")
        })
    })
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
}

/// Installs libclang when it is missing and this process may (root with apt-get);
/// otherwise fails with the command to run.
pub fn ensure_libclang() -> TaskResult {
    if libclang_found() {
        return Ok(());
    }
    let apt = Path::new("/usr/bin/apt-get").exists();
    if !(is_root() && apt) {
        return Err(format!(
            "the rust-fmi host needs libclang (bindgen), which is not installed; run \
             `sudo sh -c '{INSTALL}'` (or set LIBCLANG_PATH to the directory holding \
             libclang.so) and run again"
        ));
    }
    eprintln!("xtask: libclang is missing; installing it with `{INSTALL}`");
    let mut update = Command::new("apt-get");
    update.arg("update");
    run(update)?;
    let mut install = Command::new("apt-get");
    install
        .args(["install", "-y", "libclang-dev"])
        .env("DEBIAN_FRONTEND", "noninteractive");
    run(install)?;
    if libclang_found() {
        Ok(())
    } else {
        Err(format!("`{INSTALL}` ran but no libclang.so was found"))
    }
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
    ensure_libclang()?;
    run(host_cargo(&["fmt", "--check"]))?;
    let mut clippy = host_cargo(&["clippy", "--release", "--locked"]);
    clippy.args(["--", "-D", "warnings"]);
    run(clippy)?;
    run(host_cargo(&["build", "--release", "--locked"]))
}
