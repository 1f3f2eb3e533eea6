//! `fixed(x, n)`: a float with `n` decimals, as Rust's `{:.n}` writes it
//! (exact, round-half-even on the exact binary value, the same on every
//! platform).
//!
//! Where `x · 10ⁿ` is a whole number the text is that number's digits with
//! a point put in: no rounding happens, and that is the case where Rust's
//! general algorithm is slowest (its fast path cannot prove that the
//! digits it cut are zero and falls back to big-number arithmetic). Found
//! on the bits with integer maths only; anything else goes to Rust.
#[allow(unused_imports)]
use crate::prelude::*;

/// `x` with `n` decimals (`n` at most 17).
pub fn fixed(x: f64, n: u32) -> String {
    exact(x, n).unwrap_or_else(|| format!("{x:.0$}", n as usize))
}

/// The text of `x` with `n` decimals when `x · 10ⁿ` is a whole number
/// that fits 127 bits; otherwise `None`.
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
    // x · 10ⁿ = m · 5ⁿ · 2^(e + n); m < 2^53 and 5^17 < 2^40.
    let scaled = u128::from(m) * 5u128.pow(n);
    let shift = e + n as i32;
    let whole = if shift >= 0 {
        // Fits while the top bit stays below 127.
        if shift > 33 {
            return None;
        }
        scaled << shift
    } else {
        let drop = shift.unsigned_abs();
        if m != 0 && (drop >= 128 || scaled.trailing_zeros() < drop) {
            return None;
        }
        scaled.checked_shr(drop).unwrap_or(0)
    };
    let digits = whole.to_string();
    let n = n as usize;
    let mut out = String::with_capacity(digits.len() + n + 3);
    if negative {
        out.push('-');
    }
    if digits.len() <= n {
        out.push('0');
        if n > 0 {
            out.push('.');
            out.extend(core::iter::repeat_n('0', n - digits.len()));
            out.push_str(&digits);
        }
    } else {
        let (int, frac) = digits.split_at(digits.len() - n);
        out.push_str(int);
        if n > 0 {
            out.push('.');
            out.push_str(frac);
        }
    }
    Some(out)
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
        assert_eq!(exact(0.0625, 2), None);
        assert_eq!(exact(3.0, 0).as_deref(), Some("3"));
    }

    #[test]
    fn values_that_need_rounding_go_to_rust() {
        assert_eq!(exact(0.1, 2), None);
        assert_eq!(exact(0.125, 2), None);
        assert_eq!(exact(f64::MIN_POSITIVE, 5), None);
        assert_eq!(exact(f64::NAN, 2), None);
        assert_eq!(exact(f64::INFINITY, 2), None);
        assert_eq!(fixed(0.125, 2), "0.12");
        assert_eq!(fixed(f64::NEG_INFINITY, 1), "-inf");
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
        assert!(fast > 9_000, "{fast} on the fast path");
    }
}
