//! The format's limits, in one place. The compiler refuses a program past
//! them (so `rpl check`, `rpl build` and the loader always agree), and the
//! decoder refuses a file past them.

use crate::module::{Const, Module};
use std::fmt;

/// Entries in any one table: indices in instructions are 16-bit.
pub const MAX_TABLE: usize = u16::MAX as usize;
/// Parameters of a function, behaviour or extern, and values of an event.
pub const MAX_LIST: usize = 255;
/// Instructions in one function.
pub const MAX_CODE: usize = 1 << 20;
/// Bytes in one string (a name or a constant).
pub const MAX_STRING: usize = 1 << 20;
/// Bytes in a module file.
pub const MAX_MODULE_BYTES: usize = 64 << 20;

/// How a module goes past the format.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LimitError {
    /// What is too big: "events", "parameters of `f`", "string constant 3".
    pub what: String,
    pub count: usize,
    pub limit: usize,
    /// Where, for a message with a location.
    pub at: Place,
}

/// The table entry a [`LimitError`] is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Place {
    /// A table as a whole: its first entry past the limit is this index.
    Table(Table, usize),
    Const(usize),
    Func(usize),
    Extern(usize),
    Event(usize),
    Behaviour(usize),
    Rule(usize),
    Global(usize),
    Sensor(usize),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Table {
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

impl std::error::Error for LimitError {}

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
    at_most(
        "constants",
        m.consts.len(),
        MAX_TABLE,
        Place::Table(Table::Consts, MAX_TABLE),
    )?;
    at_most(
        "functions",
        m.funcs.len(),
        MAX_TABLE,
        Place::Table(Table::Funcs, MAX_TABLE),
    )?;
    at_most(
        "natives",
        m.natives.len(),
        MAX_TABLE,
        Place::Table(Table::Natives, MAX_TABLE),
    )?;
    at_most(
        "externs",
        m.externs.len(),
        MAX_TABLE,
        Place::Table(Table::Externs, MAX_TABLE),
    )?;
    at_most(
        "sensors",
        m.sensors.len(),
        MAX_TABLE,
        Place::Table(Table::Sensors, MAX_TABLE),
    )?;
    at_most(
        "resources",
        m.resources.len(),
        MAX_TABLE,
        Place::Table(Table::Resources, MAX_TABLE),
    )?;
    at_most(
        "globals",
        m.globals.len(),
        MAX_TABLE,
        Place::Table(Table::Globals, MAX_TABLE),
    )?;
    at_most(
        "events",
        m.events.len(),
        MAX_TABLE,
        Place::Table(Table::Events, MAX_TABLE),
    )?;
    at_most(
        "behaviours",
        m.behaviours.len(),
        MAX_TABLE,
        Place::Table(Table::Behaviours, MAX_TABLE),
    )?;
    at_most(
        "rules",
        m.rules.len(),
        MAX_TABLE,
        Place::Table(Table::Rules, MAX_TABLE),
    )?;
    at_most(
        "`when` sites",
        m.sites as usize,
        MAX_TABLE,
        Place::Table(Table::Sites, MAX_TABLE),
    )?;
    for (i, c) in m.consts.iter().enumerate() {
        if let Const::Str(s) = c {
            at_most(
                format!("bytes in string constant {i}"),
                s.len(),
                MAX_STRING,
                Place::Const(i),
            )?;
        }
    }
    for (i, g) in m.globals.iter().enumerate() {
        let at = Place::Global(i);
        at_most(
            format!("bytes in the name `{}`", short(&g.name)),
            g.name.len(),
            MAX_STRING,
            at,
        )?;
        if let Const::Str(s) = &g.init {
            at_most(
                format!("bytes in the initial value of `{}`", g.name),
                s.len(),
                MAX_STRING,
                at,
            )?;
        }
    }
    for (i, s) in m.sensors.iter().enumerate() {
        let at = Place::Sensor(i);
        at_most(
            format!("bytes in the name `{}`", short(&s.name)),
            s.name.len(),
            MAX_STRING,
            at,
        )?;
    }
    for r in &m.resources {
        let at = Place::Table(Table::Resources, 0);
        at_most(
            format!("bytes in the name `{}`", short(r)),
            r.len(),
            MAX_STRING,
            at,
        )?;
    }
    for (i, f) in m.funcs.iter().enumerate() {
        let at = Place::Func(i);
        at_most(
            format!("bytes in the name `{}`", short(&f.name)),
            f.name.len(),
            MAX_STRING,
            at,
        )?;
        let at = Place::Func(i);
        at_most(
            format!("parameters of `{}`", f.name),
            f.params.len(),
            MAX_LIST,
            at,
        )?;
        at_most(
            format!("instructions in `{}`", f.name),
            f.code.len(),
            MAX_CODE,
            at,
        )?;
    }
    for (i, x) in m.externs.iter().enumerate() {
        let at = Place::Extern(i);
        at_most(
            format!("bytes in the name `{}`", short(&x.name)),
            x.name.len(),
            MAX_STRING,
            at,
        )?;
        at_most(
            format!("parameters of `{}`", x.name),
            x.params.len(),
            MAX_LIST,
            at,
        )?;
    }
    for (i, e) in m.events.iter().enumerate() {
        let at = Place::Event(i);
        at_most(
            format!("bytes in the name `{}`", short(&e.name)),
            e.name.len(),
            MAX_STRING,
            at,
        )?;
        at_most(
            format!("values of `@{}`", e.name),
            e.outputs.len(),
            MAX_LIST,
            at,
        )?;
    }
    for (i, b) in m.behaviours.iter().enumerate() {
        let at = Place::Behaviour(i);
        at_most(
            format!("bytes in the name `{}`", short(&b.name)),
            b.name.len(),
            MAX_STRING,
            at,
        )?;
        at_most(
            format!("parameters of `${}`", b.name),
            b.params.len(),
            MAX_LIST,
            at,
        )?;
    }
    for (i, r) in m.rules.iter().enumerate() {
        at_most(
            "handlers in one rule",
            r.handlers.len(),
            MAX_TABLE,
            Place::Rule(i),
        )?;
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
