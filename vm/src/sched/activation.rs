//! Rule activations: up to `parallel` live activations per rule (one
//! unless the rule says more), each with the path of handlers it has
//! entered and what keeps it alive.
//!
//! An activation lives while a behaviour it owns is live, or while an event
//! emitted from within it (by its handlers, its behaviours or their hooks)
//! that one of its nested handlers handles still waits to be dispatched.
//! When neither holds it ends at once, so the next occurrence of its event
//! starts a new activation.
#[allow(unused_imports)]
use crate::prelude::*;

use super::ids::{ActId, RuleId};
use rpl_bytecode::module::RuleDef;

#[derive(Clone)]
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

#[derive(Clone)]
pub struct Activations {
    /// Every rule's activation slots, rule after rule: rule r's are
    /// `first[r]..first[r + 1]`.
    acts: Vec<Option<Activation>>,
    first: Vec<u32>,
    /// Live activations of each rule.
    live: Vec<u16>,
    next_serial: u64,
    /// Rules that preempt others (`>>`), by index.
    preempting: Vec<bool>,
    /// Rules with a live activation that preempt others, so arbitration
    /// never scans the others. Sorted by rule.
    live_preemptors: Vec<RuleId>,
    /// Path buffers of ended activations, reused.
    spare: Vec<Vec<u32>>,
}

impl Activations {
    pub fn new(rules: &[RuleDef]) -> Activations {
        let mut first = Vec::with_capacity(rules.len() + 1);
        let mut n = 0u32;
        for r in rules {
            first.push(n);
            n += u32::from(r.parallel.max(1));
        }
        first.push(n);
        Activations {
            acts: (0..n).map(|_| None).collect(),
            first,
            live: vec![0; rules.len()],
            next_serial: 1,
            preempting: rules.iter().map(|r| !r.preempts.is_empty()).collect(),
            live_preemptors: Vec::new(),
            spare: Vec::new(),
        }
    }

    fn slots(&self, r: RuleId) -> core::ops::Range<usize> {
        self.first[r.ix()] as usize..self.first[r.ix() + 1] as usize
    }

    /// The activation of a rule of one (its nested handlers look here).
    pub fn get(&self, r: RuleId) -> Option<&Activation> {
        self.acts.get(self.at(r, 0)?).and_then(Option::as_ref)
    }

    /// Where slot `slot` of rule `r` is in `acts`.
    fn at(&self, r: RuleId, slot: u16) -> Option<usize> {
        Some(*self.first.get(r.ix())? as usize + slot as usize)
    }

    /// Whether rule `r` has a live activation.
    pub fn is_live(&self, r: RuleId) -> bool {
        self.live.get(r.ix()).is_some_and(|&n| n > 0)
    }

    /// Whether rule `r` may start another activation now.
    pub fn room(&self, r: RuleId) -> bool {
        (self.live[r.ix()] as usize) < self.slots(r).len()
    }

    /// The activation `id`, if it is still live.
    pub fn current(&mut self, id: ActId) -> Option<&mut Activation> {
        let at = self.at(id.rule, id.slot)?;
        self.acts
            .get_mut(at)
            .and_then(Option::as_mut)
            .filter(|a| a.id == id)
    }

    /// The activation `id`, if it is still live, to read.
    pub fn find(&self, id: ActId) -> Option<&Activation> {
        let at = self.at(id.rule, id.slot)?;
        self.acts
            .get(at)
            .and_then(Option::as_ref)
            .filter(|a| a.id == id)
    }

    /// The path of a rule of one.
    pub fn path(&mut self, r: RuleId) -> Option<&mut Vec<u32>> {
        let at = self.at(r, 0)?;
        self.acts
            .get_mut(at)
            .and_then(Option::as_mut)
            .map(|a| &mut a.path)
    }

    /// Starts an activation of `r` at its top handler, in its lowest free
    /// slot (the caller has checked [`Activations::room`]). Returns it and
    /// whether the rule preempts others (arbitration must run).
    pub fn start(&mut self, r: RuleId) -> (ActId, bool) {
        let slots = self.slots(r);
        let at = self.acts[slots.clone()]
            .iter()
            .position(Option::is_none)
            .unwrap_or(0);
        let id = ActId {
            rule: r,
            serial: self.next_serial,
            slot: at as u16,
        };
        self.next_serial += 1;
        let mut path = self.spare.pop().unwrap_or_default();
        path.clear();
        path.push(0);
        let slot = &mut self.acts[slots.start + at];
        if slot.is_none() {
            self.live[r.ix()] += 1;
        }
        *slot = Some(Activation {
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

    /// Ends each of `r`'s activations that nothing holds, lowest slot
    /// first, and calls `ended` with each one's slot.
    pub fn end_idle(&mut self, r: RuleId, mut ended: impl FnMut(u16)) {
        let slots = self.slots(r);
        for (k, at) in slots.enumerate() {
            let slot = &mut self.acts[at];
            if !slot.as_ref().is_some_and(Activation::idle) {
                continue;
            }
            if let Some(a) = slot.take() {
                self.spare.push(a.path);
                self.live[r.ix()] -= 1;
                ended(k as u16);
            }
        }
        if self.live[r.ix()] == 0 {
            if let Ok(at) = self.live_preemptors.binary_search(&r) {
                self.live_preemptors.remove(at);
            }
        }
    }

    pub fn live_preemptors(&self) -> &[RuleId] {
        &self.live_preemptors
    }

    /// Every live activation, by rule and slot.
    pub fn iter(&self) -> impl Iterator<Item = &Activation> {
        self.acts.iter().flatten()
    }

    pub fn preempts(&self, r: RuleId) -> bool {
        self.preempting[r.ix()]
    }
}
