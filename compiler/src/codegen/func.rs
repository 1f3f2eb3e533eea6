//! Lowering one body to register code.
//!
//! Registers: parameters first, then each `let` gets a register for the
//! life of its block; temporaries stack above the locals and are released
//! after each statement. Expressions compile *into* a destination register
//! (`expr_into`), and a local used as an operand is read in place
//! (`expr_reg`), so there are no redundant moves. Calls follow Lua: the
//! arguments go to consecutive registers at the top, the callee's frame
//! starts there, and the result comes back in the first of them.

use super::fold::fold;
use super::switch;
use super::{ix16, ConstKey, ModuleGen};
use crate::ast::*;
use crate::diagnostic::{Code, Diagnostic};
use crate::span::Span;
use rpl_bytecode::flow;
use rpl_bytecode::instr::*;
use rpl_bytecode::module::{Const, Func, FuncKind};
use rpl_bytecode::Type;

/// The most registers a frame may use (operands are 8-bit).
const MAX_REGS: usize = 256;

struct Loop {
    breaks: Vec<usize>,
    continues: Vec<usize>,
}

/// One step from a value into a part of it, as written.
#[derive(Clone, Copy)]
enum Step<'e> {
    Field(u8),
    Index(&'e Expr),
}

/// A step with its index computed into a register.
#[derive(Clone, Copy)]
enum StepReg {
    Field(u8),
    Index(u8),
}

/// A place's value loaded for writing: `regs[0]` the root (a local's own
/// register, or a global loaded into a temporary), each next register the
/// part one step in.
struct OpenPlace {
    root: Option<GlobalIdx>,
    regs: Vec<u8>,
    steps: Vec<StepReg>,
}

impl OpenPlace {
    fn leaf(&self) -> u8 {
        self.regs.last().copied().unwrap_or(0)
    }
}

pub(super) struct FnGen<'m, 'a> {
    pub m: &'m mut ModuleGen<'a>,
    name: String,
    kind: FuncKind,
    params: Vec<Type>,
    ret: Type,
    code: Vec<Instr>,
    lines: Vec<(u32, u32)>,
    line: u32,
    /// Register of each local, by sema's local number.
    local_regs: Vec<Option<u8>>,
    /// Which registers hold locals (not temporaries).
    is_local: [bool; MAX_REGS],
    /// The static type of each local's register.
    reg_ty: [Type; MAX_REGS],
    /// The first free register.
    top: usize,
    max_top: usize,
    loops: Vec<Loop>,
    /// For detectors: the event `fire` makes occur.
    pub fire_event: u16,
    /// Whether the code must have a static bound, so that its loops are
    /// the bounded kind (`LoopInit` … `LoopBack`).
    pub bounded: bool,
    /// The first error, if the body does not fit the format.
    pub error: Option<Diagnostic>,
    /// Conditional jumps to fuse with their compare once laid out
    /// (`fuse.rs`): the pc of each, and the first register of its
    /// condition's temporaries.
    fusable: Vec<(usize, usize)>,
    /// The constants the outermost loop being compiled keeps in registers
    /// (`hoist.rs`), and their registers.
    hoisted: Vec<(ConstKey, u8)>,
}

impl<'m, 'a> FnGen<'m, 'a> {
    pub fn new(
        m: &'m mut ModuleGen<'a>,
        name: String,
        kind: FuncKind,
        params: &[Type],
        ret: Type,
    ) -> Self {
        let mut g = FnGen {
            m,
            name,
            kind,
            params: params.to_vec(),
            ret,
            code: Vec::new(),
            lines: Vec::new(),
            line: 0,
            local_regs: Vec::new(),
            is_local: [false; MAX_REGS],
            reg_ty: [Type::Unit; MAX_REGS],
            top: 0,
            max_top: 0,
            loops: Vec::new(),
            fire_event: 0,
            bounded: kind.is_bounded(),
            error: None,
            fusable: Vec::new(),
            hoisted: Vec::new(),
        };
        for (i, t) in params.iter().enumerate() {
            g.bind_local(i as u32, i as u8, *t);
            g.top = i + 1;
        }
        g.max_top = g.top;
        g
    }

    /// A name sema should have resolved and did not: a bug in the
    /// compiler, reported as such rather than compiled to a wrong index.
    fn unresolved(&mut self, name: &Ident) {
        if self.error.is_none() {
            self.error = Some(Diagnostic::error(
                Code::Internal,
                name.span,
                format!(
                    "internal error: `{}` was not resolved; please report it",
                    name.name
                ),
            ));
        }
    }

    /// Something sema should have refused and did not: a compiler bug,
    /// reported as such.
    fn internal(&mut self, span: Span, what: String) {
        if self.error.is_none() {
            self.error = Some(Diagnostic::error(
                Code::Internal,
                span,
                format!("internal error: {what} passed the checks; please report it"),
            ));
        }
    }

    fn fail(&mut self, span: Span, msg: String) {
        if self.error.is_none() {
            self.error = Some(
                Diagnostic::error(Code::TooLarge, span, msg)
                    .with_help("split the body into smaller functions"),
            );
        }
    }

    fn bind_local(&mut self, id: u32, reg: u8, ty: Type) {
        self.reg_ty[reg as usize] = ty;
        let i = id as usize;
        if self.local_regs.len() <= i {
            self.local_regs.resize(i + 1, None);
        }
        self.local_regs[i] = Some(reg);
        self.is_local[reg as usize] = true;
    }

    fn alloc(&mut self, span: Span) -> u8 {
        if self.top >= MAX_REGS {
            self.m.out_of_registers |= self.m.hoist;
            self.fail(
                span,
                format!("`{}` needs more than {MAX_REGS} registers", self.name),
            );
            return (MAX_REGS - 1) as u8;
        }
        let r = self.top as u8;
        self.top += 1;
        self.max_top = self.max_top.max(self.top);
        r
    }

    fn release_to(&mut self, top: usize) {
        for r in top..self.top.min(MAX_REGS) {
            self.is_local[r] = false;
        }
        self.top = top;
    }

    fn set_line(&mut self, span: Span) {
        self.line = self.m.line_of(span);
    }

    fn emit(&mut self, i: Instr) -> usize {
        let pc = self.code.len();
        if self.lines.last().is_none_or(|&(_, l)| l != self.line) {
            self.lines.push((pc as u32, self.line));
        }
        self.code.push(i);
        pc
    }

    /// A forward jump to patch later.
    fn emit_jump(&mut self, make: fn(Jump) -> Instr) -> usize {
        self.emit(make(Jump(0)))
    }

    fn offset(&mut self, from: usize, to: usize) -> Jump {
        let off = to as i64 - (from as i64 + 1);
        match i16::try_from(off) {
            Ok(o) => Jump(o),
            Err(_) => {
                self.fail(
                    Span::default(),
                    format!(
                        "a jump in `{}` is longer than 32767 instructions",
                        self.name
                    ),
                );
                Jump(0)
            }
        }
    }

    /// Points the jump at `at` to the next instruction.
    fn patch_here(&mut self, at: usize) {
        let here = self.code.len();
        self.patch(at, here);
    }

    fn patch(&mut self, at: usize, to: usize) {
        let off = self.offset(at, to);
        let i = self.code[at];
        self.code[at] = i.with_jump_offset(off.0 as i32).unwrap_or(i);
    }

    pub fn finish(mut self) -> (Func, Option<Diagnostic>, u16) {
        // Whatever falls off the end returns, and so does a jump to the end.
        let len = self.code.len() as i64;
        let jumps_to_end = self.code.iter().enumerate().any(|(pc, i)| {
            i.jump_offset()
                .is_some_and(|off| pc as i64 + 1 + off as i64 == len)
        });
        if jumps_to_end || self.code.last().is_none_or(|i| !i.is_terminator()) {
            self.ret_default();
        }
        super::fuse::fuse_branches(&mut self.code, &mut self.lines, &self.fusable);
        super::step::thread_steps(&mut self.code, &mut self.lines);
        let f = Func {
            name: self.name,
            kind: self.kind,
            params: self.params,
            ret: self.ret,
            regs: super::ix16(self.max_top.max(1)),
            bound: 0,
            code: self.code,
            lines: self.lines,
        };
        (f, self.error, self.fire_event)
    }

    /// The return at the end of a body: a handler reports that its guard
    /// passed; everything else returns nothing.
    fn ret_default(&mut self) {
        if self.kind == FuncKind::Handler {
            let t = self.alloc(Span::default());
            self.emit(Instr::LoadI {
                dst: Reg(t),
                imm: Imm16(1),
            });
            self.emit(Instr::Ret { src: Reg(t) });
            self.release_to(t as usize);
        } else {
            self.emit(Instr::RetNone {});
        }
    }

    // ---------------------------------------------------------------- bodies

    /// A handler: parameters are the bindings; a failed guard returns 0.
    pub fn handler(&mut self, h: &Handler) {
        if let Some(g) = &h.guard {
            self.set_line(g.span);
            let mark = self.top;
            let r = self.expr_reg(g);
            let pass = self.emit(Instr::JmpIf {
                cond: Reg(r),
                off: Jump(0),
            });
            self.release_to(mark);
            let t = self.alloc(g.span);
            self.emit(Instr::LoadI {
                dst: Reg(t),
                imm: Imm16(0),
            });
            self.emit(Instr::Ret { src: Reg(t) });
            self.release_to(mark);
            self.patch_here(pass);
        }
        self.block(&h.body);
    }

    pub fn block(&mut self, b: &Block) {
        let mark = self.top;
        for s in &b.stmts {
            self.stmt(s);
        }
        self.release_to(mark);
    }

    fn stmt(&mut self, s: &Stmt) {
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
        for (key, c) in super::hoist::loop_constants(s, &is_async) {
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

    fn stmt_here(&mut self, s: &Stmt) {
        self.set_line(s.span);
        let mark = self.top;
        match &s.kind {
            StmtKind::Let { init, local, .. } => {
                let r = self.alloc(s.span);
                self.expr_into(init, r);
                self.bind_local(local.get(), r, init.ty.get());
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
                start,
                end,
                body,
                local,
                ..
            } if self.bounded => {
                // A constant range (sema checked it): the trip count is
                // static, and the loop is the kind bounded code may run.
                let syms = &self.m.analysis.symbols;
                let trips = crate::sema::realtime::static_trips(syms, start, end).unwrap_or(0);
                let i = self.alloc(s.span);
                self.expr_into(start, i);
                self.bind_local(local.get(), i, Type::Int);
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
                list, body, local, ..
            } => self.for_each(list, body, local.get(), s.span),
            StmtKind::Match { scrutinee, arms } => self.match_stmt(scrutinee, arms),
            StmtKind::For {
                start,
                end,
                body,
                local,
                ..
            } => {
                let i = self.alloc(s.span);
                self.expr_into(start, i);
                let n = self.alloc(s.span);
                self.expr_into(end, n);
                self.bind_local(local.get(), i, Type::Int);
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
                self.emit(Instr::WaitTick {});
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
                let e = ix16(e);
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
                args,
                id,
            } => {
                let Some(b) = id.get() else {
                    return self.unresolved(behaviour);
                };
                let b = BehaviourIdx(ix16(b));
                match op {
                    BehaviourOp::Join => {
                        let base = self.args(args, s.span);
                        self.emit(Instr::Join { b, base: Reg(base) });
                    }
                    BehaviourOp::Suspend => {
                        self.emit(Instr::Suspend { b });
                    }
                    BehaviourOp::Resume => {
                        self.emit(Instr::Resume { b });
                    }
                    BehaviourOp::Quit => {
                        self.emit(Instr::Quit { b });
                    }
                    BehaviourOp::Restart => {
                        let base = self.args(args, s.span);
                        self.emit(Instr::Restart { b, base: Reg(base) });
                    }
                }
            }
            StmtKind::Handler(_) | StmtKind::Error => {}
        }
        self.release_to(mark);
    }

    /// Compiles a loop's body with its `break`s and `continue`s recorded;
    /// [`FnGen::close_loop`] patches them.
    fn loop_body(&mut self, body: &Block) {
        self.loops.push(Loop {
            breaks: Vec::new(),
            continues: Vec::new(),
        });
        self.block(body);
    }

    fn close_loop(&mut self, continue_to: usize) {
        let Some(l) = self.loops.pop() else { return };
        for c in l.continues {
            self.patch(c, continue_to);
        }
        for b in l.breaks {
            self.patch_here(b);
        }
    }

    fn assign(&mut self, op: AssignOp, target: &Expr, value: &Expr, span: Span) {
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
    fn top_value(&mut self, value: &Expr, now: bool) -> u8 {
        let t = self.alloc(value.span);
        if now {
            self.expr_into(value, t);
        }
        t
    }

    fn assign_name(&mut self, bin: Option<BinaryOp>, target: NameRef, value: &Expr, span: Span) {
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
                let gt = self.m.global_type(g);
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
    fn open_place(&mut self, place: &Expr) -> Option<OpenPlace> {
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

    fn close_place(&mut self, p: OpenPlace) {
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

    fn step_reg(&mut self, st: Step) -> StepReg {
        match st {
            Step::Field(i) => StepReg::Field(i),
            Step::Index(ix) => {
                let t = self.alloc(ix.span);
                self.expr_into(ix, t);
                StepReg::Index(t)
            }
        }
    }

    fn read_step(&mut self, dst: u8, from: u8, st: StepReg) {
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

    fn write_step(&mut self, into: u8, st: StepReg, src: u8) {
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

    /// `for x in xs`: over a snapshot of the list (a value), by index. In
    /// bounded code the loop runs at most the list type's capacity.
    fn for_each(&mut self, list: &Expr, body: &Block, local: u32, span: Span) {
        let table = self.m.analysis.symbols.types.borrow();
        let Some((elem, cap)) = table.elem(list.ty.get()) else {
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
        let x = self.alloc(span);
        self.bind_local(local, x, elem);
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
        self.emit(Instr::Index {
            dst: Reg(x),
            a: Reg(xs),
            i: Reg(i),
        });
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
    fn ends_in_terminator(&self, start: usize) -> bool {
        let end = self.code.len();
        end > start
            && self.code[end - 1].is_terminator()
            && !(start..end).any(|pc| flow::jump_targets(&self.code, pc).any(|t| t == end as i64))
    }

    /// `R[c] -= 1; if R[c] > 0 goto top`.
    fn loop_back(&mut self, c: u8, top: usize) {
        let off = self.offset(self.code.len(), top);
        self.emit(Instr::LoopBack { c: Reg(c), off });
    }

    /// `Switch` on `x` (`switch.rs`): the table `(lo, n)`, the arms
    /// `bodies` in order, `cases` the (value, arm) pairs in source order,
    /// `default` the arm of every other value (`None`: past the arms).
    fn switch(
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
    fn match_stmt(&mut self, scrutinee: &Expr, arms: &[MatchArm]) {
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

    /// `x op= value` on register `x` of type `xt`.
    fn compound(&mut self, op: BinaryOp, x: u8, xt: Type, value: &Expr) {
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

    /// The register holding `e`: a local's own register, or a new temporary.
    fn expr_reg(&mut self, e: &Expr) -> u8 {
        if let ExprKind::Name(_, r) = &e.kind {
            if let NameRef::Local(id) = r.get() {
                if let Some(reg) = self.local_regs.get(id as usize).copied().flatten() {
                    return reg;
                }
            }
        }
        if !self.hoisted.is_empty() {
            if let Some(c) = fold(e) {
                let k = ConstKey::of(&c);
                if let Some(&(_, r)) = self.hoisted.iter().find(|h| h.0 == k) {
                    return r;
                }
            }
        }
        let t = self.alloc(e.span);
        self.expr_into(e, t);
        t
    }

    fn load_const(&mut self, c: Const, dst: u8) {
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
    fn within(&mut self, call: &Expr, deadline: &Expr, fallback: Option<&Expr>, dst: u8) {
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
    fn binary_op(&mut self, op: BinaryOp, ta: Type, tb: Type, dst: u8, a: u8, b: u8) {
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

    /// Puts `args` in consecutive fresh registers; returns the first.
    fn args(&mut self, args: &[Expr], span: Span) -> u8 {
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

    fn call(&mut self, e: &Expr, args: &[Expr], target: CallTarget, dst: u8) {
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
                let info = &self.m.analysis.symbols.externs[x as usize];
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

    /// Tests `cond` and jumps when it is `when`: returns the jumps to
    /// patch to where control then goes; otherwise control falls through.
    /// `&&`, `||` and `!` become jumps (short-circuit, the operands tested
    /// in order, as their values would be computed), so that each
    /// comparison at the leaves is a compare and a jump that `fuse.rs`
    /// makes one instruction where it knows the form. A constant
    /// condition is one `Jmp` or nothing.
    fn cond_jumps(&mut self, cond: &Expr, when: bool) -> Vec<usize> {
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
    fn cond_jump_true(&mut self, cond: &Expr, target: usize) {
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
    fn jump_lt(&mut self, a: u8, b: u8, target: usize) {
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

/// `b` as the immediate of `a + imm` (or `a - b` as `a + -b`), if it fits.
fn small_int(b: &Expr, op: BinaryOp) -> Option<i8> {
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
fn global_of(e: &Expr) -> Option<GlobalIdx> {
    match &e.kind {
        ExprKind::Name(_, r) => match r.get() {
            NameRef::Global(g) => Some(GlobalIdx(super::ix16(g))),
            _ => None,
        },
        _ => None,
    }
}
