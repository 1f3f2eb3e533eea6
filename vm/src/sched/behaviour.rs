//! A behaviour's lifecycle, as one enum instead of a set of flags.
//!
//! A behaviour is idle (never joined, or ended: finished, quit, faulted) or
//! live. A live one is *active* unless something holds it: an explicit
//! `suspend` (kept apart from preemption, as `resume` lifts only that) or a
//! preemption by arbitration. What it is blocked on when active is its
//! [`Block`]. Hooks run on the edges of "active", so they alternate by
//! construction (see `Vm::set_hold`).
#[allow(unused_imports)]
use crate::prelude::*;

use super::ids::{ActId, BehId, RuleId};
use super::trace::{Reason, State};
use super::Ticket;
use crate::thread::Thread;
use rpl_bytecode::Value;

/// What an active behaviour is blocked on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Block {
    Ready,
    /// `wait d`, due on this tick (in the sleeper queue).
    Sleep(u64),
    /// A `wait d` stopped while the behaviour is held: ticks left.
    Frozen(u64),
    /// `wait until`: checked every tick when it runs.
    Until,
    /// `wait until` on one sensor: checked again when the inputs change
    /// it (it is then `Until`); on the sensor's waiters list meanwhile.
    UntilSensor(u32),
    /// An async call in flight.
    Async(Ticket),
}

/// The deadline of an async call made with `within`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Deadline {
    /// While active: the tick it passes on (in the sleeper queue).
    At(u64),
    /// While held: the ticks left. The clock stops, as a `wait`'s does.
    Left(u64),
}

/// Why arbitration preempts a behaviour.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Preempt {
    /// A live `>>` rule over every rule that owns it.
    Rule(RuleId),
    /// A resource it uses is held by a behaviour that goes first.
    Resource { resource: u32, holder: BehId },
}

/// What keeps a live behaviour from running, as the trace names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Hold {
    Suspended(RuleId),
    Preempted(Preempt),
}

impl Hold {
    /// The trace reason for a record into this held state.
    pub fn reason(self) -> Reason {
        match self {
            Hold::Suspended(rule) => Reason::Suspend { rule: rule.0 },
            Hold::Preempted(Preempt::Rule(rule)) => Reason::PreemptedBy { rule: rule.0 },
            Hold::Preempted(Preempt::Resource { resource, holder }) => Reason::Resource {
                resource,
                holder: holder.0,
            },
        }
    }
}

/// A joined behaviour that has not ended.
#[derive(Clone)]
pub struct Live {
    pub thread: Thread,
    /// The activations that joined it, the first joiner first. A join by
    /// another live activation adopts it rather than being lost.
    pub owners: Vec<ActId>,
    /// The highest level among its owners' rules.
    pub level: u32,
    pub join_seq: u64,
    pub args: Vec<Value>,
    pub suspended: Option<RuleId>,
    pub preempted: Option<Preempt>,
    pub block: Block,
    /// A completion that arrived while it was held, delivered when it
    /// continues.
    pub parked: Option<Value>,
    /// The deadline of its async call, if it was made with `within`.
    pub deadline: Option<Deadline>,
    /// Consecutive ticks on which it spent its whole slice.
    pub slice_streak: u64,
    /// Consecutive ticks on which the budget skipped it.
    pub skip_streak: u64,
    /// The tick it last ran in (`u64::MAX`: not yet), so that one that
    /// becomes running at the end of a tick runs in it, and only once.
    pub ran_tick: u64,
}

impl Live {
    pub fn hold(&self) -> Option<Hold> {
        self.suspended
            .map(Hold::Suspended)
            .or(self.preempted.map(Hold::Preempted))
    }

    pub fn active(&self) -> bool {
        self.suspended.is_none() && self.preempted.is_none()
    }

    /// Whether it belongs in the ready queue.
    pub fn runnable(&self) -> bool {
        self.active() && matches!(self.block, Block::Ready | Block::Until)
    }

    pub fn owned_by(&self, act: ActId) -> bool {
        self.owners.contains(&act)
    }
}

// One `Life` per declared behaviour, allocated once with the VM: a boxed
// `Live` would make every join allocate, so the size difference stays.
#[allow(clippy::large_enum_variant)]
#[derive(Clone)]
pub enum Life {
    /// Never joined (`Inactive`) or ended (`Finished`, `Quit`, `Faulted`).
    Idle(State),
    Live(Live),
}

#[derive(Clone)]
pub struct Beh {
    pub life: Life,
    /// The state and hold last traced, so that a record is written exactly
    /// when either changes.
    pub shown: (State, Option<Hold>),
}

impl Beh {
    pub fn inactive() -> Beh {
        Beh {
            life: Life::Idle(State::Inactive),
            shown: (State::Inactive, None),
        }
    }

    pub fn live(&self) -> Option<&Live> {
        match &self.life {
            Life::Live(l) => Some(l),
            Life::Idle(_) => None,
        }
    }

    pub fn live_mut(&mut self) -> Option<&mut Live> {
        match &mut self.life {
            Life::Live(l) => Some(l),
            Life::Idle(_) => None,
        }
    }

    pub fn state(&self) -> State {
        match &self.life {
            Life::Idle(s) => *s,
            Life::Live(l) if l.suspended.is_some() => State::Suspended,
            Life::Live(l) if l.preempted.is_some() => State::Preempted,
            Life::Live(l) if l.block == Block::Ready => State::Running,
            Life::Live(_) => State::Waiting,
        }
    }

    /// The state and hold as the trace should show them now.
    pub fn seen(&self) -> (State, Option<Hold>) {
        (self.state(), self.live().and_then(Live::hold))
    }
}
