//! Building and packaging the FMUs: release cdylibs, the model description generated from
//! the same variable table the binary was compiled from, zipped reproducibly.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use model_description::fmi3::ModelDescription3;
use model_description::table::ModelTable;
use model_description::ModelDescription;
use zip::write::SimpleFileOptions;

use crate::{cargo, root, run, TaskResult};

/// The FMI version an FMU is packaged for: which description, and where the binary goes.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Fmi {
    V2,
    V3,
}

impl Fmi {
    fn description(self, table: &ModelTable) -> Result<String, String> {
        match self {
            Fmi::V2 => ModelDescription::from_table(table).and_then(|d| d.to_xml()),
            Fmi::V3 => ModelDescription3::from_table(table).and_then(|d| d.to_xml()),
        }
        .map_err(|e| format!("model description of {}: {e}", table.model_identifier))
    }

    /// The platform directory under `binaries/`: FMI 3.0 names platforms by tuple.
    fn platform(self) -> &'static str {
        match self {
            Fmi::V2 => "linux64",
            Fmi::V3 => "x86_64-linux",
        }
    }
}

/// One FMU to build: its cdylib package, the library name cargo gives the binary, its table,
/// and the FMI version of the binary.
struct FmuCrate {
    package: &'static str,
    library: &'static str,
    table: &'static ModelTable,
    test_only: bool,
    fmi: Fmi,
}

fn fmu_crates() -> Vec<FmuCrate> {
    let mut list = vec![
        FmuCrate {
            package: "two-link-arm-fmu",
            library: "two_link_arm",
            table: &plant_fmu::fmu::TABLE,
            test_only: false,
            fmi: Fmi::V2,
        },
        FmuCrate {
            package: "backstepping-smc-fmu",
            library: "backstepping_smc",
            table: &controller::fmu::TABLE,
            test_only: false,
            fmi: Fmi::V2,
        },
        FmuCrate {
            package: "two-link-arm-fmu3",
            library: "two_link_arm_fmi3",
            table: &plant_fmu::fmu::TABLE,
            test_only: false,
            fmi: Fmi::V3,
        },
        FmuCrate {
            package: "backstepping-smc-fmu3",
            library: "backstepping_smc_fmi3",
            table: &controller::fmu::TABLE,
            test_only: false,
            fmi: Fmi::V3,
        },
    ];
    for (package, library, table) in [
        ("dahlquist-fmu", "dahlquist", &test_models::DAHLQUIST_TABLE),
        (
            "feedthrough-fmu",
            "feedthrough",
            &test_models::FEEDTHROUGH_TABLE,
        ),
        ("cubic-fmu", "cubic", &test_models::CUBIC_TABLE),
        ("faulty-fmu", "faulty", &test_models::FAULTY_TABLE),
        ("rogue-fmu", "rogue", &test_models::ROGUE_TABLE),
    ] {
        list.push(FmuCrate {
            package,
            library,
            table,
            test_only: true,
            fmi: Fmi::V2,
        });
    }
    list.push(FmuCrate {
        package: "faulty-fmu3",
        library: "faulty_fmi3",
        table: &test_models::FAULTY_TABLE,
        test_only: true,
        fmi: Fmi::V3,
    });
    list
}

pub fn fmu_dir() -> PathBuf {
    root().join("target").join("fmu")
}

pub fn fmus() -> TaskResult {
    let crates = fmu_crates();
    let mut build = cargo();
    build.args(["build", "--release"]);
    for c in &crates {
        build.args(["-p", c.package]);
    }
    run(build)?;
    let release = crate::target_dir()?.join("release");
    for c in &crates {
        let dir = match (c.test_only, c.fmi) {
            (true, Fmi::V2) => fmu_dir().join("test"),
            (true, Fmi::V3) => fmu_dir().join("test").join("fmi3"),
            (false, Fmi::V2) => fmu_dir(),
            (false, Fmi::V3) => fmu_dir().join("fmi3"),
        };
        fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        let binary = release.join(format!("lib{}.so", c.library));
        let out = dir.join(format!("{}.fmu", c.table.model_identifier));
        write_fmu(c.table, c.fmi, &binary, &out)?;
        eprintln!("xtask: wrote {}", out.display());
    }
    write_system(&fmu_dir())?;
    write_system(&fmu_dir().join("fmi3"))
}

/// Writes the `.fmu` under a temporary name and renames it, so that an interrupted build never
/// leaves a file that looks like a complete FMU.
fn write_fmu(table: &ModelTable, fmi: Fmi, binary: &Path, out: &Path) -> TaskResult {
    let description = fmi.description(table)?;
    let so = fs::read(binary).map_err(|e| format!("cannot read {}: {e}", binary.display()))?;
    let partial = out.with_extension("fmu.partial");
    let result = (|| -> Result<(), String> {
        let file = fs::File::create(&partial)
            .map_err(|e| format!("cannot create {}: {e}", partial.display()))?;
        let mut zip = zip::ZipWriter::new(file);
        // A fixed timestamp keeps two builds of the same source byte-identical.
        let deflated = SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .last_modified_time(zip::DateTime::default())
            .unix_permissions(0o644);
        // The binary is stored, not deflated: every host unpacks it at every load, and
        // inflating ~600 KB was a quarter of a whole `cosim run`; the archive doubles to ~0.5 MB.
        let stored = deflated.compression_method(zip::CompressionMethod::Stored);
        let entries: [(String, &[u8], SimpleFileOptions); 2] = [
            (
                "modelDescription.xml".into(),
                description.as_bytes(),
                deflated,
            ),
            (
                format!("binaries/{}/{}.so", fmi.platform(), table.model_identifier),
                &so,
                stored,
            ),
        ];
        for (name, bytes, options) in entries {
            zip.start_file(name.as_str(), options)
                .and_then(|()| zip.write_all(bytes).map_err(Into::into))
                .map_err(|e| format!("cannot write {name} into {}: {e}", partial.display()))?;
        }
        zip.finish()
            .map_err(|e| format!("cannot finish {}: {e}", partial.display()))?;
        fs::rename(&partial, out).map_err(|e| format!("cannot rename to {}: {e}", out.display()))
    })();
    if result.is_err() {
        let _ = fs::remove_file(&partial);
    }
    result
}

/// `ArmControl.ssp` (docs/semantics.md, "The variables") in `dir`, over the FMUs already written
/// there (`target/fmu` for FMI 2.0, `target/fmu/fmi3` for FMI 3.0): the plant and the controller,
/// the closed loop, and one parameter set per paper experiment.
fn write_system(dir: &Path) -> TaskResult {
    use master::ssp::{
        Component, Connection, Connector, ConnectorKind, ConnectorType, DefaultExperiment,
        Parameter, ParameterSet, ParameterValue, System, SystemStructureDescription,
    };
    use model_description::table::{Causality, VariableType};

    let connect = |from: &str, out: &str, to: &str, input: &str| Connection {
        start_element: Some(from.to_owned()),
        start_connector: out.to_owned(),
        end_element: Some(to.to_owned()),
        end_connector: input.to_owned(),
    };
    let mut connections: Vec<Connection> = ["q1", "q2", "dq1", "dq2"]
        .iter()
        .map(|v| connect("plant", v, "controller", v))
        .collect();
    connections.extend(
        ["tau1", "tau2"]
            .iter()
            .map(|v| connect("controller", v, "plant", v)),
    );
    // Every output is listed (hosts record connectors), but only the inputs a connection
    // drives: fmpy 0.3.32 wires an input connector that has no connection to the source of
    // the connected input before it (its get_connections keeps a stale loop variable), which
    // would feed controller.tau2 into plant.tau_d1 and plant.tau_d2. Unlisted inputs keep
    // their start values in every host.
    let connectors = |name: &str, table: &ModelTable| -> Vec<Connector> {
        table
            .variables
            .iter()
            .filter_map(|v| {
                let driven = connections
                    .iter()
                    .any(|c| c.end_element.as_deref() == Some(name) && c.end_connector == v.name);
                let kind = match v.causality {
                    Causality::Input if driven => ConnectorKind::Input,
                    Causality::Output => ConnectorKind::Output,
                    _ => return None,
                };
                let connector_type = match v.variable_type {
                    VariableType::Real { unit, .. } => ConnectorType::Real {
                        unit: unit.map(str::to_owned),
                    },
                    VariableType::Integer { .. } => ConnectorType::Integer,
                    VariableType::Boolean { .. } => ConnectorType::Boolean,
                };
                Some(Connector {
                    name: v.name.to_owned(),
                    kind,
                    connector_type: Some(connector_type),
                })
            })
            .collect()
    };
    let component = |name: &str, table: &ModelTable| Component {
        name: name.to_owned(),
        source: format!("resources/{}.fmu", table.model_identifier),
        component_type: Some(master::ssp::FMU_MIME_TYPE.to_owned()),
        implementation: None,
        connectors: connectors(name, table),
        parameter_bindings: Vec::new(),
        step_size_hint: None,
    };
    let plant_table = &plant_fmu::fmu::TABLE;
    let controller_table = &controller::fmu::TABLE;
    let ssd = SystemStructureDescription {
        name: "ArmControl".into(),
        system: System {
            name: "ArmControl".into(),
            connectors: Vec::new(),
            parameter_bindings: Vec::new(),
            components: vec![
                component("plant", plant_table),
                component("controller", controller_table),
            ],
            connections,
        },
        default_experiment: Some(DefaultExperiment {
            start_time: Some(0.0),
            stop_time: Some(10.0),
        }),
    };
    let sets: Vec<(String, ParameterSet)> = controller::params::PARAMETER_SETS
        .iter()
        .map(|(name, values)| {
            let parameters = values
                .iter()
                .map(|(variable, value)| Parameter {
                    name: format!("controller.{variable}"),
                    value: match *value {
                        controller::ParameterValue::Real(x) => ParameterValue::Real {
                            value: x,
                            unit: None,
                        },
                        controller::ParameterValue::Integer(n) => ParameterValue::Integer(n),
                    },
                })
                .collect();
            (
                format!("{name}.ssv"),
                ParameterSet {
                    name: (*name).to_owned(),
                    parameters,
                },
            )
        })
        .collect();
    let set_refs: Vec<(&str, &ParameterSet)> = sets.iter().map(|(f, s)| (f.as_str(), s)).collect();
    let plant_fmu = dir.join("TwoLinkArm.fmu");
    let controller_fmu = dir.join("BacksteppingSMC.fmu");
    // The same system with the plant integrated by the master (its Model Exchange
    // interface), for comparing the two ways of running it (docs/semantics.md, "Model
    // Exchange").
    let mut with_me_plant = ssd.clone();
    with_me_plant.system.components[0].implementation =
        Some(master::importer::Interface::ModelExchange);
    for (name, ssd) in [
        ("ArmControl.ssp", &ssd),
        ("ArmControlME.ssp", &with_me_plant),
    ] {
        let out = dir.join(name);
        master::ssp::write_ssp(
            &out,
            ssd,
            &set_refs,
            &[
                ("TwoLinkArm.fmu", plant_fmu.as_path()),
                ("BacksteppingSMC.fmu", controller_fmu.as_path()),
            ],
        )
        .map_err(|e| e.to_string())?;
        eprintln!("xtask: wrote {}", out.display());
    }
    Ok(())
}
