//! Which behaviours execute this tick: the ready queue, ordered as the
//! execute phase takes it (level high first, then join order), and the
//! sleepers, ordered by the tick their `wait` is due. Each knows whether a
//! behaviour is in it, so adding and removing are exact.
#[allow(unused_imports)]
use crate::prelude::*;

use super::ids::BehId;
use alloc::collections::BTreeSet;
use core::cmp::Reverse;

/// The ready queue's order: level (high first), then join order.
pub type ReadyKey = (Reverse<u32>, u64, BehId);

pub struct Queues {
    ready: BTreeSet<ReadyKey>,
    /// The key each behaviour is queued under.
    queued: Vec<Option<ReadyKey>>,
    sleepers: BTreeSet<(u64, BehId)>,
    /// The first sleeper's tick (`u64::MAX` when none sleeps).
    next_wake: u64,
}

impl Queues {
    pub fn new(behaviours: usize) -> Queues {
        Queues {
            ready: BTreeSet::new(),
            queued: vec![None; behaviours],
            sleepers: BTreeSet::new(),
            next_wake: u64::MAX,
        }
    }

    /// Puts `b` in the ready queue under `key`, or takes it out (`None`).
    pub fn set_ready(&mut self, b: BehId, key: Option<ReadyKey>) {
        let slot = &mut self.queued[b.ix()];
        if *slot == key {
            return;
        }
        if let Some(old) = slot.take() {
            self.ready.remove(&old);
        }
        if let Some(k) = key {
            self.ready.insert(k);
        }
        *slot = key;
    }

    pub fn is_ready(&self, b: BehId) -> bool {
        self.queued[b.ix()].is_some()
    }

    pub fn ready_key(&self, b: BehId) -> Option<ReadyKey> {
        self.queued[b.ix()]
    }

    /// The ready queue in order, copied into `out`.
    pub fn ready_into(&self, out: &mut Vec<ReadyKey>) {
        out.clear();
        out.extend(self.ready.iter().copied());
    }

    pub fn sleep(&mut self, b: BehId, until: u64) {
        self.sleepers.insert((until, b));
        self.next_wake = self.next_wake.min(until);
    }

    pub fn unsleep(&mut self, b: BehId, until: u64) {
        self.sleepers.remove(&(until, b));
        if until == self.next_wake {
            self.next_wake = self.sleepers.first().map_or(u64::MAX, |s| s.0);
        }
    }

    pub fn is_sleeping(&self, b: BehId, until: u64) -> bool {
        self.sleepers.contains(&(until, b))
    }

    pub fn sleepers_len(&self) -> usize {
        self.sleepers.len()
    }

    /// Takes the next sleeper due at or before `tick`.
    #[inline]
    pub fn pop_due(&mut self, tick: u64) -> Option<BehId> {
        if tick < self.next_wake {
            return None;
        }
        let &(t, b) = self.sleepers.first()?;
        self.unsleep(b, t);
        Some(b)
    }

    /// The tick the first sleeper wakes (`u64::MAX` when none sleeps).
    #[inline]
    pub fn next_wake(&self) -> u64 {
        self.next_wake
    }

    pub fn is_empty_ready(&self) -> bool {
        self.ready.is_empty()
    }
}
