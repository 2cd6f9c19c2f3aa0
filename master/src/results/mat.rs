//! Results as a Modelica/Dymola trajectory file: MATLAB level 4 matrices, in the order
//! tools that read the format expect:
//!
//! - `Aclass`: 4 x 11 characters, the rows `Atrajectory`, `1.1`, an empty one and
//!   `binTrans` (every matrix below is stored transposed: one variable, or one time point,
//!   per column, so that rows can be appended as the run produces them);
//! - `name`, `description`: one column of characters per variable (`time` first), padded
//!   with NUL bytes to the longest; a description is the model description's, followed by
//!   the variable's `[unit]` when it has one;
//! - `dataInfo`: one column of four int32 per variable: the data matrix it is in (0 for
//!   `time`, the abscissa of both), its 1-based row there (`time` is row 1 of each), the
//!   interpolation (0, linear) and the extrapolation (-1, none outside the recorded interval;
//!   0, hold, for the values of `data_1`);
//! - `data_1`: the recorded variables whose variability says they cannot change during the
//!   run (constants and parameters), at the first and the last row: `time` then those
//!   variables, two columns;
//! - `data_2`: every other recorded variable, `time` first, one column per row.
//!
//! Everything before `data_2`'s values is written when the file is opened, with the two
//! numbers known only at the end (the last row's `data_1` column, the number of rows) as
//! placeholders that [`MatWriter::finish`] overwrites in place. That is why a MAT result goes
//! to a regular file only, never to a stream. Values are float64: a reader gets back the
//! exact `f64` of each row, and Integer and Boolean values as the same numbers the CSV has.

use std::io;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use super::destination::{io_error, refuse, Kept, Kind, Output, Sink};
use super::{Columns, ResultsError, Table};
use crate::algorithm::{Observer, Values};
use crate::human::Human;
use crate::interrupt;
use crate::system::{Carrier, System};
use model_description::table::Variability;

/// Rows' bytes are handed to the file in pieces of about this size.
const FLUSH: usize = 64 * 1024;

/// MAT v4 type codes (`MOPT`: little-endian IEEE, precision, full numeric or text).
const DOUBLE: i32 = 0;
const INT32: i32 = 20;
const TEXT: i32 = 51;

/// What a MAT file says of a column beside its name.
#[derive(Clone, Debug, PartialEq)]
pub struct MatColumn {
    /// The variable's description and `[unit]`, as Dymola writes them, either alone, or
    /// empty.
    pub description: String,
    /// A constant or a parameter: stored in `data_1`.
    pub constant: bool,
}

impl MatColumn {
    /// Each column of `columns` as `system` describes it; a column that names no variable
    /// of `system` (a connector of `--compat`) is a trajectory without a unit.
    pub fn describe(system: &System, columns: &Columns) -> Vec<MatColumn> {
        columns
            .names
            .iter()
            .map(|name| match system.find(name) {
                Some(r) => {
                    let v = system.variable(r);
                    MatColumn {
                        description: match (v.description.as_deref().map(str::trim), &v.unit) {
                            (Some(d), Some(u)) if !d.is_empty() => format!("{d} [{u}]"),
                            (_, Some(u)) => format!("[{u}]"),
                            (Some(d), None) => d.to_string(),
                            (None, None) => String::new(),
                        },
                        constant: matches!(
                            v.variability,
                            Variability::Constant | Variability::Fixed | Variability::Tunable
                        ),
                    }
                }
                None => MatColumn {
                    description: String::new(),
                    constant: false,
                },
            })
            .collect()
    }
}

/// Appends a MAT v4 matrix header: type, rows, columns, no imaginary part, the name.
fn header(out: &mut Vec<u8>, name: &str, kind: i32, rows: u32, columns: u32) {
    let name_len = u32::try_from(name.len() + 1).unwrap_or(u32::MAX);
    for n in [kind as u32, rows, columns, 0, name_len] {
        out.extend_from_slice(&n.to_le_bytes());
    }
    out.extend_from_slice(name.as_bytes());
    out.push(0);
}

/// A character matrix, each string one column (stored transposed, as `binTrans` says),
/// padded with NUL bytes; `by_rows` stores it the other way round (for `Aclass`).
fn text_matrix(out: &mut Vec<u8>, name: &str, strings: &[&str], by_rows: bool) {
    let width = strings.iter().map(|s| s.len()).max().unwrap_or(0);
    let count = u32::try_from(strings.len()).unwrap_or(u32::MAX);
    let w = u32::try_from(width).unwrap_or(u32::MAX);
    let byte = |s: &str, i: usize| s.as_bytes().get(i).copied().unwrap_or(0);
    if by_rows {
        header(out, name, TEXT, count, w);
        // Column-major: the i-th character of every string, then the next.
        for i in 0..width {
            out.extend(strings.iter().map(|s| byte(s, i)));
        }
    } else {
        header(out, name, TEXT, w, count);
        for s in strings {
            out.extend((0..width).map(|i| byte(s, i)));
        }
    }
}

/// Where each recorded column goes.
struct Layout {
    columns: Columns,
    /// Per column: stored in `data_1`.
    constant: Vec<bool>,
    /// Rows of `data_1`, `time` included.
    n1: usize,
    /// Byte offset of `data_1`'s values, and of `data_2`'s column count.
    data_1_at: u64,
    data_2_columns_at: u64,
}

/// The fixed part of the file, and where the numbers to patch are in it.
fn prologue(columns: &Columns, info: &[MatColumn]) -> (Vec<u8>, Layout) {
    let mut out = Vec::new();
    text_matrix(
        &mut out,
        "Aclass",
        &["Atrajectory", "1.1", "", "binTrans"],
        true,
    );
    let mut names: Vec<&str> = vec!["time"];
    names.extend(columns.names.iter().map(String::as_str));
    text_matrix(&mut out, "name", &names, false);
    let mut descriptions: Vec<&str> = vec!["Time in [s]"];
    descriptions.extend(
        (0..columns.names.len()).map(|i| info.get(i).map_or("", |c| c.description.as_str())),
    );
    text_matrix(&mut out, "description", &descriptions, false);
    let constant: Vec<bool> = (0..columns.names.len())
        .map(|i| info.get(i).is_some_and(|c| c.constant))
        .collect();
    let count = u32::try_from(names.len()).unwrap_or(u32::MAX);
    header(&mut out, "dataInfo", INT32, 4, count);
    let (mut n1, mut n2) = (1i32, 1i32);
    for quad in [[0, 1, 0, -1]].into_iter().chain(constant.iter().map(|&c| {
        if c {
            n1 += 1;
            [1, n1, 0, 0]
        } else {
            n2 += 1;
            [2, n2, 0, -1]
        }
    })) {
        for n in quad {
            out.extend_from_slice(&n.to_le_bytes());
        }
    }
    let (n1, n2) = (n1 as usize, n2 as usize);
    header(
        &mut out,
        "data_1",
        DOUBLE,
        u32::try_from(n1).unwrap_or(u32::MAX),
        2,
    );
    let data_1_at = out.len() as u64;
    // Placeholders until the first and the last rows are known.
    out.extend(std::iter::repeat_n(0u8, 2 * n1 * 8));
    let data_2_columns_at = out.len() as u64 + 8;
    header(
        &mut out,
        "data_2",
        DOUBLE,
        u32::try_from(n2).unwrap_or(u32::MAX),
        0,
    );
    let layout = Layout {
        columns: columns.clone(),
        constant,
        n1,
        data_1_at,
        data_2_columns_at,
    };
    (out, layout)
}

struct State {
    layout: Layout,
    output: Output,
    /// Rows' bytes not yet handed to the file.
    pending: Vec<u8>,
    rows: u64,
    /// `data_1`'s columns: `time` and the constants at the first and at the latest row.
    first: Vec<f64>,
    last: Vec<f64>,
    last_time: Option<f64>,
    /// The first write error, until it is reported; set, nothing more is written.
    error: Option<io::Error>,
    failed: bool,
    earlier: Option<String>,
}

impl State {
    fn write(&mut self, bytes: &[u8]) {
        if self.failed {
            return;
        }
        if let Err(e) = self.output.write_all(bytes) {
            self.failed = true;
            self.error = Some(e);
        }
    }

    fn flush(&mut self) {
        let pending = std::mem::take(&mut self.pending);
        self.write(&pending);
        self.pending = pending;
        self.pending.clear();
    }

    /// Writes what is left and the numbers the prologue left open.
    fn complete(&mut self) -> io::Result<()> {
        self.flush();
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        if self.failed {
            return Err(io::Error::other("a write to it failed before"));
        }
        let mut data_1 = Vec::with_capacity(2 * self.layout.n1 * 8);
        let nan = vec![f64::NAN; self.layout.n1];
        let (first, last) = if self.rows == 0 {
            (&nan, &nan)
        } else {
            (&self.first, &self.last)
        };
        for x in first.iter().chain(last.iter()) {
            data_1.extend_from_slice(&x.to_le_bytes());
        }
        let rows = u32::try_from(self.rows)
            .map_err(|_| io::Error::other("more rows than a MAT v4 matrix can hold"))?;
        self.output.write_at(self.layout.data_1_at, &data_1)?;
        self.output
            .write_at(self.layout.data_2_columns_at, &rows.to_le_bytes())
    }
}

/// Locks `m`: a panic elsewhere does not make the rows unreadable.
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Writes rows into a MAT file as the run produces them (see the module documentation).
pub struct MatWriter {
    state: Arc<Mutex<State>>,
    rescue: Option<Arc<dyn interrupt::Rescue>>,
}

/// Refuses a stream (`-`, a FIFO, a device) as a MAT file's destination, before anything
/// is opened or run.
pub fn check_destination(path: &Path) -> Result<(), ResultsError> {
    let (kind, _) = super::destination::classify(path)?;
    check_kind(path, kind)
}

fn check_kind(path: &Path, kind: Kind) -> Result<(), ResultsError> {
    match kind {
        Kind::Earlier | Kind::New => Ok(()),
        Kind::Stdout | Kind::Stream => Err(refuse(
            path,
            "a MAT result is written only to a regular file (its header holds the number \
             of rows, known at the end); write CSV to a stream"
                .into(),
        )),
    }
}

impl MatWriter {
    /// Writes everything before the rows to `output`, a regular file's destination.
    pub fn new(
        output: Output,
        columns: Columns,
        info: &[MatColumn],
    ) -> Result<MatWriter, ResultsError> {
        // Before the file is made: a refused result leaves nothing behind.
        if let Some(at) = columns
            .slots
            .iter()
            .position(|s| s.carrier == Carrier::Text)
        {
            return Err(ResultsError::TextInNumbers {
                name: columns.names[at].clone(),
                destination: "a MAT result",
            });
        }
        check_kind(output.shown(), output.kind())?;
        let earlier = (output.kind() == Kind::Earlier)
            .then(|| format!("{} is from an earlier run", output.shown().display()));
        let (prologue, layout) = prologue(&columns, info);
        let n1 = layout.n1;
        let mut state = State {
            layout,
            output,
            pending: Vec::with_capacity(2 * FLUSH),
            rows: 0,
            first: Vec::with_capacity(n1),
            last: Vec::with_capacity(n1),
            last_time: None,
            error: None,
            failed: false,
            earlier,
        };
        state.write(&prologue);
        if let Some(e) = state.error.take() {
            return Err(io_error(state.output.shown(), e));
        }
        let state = Arc::new(Mutex::new(state));
        let rescue = interrupt::installed().then(|| {
            let r: Arc<dyn interrupt::Rescue> = Arc::new(RescueRows(Arc::clone(&state)));
            interrupt::set_rescue(Some(Arc::clone(&r)));
            r
        });
        Ok(MatWriter { state, rescue })
    }

    /// Rows recorded so far.
    pub fn rows(&self) -> u64 {
        lock(&self.state).rows
    }

    /// Completes the file and renames it into place; returns the path as given.
    pub fn finish(mut self) -> Result<PathBuf, ResultsError> {
        self.forget_rescue();
        let mut state = lock(&self.state);
        let shown = state.output.shown().to_path_buf();
        state.complete().map_err(|e| io_error(&shown, e))?;
        state.output.commit_in_place()?;
        Ok(shown)
    }

    /// Completes the file with the rows so far and keeps it as an incomplete result with
    /// `reason`; an earlier result under the destination's name stays.
    pub fn finish_incomplete(mut self, reason: &str) -> Result<Kept, ResultsError> {
        self.forget_rescue();
        let mut state = lock(&self.state);
        let shown = state.output.shown().to_path_buf();
        state.complete().map_err(|e| io_error(&shown, e))?;
        state.output.keep_incomplete(reason)
    }

    fn forget_rescue(&mut self) {
        if let Some(r) = self.rescue.take() {
            interrupt::clear_rescue(&r);
        }
    }
}

impl Drop for MatWriter {
    /// A writer dropped unfinished removes its temporary file (with its `Output`).
    fn drop(&mut self) {
        self.forget_rescue();
    }
}

impl Observer for MatWriter {
    fn record(&mut self, time: f64, values: &Values) -> io::Result<()> {
        let mut guard = lock(&self.state);
        let state = &mut *guard;
        if state.failed {
            return Err(state
                .error
                .take()
                .unwrap_or_else(|| io::Error::other("a write to the results file failed before")));
        }
        // Checked before anything of the row is kept, so a refused row leaves none of it.
        for slot in &state.layout.columns.slots {
            if slot.carrier == Carrier::Integer64 {
                super::exact_double(values.integer64[slot.index], time)?;
            }
        }
        let value = |slot: &crate::algorithm::Slot| match slot.carrier {
            Carrier::Real => values.real[slot.index],
            Carrier::Integer => f64::from(values.integer[slot.index]),
            Carrier::Boolean => f64::from(u8::from(values.boolean[slot.index])),
            // Checked above: exact.
            Carrier::Integer64 => values.integer64[slot.index] as f64,
            // Refused when the writer was made.
            Carrier::Text => f64::NAN,
        };
        state.last.clear();
        state.last.push(time);
        state.pending.extend_from_slice(&time.to_le_bytes());
        for (slot, &constant) in state
            .layout
            .columns
            .slots
            .iter()
            .zip(&state.layout.constant)
        {
            let x = value(slot);
            if constant {
                state.last.push(x);
            } else {
                state.pending.extend_from_slice(&x.to_le_bytes());
            }
        }
        if state.rows == 0 {
            state.first.clone_from(&state.last);
        }
        state.rows += 1;
        state.last_time = Some(time);
        if state.pending.len() >= FLUSH {
            state.flush();
            if let Some(e) = state.error.take() {
                return Err(e);
            }
        }
        Ok(())
    }
}

/// The rescue of a run that a signal could not stop between two rows: the rows so far are
/// kept as an incomplete result, as if the run had stopped there.
struct RescueRows(Arc<Mutex<State>>);

impl interrupt::Rescue for RescueRows {
    fn rescue(&self, why: &str) -> String {
        // The run's thread holds the lock only while it records a row; it is elsewhere.
        let deadline = Instant::now() + Duration::from_secs(2);
        let mut state = loop {
            match self.0.try_lock() {
                Ok(s) => break s,
                Err(std::sync::TryLockError::Poisoned(e)) => break e.into_inner(),
                Err(std::sync::TryLockError::WouldBlock) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(5))
                }
                Err(std::sync::TryLockError::WouldBlock) => {
                    return format!("{why}; the rows so far could not be saved");
                }
            }
        };
        let at = match state.last_time {
            Some(t) => format!("after t = {}: ", Human(t)),
            None => String::new(),
        };
        let reason = format!("{at}{why}");
        let earlier = state
            .earlier
            .clone()
            .map_or(String::new(), |e| format!("; {e}"));
        if state.rows == 0 {
            if let Sink::File { temp, .. } = &mut state.output.sink {
                drop(temp.take());
            }
            return format!("{reason} (no rows were recorded){earlier}");
        }
        let rows = state.rows;
        let kept = state.complete().map_err(|e| e.to_string()).and_then(|()| {
            state
                .output
                .keep_incomplete(&reason)
                .map_err(|e| e.to_string())
        });
        match kept {
            Ok(kept) => format!(
                "{reason} (the run is incomplete: {}){earlier}",
                kept.describe(rows)
            ),
            Err(e) => format!("{reason} (the rows so far could not be kept: {e}){earlier}"),
        }
    }
}

/// Whether `bytes` begin as a trajectory file does: a text matrix named `Aclass`.
pub fn looks_like_mat(bytes: &[u8]) -> bool {
    bytes.len() >= 27
        && bytes[0..4] == (TEXT as u32).to_le_bytes()
        && bytes[16..20] == 7u32.to_le_bytes()
        && &bytes[20..27] == b"Aclass\0"
}

/// One matrix as read: its type code, its rows and columns as the header says, its data.
struct Matrix {
    kind: i32,
    rows: usize,
    columns: usize,
    data: Vec<u8>,
}

impl Matrix {
    fn element(&self) -> usize {
        match (self.kind / 10) % 10 {
            0 => 8,
            1 | 2 => 4,
            3 | 4 => 2,
            _ => 1,
        }
    }

    fn number(&self, i: usize) -> f64 {
        let at = i * self.element();
        let b = &self.data[at..at + self.element()];
        match (self.kind / 10) % 10 {
            0 => f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
            1 => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            2 => f64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            3 => f64::from(i16::from_le_bytes([b[0], b[1]])),
            4 => f64::from(u16::from_le_bytes([b[0], b[1]])),
            _ => f64::from(b[0]),
        }
    }

    /// The strings of a text matrix, one per column (`binTrans`) or per row.
    fn strings(&self, by_columns: bool) -> Vec<String> {
        let (count, width) = if by_columns {
            (self.columns, self.rows)
        } else {
            (self.rows, self.columns)
        };
        (0..count)
            .map(|s| {
                let bytes: Vec<u8> = (0..width)
                    .map(|i| {
                        let k = if by_columns {
                            s * width + i
                        } else {
                            i * count + s
                        };
                        self.number(k) as u8
                    })
                    .collect();
                String::from_utf8_lossy(&bytes)
                    .trim_end_matches(['\0', ' '])
                    .to_string()
            })
            .collect()
    }
}

fn read_matrices(bytes: &[u8]) -> Result<Vec<(String, Matrix)>, String> {
    let mut at = 0;
    let mut out = Vec::new();
    let word = |at: usize| -> Result<u32, String> {
        bytes
            .get(at..at + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .ok_or_else(|| format!("truncated at byte {at}"))
    };
    while at < bytes.len() {
        let kind = word(at)? as i32;
        if kind / 1000 != 0 || (kind / 100) % 10 != 0 || kind % 10 > 1 {
            return Err(format!(
                "matrix at byte {at}: type {kind} is not a little-endian full matrix"
            ));
        }
        let rows = word(at + 4)? as usize;
        let columns = word(at + 8)? as usize;
        let imaginary = word(at + 12)?;
        let name_len = word(at + 16)? as usize;
        let name_at = at + 20;
        let name = bytes
            .get(name_at..name_at + name_len)
            .ok_or_else(|| format!("truncated at byte {name_at}"))?;
        let name = String::from_utf8_lossy(name)
            .trim_end_matches('\0')
            .to_string();
        let mut m = Matrix {
            kind,
            rows,
            columns,
            data: Vec::new(),
        };
        let size = rows
            .checked_mul(columns)
            .and_then(|n| n.checked_mul(m.element()))
            .and_then(|n| n.checked_mul(if imaginary == 0 { 1 } else { 2 }))
            .ok_or_else(|| format!("matrix {name}: too large"))?;
        let data_at = name_at + name_len;
        m.data = bytes
            .get(data_at..data_at + size)
            .ok_or_else(|| format!("matrix {name}: truncated"))?
            .to_vec();
        at = data_at + size;
        out.push((name, m));
    }
    Ok(out)
}

/// A trajectory file read back, `binTrans` or `binNormal`: every variable of `data_2` and
/// of `data_1` (a `data_1` value on every row: it does not change), in the file's order,
/// with its description.
pub fn read_mat(path: &Path) -> Result<(Table, Vec<String>), ResultsError> {
    let shown = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| ResultsError::Io {
        path: shown.clone(),
        source,
    })?;
    let bad = |message: String| ResultsError::Parse {
        path: shown.clone(),
        line: 0,
        message,
    };
    let matrices = read_matrices(&bytes).map_err(&bad)?;
    let get = |name: &str| {
        matrices
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, m)| m)
            .ok_or_else(|| bad(format!("no matrix `{name}`")))
    };
    let aclass = get("Aclass")?.strings(false);
    let transposed = match aclass.get(3).map(String::as_str) {
        Some("binTrans") => true,
        Some("binNormal") => false,
        other => {
            return Err(bad(format!(
                "Aclass says `{}`, neither binTrans nor binNormal",
                other.unwrap_or("")
            )))
        }
    };
    let names = get("name")?.strings(transposed);
    let descriptions = get("description")?.strings(transposed);
    let info = get("dataInfo")?;
    let quad = |v: usize, k: usize| {
        let i = if transposed {
            v * 4 + k
        } else {
            k * names.len() + v
        };
        info.number(i) as i64
    };
    if info.rows * info.columns != 4 * names.len() {
        return Err(bad(format!(
            "dataInfo has {} numbers for {} names",
            info.rows * info.columns,
            names.len()
        )));
    }
    let data_2 = get("data_2")?;
    let (n2, times) = if transposed {
        (data_2.rows, data_2.columns)
    } else {
        (data_2.columns, data_2.rows)
    };
    let at_2 = |row: usize, t: usize| {
        data_2.number(if transposed {
            t * n2 + row
        } else {
            row * times + t
        })
    };
    let data_1 = matrices.iter().find(|(n, _)| n == "data_1").map(|(_, m)| m);
    let mut out_names = Vec::new();
    let mut out_descriptions = Vec::new();
    let mut columns: Vec<Vec<f64>> = Vec::new();
    for (v, name) in names.iter().enumerate() {
        let (block, index) = (quad(v, 0), quad(v, 1));
        if block == 0 {
            continue;
        }
        let row = usize::try_from(index.unsigned_abs())
            .unwrap_or(0)
            .checked_sub(1)
            .ok_or_else(|| bad(format!("{name}: index 0 in dataInfo")))?;
        let sign = if index < 0 { -1.0 } else { 1.0 };
        let column: Vec<f64> = match block {
            2 if row < n2 => (0..times).map(|t| sign * at_2(row, t)).collect(),
            1 => {
                let m = data_1.ok_or_else(|| bad(format!("{name} is in data_1, not here")))?;
                let n1 = if transposed { m.rows } else { m.columns };
                if row >= n1 {
                    return Err(bad(format!("{name}: row {} of data_1 of {n1}", row + 1)));
                }
                // The value at the first time: element (row, 0) stored, or (0, row).
                let first = if transposed { row } else { row * m.rows };
                vec![sign * m.number(first); times]
            }
            _ => {
                return Err(bad(format!(
                    "{name}: dataInfo names data_{block} row {index}"
                )))
            }
        };
        out_names.push(name.clone());
        out_descriptions.push(descriptions.get(v).cloned().unwrap_or_default());
        columns.push(column);
    }
    let rows = (0..times)
        .map(|t| {
            std::iter::once(at_2(0, t))
                .chain(columns.iter().map(|c| c[t]))
                .collect()
        })
        .collect();
    Ok((
        Table {
            names: out_names,
            rows,
        },
        out_descriptions,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::algorithm::Slot;

    fn columns() -> (Columns, Vec<MatColumn>) {
        let slot = |carrier, index| Slot { carrier, index };
        let columns = Columns {
            names: vec!["a.x".into(), "a.k".into(), "a.n".into(), "a.b".into()],
            slots: vec![
                slot(Carrier::Real, 0),
                slot(Carrier::Real, 1),
                slot(Carrier::Integer, 0),
                slot(Carrier::Boolean, 0),
            ],
        };
        let info = vec![
            MatColumn {
                description: "[rad]".into(),
                constant: false,
            },
            MatColumn {
                description: "[kg]".into(),
                constant: true,
            },
            MatColumn {
                description: String::new(),
                constant: false,
            },
            MatColumn {
                description: String::new(),
                constant: false,
            },
        ];
        (columns, info)
    }

    fn values(k: u64) -> Values {
        Values {
            real: vec![(k as f64 / 7.0).sin(), 2.5],
            integer: vec![k as i32 - 3],
            boolean: vec![k % 2 == 1],
            integer64: Vec::new(),
            text: Vec::new(),
        }
    }

    #[test]
    fn a_written_file_reads_back_with_every_value_and_description() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.mat");
        let (columns, info) = columns();
        let mut w = MatWriter::new(Output::open(&path).unwrap(), columns, &info).unwrap();
        // Enough rows to flush more than once.
        let rows = 9000u64;
        for k in 0..rows {
            w.record(k as f64 * 0.01, &values(k)).unwrap();
        }
        w.finish().unwrap();
        let (table, descriptions) = read_mat(&path).unwrap();
        assert_eq!(table.names, ["a.x", "a.k", "a.n", "a.b"]);
        assert_eq!(descriptions, ["[rad]", "[kg]", "", ""]);
        assert_eq!(table.rows.len(), rows as usize);
        for (k, row) in table.rows.iter().enumerate() {
            let v = values(k as u64);
            let expected = [
                k as f64 * 0.01,
                v.real[0],
                2.5,
                f64::from(v.integer[0]),
                f64::from(u8::from(v.boolean[0])),
            ];
            assert_eq!(
                row.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                expected.map(f64::to_bits)
            );
        }
    }

    /// The rescue after a signal keeps every row recorded as a whole MAT file, and says
    /// how many.
    #[test]
    fn a_rescue_keeps_every_row_recorded_as_an_incomplete_mat_file() {
        use crate::interrupt::Rescue;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.mat");
        let (columns, info) = columns();
        let mut w = MatWriter::new(Output::open(&path).unwrap(), columns, &info).unwrap();
        let rows = 20_000u64;
        for k in 0..rows {
            w.record(k as f64 * 0.01, &values(k)).unwrap();
        }
        let message = RescueRows(Arc::clone(&w.state)).rescue("interrupted by SIGINT");
        drop(w);
        assert!(
            message.contains(&format!("(the run is incomplete: {rows} rows kept in ")),
            "{message}"
        );
        let (kept, note) = super::super::incomplete_result_paths(&path);
        assert!(kept.to_string_lossy().ends_with("r.incomplete.mat"));
        let (table, _) = read_mat(&kept).unwrap();
        assert_eq!(table.rows.len(), rows as usize);
        let last = table.rows.last().unwrap();
        assert_eq!(last[0].to_bits(), ((rows - 1) as f64 * 0.01).to_bits());
        assert!(std::fs::read_to_string(note)
            .unwrap()
            .contains("interrupted by SIGINT"));
        assert!(!path.exists());
    }

    /// A `binNormal` file (as Dymola's "save as" writes): one row per time, one column per
    /// variable, a negated alias; read as the same table.
    #[test]
    fn a_bin_normal_file_with_an_alias_reads_as_its_variables() {
        let mut out = Vec::new();
        text_matrix(
            &mut out,
            "Aclass",
            &["Atrajectory", "1.1", "", "binNormal"],
            true,
        );
        let names = ["time", "p", "x", "minus_x"];
        text_matrix(&mut out, "name", &names, true);
        text_matrix(&mut out, "description", &["", "[kg]", "[m]", "[m]"], true);
        // 4 rows (variables) x 4 columns, column-major: each column one field of all.
        let info: [[i32; 4]; 4] = [[0, 1, 0, -1], [1, 2, 0, 0], [2, 2, 0, -1], [2, -2, 0, -1]];
        header(&mut out, "dataInfo", INT32, 4, 4);
        for field in 0..4 {
            for quad in &info {
                out.extend_from_slice(&quad[field].to_le_bytes());
            }
        }
        // data_1: 2 times x (time, p); data_2: 3 times x (time, x), column-major.
        header(&mut out, "data_1", DOUBLE, 2, 2);
        for x in [0.0f64, 2.0, 7.5, 7.5] {
            out.extend_from_slice(&x.to_le_bytes());
        }
        header(&mut out, "data_2", DOUBLE, 3, 2);
        for x in [0.0f64, 1.0, 2.0, 0.5, -0.25, 4.0] {
            out.extend_from_slice(&x.to_le_bytes());
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("normal.mat");
        std::fs::write(&path, out).unwrap();
        let (table, descriptions) = read_mat(&path).unwrap();
        assert_eq!(table.names, ["p", "x", "minus_x"]);
        assert_eq!(descriptions, ["[kg]", "[m]", "[m]"]);
        assert_eq!(
            table.rows,
            [
                vec![0.0, 7.5, 0.5, -0.5],
                vec![1.0, 7.5, -0.25, 0.25],
                vec![2.0, 7.5, 4.0, -4.0]
            ]
        );
    }

    #[test]
    fn a_stream_is_refused_before_anything_is_written() {
        let e = check_destination(Path::new("-")).unwrap_err();
        assert!(e
            .to_string()
            .starts_with("-: a MAT result is written only to a regular file"));
    }
}
