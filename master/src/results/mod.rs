//! Results as CSV: a `time` column, then one column per selected variable named
//! `instance.variable`. Numbers are written in Rust's shortest round-trip form, so a
//! reader gets back the exact `f64` the master exchanged.
//!
//! How a file gets to its destination (a temporary name renamed into place when the run
//! completes, streams written directly, incomplete runs kept as `NAME.incomplete.csv`) is
//! [`destination`]'s; the writer that formats rows on a thread of its own is [`csv`]'s.
//! A destination named `.mat` gets the Modelica/Dymola trajectory format instead, [`mat`]'s,
//! with the same names and values and the same way to its destination.

pub mod csv;
pub mod destination;
pub mod mat;

pub use csv::CsvWriter;
pub use destination::{
    classify, earlier_note, incomplete_paths, incomplete_result_paths, Format, Kept, Kind, Output,
};
pub use mat::{MatColumn, MatWriter};

use std::path::Path;

use thiserror::Error;

use crate::algorithm::{Observer, Plan, Slot, Values};
use crate::system::{Causality, System, VarRef};

#[derive(Debug, Error)]
pub enum ResultsError {
    #[error("--variables: `{name}` is not a variable of the system")]
    UnknownVariable { name: String },
    #[error("--variables: {name} is {causality}; only outputs and connected inputs are recorded")]
    NotRecorded {
        name: String,
        causality: &'static str,
    },
    #[error("--variables: `{pattern}` matches no variable of the system")]
    NoMatch { pattern: String },
    #[error(
        "{name} is a String or Binary variable, and {destination} holds numbers only: record \
         it in a CSV file (--out r.csv) or leave it out of --variables"
    )]
    TextInNumbers {
        name: String,
        destination: &'static str,
    },
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: line {line}: {message}")]
    Parse {
        path: String,
        line: usize,
        message: String,
    },
}

/// The columns after `time`: names and where their values are.
#[derive(Clone, Debug, PartialEq)]
pub struct Columns {
    pub names: Vec<String>,
    pub slots: Vec<Slot>,
}

impl Columns {
    /// Every output of every component, in component order and then model order.
    pub fn all_outputs(system: &System, plan: &Plan) -> Columns {
        let (names, slots) = plan
            .outputs()
            .into_iter()
            .map(|(r, slot)| (system.column_name(r), slot))
            .unzip();
        Columns { names, slots }
    }

    /// The named variables (`instance.variable`), in the order given.
    pub fn select(system: &System, plan: &Plan, names: &[String]) -> Result<Columns, ResultsError> {
        let mut columns = Columns {
            names: Vec::new(),
            slots: Vec::new(),
        };
        for name in names {
            let r = system
                .find(name)
                .ok_or_else(|| ResultsError::UnknownVariable { name: name.clone() })?;
            let slot = plan
                .slot(system, r)
                .ok_or_else(|| ResultsError::NotRecorded {
                    name: name.clone(),
                    causality: match system.variable(r).causality {
                        Causality::Input => "an unconnected input",
                        other => other.as_str(),
                    },
                })?;
            columns.names.push(name.clone());
            columns.slots.push(slot);
        }
        Ok(columns)
    }

    /// The columns of `variables` (any causality), in their order, giving the plan the
    /// extra reads the ones outside the exchange need ([`Plan::add_reads`]).
    pub fn for_variables(
        system: &System,
        plan: &mut Plan,
        variables: &[VarRef],
    ) -> Result<Columns, ResultsError> {
        let slots = plan.add_reads(system, variables);
        Ok(Columns {
            names: variables.iter().map(|&r| system.column_name(r)).collect(),
            slots,
        })
    }

    pub fn header(&self) -> String {
        let mut line = String::from("time");
        for name in &self.names {
            line.push(',');
            line.push_str(&quote(name));
        }
        line
    }
}

/// The variables `patterns` name, for `--variables`: each pattern is a name or a glob (`*`
/// any run of characters, dots included; `?` one character) matched against every
/// variable's column name (bare for a single FMU, `instance.variable` in a system),
/// whatever its causality; with one component, against both the bare and the qualified name. A plain name must name a variable; a glob must
/// match one. A glob leaves out the independent variable (the `time` column is the time),
/// unless it matches nothing else; String and Binary variables are recorded as text.
/// Columns come in the order of the patterns, a glob's matches in the system's order, each
/// variable once.
pub fn select_variables(system: &System, patterns: &[String]) -> Result<Vec<VarRef>, ResultsError> {
    let single = system.components.len() == 1;
    let mut chosen: Vec<VarRef> = Vec::new();
    let mut push = |r: VarRef| {
        if !chosen.contains(&r) {
            chosen.push(r);
        }
    };
    for pattern in patterns {
        let pattern = pattern.trim();
        let every = system.components.iter().enumerate().flat_map(|(ci, c)| {
            (0..c.model.variables.len()).map(move |vi| VarRef {
                component: ci,
                variable: vi,
            })
        });
        let matches = |r: &VarRef| {
            glob_match(pattern, &system.column_name(*r))
                || (single
                    && (glob_match(pattern, &system.variable(*r).name)
                        || glob_match(pattern, &system.qualified_name(*r))))
        };
        if !pattern.contains(['*', '?']) {
            let r = every
                .clone()
                .find(matches)
                .ok_or_else(|| ResultsError::UnknownVariable {
                    name: pattern.to_string(),
                })?;
            push(r);
            continue;
        }
        let found: Vec<VarRef> = every.filter(matches).collect();
        let first = *found.first().ok_or_else(|| ResultsError::NoMatch {
            pattern: pattern.to_string(),
        })?;
        let recordable: Vec<VarRef> = found
            .iter()
            .copied()
            .filter(|&r| system.variable(r).causality != Causality::Independent)
            .collect();
        if recordable.is_empty() {
            // Only the independent variable: what was asked for, then.
            push(first);
        } else {
            recordable.into_iter().for_each(&mut push);
        }
    }
    Ok(chosen)
}

/// Whether `text` matches the glob `pattern` (`*`: any run of characters, `?`: one).
pub fn glob_match(pattern: &str, text: &str) -> bool {
    let p: Vec<char> = pattern.chars().collect();
    let t: Vec<char> = text.chars().collect();
    let (mut pi, mut ti) = (0, 0);
    // Where the last `*` was and how much of the text it has taken: on a mismatch it
    // takes one more character and matching resumes after it.
    let mut star: Option<(usize, usize)> = None;
    while ti < t.len() {
        match p.get(pi) {
            Some('*') => {
                star = Some((pi, ti));
                pi += 1;
            }
            Some(&c) if c == '?' || c == t[ti] => {
                pi += 1;
                ti += 1;
            }
            _ => match star {
                Some((sp, st)) => {
                    pi = sp + 1;
                    ti = st + 1;
                    star = Some((sp, st + 1));
                }
                None => return false,
            },
        }
    }
    p[pi..].iter().all(|&c| c == '*')
}

/// A header field, quoted only when CSV requires it.
pub fn quote(name: &str) -> String {
    if csv::needs_quotes(name) {
        format!("\"{}\"", name.replace('"', "\"\""))
    } else {
        name.to_string()
    }
}

/// Rows of numbers have no place for a String or Binary value; the columns are chosen
/// before a run, so a caller that lets one through learns it at the first row.
fn text_in_numbers() -> std::io::Error {
    std::io::Error::new(
        std::io::ErrorKind::InvalidInput,
        "a String or Binary column cannot be kept in rows of numbers (record it in a CSV file)",
    )
}

/// Keeps rows in memory, for tests and for callers that post-process a run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MemoryRecorder {
    pub slots: Vec<Slot>,
    pub times: Vec<f64>,
    /// One row per time, one value per slot; Integer and Boolean values as f64.
    pub rows: Vec<Vec<f64>>,
}

impl MemoryRecorder {
    pub fn new(columns: &Columns) -> MemoryRecorder {
        MemoryRecorder {
            slots: columns.slots.clone(),
            ..MemoryRecorder::default()
        }
    }
}

impl Observer for MemoryRecorder {
    fn record(&mut self, time: f64, values: &Values) -> std::io::Result<()> {
        let row = self
            .slots
            .iter()
            .map(|s| match values.get(*s) {
                Some(crate::system::Value::Real(v)) => Ok(v),
                Some(crate::system::Value::Integer(v)) => Ok(f64::from(v)),
                Some(crate::system::Value::Boolean(v)) => Ok(f64::from(u8::from(v))),
                Some(crate::system::Value::Integer64(v)) => exact_double(v, time),
                None => Err(text_in_numbers()),
            })
            .collect::<std::io::Result<Vec<f64>>>()?;
        self.times.push(time);
        self.rows.push(row);
        Ok(())
    }
}

/// Keeps rows in one flat buffer sized before the run, so recording allocates nothing per
/// step (unlike [`MemoryRecorder`], which allocates a row each): for benchmarks and sweeps,
/// where the recorder must not be what is measured. Integer and Boolean values as f64.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FlatRecorder {
    pub slots: Vec<Slot>,
    pub times: Vec<f64>,
    /// Row after row, `slots.len()` values each.
    pub values: Vec<f64>,
}

impl FlatRecorder {
    /// Room for `rows` rows; more still fit, by growing the buffers.
    pub fn with_capacity(columns: &Columns, rows: usize) -> FlatRecorder {
        FlatRecorder {
            slots: columns.slots.clone(),
            times: Vec::with_capacity(rows),
            values: Vec::with_capacity(rows * columns.slots.len()),
        }
    }

    /// Forgets the rows and keeps the buffers, for the next run.
    pub fn clear(&mut self) {
        self.times.clear();
        self.values.clear();
    }

    pub fn rows(&self) -> usize {
        self.times.len()
    }

    /// The values of column `column` (an index into `slots`), one per row.
    pub fn column(&self, column: usize) -> impl Iterator<Item = f64> + '_ {
        let width = self.slots.len();
        self.values
            .iter()
            .skip(column)
            .step_by(width.max(1))
            .copied()
    }
}

impl Observer for FlatRecorder {
    fn record(&mut self, time: f64, values: &Values) -> std::io::Result<()> {
        self.times.push(time);
        for slot in &self.slots {
            self.values.push(match slot.carrier {
                crate::system::Carrier::Real => values.real[slot.index],
                crate::system::Carrier::Integer => f64::from(values.integer[slot.index]),
                crate::system::Carrier::Boolean => f64::from(u8::from(values.boolean[slot.index])),
                crate::system::Carrier::Integer64 => {
                    exact_double(values.integer64[slot.index], time)?
                }
                crate::system::Carrier::Text => return Err(text_in_numbers()),
            });
        }
        Ok(())
    }
}

/// The writer of a run's result, in the format its destination's name asks for
/// ([`Format::of`]).
pub enum ResultWriter {
    Csv(CsvWriter),
    Mat(MatWriter),
}

impl ResultWriter {
    /// The writer for `output`; `system` describes the columns for a MAT file (units,
    /// which are parameters).
    pub fn new(
        output: Output,
        columns: Columns,
        system: &System,
    ) -> Result<ResultWriter, ResultsError> {
        Ok(match Format::of(output.shown()) {
            Format::Csv => ResultWriter::Csv(CsvWriter::new(output, columns)?),
            Format::Mat => {
                let info = MatColumn::describe(system, &columns);
                ResultWriter::Mat(MatWriter::new(output, columns, &info)?)
            }
        })
    }

    /// Refuses, before a run and before it is opened, a destination its format cannot be
    /// written to.
    pub fn check(path: &Path) -> Result<(), ResultsError> {
        match Format::of(path) {
            Format::Csv => Ok(()),
            Format::Mat => mat::check_destination(path),
        }
    }

    pub fn rows(&self) -> u64 {
        match self {
            ResultWriter::Csv(w) => w.rows(),
            ResultWriter::Mat(w) => w.rows(),
        }
    }

    /// Completes the result and renames it into place; returns the path as given.
    pub fn finish(self) -> Result<std::path::PathBuf, ResultsError> {
        match self {
            ResultWriter::Csv(w) => w.finish(),
            ResultWriter::Mat(w) => w.finish(),
        }
    }

    /// Keeps the rows so far as an incomplete result with `reason`.
    pub fn finish_incomplete(self, reason: &str) -> Result<Kept, ResultsError> {
        match self {
            ResultWriter::Csv(w) => w.finish_incomplete(reason),
            ResultWriter::Mat(w) => w.finish_incomplete(reason),
        }
    }
}

impl Observer for ResultWriter {
    fn record(&mut self, time: f64, values: &Values) -> std::io::Result<()> {
        match self {
            ResultWriter::Csv(w) => w.record(time, values),
            ResultWriter::Mat(w) => w.record(time, values),
        }
    }
}

/// A results file read back: column names (after `time`) and rows, `time` first.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    pub names: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl Table {
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.names.iter().position(|n| n == name)?;
        Some(self.rows.iter().map(|r| r[i + 1]).collect())
    }
}

/// A results file read back with what it says of its columns' units.
#[derive(Clone, Debug, PartialEq)]
pub struct Recorded {
    pub table: Table,
    /// Per column: the unit a MAT file's description gives as `[unit]`; CSV has none.
    pub units: Vec<Option<String>>,
    pub format: Format,
}

/// Reads a CSV or MAT result (told apart by their first bytes, not by the name); a file
/// that is neither, or one without rows, is an error naming it.
pub fn read_result(path: &Path) -> Result<Recorded, ResultsError> {
    let shown = path.display().to_string();
    let mut start = [0u8; 32];
    let n = {
        use std::io::Read;
        let mut file = std::fs::File::open(path).map_err(|source| ResultsError::Io {
            path: shown.clone(),
            source,
        })?;
        let mut n = 0;
        while n < start.len() {
            match file.read(&mut start[n..]) {
                Ok(0) => break,
                Ok(k) => n += k,
                Err(source) => {
                    return Err(ResultsError::Io {
                        path: shown.clone(),
                        source,
                    })
                }
            }
        }
        n
    };
    let not_a_result = |message: &str| ResultsError::Parse {
        path: shown.clone(),
        line: 1,
        message: message.into(),
    };
    if n == 0 {
        return Err(not_a_result("empty file"));
    }
    let recorded = if mat::looks_like_mat(&start[..n]) {
        let (table, descriptions) = mat::read_mat(path)?;
        let units = descriptions.iter().map(|d| unit_of(d)).collect();
        Recorded {
            table,
            units,
            format: Format::Mat,
        }
    } else if start[..n].starts_with(b"time") || start[..n].starts_with(b"\"time\"") {
        let table = read_csv(path)?;
        let units = vec![None; table.names.len()];
        Recorded {
            table,
            units,
            format: Format::Csv,
        }
    } else {
        return Err(not_a_result(
            "neither a CSV result (a header starting with `time`) nor a MAT trajectory file",
        ));
    };
    if recorded.table.rows.is_empty() {
        return Err(ResultsError::Parse {
            path: shown,
            line: 2,
            message: "no rows".into(),
        });
    }
    Ok(recorded)
}

/// `[rad]` at the end of a description, as Dymola writes units: `rad`.
fn unit_of(description: &str) -> Option<String> {
    let d = description.trim_end();
    let open = d.strip_suffix(']')?.rfind('[')?;
    let unit = &d[open + 1..d.len() - 1];
    // Dymola may add the display unit after a bar: the unit is before it.
    let unit = unit.split('|').next().unwrap_or(unit).trim();
    (!unit.is_empty()).then(|| unit.to_string())
}

/// Reads a file this module wrote.
pub fn read_csv(path: &Path) -> Result<Table, ResultsError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| ResultsError::Io {
        path: shown.clone(),
        source,
    })?;
    let mut lines = text.lines();
    let header = lines.next().ok_or_else(|| ResultsError::Parse {
        path: shown.clone(),
        line: 1,
        message: "empty file".into(),
    })?;
    let fields = split_header(header);
    if fields.first().map(String::as_str) != Some("time") {
        return Err(ResultsError::Parse {
            path: shown,
            line: 1,
            message: "the first column is not `time`".into(),
        });
    }
    let mut rows = Vec::new();
    for (i, line) in lines.enumerate() {
        let row: Result<Vec<f64>, _> = line.split(',').map(str::parse::<f64>).collect();
        let row = row.map_err(|e| ResultsError::Parse {
            path: shown.clone(),
            line: i + 2,
            message: e.to_string(),
        })?;
        if row.len() != fields.len() {
            return Err(ResultsError::Parse {
                path: shown.clone(),
                line: i + 2,
                message: format!("{} fields, the header has {}", row.len(), fields.len()),
            });
        }
        rows.push(row);
    }
    Ok(Table {
        names: fields[1..].to_vec(),
        rows,
    })
}

fn split_header(line: &str) -> Vec<String> {
    let mut fields = Vec::new();
    let mut current = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                current.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => fields.push(std::mem::take(&mut current)),
            (c, _) => current.push(c),
        }
    }
    fields.push(current);
    fields
}

/// `v` as a double, or the refusal of a value a double cannot hold exactly (beyond 2^53):
/// a MAT v4 file and the in-memory rows hold doubles only, and a 64-bit integer rounded
/// silently would be a wrong result.
pub(crate) fn exact_double(v: i128, time: f64) -> std::io::Result<f64> {
    const EXACT: i128 = 1 << 53;
    if (-EXACT..=EXACT).contains(&v) {
        Ok(v as f64)
    } else {
        Err(std::io::Error::other(format!(
            "the integer {v} at t = {time} is beyond 2^53, which a double cannot hold \
             exactly; record it in a CSV file"
        )))
    }
}
