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

/// [`fold`], where `global(g)` is the value of global `g` when it is a
/// constant known here (in a global's initial value, the constants before
/// it).
pub fn fold_in(e: &Expr, global: &dyn Fn(u32) -> Option<Const>) -> Option<Const> {
    let fold = |e: &Expr| fold_in(e, global);
    let ty = e.ty.get();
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
            NameRef::Global(g) => match (global(g)?, ty) {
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

fn binary(op: BinaryOp, ta: Type, tb: Type, a: Const, b: Const) -> Option<Const> {
    use BinaryOp::*;
    use Const::*;
    Some(match (op, a, b) {
        (And, Int(x), Int(y)) => Int((x != 0 && y != 0) as i64),
        (Or, Int(x), Int(y)) => Int((x != 0 || y != 0) as i64),
        (Div, Int(x), Int(y)) if ta == Type::Duration && tb == Type::Duration => {
            Float(ops::div_dd(x, y))
        }
        (Add, Int(x), Int(y)) => Int(ops::add_i(x, y).ok()?),
        (Sub, Int(x), Int(y)) => Int(ops::sub_i(x, y).ok()?),
        (Mul, Int(x), Int(y)) => Int(ops::mul_i(x, y).ok()?),
        (Div, Int(x), Int(y)) => Int(ops::div_i(x, y).ok()?),
        (Rem, Int(x), Int(y)) => Int(ops::rem_i(x, y).ok()?),
        (Add, Float(x), Float(y)) => Float(x + y),
        (Sub, Float(x), Float(y)) => Float(x - y),
        (Mul, Float(x), Float(y)) => Float(x * y),
        (Div, Float(x), Float(y)) => Float(x / y),
        (Rem, Float(x), Float(y)) => Float(ops::rem_f(x, y)),
        // duration × float and duration / float: rounded microseconds.
        (Mul, Int(d), Float(f)) if ta == Type::Duration => Int(ops::mul_df(d, f).ok()?),
        (Mul, Float(f), Int(d)) if tb == Type::Duration => Int(ops::mul_df(d, f).ok()?),
        (Div, Int(d), Float(f)) if ta == Type::Duration => Int(ops::div_df(d, f).ok()?),
        (Add, Str(x), Str(y)) => Str(x + &y),
        (Eq, Int(x), Int(y)) => Int((x == y) as i64),
        (Ne, Int(x), Int(y)) => Int((x != y) as i64),
        (Lt, Int(x), Int(y)) => Int((x < y) as i64),
        (Le, Int(x), Int(y)) => Int((x <= y) as i64),
        (Gt, Int(x), Int(y)) => Int((x > y) as i64),
        (Ge, Int(x), Int(y)) => Int((x >= y) as i64),
        (Eq, Float(x), Float(y)) => Int((x == y) as i64),
        (Ne, Float(x), Float(y)) => Int((x != y) as i64),
        (Lt, Float(x), Float(y)) => Int((x < y) as i64),
        (Le, Float(x), Float(y)) => Int((x <= y) as i64),
        (Gt, Float(x), Float(y)) => Int((x > y) as i64),
        (Ge, Float(x), Float(y)) => Int((x >= y) as i64),
        (Eq, Str(x), Str(y)) => Int((x == y) as i64),
        (Ne, Str(x), Str(y)) => Int((x != y) as i64),
        (Lt, Str(x), Str(y)) => Int((x < y) as i64),
        (Le, Str(x), Str(y)) => Int((x <= y) as i64),
        (Gt, Str(x), Str(y)) => Int((x > y) as i64),
        (Ge, Str(x), Str(y)) => Int((x >= y) as i64),
        (Eq, x @ Agg(..), y @ Agg(..)) => Int((x == y) as i64),
        (Ne, x @ Agg(..), y @ Agg(..)) => Int((x != y) as i64),
        _ => return None,
    })
}
