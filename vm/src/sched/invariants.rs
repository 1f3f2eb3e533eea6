//! What must hold between ticks. [`check`] is cheap enough to run after
//! every tick in the tests (the `invariants` feature does so in
//! [`super::Vm::tick`]), and says which invariant broke.
#[allow(unused_imports)]
use crate::prelude::*;

use super::behaviour::{Block, Life};
use super::ids::{ActId, BehId};
use super::Vm;
use core::cmp::Reverse;

macro_rules! ensure {
    ($c:expr, $($msg:tt)*) => {
        if !$c {
            return Err(format!($($msg)*));
        }
    };
}

pub fn check(vm: &Vm) -> Result<(), String> {
    let m = vm.module();
    let mut live_count = 0;
    let mut owned: alloc::collections::BTreeMap<ActId, u32> = Default::default();
    for (i, beh) in vm.behs.iter().enumerate() {
        let b = BehId(i as u32);
        let name = m.slot_name(i as u32);
        ensure!(
            vm.config.trace == crate::Trace::Essential || beh.shown == beh.seen(),
            "${name}: the trace last showed {:?}, it is {:?}",
            beh.shown,
            beh.seen()
        );
        let Life::Live(l) = &beh.life else {
            ensure!(
                !vm.arb.live.contains(&b),
                "${name} is idle but in the live set"
            );
            ensure!(!vm.queues.is_ready(b), "${name} is idle but ready");
            ensure!(
                !vm.arb.preemptable.contains(&b),
                "${name} is idle but in the preemptable set"
            );
            ensure!(
                !vm.arb.holder.contains(&Some(b)),
                "${name} is idle but holds a resource"
            );
            continue;
        };
        live_count += 1;
        ensure!(
            vm.arb.live.contains(&b),
            "${name} is live but not in the live set"
        );
        // Arbitration skips the others: the set must be exact.
        let preemptable = l.owners.iter().any(|a| vm.index.preemptable[a.rule.ix()]);
        ensure!(
            vm.arb.preemptable.contains(&b) == preemptable,
            "${name}: in the preemptable set {}, owned by a rule a `>>` names {}",
            vm.arb.preemptable.contains(&b),
            preemptable
        );
        // Ready queue: exactly the runnable ones, under their key.
        let key = l.runnable().then_some((Reverse(l.level), l.join_seq, b));
        ensure!(
            vm.queues.ready_key(b) == key,
            "${name}: queued under {:?}, should be {:?}",
            vm.queues.ready_key(b),
            key
        );
        // Sleep clocks run only while active.
        match l.block {
            Block::Sleep(t) => {
                ensure!(l.active(), "${name} sleeps while held");
                ensure!(
                    vm.queues.is_sleeping(b, t),
                    "${name} sleeps but is not queued"
                );
                // A wait resumed at the end of a tick with nothing left
                // wakes in the next tick's execute phase.
                ensure!(
                    t + 1 >= vm.tick,
                    "${name} sleeps until tick {t}, which has passed"
                );
            }
            Block::Frozen(_) => ensure!(!l.active(), "${name} has a frozen wait while active"),
            Block::Async(t) => ensure!(
                l.parked.is_some() || vm.pending.get(t).map(|x| x.0) == Some(b),
                "${name} waits on ticket {t}, which is not in flight for it"
            ),
            Block::Ready | Block::Until => {}
            Block::UntilSensor(s) => ensure!(
                vm.sensor_waiters[s as usize]
                    .iter()
                    .filter(|&&w| w == b)
                    .count()
                    == 1,
                "${name} waits on sensor {s} but is not once on its waiters list"
            ),
        }
        ensure!(
            l.parked.is_none() || !l.active(),
            "${name} is active with a completion parked"
        );
        // A deadline belongs to a call in flight, and its clock runs only
        // while active.
        match l.deadline {
            None => {}
            Some(super::behaviour::Deadline::At(d)) => {
                ensure!(
                    matches!(l.block, Block::Async(_)) && l.active(),
                    "${name} has a running deadline but no active call"
                );
                ensure!(
                    vm.queues.is_sleeping(b, d),
                    "${name}'s deadline is not queued"
                );
            }
            Some(super::behaviour::Deadline::Left(_)) => ensure!(
                matches!(l.block, Block::Async(_)) && !l.active(),
                "${name} has a stopped deadline while active"
            ),
        }
        // Owners: current activations, counted, and the level is theirs.
        ensure!(!l.owners.is_empty(), "${name} is live with no owner");
        let mut level = 0;
        for a in &l.owners {
            ensure!(
                vm.acts.find(*a).is_some(),
                "${name} is owned by an activation of rule #{} that has ended",
                a.rule.0
            );
            *owned.entry(*a).or_default() += 1;
            level = level.max(vm.index.level[a.rule.ix()]);
        }
        ensure!(
            l.level == level,
            "${name} runs at level {}, its owners at {level}",
            l.level
        );
        // Resources: an active behaviour holds all it uses; a held one none.
        let uses = &vm.def(b).uses;
        for &r in uses {
            let holds = vm.arb.holder[r as usize] == Some(b);
            ensure!(
                holds == l.active(),
                "${name} is {} but {} resource {}",
                if l.active() { "active" } else { "held" },
                if holds { "holds" } else { "does not hold" },
                m.resources[r as usize]
            );
        }
        // No inversion: a preempted behaviour waits only for one that goes
        // before it.
        if let Some(super::behaviour::Preempt::Resource { resource, holder }) = l.preempted {
            ensure!(
                vm.arb.holder[resource as usize] == Some(holder),
                "${name} waits for {} held by {:?}, but it is held by {:?}",
                m.resources[resource as usize],
                holder,
                vm.arb.holder[resource as usize]
            );
            let h = vm.behs[holder.ix()].live().map_or(0, |h| h.level);
            ensure!(
                h >= l.level,
                "${name} (level {}) waits for a resource held at level {h}",
                l.level
            );
        }
    }
    ensure!(
        vm.arb.live.len() == live_count,
        "the live set has {} behaviours, {live_count} are live",
        vm.arb.live.len()
    );
    ensure!(
        vm.queues.sleepers_len()
            == vm
                .behs
                .iter()
                .filter_map(|x| x.live())
                .map(|l| {
                    usize::from(matches!(l.block, Block::Sleep(_)))
                        + usize::from(matches!(
                            l.deadline,
                            Some(super::behaviour::Deadline::At(_))
                        ))
                })
                .sum::<usize>(),
        "the sleeper queue holds a behaviour that does not sleep"
    );
    for (r, h) in vm.arb.holder.iter().enumerate() {
        if let Some(b) = h {
            ensure!(
                vm.def(*b).uses.contains(&(r as u32)),
                "${} holds {}, which it does not use",
                m.slot_name(b.0),
                m.resources[r]
            );
        }
    }
    // Activations: counted exactly, and none survives with nothing
    // holding it.
    let mut pending: alloc::collections::BTreeMap<ActId, u32> = Default::default();
    for (_, holds) in vm.events.queued() {
        for a in holds {
            ensure!(
                vm.acts.find(*a).is_some(),
                "an emitted event holds an ended activation of rule #{}",
                a.rule.0
            );
            *pending.entry(*a).or_default() += 1;
        }
    }
    for a in vm.acts.iter() {
        let r = a.id.rule;
        // What the activation counts against what is there.
        for (what, counted, there) in [
            (
                "live behaviours it owns",
                a.live,
                owned.get(&a.id).copied().unwrap_or(0),
            ),
            (
                "held events queued",
                a.pending,
                pending.get(&a.id).copied().unwrap_or(0),
            ),
        ] {
            ensure!(
                counted == there,
                "rule #{} counts {counted} {what}, there are {there}",
                r.0
            );
        }
        ensure!(!a.idle(), "rule #{} is live with nothing holding it", r.0);
        ensure!(
            vm.acts.preempts(r) == vm.acts.live_preemptors().contains(&r),
            "rule #{}: the live preemptor set disagrees",
            r.0
        );
    }
    // Held occurrences: within each rule's queue.
    for &r in vm.held.waiting() {
        let most = match m.rules[r.ix()].overflow {
            rpl_bytecode::module::Overflow::Queue(n) => n as usize,
            rpl_bytecode::module::Overflow::Latest => 1,
            rpl_bytecode::module::Overflow::Drop => 0,
        };
        ensure!(
            vm.held.len(r) <= most,
            "rule #{} holds {} occurrences, past its policy's {most}",
            r.0,
            vm.held.len(r)
        );
    }
    for &p in vm.acts.live_preemptors() {
        ensure!(
            vm.acts.is_live(p),
            "rule #{} is a live preemptor without an activation",
            p.0
        );
    }
    for (t, b) in vm.pending.iter() {
        let ok = vm.behs[b.ix()]
            .live()
            .is_some_and(|l| l.block == Block::Async(t) && l.parked.is_none());
        ensure!(
            ok,
            "ticket {t} is in flight for ${}, which does not wait on it",
            m.slot_name(b.0)
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    //! The checker must be able to fail: each test breaks one invariant by
    //! hand and expects the checker to name it.
    #[allow(unused_imports)]
    use crate::prelude::*;

    use super::super::ids::{BehId, RuleId};
    use super::super::{Config, TickInputs, Vm};
    use crate::{verify, Linker};

    /// A VM after one tick of `@Go`: `$W` waits holding `arm`, `$R` is
    /// runnable forever, rule 0 is live.
    fn vm() -> Vm {
        let src = "resource arm; @Go; var n: int = 0;
            $W uses arm { wait 1h; } $R { loop { n += 1; } }
            #@Go { join $W; join $R; }";
        let module = rpl_compiler::compile(src, "inv.rpl")
            .expect("compiles")
            .module;
        let mut l = Linker::new();
        l.allow_missing = true;
        let mut vm =
            Vm::new(verify(module).expect("verifies"), l, Config::default()).expect("links");
        vm.set_invariant_checks(false);
        let go = vm.module().event("Go").expect("Go");
        vm.tick(&TickInputs {
            events: vec![(go, vec![])],
            ..TickInputs::default()
        })
        .expect("tick");
        assert_eq!(super::check(&vm), Ok(()));
        vm
    }

    fn broken(vm: &Vm, what: &str) {
        let e = super::check(vm).expect_err("the checker must see it");
        assert!(e.contains(what), "{e}");
    }

    #[test]
    fn a_miscounted_activation_is_seen() {
        let mut vm = vm();
        let id = vm.acts.get(RuleId(0)).expect("live").id;
        vm.acts.current(id).expect("current").live += 1;
        broken(&vm, "counts 3 live behaviours");
    }

    #[test]
    fn a_runnable_behaviour_out_of_the_ready_queue_is_seen() {
        let mut vm = vm();
        vm.queues.set_ready(BehId(1), None);
        broken(&vm, "$R: queued under None");
    }

    #[test]
    fn a_resource_held_by_the_wrong_behaviour_is_seen() {
        let mut vm = vm();
        vm.arb.holder[0] = Some(BehId(1));
        broken(&vm, "$W is active but does not hold resource arm");
    }

    #[test]
    fn a_ticket_for_a_behaviour_that_does_not_wait_is_seen() {
        let mut vm = vm();
        let t = vm.pending.start(BehId(1), 0);
        broken(&vm, &format!("ticket {t} is in flight for $R"));
    }

    #[test]
    fn a_sleeper_missing_from_its_queue_is_seen() {
        let mut vm = vm();
        let Some(l) = vm.behs[0].live_mut() else {
            panic!("$W is live");
        };
        let super::Block::Sleep(t) = l.block else {
            panic!("$W sleeps");
        };
        l.block = super::Block::Sleep(t + 1);
        broken(&vm, "$W sleeps but is not queued");
    }

    #[test]
    fn a_trace_that_fell_behind_is_seen() {
        let mut vm = vm();
        vm.behs[1].shown.0 = crate::State::Waiting;
        broken(&vm, "$R: the trace last showed");
    }
}
