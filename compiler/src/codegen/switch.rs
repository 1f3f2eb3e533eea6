//! Jump tables. A `match` tested each variant in turn, and `if x == a …
//! else if x == b …` each value: a state machine paid one test per state
//! before its own. Where three or more values are tested and they lie
//! close together, one `Switch` on the value goes straight to its arm
//! through a table of `Jmp`s (`spec/bytecode.md`). The first arm that
//! names a value keeps it, as the tests in order would; the value is read
//! once, which is the same thing, since a test of a name against a
//! constant changes nothing.

use super::fold::fold;
use crate::ast::{BinaryOp, Block, Expr, ExprKind};
use rpl_bytecode::module::Const;
use rpl_bytecode::Type;

/// Fewer values than this stay a chain of tests (which is as short).
const MIN_CASES: usize = 3;

/// The table for `values`, as `Switch`'s `lo` and `n`, if one pays: at
/// least [`MIN_CASES`] distinct values, the lowest fitting 8 bits, the
/// span from lowest to highest at most 255 (n + 1 entries fit `Count`) and
/// at most twice the values plus four entries (a sparse set stays a chain).
pub(super) fn table(values: &[i64]) -> Option<(i8, u8)> {
    let mut distinct = values.to_vec();
    distinct.sort_unstable();
    distinct.dedup();
    let (&lo, &hi) = (distinct.first()?, distinct.last()?);
    let span = hi.checked_sub(lo)?.checked_add(1)?;
    let lo = i8::try_from(lo).ok()?;
    let fits = distinct.len() >= MIN_CASES && span <= 255 && span <= 2 * distinct.len() as i64 + 4;
    fits.then_some((lo, span as u8))
}

/// The arm each of the n + 1 entries goes to: entry k for value lo + k,
/// the last for every other value (`default`; `None` is past them all).
/// `cases` are (value, arm) in source order; the first of a value wins.
pub(super) fn entry_arms(
    lo: i8,
    n: u8,
    cases: &[(i64, usize)],
    default: Option<usize>,
) -> Vec<Option<usize>> {
    let mut out = vec![default; n as usize + 1];
    for &(v, arm) in cases.iter().rev() {
        if let Some(slot) = usize::try_from(v - lo as i64)
            .ok()
            .filter(|&k| k < n as usize)
        {
            out[slot] = Some(arm);
        }
    }
    out
}

/// The name every arm of `if c1 { } else if c2 { } …` compares with a
/// constant (`x == 3`, `Mode::Idle == m`), and each arm's constant, if the
/// chain is one: a name of a type held as an int, the same name in every
/// arm. Only names: reading one has no effect and nothing in a condition of
/// this form can change it, so reading it once is reading it each time.
pub(super) fn chain(arms: &[(Expr, Block)]) -> Option<(&Expr, Vec<i64>)> {
    let mut name: Option<&Expr> = None;
    let mut values = Vec::with_capacity(arms.len());
    for (cond, _) in arms {
        let ExprKind::Binary(BinaryOp::Eq, a, b) = &cond.kind else {
            return None;
        };
        let (x, k) = match (&a.kind, &b.kind) {
            (ExprKind::Name(..), _) => (&**a, &**b),
            (_, ExprKind::Name(..)) => (&**b, &**a),
            _ => return None,
        };
        let (ExprKind::Name(_, r), Some(Const::Int(v))) = (&x.kind, fold(k)) else {
            return None;
        };
        if !matches!(x.ty.get(), Type::Int | Type::Duration | Type::Enum(_)) {
            return None;
        }
        match name {
            Some(first) => match &first.kind {
                ExprKind::Name(_, r0) if r0.get() == r.get() => {}
                _ => return None,
            },
            None => name = Some(x),
        }
        values.push(v);
    }
    Some((name?, values))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_table_needs_three_values_close_together_from_an_8_bit_lowest() {
        assert_eq!(table(&[0, 1, 2]), Some((0, 3)));
        assert_eq!(table(&[2, 0, 1, 1]), Some((0, 3)));
        assert_eq!(table(&[0, 1]), None);
        assert_eq!(table(&[0, 0, 1]), None);
        // 10 entries for 3 values passes twice the values plus four.
        assert_eq!(table(&[0, 1, 9]), Some((0, 10)));
        assert_eq!(table(&[0, 1, 10]), None);
        assert_eq!(table(&[-128, -127, -126]), Some((-128, 3)));
        assert_eq!(table(&[-129, -128, -127]), None);
        assert_eq!(table(&[i64::MIN, 0, i64::MAX]), None);
        let wide: Vec<i64> = (0..256).collect();
        assert_eq!(table(&wide), None);
        let widest: Vec<i64> = (-128..127).collect();
        assert_eq!(table(&widest), Some((-128, 255)));
    }

    #[test]
    fn the_first_arm_of_a_value_keeps_it_and_the_rest_go_to_the_default() {
        let cases = [(1, 0), (3, 1), (1, 2)];
        assert_eq!(
            entry_arms(1, 3, &cases, Some(3)),
            [Some(0), Some(3), Some(1), Some(3)]
        );
        assert_eq!(
            entry_arms(1, 3, &cases, None),
            [Some(0), None, Some(1), None]
        );
    }
}
