//! Statements: `let`, `if`, loops, `for`, `match`, the behaviour operations
//! and `wait`, each lowered into the function being built.

use super::super::ix16;
use super::super::switch;
#[allow(unused_imports)]
use super::*;
use crate::span::Span;
use rpl_bytecode::flow;
use rpl_bytecode::module::Const;
use rpl_bytecode::Type;

impl<'m, 'a> FnGen<'m, 'a> {
    pub(super) fn stmt(&mut self, s: &Stmt) {
        let outermost_loop = self.m.hoist
            && self.hoisted.is_empty()
            && matches!(
                s.kind,
                StmtKind::While { .. }
                    | StmtKind::Loop(_)
                    | StmtKind::For { .. }
                    | StmtKind::ForEach { .. }
            );
        if !outermost_loop {
            return self.stmt_here(s);
        }
        // The loop's constants, loaded once before it (`hoist.rs`).
        self.set_line(s.span);
        let mark = self.top;
        let externs = &self.m.analysis.symbols.externs;
        let is_async = |x: u32| externs.get(x as usize).is_some_and(|e| e.is_async);
        for (key, c) in super::super::hoist::loop_constants(s, &is_async) {
            let r = self.alloc(s.span);
            self.reg_ty[r as usize] = match c {
                Const::Float(_) => Type::Float,
                Const::Str(_) => Type::String,
                _ => Type::Int,
            };
            self.load_const(c, r);
            self.is_local[r as usize] = true;
            self.hoisted.push((key, r));
        }
        self.stmt_here(s);
        self.hoisted.clear();
        self.release_to(mark);
    }

    pub(super) fn stmt_here(&mut self, s: &Stmt) {
        self.set_line(s.span);
        let mark = self.top;
        match &s.kind {
            StmtKind::Let {
                init, local, name, ..
            } => {
                let r = self.alloc(s.span);
                self.expr_into(init, r);
                self.bind_local(local.get(), r, init.ty.get(), &name.name);
                // The local's register stays allocated until its block ends.
                return;
            }
            StmtKind::Assign { target, op, value } => self.assign(*op, target, value, s.span),
            StmtKind::Expr(e) => {
                let t = self.alloc(e.span);
                self.expr_into(e, t);
            }
            StmtKind::If { arms, els } => {
                if let Some((x, values)) = switch::chain(arms) {
                    if let Some((lo, n)) = switch::table(&values) {
                        let cases: Vec<(i64, usize)> = values.into_iter().zip(0..).collect();
                        let mut bodies: Vec<&Block> = arms.iter().map(|(_, b)| b).collect();
                        bodies.extend(els.as_ref());
                        let default = els.as_ref().map(|_| arms.len());
                        self.set_line(arms[0].0.span);
                        self.switch(x, (lo, n), &cases, default, &bodies);
                        self.release_to(mark);
                        return;
                    }
                }
                let mut ends = Vec::new();
                for (i, (cond, body)) in arms.iter().enumerate() {
                    self.set_line(cond.span);
                    let skip = self.cond_jumps(cond, false);
                    let start = self.code.len();
                    self.block(body);
                    let last = i + 1 == arms.len() && els.is_none();
                    if !last && !self.ends_in_terminator(start) {
                        ends.push(self.emit_jump(|off| Instr::Jmp { off }));
                    }
                    for j in skip {
                        self.patch_here(j);
                    }
                }
                if let Some(b) = els {
                    self.block(b);
                }
                for e in ends {
                    self.patch_here(e);
                }
            }
            StmtKind::While { cond, body } => {
                // Inverted: test at the bottom, one jump per iteration.
                let enter = self.emit_jump(|off| Instr::Jmp { off });
                let top = self.code.len();
                self.loop_body(body);
                let test = self.code.len();
                self.patch_here(enter);
                self.set_line(cond.span);
                self.cond_jump_true(cond, top);
                self.close_loop(test);
            }
            StmtKind::Loop(body) => {
                let top = self.code.len();
                self.loop_body(body);
                let back = self.emit_jump(|off| Instr::Jmp { off });
                self.patch(back, top);
                self.close_loop(top);
            }
            StmtKind::For {
                var,
                start,
                end,
                body,
                local,
            } if self.bounded => {
                // A constant range (sema checked it): the trip count is
                // static, and the loop is the kind bounded code may run.
                let syms = &self.m.analysis.symbols;
                let trips = crate::sema::realtime::static_trips(syms, start, end).unwrap_or(0);
                let i = self.alloc(s.span);
                self.expr_into(start, i);
                self.bind_local(local.get(), i, Type::Int, &var.name);
                if trips > 0 {
                    let c = self.alloc(s.span);
                    self.emit(Instr::LoopInit {
                        c: Reg(c),
                        k: Trips(trips as u16),
                    });
                    let top = self.code.len();
                    self.loop_body(body);
                    let step = self.code.len();
                    self.set_line(s.span);
                    self.emit(Instr::AddImm {
                        dst: Reg(i),
                        a: Reg(i),
                        imm: Imm8(1),
                    });
                    self.loop_back(c, top);
                    self.close_loop(step);
                }
            }
            StmtKind::ForEach {
                var,
                list,
                body,
                local,
                index,
            } => {
                let index = index.as_ref().map(|(n, at)| (at.get(), n.name.as_str()));
                self.for_each(list, body, (local.get(), &var.name), index, s.span)
            }
            StmtKind::Match { scrutinee, arms } => self.match_stmt(scrutinee, arms),
            StmtKind::For {
                var,
                start,
                end,
                body,
                local,
            } => {
                let i = self.alloc(s.span);
                self.expr_into(start, i);
                let n = self.alloc(s.span);
                self.expr_into(end, n);
                self.bind_local(local.get(), i, Type::Int, &var.name);
                self.is_local[n as usize] = true;
                let enter = self.emit_jump(|off| Instr::Jmp { off });
                let top = self.code.len();
                self.loop_body(body);
                // `continue` comes to the step; the step and the backward
                // jump are one `ForLoop` when the loop is short enough.
                let step = self.code.len();
                self.set_line(s.span);
                let back = top as i64 - (self.code.len() as i64 + 1);
                if let Ok(off) = i8::try_from(back) {
                    self.emit(Instr::ForLoop {
                        i: Reg(i),
                        n: Reg(n),
                        off: ShortJump(off),
                    });
                    // The first test, reached from the entry jump.
                    let after = self.emit_jump(|off| Instr::Jmp { off });
                    self.patch_here(enter);
                    self.jump_lt(i, n, top);
                    self.patch_here(after);
                } else {
                    self.emit(Instr::AddImm {
                        dst: Reg(i),
                        a: Reg(i),
                        imm: Imm8(1),
                    });
                    self.patch_here(enter);
                    self.jump_lt(i, n, top);
                }
                self.close_loop(step);
            }
            StmtKind::Break => {
                let j = self.emit_jump(|off| Instr::Jmp { off });
                if let Some(l) = self.loops.last_mut() {
                    l.breaks.push(j);
                }
            }
            StmtKind::Continue => {
                let j = self.emit_jump(|off| Instr::Jmp { off });
                if let Some(l) = self.loops.last_mut() {
                    l.continues.push(j);
                }
            }
            StmtKind::Return(value) => match value {
                Some(v) => {
                    let r = self.expr_reg(v);
                    self.emit(Instr::Ret { src: Reg(r) });
                }
                None => self.ret_default(),
            },
            StmtKind::Wait(d) => {
                let r = self.expr_reg(d);
                self.emit(Instr::Wait { d: Reg(r) });
            }
            StmtKind::WaitUntil(c, each) => {
                // top: if c goto done; wait a tick; [each]; goto top; done:
                let top = self.code.len();
                let done = self.cond_jumps(c, true);
                match c.sole_sensor().filter(|_| each.is_none()) {
                    Some(s) => self.emit(Instr::WaitSensor {
                        s: SensorIdx(ix16(s.0)),
                    }),
                    None => self.emit(Instr::WaitTick {}),
                };
                if let Some(each) = each {
                    self.stmt(each);
                }
                let back = self.emit_jump(|off| Instr::Jmp { off });
                self.patch(back, top);
                for j in done {
                    self.patch_here(j);
                }
            }
            StmtKind::Emit { event, args, id } => {
                let Some(e) = id.get() else {
                    return self.unresolved(event);
                };
                let e = ix16(e.0);
                let base = self.args(args, s.span);
                self.emit(Instr::Emit {
                    e: EventIdx(e),
                    base: Reg(base),
                });
            }
            StmtKind::Fire(args) => {
                let base = self.args(args, s.span);
                let e = self.fire_event;
                self.emit(Instr::Fire {
                    e: EventIdx(e),
                    base: Reg(base),
                });
            }
            StmtKind::When { cond, body } => {
                let r = self.alloc(cond.span);
                self.expr_into(cond, r);
                let site = self.m.new_site();
                self.emit(Instr::Edge {
                    r: Reg(r),
                    site: SiteIdx(site),
                });
                let skip = self.emit(Instr::JmpIfNot {
                    cond: Reg(r),
                    off: Jump(0),
                });
                self.block(body);
                self.patch_here(skip);
            }
            StmtKind::Op {
                op,
                behaviour,
                instance,
                args,
                id,
            } => {
                let Some(b) = id.get() else {
                    return self.unresolved(behaviour);
                };
                let b = BehaviourIdx(ix16(b.0));
                match (op, instance) {
                    (BehaviourOp::Join, None) => {
                        let base = self.args(args, s.span);
                        self.emit(Instr::Join { b, base: Reg(base) });
                    }
                    (BehaviourOp::Restart, None) => {
                        let base = self.args(args, s.span);
                        self.emit(Instr::Restart { b, base: Reg(base) });
                    }
                    (BehaviourOp::Suspend, None) => {
                        self.emit(Instr::Suspend { b });
                    }
                    (BehaviourOp::Resume, None) => {
                        self.emit(Instr::Resume { b });
                    }
                    (BehaviourOp::Quit, None) => {
                        self.emit(Instr::Quit { b });
                    }
                    // The instance after the arguments.
                    (BehaviourOp::Join | BehaviourOp::Restart, Some(k)) => {
                        let mut all = args.clone();
                        all.push(k.clone());
                        let base = Reg(self.args(&all, s.span));
                        self.emit(match op {
                            BehaviourOp::Join => Instr::JoinAt { b, base },
                            _ => Instr::RestartAt { b, base },
                        });
                    }
                    (BehaviourOp::Suspend | BehaviourOp::Resume | BehaviourOp::Quit, Some(k)) => {
                        let r = self.alloc(k.span);
                        self.expr_into(k, r);
                        let k = Reg(r);
                        self.emit(match op {
                            BehaviourOp::Suspend => Instr::SuspendAt { b, k },
                            BehaviourOp::Resume => Instr::ResumeAt { b, k },
                            _ => Instr::QuitAt { b, k },
                        });
                    }
                }
            }
            StmtKind::Handler(_) | StmtKind::Error => {}
        }
        self.release_to(mark);
    }

    /// Compiles a loop's body with its `break`s and `continue`s recorded;
    /// [`FnGen::close_loop`] patches them.
    pub(super) fn loop_body(&mut self, body: &Block) {
        self.loops.push(Loop {
            breaks: Vec::new(),
            continues: Vec::new(),
        });
        self.block(body);
    }

    pub(super) fn close_loop(&mut self, continue_to: usize) {
        let Some(l) = self.loops.pop() else { return };
        for c in l.continues {
            self.patch(c, continue_to);
        }
        for b in l.breaks {
            self.patch_here(b);
        }
    }

    /// `for x in xs`: over a snapshot of the list (a value), by index. In
    /// bounded code the loop runs at most the list type's capacity.
    /// `index`: the local of `i` in `for (i, x) in xs`, bound to the loop's
    /// own counter (the checker keeps it from being assigned).
    pub(super) fn for_each(
        &mut self,
        list: &Expr,
        body: &Block,
        (local, var): (u32, &str),
        index: Option<(u32, &str)>,
        span: Span,
    ) {
        let table = self.m.analysis.symbols.types.borrow();
        let t = list.ty.get();
        // A map's pairs are walked as a list's elements are, in key order.
        let map = table.map_of(t);
        let Some((elem, cap)) = t
            .def()
            .and_then(|d| table.defs.get(d as usize))
            .and_then(rpl_bytecode::TypeDef::items)
        else {
            return;
        };
        drop(table);
        let xs = self.alloc(span);
        self.expr_into(list, xs);
        let n = self.alloc(span);
        self.emit(Instr::Len {
            dst: Reg(n),
            a: Reg(xs),
        });
        let i = self.alloc(span);
        self.emit(Instr::LoadI {
            dst: Reg(i),
            imm: Imm16(0),
        });
        // An element read only by its fields is held as them (`unpack.rs`).
        let fields = match map {
            None => self.unpack_fields(elem, &body.stmts, local),
            Some(_) => None,
        };
        let x = self.alloc(span);
        for _ in fields.iter().flatten().skip(1) {
            self.alloc(span);
        }
        // For a map, the key has a register of its own, and `x` takes the
        // pair, then its value.
        let key = match (index, map) {
            (Some((at, name)), None) => {
                self.bind_local(at, i, Type::Int, name);
                None
            }
            (Some((at, name)), Some((kt, _, _))) => {
                let k = self.alloc(span);
                self.bind_local(at, k, kt, name);
                Some(k)
            }
            (None, _) => None,
        };
        match &fields {
            Some(f) => self.bind_unpacked(local, var, x, f),
            None => self.bind_local(local, x, map.map_or(elem, |(_, vt, _)| vt), var),
        }
        // if !(i < n) skip the loop
        let t = self.alloc(span);
        self.emit(Instr::LtI {
            dst: Reg(t),
            a: Reg(i),
            b: Reg(n),
        });
        let skip = self.emit(Instr::JmpIfNot {
            cond: Reg(t),
            off: Jump(0),
        });
        let c = self.bounded.then(|| self.alloc(span));
        if let Some(c) = c {
            self.emit(Instr::LoopInit {
                c: Reg(c),
                k: Trips(cap),
            });
        }
        let top = self.code.len();
        self.emit(match fields {
            Some(_) => Instr::Unpack {
                dst: Reg(x),
                a: Reg(xs),
                i: Reg(i),
            },
            None => Instr::Index {
                dst: Reg(x),
                a: Reg(xs),
                i: Reg(i),
            },
        });
        if let Some(k) = key {
            self.emit(Instr::GetField {
                dst: Reg(k),
                a: Reg(x),
                i: Count(0),
            });
            self.emit(Instr::GetField {
                dst: Reg(x),
                a: Reg(x),
                i: Count(1),
            });
        }
        self.loop_body(body);
        let step = self.code.len();
        self.set_line(span);
        self.emit(Instr::AddImm {
            dst: Reg(i),
            a: Reg(i),
            imm: Imm8(1),
        });
        match c {
            Some(c) => {
                self.emit(Instr::LtI {
                    dst: Reg(t),
                    a: Reg(i),
                    b: Reg(n),
                });
                let done = self.emit(Instr::JmpIfNot {
                    cond: Reg(t),
                    off: Jump(0),
                });
                self.loop_back(c, top);
                self.patch_here(done);
            }
            None => self.jump_lt(i, n, top),
        }
        self.close_loop(step);
        self.patch_here(skip);
    }

    /// Whether nothing falls out of the code emitted since `start`: it ends
    /// in a terminator and no jump in it goes to its end. Only the body's
    /// own code counts: an empty body after a jump still falls through (the
    /// differential fuzzer found `if <constant true> { }` after a `match`
    /// running its `else`). And a body that ends in a nested `if` or
    /// `match` whose last arm is empty ends in that statement's own jump
    /// to its end, which is this body's end: control comes out of it
    /// (an `if c { if d { x = 1; } else { } } else { x = 9; }` ran the
    /// `else` after `x = 1`). A jump not yet aimed (`break`) counts as
    /// going to the end, which costs at most a jump that is never taken.
    pub(super) fn ends_in_terminator(&self, start: usize) -> bool {
        let end = self.code.len();
        end > start
            && self.code[end - 1].is_terminator()
            && !(start..end).any(|pc| flow::jump_targets(&self.code, pc).any(|t| t == end as i64))
    }

    /// `R[c] -= 1; if R[c] > 0 goto top`.
    pub(super) fn loop_back(&mut self, c: u8, top: usize) {
        let off = self.offset(self.code.len(), top);
        self.emit(Instr::LoopBack { c: Reg(c), off });
    }

    /// `Switch` on `x` (`switch.rs`): the table `(lo, n)`, the arms
    /// `bodies` in order, `cases` the (value, arm) pairs in source order,
    /// `default` the arm of every other value (`None`: past the arms).
    pub(super) fn switch(
        &mut self,
        x: &Expr,
        (lo, n): (i8, u8),
        cases: &[(i64, usize)],
        default: Option<usize>,
        bodies: &[&Block],
    ) {
        let mark = self.top;
        let v = self.expr_reg(x);
        self.emit(Instr::Switch {
            a: Reg(v),
            lo: Imm8(lo),
            n: Count(n),
        });
        self.release_to(mark);
        let arms = switch::entry_arms(lo, n, cases, default);
        let entries: Vec<usize> = arms
            .iter()
            .map(|_| self.emit_jump(|off| Instr::Jmp { off }))
            .collect();
        let mut ends = Vec::new();
        for (i, body) in bodies.iter().enumerate() {
            for (&e, _) in entries.iter().zip(&arms).filter(|(_, a)| **a == Some(i)) {
                self.patch_here(e);
            }
            let start = self.code.len();
            self.block(body);
            if i + 1 < bodies.len() && !self.ends_in_terminator(start) {
                ends.push(self.emit_jump(|off| Instr::Jmp { off }));
            }
        }
        for (&e, _) in entries.iter().zip(&arms).filter(|(_, a)| a.is_none()) {
            self.patch_here(e);
        }
        for e in ends {
            self.patch_here(e);
        }
    }

    /// `match`: the scrutinee once, then a `Switch` (`switch.rs`) or one
    /// test per variant, in order.
    pub(super) fn match_stmt(&mut self, scrutinee: &Expr, arms: &[MatchArm]) {
        let mut cases = Vec::new();
        let mut default = None;
        for (i, a) in arms.iter().enumerate() {
            for p in &a.patterns {
                match p {
                    Pattern::Wild(_) => default = Some(i),
                    Pattern::Variant(_, _, v) => cases.push((i64::from(v.get()), i)),
                }
            }
            if default.is_some() {
                break;
            }
        }
        let values: Vec<i64> = cases.iter().map(|c| c.0).collect();
        if let Some(table) = switch::table(&values) {
            let last = default.unwrap_or(arms.len() - 1);
            let bodies: Vec<&Block> = arms[..=last].iter().map(|a| &a.body).collect();
            self.switch(scrutinee, table, &cases, default, &bodies);
            return;
        }
        let v = self.expr_reg(scrutinee);
        let t = self.alloc(scrutinee.span);
        let k = self.alloc(scrutinee.span);
        let mut ends = Vec::new();
        for a in arms {
            let wild = a.patterns.iter().any(|p| matches!(p, Pattern::Wild(_)));
            // An arm with `_` takes every value: it tests nothing.
            let tests: Vec<u16> = a
                .patterns
                .iter()
                .filter_map(|p| match p {
                    Pattern::Variant(_, _, i) if !wild => Some(i.get()),
                    _ => None,
                })
                .collect();
            // Each variant but the last jumps to the arm when it matches;
            // the last jumps past it when it does not, a test `fuse.rs`
            // makes one `JmpNeImm` (as `if x == k`).
            let mut hits = Vec::new();
            let mut miss = None;
            for (n, &i) in tests.iter().enumerate() {
                match i8::try_from(i) {
                    Ok(imm) => self.emit(Instr::EqImm {
                        dst: Reg(t),
                        a: Reg(v),
                        imm: Imm8(imm),
                    }),
                    Err(_) => {
                        self.load_const(Const::Int(i.into()), k);
                        self.emit(Instr::EqI {
                            dst: Reg(t),
                            a: Reg(v),
                            b: Reg(k),
                        })
                    }
                };
                if n + 1 < tests.len() {
                    hits.push(self.emit(Instr::JmpIf {
                        cond: Reg(t),
                        off: Jump(0),
                    }));
                } else {
                    let j = self.emit(Instr::JmpIfNot {
                        cond: Reg(t),
                        off: Jump(0),
                    });
                    self.fusable.push((j, t as usize));
                    miss = Some(j);
                }
            }
            for h in hits {
                self.patch_here(h);
            }
            let start = self.code.len();
            self.block(&a.body);
            if !self.ends_in_terminator(start) {
                ends.push(self.emit_jump(|off| Instr::Jmp { off }));
            }
            if let Some(m) = miss {
                self.patch_here(m);
            }
            if wild {
                break;
            }
        }
        for e in ends {
            self.patch_here(e);
        }
    }
}
