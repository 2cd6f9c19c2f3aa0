//! The scalar nonlinearities of the control laws, applied per joint.
//!
//! Each odd function is built as `copysign(g(|x|), x)` with `g >= 0`, so `f(-x) = -f(x)` holds
//! bit for bit (also for x = 0, where `g(0) = 0`), independent of how the math library
//! treats negative arguments.

use std::f64::consts::FRAC_2_PI;

fn odd(x: f64, g: impl Fn(f64) -> f64) -> f64 {
    g(x.abs()).copysign(x)
}

/// The true sign with `sign(0) = 0` (docs/paper-errata.md, E14); `f64::signum` would give
/// `signum(0) = 1`. NaN stays NaN.
pub fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        // 0, -0 or NaN.
        x * 0.0
    }
}

/// The smooth switching function of eq. (26), `sg(s) = (2/pi) atan(s)` (docs/paper-errata.md, E5).
pub fn sg(s: f64) -> f64 {
    odd(s, |x| FRAC_2_PI * x.atan())
}

/// `|s|^a sg(s)`, the power term of the reaching laws (25) and (40).
///
/// For `a > 1` the power overflows for `|s| > f64::MAX^(1/a)` (about 1e257 at a = 1.2); it
/// saturates at `f64::MAX` there so the term stays finite. The torque built from it may still
/// overflow; the sampled controller reports a non-finite torque as an error.
pub fn power_sg(s: f64, a: f64) -> f64 {
    odd(s, |x| (x.powf(a) * FRAC_2_PI * x.atan()).min(f64::MAX))
}

/// The real odd power `sig(e)^p = |e|^p sign(e)` of the terminal surface (41), which is
/// `e^(m/n)` for odd m, n (docs/paper-errata.md, E11).
pub fn sig_pow(e: f64, p: f64) -> f64 {
    odd(e, |x| x.powf(p).min(f64::MAX))
}

/// The factor `|e|^(p-1)` of the terminal torque (docs/paper-errata.md, E12), evaluated as
/// `max(|e|, delta)^(p-1)`: for `p < 1` the exact factor is infinite at `e = 0`, the clamp
/// bounds it by `delta^(p-1)`. Even in `e`. With `delta > 0` and `p < 1` the result lies in
/// `(0, delta^(p-1)]`.
pub fn terminal_factor(e: f64, p: f64, delta: f64) -> f64 {
    e.abs().max(delta).powf(p - 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    const PROBES: [f64; 11] = [
        0.0,
        1e-300,
        1e-12,
        1e-3,
        0.5,
        1.0,
        2.0,
        1e3,
        1e100,
        1e300,
        f64::MAX,
    ];

    #[test]
    fn sign_has_sign_of_zero_equal_zero() {
        assert_eq!(sign(0.0), 0.0);
        assert_eq!(sign(-0.0), 0.0);
        assert_eq!(sign(1e-300), 1.0);
        assert_eq!(sign(-1e-300), -1.0);
        assert!(sign(f64::NAN).is_nan());
    }

    #[test]
    fn odd_terms_are_finite_and_exactly_odd() {
        // Exponents of the paper: a = 1.2, b = 0.8, p = 5/7.
        let p = 5.0 / 7.0;
        type Term = (&'static str, Box<dyn Fn(f64) -> f64>);
        let fs: [Term; 4] = [
            ("sg", Box::new(sg)),
            ("power a", Box::new(|s| power_sg(s, 1.2))),
            ("power b", Box::new(|s| power_sg(s, 0.8))),
            ("sig^p", Box::new(move |e| sig_pow(e, p))),
        ];
        for (name, f) in &fs {
            for x in PROBES {
                let (plus, minus) = (f(x), f(-x));
                assert!(plus.is_finite() && minus.is_finite(), "{name}({x})");
                // Exact oddness: the construction copies the sign onto one magnitude.
                assert_eq!(minus, -plus, "{name}({x})");
                // Same sign as the argument, zero only at zero (or by underflow).
                assert!(plus >= 0.0, "{name}({x}) = {plus}");
            }
            assert_eq!(f(0.0), 0.0, "{name}(0)");
        }
    }

    #[test]
    fn analytic_values() {
        // atan(1) = pi/4, so sg(1) = 1/2 up to one rounding of each of atan and the product.
        assert!((sg(1.0) - 0.5).abs() <= 2.0 * f64::EPSILON);
        // sg saturates at 1: 1 - (2/pi) atan(1e300) = (2/pi)/1e300, below half an ulp of 1.
        assert_eq!(sg(1e300), 1.0);
        // sg(s) ~ (2/pi) s for small s: the cubic correction s^3/3 vanishes at 1e-300.
        assert_eq!(sg(1e-300), FRAC_2_PI * 1e-300);
        // 2^1.2 * sg(2), compared with the same formula written out: a few ulps.
        let expected = 2f64.powf(1.2) * FRAC_2_PI * 2f64.atan();
        assert!((power_sg(2.0, 1.2) - expected).abs() <= 4.0 * f64::EPSILON * expected);
        // (1e300)^1.2 overflows and saturates.
        assert_eq!(power_sg(1e300, 1.2), f64::MAX);
        // sig(-8)^(1/3) = -2, the real cube root: powf(1/3) rounds, so a few ulps.
        assert!((sig_pow(-8.0, 1.0 / 3.0) + 2.0).abs() < 1e-15);
    }

    #[test]
    fn terminal_factor_is_finite_even_and_clamped() {
        let (p, delta): (f64, f64) = (5.0 / 7.0, 1e-3);
        let cap = delta.powf(p - 1.0); // (1e-3)^(-2/7) = 10^(6/7) ~ 7.197
        assert!((cap - 10f64.powf(6.0 / 7.0)).abs() < 1e-13);
        for x in PROBES {
            let (plus, minus) = (terminal_factor(x, p, delta), terminal_factor(-x, p, delta));
            assert!(plus.is_finite() && plus > 0.0, "{x}: {plus}");
            assert_eq!(plus, minus, "even at {x}");
            assert!(plus <= cap, "{x}: {plus} above the cap {cap}");
        }
        // Below delta the factor is the cap; above, the exact power.
        assert_eq!(terminal_factor(0.0, p, delta), cap);
        assert_eq!(terminal_factor(5e-4, p, delta), cap);
        assert_eq!(terminal_factor(0.5, p, delta), 0.5f64.powf(p - 1.0));
    }
}
