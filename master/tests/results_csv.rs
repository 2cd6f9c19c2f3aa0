//! CSV results read back bit for bit; incomplete runs are never mistaken for complete ones.

// Test helpers outside #[test] functions may fail loudly too.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use master::algorithm::{Observer, Slot, Values};
use master::results::{incomplete_paths, CsvWriter, Kept};
use master::results::{quote, read_csv, Columns};
use master::system::Carrier;

fn columns() -> Columns {
    Columns {
        names: vec!["plant.q1".into(), "odd,name".into(), "controller.n".into()],
        slots: vec![
            Slot {
                carrier: Carrier::Real,
                index: 0,
            },
            Slot {
                carrier: Carrier::Real,
                index: 1,
            },
            Slot {
                carrier: Carrier::Integer,
                index: 0,
            },
        ],
    }
}

#[test]
fn values_round_trip_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.csv");
    // An earlier run's result stays untouched until this one is complete.
    std::fs::write(&path, "time\n0.0\n").unwrap();
    let mut w = CsvWriter::create(&path, columns()).unwrap();
    let tricky = [
        0.1 + 0.2,
        1.0 / 3.0,
        1e-310,
        -2.2250738585072014e-308,
        123456789.12345679,
        5e-324,
    ];
    for (k, &v) in tricky.iter().enumerate() {
        let values = Values {
            real: vec![v, -v * 7.0],
            integer: vec![k as i32 - 2],
            boolean: vec![],
            integer64: vec![],
            text: vec![],
        };
        w.record(0.1 * k as f64, &values).unwrap();
    }
    assert_eq!(
        std::fs::read(&path).unwrap(),
        b"time\n0.0\n",
        "the earlier result until the end"
    );
    w.finish().unwrap();
    use std::os::unix::fs::PermissionsExt;
    // A result file gets the permissions of any file the user creates there (umask
    // applied), not the 0600 of a temporary file.
    let plain = dir.path().join("plain");
    std::fs::write(&plain, "").unwrap();
    let mode = |p: &std::path::Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode(&path), mode(&plain) & 0o644, "{:o}", mode(&path));
    std::fs::remove_file(&plain).unwrap();
    let table = read_csv(&path).unwrap();
    assert_eq!(table.names, ["plant.q1", "odd,name", "controller.n"]);
    for (k, &v) in tricky.iter().enumerate() {
        let row = &table.rows[k];
        assert_eq!(row[0].to_bits(), (0.1 * k as f64).to_bits());
        assert_eq!(row[1].to_bits(), v.to_bits());
        assert_eq!(row[2].to_bits(), (-v * 7.0).to_bits());
        assert_eq!(row[3], (k as i32 - 2) as f64);
    }
    let header = std::fs::read_to_string(&path).unwrap();
    assert!(
        header.starts_with("time,plant.q1,\"odd,name\",controller.n\n"),
        "{header}"
    );
    assert_eq!(quote("a\"b"), "\"a\"\"b\"");
    assert_eq!(quote("plant.q1"), "plant.q1");
}

#[test]
fn an_incomplete_run_is_kept_under_a_name_that_says_so_and_the_earlier_result_stays() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.csv");
    std::fs::write(&path, "time\n0.0\n").unwrap(); // an earlier complete run
    let record = |w: &mut CsvWriter| {
        w.record(
            0.0,
            &Values {
                real: vec![1.0, 2.0],
                integer: vec![3],
                boolean: vec![],
                integer64: vec![],
                text: vec![],
            },
        )
        .unwrap()
    };
    let mut w = CsvWriter::create(&path, columns()).unwrap();
    record(&mut w);
    let kept = w
        .finish_incomplete("at t = 0.5: plant: fmi2DoStep returned fmi2Error")
        .unwrap();
    let (csv, note) = incomplete_paths(&path);
    assert_eq!(kept, Kept::File(csv.clone()));
    assert!(csv.ends_with("r.incomplete.csv"));
    assert_eq!(
        std::fs::read(&path).unwrap(),
        b"time\n0.0\n",
        "the earlier result stays until a complete one replaces it"
    );
    assert_eq!(read_csv(&csv).unwrap().rows, [vec![0.0, 1.0, 2.0, 3.0]]);
    assert!(std::fs::read_to_string(&note)
        .unwrap()
        .contains("fmi2DoStep"));
    // A second failure does not replace the first one's files: they are not its own.
    let first = std::fs::read(&csv).unwrap();
    let w = CsvWriter::create(&path, columns()).unwrap();
    let second = w.finish_incomplete("at t = 0: again").unwrap();
    assert_eq!(second, Kept::File(dir.path().join("r.incomplete-2.csv")));
    assert_eq!(std::fs::read(&csv).unwrap(), first);
    assert!(
        std::fs::read_to_string(dir.path().join("r.incomplete-2.txt"))
            .unwrap()
            .contains("again")
    );
    // A complete run replaces the earlier result and leaves the incomplete ones alone.
    let w = CsvWriter::create(&path, columns()).unwrap();
    w.finish().unwrap();
    assert_eq!(read_csv(&path).unwrap().rows.len(), 0);
    let mut names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "r.csv",
            "r.incomplete-2.csv",
            "r.incomplete-2.txt",
            "r.incomplete.csv",
            "r.incomplete.txt"
        ]
    );
}
