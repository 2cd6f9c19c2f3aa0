//! What a sweep reports of each run: the peak |value| of each torque column, and per
//! tracking-error column the settling time and the RMS error from a given time on.

use crate::results::FlatRecorder;

/// Which recorded columns the metrics are computed from.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricSpec {
    /// Peak |value| of each.
    pub torque: Vec<String>,
    /// Settling time and RMS of each (a tracking error q - qd).
    pub error: Vec<String>,
    /// |error| below this from the settling time on (`--settling-band`).
    pub settling_band: f64,
    /// The RMS error is taken over `[rms_from, stop]`.
    pub rms_from: f64,
}

impl MetricSpec {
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
        names
    }

    pub(super) fn compute(&self, recorded: &FlatRecorder) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.torque.len() + 2 * self.error.len());
        for column in 0..self.torque.len() {
            out.push(
                recorded
                    .column(column)
                    .fold(0.0, |m: f64, v| m.max(v.abs())),
            );
        }
        for e in 0..self.error.len() {
            let column = self.torque.len() + e;
            let values: Vec<f64> = recorded.column(column).collect();
            // The time after the last sample outside the band (a NaN error counts as
            // outside); NaN when the last one is out.
            let inside = |v: f64| v.abs() < self.settling_band;
            let last_out = values.iter().rposition(|&v| !inside(v));
            out.push(match last_out {
                None => recorded.times.first().copied().unwrap_or(f64::NAN),
                Some(i) => recorded.times.get(i + 1).copied().unwrap_or(f64::NAN),
            });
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
        out
    }
}
