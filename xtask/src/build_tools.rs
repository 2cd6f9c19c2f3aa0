//! The tools that building needs beyond Rust and a C compiler: cmake (the `ode` crate's
//! CVODE is SUNDIALS built from the sources vendored in `sundials-sys`) and libclang (bindgen,
//! for `sundials-sys` and the rust-fmi host's `fmi` crate). Both are checked before the first
//! cargo command that may build them, so a missing one is one line naming what to install
//! instead of a build script's panic in the middle of cmake's output.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::{run, TaskResult};

/// SUNDIALS 7.1's `cmake_minimum_required`.
const CMAKE_MINIMUM: (u32, u32) = (3, 18);

/// The cmake the `cmake` crate runs: `$CMAKE`, else `cmake` on the PATH.
fn cmake_program() -> std::ffi::OsString {
    std::env::var_os("CMAKE").unwrap_or_else(|| "cmake".into())
}

/// `cmake version 3.25.1` -> (3, 25).
fn cmake_version(text: &str) -> Option<(u32, u32)> {
    let version = text.lines().next()?.strip_prefix("cmake version ")?;
    let mut parts = version.trim().split('.');
    let major = parts.next()?.parse().ok()?;
    let minor = parts
        .next()?
        .chars()
        .take_while(char::is_ascii_digit)
        .collect::<String>()
        .parse()
        .ok()?;
    Some((major, minor))
}

fn cmake_found() -> bool {
    Command::new(cmake_program())
        .arg("--version")
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| cmake_version(&String::from_utf8_lossy(&o.stdout)))
        .is_some_and(|v| v >= CMAKE_MINIMUM)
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

/// The Debian packages of the tools that are missing.
fn missing() -> Vec<&'static str> {
    let mut packages = Vec::new();
    if !cmake_found() {
        packages.push("cmake");
    }
    if !libclang_found() {
        packages.push("libclang-dev");
    }
    packages
}

/// Installs what is missing when this process may (root with apt-get), in one apt-get run;
/// otherwise fails with the command to run.
pub fn ensure() -> TaskResult {
    let packages = missing();
    if packages.is_empty() {
        return Ok(());
    }
    let list = packages.join(" ");
    let install = format!("apt-get update && apt-get install -y {list}");
    let (major, minor) = CMAKE_MINIMUM;
    if !(is_root() && Path::new("/usr/bin/apt-get").exists()) {
        return Err(format!(
            "building needs cmake >= {major}.{minor} and libclang (the ode crate's SUNDIALS, \
             bindgen); missing: {list}. Run `sudo sh -c '{install}'` (or set CMAKE to a \
             cmake, LIBCLANG_PATH to the directory holding libclang.so) and run again"
        ));
    }
    eprintln!("xtask: {list} missing; installing with `{install}`");
    let mut update = Command::new("apt-get");
    update.arg("update");
    run(update)?;
    let mut apt = Command::new("apt-get");
    apt.args(["install", "-y"])
        .args(&packages)
        .env("DEBIAN_FRONTEND", "noninteractive");
    run(apt)?;
    match missing().as_slice() {
        [] => Ok(()),
        still => Err(format!(
            "`{install}` ran but {} is still not usable (cmake >= {major}.{minor}, libclang.so)",
            still.join(" ")
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::cmake_version;

    #[test]
    fn the_cmake_version_is_read_from_its_first_line() {
        assert_eq!(
            cmake_version("cmake version 3.25.1\n\nCMake suite maintained"),
            Some((3, 25))
        );
        assert_eq!(cmake_version("cmake version 4.5.1-rc2\n"), Some((4, 5)));
        assert_eq!(cmake_version("cmake version 3.30rc1\n"), Some((3, 30)));
        assert_eq!(cmake_version("something else"), None);
    }
}
