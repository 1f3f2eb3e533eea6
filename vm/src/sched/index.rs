//! The module's tables, indexed the way the tick looks them up: an event
//! finds its rules and detectors without a scan.
#[allow(unused_imports)]
use crate::prelude::*;

use super::ids::{BehId, EventId, RuleId};
use rpl_bytecode::module::EventSource;
use rpl_bytecode::Module;

#[derive(Clone)]
pub struct Index {
    /// Rules with a handler on each event, in source order.
    pub rules_by_event: Vec<Vec<RuleId>>,
    /// Events each rule handles in a nested handler, sorted.
    nested_events: Vec<Vec<EventId>>,
    /// Children of each handler, per rule, in source order.
    pub children: Vec<Vec<Vec<u32>>>,
    /// Detector events reading each sensor.
    pub detectors_by_sensor: Vec<Vec<EventId>>,
    /// Every detector event, in declaration order.
    pub detectors: Vec<EventId>,
    /// Each rule's level.
    pub level: Vec<u32>,
    /// Whether some rule's `>>` names rule r: only the behaviours such a
    /// rule owns can be preempted by a rule.
    pub preemptable: Vec<bool>,
    /// Each behaviour slot's behaviour and instance (`Module::instance_of`).
    pub slot: Vec<(u32, u16)>,
    /// Each behaviour's slots, instance 0 first.
    pub slots: Vec<Vec<BehId>>,
}

impl Index {
    pub fn new(m: &Module) -> Index {
        let mut rules_by_event = vec![Vec::new(); m.events.len()];
        let mut nested_events = Vec::with_capacity(m.rules.len());
        let mut children = Vec::with_capacity(m.rules.len());
        for (ri, r) in m.rules.iter().enumerate() {
            let rule = RuleId(ri as u32);
            let mut kids = vec![Vec::new(); r.handlers.len()];
            let mut nested = Vec::new();
            for (hi, h) in r.handlers.iter().enumerate() {
                if let Some(p) = h.parent {
                    kids[p as usize].push(hi as u32);
                    nested.push(EventId(h.event));
                }
                let list: &mut Vec<RuleId> = &mut rules_by_event[h.event as usize];
                if list.last() != Some(&rule) {
                    list.push(rule);
                }
            }
            nested.sort_unstable();
            nested.dedup();
            nested_events.push(nested);
            children.push(kids);
        }
        let mut detectors_by_sensor = vec![Vec::new(); m.sensors.len()];
        let mut detectors = Vec::new();
        for (ei, e) in m.events.iter().enumerate() {
            if let EventSource::Detector { inputs, .. } = &e.source {
                detectors.push(EventId(ei as u32));
                for &s in inputs {
                    detectors_by_sensor[s as usize].push(EventId(ei as u32));
                }
            }
        }
        let mut preemptable = vec![false; m.rules.len()];
        for r in &m.rules {
            for &p in &r.preempts {
                if let Some(x) = preemptable.get_mut(p as usize) {
                    *x = true;
                }
            }
        }
        let slot: Vec<(u32, u16)> = (0..m.behaviour_slots() as u32)
            .map(|s| m.instance_of(s).unwrap_or((0, 0)))
            .collect();
        let mut slots = vec![Vec::new(); m.behaviours.len()];
        for (s, &(b, _)) in slot.iter().enumerate() {
            slots[b as usize].push(BehId(s as u32));
        }
        for v in &mut slots {
            v.sort_by_key(|s| slot[s.ix()].1);
        }
        Index {
            slot,
            slots,
            preemptable,
            rules_by_event,
            nested_events,
            children,
            detectors_by_sensor,
            detectors,
            level: m.rules.iter().map(|r| r.level).collect(),
        }
    }

    /// Whether rule `r` has a nested handler on `e`, so that an occurrence
    /// of `e` emitted from within its activation keeps it alive.
    pub fn nested_handles(&self, r: RuleId, e: EventId) -> bool {
        self.nested_events[r.ix()].binary_search(&e).is_ok()
    }
}
