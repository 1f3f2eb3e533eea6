//! Phase 5 of the tick: wake the sleepers that are due, then run the ready
//! behaviours by level and join order within the slice and the budget,
//! and act on how each stopped.
#[allow(unused_imports)]
use crate::prelude::*;

use super::behaviour::{Block, Deadline};
use super::ids::BehId;
use super::trace::{Body, BudgetWhat, Reason, State, TicketAction};
use super::{AsyncCall, Origin, Vm};
use crate::probe::Runner;
use crate::thread::Outcome;
use rpl_bytecode::Value;

/// A `wait` of at least this many ticks parks the thread (`Thread::park`):
/// its window's slack goes back while it sleeps. Shorter waits keep it, so
/// a behaviour that wakes every few ticks allocates nothing.
const PARK_TICKS: u64 = 64;

/// A streak is traced when it reaches one of these lengths: 1, 10, 100, …
fn milestone(n: u64, first: u64) -> bool {
    let mut m = first;
    while m < n {
        m = match m.checked_mul(10) {
            Some(x) => x,
            None => return false,
        };
    }
    m == n
}

/// Consecutive ticks of spent slices that count as running long.
pub const LONG_SLICE_STREAK: u64 = 10;

impl Vm {
    pub(super) fn execute(&mut self) {
        while let Some(b) = self.queues.pop_due(self.tick) {
            // A sleeper is a `wait` that is over, or an async call's
            // deadline (`within`) that passed first.
            let timed_out = match self.behs[b.ix()].live_mut() {
                Some(l) if matches!(l.deadline, Some(Deadline::At(_))) => {
                    l.deadline = None;
                    match l.block {
                        Block::Async(t) => Some(t),
                        _ => None,
                    }
                }
                Some(l) => {
                    l.block = Block::Ready;
                    None
                }
                None => None,
            };
            match timed_out {
                Some(t) => self.time_out(b, t),
                None => {
                    self.requeue(b);
                    self.show(b, Reason::Woke);
                }
            }
        }
        self.run_ready();
    }

    /// Runs the ready behaviours that have not run this tick, in order;
    /// says whether it ran any. Phase 5 runs them all; the end of the tick
    /// runs those that its arbitration made running (a preemption that
    /// ended, a resource freed), so a behaviour traced `running` runs in
    /// that tick.
    pub(super) fn run_ready(&mut self) -> bool {
        if self.queues.is_empty_ready() {
            return false;
        }
        let mut ran = false;
        let mut ready = core::mem::take(&mut self.scratch.ready);
        self.queues.ready_into(&mut ready);
        for &(_, _, b) in &ready {
            if !self.queues.is_ready(b)
                || self.behs[b.ix()]
                    .live()
                    .is_some_and(|l| l.ran_tick == self.tick)
            {
                continue;
            }
            ran = true;
            let left = self.out.stats.budget_left;
            if left == 0 {
                self.out.stats.skipped += 1;
                self.starved(b);
                continue;
            }
            self.run_behaviour(b, left);
            self.settle();
        }
        self.scratch.ready = ready;
        ran
    }

    /// `b`'s call `t` passed its deadline: the host is told to abandon it
    /// (it is among the tick's cancelled calls), and `b` goes on with the
    /// result type's zero and its `within` flag false.
    fn time_out(&mut self, b: BehId, t: super::Ticket) {
        let Some((_, ext)) = self.pending.take(t) else {
            return;
        };
        let m = self.module();
        let zero = Value::zero_in(m.externs[ext as usize].ret, &m.types);
        if let Some(l) = self.behs[b.ix()].live_mut() {
            l.thread.time_out_async(zero);
            l.block = Block::Ready;
        }
        self.requeue(b);
        self.show(b, Reason::TimedOut);
        self.ticket(b, t, TicketAction::TimedOut);
    }

    /// The budget ran out before `b`'s turn.
    fn starved(&mut self, b: BehId) {
        self.counters.skipped[b.ix()] += 1;
        let Some(l) = self.behs[b.ix()].live_mut() else {
            return;
        };
        l.skip_streak += 1;
        let n = l.skip_streak;
        if milestone(n, 1) {
            self.record(Body::Budget {
                behaviour: b.0,
                what: BudgetWhat::Skipped,
                ticks: n,
            });
        }
    }

    fn run_behaviour(&mut self, b: BehId, left: u64) {
        let fuel0 = self.config.slice.min(left);
        let mut fuel = fuel0;
        let Some(l) = self.behs[b.ix()].live_mut() else {
            return;
        };
        l.skip_streak = 0;
        l.ran_tick = self.tick;
        let was_until = l.block == Block::Until;
        debug_assert!(
            !matches!(l.block, Block::UntilSensor(_)),
            "a parked waiter ran"
        );
        if was_until {
            l.block = Block::Ready;
        }
        // Run where it lives: the behaviour table and the instance are
        // apart, so the thread is neither moved out nor back.
        let thread = &mut l.thread;
        self.inst.effects.clear();
        let who = Some(Runner::Behaviour(b.0));
        let mut out = self.inst.run_for(thread, &mut fuel, self.config.slice, who);
        if matches!(out, Outcome::Paused) {
            out = self.run_paused(b, &mut fuel);
        } else if !matches!(out, Outcome::OutOfFuel) {
            thread.trim(self.inst.program(), self.inst.meter());
        }
        let used = fuel0 - fuel;
        let stats = &mut self.out.stats;
        stats.instructions += used;
        stats.budget_left -= used;
        stats.threads_run += 1;
        if was_until && !matches!(out, Outcome::WaitTick | Outcome::WaitSensor(_)) {
            // The condition held: it was running when it made its calls.
            self.show(b, Reason::Woke);
        }
        self.drain_host(Some(b));
        self.take_emitted(Origin::Beh(b));
        let spent_slice = out == Outcome::OutOfFuel && used == self.config.slice;
        self.slice_streak(b, spent_slice);
        match out {
            Outcome::Finished(_) => self.end(b, State::Finished, Reason::Finished),
            Outcome::Wait(us) => {
                // Nothing in it to drop: no call to the outcome's drop
                // glue on the commonest way a behaviour stops.
                core::mem::forget(out);
                let ticks = if us <= 0 {
                    1
                } else {
                    (us as u64).div_ceil(self.config.period_us as u64).max(1)
                };
                let t = self.tick + ticks;
                if ticks >= PARK_TICKS {
                    if let Some(l) = self.behs[b.ix()].live_mut() {
                        l.thread.park();
                    }
                }
                self.set_block(b, Block::Sleep(t));
                self.queues.sleep(b, t);
                self.show(b, Reason::Wait);
            }
            Outcome::WaitTick => {
                core::mem::forget(out);
                self.set_block(b, Block::Until);
                self.show(b, Reason::WaitUntil);
            }
            // A sensor that changed in this tick is likely to
            // change again: the behaviour waits as on `WaitTick`, in the
            // ready queue, rather than leave it and come back each tick.
            Outcome::WaitSensor(s) if self.sensor_changed[s as usize] > self.tick => {
                self.set_block(b, Block::Until);
                self.show(b, Reason::WaitUntil);
            }
            Outcome::WaitSensor(s) => {
                self.sensor_waiters[s as usize].push(b);
                self.set_block(b, Block::UntilSensor(s));
                self.show(b, Reason::WaitUntil);
            }
            Outcome::Async {
                ext,
                args,
                within_us,
            } => {
                let ticket = self.pending.start(b, ext);
                if let Some(us) = within_us {
                    // Like `wait d`: at least the next tick.
                    let ticks = if us <= 0 {
                        1
                    } else {
                        (us as u64).div_ceil(self.config.period_us as u64).max(1)
                    };
                    let d = self.tick + ticks;
                    if let Some(l) = self.behs[b.ix()].live_mut() {
                        l.deadline = Some(Deadline::At(d));
                    }
                    self.queues.sleep(b, d);
                }
                self.record(Body::Call {
                    behaviour: b.0,
                    ext,
                    args: args.clone(),
                    ticket: Some(ticket),
                    hook: false,
                    handler: None,
                });
                self.set_block(b, Block::Async(ticket));
                if self.inst.host.provides_async(ext) {
                    self.out.async_calls.push(AsyncCall {
                        ticket,
                        ext: rpl_bytecode::ids::ExternId(ext),
                        args,
                        behaviour: b,
                    });
                } else {
                    let m = self.module();
                    let zero = Value::zero_in(m.externs[ext as usize].ret, &m.types);
                    self.pending.complete_later(ticket, zero);
                }
                self.show(b, Reason::Async);
            }
            // `run_paused` runs on until the thread stops otherwise.
            Outcome::OutOfFuel | Outcome::Paused => {}
            Outcome::Faulted(f) => {
                let name = self.module().slot_name(b.0).into_owned();
                let owners = self.behs[b.ix()]
                    .live()
                    .map_or(Vec::new(), |l| l.owners.clone());
                self.end(b, State::Faulted, Reason::Fault);
                self.fault(name, f.to_string(), Some(Origin::Acts(owners)));
            }
        }
    }

    /// Behaviour `b`'s run after a probe paused it: the probe sees the VM
    /// at each pause, and the run goes on with the fuel it had left.
    #[cold]
    fn run_paused(&mut self, b: BehId, fuel: &mut u64) -> Outcome {
        loop {
            self.pause(Runner::Behaviour(b.0), None);
            let Some(l) = self.behs[b.ix()].live_mut() else {
                return Outcome::Finished(None);
            };
            let out = self.inst.run_given(&mut l.thread, fuel, self.config.slice);
            if !matches!(out, Outcome::Paused) {
                if !matches!(out, Outcome::OutOfFuel) {
                    l.thread.trim(self.inst.program(), self.inst.meter());
                }
                return out;
            }
        }
    }

    fn set_block(&mut self, b: BehId, block: Block) {
        if let Some(l) = self.behs[b.ix()].live_mut() {
            l.block = block;
        }
        self.requeue(b);
    }

    /// Counts consecutive ticks of spent slices, tracing 10, 100, … of
    /// them.
    fn slice_streak(&mut self, b: BehId, spent: bool) {
        let Some(l) = self.behs[b.ix()].live_mut() else {
            return;
        };
        if !spent {
            l.slice_streak = 0;
            return;
        }
        l.slice_streak += 1;
        let n = l.slice_streak;
        let longest = &mut self.counters.longest_slice_streak[b.ix()];
        *longest = (*longest).max(n);
        if milestone(n, LONG_SLICE_STREAK) {
            self.record(Body::Budget {
                behaviour: b.0,
                what: BudgetWhat::SliceSpent,
                ticks: n,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    #[allow(unused_imports)]
    use crate::prelude::*;
    #[test]
    fn milestones_are_powers_of_ten_from_the_first() {
        let hits: Vec<u64> = (1..=1000).filter(|&n| super::milestone(n, 1)).collect();
        assert_eq!(hits, vec![1, 10, 100, 1000]);
        let hits: Vec<u64> = (1..=1000).filter(|&n| super::milestone(n, 10)).collect();
        assert_eq!(hits, vec![10, 100, 1000]);
        assert!(!super::milestone(u64::MAX, 1));
    }

    /// A long `wait` gives back the window's slack; a short one keeps it,
    /// so that waking every few ticks allocates nothing.
    #[test]
    fn a_long_wait_parks_the_thread_and_a_short_one_keeps_its_window() {
        let src = "$Nap { loop { wait 10s; } } $Busy { loop { wait 20ms; } } \
                   @Go; #@Go { join $Nap; join $Busy; }";
        let module = rpl_compiler::compile(src, "park.rpl")
            .expect("compiles")
            .module;
        let mut l = crate::Linker::new();
        l.allow_missing = true;
        let mut vm = super::Vm::new(
            crate::verify(module).expect("verifies"),
            l,
            Default::default(),
        )
        .expect("links");
        let mut go = crate::TickInputs::default();
        go.emit(vm.event("Go").expect("Go"), vec![]);
        vm.tick(&go).expect("join");
        let thread = |vm: &super::Vm, name: &str| {
            let b = vm.behaviour(name).expect("declared").id;
            let l = vm.behs[b.ix()].live().expect("live");
            (l.thread.regs.len(), l.thread.regs.capacity(), l.thread.live)
        };
        let (len, cap, live) = thread(&vm, "Nap");
        assert!(
            live >= 1 && len == live && cap == live,
            "{len} {cap} {live}"
        );
        let (len, _, live) = thread(&vm, "Busy");
        assert!(len > live, "the window stays: {len} {live}");
        let before = thread(&vm, "Busy").1;
        for _ in 0..10 {
            vm.tick(&crate::TickInputs::default()).expect("tick");
        }
        assert_eq!(thread(&vm, "Busy").1, before, "no reallocation");
    }
}
