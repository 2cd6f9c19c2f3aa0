//! FMUs that cannot run on this machine (binaries for another platform only, an empty
//! `binaries/linux64`, a library the binary needs that is not installed) are refused by
//! `cosim run` with one `error:` line that names the `.fmu` (not the directory it was
//! unpacked into) and says why, and no results file; `cosim info` still describes them.
//!
//! The binary of the last case is tests/c/no_libm.c, compiled with the C compiler (`$CC`,
//! else `cc`) against a library that is then removed.

#![cfg(all(target_os = "linux", target_env = "gnu"))]
// Test helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

const SOURCE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/c/no_libm.c");

const MODEL_DESCRIPTION: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="no_libm" guid="{no-libm-test}">
  <CoSimulation modelIdentifier="no_libm"/>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="0" causality="output"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1" dependencies=""/></Outputs></ModelStructure>
</fmiModelDescription>
"#;

/// `NAME.fmu` in `dir` holding the model description and `files` (archive path, content).
fn package(dir: &Path, name: &str, files: &[(&str, Vec<u8>)]) -> PathBuf {
    let path = dir.join(format!("{name}.fmu"));
    let mut zip = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
    let options = zip::write::SimpleFileOptions::default();
    zip.start_file("modelDescription.xml", options).unwrap();
    zip.write_all(MODEL_DESCRIPTION.as_bytes()).unwrap();
    for (entry, content) in files {
        if entry.ends_with('/') {
            zip.add_directory(*entry, options).unwrap();
        } else {
            zip.start_file(*entry, options).unwrap();
            zip.write_all(content).unwrap();
        }
    }
    zip.finish().unwrap();
    path
}

/// Runs the FMU and returns its one error line, after checking everything else about it.
fn refusal(fmu: &Path) -> String {
    let out_dir = tempfile::tempdir().unwrap();
    let out = out_dir.path().join("r.csv");
    let done = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .arg("run")
        .arg(fmu)
        .args(["--stop", "1", "--step", "0.1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr).into_owned();
    assert!(!done.status.success(), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "one line: {stderr:?}");
    assert!(stderr.starts_with("error: "), "{stderr}");
    let shown = fmu.display().to_string();
    assert!(
        stderr.contains(&shown),
        "the FMU's path {shown} not in {stderr}"
    );
    assert!(
        !stderr.contains("cosim-fmu-"),
        "the unpack directory shown: {stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    let left: Vec<_> = std::fs::read_dir(out_dir.path()).unwrap().collect();
    assert!(left.is_empty(), "no output file may be left: {left:?}");
    stderr.trim_end().to_owned()
}

#[test]
fn windows_only_binaries_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = package(
        dir.path(),
        "WindowsOnly",
        &[
            ("binaries/win64/no_libm.dll", b"MZ".to_vec()),
            ("binaries/win32/no_libm.dll", b"MZ".to_vec()),
        ],
    );
    let line = refusal(&fmu);
    assert!(
        line.contains("binaries/linux64/no_libm.so is missing"),
        "{line}"
    );
    assert!(
        line.ends_with("binaries/ contains: win32/no_libm.dll, win64/no_libm.dll"),
        "{line}"
    );
}

#[test]
fn an_empty_linux64_folder_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = package(
        dir.path(),
        "EmptyLinux",
        &[("binaries/linux64/", Vec::new())],
    );
    let line = refusal(&fmu);
    assert!(
        line.contains("binaries/linux64/no_libm.so is missing"),
        "{line}"
    );
    assert!(line.ends_with("binaries/ contains: nothing"), "{line}");
}

#[test]
fn a_library_that_is_not_installed_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let cc = || Command::new(std::env::var_os("CC").unwrap_or_else(|| "cc".into()));
    // A stand-in for a runtime the machine lacks (libgfortran, say): built, linked
    // against, then gone.
    let stub_c = dir.path().join("absent.c");
    std::fs::write(&stub_c, "int cosim_absent_runtime(void) { return 0; }\n").unwrap();
    let stub = dir.path().join("libcosim_absent_runtime.so.1");
    let built = cc()
        .args([
            "-shared",
            "-fPIC",
            "-Wl,-soname,libcosim_absent_runtime.so.1",
            "-o",
        ])
        .arg(&stub)
        .arg(&stub_c)
        .output()
        .expect("a C compiler ($CC or cc) is a prerequisite");
    assert!(built.status.success(), "{built:?}");
    std::os::unix::fs::symlink(&stub, dir.path().join("libcosim_absent_runtime.so")).unwrap();
    let so = dir.path().join("no_libm.so");
    let built = cc()
        .args(["-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-o"])
        .arg(&so)
        .arg(SOURCE)
        .arg(format!("-L{}", dir.path().display()))
        .args(["-Wl,--no-as-needed", "-lcosim_absent_runtime"])
        .output()
        .unwrap();
    assert!(built.status.success(), "{built:?}");
    std::fs::remove_file(&stub).unwrap();

    let fmu = package(
        dir.path(),
        "NeedsAbsentRuntime",
        &[("binaries/linux64/no_libm.so", std::fs::read(&so).unwrap())],
    );
    let line = refusal(&fmu);
    let binary = format!("{}/binaries/linux64/no_libm.so", fmu.display());
    assert_eq!(
        line,
        format!(
            "error: cannot load FMU binary {binary}: libcosim_absent_runtime.so.1: cannot \
             open shared object file: No such file or directory"
        )
    );
}

#[test]
fn info_describes_an_fmu_whose_binary_cannot_load_here() {
    // `cosim info` reads the archive only: a Windows-only FMU and one whose Linux library is
    // no ELF file are described, with the platforms there and why nothing would load.
    let dir = tempfile::tempdir().unwrap();
    let windows = package(
        dir.path(),
        "WindowsOnly",
        &[("binaries/win64/no_libm.dll", b"MZ".to_vec())],
    );
    let corrupt = package(
        dir.path(),
        "Corrupt",
        &[("binaries/linux64/no_libm.so", b"not a library".to_vec())],
    );
    for (fmu, platforms, binary) in [
        (
            &windows,
            "platforms: win64",
            "binary for this machine: none: FMU binary ",
        ),
        (&corrupt, "platforms: linux64", "binary for this machine: "),
    ] {
        let done = Command::new(env!("CARGO_BIN_EXE_cosim"))
            .arg("info")
            .arg(fmu)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&done.stdout);
        assert!(
            done.status.success(),
            "{}",
            String::from_utf8_lossy(&done.stderr)
        );
        assert!(
            stdout.starts_with("model no_libm (FMI 2.0, modelIdentifier no_libm"),
            "{stdout}"
        );
        assert!(stdout.lines().any(|l| l == platforms), "{stdout}");
        assert!(stdout.lines().any(|l| l.starts_with(binary)), "{stdout}");
        assert!(stdout.lines().any(|l| l.starts_with("  y ")), "{stdout}");
        assert!(!stdout.contains("cosim-fmu-"), "{stdout}");
    }
}
