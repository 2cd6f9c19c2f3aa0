//! Parameter sweeps: many independent runs of one system, spread over worker threads.
//!
//! A [`SweepSpec`] is a base [`RunSpec`] (everything a single run is, as `cosim run` takes
//! it) and which runs to make of it ([`design`]), what to report of each ([`metrics`]) and
//! on how many threads. Each worker thread instantiates its own set of FMU instances once
//! and resets them between runs (instances are `Send`, but one instance is never used by
//! two threads), and records only the columns the metrics need into a buffer it reuses. A
//! run yields one row ([`table`]): its parameter values and its metrics, or why it failed.

pub mod design;
pub mod metrics;
pub mod table;

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use thiserror::Error;

use crate::algorithm::{self, Plan};
use crate::human::Human;
use crate::interrupt;
use crate::results::{Columns, FlatRecorder};
use crate::run::{Prepared, RunSpec, SpecError};
use crate::slave::Slave;
use crate::system::{Causality, System, Value, VarRef, VarType};

pub use design::{parse_grid, parse_random, Design, GridAxis, RandomRange, SplitMix64};
pub use metrics::{parse_metric, Metric, MetricKind, MetricSpec};
pub use table::{error_field, header_line, row_line, RunResult};

/// A sweep, as plain data: the base run, the runs made of it, what each reports, and the
/// worker threads (default: every available core).
#[derive(Clone, Debug, PartialEq)]
pub struct SweepSpec {
    pub base: RunSpec,
    pub design: Design,
    pub metrics: MetricSpec,
    pub threads: Option<usize>,
}

/// Why a sweep cannot be made. Each message is the one line `cosim sweep` prints.
#[derive(Debug, Error)]
pub enum SweepError {
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// The runs asked for make no sweep (nothing to sweep, a parameter twice, ...).
    #[error("{0}")]
    Design(String),
    #[error("--settling-band must be a positive number, got {}", Human(*.0))]
    SettlingBand(f64),
    #[error("--threads must be at least 1")]
    Threads,
    /// A swept parameter or a metric column the system does not have as such.
    #[error("{0}")]
    Setup(String),
}

/// The runs of a sweep, judged from the spec alone (nothing loaded yet).
#[derive(Clone, Debug, PartialEq)]
pub struct SweepPlan {
    /// The swept parameters, grid axes first.
    pub names: Vec<String>,
    /// Every run's values, in the order of `names`.
    pub runs: Vec<Vec<f64>>,
    pub metrics: MetricSpec,
    pub threads: usize,
}

impl SweepSpec {
    /// Every check that needs no loading, then the runs.
    pub fn plan(&self) -> Result<SweepPlan, SweepError> {
        let design = &self.design;
        if design.grid.is_empty() && design.random.is_empty() {
            return Err(SweepError::Design(
                "nothing to sweep: give --grid, --random or --file".into(),
            ));
        }
        if !design.random.is_empty() && design.samples == 0 {
            return Err(SweepError::Design(
                "--samples must be at least 1 with --random".into(),
            ));
        }
        if let Some(factor) = self.base.real_time {
            return Err(SweepError::Design(format!(
                "--real-time {}: a sweep runs its runs side by side as fast as it can; pace a \
                 single run with `cosim run --real-time`",
                crate::human::Human(factor)
            )));
        }
        let names = design.names();
        if let Some(dup) = names
            .iter()
            .enumerate()
            .find_map(|(i, n)| names[..i].contains(n).then_some(n))
        {
            return Err(SweepError::Design(format!("{dup} is swept twice")));
        }
        let band = self.metrics.settling_band;
        if !(band.is_finite() && band > 0.0) {
            return Err(SweepError::SettlingBand(band));
        }
        self.base.check()?;
        let threads = self.threads.unwrap_or_else(|| {
            std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
        });
        if threads == 0 {
            return Err(SweepError::Threads);
        }
        Ok(SweepPlan {
            runs: design.runs(),
            names,
            metrics: self.metrics.clone(),
            threads,
        })
    }

    /// Loads the base run and resolves what every run needs: the swept parameters and the
    /// metric columns.
    /// The metrics are final once loaded: the default torque and error columns give way to
    /// the final values of a system that lacks them ([`MetricSpec::defaults`]), so
    /// `PreparedSweep::plan.metrics` is what the results' header names.
    pub fn prepare(&self, mut plan: SweepPlan) -> Result<PreparedSweep, SweepError> {
        let run = self.base.prepare()?;
        plan.metrics = resolve_defaults(&run, &plan.metrics);
        let (targets, columns) = setup(&run, &plan.names, &plan.metrics)?;
        Ok(PreparedSweep {
            plan,
            targets,
            columns,
            run,
        })
    }
}

/// A sweep ready to run, any of its runs any number of times (Dask hands out batches).
#[derive(Debug)]
pub struct PreparedSweep {
    pub plan: SweepPlan,
    targets: Vec<Target>,
    columns: Columns,
    run: Prepared,
}

impl PreparedSweep {
    /// Runs the runs whose indices are in `todo` on `threads` workers, passing each result
    /// to `finished(index, result)` as it comes (in the order runs finish). After a signal
    /// ([`interrupt`]) no run starts and the runs under way stop without a result.
    pub fn run(
        &self,
        todo: &[usize],
        threads: usize,
        finished: &mut dyn FnMut(usize, RunResult),
    ) -> Result<SweepStats, SweepError> {
        let runs = &self.plan.runs;
        if let Some(&bad) = todo.iter().find(|&&i| i >= runs.len()) {
            return Err(SweepError::Design(format!(
                "run {bad} is not one of the {} runs",
                runs.len()
            )));
        }
        let job = Job {
            run: &self.run,
            names: &self.plan.names,
            targets: &self.targets,
            columns: &self.columns,
            metrics: &self.plan.metrics,
            runs,
            todo,
        };
        let threads = threads.clamp(1, todo.len().max(1));
        let rss_before_kib = rss_kib("VmRSS:");
        let started = Instant::now();
        let next = AtomicUsize::new(0);
        let (sender, receiver) = mpsc::channel();
        std::thread::scope(|scope| {
            for _ in 0..threads {
                let sender = sender.clone();
                let (job, next) = (&job, &next);
                scope.spawn(move || job.worker(next, &sender));
            }
            drop(sender);
            for (index, result) in receiver {
                finished(index, result);
            }
        });
        Ok(SweepStats {
            threads,
            seconds: started.elapsed().as_secs_f64(),
            rss_before_kib,
            rss_peak_kib: rss_kib("VmHWM:"),
        })
    }
}

/// The row of a run that no worker finished, though no signal stopped it.
pub fn stopped(values: &[f64]) -> RunResult {
    RunResult {
        values: values.to_vec(),
        metrics: Err("the worker running it stopped".into()),
    }
}

/// What every run of a sweep needs, judged once: the swept parameters and the metric
/// columns.
fn setup(
    run: &Prepared,
    names: &[String],
    metrics: &MetricSpec,
) -> Result<(Vec<Target>, Columns), SweepError> {
    let system = run.system();
    let targets = resolve_targets(system, names).map_err(SweepError::Setup)?;
    // The run's own plan: a connected input a scenario acts on has a slot of its own there.
    let columns = Columns::select(system, run.plan(), &metrics.columns()).map_err(|e| {
        SweepError::Setup(format!(
            "{e} (choose the metric columns with --metric, --torque and --error)"
        ))
    })?;
    Ok((targets, columns))
}

/// `metrics` as given, or, where they are the defaults and the system lacks one of their
/// columns (any system but this project's arm and controller), the final value of every
/// output a run records by default (the exchange's values: what a sweep records).
fn resolve_defaults(run: &Prepared, metrics: &MetricSpec) -> MetricSpec {
    let system = run.system();
    let plan = Plan::new(system);
    let all_there = metrics
        .torque
        .iter()
        .chain(&metrics.error)
        .all(|name| system.find(name).is_some());
    if !metrics.defaults || all_there {
        return metrics.clone();
    }
    MetricSpec {
        torque: Vec::new(),
        error: Vec::new(),
        metrics: run
            .loaded
            .default_variables()
            .into_iter()
            .filter(|&r| plan.slot(system, r).is_some())
            .map(|r| Metric {
                kind: MetricKind::Final,
                column: system.column_name(r),
            })
            .collect(),
        defaults: false,
        ..metrics.clone()
    }
}

/// A swept parameter, resolved once: where it goes and how its value is typed.
#[derive(Clone, Copy, Debug)]
struct Target {
    component: usize,
    variable: usize,
    var_type: VarType,
}

fn resolve_targets(system: &System, names: &[String]) -> Result<Vec<Target>, String> {
    names
        .iter()
        .map(|name| {
            let VarRef {
                component,
                variable,
            } = system
                .find(name)
                .ok_or_else(|| format!("{name}: no such variable in {}", system.file))?;
            let v = &system.components[component].model.variables[variable];
            if v.causality != Causality::Parameter {
                return Err(format!(
                    "{name} is {}, not a parameter: only parameters can be swept",
                    v.causality.as_str()
                ));
            }
            match v.var_type {
                VarType::Real | VarType::Integer | VarType::Enumeration | VarType::Wide(_) => {
                    Ok(Target {
                        component,
                        variable,
                        var_type: v.var_type,
                    })
                }
                other => Err(format!(
                    "{name} is a {} parameter; only numeric ones can be swept",
                    other.as_str()
                )),
            }
        })
        .collect()
}

fn typed(name: &str, target: Target, value: f64) -> Result<Value, String> {
    // A design's values are doubles: whole ones up to 2^53 are exact, beyond that a double
    // may already have lost digits.
    const EXACT: f64 = 9_007_199_254_740_992.0;
    match target.var_type {
        VarType::Real => Ok(Value::Real(value)),
        VarType::Wide(w) => {
            let (low, high) = w.range();
            let exact = value.fract() == 0.0 && value.abs() <= EXACT;
            match exact.then_some(value as i128) {
                Some(n) if low <= n && n <= high => Ok(Value::Integer64(n)),
                _ => Err(format!(
                    "{name} = {}: an FMI 3.0 {} parameter takes whole values within its range \
                     and 2^53 in magnitude",
                    Human(value),
                    w.as_str()
                )),
            }
        }
        _ if value.fract() == 0.0 && value.abs() <= f64::from(i32::MAX) => {
            Ok(Value::Integer(value as i32))
        }
        _ => Err(format!(
            "{name} = {}: an Integer parameter takes whole values only",
            Human(value)
        )),
    }
}

/// Everything a worker needs, shared read-only by all of them.
struct Job<'a> {
    /// The base run: its system, grid, options and stepping, and how to instantiate.
    run: &'a Prepared,
    names: &'a [String],
    targets: &'a [Target],
    columns: &'a Columns,
    metrics: &'a MetricSpec,
    runs: &'a [Vec<f64>],
    /// The indices of `runs` to run, in the order they are handed out.
    todo: &'a [usize],
}

/// Records until a signal arrives, then stops the run. Unlike
/// the command line's `Interruptible` it does not tell the watchdog the sweep is stopping: only
/// the last worker to stop can say that.
struct StopOnSignal<'a>(&'a mut FlatRecorder);

impl algorithm::Observer for StopOnSignal<'_> {
    fn record(&mut self, time: f64, values: &algorithm::Values) -> std::io::Result<()> {
        if let Some(signum) = interrupt::received() {
            return Err(std::io::Error::new(
                std::io::ErrorKind::Interrupted,
                format!("interrupted by {}", interrupt::signal_name(signum)),
            ));
        }
        self.0.record(time, values)
    }
}

/// A worker's instance set: one per component, made once.
struct Instances {
    slaves: Vec<Box<dyn Slave>>,
    /// Whether each one has been used since it was made or reset.
    used: bool,
}

impl Job<'_> {
    fn instantiate(&self) -> Result<Instances, String> {
        let slaves = self.run.instantiate().map_err(|e| e.to_string())?;
        Ok(Instances {
            slaves,
            used: false,
        })
    }

    /// The worker's instances ready for a fresh run: reset after a run, made anew if a reset
    /// fails (an FMU that went to its error state may refuse it).
    fn ready(&self, set: &mut Option<Instances>) -> Result<(), String> {
        if let Some(s) = set.as_mut().filter(|s| s.used) {
            let reset = s.slaves.iter_mut().try_for_each(|slave| slave.reset());
            if reset.is_err() {
                *set = None;
            } else {
                s.used = false;
            }
        }
        if set.is_none() {
            *set = Some(self.instantiate()?);
        }
        Ok(())
    }

    fn run_one(
        &self,
        index: usize,
        set: &mut Option<Instances>,
        system: &mut System,
        recorder: &mut FlatRecorder,
    ) -> Result<Vec<f64>, String> {
        for ((name, &target), &value) in self.names.iter().zip(self.targets).zip(&self.runs[index])
        {
            let value = typed(name, target, value)?;
            let list = &mut system.components[target.component].parameters;
            list.retain(|(v, _)| *v != target.variable);
            list.push((target.variable, value));
        }
        self.ready(set)?;
        let Some(instances) = set.as_mut() else {
            return Err("no instances".into());
        };
        instances.used = true;
        recorder.clear();
        self.run
            .run_variant(system, &mut instances.slaves, &mut StopOnSignal(recorder))
            .map_err(|e| e.to_string())?;
        Ok(self.metrics.compute(recorder))
    }

    fn worker(&self, next: &AtomicUsize, done: &mpsc::Sender<(usize, RunResult)>) {
        let mut system = self.run.system().clone();
        let base = system.clone();
        let rows = usize::try_from(self.run.rows()).unwrap_or(0);
        let mut recorder = FlatRecorder::with_capacity(self.columns, rows);
        let mut set = None;
        loop {
            // After a signal no run starts; one under way stops at its next row and is not a
            // result (it is run again on --resume).
            if interrupt::received().is_some() {
                return;
            }
            let Some(&index) = self.todo.get(next.fetch_add(1, Ordering::Relaxed)) else {
                return;
            };
            for (c, b) in system.components.iter_mut().zip(&base.components) {
                c.parameters.clone_from(&b.parameters);
            }
            let metrics = self
                .run_one(index, &mut set, &mut system, &mut recorder)
                .map_err(|e| e.replace('\n', "; "));
            if metrics.is_err() && interrupt::received().is_some() {
                return;
            }
            let result = RunResult {
                values: self.runs[index].clone(),
                metrics,
            };
            if done.send((index, result)).is_err() {
                return;
            }
        }
    }
}

/// How the sweep went, beside its rows.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepStats {
    pub threads: usize,
    pub seconds: f64,
    /// Resident set size before the workers started and its peak after, in KiB (Linux;
    /// `None` where /proc/self/status is not available).
    pub rss_before_kib: Option<u64>,
    pub rss_peak_kib: Option<u64>,
}

/// A line of /proc/self/status in KiB.
fn rss_kib(key: &str) -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with(key))?;
    line[key.len()..]
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()
}

/// How long, at most, a run waits after a signal before the watchdog ends the sweep.
pub const SWEEP_GRACE: Duration = interrupt::GRACE;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::algorithm::Slot;
    use crate::system::Carrier;

    /// A swept FMI 3.0 wide parameter takes a design's whole values in its type's range, up
    /// to 2^53 where doubles stop being exact; anything else names the value and the type.
    #[test]
    fn a_wide_parameter_takes_whole_values_in_its_range() {
        use model_description::WideInteger;
        let target = |w| Target {
            component: 0,
            variable: 0,
            var_type: VarType::Wide(w),
        };
        let unsigned = target(WideInteger::UInt64);
        assert_eq!(typed("m", unsigned, 3.0), Ok(Value::Integer64(3)));
        assert_eq!(
            typed("m", unsigned, 9_007_199_254_740_992.0),
            Ok(Value::Integer64(1 << 53))
        );
        for bad in [-1.0, 2.5, 2f64.powi(60), f64::NAN] {
            let e = typed("m", unsigned, bad).unwrap_err();
            assert!(e.contains("UInt64") && e.starts_with("m = "), "{e}");
        }
        assert_eq!(
            typed("k", target(WideInteger::Int64), -5.0),
            Ok(Value::Integer64(-5))
        );
        assert!(typed("u", target(WideInteger::UInt32), 4_294_967_296.0).is_err());
    }

    #[test]
    fn grids_are_evenly_spaced_with_both_ends_or_listed() {
        let axis = parse_grid("controller.k2=10:40:4").unwrap();
        assert_eq!(axis.name, "controller.k2");
        assert_eq!(axis.values, vec![10.0, 20.0, 30.0, 40.0]);
        // Not by summing: the last value is the stop exactly even where 0.1 steps drift.
        let fine = parse_grid("a.b=0:0.7:8").unwrap();
        assert_eq!(fine.values.last(), Some(&0.7));
        assert_eq!(
            parse_grid("a.b=1,2.5, 4").unwrap().values,
            vec![1.0, 2.5, 4.0]
        );
        for bad in [
            "=1:2:3",
            "a.b=1:2",
            "a.b=1:2:0",
            "a.b=x,1",
            "a.b=1:inf:2",
            "a.b",
        ] {
            let e = parse_grid(bad).unwrap_err();
            assert!(e.starts_with("--grid") && !e.contains('\n'), "{bad}: {e}");
        }
    }

    #[test]
    fn random_samples_are_seeded_in_range_and_crossed_with_the_grid() {
        let spec = Design {
            grid: vec![parse_grid("c.k=1,2").unwrap()],
            random: vec![parse_random("c.l=40..120").unwrap()],
            samples: 5,
            seed: 7,
        };
        let runs = spec.runs();
        assert_eq!(spec.names(), vec!["c.k", "c.l"]);
        assert_eq!(runs.len(), 10);
        assert!(runs.iter().all(|r| (40.0..120.0).contains(&r[1])));
        // Every grid point gets the same draws; the draws differ from one another.
        assert_eq!(
            runs[..5].iter().map(|r| r[1]).collect::<Vec<_>>(),
            runs[5..].iter().map(|r| r[1]).collect::<Vec<_>>()
        );
        assert!(runs[0][1] != runs[1][1]);
        assert_eq!(spec.runs(), runs, "same seed, same runs");
        let other = Design {
            seed: 8,
            ..spec.clone()
        };
        assert_ne!(other.runs(), runs);
        assert!(parse_random("c.l=5..1").is_err());
        assert!(parse_random("c.l=5").is_err());
    }

    #[test]
    fn metrics_peak_settling_and_rms() {
        let slot = |index| Slot {
            carrier: Carrier::Real,
            index,
        };
        let recorded = FlatRecorder {
            slots: vec![slot(0), slot(1)],
            times: vec![0.0, 1.0, 2.0, 3.0, 4.0],
            // (torque, error) per row; the error leaves the band once more at t = 2.
            values: vec![
                3.0, 0.5, //
                -7.0, 0.001, //
                2.0, -0.02, //
                1.0, 0.003, //
                0.0, -0.004,
            ],
        };
        let spec = MetricSpec {
            torque: vec!["c.tau".into()],
            error: vec!["c.err".into()],
            metrics: Vec::new(),
            settling_band: 0.01,
            rms_from: 2.0,
            defaults: false,
        };
        let m = spec.compute(&recorded);
        assert_eq!(m[0], 7.0);
        assert_eq!(
            m[1], 3.0,
            "settled from the point after the last one outside"
        );
        let rms = ((0.02f64.powi(2) + 0.003f64.powi(2) + 0.004f64.powi(2)) / 3.0).sqrt();
        assert_eq!(m[2], rms);
        assert_eq!(
            spec.names(),
            vec!["c.tau.peak_abs", "c.err.settling_time", "c.err.rms_from_2"]
        );
        // Outside the band at the last point: it never settles.
        let mut unsettled = recorded.clone();
        unsettled.values[9] = 0.5;
        assert!(spec.compute(&unsettled)[1].is_nan());
    }

    #[test]
    fn metrics_of_any_variable_by_kind() {
        // One variable read seven times, once per metric, as the columns say.
        let recorded = FlatRecorder {
            slots: vec![
                Slot {
                    carrier: Carrier::Real,
                    index: 0,
                };
                7
            ],
            times: vec![0.0, 1.0, 2.0, 3.0],
            values: [-3.0, 1.0, 0.5, 0.005]
                .iter()
                .flat_map(|&v| [v; 7])
                .collect(),
        };
        let metrics = MetricKind::NAMES
            .iter()
            .map(|k| parse_metric(&format!("{k}=c.x")))
            .collect::<Result<Vec<_>, _>>()
            .unwrap()
            .concat();
        let spec = MetricSpec {
            torque: Vec::new(),
            error: Vec::new(),
            metrics,
            settling_band: 0.01,
            rms_from: 2.0,
            defaults: false,
        };
        assert_eq!(spec.columns(), vec!["c.x"; 7]);
        let values = [-3.0f64, 1.0, 0.5, 0.005];
        let rms = (values.iter().map(|v| v * v).sum::<f64>() / 4.0).sqrt();
        assert_eq!(
            spec.compute(&recorded),
            vec![
                0.005,
                -3.0,
                1.0,
                (-3.0 + 1.0 + 0.5 + 0.005) / 4.0,
                rms,
                3.0,
                3.0
            ]
        );
        assert_eq!(
            spec.names(),
            [
                "c.x.final",
                "c.x.min",
                "c.x.max",
                "c.x.mean",
                "c.x.rms",
                "c.x.peak_abs",
                "c.x.settling_time"
            ]
        );
        assert_eq!(parse_metric("max=a.b, c.d").unwrap().len(), 2);
        for bad in ["max", "median=a.b", "max=", "max=a.b,"] {
            let e = parse_metric(bad).unwrap_err();
            assert!(e.starts_with("--metric") && !e.contains('\n'), "{bad}: {e}");
        }
    }

    #[test]
    fn a_failed_runs_error_field_reads_back_with_its_commas_and_quotes() {
        let row = RunResult {
            values: vec![1.5, -2.0],
            metrics: Err("a, \"quoted\" reason".into()),
        };
        let line = row_line(7, &row, 3);
        assert_eq!(line, "7,1.5,-2.0,,,,\"a, \"\"quoted\"\" reason\"\n");
        assert_eq!(error_field(&line, 1 + 2 + 3), "a, \"quoted\" reason");
        let ok = RunResult {
            values: vec![1.5],
            metrics: Ok(vec![0.1 + 0.2]),
        };
        assert_eq!(row_line(0, &ok, 1), "0,1.5,0.30000000000000004,\n");
    }
}
