//! The report `cargo xtask demo` writes: `summary.md` with the results tables, every
//! figure as PNG and SVG, and `index.html` showing all of them on one page.
//!
//! The experiments' numbers come from the CSVs `cosim` wrote (the FMUs under the master),
//! read back with [`Trajectory::from_cosim_csv`]; the studies run the FMI-free twin and the
//! continuous-time reference of this crate, which the twin test keeps equal to `cosim`.

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use controller::{ControllerParameters, ParameterValue, Variant};
use plant_fmu::dynamics::ArmParameters;
use plant_fmu::integrator::Disturbance;
use plant_fmu::kinematics::forward_kinematics;
use thiserror::Error;

use crate::claims;
use crate::methods;
use crate::metrics::{
    self, CsvError, Summary, Trajectory, INITIAL_PHASE, SETTLE_THRESHOLD, STEADY_FROM,
};
use crate::plots::{paper, Figure, PlotError, Trace};
use crate::reasons;
use crate::sets;
use crate::studies;

#[derive(Debug, Error)]
pub enum ReportError {
    #[error(transparent)]
    Csv(#[from] CsvError),
    #[error(transparent)]
    Plot(#[from] PlotError),
    #[error("cannot write {}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("study: {0}")]
    Study(#[from] crate::monolithic::SimulationError),
    #[error("parameter sets: {0}")]
    Parameters(String),
}

/// The first second shows the initial torque of every variant and its decay.
const COMPARISON_WINDOW: f64 = 1.0;

/// The runs whose initial torque the paper compares (sections IV-B to IV-D).
const TORQUE_COMPARISON: [&str; 3] = ["fig5", "fig6", "fig7"];

/// How long the anti-windup figure looks, s: the limit's half second and the recovery.
const ANTI_WINDUP_WINDOW: f64 = 2.0;

/// One figure of the report: its file stem, what it shows, and the CSV files (in the output
/// directory) its curves are drawn from.
#[derive(Clone, Debug)]
pub struct FigureEntry {
    pub stem: String,
    pub caption: String,
    pub data: Vec<String>,
}

/// What [`write`] produced.
#[derive(Clone, Debug)]
pub struct Report {
    pub summary: PathBuf,
    pub index: PathBuf,
    pub figures: Vec<FigureEntry>,
}

/// Which parts to include; the studies are what takes time.
#[derive(Clone, Debug)]
pub struct Options {
    pub studies: bool,
    /// The system the runs came from (`ArmControl.ssp`): the settings table reads each set's
    /// parameters from its `resources/SET.ssv`. Without it, the sets are the controller
    /// crate's, from which `cargo xtask fmus` writes those files.
    pub system: Option<PathBuf>,
    /// A run under a scenario (`cosim run --scenario`, in the output directory), drawn as a
    /// figure of its own: [`SCENARIO_TRACES`].
    pub scenario: Option<String>,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            studies: true,
            system: None,
            scenario: None,
        }
    }
}

/// The columns the scenario figure draws, with their units (those of the FMUs' model
/// descriptions; a CSV carries none).
/// The scenario figure's window, s: around the step (5 s to 7 s), past the start's transient.
pub const SCENARIO_WINDOW: (f64, f64) = (4.0, 8.5);

pub const SCENARIO_TRACES: [(&str, &str); 4] = [
    ("plant.tau_d1", "N.m"),
    ("controller.tau_d_hat1", "N.m"),
    ("controller.err1", "rad"),
    ("controller.tau1", "N.m"),
];

/// The parameters of one run: the controller's, and any plant parameter the set changes.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSettings {
    pub set: String,
    pub controller: ControllerParameters,
    pub plant: Vec<(String, f64)>,
    /// Where the values were read.
    pub source: String,
}

/// Each set's parameters: from the system's `.ssv` when given, else from the controller
/// crate's sets.
pub fn run_settings(sets: &[&str], system: Option<&Path>) -> Result<Vec<RunSettings>, ReportError> {
    let error = |m: String| ReportError::Parameters(m);
    let Some(path) = system else {
        return sets
            .iter()
            .map(|set| {
                Ok(RunSettings {
                    set: set.to_string(),
                    controller: ControllerParameters::paper_set(set)
                        .ok_or_else(|| error(format!("no parameter set `{set}`")))?,
                    plant: Vec::new(),
                    source: "controller::params::PARAMETER_SETS".into(),
                })
            })
            .collect();
    };
    let ssp = master::ssp::Ssp::open(path).map_err(|e| error(e.to_string()))?;
    let mut out = Vec::new();
    for set in sets {
        let named = ssp
            .parameter_set(set)
            .ok_or_else(|| error(format!("{}: no parameter set `{set}`", path.display())))?;
        let mut controller = ControllerParameters::DEFAULT;
        let mut plant = Vec::new();
        for p in &named.set.parameters {
            let value = match &p.value {
                master::ssp::ParameterValue::Real { value, .. } => ParameterValue::Real(*value),
                master::ssp::ParameterValue::Integer(i) => ParameterValue::Integer(*i),
                other => {
                    return Err(error(format!(
                        "{set}: {} is a {}",
                        p.name,
                        other.type_name()
                    )))
                }
            };
            if let Some(name) = p.name.strip_prefix("controller.") {
                controller
                    .set(name, value)
                    .map_err(|e| error(format!("{set}: {e}")))?;
            } else if let Some(name) = p.name.strip_prefix("plant.") {
                let x = match value {
                    ParameterValue::Real(x) => x,
                    ParameterValue::Integer(i) => f64::from(i),
                };
                plant.push((name.to_string(), x));
            }
        }
        out.push(RunSettings {
            set: set.to_string(),
            controller,
            plant,
            source: format!("{} resources/{}", path.display(), named.file),
        });
    }
    Ok(out)
}

/// The gains each experiment figure uses, one row per set; a dash where the variant does not
/// use the parameter.
pub fn settings_table(runs: &[RunSettings]) -> String {
    let mut md = String::from(
        "| figure | variant | k1 | k2 | c1, c2 | d1, d2 | eps | eps1, eps2 | a | b | m/n | lambda | delta | tau1 limit | plant |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for r in runs {
        let p = &r.controller;
        let Ok(v) = Variant::from_number(p.variant) else {
            let _ = writeln!(md, "| {} | invalid variant {} |", r.set, p.variant);
            continue;
        };
        let dash = || "-".to_string();
        let when = |used: bool, text: String| if used { text } else { dash() };
        let bs = v.is_backstepping();
        let term = v.is_terminal();
        let limited = v == Variant::BacksteppingTerminalLimited;
        let plant = if r.plant.is_empty() {
            "defaults".to_string()
        } else {
            r.plant
                .iter()
                .map(|(n, x)| format!("{n} = {x}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let _ = writeln!(
            md,
            "| {} | {} {} | {} | {} | {}, {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            sets::figure_name(&r.set),
            v.number(),
            sets::variant_description(v),
            when(bs, p.k1.to_string()),
            p.k2,
            p.c1,
            p.c2,
            when(term, format!("{}, {}", p.d1, p.d2)),
            when(!term, p.eps.to_string()),
            when(term, format!("{}, {}", p.eps1, p.eps2)),
            when(bs, p.a.to_string()),
            when(term, p.b.to_string()),
            when(term, format!("{}/{}", p.m, p.n)),
            when(bs, p.lambda.to_string()),
            when(term, p.delta.to_string()),
            when(
                limited,
                format!("tau1 >= {} for t < {} s", p.tau1_min, p.limit_duration)
            ),
            plant
        );
    }
    md
}

/// The tip of one cosim run as the plant reported it, and the desired tip.
/// Points in the plane, m.
type PlanePath = Vec<(f64, f64)>;

/// The scenario run's figure: [`SCENARIO_TRACES`] against time, a panel per unit, drawn by
/// the same code as `cosim plot`.
fn scenario_figure(csv: &Path) -> Result<Figure, ReportError> {
    let table =
        master::results::read_csv(csv).map_err(|e| ReportError::Parameters(e.to_string()))?;
    let (from, to) = SCENARIO_WINDOW;
    let inside: Vec<usize> = (0..table.rows.len())
        .filter(|&i| (from..=to).contains(&table.rows[i][0]))
        .collect();
    let time: Vec<f64> = inside.iter().map(|&i| table.rows[i][0]).collect();
    let columns: Vec<Vec<f64>> = SCENARIO_TRACES
        .iter()
        .map(|(name, _)| {
            let all = table.column(name).ok_or_else(|| {
                ReportError::Parameters(format!("{}: no column {name}", csv.display()))
            })?;
            Ok(inside.iter().map(|&i| all[i]).collect())
        })
        .collect::<Result<_, ReportError>>()?;
    let traces: Vec<Trace<'_>> = SCENARIO_TRACES
        .iter()
        .zip(&columns)
        .map(|((name, unit), values)| Trace {
            name,
            unit: Some(unit),
            values,
        })
        .collect();
    Ok(crate::plots::time_series(
        "fig6 under a disturbance step on joint 1",
        &time,
        &traces,
    ))
}

fn tip_path(csv: &Path, t: &Trajectory) -> Result<(PlanePath, PlanePath), ReportError> {
    let table =
        master::results::read_csv(csv).map_err(|e| ReportError::Parameters(e.to_string()))?;
    let column = |name: &str| {
        table
            .column(name)
            .ok_or_else(|| ReportError::Parameters(format!("{}: no column {name}", csv.display())))
    };
    let (x, y) = (column("plant.x")?, column("plant.y")?);
    let tip = x.into_iter().zip(y).collect();
    let desired = t
        .qd
        .iter()
        .map(|qd| {
            let p =
                forward_kinematics(&ArmParameters::PAPER, &nalgebra::Vector2::new(qd[0], qd[1]));
            (p[0], p[1])
        })
        .collect();
    Ok((tip, desired))
}

/// Reads `out/<set>.csv` for every set and writes the report into `out`.
pub fn write(out: &Path, sets: &[&str], options: Options) -> Result<Report, ReportError> {
    let mut runs = Vec::new();
    for set in sets {
        let csv = out.join(format!("{set}.csv"));
        progress(&format!("reading {}", csv.display()));
        runs.push((set.to_string(), Trajectory::from_cosim_csv(&csv)?));
    }
    let settings = run_settings(sets, options.system.as_deref())?;
    let studies = if options.studies {
        progress("running the coupling-error study");
        let coupling = studies::coupling_study()?;
        progress("running the robustness study");
        let robustness = studies::robustness_study();
        progress("running variant 4 with and without the anti-windup option");
        let anti_windup = studies::anti_windup_study()?;
        // Each backstepping experiment at its 1 ms, and fig5 at a tenth of it: whether the
        // sampling is what limits the rate.
        let swept: Vec<(&str, f64)> = [
            ("fig5", 1e-3),
            ("fig6", 1e-3),
            ("fig7", 1e-3),
            ("fig5", 1e-4),
        ]
        .into_iter()
        .filter(|(s, _)| sets.contains(s))
        .collect();
        progress("sweeping the adaptation rate lambda");
        let lambda = studies::lambda_sweep(&swept);
        progress("searching the k1 at which fig5's link 1 settles in 1 s");
        let k1 = studies::k1_for_settle_time("fig5", 0, 1.0);
        // The methods exist only in the master: they run on the system's FMUs.
        let methods = match &options.system {
            Some(ssp) => {
                progress("running the coupling study by method (extrapolation, adaptive step)");
                Some(
                    methods::method_study(ssp, &methods::MethodPlan::report())
                        .map_err(ReportError::Parameters)?,
                )
            }
            None => None,
        };
        Some(Studies {
            methods,
            coupling,
            robustness,
            anti_windup,
            lambda,
            k1,
        })
    } else {
        None
    };
    let disturbance = Disturbance::PAPER;
    let csv_of = |set: &str| format!("{set}.csv");

    let mut figures: Vec<(Figure, FigureEntry)> = Vec::new();
    for (set, t) in &runs {
        figures.push((
            paper::experiment_figure(set, t, &disturbance),
            FigureEntry {
                stem: set.clone(),
                caption: format!(
                    "{}: position tracking, |tracking error| on a log scale (the dashed line is the \
                     {SETTLE_THRESHOLD} rad the settling times use), input torque{} per link, as in \
                     the paper's {}.",
                    paper::experiment_caption(set),
                    if sets::variant_of(set).is_some_and(|v| v.is_backstepping()) {
                        " and adaptive estimate against the true disturbance"
                    } else {
                        ""
                    },
                    sets::figure_name(set)
                ),
                data: vec![csv_of(set)],
            },
        ));
    }
    let comparison: Vec<(&str, &Trajectory)> = TORQUE_COMPARISON
        .iter()
        .filter_map(|want| runs.iter().find(|(s, _)| s == want))
        .map(|(s, t)| (s.as_str(), t))
        .collect();
    if comparison.len() == TORQUE_COMPARISON.len() {
        figures.push((
            paper::torque_comparison(&comparison, COMPARISON_WINDOW),
            FigureEntry {
                stem: "torque_comparison".into(),
                caption: format!(
                    "The paper's argument in one picture: the torque of the first {COMPARISON_WINDOW} s \
                     for the linear surface, the terminal surface with the dual power law, and the \
                     added lower limit on link 1."
                ),
                data: TORQUE_COMPARISON.iter().map(|s| csv_of(s)).collect(),
            },
        ));
    }
    if let Some(name) = &options.scenario {
        figures.push((
            scenario_figure(&out.join(name))?,
            FigureEntry {
                stem: "scenario".into(),
                caption:
                    "A scenario on fig6 (experiments/scenarios/disturbance_step.yml, libcosim's \
                      format): the external disturbance on joint 1 stepped to 30 N.m from 5 s \
                      to 7 s, on top of the paper's; the adaptive estimate, the tracking error \
                      and the torque answer it (4 s to 8.5 s shown)."
                        .into(),
                data: vec![name.clone()],
            },
        ));
    }
    let all: Vec<(&str, &Trajectory)> = runs.iter().map(|(s, t)| (s.as_str(), t)).collect();
    let all_csv: Vec<String> = sets.iter().map(|s| csv_of(s)).collect();
    figures.push((
        paper::error_comparison(&all),
        FigureEntry {
            stem: "error_comparison".into(),
            caption:
                "Tracking error of every variant, signed and (below) its magnitude on a log scale."
                    .into(),
            data: all_csv.clone(),
        },
    ));
    figures.push((
        paper::sliding_figure(&all),
        FigureEntry {
            stem: "sliding".into(),
            caption: format!(
                "Sliding variables s1, s2 (the controller's outputs): driven from |s| of 10 to 25 \
                 onto the surface within the first {INITIAL_PHASE} s, then held near it (log scale \
                 below). The classic SMC's s is c e1 + de1; the backstepping variants' includes \
                 k1 e1 and, for variants 3 and 4, the terminal term."
            ),
            data: all_csv.clone(),
        },
    ));
    let mut paths = Vec::new();
    for (set, t) in &runs {
        let (tip, desired) = tip_path(&out.join(csv_of(set)), t)?;
        paths.push((set.as_str(), t, tip, desired));
    }
    let tips: Vec<paper::TipPath> = paths
        .iter()
        .map(|(set, t, tip, desired)| paper::TipPath {
            set,
            time: &t.time,
            tip: tip.clone(),
            desired: desired.clone(),
        })
        .collect();
    figures.push((
        paper::end_effector_figure(&tips),
        FigureEntry {
            stem: "end_effector".into(),
            caption: "The end effector in the plane: the tip the plant reports (plant.x, plant.y) \
                      against the desired path, the forward kinematics (eq. 7) of the quintic \
                      reference; the whole motion, its first second, and the distance to the \
                      desired tip on a log scale."
                .into(),
            data: all_csv.clone(),
        },
    ));
    if let Some(st) = &studies {
        if !st.coupling.series.is_empty() {
            figures.push((
                paper::coupling_figure(&st.coupling),
                FigureEntry {
                    stem: "coupling".into(),
                    caption: "Deviation of the co-simulation from the continuous-time reference \
                              against the communication step, per variant and coupling algorithm; \
                              the legend gives the fitted order (slope)."
                        .into(),
                    data: vec!["coupling.csv".into()],
                },
            ));
        }
        if let Some(m) = &st.methods {
            figures.push((
                paper::methods_figure(m),
                FigureEntry {
                    stem: "methods".into(),
                    caption: "Coupling error against cost for every method of the study by \
                              method: fixed step holding or extrapolating the inputs, and the \
                              error-controlled step holding or extrapolating them; one marker per \
                              run, fmi2DoStep calls as --stats counts them."
                        .into(),
                    data: vec!["methods.csv".into()],
                },
            ));
            write_file(&out.join("methods.csv"), &m.to_csv())?;
        }
        figures.push((
            paper::robustness_figure(&st.robustness),
            FigureEntry {
                stem: "robustness".into(),
                caption: "The robustness table as curves: peak tracking error after 2 s against \
                          the disturbance's amplitude (x 10 N.m), one panel per error of the \
                          controller's nominal model (the plant is the paper's), Gauss-Seidel, \
                          h = 1 ms."
                    .into(),
                data: vec!["robustness.csv".into()],
            },
        ));
        figures.push((
            paper::anti_windup_figure(&st.anti_windup, ANTI_WINDUP_WINDOW),
            FigureEntry {
                stem: "anti_windup".into(),
                caption: format!(
                    "Variant 4 against variant 3 over the first {ANTI_WINDUP_WINDOW} s, with and \
                     without the controller's anti_windup option: while the limit holds tau1 at 0 \
                     the estimate winds up; frozen, it does not."
                ),
                data: vec!["anti_windup.csv".into()],
            },
        ));
        if !st.lambda.is_empty() {
            figures.push((
                paper::lambda_figure(
                    &st.lambda,
                    claims::GOOD_ESTIMATE_RMS,
                    ControllerParameters::DEFAULT.lambda,
                ),
                FigureEntry {
                    stem: "lambda_sweep".into(),
                    caption: format!(
                        "What the estimate claims need: the RMS error of the disturbance estimate \
                         over 2..10 s against the adaptation rate lambda (everything else as \
                         printed), with the {} N.m the claims ask for and the paper's lambda; \
                         below, the tracking error after 2 s and the initial torque at each rate.",
                        claims::GOOD_ESTIMATE_RMS
                    ),
                    data: vec!["lambda_sweep.csv".into()],
                },
            ));
        }
        write_file(&out.join("coupling.csv"), &st.coupling.to_csv())?;
        write_file(&out.join("robustness.csv"), &st.robustness.to_csv())?;
        write_file(
            &out.join("anti_windup.csv"),
            &st.anti_windup.to_csv(ANTI_WINDUP_WINDOW),
        )?;
        write_file(
            &out.join("lambda_sweep.csv"),
            &studies::lambda_sweep_csv(&st.lambda),
        )?;
    }
    for (figure, entry) in &figures {
        progress(&format!(
            "drawing {}.png and {}.svg",
            entry.stem, entry.stem
        ));
        figure.write(out, &entry.stem)?;
    }
    let entries: Vec<FigureEntry> = figures.into_iter().map(|(_, e)| e).collect();

    let summaries: Vec<(&str, Summary)> = runs
        .iter()
        .map(|(s, t)| (s.as_str(), Summary::with_disturbance(t, &disturbance)))
        .collect();
    let claim_runs: Vec<(&str, Trajectory)> =
        runs.iter().map(|(s, t)| (s.as_str(), t.clone())).collect();
    let claims = claims::evaluate(&claim_runs);
    let evidence = reasons::Evidence {
        lambda_sweeps: studies.as_ref().map(|s| s.lambda.as_slice()),
        fig5_k1_for_1s: studies.as_ref().map(|s| s.k1),
        anti_windup: studies.as_ref().map(|s| &s.anti_windup),
    };
    let notes = reasons::explain(&claims, &claim_runs, &evidence);

    let mut md = String::new();
    md.push_str("# Backstepping sliding-mode control of a two-link arm: results\n\n");
    md.push_str(
        "Every experiment ran through the co-simulation master: `cosim run ArmControl.ssp` with \
         the TwoLinkArm and BacksteppingSMC FMUs, Gauss-Seidel, h = 1 ms, 10 s. The numbers \
         below are read from those CSVs. Where the paper is unclear, the code follows \
         docs/paper-errata.md (E1 ... E25), cited below as E<n>.\n\n",
    );
    md.push_str("## Settings of each experiment\n\n");
    let _ = writeln!(
        md,
        "Read from {}; every figure of an experiment uses its row. The plant is the paper's \
         arm (m1 = 4 kg, m2 = 2 kg, l1 = 1 m, l2 = 0.8 m, g = 9.8 m/s2) from q = (0.5, -0.5) rad, \
         dq = (0.3, 0.5) rad/s (E17) under the disturbance 10 sin(t) N.m on both joints (E18); the \
         controller's nominal model is the plant's. The studies change only what their captions \
         say.\n",
        settings
            .first()
            .map_or("the parameter sets".to_string(), |r| {
                if r.source.contains("PARAMETER_SETS") {
                    "the controller's parameter sets (`controller::params::PARAMETER_SETS`)"
                        .to_string()
                } else {
                    "each set's `.ssv` in `ArmControl.ssp`".to_string()
                }
            })
    );
    md.push_str(&settings_table(&settings));
    md.push_str("\n## Per experiment and link\n\n");
    md.push_str(&per_link_table(&summaries));
    md.push_str("\n## All metrics\n\n");
    md.push_str(&metrics::summary_table_markdown(&summaries));
    md.push_str("\n## The paper's claims\n\n");
    md.push_str(
        "Each claim is judged by a criterion fixed in advance (E24). The last column says, for a \
         claim that does not hold, why, with the evidence, whether another reading of an \
         ambiguity would change it and what would make it hold; for a claim judged within \
         +/-30 %, how close it came to the edge.\n\n",
    );
    md.push_str(&or_pending(claims_with_notes_markdown(&claims, &notes)));
    if let Some(st) = &studies {
        md.push_str("\n## Coupling error against the communication step\n\n");
        md.push_str(&or_pending(st.coupling.to_markdown()));
        md.push_str("\n## Coupling error by method: input extrapolation and the adaptive step\n\n");
        match &st.methods {
            Some(m) => {
                md.push_str(&m.to_markdown());
                md.push_str("\nFigure: [methods.png](methods.png).\n");
            }
            None => md.push_str(
                "Not run: the study runs the system's FMUs, and no system was named (`report --system`).\n",
            ),
        }
        md.push_str("\n## Robustness\n\n");
        md.push_str(&or_pending(st.robustness.to_markdown()));
        md.push_str("\nFigure: [robustness.png](robustness.png).\n");
        md.push_str("\n## Variant 4 and the windup of the estimate\n\n");
        md.push_str(
            "While the lower limit holds tau1 at 0, the adaptive law keeps integrating s1 and \
             the estimate winds up, to be unwound by the slow adaptation after 0.5 s. The \
             controller's `anti_windup` parameter (off by default: the paper has none) freezes \
             the estimate where the limit raised tau1 (`--param controller.anti_windup=1`):\n\n",
        );
        md.push_str(&st.anti_windup.to_markdown());
        md.push_str("\nFigure: [anti_windup.png](anti_windup.png).\n");
        if !st.lambda.is_empty() {
            md.push_str("\n## The adaptation rate the estimate claims need\n\n");
            md.push_str(&lambda_markdown(&st.lambda));
            md.push_str("\nFigure: [lambda_sweep.png](lambda_sweep.png).\n");
        }
    }
    md.push_str("\n## Figures\n\n");
    for e in &entries {
        let data: Vec<String> = e.data.iter().map(|d| format!("[{d}]({d})")).collect();
        let _ = writeln!(
            md,
            "- [{0}.png]({0}.png) ([SVG]({0}.svg); data {2}): {1}",
            e.stem,
            e.caption,
            data.join(", ")
        );
    }

    let summary = out.join("summary.md");
    write_file(&summary, &md)?;
    let index = out.join("index.html");
    write_file(&index, &index_html(&md, &entries, sets))?;
    Ok(Report {
        summary,
        index,
        figures: entries,
    })
}

/// The studies of the report.
struct Studies {
    methods: Option<methods::MethodStudy>,
    coupling: studies::CouplingStudy,
    robustness: studies::RobustnessStudy,
    anti_windup: studies::AntiWindup,
    lambda: Vec<studies::LambdaSweep>,
    k1: Option<(f64, f64)>,
}

/// The claims table with a last column of notes.
pub fn claims_with_notes_markdown(claims: &[claims::Claim], notes: &[String]) -> String {
    let mut md = String::from(
        "| claim | criterion | measured | verdict | why, or how close |\n| --- | --- | --- | --- | --- |\n",
    );
    let cell = |text: &str| text.replace('|', "\\|");
    for (c, note) in claims
        .iter()
        .zip(notes.iter().chain(std::iter::repeat(&String::new())))
    {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} |",
            cell(&c.claim),
            cell(&c.criterion),
            cell(&c.measured),
            if c.holds { "holds" } else { "does not hold" },
            cell(note)
        );
    }
    md
}

/// One row per sweep: the printed rate's RMS error, the first rate below the claim's, the
/// best rate that still tracks, and where tracking is lost.
fn lambda_markdown(sweeps: &[studies::LambdaSweep]) -> String {
    let grid = studies::lambda_grid();
    let mut md = format!(
        "The RMS error of the disturbance estimate over 2..10 s (worse link), with lambda swept \
         over {} ... {:.0} in factors of sqrt(2) and a crossing of {} N.m refined by bisection; \
         everything else as printed. A run whose |q - qd| exceeds {SETTLE_THRESHOLD} rad after \
         2 s no longer tracks and does not count (data: [lambda_sweep.csv](lambda_sweep.csv)):\n\n\
         | sweep | RMS at lambda = 80 [N.m] | first lambda with RMS < {} N.m on both links | best lambda that tracks: RMS [N.m] | tracking lost from lambda |\n\
         | --- | --- | --- | --- | --- |\n",
        grid[0],
        grid[grid.len() - 1],
        claims::GOOD_ESTIMATE_RMS,
        claims::GOOD_ESTIMATE_RMS
    );
    let pair =
        |r: Option<[f64; 2]>| r.map_or("-".to_string(), |r| format!("{:.3}, {:.3}", r[0], r[1]));
    for s in sweeps {
        let printed = s
            .points
            .iter()
            .find(|p| p.lambda == ControllerParameters::DEFAULT.lambda)
            .and_then(|p| p.rms_estimate_err);
        let first = s.first_good.as_ref().map_or("none".to_string(), |g| {
            format!("{:.0} (RMS {})", g.lambda, pair(g.rms_estimate_err))
        });
        let best = s.best.as_ref().map_or("-".to_string(), |b| {
            format!("{:.0}: {}", b.lambda, pair(b.rms_estimate_err))
        });
        let lost = s
            .loses_tracking_from
            .map_or(format!("not up to {:.0}", grid[grid.len() - 1]), |l| {
                format!("{l:.0}")
            });
        let _ = writeln!(
            md,
            "| {} | {} | {first} | {best} | {lost} |",
            s.label(),
            pair(printed)
        );
    }
    md
}

fn progress(message: &str) {
    eprintln!("report: {message}");
}

fn or_pending(markdown: String) -> String {
    if markdown.trim().is_empty() {
        "(not available in this build)\n".into()
    } else {
        markdown
    }
}

fn write_file(path: &Path, text: &str) -> Result<(), ReportError> {
    fs::write(path, text).map_err(|source| ReportError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The headline numbers, one row per experiment and link.
pub fn per_link_table(runs: &[(&str, Summary)]) -> String {
    let mut md = format!(
        "| experiment | link | peak \\|tau\\| for t <= {INITIAL_PHASE} s [N.m] | peak \\|tau\\| overall [N.m] \
         | \\|q - qd\\| < {SETTLE_THRESHOLD} rad from t [s] | RMS error over {STEADY_FROM}..10 s [rad] |\n\
         | --- | --- | --- | --- | --- | --- |\n"
    );
    for (set, s) in runs {
        for i in 0..2 {
            let _ = writeln!(
                md,
                "| {} | {} | {:.1} | {:.1} | {} | {:.3e} |",
                sets::short_label(set),
                i + 1,
                s.peak_tau_initial[i],
                s.peak_tau[i],
                s.settle_time[i].map_or_else(|| "never".to_string(), |t| format!("{t:.3}")),
                s.rms_err_steady[i],
            );
        }
    }
    md
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Inline Markdown: `code`, [text](link), and `\|` for a literal bar in a table cell.
fn inline(text: &str) -> String {
    let mut html = String::new();
    let mut rest = text;
    while !rest.is_empty() {
        if let Some(after) = rest.strip_prefix('`') {
            if let Some(end) = after.find('`') {
                let _ = write!(html, "<code>{}</code>", escape(&after[..end]));
                rest = &after[end + 1..];
                continue;
            }
        }
        if let Some(after) = rest.strip_prefix('[') {
            if let Some(close) = after.find("](") {
                if let Some(end) = after[close + 2..].find(')') {
                    let label = &after[..close];
                    let target = &after[close + 2..close + 2 + end];
                    let _ = write!(html, "<a href=\"{}\">{}</a>", escape(target), inline(label));
                    rest = &after[close + 2 + end + 1..];
                    continue;
                }
            }
        }
        if let Some(after) = rest.strip_prefix("\\|") {
            html.push('|');
            rest = after;
            continue;
        }
        let mut chars = rest.chars();
        if let Some(c) = chars.next() {
            html.push_str(&escape(&c.to_string()));
        }
        rest = chars.as_str();
    }
    html
}

/// Splits a table row at the bars that are not escaped as `\|`.
fn cells(row: &str) -> Vec<String> {
    let inner = row.trim().trim_start_matches('|');
    let inner = inner.strip_suffix('|').unwrap_or(inner);
    let mut out = vec![String::new()];
    let mut chars = inner.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\\' if chars.peek() == Some(&'|') => {
                chars.next();
                if let Some(last) = out.last_mut() {
                    last.push_str("\\|");
                }
            }
            '|' => out.push(String::new()),
            _ => {
                if let Some(last) = out.last_mut() {
                    last.push(c);
                }
            }
        }
    }
    out.into_iter().map(|c| c.trim().to_string()).collect()
}

/// The subset of Markdown the tables and notes use: headings, pipe tables, bullet lists
/// and paragraphs.
pub fn markdown_to_html(md: &str) -> String {
    let mut html = String::new();
    let lines: Vec<&str> = md.lines().collect();
    let mut k = 0;
    while k < lines.len() {
        let line = lines[k].trim_end();
        if line.trim().is_empty() {
            k += 1;
        } else if let Some(heading) = heading(line) {
            html.push_str(&heading);
            k += 1;
        } else if line.trim_start().starts_with('|') {
            let start = k;
            while k < lines.len() && lines[k].trim_start().starts_with('|') {
                k += 1;
            }
            html.push_str(&table(&lines[start..k]));
        } else if line.starts_with("- ") {
            html.push_str("<ul>\n");
            while k < lines.len() && lines[k].starts_with("- ") {
                let _ = writeln!(html, "<li>{}</li>", inline(&lines[k][2..]));
                k += 1;
            }
            html.push_str("</ul>\n");
        } else {
            let mut paragraph = Vec::new();
            while k < lines.len()
                && !lines[k].trim().is_empty()
                && heading(lines[k]).is_none()
                && !lines[k].trim_start().starts_with('|')
                && !lines[k].starts_with("- ")
            {
                paragraph.push(lines[k].trim());
                k += 1;
            }
            let _ = writeln!(html, "<p>{}</p>", inline(&paragraph.join(" ")));
        }
    }
    html
}

fn heading(line: &str) -> Option<String> {
    let level = line.chars().take_while(|&c| c == '#').count();
    let text = line.get(level..)?.strip_prefix(' ')?;
    (1..=6)
        .contains(&level)
        .then(|| format!("<h{level}>{}</h{level}>\n", inline(text)))
}

fn table(rows: &[&str]) -> String {
    let is_rule = |row: &str| {
        cells(row)
            .iter()
            .all(|c| !c.is_empty() && c.chars().all(|ch| matches!(ch, '-' | ':')))
    };
    let mut html = String::from("<table>\n");
    let mut header = true;
    for row in rows {
        if is_rule(row) {
            header = false;
            continue;
        }
        let tag = if header { "th" } else { "td" };
        html.push_str("<tr>");
        for cell in cells(row) {
            let _ = write!(html, "<{tag}>{}</{tag}>", inline(&cell));
        }
        html.push_str("</tr>\n");
    }
    html.push_str("</table>\n");
    html
}

fn index_html(summary_md: &str, figures: &[FigureEntry], sets: &[&str]) -> String {
    let mut html = String::from(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>Backstepping SMC of a two-link arm: results</title>\n<style>\n\
         body { font-family: sans-serif; max-width: 1450px; margin: 1em auto; padding: 0 1em; }\n\
         table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }\n\
         th, td { border: 1px solid #bbb; padding: 0.25em 0.5em; text-align: left; vertical-align: top; }\n\
         th { background: #eee; }\n\
         figure { margin: 1.5em 0; } figure img { width: 100%; border: 1px solid #ddd; }\n\
         figcaption { font-size: 0.95em; color: #333; }\n\
         </style>\n</head>\n<body>\n",
    );
    html.push_str(&markdown_to_html(summary_md));
    html.push_str("<h2>All figures</h2>\n");
    for e in figures {
        let data: Vec<String> = e
            .data
            .iter()
            .map(|d| format!("<a href=\"{0}\">{0}</a>", escape(d)))
            .collect();
        let _ = writeln!(
            html,
            "<figure id=\"{0}\"><a href=\"{0}.svg\"><img src=\"{0}.png\" alt=\"{1}\"></a>\
             <figcaption>{1} <a href=\"{0}.svg\">SVG</a>; data: {2}</figcaption></figure>",
            escape(&e.stem),
            escape(&e.caption),
            data.join(", ")
        );
    }
    html.push_str("<h2>Data</h2>\n<ul>\n");
    for set in sets {
        let _ = writeln!(
            html,
            "<li><a href=\"{0}.csv\">{0}.csv</a></li>",
            escape(set)
        );
    }
    html.push_str("</ul>\n</body>\n</html>\n");
    html
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scenario_figure_draws_its_window_by_unit_and_names_a_missing_column() {
        let dir = tempfile::tempdir().unwrap();
        let csv = dir.path().join("s.csv");
        let mut text = String::from("time");
        for (name, _) in SCENARIO_TRACES {
            text.push_str(&format!(",{name}"));
        }
        text.push('\n');
        // Rows every 0.5 s over 0..10 s: the window keeps 4.0, 4.5, ..., 8.5.
        for k in 0..=20 {
            let t = f64::from(k) * 0.5;
            text.push_str(&format!("{t:?},{t:?},{t:?},{t:?},{t:?}\n"));
        }
        fs::write(&csv, &text).unwrap();
        let figure = scenario_figure(&csv).unwrap();
        assert_eq!(figure.panels.len(), 2, "N.m and rad");
        let first = &figure.panels[0].series[0].points;
        assert_eq!(first.first(), Some(&(4.0, 4.0)));
        assert_eq!(first.last(), Some(&(8.5, 8.5)));
        assert_eq!(first.len(), 10);
        fs::write(&csv, "time,plant.tau_d1\n0.0,1.0\n").unwrap();
        let e = scenario_figure(&csv).unwrap_err().to_string();
        assert!(e.contains("controller.tau_d_hat1"), "{e}");
    }

    #[test]
    fn markdown_tables_become_html_tables() {
        let html = markdown_to_html(
            "## Title\n\ntext with `code`\n\n| a | b \\| c |\n| --- | --- |\n| 1 <2 | [x](y.png) |\n",
        );
        assert!(html.contains("<h2>Title</h2>"), "{html}");
        assert!(
            html.contains("<p>text with <code>code</code></p>"),
            "{html}"
        );
        assert!(html.contains("<tr><th>a</th><th>b | c</th></tr>"), "{html}");
        assert!(
            html.contains("<tr><td>1 &lt;2</td><td><a href=\"y.png\">x</a></td></tr>"),
            "{html}"
        );
    }
}
