//! Where a results file goes, and how it gets there without harming what was there.
//!
//! - A regular file (or a name that does not exist yet) is written under a temporary name
//!   beside it and renamed over it only when the run is complete, so an earlier result under
//!   that name stays untouched, byte for byte, until a complete new one replaces it.
//! - A symlink is followed: the temporary file and the rename are beside its target, and the
//!   symlink itself stays.
//! - A FIFO, a character device (`/dev/null`, `/dev/stdout`, a terminal) and `-` (standard
//!   output) are written directly: no temporary file, no rename.
//!
//! Nothing that is not a regular file this run created is ever unlinked or renamed. A run
//! that stops early keeps its rows as `NAME.incomplete.csv` with the reason in
//! `NAME.incomplete.txt`; where an earlier run left files of those names, they stay and
//! this run's go to the first free `NAME.incomplete-2.csv`, `-3`, ... .
//!
//! A run that dies outright (a crash inside an FMU, SIGKILL) cannot do that: its temporary
//! file `.cosim-NAME.XXXXXX.partial.csv` stays. The temporary file is locked while its run
//! lives, so the next run that writes into the same directory finds the unlocked ones and
//! keeps their rows as that run would have, as `NAME.incomplete.csv` with a note.

use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::os::unix::fs::{FileTypeExt, PermissionsExt};
use std::path::{Path, PathBuf};

use super::ResultsError;

pub(super) fn io_error(path: &Path, source: io::Error) -> ResultsError {
    ResultsError::Io {
        path: path.display().to_string(),
        source,
    }
}

pub(super) fn refuse(path: &Path, why: String) -> ResultsError {
    io_error(path, io::Error::other(why))
}

/// Follows `path` through symlinks (relative ones against their own directory) to the
/// name that is not one; that name need not exist.
pub fn resolve(path: &Path) -> io::Result<PathBuf> {
    let mut p = path.to_path_buf();
    // As the kernel's own limit on a path's symlinks.
    for _ in 0..40 {
        match fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let link = fs::read_link(&p)?;
                p = if link.is_absolute() {
                    link
                } else {
                    p.parent().unwrap_or(Path::new("")).join(link)
                };
            }
            _ => return Ok(p),
        }
    }
    Err(io::Error::other("too many levels of symbolic links"))
}

/// What `path` names as an output: a regular file that exists (an earlier result), a
/// regular file to create, or a stream written directly.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// `-`.
    Stdout,
    /// A FIFO or a character device.
    Stream,
    /// A regular file that exists: it is replaced only by a complete new result.
    Earlier,
    /// A regular file to create.
    New,
}

/// Classifies `path` (symlinks followed) and checks that a result can be written there:
/// for a regular file, that its directory exists; a directory, a socket or a block device
/// is refused. Writability is proven by [`Output::open`], which creates the temporary file.
pub fn classify(path: &Path) -> Result<(Kind, PathBuf), ResultsError> {
    if path.as_os_str() == "-" {
        return Ok((Kind::Stdout, path.to_path_buf()));
    }
    let target = resolve(path).map_err(|e| io_error(path, e))?;
    match fs::metadata(&target) {
        Ok(m) if m.is_file() => Ok((Kind::Earlier, target)),
        Ok(m) if m.file_type().is_fifo() || m.file_type().is_char_device() => {
            Ok((Kind::Stream, target))
        }
        Ok(m) if m.is_dir() => Err(refuse(path, "is a directory".into())),
        Ok(_) => Err(refuse(
            path,
            "is neither a regular file, a FIFO nor a character device; cosim writes results \
             only to those"
                .into(),
        )),
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            let dir = directory_of(&target);
            if dir.is_dir() {
                Ok((Kind::New, target))
            } else {
                Err(refuse(
                    path,
                    format!("the directory {} does not exist", dir.display()),
                ))
            }
        }
        Err(e) => Err(io_error(path, e)),
    }
}

fn directory_of(target: &Path) -> PathBuf {
    match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// The note for an error line when `path` holds an earlier result that this run leaves
/// as it was.
pub fn earlier_note(path: &Path) -> Option<String> {
    match classify(path) {
        Ok((Kind::Earlier, _)) => Some(format!("{} is from an earlier run", path.display())),
        _ => None,
    }
}

pub(super) enum Sink {
    Stdout(io::Stdout),
    Stream(File),
    File {
        target: PathBuf,
        /// `None` once persisted or removed.
        temp: Option<tempfile::NamedTempFile>,
    },
}

/// An open destination for a results file (see the module documentation).
pub struct Output {
    pub(super) shown: PathBuf,
    pub(super) kind: Kind,
    pub(super) sink: Sink,
}

impl std::fmt::Debug for Output {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Output")
            .field("shown", &self.shown)
            .field("kind", &self.kind)
            .finish_non_exhaustive()
    }
}

impl Output {
    /// Opens `path` for a result: creates the temporary file beside a regular file's
    /// target (so a directory that cannot be written is found before the run), or opens a
    /// stream for writing (a FIFO's open waits for its reader).
    pub fn open(path: &Path) -> Result<Output, ResultsError> {
        let (kind, target) = classify(path)?;
        let sink = match kind {
            Kind::Stdout => Sink::Stdout(io::stdout()),
            Kind::Stream => Sink::Stream(
                OpenOptions::new()
                    .write(true)
                    .open(&target)
                    .map_err(|e| io_error(path, e))?,
            ),
            Kind::Earlier | Kind::New => {
                // An earlier result's permissions carry over; a new one is readable by
                // others as a plain file would be, not the 0600 of a temporary file.
                let mode = fs::metadata(&target)
                    .map(|m| m.permissions().mode() & 0o7777)
                    .unwrap_or(0o644);
                let dir = directory_of(&target);
                keep_what_dead_runs_left(&dir);
                // The target's name is in the temporary one, so that rows a dead run left
                // can be kept under the name it was writing.
                let name = target
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default();
                let temp = tempfile::Builder::new()
                    .prefix(&format!("{PARTIAL_PREFIX}{name}."))
                    .suffix(partial_suffix(Format::of(path)))
                    .permissions(fs::Permissions::from_mode(mode))
                    .tempfile_in(&dir)
                    .map_err(|e| refuse(path, format!("cannot write in {}: {e}", dir.display())))?;
                // Held until the file is renamed or this process ends, however it ends.
                temp.as_file().lock().map_err(|e| {
                    refuse(path, format!("cannot lock {}: {e}", temp.path().display()))
                })?;
                Sink::File {
                    target,
                    temp: Some(temp),
                }
            }
        };
        Ok(Output {
            shown: path.to_path_buf(),
            kind,
            sink,
        })
    }

    pub fn kind(&self) -> Kind {
        self.kind
    }

    /// The path as given.
    pub fn shown(&self) -> &Path {
        &self.shown
    }

    /// Writes to the stream, or to the temporary file.
    pub fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        match &mut self.sink {
            Sink::Stdout(out) => {
                let mut out = out.lock();
                out.write_all(bytes)?;
                out.flush()
            }
            Sink::Stream(file) => file.write_all(bytes),
            Sink::File { temp, .. } => match temp {
                Some(temp) => temp.as_file_mut().write_all(bytes),
                None => Err(io::Error::other("the results file is already closed")),
            },
        }
    }

    /// Overwrites bytes written before, at `offset` from the file's start: for a format
    /// whose header holds what is known only at the end. A stream cannot.
    pub(super) fn write_at(&mut self, offset: u64, bytes: &[u8]) -> io::Result<()> {
        use std::os::unix::fs::FileExt;
        match &mut self.sink {
            Sink::File {
                temp: Some(temp), ..
            } => temp.as_file().write_all_at(bytes, offset),
            Sink::File { temp: None, .. } => {
                Err(io::Error::other("the results file is already closed"))
            }
            Sink::Stdout(_) | Sink::Stream(_) => Err(io::Error::other(
                "a stream cannot be rewritten where it was written before",
            )),
        }
    }

    /// Makes the result complete: renames the temporary file over the target (the
    /// symlink, if one was named, stays and now points at the new result).
    pub(super) fn commit_in_place(&mut self) -> Result<(), ResultsError> {
        let shown = self.shown.clone();
        if let Sink::File { target, temp } = &mut self.sink {
            if let Some(t) = temp.take() {
                t.as_file().sync_all().map_err(|e| io_error(&shown, e))?;
                t.persist(&*target).map_err(|e| io_error(&shown, e.error))?;
            }
        }
        Ok(())
    }

    /// Completes a whole result written with [`Output::write_all`]; returns the path as given.
    pub fn commit(mut self) -> Result<PathBuf, ResultsError> {
        if let Sink::Stdout(out) = &mut self.sink {
            out.flush().map_err(|e| io_error(&self.shown, e))?;
        }
        self.commit_in_place()?;
        Ok(self.shown.clone())
    }

    /// Keeps an incomplete result under fresh `.incomplete` names with `reason` beside it;
    /// a stream has nothing to keep beyond what it was sent.
    pub(super) fn keep_incomplete(&mut self, reason: &str) -> Result<Kept, ResultsError> {
        let shown = self.shown.clone();
        let Sink::File { target, temp } = &mut self.sink else {
            return Ok(Kept::Streamed(shown));
        };
        let Some(mut t) = temp.take() else {
            return Err(refuse(&shown, "the results file is already closed".into()));
        };
        t.as_file().sync_all().map_err(|e| io_error(&shown, e))?;
        for n in 1u32.. {
            let (csv, note) = incomplete_paths_numbered(target, n, Format::of(target));
            if csv.exists() || note.exists() {
                continue;
            }
            let mut file = match OpenOptions::new().write(true).create_new(true).open(&note) {
                Ok(file) => file,
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue,
                Err(e) => {
                    *temp = Some(t);
                    return Err(io_error(&note, e));
                }
            };
            if let Err(e) = writeln!(file, "incomplete run: {reason}") {
                let _ = fs::remove_file(&note);
                *temp = Some(t);
                return Err(io_error(&note, e));
            }
            match t.persist_noclobber(&csv) {
                Ok(_) => return Ok(Kept::File(csv)),
                Err(e) => {
                    // Our own note, just made: it goes with the name it was made for.
                    let _ = fs::remove_file(&note);
                    t = e.file;
                    if e.error.kind() != io::ErrorKind::AlreadyExists {
                        *temp = Some(t);
                        return Err(io_error(&csv, e.error));
                    }
                }
            }
        }
        Err(refuse(
            &shown,
            "no free name for the incomplete result".into(),
        ))
    }
}

/// Where an incomplete result went.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Kept {
    /// In this file (`NAME.incomplete.csv` or a numbered one).
    File(PathBuf),
    /// Written to this stream as the run went.
    Streamed(PathBuf),
}

impl Kept {
    /// "12 rows kept in r.incomplete.csv", "12 rows written to -".
    pub fn describe(&self, rows: u64) -> String {
        match self {
            Kept::File(p) => format!("{rows} rows kept in {}", p.display()),
            Kept::Streamed(p) => format!("{rows} rows written to {}", p.display()),
        }
    }
}

const PARTIAL_PREFIX: &str = ".cosim-";
const PARTIAL_SUFFIXES: [&str; 2] = [".partial.csv", ".partial.mat"];

fn partial_suffix(format: Format) -> &'static str {
    match format {
        Format::Csv => PARTIAL_SUFFIXES[0],
        Format::Mat => PARTIAL_SUFFIXES[1],
    }
}

/// A dead run's temporary file is older than this; a live one is locked within
/// microseconds of being made, and this margin covers that instant.
const PARTIAL_GRACE: std::time::Duration = std::time::Duration::from_secs(5);

/// Keeps the rows of every run that died while writing into `dir` as `NAME.incomplete.csv`
/// (or the next free numbered name) with a note, as that run would have done had it lived;
/// returns where they went. A temporary file is a dead run's when its name says which
/// result it was for, it is older than [`PARTIAL_GRACE`] and no process holds its lock.
/// Anything unexpected (an unreadable directory, a name taken meanwhile) leaves the file
/// where it is: this is a courtesy to an earlier run, never a reason for this one to fail.
pub fn keep_what_dead_runs_left(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut kept = Vec::new();
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        let Some(name) = file_name.to_str() else {
            continue;
        };
        // `.cosim-r.csv.XXXXXX.partial.csv` was writing `r.csv`; the older unnamed
        // `.cosim-XXXXXX.partial.csv` is left alone.
        let Some(target) = name
            .strip_prefix(PARTIAL_PREFIX)
            .and_then(|n| PARTIAL_SUFFIXES.iter().find_map(|s| n.strip_suffix(s)))
            .and_then(|n| n.rsplit_once('.'))
            .map(|(target, _random)| target)
            .filter(|t| !t.is_empty())
        else {
            continue;
        };
        let partial = entry.path();
        let Ok(metadata) = fs::symlink_metadata(&partial) else {
            continue;
        };
        let old = metadata
            .modified()
            .ok()
            .and_then(|m| m.elapsed().ok())
            .is_some_and(|age| age > PARTIAL_GRACE);
        if !metadata.is_file() || !old {
            continue;
        }
        let Ok(file) = File::open(&partial) else {
            continue;
        };
        if file.try_lock().is_err() {
            continue;
        }
        if let Some(csv) = keep_as_incomplete(&partial, &dir.join(target)) {
            kept.push(csv);
        }
    }
    kept
}

/// Moves a dead run's `partial` to the first free incomplete name of `target`, with a note.
fn keep_as_incomplete(partial: &Path, target: &Path) -> Option<PathBuf> {
    for n in 1u32..1000 {
        let (csv, note) = incomplete_paths_numbered(target, n, Format::of(target));
        if csv.exists() || note.exists() {
            continue;
        }
        let mut file = match OpenOptions::new().write(true).create_new(true).open(&note) {
            Ok(file) => file,
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue,
            Err(_) => return None,
        };
        let written = writeln!(
            file,
            "incomplete run: the cosim run writing {} ended without finishing it (killed,              or crashed inside an FMU); a later run found its rows in {} and kept them here",
            target.display(),
            partial.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned())
        )
        .and_then(|()| match Format::of(target) {
            // A MAT file's sizes are written when it is complete.
            Format::Mat => writeln!(
                file,
                "its matrix sizes were never written, so MAT readers may refuse it; the rows \
                 are there as written"
            ),
            Format::Csv => Ok(()),
        });
        // A hard link never replaces an existing name; the temporary name goes only once
        // the rows have their own.
        if written.is_ok() && fs::hard_link(partial, &csv).is_ok() {
            let _ = fs::remove_file(partial);
            return Some(csv);
        }
        // Our own note, just made: it goes with the name it was made for.
        let _ = fs::remove_file(&note);
        if !csv.exists() {
            return None;
        }
    }
    None
}

/// `r.csv` -> (`r.incomplete.csv`, `r.incomplete.txt`), whatever the extension (a sweep's
/// journal is CSV).
pub fn incomplete_paths(destination: &Path) -> (PathBuf, PathBuf) {
    incomplete_paths_numbered(destination, 1, Format::Csv)
}

/// What a run's incomplete result is kept as: `r.mat` -> (`r.incomplete.mat`,
/// `r.incomplete.txt`), any other name as [`incomplete_paths`].
pub fn incomplete_result_paths(destination: &Path) -> (PathBuf, PathBuf) {
    incomplete_paths_numbered(destination, 1, Format::of(destination))
}

/// The format of a results file, by its name: `.mat` (any case) is a MAT file, anything
/// else (`.csv`, no extension, `-`) CSV.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Csv,
    Mat,
}

impl Format {
    pub fn of(path: &Path) -> Format {
        match path.extension() {
            Some(e) if e.eq_ignore_ascii_case("mat") => Format::Mat,
            _ => Format::Csv,
        }
    }

    fn extension(self) -> &'static str {
        match self {
            Format::Csv => "csv",
            Format::Mat => "mat",
        }
    }
}

/// The `n`-th choice: 1 is `r.incomplete.csv`, 2 is `r.incomplete-2.csv`, ...
fn incomplete_paths_numbered(destination: &Path, n: u32, format: Format) -> (PathBuf, PathBuf) {
    let stem = destination
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "results".into());
    let tag = if n <= 1 {
        String::new()
    } else {
        format!("-{n}")
    };
    (
        destination.with_file_name(format!("{stem}.incomplete{tag}.{}", format.extension())),
        destination.with_file_name(format!("{stem}.incomplete{tag}.txt")),
    )
}
