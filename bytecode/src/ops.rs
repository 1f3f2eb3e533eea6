//! The arithmetic of the instruction set, in one place. The interpreter
//! runs these and the compiler's constant folder folds with them, so a
//! folded constant is exactly the value the VM would have computed, and an
//! operation that would fault at run time is not folded.
//!
//! Integers (also durations, times, booleans) are checked `i64`; floats are
//! IEEE-754 binary64, with `fmod` from `libm` so that every platform gives
//! the same bits.

/// Why an operation has no value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ArithFault {
    /// The result does not fit (an `i64`, or a duration's microseconds).
    Overflow,
    /// A division or remainder by zero.
    DivisionByZero,
}

/// `a + b` (`AddI`, `AddImm`).
#[inline(always)]
pub fn add_i(a: i64, b: i64) -> Result<i64, ArithFault> {
    a.checked_add(b).ok_or(ArithFault::Overflow)
}

/// `a - b` (`SubI`).
#[inline(always)]
pub fn sub_i(a: i64, b: i64) -> Result<i64, ArithFault> {
    a.checked_sub(b).ok_or(ArithFault::Overflow)
}

/// `a * b` (`MulI`).
#[inline(always)]
pub fn mul_i(a: i64, b: i64) -> Result<i64, ArithFault> {
    a.checked_mul(b).ok_or(ArithFault::Overflow)
}

/// `a / b`, truncated (`DivI`); `i64::MIN / -1` overflows.
#[inline(always)]
pub fn div_i(a: i64, b: i64) -> Result<i64, ArithFault> {
    if b == 0 {
        return Err(ArithFault::DivisionByZero);
    }
    a.checked_div(b).ok_or(ArithFault::Overflow)
}

/// `a % b`, with the sign of `a` (`RemI`); `i64::MIN % -1` is 0.
#[inline(always)]
pub fn rem_i(a: i64, b: i64) -> Result<i64, ArithFault> {
    if b == 0 {
        return Err(ArithFault::DivisionByZero);
    }
    Ok(a.wrapping_rem(b))
}

/// `-a` (`NegI`).
#[inline(always)]
pub fn neg_i(a: i64) -> Result<i64, ArithFault> {
    a.checked_neg().ok_or(ArithFault::Overflow)
}

/// `fmod(a, b)` (`RemF`): the sign of `a`, as C's `fmod`.
#[inline(always)]
pub fn rem_f(a: f64, b: f64) -> f64 {
    libm::fmod(a, b)
}

/// `sqrt(x)` (`Sqrt`, and the native of that name), from `libm`.
#[inline(always)]
pub fn sqrt(x: f64) -> f64 {
    libm::sqrt(x)
}

/// An int as the nearest float (`IntToFloat`, and the native `float`).
#[inline(always)]
pub fn int_to_float(i: i64) -> f64 {
    i as f64
}

/// A duration times a float, rounded to microseconds (`MulDF`).
#[inline]
pub fn mul_df(d: i64, x: f64) -> Result<i64, ArithFault> {
    crate::value::dur_from_f64(d as f64 * x).ok_or(ArithFault::Overflow)
}

/// A duration over a float, rounded to microseconds (`DivDF`).
#[inline]
pub fn div_df(d: i64, x: f64) -> Result<i64, ArithFault> {
    crate::value::dur_from_f64(d as f64 / x).ok_or(ArithFault::Overflow)
}

/// A duration over a duration, as a float (`DivDD`).
#[inline]
pub fn div_dd(a: i64, b: i64) -> f64 {
    a as f64 / b as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_edges_of_integer_arithmetic() {
        assert_eq!(add_i(i64::MAX, 1), Err(ArithFault::Overflow));
        assert_eq!(sub_i(i64::MIN, 1), Err(ArithFault::Overflow));
        assert_eq!(mul_i(i64::MAX, 2), Err(ArithFault::Overflow));
        assert_eq!(div_i(1, 0), Err(ArithFault::DivisionByZero));
        assert_eq!(div_i(i64::MIN, -1), Err(ArithFault::Overflow));
        assert_eq!(div_i(-7, 2), Ok(-3));
        assert_eq!(rem_i(-7, 2), Ok(-1));
        assert_eq!(rem_i(i64::MIN, -1), Ok(0));
        assert_eq!(rem_i(1, 0), Err(ArithFault::DivisionByZero));
        assert_eq!(neg_i(i64::MIN), Err(ArithFault::Overflow));
    }

    #[test]
    fn durations_with_floats_round_and_refuse_what_does_not_fit() {
        assert_eq!(mul_df(1_000_000, 1.5), Ok(1_500_000));
        assert_eq!(div_df(1_000_000, 3.0), Ok(333_333));
        assert_eq!(mul_df(1, f64::NAN), Err(ArithFault::Overflow));
        assert_eq!(div_df(1, 0.0), Err(ArithFault::Overflow));
        assert_eq!(mul_df(i64::MAX, 2.0), Err(ArithFault::Overflow));
        assert_eq!(div_dd(3, 2), 1.5);
        assert_eq!(rem_f(-7.5, 2.0), -1.5);
    }
}
