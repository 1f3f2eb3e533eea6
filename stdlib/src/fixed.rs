//! `fixed(x, n)`: a float with `n` decimals, as Rust's `{:.n}` writes it
//! (exact, round-half-even on the exact binary value, the same on every
//! platform).
//!
//! `x = m · 2^e` exactly, so `x · 10ⁿ = m · 5ⁿ · 2^(e + n)`: an integer
//! `m · 5ⁿ` (under 2^93) shifted. Shifting right leaves a remainder that
//! says exactly how to round, so the digits come from integer maths alone,
//! with one allocation for the text. Rust's general algorithm
//! (`format!`) is used only where the shifted value could pass 127 bits:
//! |x| of 2^(86−n) or more, at least 5·10^20. It tries a fast path and
//! falls back to big numbers whenever it cannot prove its rounding, which
//! is often for `{:.3}` of everyday values (BENCHMARKS.md, the `format2`
//! and `log3` rows).
#[allow(unused_imports)]
use crate::prelude::*;

/// `x` with `n` decimals (`n` at most 17).
pub fn fixed(x: f64, n: u32) -> String {
    exact(x, n).unwrap_or_else(|| format!("{x:.0$}", n as usize))
}

/// The text of `x` with `n` decimals, rounded to nearest with ties to
/// even on the exact value, when `x · 10ⁿ` rounded fits 127 bits;
/// otherwise `None` (and infinities and NaN).
fn exact(x: f64, n: u32) -> Option<String> {
    if !x.is_finite() || n > 17 {
        return None;
    }
    let bits = x.to_bits();
    let negative = bits >> 63 != 0;
    let biased = ((bits >> 52) & 0x7ff) as i32;
    let fraction = bits & ((1 << 52) - 1);
    // x = m · 2^e exactly.
    let (m, e) = if biased == 0 {
        (fraction, -1074)
    } else {
        (fraction | (1 << 52), biased - 1075)
    };
    // m < 2^53 and 5^17 < 2^40: the product fits 93 bits.
    let scaled = u128::from(m) * 5u128.pow(n);
    let shift = e + n as i32;
    let whole = if shift >= 0 {
        // Fits while the top bit stays below 127.
        if shift > 33 {
            return None;
        }
        scaled << shift
    } else {
        // Round to nearest, ties to even, on the bits shifted out.
        let drop = shift.unsigned_abs();
        if drop >= 128 {
            // Under 2^93 / 2^128: less than half of the last decimal.
            0
        } else {
            let q = scaled >> drop;
            let rem = scaled - (q << drop);
            let half = 1u128 << (drop - 1);
            if rem > half || (rem == half && q & 1 == 1) {
                q + 1
            } else {
                q
            }
        }
    };
    Some(text(negative, whole, n as usize))
}

/// `-`, the digits of `whole` with a point put `n` from the end, and
/// zeros in front so that there is one before the point.
fn text(negative: bool, whole: u128, n: usize) -> String {
    // u128::MAX has 39 digits.
    let mut buf = [0u8; 40];
    let mut at = buf.len();
    let mut v = whole;
    // Past u64, the u128 division (a library call) per digit; below it,
    // the machine's own.
    while v > u128::from(u64::MAX) {
        at -= 1;
        buf[at] = b'0' + (v % 10) as u8;
        v /= 10;
    }
    let mut w = v as u64;
    loop {
        at -= 1;
        buf[at] = b'0' + (w % 10) as u8;
        w /= 10;
        if w == 0 {
            break;
        }
    }
    let digits = &buf[at..];
    let zeros = (n + 1).saturating_sub(digits.len());
    let mut out = String::with_capacity(usize::from(negative) + zeros + digits.len() + 1);
    if negative {
        out.push('-');
    }
    let padded = core::iter::repeat_n(b'0', zeros).chain(digits.iter().copied());
    let int_len = zeros + digits.len() - n;
    for (i, d) in padded.enumerate() {
        if i == int_len {
            out.push('.');
        }
        out.push(char::from(d));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rust(x: f64, n: u32) -> String {
        format!("{x:.0$}", n as usize)
    }

    #[test]
    fn exact_values_take_the_fast_path_and_match_rust() {
        let cases = [
            0.0,
            -0.0,
            0.25,
            -0.25,
            12.25,
            1.5,
            3.0,
            -7.0,
            1e15,
            123456789.125,
            0.0625,
            9007199254740992.0,
            1e30,
            -1e22,
            0.5,
            0.125,
        ];
        for x in cases {
            for n in 0..=17 {
                let fast = exact(x, n);
                if let Some(t) = &fast {
                    assert_eq!(t, &rust(x, n), "{x} with {n}");
                }
            }
            assert!(exact(x, 17).is_some() || x.abs() > 1e20, "{x}");
        }
        assert_eq!(exact(12.25, 2).as_deref(), Some("12.25"));
        assert_eq!(exact(-0.0, 2).as_deref(), Some("-0.00"));
        assert_eq!(exact(0.0625, 4).as_deref(), Some("0.0625"));
        assert_eq!(exact(0.0625, 2).as_deref(), Some("0.06"));
        assert_eq!(exact(3.0, 0).as_deref(), Some("3"));
    }

    #[test]
    fn values_that_need_rounding_are_rounded_to_nearest_ties_to_even() {
        // 0.125 is exact: a tie, to the even 0.12; 0.375 to 0.38.
        assert_eq!(exact(0.125, 2).as_deref(), Some("0.12"));
        assert_eq!(exact(0.375, 2).as_deref(), Some("0.38"));
        assert_eq!(exact(2.5, 0).as_deref(), Some("2"));
        assert_eq!(exact(3.5, 0).as_deref(), Some("4"));
        // 0.1 is a little above 1/10, 0.3 a little below 3/10.
        assert_eq!(exact(0.1, 20), None);
        assert_eq!(exact(0.1, 17).as_deref(), Some("0.10000000000000001"));
        assert_eq!(exact(0.3, 17).as_deref(), Some("0.29999999999999999"));
        assert_eq!(exact(1.005, 2).as_deref(), Some("1.00"));
        // Far below the last decimal: zero, with the sign kept.
        assert_eq!(exact(f64::MIN_POSITIVE, 5).as_deref(), Some("0.00000"));
        assert_eq!(exact(-1e-300, 3).as_deref(), Some("-0.000"));
        assert_eq!(exact(f64::NAN, 2), None);
        assert_eq!(exact(f64::INFINITY, 2), None);
        assert_eq!(exact(1e300, 2), None);
        // The edge: below 2^(86 - n) on the fast path, from it on not.
        for n in [0, 3, 17] {
            let edge = f64::powi(2.0, 86 - n as i32);
            assert_eq!(
                exact(edge / 2.0, n).as_deref(),
                Some(rust(edge / 2.0, n).as_str())
            );
            assert_eq!(exact(edge, n), None);
            assert_eq!(fixed(edge, n), rust(edge, n));
        }
        assert_eq!(fixed(1e300, 2), rust(1e300, 2));
        assert_eq!(fixed(f64::NEG_INFINITY, 1), "-inf");
    }

    #[test]
    fn everyday_values_and_ties_read_as_rust_writes_them() {
        // What robot code formats: readings and their multiples, and
        // values a hair either side of a decimal tie.
        for i in -3_000i64..3_000 {
            let x = i as f64 * 0.001;
            for n in [0, 1, 2, 3, 4, 6, 9, 17] {
                assert_eq!(
                    exact(x, n).as_deref(),
                    Some(rust(x, n).as_str()),
                    "{x:?} {n}"
                );
                assert_eq!(
                    exact(x * 2.0 + 0.5, n).as_deref(),
                    Some(rust(x * 2.0 + 0.5, n).as_str())
                );
            }
            let tie = (i as f64 + 0.5) / 8.0;
            for y in [
                tie,
                f64::from_bits(tie.to_bits() + 1),
                f64::from_bits(tie.to_bits() - 1),
            ] {
                for n in 0..=17 {
                    assert_eq!(fixed(y, n), rust(y, n), "{y:?} {n}");
                }
            }
        }
    }

    #[test]
    fn every_float_reads_as_rust_writes_it() {
        // A fixed walk over the bit patterns (SplitMix64) and over exact
        // quarters, every precision: the fast path, when it answers, says
        // what Rust says.
        let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = || {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        let mut fast = 0;
        for i in 0..20_000u64 {
            let r = next();
            let x = if i % 2 == 0 {
                f64::from_bits(r)
            } else {
                (r % 4_000_000) as f64 * 0.25 - 500_000.0
            };
            let n = (r >> 59) as u32 % 18;
            assert_eq!(fixed(x, n), rust(x, n), "{x:?} with {n}");
            fast += exact(x, n).is_some() as u32;
        }
        // Every quarter, and the random bit patterns of moderate size.
        assert!(fast > 14_000, "{fast} on the fast path");
    }
}
