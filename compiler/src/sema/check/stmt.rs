//! Statements: `let`, assignments and places, `if`, loops, `match`,
//! `return`, the behaviour operations, `emit` and `wait`.

#[allow(unused_imports)]
use super::*;
use crate::diagnostic::{Code, Diagnostic};
use crate::span::Span;
use crate::suggest::did_you_mean;
use rpl_bytecode::Type;

impl<'a> BodyChecker<'a> {
    pub(super) fn stmt(&mut self, s: &Stmt) {
        match &s.kind {
            StmtKind::Let {
                name,
                ty,
                init,
                local,
            } => {
                let want = ty
                    .as_ref()
                    .and_then(|t| super::super::symbols::resolve_type(t, self.syms, self.diags));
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
                index,
                list,
                body,
                local,
            } => {
                // A map: `for (k, v) in m`, in key order.
                let t = self.value(list, None);
                let map = t.and_then(|t| self.syms.types.borrow().map_of(t));
                if let Some((kt, vt, _)) = map {
                    self.scopes.push(Vec::new());
                    match index {
                        Some((i, at)) => at.set(self.declare(&i.name, i.span, kt, false)),
                        None => self.err(
                            Diagnostic::error(
                                Code::TypeMismatch,
                                var.span,
                                "a map is walked by its pairs: `for (k, v) in m`",
                            )
                            .with_help("name the key and the value"),
                        ),
                    }
                    local.set(self.declare(&var.name, var.span, vt, false));
                    self.loop_body(body);
                    self.scopes.pop();
                    return;
                }
                let elem = match t {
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
                if let Some((i, at)) = index {
                    at.set(self.declare(&i.name, i.span, Type::Int, false));
                }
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
                        id.set(Some(EventId(ev)));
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
                instance,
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
                id.set(Some(BehId(b)));
                let bound = self.syms.behaviours[b as usize].instances;
                match (instance, bound) {
                    (Some(k), 0) => {
                        self.err(
                            Diagnostic::error(
                                Code::InstanceMisuse,
                                k.span,
                                format!("`${}` has no instances to name", behaviour.name),
                            )
                            .with_help(format!(
                                "declare it with an instance bound, `${}[n]`, to run several",
                                behaviour.name
                            )),
                        );
                        self.expect(k, Type::Int);
                    }
                    (Some(k), _) => {
                        self.expect(k, Type::Int);
                    }
                    (None, n) if n > 0 && *op == BehaviourOp::Restart => {
                        self.err(
                            Diagnostic::error(
                                Code::InstanceMisuse,
                                s.span,
                                format!("`restart` of `${}` must name its instance", behaviour.name),
                            )
                            .with_help(format!(
                                "`restart ${}[k](…)` restarts instance k; `quit ${}` then `join ${}(…)` replace them all",
                                behaviour.name, behaviour.name, behaviour.name
                            )),
                        );
                    }
                    (None, _) => {}
                }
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

    pub(super) fn loop_body(&mut self, body: &Block) {
        self.loop_depth += 1;
        self.block(body);
        self.loop_depth -= 1;
    }

    pub(super) fn only_in_behaviour(&mut self, span: Span, what: &str) {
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

    pub(super) fn ret(&mut self, span: Span, value: Option<&Expr>) {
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
    pub(super) fn place(&mut self, target: &Expr) -> Option<Type> {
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
    pub(super) fn place_root(&mut self, target: &Ident) -> (NameRef, Option<Type>) {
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
            if self.syms.globals[g.ix()].is_const {
                self.err(
                    Diagnostic::error(
                        Code::NotAssignable,
                        target.span,
                        format!("cannot assign to constant `{}`", target.name),
                    )
                    .with_help("declare it with `var` to change it"),
                );
            }
            (NameRef::Global(g), Some(self.globals[g.ix()]))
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

    pub(super) fn assign(&mut self, target: &Expr, op: AssignOp, value: &Expr) {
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

    pub(super) fn match_stmt(&mut self, span: Span, scrutinee: &Expr, arms: &[MatchArm]) {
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

    pub(super) fn unknown_variant(&mut self, name: &str, variants: &[String], v: &Ident) {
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
    pub(super) fn event_values(&mut self, ev: u32, args: &[Expr], span: Span, what: &str) {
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
}
