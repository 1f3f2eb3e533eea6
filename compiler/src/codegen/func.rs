//! Lowering one body to register code.
//!
//! Registers: parameters first, then each `let` gets a register for the
//! life of its block; temporaries stack above the locals and are released
//! after each statement. Expressions compile *into* a destination register
//! (`expr_into`), and a local used as an operand is read in place
//! (`expr_reg`), so there are no redundant moves. Calls follow Lua: the
//! arguments go to consecutive registers at the top, the callee's frame
//! starts there, and the result comes back in the first of them.

use super::{ix16, ConstKey, ModuleGen};
use crate::ast::*;
use crate::diagnostic::{Code, Diagnostic};
use crate::span::Span;
use rpl_bytecode::instr::*;
use rpl_bytecode::module::{Func, FuncKind, Local};
use rpl_bytecode::Type;

mod cond;
mod expr;
mod place;
mod stmt;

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
    /// The debug information of the locals whose scope has ended, and of
    /// those still open (their `to` set when it ends).
    locals: Vec<Local>,
    open: Vec<usize>,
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
    /// The record locals held as their fields (`unpack.rs`): the local's
    /// number and the register of its first field.
    unpacked: Vec<(u32, u8)>,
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
            locals: Vec::new(),
            open: Vec::new(),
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
            unpacked: Vec::new(),
        };
        for (i, t) in params.iter().enumerate() {
            g.bind_local(i as u32, i as u8, *t, "");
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

    /// Names the parameters for the debugger (they were bound unnamed):
    /// in scope for the whole body.
    pub fn name_params<'n>(&mut self, names: impl IntoIterator<Item = &'n str>) {
        for (l, name) in self.locals.iter_mut().zip(names) {
            l.name = name.to_owned();
        }
    }

    /// `name` (empty for a parameter, named by [`FnGen::name_params`]) is
    /// local `id` in register `reg` from the next instruction on.
    fn bind_local(&mut self, id: u32, reg: u8, ty: Type, name: &str) {
        self.open.push(self.locals.len());
        self.locals.push(Local {
            name: name.to_owned(),
            reg: reg as u16,
            ty,
            from: self.code.len() as u32,
            to: u32::MAX,
        });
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
        let end = self.code.len() as u32;
        let locals = &mut self.locals;
        self.open.retain(|&i| {
            let l = &mut locals[i];
            let open = (l.reg as usize) < top;
            if !open {
                l.to = end;
            }
            open
        });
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
        let end = self.code.len() as u32;
        for &i in &self.open {
            self.locals[i].to = end;
        }
        // Unnamed parameters (none a program writes) and empty scopes are
        // nothing to show.
        self.locals.retain(|l| !l.name.is_empty() && l.from < l.to);
        super::fuse::fuse_branches(
            &mut self.code,
            &mut self.lines,
            &mut self.locals,
            &self.fusable,
        );
        super::step::thread_steps(&mut self.code, &mut self.lines, &mut self.locals);
        let f = Func {
            name: self.name,
            kind: self.kind,
            params: self.params,
            ret: self.ret,
            regs: super::ix16(self.max_top.max(1)),
            bound: 0,
            code: self.code,
            lines: self.lines,
            locals: self.locals,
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
        for (n, s) in b.stmts.iter().enumerate() {
            if !self.let_unpacked(s, &b.stmts[n + 1..]) {
                self.stmt(s);
            }
        }
        self.release_to(mark);
    }

    /// `let p = xs[i];` as one `Unpack` of the element's fields, if `rest`
    /// (the local's scope) reads `p` only by its fields (`unpack.rs`);
    /// whether it was.
    fn let_unpacked(&mut self, s: &Stmt, rest: &[Stmt]) -> bool {
        let StmtKind::Let {
            init, local, name, ..
        } = &s.kind
        else {
            return false;
        };
        let ExprKind::Index(list, ix) = &init.kind else {
            return false;
        };
        if !matches!(list.ty.get(), Type::List(_)) {
            return false;
        }
        let Some(fields) = self.unpack_fields(init.ty.get(), rest, local.get()) else {
            return false;
        };
        self.set_line(s.span);
        // The fields' registers first, then the list and the index in
        // temporaries above them, given back after.
        let base = self.top as u8;
        for _ in &fields {
            self.alloc(s.span);
        }
        let temps = self.top;
        let a = self.expr_reg(list);
        let i = self.expr_reg(ix);
        self.emit(Instr::Unpack {
            dst: Reg(base),
            a: Reg(a),
            i: Reg(i),
        });
        self.release_to(temps);
        self.bind_unpacked(local.get(), &name.name, base, &fields);
        true
    }

    /// The fields of record type `ty`, if a local `id` of it whose scope
    /// is `scope` can be held as them (`unpack.rs`).
    pub(super) fn unpack_fields(
        &self,
        ty: Type,
        scope: &[Stmt],
        id: u32,
    ) -> Option<Vec<(String, Type)>> {
        let Type::Record(r) = ty else { return None };
        let fields = match self.m.analysis.symbols.types.borrow().defs.get(r as usize) {
            Some(rpl_bytecode::TypeDef::Record { fields, .. }) => fields.clone(),
            _ => return None,
        };
        (!fields.is_empty()
            && fields.len() <= super::unpack::UNPACK_MOST
            && super::unpack::fields_only(scope, id))
        .then_some(fields)
    }

    /// Binds local `id` (`name`) as its `fields` in the registers from
    /// `base`: each a debug local of its own, `name.field`.
    pub(super) fn bind_unpacked(
        &mut self,
        id: u32,
        name: &str,
        base: u8,
        fields: &[(String, Type)],
    ) {
        for (k, (field, ty)) in fields.iter().enumerate() {
            let reg = base + k as u8;
            self.open.push(self.locals.len());
            self.locals.push(Local {
                name: format!("{name}.{field}"),
                reg: reg as u16,
                ty: *ty,
                from: self.code.len() as u32,
                to: u32::MAX,
            });
            self.reg_ty[reg as usize] = *ty;
            self.is_local[reg as usize] = true;
        }
        self.unpacked.push((id, base));
    }

    /// The register of field `i` of local `id`, if it is held as its
    /// fields.
    fn unpacked_field(&self, e: &Expr, i: u8) -> Option<u8> {
        let ExprKind::Name(_, r) = &e.kind else {
            return None;
        };
        let NameRef::Local(id) = r.get() else {
            return None;
        };
        let &(_, base) = self.unpacked.iter().rev().find(|u| u.0 == id)?;
        Some(base + i)
    }
}
