//! Phases 1–3 of the tick: latch the sensors, collect the occurrences, and
//! dispatch them to the rules; with the bounded code they run (detectors,
//! handlers, hooks) and where what that code emits goes.
#[allow(unused_imports)]
use crate::prelude::*;

use super::held::Holding;
use super::ids::{ActId, BehId, EventId, RuleId, FAULT};
use super::trace::{Body, HookKind, RuleAction, Source};
use super::{Origin, TickInputs, Ticket, Vm};
use crate::probe::Runner;
use crate::thread::{Outcome, Thread};
use core::cmp::Reverse;
use rpl_bytecode::module::{EventSource, Overflow};
use rpl_bytecode::{Module, Str, Value};

/// Whether a sensor write of `new` over `old` changes nothing: a float by
/// its bits (a NaN written again is no change, -0.0 over 0.0 is one).
#[inline]
pub(super) fn same_reading(old: &Value, new: &Value) -> bool {
    match (old, new) {
        (Value::Float(a), Value::Float(b)) => a.to_bits() == b.to_bits(),
        (a, b) => a == b,
    }
}

impl Vm {
    /// Applies the host's sensor values; returns the detectors to run, in
    /// declaration order.
    pub(super) fn latch(&mut self, inputs: &TickInputs) -> Vec<EventId> {
        let mut run = core::mem::take(&mut self.scratch.detectors);
        run.clear();
        for (s, v) in &inputs.sensors {
            let slot = &mut self.inst.sensors[s.ix()];
            if !same_reading(slot, v) {
                *slot = v.clone();
                self.sensor_changed[s.ix()] = self.tick + 1;
                if !self.sensor_waiters[s.ix()].is_empty() {
                    self.wake_sensor_waiters(s.0);
                }
                for &e in &self.index.detectors_by_sensor[s.ix()] {
                    if self.detector_mark[e.ix()] != self.tick {
                        self.detector_mark[e.ix()] = self.tick;
                        run.push(e);
                    }
                }
            }
        }
        if self.tick == 0 {
            run.clear();
            run.extend_from_slice(&self.index.detectors);
        }
        run.sort_unstable();
        run
    }

    /// The `wait until`s parked on sensor `s`, which just changed, are
    /// checked again this tick: they go back to the ready queue (one held
    /// meanwhile goes there when it is active again).
    fn wake_sensor_waiters(&mut self, s: u32) {
        // Taken out while the behaviours are requeued, and put back empty
        // (its buffer kept).
        let mut waiters = core::mem::take(&mut self.sensor_waiters[s as usize]);
        for b in waiters.drain(..) {
            if let Some(l) = self.behs[b.ix()].live_mut() {
                if l.block == super::behaviour::Block::UntilSensor(s) {
                    l.block = super::behaviour::Block::Until;
                    self.requeue(b);
                }
            }
        }
        self.sensor_waiters[s as usize] = waiters;
    }

    /// Delivers the host's completions, then the VM's own.
    pub(super) fn complete_all(&mut self, inputs: &TickInputs) {
        for (t, r) in &inputs.completions {
            self.complete(*t, r.clone());
        }
        if !self.pending.has_auto() {
            return;
        }
        let mut auto = core::mem::take(&mut self.scratch.auto);
        self.pending.take_auto(&mut auto);
        for (t, v) in auto.drain(..) {
            self.complete(t, Ok(v));
        }
        self.scratch.auto = auto;
    }

    /// Phase 2: last tick's emitted events, the host's, due timers, then
    /// detectors.
    pub(super) fn collect(&mut self, inputs: &TickInputs, detectors: &[EventId]) {
        if !self.events.quiet() {
            let mut last = self.events.begin();
            for e in last.drain(..) {
                self.occur(e.event, e.args, e.source, 1, e.holds);
            }
            self.events.end(last);
        }
        for (e, args) in &inputs.events {
            self.occur(*e, args.clone(), Source::Host, 1, 0..0);
        }
        let now = self.now_us();
        while let Some((e, count)) = self.timers.pop_due(self.tick, now) {
            self.occur(e, Vec::new(), Source::Timer, count, 0..0);
        }
        for &e in detectors {
            self.run_detector(e);
        }
    }

    fn occur(
        &mut self,
        event: EventId,
        args: Vec<Value>,
        source: Source,
        count: u32,
        holds: core::ops::Range<u32>,
    ) {
        self.record(Body::Event {
            event: event.0,
            args: args.clone(),
            source,
            count,
        });
        self.events.collect(event, args, source, holds);
    }

    /// Phase 3: the occurrences held for rules that have room again, then
    /// every (rule, occurrence) pair, by level, occurrence, rule.
    pub(super) fn dispatch(&mut self) {
        if !self.held.waiting().is_empty() {
            self.release_all_held();
        }
        if self.events.now.is_empty() {
            return;
        }
        let mut pairs = core::mem::take(&mut self.scratch.pairs);
        pairs.clear();
        for (oi, occ) in self.events.now.iter().enumerate() {
            for &r in &self.index.rules_by_event[occ.event.ix()] {
                pairs.push((Reverse(self.index.level[r.ix()]), oi, r));
            }
        }
        pairs.sort_unstable();
        let mut args = Vec::new();
        for &(_, oi, r) in &pairs {
            let occ = &self.events.now[oi];
            let (event, source) = (occ.event, occ.source);
            args.clone_from(&occ.args);
            self.offer(r, event, source, &args);
            // The occurrence has reached the activations it held open.
            for i in 0..self.events.holds(oi).len() {
                let act = self.events.holds(oi)[i];
                if act.rule == r {
                    if let Some(a) = self.acts.current(act) {
                        a.pending -= 1;
                        self.check_end.push(r);
                    }
                }
            }
            self.settle();
        }
        self.scratch.pairs = pairs;
    }

    /// Offers the held occurrences of every rule with room, by level (high
    /// first), then rule.
    fn release_all_held(&mut self) {
        let mut rules: Vec<(Reverse<u32>, RuleId)> = self
            .held
            .waiting()
            .iter()
            .filter(|&&r| self.acts.room(r))
            .map(|&r| (Reverse(self.index.level[r.ix()]), r))
            .collect();
        rules.sort_unstable();
        for (_, r) in rules {
            self.release_held(r);
        }
    }

    /// Offers rule `r`'s held occurrences, oldest first, while it has room:
    /// each as if it occurred now (`released`, then `activated` or
    /// `guard_failed`).
    fn release_held(&mut self, r: RuleId) {
        let event = EventId(self.module().rules[r.ix()].handlers[0].event);
        while self.acts.room(r) {
            let Some((args, _)) = self.held.take(r) else {
                break;
            };
            self.held_record(r, event, RuleAction::Released, &args);
            self.activate(r, event, &args);
            self.settle();
        }
    }

    /// Runs rule `r`'s top handler on an occurrence; it starts an
    /// activation if its guard passes.
    fn activate(&mut self, r: RuleId, event: EventId, args: &[Value]) {
        let at = self.out.records.len();
        match self.run_handler(r, 0, args) {
            Some(true) => {
                let (id, preempts) = self.acts.start(r);
                self.arb.dirty |= preempts;
                self.rule_record_at(at, r, 0, event, RuleAction::Activated, id.slot);
                self.take_emitted(Origin::Act(id));
                self.apply_ops(id);
                self.check_end.push(r);
            }
            _ => self.take_emitted(Origin::Nobody),
        }
    }

    /// Offers an occurrence of `event` to rule `r`.
    fn offer(&mut self, r: RuleId, event: EventId, source: Source, args: &[Value]) {
        let top_event = EventId(self.module().rules[r.ix()].handlers[0].event);
        if event == top_event {
            // Held occurrences came first: they go first.
            if self.held.has(r) {
                self.release_held(r);
            }
            if self.acts.room(r) {
                self.activate(r, event, args);
            } else {
                self.overflow(r, event, source, args);
            }
            return;
        }
        let Some(act) = self.acts.get(r).map(|a| a.id) else {
            self.rule_record(
                r,
                self.first_handler(r, event),
                event,
                RuleAction::NotArmed,
                0,
            );
            return;
        };
        // The deepest armed handler for the event wins: children of the
        // entered handlers, from the bottom of the path up.
        let depths = self.acts.get(r).map_or(0, |a| a.path.len());
        let mut armed = false;
        for depth in (0..depths).rev() {
            let Some(node) = self.acts.get(r).and_then(|a| a.path.get(depth).copied()) else {
                break;
            };
            for ki in 0..self.index.children[r.ix()][node as usize].len() {
                let h = self.index.children[r.ix()][node as usize][ki];
                if self.module().rules[r.ix()].handlers[h as usize].event != event.0 {
                    continue;
                }
                armed = true;
                let at = self.out.records.len();
                let passed = self.run_handler(r, h, args);
                if passed == Some(true) {
                    if let Some(path) = self.acts.path(r) {
                        path.truncate(depth + 1);
                        path.push(h);
                    }
                    self.rule_record_at(at, r, h, event, RuleAction::Entered, 0);
                    self.take_emitted(Origin::Act(act));
                    self.apply_ops(act);
                    self.check_end.push(r);
                    return;
                }
                self.take_emitted(Origin::Act(act));
                // A handler that faults has taken the occurrence: no other
                // handler is offered it (semantics §2.7).
                if passed.is_none() {
                    return;
                }
            }
        }
        if !armed {
            self.rule_record(
                r,
                self.first_handler(r, event),
                event,
                RuleAction::NotArmed,
                0,
            );
        }
    }

    /// An occurrence of rule `r`'s own event with every activation it may
    /// have live: dropped, or held, as the rule's policy says; whatever is
    /// dropped is counted and traced.
    fn overflow(&mut self, r: RuleId, event: EventId, source: Source, args: &[Value]) {
        let policy = self.module().rules[r.ix()].overflow;
        let dropped = |vm: &mut Vm, source: Source| {
            vm.counters.ignored[r.ix()] += 1;
            if source == Source::Timer {
                vm.counters.overran[r.ix()] += 1;
            }
        };
        if policy == Overflow::Drop {
            self.rule_record(r, 0, event, RuleAction::IgnoredLive, 0);
            return dropped(self, source);
        }
        match self.held.hold(r, (args.to_vec(), source), policy) {
            Holding::Full => {
                self.held_record(r, event, RuleAction::QueueFull, args);
                dropped(self, source);
            }
            Holding::Queued => {
                self.held_record(r, event, RuleAction::Queued, args);
                self.counters.queued[r.ix()] += 1;
            }
            Holding::Replaced((old, from)) => {
                self.held_record(r, event, RuleAction::Superseded, &old);
                dropped(self, from);
                self.held_record(r, event, RuleAction::Queued, args);
                self.counters.queued[r.ix()] += 1;
            }
        }
    }

    /// A `rule` record about a held occurrence, with its values.
    fn held_record(&mut self, r: RuleId, event: EventId, action: RuleAction, args: &[Value]) {
        self.record(Body::Rule {
            rule: r.0,
            handler: 0,
            event: event.0,
            action,
            slot: 0,
            args: args.to_vec(),
        });
    }

    fn first_handler(&self, r: RuleId, event: EventId) -> u32 {
        self.module().rules[r.ix()]
            .handlers
            .iter()
            .position(|h| h.event == event.0)
            .unwrap_or(0) as u32
    }

    /// A handler's `activated` or `entered` record, placed before the
    /// records of what the handler did (from `at`): cause before effect.
    fn rule_record_at(
        &mut self,
        at: usize,
        r: RuleId,
        handler: u32,
        event: EventId,
        action: RuleAction,
        slot: u16,
    ) {
        self.rule_record(r, handler, event, action, slot);
        if let Some(rec) = self.out.records.pop() {
            let at = at.min(self.out.records.len());
            self.out.records.insert(at, rec);
        }
    }

    fn rule_record(
        &mut self,
        r: RuleId,
        handler: u32,
        event: EventId,
        action: RuleAction,
        slot: u16,
    ) {
        self.record(Body::Rule {
            rule: r.0,
            handler,
            event: event.0,
            action,
            slot,
            args: Vec::new(),
        });
    }

    /// Runs handler `h` of rule `r`; `Some(passed)` unless it faulted. A
    /// handler of `@Fault` that faults raises no further `@Fault`.
    fn run_handler(&mut self, r: RuleId, h: u32, args: &[Value]) -> Option<bool> {
        let m = self.module();
        let hd = &m.rules[r.ix()].handlers[h as usize];
        let (func, event) = (hd.func, EventId(hd.event));
        let n = m.funcs[func as usize].params.len();
        let who = move |m: &Module| format!("#{} @{}", r.0, m.events[event.ix()].name);
        let raise = event != FAULT;
        self.running.handler = Some((r.0, h));
        let out = self.run_bounded(func, &args[..n.min(args.len())], &who, None, raise);
        self.running.handler = None;
        match out {
            Some(Some(Value::Int(1))) => Some(true),
            Some(_) => {
                self.inst.effects.ops.clear();
                self.rule_record(r, h, event, RuleAction::GuardFailed, 0);
                Some(false)
            }
            None => {
                self.inst.effects.ops.clear();
                self.rule_record(r, h, event, RuleAction::Faulted, 0);
                None
            }
        }
    }

    /// Runs a bounded function to completion; returns its result, or
    /// `None` after a fault (traced, and `@Fault` raised if `raise`). What
    /// it emitted is left in the effects for the caller to take.
    pub(super) fn run_bounded(
        &mut self,
        func: u32,
        args: &[Value],
        who: &dyn Fn(&Module) -> String,
        behaviour: Option<BehId>,
        raise: bool,
    ) -> Option<Option<Value>> {
        let mut t = self.scratch.thread.take().unwrap_or_else(Thread::empty);
        if t.reset(self.inst.program(), func, args).is_err() {
            self.scratch.thread = Some(t);
            return None;
        }
        // A hook knows its instance.
        if let Some(b) = behaviour {
            t.set_instance(self.index.slot[b.ix()].1);
        }
        self.inst.effects.clear();
        let left = self
            .config
            .bounded_budget
            .saturating_sub(self.out.stats.bounded_instructions);
        let mut fuel = left;
        let mut out = self.inst.run_for(
            &mut t,
            &mut fuel,
            self.config.bounded_budget,
            Some(Runner::Bounded),
        );
        // A probe's pause: it sees the VM, and the run goes on.
        while matches!(out, Outcome::Paused) {
            self.pause(Runner::Bounded, Some(&t));
            out = self
                .inst
                .run_given(&mut t, &mut fuel, self.config.bounded_budget);
        }
        self.scratch.thread = Some(t);
        self.out.stats.bounded_instructions += left - fuel;
        self.drain_host(behaviour);
        let message = match out {
            Outcome::Finished(v) => return Some(v),
            Outcome::Faulted(f) => f.to_string(),
            // The tick's bounded code has run out: this run is the one
            // that crossed the budget, and it alone faults.
            Outcome::OutOfFuel => format!(
                "{} ({} instructions) in `{}`",
                crate::FaultKind::BoundedBudget,
                self.config.bounded_budget,
                who(self.module())
            ),
            // The verifier keeps waits and async calls out of bounded code.
            other => format!("bounded code cannot block ({other:?})"),
        };
        let name = who(self.module());
        let origin = match behaviour {
            Some(b) => Origin::Beh(b),
            None => Origin::Nobody,
        };
        self.fault(name, message, raise.then_some(origin));
        None
    }

    fn run_detector(&mut self, e: EventId) {
        let EventSource::Detector { func, .. } = self.module().events[e.ix()].source else {
            return;
        };
        let who = move |m: &Module| format!("@{}", m.events[e.ix()].name);
        let ok = self.run_bounded(func, &[], &who, None, true).is_some();
        self.take_emitted(Origin::Nobody);
        if ok {
            if let Some((ev, args)) = self.inst.effects.fired.take() {
                self.occur(EventId(ev), args, Source::Detector, 1, 0..0);
            }
        }
    }

    /// Runs a hook of behaviour `b`, if it has one.
    pub(super) fn run_hook(&mut self, b: BehId, kind: HookKind) {
        let Some(func) = self.def(b).hooks.get(kind) else {
            return;
        };
        let args = self.behs[b.ix()]
            .live()
            .map_or(Vec::new(), |l| l.args.clone());
        self.record(Body::Hook {
            behaviour: b.0,
            hook: kind,
        });
        let who = move |m: &Module| m.slot_name(b.0).into_owned();
        self.running.hook = true;
        self.run_bounded(func, &args, &who, Some(b), true);
        self.running.hook = false;
        self.take_emitted(Origin::Beh(b));
    }

    /// Moves what the code that just ran emitted to the next tick's queue.
    pub(super) fn take_emitted(&mut self, origin: Origin) {
        if self.inst.effects.emitted.is_empty() {
            return;
        }
        let mut buf = core::mem::take(&mut self.scratch.effects);
        core::mem::swap(&mut buf, &mut self.inst.effects.emitted);
        for (e, a) in buf.drain(..) {
            self.emit(EventId(e), a, Source::Emit, &origin);
        }
        self.scratch.effects = buf;
    }

    /// Queues an event for the next tick. It holds open each activation of
    /// `origin` whose rule has a nested handler on it.
    fn emit(&mut self, event: EventId, args: Vec<Value>, source: Source, origin: &Origin) {
        let owners: &[ActId] = match origin {
            Origin::Nobody => &[],
            Origin::Act(a) => core::slice::from_ref(a),
            Origin::Beh(b) => self.behs[b.ix()]
                .live()
                .map_or(&[][..], |l| l.owners.as_slice()),
            Origin::Acts(v) => v,
        };
        let (index, acts) = (&self.index, &mut self.acts);
        let holds = owners.iter().copied().filter(|&a| {
            index.nested_handles(a.rule, event) && acts.current(a).map(|x| x.pending += 1).is_some()
        });
        self.events.emit(event, args, source, holds);
    }

    /// Traces a fault and, unless `raise` is `None`, raises `@Fault` for
    /// the next tick on behalf of `raise`'s activations.
    /// Its `@Fault` counts against the tick's event queue like an `emit`:
    /// when the queue is full, the fault is traced with `raised: false`
    /// and no `@Fault` follows, so faults cannot amplify past the limit.
    pub(super) fn fault(&mut self, who: String, message: String, raise: Option<Origin>) {
        let room = self.inst.effects.queued_in_tick < self.config.limits.queued_events;
        let raise = raise.filter(|_| room);
        self.record(Body::Fault {
            who: who.clone(),
            message: message.clone(),
            dropped: !room,
        });
        if let Some(origin) = raise {
            self.inst.effects.queued_in_tick += 1;
            let args = vec![
                Value::Str(Str::unmetered(who)),
                Value::Str(Str::unmetered(message)),
            ];
            self.emit(FAULT, args, Source::Runtime, &origin);
        }
    }

    /// Traces the extern calls and log lines of the code that just ran.
    pub(super) fn drain_host(&mut self, behaviour: Option<BehId>) {
        // In program order: a log between two calls is traced between them.
        if !self.inst.host.journal.is_empty() {
            let journal = core::mem::take(&mut self.inst.host.journal);
            for j in journal {
                let body = match j {
                    crate::link::Journal::Call(ext, args) => Body::Call {
                        behaviour: behaviour.map_or(u32::MAX, |b| b.0),
                        ext,
                        args,
                        ticket: None,
                        hook: self.running.hook,
                        handler: self.running.handler,
                    },
                    crate::link::Journal::Log(text) => Body::Log {
                        behaviour: behaviour.map(|b| b.0),
                        handler: self.running.handler,
                        hook: self.running.hook,
                        text,
                    },
                };
                self.record(body);
            }
        }
        // What the run emitted, after its calls and logs (the effects keep
        // it for `take_emitted`).
        for i in 0..self.inst.effects.emitted.len() {
            let (event, args) = self.inst.effects.emitted[i].clone();
            self.record(Body::Emit {
                event,
                args,
                behaviour: behaviour.map(|b| b.0),
                handler: self.running.handler,
                hook: self.running.hook,
            });
        }
    }

    /// An async call completed: delivered now, or kept until its behaviour
    /// continues; a failed one faults the behaviour.
    pub(super) fn complete(&mut self, ticket: Ticket, result: Result<Value, String>) {
        let Some((b, ext)) = self.pending.take(ticket) else {
            return;
        };
        match result {
            Ok(v) => {
                let Some(l) = self.behs[b.ix()].live_mut() else {
                    return;
                };
                // In time: its deadline, if it has one, is off.
                if let Some(super::behaviour::Deadline::At(d)) = l.deadline.take() {
                    self.queues.unsleep(b, d);
                }
                let Some(l) = self.behs[b.ix()].live_mut() else {
                    return;
                };
                if !l.active() {
                    l.parked = Some(v);
                } else {
                    l.thread.complete_async(v);
                    l.block = super::behaviour::Block::Ready;
                    self.requeue(b);
                    self.show(b, super::trace::Reason::Completed);
                }
            }
            Err(message) => {
                let m = self.module();
                let name = m.slot_name(b.0).into_owned();
                let kind = crate::FaultKind::Extern {
                    name: m.externs[ext as usize].name.clone(),
                    message,
                };
                // Where the behaviour made the call, as a sync fault says.
                let text = match self.behs[b.ix()].live().and_then(|l| l.thread.at()) {
                    Some((func, pc)) => {
                        let f = &m.funcs[func as usize];
                        let at = pc.saturating_sub(1) as usize;
                        let line = f.line_at(at);
                        let (file, line) = match line.and_then(|l| m.file_line(l)) {
                            Some((file, l)) => (Some(file.to_owned()), Some(l)),
                            None => (None, line),
                        };
                        crate::Fault {
                            kind,
                            func,
                            pc: at as u32,
                            line,
                            file,
                            func_name: f.name.clone(),
                        }
                        .to_string()
                    }
                    None => kind.to_string(),
                };
                let owners = self.behs[b.ix()]
                    .live()
                    .map_or(Vec::new(), |l| l.owners.clone());
                self.end(b, super::trace::State::Faulted, super::trace::Reason::Fault);
                self.scratch
                    .late_faults
                    .push((name, text, Origin::Acts(owners)));
            }
        }
    }
}
