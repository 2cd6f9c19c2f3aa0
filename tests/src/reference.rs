//! The Reference FMUs of the third-party corpus beside the checkout (`../shared/fmus`, or
//! `COSIM_CORPUS`), and their result files read as text, for the tests that compare with
//! them.

use std::fs;
use std::path::{Path, PathBuf};

/// The corpus's `reference-fmus` folder, or `None` (after saying so) outside CI without it;
/// under CI=true its absence fails the test.
pub fn corpus() -> Option<PathBuf> {
    let root = std::env::var_os("COSIM_CORPUS").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/fmus"),
        PathBuf::from,
    );
    let root = root.join("reference-fmus");
    if root.join("3.0/Feedthrough.fmu").exists() {
        return Some(root);
    }
    assert!(
        std::env::var("CI").as_deref() != Ok("true"),
        "{} is missing, and CI=true requires the third-party FMU corpus",
        root.display()
    );
    println!("skipped: the Reference FMUs are not in the corpus here");
    None
}

/// A CSV file as its header and its rows of cells, all as text (cells holding no commas).
pub fn table(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(|s| s.trim_matches('"').to_string())
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}

/// One column of a [`table`], by its header.
pub fn column(t: &(Vec<String>, Vec<Vec<String>>), name: &str) -> Vec<String> {
    let i =
        t.0.iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", t.0));
    t.1.iter().map(|r| r[i].clone()).collect()
}
