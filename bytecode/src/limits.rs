//! The format's limits, in one place. The compiler refuses a program past
//! them (so `rpl check`, `rpl build` and the loader always agree), and the
//! decoder refuses a file past them.
#[allow(unused_imports)]
use crate::prelude::*;

use crate::module::{Const, Module};
use core::fmt;

/// Entries in any one table: indices in instructions are 16-bit.
pub const MAX_TABLE: usize = u16::MAX as usize;
/// How deep records and lists may nest (a record of a list of records is
/// 3). Values are walked recursively (copied, compared, formatted,
/// dropped), so the depth bounds the stack those walks need: a sensor
/// whose type nested 40,000 deep overflowed the stack at run time. ROS 2
/// messages nest well under 10.
pub const MAX_TYPE_DEPTH: usize = 32;

/// How deep each entry of a type table nests, or the first entry that
/// refers to one not before it (`None`): records and lists count 1 plus
/// their deepest part, other types 0.
pub fn type_depths(types: &[crate::TypeDef]) -> Result<Vec<usize>, usize> {
    use crate::{Type, TypeDef};
    let mut depth = Vec::with_capacity(types.len());
    for (i, d) in types.iter().enumerate() {
        let of = |t: &Type, depth: &[usize]| -> Result<usize, usize> {
            match t.def() {
                Some(j) if t.is_aggregate() => depth.get(j as usize).copied().ok_or(i),
                _ => Ok(0),
            }
        };
        let deepest = match d {
            TypeDef::Record { fields, .. } => {
                let mut m = 0;
                for (_, t) in fields {
                    m = m.max(of(t, &depth)?);
                }
                m
            }
            TypeDef::List { elem, .. } => of(elem, &depth)?,
            TypeDef::Map { pair, .. } => of(&Type::Record(*pair), &depth)?,
            TypeDef::Enum { .. } => {
                depth.push(0);
                continue;
            }
        };
        depth.push(deepest + 1);
    }
    Ok(depth)
}
/// Instances of one behaviour (`$B[n]`) and live activations of one rule
/// (`parallel(n)`): each instance is a thread the VM keeps a slot for, so
/// the bound is a memory bound too. All slots together must also fit
/// [`MAX_TABLE`] (their indices are 16-bit in records).
pub const MAX_INSTANCES: usize = 1024;
/// Parameters of a function, behaviour or extern, and values of an event.
pub const MAX_LIST: usize = 255;
/// Instructions in one function.
pub const MAX_CODE: usize = 1 << 20;
/// Bytes in one string (a name or a constant).
pub const MAX_STRING: usize = 1 << 20;
/// Most levels of records and lists inside each other, in a type or a
/// constant (so that decoding and printing recurse a bounded depth).
pub const MAX_NESTING: usize = 32;
/// Bytes in a module file.
pub const MAX_MODULE_BYTES: usize = 64 << 20;

/// How a module goes past the format.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LimitError {
    /// What is too big: "events", "parameters of `f`", "string constant 3".
    pub what: String,
    /// How many there are.
    pub count: usize,
    /// How many the format allows.
    pub limit: usize,
    /// Where, for a message with a location.
    pub at: Place,
}

/// The table entry a [`LimitError`] is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Place {
    /// A table as a whole: its first entry past the limit is this index.
    Table(Table, usize),
    /// A constant, by index.
    Const(usize),
    /// A function, by index.
    Func(usize),
    /// An extern, by index.
    Extern(usize),
    /// An event, by index.
    Event(usize),
    /// A behaviour, by index.
    Behaviour(usize),
    /// A rule, by index.
    Rule(usize),
    /// A global, by index.
    Global(usize),
    /// A sensor, by index.
    Sensor(usize),
    /// A type, by index.
    Type(usize),
}

/// The module's tables, as the limits name them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(missing_docs)] // one per `Module` table of the same name
pub enum Table {
    Types,
    Consts,
    Funcs,
    Natives,
    Externs,
    Sensors,
    Resources,
    Globals,
    Events,
    Behaviours,
    Rules,
    Sites,
}

impl fmt::Display for LimitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} {}, over the bytecode format's limit of {}",
            self.count, self.what, self.limit
        )
    }
}

impl core::error::Error for LimitError {}

fn at_most(
    what: impl Into<String>,
    count: usize,
    limit: usize,
    at: Place,
) -> Result<(), LimitError> {
    if count > limit {
        return Err(LimitError {
            what: what.into(),
            count,
            limit,
            at,
        });
    }
    Ok(())
}

/// The first way `m` goes past the format, if it does. (The file size is
/// checked on the encoded bytes: see [`MAX_MODULE_BYTES`].)
///
/// # Errors
/// The table, list or string that is too big.
pub fn check(m: &Module) -> Result<(), LimitError> {
    use Table as T;
    let tables = [
        ("types", m.types.len(), T::Types),
        ("constants", m.consts.len(), T::Consts),
        ("functions", m.funcs.len(), T::Funcs),
        ("natives", m.natives.len(), T::Natives),
        ("externs", m.externs.len(), T::Externs),
        ("sensors", m.sensors.len(), T::Sensors),
        ("resources", m.resources.len(), T::Resources),
        ("globals", m.globals.len(), T::Globals),
        ("events", m.events.len(), T::Events),
        ("behaviours", m.behaviours.len(), T::Behaviours),
        ("rules", m.rules.len(), T::Rules),
        ("`when` sites", m.sites as usize, T::Sites),
    ];
    for (what, n, t) in tables {
        at_most(what, n, MAX_TABLE, Place::Table(t, MAX_TABLE))?;
    }
    if let Ok(depths) = type_depths(&m.types) {
        if let Some(i) = depths.iter().position(|&d| d > MAX_TYPE_DEPTH) {
            at_most(
                format!(
                    "levels of nesting in type {}",
                    crate::type_name(&m.types, m.types[i].as_type(i as u16))
                ),
                depths[i],
                MAX_TYPE_DEPTH,
                Place::Type(i),
            )?;
        }
    }
    let name = |n: &str, at| {
        at_most(
            format!("bytes in the name `{}`", short(n)),
            n.len(),
            MAX_STRING,
            at,
        )
    };
    let list = |what: String, n, at| at_most(what, n, MAX_LIST, at);
    for (i, c) in m.consts.iter().enumerate() {
        if let Const::Str(s) = c {
            let what = format!("bytes in string constant {i}");
            at_most(what, s.len(), MAX_STRING, Place::Const(i))?;
        }
    }
    for (i, g) in m.globals.iter().enumerate() {
        let at = Place::Global(i);
        name(&g.name, at)?;
        if let Const::Str(s) = &g.init {
            let what = format!("bytes in the initial value of `{}`", g.name);
            at_most(what, s.len(), MAX_STRING, at)?;
        }
    }
    for (i, s) in m.sensors.iter().enumerate() {
        name(&s.name, Place::Sensor(i))?;
    }
    for r in &m.resources {
        name(r, Place::Table(Table::Resources, 0))?;
    }
    for (i, f) in m.funcs.iter().enumerate() {
        let at = Place::Func(i);
        name(&f.name, at)?;
        list(format!("parameters of `{}`", f.name), f.params.len(), at)?;
        let what = format!("instructions in `{}`", f.name);
        at_most(what, f.code.len(), MAX_CODE, at)?;
    }
    for (i, x) in m.externs.iter().enumerate() {
        let at = Place::Extern(i);
        name(&x.name, at)?;
        list(format!("parameters of `{}`", x.name), x.params.len(), at)?;
    }
    for (i, e) in m.events.iter().enumerate() {
        let at = Place::Event(i);
        name(&e.name, at)?;
        list(format!("values of `@{}`", e.name), e.outputs.len(), at)?;
    }
    for (i, b) in m.behaviours.iter().enumerate() {
        let at = Place::Behaviour(i);
        name(&b.name, at)?;
        list(format!("parameters of `${}`", b.name), b.params.len(), at)?;
    }
    for (i, r) in m.rules.iter().enumerate() {
        let at = Place::Rule(i);
        at_most("handlers in one rule", r.handlers.len(), MAX_TABLE, at)?;
    }
    Ok(())
}

/// A name cut for a message.
fn short(name: &str) -> String {
    match name.char_indices().nth(24) {
        Some((i, _)) => format!("{}…", &name[..i]),
        None => name.to_owned(),
    }
}
