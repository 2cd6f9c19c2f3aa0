//! `cosim plot` and `cosim run --plot`: a result file's variables against time, drawn by
//! the workspace's `plot` crate (the one the demo report draws its figures with), written
//! under a temporary name and renamed into place only once the whole drawing is there.

use std::path::{Path, PathBuf};

use clap::Args;
use master::results::{self, glob_match};

#[derive(Args, Debug)]
pub struct PlotArgs {
    /// A result of `cosim run`: CSV or MAT (told apart by their contents).
    #[arg(value_name = "RESULT")]
    pub file: PathBuf,
    /// Which columns to draw, comma-separated names or glob patterns (`*`, `?`) matched
    /// against the column names (`plant.q1`), or, where no full name matches, against the
    /// part after the instance name (`q1`); default: every column. A pattern that matches
    /// nothing is an error naming it.
    #[arg(long, value_delimiter = ',', value_name = "LIST")]
    pub variables: Vec<String>,
    /// The drawing: FILE.svg, FILE.png or FILE.html (one self-contained page: the SVG
    /// inline, with a few lines of script of its own to read values under the pointer,
    /// zoom and pan; nothing is fetched from the network). Variables of one unit (a MAT
    /// file's descriptions ending in `[unit]`) share a panel; a variable without a unit,
    /// as every column of a CSV, gets a panel of its own. Rows written twice at one time (the rows
    /// of --record-events around an event) are marked as events.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    Svg,
    Png,
    Html,
}

/// Judges the drawing's destination before anything is read or run: its extension names a
/// format, and its directory exists.
pub fn check_destination(out: &Path) -> Result<(), String> {
    format_of(out).map(|_| ())
}

fn format_of(out: &Path) -> Result<Format, String> {
    let extension = out
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    let format = match extension.as_deref() {
        Some("svg") => Format::Svg,
        Some("png") => Format::Png,
        Some("html" | "htm") => Format::Html,
        _ => {
            return Err(format!(
                "--plot/--out {}: the name must end in .svg, .png or .html",
                out.display()
            ))
        }
    };
    if out.is_dir() {
        return Err(format!("{}: is a directory", out.display()));
    }
    let dir = directory_of(out);
    if !dir.is_dir() {
        return Err(format!(
            "{}: the directory {} does not exist",
            out.display(),
            dir.display()
        ));
    }
    Ok(format)
}

fn directory_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// The columns `patterns` choose, as indices, in the patterns' order, each once.
fn choose(names: &[String], patterns: &[String], file: &Path) -> Result<Vec<usize>, String> {
    if patterns.is_empty() {
        return Ok((0..names.len()).collect());
    }
    let bare = |name: &str| {
        name.split_once('.')
            .map_or(name.to_string(), |(_, v)| v.into())
    };
    let mut chosen = Vec::new();
    for pattern in patterns.iter().map(|p| p.trim()) {
        let mut matched: Vec<usize> = (0..names.len())
            .filter(|&i| glob_match(pattern, &names[i]))
            .collect();
        if matched.is_empty() {
            matched = (0..names.len())
                .filter(|&i| glob_match(pattern, &bare(&names[i])))
                .collect();
        }
        if matched.is_empty() {
            return Err(format!(
                "--variables: `{pattern}` matches no column of {}",
                file.display()
            ));
        }
        for i in matched {
            if !chosen.contains(&i) {
                chosen.push(i);
            }
        }
    }
    Ok(chosen)
}

/// Draws the chosen columns of `file` into `out`.
pub fn plot(file: &Path, patterns: &[String], out: &Path) -> Result<(), String> {
    let format = format_of(out)?;
    let recorded = results::read_result(file).map_err(|e| e.to_string())?;
    let table = &recorded.table;
    let chosen = choose(&table.names, patterns, file)?;
    let time: Vec<f64> = table.rows.iter().map(|r| r[0]).collect();
    let columns: Vec<Vec<f64>> = chosen
        .iter()
        .map(|&i| table.rows.iter().map(|r| r[i + 1]).collect())
        .collect();
    let traces: Vec<plot::Trace<'_>> = chosen
        .iter()
        .zip(&columns)
        .map(|(&i, values)| plot::Trace {
            name: &table.names[i],
            unit: recorded.units[i].as_deref(),
            values,
        })
        .collect();
    let title = file.file_name().map_or_else(
        || file.display().to_string(),
        |n| n.to_string_lossy().into(),
    );
    let figure = plot::time_series(&title, &time, &traces);
    let shown = |e: plot::PlotError| format!("{}: {e}", out.display());
    let bytes = match format {
        Format::Svg => figure.svg().map_err(shown)?.into_bytes(),
        Format::Png => figure.png(out).map_err(shown)?,
        Format::Html => figure.html().map_err(shown)?.into_bytes(),
    };
    write_whole(out, &bytes)
}

/// Writes `bytes` to a temporary file beside `out` and renames it onto `out`: an earlier
/// drawing stays until a whole new one replaces it, and a failure leaves nothing.
fn write_whole(out: &Path, bytes: &[u8]) -> Result<(), String> {
    use std::io::Write;
    let failed = |e: std::io::Error| format!("{}: {e}", out.display());
    let mut temp = tempfile::Builder::new()
        .prefix(".cosim-plot-")
        .suffix(".partial")
        .tempfile_in(directory_of(out))
        .map_err(failed)?;
    temp.write_all(bytes).map_err(failed)?;
    temp.as_file().sync_all().map_err(failed)?;
    // A new file as a plain file would be, not the 0600 of a temporary one.
    let mode = std::fs::metadata(out).map_or(0o644, |m| {
        std::os::unix::fs::PermissionsExt::mode(&m.permissions()) & 0o7777
    });
    std::fs::set_permissions(
        temp.path(),
        std::os::unix::fs::PermissionsExt::from_mode(mode),
    )
    .map_err(failed)?;
    temp.persist(out).map_err(|e| failed(e.error))?;
    Ok(())
}
