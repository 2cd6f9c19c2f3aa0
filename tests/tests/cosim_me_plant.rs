//! The paper's closed loop with the plant run through its Model Exchange interface
//! (`ArmControlME.ssp`: CVODE, in the master, between communication points) against the
//! all-Co-Simulation system, for every parameter set and both FMI versions.

use fmu_tests::packaged;
use fmu_tests::systems::{column, cosim, results};

fn joint_angles(ssp: &str, set: &str, extra: &[&str]) -> [Vec<f64>; 2] {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.csv");
    let system = packaged(ssp);
    let mut args = vec![
        "run",
        system.to_str().unwrap(),
        "--parameter-set",
        set,
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    let outcome = cosim(&args);
    assert_eq!(outcome.code, Some(0), "{args:?}: {}", outcome.stderr);
    let table = results(&out);
    [column(&table, "plant.q1"), column(&table, "plant.q2")]
}

fn largest_difference(a: &[Vec<f64>; 2], b: &[Vec<f64>; 2]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| {
            assert_eq!(x.len(), y.len());
            x.iter().zip(y).map(|(p, q)| (p - q).abs())
        })
        .fold(0.0, f64::max)
}

#[test]
fn the_model_exchange_plant_follows_the_co_simulation_one_within_the_tolerance() {
    for dir in ["", "fmi3/"] {
        for set in ["fig4", "fig5", "fig6", "fig7"] {
            let cs = joint_angles(&format!("{dir}ArmControl.ssp"), set, &[]);
            let tight = joint_angles(
                &format!("{dir}ArmControlME.ssp"),
                set,
                &["--tolerance", "1e-9"],
            );
            let loose = joint_angles(
                &format!("{dir}ArmControlME.ssp"),
                set,
                &["--tolerance", "1e-6"],
            );
            let (tight, loose) = (
                largest_difference(&cs, &tight),
                largest_difference(&cs, &loose),
            );
            // The controller's torque changes at every one of the 10^4 points, and CVODE
            // restarts there; each interval is integrated to a relative 1e-9 of angles below
            // 2 rad, so the global error stays under 10^4 * 1e-9 (measured: 1e-7 to 9e-7).
            assert!(tight < 1e-5, "{dir}{set}: {tight:e} rad at rtol 1e-9");
            // And it follows the tolerance: 1000 times looser, at least 100 times worse
            // (measured: 380 to 680 times), so the agreement is not the CS plant's own.
            assert!(loose > 100.0 * tight, "{dir}{set}: {loose:e} vs {tight:e}");
        }
    }
}
