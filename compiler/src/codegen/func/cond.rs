//! Conditions as jumps: `&&`, `||`, `!` and comparisons branch directly
//! instead of making a `bool`.

use super::super::fold::fold;
#[allow(unused_imports)]
use super::*;
use crate::span::Span;
use rpl_bytecode::module::Const;
use rpl_bytecode::Type;

impl<'m, 'a> FnGen<'m, 'a> {
    /// Tests `cond` and jumps when it is `when`: returns the jumps to
    /// patch to where control then goes; otherwise control falls through.
    /// `&&`, `||` and `!` become jumps (short-circuit, the operands tested
    /// in order, as their values would be computed), so that each
    /// comparison at the leaves is a compare and a jump that `fuse.rs`
    /// makes one instruction where it knows the form. A constant
    /// condition is one `Jmp` or nothing.
    pub(super) fn cond_jumps(&mut self, cond: &Expr, when: bool) -> Vec<usize> {
        if let Some(Const::Int(v)) = fold(cond) {
            if (v != 0) == when {
                return vec![self.emit(Instr::Jmp { off: Jump(0) })];
            }
            return Vec::new();
        }
        match &cond.kind {
            ExprKind::Unary(UnaryOp::Not, a) => return self.cond_jumps(a, !when),
            ExprKind::Binary(op @ (BinaryOp::And | BinaryOp::Or), a, b) => {
                // `a && b` is false if `a` is; `a || b` is true if `a` is.
                let decisive = *op == BinaryOp::Or;
                if when == decisive {
                    let mut jumps = self.cond_jumps(a, when);
                    jumps.extend(self.cond_jumps(b, when));
                    return jumps;
                }
                let past = self.cond_jumps(a, decisive);
                let jumps = self.cond_jumps(b, when);
                for p in past {
                    self.patch_here(p);
                }
                return jumps;
            }
            _ => {}
        }
        let mark = self.top;
        let r = self.expr_reg(cond);
        self.release_to(mark);
        // A compare into a temporary, then this jump: to fuse, if the
        // compare is one of the forms `fuse.rs` knows.
        let j = self.emit(if when {
            Instr::JmpIf {
                cond: Reg(r),
                off: Jump(0),
            }
        } else {
            Instr::JmpIfNot {
                cond: Reg(r),
                off: Jump(0),
            }
        });
        self.fusable.push((j, mark));
        vec![j]
    }

    /// Jumps back to `target` when `cond` holds; uses the fused `JmpLtI`
    /// for an integer `<` when the loop is short enough.
    pub(super) fn cond_jump_true(&mut self, cond: &Expr, target: usize) {
        if let ExprKind::Binary(op @ (BinaryOp::Lt | BinaryOp::Gt), a, b) = &cond.kind {
            if matches!(a.ty.get(), Type::Int | Type::Duration) {
                let mark = self.top;
                let (ra, rb) = (self.expr_reg(a), self.expr_reg(b));
                let (x, y) = if *op == BinaryOp::Lt {
                    (ra, rb)
                } else {
                    (rb, ra)
                };
                self.jump_lt(x, y, target);
                self.release_to(mark);
                return;
            }
        }
        for j in self.cond_jumps(cond, true) {
            self.patch(j, target);
        }
    }

    /// `if R[a] < R[b] goto target`, fused when the offset fits 8 bits.
    pub(super) fn jump_lt(&mut self, a: u8, b: u8, target: usize) {
        let off = target as i64 - (self.code.len() as i64 + 1);
        if let Ok(o) = i8::try_from(off) {
            self.emit(Instr::JmpLtI {
                a: Reg(a),
                b: Reg(b),
                off: ShortJump(o),
            });
        } else {
            let t = self.alloc(Span::default());
            self.emit(Instr::LtI {
                dst: Reg(t),
                a: Reg(a),
                b: Reg(b),
            });
            let j = self.emit(Instr::JmpIf {
                cond: Reg(t),
                off: Jump(0),
            });
            self.patch(j, target);
            self.release_to(t as usize);
        }
    }
}
