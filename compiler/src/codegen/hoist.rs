//! Loop-invariant constants. A literal that is no immediate (a float, a
//! string, an int past 16 bits) costs a `LoadK` each time the expression
//! that reads it runs: in a loop, every pass. The outermost loop of a body
//! loads each constant that an operand in it reads into a register of its
//! own before the loop starts; nothing writes that register, and the
//! operands read it where they would have loaded the constant
//! (`FnGen::expr_reg`). A loop that never runs pays one `LoadK` per
//! constant; bounds and fuel count the code as emitted, as always.
//!
//! A loop that waits (`wait`, `wait until`, an async call) is left alone:
//! it makes a pass a tick at most, where a `LoadK` is noise, and its
//! registers would be held through every wait for nothing.

use super::fold::fold;
use super::ConstKey;
use crate::ast::{AssignOp, BinaryOp, Block, CallTarget, Expr, ExprKind, Part, Stmt, StmtKind};
use rpl_bytecode::module::Const;

/// The most constants one loop keeps in registers: each is a register for
/// the loop's whole run.
pub(super) const MAX_HOISTED: usize = 8;

/// A constant the pool holds and an operand can read from a register:
/// ints past the 16 bits of `LoadI`, floats and strings (not records or
/// lists, which an operand never is).
pub(super) fn hoistable(c: &Const) -> bool {
    match c {
        Const::Int(i) => i16::try_from(*i).is_err(),
        Const::Float(_) | Const::Str(_) => true,
        Const::Agg(..) => false,
    }
}

/// The constants that the operands of loop `s` read, in first-use order,
/// at most [`MAX_HOISTED`]: the operands of binary operators and of
/// compound assignments (`x += 0.5`), whose lowering reads a register.
/// None if the loop waits (`is_async` tells which externs block).
/// Constants are one register's as they are one pool entry's
/// ([`ConstKey`]).
pub(super) fn loop_constants(s: &Stmt, is_async: &dyn Fn(u32) -> bool) -> Vec<(ConstKey, Const)> {
    let mut walk = Walk {
        out: Vec::new(),
        waits: false,
        is_async,
    };
    match &s.kind {
        StmtKind::While { cond, body } => {
            walk.expr(cond);
            walk.block(body);
        }
        StmtKind::Loop(body) | StmtKind::For { body, .. } | StmtKind::ForEach { body, .. } => {
            walk.block(body)
        }
        _ => {}
    }
    if walk.waits {
        return Vec::new();
    }
    walk.out
}

struct Walk<'a> {
    out: Vec<(ConstKey, Const)>,
    waits: bool,
    is_async: &'a dyn Fn(u32) -> bool,
}

impl Walk<'_> {
    fn block(&mut self, b: &Block) {
        for s in &b.stmts {
            self.stmt(s);
        }
    }

    fn stmt(&mut self, s: &Stmt) {
        match &s.kind {
            StmtKind::Wait(_) | StmtKind::WaitUntil(..) => self.waits = true,
            StmtKind::Assign { op, value, .. } if *op != AssignOp::Set => self.operand(value),
            _ => {}
        }
        s.for_each_part(&mut |p| match p {
            Part::Expr(e) => self.expr(e),
            Part::Block(b) => self.block(b),
        });
    }

    fn expr(&mut self, e: &Expr) {
        // A constant expression is loaded whole, where its parent reads it.
        if fold(e).is_some() {
            return;
        }
        match &e.kind {
            ExprKind::Within { .. } => self.waits = true,
            ExprKind::Call(_, _, t) => {
                if let CallTarget::Extern(x) = t.get() {
                    self.waits |= (self.is_async)(x.0);
                }
            }
            _ => {}
        }
        // Children first, so that the constants come in source order (the
        // left operand of `a + b + c` is `a + b`).
        e.for_each_child(&mut |c| self.expr(c));
        if let ExprKind::Binary(op, a, b) = &e.kind {
            if !matches!(op, BinaryOp::And | BinaryOp::Or) {
                self.operand(a);
                self.operand(b);
            }
        }
    }

    fn operand(&mut self, e: &Expr) {
        let Some(c) = fold(e) else { return };
        let k = ConstKey::of(&c);
        if hoistable(&c) && self.out.len() < MAX_HOISTED && !self.out.iter().any(|o| o.0 == k) {
            self.out.push((k, c));
        }
    }
}
