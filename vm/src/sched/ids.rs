//! Typed indices, so that a behaviour can never be passed where a rule is
//! meant. Each is the index in its module table; records keep the raw
//! index and get names only at the JSON edge.
#[allow(unused_imports)]
use crate::prelude::*;

macro_rules! id {
    ($(#[$doc:meta])* $name:ident) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
        pub struct $name(pub u32);

        impl $name {
            /// The index into the module table.
            pub fn ix(self) -> usize {
                self.0 as usize
            }
        }
    };
}

id!(
    /// A `$Behaviour`.
    BehId
);
id!(
    /// An event rule `#...`.
    RuleId
);
id!(
    /// An `@Event`.
    EventId
);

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
}
