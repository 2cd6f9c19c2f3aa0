//! Time integration of the state equation (18) over one communication step.
//!
//! A co-simulation master holds the torque input constant over each communication step
//! `[t, t + h]` ([`advance`]), or passes its time derivatives at `t` so that the torque is a
//! polynomial over the step ([`advance_interpolated`], each stage evaluated with the torque at
//! its own time); the built-in disturbance `tau_d(t)` (docs/paper-errata.md, E18) is a known
//! function of time, so it is evaluated at every stage time rather than held.
//!
//! # Method
//!
//! Butcher's seven-stage, sixth-order explicit Runge-Kutta method with
//! `n = ceil(h / MAX_INTERNAL_STEP)` equal sub-steps, so that every step ends on `t + h`
//! whatever `h` is. Why this one:
//!
//! - Explicit and fixed-step: deterministic, allocation-free, no iteration that could fail
//!   to converge, and the same sequence of operations for the same inputs.
//! - The right-hand side is smooth (trigonometric in q, quadratic in dq) and non-stiff (the
//!   fastest motions have time scales of ~0.1 s against steps of ~1 ms), so a high order pays
//!   off directly: per unit of simulated time, sixth order with 7 stages at 2 ms costs
//!   3500 evaluations/s, while classical RK4, measured at 2.1e-10 energy drift with 0.5 ms
//!   steps, would need ~0.2 ms (~18 000 evaluations/s) for the same 7e-12.
//! - Not adaptive: the communication step already bounds the work, and an adaptive step
//!   sequence would make the result depend on the communication grid less predictably.
//!
//! # Choice of `MAX_INTERNAL_STEP = 2 ms`
//!
//! Measured with the tests of this module (release build), energy drift over 10 s from the
//! paper's initial state with no torque, 10 ms communication steps, for an internal step of
//! 5 / 2.5 / 2 / 1 ms: 1.7e-9 / 2.8e-11 / 7.5e-12 / 2.1e-13 relative (sixth order: halving the
//! step divides it by ~60; 1 ms is at the rounding floor). The requirement is 1e-9, so 2 ms
//! leaves a factor ~130 (and ~65 from the state `q = 0, dq = (2, -3)`: 1.5e-11); 5 ms would
//! fail. The constant-torque trajectory test (tau = (30, 5) N.m, paper disturbance) is then
//! within ~7e-12 rad of the reference over 5 s, against the 1e-8 required. At 1 ms
//! communication steps a step is one sub-step whatever the bound; 10 000 such calls (10 s)
//! took 2.5 to 4 ms in a release build, and 1 000 calls at 10 ms (5 sub-steps each) ~2 ms,
//! well under the 20 ms budget.

use nalgebra::Vector2;

use crate::dynamics::{joint_acceleration, ArmParameters};

/// Longest internal integration step, s (see the module comment for how it was chosen).
pub const MAX_INTERNAL_STEP: f64 = 2e-3;

/// Joint angles and velocities, the state `x1 = q`, `x2 = dq` of eq. (18).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmState {
    /// Joint angles `q1, q2`, rad.
    pub q: Vector2<f64>,
    /// Joint velocities `dq1, dq2`, rad/s.
    pub dq: Vector2<f64>,
}

impl ArmState {
    /// The paper's initial state read as docs/paper-errata.md, E17, does: q1 = 0.5, dq1 = 0.3,
    /// q2 = -0.5, dq2 = 0.5.
    pub const PAPER_INITIAL: ArmState = ArmState {
        q: Vector2::new(0.5, -0.5),
        dq: Vector2::new(0.3, 0.5),
    };
}

/// Time derivative of an [`ArmState`]: `dx1/dt = x2` and `dx2/dt` of eq. (18).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateDerivative {
    /// `dq/dt`, rad/s (the state's velocity).
    pub dq: Vector2<f64>,
    /// `d(dq)/dt`, rad/s2.
    pub ddq: Vector2<f64>,
}

/// The plant's built-in disturbance torque `tau_d,i(t) = amplitude_i * sin(frequency * t)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Disturbance {
    /// Amplitude per joint (`dist_a1`, `dist_a2`), N.m.
    pub amplitude: Vector2<f64>,
    /// Angular frequency (`dist_w`), rad/s.
    pub frequency: f64,
}

impl Disturbance {
    /// docs/paper-errata.md, E18: `10 sin(t)` N.m on both joints.
    pub const PAPER: Disturbance = Disturbance {
        amplitude: Vector2::new(10.0, 10.0),
        frequency: 1.0,
    };

    /// No built-in disturbance.
    pub const NONE: Disturbance = Disturbance {
        amplitude: Vector2::new(0.0, 0.0),
        frequency: 0.0,
    };

    /// The disturbance torque at time `t`, N.m.
    pub fn at(&self, t: f64) -> Vector2<f64> {
        self.amplitude * (self.frequency * t).sin()
    }
}

/// Right-hand side of eq. (18) at time `t`: the torque applied is `tau` plus the built-in
/// disturbance at `t`.
///
/// `tau` is everything applied from outside the plant (the commanded torque plus the
/// external disturbance input). A continuous-time reference simulation may call this with
/// a `tau` that varies in time.
pub fn state_derivative(
    params: &ArmParameters,
    disturbance: &Disturbance,
    t: f64,
    state: &ArmState,
    tau: &Vector2<f64>,
) -> StateDerivative {
    derivative_with(params, state, &(tau + disturbance.at(t)))
}

/// The right-hand side with `applied`, the total torque, given.
fn derivative_with(
    params: &ArmParameters,
    state: &ArmState,
    applied: &Vector2<f64>,
) -> StateDerivative {
    StateDerivative {
        dq: state.dq,
        ddq: joint_acceleration(params, &state.q, &state.dq, applied),
    }
}

/// Advances `state` from `t` to `t + h` with `tau` held constant over the step and the
/// built-in disturbance evaluated continuously in time.
///
/// The step is split into `ceil(h / MAX_INTERNAL_STEP)` equal sub-steps, so it ends on
/// `t + h` whatever `h` is; `h = 0` returns `state` unchanged. Deterministic and
/// allocation-free. The caller passes finite inputs and `h >= 0` (the FMI adapter rejects
/// anything else first); if it does not, the result is all NaN: never a panic, and never a
/// state that looks valid.
pub fn advance(
    params: &ArmParameters,
    disturbance: &Disturbance,
    state: &ArmState,
    t: f64,
    h: f64,
    tau: &Vector2<f64>,
) -> ArmState {
    advance_with_max_step(params, disturbance, state, t, h, tau, MAX_INTERNAL_STEP)
}

/// A torque given by its value and first two time derivatives at the start `t` of a
/// communication step: `tau(t + s) = value + s rate + s^2 / 2 curvature`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TorquePolynomial {
    /// `tau(t)`, N.m.
    pub value: Vector2<f64>,
    /// `d tau / dt` at `t`, N.m/s.
    pub rate: Vector2<f64>,
    /// `d^2 tau / dt^2` at `t`, N.m/s2.
    pub curvature: Vector2<f64>,
}

impl TorquePolynomial {
    /// The torque `s` seconds after the start of the step.
    pub fn at(&self, s: f64) -> Vector2<f64> {
        self.value + (self.rate + self.curvature * (0.5 * s)) * s
    }
}

/// [`advance`] with the torque `tau.at(s)` at time `t + s` instead of a held one: every
/// stage of every sub-step is evaluated with the torque at its own time, so the only error
/// is the method's. Same guarantees as [`advance`].
pub fn advance_interpolated(
    params: &ArmParameters,
    disturbance: &Disturbance,
    state: &ArmState,
    t: f64,
    h: f64,
    tau: &TorquePolynomial,
) -> ArmState {
    advance_with(params, disturbance, state, t, h, MAX_INTERNAL_STEP, |s| {
        tau.at(s)
    })
}

/// [`advance`] with the longest internal step as a parameter, for the experiments that
/// chose [`MAX_INTERNAL_STEP`].
fn advance_with_max_step(
    params: &ArmParameters,
    disturbance: &Disturbance,
    state: &ArmState,
    t: f64,
    h: f64,
    tau: &Vector2<f64>,
    max_step: f64,
) -> ArmState {
    advance_with(params, disturbance, state, t, h, max_step, |_| *tau)
}

/// The sub-stepping of [`advance`] with the torque `torque(s)` at time `t + s`.
fn advance_with(
    params: &ArmParameters,
    disturbance: &Disturbance,
    state: &ArmState,
    t: f64,
    h: f64,
    max_step: f64,
    torque: impl Fn(f64) -> Vector2<f64>,
) -> ArmState {
    if !(h.is_finite() && h >= 0.0 && t.is_finite()) {
        let nan = Vector2::new(f64::NAN, f64::NAN);
        return ArmState { q: nan, dq: nan };
    }
    let n = sub_steps(h, max_step);
    if n == 0 {
        return *state;
    }
    let dt = h / n as f64;
    let mut x = *state;
    for i in 0..n {
        // Sub-step times counted from t, not summed, so they do not drift.
        let start = i as f64 * dt;
        x = rk6_step(params, disturbance, &x, t + start, dt, |c| {
            torque(start + c)
        });
    }
    x
}

/// Number of equal sub-steps of at most `max_step` that make up `h`.
///
/// `h / max_step` can come out a few ulps above an integer (0.01 / 0.002 is one such
/// case): a relative slack of 1e-12 keeps that from costing a whole extra sub-step, while
/// lengthening a sub-step by at most 1e-12 relative, which no accuracy figure notices.
/// The float-to-int cast saturates, so a huge finite `h` is just slow.
fn sub_steps(h: f64, max_step: f64) -> u64 {
    (h / max_step * (1.0 - 1e-12)).ceil() as u64
}

/// Butcher's sixth-order, seven-stage method (J. C. Butcher, 1964): nodes `C`, stage
/// coefficients `A` (lower triangle, row `s` for stage `s`), weights `B`.
const STAGES: usize = 7;
const C: [f64; STAGES] = [0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0 / 3.0, 0.5, 0.5, 1.0];
const A: [[f64; STAGES - 1]; STAGES] = [
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1.0 / 3.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 2.0 / 3.0, 0.0, 0.0, 0.0, 0.0],
    [1.0 / 12.0, 1.0 / 3.0, -1.0 / 12.0, 0.0, 0.0, 0.0],
    [-1.0 / 16.0, 9.0 / 8.0, -3.0 / 16.0, -3.0 / 8.0, 0.0, 0.0],
    [0.0, 9.0 / 8.0, -3.0 / 8.0, -3.0 / 4.0, 0.5, 0.0],
    [
        9.0 / 44.0,
        -9.0 / 11.0,
        63.0 / 44.0,
        18.0 / 11.0,
        0.0,
        -16.0 / 11.0,
    ],
];
const B: [f64; STAGES] = [
    11.0 / 120.0,
    0.0,
    27.0 / 40.0,
    27.0 / 40.0,
    -4.0 / 15.0,
    -4.0 / 15.0,
    11.0 / 120.0,
];

/// For each stage, the first stage with the same node: the method evaluates twice at a third
/// and twice at half of the step, where the disturbance (a sine) is the same.
const FIRST_AT_NODE: [usize; STAGES] = first_at_same_node();

const fn first_at_same_node() -> [usize; STAGES] {
    let mut first = [0; STAGES];
    let mut s = 0;
    while s < STAGES {
        let mut j = 0;
        while C[j] != C[s] {
            j += 1;
        }
        first[s] = j;
        s += 1;
    }
    first
}

/// `state + h * rate`, the combination every stage is built from.
fn displaced(state: &ArmState, h: f64, rate: &StateDerivative) -> ArmState {
    ArmState {
        q: state.q + rate.dq * h,
        dq: state.dq + rate.ddq * h,
    }
}

/// One step of length `dt` from `(t, x)`, with the torque `torque(c dt)` at the stage time
/// `t + c dt`.
fn rk6_step(
    params: &ArmParameters,
    disturbance: &Disturbance,
    x: &ArmState,
    t: f64,
    dt: f64,
    torque: impl Fn(f64) -> Vector2<f64>,
) -> ArmState {
    let zero = StateDerivative {
        dq: Vector2::zeros(),
        ddq: Vector2::zeros(),
    };
    let mut k = [zero; STAGES];
    // The disturbance at each stage's time, taken from an earlier stage at the same time:
    // the same sine of the same argument, computed once.
    let mut tau_d = [Vector2::zeros(); STAGES];
    for s in 0..STAGES {
        let mut stage = *x;
        for (a, kj) in A[s].iter().zip(&k).take(s) {
            stage = displaced(&stage, a * dt, kj);
        }
        let first = FIRST_AT_NODE[s];
        tau_d[s] = if first < s {
            tau_d[first]
        } else {
            disturbance.at(t + C[s] * dt)
        };
        let tau = torque(C[s] * dt);
        k[s] = derivative_with(params, &stage, &(tau + tau_d[s]));
    }
    let mut next = *x;
    for (b, ks) in B.iter().zip(&k) {
        next = displaced(&next, b * dt, ks);
    }
    next
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::total_energy;

    /// State as `[q1, q2, dq1, dq2]` for the reference integrator.
    type Y = [f64; 4];

    /// Eq. (18) with M, C, G of section IV written out again, independently of `dynamics`
    /// and `state_derivative`, so that the reference checks the wiring as well.
    fn reference_rhs(p: &ArmParameters, d: &Disturbance, tau: &Vector2<f64>, t: f64, y: &Y) -> Y {
        let [q1, q2, dq1, dq2] = *y;
        let v = (p.m1 + p.m2) * p.l1 * p.l1;
        let q01 = p.m2 * p.l2 * p.l2;
        let q02 = p.m2 * p.l1 * p.l2;
        let q03 = (p.m1 + p.m2) * p.l1;
        let q04 = p.m2 * p.l2;
        let (m11, m12, m22) = (v + q01 + 2.0 * q02 * q2.cos(), q01 + q02 * q2.cos(), q01);
        let s2 = q2.sin();
        let c_dq = [
            -q02 * dq2 * s2 * dq1 - q02 * (dq1 + dq2) * s2 * dq2,
            q02 * dq1 * s2 * dq1,
        ];
        let g1 = q03 * p.g * q1.cos() + q04 * p.g * (q1 + q2).cos();
        let g2 = q04 * p.g * (q1 + q2).cos();
        let w = (d.frequency * t).sin();
        let r1 = tau[0] + d.amplitude[0] * w - c_dq[0] - g1;
        let r2 = tau[1] + d.amplitude[1] * w - c_dq[1] - g2;
        let det = m11 * m22 - m12 * m12;
        [
            dq1,
            dq2,
            (m22 * r1 - m12 * r2) / det,
            (m11 * r2 - m12 * r1) / det,
        ]
    }

    /// Adaptive Dormand-Prince 5(4) with a mixed absolute/relative tolerance `tol`,
    /// integrating from `t0` through each of `outputs` (increasing) and returning the state
    /// there. Steps are clipped to land on every output time.
    fn dopri5(f: impl Fn(f64, &Y) -> Y, t0: f64, y0: Y, outputs: &[f64], tol: f64) -> Vec<Y> {
        const C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
        const A: [[f64; 6]; 7] = [
            [0.0; 6],
            [0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
            [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
            [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
            [
                19372.0 / 6561.0,
                -25360.0 / 2187.0,
                64448.0 / 6561.0,
                -212.0 / 729.0,
                0.0,
                0.0,
            ],
            [
                9017.0 / 3168.0,
                -355.0 / 33.0,
                46732.0 / 5247.0,
                49.0 / 176.0,
                -5103.0 / 18656.0,
                0.0,
            ],
            [
                35.0 / 384.0,
                0.0,
                500.0 / 1113.0,
                125.0 / 192.0,
                -2187.0 / 6784.0,
                11.0 / 84.0,
            ],
        ];
        // Fifth-order weights are the last row of A (first same as last); E = b5 - b4.
        const E: [f64; 7] = [
            71.0 / 57600.0,
            0.0,
            -71.0 / 16695.0,
            71.0 / 1920.0,
            -17253.0 / 339200.0,
            22.0 / 525.0,
            -1.0 / 40.0,
        ];
        let mut t = t0;
        let mut y = y0;
        let mut h = 1e-4;
        let mut out = Vec::with_capacity(outputs.len());
        for &t_out in outputs {
            while t < t_out {
                let last = t + h >= t_out;
                let step = if last { t_out - t } else { h };
                let mut k = [[0.0; 4]; 7];
                for s in 0..7 {
                    let mut ys = y;
                    for (j, kj) in k.iter().enumerate().take(s) {
                        for i in 0..4 {
                            ys[i] += step * A[s][j] * kj[i];
                        }
                    }
                    k[s] = f(t + C[s] * step, &ys);
                }
                let mut y_new = y;
                let mut err2 = 0.0;
                for i in 0..4 {
                    let mut e = 0.0;
                    for s in 0..7 {
                        if s < 6 {
                            y_new[i] += step * A[6][s] * k[s][i];
                        }
                        e += step * E[s] * k[s][i];
                    }
                    let scale = tol * (1.0 + y[i].abs().max(y_new[i].abs()));
                    err2 += (e / scale).powi(2);
                }
                let err = (err2 / 4.0).sqrt();
                if err <= 1.0 {
                    t = if last { t_out } else { t + step };
                    y = y_new;
                }
                h = step * (0.9 * err.max(1e-10).powf(-0.2)).clamp(0.2, 5.0);
            }
            out.push(y);
        }
        out
    }

    fn to_y(x: &ArmState) -> Y {
        [x.q[0], x.q[1], x.dq[0], x.dq[1]]
    }

    /// Largest angle difference between `advance` in steps of `h` over [0, t_end] and the
    /// reference, at every communication point.
    fn max_angle_error(
        start: &ArmState,
        tau: &Vector2<f64>,
        h: f64,
        t_end: f64,
        max_step: f64,
        reference: &dyn Fn(&[f64]) -> Vec<Y>,
    ) -> f64 {
        let p = ArmParameters::PAPER;
        let d = Disturbance::PAPER;
        let steps = (t_end / h).round() as usize;
        let times: Vec<f64> = (1..=steps).map(|k| k as f64 * h).collect();
        let expected = reference(&times);
        let mut x = *start;
        let mut worst: f64 = 0.0;
        for (k, y) in expected.iter().enumerate() {
            x = advance_with_max_step(&p, &d, &x, k as f64 * h, h, tau, max_step);
            worst = worst.max((x.q[0] - y[0]).abs()).max((x.q[1] - y[1]).abs());
        }
        worst
    }

    /// Paper parameters; a reference at tolerance `tol` from `start` under `tau` and `d`.
    fn reference_from(
        start: ArmState,
        t0: f64,
        tau: Vector2<f64>,
        d: Disturbance,
        tol: f64,
    ) -> impl Fn(&[f64]) -> Vec<Y> {
        move |times: &[f64]| {
            let p = ArmParameters::PAPER;
            let f = |t: f64, y: &Y| reference_rhs(&p, &d, &tau, t, y);
            dopri5(f, t0, to_y(&start), times, tol)
        }
    }

    /// The constant torque of the trajectory tests: link 1 swings between -2.3 and 0.5 rad
    /// and link 2 turns over twice (q2 from -1 to 12.9 rad) in 5 s, without the extreme
    /// sensitivity of stronger torques (a 1e-9 initial perturbation grows ~20-fold).
    const TAU: Vector2<f64> = Vector2::new(30.0, 5.0);

    #[test]
    fn reference_integrator_is_converged() {
        // The reference must be far more accurate than the 1e-8 rad it judges. Tightening
        // its tolerance from 1e-12 to 1e-13 moves it by 6e-11 rad over 5 s (measured): the
        // error scales with the tolerance, so the 1e-13 reference is good to ~1e-11, a
        // thousandth of what it judges. The bound 1e-9 fails if that ever degrades tenfold.
        let times: Vec<f64> = (1..=10).map(|k| k as f64 * 0.5).collect();
        let loose = reference_from(ArmState::PAPER_INITIAL, 0.0, TAU, Disturbance::PAPER, 1e-12);
        let tight = reference_from(ArmState::PAPER_INITIAL, 0.0, TAU, Disturbance::PAPER, 1e-13);
        let worst = loose(&times)
            .iter()
            .zip(&tight(&times))
            .map(|(a, b)| (a[0] - b[0]).abs().max((a[1] - b[1]).abs()))
            .fold(0.0, f64::max);
        assert!(worst < 1e-9, "{worst:e}");
    }

    #[test]
    fn state_derivative_is_eq_18() {
        // Same formulas evaluated in a different order: agreement to rounding of terms up
        // to ~1e3 (torques over an inertia ~1), so 1e-11 absolute.
        let p = ArmParameters::PAPER;
        let d = Disturbance::PAPER;
        for (i, t) in [0.0, 0.7, 2.0, 4.5].into_iter().enumerate() {
            let x = ArmState {
                q: Vector2::new(0.3 * i as f64 - 1.0, 2.0 - 1.1 * i as f64),
                dq: Vector2::new(1.5 - i as f64, 0.5 * i as f64),
            };
            let tau = Vector2::new(12.0 - 5.0 * i as f64, 3.0 * i as f64);
            let got = state_derivative(&p, &d, t, &x, &tau);
            let want = reference_rhs(&p, &d, &tau, t, &to_y(&x));
            assert_eq!(got.dq, x.dq);
            assert!((got.ddq[0] - want[2]).abs() < 1e-11, "{got:?} {want:?}");
            assert!((got.ddq[1] - want[3]).abs() < 1e-11, "{got:?} {want:?}");
        }
    }

    #[test]
    fn disturbance_is_the_errata_18_sine() {
        let d = Disturbance::PAPER;
        assert_eq!(d.at(0.0), Vector2::zeros());
        // sin(pi/2) = 1 to within an ulp.
        assert!((d.at(std::f64::consts::FRAC_PI_2) - Vector2::new(10.0, 10.0)).norm() < 1e-14);
        assert!((d.at(-1.0) + d.at(1.0)).norm() < 1e-14);
        assert_eq!(Disturbance::NONE.at(123.0), Vector2::zeros());
    }

    #[test]
    fn free_motion_conserves_energy() {
        // Requirement: < 1e-9 relative over 10 s at 10 ms steps. Measured with the 2 ms
        // internal step: ~7e-12 (paper state) to ~1.5e-11: a factor ~65 or more in hand.
        let p = ArmParameters::PAPER;
        let starts = [
            ArmState::PAPER_INITIAL,
            ArmState {
                q: Vector2::new(0.0, 0.0),
                dq: Vector2::new(2.0, -3.0),
            },
            ArmState {
                q: Vector2::new(-1.5, 2.0),
                dq: Vector2::new(0.0, 0.0),
            },
            ArmState {
                q: Vector2::new(2.5, -0.3),
                dq: Vector2::new(-1.0, 4.0),
            },
        ];
        for h in [0.01_f64, 0.001] {
            for start in starts {
                let e0 = total_energy(&p, &start.q, &start.dq);
                // Relative to |E0|: every start is chosen with |E0| of several joules.
                assert!(e0.abs() > 5.0, "{e0}");
                let mut x = start;
                let steps = (10.0 / h).round() as usize;
                for k in 0..steps {
                    x = advance(
                        &p,
                        &Disturbance::NONE,
                        &x,
                        k as f64 * h,
                        h,
                        &Vector2::zeros(),
                    );
                    let drift = ((total_energy(&p, &x.q, &x.dq) - e0) / e0).abs();
                    assert!(
                        drift < 1e-9,
                        "h {h} from {start:?}: drift {drift:e} at step {k}"
                    );
                }
            }
        }
    }

    #[test]
    fn work_of_a_constant_torque_is_its_potential() {
        // With a constant torque and no disturbance, dE/dt = dq . tau, so E - tau . q is
        // conserved exactly by the flow. This torque keeps doing work on link 2, which
        // spins up to ~27 rad/s and ~400 J by 10 s, so the drift is measured against the
        // largest |E| + |tau . q| reached so far (the size of the terms whose difference
        // is the invariant), with the same 1e-9 bound as free motion; measured ~3e-11.
        let p = ArmParameters::PAPER;
        let tau = TAU;
        let mut x = ArmState::PAPER_INITIAL;
        let e0 = total_energy(&p, &x.q, &x.dq);
        let i0 = e0 - tau.dot(&x.q);
        let mut scale = e0.abs() + tau.dot(&x.q).abs();
        for k in 0..1000 {
            x = advance(&p, &Disturbance::NONE, &x, k as f64 * 0.01, 0.01, &tau);
            let (e, w) = (total_energy(&p, &x.q, &x.dq), tau.dot(&x.q));
            scale = scale.max(e.abs() + w.abs());
            let drift = (e - w - i0).abs() / scale;
            assert!(drift < 1e-9, "drift {drift:e} at step {k}");
        }
        // The arm did move a long way, so the invariant is not trivially constant.
        assert!(x.q[1] > 50.0, "{x:?}");
    }

    #[test]
    fn constant_torque_trajectory_matches_the_reference() {
        // Requirement 1e-8 rad over 5 s; measured ~1.4e-12 at 1 ms and ~7e-12 at 10 ms.
        let reference =
            reference_from(ArmState::PAPER_INITIAL, 0.0, TAU, Disturbance::PAPER, 1e-13);
        for h in [0.001, 0.01] {
            let err = max_angle_error(
                &ArmState::PAPER_INITIAL,
                &TAU,
                h,
                5.0,
                MAX_INTERNAL_STEP,
                &reference,
            );
            assert!(err < 1e-8, "h {h}: {err:e}");
        }
    }

    #[test]
    fn holding_the_disturbance_over_a_step_would_be_caught() {
        // The trajectory test is sensitive to how the disturbance enters: applying it
        // sampled at the start of each 10 ms step instead of continuously is off by far
        // more than the 1e-8 tolerance.
        let p = ArmParameters::PAPER;
        let d = Disturbance::PAPER;
        let reference = reference_from(ArmState::PAPER_INITIAL, 0.0, TAU, d, 1e-13);
        let h = 0.01;
        let times: Vec<f64> = (1..=500).map(|k| k as f64 * h).collect();
        let expected = reference(&times);
        let mut x = ArmState::PAPER_INITIAL;
        let mut worst: f64 = 0.0;
        for (k, y) in expected.iter().enumerate() {
            let t = k as f64 * h;
            x = advance(&p, &Disturbance::NONE, &x, t, h, &(TAU + d.at(t)));
            worst = worst.max((x.q[0] - y[0]).abs());
        }
        assert!(worst > 1e-5, "{worst:e}");
    }

    /// The torque of the interpolation tests, a polynomial in time: `TAU + rate t +
    /// curvature t^2 / 2`, strong enough in its variation (tens of N.m over the run) that
    /// holding it over a step is visible.
    fn varying_torque(rate: Vector2<f64>, curvature: Vector2<f64>) -> impl Fn(f64) -> Vector2<f64> {
        move |t: f64| TAU + rate * t + curvature * (0.5 * t * t)
    }

    /// Max angle error over `t_end` of steps of `h` against the continuous reference under
    /// the torque `tau(t) = TAU + rate t + curvature t^2/2`, the plant being given per step
    /// the value and derivatives at the step's start (`interpolate`) or the value only.
    fn varying_torque_error(
        rate: Vector2<f64>,
        curvature: Vector2<f64>,
        h: f64,
        t_end: f64,
        interpolate: bool,
    ) -> f64 {
        let p = ArmParameters::PAPER;
        let d = Disturbance::PAPER;
        let tau = varying_torque(rate, curvature);
        let steps = (t_end / h).round() as usize;
        let times: Vec<f64> = (1..=steps).map(|k| k as f64 * h).collect();
        let f = |t: f64, y: &Y| reference_rhs(&p, &d, &tau(t), t, y);
        let expected = dopri5(f, 0.0, to_y(&ArmState::PAPER_INITIAL), &times, 1e-13);
        let mut x = ArmState::PAPER_INITIAL;
        let mut worst: f64 = 0.0;
        for (k, y) in expected.iter().enumerate() {
            let t = k as f64 * h;
            x = if interpolate {
                let poly = TorquePolynomial {
                    value: tau(t),
                    rate: rate + curvature * t,
                    curvature,
                };
                advance_interpolated(&p, &d, &x, t, h, &poly)
            } else {
                advance(&p, &d, &x, t, h, &tau(t))
            };
            worst = worst.max((x.q[0] - y[0]).abs()).max((x.q[1] - y[1]).abs());
        }
        worst
    }

    #[test]
    fn an_interpolated_torque_is_integrated_exactly() {
        // A ramp (constant derivative) and a parabola, given exactly by their derivatives
        // at each step's start: the plant must follow the continuous reference to the
        // method's accuracy, the same 1e-8 rad over 5 s as a constant torque (measured
        // 5e-13 to 3.7e-10, the largest for the ramp at 10 ms), whereas holding the torque
        // over each step is off by 1e-4 or more (measured 0.5 to 0.6 rad: the arm turns
        // over differently); evaluating the torque at each sub-step's start instead of at
        // each stage's time fails the 1e-8 as well.
        let ramp = (Vector2::new(8.0, -3.0), Vector2::zeros());
        let parabola = (Vector2::new(8.0, -3.0), Vector2::new(-4.0, 1.5));
        for (rate, curvature) in [ramp, parabola] {
            for h in [0.001, 0.01, 0.0123] {
                let err = varying_torque_error(rate, curvature, h, 5.0, true);
                assert!(err < 1e-8, "{rate:?} {curvature:?} h {h}: {err:e}");
            }
            let held = varying_torque_error(rate, curvature, 0.01, 5.0, false);
            assert!(held > 1e-4, "{rate:?} {curvature:?}: held {held:e}");
        }
    }

    #[test]
    fn a_zero_derivative_polynomial_is_the_held_torque_bit_for_bit() {
        let p = ArmParameters::PAPER;
        let d = Disturbance::PAPER;
        let poly = TorquePolynomial {
            value: TAU,
            rate: Vector2::zeros(),
            curvature: Vector2::zeros(),
        };
        let (mut a, mut b) = (ArmState::PAPER_INITIAL, ArmState::PAPER_INITIAL);
        for k in 0..300 {
            let t = k as f64 * 0.0123;
            a = advance(&p, &d, &a, t, 0.0123, &TAU);
            b = advance_interpolated(&p, &d, &b, t, 0.0123, &poly);
        }
        assert_eq!(a.q.map(f64::to_bits), b.q.map(f64::to_bits));
        assert_eq!(a.dq.map(f64::to_bits), b.dq.map(f64::to_bits));
    }

    #[test]
    fn odd_steps_land_exactly_on_t_plus_h() {
        let p = ArmParameters::PAPER;
        let d = Disturbance::PAPER;
        let h = 0.0123; // 6.15 times the bound: 7 equal sub-steps of 1.757 ms.
                        // One step from a time where the disturbance is far from zero.
        let t0 = 1.37;
        let start = ArmState {
            q: Vector2::new(0.2, 0.9),
            dq: Vector2::new(-2.0, 3.0),
        };
        let y = reference_from(start, t0, TAU, d, 1e-13)(&[t0 + h])[0];
        let x = advance(&p, &d, &start, t0, h, &TAU);
        // A single 12 ms step: errors are ~1e-15; stopping one internal step short would
        // be off by |dq| * 0.3 ms ~ 1e-3.
        assert!(
            (x.q[0] - y[0]).abs() < 1e-12 && (x.q[1] - y[1]).abs() < 1e-12,
            "{x:?} {y:?}"
        );
        assert!((x.dq[0] - y[2]).abs() < 1e-10 && (x.dq[1] - y[3]).abs() < 1e-10);
        // And chained over 5 s, against the same 1e-8 as the regular grids.
        let reference = reference_from(ArmState::PAPER_INITIAL, 0.0, TAU, d, 1e-13);
        let err = max_angle_error(
            &ArmState::PAPER_INITIAL,
            &TAU,
            h,
            5.0,
            MAX_INTERNAL_STEP,
            &reference,
        );
        assert!(err < 1e-8, "{err:e}");
    }

    #[test]
    fn sub_step_counts_are_tight() {
        assert_eq!(sub_steps(0.001, MAX_INTERNAL_STEP), 1);
        assert_eq!(sub_steps(0.002, MAX_INTERNAL_STEP), 1);
        assert_eq!(sub_steps(0.01, MAX_INTERNAL_STEP), 5);
        assert_eq!(sub_steps(0.0123, MAX_INTERNAL_STEP), 7);
        assert_eq!(sub_steps(0.0, MAX_INTERNAL_STEP), 0);
        assert_eq!(sub_steps(1e-300, MAX_INTERNAL_STEP), 1);
    }

    #[test]
    fn method_is_sixth_order() {
        // The local error of one step of a sixth-order method is O(dt^7): halving dt
        // divides it by 2^7 = 128 (a fifth-order method would give 64, RK4 32; a wrong
        // coefficient usually drops the order). Measured 136 and 136 at these steps, where
        // higher-order terms still shift it a little: hence the window [100, 160].
        let p = ArmParameters::PAPER;
        let d = Disturbance::PAPER;
        let (t0, x0) = (0.5, ArmState::PAPER_INITIAL);
        let local_error = |dt: f64| {
            let y = reference_from(x0, t0, TAU, d, 1e-14)(&[t0 + dt])[0];
            let x = rk6_step(&p, &d, &x0, t0, dt, |_| TAU);
            (x.q[0] - y[0]).abs().max((x.q[1] - y[1]).abs())
        };
        let errors = [0.08, 0.04, 0.02].map(local_error);
        for pair in errors.windows(2) {
            let ratio = pair[0] / pair[1];
            assert!((100.0..160.0).contains(&ratio), "{errors:?}: ratio {ratio}");
        }
    }

    #[test]
    fn tableau_is_consistent() {
        // Exact in rationals, so only rounding of a few terms of size ~1 (1e-15).
        for s in 0..STAGES {
            let row: f64 = A[s].iter().take(s).sum();
            assert!((row - C[s]).abs() < 1e-15, "row {s}: {row} vs c = {}", C[s]);
        }
        // b A^k 1 = 1/(k+1)! for k = 0..5: the stability function matches exp(z) to z^6.
        let mut v = [1.0; STAGES];
        let mut factorial = 1.0;
        for k in 0..6 {
            factorial *= (k + 1) as f64;
            let bv: f64 = B.iter().zip(&v).map(|(b, v)| b * v).sum();
            assert!((bv - 1.0 / factorial).abs() < 1e-15, "k {k}: {bv}");
            let mut next = [0.0; STAGES];
            for (s, n) in next.iter_mut().enumerate() {
                *n = A[s].iter().zip(&v).take(s).map(|(a, v)| a * v).sum();
            }
            v = next;
        }
    }

    #[test]
    fn degenerate_steps_never_panic() {
        let p = ArmParameters::PAPER;
        let d = Disturbance::PAPER;
        let x = ArmState::PAPER_INITIAL;
        assert_eq!(advance(&p, &d, &x, 0.3, 0.0, &TAU), x);
        for (t, h) in [
            (0.0, -0.01),
            (0.0, f64::NAN),
            (0.0, f64::INFINITY),
            (f64::NAN, 0.01),
        ] {
            let y = advance(&p, &d, &x, t, h, &TAU);
            assert!(
                y.q.iter().chain(y.dq.iter()).all(|v| v.is_nan()),
                "t {t} h {h}: {y:?}"
            );
        }
        // Non-finite state or torque propagates as NaN rather than panicking.
        let bad = ArmState {
            q: Vector2::new(f64::NAN, 0.0),
            dq: Vector2::zeros(),
        };
        assert!(advance(&p, &d, &bad, 0.0, 0.01, &TAU).q[0].is_nan());
        assert!(advance(&p, &d, &x, 0.0, 0.01, &Vector2::new(f64::INFINITY, 0.0)).dq[0].is_nan());
    }

    #[test]
    fn advance_is_deterministic() {
        let p = ArmParameters::PAPER;
        let d = Disturbance::PAPER;
        let run = || {
            let mut x = ArmState::PAPER_INITIAL;
            for k in 0..300 {
                x = advance(&p, &d, &x, k as f64 * 0.0123, 0.0123, &TAU);
            }
            x
        };
        let (a, b) = (run(), run());
        // Bitwise: same inputs, same operations.
        assert_eq!(a.q.map(f64::to_bits), b.q.map(f64::to_bits));
        assert_eq!(a.dq.map(f64::to_bits), b.dq.map(f64::to_bits));
    }

    /// The stages written out with `state_derivative` at every stage, the disturbance
    /// evaluated seven times: what `rk6_step` must equal bit for bit.
    fn rk6_every_stage(
        p: &ArmParameters,
        d: &Disturbance,
        x: &ArmState,
        t: f64,
        dt: f64,
        tau: impl Fn(f64) -> Vector2<f64>,
    ) -> ArmState {
        let zero = StateDerivative {
            dq: Vector2::zeros(),
            ddq: Vector2::zeros(),
        };
        let mut k = [zero; STAGES];
        for s in 0..STAGES {
            let mut stage = *x;
            for (a, kj) in A[s].iter().zip(&k).take(s) {
                stage = displaced(&stage, a * dt, kj);
            }
            k[s] = state_derivative(p, d, t + C[s] * dt, &stage, &tau(C[s] * dt));
        }
        let mut next = *x;
        for (b, ks) in B.iter().zip(&k) {
            next = displaced(&next, b * dt, ks);
        }
        next
    }

    #[test]
    fn the_disturbance_shared_by_stages_at_one_time_changes_no_bit() {
        assert_eq!(FIRST_AT_NODE, [0, 1, 2, 1, 4, 4, 6]);
        let p = ArmParameters::PAPER;
        let d = Disturbance {
            amplitude: Vector2::new(10.0, -7.0),
            frequency: 3.7,
        };
        let poly = TorquePolynomial {
            value: TAU,
            rate: Vector2::new(40.0, -7.0),
            curvature: Vector2::new(50.0, 3.0),
        };
        let (mut x, mut want) = (ArmState::PAPER_INITIAL, ArmState::PAPER_INITIAL);
        for k in 0..2000 {
            let (t, dt) = (k as f64 * 1.7e-3, 1.7e-3);
            x = rk6_step(&p, &d, &x, t, dt, |c| poly.at(c));
            want = rk6_every_stage(&p, &d, &want, t, dt, |c| poly.at(c));
            assert_eq!(x.q.map(f64::to_bits), want.q.map(f64::to_bits), "step {k}");
            assert_eq!(
                x.dq.map(f64::to_bits),
                want.dq.map(f64::to_bits),
                "step {k}"
            );
        }
    }
}
