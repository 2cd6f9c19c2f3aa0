//! An FMU ready to instantiate: its files, its parsed description and its loaded binary.

use std::path::Path;
use std::sync::Arc;

use model_description::{BaseType, Causality, ModelDescription, ScalarVariable};

use super::archive::FmuArchive;
use super::error::ImportError;
use super::facts::{self, InterfaceFacts, VariableFacts};
use super::fmi1::{
    Fmi1Instance, Fmi1Library, Fmi1MeInstance, Fmi1MeLibrary, Fmi1MeSetup, Fmi1Setup,
};
use super::fmi3::layout::Layout;
use super::fmi3::{Fmi3Instance, Fmi3Library};
use super::instance::{Instance, InstanceOptions};
use super::library::FmuLibrary;
use super::model_exchange::{Integration, MeModel, MeSlave};
use crate::slave::{FmiVersion, Slave};

/// A loaded FMU. Instances share its library; its unpacked files live as long as it does,
/// so drop the instances first (they hold the library, not the files, and FMUs read their
/// resources during instantiation and initialization, which is why this is the owner).
#[derive(Debug)]
pub struct Fmu {
    description: ModelDescription,
    /// The rules of the standard its description breaks that [`LoadOptions::lenient`]
    /// accepted, one line per rule.
    warnings: Vec<String>,
    model_identifier: String,
    /// The interface its instances are made for.
    interface: Interface,
    /// What its Model Exchange instances need ([`Interface::ModelExchange`] only).
    me_model: Option<MeModel>,
    /// How its Model Exchange instances are integrated.
    integration: Integration,
    binary: Binary,
    // Last: the temporary directory is deleted after the library is released.
    archive: FmuArchive,
}

/// The loaded binary, by FMI version.
#[derive(Debug)]
enum Binary {
    Fmi2(Arc<FmuLibrary>),
    /// An FMI 1.0 Co-Simulation FMU: its binary and what every instantiation passes.
    Fmi1 {
        library: Arc<Fmi1Library>,
        setup: Fmi1Setup,
    },
    /// An FMI 1.0 Model Exchange FMU (no `Implementation` element).
    Fmi1Me {
        library: Arc<Fmi1MeLibrary>,
        setup: Fmi1MeSetup,
    },
    /// An FMI 3.0 FMU: its binary and its variables laid out as the scalar elements that
    /// [`Fmu::description`] shows.
    Fmi3 {
        library: Arc<Fmi3Library>,
        layout: Arc<Layout>,
    },
}

/// An FMU as its archive describes it, read without loading its binary (`cosim info`): so a
/// Windows-only FMU, one whose library does not load or an ME-only one is still described.
#[derive(Debug)]
pub struct Described {
    description: ModelDescription,
    warnings: Vec<String>,
    model_identifier: String,
    /// The folders under `binaries/`, sorted.
    pub platforms: Vec<String>,
    /// The library this host would load, or why there is none for it.
    pub binary: Result<std::path::PathBuf, String>,
    /// The number of continuous states: FMI 1.0's `numberOfContinuousStates`, else the
    /// ModelStructure Derivatives.
    continuous_states: usize,
    /// The variables in the words of the FMU's own FMI version.
    pub variables: Vec<VariableFacts>,
    /// The interfaces the description declares (FMI 3.0's ScheduledExecution included).
    pub interfaces: Vec<InterfaceFacts>,
}

impl Described {
    /// The description, in FMI 2.0's types whatever the version (as [`Fmu::description`]).
    pub fn description(&self) -> &ModelDescription {
        &self.description
    }
    /// The rules of the standard it breaks that a lenient run accepts, one line each.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }
    /// The model identifier of the interface a run would use (Co-Simulation where offered).
    pub fn model_identifier(&self) -> &str {
        &self.model_identifier
    }
    /// The number of continuous states a Model Exchange run integrates.
    pub fn continuous_states(&self) -> usize {
        self.continuous_states
    }
}

/// How strictly to read an FMU, and as what.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LoadOptions {
    /// Accept a model description that breaks a rule of the standard which does not keep
    /// the FMU from running (see `ModelDescription::validate_lenient`), with one warning
    /// per rule broken ([`Fmu::warnings`]).
    pub lenient: bool,
    /// The interface to run it through; `None`: Co-Simulation where the FMU offers it,
    /// else Model Exchange.
    pub interface: Option<Interface>,
}

/// An FMI interface type (fmusim's `--interface-type`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interface {
    CoSimulation,
    ModelExchange,
}

impl Interface {
    /// The names every front parses.
    pub const NAMES: [&'static str; 2] = ["cs", "me"];

    pub fn name(self) -> &'static str {
        match self {
            Interface::CoSimulation => "cs",
            Interface::ModelExchange => "me",
        }
    }

    /// `given`, else Co-Simulation where the FMU offers it, else Model Exchange where it
    /// offers that (else Co-Simulation, whose absence is then the error).
    fn choose(given: Option<Interface>, cs: bool, me: bool) -> Interface {
        given.unwrap_or(if !cs && me {
            Interface::ModelExchange
        } else {
            Interface::CoSimulation
        })
    }
}

impl std::str::FromStr for Interface {
    type Err = String;
    fn from_str(s: &str) -> Result<Interface, String> {
        match s {
            "cs" => Ok(Interface::CoSimulation),
            "me" => Ok(Interface::ModelExchange),
            other => Err(format!(
                "unknown interface type `{other}`; the interface types are cs (Co-Simulation) \
                 and me (Model Exchange)"
            )),
        }
    }
}

/// A breach `--lenient` would accept, refused: the message says so.
#[derive(Debug)]
struct Lenientable(model_description::DescriptionError);

impl std::fmt::Display for Lenientable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} (--lenient accepts this)", self.0)
    }
}

impl std::error::Error for Lenientable {}

/// What a coupling needs to know of a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VariableInfo {
    pub value_reference: u32,
    /// The accessor type (`Enumeration` is read and written as `Integer`).
    pub base_type: BaseType,
    pub causality: Causality,
}

impl Fmu {
    /// Opens a `.fmu` file or an unpacked FMU directory, reads and validates its model
    /// description, and loads `binaries/linux64/<modelIdentifier>.so`.
    pub fn load(path: &Path) -> Result<Fmu, ImportError> {
        Fmu::load_with(path, LoadOptions::default())
    }

    /// [`Fmu::load`], leniently if `options` says so.
    pub fn load_with(path: &Path, options: LoadOptions) -> Result<Fmu, ImportError> {
        let archive = FmuArchive::open(path)?;
        let root = archive.root().to_path_buf();
        Fmu::from_archive(archive, options).map_err(|e| name_the_source(e, &root, path))
    }

    /// Reads the archive at `path` (a `.fmu` or an unpacked folder) and its model description
    /// of any version, leniently, without loading a library; errors name `shown`.
    pub fn describe(path: &Path, shown: &Path) -> Result<Described, ImportError> {
        Fmu::describe_archive(path, shown).map_err(|e| e.shown_from(path, shown))
    }

    fn describe_archive(path: &Path, shown_as: &Path) -> Result<Described, ImportError> {
        let archive = FmuArchive::open(path)?;
        let root = archive.root().to_path_buf();
        let described = (|| {
            let description_path = archive.model_description_path();
            let invalid =
                |source: model_description::DescriptionError| ImportError::ModelDescription {
                    path: description_path.clone(),
                    source: Box::new(source),
                };
            let xml = archive.read_model_description()?;
            let (description, issues, platform, identifier, states, variables, interfaces) =
                if model_description::fmi3::is_fmi3(&xml) {
                    let md = model_description::fmi3::ModelDescription3::from_xml(&xml)
                        .map_err(invalid)?;
                    let layout = Layout::new(&md).map_err(|message| ImportError::Fmi3Layout {
                        path: description_path.clone(),
                        message,
                    })?;
                    let states = layout.view.model_structure.derivatives.len();
                    let variables = facts::fmi3_variables(&md);
                    let interfaces = facts::fmi3_interfaces(&md);
                    (
                        layout.view,
                        Vec::new(),
                        "x86_64-linux",
                        None,
                        states,
                        variables,
                        interfaces,
                    )
                } else if model_description::fmi1::is_fmi1(&xml) {
                    let md = model_description::fmi1::ModelDescription1::from_xml(&xml)
                        .map_err(invalid)?;
                    // FMI 1.0 names the identifier once, for both interfaces.
                    let identifier = Some(md.model_identifier.clone());
                    let states = md.number_of_continuous_states as usize;
                    let variables = facts::fmi1_variables(&md);
                    // FMI 1.0 says Model Exchange by the absence of `Implementation`, which
                    // the view shows as no CoSimulation element.
                    let interfaces = vec![InterfaceFacts {
                        kind: if md.co_simulation.is_some() {
                            "CoSimulation"
                        } else {
                            "ModelExchange"
                        },
                        model_identifier: md.model_identifier.clone(),
                    }];
                    (
                        md.view,
                        Vec::new(),
                        "linux64",
                        identifier,
                        states,
                        variables,
                        interfaces,
                    )
                } else {
                    let mut md = ModelDescription::from_xml(&xml).map_err(invalid)?;
                    let issues = if md.co_simulation.is_none() && md.model_exchange.is_some() {
                        md.validate_lenient_model_exchange()
                    } else {
                        md.validate_lenient()
                    }
                    .map_err(invalid)?;
                    let states = md.model_structure.derivatives.len();
                    let variables = facts::fmi2_variables(&md);
                    let interfaces = facts::fmi2_interfaces(&md);
                    (md, issues, "linux64", None, states, variables, interfaces)
                };
            let model_identifier = identifier
                .or_else(|| {
                    description
                        .co_simulation()
                        .map(|cs| cs.model_identifier.clone())
                })
                .or_else(|| {
                    description
                        .model_exchange()
                        .map(|me| me.model_identifier.clone())
                })
                .unwrap_or_default();
            let binaries = archive.root().join("binaries");
            let mut platforms: Vec<String> = std::fs::read_dir(&binaries)
                .map(|entries| {
                    entries
                        .flatten()
                        .filter(|e| e.path().is_dir())
                        .map(|e| e.file_name().to_string_lossy().into_owned())
                        .collect()
                })
                .unwrap_or_default();
            platforms.sort();
            let binary = super::library::binary_path(archive.root(), platform, &model_identifier)
                .map(|p| shown_as.join(p.strip_prefix(archive.root()).unwrap_or(&p)))
                .map_err(|e| e.shown_from(archive.root(), shown_as).to_string());
            let shown = shown_as.join("modelDescription.xml");
            Ok(Described {
                warnings: lenient_warnings(&shown, &issues),
                description,
                model_identifier,
                platforms,
                binary,
                continuous_states: states,
                variables,
                interfaces,
            })
        })();
        described.map_err(|e| name_the_source(e, &root, path))
    }

    /// As [`Fmu::load_with`], with the errors naming `shown` where they would name `path`:
    /// for an FMU the master unpacked from an SSP, named as the user knows it.
    pub fn load_shown(path: &Path, shown: &Path, options: LoadOptions) -> Result<Fmu, ImportError> {
        Fmu::load_with(path, options).map_err(|e| e.shown_from(path, shown))
    }

    /// As [`Fmu::load_private`], with the errors naming `shown` (see [`Fmu::load_shown`]).
    pub fn load_private_shown(
        path: &Path,
        shown: &Path,
        options: LoadOptions,
    ) -> Result<Fmu, ImportError> {
        Fmu::load_private(path, options).map_err(|e| e.shown_from(path, shown))
    }

    /// As [`Fmu::load_with`], from a private copy when `path` is a directory: for a
    /// further instance of an FMU that [`Fmu::instantiable_once_per_process`] (a `.fmu`
    /// file is unpacked afresh at every load anyway).
    pub fn load_private(path: &Path, options: LoadOptions) -> Result<Fmu, ImportError> {
        let archive = FmuArchive::open_private(path)?;
        let root = archive.root().to_path_buf();
        Fmu::from_archive(archive, options).map_err(|e| name_the_source(e, &root, path))
    }

    /// Whether the FMU says one process may hold only one instance of it
    /// (`canBeInstantiatedOnlyOncePerProcess`): a second instance needs its own copy of
    /// the binary.
    pub fn instantiable_once_per_process(&self) -> bool {
        match self.interface {
            Interface::CoSimulation => self
                .description
                .co_simulation()
                .is_some_and(|cs| cs.can_be_instantiated_only_once_per_process),
            Interface::ModelExchange => self
                .description
                .model_exchange()
                .is_some_and(|me| me.can_be_instantiated_only_once_per_process),
        }
    }

    fn from_archive(archive: FmuArchive, options: LoadOptions) -> Result<Fmu, ImportError> {
        let description_path = archive.model_description_path();
        let xml = archive.read_model_description()?;
        if model_description::fmi3::is_fmi3(&xml) {
            return Fmu::from_archive3(archive, &xml, options.interface);
        }
        if model_description::fmi1::is_fmi1(&xml) {
            return Fmu::from_archive1(archive, &xml, options.interface);
        }
        let invalid = |source: model_description::DescriptionError| ImportError::ModelDescription {
            path: description_path.clone(),
            source: Box::new(source),
        };
        let mut description = ModelDescription::from_xml(&xml).map_err(invalid)?;
        let interface = Interface::choose(
            options.interface,
            description.co_simulation.is_some(),
            description.model_exchange.is_some(),
        );
        // Before `validate`, which also rejects this, for the error that says what to fix.
        let model_identifier = match interface {
            Interface::CoSimulation => description
                .co_simulation()
                .map(|cs| cs.model_identifier.clone())
                .ok_or_else(|| ImportError::NotCoSimulation {
                    path: description_path.clone(),
                })?,
            Interface::ModelExchange => description
                .model_exchange()
                .map(|me| me.model_identifier.clone())
                .ok_or_else(|| ImportError::NotModelExchange {
                    path: description_path.clone(),
                })?,
        };
        let mut issues = match interface {
            Interface::CoSimulation => description.validate_lenient(),
            Interface::ModelExchange => description.validate_lenient_model_exchange(),
        }
        .map_err(invalid)?;
        if !options.lenient && !issues.is_empty() {
            return Err(ImportError::ModelDescription {
                path: description_path,
                source: Box::new(Lenientable(issues.remove(0))),
            });
        }
        let shown = archive.source().join("modelDescription.xml");
        let warnings = lenient_warnings(&shown, &issues);
        let library = Arc::new(match interface {
            Interface::CoSimulation => FmuLibrary::load_from_fmu(archive.root(), &model_identifier),
            Interface::ModelExchange => {
                FmuLibrary::load_from_fmu_for_model_exchange(archive.root(), &model_identifier)
            }
        }?);
        let me_model = match interface {
            Interface::CoSimulation => None,
            Interface::ModelExchange => {
                library.model_exchange_functions()?;
                Some(me_model(&description, &shown)?)
            }
        };
        Ok(Fmu {
            description,
            warnings,
            model_identifier,
            interface,
            me_model,
            integration: Integration::default(),
            binary: Binary::Fmi2(library),
            archive,
        })
    }

    /// An FMI 3.0 FMU: its description read and laid out as scalar elements, its
    /// Co-Simulation binary loaded from `binaries/x86_64-linux/`.
    fn from_archive3(
        archive: FmuArchive,
        xml: &str,
        interface: Option<Interface>,
    ) -> Result<Fmu, ImportError> {
        let path = archive.model_description_path();
        let md = model_description::fmi3::ModelDescription3::from_xml(xml).map_err(|e| {
            ImportError::ModelDescription {
                path: path.clone(),
                source: Box::new(e),
            }
        })?;
        let interface = Interface::choose(
            interface,
            md.co_simulation.is_some(),
            md.model_exchange.is_some(),
        );
        let identifier = match (interface, &md.co_simulation, &md.model_exchange) {
            (Interface::CoSimulation, Some(cs), _) => Some(cs.model_identifier.clone()),
            (Interface::ModelExchange, _, Some(me)) => Some(me.model_identifier.clone()),
            (Interface::ModelExchange, _, None) => {
                return Err(ImportError::NotModelExchange { path })
            }
            (Interface::CoSimulation, None, _) => None,
        };
        let Some(model_identifier) = identifier else {
            let offers = match (&md.model_exchange, &md.scheduled_execution) {
                (Some(_), Some(_)) => "Model Exchange and Scheduled Execution",
                (Some(_), None) => "Model Exchange",
                (None, Some(_)) => "Scheduled Execution",
                (None, None) => "no interface at all",
            };
            return Err(ImportError::Fmi3NotCoSimulation {
                path,
                offers: offers.to_owned(),
            });
        };
        let layout = Layout::new(&md).map_err(|message| ImportError::Fmi3Layout {
            path: path.clone(),
            message,
        })?;
        let library = Arc::new(Fmi3Library::load_from_fmu(
            archive.root(),
            &model_identifier,
        )?);
        let me_model = match interface {
            Interface::CoSimulation => None,
            Interface::ModelExchange => {
                library.require(true)?;
                let shown = archive.source().join("modelDescription.xml");
                Some(me_model(&layout.view, &shown)?)
            }
        };
        Ok(Fmu {
            description: layout.view.clone(),
            warnings: Vec::new(),
            model_identifier,
            interface,
            me_model,
            integration: Integration::default(),
            binary: Binary::Fmi3 {
                library,
                layout: Arc::new(layout),
            },
            archive,
        })
    }

    /// An FMI 1.0 FMU: its description read and shown as the FMI 2.0 types
    /// (`model_description::fmi1`), its binary loaded from `binaries/linux64/` with the
    /// functions of the interface its description names (FMI 1.0 has one per FMU).
    fn from_archive1(
        archive: FmuArchive,
        xml: &str,
        interface: Option<Interface>,
    ) -> Result<Fmu, ImportError> {
        let path = archive.model_description_path();
        let md = model_description::fmi1::ModelDescription1::from_xml(xml).map_err(|e| {
            ImportError::ModelDescription {
                path: path.clone(),
                source: Box::new(e),
            }
        })?;
        let Some(cs) = &md.co_simulation else {
            if interface == Some(Interface::CoSimulation) {
                return Err(ImportError::Fmi1NotCoSimulation {
                    path: archive.source().to_owned(),
                });
            }
            return Fmu::from_archive1_me(archive, md);
        };
        if interface == Some(Interface::ModelExchange) {
            return Err(ImportError::Fmi1NotModelExchange {
                path: archive.source().to_owned(),
            });
        }
        let library = Arc::new(Fmi1Library::load_from_fmu(
            archive.root(),
            &md.model_identifier,
        )?);
        // FMI 1.0's example is `file:///C:/temp/MyFMU`, and FMPy passes the folder so: no
        // trailing slash, which FMUs that append `/resources/...` rely on.
        let location = super::archive::file_uri_of_dir(archive.root());
        let setup = Fmi1Setup {
            guid: md.view.guid.clone(),
            fmu_location: location.trim_end_matches('/').to_owned(),
            mime_type: cs.mime_type().to_owned(),
            can_interpolate_inputs: cs.capabilities.can_interpolate_inputs,
            max_output_derivative_order: cs.capabilities.max_output_derivative_order,
        };
        Ok(Fmu {
            model_identifier: md.model_identifier,
            description: md.view,
            warnings: Vec::new(),
            interface: Interface::CoSimulation,
            me_model: None,
            integration: Integration::default(),
            binary: Binary::Fmi1 { library, setup },
            archive,
        })
    }

    /// An FMI 1.0 Model Exchange FMU: its states and indicators are the root's counts,
    /// and it needs `fmiCompletedIntegratorStep` after every step and cannot save its
    /// state (FMI 1.0 has neither flag).
    fn from_archive1_me(
        archive: FmuArchive,
        md: model_description::fmi1::ModelDescription1,
    ) -> Result<Fmu, ImportError> {
        let library = Arc::new(Fmi1MeLibrary::load_model_exchange(
            archive.root(),
            &md.model_identifier,
        )?);
        let me_model = MeModel {
            states: md.number_of_continuous_states as usize,
            event_indicators: md.view.number_of_event_indicators.unwrap_or(0) as usize,
            needs_completed_integrator_step: true,
            can_save_state: false,
            discrete_real_inputs: discrete_real_inputs(&md.view),
        };
        let setup = Fmi1MeSetup {
            guid: md.view.guid.clone(),
        };
        Ok(Fmu {
            model_identifier: md.model_identifier,
            description: md.view,
            warnings: Vec::new(),
            interface: Interface::ModelExchange,
            me_model: Some(me_model),
            integration: Integration::default(),
            binary: Binary::Fmi1Me { library, setup },
            archive,
        })
    }

    /// Whose names messages about its calls use.
    pub fn version(&self) -> FmiVersion {
        match self.binary {
            Binary::Fmi1 { .. } | Binary::Fmi1Me { .. } => FmiVersion::Fmi1,
            Binary::Fmi2(_) => FmiVersion::Fmi2,
            Binary::Fmi3 { .. } => FmiVersion::Fmi3,
        }
    }

    /// The FMI version of the FMU: `"1.0"`, `"2.0"` or `"3.0"`.
    pub fn fmi_version(&self) -> &'static str {
        match self.binary {
            Binary::Fmi1 { .. } | Binary::Fmi1Me { .. } => "1.0",
            Binary::Fmi2(_) => "2.0",
            Binary::Fmi3 { .. } => "3.0",
        }
    }

    /// A new Co-Simulation instance named `name` of whichever FMI version the FMU is,
    /// behind the one interface the algorithms use.
    pub fn instantiate_slave(
        &self,
        name: &str,
        options: &InstanceOptions,
    ) -> Result<Box<dyn Slave>, ImportError> {
        if let Some(model) = &self.me_model {
            return self.instantiate_model_exchange(name, options, model);
        }
        match &self.binary {
            Binary::Fmi2(_) => Ok(Box::new(self.instantiate(name, options)?)),
            Binary::Fmi1 { .. } => Ok(Box::new(self.instantiate_fmi1(name, options)?)),
            // `from_archive1_me` gives every one of these an `me_model`.
            Binary::Fmi1Me { .. } => Err(ImportError::Fmi1NotCoSimulation {
                path: self.archive.source().to_owned(),
            }),
            Binary::Fmi3 { library, layout } => Fmi3Instance::instantiate(
                Arc::clone(library),
                Arc::clone(layout),
                name,
                &self.description.guid,
                &self.archive.resources_dir(),
                options,
            )
            .map(|instance| -> Box<dyn Slave> { Box::new(instance) })
            .map_err(|e| name_the_source(e, self.archive.root(), self.archive.source())),
        }
    }

    /// A Model Exchange instance of either version, with its solver.
    fn instantiate_model_exchange(
        &self,
        name: &str,
        options: &InstanceOptions,
        model: &MeModel,
    ) -> Result<Box<dyn Slave>, ImportError> {
        let named = |e| name_the_source(e, self.archive.root(), self.archive.source());
        match &self.binary {
            Binary::Fmi2(library) => {
                let instance = Instance::instantiate_as(
                    Arc::clone(library),
                    name,
                    &self.description.guid,
                    &self.resource_uri(),
                    options,
                    fmi2::abi::FMI2_MODEL_EXCHANGE,
                )
                .map_err(named)?;
                let mut instance = instance;
                instance.set_saves_state(
                    model.can_save_state && library.functions().get_fmu_state.is_some(),
                );
                Ok(Box::new(MeSlave::new(
                    instance,
                    model.clone(),
                    self.integration,
                )))
            }
            Binary::Fmi3 { library, layout } => {
                let instance = Fmi3Instance::instantiate_for(
                    Arc::clone(library),
                    Arc::clone(layout),
                    name,
                    &self.description.guid,
                    &self.archive.resources_dir(),
                    options,
                    true,
                )
                .map_err(named)?;
                Ok(Box::new(MeSlave::new(
                    instance,
                    model.clone(),
                    self.integration,
                )))
            }
            Binary::Fmi1Me { library, setup } => {
                let instance =
                    Fmi1MeInstance::instantiate(Arc::clone(library), name, setup, options)
                        .map_err(named)?;
                Ok(Box::new(MeSlave::new(
                    instance,
                    model.clone(),
                    self.integration,
                )))
            }
            // `from_archive1` gives a Co-Simulation FMU no `me_model`.
            Binary::Fmi1 { .. } => Err(ImportError::Fmi1NotModelExchange {
                path: self.archive.source().to_owned(),
            }),
        }
    }

    /// The interface its instances are made for.
    pub fn interface(&self) -> Interface {
        self.interface
    }

    /// How its Model Exchange instances are integrated.
    pub fn integration(&self) -> Integration {
        self.integration
    }

    /// How its Model Exchange instances are integrated from now on (nothing for a
    /// Co-Simulation FMU).
    pub fn set_integration(&mut self, integration: Integration) {
        self.integration = integration;
    }

    /// A new FMI 2.0 Co-Simulation instance named `name`, with this FMU's GUID and
    /// resources ([`Fmu::instantiate_slave`] for either version).
    pub fn instantiate(
        &self,
        name: &str,
        options: &InstanceOptions,
    ) -> Result<Instance, ImportError> {
        if self.interface == Interface::ModelExchange {
            return Err(ImportError::NotCoSimulation {
                path: self.archive.source().to_owned(),
            });
        }
        let Binary::Fmi2(library) = &self.binary else {
            return Err(ImportError::WrongVersion {
                path: self.archive.source().to_owned(),
                version: self.fmi_version(),
                what: "this use of it takes FMI 2.0 FMUs only",
            });
        };
        let mut instance = Instance::instantiate(
            Arc::clone(library),
            name,
            &self.description.guid,
            &self.resource_uri(),
            options,
        )
        .map_err(|e| name_the_source(e, self.archive.root(), self.archive.source()))?;
        instance.set_interpolates_inputs(
            self.description
                .co_simulation()
                .is_some_and(|cs| cs.can_interpolate_inputs),
        );
        instance.set_output_derivative_order(
            self.description
                .co_simulation()
                .map_or(0, |cs| cs.max_output_derivative_order),
        );
        instance.set_saves_state(
            self.description
                .co_simulation()
                .is_some_and(|cs| cs.can_get_and_set_fmu_state),
        );
        Ok(instance)
    }

    /// A new FMI 1.0 Co-Simulation instance named `name` ([`Fmu::instantiate_slave`] for
    /// any version).
    pub fn instantiate_fmi1(
        &self,
        name: &str,
        options: &InstanceOptions,
    ) -> Result<Fmi1Instance, ImportError> {
        let Binary::Fmi1 { library, setup } = &self.binary else {
            return Err(ImportError::WrongVersion {
                path: self.archive.source().to_owned(),
                version: self.fmi_version(),
                what: "this use of it takes FMI 1.0 FMUs only",
            });
        };
        Fmi1Instance::instantiate(Arc::clone(library), name, setup, options)
            .map_err(|e| name_the_source(e, self.archive.root(), self.archive.source()))
    }

    pub fn description(&self) -> &ModelDescription {
        &self.description
    }

    /// Whether structural parameters were given values ([`Fmu::set_structural_parameters`]).
    pub fn has_structural_values(&self) -> bool {
        !self.structural_names().is_empty()
    }

    /// The structural parameters given values, by name.
    pub fn structural_names(&self) -> Vec<String> {
        match &self.binary {
            Binary::Fmi3 { layout, .. } => {
                layout.structure.iter().map(|s| s.name.clone()).collect()
            }
            _ => Vec::new(),
        }
    }

    /// Whether `name` is one of this FMU's FMI 3.0 structural parameters.
    pub fn is_structural_parameter(&self, name: &str) -> bool {
        match &self.binary {
            Binary::Fmi3 { layout, .. } => layout.structural_parameters.iter().any(|p| p == name),
            _ => false,
        }
    }

    fn structural_description(&self) -> Option<model_description::fmi3::ModelDescription3> {
        let xml = std::fs::read_to_string(self.archive.model_description_path()).ok()?;
        model_description::fmi3::ModelDescription3::from_xml(&xml).ok()
    }

    /// Gives FMI 3.0 structural parameters the values `given` (name, text): the FMU is laid
    /// out again with the array sizes they set, so its variables, columns and value counts
    /// follow, and each instance sets them in Configuration Mode before anything else. One
    /// line names what cannot be set.
    pub fn set_structural_parameters(&mut self, given: &[(String, String)]) -> Result<(), String> {
        if given.is_empty() {
            return Ok(());
        }
        let shown = self.archive.source().display().to_string();
        let Binary::Fmi3 { layout, .. } = &self.binary else {
            return Err(format!(
                "{shown}: only FMI 3.0 FMUs have structural parameters"
            ));
        };
        let md = self
            .structural_description()
            .ok_or_else(|| format!("{shown}: its model description cannot be read again"))?;
        let mut structure = layout.structure.clone();
        for (name, text) in given {
            let s = super::fmi3::layout::structural(&md, name, text)
                .map_err(|m| format!("{shown}: {m}"))?;
            structure.retain(|old| old.vr != s.vr);
            structure.push(s);
        }
        let relaid = Layout::with_structure(&md, structure).map_err(|m| format!("{shown}: {m}"))?;
        if self.me_model.is_some() {
            let description = self.archive.source().join("modelDescription.xml");
            self.me_model = Some(me_model(&relaid.view, &description).map_err(|e| e.to_string())?);
        }
        self.description = relaid.view.clone();
        if let Binary::Fmi3 { layout, .. } = &mut self.binary {
            *layout = Arc::new(relaid);
        }
        Ok(())
    }

    /// The rules of the standard the model description breaks, accepted by
    /// [`LoadOptions::lenient`]: one line per rule, saying what the master does instead.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    pub fn model_identifier(&self) -> &str {
        &self.model_identifier
    }

    pub fn guid(&self) -> &str {
        &self.description.guid
    }

    /// The FMI 2.0 binary; `None` for an FMI 1.0 or 3.0 FMU.
    pub fn library(&self) -> Option<&Arc<FmuLibrary>> {
        match &self.binary {
            Binary::Fmi2(library) => Some(library),
            Binary::Fmi1 { .. } | Binary::Fmi1Me { .. } | Binary::Fmi3 { .. } => None,
        }
    }

    pub fn archive(&self) -> &FmuArchive {
        &self.archive
    }

    /// The `fmuResourceLocation` every instance gets.
    pub fn resource_uri(&self) -> String {
        self.archive.resource_uri()
    }

    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.description.variable(name)
    }

    /// The value reference, accessor type and causality of the variable `name`.
    pub fn variable_info(&self, name: &str) -> Result<VariableInfo, ImportError> {
        let variable = self
            .variable(name)
            .ok_or_else(|| ImportError::UnknownVariable {
                fmu: self.model_identifier.clone(),
                name: name.to_owned(),
            })?;
        Ok(VariableInfo {
            value_reference: variable.value_reference,
            base_type: variable.base_type().accessor(),
            causality: variable.causality(),
        })
    }

    pub fn value_reference(&self, name: &str) -> Result<u32, ImportError> {
        self.variable_info(name).map(|info| info.value_reference)
    }
}

/// What a Model Exchange instance needs of the description: its states (each Derivatives
/// entry must be a Real naming the state it is the derivative of), its event indicators and
/// capabilities.
fn me_model(md: &ModelDescription, shown: &Path) -> Result<MeModel, ImportError> {
    let bad = |message: String| ImportError::ModelExchangeDescription {
        path: shown.to_owned(),
        message,
    };
    let Some(me) = md.model_exchange() else {
        return Err(ImportError::NotModelExchange {
            path: shown.to_owned(),
        });
    };
    for unknown in &md.model_structure.derivatives {
        let Some(derivative) = md.variable_at(unknown.index) else {
            return Err(bad(format!(
                "ModelStructure/Derivatives: index {} names no variable",
                unknown.index
            )));
        };
        let state = match &derivative.scalar_type {
            model_description::ScalarType::Real(r) => r.derivative,
            _ => None,
        };
        let Some(state) = state else {
            return Err(bad(format!(
                "the derivative `{}` listed in ModelStructure/Derivatives has no derivative \
                 attribute naming its state",
                derivative.name
            )));
        };
        if !md
            .variable_at(state)
            .is_some_and(|s| matches!(s.scalar_type, model_description::ScalarType::Real(_)))
        {
            return Err(bad(format!(
                "the derivative `{}` names state {state}, which is no Real variable",
                derivative.name
            )));
        }
    }
    Ok(MeModel {
        states: md.model_structure.derivatives.len(),
        event_indicators: md.number_of_event_indicators.unwrap_or(0) as usize,
        needs_completed_integrator_step: !me.completed_integrator_step_not_needed,
        can_save_state: me.can_get_and_set_fmu_state,
        discrete_real_inputs: discrete_real_inputs(md),
    })
}

/// The value references of the Real inputs that are not continuous, which take an event
/// when they change.
fn discrete_real_inputs(md: &ModelDescription) -> Vec<u32> {
    md.model_variables
        .iter()
        .filter(|v| {
            v.causality() == Causality::Input
                && matches!(v.scalar_type, model_description::ScalarType::Real(_))
                && v.variability() != model_description::Variability::Continuous
        })
        .map(|v| v.value_reference)
        .collect()
}

/// One line per rule broken: the first breach of the rule, how many more there are, and what
/// the master does about it.
fn lenient_warnings(shown: &Path, issues: &[model_description::DescriptionError]) -> Vec<String> {
    use model_description::DescriptionError as E;
    let mut rules: Vec<(std::mem::Discriminant<E>, &E, usize)> = Vec::new();
    for issue in issues {
        let kind = std::mem::discriminant(issue);
        match rules.iter_mut().find(|(k, _, _)| *k == kind) {
            Some((_, _, count)) => *count += 1,
            None => rules.push((kind, issue, 1)),
        }
    }
    rules
        .into_iter()
        .map(|(_, first, count)| {
            let consequence = match first {
                E::MissingOutput { .. } => "taken to depend on every input",
                E::NotAnOutput { .. } | E::IndexOutOfRange { .. } => {
                    "the entry is ignored (an output whose dependencies refer outside \
                     ModelVariables is taken to depend on every input)"
                }
                E::DuplicateIndex { .. } => "the first entry is used",
                E::UndeclaredUnit { .. } => "the unit is shown as written",
                E::IllegalCombination { .. } => "the variable is set and read as declared",
                _ => "the declared type is ignored",
            };
            let more = match count {
                1 => String::new(),
                n => format!(" (and {} more like it)", n - 1),
            };
            format!(
                "{}: {first}{more}; accepted with --lenient: {consequence}",
                shown.display()
            )
        })
        .collect()
}

/// A `.fmu` is unpacked into a temporary directory, gone by the time the user reads the
/// message and silent about which FMU failed: paths inside it are shown inside the FMU.
fn name_the_source(e: ImportError, root: &Path, source: &Path) -> ImportError {
    e.shown_from(root, source)
}
