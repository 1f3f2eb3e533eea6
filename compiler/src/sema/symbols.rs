//! The program's declarations, collected before any body is checked.
//!
//! Names live in separate namespaces: events (`@`), behaviours (`$`),
//! resources, functions (script `fn`, `extern fn`, then stdlib natives,
//! which user definitions shadow) and values (sensors and globals; locals
//! shadow them). Every table is a `Vec` in declaration order, so iteration
//! order, and therefore every numbering, is deterministic.

use crate::ast::*;
use crate::diagnostic::{Code, Diagnostic};
use crate::span::Span;
use crate::suggest::help_for;
use rpl_bytecode::{Type, TypeDef};
use std::cell::RefCell;
use std::collections::BTreeMap;

/// The program's records, enums and list types: the module's type table.
/// Records and enums are numbered in declaration order; a list type gets
/// its entry the first time it is written, so an entry refers only to
/// entries before it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TypeTable {
    pub defs: Vec<TypeDef>,
    named: BTreeMap<String, (Type, Span)>,
    lists: BTreeMap<(Type, u16), u16>,
    maps: BTreeMap<(Type, Type, u16), u16>,
}

impl TypeTable {
    /// Where the record or enum at entry `i` is declared.
    pub fn span_of(&self, i: usize) -> Option<Span> {
        self.named
            .values()
            .find(|(t, _)| t.def() == Some(i as u16))
            .map(|(_, s)| *s)
    }

    /// The record or enum named `name`.
    pub fn named(&self, name: &str) -> Option<Type> {
        self.named.get(name).map(|x| x.0)
    }

    /// The list type `[elem; cap]`, made on first use.
    pub fn list(&mut self, elem: Type, cap: u16) -> Type {
        if let Some(&i) = self.lists.get(&(elem, cap)) {
            return Type::List(i);
        }
        let i = self.defs.len() as u16;
        self.defs.push(TypeDef::List { elem, cap });
        self.lists.insert((elem, cap), i);
        Type::List(i)
    }

    /// The map type `{key: value; cap}`, made on first use with its pair
    /// record `{ key, value }`.
    pub fn map(&mut self, key: Type, value: Type, cap: u16) -> Type {
        if let Some(&i) = self.maps.get(&(key, value, cap)) {
            return Type::Map(i);
        }
        let pair = self.defs.len() as u16;
        let name = format!("{{{}: {}}}", self.name(key), self.name(value));
        self.defs.push(TypeDef::Record {
            name,
            fields: vec![("key".into(), key), ("value".into(), value)],
        });
        let i = self.defs.len() as u16;
        self.defs.push(TypeDef::Map { pair, cap });
        self.maps.insert((key, value, cap), i);
        Type::Map(i)
    }

    /// A map's key and value types and capacity.
    pub fn map_of(&self, t: Type) -> Option<(Type, Type, u16)> {
        match (t, t.def().and_then(|i| self.defs.get(i as usize))) {
            (Type::Map(_), Some(TypeDef::Map { pair, cap })) => {
                rpl_bytecode::map_types(&self.defs, *pair).map(|(k, v)| (k, v, *cap))
            }
            _ => None,
        }
    }

    /// How `t` is written.
    pub fn name(&self, t: Type) -> String {
        rpl_bytecode::type_name(&self.defs, t)
    }

    /// A record's fields.
    pub fn fields(&self, t: Type) -> Option<&[(String, Type)]> {
        match (t, t.def().and_then(|i| self.defs.get(i as usize))) {
            (Type::Record(_), Some(TypeDef::Record { fields, .. })) => Some(fields),
            _ => None,
        }
    }

    /// A list's element type and capacity.
    pub fn elem(&self, t: Type) -> Option<(Type, u16)> {
        match (t, t.def().and_then(|i| self.defs.get(i as usize))) {
            (Type::List(_), Some(TypeDef::List { elem, cap })) => Some((*elem, *cap)),
            _ => None,
        }
    }

    /// An enum's variants.
    pub fn variants(&self, t: Type) -> Option<&[String]> {
        match (t, t.def().and_then(|i| self.defs.get(i as usize))) {
            (Type::Enum(_), Some(TypeDef::Enum { variants, .. })) => Some(variants),
            _ => None,
        }
    }

    /// Every record and enum name, for "did you mean".
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.named.keys().map(String::as_str)
    }

    fn declare(&mut self, name: &Ident, def: TypeDef, diags: &mut Vec<Diagnostic>) {
        if Type::from_name(&name.name).is_some() {
            diags.push(Diagnostic::error(
                Code::Duplicate,
                name.span,
                format!("`{}` is a built-in type", name.name),
            ));
            return;
        }
        if let Some((_, prev)) = self.named.get(&name.name) {
            diags.push(
                Diagnostic::error(
                    Code::Duplicate,
                    name.span,
                    format!("type `{}` is defined twice", name.name),
                )
                .with_label(*prev, "first defined here"),
            );
            return;
        }
        let i = self.defs.len() as u16;
        let t = def.as_type(i);
        self.defs.push(def);
        self.named.insert(name.name.clone(), (t, name.span));
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct SensorInfo {
    pub name: String,
    pub ty: Type,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ExternInfo {
    pub name: String,
    pub params: Vec<Type>,
    pub ret: Type,
    pub is_async: bool,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct GlobalInfo {
    pub name: String,
    pub ty: Type,
    pub span: Span,
    /// Declared with `const`: read-only, usable in later initial values.
    pub is_const: bool,
    /// Its written type did not resolve (and was reported).
    pub ty_failed: bool,
}

#[derive(Clone, Debug, PartialEq)]
pub struct FnInfo {
    pub name: String,
    pub params: Vec<Type>,
    pub ret: Type,
    pub span: Span,
}

/// What makes an event occur besides `emit` and the host.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EventKind {
    Detector,
    /// Period in microseconds, and the time of day it is aligned to.
    Every(i64, Option<i64>),
    /// Time of day in microseconds since midnight.
    At(i64),
    /// Raised only by `emit`, the host, or (for `@Fault`) the runtime.
    Plain,
}

#[derive(Clone, Debug, PartialEq)]
pub struct EventInfo {
    pub name: String,
    /// The sensor channels that trigger the detector, by sensor index.
    pub inputs: Vec<u32>,
    pub outputs: Vec<(String, Type)>,
    pub kind: EventKind,
    pub span: Span,
    /// `@Fault`, declared by the runtime rather than the program.
    pub builtin: bool,
}

#[derive(Clone, Debug, PartialEq)]
pub struct BehaviourInfo {
    pub name: String,
    /// Its instance bound (`$Go[8]`); 0 for none.
    pub instances: u16,
    pub params: Vec<(String, Type)>,
    /// Resources, by index, in the order written.
    pub uses: Vec<u32>,
    pub span: Span,
}

/// All declarations of a program.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Symbols {
    pub sensors: Vec<SensorInfo>,
    pub externs: Vec<ExternInfo>,
    pub resources: Vec<(String, Span)>,
    pub globals: Vec<GlobalInfo>,
    pub fns: Vec<FnInfo>,
    pub events: Vec<EventInfo>,
    pub behaviours: Vec<BehaviourInfo>,
    /// Records, enums and list types.
    pub types: RefCell<TypeTable>,
    /// The initial value of every `const`, for capacities and loop bounds.
    pub consts: BTreeMap<String, Expr>,
    /// Every record and enum name, declared before or after, for messages.
    pub declared_types: std::collections::BTreeSet<String>,
    sensor_ix: BTreeMap<String, u32>,
    extern_ix: BTreeMap<String, u32>,
    resource_ix: BTreeMap<String, u32>,
    global_ix: BTreeMap<String, u32>,
    fn_ix: BTreeMap<String, u32>,
    event_ix: BTreeMap<String, u32>,
    behaviour_ix: BTreeMap<String, u32>,
}

impl Symbols {
    pub fn sensor(&self, name: &str) -> Option<crate::ast::SensorId> {
        self.sensor_ix.get(name).copied().map(crate::ast::SensorId)
    }
    pub fn extern_fn(&self, name: &str) -> Option<crate::ast::ExternId> {
        self.extern_ix.get(name).copied().map(crate::ast::ExternId)
    }
    pub fn resource(&self, name: &str) -> Option<u32> {
        self.resource_ix.get(name).copied()
    }
    pub fn global(&self, name: &str) -> Option<crate::ast::GlobalId> {
        self.global_ix.get(name).copied().map(crate::ast::GlobalId)
    }
    pub fn function(&self, name: &str) -> Option<crate::ast::FuncId> {
        self.fn_ix.get(name).copied().map(crate::ast::FuncId)
    }
    pub fn event(&self, name: &str) -> Option<crate::ast::EventId> {
        self.event_ix.get(name).copied().map(crate::ast::EventId)
    }
    pub fn behaviour(&self, name: &str) -> Option<crate::ast::BehId> {
        self.behaviour_ix.get(name).copied().map(crate::ast::BehId)
    }

    /// Resolves an event reference, reporting an unknown one.
    pub fn expect_event(&self, id: &Ident, diags: &mut Vec<Diagnostic>) -> Option<u32> {
        let found = self.event(&id.name);
        if found.is_none() {
            let mut d = Diagnostic::error(
                Code::UnknownEvent,
                id.span,
                format!("no event named `@{}`", id.name),
            );
            if let Some(h) = help_for(&id.name, self.events.iter().map(|e| e.name.as_str()), "@") {
                d = d.with_help(h);
            } else {
                d = d.with_help(format!("declare it, for instance `@{};`", id.name));
            }
            diags.push(d);
        }
        found.map(|e| e.0)
    }

    /// Resolves a behaviour reference, reporting an unknown one.
    pub fn expect_behaviour(&self, id: &Ident, diags: &mut Vec<Diagnostic>) -> Option<u32> {
        let found = self.behaviour(&id.name);
        if found.is_none() {
            let mut d = Diagnostic::error(
                Code::UnknownBehaviour,
                id.span,
                format!("no behaviour named `${}`", id.name),
            );
            if let Some(h) = help_for(
                &id.name,
                self.behaviours.iter().map(|b| b.name.as_str()),
                "$",
            ) {
                d = d.with_help(h);
            }
            diags.push(d);
        }
        found.map(|b| b.0)
    }

    /// Names in the value namespace, for "did you mean".
    pub fn value_names(&self) -> impl Iterator<Item = &str> {
        self.sensors
            .iter()
            .map(|s| s.name.as_str())
            .chain(self.globals.iter().map(|g| g.name.as_str()))
    }

    /// Names in the function namespace, for "did you mean".
    pub fn function_names(&self) -> impl Iterator<Item = &str> {
        self.fns
            .iter()
            .map(|f| f.name.as_str())
            .chain(self.externs.iter().map(|e| e.name.as_str()))
            .chain(rpl_stdlib::NATIVES.iter().map(|n| n.name))
    }
}

/// Resolves a written type, reporting an unknown one.
pub fn resolve_type(t: &TypeExpr, syms: &Symbols, diags: &mut Vec<Diagnostic>) -> Option<Type> {
    match t {
        TypeExpr::Named(id) => {
            if let Some(t) = Type::from_name(&id.name) {
                return Some(t);
            }
            if let Some(t) = syms.types.borrow().named(&id.name) {
                return Some(t);
            }
            let mut d = Diagnostic::error(
                Code::UnknownType,
                id.span,
                format!("unknown type `{}`", id.name),
            );
            let table = syms.types.borrow();
            let names: Vec<&str> = Type::NAMES.iter().copied().chain(table.names()).collect();
            d = if syms.declared_types.contains(&id.name) {
                d.with_help(format!(
                    "`{}` is declared further down: declare a type before the types that use it",
                    id.name
                ))
            } else {
                match help_for(&id.name, names.iter().copied(), "") {
                    Some(h) => d.with_help(h),
                    None => d.with_help(
                        "the types are int, float, bool, string, duration, the records and enums \
                         the program declares, and lists `[T; N]`",
                    ),
                }
            };
            diags.push(d);
            None
        }
        TypeExpr::List { elem, cap, .. } => {
            let elem = resolve_type(elem, syms, diags)?;
            let n = match const_int(cap, syms, 0) {
                Some(n) if (1..=u16::MAX as i64).contains(&n) => n as u16,
                found => {
                    let what = match found {
                        Some(n) => format!("a list's capacity must be 1 to 65535, not {n}"),
                        None => "a list's capacity must be a constant integer".to_owned(),
                    };
                    diags.push(
                        Diagnostic::error(Code::BadCapacity, cap.span, what).with_help(
                            "write a number or a `const`: `[Pose; 16]`, `[Pose; MAX_STOPS]`",
                        ),
                    );
                    // Still a list of `elem`, so that its uses say nothing
                    // more; the largest capacity, so that no literal or
                    // `push` is found too long for a number never given.
                    u16::MAX
                }
            };
            Some(syms.types.borrow_mut().list(elem, n))
        }
        TypeExpr::Map {
            key, value, cap, ..
        } => {
            let (k, v) = (
                resolve_type(key, syms, diags),
                resolve_type(value, syms, diags),
            );
            let (k, v) = (k?, v?);
            if !k.is_key() {
                diags.push(
                    Diagnostic::error(
                        Code::BadMapKey,
                        key.span(),
                        format!(
                            "a map's key must be an int, a string or an enum, not `{}`",
                            syms.types.borrow().name(k)
                        ),
                    )
                    .with_help("key by an id, a name or an enum; floats do not compare exactly"),
                );
                return None;
            }
            let n = match const_int(cap, syms, 0) {
                Some(n) if (1..=u16::MAX as i64).contains(&n) => n as u16,
                found => {
                    let what = match found {
                        Some(n) => format!("a map's capacity must be 1 to 65535, not {n}"),
                        None => "a map's capacity must be a constant integer".to_owned(),
                    };
                    diags.push(
                        Diagnostic::error(Code::BadCapacity, cap.span, what)
                            .with_help("write a number or a `const`: `{string: int; 16}`"),
                    );
                    u16::MAX
                }
            };
            Some(syms.types.borrow_mut().map(k, v, n))
        }
    }
}

/// The value of an integer constant expression: literals, `const` names
/// and `+ - * / %`, checked. Capacities and bounded loop ranges use it.
pub fn const_int(e: &Expr, syms: &Symbols, depth: u32) -> Option<i64> {
    if depth > 32 {
        return None;
    }
    match &e.kind {
        ExprKind::Int(i) => Some(*i),
        ExprKind::Unary(UnaryOp::Neg, a) => {
            rpl_bytecode::ops::neg_i(const_int(a, syms, depth + 1)?).ok()
        }
        ExprKind::Binary(op, a, b) => {
            let (x, y) = (
                const_int(a, syms, depth + 1)?,
                const_int(b, syms, depth + 1)?,
            );
            use rpl_bytecode::ops;
            match op {
                BinaryOp::Add => ops::add_i(x, y).ok(),
                BinaryOp::Sub => ops::sub_i(x, y).ok(),
                BinaryOp::Mul => ops::mul_i(x, y).ok(),
                BinaryOp::Div => ops::div_i(x, y).ok(),
                BinaryOp::Rem => ops::rem_i(x, y).ok(),
                _ => None,
            }
        }
        ExprKind::Name(id, _) => const_int(syms.consts.get(&id.name)?, syms, depth + 1),
        _ => None,
    }
}

/// A function's or extern's parameter types and result type (unit when
/// none is written).
fn signature(
    params: &[Param],
    ret: Option<&TypeExpr>,
    syms: &Symbols,
    diags: &mut Vec<Diagnostic>,
) -> (Vec<Type>, Type) {
    let params = types_of(params, syms, diags)
        .into_iter()
        .map(|p| p.1)
        .collect();
    let ret = ret
        .and_then(|t| resolve_type(t, syms, diags))
        .unwrap_or(Type::Unit);
    (params, ret)
}

/// E0212 if one of `types` is a map or holds one: the host, scenarios,
/// records and the bridge do not carry maps yet (spec/semantics.md §1).
fn no_map(syms: &Symbols, types: &[Type], span: Span, what: &str, diags: &mut Vec<Diagnostic>) {
    fn holds(defs: &[TypeDef], t: Type, depth: usize) -> bool {
        if depth > rpl_bytecode::limits::MAX_TYPE_DEPTH {
            return false;
        }
        match (t, t.def().and_then(|i| defs.get(i as usize))) {
            (Type::Map(_), _) => true,
            (_, Some(TypeDef::Record { fields, .. })) => {
                fields.iter().any(|(_, f)| holds(defs, *f, depth + 1))
            }
            (_, Some(TypeDef::List { elem, .. })) => holds(defs, *elem, depth + 1),
            _ => false,
        }
    }
    let table = syms.types.borrow();
    if types.iter().any(|&t| holds(&table.defs, t, 0)) {
        diags.push(
            Diagnostic::error(
                Code::MapCrossing,
                span,
                format!("{what} cannot hold a map: maps stay inside the program for now"),
            )
            .with_help("pass a list of records instead, `[Entry; N]`, and build the map from it"),
        );
    }
}

fn types_of(params: &[Param], syms: &Symbols, diags: &mut Vec<Diagnostic>) -> Vec<(String, Type)> {
    params
        .iter()
        .map(|p| {
            let ty =
                p.ty.as_ref()
                    .and_then(|t| resolve_type(t, syms, diags))
                    .unwrap_or(Type::Int);
            (p.name.name.clone(), ty)
        })
        .collect()
}

/// Inserts `name` into a namespace, reporting a duplicate.
/// Declares `name` as `value` in `table` (indexed by `ix`): its index, or
/// `None` after reporting the name as taken.
fn declare<T>(
    ix: &mut BTreeMap<String, u32>,
    table: &mut Vec<T>,
    span_of: impl Fn(&T) -> Span,
    name: &Ident,
    what: &str,
    value: T,
    diags: &mut Vec<Diagnostic>,
) -> Option<u32> {
    if let Some(&prev) = ix.get(&name.name) {
        let mut d = Diagnostic::error(
            Code::Duplicate,
            name.span,
            format!("{what} `{}` is defined twice", name.name),
        );
        let s = table.get(prev as usize).map_or(Span::default(), &span_of);
        if s != Span::default() {
            d = d.with_label(s, "first defined here");
        } else {
            d = d.with_note(format!("`{}` is built in", name.name));
        }
        diags.push(d);
        None
    } else {
        let i = table.len() as u32;
        ix.insert(name.name.clone(), i);
        table.push(value);
        Some(i)
    }
}

/// Collects every declaration of `program`.
pub fn collect(program: &Program, diags: &mut Vec<Diagnostic>) -> Symbols {
    let mut s = Symbols::default();
    let fault = rpl_bytecode::module::EventDef::fault();
    s.event_ix
        .insert(fault.name.clone(), rpl_bytecode::module::FAULT_EVENT);
    s.events.push(EventInfo {
        name: fault.name,
        inputs: Vec::new(),
        outputs: fault.outputs,
        kind: EventKind::Plain,
        span: Span::default(),
        builtin: true,
    });

    // Constants' values (for capacities), then records and enums in
    // declaration order: a type refers only to types declared before it.
    for item in &program.items {
        match item {
            Item::Global(g) if g.is_const => {
                s.consts
                    .entry(g.name.name.clone())
                    .or_insert_with(|| g.init.clone());
            }
            Item::Type(d) => {
                s.declared_types.insert(d.name.name.clone());
            }
            Item::Enum(d) => {
                s.declared_types.insert(d.name.name.clone());
            }
            _ => {}
        }
    }
    for item in &program.items {
        match item {
            Item::Type(d) => {
                let mut fields: Vec<(String, Type)> = Vec::new();
                for p in &d.fields {
                    if fields.iter().any(|f| f.0 == p.name.name) {
                        diags.push(Diagnostic::error(
                            Code::Duplicate,
                            p.name.span,
                            format!("field `{}` is declared twice", p.name.name),
                        ));
                        continue;
                    }
                    let t = p.ty.as_ref().and_then(|t| resolve_type(t, &s, diags));
                    fields.push((p.name.name.clone(), t.unwrap_or(Type::Int)));
                }
                if fields.len() > rpl_bytecode::MAX_FIELDS {
                    diags.push(Diagnostic::error(
                        Code::TooLarge,
                        d.name.span,
                        format!("a record has at most {} fields", rpl_bytecode::MAX_FIELDS),
                    ));
                    fields.truncate(rpl_bytecode::MAX_FIELDS);
                }
                let def = TypeDef::Record {
                    name: d.name.name.clone(),
                    fields,
                };
                s.types.get_mut().declare(&d.name, def, diags);
            }
            Item::Enum(d) => {
                let mut variants: Vec<String> = Vec::new();
                let mut seen = std::collections::BTreeSet::new();
                let max = rpl_bytecode::limits::MAX_TABLE;
                if d.variants.len() > max {
                    diags.push(Diagnostic::error(
                        Code::TooLarge,
                        d.name.span,
                        format!(
                            "enum `{}` has {} variants; the bytecode format holds at most {max}",
                            d.name.name,
                            d.variants.len()
                        ),
                    ));
                }
                for v in d.variants.iter().take(max) {
                    if !seen.insert(v.name.as_str()) {
                        diags.push(Diagnostic::error(
                            Code::Duplicate,
                            v.span,
                            format!("variant `{}` is declared twice", v.name),
                        ));
                        continue;
                    }
                    variants.push(v.name.clone());
                }
                if variants.is_empty() {
                    diags.push(Diagnostic::error(
                        Code::UnknownVariant,
                        d.name.span,
                        format!("enum `{}` has no variants", d.name.name),
                    ));
                    variants.push("_".into());
                }
                let def = TypeDef::Enum {
                    name: d.name.name.clone(),
                    variants,
                };
                s.types.get_mut().declare(&d.name, def, diags);
            }
            _ => {}
        }
    }

    // Sensors and resources first, so that event inputs and `uses` can
    // refer to them wherever they are declared.
    for item in &program.items {
        match item {
            Item::Sensor(d) => {
                for p in &d.sensors {
                    let Some(ty) = p.ty.as_ref().and_then(|t| resolve_type(t, &s, diags)) else {
                        continue;
                    };
                    no_map(&s, &[ty], p.name.span, "a sensor", diags);
                    declare_sensor(&mut s, &p.name, ty, diags);
                }
            }
            Item::Resource(d) => {
                for n in &d.names {
                    let r = (n.name.clone(), n.span);
                    declare(
                        &mut s.resource_ix,
                        &mut s.resources,
                        |x| x.1,
                        n,
                        "resource",
                        r,
                        diags,
                    );
                }
            }
            _ => {}
        }
    }
    // Typed event inputs declare channels that no sensor line declares.
    for item in &program.items {
        if let Item::Event(e) = item {
            for p in &e.inputs {
                let Some(t) = &p.ty else { continue };
                let Some(ty) = resolve_type(t, &s, diags) else {
                    continue;
                };
                no_map(&s, &[ty], p.name.span, "a sensor", diags);
                match s.sensor(&p.name.name) {
                    None => declare_sensor(&mut s, &p.name, ty, diags),
                    Some(i) => {
                        let prev = &s.sensors[i.ix()];
                        if prev.ty != ty {
                            diags.push(
                                Diagnostic::error(
                                    Code::SensorTypeConflict,
                                    t.span(),
                                    format!(
                                        "sensor `{}` is `{}` here but `{}` elsewhere",
                                        p.name.name, ty, prev.ty
                                    ),
                                )
                                .with_label(prev.span, format!("declared `{}` here", prev.ty)),
                            );
                        }
                    }
                }
            }
        }
    }

    for item in &program.items {
        match item {
            Item::Extern(d) => {
                let (params, ret) = signature(&d.params, d.ret.as_ref(), &s, diags);
                let all: Vec<Type> = params.iter().copied().chain([ret]).collect();
                no_map(
                    &s,
                    &all,
                    d.name.span,
                    "an extern's parameters and result",
                    diags,
                );
                if let Some(i) = s.function(&d.name.name) {
                    clash(&d.name, s.fns[i.ix()].span, diags);
                } else {
                    declare(
                        &mut s.extern_ix,
                        &mut s.externs,
                        |x| x.span,
                        &d.name,
                        "extern",
                        ExternInfo {
                            name: d.name.name.clone(),
                            params,
                            ret,
                            is_async: d.is_async,
                            span: d.name.span,
                        },
                        diags,
                    );
                }
            }
            Item::Global(d) => {
                // The type comes from the annotation, or from the
                // initializer when the body checker sees it.
                let resolved = d.ty.as_ref().map(|t| resolve_type(t, &s, diags));
                let ty = resolved.flatten().unwrap_or(Type::Unit);
                let ty_failed = matches!(resolved, Some(None));
                if let Some(i) = s.sensor(&d.name.name) {
                    diags.push(
                        Diagnostic::error(
                            Code::Duplicate,
                            d.name.span,
                            format!("`{}` is already a sensor", d.name.name),
                        )
                        .with_label(s.sensors[i.ix()].span, "sensor declared here"),
                    );
                    continue;
                }
                d.id.set(
                    declare(
                        &mut s.global_ix,
                        &mut s.globals,
                        |x| x.span,
                        &d.name,
                        if d.is_const { "constant" } else { "variable" },
                        GlobalInfo {
                            name: d.name.name.clone(),
                            ty,
                            span: d.name.span,
                            is_const: d.is_const,
                            ty_failed,
                        },
                        diags,
                    )
                    .map(crate::ast::GlobalId),
                );
            }
            Item::Fn(d) => {
                let (params, ret) = signature(&d.params, d.ret.as_ref(), &s, diags);
                if let Some(i) = s.extern_fn(&d.name.name) {
                    clash(&d.name, s.externs[i.ix()].span, diags);
                } else {
                    d.id.set(
                        declare(
                            &mut s.fn_ix,
                            &mut s.fns,
                            |x| x.span,
                            &d.name,
                            "function",
                            FnInfo {
                                name: d.name.name.clone(),
                                params,
                                ret,
                                span: d.name.span,
                            },
                            diags,
                        )
                        .map(crate::ast::FuncId),
                    );
                }
            }
            Item::Event(d) => {
                let outputs = types_of(&d.outputs, &s, diags);
                let all: Vec<Type> = outputs.iter().map(|o| o.1).collect();
                no_map(&s, &all, d.name.span, "an event's values", diags);
                let inputs = d
                    .inputs
                    .iter()
                    .filter_map(|p| {
                        let found = s.sensor(&p.name.name);
                        if found.is_none() && p.ty.is_none() {
                            diags.push(
                                Diagnostic::error(
                                    Code::UntypedSensor,
                                    p.name.span,
                                    format!("sensor `{}` has no type", p.name.name),
                                )
                                .with_help(format!(
                                    "write `{}: float` here, or declare `sensor {}: float;`",
                                    p.name.name, p.name.name
                                )),
                            );
                        }
                        found.map(|s| s.0)
                    })
                    .collect();
                let kind = match &d.source {
                    EventSource::Detector(_) => EventKind::Detector,
                    EventSource::Every(us, from, span) => {
                        if *us <= 0 {
                            diags.push(Diagnostic::error(
                                Code::BadLiteral,
                                *span,
                                "an `every` period must be longer than zero",
                            ));
                        }
                        EventKind::Every(*us, *from)
                    }
                    EventSource::At(us, _) => EventKind::At(*us),
                    EventSource::None => EventKind::Plain,
                };
                if matches!(kind, EventKind::Every(..) | EventKind::At(_)) && !d.outputs.is_empty()
                {
                    diags.push(Diagnostic::error(
                        Code::EventArity,
                        d.outputs[0].span.to(d.outputs[d.outputs.len() - 1].span),
                        "a timer event carries no values",
                    ));
                }
                d.id.set(
                    declare(
                        &mut s.event_ix,
                        &mut s.events,
                        |x| x.span,
                        &d.name,
                        "event",
                        EventInfo {
                            name: d.name.name.clone(),
                            inputs,
                            outputs,
                            kind,
                            span: d.name.span,
                            builtin: false,
                        },
                        diags,
                    )
                    .map(crate::ast::EventId),
                );
            }
            Item::Behaviour(d) => {
                let params = types_of(&d.params, &s, diags);
                let mut uses = Vec::new();
                for r in &d.uses {
                    match s.resource(&r.name) {
                        Some(i) if uses.contains(&i) => diags.push(Diagnostic::error(
                            Code::Duplicate,
                            r.span,
                            format!("resource `{}` is listed twice", r.name),
                        )),
                        Some(i) => uses.push(i),
                        None => {
                            let mut d = Diagnostic::error(
                                Code::UnknownResource,
                                r.span,
                                format!("no resource named `{}`", r.name),
                            );
                            d = match help_for(
                                &r.name,
                                s.resources.iter().map(|r| r.0.as_str()),
                                "",
                            ) {
                                Some(h) => d.with_help(h),
                                None => d.with_help(format!("declare it: `resource {};`", r.name)),
                            };
                            diags.push(d);
                        }
                    }
                }
                d.id.set(
                    declare(
                        &mut s.behaviour_ix,
                        &mut s.behaviours,
                        |x| x.span,
                        &d.name,
                        "behaviour",
                        BehaviourInfo {
                            name: d.name.name.clone(),
                            instances: super::policy::instances(d.instances, diags),
                            params,
                            uses,
                            span: d.name.span,
                        },
                        diags,
                    )
                    .map(crate::ast::BehId),
                );
            }
            Item::Sensor(_)
            | Item::Resource(_)
            | Item::Rule(_)
            | Item::Type(_)
            | Item::Import(_)
            | Item::Enum(_)
            | Item::Error(_) => {}
        }
    }
    s
}

fn declare_sensor(s: &mut Symbols, name: &Ident, ty: Type, diags: &mut Vec<Diagnostic>) {
    let info = SensorInfo {
        name: name.name.clone(),
        ty,
        span: name.span,
    };
    declare(
        &mut s.sensor_ix,
        &mut s.sensors,
        |x| x.span,
        name,
        "sensor",
        info,
        diags,
    );
}

/// A script function and an extern may not share a name.
fn clash(name: &Ident, prev: Span, diags: &mut Vec<Diagnostic>) {
    diags.push(
        Diagnostic::error(
            Code::Duplicate,
            name.span,
            format!("`{}` is both a function and an extern", name.name),
        )
        .with_label(prev, "first defined here"),
    );
}
