//! An FMU's files on disk: a `.fmu` unpacked into a temporary directory, or a directory the
//! user unpacked already.

use std::fs;
use std::io;
use std::path::{Component, Path, PathBuf};

use crate::scratch::ScratchDir;

use super::error::ImportError;

pub const MODEL_DESCRIPTION: &str = "modelDescription.xml";

/// The unpacked files of one FMU. A temporary directory is removed when this is dropped,
/// so it must outlive every library loaded from it (the [`super::Fmu`] keeps both).
#[derive(Debug)]
pub struct FmuArchive {
    source: PathBuf,
    root: PathBuf,
    // Declared last: dropped (and deleted) after everything that refers to `root`.
    _temp: Option<ScratchDir>,
}

impl FmuArchive {
    /// Unpacks the `.fmu` at `path`, or uses `path` as it is if it is a directory.
    pub fn open(path: &Path) -> Result<Self, ImportError> {
        let metadata = fs::metadata(path).map_err(|source| ImportError::Open {
            path: path.to_owned(),
            source,
        })?;
        let open_error = |source| ImportError::Open {
            path: path.to_owned(),
            source,
        };
        let (root, temp) = if metadata.is_dir() {
            (fs::canonicalize(path).map_err(open_error)?, None)
        } else {
            let temp = ScratchDir::new("cosim-fmu-").map_err(open_error)?;
            unpack(path, temp.path())?;
            // Canonical, so the resource URI is absolute and free of symlinked components.
            (
                fs::canonicalize(temp.path()).map_err(open_error)?,
                Some(temp),
            )
        };
        let expected = root.join(MODEL_DESCRIPTION);
        if !expected.is_file() {
            return Err(ImportError::MissingModelDescription {
                path: path.to_owned(),
                expected,
            });
        }
        Ok(FmuArchive {
            source: path.to_owned(),
            root,
            _temp: temp,
        })
    }

    /// As [`FmuArchive::open`], but a directory is copied into a temporary one first, so
    /// that its binary is a file no other load shares: `dlopen` returns the library already
    /// loaded for a path, and an FMU that can be instantiated only once per process needs
    /// a library of its own for each instance.
    pub fn open_private(path: &Path) -> Result<Self, ImportError> {
        if !path.is_dir() {
            return FmuArchive::open(path);
        }
        let open_error = |source| ImportError::Open {
            path: path.to_owned(),
            source,
        };
        let temp = ScratchDir::new("cosim-fmu-").map_err(open_error)?;
        copy_tree(path, temp.path()).map_err(open_error)?;
        let root = fs::canonicalize(temp.path()).map_err(open_error)?;
        Ok(FmuArchive {
            source: path.to_owned(),
            root,
            _temp: Some(temp),
        })
    }

    /// The path the FMU was opened from.
    pub fn source(&self) -> &Path {
        &self.source
    }

    /// The absolute directory holding `modelDescription.xml`, `binaries/`, `resources/`.
    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn model_description_path(&self) -> PathBuf {
        self.root.join(MODEL_DESCRIPTION)
    }

    pub fn resources_dir(&self) -> PathBuf {
        self.root.join("resources")
    }

    /// The `fmuResourceLocation` passed to `fmi2Instantiate`.
    pub fn resource_uri(&self) -> String {
        file_uri_of_dir(&self.resources_dir())
    }

    pub fn read_model_description(&self) -> Result<String, ImportError> {
        let path = self.model_description_path();
        fs::read_to_string(&path)
            .map_err(|source| ImportError::ReadModelDescription { path, source })
    }
}

/// Copies the files and directories under `from` into the existing directory `into`.
fn copy_tree(from: &Path, into: &Path) -> io::Result<()> {
    for entry in fs::read_dir(from)? {
        let entry = entry?;
        let target = into.join(entry.file_name());
        if entry.file_type()?.is_dir() {
            fs::create_dir(&target)?;
            copy_tree(&entry.path(), &target)?;
        } else {
            fs::copy(entry.path(), &target)?;
        }
    }
    Ok(())
}

/// Why an entry name is unsafe to join onto the unpack directory, if it is.
fn unsafe_reason(name: &str) -> Option<&'static str> {
    if name.contains('\0') {
        return Some("a NUL character");
    }
    // Checked on the raw text as well as on the parsed path: a backslash name is a
    // Windows path to whoever unpacks it there.
    if name.starts_with('/')
        || name.starts_with('\\')
        || matches!(name.as_bytes(), [drive, b':', ..] if drive.is_ascii_alphabetic())
    {
        return Some("an absolute path");
    }
    if name.split(['/', '\\']).any(|part| part == "..") {
        return Some("a `..` component");
    }
    for component in Path::new(name).components() {
        match component {
            Component::Normal(_) | Component::CurDir => {}
            Component::ParentDir => return Some("a `..` component"),
            Component::RootDir | Component::Prefix(_) => return Some("an absolute path"),
        }
    }
    None
}

fn unpack(archive_path: &Path, into: &Path) -> Result<(), ImportError> {
    let file = fs::File::open(archive_path).map_err(|source| ImportError::Open {
        path: archive_path.to_owned(),
        source,
    })?;
    unpack_from(io::BufReader::new(file), archive_path, into)
}

/// Unpacks the FMU stored uncompressed at bytes `start .. start + len` of `file` (an SSP
/// holding it) into `into`, as [`FmuArchive::open`] unpacks a `.fmu`, without a copy of the
/// `.fmu`: the entries are read where they lie. `shown` names the FMU in messages. Each
/// entry's own checksum is verified as it is read; the outer entry's, over the whole
/// `.fmu`, is not (nothing reads the whole of it).
pub(crate) fn unpack_stored(
    file: &fs::File,
    start: u64,
    len: u64,
    shown: &Path,
    into: &Path,
) -> Result<(), ImportError> {
    let window = Window {
        file,
        start,
        len,
        at: 0,
    };
    unpack_from(io::BufReader::new(window), shown, into)
}

/// Bytes `start .. start + len` of a file, read with `pread`, so each window keeps its own
/// position whatever else reads the file.
struct Window<'f> {
    file: &'f fs::File,
    start: u64,
    len: u64,
    at: u64,
}

impl io::Read for Window<'_> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        use std::os::unix::fs::FileExt;
        let left = self.len.saturating_sub(self.at);
        let want = buf.len().min(usize::try_from(left).unwrap_or(usize::MAX));
        if want == 0 {
            return Ok(0);
        }
        let read = self.file.read_at(&mut buf[..want], self.start + self.at)?;
        self.at += read as u64;
        Ok(read)
    }
}

impl io::Seek for Window<'_> {
    fn seek(&mut self, to: io::SeekFrom) -> io::Result<u64> {
        let target = match to {
            io::SeekFrom::Start(n) => Some(n),
            io::SeekFrom::End(d) => self.len.checked_add_signed(d),
            io::SeekFrom::Current(d) => self.at.checked_add_signed(d),
        };
        match target {
            Some(n) => {
                self.at = n;
                Ok(n)
            }
            None => Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "seek before the start of the FMU",
            )),
        }
    }
}

/// Whether an entry is one the master uses: the model description, the binaries (every
/// platform's, so a missing one is reported with what there is) and the resources.
/// Documentation, sources and icons stay in the archive.
fn is_needed(name: &str) -> bool {
    let name = name.strip_prefix("./").unwrap_or(name);
    name == MODEL_DESCRIPTION || name.starts_with("binaries/") || name.starts_with("resources/")
}

/// Unpacks the FMU `reader` reads into `into`: every entry name is checked first (nothing
/// is written for an archive with an unsafe one), then the needed entries are written.
fn unpack_from<R: io::Read + io::Seek>(
    reader: R,
    archive_path: &Path,
    into: &Path,
) -> Result<(), ImportError> {
    let mut zip = zip::ZipArchive::new(reader).map_err(|source| ImportError::NotAZip {
        path: archive_path.to_owned(),
        source,
    })?;
    // Check every name before writing anything, so a rejected archive leaves no files.
    for index in 0..zip.len() {
        let entry = zip
            .by_index_raw(index)
            .map_err(|source| ImportError::NotAZip {
                path: archive_path.to_owned(),
                source,
            })?;
        let name = entry.name().to_owned();
        let reason = unsafe_reason(&name).or(if entry.is_symlink() {
            // A symlink entry could point anywhere and a later entry be written through it.
            Some("a symbolic link")
        } else {
            None
        });
        if let Some(reason) = reason {
            return Err(ImportError::UnsafeEntry {
                path: archive_path.to_owned(),
                entry: name,
                reason,
            });
        }
    }
    for index in 0..zip.len() {
        let mut entry = zip.by_index(index).map_err(|source| ImportError::NotAZip {
            path: archive_path.to_owned(),
            source,
        })?;
        let name = entry.name().to_owned();
        if !is_needed(&name) {
            continue;
        }
        let unpack_error = |source| ImportError::Unpack {
            path: archive_path.to_owned(),
            entry: name.clone(),
            source,
        };
        let target = into.join(&name);
        if entry.is_dir() {
            fs::create_dir_all(&target).map_err(unpack_error)?;
            continue;
        }
        if let Some(parent) = target.parent() {
            fs::create_dir_all(parent).map_err(unpack_error)?;
        }
        let mut out = fs::File::create(&target).map_err(unpack_error)?;
        io::copy(&mut entry, &mut out).map_err(unpack_error)?;
    }
    Ok(())
}

/// `file://` + the absolute path of `dir` + `/`, percent-encoding every byte that is not an
/// RFC 3986 unreserved character or a path separator, so spaces, `%`, `#` and non-ASCII
/// names survive the FMU's URI parser.
pub fn file_uri_of_dir(dir: &Path) -> String {
    let mut uri = String::from("file://");
    let bytes = path_bytes(dir);
    if bytes.first() != Some(&b'/') {
        uri.push('/');
    }
    for &byte in bytes.iter() {
        match byte {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'.' | b'_' | b'~' | b'/' => {
                uri.push(char::from(byte));
            }
            _ => uri.push_str(&format!("%{byte:02X}")),
        }
    }
    if !uri.ends_with('/') {
        uri.push('/');
    }
    uri
}

#[cfg(unix)]
fn path_bytes(path: &Path) -> std::borrow::Cow<'_, [u8]> {
    use std::os::unix::ffi::OsStrExt;
    std::borrow::Cow::Borrowed(path.as_os_str().as_bytes())
}

#[cfg(not(unix))]
fn path_bytes(path: &Path) -> std::borrow::Cow<'_, [u8]> {
    // Windows paths: `C:\a b` becomes `/C:/a%20b`; the drive colon must stay unencoded.
    let text = path.to_string_lossy().replace('\\', "/");
    std::borrow::Cow::Owned(text.into_bytes())
}

/// Whether `path` names an FMU (a `.fmu` file or an unpacked FMU directory) rather than a system.
pub fn is_fmu(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("fmu"))
        || (path.is_dir() && path.join("modelDescription.xml").is_file())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;
    use zip::write::SimpleFileOptions;

    fn write_zip(path: &Path, entries: &[(&str, &[u8])]) {
        let mut zip = zip::ZipWriter::new(fs::File::create(path).unwrap());
        for (name, data) in entries {
            zip.start_file(*name, SimpleFileOptions::default()).unwrap();
            zip.write_all(data).unwrap();
        }
        zip.finish().unwrap();
    }

    #[test]
    fn unpacks_a_zip_into_a_temp_dir_removed_on_drop() {
        let dir = tempfile::tempdir().unwrap();
        let fmu = dir.path().join("m.fmu");
        write_zip(
            &fmu,
            &[
                ("modelDescription.xml", b"<fmiModelDescription/>"),
                ("resources/data.txt", b"42"),
            ],
        );
        let archive = FmuArchive::open(&fmu).unwrap();
        let root = archive.root().to_owned();
        assert!(root.is_absolute());
        assert_eq!(
            archive.read_model_description().unwrap(),
            "<fmiModelDescription/>"
        );
        assert_eq!(fs::read(root.join("resources/data.txt")).unwrap(), b"42");
        drop(archive);
        assert!(!root.exists());
    }

    #[test]
    fn rejects_zip_slip_entries_without_writing_anything() {
        let dir = tempfile::tempdir().unwrap();
        for evil in [
            "C:evil.txt",
            "../evil.txt",
            "resources/../../evil.txt",
            "/tmp/evil.txt",
            "..\\evil.txt",
        ] {
            let fmu = dir.path().join("slip.fmu");
            write_zip(&fmu, &[("modelDescription.xml", b"<x/>"), (evil, b"pwned")]);
            match FmuArchive::open(&fmu) {
                Err(ImportError::UnsafeEntry { entry, .. }) => assert_eq!(entry, evil),
                other => panic!("{evil}: expected UnsafeEntry, got {other:?}"),
            }
        }
        assert!(!dir.path().join("evil.txt").exists());
        assert!(!dir.path().parent().unwrap().join("evil.txt").exists());
    }

    #[test]
    fn not_a_zip_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let fmu = dir.path().join("plain.fmu");
        fs::write(&fmu, "this is text").unwrap();
        let error = FmuArchive::open(&fmu).unwrap_err();
        assert!(matches!(error, ImportError::NotAZip { .. }), "{error:?}");
        assert!(error.to_string().contains("plain.fmu"), "{error}");
    }

    #[test]
    fn missing_file_names_the_file() {
        let error = FmuArchive::open(Path::new("no/such/Thing.fmu")).unwrap_err();
        assert!(matches!(error, ImportError::Open { .. }), "{error:?}");
        assert!(error.to_string().contains("no/such/Thing.fmu"), "{error}");
    }

    #[test]
    fn missing_model_description_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let fmu = dir.path().join("empty.fmu");
        write_zip(&fmu, &[("resources/a.txt", b"a")]);
        let error = FmuArchive::open(&fmu).unwrap_err();
        assert!(
            matches!(error, ImportError::MissingModelDescription { .. }),
            "{error:?}"
        );
        assert!(error.to_string().contains("empty.fmu"), "{error}");
        assert!(error.to_string().contains(MODEL_DESCRIPTION), "{error}");
    }

    #[test]
    fn accepts_an_unpacked_directory_and_leaves_it_in_place() {
        let dir = tempfile::tempdir().unwrap();
        fs::write(dir.path().join(MODEL_DESCRIPTION), "<y/>").unwrap();
        let archive = FmuArchive::open(dir.path()).unwrap();
        assert_eq!(archive.root(), fs::canonicalize(dir.path()).unwrap());
        drop(archive);
        assert!(dir.path().join(MODEL_DESCRIPTION).exists());

        let empty = tempfile::tempdir().unwrap();
        assert!(matches!(
            FmuArchive::open(empty.path()),
            Err(ImportError::MissingModelDescription { .. })
        ));
    }

    #[test]
    fn resource_uri_is_absolute_encoded_and_ends_with_a_slash() {
        assert_eq!(
            file_uri_of_dir(Path::new("/tmp/my dir/100%/resources")),
            "file:///tmp/my%20dir/100%25/resources/"
        );
        assert_eq!(
            file_uri_of_dir(Path::new("/a/#b?/ü/")),
            "file:///a/%23b%3F/%C3%BC/"
        );
    }

    #[test]
    fn archive_resource_uri_points_into_its_root() {
        let dir = tempfile::tempdir().unwrap();
        let spaced = dir.path().join("with space %");
        fs::create_dir(&spaced).unwrap();
        fs::write(spaced.join(MODEL_DESCRIPTION), "<y/>").unwrap();
        let archive = FmuArchive::open(&spaced).unwrap();
        let uri = archive.resource_uri();
        assert!(uri.starts_with("file:///"), "{uri}");
        assert!(uri.ends_with("/with%20space%20%25/resources/"), "{uri}");
    }
}
