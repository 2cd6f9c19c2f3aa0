//! Inputs driven from a CSV file (`cosim run --input`), in the layout of the fmi-cross-check
//! `_in.csv` files: a first column `time`, then one column per input (`variable` for a single
//! FMU, `instance.variable` in a system), headers optionally quoted.
//!
//! Continuous Real inputs are interpolated linearly between rows; every other input (discrete
//! Real, Integer, Enumeration, Boolean) holds the value of the last row at or before t. Before
//! the first row the first row holds, after the last the last. A time written twice is an
//! event: at that time, and from then on, the later row holds.
//!
//! The lookup follows fmpy 0.3.32's `Input.interpolate` (with `after_event=True`, what it
//! applies before each `doStep`) so that the values set at a communication point are the
//! very doubles fmpy sets for the same file: the same segment choice, the same tolerance for
//! "at" a row's time (`math.isclose`, relative 1e-9) and the same interpolation formula,
//! operation for operation. One deliberate difference: a time repeated in the first rows is an
//! event there too (fmpy holds the very first row at that time).
//!
//! Everything the step loop needs is built when the file is read: [`ExternalInputs::apply`]
//! makes one set call per component and type into preallocated buffers and allocates nothing.

use std::borrow::Cow;
use std::path::Path;

use model_description::table::Variability;
use thiserror::Error;

use crate::slave::{Slave, SlaveError};
use crate::system::{Carrier, Causality, System, Value, VarRef, VarType};

/// What is wrong with an input file: one line naming the file and, where there is one, the
/// row (the file's line number, the header being row 1) and the column.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
#[error("{0}")]
pub struct InputError(pub String);

pub use crate::system::Naming;

/// One driven input's values, one per row of the file.
#[derive(Clone, Debug, PartialEq)]
enum Series {
    /// A continuous Real: interpolated.
    Linear(Vec<f64>),
    /// A discrete Real: held.
    Held(Vec<f64>),
    Integer(Vec<i32>),
    Boolean(Vec<bool>),
    /// An FMI 3.0 UInt32, Int64 or UInt64 input, in that type's range.
    Wide(model_description::WideInteger, Vec<i128>),
    /// A String input (an FMI 3.0 Binary one in hexadecimal): held.
    Text(Vec<String>),
}

#[derive(Clone, Debug, PartialEq)]
struct Column {
    /// Its index among the file's cells (0 is `time`).
    cell: usize,
    name: String,
    target: VarRef,
    value_reference: u32,
    series: Series,
}

/// The inputs of one component carried by one FMI call family, set in one call.
#[derive(Clone, Debug, PartialEq)]
struct Group {
    component: usize,
    carrier: Carrier,
    vrs: Vec<u32>,
    /// Indices into `columns`, in the order of `vrs`.
    columns: Vec<usize>,
    reals: Vec<f64>,
    integers: Vec<i32>,
    booleans: Vec<bool>,
    wide: Vec<i128>,
    texts: Vec<String>,
}

/// One set call: value references and their values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Setting<'a> {
    Real(&'a [u32], &'a [f64]),
    Integer(&'a [u32], &'a [i32]),
    Boolean(&'a [u32], &'a [bool]),
    Integer64(&'a [u32], &'a [i128]),
    Text(&'a [u32], &'a [String]),
}

/// Where a time falls in the file, for each kind of input.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Lookup {
    /// The row a held input takes.
    held: usize,
    linear: Linear,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Linear {
    Row(usize),
    /// Between rows `i` and `i + 1` (`t_i < t <= t_{i+1}`, no event at `t`), with fmpy's
    /// weights `w0 = (t1 - t) / (t1 - t0)` and `w1 = 1 - w0`.
    Between {
        i: usize,
        w0: f64,
        w1: f64,
    },
}

/// The inputs an input file drives, ready to set at any time.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExternalInputs {
    file: String,
    times: Vec<f64>,
    columns: Vec<Column>,
    /// One line per column that names no variable of the system and is ignored.
    warnings: Vec<String>,
    groups: Vec<Group>,
}

/// `math.isclose(a, b)` with Python's defaults (relative 1e-9, absolute 0), as CPython
/// computes it: what fmpy takes for "the same time".
fn isclose(a: f64, b: f64) -> bool {
    if a == b {
        return true;
    }
    let diff = (b - a).abs();
    diff <= (1e-9 * b).abs() || diff <= (1e-9 * a).abs()
}

impl ExternalInputs {
    /// No input file: applying it sets nothing.
    pub fn none() -> ExternalInputs {
        ExternalInputs::default()
    }

    pub fn is_empty(&self) -> bool {
        self.columns.is_empty()
    }

    /// What a user should hear about the file that did not stop the run: columns that
    /// name no variable, ignored as FMPy ignores them.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// The file, as named in messages.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// The driven inputs, in the file's column order.
    pub fn driven(&self) -> impl Iterator<Item = VarRef> + '_ {
        self.columns.iter().map(|c| c.target)
    }

    /// Reads `path` and checks every column and cell against `system`.
    pub fn read(
        path: &Path,
        system: &System,
        naming: Naming,
    ) -> Result<ExternalInputs, InputError> {
        let label = path.display().to_string();
        let bytes = std::fs::read(path)
            .map_err(|e| InputError(format!("{label}: cannot read the input file: {e}")))?;
        let text = String::from_utf8(bytes)
            .map_err(|_| InputError(format!("{label}: not a UTF-8 text file")))?;
        ExternalInputs::parse(&label, &text, system, naming)
    }

    /// As [`ExternalInputs::read`], from the file's text; `label` names it in messages.
    pub fn parse(
        label: &str,
        text: &str,
        system: &System,
        naming: Naming,
    ) -> Result<ExternalInputs, InputError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut lines = text
            .split('\n')
            .map(|l| l.strip_suffix('\r').unwrap_or(l))
            .enumerate()
            .map(|(i, l)| (i + 1, l))
            .filter(|(_, l)| !l.trim().is_empty());
        let Some((header_row, header)) = lines.next() else {
            return Err(InputError(format!(
                "{label}: the input file is empty; it needs a header `time,...` and at least one row"
            )));
        };
        let at_row =
            |row: usize, message: String| InputError(format!("{label}: row {row}: {message}"));
        let names: Vec<String> = split_cells(header)
            .map_err(|m| at_row(header_row, m))?
            .into_iter()
            .map(Cow::into_owned)
            .collect();
        let at = |row: usize, column: usize, message: String| {
            let name = names.get(column).map(String::as_str).unwrap_or("");
            InputError(format!(
                "{label}: row {row}, column {} (`{name}`): {message}",
                column + 1
            ))
        };
        if names[0] != "time" {
            return Err(at(header_row, 0, "the first column must be `time`".into()));
        }
        let mut columns: Vec<Column> = Vec::with_capacity(names.len() - 1);
        let mut warnings = Vec::new();
        for (ci, name) in names.iter().enumerate().skip(1) {
            let Some(target) =
                resolve_column(system, naming, name).map_err(|m| at(header_row, ci, m))?
            else {
                warnings.push(format!(
                    "{label}: column {} (`{name}`) names no variable of {}: ignored",
                    ci + 1,
                    match naming {
                        Naming::Variable => system
                            .components
                            .first()
                            .map_or("the FMU", |c| c.source.as_str())
                            .to_owned(),
                        Naming::Qualified => format!(
                            "the system (name it instance.variable: {})",
                            system
                                .components
                                .iter()
                                .map(|c| c.name.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    }
                ));
                continue;
            };
            if let Some(first) = columns.iter().position(|c| c.target == target) {
                return Err(at(
                    header_row,
                    ci,
                    format!("the input is already driven by column {}", first + 2),
                ));
            }
            let v = system.variable(target);
            let series = match (v.var_type, v.variability) {
                (VarType::Real, Variability::Continuous) => Series::Linear(Vec::new()),
                (VarType::Real, _) => Series::Held(Vec::new()),
                (VarType::Integer | VarType::Enumeration, _) => Series::Integer(Vec::new()),
                (VarType::Boolean, _) => Series::Boolean(Vec::new()),
                (VarType::Wide(w), _) => Series::Wide(w, Vec::new()),
                (VarType::String, _) => Series::Text(Vec::new()),
            };
            columns.push(Column {
                cell: ci,
                name: name.clone(),
                target,
                value_reference: v.value_reference,
                series,
            });
        }
        let mut times: Vec<f64> = Vec::new();
        for (row, line) in lines {
            let cells = split_cells(line).map_err(|m| at_row(row, m))?;
            if cells.len() != names.len() {
                return Err(at_row(
                    row,
                    format!(
                        "{} cells where the header has {} columns",
                        cells.len(),
                        names.len()
                    ),
                ));
            }
            let t = parse_real(&cells[0]).map_err(|m| at(row, 0, m))?;
            if let Some(&previous) = times.last() {
                if t < previous {
                    return Err(at(
                        row,
                        0,
                        format!(
                            "{t} is before the previous row's {previous}: the time column must be increasing"
                        ),
                    ));
                }
            }
            times.push(t);
            for column in columns.iter_mut() {
                let cell = &cells[column.cell];
                let bad = |m: String| at(row, column.cell, m);
                match &mut column.series {
                    Series::Linear(v) | Series::Held(v) => v.push(parse_real(cell).map_err(bad)?),
                    Series::Integer(v) => v.push(parse_integer(cell).map_err(bad)?),
                    Series::Boolean(v) => v.push(parse_boolean(cell).map_err(bad)?),
                    Series::Wide(w, v) => v.push(parse_wide(cell, *w).map_err(bad)?),
                    Series::Text(v) => v.push(cell.to_string()),
                }
            }
        }
        if times.is_empty() {
            return Err(InputError(format!(
                "{label}: the input file has a header but no rows"
            )));
        }
        let mut groups: Vec<Group> = Vec::new();
        for (index, column) in columns.iter().enumerate() {
            let carrier = match column.series {
                Series::Linear(_) | Series::Held(_) => Carrier::Real,
                Series::Integer(_) => Carrier::Integer,
                Series::Boolean(_) => Carrier::Boolean,
                Series::Wide(..) => Carrier::Integer64,
                Series::Text(_) => Carrier::Text,
            };
            let component = column.target.component;
            let group = match groups
                .iter_mut()
                .position(|g| g.component == component && g.carrier == carrier)
            {
                Some(g) => &mut groups[g],
                None => {
                    groups.push(Group {
                        component,
                        carrier,
                        vrs: Vec::new(),
                        columns: Vec::new(),
                        reals: Vec::new(),
                        integers: Vec::new(),
                        booleans: Vec::new(),
                        wide: Vec::new(),
                        texts: Vec::new(),
                    });
                    let last = groups.len() - 1;
                    &mut groups[last]
                }
            };
            group.vrs.push(column.value_reference);
            group.columns.push(index);
            match carrier {
                Carrier::Real => group.reals.push(0.0),
                Carrier::Integer => group.integers.push(0),
                Carrier::Boolean => group.booleans.push(false),
                Carrier::Integer64 => group.wide.push(0),
                Carrier::Text => group.texts.push(String::new()),
            }
        }
        // In component order, so the calls come in the order the system lists its slaves.
        groups.sort_by_key(|g| g.component);
        Ok(ExternalInputs {
            file: label.to_string(),
            times,
            columns,
            warnings,
            groups,
        })
    }

    fn lookup(&self, time: f64) -> Lookup {
        let t = &self.times;
        let n = t.len();
        if n < 2 {
            return Lookup {
                held: 0,
                linear: Linear::Row(0),
            };
        }
        // The rows before `time` or at it (within the tolerance): a prefix, the times being
        // sorted. A held input takes the last of them.
        let at_or_before = t.partition_point(|&x| x < time || isclose(x, time));
        let held = at_or_before.saturating_sub(1);
        // numpy's searchsorted(t, time): the first row at or after `time`.
        let i0 = t.partition_point(|&x| x < time);
        let linear = if i0 == n {
            Linear::Row(n - 1)
        } else if isclose(time, t[i0]) && i0 + 1 < n && isclose(t[i0], t[i0 + 1]) {
            // An event at `time`: the last of the rows written for it.
            let mut i = i0;
            while i + 1 < n && isclose(t[i], t[i + 1]) {
                i += 1;
            }
            Linear::Row(i)
        } else if i0 == 0 {
            Linear::Row(0)
        } else {
            let (t0, t1) = (t[i0 - 1], t[i0]);
            let w0 = (t1 - time) / (t1 - t0);
            Linear::Between {
                i: i0 - 1,
                w0,
                w1: 1.0 - w0,
            }
        };
        Lookup { held, linear }
    }

    fn real_at(series: &Series, lookup: Lookup) -> f64 {
        match (series, lookup.linear) {
            (Series::Linear(v), Linear::Row(i)) => v[i],
            (Series::Linear(v), Linear::Between { i, w0, w1 }) => w0 * v[i] + w1 * v[i + 1],
            (Series::Held(v), _) => v[lookup.held],
            _ => f64::NAN,
        }
    }

    /// The value the input of column `column` (0 for the first after `time`) takes at `time`.
    pub fn value_at(&self, column: usize, time: f64) -> Option<Value> {
        let series = &self.columns.get(column)?.series;
        let lookup = self.lookup(time);
        Some(match series {
            Series::Linear(_) | Series::Held(_) => Value::Real(Self::real_at(series, lookup)),
            Series::Integer(v) => Value::Integer(v[lookup.held]),
            Series::Boolean(v) => Value::Boolean(v[lookup.held]),
            Series::Wide(_, v) => Value::Integer64(v[lookup.held]),
            // Text has no Value; `apply` sets it.
            Series::Text(_) => return None,
        })
    }

    /// Sets every driven input to its value at `time`: one call per component and type.
    pub fn apply(&mut self, time: f64, slaves: &mut [Box<dyn Slave>]) -> Result<(), SlaveError> {
        self.each_setting(time, |component, setting| {
            let slave = &mut slaves[component];
            match setting {
                Setting::Real(vrs, values) => slave.set_real(vrs, values),
                Setting::Integer(vrs, values) => slave.set_integer(vrs, values),
                Setting::Boolean(vrs, values) => slave.set_boolean(vrs, values),
                Setting::Integer64(vrs, values) => slave.set_integer64(vrs, values),
                Setting::Text(vrs, values) => slave.set_text(vrs, values),
            }
        })
    }

    /// The set calls [`ExternalInputs::apply`] makes at `time`, in order, handed to `set`
    /// with the index of the component they are for.
    pub fn each_setting<E>(
        &mut self,
        time: f64,
        mut set: impl FnMut(usize, Setting<'_>) -> Result<(), E>,
    ) -> Result<(), E> {
        if self.columns.is_empty() {
            return Ok(());
        }
        let lookup = self.lookup(time);
        for group in &mut self.groups {
            let setting = match group.carrier {
                Carrier::Real => {
                    for (value, &c) in group.reals.iter_mut().zip(&group.columns) {
                        *value = Self::real_at(&self.columns[c].series, lookup);
                    }
                    Setting::Real(&group.vrs, &group.reals)
                }
                Carrier::Integer => {
                    for (value, &c) in group.integers.iter_mut().zip(&group.columns) {
                        if let Series::Integer(v) = &self.columns[c].series {
                            *value = v[lookup.held];
                        }
                    }
                    Setting::Integer(&group.vrs, &group.integers)
                }
                Carrier::Boolean => {
                    for (value, &c) in group.booleans.iter_mut().zip(&group.columns) {
                        if let Series::Boolean(v) = &self.columns[c].series {
                            *value = v[lookup.held];
                        }
                    }
                    Setting::Boolean(&group.vrs, &group.booleans)
                }
                Carrier::Integer64 => {
                    for (value, &c) in group.wide.iter_mut().zip(&group.columns) {
                        if let Series::Wide(_, v) = &self.columns[c].series {
                            *value = v[lookup.held];
                        }
                    }
                    Setting::Integer64(&group.vrs, &group.wide)
                }
                Carrier::Text => {
                    for (value, &c) in group.texts.iter_mut().zip(&group.columns) {
                        if let Series::Text(v) = &self.columns[c].series {
                            value.clone_from(&v[lookup.held]);
                        }
                    }
                    Setting::Text(&group.vrs, &group.texts)
                }
            };
            set(group.component, setting)?;
        }
        Ok(())
    }

    /// The column names, in the file's order (without `time`).
    pub fn names(&self) -> impl Iterator<Item = &str> + '_ {
        self.columns.iter().map(|c| c.name.as_str())
    }
}

/// The input a column header names, if the file may drive it; `None` when it names no
/// variable at all (a column the FMU does not have, which FMPy ignores), an error when it
/// names one that cannot be driven.
fn resolve_column(system: &System, naming: Naming, name: &str) -> Result<Option<VarRef>, String> {
    let found = match naming {
        Naming::Variable => system.components.first().and_then(|c| {
            c.model.variable_index(name).map(|variable| VarRef {
                component: 0,
                variable,
            })
        }),
        Naming::Qualified => system.find(name),
    };
    let Some(r) = found else {
        return Ok(None);
    };
    let v = system.variable(r);
    if v.causality != Causality::Input {
        return Err(format!(
            "`{name}` is {} {}, not an input",
            article(v.causality.as_str()),
            v.causality.as_str()
        ));
    }
    if let Some(link) = system.links.iter().find(|l| l.to == r) {
        return Err(format!(
            "`{name}` is connected to {} inside the system; only unconnected inputs can be driven from a file",
            system.qualified_name(link.from)
        ));
    }
    Ok(Some(r))
}

fn article(word: &str) -> &'static str {
    if word.starts_with(['a', 'e', 'i', 'o', 'u']) {
        "an"
    } else {
        "a"
    }
}

/// The cells of one line: comma-separated, each optionally in double quotes (a quote inside
/// doubled), surrounding blanks ignored.
fn split_cells(line: &str) -> Result<Vec<Cow<'_, str>>, String> {
    // Most rows are plain numbers: borrowed slices spare a copy of every cell of a long file.
    if !line.contains('"') {
        return Ok(line.split(',').map(|c| Cow::Borrowed(c.trim())).collect());
    }
    let mut cells = Vec::new();
    let mut chars = line.chars().peekable();
    loop {
        while chars.peek().is_some_and(|c| *c == ' ' || *c == '\t') {
            chars.next();
        }
        let mut cell = String::new();
        if chars.peek() == Some(&'"') {
            chars.next();
            loop {
                match chars.next() {
                    None => {
                        return Err(format!(
                            "a quote opened in cell {} is not closed",
                            cells.len() + 1
                        ))
                    }
                    Some('"') if chars.peek() == Some(&'"') => {
                        chars.next();
                        cell.push('"');
                    }
                    Some('"') => break,
                    Some(c) => cell.push(c),
                }
            }
            while chars.peek().is_some_and(|c| *c == ' ' || *c == '\t') {
                chars.next();
            }
            match chars.next() {
                None => {
                    cells.push(Cow::Owned(cell));
                    return Ok(cells);
                }
                Some(',') => cells.push(Cow::Owned(cell)),
                Some(c) => {
                    return Err(format!(
                        "`{c}` after the closing quote of cell {}",
                        cells.len() + 1
                    ))
                }
            }
        } else {
            loop {
                match chars.next() {
                    None => {
                        cells.push(Cow::Owned(cell.trim().to_string()));
                        return Ok(cells);
                    }
                    Some(',') => {
                        cells.push(Cow::Owned(cell.trim().to_string()));
                        break;
                    }
                    Some(c) => cell.push(c),
                }
            }
        }
    }
}

fn parse_real(cell: &str) -> Result<f64, String> {
    if cell.is_empty() {
        return Err("the cell is empty".into());
    }
    match cell.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("`{cell}` is not a finite number")),
        Err(_) => Err(format!("`{cell}` is not a number")),
    }
}

fn parse_integer(cell: &str) -> Result<i32, String> {
    let range = || {
        format!(
            "`{cell}` is out of the range of an Integer ({} to {})",
            i32::MIN,
            i32::MAX
        )
    };
    if let Ok(i) = cell.parse::<i64>() {
        return i32::try_from(i).map_err(|_| range());
    }
    // Tools write integers as reals too (`2.0`, `1e3`); a fraction is no integer.
    let v = parse_real(cell)?;
    if v.fract() != 0.0 {
        return Err(format!(
            "`{cell}` is not a whole number, as an Integer input needs"
        ));
    }
    if !(f64::from(i32::MIN)..=f64::from(i32::MAX)).contains(&v) {
        return Err(range());
    }
    Ok(v as i32)
}

fn parse_wide(cell: &str, w: model_description::WideInteger) -> Result<i128, String> {
    let (lo, hi) = w.range();
    let range = || {
        format!(
            "`{cell}` is out of the range of a {} ({lo} to {hi})",
            w.as_str()
        )
    };
    if let Ok(v) = cell.parse::<i128>() {
        return if (lo..=hi).contains(&v) {
            Ok(v)
        } else {
            Err(range())
        };
    }
    // A real is taken only where every whole number is exact in a double (up to 2^53):
    // beyond it the text may already have lost digits.
    const EXACT: f64 = 9_007_199_254_740_992.0;
    let v = parse_real(cell)?;
    if v.fract() != 0.0 || v.abs() > EXACT {
        return Err(format!(
            "`{cell}` is not an exact whole number, as a {} input needs",
            w.as_str()
        ));
    }
    let v = v as i128;
    if (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(range())
    }
}

fn parse_boolean(cell: &str) -> Result<bool, String> {
    if cell.eq_ignore_ascii_case("true") {
        return Ok(true);
    }
    if cell.eq_ignore_ascii_case("false") {
        return Ok(false);
    }
    match cell.parse::<f64>() {
        Ok(1.0) => Ok(true),
        Ok(0.0) => Ok(false),
        _ => Err(format!("`{cell}` is not a Boolean (0, 1, true or false)")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ssp::Connection;
    use crate::system::{ComponentModel, ComponentSpec, ModelVariable};

    fn var(
        name: &str,
        vr: u32,
        causality: Causality,
        var_type: VarType,
        variability: Variability,
    ) -> ModelVariable {
        ModelVariable {
            name: name.into(),
            value_reference: vr,
            causality,
            var_type,
            variability,
            unit: None,
            start: Some("0".into()),
            description: None,
        }
    }

    /// A model with an input of every kind, an output and a parameter.
    fn model() -> ComponentModel {
        use Causality::*;
        use VarType::*;
        use Variability::{Continuous as C, Discrete as D, Fixed as F};
        ComponentModel {
            model_name: "M".into(),
            variables: vec![
                var("u", 1, Input, Real, C),
                var("d", 2, Input, Real, D),
                var("n", 3, Input, Integer, D),
                var("b", 4, Input, Boolean, D),
                var("e", 5, Input, Enumeration, D),
                var("s", 6, Input, String, D),
                var("y", 7, Output, Real, C),
                var("k", 8, Parameter, Real, F),
            ],
            output_dependencies: vec![(6, Some(vec![]))],
        }
    }

    fn spec(name: &str) -> ComponentSpec {
        ComponentSpec {
            name: name.into(),
            source: format!("{name}.fmu"),
            model: model(),
            connectors: Vec::new(),
        }
    }

    fn single() -> System {
        System::resolve("M.fmu", vec![spec("M")], &[], &[]).unwrap()
    }

    /// `a.y -> b.u`.
    fn pair() -> System {
        let connection = Connection {
            start_element: Some("a".into()),
            start_connector: "y".into(),
            end_element: Some("b".into()),
            end_connector: "u".into(),
        };
        System::resolve("pair.ssd", vec![spec("a"), spec("b")], &[connection], &[]).unwrap()
    }

    fn parse(text: &str) -> Result<ExternalInputs, InputError> {
        ExternalInputs::parse("in.csv", text, &single(), Naming::Variable)
    }

    fn real(inputs: &ExternalInputs, column: usize, t: f64) -> f64 {
        match inputs.value_at(column, t) {
            Some(Value::Real(v)) => v,
            other => panic!("{other:?}"),
        }
    }

    /// fmpy's formula, written out as its `Input.interpolate` has it.
    fn fmpy_formula(t: f64, (t0, v0): (f64, f64), (t1, v1): (f64, f64)) -> f64 {
        let w0 = (t1 - t) / (t1 - t0);
        let w1 = 1.0 - w0;
        w0 * v0 + w1 * v1
    }

    #[test]
    fn continuous_reals_interpolate_between_rows_and_hold_outside() {
        let inputs = parse("time,u\n1,10\n2,30\n4,-10\n").unwrap();
        // Before the first row, the first; after the last, the last.
        assert_eq!(real(&inputs, 0, -5.0), 10.0);
        assert_eq!(real(&inputs, 0, 1.0), 10.0);
        assert_eq!(real(&inputs, 0, 4.0), -10.0);
        assert_eq!(real(&inputs, 0, 1e9), -10.0);
        // On a row, its value; between, the line through the two.
        assert_eq!(real(&inputs, 0, 2.0), 30.0);
        assert_eq!(real(&inputs, 0, 1.5), 20.0);
        assert_eq!(real(&inputs, 0, 1.25), 15.0);
        assert_eq!(real(&inputs, 0, 3.0), 10.0);
        assert_eq!(real(&inputs, 0, 3.5), 0.0);
    }

    #[test]
    fn interpolation_is_fmpys_formula_to_the_bit_and_agrees_with_an_independent_one() {
        let rows = [(0.0, 0.1), (0.3, -2.7), (0.7, 3.3), (1.1, 1e-3)];
        let inputs = parse("time,u\n0.0,0.1\n0.3,-2.7\n0.7,3.3\n1.1,1e-3\n").unwrap();
        let mut differs = 0;
        for k in 1..110 {
            let t = k as f64 * 0.01;
            let i = rows.partition_point(|r| r.0 < t) - 1;
            let ((t0, v0), (t1, v1)) = (rows[i], rows[i + 1]);
            let ours = real(&inputs, 0, t);
            assert_eq!(
                ours.to_bits(),
                fmpy_formula(t, rows[i], rows[i + 1]).to_bits(),
                "t = {t}"
            );
            // The textbook form rounds differently, but only in the last bits.
            let textbook = v0 + (v1 - v0) * (t - t0) / (t1 - t0);
            let scale = v0.abs().max(v1.abs());
            assert!(
                (ours - textbook).abs() <= 8.0 * f64::EPSILON * scale,
                "t = {t}: {ours} vs {textbook}"
            );
            differs += usize::from(ours != textbook);
        }
        // So the test above can tell the two formulas apart.
        assert!(differs > 10, "{differs}");
        // Printed by fmpy 0.3.32: Input.interpolate(t, ..., discrete=False, after_event=True).
        for (t, fmpy) in [
            (0.01, 0.006666666666666696),
            (0.02, -0.08666666666666695),
            (0.03, -0.17999999999999966),
            (0.05, -0.3666666666666666),
        ] {
            assert_eq!(real(&inputs, 0, t).to_bits(), f64::to_bits(fmpy), "t = {t}");
        }
    }

    #[test]
    fn discrete_inputs_hold_the_last_row_at_or_before_t() {
        let inputs = parse("time,d,n,b,e\n1,1.5,1,0,1\n2,2.5,2,true,2\n3,3.5,3,FALSE,3\n").unwrap();
        let at =
            |t: f64| -> Vec<Value> { (0..4).map(|c| inputs.value_at(c, t).unwrap()).collect() };
        use Value::{Boolean as B, Integer as I, Real as R};
        assert_eq!(at(0.0), [R(1.5), I(1), B(false), I(1)]);
        assert_eq!(at(1.0), [R(1.5), I(1), B(false), I(1)]);
        assert_eq!(at(1.999), [R(1.5), I(1), B(false), I(1)]);
        assert_eq!(at(2.0), [R(2.5), I(2), B(true), I(2)]);
        assert_eq!(at(2.5), [R(2.5), I(2), B(true), I(2)]);
        assert_eq!(at(3.0), [R(3.5), I(3), B(false), I(3)]);
        assert_eq!(at(7.0), [R(3.5), I(3), B(false), I(3)]);
        // "At" a row's time within rounding, as fmpy's math.isclose: 3 * 0.1 is
        // 0.30000000000000004, below 0.3 + 1e-9 relative.
        let inputs = parse("time,n\n0,0\n0.30000000000000004,1\n").unwrap();
        assert_eq!(inputs.value_at(0, 0.3), Some(I(1)));
        assert_eq!(inputs.value_at(0, 0.2999999), Some(I(0)));
    }

    #[test]
    fn a_repeated_time_is_an_event_where_the_later_row_holds() {
        let inputs = parse("time,u,n\n0,0,0\n1,1,1\n1,5,7\n2,7,8\n").unwrap();
        assert_eq!(real(&inputs, 0, 0.5), 0.5);
        assert_eq!(real(&inputs, 0, 1.0), 5.0);
        assert_eq!(real(&inputs, 0, 1.5), 6.0);
        // Within fmpy's tolerance of the event: after it, from either side.
        assert_eq!(real(&inputs, 0, 1.0 - 1e-12), 5.0);
        assert_eq!(inputs.value_at(1, 1.0), Some(Value::Integer(7)));
        assert_eq!(inputs.value_at(1, 0.99), Some(Value::Integer(0)));
        // Three rows at one time: the last.
        let inputs = parse("time,u\n0,0\n1,1\n1,2\n1,3\n2,3\n").unwrap();
        assert_eq!(real(&inputs, 0, 1.0), 3.0);
        assert_eq!(real(&inputs, 0, 0.5), 0.5);
        // At the first time and at the last.
        let inputs = parse("time,u,n\n0,1,1\n0,2,2\n1,4,4\n1,9,9\n").unwrap();
        assert_eq!(real(&inputs, 0, 0.0), 2.0);
        assert_eq!(real(&inputs, 0, -1.0), 1.0);
        assert_eq!(inputs.value_at(1, 0.0), Some(Value::Integer(2)));
        assert_eq!(real(&inputs, 0, 0.5), 3.0);
        assert_eq!(real(&inputs, 0, 1.0), 9.0);
        assert_eq!(real(&inputs, 0, 3.0), 9.0);
        assert_eq!(inputs.value_at(1, 1.0), Some(Value::Integer(9)));
    }

    #[test]
    fn a_single_row_holds_for_ever() {
        let inputs = parse("time,u,b\n5,2.5,1\n").unwrap();
        for t in [0.0, 5.0, 10.0] {
            assert_eq!(real(&inputs, 0, t), 2.5);
            assert_eq!(inputs.value_at(1, t), Some(Value::Boolean(true)));
        }
    }

    #[test]
    fn headers_may_be_quoted_and_cells_padded() {
        let inputs =
            parse("\u{feff}\"time\", \"u\" ,\"n\"\r\n0.0, 1.0 ,\"2\"\r\n1.0,3.0,4\r\n\r\n")
                .unwrap();
        assert_eq!(inputs.names().collect::<Vec<_>>(), ["u", "n"]);
        assert_eq!(real(&inputs, 0, 0.5), 2.0);
        assert_eq!(
            split_cells(r#""a,b","c""d",e"#).unwrap(),
            ["a,b", "c\"d", "e"]
        );
    }

    #[test]
    fn apply_sets_each_component_once_per_type() {
        let system = pair();
        let text = "time,b.n,a.u,b.d,a.b,b.e\n0,1,0,0.5,0,4\n2,3,4,1.5,1,5\n";
        let mut inputs = ExternalInputs::parse("in.csv", text, &system, Naming::Qualified).unwrap();
        let mut calls = Vec::new();
        inputs
            .each_setting(1.0, |component, setting| {
                calls.push(format!("{component}: {setting:?}"));
                Ok::<(), ()>(())
            })
            .unwrap();
        assert_eq!(
            calls,
            [
                "0: Real([1], [2.0])",
                "0: Boolean([4], [false])",
                "1: Integer([3, 5], [1, 4])",
                "1: Real([2], [0.5])",
            ]
        );
    }

    /// A String column holds each row's text (quotes undone) from its time on, in one set
    /// call of its own.
    #[test]
    fn a_string_column_holds_its_rows_text() {
        let mut inputs = parse("time,s\n0,x\n1,\"a, \"\"b\"\"\"\n").unwrap();
        let at = |inputs: &mut ExternalInputs, t: f64| {
            let mut seen = Vec::new();
            inputs
                .each_setting(t, |_, setting| {
                    if let Setting::Text(vrs, texts) = setting {
                        seen.push((vrs.to_vec(), texts.to_vec()));
                    }
                    Ok::<(), ()>(())
                })
                .unwrap();
            seen
        };
        assert_eq!(at(&mut inputs, 0.5), [(vec![6], vec!["x".to_string()])]);
        assert_eq!(
            at(&mut inputs, 1.0),
            [(vec![6], vec!["a, \"b\"".to_string()])]
        );
    }

    fn refused(text: &str, needles: &[&str]) {
        let e = parse(text).unwrap_err().0;
        assert!(e.starts_with("in.csv: "), "{e}");
        assert!(!e.contains('\n'), "{e}");
        for n in needles {
            assert!(e.contains(n), "`{n}` not in: {e}");
        }
    }

    #[test]
    fn a_column_naming_no_variable_is_ignored_with_a_warning() {
        let inputs = parse("time,nope,u\n0,7,1\n1,x,2\n").unwrap();
        assert_eq!(
            inputs.warnings(),
            ["in.csv: column 2 (`nope`) names no variable of M.fmu: ignored"]
        );
        // Its cells are not read (`x` is no number), and `u` still is column 3.
        assert_eq!(inputs.driven().count(), 1);
        assert_eq!(inputs.names().collect::<Vec<_>>(), ["u"]);
    }

    #[test]
    fn bad_files_are_refused_naming_row_and_column() {
        refused("", &["empty"]);
        refused("\n  \n", &["empty"]);
        refused("time,u\n", &["no rows"]);
        refused("t,u\n0,1\n", &["row 1, column 1 (`t`)", "`time`"]);
        refused("u,time\n0,1\n", &["row 1, column 1 (`u`)", "`time`"]);
        refused(
            "time,y\n0,1\n",
            &["column 2 (`y`)", "an output, not an input"],
        );
        refused(
            "time,k\n0,1\n",
            &["column 2 (`k`)", "a parameter, not an input"],
        );
        refused(
            "time,u,u\n0,1,1\n",
            &["column 3 (`u`)", "already driven by column 2"],
        );
        refused(
            "time,u\n0,1\n2,1\n1,1\n",
            &["row 4, column 1 (`time`)", "increasing"],
        );
        refused(
            "time,u\n0,1\n1,abc\n",
            &["row 3, column 2 (`u`)", "`abc` is not a number"],
        );
        refused("time,u\n0,\n", &["row 2, column 2 (`u`)", "empty"]);
        refused("time,u\nzero,1\n", &["row 2, column 1 (`time`)", "`zero`"]);
        refused("time,u\n0,inf\n", &["row 2, column 2 (`u`)", "finite"]);
        refused(
            "time,n\n0,2147483648\n",
            &["row 2, column 2 (`n`)", "out of the range"],
        );
        refused(
            "time,n\n0,-2147483649\n",
            &["column 2 (`n`)", "out of the range"],
        );
        refused("time,n\n0,1e10\n", &["column 2 (`n`)", "out of the range"]);
        refused(
            "time,n\n0,1.5\n",
            &["row 2, column 2 (`n`)", "not a whole number"],
        );
        refused(
            "time,e\n0,x\n",
            &["row 2, column 2 (`e`)", "`x` is not a number"],
        );
        refused("time,b\n0,2\n", &["row 2, column 2 (`b`)", "not a Boolean"]);
        refused("time,b\n0,yes\n", &["column 2 (`b`)", "not a Boolean"]);
        refused("time,u\n0,1,2\n", &["row 2:", "3 cells", "2 columns"]);
        refused("time,u\n0\n", &["row 2:", "1 cells"]);
        refused("\"time,u\n0,1\n", &["row 1:", "quote"]);
        // The extremes of the Integer range and the Boolean spellings are fine.
        let ok = parse("time,n,b\n0,-2147483648,1.0\n1,2147483647,True\n2,3.0,0\n").unwrap();
        assert_eq!(ok.value_at(0, 0.0), Some(Value::Integer(i32::MIN)));
        assert_eq!(ok.value_at(0, 1.0), Some(Value::Integer(i32::MAX)));
        assert_eq!(ok.value_at(0, 2.0), Some(Value::Integer(3)));
        assert_eq!(ok.value_at(1, 0.0), Some(Value::Boolean(true)));
        assert_eq!(ok.value_at(1, 2.0), Some(Value::Boolean(false)));
    }

    #[test]
    fn in_a_system_columns_are_qualified_and_connected_inputs_refused() {
        let system = pair();
        let parse = |text: &str| ExternalInputs::parse("in.csv", text, &system, Naming::Qualified);
        let e = parse("time,b.u\n0,1\n").unwrap_err().0;
        assert!(
            e.contains("column 2 (`b.u`)") && e.contains("connected to a.y"),
            "{e}"
        );
        let unqualified = parse("time,u\n0,1\n").unwrap();
        assert_eq!(
            unqualified.warnings(),
            ["in.csv: column 2 (`u`) names no variable of the system (name it instance.variable: a, b): ignored"]
        );
        let ok = parse("time,a.u\n0,1\n").unwrap();
        assert_eq!(
            ok.driven().collect::<Vec<_>>(),
            [VarRef {
                component: 0,
                variable: 0
            }]
        );
    }
}
