//! `cosim run --out r.mat`: the bytes of the MAT v4 trajectory file, read here by hand (not
//! by the library's reader), against the CSV of the same run; the completion rules of a
//! results file. Needs the packaged FMUs (`cargo xtask fmus`).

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

fn cosim(args: &[String]) -> (i32, String) {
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

/// The arm for `stop` seconds into `out`, recording the outputs and two parameters.
fn arm(out: &Path, stop: &str) -> Vec<String> {
    let mut args: Vec<String> = ["run"].map(String::from).to_vec();
    args.push(packaged("ArmControl.ssp").display().to_string());
    args.extend(
        [
            "--parameter-set",
            "fig6",
            "--stop",
            stop,
            "--step",
            "0.001",
            "--variables",
            "plant.q1,plant.m1,controller.tau1,plant.l2,plant.dq2",
            "--out",
        ]
        .map(String::from),
    );
    args.push(out.display().to_string());
    args
}

fn names_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// A CSV result: the header's names and the rows as numbers.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let names = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    (names, rows)
}

/// One matrix as its header says: type, rows, columns, name, and its data's bytes.
#[derive(Debug)]
struct Matrix {
    kind: u32,
    rows: usize,
    columns: usize,
    name: String,
    data: Vec<u8>,
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}

fn matrices(bytes: &[u8]) -> Vec<Matrix> {
    let mut at = 0;
    let mut out = Vec::new();
    while at < bytes.len() {
        let (kind, rows, columns) = (
            u32_at(bytes, at),
            u32_at(bytes, at + 4) as usize,
            u32_at(bytes, at + 8) as usize,
        );
        assert_eq!(u32_at(bytes, at + 12), 0, "no imaginary part");
        let name_len = u32_at(bytes, at + 16) as usize;
        let name_bytes = &bytes[at + 20..at + 20 + name_len];
        assert_eq!(name_bytes.last(), Some(&0), "a name ends in NUL");
        let name = String::from_utf8(name_bytes[..name_len - 1].to_vec()).unwrap();
        let element = match kind {
            0 => 8,
            20 => 4,
            51 => 1,
            other => panic!("{name}: unexpected type {other}"),
        };
        let start = at + 20 + name_len;
        let end = start + rows * columns * element;
        assert!(end <= bytes.len(), "{name}: {end} past the file's end");
        out.push(Matrix {
            kind,
            rows,
            columns,
            name,
            data: bytes[start..end].to_vec(),
        });
        at = end;
    }
    out
}

impl Matrix {
    fn f64s(&self) -> Vec<f64> {
        self.data
            .chunks(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect()
    }

    fn i32s(&self) -> Vec<i32> {
        self.data
            .chunks(4)
            .map(|c| i32::from_le_bytes(c.try_into().unwrap()))
            .collect()
    }

    /// Text stored one string per column (as `binTrans` says), NUL-padded.
    fn column_strings(&self) -> Vec<String> {
        self.data
            .chunks(self.rows)
            .map(|c| {
                String::from_utf8_lossy(c)
                    .trim_end_matches('\0')
                    .to_string()
            })
            .collect()
    }
}

#[test]
fn a_mat_result_is_the_trajectory_format_with_the_csv_values_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, mat) = (dir.path().join("r.csv"), dir.path().join("r.mat"));
    for out in [&csv, &mat] {
        let (code, stderr) = cosim(&arm(out, "0.05"));
        assert_eq!(code, 0, "{stderr}");
    }
    let (names, rows) = read_csv(&csv);
    let bytes = std::fs::read(&mat).unwrap();
    let m = matrices(&bytes);
    let order: Vec<&str> = m.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(
        order,
        [
            "Aclass",
            "name",
            "description",
            "dataInfo",
            "data_1",
            "data_2"
        ]
    );

    // Aclass is the one matrix stored as it reads: 4 rows of 11 characters, column-major.
    let aclass = &m[0];
    assert_eq!((aclass.kind, aclass.rows, aclass.columns), (51, 4, 11));
    let row = |r: usize| -> String {
        (0..11)
            .map(|c| aclass.data[c * 4 + r])
            .filter(|&b| b != 0)
            .map(char::from)
            .collect()
    };
    assert_eq!(
        [row(0), row(1), row(2), row(3)],
        ["Atrajectory", "1.1", "", "binTrans"]
    );

    // binTrans: one column per variable, as long as the longest name.
    let longest = names.iter().map(String::len).max().unwrap();
    let name = &m[1];
    assert_eq!(
        (name.kind, name.rows, name.columns),
        (51, longest, names.len())
    );
    assert_eq!(name.column_strings(), names);
    let description = &m[2];
    assert_eq!(description.columns, names.len());
    let descriptions = description.column_strings();
    let unit_of = |n: &str| descriptions[names.iter().position(|x| x == n).unwrap()].clone();
    // The model description's text, then the unit as Dymola writes it.
    assert_eq!(unit_of("plant.q1"), "Joint angle of link 1 [rad]");
    assert_eq!(unit_of("plant.m1"), "Mass of link 1 [kg]");
    assert!(unit_of("controller.tau1").ends_with(" [N.m]"));
    assert_eq!(unit_of("time"), "Time in [s]");

    // dataInfo: 4 x n int32, a column per variable: time the abscissa, the parameters
    // (m1, l2) in data_1 and the rest in data_2, in the header's order.
    let info = &m[3];
    assert_eq!((info.kind, info.rows, info.columns), (20, 4, names.len()));
    let quads: Vec<[i32; 4]> = info
        .i32s()
        .chunks(4)
        .map(|c| c.try_into().unwrap())
        .collect();
    let parameter = |n: &str| n == "plant.m1" || n == "plant.l2";
    let (mut k1, mut k2) = (1, 1);
    for (n, quad) in names.iter().zip(&quads) {
        let expected = if n == "time" {
            [0, 1, 0, -1]
        } else if parameter(n) {
            k1 += 1;
            [1, k1, 0, 0]
        } else {
            k2 += 1;
            [2, k2, 0, -1]
        };
        assert_eq!(*quad, expected, "{n}");
    }

    // data_1: time and the parameters at the first and the last row.
    let data_1 = &m[4];
    assert_eq!((data_1.kind, data_1.rows, data_1.columns), (0, 3, 2));
    let column = |n: &str| -> Vec<f64> {
        let i = names.iter().position(|x| x == n).unwrap();
        rows.iter().map(|r| r[i]).collect()
    };
    let (first, last) = (0, rows.len() - 1);
    let expected_1: Vec<f64> = [first, last]
        .iter()
        .flat_map(|&r| {
            [
                column("time")[r],
                column("plant.m1")[r],
                column("plant.l2")[r],
            ]
        })
        .collect();
    assert_eq!(bits(&data_1.f64s()), bits(&expected_1));

    // data_2: time and the trajectories, one column per row, every value as the CSV's.
    let data_2 = &m[5];
    let varying: Vec<&String> = names.iter().filter(|n| !parameter(n)).collect();
    assert_eq!(
        (data_2.kind, data_2.rows, data_2.columns),
        (0, varying.len(), rows.len())
    );
    let expected_2: Vec<f64> = (0..rows.len())
        .flat_map(|r| varying.iter().map(move |n| (n, r)))
        .map(|(n, r)| column(n)[r])
        .collect();
    assert_eq!(bits(&data_2.f64s()), bits(&expected_2));
}

fn bits(xs: &[f64]) -> Vec<u64> {
    xs.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn a_failed_mat_run_keeps_its_rows_as_name_incomplete_mat_and_the_earlier_result() {
    let dir = tempfile::tempdir().unwrap();
    let keep = dir.path().join("keep.mat");
    let rogue = |extra: &[&str]| {
        let mut args: Vec<String> = ["run"].map(String::from).to_vec();
        args.push(packaged("test/Rogue.fmu").display().to_string());
        args.extend(["--stop", "1", "--step", "0.1", "--out"].map(String::from));
        args.push(keep.display().to_string());
        args.extend(extra.iter().map(|s| s.to_string()));
        cosim(&args)
    };
    let (code, stderr) = rogue(&[]);
    assert_eq!(code, 0, "{stderr}");
    let earlier = std::fs::read(&keep).unwrap();
    let (code, stderr) = rogue(&["--param", "Rogue.mode=1", "--param", "Rogue.fault_time=0.5"]);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("keep.incomplete.mat"), "{stderr}");
    assert!(
        stderr.contains("keep.mat is from an earlier run"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(&keep).unwrap(), earlier);
    assert_eq!(
        names_in(dir.path()),
        ["keep.incomplete.mat", "keep.incomplete.txt", "keep.mat"]
    );
    // The incomplete file is a whole trajectory file of the rows up to the fault: its
    // header's row count is the rows it holds, as many as the message says, 0 to 0.5.
    let said: usize = stderr
        .split("the run is incomplete: ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no row count in {stderr}"));
    let kept = std::fs::read(dir.path().join("keep.incomplete.mat")).unwrap();
    let m = matrices(&kept);
    let data_2 = m.iter().find(|m| m.name == "data_2").unwrap();
    let times: Vec<f64> = data_2.f64s().into_iter().step_by(data_2.rows).collect();
    assert_eq!(times.len(), data_2.columns);
    assert_eq!(times.len(), said, "{times:?}");
    assert!(
        times[0] == 0.0 && (*times.last().unwrap() - 0.5).abs() < 1e-12,
        "{times:?}"
    );
    let data_1 = m.iter().find(|m| m.name == "data_1").unwrap();
    // data_1's time row: the first and the last time kept.
    let t1 = data_1.f64s();
    assert_eq!(
        bits(&[t1[0], t1[data_1.rows]]),
        bits(&[times[0], *times.last().unwrap()])
    );
}

#[test]
fn a_mat_result_to_a_stream_is_refused_before_the_run_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    // A character device behind a name ending in .mat (a FIFO would be refused the same
    // way, but a broken check would then wait for its reader instead of failing).
    let device = dir.path().join("null.mat");
    std::os::unix::fs::symlink("/dev/null", &device).unwrap();
    let (code, stderr) = cosim(&arm(&device, "0.05"));
    assert_eq!(code, 1, "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.starts_with(&format!(
            "error: {}: a MAT result is written only to a regular file",
            device.display()
        )),
        "{stderr}"
    );
    assert_eq!(names_in(dir.path()), ["null.mat"]);
}
