//! Two studies on top of the paper's experiments.
//!
//! - Coupling error: how far the co-simulation (the monolithic twin, which
//!   `tests/cosim_twin.rs` proves equal to `cosim` bit for bit) is from the continuous-time
//!   design, as a function of the communication step, for both algorithms and every
//!   variant, with the fitted order of convergence.
//! - Robustness: the controller's nominal model off by +/-20 % in m2 or l2 (the plant
//!   unchanged) and the disturbance amplitude scaled, with the peak tracking error after
//!   2 s for every variant.
//!
//! Runs are independent, so they are spread over the available cores with
//! `std::thread::scope`.

use std::thread;

use crate::continuous::{self, Options, Stats};
use crate::metrics::{Summary, Trajectory};
use crate::monolithic::{simulate_setup, Algorithm, Setup, SimulationError};

/// The paper's experiments, in figure order.
pub const SETS: [&str; 4] = ["fig4", "fig5", "fig6", "fig7"];
/// Communication steps of the coupling study, s.
pub const STEPS: [f64; 7] = [1e-2, 5e-3, 2e-3, 1e-3, 5e-4, 2e-4, 1e-4];
/// Length of every run, s: the paper's.
pub const T_END: f64 = 10.0;

/// Runs `jobs` on up to `available_parallelism` threads, results in job order.
pub(crate) fn parallel<J: Sync, R: Send>(jobs: &[J], run: impl Fn(&J) -> R + Sync) -> Vec<R> {
    let workers = thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(jobs.len().max(1));
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut results: Vec<(usize, R)> = thread::scope(|scope| {
        let handles: Vec<_> = (0..workers)
            .map(|_| {
                scope.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        let Some(job) = jobs.get(i) else { break };
                        mine.push((i, run(job)));
                    }
                    mine
                })
            })
            .collect();
        // A worker only panics if `run` does, which is a bug worth seeing as one.
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    });
    results.sort_by_key(|(i, _)| *i);
    results.into_iter().map(|(_, r)| r).collect()
}

/// Least-squares slope of `log y` against `log x` over the points where both are finite
/// and positive; NaN with fewer than two such points.
pub fn fitted_order(x: &[f64], y: &[f64]) -> f64 {
    let points: Vec<(f64, f64)> = x
        .iter()
        .zip(y)
        .filter(|(a, b)| a.is_finite() && b.is_finite() && **a > 0.0 && **b > 0.0)
        .map(|(a, b)| (a.ln(), b.ln()))
        .collect();
    if points.len() < 2 {
        return f64::NAN;
    }
    let n = points.len() as f64;
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    sxy / sxx
}

/// The (h, deviation) points of one variant and algorithm.
#[derive(Clone, Debug, PartialEq)]
pub struct CouplingSeries {
    pub set: String,
    pub algorithm: Algorithm,
    /// Communication step, s.
    pub h: Vec<f64>,
    /// Largest |q - q_ref| over both links and all communication points, rad; infinite
    /// where the co-simulation diverged.
    pub q_deviation: Vec<f64>,
    /// Largest over the links of |peak |tau| - peak |tau_ref||, N.m (the peaks over the
    /// whole run). Zero where both peaks are the torque at t = 0, which the co-simulation
    /// computes from the same state as the reference.
    pub peak_tau_deviation: Vec<f64>,
    /// Least-squares slope of log(q_deviation) against log(h).
    pub q_order: f64,
    /// The same for the peak torque (over its non-zero points).
    pub peak_tau_order: f64,
}

/// The coupling study: one series per variant and algorithm, and each reference's account.
#[derive(Clone, Debug, PartialEq)]
pub struct CouplingStudy {
    pub series: Vec<CouplingSeries>,
    /// Per set, the continuous reference's integrator statistics.
    pub references: Vec<(String, Stats)>,
    pub options: Options,
}

/// Largest deviations of a co-simulation at step `h` from a reference sampled every
/// `options.output_step`: `(q, peak tau)`.
fn deviation(run: &Trajectory, reference: &Trajectory, h: f64, output_step: f64) -> (f64, f64) {
    let stride = (h / output_step).round() as usize;
    let mut q_dev: f64 = 0.0;
    for (k, q) in run.q.iter().enumerate() {
        let Some(r) = reference.q.get(k * stride) else {
            return (f64::NAN, f64::NAN);
        };
        q_dev = q_dev.max((q[0] - r[0]).abs()).max((q[1] - r[1]).abs());
    }
    let (a, b) = (Summary::of(run).peak_tau, Summary::of(reference).peak_tau);
    let tau_dev = (a[0] - b[0]).abs().max((a[1] - b[1]).abs());
    (q_dev, tau_dev)
}

/// Runs the coupling study with the default reference [`Options`].
pub fn coupling_study() -> Result<CouplingStudy, SimulationError> {
    coupling_study_with(&SETS, &STEPS, T_END, &Options::default())
}

/// The coupling study over chosen sets, steps (multiples of `options.output_step`) and
/// length.
pub fn coupling_study_with(
    sets: &[&str],
    steps: &[f64],
    t_end: f64,
    options: &Options,
) -> Result<CouplingStudy, SimulationError> {
    let setups: Vec<Setup> = sets
        .iter()
        .map(|s| Setup::paper(s))
        .collect::<Result<_, _>>()?;
    let references = parallel(&setups, |s| continuous::simulate_setup(s, t_end, options));
    let references: Vec<continuous::Reference> =
        references.into_iter().collect::<Result<_, _>>()?;
    let mut jobs = Vec::new();
    for (i, _) in sets.iter().enumerate() {
        for algorithm in [Algorithm::GaussSeidel, Algorithm::Jacobi] {
            for &h in steps {
                jobs.push((i, algorithm, h));
            }
        }
    }
    // Longest runs first, so that the two workers finish together.
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by(|&a, &b| jobs[a].2.total_cmp(&jobs[b].2));
    let sorted: Vec<(usize, Algorithm, f64)> = order.iter().map(|&i| jobs[i]).collect();
    let results = parallel(&sorted, |&(i, algorithm, h)| {
        match simulate_setup(&setups[i], algorithm, h, t_end) {
            Ok(run) => deviation(&run, &references[i].trajectory, h, options.output_step),
            // A diverged or failed co-simulation is infinitely far from the reference.
            Err(_) => (f64::INFINITY, f64::INFINITY),
        }
    });
    let mut by_job = vec![(0.0, 0.0); jobs.len()];
    for (slot, result) in order.iter().zip(results) {
        by_job[*slot] = result;
    }
    let mut series = Vec::new();
    let mut j = 0;
    for set in sets {
        for algorithm in [Algorithm::GaussSeidel, Algorithm::Jacobi] {
            let points = &by_job[j..j + steps.len()];
            j += steps.len();
            let q_deviation: Vec<f64> = points.iter().map(|p| p.0).collect();
            let peak_tau_deviation: Vec<f64> = points.iter().map(|p| p.1).collect();
            series.push(CouplingSeries {
                set: set.to_string(),
                algorithm,
                h: steps.to_vec(),
                q_order: fitted_order(steps, &q_deviation),
                peak_tau_order: fitted_order(steps, &peak_tau_deviation),
                q_deviation,
                peak_tau_deviation,
            });
        }
    }
    Ok(CouplingStudy {
        series,
        references: sets
            .iter()
            .zip(&references)
            .map(|(s, r)| (s.to_string(), r.stats))
            .collect(),
        options: *options,
    })
}

fn algorithm_name(a: Algorithm) -> &'static str {
    match a {
        Algorithm::GaussSeidel => "Gauss-Seidel",
        Algorithm::Jacobi => "Jacobi",
    }
}

impl CouplingStudy {
    /// Two tables (q, peak torque): a row per variant and algorithm, a column per step, the
    /// fitted order last; then the references' integrator account.
    pub fn to_markdown(&self) -> String {
        let mut md = String::new();
        let steps = self.series.first().map_or(&[][..], |s| &s.h[..]);
        let head = |title: &str| {
            let mut line = format!("| {title} | algorithm |");
            for h in steps {
                line.push_str(&format!(" h = {h:e} s |"));
            }
            line.push_str(" order |\n");
            line.push_str(&"| --- ".repeat(steps.len() + 3));
            line.push_str("|\n");
            line
        };
        let cell = |v: f64| {
            if v.is_finite() {
                format!(" {v:.2e} |")
            } else {
                " diverged |".to_string()
            }
        };
        md.push_str("Largest |q - q_ref| over both links and all communication points [rad]:\n\n");
        md.push_str(&head("set"));
        for s in &self.series {
            md.push_str(&format!("| {} | {} |", s.set, algorithm_name(s.algorithm)));
            for v in &s.q_deviation {
                md.push_str(&cell(*v));
            }
            md.push_str(&format!(" {:.2} |\n", s.q_order));
        }
        md.push_str("\nLargest |peak |tau| - peak |tau_ref|| over both links [N.m] (0: both peaks are the torque at t = 0):\n\n");
        md.push_str(&head("set"));
        for s in &self.series {
            md.push_str(&format!("| {} | {} |", s.set, algorithm_name(s.algorithm)));
            for v in &s.peak_tau_deviation {
                md.push_str(&cell(*v));
            }
            md.push_str(&format!(" {:.2} |\n", s.peak_tau_order));
        }
        md.push_str(&format!(
            "\nReferences: Dormand-Prince 5(4), rtol {:e}, atol {:e}, step floor {:e} s (classic SMC) and {:e} s (variants 2-4):\n\n\
             | set | accepted | rejected | forced at the floor | worst forced error / tol | smallest free step [s] | tolerance met |\n\
             | --- | --- | --- | --- | --- | --- | --- |\n",
            self.options.rtol, self.options.atol, self.options.min_step_sign, self.options.min_step
        ));
        for (set, st) in &self.references {
            md.push_str(&format!(
                "| {set} | {} | {} | {} | {:.1e} | {:.1e} | {} |\n",
                st.accepted,
                st.rejected,
                st.forced,
                st.worst_forced_error,
                st.smallest_step,
                if st.tolerance_met() { "yes" } else { "no" }
            ));
        }
        md
    }
}

/// A deviation of the controller's nominal model from the plant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ModelError {
    Exact,
    /// The controller's m2 is the plant's times this factor.
    M2(f64),
    /// The controller's l2 is the plant's times this factor.
    L2(f64),
}

impl ModelError {
    pub const CASES: [ModelError; 5] = [
        ModelError::Exact,
        ModelError::M2(0.8),
        ModelError::M2(1.2),
        ModelError::L2(0.8),
        ModelError::L2(1.2),
    ];

    fn apply(self, setup: &mut Setup) {
        match self {
            ModelError::Exact => {}
            ModelError::M2(f) => setup.controller.m2 = setup.plant.m2 * f,
            ModelError::L2(f) => setup.controller.l2 = setup.plant.l2 * f,
        }
    }

    pub fn label(self) -> String {
        let pct = |f: f64| format!("{:+.0} %", (f - 1.0) * 100.0);
        match self {
            ModelError::Exact => "exact".to_string(),
            ModelError::M2(f) => format!("m2 {}", pct(f)),
            ModelError::L2(f) => format!("l2 {}", pct(f)),
        }
    }
}

/// Disturbance scale factors of the robustness study.
pub const DISTURBANCE_SCALES: [f64; 4] = [0.5, 1.0, 2.0, 4.0];

/// One case of the robustness study for every variant.
#[derive(Clone, Debug, PartialEq)]
pub struct RobustnessRow {
    pub model: ModelError,
    pub disturbance_scale: f64,
    /// Per set (in [`SETS`] order), the largest |q - qd| over both links for t >= 2 s, rad;
    /// infinite where the run failed.
    pub peak_err_after_2s: Vec<f64>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct RobustnessStudy {
    pub sets: Vec<String>,
    pub rows: Vec<RobustnessRow>,
    /// Communication step and algorithm of every run.
    pub h: f64,
    pub algorithm: Algorithm,
}

/// Every model error with every disturbance scale, every variant, Gauss-Seidel at 1 ms.
pub fn robustness_study() -> RobustnessStudy {
    let mut jobs = Vec::new();
    for model in ModelError::CASES {
        for scale in DISTURBANCE_SCALES {
            for set in SETS {
                jobs.push((model, scale, set));
            }
        }
    }
    let h = 1e-3;
    let algorithm = Algorithm::GaussSeidel;
    let results = parallel(&jobs, |&(model, scale, set)| {
        let run = Setup::paper(set).and_then(|s| {
            let mut setup = s.with_disturbance_scaled(scale);
            model.apply(&mut setup);
            simulate_setup(&setup, algorithm, h, T_END)
        });
        match run {
            Ok(t) => {
                let p = Summary::of(&t).peak_err_steady;
                p[0].max(p[1])
            }
            Err(_) => f64::INFINITY,
        }
    });
    let rows = results
        .chunks(SETS.len())
        .zip(jobs.chunks(SETS.len()))
        .map(|(r, j)| RobustnessRow {
            model: j[0].0,
            disturbance_scale: j[0].1,
            peak_err_after_2s: r.to_vec(),
        })
        .collect();
    RobustnessStudy {
        sets: SETS.iter().map(|s| s.to_string()).collect(),
        rows,
        h,
        algorithm,
    }
}

impl RobustnessStudy {
    pub fn to_markdown(&self) -> String {
        let mut md = format!(
            "Peak |q - qd| over both links for t >= 2 s [rad] ({}, h = {:e} s); the plant is \
             the paper's, the controller's nominal model is off as listed:\n\n| nominal model | disturbance |",
            algorithm_name(self.algorithm),
            self.h
        );
        for s in &self.sets {
            md.push_str(&format!(" {s} |"));
        }
        md.push('\n');
        md.push_str(&"| --- ".repeat(self.sets.len() + 2));
        md.push_str("|\n");
        for r in &self.rows {
            md.push_str(&format!(
                "| {} | x {} |",
                r.model.label(),
                r.disturbance_scale
            ));
            for v in &r.peak_err_after_2s {
                if v.is_finite() {
                    md.push_str(&format!(" {v:.2e} |"));
                } else {
                    md.push_str(" failed |");
                }
            }
            md.push('\n');
        }
        md
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fitted_order_recovers_a_power_law() {
        let x = [1e-2, 5e-3, 1e-3];
        let y: Vec<f64> = x.iter().map(|h: &f64| 3.0 * h.powf(1.5)).collect();
        assert!((fitted_order(&x, &y) - 1.5).abs() < 1e-12);
        // Non-finite and zero points are left out of the fit.
        let y2 = [f64::INFINITY, y[1], y[2]];
        assert!((fitted_order(&x, &y2) - 1.5).abs() < 1e-12);
        assert!(fitted_order(&x, &[0.0, 0.0, 1.0]).is_nan());
    }
}

/// Variant 4 with and without conditional integration of the estimate (the controller's
/// `anti_windup` parameter, off by default): the windup that the claims table measures
/// (while the limit holds tau1 at 0, s1 stays large and the estimate of link 1 integrates
/// it, to be unwound after 0.5 s by the slow adaptation).
#[derive(Clone, Debug, PartialEq)]
pub struct AntiWindup {
    /// Summaries of variant 3, variant 4 as the paper has it, and variant 4 with the
    /// estimate frozen while the limit is active.
    pub variant3: Summary,
    pub variant4: Summary,
    pub variant4_frozen: Summary,
    /// Peak |tau_d_hat1| while t < 0.5 s, same order.
    pub estimate_peak_initial: [f64; 3],
    /// The three runs, same order, for the figure.
    pub runs: [Trajectory; 3],
}

/// Runs the comparison at 1 ms.
pub fn anti_windup_study() -> Result<AntiWindup, SimulationError> {
    let h = 1e-3;
    let v3 = simulate_setup(&Setup::paper("fig6")?, Algorithm::GaussSeidel, h, T_END)?;
    let v4 = simulate_setup(&Setup::paper("fig7")?, Algorithm::GaussSeidel, h, T_END)?;
    // The controller's anti_windup option: both components of the estimate are frozen where
    // the limit raised tau1. Freezing only link 1's was tried and is worse than none (link
    // 2's surface, coupled through M^-1, winds link 1's estimate up after all; settling
    // 2.1 s on link 1).
    let mut with_option = Setup::paper("fig7")?;
    with_option.controller.anti_windup = 1;
    let frozen = simulate_setup(&with_option, Algorithm::GaussSeidel, h, T_END)?;
    let peak = |t: &Trajectory| {
        (0..t.len())
            .filter(|&k| t.time[k] < crate::metrics::INITIAL_PHASE)
            .map(|k| t.tau_d_hat[k][0].abs())
            .fold(0.0, f64::max)
    };
    Ok(AntiWindup {
        estimate_peak_initial: [peak(&v3), peak(&v4), peak(&frozen)],
        variant3: Summary::of(&v3),
        variant4: Summary::of(&v4),
        variant4_frozen: Summary::of(&frozen),
        runs: [v3, v4, frozen],
    })
}

impl AntiWindup {
    pub fn to_markdown(&self) -> String {
        let mut md = String::from(
            "| run | settle 1 [s] | settle 2 [s] | peak tau 1 (t<=0.5) [N.m] | peak tau 2 (t<=0.5) [N.m] | peak \\|tau_d_hat1\\| (t<0.5) [N.m] | RMS est. err 1 (2..10 s) [N.m] |\n\
             | --- | --- | --- | --- | --- | --- | --- |\n",
        );
        let rows = [
            ("variant 3 (fig6)", &self.variant3),
            ("variant 4 (fig7)", &self.variant4),
            (
                "variant 4, estimate frozen while limited",
                &self.variant4_frozen,
            ),
        ];
        for ((name, s), peak) in rows.iter().zip(self.estimate_peak_initial) {
            let f = |v: Option<f64>| v.map_or("never".to_string(), |x| format!("{x:.3}"));
            md.push_str(&format!(
                "| {name} | {} | {} | {:.1} | {:.1} | {peak:.1} | {:.3} |\n",
                f(s.settle_time[0]),
                f(s.settle_time[1]),
                s.peak_tau_initial[0],
                s.peak_tau_initial[1],
                s.rms_estimate_err_steady[0],
            ));
        }
        md
    }
}

/// Adaptation rates of the lambda sweep: the paper's 80 times powers of sqrt(2), up to 512
/// times it.
pub fn lambda_grid() -> Vec<f64> {
    (0..=18)
        .map(|k| 80.0 * 2f64.powf(f64::from(k) / 2.0))
        .collect()
}

/// One adaptation rate of the sweep: the estimate's RMS error per link over 2..10 s, the
/// peak tracking error after 2 s and the initial torque peak, or `None` where the run failed.
#[derive(Clone, Debug, PartialEq)]
pub struct LambdaPoint {
    pub lambda: f64,
    pub rms_estimate_err: Option<[f64; 2]>,
    pub peak_err_steady: Option<f64>,
    pub peak_tau_initial: Option<[f64; 2]>,
}

impl LambdaPoint {
    /// The worse link's RMS error (infinite for a failed run).
    pub fn worst_rms(&self) -> f64 {
        self.rms_estimate_err
            .map_or(f64::INFINITY, |r| r[0].max(r[1]))
    }

    /// Whether the run still tracks: |q - qd| below the settling threshold after 2 s.
    pub fn tracks(&self) -> bool {
        self.peak_err_steady
            .is_some_and(|e| e < crate::metrics::SETTLE_THRESHOLD)
    }
}

/// The sweep of one experiment's adaptation rate at one communication step, everything else
/// as printed.
#[derive(Clone, Debug, PartialEq)]
pub struct LambdaSweep {
    pub set: String,
    /// Communication step of every run, s.
    pub h: f64,
    pub points: Vec<LambdaPoint>,
    /// The smallest lambda at which the RMS error is below [`crate::claims::GOOD_ESTIMATE_RMS`]
    /// on both links while the run still tracks, refined by bisection (in log lambda) between
    /// the grid points around the crossing; `None` if no grid point gets there.
    pub first_good: Option<LambdaPoint>,
    /// The grid point with the smallest worse-link RMS error among those that still track.
    pub best: Option<LambdaPoint>,
    /// The smallest grid rate at which the run no longer tracks (or fails).
    pub loses_tracking_from: Option<f64>,
}

impl LambdaSweep {
    /// "Fig. 5 (variant 2), h = 1 ms".
    pub fn label(&self) -> String {
        format!(
            "{}, h = {} ms",
            crate::sets::short_label(&self.set),
            self.h * 1e3
        )
    }
}

fn lambda_point(set: &str, h: f64, lambda: f64) -> LambdaPoint {
    let run = Setup::paper(set).and_then(|mut s| {
        s.controller.lambda = lambda;
        simulate_setup(&s, Algorithm::GaussSeidel, h, T_END)
    });
    match run {
        Ok(t) => {
            let s = Summary::of(&t);
            LambdaPoint {
                lambda,
                rms_estimate_err: Some(s.rms_estimate_err_steady),
                peak_err_steady: Some(s.peak_err_steady[0].max(s.peak_err_steady[1])),
                peak_tau_initial: Some(s.peak_tau_initial),
            }
        }
        Err(_) => LambdaPoint {
            lambda,
            rms_estimate_err: None,
            peak_err_steady: None,
            peak_tau_initial: None,
        },
    }
}

fn good(p: &LambdaPoint) -> bool {
    p.tracks() && p.worst_rms() < crate::claims::GOOD_ESTIMATE_RMS
}

/// What the adaptation rate must be for the estimate claims to hold: each `(set, h)` of
/// `cases` run at every rate of [`lambda_grid`] (Gauss-Seidel, 10 s, the twin of `cosim`),
/// then the crossing refined by six bisections between the last bad and the first good grid
/// rate.
pub fn lambda_sweep(cases: &[(&str, f64)]) -> Vec<LambdaSweep> {
    let grid = lambda_grid();
    let jobs: Vec<(usize, f64)> = (0..cases.len())
        .flat_map(|i| grid.iter().map(move |&l| (i, l)))
        .collect();
    // The runs at the smaller step are the long ones: start them first.
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by(|&a, &b| cases[jobs[a].0].1.total_cmp(&cases[jobs[b].0].1));
    let sorted: Vec<(usize, f64)> = order.iter().map(|&i| jobs[i]).collect();
    let results = parallel(&sorted, |&(i, lambda)| {
        lambda_point(cases[i].0, cases[i].1, lambda)
    });
    let mut points: Vec<Option<LambdaPoint>> = vec![None; jobs.len()];
    for (slot, p) in order.iter().zip(results) {
        points[*slot] = Some(p);
    }
    let mut sweeps: Vec<LambdaSweep> = cases
        .iter()
        .enumerate()
        .map(|(i, (set, h))| {
            let mine: Vec<LambdaPoint> = points
                .iter()
                .zip(&jobs)
                .filter(|(_, j)| j.0 == i)
                .filter_map(|(p, _)| p.clone())
                .collect();
            let best = mine
                .iter()
                .filter(|p| p.tracks())
                .min_by(|a, b| a.worst_rms().total_cmp(&b.worst_rms()))
                .cloned();
            let loses_tracking_from = mine.iter().find(|p| !p.tracks()).map(|p| p.lambda);
            LambdaSweep {
                set: set.to_string(),
                h: *h,
                points: mine,
                first_good: None,
                best,
                loses_tracking_from,
            }
        })
        .collect();
    let refined = parallel(&sweeps, |sweep| {
        let at = sweep.points.iter().position(good)?;
        if at == 0 {
            return Some(sweep.points[0].clone());
        }
        let (mut lo, mut hi) = (sweep.points[at - 1].lambda, sweep.points[at].clone());
        for _ in 0..6 {
            let mid = (lo * hi.lambda).sqrt();
            let p = lambda_point(&sweep.set, sweep.h, mid);
            if good(&p) {
                hi = p;
            } else {
                lo = mid;
            }
        }
        Some(hi)
    });
    for (sweep, first) in sweeps.iter_mut().zip(refined) {
        sweep.first_good = first;
    }
    sweeps
}

/// `lambda_sweep.csv`: one row per set, step and rate.
pub fn lambda_sweep_csv(sweeps: &[LambdaSweep]) -> String {
    let mut csv = String::from(
        "set,h,lambda,rms_estimate_err1,rms_estimate_err2,peak_err_after_2s,peak_tau1_initial,peak_tau2_initial\n",
    );
    let f = |v: Option<f64>| v.map_or(String::from("NaN"), |x| format!("{x:?}"));
    for s in sweeps {
        for p in &s.points {
            csv.push_str(&format!(
                "{},{:?},{:?},{},{},{},{},{}\n",
                s.set,
                s.h,
                p.lambda,
                f(p.rms_estimate_err.map(|r| r[0])),
                f(p.rms_estimate_err.map(|r| r[1])),
                f(p.peak_err_steady),
                f(p.peak_tau_initial.map(|r| r[0])),
                f(p.peak_tau_initial.map(|r| r[1])),
            ));
        }
    }
    csv
}

/// The virtual-control gain `k1` at which link `link`'s settling time of `set` is `target`
/// seconds, everything else as printed: bisection over `k1` in `[1e-3, 20]`, where a larger
/// `k1` settles sooner (on the surface `de1 = -(c + k1) e1`). `None` when even the smallest
/// `k1` settles before `target` or the largest after it. Returns `(k1, settling time)`.
pub fn k1_for_settle_time(set: &str, link: usize, target: f64) -> Option<(f64, f64)> {
    let settle = |k1: f64| -> Option<f64> {
        let mut s = Setup::paper(set).ok()?;
        s.controller.k1 = k1;
        let t = simulate_setup(&s, Algorithm::GaussSeidel, 1e-3, T_END).ok()?;
        Summary::of(&t).settle_time[link]
    };
    let (mut lo, mut hi) = (1e-3, 20.0);
    if settle(lo)? < target || settle(hi)? > target {
        return None;
    }
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        if settle(mid)? > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some((hi, settle(hi)?))
}

/// The names of the anti-windup comparison's runs, in [`AntiWindup::runs`] order.
pub const ANTI_WINDUP_RUNS: [&str; 3] = [
    "variant 3 (fig6)",
    "variant 4 (fig7)",
    "variant 4, estimate frozen while limited",
];

impl AntiWindup {
    /// `anti_windup.csv`: time, then per run tau1, tau_d_hat1 and q1 - qd1, over `[0, window]`.
    pub fn to_csv(&self, window: f64) -> String {
        let mut csv = String::from("time");
        for tag in ["v3", "v4", "v4_frozen"] {
            csv.push_str(&format!(",{tag}.tau1,{tag}.tau_d_hat1,{tag}.err1"));
        }
        csv.push('\n');
        let rows = self.runs[0]
            .time
            .iter()
            .take_while(|t| **t <= window)
            .count();
        for k in 0..rows {
            csv.push_str(&format!("{:?}", self.runs[0].time[k]));
            for run in &self.runs {
                match (
                    run.tau.get(k),
                    run.tau_d_hat.get(k),
                    run.q.get(k),
                    run.qd.get(k),
                ) {
                    (Some(tau), Some(hat), Some(q), Some(qd)) => {
                        csv.push_str(&format!(",{:?},{:?},{:?}", tau[0], hat[0], q[0] - qd[0]))
                    }
                    _ => csv.push_str(",NaN,NaN,NaN"),
                }
            }
            csv.push('\n');
        }
        csv
    }
}

impl RobustnessStudy {
    /// `robustness.csv`: one row per case and set.
    pub fn to_csv(&self) -> String {
        let mut csv = String::from("nominal_model,disturbance_scale,set,peak_err_after_2s\n");
        for r in &self.rows {
            for (set, v) in self.sets.iter().zip(&r.peak_err_after_2s) {
                csv.push_str(&format!(
                    "{},{:?},{set},{v:?}\n",
                    r.model.label(),
                    r.disturbance_scale
                ));
            }
        }
        csv
    }
}

impl CouplingStudy {
    /// `coupling.csv`: one row per set, algorithm and step.
    pub fn to_csv(&self) -> String {
        let mut csv = String::from("set,algorithm,h,q_deviation,peak_tau_deviation\n");
        for s in &self.series {
            for ((h, q), tau) in s.h.iter().zip(&s.q_deviation).zip(&s.peak_tau_deviation) {
                csv.push_str(&format!(
                    "{},{},{h:?},{q:?},{tau:?}\n",
                    s.set,
                    algorithm_name(s.algorithm)
                ));
            }
        }
        csv
    }
}
