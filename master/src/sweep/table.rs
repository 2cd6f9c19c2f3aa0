//! The results table of a sweep: a header, then one CSV line per run with its index, its
//! swept values, its metrics (or as many empty fields) and why it failed.

use std::fmt::Write as _;

use super::MetricSpec;
use crate::results::quote;

/// One run's row.
#[derive(Clone, Debug, PartialEq)]
pub struct RunResult {
    pub values: Vec<f64>,
    /// The metrics, or the one-line reason the run failed.
    pub metrics: Result<Vec<f64>, String>,
}

/// The header of the results CSV: `run`, the swept parameters, the metrics, then `error`.
pub fn header_line(names: &[String], metrics: &MetricSpec) -> String {
    let mut text = String::from("run");
    for name in names.iter().chain(&metrics.names()) {
        text.push(',');
        text.push_str(&quote(name));
    }
    text.push_str(",error\n");
    text
}

/// One run's line of the results CSV (with its newline): the run's index, its values, its
/// metrics or as many empty fields, and its error (empty when it succeeded).
pub fn row_line(index: usize, row: &RunResult, metric_count: usize) -> String {
    let mut text = format!("{index}");
    for v in &row.values {
        let _ = write!(text, ",{v:?}");
    }
    match &row.metrics {
        Ok(m) => {
            for v in m {
                let _ = write!(text, ",{v:?}");
            }
            text.push_str(",\n");
        }
        Err(e) => {
            text.push_str(&",".repeat(metric_count));
            let _ = writeln!(text, ",{}", quote_field(e));
        }
    }
    text
}

/// A free-text CSV field, always quoted.
pub(crate) fn quote_field(text: &str) -> String {
    format!("\"{}\"", text.replace('"', "\"\""))
}

/// The `error` field of a [`row_line`] whose other fields are `before` numbers (or empty),
/// unquoted.
pub fn error_field(line: &str, before: usize) -> String {
    let field = line
        .trim_end_matches('\n')
        .splitn(before + 1, ',')
        .nth(before)
        .unwrap_or("");
    field
        .strip_prefix('"')
        .and_then(|f| f.strip_suffix('"'))
        .unwrap_or(field)
        .replace("\"\"", "\"")
}
