//! The coupling study by method: what each way of choosing the communication step and the
//! inputs over it costs, in `fmi2DoStep` calls, for the error it leaves. Unlike the
//! coupling study of [`crate::studies`], which runs the monolithic twin, these are runs of
//! the master itself (`master::algorithm`) on the FMUs of `ArmControl.ssp`, since input
//! extrapolation and the adaptive step exist only there; each is a `cosim run` without
//! the process, with the counts `--stats` writes.
//!
//! The methods: the fixed step holding the inputs, the fixed step with linear and
//! quadratic input extrapolation (`--extrapolation 1|2`, with the fitted order), and the
//! error-controlled step (`--adaptive RTOL`) holding the inputs and extrapolating them
//! linearly. Each is compared with the continuous-time reference (Dormand-Prince 5(4) at
//! rtol 1e-10) at the 1 ms rows.

use std::path::Path;

use master::algorithm::adaptive::Stats;
use master::algorithm::{Observer, Values};
use master::run::{AdaptiveSpec, RunSpec};

use crate::continuous::{self, Options};
use crate::monolithic::Setup;
use crate::studies::{fitted_order, parallel};

/// The rows every method is compared at, s.
pub const ROW_INTERVAL: f64 = 1e-3;

/// How the communication step and the inputs over it are chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Method {
    /// `--step h --extrapolation ORDER`.
    Fixed { extrapolation: u8 },
    /// `--adaptive RTOL --extrapolation ORDER` (first step 1 ms, atol = rtol).
    Adaptive { extrapolation: u8 },
}

impl Method {
    pub fn label(&self) -> String {
        let inputs = |order: u8| match order {
            0 => "hold",
            1 => "linear extrapolation",
            _ => "quadratic extrapolation",
        };
        match self {
            Method::Fixed { extrapolation } => format!("fixed step, {}", inputs(*extrapolation)),
            Method::Adaptive { extrapolation } => {
                format!("adaptive step, {}", inputs(*extrapolation))
            }
        }
    }
}

/// One run of one method.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MethodPoint {
    /// The step h (fixed) or the relative tolerance (adaptive).
    pub setting: f64,
    /// Largest |q - q_ref| over both links and every row, rad.
    pub q_error: f64,
    pub stats: Stats,
}

#[derive(Clone, Debug, PartialEq)]
pub struct MethodSeries {
    pub set: String,
    pub method: Method,
    pub points: Vec<MethodPoint>,
    /// Fixed steps: the least-squares slope of log(error) against log(h).
    pub order: Option<f64>,
}

/// Which runs to make.
#[derive(Clone, Debug, PartialEq)]
pub struct MethodPlan {
    pub sets: Vec<String>,
    pub t_end: f64,
    /// Steps of the fixed step holding the inputs.
    pub hold_steps: Vec<f64>,
    /// Steps of the fixed step with extrapolation.
    pub extrapolation_steps: Vec<f64>,
    /// Tolerances of the adaptive step.
    pub tolerances: Vec<f64>,
}

impl MethodPlan {
    /// The report's: fig5 and fig6 over 10 s; the hold down to 2.5 us, where its error
    /// crosses 1e-5 rad; the adaptive step from 1e-4 to 1e-8.
    pub fn report() -> MethodPlan {
        MethodPlan {
            sets: vec!["fig5".into(), "fig6".into()],
            t_end: 10.0,
            hold_steps: vec![1e-3, 1e-4, 1e-5, 2.5e-6],
            extrapolation_steps: vec![1e-3, 5e-4, 2e-4, 1e-4],
            tolerances: vec![1e-4, 1e-5, 1e-6, 1e-7, 1e-8],
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct MethodStudy {
    pub plan: MethodPlan,
    pub series: Vec<MethodSeries>,
}

/// Keeps `(t, q1, q2)` of each row.
struct Angles {
    slots: [usize; 2],
    rows: Vec<[f64; 3]>,
}

impl Observer for Angles {
    fn record(&mut self, time: f64, values: &Values) -> std::io::Result<()> {
        let [a, b] = self.slots.map(|s| values.real[s]);
        self.rows.push([time, a, b]);
        Ok(())
    }
}

/// One run of `method` at `setting` on `set`: its rows' angles and its counts.
fn run_one(
    ssp: &Path,
    set: &str,
    method: Method,
    setting: f64,
    t_end: f64,
) -> Result<(Vec<[f64; 3]>, Stats), String> {
    let (Method::Fixed { extrapolation } | Method::Adaptive { extrapolation }) = method;
    // `cosim run --step h` or, for the adaptive step, `--adaptive RTOL --step 1e-3`, with
    // rows every 1 ms.
    let (step, adaptive) = match method {
        Method::Fixed { .. } => (setting, None),
        Method::Adaptive { .. } => (ROW_INTERVAL, Some(AdaptiveSpec::new(setting))),
    };
    let spec = RunSpec {
        parameter_set: Some(set.to_string()),
        start: Some(0.0),
        stop: Some(t_end),
        step: Some(step),
        output_interval: Some(ROW_INTERVAL),
        extrapolation,
        adaptive,
        variables: vec!["plant.q1".into(), "plant.q2".into()],
        ..RunSpec::new(ssp)
    };
    let mut prepared = spec.prepare().map_err(|e| e.to_string())?;
    let [q1, q2] = [0, 1].map(|c| prepared.columns.slots[c].index);
    let mut angles = Angles {
        slots: [q1, q2],
        rows: Vec::with_capacity((t_end / ROW_INTERVAL) as usize + 2),
    };
    let mut slaves = prepared.instantiate().map_err(|e| e.to_string())?;
    let report = prepared
        .run(&mut slaves, &mut angles)
        .map_err(|e| e.to_string())?;
    let stats = report
        .stats
        .ok_or_else(|| format!("{}: the run counted no steps", ssp.display()))?;
    Ok((angles.rows, stats))
}

/// Largest |q - q_ref| over the rows, the reference sampled every `output_step`.
fn q_error(rows: &[[f64; 3]], reference: &crate::metrics::Trajectory, output_step: f64) -> f64 {
    rows.iter().fold(0.0, |worst: f64, row| {
        let k = (row[0] / output_step).round() as usize;
        match reference.q.get(k) {
            Some(r) => worst.max((row[1] - r[0]).abs()).max((row[2] - r[1]).abs()),
            None => f64::NAN,
        }
    })
}

/// Runs every method of `plan` on `ssp` (the packaged `ArmControl.ssp`).
pub fn method_study(ssp: &Path, plan: &MethodPlan) -> Result<MethodStudy, String> {
    let options = Options::default();
    let setups: Vec<Setup> = plan
        .sets
        .iter()
        .map(|s| Setup::paper(s).map_err(|e| e.to_string()))
        .collect::<Result<_, _>>()?;
    let references = parallel(&setups, |s| {
        continuous::simulate_setup(s, plan.t_end, &options)
    });
    let references: Vec<continuous::Reference> = references
        .into_iter()
        .collect::<Result<_, _>>()
        .map_err(|e| e.to_string())?;
    let methods: Vec<(Method, &[f64])> = vec![
        (Method::Fixed { extrapolation: 0 }, &plan.hold_steps),
        (
            Method::Fixed { extrapolation: 1 },
            &plan.extrapolation_steps,
        ),
        (
            Method::Fixed { extrapolation: 2 },
            &plan.extrapolation_steps,
        ),
        (Method::Adaptive { extrapolation: 0 }, &plan.tolerances),
        (Method::Adaptive { extrapolation: 1 }, &plan.tolerances),
    ];
    let mut jobs = Vec::new();
    for set in 0..plan.sets.len() {
        for (m, (method, settings)) in methods.iter().enumerate() {
            for &setting in settings.iter() {
                jobs.push((set, m, *method, setting));
            }
        }
    }
    let results = parallel(&jobs, |&(set, _, method, setting)| {
        run_one(ssp, &plan.sets[set], method, setting, plan.t_end).map(|(rows, stats)| {
            MethodPoint {
                setting,
                q_error: q_error(&rows, &references[set].trajectory, options.output_step),
                stats,
            }
        })
    });
    let mut series: Vec<MethodSeries> = Vec::new();
    for (&(set, m, method, _), point) in jobs.iter().zip(results) {
        let point = point?;
        match series
            .iter_mut()
            .find(|s| s.set == plan.sets[set] && s.method == method)
        {
            Some(s) => s.points.push(point),
            None => series.push(MethodSeries {
                set: plan.sets[set].clone(),
                method: methods[m].0,
                points: vec![point],
                order: None,
            }),
        }
    }
    for s in &mut series {
        if let Method::Fixed { .. } = s.method {
            let h: Vec<f64> = s.points.iter().map(|p| p.setting).collect();
            let e: Vec<f64> = s.points.iter().map(|p| p.q_error).collect();
            s.order = Some(fitted_order(&h, &e));
        }
    }
    Ok(MethodStudy {
        plan: plan.clone(),
        series,
    })
}

impl MethodStudy {
    /// The series of `method` on `set`.
    pub fn series(&self, set: &str, method: Method) -> Option<&MethodSeries> {
        self.series
            .iter()
            .find(|s| s.set == set && s.method == method)
    }

    /// The fewest `fmi2DoStep` calls with which `method` reached an error of at most
    /// `error` on `set`, among the runs made.
    pub fn calls_to_reach(&self, set: &str, method: Method, error: f64) -> Option<u64> {
        self.series(set, method)?
            .points
            .iter()
            .filter(|p| p.q_error <= error)
            .map(|p| p.stats.do_step_calls)
            .min()
    }

    pub fn to_markdown(&self) -> String {
        let mut md = format!(
            "Runs of the master on the FMUs (Gauss-Seidel), {} s each, against the continuous-time \
             reference at the {} ms rows. Largest |q - q_ref| over both links [rad], and \
             fmi2DoStep calls over both FMUs as `--stats` counts them (for the adaptive step \
             also the rejected pairs):\n\n",
            self.plan.t_end,
            ROW_INTERVAL * 1e3
        );
        md.push_str("| set | method | setting | max \\|q - q_ref\\| [rad] | fmi2DoStep calls | steps kept | rejected | smallest step [s] | largest step [s] |\n");
        md.push_str(&"| --- ".repeat(9));
        md.push_str("|\n");
        for s in &self.series {
            for p in &s.points {
                let setting = match s.method {
                    Method::Fixed { .. } => format!("h = {:e} s", p.setting),
                    Method::Adaptive { .. } => format!("rtol = {:e}", p.setting),
                };
                md.push_str(&format!(
                    "| {} | {} | {setting} | {:.2e} | {} | {} | {} | {:.2e} | {:.2e} |\n",
                    s.set,
                    s.method.label(),
                    p.q_error,
                    p.stats.do_step_calls,
                    p.stats.steps,
                    p.stats.rejected,
                    p.stats.min_step,
                    p.stats.max_step,
                ));
            }
        }
        md.push_str("\nFitted order of the fixed step (slope of log error against log h):\n\n| set | method | order |\n| --- | --- | --- |\n");
        for s in &self.series {
            if let Some(order) = s.order {
                md.push_str(&format!(
                    "| {} | {} | {order:.2} |\n",
                    s.set,
                    s.method.label()
                ));
            }
        }
        md.push_str(&format!(
            "\nThe controller updates its disturbance estimate once per communication step, so \
             with its default adaptation rate every fixed-step method stays first order: input \
             extrapolation lowers the error constant, not the order.\n\nTo reach {:e} rad:\n\n\
             | set | fixed step, hold: calls | adaptive step, linear extrapolation: calls | ratio |\n| --- | --- | --- | --- |\n",
            REACH
        ));
        for set in &self.plan.sets {
            let fixed = self.calls_to_reach(set, Method::Fixed { extrapolation: 0 }, REACH);
            let adaptive = self.calls_to_reach(set, Method::Adaptive { extrapolation: 1 }, REACH);
            let show = |c: Option<u64>| c.map_or("not reached".to_string(), |c| c.to_string());
            let ratio = match (fixed, adaptive) {
                (Some(f), Some(a)) if a > 0 => format!("{:.1}", f as f64 / a as f64),
                _ => "-".into(),
            };
            md.push_str(&format!(
                "| {set} | {} | {} | {ratio} |\n",
                show(fixed),
                show(adaptive)
            ));
        }
        md
    }

    pub fn to_csv(&self) -> String {
        let mut csv = String::from(
            "set,method,extrapolation,setting,q_error,do_step_calls,steps,rejected,min_step,max_step\n",
        );
        for s in &self.series {
            let (kind, order) = match s.method {
                Method::Fixed { extrapolation } => ("fixed", extrapolation),
                Method::Adaptive { extrapolation } => ("adaptive", extrapolation),
            };
            for p in &s.points {
                csv.push_str(&format!(
                    "{},{kind},{order},{:?},{:?},{},{},{},{:?},{:?}\n",
                    s.set,
                    p.setting,
                    p.q_error,
                    p.stats.do_step_calls,
                    p.stats.steps,
                    p.stats.rejected,
                    p.stats.min_step,
                    p.stats.max_step
                ));
            }
        }
        csv
    }
}

/// The error the comparison is made at, rad.
pub const REACH: f64 = 1e-5;
