//! Which behaviours execute this tick: the ready queue, ordered as the
//! execute phase takes it (level high first, then join order), and the
//! sleepers (`sleepers.rs`), ordered by the tick their `wait` is due. Each
//! knows whether a behaviour is in it, so adding and removing are exact.
//!
//! Neither allocates once its buffers have grown to the run's size: a
//! behaviour's slot (`queued`, and the sleepers' own) is the truth, and
//! the ordered buffers beside it may hold stale entries, which are skipped
//! when read and dropped when the buffer is compacted. (Ordered sets
//! allocated a node on one insert in three at 10,000 waking behaviours.)
#[allow(unused_imports)]
use crate::prelude::*;

use super::ids::BehId;
use super::sleepers::Sleepers;
use core::cmp::Reverse;

/// The ready queue's order: level (high first), then join order.
pub type ReadyKey = (Reverse<u32>, u64, BehId);

#[derive(Clone)]
pub struct Queues {
    /// Keys pushed since the last compaction, possibly stale or repeated.
    ready: Vec<ReadyKey>,
    /// The key each behaviour is queued under: the truth.
    queued: Vec<Option<ReadyKey>>,
    ready_count: usize,
    sleepers: Sleepers,
}

impl Queues {
    pub fn new(behaviours: usize) -> Queues {
        Queues {
            ready: Vec::new(),
            queued: vec![None; behaviours],
            ready_count: 0,
            sleepers: Sleepers::new(behaviours),
        }
    }

    /// Puts `b` in the ready queue under `key`, or takes it out (`None`).
    pub fn set_ready(&mut self, b: BehId, key: Option<ReadyKey>) {
        let slot = &mut self.queued[b.ix()];
        if *slot == key {
            return;
        }
        match (slot.is_some(), key.is_some()) {
            (false, true) => self.ready_count += 1,
            (true, false) => self.ready_count -= 1,
            _ => {}
        }
        *slot = key;
        if let Some(k) = key {
            // Queued again under the key it had (a behaviour that waits
            // a tick and wakes): its old entry, now true again, serves.
            if self.ready.last() == Some(&k) {
                return;
            }
            self.ready.push(k);
            if self.ready.len() > 2 * self.ready_count + 64 {
                let queued = &self.queued;
                self.ready.retain(|k| queued[k.2.ix()] == Some(*k));
            }
        }
    }

    pub fn is_ready(&self, b: BehId) -> bool {
        self.queued[b.ix()].is_some()
    }

    pub fn ready_key(&self, b: BehId) -> Option<ReadyKey> {
        self.queued[b.ix()]
    }

    /// The ready queue in order, copied into `out`.
    pub fn ready_into(&mut self, out: &mut Vec<ReadyKey>) {
        out.clear();
        // One key (a lone behaviour woken): nothing to order.
        if let [k] = self.ready[..] {
            if self.queued[k.2.ix()] == Some(k) {
                out.push(k);
            } else {
                self.ready.clear();
            }
            return;
        }
        let queued = &self.queued;
        self.ready.retain(|k| queued[k.2.ix()] == Some(*k));
        // In order already (one behaviour, or woken in key order, perhaps
        // queued twice under one key) is checked in one pass; only
        // otherwise sorted.
        if !self.ready.is_sorted() {
            self.ready.sort_unstable();
        }
        self.ready.dedup();
        out.extend_from_slice(&self.ready);
    }

    pub fn sleep(&mut self, b: BehId, until: u64) {
        self.sleepers.sleep(b, until);
    }

    pub fn unsleep(&mut self, b: BehId, until: u64) {
        self.sleepers.unsleep(b, until);
    }

    pub fn is_sleeping(&self, b: BehId, until: u64) -> bool {
        self.sleepers.is_sleeping(b, until)
    }

    pub fn sleepers_len(&self) -> usize {
        self.sleepers.len()
    }

    /// The tick the first sleeper wakes (`u64::MAX` when none sleeps).
    #[inline]
    pub fn next_wake(&self) -> u64 {
        self.sleepers.next_wake()
    }

    /// Takes the next sleeper due at or before `tick`, earliest tick first,
    /// then lowest behaviour index.
    #[inline]
    pub fn pop_due(&mut self, tick: u64) -> Option<BehId> {
        self.sleepers.pop_due(tick)
    }

    pub fn is_empty_ready(&self) -> bool {
        self.ready_count == 0
    }
}
