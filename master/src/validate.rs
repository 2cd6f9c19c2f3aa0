//! `cosim validate`: every problem an FMU or an SSP has, against the standards, from the
//! archives alone (no library is loaded). Nothing stops at the first problem: each check
//! that can run does, and each problem is one line naming the file it is in.

use std::collections::BTreeSet;
use std::path::Path;

use model_description::fmi1::ModelDescription1;
use model_description::fmi3::ModelDescription3;
use model_description::vocabulary;
use model_description::{problems, ModelDescription};

use crate::importer::elf::exported_symbols;
use crate::importer::fmi1::{Fmi1Functions, Fmi1MeFunctions};
use crate::importer::fmi3::model_exchange::Fmi3MeFunctions;
use crate::importer::library::Fmi2MeFunctions;
use crate::importer::{is_fmu, Fmi2Functions, FmuArchive};
use crate::ssp::Ssp;
use crate::system::{structure_problems, ComponentModel, ComponentSpec};

/// The problems of the FMU or SSP at `path`, one line each.
pub fn validate(path: &Path) -> Vec<String> {
    if is_fmu(path) {
        validate_fmu(path, &path.display().to_string())
    } else {
        validate_ssp(path)
    }
}

/// An interface a description declares, as the binary checks need it.
struct Declared {
    version: Version,
    /// `(element name, modelIdentifier)`.
    interfaces: Vec<(&'static str, String)>,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Version {
    Fmi1,
    Fmi2,
    Fmi3,
}

/// The problems of one FMU, each line starting with `shown` (how the user names it).
pub fn validate_fmu(path: &Path, shown: &str) -> Vec<String> {
    check_fmu(path)
        .into_iter()
        .map(|p| format!("{shown}: {p}"))
        .collect()
}

/// The FMU's problems, each line naming the file inside it.
fn check_fmu(path: &Path) -> Vec<String> {
    let mut out = Vec::new();
    if path.is_file() {
        match zip_names(path) {
            Ok(names) => {
                for name in names.iter().filter(|n| n.contains('\\')) {
                    out.push(format!(
                        "the archive's path \"{name}\" contains a backslash (ZIP paths use /)"
                    ));
                }
            }
            Err(why) => {
                out.push(why);
                return out;
            }
        }
    }
    let archive = match FmuArchive::open(path) {
        Ok(archive) => archive,
        Err(e) => {
            out.push(e.shown_from(path, path).to_string());
            return out;
        }
    };
    let xml = match archive.read_model_description() {
        Ok(xml) => xml,
        Err(e) => {
            out.push(e.shown_from(archive.root(), Path::new("")).to_string());
            return out;
        }
    };
    let md_problem = |p: String| format!("modelDescription.xml: {p}");
    let declared = if model_description::fmi3::is_fmi3(&xml) {
        match ModelDescription3::from_xml(&xml) {
            Ok(md) => {
                out.extend(
                    vocabulary::unknown_names(&xml, vocabulary::Version::Fmi3)
                        .into_iter()
                        .map(md_problem),
                );
                out.extend(problems::fmi3(&md).into_iter().map(md_problem));
                let mut interfaces = Vec::new();
                if let Some(cs) = &md.co_simulation {
                    interfaces.push(("CoSimulation", cs.model_identifier.clone()));
                }
                if let Some(me) = &md.model_exchange {
                    interfaces.push(("ModelExchange", me.model_identifier.clone()));
                }
                if let Some(se) = &md.scheduled_execution {
                    interfaces.push(("ScheduledExecution", se.model_identifier.clone()));
                }
                Declared {
                    version: Version::Fmi3,
                    interfaces,
                }
            }
            Err(e) => {
                out.push(md_problem(e.to_string()));
                return out;
            }
        }
    } else if model_description::fmi1::is_fmi1(&xml) {
        match ModelDescription1::from_xml(&xml) {
            Ok(md) => {
                out.extend(problems::fmi1(&md).into_iter().map(md_problem));
                let kind = if md.co_simulation.is_some() {
                    "CoSimulation"
                } else {
                    "ModelExchange"
                };
                Declared {
                    version: Version::Fmi1,
                    interfaces: vec![(kind, md.model_identifier.clone())],
                }
            }
            Err(e) => {
                out.push(md_problem(e.to_string()));
                return out;
            }
        }
    } else {
        match ModelDescription::from_xml(&xml) {
            Ok(md) => {
                out.extend(
                    vocabulary::unknown_names(&xml, vocabulary::Version::Fmi2)
                        .into_iter()
                        .map(md_problem),
                );
                out.extend(problems::fmi2(&md).into_iter().map(md_problem));
                let mut interfaces = Vec::new();
                if let Some(cs) = &md.co_simulation {
                    interfaces.push(("CoSimulation", cs.model_identifier.clone()));
                }
                if let Some(me) = &md.model_exchange {
                    interfaces.push(("ModelExchange", me.model_identifier.clone()));
                }
                Declared {
                    version: Version::Fmi2,
                    interfaces,
                }
            }
            Err(e) => {
                out.push(md_problem(e.to_string()));
                return out;
            }
        }
    };
    out.extend(binary_problems(archive.root(), &declared));
    out
}

fn zip_names(path: &Path) -> Result<Vec<String>, String> {
    let file = std::fs::File::open(path).map_err(|e| format!("cannot be read: {e}"))?;
    let zip = zip::ZipArchive::new(file).map_err(|e| format!("not a ZIP archive: {e}"))?;
    Ok(zip.file_names().map(str::to_owned).collect())
}

/// The library file name a platform folder holds for `identifier`, by the platform's
/// operating system (FMI 1.0/2.0's `linux64`, `win64`, `darwin64`; FMI 3.0's
/// `x86_64-linux`, ...); `None` for a folder the standards do not name.
fn library_name(platform: &str, identifier: &str) -> Option<String> {
    let extension = if platform.starts_with("linux") || platform.ends_with("-linux") {
        "so"
    } else if platform.starts_with("win") || platform.ends_with("-windows") {
        "dll"
    } else if platform.starts_with("darwin") || platform.ends_with("-darwin") {
        "dylib"
    } else {
        return None;
    };
    Some(format!("{identifier}.{extension}"))
}

/// The functions a binary of this version must export for this interface, as the loader
/// resolves them; `None` where the loader has no such list (FMI 3.0 Scheduled Execution,
/// which cosim does not run).
fn required_symbols(version: Version, kind: &str, identifier: &str) -> Option<Vec<String>> {
    let owned = |names: &[&str]| names.iter().map(|n| (*n).to_owned()).collect::<Vec<_>>();
    Some(match (version, kind) {
        (Version::Fmi2, "CoSimulation") => {
            let mut names = owned(Fmi2Functions::REQUIRED);
            names.extend(owned(Fmi2Functions::CO_SIMULATION));
            names
        }
        (Version::Fmi2, "ModelExchange") => {
            let mut names = owned(Fmi2Functions::REQUIRED);
            names.extend(owned(&Fmi2MeFunctions::NAMES));
            names
        }
        (Version::Fmi3, "CoSimulation") => {
            let mut names = owned(crate::importer::fmi3::REQUIRED);
            names.extend(owned(&crate::importer::fmi3::CO_SIMULATION));
            names
        }
        (Version::Fmi3, "ModelExchange") => {
            let mut names = owned(crate::importer::fmi3::REQUIRED);
            names.extend(owned(&Fmi3MeFunctions::NAMES));
            names
        }
        // FMI 1.0 prefixes every function with the modelIdentifier.
        (Version::Fmi1, "CoSimulation") => Fmi1Functions::REQUIRED
            .iter()
            .map(|n| format!("{identifier}_{n}"))
            .collect(),
        (Version::Fmi1, "ModelExchange") => Fmi1MeFunctions::REQUIRED
            .iter()
            .map(|n| format!("{identifier}_{n}"))
            .collect(),
        _ => return None,
    })
}

fn version_name(version: Version) -> &'static str {
    match version {
        Version::Fmi1 => "FMI 1.0",
        Version::Fmi2 => "FMI 2.0",
        Version::Fmi3 => "FMI 3.0",
    }
}

/// The binaries under `binaries/`: for every platform folder, the library of every
/// interface's modelIdentifier, and for an ELF library the functions its interface needs.
fn binary_problems(root: &Path, declared: &Declared) -> Vec<String> {
    let mut out = Vec::new();
    let binaries = root.join("binaries");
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
    if platforms.is_empty() {
        if !root.join("sources").is_dir() {
            out.push("no binaries/ platform folder and no sources/: nothing can run it".into());
        }
        return out;
    }
    for platform in &platforms {
        let mut seen = BTreeSet::new();
        for (kind, identifier) in &declared.interfaces {
            let Some(file) = library_name(platform, identifier) else {
                continue;
            };
            let relative = format!("binaries/{platform}/{file}");
            let path = binaries.join(platform).join(&file);
            if !path.is_file() {
                if seen.insert(relative.clone()) {
                    out.push(format!(
                        "{relative} is missing (the {kind} modelIdentifier is \"{identifier}\")"
                    ));
                }
                continue;
            }
            if !file.ends_with(".so") {
                continue;
            }
            let Some(required) = required_symbols(declared.version, kind, identifier) else {
                continue;
            };
            let bytes = match std::fs::read(&path) {
                Ok(bytes) => bytes,
                Err(e) => {
                    out.push(format!("{relative}: cannot be read: {e}"));
                    continue;
                }
            };
            match exported_symbols(&bytes) {
                Err(why) => {
                    if seen.insert(relative.clone()) {
                        out.push(format!("{relative} is {why}, not a shared library"));
                    }
                }
                Ok(exported) => {
                    let exported: BTreeSet<&str> = exported.iter().map(String::as_str).collect();
                    let missing: Vec<&str> = required
                        .iter()
                        .map(String::as_str)
                        .filter(|n| !exported.contains(n))
                        .collect();
                    if !missing.is_empty() {
                        out.push(format!(
                            "{relative} does not export {} ({} {kind} needs {})",
                            missing.join(", "),
                            version_name(declared.version),
                            if missing.len() == 1 { "it" } else { "them" }
                        ));
                    }
                }
            }
        }
    }
    out
}

/// The problems of an SSP: its SSD against SSP 1.0's structure, then every component's
/// FMU, named `FMU in SSP`.
pub fn validate_ssp(path: &Path) -> Vec<String> {
    let shown = path.display().to_string();
    let ssp = match Ssp::open(path) {
        Ok(ssp) => ssp,
        Err(e) => return vec![e.to_string()],
    };
    let mut out: Vec<String> = ssp.unknown_elements.clone();
    let ssd_file = ssp.label(crate::ssp::SSD_FILE);
    let mut specs = Vec::new();
    let mut names = BTreeSet::new();
    for c in &ssp.ssd.system.components {
        if !names.insert(c.name.as_str()) {
            out.push(format!("{ssd_file}: two components are named `{}`", c.name));
        }
        let context = format!("component `{}`", c.name);
        let fmu_path = match ssp.resource_path(&c.source, &context) {
            Ok(p) => p,
            Err(e) => {
                out.push(e.to_string());
                continue;
            }
        };
        if !fmu_path.exists() {
            out.push(format!(
                "{ssd_file}: {context}: its source {} is not in the archive",
                c.source
            ));
            continue;
        }
        let file_name = Path::new(&c.source)
            .file_name()
            .map_or(c.source.clone(), |n| n.to_string_lossy().into_owned());
        let inner = format!("{file_name} in {shown}");
        out.extend(
            check_fmu(&fmu_path)
                .into_iter()
                .map(|p| format!("{inner}: {p}")),
        );
        // The run's own checks of connectors and connections, over the FMU as its archive
        // describes it.
        if let Ok(described) = crate::importer::Fmu::describe(&fmu_path, &ssp.shown_path(&fmu_path))
        {
            specs.push(ComponentSpec {
                name: c.name.clone(),
                source: c.source.clone(),
                model: ComponentModel::from_model_description(described.description()),
                connectors: c.connectors.clone(),
            });
        }
    }
    for connection in &ssp.ssd.system.connections {
        for (element, connector) in [
            (&connection.start_element, &connection.start_connector),
            (&connection.end_element, &connection.end_connector),
        ] {
            let declared = match element {
                None => ssp
                    .ssd
                    .system
                    .connectors
                    .iter()
                    .any(|k| &k.name == connector),
                Some(e) => ssp
                    .ssd
                    .system
                    .components
                    .iter()
                    .find(|c| &c.name == e)
                    .is_none_or(|c| c.connectors.iter().any(|k| &k.name == connector)),
            };
            if !declared {
                out.push(format!(
                    "{ssd_file}: connection {} -> {}: `{connector}` is no Connector of {}",
                    end_text(&connection.start_element, &connection.start_connector),
                    end_text(&connection.end_element, &connection.end_connector),
                    element
                        .as_deref()
                        .map_or("the system".to_owned(), |e| format!("component `{e}`"))
                ));
            }
        }
    }
    // Connections between components whose FMUs could be described.
    let described: BTreeSet<&str> = specs.iter().map(|s| s.name.as_str()).collect();
    let checkable: Vec<crate::ssp::Connection> = ssp
        .ssd
        .system
        .connections
        .iter()
        .filter(|c| {
            [&c.start_element, &c.end_element].iter().all(|e| {
                e.as_deref().is_none_or(|e| {
                    described.contains(e) || !ssp.ssd.system.components.iter().any(|c| c.name == e)
                })
            })
        })
        .cloned()
        .collect();
    out.extend(
        structure_problems(&ssd_file, &specs, &checkable)
            .into_iter()
            .map(|e| e.to_string()),
    );
    out
}

fn end_text(element: &Option<String>, connector: &str) -> String {
    match element {
        Some(e) => format!("{e}.{connector}"),
        None => connector.to_owned(),
    }
}
