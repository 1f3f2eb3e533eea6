//! Event occurrences: those emitted this tick (dispatched next tick) and
//! those collected for this tick's dispatch, each with the activations it
//! holds open (see `activation.rs`).
#[allow(unused_imports)]
use crate::prelude::*;

use super::ids::{ActId, EventId};
use super::trace::Source;
use core::ops::Range;
use rpl_bytecode::Value;

#[derive(Clone)]
pub struct Emitted {
    pub event: EventId,
    pub args: Vec<Value>,
    pub source: Source,
    pub holds: Range<u32>,
}

#[derive(Clone)]
pub struct Occ {
    pub event: EventId,
    pub args: Vec<Value>,
    pub source: Source,
    holds: Range<u32>,
}

#[derive(Clone, Default)]
pub struct Events {
    next: Vec<Emitted>,
    next_holds: Vec<ActId>,
    /// This tick's occurrences, in collection order.
    pub now: Vec<Occ>,
    now_holds: Vec<ActId>,
    spare: Vec<Emitted>,
}

impl Events {
    /// Hands every occurrence's values to `f` (a fork's copying).
    pub fn fork_values(&mut self, f: &mut dyn FnMut(&mut [Value])) {
        for e in self.next.iter_mut().chain(&mut self.spare) {
            f(&mut e.args);
        }
        for o in &mut self.now {
            f(&mut o.args);
        }
    }

    /// Queues an occurrence for the next tick, holding `holds` open.
    pub fn emit(
        &mut self,
        event: EventId,
        args: Vec<Value>,
        source: Source,
        holds: impl Iterator<Item = ActId>,
    ) {
        let start = self.next_holds.len() as u32;
        self.next_holds.extend(holds);
        let end = self.next_holds.len() as u32;
        self.next.push(Emitted {
            event,
            args,
            source,
            holds: start..end,
        });
    }

    /// Whether nothing was emitted for the next tick and nothing is left of
    /// this one (an idle tick skips the buffer swaps).
    #[inline]
    pub fn quiet(&self) -> bool {
        self.next.is_empty() && self.now.is_empty()
    }

    /// Whether anything was emitted for the next tick.
    #[inline]
    pub fn any_next(&self) -> bool {
        !self.next.is_empty()
    }

    /// Starts collecting a tick: what was emitted last tick, in order.
    /// The caller pushes each back with [`Events::collect`].
    pub fn begin(&mut self) -> Vec<Emitted> {
        self.now.clear();
        self.now_holds.clear();
        core::mem::swap(&mut self.now_holds, &mut self.next_holds);
        let mut last = core::mem::take(&mut self.spare);
        core::mem::swap(&mut last, &mut self.next);
        last
    }

    /// Gives back the buffer [`Events::begin`] returned, emptied.
    pub fn end(&mut self, mut last: Vec<Emitted>) {
        last.clear();
        self.spare = last;
    }

    /// Adds an occurrence for this tick (an emitted one keeps its holds;
    /// others hold nothing: `0..0`).
    pub fn collect(&mut self, event: EventId, args: Vec<Value>, source: Source, holds: Range<u32>) {
        self.now.push(Occ {
            event,
            args,
            source,
            holds,
        });
    }

    /// The activations occurrence `oi` holds open.
    pub fn holds(&self, oi: usize) -> &[ActId] {
        let r = &self.now[oi].holds;
        &self.now_holds[r.start as usize..r.end as usize]
    }

    /// Emitted occurrences waiting for the next tick.
    pub fn queued(&self) -> impl Iterator<Item = (EventId, &[ActId])> {
        self.next.iter().map(|e| {
            (
                e.event,
                &self.next_holds[e.holds.start as usize..e.holds.end as usize],
            )
        })
    }
}
