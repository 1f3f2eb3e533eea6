//! Rule activations: at most one live activation per rule, with the path of
//! handlers it has entered and what keeps it alive.
//!
//! An activation lives while a behaviour it owns is live, or while an event
//! emitted from within it (by its handlers, its behaviours or their hooks)
//! that one of its nested handlers handles still waits to be dispatched.
//! When neither holds it ends at once, so the next occurrence of its event
//! starts a new activation.
#[allow(unused_imports)]
use crate::prelude::*;

use super::ids::{ActId, RuleId};

pub struct Activation {
    pub id: ActId,
    /// Entered handlers, from the top handler (index 0) down.
    pub path: Vec<u32>,
    /// Live behaviours it owns.
    pub live: u32,
    /// Emitted events held for its nested handlers, not yet dispatched.
    pub pending: u32,
}

impl Activation {
    pub fn idle(&self) -> bool {
        self.live == 0 && self.pending == 0
    }
}

pub struct Activations {
    acts: Vec<Option<Activation>>,
    next_serial: u64,
    /// Rules that preempt others (`>>`), by index.
    preempting: Vec<bool>,
    /// Live activations of preempting rules, so arbitration never scans the
    /// others.
    /// Sorted by rule.
    live_preemptors: Vec<RuleId>,
    /// Path buffers of ended activations, reused.
    spare: Vec<Vec<u32>>,
}

impl Activations {
    pub fn new(preempting: Vec<bool>) -> Activations {
        Activations {
            acts: (0..preempting.len()).map(|_| None).collect(),
            next_serial: 1,
            preempting,
            live_preemptors: Vec::new(),
            spare: Vec::new(),
        }
    }

    pub fn get(&self, r: RuleId) -> Option<&Activation> {
        self.acts.get(r.ix()).and_then(Option::as_ref)
    }

    /// The activation `id`, if it is still the rule's live one.
    pub fn current(&mut self, id: ActId) -> Option<&mut Activation> {
        self.acts
            .get_mut(id.rule.ix())
            .and_then(Option::as_mut)
            .filter(|a| a.id == id)
    }

    pub fn path(&mut self, r: RuleId) -> Option<&mut Vec<u32>> {
        self.acts
            .get_mut(r.ix())
            .and_then(Option::as_mut)
            .map(|a| &mut a.path)
    }

    /// Starts an activation of `r` at its top handler. Returns whether the
    /// rule preempts others (arbitration must run).
    pub fn start(&mut self, r: RuleId) -> (ActId, bool) {
        let id = ActId {
            rule: r,
            serial: self.next_serial,
        };
        self.next_serial += 1;
        let mut path = self.spare.pop().unwrap_or_default();
        path.clear();
        path.push(0);
        self.acts[r.ix()] = Some(Activation {
            id,
            path,
            live: 0,
            pending: 0,
        });
        let preempts = self.preempting[r.ix()];
        if preempts {
            if let Err(at) = self.live_preemptors.binary_search(&r) {
                self.live_preemptors.insert(at, r);
            }
        }
        (id, preempts)
    }

    /// Ends `r`'s activation if nothing holds it. Returns `Some(preempts)`
    /// when it ended.
    pub fn end_if_idle(&mut self, r: RuleId) -> Option<bool> {
        let slot = self.acts.get_mut(r.ix())?;
        if !slot.as_ref().is_some_and(Activation::idle) {
            return None;
        }
        let a = slot.take()?;
        self.spare.push(a.path);
        if let Ok(at) = self.live_preemptors.binary_search(&r) {
            self.live_preemptors.remove(at);
        }
        Some(self.preempting[r.ix()])
    }

    pub fn live_preemptors(&self) -> &[RuleId] {
        &self.live_preemptors
    }

    /// Every live activation, by rule.
    pub fn iter(&self) -> impl Iterator<Item = &Activation> {
        self.acts.iter().flatten()
    }

    pub fn preempts(&self, r: RuleId) -> bool {
        self.preempting[r.ix()]
    }
}
