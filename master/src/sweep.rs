//! Parameter sweeps: many independent runs of one system, spread over worker threads.
//!
//! The runs come from a grid (the cartesian product of value lists) and/or a seeded random
//! sample (uniform over ranges); with both, every grid point is combined with every random
//! sample. Each worker thread instantiates its own set of FMU instances once and resets them
//! between runs (instances are `Send`, but one instance is never used by two threads), and
//! records only the columns the metrics need into a buffer it reuses. A run yields one row:
//! its parameter values and its metrics (peak |torque| per torque column, and per error
//! column the settling time and the RMS error from a given time on), or why it failed.

use std::fmt::Write as _;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use crate::algorithm::adaptive::{Settings, Stepping};
use crate::algorithm::{self, Algorithm, Experiment, Plan};
use crate::human::{self, Human};
use crate::importer::InstanceOptions;
use crate::inputs::{ExternalInputs, Naming};
use crate::interrupt;
use crate::results::{self as output, Kind, Output};
use crate::results::{quote, Columns, FlatRecorder};
use crate::session::LoadedSystem;
use crate::slave::Slave;
use crate::system::{parse_param_argument, Causality, System, Value, VarRef, VarType};

/// One grid axis: a parameter and the values it takes.
#[derive(Clone, Debug, PartialEq)]
pub struct GridAxis {
    pub name: String,
    pub values: Vec<f64>,
}

/// One random parameter, uniform over `[low, high)`.
#[derive(Clone, Debug, PartialEq)]
pub struct RandomRange {
    pub name: String,
    pub low: f64,
    pub high: f64,
}

/// What to run: the grid, the random ranges, how many random samples and the seed.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepSpec {
    pub grid: Vec<GridAxis>,
    pub random: Vec<RandomRange>,
    pub samples: usize,
    pub seed: u64,
}

impl Default for SweepSpec {
    fn default() -> SweepSpec {
        SweepSpec {
            grid: Vec::new(),
            random: Vec::new(),
            samples: 16,
            seed: 1,
        }
    }
}

fn split_assignment<'a>(flag: &str, text: &'a str) -> Result<(&'a str, &'a str), String> {
    let (name, values) = text
        .split_once('=')
        .ok_or_else(|| format!("{flag} `{text}`: expected instance.variable=..."))?;
    let name = name.trim();
    if !name.contains('.') {
        return Err(format!(
            "{flag} `{text}`: the name must be instance.variable"
        ));
    }
    Ok((name, values.trim()))
}

fn number(flag: &str, text: &str, field: &str) -> Result<f64, String> {
    field
        .trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| format!("{flag} `{text}`: `{field}` is not a finite number"))
}

/// `NAME=START:STOP:COUNT` (COUNT evenly spaced values, both ends included) or
/// `NAME=V1,V2,...`.
pub fn parse_grid(text: &str) -> Result<GridAxis, String> {
    let (name, spec) = split_assignment("--grid", text)?;
    let values = if spec.contains(':') {
        let parts: Vec<&str> = spec.split(':').collect();
        let [start, stop, count] = parts[..] else {
            return Err(format!("--grid `{text}`: expected START:STOP:COUNT"));
        };
        let (start, stop) = (
            number("--grid", text, start)?,
            number("--grid", text, stop)?,
        );
        let count: usize = count
            .trim()
            .parse()
            .ok()
            .filter(|&n| n >= 1)
            .ok_or_else(|| {
                format!("--grid `{text}`: COUNT `{count}` is not a whole number >= 1")
            })?;
        if count == 1 {
            vec![start]
        } else {
            // From the index, not by summing, so the last value is STOP exactly.
            (0..count)
                .map(|i| {
                    if i + 1 == count {
                        stop
                    } else {
                        start + (stop - start) * i as f64 / (count - 1) as f64
                    }
                })
                .collect()
        }
    } else {
        spec.split(',')
            .map(|v| number("--grid", text, v))
            .collect::<Result<Vec<_>, _>>()?
    };
    Ok(GridAxis {
        name: name.to_string(),
        values,
    })
}

/// `NAME=LOW..HIGH`.
pub fn parse_random(text: &str) -> Result<RandomRange, String> {
    let (name, spec) = split_assignment("--random", text)?;
    let (low, high) = spec
        .split_once("..")
        .ok_or_else(|| format!("--random `{text}`: expected LOW..HIGH"))?;
    let (low, high) = (
        number("--random", text, low)?,
        number("--random", text, high)?,
    );
    if low > high {
        return Err(format!(
            "--random `{text}`: LOW {} is above HIGH {}",
            Human(low),
            Human(high)
        ));
    }
    Ok(RandomRange {
        name: name.to_string(),
        low,
        high,
    })
}

impl SweepSpec {
    /// Adds the lines of a sweep file: `grid NAME=...`, `random NAME=...`, `samples N`,
    /// `seed S`; `#` starts a comment.
    pub fn read_file(&mut self, path: &Path) -> Result<(), String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        for (i, line) in text.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let at = |e: String| format!("{}: line {}: {e}", path.display(), i + 1);
            let (key, rest) = line.split_once(char::is_whitespace).unwrap_or((line, ""));
            let rest = rest.trim();
            match key {
                "grid" => self.grid.push(parse_grid(rest).map_err(at)?),
                "random" => self.random.push(parse_random(rest).map_err(at)?),
                "samples" => {
                    self.samples = rest
                        .parse()
                        .map_err(|_| at(format!("samples `{rest}` is not a whole number")))?
                }
                "seed" => {
                    self.seed = rest
                        .parse()
                        .map_err(|_| at(format!("seed `{rest}` is not a whole number")))?
                }
                other => {
                    return Err(at(format!(
                        "unknown key `{other}` (expected grid, random, samples or seed)"
                    )))
                }
            }
        }
        Ok(())
    }

    /// The swept parameters: grid axes first, then random ones.
    pub fn names(&self) -> Vec<String> {
        self.grid
            .iter()
            .map(|a| a.name.clone())
            .chain(self.random.iter().map(|r| r.name.clone()))
            .collect()
    }

    /// Every run's values, in the order of [`SweepSpec::names`]. The last grid axis varies
    /// fastest; the random draws are the same for every grid point.
    pub fn runs(&self) -> Vec<Vec<f64>> {
        let mut points: Vec<Vec<f64>> = vec![Vec::new()];
        for axis in &self.grid {
            points = points
                .iter()
                .flat_map(|p| {
                    axis.values.iter().map(move |&v| {
                        let mut q = p.clone();
                        q.push(v);
                        q
                    })
                })
                .collect();
        }
        if self.random.is_empty() {
            return points;
        }
        let mut rng = SplitMix64(self.seed);
        let draws: Vec<Vec<f64>> = (0..self.samples)
            .map(|_| {
                self.random
                    .iter()
                    .map(|r| r.low + (r.high - r.low) * rng.unit())
                    .collect()
            })
            .collect();
        points
            .iter()
            .flat_map(|p| {
                draws.iter().map(move |d| {
                    let mut q = p.clone();
                    q.extend_from_slice(d);
                    q
                })
            })
            .collect()
    }
}

/// SplitMix64 (Steele, Lea and Flood 2014): small, seedable, and the same sample on every
/// platform, which is all a reproducible sweep needs of a generator. Public so that tests
/// draw their samples from the same stream.
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1), from the top 53 bits.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// Which recorded columns the metrics are computed from.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricSpec {
    /// Peak |value| of each.
    pub torque: Vec<String>,
    /// Settling time and RMS of each (a tracking error q - qd).
    pub error: Vec<String>,
    /// |error| below this from the settling time on.
    pub tolerance: f64,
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

    fn compute(&self, recorded: &FlatRecorder) -> Vec<f64> {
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
            let inside = |v: f64| v.abs() < self.tolerance;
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

/// One run's row.
#[derive(Clone, Debug, PartialEq)]
pub struct RunResult {
    pub values: Vec<f64>,
    /// The metrics, or the one-line reason the run failed.
    pub metrics: Result<Vec<f64>, String>,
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
                VarType::Real | VarType::Integer | VarType::Enumeration => Ok(Target {
                    component,
                    variable,
                    var_type: v.var_type,
                }),
                other => Err(format!(
                    "{name} is a {} parameter; only Real and Integer ones can be swept",
                    other.as_str()
                )),
            }
        })
        .collect()
}

fn typed(name: &str, target: Target, value: f64) -> Result<Value, String> {
    match target.var_type {
        VarType::Real => Ok(Value::Real(value)),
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
    loaded: &'a LoadedSystem,
    experiment: Experiment,
    algorithm: Algorithm,
    /// Input extrapolation and the adaptive step, as `cosim run` takes them.
    stepping: Stepping,
    /// Driven the same in every run.
    inputs: &'a ExternalInputs,
    names: &'a [String],
    targets: Vec<Target>,
    columns: Columns,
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
        let options = InstanceOptions::default();
        let slaves = self
            .loaded
            .fmus
            .iter()
            .zip(&self.loaded.system.components)
            .map(|(fmu, c)| {
                fmu.instantiate_slave(&c.name, &options)
                    .map_err(|e| e.to_string())
            })
            .collect::<Result<Vec<_>, _>>()?;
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
        for ((name, &target), &value) in self.names.iter().zip(&self.targets).zip(&self.runs[index])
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
        let options = algorithm::RunOptions {
            algorithm: self.algorithm,
            inputs: self.inputs.clone(),
            ..algorithm::RunOptions::default()
        };
        let mut plan = Plan::new(system);
        algorithm::adaptive::run_stepping(
            system,
            &mut instances.slaves,
            &mut plan,
            &self.experiment,
            &options,
            &self.stepping,
            &mut StopOnSignal(recorder),
        )
        .map_err(|e| e.to_string())?;
        Ok(self.metrics.compute(recorder))
    }

    fn worker(&self, next: &AtomicUsize, done: &mpsc::Sender<(usize, RunResult)>) {
        let mut system = self.loaded.system.clone();
        let base = system.clone();
        let rows = self.experiment.steps().map_or(0, |n| n as usize + 1);
        let mut recorder = FlatRecorder::with_capacity(&self.columns, rows);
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

/// Runs every run of `runs` (values in the order of `names`) on `threads` workers, calling
/// `progress(done, total)` as runs finish. Rows come back in run order.
#[allow(clippy::too_many_arguments)]
pub fn sweep(
    loaded: &LoadedSystem,
    experiment: Experiment,
    algorithm: Algorithm,
    stepping: Stepping,
    names: &[String],
    runs: &[Vec<f64>],
    metrics: &MetricSpec,
    threads: usize,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(Vec<RunResult>, SweepStats), String> {
    let todo: Vec<usize> = (0..runs.len()).collect();
    let mut results: Vec<Option<RunResult>> = vec![None; runs.len()];
    let mut finished = 0;
    let stats = sweep_runs(
        loaded,
        experiment,
        algorithm,
        stepping,
        &ExternalInputs::none(),
        names,
        runs,
        &todo,
        metrics,
        threads,
        &mut |index, result| {
            results[index] = Some(result);
            finished += 1;
            progress(finished, runs.len());
        },
    )?;
    let rows = results
        .into_iter()
        .enumerate()
        .map(|(i, r)| r.unwrap_or_else(|| stopped(&runs[i])))
        .collect();
    Ok((rows, stats))
}

/// The row of a run that no worker finished, though no signal stopped it.
fn stopped(values: &[f64]) -> RunResult {
    RunResult {
        values: values.to_vec(),
        metrics: Err("the worker running it stopped".into()),
    }
}

/// What every run of a sweep needs, judged once: the experiment, the swept parameters and
/// the metric columns.
fn setup(
    loaded: &LoadedSystem,
    experiment: Experiment,
    names: &[String],
    metrics: &MetricSpec,
) -> Result<(Vec<Target>, Columns), String> {
    experiment.steps().map_err(|e| e.to_string())?;
    let system = &loaded.system;
    let targets = resolve_targets(system, names)?;
    let plan = Plan::new(system);
    let wanted: Vec<String> = metrics
        .torque
        .iter()
        .chain(&metrics.error)
        .cloned()
        .collect();
    let columns = Columns::select(system, &plan, &wanted)
        .map_err(|e| format!("{e} (choose the metric columns with --torque and --error)"))?;
    Ok((targets, columns))
}

/// The error [`sweep_runs`] would give before running anything, if any: for a caller that
/// hands the runs to workers elsewhere and wants a bad sweep refused where it is made.
pub fn check(
    loaded: &LoadedSystem,
    experiment: Experiment,
    names: &[String],
    metrics: &MetricSpec,
) -> Result<(), String> {
    setup(loaded, experiment, names, metrics).map(|_| ())
}

/// Runs the runs of `runs` whose indices are in `todo` on `threads` workers, passing each
/// result to `finished(index, result)` as it comes (in the order runs finish). After a
/// signal ([`interrupt`]) no run starts and the runs under way stop without a result.
#[allow(clippy::too_many_arguments)]
pub fn sweep_runs(
    loaded: &LoadedSystem,
    experiment: Experiment,
    algorithm: Algorithm,
    stepping: Stepping,
    inputs: &ExternalInputs,
    names: &[String],
    runs: &[Vec<f64>],
    todo: &[usize],
    metrics: &MetricSpec,
    threads: usize,
    finished: &mut dyn FnMut(usize, RunResult),
) -> Result<SweepStats, String> {
    let (targets, columns) = setup(loaded, experiment, names, metrics)?;
    if let Some(&bad) = todo.iter().find(|&&i| i >= runs.len()) {
        return Err(format!("run {bad} is not one of the {} runs", runs.len()));
    }
    let job = Job {
        loaded,
        experiment,
        algorithm,
        stepping,
        inputs,
        names,
        targets,
        columns,
        metrics,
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

/// The results CSV, rows in run order (see [`header_line`] and [`row_line`]).
pub fn write_csv(
    path: &Path,
    names: &[String],
    metrics: &MetricSpec,
    rows: &[RunResult],
) -> Result<(), String> {
    let io = |e: std::io::Error| format!("{}: {e}", path.display());
    let width = metrics.names().len();
    let mut text = header_line(names, metrics);
    for (i, row) in rows.iter().enumerate() {
        text.push_str(&row_line(i, row, width));
    }
    let mut file = std::fs::File::create(path).map_err(io)?;
    file.write_all(text.as_bytes()).map_err(io)
}

/// A free-text CSV field, always quoted.
fn quote_field(text: &str) -> String {
    format!("\"{}\"", text.replace('"', "\"\""))
}

/// The command line of `cosim sweep`.
#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// An `.ssp` archive or a directory holding SystemStructure.ssd (or a single `.fmu`).
    pub system: PathBuf,
    /// A grid axis, repeatable: `instance.variable=START:STOP:COUNT` (COUNT evenly spaced
    /// values, both ends included, e.g. controller.k2=10:40:4 is 10, 20, 30, 40) or
    /// `instance.variable=V1,V2,...`. The runs are every combination of the axes.
    #[arg(long = "grid", value_name = "NAME=START:STOP:COUNT")]
    pub grid: Vec<String>,
    /// A random parameter, repeatable: `instance.variable=LOW..HIGH`, drawn uniformly.
    /// With --grid too, every grid point runs with every random sample.
    #[arg(long = "random", value_name = "NAME=LOW..HIGH")]
    pub random: Vec<String>,
    /// How many random samples to draw (with --random).
    #[arg(long, value_name = "N", default_value_t = 16)]
    pub samples: usize,
    /// The seed of the random sample: the same seed gives the same runs.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// A sweep file, read after the flags: lines `grid NAME=...`, `random NAME=...`,
    /// `samples N` and `seed S`; `#` starts a comment.
    #[arg(long, value_name = "FILE")]
    pub file: Option<PathBuf>,
    /// The results CSV: one row per run with its parameters, its metrics and an `error`
    /// column (empty for a run that completed).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Stop time [s]; default: the DefaultExperiment's stopTime.
    #[arg(long, allow_negative_numbers = true, value_name = "T")]
    pub stop: Option<f64>,
    /// Communication step size h [s]; must divide stop - start into whole steps.
    #[arg(long, allow_negative_numbers = true, value_name = "H")]
    pub step: Option<f64>,
    /// Start time t0 [s]; default: the DefaultExperiment's startTime, else 0.
    #[arg(long, allow_negative_numbers = true, value_name = "T0")]
    pub start: Option<f64>,
    /// A parameter set from the SSP's resources/ applied to every run, before the swept values.
    #[arg(long, value_name = "NAME")]
    pub parameter_set: Option<String>,
    /// A fixed parameter for every run, after any parameter set; repeatable.
    #[arg(long = "param", value_name = "INSTANCE.NAME=VALUE")]
    pub params: Vec<String>,
    /// The coupling algorithm, as for `cosim run`: gauss-seidel or jacobi.
    #[arg(long, value_name = "ALGORITHM", default_value = "gauss-seidel",
          value_parser = ["gauss-seidel", "jacobi"])]
    pub algorithm: String,
    /// Input extrapolation, as for `cosim run`: 0 (hold), 1 (linear) or 2 (quadratic).
    #[arg(long, value_name = "ORDER", default_value_t = 0,
          value_parser = crate::algorithm::parse_extrapolation)]
    pub extrapolation: u8,
    /// The error-controlled communication step, as for `cosim run`, with this relative
    /// tolerance; the rows the metrics are computed from stay on the --step grid, which
    /// is also the first step. Needs FMUs that can get and set their state.
    #[arg(long, value_name = "RTOL")]
    pub adaptive: Option<f64>,
    /// With --adaptive: the absolute tolerance [default: RTOL].
    #[arg(long, requires = "adaptive", value_name = "ATOL")]
    pub atol: Option<f64>,
    /// With --adaptive: the smallest communication step [s] [default: 1e-12 times the
    /// interval].
    #[arg(long, requires = "adaptive", value_name = "H")]
    pub min_step: Option<f64>,
    /// With --adaptive: the largest communication step [s] [default: half the step].
    #[arg(long, requires = "adaptive", value_name = "H")]
    pub max_step: Option<f64>,
    /// Worker threads; default: every available core.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Comma-separated columns whose peak |value| is reported.
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "A.B,C.D",
        default_value = "controller.tau1,controller.tau2"
    )]
    pub torque: Vec<String>,
    /// Comma-separated tracking-error columns (q - qd) whose settling time and RMS are
    /// reported.
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "A.B,C.D",
        default_value = "controller.err1,controller.err2"
    )]
    pub error: Vec<String>,
    /// The settling band: settled from the first time after which |error| < TOL throughout.
    #[arg(long, value_name = "TOL", default_value_t = 0.01)]
    pub tolerance: f64,
    /// The RMS error is taken over [T, stop].
    #[arg(long, value_name = "T", default_value_t = 2.0)]
    pub rms_from: f64,
    /// No progress bar and no summary on stderr.
    #[arg(long)]
    pub quiet: bool,
    /// Drive unconnected inputs from a CSV file, the same in every run, as `cosim run
    /// --input` does (see `cosim run --help`).
    #[arg(long, value_name = "FILE.csv")]
    pub input: Option<PathBuf>,
    /// Continue an interrupted sweep: the runs already in NAME.incomplete.csv (beside the
    /// --out file, where finished runs are written as they finish) are not run again, and
    /// the results file is the one an uninterrupted sweep would have written. The other
    /// arguments must be those of the interrupted sweep: NAME.incomplete.txt holds its
    /// settings (times, step, algorithm, extrapolation, adaptive step, parameters, input,
    /// metrics), and a resume with others is refused, naming the first that differs.
    #[arg(long)]
    pub resume: bool,
}

/// Prints `[#####.....] done/total` on stderr, a line per tenth, where stderr is not a
/// terminal (so a log does not fill with carriage returns).
struct Tenths {
    started: Instant,
    last_tenth: usize,
}

impl Tenths {
    fn show(&mut self, done: usize, total: usize) {
        const WIDTH: usize = 30;
        let filled = WIDTH * done / total.max(1);
        let rate = done as f64 / self.started.elapsed().as_secs_f64().max(1e-9);
        let tenth = 10 * done / total.max(1);
        if tenth > self.last_tenth || done == total {
            self.last_tenth = tenth;
            eprintln!(
                "[{}{}] {done}/{total} runs, {rate:.1} runs/s",
                "#".repeat(filled),
                ".".repeat(WIDTH - filled)
            );
        }
    }
}

/// The progress of a sweep on stderr: a bar with the runs done, the rate and the time left
/// on a terminal, a line per tenth elsewhere, nothing with --quiet.
enum Progress {
    Quiet,
    Bar(indicatif::ProgressBar),
    Lines(Tenths),
}

impl Progress {
    fn new(quiet: bool, total: usize, done: usize) -> Progress {
        if quiet {
            return Progress::Quiet;
        }
        if !std::io::stderr().is_terminal() {
            return Progress::Lines(Tenths {
                started: Instant::now(),
                last_tenth: 10 * done / total.max(1),
            });
        }
        let bar = indicatif::ProgressBar::with_draw_target(
            Some(total as u64),
            indicatif::ProgressDrawTarget::stderr(),
        );
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "[{bar:30}] {pos}/{len} runs, {per_sec}, {eta} left",
        ) {
            bar.set_style(style.progress_chars("#>."));
        }
        bar.set_position(done as u64);
        bar.reset_eta();
        Progress::Bar(bar)
    }

    fn show(&mut self, done: usize, total: usize) {
        match self {
            Progress::Quiet => {}
            Progress::Bar(bar) => bar.set_position(done as u64),
            Progress::Lines(lines) => lines.show(done, total),
        }
    }

    /// A line of its own, above the bar.
    fn say(&self, line: &str) {
        match self {
            Progress::Quiet => {}
            Progress::Bar(bar) => bar.suspend(|| eprintln!("{line}")),
            Progress::Lines(_) => eprintln!("{line}"),
        }
    }

    fn end(&self) {
        if let Progress::Bar(bar) = self {
            bar.finish_and_clear();
        }
    }
}

/// Sweeps of more runs than this are announced with an estimate of their time and size.
pub const LARGE_SWEEP: usize = 100_000;

/// Why `cosim sweep` failed: its one-line message, and the signal that stopped it, if one
/// did (the command then exits with 128 + its number).
#[derive(Debug)]
pub struct SweepFailure {
    pub message: String,
    pub signal: Option<i32>,
    /// The results went to standard output (or a stream) whose reader closed it: the
    /// command ends quietly.
    pub closed_pipe: bool,
}

impl From<String> for SweepFailure {
    fn from(message: String) -> SweepFailure {
        SweepFailure {
            message,
            signal: None,
            closed_pipe: false,
        }
    }
}

/// What a sweep's runs depend on beyond the swept values (which the journal's lines hold
/// and `--resume` checks run by run): a line per flag as given, for `NAME.incomplete.txt`.
fn settings_text(args: &SweepArgs) -> String {
    let number = |v: Option<f64>| v.map_or("default".to_string(), |v| format!("{v:?}"));
    let mut text = String::from(
        "The settings of an interrupted cosim sweep, which --resume checks: the same \
         command with --resume continues it.\n",
    );
    let mut line = |key: &str, value: String| {
        text.push_str(&format!("{key}: {value}\n"));
    };
    line("system", args.system.display().to_string());
    line(
        "parameter-set",
        args.parameter_set.clone().unwrap_or_else(|| "none".into()),
    );
    line("param", args.params.join(" "));
    line("start", number(args.start));
    line("stop", number(args.stop));
    line("step", number(args.step));
    line("algorithm", args.algorithm.clone());
    line("extrapolation", args.extrapolation.to_string());
    line("adaptive", number(args.adaptive));
    line("atol", number(args.atol));
    line("min-step", number(args.min_step));
    line("max-step", number(args.max_step));
    line(
        "input",
        args.input
            .as_ref()
            .map_or("none".to_string(), |p| p.display().to_string()),
    );
    line("torque", args.torque.join(","));
    line("error", args.error.join(","));
    line("tolerance", format!("{:?}", args.tolerance));
    line("rms-from", format!("{:?}", args.rms_from));
    text
}

/// The journal of a sweep: `NAME.incomplete.csv` beside the results file, the header then
/// one line per finished run in the order runs finish, each written (one `write`) as soon
/// as its run is done. A crash loses only the runs under way; `--resume` reads it back.
#[derive(Debug)]
struct Journal {
    path: PathBuf,
    /// `NAME.incomplete.txt`: the settings the runs were made with ([`settings_text`]),
    /// which `--resume` must match, or it would mix results of two experiments.
    settings: PathBuf,
    file: std::fs::File,
    /// Per run, its line once it is done.
    lines: Vec<Option<String>>,
    done: usize,
}

impl Journal {
    /// A new journal, with its settings file; an existing one is an interrupted sweep,
    /// which is not this run's to replace.
    fn create(
        path: &Path,
        settings_path: &Path,
        settings: &str,
        header: &str,
        runs: usize,
    ) -> Result<Journal, String> {
        let journal = Self::create_journal(path, header, runs, settings_path)?;
        let note = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(settings_path)
            .and_then(|mut note| note.write_all(settings.as_bytes()));
        if let Err(e) = note {
            // The journal was made just now, and is empty: nothing in it is worth keeping.
            drop(journal);
            let _ = std::fs::remove_file(path);
            return Err(if e.kind() == std::io::ErrorKind::AlreadyExists {
                format!(
                    "{} is in the way of this sweep's journal (left by an earlier run?): move it away",
                    settings_path.display()
                )
            } else {
                format!("{}: {e}", settings_path.display())
            });
        }
        Ok(journal)
    }

    fn create_journal(
        path: &Path,
        header: &str,
        runs: usize,
        settings: &Path,
    ) -> Result<Journal, String> {
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
            .map_err(|e| {
                if e.kind() == std::io::ErrorKind::AlreadyExists {
                    format!(
                        "{} holds the finished runs of an interrupted sweep: continue it with \
                         --resume, or move it away",
                        path.display()
                    )
                } else {
                    format!("{}: {e}", path.display())
                }
            })?;
        file.write_all(header.as_bytes())
            .map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(Journal {
            path: path.to_path_buf(),
            settings: settings.to_path_buf(),
            file,
            lines: vec![None; runs],
            done: 0,
        })
    }

    /// The journal of an interrupted sweep, checked against this one: the same columns,
    /// and every run in it with this sweep's values for that run. A last line cut short
    /// by a crash is dropped (its run is run again).
    fn resume(
        path: &Path,
        settings_path: &Path,
        settings: &str,
        header: &str,
        runs: &[Vec<f64>],
        names: &[String],
    ) -> Result<Journal, String> {
        let at = |e: std::io::Error| format!("{}: {e}", path.display());
        match std::fs::read_to_string(settings_path) {
            Ok(there) => {
                if let Some((was, is)) = there
                    .lines()
                    .zip(settings.lines())
                    .find(|(a, b)| a != b)
                    .or_else(|| {
                        (there.lines().count() != settings.lines().count())
                            .then_some(("(other settings)", "(these)"))
                    })
                {
                    return Err(format!(
                        "--resume: {} is the journal of a sweep with other settings ({was}, here {is}): \
                         resume it with the same flags, or move it away",
                        path.display()
                    ));
                }
            }
            // A journal without its settings (left by an older cosim) cannot be checked.
            Err(e) if e.kind() == std::io::ErrorKind::NotFound && path.exists() => eprintln!(
                "warning: {} is missing: the interrupted sweep's settings cannot be checked \
                 against these",
                settings_path.display()
            ),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(format!("{}: {e}", settings_path.display())),
        }
        let text = std::fs::read_to_string(path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                format!(
                    "--resume: {} does not exist: there is no interrupted sweep to continue",
                    path.display()
                )
            } else {
                at(e)
            }
        })?;
        let whole = text.rfind('\n').map_or(0, |i| i + 1);
        if !text.starts_with(header) {
            return Err(format!(
                "--resume: {} is not this sweep's: its columns differ from {}",
                path.display(),
                header.trim_end()
            ));
        }
        let mut lines: Vec<Option<String>> = vec![None; runs.len()];
        let mut done = 0;
        for (n, line) in text[header.len()..whole].lines().enumerate() {
            let differs = |why: String| {
                format!(
                    "--resume: {} line {}: {why}: it is not this sweep's journal",
                    path.display(),
                    n + 2
                )
            };
            let mut fields = line.split(',');
            let index: usize = fields
                .next()
                .and_then(|f| f.parse().ok())
                .filter(|&i| i < runs.len())
                .ok_or_else(|| differs(format!("no run of the {} runs", runs.len())))?;
            for (name, value) in names.iter().zip(&runs[index]) {
                let there = fields.next().unwrap_or("");
                if there != format!("{value:?}") {
                    return Err(differs(format!(
                        "run {index} has {name} = {there} there, {} here",
                        Human(*value)
                    )));
                }
            }
            if lines[index].is_none() {
                lines[index] = Some(format!("{line}\n"));
                done += 1;
            }
        }
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(at)?;
        if whole < text.len() {
            file.set_len(whole as u64).map_err(at)?;
        }
        if !settings_path.exists() {
            std::fs::write(settings_path, settings)
                .map_err(|e| format!("{}: {e}", settings_path.display()))?;
        }
        Ok(Journal {
            path: path.to_path_buf(),
            settings: settings_path.to_path_buf(),
            file,
            lines,
            done,
        })
    }

    fn record(&mut self, index: usize, line: String) -> std::io::Result<()> {
        self.file.write_all(line.as_bytes())?;
        if self.lines[index].is_none() {
            self.done += 1;
        }
        self.lines[index] = Some(line);
        Ok(())
    }
}

/// A sweep's runs and metrics as its arguments give them, judged before anything is loaded
/// or written: what `cosim sweep` runs, and what the Python module hands out in batches.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepPlan {
    /// The swept parameters, grid axes first.
    pub names: Vec<String>,
    /// Every run's values, in the order of `names` (see [`SweepSpec::runs`]).
    pub runs: Vec<Vec<f64>>,
    pub metrics: MetricSpec,
    pub threads: usize,
}

/// The arguments of a sweep judged on their own, and its runs.
pub fn plan(args: &SweepArgs) -> Result<SweepPlan, String> {
    let mut spec = SweepSpec {
        grid: args
            .grid
            .iter()
            .map(|g| parse_grid(g))
            .collect::<Result<_, _>>()?,
        random: args
            .random
            .iter()
            .map(|r| parse_random(r))
            .collect::<Result<_, _>>()?,
        samples: args.samples,
        seed: args.seed,
    };
    if let Some(file) = &args.file {
        spec.read_file(file)?;
    }
    if spec.grid.is_empty() && spec.random.is_empty() {
        return Err(String::from(
            "nothing to sweep: give --grid, --random or --file",
        ));
    }
    if !spec.random.is_empty() && spec.samples == 0 {
        return Err(String::from("--samples must be at least 1 with --random"));
    }
    let names = spec.names();
    if let Some(dup) = names
        .iter()
        .enumerate()
        .find_map(|(i, n)| names[..i].contains(n).then_some(n))
    {
        return Err(format!("{dup} is swept twice"));
    }
    if !(args.tolerance.is_finite() && args.tolerance > 0.0) {
        return Err(format!(
            "--tolerance must be a positive number, got {}",
            Human(args.tolerance)
        ));
    }
    for (flag, value) in [
        ("--start", args.start),
        ("--stop", args.stop),
        ("--step", args.step),
    ] {
        if let Some(v) = value.filter(|v| !v.is_finite()) {
            return Err(format!("{flag} {v}: a time must be finite"));
        }
    }
    // Judged before the journal is made; used once the system is loaded.
    for p in &args.params {
        parse_param_argument(p)?;
    }
    let metrics = MetricSpec {
        torque: args.torque.clone(),
        error: args.error.clone(),
        tolerance: args.tolerance,
        rms_from: args.rms_from,
    };
    let threads = args.threads.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    if threads == 0 {
        return Err(String::from("--threads must be at least 1"));
    }
    Ok(SweepPlan {
        runs: spec.runs(),
        names,
        metrics,
        threads,
    })
}

/// A sweep's system loaded and its experiment settled, as every run shares them.
#[derive(Debug)]
pub struct Prepared {
    pub loaded: LoadedSystem,
    pub experiment: Experiment,
    pub algorithm: Algorithm,
    pub stepping: Stepping,
    pub inputs: ExternalInputs,
}

/// Loads the system of a sweep with its parameter set and fixed parameters, and settles
/// the times, the algorithm and the driven inputs from the arguments and the defaults.
pub fn prepare(args: &SweepArgs) -> Result<Prepared, String> {
    let params = args
        .params
        .iter()
        .map(|p| parse_param_argument(p))
        .collect::<Result<Vec<_>, _>>()?;
    let loaded = LoadedSystem::open(&args.system, args.parameter_set.as_deref(), &params)
        .map_err(|e| e.to_string())?;
    let start = args.start.or(loaded.default_start).unwrap_or(0.0);
    let stop = args.stop.or(loaded.default_stop).ok_or_else(|| {
        format!(
            "{}: no --stop given and no DefaultExperiment stopTime",
            args.system.display()
        )
    })?;
    let step = loaded.step(args.step).map_err(|e| e.to_string())?;
    let algorithm = match args.algorithm.as_str() {
        "jacobi" => Algorithm::Jacobi,
        _ => Algorithm::GaussSeidel,
    };
    let inputs = match &args.input {
        Some(file) => ExternalInputs::read(file, &loaded.system, Naming::for_source(&args.system))
            .map_err(|e| e.to_string())?,
        None => ExternalInputs::none(),
    };
    let experiment = Experiment { start, stop, step };
    let adaptive = match args.adaptive {
        Some(rtol) => Some(Settings::new(
            rtol,
            args.atol,
            step,
            args.min_step,
            args.max_step,
            &experiment,
        )?),
        None => None,
    };
    Ok(Prepared {
        loaded,
        experiment,
        algorithm,
        stepping: Stepping {
            extrapolation: args.extrapolation,
            adaptive,
        },
        inputs,
    })
}

/// `cosim sweep`.
pub fn command(args: &SweepArgs) -> Result<(), SweepFailure> {
    let SweepPlan {
        names,
        runs,
        metrics,
        threads,
    } = plan(args)?;
    // From here on Ctrl-C stops the sweep and keeps the finished runs.
    interrupt::install();
    // The destination is judged, and the journal made beside it, before anything runs:
    // a sweep must not finish its runs and then fail on a directory it cannot write.
    let (kind, target) = output::classify(&args.out).map_err(|e| e.to_string())?;
    let header = header_line(&names, &metrics);
    let (journal_path, settings_path) = output::incomplete_paths(&target);
    let settings = settings_text(args);
    let mut journal = match (kind, args.resume) {
        (Kind::Stdout | Kind::Stream, true) => {
            return Err(format!(
                "--resume needs the results in a file; {} is a stream",
                args.out.display()
            )
            .into())
        }
        // A stream gets the rows at the end, in run order; there is no journal beside it.
        (Kind::Stdout | Kind::Stream, false) => None,
        (_, false) => Some(Journal::create(
            &journal_path,
            &settings_path,
            &settings,
            &header,
            runs.len(),
        )?),
        (_, true) => Some(Journal::resume(
            &journal_path,
            &settings_path,
            &settings,
            &header,
            &runs,
            &names,
        )?),
    };
    let result = sweep_into(
        args,
        &names,
        &runs,
        &metrics,
        threads,
        &header,
        journal.as_mut(),
    );
    if result.as_ref().is_err_and(|e| e.signal.is_none()) {
        // A journal this run made and no run wrote to is not worth keeping.
        if let Some(j) = &journal {
            if !args.resume && j.done == 0 {
                let _ = std::fs::remove_file(&j.path);
                let _ = std::fs::remove_file(&j.settings);
            }
        }
    }
    result
}

/// The sweep proper, once its journal (if any) is open.
fn sweep_into(
    args: &SweepArgs,
    names: &[String],
    runs: &[Vec<f64>],
    metrics: &MetricSpec,
    threads: usize,
    header: &str,
    mut journal: Option<&mut Journal>,
) -> Result<(), SweepFailure> {
    let Prepared {
        loaded,
        experiment,
        algorithm,
        stepping,
        inputs,
    } = prepare(args)?;
    let width = metrics.names().len();
    let mut memory: Vec<Option<String>> = vec![None; runs.len()];
    let already = journal.as_ref().map_or(0, |j| j.done);
    let todo: Vec<usize> = (0..runs.len())
        .filter(|&i| journal.as_ref().is_none_or(|j| j.lines[i].is_none()))
        .collect();
    let mut progress = Progress::new(args.quiet, runs.len(), already);
    if runs.len() > LARGE_SWEEP && !args.quiet {
        eprintln!(
            "sweep: {} runs{}; estimating their time and size from the first ones",
            runs.len(),
            if already > 0 {
                format!(" ({already} done before)")
            } else {
                String::new()
            }
        );
    }
    // The estimate is made once this many runs are done.
    let sample = todo.len().min((2 * threads).max(8));
    let started = Instant::now();
    let mut finished = 0usize;
    let mut bytes = 0usize;
    let mut journal_error: Option<String> = None;
    // What the watchdog says if a run cannot be stopped (an FMU that hangs): the finished
    // runs are in the journal already.
    let done_count = std::sync::Arc::new(AtomicUsize::new(already));
    let rescue: Option<std::sync::Arc<dyn interrupt::Rescue>> = journal.as_ref().map(|j| {
        let r: std::sync::Arc<dyn interrupt::Rescue> = std::sync::Arc::new(SweepRescue {
            done: std::sync::Arc::clone(&done_count),
            total: runs.len(),
            journal: j.path.clone(),
        });
        interrupt::set_rescue(Some(std::sync::Arc::clone(&r)));
        r
    });
    let stats = sweep_runs(
        &loaded,
        experiment,
        algorithm,
        stepping,
        &inputs,
        names,
        runs,
        &todo,
        metrics,
        threads,
        &mut |index, result| {
            let line = row_line(index, &result, width);
            finished += 1;
            bytes += line.len();
            match journal.as_deref_mut() {
                Some(j) => {
                    if let Err(e) = j.record(index, line) {
                        journal_error.get_or_insert(format!("{}: {e}", j.path.display()));
                    }
                    done_count.store(j.done, Ordering::SeqCst);
                }
                None => memory[index] = Some(line),
            }
            if runs.len() > LARGE_SWEEP && finished == sample {
                let per_run = started.elapsed().as_secs_f64() / finished as f64;
                progress.say(&format!(
                    "sweep: from the first {finished} runs: about {} for the {} left on {threads} \
                     threads, and about {} of results",
                    human::duration(per_run * (todo.len() - finished) as f64),
                    todo.len() - finished,
                    human::bytes((header.len() + bytes / finished * runs.len()) as f64),
                ));
            }
            progress.show(already + finished, runs.len());
        },
    );
    interrupt::acknowledge();
    if let Some(r) = &rescue {
        interrupt::clear_rescue(r);
    }
    progress.end();
    let stats = stats?;
    if let Some(e) = journal_error {
        return Err(format!("writing the finished runs failed: {e}").into());
    }
    let lines = journal.as_ref().map_or(&memory, |j| &j.lines);
    let done = lines.iter().filter(|l| l.is_some()).count();
    if let Some(signal) = interrupt::received() {
        let kept = match journal.as_ref() {
            Some(j) => format!("kept in {} (continue with --resume)", j.path.display()),
            None => format!("not written to {}, a stream", args.out.display()),
        };
        return Err(SweepFailure {
            message: format!(
                "interrupted by {}: {done} of {} runs done, {kept}",
                interrupt::signal_name(signal),
                runs.len()
            ),
            signal: Some(signal),
            closed_pipe: false,
        });
    }
    // Every run is done (a worker that stopped without a result leaves its run failed).
    let mut text = String::with_capacity(header.len() + lines.len() * 64);
    text.push_str(header);
    let mut failed = 0;
    let mut first_failure = None;
    for (i, line) in lines.iter().enumerate() {
        let line = match line {
            Some(l) => l.clone(),
            None => row_line(i, &stopped(&runs[i]), width),
        };
        if !line.ends_with(",\n") {
            failed += 1;
            first_failure.get_or_insert_with(|| error_field(&line, 1 + names.len() + width));
        }
        text.push_str(&line);
    }
    let mut out = Output::open(&args.out).map_err(|e| e.to_string())?;
    out.write_all(text.as_bytes()).map_err(|e| SweepFailure {
        message: format!("{}: {e}", args.out.display()),
        signal: None,
        closed_pipe: e.kind() == std::io::ErrorKind::BrokenPipe,
    })?;
    out.commit().map_err(|e| e.to_string())?;
    if let Some(j) = journal {
        // Every line of it is in the results file now.
        let _ = std::fs::remove_file(&j.path);
        let _ = std::fs::remove_file(&j.settings);
    }
    if !args.quiet {
        let kib = |v: Option<u64>| v.map_or("-".to_string(), |v| v.to_string());
        // One line, key=value, so scripts (the benchmark) can read it.
        eprintln!(
            "sweep: runs={} failed={failed} threads={} seconds={:.4} runs_per_second={:.2} \
             rss_before_kib={} rss_peak_kib={} out={}",
            runs.len(),
            stats.threads,
            stats.seconds,
            finished as f64 / stats.seconds.max(1e-9),
            kib(stats.rss_before_kib),
            kib(stats.rss_peak_kib),
            args.out.display()
        );
    }
    if failed == runs.len() {
        return Err(format!(
            "every run failed ({} written); the first: {}",
            args.out.display(),
            first_failure.unwrap_or_default()
        )
        .into());
    }
    Ok(())
}

/// The `error` field of a [`row_line`] whose other fields are `before` numbers (or empty),
/// unquoted.
fn error_field(line: &str, before: usize) -> String {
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

/// The watchdog's message for a sweep one of whose runs cannot be stopped.
struct SweepRescue {
    done: std::sync::Arc<AtomicUsize>,
    total: usize,
    journal: PathBuf,
}

impl interrupt::Rescue for SweepRescue {
    fn rescue(&self, why: &str) -> String {
        format!(
            "{why}: {} of {} runs done, kept in {} (continue with --resume)",
            self.done.load(Ordering::SeqCst),
            self.total,
            self.journal.display()
        )
    }
}

/// How long, at most, a run waits after a signal before the watchdog ends the sweep.
pub const SWEEP_GRACE: Duration = interrupt::GRACE;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::algorithm::Slot;
    use crate::system::Carrier;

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
            "k2=1:2:3",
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
        let spec = SweepSpec {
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
        let other = SweepSpec {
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
            tolerance: 0.01,
            rms_from: 2.0,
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

    #[test]
    fn a_journal_cut_by_a_crash_resumes_without_its_last_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sw.incomplete.csv");
        let names = vec!["c.k".to_string()];
        let metrics = MetricSpec {
            torque: vec!["c.tau".into()],
            error: vec![],
            tolerance: 0.01,
            rms_from: 0.0,
        };
        let header = header_line(&names, &metrics);
        let runs = vec![vec![1.0], vec![2.0], vec![3.0]];
        let done = |i: usize| {
            row_line(
                i,
                &RunResult {
                    values: runs[i].clone(),
                    metrics: Ok(vec![i as f64]),
                },
                1,
            )
        };
        // Runs 2 and 0 finished, run 1 was being written when the process died.
        let whole = format!("{header}{}{}", done(2), done(0));
        std::fs::write(&path, format!("{whole}1,2.0,0.")).unwrap();
        let settings = dir.path().join("sw.incomplete.txt");
        std::fs::write(&settings, "note\nstep: 0.001\n").unwrap();
        let journal = Journal::resume(
            &path,
            &settings,
            "note\nstep: 0.001\n",
            &header,
            &runs,
            &names,
        )
        .unwrap();
        assert_eq!(journal.done, 2);
        assert_eq!(journal.lines[0].as_deref(), Some(done(0).as_str()));
        assert!(journal.lines[1].is_none());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), whole);
        // The same runs made with another step are refused, the files left as they were.
        let e = Journal::resume(
            &path,
            &settings,
            "note\nstep: 0.002\n",
            &header,
            &runs,
            &names,
        )
        .unwrap_err();
        assert!(e.contains("(step: 0.001, here step: 0.002)"), "{e}");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), whole);
        assert_eq!(
            std::fs::read_to_string(&settings).unwrap(),
            "note\nstep: 0.001\n"
        );
        // Another sweep's journal (run 1 with another value) is refused.
        std::fs::write(&path, format!("{header}1,2.5,1.0,\n")).unwrap();
        let e = Journal::resume(
            &path,
            &settings,
            "note\nstep: 0.001\n",
            &header,
            &runs,
            &names,
        )
        .unwrap_err();
        assert!(e.contains("run 1 has c.k = 2.5 there, 2 here"), "{e}");
    }
}
