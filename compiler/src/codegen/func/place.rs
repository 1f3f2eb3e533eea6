//! Assignments and places: `x = v`, `x += v`, `p.f[i] = v`, opened as a
//! chain of registers, written at the leaf and closed back up.

use super::super::fold::fold;
#[allow(unused_imports)]
use super::*;
use crate::span::Span;
use rpl_bytecode::module::Const;
use rpl_bytecode::Type;

impl<'m, 'a> FnGen<'m, 'a> {
    pub(super) fn assign(&mut self, op: AssignOp, target: &Expr, value: &Expr, span: Span) {
        let bin = match op {
            AssignOp::Set => None,
            AssignOp::Add => Some(BinaryOp::Add),
            AssignOp::Sub => Some(BinaryOp::Sub),
            AssignOp::Mul => Some(BinaryOp::Mul),
            AssignOp::Div => Some(BinaryOp::Div),
        };
        let (parent, step) = match &target.kind {
            ExprKind::Name(_, r) => return self.assign_name(bin, r.get(), value, span),
            ExprKind::Field(base, _, i) => (base, Step::Field(i.get())),
            ExprKind::Index(base, ix) => (base, Step::Index(ix)),
            _ => return,
        };
        // The value first, then the place (`spec/semantics.md` §2.2).
        let t = self.top_value(value, bin.is_none());
        let Some(p) = self.open_place(parent) else {
            return;
        };
        let step = self.step_reg(step);
        let leaf = p.leaf();
        if let Some(op) = bin {
            let cur = self.alloc(span);
            self.read_step(cur, leaf, step);
            self.compound(op, cur, target.ty.get(), value);
            self.write_step(leaf, step, cur);
        } else {
            self.write_step(leaf, step, t);
        }
        self.close_place(p);
    }

    /// Evaluates `value` into a fresh register (unless it is a compound
    /// assignment's operand, evaluated later by `compound`).
    pub(super) fn top_value(&mut self, value: &Expr, now: bool) -> u8 {
        let t = self.alloc(value.span);
        if now {
            self.expr_into(value, t);
        }
        t
    }

    pub(super) fn assign_name(
        &mut self,
        bin: Option<BinaryOp>,
        target: NameRef,
        value: &Expr,
        span: Span,
    ) {
        match target {
            NameRef::Local(id) => {
                let Some(x) = self.local_regs.get(id as usize).copied().flatten() else {
                    return;
                };
                let xt = self.reg_ty[x as usize];
                match bin {
                    None => self.expr_into(value, x),
                    Some(op) => self.compound(op, x, xt, value),
                }
            }
            NameRef::Global(g) => {
                let gt = self.m.global_type(g.0);
                let g = GlobalIdx(super::ix16(g));
                let t = self.alloc(span);
                match bin {
                    None => self.expr_into(value, t),
                    Some(op) => {
                        self.emit(Instr::GetGlobal { dst: Reg(t), g });
                        self.compound(op, t, gt, value);
                    }
                }
                self.emit(Instr::SetGlobal { src: Reg(t), g });
            }
            NameRef::Sensor(_) | NameRef::Builtin(_) | NameRef::Unresolved => {}
        }
    }

    /// Loads the value of a place (`x`, `g`, `p.pose`, `route[i]`) into a
    /// register that may be changed: a local's own register, or a chain of
    /// temporaries that [`FnGen::close_place`] writes back, innermost first.
    pub(super) fn open_place(&mut self, place: &Expr) -> Option<OpenPlace> {
        let mut steps = Vec::new();
        let mut e = place;
        loop {
            match &e.kind {
                ExprKind::Field(base, _, i) => {
                    steps.push(Step::Field(i.get()));
                    e = base;
                }
                ExprKind::Index(base, ix) => {
                    steps.push(Step::Index(ix));
                    e = base;
                }
                ExprKind::Name(..) => break,
                _ => return None,
            }
        }
        steps.reverse();
        let ExprKind::Name(_, r) = &e.kind else {
            return None;
        };
        let (root, reg) = match r.get() {
            NameRef::Local(id) => (None, self.local_regs.get(id as usize).copied().flatten()?),
            NameRef::Global(g) => {
                let t = self.alloc(e.span);
                let g = GlobalIdx(super::ix16(g));
                self.emit(Instr::GetGlobal { dst: Reg(t), g });
                (Some(g), t)
            }
            _ => return None,
        };
        let mut p = OpenPlace {
            root,
            regs: vec![reg],
            steps: Vec::new(),
        };
        for st in steps {
            let st = self.step_reg(st);
            let t = self.alloc(place.span);
            self.read_step(t, p.leaf(), st);
            p.regs.push(t);
            p.steps.push(st);
        }
        Some(p)
    }

    pub(super) fn close_place(&mut self, p: OpenPlace) {
        for k in (1..p.regs.len()).rev() {
            self.write_step(p.regs[k - 1], p.steps[k - 1], p.regs[k]);
        }
        if let Some(g) = p.root {
            self.emit(Instr::SetGlobal {
                src: Reg(p.regs[0]),
                g,
            });
        }
    }

    pub(super) fn step_reg(&mut self, st: Step) -> StepReg {
        match st {
            Step::Field(i) => StepReg::Field(i),
            Step::Index(ix) => {
                let t = self.alloc(ix.span);
                self.expr_into(ix, t);
                StepReg::Index(t)
            }
        }
    }

    pub(super) fn read_step(&mut self, dst: u8, from: u8, st: StepReg) {
        self.emit(match st {
            StepReg::Field(i) => Instr::GetField {
                dst: Reg(dst),
                a: Reg(from),
                i: Count(i),
            },
            StepReg::Index(r) => Instr::Index {
                dst: Reg(dst),
                a: Reg(from),
                i: Reg(r),
            },
        });
    }

    pub(super) fn write_step(&mut self, into: u8, st: StepReg, src: u8) {
        self.emit(match st {
            StepReg::Field(i) => Instr::SetField {
                a: Reg(into),
                i: Count(i),
                src: Reg(src),
            },
            StepReg::Index(r) => Instr::SetIndex {
                a: Reg(into),
                i: Reg(r),
                src: Reg(src),
            },
        });
    }

    /// `x op= value` on register `x` of type `xt`.
    pub(super) fn compound(&mut self, op: BinaryOp, x: u8, xt: Type, value: &Expr) {
        if op == BinaryOp::Add && matches!(xt, Type::Int | Type::Duration) {
            if let Some(Const::Int(k)) = fold(value) {
                if let Ok(k) = i8::try_from(k) {
                    self.emit(Instr::AddImm {
                        dst: Reg(x),
                        a: Reg(x),
                        imm: Imm8(k),
                    });
                    return;
                }
            }
        }
        // `x += a * b` on floats: one multiply-accumulate, the same two
        // roundings (`MulAddF`).
        if let ExprKind::Binary(BinaryOp::Mul, a, b) = &value.kind {
            if op == BinaryOp::Add
                && xt == Type::Float
                && a.ty.get() == Type::Float
                && b.ty.get() == Type::Float
                && fold(value).is_none()
            {
                let (ra, rb) = (self.expr_reg(a), self.expr_reg(b));
                self.emit(Instr::MulAddF {
                    dst: Reg(x),
                    a: Reg(ra),
                    b: Reg(rb),
                });
                return;
            }
        }
        let v = self.expr_reg(value);
        self.binary_op(op, xt, value.ty.get(), x, x, v);
    }

    // ----------------------------------------------------------- expressions
}
