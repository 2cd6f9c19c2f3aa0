//! `cosim plot` and `cosim run --plot`: what the drawings hold (a curve per variable with a
//! point per row, axis labels with names and units, events), that a PNG decodes at its
//! size, that an HTML page fetches nothing, and that bad input is one line and leaves no
//! file. Needs the packaged FMUs (`cargo xtask fmus`).

// Test helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn packaged(relative: &str) -> PathBuf {
    let dir = std::env::var_os("COSIM_FMU_DIR").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/fmu"),
        PathBuf::from,
    );
    let path = dir.join(relative);
    assert!(
        path.exists(),
        "{} is missing: run `cargo xtask fmus` first (cargo xtask test does)",
        path.display()
    );
    path
}

fn cosim<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .args(args)
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn names_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// The arm for 0.3 s at 0.1 ms (3001 rows, more than the panel has pixel columns, so a
/// curve thinned to its pixels would have fewer points) into `out`: two angles [rad], a torque [N.m], a mass [kg].
fn arm(out: &Path, extra: &[&str]) {
    let mut args: Vec<String> = vec![
        "run".into(),
        packaged("ArmControl.ssp").display().to_string(),
    ];
    args.extend(
        [
            "--parameter-set",
            "fig6",
            "--stop",
            "0.3",
            "--step",
            "0.0001",
            "--variables",
            "plant.q1,plant.q2,controller.tau1,plant.m1",
            "--out",
        ]
        .map(String::from),
    );
    args.push(out.display().to_string());
    args.extend(extra.iter().map(|s| s.to_string()));
    let (code, stderr) = cosim(&args);
    assert_eq!(code, 0, "{stderr}");
}

/// The `points` of every `<polyline>` with its stroke colour.
fn polylines(svg: &str) -> Vec<(String, usize)> {
    svg.split("<polyline")
        .skip(1)
        .map(|rest| {
            let element = &rest[..rest.find("/>").unwrap()];
            let attribute = |name: &str| -> String {
                let at = element.find(&format!(" {name}=\"")).unwrap() + name.len() + 3;
                element[at..at + element[at..].find('"').unwrap()].to_string()
            };
            (
                attribute("stroke"),
                attribute("points").split_whitespace().count(),
            )
        })
        .collect()
}

/// The text of every `<text>` element, trimmed.
fn texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .map(|rest| {
            let body = &rest[rest.find('>').unwrap() + 1..];
            body[..body.find("</text>").unwrap()].trim().to_string()
        })
        .collect()
}

#[test]
fn an_svg_has_a_curve_per_variable_with_a_point_per_row_and_named_axes_with_units() {
    let dir = tempfile::tempdir().unwrap();
    let (mat, svg) = (dir.path().join("r.mat"), dir.path().join("r.svg"));
    arm(&mat, &[]);
    let (code, stderr) = cosim(&[
        "plot".as_ref(),
        mat.as_os_str(),
        "--out".as_ref(),
        svg.as_os_str(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let text = std::fs::read_to_string(&svg).unwrap();
    // A curve is the one polyline of its colour with more than the legend's two points.
    let curves: Vec<(String, usize)> = polylines(&text)
        .into_iter()
        .filter(|(_, n)| *n > 2)
        .collect();
    assert_eq!(curves.len(), 4, "{curves:?}");
    assert!(curves.iter().all(|(_, n)| *n == 3001), "{curves:?}");
    let mut colours: Vec<&String> = curves.iter().map(|(c, _)| c).collect();
    colours.dedup();
    assert_eq!(colours.len(), 4, "a colour per variable: {curves:?}");
    // A panel per unit; the y axis names its variables and unit.
    let labels = texts(&text);
    for label in [
        "plant.q1, plant.q2 [rad]",
        "controller.tau1 [N.m]",
        "plant.m1 [kg]",
        "time [s]",
        "plant.q1",
        "controller.tau1",
    ] {
        assert!(
            labels.iter().any(|t| t == label),
            "{label} not in {labels:?}"
        );
    }
}

#[test]
fn a_csv_without_units_gets_a_panel_per_variable_and_its_events_marked() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, svg) = (dir.path().join("e.csv"), dir.path().join("e.svg"));
    // Rows before and after an event at 0.5, as --record-events writes them.
    std::fs::write(
        &csv,
        "time,b.x,b.n\n0.0,0.0,1\n0.25,0.5,1\n0.5,1.0,1\n0.5,-1.0,2\n1.0,0.0,2\n",
    )
    .unwrap();
    let (code, stderr) = cosim(&[
        "plot".as_ref(),
        csv.as_os_str(),
        "--out".as_ref(),
        svg.as_os_str(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let text = std::fs::read_to_string(&svg).unwrap();
    let labels = texts(&text);
    // One panel each: its title and y axis are the variable's name, no unit.
    assert_eq!(
        labels.iter().filter(|t| *t == "b.x").count(),
        3,
        "{labels:?}"
    );
    assert_eq!(
        labels.iter().filter(|t| *t == "b.n").count(),
        3,
        "{labels:?}"
    );
    // The event: a dashed vertical line in each panel, and its legend entry.
    assert_eq!(
        labels.iter().filter(|t| *t == "event").count(),
        2,
        "{labels:?}"
    );
    assert!(
        polylines(&text).iter().all(|(_, n)| *n == 5 || *n <= 2),
        "the curves keep their five rows"
    );
}

#[test]
fn a_png_decodes_at_the_figure_size_and_run_plot_draws_the_result_just_written() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, png) = (dir.path().join("r.csv"), dir.path().join("r.png"));
    arm(&csv, &["--plot", png.to_str().unwrap()]);
    assert_eq!(names_in(dir.path()), ["r.csv", "r.png"]);
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
    let reader = decoder.read_info().unwrap();
    // A CSV: four panels (a variable each) in two columns of two rows, 1400 wide, a 50 px
    // title and 330 px a row.
    assert_eq!(
        (reader.info().width, reader.info().height),
        (1400, 50 + 2 * 330)
    );
    // One panel: one column, 1000 wide.
    let one = dir.path().join("one.png");
    let (code, stderr) = cosim(&[
        "plot".as_ref(),
        csv.as_os_str(),
        "--variables".as_ref(),
        "plant.q1".as_ref(),
        "--out".as_ref(),
        one.as_os_str(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&one).unwrap()));
    let reader = decoder.read_info().unwrap();
    assert_eq!(
        (reader.info().width, reader.info().height),
        (1000, 50 + 330)
    );
}

#[test]
fn an_html_page_is_self_contained() {
    let dir = tempfile::tempdir().unwrap();
    let (mat, html) = (dir.path().join("r.mat"), dir.path().join("r.html"));
    arm(&mat, &[]);
    let (code, stderr) = cosim(&[
        "plot".as_ref(),
        mat.as_os_str(),
        "--variables".as_ref(),
        "q1,*.tau1".as_ref(),
        "--out".as_ref(),
        html.as_os_str(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let text = std::fs::read_to_string(&html).unwrap();
    assert!(text.starts_with("<!DOCTYPE html>"));
    assert!(text.contains("<svg") && text.contains("<script>"));
    assert!(
        !text.contains("<script src") && !text.contains("<link"),
        "{text}"
    );
    // The one address in it is the SVG namespace, which names and fetches nothing.
    let addresses: Vec<&str> = text
        .match_indices("http")
        .map(|(at, _)| &text[at..at + text[at..].find('"').unwrap_or(0)])
        .collect();
    assert!(
        addresses.iter().all(|a| *a == "http://www.w3.org/2000/svg"),
        "{addresses:?}"
    );
    // `q1` chose plant.q1 by its name without the instance; two curves.
    let curves = polylines(&text).into_iter().filter(|(_, n)| *n > 2).count();
    assert_eq!(curves, 2);
}

#[test]
fn bad_input_is_one_line_and_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("r.csv");
    arm(&csv, &[]);
    let empty = dir.path().join("empty.csv");
    std::fs::write(&empty, "").unwrap();
    let header_only = dir.path().join("header.csv");
    std::fs::write(&header_only, "time,a.x\n").unwrap();
    let other = dir.path().join("notes.mat");
    std::fs::write(&other, "these are not results\n").unwrap();
    let before = names_in(dir.path());
    let out = dir.path().join("p.svg");
    let cases: [(&Path, &[&str], &Path, &str); 6] = [
        (
            &csv,
            &["--variables", "plant.nothing"],
            &out,
            "`plant.nothing` matches no column",
        ),
        (&empty, &[], &out, "empty file"),
        (&header_only, &[], &out, "no rows"),
        (&other, &[], &out, "neither a CSV result"),
        (
            &csv,
            &[],
            &dir.path().join("p.pdf"),
            "must end in .svg, .png or .html",
        ),
        (&dir.path().join("absent.csv"), &[], &out, "absent.csv"),
    ];
    for (file, extra, out, needle) in cases {
        let mut args: Vec<&std::ffi::OsStr> = vec!["plot".as_ref(), file.as_os_str()];
        args.extend(extra.iter().map(std::ffi::OsStr::new));
        args.extend(["--out".as_ref(), out.as_os_str()]);
        let (code, stderr) = cosim(&args);
        assert_ne!(code, 0, "{stderr}");
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(
            stderr.starts_with("error: ") && stderr.contains(needle),
            "{needle}: {stderr}"
        );
        assert_eq!(names_in(dir.path()), before, "{needle}");
    }
    // --plot draws from the result file: a stream for --out is refused before the run.
    let (code, stderr) = cosim(&[
        "run".as_ref(),
        packaged("ArmControl.ssp").as_os_str(),
        "--stop".as_ref(),
        "0.01".as_ref(),
        "--step".as_ref(),
        "0.001".as_ref(),
        "--out".as_ref(),
        "-".as_ref(),
        "--plot".as_ref(),
        dir.path().join("p.svg").as_os_str(),
    ]);
    assert_ne!(code, 0, "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.contains("--out - is a stream"), "{stderr}");
    assert_eq!(names_in(dir.path()), before);
    // --plot with a bad name is refused before the run: no result either.
    let (code, stderr) = cosim(&[
        "run".as_ref(),
        packaged("ArmControl.ssp").as_os_str(),
        "--stop".as_ref(),
        "0.01".as_ref(),
        "--step".as_ref(),
        "0.001".as_ref(),
        "--out".as_ref(),
        dir.path().join("new.csv").as_os_str(),
        "--plot".as_ref(),
        dir.path().join("p.jpg").as_os_str(),
    ]);
    assert_ne!(code, 0, "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert_eq!(names_in(dir.path()), before);
}
