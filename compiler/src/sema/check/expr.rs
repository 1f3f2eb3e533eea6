//! Expressions: their types, names, record literals, fields and list
//! elements, methods, `within`, operators.

#[allow(unused_imports)]
use super::*;
use crate::diagnostic::{Code, Diagnostic};
use crate::span::Span;
use crate::suggest::did_you_mean;
use rpl_bytecode::Type;

impl<'a> BodyChecker<'a> {
    /// How a type is written, records and lists included.
    pub(super) fn tn(&self, t: Type) -> String {
        self.syms.types.borrow().name(t)
    }

    /// The type of field `f` of a value of type `t`; sets its position.
    pub(super) fn field_of(
        &mut self,
        t: Type,
        f: &Ident,
        index: &std::cell::Cell<u8>,
    ) -> Option<Type> {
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
    pub(super) fn elem_of(&mut self, t: Type, span: Span, what: &str) -> Option<Type> {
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

    /// A map's key and value types, or an error that `what` needs a map.
    pub(super) fn map_types(&mut self, t: Type, span: Span, what: &str) -> Option<(Type, Type)> {
        let found = self.syms.types.borrow().map_of(t);
        match found {
            Some((k, v, _)) => Some((k, v)),
            None => {
                let shown = self.tn(t);
                self.err(Diagnostic::error(
                    Code::BadOperands,
                    span,
                    format!("{what} works on a map, not on `{shown}`"),
                ));
                None
            }
        }
    }

    pub(super) fn args_unchecked(&mut self, args: &[Expr]) {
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
            ExprKind::EmptyMap => match hint
                .filter(|h| self.syms.types.borrow().map_of(*h).is_some())
            {
                Some(t) => t,
                None => {
                    self.err(
                        Diagnostic::error(
                            Code::ListLiteral,
                            e.span,
                            "an empty map `{}` needs its map type from where it goes",
                        )
                        .with_help("give the variable a type: `let seen: {string: int; 16} = {};`"),
                    );
                    return None;
                }
            },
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

    pub(super) fn record(
        &mut self,
        span: Span,
        name: &Ident,
        fields: &[FieldInit],
    ) -> Option<Type> {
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
    pub(super) fn method(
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
                None => d.with_help(format!(
                    "a list has {}",
                    ListMethod::ALL
                        .map(|m| format!("`{}`", m.usage()))
                        .join(", ")
                )),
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
                if self.syms.types.borrow().map_of(t).is_none() {
                    self.elem_of(t, recv.span, "`len`")?;
                }
                Some(Type::Int)
            }
            ListMethod::Get | ListMethod::GetOr | ListMethod::ContainsKey => {
                let t = self.value(recv, None)?;
                let what = format!("`{}`", method.name());
                let (k, v) = self.map_types(t, recv.span, &what)?;
                let n = if method == ListMethod::GetOr { 2 } else { 1 };
                arity(n, self);
                if let Some(key) = args.first() {
                    self.expect(key, k);
                }
                if let (ListMethod::GetOr, Some(d)) = (method, args.get(1)) {
                    self.expect(d, v);
                }
                self.args_unchecked(args.get(n..).unwrap_or(&[]));
                Some(if method == ListMethod::ContainsKey {
                    Type::Bool
                } else {
                    v
                })
            }
            ListMethod::MapInsert | ListMethod::MapRemove => None,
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
            ListMethod::Insert => {
                let t = self.place(recv)?;
                if let Some((k, v, _)) = self.syms.types.borrow().map_of(t) {
                    resolved.set(Some(ListMethod::MapInsert));
                    arity(2, self);
                    if let [key, val, ..] = args {
                        self.expect(key, k);
                        self.expect(val, v);
                    }
                    self.args_unchecked(args.get(2..).unwrap_or(&[]));
                    return Some(Type::Unit);
                }
                let elem = self.elem_of(t, recv.span, "`insert`")?;
                arity(2, self);
                if let [i, v, ..] = args {
                    self.expect(i, Type::Int);
                    self.expect(v, elem);
                }
                self.args_unchecked(args.get(2..).unwrap_or(&[]));
                Some(Type::Unit)
            }
            ListMethod::Remove | ListMethod::SwapRemove => {
                let t = self.place(recv)?;
                let map = self.syms.types.borrow().map_of(t);
                if let (Some((k, _, _)), ListMethod::Remove) = (map, method) {
                    resolved.set(Some(ListMethod::MapRemove));
                    arity(1, self);
                    if let Some(key) = args.first() {
                        self.expect(key, k);
                    }
                    self.args_unchecked(args.get(1..).unwrap_or(&[]));
                    return Some(Type::Bool);
                }
                let what = format!("`{}`", method.name());
                let elem = self.elem_of(t, recv.span, &what)?;
                arity(1, self);
                if let Some(i) = args.first() {
                    self.expect(i, Type::Int);
                }
                self.args_unchecked(args.get(1..).unwrap_or(&[]));
                Some(elem)
            }
            ListMethod::Clear => {
                let t = self.place(recv)?;
                if self.syms.types.borrow().map_of(t).is_none() {
                    self.elem_of(t, recv.span, "`clear`")?;
                }
                arity(0, self);
                self.args_unchecked(args);
                Some(Type::Unit)
            }
            ListMethod::Min | ListMethod::Max | ListMethod::Sort => {
                let sort = method == ListMethod::Sort;
                let t = if sort {
                    self.place(recv)?
                } else {
                    self.value(recv, None)?
                };
                let what = format!("`{}`", method.name());
                let elem = self.elem_of(t, recv.span, &what)?;
                arity(0, self);
                self.args_unchecked(args);
                if matches!(elem, Type::Record(_) | Type::List(_)) {
                    let shown = self.syms.types.borrow().name(elem);
                    self.err(Diagnostic::error(
                        Code::TypeMismatch,
                        recv.span,
                        format!(
                            "{what} needs a list of numbers, strings, durations, bools or enums; this one holds {shown}, which has no order"
                        ),
                    ));
                    return None;
                }
                Some(if sort { Type::Unit } else { elem })
            }
            ListMethod::SortByKey(_) => {
                let t = self.place(recv)?;
                let elem = self.elem_of(t, recv.span, "`sort_by_key`")?;
                arity(1, self);
                let Some(ExprKind::Name(f, _)) = args.first().map(|a| &a.kind) else {
                    self.args_unchecked(args);
                    if !args.is_empty() {
                        self.err(Diagnostic::error(
                            Code::TypeMismatch,
                            args[0].span,
                            "`sort_by_key` takes the name of a field of the list's records: `xs.sort_by_key(x)`",
                        ));
                    }
                    return None;
                };
                let index = core::cell::Cell::new(0);
                let key = self.field_of(elem, f, &index)?;
                if matches!(key, Type::Record(_) | Type::List(_)) {
                    let shown = self.syms.types.borrow().name(key);
                    self.err(Diagnostic::error(
                        Code::TypeMismatch,
                        f.span,
                        format!("`{}` is a {shown}, which has no order: the key is a number, a string, a duration, a bool or an enum", f.name),
                    ));
                    return None;
                }
                resolved.set(Some(ListMethod::SortByKey(index.get())));
                Some(Type::Unit)
            }
            ListMethod::Slice => {
                let t = self.value(recv, None)?;
                self.elem_of(t, recv.span, "`slice`")?;
                arity(2, self);
                if let [i, j, ..] = args {
                    self.expect(i, Type::Int);
                    self.expect(j, Type::Int);
                }
                self.args_unchecked(args.get(2..).unwrap_or(&[]));
                Some(t)
            }
            ListMethod::Contains | ListMethod::IndexOf => {
                let t = self.value(recv, None)?;
                let what = format!("`{}`", method.name());
                let elem = self.elem_of(t, recv.span, &what)?;
                arity(1, self);
                if let Some(v) = args.first() {
                    self.expect(v, elem);
                }
                self.args_unchecked(args.get(1..).unwrap_or(&[]));
                Some(if method == ListMethod::Contains {
                    Type::Bool
                } else {
                    Type::Int
                })
            }
        }
    }

    /// `call within d [else v]`: without `else` a `bool`, whether it came
    /// in time; with it, the call's type (`v` if it did not).
    pub(super) fn within(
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
                CallTarget::Extern(x) => self.syms.externs[x.ix()].is_async,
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

    pub(super) fn name(&mut self, id: &Ident) -> Option<(NameRef, Type)> {
        if let Some(l) = self.lookup_local(id) {
            return Some((NameRef::Local(l.id), l.ty));
        }
        if let Some(g) = self.syms.global(&id.name) {
            // A constant declared earlier is a constant.
            let earlier_const = self.syms.globals[g.ix()].is_const
                && self.init_of.is_some_and(|current| g.0 < current);
            if self.kind == BodyKind::GlobalInit && !earlier_const {
                if self.syms.globals[g.ix()].is_const {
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
            return Some((NameRef::Global(g), self.globals[g.ix()]));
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
            return Some((NameRef::Sensor(s), self.syms.sensors[s.ix()].ty));
        }
        if let Some(c) = rpl_stdlib::constant(&id.name) {
            return Some((NameRef::Builtin(c), Type::Float));
        }
        self.unknown_name(id);
        None
    }

    pub(super) fn unknown_name(&mut self, id: &Ident) {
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

    pub(super) fn binary(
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
