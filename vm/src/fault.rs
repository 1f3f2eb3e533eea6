//! Faults: runtime errors of one thread. A fault is a value, never a panic;
//! it ends the thread that raised it and nothing else.
#[allow(unused_imports)]
use crate::prelude::*;

use core::fmt;
use rpl_stdlib::NativeFault;

/// What went wrong.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FaultKind {
    /// Integer division or remainder by zero.
    DivisionByZero,
    /// An integer or duration result out of range.
    Overflow,
    /// More nested calls than the VM's call-depth limit.
    CallDepth,
    /// A new string would pass the VM's string memory limit, or its
    /// memory limit.
    StringLimit,
    /// A call's registers would pass the VM's memory limit.
    MemoryLimit,
    /// The host ran a thread made for another program (host API misuse).
    ForeignThread,
    /// Too many events queued in one tick.
    EventQueueFull,
    /// Too many bytes logged in one tick.
    LogLimit,
    /// Detectors, handlers and hooks ran past the tick's bounded-code
    /// budget.
    BoundedBudget,
    /// A conversion with no answer (`int("x")`, `int(NaN)`).
    Conversion(String),
    /// An argument outside a native's domain.
    Domain(&'static str),
    /// `assert(false, message)`.
    Assert(String),
    /// The host's extern reported a failure.
    Extern {
        /// The extern.
        name: String,
        /// The host's message.
        message: String,
    },
    /// The host's extern returned a value of the wrong type.
    ExternResult {
        /// The extern.
        name: String,
    },
    /// A function with a result type ended without `return`.
    MissingReturn,
    /// A list index outside `0..len`.
    IndexOutOfRange {
        /// The index.
        index: i64,
        /// The list's length.
        len: usize,
    },
    /// `push` onto a list at its capacity.
    ListFull {
        /// The capacity.
        cap: u16,
    },
    /// `pop` from an empty list.
    ListEmpty,
    /// `min` or `max` of an empty list.
    MinMaxEmpty,
    /// `insert` into a list at its capacity.
    InsertFull {
        /// The capacity.
        cap: u16,
    },
    /// `m.get(k)` of a key the map does not have.
    NoKey {
        /// The key, as the message shows it.
        key: String,
    },
    /// `m.insert(k, v)` of a new key into a full map.
    MapFull {
        /// The capacity.
        cap: u16,
    },
    /// An operation named an instance past its behaviour's bound.
    NoInstance {
        /// The instance named.
        k: i64,
        /// The bound.
        bound: u16,
    },
    /// A register held a value of the wrong kind. Verified modules never
    /// get here; the check keeps the VM memory-safe regardless.
    TypeConfusion,
    /// One instruction's work on an aggregate (a compare, a format, a
    /// copy: `rpl_bytecode::work`) passes the most fuel its thread is ever
    /// given at once: a behaviour's slice, or the tick's bounded budget.
    WorkLimit {
        /// That most.
        most: u64,
    },
}

impl FaultKind {
    pub(crate) fn from_native(f: NativeFault) -> FaultKind {
        match f {
            NativeFault::Overflow => FaultKind::Overflow,
            NativeFault::Conversion(m) => FaultKind::Conversion(m),
            NativeFault::Domain(m) => FaultKind::Domain(m),
            NativeFault::StringLimit => FaultKind::StringLimit,
            NativeFault::Assert(m) => FaultKind::Assert(m),
            NativeFault::BadArgument => FaultKind::TypeConfusion,
        }
    }
}

impl fmt::Display for FaultKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FaultKind::DivisionByZero => f.write_str("division by zero"),
            FaultKind::Overflow => f.write_str("integer overflow"),
            FaultKind::IndexOutOfRange { index, len } => {
                write!(f, "index {index} out of range for a list of length {len}")
            }
            FaultKind::ListFull { cap } => write!(f, "push onto a full list (capacity {cap})"),
            FaultKind::ListEmpty => f.write_str("pop from an empty list"),
            FaultKind::MinMaxEmpty => f.write_str("min or max of an empty list"),
            FaultKind::InsertFull { cap } => {
                write!(f, "insert into a full list (capacity {cap})")
            }
            FaultKind::NoKey { key } => write!(f, "key {key} not in the map"),
            FaultKind::MapFull { cap } => write!(f, "insert into a full map (capacity {cap})"),
            FaultKind::NoInstance { k, bound } => {
                write!(f, "instance {k} out of range for a behaviour of {bound} instances")
            }
            FaultKind::CallDepth => f.write_str("call depth limit exceeded"),
            FaultKind::StringLimit => f.write_str("string memory limit exceeded"),
            FaultKind::MemoryLimit => f.write_str("memory limit exceeded (registers and strings)"),
            FaultKind::ForeignThread => f.write_str("the thread was made for another program"),
            FaultKind::EventQueueFull => f.write_str("too many events emitted in one tick"),
            FaultKind::LogLimit => f.write_str("log output limit for one tick exceeded"),
            FaultKind::BoundedBudget => f.write_str(
                "bounded-code budget for one tick exhausted (detectors, handlers and hooks)",
            ),
            FaultKind::Conversion(m) => write!(f, "failed conversion: {m}"),
            FaultKind::Domain(m) => f.write_str(m),
            FaultKind::Assert(m) => write!(f, "assertion failed: {m}"),
            FaultKind::Extern { name, message } => write!(f, "extern `{name}` failed: {message}"),
            FaultKind::ExternResult { name } => {
                write!(f, "extern `{name}` returned a value of the wrong type")
            }
            FaultKind::MissingReturn => f.write_str("function ended without returning a value"),
            FaultKind::TypeConfusion => f.write_str("register holds a value of the wrong kind"),
            FaultKind::WorkLimit { most } => write!(
                f,
                "one instruction's work on a record or list passes the {most} instructions its thread may run at once"
            ),
        }
    }
}

/// A fault and where it happened.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Fault {
    /// What went wrong.
    pub kind: FaultKind,
    /// The function, by index, and the instruction.
    pub func: u32,
    /// The instruction's index in the function's code.
    pub pc: u32,
    /// The source line, when the module has a line table.
    pub line: Option<u32>,
    /// For a program of several files: the file the line is in.
    pub file: Option<String>,
    /// The function's name, for messages.
    pub func_name: String,
}

/// The source's name for compiled function `name` (the compiler's
/// naming, `compiler/src/codegen`): `#R.S@E` is a handler of `@E` in rule
/// `#R`, `@E.detector` the detector of `@E`, `$B.on_quit` a hook.
pub fn source_name(name: &str) -> String {
    if let Some(rest) = name.strip_prefix('#') {
        if let Some((rule, ev)) = rest.split_once('@') {
            let rule = rule.split('.').next().unwrap_or(rule);
            return format!("the handler of @{ev} in rule #{rule}");
        }
    }
    if let Some(ev) = name.strip_suffix(".detector") {
        return format!("the detector of {ev}");
    }
    if let Some((b, hook)) = name.split_once(".on_") {
        if b.starts_with('$') {
            return format!("`on {hook}` of {b}");
        }
    }
    if name.starts_with('$') {
        return name.to_owned();
    }
    format!("`{name}`")
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} in {}", self.kind, source_name(&self.func_name))?;
        match (&self.file, self.line) {
            (Some(file), Some(l)) => write!(f, " at {file}:{l}"),
            (None, Some(l)) => write!(f, " at line {l}"),
            _ => write!(f, " at pc {}", self.pc),
        }
    }
}

impl core::error::Error for Fault {}
