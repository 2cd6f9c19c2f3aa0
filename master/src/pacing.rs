//! `--real-time FACTOR`: rows held back until the wall clock reaches them, so simulated
//! time advances at FACTOR times wall time, and what factor the run achieved.
//!
//! The pacing is done on the rows an observer receives, not inside the step loop: a row
//! at simulated time `t` is passed on no earlier than `(t - t0) / FACTOR` seconds after the
//! first row (the one at `t0`, once initialization is done). Between rows the run goes as
//! fast as it can; the rows are as far apart as `--output-interval` says.

use std::time::{Duration, Instant};

use crate::algorithm::{Observer, Values};

/// Behind its time by more than this, a row counts as late: far above the latency of a
/// sleep or of the scheduler on a busy machine (milliseconds), so a late row means the run
/// itself is slower than asked.
pub const LATE: Duration = Duration::from_millis(100);

/// The rolling factor is measured over windows of at least this much wall time.
pub const WINDOW: Duration = Duration::from_secs(1);

/// A sleep is cut into slices this long, so that Ctrl-C is not kept waiting.
const SLICE: Duration = Duration::from_millis(50);

/// Where the pacing reads the time and waits: the wall clock, or a test's own.
pub trait Clock {
    /// Time since the clock was made.
    fn elapsed(&self) -> Duration;
    fn sleep(&mut self, duration: Duration);
}

/// The machine's monotonic clock.
#[derive(Debug)]
pub struct WallClock(Instant);

impl Default for WallClock {
    fn default() -> WallClock {
        WallClock(Instant::now())
    }
}

impl Clock for WallClock {
    fn elapsed(&self) -> Duration {
        self.0.elapsed()
    }
    fn sleep(&mut self, duration: Duration) {
        std::thread::sleep(duration);
    }
}

/// How a paced run kept to its factor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RealTime {
    /// The factor asked for.
    pub factor: f64,
    /// Simulated over wall time from the first row to the last; `None` with one row.
    pub achieved: Option<f64>,
    /// The same over the last whole window of [`WINDOW`] (or the whole run if shorter).
    pub rolling: Option<f64>,
    /// The simulated time of the first row that came later than [`LATE`] after its time.
    pub late_from: Option<f64>,
}

impl RealTime {
    /// The warning for a run that could not keep up, if it could not.
    pub fn late_warning(&self) -> Option<String> {
        let from = self.late_from?;
        Some(format!(
            "warning: --real-time {}: the run could not keep up from t = {} on (achieved x{})",
            crate::human::Human(self.factor),
            crate::human::Human(from),
            self.achieved.map_or("?".into(), |a| format!("{:.3}", a)),
        ))
    }
}

/// An observer passing each row on to `inner` at its time.
pub struct Paced<'a, C: Clock> {
    inner: &'a mut dyn Observer,
    clock: C,
    factor: f64,
    /// The first row: its simulated time and when it was passed on.
    first: Option<(f64, Duration)>,
    /// The latest row, and the start of the rolling window.
    last: (f64, Duration),
    window: (f64, Duration),
    rolling: Option<f64>,
    late_from: Option<f64>,
}

impl<'a, C: Clock> Paced<'a, C> {
    /// `factor` must be finite and positive (checked by [`crate::run::RunSpec::check`]).
    pub fn new(inner: &'a mut dyn Observer, factor: f64, clock: C) -> Paced<'a, C> {
        Paced {
            inner,
            clock,
            factor,
            first: None,
            last: (0.0, Duration::ZERO),
            window: (0.0, Duration::ZERO),
            rolling: None,
            late_from: None,
        }
    }

    pub fn report(&self) -> RealTime {
        let ratio = |(t1, w1): (f64, Duration), (t0, w0): (f64, Duration)| {
            let wall = w1.saturating_sub(w0).as_secs_f64();
            (wall > 0.0).then(|| (t1 - t0) / wall)
        };
        let achieved = self.first.and_then(|first| ratio(self.last, first));
        RealTime {
            factor: self.factor,
            achieved,
            rolling: self.rolling.or(achieved),
            late_from: self.late_from,
        }
    }

    /// Waits until `due`, a slice at a time, unless Ctrl-C came.
    fn wait_until(&mut self, due: Duration) {
        loop {
            let now = self.clock.elapsed();
            if now >= due || crate::interrupt::received().is_some() {
                return;
            }
            self.clock.sleep((due - now).min(SLICE));
        }
    }
}

impl<C: Clock> Observer for Paced<'_, C> {
    fn record(&mut self, time: f64, values: &Values) -> std::io::Result<()> {
        let (t0, start) = match self.first {
            Some(first) => first,
            None => {
                let first = (time, self.clock.elapsed());
                self.first = Some(first);
                self.window = first;
                first
            }
        };
        let offset = ((time - t0) / self.factor).max(0.0);
        let due =
            start.saturating_add(Duration::try_from_secs_f64(offset).unwrap_or(Duration::MAX));
        let now = self.clock.elapsed();
        if now < due {
            self.wait_until(due);
        } else if now - due > LATE && self.late_from.is_none() {
            self.late_from = Some(time);
        }
        let passed = self.clock.elapsed();
        self.last = (time, passed);
        let since = passed.saturating_sub(self.window.1);
        if since >= WINDOW {
            self.rolling = Some((time - self.window.0) / since.as_secs_f64());
            self.window = self.last;
        }
        self.inner.record(time, values)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A clock that advances only when slept on or when the test says work took time.
    struct Fake {
        now: Duration,
        slept: Duration,
    }

    impl Clock for Fake {
        fn elapsed(&self) -> Duration {
            self.now
        }
        fn sleep(&mut self, duration: Duration) {
            self.now += duration;
            self.slept += duration;
        }
    }

    struct Sink(Vec<f64>);
    impl Observer for Sink {
        fn record(&mut self, time: f64, _: &Values) -> std::io::Result<()> {
            self.0.push(time);
            Ok(())
        }
    }

    fn run(factor: f64, work: Duration) -> (RealTime, Duration, Vec<f64>) {
        let mut sink = Sink(Vec::new());
        let mut paced = Paced::new(
            &mut sink,
            factor,
            Fake {
                now: Duration::ZERO,
                slept: Duration::ZERO,
            },
        );
        for k in 0..=20 {
            paced.clock.now += work;
            paced
                .record(f64::from(k) * 0.1, &Values::default())
                .unwrap();
        }
        let (report, slept) = (paced.report(), paced.clock.slept);
        (report, slept, sink.0)
    }

    #[test]
    fn rows_wait_for_their_time_at_the_factor() {
        // 2 s simulated, no work: all of it is slept, at factor 1 and a quarter at 4.
        let (report, slept, rows) = run(1.0, Duration::ZERO);
        assert_eq!(rows.len(), 21);
        assert!((slept.as_secs_f64() - 2.0).abs() < 1e-6, "{slept:?}");
        assert!((report.achieved.unwrap() - 1.0).abs() < 1e-6, "{report:?}");
        assert!(report.late_from.is_none());
        let (report, slept, _) = run(4.0, Duration::ZERO);
        assert!((slept.as_secs_f64() - 0.5).abs() < 1e-6, "{slept:?}");
        assert!((report.achieved.unwrap() - 4.0).abs() < 1e-6, "{report:?}");
    }

    #[test]
    fn a_run_slower_than_asked_never_sleeps_and_says_from_when() {
        // 0.2 s of work per 0.1 s row: half the speed asked, late from the second row on
        // by 0.1 s, which is not beyond LATE, and from the third beyond it.
        let (report, slept, _) = run(1.0, Duration::from_millis(200));
        assert_eq!(slept, Duration::ZERO);
        assert!((report.achieved.unwrap() - 0.5).abs() < 1e-6, "{report:?}");
        assert!((report.rolling.unwrap() - 0.5).abs() < 1e-6, "{report:?}");
        assert_eq!(report.late_from, Some(0.2));
        assert!(report.late_warning().unwrap().contains("t = 0.2"));
    }
}
