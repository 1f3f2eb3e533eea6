//! What arbitration (`arbitrate.rs`, phase 4) works from and keeps between
//! ticks: which live behaviours it must look at, who holds each resource,
//! and whether anything it decides on changed. One type, so that the
//! scheduler's other state cannot be mistaken for it.
#[allow(unused_imports)]
use crate::prelude::*;

use super::ids::BehId;
use alloc::collections::BTreeSet;

#[derive(Clone)]
pub struct Contention {
    /// Live behaviours, so that arbitration never scans the idle ones.
    pub live: BTreeSet<BehId>,
    /// The live behaviours that use a resource: all arbitration looks at
    /// while no `>>` rule is live (or was at the last arbitration).
    pub users: BTreeSet<BehId>,
    /// The live behaviours that a rule some `>>` names owns: with the
    /// users, all arbitration looks at while a `>>` rule is live (no
    /// other behaviour can be preempted, by a rule or for a resource).
    pub preemptable: BTreeSet<BehId>,
    /// A `>>` rule was live at the last arbitration.
    pub preempting: bool,
    /// Resource to the behaviour holding it.
    pub holder: Vec<Option<BehId>>,
    /// Something that arbitration decides on changed.
    pub dirty: bool,
}

impl Contention {
    /// No behaviour live, `resources` resources free.
    pub fn new(resources: usize) -> Contention {
        Contention {
            live: BTreeSet::new(),
            users: BTreeSet::new(),
            preemptable: BTreeSet::new(),
            preempting: false,
            holder: vec![None; resources],
            dirty: false,
        }
    }
}

/// What bounded code is running outside a behaviour, so that its calls,
/// logs and emits are traced as that code's.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Running {
    /// A hook (`on suspend`, `on resume`).
    pub hook: bool,
    /// A rule's handler: (rule, handler).
    pub handler: Option<(u32, u32)>,
}
