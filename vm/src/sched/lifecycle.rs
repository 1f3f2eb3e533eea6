//! Behaviour operations (`join`, `suspend`, `resume`, `quit`, `restart`),
//! holds (suspension and preemption) with their hooks, the end of a
//! behaviour, and the end of activations nothing holds any more.
//!
//! Every change of hold goes through [`Vm::set_hold`], which runs `on
//! suspend` when a behaviour stops being active and `on resume` when it
//! becomes active again, and nowhere else: the hooks alternate however
//! suspension and preemption interleave.
#[allow(unused_imports)]
use crate::prelude::*;

use super::arbitrate::{self, Claim};
use super::behaviour::{Block, Deadline, Hold, Life, Live, Preempt};
use super::ids::{ActId, BehId, RuleId};
use super::trace::{Body, HookKind, Reason, RuleAction, State, TicketAction};
use super::{Trace, Vm};
use crate::interp::{Op, Who};
use crate::thread::Thread;
use core::cmp::Reverse;
use rpl_bytecode::Value;

impl Vm {
    /// Applies the operations of the handler that just ran for `act`.
    pub(super) fn apply_ops(&mut self, act: ActId) {
        let mut ops = core::mem::take(&mut self.scratch.ops);
        core::mem::swap(&mut ops, &mut self.inst.effects.ops);
        for op in ops.drain(..) {
            let r = act.rule;
            match op {
                Op::Join(Who::Behaviour(b), args) if self.instanced(b) => {
                    self.join_new(act, b, args)
                }
                Op::Join(w, args) => self.join(act, self.one(w), args),
                Op::Restart(w, args) => self.restart(act, self.one(w), args),
                Op::Suspend(w) => self.each(w, |vm, b| vm.suspend(r, b)),
                Op::Resume(w) => self.each(w, |vm, b| vm.resume(r, b)),
                Op::Quit(w) => self.each(w, |vm, b| vm.quit(r, b)),
            }
        }
        self.scratch.ops = ops;
    }

    fn instanced(&self, b: u32) -> bool {
        self.module().behaviours[b as usize].instances > 0
    }

    /// The slot an operation on one behaviour or instance names (the
    /// verifier keeps a plain `restart` off instanced behaviours).
    fn one(&self, w: Who) -> BehId {
        match w {
            Who::Behaviour(b) | Who::Instance(b) => BehId(b),
        }
    }

    /// Applies `f` to what `w` names: one instance, or every live instance
    /// of an instanced behaviour in instance order (instance 0 if none is
    /// live, so that the operation is traced, as not applied).
    fn each(&mut self, w: Who, mut f: impl FnMut(&mut Vm, BehId)) {
        match w {
            Who::Behaviour(b) if self.instanced(b) => {
                let mut any = false;
                for k in 0..self.index.slots[b as usize].len() {
                    let s = self.index.slots[b as usize][k];
                    if self.behs[s.ix()].live().is_some() {
                        any = true;
                        f(self, s);
                    }
                }
                if !any {
                    f(self, self.index.slots[b as usize][0]);
                }
            }
            w => f(self, self.one(w)),
        }
    }

    /// `join $B(args)` of an instanced behaviour: a new instance, in the
    /// lowest slot that is not live, owned by `act`. With every instance
    /// live the join is refused, counted and traced (`full`).
    fn join_new(&mut self, act: ActId, b: u32, args: Vec<Value>) {
        let free = self.index.slots[b as usize]
            .iter()
            .copied()
            .find(|s| self.behs[s.ix()].live().is_none());
        match free {
            Some(s) => self.join(act, s, args),
            None => {
                self.counters.refused[b as usize] += 1;
                self.record(Body::Op {
                    op: "join",
                    behaviour: b,
                    rule: act.rule.0,
                    applied: false,
                    adopted: false,
                    full: true,
                    args,
                });
            }
        }
    }

    fn op_record(&mut self, op: &'static str, b: BehId, r: RuleId, applied: bool, adopted: bool) {
        self.op_record_with(op, b, r, applied, adopted, Vec::new());
    }

    /// An `op` record with the arguments of a `join` or `restart`.
    fn op_record_with(
        &mut self,
        op: &'static str,
        b: BehId,
        r: RuleId,
        applied: bool,
        adopted: bool,
        args: Vec<Value>,
    ) {
        self.record(Body::Op {
            op,
            behaviour: b.0,
            rule: r.0,
            applied,
            adopted,
            full: false,
            args,
        });
    }

    /// `join`: starts `b`; a `b` live for another activation is adopted
    /// (it now belongs to both, at the higher level); one this activation
    /// owns already is left alone.
    fn join(&mut self, act: ActId, b: BehId, args: Vec<Value>) {
        let r = act.rule;
        let level = self.index.level[r.ix()];
        let Some(l) = self.behs[b.ix()].live_mut() else {
            self.op_record_with("join", b, r, true, false, args.clone());
            self.start(act, b, args);
            return;
        };
        if l.owned_by(act) {
            self.op_record_with("join", b, r, false, false, args);
            return;
        }
        l.owners.push(act);
        l.level = l.level.max(level);
        if self.index.preemptable[act.rule.ix()] {
            self.arb.preemptable.insert(b);
        }
        if let Some(a) = self.acts.current(act) {
            a.live += 1;
        }
        self.requeue(b);
        self.arb.dirty = true;
        self.op_record_with("join", b, r, true, true, args);
    }

    /// A new life of `b`, owned by `act`.
    fn start(&mut self, act: ActId, b: BehId, args: Vec<Value>) {
        let body = self.def(b).body;
        let mut thread = self.scratch.threads.pop().unwrap_or_else(Thread::empty);
        let reset = thread.reset(self.inst.program(), body, &args);
        thread.set_instance(self.index.slot[b.ix()].1);
        if let Err(e) = reset {
            // The verifier checks the argument window's types, so verified
            // code cannot get here; if it ever did, it is a fault, not a
            // silent drop.
            self.scratch.threads.push(thread);
            let name = self.module().slot_name(b.0).into_owned();
            self.fault(
                name,
                format!("join refused: {e}"),
                Some(super::Origin::Act(act)),
            );
            return;
        }
        // Most behaviours have one owner: room for one, not the four a
        // first push makes.
        let mut owners = self
            .scratch
            .owners
            .pop()
            .unwrap_or_else(|| Vec::with_capacity(1));
        owners.push(act);
        let join_seq = self.next_join;
        self.next_join += 1;
        self.behs[b.ix()].life = Life::Live(Live {
            thread,
            owners,
            level: self.index.level[act.rule.ix()],
            join_seq,
            args,
            suspended: None,
            preempted: None,
            block: Block::Ready,
            parked: None,
            deadline: None,
            slice_streak: 0,
            skip_streak: 0,
            ran_tick: u64::MAX,
        });
        if let Some(a) = self.acts.current(act) {
            a.live += 1;
        }
        self.arb.live.insert(b);
        if !self.def(b).uses.is_empty() {
            self.arb.users.insert(b);
        }
        if self.index.preemptable[act.rule.ix()] {
            self.arb.preemptable.insert(b);
        }
        self.requeue(b);
        self.arb.dirty = true;
        self.show(b, Reason::Join { rule: act.rule.0 });
    }

    /// `suspend`: the suspension replaces any preemption, which `resume`
    /// works out afresh.
    fn suspend(&mut self, r: RuleId, b: BehId) {
        let applied = self.behs[b.ix()]
            .live()
            .is_some_and(|l| l.suspended.is_none());
        self.op_record("suspend", b, r, applied, false);
        if applied {
            self.set_hold(b, Some(r), None, Reason::Suspend { rule: r.0 });
        }
    }

    /// `resume` lifts the suspension. It continues at once if nothing
    /// stands in its way; otherwise it is preempted, by what stands in its
    /// way, until arbitration gives it what it needs.
    fn resume(&mut self, r: RuleId, b: BehId) {
        let applied = self.behs[b.ix()]
            .live()
            .is_some_and(|l| l.suspended.is_some());
        self.op_record("resume", b, r, applied, false);
        if applied {
            let blocker = self.blocker(b);
            self.set_hold(b, None, blocker, Reason::Resume { rule: r.0 });
            self.arb.dirty = true;
        }
    }

    /// What arbitration would preempt `b` for now: a live `>>` rule, or a
    /// resource another behaviour holds.
    fn blocker(&self, b: BehId) -> Option<Preempt> {
        let l = self.behs[b.ix()].live()?;
        let m = self.module();
        let view = View {
            m,
            behs: &self.behs,
            slot: &self.index.slot,
        };
        if let Some(rule) = arbitrate::preempted_by(&l.owners, self.acts.live_preemptors(), &view) {
            return Some(Preempt::Rule(rule));
        }
        self.def(b).uses.iter().find_map(|&r| {
            self.arb.holder[r as usize]
                .filter(|&h| h != b)
                .map(|holder| Preempt::Resource {
                    resource: r,
                    holder,
                })
        })
    }

    fn quit(&mut self, r: RuleId, b: BehId) {
        let applied = self.behs[b.ix()].live().is_some();
        self.op_record("quit", b, r, applied, false);
        if applied {
            self.run_hook(b, HookKind::Quit);
            self.end(b, State::Quit, Reason::Quit { rule: r.0 });
        }
    }

    /// `restart`: quit (with `on quit` and the async call cancelled) and
    /// join anew with `args`, owned by this activation only.
    fn restart(&mut self, act: ActId, b: BehId, args: Vec<Value>) {
        let r = act.rule;
        self.op_record_with("restart", b, r, true, false, args.clone());
        if self.behs[b.ix()].live().is_some() {
            self.run_hook(b, HookKind::Quit);
            self.end(b, State::Quit, Reason::Quit { rule: r.0 });
        }
        self.start(act, b, args);
    }

    /// Sets what holds `b`. Leaving "active" runs `on suspend`, stops the
    /// `wait` clock, pauses the async call and releases the resources;
    /// becoming active again restarts them and runs `on resume`. A change
    /// of cause alone is traced.
    pub(super) fn set_hold(
        &mut self,
        b: BehId,
        suspended: Option<RuleId>,
        preempted: Option<Preempt>,
        trigger: Reason,
    ) {
        let Some(l) = self.behs[b.ix()].live() else {
            return;
        };
        let was = l.active();
        let now = suspended.is_none() && preempted.is_none();
        if was && !now {
            // The hook sees the behaviour as it was, still running.
            self.run_hook(b, HookKind::Suspend);
        }
        let tick = self.tick;
        let Some(l) = self.behs[b.ix()].live_mut() else {
            return;
        };
        l.suspended = suspended;
        l.preempted = preempted;
        let block = l.block;
        let parked = l.parked.is_some();
        if was && !now {
            if let Block::Sleep(t) = block {
                l.block = Block::Frozen(t.saturating_sub(tick));
                self.queues.unsleep(b, t);
            }
            if let Some(Deadline::At(d)) = l.deadline {
                l.deadline = Some(Deadline::Left(d.saturating_sub(tick)));
                self.queues.unsleep(b, d);
            }
            self.release(b);
            self.requeue(b);
            self.show(b, trigger);
            if let Block::Async(t) = block {
                if !parked && self.pending.get(t).is_some() {
                    self.ticket(b, t, TicketAction::Paused);
                }
            }
        } else if !was && now {
            let mut resumed = None;
            match block {
                Block::Frozen(left) => {
                    l.block = Block::Sleep(tick + left);
                    self.queues.sleep(b, tick + left);
                }
                Block::Async(t) => {
                    if let Some(v) = l.parked.take() {
                        l.thread.complete_async(v);
                        l.block = Block::Ready;
                    } else if self.pending.get(t).is_some() {
                        if let Some(Deadline::Left(n)) = l.deadline {
                            l.deadline = Some(Deadline::At(tick + n));
                            self.queues.sleep(b, tick + n);
                        }
                        resumed = Some(t);
                    }
                }
                _ => {}
            }
            self.requeue(b);
            self.show(b, trigger);
            if let Some(t) = resumed {
                self.ticket(b, t, TicketAction::Resumed);
            }
            self.run_hook(b, HookKind::Resume);
        } else {
            self.show(b, trigger);
        }
    }

    pub(super) fn ticket(&mut self, b: BehId, ticket: u64, action: TicketAction) {
        match action {
            TicketAction::Paused => self.out.paused.push(ticket),
            TicketAction::Resumed => self.out.resumed.push(ticket),
            // The host abandons the action either way.
            TicketAction::Cancelled | TicketAction::TimedOut => self.out.cancelled.push(ticket),
        }
        self.record(Body::Ticket {
            behaviour: b.0,
            ticket,
            action,
        });
    }

    /// Ends a live behaviour.
    pub(super) fn end(&mut self, b: BehId, state: State, reason: Reason) {
        let life = core::mem::replace(&mut self.behs[b.ix()].life, Life::Idle(state));
        let Life::Live(l) = life else {
            self.behs[b.ix()].life = life;
            return;
        };
        self.arb.live.remove(&b);
        self.arb.users.remove(&b);
        self.arb.preemptable.remove(&b);
        let mut cancelled = None;
        match l.block {
            Block::Sleep(t) => self.queues.unsleep(b, t),
            Block::UntilSensor(s) => self.sensor_waiters[s as usize].retain(|&w| w != b),
            Block::Async(t) if self.pending.take(t).is_some() => cancelled = Some(t),
            _ => {}
        }
        if let Some(Deadline::At(d)) = l.deadline {
            self.queues.unsleep(b, d);
        }
        self.queues.set_ready(b, None);
        self.release(b);
        for &owner in &l.owners {
            if let Some(a) = self.acts.current(owner) {
                a.live -= 1;
                self.check_end.push(owner.rule);
            }
        }
        self.show(b, reason);
        if let Some(t) = cancelled {
            self.ticket(b, t, TicketAction::Cancelled);
        }
        // The next life reuses the buffers.
        let Live {
            thread, mut owners, ..
        } = l;
        owners.clear();
        self.scratch.owners.push(owners);
        self.scratch.threads.push(thread);
    }

    /// Traces a change of state or hold, if there is one. A record into a
    /// held state names the hold; others name `trigger`.
    pub(super) fn show(&mut self, b: BehId, trigger: Reason) {
        // A `state` record is not essential: an essential trace keeps no
        // `shown` either (the invariant checker knows).
        if self.config.trace == Trace::Essential {
            return;
        }
        let beh = &mut self.behs[b.ix()];
        let seen = beh.seen();
        if seen != beh.shown {
            let from = beh.shown.0;
            beh.shown = seen;
            let reason = seen.1.map_or(trigger, Hold::reason);
            self.record(Body::State {
                behaviour: b.0,
                from,
                to: seen.0,
                reason,
            });
        }
    }

    /// Puts a behaviour in or out of the ready queue, by its state.
    pub(super) fn requeue(&mut self, b: BehId) {
        let key = self.behs[b.ix()]
            .live()
            .filter(|l| l.runnable())
            .map(|l| (Reverse(l.level), l.join_seq, b));
        self.queues.set_ready(b, key);
    }

    fn release(&mut self, b: BehId) {
        for h in self.arb.holder.iter_mut() {
            if *h == Some(b) {
                *h = None;
                self.arb.dirty = true;
            }
        }
    }

    /// Ends the activations that nothing holds any more.
    #[inline]
    pub(super) fn settle(&mut self) {
        if !self.check_end.is_empty() {
            self.settle_now();
        }
    }

    #[inline(never)]
    fn settle_now(&mut self) {
        let mut checks = core::mem::take(&mut self.scratch.checks);
        core::mem::swap(&mut checks, &mut self.check_end);
        let mut ended = core::mem::take(&mut self.scratch.ended);
        for r in checks.drain(..) {
            self.acts.end_idle(r, |slot| ended.push(slot));
            let event = self.module().rules[r.ix()].handlers[0].event;
            for slot in ended.drain(..) {
                self.record(Body::Rule {
                    rule: r.0,
                    handler: 0,
                    event,
                    action: RuleAction::Ended,
                    slot,
                    args: Vec::new(),
                });
                self.arb.dirty |= self.acts.preempts(r);
            }
        }
        self.scratch.ended = ended;
        self.scratch.checks = checks;
    }

    /// Phase 4: grants resources and applies `>>` preemption to every live,
    /// not suspended behaviour (see `arbitrate.rs`), then applies each
    /// decision through [`Vm::set_hold`].
    pub(super) fn arbitrate(&mut self) {
        self.arb.dirty = false;
        let mut claims = core::mem::take(&mut self.scratch.claims);
        let mut decisions = core::mem::take(&mut self.scratch.decisions);
        claims.clear();
        let m = self.inst.program().module();
        // A behaviour that uses no resource and that no rule can preempt
        // (no `>>` names a rule that owns it) can only be decided "not
        // preempted", which it already is, and it touches no resource: it
        // is left out of the claims. So arbitration looks at the
        // resources' users, and, while a `>>` rule is live or was at the
        // last arbitration (its behaviours come back), at the behaviours
        // a rule can preempt: never at the others, however many are live.
        let preemption = !self.acts.live_preemptors().is_empty();
        let all = preemption || self.arb.preempting;
        self.arb.preempting = preemption;
        let preemptable = all.then_some(&self.arb.preemptable);
        let looked_at = self.arb.users.iter().chain(
            preemptable
                .into_iter()
                .flatten()
                .filter(|b| !self.arb.users.contains(b)),
        );
        for &b in looked_at {
            let Some(l) = self.behs[b.ix()].live() else {
                continue;
            };
            if l.suspended.is_some() {
                continue;
            }
            let uses = &m.behaviours[self.index.slot[b.ix()].0 as usize].uses;
            if !preemption && uses.is_empty() && l.preempted.is_none() {
                continue;
            }
            claims.push(Claim {
                beh: b,
                level: l.level,
                holding: l.preempted.is_none()
                    && uses
                        .first()
                        .is_some_and(|&r| self.arb.holder[r as usize] == Some(b)),
                join_seq: l.join_seq,
            });
        }
        let view = View {
            m,
            behs: &self.behs,
            slot: &self.index.slot,
        };
        arbitrate::arbitrate(
            &mut claims,
            self.acts.live_preemptors(),
            &view,
            &mut self.arb.holder,
            &mut decisions,
        );
        for &(b, preempted) in &decisions {
            let Some(l) = self.behs[b.ix()].live() else {
                continue;
            };
            if l.preempted == preempted {
                continue;
            }
            let trigger = match l.preempted {
                Some(Preempt::Rule(_)) => Reason::PreemptionEnded,
                _ => Reason::ResourceBack,
            };
            self.set_hold(b, None, preempted, trigger);
        }
        self.scratch.claims = claims;
        self.scratch.decisions = decisions;
    }
}

/// What arbitration reads, borrowed from the VM.
struct View<'a> {
    m: &'a rpl_bytecode::Module,
    behs: &'a [super::behaviour::Beh],
    /// Each slot's behaviour and instance.
    slot: &'a [(u32, u16)],
}

impl arbitrate::Facts for View<'_> {
    fn uses(&self, b: BehId) -> &[u32] {
        &self.m.behaviours[self.slot[b.ix()].0 as usize].uses
    }

    fn owners(&self, b: BehId) -> &[ActId] {
        self.behs[b.ix()]
            .live()
            .map_or(&[], |l| l.owners.as_slice())
    }

    fn preempts(&self, r: RuleId) -> &[u32] {
        &self.m.rules[r.ix()].preempts
    }
}
