//! What a sweep reports of each run: the peak |value| of each torque column, per
//! tracking-error column the settling time and the RMS error from a given time on, and any
//! metric of any variable that `--metric KIND=NAME` asks for.

use crate::results::FlatRecorder;

/// What a sweep reports of each run.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricSpec {
    /// Peak |value| of each.
    pub torque: Vec<String>,
    /// Settling time and RMS of each (a tracking error q - qd).
    pub error: Vec<String>,
    /// `--metric KIND=NAME`: one metric of one variable each, after the torque and error ones.
    pub metrics: Vec<Metric>,
    /// |error| below this from the settling time on (`--settling-band`).
    pub settling_band: f64,
    /// The RMS error is taken over `[rms_from, stop]`.
    pub rms_from: f64,
    /// `torque` and `error` are the defaults, written for this project's arm and controller:
    /// a system that lacks those columns reports the final value of each variable a run
    /// records by default instead.
    pub defaults: bool,
}

/// One metric of one recorded variable.
#[derive(Clone, Debug, PartialEq)]
pub struct Metric {
    pub kind: MetricKind,
    /// The variable, named as `--variables` names it.
    pub column: String,
}

/// What is computed of a variable's recorded values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MetricKind {
    /// The value at the last recorded point.
    Final,
    Min,
    Max,
    /// The mean over the recorded points.
    Mean,
    /// The root mean square over the recorded points.
    Rms,
    /// The largest |value|.
    PeakAbs,
    /// The first time after which |value| < `--settling-band` throughout, as for a
    /// tracking error; NaN when the last point is outside.
    SettlingTime,
}

impl MetricKind {
    pub const NAMES: [&'static str; 7] = [
        "final",
        "min",
        "max",
        "mean",
        "rms",
        "peak_abs",
        "settling_time",
    ];

    pub fn name(self) -> &'static str {
        match self {
            MetricKind::Final => "final",
            MetricKind::Min => "min",
            MetricKind::Max => "max",
            MetricKind::Mean => "mean",
            MetricKind::Rms => "rms",
            MetricKind::PeakAbs => "peak_abs",
            MetricKind::SettlingTime => "settling_time",
        }
    }

    fn named(name: &str) -> Option<MetricKind> {
        [
            MetricKind::Final,
            MetricKind::Min,
            MetricKind::Max,
            MetricKind::Mean,
            MetricKind::Rms,
            MetricKind::PeakAbs,
            MetricKind::SettlingTime,
        ]
        .into_iter()
        .find(|k| k.name() == name)
    }
}

/// Parses `--metric KIND=NAME[,NAME...]` into one metric per name.
pub fn parse_metric(text: &str) -> Result<Vec<Metric>, String> {
    let (kind, names) = text.split_once('=').ok_or_else(|| {
        format!(
            "--metric `{text}`: expected KIND=NAME[,NAME...], KIND one of {}",
            MetricKind::NAMES.join(", ")
        )
    })?;
    let kind = MetricKind::named(kind.trim()).ok_or_else(|| {
        format!(
            "--metric `{text}`: unknown metric `{}` (expected {})",
            kind.trim(),
            MetricKind::NAMES.join(", ")
        )
    })?;
    let names: Vec<&str> = names.split(',').map(str::trim).collect();
    if names.iter().any(|n| n.is_empty()) {
        return Err(format!("--metric `{text}`: a variable name is empty"));
    }
    Ok(names
        .into_iter()
        .map(|column| Metric {
            kind,
            column: column.to_string(),
        })
        .collect())
}

/// The project's torques and tracking errors: the metrics of a sweep that names none.
pub const DEFAULT_TORQUE: [&str; 2] = ["controller.tau1", "controller.tau2"];
pub const DEFAULT_ERROR: [&str; 2] = ["controller.err1", "controller.err2"];

impl MetricSpec {
    /// The metrics `cosim sweep`'s flags (and Python's `metrics`) ask for: `--torque` and
    /// `--error` default to this project's columns while no `--metric` is given, and then
    /// only for a system that has them ([`MetricSpec::defaults`]).
    pub fn from_flags(
        torque: Option<Vec<String>>,
        error: Option<Vec<String>>,
        metrics: &[String],
        settling_band: f64,
        rms_from: f64,
    ) -> Result<MetricSpec, String> {
        let metrics = metrics
            .iter()
            .map(|m| parse_metric(m))
            .collect::<Result<Vec<_>, _>>()?
            .concat();
        let defaults = torque.is_none() && error.is_none() && metrics.is_empty();
        let or_default = |given: Option<Vec<String>>, default: &[&str]| {
            given.unwrap_or_else(|| {
                if metrics.is_empty() {
                    default.iter().map(|n| n.to_string()).collect()
                } else {
                    Vec::new()
                }
            })
        };
        Ok(MetricSpec {
            torque: or_default(torque, &DEFAULT_TORQUE),
            error: or_default(error, &DEFAULT_ERROR),
            metrics,
            settling_band,
            rms_from,
            defaults,
        })
    }

    /// The metric columns of the results file, in the order of [`RunResult::metrics`].
    pub fn names(&self) -> Vec<String> {
        let mut names: Vec<String> = self
            .torque
            .iter()
            .map(|t| format!("{t}.peak_abs"))
            .collect();
        for e in &self.error {
            names.push(format!("{e}.settling_time"));
            names.push(format!("{e}.rms_from_{}", self.rms_from));
        }
        for m in &self.metrics {
            names.push(format!("{}.{}", m.column, m.kind.name()));
        }
        names
    }

    /// The recorded columns the metrics are computed from, in the order [`compute`] reads
    /// them: the torque ones, the error ones, then one per `--metric`.
    pub(super) fn columns(&self) -> Vec<String> {
        self.torque
            .iter()
            .chain(&self.error)
            .cloned()
            .chain(self.metrics.iter().map(|m| m.column.clone()))
            .collect()
    }

    pub(super) fn compute(&self, recorded: &FlatRecorder) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.names().len());
        for column in 0..self.torque.len() {
            out.push(peak_abs(recorded.column(column)));
        }
        for e in 0..self.error.len() {
            let column = self.torque.len() + e;
            let values: Vec<f64> = recorded.column(column).collect();
            out.push(self.settling_time(&recorded.times, &values));
            let (sum, n) = recorded
                .times
                .iter()
                .zip(&values)
                .filter(|(t, _)| **t >= self.rms_from)
                .fold((0.0, 0usize), |(s, n), (_, v)| (s + v * v, n + 1));
            out.push(if n == 0 {
                f64::NAN
            } else {
                (sum / n as f64).sqrt()
            });
        }
        let first = self.torque.len() + self.error.len();
        for (i, m) in self.metrics.iter().enumerate() {
            let values: Vec<f64> = recorded.column(first + i).collect();
            let n = values.len() as f64;
            out.push(match m.kind {
                MetricKind::Final => values.last().copied().unwrap_or(f64::NAN),
                // NaN-aware: a NaN anywhere is the answer, as it would be for the mean.
                MetricKind::Min => extreme(&values, f64::min),
                MetricKind::Max => extreme(&values, f64::max),
                MetricKind::Mean => values.iter().sum::<f64>() / n,
                MetricKind::Rms => (values.iter().map(|v| v * v).sum::<f64>() / n).sqrt(),
                MetricKind::PeakAbs => peak_abs(values.iter().copied()),
                MetricKind::SettlingTime => self.settling_time(&recorded.times, &values),
            });
        }
        out
    }

    /// The time after the last sample outside the band (a NaN counts as outside); NaN when
    /// the last one is out.
    fn settling_time(&self, times: &[f64], values: &[f64]) -> f64 {
        let inside = |v: f64| v.abs() < self.settling_band;
        match values.iter().rposition(|&v| !inside(v)) {
            None => times.first().copied().unwrap_or(f64::NAN),
            Some(i) => times.get(i + 1).copied().unwrap_or(f64::NAN),
        }
    }
}

fn peak_abs(values: impl Iterator<Item = f64>) -> f64 {
    values.fold(0.0, |m: f64, v| m.max(v.abs()))
}

/// The least or greatest of `values` by `pick`, NaN if any is NaN or there are none.
fn extreme(values: &[f64], pick: fn(f64, f64) -> f64) -> f64 {
    if values.is_empty() || values.iter().any(|v| v.is_nan()) {
        return f64::NAN;
    }
    values.iter().copied().fold(values[0], pick)
}
