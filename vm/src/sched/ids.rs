//! The scheduler's ids: the module's rows (`rpl_bytecode::ids`, the one
//! definition the compiler and the host use too) and an activation.
#[allow(unused_imports)]
use crate::prelude::*;

pub use rpl_bytecode::ids::{BehId, EventId, RuleId};

/// Event 0 of every module is the runtime's `@Fault`.
pub const FAULT: EventId = EventId(rpl_bytecode::module::FAULT_EVENT);

/// One activation of a rule: the rule and a serial number unique in the
/// run, so that a stale reference to an ended activation is never taken
/// for the rule's current one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct ActId {
    /// The rule it is an activation of.
    pub rule: RuleId,
    /// Which activation of that rule, counting from 0.
    pub serial: u64,
    /// Its place among the rule's live activations (`parallel(n)`: 0 to
    /// n - 1; always 0 for a rule of one).
    pub slot: u16,
}
