//! Occurrences held for a rule that had no room for them (`queue(n)`,
//! `latest`: semantics §2.4), in the order they came, until it has.
#[allow(unused_imports)]
use crate::prelude::*;

use super::ids::RuleId;
use super::trace::Source;
use alloc::collections::VecDeque;
use rpl_bytecode::module::Overflow;
use rpl_bytecode::Value;

/// An occurrence of a rule's own event, kept: its values and its source.
pub type Kept = (Vec<Value>, Source);

/// What [`Held::hold`] did with an occurrence.
pub enum Holding {
    /// Kept, at the back of the queue.
    Queued,
    /// Not kept: the queue was full (or the rule drops).
    Full,
    /// Kept in place of the one held before (`latest`), which is given
    /// back, dropped.
    Replaced(Kept),
}

#[derive(Clone, Default)]
pub struct Held {
    /// Per rule, oldest first.
    queues: Vec<VecDeque<Kept>>,
    /// Rules with something held, sorted.
    waiting: Vec<RuleId>,
}

impl Held {
    /// Hands every held occurrence's values to `f` (a fork's copying).
    pub fn fork_values(&mut self, f: &mut dyn FnMut(&mut [Value])) {
        for q in &mut self.queues {
            for (args, _) in q.iter_mut() {
                f(args);
            }
        }
    }

    pub fn new(rules: usize) -> Held {
        Held {
            queues: (0..rules).map(|_| VecDeque::new()).collect(),
            waiting: Vec::new(),
        }
    }

    /// Keeps an occurrence for rule `r` as `overflow` says.
    pub fn hold(&mut self, r: RuleId, kept: Kept, overflow: Overflow) -> Holding {
        let q = &mut self.queues[r.ix()];
        let out = match overflow {
            Overflow::Drop => return Holding::Full,
            Overflow::Queue(n) if q.len() >= n as usize => return Holding::Full,
            Overflow::Queue(_) => {
                q.push_back(kept);
                Holding::Queued
            }
            Overflow::Latest => match q.pop_front() {
                Some(old) => {
                    q.push_back(kept);
                    Holding::Replaced(old)
                }
                None => {
                    q.push_back(kept);
                    Holding::Queued
                }
            },
        };
        if let Err(at) = self.waiting.binary_search(&r) {
            self.waiting.insert(at, r);
        }
        out
    }

    /// The oldest occurrence held for `r`.
    pub fn take(&mut self, r: RuleId) -> Option<Kept> {
        let k = self.queues.get_mut(r.ix())?.pop_front();
        if self.queues[r.ix()].is_empty() {
            if let Ok(at) = self.waiting.binary_search(&r) {
                self.waiting.remove(at);
            }
        }
        k
    }

    /// Whether anything is held for `r`.
    pub fn has(&self, r: RuleId) -> bool {
        self.queues.get(r.ix()).is_some_and(|q| !q.is_empty())
    }

    /// The rules with something held, by index.
    pub fn waiting(&self) -> &[RuleId] {
        &self.waiting
    }

    /// How many occurrences are held for `r`.
    pub fn len(&self, r: RuleId) -> usize {
        self.queues.get(r.ix()).map_or(0, VecDeque::len)
    }
}
