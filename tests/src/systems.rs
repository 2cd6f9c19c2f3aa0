//! Systems and broken FMUs made on the fly, and the `cosim` binary run on them: the master's
//! acceptance tests drive the real command line over the packaged FMUs, so what they check
//! is what a user gets.

use std::ffi::OsStr;
use std::fs::File;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::Command;

use master::results::{read_csv, Table};

use crate::fmu_path;

pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(PathBuf::from)
        .unwrap_or_default()
}

/// The `cosim` binary: `COSIM_BIN` when set, otherwise the one `cargo build -p cosim --bin
/// cosim` makes now (a no-op when it is up to date), with the profile and in the target
/// directory of the test that asks, so that it is never a stale binary from an earlier
/// build. This crate cannot depend on another crate's binary (`CARGO_BIN_EXE_cosim` exists
/// only in the cosim crate's own tests); cargo releases its build lock before it runs the tests, so
/// the build does not wait on the `cargo test` that started this one. Built once per process.
pub fn cosim_binary() -> PathBuf {
    static BINARY: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    BINARY.get_or_init(build_cosim).clone()
}

fn build_cosim() -> PathBuf {
    if let Some(path) = std::env::var_os("COSIM_BIN") {
        return PathBuf::from(path);
    }
    // This test runs as <target dir>[/<triple>]/<profile dir>/deps/<test>; the root of the
    // target directory is the one holding CACHEDIR.TAG.
    let exe = std::env::current_exe().unwrap_or_else(|e| panic!("the test's own path: {e}"));
    let profile_dir = match exe.parent().and_then(Path::parent) {
        Some(dir) => dir.to_path_buf(),
        None => panic!("{} is not under a cargo target directory", exe.display()),
    };
    let mut target_dir = profile_dir
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let mut command = Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()));
    command
        .current_dir(workspace_root())
        .args(["build", "--quiet", "-p", "cosim", "--bin", "cosim"]);
    if !target_dir.join("CACHEDIR.TAG").exists() {
        if let (Some(triple), Some(parent)) = (target_dir.file_name(), target_dir.parent()) {
            command.arg("--target").arg(triple);
            target_dir = parent.to_path_buf();
        }
    }
    let profile = match profile_dir.file_name().and_then(|n| n.to_str()) {
        Some("debug") => "dev".to_string(),
        Some(name) => name.to_string(),
        None => panic!("no profile directory in {}", exe.display()),
    };
    command
        .arg("--profile")
        .arg(&profile)
        .arg("--target-dir")
        .arg(&target_dir);
    let out = match command.output() {
        Ok(out) => out,
        Err(e) => panic!("cannot start cargo to build cosim: {e}"),
    };
    assert!(
        out.status.success(),
        "{command:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let path = profile_dir.join(format!("cosim{}", std::env::consts::EXE_SUFFIX));
    assert!(path.is_file(), "{command:?} made no {}", path.display());
    path
}

/// What one `cosim` invocation did.
#[derive(Debug)]
pub struct Outcome {
    /// None when the process was killed by a signal (an abort, a crash).
    pub code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
}

impl Outcome {
    pub fn stderr_lines(&self) -> Vec<&str> {
        self.stderr.lines().collect()
    }

    /// The lines the master itself wrote (`error: ...`), apart from the FMUs' log lines
    /// (`[instance] status category: message`), which it prints for warnings and worse.
    pub fn error_lines(&self) -> Vec<&str> {
        self.stderr
            .lines()
            .filter(|l| l.starts_with("error:"))
            .collect()
    }
}

/// Runs `cosim` with `RUST_BACKTRACE` unset, so that a panic in the master would show as
/// its one-line panic message rather than depend on the caller's environment.
pub fn cosim<S: AsRef<OsStr>>(args: &[S]) -> Outcome {
    let out = match Command::new(cosim_binary())
        .args(args)
        .env_remove("RUST_BACKTRACE")
        .env_remove("RUST_LIB_BACKTRACE")
        .output()
    {
        Ok(out) => out,
        Err(e) => panic!("cannot start cosim: {e}"),
    };
    Outcome {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// The names of the entries of a directory, sorted.
pub fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = match std::fs::read_dir(dir) {
        Ok(rd) => rd
            .map(|e| match e {
                Ok(e) => e.file_name().to_string_lossy().into_owned(),
                Err(e) => panic!("{}: {e}", dir.display()),
            })
            .collect(),
        Err(e) => panic!("{}: {e}", dir.display()),
    };
    names.sort();
    names
}

pub fn results(path: &Path) -> Table {
    match read_csv(path) {
        Ok(t) => t,
        Err(e) => panic!("{e}"),
    }
}

/// A column by name, `time` included (the table keeps it apart from the names).
pub fn column(table: &Table, name: &str) -> Vec<f64> {
    if name == "time" {
        return table.rows.iter().map(|r| r[0]).collect();
    }
    match table.column(name) {
        Some(c) => c,
        None => panic!("no column {name} in {:?}", table.names),
    }
}

/// An SSP directory: a SystemStructure.ssd and copies of the packaged FMUs under resources/.
#[derive(Default)]
pub struct SspBuilder {
    components: Vec<(String, String)>,
    connections: Vec<(String, String)>,
}

impl SspBuilder {
    pub fn new() -> SspBuilder {
        SspBuilder::default()
    }

    /// `fmu` is relative to target/fmu (e.g. `test/Feedthrough.fmu`).
    pub fn component(mut self, name: &str, fmu: &str) -> SspBuilder {
        self.components.push((name.into(), fmu.into()));
        self
    }

    /// `from` and `to` as `instance.variable`.
    pub fn connect(mut self, from: &str, to: &str) -> SspBuilder {
        self.connections.push((from.into(), to.into()));
        self
    }

    pub fn ssd(&self) -> String {
        let mut text = String::from(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n\
             <ssd:SystemStructureDescription \
             xmlns:ssd=\"http://ssp-standard.org/SSP1/SystemStructureDescription\" \
             version=\"1.0\" name=\"Test\">\n  <ssd:System name=\"Test\">\n    <ssd:Elements>\n",
        );
        for (name, fmu) in &self.components {
            let file = Path::new(fmu)
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default();
            text.push_str(&format!(
                "      <ssd:Component name=\"{name}\" \
                 type=\"application/x-fmu-sharedlibrary\" source=\"resources/{file}\"/>\n"
            ));
        }
        text.push_str("    </ssd:Elements>\n    <ssd:Connections>\n");
        for (from, to) in &self.connections {
            let split = |s: &str| match s.split_once('.') {
                Some((a, b)) => (a.to_string(), b.to_string()),
                None => panic!("connection end {s} is not instance.variable"),
            };
            let ((fe, fc), (te, tc)) = (split(from), split(to));
            text.push_str(&format!(
                "      <ssd:Connection startElement=\"{fe}\" startConnector=\"{fc}\" \
                 endElement=\"{te}\" endConnector=\"{tc}\"/>\n"
            ));
        }
        text.push_str(
            "    </ssd:Connections>\n  </ssd:System>\n</ssd:SystemStructureDescription>\n",
        );
        text
    }

    /// Writes the SSP into `dir` (created if needed) and returns `dir`.
    pub fn write(&self, dir: &Path) -> PathBuf {
        let resources = dir.join("resources");
        if let Err(e) = std::fs::create_dir_all(&resources) {
            panic!("{}: {e}", resources.display());
        }
        for (_, fmu) in &self.components {
            let from = fmu_path(fmu);
            assert!(
                from.is_file(),
                "{} is missing: run `cargo xtask fmus` first",
                from.display()
            );
            let to = resources.join(from.file_name().unwrap_or_default());
            if let Err(e) = std::fs::copy(&from, &to) {
                panic!("{} -> {}: {e}", from.display(), to.display());
            }
        }
        let ssd = dir.join("SystemStructure.ssd");
        if let Err(e) = std::fs::write(&ssd, self.ssd()) {
            panic!("{}: {e}", ssd.display());
        }
        dir.to_path_buf()
    }
}

/// What to do with one entry when copying an FMU.
pub enum Edit {
    Keep,
    Drop,
    Replace(Vec<u8>),
}

/// Copies the zip at `from` to `to`, entry by entry, through `edit(name, contents)`.
pub fn rewrite_zip(from: &Path, to: &Path, mut edit: impl FnMut(&str, &[u8]) -> Edit) {
    let input = match File::open(from) {
        Ok(f) => f,
        Err(e) => panic!("{}: {e}", from.display()),
    };
    let mut archive = match zip::ZipArchive::new(input) {
        Ok(a) => a,
        Err(e) => panic!("{}: {e}", from.display()),
    };
    let output = match File::create(to) {
        Ok(f) => f,
        Err(e) => panic!("{}: {e}", to.display()),
    };
    let mut writer = zip::ZipWriter::new(output);
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    for i in 0..archive.len() {
        let mut entry = match archive.by_index(i) {
            Ok(e) => e,
            Err(e) => panic!("{} entry {i}: {e}", from.display()),
        };
        if entry.is_dir() {
            continue;
        }
        let name = entry.name().to_string();
        let mut contents = Vec::new();
        if let Err(e) = entry.read_to_end(&mut contents) {
            panic!("{} {name}: {e}", from.display());
        }
        let contents = match edit(&name, &contents) {
            Edit::Keep => contents,
            Edit::Drop => continue,
            Edit::Replace(new) => new,
        };
        if let Err(e) = writer
            .start_file(name.as_str(), options)
            .map_err(std::io::Error::other)
            .and_then(|()| writer.write_all(&contents))
        {
            panic!("{} {name}: {e}", to.display());
        }
    }
    if let Err(e) = writer.finish() {
        panic!("{}: {e}", to.display());
    }
}

/// The text of one entry of a zip.
pub fn zip_text(fmu: &Path, entry: &str) -> String {
    let file = match File::open(fmu) {
        Ok(f) => f,
        Err(e) => panic!("{}: {e}", fmu.display()),
    };
    let mut archive = match zip::ZipArchive::new(file) {
        Ok(a) => a,
        Err(e) => panic!("{}: {e}", fmu.display()),
    };
    let mut text = String::new();
    match archive.by_name(entry) {
        Ok(mut e) => {
            if let Err(err) = e.read_to_string(&mut text) {
                panic!("{} {entry}: {err}", fmu.display());
            }
        }
        Err(e) => panic!("{} {entry}: {e}", fmu.display()),
    }
    text
}

/// A real shared library of this system that exports no `fmi2*` function: one this test
/// process has mapped already, so nothing is assumed about where the system keeps its
/// libraries. libm and libgcc_s are chosen because loading a second copy of them is harmless
/// (a second libc or loader would not be).
#[cfg(target_os = "linux")]
pub fn library_without_fmi() -> PathBuf {
    let maps = match std::fs::read_to_string("/proc/self/maps") {
        Ok(m) => m,
        Err(e) => panic!("/proc/self/maps: {e}"),
    };
    let mapped: Vec<PathBuf> = maps
        .lines()
        .filter_map(|l| l.split_whitespace().nth(5))
        .map(PathBuf::from)
        .collect();
    for wanted in ["libm.so", "libgcc_s.so"] {
        if let Some(p) = mapped.iter().find(|p| {
            p.file_name()
                .is_some_and(|f| f.to_string_lossy().starts_with(wanted))
        }) {
            return p.clone();
        }
    }
    panic!("neither libm nor libgcc_s is mapped into this process: {mapped:?}");
}
