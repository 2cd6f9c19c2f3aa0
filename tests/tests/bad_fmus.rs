//! `cosim` survives FMUs that fail badly: it says which FMU, which call and at what time,
//! keeps the rows recorded so far as `NAME.incomplete.csv` (never under the complete name),
//! and exits non-zero with one `error:` line. The FMU is `Rogue` (tests/fmus/rogue), whose
//! hand-written binary errs, returns NaN, `fmi2Pending` or status 42, hangs or segfaults in
//! `fmi2DoStep` from `fault_time` on.
//!
//! Every run is a subprocess of the `cosim` that `fmu_tests::systems::cosim_binary` builds for
//! the test. The crash and the hang only run with `--isolate`: in-process they would take the
//! master, or the test, down with them.

use std::fs;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use std::os::unix::process::ExitStatusExt;

use fmu_tests::packaged;
use fmu_tests::systems::cosim_binary;

/// A fresh, empty directory for one test's results.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("bad_fmus")
        .join(name);
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

fn spawn(args: &[String]) -> Child {
    Command::new(cosim_binary())
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits for `child`, killing it (and failing) after `limit`: a hang must not hang the test.
/// Returns its exit status and stderr.
fn finish(mut child: Child, limit: Duration) -> (ExitStatus, String) {
    // Read stderr on a thread: a child that filled the pipe would never exit.
    // (Empty when the caller took stderr to read it as it came.)
    let pipe = child.stderr.take();
    let reader = std::thread::spawn(move || {
        let mut text = String::new();
        if let Some(mut pipe) = pipe {
            let _ = pipe.read_to_string(&mut text);
        }
        text
    });
    let deadline = Instant::now() + limit;
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("cosim did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    (status, reader.join().unwrap())
}

fn cosim(args: &[String]) -> (ExitStatus, String) {
    finish(spawn(args), Duration::from_secs(60))
}

fn strings(args: &[&str]) -> Vec<String> {
    args.iter().map(|s| s.to_string()).collect()
}

/// The one `error:` line, which must be the last line of stderr.
fn error_line(stderr: &str) -> &str {
    let errors: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(
        errors.len(),
        1,
        "exactly one error line expected:\n{stderr}"
    );
    assert_eq!(stderr.lines().last(), Some(errors[0]), "{stderr}");
    errors[0]
}

fn rows(csv: &Path) -> Vec<Vec<String>> {
    let text = fs::read_to_string(csv).unwrap();
    text.lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect()
}

fn names_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// A failed run left `NAME.incomplete.csv` with `rows` rows at t = 0, h, 2h, ... and the
/// note, and nothing under the complete name or the temporary one.
fn assert_kept(dir: &Path, stem: &str, line: &str, rows_expected: usize, step: f64) {
    assert_eq!(
        names_in(dir),
        [
            format!("{stem}.incomplete.csv"),
            format!("{stem}.incomplete.txt")
        ],
        "{line}"
    );
    let kept = rows(&dir.join(format!("{stem}.incomplete.csv")));
    assert_eq!(kept.len(), rows_expected, "{line}");
    for (k, row) in kept.iter().enumerate() {
        assert_eq!(row[0], format!("{:?}", k as f64 * step), "row {k}");
    }
    assert!(
        line.contains(&format!(
            "(the run is incomplete: {rows_expected} rows kept in "
        )),
        "{line}"
    );
    let note = fs::read_to_string(dir.join(format!("{stem}.incomplete.txt"))).unwrap();
    let reason = note.trim_end().strip_prefix("incomplete run: ").unwrap();
    assert!(
        line.contains(reason),
        "the note `{note}` is not in `{line}`"
    );
}

// Rogue's `mode` values (test_models::rogue_mode, passed on the command line as numbers).
const NONE: i32 = 0;
const ERROR: i32 = 1;
const NAN: i32 = 2;
const PENDING: i32 = 3;
const HANG: i32 = 4;
const SEGFAULT: i32 = 5;
const BAD_STATUS: i32 = 6;
const GARBAGE_ENVIRONMENT: i32 = 10;
const STRICT_STEP: i32 = 11;
const SAVE_FAILS: i32 = 12;

/// Runs Rogue alone, 0..1 s at 0.1 s, failing from `fault_time`.
fn rogue(dir: &Path, mode: i32, fault_time: f64, extra: &[&str]) -> (ExitStatus, String) {
    let mut args = strings(&["run"]);
    args.push(packaged("test/Rogue.fmu").display().to_string());
    args.extend(strings(&["--stop", "1", "--step", "0.1", "--out"]));
    args.push(dir.join("r.csv").display().to_string());
    args.push("--param".into());
    args.push(format!("Rogue.mode={mode}"));
    args.push("--param".into());
    args.push(format!("Rogue.fault_time={fault_time}"));
    args.extend(strings(extra));
    cosim(&args)
}

/// A failure that leaves the process alive, in-process and isolated: the same report, the
/// same rows kept.
fn fails_alike(name: &str, mode: i32, fault_time: f64, rows: usize, expected: &[&str]) {
    let mut reports = Vec::new();
    for isolate in [false, true] {
        let dir = scratch(&format!("{name}-{isolate}"));
        let extra: &[&str] = if isolate { &["--isolate"] } else { &[] };
        let (status, stderr) = rogue(&dir, mode, fault_time, extra);
        assert_eq!(status.code(), Some(1), "{stderr}");
        let line = error_line(&stderr);
        for part in expected {
            assert!(line.contains(part), "`{part}` missing in `{line}`");
        }
        assert_kept(&dir, "r", line, rows, 0.1);
        reports.push((
            stderr.replace(&dir.display().to_string(), "DIR"),
            fs::read(dir.join("r.incomplete.csv")).unwrap(),
        ));
    }
    assert_eq!(
        reports[0], reports[1],
        "isolation changed the report or the rows"
    );
}

#[test]
fn an_error_status_is_reported_with_the_fmus_message() {
    fails_alike(
        "error",
        ERROR,
        0.4,
        5,
        &["error: at t = 0.4: Rogue: fmi2DoStep returned fmi2Error: deliberate fmi2Error at t = 0.4"],
    );
}

#[test]
fn a_nan_output_is_caught_where_it_is_read() {
    // The step from 0.5 succeeds and leaves y = NaN, found when read for the row at 0.6.
    fails_alike(
        "nan",
        NAN,
        0.5,
        6,
        &[
            "error: at t = 0.6",
            ": Rogue: fmi2GetReal returned a NaN output: y = NaN",
        ],
    );
}

#[test]
fn with_nan_continue_a_nan_output_is_recorded_and_the_run_goes_on() {
    for (name, extra) in [
        ("nan-continue", &["--nan", "continue"][..]),
        (
            "nan-continue-isolated",
            &["--nan", "continue", "--isolate"][..],
        ),
    ] {
        let dir = scratch(name);
        let (status, stderr) = rogue(&dir, NAN, 0.5, extra);
        assert!(status.success(), "{extra:?}: {stderr}");
        assert_eq!(names_in(&dir), ["r.csv"]);
        let rows = rows(&dir.join("r.csv"));
        assert_eq!(rows.len(), 11);
        let y: Vec<&str> = rows.iter().map(|row| row[1].as_str()).collect();
        // y' = u with u = 0 until the step from 0.5 makes it NaN, which stays.
        assert!(y[..6].iter().all(|v| *v == "0.0" || *v == "0"), "{y:?}");
        assert!(
            y[6..].iter().all(|v| v.eq_ignore_ascii_case("nan")),
            "{y:?}"
        );
    }
}

#[test]
fn pending_from_do_step_is_a_failure() {
    fails_alike(
        "pending",
        PENDING,
        0.5,
        6,
        &["error: at t = 0.5: Rogue: fmi2DoStep returned fmi2Pending"],
    );
}

#[test]
fn a_status_outside_the_standard_is_a_failure() {
    fails_alike(
        "status42",
        BAD_STATUS,
        0.5,
        6,
        &["error: at t = 0.5: Rogue: fmi2DoStep returned status 42"],
    );
}

#[test]
fn without_a_fault_the_isolated_run_is_complete() {
    let dir = scratch("none");
    let (status, stderr) = rogue(&dir, NONE, 0.5, &["--isolate"]);
    assert!(status.success(), "{stderr}");
    assert_eq!(names_in(&dir), ["r.csv"]);
    assert_eq!(rows(&dir.join("r.csv")).len(), 11);
}

#[test]
fn a_logger_call_with_a_garbage_environment_is_delivered_by_name() {
    // Each step from 0.5 on logs with componentEnvironment = (void*)1: the run completes and
    // every message reaches stderr under the instance's name, in process and isolated.
    for (name, extra) in [
        ("garbage", &[][..]),
        ("garbage-isolated", &["--isolate"][..]),
    ] {
        let dir = scratch(name);
        let (status, stderr) = rogue(&dir, GARBAGE_ENVIRONMENT, 0.5, extra);
        assert!(status.success(), "{extra:?}: {stderr}");
        assert_eq!(names_in(&dir), ["r.csv"]);
        assert_eq!(rows(&dir.join("r.csv")).len(), 11);
        let logged: Vec<&str> = stderr
            .lines()
            .filter(|l| {
                l.starts_with("[Rogue] fmi2Warning logStatusWarning: a garbage environment at t = ")
            })
            .collect();
        assert_eq!(logged.len(), 5, "{extra:?}: {stderr}");
    }
}

#[test]
fn constant_step_passes_the_nominal_step_to_an_fmu_that_refuses_any_other() {
    // On the grid t_k = k 0.1, t_3 - t_2 = 0.10000000000000003: the exact grid fails there.
    let dir = scratch("strict-exact");
    let (status, stderr) = rogue(&dir, STRICT_STEP, 0.5, &[]);
    assert_eq!(status.code(), Some(1), "{stderr}");
    let line = error_line(&stderr);
    assert!(
        line.contains("at t = 0.2: Rogue: fmi2DoStep returned fmi2Discard")
            && line.contains("step size 0.10000000000000003"),
        "{line}"
    );
    for (name, extra) in [
        ("strict-constant", &["--constant-step"][..]),
        (
            "strict-constant-isolated",
            &["--constant-step", "--isolate"][..],
        ),
    ] {
        let dir = scratch(name);
        let (status, stderr) = rogue(&dir, STRICT_STEP, 0.5, extra);
        assert!(status.success(), "{extra:?}: {stderr}");
        let times: Vec<String> = rows(&dir.join("r.csv"))
            .iter()
            .map(|row| row[0].clone())
            .collect();
        // The rows stay on t0 + k h; only the step passed changes.
        let grid: Vec<String> = (0..=10).map(|k| format!("{:?}", k as f64 * 0.1)).collect();
        assert_eq!(times, grid, "{extra:?}");
    }
}

#[test]
fn constant_step_is_refused_with_adaptive() {
    let dir = scratch("strict-adaptive");
    let (status, stderr) = rogue(&dir, NONE, 0.5, &["--constant-step", "--adaptive", "1e-3"]);
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(error_line(&stderr).contains("--constant-step"), "{stderr}");
    assert!(names_in(&dir).is_empty());
}

/// With `--isolate` the adaptive run's save goes to the child with the step after it: its
/// failure is still reported as the save's, at the pair's start, the step not blamed (and
/// not made), and the rows kept are the in-process run's.
#[test]
fn a_failed_save_is_reported_as_itself_in_process_and_isolated() {
    let mut reports = Vec::new();
    for isolate in [false, true] {
        let dir = scratch(&format!("save-fails-{isolate}"));
        let mut args = strings(&["run"]);
        args.push(packaged("test/Rogue.fmu").display().to_string());
        // Dyadic steps: pairs of 0.0625 s land on 0.5 exactly, where the save fails.
        args.extend(strings(&[
            "--stop",
            "1",
            "--step",
            "0.125",
            "--adaptive",
            "1",
        ]));
        args.extend(strings(&["--param", &format!("Rogue.mode={SAVE_FAILS}")]));
        args.extend(strings(&["--param", "Rogue.fault_time=0.5", "--out"]));
        args.push(dir.join("r.csv").display().to_string());
        if isolate {
            args.push("--isolate".into());
        }
        let (status, stderr) = cosim(&args);
        assert_eq!(status.code(), Some(1), "{stderr}");
        let line = error_line(&stderr);
        assert!(
            line.starts_with(
                "error: at t = 0.5: Rogue: fmi2GetFMUstate returned fmi2Error: deliberate \
                 fmi2GetFMUstate failure at t = 0.5"
            ),
            "isolate {isolate}: {line}"
        );
        assert!(!line.contains("fmi2DoStep"), "{line}");
        assert_kept(&dir, "r", line, 5, 0.125);
        reports.push((
            stderr.replace(&dir.display().to_string(), "DIR"),
            fs::read(dir.join("r.incomplete.csv")).unwrap(),
        ));
    }
    assert_eq!(
        reports[0], reports[1],
        "isolation changed the report or the rows"
    );
}

/// The pid in "(pid N)".
fn pid_in(line: &str) -> u32 {
    let start = line.find("(pid ").unwrap() + 5;
    let end = start + line[start..].find(')').unwrap();
    line[start..end].parse().unwrap()
}

/// Whether a process exists and is not a zombie.
fn alive(pid: u32) -> bool {
    match fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => {
            let state = stat.rsplit(')').next().unwrap().split_whitespace().next();
            state != Some("Z")
        }
        Err(_) => false,
    }
}

#[test]
fn a_segfault_in_do_step_is_reported_with_its_signal() {
    let dir = scratch("segfault");
    let (status, stderr) = rogue(&dir, SEGFAULT, 0.5, &["--isolate"]);
    assert_eq!(status.code(), Some(1), "{stderr}");
    let line = error_line(&stderr);
    assert!(
        line.starts_with(
            "error: at t = 0.5: Rogue: fmi2DoStep returned nothing: the slave process (pid "
        ),
        "{line}"
    );
    assert!(
        line.contains(") was killed by signal 11 (SIGSEGV)"),
        "{line}"
    );
    assert_kept(&dir, "r", line, 6, 0.1);
}

#[test]
fn a_hang_in_do_step_times_out_and_the_process_is_killed() {
    let dir = scratch("hang");
    let (status, stderr) = rogue(&dir, HANG, 0.5, &["--isolate", "--call-timeout", "1"]);
    assert_eq!(status.code(), Some(1), "{stderr}");
    let line = error_line(&stderr);
    assert!(
        line.starts_with(
            "error: at t = 0.5: Rogue: fmi2DoStep returned nothing: no answer within 1 s"
        ),
        "{line}"
    );
    assert!(line.contains(") was killed"), "{line}");
    assert!(
        !alive(pid_in(line)),
        "the hung process is still there: {line}"
    );
    assert_kept(&dir, "r", line, 6, 0.1);
}

#[test]
fn call_timeout_needs_isolate_and_a_positive_number() {
    let dir = scratch("timeout-args");
    for extra in [
        &["--call-timeout", "1"][..],
        &["--isolate", "--call-timeout", "0"],
        &["--isolate", "--call-timeout", "-1"],
        &["--isolate", "--call-timeout", "inf"],
    ] {
        let (status, stderr) = rogue(&dir, ERROR, 0.5, extra);
        assert!(!status.success(), "{extra:?}");
        error_line(&stderr);
        assert!(names_in(&dir).is_empty(), "{extra:?}: {:?}", names_in(&dir));
    }
}

fn arm_control(out: &Path, stop: &str, extra: &[&str]) -> Vec<String> {
    let mut args = strings(&["run"]);
    args.push(packaged("ArmControl.ssp").display().to_string());
    args.extend(strings(&[
        "--parameter-set",
        "fig6",
        "--stop",
        stop,
        "--step",
        "0.001",
        "--out",
    ]));
    args.push(out.display().to_string());
    args.extend(strings(extra));
    args
}

#[test]
fn isolated_results_are_bit_for_bit_the_in_process_results() {
    let dir = scratch("identical");
    let (a, b) = (dir.join("in-process.csv"), dir.join("isolated.csv"));
    let (status, stderr) = cosim(&arm_control(&a, "2", &[]));
    assert!(status.success(), "{stderr}");
    let (status, stderr) = cosim(&arm_control(&b, "2", &["--isolate"]));
    assert!(status.success(), "{stderr}");
    let (a, b) = (fs::read(a).unwrap(), fs::read(b).unwrap());
    assert_eq!(a.iter().filter(|&&c| c == b'\n').count(), 2002);
    assert!(
        a == b,
        "the isolated run's CSV differs from the in-process run's"
    );
    // The fmpy-compatible coupling runs its FMUs through the same isolation.
    let (c, d) = (dir.join("compat.csv"), dir.join("compat-isolated.csv"));
    let (status, stderr) = cosim(&arm_control(&c, "2", &["--compat", "fmpy"]));
    assert!(status.success(), "{stderr}");
    let (status, stderr) = cosim(&arm_control(&d, "2", &["--compat", "fmpy", "--isolate"]));
    assert!(status.success(), "{stderr}");
    let (c, d) = (fs::read(c).unwrap(), fs::read(d).unwrap());
    assert!(c != a, "--compat fmpy must have run its own coupling");
    assert!(
        c == d,
        "the isolated --compat fmpy run differs from the in-process one"
    );
}

/// The temporary results file of a running `cosim` in `dir`, once it holds `bytes`.
fn wait_for_partial(dir: &Path, bytes: u64, child: &mut Child) -> PathBuf {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let partial = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .find(|p| {
                p.file_name()
                    .is_some_and(|n| n.to_string_lossy().ends_with(".partial.csv"))
            });
        if let Some(p) = partial {
            if fs::metadata(&p).is_ok_and(|m| m.len() >= bytes) {
                return p;
            }
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "cosim ended before writing rows"
        );
        assert!(Instant::now() < deadline, "no rows written within 30 s");
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn send(signal: &str, pid: u32) {
    let ok = Command::new("kill")
        .args([signal, &pid.to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill {signal} {pid} failed");
}

/// The processes whose parent is `pid`.
fn children_of(pid: u32) -> Vec<u32> {
    fs::read_dir("/proc")
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter(|p| {
            fs::read_to_string(format!("/proc/{p}/stat")).is_ok_and(|stat| {
                // After the command name in parentheses: state, then the parent's pid.
                let after = stat.rsplit(')').next().unwrap_or("");
                after.split_whitespace().nth(1) == Some(pid.to_string().as_str())
            })
        })
        .collect()
}

/// SIGINT stops a long run between two rows; the rows so far are kept, complete and in
/// order, as the incomplete result, and the exit code is 128 + 2.
fn interrupted_run_keeps_its_rows(name: &str, extra: &[&str]) {
    let dir = scratch(name);
    let out = dir.join("long.csv");
    // Far longer than the test waits; one column keeps the file small.
    let mut args = arm_control(&out, "100000", &["--variables", "plant.q1"]);
    args.extend(strings(extra));
    let mut child = spawn(&args);
    wait_for_partial(&dir, 32 * 1024, &mut child);
    send("-INT", child.id());
    let (status, stderr) = finish(child, Duration::from_secs(30));
    assert_eq!(status.code(), Some(130), "{stderr}");
    let line = error_line(&stderr);
    // "error: at t = T: interrupted by SIGINT (the run is incomplete: N rows kept in ...)"
    let t: f64 = line
        .strip_prefix("error: at t = ")
        .and_then(|rest| rest.split(':').next())
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        line.contains(": interrupted by SIGINT (the run is incomplete: "),
        "{line}"
    );
    let kept = rows(&dir.join("long.incomplete.csv"));
    assert_kept(&dir, "long", line, kept.len(), 0.001);
    // Every row up to the last completed point and none after: the next point is the one
    // the signal stopped.
    // The message writes the time for people (12 significant digits, `0.104` rather than
    // `0.10400000000000001`): the point k h read back to that precision.
    let expected = kept.len() as f64 * 0.001;
    assert!((t - expected).abs() <= 1e-12 * expected.max(1.0), "{line}");
    assert_eq!(
        line.split(": interrupted").next().unwrap(),
        format!("error: at t = {}", master::human::Human(expected)),
        "{line}"
    );
    assert!(kept
        .iter()
        .all(|r| r.len() == 2 && r[1].parse::<f64>().is_ok()));
}

#[test]
fn sigint_keeps_the_rows_so_far() {
    interrupted_run_keeps_its_rows("sigint", &[]);
}

#[test]
fn sigint_keeps_the_rows_so_far_when_isolated() {
    interrupted_run_keeps_its_rows("sigint-isolated", &["--isolate"]);
}

/// SIGKILL cannot be handled: what is left is the temporary file, whose name says it is
/// partial, and no file under the result's name. The slave processes notice their master
/// is gone and exit.
#[test]
fn sigkill_leaves_only_the_partial_file_and_no_orphans() {
    let dir = scratch("sigkill");
    let out = dir.join("long.csv");
    let mut child = spawn(&arm_control(
        &out,
        "100000",
        &["--variables", "plant.q1", "--isolate"],
    ));
    let partial = wait_for_partial(&dir, 1, &mut child);
    let slaves = children_of(child.id());
    assert_eq!(slaves.len(), 2, "one slave process per component");
    send("-KILL", child.id());
    let (status, _) = finish(child, Duration::from_secs(30));
    assert_eq!(status.signal(), Some(9));
    assert_eq!(
        names_in(&dir),
        [partial.file_name().unwrap().to_string_lossy().into_owned()]
    );
    let deadline = Instant::now() + Duration::from_secs(10);
    while slaves.iter().any(|&p| alive(p)) {
        assert!(
            Instant::now() < deadline,
            "slave processes outlived their master"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Ctrl-C while an isolated FMU hangs ends the wait at once, not after the call timeout:
/// the hung process is killed and the rows so far kept.
#[test]
fn sigint_during_a_hang_stops_the_wait() {
    use std::io::BufRead;
    let dir = scratch("sigint-hang");
    let mut args = strings(&["run"]);
    args.push(packaged("test/Rogue.fmu").display().to_string());
    args.extend(strings(&["--stop", "1", "--step", "0.1", "--out"]));
    args.push(dir.join("r.csv").display().to_string());
    args.push("--param".into());
    args.push(format!("Rogue.mode={HANG}"));
    // A timeout far beyond the test's limit: only the signal can end this run in time.
    args.extend(strings(&[
        "--isolate",
        "--call-timeout",
        "600",
        "--verbose",
    ]));
    let mut child = spawn(&args);
    // Rogue logs (with --verbose) just before it starts hanging.
    let mut lines = std::io::BufReader::new(child.stderr.take().unwrap()).lines();
    let mut seen = Vec::new();
    for line in lines.by_ref() {
        let line = line.unwrap();
        let hanging = line.contains("deliberate hang at t = 0.5");
        seen.push(line);
        if hanging {
            break;
        }
    }
    assert!(seen.last().unwrap().contains("deliberate hang"), "{seen:?}");
    send("-INT", child.id());
    let rest = std::thread::spawn(move || lines.map(|l| l.unwrap()).collect::<Vec<_>>());
    let (status, _) = finish(child, Duration::from_secs(30));
    let stderr = rest.join().unwrap().join("\n");
    assert_eq!(status.code(), Some(130), "{stderr}");
    let line = error_line(&stderr);
    assert!(
        line.starts_with(
            "error: at t = 0.5: Rogue: fmi2DoStep returned nothing: interrupted by SIGINT while waiting for the answer; the slave process (pid "
        ),
        "{line}"
    );
    assert!(!alive(pid_in(line)), "{line}");
    assert_kept(&dir, "r", line, 6, 0.1);
}

/// `cosim sweep --constant-step` passes the nominal step as `cosim run --constant-step`
/// does: without it every run of a sweep over the strict FMU fails at t = 0.2, with it
/// every run completes.
#[test]
fn a_sweep_takes_constant_step_as_a_run_does() {
    let sweep = |name: &str, extra: &[&str]| -> (ExitStatus, String, PathBuf) {
        let dir = scratch(name);
        let out = dir.join("s.csv");
        let mut args = strings(&["sweep"]);
        args.push(packaged("test/Rogue.fmu").display().to_string());
        args.extend(strings(&[
            "--stop",
            "1",
            "--step",
            "0.1",
            "--param",
            &format!("mode={STRICT_STEP}"),
            "--grid",
            "fault_time=0.5,0.6",
            "--torque",
            "y",
            "--error",
            "y",
            "--threads",
            "1",
            "--quiet",
            "--out",
        ]));
        args.push(out.display().to_string());
        args.extend(strings(extra));
        let (status, stderr) = cosim(&args);
        (status, stderr, out)
    };
    let (status, stderr, out) = sweep("sweep-exact", &[]);
    assert!(!status.success(), "{stderr}");
    assert!(stderr.contains("every run failed"), "{stderr}");
    assert!(!out.exists());
    let (status, stderr, out) = sweep("sweep-constant", &["--constant-step"]);
    assert!(status.success(), "{stderr}");
    let text = fs::read_to_string(&out).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), 2, "{text}");
    assert!(
        rows.iter().all(|r| r.ends_with(',')),
        "no run failed: {text}"
    );
}
