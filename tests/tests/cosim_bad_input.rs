//! `cosim run` on bad input: broken FMUs (made from the packaged ones), systems that name
//! what does not exist, and impossible experiments. Each must end in one line on stderr,
//! `error: ...`, naming what is wrong, a failure exit (not a crash), no panic text, and no
//! results file of any kind.

use std::path::{Path, PathBuf};

use fmu_tests::fmu_path;
use fmu_tests::systems::{cosim, entries, rewrite_zip, zip_text, Edit, SspBuilder};

/// A scratch directory with an empty `out/` for the results that must not appear.
struct Scratch {
    dir: tempfile::TempDir,
}

impl Scratch {
    fn new() -> Scratch {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("out")).unwrap();
        Scratch { dir }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// Runs `cosim run SYSTEM ARGS --out out/r.csv` and checks the failure is reported as
    /// the module doc says, with every needle in the line.
    fn refuses(&self, system: &Path, args: &[&str], needles: &[&str]) {
        let out = self.path("out").join("r.csv");
        let mut all = vec![
            "run".to_string(),
            system.display().to_string(),
            "--out".into(),
            out.display().to_string(),
        ];
        all.extend(args.iter().map(|s| s.to_string()));
        let outcome = cosim(&all);
        assert_eq!(outcome.code, Some(1), "a failure exit: {outcome:?}");
        let lines = outcome.stderr_lines();
        assert_eq!(lines.len(), 1, "one line on stderr: {lines:#?}");
        let line = lines[0];
        assert_eq!(
            outcome.stderr_lines().last(),
            Some(&line),
            "the error comes last"
        );
        assert!(line.starts_with("error: "), "{line}");
        for needle in needles {
            assert!(line.contains(needle), "`{needle}` not in {line}");
        }
        assert!(
            !line.contains("panicked") && !line.contains("backtrace"),
            "{line}"
        );
        assert!(outcome.stdout.is_empty(), "{}", outcome.stdout);
        let left = entries(&self.path("out"));
        assert!(left.is_empty(), "no results file may be left: {left:?}");
    }

    /// A copy of a packaged FMU under `name`, through `edit`.
    fn broken_fmu(
        &self,
        packaged: &str,
        name: &str,
        edit: impl FnMut(&str, &[u8]) -> Edit,
    ) -> PathBuf {
        let to = self.path(name);
        rewrite_zip(&fmu_path(packaged), &to, edit);
        to
    }
}

const STEP: [&str; 4] = ["--stop", "1", "--step", "0.5"];

#[test]
fn a_missing_fmu_is_named() {
    let s = Scratch::new();
    let missing = s.path("Nowhere.fmu");
    s.refuses(&missing, &STEP, &["Nowhere.fmu", "no such file"]);
}

#[test]
fn a_missing_fmu_of_an_ssp_component_is_named_with_its_component() {
    let s = Scratch::new();
    let ssp = SspBuilder::new()
        .component("feed", "test/Feedthrough.fmu")
        .write(&s.path("ssp"));
    std::fs::remove_file(ssp.join("resources").join("Feedthrough.fmu")).unwrap();
    s.refuses(&ssp, &STEP, &["feed", "Feedthrough.fmu"]);
}

#[test]
fn a_file_that_is_not_a_zip_is_refused() {
    let s = Scratch::new();
    let fake = s.path("Fake.fmu");
    std::fs::write(&fake, "not a zip archive\n").unwrap();
    s.refuses(&fake, &STEP, &["Fake.fmu", "not a zip"]);
}

#[test]
fn an_fmu_without_model_description_is_refused() {
    let s = Scratch::new();
    let fmu = s.broken_fmu("test/Feedthrough.fmu", "NoDescription.fmu", |name, _| {
        if name == "modelDescription.xml" {
            Edit::Drop
        } else {
            Edit::Keep
        }
    });
    s.refuses(&fmu, &STEP, &["NoDescription.fmu", "modelDescription.xml"]);
}

#[test]
fn a_malformed_model_description_is_refused() {
    let s = Scratch::new();
    let fmu = s.broken_fmu("test/Feedthrough.fmu", "Malformed.fmu", |name, xml| {
        if name == "modelDescription.xml" {
            // Cut inside the first <ScalarVariable>: well-formed up to there, then not.
            let text = String::from_utf8_lossy(xml);
            let cut = text.find("<ScalarVariable").unwrap() + 20;
            Edit::Replace(text.as_bytes()[..cut].to_vec())
        } else {
            Edit::Keep
        }
    });
    s.refuses(&fmu, &STEP, &["Malformed.fmu", "modelDescription.xml"]);
}

#[test]
fn a_wrong_guid_is_refused_naming_both_guids() {
    let s = Scratch::new();
    let packaged = fmu_path("test/Feedthrough.fmu");
    let xml = zip_text(&packaged, "modelDescription.xml");
    let start = xml.find("guid=\"").unwrap() + "guid=\"".len();
    let end = start + xml[start..].find('"').unwrap();
    let real_guid = xml[start..end].to_string();
    let fake_guid = "{00000000-0000-0000-0000-000000000000}";
    assert_ne!(real_guid, fake_guid);
    let fmu = s.broken_fmu("test/Feedthrough.fmu", "WrongGuid.fmu", |name, _| {
        if name == "modelDescription.xml" {
            Edit::Replace(xml.replace(&real_guid, fake_guid).into_bytes())
        } else {
            Edit::Keep
        }
    });
    // The FMU's own message about the mismatch is quoted in the error line, not printed apart.
    s.refuses(
        &fmu,
        &STEP,
        &["WrongGuid.fmu", "fmi2Instantiate", fake_guid, &real_guid],
    );
}

#[test]
fn a_missing_binary_for_this_platform_is_refused() {
    let s = Scratch::new();
    let fmu = s.broken_fmu("test/Feedthrough.fmu", "NoBinary.fmu", |name, _| {
        if name.starts_with("binaries/") {
            Edit::Drop
        } else {
            Edit::Keep
        }
    });
    s.refuses(&fmu, &STEP, &["NoBinary.fmu", "Feedthrough.so"]);
}

#[cfg(target_os = "linux")]
#[test]
fn a_binary_without_the_fmi_functions_is_refused_naming_the_first_missing_one() {
    let s = Scratch::new();
    let library = std::fs::read(fmu_tests::systems::library_without_fmi()).unwrap();
    let fmu = s.broken_fmu("test/Feedthrough.fmu", "NoSymbols.fmu", |name, _| {
        if name.starts_with("binaries/") {
            Edit::Replace(library.clone())
        } else {
            Edit::Keep
        }
    });
    s.refuses(&fmu, &STEP, &["NoSymbols.fmu", "does not export fmi2"]);
}

#[test]
fn a_connection_to_a_variable_that_does_not_exist_is_refused() {
    let s = Scratch::new();
    let ssp = SspBuilder::new()
        .component("plant", "TwoLinkArm.fmu")
        .component("controller", "BacksteppingSMC.fmu")
        .connect("plant.q9", "controller.q1")
        .write(&s.path("ssp"));
    s.refuses(
        &ssp,
        &["--stop", "1", "--step", "0.001"],
        &["SystemStructure.ssd", "plant", "q9"],
    );
}

#[test]
fn an_unknown_parameter_is_refused_naming_it() {
    let s = Scratch::new();
    s.refuses(
        &fmu_path("ArmControl.ssp"),
        &[
            "--stop",
            "1",
            "--step",
            "0.001",
            "--param",
            "controller.k9=3",
        ],
        &["--param", "controller", "k9"],
    );
}

#[test]
fn a_non_positive_step_is_refused() {
    let s = Scratch::new();
    for step in ["0", "-0.001"] {
        s.refuses(
            &fmu_path("ArmControl.ssp"),
            &["--stop", "1", "--step", step],
            &["step size", step],
        );
    }
}

#[test]
fn a_stop_time_before_the_start_is_refused() {
    let s = Scratch::new();
    // Given both, and given only the stop with the start from the SSD's DefaultExperiment.
    s.refuses(
        &fmu_path("ArmControl.ssp"),
        &["--start", "2", "--stop", "1", "--step", "0.001"],
        &["stop time 1", "start time 2"],
    );
    s.refuses(
        &fmu_path("ArmControl.ssp"),
        &["--stop", "-1", "--step", "0.001"],
        &["stop time -1", "start time 0"],
    );
}

/// Two Feedthrough FMUs, `a.y` driving `b.u`, unpacked: the SSP, its SSD and the SSD's text.
fn feedthrough_pair(s: &Scratch) -> (PathBuf, PathBuf, String) {
    let ssp = SspBuilder::new()
        .component("a", "test/Feedthrough.fmu")
        .component("b", "test/Feedthrough.fmu")
        .connect("a.y", "b.u")
        .write(&s.path("ssp"));
    let ssd = ssp.join("SystemStructure.ssd");
    let text = std::fs::read_to_string(&ssd).unwrap();
    (ssp, ssd, text)
}

#[test]
fn a_misspelled_ssd_element_is_refused_and_with_lenient_a_warning() {
    // Read as absent, a misspelled <ssd:Connection> would leave b.u on its start value and
    // the run would succeed on the wrong system.
    let s = Scratch::new();
    let (ssp, ssd, text) = feedthrough_pair(&s);
    let misspelled = text.replace("<ssd:Connection ", "<ssd:Conection ");
    assert_ne!(misspelled, text);
    std::fs::write(&ssd, misspelled).unwrap();
    s.refuses(
        &ssp,
        &STEP,
        &[
            "SystemStructure.ssd",
            "unknown element <Conection> in <Connections>",
            "--lenient",
        ],
    );
    let out = s.path("lenient.csv");
    let outcome = cosim(&[
        "run",
        ssp.to_str().unwrap(),
        "--stop",
        "1",
        "--step",
        "0.5",
        "--lenient",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(outcome.code, Some(0), "{outcome:?}");
    let warnings: Vec<&str> = outcome
        .stderr_lines()
        .into_iter()
        .filter(|l| l.contains("unknown element <Conection>"))
        .collect();
    assert_eq!(warnings.len(), 1, "{outcome:?}");
    assert!(warnings[0].starts_with("warning: "), "{}", warnings[0]);
}

#[test]
fn a_misspelled_ssd_attribute_is_refused_and_a_prefixed_one_is_not_looked_into() {
    // Read as absent, a misspelled `startConnector` would fail later with a misleading
    // message; a misspelled optional attribute (`implemention`) would change the run.
    let s = Scratch::new();
    let (ssp, ssd, text) = feedthrough_pair(&s);
    let misspelled = text.replacen(
        "<ssd:Component ",
        "<ssd:Component implemention=\"ModelExchange\" ",
        1,
    );
    assert_ne!(misspelled, text);
    std::fs::write(&ssd, &misspelled).unwrap();
    s.refuses(
        &ssp,
        &STEP,
        &[
            "SystemStructure.ssd",
            "unknown attribute `implemention` of <Component> `a`",
            "--lenient",
        ],
    );
    // An attribute of another vocabulary, prefixed, is the tool's business.
    let foreign = text
        .replacen(
            "<ssd:SystemStructureDescription ",
            "<ssd:SystemStructureDescription xmlns:tool=\"urn:tool\" ",
            1,
        )
        .replacen("<ssd:Component ", "<ssd:Component tool:colour=\"red\" ", 1);
    std::fs::write(&ssd, foreign).unwrap();
    let out = s.path("foreign.csv");
    let outcome = cosim(&[
        "run",
        ssp.to_str().unwrap(),
        "--stop",
        "1",
        "--step",
        "0.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(outcome.code, Some(0), "{outcome:?}");
}

#[test]
fn a_broken_fmu_inside_an_ssp_archive_is_named_by_the_archive_not_a_temporary_folder() {
    let s = Scratch::new();
    let ssp = s.broken_fmu("ArmControl.ssp", "Broken.ssp", |name, _| {
        if name == "resources/TwoLinkArm.fmu" {
            Edit::Replace(b"not a zip".to_vec())
        } else {
            Edit::Keep
        }
    });
    let shown = format!("{}/resources/TwoLinkArm.fmu", ssp.display());
    s.refuses(&ssp, &STEP, &[&shown, "not a zip"]);
    let outcome = cosim(&["info", ssp.to_str().unwrap()]);
    assert!(!outcome.stderr.contains("cosim-ssp-"), "{}", outcome.stderr);
    assert!(outcome.stderr.contains(&shown), "{}", outcome.stderr);
}
