//! `cosim run --compat fmpy`: the semantics of fmpy's `fmpy.ssp.simulate_ssp` (fmpy
//! 0.3.32, `fmpy/ssp/simulation.py`), reproduced so that its results can be checked bit
//! for bit against fmpy's own. It is not our semantics (docs/semantics.md); it differs in these
//! ways:
//!
//! - initialization: `setupExperiment(t0)` with no stop time, the parameters, then enter
//!   and exit initialization mode at once; no initial values are passed along the
//!   connections: every connector starts at 0.0;
//! - coupling: Jacobi. Before each step every input connector is set from the value its
//!   connector holds (0.0 at first, then the connected output as read after the previous
//!   step); then every component steps, then every output is read;
//! - time: `time = t0; while time < stop { ...; time += h }`, the sum accumulating its
//!   rounding, so the number of steps and the communication points need not be those of
//!   `t0 + k h` (10 s in steps of 1e-3 gives 10001 steps, the last from 9.999999999999897);
//! - rows: one per step, none for t0 before the first; each stamped with the step's start
//!   time and holding the values after the step: outputs as read after it, an input
//!   connector the value it will receive at the next step;
//! - columns: the SSD's connectors in document order, inputs included (`plant.tau1`,
//!   `plant.tau_d1`, ..., `controller.q1`, ...), named `instance.connector`;
//! - an input connector with no connection: fmpy 0.3.32's `get_connections`
//!   (`fmpy/ssp/ssd.py`) keeps the start of the previous connection it found (a variable
//!   left over from its loop), so such a connector is wired to the source of the input
//!   connector before it in document order (ArmControl's `plant.tau_d1` and
//!   `plant.tau_d2` receive `controller.tau2`), and fmpy fails outright when the first
//!   input connector has no connection. This mode wires it the same way, because it
//!   reproduces what fmpy computes; the cross-check test shows fmpy doing it.
//!
//! fmpy ignores the SSD's own parameter bindings (it applies only the `parameter_set`
//! it is given); `cosim` refuses `--compat fmpy` for an SSD that has some rather than
//! produce results fmpy would not.

use crate::results::Columns;
use crate::slave::{Slave, SlaveError, StepOutcome};
use crate::ssp::{ConnectorKind, Ssp};
use crate::system::{Carrier, System, VarRef};

use crate::algorithm::{Completed, Observer, Plan, RunError, Slot, Values};

/// What `--compat fmpy` needs of the SSD beyond the resolved system: its connectors.
#[derive(Debug)]
pub struct FmpyLayout {
    /// The recorded columns (fmpy's connectors, in its order).
    pub columns: Columns,
    /// Per component, the real input connectors with no connection that fmpy wires to a
    /// stale source (see the module documentation), with the slots of those sources.
    stale: Vec<(usize, Vec<u32>, Vec<usize>)>,
}

impl FmpyLayout {
    pub fn new(ssp: &Ssp, system: &System, plan: &Plan) -> Result<FmpyLayout, String> {
        if !ssp.bindings.is_empty() {
            return Err(format!(
                "{}: --compat fmpy: the SSD has parameter bindings, which fmpy's simulate_ssp \
                 ignores; remove them or run without --compat",
                ssp.origin.display()
            ));
        }
        let mut columns = Columns {
            names: Vec::new(),
            slots: Vec::new(),
        };
        let mut stale = Vec::new();
        // The source of the last input connector fmpy found a connection for.
        let mut last_source: Option<Slot> = None;
        for (c, ssd_component) in ssp.ssd.system.components.iter().enumerate() {
            let component = system
                .components
                .get(c)
                .filter(|k| k.name == ssd_component.name)
                .ok_or_else(|| {
                    format!(
                        "--compat fmpy: component `{}` not in the system",
                        ssd_component.name
                    )
                })?;
            let (mut vrs, mut sources) = (Vec::new(), Vec::new());
            for connector in &ssd_component.connectors {
                let name = format!("{}.{}", component.name, connector.name);
                let variable =
                    component
                        .model
                        .variable_index(&connector.name)
                        .ok_or_else(|| {
                            format!("--compat fmpy: connector {name} is no variable of its model")
                        })?;
                let r = VarRef {
                    component: c,
                    variable,
                };
                let input = connector.kind == ConnectorKind::Input;
                let slot = match (plan.slot(system, r), last_source) {
                    (Some(slot), _) => {
                        if input {
                            last_source = Some(slot);
                        }
                        slot
                    }
                    (None, Some(source)) if input => {
                        let v = system.variable(r);
                        if v.var_type.carrier() != Some(source.carrier)
                            || source.carrier != Carrier::Real
                        {
                            return Err(format!(
                                "--compat fmpy: the unconnected input connector {name} would \
                                 receive a value of another type in fmpy"
                            ));
                        }
                        vrs.push(v.value_reference);
                        sources.push(source.index);
                        source
                    }
                    (None, None) if input => {
                        return Err(format!(
                            "--compat fmpy: the input connector {name} has no connection and \
                             no connected input precedes it; fmpy 0.3.32 fails on such an SSD"
                        ))
                    }
                    (None, _) => {
                        return Err(format!(
                            "--compat fmpy: connector {name} is neither an output nor an input"
                        ))
                    }
                };
                columns.names.push(name);
                columns.slots.push(slot);
            }
            if !vrs.is_empty() {
                stale.push((c, vrs, sources));
            }
        }
        Ok(FmpyLayout { columns, stale })
    }
}

/// Runs `system` as fmpy's `simulate_ssp(ssp, start, stop, step, parameter_set)` would,
/// recording into `observer` rows laid out by `layout.columns`.
pub fn run_fmpy(
    system: &System,
    slaves: &mut [Box<dyn Slave>],
    layout: &FmpyLayout,
    (start, stop, step): (f64, f64, f64),
    observer: &mut dyn Observer,
) -> Result<Completed, RunError> {
    if !start.is_finite() {
        return Err(crate::algorithm::ExperimentError::Start(start).into());
    }
    if !(step.is_finite() && step > 0.0) {
        return Err(crate::algorithm::ExperimentError::Step(step).into());
    }
    if !(stop.is_finite() && stop > start) {
        return Err(crate::algorithm::ExperimentError::Stop { start, stop }.into());
    }
    if slaves.len() != system.components.len() {
        return Err(RunError::SlaveCount {
            file: system.file.clone(),
            expected: system.components.len(),
            given: slaves.len(),
        });
    }
    let mut plan = Plan::new(system);
    let mut values: Values = plan.template.clone();
    let mut buffers: Vec<Vec<f64>> = layout
        .stale
        .iter()
        .map(|(_, vrs, _)| vec![0.0; vrs.len()])
        .collect();
    let mut rows = 0u64;
    let mut steps = 0u64;
    let result = (|| {
        let at =
            |time: f64, rows: u64| move |source: SlaveError| RunError::Slave { time, rows, source };
        for (slave, component) in slaves.iter_mut().zip(&system.components) {
            initialize_one(slave.as_mut(), component, start).map_err(at(start, 0))?;
        }
        let mut time = start;
        while time < stop {
            for ((c, vrs, sources), buffer) in layout.stale.iter().zip(&mut buffers) {
                for (b, &s) in buffer.iter_mut().zip(sources) {
                    *b = values.real[s];
                }
                slaves[*c].set_real(vrs, buffer).map_err(at(time, rows))?;
            }
            plan.set_all(slaves, &values).map_err(at(time, rows))?;
            for slave in slaves.iter_mut() {
                // fmpy's simulate_ssp has no normal end: FMU2Slave.doStep raises on the
                // discard and the simulation fails.
                if let StepOutcome::Terminated { .. } =
                    slave.do_step(time, step).map_err(at(time, rows))?
                {
                    return Err(at(time, rows)(SlaveError {
                        slave: slave.name().to_string(),
                        call: "fmi2DoStep",
                        status: "fmi2Discard".into(),
                        message: "the FMU ended the simulation (fmi2Terminated), which \
                                  fmpy's simulate_ssp treats as a failure"
                            .into(),
                    }));
                }
            }
            steps += 1;
            plan.get_all(slaves, &mut values).map_err(at(time, rows))?;
            observer
                .record(time, &values)
                .map_err(|source| RunError::Observer { time, rows, source })?;
            rows += 1;
            time += step;
        }
        for slave in slaves.iter_mut() {
            slave.terminate().map_err(at(time, rows))?;
        }
        Ok(Completed {
            rows,
            steps,
            ended: None,
        })
    })();
    if let Err(RunError::Slave { source, .. }) = &result {
        let failed = source.slave.clone();
        for slave in slaves.iter_mut().filter(|s| s.name() != failed) {
            let _ = slave.terminate();
        }
    }
    result
}

/// fmpy's `instantiate_fmu` after `instantiate()`: setupExperiment with the start time
/// only, the parameters, enter and exit initialization mode. The parameters go in one
/// call per type, as in the default mode (fmpy sets them one by one: the same values).
fn initialize_one(
    slave: &mut dyn Slave,
    component: &crate::system::Component,
    start: f64,
) -> Result<(), SlaveError> {
    slave.setup_experiment(None, start, None)?;
    crate::algorithm::set_parameters(slave, component)?;
    slave.enter_initialization_mode()?;
    slave.exit_initialization_mode()
}
