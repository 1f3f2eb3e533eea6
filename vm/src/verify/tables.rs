//! The module's tables: names unique, every index in range, events,
//! behaviours, rules and handlers, and the type table (`type_ok`).
#[allow(unused_imports)]
use crate::prelude::*;

#[allow(unused_imports)]
use super::*;
use rpl_bytecode::{Type, TypeDef};

pub(super) fn unique<'a>(
    what: &str,
    names: impl Iterator<Item = &'a str>,
) -> Result<(), VerifyError> {
    let mut seen = alloc::collections::BTreeSet::new();
    for n in names {
        if !seen.insert(n) {
            return Err(err(
                Rule::DuplicateName,
                None,
                None,
                format!("{what} `{n}`"),
            ));
        }
    }
    Ok(())
}

pub(super) fn func_of<'m>(m: &'m Module, f: u32, what: &str) -> Result<&'m Func, VerifyError> {
    m.funcs.get(f as usize).ok_or_else(|| {
        err(
            Rule::Index,
            None,
            None,
            format!("{what} refers to function {f} of {}", m.funcs.len()),
        )
    })
}

pub(super) fn check_tables(m: &Module) -> Result<(), VerifyError> {
    // The parameter names are the compiler's business; the VM relies on
    // the name, the source and the types.
    let want = EventDef::fault();
    let types = |e: &EventDef| e.outputs.iter().map(|o| o.1).collect::<Vec<_>>();
    let fault_ok = m.events.get(FAULT_EVENT as usize).is_some_and(|e| {
        e.name == want.name && e.source == want.source && types(e) == types(&want)
    });
    if !fault_ok {
        return Err(err(Rule::FaultEvent, None, None, ""));
    }
    unique("event", m.events.iter().map(|e| e.name.as_str()))?;
    unique("behaviour", m.behaviours.iter().map(|b| b.name.as_str()))?;
    unique("extern", m.externs.iter().map(|x| x.name.as_str()))?;
    unique("sensor", m.sensors.iter().map(|s| s.name.as_str()))?;
    unique("resource", m.resources.iter().map(String::as_str))?;
    unique("global", m.globals.iter().map(|g| g.name.as_str()))?;
    for t in m
        .sensors
        .iter()
        .map(|s| s.ty)
        .chain(m.globals.iter().map(|g| g.ty))
    {
        if t == Type::Unit {
            return Err(err(
                Rule::Signature,
                None,
                None,
                "a sensor or global of type ()",
            ));
        }
    }
    check_type_table(m)?;
    for g in &m.globals {
        if !g.init.value(&m.types).fits_in(g.ty, &m.types) {
            return Err(err(
                Rule::GlobalInit,
                None,
                None,
                format!("global `{}`", g.name),
            ));
        }
    }
    for (ei, e) in m.events.iter().enumerate() {
        if e.outputs.len() > 255 || e.outputs.iter().any(|o| o.1 == Type::Unit) {
            return Err(err(
                Rule::Signature,
                None,
                None,
                format!("event `{}` outputs", e.name),
            ));
        }
        match &e.source {
            EventSource::Detector { func, inputs } => {
                let f = func_of(m, *func, "a detector")?;
                if f.kind != FuncKind::Detector || !f.params.is_empty() {
                    return Err(err(
                        Rule::Signature,
                        Some(*func),
                        None,
                        format!("detector of `{}`", e.name),
                    ));
                }
                if let Some(s) = inputs.iter().find(|&&s| s as usize >= m.sensors.len()) {
                    return Err(err(
                        Rule::Index,
                        None,
                        None,
                        format!("event {ei} input sensor {s}"),
                    ));
                }
            }
            EventSource::Every { period_us } if *period_us <= 0 => {
                return Err(err(
                    Rule::Timer,
                    None,
                    None,
                    format!("`{}` every {period_us} µs", e.name),
                ))
            }
            EventSource::EveryFrom { period_us, .. } if *period_us <= 0 => {
                return Err(err(
                    Rule::Timer,
                    None,
                    None,
                    format!("`{}` every {period_us} µs", e.name),
                ))
            }
            EventSource::EveryFrom { from_us, .. } if !(0..86_400_000_000).contains(from_us) => {
                return Err(err(
                    Rule::Timer,
                    None,
                    None,
                    format!("`{}` every … from {from_us} µs", e.name),
                ))
            }
            EventSource::At { time_us } if !(0..86_400_000_000).contains(time_us) => {
                return Err(err(
                    Rule::Timer,
                    None,
                    None,
                    format!("`{}` at {time_us} µs", e.name),
                ))
            }
            _ => {}
        }
    }
    for b in &m.behaviours {
        let params: Vec<Type> = b.params.iter().map(|p| p.1).collect();
        let body = func_of(m, b.body, "a behaviour")?;
        if body.kind != FuncKind::Behaviour || body.params != params {
            return Err(err(
                Rule::Signature,
                Some(b.body),
                None,
                format!("body of `${}`", b.name),
            ));
        }
        for h in [b.hooks.on_suspend, b.hooks.on_resume, b.hooks.on_quit]
            .into_iter()
            .flatten()
        {
            let f = func_of(m, h, "a hook")?;
            if f.kind != FuncKind::Hook || f.params != params {
                return Err(err(
                    Rule::Signature,
                    Some(h),
                    None,
                    format!("hook of `${}`", b.name),
                ));
            }
        }
        if b.instances as usize > rpl_bytecode::limits::MAX_INSTANCES {
            return Err(err(
                Rule::Index,
                None,
                None,
                format!("`${}` has {} instances", b.name, b.instances),
            ));
        }
        let mut seen = Vec::new();
        for &r in &b.uses {
            if r as usize >= m.resources.len() || seen.contains(&r) {
                return Err(err(
                    Rule::Index,
                    None,
                    None,
                    format!("`${}` uses resource {r}", b.name),
                ));
            }
            seen.push(r);
        }
    }
    // Slot indices are 16-bit in records, as table indices are.
    if m.behaviour_slots() > rpl_bytecode::limits::MAX_TABLE {
        return Err(err(
            Rule::Index,
            None,
            None,
            format!("{} behaviour instances in all", m.behaviour_slots()),
        ));
    }
    for (ri, r) in m.rules.iter().enumerate() {
        // A rule may have up to `parallel` activations, and more than one
        // only with no nested handler: an occurrence for a nested handler
        // would not know which activation it is for. A queue holds one or
        // more.
        let policy = r.parallel >= 1
            && r.parallel as usize <= rpl_bytecode::limits::MAX_INSTANCES
            && (r.parallel == 1 || r.handlers.len() == 1)
            && r.overflow != rpl_bytecode::module::Overflow::Queue(0);
        if !policy {
            return Err(err(
                Rule::HandlerTree,
                None,
                None,
                format!(
                    "rule {ri}: parallel {} with {} handlers, overflow {:?}",
                    r.parallel,
                    r.handlers.len(),
                    r.overflow
                ),
            ));
        }
        if r.handlers.is_empty() || r.handlers[0].parent.is_some() {
            return Err(err(
                Rule::HandlerTree,
                None,
                None,
                format!("rule {ri} must start with its top handler"),
            ));
        }
        if let Some(p) = r.preempts.iter().find(|&&p| p as usize >= m.rules.len()) {
            return Err(err(
                Rule::Index,
                None,
                None,
                format!("rule {ri} preempts rule {p}"),
            ));
        }
        for (hi, h) in r.handlers.iter().enumerate() {
            if hi > 0 && h.parent.is_none_or(|p| p as usize >= hi) {
                return Err(err(
                    Rule::HandlerTree,
                    None,
                    None,
                    format!("rule {ri} handler {hi}: its parent must come before it"),
                ));
            }
            let ev = m.events.get(h.event as usize).ok_or_else(|| {
                err(
                    Rule::Index,
                    None,
                    None,
                    format!("rule {ri} handler {hi} event {}", h.event),
                )
            })?;
            let f = func_of(m, h.func, "a handler")?;
            let prefix: Vec<Type> = ev
                .outputs
                .iter()
                .take(f.params.len())
                .map(|o| o.1)
                .collect();
            if f.kind != FuncKind::Handler
                || f.ret != Type::Bool
                || f.params.len() > ev.outputs.len()
                || f.params != prefix
            {
                return Err(err(
                    Rule::Signature,
                    Some(h.func),
                    None,
                    format!("rule {ri} handler {hi}"),
                ));
            }
        }
    }
    Ok(())
}

/// Whether `t` names an entry of the type table of the right sort.
pub(super) fn type_ok(types: &[TypeDef], t: Type) -> bool {
    matches!(
        (t, t.def().map(|i| types.get(i as usize))),
        (_, None)
            | (Type::Record(_), Some(Some(TypeDef::Record { .. })))
            | (Type::List(_), Some(Some(TypeDef::List { .. })))
            | (Type::Enum(_), Some(Some(TypeDef::Enum { .. })))
            | (Type::Map(_), Some(Some(TypeDef::Map { .. })))
    )
}

/// The type table: each entry refers only to entries before it (so no type
/// contains itself), records have 1..=255 fields and lists a capacity of at
/// least one, nothing holds `()`.
pub(super) fn check_type_table(m: &Module) -> Result<(), VerifyError> {
    for (i, d) in m.types.iter().enumerate() {
        let earlier = &m.types[..i];
        let ok_ty = |t: &Type| t != &Type::Unit && type_ok(earlier, *t);
        let ok = match d {
            TypeDef::Record { fields, .. } => {
                !fields.is_empty()
                    && fields.len() <= rpl_bytecode::MAX_FIELDS
                    && fields.iter().all(|(_, t)| ok_ty(t))
            }
            TypeDef::List { elem, cap } => *cap >= 1 && ok_ty(elem),
            TypeDef::Enum { variants, .. } => {
                !variants.is_empty() && variants.len() <= u16::MAX as usize
            }
            // An earlier `{ key, value }` record whose key can be ordered.
            TypeDef::Map { pair, cap } => {
                *cap >= 1
                    && (*pair as usize) < i
                    && rpl_bytecode::map_types(earlier, *pair).is_some_and(|(k, _)| k.is_key())
            }
        };
        if !ok {
            return Err(err(Rule::Signature, None, None, format!("type {i}")));
        }
    }
    // Nesting bounds the stack that walking a value takes.
    let depths = rpl_bytecode::limits::type_depths(&m.types)
        .map_err(|i| err(Rule::Signature, None, None, format!("type {i}")))?;
    if let Some(i) = depths
        .iter()
        .position(|&d| d > rpl_bytecode::limits::MAX_TYPE_DEPTH)
    {
        return Err(err(
            Rule::Signature,
            None,
            None,
            format!(
                "type {i} nests {} deep, over the limit of {}",
                depths[i],
                rpl_bytecode::limits::MAX_TYPE_DEPTH
            ),
        ));
    }
    let mut all = Vec::new();
    for f in &m.funcs {
        all.extend(f.params.iter().copied());
        all.push(f.ret);
    }
    for x in &m.externs {
        all.extend(x.params.iter().copied());
        all.push(x.ret);
    }
    for n in &m.natives {
        all.extend(n.params.iter().copied());
        all.push(n.ret);
    }
    all.extend(m.sensors.iter().map(|s| s.ty));
    all.extend(m.globals.iter().map(|g| g.ty));
    for e in &m.events {
        all.extend(e.outputs.iter().map(|o| o.1));
    }
    for b in &m.behaviours {
        all.extend(b.params.iter().map(|p| p.1));
    }
    if let Some(t) = all.iter().find(|t| !type_ok(&m.types, **t)) {
        return Err(err(
            Rule::Index,
            None,
            None,
            format!("{t:?} is not in the type table"),
        ));
    }
    for (i, c) in m.consts.iter().enumerate() {
        if let Const::Agg(t, _) = c {
            let fits = m
                .types
                .get(*t as usize)
                .is_some_and(|d| c.value(&m.types).fits_in(d.as_type(*t), &m.types));
            if !fits {
                return Err(err(
                    Rule::Signature,
                    None,
                    None,
                    format!("constant {i} does not fit type {t}"),
                ));
            }
        }
    }
    Ok(())
}
