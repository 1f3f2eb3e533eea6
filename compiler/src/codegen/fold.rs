//! Constant folding: the value of an expression made only of literals and
//! operators, computed exactly as the VM would (checked integers, IEEE
//! floats). An operation that would fault at run time is not folded.

use crate::ast::*;
use rpl_bytecode::module::Const;
use rpl_bytecode::ops;
use rpl_bytecode::Type;

/// The constant value of `e`, if it has one. `e` must be type-checked.
pub fn fold(e: &Expr) -> Option<Const> {
    fold_in(e, &|_| None)
}

/// The most values one folded constant may hold (each record, list and
/// scalar in it counts one). A constant is stored whole in the module, not
/// shared as values are at run time, so 25 record types each holding two
/// of the last would fold to 2^25 values from 1.7 KB of source.
pub const MAX_CONST_VALUES: u64 = 1 << 20;

/// [`fold`], where `global(g)` is the value of global `g` when it is a
/// constant known here (in a global's initial value, the constants before
/// it).
pub fn fold_in(e: &Expr, global: &dyn Fn(u32) -> Option<Const>) -> Option<Const> {
    fold_within(e, global, &|_| 0, &core::cell::Cell::new(u64::MAX))
}

/// The values `c` holds: itself, and its items', recursively.
pub fn values_of(c: &Const) -> u64 {
    match c {
        Const::Agg(_, items) => items
            .iter()
            .fold(1u64, |n, x| n.saturating_add(values_of(x))),
        _ => 1,
    }
}

/// [`fold_in`] within `budget` values: each value made costs one, and a
/// global's constant its `size(g)` before it is copied in. `None` with the
/// budget spent when it would pass it.
pub fn fold_within(
    e: &Expr,
    global: &dyn Fn(u32) -> Option<Const>,
    size: &dyn Fn(u32) -> u64,
    budget: &core::cell::Cell<u64>,
) -> Option<Const> {
    let fold = |e: &Expr| fold_within(e, global, size, budget);
    let ty = e.ty.get();
    spend(budget, 1)?;
    Some(match &e.kind {
        ExprKind::Int(i) if ty == Type::Float => Const::Float(*i as f64),
        ExprKind::Int(i) => Const::Int(*i),
        ExprKind::Float(x) => Const::Float(*x),
        ExprKind::Bool(b) => Const::Int(*b as i64),
        ExprKind::Str(s) => Const::Str(s.clone()),
        ExprKind::Duration(us) | ExprKind::TimeOfDay(us) => Const::Int(*us),
        ExprKind::Unary(UnaryOp::Neg, a) => match fold(a)? {
            Const::Int(i) => Const::Int(ops::neg_i(i).ok()?),
            Const::Float(x) => Const::Float(-x),
            Const::Str(_) | Const::Agg(..) => return None,
        },
        ExprKind::Variant(_, _, v) => Const::Int(v.get().into()),
        ExprKind::Record(_, fields) => {
            let mut items: Vec<Option<Const>> = vec![None; fields.len()];
            for f in fields {
                *items.get_mut(f.index.get() as usize)? = Some(fold(&f.value)?);
            }
            Const::Agg(ty.def()?, items.into_iter().collect::<Option<_>>()?)
        }
        ExprKind::List(items) => {
            Const::Agg(ty.def()?, items.iter().map(fold).collect::<Option<_>>()?)
        }
        ExprKind::EmptyMap => Const::Agg(ty.def()?, Vec::new()),
        ExprKind::Field(base, _, i) => match fold(base)? {
            Const::Agg(_, items) => items.get(i.get() as usize)?.clone(),
            _ => return None,
        },
        ExprKind::Unary(UnaryOp::Not, a) => match fold(a)? {
            Const::Int(i) => Const::Int(1 - i),
            _ => return None,
        },
        ExprKind::Binary(op, a, b) => binary(*op, a.ty.get(), b.ty.get(), fold(a)?, fold(b)?)?,
        ExprKind::Name(_, r) => match r.get() {
            NameRef::Builtin(c) => Const::Float(rpl_stdlib::CONSTANTS.get(c as usize)?.1),
            NameRef::Global(g) => match (
                {
                    spend(budget, size(g.0))?;
                    global(g.0)?
                },
                ty,
            ) {
                (Const::Int(i), Type::Float) => Const::Float(i as f64),
                (c, _) => c,
            },
            _ => return None,
        },
        ExprKind::Call(..)
        | ExprKind::Index(..)
        | ExprKind::Method(..)
        | ExprKind::Within { .. }
        | ExprKind::Error => return None,
    })
}

/// Takes `n` from `budget`; when it has not that many, empties it (so that
/// the caller can tell a constant too large from one that faults).
fn spend(budget: &core::cell::Cell<u64>, n: u64) -> Option<()> {
    match budget.get().checked_sub(n) {
        Some(left) => {
            budget.set(left);
            Some(())
        }
        None => {
            budget.set(0);
            None
        }
    }
}

/// `a op b` on constants: the instruction the operator table picks,
/// evaluated as the VM would.
fn binary(op: BinaryOp, ta: Type, tb: Type, a: Const, b: Const) -> Option<Const> {
    let row = crate::sema::operators::binary(op, ta, tb)?;
    let (a, b) = if row.swap { (b, a) } else { (a, b) };
    row.code.eval(a, b)
}
