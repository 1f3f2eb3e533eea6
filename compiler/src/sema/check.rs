//! The body checker: name resolution inside bodies, static types with local
//! inference, arity, and where each construct may appear.
//!
//! Integer literals adapt to a `float` context (`battery < 0`, `x * 2`), so
//! a robot engineer need not write `0.0`; no other conversion is implicit.

use super::symbols::Symbols;
use crate::ast::*;
use crate::diagnostic::{Code, Diagnostic};
use crate::span::Span;
use crate::suggest::did_you_mean;
use rpl_bytecode::Type;
use rpl_stdlib::{overloads, Params};

/// The kind of body being checked; it decides which statements may appear.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BodyKind {
    /// A script function returning the given type.
    Function(Type),
    /// A behaviour's main body: the only place that may `wait` or call
    /// async externs.
    Behaviour,
    /// An `on suspend/resume/quit` hook.
    Hook,
    /// A SensorEvent detector of the given event.
    Detector(u32),
    /// A rule's body or a nested handler's body.
    Rule,
    /// A global initializer.
    GlobalInit,
}

impl BodyKind {
    fn name(self) -> &'static str {
        match self {
            BodyKind::Function(_) => "a function",
            BodyKind::Behaviour => "a behaviour",
            BodyKind::Hook => "a hook",
            BodyKind::Detector(_) => "a detector",
            BodyKind::Rule => "a rule",
            BodyKind::GlobalInit => "a global initializer",
        }
    }
}

struct Local {
    name: String,
    id: u32,
    ty: Type,
    assignable: bool,
    /// Where its name is declared.
    at: Span,
}

/// Checks one body. Locals are numbered from 0 in order of appearance;
/// parameters (or bindings) come first.
pub struct BodyChecker<'a> {
    syms: &'a Symbols,
    globals: &'a [Type],
    diags: &'a mut Vec<Diagnostic>,
    kind: BodyKind,
    /// In a global's initial value: that global, so that only constants
    /// declared before it are read.
    pub init_of: Option<u32>,
    scopes: Vec<Vec<Local>>,
    next_local: u32,
    loop_depth: u32,
    /// In a nested handler: the names the bodies around it bind, which it
    /// does not see (it runs later, when its event comes).
    pub outer: Vec<String>,
    /// Every local's declaration and use: what an editor's definition,
    /// references and rename of a local are (`Analysis::locals`).
    pub refs: Vec<LocalUse>,
}

/// A local's name where it is declared or used.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalUse {
    /// The name's bytes.
    pub at: Span,
    /// Its declaration's name (`at` itself at the declaration).
    pub decl: Span,
    /// Its type.
    pub ty: Type,
}

impl<'a> BodyChecker<'a> {
    pub fn new(
        syms: &'a Symbols,
        globals: &'a [Type],
        diags: &'a mut Vec<Diagnostic>,
        kind: BodyKind,
    ) -> Self {
        BodyChecker {
            syms,
            globals,
            diags,
            kind,
            init_of: None,
            scopes: vec![Vec::new()],
            next_local: 0,
            loop_depth: 0,
            outer: Vec::new(),
            refs: Vec::new(),
        }
    }

    /// Declares a parameter or binding named at `at`; `_` takes a slot but
    /// no name.
    pub fn param(&mut self, name: &str, at: Span, ty: Type) -> u32 {
        self.declare(name, at, ty, false)
    }

    /// The number of local slots the body needs.
    pub fn locals(&self) -> u32 {
        self.next_local
    }

    fn declare(&mut self, name: &str, at: Span, ty: Type, assignable: bool) -> u32 {
        let id = self.next_local;
        self.next_local += 1;
        if name != "_" {
            self.refs.push(LocalUse { at, decl: at, ty });
            self.scopes.last_mut().expect("scope").push(Local {
                name: name.to_owned(),
                id,
                ty,
                assignable,
                at,
            });
        }
        id
    }

    fn err(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    /// The local `id` names, if any; the use is recorded in `refs`.
    fn lookup_local(&mut self, id: &Ident) -> Option<&Local> {
        let l = self
            .scopes
            .iter()
            .rev()
            .flat_map(|s| s.iter().rev())
            .find(|l| l.name == id.name)?;
        self.refs.push(LocalUse {
            at: id.span,
            decl: l.at,
            ty: l.ty,
        });
        Some(l)
    }

    // ------------------------------------------------------------ statements

    pub fn block(&mut self, b: &Block) {
        self.scopes.push(Vec::new());
        for s in &b.stmts {
            self.stmt(s);
        }
        self.scopes.pop();
    }

    fn stmt(&mut self, s: &Stmt) {
        match &s.kind {
            StmtKind::Let {
                name,
                ty,
                init,
                local,
            } => {
                let want = ty
                    .as_ref()
                    .and_then(|t| super::symbols::resolve_type(t, self.syms, self.diags));
                let got = match (want, ty) {
                    (Some(w), _) => self.expect(init, w),
                    (None, None) => self.value(init, None),
                    // The annotation was wrong (and reported): checking the
                    // value against a guess would only add errors.
                    (None, Some(_)) => None,
                };
                let t = want.or(got).unwrap_or(Type::Int);
                local.set(self.declare(&name.name, name.span, t, true));
            }
            StmtKind::Assign { target, op, value } => self.assign(target, *op, value),
            StmtKind::Expr(e) => {
                self.expr(e, None);
            }
            StmtKind::If { arms, els } => {
                for (cond, body) in arms {
                    self.cond(cond);
                    self.block(body);
                }
                if let Some(b) = els {
                    self.block(b);
                }
            }
            StmtKind::While { cond, body } => {
                self.cond(cond);
                self.loop_body(body);
            }
            StmtKind::Loop(body) => self.loop_body(body),
            StmtKind::For {
                var,
                start,
                end,
                body,
                local,
            } => {
                self.expect(start, Type::Int);
                self.expect(end, Type::Int);
                self.scopes.push(Vec::new());
                local.set(self.declare(&var.name, var.span, Type::Int, false));
                self.loop_body(body);
                self.scopes.pop();
            }
            StmtKind::ForEach {
                var,
                list,
                body,
                local,
            } => {
                let elem = match self.value(list, None) {
                    Some(t) => match self.syms.types.borrow().elem(t) {
                        Some((e, _)) => Some(e),
                        None => {
                            let shown = self.tn(t);
                            self.err(
                                Diagnostic::error(
                                    Code::TypeMismatch,
                                    list.span,
                                    format!(
                                        "`for … in` goes over a list or a range, not `{shown}`"
                                    ),
                                )
                                .with_help("write `for i in 0..n` for a range"),
                            );
                            None
                        }
                    },
                    None => None,
                };
                self.scopes.push(Vec::new());
                local.set(self.declare(&var.name, var.span, elem.unwrap_or(Type::Int), false));
                self.loop_body(body);
                self.scopes.pop();
            }
            StmtKind::Match { scrutinee, arms } => self.match_stmt(s.span, scrutinee, arms),
            StmtKind::Break | StmtKind::Continue => {
                if self.loop_depth == 0 {
                    self.err(Diagnostic::error(
                        Code::BreakOutsideLoop,
                        s.span,
                        "`break` and `continue` belong inside a loop",
                    ));
                }
            }
            StmtKind::Return(value) => self.ret(s.span, value.as_ref()),
            StmtKind::Wait(d) => {
                self.only_in_behaviour(s.span, "wait");
                self.expect(d, Type::Duration);
            }
            StmtKind::WaitUntil(c, each) => {
                self.only_in_behaviour(s.span, "wait until");
                self.cond(c);
                if let Some(each) = each {
                    self.stmt(each);
                }
            }
            StmtKind::Emit { event, args, id } => {
                if matches!(self.kind, BodyKind::Detector(_) | BodyKind::Function(_)) {
                    let help = if matches!(self.kind, BodyKind::Detector(_)) {
                        "a detector makes its own event occur with `fire(...)`"
                    } else {
                        "emit from the behaviour, hook or rule that calls this function"
                    };
                    self.err(
                        Diagnostic::error(
                            Code::EmitInDetector,
                            s.span,
                            format!("`emit` is not allowed in {}", self.kind.name()),
                        )
                        .with_help(help),
                    );
                }
                match self.syms.expect_event(event, self.diags) {
                    Some(ev) => {
                        id.set(Some(ev));
                        if ev == rpl_bytecode::module::FAULT_EVENT {
                            self.err(
                                Diagnostic::error(
                                    Code::EmitFault,
                                    s.span,
                                    "`@Fault` is raised only by the runtime, when something faults",
                                )
                                .with_help(
                                    "declare an event of your own for the condition, and emit that",
                                ),
                            );
                        }
                        self.event_values(ev, args, s.span, "emit")
                    }
                    None => self.args_unchecked(args),
                }
            }
            StmtKind::Fire(args) => match self.kind {
                BodyKind::Detector(ev) => self.event_values(ev, args, s.span, "fire"),
                _ => {
                    self.err(
                        Diagnostic::error(
                            Code::FireOutsideDetector,
                            s.span,
                            format!("`fire` is not allowed in {}", self.kind.name()),
                        )
                        .with_help("only a SensorEvent's detector fires its event; use `emit Event(...)` here"),
                    );
                    self.args_unchecked(args);
                }
            },
            StmtKind::When { cond, body } => {
                if !matches!(self.kind, BodyKind::Detector(_)) {
                    self.err(
                        Diagnostic::error(
                            Code::WhenOutsideDetector,
                            s.span,
                            format!("`when` is not allowed in {}", self.kind.name()),
                        )
                        .with_help("`when` is edge-triggered detector code; use `if` here"),
                    );
                }
                self.cond(cond);
                self.block(body);
            }
            StmtKind::Op {
                op,
                behaviour,
                args,
                id,
            } => {
                if self.kind != BodyKind::Rule {
                    self.err(
                        Diagnostic::error(
                            Code::OpOutsideRule,
                            s.span,
                            format!("`{}` is not allowed in {}", op.name(), self.kind.name()),
                        )
                        .with_help("behaviour operations belong in an EventRule; emit an event and handle it in a rule"),
                    );
                }
                let Some(b) = self.syms.expect_behaviour(behaviour, self.diags) else {
                    self.args_unchecked(args);
                    return;
                };
                id.set(Some(b));
                let params = &self.syms.behaviours[b as usize].params;
                if matches!(op, BehaviourOp::Join | BehaviourOp::Restart) {
                    if args.len() != params.len() {
                        self.err(Diagnostic::error(
                            Code::BehaviourArity,
                            s.span,
                            format!(
                                "`${}` takes {} argument{}, but {} {} given",
                                behaviour.name,
                                params.len(),
                                plural(params.len()),
                                args.len(),
                                was_were(args.len())
                            ),
                        ));
                    }
                    for (a, p) in args.iter().zip(params.iter()) {
                        self.expect(a, p.1);
                    }
                    self.args_unchecked(args.get(params.len()..).unwrap_or(&[]));
                } else if !args.is_empty() {
                    self.err(Diagnostic::error(
                        Code::BehaviourArity,
                        s.span,
                        format!("`{}` takes no arguments", op.name()),
                    ));
                    self.args_unchecked(args);
                }
            }
            StmtKind::Handler(h) => {
                if self.kind != BodyKind::Rule {
                    self.err(Diagnostic::error(
                        Code::HandlerOutsideRule,
                        h.event.span,
                        format!("an event handler is not allowed in {}", self.kind.name()),
                    ));
                }
                // Nested handler bodies are separate bodies, checked by the
                // rule pass (`super::check_handler`).
            }
            StmtKind::Error => {}
        }
    }

    fn loop_body(&mut self, body: &Block) {
        self.loop_depth += 1;
        self.block(body);
        self.loop_depth -= 1;
    }

    fn only_in_behaviour(&mut self, span: Span, what: &str) {
        if self.kind != BodyKind::Behaviour {
            self.err(
                Diagnostic::error(
                    Code::WaitOutsideBehaviour,
                    span,
                    format!("`{what}` is not allowed in {}", self.kind.name()),
                )
                .with_help("only a behaviour's body may wait; detectors, hooks, rules and functions run to completion"),
            );
        }
    }

    fn ret(&mut self, span: Span, value: Option<&Expr>) {
        match (self.kind, value) {
            (BodyKind::Function(want), Some(v)) => {
                if want == Type::Unit {
                    self.err(
                        Diagnostic::error(
                            Code::TypeMismatch,
                            v.span,
                            "this function returns nothing, but `return` has a value",
                        )
                        .with_help("declare the result type: `fn name(...) -> type`"),
                    );
                    self.expr(v, None);
                } else {
                    self.expect(v, want);
                }
            }
            (BodyKind::Function(want), None) if want != Type::Unit => {
                self.err(Diagnostic::error(
                    Code::TypeMismatch,
                    span,
                    format!("`return` needs a value of type `{want}`"),
                ));
            }
            (_, Some(v)) if !matches!(self.kind, BodyKind::Function(_)) => {
                self.err(
                    Diagnostic::error(
                        Code::ReturnOutsideFn,
                        v.span,
                        format!("`return` with a value in {}", self.kind.name()),
                    )
                    .with_help("`return;` ends the body; only functions return values"),
                );
                self.expr(v, None);
            }
            _ => {}
        }
    }

    /// The type of a place that may be written (`x`, `p.x`, `xs[i].y`),
    /// resolving its names; reports a read-only root or a non-place.
    fn place(&mut self, target: &Expr) -> Option<Type> {
        let t = match &target.kind {
            ExprKind::Name(id, cell) => {
                let (r, ty) = self.place_root(id);
                cell.set(r);
                ty?
            }
            ExprKind::Field(base, f, index) => {
                let bt = self.place(base)?;
                self.field_of(bt, f, index)?
            }
            ExprKind::Index(base, i) => {
                let bt = self.place(base)?;
                self.expect(i, Type::Int);
                self.elem_of(bt, target.span, "`[]`")?
            }
            _ => {
                self.err(Diagnostic::error(
                    Code::NotAssignable,
                    target.span,
                    "this can't be assigned to: only a variable, a field or a list element can",
                ));
                self.value(target, None);
                return None;
            }
        };
        target.ty.set(t);
        Some(t)
    }

    /// The root name of a place, and its type if it may be written.
    fn place_root(&mut self, target: &Ident) -> (NameRef, Option<Type>) {
        if let Some(l) = self.lookup_local(target) {
            if !l.assignable {
                let (id, ty) = (l.id, l.ty);
                self.err(Diagnostic::error(
                    Code::NotAssignable,
                    target.span,
                    format!("cannot assign to `{}`: parameters, bindings and loop variables are read-only", target.name),
                ).with_help(format!("copy it first: `let {0}2 = {0};`", target.name)));
                (NameRef::Local(id), Some(ty))
            } else {
                (NameRef::Local(l.id), Some(l.ty))
            }
        } else if let Some(g) = self.syms.global(&target.name) {
            if self.syms.globals[g as usize].is_const {
                self.err(
                    Diagnostic::error(
                        Code::NotAssignable,
                        target.span,
                        format!("cannot assign to constant `{}`", target.name),
                    )
                    .with_help("declare it with `var` to change it"),
                );
            }
            (NameRef::Global(g), Some(self.globals[g as usize]))
        } else if let Some(sn) = self.syms.sensor(&target.name) {
            self.err(
                Diagnostic::error(
                    Code::NotAssignable,
                    target.span,
                    format!(
                        "cannot assign to sensor `{}`: sensors are inputs, latched by the host",
                        target.name
                    ),
                )
                .with_help("keep derived state in a `var`"),
            );
            (NameRef::Sensor(sn), None)
        } else if let Some(c) = rpl_stdlib::constant(&target.name) {
            self.err(Diagnostic::error(
                Code::NotAssignable,
                target.span,
                format!(
                    "cannot assign to `{}`: it is the standard library's constant",
                    target.name
                ),
            ));
            (NameRef::Builtin(c), None)
        } else {
            self.unknown_name(target);
            (NameRef::Unresolved, None)
        }
    }

    fn assign(&mut self, target: &Expr, op: AssignOp, value: &Expr) {
        let Some(ty) = self.place(target) else {
            self.value(value, None);
            return;
        };
        let bop = match op {
            AssignOp::Set => {
                self.expect(value, ty);
                return;
            }
            AssignOp::Add => BinaryOp::Add,
            AssignOp::Sub => BinaryOp::Sub,
            AssignOp::Mul => BinaryOp::Mul,
            AssignOp::Div => BinaryOp::Div,
        };
        let Some(vt) = self.value(value, Some(ty)) else {
            return;
        };
        match binary_type(bop, ty, vt) {
            Some(t) if t == ty => {}
            _ => {
                let (a, b) = (self.tn(ty), self.tn(vt));
                self.err(Diagnostic::error(
                    Code::BadOperands,
                    value.span,
                    format!(
                        "`{}=` cannot combine `{a}` with `{b}` into `{a}`",
                        bop.symbol()
                    ),
                ))
            }
        }
    }

    /// How a type is written, records and lists included.
    fn tn(&self, t: Type) -> String {
        self.syms.types.borrow().name(t)
    }

    /// The type of field `f` of a value of type `t`; sets its position.
    fn field_of(&mut self, t: Type, f: &Ident, index: &std::cell::Cell<u8>) -> Option<Type> {
        let table = self.syms.types.borrow();
        let Some(fields) = table.fields(t) else {
            let shown = table.name(t);
            drop(table);
            self.err(Diagnostic::error(
                Code::UnknownField,
                f.span,
                format!(
                    "`{shown}` has no fields: `.{}` reads a record's field",
                    f.name
                ),
            ));
            return None;
        };
        if let Some(i) = fields.iter().position(|x| x.0 == f.name) {
            index.set(i as u8);
            return Some(fields[i].1);
        }
        let mut d = Diagnostic::error(
            Code::UnknownField,
            f.span,
            format!("`{}` has no field `{}`", table.name(t), f.name),
        );
        let names: Vec<&str> = fields.iter().map(|x| x.0.as_str()).collect();
        d = match did_you_mean(&f.name, names.iter().copied()) {
            Some(c) => d.with_help(format!("did you mean `{c}`?")),
            None => d.with_help(format!("its fields are {}", names.join(", "))),
        };
        drop(table);
        self.err(d);
        None
    }

    /// The element type of a list of type `t`.
    fn elem_of(&mut self, t: Type, span: Span, what: &str) -> Option<Type> {
        let found = self.syms.types.borrow().elem(t);
        match found {
            Some((e, _)) => Some(e),
            None => {
                let shown = self.tn(t);
                self.err(Diagnostic::error(
                    Code::BadOperands,
                    span,
                    format!("{what} works on a list, not on `{shown}`"),
                ));
                None
            }
        }
    }

    fn match_stmt(&mut self, span: Span, scrutinee: &Expr, arms: &[MatchArm]) {
        let t = self.value(scrutinee, None);
        let variants: Option<Vec<String>> =
            t.and_then(|t| self.syms.types.borrow().variants(t).map(<[String]>::to_vec));
        let (Some(t), Some(variants)) = (t, variants.clone()) else {
            if let Some(t) = t {
                let shown = self.tn(t);
                self.err(Diagnostic::error(
                    Code::TypeMismatch,
                    scrutinee.span,
                    format!("`match` needs an enum, not `{shown}`"),
                ));
            }
            for a in arms {
                self.block(&a.body);
            }
            return;
        };
        let name = self.tn(t);
        let mut covered = vec![false; variants.len()];
        let mut wild = false;
        let errors = self.diags.len();
        for a in arms {
            for p in &a.patterns {
                if wild {
                    self.err(Diagnostic::error(
                        Code::Duplicate,
                        a.span,
                        "this arm comes after `_`, which has taken every other variant",
                    ));
                }
                match p {
                    Pattern::Wild(_) => wild = true,
                    Pattern::Variant(e, v, cell) => {
                        if e.name != name {
                            let msg = if e.name.is_empty() {
                                format!("write the variant with its enum: `{name}::{}`", v.name)
                            } else {
                                format!("`{}::{}` is not a variant of `{name}`", e.name, v.name)
                            };
                            self.err(Diagnostic::error(Code::UnknownVariant, v.span, msg));
                            continue;
                        }
                        match variants.iter().position(|x| *x == v.name) {
                            Some(i) if covered[i] => self.err(Diagnostic::error(
                                Code::Duplicate,
                                v.span,
                                format!("`{name}::{}` is matched twice", v.name),
                            )),
                            Some(i) => {
                                covered[i] = true;
                                cell.set(i as u16);
                            }
                            None => self.unknown_variant(&name, &variants, v),
                        }
                    }
                }
            }
            self.block(&a.body);
        }
        let missing: Vec<String> = variants
            .iter()
            .zip(&covered)
            .filter(|(_, c)| !**c)
            .map(|(v, _)| format!("`{name}::{v}`"))
            .collect();
        if !wild && !missing.is_empty() && self.diags.len() == errors {
            self.err(
                Diagnostic::error(
                    Code::NonExhaustive,
                    span,
                    format!("`match` does not cover {}", missing.join(", ")),
                )
                .with_help("add an arm for each, or `_ => { }` for the rest"),
            );
        }
    }

    fn unknown_variant(&mut self, name: &str, variants: &[String], v: &Ident) {
        let mut d = Diagnostic::error(
            Code::UnknownVariant,
            v.span,
            format!("`{name}` has no variant `{}`", v.name),
        );
        d = match did_you_mean(&v.name, variants.iter().map(String::as_str)) {
            Some(c) => d.with_help(format!("did you mean `{name}::{c}`?")),
            None => d.with_help(format!("its variants are {}", variants.join(", "))),
        };
        self.err(d);
    }

    /// The values of `fire(...)` or `emit E(...)` against the event's outputs.
    fn event_values(&mut self, ev: u32, args: &[Expr], span: Span, what: &str) {
        let info = &self.syms.events[ev as usize];
        let outs: Vec<Type> = info.outputs.iter().map(|o| o.1).collect();
        if args.len() != outs.len() {
            self.err(Diagnostic::error(
                Code::EventArity,
                span,
                format!(
                    "`@{}` carries {} value{}, but `{what}` gives {}",
                    info.name,
                    outs.len(),
                    plural(outs.len()),
                    args.len()
                ),
            ));
        }
        for (a, t) in args.iter().zip(outs.iter()) {
            self.expect(a, *t);
        }
        self.args_unchecked(args.get(outs.len()..).unwrap_or(&[]));
    }

    fn args_unchecked(&mut self, args: &[Expr]) {
        for a in args {
            self.value(a, None);
        }
    }

    // ----------------------------------------------------------- expressions

    /// A condition: a `bool`.
    pub fn cond(&mut self, e: &Expr) {
        self.expect(e, Type::Bool);
    }

    /// Checks `e` against `want`, reporting a mismatch.
    pub fn expect(&mut self, e: &Expr, want: Type) -> Option<Type> {
        let got = self.value(e, Some(want))?;
        if got != want {
            let (w, g) = (self.tn(want), self.tn(got));
            self.err(
                Diagnostic::error(
                    Code::TypeMismatch,
                    e.span,
                    format!("expected `{w}`, found `{g}`"),
                )
                .with_help(match (&e.kind, want) {
                    // A literal of the wrong kind: the literal that fits,
                    // which works where a constant is needed too.
                    (ExprKind::Float(x), Type::Int) if x.is_finite() && x.abs() < 1e15 => {
                        format!(
                            "an `int` has no fraction: write `{}`, or make it a `float`",
                            x.trunc() as i64
                        )
                    }
                    _ => conversion_help(got, want),
                }),
            );
        }
        Some(got)
    }

    /// An expression that must have a value (not a call returning nothing).
    pub fn value(&mut self, e: &Expr, hint: Option<Type>) -> Option<Type> {
        let t = self.expr(e, hint)?;
        if t == Type::Unit {
            self.err(Diagnostic::error(
                Code::UnitValue,
                e.span,
                "this call returns nothing, so it has no value to use",
            ));
            return None;
        }
        Some(t)
    }

    /// The type of `e`, or `None` after an error was reported. `hint` is
    /// the type the context wants, used only to type integer literals.
    pub fn expr(&mut self, e: &Expr, hint: Option<Type>) -> Option<Type> {
        let t = match &e.kind {
            ExprKind::Int(_) if hint == Some(Type::Float) => Type::Float,
            ExprKind::Int(_) => Type::Int,
            ExprKind::Float(_) => Type::Float,
            ExprKind::Bool(_) => Type::Bool,
            ExprKind::Str(_) => Type::String,
            ExprKind::Duration(_) | ExprKind::TimeOfDay(_) => Type::Duration,
            ExprKind::Name(id, r) => {
                let (resolved, t) = self.name(id)?;
                r.set(resolved);
                t
            }
            ExprKind::Call(callee, args, target) => self.call(e.span, callee, args, target)?,
            ExprKind::Unary(UnaryOp::Neg, a) => {
                let t = self.value(a, hint)?;
                if !matches!(t, Type::Int | Type::Float | Type::Duration) {
                    self.err(Diagnostic::error(
                        Code::BadOperands,
                        e.span,
                        format!("`-` is not defined on `{t}`"),
                    ));
                    return None;
                }
                t
            }
            ExprKind::Unary(UnaryOp::Not, a) => {
                self.expect(a, Type::Bool)?;
                Type::Bool
            }
            ExprKind::Binary(op, a, b) => self.binary(e.span, *op, a, b, hint)?,
            ExprKind::Record(name, fields) => self.record(e.span, name, fields)?,
            ExprKind::Variant(en, v, cell) => {
                let t = self.syms.types.borrow().named(&en.name);
                let variants =
                    t.and_then(|t| self.syms.types.borrow().variants(t).map(<[String]>::to_vec));
                let (Some(t), Some(variants)) = (t, variants) else {
                    self.err(Diagnostic::error(
                        Code::UnknownType,
                        en.span,
                        format!("no enum named `{}`", en.name),
                    ));
                    return None;
                };
                match variants.iter().position(|x| *x == v.name) {
                    Some(i) => cell.set(i as u16),
                    None => {
                        self.unknown_variant(&en.name, &variants, v);
                        return None;
                    }
                }
                t
            }
            ExprKind::List(items) => {
                let want = hint.and_then(|h| self.syms.types.borrow().elem(h).map(|x| (h, x)));
                let Some((t, (elem, cap))) = want else {
                    self.err(
                        Diagnostic::error(
                            Code::ListLiteral,
                            e.span,
                            "a list literal needs its list type from where it goes",
                        )
                        .with_help("give the variable a type: `let stops: [Pose; 8] = [...];`"),
                    );
                    self.args_unchecked(items);
                    return None;
                };
                if items.len() > cap as usize {
                    let shown = self.tn(t);
                    self.err(Diagnostic::error(
                        Code::ListLiteral,
                        e.span,
                        format!("{} items do not fit `{shown}`", items.len()),
                    ));
                }
                for i in items {
                    self.expect(i, elem);
                }
                t
            }
            ExprKind::Field(base, f, index) => {
                let bt = self.value(base, None)?;
                self.field_of(bt, f, index)?
            }
            ExprKind::Index(base, i) => {
                let bt = self.value(base, None)?;
                self.expect(i, Type::Int);
                self.elem_of(bt, e.span, "`[]`")?
            }
            ExprKind::Method(recv, m, args, resolved) => {
                self.method(e.span, recv, m, args, resolved)?
            }
            ExprKind::Within {
                call,
                deadline,
                fallback,
            } => self.within(call, deadline, fallback.as_deref(), hint)?,
            ExprKind::Error => return None,
        };
        e.ty.set(t);
        Some(t)
    }

    fn record(&mut self, span: Span, name: &Ident, fields: &[FieldInit]) -> Option<Type> {
        let t = self.syms.types.borrow().named(&name.name);
        let decl: Option<Vec<(String, Type)>> = t.and_then(|t| {
            self.syms
                .types
                .borrow()
                .fields(t)
                .map(<[(String, Type)]>::to_vec)
        });
        let (Some(t), Some(decl)) = (t, decl) else {
            let mut d = Diagnostic::error(
                Code::UnknownType,
                name.span,
                format!("no record type named `{}`", name.name),
            );
            let names: Vec<String> = self
                .syms
                .types
                .borrow()
                .names()
                .map(str::to_owned)
                .collect();
            if let Some(c) = did_you_mean(&name.name, names.iter().map(String::as_str)) {
                d = d.with_help(format!("did you mean `{c}`?"));
            }
            self.err(d);
            for f in fields {
                self.value(&f.value, None);
            }
            return None;
        };
        let mut given = vec![false; decl.len()];
        for f in fields {
            match decl.iter().position(|x| x.0 == f.name.name) {
                Some(i) if given[i] => {
                    self.err(Diagnostic::error(
                        Code::RecordFields,
                        f.name.span,
                        format!("field `{}` is given twice", f.name.name),
                    ));
                    self.value(&f.value, None);
                }
                Some(i) => {
                    given[i] = true;
                    f.index.set(i as u8);
                    self.expect(&f.value, decl[i].1);
                }
                None => {
                    let idx = std::cell::Cell::new(0);
                    self.field_of(t, &f.name, &idx);
                    self.value(&f.value, None);
                }
            }
        }
        let missing: Vec<&str> = decl
            .iter()
            .zip(&given)
            .filter(|(_, g)| !**g)
            .map(|(f, _)| f.0.as_str())
            .collect();
        if !missing.is_empty() {
            self.err(
                Diagnostic::error(
                    Code::RecordFields,
                    span,
                    format!(
                        "`{}` needs the field{} {}",
                        name.name,
                        if missing.len() == 1 { "" } else { "s" },
                        missing
                            .iter()
                            .map(|f| format!("`{f}`"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )
                .with_help("a record literal gives every field"),
            );
        }
        Some(t)
    }

    /// `xs.len()`, `xs.push(v)`, `xs.pop()`: `push` and `pop` change the
    /// list, so it must be a place that may be written. The method found
    /// is recorded for codegen.
    fn method(
        &mut self,
        span: Span,
        recv: &Expr,
        m: &Ident,
        args: &[Expr],
        resolved: &core::cell::Cell<Option<ListMethod>>,
    ) -> Option<Type> {
        let arity = |want: usize, c: &mut Self| {
            if args.len() != want {
                c.err(Diagnostic::error(
                    Code::CallArity,
                    span,
                    format!(
                        "`{}` takes {want} argument{}, but {} {} given",
                        m.name,
                        plural(want),
                        args.len(),
                        was_were(args.len())
                    ),
                ));
            }
        };
        let Some(method) = ListMethod::from_name(&m.name) else {
            self.value(recv, None);
            self.args_unchecked(args);
            let mut d = Diagnostic::error(
                Code::UnknownMethod,
                m.span,
                format!("no method `{}`", m.name),
            );
            d = match did_you_mean(&m.name, ListMethod::ALL.map(ListMethod::name)) {
                Some(c) => d.with_help(format!("did you mean `{c}`?")),
                None => d.with_help("a list has `len()`, `push(v)` and `pop()`"),
            };
            self.err(d);
            return None;
        };
        resolved.set(Some(method));
        match method {
            ListMethod::Len => {
                let t = self.value(recv, None)?;
                arity(0, self);
                self.args_unchecked(args);
                self.elem_of(t, recv.span, "`len`")?;
                Some(Type::Int)
            }
            ListMethod::Push => {
                let t = self.place(recv)?;
                let elem = self.elem_of(t, recv.span, "`push`")?;
                arity(1, self);
                if let Some(v) = args.first() {
                    self.expect(v, elem);
                }
                self.args_unchecked(args.get(1..).unwrap_or(&[]));
                Some(Type::Unit)
            }
            ListMethod::Pop => {
                let t = self.place(recv)?;
                let elem = self.elem_of(t, recv.span, "`pop`")?;
                arity(0, self);
                self.args_unchecked(args);
                Some(elem)
            }
        }
    }

    /// `call within d [else v]`: without `else` a `bool`, whether it came
    /// in time; with it, the call's type (`v` if it did not).
    fn within(
        &mut self,
        call: &Expr,
        deadline: &Expr,
        fallback: Option<&Expr>,
        hint: Option<Type>,
    ) -> Option<Type> {
        let ret = self.expr(call, if fallback.is_some() { hint } else { None });
        self.expect(deadline, Type::Duration);
        let is_async = match &call.kind {
            ExprKind::Call(_, _, t) => match t.get() {
                CallTarget::Extern(x) => self.syms.externs[x as usize].is_async,
                _ => false,
            },
            _ => false,
        };
        if !is_async {
            if let ExprKind::Call(name, ..) = &call.kind {
                self.err(
                    Diagnostic::error(
                        Code::WithinNotAsync,
                        call.span,
                        format!("`{}` is not an async extern: only a call the host completes later can have a deadline", name.name),
                    )
                    .with_help("declare it `extern async fn`, or call it without `within`"),
                );
            }
            if let Some(f) = fallback {
                self.value(f, None);
            }
            return None;
        }
        let ret = ret?;
        match fallback {
            None => Some(Type::Bool),
            Some(f) if ret == Type::Unit => {
                self.err(
                    Diagnostic::error(
                        Code::UnitValue,
                        f.span,
                        "this call returns nothing, so `else` has no value to stand in for",
                    )
                    .with_help("drop `else`: `call within d` is true when the call came in time"),
                );
                None
            }
            Some(f) => {
                self.expect(f, ret);
                Some(ret)
            }
        }
    }

    fn name(&mut self, id: &Ident) -> Option<(NameRef, Type)> {
        if let Some(l) = self.lookup_local(id) {
            return Some((NameRef::Local(l.id), l.ty));
        }
        if let Some(g) = self.syms.global(&id.name) {
            // A constant declared earlier is a constant.
            let earlier_const = self.syms.globals[g as usize].is_const
                && self.init_of.is_some_and(|current| g < current);
            if self.kind == BodyKind::GlobalInit && !earlier_const {
                if self.syms.globals[g as usize].is_const {
                    self.err(
                        Diagnostic::error(
                            Code::NotConstant,
                            id.span,
                            format!("constant `{}` is declared later", id.name),
                        )
                        .with_help("declare a constant before the values that use it"),
                    );
                    return None;
                }
                self.err(
                    Diagnostic::error(
                        Code::NotConstant,
                        id.span,
                        "a global's initial value must be a constant",
                    )
                    .with_help("use literals and operators only"),
                );
                return None;
            }
            return Some((NameRef::Global(g), self.globals[g as usize]));
        }
        if let Some(s) = self.syms.sensor(&id.name) {
            if self.kind == BodyKind::GlobalInit {
                self.err(Diagnostic::error(
                    Code::NotConstant,
                    id.span,
                    "a global's initial value must be a constant",
                ));
                return None;
            }
            return Some((NameRef::Sensor(s), self.syms.sensors[s as usize].ty));
        }
        if let Some(c) = rpl_stdlib::constant(&id.name) {
            return Some((NameRef::Builtin(c), Type::Float));
        }
        self.unknown_name(id);
        None
    }

    fn unknown_name(&mut self, id: &Ident) {
        let locals: Vec<&str> = self
            .scopes
            .iter()
            .flat_map(|s| s.iter().map(|l| l.name.as_str()))
            .collect();
        let mut d = Diagnostic::error(
            Code::UnknownName,
            id.span,
            format!("no variable, parameter or sensor named `{}`", id.name),
        );
        if self.outer.contains(&id.name) {
            d = d.with_help(format!(
                "`{}` belongs to the body around this handler, which has finished by the time the handler runs (when its event comes): keep the value in a `var`",
                id.name
            ));
        } else if let Some(c) = did_you_mean(
            &id.name,
            locals.iter().copied().chain(self.syms.value_names()),
        ) {
            d = d.with_help(format!("did you mean `{c}`?"));
        } else if self.syms.event(&id.name).is_some() {
            d = d.with_help(format!(
                "`{0}` is an event; write `@{0}` in a rule",
                id.name
            ));
        } else if self.syms.behaviour(&id.name).is_some() {
            d = d.with_help(format!(
                "`{0}` is a behaviour; write `${0}` in a rule",
                id.name
            ));
        }
        self.err(d);
    }

    fn call(
        &mut self,
        span: Span,
        callee: &Ident,
        args: &[Expr],
        target: &std::cell::Cell<CallTarget>,
    ) -> Option<Type> {
        if self.kind == BodyKind::GlobalInit {
            self.err(
                Diagnostic::error(
                    Code::NotConstant,
                    span,
                    "a global's initial value must be a constant",
                )
                .with_help(
                    "use literals and operators only; compute it in a rule or behaviour instead",
                ),
            );
            return None;
        }
        let syms = self.syms;
        if let Some(f) = syms.function(&callee.name) {
            target.set(CallTarget::Fn(f));
            let info = &syms.fns[f as usize];
            self.fixed_args(span, &callee.name, &info.params, args);
            return Some(info.ret);
        }
        if let Some(x) = syms.extern_fn(&callee.name) {
            target.set(CallTarget::Extern(x));
            let info = &syms.externs[x as usize];
            if info.is_async && self.kind != BodyKind::Behaviour {
                self.err(
                    Diagnostic::error(
                        Code::AsyncOutsideBehaviour,
                        span,
                        format!("`{}` is async: it blocks until the host completes it, which {} cannot do", callee.name, self.kind.name()),
                    )
                    .with_help("call it from a behaviour's body, which can wait"),
                );
            }
            self.fixed_args(span, &callee.name, &info.params, args);
            return Some(info.ret);
        }
        let candidates: Vec<_> = overloads(&callee.name).collect();
        if candidates.is_empty() {
            let mut d = Diagnostic::error(
                Code::UnknownFunction,
                callee.span,
                format!("no function named `{}`", callee.name),
            );
            if let Some(c) = did_you_mean(&callee.name, syms.function_names()) {
                d = d.with_help(format!("did you mean `{c}`?"));
            } else {
                d = d.with_help(format!(
                    "declare it with `fn {0}(...)` or `extern fn {0}(...);`",
                    callee.name
                ));
            }
            self.err(d);
            self.args_unchecked(args);
            return None;
        }
        // Overloaded natives: type the arguments on their own, then let
        // integer literals become floats if that is what makes one match.
        let mut types = Vec::with_capacity(args.len());
        for a in args {
            types.push(self.value(a, None));
        }
        let types: Vec<Type> = types.into_iter().collect::<Option<_>>()?;
        let mut chosen = None;
        for (id, sig) in &candidates {
            match sig.params {
                Params::Variadic => chosen = Some((*id, sig.ret)),
                Params::Fixed(p) if p == types.as_slice() => chosen = Some((*id, sig.ret)),
                Params::Fixed(_) => continue,
            }
            break;
        }
        if chosen.is_none() {
            for (id, sig) in &candidates {
                let Params::Fixed(p) = sig.params else {
                    continue;
                };
                let fits = p.len() == args.len()
                    && p.iter()
                        .zip(args.iter().zip(&types))
                        .all(|(want, (a, got))| {
                            want == got
                                || (*want == Type::Float && *got == Type::Int && is_flexible(a))
                        });
                if fits {
                    for (want, a) in p.iter().zip(args) {
                        if *want == Type::Float {
                            self.expr(a, Some(Type::Float));
                        }
                    }
                    chosen = Some((*id, sig.ret));
                    break;
                }
            }
        }
        if chosen.is_none()
            && callee.name == "string"
            && types.len() == 1
            && types[0].def().is_some()
        {
            target.set(CallTarget::ToText);
            return Some(Type::String);
        }
        match chosen {
            Some((id, ret)) => {
                target.set(CallTarget::Native(id));
                Some(ret)
            }
            None => {
                let shown: Vec<String> = types.iter().map(|t| self.tn(*t)).collect();
                let mut d = Diagnostic::error(
                    Code::NoOverload,
                    span,
                    format!("`{}` does not take ({})", callee.name, shown.join(", ")),
                );
                for (_, sig) in &candidates {
                    if let Params::Fixed(p) = sig.params {
                        let ps: Vec<&str> = p.iter().map(|t| t.name()).collect();
                        d = d.with_note(format!(
                            "`{}({}) -> {}`",
                            callee.name,
                            ps.join(", "),
                            sig.ret
                        ));
                    }
                }
                self.err(d);
                None
            }
        }
    }

    fn fixed_args(&mut self, span: Span, name: &str, params: &[Type], args: &[Expr]) {
        if params.len() != args.len() {
            self.err(Diagnostic::error(
                Code::CallArity,
                span,
                format!(
                    "`{name}` takes {} argument{}, but {} {} given",
                    params.len(),
                    plural(params.len()),
                    args.len(),
                    was_were(args.len())
                ),
            ));
        }
        for (a, p) in args.iter().zip(params) {
            self.expect(a, *p);
        }
        self.args_unchecked(args.get(params.len()..).unwrap_or(&[]));
    }

    fn binary(
        &mut self,
        span: Span,
        op: BinaryOp,
        a: &Expr,
        b: &Expr,
        hint: Option<Type>,
    ) -> Option<Type> {
        if matches!(op, BinaryOp::And | BinaryOp::Or) {
            let x = self.expect(a, Type::Bool);
            let y = self.expect(b, Type::Bool);
            x?;
            y?;
            return Some(Type::Bool);
        }
        let hint = if op.is_comparison() { None } else { hint };
        // Type the side that is not a bare literal first, so that the
        // literal can follow it (`2 * x` with `x: float`).
        let (ta, tb) = if is_flexible(a) && !is_flexible(b) {
            let tb = self.value(b, hint);
            let ta = self.value(a, tb.or(hint));
            (ta?, tb?)
        } else {
            let ta = self.value(a, hint);
            let tb = self.value(b, ta.or(hint));
            (ta?, tb?)
        };
        match binary_type(op, ta, tb) {
            Some(t) => Some(t),
            None => {
                let (na, nb) = (self.tn(ta), self.tn(tb));
                let mut d = Diagnostic::error(
                    Code::BadOperands,
                    span,
                    format!("`{}` is not defined on `{na}` and `{nb}`", op.symbol()),
                );
                if (ta, tb) == (Type::Int, Type::Float) || (ta, tb) == (Type::Float, Type::Int) {
                    d = d.with_help("convert one side: `float(n)` or `int(x)`");
                }
                self.err(d);
                None
            }
        }
    }
}

/// An expression made only of integer literals and arithmetic, whose type
/// follows its context.
fn is_flexible(e: &Expr) -> bool {
    match &e.kind {
        ExprKind::Int(_) => true,
        ExprKind::Unary(UnaryOp::Neg, a) => is_flexible(a),
        ExprKind::Binary(op, a, b) => {
            matches!(
                op,
                BinaryOp::Add | BinaryOp::Sub | BinaryOp::Mul | BinaryOp::Div | BinaryOp::Rem
            ) && is_flexible(a)
                && is_flexible(b)
        }
        _ => false,
    }
}

/// The result type of `a op b`, if the operator is defined on those types
/// (the operator table, `operators.rs`).
pub fn binary_type(op: BinaryOp, a: Type, b: Type) -> Option<Type> {
    super::operators::binary(op, a, b).map(|r| r.ty)
}

fn conversion_help(got: Type, want: Type) -> String {
    match (got, want) {
        (Type::Int, Type::Float) => "convert with `float(n)`".to_owned(),
        (Type::Float, Type::Int) => "convert with `int(x)` (truncates toward zero)".to_owned(),
        (_, Type::String) => "convert with `string(x)`".to_owned(),
        (Type::Float, Type::Duration) => "make a duration with `seconds(x)`".to_owned(),
        (Type::Int, Type::Duration) => {
            "make a duration with a unit: `500ms`, or `millis_to_duration(n)`".to_owned()
        }
        (Type::Duration, Type::Float) => "convert with `secs(d)`".to_owned(),
        (Type::Duration, Type::Int) => "convert with `millis(d)`".to_owned(),
        _ => format!("a `{want}` is needed here"),
    }
}

fn plural(n: usize) -> &'static str {
    if n == 1 {
        ""
    } else {
        "s"
    }
}

fn was_were(n: usize) -> &'static str {
    if n == 1 {
        "was"
    } else {
        "were"
    }
}
