//! `cosim._cosim`, the compiled half of the Python module `cosim` (python/cosim/): the
//! master's run, info and sweep over the same library calls as the `cosim` binary, so a
//! result or a message is the command line's. The Python half turns Python arguments into
//! the command line's texts and the raw results into NumPy and pandas objects.
//!
//! Every simulation runs with the GIL released: Python threads run simulations in parallel.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use master::algorithm::adaptive::Stats;
use master::algorithm::loops::{LoopSettings, LoopSolver};
use master::algorithm::{self, Algorithm, NonFinite, Values};
use master::importer::facts::DimensionFacts;
use master::importer::{Described, Fmu, InstanceOptions, Integration, Interface, SolverKind};
use master::pacing::RealTime;
use master::results::{Columns, Output, ResultWriter};
use master::run::{AdaptiveSpec, Compat, Hosting, InputSource, RunSpec};
use master::session::is_fmu;
use master::ssp::{ParameterSet, ParameterValue, Ssp};
use master::sweep::{parse_grid, parse_random, Design, MetricSpec, PreparedSweep, SweepSpec};
use master::system::WideInteger;
use master::system::{Carrier, VarType};
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyDict, PyList};

create_exception!(
    _cosim,
    Error,
    PyException,
    "A failure of cosim: its message is the command line's `error:` line."
);

fn error(message: impl std::fmt::Display) -> PyErr {
    Error::new_err(message.to_string().replace('\n', "; "))
}

/// Rows packed as NumPy records: `time` as f8, then each column as f8 (Real), i4
/// (Integer), u1 (Boolean), or u4/i8/u8 (FMI 3.0 UInt32/Int64/UInt64), native byte order,
/// no padding.
struct Packed {
    columns: Columns,
    /// Per column, the FMI 3.0 type of a column on the 64-bit carrier.
    wide: Vec<Option<WideInteger>>,
    itemsize: usize,
    bytes: Vec<u8>,
    rows: u64,
    /// Python's signal handlers get a look at this often: Ctrl-C stops a long run.
    last_check: Instant,
    interrupted: Option<PyErr>,
}

impl Packed {
    fn new(columns: Columns, rows: u64, system: &master::system::System) -> Packed {
        let wide: Vec<Option<WideInteger>> = columns
            .names
            .iter()
            .map(
                |name| match system.find(name).map(|r| system.variable(r).var_type) {
                    Some(VarType::Wide(w)) => Some(w),
                    _ => None,
                },
            )
            .collect();
        let itemsize = 8 + columns
            .slots
            .iter()
            .zip(&wide)
            .map(|(s, w)| match (s.carrier, w) {
                (Carrier::Real, _) => 8,
                (Carrier::Integer, _) => 4,
                (Carrier::Boolean, _) => 1,
                (Carrier::Integer64, Some(WideInteger::UInt32)) => 4,
                (Carrier::Integer64, _) => 8,
                // Refused before a run (`Packed::check`).
                (Carrier::Text, _) => 0,
            })
            .sum::<usize>();
        let capacity = usize::try_from(rows).unwrap_or(0).saturating_mul(itemsize);
        Packed {
            columns,
            wide,
            itemsize,
            // Bounded: a huge run grows the buffer as it goes instead of failing up front.
            bytes: Vec::with_capacity(capacity.min(1 << 30)),
            rows: 0,
            last_check: Instant::now(),
            interrupted: None,
        }
    }

    fn formats(&self) -> Vec<&'static str> {
        std::iter::once("<f8")
            .chain(
                self.columns
                    .slots
                    .iter()
                    .zip(&self.wide)
                    .map(|(s, w)| match (s.carrier, w) {
                        (Carrier::Real, _) => "<f8",
                        (Carrier::Integer, _) => "<i4",
                        (Carrier::Boolean, _) => "|b1",
                        (Carrier::Integer64, Some(WideInteger::UInt32)) => "<u4",
                        (Carrier::Integer64, Some(WideInteger::UInt64)) => "<u8",
                        (Carrier::Integer64, _) => "<i8",
                        (Carrier::Text, _) => "|V0",
                    }),
            )
            .collect()
    }
}

impl algorithm::Observer for Packed {
    fn record(&mut self, time: f64, values: &Values) -> std::io::Result<()> {
        if self.last_check.elapsed() > Duration::from_millis(100) {
            self.last_check = Instant::now();
            if let Err(e) = Python::attach(|py| py.check_signals()) {
                self.interrupted = Some(e);
                return Err(std::io::Error::new(
                    std::io::ErrorKind::Interrupted,
                    "interrupted",
                ));
            }
        }
        self.bytes.extend_from_slice(&time.to_le_bytes());
        for (slot, w) in self.columns.slots.iter().zip(&self.wide) {
            match slot.carrier {
                Carrier::Real => self
                    .bytes
                    .extend_from_slice(&values.real[slot.index].to_le_bytes()),
                Carrier::Integer => self
                    .bytes
                    .extend_from_slice(&values.integer[slot.index].to_le_bytes()),
                Carrier::Boolean => self.bytes.push(u8::from(values.boolean[slot.index])),
                // The value is in the column's range: the FMU's own type holds it.
                Carrier::Integer64 => {
                    let v = values.integer64[slot.index];
                    match w {
                        Some(WideInteger::UInt32) => {
                            self.bytes.extend_from_slice(&(v as u32).to_le_bytes())
                        }
                        Some(WideInteger::UInt64) => {
                            self.bytes.extend_from_slice(&(v as u64).to_le_bytes())
                        }
                        _ => self.bytes.extend_from_slice(&(v as i64).to_le_bytes()),
                    }
                }
                Carrier::Text => {}
            }
        }
        self.rows += 1;
        Ok(())
    }
}

/// What a run gives back, besides the rows.
struct RunOutcome {
    packed: Packed,
    warnings: Vec<String>,
    /// Why the run stopped before the stop time, when it failed there: the rows so far are
    /// in `packed`.
    failure: Option<String>,
    /// An FMU that ended the simulation itself, as the command line says it.
    ended: Option<String>,
    /// What `--stats` writes, for a run that completed.
    stats: Option<Stats>,
    /// How a `real_time=` run kept to its factor.
    real_time: Option<RealTime>,
}

/// Both observers see every row, the first first.
struct Both<'a, A, B>(&'a mut A, &'a mut B);

impl<A: algorithm::Observer, B: algorithm::Observer> algorithm::Observer for Both<'_, A, B> {
    fn record(&mut self, time: f64, values: &Values) -> std::io::Result<()> {
        self.0.record(time, values)?;
        self.1.record(time, values)
    }
}

/// `cosim run`: the same spec, so the same checks and messages; with `out`, the results
/// file too (CSV, or MAT for a name ending in .mat), under the command line's rules: judged
/// and opened before anything is loaded, renamed into place when the run completes, the
/// rows of a run that fails kept as NAME.incomplete.csv (.mat).
fn run_spec(spec: RunSpec, out: Option<PathBuf>) -> Result<RunOutcome, String> {
    let output = match &out {
        Some(path) => {
            spec.check().map_err(|e| e.to_string())?;
            ResultWriter::check(path).map_err(|e| e.to_string())?;
            Some(Output::open(path).map_err(|e| e.to_string())?)
        }
        None => None,
    };
    let mut prepared = spec.prepare().map_err(|e| e.to_string())?;
    let columns = &prepared.columns;
    if let Some(at) = columns
        .slots
        .iter()
        .position(|s| s.carrier == Carrier::Text)
    {
        return Err(master::results::ResultsError::TextInNumbers {
            name: columns.names[at].clone(),
            destination: "Python's result array",
        }
        .to_string());
    }
    let warnings = prepared.warnings.clone();
    let mut slaves = prepared.instantiate().map_err(|e| e.to_string())?;
    let mut packed = Packed::new(prepared.columns.clone(), prepared.rows(), prepared.system());
    let mut writer = output
        .map(|o| ResultWriter::new(o, prepared.columns.clone(), prepared.system()))
        .transpose()
        .map_err(|e| e.to_string())?;
    let result = match &mut writer {
        Some(w) => prepared.run(&mut slaves, &mut Both(&mut packed, w)),
        None => prepared.run(&mut slaves, &mut packed),
    };
    // The instances go before the system they were made from.
    drop(slaves);
    let stop = prepared.experiment.stop;
    let (mut failure, ended, stats, real_time) = match result {
        Ok(report) => (
            None,
            report.ended_note(stop),
            report.stats,
            report.real_time,
        ),
        Err(e) => (Some(e.to_string()), None, None, None),
    };
    let mut warnings = warnings;
    if let Some(late) = real_time.and_then(|r| r.late_warning()) {
        let late = late.strip_prefix("warning: ").unwrap_or(&late).to_string();
        warnings.push(late);
    }
    if let Some(writer) = writer {
        match &failure {
            None => {
                if let Err(e) = writer.finish() {
                    failure = Some(e.to_string());
                }
            }
            // Nothing recorded: dropping the writer removes its temporary file.
            Some(_) if writer.rows() == 0 => drop(writer),
            Some(reason) => {
                let rows = writer.rows();
                failure = Some(match writer.finish_incomplete(reason) {
                    Ok(kept) => {
                        format!("{reason} (the run is incomplete: {})", kept.describe(rows))
                    }
                    Err(e) => format!("{reason} (the rows so far could not be kept: {e})"),
                });
            }
        }
    }
    Ok(RunOutcome {
        packed,
        warnings,
        failure,
        ended,
        stats,
        real_time,
    })
}

/// `loop_solver=`, `loop_tolerance=`, `max_loop_iterations=`, `loop_relaxation=` as the
/// command line reads `--loop-solver`, `--loop-tolerance`, `--max-loop-iterations`,
/// `--loop-relaxation`.
fn loop_settings(
    solver: &str,
    tolerance: Option<f64>,
    max_iterations: Option<u32>,
    relaxation: Option<f64>,
) -> PyResult<LoopSettings> {
    let defaults = LoopSettings::default();
    Ok(LoopSettings {
        solver: solver
            .parse::<LoopSolver>()
            .map_err(|why| error(format!("invalid value '{solver}' for loop_solver: {why}")))?,
        tolerance: tolerance.unwrap_or(defaults.tolerance),
        max_iterations: max_iterations.unwrap_or(defaults.max_iterations),
        relaxation: relaxation.unwrap_or(defaults.relaxation),
    })
}

/// `extrapolation` as the command line reads `--extrapolation`.
fn extrapolation_order(text: &str) -> PyResult<u8> {
    algorithm::parse_extrapolation(text)
        .map_err(|why| error(format!("invalid value '{text}' for extrapolation: {why}")))
}

/// `nan=` as `--nan` takes it.
fn non_finite_named(nan: &str) -> PyResult<NonFinite> {
    match nan {
        "stop" => Ok(NonFinite::Stop),
        "continue" => Ok(NonFinite::Continue),
        other => Err(error(format!(
            "invalid value '{other}' for nan: expected stop or continue"
        ))),
    }
}

fn algorithm_named(name: &str) -> PyResult<Algorithm> {
    name.parse::<Algorithm>().map_err(error)
}

/// Runs a system and returns `(names, formats, data, warnings, failure, ended)`: the
/// columns (`time` first), their NumPy formats, the packed rows, the warnings the command
/// line prints, why the run failed midway (the rows so far are in `data`) and whether an
/// FMU ended it early. A failure before the first step raises `Error`.
#[pyfunction]
#[pyo3(signature = (system, stop, step, start, parameter_set, params, algorithm,
                    variables, input_path, input_text, output_interval, tolerance, lenient,
                    extrapolation, adaptive, atol, min_step, max_step, host, call_timeout,
                    compat, constant_step, nan, interface_type, solver, record_events,
                    real_time, loop_solver, loop_tolerance, max_loop_iterations,
                    loop_relaxation, out, step_of, scenario))]
#[allow(clippy::too_many_arguments)]
fn run<'py>(
    py: Python<'py>,
    system: PathBuf,
    stop: Option<f64>,
    step: Option<f64>,
    start: Option<f64>,
    parameter_set: Option<String>,
    params: Vec<String>,
    algorithm: &str,
    variables: Vec<String>,
    input_path: Option<PathBuf>,
    input_text: Option<(String, String)>,
    output_interval: Option<f64>,
    tolerance: Option<f64>,
    lenient: bool,
    extrapolation: &str,
    adaptive: Option<f64>,
    atol: Option<f64>,
    min_step: Option<f64>,
    max_step: Option<f64>,
    host: Option<PathBuf>,
    call_timeout: Option<f64>,
    compat: Option<&str>,
    constant_step: bool,
    nan: &str,
    interface_type: Option<String>,
    solver: Option<String>,
    record_events: bool,
    real_time: Option<f64>,
    loop_solver: &str,
    loop_tolerance: Option<f64>,
    max_loop_iterations: Option<u32>,
    loop_relaxation: Option<f64>,
    out: Option<PathBuf>,
    step_of: Vec<(String, f64)>,
    scenario: Option<PathBuf>,
) -> PyResult<Bound<'py, PyAny>> {
    let loops = loop_settings(
        loop_solver,
        loop_tolerance,
        max_loop_iterations,
        loop_relaxation,
    )?;
    let interface = interface_type
        .map(|name| name.parse::<Interface>().map_err(error))
        .transpose()?;
    let solver = solver
        .map(|name| name.parse::<SolverKind>().map_err(error))
        .transpose()?;
    let input = match (input_path, input_text) {
        (Some(path), _) => InputSource::File(path),
        (None, Some((label, text))) => InputSource::Text { label, text },
        (None, None) => InputSource::None,
    };
    let spec = RunSpec {
        parameter_set,
        params,
        start,
        stop,
        step,
        output_interval,
        tolerance,
        algorithm: algorithm_named(algorithm)?,
        extrapolation: extrapolation_order(extrapolation)?,
        adaptive: AdaptiveSpec::given(adaptive, atol, min_step, max_step),
        variables,
        input,
        lenient,
        hosting: match host {
            Some(host) => Hosting::Isolated { host, call_timeout },
            None => Hosting::InProcess,
        },
        compat: match compat {
            None => None,
            Some("fmpy") => Some(Compat::Fmpy),
            Some(other) => {
                return Err(error(format!(
                    "invalid value '{other}' for compat: expected fmpy"
                )))
            }
        },
        constant_step,
        non_finite: non_finite_named(nan)?,
        interface,
        solver,
        record_events,
        step_of,
        scenario,
        real_time,
        loops,
        ..RunSpec::new(system)
    };
    let mut outcome = py.detach(move || run_spec(spec, out)).map_err(error)?;
    if let Some(e) = outcome.packed.interrupted.take() {
        return Err(e);
    }
    let names: Vec<String> = std::iter::once("time".to_string())
        .chain(outcome.packed.columns.names.iter().cloned())
        .collect();
    let formats = outcome.packed.formats();
    let bytes = &outcome.packed.bytes;
    let data = PyByteArray::new(py, bytes);
    debug_assert_eq!(
        bytes.len() as u64,
        outcome.packed.rows * outcome.packed.itemsize as u64
    );
    (
        names,
        formats,
        data,
        outcome.warnings,
        outcome.failure,
        outcome.ended,
        outcome
            .stats
            .map(|s| (s.steps, s.rejected, s.do_step_calls, s.min_step, s.max_step)),
        outcome.real_time.map(|r| r.achieved),
    )
        .into_pyobject(py)
        .map(|t| t.into_any())
}

fn parameter_value<'py>(py: Python<'py>, value: &ParameterValue) -> PyResult<Bound<'py, PyAny>> {
    Ok(match value {
        ParameterValue::Real { value, .. } => value.into_pyobject(py)?.into_any(),
        ParameterValue::Integer(v) => v.into_pyobject(py)?.into_any(),
        ParameterValue::Boolean(v) => v.into_pyobject(py)?.to_owned().into_any(),
        ParameterValue::String(v) => v.into_pyobject(py)?.into_any(),
    })
}

fn parameter_set<'py>(py: Python<'py>, set: &ParameterSet) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for p in &set.parameters {
        d.set_item(&p.name, parameter_value(py, &p.value)?)?;
    }
    Ok(d)
}

/// One component as `cosim info` shows it: its model and every variable.
fn component<'py>(
    py: Python<'py>,
    name: &str,
    source: &str,
    fmu: &Described,
) -> PyResult<Bound<'py, PyDict>> {
    let md = fmu.description();
    let d = PyDict::new(py);
    d.set_item("name", name)?;
    d.set_item("source", source)?;
    d.set_item("model", &md.model_name)?;
    d.set_item("fmi_version", &md.fmi_version)?;
    d.set_item("model_identifier", fmu.model_identifier())?;
    d.set_item("guid", &md.guid)?;
    let experiment = md.default_experiment.as_ref();
    let e = PyDict::new(py);
    e.set_item("start", experiment.and_then(|e| e.start_time))?;
    e.set_item("stop", experiment.and_then(|e| e.stop_time))?;
    e.set_item("step", experiment.and_then(|e| e.step_size))?;
    e.set_item("tolerance", experiment.and_then(|e| e.tolerance))?;
    d.set_item("default_experiment", e)?;
    d.set_item("warnings", fmu.warnings().to_vec())?;
    d.set_item("platforms", fmu.platforms.clone())?;
    match &fmu.binary {
        Ok(binary) => d.set_item("binary", binary.display().to_string())?,
        Err(why) => {
            d.set_item("binary", py.None())?;
            d.set_item("binary_problem", why)?;
        }
    }
    d.set_item(
        "interfaces",
        fmu.interfaces.iter().map(|i| i.kind).collect::<Vec<_>>(),
    )?;
    // In the words of the FMU's own FMI version: a 3.0 `Int8` stays `Int8`.
    let variables = PyList::empty(py);
    for v in &fmu.variables {
        let var = PyDict::new(py);
        var.set_item("name", &v.name)?;
        var.set_item("value_reference", v.value_reference)?;
        var.set_item("causality", &v.causality)?;
        var.set_item("variability", &v.variability)?;
        var.set_item("initial", v.initial.as_deref())?;
        var.set_item("type", v.type_name)?;
        var.set_item("declared_type", v.declared_type.as_deref())?;
        var.set_item("unit", v.unit.as_deref())?;
        var.set_item("start", v.start.as_deref())?;
        let dimensions = PyList::empty(py);
        for dim in &v.dimensions {
            match dim {
                DimensionFacts::Fixed(n) => dimensions.append(*n)?,
                DimensionFacts::Parameter { name: Some(n), .. } => dimensions.append(n)?,
                DimensionFacts::Parameter {
                    value_reference, ..
                } => dimensions.append(*value_reference)?,
                DimensionFacts::Unspecified => dimensions.append(py.None())?,
            }
        }
        var.set_item("dimensions", dimensions)?;
        var.set_item("description", v.description.as_deref())?;
        var.set_item("aliases", v.aliases.clone())?;
        variables.append(var)?;
    }
    d.set_item("variables", variables)?;
    Ok(d)
}

/// `cosim info` as a dict: the system's name and default experiment, its components with
/// their variables, its connections (`from` and `to` as `instance.variable`) and its
/// parameter sets (name to `{parameter: value}`). A single FMU is a system of one
/// component named as a run names its instance: by its modelIdentifier.
#[pyfunction]
fn info<'py>(py: Python<'py>, system: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    if !system.exists() {
        return Err(error(format!(
            "{}: no such file or directory",
            system.display()
        )));
    }
    // From the archives alone and leniently, as the command line: a description is worth
    // reading where a run would need --lenient or no library would load here.
    let out = PyDict::new(py);
    out.set_item("path", system.display().to_string())?;
    let components = PyList::empty(py);
    let connections = PyList::empty(py);
    let sets = PyDict::new(py);
    if is_fmu(&system) {
        let path = system.clone();
        let fmu = py
            .detach(move || Fmu::describe(&path, &path))
            .map_err(error)?;
        out.set_item("system", &fmu.description().model_name)?;
        out.set_item("kind", "fmu")?;
        // The component is named as a run names the instance: by its modelIdentifier.
        let instance = fmu.model_identifier().to_string();
        components.append(component(
            py,
            &instance,
            &system.display().to_string(),
            &fmu,
        )?)?;
    } else {
        let path = system.clone();
        let (ssp, fmus) = py
            .detach(move || -> Result<_, String> {
                let ssp = Ssp::open(&path).map_err(|e| e.to_string())?;
                let mut fmus = Vec::new();
                for c in &ssp.ssd.system.components {
                    let fmu_path = ssp
                        .resource_path(&c.source, &format!("component `{}`", c.name))
                        .map_err(|e| e.to_string())?;
                    fmus.push(
                        Fmu::describe(&fmu_path, &ssp.shown_path(&fmu_path))
                            .map_err(|e| e.to_string())?,
                    );
                }
                Ok((ssp, fmus))
            })
            .map_err(error)?;
        let ssd = &ssp.ssd;
        out.set_item("system", &ssd.system.name)?;
        out.set_item("kind", "ssp")?;
        let e = PyDict::new(py);
        e.set_item("start", ssd.default_experiment.and_then(|e| e.start_time))?;
        e.set_item("stop", ssd.default_experiment.and_then(|e| e.stop_time))?;
        out.set_item("default_experiment", e)?;
        for (c, fmu) in ssd.system.components.iter().zip(&fmus) {
            components.append(component(py, &c.name, &c.source, fmu)?)?;
        }
        for c in &ssd.system.connections {
            let end = |element: &Option<String>, connector: &str| match element {
                Some(e) => format!("{e}.{connector}"),
                None => connector.to_string(),
            };
            let d = PyDict::new(py);
            d.set_item("from", end(&c.start_element, &c.start_connector))?;
            d.set_item("to", end(&c.end_element, &c.end_connector))?;
            connections.append(d)?;
        }
        for s in &ssp.parameter_sets {
            sets.set_item(&s.set.name, parameter_set(py, &s.set)?)?;
        }
        // The FMUs' files live in the SSP's unpacked directory: they go first.
        drop(fmus);
        drop(ssp);
    }
    out.set_item("components", components)?;
    out.set_item("connections", connections)?;
    out.set_item("parameter_sets", sets)?;
    Ok(out)
}

/// `cosim validate` as a list: every problem found, one line each, as the command line
/// writes them (without the count); empty when there is none.
#[pyfunction]
fn validate(py: Python<'_>, path: PathBuf) -> PyResult<Vec<String>> {
    if !path.exists() {
        return Err(error(format!(
            "{}: no such file or directory",
            path.display()
        )));
    }
    Ok(py.detach(move || master::validate::validate(&path)))
}

/// A run of a sweep as Python gets it: its metrics, or why it failed.
type Outcome = (Option<Vec<f64>>, Option<String>);

/// A sweep made ready once: its runs planned, its system loaded and checked. A Dask worker
/// keeps one per sweep and runs batch after batch of its runs on it.
#[pyclass(frozen, module = "cosim._cosim")]
struct Sweep {
    prepared: PreparedSweep,
}

#[pymethods]
impl Sweep {
    /// The sweep of these arguments, given as `cosim sweep`'s flags would give them
    /// (`grid` and `random` as `NAME=...` texts, `params` as `NAME=VALUE`), judged as the
    /// command line judges them.
    #[new]
    #[pyo3(signature = (system, grid, random, samples, seed, stop, step, start,
                        parameter_set, params, algorithm, threads, torque, error_columns, metrics,
                        settling_band, rms_from, input, extrapolation, adaptive, atol, min_step,
                        max_step, tolerance, constant_step, nan, interface_type, solver,
                        step_of, scenario, loop_solver, loop_tolerance, max_loop_iterations,
                        loop_relaxation))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        system: PathBuf,
        grid: Vec<String>,
        random: Vec<String>,
        samples: usize,
        seed: u64,
        stop: Option<f64>,
        step: Option<f64>,
        start: Option<f64>,
        parameter_set: Option<String>,
        params: Vec<String>,
        algorithm: String,
        threads: Option<usize>,
        torque: Option<Vec<String>>,
        error_columns: Option<Vec<String>>,
        metrics: Vec<String>,
        settling_band: f64,
        rms_from: f64,
        input: Option<PathBuf>,
        extrapolation: &str,
        adaptive: Option<f64>,
        atol: Option<f64>,
        min_step: Option<f64>,
        max_step: Option<f64>,
        tolerance: Option<f64>,
        constant_step: bool,
        nan: &str,
        interface_type: Option<String>,
        solver: Option<String>,
        step_of: Vec<(String, f64)>,
        scenario: Option<PathBuf>,
        loop_solver: &str,
        loop_tolerance: Option<f64>,
        max_loop_iterations: Option<u32>,
        loop_relaxation: Option<f64>,
    ) -> PyResult<Sweep> {
        let loops = loop_settings(
            loop_solver,
            loop_tolerance,
            max_loop_iterations,
            loop_relaxation,
        )?;
        let algorithm = algorithm_named(&algorithm)?;
        let extrapolation = extrapolation_order(extrapolation)?;
        let non_finite = non_finite_named(nan)?;
        let interface = interface_type
            .map(|name| name.parse::<Interface>().map_err(error))
            .transpose()?;
        let solver = solver
            .map(|name| name.parse::<SolverKind>().map_err(error))
            .transpose()?;
        py.detach(move || -> Result<Sweep, String> {
            let design = Design {
                grid: grid
                    .iter()
                    .map(|g| parse_grid(g))
                    .collect::<Result<_, _>>()?,
                random: random
                    .iter()
                    .map(|r| parse_random(r))
                    .collect::<Result<_, _>>()?,
                samples,
                seed,
            };
            let spec = SweepSpec {
                base: RunSpec {
                    parameter_set,
                    params,
                    start,
                    stop,
                    step,
                    tolerance,
                    algorithm,
                    extrapolation,
                    adaptive: AdaptiveSpec::given(adaptive, atol, min_step, max_step),
                    input: input.into(),
                    constant_step,
                    non_finite,
                    interface,
                    solver,
                    step_of,
                    scenario,
                    loops,
                    ..RunSpec::new(system)
                },
                design,
                metrics: MetricSpec::from_flags(
                    torque,
                    error_columns,
                    &metrics,
                    settling_band,
                    rms_from,
                )?,
                threads,
            };
            let plan = spec.plan().map_err(|e| e.to_string())?;
            let prepared = spec.prepare(plan).map_err(|e| e.to_string())?;
            Ok(Sweep { prepared })
        })
        .map_err(error)
    }

    /// The swept parameters, grid axes first.
    #[getter]
    fn names(&self) -> Vec<String> {
        self.prepared.plan.names.clone()
    }

    /// The metric columns, in the results' order.
    #[getter]
    fn metric_names(&self) -> Vec<String> {
        self.prepared.plan.metrics.names()
    }

    /// Every run's parameter values, in run order.
    #[getter]
    fn runs(&self) -> Vec<Vec<f64>> {
        self.prepared.plan.runs.clone()
    }

    /// The worker threads the command line would use (`threads`, else every core).
    #[getter]
    fn threads(&self) -> usize {
        self.prepared.plan.threads
    }

    /// Runs the runs `indices` on `threads` threads (default: the sweep's) and returns,
    /// per index in the order given, its metrics or why it failed.
    #[pyo3(signature = (indices, threads=None))]
    fn run(
        &self,
        py: Python<'_>,
        indices: Vec<usize>,
        threads: Option<usize>,
    ) -> PyResult<Vec<Outcome>> {
        let threads = threads.unwrap_or(self.prepared.plan.threads).max(1);
        py.detach(|| -> Result<_, String> {
            let mut results: Vec<Option<Result<Vec<f64>, String>>> = vec![None; indices.len()];
            let positions: std::collections::HashMap<usize, usize> =
                indices.iter().enumerate().map(|(p, &i)| (i, p)).collect();
            self.prepared
                .run(&indices, threads, &mut |index, result| {
                    if let Some(&at) = positions.get(&index) {
                        results[at] = Some(result.metrics);
                    }
                })
                .map_err(|e| e.to_string())?;
            Ok(results
                .into_iter()
                .map(|r| match r {
                    Some(Ok(m)) => (Some(m), None),
                    Some(Err(e)) => (None, Some(e)),
                    // As `cosim sweep` writes a run no worker finished.
                    None => (None, Some("the worker running it stopped".to_string())),
                })
                .collect())
        })
        .map_err(error)
    }
}

/// The child's side of `isolate=True`: the `cosim-slave-host` script calls it as the
/// command line's `slave-host` runs, serving one instance to the master over the pipes and
/// shared memory it inherited, until the master closes its stdin.
#[pyfunction]
#[pyo3(signature = (fmu, name, logging_on, verbose, model_exchange=None))]
fn slave_host(
    py: Python<'_>,
    fmu: PathBuf,
    name: String,
    logging_on: bool,
    verbose: bool,
    model_exchange: Option<String>,
) -> PyResult<()> {
    let options = InstanceOptions {
        logging_on,
        verbose,
    };
    let model_exchange = model_exchange
        .map(|text| Integration::from_arg(&text))
        .transpose()
        .map_err(error)?;
    py.detach(|| master::isolation::host_with(&fmu, &name, &options, model_exchange))
        .map_err(|message| error(format!("slave-host `{name}`: {message}")))
}

#[pymodule]
fn _cosim(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("Error", m.py().get_type::<Error>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(info, m)?)?;
    m.add_function(wrap_pyfunction!(validate, m)?)?;
    m.add_function(wrap_pyfunction!(slave_host, m)?)?;
    m.add_class::<Sweep>()?;
    Ok(())
}
