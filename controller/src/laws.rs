//! The four control laws, one function each, plus the adaptive law of the estimate.
//!
//! All laws share the computed-torque structure of eq. (29): with the nominal model,
//! `tau = M(q) v + C(q, dq) dq + G(q) - tau_d_hat`, where the commanded acceleration `v`
//! makes the sliding variable obey the reaching law. Substituting into eq. (18) gives, for a
//! perfect model, `ds/dt = (reaching law) + M^-1 (tau_d - tau_d_hat)`.
//!
//! Every nonlinearity acts per joint; `c = diag(c1, c2)`, `d = diag(d1, d2)`, so products
//! with them are elementwise.

use nalgebra::{Matrix2, Vector2};
use plant_fmu::dynamics::{coriolis_matrix, gravity, mass_matrix, solve_spd2, ArmParameters};

use crate::nonlinear::{power_sg, sig_pow, sign, terminal_factor};
use crate::params::{ControllerParameters, Variant};
use crate::trajectory::Reference;

/// The measured joint state `x1 = q`, `x2 = dq` of eq. (18).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement {
    pub q: Vector2<f64>,
    pub dq: Vector2<f64>,
}

/// The torque and what the paper plots beside it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlOutput {
    /// Commanded torque, N.m (after the limit of variant 4).
    pub tau: Vector2<f64>,
    /// Tracking error `e1 = q - qd`, eq. (19).
    pub err: Vector2<f64>,
    /// Its rate `de1 = dq - dqd`, eq. (22).
    pub derr: Vector2<f64>,
    /// Sliding variable of the variant's surface.
    pub s: Vector2<f64>,
    /// The disturbance estimate the torque used (zero for the classic SMC).
    pub tau_d_hat: Vector2<f64>,
    /// Whether the lower limit of variant 4 raised tau1.
    pub limited: bool,
    /// The nominal model's inertia matrix `M(q)` the torque was computed with, which the
    /// estimate's step at the same `q` uses again ([`advance_estimate`]).
    pub mass: Matrix2<f64>,
}

/// The signature all four laws share: `(t, measured state, reference, estimate, parameters)`.
pub type ControlLaw =
    fn(f64, &Measurement, &Reference, &Vector2<f64>, &ControllerParameters) -> ControlOutput;

/// The law of a variant.
pub fn law(variant: Variant) -> ControlLaw {
    match variant {
        Variant::ClassicSmc => classic_smc,
        Variant::BacksteppingLinear => backstepping_linear,
        Variant::BacksteppingTerminal => backstepping_terminal,
        Variant::BacksteppingTerminalLimited => backstepping_terminal_limited,
    }
}

/// `M(q) v + C(q, dq) dq + G(q) - tau_d_hat` with the nominal model, whose `m = M(q)` is
/// given.
fn computed_torque(
    model: &ArmParameters,
    m: &Matrix2<f64>,
    x: &Measurement,
    v: &Vector2<f64>,
    tau_d_hat: &Vector2<f64>,
) -> Vector2<f64> {
    m * v + coriolis_matrix(model, &x.q, &x.dq) * x.dq + gravity(model, &x.q) - tau_d_hat
}

/// Variant 1, classic SMC (Fig. 4; docs/paper-errata.md, E14): linear surface `s = c e1 + de1` and
/// the exponential reaching law with the true sign, `ds/dt = -eps sign(s) - k2 s`:
/// `tau = M [ddqd - c de1 - eps sign(s) - k2 s] + C dq + G`. No estimate: the `tau_d_hat`
/// argument is ignored and reported as zero.
pub fn classic_smc(
    _t: f64,
    x: &Measurement,
    r: &Reference,
    _tau_d_hat: &Vector2<f64>,
    p: &ControllerParameters,
) -> ControlOutput {
    let c = p.surface_gain();
    let e1 = x.q - r.qd;
    let de1 = x.dq - r.dqd;
    let s = c.component_mul(&e1) + de1;
    let v = r.ddqd - c.component_mul(&de1) - s.map(sign) * p.eps - s * p.k2;
    let none = Vector2::zeros();
    let model = p.nominal_model();
    let mass = mass_matrix(&model, &x.q);
    ControlOutput {
        tau: computed_torque(&model, &mass, x, &v, &none),
        err: e1,
        derr: de1,
        s,
        tau_d_hat: none,
        limited: false,
        mass,
    }
}

/// Variant 2, backstepping SMC with linear surface (Fig. 5).
///
/// `e2 = de1 + k1 e1` (eq. 20 as corrected by docs/paper-errata.md, E4, so that eq. 22 holds),
/// `s = c e1 + e2` (24), reaching law (25) with `sg` for `sgn` (26, docs/paper-errata.md, E5):
/// `ds/dt = -eps |s|^a sg(s) - k2 s`. The torque is eq. (29) as corrected by docs/paper-errata.md,
/// E7: `tau = M [-c de1 + ddqd - k1 de1 - eps |s|^a sg(s) - k2 s] + C dq + G - tau_d_hat`.
pub fn backstepping_linear(
    _t: f64,
    x: &Measurement,
    r: &Reference,
    tau_d_hat: &Vector2<f64>,
    p: &ControllerParameters,
) -> ControlOutput {
    let c = p.surface_gain();
    let e1 = x.q - r.qd;
    let de1 = x.dq - r.dqd;
    let e2 = de1 + e1 * p.k1;
    let s = c.component_mul(&e1) + e2;
    let reaching = s.map(|si| p.eps * power_sg(si, p.a)) + s * p.k2;
    let v = -c.component_mul(&de1) + r.ddqd - de1 * p.k1 - reaching;
    let model = p.nominal_model();
    let mass = mass_matrix(&model, &x.q);
    ControlOutput {
        tau: computed_torque(&model, &mass, x, &v, tau_d_hat),
        err: e1,
        derr: de1,
        s,
        tau_d_hat: *tau_d_hat,
        limited: false,
        mass,
    }
}

/// Variant 3, backstepping SMC with the fast terminal surface (41) and the dual power
/// reaching law (40) (Fig. 6).
///
/// `s = c e1 + e2 + d sig(e1)^p`, `p = m/n` (docs/paper-errata.md, E11), exact. Its derivative has
/// the term `d p |e1|^(p-1) de1`, which the torque cancels (docs/paper-errata.md, E12) with the
/// factor clamped to `max(|e1|, delta)^(p-1)` so it stays finite at `e1 = 0`:
/// `tau = M [-c de1 - d p |e1|^(p-1) de1 + ddqd - k1 de1 - (eps1 |s|^a + eps2 |s|^b) sg(s)
/// - k2 s] + C dq + G - tau_d_hat`, `sg` in both power terms (docs/paper-errata.md, E5).
pub fn backstepping_terminal(
    _t: f64,
    x: &Measurement,
    r: &Reference,
    tau_d_hat: &Vector2<f64>,
    p: &ControllerParameters,
) -> ControlOutput {
    let c = p.surface_gain();
    let d = p.terminal_gain();
    let exponent = p.terminal_exponent();
    let e1 = x.q - r.qd;
    let de1 = x.dq - r.dqd;
    let e2 = de1 + e1 * p.k1;
    let s = c.component_mul(&e1) + e2 + d.component_mul(&e1.map(|e| sig_pow(e, exponent)));
    let terminal_rate = d.component_mul(&e1.zip_map(&de1, |e, de| {
        exponent * terminal_factor(e, exponent, p.delta) * de
    }));
    let reaching = s.map(|si| p.eps1 * power_sg(si, p.a) + p.eps2 * power_sg(si, p.b)) + s * p.k2;
    let v = -c.component_mul(&de1) - terminal_rate + r.ddqd - de1 * p.k1 - reaching;
    let model = p.nominal_model();
    let mass = mass_matrix(&model, &x.q);
    ControlOutput {
        tau: computed_torque(&model, &mass, x, &v, tau_d_hat),
        err: e1,
        derr: de1,
        s,
        tau_d_hat: *tau_d_hat,
        limited: false,
        mass,
    }
}

/// Variant 4 (Fig. 7; section IV-D, docs/paper-errata.md, E13, E19): variant 3 with
/// `tau1 := max(tau1, tau1_min)` while `t < limit_duration`. Only the applied torque is
/// limited; `s` and hence the adaptive law are those of variant 3 (no anti-windup).
pub fn backstepping_terminal_limited(
    t: f64,
    x: &Measurement,
    r: &Reference,
    tau_d_hat: &Vector2<f64>,
    p: &ControllerParameters,
) -> ControlOutput {
    let mut out = backstepping_terminal(t, x, r, tau_d_hat, p);
    // Written as a comparison rather than f64::max so that a NaN torque stays NaN.
    if t < p.limit_duration && out.tau[0] < p.tau1_min {
        out.tau[0] = p.tau1_min;
        out.limited = true;
    }
    out
}

/// The adaptive law in continuous time, docs/paper-errata.md, E8:
/// `d tau_d_hat/dt = +lambda M(q)^-1 s` (the paper's eq. 34 with the sign that makes V of eq. 32
/// non-increasing). Zero for the
/// classic SMC, which has no estimate.
pub fn estimate_derivative(
    variant: Variant,
    p: &ControllerParameters,
    q: &Vector2<f64>,
    s: &Vector2<f64>,
) -> Vector2<f64> {
    if !variant.is_backstepping() {
        return Vector2::zeros();
    }
    estimate_rate(p, &mass_matrix(&p.nominal_model(), q), s)
}

/// `lambda M^-1 s` for a backstepping variant, with `m = M(q)` given.
fn estimate_rate(p: &ControllerParameters, m: &Matrix2<f64>, s: &Vector2<f64>) -> Vector2<f64> {
    solve_spd2(m, s) * p.lambda
}

/// One communication step of the estimate by forward Euler, docs/paper-errata.md, E19:
/// `tau_d_hat(t_k + h) = tau_d_hat(t_k) + h lambda M(q(t_k))^-1 s(t_k)`, with `m` the nominal
/// `M(q(t_k))` (the law's, [`ControlOutput::mass`]: its step follows the output at the same
/// `q`, so the matrix is not computed again).
pub fn advance_estimate(
    variant: Variant,
    p: &ControllerParameters,
    tau_d_hat: &Vector2<f64>,
    m: &Matrix2<f64>,
    s: &Vector2<f64>,
    h: f64,
) -> Vector2<f64> {
    let rate = if variant.is_backstepping() {
        estimate_rate(p, m, s)
    } else {
        Vector2::zeros()
    };
    tau_d_hat + rate * h
}

#[cfg(test)]
mod tests {
    use super::*;
    use plant_fmu::dynamics::joint_acceleration;

    fn sample_points() -> Vec<(Measurement, Reference, Vector2<f64>)> {
        let mut out = Vec::new();
        for k in 0..20 {
            let x = k as f64;
            out.push((
                Measurement {
                    q: Vector2::new(0.5 * (0.3 * x).sin(), -0.5 + 0.07 * x),
                    dq: Vector2::new(0.3 - 0.05 * x, 0.5 * (0.2 * x).cos()),
                },
                Reference {
                    qd: Vector2::new(0.01 * x, 0.02 * x * (0.1 * x).cos()),
                    dqd: Vector2::new(0.1 * (0.4 * x).sin(), 0.05),
                    ddqd: Vector2::new(-0.2, 0.03 * x),
                },
                Vector2::new(3.0 - 0.4 * x, 0.2 * x),
            ));
        }
        out
    }

    /// With the nominal model as the plant and the true disturbance equal to the estimate,
    /// the acceleration the torque produces must make ds/dt equal the reaching law. This
    /// checks each torque formula against its surface independently of any simulation:
    /// ds/dt is computed from the chain rule of the surface's own definition.
    #[test]
    fn each_law_imposes_its_reaching_law() {
        // The residual is a cancellation among terms of size |M v| ~ 1e2..1e3 after a 2x2
        // solve: 1e-10 absolute on ds/dt is ~1e4 ulps of those terms, far below any
        // formula error (which would be O(1)).
        let tol = 1e-10;
        let mut checked_terminal = 0;
        for variant in [
            Variant::ClassicSmc,
            Variant::BacksteppingLinear,
            Variant::BacksteppingTerminal,
        ] {
            let p = match variant {
                Variant::ClassicSmc => ControllerParameters::paper_set("fig4"),
                Variant::BacksteppingLinear => ControllerParameters::paper_set("fig5"),
                _ => ControllerParameters::paper_set("fig6"),
            }
            .unwrap();
            let model = p.nominal_model();
            let c = p.surface_gain();
            let d = p.terminal_gain();
            let pe = p.terminal_exponent();
            for (x, r, hat) in sample_points() {
                let out = law(variant)(0.0, &x, &r, &hat, &p);
                // The plant receives tau plus a disturbance equal to the estimate.
                let disturbance = if variant.is_backstepping() {
                    hat
                } else {
                    Vector2::zeros()
                };
                let ddq = joint_acceleration(&model, &x.q, &x.dq, &(out.tau + disturbance));
                let dde1 = ddq - r.ddqd;
                let (e1, de1) = (out.err, out.derr);
                let (ds, law_rate) = match variant {
                    Variant::ClassicSmc => (
                        c.component_mul(&de1) + dde1,
                        -out.s.map(sign) * p.eps - out.s * p.k2,
                    ),
                    Variant::BacksteppingLinear => (
                        c.component_mul(&de1) + dde1 + de1 * p.k1,
                        -out.s.map(|s| p.eps * power_sg(s, p.a)) - out.s * p.k2,
                    ),
                    _ => {
                        // The torque cancels the exact derivative of d sig(e1)^p only where
                        // |e1| > delta; closer to zero the clamp is deliberate.
                        if e1.iter().any(|e| e.abs() <= p.delta) {
                            continue;
                        }
                        checked_terminal += 1;
                        let term = e1.zip_map(&de1, |e, de| pe * e.abs().powf(pe - 1.0) * de);
                        (
                            c.component_mul(&de1) + dde1 + de1 * p.k1 + d.component_mul(&term),
                            -out.s
                                .map(|s| p.eps1 * power_sg(s, p.a) + p.eps2 * power_sg(s, p.b))
                                - out.s * p.k2,
                        )
                    }
                };
                assert!(
                    (ds - law_rate).amax() < tol,
                    "{variant:?}: ds/dt = {ds:?}, law {law_rate:?}"
                );
            }
        }
        assert!(checked_terminal >= 15, "{checked_terminal}");
    }

    #[test]
    fn surfaces_and_errors_follow_their_definitions() {
        let (x, r, hat) = sample_points()[7];
        let p = ControllerParameters::paper_set("fig6").unwrap();
        let out = backstepping_terminal(0.0, &x, &r, &hat, &p);
        assert_eq!(out.err, x.q - r.qd);
        assert_eq!(out.derr, x.dq - r.dqd);
        for i in 0..2 {
            let e = out.err[i];
            let expected = p.surface_gain()[i] * e
                + (out.derr[i] + p.k1 * e)
                + p.terminal_gain()[i] * e.abs().powf(5.0 / 7.0) * e.signum();
            // A few roundings of terms of size ~ 10: 1e-13.
            assert!((out.s[i] - expected).abs() < 1e-13);
        }
        assert_eq!(out.tau_d_hat, hat);
        let classic = classic_smc(0.0, &x, &r, &hat, &p);
        assert_eq!(classic.tau_d_hat, Vector2::zeros());
        assert_eq!(
            classic.s,
            p.surface_gain().component_mul(&out.err) + out.derr
        );
    }

    #[test]
    fn terminal_torque_is_finite_at_zero_error() {
        let p = ControllerParameters::paper_set("fig6").unwrap();
        let r = Reference {
            qd: Vector2::new(0.2, -0.1),
            dqd: Vector2::new(0.0, 0.0),
            ddqd: Vector2::zeros(),
        };
        for e in [0.0, -0.0, 1e-300, -1e-300, 1e-9] {
            let x = Measurement {
                q: r.qd + Vector2::new(e, -e),
                dq: Vector2::new(0.7, -0.4),
            };
            let out = backstepping_terminal(0.0, &x, &r, &Vector2::zeros(), &p);
            assert!(
                out.tau.iter().all(|t| t.is_finite()),
                "e1 = {e}: {:?}",
                out.tau
            );
            assert!(out.s.iter().all(|s| s.is_finite()));
        }
    }

    #[test]
    fn limit_applies_only_to_tau1_before_the_duration() {
        let p = ControllerParameters::paper_set("fig7").unwrap();
        // Far above the reference with a positive rate: variant 3 commands a large negative
        // tau1 (the surface is positive, the reaching law pushes back).
        let x = Measurement {
            q: Vector2::new(1.5, 0.2),
            dq: Vector2::new(2.0, 0.0),
        };
        let r = Reference {
            qd: Vector2::zeros(),
            dqd: Vector2::zeros(),
            ddqd: Vector2::zeros(),
        };
        let hat = Vector2::new(1.0, -2.0);
        let free = backstepping_terminal(0.3, &x, &r, &hat, &p);
        assert!(free.tau[0] < 0.0, "{:?}", free.tau);
        let limited = backstepping_terminal_limited(0.3, &x, &r, &hat, &p);
        assert_eq!(limited.tau[0], p.tau1_min);
        assert!(limited.limited);
        assert_eq!(limited.tau[1], free.tau[1]);
        assert_eq!(limited.s, free.s);
        // At and after the duration the torque is variant 3's.
        for t in [0.5, 0.7] {
            assert_eq!(backstepping_terminal_limited(t, &x, &r, &hat, &p), free);
        }
    }

    #[test]
    fn estimate_step_is_forward_euler_of_lambda_m_inverse_s() {
        let p = ControllerParameters::DEFAULT;
        let q = Vector2::new(0.4, -0.3);
        let s = Vector2::new(0.2, -0.7);
        let hat = Vector2::new(1.0, 2.0);
        let rate = estimate_derivative(Variant::BacksteppingLinear, &p, &q, &s);
        // M rate = lambda s, the defining identity of the adaptive law; |M rate| ~ 60, so
        // 1e-12 is a few ulps.
        let m = mass_matrix(&p.nominal_model(), &q);
        assert!((m * rate - s * p.lambda).amax() < 1e-12);
        let next = advance_estimate(Variant::BacksteppingLinear, &p, &hat, &m, &s, 1e-3);
        assert_eq!(next, hat + rate * 1e-3);
        assert_eq!(
            advance_estimate(Variant::ClassicSmc, &p, &hat, &m, &s, 1e-3),
            hat
        );
        let off = ControllerParameters { lambda: 0.0, ..p };
        assert_eq!(
            advance_estimate(Variant::BacksteppingTerminal, &off, &hat, &m, &s, 1e-3),
            hat
        );
    }
}
