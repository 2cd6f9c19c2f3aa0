//! An `f64` as the exact text `format!("{x:?}")` gives, at a fraction of its cost: results
//! files are mostly numbers, and `{:?}` was a third of a whole run's time.
//!
//! `{:?}` writes the shortest digits that read back as the same `f64` (of those, the ones
//! nearest the exact value), as a plain decimal with at least one fractional digit when
//! `1e-4 <= |x| < 1e16` or `x` is zero (`0.001`, `12.0`, `-0.0`), else as `d.ddde-5` /
//! `1e16` (no `+`, no leading zeros in the exponent); `NaN`, `inf`, `-inf`.
//!
//! The digits come from `ryu`, which looks for the same shortest, nearest digits; its text
//! differs from `{:?}` in two ways only, both repaired here:
//!
//! - Layout: ryu writes `1e-5 <= |x| < 1e-4` as `0.0000ddd` where `{:?}` writes `d.ddde-5`
//!   (every other range, the `1e16` threshold and the exponent form agree).
//! - Ties: when the exact value of `x` lies exactly halfway between the two nearest
//!   candidates of the shortest length, ryu takes the even one and `{:?}` (core's
//!   Grisu/Dragon `format_shortest`) the one of larger magnitude. `1 + 2^-17` is exactly
//!   `1.00000762939453125`, both `1.0000076293945312` and `...313` read back as it, and
//!   `{:?}` writes `...313` where ryu writes `...312`; `2^-25` and half the doubles of
//!   `[2^50, 2^51)` (those ending in `.25` or `.75`) are ties too. A tie's exact value ends
//!   in a 5 one digit past its shortest form, so it is `m 2^e` (`m` odd) with `e` in
//!   `-26..=-2` and a short `m`: never below `2^-27` or from `2^52` on, and a fraction of a
//!   percent of all bit patterns. `x` is a tie iff `x = (D + 1/2) 10^k` for ryu's digits
//!   `D` and exponent `k`, tested exactly in integers, and then `D + 1` is what `{:?}`
//!   writes (`D` is even, so no carry).
//!
//! The tests (below, and `master/tests/float_text.rs` over whole results and random
//! doubles) check every case against `{:?}` itself.

/// Appends `x` as `format!("{x:?}")` would write it. Allocates only when `out` must grow.
pub fn push(out: &mut Vec<u8>, x: f64) {
    if !x.is_finite() {
        out.extend_from_slice(if x.is_nan() {
            b"NaN"
        } else if x > 0.0 {
            b"inf"
        } else {
            b"-inf"
        });
        return;
    }
    if x == 0.0 {
        out.extend_from_slice(if x.is_sign_negative() {
            b"-0.0"
        } else {
            b"0.0"
        });
        return;
    }
    // ryu writes straight into `out`: its text stands as it is for almost every value.
    out.reserve(RYU_MAX);
    let at = out.len();
    // SAFETY: `RYU_MAX` bytes are reserved past `at`, as many as ryu writes at most, and
    // `n` of them are initialized by it.
    let n = unsafe {
        let n = ryu::raw::format64(x, out.as_mut_ptr().add(at));
        out.set_len(at + n);
        n
    };
    let sign = usize::from(x.is_sign_negative());
    let tie = may_tie(x);
    if !tie && !out[at + sign..].starts_with(b"0.0000") {
        return;
    }
    let mut buffer = [0u8; RYU_MAX];
    buffer[..n].copy_from_slice(&out[at..]);
    out.truncate(at + sign);
    let body = &buffer[sign..n];
    if tie {
        let mut decimal = Decimal::parse(body);
        decimal.round_ties_away(x);
        decimal.write_debug(out);
    } else if let Some(digits) = body.strip_prefix(b"0.0000") {
        // 1e-5 <= |x| < 1e-4: `{:?}`'s exponent form, digits as they are.
        push_exponential(out, digits, -5);
    }
}

/// The most bytes `ryu::raw::format64` writes.
const RYU_MAX: usize = 24;

/// `5^j` for `j` in `0..=27` (the largest power that fits a `u64`).
const POW5: [u64; 28] = {
    let mut table = [1u64; 28];
    let mut j = 1;
    while j < 28 {
        table[j] = table[j - 1] * 5;
        j += 1;
    }
    table
};

/// Shortest digits have at most 17, so `2D + 1 < 2 * 10^17`.
const TWO_D_PLUS_ONE_BOUND: u128 = 2 * 100_000_000_000_000_000;

/// `|x| = m 2^e` with `m` odd (`x` finite, nonzero).
fn odd_significand(x: f64) -> (u64, i32) {
    let bits = x.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i32;
    let fraction = bits & ((1u64 << 52) - 1);
    let (m, e) = if biased == 0 {
        (fraction, -1074)
    } else {
        (fraction | (1u64 << 52), biased - 1075)
    };
    let zeros = m.trailing_zeros();
    (m >> zeros, e + zeros as i32)
}

/// False when `x` cannot be a tie, from its bits alone (so almost every value skips the
/// exact test). A tie `x = (D + 1/2) 10^k = (2D + 1) 5^k 2^(k-1)` has `m 2^e` with
/// `e = k - 1`; for `k < 0` that is `m 5^(-k) = 2D + 1 < 2 10^17`, which bounds `m`.
fn may_tie(x: f64) -> bool {
    let (m, e) = odd_significand(x);
    if e >= -1 {
        return true;
    }
    let j = (-e - 1) as usize;
    j < POW5.len() && u128::from(m) * u128::from(POW5[j]) < TWO_D_PLUS_ONE_BOUND
}

/// A finite nonzero magnitude as `0.d1 d2 ... dn * 10^point`, `d1` and `dn` nonzero.
struct Decimal {
    digits: [u8; 17],
    len: usize,
    point: i32,
}

impl Decimal {
    /// Reads ryu's text of a finite nonzero magnitude (`12.5`, `0.00012`, `1.5e-7`,
    /// `1e16`, `120.0`).
    fn parse(body: &[u8]) -> Decimal {
        let (mantissa, exponent) = match body.iter().position(|&b| b == b'e') {
            Some(at) => (&body[..at], parse_exponent(&body[at + 1..])),
            None => (body, 0),
        };
        let mut decimal = Decimal {
            digits: [0; 17],
            len: 0,
            point: exponent,
        };
        let mut before_point = true;
        let mut leading = true;
        for &b in mantissa {
            if b == b'.' {
                before_point = false;
                continue;
            }
            if leading && b == b'0' {
                if !before_point {
                    decimal.point -= 1;
                }
                continue;
            }
            leading = false;
            if before_point {
                decimal.point += 1;
            }
            if decimal.len < decimal.digits.len() {
                decimal.digits[decimal.len] = b;
                decimal.len += 1;
            }
        }
        while decimal.len > 1 && decimal.digits[decimal.len - 1] == b'0' {
            decimal.len -= 1;
        }
        decimal
    }

    /// The digits as an integer `D` and the exponent `k` of the last: the value is `D 10^k`.
    fn integer(&self) -> (u64, i32) {
        let d = self.digits[..self.len]
            .iter()
            .fold(0u64, |d, &b| d * 10 + u64::from(b - b'0'));
        (d, self.point - self.len as i32)
    }

    /// Where `|x|` is exactly halfway above these digits, takes the upper neighbour, as
    /// `{:?}` does (see the module documentation).
    fn round_ties_away(&mut self, x: f64) {
        let (d, k) = self.integer();
        let (m, e) = odd_significand(x);
        if e != k - 1 {
            return;
        }
        let two_d_plus_one = 2 * u128::from(d) + 1;
        let tie = if k >= 0 {
            // m = (2D + 1) 5^k.
            (k as usize) < POW5.len()
                && two_d_plus_one
                    .checked_mul(u128::from(POW5[k as usize]))
                    .is_some_and(|p| p == u128::from(m))
        } else {
            // m 5^(-k) = 2D + 1.
            let j = (-k) as usize;
            j < POW5.len() && u128::from(m) * u128::from(POW5[j]) == two_d_plus_one
        };
        if tie {
            // D is even (ryu rounds ties to even), so its last digit is at most 8.
            self.digits[self.len - 1] += 1;
        }
    }

    /// `{:?}`'s layout of these digits (without the sign).
    fn write_debug(&self, out: &mut Vec<u8>) {
        let digits = &self.digits[..self.len];
        let n = self.len as i32;
        let p = self.point;
        if !(-3..=16).contains(&p) {
            push_exponential(out, digits, p - 1);
        } else if p <= 0 {
            out.extend_from_slice(b"0.");
            out.resize(out.len() + (-p) as usize, b'0');
            out.extend_from_slice(digits);
        } else if p < n {
            out.extend_from_slice(&digits[..p as usize]);
            out.push(b'.');
            out.extend_from_slice(&digits[p as usize..]);
        } else {
            out.extend_from_slice(digits);
            out.resize(out.len() + (p - n) as usize, b'0');
            out.extend_from_slice(b".0");
        }
    }
}

fn parse_exponent(text: &[u8]) -> i32 {
    let (negative, digits) = match text.split_first() {
        Some((b'-', rest)) => (true, rest),
        _ => (false, text),
    };
    let value = digits
        .iter()
        .fold(0i32, |v, &b| v * 10 + i32::from(b - b'0'));
    if negative {
        -value
    } else {
        value
    }
}

/// `d1[.d2...]e<exponent>`.
fn push_exponential(out: &mut Vec<u8>, digits: &[u8], exponent: i32) {
    if let Some((first, rest)) = digits.split_first() {
        out.push(*first);
        if !rest.is_empty() {
            out.push(b'.');
            out.extend_from_slice(rest);
        }
    }
    out.push(b'e');
    if exponent < 0 {
        out.push(b'-');
    }
    let mut text = [0u8; 4];
    let mut at = text.len();
    let mut e = exponent.unsigned_abs();
    loop {
        at -= 1;
        text[at] = b'0' + (e % 10) as u8;
        e /= 10;
        if e == 0 {
            break;
        }
    }
    out.extend_from_slice(&text[at..]);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn text(x: f64) -> String {
        let mut out = Vec::new();
        push(&mut out, x);
        String::from_utf8(out).unwrap()
    }

    fn check(x: f64) {
        assert_eq!(text(x), format!("{x:?}"), "bits {:#018x}", x.to_bits());
    }

    #[test]
    fn special_values_and_zeros() {
        for x in [
            0.0,
            -0.0,
            f64::NAN,
            -f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MIN_POSITIVE,
            f64::MAX,
            f64::MIN,
            f64::EPSILON,
            5e-324,
            -5e-324,
            f64::from_bits(0x000f_ffff_ffff_ffff),
            1.0,
            -1.0,
            0.1,
            0.5,
            123.456,
        ] {
            check(x);
        }
        assert_eq!(text(f64::from_bits(0x7ff8_0000_0000_0001)), "NaN");
    }

    #[test]
    fn the_notation_thresholds_are_debugs() {
        for p in -330..=310 {
            let x: f64 = format!("1e{p}").parse().unwrap();
            for y in [x, x.next_up(), x.next_down(), -x, 2.5 * x, 9.5 * x] {
                check(y);
            }
        }
        assert_eq!(text(1e-5), "1e-5");
        assert_eq!(text(1.5e-5), "1.5e-5");
        assert_eq!(text(1e-4), "0.0001");
        assert_eq!(text(1e16), "1e16");
        assert_eq!(text(9999999999999998.0), "9999999999999998.0");
    }

    #[test]
    fn ties_round_away_from_zero_as_debug_does() {
        // Exactly 1.00000762939453125: ryu alone writes ...312.
        assert_eq!(text(1.0 + 2f64.powi(-17)), "1.0000076293945313");
        assert_eq!(
            ryu::Buffer::new().format(1.0 + 2f64.powi(-17)),
            "1.0000076293945312"
        );
        assert_eq!(text(-(1.0 + 2f64.powi(-17))), "-1.0000076293945313");
    }

    #[test]
    fn neighbours_of_two_to_the_53() {
        let mut x = 2f64.powi(53);
        for _ in 0..64 {
            x = x.next_down();
        }
        for _ in 0..128 {
            check(x);
            check(-x);
            x = x.next_up();
        }
    }

    #[test]
    fn exponents_of_every_width() {
        for x in [
            1e-7,
            1.25e-100,
            3e-310,
            1e100,
            1.5e300,
            1e22,
            1e23,
            1.7976931348623157e308,
        ] {
            check(x);
        }
    }
}
