//! What `cosim run` shows while it runs, on a terminal only: a progress bar once the run
//! has taken about a second, and a one-line summary at the end. Where stderr is not a
//! terminal (a log, a pipe, a test), nothing is added.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use master::algorithm::{Observer, Values};
use master::human::{self, Human};
use master::interrupt;

/// Runs shorter than this show no bar.
const QUIET_FOR: Duration = Duration::from_secs(1);

/// How often, in rows, the clock is read: often enough for a smooth bar, rarely enough
/// that the step loop does not notice.
const EVERY: u64 = 256;

/// Passes rows on to `inner` and shows the run's progress in simulated time.
pub struct RunProgress<'a> {
    inner: &'a mut dyn Observer,
    terminal: bool,
    started: Instant,
    start: f64,
    stop: f64,
    rows: u64,
    bar: Option<indicatif::ProgressBar>,
}

/// Progress in thousandths of the simulated interval.
const SCALE: u64 = 1000;

impl<'a> RunProgress<'a> {
    /// Shows progress when stderr is a terminal and `shown` is true.
    pub fn new(inner: &'a mut dyn Observer, start: f64, stop: f64, shown: bool) -> Self {
        RunProgress {
            inner,
            terminal: shown && std::io::stderr().is_terminal(),
            started: Instant::now(),
            start,
            stop,
            rows: 0,
            bar: None,
        }
    }

    fn update(&mut self, time: f64) {
        if self.bar.is_none() {
            if self.started.elapsed() < QUIET_FOR {
                return;
            }
            let bar = indicatif::ProgressBar::with_draw_target(
                Some(SCALE),
                indicatif::ProgressDrawTarget::stderr(),
            );
            if let Ok(style) =
                indicatif::ProgressStyle::with_template("[{bar:30}] t = {msg} s, {eta} left")
            {
                bar.set_style(style.progress_chars("#>."));
            }
            self.bar = Some(bar);
        }
        if let Some(bar) = &self.bar {
            let span = (self.stop - self.start).max(f64::MIN_POSITIVE);
            let done = ((time - self.start) / span).clamp(0.0, 1.0);
            bar.set_position((done * SCALE as f64) as u64);
            bar.set_message(format!("{} of {}", Human(time), Human(self.stop)));
        }
    }
}

impl Observer for RunProgress<'_> {
    fn record(&mut self, time: f64, values: &Values) -> std::io::Result<()> {
        self.inner.record(time, values)?;
        self.rows += 1;
        if self.terminal && self.rows.is_multiple_of(EVERY) {
            self.update(time);
        }
        Ok(())
    }
}

impl Drop for RunProgress<'_> {
    fn drop(&mut self) {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
    }
}

/// The one line said at the end of a run on a terminal: rows, simulated time, wall time
/// and file; `None` where stderr is not a terminal.
pub fn summary(
    rows: u64,
    simulated: f64,
    wall: Duration,
    file: &std::path::Path,
) -> Option<String> {
    std::io::stderr().is_terminal().then(|| {
        format!(
            "cosim: {rows} rows, {} s simulated in {}, written to {}",
            Human(simulated),
            human::duration(wall.as_secs_f64()),
            file.display()
        )
    })
}

/// Results files larger than this are announced before the run.
pub const LARGE_RESULT: f64 = 1e9;

/// What a results file of `rows` rows and `columns` columns (with `time`) takes: each
/// number in its shortest round-trip form is about 19 characters, with its comma 20.
pub fn estimate_bytes(rows: u64, columns: usize) -> f64 {
    rows as f64 * columns as f64 * 20.0
}

/// The note printed before a run whose results would exceed [`LARGE_RESULT`].
pub fn large_result_note(rows: u64, columns: usize) -> Option<String> {
    let bytes = estimate_bytes(rows, columns);
    (bytes > LARGE_RESULT).then(|| {
        format!(
            "note: the results will take about {} ({rows} rows of {columns} columns); \
             --output-interval or --variables make them smaller",
            human::bytes(bytes)
        )
    })
}

/// Passes rows on until a signal arrives, then refuses the next one, which stops the run
/// with the rows before it recorded.
pub struct Interruptible<'a> {
    pub inner: &'a mut dyn Observer,
}

impl Observer for Interruptible<'_> {
    fn record(&mut self, time: f64, values: &Values) -> std::io::Result<()> {
        if let Some(signum) = interrupt::received() {
            interrupt::acknowledge();
            return Err(std::io::Error::new(
                std::io::ErrorKind::Interrupted,
                format!("interrupted by {}", interrupt::signal_name(signum)),
            ));
        }
        self.inner.record(time, values)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_size_estimate_is_near_the_size_of_real_rows() {
        // A row of the arm's 17 columns as the CSV writes it: 332 bytes in a 10 s run.
        let row = "0.123,0.5000000000000001,-0.4999999999999999,0.30000000000000004,\
                   0.49999999999999994,1.6775825618903728,0.479425538604203,-3122.610967744499,\
                   -426.6979124661272,0.0012345678901234,0.0006172839450617,0.4987654321098766,\
                   -0.5006172839450617,12.298765432109877,-17.50123456789012,0.0123456789012345,\
                   -0.001234567890123\n";
        let estimate = estimate_bytes(1, 17);
        let real = row.len() as f64;
        assert!(
            (estimate / real - 1.0).abs() < 0.2,
            "{estimate} for a row of {real}"
        );
        assert!(large_result_note(1_000_000, 17).is_none());
        let note = large_result_note(10_000_001, 17).unwrap();
        assert!(
            note.contains("3.4 GB") && note.contains("10000001 rows"),
            "{note}"
        );
    }
}
