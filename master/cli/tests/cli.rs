//! `cosim` refuses bad arguments with one line on stderr, a non-zero exit and no output.

// Test helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::Command;

fn cosim(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn assert_one_line_error(args: &[&str], needle: &str) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.csv");
    let mut all: Vec<&str> = args.to_vec();
    let out_s = out.to_string_lossy().into_owned();
    all.extend(["--out", &out_s]);
    let (code, stderr) = cosim(&all);
    assert_ne!(code, 0, "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "one line: {stderr:?}");
    assert!(stderr.starts_with("error: "), "{stderr}");
    assert!(stderr.contains(needle), "{needle} not in {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert!(left.is_empty(), "no output file may be left: {left:?}");
}

#[test]
fn a_non_positive_step_is_refused_before_loading() {
    // The system does not exist: the step is judged first.
    assert_one_line_error(
        &["run", "nowhere.ssp", "--stop", "1", "--step", "0"],
        "step size",
    );
    assert_one_line_error(
        &["run", "nowhere.ssp", "--stop", "1", "--step", "-0.1"],
        "step size",
    );
}

#[test]
fn a_stop_before_the_start_is_refused_before_loading() {
    assert_one_line_error(
        &[
            "run",
            "nowhere.ssp",
            "--start",
            "2",
            "--stop",
            "1",
            "--step",
            "0.1",
        ],
        "after the start time",
    );
}

#[test]
fn a_missing_file_is_named() {
    assert_one_line_error(
        &["run", "nowhere.ssp", "--stop", "1", "--step", "0.1"],
        "nowhere.ssp",
    );
    let (code, stderr) = cosim(&["info", "nowhere.fmu"]);
    assert_ne!(code, 0);
    assert!(
        stderr.starts_with("error: ") && stderr.contains("nowhere.fmu"),
        "{stderr}"
    );
}

#[test]
fn a_malformed_param_is_refused() {
    assert_one_line_error(
        &[
            "run",
            "nowhere.ssp",
            "--stop",
            "1",
            "--step",
            "0.1",
            "--param",
            "k1",
        ],
        "NAME=value",
    );
}

#[test]
fn an_unknown_param_is_refused_naming_it() {
    // A real SSP directory whose FMU is absent would fail on the FMU; this one has no
    // components, so the parameter is what is judged.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("SystemStructure.ssd"),
        r#"<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" version="1.0" name="E"><ssd:System name="E"/></ssd:SystemStructureDescription>"#,
    )
    .unwrap();
    let path = dir.path().to_string_lossy().into_owned();
    assert_one_line_error(
        &[
            "run",
            &path,
            "--stop",
            "1",
            "--step",
            "0.1",
            "--param",
            "ghost.k1=3",
        ],
        "ghost",
    );
    assert_one_line_error(
        &[
            "run",
            &path,
            "--stop",
            "1",
            "--step",
            "0.1",
            "--parameter-set",
            "fig9",
        ],
        "fig9",
    );
}

#[test]
fn usage_errors_are_one_line_too_and_help_documents_every_flag() {
    let (code, stderr) = cosim(&["run"]);
    assert_ne!(code, 0);
    assert_eq!(stderr.lines().count(), 1, "{stderr:?}");
    assert!(stderr.starts_with("error: "), "{stderr}");
    let out = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .args(["run", "--help"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for flag in [
        "--stop",
        "--step",
        "--out",
        "--start",
        "--parameter-set",
        "--param",
        "--algorithm",
        "gauss-seidel",
        "jacobi",
        "--variables",
        "--verbose",
        "--output-interval",
        "--tolerance",
        "--lenient",
    ] {
        assert!(help.contains(flag), "{flag} missing from help:\n{help}");
    }
}

// ---------------------------------------------------------------------------------------
// The command line as a new user meets it.

#[test]
fn cosim_alone_prints_the_help() {
    let out = Command::new(env!("CARGO_BIN_EXE_cosim")).output().unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert!(text.contains("Usage: cosim <COMMAND>"), "{text}");
    for command in ["run", "sweep", "info"] {
        assert!(text.contains(&format!("  {command} ")), "{command}: {text}");
    }
    assert!(!text.contains("error"), "{text}");
}

#[test]
fn missing_arguments_are_named_and_typos_get_suggestions() {
    let (code, stderr) = cosim(&["run", "ArmControl.ssp"]);
    assert_eq!(code, 2, "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr:?}");
    assert!(
        stderr
            .starts_with("error: the following required arguments were not provided: --out <FILE>"),
        "{stderr}"
    );
    let (code, stderr) = cosim(&["run", "a.ssp", "--stpo", "1", "--out", "r.csv"]);
    assert_eq!(code, 2, "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr:?}");
    assert!(
        stderr.contains("'--stpo'") && stderr.contains("'--stop'"),
        "{stderr}"
    );
    let (_, stderr) = cosim(&["ru", "a.ssp"]);
    assert!(stderr.contains("'run'"), "a subcommand suggested: {stderr}");
}

#[test]
fn a_negative_step_in_exponent_notation_is_a_number_refused_as_not_positive() {
    for step in ["-1e-3", "-1E-3", "-.5"] {
        assert_one_line_error(
            &["run", "nowhere.ssp", "--stop", "1", "--step", step],
            "the step size must be a positive number",
        );
    }
    assert_one_line_error(
        &[
            "run",
            "nowhere.ssp",
            "--stop",
            "1",
            "--start",
            "-1e-3",
            "--step",
            "-2e-3",
        ],
        "got -0.002",
    );
}

#[test]
fn infinite_and_nan_times_must_be_finite() {
    for (flag, value) in [
        ("--stop", "inf"),
        ("--stop", "NaN"),
        ("--start", "-inf"),
        ("--step", "inf"),
        ("--step", "nan"),
    ] {
        let mut args = vec!["run", "nowhere.ssp", flag, value];
        for (other, default) in [("--stop", "1"), ("--step", "0.1")] {
            if other != flag {
                args.extend([other, default]);
            }
        }
        assert_one_line_error(&args, "must be finite");
        let mut sweep = vec!["sweep", "nowhere.ssp", "--grid", "c.k=1,2", flag, value];
        if flag != "--stop" {
            sweep.extend(["--stop", "1"]);
        }
        assert_one_line_error(&sweep, "must be finite");
    }
}

// ---------------------------------------------------------------------------------------
// Results files: what is there before a run is never destroyed.

/// A packaged FMU or system (`cargo xtask fmus`), or `COSIM_FMU_DIR`'s.
fn packaged(relative: &str) -> std::path::PathBuf {
    let dir = std::env::var_os("COSIM_FMU_DIR").map_or_else(
        || std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/fmu"),
        std::path::PathBuf::from,
    );
    let path = dir.join(relative);
    assert!(
        path.exists(),
        "{} is missing: run `cargo xtask fmus` first (cargo xtask test does)",
        path.display()
    );
    path
}

fn owned(args: &[&str]) -> Vec<String> {
    args.iter().map(|s| s.to_string()).collect()
}

/// `cosim run ArmControl.ssp --parameter-set fig6 --stop STOP --step 0.001 --out OUT ...`.
fn arm(out: &std::path::Path, stop: &str, extra: &[&str]) -> Vec<String> {
    let mut args = owned(&["run"]);
    args.push(packaged("ArmControl.ssp").display().to_string());
    args.extend(owned(&[
        "--parameter-set",
        "fig6",
        "--stop",
        stop,
        "--step",
        "0.001",
        "--out",
    ]));
    args.push(out.display().to_string());
    args.extend(owned(extra));
    args
}

fn run_cosim(args: &[String]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .args(args)
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The names in `dir`, sorted, hidden ones included.
fn names_in(dir: &std::path::Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn a_failed_rerun_leaves_the_earlier_result_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let keep = dir.path().join("keep.csv");
    let (code, stderr) = run_cosim(&arm(&keep, "0.2", &[]));
    assert_eq!(code, 0, "{stderr}");
    let earlier = std::fs::read(&keep).unwrap();
    // Refused in validation (the controller's parameter check), before any row.
    let (code, stderr) = run_cosim(&arm(&keep, "0.2", &["--param", "controller.variant=9"]));
    assert_eq!(code, 1, "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("variant = 9") && stderr.trim_end().ends_with("is from an earlier run"),
        "{stderr}"
    );
    assert!(
        stderr.contains("keep.csv is from an earlier run"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(&keep).unwrap(), earlier);
    assert_eq!(names_in(dir.path()), ["keep.csv"]);
    // Failing mid-run: the rows so far go to keep.incomplete.csv, keep.csv stays.
    let rogue = |out: &std::path::Path, extra: &[&str]| {
        let mut args = owned(&["run"]);
        args.push(packaged("test/Rogue.fmu").display().to_string());
        args.extend(owned(&["--stop", "1", "--step", "0.1", "--out"]));
        args.push(out.display().to_string());
        args.extend(owned(extra));
        run_cosim(&args)
    };
    let (code, stderr) = rogue(
        &keep,
        &["--param", "Rogue.mode=1", "--param", "Rogue.fault_time=0.5"],
    );
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("keep.incomplete.csv"), "{stderr}");
    assert!(
        stderr.contains("keep.csv is from an earlier run"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(&keep).unwrap(), earlier);
    assert_eq!(
        names_in(dir.path()),
        ["keep.csv", "keep.incomplete.csv", "keep.incomplete.txt"]
    );
    // A second failing run keeps the first one's incomplete files and picks fresh names.
    let first = std::fs::read(dir.path().join("keep.incomplete.csv")).unwrap();
    let (code, stderr) = rogue(
        &keep,
        &["--param", "Rogue.mode=1", "--param", "Rogue.fault_time=0.3"],
    );
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("keep.incomplete-2.csv"), "{stderr}");
    // The time in the message is the one people would write, not 0.30000000000000004.
    assert!(stderr.contains("at t = 0.3: "), "{stderr}");
    assert_eq!(
        std::fs::read(dir.path().join("keep.incomplete.csv")).unwrap(),
        first
    );
    assert_eq!(std::fs::read(&keep).unwrap(), earlier);
    // A complete run replaces the result, and only the result.
    let (code, stderr) = rogue(&keep, &[]);
    assert_eq!(code, 0, "{stderr}");
    assert_ne!(std::fs::read(&keep).unwrap(), earlier);
    assert_eq!(names_in(dir.path()).len(), 5, "{:?}", names_in(dir.path()));
}

#[test]
fn a_symlinked_result_is_replaced_beside_its_target_and_the_link_stays() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    std::fs::create_dir(&data).unwrap();
    std::fs::write(data.join("real.csv"), "old\n").unwrap();
    let link = dir.path().join("link.csv");
    std::os::unix::fs::symlink("data/real.csv", &link).unwrap();
    let (code, stderr) = run_cosim(&arm(&link, "0.1", &[]));
    assert_eq!(code, 0, "{stderr}");
    let meta = std::fs::symlink_metadata(&link).unwrap();
    assert!(
        meta.file_type().is_symlink(),
        "the symlink must stay a symlink"
    );
    assert_eq!(
        std::fs::read_link(&link).unwrap(),
        std::path::Path::new("data/real.csv")
    );
    let text = std::fs::read_to_string(data.join("real.csv")).unwrap();
    assert!(text.starts_with("time,plant.q1,"), "{text}");
    assert_eq!(text.lines().count(), 102);
    assert_eq!(names_in(dir.path()), ["data", "link.csv"]);
    assert_eq!(names_in(&data), ["real.csv"]);
}

#[test]
fn dev_null_through_a_symlink_is_written_directly_and_survives() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("null.csv");
    std::os::unix::fs::symlink("/dev/null", &link).unwrap();
    for args in [
        arm(&link, "0.1", &[]),
        arm(&link, "0.1", &["--compat", "fmpy"]),
    ] {
        let (code, stderr) = run_cosim(&args);
        assert_eq!(code, 0, "{stderr}");
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        use std::os::unix::fs::FileTypeExt;
        let null = std::fs::metadata("/dev/null").unwrap();
        assert!(
            null.file_type().is_char_device(),
            "/dev/null must stay a device"
        );
        assert_eq!(names_in(dir.path()), ["null.csv"]);
    }
    // A failing run through it: the rows went to the device, nothing is made beside it.
    let (code, stderr) = run_cosim(&arm(&link, "0.1", &["--param", "plant.q1_0=NaN"]));
    assert_ne!(code, 0, "{stderr}");
    assert_eq!(names_in(dir.path()), ["null.csv"]);
}

extern "C" {
    fn mkfifo(path: *const std::ffi::c_char, mode: u32) -> i32;
}

fn make_fifo(path: &std::path::Path) {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(path.as_os_str().as_bytes()).unwrap();
    // SAFETY: a NUL-terminated path we own.
    assert_eq!(
        unsafe { mkfifo(c.as_ptr(), 0o644) },
        0,
        "mkfifo {}",
        path.display()
    );
}

#[test]
fn a_fifo_and_a_symlink_to_it_are_written_directly_and_stay() {
    use std::os::unix::fs::FileTypeExt;
    let dir = tempfile::tempdir().unwrap();
    let reference = dir.path().join("reference.csv");
    let (code, stderr) = run_cosim(&arm(&reference, "0.2", &[]));
    assert_eq!(code, 0, "{stderr}");
    let expected = std::fs::read(&reference).unwrap();
    let fifo = dir.path().join("pipe");
    make_fifo(&fifo);
    let link = dir.path().join("via-link.csv");
    std::os::unix::fs::symlink(&fifo, &link).unwrap();
    for out in [&fifo, &link] {
        let (sender, read) = std::sync::mpsc::channel();
        {
            let fifo = fifo.clone();
            std::thread::spawn(move || sender.send(std::fs::read(fifo).unwrap()));
        }
        let (code, stderr) = run_cosim(&arm(out, "0.2", &[]));
        assert_eq!(code, 0, "{stderr}");
        let got = read
            .recv_timeout(std::time::Duration::from_secs(10))
            .unwrap_or_else(|_| {
                // Unblock the reader's open before failing: nothing wrote to the FIFO.
                let _ = std::fs::OpenOptions::new().write(true).open(&fifo);
                panic!("nothing was written to the FIFO through {}", out.display())
            });
        assert_eq!(got, expected, "through {}", out.display());
        assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(
            names_in(dir.path()),
            ["pipe", "reference.csv", "via-link.csv"]
        );
    }
    // `--out -`: the same bytes on standard output.
    let out = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .args(arm(std::path::Path::new("-"), "0.2", &[]))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(out.stdout, expected);
    assert_eq!(
        names_in(dir.path()),
        ["pipe", "reference.csv", "via-link.csv"]
    );
}

#[test]
fn the_output_location_is_checked_before_anything_runs() {
    let dir = tempfile::tempdir().unwrap();
    let nodir = dir.path().join("nodir").join("r.csv");
    let nodir_s = nodir.display().to_string();
    // The system does not exist either: the destination is judged first.
    let (code, stderr) = cosim(&[
        "run",
        "nowhere.ssp",
        "--stop",
        "1",
        "--step",
        "0.1",
        "--out",
        &nodir_s,
    ]);
    assert_eq!(code, 1, "{stderr}");
    assert!(
        stderr.contains("nodir") && stderr.contains("does not exist"),
        "{stderr}"
    );
    let (code, stderr) = cosim(&[
        "sweep",
        "nowhere.ssp",
        "--grid",
        "c.k=1:2:400",
        "--stop",
        "1",
        "--step",
        "0.1",
        "--out",
        &nodir_s,
    ]);
    assert_eq!(code, 1, "{stderr}");
    assert!(
        stderr.contains("nodir") && stderr.contains("does not exist"),
        "{stderr}"
    );
    // A directory is not a results file.
    let d = dir.path().display().to_string();
    let (code, stderr) = cosim(&[
        "run",
        "nowhere.ssp",
        "--stop",
        "1",
        "--step",
        "0.1",
        "--out",
        &d,
    ]);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("is a directory"), "{stderr}");
    assert!(names_in(dir.path()).is_empty());
}

/// Runs `cosim ARGS` with its stdout a pipe whose reading end is already closed, so the
/// first write fails with EPIPE whatever the timing.
fn with_closed_stdout(args: &[String]) -> (std::process::ExitStatus, String) {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .args(args)
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .output()
        .unwrap();
    (
        out.status,
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_closed_stdout_ends_every_command_quietly() {
    use std::os::unix::process::ExitStatusExt;
    let ssp = packaged("ArmControl.ssp").display().to_string();
    let dir = tempfile::tempdir().unwrap();
    let sweep_out = dir.path().join("sw.csv").display().to_string();
    let cases: Vec<Vec<String>> = vec![
        owned(&["info", &ssp]),
        owned(&["info", &packaged("TwoLinkArm.fmu").display().to_string()]),
        arm(std::path::Path::new("-"), "1", &[]),
        arm(std::path::Path::new("-"), "1", &["--compat", "fmpy"]),
        owned(&[
            "sweep",
            &ssp,
            "--grid",
            "controller.k2=20,30",
            "--stop",
            "0.01",
            "--step",
            "0.001",
            "--out",
            "-",
            "--quiet",
        ]),
        owned(&[
            "sweep",
            &ssp,
            "--grid",
            "controller.k2=20,30",
            "--stop",
            "0.01",
            "--step",
            "0.001",
            "--out",
            &sweep_out,
            "--quiet",
        ]),
        owned(&["--help"]),
        owned(&["run", "--help"]),
        owned(&["--version"]),
    ];
    for args in cases {
        let (status, stderr) = with_closed_stdout(&args);
        let quiet_exit =
            matches!(status.code(), Some(0) | Some(141)) || status.signal() == Some(13);
        assert!(quiet_exit, "{args:?}: {status:?}, {stderr}");
        assert!(
            stderr.is_empty(),
            "{args:?}: a closed stdout is not an error to report: {stderr}"
        );
    }
    // As in a shell: `cosim info ... | head -1`.
    let mut child = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .args(["info", &ssp])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(child.stdout.take().unwrap()),
        &mut first,
    )
    .unwrap();
    assert!(first.starts_with("system "), "{first}");
    let out = child.wait_with_output().unwrap();
    assert!(
        matches!(out.status.code(), Some(0) | Some(141)),
        "{:?}",
        out.status
    );
    assert!(
        out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_parameter_check_failure_is_said_in_the_users_terms() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.csv");
    // k1 k2 + k2 c1 - 1/4 = 0.2 + 0.01 - 0.25 < 0 on joint 1.
    let (code, stderr) = run_cosim(&arm(
        &out,
        "0.1",
        &[
            "--param",
            "controller.k1=1",
            "--param",
            "controller.k2=0.2",
            "--param",
            "controller.c1=0.05",
        ],
    ));
    assert_eq!(code, 1, "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    for part in [
        "the parameter check rejected the parameters",
        "joint 1",
        "det Q",
        "1 * 0.2",
        "0.2 * 0.05",
    ] {
        assert!(stderr.contains(part), "`{part}` missing: {stderr}");
    }
    // The call is named once, by the master, not again by the FMU's message.
    assert_eq!(stderr.matches("fmi2GetReal").count(), 1, "{stderr}");
    assert!(names_in(dir.path()).is_empty());
}

// ---------------------------------------------------------------------------------------
// Signals: an interrupted run keeps its rows and leaves no hidden file.

fn spawn_cosim(args: &[String]) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_cosim"))
        .args(args)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

fn send(signal: &str, pid: u32) {
    let ok = Command::new("kill")
        .args([signal, &pid.to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill {signal} {pid}");
}

/// Waits at most `limit` for `child`, killing it (and failing) after; returns its exit
/// code (None when a signal ended it) and its stderr.
fn finish(mut child: std::process::Child, limit: std::time::Duration) -> (Option<i32>, String) {
    let mut pipe = child.stderr.take();
    let reader = std::thread::spawn(move || {
        let mut text = String::new();
        if let Some(p) = pipe.as_mut() {
            let _ = std::io::Read::read_to_string(p, &mut text);
        }
        text
    });
    let deadline = std::time::Instant::now() + limit;
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("cosim did not end within {limit:?}");
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    };
    (status.code(), reader.join().unwrap())
}

/// Waits until a file whose name ends with `suffix` in `dir` holds at least `lines` lines.
fn wait_for_file(
    dir: &std::path::Path,
    suffix: &str,
    lines: usize,
    child: &mut std::process::Child,
) -> std::path::PathBuf {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    loop {
        let found = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .find(|p| {
                p.file_name()
                    .is_some_and(|n| n.to_string_lossy().ends_with(suffix))
                    && std::fs::read(p)
                        .is_ok_and(|t| t.iter().filter(|&&b| b == b'\n').count() >= lines)
            });
        if let Some(p) = found {
            return p;
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "cosim ended before writing {suffix}"
        );
        assert!(
            std::time::Instant::now() < deadline,
            "no {suffix} within 60 s"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

fn data_rows(path: &std::path::Path) -> usize {
    std::fs::read_to_string(path).unwrap().lines().count() - 1
}

#[test]
fn ctrl_c_in_fmpy_compat_mode_keeps_the_rows_like_the_default_path() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("long.csv");
    let mut child = spawn_cosim(&arm(&out, "100000", &["--compat", "fmpy"]));
    // The header is written before the first row: wait for a row, or the signal may come
    // before anything was recorded, which is another test's case.
    wait_for_file(dir.path(), ".partial.csv", 2, &mut child);
    send("-INT", child.id());
    let (code, stderr) = finish(child, std::time::Duration::from_secs(30));
    assert_eq!(code, Some(130), "{stderr}");
    let line = stderr.lines().last().unwrap();
    assert!(
        line.contains("interrupted by SIGINT (the run is incomplete: "),
        "{line}"
    );
    assert!(line.contains("long.incomplete.csv"), "{line}");
    assert_eq!(
        names_in(dir.path()),
        ["long.incomplete.csv", "long.incomplete.txt"]
    );
    let kept = dir.path().join("long.incomplete.csv");
    let n: usize = line
        .split("incomplete: ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert_eq!(data_rows(&kept), n, "{line}");
}

/// `cosim run Rogue.fmu` that hangs in-process in `fmi2DoStep` at t = 0.5, after logging
/// so (with --verbose); returns the child once it hangs.
fn hung_in_process(dir: &std::path::Path) -> std::process::Child {
    let mut args = owned(&["run"]);
    args.push(packaged("test/Rogue.fmu").display().to_string());
    args.extend(owned(&["--stop", "1", "--step", "0.1", "--out"]));
    args.push(dir.join("r.csv").display().to_string());
    args.extend(owned(&[
        "--param",
        "Rogue.mode=4",
        "--param",
        "Rogue.fault_time=0.5",
        "--verbose",
    ]));
    let mut child = spawn_cosim(&args);
    let stderr = child.stderr.take().unwrap();
    let mut lines = std::io::BufRead::lines(std::io::BufReader::new(stderr));
    for line in lines.by_ref() {
        if line.unwrap().contains("deliberate hang at t = 0.5") {
            break;
        }
    }
    // The rest of stderr, read on as it comes, for `finish`.
    let rest = std::thread::spawn(move || lines.map(|l| l.unwrap() + "\n").collect::<String>());
    HUNG_STDERR.with(|s| *s.borrow_mut() = Some(rest));
    child
}

thread_local! {
    static HUNG_STDERR: std::cell::RefCell<Option<std::thread::JoinHandle<String>>> =
        const { std::cell::RefCell::new(None) };
}

fn assert_hung_run_kept(dir: &std::path::Path, code: Option<i32>, expected: i32) -> String {
    let stderr = HUNG_STDERR
        .with(|s| s.borrow_mut().take())
        .unwrap()
        .join()
        .unwrap();
    assert_eq!(code, Some(expected), "{stderr}");
    let line = stderr.lines().last().unwrap();
    assert!(
        line.starts_with("error: after t = 0.5: interrupted by SIG"),
        "{line}"
    );
    assert!(line.contains("did not return"), "{line}");
    assert!(
        line.contains("(the run is incomplete: 6 rows kept in "),
        "{line}"
    );
    // No hidden partial file: the rows so far as the incomplete result, with its reason.
    assert_eq!(names_in(dir), ["r.incomplete.csv", "r.incomplete.txt"]);
    let rows = std::fs::read_to_string(dir.join("r.incomplete.csv")).unwrap();
    let times: Vec<&str> = rows
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(
        times,
        ["0.0", "0.1", "0.2", "0.30000000000000004", "0.4", "0.5"]
    );
    let note = std::fs::read_to_string(dir.join("r.incomplete.txt")).unwrap();
    assert!(note.contains("did not return"), "{note}");
    line.to_string()
}

#[test]
fn one_sigint_ends_a_run_hung_in_process_keeping_its_rows() {
    let dir = tempfile::tempdir().unwrap();
    let child = hung_in_process(dir.path());
    send("-INT", child.id());
    let (code, _) = finish(child, std::time::Duration::from_secs(30));
    let line = assert_hung_run_kept(dir.path(), code, 130);
    // The grace README states.
    assert!(
        line.contains("within 2 s, so cosim stopped at once"),
        "{line}"
    );
}

#[test]
fn a_second_sigterm_ends_a_hung_run_at_once_keeping_its_rows() {
    let dir = tempfile::tempdir().unwrap();
    let child = hung_in_process(dir.path());
    send("-TERM", child.id());
    std::thread::sleep(std::time::Duration::from_millis(200));
    send("-TERM", child.id());
    // Well within the grace the watchdog gives a single signal.
    let (code, _) = finish(child, std::time::Duration::from_secs(30));
    let line = assert_hung_run_kept(dir.path(), code, 143);
    assert!(line.contains("twice"), "{line}");
}

// ---------------------------------------------------------------------------------------
// Sweeps: finished runs are kept as they finish, and an interrupted sweep resumes.

fn sweep_args(out: &std::path::Path, grid: &str, stop: &str, extra: &[&str]) -> Vec<String> {
    let mut args = owned(&["sweep"]);
    args.push(packaged("ArmControl.ssp").display().to_string());
    args.extend(owned(&[
        "--parameter-set",
        "fig6",
        "--grid",
        grid,
        "--stop",
        stop,
        "--step",
        "0.001",
        "--threads",
        "2",
        "--out",
    ]));
    args.push(out.display().to_string());
    args.extend(owned(extra));
    args
}

/// Lines of the journal a running sweep writes.
fn wait_for_lines(path: &std::path::Path, lines: usize, child: &mut std::process::Child) {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while std::fs::read_to_string(path).map_or(0, |t| t.lines().count()) < lines + 1 {
        assert!(child.try_wait().unwrap().is_none(), "the sweep ended first");
        assert!(
            std::time::Instant::now() < deadline,
            "no {lines} runs within 60 s"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

#[test]
fn an_interrupted_sweep_keeps_its_finished_runs_and_resumes_to_the_same_file() {
    let dir = tempfile::tempdir().unwrap();
    let grid = "controller.k2=10:40:600";
    let reference = dir.path().join("reference.csv");
    let (code, stderr) = run_cosim(&sweep_args(&reference, grid, "0.3", &["--quiet"]));
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.is_empty(), "--quiet: {stderr}");
    let expected = std::fs::read(&reference).unwrap();
    assert_eq!(String::from_utf8_lossy(&expected).lines().count(), 601);

    // Ctrl-C: the finished runs are in the journal, and the message says how many.
    let out = dir.path().join("sw.csv");
    let journal = dir.path().join("sw.incomplete.csv");
    let mut child = spawn_cosim(&sweep_args(&out, grid, "0.3", &[]));
    wait_for_lines(&journal, 5, &mut child);
    send("-INT", child.id());
    let (code, stderr) = finish(child, std::time::Duration::from_secs(30));
    assert_eq!(code, Some(130), "{stderr}");
    let line = stderr.lines().last().unwrap();
    let done: usize = line
        .strip_prefix("error: interrupted by SIGINT: ")
        .and_then(|r| r.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{line}"));
    assert!(
        line.ends_with(&format!(
            "{done} of 600 runs done, kept in {} (continue with --resume)",
            journal.display()
        )),
        "{line}"
    );
    assert!((5..600).contains(&done), "{line}");
    assert_eq!(data_rows(&journal), done, "every finished run, each once");
    assert!(!out.exists());
    // Without --resume the journal is an interrupted sweep's, not the new one's to replace.
    let before = std::fs::read(&journal).unwrap();
    let (code, stderr) = run_cosim(&sweep_args(&out, grid, "0.3", &["--quiet"]));
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("--resume"), "{stderr}");
    assert_eq!(std::fs::read(&journal).unwrap(), before);
    // Resumed with another stop time, its runs would not be the journal's: refused.
    let (code, stderr) = run_cosim(&sweep_args(&out, grid, "0.2", &["--resume"]));
    assert_eq!(code, 1, "{stderr}");
    assert!(
        stderr.contains("other settings (stop: 0.3, here stop: 0.2)"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(&journal).unwrap(), before);

    // A crash: SIGKILL during the resumed sweep loses only the runs under way.
    let mut child = spawn_cosim(&sweep_args(&out, grid, "0.3", &["--resume"]));
    wait_for_lines(&journal, done + 5, &mut child);
    send("-KILL", child.id());
    let _ = finish(child, std::time::Duration::from_secs(30));
    let text = std::fs::read_to_string(&journal).unwrap();
    assert!(text.ends_with('\n'), "whole lines only");
    let after_kill = text.lines().count() - 1;
    assert!(after_kill >= done + 5, "{after_kill}");

    // Resumed to the end: the file an uninterrupted sweep writes, and no journal.
    let (code, stderr) = run_cosim(&sweep_args(&out, grid, "0.3", &["--resume", "--quiet"]));
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(std::fs::read(&out).unwrap(), expected);
    assert_eq!(names_in(dir.path()), ["reference.csv", "sw.csv"]);
    // A journal of another sweep is refused, not mixed in.
    std::fs::write(&journal, &before).unwrap();
    let (code, stderr) = run_cosim(&sweep_args(
        &out,
        "controller.k2=10:40:7",
        "0.3",
        &["--resume"],
    ));
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("not this sweep"), "{stderr}");
    assert_eq!(std::fs::read(&journal).unwrap(), before);
}

/// The FMI 3.0 FMUs are the FMI 2.0 ones exported through the other layer, so their sweep
/// is the same table byte for byte; more runs than threads, so that every worker resets its
/// instances between runs.
#[test]
fn an_fmi3_sweep_is_the_fmi2_sweep_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let table = |system: &str, threads: &str| {
        let out = dir
            .path()
            .join(format!("{}-{threads}.csv", system.replace('/', "-")));
        let mut args = owned(&["sweep"]);
        args.push(packaged(system).display().to_string());
        args.extend(owned(&[
            "--parameter-set",
            "fig6",
            "--grid",
            "controller.k2=10:40:5",
            "--stop",
            "0.5",
            "--step",
            "0.001",
            "--threads",
            threads,
            "--quiet",
            "--out",
        ]));
        args.push(out.display().to_string());
        let (code, stderr) = run_cosim(&args);
        assert_eq!(code, 0, "{system} --threads {threads}: {stderr}");
        std::fs::read_to_string(&out).unwrap()
    };
    let fmi2 = table("ArmControl.ssp", "1");
    assert_eq!(fmi2.lines().count(), 6, "{fmi2}");
    // The last column, the error, is empty: every run finished.
    assert!(fmi2.lines().skip(1).all(|l| l.ends_with(',')), "{fmi2}");
    for threads in ["1", "2"] {
        assert_eq!(
            table("fmi3/ArmControl.ssp", threads),
            fmi2,
            "--threads {threads}"
        );
    }
}

#[test]
fn a_sweep_of_more_than_100000_runs_is_announced_with_an_estimate() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("big.csv");
    let mut child = spawn_cosim(&sweep_args(
        &out,
        "controller.k2=10:40:100001",
        "0.002",
        &[],
    ));
    let stderr = child.stderr.take().unwrap();
    let mut lines = std::io::BufRead::lines(std::io::BufReader::new(stderr));
    let first = lines.next().unwrap().unwrap();
    assert_eq!(
        first,
        "sweep: 100001 runs; estimating their time and size from the first ones"
    );
    let estimate = lines.next().unwrap().unwrap();
    send("-INT", child.id());
    // "sweep: from the first 8 runs: about 12 s for the 99993 left on 2 threads, and about
    // 13.5 MB of results"
    assert!(estimate.starts_with("sweep: from the first "), "{estimate}");
    assert!(
        estimate.contains(" left on 2 threads, and about "),
        "{estimate}"
    );
    let size = estimate.rsplit("about ").next().unwrap();
    let (number, unit) = size
        .trim_end_matches(" of results")
        .split_once(' ')
        .unwrap();
    let number: f64 = number.parse().unwrap();
    let bytes = number
        * match unit {
            "kB" => 1e3,
            "MB" => 1e6,
            "GB" => 1e9,
            _ => panic!("{unit}"),
        };
    // Independently: the first runs' rows as a sweep of just those values writes them,
    // times the number of runs (their indices are shorter than most: a few % below).
    let first: usize = estimate["sweep: from the first ".len()..]
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let values: Vec<String> = (0..first)
        .map(|i| format!("{:?}", 10.0 + 30.0 * i as f64 / 100000.0))
        .collect();
    let small = dir.path().join("small.csv");
    let grid = format!("controller.k2={}", values.join(","));
    let (code, stderr) = run_cosim(&sweep_args(&small, &grid, "0.002", &["--quiet"]));
    assert_eq!(code, 0, "{stderr}");
    let text = std::fs::read_to_string(&small).unwrap();
    let header = text.lines().next().unwrap().len() + 1;
    let per_row = (text.len() - header) as f64 / first as f64;
    let expected = header as f64 + per_row * 100001.0;
    assert!(
        (bytes / expected - 1.0).abs() < 0.05,
        "{estimate}: expected about {expected} bytes"
    );
    let rest: Vec<String> = lines.map(|l| l.unwrap()).collect();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{rest:?}");
    assert!(
        rest.last().unwrap().contains("of 100001 runs done"),
        "{rest:?}"
    );
}

// ---------------------------------------------------------------------------------------
// On a terminal: progress and a summary; elsewhere nothing extra.

extern "C" {
    fn posix_openpt(flags: i32) -> i32;
    fn grantpt(fd: i32) -> i32;
    fn unlockpt(fd: i32) -> i32;
    fn ptsname(fd: i32) -> *mut std::ffi::c_char;
    fn ioctl(fd: i32, request: u64, ...) -> i32;
}

/// A pseudo-terminal: its controlling side, and the path of the side a child writes to.
fn pty() -> (std::fs::File, std::path::PathBuf) {
    use std::os::fd::FromRawFd;
    const O_RDWR: i32 = 2;
    const O_NOCTTY: i32 = 0o400;
    const TIOCSWINSZ: u64 = 0x5414;
    // SAFETY: plain calls on a descriptor we own; ptsname's string is copied at once.
    unsafe {
        let fd = posix_openpt(O_RDWR | O_NOCTTY);
        assert!(
            fd >= 0 && grantpt(fd) == 0 && unlockpt(fd) == 0,
            "no pseudo-terminal"
        );
        let size: [u16; 4] = [24, 120, 0, 0];
        ioctl(fd, TIOCSWINSZ, size.as_ptr());
        let name = std::ffi::CStr::from_ptr(ptsname(fd))
            .to_string_lossy()
            .into_owned();
        (
            std::fs::File::from_raw_fd(fd),
            std::path::PathBuf::from(name),
        )
    }
}

/// Runs `cosim ARGS` with stderr on a terminal until it ends, or until `until` is seen in
/// what it wrote there (then sends SIGINT); returns the exit code and the terminal's text.
fn on_terminal(args: &[String], until: Option<&str>) -> (Option<i32>, String) {
    let (control, side) = pty();
    let terminal = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&side)
        .unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .args(args)
        .env("TERM", "xterm")
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(terminal)
        .spawn()
        .unwrap();
    let (sender, seen) = std::sync::mpsc::channel::<String>();
    let mut control_reader = control.try_clone().unwrap();
    std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        // Ends with EIO once the child, the only holder of the terminal side, is gone.
        while let Ok(n) = std::io::Read::read(&mut control_reader, &mut buf) {
            if n == 0
                || sender
                    .send(String::from_utf8_lossy(&buf[..n]).into_owned())
                    .is_err()
            {
                break;
            }
        }
    });
    let mut text = String::new();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    let mut signalled = false;
    loop {
        while let Ok(chunk) = seen.try_recv() {
            text.push_str(&chunk);
        }
        if let (Some(needle), false) = (until, signalled) {
            if text.contains(needle) {
                send("-INT", child.id());
                signalled = true;
            }
        }
        if let Some(status) = child.try_wait().unwrap() {
            std::thread::sleep(std::time::Duration::from_millis(100));
            while let Ok(chunk) = seen.try_recv() {
                text.push_str(&chunk);
            }
            drop(control);
            return (status.code(), text);
        }
        assert!(
            std::time::Instant::now() < deadline,
            "cosim on a terminal: {text}"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

#[test]
fn on_a_terminal_a_run_shows_a_summary_and_a_long_one_its_progress() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.csv");
    let (code, text) = on_terminal(&arm(&out, "0.5", &[]), None);
    assert_eq!(code, Some(0), "{text}");
    let line = text
        .lines()
        .map(str::trim)
        .find(|l| l.starts_with("cosim: "))
        .unwrap_or_else(|| panic!("{text:?}"));
    assert!(
        line.starts_with("cosim: 501 rows, 0.5 s simulated in "),
        "{line}"
    );
    assert!(
        line.ends_with(&format!("written to {}", out.display())),
        "{line}"
    );
    // Elsewhere, nothing but what is asked for.
    let (code, stderr) = run_cosim(&arm(&out, "0.5", &[]));
    assert_eq!((code, stderr.as_str()), (0, ""));
    // A run that takes more than a second shows where it is: stopped once the bar shows.
    let (code, text) = on_terminal(
        &arm(&out, "100000", &["--variables", "plant.q1"]),
        Some(" left"),
    );
    assert_eq!(code, Some(130), "{text}");
    assert!(
        text.contains("t = ") && text.contains(" of 100000 s,"),
        "{text:?}"
    );
}

#[test]
fn on_a_terminal_a_sweep_shows_a_bar_unless_quiet() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sw.csv");
    let (code, text) = on_terminal(
        &sweep_args(&out, "controller.k2=10:40:4", "0.05", &[]),
        None,
    );
    assert_eq!(code, Some(0), "{text}");
    assert!(
        text.contains("4/4 runs") && text.contains(" left"),
        "{text:?}"
    );
    assert!(text.contains("sweep: runs=4 failed=0"), "{text:?}");
    let (code, text) = on_terminal(
        &sweep_args(&out, "controller.k2=10:40:4", "0.05", &["--quiet"]),
        None,
    );
    assert_eq!(code, Some(0), "{text}");
    assert!(text.trim().is_empty(), "--quiet: {text:?}");
}

#[test]
fn a_run_whose_results_would_pass_1_gb_says_so_first_and_runs() {
    let dir = tempfile::tempdir().unwrap();
    let null = dir.path().join("null.csv");
    std::os::unix::fs::symlink("/dev/null", &null).unwrap();
    // 10^7 steps of time and 16 outputs: about 3.4 GB.
    let mut child = spawn_cosim(&arm(&null, "10000", &[]));
    let stderr = child.stderr.take().unwrap();
    let mut lines = std::io::BufRead::lines(std::io::BufReader::new(stderr));
    let note = lines.next().unwrap().unwrap();
    assert_eq!(
        note,
        "note: the results will take about 3.4 GB (10000001 rows of 17 columns); \
         --output-interval or --variables make them smaller"
    );
    // Then it runs: rows go through before the signal stops it.
    std::thread::sleep(std::time::Duration::from_millis(500));
    send("-INT", child.id());
    let rest: Vec<String> = lines.map(|l| l.unwrap()).collect();
    assert_eq!(child.wait().unwrap().code(), Some(130), "{rest:?}");
    assert!(rest.last().unwrap().contains("rows written to"), "{rest:?}");
    assert_eq!(names_in(dir.path()), ["null.csv"]);
}

#[test]
fn more_than_2_53_steps_are_refused_with_numbers_people_read() {
    let ssp = packaged("ArmControl.ssp").display().to_string();
    let (code, stderr) = cosim(&[
        "run", &ssp, "--stop", "1e10", "--step", "1e-9", "--out", "-",
    ]);
    assert_eq!(code, 1, "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains(
            "the interval from 0 to 10000000000 is 1e19 steps of 1e-9, more than the 2^53"
        ),
        "{stderr}"
    );
    // A tiny step is shown as such, not as hundreds of digits.
    let (code, stderr) = cosim(&["run", &ssp, "--stop", "1", "--step", "1e-300", "--out", "-"]);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("1e-300"), "{stderr}");
    let longest_number = stderr
        .split(|c: char| !c.is_ascii_digit())
        .map(str::len)
        .max()
        .unwrap_or(0);
    assert!(longest_number <= 12, "{stderr}");
    let (_, stderr) = run_cosim(&arm(
        std::path::Path::new("-"),
        "1",
        &["--output-interval", "0.0025"],
    ));
    assert!(
        stderr.contains("nearest that are: 0.002 and 0.003"),
        "{stderr}"
    );
}
