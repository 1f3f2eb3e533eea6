//! Expressions into a destination register, operators by the operator
//! table, and calls (functions, externs, natives, `within`).

use super::super::fold::fold;
use super::super::ConstKey;
#[allow(unused_imports)]
use super::*;
use crate::diagnostic::{Code, Diagnostic};
use crate::span::Span;
use rpl_bytecode::module::Const;
use rpl_bytecode::Type;

impl<'m, 'a> FnGen<'m, 'a> {
    /// The register holding `e`: a local's own register, or a new temporary.
    pub(super) fn expr_reg(&mut self, e: &Expr) -> u8 {
        if let ExprKind::Name(_, r) = &e.kind {
            if let NameRef::Local(id) = r.get() {
                if let Some(reg) = self.local_regs.get(id as usize).copied().flatten() {
                    return reg;
                }
            }
        }
        if let Some(r) = self.hoisted_reg(e) {
            return r;
        }
        if let ExprKind::Field(base, _, i) = &e.kind {
            if let Some(r) = self.unpacked_field(base, i.get()) {
                return r;
            }
        }
        let t = self.alloc(e.span);
        self.expr_into(e, t);
        t
    }

    /// The register a loop loaded constant `e` into before it, if it did.
    fn hoisted_reg(&self, e: &Expr) -> Option<u8> {
        if self.hoisted.is_empty() {
            return None;
        }
        let k = ConstKey::of(&fold(e)?);
        self.hoisted.iter().find(|h| h.0 == k).map(|h| h.1)
    }

    pub(super) fn load_const(&mut self, c: Const, dst: u8) {
        match c {
            Const::Int(i) if i16::try_from(i).is_ok() => {
                self.emit(Instr::LoadI {
                    dst: Reg(dst),
                    imm: Imm16(i as i16),
                });
            }
            c => {
                let k = self.m.konst(c);
                self.emit(Instr::LoadK {
                    dst: Reg(dst),
                    k: ConstIdx(k),
                });
            }
        }
    }

    /// Compiles `e` so that its value ends in `dst`.
    pub fn expr_into(&mut self, e: &Expr, dst: u8) {
        if let Some(c) = fold(e) {
            self.load_const(c, dst);
            return;
        }
        let mark = self.top;
        match &e.kind {
            ExprKind::Name(_, r) => match r.get() {
                NameRef::Local(id) => {
                    if let Some(src) = self.local_regs.get(id as usize).copied().flatten() {
                        if src != dst {
                            self.emit(Instr::Move {
                                dst: Reg(dst),
                                src: Reg(src),
                            });
                        }
                    }
                }
                NameRef::Global(g) => {
                    self.emit(Instr::GetGlobal {
                        dst: Reg(dst),
                        g: GlobalIdx(super::ix16(g)),
                    });
                }
                NameRef::Sensor(s) => {
                    self.emit(Instr::GetSensor {
                        dst: Reg(dst),
                        s: SensorIdx(super::ix16(s)),
                    });
                }
                // Always folded above.
                NameRef::Builtin(_) | NameRef::Unresolved => {}
            },
            ExprKind::Call(_, args, target) => self.call(e, args, target.get(), dst),
            ExprKind::Unary(op, a) => {
                let ra = self.expr_reg(a);
                let i = match (op, a.ty.get()) {
                    (UnaryOp::Not, _) => Instr::Not {
                        dst: Reg(dst),
                        a: Reg(ra),
                    },
                    (UnaryOp::Neg, Type::Float) => Instr::NegF {
                        dst: Reg(dst),
                        a: Reg(ra),
                    },
                    (UnaryOp::Neg, _) => Instr::NegI {
                        dst: Reg(dst),
                        a: Reg(ra),
                    },
                };
                self.emit(i);
            }
            ExprKind::Binary(op @ (BinaryOp::And | BinaryOp::Or), a, b) => {
                // Short-circuit. `dst` is written before `b` runs, so a local
                // that `b` may read cannot be the destination.
                let out = if self.is_local[dst as usize] {
                    self.alloc(e.span)
                } else {
                    dst
                };
                self.expr_into(a, out);
                let skip = if *op == BinaryOp::And {
                    self.emit(Instr::JmpIfNot {
                        cond: Reg(out),
                        off: Jump(0),
                    })
                } else {
                    self.emit(Instr::JmpIf {
                        cond: Reg(out),
                        off: Jump(0),
                    })
                };
                self.expr_into(b, out);
                self.patch_here(skip);
                if out != dst {
                    self.emit(Instr::Move {
                        dst: Reg(dst),
                        src: Reg(out),
                    });
                }
            }
            ExprKind::Binary(op @ (BinaryOp::Add | BinaryOp::Sub), a, b)
                if matches!(a.ty.get(), Type::Int | Type::Duration)
                    && small_int(b, *op).is_some() =>
            {
                let k = small_int(b, *op).unwrap_or(0);
                let ra = self.expr_reg(a);
                self.emit(Instr::AddImm {
                    dst: Reg(dst),
                    a: Reg(ra),
                    imm: Imm8(k),
                });
            }
            // `x == 3`, `x != 0`, `i % 16`: the constant as an immediate.
            ExprKind::Binary(op @ (BinaryOp::Eq | BinaryOp::Ne | BinaryOp::Rem), a, b)
                if matches!(
                    a.ty.get(),
                    Type::Int | Type::Duration | Type::Bool | Type::Enum(_)
                ) && a.ty.get() == b.ty.get()
                    && small_int(b, BinaryOp::Add).is_some() =>
            {
                let k = Imm8(small_int(b, BinaryOp::Add).unwrap_or(0));
                let (dst, a) = (Reg(dst), Reg(self.expr_reg(a)));
                self.emit(match op {
                    BinaryOp::Eq => Instr::EqImm { dst, a, imm: k },
                    BinaryOp::Ne => Instr::NeImm { dst, a, imm: k },
                    _ => Instr::RemImm { dst, a, imm: k },
                });
            }
            // `a + b + c …` on strings: the pieces in a row, then one
            // string made of them all, not one for each `+`.
            ExprKind::Binary(BinaryOp::Add, a, _)
                if a.ty.get() == Type::String && concat_pieces(e).len() > 2 =>
            {
                self.concat(e, dst);
            }
            ExprKind::Binary(op, a, b) => {
                let ra = self.expr_reg(a);
                let rb = self.expr_reg(b);
                self.binary_op(*op, a.ty.get(), b.ty.get(), dst, ra, rb);
            }
            ExprKind::Record(_, fields) => {
                // Fields at the top, in declaration order, then one record.
                let base = self.top as u8;
                for _ in fields {
                    self.alloc(e.span);
                }
                for f in fields {
                    self.expr_into(&f.value, base + f.index.get());
                }
                if let Some(t) = e.ty.get().def() {
                    self.emit(Instr::MakeRecord {
                        dst: Reg(base),
                        t: TypeIdx(t),
                    });
                }
                if base != dst {
                    self.emit(Instr::Move {
                        dst: Reg(dst),
                        src: Reg(base),
                    });
                }
            }
            ExprKind::List(items) => {
                let l = self.alloc(e.span);
                if let Some(t) = e.ty.get().def() {
                    self.emit(Instr::MakeList {
                        dst: Reg(l),
                        t: TypeIdx(t),
                    });
                }
                for it in items {
                    let m = self.top;
                    let r = self.expr_reg(it);
                    self.emit(Instr::Push {
                        a: Reg(l),
                        src: Reg(r),
                    });
                    self.release_to(m);
                }
                self.emit(Instr::Move {
                    dst: Reg(dst),
                    src: Reg(l),
                });
            }
            ExprKind::EmptyMap => {
                if let Some(t) = e.ty.get().def() {
                    self.emit(Instr::MakeList {
                        dst: Reg(dst),
                        t: TypeIdx(t),
                    });
                }
            }
            ExprKind::Field(base, _, i) if self.unpacked_field(base, i.get()).is_some() => {
                if let Some(src) = self.unpacked_field(base, i.get()) {
                    if src != dst {
                        self.emit(Instr::Move {
                            dst: Reg(dst),
                            src: Reg(src),
                        });
                    }
                }
            }
            ExprKind::Field(base, _, i) => {
                let rb = self.expr_reg(base);
                self.emit(Instr::GetField {
                    dst: Reg(dst),
                    a: Reg(rb),
                    i: Count(i.get()),
                });
            }
            ExprKind::Index(base, ix) => {
                let rb = self.expr_reg(base);
                let ri = self.expr_reg(ix);
                self.emit(Instr::Index {
                    dst: Reg(dst),
                    a: Reg(rb),
                    i: Reg(ri),
                });
            }
            ExprKind::Method(recv, m, args, method) => match method.get() {
                None => self.unresolved(m),
                Some(ListMethod::Len) => {
                    let r = self.expr_reg(recv);
                    self.emit(Instr::Len {
                        dst: Reg(dst),
                        a: Reg(r),
                    });
                }
                Some(ListMethod::Push) => {
                    let v = self.alloc(e.span);
                    if let Some(a) = args.first() {
                        self.expr_into(a, v);
                    }
                    // A global list grows in place: read into a register,
                    // the list would be shared and copied whole.
                    if let Some(g) = global_of(recv) {
                        self.emit(Instr::PushG { g, src: Reg(v) });
                    } else if let Some(p) = self.open_place(recv) {
                        self.emit(Instr::Push {
                            a: Reg(p.leaf()),
                            src: Reg(v),
                        });
                        self.close_place(p);
                    }
                }
                Some(ListMethod::Pop) => {
                    // Into a fresh register, since `dst` may be the list
                    // itself.
                    let v = self.alloc(e.span);
                    if let Some(g) = global_of(recv) {
                        self.emit(Instr::PopG { dst: Reg(v), g });
                    } else if let Some(p) = self.open_place(recv) {
                        self.emit(Instr::Pop {
                            dst: Reg(v),
                            a: Reg(p.leaf()),
                        });
                        self.close_place(p);
                    }
                    self.emit(Instr::Move {
                        dst: Reg(dst),
                        src: Reg(v),
                    });
                }
                Some(ListMethod::Insert) => {
                    let (i, v) = (self.alloc(e.span), self.alloc(e.span));
                    if let [ie, ve, ..] = &args[..] {
                        self.expr_into(ie, i);
                        self.expr_into(ve, v);
                    }
                    if let Some(p) = self.open_place(recv) {
                        self.emit(Instr::Insert {
                            a: Reg(p.leaf()),
                            i: Reg(i),
                            src: Reg(v),
                        });
                        self.close_place(p);
                    }
                }
                Some(m @ (ListMethod::Remove | ListMethod::SwapRemove)) => {
                    // Into a fresh register, since `dst` may be the list
                    // itself.
                    let (i, v) = (self.alloc(e.span), self.alloc(e.span));
                    if let Some(ie) = args.first() {
                        self.expr_into(ie, i);
                    }
                    if let Some(p) = self.open_place(recv) {
                        let (dst, a, i) = (Reg(v), Reg(p.leaf()), Reg(i));
                        self.emit(if m == ListMethod::Remove {
                            Instr::Remove { dst, a, i }
                        } else {
                            Instr::SwapRemove { dst, a, i }
                        });
                        self.close_place(p);
                    }
                    self.emit(Instr::Move {
                        dst: Reg(dst),
                        src: Reg(v),
                    });
                }
                Some(ListMethod::Clear) => {
                    if let Some(p) = self.open_place(recv) {
                        self.emit(Instr::Clear { a: Reg(p.leaf()) });
                        self.close_place(p);
                    }
                }
                Some(m @ (ListMethod::Min | ListMethod::Max)) => {
                    let r = self.expr_reg(recv);
                    let (dst, a) = (Reg(dst), Reg(r));
                    self.emit(if m == ListMethod::Min {
                        Instr::Min { dst, a }
                    } else {
                        Instr::Max { dst, a }
                    });
                }
                Some(ListMethod::Sort) => {
                    if let Some(p) = self.open_place(recv) {
                        self.emit(Instr::Sort { a: Reg(p.leaf()) });
                        self.close_place(p);
                    }
                }
                Some(ListMethod::SortByKey(i)) => {
                    if let Some(p) = self.open_place(recv) {
                        self.emit(Instr::SortBy {
                            a: Reg(p.leaf()),
                            i: rpl_bytecode::instr::Count(i),
                        });
                        self.close_place(p);
                    }
                }
                Some(ListMethod::Slice) => {
                    let r = self.expr_reg(recv);
                    // The bounds in two registers in a row, as `Slice`
                    // reads them (registers are a stack: two allocations
                    // are neighbours).
                    let (i, j) = (self.alloc(e.span), self.alloc(e.span));
                    if let [ie, je, ..] = &args[..] {
                        self.expr_into(ie, i);
                        self.expr_into(je, j);
                    }
                    self.emit(Instr::Slice {
                        dst: Reg(dst),
                        a: Reg(r),
                        i: Reg(i),
                    });
                }
                Some(m @ (ListMethod::Contains | ListMethod::IndexOf)) => {
                    let r = self.expr_reg(recv);
                    let v = self.alloc(e.span);
                    if let Some(ve) = args.first() {
                        self.expr_into(ve, v);
                    }
                    self.emit(Instr::Find {
                        dst: Reg(dst),
                        a: Reg(r),
                        src: Reg(v),
                    });
                    if m == ListMethod::Contains {
                        // Found at 0 or later: the index is not -1.
                        self.emit(Instr::NeImm {
                            dst: Reg(dst),
                            a: Reg(dst),
                            imm: rpl_bytecode::instr::Imm8(-1),
                        });
                    }
                }
                Some(m @ (ListMethod::Get | ListMethod::ContainsKey)) => {
                    let r = self.expr_reg(recv);
                    let k = self.alloc(e.span);
                    if let Some(ke) = args.first() {
                        self.expr_into(ke, k);
                    }
                    let (dst, a, k) = (Reg(dst), Reg(r), Reg(k));
                    self.emit(if m == ListMethod::Get {
                        Instr::MapGet { dst, a, k }
                    } else {
                        Instr::MapHas { dst, a, k }
                    });
                }
                Some(ListMethod::GetOr) => {
                    // The default in a fresh register, which the value
                    // replaces if the key is there: `dst` may be the map.
                    let r = self.expr_reg(recv);
                    let (k, v) = (self.alloc(e.span), self.alloc(e.span));
                    if let [ke, de, ..] = &args[..] {
                        self.expr_into(ke, k);
                        self.expr_into(de, v);
                    }
                    self.emit(Instr::MapGetOr {
                        dst: Reg(v),
                        a: Reg(r),
                        k: Reg(k),
                    });
                    self.emit(Instr::Move {
                        dst: Reg(dst),
                        src: Reg(v),
                    });
                }
                Some(ListMethod::MapInsert) => {
                    let (k, v) = (self.alloc(e.span), self.alloc(e.span));
                    if let [ke, ve, ..] = &args[..] {
                        self.expr_into(ke, k);
                        self.expr_into(ve, v);
                    }
                    if let Some(p) = self.open_place(recv) {
                        self.emit(Instr::MapInsert {
                            a: Reg(p.leaf()),
                            k: Reg(k),
                            v: Reg(v),
                        });
                        self.close_place(p);
                    }
                }
                Some(ListMethod::MapRemove) => {
                    let (k, v) = (self.alloc(e.span), self.alloc(e.span));
                    if let Some(ke) = args.first() {
                        self.expr_into(ke, k);
                    }
                    if let Some(p) = self.open_place(recv) {
                        self.emit(Instr::MapRemove {
                            dst: Reg(v),
                            a: Reg(p.leaf()),
                            k: Reg(k),
                        });
                        self.close_place(p);
                    }
                    self.emit(Instr::Move {
                        dst: Reg(dst),
                        src: Reg(v),
                    });
                }
            },
            ExprKind::Within {
                call,
                deadline,
                fallback,
            } => self.within(call, deadline, fallback.as_deref(), dst),
            ExprKind::Int(_)
            | ExprKind::Float(_)
            | ExprKind::Bool(_)
            | ExprKind::Str(_)
            | ExprKind::Duration(_)
            | ExprKind::TimeOfDay(_)
            | ExprKind::Variant(..)
            | ExprKind::Error => {}
        }
        self.release_to(mark);
    }

    /// `call within d [else v]`: the arguments, then the deadline in the
    /// register after them (after the first, for a call of none), which
    /// `CallAsyncWithin` turns into the flag "came in time".
    pub(super) fn within(
        &mut self,
        call: &Expr,
        deadline: &Expr,
        fallback: Option<&Expr>,
        dst: u8,
    ) {
        let ExprKind::Call(_, args, target) = &call.kind else {
            return;
        };
        let CallTarget::Extern(x) = target.get() else {
            return;
        };
        let base = self.top as u8;
        for a in args {
            let r = self.alloc(a.span);
            self.expr_into(a, r);
        }
        if args.is_empty() {
            self.alloc(call.span);
        }
        let flag = self.alloc(deadline.span);
        self.expr_into(deadline, flag);
        self.emit(Instr::CallAsyncWithin {
            x: ExternIdx(super::ix16(x)),
            base: Reg(base),
        });
        let out = match fallback {
            None => flag,
            Some(v) => {
                let in_time = self.emit(Instr::JmpIf {
                    cond: Reg(flag),
                    off: Jump(0),
                });
                self.expr_into(v, base);
                self.patch_here(in_time);
                base
            }
        };
        if out != dst {
            self.emit(Instr::Move {
                dst: Reg(dst),
                src: Reg(out),
            });
        }
    }

    /// `dst := a op b` for operands of types `ta`, `tb`, as the operator
    /// table gives it (`&&` and `||` are jumps, lowered by the caller).
    pub(super) fn binary_op(&mut self, op: BinaryOp, ta: Type, tb: Type, dst: u8, a: u8, b: u8) {
        let Some(row) = crate::sema::operators::binary(op, ta, tb) else {
            if self.error.is_none() {
                self.error = Some(Diagnostic::error(
                    Code::Internal,
                    Span::default(),
                    format!(
                        "internal error: `{}` on `{ta}` and `{tb}` passed the checks; please report it",
                        op.symbol()
                    ),
                ));
            }
            return;
        };
        let (a, b) = if row.swap { (b, a) } else { (a, b) };
        if let Some(i) = row.code.instr(dst, a, b) {
            self.emit(i);
        }
    }

    /// `dst := ` the string chain `e` (`ConcatN`), [`CONCAT_MOST`] pieces
    /// at a time: each later group starts with the text so far.
    fn concat(&mut self, e: &Expr, dst: u8) {
        let pieces = concat_pieces(e);
        let base = self.top as u8;
        let mut rest = &pieces[..];
        let mut first = true;
        while !rest.is_empty() {
            let room = CONCAT_MOST - usize::from(!first);
            let (group, after) = rest.split_at(room.min(rest.len()));
            let start = if first { base } else { base + 1 };
            for (i, p) in group.iter().enumerate() {
                let r = start + i as u8;
                if r as usize >= self.top {
                    self.alloc(p.span);
                }
                // A constant the loop loaded before it (`hoist.rs`) is
                // copied from its register, not loaded again.
                match self.hoisted_reg(p) {
                    Some(h) => {
                        self.emit(Instr::Move {
                            dst: Reg(r),
                            src: Reg(h),
                        });
                    }
                    None => self.expr_into(p, r),
                }
            }
            let count = (start - base) as usize + group.len();
            let out = if after.is_empty() { dst } else { base };
            self.emit(Instr::ConcatN {
                dst: Reg(out),
                base: Reg(base),
                count: Count(count as u8),
            });
            rest = after;
            first = false;
        }
    }

    /// Puts `args` in consecutive fresh registers; returns the first.
    pub(super) fn args(&mut self, args: &[Expr], span: Span) -> u8 {
        let base = self.top as u8;
        if args.is_empty() {
            self.alloc(span);
        }
        // One at a time, so that each argument is the newest register while
        // it is computed and a call there needs no move.
        for a in args {
            let r = self.alloc(a.span);
            self.expr_into(a, r);
        }
        base
    }

    pub(super) fn call(&mut self, e: &Expr, args: &[Expr], target: CallTarget, dst: u8) {
        // The result lands in the first argument register; when `dst` is
        // the newest temporary it can be that register, saving a move.
        let reuse = dst as usize + 1 == self.top && !self.is_local[dst as usize];
        let base = if reuse {
            if let Some((first, rest)) = args.split_first() {
                self.expr_into(first, dst);
                for a in rest {
                    let r = self.alloc(a.span);
                    self.expr_into(a, r);
                }
            }
            dst
        } else {
            self.args(args, e.span)
        };
        match target {
            CallTarget::Fn(f) => {
                self.emit(Instr::Call {
                    f: FuncIdx(super::ix16(f)),
                    base: Reg(base),
                });
            }
            CallTarget::Extern(x) => {
                let info = &self.m.analysis.symbols.externs[x.ix()];
                let i = if info.is_async {
                    Instr::CallAsync {
                        x: ExternIdx(super::ix16(x)),
                        base: Reg(base),
                    }
                } else {
                    Instr::CallExtern {
                        x: ExternIdx(super::ix16(x)),
                        base: Reg(base),
                    }
                };
                self.emit(i);
            }
            CallTarget::Native(id) => {
                let sig = &rpl_stdlib::NATIVES[id.0 as usize];
                if matches!(sig.params, rpl_stdlib::Params::Variadic) {
                    // `log`: every value becomes text first.
                    for (i, a) in args.iter().enumerate() {
                        let t = a.ty.get();
                        if let Some(td) = t.def() {
                            self.emit(Instr::ToStr {
                                dst: Reg(base + i as u8),
                                t: TypeIdx(td),
                            });
                        } else if t != Type::String {
                            // Sema gives `log` only values with a text.
                            let Some(conv) = rpl_stdlib::text_of(t) else {
                                self.internal(a.span, format!("`log` of a `{t}`"));
                                continue;
                            };
                            let n = self.m.native(conv);
                            self.emit(Instr::CallNative {
                                n: NativeIdx(n),
                                base: Reg(base + i as u8),
                            });
                        }
                    }
                    self.emit(Instr::Log {
                        base: Reg(base),
                        count: Count(args.len() as u8),
                    });
                } else if let rpl_stdlib::Role::Instr(i) = sig.role {
                    // Natives with an instruction of their own: the same
                    // value (`rpl_bytecode::ops`) and the same one unit of
                    // fuel, without the call.
                    let (dst, a) = (Reg(base), Reg(base));
                    self.emit(match i {
                        rpl_stdlib::Inline::Sqrt => Instr::Sqrt { dst, a },
                        rpl_stdlib::Inline::IntToFloat => Instr::IntToFloat { dst, a },
                    });
                } else {
                    let n = self.m.native(id);
                    self.emit(Instr::CallNative {
                        n: NativeIdx(n),
                        base: Reg(base),
                    });
                }
            }
            CallTarget::ToText => {
                if let Some(td) = args.first().and_then(|a| a.ty.get().def()) {
                    self.emit(Instr::ToStr {
                        dst: Reg(base),
                        t: TypeIdx(td),
                    });
                }
            }
            CallTarget::Unresolved => {}
        }
        if base != dst {
            self.emit(Instr::Move {
                dst: Reg(dst),
                src: Reg(base),
            });
        }
    }
}

/// `b` as the immediate of `a + imm` (or `a - b` as `a + -b`), if it fits.
pub(super) fn small_int(b: &Expr, op: BinaryOp) -> Option<i8> {
    let Some(Const::Int(k)) = fold(b) else {
        return None;
    };
    let k = if op == BinaryOp::Sub {
        k.checked_neg()?
    } else {
        k
    };
    i8::try_from(k).ok()
}

/// The global that `e` names directly (`g`, not `g.f` or `g[i]`).
pub(super) fn global_of(e: &Expr) -> Option<GlobalIdx> {
    match &e.kind {
        ExprKind::Name(_, r) => match r.get() {
            NameRef::Global(g) => Some(GlobalIdx(super::ix16(g))),
            _ => None,
        },
        _ => None,
    }
}

/// The most pieces one `ConcatN` takes: a longer chain is made in groups,
/// so that it needs this many registers however long it is.
const CONCAT_MOST: usize = 16;

/// The pieces of a chain of `+` on strings, in order (`+` on strings is
/// associative, so `a + (b + c)` is a chain too); a lone value is one.
fn concat_pieces(e: &Expr) -> Vec<&Expr> {
    fn walk<'e>(e: &'e Expr, out: &mut Vec<&'e Expr>) {
        match &e.kind {
            ExprKind::Binary(BinaryOp::Add, a, b)
                if a.ty.get() == Type::String && fold(e).is_none() =>
            {
                walk(a, out);
                walk(b, out);
            }
            _ => out.push(e),
        }
    }
    let mut out = Vec::new();
    walk(e, &mut out);
    out
}
