//! The modules of the master and of the experiments form layers: no module reaches, through
//! the `crate::` paths it names, back to itself. A cycle means neither side can be read or
//! tested without the other (the algorithm without isolation, results without CSV
//! writing), so a change that makes one fails here, naming it.
//!
//! The graph is read from the source: a file's module is its top-level module
//! (`algorithm/adaptive.rs` belongs to `algorithm`), and an edge is every `crate::NAME` the
//! file names outside comments, in `use` lists too.

// Test helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The top-level modules each top-level module names.
type Graph = BTreeMap<String, BTreeSet<String>>;

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The source without `//` comments (doc comments included), strings left as they are:
/// an intra-doc link names a module without depending on it.
fn without_comments(source: &str) -> String {
    source
        .lines()
        .map(|line| match line.find("//") {
            Some(at) => &line[..at],
            None => line,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn identifier_at(text: &str) -> String {
    text.chars()
        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
        .collect()
}

/// The top-level module names after each `crate::`, including every first name of a
/// `crate::{a, b::c, ...}` list.
fn named_modules(source: &str) -> BTreeSet<String> {
    let code = without_comments(source);
    let mut names = BTreeSet::new();
    let mut rest = code.as_str();
    while let Some(at) = rest.find("crate::") {
        let before = rest[..at].chars().last();
        rest = &rest[at + "crate::".len()..];
        // `$crate::` and `some_crate::` are other crates.
        if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == '$') {
            continue;
        }
        if let Some(list) = rest.strip_prefix('{') {
            let mut depth = 1;
            let mut item_start = true;
            for (i, c) in list.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' => {
                        depth -= 1;
                        if depth == 0 {
                            break;
                        }
                    }
                    ',' if depth == 1 => {
                        item_start = true;
                        continue;
                    }
                    c if c.is_whitespace() => continue,
                    _ => {}
                }
                if item_start && depth == 1 {
                    let name = identifier_at(&list[i..]);
                    if !name.is_empty() {
                        names.insert(name);
                    }
                    item_start = false;
                }
            }
        } else {
            let name = identifier_at(rest);
            if !name.is_empty() {
                names.insert(name);
            }
        }
    }
    names
}

fn module_graph(src: &Path) -> Graph {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let mut graph = Graph::new();
    for file in files {
        let relative = file.strip_prefix(src).unwrap();
        let first = relative.components().next().unwrap();
        let module = first
            .as_os_str()
            .to_string_lossy()
            .trim_end_matches(".rs")
            .to_string();
        // The crate root and binaries sit above every module.
        if module == "lib" || module == "main" || module == "bin" {
            continue;
        }
        let text = std::fs::read_to_string(&file).unwrap();
        let named = graph.entry(module.clone()).or_default();
        for name in named_modules(&text) {
            if name != module && name != "self" {
                named.insert(name);
            }
        }
    }
    graph
}

/// A cycle through the graph, as the modules along it, if there is one.
fn find_cycle(graph: &Graph) -> Option<Vec<String>> {
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        Open,
        Done,
    }
    fn visit(
        node: &str,
        graph: &Graph,
        marks: &mut BTreeMap<String, Mark>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        match marks.get(node) {
            Some(Mark::Done) => return None,
            Some(Mark::Open) => {
                let from = path.iter().position(|n| n == node).unwrap_or(0);
                let mut cycle = path[from..].to_vec();
                cycle.push(node.to_string());
                return Some(cycle);
            }
            None => {}
        }
        marks.insert(node.to_string(), Mark::Open);
        path.push(node.to_string());
        for next in graph.get(node).into_iter().flatten() {
            if let Some(cycle) = visit(next, graph, marks, path) {
                return Some(cycle);
            }
        }
        path.pop();
        marks.insert(node.to_string(), Mark::Done);
        None
    }
    let mut marks = BTreeMap::new();
    for node in graph.keys() {
        if let Some(cycle) = visit(node, graph, &mut marks, &mut Vec::new()) {
            return Some(cycle);
        }
    }
    None
}

fn crate_src(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(relative)
}

fn assert_layered(relative: &str) {
    let graph = module_graph(&crate_src(relative));
    assert!(
        graph.len() > 3,
        "{relative}: read only {} modules",
        graph.len()
    );
    if let Some(cycle) = find_cycle(&graph) {
        panic!(
            "{relative}: the modules import each other in a circle: {}",
            cycle.join(" -> ")
        );
    }
}

#[test]
fn the_master_library_has_no_import_cycle() {
    assert_layered("src");
}

#[test]
fn the_experiments_have_no_import_cycle() {
    assert_layered("../experiments/src");
}

#[test]
fn a_cycle_is_found_and_a_layering_is_not_taken_for_one() {
    let graph = |edges: &[(&str, &str)]| {
        let mut g = Graph::new();
        for (a, b) in edges {
            g.entry(a.to_string()).or_default().insert(b.to_string());
        }
        g
    };
    let layered = graph(&[
        ("run", "algorithm"),
        ("run", "results"),
        ("results", "algorithm"),
    ]);
    assert_eq!(find_cycle(&layered), None);
    let circle = graph(&[
        ("algorithm", "inputs"),
        ("inputs", "session"),
        ("session", "algorithm"),
    ]);
    let cycle = find_cycle(&circle).unwrap();
    assert_eq!(cycle.first(), cycle.last());
    assert_eq!(cycle.len(), 4);
}

#[test]
fn every_way_of_naming_a_module_counts_and_comments_do_not() {
    let source = "use crate::algorithm::Plan;\n\
                  use crate::{results::Columns, system::{System, VarRef}, human};\n\
                  fn f() { crate::inputs::none(); }\n\
                  /// see [`crate::isolation`]\n\
                  // crate::session is only mentioned\n\
                  macro_rules! m { () => { $crate::output::x() } }\n\
                  use other_crate::progress;";
    let named: Vec<String> = named_modules(source).into_iter().collect();
    assert_eq!(
        named,
        ["algorithm", "human", "inputs", "results", "system"].map(String::from)
    );
}

/// Every `.rs` file under `src`, with its text.
fn sources(src: &Path) -> Vec<(PathBuf, String)> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    files
        .into_iter()
        .map(|f| {
            let text = std::fs::read_to_string(&f).unwrap();
            (f, text)
        })
        .collect()
}

#[test]
fn the_library_prints_nothing_and_knows_no_command_line() {
    // The command line's crate (master/cli) owns flags, progress bars and stderr; the
    // library reports through return values and observers, so Python and the
    // experiments get the same run without a terminal's output.
    let manifest = std::fs::read_to_string(crate_src("Cargo.toml")).unwrap();
    let dependencies = manifest
        .split("[dependencies]")
        .nth(1)
        .and_then(|rest| rest.split("\n[").next())
        .unwrap();
    for crate_name in ["clap", "indicatif"] {
        assert!(
            !dependencies.contains(crate_name),
            "master depends on {crate_name}: {dependencies}"
        );
    }
    for (file, text) in sources(&crate_src("src")) {
        let code = without_comments(&text);
        for printing in ["println!", "eprintln!", "print!(", "eprint!("] {
            assert!(
                !code.contains(printing),
                "{} prints ({printing}): the library reports through its callers",
                file.display()
            );
        }
    }
}
