//! Async calls in flight: which behaviour waits on each ticket, and the
//! completions the VM gives itself for externs the host does not provide.
#[allow(unused_imports)]
use crate::prelude::*;

use super::ids::BehId;
use super::Ticket;
use alloc::collections::BTreeMap;
use rpl_bytecode::Value;

#[derive(Clone, Default)]
pub struct Pending {
    calls: BTreeMap<Ticket, (BehId, u32)>,
    /// Completions due next tick, for externs the host does not provide.
    auto: Vec<(Ticket, Value)>,
    next: Ticket,
}

impl Pending {
    /// Hands every completion the VM gives itself to `f` (a fork's
    /// copying).
    pub fn fork_values(&mut self, f: &mut dyn FnMut(&mut Value)) {
        for (_, v) in &mut self.auto {
            f(v);
        }
    }

    pub fn new() -> Pending {
        Pending {
            next: 1,
            ..Pending::default()
        }
    }

    /// A new ticket for `b`'s call of extern `ext`.
    pub fn start(&mut self, b: BehId, ext: u32) -> Ticket {
        let t = self.next;
        self.next += 1;
        self.calls.insert(t, (b, ext));
        t
    }

    pub fn complete_later(&mut self, t: Ticket, v: Value) {
        self.auto.push((t, v));
    }

    /// The behaviour and extern of a ticket in flight.
    pub fn get(&self, t: Ticket) -> Option<(BehId, u32)> {
        self.calls.get(&t).copied()
    }

    /// Whether `t` was ever issued.
    pub fn issued(&self, t: Ticket) -> bool {
        t != 0 && t < self.next
    }

    /// Takes a ticket out of flight (completed or cancelled).
    pub fn take(&mut self, t: Ticket) -> Option<(BehId, u32)> {
        self.auto.retain(|(x, _)| *x != t);
        self.calls.remove(&t)
    }

    #[inline]
    pub fn has_auto(&self) -> bool {
        !self.auto.is_empty()
    }

    /// The VM's own completions due this tick, swapped into `out`.
    pub fn take_auto(&mut self, out: &mut Vec<(Ticket, Value)>) {
        out.clear();
        core::mem::swap(out, &mut self.auto);
    }

    pub fn iter(&self) -> impl Iterator<Item = (Ticket, BehId)> + '_ {
        self.calls.iter().map(|(&t, &(b, _))| (t, b))
    }
}
