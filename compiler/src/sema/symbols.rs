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
use rpl_bytecode::Type;
use std::collections::BTreeMap;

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
    sensor_ix: BTreeMap<String, u32>,
    extern_ix: BTreeMap<String, u32>,
    resource_ix: BTreeMap<String, u32>,
    global_ix: BTreeMap<String, u32>,
    fn_ix: BTreeMap<String, u32>,
    event_ix: BTreeMap<String, u32>,
    behaviour_ix: BTreeMap<String, u32>,
}

/// The name and outputs of the runtime's fault event.
pub const FAULT_EVENT: &str = "Fault";

impl Symbols {
    pub fn sensor(&self, name: &str) -> Option<u32> {
        self.sensor_ix.get(name).copied()
    }
    pub fn extern_fn(&self, name: &str) -> Option<u32> {
        self.extern_ix.get(name).copied()
    }
    pub fn resource(&self, name: &str) -> Option<u32> {
        self.resource_ix.get(name).copied()
    }
    pub fn global(&self, name: &str) -> Option<u32> {
        self.global_ix.get(name).copied()
    }
    pub fn function(&self, name: &str) -> Option<u32> {
        self.fn_ix.get(name).copied()
    }
    pub fn event(&self, name: &str) -> Option<u32> {
        self.event_ix.get(name).copied()
    }
    pub fn behaviour(&self, name: &str) -> Option<u32> {
        self.behaviour_ix.get(name).copied()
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
        found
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
        found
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
pub fn resolve_type(id: &Ident, diags: &mut Vec<Diagnostic>) -> Option<Type> {
    let t = Type::from_name(&id.name);
    if t.is_none() {
        let mut d = Diagnostic::error(
            Code::UnknownType,
            id.span,
            format!("unknown type `{}`", id.name),
        );
        d = match help_for(&id.name, Type::NAMES, "") {
            Some(h) => d.with_help(h),
            None => d.with_help("the types are int, float, bool, string and duration"),
        };
        diags.push(d);
    }
    t
}

fn types_of(params: &[Param], diags: &mut Vec<Diagnostic>) -> Vec<(String, Type)> {
    params
        .iter()
        .map(|p| {
            let ty =
                p.ty.as_ref()
                    .and_then(|t| resolve_type(t, diags))
                    .unwrap_or(Type::Int);
            (p.name.name.clone(), ty)
        })
        .collect()
}

/// Inserts `name` into a namespace, reporting a duplicate.
fn define(
    ix: &mut BTreeMap<String, u32>,
    prev_span: impl Fn(u32) -> Span,
    name: &Ident,
    what: &str,
    next: u32,
    diags: &mut Vec<Diagnostic>,
) -> bool {
    if let Some(&prev) = ix.get(&name.name) {
        let mut d = Diagnostic::error(
            Code::Duplicate,
            name.span,
            format!("{what} `{}` is defined twice", name.name),
        );
        let s = prev_span(prev);
        if s != Span::default() {
            d = d.with_label(s, "first defined here");
        } else {
            d = d.with_note(format!("`{}` is built in", name.name));
        }
        diags.push(d);
        false
    } else {
        ix.insert(name.name.clone(), next);
        true
    }
}

/// Collects every declaration of `program`.
pub fn collect(program: &Program, diags: &mut Vec<Diagnostic>) -> Symbols {
    let mut s = Symbols::default();
    s.event_ix.insert(FAULT_EVENT.to_owned(), 0);
    s.events.push(EventInfo {
        name: FAULT_EVENT.to_owned(),
        inputs: Vec::new(),
        outputs: vec![
            ("behaviour".to_owned(), Type::String),
            ("message".to_owned(), Type::String),
        ],
        kind: EventKind::Plain,
        span: Span::default(),
        builtin: true,
    });

    // Sensors and resources first, so that event inputs and `uses` can
    // refer to them wherever they are declared.
    for item in &program.items {
        match item {
            Item::Sensor(d) => {
                for p in &d.sensors {
                    let Some(ty) = p.ty.as_ref().and_then(|t| resolve_type(t, diags)) else {
                        continue;
                    };
                    declare_sensor(&mut s, &p.name, ty, diags);
                }
            }
            Item::Resource(d) => {
                for n in &d.names {
                    if define(
                        &mut s.resource_ix,
                        |i| s.resources[i as usize].1,
                        n,
                        "resource",
                        s.resources.len() as u32,
                        diags,
                    ) {
                        s.resources.push((n.name.clone(), n.span));
                    }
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
                let Some(ty) = resolve_type(t, diags) else {
                    continue;
                };
                match s.sensor(&p.name.name) {
                    None => declare_sensor(&mut s, &p.name, ty, diags),
                    Some(i) => {
                        let prev = &s.sensors[i as usize];
                        if prev.ty != ty {
                            diags.push(
                                Diagnostic::error(
                                    Code::SensorTypeConflict,
                                    t.span,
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
                let params = types_of(&d.params, diags)
                    .into_iter()
                    .map(|p| p.1)
                    .collect();
                let ret = d
                    .ret
                    .as_ref()
                    .and_then(|t| resolve_type(t, diags))
                    .unwrap_or(Type::Unit);
                if let Some(i) = s.function(&d.name.name) {
                    clash(&d.name, s.fns[i as usize].span, diags);
                } else if define(
                    &mut s.extern_ix,
                    |i| s.externs[i as usize].span,
                    &d.name,
                    "extern",
                    s.externs.len() as u32,
                    diags,
                ) {
                    s.externs.push(ExternInfo {
                        name: d.name.name.clone(),
                        params,
                        ret,
                        is_async: d.is_async,
                        span: d.name.span,
                    });
                }
            }
            Item::Global(d) => {
                // The type comes from the annotation, or from the
                // initializer when the body checker sees it.
                let ty =
                    d.ty.as_ref()
                        .and_then(|t| resolve_type(t, diags))
                        .unwrap_or(Type::Unit);
                if let Some(i) = s.sensor(&d.name.name) {
                    diags.push(
                        Diagnostic::error(
                            Code::Duplicate,
                            d.name.span,
                            format!("`{}` is already a sensor", d.name.name),
                        )
                        .with_label(s.sensors[i as usize].span, "sensor declared here"),
                    );
                    continue;
                }
                if define(
                    &mut s.global_ix,
                    |i| s.globals[i as usize].span,
                    &d.name,
                    "variable",
                    s.globals.len() as u32,
                    diags,
                ) {
                    s.globals.push(GlobalInfo {
                        name: d.name.name.clone(),
                        ty,
                        span: d.name.span,
                        is_const: d.is_const,
                    });
                }
            }
            Item::Fn(d) => {
                let params = types_of(&d.params, diags)
                    .into_iter()
                    .map(|p| p.1)
                    .collect();
                let ret = d
                    .ret
                    .as_ref()
                    .and_then(|t| resolve_type(t, diags))
                    .unwrap_or(Type::Unit);
                if let Some(i) = s.extern_fn(&d.name.name) {
                    clash(&d.name, s.externs[i as usize].span, diags);
                } else if define(
                    &mut s.fn_ix,
                    |i| s.fns[i as usize].span,
                    &d.name,
                    "function",
                    s.fns.len() as u32,
                    diags,
                ) {
                    s.fns.push(FnInfo {
                        name: d.name.name.clone(),
                        params,
                        ret,
                        span: d.name.span,
                    });
                }
            }
            Item::Event(d) => {
                let outputs = types_of(&d.outputs, diags);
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
                        found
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
                if define(
                    &mut s.event_ix,
                    |i| s.events[i as usize].span,
                    &d.name,
                    "event",
                    s.events.len() as u32,
                    diags,
                ) {
                    s.events.push(EventInfo {
                        name: d.name.name.clone(),
                        inputs,
                        outputs,
                        kind,
                        span: d.name.span,
                        builtin: false,
                    });
                }
            }
            Item::Behaviour(d) => {
                let params = types_of(&d.params, diags);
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
                if define(
                    &mut s.behaviour_ix,
                    |i| s.behaviours[i as usize].span,
                    &d.name,
                    "behaviour",
                    s.behaviours.len() as u32,
                    diags,
                ) {
                    s.behaviours.push(BehaviourInfo {
                        name: d.name.name.clone(),
                        params,
                        uses,
                        span: d.name.span,
                    });
                }
            }
            Item::Sensor(_) | Item::Resource(_) | Item::Rule(_) | Item::Error(_) => {}
        }
    }
    s
}

fn declare_sensor(s: &mut Symbols, name: &Ident, ty: Type, diags: &mut Vec<Diagnostic>) {
    if define(
        &mut s.sensor_ix,
        |i| s.sensors[i as usize].span,
        name,
        "sensor",
        s.sensors.len() as u32,
        diags,
    ) {
        s.sensors.push(SensorInfo {
            name: name.name.clone(),
            ty,
            span: name.span,
        });
    }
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
