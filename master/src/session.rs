//! Opening a system for a run: an SSP (or a single FMU) loaded, resolved against the FMUs'
//! model descriptions and validated, ready to instantiate. The `cosim` binary, the
//! benchmarks and the tests all start here, so they run exactly the same system.

use std::path::{Path, PathBuf};
use std::time::Duration;

use thiserror::Error;

pub use crate::importer::is_fmu;
use crate::importer::{Fmu, ImportError, InstanceOptions, Interface, LoadOptions};
use crate::isolation::{IsolationError, RemoteSlave};
use crate::slave::Slave;
use crate::ssp::{Ssp, SspError};
use crate::system::{
    ssp_assignments, Causality, ComponentModel, ComponentSpec, ParameterAssignment, System,
    SystemError, VarRef,
};

#[derive(Debug, Error)]
pub enum LoadError {
    #[error("{0}")]
    Usage(String),
    #[error(transparent)]
    Ssp(#[from] SspError),
    #[error(transparent)]
    System(Box<SystemError>),
    #[error(transparent)]
    Import(#[from] ImportError),
    #[error(transparent)]
    Isolation(#[from] IsolationError),
}

impl From<SystemError> for LoadError {
    fn from(e: SystemError) -> LoadError {
        LoadError::System(Box::new(e))
    }
}

/// How to open a system.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct OpenOptions {
    /// Accept what breaks a rule of the standard but does not keep the system from running
    /// (a model description's lenient-able rules, an input with neither a connection nor a
    /// start value), each reported once in [`LoadedSystem::warnings`].
    pub lenient: bool,
    /// The interface every FMU is run through; `None`: each FMU's default (Co-Simulation
    /// where it offers it).
    pub interface: Option<crate::importer::Interface>,
}

/// A validated system with the FMUs and files it runs on.
#[derive(Debug)]
pub struct LoadedSystem {
    pub system: System,
    /// One per component, in the system's component order.
    pub fmus: Vec<Fmu>,
    pub default_start: Option<f64>,
    pub default_stop: Option<f64>,
    /// A single FMU's DefaultExperiment stepSize; for an SSP, the components' stepSize
    /// when those that give one agree (see [`LoadedSystem::step`]).
    pub default_step: Option<f64>,
    /// Why an SSP has no default step although its components give one: they differ.
    pub step_conflict: Option<String>,
    /// Per component, the step its SSD's `osp:StepSizeHint` asks for (none for a single
    /// FMU).
    pub step_hints: Vec<Option<f64>>,
    /// What `--lenient` accepted, one line per rule broken (the system's own warnings,
    /// such as units that differ across a connection, are in `system.warnings`).
    pub warnings: Vec<String>,
    // Last: the SSP's unpacked files outlive the FMUs loaded from them.
    _ssp: Option<Ssp>,
}

/// FMPy's step for an interval `t` that nothing else sets one for (`fmpy.util.auto_interval`,
/// 0.3.32): the power of ten nearest to `t / 1000`, then times 2, 4 or 5 or halved, so that
/// `t` is about 500 to 1250 steps of a round size (1 s gives 0.002, 10 s 0.02, 3 s 0.005).
pub fn auto_interval(t: f64) -> f64 {
    // Rust's `round` takes halves away from zero where numpy's takes them to even: they
    // differ only where log10(t) is exactly n + 0.5, which no double t gives.
    let mut h = 10f64.powf(t.log10().round() - 3.0);
    let samples = t / h;
    if samples >= 2500.0 {
        h *= 5.0;
    } else if samples >= 2000.0 {
        h *= 4.0;
    } else if samples >= 1000.0 {
        h *= 2.0;
    } else if samples <= 200.0 {
        h /= 5.0;
    } else if samples <= 250.0 {
        h /= 4.0;
    } else if samples <= 500.0 {
        h /= 2.0;
    }
    h
}

impl LoadedSystem {
    /// Loads an SSP archive or directory, or a single FMU (a system of one component named
    /// after its model, with no connections). Parameters apply in this order: the SSD's
    /// own bindings, the named parameter set, then `params`.
    pub fn open(
        path: &Path,
        parameter_set: Option<&str>,
        params: &[ParameterAssignment],
    ) -> Result<LoadedSystem, LoadError> {
        LoadedSystem::open_with(path, parameter_set, params, OpenOptions::default())
    }

    /// [`LoadedSystem::open`] with options.
    pub fn open_with(
        path: &Path,
        parameter_set: Option<&str>,
        params: &[ParameterAssignment],
        options: OpenOptions,
    ) -> Result<LoadedSystem, LoadError> {
        let load = LoadOptions {
            lenient: options.lenient,
            interface: options.interface,
        };
        // Every front loads through here: the place to tidy what dead runs left behind.
        crate::scratch::remove_stale();
        if !path.exists() {
            return Err(LoadError::Usage(format!(
                "{}: no such file or directory",
                path.display()
            )));
        }
        if is_fmu(path) {
            if parameter_set.is_some() {
                return Err(LoadError::Usage(format!(
                    "{}: --parameter-set needs an SSP; a single FMU has no parameter sets",
                    path.display()
                )));
            }
            let mut fmu = Fmu::load_with(path, load)?;
            let params = take_structural(&mut fmu, params)?;
            let model = ComponentModel::from_model_description(fmu.description());
            let experiment = fmu.description().default_experiment.clone();
            // Named as FMPy and fmusim name it: the instance is the modelIdentifier.
            let spec = ComponentSpec {
                name: fmu.model_identifier().to_string(),
                source: path.display().to_string(),
                model,
                connectors: Vec::new(),
            };
            let system = System::resolve_single(
                &path.display().to_string(),
                spec,
                &params,
                options.lenient,
            )?;
            return Ok(LoadedSystem {
                system,
                warnings: fmu.warnings().to_vec(),
                fmus: vec![fmu],
                default_start: experiment.as_ref().and_then(|e| e.start_time),
                default_stop: experiment.as_ref().and_then(|e| e.stop_time),
                default_step: experiment.as_ref().and_then(|e| e.step_size),
                step_conflict: None,
                step_hints: vec![None],
                _ssp: None,
            });
        }
        let ssp = Ssp::open(path)?;
        if let (Some(first), false) = (ssp.unknown_elements.first(), options.lenient) {
            return Err(LoadError::Usage(format!(
                "{first}, which SSP 1.0 does not define (--lenient accepts it, as a warning)"
            )));
        }
        let mut assignments = ssp_assignments(&ssp, parameter_set).map_err(LoadError::Usage)?;
        assignments.extend(params.iter().cloned());
        let mut specs = Vec::new();
        let mut fmus: Vec<Fmu> = Vec::new();
        let mut sources: Vec<PathBuf> = Vec::new();
        for c in &ssp.ssd.system.components {
            let fmu_path = ssp.resource_path(&c.source, &format!("component `{}`", c.name))?;
            // The SSD's implementation is the component's own choice; --interface-type
            // decides for those that leave it to the master.
            let load = LoadOptions {
                interface: c.implementation.or(load.interface),
                ..load
            };
            let shown = ssp.shown_path(&fmu_path);
            let mut fmu = Fmu::load_shown(&fmu_path, &shown, load)?;
            // Components of one source share its library (an FMU stored in the SSP is
            // unpacked once, in place), unless the FMU forbids a second instance in it.
            if sources.contains(&fmu_path) && fmu.instantiable_once_per_process() {
                fmu = Fmu::load_private_shown(&fmu_path, &shown, load)?;
            }
            sources.push(fmu_path.clone());
            assignments = take_structural_of(&mut fmu, &c.name, assignments)?;
            specs.push(ComponentSpec {
                name: c.name.clone(),
                source: c.source.clone(),
                model: ComponentModel::from_model_description(fmu.description()),
                connectors: c.connectors.clone(),
            });
            fmus.push(fmu);
        }
        let label = ssp.label(crate::ssp::SSD_FILE);
        let system = System::resolve_with(
            &label,
            specs,
            &ssp.ssd.system.connections,
            &assignments,
            options.lenient,
        )?;
        let experiment = ssp.ssd.default_experiment;
        // SSP 1.0's DefaultExperiment has no step: the components' stepSize is the one
        // their authors meant, usable when they agree.
        let steps: Vec<(&str, f64)> = system
            .components
            .iter()
            .zip(&fmus)
            .filter_map(|(c, fmu)| {
                let step = fmu.description().default_experiment.as_ref()?.step_size?;
                Some((c.name.as_str(), step))
            })
            .collect();
        let (default_step, step_conflict) = match steps.split_first() {
            None => (None, None),
            Some(((first_name, first), rest)) => {
                match rest.iter().find(|(_, step)| step != first) {
                    None => (Some(*first), None),
                    Some((name, step)) => (
                        None,
                        Some(format!(
                            "{label}: no --step given, and the components' DefaultExperiment \
                             stepSize differ: {first} in `{first_name}`, {step} in `{name}`; \
                             give --step"
                        )),
                    ),
                }
            }
        };
        let warnings = ssp
            .unknown_elements
            .iter()
            .map(|e| format!("{e}: ignored with --lenient"))
            .chain(fmus.iter().flat_map(|f| f.warnings().iter().cloned()))
            .collect();
        let step_hints = system
            .components
            .iter()
            .map(|c| {
                let given = ssp.ssd.system.components.iter().find(|s| s.name == c.name);
                given.and_then(|s| s.step_size_hint)
            })
            .collect();
        Ok(LoadedSystem {
            step_hints,
            system,
            fmus,
            default_start: experiment.and_then(|e| e.start_time),
            default_stop: experiment.and_then(|e| e.stop_time),
            default_step,
            step_conflict,
            warnings,
            _ssp: Some(ssp),
        })
    }

    /// The communication step: `given`, else the default (a single FMU's DefaultExperiment
    /// stepSize, an SSP's components' when they agree); an error when the components'
    /// differ; `None` when there is none at all (the caller then picks one for the
    /// interval, [`auto_interval`]).
    pub fn step(&self, given: Option<f64>) -> Result<Option<f64>, LoadError> {
        match (given.or(self.default_step), &self.step_conflict) {
            (Some(step), _) => Ok(Some(step)),
            (None, Some(conflict)) => Err(LoadError::Usage(conflict.clone())),
            (None, None) => Ok(None),
        }
    }

    /// The relative tolerance for each component's `fmi2SetupExperiment`: `given` for
    /// every one, else each FMU's DefaultExperiment tolerance, else none.
    pub fn tolerances(&self, given: Option<f64>) -> Vec<Option<f64>> {
        self.fmus
            .iter()
            .map(|fmu| given.or_else(|| fmu.description().default_experiment.as_ref()?.tolerance))
            .collect()
    }

    /// What is recorded when no `--variables` are given: every output of every component;
    /// for a component that declares no outputs, its continuous states (the variables whose
    /// derivatives ModelStructure/Derivatives lists), else its local variables. String
    /// and Binary variables are left out, as fmpy leaves them out (`--variables` records
    /// them). In component order, then model order.
    pub fn default_variables(&self) -> Vec<VarRef> {
        let mut chosen = Vec::new();
        for (ci, (component, fmu)) in self.system.components.iter().zip(&self.fmus).enumerate() {
            let variables = &component.model.variables;
            let at = |variable: usize| VarRef {
                component: ci,
                variable,
            };
            let recordable = |&i: &usize| variables[i].var_type.carrier().is_some();
            let of = |causality: Causality| -> Vec<usize> {
                (0..variables.len())
                    .filter(|&i| variables[i].causality == causality)
                    .collect()
            };
            let outputs = of(Causality::Output);
            let picked: Vec<usize> = if !outputs.is_empty() {
                outputs
            } else {
                let md = fmu.description();
                let mut states: Vec<usize> = md
                    .model_structure
                    .derivatives
                    .iter()
                    .filter_map(|d| {
                        let derivative = md.variable_at(d.index)?;
                        let state = match &derivative.scalar_type {
                            model_description::ScalarType::Real(r) => r.derivative?,
                            _ => return None,
                        };
                        let position = usize::try_from(state).ok()?.checked_sub(1)?;
                        (position < variables.len()).then_some(position)
                    })
                    .collect();
                states.sort_unstable();
                states.dedup();
                if states.is_empty() {
                    of(Causality::Local)
                } else {
                    states
                }
            };
            chosen.extend(picked.into_iter().filter(recordable).map(at));
        }
        chosen
    }

    /// One fresh instance per component, named after it, ready for `algorithm::run`.
    pub fn instantiate(&self, options: &InstanceOptions) -> Result<Vec<Box<dyn Slave>>, LoadError> {
        let mut slaves: Vec<Box<dyn Slave>> = Vec::with_capacity(self.fmus.len());
        for (fmu, component) in self.fmus.iter().zip(&self.system.components) {
            slaves.push(fmu.instantiate_slave(&component.name, options)?);
        }
        Ok(slaves)
    }

    /// As [`LoadedSystem::instantiate`], but each instance in a child process of its own:
    /// `host` (the `cosim` binary) run as its `slave-host` command, and every call on it
    /// given at most `call_timeout` to answer (see [`crate::isolation`]).
    pub fn instantiate_isolated(
        &self,
        host: &Path,
        options: &InstanceOptions,
        call_timeout: Duration,
    ) -> Result<Vec<Box<dyn Slave>>, LoadError> {
        let mut slaves: Vec<Box<dyn Slave>> = Vec::with_capacity(self.fmus.len());
        for (fmu, component) in self.fmus.iter().zip(&self.system.components) {
            // The unpacked directory: the child loads the very files this process
            // validated, without unpacking the archive again.
            let root = fmu.archive().root();
            let model_exchange =
                (fmu.interface() == Interface::ModelExchange).then(|| fmu.integration());
            slaves.push(Box::new(
                RemoteSlave::spawn_with(
                    host,
                    root,
                    &component.name,
                    options,
                    model_exchange,
                    call_timeout,
                )?
                .speaking(fmu.version()),
            ));
        }
        Ok(slaves)
    }
}

/// Sets the FMI 3.0 structural parameters among a single FMU's `params` on the FMU itself
/// (they decide its arrays' sizes, so they come before its variables are known) and returns
/// the others. A name is bare or `instance.variable`, as for any parameter.
fn take_structural(
    fmu: &mut Fmu,
    params: &[ParameterAssignment],
) -> Result<Vec<ParameterAssignment>, LoadError> {
    let instance = fmu.model_identifier().to_owned();
    take_structural_named(fmu, &instance, params.to_vec(), true)
}

/// [`take_structural`] for the component `instance` of a system, whose assignments name
/// its variables `instance.variable` or are bound to it (an SSD's ParameterBinding).
fn take_structural_of(
    fmu: &mut Fmu,
    instance: &str,
    assignments: Vec<ParameterAssignment>,
) -> Result<Vec<ParameterAssignment>, LoadError> {
    take_structural_named(fmu, instance, assignments, false)
}

fn take_structural_named(
    fmu: &mut Fmu,
    instance: &str,
    params: Vec<ParameterAssignment>,
    bare_names: bool,
) -> Result<Vec<ParameterAssignment>, LoadError> {
    let prefix = format!("{instance}.");
    let mut structural = Vec::new();
    let mut rest = Vec::new();
    for p in &params {
        let bare = match &p.scope {
            Some(scope) if scope == instance => p.name.as_str(),
            Some(_) => {
                rest.push(p.clone());
                continue;
            }
            None => match p.name.strip_prefix(&prefix) {
                Some(bare) => bare,
                None if bare_names => p.name.as_str(),
                None => {
                    rest.push(p.clone());
                    continue;
                }
            },
        };
        if !fmu.is_structural_parameter(bare) {
            rest.push(p.clone());
            continue;
        }
        let text = match &p.value {
            crate::system::AssignedValue::Text(t) => t.clone(),
            crate::system::AssignedValue::Typed(crate::ssp::ParameterValue::Integer(n)) => {
                n.to_string()
            }
            crate::system::AssignedValue::Typed(other) => {
                return Err(LoadError::Usage(format!(
                    "{}: {bare}: a {} value is given for a structural parameter",
                    p.origin,
                    other.type_name()
                )))
            }
        };
        structural.retain(|(name, _): &(String, String)| name != bare);
        structural.push((bare.to_owned(), text));
    }
    fmu.set_structural_parameters(&structural)
        .map_err(LoadError::Usage)?;
    Ok(rest)
}

#[cfg(test)]
mod tests {
    use super::auto_interval;

    #[test]
    fn auto_interval_is_fmpys_to_the_bit() {
        // What fmpy 0.3.32's `fmpy.util.auto_interval(t)` returns, printed with repr, for
        // every branch the rule can take (x5, x4, x2, /2, as is; /4 and /5 would need fewer
        // than 250 steps, which rounding log10 never leaves: at least 10^2.5).
        let fmpy = [
            (0.001, 2e-06),
            (0.03, 5e-05),
            (0.25, 0.0005),
            (1.0, 0.002),
            (2.0, 0.004),
            (3.0, 0.005),
            (4.5, 0.005),
            (7.0, 0.01),
            (10.0, 0.02),
            (12.0, 0.02),
            (20.0, 0.04),
            (31.0, 0.05),
            (60.0, 0.1),
            (100.0, 0.2),
            (86400.0, 100.0),
        ];
        for (t, expected) in fmpy {
            let h: f64 = auto_interval(t);
            assert_eq!(
                h.to_bits(),
                f64::to_bits(expected),
                "t = {t}: {h} != {expected}"
            );
        }
    }
}
