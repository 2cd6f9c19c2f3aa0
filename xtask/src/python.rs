//! The Python side of `cargo xtask test`: a virtual environment under target/venv with the
//! pinned fmpy, then pytest over tests/python.

use std::path::PathBuf;
use std::process::Command;

use crate::{root, run, TaskResult};

fn venv() -> PathBuf {
    root().join("target").join("venv")
}

pub fn venv_python() -> PathBuf {
    venv().join("bin").join("python")
}

/// Creates the environment on first use and re-installs when the requirements change.
pub fn ensure_venv() -> TaskResult {
    let requirements = root().join("tests").join("python").join("requirements.txt");
    let wanted = std::fs::read_to_string(&requirements)
        .map_err(|e| format!("cannot read {}: {e}", requirements.display()))?;
    let stamp = venv().join("installed-requirements.txt");
    if venv_python().exists() && std::fs::read_to_string(&stamp).ok().as_deref() == Some(&wanted) {
        return Ok(());
    }
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let mut create = Command::new(&python);
    create.args(["-m", "venv"]).arg(venv());
    if run(create).is_err() {
        return Err(format!(
            "could not create a virtual environment with `{python} -m venv`; on Debian or Ubuntu \
             install it with `apt-get install python3-venv` and run again"
        ));
    }
    let mut pip = Command::new(venv_python());
    pip.args(["-m", "pip", "install", "--disable-pip-version-check", "-r"])
        .arg(&requirements);
    run(pip)?;
    std::fs::write(&stamp, wanted).map_err(|e| format!("cannot write {}: {e}", stamp.display()))
}

/// Installs the Python module (python/) into the environment the way its README says,
/// `pip install ./python`, built by the maturin of the pinned requirements (no build
/// isolation: nothing is fetched at build time) with cargo's `profile` (`dev` shares the
/// master's build with the tests; `release` for the benchmark).
pub fn install_module(profile: &str) -> TaskResult {
    let bin = venv().join("bin");
    // maturin's build backend runs the `maturin` command of the environment.
    let path = match std::env::var_os("PATH") {
        Some(p) => std::env::join_paths(std::iter::once(bin).chain(std::env::split_paths(&p)))
            .map_err(|e| format!("cannot extend PATH: {e}"))?,
        None => bin.into_os_string(),
    };
    let mut pip = Command::new(venv_python());
    pip.current_dir(root())
        .env("PATH", path)
        .env("MATURIN_PEP517_ARGS", format!("--profile {profile}"))
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
            "--no-build-isolation",
            "--no-deps",
            "--force-reinstall",
            "./python",
        ]);
    run(pip)
}

pub fn checks() -> TaskResult {
    ensure_venv()?;
    install_module("dev")?;
    // The binaries the checks run, as just built and where cargo put them
    // (tests/python/binaries.py builds them itself when pytest runs by hand).
    let mut build = crate::cargo();
    build.args(["build", "-p", "cosim", "--bin", "cosim"]);
    run(build)?;
    let cosim = crate::target_dir()?.join("debug").join("cosim");
    let host = crate::rust_fmi::host_dir()
        .join("target")
        .join("release")
        .join("rust-fmi-host");
    let mut pytest = Command::new(venv_python());
    pytest.env("COSIM_BIN", cosim).env("RUST_FMI_HOST", host);
    // -rs: a skipped check (the FMU corpus absent beside the checkout) says why, in one line.
    pytest
        .current_dir(root())
        .args(["-m", "pytest", "-q", "-rs", "tests/python"]);
    run(pytest)
}
