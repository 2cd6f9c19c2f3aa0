//! The paper's figures from trajectories and studies: one multi-panel figure per
//! experiment laid out like Figs. 4-7 (link 1 left, link 2 right), two comparisons across
//! the variants, and the coupling study's log-log plot.
//!
//! Variants 2 and 3 command thousands of N.m in the first milliseconds and tens afterwards.
//! On one linear axis the later torque is a flat line, so where the initial phase dwarfs the
//! rest a panel is clipped to the range of everything after the initial phase, and a second
//! panel shows the initial phase at full scale: between them every sample is on screen.

use std::fmt::Write as _;

use controller::Variant;
use plant_fmu::integrator::Disturbance;

use super::{Corner, Figure, Panel, Scale, Series, Stroke};
use crate::metrics::{Pair, Summary, Trajectory, INITIAL_PHASE, SETTLE_THRESHOLD, STEADY_FROM};
use crate::sets::{figure_name, short_label, variant_description, variant_of};
use crate::studies::{
    AntiWindup, CouplingStudy, LambdaSweep, RobustnessStudy, ANTI_WINDUP_RUNS, DISTURBANCE_SCALES,
};

/// An initial peak more than this many times the largest magnitude after the initial
/// phase gets a clipped view and a full-scale view.
pub const DWARF_RATIO: f64 = 3.0;

/// A torque whose total variation per second exceeds this many times its steady range
/// chatters, and gets a zoomed panel.
pub const CHATTER_SWEEPS_PER_S: f64 = 20.0;

/// Length of that zoom, s.
pub const CHATTER_ZOOM: f64 = 0.05;

const TIME: &str = "time t [s]";

/// "Fig. 6 (variant 3): backstepping SMC, ..."
pub fn experiment_caption(set: &str) -> String {
    match variant_of(set) {
        Some(v) => format!(
            "{} (variant {}): {}",
            figure_name(set),
            v.number(),
            variant_description(v)
        ),
        None => figure_name(set),
    }
}

fn column(t: &Trajectory, values: &[Pair], link: usize) -> Vec<(f64, f64)> {
    t.time
        .iter()
        .zip(values)
        .map(|(&time, v)| (time, v[link]))
        .collect()
}

fn largest_magnitude(points: &[(f64, f64)], keep: impl Fn(f64) -> bool) -> f64 {
    points
        .iter()
        .filter(|p| keep(p.0))
        .map(|p| p.1.abs())
        .fold(0.0, f64::max)
}

/// Whether the initial phase of these curves is far larger than what follows.
fn dwarfed(curves: &[&[(f64, f64)]], phase_end: f64) -> bool {
    let initial = curves
        .iter()
        .map(|c| largest_magnitude(c, |t| t <= phase_end))
        .fold(0.0, f64::max);
    let after = curves
        .iter()
        .map(|c| largest_magnitude(c, |t| t >= phase_end))
        .fold(0.0, f64::max);
    initial > DWARF_RATIO * after
}

/// The y range of everything at or after `from` over several curves, padded by a tenth of
/// its height, widened to contain `include` (a reference the reader must see).
fn range_after(
    curves: &[&[(f64, f64)]],
    from: f64,
    include: Option<(f64, f64)>,
) -> Option<(f64, f64)> {
    let (lo, hi) = curves
        .iter()
        .filter_map(|c| super::extent_after(c, from))
        .chain(include)
        .reduce(|a, b| (a.0.min(b.0), a.1.max(b.1)))?;
    let pad = 0.1 * (hi - lo).max(1e-9);
    Some((lo - pad, hi + pad))
}

fn link_name(link: usize) -> usize {
    link + 1
}

/// The figure of one experiment: position, error, torque (clipped and full scale where
/// needed) and, for the backstepping variants, the estimate against the true disturbance.
pub fn experiment_figure(set: &str, t: &Trajectory, disturbance: &Disturbance) -> Figure {
    let has_estimate = match variant_of(set) {
        Some(v) => v.is_backstepping(),
        None => t.tau_d_hat.iter().any(|v| v[0] != 0.0 || v[1] != 0.0),
    };
    let mut figure = Figure::new(experiment_caption(set), 2);
    let links = [0, 1];

    for &i in &links {
        figure = figure.with(
            Panel::new(
                format!("Position tracking of link {}", link_name(i)),
                TIME,
                format!("q{} [rad]", link_name(i)),
            )
            .legend(Corner::LowerRight)
            .with(Series::new(
                format!("q{}", link_name(i)),
                column(t, &t.q, i),
                0,
            ))
            .with(
                Series::new(
                    format!("qd{} (desired)", link_name(i)),
                    column(t, &t.qd, i),
                    1,
                )
                .with_stroke(Stroke::Dashed),
            ),
        );
    }
    // On a linear axis the initial 0.5 rad hides the steady state of about 1e-3 rad: the
    // magnitude on a log axis shows both, with the settling threshold the claims use.
    for &i in &links {
        let err = abs_error(t, i);
        let end = t.time.last().copied().unwrap_or(1.0);
        figure = figure.with(
            Panel::new(
                format!("|Tracking error| of link {}, log scale", link_name(i)),
                TIME,
                format!("|q{0} - qd{0}| [rad]", link_name(i)),
            )
            .scales(Scale::Linear, Scale::Log)
            .with(Series::new(format!("|e{}|", link_name(i)), err, 0))
            .with(threshold(
                format!("{SETTLE_THRESHOLD} rad (settled below)"),
                (0.0, end),
                SETTLE_THRESHOLD,
            )),
        );
    }

    let torques: Vec<Vec<(f64, f64)>> = links.iter().map(|&i| column(t, &t.tau, i)).collect();
    let split = torques.iter().any(|c| dwarfed(&[c], INITIAL_PHASE));
    for &i in &links {
        let curve = &torques[i];
        let mut panel = Panel::new(
            format!("Input torque of link {}", link_name(i)),
            TIME,
            format!("tau{} [N.m]", link_name(i)),
        );
        if dwarfed(&[curve], INITIAL_PHASE) {
            if let Some((lo, hi)) = range_after(&[curve], INITIAL_PHASE, None) {
                panel.title = format!(
                    "Input torque of link {}, clipped to [{lo:.0}, {hi:.0}] N.m",
                    link_name(i)
                );
                panel = panel.y_range(lo, hi);
            }
        }
        figure = figure.with(panel.with(Series::new(
            format!("tau{}", link_name(i)),
            curve.clone(),
            2,
        )));
    }
    if split {
        for &i in &links {
            figure = figure.with(
                Panel::new(
                    format!(
                        "Input torque of link {}, first {INITIAL_PHASE} s, full scale",
                        link_name(i)
                    ),
                    TIME,
                    format!("tau{} [N.m]", link_name(i)),
                )
                .x_range(0.0, INITIAL_PHASE)
                .legend(Corner::LowerRight)
                .with(Series::new(
                    format!("tau{}", link_name(i)),
                    torques[i].clone(),
                    2,
                )),
            );
        }
    }

    // A sign reaching law switches the torque between its extremes every sample or two;
    // over 10 s that is a solid band, so a few tens of milliseconds show the switching.
    let summary = Summary::of(t);
    let chatters = links.iter().any(|&i| {
        let band = summary.max_tau_steady[i] - summary.min_tau_steady[i];
        band > 0.0 && summary.chattering[i] > CHATTER_SWEEPS_PER_S * band
    });
    if chatters {
        let from = STEADY_FROM;
        let to = STEADY_FROM + CHATTER_ZOOM;
        for &i in &links {
            figure = figure.with(
                Panel::new(
                    format!(
                        "Input torque of link {}, zoom on {from:.2}..{to:.2} s",
                        link_name(i)
                    ),
                    TIME,
                    format!("tau{} [N.m]", link_name(i)),
                )
                .x_range(from, to)
                .with(
                    Series::new(format!("tau{}", link_name(i)), torques[i].clone(), 2)
                        .with_stroke(Stroke::Markers),
                ),
            );
        }
    }

    if has_estimate {
        for &i in &links {
            let estimate = column(t, &t.tau_d_hat, i);
            let truth: Vec<(f64, f64)> = t
                .time
                .iter()
                .map(|&time| (time, disturbance.at(time)[i]))
                .collect();
            let amplitude = disturbance.amplitude[i].abs();
            let mut panel = Panel::new(
                format!("Adaptive estimate F{} of the disturbance", link_name(i)),
                TIME,
                format!("tau_d{} [N.m]", link_name(i)),
            );
            if dwarfed(&[&estimate], INITIAL_PHASE) {
                if let Some((lo, hi)) =
                    range_after(&[&estimate], INITIAL_PHASE, Some((-amplitude, amplitude)))
                {
                    let peak = largest_magnitude(&estimate, |time| time <= INITIAL_PHASE);
                    panel.title = format!(
                        "Adaptive estimate F{}, clipped (|F| reaches {peak:.0} N.m before {INITIAL_PHASE} s)",
                        link_name(i)
                    );
                    panel = panel.y_range(lo, hi);
                }
            }
            figure = figure.with(
                panel
                    .legend(Corner::LowerRight)
                    .with(Series::new(
                        format!("estimate tau_d_hat{}", link_name(i)),
                        estimate,
                        3,
                    ))
                    .with(
                        Series::new(
                            format!(
                                "true disturbance {}",
                                sine_label(disturbance.amplitude[i], disturbance.frequency)
                            ),
                            truth,
                            7,
                        )
                        .with_stroke(Stroke::Dashed),
                    ),
            );
        }
    }
    figure
}

fn sine_label(amplitude: f64, frequency: f64) -> String {
    if frequency == 1.0 {
        format!("{amplitude} sin(t)")
    } else {
        format!("{amplitude} sin({frequency} t)")
    }
}

/// The colour of a paper set in every comparison, so a variant keeps its colour.
fn set_color(set: &str) -> usize {
    variant_of(set).map_or(7, |v| match v {
        Variant::ClassicSmc => 6,
        Variant::BacksteppingLinear => 0,
        Variant::BacksteppingTerminal => 1,
        Variant::BacksteppingTerminalLimited => 2,
    })
}

/// The torque of the first `window` seconds of several runs overlaid, per link: at full
/// scale, and clipped to the range of the run with the smallest initial peak so that its
/// shape is visible next to the others.
pub fn torque_comparison(runs: &[(&str, &Trajectory)], window: f64) -> Figure {
    let title = format!(
        "Input torque in the first {window} s: {}",
        runs.iter()
            .map(|(set, _)| short_label(set))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let mut figure = Figure::new(title, 2);
    let curves: Vec<[Vec<(f64, f64)>; 2]> = runs
        .iter()
        .map(|(_, t)| [column(t, &t.tau, 0), column(t, &t.tau, 1)])
        .collect();
    let panel = |i: usize, title: String| {
        let mut p = Panel::new(title, TIME, format!("tau{} [N.m]", link_name(i)))
            .x_range(0.0, window)
            .legend(Corner::LowerRight);
        for ((set, _), c) in runs.iter().zip(&curves) {
            p = p.with(Series::new(short_label(set), c[i].clone(), set_color(set)));
        }
        p
    };
    for i in [0, 1] {
        figure = figure.with(panel(i, format!("Link {}, full scale", link_name(i))));
    }
    for i in [0, 1] {
        let gentlest = runs.iter().zip(&curves).min_by(|a, b| {
            let peak = |c: &[(f64, f64)]| largest_magnitude(c, |t| t <= window);
            peak(&a.1[i]).total_cmp(&peak(&b.1[i]))
        });
        let Some(((set, _), c)) = gentlest else {
            continue;
        };
        let inside: Vec<(f64, f64)> = c[i].iter().copied().filter(|p| p.0 <= window).collect();
        let mut p = panel(
            i,
            format!(
                "Link {}, clipped to the range of {}",
                link_name(i),
                short_label(set)
            ),
        );
        if let Some((lo, hi)) = range_after(&[&inside], 0.0, None) {
            p = p.y_range(lo, hi);
        }
        figure = figure.with(p);
    }
    figure
}

/// The tracking error of several runs overlaid, per link: signed on a linear axis, and its
/// magnitude on a log axis where the steady-state levels differ by decades.
pub fn error_comparison(runs: &[(&str, &Trajectory)]) -> Figure {
    let mut figure = Figure::new("Tracking error of all four variants", 2);
    let errors: Vec<[Vec<(f64, f64)>; 2]> = runs
        .iter()
        .map(|(_, t)| {
            [0, 1].map(|i| {
                t.time
                    .iter()
                    .zip(t.q.iter().zip(&t.qd))
                    .map(|(&time, (q, qd))| (time, q[i] - qd[i]))
                    .collect()
            })
        })
        .collect();
    for i in [0, 1] {
        let mut p = Panel::new(
            format!("Tracking error of link {}", link_name(i)),
            TIME,
            format!("q{0} - qd{0} [rad]", link_name(i)),
        );
        for ((set, _), e) in runs.iter().zip(&errors) {
            p = p.with(Series::new(short_label(set), e[i].clone(), set_color(set)));
        }
        figure = figure.with(p);
    }
    for i in [0, 1] {
        let mut p = Panel::new(
            format!("|Tracking error| of link {}, log scale", link_name(i)),
            TIME,
            format!("|q{0} - qd{0}| [rad]", link_name(i)),
        )
        .scales(Scale::Linear, Scale::Log)
        // After the transient every error is below 1e-2 rad: the top right is free.
        .legend(Corner::UpperRight);
        for ((set, _), e) in runs.iter().zip(&errors) {
            // Zero crossings would pull a log axis down to 1e-300; the floor is far below
            // any error the figure is about.
            let magnitude = e[i].iter().map(|&(t, v)| (t, v.abs().max(1e-9))).collect();
            p = p.with(Series::new(short_label(set), magnitude, set_color(set)));
        }
        // Empty decades on top hold the legend clear of the curves.
        let (lo, hi) = p
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|q| q.1))
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
        if lo > 0.0 && hi > lo {
            p = p.y_range(lo / 2.0, hi * 3000.0);
        }
        figure = figure.with(p);
    }
    figure
}

/// Deviation from the continuous-time reference against the communication step, log-log,
/// one column per coupling algorithm, with the fitted order in each legend entry.
pub fn coupling_figure(study: &CouplingStudy) -> Figure {
    let mut algorithms = Vec::new();
    for s in &study.series {
        if !algorithms.contains(&s.algorithm) {
            algorithms.push(s.algorithm);
        }
    }
    let mut figure = Figure::new(
        "Coupling error: deviation from the continuous-time reference against the step h",
        algorithms.len().max(1),
    );
    type Metric = (
        &'static str,
        &'static str,
        fn(&crate::studies::CouplingSeries) -> (&[f64], f64),
    );
    let metrics: [Metric; 2] = [
        ("max |q - q_ref|", "max |q - q_ref| [rad]", |s| {
            (&s.q_deviation, s.q_order)
        }),
        (
            "|peak |tau| - peak |tau_ref||",
            "peak torque deviation [N.m]",
            |s| (&s.peak_tau_deviation, s.peak_tau_order),
        ),
    ];
    for (what, unit, pick) in metrics {
        for algorithm in &algorithms {
            let mut p = Panel::new(
                format!("{what}, {}", algorithm_name(*algorithm)),
                "communication step h [s]",
                unit,
            )
            .scales(Scale::Log, Scale::Log)
            // Deviations grow with h: the upper left is where no data is.
            .legend(Corner::UpperLeft);
            for s in study.series.iter().filter(|s| s.algorithm == *algorithm) {
                let (values, order) = pick(s);
                let points: Vec<(f64, f64)> =
                    s.h.iter().copied().zip(values.iter().copied()).collect();
                // A log axis cannot show a zero or a divergence; say so in the legend
                // rather than drop the point silently.
                let diverged: Vec<String> = points
                    .iter()
                    .filter(|p| !p.1.is_finite())
                    .map(|p| format!("{:.0e}", p.0))
                    .collect();
                let zeros = points.iter().filter(|p| p.1 == 0.0).count();
                let mut label = short_label(&s.set);
                if zeros == points.len() {
                    label.push_str(": 0 at every h, not drawn");
                } else if order.is_finite() {
                    let _ = write!(label, " (order {order:.2})");
                }
                if !diverged.is_empty() {
                    let _ = write!(label, ", diverged at h = {}", diverged.join(", "));
                }
                p = p.with(
                    Series::new(label, points, set_color(&s.set)).with_stroke(Stroke::Markers),
                );
            }
            figure = figure.with(p);
        }
    }
    figure
}

fn algorithm_name(algorithm: crate::monolithic::Algorithm) -> &'static str {
    match algorithm {
        crate::monolithic::Algorithm::GaussSeidel => "Gauss-Seidel",
        crate::monolithic::Algorithm::Jacobi => "Jacobi",
    }
}

/// |q - qd| of link `i`, floored at 1e-9 rad so that a zero crossing does not pull a log axis
/// down to 1e-300 (the floor is far below any error the figures are about).
fn abs_error(t: &Trajectory, i: usize) -> Vec<(f64, f64)> {
    t.time
        .iter()
        .zip(t.q.iter().zip(&t.qd))
        .map(|(&time, (q, qd))| (time, (q[i] - qd[i]).abs().max(1e-9)))
        .collect()
}

/// A dashed horizontal line at `y` over `x`, in the reference colour (black).
fn threshold(label: String, (x0, x1): (f64, f64), y: f64) -> Series {
    Series::new(label, vec![(x0, y), (x1, y)], 7).with_stroke(Stroke::Dashed)
}

/// The sliding variables of every run, per link: the first half second on a linear axis
/// (where they start at |s| of 10 to 25 and are driven to the surface), and |s| over the
/// whole run on a log axis (where they stay, at the level the disturbance leaves).
pub fn sliding_figure(runs: &[(&str, &Trajectory)]) -> Figure {
    let mut figure = Figure::new("Sliding variables s1, s2 of every variant", 2);
    for i in [0, 1] {
        let mut p = Panel::new(
            format!("s{} in the first {INITIAL_PHASE} s", link_name(i)),
            TIME,
            format!("s{}", link_name(i)),
        )
        .x_range(0.0, INITIAL_PHASE)
        .legend(if i == 0 {
            Corner::UpperRight
        } else {
            Corner::LowerRight
        });
        for (set, t) in runs {
            p = p.with(Series::new(
                short_label(set),
                column(t, &t.s, i),
                set_color(set),
            ));
        }
        figure = figure.with(p);
    }
    for i in [0, 1] {
        let mut p = Panel::new(
            format!("|s{}| over the run, log scale", link_name(i)),
            TIME,
            format!("|s{}|", link_name(i)),
        )
        .scales(Scale::Linear, Scale::Log)
        .legend(Corner::UpperRight);
        for (set, t) in runs {
            let magnitude = t
                .time
                .iter()
                .zip(&t.s)
                .map(|(&time, s)| (time, s[i].abs().max(1e-9)))
                .collect();
            p = p.with(Series::new(short_label(set), magnitude, set_color(set)));
        }
        // Two empty decades on top hold the legend clear of the curves.
        let (lo, hi) = p
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|q| q.1))
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
        if lo > 0.0 && hi > lo {
            p = p.y_range(lo / 2.0, hi * 300.0);
        }
        figure = figure.with(p);
    }
    figure
}

/// One run's end effector: the tip as the plant reports it (`plant.x`, `plant.y`) and the
/// desired tip, the forward kinematics of `qd`.
#[derive(Clone, Debug)]
pub struct TipPath<'a> {
    pub set: &'a str,
    pub time: &'a [f64],
    pub tip: Vec<(f64, f64)>,
    pub desired: Vec<(f64, f64)>,
}

/// The end effector in the plane against the desired path: the whole motion, the first
/// second where the runs converge onto the path, and the distance to the desired tip over
/// time on a log axis.
pub fn end_effector_figure(paths: &[TipPath]) -> Figure {
    let mut figure = Figure::new(
        "End effector in the plane (x, y) against the desired path",
        2,
    );
    let zoom = 1.0;
    for (title, window) in [
        (
            "Whole motion, 0..10 s (desired: black dots every 0.5 s)".to_string(),
            f64::INFINITY,
        ),
        (
            format!("First {zoom} s: onto the path (desired: black dots every 0.1 s)"),
            zoom,
        ),
    ] {
        let mut p = Panel::new(title, "x [m]", "y [m]").legend(Corner::LowerLeft);
        for path in paths {
            let points: Vec<(f64, f64)> = path
                .time
                .iter()
                .zip(&path.tip)
                .filter(|(t, _)| **t <= window)
                .map(|(_, p)| *p)
                .collect();
            p = p.with(Series::new(
                short_label(path.set),
                points,
                set_color(path.set),
            ));
        }
        // Drawn last, on top: the runs converge onto it and would hide a line. The desired
        // tip moves slowly at first (the quintic starts at rest), so dots at fixed times show
        // its pace as well as its path.
        if let Some(first) = paths.first() {
            let every = if window.is_finite() { 0.1 } else { 0.5 };
            let desired: Vec<(f64, f64)> = first
                .time
                .iter()
                .zip(&first.desired)
                .filter(|(t, _)| **t <= window)
                .filter(|(t, _)| {
                    let k = (**t / every).round();
                    (**t - k * every).abs() < 1e-9
                })
                .map(|(_, p)| *p)
                .collect();
            p = p.with(Series::new("desired tip", desired, 7).with_stroke(Stroke::Markers));
        }
        figure = figure.with(p);
    }
    let mut p = Panel::new(
        "Distance of the tip from the desired tip, log scale",
        TIME,
        "|p - pd| [m]",
    )
    .scales(Scale::Linear, Scale::Log)
    .legend(Corner::UpperRight);
    for path in paths {
        let distance = path
            .time
            .iter()
            .zip(path.tip.iter().zip(&path.desired))
            .map(|(&t, (a, b))| (t, (a.0 - b.0).hypot(a.1 - b.1).max(1e-9)))
            .collect();
        p = p.with(Series::new(
            short_label(path.set),
            distance,
            set_color(path.set),
        ));
    }
    figure.with(p)
}

/// The estimate's RMS error against the adaptation rate, per link, with the 1 N.m the claim
/// asks for and the paper's rate; then what the rate costs: the tracking error after 2 s and
/// the initial torque.
pub fn lambda_figure(sweeps: &[LambdaSweep], good_rms: f64, paper_lambda: f64) -> Figure {
    let mut figure = Figure::new(
        "Adaptation rate lambda: how good the disturbance estimate gets, and what it costs",
        2,
    );
    let lambdas: Vec<f64> = sweeps
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.lambda))
        .collect();
    let span = (
        lambdas.iter().copied().fold(f64::INFINITY, f64::min),
        lambdas.iter().copied().fold(0.0, f64::max),
    );
    for i in [0, 1] {
        let mut p = Panel::new(
            format!("RMS of tau_d_hat{0} - tau_d{0} over 2..10 s", link_name(i)),
            "adaptation rate lambda",
            "RMS estimate error [N.m]",
        )
        .scales(Scale::Log, Scale::Log)
        .legend(Corner::LowerLeft);
        for s in sweeps {
            // Runs that no longer track are left out: their estimate is no estimate.
            let points = s
                .points
                .iter()
                .filter(|p| p.tracks())
                .filter_map(|p| p.rms_estimate_err.map(|r| (p.lambda, r[i])))
                .collect();
            let mut label = s.label();
            match (&s.first_good, s.loses_tracking_from) {
                (Some(g), _) => {
                    let _ = write!(label, ": below {good_rms} N.m from {:.0}", g.lambda);
                }
                (None, Some(l)) => {
                    let _ = write!(label, ": never below; no tracking from {l:.0}");
                }
                (None, None) => label.push_str(": never below"),
            }
            p = p.with(Series::new(label, points, sweep_color(s)).with_stroke(Stroke::Markers));
        }
        p = p.with(threshold(format!("{good_rms} N.m"), span, good_rms));
        let drawn: Vec<f64> = sweeps
            .iter()
            .flat_map(|s| {
                s.points
                    .iter()
                    .filter(|p| p.tracks())
                    .filter_map(|p| p.rms_estimate_err.map(|r| r[i]))
            })
            .chain([good_rms])
            .collect();
        let top = drawn.iter().copied().fold(0.0, f64::max);
        let bottom = drawn.iter().copied().fold(f64::INFINITY, f64::min);
        p = p.with(
            Series::new(
                format!("the paper's lambda = {paper_lambda}"),
                vec![(paper_lambda, bottom / 3.0), (paper_lambda, top * 300.0)],
                6,
            )
            .with_stroke(Stroke::Dashed),
        );
        // Two empty decades on top hold the legend clear of the curves.
        figure = figure.with(
            p.legend(Corner::UpperRight)
                .y_range(bottom / 3.0, top * 300.0),
        );
    }
    let mut err = Panel::new(
        "Largest |q - qd| after 2 s (every run)",
        "adaptation rate lambda",
        "peak |e| [rad]",
    )
    .scales(Scale::Log, Scale::Log)
    .legend(Corner::UpperLeft);
    let mut torque = Panel::new(
        "Largest |tau| for t <= 0.5 s, over both links",
        "adaptation rate lambda",
        "peak |tau| [N.m]",
    )
    .scales(Scale::Log, Scale::Log)
    .legend(Corner::UpperLeft);
    for s in sweeps {
        let e = s
            .points
            .iter()
            .filter_map(|p| p.peak_err_steady.map(|v| (p.lambda, v)))
            .collect();
        let t = s
            .points
            .iter()
            .filter_map(|p| p.peak_tau_initial.map(|v| (p.lambda, v[0].max(v[1]))))
            .collect();
        err = err.with(Series::new(s.label(), e, sweep_color(s)).with_stroke(Stroke::Markers));
        torque =
            torque.with(Series::new(s.label(), t, sweep_color(s)).with_stroke(Stroke::Markers));
    }
    figure.with(err).with(torque)
}

/// A sweep at the experiments' 1 ms has its set's colour; at another step, a colour of its own.
fn sweep_color(s: &LambdaSweep) -> usize {
    if (s.h - 1e-3).abs() < 1e-12 {
        set_color(&s.set)
    } else {
        5
    }
}

/// The robustness table as curves: per nominal-model case, the peak tracking error after 2 s
/// against the disturbance scale, one curve per variant, with the 0.01 rad threshold.
pub fn robustness_figure(study: &RobustnessStudy) -> Figure {
    let mut figure = Figure::new(
        "Robustness: peak |q - qd| after 2 s against the disturbance scale, per nominal model",
        3,
    );
    let mut models = Vec::new();
    for r in &study.rows {
        if !models.contains(&r.model) {
            models.push(r.model);
        }
    }
    let span = (
        DISTURBANCE_SCALES
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min),
        DISTURBANCE_SCALES.iter().copied().fold(0.0, f64::max),
    );
    for model in models {
        let mut p = Panel::new(
            format!("controller's model: {}", model.label()),
            "disturbance amplitude x 10 N.m",
            "peak |e| after 2 s [rad]",
        )
        .scales(Scale::Log, Scale::Log)
        .legend(Corner::UpperLeft);
        for (j, set) in study.sets.iter().enumerate() {
            let points: Vec<(f64, f64)> = study
                .rows
                .iter()
                .filter(|r| r.model == model)
                .map(|r| (r.disturbance_scale, r.peak_err_after_2s[j]))
                .collect();
            let failed = points.iter().filter(|p| !p.1.is_finite()).count();
            let mut label = short_label(set);
            if failed > 0 {
                let _ = write!(label, " ({failed} failed, not drawn)");
            }
            p = p.with(Series::new(label, points, set_color(set)).with_stroke(Stroke::Markers));
        }
        let (lo, hi) = p
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|q| q.1))
            .filter(|v| v.is_finite())
            .fold((SETTLE_THRESHOLD, SETTLE_THRESHOLD), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
        // A decade and a half on top holds the legend clear of the curves.
        figure = figure.with(
            p.with(threshold(
                format!("{SETTLE_THRESHOLD} rad"),
                span,
                SETTLE_THRESHOLD,
            ))
            .y_range(lo / 2.0, hi * 30.0),
        );
    }
    figure
}

/// Variant 4 with and without the anti-windup option against variant 3, over the first
/// `window` seconds: the torque of link 1, its disturbance estimate, and |e1| on a log axis.
pub fn anti_windup_figure(study: &AntiWindup, window: f64) -> Figure {
    let mut figure = Figure::new(
        "Variant 4's lower torque limit and the windup of the estimate (link 1)",
        3,
    );
    figure.row_height = 420;
    let colors = [1, 2, 4];
    let strokes = [Stroke::Solid, Stroke::Solid, Stroke::Dashed];
    let mut tau = Panel::new("Input torque tau1", TIME, "tau1 [N.m]")
        .x_range(0.0, window)
        .legend(Corner::UpperRight);
    let mut hat = Panel::new("Disturbance estimate tau_d_hat1", TIME, "tau_d_hat1 [N.m]")
        .x_range(0.0, window)
        .legend(Corner::UpperRight);
    let mut err = Panel::new("|q1 - qd1|, log scale", TIME, "|e1| [rad]")
        .x_range(0.0, window)
        .scales(Scale::Linear, Scale::Log)
        .legend(Corner::UpperRight);
    for (k, run) in study.runs.iter().enumerate() {
        let name = ANTI_WINDUP_RUNS[k];
        tau = tau
            .with(Series::new(name, column(run, &run.tau, 0), colors[k]).with_stroke(strokes[k]));
        hat = hat.with(
            Series::new(name, column(run, &run.tau_d_hat, 0), colors[k]).with_stroke(strokes[k]),
        );
        err = err.with(Series::new(name, abs_error(run, 0), colors[k]).with_stroke(strokes[k]));
    }
    // Variant 3's initial torque is thousands of N.m: clip to what the limited runs command
    // so that the effect of the limit is visible; the full scale is in the variant 3 figure.
    if let Some((lo, hi)) =
        range_after(&[&column(&study.runs[1], &study.runs[1].tau, 0)], 0.0, None)
    {
        tau.title = format!("Input torque tau1, clipped to [{lo:.0}, {hi:.0}] N.m");
        tau = tau.y_range(lo, hi);
    }
    // Two empty decades on top hold the legend clear of the curves.
    let (lo, hi) = err
        .series
        .iter()
        .flat_map(|s| s.points.iter().filter(|q| q.0 <= window).map(|q| q.1))
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > 0.0 && hi > lo {
        err = err.y_range(lo / 2.0, hi * 300.0);
    }
    figure.with(tau).with(hat).with(err)
}

/// Error against cost for every method of the study by method: one panel per set, the
/// largest |q - q_ref| against the fmi2DoStep calls, each run a marker joined along its
/// series (fixed steps from long to short, tolerances from loose to tight).
pub fn methods_figure(study: &crate::methods::MethodStudy) -> Figure {
    let mut figure = Figure::new(
        "Coupling error against cost: max |q - q_ref| against fmi2DoStep calls, per method",
        study.plan.sets.len().max(1),
    );
    for set in &study.plan.sets {
        let mut p = Panel::new(
            format!("{}, Gauss-Seidel", short_label(set)),
            "fmi2DoStep calls over both FMUs",
            "max |q - q_ref| [rad]",
        )
        .scales(Scale::Log, Scale::Log)
        // Errors fall with cost: the upper right is where no data is.
        .legend(Corner::UpperRight);
        for s in study.series.iter().filter(|s| &s.set == set) {
            use crate::methods::Method;
            // The two linear extrapolations far apart in the palette, the fixed ones cool.
            let color = match s.method {
                Method::Fixed { extrapolation: 0 } => 0,
                Method::Fixed { extrapolation: 1 } => 5,
                Method::Fixed { .. } => 2,
                Method::Adaptive { extrapolation: 0 } => 3,
                Method::Adaptive { .. } => 1,
            };
            let points: Vec<(f64, f64)> = s
                .points
                .iter()
                .filter(|p| p.q_error.is_finite() && p.q_error > 0.0)
                .map(|p| (p.stats.do_step_calls as f64, p.q_error))
                .collect();
            let mut label = s.method.label();
            if let Some(order) = s.order.filter(|o| o.is_finite()) {
                let _ = write!(label, " (order {order:.2})");
            }
            p = p.with(Series::new(label, points, color).with_stroke(Stroke::Markers));
        }
        figure = figure.with(p);
    }
    figure
}
