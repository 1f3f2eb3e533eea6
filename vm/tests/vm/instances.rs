//! Behaviour instances and occurrence policies (semantics §2.4, §2.5) at
//! the VM: every occurrence is accounted for, whatever arrives when, and
//! the scheduler's invariants hold with several activations of one rule
//! and several instances of one behaviour.

use crate::common::{tick_lines, vm_of};
use proptest::prelude::*;
use rpl_bytecode::Value;
use rpl_vm::{Config, EventId, TickInputs};

/// A dispatcher: 3 robots, one activation each, and a queue of 5.
const FLEET: &str = "
@Job(id: int);
@Recall(k: int);
@Stop;
$Go[3](id: int) { wait 30ms; }
#(parallel(3) queue(5)) @Job(id) { join $Go(id); }
#@Recall(k) { quit $Go[k]; }
#@Stop { quit $Go; }
";

fn config() -> Config {
    Config {
        period_us: 10_000,
        ..Config::default()
    }
}

fn count(lines: &[String], needle: &str) -> usize {
    lines.iter().filter(|l| l.contains(needle)).count()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    /// Whatever arrives, each occurrence of `@Job` is activated, queued
    /// or dropped with a record; each queued one is released or still
    /// held; each activation's join starts an instance or is refused
    /// with a record; and the invariants hold after every tick.
    #[test]
    fn every_job_is_accounted_for(ticks in prop::collection::vec((0u8..4, 0u8..3, any::<bool>()), 1..40)) {
        let mut vm = vm_of(FLEET, config());
        let (job, recall, stop) = (
            vm.module().event("Job").expect("Job"),
            vm.module().event("Recall").expect("Recall"),
            vm.module().event("Stop").expect("Stop"),
        );
        let mut all = Vec::new();
        let mut sent = 0usize;
        for (i, &(jobs, k, halt)) in ticks.iter().enumerate() {
            // A burst of 8 first: 3 run, 5 wait.
            let jobs = if i == 0 { 8 } else { jobs };
            let mut events: Vec<(EventId, Vec<Value>)> = (0..jobs)
                .map(|j| (job, vec![Value::Int((i * 8 + j as usize) as i64)]))
                .collect();
            sent += jobs as usize;
            if i % 3 == 0 {
                events.push((recall, vec![Value::Int(k as i64)]));
            }
            if halt && i % 7 == 0 {
                events.push((stop, vec![]));
            }
            let lines = tick_lines(&mut vm, &TickInputs { events, ..TickInputs::default() });
            vm.check_invariants().map_err(TestCaseError::fail)?;
            all.extend(lines);
        }
        // Drain: no more input until nothing is held or live.
        for _ in 0..200 {
            all.extend(tick_lines(&mut vm, &TickInputs::default()));
            vm.check_invariants().map_err(TestCaseError::fail)?;
        }
        let action = |a: &str| format!(r#""action":"{a}""#);
        let job_rule = |a: &str| {
            all.iter()
                .filter(|l| l.contains(r#""event":"Job""#) && l.contains(&action(a)))
                .count()
        };
        let (activated, queued, full, released, guard) = (
            job_rule("activated"),
            job_rule("queued"),
            job_rule("queue_full"),
            job_rule("released"),
            job_rule("guard_failed"),
        );
        prop_assert_eq!(guard, 0);
        prop_assert_eq!(activated, sent - queued - full + released, "every job: activated, held or dropped");
        prop_assert_eq!(released, queued, "every held job is released once the robots are free");
        let c = vm.counters();
        prop_assert_eq!(c.queued[0] as usize, queued);
        prop_assert_eq!(c.ignored[0] as usize, full);
        let joined = count(&all, r#""op":"join","behaviour":"Go#"#);
        let refused = count(&all, r#""full":true"#);
        prop_assert_eq!(joined + refused, activated, "each activation joins or is refused");
        // One activation per robot: a join is never refused, and what does
        // not fit waits in the queue.
        prop_assert_eq!(refused, 0);
        prop_assert!(queued >= 5, "the first burst's 5 waited: {queued}");
        prop_assert_eq!(count(&all, r#""adopted":true"#), 0, "a new instance is never an adoption");
        prop_assert_eq!(c.refused[0] as usize, refused);
    }
}

#[test]
fn a_held_occurrence_makes_the_vm_due_when_its_rule_has_room() {
    let mut vm = vm_of(
        "@Job(id: int); $W(id: int) { wait 50ms; } #(queue(2)) @Job(id) { join $W(id); }",
        config(),
    );
    let job = vm.module().event("Job").expect("Job");
    let events = vec![(job, vec![Value::Int(1)]), (job, vec![Value::Int(2)])];
    tick_lines(
        &mut vm,
        &TickInputs {
            events,
            ..TickInputs::default()
        },
    );
    // $W(1) sleeps 5 ticks; the VM idles until it wakes...
    assert_eq!(vm.next_due_tick(), 5);
    assert_eq!(vm.advance_to(100), 5);
    let woke = tick_lines(&mut vm, &TickInputs::default());
    assert!(
        woke.iter().any(|l| l.contains(r#""action":"ended""#)),
        "{woke:#?}"
    );
    // ...and its activation ended in that tick's execution: the held job
    // is due in the next tick, not at some later timer.
    assert_eq!(vm.next_due_tick(), 6);
    let next = tick_lines(&mut vm, &TickInputs::default());
    assert!(
        next.iter().any(|l| l.contains(r#""action":"released""#)),
        "{next:#?}"
    );
    assert!(
        next.iter().any(|l| l.contains(r#""args":[2]"#)),
        "{next:#?}"
    );
}

#[test]
fn every_instance_is_a_thread_of_the_limit() {
    let module = rpl_compiler::compile("$Go[8] { wait 1s; } $One { wait 1s; }", "t.rpl")
        .expect("compiles")
        .module;
    assert_eq!(module.behaviour_slots(), 9);
    let mut config = config();
    config.limits.threads = 8;
    let program = rpl_vm::verify(module).expect("verifies");
    let err = rpl_vm::Vm::new(program, rpl_vm::Linker::new(), config)
        .err()
        .expect("9 threads do not fit 8");
    assert!(err.to_string().contains("9"), "{err}");
}

#[test]
fn an_instance_is_named_and_looked_up_by_its_slot() {
    let vm = vm_of(
        "$A { wait 1s; } $Go[3] { wait 1s; } $B[2] { wait 1s; }",
        config(),
    );
    let m = vm.module();
    let go2 = m.behaviour("Go#2").expect("Go#2");
    assert_eq!(m.slot_name(go2.0), "Go#2");
    assert_eq!(m.instance_of(go2.0), Some((1, 2)));
    assert_eq!(m.behaviour("Go"), m.behaviour("Go#0"));
    assert_eq!(m.behaviour("Go#3"), None, "past the bound");
    assert_eq!(m.behaviour("A#0"), None, "$A has no instances");
    let b1 = m.behaviour("B#1").expect("B#1");
    assert_eq!(m.slot_name(b1.0), "B#1");
    // Slots past the behaviours follow in declaration order.
    assert_eq!((go2.0, b1.0), (4, 5));
}
